//! `evr bench loader`: the perception loader, and its Python peer.
use super::data::BenchData;
use crate::commands::RenderArgs;
use anyhow::Result;
use evr_trainer::bench::LoaderBenchOptions;
use evr_trainer::bench::peer::{loader_bench_with_peer, peer_python};
use serde_json::to_value as json;
use std::path::{Path, PathBuf};

/// Arguments of `evr bench loader`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    dataset: BenchData,
    /// Model config (default manifests/models/<profile>.json).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Episodes per batch (default: the config's stage-1 batch).
    #[arg(long)]
    batch: Option<usize>,
    /// Decode and libtorch threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Batches in the loader-only pass.
    #[arg(long, default_value_t = 12)]
    batches: usize,
    /// Timed training steps per training pass (0: the loader pass only).
    #[arg(long, default_value_t = 4)]
    train_steps: usize,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    device: evr_trainer::device::DeviceSpec,
    /// Skip the pyarrow + Pillow peer.
    #[arg(long)]
    no_peer: bool,
    #[command(flatten)]
    render: RenderArgs,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let (data, config) = a.dataset.with_model(a.config, &a.render, manifests)?;
    let o = LoaderBenchOptions {
        data,
        config,
        batch: a.batch,
        threads: a.threads,
        batches: a.batches,
        train_steps: a.train_steps,
        device: a.device,
    };
    let python = (!a.no_peer).then(peer_python);
    let r = loader_bench_with_peer(&o, python.as_deref())?;
    super::print(
        "loader",
        json(&r)?,
        &[("profile", a.dataset.profile.into())],
    )
}
