//! The live environment of stage 2 (paper §3.2), the only place the pipeline renders on
//! demand: a vector of episodes stepped together over [`World`] and the wgpu renderer, the frozen
//! perception's prediction y_t from its incremental state, and the shaped reward
//! R_t = r_t − r_{t−1} with r_t = λ_c·Acc_t + λ_b·IoU^box_t + λ_m·IoU^mask_t, scored against the
//! instance's first-frame ground truth with the generator's one box and mask IoU.
//!
//! Episodes are spread over worker threads in contiguous blocks; each worker has its own render
//! device, uploaded scenes and copy of the perception, and renders and perceives its block on
//! one libtorch thread (the workers' rendering and inference overlap). Frames reach the
//! perception as raw renders (the shards store them as JPEG; the difference is the codec's
//! error at q90) through the same resize the loader uses.
use super::config::RewardWeights;
use crate::data::frames_to_input;
use crate::model::config::{InputConfig, ModelConfig};
use crate::model::{State, TemporalMaskRcnn};
use crate::train::validate::{RowPrediction, rows_on_canvas};
use crate::{Error, Result};
use evr_core::actions::Action;
use evr_core::bbox::PixelBox;
use evr_core::canvas::Canvas;
use evr_core::mask::Mask;
use evr_core::pose::Pose;
use evr_core::profile::Profile;
use evr_core::score::{Amodal, AmodalScores, score_amodal};
use evr_core::shards::{EpisodeRecord, InstanceRecord, PathKind};
use evr_generator::episode::{EpisodeSpec, render_episode};
use evr_generator::house::build_scene;
use evr_generator::render::{GpuScene, Renderer, RendererOptions};
use evr_generator::world::World;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::mpsc::{Sender, channel};
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

/// One step's scores of an episode against its first frame's ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// The predicted class is the target's.
    pub correct: bool,
    /// Amodal box IoU (image coordinates).
    pub box_iou: f32,
    /// Amodal mask IoU (canvas, probabilities ≥ 0.5).
    pub mask_iou: f32,
    /// r_t.
    pub reward: f64,
}

/// Scores one prediction against frame 0's ground truth (class, amodal box in image
/// coordinates, amodal mask on the canvas) with the shared IoUs, and weighs them into r_t.
pub fn score(
    row: &RowPrediction,
    class: usize,
    amodal_box: &PixelBox,
    amodal_mask: &Mask,
    w: &RewardWeights,
) -> Score {
    let AmodalScores {
        correct,
        box_iou,
        mask_iou,
    } = score_amodal(
        row.amodal(),
        Amodal {
            class,
            amodal_box,
            amodal_mask,
        },
    );
    Score {
        correct,
        box_iou,
        mask_iou,
        reward: w.reward(correct, box_iou, mask_iou),
    }
}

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
    /// The policy's input size.
    pub policy_input: InputConfig,
    /// Reward weights.
    pub reward: RewardWeights,
}

struct Worker {
    renderer: Renderer,
    scenes: HashMap<String, GpuScene>,
    /// This worker's copy of the frozen perception (libtorch modules are not shared across
    /// threads).
    perception: TemporalMaskRcnn,
    /// The perception's state of this worker's block of episodes.
    pstate: Option<State>,
    /// b_0 of the block at the perception's input size [n,4].
    b0: Tensor,
}

impl Worker {
    /// Uploads the house of `world` to this worker's device unless it is there already.
    fn ensure_scene(&mut self, world: &World) -> Result<()> {
        if !self.scenes.contains_key(&world.house.id) {
            let gs = self.renderer.upload(&build_scene(&world.house))?;
            self.scenes.insert(world.house.id.clone(), gs);
        }
        Ok(())
    }

    /// Renders `pose` in `world`; with `target`, also the target's masks.
    fn render(
        &mut self,
        world: &World,
        cam: &evr_core::camera::CameraConfig,
        pose: Pose,
        target: Option<u32>,
    ) -> Result<evr_generator::render::Frame> {
        self.ensure_scene(world)?;
        let gs = &self.scenes[&world.house.id];
        Ok(self.renderer.render(gs, cam, &pose, target)?)
    }

    /// One reset or step of this worker's block: renders the poses, makes the perception's and
    /// the policy's inputs, runs the perception on the block and scores it. At a reset the
    /// target's masks are rendered too and frame 0's amodal mask becomes the ground truth.
    /// With `early`, the block's policy input is sent as soon as it exists (tagged with the
    /// worker's index), so the main thread can run the policy while this worker perceives.
    fn run(
        &mut self,
        jobs: &[Job<'_>],
        ctx: &StepContext,
        early: Option<(usize, &Sender<(usize, Tensor)>)>,
    ) -> Result<BlockOut> {
        let t0 = Instant::now();
        let reset = ctx.reset;
        let mut frames = Vec::with_capacity(jobs.len());
        let mut gt_masks = Vec::new();
        for j in jobs {
            let f = self.render(j.world, &ctx.camera, j.pose, reset.then_some(j.object_id))?;
            if reset {
                let m = f.target.as_ref().ok_or_else(|| {
                    Error::Env("frame 0 rendered without the target's masks".into())
                })?;
                gt_masks.push(m.amodal.clone());
            }
            frames.push(f.rgb);
        }
        let render_s = t0.elapsed().as_secs_f64();

        let t1 = Instant::now();
        let (w, h) = (ctx.canvas.width as i64, ctx.canvas.height as i64);
        let n = jobs.len() as i64;
        let input = self.perception.config().input;
        let raw = Tensor::from_slice(&frames.concat()).view([n, h, w, 3]);
        let x = frames_to_input(&raw, &input, ctx.device)?;
        let policy_input = if input == ctx.policy_input {
            x.shallow_clone()
        } else {
            frames_to_input(&raw, &ctx.policy_input, ctx.device)?
        };
        if let Some((k, tx)) = early {
            // The main thread only reads it, as the perception below reads `x`.
            let _ = tx.send((k, policy_input.shallow_clone()));
        }
        if reset {
            let (sx, sy) = (
                input.width as f32 / ctx.canvas.width as f32,
                input.height as f32 / ctx.canvas.height as f32,
            );
            let b0: Vec<f32> = jobs
                .iter()
                .flat_map(|j| j.b0.scaled(sx, sy).to_array())
                .collect();
            self.b0 = Tensor::from_slice(&b0).view([n, 4]).to_device(ctx.device);
            self.pstate = Some(self.perception.init_state(n));
        }
        let state = self
            .pstate
            .take()
            .ok_or_else(|| Error::Env("step before reset".into()))?;
        let (state, pred) = self.perception.step(&state, &x, &self.b0)?;
        self.pstate = Some(state);
        let rows = rows_on_canvas(&pred, &input, &ctx.canvas)?;
        let scores = rows
            .iter()
            .zip(jobs)
            .enumerate()
            .map(|(k, (r, j))| {
                // At a reset every job rendered its mask above, one per job.
                let gt = if reset { &gt_masks[k] } else { j.gt_mask };
                score(r, j.class, j.amodal_box, gt, &ctx.reward)
            })
            .collect();
        Ok(BlockOut {
            frames,
            gt_masks,
            policy_input,
            scores,
            render_s,
            perception_s: t1.elapsed().as_secs_f64(),
        })
    }
}

/// What a worker needs of one episode for a reset or a step.
struct Job<'a> {
    world: &'a World,
    pose: Pose,
    object_id: u32,
    class: usize,
    b0: PixelBox,
    amodal_box: &'a PixelBox,
    /// Frame 0's amodal mask (unused at a reset, which renders it).
    gt_mask: &'a Mask,
}

/// The policy's view: [I^b, I_0, I_t], with I_t the current frame at the policy's size; at a
/// reset the current frame is I_0 itself.
fn observation(bmask: &Tensor, first: &Tensor, current: &Tensor, reset: bool) -> Tensor {
    let first = if reset { current } else { first };
    Tensor::cat(&[bmask, first, current], 1)
}

/// A caller's work on a new observation's policy input, run while the workers perceive
/// ([`VecEnv::step_then`]).
pub type Lookahead<'a> = &'a mut dyn FnMut(&Tensor) -> Result<()>;

/// What every worker shares in a step.
struct StepContext {
    /// A reset (spawn frames, target masks rendered) rather than a step.
    reset: bool,
    camera: evr_core::camera::CameraConfig,
    canvas: Canvas,
    policy_input: InputConfig,
    device: Device,
    reward: RewardWeights,
}

/// A worker's results for its block.
struct BlockOut {
    frames: Vec<Vec<u8>>,
    gt_masks: Vec<Mask>,
    policy_input: Tensor,
    scores: Vec<Score>,
    render_s: f64,
    perception_s: f64,
}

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

/// While alive, libtorch threads started from then on run one intra-op thread; the threads that
/// had already used libtorch keep their own count (OpenMP's is per thread). This is set once per
/// environment rather than in every worker at every step: each `tch::set_num_threads` call also
/// empties oneDNN's primitive cache, which then re-creates (JIT-compiles) every convolution.
struct WorkerThreads {
    default: i32,
}

impl WorkerThreads {
    fn start() -> WorkerThreads {
        // Fixes this thread's own count before the default changes.
        let default = tch::get_num_threads();
        let _ = std::thread::spawn(|| tch::set_num_threads(1)).join();
        WorkerThreads { default }
    }
}

impl Drop for WorkerThreads {
    fn drop(&mut self) {
        let n = self.default;
        let _ = std::thread::spawn(move || tch::set_num_threads(n)).join();
    }
}

impl VecEnv {
    /// An environment around a frozen perception model: the weights of `vs` (a
    /// [`TemporalMaskRcnn`] built from `cfg`) are copied into one model per worker.
    pub fn new(opts: EnvOptions, vs: &nn::VarStore, cfg: &ModelConfig) -> Result<VecEnv> {
        let n_workers = opts.workers.max(1);
        let workers = (0..n_workers)
            .map(|_| {
                let mut wvs = nn::VarStore::new(opts.device);
                let perception = TemporalMaskRcnn::new(&wvs, cfg)?;
                wvs.copy(vs)?;
                for (_, mut v) in wvs.variables() {
                    let _ = v.requires_grad_(false);
                }
                Ok(Worker {
                    renderer: Renderer::new(&opts.renderer)?,
                    scenes: HashMap::new(),
                    perception,
                    pstate: None,
                    b0: Tensor::zeros([0, 4], (Kind::Float, opts.device)),
                })
            })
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

    /// Runs a reset (`reset`) or a step of every episode on the workers: worker k takes the
    /// k-th contiguous block of episodes, renders it, and runs its perception copy on it.
    /// With several workers each runs on its own thread with one libtorch thread: the
    /// blocks' convolutions are too small to gain from intra-op threads, and their rendering
    /// and perception then overlap instead of waiting for each other. The perception's
    /// outputs do not depend on the split (checked bit for bit in `tests/policy.rs`).
    /// Returns the policy's view of the new frames (I_t), the observation [I^b, I_0, I_t]
    /// and the scores.
    ///
    /// With `lookahead`, the main thread gathers the blocks' policy inputs as the workers send
    /// them, builds the new observation [I^b, I_0, I_t] and calls `lookahead` on it while the
    /// workers run the perception: the policy's next forward pass overlaps the perception
    /// instead of waiting for it. The computations and their inputs are the same either way.
    fn run_workers(
        &mut self,
        reset: bool,
        lookahead: Option<Lookahead<'_>>,
    ) -> Result<(Tensor, Tensor, Vec<Score>)> {
        let ctx = StepContext {
            reset,
            camera: self.opts.profile.camera,
            canvas: self.canvas,
            policy_input: self.opts.policy_input,
            device: self.opts.device,
            reward: self.opts.reward,
        };
        let jobs: Vec<Job<'_>> = self
            .episodes
            .iter()
            .map(|e| Job {
                world: &e.world,
                pose: e.pose,
                object_id: e.inst.object_id,
                class: e.inst.category.index(),
                b0: e.inst.visible_box,
                amodal_box: &e.inst.amodal_box,
                gt_mask: &e.gt_mask,
            })
            .collect();
        let n = jobs.len();
        let n_workers = self.workers.len().min(n).max(1);
        let blocks: Vec<&[Job<'_>]> = (0..n_workers)
            .map(|k| &jobs[k * n / n_workers..(k + 1) * n / n_workers])
            .collect();
        let mut lookahead = lookahead;
        // (I_t, observation) built early for the lookahead, and the lookahead's result.
        let mut early_obs: Option<(Tensor, Tensor)> = None;
        let mut looked: Result<()> = Ok(());
        let results: Vec<Result<BlockOut>> = if n_workers == 1 {
            let _guard = tch::no_grad_guard();
            vec![self.workers[0].run(blocks[0], &ctx, None)]
        } else {
            let ctx = &ctx;
            let (tx, rx) = channel::<(usize, Tensor)>();
            let early = lookahead.is_some();
            let (bmask, first) = (&self.bmask, &self.first);
            std::thread::scope(|s| {
                let handles: Vec<_> = self
                    .workers
                    .iter_mut()
                    .zip(blocks)
                    .enumerate()
                    .map(|(k, (w, block))| {
                        let tx = early.then(|| tx.clone());
                        s.spawn(move || {
                            // One libtorch thread: new threads take the default that
                            // `VecEnv::new` set (see `WorkerThreads`).
                            let _guard = tch::no_grad_guard();
                            w.run(block, ctx, tx.as_ref().map(|tx| (k, tx)))
                        })
                    })
                    .collect();
                drop(tx);
                if let Some(f) = lookahead.as_mut() {
                    // Every worker sends once unless it fails first; then the channel closes
                    // when the others finish, and the error comes with the results below.
                    let mut parts: Vec<Option<Tensor>> = (0..n_workers).map(|_| None).collect();
                    for (k, t) in rx.iter().take(n_workers) {
                        parts[k] = Some(t);
                    }
                    if let Some(parts) = parts.into_iter().collect::<Option<Vec<Tensor>>>() {
                        let current = Tensor::cat(&parts, 0);
                        let obs = observation(bmask, first, &current, reset);
                        looked = f(&obs);
                        early_obs = Some((current, obs));
                    }
                }
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|p| {
                            Err(Error::Worker {
                                worker: "an env worker".into(),
                                panic: crate::panic_message(p.as_ref()),
                            })
                        })
                    })
                    .collect()
            })
        };
        drop(jobs);
        let mut frames = Vec::with_capacity(n);
        let mut gt_masks = Vec::with_capacity(if reset { n } else { 0 });
        let mut inputs = Vec::with_capacity(n_workers);
        let mut scores = Vec::with_capacity(n);
        let (mut render_s, mut perception_s) = (0.0, 0.0);
        for r in results {
            let b = r?;
            frames.extend(b.frames);
            gt_masks.extend(b.gt_masks);
            inputs.push(b.policy_input);
            scores.extend(b.scores);
            render_s += b.render_s;
            perception_s += b.perception_s;
        }
        // Thread seconds per worker, so that the parts add up to the wall time.
        self.timing.render_s += render_s / n_workers as f64;
        self.timing.perception_s += perception_s / n_workers as f64;
        self.timing.frames += n as u64;
        self.frames = frames;
        if reset {
            for (e, m) in self.episodes.iter_mut().zip(gt_masks) {
                e.gt_mask = m;
            }
        }
        looked?;
        let (current, obs) = match early_obs {
            Some(built) => built,
            // Without worker threads the lookahead runs now, after the perception.
            None => {
                let current = Tensor::cat(&inputs, 0);
                let obs = observation(&self.bmask, &self.first, &current, reset);
                if let Some(f) = lookahead {
                    f(&obs)?;
                }
                (current, obs)
            }
        };
        Ok((current, obs, scores))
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
        self.bmask = self.box_masks(instances).to_device(self.opts.device);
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

    /// I^b: b_0 drawn as a filled box at the policy's input size, [N,1,h,w].
    fn box_masks(&self, instances: &[InstanceRecord]) -> Tensor {
        let (h, w) = (self.opts.policy_input.height, self.opts.policy_input.width);
        let (sx, sy) = (
            w as f32 / self.canvas.width as f32,
            h as f32 / self.canvas.height as f32,
        );
        let mut data = vec![0f32; instances.len() * (h * w) as usize];
        for (k, inst) in instances.iter().enumerate() {
            let b = inst.visible_box.scaled(sx, sy);
            let plane = &mut data[k * (h * w) as usize..(k + 1) * (h * w) as usize];
            for y in 0..h {
                let cy = y as f32 + 0.5;
                if cy < b.y0 || cy >= b.y1 {
                    continue;
                }
                for x in 0..w {
                    let cx = x as f32 + 0.5;
                    if cx >= b.x0 && cx < b.x1 {
                        plane[(y * w + x) as usize] = 1.0;
                    }
                }
            }
        }
        Tensor::from_slice(&data).view([instances.len() as i64, 1, h, w])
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

    /// Renders each episode's full record (frames, masks, boxes, poses, collisions, distances)
    /// along `actions[i]` from its spawn, as the generator stores episodes, on the workers'
    /// devices. Path kind `active`, index 0.
    pub fn render_records(
        &mut self,
        instances: &[InstanceRecord],
        actions: &[Vec<Action>],
    ) -> Result<Vec<EpisodeRecord>> {
        let shards = self.opts.profile.shards;
        let mut out = Vec::with_capacity(instances.len());
        for (i, (inst, acts)) in instances.iter().zip(actions).enumerate() {
            let world = self.world(&inst.house_id)?;
            let k = i % self.workers.len();
            let w = &mut self.workers[k];
            w.ensure_scene(&world)?;
            let spec = EpisodeSpec {
                instance_id: &inst.instance_id,
                split: inst.split,
                object_id: inst.object_id,
                start: inst.spawn,
                kind: PathKind::Active,
                index: 0,
                actions: acts,
            };
            out.push(render_episode(
                &world,
                &mut w.renderer,
                &w.scenes[&world.house.id],
                &shards,
                &spec,
            )?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reward_weighs_hand_computed_ious() {
        let mut pred = Mask::new(4, 2);
        pred.data = vec![1, 1, 1, 1, 0, 0, 0, 0];
        let mut gt = Mask::new(4, 2);
        gt.data = vec![0, 0, 1, 1, 1, 1, 0, 0];
        let row = RowPrediction {
            class_probs: vec![0.0; 8],
            class: 3,
            amodal_box: PixelBox::new(0.0, 0.0, 10.0, 10.0),
            amodal_mask: pred,
        };
        let w = RewardWeights {
            class: 0.1,
            box_iou: 10.0,
            mask_iou: 20.0,
        };
        let gt_box = PixelBox::new(5.0, 0.0, 15.0, 10.0);
        // Box: 50 / 150 = 1/3. Mask: 2 common of 6 = 1/3. Class right: 0.1.
        let s = score(&row, 3, &gt_box, &gt, &w);
        assert!(s.correct);
        assert!((s.box_iou - 1.0 / 3.0).abs() < 1e-6);
        assert!((s.mask_iou - 1.0 / 3.0).abs() < 1e-6);
        assert!(
            (s.reward - (0.1 + 10.0 / 3.0 + 20.0 / 3.0)).abs() < 1e-5,
            "{}",
            s.reward
        );
        let wrong = score(&row, 2, &gt_box, &gt, &w);
        assert!(!wrong.correct);
        assert!((s.reward - wrong.reward - 0.1).abs() < 1e-9);
    }
}
