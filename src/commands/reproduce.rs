//! `evr reproduce`: the whole benchmark on a profile — generate, verify, statistics, the three
//! training stages, rollouts, predictions for Table 1's seven rows, evaluation
//! ([`crate::pipeline`]). A killed run resumes where it stopped. Ends with one JSON line saying
//! where everything is.
use super::render::RenderArgs;
use crate::pipeline::{PipelineOptions, reproduce};
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Arguments of `evr reproduce`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name): `quick`, `ci`, `paper-smoke` or `paper` (its model and policy configs are
    /// manifests/models/<name>.json and manifests/policies/<name>.json).
    #[arg(long, default_value = "quick")]
    profile: String,
    /// Output folder (data/<profile> by convention); an interrupted run is resumed.
    #[arg(long)]
    out: PathBuf,
    /// Threads for generation, rendering, libtorch and decoding (default: all cores).
    #[arg(long, value_parser = super::workers)]
    workers: Option<usize>,
    /// cpu, cuda or cuda:N for the models.
    #[arg(long, default_value = "cpu")]
    device: evr_trainer::device::DeviceSpec,
    /// Perception forward passes: fp32, or bf16 autocast (for CUDA GPUs with bf16 units).
    #[arg(long, value_enum, default_value = "fp32")]
    precision: evr_trainer::precision::Precision,
    /// Training seeds per perception model (PP, SP, AP), from the manifest's seed up; Table 1
    /// is the seed-averaged model with the seed spread beside it (default: the model config's
    /// `training.seeds`).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=100))]
    seeds: Option<u16>,
    /// Model config in manifests/models/ (default: the profile's), e.g. ci-aligned.
    #[arg(long)]
    model: Option<String>,
    #[command(flatten)]
    render: RenderArgs,
}

impl Args {
    /// The profile and the number of render workers its generation starts.
    pub fn render_workers(&self) -> (&str, usize) {
        let cores = evr_generator::dataset::all_cores();
        (&self.profile, self.workers.unwrap_or(cores))
    }
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let threads = a.workers.unwrap_or_else(evr_generator::dataset::all_cores);
    let opts = PipelineOptions {
        profile: a.profile.clone(),
        out: a.out.clone(),
        manifests: manifests.to_path_buf(),
        threads,
        device: a.device,
        precision: a.precision,
        renderer: a.render.options()?,
        seeds: a.seeds.map(usize::from),
        model: a.model.clone(),
    };
    let g = super::generate::Args {
        profile: a.profile.clone(),
        out: a.out.clone(),
        shard: None,
        workers: Some(threads),
        splits: None,
        plan_only: false,
        render: a.render.clone(),
    };
    let report = reproduce(&opts, || {
        super::generate::generate(&g, manifests)?;
        Ok(())
    })?;
    println!("{}", report.to_json());
    Ok(())
}
