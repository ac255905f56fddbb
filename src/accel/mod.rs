//! Ray queries: one small interface, two backends (the built-in BVH in `bvh.rs`, and
//! Embree when compiled in). The acceleration structures see triangles only.

pub mod bench;
pub mod bvh;
pub mod triangle;

use glam::Vec3;

use crate::scene::Geometry;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    /// Need not be normalised; distances are in units of its length.
    pub dir: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Ray {
        Ray { origin, dir }
    }
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.dir
    }
}

/// The closest hit: distance along the ray, triangle id and the barycentrics of its
/// second and third vertex (the hit point is `(1-u-v)·p0 + u·p1 + v·p2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
}

/// What every backend answers: closest hit and any hit in `(0, t_max)`.
pub trait RayQuery: Send + Sync {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit>;
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool;
    fn backend_name(&self) -> &'static str;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Bvh,
}

impl Backend {
    /// The best backend compiled into this build.
    pub fn default_for_build() -> Backend {
        Backend::Bvh
    }
}

/// Builds the chosen backend over the world geometry.
pub fn build(geometry: &Geometry, backend: Backend) -> Box<dyn RayQuery> {
    match backend {
        Backend::Bvh => Box::new(bvh::Bvh::build(geometry)),
    }
}
