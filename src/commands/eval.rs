//! `evr eval`: Table 1, its intervals and the per-category table from saved predictions, named
//! per row by `DIR/rows.json` (`docs/evaluation.md`); writes `DIR/results/` and ends with one
//! JSON line naming the outputs.
use anyhow::Result;
use evr_evaluator::{EvalOptions, evaluate_run};
use std::path::PathBuf;

/// Arguments of `evr eval`.
#[derive(clap::Args)]
#[command(
    about = "Table 1 and its intervals from saved predictions (DIR/rows.json → DIR/results/)"
)]
pub struct Args {
    /// Run directory holding rows.json (docs/evaluation.md); outputs go to DIR/results/.
    #[arg(long, value_name = "DIR")]
    pub run: PathBuf,
    /// Step t to tabulate (default: the episodes' last step T).
    #[arg(long, value_name = "N")]
    pub step: Option<u32>,
    /// Dataset directory, replacing rows.json's `data`.
    #[arg(long, value_name = "DATASET")]
    pub data: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let report = evaluate_run(&EvalOptions {
        run: a.run,
        step: a.step,
        data: a.data,
    })?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
