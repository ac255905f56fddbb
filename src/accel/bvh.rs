//! The built-in BVH: binned SAH build (parallel for large inputs), depth-first flattened
//! 32-byte nodes, triangles copied into leaf order, watertight triangle test.
//!
//! Instances are flattened into world space before the build rather than kept as a
//! two-level structure: a single-level tree over world triangles needs no per-instance
//! ray transform and no overlapping instance boxes, which is faster per ray, and the
//! memory it costs (one copy of each instanced mesh) is small for the scenes a path
//! tracer is given; `halfway info` reports it.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use super::triangle::{self, RayShear};
use super::{Hit, Ray, RayQuery};
use crate::scene::{Bounds, Geometry};

const BINS: usize = 16;
const MAX_LEAF: usize = 4;
const MAX_DEPTH: usize = 60;
/// Each wide node popped pushes at most four children: three more per level.
const STACK_LEN: usize = 3 * MAX_DEPTH + 8;

thread_local! {
    static TRAVERSAL_STACK: std::cell::RefCell<Vec<(u32, u32, f32)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}
/// Nodes with more references than this are split on another thread.
const PARALLEL_THRESHOLD: usize = 16 * 1024;
/// Conservative box test: widen the far distance by 2γ(3) (Ize 2013) so that rounding
/// never culls a box the exact test would enter.
const BOX_EPS: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node {
    min: [f32; 3],
    /// Leaf: first triangle in leaf order. Interior: index of the right child (the
    /// left child follows its parent).
    offset: u32,
    max: [f32; 3],
    /// Triangles in the leaf; 0 for interior nodes.
    count: u32,
}

pub struct Bvh {
    /// The binary tree collapsed into 4-wide nodes, root first.
    wide: Vec<Node4>,
    /// Triangle vertices in leaf order.
    tris: Vec<[Vec3; 3]>,
    /// Leaf order → scene triangle id.
    prim_ids: Vec<u32>,
    pub build_time: std::time::Duration,
}

/// Four children's boxes in structure-of-arrays form, so one SIMD operation tests all
/// four. A child is an inner node (`count == 0`, `child` its index), a leaf (`count`
/// triangles from `child`), or empty (`child == EMPTY`, a box no ray enters).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node4 {
    min_x: [f32; 4],
    min_y: [f32; 4],
    min_z: [f32; 4],
    max_x: [f32; 4],
    max_y: [f32; 4],
    max_z: [f32; 4],
    child: [u32; 4],
    count: [u32; 4],
}

const EMPTY: u32 = u32::MAX;

/// Collapses binary node `b` (an inner node) into wide node slot `out[at]`: it pulls
/// up grandchildren, largest box first, until four children or only leaves remain.
fn collapse(bin: &[Node], b: usize, out: &mut Vec<Node4>, at: usize) {
    let area = |i: usize| {
        let n = &bin[i];
        Bounds {
            min: Vec3::from_array(n.min),
            max: Vec3::from_array(n.max),
        }
        .surface_area()
    };
    let mut kids: Vec<usize> = vec![b + 1, bin[b].offset as usize];
    while kids.len() < 4 {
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
    let mut node = Node4 {
        min_x: [f32::INFINITY; 4],
        min_y: [f32::INFINITY; 4],
        min_z: [f32::INFINITY; 4],
        max_x: [f32::NEG_INFINITY; 4],
        max_y: [f32::NEG_INFINITY; 4],
        max_z: [f32::NEG_INFINITY; 4],
        child: [EMPTY; 4],
        count: [0; 4],
    };
    let mut inner = Vec::new();
    for (i, &k) in kids.iter().enumerate() {
        let n = &bin[k];
        node.min_x[i] = n.min[0];
        node.min_y[i] = n.min[1];
        node.min_z[i] = n.min[2];
        node.max_x[i] = n.max[0];
        node.max_y[i] = n.max[1];
        node.max_z[i] = n.max[2];
        if n.count > 0 {
            node.child[i] = n.offset;
            node.count[i] = n.count;
        } else {
            inner.push((i, k));
        }
    }
    out[at] = node;
    for (i, k) in inner {
        let idx = out.len();
        out.push(node);
        out[at].child[i] = idx as u32;
        collapse(bin, k, out, idx);
    }
}

/// Entry distances of the four children's boxes, +∞ where the ray misses. `exact_zero`
/// says the direction has a zero component, where 0·∞ = NaN must be handled.
#[inline(always)]
fn box4_entry(n: &Node4, o: [Vec4; 3], inv: [Vec4; 3], t_max: f32, exact_zero: bool) -> Vec4 {
    let inf = Vec4::splat(f32::INFINITY);
    let mut near = Vec4::ZERO;
    let mut far = Vec4::splat(t_max);
    let mins = [n.min_x, n.min_y, n.min_z];
    let maxs = [n.max_x, n.max_y, n.max_z];
    for a in 0..3 {
        let t0 = (Vec4::from_array(mins[a]) - o[a]) * inv[a];
        let t1 = (Vec4::from_array(maxs[a]) - o[a]) * inv[a];
        if exact_zero {
            // 0·∞ = NaN: the ray lies in the slab's boundary plane, inside the slab.
            let lo0 = Vec4::select(t0.is_nan_mask(), -inf, t0);
            let lo1 = Vec4::select(t1.is_nan_mask(), -inf, t1);
            let hi0 = Vec4::select(t0.is_nan_mask(), inf, t0);
            let hi1 = Vec4::select(t1.is_nan_mask(), inf, t1);
            near = near.max(lo0.min(lo1));
            far = far.min(hi0.max(hi1));
        } else {
            near = near.max(t0.min(t1));
            far = far.min(t0.max(t1));
        }
    }
    Vec4::select((far * BOX_EPS).cmpge(near), near, inf)
}

#[derive(Clone, Copy)]
struct PrimInfo {
    bounds: Bounds,
    centroid: Vec3,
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

struct Builder<'a> {
    info: &'a [PrimInfo],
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
    fn build(&self, refs: &mut [u32], depth: usize) -> Vec<Node> {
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
                let cost =
                    acc.surface_area() * cnt as f32 + right_area[i + 1] * right_count[i + 1] as f32;
                if cost < best.0 {
                    best = (cost, axis, i + 1);
                }
            }
        }
        if !best.0.is_finite() {
            return (n > MAX_LEAF).then_some(n / 2);
        }
        let area = bounds.surface_area().max(f32::MIN_POSITIVE);
        // Traversal step costs about as much as one triangle test.
        let split_cost = 1.0 + best.0 / area;
        if split_cost >= n as f32 && n <= MAX_LEAF {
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
        let mut refs: Vec<u32> = (0..n as u32).collect();
        let nodes = if n == 0 {
            Vec::new()
        } else {
            Builder { info: &info }.build(&mut refs, 0)
        };
        let mut wide = Vec::new();
        if let Some(root) = nodes.first() {
            // The root always becomes a wide node; a single-leaf tree is its only child.
            wide.push(Node4 {
                min_x: [f32::INFINITY; 4],
                min_y: [f32::INFINITY; 4],
                min_z: [f32::INFINITY; 4],
                max_x: [f32::NEG_INFINITY; 4],
                max_y: [f32::NEG_INFINITY; 4],
                max_z: [f32::NEG_INFINITY; 4],
                child: [EMPTY; 4],
                count: [0; 4],
            });
            if root.count > 0 {
                let w = &mut wide[0];
                (w.min_x[0], w.min_y[0], w.min_z[0]) = (root.min[0], root.min[1], root.min[2]);
                (w.max_x[0], w.max_y[0], w.max_z[0]) = (root.max[0], root.max[1], root.max[2]);
                w.child[0] = root.offset;
                w.count[0] = root.count;
            } else {
                collapse(&nodes, 0, &mut wide, 0);
            }
        }
        let tris = refs.par_iter().map(|&r| geometry.triangle(r)).collect();
        Bvh {
            wide,
            tris,
            prim_ids: refs,
            build_time: start.elapsed(),
        }
    }

    pub fn node_count(&self) -> usize {
        self.wide.len()
    }

    pub fn memory_bytes(&self) -> usize {
        self.wide.len() * std::mem::size_of::<Node4>()
            + self.tris.len() * 36
            + self.prim_ids.len() * 4
    }

    /// Walks the wide tree nearest child first; `any` stops at the first hit.
    #[inline(always)]
    fn traverse(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        if self.wide.is_empty() || t_max.is_nan() || t_max <= 0.0 {
            return None;
        }
        let inv_dir = ray.dir.recip();
        let exact_zero = ray.dir.cmpeq(Vec3::ZERO).any();
        let o = [
            Vec4::splat(ray.origin.x),
            Vec4::splat(ray.origin.y),
            Vec4::splat(ray.origin.z),
        ];
        let inv = [
            Vec4::splat(inv_dir.x),
            Vec4::splat(inv_dir.y),
            Vec4::splat(inv_dir.z),
        ];
        let shear = RayShear::new(ray.origin, ray.dir);
        // The traversal stack lives in thread-local storage: a fresh array per ray
        // would be zeroed on every query (a 2 KB memset, ~7% of a ray's time).
        TRAVERSAL_STACK.with(|cell| {
            let mut stack = cell.borrow_mut();
            if stack.len() < STACK_LEN {
                stack.resize(STACK_LEN, (0, 0, 0.0));
            }
            self.traverse_with(
                &mut stack[..STACK_LEN],
                &shear,
                o,
                inv,
                exact_zero,
                t_max,
                any,
            )
        })
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn traverse_with(
        &self,
        stack: &mut [(u32, u32, f32)],
        shear: &RayShear,
        o: [Vec4; 3],
        inv: [Vec4; 3],
        exact_zero: bool,
        t_max: f32,
        any: bool,
    ) -> Option<Hit> {
        let mut closest = t_max;
        let mut best: Option<(u32, f32, f32)> = None;
        // Entries: (child, count, entry distance); count 0 is a wide node.
        stack[0] = (0, 0, 0.0);
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (child, count, t_near) = stack[sp];
            if t_near > closest * BOX_EPS {
                continue;
            }
            if count > 0 {
                let first = child as usize;
                for i in first..first + count as usize {
                    let [a, b, c] = self.tris[i];
                    if let Some((t, u, v)) = triangle::intersect(shear, a, b, c, closest) {
                        closest = t;
                        best = Some((self.prim_ids[i], u, v));
                        if any {
                            return best.map(|(prim, u, v)| Hit { t, prim, u, v });
                        }
                    }
                }
                continue;
            }
            let node = &self.wide[child as usize];
            let near = box4_entry(node, o, inv, closest, exact_zero).to_array();
            // Push the entered children farthest first, so the nearest is popped next.
            let mut order = [(0usize, 0f32); 4];
            let mut k = 0;
            for (i, &t) in near.iter().enumerate() {
                if t != f32::INFINITY && node.child[i] != EMPTY {
                    let mut j = k;
                    while j > 0 && order[j - 1].1 < t {
                        order[j] = order[j - 1];
                        j -= 1;
                    }
                    order[j] = (i, t);
                    k += 1;
                }
            }
            for &(i, t) in &order[..k] {
                stack[sp] = (node.child[i], node.count[i], t);
                sp += 1;
            }
        }
        best.map(|(prim, u, v)| Hit {
            t: closest,
            prim,
            u,
            v,
        })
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
    let shear = RayShear::new(ray.origin, ray.dir);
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
            });
        }
    }
    best
}
