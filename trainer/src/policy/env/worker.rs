//! The env's workers: each has its own render device, uploaded scenes and copy of the frozen
//! perception, and renders, perceives and scores its contiguous block of episodes on one
//! libtorch thread; [`VecEnv::run_workers`] runs them side by side and gathers their blocks.
use super::super::config::RewardWeights;
use super::observation::observation;
use super::reward::{Score, score};
use super::{EnvOptions, Lookahead, VecEnv};
use crate::data::frames_to_input;
use crate::model::config::{InputConfig, ModelConfig};
use crate::model::{State, TemporalMaskRcnn};
use crate::train::validate::rows_on_canvas;
use crate::{Error, Result};
use evr_core::bbox::PixelBox;
use evr_core::canvas::Canvas;
use evr_core::mask::Mask;
use evr_core::pose::Pose;
use evr_generator::house::build_scene;
use evr_generator::render::{GpuScene, Renderer};
use evr_generator::world::World;
use std::collections::HashMap;
use std::sync::mpsc::{Sender, channel};
use std::time::Instant;
use tch::{Device, Kind, Tensor, nn};

pub(super) struct Worker {
    pub(super) renderer: Renderer,
    pub(super) scenes: HashMap<String, GpuScene>,
    /// This worker's copy of the frozen perception (libtorch modules are not shared across
    /// threads).
    perception: TemporalMaskRcnn,
    /// The perception's state of this worker's block of episodes.
    pstate: Option<State>,
    /// b_0 of the block at the perception's input size [n,4].
    b0: Tensor,
    /// The block's poses at frame 0 (the aligned fusion's motion is relative to them).
    start: Vec<Pose>,
}

impl Worker {
    /// A worker with its own renderer and a frozen copy of the perception in `vs` (a
    /// [`TemporalMaskRcnn`] built from `cfg`).
    pub(super) fn new(opts: &EnvOptions, vs: &nn::VarStore, cfg: &ModelConfig) -> Result<Worker> {
        let mut wvs = nn::VarStore::new(opts.device);
        let mut perception =
            crate::init::with_generator(None, || TemporalMaskRcnn::new(&wvs, cfg))?;
        perception.set_precision(opts.precision);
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
            start: Vec::new(),
        })
    }

    /// Uploads the house of `world` to this worker's device unless it is there already.
    pub(super) fn ensure_scene(&mut self, world: &World) -> Result<()> {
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
            self.start = jobs.iter().map(|j| j.pose).collect();
        }
        if self.start.len() != jobs.len() {
            return Err(Error::Env(format!(
                "a block of {} episodes after a reset of {}",
                jobs.len(),
                self.start.len()
            )));
        }
        let motion: Vec<f32> = jobs
            .iter()
            .zip(&self.start)
            .flat_map(|(j, s)| crate::model::align::relative_motion(s, &j.pose))
            .collect();
        let motion = Tensor::from_slice(&motion).view([n, crate::model::align::MOTION_DIMS]);
        let state = self
            .pstate
            .take()
            .ok_or_else(|| Error::Env("step before reset".into()))?;
        let (state, pred) = self.perception.step(&state, &x, &motion, &self.b0)?;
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

/// While alive, libtorch threads started from then on run one intra-op thread; the threads that
/// had already used libtorch keep their own count (OpenMP's is per thread). This is set once per
/// environment rather than in every worker at every step: each `tch::set_num_threads` call also
/// empties oneDNN's primitive cache, which then re-creates (JIT-compiles) every convolution.
pub(super) struct WorkerThreads {
    default: i32,
}

impl WorkerThreads {
    pub(super) fn start() -> WorkerThreads {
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
    pub(super) fn run_workers(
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
}
