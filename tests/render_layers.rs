//! Clear coat and sheen in the renders. A plane whose base is black, under one layer,
//! sits inside the furnace's sphere turned black (the wall only emits, Le = 1) and is
//! seen at cos θ = 0.5 through a narrow camera. Every direction above the plane sees
//! the wall, so each pixel is Le times the layered BSDF's directional albedo at the
//! view direction:
//! - a smooth coat of weight c: c·F(cos θ), Schlick with f0 = 0.04 (exact);
//! - a rough coat: c·E_c(cos θ), and a white sheen: E_s(cos θ), both by a fine
//!   quadrature of the lobes as the extensions define them (`bsdf::layers`);
//! - a white diffuse base under a normal map tilted 50° away from the camera, so the
//!   view is below the shading plane though above the surface: the albedo of its BSDF
//!   at the renderer's own shading point, sampled here (no black facet: > 0.6).
//!
//! If the renderer ignored a layer the plane would be black. The camera's 0.02 rad
//! field moves cos θ by at most ±0.009 across the image; the albedos' curvature makes
//! that a bias below 10⁻⁴, far inside the tolerances. Each integrator's image mean
//! must match within 4 standard errors of the mean of its pixels. `pt` and `bdpt`
//! (all strategies, MIS-weighted); light tracing alone would need about 10⁵ times
//! more paths to hit the 10⁻⁴ m² the camera sees, and its adjoint BSDF is checked
//! against the radiance BSDF in `bsdf::tests` instead.

mod common;

use glam::{Mat4, Vec3, Vec4};
use halfway::accel::Backend;
use halfway::bsdf::layers;
use halfway::integrator::IntegratorKind;
use halfway::render::RenderSettings;
use halfway::scene::{Material, Projection, Scene};

/// The furnace with a black wall and the layered plane, tilted 60° about x so that
/// the camera (at the origin, looking down −z) sees it at cos θ = 0.5.
fn furnace_with_plane(layer: impl FnOnce(&mut Material)) -> Scene {
    let mut s = common::load("scenes/furnace/furnace.gltf");
    s.materials[0].base_color = Vec4::new(0.0, 0.0, 0.0, 1.0);
    let mut m = Material {
        name: "layered plane".into(),
        base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        double_sided: true,
        ..Default::default()
    };
    layer(&mut m);
    s.materials.push(m);
    let id = (s.materials.len() - 1) as u32;
    let (sin, cos) = 60f32.to_radians().sin_cos();
    // Spanned by x and the tilted y axis; its normal is (0, sin, cos)·(−1)… facing
    // the camera: (0, sin 60°, cos 60°) has z > 0.
    let ax = Vec3::X * 0.2;
    let ay = Vec3::new(0.0, cos, -sin) * 0.2;
    let c = Vec3::new(0.0, 0.0, -0.5);
    common::add_triangles(
        &mut s,
        "plane",
        &[
            [c - ax - ay, c + ax - ay, c + ax + ay],
            [c - ax - ay, c + ax + ay, c - ax + ay],
        ],
        id,
    );
    s.cameras[0].transform = Mat4::IDENTITY;
    s.cameras[0].projection = Projection::Perspective {
        yfov: 0.02,
        aspect: Some(1.0),
    };
    s
}

fn check(name: &str, scene: &Scene, expected: f32, integrators: &[IntegratorKind]) {
    for &integrator in integrators {
        let settings = RenderSettings {
            spp: Some(16),
            integrator,
            seed: 7,
            ..Default::default()
        };
        let r = common::render_scene(scene, 16, 16, &settings, Backend::Bvh);
        for ch in 0..3 {
            let v: Vec<f64> = r.pixels.iter().map(|p| p[ch] as f64).collect();
            let (mean, se) = common::mean_se(&v);
            let tol = 4.0 * se + 1e-5 * expected as f64;
            assert!(
                (mean - expected as f64).abs() < tol,
                "{name} {integrator:?} channel {ch}: {mean} vs {expected} ± {tol}"
            );
        }
    }
}

#[test]
fn a_smooth_coat_reflects_its_fresnel_weight() {
    let scene = furnace_with_plane(|m| {
        m.clearcoat = 0.8;
        m.clearcoat_roughness = 0.0;
    });
    let expected = 0.8 * (0.04 + 0.96 * 0.5f32.powi(5));
    check(
        "smooth coat",
        &scene,
        expected,
        &[IntegratorKind::Pt, IntegratorKind::Bdpt],
    );
}

#[test]
fn a_rough_coat_reflects_its_albedo() {
    let scene = furnace_with_plane(|m| {
        m.clearcoat = 0.8;
        m.clearcoat_roughness = 0.4;
    });
    let expected = 0.8 * layers::coat_albedo_quadrature(0.5, 0.4, 400);
    check(
        "rough coat",
        &scene,
        expected,
        &[IntegratorKind::Pt, IntegratorKind::Bdpt],
    );
}

#[test]
fn sheen_reflects_its_albedo() {
    // Roughness 0.5: the lobe's albedo stays below 1 at every angle, so the renderer
    // does not rescale it and its albedo is the extension's.
    let scene = furnace_with_plane(|m| {
        m.sheen_color = Vec3::ONE;
        m.sheen_roughness = 0.5;
    });
    for c in [0.001f32, 0.01, 0.1, 0.5, 1.0] {
        assert!(layers::sheen_albedo_quadrature(c, 0.5, 200) < 1.0);
    }
    let expected = layers::sheen_albedo_quadrature(0.5, 0.5, 400);
    check(
        "sheen",
        &scene,
        expected,
        &[IntegratorKind::Pt, IntegratorKind::Bdpt],
    );
}

#[test]
fn a_steep_normal_map_seen_from_below_its_plane_is_not_black() {
    use glam::Vec2;
    use halfway::bsdf::TransportMode;
    let mut scene = furnace_with_plane(|m| {
        m.base_color = Vec4::ONE;
    });
    let alpha = 50f32.to_radians();
    let texel = common::encode_normal(Vec3::new(0.0, alpha.sin(), alpha.cos()));
    common::with_normal_map(&mut scene, 4, vec![texel; 16], 1.0);
    // The plane's shading point where the camera looks, as the renderer computes it.
    let plane = scene.geometry.triangle_material.len() as u32 - 1;
    let sh = halfway::shading::surface_point(&scene, plane, 0.3, 0.3);
    let wo = glam::Vec3A::Z;
    assert!(
        wo.dot(sh.ns) < -0.2 && wo.dot(sh.ng) > 0.4,
        "{} {}",
        sh.ns,
        sh.ng
    );
    let p = halfway::shading::material_params(&scene, &sh);
    assert_eq!(
        (p.metallic, p.specular, p.base_color),
        (0.0, 0.0, glam::Vec3A::ONE)
    );
    let bsdf = halfway::shading::bsdf_at(&scene, &sh);
    // Its albedo from the view: the mean of f·|wi·ns|/pdf over many samples.
    let mut state = 7u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 40) as f32) / (1u64 << 24) as f32
    };
    let n = 2_000_000;
    let mut sum = 0.0f64;
    for _ in 0..n {
        let (a, b, c) = (next(), next(), next());
        if let Some(s) = bsdf.sample(wo, a, Vec2::new(b, c), TransportMode::Radiance) {
            sum += (s.f.x * s.wi.dot(sh.ns).abs() / s.pdf) as f64;
        }
    }
    // Its standard error, about 3·10⁻⁴, is a twentieth of the render's tolerance.
    let albedo = (sum / n as f64) as f32;
    assert!(albedo > 0.6, "albedo {albedo}: a black facet");
    check(
        "steep normal map",
        &scene,
        albedo,
        &[IntegratorKind::Pt, IntegratorKind::Bdpt],
    );
}

/// The clear coat's own normal. The plane, black, under a smooth coat of weight 0.8,
/// gets a map tilting a normal 45° towards the camera: cos θ = 0.966 there instead of
/// 0.5, and the mirror direction stays above the plane, 15° past its normal, where the
/// coat does not fade (without the map: 60° past it). Each pixel is then exactly 0.8·F of the view's cosine at the
/// normal the coat uses:
/// - the map as the base's normal texture: the coat keeps the plane's own normal,
///   0.8·F(0.5) = 0.056;
/// - the map as `clearcoatNormalTexture`: the coat uses it, 0.8·F(0.966) = 0.032.
///
/// A coat sharing the base's normal would swap the two.
#[test]
fn a_coat_uses_its_own_normal_not_the_base_normal_map() {
    let alpha = 45f32.to_radians();
    // Towards the camera is −bitangent in the helper's tangent frame.
    let texel = common::encode_normal(Vec3::new(0.0, -alpha.sin(), alpha.cos()));
    let fresnel = |c: f32| 0.04 + 0.96 * (1.0 - c).powi(5);
    for coat_map in [false, true] {
        let mut scene = furnace_with_plane(|m| {
            m.clearcoat = 0.8;
            m.clearcoat_roughness = 0.0;
        });
        common::with_normal_map(&mut scene, 4, vec![texel; 16], 1.0);
        let plane = scene.materials.len() - 1;
        for (k, m) in scene.materials.iter_mut().enumerate() {
            if k != plane {
                m.normal_tex = None;
            } else if coat_map {
                m.clearcoat_normal_tex = m.normal_tex.take();
            }
        }
        let tri = scene.geometry.triangle_material.len() as u32 - 1;
        let sh = halfway::shading::surface_point(&scene, tri, 0.3, 0.3);
        let wo = glam::Vec3A::Z;
        let nc = halfway::shading::coat_normal(&scene, &sh);
        let (mapped, flat) = if coat_map { (nc, sh.ns) } else { (sh.ns, nc) };
        assert!((wo.dot(flat) - 0.5).abs() < 1e-4, "{flat}");
        let cos = wo.dot(mapped);
        assert!((cos - 15f32.to_radians().cos()).abs() < 0.01, "{mapped}");
        // The mirror about the coat's normal is well above the plane and the coat's
        // (no fade).
        let wi = 2.0 * wo.dot(nc) * nc - wo;
        assert!(wi.dot(sh.ng) > 0.45 && wi.dot(nc) > 0.45, "{wi}");
        let expected = 0.8 * fresnel(wo.dot(nc));
        let other = 0.8 * fresnel(if coat_map { 0.5 } else { cos });
        assert!((expected - other).abs() > 0.02);
        check(
            if coat_map {
                "clearcoatNormalTexture"
            } else {
                "base normal map under a coat"
            },
            &scene,
            expected,
            &[IntegratorKind::Pt, IntegratorKind::Bdpt],
        );
    }
}
