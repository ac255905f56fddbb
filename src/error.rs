//! Typed library errors. The binary adds context and maps them to exit codes.

use std::path::PathBuf;

/// A failure to turn a file into a scene. Every variant names the file; `what`
/// names the glTF field (a JSON path such as `meshes[0].primitives[1].indices`).
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: not valid glTF JSON: {message}")]
    Json { file: PathBuf, message: String },
    #[error("{file}: not a valid GLB container: {message}")]
    Glb { file: PathBuf, message: String },
    #[error("{file}: {what}: {message}")]
    Invalid {
        file: PathBuf,
        what: String,
        message: String,
    },
    #[error("{file}: extension {extension} is required by the file but not supported by halfway")]
    UnsupportedRequiredExtension { file: PathBuf, extension: String },
}

impl LoadError {
    pub fn invalid(
        file: &std::path::Path,
        what: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        LoadError::Invalid {
            file: file.to_path_buf(),
            what: what.into(),
            message: message.into(),
        }
    }
}

/// A failure while writing an image.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{file}: cannot write: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: unsupported output format (use .exr or .png)")]
    Format { file: PathBuf },
    #[error("{file}: cannot encode image: {message}")]
    Encode { file: PathBuf, message: String },
    #[error("{file}: cannot write: folder {folder} does not exist")]
    NoFolder { file: PathBuf, folder: PathBuf },
    #[error("{file}: cannot write into {folder}: {source}")]
    Folder {
        file: PathBuf,
        folder: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: cannot write: it is a folder")]
    IsFolder { file: PathBuf },
}

/// A render or bench that cannot be set up as asked, found before any work is done.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("{file}: --camera {index}: the scene has {count} camera(s)")]
    NoSuchCamera {
        file: PathBuf,
        index: usize,
        count: usize,
    },
    #[error("{width}×{height}: the film would need {gib:.1} GiB (limit {limit_gib} GiB); lower --width/--height")]
    FilmTooLarge {
        width: u32,
        height: u32,
        gib: f64,
        limit_gib: u64,
    },
    #[error("--write-strategies: {strategies} strategies at {width}×{height} would need {gib:.1} GiB (limit {limit_gib} GiB); lower --strategy-depth or the resolution")]
    StrategiesTooLarge {
        strategies: usize,
        width: u32,
        height: u32,
        gib: f64,
        limit_gib: u64,
    },
}
