//! Vertex connection and merging (`--integrator vcm`, docs/algorithm.md §6): a
//! consistent estimator, biased at any finite radius, whose bias vanishes as the
//! radius shrinks with the passes. Checked against a converged `bdpt` image of the
//! caustic scene, and on the one kind of path no join can make: a caustic seen in a
//! mirror.
//!
//! `tests/data/vcm/caustic-64.exr` is the caustic scene at 64², `bdpt --weights power`,
//! 8192 samples per pixel, seed 777 (`halfway render scenes/caustic/caustic.gltf
//! --width 64 --height 64 --spp 8192 --integrator bdpt --seed 777`): its noise is a
//! thirty-second of the variance of the 256-sample renders measured against it.
//!
//! Every render here uses the built-in BVH: the default build only.
#![cfg(not(feature = "embree"))]

mod common;

use glam::Vec3A;
use halfway::accel::Backend;
use halfway::integrator::pool::Estimator;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::{RenderResult, RenderSettings};

const SIZE: u32 = 64;

fn vcm(spp: u32, seed: u32, radius: f32, alpha: f32) -> RenderSettings {
    RenderSettings {
        spp: Some(spp),
        integrator: IntegratorKind::Vcm,
        weights: Weights::Power,
        seed,
        estimator: Estimator {
            merge_radius: Some(radius),
            merge_alpha: alpha,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The mean squared bias of `r` against `reference`: per pixel and channel, the
/// squared error less the render's own estimated variance of its mean (an unbiased
/// estimate of the squared bias, up to the reference's own noise).
fn squared_bias(r: &RenderResult, reference: &[[f32; 3]]) -> f64 {
    let mut sum = 0.0;
    for ((p, v), q) in r.pixels.iter().zip(&r.variance).zip(reference) {
        for c in 0..3 {
            sum += (p[c] as f64 - q[c] as f64).powi(2) - v[c] as f64;
        }
    }
    sum / (3 * reference.len()) as f64
}

/// The bias at a fixed radius shrinks with the radius, and with the radius shrinking
/// on the schedule (α = ¾) it falls with the pass count as the schedule predicts from
/// the fixed-radius biases. Pass i merges within r₀·(i + 1)^(−1/8), so 256 passes
/// sweep the radius from r₀ to r₀/2; over that range the bias grows as r^γ, γ fitted
/// to the fixed radii r₀ and r₀/2, and a mean over N passes has squared bias
/// B(r₀)·mean((i + 1)^(−γ/8))² (each pass's estimate is weighted for its own radius
/// alone, so the passes' biases average).
///
/// Checked by hand once: the 256-pass prediction fitted with γ from r₀ and r₀/4
/// instead (a range the passes never reach) is 2.6 times too small.
#[test]
fn vcm_bias_shrinks_with_the_radius_and_the_passes() {
    let scene = common::load("scenes/caustic/caustic.gltf");
    let (w, h, reference) = common::read_exr(&common::root().join("tests/data/vcm/caustic-64.exr"));
    assert_eq!((w, h), (SIZE, SIZE));
    let render = |s: &RenderSettings| common::render_scene(&scene, SIZE, SIZE, s, Backend::Bvh);
    // Fixed radii, large enough for the bias to stand well above the estimate's
    // noise (about 1e-5 at 64 samples per pixel).
    let r0 = 0.12f32;
    let radii = [r0, r0 / 2f32.sqrt(), r0 / 2.0];
    let fixed: Vec<f64> = radii
        .iter()
        .map(|&r| squared_bias(&render(&vcm(64, 1, r, 1.0)), &reference))
        .collect();
    for (r, b) in radii.iter().zip(&fixed) {
        eprintln!("fixed radius {r:.4}: squared bias {b:.3e}");
    }
    assert!(
        fixed[0] > 1.3 * fixed[1] && fixed[1] > 1.3 * fixed[2],
        "the bias does not shrink with the radius: {fixed:?}"
    );
    // bias ∝ r^γ: squared bias ∝ r^(2γ).
    let gamma = (fixed[0] / fixed[2]).ln() / 2f64.ln() / 2.0;
    eprintln!("bias ∝ r^{gamma:.2} from r₀ to r₀/2");
    let alpha = 0.75f64;
    let predicted = |n: u32| {
        let mean: f64 = (0..n)
            .map(|i| ((i + 1) as f64).powf(gamma * (alpha - 1.0) / 2.0))
            .sum::<f64>()
            / n as f64;
        fixed[0] * mean * mean
    };
    for n in [16u32, 256] {
        let got = squared_bias(&render(&vcm(n, 2, r0, alpha as f32)), &reference);
        let want = predicted(n);
        eprintln!("{n} passes shrinking from {r0}: squared bias {got:.3e}, predicted {want:.3e}");
        assert!(
            got < 1.4 * want && got > want / 1.4,
            "{n} passes: squared bias {got:.3e}, the schedule predicts {want:.3e}"
        );
    }
}

/// The caustic behind the camera, seen only in the mirror (`scenes/mirror-caustic`):
/// its specular–diffuse–specular paths have one strategy in `pt` and `bdpt`, the eye
/// walk hitting the small light through the glass, and merging in `vcm`. Over K
/// independent renders at the same samples per pixel, the caustic's mean has a
/// relative standard error of a few percent with `vcm` and far more with the others,
/// and the three means agree (`vcm` within the others' error bars).
#[test]
fn merging_finds_a_caustic_seen_in_a_mirror() {
    let scene = common::load("scenes/mirror-caustic/mirror-caustic.gltf");
    let camera = common::camera(&scene, SIZE, SIZE);
    // The caustic's centre under the sphere, reflected in the mirror (z = −0.98).
    let image = Vec3A::new(0.0, 0.0, -0.98 - (0.6 + 0.98));
    let centre = camera.raster_from(camera.origin, image).expect("in view");
    let roi: Vec<usize> = (0..SIZE * SIZE)
        .filter(|&p| {
            let (x, y) = ((p % SIZE) as f32 + 0.5, (p / SIZE) as f32 + 0.5);
            (x - centre.x).powi(2) + (y - centre.y).powi(2) <= 3.0f32.powi(2)
        })
        .map(|p| p as usize)
        .collect();
    assert!(roi.len() > 20, "{} pixels", roi.len());
    const K: u32 = 8;
    let mut stats = Vec::new();
    for integrator in [
        IntegratorKind::Pt,
        IntegratorKind::Bdpt,
        IntegratorKind::Vcm,
    ] {
        let means: Vec<f64> = (0..K)
            .map(|i| {
                let r = common::render_scene(
                    &scene,
                    SIZE,
                    SIZE,
                    &RenderSettings {
                        spp: Some(32),
                        integrator,
                        seed: 100 + i,
                        ..Default::default()
                    },
                    Backend::Bvh,
                );
                roi.iter()
                    .map(|&p| r.pixels[p].iter().map(|&c| c as f64).sum::<f64>() / 3.0)
                    .sum::<f64>()
                    / roi.len() as f64
            })
            .collect();
        let (m, se) = common::mean_se(&means);
        eprintln!(
            "{}: caustic mean {m:.4} ± {se:.4} (relative {:.3})",
            integrator.name(),
            se / m
        );
        stats.push((m, se));
    }
    let [(pt, pt_se), (bdpt, bdpt_se), (vcm, vcm_se)] = stats[..] else {
        unreachable!()
    };
    assert!(vcm_se / vcm < 0.05, "vcm: relative error {}", vcm_se / vcm);
    for (name, m, se) in [("pt", pt, pt_se), ("bdpt", bdpt, bdpt_se)] {
        assert!(
            se / m > 4.0 * vcm_se / vcm,
            "{name} converges as fast as vcm"
        );
        assert!(
            (m - vcm).abs() < 4.0 * (se * se + vcm_se * vcm_se).sqrt(),
            "{name}'s mean {m} ± {se} disagrees with vcm's {vcm} ± {vcm_se}"
        );
    }
}
