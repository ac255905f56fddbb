//! The image loop: passes of samples over the whole image, rows spread over a thread
//! pool, each pixel's samples summed in sample order so the image does not depend on
//! the number of threads. Passes are short so that a time budget or an interruption
//! ends the render cleanly, with every finished pass kept.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use glam::Vec2;
use rayon::prelude::*;

use crate::bsdf::BrdfModel;
use crate::camera::Camera;
use crate::film::{AttrValue, Film, ImageInfo, StrategyFilm};
use crate::integrator::auto::{
    self, Choice, Estimates, Kernel, Masks, Regions, Tallier, TallySink,
};
use crate::integrator::bdpt::{self, BdptScratch, Splat, Strategies, StrategyRecord};
use crate::integrator::bdpt::{Pooled, Probe};
use crate::integrator::mis::SampleCounts;
use crate::integrator::pool::{Estimator, HashGrid, LightPart, LightPool};
use crate::integrator::{dims, IntegratorKind, RayStats, RenderContext, Weights};
use crate::sampler::{Sampler, SamplerKind};

#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Samples per pixel to take (a maximum when a time budget is set too).
    pub spp: Option<u32>,
    /// Render whole passes until this much time is spent.
    pub time_budget: Option<Duration>,
    pub integrator: IntegratorKind,
    pub weights: Weights,
    pub sampler: SamplerKind,
    /// Maximum scattering events; None: unlimited, ended by Russian roulette.
    pub max_depth: Option<u32>,
    pub seed: u32,
    /// Worker threads; 0 uses every core.
    pub threads: usize,
    /// Keep an image per strategy (s, t) of at most this many scattering events.
    pub record_strategies: Option<u32>,
    /// The index of the first sample to take: a split render takes samples
    /// `first_sample..first_sample + spp` of the whole one, the same numbers it would.
    pub first_sample: u32,
    /// The whole render's samples per pixel, which the stratified sampler divides its
    /// strata by (None: `spp`, or 16 under a time budget alone).
    pub sampler_spp: Option<u32>,
    /// How `bdpt` and `vcm` sample: light subpaths per pixel sample, joins per eye
    /// vertex, the merging radius.
    pub estimator: Estimator,
}

impl RenderSettings {
    /// Whether the render keeps each pass's light subpaths for every eye walk of a
    /// tile (`integrator::pool`) rather than pairing one with each eye walk.
    pub fn pooled(&self) -> bool {
        match self.integrator {
            IntegratorKind::Vcm => true,
            IntegratorKind::Bdpt => !self.estimator.is_paper(),
            _ => false,
        }
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            spp: Some(16),
            time_budget: None,
            integrator: IntegratorKind::Pt,
            weights: Weights::Power,
            sampler: SamplerKind::Stratified,
            max_depth: None,
            seed: 0,
            threads: 0,
            record_strategies: None,
            first_sample: 0,
            sampler_spp: None,
            estimator: Estimator::default(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct RenderResult {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
    /// Estimated variance of each pixel's value.
    pub variance: Vec<[f32; 3]>,
    /// The fraction of each pixel's camera rays that hit the scene (`Film::coverage`).
    pub coverage: Vec<f32>,
    pub spp: u32,
    /// The index of the first sample taken (`RenderSettings::first_sample`).
    pub first_sample: u32,
    pub interrupted: bool,
    pub elapsed: Duration,
    pub rays: RayStats,
    /// Samples with a NaN or infinite estimate (of any strategy), discarded at the
    /// source and counted.
    pub rejected_samples: u64,
    /// The per-strategy images, when asked for.
    pub strategies: Option<StrategyFilm>,
    /// Working memory beyond the film: the most that one pass's splats took (they are
    /// merged at the end of each pass, so a pass bounds them), and the most that one
    /// worker's walks and path record took (a thread holds one at a time).
    pub peak_splat_bytes: usize,
    pub peak_scratch_bytes: usize,
    /// What a pooled estimator (`RenderSettings::pooled`) fixed for the render.
    pub pooled: Option<PooledSummary>,
    /// What `auto` chose, and what choosing cost.
    pub auto: Option<AutoSummary>,
}

/// `auto`'s last choice: the light subpaths per pixel sample, the regions given each
/// technique mask (`auto::mask_name`), the kernel that rendered it, its estimated
/// efficiency over `pt`, `bdpt` and `vcm` everywhere; and the probe passes (their
/// walks are not the image's) with the time they and the choices took.
#[derive(Clone, Debug)]
pub struct AutoSummary {
    pub light_paths: f32,
    pub regions: [u32; auto::MASKS],
    pub kernel: &'static str,
    pub over_uniform: [f64; 3],
    pub probes: u32,
    pub probe_walks: u64,
    pub probe_seconds: f64,
    pub choice_seconds: f64,
}

/// A pooled render's light subpaths per pass, the joinable vertices per subpath its
/// chosen joins were weighted for, and its merging radius in the first pass (0: no
/// merging).
#[derive(Clone, Copy, Debug)]
pub struct PooledSummary {
    pub light_paths: u32,
    pub joinable_per_path: f32,
    pub radius: f32,
}

/// What `auto` chose, its estimated efficiency against the uniform choices, and what
/// the probes cost: the summary line's text after
/// `auto: `, and the EXR header's `halfway/auto`.
pub fn auto_line(a: &AutoSummary, seconds: f64) -> String {
    let regions: Vec<String> = a
        .regions
        .iter()
        .enumerate()
        .filter(|(_, &n)| n > 0)
        .map(|(m, n)| format!("{} {n}", auto::mask_name(m as u8)))
        .collect();
    format!(
        "{} light subpaths per pixel sample, regions {} ({} kernel); estimated efficiency {:.2}× pt, {:.2}× bdpt, {:.2}× vcm; {} probes ({} walks) took {:.1}% of the time, choosing {:.2}%",
        a.light_paths,
        regions.join(", "),
        a.kernel,
        a.over_uniform[0],
        a.over_uniform[1],
        a.over_uniform[2],
        a.probes,
        a.probe_walks,
        100.0 * a.probe_seconds / seconds.max(1e-9),
        100.0 * a.choice_seconds / seconds.max(1e-9),
    )
}

/// What the progress callback is told after each pass.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub spp_done: u32,
    pub spp_target: Option<u32>,
    pub elapsed: Duration,
    pub time_budget: Option<Duration>,
    pub samples_per_second: f64,
}

/// The EXR header of a finished render: what made it (samples, integrator, weights,
/// lens, BRDF model, sampler, seed, time, build, backend) and what it met (rejected
/// samples, rays by kind, whether it was interrupted).
pub fn image_info(
    settings: &RenderSettings,
    result: &RenderResult,
    camera: &Camera,
    brdf: BrdfModel,
    backend: &str,
) -> ImageInfo {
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
    a.push(("halfway/brdf".into(), AttrValue::Text(brdf.name().into())));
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
    a.push(("halfway/backend".into(), AttrValue::Text(backend.into())));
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
    if let Some(p) = result.pooled {
        let e = &settings.estimator;
        a.push(("halfway/lightPaths".into(), AttrValue::Float(e.light_paths)));
        a.push((
            "halfway/joins".into(),
            AttrValue::Text(e.joins.map_or("all".into(), |n| n.to_string())),
        ));
        if p.radius > 0.0 {
            a.push(("halfway/mergeRadius".into(), AttrValue::Float(p.radius)));
            a.push(("halfway/mergeAlpha".into(), AttrValue::Float(e.merge_alpha)));
        }
    }
    if let Some(auto) = &result.auto {
        let line = auto_line(auto, result.elapsed.as_secs_f64());
        a.push(("halfway/auto".into(), AttrValue::Text(line)));
    }
    info
}

/// Caps unlimited depth so a pathological scene cannot recurse forever; roulette ends
/// real paths long before.
const UNLIMITED_BOUNCES: u32 = 1024;

pub fn render(
    ctx: &RenderContext,
    settings: &RenderSettings,
    cancel: &AtomicBool,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<RenderResult, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .start_handler(|_| crate::accel::prepare_worker_thread())
        .build()
        .map_err(|e| format!("cannot start worker threads: {e}"))?;
    pool.install(|| render_in_pool(ctx, settings, cancel, progress))
}

fn render_in_pool(
    ctx: &RenderContext,
    settings: &RenderSettings,
    cancel: &AtomicBool,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<RenderResult, String> {
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let pixels = (w as u64) * (h as u64);
    let start = Instant::now();
    let target = match (settings.spp, settings.time_budget) {
        (Some(s), _) => Some(s),
        (None, Some(_)) => None,
        (None, None) => Some(16),
    };
    // About a quarter of a million samples a pass: short enough to stop promptly.
    let pass_spp = ((1u64 << 18) / pixels.max(1)).clamp(1, 64) as u32;
    let spp_hint = settings.sampler_spp.or(target).unwrap_or(16);
    let first = settings.first_sample;
    let max_bounces = settings.max_depth.unwrap_or(UNLIMITED_BOUNCES);
    let mut film = Film::new(w, h);
    let mut strategy_film = settings.record_strategies.map(|d| {
        let merges = matches!(
            settings.integrator,
            IntegratorKind::Vcm | IntegratorKind::Auto
        );
        StrategyFilm::new(w, h, d, merges)
    });
    let mut rays = RayStats::default();
    let mut rejected = 0u64;
    let mut done = 0u32;
    let mut interrupted = false;
    let (mut peak_splat_bytes, mut peak_scratch_bytes) = (0usize, 0usize);
    let pooled = settings
        .pooled()
        .then(|| PooledPlan::new(ctx, settings, max_bounces));
    let mut auto_run =
        (settings.integrator == IntegratorKind::Auto).then(|| AutoRun::new(ctx, settings));
    let light_walk = Strategies::needs_light_walk(
        settings.integrator,
        settings.weights,
        settings.record_strategies.is_some(),
        ctx.scene,
    );
    loop {
        if let Some(t) = target {
            if done >= t {
                break;
            }
        }
        if let Some(b) = settings.time_budget {
            if start.elapsed() >= b {
                break;
            }
        }
        if cancel.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let mut n = match target {
            Some(t) => pass_spp.min(t - done),
            None => pass_spp,
        };
        if let Some(b) = settings.time_budget {
            // Passes sized to what is left of the budget at the rate so far (one sample
            // per pixel to start), so that a budget overshoots by less than one sample
            // per pixel's time, not by a whole pass.
            let spent = start.elapsed().as_secs_f64();
            let per_spp = spent / done.max(1) as f64;
            let left = (b.as_secs_f64() - spent).max(0.0);
            let fits = if done == 0 {
                1
            } else {
                (left / per_spp.max(1e-9)).ceil().min(u32::MAX as f64) as u32
            };
            n = n.min(fits.max(1));
        }
        // Sample indices are 32-bit: a time budget stops at the last one.
        n = n.min(u32::MAX - first - done);
        if n == 0 {
            break;
        }
        if let Some(a) = &mut auto_run {
            if a.choice.is_none() || start.elapsed() >= a.next_probe {
                // A probe adds nothing to the image: the render's own samples are
                // rendered with the choice made before them.
                a.probe(ctx, settings, first + done, spp_hint, max_bounces);
                a.probed(&film, done, start.elapsed());
            }
        }
        let (s0, s1) = (first + done, first + done + n);
        let strategies = |integrator: IntegratorKind, light_walk: bool| Strategies {
            integrator,
            weights: settings.weights,
            max_depth: max_bounces,
            record_depth: settings.record_strategies,
            light_walk,
        };
        // `auto` runs its choice's kind of pass.
        let pass = match auto_run
            .as_ref()
            .and_then(|a| a.choice.as_ref().map(|c| (a, c)))
        {
            Some((_, c)) if c.kernel == Kernel::Pt => {
                Pass::Samples(strategies(IntegratorKind::Pt, false))
            }
            Some((_, c)) if c.kernel == Kernel::Bdpt => {
                Pass::Samples(strategies(IntegratorKind::Bdpt, true))
            }
            Some((a, c)) => Pass::Pooled(&a.plans[c.ratio_index], PassMode::Masked(&a.masks)),
            None => match &pooled {
                Some(pooled) => Pass::Pooled(pooled, PassMode::Plain),
                None => Pass::Samples(strategies(settings.integrator, light_walk)),
            },
        };
        let rows = match pass {
            Pass::Pooled(plan, mode) => pooled_pass(
                ctx,
                settings,
                plan,
                mode,
                &mut film,
                &mut strategy_film,
                (s0, s1),
                spp_hint,
                max_bounces,
            ),
            // Rows in parallel; each returns its splats, merged below in row order so
            // the sums do not depend on the schedule.
            Pass::Samples(strategies) => sample_pass(
                ctx,
                settings,
                &mut film,
                &mut strategy_film,
                (s0, s1),
                spp_hint,
                strategies,
            ),
        };
        let mut pass_rays = RayStats::default();
        let mut pass_rejected = 0;
        let pass_splat_bytes: usize = rows.iter().map(RowResult::splat_bytes).sum();
        peak_splat_bytes = peak_splat_bytes.max(pass_splat_bytes);
        peak_scratch_bytes = rows
            .iter()
            .map(|r| r.scratch_bytes)
            .fold(peak_scratch_bytes, usize::max);
        for row in rows {
            pass_rays.add(&row.stats);
            pass_rejected += row.rejected;
            if let Some(f) = &mut strategy_film {
                for (p, k, r) in &row.strategy_splats {
                    add6(&mut f.sum[*p as usize * f.count + k], r);
                }
            }
            for sp in row.splats {
                let acc = &mut film.splat[sp.pixel as usize];
                for (c, v) in sp.value.to_array().into_iter().enumerate() {
                    acc[c] += v as f64;
                }
            }
        }
        rays.add(&pass_rays);
        rejected += pass_rejected;
        done += n;
        if let Some(a) = &mut auto_run {
            if let Some(c) = &a.choice {
                a.estimates
                    .calibrate(c, pass_rays.busy_ns as f64 / n as f64);
            }
        }
        let elapsed = start.elapsed();
        progress(&Progress {
            spp_done: done,
            spp_target: target,
            elapsed,
            time_budget: settings.time_budget,
            samples_per_second: (done as f64 * pixels as f64) / elapsed.as_secs_f64().max(1e-9),
        });
    }
    Ok(RenderResult {
        width: w,
        height: h,
        pixels: film.image(done),
        variance: film.variance_of_mean(done),
        coverage: film.coverage(done),
        spp: done,
        first_sample: first,
        interrupted,
        elapsed: start.elapsed(),
        rays,
        rejected_samples: rejected,
        strategies: strategy_film,
        peak_splat_bytes,
        peak_scratch_bytes,
        pooled: pooled.as_ref().map(|p| PooledSummary {
            light_paths: p.light_paths,
            joinable_per_path: p.joinable_per_path,
            radius: p.radius0,
        }),
        auto: auto_run.as_ref().and_then(AutoRun::summary),
    })
}

/// `auto`'s state through a render: the probes' tallies, the choice made from them,
/// a pooled plan per light subpath ratio, and when the next probe is due.
struct AutoRun {
    estimates: Estimates,
    choice: Option<Choice>,
    /// The current choice's masks.
    masks: Masks,
    fixed: Option<crate::integrator::pool::FixedChoice>,
    plans: Vec<PooledPlan>,
    /// The probes' plan: one light subpath per probe walk.
    probe_plan: PooledPlan,
    /// Each ratio's mean light subpaths per tile (the merging count's).
    tile_paths: [f32; auto::RATIOS.len()],
    /// Samples per probe pixel and the probe fraction of a probe pass
    /// (`auto::probe_shape`).
    probe_spp: u32,
    probe_fraction: u32,
    /// The render time after which the next probe pass runs.
    next_probe: Duration,
    probes: u32,
    /// The sample indices the probes have taken (`PROBE_INDEX` down).
    probe_passes: u32,
    probe_time: Duration,
    choice_time: Duration,
}

/// The most of a render's time the probes may take: a probe runs once the render
/// has taken this many times the probes so far.
const PROBE_SPACING: u32 = 100;

/// The probes' sample indices count down from here, apart from any render's (which
/// count up from its first sample) and from the joinable vertices' pilot (`u32::MAX`):
/// the samples a choice is made from are never the ones it renders.
const PROBE_INDEX: u32 = u32::MAX - 1;

impl AutoRun {
    fn new(ctx: &RenderContext, settings: &RenderSettings) -> AutoRun {
        let (w, h) = (ctx.camera.width, ctx.camera.height);
        let radius0 = settings
            .estimator
            .merge_radius
            .unwrap_or_else(|| crate::integrator::pool::default_radius(ctx));
        let plans: Vec<PooledPlan> = auto::RATIOS
            .iter()
            .map(|&r| PooledPlan::with_ratio(ctx, r as f64, 0.0, radius0))
            .collect();
        let mean_tile_paths = |p: &PooledPlan| p.light_paths as f32 / p.tiles.len().max(1) as f32;
        let tile_paths = std::array::from_fn(|k| mean_tile_paths(&plans[k]));
        let pixels = (w as u64 * h as u64).max(1);
        let (probe_spp, probe_fraction) = auto::probe_shape(pixels);
        let probe_plan = PooledPlan::with_ratio(ctx, 1.0 / probe_fraction as f64, 0.0, radius0);
        let probe_tile_paths = mean_tile_paths(&probe_plan).max(f32::MIN_POSITIVE);
        let merge_scale = std::array::from_fn(|k| (tile_paths[k] / probe_tile_paths) as f64);
        AutoRun {
            estimates: Estimates::new(w, h, merge_scale),
            choice: None,
            masks: Masks {
                regions: Regions::new(w, h),
                mask: vec![auto::BDPT; Regions::new(w, h).count()],
            },
            fixed: settings.estimator.auto_fixed,
            plans,
            probe_plan,
            tile_paths,
            probe_spp,
            probe_fraction,
            next_probe: Duration::ZERO,
            probes: 0,
            probe_passes: 0,
            probe_time: Duration::ZERO,
            choice_time: Duration::ZERO,
        }
    }

    /// One probe pass, at the merging radius of the render's sample `index`: its
    /// probe pixels' walks tallied, into an image of its own that is dropped.
    fn probe(
        &mut self,
        ctx: &RenderContext,
        settings: &RenderSettings,
        index: u32,
        spp_hint: u32,
        max_bounces: u32,
    ) {
        let start = Instant::now();
        let s1 = PROBE_INDEX - self.probe_passes;
        let s0 = s1 - self.probe_spp;
        let mut scratch = Film::new(ctx.camera.width, ctx.camera.height);
        let rows = pooled_pass(
            ctx,
            settings,
            &self.probe_plan,
            PassMode::Probe {
                blocks: self.estimates.blocks,
                tile_paths: &self.tile_paths,
                masks: &self.masks,
                fraction: self.probe_fraction,
                radius_index: index,
            },
            &mut scratch,
            &mut None,
            (s0, s1),
            spp_hint,
            max_bounces,
        );
        for row in rows {
            if let Some(t) = row.tally {
                self.estimates.absorb(t);
            }
        }
        self.probe_passes += self.probe_spp;
        self.probe_time += start.elapsed();
    }

    /// After a probe pass (`done` samples per pixel in the image now, `elapsed` into
    /// the render): the choice again, from every probe so far and the image's pixel
    /// values (the probes' own before the image has any).
    fn probed(&mut self, film: &Film, done: u32, elapsed: Duration) {
        let start = Instant::now();
        self.probes += 1;
        let blocks = self.estimates.blocks;
        // Σ over each block's pixels of the squared value: the image's squares less
        // their variance, the eye walks' from the film (channels taken as fully
        // correlated) and the splats' from the probes' light tracing tallies.
        let mut mean_sq = vec![0.0f64; blocks.count()];
        if done == 0 {
            for (b, m) in mean_sq.iter_mut().enumerate() {
                *m = self.estimates.probe_mean_sq(b);
            }
        } else {
            let image = film.image(done);
            let variance = film.variance_of_mean(done);
            for (p, (v, var)) in image.iter().zip(&variance).enumerate() {
                let c = (v[0] + v[1] + v[2]) as f64 / 3.0;
                let var = (var[0] + var[1] + var[2]) as f64 / 3.0;
                mean_sq[blocks.of(p as u32)] += c * c - var;
            }
            for (r, m) in mean_sq.iter_mut().enumerate() {
                *m = (*m - self.estimates.splat_variance(r) / done as f64).max(0.0);
            }
        }
        let weight: Vec<f64> = mean_sq
            .iter()
            .enumerate()
            .map(|(b, m)| 1.0 / (m / blocks.pixels(b).max(1) as f64 + 0.01))
            .collect();
        let choice = self
            .estimates
            .choose(&mean_sq, &weight, self.fixed.as_ref());
        self.masks.mask.clone_from(&choice.masks);
        self.choice = Some(choice);
        self.choice_time += start.elapsed();
        // Re-estimated as samples accrue, the probes kept to a share of the time.
        self.next_probe = elapsed.max((self.probe_time + self.choice_time) * PROBE_SPACING);
    }

    fn summary(&self) -> Option<AutoSummary> {
        let c = self.choice.as_ref()?;
        Some(AutoSummary {
            light_paths: auto::RATIOS[c.ratio_index],
            regions: c.regions_by_mask(),
            kernel: c.kernel.name(),
            over_uniform: c.uniform.map(|u| u / c.cost),
            probes: self.probes,
            probe_walks: self.estimates.walks() as u64,
            probe_seconds: self.probe_time.as_secs_f64(),
            choice_seconds: self.choice_time.as_secs_f64(),
        })
    }
}

/// What renders a pass: the one-sample kernel (`sample_pass`) with these strategies,
/// or a pooled plan (`pooled_pass`).
enum Pass<'a> {
    Samples(Strategies),
    Pooled(&'a PooledPlan, PassMode<'a>),
}

/// What a pooled pass does besides rendering: nothing, render with `auto`'s masks,
/// or probe (every technique, tallied region by region).
#[derive(Clone, Copy)]
enum PassMode<'a> {
    Plain,
    Masked(&'a Masks),
    /// Only the probe pixels (one in `fraction`), at the merging radius of the
    /// render's sample `radius_index`; the caller drops the image.
    Probe {
        blocks: Regions,
        tile_paths: &'a [f32; auto::RATIOS.len()],
        masks: &'a Masks,
        fraction: u32,
        radius_index: u32,
    },
}

/// One pass of the paper's estimator: rows in parallel, each pixel's samples `s0..s1`
/// one at a time, every eye walk with a light walk of its own.
#[allow(clippy::too_many_arguments)]
fn sample_pass(
    ctx: &RenderContext,
    settings: &RenderSettings,
    film: &mut Film,
    strategy_film: &mut Option<StrategyFilm>,
    (s0, s1): (u32, u32),
    spp_hint: u32,
    strategies: Strategies,
) -> Vec<RowResult> {
    let (w, h) = (ctx.camera.width, ctx.camera.height);
    let strategy_count = strategy_film.as_ref().map_or(0, |f| f.count);
    let strategy_rows: Vec<&mut [[f64; 6]]> = match strategy_film {
        Some(f) => f.sum.chunks_mut(w as usize * f.count).collect(),
        None => (0..h).map(|_| &mut [][..]).collect(),
    };
    film.sum
        .par_chunks_mut(w as usize)
        .zip(film.sum_sq.par_chunks_mut(w as usize))
        .zip(film.coverage.par_chunks_mut(w as usize))
        .zip(strategy_rows)
        .enumerate()
        .map(|(y, (((row, row_sq), row_coverage), strategy_row))| {
            let row_start = Instant::now();
            crate::accel::timed::take_thread_time();
            let mut sampler = Sampler::new(settings.sampler, settings.seed, spp_hint);
            let mut scratch = BdptScratch::default();
            let mut splats = Vec::new();
            let mut strategy_splats = Vec::new();
            let mut stats = RayStats::default();
            let mut rejected = 0u64;
            for (x, ((acc, acc_sq), covered)) in row
                .iter_mut()
                .zip(row_sq.iter_mut())
                .zip(row_coverage.iter_mut())
                .enumerate()
            {
                let pixel = y as u32 * w + x as u32;
                for i in s0..s1 {
                    let raster = start_pixel_sample(&mut sampler, (x as u32, y as u32), pixel, i);
                    let l = bdpt::sample(
                        ctx,
                        &mut sampler,
                        raster,
                        strategies,
                        &mut scratch,
                        &mut splats,
                        &mut stats,
                    );
                    rejected += add_sample(l, &scratch, (acc, acc_sq, covered));
                    for r in &scratch.records {
                        let k = r.index(strategies.record_depth.unwrap_or(0));
                        match r.pixel {
                            None => add6(&mut strategy_row[x * strategy_count + k], r),
                            Some(p) => strategy_splats.push((p, k, *r)),
                        }
                    }
                }
            }
            let [closest_ns, any_ns] = crate::accel::timed::take_thread_time();
            stats.closest_ns += closest_ns;
            stats.any_ns += any_ns;
            stats.busy_ns += row_start.elapsed().as_nanos() as u64;
            RowResult {
                stats,
                rejected,
                scratch_bytes: scratch.bytes(),
                splats,
                strategy_splats,
                tally: None,
            }
        })
        .collect()
}

/// About how many light subpaths one pool holds: a tile is as many rows as make this
/// many at the render's light subpaths per pixel sample, which bounds the pool (a
/// light vertex is about a kilobyte with its BSDF) whatever the image size and ratio.
const TILE_PATHS: f64 = 65536.0;

/// Light subpaths traced by one task of a pooled pass.
const LIGHT_CHUNK: u32 = 512;

/// What a pooled render fixes once: the tiles (row ranges, with the range of light
/// subpath indices each traces per pass), and the joinable vertices per light
/// subpath that the counts of chosen joins assume (`pilot_joinable`).
struct PooledPlan {
    tiles: Vec<(u32, u32, u32, u32)>,
    light_paths: u32,
    joinable_per_path: f32,
    radius0: f32,
}

impl PooledPlan {
    fn new(ctx: &RenderContext, settings: &RenderSettings, max_bounces: u32) -> PooledPlan {
        // Merging is weighted by the heuristics only (`vcm` refuses the others at
        // the command line; here it is pooled bdpt with them).
        let heuristic = matches!(settings.weights, Weights::Power | Weights::Balance);
        let radius0 = match settings.integrator {
            IntegratorKind::Vcm if heuristic => settings
                .estimator
                .merge_radius
                .unwrap_or_else(|| crate::integrator::pool::default_radius(ctx)),
            _ => 0.0,
        };
        PooledPlan::with_ratio(
            ctx,
            settings.estimator.light_paths as f64,
            pilot_joinable(ctx, settings, max_bounces),
            radius0,
        )
    }

    /// Tiles for `ratio` light subpaths per pixel sample.
    fn with_ratio(
        ctx: &RenderContext,
        ratio: f64,
        joinable_per_path: f32,
        radius0: f32,
    ) -> PooledPlan {
        let (w, h) = (ctx.camera.width, ctx.camera.height);
        let rows = ((TILE_PATHS / ratio / w as f64) as u32).clamp(1, h.max(1));
        let mut tiles = Vec::new();
        let mut light = 0u32;
        let mut y = 0;
        while y < h {
            let y1 = (y + rows).min(h);
            let n = ((ratio * ((y1 - y) * w) as f64).round() as u32).max(1);
            tiles.push((y, y1, light, light + n));
            light += n;
            y = y1;
        }
        PooledPlan {
            tiles,
            light_paths: light,
            joinable_per_path,
            radius0,
        }
    }
}

/// Light subpaths the pilot traces to estimate the joinable vertices per subpath.
const PILOT_PATHS: u32 = 4096;

/// The mean number of joinable vertices per light subpath, from subpaths of their
/// own (sample index `u32::MAX`, never a render's): the heuristics' count of chosen
/// joins must not depend on the pass's own subpaths, whose joins it weighs.
fn pilot_joinable(ctx: &RenderContext, settings: &RenderSettings, max_bounces: u32) -> f32 {
    if ctx.lights.is_empty() {
        return 0.0;
    }
    let total: u64 = (0..PILOT_PATHS)
        .into_par_iter()
        .map(|j| {
            let mut sampler = Sampler::new(settings.sampler, settings.seed ^ 0x51_7c_c1_b7, 16);
            sampler.start(j, u32::MAX);
            let mut walk = Vec::new();
            let mut stats = RayStats::default();
            crate::integrator::walk::light_walk(
                ctx,
                &mut sampler,
                max_bounces,
                &mut walk,
                &mut stats,
            );
            walk.iter()
                .enumerate()
                .filter(|(k, v)| crate::integrator::pool::is_joinable(v, *k))
                .count() as u64
        })
        .sum();
    total as f32 / PILOT_PATHS as f32
}

/// One pass of a pooled estimator (`integrator::pool`): for each sample index and
/// tile, the tile's light subpaths in parallel chunks (their camera joins splatted),
/// then the tile's eye walks in parallel rows, joined and merged with the pool.
#[allow(clippy::too_many_arguments)]
fn pooled_pass(
    ctx: &RenderContext,
    settings: &RenderSettings,
    plan: &PooledPlan,
    mode: PassMode,
    film: &mut Film,
    strategy_film: &mut Option<StrategyFilm>,
    (s0, s1): (u32, u32),
    spp_hint: u32,
    max_bounces: u32,
) -> Vec<RowResult> {
    let w = ctx.camera.width;
    let pixels = (w * ctx.camera.height) as f32;
    let strategies = Strategies {
        integrator: settings.integrator,
        weights: settings.weights,
        max_depth: max_bounces,
        record_depth: settings.record_strategies,
        light_walk: true,
    };
    let depth = settings.record_strategies.unwrap_or(0);
    let masks = match mode {
        PassMode::Masked(m) | PassMode::Probe { masks: m, .. } => Some(m),
        PassMode::Plain => None,
    };
    // `auto`'s masks join whole light subpaths (their split sums are recombined once
    // per subpath), whatever the estimator says.
    let joins = settings.estimator.joins.filter(|_| masks.is_none());
    let connect = match joins {
        None => 1.0,
        Some(n) => n as f32 / plan.joinable_per_path.max(f32::MIN_POSITIVE),
    };
    let probe = match mode {
        PassMode::Probe {
            blocks,
            tile_paths,
            fraction,
            radius_index,
            ..
        } => Some((blocks, tile_paths, fraction, radius_index)),
        _ => None,
    };
    // No grid where no pixel merges.
    let merging =
        plan.radius0 > 0.0 && (probe.is_some() || masks.is_none_or(|m| m.any(auto::MERGE)));
    let light_trace = plan.light_paths as f32 / pixels;
    let beta = settings.weights.heuristic_beta().unwrap_or(2);
    let mut out = Vec::new();
    // The parts and grid of the last pool, reused: fresh ones cost page faults.
    let (mut spare, mut grid) = (Vec::new(), HashGrid::default());
    for i in s0..s1 {
        let radius = if merging {
            let index = probe.map_or(i, |p| p.3);
            settings.estimator.radius(plan.radius0, index)
        } else {
            0.0
        };
        for &(y0, y1, l0, l1) in &plan.tiles {
            let paths = l1 - l0;
            let area = std::f32::consts::PI * radius * radius;
            let merge = paths as f32 * area;
            // A probe adds no merges to the image; it finds them to tally them.
            let counts = SampleCounts {
                connect,
                light_trace,
                merge: if probe.is_some() { 0.0 } else { merge },
            };
            let tallier = probe.map(|(blocks, tile_paths, fraction, _)| {
                let merges = tile_paths.map(|p| p * area);
                Tallier::new(blocks, merges, (merge, light_trace), beta, (i, fraction))
            });
            let mut pooled = Pooled {
                counts,
                joins,
                radius,
                splat_scale: pixels / plan.light_paths as f32,
                join_scale: 1.0,
                merge_scale: if radius > 0.0 {
                    1.0 / (paths as f32 * area)
                } else {
                    0.0
                },
                time: ctx.scene.has_motion().then(|| pass_time(settings.seed, i)),
                masks,
                mask_counts: std::array::from_fn(|m| match m {
                    auto::MASKS => SampleCounts {
                        merge: 0.0,
                        ..counts
                    },
                    _ => auto::counts_of(m as u8, light_trace, merge),
                }),
                probe: probe.map(|p| (i, p.2)),
            };
            let stride = if masks.is_some() { 3 } else { 1 };
            // The tile's light subpaths, in chunks whose pools are joined in order.
            let starts: Vec<u32> = (l0..l1).step_by(LIGHT_CHUNK as usize).collect();
            spare.resize_with(starts.len(), LightPart::default);
            let chunks: Vec<(LightPart, RowResult)> = std::mem::take(&mut spare)
                .into_par_iter()
                .zip(starts)
                .map(|(mut part, c0)| {
                    part.clear(stride);
                    let start = Instant::now();
                    crate::accel::timed::take_thread_time();
                    let mut sampler = Sampler::new(settings.sampler, settings.seed, spp_hint);
                    let mut scratch = BdptScratch::default();
                    let mut splats = Vec::new();
                    let mut stats = RayStats::default();
                    let mut rejected = 0;
                    let mut strategy_splats = Vec::new();
                    let mut sink = TallySink::default();
                    let end = (c0 + LIGHT_CHUNK).min(l1);
                    for j in c0..end {
                        sampler.start(j, i);
                        let mut probe = tallier.as_ref().map(|tallier| Probe {
                            tallier,
                            sink: &mut sink,
                        });
                        if !bdpt::light_subpath(
                            ctx,
                            &mut sampler,
                            strategies,
                            &pooled,
                            &mut scratch,
                            &mut part,
                            &mut splats,
                            &mut stats,
                            probe.as_mut(),
                        ) {
                            rejected += 1;
                        }
                        for r in &scratch.records {
                            strategy_splats.push((r.pixel.unwrap_or(0), r.index(depth), *r));
                        }
                    }
                    let busy = start.elapsed().as_nanos() as u64;
                    let mut row = finish_row(stats, start, rejected, scratch.bytes(), splats);
                    row.strategy_splats = strategy_splats;
                    if tallier.is_some() {
                        sink.light_paths = (end - c0) as u64;
                        sink.light_ns = busy.saturating_sub(sink.take_tally_ns());
                        row.tally = Some(sink);
                    }
                    (part, row)
                })
                .collect();
            let (parts, rows): (Vec<LightPart>, Vec<RowResult>) = chunks.into_iter().unzip();
            out.extend(rows);
            let mut pool = LightPool::new(parts, std::mem::take(&mut grid));
            if radius > 0.0 {
                let start = Instant::now();
                pool.build_grid(radius);
                if tallier.is_some() {
                    let mut row = finish_row(RayStats::default(), start, 0, 0, Vec::new());
                    let mut sink = TallySink::default();
                    sink.grid_ns = start.elapsed().as_nanos() as u64;
                    row.tally = Some(sink);
                    out.push(row);
                }
            }
            if let Some(n) = joins {
                pooled.join_scale = pool.joinable.len() as f32 / (n as f32 * paths as f32);
            }
            let pool_bytes = pool.bytes();
            let range = (y0 * w) as usize..(y1 * w) as usize;
            let strategy_count = strategy_film.as_ref().map_or(0, |f| f.count);
            let strategy_rows: Vec<&mut [[f64; 6]]> = match strategy_film {
                Some(f) => f.sum[range.start * f.count..range.end * f.count]
                    .chunks_mut(w as usize * f.count)
                    .collect(),
                None => (y0..y1).map(|_| &mut [][..]).collect(),
            };
            let rows: Vec<RowResult> = film.sum[range.clone()]
                .par_chunks_mut(w as usize)
                .zip(film.sum_sq[range.clone()].par_chunks_mut(w as usize))
                .zip(film.coverage[range].par_chunks_mut(w as usize))
                .zip(strategy_rows)
                .enumerate()
                .map(|(dy, (((row, row_sq), row_coverage), strategy_row))| {
                    let y = y0 + dy as u32;
                    let start = Instant::now();
                    crate::accel::timed::take_thread_time();
                    let mut sampler = Sampler::new(settings.sampler, settings.seed, spp_hint);
                    let mut scratch = BdptScratch::default();
                    let mut stats = RayStats::default();
                    let mut rejected = 0;
                    let mut sink = TallySink::default();
                    for (x, ((acc, acc_sq), covered)) in row
                        .iter_mut()
                        .zip(row_sq.iter_mut())
                        .zip(row_coverage.iter_mut())
                        .enumerate()
                    {
                        let pixel = y * w + x as u32;
                        let tallied = tallier.as_ref().filter(|_| pooled.is_probe_pixel(pixel));
                        if tallier.is_some() && tallied.is_none() {
                            continue;
                        }
                        let raster = start_pixel_sample(&mut sampler, (x as u32, y), pixel, i);
                        let sample_start = tallied.map(|_| Instant::now());
                        let mut probe = tallied.map(|tallier| Probe {
                            tallier,
                            sink: &mut sink,
                        });
                        let l = bdpt::sample_pooled(
                            ctx,
                            &mut sampler,
                            (raster, pixel),
                            strategies,
                            &pooled,
                            &pool,
                            &mut scratch,
                            &mut stats,
                            probe.as_mut(),
                        );
                        if let (Some(t), Some(tallier)) = (sample_start, tallied) {
                            tallier.end_walk(&mut sink, pixel, t.elapsed().as_nanos() as u64);
                        }
                        rejected += add_sample(l, &scratch, (acc, acc_sq, covered));
                        for r in &scratch.records {
                            add6(&mut strategy_row[x * strategy_count + r.index(depth)], r);
                        }
                    }
                    let mut row = finish_row(
                        stats,
                        start,
                        rejected,
                        scratch.bytes() + pool_bytes,
                        Vec::new(),
                    );
                    if tallier.is_some() {
                        row.tally = Some(sink);
                    }
                    row
                })
                .collect();
            out.extend(rows);
            (spare, grid) = pool.into_parts();
        }
    }
    out
}

/// Starts sample `i` of `pixel` (at column and row `xy`) and returns its point on
/// the film, the pixel's corner plus the sampler's first two numbers.
#[inline]
fn start_pixel_sample(sampler: &mut Sampler, (x, y): (u32, u32), pixel: u32, i: u32) -> Vec2 {
    sampler.start(pixel, i);
    sampler.set_dimension(dims::PIXEL);
    Vec2::new(x as f32, y as f32) + sampler.next_2d()
}

/// Adds a sample's estimate `l` to its pixel's sums and coverage; 1 if the sample
/// was rejected (an estimate not finite, dropped at the source or here).
#[inline]
fn add_sample(
    l: glam::Vec3A,
    scratch: &BdptScratch,
    (acc, acc_sq, covered): (&mut [f64; 3], &mut [f64; 3], &mut f64),
) -> u64 {
    if l.is_finite() {
        for (c, v) in l.to_array().into_iter().enumerate() {
            acc[c] += v as f64;
            acc_sq[c] += v as f64 * v as f64;
        }
    }
    *covered += scratch.covered as u8 as f64;
    (!l.is_finite() || scratch.nonfinite) as u64
}

/// The shutter time of pooled pass `i` (uniform in [0, 1), keyed by the seed and the
/// sample index like every other number, so split renders agree).
fn pass_time(seed: u32, i: u32) -> f32 {
    use crate::sampler::hash_combine;
    let h = hash_combine(hash_combine(seed ^ 0x2c1b_3c6d, i), 0x9e37_79b9);
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// A task's result, its worker time and query times taken.
fn finish_row(
    mut stats: RayStats,
    start: Instant,
    rejected: u64,
    scratch_bytes: usize,
    splats: Vec<Splat>,
) -> RowResult {
    let [closest_ns, any_ns] = crate::accel::timed::take_thread_time();
    stats.closest_ns += closest_ns;
    stats.any_ns += any_ns;
    stats.busy_ns += start.elapsed().as_nanos() as u64;
    RowResult {
        stats,
        rejected,
        scratch_bytes,
        splats,
        strategy_splats: Vec::new(),
        tally: None,
    }
}

/// What a row of a pass returns, merged in row order.
struct RowResult {
    stats: RayStats,
    rejected: u64,
    scratch_bytes: usize,
    splats: Vec<Splat>,
    strategy_splats: Vec<(u32, usize, StrategyRecord)>,
    /// A probe task's tallies (`auto`).
    tally: Option<TallySink>,
}

impl RowResult {
    /// The memory its splat lists hold.
    fn splat_bytes(&self) -> usize {
        self.splats.capacity() * std::mem::size_of::<Splat>()
            + self.strategy_splats.capacity() * std::mem::size_of::<(u32, usize, StrategyRecord)>()
    }
}

fn add6(acc: &mut [f64; 6], r: &StrategyRecord) {
    for c in 0..3 {
        acc[c] += r.weighted[c] as f64;
        acc[3 + c] += r.unweighted[c] as f64;
    }
}
