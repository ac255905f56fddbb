//! `halfway compare`: an image against a reference of the same size.

use std::path::Path;

use anyhow::{bail, Result};

use halfway::film;

pub fn run(image: &Path, reference: &Path) -> Result<()> {
    let (w, h, a) = film::read_exr(image).map_err(anyhow::Error::msg)?;
    let (rw, rh, b) = film::read_exr(reference).map_err(anyhow::Error::msg)?;
    if (w, h) != (rw, rh) {
        bail!(
            "{}: {w}×{h} does not match the reference {} ({rw}×{rh})",
            image.display(),
            reference.display()
        );
    }
    super::emit(&halfway::stats::comparison_report(&a, &b))
}
