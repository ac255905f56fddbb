//! `--write-strategies`: one image per strategy (s, t). The weighted images sum to the
//! render; the unweighted images of one path length are each an unbiased estimate of
//! that length's light wherever their strategy can sample it, so they agree with each
//! other (and, in the furnace, with the analytic ρ^(n−2)·Le).

mod common;

use halfway::accel::Backend;
use halfway::integrator::bdpt::strategy_index;
use halfway::integrator::pool::Estimator;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::{RenderResult, RenderSettings};
use halfway::stats::student_t_quantile;

fn settings(depth: u32, seed: u32, spp: u32, max_depth: Option<u32>) -> RenderSettings {
    RenderSettings {
        spp: Some(spp),
        integrator: IntegratorKind::Bdpt,
        weights: Weights::Power,
        seed,
        max_depth,
        record_strategies: Some(depth),
        ..Default::default()
    }
}

/// Mean over the pixels of block (bx, by), channel c, of strategy k's image.
fn block_mean(
    r: &RenderResult,
    k: usize,
    weighted: bool,
    block: (usize, usize, usize),
    c: usize,
) -> f64 {
    let sf = r.strategies.as_ref().expect("strategy images");
    let img = sf.image(k, weighted, r.spp);
    let (bx, by, size) = block;
    let w = r.width as usize;
    let mut s = 0.0f64;
    for y in by * size..(by + 1) * size {
        for x in bx * size..(bx + 1) * size {
            s += img[y * w + x][c] as f64;
        }
    }
    s / (size * size) as f64
}

#[test]
fn weighted_strategy_images_sum_to_the_render() {
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let depth = 3;
    let r = common::render_scene(
        &scene,
        32,
        32,
        &settings(depth, 1, 4, Some(depth)),
        Backend::Bvh,
    );
    check_sum(&r);
    // Strategies beyond the recorded depth are not there, the others are.
    let sf = r.strategies.as_ref().unwrap();
    assert_eq!(sf.count, strategy_index(0, depth as usize + 2) + 1);
}

/// With merging (`vcm`, on the scene whose caustic only merges reach) and with
/// chosen joins (`--joins`, a quarter light subpath per sample): the merges have
/// images of their own after the joins', and all of them sum to the render.
#[test]
fn weighted_strategy_images_sum_to_the_render_with_merges_and_chosen_joins() {
    let scene = common::load("scenes/mirror-caustic/mirror-caustic.gltf");
    let depth = 4;
    for (integrator, estimator) in [
        (IntegratorKind::Vcm, Estimator::default()),
        (
            IntegratorKind::Bdpt,
            Estimator {
                light_paths: 0.25,
                joins: Some(2),
                ..Default::default()
            },
        ),
    ] {
        let r = common::render_scene(
            &scene,
            32,
            32,
            &RenderSettings {
                integrator,
                estimator,
                ..settings(depth, 1, 4, Some(depth))
            },
            Backend::Bvh,
        );
        check_sum(&r);
        let sf = r.strategies.as_ref().unwrap();
        let joins = strategy_index(0, depth as usize + 2) + 1;
        let merges = integrator == IntegratorKind::Vcm;
        assert_eq!(sf.count, joins * (1 + merges as usize));
        if merges {
            // Merges carry light: the caustic in the mirror, at least.
            let merged: f64 = (joins..sf.count)
                .map(|k| {
                    sf.image(k, true, r.spp)
                        .iter()
                        .flatten()
                        .map(|&v| v as f64)
                        .sum::<f64>()
                })
                .sum();
            assert!(merged > 0.0, "no merge recorded");
        }
    }
}

/// The weighted strategy images sum to the render, pixel by pixel.
fn check_sum(r: &RenderResult) {
    let sf = r.strategies.as_ref().unwrap();
    let images: Vec<Vec<[f32; 3]>> = (0..sf.count).map(|k| sf.image(k, true, r.spp)).collect();
    let mut worst = 0.0f64;
    for (i, p) in r.pixels.iter().enumerate() {
        for c in 0..3 {
            let sum: f64 = images.iter().map(|im| im[i][c] as f64).sum();
            let err = (sum - p[c] as f64).abs() / (p[c].abs() as f64 + 1e-3);
            worst = worst.max(err);
        }
    }
    assert!(
        worst < 1e-4,
        "Σ weighted strategies differs from the image by {worst}"
    );
}

#[test]
fn unweighted_strategies_match_the_furnace() {
    let scene = common::load("scenes/furnace/furnace.gltf");
    let (k, depth) = (8u32, 3u32);
    let runs: Vec<RenderResult> = (0..k)
        .map(|i| {
            common::render_scene(
                &scene,
                32,
                32,
                &settings(depth, 40 + i, 4, None),
                Backend::Bvh,
            )
        })
        .collect();
    let tests = (2..=depth as usize + 2).sum::<usize>();
    let limit = student_t_quantile(1e-3 / tests as f64, (k - 1) as f64);
    for n in 2..=depth as usize + 2 {
        let expected = 0.5f64.powi(n as i32 - 2);
        for t in 1..=n {
            let s = n - t;
            let v: Vec<f64> = runs
                .iter()
                .map(|r| block_mean(r, strategy_index(s, t), false, (0, 0, 32), 0))
                .collect();
            let (m, se) = common::mean_se(&v);
            // Emitter hits (s = 0) are exact here (cosine sampling of a Lambertian
            // leaves β = ρ^k): their spread is float rounding, hence the floor.
            let z = (m - expected) / se.max(1e-5 * expected);
            eprintln!("furnace ({s},{t}): {m:.5} ± {se:.5}, expected {expected} (t = {z:.2})");
            assert!(
                z.abs() < limit,
                "({s},{t}): {m} ± {se}, expected {expected}"
            );
            assert!(se < 0.05 * expected, "({s},{t}): no power ({se})");
        }
    }
}

/// The glossy scene has no delta surfaces, so every strategy with s ≥ 1 samples every
/// path (s = 0 cannot reach its point light and is left out).
#[test]
fn unweighted_strategies_of_one_length_agree_on_the_glossy_scene() {
    let scene = common::load("scenes/glossy/glossy.gltf");
    let (k, depth, size, block) = (12u32, 2u32, 64usize, 16usize);
    let runs: Vec<RenderResult> = (0..k)
        .map(|i| {
            common::render_scene(
                &scene,
                size as u32,
                size as u32,
                &settings(depth, 90 + i, 8, None),
                Backend::Bvh,
            )
        })
        .collect();
    let nb = size / block;
    let mut cases = Vec::new();
    for n in 3..=depth as usize + 2 {
        for s in 2..n {
            cases.push((n, s));
        }
    }
    let m_tests = cases.len() * nb * nb * 3;
    let limit = student_t_quantile(1e-3 / m_tests as f64, (k - 1) as f64);
    for &(n, s) in &cases {
        let t = n - s;
        let mut worst = 0.0f64;
        for by in 0..nb {
            for bx in 0..nb {
                for c in 0..3 {
                    let est = |s: usize, t: usize| -> Vec<f64> {
                        runs.iter()
                            .map(|r| block_mean(r, strategy_index(s, t), false, (bx, by, block), c))
                            .collect()
                    };
                    let (m, se) = common::mean_se(&est(s, t));
                    let (m1, se1) = common::mean_se(&est(1, n - 1));
                    let (z, _) = common::welch(m, se, k as usize, m1, se1, k as usize);
                    worst = worst.max(z.abs());
                }
            }
        }
        eprintln!(
            "glossy ({s},{t}) vs (1,{}): max |t| {worst:.2} (limit {limit:.2})",
            n - 1
        );
        assert!(
            worst < limit,
            "({s},{t}) differs from (1,{}) by {worst:.2} standard errors",
            n - 1
        );
    }
}
