//! The whole benchmark on one profile (`evr reproduce`): generate → verify → statistics →
//! stage 1 (PP and SP) → stage 2 (the policy) → rollouts (val, test, train) → stage 3 (AP) →
//! predictions for Table 1's seven rows and the control AP/PP* → evaluation. Every step is
//! skipped when its outputs exist (a finished run's `report.json`, a rollout whose manifest
//! names the current policy, a predictions summary, a verify marker naming the manifest's
//! hash), so a killed run resumes where it stopped; an unfinished training run is resumed from
//! its last checkpoint.
//!
//! Layout under `OUT` (the dataset directory): `runs/{pp,sp,policy,ap}`, `rollouts/{val,test,
//! train}`, `predictions/<row>/`, `rows.json` and `results/`.
use anyhow::{Context, Result};
use evr_evaluator::protocol::{RowName, RowPaths, TrainRun};
use evr_evaluator::run::{RunFile, RunRow, write_run};
use evr_generator::profile::Split;
use evr_generator::render::RendererOptions;
use evr_generator::shards::manifest::sha256_file;
use evr_generator::shards::{MANIFEST_FILE, Manifest};
use evr_trainer::data::Paths;
use evr_trainer::policy::reinforce::{self, PolicyTrainOptions};
use evr_trainer::policy::rollout::{RolloutOptions, rollout};
use evr_trainer::predict::{PredictOptions, predict, stem};
use evr_trainer::train::{self, REPORT_FILE, Stage, TrainOptions};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `evr reproduce` runs with.
#[derive(Debug, Clone)]
pub struct PipelineOptions {
    /// Profile name (model and policy configs are `manifests/{models,policies}/<name>.json`).
    pub profile: String,
    /// Output (dataset) directory.
    pub out: PathBuf,
    /// The manifests directory.
    pub manifests: PathBuf,
    /// Threads for libtorch, decoding and rendering.
    pub threads: usize,
    /// `cpu` or `cuda`.
    pub device: String,
    /// Adapter selection.
    pub renderer: RendererOptions,
}

/// The steps in order, for the progress lines.
const STEPS: usize = 10;

struct Step<'a> {
    n: usize,
    started: Instant,
    what: &'a str,
}

impl Step<'_> {
    fn begin(n: usize, what: &str) -> Step<'_> {
        tracing::info!("[{n}/{STEPS}] {what}");
        Step {
            n,
            started: Instant::now(),
            what,
        }
    }

    fn done(self, how: &str) {
        tracing::info!(
            "[{}/{STEPS}] {} {how} in {:.1} s",
            self.n,
            self.what,
            self.started.elapsed().as_secs_f64()
        );
    }
}

/// Where the pipeline put everything (the JSON line of `evr reproduce`).
#[derive(Debug, Clone)]
pub struct PipelineReport {
    /// The dataset.
    pub data: PathBuf,
    /// Training runs.
    pub runs: PathBuf,
    /// Rollout directories.
    pub rollouts: PathBuf,
    /// Table 1, figures, metrics.
    pub results: PathBuf,
    /// `results/table1.tex`.
    pub table1: PathBuf,
    /// Wall seconds of this invocation.
    pub seconds: f64,
}

impl PipelineReport {
    /// The report as one JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "data": self.data, "runs": self.runs, "rollouts": self.rollouts,
            "results": self.results, "table1": self.table1, "seconds": self.seconds,
        })
    }
}

impl PipelineOptions {
    fn model_config(&self) -> PathBuf {
        self.manifests
            .join("models")
            .join(format!("{}.json", self.profile))
    }

    fn policy_config(&self) -> PathBuf {
        self.manifests
            .join("policies")
            .join(format!("{}.json", self.profile))
    }

    fn run(&self, name: &str) -> PathBuf {
        self.out.join("runs").join(name)
    }

    fn rollout_dir(&self, split: Split) -> PathBuf {
        self.out.join("rollouts").join(split.name())
    }
}

/// Runs (or resumes) every step.
pub fn reproduce(
    o: &PipelineOptions,
    generate: impl FnOnce() -> Result<()>,
) -> Result<PipelineReport> {
    let started = Instant::now();
    let data = &o.out;

    let s = Step::begin(1, "generating the dataset");
    generate()?;
    s.done("ready");

    let s = Step::begin(2, "verifying the dataset");
    let marker = data.join(".verified");
    let manifest_sha = sha256_file(&data.join(MANIFEST_FILE))?;
    if std::fs::read_to_string(&marker).is_ok_and(|t| t.trim() == manifest_sha) {
        s.done("already verified");
    } else {
        let v = evr_generator::shards::verify::verify_dataset(data)?;
        std::fs::write(&marker, format!("{manifest_sha}\n"))
            .with_context(|| format!("writing {}", marker.display()))?;
        s.done(&format!(
            "{} instances, {} episodes verified",
            v.instances, v.episodes
        ));
    }

    let s = Step::begin(3, "dataset card and statistics");
    let card = data.join(evr_evaluator::card::CARD_FILE);
    if card.is_file() && data.join(evr_evaluator::card::STATS_DIR).is_dir() {
        s.done("kept");
    } else {
        evr_evaluator::card::write(data)?;
        s.done("written");
    }

    let seed = Manifest::load_dir(data)?.seed;
    let perception =
        |stage: Stage, run: TrainRun, train_dir: &Path, val_dir: &Path, from: Option<PathBuf>| {
            TrainOptions {
                stage,
                paths: run.paths().name().into(),
                data: train_dir.to_path_buf(),
                val_data: val_dir.to_path_buf(),
                config: o.model_config(),
                out: o.run(run.dir()),
                from,
                weights: None,
                device: o.device.clone(),
                threads: o.threads,
                seed,
                epochs: None,
                train_instances: None,
                val_instances: None,
                checkpoint_every: 25,
                stop_after: None,
            }
        };
    for (n, run, what) in [
        (4, TrainRun::Pp, "stage 1, passive (PP)"),
        (5, TrainRun::Sp, "stage 1, shortest paths (SP)"),
    ] {
        let s = Step::begin(n, what);
        let how = train_step(&perception(Stage::One, run, data, data, None))?;
        s.done(how);
    }

    let s = Step::begin(6, "stage 2, the policy");
    let policy_dir = o.run("policy");
    let how = if policy_dir.join(REPORT_FILE).is_file() {
        "kept"
    } else if policy_dir.join("run.json").is_file() {
        reinforce::resume(&policy_dir, false)?;
        "resumed"
    } else {
        reinforce::train(
            &PolicyTrainOptions {
                perception: o.run(TrainRun::Sp.dir()),
                data: data.clone(),
                config: o.policy_config(),
                out: policy_dir.clone(),
                device: o.device.clone(),
                threads: o.threads,
                workers: o.threads.max(1),
                backend: o.renderer.backend.name().into(),
                adapter: o.renderer.adapter_filter.clone(),
                seed,
                updates: None,
                train_instances: None,
                val_instances: None,
                checkpoint_every: 10,
                stop_after: None,
            },
            false,
        )?;
        "trained"
    };
    s.done(how);

    let s = Step::begin(7, "rollouts of the policy (val, test, train)");
    let policy_sha = sha256_file(&evr_trainer::train::checkpoint_path(&policy_dir))?;
    let mut made = Vec::new();
    for split in [Split::Val, Split::Test, Split::Train] {
        let dir = o.rollout_dir(split);
        let current = Manifest::load_dir(&dir)
            .ok()
            .and_then(|m| m.rollout)
            .is_some_and(|r| r.policy_sha256 == policy_sha);
        if !current {
            rollout(&RolloutOptions {
                policy: policy_dir.clone(),
                data: data.clone(),
                split,
                out: dir,
                device: o.device.clone(),
                threads: o.threads,
                workers: o.threads.max(1),
                renderer: o.renderer.clone(),
                instances: None,
            })?;
            evr_evaluator::card::write(&o.rollout_dir(split))?;
            made.push(split.name());
        }
    }
    s.done(&if made.is_empty() {
        "kept".into()
    } else {
        format!("rendered {}", made.join(", "))
    });

    let s = Step::begin(8, "stage 3, active paths (AP)");
    let how = train_step(&perception(
        Stage::Three,
        TrainRun::Ap,
        &o.rollout_dir(Split::Train),
        &o.rollout_dir(Split::Val),
        Some(o.run(TrainRun::Sp.dir())),
    ))?;
    s.done(how);

    let s = Step::begin(
        9,
        "predictions for the seven rows of Table 1 and the control AP/PP*",
    );
    // The rows, their models and views are the evaluator's (`RowName::def`); the active paths
    // are the policy's, in its test rollout.
    let test_roll = o.rollout_dir(Split::Test);
    let mut rows = Vec::new();
    let mut predicted = 0;
    for row in RowName::ALL {
        let (paths, dir) = match row.test_paths() {
            RowPaths::Passive => (Paths::Passive, data),
            RowPaths::Shortest => (Paths::Shortest, data),
            RowPaths::Random => (Paths::Random, data),
            RowPaths::Active => (Paths::Active, &test_roll),
        };
        let replicate = row.replicated();
        let folder = Path::new("predictions").join(row.predictions_dir());
        let out = data.join(&folder);
        let file = format!("{}-00000.parquet", stem(Split::Test, paths, replicate));
        let summary = out.join(format!("{}.json", stem(Split::Test, paths, replicate)));
        if !(summary.is_file() && out.join(&file).is_file()) {
            predict(&PredictOptions {
                model: o.run(row.train_run().dir()),
                data: dir.to_path_buf(),
                split: Split::Test,
                paths,
                replicate_first: replicate,
                out: out.clone(),
                device: o.device.clone(),
                threads: o.threads,
                batch: 8,
                instances: None,
            })?;
            predicted += 1;
        }
        rows.push(RunRow::new(row, folder.join(file)));
    }
    let n_rows = rows.len();
    let test_rollout = Path::new("rollouts").join(Split::Test.name());
    write_run(
        data,
        &RunFile {
            data: Some(".".into()),
            rollout: Some(test_rollout),
            rows,
            pairs: None,
            bootstrap: Default::default(),
        },
    )?;
    s.done(&format!("{predicted} of {n_rows} predicted"));

    let s = Step::begin(10, "evaluation: Table 1, intervals, figures");
    let r = evr_evaluator::evaluate_run(&evr_evaluator::EvalOptions {
        run: data.clone(),
        step: None,
        data: None,
    })?;
    s.done(&format!("{} files", r.files.len()));
    Ok(PipelineReport {
        data: data.clone(),
        runs: data.join("runs"),
        rollouts: data.join("rollouts"),
        table1: r.results.join("table1.tex"),
        results: r.results,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Trains a perception run, resumes an unfinished one, or keeps a finished one.
fn train_step(opts: &TrainOptions) -> Result<&'static str> {
    if opts.out.join(REPORT_FILE).is_file() {
        return Ok("kept");
    }
    if opts.out.join("run.json").is_file() {
        train::resume(&opts.out, false)?;
        return Ok("resumed");
    }
    train::train(opts, false)?;
    Ok("trained")
}
