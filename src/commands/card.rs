//! `evr card`: (re)write a dataset's README.md card (Hugging Face form) from its manifest and
//! instance tables — for datasets generated before cards existed, or after editing by hand.
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `evr card`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (holding dataset.json).
    pub dir: PathBuf,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let path = evr_evaluator::card::write(&a.dir)?;
    println!("wrote {}", path.display());
    Ok(())
}
