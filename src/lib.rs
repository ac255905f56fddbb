//! halfway: bidirectional path tracing of glTF 2.0 scenes, after Lafortune & Willems (1993).

pub mod accel;
pub mod error;
pub mod scene;
