//! The commands behind `main.rs`, one file each: each wires library objects together
//! for its command and reports to the terminal; the work itself is the library's.
//! What every command shares lives here: the scene arguments, the backend choice,
//! writing to standard output, Ctrl-C, the progress bar and error messages.

pub mod bench;
pub mod bench_rays;
pub mod compare;
pub mod info;
pub mod merge;
pub mod render;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

use anyhow::Result;

use halfway::accel::Backend;
use halfway::bsdf::BrdfModel;
use halfway::environment::Environment;
use halfway::lights::{LightChoice, Lights};
use halfway::scene::{self, LoadOptions};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AccelArg {
    /// The built-in BVH.
    Bvh,
    /// Intel Embree 3 (builds with `--features embree`).
    Embree,
}

/// How `bdpt` and `vcm` sample (docs/algorithm.md §6).
#[derive(clap::Args, Clone, Debug)]
pub struct EstimatorArgs {
    /// Light subpaths per pixel sample for bdpt and vcm (default 1). With this or
    /// --joins, a pass's light subpaths are kept and shared by a tile's eye walks.
    #[arg(long, value_name = "RATIO", value_parser = parse_light_paths)]
    pub light_paths: Option<f32>,
    /// Joins per eye vertex for bdpt and vcm, each with a light vertex chosen at random
    /// among the pass's; `all` (the default) joins every vertex of one light subpath.
    #[arg(long, value_name = "N|all", value_parser = parse_joins)]
    pub joins: Option<Joins>,
    /// vcm's merging radius in the first pass, in scene units (default: one pixel's
    /// footprint where the image centre meets the scene).
    #[arg(long, value_name = "R", value_parser = parse_radius)]
    pub merge_radius: Option<f32>,
    /// How fast vcm's radius shrinks: pass i merges within R·(i + 1)^((α − 1)/2);
    /// 1 keeps it fixed (biased, for measuring the bias).
    #[arg(long, value_name = "ALPHA", default_value_t = 0.75, value_parser = parse_alpha)]
    pub merge_alpha: f32,
}

/// `--joins`: a count, or every vertex of one light subpath.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Joins {
    All,
    Count(u32),
}

fn parse_joins(s: &str) -> std::result::Result<Joins, String> {
    match s {
        "all" => Ok(Joins::All),
        _ => match s.parse::<u32>() {
            Ok(n) if (1..=1024).contains(&n) => Ok(Joins::Count(n)),
            _ => Err(format!(
                "'{s}' is not `all` or a number of joins from 1 to 1024"
            )),
        },
    }
}

fn parse_light_paths(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (1.0 / 1024.0..=64.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "'{s}' is not a number of light subpaths per pixel sample from 1/1024 to 64"
        )),
    }
}

fn parse_radius(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("'{s}' is not a positive radius")),
    }
}

fn parse_alpha(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("'{s}' is not a number above 0 and at most 1")),
    }
}

impl EstimatorArgs {
    /// The estimator for `integrators`: the sample counts apply to bdpt and vcm, the
    /// merging radius to vcm, and merging needs a heuristic weighting.
    pub fn estimator(
        &self,
        integrators: &[halfway::integrator::IntegratorKind],
        weights: &[halfway::integrator::Weights],
    ) -> Result<halfway::integrator::pool::Estimator> {
        use halfway::integrator::{IntegratorKind, Weights};
        let bidirectional = integrators
            .iter()
            .any(|i| matches!(i, IntegratorKind::Bdpt | IntegratorKind::Vcm));
        let vcm = integrators.contains(&IntegratorKind::Vcm);
        let auto = integrators.contains(&IntegratorKind::Auto);
        let counted = self.light_paths.is_some() || self.joins.is_some();
        if counted && !bidirectional {
            anyhow::bail!(
                "--light-paths and --joins apply to --integrator bdpt and vcm (auto chooses its own)"
            );
        }
        if self.merge_radius.is_some() && !vcm && !auto {
            anyhow::bail!("--merge-radius applies to --integrator vcm and auto");
        }
        let raw = weights
            .iter()
            .any(|w| matches!(w, Weights::Nee | Weights::Paper));
        if vcm && raw {
            anyhow::bail!(
                "vcm weighs merges with the heuristics only: use --weights power or balance"
            );
        }
        if auto && raw {
            anyhow::bail!(
                "auto estimates and weighs with the heuristics only: use --weights power or balance"
            );
        }
        Ok(halfway::integrator::pool::Estimator {
            light_paths: self.light_paths.unwrap_or(1.0),
            joins: match self.joins {
                Some(Joins::Count(n)) => Some(n),
                _ => None,
            },
            merge_radius: self.merge_radius,
            merge_alpha: self.merge_alpha,
            auto_fixed: None,
        })
    }
}

#[derive(clap::Args)]
pub struct SceneArgs {
    /// The scene: a .gltf or .glb file.
    pub scene: PathBuf,
    /// Ray-query backend.
    #[arg(long, value_enum)]
    pub accel: Option<AccelArg>,
    /// Let buffer and image URIs point outside the scene's folder.
    #[arg(long)]
    pub allow_outside_uris: bool,
    /// Reflection model: glTF's metallic-roughness, or the paper's modified Phong
    /// model mapped from the same parameters (docs/cli.md: "--brdf").
    #[arg(long, value_enum, default_value_t = BrdfModel::Gltf)]
    pub brdf: BrdfModel,
    /// Environment light: an equirectangular .hdr or .exr, or `none`. Default: a
    /// built-in studio for a scene without lights, none otherwise.
    #[arg(long, value_name = "FILE|none", conflicts_with = "env_color")]
    pub env: Option<PathBuf>,
    /// A uniform environment of this linear radiance instead of a map.
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb)]
    pub env_color: Option<[f32; 3]>,
    /// Turn the environment about +Y by this many degrees (right-handed).
    #[arg(long, value_name = "DEGREES", default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_degrees)]
    pub env_rotate: f32,
    /// How light samples choose an emitter: half to the emitters at infinity (the
    /// environment, directional lights) beside the scene's own, or by power alone.
    #[arg(long, value_enum, default_value_t = LightChoice::Half)]
    pub light_choice: LightChoice,
    /// Scale the environment's radiance by this factor.
    #[arg(long, value_name = "K", default_value_t = 1.0, value_parser = parse_strength)]
    pub env_strength: f32,
    /// Pose the scene as its animation has it at this time (seconds). Default: the
    /// pose the file states without animation.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, value_parser = parse_seconds)]
    pub frame_time: Option<f64>,
    /// Which animation --frame-time samples: a name, an index, or `all` (every
    /// animation at once). Default: the first; alone, it poses at time 0.
    #[arg(long, value_name = "NAME|INDEX|all")]
    pub animation: Option<String>,
    /// Instanced meshes: kept as instances in the acceleration structure when their
    /// copies would pass a million triangles (auto), always copied into world space
    /// (copy, fastest per ray), or instanced whenever placed more than once (accel).
    #[arg(long, value_enum, default_value_t = scene::Instancing::Auto)]
    pub instancing: scene::Instancing,
    /// Motion blur: each sample takes a time between these two (seconds of the
    /// animation's clock, as --frame-time), and the geometry moves under it. Instances
    /// are then copied.
    #[arg(long, value_name = "OPEN,CLOSE", value_parser = parse_shutter, conflicts_with = "frame_time")]
    pub shutter: Option<(f64, f64)>,
    /// Time steps the geometry is posed at over the shutter, linear between them.
    #[arg(long, value_name = "N", default_value_t = 3, value_parser = clap::value_parser!(u32).range(2..=64))]
    pub motion_steps: u32,
}

fn parse_shutter(s: &str) -> std::result::Result<(f64, f64), String> {
    let bad = || format!("'{s}' is not a shutter interval OPEN,CLOSE in seconds (OPEN < CLOSE)");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let (a, b) = (
        parse_seconds(a.trim()).map_err(|_| bad())?,
        parse_seconds(b.trim()).map_err(|_| bad())?,
    );
    if a < b {
        Ok((a, b))
    } else {
        Err(bad())
    }
}

fn parse_seconds(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v.abs() <= 1e9 => Ok(v),
        _ => Err(format!("'{s}' is not a time in seconds")),
    }
}

/// Three finite, non-negative numbers separated by commas.
pub fn parse_rgb(s: &str) -> std::result::Result<[f32; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || format!("'{s}' is not a colour R,G,B of three non-negative numbers");
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut c = [0f32; 3];
    for (c, p) in c.iter_mut().zip(&parts) {
        *c = p.parse::<f32>().map_err(|_| bad())?;
        if !(c.is_finite() && *c >= 0.0) {
            return Err(bad());
        }
    }
    Ok(c)
}

fn parse_degrees(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v.abs() <= 1e6 => Ok(v),
        _ => Err(format!("'{s}' is not an angle in degrees")),
    }
}

fn parse_strength(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1e12 => Ok(v),
        _ => Err(format!("'{s}' is not a positive strength")),
    }
}

impl SceneArgs {
    /// The backend asked for, or the best this build has.
    pub fn backend(&self) -> Result<Backend> {
        match self.accel {
            Some(AccelArg::Bvh) => Ok(Backend::Bvh),
            #[cfg(feature = "embree")]
            Some(AccelArg::Embree) => Ok(Backend::Embree),
            #[cfg(not(feature = "embree"))]
            Some(AccelArg::Embree) => {
                anyhow::bail!("--accel embree: this build has no Embree backend (rebuild with --features embree)")
            }
            None => Ok(Backend::default_for_build()),
        }
    }

    /// The scene, with the reflection model asked for; posed at each of the shutter's
    /// time steps and combined, for motion blur.
    pub fn load(&self) -> Result<scene::Scene> {
        let animation = match self.animation.as_deref() {
            None => scene::AnimationChoice::First,
            Some("all") => scene::AnimationChoice::All,
            Some(name) => scene::AnimationChoice::Named(name.to_string()),
        };
        let pose = match (&self.animation, self.frame_time) {
            (None, None) => None,
            (_, time) => Some(scene::PoseChoice {
                animation: animation.clone(),
                time: time.unwrap_or(0.0),
            }),
        };
        let opts = LoadOptions {
            allow_outside_uris: self.allow_outside_uris,
            pose,
            instancing: self.instancing,
        };
        let mut scene = match self.shutter {
            None => scene::load(&self.scene, &opts)?,
            Some(_) if self.animation.is_none() && !scene::has_animations(&self.scene) => {
                let mut s = scene::load(&self.scene, &opts)?;
                s.warnings.push(
                    "the file has no animations: nothing moves while the shutter is open".into(),
                );
                s
            }
            Some((open, close)) => {
                let start = std::time::Instant::now();
                let n = self.motion_steps as usize;
                let posed = (0..n)
                    .map(|k| {
                        let time = open + (close - open) * k as f64 / (n - 1) as f64;
                        let opts = LoadOptions {
                            pose: Some(scene::PoseChoice {
                                animation: animation.clone(),
                                time,
                            }),
                            instancing: scene::Instancing::Copy,
                            ..opts.clone()
                        };
                        scene::load(&self.scene, &opts)
                    })
                    .collect::<std::result::Result<Vec<_>, _>>()?;
                let mut s = scene::motion::combine(posed, (open, close))?;
                s.stats.load_time = start.elapsed();
                s
            }
        };
        scene.brdf = self.brdf;
        Ok(scene)
    }

    /// The scene's emitters and the environment asked for: a map, a colour, none, or
    /// by default the built-in studio where the scene has no light of its own (with a
    /// note saying so).
    pub fn lights(&self, scene: &scene::Scene, verbose: bool) -> Result<Lights> {
        let strength = self.env_strength;
        let environment = match (&self.env, self.env_color) {
            (Some(p), _) if p.as_os_str() == "none" => None,
            (Some(path), _) => {
                let image = scene::environment::read(path)?;
                let mut env = Environment::from_image(&image, strength, self.env_rotate)
                    .ok_or_else(|| {
                        anyhow::anyhow!("{}: the environment emits nothing", path.display())
                    })?;
                env.source = path.display().to_string();
                Some(env)
            }
            (None, Some(c)) => {
                let c = glam::Vec3A::from_array(c) * strength;
                Some(Environment::uniform(c))
            }
            (None, None) => {
                let own = Lights::with_choice(scene, None, self.light_choice);
                if !own.is_empty() {
                    return Ok(own);
                }
                note(
                    verbose,
                    "the scene has no lights; lighting it with the built-in studio environment (--env none: black)",
                );
                Some(Environment::studio_turned(strength, self.env_rotate))
            }
        };
        let lights = Lights::with_choice(scene, environment, self.light_choice);
        if lights.is_empty() {
            note(verbose, "the scene has no emitters: it renders black");
        }
        Ok(lights)
    }
}

/// Each of the scene's load warnings, once, on standard error.
pub fn print_warnings(scene: &scene::Scene, verbose: bool) {
    if verbose {
        for w in &scene.warnings {
            eprintln!("halfway: warning: {}: {w}", scene.source.display());
        }
    }
}

/// The camera `camera::choose` picks, its film checked against the memory limit
/// before anything is allocated, and a note when it frames a scene without one.
pub fn choose_camera(
    scene: &scene::Scene,
    index: Option<usize>,
    width: Option<u32>,
    height: Option<u32>,
    verbose: bool,
) -> Result<halfway::camera::Camera> {
    let chosen = halfway::camera::choose(scene, index, width, height)?;
    halfway::film::Film::check_size(chosen.camera.width, chosen.camera.height)?;
    if chosen.framed {
        note(
            verbose,
            "the scene has no camera; framing its bounding box from +Z",
        );
    }
    Ok(chosen.camera)
}

/// A note on standard error, unless quiet.
pub fn note(verbose: bool, text: &str) {
    if verbose {
        eprintln!("halfway: note: {text}");
    }
}

/// Writes to standard output; a closed pipe (`halfway info … | head`) is not an error.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// A flag the first Ctrl-C sets, so that the work in flight ends cleanly and what is
/// finished is saved; a second Ctrl-C quits at once.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let cancel = Arc::new(AtomicBool::new(false));
    let presses = Arc::new(AtomicU32::new(0));
    {
        let cancel = cancel.clone();
        let presses = presses.clone();
        let _ = ctrlc::set_handler(move || {
            if presses.fetch_add(1, Ordering::SeqCst) >= 1 {
                eprintln!("\nhalfway: interrupted twice; exiting without writing");
                std::process::exit(130);
            }
            eprintln!("\nhalfway: interrupt: finishing the current pass and saving (Ctrl-C again to quit)");
            cancel.store(true, Ordering::SeqCst);
        });
    }
    cancel
}

/// A progress bar of `length` steps, or none when quiet or not on a terminal.
pub fn progress_bar(verbose: bool, length: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !(verbose && std::io::stderr().is_terminal()) {
        return None;
    }
    let bar = indicatif::ProgressBar::new(length);
    let style = indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} ETA {eta}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    Some(bar)
}

/// An error and its causes, each said once: a library error that quotes its cause
/// (`"{file}: cannot read: {source}"`) and also reports it as its source is not
/// followed by the cause a second time.
pub fn error_message(e: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if text.is_empty() || message.ends_with(&text) {
            continue;
        }
        if !message.is_empty() {
            message += ": ";
        }
        message += &text;
    }
    message
}
