//! `evr reproduce`: the whole pipeline on a profile, as far as it is built — generate the
//! dataset, verify it, write its statistics. (Training and evaluation join as they land.)
use super::render::RenderArgs;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Arguments of `evr reproduce`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path).
    #[arg(long, default_value = "quick")]
    profile: String,
    /// Output folder (data/<profile> by convention); an interrupted run is resumed.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    workers: Option<usize>,
    #[command(flatten)]
    render: RenderArgs,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let t = std::time::Instant::now();
    tracing::info!(
        "[1/3] generating the {} dataset into {}",
        a.profile,
        a.out.display()
    );
    let g = super::generate::Args {
        profile: a.profile.clone(),
        out: a.out.clone(),
        shard: None,
        workers: a.workers,
        splits: None,
        plan_only: false,
        render: a.render.clone(),
    };
    let report = super::generate::generate(&g, manifests)?;
    tracing::info!("[2/3] verifying");
    let s = evr_generator::shards::verify::verify_dataset(&a.out)?;
    tracing::info!(
        "verified {} files, {} instances, {} episodes, {} frames",
        s.files,
        s.instances,
        s.episodes,
        s.frames
    );
    tracing::info!("[3/3] statistics");
    let c = evr_evaluator::dataset_stats::read(&a.out)?;
    evr_evaluator::dataset_stats::write_report(&c, &a.out.join("stats"))?;
    print!("{}", evr_evaluator::dataset_stats::markdown(&c));
    println!(
        "{}",
        serde_json::json!({"profile": a.profile, "out": a.out, "instances": s.instances, "episodes": s.episodes,
            "frames": s.frames, "bytes": report.bytes, "seconds": t.elapsed().as_secs_f64()})
    );
    Ok(())
}
