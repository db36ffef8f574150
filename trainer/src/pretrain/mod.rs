//! Stage 0: the backbone's pretraining on the views' dense labels (per-pixel classes and
//! depth of frames of training houses, `evr views`) — the project's ImageNet, which it cannot
//! download. Its trunk is the common start of the stage-1 models (PP and SP), loaded as
//! torchvision weights would be (`--weights RUN/backbone.safetensors`), with the config's
//! `freeze_at`.
//!
//! The run is a [`RunDir`] trained by the [`crate::learner`] loop like stages 1–3: SGD with
//! the config's `training.stage0`, a validation on the held-out houses' views after every
//! epoch (score: mean IoU of the classes), the best checkpoint kept, early stopping, resumable
//! from `last` to the same bytes (the batches and flips of an epoch are a function of (seed,
//! epoch)). At the end the best weights' trunk is written to `backbone.safetensors`.

pub mod data;
pub mod net;

use crate::device::DeviceSpec;
use crate::learner::{self, Schedule, Task};
use crate::model::config::{ModelConfig, StageConfig};
use crate::train::checkpoint::{self, OptimizerState, Position};
use crate::train::early_stop::EarlyStop;
use crate::train::sgd::Sgd;
use crate::{Error, Result};
use data::{ViewSet, Views};
use evr_core::run::{DenseStep, DenseVal, MetricsLine, RunDir};
use net::{Confusion, DenseMetrics, DenseNet};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, nn};

/// The file of a finished stage-0 run that stage 1 loads (torchvision names).
pub const BACKBONE_FILE: &str = "backbone.safetensors";

/// Views per validation batch (inference only; no effect on the numbers).
const VAL_BATCH: usize = 64;

/// Everything a stage-0 run is started with; stored as `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PretrainOptions {
    /// The views dataset (`evr views`).
    pub views: PathBuf,
    /// Model config JSON (its trunk, its input size and `training.stage0`).
    pub config: PathBuf,
    /// Run directory.
    pub out: PathBuf,
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: DeviceSpec,
    /// libtorch intra-op threads and decoding threads.
    pub threads: usize,
    /// Seed of the initialisation, the order and the flips.
    pub seed: u64,
    /// Epochs (default: the config's).
    pub epochs: Option<usize>,
    /// Write `last.safetensors` every this many optimiser steps (and at every epoch end).
    pub checkpoint_every: u64,
    /// Stop (with a checkpoint) after this many optimiser steps in all.
    pub stop_after: Option<u64>,
}

/// What a stage-0 run reports at its end.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PretrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Epochs trained.
    pub epochs: u64,
    /// Optimiser steps.
    pub steps: u64,
    /// Whether training ended (false after `stop_after`).
    pub finished: bool,
    /// Whether early stopping ended it.
    pub stopped_early: bool,
    /// Epoch (1-based) of the best validation.
    pub best_epoch: u64,
    /// The best validation's metrics.
    pub val: Option<DenseMetrics>,
    /// Views fitted on / validated on.
    pub fit_views: usize,
    /// Views of the held-out houses.
    pub holdout_views: usize,
    /// The exported trunk (set once finished).
    pub backbone: Option<PathBuf>,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
}

/// Starts a stage-0 run in `opts.out` (which must not hold one already).
pub fn pretrain(opts: &PretrainOptions, progress: bool) -> Result<PretrainReport> {
    let cfg = ModelConfig::load(&opts.config)?;
    stage_config(&cfg, &opts.config)?;
    // A device that cannot start leaves no run behind (a rerun would be refused).
    opts.device.device()?;
    let run = RunDir::create(&opts.out, opts, &cfg)?;
    finish(&run, fit(opts, cfg, &run, false, progress)?)
}

/// Continues the stage-0 run in `dir` from its last checkpoint.
pub fn resume(dir: &Path, progress: bool) -> Result<PretrainReport> {
    let run = RunDir::at(dir);
    let opts: PretrainOptions = run.options()?;
    let cfg = ModelConfig::load(run.config_file())?;
    finish(&run, fit(&opts, cfg, &run, true, progress)?)
}

/// Whether `dir` holds a stage-0 run (its `run.json` names a views dataset).
pub fn is_pretrain_run(dir: &Path) -> bool {
    RunDir::at(dir).options::<PretrainOptions>().is_ok()
}

fn stage_config<'a>(cfg: &'a ModelConfig, path: &Path) -> Result<&'a StageConfig> {
    cfg.training.stage0.as_ref().ok_or_else(|| Error::Config {
        path: path.to_path_buf(),
        message: "training.stage0 is missing: this config has no stage 0".into(),
    })
}

/// Exports the best trunk of a finished run and writes `report.json`.
fn finish(run: &RunDir, mut report: PretrainReport) -> Result<PretrainReport> {
    if report.finished {
        let opts: PretrainOptions = run.options()?;
        let cfg = ModelConfig::load(run.config_file())?;
        let vs = nn::VarStore::new(Device::Cpu);
        let _net = DenseNet::new(&vs, &cfg);
        checkpoint::load(&run.best(), &vs, None)?;
        let path = opts.out.join(BACKBONE_FILE);
        net::export_backbone(&vs, &path)?;
        report.backbone = Some(path);
        run.write_report(&report)?;
    }
    Ok(report)
}

/// Stage 0 as the learner's task: SGD over the fit views, a validation round per epoch.
struct Pretrain {
    net: DenseNet,
    vs: nn::VarStore,
    sgd: Sgd,
    stage: StageConfig,
    cfg: ModelConfig,
    device: Device,
    views: Views,
    seed: u64,
    plan: Option<Vec<(Vec<i64>, Vec<bool>)>>,
    per_epoch: u64,
    epochs: u64,
}

impl Task for Pretrain {
    type Val = DenseMetrics;

    fn vars(&self) -> &nn::VarStore {
        &self.vs
    }

    fn optimizer(&self) -> &dyn OptimizerState {
        &self.sgd
    }

    fn state_mut(&mut self) -> (&nn::VarStore, &mut dyn OptimizerState) {
        (&self.vs, &mut self.sgd)
    }

    fn total_steps(&self) -> u64 {
        self.epochs * self.per_epoch
    }

    fn done(&self, pos: &Position) -> bool {
        pos.epoch >= self.epochs
    }

    fn train_step(&mut self, pos: &mut Position) -> Result<(MetricsLine, String)> {
        let t0 = Instant::now();
        let (n, batch, seed, epoch) =
            (self.views.fit.len(), self.stage.batch, self.seed, pos.epoch);
        let plan = self
            .plan
            .get_or_insert_with(|| data::epoch_plan(n, batch, seed, epoch));
        let (idx, flip) = plan.get(pos.batch as usize).cloned().ok_or_else(|| {
            Error::Checkpoint(format!(
                "resumed at batch {} of epoch {epoch}, past its {} batches",
                pos.batch, self.per_epoch
            ))
        })?;
        let (frames, labels, depth) = self.views.fit.batch(&idx, &flip, self.device);
        let lr = self.stage.lr_at(pos.step, self.per_epoch);
        self.sgd.zero_grad();
        let out = self.net.forward(&frames, &labels, &depth, true)?;
        let loss = out.total.double_value(&[]);
        if !loss.is_finite() {
            return Err(Error::Diverged {
                step: Some(pos.step),
                epoch: Some(pos.epoch),
                loss,
            });
        }
        out.total.backward();
        self.sgd.step(lr);
        let acc = out
            .logits
            .argmax(1, false)
            .eq_tensor(&labels)
            .to_kind(tch::Kind::Float)
            .mean(tch::Kind::Float)
            .double_value(&[]);
        pos.step += 1;
        pos.batch += 1;
        let line = MetricsLine::DenseTrain(DenseStep {
            step: pos.step,
            epoch: pos.epoch,
            lr,
            loss,
            loss_c4: out.c4.double_value(&[]),
            loss_c5: out.c5.double_value(&[]),
            loss_depth: out.depth.double_value(&[]),
            train_pixel_acc: acc,
            step_seconds: t0.elapsed().as_secs_f64(),
        });
        Ok((line, format!("loss {loss:.3} acc {acc:.3}")))
    }

    fn round_ends(&self, pos: &Position) -> bool {
        pos.batch >= self.per_epoch
    }

    fn end_round(&mut self, pos: &mut Position) {
        pos.epoch += 1;
        pos.batch = 0;
        self.plan = None;
    }

    fn validate(&mut self) -> Result<DenseMetrics> {
        validate(&self.net, &self.views.holdout, self.device)
    }

    fn score(&self, val: &DenseMetrics) -> f64 {
        val.miou
    }

    fn val_line(&self, pos: &Position, val: &DenseMetrics, improved: bool) -> MetricsLine {
        MetricsLine::DenseVal(DenseVal {
            epoch: pos.epoch,
            step: pos.step,
            pixel_acc: val.pixel_acc,
            miou: val.miou,
            target_miou: val.target_miou,
            depth_mae_m: val.depth_mae_m,
            score: val.miou,
            best: improved,
        })
    }

    fn rescore(&mut self, best: &Path) -> Result<DenseMetrics> {
        let vs = nn::VarStore::new(self.device);
        let net = DenseNet::new(&vs, &self.cfg);
        checkpoint::load(best, &vs, None)?;
        validate(&net, &self.views.holdout, self.device)
    }
}

/// The metrics of `net` on every view of `set` (running statistics, no gradients).
fn validate(net: &DenseNet, set: &ViewSet, device: Device) -> Result<DenseMetrics> {
    let _g = tch::no_grad_guard();
    let mut conf = Confusion::default();
    let all: Vec<i64> = (0..set.len() as i64).collect();
    for idx in all.chunks(VAL_BATCH) {
        let (f, l, d) = set.batch(idx, &vec![false; idx.len()], device);
        let out = net.forward(&f, &l, &d, false)?;
        conf.add(&out, &l, &d)?;
    }
    Ok(conf.metrics())
}

/// Builds the task (net, optimiser, views) and fits it.
fn fit(
    opts: &PretrainOptions,
    cfg: ModelConfig,
    run: &RunDir,
    resume: bool,
    progress: bool,
) -> Result<PretrainReport> {
    let started = Instant::now();
    let device = opts.device.device()?;
    if opts.threads > 0 {
        tch::set_num_threads(opts.threads as i32);
    }
    let stage = stage_config(&cfg, &opts.config)?.clone();
    let epochs = opts.epochs.unwrap_or(stage.epochs) as u64;
    let views = data::load(&opts.views, &cfg.input, opts.threads)?;
    let vs = nn::VarStore::new(device);
    let net = crate::init::with_generator(Some(opts.seed), || DenseNet::new(&vs, &cfg));
    let sgd = Sgd::new(&vs, &stage);
    let per_epoch = (views.fit.len() / stage.batch.max(1)) as u64;
    if per_epoch == 0 {
        return Err(Error::Data {
            path: opts.views.clone(),
            message: format!(
                "{} fit views, fewer than one batch of {}",
                views.fit.len(),
                stage.batch
            ),
        });
    }
    let schedule = Schedule {
        checkpoint_every: opts.checkpoint_every,
        stop_after: opts.stop_after,
        early: EarlyStop {
            patience: stage.patience,
            min_epochs: stage.min_epochs,
        },
        validate_first: false,
        progress,
    };
    let mut task = Pretrain {
        net,
        vs,
        sgd,
        stage,
        cfg,
        device,
        views,
        seed: opts.seed,
        plan: None,
        per_epoch,
        epochs,
    };
    let fitted = learner::fit(&mut task, run, resume, &schedule)?;
    Ok(PretrainReport {
        run_dir: opts.out.clone(),
        epochs: fitted.pos.epoch,
        steps: fitted.pos.step,
        finished: fitted.finished,
        stopped_early: fitted.stopped_early,
        best_epoch: fitted.pos.best_epoch,
        val: fitted.best,
        fit_views: task.views.fit.len(),
        holdout_views: task.views.holdout.len(),
        backbone: None,
        seconds: started.elapsed().as_secs_f64(),
    })
}
