//! KHR_lights_punctual spot lights against their closed form: a Lambertian floor
//! (albedo ρ = 0.5) under a spot pointing straight down from height h = 1 has, at a
//! floor point at distance r from the light, radiance
//! L = ρ/π · I · falloff(cos θ) · (h / r) / r², with cos θ = h / r
//! and the specification's falloff. Nothing else is in the scene, so there is no
//! indirect light. Every integrator must reproduce it: `pt` through next-event
//! estimation, `lt` through the spot's cone sampling and the splats, `bdpt` through both.
//! Checked by hand: the cone pdf made 2% too large moves `lt` to 15 standard errors
//! (limit 7.05).

mod common;

use glam::Vec3;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::lights::spot_falloff;
use halfway::render::RenderSettings;
use halfway::stats::student_t_quantile;

const SIZE: u32 = 32;

/// The closed form, averaged over each pixel's footprint (box filter) on a 12×12 grid.
fn analytic_image(scene: &halfway::scene::Scene) -> Vec<f64> {
    let camera = common::camera(scene, SIZE, SIZE);
    let (w, h) = (camera.width, camera.height);
    let light = &scene.punctual_lights[0];
    let (inner, outer) = match light.kind {
        halfway::scene::PunctualKind::Spot {
            inner_cone,
            outer_cone,
        } => (inner_cone.cos(), outer_cone.cos()),
        _ => panic!("not a spot light"),
    };
    let g = 12;
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0f64;
            for raster in common::pixel_grid(x, y, g) {
                let Some(p) = common::floor_hit(&camera.generate_ray(raster)) else {
                    continue;
                };
                let d = p - light.position;
                let r = d.length();
                let cos_spot = (d / r).dot(light.direction);
                let cos_floor = (-d / r).dot(Vec3::Y);
                let e =
                    light.intensity.x * spot_falloff(cos_spot, inner, outer) * cos_floor / (r * r);
                sum += (0.5 / std::f32::consts::PI * e) as f64;
            }
            out.push(sum / (g * g) as f64);
        }
    }
    out
}

#[test]
fn spot_light_matches_its_closed_form_with_every_integrator() {
    let scene = common::load("scenes/spot/spot.gltf");
    let expected = analytic_image(&scene);
    let (k, block) = (16u32, 4usize);
    let n = SIZE as usize;
    let blocks = (n / block) * (n / block);
    let configs = [
        (IntegratorKind::Pt, Weights::Power),
        (IntegratorKind::Lt, Weights::Power),
        (IntegratorKind::Bdpt, Weights::Power),
        (IntegratorKind::Bdpt, Weights::Paper),
    ];
    let brightest = (0..blocks)
        .map(|b| {
            let (bx, by) = (b % (n / block), b / (n / block));
            let mut s = 0.0;
            for y in by * block..(by + 1) * block {
                for x in bx * block..(bx + 1) * block {
                    s += expected[y * n + x];
                }
            }
            s / (block * block) as f64
        })
        .fold(0.0f64, f64::max);
    let limit = student_t_quantile(1e-3 / (blocks * configs.len()) as f64, (k - 1) as f64);
    for (ci, &(integrator, weights)) in configs.iter().enumerate() {
        let runs = common::render_runs(&scene, SIZE, k, |i| RenderSettings {
            spp: Some(32),
            integrator,
            weights,
            seed: 300 * ci as u32 + i,
            ..Default::default()
        });
        let mut worst = 0.0f64;
        let mut tested = 0;
        for (b, (exact, m, se)) in common::blocks_against_exact(&runs, 0, &expected, n, block)
            .into_iter()
            .enumerate()
        {
            // Blocks that the cone barely grazes (a few lit pixels at its edge) have
            // a skewed distribution that K renders cannot estimate; they hold under
            // 0.1% of the brightest block's light and are left out.
            if exact < 1e-3 * brightest {
                continue;
            }
            tested += 1;
            let t = (m - exact) / se.max(1e-4 * exact);
            if t.abs() > worst && std::env::var_os("HALFWAY_TEST_VERBOSE").is_some() {
                eprintln!("  block {b}: {m:.6} ± {se:.6}, exact {exact:.6}");
            }
            worst = worst.max(t.abs());
        }
        eprintln!(
            "spot: {}/{}: max |t| {worst:.2} over {tested} blocks (limit {limit:.2})",
            integrator.name(),
            weights.name()
        );
        assert!(tested >= 6, "only {tested} blocks tested");
        assert!(
            worst < limit,
            "{integrator:?}/{weights:?}: a block is {worst:.2} standard errors from the closed form"
        );
    }
    // The closed form itself is not trivial: the cone lights part of the image only.
    let lit = expected.iter().filter(|&&v| v > 0.0).count();
    assert!(
        lit > expected.len() / 8 && lit < expected.len(),
        "{lit} lit pixels"
    );
}
