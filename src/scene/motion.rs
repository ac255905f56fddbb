//! Motion blur's scene side: the world geometry at several evenly spaced times over
//! the shutter (`--shutter`, `--motion-steps`), of which the renderer interpolates
//! linearly to each sample's time, as Embree's multi-segment motion blur does; and
//! the time of the sample a thread is rendering.
//!
//! The time is per thread, not per ray, because a sample is rendered on one thread
//! from its camera ray to its last join, and every ray, hit and light point of it
//! shares one time (the light walk and the eye walk it is joined to included). Only
//! scenes with motion read it: a static scene pays nothing.

use std::cell::Cell;

use glam::{Vec3, Vec4};

use super::{Bounds, Geometry, Scene};
use crate::error::LoadError;

/// The world's vertices at each time step; step k is at time k / (steps − 1) of the
/// shutter interval. Triangles and every other attribute do not change.
#[derive(Clone, Debug)]
pub struct Motion {
    pub steps: Vec<MotionStep>,
    /// Per triangle: whether any of its vertices moves (the others are traced as
    /// still geometry, at no cost of motion).
    pub moving: Vec<bool>,
    /// The shutter interval in seconds of the animation's clock.
    pub shutter: (f64, f64),
}

#[derive(Clone, Debug, Default)]
pub struct MotionStep {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub tangents: Vec<Vec4>,
}

/// Where time `t` ∈ [0, 1] falls among `steps` steps: the segment's first step and
/// the fraction of the way to the next.
#[inline]
pub fn segment(steps: usize, t: f32) -> (usize, f32) {
    let x = t.clamp(0.0, 1.0) * (steps - 1) as f32;
    let k = (x as usize).min(steps - 2);
    (k, x - k as f32)
}

impl Motion {
    /// The position of vertex `i` at time `t` ∈ [0, 1].
    #[inline]
    pub fn position(&self, i: usize, t: f32) -> Vec3 {
        let (k, f) = segment(self.steps.len(), t);
        self.steps[k].positions[i].lerp(self.steps[k + 1].positions[i], f)
    }

    /// The triangle's vertices at step `k`.
    #[inline]
    pub fn triangle_at_step(&self, g: &Geometry, prim: u32, k: usize) -> [Vec3; 3] {
        g.indices[prim as usize].map(|i| self.steps[k].positions[i as usize])
    }

    pub fn moving_triangles(&self) -> usize {
        self.moving.iter().filter(|&&m| m).count()
    }

    /// The box of the moving triangles over the whole shutter.
    pub fn bounds(&self) -> Bounds {
        let mut b = Bounds::EMPTY;
        for s in &self.steps {
            for p in &s.positions {
                b.grow(*p);
            }
        }
        b
    }
}

/// One scene with motion from the same file posed at each step of the shutter
/// (`posed[k]` at time k / (steps − 1)): the first becomes the scene, the others'
/// vertices its motion. None of it moves: the first scene as it is. Refuses poses
/// whose triangles differ (an animation that changes the mesh's topology), naming
/// the file.
pub fn combine(mut posed: Vec<Scene>, shutter: (f64, f64)) -> Result<Scene, LoadError> {
    assert!(posed.len() >= 2, "motion needs two steps");
    let first = &posed[0];
    for s in &posed[1..] {
        let (a, b) = (&first.geometry, &s.geometry);
        if a.indices != b.indices || a.positions.len() != b.positions.len() {
            return Err(LoadError::invalid(
                &first.source,
                "animations",
                "the triangles differ between the shutter's time steps: only vertex positions may move",
            ));
        }
        if !s.instanced.is_empty() || !first.instanced.is_empty() {
            return Err(LoadError::invalid(
                &first.source,
                "nodes",
                "instances kept in the acceleration structure cannot move: load with --instancing copy",
            ));
        }
    }
    let g = &posed[0].geometry;
    let moves = |i: usize| {
        posed[1..].iter().any(|s| {
            s.geometry.positions[i] != g.positions[i]
                || s.geometry.normals[i] != g.normals[i]
                || s.geometry.tangents[i] != g.tangents[i]
        })
    };
    let vertex_moves: Vec<bool> = (0..g.positions.len()).map(moves).collect();
    let moving: Vec<bool> = g
        .indices
        .iter()
        .map(|t| t.iter().any(|&i| vertex_moves[i as usize]))
        .collect();
    let lights_move = posed[1..].iter().any(|s| {
        s.punctual_lights
            .iter()
            .zip(&posed[0].punctual_lights)
            .any(|(a, b)| a.position != b.position || a.direction != b.direction)
    });
    if lights_move {
        let warning = "punctual lights move during the shutter: they are rendered where they are when it opens";
        posed[0].warnings.push(warning.into());
    }
    let steps_n = posed.len();
    let what = posed[0].pose.clone().unwrap_or_default();
    let pose = format!(
        "shutter {} s to {} s, {steps_n} time steps ({})",
        shutter.0,
        shutter.1,
        what.split(" at ").next().unwrap_or(&what)
    );
    let digest = {
        use sha2::Digest;
        let mut h = sha2::Sha256::new();
        h.update(posed[0].content_digest);
        h.update(pose.as_bytes());
        h.finalize().into()
    };
    if !moving.iter().any(|&m| m) {
        let mut s = posed.swap_remove(0);
        s.warnings
            .push("nothing moves while the shutter is open: the scene renders as a still".into());
        s.pose = Some(pose);
        s.content_digest = digest;
        return Ok(s);
    }
    let steps = posed
        .iter_mut()
        .map(|s| MotionStep {
            positions: std::mem::take(&mut s.geometry.positions),
            normals: std::mem::take(&mut s.geometry.normals),
            tangents: std::mem::take(&mut s.geometry.tangents),
        })
        .collect::<Vec<_>>();
    let mut scene = posed.swap_remove(0);
    scene.geometry.positions = steps[0].positions.clone();
    scene.geometry.normals = steps[0].normals.clone();
    scene.geometry.tangents = steps[0].tangents.clone();
    scene.geometry.motion = Some(Box::new(Motion {
        steps,
        moving,
        shutter,
    }));
    scene.pose = Some(pose);
    scene.content_digest = digest;
    Ok(scene)
}

thread_local! {
    static SAMPLE_TIME: Cell<f32> = const { Cell::new(0.0) };
}

/// Sets the time, in [0, 1] of the shutter interval, of the sample this thread
/// renders next.
#[inline]
pub fn set_sample_time(t: f32) {
    SAMPLE_TIME.with(|c| c.set(t));
}

/// The time of the sample this thread is rendering.
#[inline]
pub fn sample_time() -> f32 {
    SAMPLE_TIME.with(|c| c.get())
}
