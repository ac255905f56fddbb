//! Compressed glTF against the same data uncompressed: each file in
//! `tests/data/compressed/` was written by the reference encoder beside an
//! uncompressed twin made with the same settings (see `make.sh` there), and against
//! the corpus file it was made from. Damaged streams are refused naming the file.

use std::path::{Path, PathBuf};

use halfway::scene::{load, AnimationChoice, LoadOptions, PoseChoice, Scene};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/compressed")
        .join(name)
}

fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus/blender-roundtrip")
        .join(name)
        .join(format!("{name}.gltf"))
}

fn at(time: f64) -> LoadOptions {
    LoadOptions {
        pose: Some(PoseChoice {
            animation: AnimationChoice::First,
            time,
        }),
        ..LoadOptions::default()
    }
}

fn largest_difference(a: &[glam::Vec3], b: &[glam::Vec3]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).abs().max_element())
        .fold(0.0, f32::max)
}

/// The largest distance from a vertex of one scene to the nearest vertex of the other,
/// both ways (the vertex sets' Hausdorff distance, in the max norm).
fn hausdorff(a: &Scene, b: &Scene) -> f32 {
    let one_way = |a: &[glam::Vec3], b: &[glam::Vec3]| {
        a.iter()
            .map(|p| {
                b.iter()
                    .map(|q| (*p - *q).abs().max_element())
                    .fold(f32::INFINITY, f32::min)
            })
            .fold(0.0, f32::max)
    };
    let (pa, pb) = (&a.geometry.positions, &b.geometry.positions);
    one_way(pa, pb).max(one_way(pb, pa))
}

fn area(s: &Scene) -> f64 {
    (0..s.geometry.triangle_count() as u32)
        .map(|t| {
            let [a, b, c] = s.geometry.triangle(t);
            0.5 * (b - a).cross(c - a).length() as f64
        })
        .sum()
}

#[test]
fn meshopt_decodes_to_exactly_the_uncompressed_twin() {
    let twin = load(&data("suzanne_quantized.gltf"), &LoadOptions::default()).unwrap();
    let packed = load(&data("suzanne_meshopt.gltf"), &LoadOptions::default()).unwrap();
    assert!(
        packed.stats.meshopt_views >= 3,
        "{}",
        packed.stats.meshopt_views
    );
    assert_eq!(twin.stats.meshopt_views, 0);
    let (g, h) = (&twin.geometry, &packed.geometry);
    // Compared whole (not printed: thousands of elements).
    assert!(g.positions == h.positions, "positions differ");
    assert!(g.normals == h.normals, "normals differ");
    assert!(g.uv0 == h.uv0, "texture coordinates differ");
    // The TRIANGLES codec may rotate a triangle's corners (never its winding).
    let rotated = |t: &[u32; 3]| {
        let k = (0..3).min_by_key(|&k| t[k]).unwrap();
        [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
    };
    let canonical =
        |g: &halfway::scene::Geometry| g.indices.iter().map(rotated).collect::<Vec<_>>();
    assert!(canonical(g) == canonical(h), "triangles differ");
}

#[test]
fn meshopt_filters_decode_within_their_quantisation() {
    let twin = load(&data("suzanne_quantized.gltf"), &LoadOptions::default()).unwrap();
    let packed = load(
        &data("suzanne_meshopt_filters.glb"),
        &LoadOptions::default(),
    )
    .unwrap();
    let (g, h) = (&twin.geometry, &packed.geometry);
    assert_eq!(g.triangle_count(), h.triangle_count());
    // The vertex order differs: vertices are matched by their (exactly quantised)
    // position and texture coordinates.
    let key = |p: glam::Vec3, uv: glam::Vec2| [p.x, p.y, p.z, uv.x, uv.y].map(f32::to_bits);
    let twin_normals: std::collections::HashMap<_, _> = (0..g.positions.len())
        .map(|i| (key(g.positions[i], g.uv0[i]), g.normals[i]))
        .collect();
    let mut worst = 0f32;
    for i in 0..h.positions.len() {
        let n = twin_normals
            .get(&key(h.positions[i], h.uv0[i]))
            .unwrap_or_else(|| panic!("vertex {i} has no twin"));
        worst = worst.max((*n - h.normals[i]).abs().max_element());
    }
    // Octahedral normals of 8 bits against 8-bit components: a few hundredths.
    assert!(worst < 0.03, "normals differ by {worst}");
    assert!(
        worst > 0.0,
        "the filtered file should not store the same normals"
    );
}

#[test]
fn compressed_files_keep_the_original_geometry() {
    let original = load(&corpus("02_suzanne"), &LoadOptions::default()).unwrap();
    let extent = original.geometry.bounds().extent().max_element();
    for name in [
        "suzanne_quantized.gltf",
        "suzanne_meshopt.gltf",
        "suzanne_meshopt_filters.glb",
    ] {
        let s = load(&data(name), &LoadOptions::default()).unwrap();
        assert_eq!(s.triangle_count(), original.triangle_count(), "{name}");
        // gltfpack quantises positions to 14 bits of the mesh's extent.
        let d = hausdorff(&s, &original);
        assert!(d <= extent / 16383.0, "{name}: vertices {d} away");
        let (a, b) = (area(&s), area(&original));
        assert!((a - b).abs() < 1e-3 * b, "{name}: area {a} against {b}");
    }
}

#[test]
fn compressed_animations_pose_like_the_twin_and_the_original() {
    for time in [0.3, 0.8, 1.55] {
        let twin = load(&data("cylinder_quantized.gltf"), &at(time)).unwrap();
        let packed = load(&data("cylinder_meshopt_filters.gltf"), &at(time)).unwrap();
        let original = load(&corpus("03_skinned_cylinder"), &at(time)).unwrap();
        assert!(packed.stats.meshopt_views > 0);
        // Quaternion and exponential filters against 16-bit quaternions and floats.
        let d = largest_difference(&twin.geometry.positions, &packed.geometry.positions);
        assert!(d < 2e-3, "{time} s: {d}");
        let extent = original.geometry.bounds().extent().max_element();
        let d = hausdorff(&packed, &original);
        assert!(d < 2e-3 * extent, "{time} s: {d} from the original");
    }
}

/// Two ways of damaging a compressed stream: cut short, or bytes changed. A cut is
/// always an error naming the file and the view; a changed byte is an error or a
/// scene, never a panic.
#[test]
fn damaged_meshopt_streams_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data("suzanne_meshopt.gltf")).unwrap()).unwrap();
    let bin = std::fs::read(data("suzanne_meshopt.bin")).unwrap();
    let file = dir.path().join("suzanne_meshopt.gltf");
    // Cut: each compressed view's stream loses its second half.
    let views = gltf["bufferViews"].as_array().unwrap().len();
    std::fs::write(dir.path().join("suzanne_meshopt.bin"), &bin).unwrap();
    let mut cuts = 0;
    for v in 0..views {
        let mut doc = gltf.clone();
        let ext = &mut doc["bufferViews"][v]["extensions"]["EXT_meshopt_compression"];
        let Some(length) = ext["byteLength"].as_u64() else {
            continue;
        };
        ext["byteLength"] = serde_json::json!(length / 2);
        std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
        let e = load(&file, &LoadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("suzanne_meshopt.gltf") && e.contains(&format!("bufferViews[{v}]")),
            "{e}"
        );
        cuts += 1;
    }
    assert!(cuts >= 3);
    std::fs::write(&file, serde_json::to_vec(&gltf).unwrap()).unwrap();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let (mut refused, mut loaded) = (0, 0);
    for _ in 0..300 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut damaged = bin.clone();
        let at = (state % damaged.len() as u64) as usize;
        damaged[at] ^= 1 + (state >> 40) as u8 % 255;
        std::fs::write(dir.path().join("suzanne_meshopt.bin"), &damaged).unwrap();
        match load(&file, &LoadOptions::default()) {
            Ok(_) => loaded += 1,
            Err(e) => {
                assert!(e.to_string().contains("suzanne_meshopt.gltf"), "{e}");
                refused += 1;
            }
        }
    }
    assert!(
        refused > 0 && refused + loaded == 300,
        "{refused} refused, {loaded} loaded"
    );
}
