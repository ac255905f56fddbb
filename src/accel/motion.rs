//! The built-in BVH for geometry that moves during the shutter: a binary tree per
//! time segment (between two consecutive time steps of `scene::motion::Motion`) over
//! the moving triangles, each bounded by its boxes at the segment's two ends, which
//! hold it at every time between (its vertices move linearly there). A ray traverses
//! the tree of its sample's segment and tests each triangle at its time, with the
//! watertight test the still geometry uses. The still triangles keep their own wide
//! tree (`bvh.rs`) beside it, so a scene where one thing moves pays motion only for
//! that thing.

use glam::Vec3;
use rayon::prelude::*;
use std::sync::Arc;

use super::bvh::{Builder, Bvh, Node, PrimInfo, MAX_DEPTH};
use super::instanced::enter;
use super::triangle::{self, RayShear};
use super::{Hit, HitFilter, Ray, RayQuery, NO_INSTANCE};
use crate::scene::motion::{self, Motion};
use crate::scene::{Bounds, Geometry};

pub struct MotionBvh {
    steps: usize,
    /// The moving triangles' scene ids, in local order.
    prims: Vec<u32>,
    /// `vertices[k * n + j]`: local triangle j at step k.
    vertices: Vec<[Vec3; 3]>,
    /// Per segment: the tree and the local triangles its leaves list.
    trees: Vec<(Vec<Node>, Vec<u32>)>,
    filter: Option<Arc<dyn HitFilter>>,
}

impl MotionBvh {
    pub fn build(g: &Geometry, m: &Motion, filter: Option<Arc<dyn HitFilter>>) -> MotionBvh {
        let prims: Vec<u32> = (0..g.triangle_count() as u32)
            .filter(|&p| m.moving[p as usize])
            .collect();
        let n = prims.len();
        let steps = m.steps.len();
        let vertices: Vec<[Vec3; 3]> = (0..steps)
            .flat_map(|k| prims.iter().map(move |&p| m.triangle_at_step(g, p, k)))
            .collect();
        let trees = (0..steps - 1)
            .into_par_iter()
            .map(|k| {
                let info: Vec<PrimInfo> = (0..n)
                    .map(|j| {
                        let mut b = Bounds::EMPTY;
                        for p in vertices[k * n + j].iter().chain(&vertices[(k + 1) * n + j]) {
                            b.grow(*p);
                        }
                        PrimInfo {
                            bounds: b,
                            centroid: b.center(),
                        }
                    })
                    .collect();
                let mut order: Vec<u32> = (0..n as u32).collect();
                let nodes = if n == 0 {
                    Vec::new()
                } else {
                    Builder { info: &info }.build(&mut order, 0)
                };
                (nodes, order)
            })
            .collect();
        MotionBvh {
            steps,
            prims,
            vertices,
            trees,
            filter,
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.vertices.len() * 36
            + self.prims.len() * 4
            + self
                .trees
                .iter()
                .map(|(n, o)| n.len() * std::mem::size_of::<Node>() + o.len() * 4)
                .sum::<usize>()
    }

    fn traverse(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        let (k, f) = motion::segment(self.steps, motion::sample_time());
        let (nodes, order) = &self.trees[k];
        if nodes.is_empty() || t_max.is_nan() {
            return None;
        }
        let n = self.prims.len();
        let inv = Vec3::from(ray.dir.recip());
        let shear = RayShear::new(ray.origin.into(), ray.dir.into());
        let mut closest = t_max;
        let mut best = None;
        let mut stack = [0u32; 2 * MAX_DEPTH + 2];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let at = stack[sp];
            let node = &nodes[at as usize];
            if enter(node, ray, inv, closest).is_none() {
                continue;
            }
            if node.count == 0 {
                // The right child, then the left (which follows its parent) on top.
                stack[sp] = node.offset;
                stack[sp + 1] = at + 1;
                sp += 2;
                continue;
            }
            let range = node.offset as usize..(node.offset + node.count) as usize;
            for &j in &order[range] {
                let j = j as usize;
                let (a, b) = (&self.vertices[k * n + j], &self.vertices[(k + 1) * n + j]);
                let [p0, p1, p2] = [0, 1, 2].map(|i| a[i].lerp(b[i], f));
                let Some((t, u, v)) = triangle::intersect(&shear, p0, p1, p2, closest) else {
                    continue;
                };
                let hit = Hit {
                    t,
                    prim: self.prims[j],
                    u,
                    v,
                    inst: NO_INSTANCE,
                };
                if let Some(filter) = &self.filter {
                    if !filter.accepts(ray, &hit) {
                        continue;
                    }
                }
                if any {
                    return Some(hit);
                }
                closest = t;
                best = Some(hit);
            }
        }
        best
    }
}

impl RayQuery for MotionBvh {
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

/// The built-in backend for a scene with motion: the still triangles' wide tree and
/// the moving ones' trees, the nearer hit of the two.
pub struct StillAndMoving {
    still: Bvh,
    moving: MotionBvh,
    pub build_time: std::time::Duration,
}

impl StillAndMoving {
    pub fn build(g: &Geometry, m: &Motion, filter: Option<Arc<dyn HitFilter>>) -> StillAndMoving {
        let start = std::time::Instant::now();
        let still: Vec<u32> = (0..g.triangle_count() as u32)
            .filter(|&p| !m.moving[p as usize])
            .collect();
        StillAndMoving {
            still: Bvh::build_over(g, still).with_filter(filter.clone()),
            moving: MotionBvh::build(g, m, filter),
            build_time: start.elapsed(),
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.still.memory_bytes() + self.moving.memory_bytes()
    }
}

impl RayQuery for StillAndMoving {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let still = self.still.intersect(ray, t_max);
        let t = still.map_or(t_max, |h| h.t);
        self.moving.intersect(ray, t).or(still)
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.still.occluded(ray, t_max) || self.moving.occluded(ray, t_max)
    }
    fn backend_name(&self) -> &'static str {
        "bvh"
    }
}
