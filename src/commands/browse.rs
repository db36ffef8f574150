//! `evr browse`: a static site for a dataset (and optionally a reproduce run) that opens from
//! `file://` (`docs/browse.md`); ends with one JSON line saying what was written.
use super::generate::Bars;
use anyhow::{Result, anyhow};
use evr_core::profile::Split;
use evr_evaluator::browse::{BrowseOptions, write_site};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Arguments of `evr browse`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (holding dataset.json).
    pub dir: PathBuf,
    /// Run folder holding rows.json (e.g. `evr reproduce --out`): adds each Table 1 row's
    /// predictions to the instance pages and a page of the run's tables and figures.
    #[arg(long, value_name = "RUN")]
    pub run: Option<PathBuf>,
    /// Write the site here (open SITE/index.html).
    #[arg(long, value_name = "SITE")]
    pub out: PathBuf,
    /// Only these splits (comma-separated: train,val,test).
    #[arg(long, value_name = "SPLITS")]
    pub split: Option<String>,
    /// Only the first N instances of each split (instance-table order).
    #[arg(long, value_name = "N")]
    pub instances: Option<usize>,
    /// Only these instances (comma-separated ids, e.g. test/house-0450/sofa/00).
    #[arg(long, value_name = "ID,ID")]
    pub ids: Option<String>,
}

/// Runs the subcommand.
pub fn run(a: Args, _manifests: &Path) -> Result<()> {
    let splits = a
        .split
        .as_deref()
        .map(|s| {
            s.split(',')
                .map(|x| {
                    Split::from_name(x.trim())
                        .ok_or_else(|| anyhow!("--split: unknown split `{x}`"))
                })
                .collect::<Result<Vec<_>>>()
        })
        .transpose()?;
    let ids = a.ids.as_deref().map(|s| {
        s.split(',')
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect()
    });
    let t = std::time::Instant::now();
    let report = write_site(
        &BrowseOptions {
            data: a.dir,
            run: a.run,
            out: a.out,
            splits,
            instances: a.instances,
            ids,
        },
        &Bars(Mutex::new(None)),
    )?;
    let mut line = serde_json::to_value(&report)?;
    line["seconds"] = serde_json::json!((t.elapsed().as_secs_f64() * 100.0).round() / 100.0);
    println!("{line}");
    Ok(())
}
