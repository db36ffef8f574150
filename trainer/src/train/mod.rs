//! Perception training, stages 1 and 3 (spec §7, paper §4.2): SGD over the shards, validation
//! after every epoch, the best and the last checkpoint kept, metrics as JSONL.
//!
//! The run directory is `evr_core::run::RunDir`'s; the loop is the [`crate::learner`]'s, with
//! [`Perception`] as its task (a round is an epoch). A resumed run continues from `last` to the
//! same weights an uninterrupted run reaches (on CPU with the same thread count): the order of
//! the batches is a function of (seed, epoch), the momentum buffers are in the checkpoint, and
//! nothing else is random.

pub mod c4_cache;
pub mod checkpoint;
pub mod early_stop;
pub mod rmsprop;
pub mod sgd;
pub mod step;
pub mod validate;

use crate::data::{Batches, EpisodeIndex, Loader, LoaderConfig, Paths, View};
use crate::device::DeviceSpec;
use crate::learner::{self, Schedule, Task};
use crate::model::TemporalMaskRcnn;
use crate::model::config::{ModelConfig, StageConfig};
use crate::precision::Precision;
use crate::{Error, Result};
use checkpoint::{OptimizerState, Position};
use evr_core::profile::Split;
use evr_core::run::{MetricsLine, PerceptionStep, PerceptionVal, RunDir};
use evr_core::shards::Manifest;
use serde::{Deserialize, Serialize};
use sgd::Sgd;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, nn};
use validate::ValMetrics;

/// Which perception stage a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    /// Stage 1: from scratch (or a backbone file) on passive or shortest paths.
    One,
    /// Stage 3: fine-tuning a stage-1 model on the policy's active paths.
    Three,
}

impl Stage {
    /// The perception stage `--stage` names (None for stage 0, the backbone's, and stage 2, the
    /// policy's).
    pub fn of(stage: crate::TrainStage) -> Option<Stage> {
        match stage {
            crate::TrainStage::One => Some(Stage::One),
            crate::TrainStage::Zero | crate::TrainStage::Two => None,
            crate::TrainStage::Three => Some(Stage::Three),
        }
    }

    /// The SGD settings of this stage in `cfg`.
    pub fn settings(self, cfg: &ModelConfig) -> &StageConfig {
        match self {
            Stage::One => &cfg.training.stage1,
            Stage::Three => &cfg.training.stage3,
        }
    }
}

/// Everything a run is started with; stored as `run.json` in the run directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainOptions {
    /// Stage 1 or 3.
    pub stage: Stage,
    /// Which episodes to train on (`passive`, `shortest`, `random`, `active`).
    pub paths: Paths,
    /// Dataset (or rollout) directory with the training split.
    pub data: PathBuf,
    /// Directory with the validation split (the dataset, or a rollout directory of val).
    pub val_data: PathBuf,
    /// Model config JSON.
    pub config: PathBuf,
    /// Run directory.
    pub out: PathBuf,
    /// The checkpoint the run starts from (a file, or a run directory: its best checkpoint):
    /// required in stage 3 (the stage-1 model), a warm start in stage 1 (SP from PP).
    pub from: Option<PathBuf>,
    /// Stage 1: a torchvision-named ResNet safetensors file for the backbone.
    pub weights: Option<PathBuf>,
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: DeviceSpec,
    /// Forward passes of the perception in fp32 or bf16 autocast (`--precision`).
    #[serde(default)]
    pub precision: Precision,
    /// libtorch intra-op threads and frame-decoding threads.
    pub threads: usize,
    /// Seed of the initialisation and the batch order.
    pub seed: u64,
    /// Epochs (default: the config's).
    pub epochs: Option<usize>,
    /// Train on the first N training instances only.
    pub train_instances: Option<usize>,
    /// Validate on the first N validation instances only.
    pub val_instances: Option<usize>,
    /// Write `last.safetensors` every this many optimiser steps (and at every epoch end).
    pub checkpoint_every: u64,
    /// Stop (with a checkpoint) after this many optimiser steps in all: a planned interruption.
    pub stop_after: Option<u64>,
    /// Run a frozen trunk on every epoch's frames instead of keeping its C4 maps
    /// ([`c4_cache`]; for measuring what the cache saves).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub no_c4_cache: bool,
}

/// What a run reports at its end (the JSON line of `evr train`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Stage 1 or 3.
    pub stage: Stage,
    /// Training paths.
    pub paths: Paths,
    /// Epochs trained.
    pub epochs: u64,
    /// Optimiser steps in all.
    pub steps: u64,
    /// Whether training ended: all epochs ran or early stopping ended it (false after
    /// `stop_after`).
    pub finished: bool,
    /// Whether early stopping ended training before the config's maximum epochs.
    pub stopped_early: bool,
    /// Epoch (1-based) of the best validation score; 0 if none yet.
    pub best_epoch: u64,
    /// Validation metrics of the best checkpoint (last step).
    pub val: Option<ValMetrics>,
    /// The copy baselines on the same validation episodes.
    pub baseline: ValMetrics,
    /// Training / validation episodes.
    pub train_episodes: usize,
    /// Validation episodes.
    pub val_episodes: usize,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
}

/// Starts a run in `opts.out` (which must not hold one already).
pub fn train(opts: &TrainOptions, progress: bool) -> Result<TrainReport> {
    let cfg = ModelConfig::load(&opts.config)?;
    // A device that cannot start, or data the fusion cannot use, leaves no run behind (a
    // rerun would be refused).
    opts.device.device()?;
    check_camera(&cfg, &opts.data)?;
    let run = RunDir::create(&opts.out, opts, &cfg)?;
    let report = fit(opts, cfg, &run, false, progress)?;
    if report.finished {
        run.write_report(&report)?;
    }
    Ok(report)
}

/// Checks that the dataset in `data` was rendered with the camera `cfg`'s fusion assumes.
fn check_camera(cfg: &ModelConfig, data: &Path) -> Result<()> {
    let camera = evr_core::shards::Manifest::load_dir(data)?.profile.camera;
    cfg.check_camera(&camera).map_err(|e| match e {
        Error::InvalidConfig { config, message } => Error::InvalidConfig {
            config,
            message: format!("{message} ({})", data.display()),
        },
        e => e,
    })
}

/// Continues the run in `dir` from its last checkpoint (or starts it if it has none yet).
pub fn resume(dir: &Path, progress: bool) -> Result<TrainReport> {
    let run = RunDir::at(dir);
    let opts: TrainOptions = run.options()?;
    let cfg = ModelConfig::load(run.config_file())?;
    let report = fit(&opts, cfg, &run, true, progress)?;
    if report.finished {
        run.write_report(&report)?;
    }
    Ok(report)
}

/// The seed of a dataset directory's profile (the default seed of a run).
pub fn dataset_seed(dir: &Path) -> Result<u64> {
    Ok(Manifest::load_dir(dir)?.seed)
}

/// The training (shuffled, full batches) or validation (file order) loader of a run.
fn loader_for(
    opts: &TrainOptions,
    split: Split,
    paths: Paths,
    cfg: &ModelConfig,
    batch: usize,
) -> Result<Loader> {
    let train = split == Split::Train;
    let (dir, instances) = if train {
        (&opts.data, opts.train_instances)
    } else {
        (&opts.val_data, opts.val_instances)
    };
    let mut index = EpisodeIndex::open(dir, split, View::of(paths))?;
    cfg.check_camera(&index.camera)?;
    if let Some(n) = instances {
        index.truncate_instances(n);
    }
    let lc = if train {
        LoaderConfig::training(cfg, batch, opts.threads, opts.seed)
    } else {
        LoaderConfig::evaluation(cfg, batch, opts.threads)
    };
    Loader::new(index, lc)
}

/// The most frequent training class (the copy baseline's answer).
fn majority_class(loader: &Loader) -> usize {
    let idx = loader.index();
    let of_episodes = idx
        .episodes
        .iter()
        .map(|e| idx.instances[e.instance].category);
    evr_core::categories::Category::most_frequent(of_episodes).map_or(0, |c| c.index())
}

/// Stages 1 and 3 as the learner's task: SGD over the training loader, a validation round per
/// epoch.
struct Perception {
    model: TemporalMaskRcnn,
    vs: nn::VarStore,
    sgd: Sgd,
    stage: StageConfig,
    cfg: ModelConfig,
    device: Device,
    train: Loader,
    val: Loader,
    /// The batches of the epoch being trained (started at the first step of the epoch, or of
    /// the resumed run).
    batches: Option<Batches>,
    per_epoch: u64,
    epochs: u64,
    baseline: ValMetrics,
    /// The frozen trunk's maps of the training episodes (None: the trunk trains, or the
    /// run's options turned the cache off).
    cache: Option<c4_cache::C4Cache>,
}

impl Task for Perception {
    type Val = ValMetrics;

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
        let (epoch, start) = (pos.epoch, pos.batch);
        let batches = self
            .batches
            .get_or_insert_with(|| self.train.epoch(epoch, start as usize));
        let batch = batches.next().ok_or_else(|| {
            Error::Checkpoint(format!(
                "resumed at batch {start} of epoch {epoch}, past its {} batches (a checkpoint \
                 of an older evr, written before that epoch's validation)",
                self.per_epoch
            ))
        })??;
        let t0 = Instant::now();
        let lr = self.stage.lr_at(pos.step, self.per_epoch);
        let (input, device) = (self.cfg.input, self.device);
        let micro = self.stage.micro_batch.unwrap_or(self.stage.batch);
        self.sgd.zero_grad();
        let frames = |start: usize, n: usize| batch.input_frames_of(start, n, &input, device);
        let l = match &mut self.cache {
            None => step::accumulate(
                &self.model,
                step::StepInput::Frames(&frames),
                &batch.motion,
                &batch.b0,
                &batch.targets,
                micro,
            ),
            Some(cache) => {
                // The maps of the whole batch first (the model is only read), then the steps.
                let c4 = cache.rows(&self.model, &batch, &input, device, 0, batch.len())?;
                let rows = |start: usize, n: usize| Ok(c4.narrow(0, start as i64, n as i64));
                step::accumulate(
                    &self.model,
                    step::StepInput::C4(&rows),
                    &batch.motion,
                    &batch.b0,
                    &batch.targets,
                    micro,
                )
            }
        }
        .map_err(|e| match e {
            Error::Diverged { loss, .. } => Error::Diverged {
                step: Some(pos.step),
                epoch: Some(pos.epoch),
                loss,
            },
            e => e,
        })?;
        self.sgd.step(lr);
        pos.step += 1;
        pos.batch += 1;
        let line = MetricsLine::Train(PerceptionStep {
            step: pos.step,
            epoch: pos.epoch,
            lr,
            loss: l.total,
            loss_class: l.class,
            loss_box: l.box_reg,
            loss_mask: l.mask,
            loss_depth: l.depth,
            train_acc: l.acc,
            step_seconds: t0.elapsed().as_secs_f64(),
        });
        Ok((line, format!("loss {:.3}", l.total)))
    }

    fn round_ends(&self, pos: &Position) -> bool {
        pos.batch >= self.per_epoch
    }

    fn end_round(&mut self, pos: &mut Position) {
        pos.epoch += 1;
        pos.batch = 0;
        self.batches = None;
    }

    fn validate(&mut self) -> Result<ValMetrics> {
        validate::validate(&self.model, &self.val, self.device)
    }

    fn score(&self, val: &ValMetrics) -> f64 {
        val.score()
    }

    fn val_line(&self, pos: &Position, val: &ValMetrics, improved: bool) -> MetricsLine {
        let b = &self.baseline;
        MetricsLine::Val(PerceptionVal {
            epoch: pos.epoch,
            step: pos.step,
            class_acc: val.class_acc,
            box_iou: val.box_iou,
            mask_iou: val.mask_iou,
            score: val.score(),
            best: improved,
            baseline_class_acc: b.class_acc,
            baseline_box_iou: b.box_iou,
            baseline_mask_iou: b.mask_iou,
        })
    }

    fn rescore(&mut self, best: &Path) -> Result<ValMetrics> {
        let vs = nn::VarStore::new(self.device);
        let mut m = TemporalMaskRcnn::new(&vs, &self.cfg)?;
        m.set_precision(self.model.precision());
        checkpoint::load(best, &vs, None)?;
        validate::validate(&m, &self.val, self.device)
    }
}

/// Builds the task of a run (model, its starting weights, the optimiser, the loaders) and fits
/// it.
fn fit(
    opts: &TrainOptions,
    cfg: ModelConfig,
    run: &RunDir,
    resume: bool,
    progress: bool,
) -> Result<TrainReport> {
    let started = Instant::now();
    let device = opts.device.device()?;
    let paths = opts.paths;
    if opts.threads > 0 {
        tch::set_num_threads(opts.threads as i32);
    }
    let stage = opts.stage.settings(&cfg).clone();
    let epochs = opts.epochs.unwrap_or(stage.epochs) as u64;

    let vs = nn::VarStore::new(device);
    let mut model =
        crate::init::with_generator(Some(opts.seed), || TemporalMaskRcnn::new(&vs, &cfg))?;
    model.set_precision(opts.precision);
    match (opts.stage, &opts.from, &opts.weights) {
        (_, Some(_), Some(_)) => {
            return Err(Error::Options {
                option: "--from with --weights".into(),
                message: "a run starts from one of them, not both".into(),
            });
        }
        // Stage 3 fine-tunes a stage-1 model; stage 1 may warm-start from one (SP from PP).
        (_, Some(from), None) => {
            checkpoint::load(&RunDir::checkpoint_named(from), &vs, None)?;
        }
        (Stage::Three, None, _) => {
            return Err(Error::Options {
                option: "--stage 3".into(),
                message: "needs --from CKPT (a stage-1 run)".into(),
            });
        }
        (Stage::One, None, Some(w)) => {
            model.load_backbone(&vs, w)?;
        }
        (Stage::One, None, None) => {}
    }
    model.freeze(&vs);
    let model_trunk_frozen = model.trunk_frozen();
    let sgd = Sgd::new(&vs, &stage);

    let train = loader_for(opts, Split::Train, paths, &cfg, stage.batch)?;
    let val = loader_for(opts, Split::Val, paths, &cfg, stage.batch)?;
    let per_epoch = train.batches_per_epoch() as u64;
    if per_epoch == 0 {
        return Err(Error::Data {
            path: opts.data.clone(),
            message: format!(
                "{} training episodes, fewer than one batch of {}",
                train.index().episodes.len(),
                stage.batch
            ),
        });
    }
    let baseline = validate::copy_baselines(&val, majority_class(&train))?;
    let schedule = Schedule {
        checkpoint_every: opts.checkpoint_every,
        stop_after: opts.stop_after,
        early: early_stop::EarlyStop {
            patience: stage.patience,
            min_epochs: stage.min_epochs,
        },
        validate_first: false,
        progress,
    };
    let mut task = Perception {
        model,
        vs,
        sgd,
        stage,
        cfg,
        device,
        train,
        val,
        batches: None,
        per_epoch,
        epochs,
        baseline,
        cache: (model_trunk_frozen && !opts.no_c4_cache).then(c4_cache::C4Cache::default),
    };
    let fitted = learner::fit(&mut task, run, resume, &schedule)?;
    Ok(TrainReport {
        run_dir: opts.out.clone(),
        stage: opts.stage,
        paths: opts.paths,
        epochs: fitted.pos.epoch,
        steps: fitted.pos.step,
        finished: fitted.finished,
        stopped_early: fitted.stopped_early,
        best_epoch: fitted.pos.best_epoch,
        val: fitted.best,
        baseline: task.baseline,
        train_episodes: task.train.index().episodes.len(),
        val_episodes: task.val.index().episodes.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}
