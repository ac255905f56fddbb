//! The `halfway` command line: parses arguments, calls the library, reports, and turns
//! failures into exit codes (usage 2, input or output 1).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};

use halfway::accel::replay::{RawRate, RawReplay};
use halfway::accel::{self, Backend};
use halfway::bench::plot::{Crop, Panel};
use halfway::bench::{Budget, Config, Plan, Run};
use halfway::bsdf::BrdfModel;
use halfway::camera::{image_size, Camera};
use halfway::film::{self, AttrValue, ImageInfo};
use halfway::integrator::{IntegratorKind, RenderContext, Weights};
use halfway::lights::Lights;
use halfway::render::{render, Progress, RenderSettings};
use halfway::sampler::SamplerKind;
use halfway::scene::{self, LoadOptions};

#[derive(Parser)]
#[command(
    name = "halfway",
    version = concat!(
        env!("CARGO_PKG_VERSION"),
        " (commit ",
        env!("HALFWAY_COMMIT"),
        "; backends: ",
        env!("HALFWAY_BACKENDS"),
        ")"
    ),
    about = "Bidirectional path tracing of glTF 2.0 scenes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum AccelArg {
    /// The built-in BVH.
    Bvh,
    /// Intel Embree 3 (builds with `--features embree`).
    Embree,
}

#[derive(clap::Args)]
struct SceneArgs {
    /// The scene: a .gltf or .glb file.
    scene: PathBuf,
    /// Ray-query backend.
    #[arg(long, value_enum)]
    accel: Option<AccelArg>,
    /// Let buffer and image URIs point outside the scene's folder.
    #[arg(long)]
    allow_outside_uris: bool,
    /// Reflection model: glTF's metallic-roughness, or the paper's modified Phong
    /// model mapped from the same parameters (README: "The paper's Phong BRDF").
    #[arg(long, value_enum, default_value_t = BrdfModel::Gltf)]
    brdf: BrdfModel,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to EXR (linear) and/or PNG (tone-mapped).
    Render {
        #[command(flatten)]
        scene: SceneArgs,
        /// Output image(s): .exr or .png, by extension. May be repeated.
        #[arg(short, long = "output", required = true)]
        output: Vec<PathBuf>,
        /// Samples per pixel (default 16; with --time, a maximum).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        spp: Option<u32>,
        /// Image width in pixels (default 512, or from --height and the aspect ratio).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        width: Option<u32>,
        /// Image height in pixels.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        height: Option<u32>,
        #[arg(long, value_enum, default_value_t = IntegratorKind::Pt)]
        integrator: IntegratorKind,
        #[arg(long, value_enum, default_value_t = Weights::Power)]
        weights: Weights,
        #[arg(long, value_enum, default_value_t = SamplerKind::Stratified)]
        sampler: SamplerKind,
        /// Maximum scattering events per path (default: unlimited, Russian roulette).
        #[arg(long)]
        max_depth: Option<u32>,
        /// Worker threads (default: all cores).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
        threads: Option<u32>,
        #[arg(long, default_value_t = 0)]
        seed: u32,
        /// Index of the glTF camera to use (in the order the scene reaches them).
        #[arg(long)]
        camera: Option<usize>,
        /// Thin-lens depth of field: the lens diameter in metres (default 0, a pinhole).
        #[arg(long, allow_negative_numbers = true)]
        aperture: Option<f32>,
        /// Distance in metres (along the view direction) of the plane in focus; by
        /// default the first surface the image centre sees.
        #[arg(long, allow_negative_numbers = true)]
        focus_distance: Option<f32>,
        /// Time budget in seconds: render whole passes until it is spent.
        #[arg(long, value_parser = parse_seconds)]
        time: Option<f64>,
        /// Exposure in stops for PNG output.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        exposure: f32,
        /// No progress bar or summary line.
        #[arg(long, short)]
        quiet: bool,
        /// Also write one EXR per strategy (s, t), weighted (`s{s}_t{t}.exr`) and
        /// unweighted (`s{s}_t{t}_unweighted.exr`), into this folder.
        #[arg(long, value_name = "DIR")]
        write_strategies: Option<PathBuf>,
        /// The longest paths --write-strategies keeps, in scattering events.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=16))]
        strategy_depth: u32,
        /// Time every ray query and report the share of worker time in closest-hit
        /// and in shadow (any-hit) queries (costs a clock read per query).
        #[arg(long)]
        time_rays: bool,
    },
    /// Describe a scene: geometry, materials, lights, cameras, timings, warnings.
    Info {
        #[command(flatten)]
        scene: SceneArgs,
    },
    /// Compare an image with a reference: relMSE, RMSE and mean per channel.
    Compare {
        /// The image to judge (.exr).
        image: PathBuf,
        /// The reference (.exr) of the same size.
        reference: PathBuf,
    },
    /// Time renders against a reference: relMSE, RMSE, rays by kind and efficiency
    /// 1/(relMSE·time) for each configuration and budget; writes runs.csv, bench.json,
    /// error.png (relMSE against time) and crops.png (the images side by side).
    Bench {
        #[command(flatten)]
        scene: SceneArgs,
        /// The converged image (.exr) to measure against, or `auto`: render one with
        /// bdpt/power at --reference-spp and keep it in the output folder for next time.
        #[arg(long, required = true)]
        reference: String,
        /// Samples per pixel of an `auto` reference.
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..))]
        reference_spp: u32,
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [IntegratorKind::Pt, IntegratorKind::Bdpt])]
        integrators: Vec<IntegratorKind>,
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Weights::Power])]
        weights: Vec<Weights>,
        /// Time budgets in seconds, one run each (default 1,2,4,8).
        #[arg(long, value_delimiter = ',', value_parser = parse_seconds, conflicts_with = "spp")]
        time: Vec<f64>,
        /// Sample budgets per pixel, one run each (instead of --time).
        #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..))]
        spp: Vec<u32>,
        /// Runs of each configuration and budget, with independent seeds.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
        repeats: u32,
        /// Output folder (created if missing).
        #[arg(long, default_value = "bench")]
        out: PathBuf,
        /// Image width in pixels (default 256, or from --height and the aspect ratio).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        width: Option<u32>,
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        height: Option<u32>,
        #[arg(long)]
        camera: Option<usize>,
        #[arg(long, value_enum, default_value_t = SamplerKind::Stratified)]
        sampler: SamplerKind,
        #[arg(long)]
        max_depth: Option<u32>,
        /// Worker threads (default: all cores); several (1,2) run every configuration
        /// on each, to measure how it scales.
        #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..=1024))]
        threads: Vec<u32>,
        /// The first run's seed; the others count up from it.
        #[arg(long, default_value_t = 0)]
        seed: u32,
        /// The region of crops.png: X,Y,W,H in pixels (default: the centred square of
        /// half the shorter side).
        #[arg(long, value_parser = parse_crop)]
        crop: Option<Crop>,
        /// Exposure in stops for crops.png.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        exposure: f32,
        /// Also record each configuration's ray queries and time raw Embree
        /// (rtcIntersect1/rtcOccluded1 in a loop) on them right after each run: the
        /// renderer's share of the ray rate it could reach, overall and run by run
        /// (Embree builds).
        #[arg(long)]
        raw_embree: bool,
        /// No progress lines.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Measure ray throughput of the backends on generated meshes.
    BenchRays {
        /// Triangle counts of the generated meshes.
        #[arg(long, value_delimiter = ',', default_values_t = [100_000u32, 1_000_000])]
        triangles: Vec<u32>,
        /// Rays per measurement.
        #[arg(long, default_value_t = 2_000_000, value_parser = clap::value_parser!(u32).range(1..))]
        rays: u32,
        /// Thread counts to measure (default: 1 and all cores).
        #[arg(long, value_delimiter = ',', value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
        threads: Vec<usize>,
        /// Interleaved rounds per measurement; each figure is the median over them.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
        rounds: u32,
    },
}

fn parse_seconds(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number of seconds"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err("the time budget must be a positive number of seconds".into());
    }
    Ok(v)
}

fn parse_crop(s: &str) -> std::result::Result<Crop, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|p| p.trim().parse::<u32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("'{s}' is not X,Y,W,H in whole pixels"))?;
    match v[..] {
        [x, y, width, height] if width > 0 && height > 0 => Ok(Crop {
            x,
            y,
            width,
            height,
        }),
        _ => Err(format!("'{s}' is not X,Y,W,H with W and H above 0")),
    }
}

fn backend(a: Option<AccelArg>) -> Result<Backend> {
    match a {
        Some(AccelArg::Bvh) => Ok(Backend::Bvh),
        #[cfg(feature = "embree")]
        Some(AccelArg::Embree) => Ok(Backend::Embree),
        #[cfg(not(feature = "embree"))]
        Some(AccelArg::Embree) => {
            bail!(
                "--accel embree: this build has no Embree backend (rebuild with --features embree)"
            )
        }
        None => Ok(Backend::default_for_build()),
    }
}

fn load(args: &SceneArgs) -> Result<scene::Scene> {
    let opts = LoadOptions {
        allow_outside_uris: args.allow_outside_uris,
    };
    let mut scene = scene::load(&args.scene, &opts)?;
    scene.brdf = args.brdf;
    Ok(scene)
}

/// Writes to standard output; a closed pipe (`halfway info … | head`) is not an error.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { scene } => info(&scene),
        Command::Render {
            scene,
            output,
            spp,
            width,
            height,
            integrator,
            weights,
            sampler,
            max_depth,
            threads,
            seed,
            camera,
            aperture,
            focus_distance,
            time,
            exposure,
            quiet,
            write_strategies,
            strategy_depth,
            time_rays,
        } => {
            let settings = RenderSettings {
                spp: spp.or(if time.is_some() { None } else { Some(16) }),
                time_budget: time.map(Duration::from_secs_f64),
                integrator,
                weights,
                sampler,
                max_depth,
                seed,
                threads: threads.unwrap_or(0) as usize,
                record_strategies: write_strategies.as_ref().map(|_| strategy_depth),
            };
            let outputs = Outputs {
                images: output,
                strategies: write_strategies,
                exposure,
                time_rays,
            };
            let lens = LensArgs {
                aperture,
                focus_distance,
            };
            render_cmd(
                &scene, &outputs, width, height, camera, &lens, &settings, quiet,
            )
        }
        Command::Compare { image, reference } => compare(&image, &reference),
        Command::Bench {
            scene,
            reference,
            reference_spp,
            integrators,
            weights,
            time,
            spp,
            repeats,
            out,
            width,
            height,
            camera,
            sampler,
            max_depth,
            threads,
            seed,
            crop,
            exposure,
            raw_embree,
            quiet,
        } => {
            let budgets = if !spp.is_empty() {
                spp.iter().map(|&n| Budget::SamplesPerPixel(n)).collect()
            } else if !time.is_empty() {
                time.iter().map(|&t| Budget::Seconds(t)).collect()
            } else {
                [1.0, 2.0, 4.0, 8.0].map(Budget::Seconds).to_vec()
            };
            let threads: Vec<usize> = threads.iter().map(|&n| n as usize).collect();
            let plan = Plan {
                configs: Config::cross(&integrators, &weights, &threads),
                budgets,
                repeats,
                seed,
                threads: if threads.len() == 1 { threads[0] } else { 0 },
                sampler,
                max_depth,
            };
            let opts = BenchOptions {
                reference,
                reference_spp,
                out,
                width,
                height,
                camera,
                crop,
                exposure,
                raw_embree,
                verbose: !quiet,
            };
            bench_cmd(&scene, &plan, &opts)
        }
        Command::BenchRays {
            triangles,
            rays,
            threads,
            rounds,
        } => halfway_bench_rays(&triangles, rays, &threads, rounds as usize),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("halfway: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn info(args: &SceneArgs) -> Result<()> {
    let backend = backend(args.accel)?;
    let scene = load(args)?;
    let lights = Lights::build(&scene);
    let accel = accel::build(&scene, backend)?;
    emit(&halfway::info::report(
        &scene,
        &lights,
        backend.name(),
        accel.build_time,
        accel.memory_bytes,
    ))
}

/// The camera with the thin lens asked for. Without `--focus-distance` it focuses on
/// the first surface the image centre sees (or the scene's centre when it sees none).
fn with_lens(
    camera: Camera,
    lens: &LensArgs,
    accel: &dyn accel::RayQuery,
    scene: &scene::Scene,
    verbose: bool,
) -> Result<Camera> {
    let aperture = lens.aperture.unwrap_or(0.0);
    if aperture == 0.0 {
        if lens.focus_distance.is_some() && verbose {
            eprintln!("halfway: note: --focus-distance has no effect without --aperture");
        }
        return Ok(camera);
    }
    let focus = match lens.focus_distance {
        Some(f) => f,
        None => {
            let centre = glam::Vec2::new(camera.width as f32, camera.height as f32) * 0.5;
            let ray = camera.generate_ray(centre);
            let f = match accel.intersect(&ray, f32::INFINITY) {
                Some(hit) => hit.t * ray.dir.dot(camera.forward),
                None => (glam::Vec3A::from(scene.geometry.bounds().center()) - camera.origin)
                    .dot(camera.forward),
            };
            if verbose {
                eprintln!("halfway: note: focusing at {f:.3} m (the image centre's first surface); set --focus-distance to choose");
            }
            f
        }
    };
    camera
        .with_lens(aperture, focus)
        .map_err(anyhow::Error::msg)
}

/// The glTF camera chosen (or the first; or one framing the scene when it has none) at
/// the resolution asked for, refused when its film would not fit in memory.
fn choose_camera(
    scene: &scene::Scene,
    camera_index: Option<usize>,
    width: Option<u32>,
    height: Option<u32>,
    verbose: bool,
) -> Result<Camera> {
    let desc = match camera_index {
        Some(i) => Some(scene.cameras.get(i).with_context(|| {
            format!(
                "{}: --camera {i}: the scene has {} camera(s)",
                scene.source.display(),
                scene.cameras.len()
            )
        })?),
        None => scene.cameras.first(),
    };
    let (w, h) = image_size(desc, width, height);
    let film_bytes = film::Film::bytes_needed(w, h);
    if film_bytes > FILM_MEMORY_LIMIT {
        bail!(
            "{w}×{h}: the film would need {:.1} GiB (limit {} GiB); lower --width/--height",
            film_bytes as f64 / (1u64 << 30) as f64,
            FILM_MEMORY_LIMIT >> 30
        );
    }
    Ok(match desc {
        Some(d) => Camera::from_desc(d, w, h),
        None => {
            if verbose {
                eprintln!(
                    "halfway: note: the scene has no camera; framing its bounding box from +Z"
                );
            }
            Camera::auto_frame(&scene.geometry.bounds(), w, h)
        }
    })
}

/// A flag the first Ctrl-C sets, so that the work in flight ends cleanly and what is
/// finished is saved; a second Ctrl-C quits at once.
fn interrupt_flag() -> Arc<AtomicBool> {
    let cancel = Arc::new(AtomicBool::new(false));
    let presses = Arc::new(AtomicU32::new(0));
    {
        let cancel = cancel.clone();
        let presses = presses.clone();
        // A first Ctrl-C finishes the pass in flight and saves; a second one quits.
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

/// The most memory `--write-strategies` may ask for.
const STRATEGY_MEMORY_LIMIT: u64 = 8 << 30;
/// The most memory the image's own film may ask for.
const FILM_MEMORY_LIMIT: u64 = 16 << 30;

/// Where a render goes.
struct Outputs {
    images: Vec<PathBuf>,
    /// The folder for --write-strategies.
    strategies: Option<PathBuf>,
    exposure: f32,
    /// Report where the time goes (--time-rays).
    time_rays: bool,
}

/// The thin lens asked for (`--aperture`, `--focus-distance`).
struct LensArgs {
    aperture: Option<f32>,
    focus_distance: Option<f32>,
}

#[allow(clippy::too_many_arguments)]
fn render_cmd(
    args: &SceneArgs,
    outputs: &Outputs,
    width: Option<u32>,
    height: Option<u32>,
    camera_index: Option<usize>,
    lens: &LensArgs,
    settings: &RenderSettings,
    quiet: bool,
) -> Result<()> {
    // Check outputs before the render, so a typo does not cost the render.
    for o in &outputs.images {
        film::output_format(o)?;
        check_writable(o)?;
    }
    if let Some(dir) = &outputs.strategies {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--write-strategies {}: cannot create it", dir.display()))?;
        check_writable(&dir.join("s0_t2.exr"))?;
    }
    let backend = backend(args.accel)?;
    let scene = load(args)?;
    let verbose = !quiet;
    for w in &scene.warnings {
        if verbose {
            eprintln!("halfway: warning: {}: {w}", scene.source.display());
        }
    }
    let camera = choose_camera(&scene, camera_index, width, height, verbose)?;
    let (w, h) = (camera.width, camera.height);
    if let Some(depth) = settings.record_strategies {
        // The per-strategy films are dense: refuse before allocating what cannot fit.
        let need = halfway::film::StrategyFilm::bytes_needed(w, h, depth);
        if need > STRATEGY_MEMORY_LIMIT {
            bail!(
                "--write-strategies: {} strategies at {w}×{h} would need {:.1} GiB (limit {} GiB); lower --strategy-depth or the resolution",
                halfway::integrator::bdpt::strategy_count(depth),
                need as f64 / (1u64 << 30) as f64,
                STRATEGY_MEMORY_LIMIT >> 30
            );
        }
    }
    let lights = Lights::build(&scene);
    let accel = accel::build(&scene, backend)?;
    let camera = with_lens(camera, lens, accel.query.as_ref(), &scene, verbose)?;
    let timed = accel::timed::TimedQuery(accel.query.as_ref());
    let ctx = RenderContext::new(
        &scene,
        if outputs.time_rays {
            &timed
        } else {
            accel.query.as_ref()
        },
        &lights,
        &camera,
    );

    let cancel = interrupt_flag();
    let bar = (verbose && std::io::stderr().is_terminal()).then(|| make_bar(settings));
    let report = |p: &Progress| {
        if let Some(bar) = &bar {
            match (p.spp_target, p.time_budget) {
                (Some(t), None) => {
                    bar.set_length(t as u64);
                    bar.set_position(p.spp_done as u64);
                }
                (_, Some(b)) => {
                    bar.set_length(b.as_millis() as u64);
                    bar.set_position(p.elapsed.as_millis().min(b.as_millis()) as u64);
                }
                _ => {}
            }
            bar.set_message(format!(
                "{} spp, {:.2} Msamples/s",
                p.spp_done,
                p.samples_per_second / 1e6
            ));
        }
    };
    let result = render(&ctx, settings, &cancel, &report).map_err(anyhow::Error::msg)?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }

    let mut info = ImageInfo::default();
    let a = &mut info.attributes;
    a.push(("halfway/spp".into(), AttrValue::Int(result.spp as i32)));
    a.push((
        "halfway/integrator".into(),
        AttrValue::Text(settings.integrator.name().into()),
    ));
    a.push((
        "halfway/weights".into(),
        AttrValue::Text(settings.weights.name().into()),
    ));
    if let Some(l) = camera.lens {
        a.push(("halfway/aperture".into(), AttrValue::Float(2.0 * l.radius)));
        a.push((
            "halfway/focusDistance".into(),
            AttrValue::Float(l.focus_distance),
        ));
    }
    a.push((
        "halfway/brdf".into(),
        AttrValue::Text(scene.brdf.name().into()),
    ));
    a.push((
        "halfway/sampler".into(),
        AttrValue::Text(settings.sampler.name().into()),
    ));
    a.push(("halfway/seed".into(), AttrValue::Int(settings.seed as i32)));
    a.push((
        "halfway/renderTime".into(),
        AttrValue::Float(result.elapsed.as_secs_f32()),
    ));
    a.push((
        "halfway/version".into(),
        AttrValue::Text(concat!(env!("CARGO_PKG_VERSION"), " ", env!("HALFWAY_COMMIT")).into()),
    ));
    a.push((
        "halfway/backend".into(),
        AttrValue::Text(accel.query.backend_name().into()),
    ));
    a.push((
        "halfway/rejectedSamples".into(),
        AttrValue::Int(result.rejected_samples.min(i32::MAX as u64) as i32),
    ));
    for (name, n) in [
        ("halfway/raysCamera", result.rays.camera),
        ("halfway/raysExtension", result.rays.extension),
        ("halfway/raysShadow", result.rays.shadow),
    ] {
        // EXR has no 64-bit integer attribute; a float keeps the magnitude.
        a.push((name.into(), AttrValue::Float(n as f32)));
    }
    a.push((
        "halfway/interrupted".into(),
        AttrValue::Text(result.interrupted.to_string()),
    ));
    // A path that fails now, after the render, must not lose it: the image is
    // rescued to another file, named in the error.
    let mut write_errors = Vec::new();
    let mut rescued: Option<Result<PathBuf, String>> = None;
    for o in &outputs.images {
        let written = film::write_image(
            o,
            result.width,
            result.height,
            &result.pixels,
            &info,
            outputs.exposure,
        );
        if let Err(e) = written {
            let saved = rescued.get_or_insert_with(|| {
                film::write_rescue_image(o, result.width, result.height, &result.pixels, &info)
                    .map_err(|errors| {
                        let all: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
                        all.join("; ")
                    })
            });
            write_errors.push(match saved {
                Ok(p) => format!("{e}; the render is saved in {} instead", p.display()),
                Err(why) => format!("{e}; the render could not be saved elsewhere either ({why})"),
            });
        }
    }
    if let (Some(dir), Some(sf)) = (&outputs.strategies, &result.strategies) {
        write_strategy_images(dir, sf, result.spp, &info)?;
    }
    if verbose {
        let secs = result.elapsed.as_secs_f64().max(1e-9);
        let names: Vec<String> = outputs
            .images
            .iter()
            .map(|o| o.display().to_string())
            .collect();
        eprintln!(
            "halfway: {}{}×{}, {} spp in {:.2} s, {:.2} Mrays/s ({} camera, {} extension, {} shadow), {} rejected samples → {}",
            if result.interrupted { "INTERRUPTED: " } else { "" },
            result.width,
            result.height,
            result.spp,
            secs,
            result.rays.total() as f64 / secs / 1e6,
            result.rays.camera,
            result.rays.extension,
            result.rays.shadow,
            result.rejected_samples,
            names.join(", ")
        );
    }
    if verbose {
        let samples = result.spp as f64 * result.width as f64 * result.height as f64;
        eprintln!(
            "halfway: {:.2} rays per sample ({:.2} camera, {:.2} extension, {:.2} shadow)",
            result.rays.total() as f64 / samples.max(1.0),
            result.rays.camera as f64 / samples.max(1.0),
            result.rays.extension as f64 / samples.max(1.0),
            result.rays.shadow as f64 / samples.max(1.0),
        );
    }
    if verbose {
        let mib = |b: f64| b / (1u64 << 20) as f64;
        eprintln!(
            "halfway: memory: film {:.1} MiB, {} {}, splats at most {:.1} MiB a pass, walks {:.1} KiB a thread; peak resident {}",
            mib(film::Film::bytes_needed(result.width, result.height) as f64),
            accel.query.backend_name(),
            accel
                .memory_bytes
                .map(|b| format!("{:.1} MiB", mib(b as f64)))
                .unwrap_or_else(|| "(size not reported)".into()),
            mib(result.peak_splat_bytes as f64),
            result.peak_scratch_bytes as f64 / 1024.0,
            halfway::bench::peak_memory_bytes()
                .map(|b| format!("{:.1} MiB", mib(b as f64)))
                .unwrap_or_else(|| "unknown".into())
        );
    }
    if outputs.time_rays {
        let r = &result.rays;
        let overhead = accel::timed::timer_overhead_ns();
        let closest = (r.closest_ns as f64 - overhead * (r.camera + r.extension) as f64).max(0.0);
        let any = (r.any_ns as f64 - overhead * r.shadow as f64).max(0.0);
        // The clock reads themselves are not the renderer's work.
        let busy = (r.busy_ns as f64 - overhead * r.total() as f64).max(1.0);
        eprintln!(
            "halfway: worker time {:.2} s: closest-hit queries {:.1}% ({:.0} ns each), shadow queries {:.1}% ({:.0} ns each), the rest {:.1}% (timer overhead {overhead:.0} ns per query subtracted)",
            busy / 1e9,
            100.0 * closest / busy,
            closest / ((r.camera + r.extension) as f64).max(1.0),
            100.0 * any / busy,
            any / (r.shadow as f64).max(1.0),
            100.0 * (busy - closest - any) / busy,
        );
    }
    if result.spp == 0 {
        bail!("no samples were taken; nothing written");
    }
    if !write_errors.is_empty() {
        bail!("{}", write_errors.join("\n"));
    }
    Ok(())
}

/// One EXR per strategy (s, t), weighted and unweighted.
fn write_strategy_images(
    dir: &Path,
    sf: &halfway::film::StrategyFilm,
    spp: u32,
    info: &ImageInfo,
) -> Result<()> {
    for n in 2..=sf.depth as usize + 2 {
        for t in 1..=n {
            let s = n - t;
            let k = halfway::integrator::bdpt::strategy_index(s, t);
            for weighted in [true, false] {
                let name = if weighted {
                    format!("s{s}_t{t}.exr")
                } else {
                    format!("s{s}_t{t}_unweighted.exr")
                };
                let mut info = info.clone();
                info.attributes.push((
                    "halfway/strategy".into(),
                    AttrValue::Text(format!("{s},{t}")),
                ));
                info.attributes.push((
                    "halfway/weighted".into(),
                    AttrValue::Text(weighted.to_string()),
                ));
                film::write_image(
                    &dir.join(name),
                    sf.width,
                    sf.height,
                    &sf.image(k, weighted, spp),
                    &info,
                    0.0,
                )?;
            }
        }
    }
    Ok(())
}

fn make_bar(settings: &RenderSettings) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(settings.spp.unwrap_or(1) as u64);
    let style = indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} ETA {eta}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

/// Fails early when the output's folder does not exist or cannot be written.
fn check_writable(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: cannot write: folder {} does not exist",
            path.display(),
            dir.display()
        );
    }
    let probe = dir.join(format!(".halfway-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("{}: cannot write into {}", path.display(), dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    if path.is_dir() {
        bail!("{}: cannot write: it is a folder", path.display());
    }
    Ok(())
}

fn compare(image: &Path, reference: &Path) -> Result<()> {
    let (w, h, a) = film::read_exr(image).map_err(anyhow::Error::msg)?;
    let (rw, rh, b) = film::read_exr(reference).map_err(anyhow::Error::msg)?;
    if (w, h) != (rw, rh) {
        bail!(
            "{}: {w}×{h} does not match the reference {} ({rw}×{rh})",
            image.display(),
            reference.display()
        );
    }
    let mean = |v: &[[f32; 3]]| {
        let mut m = [0f64; 3];
        for p in v {
            for c in 0..3 {
                m[c] += p[c] as f64 / v.len() as f64;
            }
        }
        m
    };
    let (ma, mb) = (mean(&a), mean(&b));
    let nonfinite = a.iter().flatten().filter(|v| !v.is_finite()).count();
    let mut out = format!("relMSE {:.6}\n", halfway::stats::rel_mse(&a, &b));
    out += &format!("RMSE   {:.6}\n", halfway::stats::rmse(&a, &b));
    out += &format!(
        "mean   [{:.5}, {:.5}, {:.5}] (reference [{:.5}, {:.5}, {:.5}])\n",
        ma[0], ma[1], ma[2], mb[0], mb[1], mb[2]
    );
    out += &format!("non-finite values {nonfinite}\n");
    emit(&out)
}

fn halfway_bench_rays(
    triangles: &[u32],
    rays: u32,
    threads: &[usize],
    rounds: usize,
) -> Result<()> {
    let threads = if threads.is_empty() {
        vec![
            1,
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
        ]
    } else {
        threads.to_vec()
    };
    emit(&halfway::accel::bench::run(
        triangles, rays, &threads, rounds,
    ))
}

/// The bench command's settings besides its plan.
struct BenchOptions {
    reference: String,
    reference_spp: u32,
    out: PathBuf,
    width: Option<u32>,
    height: Option<u32>,
    camera: Option<usize>,
    crop: Option<Crop>,
    exposure: f32,
    raw_embree: bool,
    verbose: bool,
}

/// A file name for a configuration at a budget: `pt-power_4s_r0.exr`.
fn run_file_name(run: &Run) -> String {
    let budget = match run.budget {
        Budget::Seconds(s) => format!("{s}s"),
        Budget::SamplesPerPixel(n) => format!("{n}spp"),
    };
    format!("{}_{budget}_r{}.exr", run.config.file_stem(), run.repeat)
}

fn bench_cmd(args: &SceneArgs, plan: &Plan, opts: &BenchOptions) -> Result<()> {
    let out = &opts.out;
    std::fs::create_dir_all(out.join("images"))
        .with_context(|| format!("--out {}: cannot create it", out.display()))?;
    for f in ["runs.csv", "images/probe.exr"] {
        check_writable(&out.join(f))?;
    }
    if opts.raw_embree && !cfg!(feature = "embree") {
        bail!("--raw-embree: this build has no Embree backend (rebuild with --features embree)");
    }
    let backend = backend(args.accel)?;
    let load_start = std::time::Instant::now();
    let scene = load(args)?;
    let load_seconds = load_start.elapsed().as_secs_f64();
    let verbose = opts.verbose;
    for w in &scene.warnings {
        if verbose {
            eprintln!("halfway: warning: {}: {w}", scene.source.display());
        }
    }
    let width = opts.width.or(if opts.height.is_none() {
        Some(256)
    } else {
        None
    });
    let camera = choose_camera(&scene, opts.camera, width, opts.height, verbose)?;
    let (w, h) = (camera.width, camera.height);
    let crop = opts.crop.unwrap_or_else(|| Crop::centre(w, h));
    if !crop.fits(w, h) {
        bail!(
            "--crop {},{},{},{}: outside the {w}×{h} image",
            crop.x,
            crop.y,
            crop.width,
            crop.height
        );
    }
    let lights = Lights::build(&scene);
    let accel = accel::build(&scene, backend)?;
    let ctx = RenderContext::new(&scene, accel.query.as_ref(), &lights, &camera);
    let cancel = interrupt_flag();
    let (reference, reference_desc, reference_noise) = if opts.reference == "auto" {
        auto_reference(&ctx, plan, opts, &cancel)?
    } else {
        let path = Path::new(&opts.reference);
        let (rw, rh, px) = film::read_exr(path).map_err(anyhow::Error::msg)?;
        if (rw, rh) != (w, h) {
            bail!(
                "{}: the reference is {rw}×{rh}, the bench renders {w}×{h} (set --width and --height to match)",
                path.display()
            );
        }
        if px.iter().flatten().any(|v| !v.is_finite()) {
            bail!("{}: the reference has non-finite pixels", path.display());
        }
        // A reference made by benches/merge_reference.py (or an auto one) records its
        // own noise.
        (px, path.display().to_string(), noise_attribute(path))
    };
    let setup = halfway::bench::Setup {
        scene: scene.source.display().to_string(),
        width: w,
        height: h,
        backend: accel.query.backend_name().into(),
        triangles: scene.geometry.triangle_count(),
        threads: if plan.threads == 0 {
            rayon::current_num_threads()
        } else {
            plan.threads
        },
        load_seconds,
        build_seconds: accel.build_time.as_secs_f64(),
        reference: reference_desc,
        reference_noise,
        peak_memory_bytes: None,
    };
    if verbose {
        eprintln!(
            "halfway: bench: {}, {w}×{h}, {} triangles, {} backend (built in {:.3} s), loaded in {:.3} s, {} threads; {} runs",
            setup.scene,
            setup.triangles,
            setup.backend,
            setup.build_seconds,
            setup.load_seconds,
            setup.threads,
            plan.run_count()
        );
    }
    // The ceiling: each configuration's queries, recorded before the timed runs, are
    // replayed through raw Embree right after each of its runs.
    let mut replay = None;
    if opts.raw_embree {
        let mut queries = Vec::with_capacity(plan.configs.len());
        for &config in &plan.configs {
            if verbose {
                eprintln!(
                    "halfway: bench: recording {}'s ray queries for raw Embree",
                    config.label()
                );
            }
            queries.push(
                halfway::bench::record_queries(&ctx, plan, config, &cancel)
                    .map_err(anyhow::Error::msg)?,
            );
        }
        let raw = RawReplay::new(&scene.geometry).map_err(anyhow::Error::msg)?;
        replay = Some((raw, queries));
    }
    let mut raw_after: Vec<Vec<RawRate>> = vec![Vec::new(); plan.configs.len()];
    let last_budget = plan.budgets.len() - 1;
    let mut crops: Vec<(String, Vec<[f32; 3]>)> = Vec::new();
    let mut done = 0usize;
    let mut on_run = |run: &Run,
                      result: &halfway::render::RenderResult|
     -> std::result::Result<(), String> {
        done += 1;
        let mut paired = String::new();
        if let Some((raw, queries)) = &replay {
            let k = plan
                .configs
                .iter()
                .position(|c| *c == run.config)
                .expect("a run of the plan's configurations");
            let threads = run.config.threads.unwrap_or(plan.threads);
            let rate = raw.rate(&queries[k].0, &queries[k].1, threads);
            paired = format!(
                ", {:.2} of raw Embree's {:.2} Mrays/s right after",
                halfway::bench::Ceiling::share_of(run, &rate),
                rate.mixed / 1e6
            );
            raw_after[k].push(rate);
        }
        let mut info = ImageInfo::default();
        info.attributes
            .push(("halfway/spp".into(), AttrValue::Int(run.spp as i32)));
        info.attributes
            .push(("halfway/config".into(), AttrValue::Text(run.config.label())));
        info.attributes
            .push(("halfway/seed".into(), AttrValue::Int(run.seed as i32)));
        info.attributes.push((
            "halfway/renderTime".into(),
            AttrValue::Float(run.seconds as f32),
        ));
        let path = out.join("images").join(run_file_name(run));
        film::write_image(&path, w, h, &result.pixels, &info, 0.0).map_err(|e| e.to_string())?;
        if run.budget_index == last_budget && run.repeat == 0 {
            crops.push((
                format!(
                    "{}, {}\nrelMSE {:.4} ({} spp)",
                    run.config.label(),
                    run.budget.label(),
                    run.rel_mse,
                    run.spp
                ),
                result.pixels.clone(),
            ));
        }
        if verbose {
            eprintln!(
                "halfway: bench [{done}/{}] {} at {} (repeat {}): {} spp in {:.2} s, {:.2} Mrays/s{paired}, relMSE {:.5}, efficiency {:.2}",
                plan.run_count(),
                run.config.label(),
                run.budget.label(),
                run.repeat + 1,
                run.spp,
                run.seconds,
                run.mrays_per_second(),
                run.rel_mse,
                run.efficiency()
            );
        }
        Ok(())
    };
    let (runs, interrupted) =
        halfway::bench::run_plan(&ctx, plan, &reference, &cancel, &mut on_run)
            .map_err(anyhow::Error::msg)?;
    let mut ceilings = Vec::new();
    if let Some((_, queries)) = &replay {
        for (k, &config) in plan.configs.iter().enumerate() {
            let mine: Vec<&Run> = runs.iter().filter(|r| r.config == config).collect();
            // A configuration an interrupted bench never reached has nothing to report
            // (a run in flight is dropped before `on_run`, so it has no replay either).
            if mine.is_empty() {
                continue;
            }
            ceilings.push(halfway::bench::Ceiling::new(
                config,
                [queries[k].0.len(), queries[k].1.len()],
                &mine,
                &raw_after[k],
            ));
        }
    }
    let setup = halfway::bench::Setup {
        peak_memory_bytes: halfway::bench::peak_memory_bytes(),
        ..setup
    };
    let write = |name: &str, bytes: &[u8]| -> Result<()> {
        film::write_atomically(&out.join(name), bytes)?;
        Ok(())
    };
    write(
        "runs.csv",
        halfway::bench::runs_csv(&setup, &runs).as_bytes(),
    )?;
    write(
        "bench.json",
        halfway::bench::report_json(&setup, plan, &runs, &ceilings, interrupted).as_bytes(),
    )?;
    let summaries = halfway::bench::summarize(&runs);
    let title = format!(
        "{} ({w}×{h}, {})",
        scene
            .source
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        setup.backend
    );
    if !summaries.is_empty() {
        write(
            "error.png",
            &halfway::bench::plot::error_plot(&summaries, &title).map_err(anyhow::Error::msg)?,
        )?;
    }
    if !crops.is_empty() {
        let mut panels: Vec<Panel> = crops
            .iter()
            .map(|(label, px)| Panel {
                label: label.clone(),
                pixels: px,
            })
            .collect();
        panels.push(Panel {
            label: "reference".into(),
            pixels: &reference,
        });
        write(
            "crops.png",
            &halfway::bench::plot::side_by_side(&panels, w, crop, opts.exposure)
                .map_err(anyhow::Error::msg)?,
        )?;
    }
    let mut text = halfway::bench::summary_table(&summaries);
    if !ceilings.is_empty() {
        text += "\n";
        text += &halfway::bench::ceiling_table(&ceilings);
    }
    if let Some(n) = setup.reference_noise {
        text += &format!("\nreference noise: relMSE {n:.2e} (in every figure above)\n");
    }
    emit(&text)?;
    if verbose {
        eprintln!(
            "halfway: bench: {}{} runs → {} (runs.csv, bench.json, error.png, crops.png, images/)",
            if interrupted { "INTERRUPTED: " } else { "" },
            runs.len(),
            out.display()
        );
    }
    Ok(())
}

/// The relMSE a reference's own noise adds, where its header records it.
fn noise_attribute(path: &Path) -> Option<f64> {
    film::read_exr_attributes(path)
        .ok()?
        .into_iter()
        .find(|(k, _)| k == "halfway/noiseRelMSE")
        .and_then(|(_, v)| v.parse::<f64>().ok())
}

/// A reference for `--reference auto`: read from the output folder when an earlier run
/// made it for the same scene file, geometry, image, model and sample count, else
/// rendered with bdpt/power (every strategy, the best-weighted configuration) and kept.
/// Returns the pixels, what they are, and their noise (the relMSE they add).
fn auto_reference(
    ctx: &RenderContext,
    plan: &Plan,
    opts: &BenchOptions,
    cancel: &AtomicBool,
) -> Result<(Vec<[f32; 3]>, String, Option<f64>)> {
    use std::hash::{Hash, Hasher};
    let scene = ctx.scene;
    let camera = ctx.camera;
    let bytes = std::fs::read(&scene.source)
        .with_context(|| format!("{}: cannot read", scene.source.display()))?;
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    bytes.hash(&mut hasher);
    for p in &scene.geometry.positions {
        p.to_array().map(f32::to_bits).hash(&mut hasher);
    }
    (camera.width, camera.height, opts.camera, opts.reference_spp).hash(&mut hasher);
    (scene.brdf.name(), plan.max_depth, env!("HALFWAY_COMMIT")).hash(&mut hasher);
    let path = opts
        .out
        .join(format!("reference-auto-{:016x}.exr", hasher.finish()));
    let what = format!(
        "auto: {} spp of bdpt/power, {}",
        opts.reference_spp,
        path.display()
    );
    if path.is_file() {
        let (rw, rh, px) = film::read_exr(&path).map_err(anyhow::Error::msg)?;
        if (rw, rh) == (camera.width, camera.height) {
            let noise = noise_attribute(&path);
            if opts.verbose {
                eprintln!("halfway: bench: reference: {what} (cached by an earlier run)");
            }
            return Ok((px, what, noise));
        }
    }
    if opts.verbose {
        eprintln!(
            "halfway: bench: reference: rendering {} spp of bdpt/power at {}×{} (kept as {})",
            opts.reference_spp,
            camera.width,
            camera.height,
            path.display()
        );
    }
    let best = Config {
        integrator: IntegratorKind::Bdpt,
        weights: Weights::Power,
        threads: None,
    };
    let settings = RenderSettings {
        // Stratified whatever --sampler says: the cache key does not name a sampler.
        sampler: SamplerKind::Stratified,
        ..plan.settings(
            best,
            Budget::SamplesPerPixel(opts.reference_spp),
            // Far from the runs' seeds, which count up from --seed.
            plan.seed.wrapping_add(0x9e37_79b9),
        )
    };
    let bar = (opts.verbose && std::io::stderr().is_terminal()).then(|| make_bar(&settings));
    let report = |p: &Progress| {
        if let Some(bar) = &bar {
            bar.set_position(p.spp_done as u64);
        }
    };
    let result = render(ctx, &settings, cancel, &report).map_err(anyhow::Error::msg)?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    if result.interrupted {
        bail!("interrupted while rendering the reference; nothing measured");
    }
    let noise = halfway::bench::reference_noise(&result.pixels, &result.variance);
    let mut info = ImageInfo::default();
    info.attributes
        .push(("halfway/spp".into(), AttrValue::Int(result.spp as i32)));
    info.attributes.push((
        "halfway/noiseRelMSE".into(),
        AttrValue::Text(format!("{noise:e}")),
    ));
    film::write_image(
        &path,
        result.width,
        result.height,
        &result.pixels,
        &info,
        0.0,
    )?;
    if opts.verbose {
        eprintln!(
            "halfway: bench: reference rendered in {:.1} s; its noise adds relMSE {noise:.2e}",
            result.elapsed.as_secs_f64()
        );
    }
    Ok((result.pixels, what, Some(noise)))
}
