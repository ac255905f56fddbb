//! Compressed glTF against the same data uncompressed: each file in
//! `tests/data/compressed/` was written by the reference encoder beside an
//! uncompressed twin made with the same settings (see `make.sh` there), and against
//! the corpus file it was made from. Damaged streams are refused naming the file.

mod common;

use std::path::PathBuf;

use halfway::scene::{load, AnimationChoice, LoadOptions, PoseChoice, Scene};

fn data(name: &str) -> PathBuf {
    common::root().join("tests/data/compressed").join(name)
}

fn corpus(name: &str) -> PathBuf {
    common::root()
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
    let (mut refused, mut loaded) = (0, 0);
    for damaged in one_byte_changes(&bin, 0..bin.len(), 300, 0x2545_f491_4f6c_dd1d) {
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

/// `count` copies of `bytes`, each with one byte in `range` changed (by xorshift
/// from `seed`, so every run damages the same bytes).
fn one_byte_changes(
    bytes: &[u8],
    range: std::ops::Range<usize>,
    count: usize,
    seed: u64,
) -> impl Iterator<Item = Vec<u8>> + '_ {
    let mut state = seed;
    (0..count).map(move |_| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut damaged = bytes.to_vec();
        let at = range.start + (state % range.len() as u64) as usize;
        damaged[at] ^= 1 + (state >> 40) as u8 % 255;
        damaged
    })
}

/// The base colour texels of a one-texture scene.
fn texels(name: &str) -> (u32, u32, Vec<[u8; 4]>) {
    let s = load(&data(name), &LoadOptions::default()).unwrap();
    assert_eq!(s.textures.len(), 1, "{name}");
    let t = &s.textures[0];
    match &t.texels {
        halfway::scene::texture::Texels::Rgba8(v) => (t.width, t.height, v.clone()),
        _ => panic!("{name}: not 8-bit texels"),
    }
}

fn png(name: &str) -> (u32, u32, Vec<[u8; 4]>) {
    let img = image::open(data(name)).unwrap().into_rgba8();
    (
        img.width(),
        img.height(),
        img.pixels().map(|p| p.0).collect(),
    )
}

/// (largest, mean) absolute difference over the colour channels (and alpha).
fn texel_difference(a: &[[u8; 4]], b: &[[u8; 4]]) -> (u8, f64) {
    assert_eq!(a.len(), b.len());
    let mut largest = 0u8;
    let mut sum = 0u64;
    for (p, q) in a.iter().zip(b) {
        for k in 0..4 {
            let d = p[k].abs_diff(q[k]);
            largest = largest.max(d);
            sum += d as u64;
        }
    }
    (largest, sum as f64 / (4 * a.len()) as f64)
}

#[test]
fn webp_textures_decode_like_libwebp() {
    let source = png("crate.png");
    assert_eq!(texels("textured_png.gltf"), source);
    // Lossless: the PNG's texels exactly.
    assert_eq!(texels("textured_webp_lossless.gltf"), source);
    // Lossy: exactly libwebp's own decode (written by Pillow), and clearly not the
    // lossless texels.
    let (w, h, lossy) = texels("textured_webp_lossy.gltf");
    let (rw, rh, reference) = png("crate_lossy_libwebp.png");
    assert_eq!((w, h), (rw, rh));
    let (largest, mean) = texel_difference(&lossy, &reference);
    assert!(largest == 0, "largest {largest}, mean {mean}");
    let (_, from_source) = texel_difference(&lossy, &source.2);
    assert!(from_source > 1.0, "{from_source}");
}

#[test]
fn basis_textures_decode_like_the_reference_transcoder() {
    let source = png("crate.png");
    // ETC1S decodes exactly to what basisu itself unpacks it to (its ETC1 output).
    let (w, h, etc1s) = texels("textured_ktx2_etc1s.gltf");
    let (rw, rh, reference) = png("crate_etc1s_basisu.png");
    assert_eq!((w, h), (rw, rh));
    assert!(etc1s.iter().all(|p| p[3] == 255));
    let rgb = |v: &[[u8; 4]]| {
        v.iter()
            .map(|p| [p[0], p[1], p[2], 255])
            .collect::<Vec<_>>()
    };
    assert!(
        rgb(&etc1s) == rgb(&reference),
        "ETC1S differs from basisu's unpacking"
    );
    // UASTC is close to the source (the codec's loss is a few steps per channel).
    let (w, h, uastc) = texels("textured_ktx2_uastc.gltf");
    assert_eq!((w, h), (source.0, source.1));
    let (largest, mean) = texel_difference(&uastc, &source.2);
    assert!(largest < 48 && mean < 2.0, "largest {largest}, mean {mean}");
    // And ETC1S is the lossier of the two, as it should be.
    let (_, etc1s_mean) = texel_difference(&etc1s, &source.2);
    assert!(etc1s_mean > mean, "{etc1s_mean} against {mean}");
}

#[test]
fn damaged_images_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    for (gltf, image) in [
        ("textured_ktx2_etc1s.gltf", "crate_etc1s.ktx2"),
        ("textured_ktx2_uastc.gltf", "crate_uastc.ktx2"),
        ("textured_webp_lossy.gltf", "crate_lossy.webp"),
    ] {
        std::fs::copy(data(gltf), dir.path().join(gltf)).unwrap();
        let bytes = std::fs::read(data(image)).unwrap();
        for cut in [8, bytes.len() / 3, bytes.len() - 16] {
            std::fs::write(dir.path().join(image), &bytes[..cut]).unwrap();
            let e = load(&dir.path().join(gltf), &LoadOptions::default())
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(gltf) && e.contains("images[0]"),
                "{gltf}, cut at {cut}: {e}"
            );
        }
        // Changed bytes: refused or decoded, never a panic.
        for damaged in one_byte_changes(&bytes, 0..bytes.len(), 100, 0x9e37_79b9_7f4a_7c15) {
            std::fs::write(dir.path().join(image), &damaged).unwrap();
            if let Err(e) = load(&dir.path().join(gltf), &LoadOptions::default()) {
                assert!(e.to_string().contains(gltf), "{e}");
            }
        }
    }
}

/// A GLB's JSON and binary chunk.
fn glb_parts(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    let bin_len = u32::from_le_bytes(bytes[bin_at..bin_at + 4].try_into().unwrap()) as usize;
    (json, bytes[bin_at + 8..bin_at + 8 + bin_len].to_vec())
}

fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + j.len() + 8 + b.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

#[test]
fn draco_decodes_to_the_original_geometry() {
    let original = load(&corpus("02_suzanne"), &LoadOptions::default()).unwrap();
    let extent = original.geometry.bounds().extent().max_element();
    // 26 bits: the original vertices to single-precision rounding.
    let fine = load(&data("suzanne_draco_lossless.glb"), &LoadOptions::default()).unwrap();
    assert_eq!(fine.stats.draco_primitives, 1);
    assert_eq!(fine.triangle_count(), original.triangle_count());
    let d = hausdorff(&fine, &original);
    assert!(
        d <= 4.0 * f32::EPSILON * extent,
        "26 bits: vertices {d} away"
    );
    let (a, b) = (area(&fine), area(&original));
    assert!((a - b).abs() < 1e-6 * b, "area {a} against {b}");
    // The encoder's defaults: 11 bits of the extent.
    let coarse = load(&data("suzanne_draco.glb"), &LoadOptions::default()).unwrap();
    assert_eq!(coarse.triangle_count(), original.triangle_count());
    let d = hausdorff(&coarse, &original);
    assert!(d <= extent / 2047.0, "11 bits: vertices {d} away");
    assert!(
        d > 4.0 * f32::EPSILON * extent,
        "the default quantisation should show"
    );
    // Normals follow the vertices: each decoded vertex's normal against the nearest
    // original vertex's with the same position.
    let (g, o) = (&fine.geometry, &original.geometry);
    let mut worst = 0f32;
    for (p, n) in g.positions.iter().zip(&g.normals) {
        let best = o
            .positions
            .iter()
            .zip(&o.normals)
            .filter(|(q, _)| (*p - **q).abs().max_element() <= 4.0 * f32::EPSILON * extent)
            .map(|(_, m)| (*n - *m).abs().max_element())
            .fold(f32::INFINITY, f32::min);
        worst = worst.max(best);
    }
    assert!(worst < 1e-4, "normals {worst} away");
}

#[test]
fn draco_skins_pose_like_the_original() {
    for time in [0.3, 1.1] {
        let packed = load(&data("cylinder_draco.glb"), &at(time)).unwrap();
        let original = load(&corpus("03_skinned_cylinder"), &at(time)).unwrap();
        assert_eq!(packed.stats.skinned_meshes, 1);
        assert_eq!(packed.triangle_count(), original.triangle_count());
        let extent = original.geometry.bounds().extent().max_element();
        // 11-bit positions and 8-bit weights, moved by the joints.
        let d = hausdorff(&packed, &original);
        assert!(d < 5e-3 * extent, "{time} s: {d}");
    }
}

#[test]
fn damaged_draco_streams_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("suzanne_draco.glb");
    let bytes = std::fs::read(data("suzanne_draco.glb")).unwrap();
    let (json, bin) = glb_parts(&bytes);
    let view = json["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]
        ["bufferView"]
        .as_u64()
        .unwrap() as usize;
    // Cut: the stream's view loses its second half.
    let mut cut = json.clone();
    let length = cut["bufferViews"][view]["byteLength"].as_u64().unwrap();
    cut["bufferViews"][view]["byteLength"] = serde_json::json!(length / 2);
    std::fs::write(&file, glb(&cut, &bin)).unwrap();
    let e = load(&file, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("suzanne_draco.glb") && e.contains("KHR_draco_mesh_compression"),
        "{e}"
    );
    // More points than the accessor declares: refused before decoding them.
    let mut fewer = json.clone();
    let position = fewer["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .unwrap() as usize;
    fewer["accessors"][position]["count"] = serde_json::json!(100);
    std::fs::write(&file, glb(&fewer, &bin)).unwrap();
    let e = load(&file, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("suzanne_draco.glb"), "{e}");
    // Changed bytes in the stream: refused or decoded, never a panic.
    let offset = json["bufferViews"][view]["byteOffset"]
        .as_u64()
        .unwrap_or(0) as usize;
    let mut refused = 0;
    let stream = offset..offset + length as usize;
    for damaged in one_byte_changes(&bin, stream, 200, 0xd1b5_4a32_d192_ed03) {
        std::fs::write(&file, glb(&json, &damaged)).unwrap();
        if let Err(e) = load(&file, &LoadOptions::default()) {
            assert!(e.to_string().contains("suzanne_draco.glb"), "{e}");
            refused += 1;
        }
    }
    assert!(refused > 0);
}

#[test]
fn info_reports_what_was_compressed() {
    for (name, expected) in [
        (
            "suzanne_meshopt_filters.glb",
            "buffer views by meshopt, quantized attributes (KHR_mesh_quantization)",
        ),
        ("suzanne_draco.glb", "1 primitives by Draco"),
        (
            "textured_ktx2_uastc.gltf",
            "1 images in KTX2 (Basis Universal)",
        ),
        ("textured_webp_lossless.gltf", "1 images in WebP"),
        ("textured_png.gltf", "compression  none"),
    ] {
        let out = common::halfway(&["info", data(name).to_str().unwrap()]);
        assert!(out.status.success(), "{}", common::stderr(&out));
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains(expected), "{name}: {text}");
    }
}
