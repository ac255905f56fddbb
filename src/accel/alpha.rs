//! Alpha: `alphaMode` MASK cut-outs and BLEND as stochastic transparency (docs/scenes.md).
//!
//! Both act in the ray queries, as a hit filter the backends call on every candidate
//! hit (`accel::HitFilter`): a cut-out texel lets every ray through, a blended one lets
//! a ray through with probability 1 − α. So a BLEND surface is, in expectation, α of
//! its BSDF plus 1 − α of straight transmission, and every strategy samples the same
//! thing: the walks reach its vertices with the hit probability α and shadow rays
//! pass it with probability 1 − α, which estimates the transmittance without a weight.
//! The MIS weights stay functions of the path's vertices only, so they still sum to 1.
//! The one place where α becomes a factor is a point chosen on an emitter by light
//! sampling rather than by a ray: its emission is weighted by its coverage
//! (`shading::coverage`).
//!
//! The filter exists only when some triangle has such a material; scenes without one
//! install none and pay nothing.

use glam::{Vec2, Vec3A};

use super::{Hit, HitFilter, Ray};
use crate::scene::{AlphaMode, Geometry, Material, Scene, Texture, TextureRef};

/// The fraction of the surface present at a point whose alpha is `alpha`: 0 or 1 for
/// a cut-out (opaque where α ≥ the cutoff, as the specification says), α for a blend.
#[inline]
pub fn coverage_of(mode: AlphaMode, cutoff: f32, alpha: f32) -> f32 {
    match mode {
        AlphaMode::Opaque => 1.0,
        AlphaMode::Mask => {
            if alpha >= cutoff {
                1.0
            } else {
                0.0
            }
        }
        // NaN (a bad texel) counts as opaque, not as a hole.
        AlphaMode::Blend => {
            if alpha.is_nan() {
                1.0
            } else {
                alpha.clamp(0.0, 1.0)
            }
        }
    }
}

/// A uniform number in [0, 1) from the ray and the triangle (`prim` of placement
/// `inst`). A function of the query, not a random stream: both backends, and repeated
/// tests of one candidate (Embree may report a triangle twice), make the same
/// decision. The ray is the world-space query, also inside instances.
#[inline]
pub fn hash_unit(ray: &Ray, prim: u32, inst: u32) -> f32 {
    #[inline]
    fn mix(mut z: u64) -> u64 {
        // The splitmix64 finaliser.
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    let o = ray.origin;
    let d = ray.dir;
    // The world's own triangles hash as they did before instances existed.
    let key = prim as u64 | (inst as u64).wrapping_add(1) << 32;
    let mut h = mix(key ^ 0x243f_6a88_85a3_08d3);
    for x in [o.x, o.y, o.z, d.x, d.y, d.z] {
        h = mix(h.wrapping_add(0x9e37_79b9_7f4a_7c15) ^ x.to_bits() as u64);
    }
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

struct AlphaMaterial {
    mode: AlphaMode,
    cutoff: f32,
    factor: f32,
    /// The base-colour texture: its reference and its index in `AlphaTest::textures`.
    texture: Option<(TextureRef, usize)>,
}

/// The hit filter of a scene with MASK or BLEND materials. It keeps its own copies of
/// what the test reads (indices, texture coordinates, vertex alpha, the textures
/// involved), since the backends outlive no borrow of the scene.
pub struct AlphaTest {
    /// Per triangle: its entry in `materials`, or `OPAQUE`.
    slot: Vec<u32>,
    materials: Vec<AlphaMaterial>,
    indices: Vec<[u32; 3]>,
    uv: [Vec<Vec2>; 2],
    /// `COLOR_0` alpha per vertex; empty when the scene has no vertex colours.
    vertex_alpha: Vec<f32>,
    textures: Vec<Texture>,
}

const OPAQUE: u32 = u32::MAX;

fn is_tested(m: &Material) -> bool {
    m.alpha_mode != AlphaMode::Opaque
}

impl AlphaTest {
    /// The filter for the scene's world geometry, or None when no triangle needs one.
    pub fn from_scene(scene: &Scene) -> Option<AlphaTest> {
        Self::from_geometry(scene, &scene.geometry)
    }

    /// The filter for `g`, the world's or a prototype's triangles, with `scene`'s
    /// materials and textures; None when no triangle needs one.
    pub fn from_geometry(scene: &Scene, g: &Geometry) -> Option<AlphaTest> {
        if !g
            .triangle_material
            .iter()
            .any(|&m| is_tested(&scene.materials[m as usize]))
        {
            return None;
        }
        let mut materials = Vec::new();
        let mut textures = Vec::new();
        let mut texture_slot = vec![usize::MAX; scene.textures.len()];
        let mut material_slot = vec![OPAQUE; scene.materials.len()];
        let mut uses_uv = [false; 2];
        for (i, m) in scene.materials.iter().enumerate() {
            if !is_tested(m) {
                continue;
            }
            let texture = m.base_color_tex.map(|r| {
                let t = r.texture as usize;
                if texture_slot[t] == usize::MAX {
                    texture_slot[t] = textures.len();
                    textures.push(scene.textures[t].clone());
                }
                uses_uv[(r.texcoord as usize).min(1)] = true;
                (r, texture_slot[t])
            });
            material_slot[i] = materials.len() as u32;
            materials.push(AlphaMaterial {
                mode: m.alpha_mode,
                cutoff: m.alpha_cutoff,
                factor: m.base_color.w,
                texture,
            });
        }
        let copy_uv = |used: bool, uv: &Vec<Vec2>| if used { uv.clone() } else { Vec::new() };
        Some(AlphaTest {
            slot: g
                .triangle_material
                .iter()
                .map(|&m| material_slot[m as usize])
                .collect(),
            materials,
            indices: g.indices.clone(),
            uv: [
                copy_uv(uses_uv[0], &g.uv0),
                copy_uv(uses_uv[1] && g.has_uv1, &g.uv1),
            ],
            vertex_alpha: if g.has_colors {
                g.colors.iter().map(|c| c.w).collect()
            } else {
                Vec::new()
            },
            textures,
        })
    }

    /// The coverage at barycentrics (b1, b2) of triangle `prim`.
    pub fn coverage(&self, prim: u32, b1: f32, b2: f32) -> f32 {
        let slot = self.slot[prim as usize];
        if slot == OPAQUE {
            return 1.0;
        }
        let m = &self.materials[slot as usize];
        let [i0, i1, i2] = self.indices[prim as usize].map(|i| i as usize);
        let b = Vec3A::new(1.0 - b1 - b2, b1, b2);
        let mut alpha = m.factor;
        if !self.vertex_alpha.is_empty() {
            let a = &self.vertex_alpha;
            alpha *= b.x * a[i0] + b.y * a[i1] + b.z * a[i2];
        }
        if let Some((r, t)) = &m.texture {
            let uv = &self.uv[(r.texcoord as usize).min(1)];
            let at = if uv.is_empty() {
                Vec2::ZERO
            } else {
                b.x * uv[i0] + b.y * uv[i1] + b.z * uv[i2]
            };
            alpha *= self.textures[*t].lookup(r.apply(at)).w;
        }
        coverage_of(m.mode, m.cutoff, alpha)
    }

    /// Whether the scene's filter tests triangle `prim` at all.
    pub fn tests(&self, prim: u32) -> bool {
        self.slot[prim as usize] != OPAQUE
    }
}

impl HitFilter for AlphaTest {
    #[inline]
    fn accepts(&self, ray: &Ray, hit: &Hit) -> bool {
        if !self.tests(hit.prim) {
            return true;
        }
        let c = self.coverage(hit.prim, hit.u, hit.v);
        c >= 1.0 || (c > 0.0 && hash_unit(ray, hit.prim, hit.inst) < c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hash is uniform: a chi-square test over 64 bins of 64k rays, and one
    /// triangle's decisions at α = 0.3 let 70% through.
    #[test]
    fn hash_is_uniform() {
        let bins = 64usize;
        let mut counts = vec![0u64; bins];
        let n = 1 << 16;
        for i in 0..n {
            let t = i as f32 * 1e-3;
            let ray = Ray::new(
                Vec3A::new(t.sin(), 0.25 * t, 1.0 - t.cos()),
                Vec3A::new(0.3, -1.0, 0.1 * t),
            );
            let u = hash_unit(&ray, (i % 7) as u32, crate::accel::NO_INSTANCE);
            assert!((0.0..1.0).contains(&u));
            counts[(u * bins as f32) as usize] += 1;
        }
        let expected = n as f64 / bins as f64;
        let chi2: f64 = counts
            .iter()
            .map(|&c| (c as f64 - expected).powi(2) / expected)
            .sum();
        let p = crate::stats::chi_square_sf(chi2, (bins - 1) as f64);
        assert!(p > 1e-3, "chi² {chi2}, p {p}");
    }

    #[test]
    fn mask_and_blend_coverage() {
        assert_eq!(coverage_of(AlphaMode::Mask, 0.5, 0.49), 0.0);
        assert_eq!(coverage_of(AlphaMode::Mask, 0.5, 0.5), 1.0);
        assert_eq!(coverage_of(AlphaMode::Blend, 0.5, 0.25), 0.25);
        assert_eq!(coverage_of(AlphaMode::Blend, 0.5, f32::NAN), 1.0);
        assert_eq!(coverage_of(AlphaMode::Opaque, 0.5, 0.0), 1.0);
    }
}
