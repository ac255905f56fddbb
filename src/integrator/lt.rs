//! The `lt` strategy (t = 1): every vertex of a light subpath is joined to the pinhole
//! camera and splatted onto the pixel it projects to. One light path is traced per
//! pixel sample, so with the camera's importance normalised per image (see
//! `Camera::importance`) the splat sums divide by (spp × pixel count).

use glam::Vec3;

use super::vertex::{Vertex, VertexKind};
use super::walk::light_walk;
use super::{RayStats, RenderContext};
use crate::bsdf::TransportMode;
use crate::sampler::Sampler;
use crate::shading::{emission, shadow_ray, SHADOW_T_MAX};

/// A contribution to a pixel other than the one whose sample produced it.
#[derive(Clone, Copy, Debug)]
pub struct Splat {
    pub pixel: u32,
    pub value: Vec3,
}

pub struct LtScratch {
    pub light: Vec<Vertex>,
}

impl LtScratch {
    pub fn new() -> LtScratch {
        LtScratch {
            light: Vec::with_capacity(64),
        }
    }
}

impl Default for LtScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// Traces one light subpath and appends its camera connections to `splats`.
/// Returns the number of samples rejected as NaN or infinite.
pub fn trace(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    max_bounces: u32,
    scratch: &mut LtScratch,
    splats: &mut Vec<Splat>,
    stats: &mut RayStats,
) -> u64 {
    let cam = ctx.camera;
    if !cam.is_pinhole() || ctx.lights.is_empty() {
        return 0;
    }
    light_walk(ctx, sampler, max_bounces, &mut scratch.light, stats);
    let mut rejected = 0;
    for v in &scratch.light {
        let to_cam = cam.origin - v.p;
        let d2 = to_cam.length_squared();
        if d2 == 0.0 || !d2.is_finite() {
            continue;
        }
        let w = to_cam / d2.sqrt();
        let Some(raster) = cam.raster_of(v.p) else {
            continue;
        };
        let we = cam.importance(-w);
        let cos_cam = (-w).dot(cam.forward);
        if we == 0.0 || cos_cam <= 0.0 {
            continue;
        }
        // The scattering (or emission) at the light vertex towards the camera.
        let throughput = match v.kind {
            VertexKind::Light => {
                if v.delta {
                    continue; // a point light is never seen by a pinhole
                }
                // The vertex's beta holds Le along the walk's direction; the camera
                // needs Le towards itself.
                let hit = v.hit.expect("area light vertex");
                emission(ctx.scene, &hit, w) / v.pdf_fwd * w.dot(v.ng).abs()
            }
            VertexKind::Surface => {
                let bsdf = v.bsdf.expect("surface vertex");
                if bsdf.is_delta() {
                    continue;
                }
                let f = bsdf.eval(v.wo, w, TransportMode::Importance);
                v.beta * f * w.dot(v.ns).abs()
            }
            VertexKind::Camera => continue,
        };
        if throughput == Vec3::ZERO {
            continue;
        }
        let value = throughput * (we * cos_cam / d2);
        if !value.is_finite() {
            rejected += 1;
            continue;
        }
        stats.shadow += 1;
        let ray = shadow_ray(v.p, v.ng, cam.origin, Vec3::ZERO);
        if ctx.accel.occluded(&ray, SHADOW_T_MAX) {
            continue;
        }
        let pixel = raster.y as u32 * cam.width + raster.x as u32;
        splats.push(Splat { pixel, value });
    }
    rejected
}
