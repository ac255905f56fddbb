//! BSDFs: the glTF 2.0 core metallic-roughness model (specification Appendix B) with
//! `KHR_materials_specular`, `_ior` and `_transmission`, its delta limits (perfect
//! mirror, smooth glass) and the Lambertian limit (specular 0).
//!
//! Lobes, each sampled with a probability estimated from the outgoing direction:
//! - D: diffuse `(1 − s·F) · baseColor / π` of the opaque dielectric part (F the larger
//!   directional Schlick term of the two directions, see `eval`);
//! - S: GGX reflection, the dielectric layer (Schlick, f0 from ior and specular colour)
//!   plus the metal (Schlick, f0 = baseColor), when α ≥ [`DELTA_ALPHA`];
//! - R: delta reflection: the same layers when α < [`DELTA_ALPHA`], plus the reflection
//!   of the transmitting part (exact Fresnel);
//! - T: delta transmission of the transmitting part (exact Fresnel, refraction when the
//!   mesh bounds a volume, straight through when thin-walled);
//! - G: when α ≥ [`DELTA_ALPHA`], the transmitting part as a rough dielectric instead of
//!   R and T: GGX reflection and transmission through the microfacets (Walter et al.
//!   2007), exact Fresnel at the microfacet, refraction tinted by baseColor. A thin
//!   wall transmits the reflection lobe mirrored to the other side, whose smooth
//!   limit is straight through.
//!
//! With `--brdf phong` (`phong.rs`), D and S are the paper's modified Phong terms
//! instead, mapped from the same parameters, and R's opaque part reflects their ks.
//!
//! Directions are world-space unit vectors pointing away from the surface; `wo` is the
//! direction towards the previous vertex of the walk, `wi` the sampled or connecting
//! one. The cosine the integrators multiply by is `|wi · ns|`.

pub mod fresnel;
pub mod layers;
pub mod microfacet;
pub mod phong;

use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

use crate::sampling::{cosine_hemisphere, Frame};
use layers::{Coat, Layers, Sheen};
use microfacet::Ggx;
pub use phong::{BrdfModel, Phong};

/// Below this GGX α (roughness ≈ 0.03) the specular lobes are treated as deltas.
pub const DELTA_ALPHA: f32 = 1e-3;

/// Which quantity a walk carries: radiance (eye walks) or importance (light walks).
/// They differ for refraction (the 1/η² scaling of radiance) and shading normals (the
/// adjoint correction of ALGORITHM.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    Radiance,
    Importance,
}

/// The material parameters at a surface point, textures already applied.
#[derive(Clone, Copy, Debug)]
pub struct BsdfParams {
    pub base_color: Vec3,
    pub metallic: f32,
    pub roughness: f32,
    pub specular: f32,
    pub specular_color: Vec3,
    pub ior: f32,
    pub transmission: f32,
    /// True when the mesh bounds a refracting volume (`KHR_materials_volume`).
    pub volume: bool,
    /// Reflect by the paper's modified Phong model instead (`--brdf phong`).
    pub phong: bool,
    /// `KHR_materials_sheen`: colour (zero: no sheen) and roughness.
    pub sheen_color: Vec3,
    pub sheen_roughness: f32,
    /// `KHR_materials_clearcoat`: weight (zero: no coat) and roughness.
    pub clearcoat: f32,
    pub clearcoat_roughness: f32,
}

impl BsdfParams {
    /// The glTF default material's parameters with the given base colour and no
    /// extension.
    pub fn plain(base_color: Vec3) -> BsdfParams {
        BsdfParams {
            base_color,
            metallic: 1.0,
            roughness: 1.0,
            specular: 1.0,
            specular_color: Vec3::ONE,
            ior: 1.5,
            transmission: 0.0,
            volume: false,
            phong: false,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.0,
            clearcoat: 0.0,
            clearcoat_roughness: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// BSDF value; for delta lobes the value whose product with `|wi·ns|/pdf` is the
    /// lobe's weight.
    pub f: Vec3,
    /// Solid-angle pdf, or the discrete lobe probability for delta lobes.
    pub pdf: f32,
    /// The pdf of sampling `wo` from `wi` (the reverse direction).
    pub pdf_rev: f32,
    pub delta: bool,
    pub transmitted: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    pub frame: Frame,
    pub ng: Vec3,
    base: Vec3,
    metallic: f32,
    ggx: Ggx,
    rough: bool,
    specular: f32,
    f0: Vec3,
    ior: f32,
    transmission: f32,
    volume: bool,
    /// The transmitting part is a rough dielectric (lobe G).
    rough_glass: bool,
    /// `--brdf phong`: lobes D and S (and R's opaque part) are the modified Phong
    /// model's diffuse and glossy terms.
    phong: Option<Phong>,
    /// Sheen and clear coat over the rest (`layers.rs`), when the material has them.
    layers: Option<Layers>,
    /// Only the diffuse lobe exists (metallic 0, specular 0, no transmission, no
    /// layers): the common case gets a short path through eval, pdf and sample.
    lambertian: bool,
}

#[inline]
fn mean(v: Vec3) -> f32 {
    (v.x + v.y + v.z) * (1.0 / 3.0)
}

/// A microfacet of lobe G that joins two directions (`Bsdf::glass_normal`).
struct Facet {
    h: Vec3,
    oh: f32,
    fresnel: f32,
    /// Refraction only: |i·h| / (i·h + o·h/η)², the Jacobian dωh/dωi of the
    /// generalised half vector (Walter et al. 2007, eq. 17).
    dh_di: f32,
}

#[derive(Clone, Copy, Debug, Default)]
struct LobeProbs {
    /// The lobe weights' sum before normalising: the base's albedo estimate.
    total: f32,
    d: f32,
    s: f32,
    g: f32,
    r: f32,
    t: f32,
}

impl Bsdf {
    /// `ns` is the shading normal, `ng` the geometric one (any orientation each).
    pub fn new(p: &BsdfParams, ns: Vec3, ng: Vec3) -> Bsdf {
        let alpha = p.roughness * p.roughness;
        let r = (p.ior - 1.0) / (p.ior + 1.0);
        let layers = Layers::new(
            Some(Sheen {
                color: p.sheen_color,
                roughness: p.sheen_roughness,
            }),
            Some(Coat {
                weight: p.clearcoat,
                roughness: p.clearcoat_roughness,
            }),
        );
        Bsdf {
            frame: Frame::from_normal(ns),
            ng,
            base: p.base_color,
            metallic: p.metallic,
            ggx: Ggx {
                alpha: alpha.max(DELTA_ALPHA),
            },
            rough: alpha >= DELTA_ALPHA,
            specular: p.specular,
            f0: (r * r * p.specular_color).min(Vec3::ONE),
            ior: p.ior,
            transmission: p.transmission,
            volume: p.volume,
            rough_glass: alpha >= DELTA_ALPHA && p.transmission > 0.0 && p.metallic < 1.0,
            phong: p.phong.then(|| {
                Phong::from_gltf(
                    p.base_color,
                    p.metallic,
                    p.transmission,
                    p.specular,
                    (r * r * p.specular_color).min(Vec3::ONE),
                    alpha.max(DELTA_ALPHA),
                )
            }),
            lambertian: p.metallic == 0.0
                && p.specular == 0.0
                && p.transmission == 0.0
                && layers.is_none(),
            layers,
        }
    }

    /// The paper's specularity W ∈ [0, 1] (ALGORITHM.md §3) at this point. It depends
    /// on the material only, not on directions, so every strategy that builds a path
    /// sees the same value: the lobe probabilities at normal incidence, delta lobes
    /// counting 1, the GGX lobe (1 − α)⁴ (rising to 1 as it narrows), the diffuse lobe 0.
    pub fn specularity(&self) -> f32 {
        let p = self.probs(1.0, self.ior);
        let glossy = |alpha: f32| (1.0 - alpha).clamp(0.0, 1.0).powi(4);
        let base = (p.r + p.t + (p.s + p.g) * glossy(self.ggx.alpha)).clamp(0.0, 1.0);
        let Some(l) = &self.layers else {
            return base;
        };
        let w = l.weights(1.0, p.total);
        let coat = if l.coat_is_delta() {
            1.0
        } else {
            glossy(l.coat_alpha())
        };
        (w.coat * coat + w.base * base).clamp(0.0, 1.0)
    }

    /// Whether light can pass to the other side (any transmission).
    pub fn transmits(&self) -> bool {
        self.transmission > 0.0
    }

    /// True when every lobe is a delta: no connection can end here.
    pub fn is_delta(&self) -> bool {
        if let Some(l) = &self.layers {
            if l.has_sheen() || l.has_rough_coat() {
                return false;
            }
        }
        let opaque = (1.0 - self.metallic) * (1.0 - self.transmission);
        let diffuse = opaque > 0.0 && self.base.max_element() > 0.0;
        let glossy =
            self.rough && (self.metallic > 0.0 || opaque * self.specular > 0.0 || self.rough_glass);
        !(diffuse || glossy)
    }

    /// The ratio of refractive indices across the surface, n_t / n_i, for light
    /// leaving along `wo`'s side.
    fn eta_for(&self, wo: Vec3) -> f32 {
        if !self.volume || wo.dot(self.ng) >= 0.0 {
            self.ior
        } else {
            1.0 / self.ior
        }
    }

    fn probs(&self, cos_o: f32, eta: f32) -> LobeProbs {
        if self.lambertian {
            let d = if self.base.max_element() > 0.0 {
                1.0
            } else {
                0.0
            };
            return LobeProbs {
                total: mean(self.base),
                d,
                ..Default::default()
            };
        }
        let m = self.metallic;
        let t = self.transmission;
        let fs = fresnel::schlick(self.f0, cos_o);
        let fm = fresnel::schlick(self.base, cos_o);
        let opaque = (1.0 - m) * (1.0 - t);
        let (diffuse, spec) = match &self.phong {
            Some(ph) => (mean(ph.kd), mean(ph.ks)),
            None => (
                opaque * (1.0 - self.specular * fs.max_element()) * mean(self.base),
                opaque * self.specular * mean(fs) + m * mean(fm),
            ),
        };
        let fe = if t > 0.0 {
            fresnel::dielectric(cos_o, eta)
        } else {
            0.0
        };
        let glass_r = (1.0 - m) * t * fe;
        let glass_t = (1.0 - m) * t * (1.0 - fe) * mean(self.base);
        let mut p = LobeProbs {
            total: 0.0,
            d: diffuse,
            s: if self.rough { spec } else { 0.0 },
            g: 0.0,
            r: if self.rough { 0.0 } else { spec },
            t: 0.0,
        };
        if self.rough_glass {
            p.g = glass_r + glass_t;
        } else {
            p.r += glass_r;
            p.t = glass_t;
        }
        let sum = p.d + p.s + p.g + p.r + p.t;
        p.total = sum;
        if sum > 0.0 && sum.is_finite() {
            let inv = 1.0 / sum;
            p.d *= inv;
            p.s *= inv;
            p.g *= inv;
            p.r *= inv;
            p.t *= inv;
        } else {
            p = LobeProbs::default();
        }
        p
    }

    /// Local directions oriented so that `wo` is in +z.
    #[inline]
    fn oriented(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
        let mut o = self.frame.to_local(wo);
        let mut i = self.frame.to_local(wi);
        if o.z < 0.0 {
            o.z = -o.z;
            i.z = -i.z;
        }
        (o, i)
    }

    /// Geometric and shading hemispheres must agree, or the BSDF is zero: a shading
    /// normal never moves a direction to the other side of the real surface. Both
    /// directions on one side is a reflection; on opposite sides, a transmission
    /// through the rough dielectric (the only non-delta lobe that transmits).
    #[inline]
    fn consistent(&self, wo: Vec3, wi: Vec3, o: Vec3, i: Vec3) -> bool {
        let side = wo.dot(self.ng) * wi.dot(self.ng);
        o.z > 0.0 && ((side > 0.0 && i.z > 0.0) || (self.rough_glass && side < 0.0 && i.z < 0.0))
    }

    /// Veach's adjoint correction for shading normals, applied to importance transport.
    #[inline]
    fn adjoint_factor(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32 {
        if mode == TransportMode::Radiance {
            return 1.0;
        }
        let num = wo.dot(self.frame.n).abs() * wi.dot(self.ng).abs();
        let den = wo.dot(self.ng).abs() * wi.dot(self.frame.n).abs();
        if den == 0.0 {
            0.0
        } else {
            num / den
        }
    }

    /// Value of the non-delta lobes.
    pub fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Vec3 {
        self.eval_pdfs(wo, wi, mode).0
    }

    /// Solid-angle pdf with which `sample` produces `wi` from `wo` (non-delta lobes).
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (o, i) = self.oriented(wo, wi);
        if !self.consistent(wo, wi, o, i) {
            return 0.0;
        }
        self.pdf_local(o, i, self.eta_for(wo))
    }

    /// `pdf(wo, wi)` and `pdf(wi, wo)` in one pass.
    pub fn pdf_pair(&self, wo: Vec3, wi: Vec3) -> (f32, f32) {
        let (o, i) = self.oriented(wo, wi);
        if !self.consistent(wo, wi, o, i) {
            return (0.0, 0.0);
        }
        (
            self.pdf_local(o, i, self.eta_for(wo)),
            self.pdf_local(i, o, self.eta_for(wi)),
        )
    }

    /// The pdf of sampling local direction `i` from `o`; either may be below the
    /// shading plane (both are flipped so that `o` is above).
    fn pdf_local(&self, mut o: Vec3, mut i: Vec3, eta: f32) -> f32 {
        if o.z < 0.0 {
            o.z = -o.z;
            i.z = -i.z;
        }
        let p = self.probs(o.z, eta);
        let base = self.base_pdf(o, i, eta, &p);
        match &self.layers {
            None => base,
            Some(l) => {
                let w = l.weights(o.z, p.total);
                let (coat, sheen) = l.lobe_pdfs(o, i);
                w.base * base + w.coat * coat + w.sheen * sheen
            }
        }
    }

    /// The base's pdf (o.z > 0), its lobe probabilities `p` at `o`.
    fn base_pdf(&self, o: Vec3, i: Vec3, eta: f32, p: &LobeProbs) -> f32 {
        let mut pdf = 0.0;
        if i.z > 0.0 {
            pdf += p.d * i.z * FRAC_1_PI;
            if p.s > 0.0 {
                pdf += p.s
                    * match &self.phong {
                        Some(ph) => ph.pdf(o, i),
                        None => self.ggx.pdf_reflect(o, i),
                    };
            }
        }
        if p.g > 0.0 {
            pdf += p.g * self.glass_pdf(o, i, eta);
        }
        pdf
    }

    /// The microfacet normal that takes `o` to `i` through the rough dielectric
    /// (o.z > 0), with cos θ at it for both and the Fresnel reflectance there; None
    /// where no facet facing `o` does. In f64: at a facet that one direction grazes,
    /// the other lies near the critical angle, where 1 − F is ill-conditioned, and both
    /// orders of the same pair must give the same value.
    #[inline]
    fn glass_normal(&self, o: Vec3, i: Vec3, eta: f32) -> Option<Facet> {
        let refracts = i.z < 0.0 && self.volume;
        // Renormalised: an f32 unit vector's length is off by ~10⁻⁷, which moves a
        // cosine near the critical angle as much as a 10⁻² error in the angle would.
        let (o, i) = (o.as_dvec3().normalize(), i.as_dvec3().normalize());
        let eta64 = eta as f64;
        // A thin wall's transmission is its reflection mirrored below.
        let up = glam::DVec3::new(i.x, i.y, i.z.abs());
        // Refraction's generalised half vector (Walter et al. 2007, eq. 16).
        let h = if refracts { o + eta64 * i } else { o + up };
        let mut h = h.normalize_or_zero();
        if h.z < 0.0 {
            h = -h;
        }
        let oh = o.dot(h);
        // Reflection needs both directions in front of the facet, refraction needs
        // `i` behind it.
        let ok = h != glam::DVec3::ZERO
            && oh > 0.0
            && if refracts {
                i.dot(h) < 0.0
            } else {
                up.dot(h) > 0.0
            };
        ok.then(|| {
            let ih = i.dot(h);
            // In f64 too: the denominator cancels where the two terms meet.
            let denom = ih + oh / eta64;
            Facet {
                h: h.as_vec3(),
                oh: oh as f32,
                fresnel: fresnel::dielectric_f64(oh, eta64) as f32,
                dh_di: if refracts {
                    (ih.abs() / (denom * denom)) as f32
                } else {
                    0.0
                },
            }
        })
    }

    /// Lobe G's pdf (within the lobe) of `i` from `o` (o.z > 0): a visible normal, then
    /// reflection with probability F at it, refraction otherwise.
    fn glass_pdf(&self, o: Vec3, i: Vec3, eta: f32) -> f32 {
        let Some(m) = self.glass_normal(o, i, eta) else {
            return 0.0;
        };
        let (h, oh, f) = (m.h, m.oh, m.fresnel);
        let visible = self.ggx.g1(o) * self.ggx.d(h) * oh / o.z;
        if i.z > 0.0 {
            visible / (4.0 * oh) * f
        } else if self.volume {
            visible * m.dh_di * (1.0 - f)
        } else {
            visible / (4.0 * oh) * (1.0 - f)
        }
    }

    /// Lobe G's value (o.z > 0), the adjoint factor excluded.
    fn glass_eval(&self, o: Vec3, i: Vec3, eta: f32, mode: TransportMode) -> Vec3 {
        let Some(m) = self.glass_normal(o, i, eta) else {
            return Vec3::ZERO;
        };
        let (h, f) = (m.h, m.fresnel);
        let weight = (1.0 - self.metallic) * self.transmission;
        let dg = self.ggx.d(h) * self.ggx.g2(o, i);
        let cos = o.z * i.z.abs();
        if i.z > 0.0 {
            return Vec3::splat(weight * f * dg / (4.0 * cos));
        }
        if !self.volume {
            return self.base * (weight * (1.0 - f) * dg / (4.0 * cos));
        }
        let mut t = weight * (1.0 - f) * dg * m.oh * m.dh_di / cos;
        if mode == TransportMode::Radiance {
            // Radiance is compressed into the smaller solid angle of the denser side.
            t /= eta * eta;
        }
        self.base * t
    }

    /// The value and both pdfs (`wo`→`wi` and `wi`→`wo`) in one pass.
    pub fn eval_pdfs(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Vec3, f32, f32) {
        let (o, i) = self.oriented(wo, wi);
        if !self.consistent(wo, wi, o, i) {
            return (Vec3::ZERO, 0.0, 0.0);
        }
        if self.lambertian {
            let f = self.base * (FRAC_1_PI * self.adjoint_factor(wo, wi, mode));
            let on = if self.base.max_element() > 0.0 {
                FRAC_1_PI
            } else {
                0.0
            };
            return (f, i.z * on, o.z * on);
        }
        let eta = self.eta_for(wo);
        let mut f = self.base_eval(o, i, eta, mode);
        if let Some(l) = &self.layers {
            f = l.combine(o, i, f);
        }
        (
            f * self.adjoint_factor(wo, wi, mode),
            self.pdf_local(o, i, eta),
            self.pdf_local(i, o, self.eta_for(wi)),
        )
    }

    /// The base's non-delta value (o.z > 0), the adjoint factor excluded.
    fn base_eval(&self, o: Vec3, i: Vec3, eta: f32, mode: TransportMode) -> Vec3 {
        if i.z < 0.0 {
            // Transmission: lobe G only.
            return self.glass_eval(o, i, eta, mode);
        }
        if let Some(ph) = &self.phong {
            let mut f = ph.kd * FRAC_1_PI;
            if self.rough {
                f += ph.glossy(o, i);
            }
            if self.rough_glass {
                f += self.glass_eval(o, i, eta, mode);
            }
            return f;
        }
        let m = self.metallic;
        let opaque = (1.0 - m) * (1.0 - self.transmission);
        let h = (o + i).normalize();
        let oh = o.dot(h);
        let fs = fresnel::schlick(self.f0, oh);
        // The specification weighs the diffuse base by 1 − s·F(v·h), which lets a white
        // base reflect slightly more than it receives. Using the larger of the two
        // directional Fresnel terms keeps the BSDF reciprocal and its albedo ≤ 1.
        let f_dir = fresnel::schlick(self.f0, o.z)
            .max_element()
            .max(fresnel::schlick(self.f0, i.z).max_element());
        let mut f = opaque * (1.0 - self.specular * f_dir) * self.base * FRAC_1_PI;
        if self.rough {
            let fm = fresnel::schlick(self.base, oh);
            let dg = self.ggx.d(h) * self.ggx.g2(o, i) / (4.0 * o.z * i.z);
            f += dg * (opaque * self.specular * fs + m * fm);
        }
        if self.rough_glass {
            f += self.glass_eval(o, i, eta, mode);
        }
        f
    }

    pub fn sample(
        &self,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let Some(l) = &self.layers else {
            return self.base_sample(wo, u_lobe, u, mode);
        };
        let mut o = self.frame.to_local(wo);
        let flip = o.z < 0.0;
        if flip {
            o.z = -o.z;
        }
        if o.z == 0.0 {
            return None;
        }
        let w = l.weights(o.z, self.probs(o.z, self.eta_for(wo)).total);
        let unorient = |mut v: Vec3| {
            if flip {
                v.z = -v.z;
            }
            self.frame.to_world(v).normalize()
        };
        // A direction of a non-delta lobe, with the value and pdfs of them all.
        let non_delta = |wi: Vec3, transmitted: bool| {
            let (f, pdf, pdf_rev) = self.eval_pdfs(wo, wi, mode);
            (pdf > 0.0 && f != Vec3::ZERO).then_some(BsdfSample {
                wi,
                f,
                pdf,
                pdf_rev,
                delta: false,
                transmitted,
            })
        };
        if u_lobe < w.coat {
            if l.coat_is_delta() {
                let wi = unorient(Vec3::new(-o.x, -o.y, o.z));
                if wo.dot(self.ng) * wi.dot(self.ng) <= 0.0 {
                    return None;
                }
                let cos_i = wi.dot(self.frame.n).abs();
                // A mirror keeps the cosine: the reverse lobe probability is the same.
                return Some(BsdfSample {
                    wi,
                    f: Vec3::splat(l.coat_mirror_weight(o.z) * self.adjoint_factor(wo, wi, mode))
                        / cos_i,
                    pdf: w.coat,
                    pdf_rev: w.coat,
                    delta: true,
                    transmitted: false,
                });
            }
            let i = l.sample_coat(o, u);
            return if i.z > 0.0 {
                non_delta(unorient(i), false)
            } else {
                None
            };
        }
        if u_lobe < w.coat + w.sheen {
            return non_delta(unorient(cosine_hemisphere(u)), false);
        }
        if w.base <= 0.0 {
            return None;
        }
        let u_base = ((u_lobe - w.coat - w.sheen) / w.base).clamp(0.0, 1.0 - f32::EPSILON);
        let s = self.base_sample(wo, u_base, u, mode)?;
        if !s.delta {
            // Already valued and weighed by `eval_pdfs`, layers included.
            return Some(s);
        }
        // A delta lobe of the base, through the layers.
        let ci = s.wi.dot(self.frame.n).abs();
        let w_rev = l.weights(ci, self.probs(ci, self.eta_for(s.wi)).total);
        Some(BsdfSample {
            f: s.f * l.pass(o.z, ci),
            pdf: s.pdf * w.base,
            pdf_rev: s.pdf_rev * w_rev.base,
            ..s
        })
    }

    /// Sampling of the base alone (no layers).
    fn base_sample(
        &self,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let mut o = self.frame.to_local(wo);
        let flip = o.z < 0.0;
        if flip {
            o.z = -o.z;
        }
        if o.z == 0.0 {
            return None;
        }
        let eta = self.eta_for(wo);
        let p = self.probs(o.z, eta);
        let unorient = |mut v: Vec3| {
            if flip {
                v.z = -v.z;
            }
            self.frame.to_world(v).normalize()
        };
        // A sampled direction of a non-delta lobe (local `i`), with the value and
        // densities of all non-delta lobes there (one-sample MIS over the lobes).
        let non_delta = |i: Vec3| {
            let wi = unorient(i);
            let (f, pdf, pdf_rev) = self.eval_pdfs(wo, wi, mode);
            (pdf > 0.0 && f != Vec3::ZERO).then_some(BsdfSample {
                wi,
                f,
                pdf,
                pdf_rev,
                delta: false,
                transmitted: i.z < 0.0,
            })
        };
        if u_lobe < p.d + p.s {
            let i = if u_lobe < p.d {
                cosine_hemisphere(u)
            } else if let Some(ph) = &self.phong {
                ph.sample(o, u)
            } else {
                let h = self.ggx.sample_visible_normal(o, u);
                2.0 * o.dot(h) * h - o
            };
            if i.z <= 0.0 {
                return None;
            }
            return non_delta(i);
        }
        if u_lobe < p.d + p.s + p.g {
            // Lobe G: a visible facet, then reflection with its Fresnel probability.
            let h = self.ggx.sample_visible_normal(o, u);
            let oh = o.dot(h);
            let u_rt = ((u_lobe - p.d - p.s) / p.g).clamp(0.0, 1.0);
            let reflected = 2.0 * oh * h - o;
            // A facet can send a direction to the wrong side of the macrosurface:
            // no sample (the pdf counts only directions on their lobe's side).
            let reflect = u_rt < fresnel::dielectric(oh, eta);
            let i = if self.volume && !reflect {
                fresnel::refract(o, h, eta).filter(|i| i.z < 0.0)?
            } else if reflected.z <= 0.0 {
                return None;
            } else if reflect {
                reflected
            } else {
                Vec3::new(reflected.x, reflected.y, -reflected.z)
            };
            return non_delta(i);
        }
        let m = self.metallic;
        let t = self.transmission;
        let fe = if t > 0.0 {
            fresnel::dielectric(o.z, eta)
        } else {
            0.0
        };
        if u_lobe < p.d + p.s + p.g + p.r {
            let i = Vec3::new(-o.x, -o.y, o.z);
            let wi = unorient(i);
            if wo.dot(self.ng) * wi.dot(self.ng) <= 0.0 {
                return None;
            }
            let mut weight = (1.0 - m) * t * fe * Vec3::ONE;
            if let (Some(ph), false) = (&self.phong, self.rough) {
                // Phong's mirror limit: ks, without Fresnel.
                weight += ph.ks;
            } else if !self.rough {
                let opaque = (1.0 - m) * (1.0 - t);
                weight += opaque * self.specular * fresnel::schlick(self.f0, o.z)
                    + m * fresnel::schlick(self.base, o.z);
            }
            let cos_i = wi.dot(self.frame.n).abs();
            let pdf_rev = self.probs(i.z, self.eta_for(wi)).r;
            return Some(BsdfSample {
                wi,
                f: weight * self.adjoint_factor(wo, wi, mode) / cos_i,
                pdf: p.r,
                pdf_rev,
                delta: true,
                transmitted: false,
            });
        }
        if p.t <= 0.0 {
            return None;
        }
        let (i, radiance_scale) = if self.volume {
            let i = fresnel::refract(o, Vec3::Z, eta)?;
            (i, 1.0 / (eta * eta))
        } else {
            (-o, 1.0)
        };
        let wi = unorient(i);
        if wo.dot(self.ng) * wi.dot(self.ng) >= 0.0 {
            return None;
        }
        let mut weight = (1.0 - m) * t * (1.0 - fe) * self.base;
        if mode == TransportMode::Radiance {
            weight *= radiance_scale;
        }
        let cos_i = wi.dot(self.frame.n).abs();
        let pdf_rev = self.probs(-i.z, self.eta_for(wi)).t;
        Some(BsdfSample {
            wi,
            f: weight * self.adjoint_factor(wo, wi, mode) / cos_i,
            pdf: p.t,
            pdf_rev,
            delta: true,
            transmitted: true,
        })
    }
}

#[cfg(test)]
mod tests;
