//! One bench from start to finish once the scene, camera and reference are ready: the
//! plan's runs (each image kept), raw Embree's ceiling where asked, and the files of
//! the output folder (runs.csv, bench.json, error.png, crops.png, images/).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use super::plot::{Crop, Panel};
use super::reference::Reference;
use super::{
    ceiling_table, record_queries, report_json, run_plan, runs_csv, summarize, summary_table,
    BenchError, Budget, Ceiling, Plan, Run, Setup,
};
use crate::accel::replay::{RawRate, RawReplay};
use crate::film::{self, AttrValue, ImageInfo};
use crate::integrator::RenderContext;
use crate::render::RenderResult;

/// Where the bench writes, and how crops.png is cut and exposed.
pub struct Output {
    pub folder: PathBuf,
    pub crop: Crop,
    pub exposure: f32,
    /// Record each configuration's queries and replay them through raw Embree after
    /// each of its runs.
    pub raw_embree: bool,
}

/// What a finished (or interrupted) bench measured.
pub struct Outcome {
    pub runs: Vec<Run>,
    pub interrupted: bool,
    /// The summary table (and ceiling table), as printed.
    pub table: String,
}

/// Fails before any rendering when the output folder cannot take the bench's files.
pub fn prepare_folder(folder: &Path) -> Result<(), BenchError> {
    std::fs::create_dir_all(folder.join("images")).map_err(|source| BenchError::Folder {
        folder: folder.to_path_buf(),
        source,
    })?;
    for f in ["runs.csv", "images/probe.exr"] {
        film::check_writable(&folder.join(f))?;
    }
    Ok(())
}

/// A file name for a configuration at a budget: `pt-power_4s_r0.exr`.
pub fn run_file_name(run: &Run) -> String {
    let budget = match run.budget {
        Budget::Seconds(s) => format!("{s}s"),
        Budget::SamplesPerPixel(n) => format!("{n}spp"),
    };
    format!("{}_{budget}_r{}.exr", run.config.file_stem(), run.repeat)
}

/// Runs `plan` against `reference` and writes the output folder. `note` hears one
/// line per step and per run.
pub fn run(
    ctx: &RenderContext,
    plan: &Plan,
    reference: &Reference,
    setup: Setup,
    out: &Output,
    cancel: &AtomicBool,
    note: &mut dyn FnMut(&str),
) -> Result<Outcome, BenchError> {
    let (w, h) = (setup.width, setup.height);
    note(&format!(
        "bench: {}, {w}×{h}, {} triangles, {} backend (built in {:.3} s), loaded in {:.3} s, {} threads; {} runs",
        setup.scene,
        setup.triangles,
        setup.backend,
        setup.build_seconds,
        setup.load_seconds,
        setup.threads,
        plan.run_count()
    ));
    // The ceiling: each configuration's queries, recorded before the timed runs, are
    // replayed through raw Embree right after each of its runs.
    let mut replay = None;
    if out.raw_embree {
        let mut queries = Vec::with_capacity(plan.configs.len());
        for &config in &plan.configs {
            note(&format!(
                "bench: recording {}'s ray queries for raw Embree",
                config.label()
            ));
            queries.push(record_queries(ctx, plan, config, cancel).map_err(BenchError::Render)?);
        }
        let raw = RawReplay::new(&ctx.scene.geometry).map_err(BenchError::Render)?;
        replay = Some((raw, queries));
    }
    let mut raw_after: Vec<Vec<RawRate>> = vec![Vec::new(); plan.configs.len()];
    let last_budget = plan.budgets.len() - 1;
    let mut crops: Vec<(String, Vec<[f32; 3]>)> = Vec::new();
    let mut done = 0usize;
    let mut on_run = |run: &Run, result: &RenderResult| -> Result<(), String> {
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
                Ceiling::share_of(run, &rate),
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
        let path = out.folder.join("images").join(run_file_name(run));
        film::write_image(
            &path,
            film::Picture::opaque(w, h, &result.pixels),
            &info,
            film::Display::default(),
        )
        .map_err(|e| e.to_string())?;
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
        note(&format!(
            "bench [{done}/{}] {} at {} (repeat {}): {} spp in {:.2} s, {:.2} Mrays/s{paired}, relMSE {:.5}, efficiency {:.2}",
            plan.run_count(),
            run.config.label(),
            run.budget.label(),
            run.repeat + 1,
            run.spp,
            run.seconds,
            run.mrays_per_second(),
            run.rel_mse,
            run.efficiency()
        ));
        if let Some(a) = &result.auto {
            note(&format!(
                "bench [{done}/{}] auto: {}",
                plan.run_count(),
                crate::render::auto_line(a, run.seconds)
            ));
        }
        Ok(())
    };
    let (runs, interrupted) =
        run_plan(ctx, plan, &reference.pixels, cancel, &mut on_run).map_err(BenchError::Render)?;
    let mut ceilings = Vec::new();
    if let Some((_, queries)) = &replay {
        for (k, &config) in plan.configs.iter().enumerate() {
            let mine: Vec<&Run> = runs.iter().filter(|r| r.config == config).collect();
            // A configuration an interrupted bench never reached has nothing to report
            // (a run in flight is dropped before `on_run`, so it has no replay either).
            if mine.is_empty() {
                continue;
            }
            ceilings.push(Ceiling::new(
                config,
                [queries[k].0.len(), queries[k].1.len()],
                &mine,
                &raw_after[k],
            ));
        }
    }
    let setup = Setup {
        peak_memory_bytes: super::peak_memory_bytes(),
        ..setup
    };
    let write = |name: &str, bytes: &[u8]| film::write_atomically(&out.folder.join(name), bytes);
    write("runs.csv", runs_csv(&setup, &runs).as_bytes())?;
    write(
        "bench.json",
        report_json(&setup, plan, &runs, &ceilings, interrupted).as_bytes(),
    )?;
    let summaries = summarize(&runs);
    let title = format!(
        "{} ({w}×{h}, {})",
        ctx.scene
            .source
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        setup.backend
    );
    if !summaries.is_empty() {
        write(
            "error.png",
            &super::plot::error_plot(&summaries, &title).map_err(BenchError::Plot)?,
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
            pixels: &reference.pixels,
        });
        write(
            "crops.png",
            &super::plot::side_by_side(&panels, w, out.crop, out.exposure)
                .map_err(BenchError::Plot)?,
        )?;
    }
    let mut table = summary_table(&summaries);
    if !ceilings.is_empty() {
        table += "\n";
        table += &ceiling_table(&ceilings);
    }
    if let Some(n) = setup.reference_noise {
        table += &format!("\nreference noise: relMSE {n:.2e} (in every figure above)\n");
    }
    let e = &plan.estimator;
    if !e.is_paper() || e.merge_radius.is_some() {
        table += &format!(
            "bdpt and vcm: {} light subpaths per pixel sample, joins {}\n",
            e.light_paths,
            e.joins.map_or("all".into(), |n| n.to_string())
        );
    }
    Ok(Outcome {
        runs,
        interrupted,
        table,
    })
}
