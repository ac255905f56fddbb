//! The public Cornell box against Mitsuba 3's converged reference: the error of a
//! modest render must be what its estimated variance explains, block by block.
//!
//! Blocks are 64×64 pixels at 64 spp (262k samples each): the mirror sphere's caustic
//! makes the per-sample distribution heavy-tailed, and the normal approximation of a
//! block mean needs that many samples to hold (at 32×32 and 32 spp the spread of the
//! z-scores across seeds was visibly wider than normal). The variance is the iid
//! estimate, which over-states the error of stratified and Sobol samples, so the
//! z-scores are conservative; a 3% darkening still moves them by over ten.

mod common;

use halfway::accel::Backend;
use halfway::integrator::Weights;
use halfway::render::RenderSettings;
use halfway::sampler::SamplerKind;

fn reference() -> (Vec<[f32; 3]>, f64) {
    let (w, h, px) = common::read_exr(&common::root().join("scenes/cornell-box/reference.exr"));
    assert_eq!((w, h), (256, 256));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::root().join("scenes/cornell-box/reference.json")).unwrap(),
    )
    .unwrap();
    (px, json["noise_relmse"].as_f64().unwrap())
}

fn check(weights: Weights, sampler: SamplerKind, spp: u32) {
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let settings = RenderSettings {
        spp: Some(spp),
        weights,
        sampler,
        seed: 3,
        ..Default::default()
    };
    let r = common::render_scene(&scene, 256, 256, &settings, Backend::Bvh);
    let (reference, ref_noise) = reference();
    let z = common::block_z_scores(&r.pixels, &r.variance, &reference, ref_noise, 256, 64);
    let limit = common::bonferroni_z(1e-3, z.len());
    let worst = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mean_sq = z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64;
    let rel = halfway::stats::rel_mse(&r.pixels, &reference);
    eprintln!("{weights:?}/{sampler:?} {spp} spp: max |z| {worst:.2} (limit {limit:.2}), mean z² {mean_sq:.3}, relMSE {rel:.4}");
    assert!(
        worst < limit,
        "a block differs from the reference by {worst:.2} standard errors"
    );
    // Mean z² is chi-square/m: 1 ± sqrt(2/m); allow five of those.
    let band = 5.0 * (2.0 / z.len() as f64).sqrt();
    assert!(
        mean_sq < 1.0 + band,
        "mean z² {mean_sq:.3}: errors exceed the noise"
    );
}

#[test]
fn cornell_box_matches_reference_power() {
    check(Weights::Power, SamplerKind::Stratified, 64);
}

#[test]
fn cornell_box_matches_reference_nee_sobol() {
    check(Weights::Nee, SamplerKind::Sobol, 64);
}

#[test]
fn the_z_test_detects_a_darker_image() {
    // The same render scaled by 0.97 must fail: the test has power against small bias.
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let settings = RenderSettings {
        spp: Some(64),
        seed: 4,
        ..Default::default()
    };
    let r = common::render_scene(&scene, 256, 256, &settings, Backend::Bvh);
    let (reference, ref_noise) = reference();
    let dark: Vec<[f32; 3]> = r.pixels.iter().map(|p| p.map(|v| v * 0.97)).collect();
    let z = common::block_z_scores(&dark, &r.variance, &reference, ref_noise, 256, 64);
    let mean_sq = z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64;
    assert!(
        mean_sq > 1.0 + 5.0 * (2.0 / z.len() as f64).sqrt(),
        "mean z² {mean_sq}"
    );
}
