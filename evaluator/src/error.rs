//! The evaluator's error type.
use std::path::PathBuf;

/// Everything that can go wrong in the evaluator, each naming what it concerns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The shared layer failed (manifests, shards, profiles, files).
    #[error(transparent)]
    Core(#[from] evr_core::Error),
    /// The world library failed (houses and their maps, for the browser).
    #[error(transparent)]
    Generator(#[from] evr_generator::Error),
    /// A figure could not be drawn or written.
    #[error("figure {}: {message}", path.display())]
    Figure { path: PathBuf, message: String },
    /// The run file (`rows.json`) cannot be read or is not the documented JSON.
    #[error("{}: {message}", path.display())]
    RunFile { path: PathBuf, message: String },
    /// A field of the run file names something impossible.
    #[error("{}: field `{field}`: {message}", path.display())]
    RunField {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// A predictions table does not fit its Table 1 row or the dataset (row = row of the file).
    #[error("{}{}: {message}", path.display(), row.map(|r| format!(" row {r}")).unwrap_or_default())]
    Predictions {
        path: PathBuf,
        row: Option<usize>,
        message: String,
    },
    /// The dataset lacks ground truth the predictions need.
    #[error("dataset {}: {message}", path.display())]
    Truth { path: PathBuf, message: String },
    /// The step asked for lies outside the episodes.
    #[error("--step {step}: the dataset's episodes have steps 0..={last}")]
    Step { step: u32, last: u32 },
    /// A selection of `evr browse` (`--split`, `--instances`, `--ids`) that selects nothing or
    /// names what is not there.
    #[error("{option}: {message}")]
    Selection { option: String, message: String },
    /// An output file could not be written.
    #[error("{}: {message}", path.display())]
    Output { path: PathBuf, message: String },
}

/// Result with the evaluator's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
