//! `evr train`: perception stages 1 and 3 (Temporal Mask R-CNN from the shards) and stage 2
//! (the policy, REINFORCE against the live renderer). Ends with one JSON line on stdout: run
//! dir, best epoch or update, val metrics or rewards with their references, seconds.
use anyhow::Result;
use evr_core::run::RunDir;
use evr_trainer::policy::reinforce;
use evr_trainer::pretrain;
use evr_trainer::train;
use std::io::IsTerminal;
use std::path::Path;

mod args;
mod options;
mod run_args;
pub use args::Args;
use options::Options;

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let progress = std::io::stderr().is_terminal();
    if let Some(dir) = &a.resume {
        if pretrain::is_pretrain_run(dir) {
            return finish_pretrain(pretrain::resume(dir, progress)?);
        }
        if reinforce::is_policy_run(dir) {
            return finish_policy(reinforce::resume(dir, progress)?);
        }
        return finish(train::resume(dir, progress)?);
    }
    match a.options(manifests)? {
        Options::Perception(o) => finish(train::train(&o, progress)?),
        Options::Policy(o) => finish_policy(reinforce::train(&o, progress)?),
        Options::Pretrain(o) => finish_pretrain(pretrain::pretrain(&o, progress)?),
    }
}

fn finish(report: train::TrainReport) -> Result<()> {
    let run = RunDir::at(&report.run_dir);
    evr_evaluator::figures::training_curves(&run.metrics_file(), &run.curves_file())?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}

fn finish_policy(report: reinforce::PolicyTrainReport) -> Result<()> {
    let run = RunDir::at(&report.run_dir);
    evr_evaluator::figures::policy_curves(&run.metrics_file(), &run.curves_file())?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}

fn finish_pretrain(report: pretrain::PretrainReport) -> Result<()> {
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
