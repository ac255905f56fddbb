//! The paper's BRDF (`--brdf phong`): the modified Phong model of Lafortune & Willems
//! (1994), reciprocal and energy-conserving,
//!
//!   f(o, i) = kd/π + ks·(n + 2)/(2π)·max(0, cos α)ⁿ,   cos α = r(o)·i,
//!
//! r(o) the mirror direction of o about the shading normal. r(o)·i = o·r(i), so f is
//! reciprocal; kd + ks ≤ 1 per channel and ∫ (n + 2)/(2π) cosⁿα cos θi dωi ≤ 1 keep
//! the albedo at most 1.
//!
//! How the glTF parameters map onto it ([`Phong::from_gltf`]), per channel: the metal
//! reflects its base colour, the opaque dielectric its normal-incidence Fresnel
//! reflectance f0 (from ior, `specular` and `specularColor`) and diffusely what is left:
//!
//!   ks = metallic·baseColor + (1 − metallic)(1 − transmission)·specular·f0
//!   kd = (1 − metallic)(1 − transmission)·baseColor·(1 − specular·max(f0))
//!   n  = 2/α² − 2,  α = roughness²
//!
//! (the exponent whose lobe matches a Beckmann/GGX lobe of the same α near its peak,
//! Walter et al. 2007). The transmitting part keeps the glTF model's lobes. The
//! paper's specularity W of a Phong lobe follows from its α as for GGX
//! (`Bsdf::specularity`): (1 − α)⁴ = (1 − √(2/(n + 2)))⁴, 0 for n = 0 (a uniform lobe,
//! as diffuse as a Lambertian one) rising to 1 as the lobe narrows to a mirror.

use glam::{Vec2, Vec3A};
use std::f32::consts::PI;

use crate::sampling::Frame;

/// Which reflection model the materials are rendered with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum BrdfModel {
    /// glTF 2.0 metallic-roughness (GGX, Schlick Fresnel).
    #[default]
    Gltf,
    /// The paper's modified Phong model, mapped from the glTF parameters.
    Phong,
}

impl BrdfModel {
    pub fn name(self) -> &'static str {
        match self {
            BrdfModel::Gltf => "gltf",
            BrdfModel::Phong => "phong",
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Phong {
    pub kd: Vec3A,
    pub ks: Vec3A,
    pub exponent: f32,
}

impl Phong {
    /// The mapping in the module comment; `alpha` is roughness², `f0` the dielectric's
    /// normal-incidence reflectance.
    pub fn from_gltf(
        base: Vec3A,
        metallic: f32,
        transmission: f32,
        specular: f32,
        f0: Vec3A,
        alpha: f32,
    ) -> Phong {
        let opaque = (1.0 - metallic) * (1.0 - transmission);
        Phong {
            kd: opaque * base * (1.0 - specular * f0.max_element()).max(0.0),
            ks: metallic * base + opaque * specular * f0,
            exponent: (2.0 / (alpha * alpha) - 2.0).max(0.0),
        }
    }

    #[inline]
    fn cos_alpha(o: Vec3A, i: Vec3A) -> f32 {
        Vec3A::new(-o.x, -o.y, o.z).dot(i)
    }

    /// The glossy lobe's value (local frame, both directions above the surface).
    #[inline]
    pub fn glossy(&self, o: Vec3A, i: Vec3A) -> Vec3A {
        let c = Self::cos_alpha(o, i);
        if c <= 0.0 {
            return Vec3A::ZERO;
        }
        let n = self.exponent;
        self.ks * ((n + 2.0) / (2.0 * PI) * c.powf(n))
    }

    /// The glossy lobe's sampling pdf: (n + 1)/(2π)·cosⁿα about r(o). Directions it
    /// puts below the surface are lost (the walk stops), so the pdf integrates to
    /// less than 1 over the upper hemisphere.
    #[inline]
    pub fn pdf(&self, o: Vec3A, i: Vec3A) -> f32 {
        let c = Self::cos_alpha(o, i);
        if c <= 0.0 {
            return 0.0;
        }
        let n = self.exponent;
        (n + 1.0) / (2.0 * PI) * c.powf(n)
    }

    /// A direction from the glossy lobe about r(o) (may lie below the surface).
    pub fn sample(&self, o: Vec3A, u: Vec2) -> Vec3A {
        let r = Vec3A::new(-o.x, -o.y, o.z);
        let cos = u.x.powf(1.0 / (self.exponent + 1.0));
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let phi = 2.0 * PI * u.y;
        let local = Vec3A::new(sin * phi.cos(), sin * phi.sin(), cos);
        Frame::from_normal(r).to_world(local).normalize()
    }
}
