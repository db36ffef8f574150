//! `evr bench houses`: house synthesis and shortest-path queries.
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile};
use evr_generator::bench::houses::houses_bench;
use serde_json::to_value as json;
use std::path::Path;

/// Arguments of `evr bench houses`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path).
    #[arg(long, default_value = "paper")]
    profile: String,
    /// Shortest-path queries (spread over the houses' target objects).
    #[arg(long, default_value_t = 400)]
    queries: usize,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let r = houses_bench(&profile, &lists, a.queries)?;
    super::print("houses", json(&r)?, &[])
}
