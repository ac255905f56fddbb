//! The glTF loader on arbitrary bytes (`.gltf` JSON or `.glb`): it must return a scene
//! or an error, never panic, hang or allocate what the file merely claims. Relative
//! URIs resolve in `fuzz/scene-dir/`, which holds a small buffer and an image.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scene-dir/input.gltf");
    let _ = halfway::scene::load_bytes(&path, data, &Default::default());
});
