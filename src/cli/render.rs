//! `halfway render`: one image of a scene, with a progress bar, a summary, and every
//! output checked before the render and rescued after it if it fails.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use halfway::accel;
use halfway::camera;
use halfway::film::{self, Film, StrategyFilm};
use halfway::integrator::{Background, RenderContext};
use halfway::parts;
use halfway::render::{image_info, render, Progress, RenderResult, RenderSettings};

use super::SceneArgs;

/// Where a render goes.
pub struct Outputs {
    pub images: Vec<PathBuf>,
    /// The folder for --write-strategies.
    pub strategies: Option<PathBuf>,
    /// How the PNGs show the radiance (--exposure, --tonemap).
    pub display: film::Display,
    /// Report where the time goes (--time-rays).
    pub time_rays: bool,
}

/// The view: the glTF camera, the image size, the thin lens.
pub struct View {
    pub camera: Option<usize>,
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub aperture: Option<f32>,
    pub focus_distance: Option<f32>,
    /// What camera rays that leave the scene show.
    pub background: Background,
}

/// Which of the whole render's samples this render takes (`--part`, `--samples`).
#[derive(Clone, Copy, Debug)]
pub struct Split {
    pub first: u32,
    /// How many (a maximum under --time); None: --spp's or the default.
    pub count: Option<u32>,
}

/// The sample slice of `--part K/N` or `--samples FIRST..END` of a render of `spp`,
/// or the whole render.
pub fn split_samples(
    part: Option<(u32, u32)>,
    samples: Option<(u32, u32)>,
    spp: Option<u32>,
    write_strategies: &Option<PathBuf>,
) -> Result<Split> {
    let range = match (part, samples) {
        (None, None) => {
            return Ok(Split {
                first: 0,
                count: None,
            })
        }
        (Some((k, n)), _) => {
            let Some(spp) = spp else {
                bail!("--part {k}/{n} needs --spp, the whole render's samples per pixel");
            };
            let (a, b) = halfway::parts::part_range(k, n, spp);
            if a == b {
                bail!("--part {k}/{n} of {spp} samples per pixel holds no sample (fewer samples than parts)");
            }
            (a, b)
        }
        (None, Some((a, b))) => {
            let Some(spp) = spp else {
                bail!("--samples {a}..{b} needs --spp, the whole render's samples per pixel");
            };
            if b > spp {
                bail!("--samples {a}..{b} reaches beyond --spp {spp}");
            }
            (a, b)
        }
    };
    if write_strategies.is_some() {
        bail!("--write-strategies renders whole images only, not --part or --samples");
    }
    Ok(Split {
        first: range.0,
        count: Some(range.1 - range.0),
    })
}

pub fn run(
    args: &SceneArgs,
    outputs: &Outputs,
    view: &View,
    settings: &RenderSettings,
    quiet: bool,
) -> Result<()> {
    // Check outputs before the render, so a typo does not cost the render.
    let split = settings.first_sample > 0
        || matches!((settings.spp, settings.sampler_spp), (Some(n), Some(total)) if n < total);
    for o in &outputs.images {
        let format = film::output_format(o)?;
        if split && format != film::OutputFormat::Exr {
            bail!(
                "{}: a part of a render (--part, --samples) is written as .exr, for `halfway merge`",
                o.display()
            );
        }
        film::check_writable(o)?;
    }
    if let Some(dir) = &outputs.strategies {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--write-strategies {}: cannot create it", dir.display()))?;
        film::check_writable(&dir.join("s0_t2.exr"))?;
    }
    let backend = args.backend()?;
    let scene = args.load()?;
    let verbose = !quiet;
    super::print_warnings(&scene, verbose);
    let camera = super::choose_camera(&scene, view.camera, view.width, view.height, verbose)?;
    let (w, h) = (camera.width, camera.height);
    if let Some(depth) = settings.record_strategies {
        StrategyFilm::check_size(
            w,
            h,
            depth,
            matches!(
                settings.integrator,
                halfway::integrator::IntegratorKind::Vcm
                    | halfway::integrator::IntegratorKind::Auto
            ),
        )?;
    }
    let lights = args.lights(&scene, verbose)?;
    let accel = accel::build(&scene, backend)?;
    let camera = with_lens(camera, view, accel.query.as_ref(), &scene, verbose)?;
    let timed = accel::timed::TimedQuery(accel.query.as_ref());
    let query: &dyn accel::RayQuery = if outputs.time_rays {
        &timed
    } else {
        accel.query.as_ref()
    };
    let ctx = RenderContext::new(&scene, query, &lights, &camera).with_background(view.background);

    let cancel = super::interrupt_flag();
    let bar = super::progress_bar(verbose, settings.spp.unwrap_or(1) as u64);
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

    let backend_name = accel.query.backend_name();
    let mut info = image_info(settings, &result, &camera, scene.brdf, backend_name);
    // Every EXR says which samples it holds and what determined them: any render, or
    // any part of one, can be merged with the others of the same render.
    let sampler_spp = settings.sampler_spp.or(settings.spp).unwrap_or(16);
    let fingerprint = parts::fingerprint(&parts::FingerprintInputs {
        scene: &scene,
        camera: &camera,
        settings,
        sampler_spp,
        environment: lights.environment.as_ref(),
        light_choice: args.light_choice.name(),
        background: view.background,
    });
    let taken = parts::SampleRanges::new(result.first_sample, result.first_sample + result.spp);
    parts::annotate(&mut info, &taken, &fingerprint, sampler_spp);
    // Over a transparent background the images carry the coverage as alpha.
    let picture = film::Picture {
        width: result.width,
        height: result.height,
        pixels: &result.pixels,
        alpha: (view.background == Background::Transparent).then_some(&result.coverage[..]),
    };
    let write_errors =
        film::write_images_or_rescue(&outputs.images, picture, &info, outputs.display);
    if let (Some(dir), Some(sf)) = (&outputs.strategies, &result.strategies) {
        sf.write_images(dir, result.spp, &info)?;
    }
    if verbose {
        print_summary(&result, outputs, backend_name, accel.memory_bytes);
        if let Some(env) = &lights.environment {
            eprintln!("halfway: environment: {}", env.describe());
        }
    }
    if outputs.time_rays {
        print_ray_times(&result);
    }
    if result.spp == 0 {
        bail!("no samples were taken; nothing written");
    }
    if !write_errors.is_empty() {
        bail!("{}", write_errors.join("\n"));
    }
    Ok(())
}

/// The camera with the thin lens asked for. Without `--focus-distance` it focuses on
/// the first surface the image centre sees (or the scene's centre when it sees none).
fn with_lens(
    camera: camera::Camera,
    view: &View,
    accel: &dyn accel::RayQuery,
    scene: &halfway::scene::Scene,
    verbose: bool,
) -> Result<camera::Camera> {
    let aperture = view.aperture.unwrap_or(0.0);
    if aperture == 0.0 {
        return match view.focus_distance {
            Some(f) => {
                // Still refused when it cannot mean a distance.
                let pinhole = camera.with_lens(0.0, f).map_err(anyhow::Error::msg)?;
                super::note(verbose, "--focus-distance has no effect without --aperture");
                Ok(pinhole)
            }
            None => Ok(camera),
        };
    }
    let focus = match view.focus_distance {
        Some(f) => f,
        None => {
            let f = camera.autofocus_distance(accel, &scene.bounds());
            super::note(
                verbose,
                &format!("focusing at {f:.3} m (the image centre's first surface); set --focus-distance to choose"),
            );
            f
        }
    };
    camera
        .with_lens(aperture, focus)
        .map_err(anyhow::Error::msg)
}

/// The summary lines: time, rays by kind, rays per sample, memory.
fn print_summary(
    result: &RenderResult,
    outputs: &Outputs,
    backend: &str,
    accel_bytes: Option<usize>,
) {
    let secs = result.elapsed.as_secs_f64().max(1e-9);
    let names: Vec<String> = outputs
        .images
        .iter()
        .map(|o| o.display().to_string())
        .collect();
    let rays = &result.rays;
    eprintln!(
        "halfway: {}{}×{}, {} spp in {:.2} s, {:.2} Mrays/s ({} camera, {} extension, {} shadow), {} rejected samples → {}",
        if result.interrupted { "INTERRUPTED: " } else { "" },
        result.width,
        result.height,
        result.spp,
        secs,
        rays.total() as f64 / secs / 1e6,
        rays.camera,
        rays.extension,
        rays.shadow,
        result.rejected_samples,
        names.join(", ")
    );
    if let Some(p) = result.pooled {
        let merging = if p.radius > 0.0 {
            format!(", merging within {:.4} (first pass)", p.radius)
        } else {
            String::new()
        };
        eprintln!(
            "halfway: pooled: {} light subpaths a pass, {:.2} joinable vertices each{merging}",
            p.light_paths, p.joinable_per_path
        );
    }
    if let Some(a) = &result.auto {
        eprintln!(
            "halfway: auto: {}",
            halfway::render::auto_line(a, result.elapsed.as_secs_f64())
        );
    }
    let samples = (result.spp as f64 * result.width as f64 * result.height as f64).max(1.0);
    eprintln!(
        "halfway: {:.2} rays per sample ({:.2} camera, {:.2} extension, {:.2} shadow)",
        rays.total() as f64 / samples,
        rays.camera as f64 / samples,
        rays.extension as f64 / samples,
        rays.shadow as f64 / samples,
    );
    let mib = |b: f64| b / (1u64 << 20) as f64;
    eprintln!(
        "halfway: memory: film {:.1} MiB, {} {}, splats at most {:.1} MiB a pass, walks {:.1} KiB a thread; peak resident {}",
        mib(Film::bytes_needed(result.width, result.height) as f64),
        backend,
        accel_bytes
            .map(|b| format!("{:.1} MiB", mib(b as f64)))
            .unwrap_or_else(|| "(size not reported)".into()),
        mib(result.peak_splat_bytes as f64),
        result.peak_scratch_bytes as f64 / 1024.0,
        halfway::bench::peak_memory_bytes()
            .map(|b| format!("{:.1} MiB", mib(b as f64)))
            .unwrap_or_else(|| "unknown".into())
    );
}

/// Where the workers' time went (`--time-rays`), the clock reads' own cost subtracted.
fn print_ray_times(result: &RenderResult) {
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
