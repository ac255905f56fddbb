//! `--integrator auto`: the efficiency-aware choice of Grittmann, Yazici, Georgiev and
//! Slusallek (2022), docs/algorithm.md §7. A probe pass renders only its probe
//! pixels, into no image, with every technique (a pool of light subpaths, one per
//! probe walk, whole-subpath joins, light tracing, merges), and each
//! technique sample is weighted as every candidate configuration would weight it, from
//! its class sums (`mis::class_ratio_sums`): the eye walk's re-weighted estimates and
//! their squares, and light tracing's, give each candidate's variance block by block.
//! The probes also time each region's eye walks, joins and merges and the light
//! subpaths; the choice minimises (Σ variance) × (time per pass) over a global light
//! subpath ratio and a technique mask per region.

use std::collections::HashMap;

use glam::Vec3A;

use super::mis::{SampleCounts, CLASSES, CLASS_JOIN, CLASS_LIGHT_TRACE, CLASS_MERGE};

/// A region's technique mask: next-event estimation and emitter hits always, and any
/// of joins (s ≥ 2 with a whole light subpath), light tracing and merging.
pub const JOINS: u8 = 1;
pub const LIGHT_TRACE: u8 = 2;
pub const MERGE: u8 = 4;
pub const MASKS: usize = 8;
/// The masks `bdpt` and `vcm` are everywhere.
pub const BDPT: u8 = JOINS | LIGHT_TRACE;
pub const VCM: u8 = JOINS | LIGHT_TRACE | MERGE;

/// How much better the model must rate a choice rendered in pooled passes (a ratio
/// other than 1, or merging) than one with a kernel of its own, on each half of the
/// probes: the pooled passes are timed by the model alone, the kernels by the render
/// itself, and the model's error on the shipped scenes reaches 1.5–2× (the caustic
/// scene's merging, rated 1.07× above bdpt with a margin of 1.25, rendered at 0.65×
/// of it).
const POOLED_MARGIN: f64 = 1.5;

/// The same for a mixture of masks (chosen on one half of the probes, judged on the
/// other): its regions' estimates come from a few hundred probe walks each, and a
/// rare path missed in one region makes a cheap mask there look better than it
/// renders (the caustic scene's mixtures rated 1.1× above bdpt rendered at 0.6× of it
/// with a margin of 1.25).
const MIXTURE_MARGIN: f64 = 1.5;

/// How much better the model must rate path tracing than bdpt to drop the light
/// walk: a path that only the light walk samples well (a caustic through the rooms'
/// glass sphere) is rare, and a probe that happened to miss it rates path tracing
/// too well; on the shipped scenes where path tracing wins, it wins by more.
const DROP_MARGIN: f64 = 1.25;

/// The light subpaths per pixel sample the choice considers.
pub const RATIOS: [f32; 4] = [0.25, 0.5, 1.0, 2.0];
/// The index of one light subpath per pixel sample: the probes' ratio, and the one
/// bdpt's own kernel renders.
pub const ONE: usize = 2;
const _: () = assert!(RATIOS[ONE] == 1.0);
const CONFIGS: usize = MASKS * RATIOS.len();

/// A region's side in pixels: each region has a mask of its own.
pub const REGION: u32 = 32;
/// A block's side in pixels: the probes tally by block, and each block's variance
/// counts by its own pixel values (relMSE's weight), so that a region's dark corner
/// is not drowned by its bright walls.
pub const BLOCK: u32 = 8;

/// What each kernel costs against what the probes time (pooled passes with every
/// technique, timed strategy by strategy), until the render has timed the kernel
/// itself (`Estimates::calibrate`): the path tracing kernel skips the reverse
/// densities and the timers, the one-sample bdpt kernel the pool (measured on the
/// Cornell box, 256², against a probe's figures for the same configuration).
const KERNEL_COST: [f64; 3] = [0.7, 0.71, 1.0];

/// Probe walks wanted per probe pass.
const PROBE_WALKS: u64 = 1 << 14;

/// A probe pass over an image of `pixels`: its samples per probe pixel (1 to 4) and
/// its probe fraction (one pixel in 1 to 1024 probed), for about `PROBE_WALKS` walks.
pub fn probe_shape(pixels: u64) -> (u32, u32) {
    let spp = (PROBE_WALKS / pixels.max(1)).clamp(1, 4);
    let fraction = (pixels.max(1) * spp / PROBE_WALKS).clamp(1, 1024);
    (spp as u32, fraction as u32)
}

/// A pixel's number in probe pass `index`, which picks the probe pixels and their
/// halves.
#[inline]
fn probe_hash(pixel: u32, index: u32) -> u32 {
    use crate::sampler::hash_combine;
    hash_combine(hash_combine(index ^ 0x6a09_e667, pixel), 0xbb67_ae85)
}

/// Whether `pixel` is probed in probe pass `index`: one pixel in `fraction`, a
/// different set each pass.
#[inline]
pub fn is_probe_pixel(pixel: u32, index: u32, fraction: u32) -> bool {
    probe_hash(pixel, index).is_multiple_of(fraction)
}

/// Which of two independent halves of the probes pixel `pixel`'s tallies join in
/// probe pass `index` (of probe fraction `fraction`): the masks are chosen on one and
/// judged on the other, so that a region's estimate that came out low by chance does
/// not also vouch for itself.
#[inline]
fn half_of(pixel: u32, index: u32, fraction: u32) -> usize {
    ((probe_hash(pixel, index) / fraction) & 1) as usize
}

/// The configuration index of `mask` at `RATIOS[ratio]`.
#[inline]
fn config(mask: u8, ratio: usize) -> usize {
    ratio * MASKS + mask as usize
}

/// A mask's name, as the summary prints it.
pub fn mask_name(mask: u8) -> &'static str {
    match mask {
        0 => "pt",
        LIGHT_TRACE => "pt+lt",
        JOINS => "pt+joins",
        BDPT => "bdpt",
        MERGE => "pt+merge",
        5 => "pt+joins+merge",
        6 => "pt+lt+merge",
        _ => "vcm",
    }
}

/// The sample counts of `mask` at `ratio` light subpaths per pixel sample, `merge` the
/// merging count (pool subpaths × π r²) at that ratio.
pub fn counts_of(mask: u8, ratio: f32, merge: f32) -> SampleCounts {
    SampleCounts {
        connect: if mask & JOINS != 0 { 1.0 } else { 0.0 },
        light_trace: if mask & LIGHT_TRACE != 0 { ratio } else { 0.0 },
        merge: if mask & MERGE != 0 { merge } else { 0.0 },
    }
}

fn class_counts(c: &SampleCounts) -> [f64; CLASSES] {
    let mut n = [1.0; CLASSES];
    n[CLASS_JOIN] = c.connect as f64;
    n[CLASS_LIGHT_TRACE] = c.light_trace as f64;
    n[CLASS_MERGE] = c.merge as f64;
    n
}

#[inline]
fn dot(a: &[f64; CLASSES], b: &[f64; CLASSES]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// The image cut into squares of `side` pixels (the last row and column smaller).
#[derive(Clone, Copy, Debug)]
pub struct Regions {
    pub width: u32,
    pub height: u32,
    pub side: u32,
    pub cols: u32,
    pub rows: u32,
}

impl Regions {
    /// Regions of `REGION` pixels.
    pub fn new(width: u32, height: u32) -> Regions {
        Regions::with_side(width, height, REGION)
    }

    pub fn with_side(width: u32, height: u32, side: u32) -> Regions {
        Regions {
            width,
            height,
            side,
            cols: width.div_ceil(side).max(1),
            rows: height.div_ceil(side).max(1),
        }
    }

    /// The first pixel of square `r`.
    fn corner(&self, r: usize) -> u32 {
        let (cx, cy) = (r as u32 % self.cols, r as u32 / self.cols);
        cy * self.side * self.width + cx * self.side
    }

    pub fn count(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    #[inline]
    pub fn of(&self, pixel: u32) -> usize {
        let (x, y) = (pixel % self.width, pixel / self.width);
        ((y / self.side) * self.cols + x / self.side) as usize
    }

    /// The pixels of region `r`.
    pub fn pixels(&self, r: usize) -> u32 {
        let (cx, cy) = (r as u32 % self.cols, r as u32 / self.cols);
        let w = (self.width - cx * self.side).min(self.side);
        let h = (self.height - cy * self.side).min(self.side);
        w * h
    }
}

/// The technique masks of a render, region by region.
#[derive(Clone, Debug)]
pub struct Masks {
    pub regions: Regions,
    pub mask: Vec<u8>,
}

impl Masks {
    #[inline]
    pub fn at(&self, pixel: u32) -> u8 {
        self.mask[self.regions.of(pixel)]
    }

    /// Whether any region merges.
    pub fn any(&self, bits: u8) -> bool {
        self.mask.iter().any(|&m| m & bits != 0)
    }
}

/// What a probe pass's sample index tallies with: every candidate's class counts, to
/// the power β of the heuristic, and the probe's own light subpaths per pixel sample.
pub struct Tallier {
    counts: [[f64; CLASSES]; CONFIGS],
    /// Each candidate's class counts to the power 2β − 1.
    odd: [[f64; CLASSES]; CONFIGS],
    /// The probe's own class counts and their power β: its samples' weights as a
    /// combination of every technique, which the second moments from the class sums
    /// (`Moments::d2`) are estimated with.
    probe_counts: [f64; CLASSES],
    probe_powered: [f64; CLASSES],
    /// The probe's pool over each configuration's (merging's variance over the light
    /// subpaths scales with it).
    pool_ratio: [f64; CONFIGS],
    powered: [[f64; CLASSES]; CONFIGS],
    beta: i32,
    probe_light_trace: f64,
    /// The probe pass's sample index and probe fraction (which half each pixel's
    /// tallies go to).
    index: u32,
    fraction: u32,
    pub regions: Regions,
}

impl Tallier {
    pub fn beta(&self) -> i32 {
        self.beta
    }

    /// `merge[k]`: the merging count a render at `RATIOS[k]` would have at this
    /// pass's radius, `probe_merge` the probe's own; `probe_light_trace`: the probe's
    /// light subpaths per pixel sample; `beta`: the heuristic's exponent (the
    /// render's weighting).
    pub fn new(
        regions: Regions,
        merge: [f32; RATIOS.len()],
        (probe_merge, probe_light_trace): (f32, f32),
        beta: i32,
        (index, fraction): (u32, u32),
    ) -> Tallier {
        let mut counts = [[0.0; CLASSES]; CONFIGS];
        for (ri, &ratio) in RATIOS.iter().enumerate() {
            for mask in 0..MASKS as u8 {
                counts[config(mask, ri)] = class_counts(&counts_of(mask, ratio, merge[ri]));
            }
        }
        let pow = |n: f64| if beta == 2 { n * n } else { n };
        let powered = counts.map(|c| c.map(pow));
        let odd = counts.map(|c| c.map(|n| if beta == 2 { n * n * n } else { n }));
        let probe_counts = class_counts(&SampleCounts {
            connect: 1.0,
            light_trace: probe_light_trace,
            merge: probe_merge,
        });
        let mut pool_ratio = [1.0; CONFIGS];
        for ri in 0..RATIOS.len() {
            for mask in 0..MASKS as u8 {
                if merge[ri] > 0.0 {
                    pool_ratio[config(mask, ri)] = (probe_merge / merge[ri]) as f64;
                }
            }
        }
        Tallier {
            counts,
            odd,
            probe_counts,
            probe_powered: probe_counts.map(pow),
            pool_ratio,
            powered,
            beta,
            probe_light_trace: probe_light_trace as f64,
            index,
            fraction,
            regions,
        }
    }

    /// Tallies one technique sample of class `class` landing on `pixel`: its
    /// estimate before weighting (`value`, as it enters the pixel's sum: a merge with
    /// the probe's kernel, a splat as one pixel's share) and its class sums
    /// (`mis::class_ratio_sums`). Each candidate weighs it as its own render would;
    /// the eye walk's weighted estimates add up (`TallySink::end_walk`), light
    /// tracing's are averages over many subpaths and tallied one by one.
    #[inline]
    pub fn add(
        &self,
        sink: &mut TallySink,
        pixel: u32,
        value: Vec3A,
        class: usize,
        [q, q_odd]: &[[f64; CLASSES]; 2],
    ) {
        let c = ((value.x + value.y + value.z) / 3.0) as f64;
        if c == 0.0 || !c.is_finite() {
            return;
        }
        if class == CLASS_LIGHT_TRACE {
            let e = sink
                .regions
                .entry(self.regions.of(pixel) as u32)
                .or_default();
            let h = &mut e.halves[half_of(pixel, self.index, self.fraction)];
            for k in 0..CONFIGS {
                let d = dot(q, &self.powered[k]);
                let n = self.counts[k][class];
                if d <= 0.0 {
                    // No technique of this configuration makes the path: it would
                    // miss this light, which no variance makes up for.
                    h.lt2[k] = f64::INFINITY;
                } else if n > 0.0 {
                    let x = self.powered[k][class] / d * c;
                    // Its render averages n light subpaths per pixel sample, the
                    // probe's estimate this many.
                    h.lt2[k] += x * x / (n * self.probe_light_trace);
                    h.lt1[k] += x / self.probe_light_trace;
                }
            }
            return;
        }
        let merge = class == CLASS_MERGE;
        // The sample as one of the probe's combination of every technique: with its
        // probe weight it estimates, for each candidate, Σ_i ∫ w_i² f² / (n_i p_i)
        // over the candidate's techniques i whatever technique found the path (its
        // second moment without the cross terms), which a path that the candidate
        // samples rarely adds to even when no probe walk sampled it that way.
        let probe_d = dot(q, &self.probe_powered);
        let spread = if probe_d > 0.0 {
            self.probe_powered[class] / probe_d * self.probe_counts[class] * c * c
        } else {
            0.0
        };
        for k in 0..CONFIGS {
            let d = dot(q, &self.powered[k]);
            if d <= 0.0 {
                sink.walk[k] = f64::INFINITY;
                sink.diagonal[k] = f64::INFINITY;
                continue;
            }
            sink.diagonal[k] += spread * dot(q_odd, &self.odd[k]) / (d * d);
            if self.counts[k][class] > 0.0 {
                let x = self.powered[k][class] / d * c;
                sink.walk[k] += x;
                if merge {
                    // A merge is one light subpath's share of the eye vertex's
                    // merging: its square, over the subpaths, scales with the pool
                    // (`end_walk`).
                    sink.walk_merges[k] += x * x * (self.pool_ratio[k] - 1.0);
                }
            }
        }
    }

    /// Ends one probe eye walk on `pixel` that took `total` ns (`TallySink::end_walk`).
    pub fn end_walk(&self, sink: &mut TallySink, pixel: u32, total: u64) {
        let half = half_of(pixel, self.index, self.fraction);
        sink.end_walk(self.regions.of(pixel), half, total);
    }
}

/// Where a probe task's time goes while it runs a strategy.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Phase {
    Eye,
    Join,
    Merge,
}

/// One region's tallies per configuration: the sums of its eye walks' estimates and
/// of their squares, the same of its light tracing (the square over the subpaths
/// averaged), and the time spent in its eye walks (with next-event estimation and
/// emitter hits), joins and merges, over its probe samples.
#[derive(Clone, Debug)]
pub struct RegionTally {
    halves: [Moments; 2],
    eye_ns: f64,
    join_ns: f64,
    merge_ns: f64,
}

/// One half's probe eye walks and, per configuration, the sums of their estimates
/// and squares, and light tracing's.
#[derive(Clone, Debug)]
pub struct Moments {
    walks: f64,
    e1: [f64; CONFIGS],
    e2: [f64; CONFIGS],
    /// The second moment from the class sums (`Tallier::add`), without cross terms.
    d2: [f64; CONFIGS],
    lt1: [f64; CONFIGS],
    lt2: [f64; CONFIGS],
}

impl Default for Moments {
    fn default() -> Self {
        Moments {
            walks: 0.0,
            e1: [0.0; CONFIGS],
            e2: [0.0; CONFIGS],
            d2: [0.0; CONFIGS],
            lt1: [0.0; CONFIGS],
            lt2: [0.0; CONFIGS],
        }
    }
}

impl Moments {
    fn add(&mut self, o: &Moments) {
        self.walks += o.walks;
        for k in 0..CONFIGS {
            self.e1[k] += o.e1[k];
            self.e2[k] += o.e2[k];
            self.d2[k] += o.d2[k];
            self.lt1[k] += o.lt1[k];
            self.lt2[k] += o.lt2[k];
        }
    }
}

impl Default for RegionTally {
    fn default() -> Self {
        RegionTally {
            halves: Default::default(),
            eye_ns: 0.0,
            join_ns: 0.0,
            merge_ns: 0.0,
        }
    }
}

/// One probe task's tallies (a row of eye walks or a chunk of light subpaths).
#[derive(Debug)]
pub struct TallySink {
    regions: HashMap<u32, RegionTally>,
    /// The current eye walk's estimate under each configuration, and its merges'
    /// variance over the light subpaths beyond the probe's.
    walk: [f64; CONFIGS],
    walk_merges: [f64; CONFIGS],
    /// The current eye walk's second moments from the class sums.
    diagonal: [f64; CONFIGS],
    /// The strategy being run, which tallying time is taken from.
    pub phase: Option<Phase>,
    /// Time spent tallying in each phase (not the render's).
    pub tally_ns: [u64; 3],
    /// Light subpaths and their time (tallying excluded).
    pub light_paths: u64,
    pub light_ns: u64,
    /// The last eye walk's time joining and merging (tallying included).
    pub join_merge_ns: [u64; 2],
    /// Time spent hashing light vertices for merging.
    pub grid_ns: u64,
}

impl Default for TallySink {
    fn default() -> Self {
        TallySink {
            regions: HashMap::new(),
            walk: [0.0; CONFIGS],
            walk_merges: [0.0; CONFIGS],
            diagonal: [0.0; CONFIGS],
            phase: None,
            tally_ns: [0; 3],
            light_paths: 0,
            light_ns: 0,
            join_merge_ns: [0; 2],
            grid_ns: 0,
        }
    }
}

impl TallySink {
    /// Ends one eye walk in block `block` and half `half`: its estimates and their
    /// squares, and its times, `total` for the sample with the parts spent joining and
    /// merging (`join_merge_ns`) and the tallying time taken out.
    fn end_walk(&mut self, block: usize, half: usize, total: u64) {
        let [join, merge] = std::mem::take(&mut self.join_merge_ns);
        let [te, tj, tm] = std::mem::take(&mut self.tally_ns);
        let walk = std::mem::replace(&mut self.walk, [0.0; CONFIGS]);
        let merges = std::mem::replace(&mut self.walk_merges, [0.0; CONFIGS]);
        let diagonal = std::mem::replace(&mut self.diagonal, [0.0; CONFIGS]);
        let join = join.saturating_sub(tj) as f64;
        let merge = merge.saturating_sub(tm) as f64;
        let e = self.regions.entry(block as u32).or_default();
        let h = &mut e.halves[half];
        h.walks += 1.0;
        for k in 0..CONFIGS {
            h.e1[k] += walk[k];
            h.e2[k] += walk[k] * walk[k] + merges[k];
            h.d2[k] += diagonal[k];
        }
        e.join_ns += join;
        e.merge_ns += merge;
        e.eye_ns += total.saturating_sub(te + tj + tm) as f64 - join - merge;
    }

    /// The time the tallies took since the last call (light subpaths).
    pub fn take_tally_ns(&mut self) -> u64 {
        std::mem::take(&mut self.tally_ns).iter().sum()
    }
}

/// Everything the probes have tallied, and the choice made from it.
pub struct Estimates {
    pub regions: Regions,
    /// What the tallies are kept by (`BLOCK`).
    pub blocks: Regions,
    tallies: Vec<RegionTally>,
    /// Each kernel's measured time and the model's for the same passes
    /// (`calibrate`; `KERNEL_COST` until it has any).
    kernel_times: [(f64, f64); 3],
    light_paths: u64,
    light_ns: f64,
    grid_ns: f64,
    /// The merging count of a render at each ratio over the probe's.
    merge_scale: [f64; RATIOS.len()],
}

/// Which kernel renders a choice: uniform masks run the scalar kernels of their
/// own (path tracing alone needs no light subpaths; bdpt at one light subpath per
/// pixel sample is the paper's estimator), anything else pooled passes with masks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    Pt,
    Bdpt,
    Pooled,
}

impl Kernel {
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Pt => "pt",
            Kernel::Bdpt => "bdpt",
            Kernel::Pooled => "pooled",
        }
    }
}

/// The configuration chosen, and the estimated efficiency of the alternatives.
#[derive(Clone, Debug)]
pub struct Choice {
    /// The light subpaths per pixel sample, `RATIOS[ratio_index]`.
    pub ratio_index: usize,
    pub masks: Vec<u8>,
    pub kernel: Kernel,
    /// Estimated (Σ variance × time per pass) of the choice; lower is better.
    pub cost: f64,
    /// The same for `pt`, `bdpt` and `vcm` everywhere (each at one light subpath per
    /// pixel sample).
    pub uniform: [f64; 3],
    /// The model's time per pass for it (thread time, ns), before the kernel's factor.
    pub time_ns: f64,
}

impl Choice {
    /// Regions per mask.
    pub fn regions_by_mask(&self) -> [u32; MASKS] {
        let mut n = [0; MASKS];
        for &m in &self.masks {
            n[m as usize] += 1;
        }
        n
    }
}

impl Estimates {
    pub fn new(width: u32, height: u32, merge_scale: [f64; RATIOS.len()]) -> Estimates {
        let blocks = Regions::with_side(width, height, BLOCK);
        Estimates {
            regions: Regions::new(width, height),
            blocks,
            tallies: vec![RegionTally::default(); blocks.count()],
            kernel_times: [(0.0, 0.0); 3],
            light_paths: 0,
            light_ns: 0.0,
            grid_ns: 0.0,
            merge_scale,
        }
    }

    /// Takes in one probe task's tallies.
    pub fn absorb(&mut self, sink: TallySink) {
        for (r, t) in sink.regions {
            let e = &mut self.tallies[r as usize];
            e.halves[0].add(&t.halves[0]);
            e.halves[1].add(&t.halves[1]);
            e.eye_ns += t.eye_ns;
            e.join_ns += t.join_ns;
            e.merge_ns += t.merge_ns;
        }
        self.light_paths += sink.light_paths;
        self.light_ns += sink.light_ns as f64;
        self.grid_ns += sink.grid_ns as f64;
    }

    /// Block b's variance per pass of the probes' light tracing, summed over its
    /// pixels (the probe's own configuration: bdpt at one light subpath per pixel
    /// sample).
    pub fn splat_variance(&self, b: usize) -> f64 {
        let [a, c] = &self.tallies[b].halves;
        (a.lt2[config(BDPT, ONE)] + c.lt2[config(BDPT, ONE)]) * self.blocks.pixels(b) as f64
            / (a.walks + c.walks).max(1.0)
    }

    /// The probe walks tallied so far.
    pub fn walks(&self) -> f64 {
        self.tallies
            .iter()
            .map(|t| t.halves[0].walks + t.halves[1].walks)
            .sum()
    }

    /// Block b's Σ over its pixels of the squared pixel value from the probes alone,
    /// for a choice before the image has samples: its mean under bdpt at one light
    /// subpath per pixel sample, squared, for every pixel.
    pub fn probe_mean_sq(&self, b: usize) -> f64 {
        let [a, c] = &self.tallies[b].halves;
        let k = config(BDPT, ONE);
        let walks = a.walks + c.walks;
        if walks == 0.0 {
            return 0.0;
        }
        let mean = (a.e1[k] + c.e1[k] + a.lt1[k] + c.lt1[k]) / walks;
        mean * mean * self.blocks.pixels(b) as f64
    }

    /// Adds a pass the render made with `choice`: the time it took (thread time,
    /// ns) against the model's for it, which scales that kernel's costs from then on.
    pub fn calibrate(&mut self, choice: &Choice, ns: f64) {
        let k = &mut self.kernel_times[choice.kernel as usize];
        k.0 += ns;
        k.1 += choice.time_ns;
    }

    fn kernel_factor(&self, kernel: Kernel) -> f64 {
        match self.kernel_times[kernel as usize] {
            (actual, model) if model > 0.0 => actual / model,
            _ => KERNEL_COST[kernel as usize],
        }
    }

    /// The best configuration: `mean_sq[b]` is block b's Σ over its pixels of the
    /// squared pixel value (estimated from the image so far), `weight[b]` what its
    /// variance counts for (relMSE's 1 / (value² + 0.01)).
    /// `fixed` replaces the choice (`pool::FixedChoice`, for tests).
    pub fn choose(
        &self,
        mean_sq: &[f64],
        weight: &[f64],
        fixed: Option<&super::pool::FixedChoice>,
    ) -> Choice {
        let pixels = (self.regions.width as f64) * (self.regions.height as f64);
        let light_per_path = self.light_ns / self.light_paths.max(1) as f64;
        let grid_per_path = self.grid_ns / self.light_paths.max(1) as f64;
        let n = self.regions.count();
        // Per region and configuration, weighted variance per pass, summed over its
        // blocks: each block's eye walks' second moment less the part of its squared
        // pixel values that they carry, plus light tracing's average over subpaths.
        // From the first half, the second, and both; each from the walks' own second
        // moment (which has the cross terms) and from the class sums' (which sees the
        // paths the walks found another way), the larger kept for the region (per
        // block, the larger of two noisy sums would rate every candidate too noisy,
        // and the noisiest most: 1.6× for path tracing in the environment furnace).
        let mut pairs = vec![vec![[[0.0f64; 2]; CONFIGS]; n]; 3];
        // Per region, the time per pass of its eye walks, joins and merges.
        let mut times = vec![[0.0f64; 3]; n];
        for (b, t) in self.tallies.iter().enumerate() {
            let r = self.regions.of(self.blocks.corner(b));
            let mut both = t.halves[0].clone();
            both.add(&t.halves[1]);
            for (h, pair) in [&t.halves[0], &t.halves[1], &both]
                .into_iter()
                .zip(pairs.iter_mut())
            {
                // Per pass over the block's pixels, from its probe walks.
                let scale = self.blocks.pixels(b) as f64 / h.walks.max(1.0);
                for (k, v) in pair[r].iter_mut().enumerate() {
                    let total = h.e1[k] + h.lt1[k];
                    let share = if total > 0.0 { h.e1[k] / total } else { 1.0 };
                    for (v, e2) in v.iter_mut().zip([h.e2[k], h.d2[k]]) {
                        let m = (e2 + h.lt2[k]) * scale;
                        *v += if m.is_finite() {
                            weight[b] * (m - share * share * mean_sq[b]).max(1e-3 * m)
                        } else {
                            f64::INFINITY
                        };
                    }
                }
            }
            let scale = self.blocks.pixels(b) as f64 / both.walks.max(1.0);
            times[r][0] += t.eye_ns * scale;
            times[r][1] += t.join_ns * scale;
            times[r][2] += t.merge_ns * scale;
        }
        let variances: Vec<Vec<[f64; CONFIGS]>> = pairs
            .iter()
            .map(|half| half.iter().map(|r| r.map(|[e, d]| e.max(d))).collect())
            .collect();
        let time = |r: usize, mask: u8, ri: usize| -> f64 {
            let [eye, join, merge] = times[r];
            eye + (mask & JOINS != 0) as u8 as f64 * join
                + (mask & MERGE != 0) as u8 as f64 * merge * self.merge_scale[ri]
        };
        let shared = |ri: usize, light: bool, merge: bool| -> f64 {
            let l = RATIOS[ri] as f64 * pixels;
            light as u8 as f64 * l * light_per_path + merge as u8 as f64 * l * grid_per_path
        };
        let kernel_of = |masks: &[u8], ri: usize| {
            if masks.iter().all(|&m| m == 0) {
                Kernel::Pt
            } else if ri == ONE && masks.iter().all(|&m| m == BDPT) {
                Kernel::Bdpt
            } else {
                Kernel::Pooled
            }
        };
        // The variance (from `half`: 0, 1 or both) and the time per pass of a whole
        // image's masks.
        let evaluate_with = |masks: &[u8], ri: usize, half: usize| -> (f64, f64) {
            let (mut v, mut c) = (0.0, 0.0);
            for (r, &m) in masks.iter().enumerate() {
                v += variances[half][r][config(m, ri)];
                c += time(r, m, ri);
            }
            let light = masks.iter().any(|&m| m != 0);
            let merge = masks.iter().any(|&m| m & MERGE != 0);
            let c = (c + shared(ri, light, merge)) * self.kernel_factor(kernel_of(masks, ri));
            (v, c)
        };
        let evaluate = |masks: &[u8], ri: usize| evaluate_with(masks, ri, 2);
        let total_with = |masks: &[u8], ri: usize, half: usize| -> f64 {
            let (v, c) = evaluate_with(masks, ri, half);
            v * c
        };
        let total = |masks: &[u8], ri: usize| total_with(masks, ri, 2);
        let uniform = [0, BDPT, VCM].map(|m| total(&vec![m; n], ONE));
        let choice = |cost: f64, ri: usize, masks: Vec<u8>, kernel: Kernel| Choice {
            ratio_index: ri,
            time_ns: evaluate(&masks, ri).1 / self.kernel_factor(kernel_of(&masks, ri)),
            masks,
            kernel,
            cost,
            uniform,
        };
        if let Some(f) = fixed {
            let masks: Vec<u8> = (0..n).map(|r| f.masks[r % 4]).collect();
            let ri = RATIOS
                .iter()
                .position(|&r| r == f.light_paths)
                .unwrap_or(ONE);
            return choice(total(&masks, ri), ri, masks, Kernel::Pooled);
        }
        // The kernels' uniform choices are judged on every probe, pooled uniform ones
        // on each half; mixtures are made region by region on the first half and
        // judged on the second. Each candidate with its cost as rated for the choice
        // (margins included) and as estimated (what the summary reports).
        let mut best: Option<(f64, f64, usize, Vec<u8>)> = None;
        let mut consider = |rated: f64, cost: f64, ri: usize, masks: Vec<u8>| {
            if best.as_ref().is_none_or(|b| rated < b.0) {
                best = Some((rated, cost, ri, masks));
            }
        };
        for ri in 0..RATIOS.len() {
            for m in 0..MASKS as u8 {
                let masks = vec![m; n];
                let cost = total(&masks, ri);
                let rated = if kernel_of(&masks, ri) == Kernel::Pooled {
                    // Rated on each half of the probes alike: the estimates of
                    // merging and of other ratios swing with the probe's few rare
                    // paths (1.6× between two seeds on the caustic scene).
                    let halves = total_with(&masks, ri, 0).max(total_with(&masks, ri, 1));
                    halves * POOLED_MARGIN
                } else {
                    cost
                };
                consider(rated, cost, ri, masks);
            }
            // From the best uniform mask, regions changed one at a time while that
            // lowers the whole image's cost (the time is shared by all regions).
            let mut masks = (0..MASKS as u8)
                .map(|m| (total_with(&vec![m; n], ri, 0), m))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, m)| vec![m; n])
                .expect("masks");
            let uniform_mask = masks[0];
            let mut cost = total_with(&masks, ri, 0);
            for _sweep in 0..4 {
                let mut changed = false;
                for r in 0..n {
                    for m in 0..MASKS as u8 {
                        let was = masks[r];
                        if m == was {
                            continue;
                        }
                        masks[r] = m;
                        let c = total_with(&masks, ri, 0);
                        if c < cost {
                            cost = c;
                            changed = true;
                        } else {
                            masks[r] = was;
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            if masks.iter().any(|&m| m != uniform_mask) {
                // Pooled passes with masks: their time is the model's alone.
                let cost = total_with(&masks, ri, 1);
                consider(cost * MIXTURE_MARGIN, cost, ri, masks);
            }
        }
        let (rated, mut cost, mut ri, mut masks) = best.expect("a ratio");
        // Path tracing alone must beat bdpt by a margin: what it lacks is the light
        // whose rare paths a short probe is likeliest to miss.
        if kernel_of(&masks, ri) == Kernel::Pt && rated * DROP_MARGIN > uniform[1] {
            (cost, ri, masks) = (uniform[1], ONE, vec![BDPT; n]);
        }
        let kernel = kernel_of(&masks, ri);
        choice(cost, ri, masks, kernel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_cover_the_image_once() {
        for (w, h) in [(1, 1), (31, 33), (64, 64), (100, 7)] {
            let r = Regions::new(w, h);
            let mut count = vec![0u32; r.count()];
            for p in 0..w * h {
                count[r.of(p)] += 1;
            }
            for (k, c) in count.iter().enumerate() {
                assert_eq!(*c, r.pixels(k), "{w}×{h} region {k}");
            }
        }
    }

    /// The second moment from the class sums is unbiased, for the probe's own counts
    /// and for others: on [0, 1] with f = 1 + x, next-event estimation sampling
    /// uniformly and a join with density 2x, each probe walk one sample of each, the
    /// tallied `d2` averages Σ_i ∫ w_i² f² / p_i under the power heuristic, for path
    /// tracing (next-event estimation alone, ∫ f² = 7/3) and for joins with it.
    #[test]
    fn the_class_sum_second_moment_is_unbiased() {
        use super::super::mis::CLASS_NEE;
        let regions = Regions::with_side(8, 8, BLOCK);
        let tallier = Tallier::new(regions, [0.0; RATIOS.len()], (0.0, 1.0), 2, (0, 1));
        let f = |x: f64| 1.0 + x;
        let (pa, pb) = (|_: f64| 1.0, |x: f64| 2.0 * x);
        let sums = |own: f64, x: f64| {
            let mut q = [[0.0; CLASSES]; 2];
            for (k, e) in [2, 3].into_iter().enumerate() {
                q[k][CLASS_NEE] = (pa(x) / own).powi(e);
                q[k][CLASS_JOIN] = (pb(x) / own).powi(e);
            }
            q
        };
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            ((rng >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let walks = 200_000;
        let configs = [config(0, ONE), config(JOINS, ONE)];
        let (mut sum, mut sum_sq) = ([0.0; 2], [0.0; 2]);
        for _ in 0..walks {
            let mut sink = TallySink::default();
            let a = uniform();
            let b = uniform().sqrt();
            let value = |v: f64| Vec3A::splat(v as f32);
            tallier.add(
                &mut sink,
                0,
                value(f(a) / pa(a)),
                CLASS_NEE,
                &sums(pa(a), a),
            );
            tallier.add(
                &mut sink,
                0,
                value(f(b) / pb(b)),
                CLASS_JOIN,
                &sums(pb(b), b),
            );
            for (k, &c) in configs.iter().enumerate() {
                let d = sink.diagonal[c];
                sum[k] += d;
                sum_sq[k] += d * d;
            }
        }
        // Σ_i ∫ w_i² f² / p_i by the midpoint rule.
        let n = 1_000_000;
        let joined: f64 = (0..n)
            .map(|k| {
                let x = (k as f64 + 0.5) / n as f64;
                let (a, b) = (pa(x), pb(x));
                let d = a * a + b * b;
                let (wa, wb) = (a * a / d, b * b / d);
                f(x) * f(x) * (wa * wa / a + wb * wb / b)
            })
            .sum::<f64>()
            / n as f64;
        for (k, want) in [7.0 / 3.0, joined].into_iter().enumerate() {
            let mean = sum[k] / walks as f64;
            let se = ((sum_sq[k] / walks as f64 - mean * mean) / walks as f64).sqrt();
            assert!(
                (mean - want).abs() < 4.0 * se,
                "{k}: {mean} ± {se} against {want}"
            );
            assert!(se < 0.01 * want, "{se}");
        }
    }

    /// Two regions, one where joins double the variance, one where path tracing is
    /// fifty times as noisy and joins cut it a hundredfold: the choice joins only in
    /// the second, and rates itself above every uniform choice.
    #[test]
    fn the_choice_follows_the_tallies() {
        let mut e = Estimates::new(64, 32, [1.0; RATIOS.len()]);
        e.light_paths = 2048;
        e.light_ns = 2048.0 * 100.0;
        let blocks = e.blocks.count();
        for b in 0..blocks {
            let r = e.regions.of(e.blocks.corner(b));
            let gain = [0.5, 100.0][r];
            let t = &mut e.tallies[b];
            t.halves[0].walks = 32.0;
            t.halves[1].walks = 32.0;
            t.eye_ns = 64.0 * 100.0;
            t.join_ns = 64.0 * 100.0;
            t.merge_ns = 64.0 * 1000.0;
            for ri in 0..RATIOS.len() {
                for m in 0..MASKS as u8 {
                    // The second region is dark and noisy for path tracing.
                    let base = [64.0, 3200.0][r];
                    for h in &mut t.halves {
                        h.e2[config(m, ri)] = if m & JOINS != 0 { base / gain } else { base } / 2.0;
                    }
                }
            }
        }
        let c = e.choose(&vec![0.0; blocks], &vec![1.0; blocks], None);
        assert_eq!(c.masks[0] & JOINS, 0, "{c:?}");
        assert_ne!(c.masks[1] & JOINS, 0, "{c:?}");
        assert_eq!(c.kernel, Kernel::Pooled);
        assert!(c.cost <= c.uniform.iter().cloned().fold(f64::INFINITY, f64::min));
    }
}
