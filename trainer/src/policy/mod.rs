//! The policy half of the trainer (spec §7, paper §3.2 and §4.2): the live environment
//! ([`env`]), the policy network ([`net`]), stage-2 REINFORCE ([`reinforce`]) and rollouts of the
//! learned policy into shards ([`rollout`]). `docs/training.md` describes the choices.

pub mod config;
pub mod env;
pub mod net;
pub mod reinforce;
pub mod rollout;

use crate::Result;
use env::{Score, VecEnv};
use evr_core::actions::Action;
use evr_core::rng::Rng;
use evr_core::shards::InstanceRecord;
use net::PolicyNet;
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

/// How the actions of [`play`] are chosen.
pub enum Chooser<'a> {
    /// The policy's most probable action (rollouts, validation).
    Greedy,
    /// Sampled from the policy's distribution with this stream (training).
    Sample(&'a mut Rng),
    /// Fixed paths, T actions per episode (the random-policy and shortest-path references,
    /// replay tests).
    Given(&'a [Vec<Action>]),
}

/// What happened in one vector of episodes.
#[derive(Debug)]
pub struct Played {
    /// a_1 … a_T per episode.
    pub actions: Vec<Vec<Action>>,
    /// R_1 … R_T per episode.
    pub rewards: Vec<Vec<f64>>,
    /// Scores after frame 0 and after each step: T + 1 per episode.
    pub scores: Vec<Vec<Score>>,
    /// Collisions per step.
    pub collided: Vec<Vec<bool>>,
    /// log π(a_t) per step, [N] each (with gradients in training); empty without a policy.
    pub log_probs: Vec<Tensor>,
    /// Entropy of π at each step, [N] each; empty without a policy.
    pub entropy: Vec<Tensor>,
    /// Seconds in the policy's forward passes.
    pub policy_s: f64,
}

impl Played {
    /// Σ_t R_t of every episode (= r_T − r_0).
    pub fn episode_rewards(&self) -> Vec<f64> {
        self.rewards.iter().map(|r| r.iter().sum()).collect()
    }
}

/// Runs one episode per instance to T steps. With a policy, `train` selects BatchNorm's batch
/// statistics and keeps the graph for the log-probabilities; otherwise no gradients are kept.
pub fn play(
    env: &mut VecEnv,
    net: Option<&PolicyNet>,
    instances: &[InstanceRecord],
    mut chooser: Chooser,
    train: bool,
    device: Device,
) -> Result<Played> {
    let _guard = (!train).then(tch::no_grad_guard);
    let n = instances.len();
    let t_max = env.steps();
    if let Chooser::Given(paths) = &chooser
        && (paths.len() != n || paths.iter().any(|p| p.len() < t_max))
    {
        return Err(crate::Error::Env(format!(
            "{} given paths for {n} episodes; each needs T = {t_max} actions",
            paths.len()
        )));
    }
    // The policy's forward pass for step t + 1 runs inside the environment's step t, on the
    // new observation, while the workers still run the perception on it (`VecEnv::step_then`);
    // `pending` carries it to the next iteration. Same inputs, same order of random draws.
    let mut pending: Option<Result<(Tensor, nn::GRUState)>> = None;
    let uses_policy = net.is_some() && !matches!(chooser, Chooser::Given(_));
    let mut state = net.map(|p| p.init_state(n as i64, device));
    // `overlapped`: on one thread, as the env's two workers hold the two cores meanwhile (an
    // OpenMP team of two on top spun and lost time; the logits are the same bits either way,
    // `net::tests`).
    let forward = |obs: &Tensor, st: &net::PolicyState, overlapped: bool, policy_s: &mut f64| {
        let p = net.ok_or_else(|| {
            crate::Error::Env("greedy or sampled actions need a policy network".into())
        })?;
        let t0 = Instant::now();
        let restore = overlapped.then(|| {
            let threads = tch::get_num_threads();
            crate::device::single_threaded_ops_here();
            threads
        });
        let r = p.step(obs, st, train);
        if let Some(threads) = restore {
            crate::device::ops_threads_here(threads);
        }
        *policy_s += t0.elapsed().as_secs_f64();
        r
    };
    let mut policy_s = 0.0;
    let first_obs = {
        let mut look = |o: &Tensor| -> Result<()> {
            if let Some(st) = state.as_ref() {
                pending = Some(forward(o, st, true, &mut policy_s));
            }
            Ok(())
        };
        let look: Option<env::Lookahead<'_>> = if uses_policy { Some(&mut look) } else { None };
        env.reset_then(instances, look)?
    };
    let mut out = Played {
        actions: vec![Vec::with_capacity(t_max); n],
        rewards: vec![Vec::with_capacity(t_max); n],
        scores: first_obs.scores.iter().map(|s| vec![*s]).collect(),
        collided: vec![Vec::with_capacity(t_max); n],
        log_probs: Vec::new(),
        entropy: Vec::new(),
        policy_s: 0.0,
    };
    let mut obs = first_obs;
    for t in 0..t_max {
        let actions: Vec<Action> = match (&mut chooser, state.as_mut()) {
            (Chooser::Given(paths), _) => paths.iter().map(|p| p[t]).collect(),
            (c, Some(st)) => {
                let (logits, hidden) = match pending.take() {
                    Some(r) => r?,
                    None => forward(&obs.policy_input, st, false, &mut policy_s)?,
                };
                let t0 = Instant::now();
                let logp = logits.log_softmax(-1, Kind::Float);
                let probs = logp.exp();
                let rows =
                    Vec::<f32>::try_from(probs.detach().to_device(Device::Cpu).reshape([-1]))?;
                let idx: Vec<usize> = rows
                    .chunks(Action::COUNT)
                    .map(|pr| match c {
                        Chooser::Sample(rng) => rng.weighted(pr),
                        _ => (0..pr.len()).fold(0, |b, k| if pr[k] > pr[b] { k } else { b }),
                    })
                    .collect();
                let chosen = Tensor::from_slice(&idx.iter().map(|&i| i as i64).collect::<Vec<_>>())
                    .to_device(device);
                out.log_probs
                    .push(logp.gather(1, &chosen.unsqueeze(1), false).squeeze_dim(1));
                out.entropy
                    .push(-(&probs * &logp).sum_dim_intlist(1, false, Kind::Float));
                st.hidden = hidden;
                st.prev = chosen;
                policy_s += t0.elapsed().as_secs_f64();
                idx.into_iter().map(|i| Action::ALL[i]).collect()
            }
            _ => {
                return Err(crate::Error::Env(
                    "greedy or sampled actions need a policy network".into(),
                ));
            }
        };
        let last = t + 1 == t_max;
        let step = {
            let mut look = |o: &Tensor| -> Result<()> {
                if let Some(st) = state.as_ref() {
                    pending = Some(forward(o, st, true, &mut policy_s));
                }
                Ok(())
            };
            let look: Option<env::Lookahead<'_>> = if uses_policy && !last {
                Some(&mut look)
            } else {
                None
            };
            env.step_then(&actions, look)?
        };
        for (i, &a) in actions.iter().enumerate() {
            out.actions[i].push(a);
            out.rewards[i].push(step.reward[i]);
            out.scores[i].push(step.obs.scores[i]);
            out.collided[i].push(step.collided[i]);
        }
        obs = step.obs;
    }
    out.policy_s = policy_s;
    Ok(out)
}

/// The shortest path of each instance as T actions (padded with alternating turns or cut, as
/// the dataset's shortest-path episodes).
pub fn shortest_actions(
    env: &mut VecEnv,
    instances: &[InstanceRecord],
) -> Result<Vec<Vec<Action>>> {
    instances
        .iter()
        .map(|i| {
            let world = env.world(&i.house_id)?;
            let acts: Vec<Action> = i
                .shortest_actions
                .iter()
                .map(|&a| {
                    Action::from_index(a).ok_or_else(|| crate::Error::Instance {
                        instance: i.instance_id.clone(),
                        message: format!(
                            "shortest-path action index {a} is not one of the {} actions",
                            Action::ALL.len()
                        ),
                    })
                })
                .collect::<Result<_>>()?;
            Ok(world.trajectory(i.spawn, &acts).actions)
        })
        .collect()
}
