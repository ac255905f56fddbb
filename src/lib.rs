//! halfway: bidirectional path tracing of glTF 2.0 scenes, after Lafortune & Willems (1993).
//!
//! Where things are: `scene/` (model and glTF loader), `accel/` (ray queries: the
//! built-in BVH), `camera.rs`, `bsdf/`, `lights.rs`, `integrator/` (walks, vertices,
//! strategies), `render.rs` (the image loop), `film.rs` (accumulation and image files), `bench/`
//! (the bench command: error against time, and its figures).

pub mod accel;
pub mod bench;
pub mod bsdf;
pub mod camera;
pub mod error;
pub mod film;
pub mod info;
pub mod integrator;
pub mod lights;
pub mod render;
pub mod sampler;
pub mod sampling;
pub mod scene;
pub mod shading;
pub mod stats;
