//! `evr views`: render stage 0's data — frames of the profile's training houses with the class
//! and depth of every pixel — into a views dataset of its own.
use super::render::RenderArgs;
use crate::progress::Bars;
use anyhow::Result;
use evr_core::dense::ViewsConfig;
use evr_core::profile::{HouseLists, Profile};
use evr_generator::dataset::all_cores;
use evr_generator::views::{self, ViewsOptions, ViewsReport};
use std::path::{Path, PathBuf};

/// Arguments of `evr views`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path): its camera, seed and training houses.
    #[arg(long)]
    pub profile: String,
    /// Views config (default: manifests/views/<profile>.json).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder (created; a finished views dataset of the same inputs is kept).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads, each with its own render device (default: all cores).
    #[arg(long, value_parser = super::workers)]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub render: RenderArgs,
}

impl Args {
    /// The profile and the number of render workers this run starts.
    pub fn render_workers(&self) -> (&str, usize) {
        (&self.profile, self.workers.unwrap_or_else(all_cores))
    }
}

/// Renders (or keeps) the views dataset and returns its report.
pub fn render_views(a: &Args, manifests: &Path) -> Result<ViewsReport> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let path = a
        .config
        .clone()
        .unwrap_or_else(|| ViewsConfig::path(manifests, &profile.name));
    let cfg = ViewsConfig::load(&path)?;
    let opts = ViewsOptions {
        out: a.out.clone(),
        workers: a.workers.unwrap_or_else(all_cores),
        renderer: a.render.options()?,
    };
    let r = views::generate_views(&profile, &lists, &cfg, &opts, &Bars::default())?;
    tracing::info!(
        "{}: {} views of {} houses, {:.1} MB, {:.1} s{}",
        a.out.display(),
        r.views,
        r.houses,
        r.bytes as f64 / 1e6,
        r.seconds,
        if r.kept { " (kept)" } else { "" }
    );
    Ok(r)
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let r = render_views(&a, manifests)?;
    evr_evaluator::card::write(&a.out)?;
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}
