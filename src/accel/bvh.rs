//! The built-in BVH: binned SAH build (parallel for large inputs), depth-first flattened
//! 32-byte nodes, triangles copied into leaf order, watertight triangle test.
//!
//! Instances are flattened into world space before the build rather than kept as a
//! two-level structure: a single-level tree over world triangles needs no per-instance
//! ray transform and no overlapping instance boxes, which is faster per ray, and the
//! memory it costs (one copy of each instanced mesh) is small for the scenes a path
//! tracer is given; `halfway info` reports it.

use glam::{Vec3, Vec3A};
use rayon::prelude::*;

use super::triangle::{self, RayShear};
use super::{Hit, Ray, RayQuery};
use crate::scene::{Bounds, Geometry};

const BINS: usize = 16;
const MAX_LEAF: usize = 4;
const MAX_DEPTH: usize = 60;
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
    nodes: Vec<Node>,
    /// Triangle vertices in leaf order.
    tris: Vec<[Vec3; 3]>,
    /// Leaf order → scene triangle id.
    prim_ids: Vec<u32>,
    pub build_time: std::time::Duration,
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

#[inline(always)]
fn box_entry(node: &Node, origin: Vec3A, inv_dir: Vec3A, t_max: f32) -> Option<f32> {
    // Both corners as full 16-byte loads; the fourth lanes (offset, count) are ignored.
    let lo = glam::Vec4::from_array([
        node.min[0],
        node.min[1],
        node.min[2],
        f32::from_bits(node.offset),
    ]);
    let hi = glam::Vec4::from_array([
        node.max[0],
        node.max[1],
        node.max[2],
        f32::from_bits(node.count),
    ]);
    let t0 = (Vec3A::from_vec4(lo) - origin) * inv_dir;
    let t1 = (Vec3A::from_vec4(hi) - origin) * inv_dir;
    // 0·∞ = NaN: the ray lies in a slab's boundary plane, parallel to it, so it is
    // inside that slab for every t; make the slab's interval unbounded.
    let inf = Vec3A::splat(f32::INFINITY);
    let lo0 = Vec3A::select(t0.is_nan_mask(), -inf, t0);
    let lo1 = Vec3A::select(t1.is_nan_mask(), -inf, t1);
    let hi0 = Vec3A::select(t0.is_nan_mask(), inf, t0);
    let hi1 = Vec3A::select(t1.is_nan_mask(), inf, t1);
    let near = lo0.min(lo1).max_element().max(0.0);
    let far = hi0.max(hi1).min_element().min(t_max) * BOX_EPS;
    (near <= far).then_some(near)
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
        let tris = refs.par_iter().map(|&r| geometry.triangle(r)).collect();
        Bvh {
            nodes,
            tris,
            prim_ids: refs,
            build_time: start.elapsed(),
        }
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>()
            + self.tris.len() * 36
            + self.prim_ids.len() * 4
    }

    /// Walks the tree; `on_leaf_hit` returns true to stop (any-hit).
    #[inline(always)]
    fn traverse(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        if self.nodes.is_empty() || t_max.is_nan() || t_max <= 0.0 {
            return None;
        }
        let inv_dir = Vec3A::from(ray.dir).recip();
        let origin = Vec3A::from(ray.origin);
        let shear = RayShear::new(ray.origin, ray.dir);
        let mut closest = t_max;
        let mut best: Option<(u32, f32, f32)> = None;
        box_entry(&self.nodes[0], origin, inv_dir, closest)?;
        let mut stack = [0u32; MAX_DEPTH + 4];
        let mut sp = 0usize;
        let mut idx = 0usize;
        loop {
            let node = &self.nodes[idx];
            if node.count > 0 {
                let first = node.offset as usize;
                for i in first..first + node.count as usize {
                    let [a, b, c] = self.tris[i];
                    if let Some((t, u, v)) = triangle::intersect(&shear, a, b, c, closest) {
                        closest = t;
                        best = Some((i as u32, u, v));
                        if any {
                            return best.map(|(i, u, v)| Hit {
                                t,
                                prim: self.prim_ids[i as usize],
                                u,
                                v,
                            });
                        }
                    }
                }
            } else {
                let (l, r) = (idx + 1, node.offset as usize);
                let hl = box_entry(&self.nodes[l], origin, inv_dir, closest);
                let hr = box_entry(&self.nodes[r], origin, inv_dir, closest);
                match (hl, hr) {
                    (Some(tl), Some(tr)) => {
                        let (near, far) = if tl <= tr { (l, r) } else { (r, l) };
                        stack[sp] = far as u32;
                        sp += 1;
                        idx = near;
                        continue;
                    }
                    (Some(_), None) => {
                        idx = l;
                        continue;
                    }
                    (None, Some(_)) => {
                        idx = r;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            idx = stack[sp] as usize;
        }
        best.map(|(i, u, v)| Hit {
            t: closest,
            prim: self.prim_ids[i as usize],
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
