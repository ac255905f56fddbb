//! The commands behind `main.rs`, one file each: each wires library objects together
//! for its command and reports to the terminal; the work itself is the library's.
//! What every command shares lives here: the scene arguments, the backend choice,
//! writing to standard output, Ctrl-C, the progress bar and error messages.

pub mod bench;
pub mod bench_rays;
pub mod compare;
pub mod info;
pub mod render;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

use anyhow::Result;

use halfway::accel::Backend;
use halfway::bsdf::BrdfModel;
use halfway::scene::{self, LoadOptions};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AccelArg {
    /// The built-in BVH.
    Bvh,
    /// Intel Embree 3 (builds with `--features embree`).
    Embree,
}

#[derive(clap::Args)]
pub struct SceneArgs {
    /// The scene: a .gltf or .glb file.
    pub scene: PathBuf,
    /// Ray-query backend.
    #[arg(long, value_enum)]
    pub accel: Option<AccelArg>,
    /// Let buffer and image URIs point outside the scene's folder.
    #[arg(long)]
    pub allow_outside_uris: bool,
    /// Reflection model: glTF's metallic-roughness, or the paper's modified Phong
    /// model mapped from the same parameters (docs/cli.md: "--brdf").
    #[arg(long, value_enum, default_value_t = BrdfModel::Gltf)]
    pub brdf: BrdfModel,
}

impl SceneArgs {
    /// The backend asked for, or the best this build has.
    pub fn backend(&self) -> Result<Backend> {
        match self.accel {
            Some(AccelArg::Bvh) => Ok(Backend::Bvh),
            #[cfg(feature = "embree")]
            Some(AccelArg::Embree) => Ok(Backend::Embree),
            #[cfg(not(feature = "embree"))]
            Some(AccelArg::Embree) => {
                anyhow::bail!("--accel embree: this build has no Embree backend (rebuild with --features embree)")
            }
            None => Ok(Backend::default_for_build()),
        }
    }

    /// The scene, with the reflection model asked for.
    pub fn load(&self) -> Result<scene::Scene> {
        let opts = LoadOptions {
            allow_outside_uris: self.allow_outside_uris,
        };
        let mut scene = scene::load(&self.scene, &opts)?;
        scene.brdf = self.brdf;
        Ok(scene)
    }
}

/// Each of the scene's load warnings, once, on standard error.
pub fn print_warnings(scene: &scene::Scene, verbose: bool) {
    if verbose {
        for w in &scene.warnings {
            eprintln!("halfway: warning: {}: {w}", scene.source.display());
        }
    }
}

/// A note on standard error, unless quiet.
pub fn note(verbose: bool, text: &str) {
    if verbose {
        eprintln!("halfway: note: {text}");
    }
}

/// Writes to standard output; a closed pipe (`halfway info … | head`) is not an error.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// A flag the first Ctrl-C sets, so that the work in flight ends cleanly and what is
/// finished is saved; a second Ctrl-C quits at once.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let cancel = Arc::new(AtomicBool::new(false));
    let presses = Arc::new(AtomicU32::new(0));
    {
        let cancel = cancel.clone();
        let presses = presses.clone();
        let _ = ctrlc::set_handler(move || {
            if presses.fetch_add(1, Ordering::SeqCst) >= 1 {
                eprintln!("\nhalfway: interrupted twice; exiting without writing");
                std::process::exit(130);
            }
            eprintln!("\nhalfway: interrupt: finishing the current pass and saving (Ctrl-C again to quit)");
            cancel.store(true, Ordering::SeqCst);
        });
    }
    cancel
}

/// A progress bar of `length` steps, or none when quiet or not on a terminal.
pub fn progress_bar(verbose: bool, length: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !(verbose && std::io::stderr().is_terminal()) {
        return None;
    }
    let bar = indicatif::ProgressBar::new(length);
    let style = indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} ETA {eta}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    Some(bar)
}

/// An error and its causes, each said once: a library error that quotes its cause
/// (`"{file}: cannot read: {source}"`) and also reports it as its source is not
/// followed by the cause a second time.
pub fn error_message(e: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if text.is_empty() || message.ends_with(&text) {
            continue;
        }
        if !message.is_empty() {
            message += ": ";
        }
        message += &text;
    }
    message
}
