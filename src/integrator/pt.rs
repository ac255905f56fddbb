//! The `pt` strategies over an eye subpath: emitter hits (s = 0) and next-event
//! estimation (s = 1), combined by the chosen weighting.

use glam::{Vec2, Vec3};

use super::vertex::Vertex;
use super::walk::{random_walk, WalkStart};
use super::{dims, RayStats, RenderContext, Weights};
use crate::bsdf::TransportMode;
use crate::sampler::Sampler;
use crate::sampling::power_heuristic;
use crate::shading::{emission, shadow_ray, SHADOW_T_MAX};

/// Per-thread state reused across samples: no allocation per sample.
pub struct PtScratch {
    pub eye: Vec<Vertex>,
}

impl PtScratch {
    pub fn new() -> PtScratch {
        PtScratch {
            eye: Vec::with_capacity(64),
        }
    }
}

impl Default for PtScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// Radiance estimate for the camera ray through `raster`.
pub fn radiance(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    raster: Vec2,
    weights: Weights,
    max_bounces: u32,
    scratch: &mut PtScratch,
    stats: &mut RayStats,
) -> Vec3 {
    let cam = ctx.camera;
    let ray = cam.generate_ray(raster);
    let path = &mut scratch.eye;
    path.clear();
    path.push(Vertex::camera(ray.origin, cam.forward));
    let pdf_dir = cam.pdf_direction(ray.dir);
    let start = WalkStart {
        ray,
        pdf_dir,
        beta: Vec3::ONE,
        mode: TransportMode::Radiance,
        max_bounces,
    };
    random_walk(ctx, sampler, start, path, stats);

    let mut l = Vec3::ZERO;
    for k in 1..path.len() {
        let v = &path[k];
        let hit = v.hit.expect("surface vertex");
        // s = 0: the walk itself reached an emitter.
        let le = emission(ctx.scene, &hit, v.wo);
        if le != Vec3::ZERO {
            let prev = &path[k - 1];
            let nee_feasible = k >= 2 && !prev.delta;
            let w = if !nee_feasible {
                1.0
            } else {
                match weights {
                    Weights::Nee => 0.0,
                    Weights::Power => power_heuristic(v.pdf_fwd, ctx.lights.pdf_pos(hit.prim)),
                }
            };
            l += w * v.beta * le;
        }
        // s = 1: next-event estimation, where a connection can be made.
        if k <= max_bounces as usize {
            l += next_event(ctx, sampler, v, k as u32 - 1, weights, stats);
        }
    }
    l
}

fn next_event(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    v: &Vertex,
    bounce: u32,
    weights: Weights,
    stats: &mut RayStats,
) -> Vec3 {
    let bsdf = v.bsdf.expect("surface vertex");
    if bsdf.is_delta() || ctx.lights.is_empty() {
        return Vec3::ZERO;
    }
    sampler.set_dimension(dims::bounce(bounce) + dims::LIGHT_SELECT);
    let u_sel = sampler.next_1d();
    let u_pos = sampler.next_2d();
    let Some(ls) = ctx.lights.sample(ctx.scene, u_sel, u_pos) else {
        return Vec3::ZERO;
    };
    let d = ls.p - v.p;
    let d2 = d.length_squared();
    if d2 == 0.0 || !d2.is_finite() {
        return Vec3::ZERO;
    }
    let wi = d / d2.sqrt();
    let (le, cos_l) = if ls.delta_pos {
        (ls.intensity, 1.0)
    } else {
        (
            ctx.lights.radiance(ctx.scene, &ls, -wi),
            ls.n.dot(-wi).abs(),
        )
    };
    if le == Vec3::ZERO || cos_l == 0.0 {
        return Vec3::ZERO;
    }
    let f = bsdf.eval(v.wo, wi, TransportMode::Radiance);
    if f == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let g = wi.dot(v.ns).abs() * cos_l / d2;
    let contrib = v.beta * f * le * (g / ls.pdf_pos);
    let w = if ls.delta_pos {
        1.0
    } else {
        match weights {
            Weights::Nee => 1.0,
            Weights::Power => {
                let pdf_bsdf_area = bsdf.pdf(v.wo, wi) * cos_l / d2;
                power_heuristic(ls.pdf_pos, pdf_bsdf_area)
            }
        }
    };
    if w == 0.0 {
        return Vec3::ZERO;
    }
    stats.shadow += 1;
    let ray = shadow_ray(v.p, v.ng, ls.p, ls.n);
    if ctx.accel.occluded(&ray, SHADOW_T_MAX) {
        return Vec3::ZERO;
    }
    w * contrib
}
