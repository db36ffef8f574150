//! The flags of `evr train` that every stage shares: device, threads, seed, lengths and
//! checkpointing.
use evr_trainer::device::DeviceSpec;

/// Device, threads, seed, lengths and checkpointing of a run.
#[derive(clap::Args)]
pub struct RunArgs {
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: DeviceSpec,
    /// Perception forward passes: fp32, or bf16 autocast (for CUDA GPUs with bf16 units).
    #[arg(long, value_enum, default_value = "fp32")]
    pub precision: evr_trainer::precision::Precision,
    /// libtorch and decoding threads (0: libtorch's default).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Seed of initialisation and batch order (default: the dataset's profile seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Epochs (default: the config's for the stage).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Train on the first N training instances only.
    #[arg(long)]
    pub train_instances: Option<usize>,
    /// Validate on the first N val instances only.
    #[arg(long)]
    pub val_instances: Option<usize>,
    /// Write the last checkpoint every N optimiser steps (and at each epoch end; stage 2: N
    /// updates).
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: u64,
    /// Stop with a checkpoint after N optimiser steps (resume later with --resume).
    #[arg(long)]
    pub stop_after: Option<u64>,
}
