//! The film: per-pixel sums in double precision (no loss at high sample counts), and
//! image files written atomically (a temporary file renamed over the target, so a
//! failed write never leaves a truncated image or destroys the previous one), checked
//! before a render and rescued to another file after it if they fail.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{OutputError, SetupError};

/// The most memory the image's own film may ask for.
pub const FILM_MEMORY_LIMIT: u64 = 16 << 30;
/// The most memory the per-strategy films (`--write-strategies`) may ask for.
pub const STRATEGY_MEMORY_LIMIT: u64 = 8 << 30;

fn gib(bytes: u64) -> f64 {
    bytes as f64 / (1u64 << 30) as f64
}

/// Accumulated radiance. A pixel's value is the sum over its samples divided by the
/// sample count: the box filter over the pixel footprint.
#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub sum: Vec<[f64; 3]>,
    /// Sums of squared sample values, for the variance of each pixel's estimate.
    pub sum_sq: Vec<[f64; 3]>,
    /// Contributions splatted from light paths (any pixel's samples may add here).
    pub splat: Vec<[f64; 3]>,
    /// Sums of the samples' coverage: 1 where the camera ray hit the scene.
    pub coverage: Vec<f64>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        Film {
            width,
            height,
            sum: vec![[0.0; 3]; (width * height) as usize],
            sum_sq: vec![[0.0; 3]; (width * height) as usize],
            splat: vec![[0.0; 3]; (width * height) as usize],
            coverage: vec![0.0; (width * height) as usize],
        }
    }

    /// Memory a `width`×`height` film needs (its four per-pixel sums).
    pub fn bytes_needed(width: u32, height: u32) -> u64 {
        width as u64
            * height as u64
            * (3 * std::mem::size_of::<[f64; 3]>() + std::mem::size_of::<f64>()) as u64
    }

    /// The fraction of each pixel's camera rays that hit the scene after `spp` samples:
    /// the alpha of a render over a transparent background.
    pub fn coverage(&self, spp: u32) -> Vec<f32> {
        let inv = if spp == 0 { 0.0 } else { 1.0 / spp as f64 };
        self.coverage.iter().map(|&c| (c * inv) as f32).collect()
    }

    /// Refuses a film that would not fit in [`FILM_MEMORY_LIMIT`], before it is allocated.
    pub fn check_size(width: u32, height: u32) -> Result<(), SetupError> {
        let need = Film::bytes_needed(width, height);
        if need > FILM_MEMORY_LIMIT {
            return Err(SetupError::FilmTooLarge {
                width,
                height,
                gib: gib(need),
                limit_gib: FILM_MEMORY_LIMIT >> 30,
            });
        }
        Ok(())
    }

    /// The mean radiance per pixel after `spp` samples per pixel. Splats are divided
    /// by the number of light paths per pixel too, and by the pixel count, which the
    /// camera's importance carries (see `Camera::importance`).
    pub fn image(&self, spp: u32) -> Vec<[f32; 3]> {
        let inv = if spp == 0 { 0.0 } else { 1.0 / spp as f64 };
        let inv_splat = inv / (self.width as f64 * self.height as f64);
        self.sum
            .iter()
            .zip(&self.splat)
            .map(|(s, p)| std::array::from_fn(|c| (s[c] * inv + p[c] * inv_splat) as f32))
            .collect()
    }
}

impl Film {
    /// Estimated variance of each pixel's mean after `spp` samples (unbiased sample
    /// variance divided by the sample count).
    pub fn variance_of_mean(&self, spp: u32) -> Vec<[f32; 3]> {
        let n = spp as f64;
        self.sum
            .iter()
            .zip(&self.sum_sq)
            .map(|(s, q)| {
                let mut v = [0f32; 3];
                if spp > 1 {
                    for c in 0..3 {
                        let var = ((q[c] - s[c] * s[c] / n) / (n - 1.0)).max(0.0);
                        v[c] = (var / n) as f32;
                    }
                }
                v
            })
            .collect()
    }
}

/// Per-strategy films for `--write-strategies`: for each strategy (s, t) of at most
/// `depth` scattering events (indexed by `bdpt::strategy_index`), the weighted and the
/// unweighted sums, pixel-major so that a row of the image is one contiguous chunk.
/// A strategy either adds to its own sample's pixel (t ≥ 2) or splats (t = 1), never
/// both, so one array holds both kinds and `image` normalises each as it must.
#[derive(Clone, Debug)]
pub struct StrategyFilm {
    pub width: u32,
    pub height: u32,
    pub depth: u32,
    pub count: usize,
    /// Whether merges (`vcm`) have images of their own, after the joins'.
    pub merges: bool,
    /// `[weighted rgb, unweighted rgb]` at `pixel · count + strategy`.
    pub sum: Vec<[f64; 6]>,
    /// Whether strategy k splats (t = 1).
    splats: Vec<bool>,
}

impl StrategyFilm {
    pub fn new(width: u32, height: u32, depth: u32, merges: bool) -> StrategyFilm {
        let count = crate::integrator::bdpt::strategy_count(depth) * (1 + merges as usize);
        let len = (width * height) as usize * count;
        let mut splats = vec![false; count];
        for n in 2..=depth as usize + 2 {
            splats[crate::integrator::bdpt::strategy_index(n - 1, 1)] = true;
        }
        StrategyFilm {
            width,
            height,
            depth,
            count,
            merges,
            sum: vec![[0.0; 6]; len],
            splats,
        }
    }

    /// Memory the films of a `width`×`height` image need up to `depth`.
    pub fn bytes_needed(width: u32, height: u32, depth: u32, merges: bool) -> u64 {
        width as u64
            * height as u64
            * (crate::integrator::bdpt::strategy_count(depth) * (1 + merges as usize)) as u64
            * std::mem::size_of::<[f64; 6]>() as u64
    }

    /// The index of a record's strategy: joins by `bdpt::strategy_index`, merges
    /// after them in the same order.
    pub fn index(&self, r: &crate::integrator::bdpt::StrategyRecord) -> usize {
        r.index(self.depth)
    }

    /// Refuses films that would not fit in [`STRATEGY_MEMORY_LIMIT`]: they are dense,
    /// so this is checked before anything is allocated.
    pub fn check_size(width: u32, height: u32, depth: u32, merges: bool) -> Result<(), SetupError> {
        let need = StrategyFilm::bytes_needed(width, height, depth, merges);
        if need > STRATEGY_MEMORY_LIMIT {
            return Err(SetupError::StrategiesTooLarge {
                strategies: crate::integrator::bdpt::strategy_count(depth) * (1 + merges as usize),
                width,
                height,
                gib: gib(need),
                limit_gib: STRATEGY_MEMORY_LIMIT >> 30,
            });
        }
        Ok(())
    }

    /// Writes one EXR per strategy (s, t) into `dir`: `s{s}_t{t}.exr` weighted (they
    /// sum to the image) and `s{s}_t{t}_unweighted.exr`, each with `info` and the
    /// strategy in its header; with merges, `merge_s{s}_t{t}.exr` and its unweighted
    /// twin for the merge at eye vertex t − 1 of the path join (s, t) makes.
    pub fn write_images(&self, dir: &Path, spp: u32, info: &ImageInfo) -> Result<(), OutputError> {
        let joins = crate::integrator::bdpt::strategy_count(self.depth);
        for n in 2..=self.depth as usize + 2 {
            for t in 1..=n {
                let s = n - t;
                let k = crate::integrator::bdpt::strategy_index(s, t);
                self.write_pair(
                    dir,
                    &format!("s{s}_t{t}"),
                    &format!("{s},{t}"),
                    k,
                    spp,
                    info,
                )?;
                // Merges need a light vertex before the merged one and an eye vertex
                // after the camera.
                if self.merges && s >= 1 && t >= 2 {
                    let (stem, label) = (format!("merge_s{s}_t{t}"), format!("merge {s},{t}"));
                    self.write_pair(dir, &stem, &label, joins + k, spp, info)?;
                }
            }
        }
        Ok(())
    }

    /// Strategy `k`'s weighted and unweighted images, `{stem}.exr` and
    /// `{stem}_unweighted.exr`.
    fn write_pair(
        &self,
        dir: &Path,
        stem: &str,
        label: &str,
        k: usize,
        spp: u32,
        info: &ImageInfo,
    ) -> Result<(), OutputError> {
        for weighted in [true, false] {
            let name = if weighted {
                format!("{stem}.exr")
            } else {
                format!("{stem}_unweighted.exr")
            };
            let mut info = info.clone();
            info.attributes
                .push(("halfway/strategy".into(), AttrValue::Text(label.into())));
            info.attributes.push((
                "halfway/weighted".into(),
                AttrValue::Text(weighted.to_string()),
            ));
            let pixels = self.image(k, weighted, spp);
            write_image(
                &dir.join(name),
                Picture::opaque(self.width, self.height, &pixels),
                &info,
                Display::default(),
            )?;
        }
        Ok(())
    }

    /// The image of strategy `k` after `spp` samples per pixel, normalised as
    /// [`Film::image`] normalises the full image.
    pub fn image(&self, k: usize, weighted: bool, spp: u32) -> Vec<[f32; 3]> {
        let mut inv = if spp == 0 { 0.0 } else { 1.0 / spp as f64 };
        if self.splats[k] {
            inv /= self.width as f64 * self.height as f64;
        }
        let o = if weighted { 0 } else { 3 };
        (0..(self.width * self.height) as usize)
            .map(|p| {
                let s = &self.sum[p * self.count + k];
                std::array::from_fn(|c| (s[o + c] * inv) as f32)
            })
            .collect()
    }
}

/// Metadata stored in the EXR header.
#[derive(Clone, Debug, Default)]
pub struct ImageInfo {
    pub attributes: Vec<(String, AttrValue)>,
}

#[derive(Clone, Debug)]
pub enum AttrValue {
    Int(i32),
    Float(f32),
    Text(String),
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.partial", std::process::id()))
}

/// Writes `bytes` to `path` through a temporary file in the same folder.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let tmp = temp_path(path);
    let io = |source| OutputError::Io {
        file: path.to_path_buf(),
        source,
    };
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// An OpenEXR image of `pixels` (linear RGB) with `info`'s attributes; with `alpha`,
/// RGBA, the colour premultiplied by it as OpenEXR defines (a render over a
/// transparent background already is).
pub fn encode_exr(
    width: u32,
    height: u32,
    pixels: &[[f32; 3]],
    alpha: Option<&[f32]>,
    info: &ImageInfo,
) -> Result<Vec<u8>, String> {
    use exr::prelude::*;
    let (w, h) = (width as usize, height as usize);
    let attrs = exr_attributes(info);
    let mut buf = std::io::Cursor::new(Vec::new());
    let written = match alpha {
        None => {
            let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
                let c = pixels[p.y() * w + p.x()];
                (c[0], c[1], c[2])
            });
            let layer = Layer::new((w, h), attrs, Encoding::FAST_LOSSLESS, channels);
            Image::from_layer(layer)
                .write()
                .non_parallel()
                .to_buffered(&mut buf)
        }
        Some(alpha) => {
            let channels = SpecificChannels::rgba(|p: Vec2<usize>| {
                let i = p.y() * w + p.x();
                let c = pixels[i];
                (c[0], c[1], c[2], alpha[i])
            });
            let layer = Layer::new((w, h), attrs, Encoding::FAST_LOSSLESS, channels);
            Image::from_layer(layer)
                .write()
                .non_parallel()
                .to_buffered(&mut buf)
        }
    };
    written.map_err(|e| e.to_string())?;
    Ok(buf.into_inner())
}

fn exr_attributes(info: &ImageInfo) -> exr::meta::header::LayerAttributes {
    use exr::prelude::*;
    let mut attrs = LayerAttributes::default();
    for (k, v) in &info.attributes {
        let value = match v {
            AttrValue::Int(i) => AttributeValue::I32(*i),
            AttrValue::Float(f) => AttributeValue::F32(*f),
            AttrValue::Text(t) => AttributeValue::Text(Text::from(t.as_str())),
        };
        attrs.other.insert(Text::from(k.as_str()), value);
    }
    attrs
}

/// How linear radiance becomes a viewable PNG: an exposure in stops, then a tone map,
/// then sRGB encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Display {
    pub exposure: f32,
    pub tonemap: ToneMap,
}

/// The curve from exposed radiance to [0, 1] before sRGB encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ToneMap {
    /// Values clamped to [0, 1]: what is brighter than white is white.
    #[default]
    Clamp,
    /// The Khronos PBR Neutral tone mapper: colours up to 0.76 stay as they are (less a
    /// small offset in the darks), brighter ones roll off towards white with their hue
    /// kept, as product renders are shown.
    Neutral,
}

/// The Khronos PBR Neutral tone mapping of a linear colour (the specification's
/// constants: compression from 0.76, desaturation 0.15).
pub fn pbr_neutral(c: [f32; 3]) -> [f32; 3] {
    const START_COMPRESSION: f32 = 0.8 - 0.04;
    const DESATURATION: f32 = 0.15;
    let x = c[0].min(c[1]).min(c[2]);
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    let c = c.map(|v| v - offset);
    let peak = c[0].max(c[1]).max(c[2]);
    if peak < START_COMPRESSION {
        return c;
    }
    let d = 1.0 - START_COMPRESSION;
    let new_peak = 1.0 - d * d / (peak + d - START_COMPRESSION);
    let c = c.map(|v| v * new_peak / peak);
    let g = 1.0 - 1.0 / (DESATURATION * (peak - new_peak) + 1.0);
    c.map(|v| v + (new_peak - v) * g)
}

/// 8-bit sRGB values of linear pixels after exposure and tone mapping; non-finite
/// channels (a bug upstream, counted there) are written black.
pub fn srgb8_displayed(pixels: &[[f32; 3]], display: Display) -> Vec<u8> {
    let scale = 2f32.powf(display.exposure);
    let encode = |x: f32| -> u8 {
        let v = x.clamp(0.0, 1.0);
        let s = if v <= 0.003_130_8 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0 + 0.5) as u8
    };
    pixels
        .iter()
        .flat_map(|p| {
            // Per channel, as the image holds them; an overflow is the largest value.
            let p = p.map(|v| {
                if v.is_finite() {
                    (v * scale).clamp(-f32::MAX, f32::MAX)
                } else {
                    0.0
                }
            });
            let mapped = match display.tonemap {
                ToneMap::Clamp => p,
                ToneMap::Neutral => pbr_neutral(p),
            };
            mapped.map(encode)
        })
        .collect()
}

/// 8-bit sRGB values of linear pixels after exposure (in stops), clamped to [0, 1];
/// non-finite values (a bug upstream, counted there) are written black.
pub fn srgb8(pixels: &[[f32; 3]], exposure: f32) -> Vec<u8> {
    srgb8_displayed(
        pixels,
        Display {
            exposure,
            tonemap: ToneMap::Clamp,
        },
    )
}

/// A PNG of linear pixels as `display` shows them.
/// A PNG of `pixels` as `display` shows them; with `alpha`, RGBA: PNG's alpha is not
/// premultiplied, so the colour shown is the radiance divided by the coverage.
pub fn encode_png(
    width: u32,
    height: u32,
    pixels: &[[f32; 3]],
    alpha: Option<&[f32]>,
    display: Display,
) -> Result<Vec<u8>, String> {
    let mut buf = std::io::Cursor::new(Vec::new());
    match alpha {
        None => {
            let raw = srgb8_displayed(pixels, display);
            let img = image::RgbImage::from_raw(width, height, raw).ok_or("image size mismatch")?;
            img.write_to(&mut buf, image::ImageFormat::Png)
        }
        Some(alpha) => {
            let straight: Vec<[f32; 3]> = pixels
                .iter()
                .zip(alpha)
                .map(|(c, &a)| if a > 0.0 { c.map(|v| v / a) } else { [0.0; 3] })
                .collect();
            let rgb = srgb8_displayed(&straight, display);
            let raw: Vec<u8> = rgb
                .chunks_exact(3)
                .zip(alpha)
                .flat_map(|(c, &a)| [c[0], c[1], c[2], (a.clamp(0.0, 1.0) * 255.0).round() as u8])
                .collect();
            let img =
                image::RgbaImage::from_raw(width, height, raw).ok_or("image size mismatch")?;
            img.write_to(&mut buf, image::ImageFormat::Png)
        }
    }
    .map_err(|e| e.to_string())?;
    Ok(buf.into_inner())
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    Exr,
    Png,
}

pub fn output_format(path: &Path) -> Result<OutputFormat, OutputError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("exr") => Ok(OutputFormat::Exr),
        Some("png") => Ok(OutputFormat::Png),
        _ => Err(OutputError::Format {
            file: path.to_path_buf(),
        }),
    }
}

/// Writes the image in the format the extension names.
/// A render's image: its size, linear radiance and, over a transparent background,
/// its alpha (coverage).
#[derive(Clone, Copy, Debug)]
pub struct Picture<'a> {
    pub width: u32,
    pub height: u32,
    pub pixels: &'a [[f32; 3]],
    pub alpha: Option<&'a [f32]>,
}

impl<'a> Picture<'a> {
    /// Opaque: no alpha channel.
    pub fn opaque(width: u32, height: u32, pixels: &'a [[f32; 3]]) -> Self {
        Picture {
            width,
            height,
            pixels,
            alpha: None,
        }
    }
}

pub fn write_image(
    path: &Path,
    picture: Picture,
    info: &ImageInfo,
    display: Display,
) -> Result<(), OutputError> {
    let Picture {
        width,
        height,
        pixels,
        alpha,
    } = picture;
    let bytes = match output_format(path)? {
        OutputFormat::Exr => encode_exr(width, height, pixels, alpha, info),
        OutputFormat::Png => encode_png(width, height, pixels, alpha, display),
    }
    .map_err(|message| OutputError::Encode {
        file: path.to_path_buf(),
        message,
    })?;
    write_atomically(path, &bytes)
}

/// Where a finished render goes when its own path cannot be written (disk full, the
/// folder gone): beside it, else in the temporary folder. Always OpenEXR, which keeps
/// every value the film holds whatever format was asked for.
pub fn rescue_paths(path: &Path) -> Vec<PathBuf> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "render".into());
    let name = format!("{stem}.rescued-{}.exr", std::process::id());
    vec![
        path.with_file_name(&name),
        std::env::temp_dir().join(format!("halfway-{name}")),
    ]
}

/// Writes the image to the first of `rescue_paths(path)` that takes it and returns
/// that path, or every attempt's error.
pub fn write_rescue_image(
    path: &Path,
    picture: Picture,
    info: &ImageInfo,
) -> Result<PathBuf, Vec<OutputError>> {
    let mut errors = Vec::new();
    for candidate in rescue_paths(path) {
        match write_image(&candidate, picture, info, Display::default()) {
            Ok(()) => return Ok(candidate),
            Err(e) => errors.push(e),
        }
    }
    Err(errors)
}

/// Writes a finished render to each of `paths`. A path that fails now, after the
/// render, must not lose it: the image is rescued once to another file
/// ([`write_rescue_image`]), and each failure's message names where it went. Returns
/// one message per output that could not be written.
pub fn write_images_or_rescue(
    paths: &[PathBuf],
    picture: Picture,
    info: &ImageInfo,
    display: Display,
) -> Vec<String> {
    let mut errors = Vec::new();
    let mut rescued: Option<Result<PathBuf, String>> = None;
    for path in paths {
        if let Err(e) = write_image(path, picture, info, display) {
            let saved = rescued.get_or_insert_with(|| {
                write_rescue_image(path, picture, info).map_err(|errors| {
                    let all: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
                    all.join("; ")
                })
            });
            errors.push(match saved {
                Ok(p) => format!("{e}; the render is saved in {} instead", p.display()),
                Err(why) => format!("{e}; the render could not be saved elsewhere either ({why})"),
            });
        }
    }
    errors
}

/// Fails early, before a render, when `path`'s folder does not exist or cannot be
/// written, or `path` is a folder.
pub fn check_writable(path: &Path) -> Result<(), OutputError> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !folder.is_dir() {
        return Err(OutputError::NoFolder {
            file: path.to_path_buf(),
            folder,
        });
    }
    let probe = folder.join(format!(".halfway-write-test-{}", std::process::id()));
    if let Err(source) = std::fs::write(&probe, b"") {
        return Err(OutputError::Folder {
            file: path.to_path_buf(),
            folder,
            source,
        });
    }
    let _ = std::fs::remove_file(&probe);
    if path.is_dir() {
        return Err(OutputError::IsFolder {
            file: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Reads the first RGB(A) layer of an EXR file as linear RGB, row 0 at the top.
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>), String> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |resolution, _| {
            let (w, h) = (resolution.width(), resolution.height());
            (w, h, vec![[0f32; 3]; w * h])
        },
        |(w, _h, px): &mut (usize, usize, Vec<[f32; 3]>),
         pos,
         (r, g, b, _a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = [r, g, b];
        },
    )
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let (w, h, px) = image.layer_data.channel_data.pixels;
    Ok((w as u32, h as u32, px))
}

/// Reads the string and number attributes of an EXR file's first layer.
pub fn read_exr_attributes(path: &Path) -> Result<Vec<(String, String)>, String> {
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    if let Some(h) = meta.headers.first() {
        for (k, v) in &h.own_attributes.other {
            let s = match v {
                exr::meta::attribute::AttributeValue::Text(t) => t.to_string(),
                exr::meta::attribute::AttributeValue::I32(i) => i.to_string(),
                exr::meta::attribute::AttributeValue::F32(f) => f.to_string(),
                other => format!("{other:?}"),
            };
            out.push((k.to_string(), s));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Khronos PBR Neutral curve at points worked out by hand from its
    /// definition: the darks lose the offset `x − 6.25x²`, mid tones 0.04, and from
    /// 0.76 the peak rolls off towards 1, never reaching it, keeping the hue's order.
    #[test]
    fn pbr_neutral_follows_its_definition() {
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        assert!(close(pbr_neutral([0.5; 3]), [0.46; 3]));
        assert!(close(pbr_neutral([0.04; 3]), [0.01; 3]));
        // Peak 1.96 after the offset: new peak 1 − 0.24² / 1.44 = 0.96, grey stays grey.
        assert!(close(pbr_neutral([2.0; 3]), [0.96; 3]));
        let mut last = 0.0;
        for k in 0..200 {
            let v = pbr_neutral([0.1 * k as f32; 3])[0];
            assert!(v >= last && v < 1.0, "{k}: {v}");
            last = v;
        }
        let c = pbr_neutral([100.0, 50.0, 10.0]);
        assert!(c[0] > c[1] && c[1] > c[2] && c[0] < 1.0, "{c:?}");
    }

    /// Clamping keeps the PNG of before; the neutral map keeps highlights below white.
    #[test]
    fn tone_maps_in_the_png_bytes() {
        let px = [
            [0.2, 0.2, 0.2],
            [5.0, 3.0, 1.0],
            [f32::NAN, 0.5, f32::INFINITY],
        ];
        let clamp = srgb8_displayed(&px, Display::default());
        assert_eq!(clamp, srgb8(&px, 0.0));
        assert_eq!(&clamp[3..6], &[255, 255, 255]);
        assert_eq!(clamp[6], 0);
        let neutral = srgb8_displayed(
            &px,
            Display {
                exposure: 0.0,
                tonemap: ToneMap::Neutral,
            },
        );
        assert!(neutral[3] < 255 && neutral[3] > neutral[4] && neutral[4] > neutral[5]);
        let brighter = srgb8_displayed(
            &px,
            Display {
                exposure: 1.0,
                tonemap: ToneMap::Neutral,
            },
        );
        assert!(brighter[0] > neutral[0]);
    }
}
