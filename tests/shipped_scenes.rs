//! Every scene shipped in `scenes/` renders with every integrator without a NaN or
//! infinite pixel and without a single sample rejected as NaN at the source.

mod common;

use halfway::accel::Backend;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::RenderSettings;

#[test]
fn every_shipped_scene_renders_clean_with_every_integrator() {
    let mut scenes: Vec<_> = std::fs::read_dir(common::root().join("scenes"))
        .unwrap()
        .filter_map(|e| {
            let dir = e.ok()?.path();
            let name = dir.file_name()?.to_str()?.to_string();
            let file = dir.join(format!("{name}.gltf"));
            file.exists().then_some(file)
        })
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 6, "{scenes:?}");
    for path in &scenes {
        let scene = halfway::scene::load(path, &Default::default()).unwrap();
        for integrator in [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt] {
            for weights in [Weights::Power, Weights::Paper] {
                let s = RenderSettings {
                    spp: Some(2),
                    integrator,
                    weights,
                    ..Default::default()
                };
                // render_scene asserts no NaN/Inf pixel and no rejected sample.
                let r = common::render_scene(&scene, 24, 24, &s, Backend::Bvh);
                let mean: f32 =
                    r.pixels.iter().flatten().sum::<f32>() / (3 * r.pixels.len()) as f32;
                assert!(
                    mean > 0.0,
                    "{}: {integrator:?} renders black",
                    path.display()
                );
            }
        }
    }
}
