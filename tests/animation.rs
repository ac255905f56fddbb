//! Skins, morph targets and animation sampling against independent numbers: every
//! posed vertex, normal and tangent of `tests/data/animation/expected.json`, which
//! `pose_reference.py` computes apart from the loader (numpy, from the specification),
//! for a file built to cover the cases (rigged.gltf) and the corpus's animated files.

mod common;

use std::path::Path;

use halfway::scene::{load, AnimationChoice, LoadOptions, PoseChoice};
use serde_json::Value;

fn options(animation: &Value, time: f64) -> LoadOptions {
    let animation = match animation {
        Value::Null => None,
        Value::String(s) if s == "all" => Some(AnimationChoice::All),
        Value::String(s) => Some(AnimationChoice::Named(s.clone())),
        Value::Number(n) => Some(AnimationChoice::Named(n.to_string())),
        other => panic!("animation {other}"),
    };
    LoadOptions {
        pose: animation.map(|animation| PoseChoice { animation, time }),
        ..LoadOptions::default()
    }
}

fn vec3s(v: &Value) -> Vec<[f64; 3]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = p.as_array().unwrap();
            [0, 1, 2].map(|i| p[i].as_f64().unwrap())
        })
        .collect()
}

#[test]
fn posed_vertices_match_an_independent_computation() {
    let root = common::root();
    let text = std::fs::read_to_string(root.join("tests/data/animation/expected.json")).unwrap();
    let expected: Value = serde_json::from_str(&text).unwrap();
    let mut checked = 0;
    for case in expected["cases"].as_array().unwrap() {
        let file = root.join(case["file"].as_str().unwrap());
        let time = case["time"].as_f64().unwrap();
        let label = format!("{} {} at {time} s", file.display(), case["animation"]);
        let scene = load(&file, &options(&case["animation"], time)).unwrap();
        assert_eq!(scene.world_offset, glam::DVec3::ZERO, "{label}");
        let g = &scene.geometry;
        let positions = vec3s(&case["positions"]);
        let normals = vec3s(&case["normals"]);
        assert_eq!(g.positions.len(), positions.len(), "{label}");
        // Single precision on coordinates of a few units, composed through a few
        // matrices: a few ulps of the scene's size.
        let size = positions
            .iter()
            .flatten()
            .fold(1.0f64, |m, &c| m.max(c.abs()));
        for (i, (p, q)) in g.positions.iter().zip(&positions).enumerate() {
            let d = (0..3)
                .map(|k| (p[k] as f64 - q[k]).abs())
                .fold(0.0, f64::max);
            assert!(d < 2e-6 * size, "{label}: vertex {i}: {p} against {q:?}");
        }
        for (i, (n, m)) in g.normals.iter().zip(&normals).enumerate() {
            if m == &[0.0; 3] {
                continue;
            }
            let d = (0..3)
                .map(|k| (n[k] as f64 - m[k]).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-5, "{label}: normal {i}: {n} against {m:?}");
        }
        for (i, (t, m)) in g.tangents.iter().zip(vec3s(&case["tangents"])).enumerate() {
            if m == [0.0; 3] {
                continue;
            }
            let d = (0..3)
                .map(|k| (t[k] as f64 - m[k]).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-5, "{label}: tangent {i}: {t} against {m:?}");
        }
        checked += positions.len();
    }
    assert!(checked > 3000, "{checked} vertices");
}

/// Each case of the reference differs from the file's own pose: a loader that ignored
/// the animation would fail the test above.
#[test]
fn every_posed_case_moves_something() {
    let root = common::root();
    let text = std::fs::read_to_string(root.join("tests/data/animation/expected.json")).unwrap();
    let expected: Value = serde_json::from_str(&text).unwrap();
    for case in expected["cases"].as_array().unwrap() {
        if case["animation"].is_null() {
            continue;
        }
        let file = root.join(case["file"].as_str().unwrap());
        let rest = load(&file, &LoadOptions::default()).unwrap();
        let positions = vec3s(&case["positions"]);
        let moved = rest
            .geometry
            .positions
            .iter()
            .zip(&positions)
            .map(|(p, q)| {
                (0..3)
                    .map(|k| (p[k] as f64 - q[k]).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(
            moved > 1e-3,
            "{}: {} moves nothing",
            file.display(),
            case["animation"]
        );
    }
}

fn rigged() -> Value {
    let root = common::root();
    serde_json::from_str(
        &std::fs::read_to_string(root.join("tests/data/animation/rigged.gltf")).unwrap(),
    )
    .unwrap()
}

fn write(dir: &Path, doc: &Value) -> std::path::PathBuf {
    let p = dir.join("scene.gltf");
    std::fs::write(&p, serde_json::to_vec(doc).unwrap()).unwrap();
    p
}

fn named(name: &str, time: f64) -> LoadOptions {
    LoadOptions {
        pose: Some(PoseChoice {
            animation: AnimationChoice::Named(name.into()),
            time,
        }),
        ..LoadOptions::default()
    }
}

#[test]
fn an_unknown_animation_is_refused_naming_the_ones_there_are() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), &rigged());
    let e = load(&p, &named("Walk", 1.0)).unwrap_err().to_string();
    assert!(
        e.contains("scene.gltf") && e.contains("no animation 'Walk'"),
        "{e}"
    );
    assert!(e.contains("0 'Pose'") && e.contains("1 'Box'"), "{e}");
    // By index where no animation has that name.
    let s = load(&p, &named("1", 0.7)).unwrap();
    assert_eq!(s.pose.as_deref(), Some("animation 1 'Box' at 0.7 s"));
    // A file without animations cannot be posed by one.
    let mut doc = rigged();
    doc.as_object_mut().unwrap().remove("animations");
    let p = write(dir.path(), &doc);
    let first = LoadOptions {
        pose: Some(PoseChoice {
            animation: AnimationChoice::First,
            time: 1.0,
        }),
        ..LoadOptions::default()
    };
    let e = load(&p, &first).unwrap_err().to_string();
    assert!(e.contains("has no animations"), "{e}");
}

#[test]
fn a_damaged_animation_refuses_the_file_only_when_chosen() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = rigged();
    // Box's rotation keys: the output accessor of the translation (3 components).
    doc["animations"][1]["samplers"][1]["output"] =
        doc["animations"][1]["samplers"][0]["output"].clone();
    let p = write(dir.path(), &doc);
    let e = load(&p, &named("Box", 1.0)).unwrap_err().to_string();
    assert!(
        e.contains("animations[1].samplers[1].output") && e.contains("VEC3"),
        "{e}"
    );
    let s = load(&p, &named("Pose", 1.0)).unwrap();
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("animations[1]") && w.contains("ignored")),
        "{:?}",
        s.warnings
    );
    assert!(s.animations[1].error.is_some() && s.animations[0].error.is_none());
    // Keyframe times out of order: the morph weights' values (0, 0, 0, 0, 1, 0, …).
    let mut doc = rigged();
    doc["animations"][1]["samplers"][0]["input"] =
        doc["animations"][0]["samplers"][3]["output"].clone();
    let p = write(dir.path(), &doc);
    let e = load(&p, &named("Box", 1.0)).unwrap_err().to_string();
    assert!(
        e.contains("animations[1].samplers[0].input") && e.contains("not strictly increasing"),
        "{e}"
    );
}

#[test]
fn channels_without_a_node_are_skipped_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = rigged();
    doc["animations"][0]["channels"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"sampler": 0, "target": {"path": "pointer",
            "extensions": {"KHR_animation_pointer": {"pointer": "/materials/0/pbrMetallicRoughness/roughnessFactor"}}}}));
    let p = write(dir.path(), &doc);
    let s = load(&p, &named("Pose", 1.0)).unwrap();
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("1 animation channel(s) target no node")),
        "{:?}",
        s.warnings
    );
    assert_eq!(s.animations[0].channels, 4);
}

#[test]
fn info_lists_the_animations_and_the_pose() {
    let root = common::root();
    let file = root.join("tests/data/animation/rigged.gltf");
    let out = common::halfway(&[
        "info",
        file.to_str().unwrap(),
        "--frame-time",
        "1.25",
        "--animation",
        "Pose",
    ]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("animation 0  'Pose': 4 channels, 2.500 s (0.000 to 2.500 s)"),
        "{text}"
    );
    assert!(
        text.contains("animation 1  'Box': 3 channels, 1.500 s (0.500 to 2.000 s)"),
        "{text}"
    );
    assert!(
        text.contains("pose         animation 0 'Pose' at 1.25 s"),
        "{text}"
    );
    assert!(text.contains("1 skinned, 1 morphed"), "{text}");
}

/// The frame is part of what a split render's parts must share: the scene's content
/// digest differs between frames and not between two loads of one frame.
#[test]
fn the_frame_is_part_of_the_scene_digest() {
    let root = common::root();
    let file = root.join("tests/data/animation/rigged.gltf");
    let a = load(&file, &named("Pose", 1.0)).unwrap().content_digest;
    let b = load(&file, &named("Pose", 1.0)).unwrap().content_digest;
    let c = load(&file, &named("Pose", 1.5)).unwrap().content_digest;
    let d = load(&file, &LoadOptions::default()).unwrap().content_digest;
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a, d);
}

/// A skinned mesh far from the file's origin keeps the precision of one near it: it
/// is posed relative to its node, and the scene moved next to the origin after.
#[test]
fn a_skinned_mesh_far_away_keeps_its_precision() {
    let far = 1.0e5;
    let mut near = rigged();
    near["scenes"][0]["nodes"] = serde_json::json!([0, 4]);
    let mut moved = near.clone();
    moved["nodes"][0]["translation"] = serde_json::json!([far, 0.0, 0.0]);
    moved["nodes"][4]["matrix"][12] = serde_json::json!(far + 5.0);
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), &near);
    let a = load(&p, &named("Pose", 1.3)).unwrap();
    let q = dir.path().join("far.gltf");
    std::fs::write(&q, serde_json::to_vec(&moved).unwrap()).unwrap();
    let b = load(&q, &named("Pose", 1.3)).unwrap();
    assert!(b.world_offset.x > 0.9 * far, "{:?}", b.world_offset);
    let mut worst = 0f64;
    for (p, q) in a.geometry.positions.iter().zip(&b.geometry.positions) {
        let q = q.as_dvec3() + b.world_offset - glam::DVec3::new(far, 0.0, 0.0);
        let p = p.as_dvec3() + a.world_offset;
        worst = worst.max((p - q).abs().max_element());
    }
    // Single precision at 10⁵ would be 2⁻⁷ ≈ 8·10⁻³; near the origin, a few 10⁻⁷.
    assert!(worst < 1e-5, "{worst}");
}
