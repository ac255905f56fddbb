//! The layers glTF puts over the core BRDF: `KHR_materials_sheen` (the "Charlie"
//! sheen distribution with Estevez & Kulla's 2017 visibility, as the extension
//! specifies) and over that `KHR_materials_clearcoat` (a GGX dielectric coat, f0 = 0.04,
//! i.e. ior 1.5).
//!
//! Each layer reflects by its own lobe and passes on what it does not reflect. The
//! specifications weigh the layers below by `1 − layer·F(v·h)` (coat) and
//! `1 − max(sheenColor)·E(·)` (sheen). Here both use the layer's tabulated directional
//! albedo `E`, the larger of its values at the two directions: the result is reciprocal
//! (symmetric in the two directions) and its albedo never exceeds 1, since a layer
//! reflecting `c·E(o)` passes on at most `1 − c·E(o)` (the sheen specification's own
//! scaling; for the coat it replaces the Fresnel factor, which a rough coat's albedo
//! exceeds at normal incidence).
//!
//! The sheen is in the local frame of the shading normal, the coat in its own (the
//! same one unless the coat has its own normal, see `Bsdf::with_coat_normal`).

use glam::Vec3A;
use std::f32::consts::{FRAC_1_PI, PI};
use std::sync::OnceLock;

use super::fresnel;
use super::microfacet::Ggx;
use super::DELTA_ALPHA;

/// The coat's normal-incidence reflectance (ior 1.5, as the extension fixes it).
pub const COAT_F0: f32 = 0.04;

/// Sheen roughness is clamped to this: below it the Charlie distribution's
/// `sin^(1/α)` is a spike at grazing half vectors that no table resolves, and its
/// albedo is already below 10⁻² everywhere but at grazing views.
pub const MIN_SHEEN_ROUGHNESS: f32 = 0.07;

#[derive(Clone, Copy, Debug)]
pub struct Sheen {
    pub color: Vec3A,
    /// Sheen roughness (α = roughness²), clamped to [MIN_SHEEN_ROUGHNESS, 1].
    pub roughness: f32,
}

#[derive(Clone, Copy, Debug)]
pub struct Coat {
    /// `clearcoatFactor`.
    pub weight: f32,
    /// `clearcoatRoughness`; below the delta threshold the coat is a mirror.
    pub roughness: f32,
}

/// The lobe probabilities of the three parts for one outgoing direction.
#[derive(Clone, Copy, Debug, Default)]
pub struct LayerWeights {
    pub coat: f32,
    pub sheen: f32,
    pub base: f32,
}

#[derive(Clone, Copy, Debug)]
pub struct Layers {
    sheen: Option<Sheen>,
    sheen_alpha: f32,
    sheen_max: f32,
    coat: Option<Coat>,
    coat_ggx: Ggx,
    coat_delta: bool,
}

impl Sheen {
    fn alpha(&self) -> f32 {
        let r = self.roughness.clamp(MIN_SHEEN_ROUGHNESS, 1.0);
        r * r
    }
}

/// The Charlie distribution D(h) = (2 + 1/α)·sin^(1/α)θh / 2π (normalised so that
/// ∫D cos θh dω = 1).
#[inline]
pub fn charlie_d(alpha: f32, cos_h: f32) -> f32 {
    let inv = 1.0 / alpha;
    let sin2 = (1.0 - cos_h * cos_h).max(0.0);
    (2.0 + inv) * sin2.powf(0.5 * inv) * (0.5 * FRAC_1_PI)
}

/// Estevez & Kulla's fitted exponent of Λ, interpolated in (1 − α)².
#[inline]
fn sheen_l(x: f32, alpha: f32) -> f32 {
    let t = (1.0 - alpha) * (1.0 - alpha);
    let mix = |at1: f32, at0: f32| at1 * (1.0 - t) + at0 * t;
    let a = mix(21.5473, 25.3245);
    let b = mix(3.82987, 3.32435);
    let c = mix(0.19823, 0.16801);
    let d = mix(-1.97760, -1.27393);
    let e = mix(-4.32054, -4.85967);
    a / (1.0 + b * x.powf(c)) + d * x + e
}

#[inline]
fn sheen_lambda(cos: f32, alpha: f32) -> f32 {
    if cos < 0.5 {
        sheen_l(cos, alpha).exp()
    } else {
        (2.0 * sheen_l(0.5, alpha) - sheen_l(1.0 - cos, alpha)).exp()
    }
}

/// The white sheen lobe's value as the extension defines it, o.z > 0 and i.z > 0.
/// Below roughness ≈ 0.3 its albedo exceeds 1 at grazing views (2.5 at cos θ = 0.01
/// for roughness 0.07): `Layers` divides it by its larger directional albedo there.
#[inline]
fn sheen_value(alpha: f32, o: Vec3A, i: Vec3A) -> f32 {
    let h = (o + i).normalize_or_zero();
    if h == Vec3A::ZERO {
        return 0.0;
    }
    let g = 1.0 / (1.0 + sheen_lambda(o.z, alpha) + sheen_lambda(i.z, alpha));
    let v = charlie_d(alpha, h.z) * g / (4.0 * o.z * i.z);
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// The white coat lobe's value (GGX, Schlick Fresnel at the half vector).
#[inline]
fn coat_value(ggx: &Ggx, o: Vec3A, i: Vec3A) -> f32 {
    let h = (o + i).normalize_or_zero();
    if h == Vec3A::ZERO {
        return 0.0;
    }
    let f = fresnel::schlick(Vec3A::splat(COAT_F0), o.dot(h)).x;
    f * ggx.d(h) * ggx.g2(o, i) / (4.0 * o.z * i.z)
}

/// A directional-albedo table E(cos θ, roughness) on a grid regular in √cos θ and in
/// √roughness (the albedos change fastest at grazing and for smooth layers), read
/// with bilinear interpolation.
struct AlbedoTable {
    values: Vec<f32>,
}

const TABLE_COS: usize = 64;
const TABLE_ROUGH: usize = 48;
/// The quadrature resolution of each table entry (about 0.1 s per table on 2 cores).
const TABLE_QUADRATURE: usize = 48;

impl AlbedoTable {
    fn build(f: impl Fn(f32, f32) -> f32 + Sync) -> AlbedoTable {
        use rayon::prelude::*;
        let values = (0..TABLE_COS * TABLE_ROUGH)
            .into_par_iter()
            .map(|k| {
                let (r, c) = (k / TABLE_COS, k % TABLE_COS);
                let x = c as f32 / (TABLE_COS - 1) as f32;
                let cos = (x * x).max(1e-5);
                let y = r as f32 / (TABLE_ROUGH - 1) as f32;
                let rough = y * y;
                f(cos, rough)
            })
            .collect();
        AlbedoTable { values }
    }

    fn lookup(&self, cos: f32, rough: f32) -> f32 {
        let x = cos.clamp(0.0, 1.0).sqrt() * (TABLE_COS - 1) as f32;
        let y = rough.clamp(0.0, 1.0).sqrt() * (TABLE_ROUGH - 1) as f32;
        let (x0, y0) = (
            (x as usize).min(TABLE_COS - 2),
            (y as usize).min(TABLE_ROUGH - 2),
        );
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let at = |xi: usize, yi: usize| self.values[yi * TABLE_COS + xi];
        let a = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let b = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        a * (1.0 - fy) + b * fy
    }
}

fn dir(cos: f32, phi: f32) -> Vec3A {
    let s = (1.0 - cos * cos).max(0.0).sqrt();
    Vec3A::new(s * phi.cos(), s * phi.sin(), cos)
}

/// The white sheen lobe's albedo ∫ f cos θi dωi, by midpoint quadrature in (θi, φi)
/// on a 2n × n grid over the half sphere φ ∈ [0, π] (the lobe is symmetric about
/// the plane of `o`).
pub fn sheen_albedo_quadrature(cos_o: f32, roughness: f32, n: usize) -> f32 {
    let alpha = Sheen {
        color: Vec3A::ONE,
        roughness,
    }
    .alpha();
    let o = dir(cos_o, 0.0);
    let (nt, np) = (2 * n, n);
    let mut sum = 0.0f64;
    for a in 0..nt {
        let theta = (a as f32 + 0.5) / nt as f32 * 0.5 * PI;
        let (s, c) = theta.sin_cos();
        for b in 0..np {
            let phi = (b as f32 + 0.5) / np as f32 * PI;
            let i = Vec3A::new(s * phi.cos(), s * phi.sin(), c);
            sum += (sheen_value(alpha, o, i) * c * s) as f64;
        }
    }
    (sum * 2.0 * (0.5 * PI as f64 / nt as f64) * (PI as f64 / np as f64)) as f32
}

/// The white coat lobe's albedo, by an n × n midpoint grid over its visible normals:
/// E = ∫ F(o·h)·G2/G1 dD_o(h). The integrand is continuous (G2 vanishes where the
/// reflection reaches the horizon), so the grid converges fast.
pub fn coat_albedo_quadrature(cos_o: f32, roughness: f32, n: usize) -> f32 {
    let ggx = Ggx {
        alpha: (roughness * roughness).max(DELTA_ALPHA),
    };
    let o = dir(cos_o, 0.0);
    let mut sum = 0.0f64;
    for a in 0..n {
        for b in 0..n {
            let u = glam::Vec2::new((a as f32 + 0.5) / n as f32, (b as f32 + 0.5) / n as f32);
            let h = ggx.sample_visible_normal(o, u);
            let i = 2.0 * o.dot(h) * h - o;
            if i.z <= 0.0 {
                continue;
            }
            let f = fresnel::schlick(Vec3A::splat(COAT_F0), o.dot(h)).x;
            sum += (f * ggx.g2(o, i) / ggx.g1(o)) as f64;
        }
    }
    (sum / (n * n) as f64) as f32
}

fn sheen_table() -> &'static AlbedoTable {
    static TABLE: OnceLock<AlbedoTable> = OnceLock::new();
    TABLE.get_or_init(|| AlbedoTable::build(|c, r| sheen_albedo_quadrature(c, r, TABLE_QUADRATURE)))
}

fn coat_table() -> &'static AlbedoTable {
    static TABLE: OnceLock<AlbedoTable> = OnceLock::new();
    TABLE.get_or_init(|| AlbedoTable::build(|c, r| coat_albedo_quadrature(c, r, TABLE_QUADRATURE)))
}

impl Layers {
    /// None when neither layer is present (zero sheen colour, zero coat weight).
    pub fn new(sheen: Option<Sheen>, coat: Option<Coat>) -> Option<Layers> {
        let sheen = sheen.filter(|s| s.color.max_element() > 0.0);
        let coat = coat.filter(|c| c.weight > 0.0);
        if sheen.is_none() && coat.is_none() {
            return None;
        }
        let coat_alpha = coat.map_or(1.0, |c| c.roughness * c.roughness);
        Some(Layers {
            sheen,
            sheen_alpha: sheen.map_or(1.0, |s| s.alpha()),
            sheen_max: sheen.map_or(0.0, |s| s.color.max_element().min(1.0)),
            coat,
            coat_ggx: Ggx {
                alpha: coat_alpha.max(DELTA_ALPHA),
            },
            coat_delta: coat_alpha < DELTA_ALPHA,
        })
    }

    /// The coat's weighted albedo c·E_c at a cosine (exact Schlick for a mirror coat).
    #[inline]
    pub fn coat_albedo(&self, cos: f32) -> f32 {
        match &self.coat {
            None => 0.0,
            Some(c) if self.coat_delta => c.weight * fresnel::schlick(Vec3A::splat(COAT_F0), cos).x,
            Some(c) => c.weight * coat_table().lookup(cos, c.roughness),
        }
    }

    /// The white sheen lobe's albedo E_s at a cosine, as the extension defines it.
    #[inline]
    fn sheen_e(&self, cos: f32) -> f32 {
        self.sheen
            .map_or(0.0, |s| sheen_table().lookup(cos, s.roughness))
    }

    /// max(sheenColor) times the albedo of the lobe as rendered, divided by
    /// max(1, E_s(o), E_s(i)), which is at most min(1, E_s).
    #[inline]
    fn sheen_albedo(&self, cos: f32) -> f32 {
        self.sheen_max * self.sheen_e(cos).min(1.0)
    }

    #[inline]
    fn sheen_pass(&self, co: f32, ci: f32) -> f32 {
        1.0 - self.sheen_albedo(co).max(self.sheen_albedo(ci))
    }

    /// The layered value from the base's value `base` between `o` (o.z > 0) and `i`
    /// (below the plane for a transmission, which only the base does), the coat in
    /// the same frame.
    pub fn combine(&self, o: Vec3A, i: Vec3A, base: Vec3A) -> Vec3A {
        let (co, ci) = (o.z, i.z.abs());
        Vec3A::splat(self.coat_lobe(o, i))
            + self.under(o, i, base, self.coat_albedo(co), self.coat_albedo(ci))
    }

    /// The rough coat's own lobe, c·f_coat, between `o` and `i` in the coat's frame
    /// (zero unless both are above it).
    pub fn coat_lobe(&self, o: Vec3A, i: Vec3A) -> f32 {
        match &self.coat {
            Some(c) if !self.coat_delta && o.z > 0.0 && i.z > 0.0 => {
                c.weight * coat_value(&self.coat_ggx, o, i)
            }
            _ => 0.0,
        }
    }

    /// The base's value `base` with the sheen over it, times what the coat passes on:
    /// `1 − max(eco, eci)`, the coat's weighted albedos at the two directions (the
    /// coat's reflection from either is at most that).
    pub fn under(&self, o: Vec3A, i: Vec3A, base: Vec3A, eco: f32, eci: f32) -> Vec3A {
        let (co, ci) = (o.z, i.z.abs());
        let mut under = base * self.sheen_pass(co, ci);
        if i.z > 0.0 {
            if let Some(s) = &self.sheen {
                let norm = 1.0f32.max(self.sheen_e(co)).max(self.sheen_e(ci));
                under += s.color * (sheen_value(self.sheen_alpha, o, i) / norm);
            }
        }
        under * (1.0 - eco.max(eci))
    }

    /// The factor a delta lobe of the base keeps between two directions of shading
    /// cosines `co`, `ci` and weighted coat albedos `eco`, `eci`.
    pub fn pass(&self, co: f32, ci: f32, eco: f32, eci: f32) -> f32 {
        (1.0 - eco.max(eci)) * self.sheen_pass(co, ci)
    }

    /// Lobe probabilities for an outgoing direction of shading cosine `co` and
    /// weighted coat albedo `coat`, from each part's albedo estimate (`base_albedo`
    /// the base's own lobe-weight sum).
    pub fn weights(&self, co: f32, coat: f32, base_albedo: f32) -> LayerWeights {
        let sheen = (1.0 - coat)
            * self
                .sheen
                .map_or(0.0, |s| super::mean(s.color) * self.sheen_e(co).min(1.0));
        let base = (1.0 - coat) * (1.0 - self.sheen_albedo(co)) * base_albedo;
        let sum = coat + sheen + base;
        if !(sum > 0.0 && sum.is_finite()) {
            return LayerWeights::default();
        }
        LayerWeights {
            coat: coat / sum,
            sheen: sheen / sum,
            base: base / sum,
        }
    }

    /// The rough coat's pdf within its lobe, in its frame (o.z > 0).
    pub fn coat_pdf(&self, o: Vec3A, i: Vec3A) -> f32 {
        if i.z > 0.0 && self.has_rough_coat() {
            self.coat_ggx.pdf_reflect(o, i)
        } else {
            0.0
        }
    }

    /// The sheen's pdf within its lobe (cosine-weighted, o.z > 0).
    pub fn sheen_pdf(&self, i: Vec3A) -> f32 {
        i.z.max(0.0) * FRAC_1_PI
    }

    /// A direction from the coat's visible normals (rough coat, o.z > 0).
    pub fn sample_coat(&self, o: Vec3A, u: glam::Vec2) -> Vec3A {
        let h = self.coat_ggx.sample_visible_normal(o, u);
        2.0 * o.dot(h) * h - o
    }

    pub fn coat_is_delta(&self) -> bool {
        self.coat.is_some() && self.coat_delta
    }

    pub fn has_sheen(&self) -> bool {
        self.sheen.is_some()
    }

    pub fn has_rough_coat(&self) -> bool {
        self.coat.is_some() && !self.coat_delta
    }

    pub fn has_coat(&self) -> bool {
        self.coat.is_some()
    }

    /// The coat's GGX α (for the specularity W).
    pub fn coat_alpha(&self) -> f32 {
        self.coat_ggx.alpha
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tables' interpolated values against direct quadrature between the nodes,
    /// where interpolation errs most, for cos θ ≥ 10⁻³ (below it the quadrature itself
    /// does not resolve the lobes). Relative to max(E, 0.05); the coat's error moves the
    /// white furnace most (`bsdf::tests::layered_white_furnace`), the sheen's only the
    /// small sheen lobe's normalisation.
    #[test]
    fn albedo_tables_interpolate_their_quadrature() {
        let (mut sheen, mut coat): (f32, f32) = (0.0, 0.0);
        for k in 0..200 {
            // Squared: as many grazing cosines as the table has nodes there.
            let t = ((k * 37 % 200) as f32 + 0.5) / 200.0;
            let cos = (t * t).max(1e-3);
            let rough =
                MIN_SHEEN_ROUGHNESS + (1.0 - MIN_SHEEN_ROUGHNESS) * ((k % 20) as f32 + 0.5) / 20.0;
            let rel = |table: f32, exact: f32| (table - exact).abs() / exact.max(0.05);
            sheen = sheen.max(rel(
                sheen_table().lookup(cos, rough),
                sheen_albedo_quadrature(cos, rough, TABLE_QUADRATURE),
            ));
            coat = coat.max(rel(
                coat_table().lookup(cos, rough),
                coat_albedo_quadrature(cos, rough, TABLE_QUADRATURE),
            ));
        }
        assert!(
            sheen < 2e-2 && coat < 5e-3,
            "table errors: sheen {sheen}, coat {coat}"
        );
    }

    /// The Charlie distribution is normalised: ∫ D(h) cos θh dω = 1.
    #[test]
    fn charlie_distribution_is_normalised() {
        for alpha in [0.005f32, 0.1, 0.5, 1.0] {
            let n = 20000;
            let mut sum = 0.0f64;
            for k in 0..n {
                let theta = (k as f64 + 0.5) / n as f64 * 0.5 * std::f64::consts::PI;
                let d = charlie_d(alpha, theta.cos() as f32) as f64;
                sum += d * theta.cos() * theta.sin() * 2.0 * std::f64::consts::PI;
            }
            sum *= 0.5 * std::f64::consts::PI / n as f64;
            assert!((sum - 1.0).abs() < 1e-3, "alpha {alpha}: {sum}");
        }
    }
}
