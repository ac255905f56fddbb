//! The one random walk of docs/algorithm.md §1: from a starting ray, hit a surface, record a
//! vertex, sample the BSDF, continue. Eye and light walks differ only in the transport
//! mode (which decides the adjoint corrections inside the BSDF).

use glam::Vec3A;

use super::dims;
use super::media::{is_volume, transmittance, transmittance_to_infinity, MediumStack};
use super::vertex::{direction, Vertex, VertexKind};
use super::{RayStats, RenderContext};
use crate::accel::Ray;
use crate::bsdf::TransportMode;
use crate::sampler::Sampler;
use crate::shading::{light_sample_point, place_bsdf_at, spawn_ray, surface_hit};

/// Bounces after which Russian roulette starts.
const ROULETTE_DEPTH: u32 = 3;

/// How a walk starts and how far it may go.
#[derive(Clone, Copy, Debug)]
pub struct WalkStart {
    /// The first ray, leaving the start vertex.
    pub ray: Ray,
    /// Solid-angle pdf of the ray's direction at the start vertex.
    pub pdf_dir: f32,
    /// Throughput carried by the first ray (1 for camera rays; Le·cos/pdfs for light
    /// rays).
    pub beta: Vec3A,
    pub mode: TransportMode,
    pub max_bounces: u32,
    /// Record every vertex's densities. Without (`pt`'s eye walk) the reverse ones
    /// (`pdf_rev`, read only by strategies with s ≥ 2) stay zero, and the forward one
    /// (`pdf_fwd`) is computed only at emitters: path tracing's weights (s ≤ 1, one
    /// step of the ratio walk) read it nowhere else. Each is a BSDF evaluation.
    pub reverse_pdfs: bool,
    /// The volumes the start vertex is inside (`StartMedia`).
    pub media: MediumStack,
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
        mut beta,
        mode,
        max_bounces,
        reverse_pdfs,
        mut media,
    } = start;
    let beta0 = beta.max_element();
    let mut bounces = 0u32;
    loop {
        let medium = media.top();
        let hit = ctx.accel.intersect(&ray, f32::INFINITY);
        if path.len() == 1 && mode == TransportMode::Radiance {
            stats.camera += 1;
        } else {
            stats.extension += 1;
        }
        let Some(hit) = hit else {
            if mode == TransportMode::Radiance {
                escape(ctx, &ray, beta, medium, pdf_dir, reverse_pdfs, path);
            }
            break;
        };
        let sh = surface_hit(ctx.scene, &hit);
        beta *= transmittance(ctx.scene, medium, hit.t * ray.dir.length());
        let wo = -ray.dir.normalize();
        // A volume's surface: arriving through its front, the volume is beyond it;
        // through its back, whatever encloses it.
        let beyond = if !is_volume(ctx.scene, sh.material) {
            medium
        } else if wo.dot(sh.ng) > 0.0 {
            sh.material
        } else {
            media.without(sh.material).top()
        };
        let n = path.len();
        path.push(Vertex {
            kind: VertexKind::Surface,
            p: sh.p,
            ng: sh.ng,
            ns: sh.ns,
            hit: Some(sh),
            bsdf: None,
            wo,
            to_prev: Vec3A::ZERO,
            beta,
            pdf_fwd: 0.0,
            pdf_rev: 0.0,
            delta: false,
            emitter: u32::MAX,
            medium,
            beyond,
            at_infinity: false,
        });
        // Built in its slot (`place_bsdf_at`), never aside and moved in.
        place_bsdf_at(ctx.scene, &ctx.uniform_bsdfs, &sh, &mut path[n].bsdf);
        // Densities from the stored points, not the sampled direction (which left an
        // offset origin): every strategy then computes a path's densities from the
        // same numbers, so its weights sum to one to float precision.
        let (pdf_fwd, rev) = if pdf_dir <= 0.0
            || (!reverse_pdfs && !ctx.scene.materials[sh.material as usize].is_emissive())
        {
            (0.0, None)
        } else {
            arrival_densities(ctx, &path[..n], &path[n], reverse_pdfs)
        };
        path[n].pdf_fwd = pdf_fwd;
        if reverse_pdfs {
            path[n].to_prev = Vertex::towards_prev(path, n);
        }
        if let Some(r) = rev {
            path[n - 2].pdf_rev = r;
        }
        if bounces >= max_bounces {
            break;
        }
        sampler.set_dimension(match mode {
            TransportMode::Radiance => dims::bounce(bounces),
            TransportMode::Importance => dims::light_bounce(bounces),
        });
        let u_lobe = sampler.next_1d();
        let u_dir = sampler.next_2d();
        let bsdf = path[n].bsdf.as_ref().expect("just built");
        let Some(s) = bsdf.sample(wo, u_lobe, u_dir, mode) else {
            break;
        };
        let cos = s.wi.dot(sh.ns).abs();
        beta *= s.f * (cos / s.pdf);
        if !beta.is_finite() || beta == Vec3A::ZERO {
            break;
        }
        let n = path.len();
        path[n - 1].delta = s.delta;
        // The previous vertex's reverse density waits for the next hit (above); after
        // a delta event both stay zero.
        path[n - 2].pdf_rev = 0.0;
        pdf_dir = if s.delta { 0.0 } else { s.pdf };
        if s.transmitted && is_volume(ctx.scene, sh.material) {
            // Through a volume's boundary: into it from the front, out from the back.
            if wo.dot(sh.ng) > 0.0 {
                media.enter(sh.material);
            } else {
                media.leave(sh.material);
            }
        }
        bounces += 1;
        if bounces >= ROULETTE_DEPTH {
            // The bounce's next dimension, drawn only where roulette plays (nothing
            // has drawn since `u_dir`).
            let u_rr = sampler.next_1d();
            let q = (beta.max_element() / beta0).min(1.0);
            if u_rr >= q {
                break;
            }
            beta /= q;
        }
        ray = spawn_ray(sh.p, sh.ng, s.wi, sh.scale);
    }
}

/// An eye walk's ray escaped: where the scene has an environment, the walk ends at a
/// vertex on it (s = 0 strategies read its radiance), its forward density the
/// solid-angle density of the direction.
fn escape(
    ctx: &RenderContext,
    ray: &Ray,
    beta: Vec3A,
    medium: u32,
    pdf_dir: f32,
    reverse_pdfs: bool,
    path: &mut Vec<Vertex>,
) {
    let Some(k) = ctx.lights.environment_emitter() else {
        return;
    };
    let Some(d) = direction(ray.dir) else { return };
    let beta = beta * transmittance_to_infinity(ctx.scene, medium);
    if beta == Vec3A::ZERO {
        return;
    }
    let n = path.len();
    let far = ctx.lights.disk.far_point(path[n - 1].p, d);
    let mut v = Vertex::at_environment(d, far, beta, k);
    v.medium = medium;
    v.beyond = medium;
    let (pdf_fwd, rev) = if pdf_dir <= 0.0 {
        (0.0, None)
    } else {
        arrival_densities(ctx, path, &v, reverse_pdfs)
    };
    v.pdf_fwd = pdf_fwd;
    if let Some(r) = rev {
        path[n - 2].pdf_rev = r;
    }
    if reverse_pdfs {
        v.to_prev = -d;
    }
    path.push(v);
}

/// The densities a walk's new vertex `v` settles, arriving after `path` (which ends
/// with the vertex it left): its own forward density, and with `reverse_pdfs`, when
/// it left a surface, the reverse density of the vertex before that one
/// (`path[len − 2]`), which needed `v` to exist. The caller stores them.
fn arrival_densities(
    ctx: &RenderContext,
    path: &[Vertex],
    v: &Vertex,
    reverse_pdfs: bool,
) -> (f32, Option<f32>) {
    let n = path.len();
    let prev = &path[n - 1];
    if n >= 2 && prev.kind == VertexKind::Surface {
        if reverse_pdfs {
            let (fwd, rev) = surface_pdfs(&path[n - 2], prev, v);
            (fwd, Some(rev))
        } else {
            // The same forward density, without evaluating the reverse one.
            (pdf_towards(ctx, Some(&path[n - 2]), prev, v), None)
        }
    } else {
        (pdf_towards(ctx, None, prev, v), None)
    }
}

/// Starts a light subpath (docs/algorithm.md §1, paper Eq. 1): an emitter chosen by power, a
/// point on it uniformly by area, a direction ∝ Le·cos (cosine-weighted; uniform for
/// point lights). Pushes the light vertex and walks on in importance mode.
/// `max_depth` bounds the scattering events of the full paths the light vertices can
/// end: at most `max_depth` surface vertices follow the light vertex.
pub fn light_walk(
    ctx: &RenderContext,
    sampler: &mut Sampler,
    max_depth: u32,
    path: &mut Vec<Vertex>,
    stats: &mut RayStats,
) {
    path.clear();
    sampler.set_dimension(dims::LIGHT_START);
    let u_sel = sampler.next_1d();
    let u_pos = sampler.next_2d();
    let u_dir = sampler.next_2d();
    let u_side = sampler.next_1d();
    let Some(ls) = ctx.lights.sample(ctx.scene, u_sel, u_pos) else {
        return;
    };
    let mut back = false;
    let mut origin_p = ls.p;
    let (dir, pdf_dir, le, cos) = if ls.infinite && !ls.delta_pos {
        // The environment: parallel rays along the sampled direction, from the disk.
        let travel = -ls.n;
        origin_p = ctx.lights.disk.origin(travel, u_dir);
        (travel, ctx.lights.disk.pdf(), ls.intensity, 1.0)
    } else if ls.delta_pos {
        let (d, pdf) = ctx.lights.sample_punctual_dir(ls.emitter, u_dir);
        (d, pdf, ctx.lights.punctual_intensity(ls.emitter, d), 1.0)
    } else {
        let local = crate::sampling::cosine_hemisphere(u_dir);
        let m = ctx.scene.material_of(ls.prim).double_sided;
        // Two-sided emitters emit from both faces: pick one with equal probability.
        let side = if m && u_side < 0.5 { -1.0 } else { 1.0 };
        back = side < 0.0;
        let n = ls.n * side;
        let frame = crate::sampling::Frame::from_normal(n);
        let d = frame.to_world(local);
        let le = ctx.lights.radiance(ctx.scene, &ls, d);
        (d, emission_pdf_dir(m, ls.n, d), le, local.z)
    };
    if le == Vec3A::ZERO || pdf_dir <= 0.0 {
        return;
    }
    let hit = (!ls.delta_pos && !ls.infinite)
        .then(|| light_sample_point(ctx.scene, ls.prim, ls.b.x, ls.b.y));
    let media = ctx.media.emitter(ctx.scene, ctx.lights, ls.emitter, back);
    let mut origin = Vertex::at_light_sample(&ls, hit, le);
    origin.p = origin_p;
    origin.medium = media.top();
    origin.beyond = origin.medium;
    path.push(origin);
    let start = WalkStart {
        ray: if ls.delta_pos || ls.infinite {
            Ray::new(origin_p, dir)
        } else {
            spawn_ray(ls.p, ls.n, dir, origin.offset_scale())
        },
        pdf_dir,
        beta: le * (cos / (ls.pdf_pos * pdf_dir)),
        mode: TransportMode::Importance,
        max_bounces: max_depth.saturating_sub(1),
        reverse_pdfs: true,
        media,
    };
    if max_depth > 0 {
        random_walk(ctx, sampler, start, path, stats);
    }
}

/// Solid-angle pdf with which `light_walk` emits direction `w` from an area emitter of
/// front normal `n`: cosine-weighted on the front (on both faces, each with probability
/// ½, for double-sided emitters).
pub fn emission_pdf_dir(double_sided: bool, n: Vec3A, w: Vec3A) -> f32 {
    let c = n.dot(w);
    if double_sided {
        0.5 * c.abs() * std::f32::consts::FRAC_1_PI
    } else {
        c.max(0.0) * std::f32::consts::FRAC_1_PI
    }
}

/// Both area densities at a surface vertex `cur` between `prev` and `next` in one BSDF
/// evaluation: of reaching `next` having come from `prev`, and of reaching `prev`
/// having come from `next`. The same numbers as two calls of [`pdf_towards`].
fn surface_pdfs(prev: &Vertex, cur: &Vertex, next: &Vertex) -> (f32, f32) {
    let (Some(wp), Some(wn)) = (cur.dir_to(prev), cur.dir_to(next)) else {
        return (0.0, 0.0);
    };
    let bsdf = cur.bsdf.as_ref().expect("surface vertex");
    let (fwd, rev) = bsdf.pdf_pair(wp, wn);
    (
        cur.solid_angle_to_area(fwd, next),
        cur.solid_angle_to_area(rev, prev),
    )
}

/// Area density at `next` of the walk at `cur` continuing towards it, having arrived
/// from `prev` (pbrt's Vertex::Pdf). Light vertices emit; the camera is handled by
/// the caller.
pub fn pdf_towards(ctx: &RenderContext, prev: Option<&Vertex>, cur: &Vertex, next: &Vertex) -> f32 {
    let Some(w) = cur.dir_to(next) else {
        return 0.0;
    };
    if cur.at_infinity {
        // Parallel rays from the start disk: its density projected onto `next`.
        let pdf_disk = ctx.lights.disk.pdf();
        return if next.is_on_surface() {
            pdf_disk * next.ng.dot(w).abs()
        } else {
            pdf_disk
        };
    }
    let pdf_dir = match cur.kind {
        VertexKind::Surface => {
            let Some(wp) = prev.and_then(|prev| cur.dir_to(prev)) else {
                return 0.0;
            };
            cur.bsdf.as_ref().expect("surface vertex").pdf(wp, w)
        }
        VertexKind::Light => light_pdf_dir(ctx, cur, w),
        VertexKind::Camera => ctx.camera.pdf_direction(cur.p, w),
    };
    cur.solid_angle_to_area(pdf_dir, next)
}

/// The emission direction pdf of a light vertex (area emitter or point light).
fn light_pdf_dir(ctx: &RenderContext, light: &Vertex, w: Vec3A) -> f32 {
    match light.hit {
        None => ctx.lights.punctual_pdf_dir(light.emitter, w),
        Some(h) => emission_pdf_dir(
            ctx.scene.materials[h.material as usize].double_sided,
            light.ng,
            w,
        ),
    }
}
