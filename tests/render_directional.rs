//! KHR_lights_punctual directional lights against their closed form: a Lambertian
//! floor (albedo ρ = 0.5, nothing else in the scene) under irradiance E arriving at
//! angle θ from the vertical has radiance L = ρ/π · E · cos θ wherever it is lit.
//! `pt` gets it through next-event estimation along the light's one direction, `lt`
//! through light walks that start on a disk covering the scene (its area is the
//! walks' normalisation), `bdpt` through both. The agreement of all integrators on a
//! room lit through an opening is in `render_consistency.rs`.
//!
//! Checked by hand: the start disk's density made 5% too large moves `lt` to 10.5
//! standard errors (limit 7.05).

mod common;

use glam::Vec3;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::RenderSettings;
use halfway::scene::PunctualKind;
use halfway::stats::student_t_quantile;

const SIZE: u32 = 32;

#[test]
fn directional_light_matches_its_closed_form_with_every_integrator() {
    let mut scene = common::load("scenes/spot/spot.gltf");
    let (e, rho) = (2.0f32, 0.5f32);
    let dir = Vec3::new(0.5, -0.75f32.sqrt(), 0.0);
    {
        let l = &mut scene.punctual_lights[0];
        l.kind = PunctualKind::Directional;
        l.direction = dir;
        l.intensity = Vec3::splat(e);
    }
    // The closed form per pixel: the lit share of its footprint (12×12 grid) times L.
    let camera = common::camera(&scene, SIZE, SIZE);
    let radiance = rho / std::f32::consts::PI * e * (-dir).dot(Vec3::Y);
    let g = 12;
    let expected: Vec<f64> = (0..SIZE * SIZE)
        .map(|i| {
            let on_floor = common::pixel_grid(i % SIZE, i / SIZE, g)
                .filter(|&raster| common::floor_hit(&camera.generate_ray(raster)).is_some())
                .count();
            radiance as f64 * on_floor as f64 / (g * g) as f64
        })
        .collect();
    assert!(expected.iter().filter(|&&v| v > 0.0).count() > (SIZE * SIZE / 4) as usize);
    let (k, block) = (16u32, 4usize);
    let n = SIZE as usize;
    let configs = [
        (IntegratorKind::Pt, Weights::Power),
        (IntegratorKind::Lt, Weights::Power),
        (IntegratorKind::Bdpt, Weights::Power),
        (IntegratorKind::Bdpt, Weights::Paper),
    ];
    let blocks = (n / block) * (n / block);
    let limit = student_t_quantile(1e-3 / (blocks * configs.len()) as f64, (k - 1) as f64);
    for (ci, &(integrator, weights)) in configs.iter().enumerate() {
        let runs = common::render_runs(&scene, SIZE, k, |i| RenderSettings {
            spp: Some(128),
            integrator,
            weights,
            seed: 500 * ci as u32 + i,
            ..Default::default()
        });
        let mut worst = 0.0f64;
        for (exact, m, se) in common::blocks_against_exact(&runs, 0, &expected, n, block) {
            if exact == 0.0 {
                // Off the floor nothing is lit, exactly.
                assert_eq!(m, 0.0, "{integrator:?}: light off the floor");
                continue;
            }
            // Pixels wholly on the floor have no variance for pt (the light is one
            // direction): the rounding of the estimate is its error there.
            let t = (m - exact) / se.max(1e-5 * exact);
            worst = worst.max(t.abs());
        }
        eprintln!(
            "directional: {}/{}: max |t| {worst:.2} (limit {limit:.2})",
            integrator.name(),
            weights.name()
        );
        assert!(worst < limit, "{integrator:?}/{weights:?}: |t| {worst:.2}");
    }
}
