//! EVR models and training (libtorch through tch). This crate reads the generator's shards and
//! uses its renderer for stage-2 reinforcement learning; it never writes generator state.

pub mod bench;
pub mod data;
pub mod device;
pub mod model;
pub mod policy;
pub mod predict;
pub mod train;

/// Errors of the trainer crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// libtorch reported an error.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// The generator library failed (profiles, shards, rendering).
    #[error(transparent)]
    Generator(#[from] evr_generator::Error),
    /// A model configuration file is unreadable or holds an impossible value.
    #[error("{}: {message}", path.display())]
    Config {
        /// The config file.
        path: std::path::PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A weights file does not fit the model (missing names, shape mismatches).
    #[error("weights {}: {message}", path.display())]
    Weights {
        /// The weights file.
        path: std::path::PathBuf,
        /// What is wrong, naming the tensor.
        message: String,
    },
    /// A shard or dataset directory cannot be used for training (names the file and the row
    /// group; generator errors name the row).
    #[error("{}: {message}", path.display())]
    Data {
        /// The file or directory.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A checkpoint cannot be written, read, or does not fit the model.
    #[error("checkpoint {0}")]
    Checkpoint(String),
    /// The loader could not be set up or its thread failed.
    #[error("loader: {0}")]
    Loader(String),
    /// Tensors handed to the model have the wrong shapes or values.
    #[error("model input: {0}")]
    Shape(String),
}

/// Result with the trainer's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
