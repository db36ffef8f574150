//! `evr merge`: join the manifests of `--shard K/N` runs into one dataset.json.
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `evr merge`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder holding every part's files and dataset.part-K-of-N.json (copy them together first).
    pub dir: PathBuf,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let m = evr_generator::dataset::merge(&a.dir)?;
    evr_evaluator::card::write(&a.dir)?;
    println!(
        "merged {} files into {}",
        m.files.len(),
        a.dir.join("dataset.json").display()
    );
    Ok(())
}
