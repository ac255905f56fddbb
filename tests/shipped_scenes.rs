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
        // A scene without lights is lit by the studio, as `render` lights it.
        let studio = halfway::lights::Lights::build(&scene).is_empty();
        let render = |s: &RenderSettings| {
            if studio {
                common::with_environment(halfway::environment::Environment::studio(), || {
                    common::render_scene(&scene, 24, 24, s, Backend::Bvh)
                })
            } else {
                common::render_scene(&scene, 24, 24, s, Backend::Bvh)
            }
        };
        // Light tracing cannot see a scene the camera sees only in mirrors and
        // through smooth glass: there it must be exactly black.
        let only_delta = common::sees_delta_surface(&scene, 24, 24)
            .iter()
            .all(|&d| d);
        for integrator in [
            IntegratorKind::Pt,
            IntegratorKind::Lt,
            IntegratorKind::Bdpt,
            IntegratorKind::Vcm,
            IntegratorKind::Auto,
        ] {
            for weights in [Weights::Power, Weights::Paper] {
                let heuristic_only =
                    matches!(integrator, IntegratorKind::Vcm | IntegratorKind::Auto);
                if heuristic_only && weights == Weights::Paper {
                    continue; // vcm and auto weigh with the heuristics only
                }
                let s = RenderSettings {
                    // auto: its probe, then its choice.
                    spp: Some(if integrator == IntegratorKind::Auto {
                        10
                    } else {
                        2
                    }),
                    integrator,
                    weights,
                    ..Default::default()
                };
                // render_scene asserts no NaN/Inf pixel and no rejected sample.
                let r = render(&s);
                let mean: f32 =
                    r.pixels.iter().flatten().sum::<f32>() / (3 * r.pixels.len()) as f32;
                if integrator == IntegratorKind::Lt && only_delta {
                    assert_eq!(mean, 0.0, "{}: lt sees through a mirror", path.display());
                } else {
                    assert!(
                        mean > 0.0,
                        "{}: {integrator:?} renders black",
                        path.display()
                    );
                }
            }
        }
    }
}
