//! `halfway merge`: the parts of a split render into one image, refused with the
//! file named when they do not belong together.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};

use halfway::film::{self, Display, Picture};
use halfway::parts;

pub fn run(
    inputs: &[PathBuf],
    outputs: &[PathBuf],
    allow_gaps: bool,
    display: Display,
    quiet: bool,
) -> Result<()> {
    for o in outputs {
        film::output_format(o)?;
        film::check_writable(o)?;
    }
    let start = Instant::now();
    let headers = inputs
        .iter()
        .map(|p| parts::read_part_header(p))
        .collect::<Result<Vec<_>, _>>()?;
    let merged = parts::merge(&headers, allow_gaps)?;
    let picture = Picture {
        width: merged.width,
        height: merged.height,
        pixels: &merged.pixels,
        alpha: merged.alpha.as_deref(),
    };
    let errors = film::write_images_or_rescue(outputs, picture, &merged.info, display);
    if !quiet {
        let names: Vec<String> = outputs.iter().map(|o| o.display().to_string()).collect();
        eprintln!(
            "halfway: merged {} part(s), samples {} ({} per pixel{}), {}×{}, in {:.2} s → {}",
            headers.len(),
            merged.ranges.to_text(),
            merged.ranges.count(),
            if merged.missing > 0 {
                format!(", {} of {} missing", merged.missing, merged.sampler_spp)
            } else {
                String::new()
            },
            merged.width,
            merged.height,
            start.elapsed().as_secs_f64(),
            names.join(", ")
        );
    }
    if !errors.is_empty() {
        bail!("{}", errors.join("\n"));
    }
    Ok(())
}
