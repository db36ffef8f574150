//! `evr bench train`: an optimiser step's time and memory, or the memory plan.
use super::data::{BenchData, Torch};
use crate::commands::RenderArgs;
use anyhow::Result;
use evr_trainer::bench::fresh::plan_in_fresh_processes;
use evr_trainer::bench::train::{TrainBenchOptions, measure_step};
use serde_json::to_value as json;
use std::path::{Path, PathBuf};

/// Arguments of `evr bench train`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    dataset: BenchData,
    /// Model config (default manifests/models/<profile>.json).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Episodes per optimiser step (default: the config's stage-1 batch; a step's time is
    /// linear in its micro-batches, so a smaller one measures a big model sooner).
    #[arg(long)]
    batch: Option<usize>,
    /// Episodes per forward/backward pass (default: the config's micro_batch, else its batch).
    #[arg(long)]
    micro_batch: Option<usize>,
    /// Plan for this much memory (GB = 1e9 bytes) instead of measuring one micro-batch.
    #[arg(long)]
    budget_gb: Option<f64>,
    /// Timed optimiser steps (after a warm-up pass of one micro-batch).
    #[arg(long, default_value_t = 2)]
    steps: usize,
    #[command(flatten)]
    torch: Torch,
    #[command(flatten)]
    render: RenderArgs,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let (data, config) = a.dataset.with_model(a.config, &a.render, manifests)?;
    let o = TrainBenchOptions {
        data,
        config,
        batch: a.batch,
        micro_batch: a.micro_batch,
        steps: a.steps,
        threads: a.torch.threads,
        device: a.torch.device,
        precision: a.torch.precision,
    };
    match a.budget_gb {
        None => super::print("train", json(&measure_step(&o)?)?, &[]),
        Some(gb) => {
            // Each candidate is this command again, in its own process.
            let leading = [
                "--manifests".into(),
                manifests.into(),
                "bench".into(),
                "train".into(),
            ];
            super::print(
                "train",
                json(&plan_in_fresh_processes(&o, gb, &leading)?)?,
                &[],
            )
        }
    }
}
