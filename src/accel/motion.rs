//! The built-in BVH for geometry that moves during the shutter: a binary tree per
//! time segment (between two consecutive time steps of `scene::motion::Motion`) over
//! the moving triangles, built over their boxes at the segment's middle, each node
//! keeping its boxes at the segment's two ends. A ray traverses the tree of its
//! sample's segment with each node's box interpolated to its time (linear bounds, as
//! Embree's motion-blur trees keep them): a vertex moving linearly stays inside the
//! interpolation of its boxes at the two ends, and so does every node's content, so
//! the boxes are as tight as the geometry is at that time rather than spanning the
//! whole motion. Each triangle is tested at the ray's time, with the watertight test
//! the still geometry uses. The still triangles keep their own wide tree (`bvh.rs`)
//! beside it, so a scene where one thing moves pays motion only for that thing.

use glam::Vec3;
use rayon::prelude::*;
use std::sync::Arc;

use super::bvh::{Builder, Bvh, Node, PrimInfo, MAX_DEPTH};
use super::instanced::enter_box;
use super::triangle::{self, RayShear};
use super::{Hit, HitFilter, Ray, RayQuery, NO_INSTANCE};
use crate::scene::motion::{self, Motion};
use crate::scene::{Bounds, Geometry};

/// One time segment's tree: the nodes (their own boxes, at the segment's middle, only
/// shaped it), each node's boxes at the segment's start and end, and the local
/// triangles its leaves list.
struct Segment {
    nodes: Vec<Node>,
    ends: Vec<[Bounds; 2]>,
    order: Vec<u32>,
}

pub struct MotionBvh {
    steps: usize,
    /// The moving triangles' scene ids, in local order.
    prims: Vec<u32>,
    /// `vertices[k * n + j]`: local triangle j at step k.
    vertices: Vec<[Vec3; 3]>,
    segments: Vec<Segment>,
    filter: Option<Arc<dyn HitFilter>>,
}

fn box_of(tri: &[Vec3; 3]) -> Bounds {
    let mut b = Bounds::EMPTY;
    tri.iter().for_each(|p| b.grow(*p));
    b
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
        let segments = (0..steps - 1)
            .into_par_iter()
            .map(|k| {
                let (start, end) = (&vertices[k * n..(k + 1) * n], &vertices[(k + 1) * n..]);
                let info: Vec<PrimInfo> = (0..n)
                    .map(|j| {
                        let b = box_of(&[0, 1, 2].map(|i| start[j][i].lerp(end[j][i], 0.5)));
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
                // Children follow their parents: fill the end boxes bottom up.
                let mut ends = vec![[Bounds::EMPTY; 2]; nodes.len()];
                for i in (0..nodes.len()).rev() {
                    let node = &nodes[i];
                    ends[i] = if node.count > 0 {
                        let range = node.offset as usize..(node.offset + node.count) as usize;
                        order[range].iter().fold([Bounds::EMPTY; 2], |acc, &j| {
                            let j = j as usize;
                            [
                                acc[0].union(&box_of(&start[j])),
                                acc[1].union(&box_of(&end[j])),
                            ]
                        })
                    } else {
                        let (l, r) = (&ends[i + 1], &ends[node.offset as usize]);
                        [l[0].union(&r[0]), l[1].union(&r[1])]
                    };
                }
                Segment { nodes, ends, order }
            })
            .collect();
        MotionBvh {
            steps,
            prims,
            vertices,
            segments,
            filter,
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.vertices.len() * 36
            + self.prims.len() * 4
            + self
                .segments
                .iter()
                .map(|s| s.nodes.len() * (std::mem::size_of::<Node>() + 48) + s.order.len() * 4)
                .sum::<usize>()
    }

    fn traverse(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        let (k, f) = motion::segment(self.steps, motion::sample_time());
        let Segment { nodes, ends, order } = &self.segments[k];
        if nodes.is_empty() || t_max.is_nan() {
            return None;
        }
        let n = self.prims.len();
        let inv = Vec3::from(ray.dir.recip());
        let shear = RayShear::new(ray.origin.into(), ray.dir.into());
        // Where the ray enters node `i`'s box at its time, widened by the rounding of
        // the interpolation.
        let enter = |i: u32, t_max: f32| {
            let [b0, b1] = &ends[i as usize];
            let (min, max) = (b0.min.lerp(b1.min, f), b0.max.lerp(b1.max, f));
            let pad = min.abs().max(max.abs()) * 4e-7;
            enter_box(
                (min - pad).to_array(),
                (max + pad).to_array(),
                ray,
                inv,
                t_max,
            )
        };
        let mut closest = t_max;
        let mut best = None;
        let mut stack = [(0u32, 0f32); 2 * MAX_DEPTH + 2];
        let mut sp = 0;
        if let Some(t) = enter(0, closest) {
            stack[0] = (0, t);
            sp = 1;
        }
        while sp > 0 {
            sp -= 1;
            let (at, t_near) = stack[sp];
            if t_near > closest {
                continue;
            }
            let node = &nodes[at as usize];
            if node.count == 0 {
                // The children the ray enters, the nearer on top so that its hits
                // cull the other.
                let (l, r) = (at + 1, node.offset);
                let (tl, tr) = (enter(l, closest), enter(r, closest));
                let far_first = match (tl, tr) {
                    (Some(a), Some(b)) if b < a => [(l, tl), (r, tr)],
                    _ => [(r, tr), (l, tl)],
                };
                for (c, t) in far_first {
                    if let Some(t) = t {
                        stack[sp] = (c, t);
                        sp += 1;
                    }
                }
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
