//! `evr verify`: checksums, schema version, row counts and every row's invariants.
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `evr verify`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (holding dataset.json).
    pub dir: PathBuf,
}

/// Runs the subcommand; the first failure names its file and row.
pub fn run(a: Args) -> Result<()> {
    let s = evr_core::shards::verify::verify_dataset(&a.dir)?;
    println!(
        "ok: {} files, {} instances, {} episodes, {} frames, {} views",
        s.files, s.instances, s.episodes, s.frames, s.views
    );
    Ok(())
}
