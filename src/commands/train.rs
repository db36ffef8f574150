//! `evr train`: perception stages 1 and 3 (Temporal Mask R-CNN from the shards) and stage 2
//! (the policy, REINFORCE against the live renderer). Ends with one JSON line on stdout: run
//! dir, best epoch or update, val metrics or rewards with their references, seconds.
use anyhow::{Result, bail};
use evr_core::run::RunDir;
use evr_trainer::TrainStage;
use evr_trainer::data::Paths;
use evr_trainer::device::DeviceSpec;
use evr_trainer::policy::reinforce::{self, PolicyTrainOptions};
use evr_trainer::train::{self, Stage, TrainOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Arguments of `evr train`.
#[derive(clap::Args)]
pub struct Args {
    /// 1: perception on passive or shortest paths; 2: the policy (needs --perception);
    /// 3: perception fine-tuning on active paths.
    #[arg(long, value_enum, default_value = "1")]
    pub stage: TrainStage,
    /// Which episodes: passive (frame 0 only), shortest, random or active.
    #[arg(long, value_enum, default_value = "shortest")]
    pub paths: Paths,
    /// Dataset directory (or, for stage 3, the rollout directory of the train split).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Directory with the val split (default: --data).
    #[arg(long)]
    pub val_data: Option<PathBuf>,
    /// Model config: manifests/models/<name>.json for stages 1 and 3 (default ci.json),
    /// manifests/policies/<name>.json for stage 2 (default ci.json).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Stage 2: the frozen perception (a stage-1 run directory or checkpoint).
    #[arg(long)]
    pub perception: Option<PathBuf>,
    /// Stage 2: render workers, each with its own device.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Stage 2: policy updates (default: the config's).
    #[arg(long)]
    pub updates: Option<u64>,
    #[command(flatten)]
    pub render: super::render::RenderArgs,
    /// Run directory to create.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The run directory or checkpoint to start from: the stage-1 model in stage 3, a warm
    /// start in stage 1 (e.g. SP from the PP run).
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Stage 1: torchvision-named ResNet weights (safetensors) for the backbone.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint (all other options come
    /// from its run.json).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: DeviceSpec,
    /// libtorch and decoding threads (0: libtorch's default).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Seed of initialisation and batch order (default: the dataset's profile seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Epochs (default: the config's for the stage).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Train on the first N training instances only.
    #[arg(long)]
    pub train_instances: Option<usize>,
    /// Validate on the first N val instances only.
    #[arg(long)]
    pub val_instances: Option<usize>,
    /// Write the last checkpoint every N optimiser steps (and at each epoch end; stage 2: N
    /// updates).
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: u64,
    /// Stop with a checkpoint after N optimiser steps (resume later with --resume).
    #[arg(long)]
    pub stop_after: Option<u64>,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let progress = std::io::stderr().is_terminal();
    if let Some(dir) = &a.resume {
        if reinforce::is_policy_run(dir) {
            return finish_policy(reinforce::resume(dir, progress)?);
        }
        return finish(train::resume(dir, progress)?);
    }
    let Some(data) = a.data.clone() else {
        bail!("--data DIR is required (or --resume RUN)");
    };
    let Some(out) = a.out.clone() else {
        bail!("--out RUN is required (or --resume RUN)");
    };
    let seed = match a.seed {
        Some(s) => s,
        None => train::dataset_seed(&data)?,
    };
    let Some(stage) = Stage::of(a.stage) else {
        let Some(perception) = a.perception.clone() else {
            bail!("--stage 2 needs --perception RUN (a stage-1 run directory or checkpoint)");
        };
        let opts = PolicyTrainOptions {
            perception,
            data,
            config: a
                .config
                .clone()
                .unwrap_or_else(|| manifests.join("policies").join("ci.json")),
            out,
            device: a.device,
            threads: a.threads,
            workers: a.workers,
            backend: a.render.backend.clone(),
            adapter: a.render.adapter.clone(),
            seed,
            updates: a.updates,
            train_instances: a.train_instances,
            val_instances: a.val_instances,
            checkpoint_every: a.checkpoint_every,
            stop_after: a.stop_after,
        };
        return finish_policy(reinforce::train(&opts, progress)?);
    };
    let opts = TrainOptions {
        stage,
        paths: a.paths,
        val_data: a.val_data.clone().unwrap_or_else(|| data.clone()),
        data,
        config: a
            .config
            .clone()
            .unwrap_or_else(|| manifests.join("models").join("ci.json")),
        out,
        from: a.from.clone(),
        weights: a.weights.clone(),
        device: a.device,
        threads: a.threads,
        seed,
        epochs: a.epochs,
        train_instances: a.train_instances,
        val_instances: a.val_instances,
        checkpoint_every: a.checkpoint_every,
        stop_after: a.stop_after,
    };
    finish(train::train(&opts, progress)?)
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
