//! Bidirectional path tracing: an eye subpath and a light subpath from the one random
//! walk, every strategy (s, t) joining them (ALGORITHM.md §2), each weighted by `mis`.
//! `pt` and `lt` are the same code with fewer strategies; strategies the weighting
//! gives zero are skipped before their shadow ray is traced.

use glam::{Vec2, Vec3};

use super::mis::{self, PathEnds, PathVertex};
use super::vertex::{Vertex, VertexKind};
use super::walk::{emission_pdf_dir, light_walk, random_walk, WalkStart};
use super::{dims, IntegratorKind, RayStats, RenderContext, Weights};
use crate::bsdf::TransportMode;
use crate::sampler::Sampler;
use crate::shading::{emission, shadow_ray, SHADOW_T_MAX};

/// A contribution to a pixel other than the one whose sample produced it (t = 1).
#[derive(Clone, Copy, Debug)]
pub struct Splat {
    pub pixel: u32,
    pub value: Vec3,
}

/// Per-thread walks and the path record the weights are computed on: no allocation per
/// sample once they have grown.
#[derive(Default)]
pub struct BdptScratch {
    pub eye: Vec<Vertex>,
    pub light: Vec<Vertex>,
    path: Vec<PathVertex>,
}

/// Which strategies run and how they are weighted.
#[derive(Clone, Copy, Debug)]
pub struct Strategies {
    pub integrator: IntegratorKind,
    pub weights: Weights,
    /// Maximum scattering events per path.
    pub max_depth: u32,
}

/// Area density at `next` of the walk at `cur` continuing towards it, having arrived
/// from `prev` (pbrt's Vertex::Pdf). Light vertices emit; the camera is handled by
/// the caller.
fn pdf_towards(ctx: &RenderContext, prev: Option<&Vertex>, cur: &Vertex, next: &Vertex) -> f32 {
    let d = next.p - cur.p;
    let d2 = d.length_squared();
    if d2 == 0.0 {
        return 0.0;
    }
    let w = d / d2.sqrt();
    let pdf_dir = match cur.kind {
        VertexKind::Surface => {
            let Some(prev) = prev else { return 0.0 };
            let wo = (prev.p - cur.p).normalize_or_zero();
            cur.bsdf.expect("surface vertex").pdf(wo, w)
        }
        VertexKind::Light => light_pdf_dir(ctx, cur, w),
        VertexKind::Camera => ctx.camera.pdf_direction(w),
    };
    cur.solid_angle_to_area(pdf_dir, next.p, next.ng, next.is_on_surface())
}

/// The emission direction pdf of a light vertex (area emitter or point light).
fn light_pdf_dir(ctx: &RenderContext, light: &Vertex, w: Vec3) -> f32 {
    match light.hit {
        None => crate::sampling::UNIFORM_SPHERE_PDF,
        Some(h) => emission_pdf_dir(
            ctx.scene.materials[h.material as usize].double_sided,
            light.ng,
            w,
        ),
    }
}

/// The full path of strategy (s, t) as weights need it. `light_end` replaces
/// light[s−1] for s = 1 (a freshly sampled light point); the four densities that the
/// join changes are computed here.
fn build_path(
    ctx: &RenderContext,
    eye: &[Vertex],
    light: &[Vertex],
    s: usize,
    t: usize,
    out: &mut Vec<PathVertex>,
) -> PathEnds {
    out.clear();
    let spec = |v: &Vertex| v.bsdf.map(|b| b.specularity()).unwrap_or(0.0);
    for v in &eye[..t] {
        out.push(PathVertex {
            pdf_cam: v.pdf_fwd,
            pdf_light: v.pdf_rev,
            delta: v.delta,
            specularity: spec(v),
        });
    }
    for v in light[..s].iter().rev() {
        out.push(PathVertex {
            pdf_cam: v.pdf_rev,
            pdf_light: v.pdf_fwd,
            delta: v.delta,
            specularity: spec(v),
        });
    }
    out[0].pdf_cam = 1.0;
    let n = s + t;
    // The join itself is never a delta event; nor is the light origin (its delta
    // position is reported through `PathEnds`).
    out[t - 1].delta = false;
    out[n - 1].delta = false;
    if s > 0 {
        out[t].delta = false;
    }
    let delta_light;
    if s == 0 {
        // The eye walk hit an emitter at z_{t−1}: the light walk would have started
        // there by `pdf_pos` and emitted towards z_{t−2}.
        let end = &eye[t - 1];
        let hit = end.hit.expect("surface vertex");
        out[t - 1].pdf_light = ctx.lights.pdf_pos(hit.prim);
        if t >= 2 {
            let prev = &eye[t - 2];
            let light_vertex = Vertex::light(Some(hit), end.p, end.ng, Vec3::ZERO, 0.0, false);
            out[t - 2].pdf_light = pdf_towards(ctx, None, &light_vertex, prev);
        }
        delta_light = false;
    } else {
        let le = &light[s - 1];
        delta_light = light[0].kind == VertexKind::Light && light[0].hit.is_none();
        if t >= 1 {
            let ee = &eye[t - 1];
            let le_prev = if s >= 2 { Some(&light[s - 2]) } else { None };
            let ee_prev = if t >= 2 { Some(&eye[t - 2]) } else { None };
            // Density of the light walk reaching the eye end, and of the eye walk
            // reaching the light end, through the join.
            out[t - 1].pdf_light = pdf_towards(ctx, le_prev, le, ee);
            out[t].pdf_cam = if t == 1 {
                // The camera "emits" towards the light end.
                pdf_towards(ctx, None, ee, le)
            } else {
                pdf_towards(ctx, ee_prev, ee, le)
            };
            if let Some(ep) = ee_prev {
                out[t - 2].pdf_light = pdf_towards(ctx, Some(le), ee, ep);
            }
            if let Some(lp) = le_prev {
                out[t + 1].pdf_cam = pdf_towards(ctx, Some(ee), le, lp);
            }
        }
    }
    PathEnds {
        delta_light,
        pinhole: ctx.camera.is_pinhole(),
    }
}

/// One pixel sample: the radiance for the sample's own pixel, plus splats (t = 1) for
/// whichever pixels the light subpath's vertices project to.
#[allow(clippy::too_many_arguments)]
pub fn sample(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    raster: Vec2,
    strategies: Strategies,
    scratch: &mut BdptScratch,
    splats: &mut Vec<Splat>,
    stats: &mut RayStats,
) -> Vec3 {
    let Strategies {
        integrator,
        max_depth,
        ..
    } = strategies;
    let cam = ctx.camera;
    let BdptScratch { eye, light, path } = scratch;
    eye.clear();
    light.clear();
    // The eye walk, unless only light tracing exists.
    if integrator != IntegratorKind::Lt {
        let ray = cam.generate_ray(raster);
        eye.push(Vertex::camera(ray.origin, cam.forward));
        let start = WalkStart {
            ray,
            pdf_dir: cam.pdf_direction(ray.dir),
            beta: Vec3::ONE,
            mode: TransportMode::Radiance,
            max_bounces: max_depth,
        };
        random_walk(ctx, sampler, start, eye, stats);
    } else {
        eye.push(Vertex::camera(cam.origin, cam.forward));
    }
    // The light walk, unless only s ≤ 1 exists (next-event estimation samples its own
    // light points).
    if integrator != IntegratorKind::Pt && !ctx.lights.is_empty() {
        light_walk(ctx, sampler, max_depth, light, stats);
    }

    let mut l = Vec3::ZERO;
    for t in 1..=eye.len() {
        for s in 0..=light.len().max(1) {
            let n = s + t;
            if n < 2 || n - 2 > max_depth as usize || !mis::exists(integrator, s, t) {
                continue;
            }
            if s == 0 {
                if t >= 2 {
                    l += emitter_hit(ctx, eye, t, strategies, path);
                }
            } else if s == 1 && t >= 2 {
                l += next_event(ctx, sampler, eye, t, strategies, path, stats);
            } else if t == 1 {
                if s <= light.len() {
                    camera_join(ctx, eye, light, s, strategies, path, splats, stats);
                }
            } else if s <= light.len() {
                l += join(ctx, eye, light, s, t, strategies, path, stats);
            }
        }
    }
    l
}

/// s = 0: the eye walk reached an emitter at z_{t−1}.
fn emitter_hit(
    ctx: &RenderContext,
    eye: &[Vertex],
    t: usize,
    st: Strategies,
    path: &mut Vec<PathVertex>,
) -> Vec3 {
    let v = &eye[t - 1];
    let Some(hit) = v.hit else { return Vec3::ZERO };
    let le = emission(ctx.scene, &hit, v.wo);
    if le == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let ends = build_path(ctx, eye, &[], 0, t, path);
    let w = mis::weight(path, ends, 0, t, st.weights, st.integrator);
    w * v.beta * le
}

/// s = 1: a fresh point on an emitter joined to z_{t−1} (next-event estimation).
fn next_event(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    eye: &[Vertex],
    t: usize,
    st: Strategies,
    path: &mut Vec<PathVertex>,
    stats: &mut RayStats,
) -> Vec3 {
    let v = &eye[t - 1];
    let Some(bsdf) = v.bsdf else {
        return Vec3::ZERO;
    };
    if bsdf.is_delta() || ctx.lights.is_empty() {
        return Vec3::ZERO;
    }
    sampler.set_dimension(dims::bounce(t as u32 - 2) + dims::LIGHT_SELECT);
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
    let (le, cos_l, hit) = if ls.delta_pos {
        (ls.intensity, 1.0, None)
    } else {
        let hit = crate::shading::surface_point(ctx.scene, ls.prim, ls.b.x, ls.b.y);
        (
            emission(ctx.scene, &hit, -wi),
            ls.n.dot(-wi).abs(),
            Some(hit),
        )
    };
    if le == Vec3::ZERO || cos_l == 0.0 {
        return Vec3::ZERO;
    }
    let f = bsdf.eval(v.wo, wi, TransportMode::Radiance);
    if f == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let mut light_vertex =
        Vertex::light(hit, ls.p, ls.n, le / ls.pdf_pos, ls.pdf_pos, ls.delta_pos);
    light_vertex.pdf_rev = 0.0;
    let ends = build_path(ctx, eye, std::slice::from_ref(&light_vertex), 1, t, path);
    let w = mis::weight(path, ends, 1, t, st.weights, st.integrator);
    if w == 0.0 {
        return Vec3::ZERO;
    }
    stats.shadow += 1;
    if ctx
        .accel
        .occluded(&shadow_ray(v.p, v.ng, ls.p, ls.n), SHADOW_T_MAX)
    {
        return Vec3::ZERO;
    }
    let g = wi.dot(v.ns).abs() * cos_l / d2;
    w * v.beta * f * le * (g / ls.pdf_pos)
}

/// s ≥ 2, t ≥ 2: light vertex x_{s−1} joined to eye vertex z_{t−1}.
#[allow(clippy::too_many_arguments)]
fn join(
    ctx: &RenderContext,
    eye: &[Vertex],
    light: &[Vertex],
    s: usize,
    t: usize,
    st: Strategies,
    path: &mut Vec<PathVertex>,
    stats: &mut RayStats,
) -> Vec3 {
    let (le, ee) = (&light[s - 1], &eye[t - 1]);
    let (Some(bl), Some(be)) = (le.bsdf, ee.bsdf) else {
        return Vec3::ZERO;
    };
    if bl.is_delta() || be.is_delta() {
        return Vec3::ZERO;
    }
    let d = le.p - ee.p;
    let d2 = d.length_squared();
    if d2 == 0.0 || !d2.is_finite() {
        return Vec3::ZERO;
    }
    let w_el = d / d2.sqrt();
    let fe = be.eval(ee.wo, w_el, TransportMode::Radiance);
    let fl = bl.eval(le.wo, -w_el, TransportMode::Importance);
    if fe == Vec3::ZERO || fl == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let g = w_el.dot(ee.ns).abs() * w_el.dot(le.ns).abs() / d2;
    let c = ee.beta * fe * fl * le.beta * g;
    if c == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let ends = build_path(ctx, eye, light, s, t, path);
    let w = mis::weight(path, ends, s, t, st.weights, st.integrator);
    if w == 0.0 {
        return Vec3::ZERO;
    }
    stats.shadow += 1;
    if ctx
        .accel
        .occluded(&shadow_ray(ee.p, ee.ng, le.p, le.ng), SHADOW_T_MAX)
    {
        return Vec3::ZERO;
    }
    w * c
}

/// t = 1: light vertex x_{s−1} joined to the camera and splatted where it projects.
#[allow(clippy::too_many_arguments)]
fn camera_join(
    ctx: &RenderContext,
    eye: &[Vertex],
    light: &[Vertex],
    s: usize,
    st: Strategies,
    path: &mut Vec<PathVertex>,
    splats: &mut Vec<Splat>,
    stats: &mut RayStats,
) {
    let cam = ctx.camera;
    if !cam.is_pinhole() {
        return;
    }
    let v = &light[s - 1];
    let to_cam = cam.origin - v.p;
    let d2 = to_cam.length_squared();
    if d2 == 0.0 || !d2.is_finite() {
        return;
    }
    let w = to_cam / d2.sqrt();
    let Some(raster) = cam.raster_of(v.p) else {
        return;
    };
    let we = cam.importance(-w);
    let cos_cam = (-w).dot(cam.forward);
    if we == 0.0 || cos_cam <= 0.0 {
        return;
    }
    let throughput = match v.kind {
        VertexKind::Light => {
            let Some(hit) = v.hit else { return }; // a pinhole never sees a point light
            emission(ctx.scene, &hit, w) / v.pdf_fwd * w.dot(v.ng).abs()
        }
        VertexKind::Surface => {
            let bsdf = v.bsdf.expect("surface vertex");
            if bsdf.is_delta() {
                return;
            }
            v.beta * bsdf.eval(v.wo, w, TransportMode::Importance) * w.dot(v.ns).abs()
        }
        VertexKind::Camera => return,
    };
    if throughput == Vec3::ZERO {
        return;
    }
    let ends = build_path(ctx, &eye[..1], light, s, 1, path);
    let weight = mis::weight(path, ends, s, 1, st.weights, st.integrator);
    let value = throughput * (weight * we * cos_cam / d2);
    if weight == 0.0 || !value.is_finite() {
        return;
    }
    stats.shadow += 1;
    if ctx
        .accel
        .occluded(&shadow_ray(v.p, v.ng, cam.origin, Vec3::ZERO), SHADOW_T_MAX)
    {
        return;
    }
    let pixel = raster.y as u32 * cam.width + raster.x as u32;
    splats.push(Splat { pixel, value });
}
