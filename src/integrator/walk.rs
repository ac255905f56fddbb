//! The one random walk of ALGORITHM.md §1: from a starting ray, hit a surface, record a
//! vertex, sample the BSDF, continue. Eye and light walks differ only in the transport
//! mode (which decides the adjoint corrections inside the BSDF).

use glam::Vec3;

use super::dims;
use super::vertex::{Vertex, VertexKind};
use super::{RayStats, RenderContext};
use crate::accel::Ray;
use crate::bsdf::TransportMode;
use crate::sampler::Sampler;
use crate::shading::{bsdf_at, spawn_ray, surface_hit};

/// Bounces after which Russian roulette starts.
const ROULETTE_DEPTH: u32 = 3;

/// How a walk starts and how far it may go.
#[derive(Clone, Copy, Debug)]
pub struct WalkStart {
    /// The first ray, leaving the start vertex.
    pub ray: Ray,
    /// Solid-angle pdf of the ray's direction at the start vertex.
    pub pdf_dir: f32,
    pub mode: TransportMode,
    pub max_bounces: u32,
}

/// Extends `path` (which holds the start vertex) by surface vertices. At most `max_bounces`
/// scattering events are sampled, so the path ends with at most `max_bounces + 1`
/// surface vertices. Roulette is throughput-based and divides it out, so the
/// estimator stays unbiased.
pub fn random_walk(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    start: WalkStart,
    path: &mut Vec<Vertex>,
    stats: &mut RayStats,
) {
    let WalkStart {
        mut ray,
        mut pdf_dir,
        mode,
        max_bounces,
    } = start;
    let beta0 = path.last().expect("start vertex").beta.max_element();
    let mut beta = path.last().expect("start vertex").beta;
    let mut bounces = 0u32;
    loop {
        let hit = ctx.accel.intersect(&ray, f32::INFINITY);
        if path.len() == 1 && mode == TransportMode::Radiance {
            stats.camera += 1;
        } else {
            stats.extension += 1;
        }
        let Some(hit) = hit else { break };
        let sh = surface_hit(ctx.scene, &hit);
        let bsdf = bsdf_at(ctx.scene, &sh);
        let prev = path.last().expect("start vertex");
        let (prev_p, prev_ng, prev_on_surface) = (prev.p, prev.ng, prev.is_on_surface());
        let mut v = Vertex {
            kind: VertexKind::Surface,
            p: sh.p,
            ng: sh.ng,
            ns: sh.ns,
            hit: Some(sh),
            bsdf: Some(bsdf),
            wo: -ray.dir.normalize(),
            beta,
            pdf_fwd: 0.0,
            pdf_rev: 0.0,
            delta: false,
        };
        v.pdf_fwd = prev.solid_angle_to_area(pdf_dir, v.p, v.ng, true);
        let wo = v.wo;
        path.push(v);
        if bounces >= max_bounces {
            break;
        }
        sampler.set_dimension(dims::bounce(bounces));
        let u_lobe = sampler.next_1d();
        let u_dir = sampler.next_2d();
        let u_rr = sampler.next_1d();
        let Some(s) = bsdf.sample(wo, u_lobe, u_dir, mode) else {
            break;
        };
        let cos = s.wi.dot(sh.ns).abs();
        beta *= s.f * (cos / s.pdf);
        if !beta.is_finite() || beta == Vec3::ZERO {
            break;
        }
        let n = path.len();
        let (pdf_fwd, pdf_rev) = if s.delta {
            (0.0, 0.0)
        } else {
            (s.pdf, s.pdf_rev)
        };
        path[n - 1].delta = s.delta;
        // The reverse pdf belongs to the previous vertex, as sampled from this one.
        let rev = path[n - 1].solid_angle_to_area(pdf_rev, prev_p, prev_ng, prev_on_surface);
        path[n - 2].pdf_rev = rev;
        pdf_dir = pdf_fwd;
        bounces += 1;
        if bounces >= ROULETTE_DEPTH {
            let q = (beta.max_element() / beta0).min(1.0);
            if u_rr >= q {
                break;
            }
            beta /= q;
        }
        ray = spawn_ray(sh.p, sh.ng, s.wi);
    }
}
