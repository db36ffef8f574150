//! `evr stats`: a dataset's instances per split, category and difficulty (the appendix table),
//! hard fractions against spec §4's balance target, the visibility histogram, and Figure 3.
use anyhow::Result;
use evr_evaluator::dataset_stats;
use std::path::PathBuf;

/// Arguments of `evr stats`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (holding dataset.json).
    pub dir: PathBuf,
    /// Also write stats.md, stats.tex, stats.json and figure3.png (object occurrences) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<()> {
    let s = dataset_stats::read(&a.dir)?;
    print!("{}", dataset_stats::markdown(&s));
    let off = dataset_stats::balance_violations(&s);
    if off.is_empty() {
        println!("\nbalance: every split 40–60 % hard, every category ≥ 25 % hard");
    } else {
        println!("\nbalance target missed: {}", off.join("; "));
    }
    if let Some(out) = &a.out {
        dataset_stats::write_report(&s, out)?;
        println!(
            "wrote {}/stats.{{md,tex,json}} and figure3.png",
            out.display()
        );
    }
    println!("{}", dataset_stats::json(&s));
    Ok(())
}
