//! `KHR_texture_basisu`: KTX2 images holding Basis Universal data (ETC1S with BasisLZ,
//! or UASTC, optionally Zstandard-compressed), transcoded once at load to 8-bit RGBA
//! by the `basisu` crate, a pure-Rust port of the reference transcoder that matches it
//! byte for byte (checked here against `basisu -unpack`, see tests/compressed.rs).
//! Only the base level is kept: the renderer filters texels itself.

use super::texture::{Texture, MAX_TEXELS};

/// The KTX 2.0 file identifier.
pub const MAGIC: [u8; 12] = [
    0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB, b'\r', b'\n', 0x1A, b'\n',
];

/// Decodes a KTX2 file's base image to RGBA texels.
pub fn decode(bytes: &[u8], name: &str) -> Result<Texture, String> {
    if !bytes.starts_with(&MAGIC) {
        return Err("declared image/ktx2 but is not a KTX2 file".into());
    }
    let t = basisu::Transcoder::new(bytes)
        .map_err(|e| format!("not a Basis Universal KTX2 image ({e:?})"))?;
    let (w, h) = t.base_dimensions();
    if w == 0 || h == 0 {
        return Err("KTX2 image has zero size".into());
    }
    if u64::from(w) * u64::from(h) > MAX_TEXELS {
        return Err(format!(
            "KTX2 image of {w}×{h} texels exceeds the limit of {MAX_TEXELS}"
        ));
    }
    if t.is_video() {
        return Err("KTX2 video textures are not supported".into());
    }
    let rgba = t
        .transcode(0, basisu::TargetFormat::Rgba32, basisu::DecodeFlags::NONE)
        .map_err(|e| format!("KTX2 image does not transcode ({e:?})"))?;
    if rgba.len() != (w as usize) * (h as usize) * 4 {
        return Err("KTX2 image transcoded to the wrong size".into());
    }
    let texels = rgba
        .chunks_exact(4)
        .map(|p| [p[0], p[1], p[2], p[3]])
        .collect();
    let mut tex = Texture::from_rgba8(w, h, texels, false);
    tex.name = name.to_string();
    Ok(tex)
}
