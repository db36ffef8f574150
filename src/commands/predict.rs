//! `evr predict`: a trained perception model over a split, writing the predictions table the
//! evaluator reads. Ends with one JSON line (output, rows, last-step metrics, seconds).
use anyhow::{Context, Result};
use evr_core::profile::Split;
use evr_trainer::data::Paths;
use evr_trainer::predict::{self, PredictOptions};
use std::path::PathBuf;

/// Arguments of `evr predict`.
#[derive(clap::Args)]
pub struct Args {
    /// A checkpoint file, or a run directory (its best checkpoint).
    #[arg(long)]
    pub model: PathBuf,
    /// Dataset or rollout directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Split: train, val or test.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Episodes: passive, shortest, random or active.
    #[arg(long, value_enum, default_value = "shortest")]
    pub paths: Paths,
    /// Feed frame 0 repeated T+1 times (the PP* view).
    #[arg(long)]
    pub replicate_first: bool,
    /// Output directory (predictions-<split>-<paths>[-replicated]-00000.parquet and .json).
    #[arg(long)]
    pub out: PathBuf,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: evr_trainer::device::DeviceSpec,
    /// Perception forward passes: fp32, or bf16 autocast (for CUDA GPUs with bf16 units).
    #[arg(long, value_enum, default_value = "fp32")]
    pub precision: evr_trainer::precision::Precision,
    /// libtorch and decoding threads (0: libtorch's default).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Episodes per batch.
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Only the first N instances of the split.
    #[arg(long)]
    pub instances: Option<usize>,
    /// Warp at the target's true depth (the aligned fusion's oracle bound).
    #[arg(long)]
    pub oracle_depth: bool,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let split = Split::from_name(&a.split)
        .with_context(|| format!("--split {}: want train, val or test", a.split))?;
    let report = predict::predict(&PredictOptions {
        model: a.model,
        data: a.data,
        split,
        paths: a.paths,
        replicate_first: a.replicate_first,
        out: a.out,
        device: a.device,
        precision: a.precision,
        threads: a.threads,
        batch: a.batch,
        instances: a.instances,
        oracle_depth: a.oracle_depth,
    })?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
