//! Environment images: equirectangular linear RGB radiance read from Radiance `.hdr`
//! (RGBE, flat or run-length encoded, through the `image` crate) or OpenEXR (the first
//! RGB layer, through `exr`). Everything a file claims is checked before it is
//! trusted: the format against the file's first bytes, the declared size against
//! [`MAX_ENVIRONMENT_TEXELS`] before any pixel is allocated, and every texel (finite,
//! not negative) and the total (not zero) after decoding, so a bad map is an error
//! naming the file, never a panic or a black render.

use std::io::Cursor;
use std::path::Path;

use crate::error::LoadError;

/// The most texels an environment image may declare: 16384 × 8192, a map of 1.5 GiB
/// as linear RGB floats.
pub const MAX_ENVIRONMENT_TEXELS: u64 = 1 << 27;

/// Linear RGB radiance, row 0 at the top of the image (the direction "up").
#[derive(Clone, Debug)]
pub struct EnvironmentImage {
    pub width: u32,
    pub height: u32,
    /// `texels[y · width + x]`.
    pub texels: Vec<[f32; 3]>,
}

impl EnvironmentImage {
    /// Memory the texels hold.
    pub fn bytes(&self) -> usize {
        self.texels.len() * std::mem::size_of::<[f32; 3]>()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Hdr,
    Exr,
}

const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Reads the environment image at `path`.
pub fn read(path: &Path) -> Result<EnvironmentImage, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    read_bytes(path, &bytes)
}

/// Reads an environment image from `bytes`, in the format `path`'s extension names;
/// `path` names the file in errors.
pub fn read_bytes(path: &Path, bytes: &[u8]) -> Result<EnvironmentImage, LoadError> {
    let bad = |message: String| LoadError::invalid(path, "environment", message);
    let format = match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("hdr") => Format::Hdr,
        Some("exr") => Format::Exr,
        _ => {
            return Err(bad(
                "unsupported environment format (use an equirectangular .hdr or .exr)".into(),
            ))
        }
    };
    // The extension against the first bytes: a mislabelled file is named as such.
    let is_hdr = bytes.starts_with(b"#?");
    let is_exr = bytes.starts_with(&EXR_MAGIC);
    match format {
        Format::Hdr if !is_hdr => {
            return Err(bad(if is_exr {
                "an OpenEXR file named .hdr".into()
            } else {
                "not a Radiance HDR file (no #? signature)".into()
            }))
        }
        Format::Exr if !is_exr => {
            return Err(bad(if is_hdr {
                "a Radiance HDR file named .exr".into()
            } else {
                "not an OpenEXR file (no magic number)".into()
            }))
        }
        _ => {}
    }
    let image = match format {
        Format::Hdr => read_hdr(bytes).map_err(bad)?,
        Format::Exr => read_exr(bytes).map_err(bad)?,
    };
    check_texels(&image).map_err(bad)?;
    Ok(image)
}

fn check_size(width: u64, height: u64) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("the image is {width}×{height}: it has no texels"));
    }
    if width.saturating_mul(height) > MAX_ENVIRONMENT_TEXELS {
        return Err(format!(
            "the image declares {width}×{height} texels, more than the {MAX_ENVIRONMENT_TEXELS} an environment may have"
        ));
    }
    Ok(())
}

fn read_hdr(bytes: &[u8]) -> Result<EnvironmentImage, String> {
    use image::ImageDecoder;
    // Some writers sign the file "#?RGBE" rather than Radiance's own "#?RADIANCE"; the
    // decoder, kept strict about the rest of the header, knows only the latter.
    let signed: std::borrow::Cow<[u8]> = match bytes.strip_prefix(b"#?RGBE\n") {
        Some(rest) => [b"#?RADIANCE\n".as_slice(), rest].concat().into(),
        None => bytes.into(),
    };
    let decoder = image::codecs::hdr::HdrDecoder::new(Cursor::new(&signed[..]))
        .map_err(|e| format!("not a readable Radiance HDR file: {e}"))?;
    let (width, height) = decoder.dimensions();
    check_size(width as u64, height as u64)?;
    let mut buf = vec![0u8; decoder.total_bytes() as usize];
    decoder
        .read_image(&mut buf)
        .map_err(|e| format!("truncated or corrupt Radiance HDR pixels: {e}"))?;
    let texels = buf
        .chunks_exact(12)
        .map(|c| {
            std::array::from_fn(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
        })
        .collect();
    Ok(EnvironmentImage {
        width,
        height,
        texels,
    })
}

fn read_exr(bytes: &[u8]) -> Result<EnvironmentImage, String> {
    use exr::prelude::*;
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| format!("not a readable OpenEXR file: {e}"))?;
    if meta.headers.is_empty() {
        return Err("the OpenEXR file has no layer".into());
    }
    // The reader takes the first layer with RGB channels, so every layer's declared
    // size is checked before any is decoded.
    for header in meta.headers.iter() {
        let size = header.layer_size;
        check_size(size.width() as u64, size.height() as u64)?;
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |resolution, _| {
                let (w, h) = (resolution.width(), resolution.height());
                (w, vec![[0f32; 3]; w * h])
            },
            |(w, px): &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = [r, g, b];
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| format!("unreadable OpenEXR pixels (an RGB layer is needed): {e}"))?;
    let layer = image.layer_data;
    let (w, texels) = layer.channel_data.pixels;
    let h = texels.len() / w.max(1);
    Ok(EnvironmentImage {
        width: w as u32,
        height: h as u32,
        texels,
    })
}

/// Radiance is finite and not negative, and a map that emits nothing is a mistake.
fn check_texels(image: &EnvironmentImage) -> Result<(), String> {
    let w = image.width as usize;
    if let Some(i) = image
        .texels
        .iter()
        .position(|t| t.iter().any(|c| !c.is_finite() || *c < 0.0))
    {
        let t = image.texels[i];
        return Err(format!(
            "texel ({}, {}) is [{}, {}, {}]: radiance must be finite and not negative",
            i % w,
            i / w,
            t[0],
            t[1],
            t[2]
        ));
    }
    if image.texels.iter().all(|t| t.iter().all(|&c| c == 0.0)) {
        return Err("every texel is black: the environment would emit nothing".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat (uncompressed) Radiance HDR file of the given RGBE texels.
    pub(crate) fn hdr_file(width: u32, height: u32, texels: &[[u8; 4]]) -> Vec<u8> {
        let mut f =
            format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {height} +X {width}\n").into_bytes();
        for t in texels {
            f.extend_from_slice(t);
        }
        f
    }

    #[test]
    fn reads_rgbe_texels_in_row_order() {
        // RGBE (128, 64, 32, 129): mantissas / 256 · 2^(129 − 128).
        let f = hdr_file(2, 1, &[[128, 64, 32, 129], [0, 0, 0, 0]]);
        let img = read_bytes(Path::new("sky.hdr"), &f).unwrap();
        assert_eq!((img.width, img.height), (2, 1));
        let t = img.texels[0];
        for (got, want) in t.iter().zip([1.0, 0.5, 0.25]) {
            assert!((got - want).abs() < 0.01, "{t:?}");
        }
        assert_eq!(img.texels[1], [0.0; 3]);
    }

    #[test]
    fn reads_either_signature() {
        let f = hdr_file(1, 1, &[[128, 128, 128, 129]]);
        let rgbe = [b"#?RGBE".as_slice(), &f[b"#?RADIANCE".len()..]].concat();
        let img = read_bytes(Path::new("a.hdr"), &rgbe).unwrap();
        assert_eq!(img.texels[0], [1.0; 3]);
    }

    #[test]
    fn bad_maps_are_refused_naming_the_file() {
        let one = [[128u8, 128, 128, 128]];
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            ("a.hdr", b"P6 not radiance".to_vec(), "no #? signature"),
            ("a.hdr", EXR_MAGIC.to_vec(), "OpenEXR file named .hdr"),
            (
                "a.exr",
                hdr_file(1, 1, &one),
                "Radiance HDR file named .exr",
            ),
            ("a.exr", b"garbage".to_vec(), "no magic number"),
            (
                "a.png",
                hdr_file(1, 1, &one),
                "unsupported environment format",
            ),
            (
                "a.hdr",
                b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n".to_vec(),
                "not a readable",
            ),
            ("a.hdr", hdr_file(4, 4, &one), "truncated"),
            ("a.hdr", hdr_file(0, 4, &[]), "has no texels"),
            ("a.hdr", hdr_file(100_000, 100_000, &one), "more than"),
            (
                "a.hdr",
                hdr_file(2, 1, &[[0; 4], [0; 4]]),
                "every texel is black",
            ),
        ];
        for (name, bytes, needle) in cases {
            let e = read_bytes(Path::new(name), &bytes).unwrap_err().to_string();
            assert!(e.starts_with(name) && e.contains(needle), "{name}: {e}");
        }
    }

    /// OpenEXR maps: read as written, and refused with a NaN, an infinite or a
    /// negative texel, naming the texel.
    #[test]
    fn reads_exr_and_refuses_non_radiance() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, bad: Option<f32>| {
            let p = dir.path().join(name);
            exr::prelude::write_rgb_file(&p, 3, 2, |x, y| {
                let v = (x + 3 * y) as f32 * 0.5 + 0.25;
                match bad {
                    Some(b) if (x, y) == (2, 1) => (v, b, v),
                    _ => (v, 2.0 * v, 3.0 * v),
                }
            })
            .unwrap();
            p
        };
        let img = read(&write("good.exr", None)).unwrap();
        assert_eq!((img.width, img.height), (3, 2));
        // Row 1, column 1: (1 + 3·1)·0.5 + 0.25.
        assert_eq!(img.texels[3 + 1], [2.25, 4.5, 6.75]);
        for (name, v) in [
            ("nan.exr", f32::NAN),
            ("inf.exr", f32::INFINITY),
            ("neg.exr", -1.0),
        ] {
            let e = read(&write(name, Some(v))).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("texel (2, 1)"), "{e}");
        }
        let e = read(&dir.path().join("missing.exr"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("missing.exr") && e.contains("cannot read"),
            "{e}"
        );
    }
}
