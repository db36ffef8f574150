//! The generator library's error type: the core's errors (files, profiles, shards, images) plus
//! what only the world and the renderer can get wrong.
use std::path::PathBuf;

/// Everything that can go wrong in the generator library, each naming what it concerns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file, profile, shard, mask or image error from the shared layer.
    #[error(transparent)]
    Core(#[from] evr_core::Error),
    /// An unknown house id was asked for.
    #[error("house {id}: {message}")]
    House { id: String, message: String },
    /// The renderer could not be set up or failed.
    #[error("render: {0}")]
    Render(String),
    /// A command-line option names something that is not there or lacks what it needs.
    #[error("{option}: {message}")]
    Options {
        /// The option (`--instance`).
        option: String,
        /// What is wrong, and what would do.
        message: String,
    },
}

/// Result with the generator's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        evr_core::Error::io(path, source).into()
    }
    /// A shard error on `path` (optionally at `row`).
    pub fn shard(path: impl Into<PathBuf>, row: Option<usize>, message: impl Into<String>) -> Self {
        evr_core::Error::shard(path, row, message).into()
    }
    /// An invalid-argument error.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        evr_core::Error::invalid(what, message).into()
    }
}
