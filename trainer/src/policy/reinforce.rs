//! Stage 2 (paper §4.2): REINFORCE of the policy against the live environment, the perception
//! frozen, with RMSProp: [`Reinforce`] is the [`crate::learner`]'s task (a round is `val_every`
//! updates; the initial policy is validated first). Its run directory (`RunDir`) adds
//! `references.json` (the val reward of a random policy and of the shortest paths, computed
//! once).
//!
//! The return is undiscounted reward-to-go G_t = Σ_{k≥t} R_k (which telescopes to r_T − r_{t−1});
//! the loss is −mean_n Σ_t (G_t − b_t)·log π(a_t) − β·mean H(π). Update u draws its episodes from
//! a per-epoch permutation of the training instances and its actions from a stream derived from
//! (seed, u), so `--resume` continues to the same weights as an uninterrupted run.
use super::config::{Baseline, PolicyConfig};
use super::env::{EnvOptions, VecEnv};
use super::net::PolicyNet;
use super::{Chooser, Played, play, shortest_actions};
use crate::data::read_instances;
use crate::device::DeviceSpec;
use crate::learner::{self, Schedule, Task};
use crate::precision::Precision;
use crate::predict::load_model;
use crate::train::checkpoint::{self, OptimizerState, Position};
use crate::train::early_stop::EarlyStop;
use crate::train::rmsprop::RmsProp;
use crate::{Error, Result};
use evr_core::actions::Action;
use evr_core::profile::Split;
use evr_core::rng::Rng;
use evr_core::run::{self as run_dir, MetricsLine, PolicyUpdate, PolicyVal, RunDir};
use evr_core::shards::InstanceRecord;
use evr_generator::render::{Backend, RendererOptions};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

pub use evr_core::actions::REPORTED_STEPS;

/// Everything a stage-2 run is started with; stored as `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyTrainOptions {
    /// The frozen perception: a stage-1 checkpoint or run directory.
    pub perception: PathBuf,
    /// Dataset directory (train and val instance tables; houses come from its profile).
    pub data: PathBuf,
    /// Policy config JSON.
    pub config: PathBuf,
    /// Run directory.
    pub out: PathBuf,
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: DeviceSpec,
    /// Forward passes of the perception in fp32 or bf16 autocast (`--precision`).
    #[serde(default)]
    pub precision: Precision,
    /// libtorch intra-op threads (0: libtorch's default).
    pub threads: usize,
    /// Render workers, each with its own device.
    pub workers: usize,
    /// Render backend (`vulkan`, `gl`, `auto`).
    pub backend: Backend,
    /// Adapter name filter.
    pub adapter: Option<String>,
    /// Seed of the initialisation, the episode order and the sampled actions.
    pub seed: u64,
    /// Updates (default: the config's).
    pub updates: Option<u64>,
    /// Train on the first N training instances only.
    pub train_instances: Option<usize>,
    /// Validate on the first N val instances only.
    pub val_instances: Option<usize>,
    /// Write `last.safetensors` every this many updates.
    pub checkpoint_every: u64,
    /// Stop (with a checkpoint) after this many updates in all: a planned interruption.
    pub stop_after: Option<u64>,
}

impl PolicyTrainOptions {
    /// The renderer selection.
    pub fn renderer(&self) -> Result<RendererOptions> {
        Ok(RendererOptions {
            backend: self.backend,
            adapter_filter: self.adapter.clone(),
        })
    }
}

/// Mean val results of one way of choosing actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyEval {
    /// Episodes.
    pub episodes: usize,
    /// Mean Σ_t R_t = r_T − r_0.
    pub reward: f64,
    /// Mean r_T.
    pub final_reward: f64,
    /// Clss-Acc, ABox-IoU, AMask-IoU after step T.
    pub class_acc: f64,
    /// ABox-IoU after step T.
    pub box_iou: f64,
    /// AMask-IoU after step T.
    pub mask_iou: f64,
    /// Fraction of each action (in `Action::ALL` order) at the steps of [`REPORTED_STEPS`].
    pub action_distribution: Vec<[f64; Action::COUNT]>,
    /// Fraction of blocked moves over all steps.
    pub collision_rate: f64,
}

/// The references a policy is compared with on val (`references.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct References {
    /// Uniformly random actions (seeded).
    pub random: PolicyEval,
    /// The instances' shortest paths.
    pub shortest: PolicyEval,
}

/// The JSON line a stage-2 run ends with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicyTrainReport {
    /// Run directory.
    pub run_dir: PathBuf,
    /// Always 2.
    pub stage: u8,
    /// Updates done.
    pub updates: u64,
    /// Whether all updates ran.
    pub finished: bool,
    /// Update of the best val reward.
    pub best_update: u64,
    /// Mean val reward of the best policy (greedy).
    pub val_reward: f64,
    /// Mean val reward of a uniformly random policy.
    pub val_reward_random: f64,
    /// Mean val reward of the shortest paths.
    pub val_reward_shortest: f64,
    /// The best policy on val in full.
    pub val: Option<PolicyEval>,
    /// The references in full.
    pub references: References,
    /// Training instances.
    pub train_instances: usize,
    /// Val instances.
    pub val_instances: usize,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
}

/// RMSProp plus the EMA baseline: everything of stage 2 that a checkpoint must restore.
struct Optim {
    rms: RmsProp,
    /// Per-step EMA of the return [T], and whether it has been initialised.
    ema: Tensor,
    ema_set: bool,
}

const OPTIM_PREFIX: &str = "reinforce.";

impl OptimizerState for Optim {
    fn prefix(&self) -> &'static str {
        OPTIM_PREFIX
    }

    fn state(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = self
            .rms
            .state()
            .into_iter()
            .map(|(k, t)| (format!("{OPTIM_PREFIX}{k}"), t))
            .collect();
        v.push((
            format!("{OPTIM_PREFIX}baseline_ema"),
            self.ema.shallow_clone(),
        ));
        v.push((
            format!("{OPTIM_PREFIX}baseline_set"),
            Tensor::from_slice(&[i64::from(self.ema_set)]),
        ));
        v
    }

    fn load_state(&mut self, tensors: &HashMap<String, Tensor>) -> Result<()> {
        let inner: HashMap<String, Tensor> = tensors
            .iter()
            .filter_map(|(k, t)| {
                Some((k.strip_prefix(OPTIM_PREFIX)?.to_string(), t.shallow_clone()))
            })
            .collect();
        self.rms.load_state(&inner)?;
        let get = |k: &str| {
            inner
                .get(k)
                .ok_or_else(|| Error::Checkpoint(format!("no `{OPTIM_PREFIX}{k}`")))
        };
        self.ema = get("baseline_ema")?.copy();
        self.ema_set = get("baseline_set")?.int64_value(&[0]) != 0;
        Ok(())
    }
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Data {
        path: path.into(),
        message: e.to_string(),
    }
}

/// Starts a stage-2 run in `opts.out` (which must not hold one already).
pub fn train(opts: &PolicyTrainOptions, progress: bool) -> Result<PolicyTrainReport> {
    let cfg = PolicyConfig::load(&opts.config)?;
    // A device that cannot start leaves no run behind (a rerun would be refused).
    opts.device.device()?;
    let run = RunDir::create(&opts.out, opts, &cfg)?;
    let report = fit(opts, cfg, &run, false, progress)?;
    if report.finished {
        run.write_report(&report)?;
    }
    Ok(report)
}

/// Continues the stage-2 run in `dir` from its last checkpoint.
pub fn resume(dir: &Path, progress: bool) -> Result<PolicyTrainReport> {
    let run = RunDir::at(dir);
    let opts = read_run(dir)?;
    let cfg = PolicyConfig::load(run.config_file())?;
    let report = fit(&opts, cfg, &run, true, progress)?;
    if report.finished {
        run.write_report(&report)?;
    }
    Ok(report)
}

/// The options of the stage-2 run in `dir` (its `run.json`).
pub fn read_run(dir: &Path) -> Result<PolicyTrainOptions> {
    Ok(RunDir::at(dir).options()?)
}

/// Whether `dir` holds a stage-2 run (its `run.json` names a perception).
pub fn is_policy_run(dir: &Path) -> bool {
    read_run(dir).is_ok()
}

/// Builds the environment of a run: the dataset's profile, the frozen perception.
pub fn build_env(
    data: &Path,
    perception: &Path,
    cfg: &PolicyConfig,
    workers: usize,
    renderer: RendererOptions,
    device: Device,
    precision: Precision,
) -> Result<VecEnv> {
    let profile = evr_core::shards::Manifest::load_dir(data)?.profile;
    let (vs, model, _) = load_model(perception, device, precision)?;
    VecEnv::new(
        EnvOptions {
            profile,
            workers,
            renderer,
            device,
            precision,
            policy_input: cfg.input,
            reward: cfg.reward,
        },
        &vs,
        model.config(),
    )
}

/// Fixed paths for a chunk of instances, or None to let the policy choose greedily.
pub type PathSource<'a> =
    dyn FnMut(&mut VecEnv, &[InstanceRecord]) -> Result<Option<Vec<Vec<Action>>>> + 'a;

/// Scores a way of choosing actions on `instances`, `envs` episodes at a time.
pub fn evaluate(
    env: &mut VecEnv,
    net: Option<&PolicyNet>,
    instances: &[InstanceRecord],
    envs: usize,
    how: &mut PathSource,
    device: Device,
) -> Result<PolicyEval> {
    let mut all: Vec<Played> = Vec::new();
    for chunk in instances.chunks(envs.max(1)) {
        let played = match how(env, chunk)? {
            Some(paths) => play(env, None, chunk, Chooser::Given(&paths), false, device)?,
            None => play(env, net, chunk, Chooser::Greedy, false, device)?,
        };
        all.push(played);
    }
    Ok(summarise(&all, env.steps()))
}

fn summarise(all: &[Played], t_max: usize) -> PolicyEval {
    let mut e = PolicyEval {
        episodes: 0,
        reward: 0.0,
        final_reward: 0.0,
        class_acc: 0.0,
        box_iou: 0.0,
        mask_iou: 0.0,
        action_distribution: vec![[0.0; Action::COUNT]; REPORTED_STEPS.len()],
        collision_rate: 0.0,
    };
    let mut collisions = 0usize;
    for p in all {
        for (i, r) in p.episode_rewards().into_iter().enumerate() {
            e.episodes += 1;
            e.reward += r;
            let last = p.scores[i][t_max.min(p.scores[i].len() - 1)];
            e.final_reward += last.reward;
            e.class_acc += f64::from(u8::from(last.correct));
            e.box_iou += f64::from(last.box_iou);
            e.mask_iou += f64::from(last.mask_iou);
            collisions += p.collided[i].iter().filter(|&&c| c).count();
            for (k, &s) in REPORTED_STEPS.iter().enumerate() {
                if let Some(a) = p.actions[i].get(s - 1) {
                    e.action_distribution[k][a.index() as usize] += 1.0;
                }
            }
        }
    }
    let n = e.episodes.max(1) as f64;
    for v in [
        &mut e.reward,
        &mut e.final_reward,
        &mut e.class_acc,
        &mut e.box_iou,
        &mut e.mask_iou,
    ] {
        *v /= n;
    }
    for d in &mut e.action_distribution {
        for v in d.iter_mut() {
            *v /= n;
        }
    }
    e.collision_rate = collisions as f64 / (n * t_max.max(1) as f64);
    e
}

/// The val reward of uniformly random actions (seeded) and of the shortest paths.
fn references(
    env: &mut VecEnv,
    val: &[InstanceRecord],
    envs: usize,
    seed: u64,
    device: Device,
) -> Result<References> {
    let mut rng = Rng::derived(seed, "policy-random-reference", 0);
    let t_max = env.steps();
    let random = evaluate(
        env,
        None,
        val,
        envs,
        &mut |_, chunk| {
            Ok(Some(
                chunk
                    .iter()
                    .map(|_| {
                        (0..t_max)
                            .map(|_| Action::ALL[rng.below(Action::COUNT)])
                            .collect()
                    })
                    .collect(),
            ))
        },
        device,
    )?;
    let shortest = evaluate(
        env,
        None,
        val,
        envs,
        &mut |env, chunk| Ok(Some(shortest_actions(env, chunk)?)),
        device,
    )?;
    Ok(References { random, shortest })
}

/// Stage 2 as the learner's task: one REINFORCE update per step, a validation of the greedy
/// policy every `val_every` updates and at the end.
struct Reinforce<'a> {
    opts: &'a PolicyTrainOptions,
    cfg: PolicyConfig,
    env: VecEnv,
    net: PolicyNet,
    vs: nn::VarStore,
    optim: Optim,
    device: Device,
    train_set: Vec<InstanceRecord>,
    val_set: Vec<InstanceRecord>,
    refs: References,
    updates: u64,
    /// Updates per pass over the training instances.
    per_epoch: u64,
    /// Instances per update (each played `samples_per_instance` times).
    per_update: usize,
    /// The episode order of a pass: (pass, permutation of the training instances).
    order: (u64, Vec<usize>),
}

impl Task for Reinforce<'_> {
    type Val = PolicyEval;

    fn vars(&self) -> &nn::VarStore {
        &self.vs
    }

    fn optimizer(&self) -> &dyn OptimizerState {
        &self.optim
    }

    fn state_mut(&mut self) -> (&nn::VarStore, &mut dyn OptimizerState) {
        (&self.vs, &mut self.optim)
    }

    fn total_steps(&self) -> u64 {
        self.updates
    }

    fn done(&self, pos: &Position) -> bool {
        pos.step >= self.updates
    }

    fn train_step(&mut self, pos: &mut Position) -> Result<(MetricsLine, String)> {
        let t0 = Instant::now();
        let tc = &self.cfg.training;
        let device = self.device;
        let t_max = self.env.steps();
        let k_samples = tc.samples_per_instance.max(1);
        let epoch = pos.step / self.per_epoch;
        if self.order.0 != epoch {
            let mut idx: Vec<usize> = (0..self.train_set.len()).collect();
            Rng::derived(self.opts.seed, "policy-order", epoch).shuffle(&mut idx);
            self.order = (epoch, idx);
        }
        let k = (pos.step % self.per_epoch) as usize * self.per_update;
        let batch: Vec<InstanceRecord> = self.order.1[k..k + self.per_update]
            .iter()
            .flat_map(|&i| std::iter::repeat_n(&self.train_set[i], k_samples))
            .cloned()
            .collect();
        let mut rng = Rng::derived(self.opts.seed, "policy-actions", pos.step);
        let played = play(
            &mut self.env,
            Some(&self.net),
            &batch,
            Chooser::Sample(&mut rng),
            true,
            device,
        )?;

        // Reward-to-go G[n][t] and the baseline b[t].
        let n = batch.len();
        let mut g = vec![vec![0f64; t_max]; n];
        for (i, r) in played.rewards.iter().enumerate() {
            let mut acc = 0.0;
            for t in (0..t_max).rev() {
                acc += r[t];
                g[i][t] = acc;
            }
        }
        let mean: Vec<f64> = (0..t_max)
            .map(|t| g.iter().map(|gi| gi[t]).sum::<f64>() / n as f64)
            .collect();
        // b[n][t]: per episode, since the leave-one-out baseline differs per sample.
        let shared = |b: Vec<f64>| vec![b; n];
        let optim = &mut self.optim;
        let base: Vec<Vec<f64>> = match tc.baseline {
            Baseline::None => shared(vec![0.0; t_max]),
            Baseline::BatchMean => shared(mean.clone()),
            Baseline::LeaveOneOut => leave_one_out(&g, k_samples),
            Baseline::Ema => shared({
                let b = if optim.ema_set {
                    Vec::<f64>::try_from(&optim.ema)?
                } else {
                    mean.clone()
                };
                let d = tc.baseline_decay;
                let next: Vec<f64> = b
                    .iter()
                    .zip(&mean)
                    .map(|(o, m)| d * o + (1.0 - d) * m)
                    .collect();
                optim.ema = Tensor::from_slice(&next);
                optim.ema_set = true;
                b
            }),
        };
        let mut adv = Vec::with_capacity(t_max * n);
        for t in 0..t_max {
            adv.extend((0..n).map(|i| (g[i][t] - base[i][t]) as f32));
        }
        let adv = Tensor::from_slice(&adv)
            .view([t_max as i64, n as i64])
            .to_device(device);
        let logp = Tensor::stack(&played.log_probs, 0);
        let entropy = Tensor::stack(&played.entropy, 0).mean(Kind::Float);
        let loss = policy_loss(&logp, &adv, &entropy, tc.entropy);
        optim.rms.zero_grad();
        loss.backward();
        let grad_norm = optim.rms.clip_grad_norm(tc.grad_clip_norm);
        optim.rms.step(tc.lr);
        pos.step += 1;
        pos.epoch = pos.step / self.per_epoch;
        pos.batch = pos.step % self.per_epoch;

        let ep = played.episode_rewards();
        let mut actions = [0u64; Action::COUNT];
        for a in played.actions.iter().flatten() {
            actions[a.index() as usize] += 1;
        }
        let reward = ep.iter().sum::<f64>() / n as f64;
        let line = MetricsLine::PolicyTrain(PolicyUpdate {
            step: pos.step,
            epoch,
            lr: tc.lr,
            reward,
            final_reward: played.scores.iter().map(|s| s[t_max].reward).sum::<f64>() / n as f64,
            loss: loss.double_value(&[]),
            entropy: entropy.double_value(&[]),
            grad_norm,
            actions,
            step_seconds: t0.elapsed().as_secs_f64(),
        });
        Ok((line, format!("reward {reward:+.2}")))
    }

    fn round_ends(&self, pos: &Position) -> bool {
        pos.step % self.cfg.training.val_every == 0 || pos.step == self.updates
    }

    fn validate(&mut self) -> Result<PolicyEval> {
        let Reinforce {
            env, net, val_set, ..
        } = self;
        greedy_on_val(env, net, val_set, self.cfg.training.envs, self.device)
    }

    fn score(&self, val: &PolicyEval) -> f64 {
        val.reward
    }

    fn val_line(&self, pos: &Position, val: &PolicyEval, improved: bool) -> MetricsLine {
        MetricsLine::PolicyVal(PolicyVal {
            step: pos.step,
            reward: val.reward,
            final_reward: val.final_reward,
            class_acc: val.class_acc,
            box_iou: val.box_iou,
            mask_iou: val.mask_iou,
            collision_rate: val.collision_rate,
            action_distribution: val.action_distribution.clone(),
            best: improved,
            random_reward: self.refs.random.reward,
            shortest_reward: self.refs.shortest.reward,
        })
    }

    fn rescore(&mut self, best: &Path) -> Result<PolicyEval> {
        let vs = nn::VarStore::new(self.device);
        let net = crate::init::with_generator(None, || PolicyNet::new(&vs, &self.cfg))?;
        checkpoint::load(best, &vs, None)?;
        let envs = self.cfg.training.envs;
        greedy_on_val(&mut self.env, &net, &self.val_set, envs, self.device)
    }
}

/// The greedy policy `net` scored on the val instances (a validation round).
fn greedy_on_val(
    env: &mut VecEnv,
    net: &PolicyNet,
    val: &[InstanceRecord],
    envs: usize,
    device: Device,
) -> Result<PolicyEval> {
    evaluate(env, Some(net), val, envs, &mut |_, _| Ok(None), device)
}

/// Builds stage 2's task (the instances, the environment, the policy, its optimiser, the
/// references) and fits it.
fn fit(
    opts: &PolicyTrainOptions,
    cfg: PolicyConfig,
    run: &RunDir,
    resume: bool,
    progress: bool,
) -> Result<PolicyTrainReport> {
    let started = Instant::now();
    let device = opts.device.device()?;
    if opts.threads > 0 {
        tch::set_num_threads(opts.threads as i32);
    }
    let tc = cfg.training.clone();
    let updates = opts.updates.unwrap_or(tc.updates);
    let (_, mut train_set) = read_instances(&opts.data, Split::Train)?;
    let (_, mut val_set) = read_instances(&opts.data, Split::Val)?;
    if let Some(n) = opts.train_instances {
        train_set.truncate(n);
    }
    if let Some(n) = opts.val_instances {
        val_set.truncate(n);
    }
    // Each update plays `envs` episodes: `envs / samples_per_instance` instances, each
    // `samples_per_instance` times side by side.
    let k_samples = tc.samples_per_instance.max(1);
    let per_update = tc.envs / k_samples;
    let per_epoch = (train_set.len() / per_update.max(1)) as u64;
    if per_epoch == 0 || val_set.is_empty() {
        return Err(io_err(
            &opts.data,
            format!(
                "{} train instances (fewer than one update of {}) or no val instances",
                train_set.len(),
                tc.envs
            ),
        ));
    }
    let mut env = build_env(
        &opts.data,
        &opts.perception,
        &cfg,
        opts.workers,
        opts.renderer()?,
        device,
        opts.precision,
    )?;
    let t_max = env.steps();

    let vs = nn::VarStore::new(device);
    let net = crate::init::with_generator(Some(opts.seed), || PolicyNet::new(&vs, &cfg))?;
    let optim = Optim {
        rms: RmsProp::new(&vs, tc.alpha, tc.eps),
        ema: Tensor::zeros([t_max as i64], (Kind::Double, Device::Cpu)),
        ema_set: false,
    };

    let refs_path = run.references_file();
    let refs: References = match run_dir::read_json(&refs_path, "") {
        Ok(r) => r,
        Err(_) => {
            let r = references(&mut env, &val_set, tc.envs, opts.seed, device)?;
            run_dir::write_json(&refs_path, &r)?;
            r
        }
    };
    tracing::info!(
        random = refs.random.reward,
        shortest = refs.shortest.reward,
        "val reward of the references"
    );
    let schedule = Schedule {
        checkpoint_every: opts.checkpoint_every,
        stop_after: opts.stop_after,
        early: EarlyStop {
            patience: None,
            min_epochs: 0,
        },
        validate_first: true,
        progress,
    };
    let mut task = Reinforce {
        opts,
        cfg,
        env,
        net,
        vs,
        optim,
        device,
        train_set,
        val_set,
        refs,
        updates,
        per_epoch,
        per_update,
        order: (u64::MAX, Vec::new()),
    };
    let fitted = learner::fit(&mut task, run, resume, &schedule)?;
    let refs = task.refs;
    Ok(PolicyTrainReport {
        run_dir: opts.out.clone(),
        stage: 2,
        updates: fitted.pos.step,
        finished: fitted.finished,
        best_update: fitted.pos.best_step.unwrap_or(0),
        val_reward: fitted.best.as_ref().map_or(f64::NAN, |v| v.reward),
        val_reward_random: refs.random.reward,
        val_reward_shortest: refs.shortest.reward,
        val: fitted.best,
        train_instances: task.train_set.len(),
        val_instances: task.val_set.len(),
        references: refs,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// REINFORCE's loss for one update: −Σ_t,n A[t][n] log π(a[t][n]) / N, minus `entropy_coef`
/// times the mean entropy. `logp` and `adv` are [T, N] (the advantage a constant).
fn policy_loss(logp: &Tensor, adv: &Tensor, entropy: &Tensor, entropy_coef: f64) -> Tensor {
    let n = logp.size().last().copied().unwrap_or(1).max(1);
    let pg = -(logp * adv).sum(Kind::Float) / n as f64;
    pg - entropy * entropy_coef
}

/// The leave-one-out baseline b[n][t] of returns `g` [n][t] whose rows come in groups of `k`
/// samples of one instance: the mean of the group's other rows at each step.
fn leave_one_out(g: &[Vec<f64>], k: usize) -> Vec<Vec<f64>> {
    let k = k.max(2);
    g.iter()
        .enumerate()
        .map(|(i, gi)| {
            let group = &g[(i / k) * k..((i / k + 1) * k).min(g.len())];
            let others = (group.len() - 1).max(1) as f64;
            gi.iter()
                .enumerate()
                .map(|(t, git)| (group.iter().map(|gj| gj[t]).sum::<f64>() - git) / others)
                .collect()
        })
        .collect()
}

/// Loads a trained policy (a checkpoint, or a run directory's best) with its run's options.
pub fn load_policy(
    policy: &Path,
    device: Device,
) -> Result<(nn::VarStore, PolicyNet, PathBuf, PolicyTrainOptions)> {
    let t = checkpoint::load_trained(policy, device, |p| PolicyConfig::load(p), PolicyNet::new)?;
    let run = read_run(t.run.root())?;
    Ok((t.vs, t.net, t.checkpoint, run))
}

#[cfg(test)]
mod tests {
    use super::super::net::ACTIONS;
    use super::*;

    /// The update's direction, on the real policy net and optimiser: with a positive advantage
    /// for one action and negative for the others, every small RMSProp step on [`policy_loss`]
    /// raises that action's probability. This holds on any CPU (a first-order property), where
    /// "30 updates raise the fixture's sampled reward" does not: under SSE4.1 at one thread the
    /// learned fixture policy ended below a frozen one.
    #[test]
    fn an_update_raises_the_probability_of_actions_with_positive_advantage() {
        let cfg = super::super::config::fixture();
        tch::manual_seed(11);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = PolicyNet::new(&vs, &cfg).unwrap();
        let n = 6i64;
        let obs = Tensor::rand(
            [n, 7, cfg.input.height, cfg.input.width],
            (Kind::Float, Device::Cpu),
        );
        let good = 2i64;
        let mut rms = RmsProp::new(&vs, cfg.training.alpha, cfg.training.eps);
        let prob_of_good = || {
            let st = net.init_state(n, Device::Cpu);
            let (logits, _) = net.step(&obs, &st, false).unwrap();
            logits
                .softmax(-1, Kind::Float)
                .select(1, good)
                .mean(Kind::Float)
                .double_value(&[])
        };
        let start = prob_of_good();
        let mut last = start;
        for _ in 0..5 {
            let st = net.init_state(n, Device::Cpu);
            // BatchNorm on its running statistics, so the function stepped is the one measured.
            let (logits, _) = net.step(&obs, &st, false).unwrap();
            // Every action taken once per episode ([actions, episodes], as [T, N]): +1 for
            // `good`, −1/5 for the others, so the advantages sum to 0 as after a baseline (then
            // d/dlogit_a = A_a exactly).
            let logp = logits.log_softmax(-1, Kind::Float).transpose(0, 1);
            let adv = Tensor::from_slice(
                &(0..ACTIONS)
                    .map(|a| {
                        if a == good {
                            1.0f32
                        } else {
                            -1.0 / (ACTIONS - 1) as f32
                        }
                    })
                    .collect::<Vec<_>>(),
            )
            .view([ACTIONS, 1])
            .expand([ACTIONS, n], false);
            let loss = policy_loss(&logp, &adv, &Tensor::from(0.0f32), 0.0);
            rms.zero_grad();
            loss.backward();
            rms.clip_grad_norm(cfg.training.grad_clip_norm);
            // A small step: RMSProp's first steps move every weight by about 10 × lr (its
            // square average starts at 0), far from first order at the fixture's lr.
            rms.step(1e-4);
            let p = prob_of_good();
            assert!(
                p > last,
                "π(good) {last:.4} → {p:.4}: the update went the wrong way"
            );
            last = p;
        }
        assert!(last > start + 0.05, "π(good) only {start:.3} → {last:.3}");
    }

    #[test]
    fn the_leave_one_out_baseline_is_the_mean_of_the_instances_other_samples() {
        // Two instances, two samples each, two steps.
        let g = vec![
            vec![1.0, 10.0],
            vec![3.0, 20.0],
            vec![-5.0, 0.0],
            vec![7.0, 4.0],
        ];
        let b = leave_one_out(&g, 2);
        assert_eq!(
            b,
            vec![
                vec![3.0, 20.0],
                vec![1.0, 10.0],
                vec![7.0, 4.0],
                vec![-5.0, 0.0]
            ]
        );
        // Three samples: the mean of the two others.
        let b = leave_one_out(&g[..3], 3);
        assert_eq!(b[0], vec![-1.0, 10.0]);
        assert_eq!(b[2], vec![2.0, 15.0]);
    }
}
