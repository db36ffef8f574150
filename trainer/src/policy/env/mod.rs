//! The live environment of stage 2 (paper §3.2), the only place the pipeline renders on
//! demand: a vector of episodes stepped together over [`World`] and the wgpu renderer, the frozen
//! perception's prediction y_t from its incremental state, and the shaped reward
//! R_t = r_t − r_{t−1} with r_t = λ_c·Acc_t + λ_b·IoU^box_t + λ_m·IoU^mask_t, scored against the
//! instance's first-frame ground truth with the one scoring function (`evr_core::score`).
//!
//! Episodes are spread over worker threads in contiguous blocks; each worker has its own render
//! device, uploaded scenes and copy of the perception, and renders and perceives its block on
//! one libtorch thread (the workers' rendering and inference overlap). Frames reach the
//! perception as raw renders (the shards store them as JPEG; the difference is the codec's
//! error at q90) through the same resize the loader uses.
mod observation;
mod record;
mod reward;
mod worker;

pub use reward::{Score, score};

use super::config::RewardWeights;
use crate::model::config::{InputConfig, ModelConfig};
use crate::precision::Precision;
use crate::{Error, Result};
use evr_core::actions::Action;
use evr_core::canvas::Canvas;
use evr_core::mask::Mask;
use evr_core::pose::Pose;
use evr_core::profile::Profile;
use evr_core::shards::InstanceRecord;
use evr_generator::render::RendererOptions;
use evr_generator::world::World;
use observation::box_masks;
use std::collections::HashMap;
use std::sync::Arc;
use tch::{Device, Kind, Tensor, nn};
use worker::{Worker, WorkerThreads};

/// What the policy sees after a reset or a step.
#[derive(Debug)]
pub struct Observation {
    /// [I^b, I_0, I_t] at the policy's input size: [N,7,h,w] float in [0,1].
    pub policy_input: Tensor,
    /// The perception's scores at this step, per episode.
    pub scores: Vec<Score>,
}

/// The outcome of [`VecEnv::step`].
#[derive(Debug)]
pub struct StepOutcome {
    /// The new observation.
    pub obs: Observation,
    /// R_t = r_t − r_{t−1} per episode.
    pub reward: Vec<f64>,
    /// Whether the action was blocked (the pose did not change).
    pub collided: Vec<bool>,
}

/// Wall time spent per part since the environment was built.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnvTiming {
    /// Frames rendered.
    pub frames: u64,
    /// Seconds rendering (thread seconds per worker: the workers run at once).
    pub render_s: f64,
    /// Seconds of resizing, perception inference and scoring (thread seconds per worker).
    pub perception_s: f64,
}

/// How to build a [`VecEnv`].
#[derive(Debug, Clone)]
pub struct EnvOptions {
    /// The dataset's profile (houses, camera, actions, T).
    pub profile: Profile,
    /// Worker threads, each with its own render device.
    pub workers: usize,
    /// Adapter selection.
    pub renderer: RendererOptions,
    /// Perception and policy device.
    pub device: Device,
    /// The perception's precision (the policy network stays fp32).
    pub precision: Precision,
    /// The policy's input size.
    pub policy_input: InputConfig,
    /// Reward weights.
    pub reward: RewardWeights,
}

/// A caller's work on a new observation's policy input, run while the workers perceive
/// ([`VecEnv::step_then`]).
pub type Lookahead<'a> = &'a mut dyn FnMut(&Tensor) -> Result<()>;

struct Episode {
    inst: InstanceRecord,
    world: Arc<World>,
    pose: Pose,
    steps: usize,
    gt_mask: Mask,
    last_reward: f64,
}

/// N episodes stepped together.
pub struct VecEnv {
    opts: EnvOptions,
    canvas: Canvas,
    workers: Vec<Worker>,
    worlds: HashMap<String, Arc<World>>,
    episodes: Vec<Episode>,
    first: Tensor,
    bmask: Tensor,
    frames: Vec<Vec<u8>>,
    timing: EnvTiming,
    _threads: Option<WorkerThreads>,
}

impl VecEnv {
    /// An environment around a frozen perception model: the weights of `vs` (a
    /// [`crate::model::TemporalMaskRcnn`] built from `cfg`) are copied into one model per worker.
    pub fn new(opts: EnvOptions, vs: &nn::VarStore, cfg: &ModelConfig) -> Result<VecEnv> {
        let n_workers = opts.workers.max(1);
        cfg.check_camera(&opts.profile.camera)?;
        let workers = (0..n_workers)
            .map(|_| Worker::new(&opts, vs, cfg))
            .collect::<Result<Vec<_>>>()?;
        let dev = opts.device;
        Ok(VecEnv {
            canvas: Canvas::of(&opts.profile.camera),
            opts,
            workers,
            worlds: HashMap::new(),
            episodes: Vec::new(),
            first: Tensor::zeros([0], (Kind::Float, dev)),
            bmask: Tensor::zeros([0], (Kind::Float, dev)),
            frames: Vec::new(),
            timing: EnvTiming::default(),
            _threads: (n_workers > 1).then(WorkerThreads::start),
        })
    }

    /// The world of a house (generated once, then cached).
    pub fn world(&mut self, house_id: &str) -> Result<Arc<World>> {
        if let Some(w) = self.worlds.get(house_id) {
            return Ok(w.clone());
        }
        let w = Arc::new(World::generate(&self.opts.profile, house_id)?);
        self.worlds.insert(house_id.to_string(), w.clone());
        Ok(w)
    }

    /// Episodes in the vector.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether no episode was reset yet.
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// Episode length T.
    pub fn steps(&self) -> usize {
        self.opts.profile.nav.steps
    }

    /// The poses of the episodes now.
    pub fn poses(&self) -> Vec<Pose> {
        self.episodes.iter().map(|e| e.pose).collect()
    }

    /// The RGB frames last rendered (image size, RGB8 row-major), per episode.
    pub fn frames(&self) -> &[Vec<u8>] {
        &self.frames
    }

    /// Time spent so far.
    pub fn timing(&self) -> EnvTiming {
        self.timing
    }

    /// Starts one episode per instance at its spawn: renders I_0 (and the target's amodal
    /// mask, the ground truth), and runs the perception on it.
    pub fn reset(&mut self, instances: &[InstanceRecord]) -> Result<Observation> {
        self.reset_then(instances, None)
    }

    /// [`VecEnv::reset`], calling `lookahead` on the first observation's policy input as soon
    /// as it exists, while the workers still run the perception (see [`VecEnv::step_then`]).
    pub fn reset_then(
        &mut self,
        instances: &[InstanceRecord],
        lookahead: Option<Lookahead<'_>>,
    ) -> Result<Observation> {
        if instances.is_empty() {
            return Err(Error::Env("reset with no instances".into()));
        }
        let mut episodes = Vec::with_capacity(instances.len());
        for inst in instances {
            let world = self.world(&inst.house_id)?;
            episodes.push(Episode {
                inst: inst.clone(),
                world,
                pose: inst.spawn,
                steps: 0,
                gt_mask: Mask::new(0, 0),
                last_reward: 0.0,
            });
        }
        self.episodes = episodes;
        self.bmask =
            box_masks(instances, &self.opts.policy_input, &self.canvas).to_device(self.opts.device);
        let (current, obs, scores) = self.run_workers(true, lookahead)?;
        self.first = current.shallow_clone();
        for (e, s) in self.episodes.iter_mut().zip(&scores) {
            e.last_reward = s.reward;
        }
        Ok(Observation {
            policy_input: obs,
            scores,
        })
    }

    /// Takes one action per episode: collision-checked moves, the new frames rendered, the
    /// perception updated, R_t returned. Errors after T steps.
    pub fn step(&mut self, actions: &[Action]) -> Result<StepOutcome> {
        self.step_then(actions, None)
    }

    /// [`VecEnv::step`], calling `lookahead` on the new observation's policy input (the
    /// returned `obs.policy_input`) as soon as every worker has rendered it, while the workers
    /// still run the perception: a caller computes the policy's next forward pass there, so it
    /// overlaps the perception instead of following it.
    pub fn step_then(
        &mut self,
        actions: &[Action],
        lookahead: Option<Lookahead<'_>>,
    ) -> Result<StepOutcome> {
        if actions.len() != self.episodes.len() {
            return Err(Error::Env(format!(
                "{} actions for {} episodes",
                actions.len(),
                self.episodes.len()
            )));
        }
        let t = self.steps();
        let mut collided = Vec::with_capacity(actions.len());
        for (e, &a) in self.episodes.iter_mut().zip(actions) {
            if e.steps >= t {
                return Err(Error::Env(format!(
                    "{}: the episode has ended (T = {t})",
                    e.inst.instance_id
                )));
            }
            let (pose, hit) = e.world.step(e.pose, a);
            e.pose = pose;
            e.steps += 1;
            collided.push(hit);
        }
        let (_, obs, scores) = self.run_workers(false, lookahead)?;
        let reward = self
            .episodes
            .iter_mut()
            .zip(&scores)
            .map(|(e, s)| {
                let r = s.reward - e.last_reward;
                e.last_reward = s.reward;
                r
            })
            .collect();
        Ok(StepOutcome {
            obs: Observation {
                policy_input: obs,
                scores,
            },
            reward,
            collided,
        })
    }
}
