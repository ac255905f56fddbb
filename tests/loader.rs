//! The glTF loader: node hierarchies and instancing on a hand-written scene, the real
//! exported corpus, and one test per class of bad input.

mod common;

use std::path::{Path, PathBuf};

use base64::Engine;
use glam::Vec3;
use halfway::error::LoadError;
use halfway::scene::{load, LoadOptions};
use serde_json::{json, Value};

/// One triangle (0,0,0), (1,0,0), (0,1,0) as a data-URI buffer with u16 indices.
fn triangle_doc() -> Value {
    let mut buf = Vec::new();
    for p in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        buf.extend_from_slice(&i.to_le_bytes());
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&buf)
    );
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": buf.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ]
    })
}

fn write(dir: &Path, name: &str, doc: &Value) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_vec_pretty(doc).unwrap()).unwrap();
    p
}

fn load_err(doc: &Value) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "bad.gltf", doc);
    match load(&p, &LoadOptions::default()) {
        Ok(_) => panic!("loaded a bad file"),
        Err(e) => {
            let m = e.to_string();
            assert!(
                m.contains("bad.gltf"),
                "message does not name the file: {m}"
            );
            m
        }
    }
}

#[test]
fn the_triangle_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "t.gltf", &triangle_doc());
    let s = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.triangle_count(), 1);
}

#[test]
fn node_hierarchy_and_instancing() {
    // Mesh 0 is instanced twice: under a parent (translate +10 x, scale 2) with a child
    // TRS (rotate 90° about z, translate +1 y), and once by a matrix node.
    let mut doc = triangle_doc();
    let s = std::f32::consts::FRAC_1_SQRT_2;
    doc["nodes"] = json!([
        {"name": "parent", "translation": [10, 0, 0], "scale": [2, 2, 2], "children": [1]},
        {"name": "child", "translation": [0, 1, 0], "rotation": [0, 0, s, s], "mesh": 0},
        {"name": "matrix", "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,-5,1], "mesh": 0}
    ]);
    doc["scenes"] = json!([{"nodes": [0, 2]}]);
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "h.gltf", &doc);
    let scene = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(scene.meshes.len(), 1, "a shared mesh is converted once");
    assert_eq!(scene.instances.len(), 2);
    let g = &scene.geometry;
    assert_eq!(g.triangle_count(), 2);
    // child: p' = T(10,0,0)·S(2)·(T(0,1,0)·Rz(90°)·p)
    let expect_child = [
        Vec3::new(10.0, 2.0, 0.0),
        Vec3::new(10.0, 4.0, 0.0),
        Vec3::new(8.0, 2.0, 0.0),
    ];
    let expect_matrix = [
        Vec3::new(0.0, 0.0, -5.0),
        Vec3::new(1.0, 0.0, -5.0),
        Vec3::new(0.0, 1.0, -5.0),
    ];
    let t0 = g.triangle(0);
    let t1 = g.triangle(1);
    for (got, want) in t0
        .iter()
        .zip(expect_child)
        .chain(t1.iter().zip(expect_matrix))
    {
        assert!((*got - want).length() < 1e-5, "{got} vs {want}");
    }
    let b = g.bounds();
    assert!(
        (b.min - Vec3::new(0.0, 0.0, -5.0)).length() < 1e-5,
        "{:?}",
        b
    );
    assert!(
        (b.max - Vec3::new(10.0, 4.0, 0.0)).length() < 1e-5,
        "{:?}",
        b
    );
}

#[test]
fn strips_fans_and_index_widths() {
    for (mode, expected) in [(4, 1), (5, 2), (6, 2)] {
        for (ctype, size) in [(5121u32, 1usize), (5123, 2), (5125, 4)] {
            let mut doc = triangle_doc();
            // A quad (0,0),(1,0),(0,1),(1,1) indexed 0 1 2 3.
            let mut buf = Vec::new();
            for p in [
                [0f32, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
            ] {
                for c in p {
                    buf.extend_from_slice(&c.to_le_bytes());
                }
            }
            let idx: Vec<u32> = if mode == 4 {
                vec![0, 1, 2]
            } else if mode == 5 {
                vec![0, 1, 2, 3]
            } else {
                vec![0, 1, 3, 2]
            };
            for i in &idx {
                buf.extend_from_slice(&i.to_le_bytes()[..size]);
            }
            while buf.len() % 4 != 0 {
                buf.push(0);
            }
            let uri = format!(
                "data:application/octet-stream;base64,{}",
                base64::engine::general_purpose::STANDARD.encode(&buf)
            );
            doc["buffers"] = json!([{"byteLength": buf.len(), "uri": uri}]);
            doc["bufferViews"] = json!([
                {"buffer": 0, "byteOffset": 0, "byteLength": 48},
                {"buffer": 0, "byteOffset": 48, "byteLength": idx.len() * size}
            ]);
            doc["accessors"][0]["count"] = json!(4);
            doc["accessors"][0]["max"] = json!([1, 1, 0]);
            doc["accessors"][1]["count"] = json!(idx.len());
            doc["accessors"][1]["componentType"] = json!(ctype);
            doc["meshes"][0]["primitives"][0]["mode"] = json!(mode);
            let dir = tempfile::tempdir().unwrap();
            let p = write(dir.path(), "m.gltf", &doc);
            let s = load(&p, &LoadOptions::default())
                .unwrap_or_else(|e| panic!("mode {mode} type {ctype}: {e}"));
            assert_eq!(s.triangle_count(), expected, "mode {mode} type {ctype}");
            // Strip and fan triangles keep a consistent winding (+z normal).
            for t in 0..s.triangle_count() as u32 {
                let [a, b, c] = s.geometry.triangle(t);
                assert!(
                    (b - a).cross(c - a).z > 0.0,
                    "mode {mode}: triangle {t} flipped"
                );
            }
        }
    }
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    let mut doc = triangle_doc();
    doc["accessors"][1]["count"] = json!(3);
    // Indices 0 1 2 → make them 0 0 2 by rewriting the buffer is awkward; instead use a
    // non-indexed primitive whose three positions coincide with the first vertex twice.
    doc["meshes"][0]["primitives"][0] = json!({"attributes": {"POSITION": 0}, "indices": 1});
    let dir = tempfile::tempdir().unwrap();
    let mut buf = Vec::new();
    for p in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]] {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        buf.extend_from_slice(&i.to_le_bytes());
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&buf)
    );
    doc["buffers"][0]["uri"] = json!(uri);
    doc["accessors"][0]["max"] = json!([2, 0, 0]);
    let p = write(dir.path(), "d.gltf", &doc);
    let s = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.triangle_count(), 0);
    assert_eq!(s.stats.degenerate_triangles, 1);
    assert!(s.warnings.iter().any(|w| w.contains("degenerate")));
}

#[test]
fn glb_loads_like_gltf() {
    let corpus = common::root().join("tests/corpus/blender-roundtrip/01_cube/01_cube.gltf");
    let gltf = load(&corpus, &LoadOptions::default()).unwrap();
    // Pack the same document and its buffer into a GLB.
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&corpus).unwrap()).unwrap();
    let bin = std::fs::read(corpus.with_file_name("01_cube.bin")).unwrap();
    doc["buffers"] = json!([{"byteLength": bin.len()}]);
    let mut json_bytes = serde_json::to_vec(&doc).unwrap();
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let mut bin_padded = bin.clone();
    while !bin_padded.len().is_multiple_of(4) {
        bin_padded.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin_padded.len();
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&(total as u32).to_le_bytes());
    glb.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json_bytes);
    glb.extend_from_slice(&(bin_padded.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&bin_padded);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cube.glb");
    std::fs::write(&p, &glb).unwrap();
    let s = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.triangle_count(), gltf.triangle_count());
    assert_eq!(s.geometry.positions, gltf.geometry.positions);
    // A GLB cut short is refused, not a panic.
    let cut = dir.path().join("cut.glb");
    std::fs::write(&cut, &glb[..glb.len() / 2]).unwrap();
    let e = load(&cut, &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("cut.glb"), "{e}");
}

#[test]
fn every_corpus_file_loads_or_is_refused_by_name() {
    let root = common::root().join("tests/corpus/blender-roundtrip");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|d| d.unwrap().path())
        .filter(|d| d.is_dir())
        .flat_map(|d| std::fs::read_dir(d).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")))
        .collect();
    files.sort();
    assert_eq!(files.len(), 64, "the corpus has 64 scenes");
    let mut refused = Vec::new();
    for f in &files {
        match load(f, &LoadOptions::default()) {
            Ok(s) => {
                assert!(s.geometry.positions.iter().all(|p| p.is_finite()));
                // And it renders: no panic, no NaN (checked by the helper).
                let settings = halfway::render::RenderSettings {
                    spp: Some(2),
                    ..Default::default()
                };
                common::render_scene(&s, 16, 16, &settings, halfway::accel::Backend::Bvh);
            }
            Err(LoadError::UnsupportedRequiredExtension { extension, .. }) => {
                refused.push((
                    f.file_name().unwrap().to_string_lossy().to_string(),
                    extension,
                ));
            }
            Err(e) => panic!("{}: refused without naming a feature: {e}", f.display()),
        }
    }
    // Exactly the files that require an extension halfway does not implement.
    let names: Vec<&str> = refused.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "01_unlit.gltf",
            "04_sphere_specular_glossiness.gltf",
            "14_emission_strength.gltf",
            "24_animation_pointer.gltf"
        ]
    );
}

#[test]
fn error_missing_file() {
    let e = load(
        Path::new("/nonexistent/scene.gltf"),
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/scene.gltf"));
}

#[test]
fn error_bad_json() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.gltf");
    std::fs::write(&p, b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [").unwrap();
    let e = load(&p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("bad.gltf") && e.contains("JSON") && e.contains("line"),
        "{e}"
    );
}

#[test]
fn error_missing_buffer_file() {
    let mut doc = triangle_doc();
    doc["buffers"][0]["uri"] = json!("missing.bin");
    let e = load_err(&doc);
    assert!(
        e.contains("buffers[0].uri") && e.contains("missing.bin"),
        "{e}"
    );
}

#[test]
fn error_short_buffer() {
    let mut doc = triangle_doc();
    doc["buffers"][0]["byteLength"] = json!(10_000_000_000u64);
    let e = load_err(&doc);
    assert!(e.contains("buffers[0].byteLength"), "{e}");
}

#[test]
fn error_accessor_beyond_its_view() {
    // A huge count must be refused by the bounds check, not allocated.
    let mut doc = triangle_doc();
    doc["accessors"][0]["count"] = json!(1_000_000_000u64);
    let e = load_err(&doc);
    assert!(e.contains("POSITION") && e.contains("do not fit"), "{e}");
}

#[test]
fn error_index_out_of_range() {
    let mut doc = triangle_doc();
    doc["meshes"][0]["primitives"][0]["indices"] = json!(7);
    let e = load_err(&doc);
    assert!(
        e.contains("meshes[0].primitives[0].indices") && e.contains("index out of range"),
        "{e}"
    );
    // An index value beyond the vertex count.
    let mut doc = triangle_doc();
    doc["accessors"][0]["count"] = json!(2);
    let e = load_err(&doc);
    assert!(e.contains("indices") && e.contains("out of range"), "{e}");
}

#[test]
fn error_accessor_of_wrong_type() {
    let mut doc = triangle_doc();
    doc["accessors"][0]["type"] = json!("VEC2");
    let e = load_err(&doc);
    assert!(
        e.contains("POSITION") && e.contains("VEC2") && e.contains("expected VEC3"),
        "{e}"
    );
}

#[test]
fn error_nan_positions() {
    let mut doc = triangle_doc();
    let mut buf = Vec::new();
    for p in [
        [0f32, 0.0, 0.0],
        [f32::NAN, 0.0, 0.0],
        [0.0, f32::INFINITY, 0.0],
    ] {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        buf.extend_from_slice(&i.to_le_bytes());
    }
    doc["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&buf)
    ));
    let e = load_err(&doc);
    assert!(e.contains("POSITION") && e.contains("NaN"), "{e}");
}

#[test]
fn error_unsupported_required_extension() {
    let mut doc = triangle_doc();
    doc["extensionsUsed"] = json!(["EXT_texture_avif"]);
    doc["extensionsRequired"] = json!(["EXT_texture_avif"]);
    let e = load_err(&doc);
    assert!(
        e.contains("EXT_texture_avif") && e.contains("required"),
        "{e}"
    );
}

#[test]
fn unknown_used_extension_is_a_warning() {
    let mut doc = triangle_doc();
    doc["extensionsUsed"] = json!(["EXT_something"]);
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "w.gltf", &doc);
    let s = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(
        s.warnings
            .iter()
            .filter(|w| w.contains("EXT_something"))
            .count(),
        1
    );
}

#[test]
fn error_undecodable_texture() {
    let mut doc = triangle_doc();
    doc["images"] = json!([{"uri": "data:image/png;base64,bm90IGEgcG5n"}]);
    doc["textures"] = json!([{"source": 0}]);
    doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    let e = load_err(&doc);
    assert!(e.contains("images[0]") && e.contains("undecodable"), "{e}");
}

#[test]
fn error_uri_outside_the_scene_folder() {
    let mut doc = triangle_doc();
    doc["buffers"][0]["uri"] = json!("../../etc/passwd");
    let e = load_err(&doc);
    assert!(e.contains("outside the scene's folder"), "{e}");
}

#[test]
fn error_cyclic_node_hierarchy() {
    let mut doc = triangle_doc();
    doc["nodes"] = json!([{"children": [1]}, {"children": [0], "mesh": 0}]);
    let e = load_err(&doc);
    assert!(e.contains("not a tree"), "{e}");
}

/// Suzanne's normal map (with the tangents Blender wrote) moves the shading normal:
/// at the centroids of her triangles it differs from the interpolated vertex normal
/// by more than a degree on a good share of them, and by less than 90° everywhere.
#[test]
fn a_normal_map_moves_the_shading_normal() {
    let path = common::root().join("tests/corpus/blender-roundtrip/02_suzanne/02_suzanne.gltf");
    let mapped = load(&path, &LoadOptions::default()).unwrap();
    assert!(mapped.materials.iter().any(|m| m.normal_tex.is_some()));
    let mut plain = mapped.clone();
    for m in &mut plain.materials {
        m.normal_tex = None;
    }
    let n = mapped.geometry.triangle_count() as u32;
    let mut moved = 0;
    for prim in 0..n {
        let a = halfway::shading::surface_point(&mapped, prim, 1.0 / 3.0, 1.0 / 3.0);
        let b = halfway::shading::surface_point(&plain, prim, 1.0 / 3.0, 1.0 / 3.0);
        assert!(a.ns.is_finite() && (a.ns.length() - 1.0).abs() < 1e-3);
        assert!(a.ns.dot(a.ng) >= 0.0, "below the surface");
        moved += (a.ns.dot(b.ns) < 1f32.to_radians().cos()) as u32;
    }
    eprintln!("{moved} of {n} shading normals moved by more than 1°");
    assert!(moved > n / 10, "{moved} of {n}");
}

/// A URI into the parent folder loads once the user allows it (`--allow-outside-uris`).
#[test]
fn uri_outside_the_scene_folder_loads_when_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = triangle_doc();
    let data = doc["buffers"][0]["uri"].as_str().unwrap().to_string();
    let bytes = base64_payload(&data);
    std::fs::write(dir.path().join("triangle.bin"), bytes).unwrap();
    std::fs::create_dir(dir.path().join("scene")).unwrap();
    doc["buffers"][0]["uri"] = json!("../triangle.bin");
    let p = write(&dir.path().join("scene"), "up.gltf", &doc);
    let e = load(&p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("outside the scene's folder"), "{e}");
    let options = LoadOptions {
        allow_outside_uris: true,
        ..LoadOptions::default()
    };
    let s = load(&p, &options).unwrap();
    assert_eq!(s.geometry.triangle_count(), 1);
}

fn base64_payload(uri: &str) -> Vec<u8> {
    use base64::Engine;
    let b64 = uri.split_once(',').unwrap().1;
    base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap()
}

/// A complete PNG of 65 bytes whose header claims 100000 × 100000 texels (40 GB decoded) is
/// refused from the header, before anything is allocated.
#[test]
fn error_texture_of_absurd_dimensions() {
    let png = png_header(100_000, 100_000);
    assert_eq!(png.len(), 65);
    let e = textured_load_err(&png, "image/png");
    assert!(
        e.contains("images[0]") && e.contains("100000×100000"),
        "{e}"
    );
}

/// Images other than PNG and JPEG (the formats glTF core allows) are refused by name,
/// whether declared by MIME type or found by their bytes.
#[test]
fn error_texture_of_unsupported_format() {
    let gif = b"GIF89a\x01\x00\x01\x00\x00\x00\x00;".to_vec();
    let e = textured_load_err(&gif, "image/gif");
    assert!(e.contains("images[0]") && e.contains("image/gif"), "{e}");
    // A file URI has no MIME type: the bytes say GIF.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("texture.gif"), &gif).unwrap();
    let p = write(dir.path(), "gif.gltf", &textured_doc("texture.gif"));
    let e = load(&p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("gif.gltf") && e.contains("images[0]") && e.contains("Gif"),
        "{e}"
    );
}

fn textured_load_err(image: &[u8], mime: &str) -> String {
    use base64::Engine;
    let b64 = base64::engine::general_purpose::STANDARD.encode(image);
    load_err(&textured_doc(&format!("data:{mime};base64,{b64}")))
}

/// The triangle with a base-colour texture whose image is at `uri`.
fn textured_doc(uri: &str) -> Value {
    let mut doc = triangle_doc();
    doc["images"] = json!([{ "uri": uri }]);
    doc["textures"] = json!([{"source": 0}]);
    doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    doc
}

/// The PNG signature and an IHDR chunk (with its CRC) for a w × h RGBA image.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 6, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |data: &[u8]| {
        png.extend((data.len() as u32 - 4).to_be_bytes());
        png.extend(data);
        png.extend(crc32(data).to_be_bytes());
    };
    chunk(&ihdr);
    // An empty zlib stream, then the end.
    chunk(b"IDAT\x78\x9c\x03\x00\x00\x00\x00\x01");
    chunk(b"IEND");
    png
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// COLOR_0 multiplies the base colour: Blender's triangle with green, blue and red
/// corners, lit by a white point light beside the camera, renders each corner in its own colour (its
/// channel at least five times the others); with the attribute ignored every pixel
/// would be grey.
#[test]
fn vertex_colours_colour_the_render() {
    use glam::Vec3;
    let path = common::root()
        .join("tests/corpus/blender-roundtrip/01_color_attribute/01_color_attribute.gltf");
    let mut scene = load(&path, &LoadOptions::default()).unwrap();
    let colors = scene.meshes[0].colors.clone().expect("COLOR_0");
    let b = scene.geometry.bounds();
    let centre = 0.5 * (b.min + b.max);
    let size = (b.max - b.min).length();
    // The triangle lies in y = 0 (its material is the default rough metal, whose
    // colour is the base colour): look down on it.
    scene.cameras = vec![halfway::scene::CameraDesc {
        name: "above".into(),
        projection: halfway::scene::Projection::Perspective {
            yfov: 0.9,
            aspect: Some(1.0),
        },
        transform: glam::Mat4::look_at_rh(centre + Vec3::Y * 2.0 * size, centre, Vec3::Z).inverse(),
    }];
    let camera = common::camera(&scene, 64, 64);
    scene.punctual_lights.push(halfway::scene::PunctualLight {
        name: "white".into(),
        kind: halfway::scene::PunctualKind::Point,
        position: camera.origin.into(),
        direction: -Vec3::Z,
        intensity: Vec3::splat(size * size),
        range: None,
    });
    let settings = halfway::render::RenderSettings {
        spp: Some(16),
        ..Default::default()
    };
    let r = common::render_scene(&scene, 64, 64, &settings, halfway::accel::Backend::Bvh);
    let g = &scene.geometry;
    for (k, c) in colors.iter().enumerate() {
        // A point near corner k, inside the triangle.
        let p = 0.8 * g.positions[g.indices[0][k] as usize] + 0.2 * centre;
        let raster = camera.raster_of(p.into()).expect("corner in view");
        let px = r.pixels[raster.y as usize * 64 + raster.x as usize];
        let want = c.truncate().max_position();
        let got = Vec3::from(px);
        let others = (0..3)
            .filter(|&i| i != want)
            .map(|i| got[i])
            .fold(0.0, f32::max);
        assert!(
            got[want] > 5.0 * others && got[want] > 0.0,
            "corner {k}: pixel {got} for vertex colour {c}"
        );
    }
}

/// KHR_texture_transform on the rendered result: Blender's plane with its 8×8 grid
/// texture under the transform of the file (offset, rotation 0.3, scale 4 × 5),
/// made to emit its base-colour texture and seen from above with the camera rays'
/// first hit only, renders the pixel averages of the transformed texture: its squared
/// error against that prediction is under a tenth of its error against the texture
/// without the transform (the image a loader ignoring the extension would give).
#[test]
fn texture_transform_moves_the_rendered_texture() {
    use glam::Vec3;
    let path = common::root()
        .join("tests/corpus/blender-roundtrip/09_texture_transform/09_texture_transform.gltf");
    let mut scene = load(&path, &LoadOptions::default()).unwrap();
    let tex = scene.materials[0]
        .base_color_tex
        .expect("base colour texture");
    assert!(tex.transform.is_some(), "the transform was not read");
    scene.materials[0].emissive = Vec3::ONE;
    scene.materials[0].emissive_tex = Some(tex);
    scene.cameras = vec![halfway::scene::CameraDesc {
        name: "above".into(),
        projection: halfway::scene::Projection::Perspective {
            yfov: 0.8,
            aspect: Some(1.0),
        },
        transform: glam::Mat4::look_at_rh(Vec3::new(0.0, 2.0, 0.0), Vec3::ZERO, Vec3::Z).inverse(),
    }];
    const N: u32 = 48;
    let settings = halfway::render::RenderSettings {
        spp: Some(64),
        max_depth: Some(0),
        ..Default::default()
    };
    let r = common::render_scene(&scene, N, N, &settings, halfway::accel::Backend::Bvh);
    // The predictions: each pixel's mean over an 8×8 grid of camera rays.
    let camera = common::camera(&scene, N, N);
    let accel = halfway::accel::build(&scene, halfway::accel::Backend::Bvh).unwrap();
    let texture = &scene.textures[tex.texture as usize];
    let (mut err_t, mut err_i, mut signal) = (0.0f64, 0.0f64, 0.0f64);
    for y in 0..N {
        for x in 0..N {
            let (mut with, mut without) = (Vec3::ZERO, Vec3::ZERO);
            for raster in common::pixel_grid(x, y, 8) {
                let ray = camera.generate_ray(raster);
                let Some(hit) = accel.query.intersect(&ray, f32::INFINITY) else {
                    continue;
                };
                let uv = halfway::shading::surface_hit(&scene, &hit).uv[0];
                with += texture.lookup(tex.apply(uv)).truncate();
                without += texture.lookup(uv).truncate();
            }
            let px = Vec3::from(r.pixels[(y * N + x) as usize]);
            let (with, without) = (with / 64.0, without / 64.0);
            err_t += (px - with).length_squared() as f64;
            err_i += (px - without).length_squared() as f64;
            signal += with.length_squared() as f64;
        }
    }
    eprintln!(
        "texture transform: squared error {err_t:.4} against the transformed texture, {err_i:.4} against the untransformed one (signal {signal:.1})"
    );
    assert!(signal > 0.0);
    assert!(err_t < 0.1 * err_i, "{err_t} vs {err_i}");
}

/// Blender's transmission and ior files use rough transmission (roughness 1 and 0.4):
/// they render through the GGX BTDF with every integrator, without NaN, Inf or a
/// rejected sample, lit by a point light at the camera.
#[test]
fn rough_transmission_corpus_files_render() {
    for name in ["15_transmission", "17_ior"] {
        let path =
            common::root().join(format!("tests/corpus/blender-roundtrip/{name}/{name}.gltf"));
        let mut scene = load(&path, &LoadOptions::default()).unwrap();
        let rough = scene
            .materials
            .iter()
            .filter(|m| m.transmission > 0.0 && m.roughness > 0.0)
            .count();
        assert!(rough > 0, "{name}: no rough transmitting material");
        render_lit_from_the_camera(name, &mut scene, false);
    }
}

/// Texture wrap modes on the render: a quad whose texture coordinates run from −1 to
/// 2 on both axes, emitting a 2 × 2 texture (nearest filtering, four colours) under
/// Repeat × Clamp and Mirror × Mirror, seen with the first hit only. The render must
/// match the texel each wrap rule picks (computed here by hand), not the texels of
/// the other rules.
#[test]
fn wrap_modes_pick_the_texels_the_specification_says() {
    use glam::{Mat4, Vec2, Vec3, Vec4};
    use halfway::scene::texture::{Texels, Texture, TextureRef, Wrap};
    use halfway::scene::{CameraDesc, Material, Mesh, Projection, Scene};
    let colours = [
        [255u8, 0, 0, 255],
        [0, 255, 0, 255],
        [0, 0, 255, 255],
        [255, 255, 255, 255],
    ];
    let rule = |x: f32, mode: Wrap| -> usize {
        let i = (x * 2.0).floor() as i64;
        match mode {
            Wrap::Repeat => i.rem_euclid(2) as usize,
            Wrap::Clamp => i.clamp(0, 1) as usize,
            Wrap::Mirror => {
                let m = i.rem_euclid(4);
                (if m < 2 { m } else { 3 - m }) as usize
            }
        }
    };
    let linear = |c: u8| if c == 255 { 1.0 } else { 0.0 };
    const N: u32 = 48;
    let mut errors = Vec::new();
    for (s_mode, t_mode) in [(Wrap::Repeat, Wrap::Clamp), (Wrap::Mirror, Wrap::Mirror)] {
        let mut scene = Scene::empty("wrap modes");
        scene.textures.push(Texture {
            name: "2 × 2".into(),
            width: 2,
            height: 2,
            srgb: true,
            texels: Texels::Rgba8(colours.to_vec()),
            wrap_s: s_mode,
            wrap_t: t_mode,
            nearest: true,
        });
        scene.materials.push(Material {
            name: "emitting texture".into(),
            base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
            emissive: Vec3::ONE,
            emissive_tex: Some(TextureRef {
                texture: 0,
                texcoord: 0,
                transform: None,
            }),
            ..Default::default()
        });
        let quad = Mesh {
            name: "quad".into(),
            positions: vec![
                Vec3::new(-1.5, -1.5, 0.0),
                Vec3::new(1.5, -1.5, 0.0),
                Vec3::new(1.5, 1.5, 0.0),
                Vec3::new(-1.5, 1.5, 0.0),
            ],
            uv0: Some(vec![
                Vec2::new(-1.0, 2.0),
                Vec2::new(2.0, 2.0),
                Vec2::new(2.0, -1.0),
                Vec2::new(-1.0, -1.0),
            ]),
            indices: vec![[0, 1, 2], [0, 2, 3]],
            triangle_material: vec![0; 2],
            triangle_smooth: vec![false; 2],
            ..Default::default()
        };
        scene.add_mesh_instance(quad, Mat4::IDENTITY);
        scene.cameras.push(CameraDesc {
            name: "front".into(),
            projection: Projection::Perspective {
                yfov: 2.0 * (1.5f32 / 4.0).atan(),
                aspect: Some(1.0),
            },
            transform: Mat4::from_translation(Vec3::new(0.0, 0.0, 4.0)),
        });
        let settings = halfway::render::RenderSettings {
            spp: Some(64),
            max_depth: Some(0),
            ..Default::default()
        };
        let r = common::render_scene(&scene, N, N, &settings, halfway::accel::Backend::Bvh);
        let camera = common::camera(&scene, N, N);
        let accel = halfway::accel::build(&scene, halfway::accel::Backend::Bvh).unwrap();
        let mut err = [0.0f64; 4];
        let modes = [
            (s_mode, t_mode),
            (Wrap::Repeat, Wrap::Repeat),
            (Wrap::Clamp, Wrap::Clamp),
            (Wrap::Mirror, Wrap::Repeat),
        ];
        for y in 0..N {
            for x in 0..N {
                let mut want = [Vec3::ZERO; 4];
                for raster in common::pixel_grid(x, y, 8) {
                    let ray = camera.generate_ray(raster);
                    let Some(hit) = accel.query.intersect(&ray, f32::INFINITY) else {
                        continue;
                    };
                    let uv = halfway::shading::surface_hit(&scene, &hit).uv[0];
                    for (k, (ms, mt)) in modes.iter().enumerate() {
                        let c = colours[rule(uv.y, *mt) * 2 + rule(uv.x, *ms)];
                        want[k] += Vec3::new(linear(c[0]), linear(c[1]), linear(c[2])) / 64.0;
                    }
                }
                let px = Vec3::from(r.pixels[(y * N + x) as usize]);
                for k in 0..4 {
                    err[k] += (px - want[k]).length_squared() as f64;
                }
            }
        }
        eprintln!("wrap {s_mode:?} × {t_mode:?}: squared error {:.3} against its rule, {:.1} / {:.1} / {:.1} against repeat, clamp, mirror × repeat", err[0], err[1], err[2], err[3]);
        errors.push(err);
    }
    for err in errors {
        for k in 1..4 {
            if err[k] > 0.0 {
                assert!(err[0] < 0.05 * err[k], "{err:?}");
            }
        }
    }
}

/// Blender's sheen and "all factors" files: the sheen and clear-coat factors and
/// textures are read (no "not implemented" warning), and the scenes render through
/// the layered BSDF with every integrator without NaN, Inf or a rejected sample, lit
/// by a point light at the camera.
#[test]
fn sheen_and_clearcoat_corpus_files_render() {
    use glam::Vec3;
    let path = |name: &str| {
        common::root().join(format!("tests/corpus/blender-roundtrip/{name}/{name}.gltf"))
    };
    let sheen = load(&path("19_sheen"), &LoadOptions::default()).unwrap();
    let by_name = |s: &halfway::scene::Scene, n: &str| {
        s.materials
            .iter()
            .find(|m| m.name == n)
            .unwrap_or_else(|| panic!("no material {n}"))
            .clone()
    };
    let default = by_name(&sheen, "SheenDefault");
    assert_eq!(default.sheen_color, Vec3::new(0.1, 0.2, 0.3));
    assert_eq!(default.sheen_roughness, 0.0);
    let textured = by_name(&sheen, "SheenTextureFactor");
    assert!(textured.sheen_color_tex.is_some());
    assert_eq!(textured.sheen_roughness, 0.8);
    assert_eq!(by_name(&sheen, "NoSheen").sheen_color, Vec3::ZERO);
    let factors = load(&path("22_factors"), &LoadOptions::default()).unwrap();
    let m = by_name(&factors, "Material");
    assert!((m.clearcoat - 0.234).abs() < 1e-6 && (m.clearcoat_roughness - 0.345).abs() < 1e-6);
    assert!(m.clearcoat_tex.is_some() && m.clearcoat_roughness_tex.is_some());
    assert!(m.sheen_color_tex.is_some() && m.sheen_roughness_tex.is_some());
    for s in [&sheen, &factors] {
        assert!(
            !s.warnings
                .iter()
                .any(|w| w.contains("sheen") || w.contains("clearcoat")),
            "{:?}",
            s.warnings
        );
    }
    for (name, mut scene) in [("19_sheen", sheen), ("22_factors", factors)] {
        // 22_factors' one texture is black in RGB, so its cube renders black whatever
        // its factors say; 19_sheen's spheres are lit.
        render_lit_from_the_camera(name, &mut scene, name == "22_factors");
    }
}

/// Renders `scene` with every integrator (32², 8 spp), lit by a point light at the
/// camera: no NaN, Inf or rejected sample (checked by the helper), and unless
/// `may_be_black` some light.
fn render_lit_from_the_camera(name: &str, scene: &mut halfway::scene::Scene, may_be_black: bool) {
    use glam::Vec3;
    let camera = common::camera(scene, 32, 32);
    let size = scene.geometry.bounds().extent().length();
    scene.punctual_lights.push(halfway::scene::PunctualLight {
        name: "at the camera".into(),
        kind: halfway::scene::PunctualKind::Point,
        position: camera.origin.into(),
        direction: -Vec3::Z,
        intensity: Vec3::splat(size * size),
        range: None,
    });
    for integrator in [
        halfway::integrator::IntegratorKind::Pt,
        halfway::integrator::IntegratorKind::Lt,
        halfway::integrator::IntegratorKind::Bdpt,
    ] {
        let settings = halfway::render::RenderSettings {
            spp: Some(8),
            integrator,
            ..Default::default()
        };
        let r = common::render_scene(scene, 32, 32, &settings, halfway::accel::Backend::Bvh);
        let sum: f32 = r.pixels.iter().flatten().sum();
        assert!(may_be_black || sum > 0.0, "{name} {integrator:?}: black");
    }
}

/// `clearcoatNormalTexture` is read with its scale (22_factors with one added), and a
/// scale that is not a number is an error naming the file and the material.
#[test]
fn clearcoat_normal_texture_is_read() {
    let src = common::root().join("tests/corpus/blender-roundtrip/22_factors");
    let dir = tempfile::tempdir().unwrap();
    for f in ["22_factors.bin", "Untitled.png"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let mut doc: Value =
        serde_json::from_slice(&std::fs::read(src.join("22_factors.gltf")).unwrap()).unwrap();
    let coat = &mut doc["materials"][0]["extensions"]["KHR_materials_clearcoat"];
    assert!(coat.is_object());
    coat["clearcoatNormalTexture"] = json!({"index": 1, "scale": 0.5});
    let p = write(dir.path(), "coat.gltf", &doc);
    let s = load(&p, &LoadOptions::default()).unwrap();
    let m = s.materials.iter().find(|m| m.name == "Material").unwrap();
    assert!(m.clearcoat_normal_tex.is_some());
    assert_eq!(m.clearcoat_normal_scale, 0.5);
    assert!(
        !s.warnings.iter().any(|w| w.contains("clearcoat")),
        "{:?}",
        s.warnings
    );
    doc["materials"][0]["extensions"]["KHR_materials_clearcoat"]["clearcoatNormalTexture"]
        ["scale"] = json!("steep");
    let p = write(dir.path(), "bad.gltf", &doc);
    let e = load(&p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("bad.gltf") && e.contains("KHR_materials_clearcoat") && e.contains("scale"),
        "{e}"
    );
}

/// A file of a few hundred bytes claiming 2²⁶ instances (an accessor of that count
/// with one sparse value, which the specification allows) is refused from the claim:
/// its copies would need about 14 GiB.
#[test]
fn error_instances_claiming_more_memory_than_allowed() {
    let mut doc = triangle_doc();
    doc["extensionsUsed"] = json!(["EXT_mesh_gpu_instancing"]);
    doc["accessors"].as_array_mut().unwrap().push(json!({
        "componentType": 5126, "count": 1 << 26, "type": "VEC3",
        "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123},
                   "values": {"bufferView": 0}}
    }));
    doc["nodes"][0]["extensions"] =
        json!({"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": 2}}});
    let start = std::time::Instant::now();
    let e = load_err(&doc);
    assert!(
        e.contains("EXT_mesh_gpu_instancing")
            && e.contains("67108864 instances")
            && e.contains("GiB"),
        "{e}"
    );
    assert!(start.elapsed().as_secs_f64() < 10.0);
    // A thousand instances of it load.
    doc["accessors"][2]["count"] = json!(1000);
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "thousand.gltf", &doc);
    let s = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.geometry.triangle_count(), 1000);
    assert_eq!(s.stats.gpu_instances, 1000);
}
