//! Stress: the public scene scaled by 10⁻⁴ … 10⁴ and moved 10⁵ and 10⁶ away from the
//! origin (a root node added to a copy of the file) renders the same image as the
//! original with `pt`, `lt` and `bdpt`: per block and channel, K renders of each are
//! compared by Welch's t under a Bonferroni limit over every block, channel, case and
//! integrator. Every render is also free of NaN/Inf pixels and rejected samples
//! (`common::render_scene`).
//!
//! What it found, fixed in the same commit: with the ray-offset constants of a
//! unit-sized scene, the 10⁻⁴ and 10⁴ copies failed for every integrator but `pt` at
//! 10⁴ (worst |t| 14–27 against a limit of 9.6); and before the loader moved far
//! scenes next to the origin, the 10⁵ and 10⁶ copies lost 36–97% of the image's mean
//! (offsets of a few ulps of coordinates near 10⁵ span the whole box).

mod common;

use std::path::Path;

use halfway::integrator::IntegratorKind;
use halfway::render::RenderSettings;
use halfway::stats::student_t_quantile;

const SIZE: u32 = 32;
const SPP: u32 = 16;
const K: u32 = 12;
const BLOCK: usize = 8;

/// Per block and channel, the K renders' (mean, variance of the mean).
type BlockEstimates = Vec<Vec<(f64, f64)>>;

/// Writes a copy of the Cornell box whose scene root is one new node with `transform`
/// (glTF node properties as JSON), next to a copy of its buffer.
fn wrapped_cornell(dir: &Path, name: &str, transform: &str) -> std::path::PathBuf {
    let src = common::root().join("scenes/cornell-box");
    std::fs::copy(src.join("cornell-box.bin"), dir.join("cornell-box.bin")).unwrap();
    let text = std::fs::read_to_string(src.join("cornell-box.gltf")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let nodes = doc["nodes"].as_array_mut().unwrap();
    let children: Vec<usize> = (0..nodes.len()).collect();
    let mut root: serde_json::Value = serde_json::from_str(transform).unwrap();
    root["name"] = "stress root".into();
    root["children"] = children.into();
    nodes.push(root);
    let root_index = nodes.len() - 1;
    doc["scenes"][0]["nodes"] = vec![root_index].into();
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_string(&doc).unwrap()).unwrap();
    path
}

#[test]
fn scaled_and_distant_copies_render_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("original", "{}"),
        ("scale 1e-4", r#"{"scale": [1e-4, 1e-4, 1e-4]}"#),
        ("scale 1e-2", r#"{"scale": [1e-2, 1e-2, 1e-2]}"#),
        ("scale 1e2", r#"{"scale": [1e2, 1e2, 1e2]}"#),
        ("scale 1e4", r#"{"scale": [1e4, 1e4, 1e4]}"#),
        ("moved 1e5", r#"{"translation": [1e5, -1e5, 1e5]}"#),
        ("moved 1e6", r#"{"translation": [1e6, 1e6, -1e6]}"#),
    ];
    let integrators = [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt];
    // estimates[case][integrator][block·channel] = the K (mean, variance) pairs.
    let estimates: Vec<Vec<BlockEstimates>> = cases
        .iter()
        .enumerate()
        .map(|(ci, (name, transform))| {
            let file = wrapped_cornell(dir.path(), &format!("case{ci}"), transform);
            let scene = halfway::scene::load(&file, &Default::default())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            integrators
                .iter()
                .enumerate()
                .map(|(ii, &integrator)| {
                    common::block_estimates(&scene, SIZE, BLOCK, K, |k| RenderSettings {
                        spp: Some(SPP),
                        integrator,
                        seed: 7000 * ci as u32 + 100 * ii as u32 + k,
                        ..Default::default()
                    })
                })
                .collect()
        })
        .collect();
    let per_case = estimates[0][0].len();
    let tests = (cases.len() - 1) * integrators.len() * per_case;
    let limit = student_t_quantile(1e-3 / tests as f64, (K - 1) as f64);
    let mut failures = Vec::new();
    for (ci, (name, _)) in cases.iter().enumerate().skip(1) {
        for (ii, integrator) in integrators.iter().enumerate() {
            let worst = common::worst_welch_t(&estimates[0][ii], &estimates[ci][ii]);
            eprintln!("{name}, {integrator:?}: worst |t| {worst:.2} (limit {limit:.2})");
            if worst > limit {
                failures.push(format!("{name} {integrator:?}: |t| {worst:.2}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{failures:?} over the limit {limit:.2}"
    );
}
