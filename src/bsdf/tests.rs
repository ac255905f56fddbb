//! Statistical tests of every lobe: chi-square of sampled directions against the pdf,
//! pdf normalisation, reciprocity, energy, and the delta limits.

use super::*;
use crate::stats::chi_square_test;
use std::f32::consts::PI;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn v2(&mut self) -> Vec2 {
        Vec2::new(self.next(), self.next())
    }
}

fn params(base: f32, metallic: f32, roughness: f32, specular: f32) -> BsdfParams {
    BsdfParams {
        metallic,
        roughness,
        specular,
        ..BsdfParams::plain(Vec3A::splat(base))
    }
}

/// Rough materials whose every lobe is non-delta.
fn rough_materials() -> Vec<(&'static str, BsdfParams)> {
    vec![
        ("lambertian", params(0.8, 0.0, 1.0, 0.0)),
        ("plastic rough 0.5", params(0.5, 0.0, 0.5, 1.0)),
        ("plastic rough 0.7", params(0.9, 0.0, 0.7, 1.0)),
        ("metal rough 0.5", params(0.9, 1.0, 0.5, 1.0)),
        ("half metal rough 0.6", params(0.7, 0.5, 0.6, 1.0)),
        ("phong plastic n = 30", phong(0.7, 0.0, 0.5)),
        ("phong metal n = 10.5", phong(0.9, 1.0, 0.63)),
        ("phong broad n = 1.05", phong(0.8, 0.3, 0.9)),
        (
            "sheen 0.5 over diffuse",
            sheen(params(0.8, 0.0, 1.0, 0.0), 0.9, 0.5),
        ),
        (
            "sheen 0.1 over plastic",
            sheen(params(0.5, 0.0, 0.6, 1.0), 0.8, 0.1),
        ),
        (
            "rough coat over plastic",
            coat(params(0.7, 0.0, 0.8, 1.0), 1.0, 0.3),
        ),
        (
            "half coat, sheen, metal",
            coat(sheen(params(0.9, 1.0, 0.5, 1.0), 0.6, 0.8), 0.5, 0.5),
        ),
    ]
}

/// `p` with a white-ish `KHR_materials_sheen` layer (colour `c`, its roughness).
fn sheen(p: BsdfParams, c: f32, roughness: f32) -> BsdfParams {
    BsdfParams {
        sheen_color: Vec3A::new(c, 0.9 * c, 0.8 * c),
        sheen_roughness: roughness,
        ..p
    }
}

/// `p` under a `KHR_materials_clearcoat` of weight `c` and its roughness.
fn coat(p: BsdfParams, c: f32, roughness: f32) -> BsdfParams {
    BsdfParams {
        clearcoat: c,
        clearcoat_roughness: roughness,
        ..p
    }
}

/// `--brdf phong` over the same glTF parameters (specular 1).
fn phong(base: f32, metallic: f32, roughness: f32) -> BsdfParams {
    BsdfParams {
        phong: true,
        ..params(base, metallic, roughness, 1.0)
    }
}

/// Rough transmitting materials (lobe G): glass bounding a volume, a thin wall, and
/// a half-transmitting tinted plastic.
fn rough_glass_materials() -> Vec<(&'static str, BsdfParams)> {
    let glass = |roughness: f32, volume: bool, transmission: f32, base: f32| BsdfParams {
        transmission,
        volume,
        ..params(base, 0.0, roughness, 1.0)
    };
    vec![
        ("rough glass 0.5", glass(0.5, true, 1.0, 1.0)),
        ("rough glass 0.3", glass(0.3, true, 1.0, 0.9)),
        ("rough thin wall 0.4", glass(0.4, false, 1.0, 1.0)),
        ("half-transmitting plastic 0.6", glass(0.6, true, 0.5, 0.7)),
    ]
}

/// Outgoing cosines to test rough glass at: from outside and from inside.
const GLASS_COS: [f32; 5] = [0.9, 0.4, 0.1, -0.5, -0.95];

fn dir(cos_theta: f32, phi: f32) -> Vec3A {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3A::new(s * phi.cos(), s * phi.sin(), cos_theta)
}

#[test]
fn sampled_directions_follow_the_pdf_chi_square() {
    let mut cases: Vec<(&str, BsdfParams, f32)> = Vec::new();
    for (name, p) in rough_materials() {
        for cos_o in [0.9f32, 0.4, 0.1] {
            cases.push((name, p, cos_o));
        }
    }
    for (name, p) in rough_glass_materials() {
        for cos_o in GLASS_COS {
            cases.push((name, p, cos_o));
        }
    }
    for (name, p, cos_o) in cases {
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        check_sampling(&format!("{name}, cos_o {cos_o}"), &bsdf, dir(cos_o, 0.7));
    }
}

/// A million samples from `wo` against the pdf, in 20 × 40 bins of (cos θ, φ) over
/// the sphere; each sample's value and pdf must be what `eval` and `pdf` give.
fn check_sampling(what: &str, bsdf: &Bsdf, wo: Vec3A) {
    let (nc, np) = (20usize, 40usize);
    let mut rng = Lcg(17);
    let n = 1_000_000;
    let mut hist = vec![0.0f64; nc * np];
    for _ in 0..n {
        if let Some(s) = bsdf.sample(wo, rng.next(), rng.v2(), TransportMode::Radiance) {
            let c = ((s.wi.z + 1.0) * 0.5 * nc as f32) as usize;
            let phi = s.wi.y.atan2(s.wi.x).rem_euclid(2.0 * PI);
            let k = ((phi / (2.0 * PI)) * np as f32) as usize;
            hist[c.min(nc - 1) * np + k.min(np - 1)] += 1.0;
            assert!(!s.delta);
            // The sample's value and pdf are those eval and pdf give.
            let f = bsdf.eval(wo, s.wi, TransportMode::Radiance);
            assert!((f - s.f).abs().max_element() <= 1e-4 * f.max_element().max(1.0));
            assert!((bsdf.pdf(wo, s.wi) - s.pdf).abs() <= 1e-4 * s.pdf.max(1.0));
        }
    }
    // Expected counts: midpoint quadrature of the pdf over each bin.
    let sub = 16;
    let mut expected = vec![0.0f64; nc * np];
    for c in 0..nc {
        for k in 0..np {
            let mut sum = 0.0f64;
            for a in 0..sub {
                for b in 0..sub {
                    let ct = -1.0 + 2.0 * (c as f32 + (a as f32 + 0.5) / sub as f32) / nc as f32;
                    let ph = 2.0 * PI * (k as f32 + (b as f32 + 0.5) / sub as f32) / np as f32;
                    sum += bsdf.pdf(wo, dir(ct, ph)) as f64;
                }
            }
            let area = (2.0 / nc as f64) * (2.0 * std::f64::consts::PI / np as f64);
            expected[c * np + k] = sum / (sub * sub) as f64 * area * n as f64;
        }
    }
    let pval = chi_square_test(&hist, &expected, 5.0);
    assert!(pval > 1e-4, "{what}: chi-square p = {pval}");
}

#[test]
fn pdfs_integrate_to_at_most_one() {
    let mut rng = Lcg(5);
    let glass = rough_glass_materials();
    for (name, p) in rough_materials().into_iter().chain(glass) {
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        let cosines: &[f32] = if p.transmission > 0.0 {
            &[0.95, 0.5, 0.05, -0.5, -0.95]
        } else {
            &[0.95, 0.5, 0.05]
        };
        for &cos_o in cosines {
            let wo = dir(cos_o, 0.0);
            // Uniform sphere sampling estimate of ∫ pdf dω.
            let n = 400_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let w = crate::sampling::uniform_sphere(rng.v2());
                let x = bsdf.pdf(wo, w) as f64 * 4.0 * std::f64::consts::PI;
                sum += x;
                sum2 += x * x;
            }
            let integral = sum / n as f64;
            // Narrow lobes make the uniform estimate noisy: judge it by its own error.
            let se = ((sum2 / n as f64 - integral * integral).max(0.0) / n as f64).sqrt();
            assert!(
                integral <= 1.0 + 4.0 * se + 1e-3,
                "{name}: ∫pdf = {integral} ± {se}"
            );
            assert!(
                integral > 0.5,
                "{name}: ∫pdf = {integral}, sampling loses too much"
            );
        }
    }
}

/// Over 20 000 random pairs (a, b): `f(a → b)` in `mode_ab` equals `f(b → a)` in
/// radiance transport. Returns how many pairs transmit with a nonzero value.
fn pairs_agree(name: &str, bsdf: &Bsdf, mode_ab: TransportMode, seed: u64) -> usize {
    let mut rng = Lcg(seed);
    let mut transmitted = 0;
    for _ in 0..20_000 {
        let a = crate::sampling::uniform_sphere(rng.v2());
        let b = crate::sampling::uniform_sphere(rng.v2());
        let fab = bsdf.eval(a, b, mode_ab);
        let fba = bsdf.eval(b, a, TransportMode::Radiance);
        assert!(
            (fab - fba).abs().max_element() <= 1e-4 * fab.max_element().max(1e-3),
            "{name}: {a} → {b}: {fab} vs {fba}"
        );
        if a.z * b.z < 0.0 && fab != Vec3A::ZERO {
            transmitted += 1;
        }
    }
    transmitted
}

#[test]
fn reciprocity() {
    for (name, p) in rough_materials() {
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        pairs_agree(name, &bsdf, TransportMode::Radiance, 9);
    }
}

/// The adjoint BSDF: what a light walk evaluates from `a` to `b` is what an eye walk
/// evaluates from `b` to `a`. For reflection that is plain reciprocity; for rough
/// refraction it checks the 1/η² of radiance against Walter's generalised half vector
/// (f_t(a→b)/η_b² = f_t(b→a)/η_a²).
#[test]
fn importance_transport_is_the_adjoint_of_radiance_transport() {
    let glass = rough_glass_materials();
    for (name, p) in rough_materials().into_iter().chain(glass) {
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        let transmitted = pairs_agree(name, &bsdf, TransportMode::Importance, 19);
        if p.transmission > 0.0 {
            assert!(
                transmitted > 1000,
                "{name}: {transmitted} transmitting pairs"
            );
        }
    }
}

/// The albedo seen from `wo` (of the largest channel), by 200 000 samples of the BSDF:
/// its mean and standard error.
fn albedo(bsdf: &Bsdf, wo: Vec3A, mode: TransportMode, rng: &mut Lcg) -> (f64, f64) {
    let n = 200_000;
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        // The cosine the integrators multiply by: at the shading normal.
        let w = match bsdf.sample(wo, rng.next(), rng.v2(), mode) {
            Some(smp) => (smp.f * smp.wi.dot(bsdf.frame.n).abs() / smp.pdf).max_element() as f64,
            None => 0.0,
        };
        s += w;
        s2 += w * w;
    }
    let mean = s / n as f64;
    (
        mean,
        ((s2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt(),
    )
}

/// White rough glass returns every bit of energy from every view, outside and
/// inside, as a volume and a thin wall (importance transport, which carries no 1/η²):
/// single scattering plus the lobe of what it misses, within 4 standard errors and the
/// tables' accuracy (`glass_albedo`'s test); tinted or part-opaque, at most 1.
#[test]
fn rough_glass_albedo_is_one_when_white() {
    let mut rng = Lcg(23);
    let mut materials = rough_glass_materials();
    let white = |roughness: f32, volume: bool, ior: f32| BsdfParams {
        transmission: 1.0,
        volume,
        ior,
        ..params(1.0, 0.0, roughness, 1.0)
    };
    materials.push(("white rough glass 1.0", white(1.0, true, 1.5)));
    materials.push(("white rough glass 0.1", white(0.1, true, 1.5)));
    materials.push(("white rough glass 0.7, ior 2.4", white(0.7, true, 2.4)));
    materials.push(("white rough thin wall 0.9", white(0.9, false, 1.5)));
    for (name, p) in materials {
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        let white = p.base_color.x == 1.0 && p.transmission == 1.0;
        for cos_o in GLASS_COS {
            let (mean, se) = albedo(&bsdf, dir(cos_o, 0.3), TransportMode::Importance, &mut rng);
            eprintln!("{name} cos {cos_o}: albedo {mean:.4} ± {se:.4}");
            let bound = 4.0 * se + 2e-3;
            assert!(
                mean <= 1.0 + bound,
                "{name} cos {cos_o}: albedo {mean} ± {se}"
            );
            if white {
                assert!(
                    mean >= 1.0 - bound,
                    "{name} cos {cos_o}: albedo {mean} ± {se}"
                );
            }
        }
    }
}

#[test]
fn albedo_never_exceeds_one() {
    // Estimated by importance sampling; the bound allows 4 standard errors of noise.
    let mut rng = Lcg(11);
    let mut materials = rough_materials();
    materials.push(("white plastic 0.3", params(1.0, 0.0, 0.3, 1.0)));
    materials.push(("white metal 0.3", params(1.0, 1.0, 0.3, 1.0)));
    for (name, p) in materials {
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        for cos_o in [1.0f32, 0.7, 0.3, 0.05] {
            let (mean, se) = albedo(&bsdf, dir(cos_o, 0.3), TransportMode::Radiance, &mut rng);
            assert!(
                mean <= 1.0 + 4.0 * se + 1e-6,
                "{name} cos {cos_o}: albedo {mean} ± {se}"
            );
        }
    }
}

#[test]
fn lambertian_limit_is_exact() {
    let bsdf = Bsdf::new(&params(0.6, 0.0, 1.0, 0.0), Vec3A::Z, Vec3A::Z);
    let f = bsdf.eval(dir(0.3, 0.0), dir(0.8, 2.0), TransportMode::Radiance);
    assert!((f - Vec3A::splat(0.6 / PI)).abs().max_element() < 1e-6);
    // Light arriving from below the surface is not reflected up.
    assert_eq!(
        bsdf.eval(dir(0.3, 0.0), dir(-0.8, 2.0), TransportMode::Radiance),
        Vec3A::ZERO
    );
}

#[test]
fn perfect_mirror_is_a_delta_of_weight_one() {
    let bsdf = Bsdf::new(&params(1.0, 1.0, 0.0, 1.0), Vec3A::Z, Vec3A::Z);
    assert!(bsdf.is_delta());
    let wo = dir(0.6, 1.0);
    let s = bsdf
        .sample(wo, 0.5, Vec2::new(0.3, 0.3), TransportMode::Radiance)
        .unwrap();
    assert!(s.delta);
    assert!((s.wi - Vec3A::new(-wo.x, -wo.y, wo.z)).length() < 1e-5);
    let w = s.f * s.wi.z.abs() / s.pdf;
    assert!((w - Vec3A::ONE).abs().max_element() < 1e-5, "{w}");
    assert_eq!(bsdf.eval(wo, s.wi, TransportMode::Radiance), Vec3A::ZERO);
}

#[test]
fn smooth_glass_conserves_energy_and_refracts() {
    let p = BsdfParams {
        transmission: 1.0,
        volume: true,
        roughness: 0.0,
        ..params(1.0, 0.0, 0.0, 1.0)
    };
    let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
    assert!(bsdf.is_delta());
    let mut rng = Lcg(3);
    for cos_o in [0.9f32, 0.5, 0.1] {
        let wo = dir(cos_o, 0.4);
        // Importance transport carries no 1/η²: the expected weight is R + T = 1.
        let n = 100_000;
        let mut sum = 0.0f64;
        let mut transmitted = 0;
        for _ in 0..n {
            let s = bsdf
                .sample(wo, rng.next(), rng.v2(), TransportMode::Importance)
                .unwrap();
            sum += (s.f * s.wi.z.abs() / s.pdf).x as f64;
            if s.transmitted {
                transmitted += 1;
                let sin_t = (1.0 - s.wi.z * s.wi.z).sqrt();
                let sin_o = (1.0 - cos_o * cos_o).sqrt();
                assert!((sin_o - 1.5 * sin_t).abs() < 1e-4);
            }
        }
        assert!((sum / n as f64 - 1.0).abs() < 1e-4, "{}", sum / n as f64);
        let f = fresnel::dielectric(cos_o, 1.5) as f64;
        let frac = transmitted as f64 / n as f64;
        assert!((frac - (1.0 - f)).abs() < 4.0 * (f * (1.0 - f) / n as f64).sqrt() + 1e-9);
    }
    // From inside beyond the critical angle: total internal reflection.
    let wo = dir(-0.3, 0.0);
    for _ in 0..100 {
        let s = bsdf
            .sample(wo, rng.next(), rng.v2(), TransportMode::Radiance)
            .unwrap();
        assert!(!s.transmitted && s.wi.z < 0.0);
    }
}

#[test]
fn shading_normal_never_leaks_through_the_geometric_surface() {
    // Shading normal tilted 60° from the geometric one.
    let ns = Vec3A::new(0.866, 0.0, 0.5);
    let bsdf = Bsdf::new(&params(0.8, 0.0, 1.0, 0.0), ns, Vec3A::Z);
    let mut rng = Lcg(21);
    for _ in 0..10_000 {
        let wo = crate::sampling::uniform_sphere(rng.v2());
        if let Some(s) = bsdf.sample(wo, rng.next(), rng.v2(), TransportMode::Radiance) {
            assert!(
                wo.z * s.wi.z > 0.0,
                "reflection crossed the geometric surface"
            );
        }
    }
}

/// The modified Phong model's value is kd/π + ks·(n + 2)/(2π)·cosⁿα with the mapping
/// of `phong.rs`; its mirror limit reflects ks; a white metal's albedo at normal
/// incidence is the lobe's (n + 2)/(2π)∫cosⁿα cos θ, close to 1 for a narrow lobe.
#[test]
fn phong_follows_its_formula() {
    let p = BsdfParams {
        base_color: Vec3A::new(0.6, 0.4, 0.2),
        metallic: 0.25,
        ..phong(0.5, 0.25, 0.5)
    };
    let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
    let f0 = 0.04f32;
    let kd = 0.75 * p.base_color * (1.0 - f0);
    let ks = 0.25 * p.base_color + Vec3A::splat(0.75 * f0);
    let n = 2.0 / (0.25f32 * 0.25) - 2.0;
    let (wo, wi) = (dir(0.8, 0.0), dir(0.7, 3.0));
    let cos_a = Vec3A::new(-wo.x, -wo.y, wo.z).dot(wi);
    let want = kd / PI + ks * ((n + 2.0) / (2.0 * PI) * cos_a.max(0.0).powf(n));
    let got = bsdf.eval(wo, wi, TransportMode::Radiance);
    assert!((got - want).abs().max_element() < 1e-5, "{got} vs {want}");
    // Near the mirror direction the glossy term dominates.
    let r = Vec3A::new(-wo.x, -wo.y, wo.z);
    let peak = bsdf.eval(wo, r, TransportMode::Radiance);
    let want = kd / PI + ks * ((n + 2.0) / (2.0 * PI));
    assert!(
        (peak - want).abs().max_element() < 1e-3 * want.max_element(),
        "{peak}"
    );
    // Mirror limit: a delta of weight ks.
    let mirror = Bsdf::new(&phong(0.8, 1.0, 0.0), Vec3A::Z, Vec3A::Z);
    assert!(mirror.is_delta());
    let s = mirror
        .sample(wo, 0.5, Vec2::new(0.2, 0.7), TransportMode::Radiance)
        .unwrap();
    let w = s.f * s.wi.z.abs() / s.pdf;
    assert!((w - Vec3A::splat(0.8)).abs().max_element() < 1e-5, "{w}");
    // White furnace at normal incidence: a white Phong metal reflects exactly all.
    let white = Bsdf::new(&phong(1.0, 1.0, 0.5), Vec3A::Z, Vec3A::Z);
    let (mean, se) = albedo(&white, Vec3A::Z, TransportMode::Radiance, &mut Lcg(29));
    assert!((mean - 1.0).abs() < 4.0 * se + 1e-6, "albedo {mean} ± {se}");
    // Its specularity is that of a GGX lobe of the same α.
    let g = Bsdf::new(&params(0.9, 1.0, 0.5, 1.0), Vec3A::Z, Vec3A::Z);
    let ph = Bsdf::new(&phong(0.9, 1.0, 0.5), Vec3A::Z, Vec3A::Z);
    assert!((g.specularity() - ph.specularity()).abs() < 1e-6);
}

/// The layers follow their specifications' formulas: over a black base, sheen alone
/// is `sheenColor·D·V` (Charlie D, Estevez–Kulla V), a rough coat alone
/// `c·F(o·h)·D·G/(4 cos cos)` with f0 = 0.04; the base under them keeps
/// `(1 − c·max E_c)(1 − max(sheenColor)·max E_s)` of its value.
#[test]
fn layers_follow_their_formulas() {
    let (wo, wi) = (dir(0.8, 0.0), dir(0.6, 2.5));
    let h = (wo + wi).normalize();
    let black = params(0.0, 0.0, 1.0, 0.0);
    // Sheen: roughness 0.6 (α 0.36) keeps its albedo below 1, so nothing rescales it.
    let alpha = 0.36f32;
    let bsdf = Bsdf::new(&sheen(black, 0.5, 0.6), Vec3A::Z, Vec3A::Z);
    let l = |c: f32| {
        let t = (1.0 - alpha) * (1.0 - alpha);
        let m = |a1: f32, a0: f32| a1 * (1.0 - t) + a0 * t;
        m(21.5473, 25.3245) / (1.0 + m(3.82987, 3.32435) * c.powf(m(0.19823, 0.16801)))
            + m(-1.97760, -1.27393) * c
            + m(-4.32054, -4.85967)
    };
    let lambda = |c: f32| {
        if c < 0.5 {
            l(c).exp()
        } else {
            (2.0 * l(0.5) - l(1.0 - c)).exp()
        }
    };
    let d = (2.0 + 1.0 / alpha) * (1.0 - h.z * h.z).powf(0.5 / alpha) / (2.0 * PI);
    let v = 1.0 / ((1.0 + lambda(wo.z) + lambda(wi.z)) * 4.0 * wo.z * wi.z);
    let want = Vec3A::new(0.5, 0.45, 0.4) * d * v;
    let got = bsdf.eval(wo, wi, TransportMode::Radiance);
    assert!(
        (got - want).abs().max_element() < 1e-5 * want.max_element().max(1.0),
        "{got} vs {want}"
    );
    // A rough coat of weight 0.7 over black.
    let bsdf = Bsdf::new(&coat(black, 0.7, 0.5), Vec3A::Z, Vec3A::Z);
    let g = microfacet::Ggx { alpha: 0.25 };
    let f = 0.04 + 0.96 * (1.0 - wo.dot(h)).powi(5);
    let want = 0.7 * f * g.d(h) * g.g2(wo, wi) / (4.0 * wo.z * wi.z);
    let got = bsdf.eval(wo, wi, TransportMode::Radiance);
    assert!(
        (got - Vec3A::splat(want)).abs().max_element() < 1e-5,
        "{got} vs {want}"
    );
    // Over a Lambertian base: the base term scaled by what the coat passes on, the
    // coat's directional albedo measured here by sampling it alone.
    let base = params(0.6, 0.0, 1.0, 0.0);
    let coated = Bsdf::new(&coat(base, 0.7, 0.5), Vec3A::Z, Vec3A::Z);
    let coat_only = Bsdf::new(&coat(black, 1.0, 0.5), Vec3A::Z, Vec3A::Z);
    let (e_o, se_o) = albedo(&coat_only, wo, TransportMode::Radiance, &mut Lcg(41));
    let (e_i, se_i) = albedo(&coat_only, wi, TransportMode::Radiance, &mut Lcg(43));
    let pass = 1.0 - 0.7 * e_o.max(e_i) as f32;
    let want = want + pass * 0.6 / PI;
    let got = coated.eval(wo, wi, TransportMode::Radiance).x;
    let tol = 0.7 * 0.6 / PI * 4.0 * se_o.max(se_i) as f32 + 2e-4;
    assert!((got - want).abs() < tol, "{got} vs {want} ± {tol}");
}

/// A smooth coat is a delta lobe of weight c·F(cos θ) (Schlick, f0 = 0.04), and the
/// rough base under it keeps the rest: the albedo over a white base stays ≤ 1 and
/// the delta samples carry exactly the coat's reflectance.
#[test]
fn smooth_coat_is_a_delta_of_its_fresnel_weight() {
    let p = coat(params(1.0, 0.0, 0.7, 1.0), 0.8, 0.0);
    let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
    assert!(!bsdf.is_delta());
    let mirror_base = Bsdf::new(
        &coat(params(1.0, 1.0, 0.0, 1.0), 0.8, 0.0),
        Vec3A::Z,
        Vec3A::Z,
    );
    assert!(mirror_base.is_delta());
    let mut rng = Lcg(47);
    for cos_o in [0.9f32, 0.4, 0.1] {
        let wo = dir(cos_o, 0.2);
        let n = 200_000;
        let (mut delta_sum, mut non_delta, mut sum2) = (0.0f64, 0.0f64, 0.0f64);
        let mut delta_count = 0usize;
        for _ in 0..n {
            if let Some(s) = bsdf.sample(wo, rng.next(), rng.v2(), TransportMode::Radiance) {
                let w = (s.f * s.wi.z.abs() / s.pdf).x as f64;
                sum2 += w * w;
                if s.delta {
                    assert!((s.wi - Vec3A::new(-wo.x, -wo.y, wo.z)).length() < 1e-5);
                    delta_sum += w;
                    delta_count += 1;
                } else {
                    non_delta += w;
                }
            }
        }
        let fc = 0.04 + 0.96 * (1.0 - cos_o as f64).powi(5);
        let coat_share = delta_sum / n as f64;
        // Every delta sample has the same weight c·F / P(coat): the share's only noise
        // is the binomial count of coat samples.
        let p_coat = delta_count as f64 / n as f64;
        let tol = 4.0 * 0.8 * fc * ((1.0 - p_coat) / (p_coat * n as f64)).sqrt();
        assert!(
            (coat_share - 0.8 * fc).abs() < tol,
            "cos {cos_o}: {coat_share} vs {} ± {tol}",
            0.8 * fc
        );
        let total = coat_share + non_delta / n as f64;
        let se = ((sum2 / n as f64 - total * total).max(0.0) / n as f64).sqrt();
        assert!(
            total <= 1.0 + 4.0 * se,
            "cos {cos_o}: albedo {total} ± {se}"
        );
        if cos_o >= 0.4 {
            assert!(total > 0.8, "cos {cos_o}: albedo {total}");
        }
    }
}

/// White furnace for the layered materials: over white bases, with white sheen at
/// every roughness (down to the spike the specification's lobe has at 0.07) and white
/// coats, the albedo is at most 1 at all angles, grazing included, and loses little.
#[test]
fn layered_white_furnace() {
    let mut rng = Lcg(53);
    let white_diffuse = params(1.0, 0.0, 1.0, 0.0);
    let white_plastic = params(1.0, 0.0, 0.4, 1.0);
    let white_metal = params(1.0, 1.0, 0.3, 1.0);
    let mut cases = vec![];
    for r in [0.0f32, 0.07, 0.2, 0.5, 1.0] {
        cases.push((
            format!("sheen {r} over white"),
            sheen(white_diffuse, 1.0, r),
        ));
    }
    for r in [0.05f32, 0.3, 1.0] {
        cases.push((
            format!("coat {r} over white plastic"),
            coat(white_plastic, 1.0, r),
        ));
        cases.push((
            format!("coat {r}, sheen 0.3, white metal"),
            coat(sheen(white_metal, 1.0, 0.3), 1.0, r),
        ));
    }
    for (name, p) in cases {
        let p = BsdfParams {
            sheen_color: p.sheen_color.max_element() * Vec3A::ONE,
            ..p
        };
        let bsdf = Bsdf::new(&p, Vec3A::Z, Vec3A::Z);
        for cos_o in [1.0f32, 0.7, 0.3, 0.05, 0.01] {
            let (mean, se) = albedo(&bsdf, dir(cos_o, 0.3), TransportMode::Radiance, &mut rng);
            assert!(
                mean <= 1.0 + 4.0 * se + 1e-6,
                "{name} cos {cos_o}: albedo {mean} ± {se}"
            );
            if cos_o >= 0.3 {
                assert!(mean > 0.75, "{name} cos {cos_o}: albedo {mean} ± {se}");
            }
        }
    }
}

/// Shading normals tilted 37° and 60° from the geometric one (towards +x).
fn tilted_normals() -> [Vec3A; 2] {
    [Vec3A::new(0.6, 0.0, 0.8), Vec3A::new(0.866_025_4, 0.0, 0.5)]
}

/// Outgoing directions for tilted normals: well above both planes, grazing the
/// shading plane, and between the planes (below the shading plane, above the
/// surface: where a plain shading normal gives a black facet), from above and, for
/// glass, from below.
fn tilted_views(transmits: bool) -> Vec<Vec3A> {
    let mut v = vec![
        Vec3A::new(0.3, 0.2, 0.93).normalize(),
        Vec3A::new(-0.8, 0.1, 0.59).normalize(),
        Vec3A::new(-0.95, 0.05, 0.3).normalize(),
        Vec3A::new(-0.9, -0.3, 0.1).normalize(),
    ];
    if transmits {
        v.push(Vec3A::new(0.2, 0.3, -0.93).normalize());
        v.push(Vec3A::new(0.9, 0.1, -0.4).normalize());
    }
    v
}

fn tilted_materials() -> Vec<(&'static str, BsdfParams)> {
    vec![
        ("lambertian", params(0.8, 0.0, 1.0, 0.0)),
        ("plastic rough 0.5", params(0.5, 0.0, 0.5, 1.0)),
        ("metal rough 0.3", params(0.9, 1.0, 0.3, 1.0)),
        (
            "coat and sheen over plastic",
            coat(sheen(params(0.7, 0.0, 0.6, 1.0), 0.6, 0.5), 0.5, 0.3),
        ),
        (
            "rough glass 0.5",
            BsdfParams {
                transmission: 1.0,
                volume: true,
                ..params(1.0, 0.0, 0.5, 1.0)
            },
        ),
    ]
}

/// Bent normals: sampling follows the pdf (the lobes in frames bent per direction
/// plus the geometric lobe) from every kind of view, including between the planes.
#[test]
fn tilted_normals_sample_their_pdf_chi_square() {
    for ns in tilted_normals() {
        for (name, p) in tilted_materials() {
            let bsdf = Bsdf::new(&p, ns, Vec3A::Z);
            for wo in tilted_views(p.transmission > 0.0) {
                check_sampling(&format!("{name}, ns {ns}, wo {wo}"), &bsdf, wo);
            }
        }
    }
}

/// A path's throughput at a vertex of geometric normal +z and shading normal `ns` is
/// the same traced either way: f*(a→b)·|b·ns|·|a·ng| = f(b→a)·|a·ns|·|b·ng| (the walks
/// multiply by the shading cosine of the direction they leave along and convert the
/// one they arrive along by its geometric cosine). Asserts it for (a, b) and returns
/// the light walk's side.
fn adjoint_pair(what: &str, bsdf: &Bsdf, ns: Vec3A, a: Vec3A, b: Vec3A) -> Vec3A {
    let light = bsdf.eval(a, b, TransportMode::Importance) * b.dot(ns).abs() * a.z.abs();
    let eye = bsdf.eval(b, a, TransportMode::Radiance) * a.dot(ns).abs() * b.z.abs();
    assert!(
        (light - eye).abs().max_element() <= 1e-4 * light.max_element().max(1e-3),
        "{what}: {a} → {b}: {light} vs {eye}"
    );
    light
}

/// Bent normals keep the adjoint relation exactly (the bend is the same for both
/// orders of a pair), and a reflection never crosses the geometric surface.
#[test]
fn tilted_normals_are_adjoint_and_do_not_leak() {
    for ns in tilted_normals() {
        for (name, p) in tilted_materials() {
            let bsdf = Bsdf::new(&p, ns, Vec3A::Z);
            let mut rng = Lcg(31);
            let mut transmitted = 0;
            for _ in 0..20_000 {
                let a = crate::sampling::uniform_sphere(rng.v2());
                let b = crate::sampling::uniform_sphere(rng.v2());
                let light = adjoint_pair(&format!("{name}, ns {ns}"), &bsdf, ns, a, b);
                if a.z * b.z < 0.0 && light != Vec3A::ZERO {
                    transmitted += 1;
                }
            }
            if p.transmission == 0.0 {
                assert_eq!(transmitted, 0, "{name}: light through an opaque surface");
            } else {
                assert!(
                    transmitted > 1000,
                    "{name}: {transmitted} transmitting pairs"
                );
            }
        }
    }
}

/// No black facets: seen from between the planes, a white diffuse surface under a
/// 60° tilted normal still reflects most of the light (a plain shading normal gives
/// it under 2%), and from every view the albedo stays at most 1.
#[test]
fn tilted_normals_have_no_black_facets_and_keep_energy() {
    let mut rng = Lcg(59);
    for ns in tilted_normals() {
        let white = Bsdf::new(&params(1.0, 0.0, 1.0, 0.0), ns, Vec3A::Z);
        let plastic = Bsdf::new(&params(1.0, 0.0, 0.4, 1.0), ns, Vec3A::Z);
        for wo in tilted_views(false) {
            for (name, bsdf) in [("white", &white), ("white plastic", &plastic)] {
                let (mean, se) = albedo(bsdf, wo, TransportMode::Radiance, &mut rng);
                assert!(
                    mean <= 1.0 + 4.0 * se + 1e-6,
                    "{name}, ns {ns}, wo {wo}: albedo {mean} ± {se}"
                );
                if name == "white" {
                    assert!(mean > 0.6, "{name}, ns {ns}, wo {wo}: albedo {mean} ± {se}");
                }
            }
        }
    }
}

/// Shading normals in every direction of the upper hemisphere (up to grazing):
/// neither a sample nor an evaluation of an opaque material ever carries light
/// through the geometric surface.
#[test]
fn tilted_normals_never_cross_the_surface() {
    let mut rng = Lcg(77);
    for (name, p) in tilted_materials()
        .into_iter()
        .filter(|m| m.1.transmission == 0.0)
        .chain([("cornell-ish", params(0.7, 0.0, 0.9, 0.5))])
    {
        for _ in 0..2000 {
            let mut ns = crate::sampling::uniform_sphere(rng.v2());
            if ns.z < 0.0 {
                ns = -ns;
            }
            let bsdf = Bsdf::new(&p, ns, Vec3A::Z);
            for _ in 0..50 {
                let wo = crate::sampling::uniform_sphere(rng.v2());
                if let Some(s) = bsdf.sample(wo, rng.next(), rng.v2(), TransportMode::Radiance) {
                    if s.f != Vec3A::ZERO && wo.z * s.wi.z < 0.0 {
                        panic!(
                            "{name}: sample leak ns {ns} wo {wo} wi {} f {} delta {}",
                            s.wi, s.f, s.delta
                        );
                    }
                }
                let wi = crate::sampling::uniform_sphere(rng.v2());
                if wo.z * wi.z < 0.0 {
                    let f = bsdf.eval(wo, wi, TransportMode::Radiance);
                    assert_eq!(f, Vec3A::ZERO, "{name}: eval leak ns {ns} wo {wo} wi {wi}");
                }
            }
        }
    }
}

/// The coat's own normal (`Bsdf::with_coat_normal`) against the shading normal, as
/// (ns, nc): a coat normal map over a flat surface (tilted 40° towards −x); a base
/// normal map under a coat on the flat vertex normal (ns 37° towards +x); and both,
/// tilted opposite ways, so that each direction can be between one plane and the
/// surface while above the other.
fn coat_normal_cases() -> [(Vec3A, Vec3A); 3] {
    let coat_tilted = Vec3A::new(-0.642_787_6, 0.0, 0.766_044_4);
    let ns = tilted_normals()[0];
    [(Vec3A::Z, coat_tilted), (ns, Vec3A::Z), (ns, coat_tilted)]
}

/// Views for them: high, grazing on either side, and the two wedges (below the coat's
/// plane on +x, below the shading plane on −x).
fn coat_normal_views() -> [Vec3A; 4] {
    [
        Vec3A::new(0.3, 0.2, 0.93).normalize(),
        Vec3A::new(0.95, 0.05, 0.3).normalize(),
        Vec3A::new(0.9, -0.3, 0.1).normalize(),
        Vec3A::new(-0.95, 0.05, 0.3).normalize(),
    ]
}

fn coat_normal_materials() -> [(&'static str, BsdfParams); 3] {
    [
        (
            "rough coat over plastic",
            coat(params(0.7, 0.0, 0.8, 1.0), 1.0, 0.3),
        ),
        (
            "half coat, sheen, metal",
            coat(sheen(params(0.9, 1.0, 0.5, 1.0), 0.6, 0.8), 0.5, 0.5),
        ),
        (
            "rough coat over black",
            coat(params(0.0, 0.0, 1.0, 0.0), 1.0, 0.2),
        ),
    ]
}

/// A coat with its own normal samples its lobe in its own frame: the mixture still
/// follows the pdf from every view, wedges included.
#[test]
fn own_coat_normal_samples_its_pdf_chi_square() {
    for (ns, nc) in coat_normal_cases() {
        for (name, p) in coat_normal_materials().into_iter().take(2) {
            let bsdf = Bsdf::new(&p, ns, Vec3A::Z).with_coat_normal(nc);
            assert!(bsdf.coat_frame().is_some());
            for wo in coat_normal_views() {
                check_sampling(&format!("{name}, ns {ns}, nc {nc}, wo {wo}"), &bsdf, wo);
            }
        }
    }
}

/// The coat at its own normal keeps the adjoint relation and never carries light
/// through the surface, and its lobe is where that normal puts it: for a coat over
/// black, the mirror of a view about the coat normal gets more than its mirror about
/// the shading normal.
#[test]
fn own_coat_normal_is_adjoint_does_not_leak_and_is_used() {
    for (ns, nc) in coat_normal_cases() {
        for (name, p) in coat_normal_materials() {
            let bsdf = Bsdf::new(&p, ns, Vec3A::Z).with_coat_normal(nc);
            let mut rng = Lcg(71);
            for _ in 0..20_000 {
                let a = crate::sampling::uniform_sphere(rng.v2());
                let b = crate::sampling::uniform_sphere(rng.v2());
                let light = adjoint_pair(&format!("{name}, ns {ns}, nc {nc}"), &bsdf, ns, a, b);
                if a.z * b.z < 0.0 {
                    assert_eq!(light, Vec3A::ZERO, "{name}: light through the surface");
                }
                let s = bsdf.sample(a, rng.next(), rng.v2(), TransportMode::Radiance);
                if let Some(s) = s.filter(|s| s.f != Vec3A::ZERO) {
                    assert!(a.z * s.wi.z > 0.0, "{name}: sample through the surface");
                }
            }
        }
        let black = Bsdf::new(&coat_normal_materials()[2].1, ns, Vec3A::Z).with_coat_normal(nc);
        let wo = Vec3A::new(0.1, 0.3, 0.95).normalize();
        let mirror = |n: Vec3A| 2.0 * wo.dot(n) * n - wo;
        let at_coat = black.eval(wo, mirror(nc), TransportMode::Radiance).x;
        let at_shading = black.eval(wo, mirror(ns), TransportMode::Radiance).x;
        assert!(
            at_coat > 10.0 * at_shading,
            "ns {ns}, nc {nc}: {at_coat} vs {at_shading}"
        );
    }
}

/// Energy and no black facets with the coat's own normal: over a white base the
/// albedo is at most 1 from every view, and from below the coat's plane (where the
/// coat fades out) the base shows through: above 0.75 for white diffuse. A smooth
/// coat (a delta about its own normal) too, whose delta samples are the mirror about
/// the coat normal with weight c·F there.
#[test]
fn own_coat_normal_keeps_energy_and_has_no_black_facets() {
    let mut rng = Lcg(73);
    for (ns, nc) in coat_normal_cases() {
        for (name, r) in [("rough coat", 0.3f32), ("smooth coat", 0.0)] {
            let bsdf = Bsdf::new(&coat(params(1.0, 0.0, 1.0, 0.0), 1.0, r), ns, Vec3A::Z)
                .with_coat_normal(nc);
            for wo in coat_normal_views() {
                let (mean, se) = albedo(&bsdf, wo, TransportMode::Radiance, &mut rng);
                assert!(
                    mean <= 1.0 + 4.0 * se + 1e-6,
                    "{name}, ns {ns}, nc {nc}, wo {wo}: albedo {mean} ± {se}"
                );
                if wo.dot(nc) < 0.0 {
                    assert!(
                        mean > 0.75,
                        "{name}, ns {ns}, nc {nc}, wo {wo}: albedo {mean}"
                    );
                }
                for _ in 0..1000 {
                    let Some(s) = bsdf.sample(wo, rng.next(), rng.v2(), TransportMode::Radiance)
                    else {
                        continue;
                    };
                    if s.delta {
                        let want = 2.0 * wo.dot(nc) * nc - wo;
                        assert!((s.wi - want).length() < 1e-5, "{}: {}", s.wi, want);
                        let fc = 0.04 + 0.96 * (1.0 - wo.dot(nc)).powi(5);
                        let fade = |w: Vec3A| (w.dot(nc) / (KAPPA * w.z)).clamp(0.0, 1.0);
                        let weight = s.f.x * s.wi.dot(ns).abs();
                        let want = fc * fade(wo) * fade(s.wi);
                        assert!((weight - want).abs() < 1e-5, "{weight} vs {want}");
                    }
                }
            }
        }
    }
}
