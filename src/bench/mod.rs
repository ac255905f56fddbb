//! `halfway bench`: renders one scene under several configurations (integrator and
//! weights) and budgets (seconds or samples per pixel), and measures each image against
//! a reference: relMSE, RMSE, rays by kind (camera, extension, shadow, as the paper's
//! Table 1 counts them) and Monte Carlo efficiency 1/(relMSE·time). This module runs
//! and measures the plan and writes the tables; `reference` gets the image to measure
//! against, `session` runs a whole bench and writes its folder, `plot` draws the
//! figures.

pub mod plot;
pub mod reference;
pub mod session;

use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::accel::replay::Queries;
use crate::integrator::{IntegratorKind, RayStats, RenderContext, Weights};
use crate::render::{render, Progress, RenderResult, RenderSettings};
use crate::sampler::SamplerKind;
use crate::stats::{rel_mse, rmse};

/// One way of rendering: which strategies exist, how they are weighted, and on how
/// many threads (None: the plan's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    pub integrator: IntegratorKind,
    pub weights: Weights,
    pub threads: Option<usize>,
}

impl Config {
    /// `pt/power`, `bdpt/paper`; light tracing has one strategy, so no weights: `lt`;
    /// with a thread count of its own, `pt/power ×1`.
    pub fn label(&self) -> String {
        let base = match self.integrator {
            IntegratorKind::Lt => "lt".into(),
            i => format!("{}/{}", i.name(), self.weights.name()),
        };
        match self.threads {
            Some(n) => format!("{base} ×{n}"),
            None => base,
        }
    }

    /// The label as a file name: `pt-power`, `pt-power-1t`.
    pub fn file_stem(&self) -> String {
        let base = self
            .label()
            .split(' ')
            .next()
            .unwrap_or("")
            .replace('/', "-");
        match self.threads {
            Some(n) => format!("{base}-{n}t"),
            None => base,
        }
    }

    /// Every integrator with every weighting (and every thread count, when more than
    /// one is given), in the order given, once each: light tracing does not depend on
    /// the weights and appears once per thread count.
    pub fn cross(
        integrators: &[IntegratorKind],
        weights: &[Weights],
        threads: &[usize],
    ) -> Vec<Config> {
        let threads: Vec<Option<usize>> = if threads.len() > 1 {
            threads.iter().map(|&n| Some(n)).collect()
        } else {
            vec![None]
        };
        let mut out: Vec<Config> = Vec::new();
        for &integrator in integrators {
            for &w in weights {
                for &th in &threads {
                    let c = Config {
                        integrator,
                        weights: w,
                        threads: th,
                    };
                    if !out.iter().any(|o| o.label() == c.label()) {
                        out.push(c);
                    }
                }
            }
        }
        out
    }
}

/// How much each run may spend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// Whole passes until this many seconds are spent.
    Seconds(f64),
    SamplesPerPixel(u32),
}

impl Budget {
    pub fn label(&self) -> String {
        match self {
            Budget::Seconds(s) => format!("{s} s"),
            Budget::SamplesPerPixel(n) => format!("{n} spp"),
        }
    }

    /// The kind and amount as the CSV writes them.
    fn kind_and_value(&self) -> (&'static str, f64) {
        match self {
            Budget::Seconds(s) => ("seconds", *s),
            Budget::SamplesPerPixel(n) => ("spp", *n as f64),
        }
    }
}

/// What to run: every configuration at every budget, `repeats` times with fresh seeds.
#[derive(Clone, Debug)]
pub struct Plan {
    pub configs: Vec<Config>,
    pub budgets: Vec<Budget>,
    pub repeats: u32,
    pub seed: u32,
    pub threads: usize,
    pub sampler: SamplerKind,
    pub max_depth: Option<u32>,
    /// How `bdpt` and `vcm` configurations sample (`--light-paths`, `--joins`,
    /// `--merge-radius`).
    pub estimator: crate::integrator::pool::Estimator,
}

impl Plan {
    pub fn run_count(&self) -> usize {
        self.configs.len() * self.budgets.len() * self.repeats as usize
    }

    /// What one render of `config` within `budget` is asked for.
    pub fn settings(&self, config: Config, budget: Budget, seed: u32) -> RenderSettings {
        RenderSettings {
            spp: match budget {
                Budget::SamplesPerPixel(n) => Some(n),
                Budget::Seconds(_) => None,
            },
            time_budget: match budget {
                Budget::Seconds(s) => Some(Duration::from_secs_f64(s)),
                Budget::SamplesPerPixel(_) => None,
            },
            integrator: config.integrator,
            weights: config.weights,
            sampler: self.sampler,
            max_depth: self.max_depth,
            seed,
            threads: config.threads.unwrap_or(self.threads),
            record_strategies: None,
            first_sample: 0,
            sampler_spp: None,
            estimator: self.estimator,
        }
    }

    /// Independent seeds: a run's image shares no samples with another's.
    fn seed(&self, repeat: u32, budget: usize) -> u32 {
        self.seed
            .wrapping_add(repeat.wrapping_mul(self.budgets.len() as u32))
            .wrapping_add(budget as u32)
    }
}

/// Why a bench could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{file}: cannot read: {source}")]
    Read {
        file: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An EXR that cannot be read (the message names the file).
    #[error("{0}")]
    Image(String),
    #[error("{file}: {message}")]
    Reference {
        file: std::path::PathBuf,
        message: String,
    },
    #[error("interrupted while rendering the reference; nothing measured")]
    Interrupted,
    #[error("--out {folder}: cannot create it: {source}")]
    Folder {
        folder: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The render itself failed (worker threads, the raw-Embree replay).
    #[error("{0}")]
    Render(String),
    #[error("cannot draw the figures: {0}")]
    Plot(String),
    #[error(transparent)]
    Output(#[from] crate::error::OutputError),
}

/// One measured render.
#[derive(Clone, Debug)]
pub struct Run {
    pub config: Config,
    pub budget: Budget,
    pub budget_index: usize,
    pub repeat: u32,
    pub seed: u32,
    pub spp: u32,
    /// Wall time of the render itself (scene load and acceleration build excluded).
    pub seconds: f64,
    pub rays: RayStats,
    pub rejected_samples: u64,
    pub rel_mse: f64,
    pub rmse: f64,
    /// The render's working memory beyond the film (`RenderResult`).
    pub peak_splat_bytes: usize,
    pub peak_scratch_bytes: usize,
    /// What `auto` chose in this run.
    pub auto: Option<crate::render::AutoSummary>,
}

impl Run {
    pub fn efficiency(&self) -> f64 {
        efficiency(self.rel_mse, self.seconds)
    }

    pub fn mrays_per_second(&self) -> f64 {
        self.rays.total() as f64 / self.seconds.max(1e-9) / 1e6
    }
}

/// Monte Carlo efficiency: the inverse of error times cost. Halving the error at equal
/// time, or the time at equal error, doubles it.
pub fn efficiency(rel_mse: f64, seconds: f64) -> f64 {
    1.0 / (rel_mse * seconds)
}

/// The relMSE a reference's own noise adds to every comparison with it: the mean of
/// its per-pixel variance under relMSE's normalisation (`stats::rel_mse`).
pub fn reference_noise(reference: &[[f32; 3]], variance: &[[f32; 3]]) -> f64 {
    assert_eq!(reference.len(), variance.len());
    let mut sum = 0.0f64;
    for (r, v) in reference.iter().zip(variance) {
        for c in 0..3 {
            sum += v[c] as f64 / (r[c] as f64 * r[c] as f64 + 0.01);
        }
    }
    sum / (3 * reference.len().max(1)) as f64
}

/// Renders every run of the plan, in the order repeat → budget → configuration, so
/// that a slow spell of a shared machine falls on every configuration alike. Each
/// finished run goes to `on_run` with its image. An interruption (`cancel`) ends the
/// run in flight, which is dropped (it did not get its budget), and returns the
/// finished ones with `true`.
pub fn run_plan(
    ctx: &RenderContext,
    plan: &Plan,
    reference: &[[f32; 3]],
    cancel: &AtomicBool,
    on_run: &mut dyn FnMut(&Run, &RenderResult) -> Result<(), String>,
) -> Result<(Vec<Run>, bool), String> {
    let pixels = ctx.camera.width as usize * ctx.camera.height as usize;
    if reference.len() != pixels {
        return Err(format!(
            "the reference has {} pixels, the image {pixels}",
            reference.len()
        ));
    }
    let mut runs = Vec::with_capacity(plan.run_count());
    for repeat in 0..plan.repeats {
        for (budget_index, &budget) in plan.budgets.iter().enumerate() {
            for &config in &plan.configs {
                let seed = plan.seed(repeat, budget_index);
                let settings = plan.settings(config, budget, seed);
                let result = render(ctx, &settings, cancel, &|_: &Progress| {})?;
                if result.interrupted {
                    return Ok((runs, true));
                }
                let run = Run {
                    config,
                    budget,
                    budget_index,
                    repeat,
                    seed,
                    spp: result.spp,
                    seconds: result.elapsed.as_secs_f64(),
                    rays: result.rays,
                    rejected_samples: result.rejected_samples,
                    rel_mse: rel_mse(&result.pixels, reference),
                    rmse: rmse(&result.pixels, reference),
                    peak_splat_bytes: result.peak_splat_bytes,
                    peak_scratch_bytes: result.peak_scratch_bytes,
                    auto: result.auto.clone(),
                };
                on_run(&run, &result)?;
                runs.push(run);
            }
        }
    }
    Ok((runs, false))
}

/// A configuration's ray rate against raw Embree answering the same queries.
#[derive(Clone, Debug)]
pub struct Ceiling {
    pub config: Config,
    /// Queries recorded and replayed: closest-hit, any-hit.
    pub recorded: [usize; 2],
    /// Raw Embree's rate over all the replays.
    pub raw: crate::accel::replay::RawRate,
    /// The renderer's own rate over the config's runs: all rays over all render time.
    pub renderer: f64,
    /// Each run's rate over raw Embree's measured right after it, in run order: a
    /// shared machine's speed drifts by more than the ratio's changes over the minutes
    /// a bench takes, much less over one run and its replay.
    pub paired: Vec<f64>,
}

impl Ceiling {
    /// From `config`'s runs and, for each, the raw rate measured right after it.
    pub fn new(
        config: Config,
        recorded: [usize; 2],
        runs: &[&Run],
        raw_after: &[crate::accel::replay::RawRate],
    ) -> Ceiling {
        assert_eq!(runs.len(), raw_after.len(), "one replay per run");
        let rays: u64 = runs.iter().map(|r| r.rays.total()).sum();
        let seconds: f64 = runs.iter().map(|r| r.seconds).sum();
        Ceiling {
            config,
            recorded,
            raw: crate::accel::replay::RawRate::over_replays(raw_after, recorded[0], recorded[1]),
            renderer: rays as f64 / seconds.max(1e-9),
            paired: runs
                .iter()
                .zip(raw_after)
                .map(|(r, raw)| Ceiling::share_of(r, raw))
                .collect(),
        }
    }

    /// One run's rays per second as a share of raw Embree's `raw`.
    pub fn share_of(run: &Run, raw: &crate::accel::replay::RawRate) -> f64 {
        run.rays.total() as f64 / run.seconds.max(1e-9) / raw.mixed.max(1e-9)
    }

    /// The renderer's rays per second as a share of raw Embree's on the same queries:
    /// what is left after shading, sampling, weights and splatting take their part.
    pub fn share(&self) -> f64 {
        self.renderer / self.raw.mixed
    }

    /// The median of the per-run ratios and their range.
    pub fn paired_median(&self) -> (f64, f64, f64) {
        let mut v = self.paired.clone();
        v.sort_by(f64::total_cmp);
        match v.len() {
            0 => (f64::NAN, f64::NAN, f64::NAN),
            n => {
                let median = if n % 2 == 1 {
                    v[n / 2]
                } else {
                    0.5 * (v[n / 2 - 1] + v[n / 2])
                };
                (median, v[0], v[n - 1])
            }
        }
    }
}

/// Most queries of each kind a ceiling measurement records (28 bytes each).
pub const CEILING_QUERIES: usize = 1 << 20;

/// Records the queries one render of `config` makes (until `CEILING_QUERIES` of each
/// kind, or 30 s): closest-hit, any-hit.
pub fn record_queries(
    ctx: &RenderContext,
    plan: &Plan,
    config: Config,
    cancel: &AtomicBool,
) -> Result<(Queries, Queries), String> {
    use crate::accel::replay::RecordingQuery;
    use std::sync::atomic::Ordering;
    let recorder = RecordingQuery::new(ctx.accel, CEILING_QUERIES);
    let recording = RenderContext {
        accel: &recorder,
        media: ctx.media.clone(),
        uniform_bsdfs: ctx.uniform_bsdfs.clone(),
        ..*ctx
    };
    let settings = plan.settings(config, Budget::Seconds(30.0), plan.seed);
    let stop = AtomicBool::new(false);
    let progress = |_: &Progress| {
        if recorder.full() || cancel.load(Ordering::Relaxed) {
            stop.store(true, Ordering::Relaxed);
        }
    };
    render(&recording, &settings, &stop, &progress)?;
    if cancel.load(Ordering::Relaxed) {
        return Err(
            "interrupted while recording ray queries for --raw-embree; nothing measured".into(),
        );
    }
    Ok(recorder.into_queries())
}

/// The ceilings as a Markdown table.
pub fn ceiling_table(ceilings: &[Ceiling]) -> String {
    let mut out = String::from(
        "| configuration | renderer Mrays/s | raw Embree Mrays/s: closest / any-hit / the renderer's mix | queries replayed | renderer / raw | each run / the replay after it: median (range) |\n|---|---|---|---|---|---|\n",
    );
    for c in ceilings {
        let (median, lo, hi) = c.paired_median();
        let _ = writeln!(
            out,
            "| {} | {:.2} | {:.2} / {:.2} / {:.2} | {} + {} | {:.2} | {:.2} ({:.2}–{:.2}) |",
            c.config.label(),
            c.renderer / 1e6,
            c.raw.closest / 1e6,
            c.raw.any / 1e6,
            c.raw.mixed / 1e6,
            c.recorded[0],
            c.recorded[1],
            c.share(),
            median,
            lo,
            hi
        );
    }
    out
}

/// A configuration at one budget, over its repeats.
#[derive(Clone, Debug)]
pub struct Summary {
    pub config: Config,
    pub budget: Budget,
    pub runs: usize,
    pub seconds: f64,
    pub spp: f64,
    /// Mean rays per run: camera, extension, shadow.
    pub rays: [f64; 3],
    pub rel_mse: f64,
    /// Standard error of the mean relMSE over the repeats (None for one repeat).
    pub rel_mse_se: Option<f64>,
    pub rmse: f64,
    /// 1/(mean relMSE · mean time).
    pub efficiency: f64,
}

impl Summary {
    pub fn rays_total(&self) -> f64 {
        self.rays.iter().sum()
    }
}

/// Means over the repeats, one summary per configuration and budget, in plan order
/// (budget-major).
pub fn summarize(runs: &[Run]) -> Vec<Summary> {
    let mut keys: Vec<(usize, Config)> = Vec::new();
    for r in runs {
        if !keys.contains(&(r.budget_index, r.config)) {
            keys.push((r.budget_index, r.config));
        }
    }
    keys.sort_by_key(|k| k.0);
    keys.into_iter()
        .map(|(b, config)| {
            let group: Vec<&Run> = runs
                .iter()
                .filter(|r| r.budget_index == b && r.config == config)
                .collect();
            let n = group.len() as f64;
            let mean = |f: &dyn Fn(&Run) -> f64| group.iter().map(|r| f(r)).sum::<f64>() / n;
            let rel = mean(&|r| r.rel_mse);
            let seconds = mean(&|r| r.seconds);
            let rel_mse_se = (group.len() > 1).then(|| {
                let ss: f64 = group.iter().map(|r| (r.rel_mse - rel).powi(2)).sum();
                (ss / (n - 1.0) / n).sqrt()
            });
            Summary {
                config,
                budget: group[0].budget,
                runs: group.len(),
                seconds,
                spp: mean(&|r| r.spp as f64),
                rays: [
                    mean(&|r| r.rays.camera as f64),
                    mean(&|r| r.rays.extension as f64),
                    mean(&|r| r.rays.shadow as f64),
                ],
                rel_mse: rel,
                rel_mse_se,
                rmse: mean(&|r| r.rmse),
                efficiency: efficiency(rel, seconds),
            }
        })
        .collect()
}

/// The header line of `runs_csv`.
pub const CSV_HEADER: &str = "scene,width,height,backend,load_s,build_s,config,integrator,weights,threads,budget_kind,budget,repeat,seed,spp,render_s,rays_camera,rays_extension,rays_shadow,rays_total,mrays_per_s,rejected_samples,relmse,rmse,efficiency";

/// What every row of the CSV repeats: the scene and its one-off costs.
#[derive(Clone, Debug)]
pub struct Setup {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub backend: String,
    pub triangles: usize,
    pub threads: usize,
    pub load_seconds: f64,
    pub build_seconds: f64,
    pub reference: String,
    /// The relMSE the reference's own noise adds, where known.
    pub reference_noise: Option<f64>,
    pub peak_memory_bytes: Option<u64>,
}

/// A CSV field, quoted when it holds a separator, quote or line break (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One line per run, with the header.
pub fn runs_csv(setup: &Setup, runs: &[Run]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in runs {
        let (kind, value) = r.budget.kind_and_value();
        let _ = writeln!(
            out,
            "{},{},{},{},{:.6},{:.6},{},{},{},{},{kind},{value},{},{},{},{:.6},{},{},{},{},{:.4},{},{:.6e},{:.6e},{:.6e}",
            csv_field(&setup.scene),
            setup.width,
            setup.height,
            csv_field(&setup.backend),
            setup.load_seconds,
            setup.build_seconds,
            r.config.label(),
            r.config.integrator.name(),
            r.config.weights.name(),
            r.config.threads.unwrap_or(setup.threads),
            r.repeat,
            r.seed,
            r.spp,
            r.seconds,
            r.rays.camera,
            r.rays.extension,
            r.rays.shadow,
            r.rays.total(),
            r.mrays_per_second(),
            r.rejected_samples,
            r.rel_mse,
            r.rmse,
            r.efficiency(),
        );
    }
    out
}

/// Everything: the setup, every run and the summaries, as JSON.
pub fn report_json(
    setup: &Setup,
    plan: &Plan,
    runs: &[Run],
    ceilings: &[Ceiling],
    interrupted: bool,
) -> String {
    use serde_json::json;
    let run_json: Vec<_> = runs
        .iter()
        .map(|r| {
            let (kind, value) = r.budget.kind_and_value();
            json!({
                "config": r.config.label(),
                "integrator": r.config.integrator.name(),
                "weights": r.config.weights.name(),
                "threads": r.config.threads.unwrap_or(setup.threads),
                "budget": {"kind": kind, "value": value},
                "repeat": r.repeat,
                "seed": r.seed,
                "spp": r.spp,
                "render_seconds": r.seconds,
                "rays": {
                    "camera": r.rays.camera,
                    "extension": r.rays.extension,
                    "shadow": r.rays.shadow,
                    "total": r.rays.total(),
                },
                "mrays_per_second": r.mrays_per_second(),
                "rejected_samples": r.rejected_samples,
                "relmse": r.rel_mse,
                "rmse": r.rmse,
                "efficiency": finite_or_null(r.efficiency()),
                "peak_splat_bytes": r.peak_splat_bytes,
                "peak_scratch_bytes_per_thread": r.peak_scratch_bytes,
                "auto": r.auto.as_ref().map(|a| json!({
                    "light_paths": a.light_paths,
                    "kernel": a.kernel,
                    "regions": (0..crate::integrator::auto::MASKS)
                        .filter(|&m| a.regions[m] > 0)
                        .map(|m| (crate::integrator::auto::mask_name(m as u8).to_string(), json!(a.regions[m])))
                        .collect::<serde_json::Map<_, _>>(),
                    "estimated_efficiency_over": {
                        "pt": finite_or_null(a.over_uniform[0]),
                        "bdpt": finite_or_null(a.over_uniform[1]),
                        "vcm": finite_or_null(a.over_uniform[2]),
                    },
                    "probes": a.probes,
                    "probe_walks": a.probe_walks,
                    "probe_seconds": a.probe_seconds,
                    "choice_seconds": a.choice_seconds,
                })),
            })
        })
        .collect();
    let summary_json: Vec<_> = summarize(runs)
        .iter()
        .map(|s| {
            let (kind, value) = s.budget.kind_and_value();
            json!({
                "config": s.config.label(),
                "budget": {"kind": kind, "value": value},
                "runs": s.runs,
                "render_seconds": s.seconds,
                "spp": s.spp,
                "rays": {"camera": s.rays[0], "extension": s.rays[1], "shadow": s.rays[2],
                         "total": s.rays_total()},
                "relmse": s.rel_mse,
                "relmse_standard_error": s.rel_mse_se,
                "rmse": s.rmse,
                "efficiency": finite_or_null(s.efficiency),
            })
        })
        .collect();
    let ceiling_json: Vec<_> = ceilings
        .iter()
        .map(|c| {
            json!({
                "config": c.config.label(),
                "renderer_rays_per_second": c.renderer,
                "raw_embree_rays_per_second": {
                    "closest": c.raw.closest, "any": c.raw.any, "mixed": c.raw.mixed,
                },
                "queries_replayed": {"closest": c.recorded[0], "any": c.recorded[1]},
                "share": c.share(),
                "share_per_run": c.paired.iter().map(|&x| finite_or_null(x)).collect::<Vec<_>>(),
                "share_per_run_median": finite_or_null(c.paired_median().0),
            })
        })
        .collect();
    let v = json!({
        "halfway": concat!(env!("CARGO_PKG_VERSION"), " ", env!("HALFWAY_COMMIT")),
        "scene": setup.scene,
        "resolution": [setup.width, setup.height],
        "backend": setup.backend,
        "triangles": setup.triangles,
        "threads": setup.threads,
        "load_seconds": setup.load_seconds,
        "build_seconds": setup.build_seconds,
        "reference": setup.reference,
        "reference_noise_relmse": setup.reference_noise,
        "peak_memory_bytes": setup.peak_memory_bytes,
        "sampler": plan.sampler.name(),
        "max_depth": plan.max_depth,
        "light_paths": plan.estimator.light_paths,
        "joins": plan.estimator.joins,
        "merge_radius": plan.estimator.merge_radius,
        "merge_alpha": plan.estimator.merge_alpha,
        "repeats": plan.repeats,
        "interrupted": interrupted,
        "runs": run_json,
        "summary": summary_json,
        "raw_embree": ceiling_json,
    });
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

fn finite_or_null(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The summaries as a Markdown table (what `halfway bench` prints).
pub fn summary_table(summaries: &[Summary]) -> String {
    let mut out = String::from(
        "| configuration | budget | runs | time (s) | spp | rays (M): camera / extension / shadow | Mrays/s | relMSE | RMSE | efficiency 1/(relMSE·s) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in summaries {
        let rel = match s.rel_mse_se {
            Some(se) => format!("{:.5} ± {:.5}", s.rel_mse, se),
            None => format!("{:.5}", s.rel_mse),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.2} | {:.1} | {:.2} / {:.2} / {:.2} | {:.2} | {} | {:.5} | {:.2} |",
            s.config.label(),
            s.budget.label(),
            s.runs,
            s.seconds,
            s.spp,
            s.rays[0] / 1e6,
            s.rays[1] / 1e6,
            s.rays[2] / 1e6,
            s.rays_total() / s.seconds.max(1e-9) / 1e6,
            rel,
            s.rmse,
            s.efficiency,
        );
    }
    out
}

/// The most resident memory this process has had (Linux: VmHWM), when known.
pub fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests;
