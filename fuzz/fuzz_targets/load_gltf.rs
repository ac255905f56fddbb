//! The glTF loader on arbitrary bytes (`.gltf` JSON or `.glb`): it must return a scene
//! or an error, never panic, hang or allocate what the file merely claims. Relative
//! URIs resolve in `fuzz/scene-dir/`, which holds a small buffer and an image. A file
//! that loads and has animations is loaded again posed by all of them.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scene-dir/input.gltf");
    use halfway::scene::{load_bytes, AnimationChoice, LoadOptions, PoseChoice};
    if let Ok(scene) = load_bytes(&path, data, &Default::default()) {
        if !scene.animations.is_empty() {
            let posed = LoadOptions {
                pose: Some(PoseChoice {
                    animation: AnimationChoice::All,
                    time: 0.37,
                }),
                ..LoadOptions::default()
            };
            let _ = load_bytes(&path, data, &posed);
        }
    }
});
