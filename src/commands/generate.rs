//! `evr generate`: regenerate a profile's dataset into sharded Parquet (resumable, splittable).
use super::render::RenderArgs;
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::progress::Progress;
use evr_generator::dataset::{self, GenerateOptions, GenerateReport, ShardSpec};
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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
    #[arg(long)]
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

/// indicatif bars for the library's progress reports.
pub struct Bars(pub Mutex<Option<ProgressBar>>);

impl Progress for Bars {
    fn start(&self, what: &str, total: u64) {
        if let Ok(mut b) = self.0.lock() {
            *b = Some(super::houses::bar(total, what));
        }
    }
    fn inc(&self, n: u64) {
        if let Ok(b) = self.0.lock() {
            if let Some(b) = b.as_ref() {
                b.inc(n);
            }
        }
    }
    fn finish(&self) {
        if let Ok(mut b) = self.0.lock() {
            if let Some(b) = b.take() {
                b.finish();
            }
        }
    }
}

/// Runs the generation and returns its report.
pub fn generate(a: &Args, manifests: &Path) -> Result<GenerateReport> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let shard = a
        .shard
        .as_deref()
        .map(ShardSpec::parse)
        .transpose()?
        .unwrap_or(ShardSpec::ALL);
    let splits = match &a.splits {
        None => Split::ALL.to_vec(),
        Some(s) => s
            .split(',')
            .map(|x| {
                Split::from_name(x.trim())
                    .ok_or_else(|| anyhow::anyhow!("--splits: unknown split `{x}`"))
            })
            .collect::<Result<_>>()?,
    };
    let opts = GenerateOptions {
        out: a.out.clone(),
        shard,
        workers: a.workers.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        }),
        renderer: a.render.options()?,
        splits,
        plan_only: a.plan_only,
    };
    let t = std::time::Instant::now();
    let report = dataset::generate(&profile, &lists, &opts, &Bars(Mutex::new(None)))?;
    tracing::info!(
        "{}: {} instances, {} episodes and {} frames written, {} groups kept, {:.1} MB, {:.1} s",
        a.out.display(),
        report.instances.values().sum::<u64>(),
        report.episodes_written,
        report.frames_rendered,
        report.groups_kept,
        report.bytes as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );
    Ok(report)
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
