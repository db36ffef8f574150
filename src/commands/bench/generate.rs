//! `evr bench generate`: end-to-end generation of a few houses, projected to the profile.
use crate::commands::RenderArgs;
use crate::progress::Bars;
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile};
use evr_generator::bench::generate::{GenerateBenchOptions, generate_bench};
use serde_json::to_value as json;
use std::path::{Path, PathBuf};

/// Arguments of `evr bench generate`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path).
    #[arg(long, default_value = "paper")]
    profile: String,
    /// Houses to generate in all, shared among train, val and test in proportion to their
    /// house counts (at least one each).
    #[arg(long, default_value_t = 20)]
    houses: usize,
    /// Scratch output folder (emptied first).
    #[arg(long, default_value = "/tmp/evr-bench-generate")]
    out: PathBuf,
    /// Worker threads.
    #[arg(long, value_parser = crate::commands::workers)]
    workers: Option<usize>,
    #[command(flatten)]
    render: RenderArgs,
}

impl Args {
    /// The profile and the number of render workers the benchmark starts.
    pub fn render_workers(&self) -> (&str, usize) {
        let cores = evr_generator::dataset::all_cores();
        (&self.profile, self.workers.unwrap_or(cores))
    }
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let full = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let o = GenerateBenchOptions {
        houses: a.houses,
        out: a.out,
        workers: a.workers,
        renderer: a.render.options()?,
    };
    let r = generate_bench(&full, &lists, &o, &Bars::default())?;
    super::print("generate", json(&r)?, &[])
}
