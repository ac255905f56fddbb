//! Bidirectional path tracing: an eye subpath and a light subpath from the one random
//! walk, every strategy (s, t) joining them (docs/algorithm.md §2), each weighted by `mis`.
//! `pt` and `lt` are the same code with fewer strategies; strategies the weighting
//! gives zero are skipped before their shadow ray is traced.

use std::time::Instant;

use glam::{Vec2, Vec3A};

use super::auto::{self, Masks, Phase, Tallier, TallySink};
use super::media::{transmittance, transmittance_to_infinity};
use super::mis::{self, JoinDensities, PartialSums, PathEnds, PathVertex, SampleCounts, Technique};
use super::pool::{LightPart, LightPool, PathRef};
use super::vertex::{Vertex, VertexKind};
use super::walk::{light_walk, pdf_towards, random_walk, WalkStart};
use super::{dims, Background, IntegratorKind, RayStats, RenderContext, Weights};
use crate::accel::Ray;
use crate::bsdf::TransportMode;
use crate::sampler::Sampler;
use crate::shading::{emission, sampled_emission, shadow_ray, RayEnd, SHADOW_T_MAX};

/// A contribution to a pixel other than the one whose sample produced it (t = 1).
#[derive(Clone, Copy, Debug)]
pub struct Splat {
    pub pixel: u32,
    /// Compact: a pass holds up to 2¹⁸ samples' splats.
    pub value: glam::Vec3,
}

/// Per-thread walks and the path record the weights are computed on: no allocation per
/// sample once they have grown.
#[derive(Default)]
pub struct BdptScratch {
    pub eye: Vec<Vertex>,
    pub light: Vec<Vertex>,
    path: Vec<PathVertex>,
    /// Each walk vertex's entry in the path records (`WalkEntries`).
    entries: WalkEntries,
    /// The walks' running sums for the heuristics' weights.
    sums: PartialSums,
    /// Under `auto`'s masks, a light subpath's sums split by count, one strategy's
    /// recombined, and the eye walk's whole subpath's recombined.
    split: Vec<f64>,
    combined: Vec<f64>,
    whole: Vec<f64>,
    /// The strategies' estimates of the last sample, when recording.
    pub records: Vec<StrategyRecord>,
    /// The last sample produced a NaN or infinite estimate, which was dropped.
    pub nonfinite: bool,
    /// The last sample's camera ray hit the scene (its pixel's coverage). Light
    /// tracing traces that ray only where a background other than the environment
    /// needs it, and counts every sample as covered otherwise.
    pub covered: bool,
}

impl BdptScratch {
    /// The memory its buffers hold.
    pub fn bytes(&self) -> usize {
        self.eye.capacity() * std::mem::size_of::<Vertex>()
            + self.light.capacity() * std::mem::size_of::<Vertex>()
            + (self.path.capacity() + self.entries.eye.capacity() + self.entries.light.capacity())
                * std::mem::size_of::<PathVertex>()
            + self.records.capacity() * std::mem::size_of::<StrategyRecord>()
            + self.sums.bytes()
            + (self.split.capacity() + self.combined.capacity() + self.whole.capacity())
                * std::mem::size_of::<f64>()
    }
}

/// Which strategies run and how they are weighted.
#[derive(Clone, Copy, Debug)]
pub struct Strategies {
    pub integrator: IntegratorKind,
    pub weights: Weights,
    /// Maximum scattering events per path.
    pub max_depth: u32,
    /// Record every strategy of at most this many scattering events
    /// (`--write-strategies`).
    pub record_depth: Option<u32>,
    /// Trace the light walk (`Strategies::needs_light_walk`).
    pub light_walk: bool,
}

impl Strategies {
    /// Whether any strategy that the light walk feeds (s ≥ 2, and t = 1) can have a
    /// nonzero weight. Path tracing has none. The paper's path tracer weights (`nee`)
    /// give them weight only on paths whose last bounce before the light is a delta
    /// event, where next-event estimation cannot join: none in a scene without delta
    /// surfaces. Recording traces every strategy, so it always needs the walk.
    pub fn needs_light_walk(
        integrator: IntegratorKind,
        weights: Weights,
        record: bool,
        scene: &crate::scene::Scene,
    ) -> bool {
        match integrator {
            IntegratorKind::Pt => false,
            IntegratorKind::Lt => true,
            IntegratorKind::Bdpt => record || weights != Weights::Nee || scene.has_delta_surfaces(),
            IntegratorKind::Vcm | IntegratorKind::Auto => true,
        }
    }
}

/// Solid-angle densities that a strategy's BSDF evaluations at its join ends already
/// gave (`Bsdf::eval_pdfs`): at each end, (towards the other end, towards its own
/// predecessor having come from the other end). None where that end is not a surface
/// the candidate evaluated; `join_densities` computes those itself.
#[derive(Clone, Copy, Debug, Default)]
struct JoinPdfs {
    eye: Option<(f32, f32)>,
    light: Option<(f32, f32)>,
}

/// The path-record entries of the walks' vertices as the walks left them, made once
/// per sample rather than once per strategy: the eye walk's in order, the light walk's
/// reversed (its origin last), so that each strategy's entries are a slice of each.
/// Specularities are filled in only for the paper's weights (the only ones that read
/// them; each costs a Fresnel evaluation).
#[derive(Default)]
struct WalkEntries {
    eye: Vec<PathVertex>,
    light: Vec<PathVertex>,
}

impl WalkEntries {
    fn entry(v: &Vertex, light_walk: bool, paper_weights: bool) -> PathVertex {
        let (pdf_cam, pdf_light) = if light_walk {
            (v.pdf_rev, v.pdf_fwd)
        } else {
            (v.pdf_fwd, v.pdf_rev)
        };
        PathVertex {
            pdf_cam,
            pdf_light,
            delta: v.delta,
            specularity: match &v.bsdf {
                Some(b) if paper_weights => b.specularity(),
                _ => 0.0,
            },
        }
    }

    fn fill(&mut self, eye: &[Vertex], light: &[Vertex], paper_weights: bool) {
        self.eye.clear();
        self.eye
            .extend(eye.iter().map(|v| Self::entry(v, false, paper_weights)));
        self.light.clear();
        self.light.extend(
            light
                .iter()
                .rev()
                .map(|v| Self::entry(v, true, paper_weights)),
        );
    }
}

/// The full path of strategy (s, t) as weights need it, from `eye` and `light` (a
/// freshly sampled end vertex replaces a walk for s = 1 or a lens point for t = 1) and
/// their entries (`WalkEntries`: the eye's in order, the light's reversed); the four
/// densities that the join changes are `join_densities`'.
#[allow(clippy::too_many_arguments)]
fn build_path(
    ctx: &RenderContext,
    eye: &[Vertex],
    light: &[Vertex],
    (eye_entries, light_entries): (&[PathVertex], &[PathVertex]),
    (s, t): (usize, usize),
    pdfs: JoinPdfs,
    out: &mut Vec<PathVertex>,
) -> PathEnds {
    out.clear();
    out.extend_from_slice(&eye_entries[..t]);
    out.extend_from_slice(&light_entries[light_entries.len() - s..]);
    out[0].pdf_cam = 1.0;
    let n = s + t;
    // The join itself is never a delta event; nor is the light origin (its delta
    // position is reported through `PathEnds`).
    out[t - 1].delta = false;
    out[n - 1].delta = false;
    if s > 0 {
        out[t].delta = false;
    }
    let (join, ends) = join_densities(ctx, eye, light, (s, t), pdfs, JoinReads::All);
    out[t - 1].pdf_light = join.eye_end;
    if t >= 2 {
        out[t - 2].pdf_light = join.eye_prev;
    }
    if s >= 1 {
        out[t].pdf_cam = join.light_end;
    }
    if s >= 2 {
        out[t + 1].pdf_cam = join.light_prev;
    }
    ends
}

/// Which of a join's four densities (`JoinDensities`) its weight reads.
#[derive(Clone, Copy, PartialEq, Eq)]
enum JoinReads {
    All,
    /// Path tracing's heuristic weights compare two strategies, (0, t) and (1, t − 1):
    /// they read the emitter's position density for s = 0 (`eye_end`) and the eye
    /// end's density of reaching the light point for s = 1 (`light_end`), nothing
    /// else. The others cost a light's or a BSDF's density and an area conversion.
    PathTracing,
}

/// The densities of strategy (s, t)'s full path that its join changes, from `pdfs`
/// where the candidate has them, and what the path's ends allow; with
/// `JoinReads::PathTracing` only those that path tracing's weights read (the rest zero).
fn join_densities(
    ctx: &RenderContext,
    eye: &[Vertex],
    light: &[Vertex],
    (s, t): (usize, usize),
    pdfs: JoinPdfs,
    reads: JoinReads,
) -> (JoinDensities, PathEnds) {
    let mut join = JoinDensities::default();
    let all = reads == JoinReads::All;
    if s == 0 {
        // The eye walk hit an emitter at z_{t−1}: the light walk would have started
        // there by `pdf_pos` and emitted towards z_{t−2}.
        let end = &eye[t - 1];
        if end.at_infinity {
            // The environment: the light walk would have chosen this direction, and
            // started on the disk.
            join.eye_end = ctx.lights.pdf_environment(end.ng);
            if t >= 2 && all {
                join.eye_prev = pdf_towards(ctx, None, end, &eye[t - 2]);
            }
        } else {
            let hit = end.hit.as_ref().expect("surface vertex");
            join.eye_end = ctx.lights.pdf_pos_in(hit.inst, hit.prim, hit.b);
            if t >= 2 && all {
                let prev = &eye[t - 2];
                let light_vertex =
                    Vertex::light(Some(*hit), end.p, end.ng, Vec3A::ZERO, 0.0, false, u32::MAX);
                join.eye_prev = pdf_towards(ctx, None, &light_vertex, prev);
            }
        }
    } else {
        let (le, ee) = (&light[s - 1], &eye[t - 1]);
        let le_prev = if s >= 2 { Some(&light[s - 2]) } else { None };
        let ee_prev = if t >= 2 { Some(&eye[t - 2]) } else { None };
        let area = |from: &Vertex, pdf: f32, to: &Vertex| from.solid_angle_to_area(pdf, to);
        // Density of the light walk reaching the eye end, and of the eye walk
        // reaching the light end, through the join.
        join.light_end = match (t, pdfs.eye) {
            // The camera "emits" towards the light end.
            (1, _) => pdf_towards(ctx, None, ee, le),
            (_, Some((towards, _))) => area(ee, towards, le),
            _ => pdf_towards(ctx, ee_prev, ee, le),
        };
        if all {
            join.eye_end = match pdfs.light {
                Some((towards, _)) => area(le, towards, ee),
                None => pdf_towards(ctx, le_prev, le, ee),
            };
            if let Some(ep) = ee_prev {
                join.eye_prev = match pdfs.eye {
                    Some((_, back)) => area(ee, back, ep),
                    None => pdf_towards(ctx, Some(le), ee, ep),
                };
            }
            if let Some(lp) = le_prev {
                join.light_prev = match pdfs.light {
                    Some((_, back)) => area(le, back, lp),
                    None => pdf_towards(ctx, Some(ee), le, lp),
                };
            }
        }
    }
    // The eye walk reached the emitter itself for s = 0.
    (
        join,
        path_ends(ctx, if s == 0 { None } else { light.first() }),
    )
}

/// What a full path's ends allow, its light origin `origin` (None: an emitter the eye
/// walk hit).
fn path_ends(ctx: &RenderContext, origin: Option<&Vertex>) -> PathEnds {
    PathEnds {
        delta_light: origin.is_some_and(|v| v.kind == VertexKind::Light && v.delta),
        pinhole: ctx.camera.is_perspective(),
    }
}

/// What `--write-strategies` keeps of one strategy's estimate for one sample.
#[derive(Clone, Copy, Debug)]
pub struct StrategyRecord {
    pub s: u16,
    pub t: u16,
    /// A merge (`vcm`) at eye vertex t − 1, of the path that join (s, t) would make.
    pub merge: bool,
    /// The pixel it lands on for t = 1; None: the sample's own pixel.
    pub pixel: Option<u32>,
    pub weighted: Vec3A,
    pub unweighted: Vec3A,
}

impl StrategyRecord {
    /// Its strategy's index in a `StrategyFilm` of `depth`: joins by
    /// [`strategy_index`], merges after them in the same order.
    pub fn index(&self, depth: u32) -> usize {
        let k = strategy_index(self.s as usize, self.t as usize);
        if self.merge {
            k + strategy_count(depth)
        } else {
            k
        }
    }
}

/// Index of strategy (s, t) among those of at most `depth` scattering events, ordered
/// by path length n = s + t, then by t: n = 2 holds (2, 0)…, n = 3 the next three, …
pub fn strategy_index(s: usize, t: usize) -> usize {
    let n = s + t;
    (n - 1) * n / 2 - 1 + (t - 1)
}

/// How many strategies have at most `depth` scattering events (s + t ≤ depth + 2).
pub fn strategy_count(depth: u32) -> usize {
    let n = depth as usize + 2;
    n * (n + 1) / 2 - 1
}

/// A strategy's estimate before its shadow ray and its weight: the unweighted
/// contribution, the segment that must be unoccluded, and for s = 1 the light point
/// sampled for it.
struct Candidate {
    value: Vec3A,
    shadow: Option<Ray>,
    /// Which end, if any, is a vertex sampled for this strategy alone, left in the
    /// caller's `fresh` slot: the light point of s = 1, or for t = 1 through a thin lens
    /// the camera vertex at the lens point. Kept out of the candidate, which every
    /// strategy returns by value: two optional vertices made it 0.9 KB to copy.
    fresh: Fresh,
    pdfs: JoinPdfs,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Fresh {
    None,
    Light,
    Camera,
}

/// One pixel sample: the radiance for the sample's own pixel, plus splats (t = 1) for
/// whichever pixels the light subpath's vertices project to. With `record_depth` set,
/// every strategy of at most that many bounces is also recorded in
/// `scratch.records`, and traced even where its weight is zero.
#[allow(clippy::too_many_arguments)]
/// One time for the whole sample: both walks and every join (`scene::motion`). Out of
/// line, so that a still scene's samples keep their code as it was.
#[cold]
#[inline(never)]
fn draw_sample_time(sampler: &mut Sampler) {
    sampler.set_dimension(dims::TIME);
    crate::scene::motion::set_sample_time(sampler.next_1d());
}

pub fn sample(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    raster: Vec2,
    strategies: Strategies,
    scratch: &mut BdptScratch,
    splats: &mut Vec<Splat>,
    stats: &mut RayStats,
) -> Vec3A {
    let Strategies {
        integrator,
        max_depth,
        record_depth,
        ..
    } = strategies;
    let cam = ctx.camera;
    let BdptScratch {
        eye,
        light,
        path,
        entries,
        sums,
        records,
        nonfinite,
        covered,
        ..
    } = scratch;
    eye.clear();
    light.clear();
    records.clear();
    *nonfinite = false;
    if ctx.scene.has_motion() {
        draw_sample_time(sampler);
    }
    // The eye walk, unless only light tracing exists. Where the camera ray left the
    // scene, the environment seen there is a strategy like any other (s = 0, or (1, 1)
    // for light tracing); any other background replaces it outside the weights. Light
    // tracing, which has no eye walk, traces the camera ray for that alone.
    *covered = if integrator != IntegratorKind::Lt {
        let reverse_pdfs = integrator != IntegratorKind::Pt;
        eye_walk(ctx, sampler, raster, max_depth, reverse_pdfs, eye, stats)
    } else if ctx.background != Background::Environment {
        eye.push(Vertex::camera(cam.origin, cam.forward));
        let ray = camera_ray(cam, sampler, raster);
        stats.camera += 1;
        ctx.accel.intersect(&ray, f32::INFINITY).is_some()
    } else {
        eye.push(Vertex::camera(cam.origin, cam.forward));
        true
    };
    let mut l = Vec3A::ZERO;
    if let (false, Background::Color(c)) = (*covered, ctx.background) {
        l += c * transmittance_to_infinity(ctx.scene, ctx.media.camera.top());
    }
    // The light walk, unless no strategy it feeds can count (next-event estimation
    // samples its own light points).
    if strategies.light_walk && !ctx.lights.is_empty() {
        light_walk(ctx, sampler, max_depth, light, stats);
    }

    let heuristic = strategies.weights.heuristic_beta().is_some();
    let beta = strategies.weights.heuristic_beta().unwrap_or(1);
    let paper = strategies.weights == Weights::Paper;
    let reads = if integrator == IntegratorKind::Pt {
        JoinReads::PathTracing
    } else {
        JoinReads::All
    };
    entries.fill(eye, light, paper);
    if heuristic && integrator == IntegratorKind::Bdpt {
        sums.fill(
            &entries.eye,
            &entries.light,
            path_ends(ctx, light.first()),
            beta,
        );
    }
    // The vertex a candidate sampled for itself (`Candidate::fresh`).
    let mut fresh = Vertex::camera(cam.origin, cam.forward);
    for t in 1..=eye.len() {
        for s in 0..=light.len().max(1) {
            let n = s + t;
            if n < 2 || n - 2 > max_depth as usize || !mis::exists(integrator, s, t) {
                continue;
            }
            let record = record_depth.is_some_and(|d| n - 2 <= d as usize);
            let mut pixel = None;
            let candidate = if s == 0 {
                if t >= 2 {
                    emitter_hit(ctx, eye, t)
                } else {
                    None
                }
            } else if s == 1 && t >= 2 {
                next_event(ctx, sampler, eye, t, &mut fresh)
            } else if s > light.len() {
                None
            } else if t == 1 {
                camera_join(ctx, sampler, light, s, &mut fresh).map(|(c, p)| {
                    pixel = Some(p);
                    c
                })
            } else {
                join(ctx, eye, light, s, t)
            };
            let Some(c) = candidate else { continue };
            if !c.value.is_finite() {
                // Caught at the source: the sample is counted as rejected by the caller.
                *nonfinite = true;
                continue;
            }
            if c.value == Vec3A::ZERO {
                continue;
            }
            let mut weigh = || {
                let fresh_entry;
                let (mut eye_side, mut light_side) = (&eye[..], &light[..]);
                let (mut eye_entries, mut light_entries) = (&entries.eye[..], &entries.light[..]);
                match c.fresh {
                    Fresh::Light => {
                        fresh_entry = [WalkEntries::entry(&fresh, true, paper)];
                        light_side = std::slice::from_ref(&fresh);
                        light_entries = &fresh_entry;
                    }
                    Fresh::Camera => {
                        fresh_entry = [WalkEntries::entry(&fresh, false, paper)];
                        eye_side = std::slice::from_ref(&fresh);
                        eye_entries = &fresh_entry;
                    }
                    Fresh::None => {}
                }
                if heuristic {
                    // O(1): the walks' running sums and the join's four densities.
                    let (join, ends) =
                        join_densities(ctx, eye_side, light_side, (s, t), c.pdfs, reads);
                    return mis::weight_from_sums::<false>(
                        &eye_entries[..t],
                        &light_entries[light_entries.len() - s..],
                        join,
                        mis::SumsOf {
                            eye: sums.eye(),
                            light: sums.light(),
                            counts: &SampleCounts::ONE,
                            merge: false,
                            light_end_delta: false,
                        },
                        ends,
                        (s, t),
                        beta,
                        integrator,
                    );
                }
                let ends = build_path(
                    ctx,
                    eye_side,
                    light_side,
                    (eye_entries, light_entries),
                    (s, t),
                    c.pdfs,
                    path,
                );
                mis::weight(path, ends, s, t, strategies.weights, integrator)
            };
            // The heuristics never give a feasible strategy zero weight: trace first and
            // weigh only what arrives. The raw-weight schemes often give zero: weigh
            // first and trace only what counts.
            let mut weight = None;
            if !heuristic || record {
                let w = weigh();
                if w == 0.0 && !record {
                    continue;
                }
                weight = Some(w);
            }
            if let Some(ray) = c.shadow {
                stats.shadow += 1;
                if ctx.accel.occluded(&ray, SHADOW_T_MAX) {
                    continue;
                }
            }
            // Called in place: moving the closure into `unwrap_or_else` copies its
            // captures on every join once it is too large to inline.
            let w = match weight {
                Some(w) => w,
                None => weigh(),
            };
            if !w.is_finite() {
                *nonfinite = true;
                continue;
            }
            let weighted = c.value * w;
            if record {
                records.push(StrategyRecord {
                    s: s as u16,
                    t: t as u16,
                    merge: false,
                    pixel,
                    weighted,
                    unweighted: c.value,
                });
            }
            match pixel {
                Some(pixel) if weighted != Vec3A::ZERO => splats.push(Splat {
                    pixel,
                    value: weighted.into(),
                }),
                Some(_) => {}
                None => l += weighted,
            }
        }
    }
    l
}

/// What the pooled estimator (`pool.rs`, docs/algorithm.md §6) adds to `Strategies`
/// for one pass of one tile: the heuristics' sample counts, how joins are chosen, the
/// merging radius, and the factors that make each kind of estimate unbiased.
#[derive(Clone, Copy, Debug)]
pub struct Pooled<'a> {
    pub counts: SampleCounts,
    /// Joins per eye vertex with vertices chosen among the pool's joinable ones;
    /// None: every vertex of one light subpath chosen uniformly.
    pub joins: Option<u32>,
    /// This pass's merging radius (0: no merging). Merges are added to the image
    /// only where the counts merge; a probe (`auto`) finds them to tally them alone.
    pub radius: f32,
    /// Light tracing's splats: pixels over the pass's light subpaths.
    pub splat_scale: f32,
    /// A chosen join: joinable vertices over (joins × light subpaths); 1 for a whole
    /// subpath.
    pub join_scale: f32,
    /// A merge: 1 / (light subpaths · π r²).
    pub merge_scale: f32,
    /// Where the scene moves, the time of the pass in the shutter: every light
    /// subpath and eye walk of a pass is at it, since any eye walk may join any of the
    /// pass's light vertices (`scene::motion`).
    pub time: Option<f32>,
    /// `auto`'s techniques region by region, each mask with its counts (which replace
    /// `counts`); the light subpaths then keep their running sums split by count
    /// (`mis::fill_light_sums_split`) and each strategy recombines them.
    pub masks: Option<&'a Masks>,
    /// Each mask's counts for this pass and tile, and last a probe pixel's.
    pub mask_counts: [SampleCounts; auto::MASKS + 1],
    /// In a probe pass, its sample index and probe fraction: its probe pixels
    /// (`auto::is_probe_pixel`) render with every technique and are tallied.
    pub probe: Option<(u32, u32)>,
}

impl Pooled<'_> {
    /// Whether `pixel` is tallied in this (probe) pass.
    #[inline]
    pub fn is_probe_pixel(&self, pixel: u32) -> bool {
        self.probe
            .is_some_and(|(i, fraction)| auto::is_probe_pixel(pixel, i, fraction))
    }

    /// The technique mask and counts of `pixel`'s region (without masks, every
    /// technique with `counts`).
    #[inline]
    fn counts_at(&self, pixel: u32) -> (u8, &SampleCounts) {
        if self.is_probe_pixel(pixel) {
            return (auto::VCM, &self.mask_counts[auto::MASKS]);
        }
        match self.masks {
            Some(m) => {
                let mask = m.at(pixel);
                (mask, &self.mask_counts[mask as usize])
            }
            None => (auto::VCM, &self.counts),
        }
    }
}

/// A probe pass's tallies (`auto`): what to tally with and where.
pub struct Probe<'a> {
    pub tallier: &'a Tallier,
    pub sink: &'a mut TallySink,
}

impl Probe<'_> {
    /// Tallies one strategy's sample on `pixel` (its unweighted contribution
    /// `value`) from its path record, timed apart from the render's work.
    #[allow(clippy::too_many_arguments)]
    fn tally(
        &mut self,
        ctx: &RenderContext,
        pixel: u32,
        value: Vec3A,
        (eye, light): (Side, Side),
        (s, t): (usize, usize),
        pdfs: JoinPdfs,
        merge: bool,
        path: &mut Vec<PathVertex>,
    ) {
        let start = Instant::now();
        let ends = Side::build_path(ctx, (eye, light), (s, t), pdfs, path);
        let tech = if merge {
            // A merge's light end (the merged vertex's predecessor) keeps its lobe.
            if s >= 1 {
                path[t].delta = s >= 2 && light.walk[s - 1].delta;
            }
            Technique::Merge { k: t - 1 }
        } else {
            Technique::Join { s, t }
        };
        let class = match tech {
            Technique::Merge { .. } => mis::CLASS_MERGE,
            Technique::Join { s, t } => mis::class_of(s, t),
        };
        let q = mis::class_ratio_sums(path, ends, tech, self.tallier.beta());
        self.tallier.add(self.sink, pixel, value, class, &q);
        let phase = self.sink.phase.unwrap_or(Phase::Eye) as usize;
        self.sink.tally_ns[phase] += start.elapsed().as_nanos() as u64;
    }
}

/// One side of a pooled strategy: the vertices, their path-record entries (the
/// light side's reversed) and their running sums.
#[derive(Clone, Copy)]
struct Side<'a> {
    walk: &'a [Vertex],
    entries: &'a [PathVertex],
    sums: &'a [f64],
}

impl Side<'_> {
    /// The path record of strategy (s, t) joining two sides (`build_path`).
    fn build_path(
        ctx: &RenderContext,
        (eye, light): (Side, Side),
        (s, t): (usize, usize),
        pdfs: JoinPdfs,
        path: &mut Vec<PathVertex>,
    ) -> PathEnds {
        let entries = (eye.entries, light.entries);
        build_path(ctx, eye.walk, light.walk, entries, (s, t), pdfs, path)
    }
}

/// A pooled strategy's weight: the heuristics from the running sums with the
/// pass's counts, the raw weightings from the path record (which need no counts:
/// they sum to one over the strategies whatever each takes).
#[allow(clippy::too_many_arguments)]
fn weigh_pooled(
    ctx: &RenderContext,
    strategies: &Strategies,
    counts: &SampleCounts,
    (eye, light): (Side, Side),
    (s, t): (usize, usize),
    pdfs: JoinPdfs,
    merge: Option<bool>,
    path: &mut Vec<PathVertex>,
) -> f32 {
    let Some(beta) = strategies.weights.heuristic_beta() else {
        let ends = Side::build_path(ctx, (eye, light), (s, t), pdfs, path);
        return mis::weight(path, ends, s, t, strategies.weights, strategies.integrator);
    };
    let (join, ends) = join_densities(ctx, eye.walk, light.walk, (s, t), pdfs, JoinReads::All);
    mis::heuristic_weight_from_sums(
        &eye.entries[..t],
        &light.entries[light.entries.len() - s..],
        join,
        mis::SumsOf {
            eye: eye.sums,
            light: light.sums,
            counts,
            merge: merge.is_some(),
            light_end_delta: merge.unwrap_or(false),
        },
        ends,
        (s, t),
        beta,
        strategies.integrator,
    )
}

/// Where a pooled strategy's estimates go when recording (`--write-strategies`): the
/// records, and the longest paths kept (scattering events).
type Recorder<'a> = Option<(&'a mut Vec<StrategyRecord>, u32)>;

/// Which strategy an estimate is, for its record: (s, t), whether it is a merge (on
/// the path of join (s, t)), and the pixel of a splat.
#[derive(Clone, Copy)]
struct Key {
    s: usize,
    t: usize,
    merge: bool,
    pixel: Option<u32>,
}

/// A pooled strategy's weighted estimate (zero where occluded or weighted zero; None
/// if not finite). As in `sample`, the heuristics (which never weigh a feasible
/// strategy zero) trace the shadow ray before weighing, the raw weightings weigh
/// first and trace only what counts, unless it is being recorded.
fn score(
    ctx: &RenderContext,
    (value, shadow): (Vec3A, Option<Ray>),
    key: Key,
    heuristic: bool,
    weigh: impl FnOnce() -> f32,
    stats: &mut RayStats,
    recorder: &mut Recorder,
) -> Option<Vec3A> {
    let n = key.s + key.t;
    let record = recorder.as_ref().is_some_and(|(_, d)| n - 2 <= *d as usize);
    let visible = |stats: &mut RayStats| match shadow {
        Some(ray) => {
            stats.shadow += 1;
            !ctx.accel.occluded(&ray, SHADOW_T_MAX)
        }
        None => true,
    };
    let w = if heuristic {
        if !visible(stats) {
            return Some(Vec3A::ZERO);
        }
        weigh()
    } else {
        let w = weigh();
        if (w == 0.0 && !record) || !visible(stats) {
            return Some(Vec3A::ZERO);
        }
        w
    };
    let v = value * w;
    if !v.is_finite() {
        return None;
    }
    if let (true, Some((records, _))) = (record, recorder) {
        records.push(StrategyRecord {
            s: key.s as u16,
            t: key.t as u16,
            merge: key.merge,
            pixel: key.pixel,
            weighted: v,
            unweighted: value,
        });
    }
    Some(v)
}

/// Whether a scored estimate arrived (visible, weighted and finite): what a probe
/// tallies.
#[inline]
fn arrived(v: Option<Vec3A>) -> bool {
    v.is_some_and(|v| v != Vec3A::ZERO)
}

/// Adds a scored estimate to `l`; false if it was not finite.
#[inline]
fn add(v: Option<Vec3A>, l: &mut Vec3A) -> bool {
    match v {
        Some(v) => {
            *l += v;
            true
        }
        None => false,
    }
}

/// One light subpath of a pooled pass: walked from `sampler` (started on the
/// subpath's own stream), every vertex joined to the camera (t = 1, splatted, scaled
/// by `pooled.splat_scale`), and kept in `pool` with its entries and running sums for
/// the eye walks. Returns false if an estimate was not finite (and dropped).
#[allow(clippy::too_many_arguments)]
pub fn light_subpath(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    strategies: Strategies,
    pooled: &Pooled,
    scratch: &mut BdptScratch,
    pool: &mut LightPart,
    splats: &mut Vec<Splat>,
    stats: &mut RayStats,
    mut probe: Option<&mut Probe>,
) -> bool {
    let cam = ctx.camera;
    let BdptScratch {
        eye,
        light,
        path,
        entries,
        sums,
        split,
        combined,
        records,
        ..
    } = scratch;
    if let Some(time) = pooled.time {
        crate::scene::motion::set_sample_time(time);
    }
    light.clear();
    records.clear();
    let mut recorder: Recorder = strategies.record_depth.map(|d| (&mut *records, d));
    if !ctx.lights.is_empty() {
        light_walk(ctx, sampler, strategies.max_depth, light, stats);
    }
    let paper = strategies.weights == Weights::Paper;
    let heuristic = strategies.weights.heuristic_beta().is_some();
    eye.clear();
    eye.push(Vertex::camera(cam.origin, cam.forward));
    entries.fill(eye, light, paper);
    let ends = path_ends(ctx, light.first());
    // The running sums' exponent; the raw weightings read the path record instead.
    let beta = strategies.weights.heuristic_beta().unwrap_or(1);
    if pooled.masks.is_some() {
        mis::fill_light_sums_split(split, &entries.light, ends.delta_light, beta);
    } else {
        sums.fill_light(&entries.light, ends.delta_light, beta, &pooled.counts);
    }
    sums.fill_eye(&entries.eye, ends.pinhole, beta, &pooled.counts);
    let mut finite = true;
    let mut fresh = Vertex::camera(cam.origin, cam.forward);
    for s in 1..=light.len() {
        if s - 1 > strategies.max_depth as usize {
            break;
        }
        let Some((c, pixel)) = camera_join(ctx, sampler, light, s, &mut fresh) else {
            continue;
        };
        if !c.value.is_finite() {
            finite = false;
            continue;
        }
        if c.value == Vec3A::ZERO {
            continue;
        }
        // Under masks, light tracing only where the pixel's region has it, weighted
        // with that region's counts.
        let (mask, counts) = pooled.counts_at(pixel);
        if mask & auto::LIGHT_TRACE == 0 {
            continue;
        }
        if pooled.masks.is_some() {
            mis::combine_light_sums(split, counts, beta, combined);
        }
        let light_sums = if pooled.masks.is_some() {
            &combined[..]
        } else {
            sums.light()
        };
        let fresh_entry = [WalkEntries::entry(&fresh, false, paper)];
        let eye_side = match c.fresh {
            Fresh::Camera => Side {
                walk: std::slice::from_ref(&fresh),
                entries: &fresh_entry,
                sums: sums.eye(),
            },
            _ => Side {
                walk: eye,
                entries: &entries.eye,
                sums: sums.eye(),
            },
        };
        let light_side = Side {
            walk: light,
            entries: &entries.light,
            sums: light_sums,
        };
        let weigh = || {
            weigh_pooled(
                ctx,
                &strategies,
                counts,
                (eye_side, light_side),
                (s, 1),
                c.pdfs,
                None,
                path,
            )
        };
        let estimate = (c.value * pooled.splat_scale, c.shadow);
        let key = Key {
            s,
            t: 1,
            merge: false,
            pixel: Some(pixel),
        };
        match score(ctx, estimate, key, heuristic, weigh, stats, &mut recorder) {
            None => finite = false,
            Some(v) if v != Vec3A::ZERO => {
                splats.push(Splat {
                    pixel,
                    value: v.into(),
                });
                if let (Some(p), true) = (probe.as_deref_mut(), pooled.is_probe_pixel(pixel)) {
                    // A splat is an estimate for the whole image (the film divides
                    // splats by its pixels): for one pixel it is worth 1/pixels of
                    // that, as an eye walk's estimate of its own pixel is.
                    let pixels = (cam.width * cam.height) as f32;
                    let sides = (eye_side, light_side);
                    let value = c.value / pixels;
                    p.tally(ctx, pixel, value, sides, (s, 1), c.pdfs, false, path);
                }
            }
            Some(_) => {}
        }
    }
    let kept = if pooled.masks.is_some() {
        &split[..]
    } else {
        sums.light()
    };
    pool.push(light, &entries.light, kept);
    finite
}

/// One pixel sample of a pooled pass: the eye walk, its emitter hits and next-event
/// estimation as in [`sample`], its joins with the pass's light subpaths (`pool`), and
/// with `vcm` its merges with the light vertices within the pass's radius. `pixel`
/// is the sample's own (its region's mask, and the probe's tallies).
#[allow(clippy::too_many_arguments)]
pub fn sample_pooled(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    (raster, pixel): (Vec2, u32),
    strategies: Strategies,
    pooled: &Pooled,
    pool: &LightPool,
    scratch: &mut BdptScratch,
    stats: &mut RayStats,
    mut probe: Option<&mut Probe>,
) -> Vec3A {
    let cam = ctx.camera;
    let max_depth = strategies.max_depth as usize;
    let BdptScratch {
        eye,
        path,
        entries,
        sums,
        combined,
        whole: whole_sums,
        records,
        nonfinite,
        covered,
        ..
    } = scratch;
    eye.clear();
    records.clear();
    let mut recorder: Recorder = strategies.record_depth.map(|d| (&mut *records, d));
    *nonfinite = false;
    if let Some(time) = pooled.time {
        crate::scene::motion::set_sample_time(time);
    }
    let (mask, counts) = pooled.counts_at(pixel);
    // A probe finds merges to tally them; the image merges only where counts do.
    let merge_image = counts.merge > 0.0;
    let merging = pooled.radius > 0.0 && mask & auto::MERGE != 0;
    let joining = mask & auto::JOINS != 0;
    *covered = eye_walk(ctx, sampler, raster, strategies.max_depth, true, eye, stats);
    let mut l = Vec3A::ZERO;
    if let (false, Background::Color(c)) = (*covered, ctx.background) {
        l += c * transmittance_to_infinity(ctx.scene, ctx.media.camera.top());
    }
    let paper = strategies.weights == Weights::Paper;
    let heuristic = strategies.weights.heuristic_beta().is_some();
    // The running sums' exponent; the raw weightings read the path record instead.
    let beta = strategies.weights.heuristic_beta().unwrap_or(1);
    entries.fill(eye, &[], paper);
    sums.fill_eye(&entries.eye, cam.is_perspective(), beta, counts);
    let eye_side = Side {
        walk: eye,
        entries: &entries.eye,
        sums: sums.eye(),
    };
    // A whole light subpath for every eye vertex, chosen once per sample.
    let whole = match (pooled.joins, pool.path_count()) {
        (None, n) if n > 0 && joining => {
            sampler.set_dimension(dims::LIGHT_START);
            Some(pool.nth_path(((sampler.next_1d() * n as f32) as usize).min(n - 1)))
        }
        _ => None,
    };
    // Under masks, the whole subpath's sums recombined with this region's counts.
    if let (Some(p), true) = (whole, pooled.masks.is_some()) {
        mis::combine_light_sums(pool.path(p).2, counts, beta, whole_sums);
    }
    let timer = |probe: &Option<&mut Probe>| probe.as_ref().map(|_| Instant::now());
    let (mut join_ns, mut merge_ns) = (0u64, 0u64);
    let mut fresh = Vertex::camera(cam.origin, cam.forward);
    let mut ok = true;
    let no_light = Side {
        walk: &[],
        entries: &[],
        sums: &[],
    };
    for t in 2..=eye.len() {
        if t - 2 > max_depth {
            break;
        }
        if let Some(p) = probe.as_deref_mut() {
            p.sink.phase = Some(Phase::Eye);
        }
        // s = 0: the eye walk reached an emitter.
        if let Some(c) = emitter_hit(ctx, eye, t) {
            if !c.value.is_finite() {
                ok = false;
            } else {
                let weigh = || {
                    weigh_pooled(
                        ctx,
                        &strategies,
                        counts,
                        (eye_side, no_light),
                        (0, t),
                        c.pdfs,
                        None,
                        path,
                    )
                };
                let key = Key {
                    s: 0,
                    t,
                    merge: false,
                    pixel: None,
                };
                let v = score(
                    ctx,
                    (c.value, None),
                    key,
                    heuristic,
                    weigh,
                    stats,
                    &mut recorder,
                );
                if let (Some(p), true) = (probe.as_deref_mut(), arrived(v)) {
                    let sides = (eye_side, no_light);
                    p.tally(ctx, pixel, c.value, sides, (0, t), c.pdfs, false, path);
                }
                ok &= add(v, &mut l);
            }
        }
        // s = 1: next-event estimation.
        if t - 1 <= max_depth {
            if let Some(c) = next_event(ctx, sampler, eye, t, &mut fresh) {
                if !c.value.is_finite() {
                    ok = false;
                } else if c.value != Vec3A::ZERO {
                    let fresh_entry = [WalkEntries::entry(&fresh, true, paper)];
                    let light_side = Side {
                        walk: std::slice::from_ref(&fresh),
                        entries: &fresh_entry,
                        sums: &[],
                    };
                    let weigh = || {
                        weigh_pooled(
                            ctx,
                            &strategies,
                            counts,
                            (eye_side, light_side),
                            (1, t),
                            c.pdfs,
                            None,
                            path,
                        )
                    };
                    let key = Key {
                        s: 1,
                        t,
                        merge: false,
                        pixel: None,
                    };
                    let estimate = (c.value, c.shadow);
                    let v = score(ctx, estimate, key, heuristic, weigh, stats, &mut recorder);
                    if let (Some(p), true) = (probe.as_deref_mut(), arrived(v)) {
                        let sides = (eye_side, light_side);
                        p.tally(ctx, pixel, c.value, sides, (1, t), c.pdfs, false, path);
                    }
                    ok &= add(v, &mut l);
                }
            }
        }
        let ee = &eye[t - 1];
        if ee.bsdf.is_none_or(|b| b.is_delta()) {
            continue;
        }
        // s ≥ 2: joins with light vertices.
        let started = timer(&probe);
        if let Some(p) = probe.as_deref_mut() {
            p.sink.phase = Some(Phase::Join);
        }
        let mut join_with = |p: PathRef,
                             j: usize,
                             scale: f32,
                             l: &mut Vec3A,
                             recorder: &mut Recorder,
                             probe: &mut Option<&mut Probe>|
         -> bool {
            let s = j + 1;
            if s + t - 2 > max_depth {
                return true;
            }
            let (walk, entries, sums) = pool.path(p);
            let sums = if pooled.masks.is_some() {
                &whole_sums[..]
            } else {
                sums
            };
            let Some(c) = join(ctx, eye, walk, s, t) else {
                return true;
            };
            if !c.value.is_finite() {
                return false;
            }
            let light_side = Side {
                walk,
                entries,
                sums,
            };
            let weigh = || {
                weigh_pooled(
                    ctx,
                    &strategies,
                    counts,
                    (eye_side, light_side),
                    (s, t),
                    c.pdfs,
                    None,
                    path,
                )
            };
            let key = Key {
                s,
                t,
                merge: false,
                pixel: None,
            };
            let estimate = (c.value * scale, c.shadow);
            let v = score(ctx, estimate, key, heuristic, weigh, stats, recorder);
            if let (Some(pr), true) = (probe.as_deref_mut(), arrived(v)) {
                let sides = (eye_side, light_side);
                pr.tally(ctx, pixel, c.value, sides, (s, t), c.pdfs, false, path);
            }
            add(v, l)
        };
        match (whole, pooled.joins) {
            (Some(p), _) => {
                for j in 1..pool.len_of(p) {
                    ok &= join_with(p, j, 1.0, &mut l, &mut recorder, &mut probe);
                }
            }
            (None, Some(n)) if !pool.joinable.is_empty() && joining => {
                // Stratified over the joinable vertices: each choice uniform.
                sampler.set_dimension(dims::light_bounce(t as u32 - 2));
                let u = sampler.next_1d();
                let count = pool.joinable.len();
                for k in 0..n {
                    let x = (u + k as f32 / n as f32).fract();
                    let i = pool.joinable[((x * count as f32) as usize).min(count - 1)];
                    let (p, j) = pool.locate(i);
                    ok &= join_with(p, j, pooled.join_scale, &mut l, &mut recorder, &mut probe);
                }
            }
            _ => {}
        }
        if let Some(s) = started {
            join_ns += s.elapsed().as_nanos() as u64;
        }
        // Merging with the light vertices near the eye vertex.
        if merging && ee.kind == VertexKind::Surface {
            let started = timer(&probe);
            if let Some(p) = probe.as_deref_mut() {
                p.sink.phase = Some(Phase::Merge);
            }
            let bsdf = ee.bsdf.as_ref().expect("surface vertex");
            let wo = Vertex::towards_prev(eye, t - 1);
            pool.grid.query(ee.p, |i| {
                let (p, j) = pool.locate(i);
                if t + j - 2 > max_depth {
                    return;
                }
                let (walk, entries, sums) = pool.path(p);
                let lv = &walk[j];
                let wi = Vertex::towards_prev(walk, j);
                let (f, towards, back) = bsdf.eval_pdfs(wo, wi, TransportMode::Radiance);
                if f == Vec3A::ZERO {
                    return;
                }
                let value = ee.beta * f * lv.beta * pooled.merge_scale;
                if !value.is_finite() {
                    ok = false;
                    return;
                }
                // Weighted on the path of join (j, t): the merged light vertex's
                // predecessor is its light end.
                let mut light_side = Side {
                    walk: &walk[..j],
                    entries: &entries[entries.len() - j..],
                    sums,
                };
                let pdfs = JoinPdfs {
                    eye: Some((towards, back)),
                    light: None,
                };
                if let Some(p) = probe.as_deref_mut() {
                    // The tally reads the path record, not the running sums.
                    let sides = (eye_side, light_side);
                    p.tally(ctx, pixel, value, sides, (j, t), pdfs, true, path);
                }
                if !merge_image {
                    return;
                }
                if pooled.masks.is_some() {
                    mis::combine_light_sums(sums, counts, beta, combined);
                    light_side.sums = combined;
                }
                let weigh = || {
                    weigh_pooled(
                        ctx,
                        &strategies,
                        counts,
                        (eye_side, light_side),
                        (j, t),
                        pdfs,
                        Some(j >= 2 && walk[j - 1].delta),
                        path,
                    )
                };
                let key = Key {
                    s: j,
                    t,
                    merge: true,
                    pixel: None,
                };
                ok &= add(
                    score(
                        ctx,
                        (value, None),
                        key,
                        heuristic,
                        weigh,
                        stats,
                        &mut recorder,
                    ),
                    &mut l,
                );
            });
            if let Some(s) = started {
                merge_ns += s.elapsed().as_nanos() as u64;
            }
        }
    }
    if let Some(p) = probe {
        p.sink.phase = None;
        p.sink.join_merge_ns = [join_ns, merge_ns];
    }
    *nonfinite = !ok;
    l
}

/// The eye walk from the camera ray through `raster` into `eye` (camera first);
/// whether that ray hit the scene (the pixel's coverage).
#[inline(always)]
fn eye_walk(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    raster: Vec2,
    max_depth: u32,
    reverse_pdfs: bool,
    eye: &mut Vec<Vertex>,
    stats: &mut RayStats,
) -> bool {
    let cam = ctx.camera;
    let ray = camera_ray(cam, sampler, raster);
    let mut camera = Vertex::camera(ray.origin, cam.forward);
    camera.medium = ctx.media.camera.top();
    camera.beyond = camera.medium;
    eye.push(camera);
    let start = WalkStart {
        ray,
        pdf_dir: cam.pdf_direction(ray.origin, ray.dir),
        beta: Vec3A::ONE,
        mode: TransportMode::Radiance,
        max_bounces: max_depth,
        reverse_pdfs,
        media: ctx.media.camera,
    };
    random_walk(ctx, sampler, start, eye, stats);
    eye.get(1).is_some_and(|v| v.kind == VertexKind::Surface)
}

/// The camera ray through `raster`, from a lens point where the camera has a lens.
fn camera_ray(cam: &crate::camera::Camera, sampler: &mut Sampler, raster: Vec2) -> Ray {
    if cam.lens.is_some() {
        sampler.set_dimension(dims::LENS);
        cam.generate_lens_ray(raster, sampler.next_2d())
    } else {
        cam.generate_ray(raster)
    }
}

/// s = 0: the eye walk reached an emitter at z_{t−1}.
// Inlined into each caller: `sample` kept them inline before the pooled
// estimator called them too, and a call costs more than the candidate it returns.
#[inline(always)]
fn emitter_hit(ctx: &RenderContext, eye: &[Vertex], t: usize) -> Option<Candidate> {
    let v = &eye[t - 1];
    let le = if !v.at_infinity {
        emission(ctx.scene, v.hit.as_ref()?, v.wo)
    } else if t == 2 && ctx.background != Background::Environment {
        // The camera ray itself: the background replaces it (`sample`).
        return None;
    } else {
        ctx.lights.environment_radiance(v.ng)
    };
    if le == Vec3A::ZERO {
        return None;
    }
    Some(Candidate {
        value: v.beta * le,
        shadow: None,
        fresh: Fresh::None,
        pdfs: JoinPdfs::default(),
    })
}

/// s = 1: a fresh point on an emitter joined to z_{t−1} (next-event estimation).
// Inlined into each caller: `sample` kept them inline before the pooled
// estimator called them too, and a call costs more than the candidate it returns.
#[inline(always)]
fn next_event(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    eye: &[Vertex],
    t: usize,
    fresh: &mut Vertex,
) -> Option<Candidate> {
    let v = &eye[t - 1];
    let bsdf = v.bsdf.as_ref()?;
    if bsdf.is_delta() || ctx.lights.is_empty() {
        return None;
    }
    sampler.set_dimension(dims::bounce(t as u32 - 2) + dims::LIGHT_SELECT);
    let u_sel = sampler.next_1d();
    let u_pos = sampler.next_2d();
    let mut ls = ctx.lights.sample(ctx.scene, u_sel, u_pos)?;
    // An emitter at infinity (a directional light, the environment) arrives along its
    // direction, from a point beyond the scene; no 1/r² (its density is per solid
    // angle, a directional light's radiant quantity irradiance).
    if ls.infinite {
        ls.p = ctx.lights.disk.far_point(v.p, ls.n);
    }
    let d = ls.p - v.p;
    let d2 = d.length_squared();
    if d2 == 0.0 || !d2.is_finite() {
        return None;
    }
    let wi = if ls.infinite { ls.n } else { d / d2.sqrt() };
    // The cheap tests first: most light points of a room face away from most of its
    // surfaces, or lie below them. `ls.n` is the hit's `ng` (the same face normal).
    let cos_l = if ls.delta_pos || ls.infinite {
        1.0
    } else {
        let cos = ls.n.dot(-wi);
        if !ctx.scene.material_of(ls.prim).double_sided && cos <= 0.0 {
            return None;
        }
        cos.abs()
    };
    if cos_l == 0.0 {
        return None;
    }
    let wo = Vertex::towards_prev(eye, t - 1);
    let (f, towards, back) = bsdf.eval_pdfs(wo, wi, TransportMode::Radiance);
    if f == Vec3A::ZERO {
        return None;
    }
    let (le, hit) = if ls.infinite && !ls.delta_pos {
        (ls.intensity, None)
    } else if ls.delta_pos {
        (ctx.lights.punctual_intensity(ls.emitter, -wi), None)
    } else {
        let hit = crate::shading::light_sample_point(ctx.scene, ls.prim, ls.b.x, ls.b.y);
        (sampled_emission(ctx.scene, &hit, -wi), Some(hit))
    };
    if le == Vec3A::ZERO {
        return None;
    }
    *fresh = Vertex::at_light_sample(&ls, hit, le);
    let g = wi.dot(v.ns).abs() * cos_l / if ls.infinite { 1.0 } else { d2 };
    let tr = transmittance(ctx.scene, v.medium_towards(wi), d2.sqrt());
    Some(Candidate {
        value: v.beta * f * le * tr * (g / ls.pdf_pos),
        shadow: Some(shadow_ray(v.ray_end(ls.p - v.p), fresh.ray_end(v.p - ls.p))),
        fresh: Fresh::Light,
        pdfs: JoinPdfs {
            eye: Some((towards, back)),
            light: None,
        },
    })
}

/// s ≥ 2, t ≥ 2: light vertex x_{s−1} joined to eye vertex z_{t−1}.
// Inlined into each caller: `sample` kept them inline before the pooled
// estimator called them too, and a call costs more than the candidate it returns.
#[inline(always)]
fn join(
    ctx: &RenderContext,
    eye: &[Vertex],
    light: &[Vertex],
    s: usize,
    t: usize,
) -> Option<Candidate> {
    let (le, ee) = (&light[s - 1], &eye[t - 1]);
    let (bl, be) = (le.bsdf.as_ref()?, ee.bsdf.as_ref()?);
    if bl.is_delta() || be.is_delta() {
        return None;
    }
    let d = le.p - ee.p;
    let d2 = d.length_squared();
    if d2 == 0.0 || !d2.is_finite() {
        return None;
    }
    let w_el = d / d2.sqrt();
    let (wo_e, wo_l) = (
        Vertex::towards_prev(eye, t - 1),
        Vertex::towards_prev(light, s - 1),
    );
    let (fe, e_towards, e_back) = be.eval_pdfs(wo_e, w_el, TransportMode::Radiance);
    let (fl, l_towards, l_back) = bl.eval_pdfs(wo_l, -w_el, TransportMode::Importance);
    if fe == Vec3A::ZERO || fl == Vec3A::ZERO {
        return None;
    }
    let g = w_el.dot(ee.ns).abs() * w_el.dot(le.ns).abs() / d2;
    // The segment runs through the eye vertex's volume, or the one it crosses into
    // at a rough boundary.
    let tr = transmittance(ctx.scene, ee.medium_towards(w_el), d2.sqrt());
    let value = ee.beta * fe * fl * le.beta * tr * g;
    if value == Vec3A::ZERO {
        return None;
    }
    Some(Candidate {
        value,
        shadow: Some(shadow_ray(ee.ray_end(le.p - ee.p), le.ray_end(ee.p - le.p))),
        fresh: Fresh::None,
        pdfs: JoinPdfs {
            eye: Some((e_towards, e_back)),
            light: Some((l_towards, l_back)),
        },
    })
}

/// t = 1: light vertex x_{s−1} joined to the camera; returns the pixel it projects to.
/// Through a thin lens, the camera end is a point sampled on the lens (its 1/A_lens
/// density cancels the lens's importance per area, see `camera.rs`).
// Inlined into each caller: `sample` kept them inline before the pooled
// estimator called them too, and a call costs more than the candidate it returns.
#[inline(always)]
fn camera_join(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    light: &[Vertex],
    s: usize,
    fresh: &mut Vertex,
) -> Option<(Candidate, u32)> {
    let cam = ctx.camera;
    if !cam.is_perspective() {
        return None;
    }
    let from = if cam.lens.is_some() {
        sampler.set_dimension(dims::light_bounce(s as u32 - 1) + dims::CAMERA_LENS);
        cam.lens_point(sampler.next_2d())
    } else {
        cam.origin
    };
    let v = &light[s - 1];
    if v.at_infinity {
        return environment_seen(ctx, v, from, fresh);
    }
    let to_cam = from - v.p;
    let d2 = to_cam.length_squared();
    if d2 == 0.0 || !d2.is_finite() {
        return None;
    }
    let w = to_cam / d2.sqrt();
    let raster = cam.raster_from(from, v.p)?;
    let we = cam.importance(from, -w);
    let cos_cam = (-w).dot(cam.forward);
    if we == 0.0 || cos_cam <= 0.0 {
        return None;
    }
    let mut pdfs = JoinPdfs::default();
    let throughput = match v.kind {
        VertexKind::Light => {
            let hit = v.hit?; // a pinhole never sees a point light
            sampled_emission(ctx.scene, &hit, w) / v.pdf_fwd * w.dot(v.ng).abs()
        }
        VertexKind::Surface => {
            let bsdf = v.bsdf.as_ref().expect("surface vertex");
            if bsdf.is_delta() {
                return None;
            }
            let wo = Vertex::towards_prev(light, s - 1);
            let (f, towards, back) = bsdf.eval_pdfs(wo, w, TransportMode::Importance);
            pdfs.light = Some((towards, back));
            v.beta * f * w.dot(v.ns).abs()
        }
        VertexKind::Camera => return None,
    };
    if throughput == Vec3A::ZERO {
        return None;
    }
    let pixel = raster.y as u32 * cam.width + raster.x as u32;
    let tr = transmittance(ctx.scene, v.medium_towards(w), d2.sqrt());
    Some((
        Candidate {
            value: throughput * tr * (we * cos_cam / d2),
            shadow: Some(shadow_ray(v.ray_end(from - v.p), RayEnd::exact(from))),
            fresh: if cam.lens.is_some() {
                *fresh = Vertex::camera(from, cam.forward);
                Fresh::Camera
            } else {
                Fresh::None
            },
            pdfs,
        },
        pixel,
    ))
}

/// (1, 1) for the environment: the light walk's origin, a direction at infinity,
/// seen by the camera from `from` (the pinhole or a lens point). In solid angle the
/// estimate is Le · W_e · cos θ_camera / p(ω), the geometry term's 1/r² and the
/// light's cosine gone with the area measure.
fn environment_seen(
    ctx: &RenderContext,
    v: &Vertex,
    from: Vec3A,
    fresh: &mut Vertex,
) -> Option<(Candidate, u32)> {
    let cam = ctx.camera;
    if v.delta || ctx.background != Background::Environment {
        // A directional light is a delta direction no camera sees; another
        // background replaces what camera rays see (`emitter_hit`).
        return None;
    }
    let d = v.ng;
    let far = ctx.lights.disk.far_point(from, d);
    let raster = cam.raster_from(from, far)?;
    let we = cam.importance(from, d);
    let cos_cam = d.dot(cam.forward);
    if we == 0.0 || cos_cam <= 0.0 {
        return None;
    }
    let pixel = raster.y as u32 * cam.width + raster.x as u32;
    let tr = transmittance_to_infinity(ctx.scene, ctx.media.camera.top());
    Some((
        Candidate {
            value: v.beta * tr * (we * cos_cam),
            shadow: Some(shadow_ray(RayEnd::exact(from), RayEnd::exact(far))),
            fresh: if cam.lens.is_some() {
                *fresh = Vertex::camera(from, cam.forward);
                Fresh::Camera
            } else {
                Fresh::None
            },
            pdfs: JoinPdfs::default(),
        },
        pixel,
    ))
}

#[cfg(test)]
mod tests {
    //! The path record of every strategy, checked against densities recomputed from
    //! the path's vertices alone, on real walks through the shipped scenes: this is
    //! what makes a path's weights the same whichever strategy built it. The weights
    //! of all strategies of each of these paths then sum to one.
    use super::*;
    use crate::camera::{image_size, Camera};
    use crate::lights::Lights;
    use crate::sampler::SamplerKind;

    /// The densities the candidates' BSDF evaluations hand to `build_path`, evaluated
    /// as `next_event`, `join` and `camera_join` do; None where the candidate would
    /// have been dropped (the BSDF value is zero).
    fn candidate_pdfs(eye: &[Vertex], light: &[Vertex], s: usize, t: usize) -> Option<JoinPdfs> {
        let mut pdfs = JoinPdfs::default();
        if s == 0 {
            return Some(pdfs);
        }
        let (ee, le) = (&eye[t - 1], &light[s - 1]);
        let w = ee.dir_to(le)?;
        if t >= 2 {
            let wo = Vertex::towards_prev(eye, t - 1);
            let (f, towards, back) = ee.bsdf?.eval_pdfs(wo, w, TransportMode::Radiance);
            if f == Vec3A::ZERO {
                return None;
            }
            pdfs.eye = Some((towards, back));
        }
        if s >= 2 {
            let wo = Vertex::towards_prev(light, s - 1);
            let (f, towards, back) = le.bsdf?.eval_pdfs(wo, -w, TransportMode::Importance);
            if f == Vec3A::ZERO {
                return None;
            }
            pdfs.light = Some((towards, back));
        }
        Some(pdfs)
    }

    /// The full path's densities from its vertices (camera first), as docs/algorithm.md §2
    /// defines them: the eye walk's density for each vertex, the light walk's, with
    /// zero next to a delta scattering event (both constructions store zero there).
    fn reference_path(ctx: &RenderContext, z: &[Vertex], delta: &[bool]) -> Vec<PathVertex> {
        let n = z.len();
        let light_end = &z[n - 1];
        (0..n)
            .map(|k| {
                let pdf_cam = match k {
                    0 => 1.0,
                    1 => pdf_towards(ctx, None, &z[0], &z[1]),
                    _ if delta[k - 1] => 0.0,
                    _ => pdf_towards(ctx, Some(&z[k - 2]), &z[k - 1], &z[k]),
                };
                let pdf_light = if k == n - 1 {
                    // The light walk's start: its position density (an emitter hit by
                    // the eye walk: the density of choosing that point).
                    match (light_end.kind, light_end.hit) {
                        // The environment, reached by either walk: the density of
                        // choosing its direction.
                        _ if light_end.at_infinity && !light_end.delta => {
                            ctx.lights.pdf_environment(light_end.ng)
                        }
                        (VertexKind::Light, _) => light_end.pdf_fwd,
                        (_, Some(h)) => ctx.lights.pdf_pos_in(h.inst, h.prim, h.b),
                        _ => 0.0,
                    }
                } else if k == n - 2 {
                    let as_light = match light_end.kind {
                        VertexKind::Light => *light_end,
                        _ => Vertex::light(
                            light_end.hit,
                            light_end.p,
                            light_end.ng,
                            Vec3A::ZERO,
                            0.0,
                            false,
                            u32::MAX,
                        ),
                    };
                    pdf_towards(ctx, None, &as_light, &z[k])
                } else if delta[k + 1] {
                    0.0
                } else {
                    pdf_towards(ctx, Some(&z[k + 2]), &z[k + 1], &z[k])
                };
                PathVertex {
                    pdf_cam,
                    pdf_light,
                    delta: delta[k],
                    specularity: z[k].bsdf.map(|b| b.specularity()).unwrap_or(0.0),
                }
            })
            .collect()
    }

    /// Equal to float precision: the walks and the reference evaluate the same
    /// expressions on the same points.
    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) + 1e-30
    }

    /// Walks `samples` paths through the scene and checks every strategy's record.
    /// Returns how many full paths were checked, and how many of them as path
    /// tracing's strategies too.
    fn check_scene(
        rel: &str,
        samples: u32,
        lens: Option<(f32, f32)>,
        env: Option<crate::environment::Environment>,
    ) -> (usize, usize) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
        let scene = crate::scene::load(&path, &Default::default()).unwrap();
        let desc = scene.cameras.first();
        let (w, h) = image_size(desc, Some(32), Some(32));
        let mut camera = Camera::from_desc(desc.unwrap(), w, h);
        if let Some((aperture, focus)) = lens {
            camera = camera.with_lens(aperture, focus).unwrap();
        }
        let lights = Lights::with_environment(&scene, env);
        let accel = crate::accel::build(&scene, crate::accel::Backend::Bvh).unwrap();
        let ctx = RenderContext::new(&scene, accel.query.as_ref(), &lights, &camera);
        let strategies = Strategies {
            integrator: IntegratorKind::Bdpt,
            weights: Weights::Power,
            max_depth: 8,
            record_depth: None,
            light_walk: true,
        };
        let mut sampler = Sampler::new(SamplerKind::Stratified, 7, 1);
        let mut scratch = BdptScratch::default();
        let (mut splats, mut stats) = (Vec::new(), RayStats::default());
        let mut built = Vec::new();
        let (mut checked, mut pt_checked) = (0, 0);
        for i in 0..samples {
            let pixel = i % (w * h);
            sampler.start(pixel, i / (w * h));
            sampler.set_dimension(dims::PIXEL);
            let raster = Vec2::new((pixel % w) as f32, (pixel / w) as f32) + sampler.next_2d();
            sample(
                &ctx,
                &mut sampler,
                raster,
                strategies,
                &mut scratch,
                &mut splats,
                &mut stats,
            );
            let (eye, light) = (scratch.eye.clone(), scratch.light.clone());
            // The running sums of both heuristics, from the walks as `sample` makes them.
            let mut walk_entries = WalkEntries::default();
            walk_entries.fill(&eye, &light, false);
            let walk_ends = path_ends(&ctx, light.first());
            let mut sums = [PartialSums::default(), PartialSums::default()];
            for (beta, sums) in [1, 2].into_iter().zip(&mut sums) {
                sums.fill(&walk_entries.eye, &walk_entries.light, walk_ends, beta);
            }
            // A fresh light point, as next-event estimation samples it.
            let ls = lights.sample(&scene, sampler.next_1d(), sampler.next_2d());
            for t in 1..=eye.len() {
                for s in 0..=light.len() {
                    let n = s + t;
                    if n < 2 {
                        continue;
                    }
                    let fresh;
                    let light_side: &[Vertex] = if s == 1 && t >= 2 {
                        let Some(ls) = ls else { continue };
                        let hit = (!ls.delta_pos && !ls.infinite).then(|| {
                            crate::shading::light_sample_point(&scene, ls.prim, ls.b.x, ls.b.y)
                        });
                        fresh = [Vertex::at_light_sample(&ls, hit, Vec3A::ONE)];
                        &fresh
                    } else {
                        &light
                    };
                    // Only constructions the integrator makes: no join at a delta
                    // vertex, emitter hits only on emitters.
                    let ee = &eye[t - 1];
                    if s == 0 {
                        let on_emitter = ee.at_infinity
                            || ee.hit.is_some_and(|h| lights.is_emitter_in(h.inst, h.prim));
                        if t < 2 || !on_emitter {
                            continue;
                        }
                    } else {
                        let le = &light_side[s - 1];
                        if ee.bsdf.is_some_and(|b| b.is_delta())
                            || le.bsdf.is_some_and(|b| b.is_delta())
                        {
                            continue;
                        }
                        if t >= 2 && ee.kind != VertexKind::Surface {
                            continue;
                        }
                    }
                    let Some(pdfs) = candidate_pdfs(&eye, light_side, s, t) else {
                        continue;
                    };
                    let mut entries = WalkEntries::default();
                    entries.fill(&eye, light_side, true);
                    let ends = build_path(
                        &ctx,
                        &eye,
                        light_side,
                        (&entries.eye, &entries.light),
                        (s, t),
                        pdfs,
                        &mut built,
                    );
                    let mut z: Vec<Vertex> = eye[..t].to_vec();
                    z.extend(light_side[..s].iter().rev());
                    let mut delta: Vec<bool> = z.iter().map(|v| v.delta).collect();
                    delta[t - 1] = false;
                    delta[n - 1] = false;
                    if s > 0 {
                        delta[t] = false;
                    }
                    let reference = reference_path(&ctx, &z, &delta);
                    for k in 0..n {
                        let (a, b) = (built[k], reference[k]);
                        assert_eq!(a.delta, b.delta, "{rel} ({s},{t}) vertex {k}: delta");
                        assert!(
                            close(a.pdf_cam, b.pdf_cam),
                            "{rel} ({s},{t}) vertex {k}: pdf_cam {} vs {}",
                            a.pdf_cam,
                            b.pdf_cam
                        );
                        // The camera's light density is never used (no t = 0).
                        assert!(
                            k == 0 || close(a.pdf_light, b.pdf_light),
                            "{rel} ({s},{t}) vertex {k}: pdf_light {} vs {}",
                            a.pdf_light,
                            b.pdf_light
                        );
                    }
                    // The O(1) weights `sample` uses for the heuristics are the record's.
                    let (join, join_ends) =
                        join_densities(&ctx, &eye, light_side, (s, t), pdfs, JoinReads::All);
                    for (beta, sums) in [1, 2].into_iter().zip(&sums) {
                        let weights = if beta == 2 {
                            Weights::Power
                        } else {
                            Weights::Balance
                        };
                        let want = mis::weight(&built, ends, s, t, weights, IntegratorKind::Bdpt);
                        let got = mis::heuristic_weight_from_sums(
                            &entries.eye[..t],
                            &entries.light[entries.light.len() - s..],
                            join,
                            mis::SumsOf {
                                eye: sums.eye(),
                                light: sums.light(),
                                counts: &SampleCounts::ONE,
                                merge: false,
                                light_end_delta: false,
                            },
                            join_ends,
                            (s, t),
                            beta,
                            IntegratorKind::Bdpt,
                        );
                        assert!(
                            close(got, want),
                            "{rel} ({s},{t}) {weights:?}: {got} vs {want}"
                        );
                    }
                    // Path tracing's strategies, from the only densities its weights read.
                    if s <= 1 && t >= 2 {
                        let (join, join_ends) = join_densities(
                            &ctx,
                            &eye,
                            light_side,
                            (s, t),
                            pdfs,
                            JoinReads::PathTracing,
                        );
                        for (beta, weights) in [(1, Weights::Balance), (2, Weights::Power)] {
                            let want = mis::weight(&built, ends, s, t, weights, IntegratorKind::Pt);
                            let sums = &sums[beta as usize - 1];
                            let got = mis::heuristic_weight_from_sums(
                                &entries.eye[..t],
                                &entries.light[entries.light.len() - s..],
                                join,
                                mis::SumsOf {
                                    eye: sums.eye(),
                                    light: sums.light(),
                                    counts: &SampleCounts::ONE,
                                    merge: false,
                                    light_end_delta: false,
                                },
                                join_ends,
                                (s, t),
                                beta,
                                IntegratorKind::Pt,
                            );
                            assert!(
                                close(got, want),
                                "{rel} ({s},{t}) pt {weights:?}: {got} vs {want}"
                            );
                        }
                        pt_checked += 1;
                    }
                    for weights in [
                        Weights::Power,
                        Weights::Balance,
                        Weights::Nee,
                        Weights::Paper,
                    ] {
                        let sum: f64 = (1..=n)
                            .map(|t2| {
                                mis::weight(&built, ends, n - t2, t2, weights, IntegratorKind::Bdpt)
                                    as f64
                            })
                            .sum();
                        assert!(
                            (sum - 1.0).abs() < 1e-6,
                            "{rel} ({s},{t}) {weights:?}: Σw = {sum}"
                        );
                    }
                    checked += 1;
                }
            }
        }
        (checked, pt_checked)
    }

    #[test]
    fn path_records_are_the_same_for_every_strategy() {
        let mut total = 0;
        let sky = || {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/sky/sky.hdr");
            let image = crate::scene::environment::read(&path).unwrap();
            Some(crate::environment::Environment::from_image(&image, 1.0, 30.0).unwrap())
        };
        let uniform = || Some(crate::environment::Environment::uniform(Vec3A::ONE));
        for (scene, samples, lens, env) in [
            ("scenes/cornell-box/cornell-box.gltf", 6000, None, None),
            ("scenes/glossy/glossy.gltf", 6000, None, None),
            ("scenes/caustic/caustic.gltf", 6000, None, None),
            ("scenes/furnace/furnace.gltf", 2000, None, None),
            ("scenes/spot/spot.gltf", 8000, None, None),
            // Through a thin lens: the camera vertex lies on the lens.
            (
                "scenes/cornell-box/cornell-box.gltf",
                4000,
                Some((0.3, 2.0)),
                None,
            ),
            // The environment, alone and beside the scene's own emitters, its
            // vertices at infinity reached by both walks.
            ("scenes/env-object/env-object.gltf", 6000, None, sky()),
            ("scenes/env-furnace/env-furnace.gltf", 4000, None, uniform()),
            ("scenes/env-interior/env-interior.gltf", 6000, None, sky()),
            ("scenes/glossy/glossy.gltf", 4000, None, sky()),
            (
                "scenes/env-object/env-object.gltf",
                5000,
                Some((0.1, 3.0)),
                sky(),
            ),
        ] {
            let (n, pt) = check_scene(scene, samples, lens, env);
            eprintln!("{scene}: {n} paths, {pt} of them path tracing's");
            assert!(n > 10_000, "{scene}: only {n} paths");
            assert!(pt > 1_000, "{scene}: only {pt} of path tracing's paths");
            total += n;
        }
        assert!(total >= 100_000, "{total} paths");
    }
}
