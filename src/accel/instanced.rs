//! The built-in BVH's top level for instanced meshes: a binary tree over the
//! placements' world boxes, whose leaves take the ray into the placement's object
//! space and traverse its prototype's own BVH (`bvh.rs`), one per mesh however often
//! it is placed. The world's copied triangles keep their single-level tree beside it.
//! A ray's parameter is unchanged by the transform (its direction is transformed, not
//! renormalised), so hits from all the trees compare directly.

use glam::Vec3;
use std::sync::Arc;

use super::bvh::{Builder, Bvh, Node, PrimInfo, Query, BOX_EPS, MAX_DEPTH};
use super::{Hit, HitFilter, Ray, RayQuery, NO_INSTANCE};
use crate::scene::{Bounds, Geometry, InstancedGeometry, Placement};

pub struct TwoLevel {
    world: Bvh,
    prototypes: Vec<Bvh>,
    placements: Vec<Placement>,
    /// The top tree: leaves hold ranges of `order`, which lists placement ids.
    nodes: Vec<Node>,
    order: Vec<u32>,
    pub build_time: std::time::Duration,
}

impl TwoLevel {
    /// `filters[k]` is prototype k's hit filter (the alpha test), `world_filter` the
    /// world geometry's.
    pub fn build(
        world: &Geometry,
        world_filter: Option<Arc<dyn HitFilter>>,
        instanced: &InstancedGeometry,
        filters: Vec<Option<Arc<dyn HitFilter>>>,
    ) -> TwoLevel {
        let start = std::time::Instant::now();
        let world = Bvh::build(world).with_filter(world_filter);
        let prototypes: Vec<Bvh> = instanced
            .prototypes
            .iter()
            .zip(filters)
            .map(|(g, f)| Bvh::build(g).with_filter(f))
            .collect();
        let boxes: Vec<Bounds> = instanced.prototypes.iter().map(Geometry::bounds).collect();
        let info: Vec<PrimInfo> = instanced
            .placements
            .iter()
            .map(|p| {
                let b = pad(boxes[p.prototype as usize].transformed(&p.to_world));
                PrimInfo {
                    bounds: b,
                    centroid: b.center(),
                }
            })
            .collect();
        let mut order: Vec<u32> = (0..info.len() as u32)
            .filter(|&i| !info[i as usize].bounds.is_empty())
            .collect();
        let nodes = if order.is_empty() {
            Vec::new()
        } else {
            Builder { info: &info }.build(&mut order, 0)
        };
        TwoLevel {
            world,
            prototypes,
            placements: instanced.placements.clone(),
            nodes,
            order,
            build_time: start.elapsed(),
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.world.memory_bytes()
            + self.prototypes.iter().map(Bvh::memory_bytes).sum::<usize>()
            + self.nodes.len() * std::mem::size_of::<Node>()
            + self.order.len() * 4
            + self.placements.len() * std::mem::size_of::<Placement>()
    }

    fn traverse(&self, ray: &Ray, t_max: f32, any: bool) -> Option<Hit> {
        let world = Query {
            ray,
            inst: NO_INSTANCE,
        };
        let mut best = self.world.traverse_for(ray, world, t_max, any);
        if (any && best.is_some()) || self.nodes.is_empty() || t_max.is_nan() {
            return best;
        }
        let mut closest = best.map_or(t_max, |h| h.t);
        let inv = ray.dir.recip();
        let mut stack = [0u32; 2 * MAX_DEPTH + 2];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let node = &self.nodes[stack[sp] as usize];
            if enter(node, ray, inv.into(), closest).is_none() {
                continue;
            }
            if node.count == 0 {
                let (left, right) = (stack[sp] + 1, node.offset);
                // Nearer child on top, so its hits cull the other's box.
                let tl = enter(&self.nodes[left as usize], ray, inv.into(), closest);
                let tr = enter(&self.nodes[right as usize], ray, inv.into(), closest);
                let (first, second) = match (tl, tr) {
                    (Some(a), Some(b)) if b < a => (right, Some(left)),
                    (Some(_), Some(_)) => (left, Some(right)),
                    (Some(_), None) => (left, None),
                    (None, Some(_)) => (right, None),
                    (None, None) => continue,
                };
                if let Some(s) = second {
                    stack[sp] = s;
                    sp += 1;
                }
                stack[sp] = first;
                sp += 1;
                continue;
            }
            let range = node.offset as usize..(node.offset + node.count) as usize;
            for &id in &self.order[range] {
                let p = &self.placements[id as usize];
                let local = Ray::new(
                    p.to_object.transform_point3a(ray.origin),
                    p.to_object.transform_vector3a(ray.dir),
                );
                let proto = &self.prototypes[p.prototype as usize];
                let query = Query { ray, inst: id };
                if let Some(h) = proto.traverse_for(&local, query, closest, any) {
                    if any {
                        return Some(h);
                    }
                    closest = h.t;
                    best = Some(h);
                }
            }
        }
        best
    }
}

/// Widens a world box by a little more than the rounding of its transformed corners
/// and of the rays taken into object space, so no hit is culled at its edge.
fn pad(b: Bounds) -> Bounds {
    if b.is_empty() {
        return b;
    }
    let e = (b.max.abs().max(b.min.abs()) + b.extent()) * 4e-6 + Vec3::splat(f32::MIN_POSITIVE);
    Bounds {
        min: b.min - e,
        max: b.max + e,
    }
}

/// The distance at which the ray enters `node`'s box before `t_max`, if it does.
#[inline]
pub(super) fn enter(node: &Node, ray: &Ray, inv: Vec3, t_max: f32) -> Option<f32> {
    enter_box(node.min, node.max, ray, inv, t_max)
}

/// The distance at which the ray enters the box (min, max) before `t_max`, if it does.
/// An axis the ray is parallel to gives 0·∞ = NaN where it lies in a face plane: that
/// slab counts as entered, as the boundary is.
#[inline]
pub(super) fn enter_box(
    min: [f32; 3],
    max: [f32; 3],
    ray: &Ray,
    inv: Vec3,
    t_max: f32,
) -> Option<f32> {
    let (mut near, mut far) = (0.0f32, t_max);
    for a in 0..3 {
        let t0 = (min[a] - ray.origin[a]) * inv[a];
        let t1 = (max[a] - ray.origin[a]) * inv[a];
        if t0.is_nan() || t1.is_nan() {
            continue;
        }
        near = near.max(t0.min(t1));
        far = far.min(t0.max(t1));
    }
    (near <= far * BOX_EPS).then_some(near)
}

impl RayQuery for TwoLevel {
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
