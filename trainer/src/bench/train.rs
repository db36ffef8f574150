//! `evr bench train`: one optimiser step of stage 1 at a given micro-batch — seconds, frames/s,
//! peak memory — and the memory plan: the largest micro-batch whose step fits a budget.
//!
//! Memory is the process's peak resident set (`VmHWM`), so each micro-batch is measured in a
//! fresh process (the CLI runs itself once per candidate): libtorch's freed activations stay
//! with the allocator (`device::keep_freed_memory`), and a process that measured a larger
//! micro-batch first would report that one's peak. On CUDA the allocator's peak is what
//! matters, which tch 0.26 does not expose; there the step time is measured and the plan is
//! made from a CPU measurement of the same config (the activations have the same size).
use crate::data::{EpisodeIndex, Loader, LoaderConfig, Paths, View};
use crate::model::TemporalMaskRcnn;
use crate::model::config::ModelConfig;
use crate::train::sgd::Sgd;
use crate::train::step::{StepInput, accumulate};
use crate::{Error, Result};
use evr_core::profile::Split;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;
use tch::nn;

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainBenchOptions {
    /// Dataset directory (train split, shortest paths).
    pub data: PathBuf,
    /// Model config (stage 1: batch, optimiser, input size).
    pub config: PathBuf,
    /// Episodes per optimiser step (default: the config's stage-1 batch). A step's time is
    /// linear in its micro-batches, so a smaller batch measures a large model sooner.
    pub batch: Option<usize>,
    /// Episodes per forward/backward pass (default: the config's, else the whole batch).
    pub micro_batch: Option<usize>,
    /// Timed optimiser steps after an untimed warm-up pass of one micro-batch.
    pub steps: usize,
    /// libtorch threads (0: libtorch's default).
    pub threads: usize,
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: crate::device::DeviceSpec,
    /// Forward passes in fp32 or bf16 autocast.
    pub precision: crate::precision::Precision,
}

/// One micro-batch size measured (the JSON of `evr bench train --micro-batch N`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepMeasurement {
    /// Config name.
    pub config: String,
    /// Device the step ran on.
    pub device: crate::device::DeviceSpec,
    /// Precision of the forward passes.
    #[serde(default)]
    pub precision: crate::precision::Precision,
    /// Episodes per optimiser step.
    pub batch: usize,
    /// Episodes per forward/backward pass.
    pub micro_batch: usize,
    /// Frames per episode (T + 1).
    pub frames_per_episode: usize,
    /// Model input height × width.
    pub input: [i64; 2],
    /// Timed steps.
    pub steps: usize,
    /// Mean seconds per optimiser step.
    pub step_seconds: f64,
    /// Frames through forward and backward per second.
    pub frames_per_second: f64,
    /// Resident set before the first step: model, optimiser, loader and one batch of frames.
    pub rss_before_bytes: Option<u64>,
    /// Peak resident set of the process (`VmHWM`) after the steps.
    pub peak_rss_bytes: Option<u64>,
}

/// Reads a `kB` field of a `/proc` status-like file (Linux only).
fn proc_kb(path: &str, field: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(field))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The process's resident set now.
pub fn rss_bytes() -> Option<u64> {
    proc_kb("/proc/self/status", "VmRSS:")
}

/// The process's peak resident set.
pub fn peak_rss_bytes() -> Option<u64> {
    proc_kb("/proc/self/status", "VmHWM:")
}

/// Memory the kernel could still give this machine's processes (`MemAvailable`).
pub fn available_bytes() -> Option<u64> {
    proc_kb("/proc/meminfo", "MemAvailable:")
}

/// Times `o.steps` stage-1 optimiser steps (after one warm-up step) on one preloaded batch at
/// the micro-batch asked, and reads the memory before and after.
pub fn measure_step(o: &TrainBenchOptions) -> Result<StepMeasurement> {
    let cfg = ModelConfig::load(&o.config)?;
    let device = o.device.device()?;
    if o.threads > 0 {
        tch::set_num_threads(o.threads as i32);
    }
    let stage = &cfg.training.stage1;
    let batch = o.batch.unwrap_or(stage.batch).max(1);
    let micro = o
        .micro_batch
        .or(stage.micro_batch)
        .unwrap_or(batch)
        .min(batch);
    if micro == 0 {
        return Err(Error::Options {
            option: "--micro-batch 0".into(),
            message: "want at least 1".into(),
        });
    }
    let index = EpisodeIndex::open(&o.data, Split::Train, View::of(Paths::Shortest))?;
    let frames_per_episode = index.frames_per_sample();
    let loader = Loader::new(index, LoaderConfig::training(&cfg, batch, o.threads, 1))?;
    let first = loader.epoch(0, 0).next().ok_or_else(|| Error::Data {
        path: o.data.clone(),
        message: format!("fewer training episodes than one batch of {batch}"),
    })??;
    tch::manual_seed(1);
    let vs = nn::VarStore::new(device);
    let mut model = TemporalMaskRcnn::new(&vs, &cfg)?;
    model.set_precision(o.precision);
    model.freeze(&vs);
    let mut sgd = Sgd::new(&vs, stage);
    let rss_before = rss_bytes();
    // A small rate: the weights should stay sane over the steps, the cost is the same.
    let lr = stage.lr * 0.1;
    let input = cfg.input;
    let frames = |start: usize, n: usize| first.input_frames_of(start, n, &input, device);
    let sync = || {
        if let tch::Device::Cuda(i) = device {
            tch::Cuda::synchronize(i as i64);
        }
    };
    // Warm-up: one micro-batch's forward and backward (libtorch's first-use costs, the
    // allocator's first pages), no optimiser step.
    sgd.zero_grad();
    let m = micro as i64;
    accumulate(
        &model,
        StepInput::Frames(&frames),
        &first.motion.narrow(0, 0, m),
        &first.b0.narrow(0, 0, m),
        &first.targets.narrow(0, m),
        micro,
    )?;
    sync();
    let mut step = || -> Result<f64> {
        let t = Instant::now();
        sgd.zero_grad();
        accumulate(
            &model,
            StepInput::Frames(&frames),
            &first.motion,
            &first.b0,
            &first.targets,
            micro,
        )?;
        sgd.step(lr);
        sync();
        Ok(t.elapsed().as_secs_f64())
    };
    let steps = o.steps.max(1);
    let mut seconds = 0.0;
    for _ in 0..steps {
        seconds += step()?;
    }
    let step_seconds = seconds / steps as f64;
    Ok(StepMeasurement {
        config: cfg.name.clone(),
        device: o.device,
        precision: o.precision,
        batch,
        micro_batch: micro,
        frames_per_episode,
        input: [input.height, input.width],
        steps,
        step_seconds,
        frames_per_second: (batch * frames_per_episode) as f64 / step_seconds,
        rss_before_bytes: rss_before,
        peak_rss_bytes: peak_rss_bytes(),
    })
}

/// The memory plan: which micro-batch to use under a budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The budget asked for.
    pub budget_bytes: u64,
    /// The largest micro-batch whose step fits, `None` when not even one episode does.
    pub micro_batch: Option<usize>,
    /// Memory before the first step (model, optimiser, loader, one batch), from micro-batch 1.
    pub fixed_bytes: u64,
    /// Peak growth per episode of a micro-batch: peak(1) − fixed. An over-estimate (it also
    /// holds the gradients and optimiser buffers made at the first step), so plans err small.
    pub per_episode_bytes: u64,
    /// fixed + micro_batch × per_episode.
    pub predicted_peak_bytes: u64,
    /// The peak measured at the chosen micro-batch, when it could be run here.
    pub measured_peak_bytes: Option<u64>,
    /// Whether the chosen micro-batch was run here (not when it needs more memory than this
    /// machine has: then the prediction stands alone).
    pub verified: bool,
}

/// Chooses the micro-batch for `budget` bytes: measures micro-batch 1, predicts the peak of
/// larger ones linearly, takes the largest predicted to fit (at most `batch`) and, when this
/// machine can hold it (`machine_bytes`), measures it — stepping down while the measured peak
/// exceeds the budget. `measure(m)` must measure in a fresh process (module docs).
pub fn plan(
    batch: usize,
    budget: u64,
    machine_bytes: Option<u64>,
    measure: &mut dyn FnMut(usize) -> Result<StepMeasurement>,
) -> Result<(Plan, Vec<StepMeasurement>)> {
    let peak = |m: &StepMeasurement| {
        m.peak_rss_bytes.ok_or_else(|| {
            Error::Measurement("no peak memory reading (/proc/self/status has no VmHWM)".into())
        })
    };
    let one = measure(1)?;
    let peak1 = peak(&one)?;
    let fixed = one.rss_before_bytes.unwrap_or(0).min(peak1);
    let per_episode = (peak1 - fixed).max(1);
    let predict = |m: usize| fixed + m as u64 * per_episode;
    let mut plan = Plan {
        budget_bytes: budget,
        micro_batch: None,
        fixed_bytes: fixed,
        per_episode_bytes: per_episode,
        predicted_peak_bytes: peak1,
        measured_peak_bytes: Some(peak1),
        verified: true,
    };
    let mut all = vec![one];
    if peak1 > budget {
        return Ok((plan, all));
    }
    let mut m = (1..=batch.max(1))
        .rev()
        .find(|&m| predict(m) <= budget)
        .unwrap_or(1);
    loop {
        plan.micro_batch = Some(m);
        plan.predicted_peak_bytes = predict(m);
        if m == 1 {
            plan.measured_peak_bytes = Some(peak1);
            plan.verified = true;
            break;
        }
        if machine_bytes.is_some_and(|have| predict(m) > have) {
            plan.measured_peak_bytes = None;
            plan.verified = false;
            break;
        }
        let got = measure(m)?;
        let p = peak(&got)?;
        all.push(got);
        plan.measured_peak_bytes = Some(p);
        plan.verified = true;
        if p <= budget {
            break;
        }
        m -= 1;
    }
    Ok((plan, all))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fake(m: usize, base: u64, per: u64) -> StepMeasurement {
        StepMeasurement {
            config: "t".into(),
            device: crate::device::DeviceSpec::Cpu,
            precision: Default::default(),
            batch: 8,
            micro_batch: m,
            frames_per_episode: 11,
            input: [16, 16],
            steps: 1,
            step_seconds: 1.0,
            frames_per_second: 88.0,
            rss_before_bytes: Some(base),
            peak_rss_bytes: Some(base + m as u64 * per),
        }
    }

    /// The planning rule on measurements given by a formula (the real measurements are the
    /// end-to-end test's): largest fitting micro-batch, verified, stepping down on a miss.
    #[test]
    fn the_plan_takes_the_largest_micro_batch_that_fits() {
        let mut asked = Vec::new();
        let mut measure = |m: usize| {
            asked.push(m);
            Ok(fake(m, 100, 10))
        };
        let (p, _) = plan(8, 135, None, &mut measure).unwrap();
        assert_eq!(p.micro_batch, Some(3));
        assert_eq!(p.measured_peak_bytes, Some(130));
        assert_eq!(asked, [1, 3]);
        // Not even one episode fits.
        let (p, _) = plan(8, 105, None, &mut |m| Ok(fake(m, 100, 10))).unwrap();
        assert_eq!(p.micro_batch, None);
        // The whole batch fits; capped at the batch.
        let (p, _) = plan(4, 10_000, None, &mut |m| Ok(fake(m, 100, 10))).unwrap();
        assert_eq!(p.micro_batch, Some(4));
        // Measured peaks above the linear prediction: step down until one fits.
        let (p, _) = plan(8, 135, None, &mut |m| {
            Ok(fake(m, 100, if m == 1 { 10 } else { 13 }))
        })
        .unwrap();
        assert_eq!((p.micro_batch, p.measured_peak_bytes), (Some(2), Some(126)));
        // More than this machine holds: predicted, not run.
        let mut asked = Vec::new();
        let (p, _) = plan(8, 1_000, Some(150), &mut |m| {
            asked.push(m);
            Ok(fake(m, 100, 10))
        })
        .unwrap();
        assert_eq!(
            (p.micro_batch, p.verified, asked),
            (Some(8), false, vec![1])
        );
    }
}
