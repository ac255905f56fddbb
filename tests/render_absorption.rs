//! Beer–Lambert absorption inside closed glass volumes (`KHR_materials_volume`'s
//! attenuationColor and attenuationDistance): a camera looks through a glass slab of
//! thickness d at an emitter of radiance Le behind it, nearly at normal incidence.
//! Light that crosses the slab once keeps A = exp(−σ·d / cos θt) of itself, σ =
//! −ln(colour)/distance per channel, and each pair of internal reflections
//! another R²·A², so the camera sees L = Le·(1 − R)²·A / (1 − R²·A²) with R the
//! exact Fresnel reflectance at that angle. `pt` and `bdpt` must reproduce it per
//! block and channel within noise (K renders, Student's t, Bonferroni over all);
//! light tracing cannot reach a camera through smooth glass.

mod common;

use glam::{Mat4, Vec2, Vec3, Vec4};
use halfway::integrator::IntegratorKind;
use halfway::render::RenderSettings;
use halfway::scene::{CameraDesc, Material, Projection, Scene};
use halfway::stats::student_t_quantile;

const SIZE: u32 = 16;

#[test]
fn a_glass_slab_absorbs_the_analytic_fraction() {
    let (le, ior, thickness) = (1.0f32, 1.5f32, 1.0f32);
    let (colour, distance) = (Vec3::new(0.5, 0.7, 0.9), 0.8f32);
    let mut s = Scene::empty("absorbing slab");
    s.materials.push(Material {
        name: "emitter".into(),
        base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
        emissive: Vec3::splat(le),
        ..Default::default()
    });
    s.materials.push(Material {
        name: "absorbing glass".into(),
        base_color: Vec4::ONE,
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        ior,
        thickness: 1.0,
        attenuation_color: colour,
        attenuation_distance: distance,
        ..Default::default()
    });
    let v = Vec3::new;
    common::add_triangles(
        &mut s,
        "emitter",
        &[
            [v(-3.0, -3.0, -2.0), v(3.0, -3.0, -2.0), v(3.0, 3.0, -2.0)],
            [v(-3.0, -3.0, -2.0), v(3.0, 3.0, -2.0), v(-3.0, 3.0, -2.0)],
        ],
        0,
    );
    common::add_box(
        &mut s,
        v(-1.5, -1.5, -0.5 * thickness),
        v(1.5, 1.5, 0.5 * thickness),
        1,
    );
    s.cameras.push(CameraDesc {
        name: "front".into(),
        projection: Projection::Perspective {
            yfov: 0.1,
            aspect: Some(1.0),
        },
        transform: Mat4::from_translation(v(0.0, 0.0, 5.0)),
    });
    let sigma = s.materials[1].absorption();
    // The closed form at each pixel's centre (the angle varies by 0.006 rad across a
    // pixel, which moves L by under 10⁻⁴ of itself).
    let camera = common::camera(&s, SIZE, SIZE);
    let expected: Vec<Vec3> = (0..SIZE * SIZE)
        .map(|i| {
            let raster = Vec2::new((i % SIZE) as f32 + 0.5, (i / SIZE) as f32 + 0.5);
            let d = camera.generate_ray(raster).dir.normalize();
            let cos_i = d.z.abs();
            let r = halfway::bsdf::fresnel::dielectric(cos_i, ior);
            let sin_t = (1.0 - cos_i * cos_i).sqrt() / ior;
            let cos_t = (1.0 - sin_t * sin_t).sqrt();
            let a = (-sigma * thickness / cos_t).exp();
            le * (1.0 - r) * (1.0 - r) * a / (Vec3::ONE - r * r * a * a)
        })
        .collect();
    // The absorption is not a detail: without it the slab would pass 92% of the light.
    assert!(expected[0].x < 0.5 && expected[0].z > expected[0].x);
    check_against(
        &s,
        &expected,
        &[IntegratorKind::Pt, IntegratorKind::Bdpt],
        "absorbing slab",
        (12, 64),
    );
}

/// A clear (ior 1, so nothing refracts or reflects) absorbing volume: a box of
/// "water" with the given attenuation.
fn water(colour: Vec3, distance: f32) -> Material {
    Material {
        name: "water".into(),
        base_color: Vec4::ONE,
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        ior: 1.0,
        thickness: 1.0,
        attenuation_color: colour,
        attenuation_distance: distance,
        ..Default::default()
    }
}

fn emitter(le: f32) -> Material {
    Material {
        name: "emitter".into(),
        base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
        emissive: Vec3::splat(le),
        ..Default::default()
    }
}

/// A square emitter facing +z at depth `z`.
fn add_emitter(s: &mut Scene, z: f32, half: f32, material: u32) {
    let v = Vec3::new;
    common::add_triangles(
        s,
        "emitter",
        &[
            [v(-half, -half, z), v(half, -half, z), v(half, half, z)],
            [v(-half, -half, z), v(half, half, z), v(-half, half, z)],
        ],
        material,
    );
}

/// Each integrator's `k` renders at `spp` against `expected` (per pixel), per 4²
/// block and channel: Student's t with k − 1 degrees of freedom, Bonferroni over
/// every block, channel and integrator.
fn check_against(
    s: &Scene,
    expected: &[Vec3],
    integrators: &[IntegratorKind],
    what: &str,
    (k, spp): (u32, u32),
) {
    let block = 4usize;
    let n = SIZE as usize;
    let tests = integrators.len() * 3 * (n / block) * (n / block);
    let limit = student_t_quantile(1e-3 / tests as f64, (k - 1) as f64);
    for (ii, &integrator) in integrators.iter().enumerate() {
        let runs = common::render_runs(s, SIZE, k, |i| RenderSettings {
            spp: Some(spp),
            integrator,
            seed: 100 * ii as u32 + i,
            ..Default::default()
        });
        let mut worst = 0.0f64;
        for c in 0..3 {
            let exact: Vec<f64> = expected.iter().map(|e| e[c] as f64).collect();
            for (e, m, se) in common::blocks_against_exact(&runs, c, &exact, n, block) {
                worst = worst.max(((m - e) / se.max(1e-6 * e.max(1e-3))).abs());
            }
        }
        eprintln!("{what}, {integrator:?}: worst |t| {worst:.2} (limit {limit:.2})");
        assert!(worst < limit, "{what}, {integrator:?}: |t| {worst:.2}");
    }
}

/// Each pixel's mean of `f(cos θ)` (θ the ray's angle to the z axis, along which the
/// camera looks), by an 8 × 8 grid over the pixel.
fn per_pixel(s: &Scene, f: impl Fn(f32) -> Vec3) -> Vec<Vec3> {
    let camera = common::camera(s, SIZE, SIZE);
    (0..SIZE * SIZE)
        .map(|i| {
            let g = common::pixel_grid(i % SIZE, i / SIZE, 8);
            g.map(|raster| f(camera.generate_ray(raster).dir.normalize().z.abs()))
                .sum::<Vec3>()
                / 64.0
        })
        .collect()
}

/// A camera and an emitter inside one absorbing volume: light walks and eye walks
/// start in it (`integrator::media`), so every integrator sees Le·exp(−σ·d/cos θ)
/// for the emitter at distance d. Without the detection the camera would see Le, and
/// light tracing's emitter-to-camera paths would not be absorbed either.
#[test]
fn a_camera_and_an_emitter_inside_a_volume_are_absorbed() {
    let mut s = Scene::empty("camera in water");
    s.materials.push(water(Vec3::new(0.4, 0.6, 0.8), 1.0));
    s.materials.push(emitter(2.0));
    common::add_box(&mut s, Vec3::splat(-4.0), Vec3::splat(4.0), 0);
    let depth = 2.0;
    add_emitter(&mut s, -depth, 1.0, 1);
    s.cameras.push(CameraDesc {
        name: "inside".into(),
        projection: Projection::Perspective {
            yfov: 0.3,
            aspect: Some(1.0),
        },
        transform: Mat4::IDENTITY,
    });
    let sigma = s.materials[0].absorption();
    let expected = per_pixel(&s, |cos| 2.0 * (-sigma * depth / cos).exp());
    assert!(expected[0].x < 0.4);
    check_against(
        &s,
        &expected,
        &[IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt],
        "camera and emitter in water",
        (8, 16),
    );
}

/// Nested volumes: a clear non-absorbing inner volume inside absorbing water, seen
/// through both. A ray leaving the inner volume is back in the water (the walk's
/// medium stack), so only the water's two layers absorb: Le·exp(−σ·(d_outer −
/// d_inner)/cos θ). Exiting the inner volume into vacuum instead would absorb half.
#[test]
fn a_volume_inside_a_volume_returns_to_the_outer_medium() {
    let mut s = Scene::empty("nested volumes");
    s.materials.push(water(Vec3::new(0.3, 0.5, 0.7), 1.0));
    s.materials.push(Material {
        name: "clear inner volume".into(),
        attenuation_color: Vec3::ONE,
        attenuation_distance: f32::INFINITY,
        ..water(Vec3::ONE, 1.0)
    });
    s.materials.push(emitter(1.5));
    let v = Vec3::new;
    common::add_box(&mut s, v(-3.0, -3.0, -1.0), v(3.0, 3.0, 1.0), 0);
    common::add_box(&mut s, v(-2.0, -2.0, -0.5), v(2.0, 2.0, 0.5), 1);
    add_emitter(&mut s, -2.0, 1.5, 2);
    s.cameras.push(CameraDesc {
        name: "front".into(),
        projection: Projection::Perspective {
            yfov: 0.3,
            aspect: Some(1.0),
        },
        transform: Mat4::from_translation(v(0.0, 0.0, 5.0)),
    });
    let sigma = s.materials[0].absorption();
    let expected = per_pixel(&s, |cos| 1.5 * (-sigma * 1.0 / cos).exp());
    check_against(
        &s,
        &expected,
        &[IntegratorKind::Pt, IntegratorKind::Bdpt],
        "nested volumes",
        (8, 16),
    );
}
