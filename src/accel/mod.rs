//! Ray queries: one small interface, two backends (the built-in BVH in `bvh.rs`, and
//! Embree when compiled in), and the hit filter both call for alpha (`alpha.rs`). The
//! acceleration structures see triangles only.

pub mod alpha;
pub mod bench;
pub mod bvh;
#[cfg(feature = "embree")]
pub mod embree;
pub mod instanced;
pub mod motion;
pub mod replay;
pub mod timed;
pub mod triangle;

use glam::Vec3A;

use std::sync::Arc;

use crate::scene::{Geometry, Scene};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3A,
    /// Need not be normalised; distances are in units of its length.
    pub dir: Vec3A,
}

impl Ray {
    pub fn new(origin: Vec3A, dir: Vec3A) -> Ray {
        Ray { origin, dir }
    }
    #[inline]
    pub fn at(&self, t: f32) -> Vec3A {
        self.origin + t * self.dir
    }
}

/// The closest hit: distance along the ray, triangle id and the barycentrics of its
/// second and third vertex (the hit point is `(1-u-v)·p0 + u·p1 + v·p2`). `inst` is
/// `NO_INSTANCE` for the world's own triangles, else the placement hit
/// (`scene::InstancedGeometry`), and `prim` a triangle of its prototype.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
    pub inst: u32,
}

pub use crate::scene::NO_INSTANCE;

/// Decides whether a candidate hit stops the ray (true) or lets it pass (false): the
/// alpha test (`alpha.rs`). Backends call it on every candidate of every query,
/// closest-hit and any-hit alike, and only when a scene installs one, with the query
/// as asked (in world space, also for a candidate inside an instance).
pub trait HitFilter: Send + Sync {
    fn accepts(&self, ray: &Ray, hit: &Hit) -> bool;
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
    #[cfg(feature = "embree")]
    Embree,
}

impl Backend {
    /// The best backend compiled into this build: Embree when present.
    pub fn default_for_build() -> Backend {
        #[cfg(feature = "embree")]
        return Backend::Embree;
        #[cfg(not(feature = "embree"))]
        Backend::Bvh
    }

    pub fn name(self) -> &'static str {
        match self {
            Backend::Bvh => "bvh",
            #[cfg(feature = "embree")]
            Backend::Embree => "embree",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AccelError {
    #[cfg(feature = "embree")]
    #[error(transparent)]
    Embree(#[from] embree::EmbreeError),
}

/// A built backend with what `halfway info` reports about it.
pub struct Accel {
    pub query: Box<dyn RayQuery>,
    pub build_time: std::time::Duration,
    /// Memory of the structure and its copies of the triangles, where known.
    pub memory_bytes: Option<usize>,
}

/// Builds the chosen backend over the scene's world geometry and its instanced
/// meshes, with the scene's alpha test installed where a triangle needs one.
pub fn build(scene: &Scene, backend: Backend) -> Result<Accel, AccelError> {
    let filter_of = |g: &Geometry| {
        alpha::AlphaTest::from_geometry(scene, g).map(|a| Arc::new(a) as Arc<dyn HitFilter>)
    };
    let filter = filter_of(&scene.geometry);
    if let Some(m) = &scene.geometry.motion {
        return build_moving(&scene.geometry, m, backend, filter);
    }
    if scene.instanced.is_empty() {
        return build_geometry(&scene.geometry, backend, filter);
    }
    let filters = scene.instanced.prototypes.iter().map(filter_of).collect();
    match backend {
        Backend::Bvh => {
            let t = instanced::TwoLevel::build(&scene.geometry, filter, &scene.instanced, filters);
            Ok(Accel {
                build_time: t.build_time,
                memory_bytes: Some(t.memory_bytes()),
                query: Box::new(t),
            })
        }
        #[cfg(feature = "embree")]
        Backend::Embree => {
            let scene = embree::EmbreeScene::build_instanced(
                embree::Device::new()?,
                &scene.geometry,
                filter,
                &scene.instanced,
                filters,
                embree::EmbreeOptions::default(),
            )?;
            Ok(Accel {
                build_time: scene.build_time,
                memory_bytes: None,
                query: Box::new(scene),
            })
        }
    }
}

/// Builds the chosen backend over geometry that moves during the shutter: rays are
/// traced at their sample's time (`scene::motion::sample_time`).
fn build_moving(
    geometry: &Geometry,
    m: &crate::scene::motion::Motion,
    backend: Backend,
    filter: Option<Arc<dyn HitFilter>>,
) -> Result<Accel, AccelError> {
    match backend {
        Backend::Bvh => {
            let b = motion::StillAndMoving::build(geometry, m, filter);
            Ok(Accel {
                build_time: b.build_time,
                memory_bytes: Some(b.memory_bytes()),
                query: Box::new(b),
            })
        }
        #[cfg(feature = "embree")]
        Backend::Embree => {
            let scene = embree::EmbreeScene::build_moving(
                embree::Device::new()?,
                geometry,
                m,
                filter,
                embree::EmbreeOptions::default(),
            )?;
            Ok(Accel {
                build_time: scene.build_time,
                memory_bytes: None,
                query: Box::new(scene),
            })
        }
    }
}

/// Builds the chosen backend over `geometry`, with an optional hit filter.
pub fn build_geometry(
    geometry: &Geometry,
    backend: Backend,
    filter: Option<Arc<dyn HitFilter>>,
) -> Result<Accel, AccelError> {
    match backend {
        Backend::Bvh => {
            let bvh = bvh::Bvh::build(geometry).with_filter(filter);
            Ok(Accel {
                build_time: bvh.build_time,
                memory_bytes: Some(bvh.memory_bytes()),
                query: Box::new(bvh),
            })
        }
        #[cfg(feature = "embree")]
        Backend::Embree => {
            let device = embree::Device::new()?;
            let scene = embree::EmbreeScene::build_filtered(
                device,
                geometry,
                embree::EmbreeOptions::default(),
                filter,
            )?;
            Ok(Accel {
                build_time: scene.build_time,
                memory_bytes: None,
                query: Box::new(scene),
            })
        }
    }
}

/// Per-thread setup for threads that trace rays (Embree wants denormals flushed).
pub fn prepare_worker_thread() {
    #[cfg(feature = "embree")]
    embree::flush_denormals();
}
