//! The live environment of stage 2 (paper §3.2), the only place the pipeline renders on
//! demand: a vector of episodes stepped together over [`World`] and the wgpu renderer, the frozen
//! perception's prediction y_t from its incremental state, and the shaped reward
//! R_t = r_t − r_{t−1} with r_t = λ_c·Acc_t + λ_b·IoU^box_t + λ_m·IoU^mask_t, scored against the
//! instance's first-frame ground truth with the generator's one box and mask IoU.
//!
//! Episodes are spread over worker threads, each with its own render device and its own
//! uploaded scenes; perception runs once per step on the whole vector. Frames reach the
//! perception as raw renders (the shards store them as JPEG; the difference is the codec's
//! error at q90) through the same resize the loader uses.
use super::config::RewardWeights;
use crate::data::frames_to_input;
use crate::model::config::InputConfig;
use crate::model::{State, TemporalMaskRcnn};
use crate::train::validate::{RowPrediction, rows_on_canvas};
use crate::{Error, Result};
use evr_generator::actions::Action;
use evr_generator::bbox::PixelBox;
use evr_generator::canvas::Canvas;
use evr_generator::episode::{EpisodeSpec, render_episode};
use evr_generator::house::build_scene;
use evr_generator::mask::Mask;
use evr_generator::pose::Pose;
use evr_generator::profile::Profile;
use evr_generator::render::{GpuScene, Renderer, RendererOptions};
use evr_generator::shards::{EpisodeRecord, InstanceRecord, PathKind};
use evr_generator::world::World;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;
use tch::{Device, Kind, Tensor};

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
    let correct = row.class == class;
    let box_iou = row.amodal_box.iou(amodal_box);
    let mask_iou = row.amodal_mask.iou(amodal_mask);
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
    /// Seconds rendering (all workers, wall).
    pub render_s: f64,
    /// Seconds of perception inference and scoring.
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
        cam: &evr_generator::camera::CameraConfig,
        pose: Pose,
        target: Option<u32>,
    ) -> Result<evr_generator::render::Frame> {
        self.ensure_scene(world)?;
        let gs = &self.scenes[&world.house.id];
        Ok(self.renderer.render(gs, cam, &pose, target)?)
    }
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
    perception: TemporalMaskRcnn,
    workers: Vec<Worker>,
    worlds: HashMap<String, Arc<World>>,
    episodes: Vec<Episode>,
    pstate: Option<State>,
    b0: Tensor,
    first: Tensor,
    bmask: Tensor,
    frames: Vec<Vec<u8>>,
    timing: EnvTiming,
}

impl VecEnv {
    /// An environment around a frozen perception model.
    pub fn new(opts: EnvOptions, perception: TemporalMaskRcnn) -> Result<VecEnv> {
        let workers = (0..opts.workers.max(1))
            .map(|_| {
                Ok(Worker {
                    renderer: Renderer::new(&opts.renderer)?,
                    scenes: HashMap::new(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let dev = opts.device;
        Ok(VecEnv {
            canvas: Canvas::of(&opts.profile.camera),
            opts,
            perception,
            workers,
            worlds: HashMap::new(),
            episodes: Vec::new(),
            pstate: None,
            b0: Tensor::zeros([0, 4], (Kind::Float, dev)),
            first: Tensor::zeros([0], (Kind::Float, dev)),
            bmask: Tensor::zeros([0], (Kind::Float, dev)),
            frames: Vec::new(),
            timing: EnvTiming::default(),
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

    /// Renders one pose per episode on the workers (episode i on worker i mod W); with
    /// `targets`, the target masks too.
    fn render_all(
        &mut self,
        poses: &[Pose],
        targets: bool,
    ) -> Result<Vec<evr_generator::render::Frame>> {
        let t0 = Instant::now();
        let cam = self.opts.profile.camera;
        let n_workers = self.workers.len();
        let jobs: Vec<(usize, Arc<World>, Pose, Option<u32>)> = self
            .episodes
            .iter()
            .zip(poses)
            .enumerate()
            .map(|(i, (e, p))| (i, e.world.clone(), *p, targets.then_some(e.inst.object_id)))
            .collect();
        let mut out: Vec<Option<evr_generator::render::Frame>> = vec![None; jobs.len()];
        let results: Vec<Result<Vec<(usize, evr_generator::render::Frame)>>> = if n_workers == 1 {
            let w = &mut self.workers[0];
            vec![
                jobs.iter()
                    .map(|(i, world, p, t)| Ok((*i, w.render(world, &cam, *p, *t)?)))
                    .collect(),
            ]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = self
                    .workers
                    .iter_mut()
                    .enumerate()
                    .map(|(k, w)| {
                        let mine: Vec<_> = jobs.iter().filter(|j| j.0 % n_workers == k).collect();
                        s.spawn(move || {
                            mine.into_iter()
                                .map(|(i, world, p, t)| Ok((*i, w.render(world, &cam, *p, *t)?)))
                                .collect::<Result<Vec<_>>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|_| {
                            Err(Error::Shape("a render worker panicked".into()))
                        })
                    })
                    .collect()
            })
        };
        for r in results {
            for (i, f) in r? {
                out[i] = Some(f);
            }
        }
        self.timing.render_s += t0.elapsed().as_secs_f64();
        self.timing.frames += jobs.len() as u64;
        out.into_iter()
            .map(|f| f.ok_or_else(|| Error::Shape("a frame was not rendered".into())))
            .collect()
    }

    /// [N,H,W,3] u8 of the frames just rendered.
    fn frames_tensor(&self) -> Tensor {
        let (w, h) = (self.canvas.width as i64, self.canvas.height as i64);
        let flat: Vec<u8> = self.frames.concat();
        Tensor::from_slice(&flat).view([self.frames.len() as i64, h, w, 3])
    }

    /// The frames just rendered at the perception's and at the policy's input size (one resize
    /// when the two sizes are equal).
    fn inputs(&self) -> Result<(Tensor, Tensor)> {
        let _guard = tch::no_grad_guard();
        let frames = self.frames_tensor();
        let input = self.perception.config().input;
        let x = frames_to_input(&frames, &input, self.opts.device)?;
        let p = if input == self.opts.policy_input {
            x.shallow_clone()
        } else {
            frames_to_input(&frames, &self.opts.policy_input, self.opts.device)?
        };
        Ok((x, p))
    }

    /// Runs the perception on `x` (the frames just rendered, [`Self::inputs`]) and scores
    /// every episode.
    fn perceive(&mut self, x: &Tensor) -> Result<Vec<Score>> {
        let t0 = Instant::now();
        let _guard = tch::no_grad_guard();
        let input = self.perception.config().input;
        let state = self
            .pstate
            .take()
            .ok_or_else(|| Error::Shape("step before reset".into()))?;
        let (state, pred) = self.perception.step(&state, x, &self.b0)?;
        self.pstate = Some(state);
        let rows = rows_on_canvas(&pred, &input, &self.canvas)?;
        let w = self.opts.reward;
        let scores = rows
            .iter()
            .zip(&self.episodes)
            .map(|(r, e)| {
                score(
                    r,
                    e.inst.category.index(),
                    &e.inst.amodal_box,
                    &e.gt_mask,
                    &w,
                )
            })
            .collect();
        self.timing.perception_s += t0.elapsed().as_secs_f64();
        Ok(scores)
    }

    /// The policy's view: [I^b, I_0, I_t] with I_t the current frame at the policy's size.
    fn observe(&self, current: &Tensor) -> Tensor {
        Tensor::cat(&[&self.bmask, &self.first, current], 1)
    }

    /// Starts one episode per instance at its spawn: renders I_0 (and the target's amodal
    /// mask, the ground truth), and runs the perception on it.
    pub fn reset(&mut self, instances: &[InstanceRecord]) -> Result<Observation> {
        if instances.is_empty() {
            return Err(Error::Shape("reset with no instances".into()));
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
        let poses = self.poses();
        let frames = self.render_all(&poses, true)?;
        for (e, f) in self.episodes.iter_mut().zip(&frames) {
            let m = f.target.as_ref().ok_or_else(|| {
                Error::Shape("frame 0 rendered without the target's masks".into())
            })?;
            e.gt_mask = m.amodal.clone();
        }
        self.frames = frames.into_iter().map(|f| f.rgb).collect();

        let dev = self.opts.device;
        let n = instances.len() as i64;
        let input = self.perception.config().input;
        let (sx, sy) = (
            input.width as f32 / self.canvas.width as f32,
            input.height as f32 / self.canvas.height as f32,
        );
        let b0: Vec<f32> = instances
            .iter()
            .flat_map(|i| i.visible_box.scaled(sx, sy).to_array())
            .collect();
        self.b0 = Tensor::from_slice(&b0).view([n, 4]).to_device(dev);
        self.bmask = self.box_masks(instances).to_device(dev);
        let (x, current) = self.inputs()?;
        self.first = current.shallow_clone();
        self.pstate = Some(self.perception.init_state(n));
        let scores = self.perceive(&x)?;
        for (e, s) in self.episodes.iter_mut().zip(&scores) {
            e.last_reward = s.reward;
        }
        Ok(Observation {
            policy_input: self.observe(&current),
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
        if actions.len() != self.episodes.len() {
            return Err(Error::Shape(format!(
                "{} actions for {} episodes",
                actions.len(),
                self.episodes.len()
            )));
        }
        let t = self.steps();
        let mut collided = Vec::with_capacity(actions.len());
        for (e, &a) in self.episodes.iter_mut().zip(actions) {
            if e.steps >= t {
                return Err(Error::Shape(format!(
                    "{}: the episode has ended (T = {t})",
                    e.inst.instance_id
                )));
            }
            let (pose, hit) = e.world.step(e.pose, a);
            e.pose = pose;
            e.steps += 1;
            collided.push(hit);
        }
        let poses = self.poses();
        self.frames = self
            .render_all(&poses, false)?
            .into_iter()
            .map(|f| f.rgb)
            .collect();
        let (x, current) = self.inputs()?;
        let scores = self.perceive(&x)?;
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
                policy_input: self.observe(&current),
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
