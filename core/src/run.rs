//! A training run's directory and its metrics log: the files the trainer writes and that
//! `evr reproduce`, `evr train` and the evaluator's curves read, named here once.
//!
//! ```text
//! RUN/run.json            the options the run was started with (`--resume RUN` needs nothing else)
//! RUN/config.json         the model or policy config
//! RUN/metrics.jsonl       one [`MetricsLine`] per optimiser step and per validation
//! RUN/references.json     stage 2: the val reward of the random policy and the shortest paths
//! RUN/checkpoints/{last,best}.safetensors
//! RUN/report.json         written when the run has finished (what `evr reproduce` checks)
//! RUN/curves.png          the training curves (`evr train`)
//! ```
use crate::actions::Action;
use crate::error::{Error, Result, write_atomic};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A training run's directory: typed paths to its files, creation and reading.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// The run directory at `root` (nothing is checked or created).
    pub fn at(root: impl Into<PathBuf>) -> RunDir {
        RunDir { root: root.into() }
    }

    /// The run directory of a checkpoint file (`RUN/checkpoints/x.safetensors` → `RUN`).
    pub fn of_checkpoint(ckpt: &Path) -> Option<RunDir> {
        ckpt.parent().and_then(Path::parent).map(RunDir::at)
    }

    /// The checkpoint a path names: a file as is, a run directory's best checkpoint.
    pub fn checkpoint_named(p: &Path) -> PathBuf {
        if p.is_dir() {
            RunDir::at(p).best()
        } else {
            p.to_path_buf()
        }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `run.json`: the options.
    pub fn options_file(&self) -> PathBuf {
        self.root.join("run.json")
    }

    /// `config.json`: the model or policy config.
    pub fn config_file(&self) -> PathBuf {
        self.root.join("config.json")
    }

    /// `metrics.jsonl`: the metrics log.
    pub fn metrics_file(&self) -> PathBuf {
        self.root.join("metrics.jsonl")
    }

    /// `report.json`: the finished run's report.
    pub fn report_file(&self) -> PathBuf {
        self.root.join("report.json")
    }

    /// `references.json`: stage 2's reference policies on val.
    pub fn references_file(&self) -> PathBuf {
        self.root.join("references.json")
    }

    /// `curves.png`: the training curves.
    pub fn curves_file(&self) -> PathBuf {
        self.root.join("curves.png")
    }

    /// `checkpoints/last.safetensors`: the latest state, optimiser included.
    pub fn last(&self) -> PathBuf {
        self.root.join("checkpoints").join("last.safetensors")
    }

    /// `checkpoints/best.safetensors`: the weights of the best validation.
    pub fn best(&self) -> PathBuf {
        self.root.join("checkpoints").join("best.safetensors")
    }

    /// Whether a run was started here (`run.json` exists).
    pub fn is_started(&self) -> bool {
        self.options_file().is_file()
    }

    /// Whether the run here has finished (`report.json` exists).
    pub fn is_finished(&self) -> bool {
        self.report_file().is_file()
    }

    /// Starts a run at `root`: refuses a directory that already holds one, then writes
    /// `config.json` and `run.json`.
    pub fn create(
        root: impl Into<PathBuf>,
        options: &impl Serialize,
        config: &impl Serialize,
    ) -> Result<RunDir> {
        let dir = RunDir::at(root);
        if dir.is_started() {
            return Err(Error::Run {
                path: dir.root.clone(),
                message: "already holds a run (run.json); pass --resume to continue it".into(),
            });
        }
        std::fs::create_dir_all(&dir.root).map_err(|e| Error::io(&dir.root, e))?;
        write_json(&dir.config_file(), config)?;
        write_json(&dir.options_file(), options)?;
        Ok(dir)
    }

    /// The options the run was started with (its `run.json`).
    pub fn options<O: DeserializeOwned>(&self) -> Result<O> {
        read_json(&self.options_file(), " (not a run directory?)")
    }

    /// Writes the finished run's `report.json`.
    pub fn write_report(&self, report: &impl Serialize) -> Result<()> {
        write_json(&self.report_file(), report)
    }

    /// Opens the metrics log for a run at optimiser step `step` (0: a fresh start): the lines
    /// of steps after it (which the run will redo) are cut first.
    pub fn metrics_log(&self, step: u64) -> Result<MetricsLog> {
        let path = self.metrics_file();
        if let Ok(text) = std::fs::read_to_string(&path) {
            let kept: String = text
                .lines()
                .filter(|l| serde_json::from_str::<MetricsLine>(l).is_ok_and(|m| m.kept_at(step)))
                .map(|l| format!("{l}\n"))
                .collect();
            write_atomic(&path, kept.as_bytes())?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        Ok(MetricsLog { path, file })
    }
}

/// Writes `value` as pretty JSON (and a newline) to `path` atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Json {
        path: path.into(),
        message: format!("cannot serialise: {e}"),
    })?;
    write_atomic(path, (text + "\n").as_bytes())
}

/// Reads JSON from `path`; `hint` is added to a read error's message.
pub fn read_json<T: DeserializeOwned>(path: &Path, hint: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Json {
        path: path.into(),
        message: format!("{e}{hint}"),
    })?;
    serde_json::from_str(&text).map_err(|e| Error::Json {
        path: path.into(),
        message: e.to_string(),
    })
}

/// Reads every line of a metrics log; a line that is not a [`MetricsLine`] is an error naming
/// it.
pub fn read_metrics(path: &Path) -> Result<Vec<MetricsLine>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .enumerate()
        .map(|(n, l)| {
            serde_json::from_str(l).map_err(|e| Error::Json {
                path: path.into(),
                message: format!("line {}: {e}", n + 1),
            })
        })
        .collect()
}

/// The open metrics log of a run, appended to line by line.
#[derive(Debug)]
pub struct MetricsLog {
    path: PathBuf,
    file: std::fs::File,
}

impl MetricsLog {
    /// Appends one line.
    pub fn write(&mut self, line: &MetricsLine) -> Result<()> {
        let text = serde_json::to_string(line).map_err(|e| Error::Json {
            path: self.path.clone(),
            message: format!("cannot serialise: {e}"),
        })?;
        writeln!(self.file, "{text}").map_err(|e| Error::io(&self.path, e))
    }
}

/// One line of `metrics.jsonl`, tagged by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MetricsLine {
    /// One optimiser step of perception training (stages 1 and 3).
    Train(PerceptionStep),
    /// One validation of a perception model (after every epoch).
    Val(PerceptionVal),
    /// One REINFORCE update of the policy (stage 2).
    PolicyTrain(PolicyUpdate),
    /// One validation of the greedy policy (stage 2).
    PolicyVal(PolicyVal),
    /// One optimiser step of the backbone's pretraining on dense labels (stage 0).
    DenseTrain(DenseStep),
    /// One validation of stage 0 on its held-out training houses.
    DenseVal(DenseVal),
}

impl MetricsLine {
    /// The optimiser step the line was written after (0: before training).
    pub fn step(&self) -> u64 {
        match self {
            MetricsLine::Train(l) => l.step,
            MetricsLine::Val(l) => l.step,
            MetricsLine::PolicyTrain(l) => l.step,
            MetricsLine::PolicyVal(l) => l.step,
            MetricsLine::DenseTrain(l) => l.step,
            MetricsLine::DenseVal(l) => l.step,
        }
    }

    /// Whether a run resumed at optimiser step `step` keeps this line. A checkpoint at step
    /// s > 0 is written after the validation that step s ended with (if any), so every line up
    /// to s is done; a run starting at 0 has no checkpoint and redoes everything (stage 2's
    /// validation of the initial policy, at step 0, included).
    pub fn kept_at(&self, step: u64) -> bool {
        step > 0 && self.step() <= step
    }
}

/// A perception training step's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionStep {
    /// Optimiser steps done, this one included.
    pub step: u64,
    /// Epoch (0-based) the step belongs to.
    pub epoch: u64,
    /// Learning rate of the step.
    pub lr: f64,
    /// Total loss.
    pub loss: f64,
    /// Classification loss.
    pub loss_class: f64,
    /// Box regression loss.
    pub loss_box: f64,
    /// Mask loss.
    pub loss_mask: f64,
    /// The aligned fusion's depth loss (absent for the paper's fusion).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_depth: Option<f64>,
    /// Training classification accuracy of the batch.
    pub train_acc: f64,
    /// Wall-clock seconds of the step.
    pub step_seconds: f64,
}

/// A perception validation's metrics, with the copy baselines on the same episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionVal {
    /// Epochs done (1-based: this validation ends epoch `epoch`).
    pub epoch: u64,
    /// Optimiser steps done.
    pub step: u64,
    /// Clss-Acc after the last step.
    pub class_acc: f64,
    /// ABox-IoU after the last step.
    pub box_iou: f64,
    /// AMask-IoU after the last step.
    pub mask_iou: f64,
    /// The score early stopping and the best checkpoint use.
    pub score: f64,
    /// Whether this validation is the best so far.
    pub best: bool,
    /// The copy baseline's Clss-Acc.
    pub baseline_class_acc: f64,
    /// The copy baseline's ABox-IoU.
    pub baseline_box_iou: f64,
    /// The copy baseline's AMask-IoU.
    pub baseline_mask_iou: f64,
}

/// A stage-0 training step's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenseStep {
    /// Optimiser steps done, this one included.
    pub step: u64,
    /// Epoch (0-based) the step belongs to.
    pub epoch: u64,
    /// Learning rate of the step.
    pub lr: f64,
    /// Total loss.
    pub loss: f64,
    /// Per-pixel class cross-entropy from C4.
    pub loss_c4: f64,
    /// Per-pixel class cross-entropy from res5.
    pub loss_c5: f64,
    /// L1 of log depth.
    pub loss_depth: f64,
    /// Pixel accuracy of the batch (C4 classes).
    pub train_pixel_acc: f64,
    /// Wall-clock seconds of the step.
    pub step_seconds: f64,
}

/// A stage-0 validation's metrics (on the held-out training houses' views, C4 classes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenseVal {
    /// Epochs done (1-based).
    pub epoch: u64,
    /// Optimiser steps done.
    pub step: u64,
    /// Share of pixels whose class is right.
    pub pixel_acc: f64,
    /// Mean IoU over the dense classes present.
    pub miou: f64,
    /// Mean IoU over the 8 target categories.
    pub target_miou: f64,
    /// Mean absolute error of depth, metres.
    pub depth_mae_m: f64,
    /// The score early stopping and the best checkpoint use (`miou`).
    pub score: f64,
    /// Whether this validation is the best so far.
    pub best: bool,
}

/// A REINFORCE update's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyUpdate {
    /// Updates done, this one included.
    pub step: u64,
    /// Pass over the training instances (0-based) the update belongs to.
    pub epoch: u64,
    /// Learning rate.
    pub lr: f64,
    /// Mean episode reward Σ_t R_t of the update's episodes.
    pub reward: f64,
    /// Mean final reward r_T.
    pub final_reward: f64,
    /// The REINFORCE loss.
    pub loss: f64,
    /// Mean entropy of the action distributions.
    pub entropy: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    /// How often each action (in `Action::ALL` order) was taken.
    pub actions: [u64; Action::COUNT],
    /// Wall-clock seconds of the update.
    pub step_seconds: f64,
}

/// A validation of the greedy policy, with the reference policies' rewards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyVal {
    /// Updates done (0: the initial policy).
    pub step: u64,
    /// Mean Σ_t R_t.
    pub reward: f64,
    /// Mean r_T.
    pub final_reward: f64,
    /// Clss-Acc after step T.
    pub class_acc: f64,
    /// ABox-IoU after step T.
    pub box_iou: f64,
    /// AMask-IoU after step T.
    pub mask_iou: f64,
    /// Fraction of blocked moves.
    pub collision_rate: f64,
    /// Fraction of each action at the reported steps.
    pub action_distribution: Vec<[f64; Action::COUNT]>,
    /// Whether this validation is the best so far.
    pub best: bool,
    /// The random policy's mean reward on the same episodes.
    pub random_reward: f64,
    /// The shortest paths' mean reward on the same episodes.
    pub shortest_reward: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(step: u64) -> MetricsLine {
        MetricsLine::Train(PerceptionStep {
            step,
            epoch: 0,
            lr: 0.01,
            loss: 1.5,
            loss_class: 1.0,
            loss_box: 0.25,
            loss_mask: 0.25,
            loss_depth: None,
            train_acc: 0.5,
            step_seconds: 0.1,
        })
    }

    fn policy_val(step: u64) -> MetricsLine {
        MetricsLine::PolicyVal(PolicyVal {
            step,
            reward: -0.25,
            final_reward: 0.5,
            class_acc: 0.5,
            box_iou: 0.5,
            mask_iou: 0.5,
            collision_rate: 0.0,
            action_distribution: vec![[0.0; Action::COUNT]; 2],
            best: true,
            random_reward: 0.0,
            shortest_reward: 0.0,
        })
    }

    #[test]
    fn lines_round_trip_tagged_by_kind() {
        for l in [step(3), policy_val(0)] {
            let text = serde_json::to_string(&l).unwrap();
            let kind = match l {
                MetricsLine::Train(_) => "\"kind\":\"train\"",
                _ => "\"kind\":\"policy_val\"",
            };
            assert!(text.starts_with(&format!("{{{kind}")), "{text}");
            assert_eq!(serde_json::from_str::<MetricsLine>(&text).unwrap(), l);
        }
        // A field the line does not have is refused, not ignored.
        let bad = r#"{"kind":"policy_val","step":1,"rewardd":0}"#;
        assert!(serde_json::from_str::<MetricsLine>(bad).is_err());
    }

    #[test]
    fn the_log_is_cut_back_to_the_checkpoint_step_and_appended_to() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = RunDir::at(tmp.path());
        let mut log = dir.metrics_log(0).unwrap();
        for l in [policy_val(0), step(1), step(2), policy_val(2), step(3)] {
            log.write(&l).unwrap();
        }
        drop(log);
        // Resumed at step 2: the lines of step 3 go; the validation at step 2 stays.
        let mut log = dir.metrics_log(2).unwrap();
        log.write(&step(3)).unwrap();
        drop(log);
        let steps: Vec<u64> = read_metrics(&dir.metrics_file())
            .unwrap()
            .iter()
            .map(MetricsLine::step)
            .collect();
        assert_eq!(steps, [0, 1, 2, 2, 3]);
        // Started again from nothing: everything goes, the step-0 validation included.
        drop(dir.metrics_log(0).unwrap());
        assert!(read_metrics(&dir.metrics_file()).unwrap().is_empty());
    }

    #[test]
    fn create_refuses_a_directory_that_holds_a_run() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("run");
        let dir = RunDir::create(&root, &serde_json::json!({"a": 1}), &"cfg").unwrap();
        assert_eq!(dir.options::<serde_json::Value>().unwrap()["a"], 1);
        let e = RunDir::create(&root, &1, &2).unwrap_err().to_string();
        assert!(e.contains("already holds a run"), "{e}");
        let e = RunDir::at(tmp.path())
            .options::<serde_json::Value>()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("run.json") && e.contains("not a run directory"),
            "{e}"
        );
    }
}
