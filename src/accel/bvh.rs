//! The built-in BVH: binned SAH build (parallel for large inputs) into a binary tree,
//! collapsed into 8-wide nodes whose leaves are packs of four triangles; the boxes are
//! tested four at a time and each pack with one SIMD watertight triangle test. The
//! children a visit pushes on the stack are prefetched as they are pushed: a traversal
//! waits mostly on its node loads, and this overlaps them with the nearer subtree.
//!
//! Instances are usually copied into world space before the build rather than kept
//! as a two-level structure: a single-level tree over world triangles needs no
//! per-instance ray transform and no overlapping instance boxes, which is faster per
//! ray. Meshes placed so often that copies would not fit stay instances, in the top
//! level that `instanced.rs` puts over this tree.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use super::triangle::{self, RayShear, Tri4};
use super::{Hit, HitFilter, Ray, RayQuery, NO_INSTANCE};
use crate::scene::{Bounds, Geometry};
use std::sync::Arc;

const BINS: usize = 16;
/// Triangles tested by one SIMD pack: a leaf of up to this many costs one test.
const PACK: usize = 4;
const MAX_LEAF: usize = PACK;
pub(super) const MAX_DEPTH: usize = 60;
/// Children per wide node: a multiple of four, tested four at a time. Eight rather
/// than four makes the tree a third shallower, which pays because a traversal waits
/// mostly on loading nodes (+10–15% rays/s on both queries, `halfway bench-rays`).
const WIDTH: usize = 8;
/// Each wide node visited pushes all but one of its children (it descends into that).
const STACK_LEN: usize = (WIDTH - 1) * MAX_DEPTH + 8;
/// SAH costs in units of one box test of a wide node: a pack test costs a little more.
const PACK_COST: f32 = 1.5;

thread_local! {
    static TRAVERSAL_STACK: std::cell::RefCell<Vec<StackEntry>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// The query a traversal answers: the ray as asked, which the hit filter is given,
/// and the placement whose prototype this tree is (`NO_INSTANCE` for the world's).
/// Hits carry `inst`.
#[derive(Clone, Copy)]
pub(super) struct Query<'a> {
    pub(super) ray: &'a Ray,
    pub(super) inst: u32,
}

/// A child waiting on the traversal stack: a wide node (`count == 0`) or a leaf of
/// `count` packs, and the distance at which the ray enters its box.
#[derive(Clone, Copy, Default)]
struct StackEntry {
    child: u32,
    count: u32,
    t_near: f32,
}
/// Nodes with more references than this are split on another thread.
const PARALLEL_THRESHOLD: usize = 16 * 1024;
/// Conservative box test: widen the far distance by 2γ(3) (Ize 2013) so that rounding
/// never culls a box the exact test would enter.
pub(super) const BOX_EPS: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(super) struct Node {
    pub(super) min: [f32; 3],
    /// Leaf: first triangle in leaf order. Interior: index of the right child (the
    /// left child follows its parent).
    pub(super) offset: u32,
    pub(super) max: [f32; 3],
    /// Triangles in the leaf; 0 for interior nodes.
    pub(super) count: u32,
}

pub struct Bvh {
    /// The binary tree collapsed into `WIDTH`-wide nodes, root first.
    wide: Vec<WideNode>,
    /// Leaf triangles, in packs of four, in leaf order.
    packs: Vec<Tri4>,
    /// The alpha test, when the scene has one: every candidate hit goes through it.
    filter: Option<Arc<dyn HitFilter>>,
    pub build_time: std::time::Duration,
}

/// The children's boxes in structure-of-arrays form, so one SIMD operation tests four
/// of them: `bounds[axis]` holds the children's minima and `bounds[3 + axis]` their maxima.
/// A child is an inner node (`count == 0`, `child` its index), a leaf (`count` packs
/// from `child`), or empty (an inverted box, which no ray enters).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct WideNode {
    bounds: [[f32; WIDTH]; 6],
    child: [u32; WIDTH],
    count: [u32; WIDTH],
}

const EMPTY: u32 = u32::MAX;

const EMPTY_NODE: WideNode = WideNode {
    bounds: [
        [f32::INFINITY; WIDTH],
        [f32::INFINITY; WIDTH],
        [f32::INFINITY; WIDTH],
        [f32::NEG_INFINITY; WIDTH],
        [f32::NEG_INFINITY; WIDTH],
        [f32::NEG_INFINITY; WIDTH],
    ],
    child: [EMPTY; WIDTH],
    count: [0; WIDTH],
};

/// Where a binary leaf's triangles go: packs are appended as leaves are met.
struct LeafPacker<'a> {
    /// Triangle ids in leaf order, and their vertices (gathered in parallel).
    refs: &'a [u32],
    tris: Vec<[Vec3; 3]>,
    packs: Vec<Tri4>,
}

impl LeafPacker<'_> {
    /// Packs binary leaf `n` and returns (first pack, pack count).
    fn pack(&mut self, n: &Node) -> (u32, u32) {
        let first = self.packs.len() as u32;
        let range = n.offset as usize..(n.offset + n.count) as usize;
        for (ids, vertices) in self.refs[range.clone()]
            .chunks(PACK)
            .zip(self.tris[range].chunks(PACK))
        {
            let mut tris = [([Vec3::ZERO; 3], 0); PACK];
            for (slot, (&id, &v)) in tris.iter_mut().zip(ids.iter().zip(vertices)) {
                *slot = (v, id);
            }
            self.packs.push(Tri4::pack(&tris[..ids.len()]));
        }
        (first, self.packs.len() as u32 - first)
    }
}

/// Collapses binary node `b` (an inner node) into wide node slot `out[at]`: it pulls
/// up grandchildren, largest box first, until `WIDTH` children or only leaves remain.
fn collapse(bin: &[Node], b: usize, out: &mut Vec<WideNode>, at: usize, leaves: &mut LeafPacker) {
    let area = |i: usize| {
        let n = &bin[i];
        Bounds {
            min: Vec3::from_array(n.min),
            max: Vec3::from_array(n.max),
        }
        .surface_area()
    };
    let mut kids: Vec<usize> = vec![b + 1, bin[b].offset as usize];
    while kids.len() < WIDTH {
        let best = kids
            .iter()
            .enumerate()
            .filter(|(_, &k)| bin[k].count == 0)
            .max_by(|a, c| area(*a.1).total_cmp(&area(*c.1)));
        let Some((slot, &k)) = best else { break };
        kids.swap_remove(slot);
        kids.push(k + 1);
        kids.push(bin[k].offset as usize);
    }
    let mut node = EMPTY_NODE;
    let mut inner = Vec::new();
    for (i, &k) in kids.iter().enumerate() {
        let n = &bin[k];
        set_child_box(&mut node, i, n);
        if n.count > 0 {
            (node.child[i], node.count[i]) = leaves.pack(n);
        } else {
            inner.push((i, k));
        }
    }
    out[at] = node;
    for (i, k) in inner {
        let idx = out.len();
        out.push(node);
        out[at].child[i] = idx as u32;
        collapse(bin, k, out, idx, leaves);
    }
}

fn set_child_box(node: &mut WideNode, i: usize, n: &Node) {
    for axis in 0..3 {
        node.bounds[axis][i] = n.min[axis];
        node.bounds[3 + axis][i] = n.max[axis];
    }
}

/// Per-ray constants of the box test. Each axis reads its near and far planes by the
/// sign of the direction (no min/max of the two planes). A zero direction component
/// gives infinite slab distances, and 0·∞ = NaN where the ray lies in a plane of the
/// box: for such rays (`axis_parallel`) the test uses `max_or_first`/`min_or_first`,
/// which keep the running value, counting the ray as inside that slab as the
/// boundary is; other rays take the plain min/max.
struct BoxRay {
    o: [Vec4; 3],
    inv: [Vec4; 3],
    near: [usize; 3],
    far: [usize; 3],
    axis_parallel: bool,
}

impl BoxRay {
    fn new(ray: &Ray) -> BoxRay {
        let inv = ray.dir.recip();
        let near = |a: usize| {
            if inv[a].is_sign_negative() {
                3 + a
            } else {
                a
            }
        };
        BoxRay {
            o: [
                Vec4::splat(ray.origin.x),
                Vec4::splat(ray.origin.y),
                Vec4::splat(ray.origin.z),
            ],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            near: [near(0), near(1), near(2)],
            far: [(near(0) + 3) % 6, (near(1) + 3) % 6, (near(2) + 3) % 6],
            axis_parallel: !inv.is_finite(),
        }
    }

    /// Entry distances of the children's boxes and a bit mask of those entered
    /// before `t_max`.
    #[inline(always)]
    fn enter<const AXIS_PARALLEL: bool>(&self, n: &WideNode, t_max: f32) -> ([f32; WIDTH], u32) {
        let mut entry = [0.0; WIDTH];
        let mut mask = 0;
        for quad in 0..WIDTH / 4 {
            // Children fill the first slots: an empty quad ends the node.
            if quad > 0 && n.child[4 * quad] == EMPTY {
                break;
            }
            let lanes = |plane: usize| Vec4::from_slice(&n.bounds[plane][4 * quad..4 * quad + 4]);
            let mut t_near = Vec4::ZERO;
            let mut t_far = Vec4::splat(t_max);
            for a in 0..3 {
                let t0 = (lanes(self.near[a]) - self.o[a]) * self.inv[a];
                let t1 = (lanes(self.far[a]) - self.o[a]) * self.inv[a];
                if AXIS_PARALLEL {
                    t_near = max_or_first(t_near, t0);
                    t_far = min_or_first(t_far, t1);
                } else {
                    t_near = t_near.max(t0);
                    t_far = t_far.min(t1);
                }
            }
            t_near.write_to_slice(&mut entry[4 * quad..4 * quad + 4]);
            mask |= (t_far * BOX_EPS).cmpge(t_near).bitmask() << (4 * quad);
        }
        (entry, mask)
    }
}

/// Lane-wise max(a, b), `a` where `b` is NaN (glam leaves `max`'s NaN behaviour
/// unspecified).
#[inline(always)]
fn max_or_first(a: Vec4, b: Vec4) -> Vec4 {
    Vec4::select(b.cmpgt(a), b, a)
}

/// Lane-wise min(a, b), `a` where `b` is NaN.
#[inline(always)]
fn min_or_first(a: Vec4, b: Vec4) -> Vec4 {
    Vec4::select(b.cmplt(a), b, a)
}

#[derive(Clone, Copy)]
pub(super) struct PrimInfo {
    pub(super) bounds: Bounds,
    pub(super) centroid: Vec3,
}

#[derive(Clone, Copy)]
struct Bin {
    bounds: Bounds,
    count: u32,
}

const EMPTY_BIN: Bin = Bin {
    bounds: Bounds::EMPTY,
    count: 0,
};

type Bins = [[Bin; BINS]; 3];

fn bin_refs(refs: &[u32], info: &[PrimInfo], cmin: Vec3, scale: Vec3) -> Bins {
    let mut bins = [[EMPTY_BIN; BINS]; 3];
    for &r in refs {
        let p = &info[r as usize];
        for (axis, axis_bins) in bins.iter_mut().enumerate() {
            let b = bin_index(p.centroid[axis], cmin[axis], scale[axis]);
            axis_bins[b].count += 1;
            axis_bins[b].bounds = axis_bins[b].bounds.union(&p.bounds);
        }
    }
    bins
}

#[inline]
fn bin_index(c: f32, min: f32, scale: f32) -> usize {
    (((c - min) * scale) as usize).min(BINS - 1)
}

fn merge_bins(mut a: Bins, b: &Bins) -> Bins {
    for axis in 0..3 {
        for i in 0..BINS {
            a[axis][i].count += b[axis][i].count;
            a[axis][i].bounds = a[axis][i].bounds.union(&b[axis][i].bounds);
        }
    }
    a
}

/// The binned SAH builder, over anything with a box (triangles here, instances in
/// `instanced.rs`).
pub(super) struct Builder<'a> {
    pub(super) info: &'a [PrimInfo],
}

impl Builder<'_> {
    fn bounds_of(&self, refs: &[u32]) -> (Bounds, Bounds) {
        let fold = |(b, c): (Bounds, Bounds), r: &u32| {
            let p = &self.info[*r as usize];
            let mut c = c;
            c.grow(p.centroid);
            (b.union(&p.bounds), c)
        };
        if refs.len() >= PARALLEL_THRESHOLD {
            refs.par_iter()
                .fold(|| (Bounds::EMPTY, Bounds::EMPTY), fold)
                .reduce(
                    || (Bounds::EMPTY, Bounds::EMPTY),
                    |a, b| (a.0.union(&b.0), a.1.union(&b.1)),
                )
        } else {
            refs.iter().fold((Bounds::EMPTY, Bounds::EMPTY), fold)
        }
    }

    /// Builds the subtree over `refs`; node offsets are relative to the returned
    /// vector and leaf offsets relative to the start of `refs`.
    pub(super) fn build(&self, refs: &mut [u32], depth: usize) -> Vec<Node> {
        let mut nodes = Vec::with_capacity(2 * refs.len() / 2 + 1);
        self.build_into(refs, depth, 0, &mut nodes);
        nodes
    }

    fn build_into(&self, refs: &mut [u32], depth: usize, first: u32, nodes: &mut Vec<Node>) {
        let (bounds, cbounds) = self.bounds_of(refs);
        let n = refs.len();
        let me = nodes.len();
        nodes.push(Node {
            min: bounds.min.to_array(),
            offset: first,
            max: bounds.max.to_array(),
            count: n as u32,
        });
        if n <= 1 || depth >= MAX_DEPTH {
            return;
        }
        let mid = match self.split(refs, &bounds, &cbounds) {
            Some(mid) => mid,
            None => return, // the SAH prefers a leaf
        };
        let (left, right) = refs.split_at_mut(mid);
        nodes[me].count = 0;
        if n >= PARALLEL_THRESHOLD {
            let (l, r) = rayon::join(
                || self.build(left, depth + 1),
                || self.build(right, depth + 1),
            );
            let base = nodes.len() as u32;
            for mut node in l {
                if node.count == 0 {
                    node.offset += base;
                } else {
                    node.offset += first;
                }
                nodes.push(node);
            }
            let rbase = nodes.len() as u32;
            nodes[me].offset = rbase;
            for mut node in r {
                if node.count == 0 {
                    node.offset += rbase;
                } else {
                    node.offset += first + mid as u32;
                }
                nodes.push(node);
            }
        } else {
            self.build_into(left, depth + 1, first, nodes);
            nodes[me].offset = nodes.len() as u32;
            self.build_into(right, depth + 1, first + mid as u32, nodes);
        }
    }

    /// Partitions `refs` by the best binned SAH split and returns the split point, or
    /// None when a leaf is cheaper (and small enough).
    fn split(&self, refs: &mut [u32], bounds: &Bounds, cbounds: &Bounds) -> Option<usize> {
        let n = refs.len();
        let extent = cbounds.extent();
        if extent.max_element() <= 0.0 || !extent.is_finite() {
            // All centroids coincide: no spatial split separates them.
            return (n > MAX_LEAF).then_some(n / 2);
        }
        let scale = Vec3::select(
            extent.cmpgt(Vec3::ZERO),
            Vec3::splat(BINS as f32) / extent * (1.0 - 1e-6),
            Vec3::ZERO,
        );
        let bins = if n >= PARALLEL_THRESHOLD {
            refs.par_chunks(4096)
                .map(|c| bin_refs(c, self.info, cbounds.min, scale))
                .reduce(|| [[EMPTY_BIN; BINS]; 3], |a, b| merge_bins(a, &b))
        } else {
            bin_refs(refs, self.info, cbounds.min, scale)
        };
        let mut best = (f32::INFINITY, 0usize, 0usize);
        for axis in 0..3 {
            if scale[axis] == 0.0 {
                continue;
            }
            // Sweep from the right to get the right-side areas and counts.
            let mut right_area = [0.0f32; BINS];
            let mut right_count = [0u32; BINS];
            let mut acc = Bounds::EMPTY;
            let mut cnt = 0;
            for i in (1..BINS).rev() {
                acc = acc.union(&bins[axis][i].bounds);
                cnt += bins[axis][i].count;
                right_area[i] = if cnt > 0 { acc.surface_area() } else { 0.0 };
                right_count[i] = cnt;
            }
            let mut acc = Bounds::EMPTY;
            let mut cnt = 0;
            for i in 0..BINS - 1 {
                acc = acc.union(&bins[axis][i].bounds);
                cnt += bins[axis][i].count;
                if cnt == 0 || right_count[i + 1] == 0 {
                    continue;
                }
                let cost = acc.surface_area() * packs(cnt as usize)
                    + right_area[i + 1] * packs(right_count[i + 1] as usize);
                if cost < best.0 {
                    best = (cost, axis, i + 1);
                }
            }
        }
        if !best.0.is_finite() {
            return (n > MAX_LEAF).then_some(n / 2);
        }
        let area = bounds.surface_area().max(f32::MIN_POSITIVE);
        let split_cost = 1.0 + PACK_COST * best.0 / area;
        if split_cost >= PACK_COST * packs(n) && n <= MAX_LEAF {
            return None;
        }
        let (_, axis, split_bin) = best;
        let (cmin, s) = (cbounds.min[axis], scale[axis]);
        let info = self.info;
        let mid = partition(refs, |r| {
            bin_index(info[r as usize].centroid[axis], cmin, s) < split_bin
        });
        if mid == 0 || mid == n {
            return Some(n / 2);
        }
        Some(mid)
    }
}

/// Pack tests a leaf of `n` triangles costs.
fn packs(n: usize) -> f32 {
    n.div_ceil(PACK) as f32
}

fn partition(refs: &mut [u32], left: impl Fn(u32) -> bool) -> usize {
    let mut i = 0;
    let mut j = refs.len();
    while i < j {
        if left(refs[i]) {
            i += 1;
        } else {
            j -= 1;
            refs.swap(i, j);
        }
    }
    i
}

impl Bvh {
    pub fn build(geometry: &Geometry) -> Bvh {
        Self::build_over(geometry, (0..geometry.triangle_count() as u32).collect())
    }

    /// The tree over the triangles `prims` of `geometry` only (hits name them by their
    /// ids in `geometry`).
    pub fn build_over(geometry: &Geometry, prims: Vec<u32>) -> Bvh {
        let start = std::time::Instant::now();
        let n = geometry.triangle_count();
        let info: Vec<PrimInfo> = (0..n as u32)
            .into_par_iter()
            .map(|t| {
                let [a, b, c] = geometry.triangle(t);
                let mut bounds = Bounds::EMPTY;
                bounds.grow(a);
                bounds.grow(b);
                bounds.grow(c);
                PrimInfo {
                    bounds,
                    centroid: bounds.center(),
                }
            })
            .collect();
        let mut refs = prims;
        let n = refs.len();
        let nodes = if n == 0 {
            Vec::new()
        } else {
            Builder { info: &info }.build(&mut refs, 0)
        };
        let mut wide = Vec::new();
        let mut leaves = LeafPacker {
            refs: &refs,
            tris: refs.par_iter().map(|&r| geometry.triangle(r)).collect(),
            packs: Vec::with_capacity(n.div_ceil(PACK)),
        };
        if let Some(root) = nodes.first() {
            // The root always becomes a wide node; a single-leaf tree is its only child.
            wide.push(EMPTY_NODE);
            if root.count > 0 {
                set_child_box(&mut wide[0], 0, root);
                (wide[0].child[0], wide[0].count[0]) = leaves.pack(root);
            } else {
                collapse(&nodes, 0, &mut wide, 0, &mut leaves);
            }
        }
        let packs = leaves.packs;
        Bvh {
            wide,
            packs,
            filter: None,
            build_time: start.elapsed(),
        }
    }

    /// Installs a hit filter (the alpha test), or removes it with None.
    pub fn with_filter(mut self, filter: Option<Arc<dyn HitFilter>>) -> Bvh {
        self.filter = filter;
        self
    }

    pub fn node_count(&self) -> usize {
        self.wide.len()
    }

    pub fn memory_bytes(&self) -> usize {
        self.wide.len() * std::mem::size_of::<WideNode>()
            + self.packs.len() * std::mem::size_of::<Tri4>()
    }

    /// Asks for a pushed child's cache lines: its visit waits on them otherwise, and a
    /// pushed child is usually visited after its nearer siblings' subtrees.
    #[inline(always)]
    fn prefetch(&self, child: u32, count: u32) {
        if count == 0 {
            let n = &self.wide[child as usize];
            prefetch(&n.bounds[0]);
            prefetch(&n.bounds[2]);
            prefetch(&n.bounds[4]);
            prefetch(&n.child);
        } else {
            let p = &self.packs[child as usize];
            prefetch(&p.v[0]);
            prefetch(&p.v[4]);
            prefetch(&p.v[8]);
        }
    }

    /// Tests leaf `count` packs from `first` against hits nearer than `closest`; true
    /// when one was found (and made the new closest).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn test_leaf(
        &self,
        ray: &Ray,
        query: Query,
        shear: &mut Option<RayShear>,
        first: u32,
        count: u32,
        closest: &mut f32,
        best: &mut Option<Hit>,
    ) -> bool {
        let shear = shear.get_or_insert_with(|| RayShear::new(ray.origin.into(), ray.dir.into()));
        let first = first as usize;
        let mut found = false;
        for pack in &self.packs[first..first + count as usize] {
            let hits = triangle::intersect4(shear, pack, *closest);
            let mut mask = hits.mask;
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if hits.t[lane] < *closest {
                    let hit = Hit {
                        t: hits.t[lane],
                        prim: pack.prim[lane],
                        u: hits.b1[lane],
                        v: hits.b2[lane],
                        inst: query.inst,
                    };
                    if let Some(f) = &self.filter {
                        if !f.accepts(query.ray, &hit) {
                            continue;
                        }
                    }
                    *closest = hit.t;
                    *best = Some(hit);
                    found = true;
                }
            }
        }
        found
    }

    /// Walks the wide tree: a closest-hit query nearest child first, an any-hit one
    /// leaves first, stopping at the first hit.
    #[inline(always)]
    fn traverse(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        let query = Query {
            ray,
            inst: NO_INSTANCE,
        };
        self.traverse_for(ray, query, t_max, any)
    }

    /// `traverse` with `ray` in this tree's space, for `query` (they differ inside an
    /// instance).
    #[inline(always)]
    pub(super) fn traverse_for(
        &self,
        ray: &Ray,
        query: Query,
        t_max: f32,
        any: bool,
    ) -> Option<Hit> {
        if self.wide.is_empty() || t_max.is_nan() || t_max <= 0.0 {
            return None;
        }
        let boxes = BoxRay::new(ray);
        // The traversal stack lives in thread-local storage: a fresh array per ray
        // would be zeroed on every query (a 2 KB memset, ~7% of a ray's time).
        TRAVERSAL_STACK.with(|cell| {
            let mut stack = cell.borrow_mut();
            if stack.len() < STACK_LEN {
                stack.resize(STACK_LEN, StackEntry::default());
            }
            let stack = &mut stack[..STACK_LEN];
            if boxes.axis_parallel {
                self.traverse_with::<true>(stack, ray, query, &boxes, t_max, any)
            } else {
                self.traverse_with::<false>(stack, ray, query, &boxes, t_max, any)
            }
        })
    }

    #[inline(always)]
    fn traverse_with<const AXIS_PARALLEL: bool>(
        &self,
        stack: &mut [StackEntry],
        ray: &Ray,
        query: Query,
        boxes: &BoxRay,
        t_max: f32,
        any: bool,
    ) -> Option<Hit> {
        let mut closest = t_max;
        let mut best: Option<Hit> = None;
        let mut sp = 0usize;
        // Most rays reach no leaf: the triangle test's setup waits for the first.
        let mut shear: Option<RayShear> = None;
        // The node being visited: a wide node (count 0) or a leaf of `count` packs.
        let (mut child, mut count) = (0u32, 0u32);
        loop {
            if count == 0 {
                let node = &self.wide[child as usize];
                let (t_near, mut mask) = boxes.enter::<AXIS_PARALLEL>(node, closest);
                if mask != 0 {
                    if mask & (mask - 1) == 0 {
                        // One child entered: descend without touching the stack.
                        let only = mask.trailing_zeros() as usize;
                        (child, count) = (node.child[only], node.count[only]);
                        continue;
                    }
                    if any {
                        // A shadow ray tests every leaf it enters here, their packs
                        // fetched together, before loading another node: any hit ends
                        // it. The inner children go on the stack in slot order (no
                        // distance can cull them before a hit ends the query).
                        let mut leaves = 0u32;
                        let mut inner = 0u32;
                        let mut m = mask;
                        while m != 0 {
                            let i = m.trailing_zeros() as usize;
                            m &= m - 1;
                            self.prefetch(node.child[i], node.count[i]);
                            if node.count[i] == 0 {
                                inner |= 1 << i;
                            } else {
                                leaves |= 1 << i;
                            }
                        }
                        while leaves != 0 {
                            let i = leaves.trailing_zeros() as usize;
                            leaves &= leaves - 1;
                            let (c, n) = (node.child[i], node.count[i]);
                            if self.test_leaf(ray, query, &mut shear, c, n, &mut closest, &mut best)
                            {
                                return best;
                            }
                        }
                        if inner != 0 {
                            let last = 31 - inner.leading_zeros() as usize;
                            inner &= !(1 << last);
                            while inner != 0 {
                                let i = inner.trailing_zeros() as usize;
                                inner &= inner - 1;
                                stack[sp] = StackEntry {
                                    child: node.child[i],
                                    count: 0,
                                    t_near: t_near[i],
                                };
                                sp += 1;
                            }
                            (child, count) = (node.child[last], 0);
                            continue;
                        }
                    } else {
                        // Several: push them farthest first and descend into the nearest.
                        let mut order = [(0usize, 0f32); WIDTH];
                        let mut k = 0;
                        while mask != 0 {
                            let i = mask.trailing_zeros() as usize;
                            mask &= mask - 1;
                            let t = t_near[i];
                            let mut j = k;
                            while j > 0 && order[j - 1].1 < t {
                                order[j] = order[j - 1];
                                j -= 1;
                            }
                            order[j] = (i, t);
                            k += 1;
                        }
                        for &(i, _) in &order[..k - 1] {
                            self.prefetch(node.child[i], node.count[i]);
                            stack[sp] = StackEntry {
                                child: node.child[i],
                                count: node.count[i],
                                t_near: t_near[i],
                            };
                            sp += 1;
                        }
                        let nearest = order[k - 1].0;
                        (child, count) = (node.child[nearest], node.count[nearest]);
                        continue;
                    }
                }
            } else if self.test_leaf(
                ray,
                query,
                &mut shear,
                child,
                count,
                &mut closest,
                &mut best,
            ) && any
            {
                return best;
            }
            // Next from the stack, skipping boxes that lie beyond the closest hit.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let e = stack[sp];
                if e.t_near <= closest * BOX_EPS {
                    (child, count) = (e.child, e.count);
                    break;
                }
            }
        }
    }
}

impl RayQuery for Bvh {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.traverse(ray, t_max, false)
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.traverse(ray, t_max, true).is_some()
    }
    fn backend_name(&self) -> &'static str {
        "bvh"
    }
}

/// Reference answer for tests: every triangle, same watertight test.
pub fn brute_force(geometry: &Geometry, ray: &Ray, t_max: f32) -> Option<Hit> {
    let shear = RayShear::new(ray.origin.into(), ray.dir.into());
    let mut best: Option<Hit> = None;
    let mut closest = t_max;
    for t in 0..geometry.triangle_count() as u32 {
        let [a, b, c] = geometry.triangle(t);
        if let Some((d, u, v)) = triangle::intersect(&shear, a, b, c, closest) {
            closest = d;
            best = Some(Hit {
                t: d,
                prim: t,
                u,
                v,
                inst: NO_INSTANCE,
            });
        }
    }
    best
}

/// A cache-line prefetch (`prefetcht0`): a hint that cannot fault, issued through
/// `safe_arch`, which keeps the intrinsic's `unsafe` out of this crate.
#[cfg(all(
    any(target_arch = "x86", target_arch = "x86_64"),
    target_feature = "sse"
))]
#[inline(always)]
fn prefetch<T>(x: &T) {
    safe_arch::prefetch_t0(x);
}

/// Elsewhere the hardware's own prefetchers are all there is.
#[cfg(not(all(
    any(target_arch = "x86", target_arch = "x86_64"),
    target_feature = "sse"
)))]
#[inline(always)]
fn prefetch<T>(_: &T) {}
