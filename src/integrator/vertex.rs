//! The vertex record of a subpath: where it is, what scatters there, the throughput
//! that reached it, and the forward and reverse pdfs in area measure (pbrt-v4's layout),
//! so that strategy weights are arithmetic over stored numbers.

use glam::Vec3A;

use crate::bsdf::Bsdf;
use crate::lights::LightSample;
use crate::shading::{RayEnd, SurfaceHit};

use super::media::NO_MEDIUM;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VertexKind {
    Camera,
    Light,
    Surface,
}

#[derive(Clone, Copy, Debug)]
pub struct Vertex {
    pub kind: VertexKind,
    pub p: Vec3A,
    pub ng: Vec3A,
    pub ns: Vec3A,
    /// Surface vertices only.
    pub hit: Option<SurfaceHit>,
    pub bsdf: Option<Bsdf>,
    /// Unit direction towards the previous vertex: the direction of the ray that
    /// arrived (which left an offset origin).
    pub wo: Vec3A,
    /// Surface vertices of walks that record every density (`WalkStart::reverse_pdfs`),
    /// else zero: `towards_prev`, kept for the joins, which read it once per strategy.
    pub to_prev: Vec3A,
    /// Throughput of the subpath up to this vertex, its own BSDF excluded.
    pub beta: Vec3A,
    /// Area pdf of this vertex, sampled from the previous one.
    pub pdf_fwd: f32,
    /// Area pdf of the previous vertex, sampled from this one.
    pub pdf_rev: f32,
    /// The direction leaving this vertex was sampled from a delta lobe.
    pub delta: bool,
    /// Light vertices of punctual lights: the emitter (`Lights::emitters` index).
    pub emitter: u32,
    /// The absorbing volume (its material's index) that the segment arriving here ran
    /// through, on the side of `wo`; [`NO_MEDIUM`] outside every volume.
    pub medium: u32,
    /// Surface vertices: the volume on the other side of the surface (the one a
    /// transmission here runs into); `medium` where the surface bounds no volume.
    pub beyond: u32,
    /// A vertex at infinity (the environment, a directional light): `ng` and `ns` are
    /// the unit direction from the scene towards it, and densities of reaching it are
    /// solid-angle densities of that direction (docs/algorithm.md §2). `p` is a point
    /// in that direction beyond the scene (or, for the start of a light walk, the
    /// ray's origin on the scene's disk), read only by shadow rays and ray origins.
    pub at_infinity: bool,
}

impl Vertex {
    /// The volume a segment leaving this vertex along `w` runs through: the one the
    /// walk arrived through, unless `w` crosses the surface (rough glass transmits
    /// into or out of a volume there).
    #[inline]
    pub fn medium_towards(&self, w: Vec3A) -> u32 {
        if self.kind != VertexKind::Surface || w.dot(self.ng) * self.wo.dot(self.ng) >= 0.0 {
            self.medium
        } else {
            self.beyond
        }
    }

    pub fn camera(p: Vec3A, forward: Vec3A) -> Vertex {
        Vertex {
            kind: VertexKind::Camera,
            p,
            ng: forward,
            ns: forward,
            hit: None,
            bsdf: None,
            wo: Vec3A::ZERO,
            to_prev: Vec3A::ZERO,
            beta: Vec3A::ONE,
            pdf_fwd: 1.0,
            pdf_rev: 0.0,
            delta: false,
            emitter: u32::MAX,
            medium: NO_MEDIUM,
            beyond: NO_MEDIUM,
            at_infinity: false,
        }
    }

    /// The start of a light subpath. `beta` is Le / pdf_pos (W·sr⁻¹·m⁻² per area
    /// density, or W/sr per probability for point lights); `n` is zero for point lights.
    /// `hit` is the emitter's surface point (None for punctual lights, which `emitter`
    /// names).
    pub fn light(
        hit: Option<SurfaceHit>,
        p: Vec3A,
        n: Vec3A,
        beta: Vec3A,
        pdf_pos: f32,
        delta_pos: bool,
        emitter: u32,
    ) -> Vertex {
        Vertex {
            kind: VertexKind::Light,
            p,
            ng: n,
            ns: n,
            hit,
            bsdf: None,
            wo: Vec3A::ZERO,
            to_prev: Vec3A::ZERO,
            beta,
            pdf_fwd: pdf_pos,
            pdf_rev: 0.0,
            delta: delta_pos,
            emitter,
            medium: NO_MEDIUM,
            beyond: NO_MEDIUM,
            at_infinity: false,
        }
    }

    /// The light vertex at a point chosen by `Lights::sample`, emitting `le` (radiance,
    /// or intensity for punctual lights); `hit` is the emitter's surface point.
    pub fn at_light_sample(ls: &LightSample, hit: Option<SurfaceHit>, le: Vec3A) -> Vertex {
        let mut v = Vertex::light(
            hit,
            ls.p,
            ls.n,
            le / ls.pdf_pos,
            ls.pdf_pos,
            ls.delta_pos,
            ls.emitter,
        );
        v.at_infinity = ls.infinite;
        v
    }

    /// The environment at infinity in unit direction `d` from the scene, as the eye
    /// walk reaches it when a ray escapes: `p` is `far`, a point beyond the scene in
    /// that direction.
    pub fn at_environment(d: Vec3A, far: Vec3A, beta: Vec3A, emitter: u32) -> Vertex {
        let mut v = Vertex::light(None, far, d, beta, 0.0, false, emitter);
        v.wo = -d;
        v.at_infinity = true;
        v
    }

    /// The unit direction from this vertex to `other` as every density computes it:
    /// for a vertex at infinity, the direction it lies in.
    #[inline]
    pub fn dir_to(&self, other: &Vertex) -> Option<Vec3A> {
        if other.at_infinity {
            Some(other.ng)
        } else if self.at_infinity {
            Some(-self.ng)
        } else {
            direction(other.p - self.p)
        }
    }

    /// A direction on the side a connection from this vertex towards `towards` leaves
    /// from, for offsetting its shadow ray. An opaque surface scatters only to the side
    /// the walk reached it from (`wo`); taking that side rather than the connection's
    /// keeps a connection that runs within the surface's plane, whose side is rounding
    /// noise, from starting on the far side of a zero-thickness wall.
    pub fn offset_side(&self, towards: Vec3A) -> Vec3A {
        match &self.bsdf {
            Some(b) if !b.transmits() && self.wo != Vec3A::ZERO => self.wo,
            _ => towards,
        }
    }

    /// How far this vertex's rays are offset (`SurfaceHit::scale`; 0 off surfaces).
    pub fn offset_scale(&self) -> f32 {
        self.hit.map_or(0.0, |h| h.scale)
    }

    /// The unit direction from walk vertex `k` to its predecessor between the two
    /// points, as every density of the path record is computed (`direction`;
    /// `wo` where the points give none); a ray's own direction differs from it by the
    /// offset of the ray's origin. A join evaluates its ends' BSDFs along it, so their
    /// densities go into the path record unchanged.
    #[inline]
    pub fn towards_prev(walk: &[Vertex], k: usize) -> Vec3A {
        let v = &walk[k];
        if v.to_prev != Vec3A::ZERO {
            return v.to_prev;
        }
        if v.at_infinity || walk[k - 1].at_infinity {
            return v.dir_to(&walk[k - 1]).unwrap_or(v.wo);
        }
        let d = walk[k - 1].p - v.p;
        match direction(d) {
            Some(w) if d.length_squared().is_finite() => w,
            _ => v.wo,
        }
    }

    /// This vertex as the end of a shadow ray towards `towards`.
    #[inline]
    pub fn ray_end(&self, towards: Vec3A) -> RayEnd {
        if self.at_infinity {
            return RayEnd::exact(self.p);
        }
        RayEnd {
            p: self.p,
            ng: self.ng,
            side: self.offset_side(towards),
            scale: self.offset_scale(),
        }
    }

    /// Surface vertices and points on area emitters (densities there convert with a
    /// cosine); the camera and point lights are not.
    pub fn is_on_surface(&self) -> bool {
        self.kind == VertexKind::Surface || (self.kind == VertexKind::Light && self.hit.is_some())
    }

    /// Converts a solid-angle pdf of leaving this vertex towards `next` into an area
    /// pdf at `next`; a vertex at infinity keeps the solid-angle density.
    #[inline]
    pub fn solid_angle_to_area(&self, pdf: f32, next: &Vertex) -> f32 {
        if next.at_infinity {
            return pdf;
        }
        let d = next.p - self.p;
        let d2 = d.length_squared();
        if d2 == 0.0 {
            return 0.0;
        }
        let mut pdf = pdf / d2;
        if next.is_on_surface() {
            pdf *= (next.ng.dot(d) / d2.sqrt()).abs();
        }
        pdf
    }
}

/// `d` normalised the one way every density of a path record is computed, so that
/// densities computed in different places (the walks, the joins, `pdf_towards`) agree
/// bit for bit; None for the zero vector.
pub(crate) fn direction(d: Vec3A) -> Option<Vec3A> {
    let d2 = d.length_squared();
    (d2 != 0.0).then(|| d / d2.sqrt())
}
