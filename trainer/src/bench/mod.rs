//! `evr bench loader`, `env` and `train`: how fast the shard loader feeds the perception model,
//! what it costs a real training run, the stage-2 environment, and (`train`) the time and memory
//! of an optimiser step per micro-batch with the plan that fits a memory budget (measured in
//! fresh processes, [`fresh`]); [`peer`] is the loader's Python peer.
pub mod flops;
pub mod fresh;
pub mod peer;
pub mod train;
use crate::data::{EpisodeIndex, Loader, LoaderConfig, Paths, View};
use crate::model::TemporalMaskRcnn;
use crate::model::config::ModelConfig;
use crate::train::sgd::Sgd;
use crate::{Error, Result};
use evr_core::profile::Split;
use evr_core::shards::codec::decode_rgb_into;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use tch::nn;

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct LoaderBenchOptions {
    /// Dataset directory (train split, shortest paths).
    pub data: PathBuf,
    /// Model config (input size, batch of stage 1).
    pub config: PathBuf,
    /// Episodes per batch (default: the config's stage-1 batch).
    pub batch: Option<usize>,
    /// Decode and libtorch threads.
    pub threads: usize,
    /// Batches read in the loader-only pass (over several epochs if one has fewer).
    pub batches: usize,
    /// Training steps timed in each of the two training passes (after one warm-up step); 0
    /// skips both, and the training fields are null.
    pub train_steps: usize,
    /// `cpu` or `cuda`.
    pub device: crate::device::DeviceSpec,
}

/// The measurements (the JSON line of `evr bench loader`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoaderBench {
    /// Episodes per batch.
    pub batch: usize,
    /// Frames per episode.
    pub frames_per_sample: usize,
    /// Frame size.
    pub width: u32,
    /// Frame size.
    pub height: u32,
    /// Threads.
    pub threads: usize,
    /// Loader-only pass: frames decoded (Parquet read, JPEG decode, RLE, collate) per second.
    pub decoded_frames_per_second: f64,
    /// Loader-only pass: episodes per second.
    pub loader_samples_per_second: f64,
    /// The ceiling of the loader pass: the first row group's frames decoded again and again
    /// into reused buffers on the same threads (no reading, masks, collating or fresh memory).
    pub decode_only_frames_per_second: f64,
    /// Training on preloaded batches: episodes per second.
    pub train_samples_per_second: f64,
    /// Training through the loader: episodes per second.
    pub train_through_loader_samples_per_second: f64,
    /// Seconds per step, preloaded.
    pub step_seconds_preloaded: f64,
    /// Seconds per step through the loader.
    pub step_seconds_loader: f64,
    /// (step through the loader) / (step preloaded) − 1.
    pub overhead_fraction: f64,
}

/// Runs the three passes.
pub fn loader_bench(o: &LoaderBenchOptions) -> Result<LoaderBench> {
    let cfg = ModelConfig::load(&o.config)?;
    let device = o.device.device()?;
    if o.threads > 0 {
        tch::set_num_threads(o.threads as i32);
    }
    let batch = o.batch.unwrap_or(cfg.training.stage1.batch);
    let index = EpisodeIndex::open(&o.data, Split::Train, View::of(Paths::Shortest))?;
    let loader = Loader::new(index, LoaderConfig::training(&cfg, batch, o.threads, 1))?;
    let per_epoch = loader.batches_per_epoch();
    // Epoch 2 serves every loader block's steps plus its untimed first step.
    let need = (o.train_steps + o.train_steps.div_ceil(BLOCK)).max(1);
    if per_epoch < need {
        return Err(Error::Data {
            path: o.data.clone(),
            message: format!(
                "{per_epoch} batches of {batch} per epoch, the benchmark needs {need}"
            ),
        });
    }
    let s = loader.index().frames_per_sample();
    let canvas = loader.index().canvas;

    // 1. The loader alone, over as many epochs as `batches` needs.
    let t = Instant::now();
    let mut n = 0;
    let mut left = o.batches;
    for epoch in 0.. {
        if left == 0 {
            break;
        }
        let take = left.min(per_epoch);
        for b in loader.epoch(epoch, 0).take(take) {
            n += b?.len();
        }
        left -= take;
    }
    let loader_s = t.elapsed().as_secs_f64();
    let decode_fps = decode_ceiling(loader.index(), o.threads)?;

    // 2 and 3 only with training steps; without them the training fields are null.
    let (pre_s, load_s) = if o.train_steps == 0 {
        (f64::NAN, f64::NAN)
    } else {
        train_passes(o, &cfg, &loader, device)?
    };

    let b = batch as f64;
    Ok(LoaderBench {
        batch,
        frames_per_sample: s,
        width: canvas.width,
        height: canvas.height,
        threads: o.threads,
        decoded_frames_per_second: (n * s) as f64 / loader_s,
        loader_samples_per_second: n as f64 / loader_s,
        decode_only_frames_per_second: decode_fps,
        train_samples_per_second: b / pre_s,
        train_through_loader_samples_per_second: b / load_s,
        step_seconds_preloaded: pre_s,
        step_seconds_loader: load_s,
        overhead_fraction: load_s / pre_s - 1.0,
    })
}

/// Frames per second of decoding alone: the first row group's JPEG/PNG frames, decoded on
/// `threads` threads into one reused buffer each, for about two seconds.
fn decode_ceiling(index: &EpisodeIndex, threads: usize) -> Result<f64> {
    let c = index.canvas;
    let Some(reader) = index.readers.first() else {
        return Ok(f64::NAN);
    };
    let rows: Vec<usize> = (0..index.group_sizes[0].first().copied().unwrap_or(0)).collect();
    let frames: Vec<Vec<u8>> = reader
        .read_group_rows(0, &rows)?
        .into_iter()
        .flat_map(|r| r.frames.into_iter().map(|f| f.bytes))
        .collect();
    if frames.is_empty() {
        return Ok(f64::NAN);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::Loader(format!("thread pool: {e}")))?;
    let len = c.width as usize * c.height as usize * 3;
    let t = Instant::now();
    let mut n = 0usize;
    while n == 0 || t.elapsed().as_secs_f64() < 2.0 {
        pool.install(|| {
            frames.par_iter().try_for_each_init(
                || vec![0u8; len],
                |buf, f| decode_rgb_into(f, c.width, c.height, buf),
            )
        })?;
        n += frames.len();
    }
    Ok(n as f64 / t.elapsed().as_secs_f64())
}

/// Steps of one kind in [`train_passes`] before switching to the other.
const BLOCK: usize = 5;

/// Passes 2 and 3 of [`loader_bench`]: mean step seconds on preloaded batches and through the
/// loader. The two kinds alternate in blocks of [`BLOCK`] steps, so both see the box in the
/// same minutes (its speed drifts by tens of percent over a few minutes). Each loader block
/// starts a fresh epoch iterator at the next unused batch with one untimed step (the window's
/// first read, the prefetch filling) and is dropped at its end, so no decoding runs during the
/// preloaded blocks. A few preloaded batches are cycled: a step's time does not depend on which
/// batch it is, and at paper size a batch is 135 MB.
fn train_passes(
    o: &LoaderBenchOptions,
    cfg: &ModelConfig,
    loader: &Loader,
    device: tch::Device,
) -> Result<(f64, f64)> {
    let vs = nn::VarStore::new(device);
    let model = TemporalMaskRcnn::new(&vs, cfg)?;
    let mut sgd = Sgd::new(&vs, &cfg.training.stage1);
    let lr = cfg.training.stage1.lr * 0.1;
    let step = |b: &crate::data::Batch, sgd: &mut Sgd| -> Result<f64> {
        let t = Instant::now();
        let frames = b.input_frames(&cfg.input, device)?;
        let out = model.forward_train(&frames, &b.motion, &b.b0, &b.targets, true)?;
        sgd.zero_grad();
        out.losses.total.backward();
        sgd.step(lr);
        Ok(t.elapsed().as_secs_f64())
    };
    let next = |it: &mut crate::data::Batches| -> Result<crate::data::Batch> {
        it.next().unwrap_or_else(|| {
            Err(Error::Loader(
                "the loader ended before the benchmark's steps".into(),
            ))
        })
    };
    let n = o.train_steps;
    let pre: Vec<_> = loader
        .epoch(1, 0)
        .take(n.min(BLOCK) + 1)
        .collect::<Result<_>>()?;
    step(&pre[0], &mut sgd)?;
    let (mut pre_s, mut load_s) = (0.0, 0.0);
    let (mut done, mut offset) = (0, 0);
    while done < n {
        let k = BLOCK.min(n - done);
        for i in 0..k {
            pre_s += step(&pre[1 + (done + i) % (pre.len() - 1)], &mut sgd)?;
        }
        let mut it = loader.epoch(2, offset);
        step(&next(&mut it)?, &mut sgd)?;
        for _ in 0..k {
            // The wait for the batch is part of a step through the loader.
            let t = Instant::now();
            let b = next(&mut it)?;
            let waited = t.elapsed().as_secs_f64();
            load_s += waited + step(&b, &mut sgd)?;
        }
        drop(it);
        offset += k + 1;
        done += k;
    }
    Ok((pre_s / n as f64, load_s / n as f64))
}

/// What `evr bench env` measures.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvBenchOptions {
    /// Dataset directory (its train instances are the episodes).
    pub data: PathBuf,
    /// Perception model config (randomly initialised: speed does not depend on the weights).
    pub config: PathBuf,
    /// Policy config (randomly initialised).
    pub policy_config: PathBuf,
    /// Episodes stepped together (default: the policy config's `envs`).
    pub envs: Option<usize>,
    /// Vectors of episodes run after one warm-up vector.
    pub rounds: usize,
    /// Render workers.
    pub workers: usize,
    /// libtorch threads.
    pub threads: usize,
    /// `cpu` or `cuda`.
    pub device: crate::device::DeviceSpec,
    /// The perception's precision.
    pub precision: crate::precision::Precision,
    /// Adapter selection.
    pub renderer: evr_generator::render::RendererOptions,
}

/// The measurements (the JSON line of `evr bench env`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvBench {
    /// Episodes stepped together.
    pub envs: usize,
    /// Render workers.
    pub workers: usize,
    /// Environment steps (one action of one episode, with its frame rendered, the perception
    /// updated and scored, and the policy's next action) per second of wall time.
    pub steps_per_second: f64,
    /// Rendering, ms per frame (wall, all workers).
    pub render_ms: f64,
    /// Perception inference and scoring, ms per frame.
    pub perception_ms: f64,
    /// Policy forward, ms per step.
    pub policy_ms: f64,
    /// Steps timed.
    pub steps: u64,
    /// Frame size rendered.
    pub width: u32,
    /// Frame size rendered.
    pub height: u32,
}

/// Runs `rounds` vectors of sampled-policy episodes (after one warm-up) and times the parts.
pub fn env_bench(o: &EnvBenchOptions) -> Result<EnvBench> {
    use crate::policy::config::PolicyConfig;
    use crate::policy::env::{EnvOptions, VecEnv};
    use crate::policy::net::PolicyNet;
    use crate::policy::{Chooser, play};
    use evr_core::rng::Rng;
    let device = o.device.device()?;
    if o.threads > 0 {
        tch::set_num_threads(o.threads as i32);
    }
    let cfg = ModelConfig::load(&o.config)?;
    let pcfg = PolicyConfig::load(&o.policy_config)?;
    let (manifest, instances) = crate::data::read_instances(&o.data, Split::Train)?;
    let envs = o.envs.unwrap_or(pcfg.training.envs).max(1);
    if instances.len() < envs {
        return Err(Error::Data {
            path: o.data.clone(),
            message: format!(
                "{} train instances, fewer than {envs} envs",
                instances.len()
            ),
        });
    }
    tch::manual_seed(0);
    let vs = nn::VarStore::new(device);
    TemporalMaskRcnn::new(&vs, &cfg)?;
    let pvs = nn::VarStore::new(device);
    let net = PolicyNet::new(&pvs, &pcfg)?;
    let canvas = evr_core::canvas::Canvas::of(&manifest.profile.camera);
    let mut env = VecEnv::new(
        EnvOptions {
            profile: manifest.profile,
            workers: o.workers,
            renderer: o.renderer.clone(),
            device,
            precision: o.precision,
            policy_input: pcfg.input,
            reward: pcfg.reward,
        },
        &vs,
        &cfg,
    )?;
    let vector = |r: usize| -> Vec<_> {
        (0..envs)
            .map(|k| instances[(r * envs + k) % instances.len()].clone())
            .collect()
    };
    let mut rng = Rng::derived(0, "bench-env", 0);
    let mut rounds = |env: &mut VecEnv| -> Result<f64> {
        let mut policy_s = 0.0;
        for r in 0..o.rounds.max(1) {
            let played = play(
                env,
                Some(&net),
                &vector(r),
                Chooser::Sample(&mut rng),
                false,
                device,
            )?;
            policy_s += played.policy_s;
        }
        Ok(policy_s)
    };
    // Warm-up: houses generated and uploaded, libtorch's first passes.
    rounds(&mut env)?;
    let before = env.timing();
    let t = Instant::now();
    let policy_s = rounds(&mut env)?;
    let wall = t.elapsed().as_secs_f64();
    let after = env.timing();
    let frames = (after.frames - before.frames).max(1) as f64;
    let steps = (o.rounds.max(1) * envs * env.steps()) as u64;
    Ok(EnvBench {
        envs,
        workers: o.workers,
        steps_per_second: steps as f64 / wall,
        render_ms: (after.render_s - before.render_s) * 1e3 / frames,
        perception_ms: (after.perception_s - before.perception_s) * 1e3 / frames,
        policy_ms: policy_s * 1e3 / steps.max(1) as f64,
        steps,
        width: canvas.width,
        height: canvas.height,
    })
}
