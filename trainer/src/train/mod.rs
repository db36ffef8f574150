//! Perception training, stages 1 and 3 (spec §7, paper §4.2): SGD over the shards, validation
//! after every epoch, the best and the last checkpoint kept, metrics as JSONL.
//!
//! A run directory holds `run.json` (the options, so `--resume RUN` needs nothing else),
//! `config.json` (the model config), `metrics.jsonl`, and `checkpoints/{last,best}.safetensors`.
//! A resumed run continues from `last` to the same weights an uninterrupted run reaches (on
//! CPU with the same thread count): the order of the batches is a function of (seed, epoch),
//! the momentum buffers are in the checkpoint, and nothing else is random.

pub mod checkpoint;
pub mod early_stop;
pub mod rmsprop;
pub mod sgd;
pub mod step;
pub mod validate;

use crate::data::{EpisodeIndex, Loader, LoaderConfig, Paths, View};
use crate::model::TemporalMaskRcnn;
use crate::model::config::{ModelConfig, StageConfig};
use crate::{Error, Result};
use checkpoint::Position;
use evr_core::profile::Split;
use evr_core::shards::Manifest;
use serde::{Deserialize, Serialize};
use sgd::Sgd;
use std::io::Write;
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
    /// Stage from its number (1 or 3; stage 2 is the policy's).
    pub fn from_number(n: u8) -> Option<Stage> {
        match n {
            1 => Some(Stage::One),
            3 => Some(Stage::Three),
            _ => None,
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
    pub paths: String,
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
    /// `cpu` or `cuda`.
    pub device: String,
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
}

/// What a run reports at its end (the JSON line of `evr train`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Stage 1 or 3.
    pub stage: Stage,
    /// Training paths.
    pub paths: String,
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

/// `cpu`, `cuda` or `cuda:N` → a device; CUDA must be available.
pub fn parse_device(s: &str) -> Result<Device> {
    match s {
        "cpu" => Ok(Device::Cpu),
        "cuda" | "cuda:0" if tch::Cuda::is_available() => Ok(Device::Cuda(0)),
        _ => match s
            .strip_prefix("cuda:")
            .and_then(|n| n.parse::<usize>().ok())
        {
            Some(n) if tch::Cuda::is_available() && n < tch::Cuda::device_count() as usize => {
                Ok(Device::Cuda(n))
            }
            _ if s.starts_with("cuda") => Err(Error::Device {
                name: s.into(),
                message: format!(
                    "this libtorch sees no such CUDA device (it is {})",
                    crate::device::describe()
                ),
            }),
            _ => Err(Error::Device {
                name: s.into(),
                message: "want cpu, cuda or cuda:N".into(),
            }),
        },
    }
}

/// The checkpoint a path names: a file as is, a run directory's best checkpoint.
pub fn checkpoint_path(p: &Path) -> PathBuf {
    if p.is_dir() {
        p.join("checkpoints").join("best.safetensors")
    } else {
        p.to_path_buf()
    }
}

/// The run directory of a checkpoint file (`RUN/checkpoints/x.safetensors` → `RUN`).
pub fn run_dir_of(ckpt: &Path) -> Option<&Path> {
    ckpt.parent().and_then(Path::parent)
}

/// Writes `value` as pretty JSON to `path` through a `.tmp` file and a rename.
pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let json_err = |message: String| Error::Json {
        path: path.into(),
        message,
    };
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| json_err(format!("cannot serialise: {e}")))?;
    let tmp = PathBuf::from(format!("{}.tmp", path.display()));
    std::fs::write(&tmp, text + "\n")
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| json_err(e.to_string()))
}

/// Name of the file a finished run's report is written to (what `evr reproduce` checks).
pub const REPORT_FILE: &str = "report.json";

/// Writes a finished run's report to `RUN/report.json` and hands it back.
pub(crate) fn write_report<R: Serialize + Finished>(dir: &Path, report: R) -> Result<R> {
    if report.finished() {
        write_json(&dir.join(REPORT_FILE), &report)?;
    }
    Ok(report)
}

/// Whether a run's report says it ran to the end.
pub(crate) trait Finished {
    /// True when every epoch or update ran.
    fn finished(&self) -> bool;
}

impl Finished for TrainReport {
    fn finished(&self) -> bool {
        self.finished
    }
}

/// Starts a run in `opts.out` (which must not hold one already).
pub fn train(opts: &TrainOptions, progress: bool) -> Result<TrainReport> {
    if opts.out.join("run.json").exists() {
        return Err(Error::Data {
            path: opts.out.clone(),
            message: "already holds a run (run.json); pass --resume to continue it".into(),
        });
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::Data {
        path: opts.out.clone(),
        message: e.to_string(),
    })?;
    let cfg = ModelConfig::load(&opts.config)?;
    write_json(&opts.out.join("config.json"), &cfg)?;
    write_json(&opts.out.join("run.json"), opts)?;
    let report = run(opts, cfg, false, progress)?;
    write_report(&opts.out, report)
}

/// Continues the run in `dir` from its last checkpoint (or starts it if it has none yet).
pub fn resume(dir: &Path, progress: bool) -> Result<TrainReport> {
    let run_json = dir.join("run.json");
    let text = std::fs::read_to_string(&run_json).map_err(|e| Error::Json {
        path: run_json.clone(),
        message: format!("{e} (not a run directory?)"),
    })?;
    let opts: TrainOptions = serde_json::from_str(&text).map_err(|e| Error::Json {
        path: run_json.clone(),
        message: e.to_string(),
    })?;
    let cfg = ModelConfig::load(dir.join("config.json"))?;
    let has_ckpt = dir.join("checkpoints").join("last.safetensors").is_file();
    let report = run(&opts, cfg, has_ckpt, progress)?;
    write_report(dir, report)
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
    let mut counts = [0usize; crate::model::CLASSES as usize];
    for e in &idx.episodes {
        counts[idx.instances[e.instance].category.index()] += 1;
    }
    (0..counts.len())
        .max_by_key(|&c| (counts[c], usize::MAX - c))
        .unwrap_or(0)
}

/// Keeps the lines of `metrics.jsonl` that a resumed run has not redone: train lines up to
/// `pos.step` and val lines of finished epochs.
fn trim_metrics(path: &Path, pos: &Position) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap_or_default();
            match v["kind"].as_str() {
                Some("train") => v["step"].as_u64().is_some_and(|s| s <= pos.step),
                Some("val") => v["epoch"].as_u64().is_some_and(|e| e <= pos.epoch),
                _ => false,
            }
        })
        .collect();
    let mut out = kept.join("\n");
    if !out.is_empty() {
        out.push('\n');
    }
    std::fs::write(path, out).map_err(|e| Error::Json {
        path: path.into(),
        message: e.to_string(),
    })
}

fn run(opts: &TrainOptions, cfg: ModelConfig, resume: bool, progress: bool) -> Result<TrainReport> {
    let started = Instant::now();
    let device = parse_device(&opts.device)?;
    let paths = Paths::from_name(&opts.paths).ok_or_else(|| Error::Options {
        option: format!("--paths {}", opts.paths),
        message: "want passive, shortest, random or active".into(),
    })?;
    if opts.threads > 0 {
        tch::set_num_threads(opts.threads as i32);
    }
    let stage_cfg = opts.stage.settings(&cfg).clone();
    let epochs = opts.epochs.unwrap_or(stage_cfg.epochs) as u64;

    tch::manual_seed(opts.seed as i64);
    let vs = nn::VarStore::new(device);
    let model = TemporalMaskRcnn::new(&vs, &cfg)?;
    match (opts.stage, &opts.from, &opts.weights) {
        (_, Some(_), Some(_)) => {
            return Err(Error::Options {
                option: "--from with --weights".into(),
                message: "a run starts from one of them, not both".into(),
            });
        }
        // Stage 3 fine-tunes a stage-1 model; stage 1 may warm-start from one (SP from PP).
        (_, Some(from), None) => {
            checkpoint::load(&checkpoint_path(from), &vs, None)?;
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
    let mut sgd = Sgd::new(&vs, &stage_cfg);

    let train_loader = loader_for(opts, Split::Train, paths, &cfg, stage_cfg.batch)?;
    let val_loader = loader_for(opts, Split::Val, paths, &cfg, stage_cfg.batch)?;
    let per_epoch = train_loader.batches_per_epoch() as u64;
    if per_epoch == 0 {
        return Err(Error::Data {
            path: opts.data.clone(),
            message: format!(
                "{} training episodes, fewer than one batch of {}",
                train_loader.index().episodes.len(),
                stage_cfg.batch
            ),
        });
    }

    let ckpt_dir = opts.out.join("checkpoints");
    let last = ckpt_dir.join("last.safetensors");
    let best = ckpt_dir.join("best.safetensors");
    let metrics_path = opts.out.join("metrics.jsonl");
    let mut pos = if resume {
        let p = checkpoint::load(&last, &vs, Some(&mut sgd))?;
        tracing::info!(epoch = p.epoch, batch = p.batch, step = p.step, "resuming");
        p
    } else {
        Position::START
    };
    trim_metrics(&metrics_path, &pos)?;
    let mut metrics = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&metrics_path)
        .map_err(|e| Error::Json {
            path: metrics_path.clone(),
            message: e.to_string(),
        })?;
    let mut log = |v: serde_json::Value| -> Result<()> {
        writeln!(metrics, "{v}").map_err(|e| Error::Json {
            path: metrics_path.clone(),
            message: e.to_string(),
        })
    };

    let baseline = validate::copy_baselines(&val_loader, majority_class(&train_loader))?;
    let total = epochs * per_epoch;
    let bar = progress_bar(progress, total, pos.epoch * per_epoch + pos.batch);
    let input = cfg.input;
    let mut best_val: Option<ValMetrics> = None;
    let mut finished = true;
    let early = early_stop::EarlyStop {
        patience: stage_cfg.patience,
        min_epochs: stage_cfg.min_epochs,
    };
    let mut stopped_early = early.exhausted(&pos) && pos.epoch < epochs;
    let micro = stage_cfg.micro_batch.unwrap_or(stage_cfg.batch);
    'epochs: while pos.epoch < epochs && !stopped_early {
        for batch in train_loader.epoch(pos.epoch, pos.batch as usize) {
            let batch = batch?;
            let t0 = Instant::now();
            let lr = stage_cfg.lr_at(pos.step, per_epoch);
            let frames = |start: usize, n: usize| batch.input_frames_of(start, n, &input, device);
            sgd.zero_grad();
            let l = step::accumulate(&model, &frames, &batch.b0, &batch.targets, micro).map_err(
                |e| match e {
                    Error::Diverged { loss, .. } => Error::Diverged {
                        step: Some(pos.step),
                        epoch: Some(pos.epoch),
                        loss,
                    },
                    e => e,
                },
            )?;
            sgd.step(lr);
            let total_loss = l.total;
            pos.step += 1;
            pos.batch += 1;
            log(serde_json::json!({
                "kind": "train", "step": pos.step, "epoch": pos.epoch, "lr": lr,
                "loss": total_loss,
                "loss_class": l.class,
                "loss_box": l.box_reg,
                "loss_mask": l.mask,
                "train_acc": l.acc,
                "step_seconds": t0.elapsed().as_secs_f64(),
            }))?;
            bar.set_message(format!("loss {total_loss:.3}"));
            bar.inc(1);
            let stop = opts.stop_after.is_some_and(|s| pos.step >= s);
            if stop || pos.step % opts.checkpoint_every.max(1) == 0 {
                checkpoint::save(&last, &vs, Some(&sgd), &pos)?;
            }
            if stop {
                finished = false;
                break 'epochs;
            }
        }
        let val = validate::validate(&model, &val_loader, device)?;
        pos.epoch += 1;
        pos.batch = 0;
        let verdict = early.observe(&mut pos, val.score());
        let improved = verdict.improved;
        if improved {
            checkpoint::save(&best, &vs, None, &pos)?;
            best_val = Some(val);
        }
        stopped_early = verdict.stop && pos.epoch < epochs;
        log(serde_json::json!({
            "kind": "val", "epoch": pos.epoch, "step": pos.step,
            "class_acc": val.class_acc, "box_iou": val.box_iou, "mask_iou": val.mask_iou,
            "score": val.score(), "best": improved,
            "baseline_class_acc": baseline.class_acc, "baseline_box_iou": baseline.box_iou,
            "baseline_mask_iou": baseline.mask_iou,
        }))?;
        tracing::info!(
            epoch = pos.epoch,
            acc = val.class_acc,
            box_iou = val.box_iou,
            mask_iou = val.mask_iou,
            "validation"
        );
        checkpoint::save(&last, &vs, Some(&sgd), &pos)?;
        if stopped_early {
            tracing::info!(
                epoch = pos.epoch,
                best_epoch = pos.best_epoch,
                "early stop: no better validation score in {} epochs",
                stage_cfg.patience.unwrap_or(0)
            );
        }
    }
    bar.finish_and_clear();
    if best_val.is_none() && pos.best_epoch > 0 && best.is_file() {
        // The best epoch was before a resume: score its checkpoint again.
        let vs_best = nn::VarStore::new(device);
        let m = TemporalMaskRcnn::new(&vs_best, &cfg)?;
        checkpoint::load(&best, &vs_best, None)?;
        best_val = Some(validate::validate(&m, &val_loader, device)?);
    }
    Ok(TrainReport {
        run_dir: opts.out.clone(),
        stage: opts.stage,
        paths: opts.paths.clone(),
        epochs: pos.epoch,
        steps: pos.step,
        finished,
        stopped_early,
        best_epoch: pos.best_epoch,
        val: best_val,
        baseline,
        train_episodes: train_loader.index().episodes.len(),
        val_episodes: val_loader.index().episodes.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// A progress bar with ETA on stderr (hidden when `show` is false).
pub(crate) fn progress_bar(show: bool, total: u64, done: u64) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} steps  ETA {eta}  {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_position(done);
    bar
}
