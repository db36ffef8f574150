//! `evr bench flops`: `evr reproduce`'s perception work from the layer shapes, projected to a
//! sustained GPU throughput.
use anyhow::Result;
use evr_core::profile::Profile;
use evr_trainer::bench::flops::project;
use evr_trainer::model::config::ModelConfig;
use evr_trainer::policy::config::PolicyConfig;
use std::path::{Path, PathBuf};

/// Arguments of `evr bench flops`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path): split sizes, T, random paths.
    #[arg(long, default_value = "paper")]
    profile: String,
    /// Model config (default manifests/models/<profile>.json).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Policy config (default manifests/policies/<profile>.json).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// Sustained throughput to project at, 10¹² FLOP/s (an assumption: e.g. bf16 on one
    /// A100/H100 class GPU at a third of its dense peak or less).
    #[arg(long, default_value_t = 100.0)]
    tflops: f64,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let default = |dir: &str| manifests.join(dir).join(format!("{}.json", profile.name));
    let model = ModelConfig::load(a.config.unwrap_or_else(|| default("models")))?;
    let policy = PolicyConfig::load(a.policy.unwrap_or_else(|| default("policies")))?;
    let views_file = evr_core::dense::ViewsConfig::path(manifests, &profile.name);
    let views = views_file
        .is_file()
        .then(|| evr_core::dense::ViewsConfig::load(&views_file))
        .transpose()?;
    let p = project(&model, &policy, &profile, views.as_ref(), a.tflops);
    for s in &p.steps {
        tracing::info!("{:<30} {:>10.1} PFLOP {:>8.2} h", s.step, s.pflop, s.hours);
    }
    super::print("flops", serde_json::to_value(&p)?, &[])
}
