//! The one training loop of stages 1, 2 and 3 (in the spirit of burn-train's `Learner`): a
//! [`Task`] supplies a training step, a validation round with its score and its optimiser's
//! state; [`fit`] does everything around them once — resume from `last`, the metrics log cut
//! back to the checkpoint, the progress bar, validation rounds, best tracking and early
//! stopping, `checkpoint_every`, `stop_after`, and scoring the best checkpoint again after a
//! resume.
//!
//! Checkpoints: `last` (weights, optimiser, [`Position`]) after every `checkpoint_every` steps,
//! after every validation round, at a planned stop and at the end; `best` (weights) whenever a
//! validation beats every earlier one. A run resumed from `last` continues to the same weights
//! and the same metrics lines as an uninterrupted one, because a task draws its randomness
//! from (seed, position) only.
use crate::Result;
use crate::train::checkpoint::{self, OptimizerState, Position};
use crate::train::early_stop::EarlyStop;
use evr_core::run::{MetricsLine, RunDir};
use tch::nn;

/// What a training stage supplies to [`fit`].
pub trait Task {
    /// A validation round's result.
    type Val: Clone;
    /// The trained variables (what the checkpoints hold).
    fn vars(&self) -> &nn::VarStore;
    /// The optimiser, for `last` checkpoints.
    fn optimizer(&self) -> &dyn OptimizerState;
    /// The variables and the optimiser together, to restore both on resume.
    fn state_mut(&mut self) -> (&nn::VarStore, &mut dyn OptimizerState);
    /// Optimiser steps of the whole run (the progress bar's length).
    fn total_steps(&self) -> u64;
    /// Whether the run is complete at `pos`.
    fn done(&self, pos: &Position) -> bool;
    /// One optimiser step at `pos`; advances `pos` past it and returns its metrics line and a
    /// short progress message.
    fn train_step(&mut self, pos: &mut Position) -> Result<(MetricsLine, String)>;
    /// Whether the step that just brought the run to `pos` ends a validation round.
    fn round_ends(&self, pos: &Position) -> bool;
    /// Closes a validation round in `pos` (stages 1 and 3: the epoch ends).
    fn end_round(&mut self, _pos: &mut Position) {}
    /// Validates the current weights.
    fn validate(&mut self) -> Result<Self::Val>;
    /// The score of a validation (higher is better).
    fn score(&self, val: &Self::Val) -> f64;
    /// The metrics line of a validation at `pos`.
    fn val_line(&self, pos: &Position, val: &Self::Val, improved: bool) -> MetricsLine;
    /// Validates the weights of the checkpoint `best` (after a resume its result is not in
    /// memory).
    fn rescore(&mut self, best: &std::path::Path) -> Result<Self::Val>;
}

/// How [`fit`] runs a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// Write `last` every this many optimiser steps.
    pub checkpoint_every: u64,
    /// Stop (with a checkpoint) once this many optimiser steps are done: a planned
    /// interruption.
    pub stop_after: Option<u64>,
    /// Early stopping on the validation rounds.
    pub early: EarlyStop,
    /// Validate the initial weights before the first step (stage 2: the bar every update must
    /// clear).
    pub validate_first: bool,
    /// Show a progress bar.
    pub progress: bool,
}

/// What [`fit`] ends with.
#[derive(Debug, Clone)]
pub struct Fitted<V> {
    /// Where the run stands.
    pub pos: Position,
    /// Whether the run is complete (false after `stop_after`).
    pub finished: bool,
    /// Whether early stopping ended it.
    pub stopped_early: bool,
    /// The best validation's result (None if there was no validation).
    pub best: Option<V>,
}

/// Runs `task` in `run` from its start, or from `last` when `resume` and a `last` exists.
pub fn fit<T: Task>(
    task: &mut T,
    run: &RunDir,
    resume: bool,
    s: &Schedule,
) -> Result<Fitted<T::Val>> {
    let last = run.last();
    let mut pos = if resume && last.is_file() {
        let (vs, optim) = task.state_mut();
        let p = checkpoint::load(&last, vs, Some(optim))?;
        tracing::info!(epoch = p.epoch, batch = p.batch, step = p.step, "resuming");
        p
    } else {
        Position::START
    };
    let mut log = run.metrics_log(pos.step)?;
    let bar = progress_bar(s.progress, task.total_steps(), pos.step);
    let mut best = None;
    if s.validate_first && pos.step == 0 {
        best = validation_round(task, run, &mut pos, s, &mut log)?.0;
    }
    let mut finished = true;
    let mut stopped_early = s.early.exhausted(&pos) && !task.done(&pos);
    while !task.done(&pos) && !stopped_early {
        let (line, message) = task.train_step(&mut pos)?;
        log.write(&line)?;
        bar.set_message(message);
        bar.inc(1);
        let stop = s.stop_after.is_some_and(|n| pos.step >= n);
        let round = task.round_ends(&pos);
        if round {
            let (improved, stop_early) = validation_round(task, run, &mut pos, s, &mut log)?;
            if improved.is_some() {
                best = improved;
            }
            stopped_early = stop_early && !task.done(&pos);
        }
        if stop || round || pos.step % s.checkpoint_every.max(1) == 0 || task.done(&pos) {
            checkpoint::save(&last, task.vars(), Some(task.optimizer()), &pos)?;
        }
        if stopped_early {
            tracing::info!(
                epoch = pos.epoch,
                best_epoch = pos.best_epoch,
                "early stop: no better validation score in {} rounds",
                s.early.patience.unwrap_or(0)
            );
        }
        if stop && !task.done(&pos) {
            finished = false;
            break;
        }
    }
    bar.finish_and_clear();
    if best.is_none() && pos.best_step.is_some() && run.best().is_file() {
        best = Some(task.rescore(&run.best())?);
    }
    Ok(Fitted {
        pos,
        finished,
        stopped_early,
        best,
    })
}

/// Validates, keeps `best` when it improved, logs the line; returns the result if it improved
/// and whether early stopping says to end.
fn validation_round<T: Task>(
    task: &mut T,
    run: &RunDir,
    pos: &mut Position,
    s: &Schedule,
    log: &mut evr_core::run::MetricsLog,
) -> Result<(Option<T::Val>, bool)> {
    let val = task.validate()?;
    task.end_round(pos);
    let verdict = s.early.observe(pos, task.score(&val));
    if verdict.improved {
        checkpoint::save(&run.best(), task.vars(), None, pos)?;
    }
    log.write(&task.val_line(pos, &val, verdict.improved))?;
    tracing::info!(
        step = pos.step,
        score = task.score(&val),
        best = verdict.improved,
        "validation"
    );
    Ok((verdict.improved.then_some(val), verdict.stop))
}

/// A progress bar with ETA on stderr (hidden when `show` is false).
pub fn progress_bar(show: bool, total: u64, done: u64) -> indicatif::ProgressBar {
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
