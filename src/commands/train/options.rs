//! `evr train`'s flags as the trainer's options: stage 1 and 3 runs or a stage-2 run.
use super::Args;
use anyhow::{Result, bail};
use evr_trainer::TrainStage;
use evr_trainer::policy::reinforce::PolicyTrainOptions;
use evr_trainer::pretrain::PretrainOptions;
use evr_trainer::train::{self, Stage, TrainOptions};
use std::path::Path;

/// The options of the run to start.
pub enum Options {
    /// Stage 1 or 3.
    Perception(TrainOptions),
    /// Stage 2.
    Policy(PolicyTrainOptions),
    /// Stage 0.
    Pretrain(PretrainOptions),
}

impl Args {
    /// The options the flags describe; configs default to `manifests/{models,policies}/ci.json`
    /// and the seed to the dataset's.
    pub fn options(&self, manifests: &Path) -> Result<Options> {
        let Some(data) = self.data.clone() else {
            bail!("--data DIR is required (or --resume RUN)");
        };
        let Some(out) = self.out.clone() else {
            bail!("--out RUN is required (or --resume RUN)");
        };
        let seed = match self.run.seed {
            Some(s) => s,
            None => train::dataset_seed(&data)?,
        };
        let config = |dir: &str| {
            self.config
                .clone()
                .unwrap_or_else(|| manifests.join(dir).join("ci.json"))
        };
        if self.stage == TrainStage::Zero {
            return Ok(Options::Pretrain(PretrainOptions {
                views: data,
                config: config("models"),
                out,
                device: self.run.device,
                threads: self.run.threads,
                seed,
                epochs: self.run.epochs,
                checkpoint_every: self.run.checkpoint_every,
                stop_after: self.run.stop_after,
            }));
        }
        let Some(stage) = Stage::of(self.stage) else {
            let Some(perception) = self.perception.clone() else {
                bail!("--stage 2 needs --perception RUN (a stage-1 run directory or checkpoint)");
            };
            let opts = PolicyTrainOptions {
                perception,
                data,
                config: config("policies"),
                out,
                device: self.run.device,
                precision: self.run.precision,
                threads: self.run.threads,
                workers: self.workers,
                backend: self.render.backend,
                adapter: self.render.adapter.clone(),
                seed,
                updates: self.updates,
                train_instances: self.run.train_instances,
                val_instances: self.run.val_instances,
                checkpoint_every: self.run.checkpoint_every,
                stop_after: self.run.stop_after,
            };
            return Ok(Options::Policy(opts));
        };
        let opts = TrainOptions {
            stage,
            paths: self.paths,
            val_data: self.val_data.clone().unwrap_or_else(|| data.clone()),
            data,
            config: config("models"),
            out,
            from: self.from.clone(),
            weights: self.weights.clone(),
            device: self.run.device,
            precision: self.run.precision,
            threads: self.run.threads,
            seed,
            epochs: self.run.epochs,
            train_instances: self.run.train_instances,
            val_instances: self.run.val_instances,
            checkpoint_every: self.run.checkpoint_every,
            stop_after: self.run.stop_after,
            no_c4_cache: self.no_c4_cache,
        };
        Ok(Options::Perception(opts))
    }
}
