//! halfway: bidirectional path tracing of glTF 2.0 scenes, after Lafortune & Willems (1993).
//!
//! The modules form layers, each using only those below it (ARCHITECTURE.md):
//! - foundations: `error` (typed errors), `stats`, `sampling` (warps, alias tables),
//!   `sampler` (sample streams), `bsdf/` (the BSDFs as values);
//! - `scene/`: the scene as plain data, and the glTF loader;
//! - `accel/`: ray queries (the built-in BVH, Embree) and the alpha hit filter;
//! - `shading`: what a hit means (surface point, material, BSDF, emission, ray origins);
//! - `lights`, `environment`, `camera`: emitters (the environment at infinity among
//!   them) and sensors;
//! - `integrator/`: the walks, vertices, strategies and weights of docs/algorithm.md;
//! - `film`, `render`: accumulation and image files, and the image loop;
//! - `bench/`, `info`: the bench command's runs and figures, and the scene report.

pub mod accel;
pub mod bench;
pub mod bsdf;
pub mod camera;
pub mod environment;
pub mod error;
pub mod film;
pub mod info;
pub mod integrator;
pub mod lights;
pub mod parts;
pub mod render;
pub mod sampler;
pub mod sampling;
pub mod scene;
pub mod shading;
pub mod stats;
