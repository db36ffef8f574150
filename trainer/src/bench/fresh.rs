//! `evr bench train --budget-gb`: the memory plan, each micro-batch measured in a fresh process
//! (see [`super::train`] for why): this process's own executable runs again with the caller's
//! leading arguments (the CLI's `--manifests M bench train`) and the options of one
//! micro-batch, and prints that micro-batch's [`StepMeasurement`] as its last line.
use super::train::{Plan, StepMeasurement, TrainBenchOptions, available_bytes, plan};
use crate::model::config::ModelConfig;
use crate::{Error, Result};
use serde::Serialize;
use std::ffi::OsString;

/// The plan and every measurement it took (the JSON line of `evr bench train --budget-gb`,
/// less its `bench` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanReport {
    /// The chosen micro-batch.
    pub plan: Plan,
    /// The micro-batches measured, in order.
    pub measurements: Vec<StepMeasurement>,
}

/// Plans the micro-batch of `o.config`'s stage-1 batch for `budget_gb` (GB = 1e9 bytes),
/// measuring each candidate through [`measure_in_fresh_process`] with `leading` arguments.
/// `o.batch` only shortens the measured steps: a micro-batch's memory does not depend on how
/// many make a step.
pub fn plan_in_fresh_processes(
    o: &TrainBenchOptions,
    budget_gb: f64,
    leading: &[OsString],
) -> Result<PlanReport> {
    let batch = ModelConfig::load(&o.config)?.training.stage1.batch;
    let mut fresh = |m: usize| measure_in_fresh_process(o, m, leading);
    let (plan, measurements) = plan(
        batch,
        (budget_gb * 1e9) as u64,
        available_bytes(),
        &mut fresh,
    )?;
    Ok(PlanReport { plan, measurements })
}

/// Measures micro-batch `m` of `o` in a fresh run of this executable: `leading` arguments,
/// then `--data`, `--config`, `--batch` (at least `m`), `--micro-batch m`, `--steps`,
/// `--threads`, `--device` and `--precision`.
pub fn measure_in_fresh_process(
    o: &TrainBenchOptions,
    m: usize,
    leading: &[OsString],
) -> Result<StepMeasurement> {
    let fail = |message: String| Error::Data {
        path: o.data.clone(),
        message,
    };
    let exe = std::env::current_exe().map_err(|e| fail(format!("own executable: {e}")))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(leading);
    cmd.arg("--data")
        .arg(&o.data)
        .arg("--config")
        .arg(&o.config);
    for (flag, v) in [
        (
            "--batch",
            o.batch.map_or(String::new(), |b| b.max(m).to_string()),
        ),
        ("--micro-batch", m.to_string()),
        ("--steps", o.steps.to_string()),
        ("--threads", o.threads.to_string()),
        ("--device", o.device.to_string()),
        ("--precision", o.precision.to_string()),
    ] {
        if !v.is_empty() {
            cmd.arg(flag).arg(v);
        }
    }
    tracing::info!(micro_batch = m, "measuring in a fresh process");
    let out = cmd
        .output()
        .map_err(|e| fail(format!("running the measurement: {e}")))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(fail(format!(
            "micro-batch {m}: {} {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )));
    }
    let last = stdout.lines().last().unwrap_or("");
    serde_json::from_str(last).map_err(|e| fail(format!("micro-batch {m}: {e} in `{last}`")))
}
