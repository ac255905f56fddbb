//! The environment reader on arbitrary bytes: the first byte picks the name the bytes
//! arrive under (`.hdr` or `.exr`, so both decoders and the mislabelled cases are
//! reached), the rest are the file. It must return an image or an error, never panic,
//! hang or allocate what the file merely claims.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    let name = if pick & 1 == 0 { "input.hdr" } else { "input.exr" };
    let _ = halfway::scene::environment::read_bytes(Path::new(name), bytes);
});
