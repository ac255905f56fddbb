//! `halfway bench`: configurations and budgets against a reference, into a folder of
//! tables, figures and images (`halfway::bench`).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use halfway::accel;
use halfway::bench::plot::Crop;
use halfway::bench::reference::{self, AutoReference};
use halfway::bench::session::{self, Output};
use halfway::bench::{Plan, Setup};
use halfway::integrator::RenderContext;
use halfway::render::Progress;

use super::SceneArgs;

/// The bench command's settings besides its plan.
pub struct BenchOptions {
    /// A reference file, or `auto`.
    pub reference: String,
    pub reference_spp: u32,
    pub out: PathBuf,
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub camera: Option<usize>,
    pub crop: Option<Crop>,
    pub exposure: f32,
    pub raw_embree: bool,
    pub verbose: bool,
}

pub fn run(args: &SceneArgs, plan: &Plan, opts: &BenchOptions) -> Result<()> {
    session::prepare_folder(&opts.out)?;
    if opts.raw_embree && !cfg!(feature = "embree") {
        bail!("--raw-embree: this build has no Embree backend (rebuild with --features embree)");
    }
    let backend = args.backend()?;
    let load_start = std::time::Instant::now();
    let scene = args.load()?;
    let load_seconds = load_start.elapsed().as_secs_f64();
    let verbose = opts.verbose;
    super::print_warnings(&scene, verbose);
    // 256 pixels wide unless a size is given.
    let width = opts.width.or(opts.height.is_none().then_some(256));
    let camera = super::choose_camera(&scene, opts.camera, width, opts.height, verbose)?;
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
    let lights = args.lights(&scene, verbose)?;
    let accel = accel::build(&scene, backend)?;
    let ctx = RenderContext::new(&scene, accel.query.as_ref(), &lights, &camera);
    let cancel = super::interrupt_flag();
    let mut note = |line: &str| {
        if verbose {
            eprintln!("halfway: {line}");
        }
    };
    let reference = if opts.reference == "auto" {
        let bar = super::progress_bar(verbose, opts.reference_spp as u64);
        let progress = |p: &Progress| {
            if let Some(bar) = &bar {
                bar.set_position(p.spp_done as u64);
                // Cleared with the last pass, before the reference's closing note.
                if Some(p.spp_done) == p.spp_target {
                    bar.finish_and_clear();
                }
            }
        };
        let auto = AutoReference {
            spp: opts.reference_spp,
            folder: &opts.out,
            camera_index: opts.camera,
        };
        let got = auto.get(
            &ctx,
            plan,
            &cancel,
            &mut |line| note(&format!("bench: {line}")),
            &progress,
        );
        if let Some(bar) = &bar {
            bar.finish_and_clear();
        }
        got?
    } else {
        reference::read(Path::new(&opts.reference), w, h)?
    };
    let setup = Setup {
        scene: scene.source.display().to_string(),
        width: w,
        height: h,
        backend: accel.query.backend_name().into(),
        triangles: scene.triangle_count(),
        threads: if plan.threads == 0 {
            rayon::current_num_threads()
        } else {
            plan.threads
        },
        load_seconds,
        build_seconds: accel.build_time.as_secs_f64(),
        reference: reference.description.clone(),
        reference_noise: reference.noise,
        peak_memory_bytes: None,
    };
    let output = Output {
        folder: opts.out.clone(),
        crop,
        exposure: opts.exposure,
        raw_embree: opts.raw_embree,
    };
    let outcome = session::run(&ctx, plan, &reference, setup, &output, &cancel, &mut note)?;
    super::emit(&outcome.table)?;
    note(&format!(
        "bench: {}{} runs → {} (runs.csv, bench.json, error.png, crops.png, images/)",
        if outcome.interrupted {
            "INTERRUPTED: "
        } else {
            ""
        },
        outcome.runs.len(),
        opts.out.display()
    ));
    Ok(())
}
