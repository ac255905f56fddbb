//! The furnace: inside a closed sphere of Lambertian albedo ρ emitting Le everywhere,
//! the radiance is Le / (1 − ρ) in every direction. Every pixel estimates the same
//! value, so the spread of the pixels gives the standard error of their mean.

mod common;

use halfway::accel::Backend;
use halfway::integrator::Weights;
use halfway::render::RenderSettings;
use halfway::sampler::SamplerKind;

fn check(weights: Weights, sampler: SamplerKind) {
    let scene = common::load("scenes/furnace/furnace.gltf");
    let settings = RenderSettings {
        spp: Some(8),
        weights,
        sampler,
        seed: 11,
        ..Default::default()
    };
    let r = common::render_scene(&scene, 48, 48, &settings, Backend::Bvh);
    let expected = 1.0 / (1.0 - 0.5);
    let v: Vec<f64> = r.pixels.iter().map(|p| p[1] as f64).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let se = (var / n).sqrt();
    assert!(
        (mean - expected).abs() < 3.0 * se,
        "{weights:?}/{sampler:?}: mean {mean} vs {expected}, standard error {se}"
    );
    assert!(se < 0.02, "the test has no power: standard error {se}");
}

#[test]
fn furnace_power_stratified() {
    check(Weights::Power, SamplerKind::Stratified);
}

#[test]
fn furnace_nee_sobol() {
    check(Weights::Nee, SamplerKind::Sobol);
}

#[test]
fn furnace_with_max_depth_is_the_truncated_series() {
    // With at most D scattering events the answer is Le·(1 + ρ + … + ρ^D).
    let scene = common::load("scenes/furnace/furnace.gltf");
    for depth in [0u32, 1, 3] {
        let settings = RenderSettings {
            spp: Some(8),
            max_depth: Some(depth),
            seed: 5,
            ..Default::default()
        };
        let r = common::render_scene(&scene, 32, 32, &settings, Backend::Bvh);
        let expected: f64 = (0..=depth).map(|k| 0.5f64.powi(k as i32)).sum();
        let v: Vec<f64> = r.pixels.iter().map(|p| p[0] as f64).collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let se = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        assert!(
            (mean - expected).abs() < 3.0 * se + 1e-6,
            "depth {depth}: {mean} vs {expected} ± {se}"
        );
    }
}
