//! Which volumes a walk is inside, and what crossing one absorbs (`transmittance`). A walk keeps the volumes it has entered as a stack
//! ([`MediumStack`]): it pushes a volume when it is transmitted into it through the
//! front of its surface and removes it when it leaves through the back, so a ray
//! leaving a glass marble inside absorbing water is back in the water, and touching or
//! overlapping volumes leave no stale entry. The absorbing medium of a segment is the
//! top of the stack.
//!
//! Walks that start inside a volume (a camera in an aquarium, a lamp inside a frosted
//! globe) get their starting stack from [`StartMedia`]: probe rays from the camera,
//! each emitter triangle and each punctual light count, per volume, how often they
//! leave it and enter it on their way out of the scene; more exits than entries means
//! the start is inside, and the volume left first is the innermost. Three probe
//! directions vote, so one ray through an edge or a crack does not decide.
//!
//! Only absorption depends on the medium: in a scene without absorbing volumes
//! nothing is probed and every stack starts empty. Refraction at an interface between
//! two volumes still uses each material's index against vacuum.

use glam::Vec3A;

use crate::accel::{Ray, RayQuery};
use crate::lights::{Emitter, Lights};
use crate::scene::Scene;
use crate::shading::{offset_origin, spawn_ray, surface_hit, surface_point};

/// No volume: light travels unattenuated.
pub const NO_MEDIUM: u32 = u32::MAX;

/// The fraction of light that crosses `distance` inside the volume `medium`
/// (Beer–Lambert). Inlined for the common case outside every volume.
#[inline]
pub fn transmittance(scene: &Scene, medium: u32, distance: f32) -> Vec3A {
    if medium == NO_MEDIUM {
        return Vec3A::ONE;
    }
    absorbed(scene, medium, distance)
}

/// The fraction of light that crosses `medium` to infinity: none through an
/// absorbing volume, all of it outside one.
#[inline]
pub fn transmittance_to_infinity(scene: &Scene, medium: u32) -> Vec3A {
    // The largest finite distance: exp(−σ·d) is 0 where σ > 0 and 1 where σ = 0
    // (an infinite one would make 0·∞ a NaN).
    transmittance(scene, medium, f32::MAX)
}

#[inline(never)]
fn absorbed(scene: &Scene, medium: u32, distance: f32) -> Vec3A {
    let sigma = Vec3A::from(scene.materials[medium as usize].absorption());
    if sigma == Vec3A::ZERO {
        return Vec3A::ONE;
    }
    let x = -sigma * distance;
    Vec3A::new(x.x.exp(), x.y.exp(), x.z.exp())
}

/// Deeper nesting keeps the innermost volumes.
const MAX_NESTING: usize = 6;

/// Probe directions: irrational-looking, so that they do not run along the axes or
/// the diagonals that modelled scenes are full of.
const PROBES: [Vec3A; 3] = [
    Vec3A::new(0.317_31, 0.934_12, 0.162_59),
    Vec3A::new(-0.712_09, 0.146_33, -0.686_67),
    Vec3A::new(0.254_87, -0.591_03, 0.765_33),
];

/// A probe gives up after this many surfaces (a scene is not that deep).
const MAX_PROBE_HITS: usize = 4096;

/// The volumes (their materials' indices) a walk is inside, innermost on top.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MediumStack {
    ids: [u32; MAX_NESTING],
    len: u8,
}

impl Default for MediumStack {
    fn default() -> Self {
        MediumStack::EMPTY
    }
}

impl MediumStack {
    pub const EMPTY: MediumStack = MediumStack {
        ids: [NO_MEDIUM; MAX_NESTING],
        len: 0,
    };

    /// The innermost volume, [`NO_MEDIUM`] outside every volume.
    #[inline]
    pub fn top(&self) -> u32 {
        match self.len {
            0 => NO_MEDIUM,
            n => self.ids[n as usize - 1],
        }
    }

    #[inline]
    pub fn enter(&mut self, m: u32) {
        let n = self.len as usize;
        if n < MAX_NESTING {
            self.ids[n] = m;
            self.len += 1;
        } else {
            self.ids.copy_within(1.., 0);
            self.ids[MAX_NESTING - 1] = m;
        }
    }

    /// Removes the innermost entry of `m`; nothing if the walk was not inside it
    /// (it started inside undetected, or volumes overlap).
    #[inline]
    pub fn leave(&mut self, m: u32) {
        let n = self.len as usize;
        if let Some(k) = self.ids[..n].iter().rposition(|&x| x == m) {
            self.ids.copy_within(k + 1..n, k);
            self.len -= 1;
            self.ids[self.len as usize] = NO_MEDIUM;
        }
    }

    /// This stack with `m` left.
    #[inline]
    pub fn without(mut self, m: u32) -> MediumStack {
        self.leave(m);
        self
    }

    pub fn depth(&self) -> usize {
        self.len as usize
    }
}

/// Whether material `m`'s surfaces bound a volume that the media track.
#[inline]
pub fn is_volume(scene: &Scene, m: u32) -> bool {
    scene.materials[m as usize].thickness > 0.0
}

/// The starting media of the walks of one render.
#[derive(Clone, Debug, Default)]
pub struct StartMedia {
    pub camera: MediumStack,
    /// Per emitter (`Lights::emitters`), the media on its front side (area
    /// emitters) or at its position (punctual lights).
    emitters: Vec<MediumStack>,
}

impl StartMedia {
    /// Probes the starting points when some volume absorbs; otherwise every walk
    /// starts outside (and nothing is traced).
    pub fn build(scene: &Scene, accel: &dyn RayQuery, lights: &Lights, camera: Vec3A) -> Self {
        let absorbing = scene
            .materials
            .iter()
            .any(|m| m.absorption() != glam::Vec3::ZERO);
        if !absorbing {
            return StartMedia::default();
        }
        let emitters = lights
            .emitters
            .iter()
            .map(|e| match e {
                Emitter::Triangle { prim, .. } => {
                    let h = surface_point(scene, *prim, 1.0 / 3.0, 1.0 / 3.0);
                    media_at(scene, accel, offset_origin(h.p, h.ng, h.ng, h.scale))
                }
                Emitter::Point { position, .. } | Emitter::Spot { position, .. } => {
                    media_at(scene, accel, *position)
                }
                // Parallel light from outside the scene.
                _ => MediumStack::EMPTY,
            })
            .collect();
        StartMedia {
            camera: media_at(scene, accel, camera),
            emitters,
        }
    }

    /// The media a light walk starts in from emitter `e`, leaving it through its
    /// back (`back`) or front. An emitter that is itself the surface of a volume
    /// emits into that volume from its back.
    pub fn emitter(&self, scene: &Scene, lights: &Lights, e: u32, back: bool) -> MediumStack {
        let mut s = self
            .emitters
            .get(e as usize)
            .copied()
            .unwrap_or(MediumStack::EMPTY);
        if back {
            if let Some(Emitter::Triangle { prim, .. }) = lights.emitters.get(e as usize) {
                let m = scene.geometry.triangle_material[*prim as usize];
                if is_volume(scene, m) {
                    s.enter(m);
                }
            }
        }
        s
    }
}

/// The volumes containing `p`, by the vote of the probes.
pub fn media_at(scene: &Scene, accel: &dyn RayQuery, p: Vec3A) -> MediumStack {
    // Per probe: (material, exits − entries, distance of its first exit).
    let votes: Vec<Vec<(u32, i32, f32)>> =
        PROBES.iter().map(|&d| probe(scene, accel, p, d)).collect();
    let mut inside: Vec<(u32, f32)> = Vec::new();
    for &(m, _, _) in votes.iter().flatten() {
        if inside.iter().any(|&(x, _)| x == m) {
            continue;
        }
        let mut yes = 0;
        let mut first_exit = 0.0f32;
        for v in &votes {
            if let Some(&(_, balance, t)) = v.iter().find(|&&(x, _, _)| x == m) {
                if balance > 0 {
                    yes += 1;
                    first_exit += t;
                }
            }
        }
        if 2 * yes > PROBES.len() {
            inside.push((m, first_exit / yes as f32));
        }
    }
    // Outermost (left last) at the bottom.
    inside.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut s = MediumStack::EMPTY;
    for (m, _) in inside {
        s.enter(m);
    }
    s
}

fn probe(scene: &Scene, accel: &dyn RayQuery, p: Vec3A, d: Vec3A) -> Vec<(u32, i32, f32)> {
    let mut out: Vec<(u32, i32, f32)> = Vec::new();
    let mut ray = Ray::new(p, d);
    let mut travelled = 0.0f32;
    for _ in 0..MAX_PROBE_HITS {
        let Some(hit) = accel.intersect(&ray, f32::INFINITY) else {
            break;
        };
        let sh = surface_hit(scene, &hit);
        travelled += hit.t;
        if is_volume(scene, sh.material) {
            let leaving = d.dot(sh.ng) > 0.0;
            match out.iter_mut().find(|e| e.0 == sh.material) {
                Some(e) => {
                    e.1 += if leaving { 1 } else { -1 };
                    if leaving && e.2.is_infinite() {
                        e.2 = travelled;
                    }
                }
                None => out.push((
                    sh.material,
                    if leaving { 1 } else { -1 },
                    if leaving { travelled } else { f32::INFINITY },
                )),
            }
        }
        let next = spawn_ray(sh.p, sh.ng, d, sh.scale);
        travelled += (next.origin - sh.p).length();
        ray = next;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stack_enters_and_leaves_in_any_order() {
        let mut s = MediumStack::EMPTY;
        assert_eq!(s.top(), NO_MEDIUM);
        s.enter(3);
        s.enter(5);
        assert_eq!(s.top(), 5);
        // Leaving the outer one first (overlapping volumes) keeps the inner.
        s.leave(3);
        assert_eq!((s.top(), s.depth()), (5, 1));
        // Leaving a volume it is not inside changes nothing.
        s.leave(9);
        assert_eq!((s.top(), s.depth()), (5, 1));
        s.leave(5);
        assert_eq!((s.top(), s.depth()), (NO_MEDIUM, 0));
        // Past the nesting limit the innermost volumes stay.
        for m in 0..10 {
            s.enter(m);
        }
        assert_eq!((s.top(), s.depth()), (9, MAX_NESTING));
        s.leave(9);
        assert_eq!(s.top(), 8);
    }
}
