//! `evr bench render`: frames per second rendering a profile's houses.
use crate::commands::RenderArgs;
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile};
use evr_generator::bench::render::{RenderBenchOptions, render_bench};
use serde_json::to_value as json;
use std::path::Path;

/// Arguments of `evr bench render`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path): image size.
    #[arg(long, default_value = "paper")]
    profile: String,
    /// Houses to render (the first ones of the train list).
    #[arg(long, default_value_t = 4)]
    houses: usize,
    /// Frames per house.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Worker threads, each with its own device.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    #[command(flatten)]
    render: RenderArgs,
}

impl Args {
    /// The profile and the number of render workers the benchmark starts.
    pub fn render_workers(&self) -> (&str, usize) {
        (&self.profile, self.threads)
    }
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let o = RenderBenchOptions {
        houses: a.houses,
        frames: a.frames,
        threads: a.threads,
        renderer: a.render.options()?,
    };
    super::print("render", json(&render_bench(&profile, &lists, &o)?)?, &[])
}
