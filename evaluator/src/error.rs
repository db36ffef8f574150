//! The evaluator's error type.
use std::path::PathBuf;

/// Everything that can go wrong in the evaluator, each naming what it concerns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The generator library failed (manifests, shards).
    #[error(transparent)]
    Generator(#[from] evr_generator::Error),
    /// A figure could not be drawn or written.
    #[error("figure {}: {message}", path.display())]
    Figure { path: PathBuf, message: String },
}

/// Result with the evaluator's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
