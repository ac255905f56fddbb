//! Light tracing (`lt`, t = 1) against known answers and against `pt`: this checks the
//! light walk, the camera's importance and the splat normalisation.
//!
//! Splatted images spread one light path over several pixels, so the per-pixel
//! variance the film keeps does not describe them; their standard errors come from K
//! independent renders instead, judged with Student's t (K − 1 degrees of freedom).

mod common;

use halfway::accel::Backend;
use halfway::integrator::IntegratorKind;
use halfway::render::{RenderResult, RenderSettings};
use halfway::scene::Scene;
use halfway::stats::student_t_quantile;

fn renders(
    scene: &Scene,
    k: u32,
    spp: u32,
    size: u32,
    integrator: IntegratorKind,
) -> Vec<RenderResult> {
    (0..k)
        .map(|i| {
            let s = RenderSettings {
                spp: Some(spp),
                integrator,
                seed: 1000 + i,
                ..Default::default()
            };
            common::render_scene(scene, size, size, &s, Backend::Bvh)
        })
        .collect()
}

#[test]
fn lt_furnace_is_analytic() {
    let scene = common::load("scenes/furnace/furnace.gltf");
    let k = 8;
    let runs = renders(&scene, k, 16, 48, IntegratorKind::Lt);
    let means: Vec<f64> = runs
        .iter()
        .map(|r| r.pixels.iter().map(|p| p[1] as f64).sum::<f64>() / r.pixels.len() as f64)
        .collect();
    let m = means.iter().sum::<f64>() / k as f64;
    let sd = (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1) as f64).sqrt();
    let t = (m - 2.0) / (sd / (k as f64).sqrt());
    let limit = student_t_quantile(1e-3, (k - 1) as f64);
    eprintln!(
        "lt furnace: {m:.5} ± {:.5}, t = {t:.2} (limit {limit:.2})",
        sd / (k as f64).sqrt()
    );
    assert!(
        t.abs() < limit,
        "lt furnace mean {m} differs from 2 by t = {t}"
    );
    assert!(sd / (k as f64).sqrt() < 0.01, "no power");
}

/// The Cornell box with its mirror made Lambertian: every path is reachable by t = 1.
fn diffuse_cornell() -> (tempfile::TempDir, Scene) {
    let dir = tempfile::tempdir().unwrap();
    let src = common::root().join("scenes/cornell-box");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("cornell-box.gltf")).unwrap())
            .unwrap();
    for m in doc["materials"].as_array_mut().unwrap() {
        if m["name"] == "mirror" {
            m["pbrMetallicRoughness"]["metallicFactor"] = 0.0.into();
            m["pbrMetallicRoughness"]["roughnessFactor"] = 1.0.into();
            m["pbrMetallicRoughness"]["baseColorFactor"] = serde_json::json!([0.5, 0.5, 0.5, 1.0]);
            m["extensions"] =
                serde_json::json!({"KHR_materials_specular": {"specularFactor": 0.0}});
        }
    }
    std::fs::write(
        dir.path().join("cornell-box.gltf"),
        serde_json::to_vec(&doc).unwrap(),
    )
    .unwrap();
    std::fs::copy(
        src.join("cornell-box.bin"),
        dir.path().join("cornell-box.bin"),
    )
    .unwrap();
    let scene =
        halfway::scene::load(&dir.path().join("cornell-box.gltf"), &Default::default()).unwrap();
    (dir, scene)
}

#[test]
fn lt_matches_pt_on_a_diffuse_scene() {
    let (_dir, scene) = diffuse_cornell();
    let size = 128usize;
    let pt = renders(&scene, 1, 64, size as u32, IntegratorKind::Pt).remove(0);
    let k = 16;
    let lt = renders(&scene, k, 16, size as u32, IntegratorKind::Lt);
    let block = 32;
    let mut worst = 0.0f64;
    let mut n = 0;
    let mut mean_rel = 0.0;
    for by in (0..size).step_by(block) {
        for bx in (0..size).step_by(block) {
            for c in 0..3 {
                let block_mean = |px: &[[f32; 3]]| {
                    let mut s = 0.0f64;
                    for y in by..by + block {
                        for x in bx..bx + block {
                            s += px[y * size + x][c] as f64;
                        }
                    }
                    s / (block * block) as f64
                };
                let lts: Vec<f64> = lt.iter().map(|r| block_mean(&r.pixels)).collect();
                let m = lts.iter().sum::<f64>() / k as f64;
                let var_lt =
                    lts.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1) as f64 / k as f64;
                let mut var_pt = 0.0;
                for y in by..by + block {
                    for x in bx..bx + block {
                        var_pt += pt.variance[y * size + x][c] as f64;
                    }
                }
                var_pt /= ((block * block) as f64).powi(2);
                let p = block_mean(&pt.pixels);
                let z = (m - p) / (var_lt + var_pt).sqrt();
                worst = worst.max(z.abs());
                mean_rel += (m - p).abs() / p.max(1e-6);
                n += 1;
            }
        }
    }
    // The lt variance dominates: Student's t with K − 1 degrees of freedom, Bonferroni.
    let limit = student_t_quantile(1e-3 / n as f64, (k - 1) as f64);
    eprintln!(
        "lt vs pt: max |z| {worst:.2} (limit {limit:.2}), mean relative block difference {:.4}",
        mean_rel / n as f64
    );
    assert!(
        worst < limit,
        "lt and pt differ by {worst:.2} standard errors"
    );
}
