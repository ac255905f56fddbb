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
    let (k, block) = (12u32, 4usize);
    let n = SIZE as usize;
    let integrators = [IntegratorKind::Pt, IntegratorKind::Bdpt];
    let tests = integrators.len() * 3 * (n / block) * (n / block);
    let limit = student_t_quantile(1e-3 / tests as f64, (k - 1) as f64);
    for (ii, integrator) in integrators.into_iter().enumerate() {
        let runs = common::render_runs(&s, SIZE, k, |i| RenderSettings {
            spp: Some(64),
            integrator,
            seed: 100 * ii as u32 + i,
            ..Default::default()
        });
        let mut worst = 0.0f64;
        for c in 0..3 {
            let exact: Vec<f64> = expected.iter().map(|e| e[c] as f64).collect();
            for (e, m, se) in common::blocks_against_exact(&runs, c, &exact, n, block) {
                worst = worst.max(((m - e) / se.max(1e-6)).abs());
            }
        }
        eprintln!(
            "absorbing slab, {integrator:?}: worst |t| {worst:.2} (limit {limit:.2}); centre {:?}",
            expected[(n / 2) * n + n / 2]
        );
        assert!(worst < limit, "{integrator:?}: |t| {worst:.2}");
    }
}
