//! `evr bench env`: the stage-2 environment.
use super::data::{BenchData, Torch};
use crate::commands::RenderArgs;
use anyhow::Result;
use evr_trainer::bench::{EnvBenchOptions, env_bench};
use serde_json::to_value as json;
use std::path::{Path, PathBuf};

/// Arguments of `evr bench env`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    dataset: BenchData,
    /// Perception config (default manifests/models/<profile>.json).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Policy config (default manifests/policies/<profile>.json).
    #[arg(long)]
    policy_config: Option<PathBuf>,
    /// Episodes stepped together (default: the policy config's envs).
    #[arg(long)]
    envs: Option<usize>,
    /// Timed vectors of episodes (after as many warm-up ones).
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// Render workers.
    #[arg(long, value_parser = crate::commands::workers, default_value_t = 2)]
    workers: usize,
    #[command(flatten)]
    torch: Torch,
    #[command(flatten)]
    render: RenderArgs,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let d = &a.dataset;
    let (data, config) = d.with_model(a.config, &a.render, manifests)?;
    let o = EnvBenchOptions {
        data,
        config,
        policy_config: d.config(a.policy_config, "policies", manifests),
        envs: a.envs,
        rounds: a.rounds,
        workers: a.workers,
        threads: a.torch.threads,
        device: a.torch.device,
        precision: a.torch.precision,
        renderer: a.render.options()?,
    };
    super::print(
        "env",
        json(&env_bench(&o)?)?,
        &[("profile", d.profile.clone().into())],
    )
}
