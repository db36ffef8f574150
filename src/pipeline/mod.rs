//! The whole benchmark on one profile (`evr reproduce`): generate → verify → statistics →
//! stage 0 (the views and the backbone's pretraining, once, when the model config has one:
//! [`stage0`]) → one graph of jobs — stage 1 (PP, then SP from the same seed's PP), stage 2 (the policy),
//! rollouts (val, train, test), stage 3 (AP), predictions for Table 1's seven rows and the
//! control AP/PP* — run side by side where one does not need another's output (on a CPU one
//! libtorch thread per job on two cores) → evaluation. Every job is skipped when its outputs
//! exist (a finished run's `report.json`, a rollout whose manifest names the current policy, a
//! predictions table, a verify marker naming the manifest's hash), so a killed run resumes
//! where it stopped; an unfinished training run is resumed from its last checkpoint.
//!
//! Layout under `OUT` (the dataset directory): `views/`, `runs/{stage0,pp,sp,policy,ap}`, `rollouts/{val,test,
//! train}`, `predictions/<row>/`, `rows.json` and `results/`; the untrained policy (stage 2
//! stopped at update 0) in `runs/policy-untrained`, its test paths in `rollouts/test-untrained`
//! and the SP model's predictions on them in `predictions/untrained-sp-ap/`; with the aligned
//! fusion, its oracle bound in `oracle/` (`rows.json`, `predictions/`, `results/`). With several training seeds
//! (`--seeds N`, default the model config's `training.seeds`) the first seed is the manifest's
//! and keeps these names; seed s of the others trains `runs/{pp,sp,ap}-seed<s>` and predicts
//! into `predictions-seed<s>/<row>/`. The policy is trained once, on the first seed's SP model,
//! and its rollouts serve every seed's AP run (stage 2 is the longest step; the seeds measure
//! the perception's training noise). A job's numbers depend on its thread count (libtorch's
//! reductions split by thread), which is `threads / lanes` (see [`lanes`]), not on the order
//! or company the jobs run in.
mod stage0;

use anyhow::{Context, Result};
use evr_core::profile::Split;
use evr_core::queue::{Node, run_graph};
use evr_core::run::RunDir;
use evr_core::shards::manifest::sha256_file;
use evr_core::shards::{MANIFEST_FILE, Manifest};
use evr_evaluator::protocol::{RowName, TrainRun};
use evr_evaluator::run::{RunFile, RunRow, write_run};
use evr_generator::render::RendererOptions;
use evr_trainer::data::Paths;
use evr_trainer::device::DeviceSpec;
use evr_trainer::model::config::{ModelConfig, WarmStart};
use evr_trainer::policy::reinforce::{self, PolicyTrainOptions};
use evr_trainer::policy::rollout::{RolloutOptions, rollout};
use evr_trainer::predict::{PredictOptions, predict, stem};
use evr_trainer::train::{self, Stage, TrainOptions};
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
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: evr_trainer::device::DeviceSpec,
    /// The perception's precision in every step.
    pub precision: evr_trainer::precision::Precision,
    /// Adapter selection.
    pub renderer: RendererOptions,
    /// Training seeds per perception model (None: the model config's `training.seeds`).
    pub seeds: Option<usize>,
    /// The model config's name in `manifests/models/` (None: the profile's name), e.g.
    /// `ci-aligned` for the aligned fusion on the ci profile.
    pub model: Option<String>,
}

/// The steps in order, for the progress lines.
const STEPS: usize = 6;

/// Runs step `n` of [`STEPS`], logging its start and how it ended (`f`'s answer: "kept",
/// "trained", …) with its time.
fn step(n: usize, what: &str, f: impl FnOnce() -> Result<String>) -> Result<()> {
    tracing::info!("[{n}/{STEPS}] {what}");
    let started = Instant::now();
    let how = f()?;
    tracing::info!(
        "[{n}/{STEPS}] {what} {how} in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    Ok(())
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
        let name = self.model.as_deref().unwrap_or(&self.profile);
        self.manifests.join("models").join(format!("{name}.json"))
    }

    fn policy_config(&self) -> PathBuf {
        self.manifests
            .join("policies")
            .join(format!("{}.json", self.profile))
    }

    fn run(&self, name: &str) -> PathBuf {
        self.out.join("runs").join(name)
    }

    /// A perception run of training seed `k` (0: the manifest's seed, plain names).
    fn seed_run(&self, run: TrainRun, seeds: &Seeds, k: usize) -> PathBuf {
        match k {
            0 => self.run(run.dir()),
            _ => self.run(&format!("{}-seed{}", run.dir(), seeds.seed(k))),
        }
    }

    fn rollout_dir(&self, split: Split) -> PathBuf {
        self.out.join("rollouts").join(split.name())
    }
}

/// The training seeds of a run: `first`, `first + 1`, … (`n` of them).
#[derive(Debug, Clone, Copy)]
struct Seeds {
    first: u64,
    n: usize,
}

impl Seeds {
    fn seed(&self, k: usize) -> u64 {
        self.first + k as u64
    }

    /// The predictions folder of seed `k`, relative to the dataset.
    fn predictions(&self, k: usize) -> PathBuf {
        match k {
            0 => "predictions".into(),
            _ => format!("predictions-seed{}", self.seed(k)).into(),
        }
    }
}

/// Runs (or resumes) every step.
pub fn reproduce(
    o: &PipelineOptions,
    generate: impl FnOnce() -> Result<()>,
) -> Result<PipelineReport> {
    let started = Instant::now();
    step(1, "generating the dataset", || {
        generate()?;
        Ok("ready".into())
    })?;
    step(2, "verifying the dataset", || verify(&o.out))?;
    step(3, "dataset card and statistics", || card(&o.out))?;
    let cfg = ModelConfig::load(o.model_config())?;
    let seeds = Seeds {
        first: Manifest::load_dir(&o.out)?.seed,
        n: o.seeds.unwrap_or(cfg.training.seeds).max(1),
    };
    let mut backbone = None;
    step(
        4,
        "stage 0: the views and the backbone's pretraining",
        || {
            let (file, how) = stage0::stage0(o, &cfg, &seeds)?;
            backbone = file;
            Ok(how)
        },
    )?;
    let run = Run {
        o,
        seeds,
        warm_start: cfg.training.warm_start,
        lanes: lanes(o),
        backbone,
        oracle: !cfg.fusion.is_paper(),
    };
    step(
        5,
        "training (PP, SP, the policy, AP), rollouts and predictions",
        || run.jobs(),
    )?;
    let mut results = PathBuf::new();
    step(6, "evaluation: Table 1, intervals, figures", || {
        let r = evr_evaluator::evaluate_run(&evr_evaluator::EvalOptions {
            run: o.out.clone(),
            step: None,
            data: None,
        })?;
        results = r.results;
        let mut files = r.files.len();
        // The aligned fusion's oracle bound: the same tables at the true depth, apart.
        let oracle = o.out.join(ORACLE_DIR);
        if oracle.join("rows.json").is_file() {
            files += evr_evaluator::evaluate_run(&evr_evaluator::EvalOptions {
                run: oracle,
                step: None,
                data: None,
            })?
            .files
            .len();
        }
        Ok(format!("{files} files"))
    })?;
    let data = &o.out;
    Ok(PipelineReport {
        data: data.clone(),
        runs: data.join("runs"),
        rollouts: data.join("rollouts"),
        table1: results.join("table1.tex"),
        results,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Jobs of step 4 that run side by side on a CPU, at most: one libtorch thread each on a
/// 2-core box (one small model's ops spread over two cores spend a quarter of their time in
/// OpenMP's synchronisation), a few threads each on a larger one.
const MAX_CPU_LANES: usize = 4;

/// How many of step 4's jobs run at once: on a CPU one per thread up to [`MAX_CPU_LANES`]
/// (each with `threads / lanes` threads), on a GPU one (the device is shared).
fn lanes(o: &PipelineOptions) -> usize {
    match o.device {
        DeviceSpec::Cpu => o.threads.clamp(1, MAX_CPU_LANES),
        DeviceSpec::Cuda(_) => 1,
    }
}

/// Step 2: verifies the dataset once per manifest (a marker file holds the manifest's hash).
fn verify(data: &Path) -> Result<String> {
    let marker = data.join(".verified");
    let manifest_sha = sha256_file(&data.join(MANIFEST_FILE))?;
    if std::fs::read_to_string(&marker).is_ok_and(|t| t.trim() == manifest_sha) {
        return Ok("already verified".into());
    }
    let v = evr_core::shards::verify::verify_dataset(data)?;
    std::fs::write(&marker, format!("{manifest_sha}\n"))
        .with_context(|| format!("writing {}", marker.display()))?;
    Ok(format!(
        "{} instances, {} episodes verified",
        v.instances, v.episodes
    ))
}

/// Step 3: the dataset card and statistics, unless present.
fn card(data: &Path) -> Result<String> {
    let card = data.join(evr_evaluator::card::CARD_FILE);
    if card.is_file() && data.join(evr_evaluator::card::STATS_DIR).is_dir() {
        return Ok("kept".into());
    }
    evr_evaluator::card::write(data)?;
    Ok("written".into())
}

/// Step 5 of one pipeline: its options, training seeds, SP's start, how many jobs run at
/// once and stage 0's trunk (where stage 1 starts, if there is one).
struct Run<'a> {
    o: &'a PipelineOptions,
    seeds: Seeds,
    warm_start: WarmStart,
    lanes: usize,
    backbone: Option<PathBuf>,
    /// Whether to predict the oracle bound too (the aligned fusion at the true depth).
    oracle: bool,
}

/// What step 5 predicts: the rows of `rows.json`, those of the oracle's (the aligned fusion
/// only) and the tables not made yet (seed k, row, options).
struct Predictions {
    rows: Vec<RunRow>,
    oracle_rows: Option<Vec<RunRow>>,
    jobs: Vec<(usize, RowName, PredictOptions)>,
    /// The SP model's tables on the untrained policy's test paths, per seed, and the jobs of
    /// those not made yet (seed k, options).
    untrained: (Vec<PathBuf>, Vec<(usize, PredictOptions)>),
}

/// Where the oracle bound's `rows.json`, predictions and results go, under `OUT`.
const ORACLE_DIR: &str = "oracle";

/// Which policy a job trains or rolls out: stage 2's, or its start (update 0, the same seed),
/// whose test paths the learned ones are measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Policy {
    Learned,
    Untrained,
}

impl Policy {
    /// Its run folder's name under `OUT/runs`.
    fn dir(self) -> &'static str {
        match self {
            Policy::Learned => "policy",
            Policy::Untrained => "policy-untrained",
        }
    }

    /// Its rollout folder of `split` under `OUT/rollouts`.
    fn rollout(self, split: Split) -> String {
        match self {
            Policy::Learned => split.name().into(),
            Policy::Untrained => format!("{}-untrained", split.name()),
        }
    }
}

/// One job of step 4.
#[derive(Debug, Clone)]
enum Job {
    /// A perception run (PP, SP or AP) of training seed k.
    Train(TrainRun, usize),
    /// Stage 2, once, against the first seed's SP model (or its untrained start).
    Policy(Policy),
    /// A policy's paths on one split.
    Rollout(Split, Policy),
    /// One predictions table (a row of one seed), with its row's name for the log.
    Predict(Box<PredictOptions>, RowName),
}

impl Run<'_> {
    /// Whether SP starts from the same seed's PP (the config's warm start).
    fn sp_from_pp(&self) -> bool {
        self.warm_start == WarmStart::Passive
    }

    /// libtorch (and decoding, rendering) threads of each job.
    fn threads(&self) -> usize {
        (self.o.threads / self.lanes).max(1)
    }

    /// What the log calls a job.
    fn label(&self, job: &Job) -> String {
        match job {
            Job::Train(run, k) => format!(
                "stage {}, {} seed {}",
                if *run == TrainRun::Ap { 3 } else { 1 },
                run.dir().to_uppercase(),
                self.seeds.seed(*k)
            ),
            Job::Policy(Policy::Learned) => "stage 2, the policy".into(),
            Job::Policy(Policy::Untrained) => "stage 2, the untrained policy (update 0)".into(),
            Job::Rollout(split, Policy::Learned) => {
                format!("rollouts of the policy ({})", split.name())
            }
            Job::Rollout(split, Policy::Untrained) => {
                format!("rollouts of the untrained policy ({})", split.name())
            }
            Job::Predict(p, row) => format!("predictions {} ({})", row.name(), p.out.display()),
        }
    }

    /// Step 4: every training run, the rollouts and the predictions as one graph of jobs,
    /// `lanes` at a time, each starting when what it reads is made: PP → SP (from the same
    /// seed's PP) → AP, the policy after the first seed's SP, the rollouts after the policy,
    /// AP after the val and train rollouts, each predictions table after its model (and the
    /// test rollout for the active rows); then `rows.json`. The list order is the priority: the
    /// first seed's chain to the policy and the rollouts first, the other seeds beside it.
    /// Every job is skipped when its outputs exist (a finished run, a rollout naming the
    /// current policy, a predictions table), so a killed run resumes where it stopped.
    fn jobs(&self) -> Result<String> {
        let n = self.seeds.n;
        let stage1 = |nodes: &mut Vec<Node<Job>>, k: usize| {
            let pp = add(nodes, Job::Train(TrainRun::Pp, k), vec![]);
            let sp_after = if self.sp_from_pp() { vec![pp] } else { vec![] };
            (pp, add(nodes, Job::Train(TrainRun::Sp, k), sp_after))
        };
        let mut nodes = Vec::new();
        let mut pp_sp = vec![stage1(&mut nodes, 0)];
        let policy = add(&mut nodes, Job::Policy(Policy::Learned), vec![pp_sp[0].1]);
        let [val_roll, train_roll, test_roll] =
            [Split::Val, Split::Train, Split::Test].map(|split| {
                add(
                    &mut nodes,
                    Job::Rollout(split, Policy::Learned),
                    vec![policy],
                )
            });
        let untrained = add(&mut nodes, Job::Policy(Policy::Untrained), vec![pp_sp[0].1]);
        let untrained_roll = add(
            &mut nodes,
            Job::Rollout(Split::Test, Policy::Untrained),
            vec![untrained],
        );
        for k in 1..n {
            pp_sp.push(stage1(&mut nodes, k));
        }
        let ap: Vec<usize> = (0..n)
            .map(|k| {
                let after = vec![pp_sp[k].1, val_roll, train_roll];
                add(&mut nodes, Job::Train(TrainRun::Ap, k), after)
            })
            .collect();
        let Predictions {
            rows,
            oracle_rows,
            jobs: predictions,
            untrained: (untrained_tables, untrained_jobs),
        } = self.predictions();
        let first_prediction = nodes.len();
        for (k, p) in untrained_jobs {
            let after = vec![pp_sp[k].1, untrained_roll];
            add(&mut nodes, Job::Predict(Box::new(p), RowName::SpAp), after);
        }
        for (k, row, p) in predictions {
            let mut after = vec![match row.train_run() {
                TrainRun::Pp => pp_sp[k].0,
                TrainRun::Sp => pp_sp[k].1,
                TrainRun::Ap => ap[k],
            }];
            if p.paths == Paths::Active {
                after.push(test_roll);
            }
            add(&mut nodes, Job::Predict(Box::new(p), row), after);
        }
        tracing::info!(
            "[5/{STEPS}] {} jobs, {} at a time with {} thread(s) each",
            nodes.len(),
            self.lanes,
            self.threads()
        );
        // Every job sets its own thread's libtorch thread count from its options' `threads`.
        let results = run_graph(&nodes, self.lanes, |job| {
            let label = self.label(job);
            tracing::info!("[5/{STEPS}] {label}");
            let started = Instant::now();
            let how = self.job(job).with_context(|| format!("step 4, {label}"))?;
            tracing::info!(
                "[5/{STEPS}] {label}: {how} in {:.1} s",
                started.elapsed().as_secs_f64()
            );
            Ok::<_, anyhow::Error>(how)
        });
        let mut ran = 0;
        for r in results {
            match r {
                Some(Ok(how)) => ran += usize::from(how != "kept"),
                Some(Err(e)) => return Err(e),
                None => {}
            }
        }
        let predicted = nodes.len() - first_prediction;
        let reward =
            Some(evr_trainer::policy::config::PolicyConfig::load(self.o.policy_config())?.reward);
        write_run(
            &self.o.out,
            &RunFile {
                data: Some(".".into()),
                rollout: Some(Path::new("rollouts").join(Split::Test.name())),
                rows,
                pairs: None,
                bootstrap: Default::default(),
                reward,
                untrained: Some(evr_evaluator::run::Tables::Seeds(untrained_tables)),
            },
        )?;
        if let Some(rows) = oracle_rows {
            write_run(
                &self.o.out.join(ORACLE_DIR),
                &RunFile {
                    data: Some("..".into()),
                    rollout: Some(Path::new("..").join("rollouts").join(Split::Test.name())),
                    rows,
                    pairs: None,
                    bootstrap: Default::default(),
                    reward,
                    untrained: None,
                },
            )?;
        }
        Ok(format!(
            "{ran} of {} jobs ran; {predicted} predictions tables made",
            nodes.len()
        ))
    }

    /// Runs one job; says "kept" when its outputs were there.
    fn job(&self, job: &Job) -> Result<String> {
        match job {
            Job::Train(run, k) => self.perception(*run, *k),
            Job::Policy(p) => self.policy(*p),
            Job::Rollout(split, p) => self.rollout(*split, *p),
            Job::Predict(p, _) => {
                predict(p)?;
                Ok("predicted".into())
            }
        }
    }

    /// Trains (or resumes, or keeps) the perception run of seed `k`. PP starts from stage 0's
    /// trunk (if any, else from random weights); SP where the config says: from the same
    /// seed's PP model, or from where PP starts; AP from the seed's SP.
    fn perception(&self, run: TrainRun, k: usize) -> Result<String> {
        let (o, data) = (self.o, &self.o.out);
        let (stage, train_dir, val_dir, from) = match run {
            TrainRun::Pp => (Stage::One, data.clone(), data.clone(), None),
            TrainRun::Sp => {
                let from = self
                    .sp_from_pp()
                    .then(|| o.seed_run(TrainRun::Pp, &self.seeds, k));
                (Stage::One, data.clone(), data.clone(), from)
            }
            TrainRun::Ap => (
                Stage::Three,
                o.rollout_dir(Split::Train),
                o.rollout_dir(Split::Val),
                Some(o.seed_run(TrainRun::Sp, &self.seeds, k)),
            ),
        };
        Ok(train_step(&TrainOptions {
            stage,
            paths: run.paths(),
            data: train_dir,
            val_data: val_dir,
            config: o.model_config(),
            out: o.seed_run(run, &self.seeds, k),
            weights: if run == TrainRun::Ap || from.is_some() {
                None
            } else {
                self.backbone.clone()
            },
            from,
            device: o.device,
            precision: o.precision,
            threads: self.threads(),
            seed: self.seeds.seed(k),
            epochs: None,
            train_instances: None,
            val_instances: None,
            checkpoint_every: 25,
            stop_after: None,
            no_c4_cache: false,
        })?
        .into())
    }

    /// Stage 2: the policy, once, against the first seed's SP model; the untrained one is the
    /// same run stopped at update 0 (its start, validated once).
    fn policy(&self, which: Policy) -> Result<String> {
        let o = self.o;
        let policy_dir = o.run(which.dir());
        let run = RunDir::at(&policy_dir);
        if run.is_finished() {
            return Ok("kept".into());
        }
        if run.is_started() {
            reinforce::resume(&policy_dir, false)?;
            return Ok("resumed".into());
        }
        reinforce::train(
            &PolicyTrainOptions {
                perception: o.run(TrainRun::Sp.dir()),
                data: o.out.clone(),
                config: o.policy_config(),
                out: policy_dir,
                device: o.device,
                precision: o.precision,
                threads: self.threads(),
                workers: self.threads(),
                backend: o.renderer.backend,
                adapter: o.renderer.adapter_filter.clone(),
                seed: self.seeds.first,
                updates: (which == Policy::Untrained).then_some(0),
                train_instances: None,
                val_instances: None,
                checkpoint_every: 10,
                stop_after: None,
            },
            false,
        )?;
        Ok("trained".into())
    }

    /// A policy's paths for every instance of `split` (kept when the rollout's manifest
    /// names the current policy).
    fn rollout(&self, split: Split, which: Policy) -> Result<String> {
        let o = self.o;
        let policy_dir = o.run(which.dir());
        let policy_sha = sha256_file(&RunDir::checkpoint_named(&policy_dir))?;
        let dir = o.out.join("rollouts").join(which.rollout(split));
        let current = Manifest::load_dir(&dir)
            .ok()
            .and_then(|m| m.rollout)
            .is_some_and(|r| r.policy_sha256 == policy_sha);
        if current {
            return Ok("kept".into());
        }
        rollout(&RolloutOptions {
            policy: policy_dir.clone(),
            data: o.out.clone(),
            split,
            out: dir.clone(),
            device: o.device,
            precision: o.precision,
            threads: self.threads(),
            workers: self.threads(),
            renderer: o.renderer.clone(),
            instances: None,
        })?;
        evr_evaluator::card::write(&dir)?;
        Ok("rendered".into())
    }

    /// Every row's predictions table per seed that is not there yet (seed k, row, options),
    /// the rows of `rows.json` and, for the aligned fusion, of the oracle's `rows.json` (the
    /// moving rows predicted at the true depth into `oracle/`, the others shared). The rows,
    /// their models and views are the evaluator's (`RowName::def`); the active paths are the
    /// policy's, in its test rollout.
    fn predictions(&self) -> Predictions {
        let (o, data) = (self.o, &self.o.out);
        let test_roll = o.rollout_dir(Split::Test);
        let mut rows = Vec::new();
        let mut oracle_rows = Vec::new();
        let mut jobs = Vec::new();
        for row in RowName::ALL {
            let paths = row.test_paths();
            let dir = if paths == Paths::Active {
                &test_roll
            } else {
                data
            };
            let replicate = row.replicated();
            let name = stem(Split::Test, paths, replicate);
            let mut tables = Vec::new();
            let mut oracle_tables = Vec::new();
            for k in 0..self.seeds.n {
                let folder = self.seeds.predictions(k).join(row.predictions_dir());
                let file = format!("{name}-00000.parquet");
                let job = |out: PathBuf, oracle_depth: bool| {
                    let view = (paths, replicate, oracle_depth);
                    self.predict_job(o.seed_run(row.train_run(), &self.seeds, k), dir, view, out)
                };
                jobs.extend(job(data.join(&folder), false).map(|p| (k, row, p)));
                if self.oracle && row.moves() {
                    let out = data.join(ORACLE_DIR).join(&folder);
                    jobs.extend(job(out, true).map(|p| (k, row, p)));
                    oracle_tables.push(folder.join(&file));
                } else {
                    oracle_tables.push(Path::new("..").join(&folder).join(&file));
                }
                tables.push(folder.join(file));
            }
            rows.push(RunRow::seeds(row, tables));
            oracle_rows.push(RunRow::seeds(row, oracle_tables));
        }
        Predictions {
            rows,
            oracle_rows: self.oracle.then_some(oracle_rows),
            jobs,
            untrained: self.untrained_predictions(),
        }
    }

    /// The test predictions of `model` on `data`'s episodes of `view` (paths, PP* replication,
    /// oracle depth) into `out`; None when they are there already.
    fn predict_job(
        &self,
        model: PathBuf,
        data: &Path,
        view: (Paths, bool, bool),
        out: PathBuf,
    ) -> Option<PredictOptions> {
        let (paths, replicate_first, oracle_depth) = view;
        let name = stem(Split::Test, paths, replicate_first);
        let done = out.join(format!("{name}.json")).is_file()
            && out.join(format!("{name}-00000.parquet")).is_file();
        (!done).then(|| PredictOptions {
            model,
            data: data.to_path_buf(),
            split: Split::Test,
            paths,
            replicate_first,
            out,
            device: self.o.device,
            precision: self.o.precision,
            threads: self.threads(),
            batch: 8,
            instances: None,
            oracle_depth,
        })
    }

    /// The SP model of each seed on the untrained policy's test paths
    /// (`predictions[-seed<s>]/untrained-sp-ap/`): the tables and the jobs not done yet.
    fn untrained_predictions(&self) -> (Vec<PathBuf>, Vec<(usize, PredictOptions)>) {
        let (o, data) = (self.o, &self.o.out);
        let name = stem(Split::Test, Paths::Active, false);
        let file = format!("{name}-00000.parquet");
        let mut tables = Vec::new();
        let mut jobs = Vec::new();
        for k in 0..self.seeds.n {
            let folder = self.seeds.predictions(k).join("untrained-sp-ap");
            let out = data.join(&folder);
            let roll = o
                .out
                .join("rollouts")
                .join(Policy::Untrained.rollout(Split::Test));
            let model = o.seed_run(TrainRun::Sp, &self.seeds, k);
            let view = (Paths::Active, false, false);
            if let Some(p) = self.predict_job(model, &roll, view, out) {
                jobs.push((k, p));
            }
            tables.push(folder.join(&file));
        }
        (tables, jobs)
    }
}

/// Appends a job waiting for `after` to the graph; returns its index.
fn add(nodes: &mut Vec<Node<Job>>, item: Job, after: Vec<usize>) -> usize {
    nodes.push(Node { item, after });
    nodes.len() - 1
}

/// Trains a perception run, resumes an unfinished one, or keeps a finished one.
fn train_step(opts: &TrainOptions) -> Result<&'static str> {
    let run = RunDir::at(&opts.out);
    if run.is_finished() {
        return Ok("kept");
    }
    if run.is_started() {
        train::resume(&opts.out, false)?;
        return Ok("resumed");
    }
    train::train(opts, false)?;
    Ok("trained")
}
