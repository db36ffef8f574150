//! `evr generate`: regenerate a profile's dataset into sharded Parquet (resumable, splittable).
use super::render::RenderArgs;
pub use crate::progress::Bars;
use anyhow::{Result, anyhow};
use evr_core::profile::{HouseLists, Profile, Split};
use evr_generator::dataset::{self, GenerateOptions, GenerateReport, ShardSpec, all_cores};
use std::path::{Path, PathBuf};

/// Arguments of `evr generate`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path).
    #[arg(long)]
    pub profile: String,
    /// Output folder (created; an interrupted run in it is resumed).
    #[arg(long)]
    pub out: PathBuf,
    /// Generate only part K of N (disjoint house groups; join the parts with `evr merge`).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Worker threads, each with its own render device (default: all cores).
    #[arg(long, value_parser = super::workers)]
    pub workers: Option<usize>,
    /// Only these splits (comma-separated: train,val,test).
    #[arg(long)]
    pub splits: Option<String>,
    /// Only sample the spawn plans (cached in OUT/plan) and check every quota can be met
    /// exactly; render nothing.
    #[arg(long)]
    pub plan_only: bool,
    #[command(flatten)]
    pub render: RenderArgs,
}

impl Args {
    /// The profile and the number of render workers this run starts.
    pub fn render_workers(&self) -> (&str, usize) {
        (&self.profile, self.workers.unwrap_or_else(all_cores))
    }
}

/// Runs the generation and returns its report.
pub fn generate(a: &Args, manifests: &Path) -> Result<GenerateReport> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let shard = a.shard.as_deref().map(ShardSpec::parse).transpose()?;
    let splits = match &a.splits {
        None => Split::ALL.to_vec(),
        Some(s) => s
            .split(',')
            .map(|x| {
                Split::from_name(x.trim()).ok_or_else(|| anyhow!("--splits: unknown split `{x}`"))
            })
            .collect::<Result<_>>()?,
    };
    let opts = GenerateOptions {
        out: a.out.clone(),
        shard: shard.unwrap_or(ShardSpec::ALL),
        workers: a.workers.unwrap_or_else(all_cores),
        renderer: a.render.options()?,
        splits,
        plan_only: a.plan_only,
    };
    let t = std::time::Instant::now();
    let r = dataset::generate(&profile, &lists, &opts, &Bars::default())?;
    tracing::info!("{}", r.summary(&a.out, t.elapsed().as_secs_f64()));
    Ok(r)
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let r = generate(&a, manifests)?;
    // A shard's part has no dataset.json yet: `evr merge` writes the card.
    if a.shard.is_none() && !a.plan_only {
        evr_evaluator::card::write(&a.out)?;
    }
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}
