//! `evr rollout`: a stage-2 policy's greedy paths for every instance of a split, rendered into
//! episode shards (path kind `active`) that `evr verify` checks and the perception loader reads.
use anyhow::{Context, Result};
use evr_core::profile::Split;
use evr_trainer::policy::rollout::{RolloutOptions, rollout};
use std::path::PathBuf;

/// Arguments of `evr rollout`.
#[derive(clap::Args)]
pub struct Args {
    /// The policy: a stage-2 run directory (its best checkpoint) or a checkpoint file.
    #[arg(long)]
    pub policy: PathBuf,
    /// Dataset directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Split to roll out: train, val or test.
    #[arg(long)]
    pub split: String,
    /// Output directory (a restarted rollout keeps its finished chunks).
    #[arg(long)]
    pub out: PathBuf,
    /// Only the first N instances of the split.
    #[arg(long)]
    pub instances: Option<usize>,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: evr_trainer::device::DeviceSpec,
    /// Perception forward passes: fp32, or bf16 autocast (for CUDA GPUs with bf16 units).
    #[arg(long, value_enum, default_value = "fp32")]
    pub precision: evr_trainer::precision::Precision,
    /// libtorch threads (0: libtorch's default).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Render workers, each with its own device.
    #[arg(long, value_parser = super::workers, default_value_t = 2)]
    pub workers: usize,
    #[command(flatten)]
    pub render: super::render::RenderArgs,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let split = Split::from_name(&a.split)
        .with_context(|| format!("--split {}: want train, val or test", a.split))?;
    let out = a.out.clone();
    let report = rollout(&RolloutOptions {
        policy: a.policy,
        data: a.data,
        split,
        out: a.out,
        device: a.device,
        precision: a.precision,
        threads: a.threads,
        workers: a.workers,
        renderer: a.render.options()?,
        instances: a.instances,
    })?;
    evr_evaluator::card::write(&out)?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
