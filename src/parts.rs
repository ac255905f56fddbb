//! Renders split by samples, and their exact merge.
//!
//! Every random number is keyed by (seed, pixel, sample, dimension), so `render
//! --samples FIRST..END` draws for its samples exactly the numbers the whole render
//! draws for them, and `--part K/N` is the K-th of N even slices of `--spp`. A split
//! must be by samples, not by pixels: light tracing's splats land anywhere in the
//! image. A part's EXR holds its mean image and, in its header, the ranges of sample
//! indices it holds (`halfway/samples`), the whole render's samples per pixel
//! (`halfway/sppTotal`), the model version of the build (`halfway/modelVersion`) and a
//! fingerprint of everything else that determines the image (`halfway/fingerprint`).
//!
//! `merge` weighs each part's mean by its sample count, in f64. Each part's mean was
//! rounded once to f32 (relative error ≤ 2⁻²⁴; the values a render holds are never
//! negative, so their weighted mean keeps that bound) and the merged mean is rounded
//! once more, while the single render of the same samples rounds its own mean once:
//! the two differ by at most 3·2⁻²⁴ ≈ 1.8·10⁻⁷ of the pixel's value per channel (plus
//! the f64 sums' different order, some 10⁻¹⁵): [`ROUNDING_BOUND`]. A merged
//! file is itself a part holding the union of its parts' samples, so merges of merges
//! work and the operation is associative.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::camera::Camera;
use crate::environment::Environment;
use crate::film::{AttrValue, ImageInfo};
use crate::integrator::Background;
use crate::render::RenderSettings;
use crate::scene::Scene;

/// The renderer's model version: raised whenever a change makes any image differ for
/// the same inputs (a new BSDF term, a changed sampler), so that parts rendered by
/// builds that would not draw the same image are never merged.
pub const MODEL_VERSION: i32 = 1;

/// The largest relative difference per pixel and channel between a merge of parts and
/// the single render of the same samples (see the module's text).
pub const ROUNDING_BOUND: f64 = 3.0 / (1u32 << 24) as f64 + 1e-12;

/// Sorted, disjoint, non-adjacent half-open ranges of sample indices.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SampleRanges {
    ranges: Vec<(u32, u32)>,
}

impl SampleRanges {
    /// `first..end` (empty when `end <= first`).
    pub fn new(first: u32, end: u32) -> SampleRanges {
        SampleRanges {
            ranges: if end > first {
                vec![(first, end)]
            } else {
                Vec::new()
            },
        }
    }

    pub fn ranges(&self) -> &[(u32, u32)] {
        &self.ranges
    }

    /// How many sample indices the ranges hold.
    pub fn count(&self) -> u64 {
        self.ranges.iter().map(|&(a, b)| (b - a) as u64).sum()
    }

    /// `"0..4,8..12"`.
    pub fn to_text(&self) -> String {
        let parts: Vec<String> = self
            .ranges
            .iter()
            .map(|(a, b)| format!("{a}..{b}"))
            .collect();
        parts.join(",")
    }

    /// Reads `to_text`'s form; the ranges must be non-empty, sorted and disjoint.
    pub fn parse(text: &str) -> Result<SampleRanges, String> {
        let mut out = SampleRanges::default();
        for piece in text.split(',') {
            let (a, b) = parse_range(piece)?;
            if let Some(&(_, last)) = out.ranges.last() {
                if a < last {
                    return Err(format!("'{text}': ranges out of order or overlapping"));
                }
            }
            out.push(a, b);
        }
        Ok(out)
    }

    /// Appends `a..b`, which starts at or after the last range's end.
    fn push(&mut self, a: u32, b: u32) {
        match self.ranges.last_mut() {
            Some(last) if last.1 == a => last.1 = b,
            _ => self.ranges.push((a, b)),
        }
    }

    /// The ranges of `0..total` these do not hold.
    pub fn gaps(&self, total: u32) -> Vec<(u32, u32)> {
        let mut gaps = Vec::new();
        let mut at = 0;
        for &(a, b) in &self.ranges {
            if a > at {
                gaps.push((at, a.min(total)));
            }
            at = at.max(b);
        }
        if at < total {
            gaps.push((at, total));
        }
        gaps.retain(|(a, b)| b > a);
        gaps
    }
}

/// `FIRST..END` (END exclusive, FIRST < END).
pub fn parse_range(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{text}' is not FIRST..END (sample indices, END exclusive)");
    let (a, b) = text.trim().split_once("..").ok_or_else(bad)?;
    let a: u32 = a.trim().parse().map_err(|_| bad())?;
    let b: u32 = b.trim().parse().map_err(|_| bad())?;
    if b <= a {
        return Err(format!("'{text}': END must be above FIRST"));
    }
    Ok((a, b))
}

/// `K/N` with 1 ≤ K ≤ N.
pub fn parse_part(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{text}' is not K/N (part K of N, from 1)");
    let (k, n) = text.trim().split_once('/').ok_or_else(bad)?;
    let k: u32 = k.trim().parse().map_err(|_| bad())?;
    let n: u32 = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k == 0 || k > n {
        return Err(format!("'{text}': K must be between 1 and N"));
    }
    Ok((k, n))
}

/// The sample indices of part `k` (from 1) of an even split of `spp` into `n`:
/// `⌊(k−1)·spp/n⌋..⌊k·spp/n⌋`, so the parts tile `0..spp` exactly (a part may be
/// empty when `n > spp`).
pub fn part_range(k: u32, n: u32, spp: u32) -> (u32, u32) {
    let at = |i: u32| ((i as u64 * spp as u64) / n as u64) as u32;
    (at(k - 1), at(k))
}

/// What beyond the sample indices determines a render's image.
pub struct FingerprintInputs<'a> {
    pub scene: &'a Scene,
    pub camera: &'a Camera,
    pub settings: &'a RenderSettings,
    /// The whole render's samples per pixel, as the sampler divides them.
    pub sampler_spp: u32,
    pub environment: Option<&'a Environment>,
    /// How emitters are chosen (`--light-choice`).
    pub light_choice: &'a str,
    pub background: Background,
}

/// SHA-256 (hex) over the scene's bytes and every setting that changes the image:
/// the camera and film, integrator, weights, sampler and its stratification, seed,
/// depth, BRDF model, environment, emitter choice, background and model version.
/// Threads, time budgets and the sample range itself are not in it.
pub fn fingerprint(inputs: &FingerprintInputs) -> String {
    let mut d = Sha256::new();
    let mut field = |name: &str, bytes: &[u8]| {
        for part in [name.as_bytes(), bytes] {
            d.update((part.len() as u64).to_le_bytes());
            d.update(part);
        }
    };
    let s = inputs.settings;
    let c = inputs.camera;
    field("modelVersion", &MODEL_VERSION.to_le_bytes());
    field("scene", &inputs.scene.content_digest);
    field("brdf", inputs.scene.brdf.name().as_bytes());
    let floats = |v: &[f32]| {
        v.iter()
            .flat_map(|x| x.to_bits().to_le_bytes())
            .collect::<Vec<u8>>()
    };
    field("camera.kind", format!("{:?}", c.kind).as_bytes());
    field("camera.lens", format!("{:?}", c.lens).as_bytes());
    let frame: Vec<f32> = [c.origin, c.right, c.up, c.forward]
        .iter()
        .flat_map(|v| v.to_array())
        .collect();
    field("camera.frame", &floats(&frame));
    field("film", format!("{}x{}", c.width, c.height).as_bytes());
    field("integrator", s.integrator.name().as_bytes());
    field("weights", s.weights.name().as_bytes());
    field("sampler", s.sampler.name().as_bytes());
    field("samplerSpp", &inputs.sampler_spp.to_le_bytes());
    field("seed", &s.seed.to_le_bytes());
    field("maxDepth", format!("{:?}", s.max_depth).as_bytes());
    // Only where it is not the paper's estimator, so that its fingerprints stay.
    if s.pooled() || s.integrator == crate::integrator::IntegratorKind::Auto {
        field("estimator", format!("{:?}", s.estimator).as_bytes());
    }
    field("lightChoice", inputs.light_choice.as_bytes());
    field("background", format!("{:?}", inputs.background).as_bytes());
    match inputs.environment {
        None => field("environment", b"none"),
        Some(env) => {
            let mut e = Sha256::new();
            env.digest_into(&mut e);
            field("environment", &e.finalize());
        }
    }
    hex(&d.finalize())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Adds to a render's EXR header what makes it mergeable.
pub fn annotate(info: &mut ImageInfo, ranges: &SampleRanges, fingerprint: &str, sampler_spp: u32) {
    let a = &mut info.attributes;
    a.retain(|(k, _)| {
        !matches!(
            k.as_str(),
            "halfway/samples" | "halfway/fingerprint" | "halfway/sppTotal" | "halfway/modelVersion"
        )
    });
    a.push(("halfway/samples".into(), AttrValue::Text(ranges.to_text())));
    a.push((
        "halfway/fingerprint".into(),
        AttrValue::Text(fingerprint.into()),
    ));
    a.push((
        "halfway/sppTotal".into(),
        AttrValue::Int(sampler_spp.min(i32::MAX as u32) as i32),
    ));
    a.push(("halfway/modelVersion".into(), AttrValue::Int(MODEL_VERSION)));
}

/// A part's header: what `merge` checks before it reads any pixel.
#[derive(Clone, Debug)]
pub struct PartHeader {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub alpha: bool,
    pub ranges: SampleRanges,
    pub fingerprint: String,
    pub sampler_spp: u32,
    pub model_version: i32,
    /// The rest of the header's halfway attributes (integrator, rays, time, ...).
    pub attributes: Vec<(String, AttrValue)>,
}

impl PartHeader {
    /// One of the header's other halfway attributes.
    pub fn attribute(&self, key: &str) -> Option<&AttrValue> {
        self.attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v)
    }
}

/// Why a merge was refused; each names the file(s).
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("{file}: {message}")]
    Read { file: PathBuf, message: String },
    #[error("{file}: not a part of a halfway render: {message}")]
    NotAPart { file: PathBuf, message: String },
    #[error("{file}: made by model version {found}, this build draws model version {ours}: its samples would not match")]
    ModelVersion {
        file: PathBuf,
        found: i32,
        ours: i32,
    },
    #[error("{file}: a different scene or different settings from {first} (fingerprint {found} against {expected})")]
    Fingerprint {
        file: PathBuf,
        first: PathBuf,
        found: String,
        expected: String,
    },
    #[error("{file}: {what} differs from {first}")]
    Mismatch {
        file: PathBuf,
        first: PathBuf,
        what: String,
    },
    #[error("{file} and {other} both hold samples {a}..{b}{duplicate}")]
    Overlap {
        file: PathBuf,
        other: PathBuf,
        a: u32,
        b: u32,
        duplicate: &'static str,
    },
    #[error("samples missing from the parts: {missing} of {total} per pixel ({ranges}); --allow-gaps merges what is there")]
    Gaps {
        missing: u64,
        total: u32,
        ranges: String,
    },
    #[error("no parts to merge")]
    Empty,
}

/// The largest image a part may declare (the render's own limit, 65536²/4).
const MAX_PART_PIXELS: u64 = 1 << 30;

/// Reads a part's header (and checks it is one), without its pixels.
pub fn read_part_header(path: &Path) -> Result<PartHeader, MergeError> {
    let read = |message: String| MergeError::Read {
        file: path.to_path_buf(),
        message,
    };
    let not_part = |message: &str| MergeError::NotAPart {
        file: path.to_path_buf(),
        message: message.into(),
    };
    if !path.exists() {
        return Err(read("no such file (a part not rendered yet?)".into()));
    }
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| read(format!("cannot read it as OpenEXR: {e}")))?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| read("no layer".into()))?;
    let size = header.layer_size;
    if size.width() as u64 * size.height() as u64 > MAX_PART_PIXELS {
        return Err(read(format!(
            "declares {} × {} pixels, more than a render makes",
            size.width(),
            size.height()
        )));
    }
    let names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for c in ["R", "G", "B"] {
        if !names.iter().any(|n| n == c) {
            return Err(not_part(&format!("no {c} channel")));
        }
    }
    let mut attributes = Vec::new();
    let (mut ranges, mut fingerprint, mut spp_total, mut version) = (None, None, None, None);
    for (k, v) in &header.own_attributes.other {
        use exr::meta::attribute::AttributeValue as V;
        let key = k.to_string();
        let value = match v {
            V::Text(t) => AttrValue::Text(t.to_string()),
            V::I32(i) => AttrValue::Int(*i),
            V::F32(f) => AttrValue::Float(*f),
            _ => continue,
        };
        match (key.as_str(), &value) {
            ("halfway/samples", AttrValue::Text(t)) => {
                ranges = Some(
                    SampleRanges::parse(t)
                        .map_err(|e| not_part(&format!("halfway/samples {e}")))?,
                )
            }
            ("halfway/fingerprint", AttrValue::Text(t)) => fingerprint = Some(t.clone()),
            ("halfway/sppTotal", AttrValue::Int(i)) if *i > 0 => spp_total = Some(*i as u32),
            ("halfway/modelVersion", AttrValue::Int(i)) => version = Some(*i),
            _ if key.starts_with("halfway/") => attributes.push((key, value)),
            _ => {}
        }
    }
    let missing = |what: &str| not_part(&format!("its header has no {what}"));
    Ok(PartHeader {
        path: path.to_path_buf(),
        width: size.width() as u32,
        height: size.height() as u32,
        alpha: names.iter().any(|n| n == "A"),
        ranges: ranges.ok_or_else(|| missing("halfway/samples"))?,
        fingerprint: fingerprint.ok_or_else(|| missing("halfway/fingerprint"))?,
        sampler_spp: spp_total.ok_or_else(|| missing("halfway/sppTotal"))?,
        model_version: version.ok_or_else(|| missing("halfway/modelVersion"))?,
        attributes,
    })
}

/// A merged image: the weighted mean of its parts, the union of their samples.
pub struct Merged {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
    pub alpha: Option<Vec<f32>>,
    pub ranges: SampleRanges,
    pub fingerprint: String,
    pub sampler_spp: u32,
    /// Samples per pixel of `0..sampler_spp` no part holds (with `allow_gaps`).
    pub missing: u64,
    /// The header of the merged file: the first part's settings, the parts' summed
    /// counts and times, and the merge's own annotation.
    pub info: ImageInfo,
}

/// Checks that the parts belong together: one model version (this build's), one
/// fingerprint, one size and alpha, no sample held twice, and (unless `allow_gaps`)
/// every sample of the whole render present.
pub fn check_parts(
    parts: &[PartHeader],
    allow_gaps: bool,
) -> Result<(SampleRanges, u64), MergeError> {
    let first = parts.first().ok_or(MergeError::Empty)?;
    for p in parts {
        if p.model_version != MODEL_VERSION {
            return Err(MergeError::ModelVersion {
                file: p.path.clone(),
                found: p.model_version,
                ours: MODEL_VERSION,
            });
        }
        if p.fingerprint != first.fingerprint {
            return Err(MergeError::Fingerprint {
                file: p.path.clone(),
                first: first.path.clone(),
                found: p.fingerprint.clone(),
                expected: first.fingerprint.clone(),
            });
        }
        let mismatch = |what: &str| MergeError::Mismatch {
            file: p.path.clone(),
            first: first.path.clone(),
            what: what.into(),
        };
        if (p.width, p.height) != (first.width, first.height) {
            return Err(mismatch("the image size"));
        }
        if p.alpha != first.alpha {
            return Err(mismatch("the alpha channel"));
        }
        if p.sampler_spp != first.sampler_spp {
            return Err(mismatch("halfway/sppTotal"));
        }
    }
    // Every range with its file, by start: neighbours that overlap name both files.
    let mut all: Vec<(u32, u32, usize)> = parts
        .iter()
        .enumerate()
        .flat_map(|(i, p)| p.ranges.ranges().iter().map(move |&(a, b)| (a, b, i)))
        .collect();
    all.sort_unstable();
    let mut union = SampleRanges::default();
    let mut reach: Option<(u32, usize)> = None;
    for &(a, b, i) in &all {
        if let Some((end, j)) = reach {
            if a < end {
                let same = parts[i].ranges == parts[j].ranges;
                return Err(MergeError::Overlap {
                    file: parts[j].path.clone(),
                    other: parts[i].path.clone(),
                    a,
                    b: b.min(end),
                    duplicate: if same { " (the same part twice?)" } else { "" },
                });
            }
        }
        union.push(a, b);
        if reach.is_none_or(|(end, _)| b > end) {
            reach = Some((b, i));
        }
    }
    let gaps = union.gaps(first.sampler_spp);
    let missing: u64 = gaps.iter().map(|&(a, b)| (b - a) as u64).sum();
    if missing > 0 && !allow_gaps {
        let text = SampleRanges { ranges: gaps }.to_text();
        return Err(MergeError::Gaps {
            missing,
            total: first.sampler_spp,
            ranges: text,
        });
    }
    Ok((union, missing))
}

/// Reads one part's pixels (RGB, and A when the part has it).
fn read_pixels(h: &PartHeader) -> Result<(Vec<[f32; 3]>, Vec<f32>), MergeError> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        &h.path,
        |resolution, _| {
            let (w, hh) = (resolution.width(), resolution.height());
            (w, vec![[0f32; 3]; w * hh], vec![1f32; w * hh])
        },
        |(w, px, a): &mut (usize, Vec<[f32; 3]>, Vec<f32>),
         pos,
         (r, g, b, alpha): (f32, f32, f32, f32)| {
            let i = pos.y() * *w + pos.x();
            px[i] = [r, g, b];
            a[i] = alpha;
        },
    )
    .map_err(|e| MergeError::Read {
        file: h.path.clone(),
        message: format!("cannot read its pixels (truncated or damaged?): {e}"),
    })?;
    let (w, px, a) = image.layer_data.channel_data.pixels;
    if w as u32 != h.width || px.len() != (h.width as usize * h.height as usize) {
        return Err(MergeError::Read {
            file: h.path.clone(),
            message: "its pixels do not match its header".into(),
        });
    }
    Ok((px, a))
}

/// Merges parts already checked together: reads one part at a time into f64 sums
/// weighted by its sample count.
pub fn merge(parts: &[PartHeader], allow_gaps: bool) -> Result<Merged, MergeError> {
    let (ranges, missing) = check_parts(parts, allow_gaps)?;
    let first = &parts[0];
    let n = first.width as usize * first.height as usize;
    let mut sum = vec![[0f64; 3]; n];
    let mut alpha_sum = first.alpha.then(|| vec![0f64; n]);
    let total = ranges.count() as f64;
    for p in parts {
        let (px, a) = read_pixels(p)?;
        let weight = p.ranges.count() as f64;
        for (s, v) in sum.iter_mut().zip(&px) {
            for c in 0..3 {
                s[c] += weight * v[c] as f64;
            }
        }
        if let Some(acc) = &mut alpha_sum {
            for (s, v) in acc.iter_mut().zip(&a) {
                *s += weight * *v as f64;
            }
        }
    }
    let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
    let pixels = sum.iter().map(|s| s.map(|v| (v * inv) as f32)).collect();
    let alpha = alpha_sum.map(|a| a.iter().map(|v| (v * inv) as f32).collect());
    Ok(Merged {
        width: first.width,
        height: first.height,
        pixels,
        alpha,
        info: merged_info(parts, &ranges, &first.fingerprint, first.sampler_spp),
        ranges,
        fingerprint: first.fingerprint.clone(),
        sampler_spp: first.sampler_spp,
        missing,
    })
}

/// The merged file's header: the first part's settings; counts, rays and times summed
/// over the parts; interrupted if any was; then the samples it holds.
fn merged_info(
    parts: &[PartHeader],
    ranges: &SampleRanges,
    fingerprint: &str,
    sampler_spp: u32,
) -> ImageInfo {
    const SUMMED: [&str; 5] = [
        "halfway/renderTime",
        "halfway/rejectedSamples",
        "halfway/raysCamera",
        "halfway/raysExtension",
        "halfway/raysShadow",
    ];
    let mut info = ImageInfo::default();
    for (k, v) in &parts[0].attributes {
        let value = match (k.as_str(), v) {
            ("halfway/spp", _) => AttrValue::Int(ranges.count().min(i32::MAX as u64) as i32),
            ("halfway/interrupted", _) => {
                let any = parts.iter().any(|p| {
                    matches!(p.attribute("halfway/interrupted"), Some(AttrValue::Text(t)) if t == "true")
                });
                AttrValue::Text(any.to_string())
            }
            (key, AttrValue::Float(_)) if SUMMED.contains(&key) => {
                AttrValue::Float(parts.iter().map(|p| attr_f64(p, key)).sum::<f64>() as f32)
            }
            (key, AttrValue::Int(_)) if SUMMED.contains(&key) => AttrValue::Int(
                parts
                    .iter()
                    .map(|p| attr_f64(p, key))
                    .sum::<f64>()
                    .min(i32::MAX as f64) as i32,
            ),
            _ => v.clone(),
        };
        info.attributes.push((k.clone(), value));
    }
    info.attributes.push((
        "halfway/mergedParts".into(),
        AttrValue::Int(parts.len().min(i32::MAX as usize) as i32),
    ));
    annotate(&mut info, ranges, fingerprint, sampler_spp);
    info
}

fn attr_f64(p: &PartHeader, key: &str) -> f64 {
    p.attribute(key).map_or(0.0, |v| match v {
        AttrValue::Int(i) => *i as f64,
        AttrValue::Float(f) => *f as f64,
        AttrValue::Text(_) => 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_parts_tile_the_samples() {
        for (n, spp) in [(1u32, 7u32), (3, 10), (7, 12), (4, 3), (64, 1000)] {
            let mut at = 0;
            for k in 1..=n {
                let (a, b) = part_range(k, n, spp);
                assert_eq!(a, at, "{k}/{n} of {spp}");
                assert!(b >= a);
                at = b;
            }
            assert_eq!(at, spp);
        }
    }

    #[test]
    fn ranges_parse_print_and_find_gaps() {
        let r = SampleRanges::parse("0..4,4..6,9..12").unwrap();
        assert_eq!(r.to_text(), "0..6,9..12");
        assert_eq!(r.count(), 9);
        assert_eq!(r.gaps(16), vec![(6, 9), (12, 16)]);
        assert_eq!(SampleRanges::new(0, 16).gaps(16), vec![]);
        for bad in ["", "3", "4..2", "0..4,2..6", "a..b", "1..2..3"] {
            assert!(SampleRanges::parse(bad).is_err(), "{bad}");
        }
        assert!(
            parse_part("0/3").is_err() && parse_part("4/3").is_err() && parse_part("3").is_err()
        );
        assert_eq!(parse_part("2/3").unwrap(), (2, 3));
        assert_eq!(parse_range("5..9").unwrap(), (5, 9));
    }

    fn header(name: &str, ranges: &str) -> PartHeader {
        PartHeader {
            path: PathBuf::from(name),
            width: 4,
            height: 4,
            alpha: false,
            ranges: SampleRanges::parse(ranges).unwrap(),
            fingerprint: "f".into(),
            sampler_spp: 12,
            model_version: MODEL_VERSION,
            attributes: Vec::new(),
        }
    }

    #[test]
    fn checks_name_the_files() {
        let ok = [header("a", "0..5"), header("b", "5..12")];
        assert_eq!(check_parts(&ok, false).unwrap().0.to_text(), "0..12");
        let e = check_parts(&[header("a", "0..6"), header("b", "5..12")], false).unwrap_err();
        assert!(
            e.to_string().contains("a and b both hold samples 5..6"),
            "{e}"
        );
        let e = check_parts(&[header("a", "0..6"), header("b", "0..6")], false).unwrap_err();
        assert!(e.to_string().contains("the same part twice"), "{e}");
        let e = check_parts(&[header("a", "0..4"), header("b", "6..12")], false).unwrap_err();
        assert!(e.to_string().contains("2 of 12 per pixel (4..6)"), "{e}");
        assert_eq!(
            check_parts(&[header("a", "0..4"), header("b", "6..12")], true)
                .unwrap()
                .1,
            2
        );
        let mut other = header("c", "5..12");
        other.fingerprint = "g".into();
        let e = check_parts(&[header("a", "0..5"), other], false).unwrap_err();
        assert!(e.to_string().starts_with("c: a different scene"), "{e}");
        let mut old = header("d", "5..12");
        old.model_version = MODEL_VERSION + 1;
        let e = check_parts(&[header("a", "0..5"), old], false).unwrap_err();
        assert!(e.to_string().starts_with("d: made by model version"), "{e}");
    }
}
