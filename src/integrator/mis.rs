//! Strategy weights (docs/algorithm.md §3) for a full path of n = s + t vertices, computed
//! from per-vertex densities in area measure: `pdf_cam[k]` is the density with which
//! the eye walk generates vertex k, `pdf_light[k]` the density with which the light
//! walk does. Both are the same numbers whichever strategy built the path (the
//! connection only supplies the four densities that depend on it), so every weighting
//! gives a path the same weights whichever (s, t) produced it.
//!
//! `weight` reads a full path record (O(n) per strategy); the heuristics, which `bdpt`
//! renders with by default, instead take the same sums from running sums made once
//! per walk (`PartialSums`, `heuristic_weight_from_sums`: O(1) per strategy).

use super::{IntegratorKind, Weights};

/// One vertex of the full path, camera first (index 0), light origin last.
#[derive(Clone, Copy, Debug, Default)]
pub struct PathVertex {
    pub pdf_cam: f32,
    pub pdf_light: f32,
    /// The path scatters at this vertex through a delta lobe.
    pub delta: bool,
    /// The paper's specularity W (eye-side vertices).
    pub specularity: f32,
}

/// What the path's two ends allow.
#[derive(Clone, Copy, Debug)]
pub struct PathEnds {
    /// The light origin is a point light: no eye walk can hit it (s = 0 infeasible).
    pub delta_light: bool,
    /// The camera is a pinhole: light vertices can be joined to it (t = 1 feasible).
    pub pinhole: bool,
}

/// How many samples of each kind of strategy one eye walk's estimate takes, the
/// counts of the multi-sample heuristics (docs/algorithm.md §6): emitter hits and
/// next-event estimation one each; `light_trace` light subpaths splatted per pixel
/// sample (t = 1); `connect` joins per light-walk vertex (s ≥ 2, t ≥ 2: the joins per
/// eye vertex over the joinable light vertices per light subpath); `merge` the
/// merging kernel's N·π·r² (0: no merging). The paper's estimator is all ones, no
/// merging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleCounts {
    pub connect: f32,
    pub light_trace: f32,
    pub merge: f32,
}

impl SampleCounts {
    /// One light subpath per eye walk, every vertex of each joined to every vertex of
    /// the other: the paper's estimator.
    pub const ONE: SampleCounts = SampleCounts {
        connect: 1.0,
        light_trace: 1.0,
        merge: 0.0,
    };

    /// The count of join strategy (s, t).
    #[inline]
    pub fn of(&self, s: usize, t: usize) -> f64 {
        if t == 1 {
            self.light_trace as f64
        } else if s <= 1 {
            1.0
        } else {
            self.connect as f64
        }
    }

    /// The merging term of a vertex the eye walk reaches with area density `pdf_cam`,
    /// before the ratio products (`merge` × the density, to the power β; remapped
    /// like every density of a ratio, so that both ways of writing a merge's density,
    /// P(k)·p_cam(k) and P(k + 1)·p_light(k), agree).
    #[inline]
    fn merge_term(&self, pdf_cam: f32, beta: i32) -> f64 {
        pow(self.merge as f64 * remap0(pdf_cam) as f64, beta)
    }
}

#[inline]
fn pow(x: f64, beta: i32) -> f64 {
    if beta == 2 {
        x * x
    } else {
        x
    }
}

/// A technique of the estimator: a join (s, t), or a merge at path vertex `k` (the
/// eye walk's vertex k and a light walk's vertex near it; 1 ≤ k ≤ n − 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Technique {
    Join { s: usize, t: usize },
    Merge { k: usize },
}

/// Whether merging at path vertex `k` can produce the path: an interior vertex that
/// does not scatter by a delta lobe (its light walk stores it, its eye walk can
/// gather there).
pub fn mergeable(path: &[PathVertex], k: usize) -> bool {
    k >= 1 && k + 2 <= path.len() && !path[k].delta
}

/// The power (`beta` 2) or balance (1) heuristic weight of `tech` with sample counts
/// for `bdpt` and `vcm` (every join exists), from the full path record in O(n): the
/// reference that `heuristic_weight_from_sums` is tested against. Each strategy's
/// density is its count times its path density, a merge's P(k)·p_cam(k) times the
/// merging count (docs/algorithm.md §6).
pub fn counted_heuristic_weight(
    path: &[PathVertex],
    ends: PathEnds,
    tech: Technique,
    counts: &SampleCounts,
    beta: i32,
) -> f32 {
    let n = path.len();
    let merging = counts.merge > 0.0;
    let (t_ref, own) = match tech {
        Technique::Join { s, t } => {
            if !feasible(path, ends, s, t) {
                return 0.0;
            }
            (t, pow(counts.of(s, t), beta))
        }
        Technique::Merge { k } => {
            if !merging || !mergeable(path, k) {
                return 0.0;
            }
            (k, counts.merge_term(path[k].pdf_cam, beta))
        }
    };
    // Every strategy's density relative to join (n − t_ref, t_ref).
    let mut rel = vec![0f64; n + 1];
    rel[t_ref] = 1.0;
    for_each_ratio(path, t_ref, n, |_, t2, r| rel[t2] = r);
    let mut total = 0.0;
    for (t2, &r) in rel.iter().enumerate().skip(1) {
        if feasible(path, ends, n - t2, t2) {
            total += pow(counts.of(n - t2, t2) * r, beta);
        }
    }
    if merging {
        for (k, &r) in rel.iter().enumerate().take(n - 1).skip(1) {
            if mergeable(path, k) {
                total += pow(r, beta) * counts.merge_term(path[k].pdf_cam, beta);
            }
        }
    }
    (own / total) as f32
}

/// The technique classes of the efficiency estimate (`integrator::auto`), each with
/// one sample count: emitter hits, next-event estimation, joins (s ≥ 2, t ≥ 2), light
/// tracing (t = 1), merges.
pub const CLASSES: usize = 5;
pub const CLASS_HIT: usize = 0;
pub const CLASS_NEE: usize = 1;
pub const CLASS_JOIN: usize = 2;
pub const CLASS_LIGHT_TRACE: usize = 3;
pub const CLASS_MERGE: usize = 4;

/// The class of join strategy (s, t).
#[inline]
pub fn class_of(s: usize, t: usize) -> usize {
    if t == 1 {
        CLASS_LIGHT_TRACE
    } else if s == 0 {
        CLASS_HIT
    } else if s == 1 {
        CLASS_NEE
    } else {
        CLASS_JOIN
    }
}

/// For a path that `tech` produced, each class's sum of density ratios
/// (p_j / p_tech)^β over its feasible techniques (a merge's density at count one:
/// P(k)·p_cam(k)), in O(n). With counts n_c per class the heuristic's weight of `tech`
/// is `n_own^β / Σ_c n_c^β·sums[c]` (β 1 balance, 2 power) for any counts: one path
/// record weighs the sample for every configuration of the estimator
/// (docs/algorithm.md §7). The second array is the same sums to the power 2β − 1,
/// which a candidate's second moment estimated from this sample needs
/// (`auto::Tallier::add`).
pub fn class_ratio_sums(
    path: &[PathVertex],
    ends: PathEnds,
    tech: Technique,
    beta: i32,
) -> [[f64; CLASSES]; 2] {
    let n = path.len();
    let (t_ref, own) = match tech {
        Technique::Join { t, .. } => (t, 1.0),
        Technique::Merge { k } => (k, remap0(path[k].pdf_cam) as f64),
    };
    let mut rel = [0f64; PREFIX_STACK];
    let mut heap = Vec::new();
    let rel: &mut [f64] = if n < rel.len() {
        &mut rel[..=n]
    } else {
        heap.resize(n + 1, 0.0);
        &mut heap
    };
    rel[t_ref] = 1.0;
    for_each_ratio(path, t_ref, n, |_, t2, r| rel[t2] = r);
    let mut sums = [[0f64; CLASSES]; 2];
    let mut add = |class: usize, x: f64| {
        let p = pow(x, beta);
        sums[0][class] += p;
        sums[1][class] += if beta == 2 { p * x } else { x };
    };
    for (t2, &r) in rel.iter().enumerate().skip(1) {
        if feasible(path, ends, n - t2, t2) {
            add(class_of(n - t2, t2), r / own);
        }
    }
    for (k, &r) in rel.iter().enumerate().take(n - 1).skip(1) {
        if mergeable(path, k) {
            add(CLASS_MERGE, r * remap0(path[k].pdf_cam) as f64 / own);
        }
    }
    sums
}

/// Whether strategy (s, t) exists for the integrator.
pub fn exists(integrator: IntegratorKind, s: usize, t: usize) -> bool {
    match integrator {
        IntegratorKind::Pt => s <= 1 && t >= 2,
        IntegratorKind::Lt => t == 1,
        IntegratorKind::Bdpt | IntegratorKind::Vcm | IntegratorKind::Auto => t >= 1,
    }
}

/// Whether strategy (s, t) can produce this path: it may not join at a delta vertex,
/// nor ask the eye walk to hit a point light, nor join to an orthographic camera.
pub fn feasible(path: &[PathVertex], ends: PathEnds, s: usize, t: usize) -> bool {
    let n = path.len();
    debug_assert_eq!(s + t, n);
    if t == 0 {
        return false;
    }
    if s == 0 {
        return !ends.delta_light;
    }
    if t == 1 && !ends.pinhole {
        return false;
    }
    // The join is between vertex t−1 (eye end) and vertex t (light end); the light
    // origin itself can always be joined (point lights included).
    !path[t - 1].delta && (t == n - 1 || !path[t].delta)
}

#[inline]
fn remap0(p: f32) -> f32 {
    if p != 0.0 {
        p
    } else {
        1.0
    }
}

/// Ratios p(s′, t′) / p(s, t) for every strategy of the path, by the running products of
/// pbrt-v4 and Veach (O(n)); `f` receives (s′, t′, ratio).
/// Only strategies with s′ ≤ `s_max` are visited: path tracing (s ≤ 1) needs one step
/// each way, not the O(n) walk to the camera that would make a long specular chain's
/// emitter hits O(n²).
fn for_each_ratio(
    path: &[PathVertex],
    t: usize,
    s_max: usize,
    mut f: impl FnMut(usize, usize, f64),
) {
    let n = path.len();
    // Moving the join towards the camera: vertex i passes from the eye to the light side.
    let mut ri = 1.0f64;
    for i in (1..t).rev() {
        if n - i > s_max {
            break;
        }
        ri *= remap0(path[i].pdf_light) as f64 / remap0(path[i].pdf_cam) as f64;
        f(n - i, i, ri);
    }
    // Moving it towards the light: vertex k passes from the light to the eye side.
    let mut ri = 1.0f64;
    for (k, v) in path.iter().enumerate().skip(t) {
        ri *= remap0(v.pdf_cam) as f64 / remap0(v.pdf_light) as f64;
        f(n - k - 1, k + 1, ri);
    }
}

/// The paper's raw weight of (s, t): P(t−2)·(1 − W(z_{t−1})) when joining, P(n−2) for
/// the eye walk hitting the emitter, 0 for light tracing; P(k) = Π W(z_1 … z_k).
/// The paper gives the remainder P(t−2) to next-event estimation at the last eye
/// vertex and lets the eye path score an emitter only at t = 2; that agrees with this
/// where next-event estimation joins at W = 0, and moving the remainder to s = 0 keeps
/// lights seen in mirrors and sharp glossy reflections (docs/algorithm.md §3).
/// `prefix[k]` = P(k), precomputed once per path so each raw weight is O(1).
fn paper_raw(path: &[PathVertex], prefix: &[f64], s: usize, t: usize) -> f64 {
    let n = path.len();
    if t == 1 {
        0.0
    } else if s == 0 {
        prefix[n - 2]
    } else {
        prefix[t - 2] * (1.0 - path[t - 1].specularity as f64)
    }
}

/// Longest path the paper weights' prefix products are kept on the stack for.
const PREFIX_STACK: usize = 64;

/// P(k) = Π W(z_1 … z_k) for k = 0 … n − 1 into `out` (O(n)).
fn specularity_prefix(path: &[PathVertex], out: &mut [f64]) {
    out[0] = 1.0;
    for k in 1..out.len() {
        out[k] = out[k - 1] * path[k].specularity as f64;
    }
}

fn nee_raw(s: usize, t: usize) -> f64 {
    if (s == 0 && t == 2) || (s == 1 && t >= 2) {
        1.0
    } else {
        0.0
    }
}

/// The power heuristic with exponent `BETA` of strategy (·, t) over the feasible
/// strategies `ok` admits, from the density ratios of the neighbouring strategies.
fn heuristic_weight<const BETA: i32>(
    path: &[PathVertex],
    t: usize,
    s_max: usize,
    ok: impl Fn(usize, usize) -> bool,
) -> f32 {
    let mut sum = 1.0f64;
    for_each_ratio(path, t, s_max, |s2, t2, r| {
        if ok(s2, t2) {
            sum += r.powi(BETA);
        }
    });
    (1.0 / sum) as f32
}

/// The weight of strategy (s, t) for the path. Raw weights are normalised over the
/// feasible strategies that exist; where they sum to zero, the balance heuristic over
/// those strategies is used instead (docs/algorithm.md §3).
pub fn weight(
    path: &[PathVertex],
    ends: PathEnds,
    s: usize,
    t: usize,
    weights: Weights,
    integrator: IntegratorKind,
) -> f32 {
    if !exists(integrator, s, t) || !feasible(path, ends, s, t) {
        return 0.0;
    }
    let ok = |s2: usize, t2: usize| exists(integrator, s2, t2) && feasible(path, ends, s2, t2);
    let s_max = match integrator {
        IntegratorKind::Pt => 1,
        _ => path.len(),
    };
    let heuristic = |beta: i32| -> f32 {
        // The exponent is a constant in each call, so r.powi(β) is r·r or r; a
        // runtime exponent (even behind `β == 2 ? r·r : …`, which LLVM folds into the
        // call) is a compiler-runtime call per strategy.
        if beta == 2 {
            heuristic_weight::<2>(path, t, s_max, ok)
        } else {
            heuristic_weight::<1>(path, t, s_max, ok)
        }
    };
    let raw_weights = |raw: &dyn Fn(usize, usize) -> f64| -> f32 {
        let own = raw(s, t);
        let mut sum = own;
        for t2 in 1..=path.len() {
            let s2 = path.len() - t2;
            if t2 != t && ok(s2, t2) {
                sum += raw(s2, t2);
            }
        }
        if sum > 0.0 {
            (own / sum) as f32
        } else {
            heuristic(1)
        }
    };
    match weights {
        Weights::Power => heuristic(2),
        Weights::Balance => heuristic(1),
        Weights::Nee => raw_weights(&|s2, t2| nee_raw(s2, t2)),
        Weights::Paper => {
            let n = path.len();
            let mut stack = [0f64; PREFIX_STACK];
            let mut heap = Vec::new();
            let prefix: &mut [f64] = if n <= PREFIX_STACK {
                &mut stack[..n]
            } else {
                heap.resize(n, 0.0);
                &mut heap
            };
            specularity_prefix(path, prefix);
            let prefix = &*prefix;
            raw_weights(&|s2, t2| paper_raw(path, prefix, s2, t2))
        }
    }
}

/// The four densities of a full path that depend on its join (the rest are the walks'
/// own): the light walk's density of reaching the eye end (`pdf_light` at t − 1) and
/// of the eye end's predecessor (t − 2), and the eye walk's of reaching the light end
/// (`pdf_cam` at t) and the light end's predecessor (t + 1). Zero where the vertex
/// does not exist.
#[derive(Clone, Copy, Debug, Default)]
pub struct JoinDensities {
    pub eye_end: f32,
    pub eye_prev: f32,
    pub light_end: f32,
    pub light_prev: f32,
}

/// The walks' running sums of density ratios (SmallVCM's recursive MIS, in the area
/// measure of `for_each_ratio`), made once per sample so that a heuristic weight is
/// O(1) per strategy instead of a path record and an O(n) walk over it.
///
/// `eye[m]` = Σ_{i=1..m} [strategy (·, i) feasible] Π_{j=i..m} ρ_j, ρ_j =
/// (pdf_light_j / pdf_cam_j)^β: the part of the eye side's sum that no join changes,
/// for a join at t − 1 ≥ m + 2. `light[a]`, over the light walk's vertices from its
/// origin (a = 0), likewise with (pdf_cam / pdf_light)^β. Each entry needs the
/// vertex's reverse density, which its walk stores once two more vertices exist: the
/// last two entries of each walk are not valid, and no join reads them.
#[derive(Default)]
pub struct PartialSums {
    eye: Vec<f64>,
    light: Vec<f64>,
}

/// Whether the join between eye-side vertices m − 1 and m (strategy (·, m)) is
/// feasible: neither scatters by a delta lobe (vertex `end`, a join's own end, never
/// does), and a join to the camera (m = 1) needs a pinhole.
#[inline]
fn eye_join_ok(eye: &[PathVertex], m: usize, pinhole: bool, end: usize) -> bool {
    let delta = |k: usize| k != end && eye[k].delta;
    (m != 1 || pinhole) && !delta(m - 1) && !delta(m)
}

/// Whether the join between light walk vertices a and a − 1 (strategy (a, ·)) is
/// feasible, `delta(a)` saying whether vertex a scatters by a delta lobe: a = 0 is the
/// eye walk hitting the light, impossible for a point light; the origin (a − 1 = 0)
/// can always be joined.
#[inline]
fn light_join_ok(a: usize, delta_light: bool, delta: impl Fn(usize) -> bool) -> bool {
    if a == 0 {
        !delta_light
    } else {
        !delta(a) && (a == 1 || !delta(a - 1))
    }
}

#[inline]
fn ratio(num: f32, den: f32, beta: i32) -> f64 {
    let r = remap0(num) as f64 / remap0(den) as f64;
    if beta == 2 {
        r * r
    } else {
        r
    }
}

impl PartialSums {
    /// The memory its buffers hold.
    pub fn bytes(&self) -> usize {
        (self.eye.capacity() + self.light.capacity()) * std::mem::size_of::<f64>()
    }

    /// From the walks' path-record entries: `eye` in eye order (camera first), `light`
    /// reversed as `WalkEntries` keeps it (origin last). For `bdpt` only (its every
    /// strategy exists); `beta` 2 is the power heuristic, 1 the balance heuristic.
    pub fn fill(&mut self, eye: &[PathVertex], light: &[PathVertex], ends: PathEnds, beta: i32) {
        // The paper's counts: `fill_eye` and `fill_light_sums` without their arithmetic.
        self.eye.clear();
        self.eye.push(0.0);
        for m in 1..eye.len() {
            let v = &eye[m];
            let ok = eye_join_ok(eye, m, ends.pinhole, usize::MAX);
            let prev = self.eye[m - 1];
            self.eye
                .push(ratio(v.pdf_light, v.pdf_cam, beta) * (prev + ok as u8 as f64));
        }
        self.light.clear();
        let len = light.len();
        for a in 0..len {
            let v = &light[len - 1 - a];
            let ok = light_join_ok(a, ends.delta_light, |k| light[len - 1 - k].delta);
            let prev = if a == 0 { 0.0 } else { self.light[a - 1] };
            self.light
                .push(ratio(v.pdf_cam, v.pdf_light, beta) * (prev + ok as u8 as f64));
        }
    }

    /// The eye walk's part alone, with sample counts.
    pub fn fill_eye(
        &mut self,
        eye: &[PathVertex],
        pinhole: bool,
        beta: i32,
        counts: &SampleCounts,
    ) {
        let merging = counts.merge > 0.0;
        self.eye.clear();
        self.eye.push(0.0);
        for m in 1..eye.len() {
            let v = &eye[m];
            let ok = eye_join_ok(eye, m, pinhole, usize::MAX);
            let mut c = pow(
                if m == 1 {
                    counts.light_trace as f64
                } else {
                    counts.connect as f64
                },
                beta,
            ) * ok as u8 as f64;
            if merging && !v.delta {
                c += counts.merge_term(v.pdf_cam, beta);
            }
            let prev = self.eye[m - 1];
            self.eye
                .push(ratio(v.pdf_light, v.pdf_cam, beta) * (prev + c));
        }
    }

    /// The light walk's part alone, with sample counts (`fill_light_sums`).
    pub fn fill_light(
        &mut self,
        light: &[PathVertex],
        delta_light: bool,
        beta: i32,
        counts: &SampleCounts,
    ) {
        fill_light_sums(&mut self.light, light, delta_light, beta, counts);
    }

    /// The eye walk's sums (`fill_eye`).
    pub fn eye(&self) -> &[f64] {
        &self.eye
    }

    /// The light walk's sums (`fill`).
    pub fn light(&self) -> &[f64] {
        &self.light
    }
}

/// A light walk's running sums into `out` (`PartialSums`), from its path-record
/// entries reversed (origin last), with sample counts: a light subpath kept for
/// joins with many eye walks carries its own.
pub fn fill_light_sums(
    out: &mut Vec<f64>,
    light: &[PathVertex],
    delta_light: bool,
    beta: i32,
    counts: &SampleCounts,
) {
    let merging = counts.merge > 0.0;
    out.clear();
    let len = light.len();
    for a in 0..len {
        let v = &light[len - 1 - a];
        let ok = light_join_ok(a, delta_light, |k| light[len - 1 - k].delta);
        let count = if a <= 1 { 1.0 } else { counts.connect as f64 };
        let mut c = pow(count, beta) * ok as u8 as f64;
        // Merging at the vertex before (a − 1 ≥ 1: never the origin) sits with the
        // join on its far side.
        if merging && a >= 2 && !light[len - a].delta {
            c += counts.merge_term(light[len - a].pdf_cam, beta);
        }
        let prev = if a == 0 { 0.0 } else { out[a - 1] };
        out.push(ratio(v.pdf_cam, v.pdf_light, beta) * (prev + c));
    }
}

/// A light walk's running sums split by what they are multiplied by, for a pool
/// whose tiles weigh with different counts (`integrator::auto`'s masks): `out` holds
/// three runs of the walk's length, the terms with count one (s ≤ 1), those that
/// `connect`^β multiplies and those that `merge`^β does, so that
/// `combine_light_sums` gives `fill_light_sums`' sums for any counts.
pub fn fill_light_sums_split(
    out: &mut Vec<f64>,
    light: &[PathVertex],
    delta_light: bool,
    beta: i32,
) {
    let len = light.len();
    out.clear();
    out.resize(3 * len, 0.0);
    let mut prev = [0f64; 3];
    for a in 0..len {
        let v = &light[len - 1 - a];
        let ok = light_join_ok(a, delta_light, |k| light[len - 1 - k].delta) as u8 as f64;
        let c = [
            if a <= 1 { ok } else { 0.0 },
            if a >= 2 { ok } else { 0.0 },
            if a >= 2 && !light[len - a].delta {
                pow(remap0(light[len - a].pdf_cam) as f64, beta)
            } else {
                0.0
            },
        ];
        let r = ratio(v.pdf_cam, v.pdf_light, beta);
        for k in 0..3 {
            prev[k] = r * (prev[k] + c[k]);
            out[k * len + a] = prev[k];
        }
    }
}

/// The running sums with `counts` from `fill_light_sums_split`'s.
pub fn combine_light_sums(split: &[f64], counts: &SampleCounts, beta: i32, out: &mut Vec<f64>) {
    let len = split.len() / 3;
    let (connect, merge) = (
        pow(counts.connect as f64, beta),
        pow(counts.merge as f64, beta),
    );
    out.clear();
    out.extend((0..len).map(|a| split[a] + connect * split[len + a] + merge * split[2 * len + a]));
}

/// What `heuristic_weight_from_sums` needs of the strategy besides its path: its two
/// walks' running sums, the sample counts they were made with, and whether the
/// strategy is the join itself or a merge at its eye end (`Technique`): a merge of eye
/// vertex t − 1 with a light vertex is weighted on the path of join (s, t), whose
/// light end is that vertex's predecessor (`light_end_delta`: which may scatter by a
/// delta lobe, unlike a join's end).
#[derive(Clone, Copy)]
pub struct SumsOf<'a> {
    pub eye: &'a [f64],
    pub light: &'a [f64],
    pub counts: &'a SampleCounts,
    pub merge: bool,
    pub light_end_delta: bool,
}

/// The power (`beta` 2) or balance (1) heuristic weight of strategy (s, t), equal to
/// [`weight`]'s on the path record that `eye` (the path's first t entries, camera
/// first) and `light` (its last s, light end first, origin last) with `join` make; the
/// strategy itself must be feasible. `sums` are the walks' (`PartialSums`), read only
/// for `bdpt`: path tracing's weights need one ratio each way, light tracing's none.
/// With counts (`SumsOf`), it equals [`counted_heuristic_weight`]'s.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn heuristic_weight_from_sums(
    eye: &[PathVertex],
    light: &[PathVertex],
    join: JoinDensities,
    sums: SumsOf,
    ends: PathEnds,
    (s, t): (usize, usize),
    beta: i32,
    integrator: IntegratorKind,
) -> f32 {
    // The paper's counts (all one, no merging) need none of the counts' arithmetic.
    if sums.merge || *sums.counts != SampleCounts::ONE {
        weight_from_sums::<true>(eye, light, join, sums, ends, (s, t), beta, integrator)
    } else {
        weight_from_sums::<false>(eye, light, join, sums, ends, (s, t), beta, integrator)
    }
}

/// `heuristic_weight_from_sums`, with the sample counts read only if `COUNTED`
/// (`bdpt::sample`, whose counts are always the paper's, calls it without).
#[allow(clippy::too_many_arguments)]
pub(crate) fn weight_from_sums<const COUNTED: bool>(
    eye: &[PathVertex],
    light: &[PathVertex],
    join: JoinDensities,
    sums: SumsOf,
    ends: PathEnds,
    (s, t): (usize, usize),
    beta: i32,
    integrator: IntegratorKind,
) -> f32 {
    // The feasibility of the strategies next to this one: the join's ends (eye vertex
    // t − 1, light walk vertex s − 1) scatter through the join, never by a delta lobe;
    // light walk vertex a is `light[s − 1 − a]`, and its origin is never delta.
    let eye_ok = |m: usize| eye_join_ok(eye, m, ends.pinhole, t - 1);
    let end_delta = sums.light_end_delta;
    let light_delta = |a: usize| {
        if COUNTED && a == s - 1 {
            a != 0 && end_delta
        } else {
            a != s - 1 && a != 0 && light[s - 1 - a].delta
        }
    };
    let light_ok = |a: usize| light_join_ok(a, ends.delta_light, light_delta);
    let counts = sums.counts;
    let merging = COUNTED && counts.merge > 0.0;
    let (own, sum) = match integrator {
        IntegratorKind::Lt => (1.0, 0.0),
        IntegratorKind::Pt => {
            let sum = if s == 0 {
                // (1, t − 1), a strategy of path tracing only if t − 1 ≥ 2.
                let ok = t >= 3 && !eye[t - 2].delta;
                ok as u8 as f64 * ratio(join.eye_end, eye[t - 1].pdf_cam, beta)
            } else {
                // (0, t + 1).
                !ends.delta_light as u8 as f64 * ratio(join.light_end, light[0].pdf_light, beta)
            };
            (1.0, sum)
        }
        IntegratorKind::Bdpt | IntegratorKind::Vcm | IntegratorKind::Auto => {
            let n = s + t;
            let count = |s: usize, t: usize| {
                if COUNTED {
                    pow(counts.of(s, t), beta)
                } else {
                    1.0
                }
            };
            let eye_count = |m: usize| count(n - m, m);
            let light_count = |a: usize| count(a, n - a);
            // Own join term, and the merge at the eye end (the strategy itself when
            // `sums.merge`).
            // A merge's join (s, t) may not exist: its light end may be delta.
            let own_join = if s >= 1 && light_delta(s - 1) {
                0.0
            } else {
                count(s, t)
            };
            let mut merge_end = 0.0;
            let eye_side = if t >= 2 {
                let inner = if t >= 3 {
                    let rho = ratio(join.eye_prev, eye[t - 2].pdf_cam, beta);
                    let before = if t >= 4 { sums.eye[t - 3] } else { 0.0 };
                    let mut c = eye_count(t - 2) * eye_ok(t - 2) as u8 as f64;
                    if merging && !eye[t - 2].delta {
                        c += counts.merge_term(eye[t - 2].pdf_cam, beta);
                    }
                    rho * (before + c)
                } else {
                    0.0
                };
                let rho = ratio(join.eye_end, eye[t - 1].pdf_cam, beta);
                let c = eye_count(t - 1) * eye_ok(t - 1) as u8 as f64;
                if merging && s >= 1 {
                    merge_end = rho * counts.merge_term(eye[t - 1].pdf_cam, beta);
                }
                rho * (inner + c)
            } else {
                0.0
            };
            let light_side = if s >= 1 {
                let inner = if s >= 2 {
                    let sigma = ratio(join.light_prev, light[1].pdf_light, beta);
                    let before = if s >= 3 { sums.light[s - 3] } else { 0.0 };
                    let mut c = light_count(s - 2) * light_ok(s - 2) as u8 as f64;
                    if merging && s >= 4 && !light[2].delta {
                        c += counts.merge_term(light[2].pdf_cam, beta);
                    }
                    sigma * (before + c)
                } else {
                    0.0
                };
                let rho = ratio(join.light_end, light[0].pdf_light, beta);
                let mut c = light_count(s - 1) * light_ok(s - 1) as u8 as f64;
                if merging && s >= 3 && !light_delta(s - 2) {
                    c += counts.merge_term(join.light_prev, beta);
                }
                let mut side = rho * (inner + c);
                if merging && s >= 2 && !light_delta(s - 1) {
                    side += counts.merge_term(join.light_end, beta);
                }
                side
            } else {
                0.0
            };
            if !COUNTED {
                (1.0, eye_side + light_side)
            } else if sums.merge {
                (merge_end, own_join + (eye_side + light_side))
            } else {
                (own_join, eye_side + light_side + merge_end)
            }
        }
    };
    if !COUNTED || own == 1.0 {
        (1.0 / (1.0 + sum)) as f32
    } else {
        (own / (own + sum)) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Lcg(u64);
    impl Lcg {
        fn f(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32) / (1u64 << 24) as f32
        }
    }

    /// A random full path: 2–12 vertices, densities over six decades, delta vertices
    /// (zero densities, specularity 1) inside it, random specularities elsewhere.
    fn random_path(r: &mut Lcg) -> Vec<PathVertex> {
        let n = 2 + (r.f() * 11.0) as usize;
        (0..n)
            .map(|k| {
                let delta = k > 0 && k < n - 1 && r.f() < 0.2;
                let mut pdf = || {
                    if delta {
                        0.0
                    } else {
                        10f32.powf(r.f() * 6.0 - 3.0)
                    }
                };
                PathVertex {
                    pdf_cam: pdf(),
                    pdf_light: pdf(),
                    delta,
                    specularity: if delta {
                        1.0
                    } else if r.f() < 0.5 {
                        0.0
                    } else {
                        r.f()
                    },
                }
            })
            .collect()
    }

    /// Random full paths (lengths 2–12, random densities over six decades, delta
    /// vertices, point or area lights, pinhole or not): for every integrator and
    /// weighting, the weights of the feasible strategies sum to one and the
    /// infeasible ones are exactly zero.
    #[test]
    fn weights_sum_to_one_over_feasible_strategies() {
        let mut r = Lcg(42);
        let mut checked = 0;
        for _ in 0..100_000 {
            let path = random_path(&mut r);
            let n = path.len();
            let ends = PathEnds {
                delta_light: r.f() < 0.2,
                pinhole: r.f() < 0.9,
            };
            for integrator in [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt] {
                for weights in [
                    Weights::Power,
                    Weights::Balance,
                    Weights::Nee,
                    Weights::Paper,
                ] {
                    let mut sum = 0.0f64;
                    let mut any = false;
                    for t in 1..=n {
                        let s = n - t;
                        let w = weight(&path, ends, s, t, weights, integrator);
                        assert!((0.0..=1.0 + 1e-6).contains(&w), "weight {w}");
                        if exists(integrator, s, t) && feasible(&path, ends, s, t) {
                            any = true;
                        } else {
                            assert_eq!(w, 0.0, "infeasible ({s},{t}) weighted {w}");
                        }
                        sum += w as f64;
                    }
                    if any {
                        assert!(
                            (sum - 1.0).abs() < 1e-6,
                            "{integrator:?}/{weights:?}: Σw = {sum}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 500_000);
    }

    /// `pt`'s eye walk records a vertex's forward density only at emitters and no
    /// reverse densities (`WalkStart::reverse_pdfs`): path tracing's weights must read
    /// neither, only the last eye vertex's densities (s = 0) and the light end's
    /// (s = 1). Zeroing everything else leaves every weighting's value unchanged.
    #[test]
    fn path_tracing_weights_read_only_the_densities_its_walk_records() {
        let mut r = Lcg(7);
        for _ in 0..20_000 {
            let n = 2 + (r.f() * 11.0) as usize;
            let path: Vec<PathVertex> = (0..n)
                .map(|k| PathVertex {
                    pdf_cam: 10f32.powf(r.f() * 6.0 - 3.0),
                    pdf_light: 10f32.powf(r.f() * 6.0 - 3.0),
                    delta: k > 0 && k < n - 1 && r.f() < 0.2,
                    specularity: r.f(),
                })
                .collect();
            let ends = PathEnds {
                delta_light: r.f() < 0.2,
                pinhole: true,
            };
            for s in 0..=1 {
                let t = n - s;
                if t < 2 {
                    continue;
                }
                // What the walk leaves: the camera's, and the eye end's forward density
                // only if it is the emitter (s = 0); the reverse densities of all but
                // the eye end, which the strategy's own join supplies.
                let mut walked = path.clone();
                for (k, v) in walked.iter_mut().enumerate().take(t) {
                    if k > 0 && (s == 1 || k < t - 1) {
                        v.pdf_cam = 0.0;
                    }
                    if k + 2 < t {
                        v.pdf_light = 0.0;
                    }
                }
                for weights in [
                    Weights::Power,
                    Weights::Balance,
                    Weights::Nee,
                    Weights::Paper,
                ] {
                    let full = weight(&path, ends, s, t, weights, IntegratorKind::Pt);
                    let lazy = weight(&walked, ends, s, t, weights, IntegratorKind::Pt);
                    assert_eq!(full, lazy, "({s},{t}) {weights:?}");
                }
            }
        }
    }

    /// The running-sum weights equal the path record's, for every strategy of random
    /// full paths (`random_path`, with the join's overrides of `build_path`), the sums
    /// made from the walks' parts alone:
    /// the eye walk as the path's first t vertices, the light walk as the rest.
    #[test]
    fn running_sums_give_the_path_records_heuristic_weights() {
        let mut r = Lcg(11);
        let mut sums = PartialSums::default();
        let mut checked = 0;
        for _ in 0..50_000 {
            let path = random_path(&mut r);
            let n = path.len();
            let delta_light = r.f() < 0.2;
            let pinhole = r.f() < 0.9;
            for t in 1..=n {
                let s = n - t;
                let mut p = path.clone();
                p[t - 1].delta = false;
                p[n - 1].delta = false;
                if s > 0 {
                    p[t].delta = false;
                }
                let ends = PathEnds {
                    delta_light: s > 0 && delta_light,
                    pinhole,
                };
                let join = JoinDensities {
                    eye_end: p[t - 1].pdf_light,
                    eye_prev: if t >= 2 { p[t - 2].pdf_light } else { 0.0 },
                    light_end: if s >= 1 { p[t].pdf_cam } else { 0.0 },
                    light_prev: if s >= 2 { p[t + 1].pdf_cam } else { 0.0 },
                };
                // The walks as `WalkEntries` holds them: the light one reversed.
                let (eye, light) = p.split_at(t);
                for beta in [1, 2] {
                    let weights = if beta == 2 {
                        Weights::Power
                    } else {
                        Weights::Balance
                    };
                    sums.fill(eye, light, ends, beta);
                    for integrator in [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt]
                    {
                        if !exists(integrator, s, t) || !feasible(&p, ends, s, t) {
                            continue;
                        }
                        let want = weight(&p, ends, s, t, weights, integrator);
                        let got = heuristic_weight_from_sums(
                            eye,
                            light,
                            join,
                            SumsOf {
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
                        assert!(
                            (want - got).abs() <= 1e-6 * want.max(got) + 1e-30,
                            "{integrator:?} {weights:?} ({s},{t}) of {p:?}: {got} vs {want}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 500_000, "{checked}");
    }

    /// Random sample counts: joins and light tracing from a tenth to ten per eye walk,
    /// merging off or over four decades.
    fn random_counts(r: &mut Lcg) -> SampleCounts {
        SampleCounts {
            connect: 10f32.powf(r.f() * 2.0 - 1.0),
            light_trace: 10f32.powf(r.f() * 2.0 - 1.0),
            merge: if r.f() < 0.3 {
                0.0
            } else {
                10f32.powf(r.f() * 4.0 - 2.0)
            },
        }
    }

    /// With sample counts and merges, every technique's weight over random full paths:
    /// the joins' and merges' weights sum to one, infeasible ones are zero, and with
    /// the paper's counts (all one, no merging) they are the plain heuristics'.
    #[test]
    fn counted_weights_sum_to_one_over_joins_and_merges() {
        let mut r = Lcg(5);
        let mut checked = 0;
        for _ in 0..50_000 {
            let path = random_path(&mut r);
            let n = path.len();
            let ends = PathEnds {
                delta_light: r.f() < 0.2,
                pinhole: r.f() < 0.9,
            };
            let counts = random_counts(&mut r);
            for beta in [1, 2] {
                let mut sum = 0.0f64;
                let mut any = false;
                for t in 1..=n {
                    let w = counted_heuristic_weight(
                        &path,
                        ends,
                        Technique::Join { s: n - t, t },
                        &counts,
                        beta,
                    );
                    assert!((0.0..=1.0 + 1e-6).contains(&w), "weight {w}");
                    any |= feasible(&path, ends, n - t, t);
                    sum += w as f64;
                    let plain = counted_heuristic_weight(
                        &path,
                        ends,
                        Technique::Join { s: n - t, t },
                        &SampleCounts::ONE,
                        beta,
                    );
                    let weights = if beta == 2 {
                        Weights::Power
                    } else {
                        Weights::Balance
                    };
                    let want = weight(&path, ends, n - t, t, weights, IntegratorKind::Bdpt);
                    assert!((plain - want).abs() <= 1e-6, "{plain} vs {want}");
                }
                for k in 0..n {
                    let w = counted_heuristic_weight(
                        &path,
                        ends,
                        Technique::Merge { k },
                        &counts,
                        beta,
                    );
                    if counts.merge > 0.0 && mergeable(&path, k) {
                        any = true;
                    } else {
                        assert_eq!(w, 0.0);
                    }
                    sum += w as f64;
                }
                if any {
                    assert!(
                        (sum - 1.0).abs() < 1e-5,
                        "Σw = {sum} for {path:?}, {counts:?}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 80_000, "{checked}");
    }

    /// The running sums with counts and merges give the record's counted weights, for
    /// joins and for merges at a join's eye end, the sums made from the walks alone.
    #[test]
    fn running_sums_give_the_counted_weights() {
        let mut r = Lcg(13);
        let (mut eye_sums, mut light_sums) = (PartialSums::default(), Vec::new());
        let mut checked = [0usize; 2];
        for _ in 0..30_000 {
            let path = random_path(&mut r);
            let n = path.len();
            let delta_light = r.f() < 0.2;
            let pinhole = r.f() < 0.9;
            let counts = random_counts(&mut r);
            for t in 1..=n {
                let s = n - t;
                for merge in [false, true] {
                    if merge && !(t >= 2 && s >= 1 && mergeable(&path, t - 1)) {
                        continue;
                    }
                    let mut p = path.clone();
                    p[t - 1].delta = false;
                    p[n - 1].delta = false;
                    // A merge's light end is its merged vertex's predecessor, which
                    // may scatter by a delta lobe.
                    if s > 0 && !merge {
                        p[t].delta = false;
                    }
                    let ends = PathEnds {
                        delta_light: s > 0 && delta_light,
                        pinhole,
                    };
                    let tech = if merge {
                        if counts.merge == 0.0 {
                            continue;
                        }
                        Technique::Merge { k: t - 1 }
                    } else {
                        if !feasible(&p, ends, s, t) {
                            continue;
                        }
                        Technique::Join { s, t }
                    };
                    let join = JoinDensities {
                        eye_end: p[t - 1].pdf_light,
                        eye_prev: if t >= 2 { p[t - 2].pdf_light } else { 0.0 },
                        light_end: if s >= 1 { p[t].pdf_cam } else { 0.0 },
                        light_prev: if s >= 2 { p[t + 1].pdf_cam } else { 0.0 },
                    };
                    let (eye, light) = p.split_at(t);
                    for beta in [1, 2] {
                        eye_sums.fill_eye(eye, pinhole, beta, &counts);
                        fill_light_sums(&mut light_sums, light, ends.delta_light, beta, &counts);
                        let want = counted_heuristic_weight(&p, ends, tech, &counts, beta);
                        let got = heuristic_weight_from_sums(
                            eye,
                            light,
                            join,
                            SumsOf {
                                eye: eye_sums.eye(),
                                light: &light_sums,
                                counts: &counts,
                                merge,
                                light_end_delta: merge && s >= 2 && p[t].delta,
                            },
                            ends,
                            (s, t),
                            beta,
                            IntegratorKind::Vcm,
                        );
                        assert!(
                            (want - got).abs() <= 1e-5 * want.max(got) + 1e-30,
                            "{tech:?} β={beta} of {p:?} with {counts:?}: {got} vs {want}"
                        );
                        checked[merge as usize] += 1;
                    }
                }
            }
        }
        assert!(checked[0] > 100_000 && checked[1] > 50_000, "{checked:?}");
    }

    /// One path record's class sums give the heuristics' counted weight of its
    /// technique for any counts (the efficiency estimate's re-weighting).
    #[test]
    fn class_sums_give_the_heuristic_weights_for_any_counts() {
        let mut r = Lcg(29);
        let mut checked = 0;
        let mut odd_checks = 0;
        for _ in 0..20_000 {
            let path = random_path(&mut r);
            let n = path.len();
            let ends = PathEnds {
                delta_light: r.f() < 0.2,
                pinhole: r.f() < 0.9,
            };
            let counts = random_counts(&mut r);
            let n_c = [
                1.0,
                1.0,
                counts.connect as f64,
                counts.light_trace as f64,
                counts.merge as f64,
            ];
            let techs = (1..=n)
                .map(|t| Technique::Join { s: n - t, t })
                .chain((0..n).map(|k| Technique::Merge { k }));
            for tech in techs.clone() {
                let (own, ok) = match tech {
                    Technique::Join { s, t } => (n_c[class_of(s, t)], feasible(&path, ends, s, t)),
                    Technique::Merge { k } => (n_c[CLASS_MERGE], mergeable(&path, k)),
                };
                if !ok || own == 0.0 {
                    continue;
                }
                for beta in [1, 2] {
                    let [q, odd] = class_ratio_sums(&path, ends, tech, beta);
                    if beta == 2 && odd_checks < 20_000 {
                        // The cubed sums from each technique's balance weight against
                        // this one's: w_i / w_own = n_i·(p_i/p_own) / n_own.
                        let w_own = counted_heuristic_weight(&path, ends, tech, &counts, 1);
                        let mut want = [0f64; CLASSES];
                        for other in techs.clone() {
                            let (n_i, ok) = match other {
                                Technique::Join { s, t } => {
                                    (n_c[class_of(s, t)], feasible(&path, ends, s, t))
                                }
                                Technique::Merge { k } => (n_c[CLASS_MERGE], mergeable(&path, k)),
                            };
                            let class = match other {
                                Technique::Join { s, t } => class_of(s, t),
                                Technique::Merge { .. } => CLASS_MERGE,
                            };
                            if ok && n_i > 0.0 {
                                let w = counted_heuristic_weight(&path, ends, other, &counts, 1);
                                let ratio = (w / w_own) as f64 * own / n_i;
                                want[class] += ratio * ratio * ratio;
                            }
                        }
                        for c in 0..CLASSES {
                            if n_c[c] > 0.0 {
                                let tol = 1e-3 * want[c].max(odd[c]) + 1e-30;
                                assert!(
                                    (want[c] - odd[c]).abs() <= tol,
                                    "{tech:?} class {c} of {path:?}: {} vs {}",
                                    odd[c],
                                    want[c]
                                );
                            }
                        }
                        odd_checks += 1;
                    }
                    let total: f64 = q.iter().zip(n_c).map(|(q, c)| q * pow(c, beta)).sum();
                    let got = (pow(own, beta) / total) as f32;
                    let want = counted_heuristic_weight(&path, ends, tech, &counts, beta);
                    assert!(
                        (got - want).abs() <= 1e-5 * want.max(got) + 1e-30,
                        "{tech:?} β={beta} of {path:?} with {counts:?}: {got} vs {want}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(
            checked > 100_000 && odd_checks == 20_000,
            "{checked} {odd_checks}"
        );
    }

    /// The split light sums recombine into the light sums of any counts.
    #[test]
    fn split_light_sums_recombine_for_any_counts() {
        let mut r = Lcg(31);
        let (mut split, mut got, mut want) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..20_000 {
            let path = random_path(&mut r);
            let delta_light = r.f() < 0.2;
            let counts = random_counts(&mut r);
            for beta in [1, 2] {
                fill_light_sums_split(&mut split, &path, delta_light, beta);
                combine_light_sums(&split, &counts, beta, &mut got);
                fill_light_sums(&mut want, &path, delta_light, beta, &counts);
                assert_eq!(got.len(), want.len());
                for (g, w) in got.iter().zip(&want) {
                    assert!(
                        (g - w).abs() <= 1e-9 * w.abs().max(g.abs()) + 1e-300,
                        "{g} vs {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn paper_weights_telescope_without_deltas() {
        // No delta vertices, area light: P(t−2)(1 − W) over t plus P(n−2) sums to 1, so
        // no normalisation is needed and light tracing gets nothing.
        let w = [0.0, 0.3, 0.9, 0.5, 0.0];
        let path: Vec<PathVertex> = w
            .iter()
            .map(|&s| PathVertex {
                pdf_cam: 1.0,
                pdf_light: 1.0,
                delta: false,
                specularity: s,
            })
            .collect();
        let ends = PathEnds {
            delta_light: false,
            pinhole: true,
        };
        let n = path.len();
        let mut prefix = vec![0.0; n];
        specularity_prefix(&path, &mut prefix);
        let raw: f64 = (1..=n).map(|t| paper_raw(&path, &prefix, n - t, t)).sum();
        assert!((raw - 1.0).abs() < 1e-12);
        assert_eq!(
            weight(&path, ends, n - 1, 1, Weights::Paper, IntegratorKind::Bdpt),
            0.0
        );
    }
}
