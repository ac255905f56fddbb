//! Bidirectional path tracing with every weighting converges to the same answers as
//! `pt` and the references: the analytic furnace and Mitsuba's Cornell box.
//!
//! bdpt images carry splats (t = 1), which the film's per-pixel variance does not
//! describe; standard errors come from K independent renders, judged with Student's t
//! (K − 1 degrees of freedom) with a Bonferroni correction over blocks and weightings.
//! Checked by hand once: with the s ≥ 2, t ≥ 2 joins dropped (returning zero), the
//! Cornell test fails for every weighting but `nee` (which gives them no weight).

mod common;

use halfway::accel::Backend;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::{RenderResult, RenderSettings};
use halfway::scene::Scene;
use halfway::stats::student_t_quantile;

const ALL: [Weights; 4] = [
    Weights::Power,
    Weights::Balance,
    Weights::Nee,
    Weights::Paper,
];

fn renders(scene: &Scene, k: u32, spp: u32, size: u32, weights: Weights) -> Vec<RenderResult> {
    (0..k)
        .map(|i| {
            let s = RenderSettings {
                spp: Some(spp),
                integrator: IntegratorKind::Bdpt,
                weights,
                seed: 77 + i,
                ..Default::default()
            };
            common::render_scene(scene, size, size, &s, Backend::Bvh)
        })
        .collect()
}

#[test]
fn bdpt_furnace_is_analytic_for_every_weighting() {
    let scene = common::load("scenes/furnace/furnace.gltf");
    let k = 8;
    for weights in ALL {
        let runs = renders(&scene, k, 4, 32, weights);
        let means: Vec<f64> = runs
            .iter()
            .map(|r| r.pixels.iter().map(|p| p[0] as f64).sum::<f64>() / r.pixels.len() as f64)
            .collect();
        let m = means.iter().sum::<f64>() / k as f64;
        let se =
            (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1) as f64 / k as f64).sqrt();
        let t = (m - 2.0) / se;
        let limit = student_t_quantile(1e-3 / ALL.len() as f64, (k - 1) as f64);
        eprintln!("bdpt/{weights:?} furnace: {m:.5} ± {se:.5} (t = {t:.2}, limit {limit:.2})");
        assert!(t.abs() < limit, "{weights:?}: furnace {m} ± {se}");
        assert!(se < 0.01, "{weights:?}: no power");
    }
}

/// The 256² reference averaged over 2×2 blocks: the box-filtered 128² image.
fn reference_128() -> Vec<[f32; 3]> {
    let (_, _, r) = common::read_exr(&common::root().join("scenes/cornell-box/reference.exr"));
    let mut out = vec![[0f32; 3]; 128 * 128];
    for y in 0..128 {
        for x in 0..128 {
            for c in 0..3 {
                let s = r[(2 * y) * 256 + 2 * x][c]
                    + r[(2 * y) * 256 + 2 * x + 1][c]
                    + r[(2 * y + 1) * 256 + 2 * x][c]
                    + r[(2 * y + 1) * 256 + 2 * x + 1][c];
                out[y * 128 + x][c] = s / 4.0;
            }
        }
    }
    out
}

#[test]
fn bdpt_cornell_box_matches_the_reference_for_every_weighting() {
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let reference = reference_128();
    let (k, size, block) = (16u32, 128usize, 64usize);
    for weights in ALL {
        let runs = renders(&scene, k, 8, size as u32, weights);
        let mut worst = 0.0f64;
        let mut m_count = 0;
        for by in (0..size).step_by(block) {
            for bx in (0..size).step_by(block) {
                for c in 0..3 {
                    let mean_of = |px: &[[f32; 3]]| {
                        let mut s = 0.0f64;
                        for y in by..by + block {
                            for x in bx..bx + block {
                                s += px[y * size + x][c] as f64;
                            }
                        }
                        s / (block * block) as f64
                    };
                    let v: Vec<f64> = runs.iter().map(|r| mean_of(&r.pixels)).collect();
                    let m = v.iter().sum::<f64>() / k as f64;
                    let se = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>()
                        / (k - 1) as f64
                        / k as f64)
                        .sqrt();
                    let z = (m - mean_of(&reference)) / se;
                    worst = worst.max(z.abs());
                    m_count += 1;
                }
            }
        }
        let limit = student_t_quantile(1e-3 / (m_count * ALL.len()) as f64, (k - 1) as f64);
        let mean: Vec<[f32; 3]> = (0..size * size)
            .map(|i| {
                std::array::from_fn(|c| runs.iter().map(|r| r.pixels[i][c]).sum::<f32>() / k as f32)
            })
            .collect();
        let rel = halfway::stats::rel_mse(&mean, &reference);
        eprintln!("bdpt/{weights:?} cornell: max |t| {worst:.2} (limit {limit:.2}), relMSE of the mean {rel:.5}");
        assert!(
            worst < limit,
            "{weights:?}: a block differs by {worst:.2} standard errors"
        );
    }
}

/// The paper's path-tracer weights (`nee`) give the strategies the light walk feeds a
/// weight only where the last bounce before the light is a delta event. In a scene
/// without delta surfaces bdpt/nee therefore skips the light walk, and its image is
/// pt/nee's bit for bit (the light walk draws from sampler dimensions of its own);
/// with a mirror or smooth glass it keeps the walk.
#[test]
fn the_light_walk_is_skipped_where_no_weight_can_use_it() {
    let render = |scene: &Scene, integrator| {
        let s = RenderSettings {
            spp: Some(4),
            integrator,
            weights: Weights::Nee,
            seed: 3,
            ..RenderSettings::default()
        };
        common::render_scene(scene, 24, 24, &s, Backend::Bvh)
    };
    for (path, has_delta) in [
        ("scenes/glossy/glossy.gltf", false),
        ("scenes/spot/spot.gltf", false),
        ("scenes/cornell-box/cornell-box.gltf", true), // its mirror
        ("scenes/caustic/caustic.gltf", true),
    ] {
        let scene = common::load(path);
        assert_eq!(scene.has_delta_surfaces(), has_delta, "{path}");
        let (pt, bdpt) = (
            render(&scene, IntegratorKind::Pt),
            render(&scene, IntegratorKind::Bdpt),
        );
        if has_delta {
            assert!(
                bdpt.rays.extension > pt.rays.extension,
                "{path}: no light walk"
            );
            assert_ne!(pt.pixels, bdpt.pixels, "{path}");
        } else {
            assert_eq!(
                bdpt.rays.extension, pt.rays.extension,
                "{path}: a light walk"
            );
            assert_eq!(bdpt.rays.shadow, pt.rays.shadow, "{path}");
            assert_eq!(pt.pixels, bdpt.pixels, "{path}");
        }
    }
}
