//! The converged image a bench measures against: a file the user names, or one the
//! bench renders itself (`--reference auto`) and keeps for the next run.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use super::{reference_noise, BenchError, Budget, Config, Plan};
use crate::film::{self, AttrValue, ImageInfo};
use crate::integrator::{IntegratorKind, RenderContext, Weights};
use crate::render::{render, Progress, RenderSettings};
use crate::sampler::SamplerKind;

/// The reference's pixels, what they are (for the report), and the relMSE its own
/// noise adds to every figure, where known.
pub struct Reference {
    pub pixels: Vec<[f32; 3]>,
    pub description: String,
    pub noise: Option<f64>,
}

/// The relMSE a reference's own noise adds, where its header records it (as
/// `benches/merge_reference.py` and an `auto` reference do).
pub fn noise_attribute(path: &Path) -> Option<f64> {
    film::read_exr_attributes(path)
        .ok()?
        .into_iter()
        .find(|(k, _)| k == "halfway/noiseRelMSE")
        .and_then(|(_, v)| v.parse::<f64>().ok())
}

/// A reference file, refused unless it is `width`×`height` with finite pixels.
pub fn read(path: &Path, width: u32, height: u32) -> Result<Reference, BenchError> {
    let (rw, rh, pixels) = film::read_exr(path).map_err(BenchError::Image)?;
    if (rw, rh) != (width, height) {
        return Err(BenchError::Reference {
            file: path.to_path_buf(),
            message: format!(
                "the reference is {rw}×{rh}, the bench renders {width}×{height} (set --width and --height to match)"
            ),
        });
    }
    if pixels.iter().flatten().any(|v| !v.is_finite()) {
        return Err(BenchError::Reference {
            file: path.to_path_buf(),
            message: "the reference has non-finite pixels".into(),
        });
    }
    Ok(Reference {
        pixels,
        description: path.display().to_string(),
        noise: noise_attribute(path),
    })
}

/// What `auto` renders, and where it keeps the result.
pub struct AutoReference<'a> {
    /// Samples per pixel.
    pub spp: u32,
    /// The bench's output folder.
    pub folder: &'a Path,
    /// The `--camera` asked for (part of the cache key).
    pub camera_index: Option<usize>,
}

impl AutoReference<'_> {
    /// The cached file for this scene file, geometry, image, model, sample count,
    /// environment and build.
    fn path(&self, ctx: &RenderContext, plan: &Plan) -> Result<PathBuf, BenchError> {
        use std::hash::{Hash, Hasher};
        let scene = ctx.scene;
        let camera = ctx.camera;
        let bytes = std::fs::read(&scene.source).map_err(|source| BenchError::Read {
            file: scene.source.clone(),
            source,
        })?;
        let mut hasher = std::collections::hash_map::DefaultHasher::new();
        bytes.hash(&mut hasher);
        for p in &scene.geometry.positions {
            p.to_array().map(f32::to_bits).hash(&mut hasher);
        }
        (camera.width, camera.height, self.camera_index, self.spp).hash(&mut hasher);
        (scene.brdf.name(), plan.max_depth, env!("HALFWAY_COMMIT")).hash(&mut hasher);
        ctx.lights
            .environment
            .as_ref()
            .map(|e| e.fingerprint())
            .hash(&mut hasher);
        Ok(self
            .folder
            .join(format!("reference-auto-{:016x}.exr", hasher.finish())))
    }

    /// Read from the output folder when an earlier run made it, else rendered with
    /// bdpt/power (every strategy, the best-weighted configuration) and kept there.
    /// `note` hears what is done, `progress` the reference render's passes.
    pub fn get(
        &self,
        ctx: &RenderContext,
        plan: &Plan,
        cancel: &AtomicBool,
        note: &mut dyn FnMut(&str),
        progress: &(dyn Fn(&Progress) + Sync),
    ) -> Result<Reference, BenchError> {
        let camera = ctx.camera;
        let path = self.path(ctx, plan)?;
        let what = format!("auto: {} spp of bdpt/power, {}", self.spp, path.display());
        if path.is_file() {
            let (rw, rh, pixels) = film::read_exr(&path).map_err(BenchError::Image)?;
            if (rw, rh) == (camera.width, camera.height) {
                note(&format!("reference: {what} (cached by an earlier run)"));
                return Ok(Reference {
                    pixels,
                    description: what,
                    noise: noise_attribute(&path),
                });
            }
        }
        note(&format!(
            "reference: rendering {} spp of bdpt/power at {}×{} (kept as {})",
            self.spp,
            camera.width,
            camera.height,
            path.display()
        ));
        let best = Config {
            integrator: IntegratorKind::Bdpt,
            weights: Weights::Power,
            threads: None,
        };
        let settings = RenderSettings {
            // Stratified whatever --sampler says: the cache key does not name a sampler.
            sampler: SamplerKind::Stratified,
            ..plan.settings(
                best,
                Budget::SamplesPerPixel(self.spp),
                // Far from the runs' seeds, which count up from --seed.
                plan.seed.wrapping_add(0x9e37_79b9),
            )
        };
        let result = render(ctx, &settings, cancel, progress).map_err(BenchError::Render)?;
        if result.interrupted {
            return Err(BenchError::Interrupted);
        }
        let noise = reference_noise(&result.pixels, &result.variance);
        let mut info = ImageInfo::default();
        info.attributes
            .push(("halfway/spp".into(), AttrValue::Int(result.spp as i32)));
        info.attributes.push((
            "halfway/noiseRelMSE".into(),
            AttrValue::Text(format!("{noise:e}")),
        ));
        film::write_image(
            &path,
            film::Picture::opaque(result.width, result.height, &result.pixels),
            &info,
            film::Display::default(),
        )?;
        note(&format!(
            "reference rendered in {:.1} s; its noise adds relMSE {noise:.2e}",
            result.elapsed.as_secs_f64()
        ));
        Ok(Reference {
            pixels: result.pixels,
            description: what,
            noise: Some(noise),
        })
    }
}
