//! EVR models and training (libtorch through tch). This crate reads the shards through `evr-core`
//! and uses the generator's world and renderer only for stage-2 reinforcement learning and
//! rollouts; it never writes generator state.

pub mod bench;
pub mod data;
pub mod device;
pub mod init;
pub mod learner;
pub mod model;
pub mod policy;
pub mod precision;
pub mod predict;
pub mod pretrain;
pub mod train;

/// A training stage as `evr train --stage` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainStage {
    /// The backbone's pretraining on the views' dense labels (the ImageNet stand-in).
    #[value(name = "0")]
    Zero,
    /// Perception on passive or shortest paths.
    #[value(name = "1")]
    One,
    /// The policy (REINFORCE against the live renderer).
    #[value(name = "2")]
    Two,
    /// Perception fine-tuning on the policy's active paths.
    #[value(name = "3")]
    Three,
}

/// Errors of the trainer crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// libtorch reported an error.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// The shared layer failed (profiles, shards, masks, files).
    #[error(transparent)]
    Core(#[from] evr_core::Error),
    /// The generator library failed (worlds, rendering).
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
    /// A model or policy configuration built in memory (not read from a file) holds an
    /// impossible value.
    #[error("{config} config: {message}")]
    InvalidConfig {
        /// Which configuration: `model` or `policy`.
        config: &'static str,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A device string that is not cpu, cuda or cuda:N, or a CUDA device libtorch does not see.
    #[error("device {name}: {message}")]
    Device {
        /// The device as given.
        name: String,
        /// What is wrong with it.
        message: String,
    },
    /// A command-line or run option holds an impossible value or lacks one it needs.
    #[error("{option}: {message}")]
    Options {
        /// The option as given, with its value (`--paths sp`, `--stage 3`).
        option: String,
        /// What is wrong, and what would do.
        message: String,
    },
    /// A JSON file of the run (run.json, config.json, a report, metrics.jsonl) cannot be read,
    /// parsed, serialised or written.
    #[error("{}: {message}", path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// What failed.
        message: String,
    },
    /// The training loss became NaN or infinite (at `step`/`epoch` of a run, when known).
    #[error("loss is {loss}{}: lower the learning rate", at_step(*.step, *.epoch))]
    Diverged {
        /// Optimiser steps done before the one that diverged (None outside a run).
        step: Option<u64>,
        /// Epoch of that step (None outside a run).
        epoch: Option<u64>,
        /// The non-finite loss.
        loss: f64,
    },
    /// A worker thread panicked.
    #[error("{worker} panicked: {panic}")]
    Worker {
        /// Which worker (`an env worker`).
        worker: String,
        /// The panic's message.
        panic: String,
    },
    /// The stage-2 environment or an episode rollout was driven out of order or with arguments
    /// that do not fit its episodes (action counts, ended episodes, no policy network).
    #[error("env: {0}")]
    Env(String),
    /// A dataset instance record holds an impossible value.
    #[error("instance {instance}: {message}")]
    Instance {
        /// The instance's id.
        instance: String,
        /// What is wrong.
        message: String,
    },
    /// A benchmark cannot take a measurement on this system.
    #[error("cannot measure: {0}")]
    Measurement(String),
    /// Tensors handed to the model (its heads, RoI ops, mask targets) have the wrong shapes or
    /// values.
    #[error("model input: {0}")]
    Shape(String),
}

/// ` at step S (epoch E)` when the step is known, else nothing.
fn at_step(step: Option<u64>, epoch: Option<u64>) -> String {
    match (step, epoch) {
        (Some(s), Some(e)) => format!(" at step {s} (epoch {e})"),
        (Some(s), None) => format!(" at step {s}"),
        (None, Some(e)) => format!(" in epoch {e}"),
        (None, None) => String::new(),
    }
}

/// The message of a thread's panic payload (`&str` or `String`; other payloads are unnamed).
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a non-string payload".into())
}

/// Result with the trainer's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::Error;

    #[test]
    fn diverged_names_the_step_when_known() {
        let in_run = Error::Diverged {
            step: Some(12),
            epoch: Some(0),
            loss: f64::NAN,
        };
        assert_eq!(
            in_run.to_string(),
            "loss is NaN at step 12 (epoch 0): lower the learning rate"
        );
        let alone = Error::Diverged {
            step: None,
            epoch: None,
            loss: f64::INFINITY,
        };
        assert_eq!(alone.to_string(), "loss is inf: lower the learning rate");
    }

    #[test]
    fn worker_panics_carry_their_message() {
        let p = std::thread::spawn(|| panic!("boom {}", 7))
            .join()
            .unwrap_err();
        assert_eq!(super::panic_message(p.as_ref()), "boom 7");
        let p = std::thread::spawn(|| std::panic::panic_any(3))
            .join()
            .unwrap_err();
        assert_eq!(super::panic_message(p.as_ref()), "a non-string payload");
    }
}
