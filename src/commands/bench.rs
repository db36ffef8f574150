//! `evr bench …`: benchmarks whose last output line is one JSON object.
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::rng::Rng;
use evr_generator::nav;
use evr_generator::world::World;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// Arguments of `evr bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Synthesise every house of a profile with its navigation grid, then time shortest-path
    /// queries from spawn-like poses (3–6 m from a target, facing it).
    Houses {
        /// Profile (name or path).
        #[arg(long, default_value = "paper")]
        profile: String,
        /// Shortest-path queries (spread over the houses' target objects).
        #[arg(long, default_value_t = 400)]
        queries: usize,
    },
    /// RGB frame codecs (JPEG encoders, PNG, decoders) on a textured test frame.
    Codec {
        /// Frame width.
        #[arg(long, default_value_t = 800)]
        width: u32,
        /// Frame height.
        #[arg(long, default_value_t = 640)]
        height: u32,
        /// Repetitions per codec.
        #[arg(long, default_value_t = 30)]
        n: usize,
    },
    /// End-to-end generation (spawns, renders, JPEG, RLE, Parquet) of the first N train houses
    /// of a profile with proportional quotas, projected to the whole profile.
    Generate {
        /// Profile (name or path).
        #[arg(long, default_value = "paper")]
        profile: String,
        /// Houses to generate.
        #[arg(long, default_value_t = 20)]
        houses: usize,
        /// Scratch output folder (emptied first).
        #[arg(long, default_value = "/tmp/evr-bench-generate")]
        out: std::path::PathBuf,
        /// Worker threads.
        #[arg(long)]
        workers: Option<usize>,
        #[command(flatten)]
        render: super::render::RenderArgs,
    },
    /// The perception loader: decoded frames/s and episodes/s, training steps on preloaded
    /// batches against steps through the loader, and pyarrow + Pillow on the same shards.
    Loader {
        #[command(flatten)]
        dataset: BenchData,
        /// Model config (default manifests/models/<profile>.json).
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Episodes per batch (default: the config's stage-1 batch).
        #[arg(long)]
        batch: Option<usize>,
        /// Decode and libtorch threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Batches in the loader-only pass.
        #[arg(long, default_value_t = 12)]
        batches: usize,
        /// Timed training steps per training pass (0: the loader pass only).
        #[arg(long, default_value_t = 4)]
        train_steps: usize,
        /// cpu, cuda or cuda:N.
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Skip the pyarrow + Pillow peer.
        #[arg(long)]
        no_peer: bool,
        #[command(flatten)]
        render: super::render::RenderArgs,
    },
    /// One stage-1 optimiser step at a micro-batch: seconds, frames/s, peak memory; with
    /// --budget-gb, the plan: the largest micro-batch whose step fits (each size measured in a
    /// fresh process).
    Train {
        #[command(flatten)]
        dataset: BenchData,
        /// Model config (default manifests/models/<profile>.json).
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Episodes per optimiser step (default: the config's stage-1 batch; a step's time is
        /// linear in its micro-batches, so a smaller one measures a big model sooner).
        #[arg(long)]
        batch: Option<usize>,
        /// Episodes per forward/backward pass (default: the config's micro_batch, else its batch).
        #[arg(long)]
        micro_batch: Option<usize>,
        /// Plan for this much memory (GB = 1e9 bytes) instead of measuring one micro-batch.
        #[arg(long)]
        budget_gb: Option<f64>,
        /// Timed optimiser steps (after a warm-up pass of one micro-batch).
        #[arg(long, default_value_t = 2)]
        steps: usize,
        /// libtorch threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// cpu, cuda or cuda:N.
        #[arg(long, default_value = "cpu")]
        device: String,
        #[command(flatten)]
        render: super::render::RenderArgs,
    },
    /// The stage-2 environment: episodes stepped together with live rendering, perception and
    /// policy inference (random weights), timed per part.
    Env {
        #[command(flatten)]
        dataset: BenchData,
        /// Perception config (default manifests/models/<profile>.json).
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Policy config (default manifests/policies/<profile>.json).
        #[arg(long)]
        policy_config: Option<std::path::PathBuf>,
        /// Episodes stepped together (default: the policy config's envs).
        #[arg(long)]
        envs: Option<usize>,
        /// Timed vectors of episodes (after as many warm-up ones).
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Render workers.
        #[arg(long, default_value_t = 2)]
        workers: usize,
        /// libtorch threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// cpu, cuda or cuda:N.
        #[arg(long, default_value = "cpu")]
        device: String,
        #[command(flatten)]
        render: super::render::RenderArgs,
    },
    /// Render spawn-like views of generated houses at the profile's size: RGB + ids + depth
    /// read back, plus the target's amodal mask on the canvas.
    Render {
        /// Profile (name or path): image size.
        #[arg(long, default_value = "paper")]
        profile: String,
        /// Houses to render (the first ones of the train list).
        #[arg(long, default_value_t = 4)]
        houses: usize,
        /// Frames per house.
        #[arg(long, default_value_t = 100)]
        frames: usize,
        /// Worker threads, each with its own device.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        #[command(flatten)]
        render: super::render::RenderArgs,
    },
}

/// The dataset a trainer benchmark reads: `--data DIR`, or a scratch dataset of a profile's
/// first `--houses` train houses, generated once into `<out>/<profile>`.
#[derive(clap::Args)]
struct BenchData {
    /// Profile (name or path): its configs, and the scratch dataset's houses and sizes.
    #[arg(long, default_value = "ci")]
    profile: String,
    /// An existing dataset directory instead of the scratch one.
    #[arg(long)]
    data: Option<std::path::PathBuf>,
    /// Train houses of the scratch dataset.
    #[arg(long, default_value_t = 4)]
    houses: usize,
    /// Scratch folder (the dataset goes to <out>/<profile>).
    #[arg(long, default_value = "/tmp/evr-bench-loader")]
    out: std::path::PathBuf,
}

impl BenchData {
    /// The dataset directory (generating the scratch one if needed).
    fn dir(
        &self,
        render: &super::render::RenderArgs,
        manifests: &Path,
    ) -> Result<std::path::PathBuf> {
        match &self.data {
            Some(d) => Ok(d.clone()),
            None => scratch_dataset(&self.profile, self.houses, &self.out, render, manifests),
        }
    }
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    match a.what {
        What::Houses { profile, queries } => houses(&profile, queries, manifests),
        What::Codec { width, height, n } => {
            let t = evr_core::shards::codec::bench_codecs(width, height, n)?;
            for c in &t {
                tracing::info!("{:<28} {:>8.1} KB {:>8.2} ms", c.codec, c.kb, c.ms);
            }
            println!(
                "{}",
                serde_json::json!({"bench": "codec", "width": width, "height": height, "codecs": t})
            );
            Ok(())
        }
        What::Generate {
            profile,
            houses,
            out,
            workers,
            render,
        } => generate_bench(&profile, houses, &out, workers, &render, manifests),
        What::Loader {
            dataset,
            config,
            batch,
            threads,
            batches,
            train_steps,
            device,
            no_peer,
            render,
        } => {
            let data = dataset.dir(&render, manifests)?;
            let profile = dataset.profile;
            let config =
                config.unwrap_or_else(|| manifests.join("models").join(format!("{profile}.json")));
            let mut r = serde_json::to_value(evr_trainer::bench::loader_bench(
                &evr_trainer::bench::LoaderBenchOptions {
                    data: data.clone(),
                    config,
                    batch,
                    threads,
                    batches,
                    train_steps,
                    device,
                },
            )?)?;
            r["bench"] = "loader".into();
            r["profile"] = profile.clone().into();
            if !no_peer {
                let peer = loader_peer(&data, threads)?;
                let ours = r["decoded_frames_per_second"].as_f64().unwrap_or(0.0);
                r["peer_decoded_frames_per_second"] = peer.into();
                r["ratio_to_peer"] = (ours / peer.max(1e-9)).into();
            }
            println!("{r}");
            Ok(())
        }
        What::Env {
            dataset,
            config,
            policy_config,
            envs,
            rounds,
            workers,
            threads,
            device,
            render,
        } => {
            let data = dataset.dir(&render, manifests)?;
            let profile = dataset.profile;
            let file = format!("{profile}.json");
            let r = evr_trainer::bench::env_bench(&evr_trainer::bench::EnvBenchOptions {
                data,
                config: config.unwrap_or_else(|| manifests.join("models").join(&file)),
                policy_config: policy_config
                    .unwrap_or_else(|| manifests.join("policies").join(&file)),
                envs,
                rounds,
                workers,
                threads,
                device,
                renderer: render.options()?,
            })?;
            let mut v = serde_json::to_value(r)?;
            v["bench"] = "env".into();
            v["profile"] = profile.into();
            println!("{v}");
            Ok(())
        }
        What::Render {
            profile,
            houses,
            frames,
            threads,
            render,
        } => render_bench(&profile, houses, frames, threads, &render, manifests),
        What::Train {
            dataset,
            config,
            batch,
            micro_batch,
            budget_gb,
            steps,
            threads,
            device,
            render,
        } => {
            use evr_trainer::bench::train::{
                TrainBenchOptions, available_bytes, measure_step, plan,
            };
            let data = dataset.dir(&render, manifests)?;
            let config = config.unwrap_or_else(|| {
                manifests
                    .join("models")
                    .join(format!("{}.json", dataset.profile))
            });
            let o = TrainBenchOptions {
                data,
                config,
                batch,
                micro_batch,
                steps,
                threads,
                device,
            };
            let Some(gb) = budget_gb else {
                let m = measure_step(&o)?;
                let mut v = serde_json::to_value(m)?;
                v["bench"] = "train".into();
                println!("{v}");
                return Ok(());
            };
            // The plan is for the config's batch; --batch only shortens the measured steps
            // (a micro-batch's memory does not depend on how many make a step).
            let batch = evr_trainer::model::config::ModelConfig::load(&o.config)?
                .training
                .stage1
                .batch;
            let mut fresh = |m: usize| measure_in_child(&o, m, manifests);
            let (p, measured) = plan(batch, (gb * 1e9) as u64, available_bytes(), &mut fresh)?;
            println!(
                "{}",
                serde_json::json!({"bench": "train", "plan": p, "measurements": measured})
            );
            Ok(())
        }
    }
}

/// `evr bench train --micro-batch m` in a fresh process (a clean peak-memory reading).
fn measure_in_child(
    o: &evr_trainer::bench::train::TrainBenchOptions,
    m: usize,
    manifests: &Path,
) -> evr_trainer::Result<evr_trainer::bench::train::StepMeasurement> {
    let fail = |message: String| evr_trainer::Error::Data {
        path: o.data.clone(),
        message,
    };
    let exe = std::env::current_exe().map_err(|e| fail(format!("own executable: {e}")))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("--manifests")
        .arg(manifests)
        .arg("bench")
        .arg("train");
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
        ("--device", o.device.clone()),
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

fn render_bench(
    profile: &str,
    n_houses: usize,
    frames: usize,
    threads: usize,
    render: &super::render::RenderArgs,
    manifests: &Path,
) -> Result<()> {
    use evr_generator::render::bench::{BenchOptions, bench};
    let profile = Profile::resolve(profile, manifests)?;
    let ids = HouseLists::load(manifests)?.for_profile(&profile, Split::Train)?;
    let mut reports = Vec::new();
    for id in ids.iter().take(n_houses.max(1)) {
        let w = World::generate(&profile, id)?;
        let (h, g) = (&w.house, &w.grid);
        let targets: Vec<_> = h
            .objects
            .iter()
            .filter(|o| o.category().is_some())
            .collect();
        let mut rng = Rng::derived(profile.seed, "bench/render", h.index);
        let target = targets[rng.below(targets.len())];
        let c = (target.center[0], target.center[1]);
        let s = &profile.spawn;
        let mut poses = Vec::new();
        for _ in 0..frames * 20 {
            if poses.len() == frames {
                break;
            }
            if let Some(p) = nav::sample_pose_near(
                g,
                &mut rng,
                c,
                (s.min_dist_m, s.max_dist_m),
                (0.0, 20.0),
                50,
            ) {
                poses.push(p);
            }
        }
        let opts = BenchOptions {
            renderer: render.options()?,
            threads,
            target: Some(target.id()),
        };
        let r = bench(
            &evr_generator::house::build_scene(h),
            &profile.camera,
            &poses,
            &opts,
        )?;
        tracing::info!(
            "{id}: {:.1} frames/s ({} triangles)",
            r.frames_per_second,
            r.triangles
        );
        reports.push(r);
    }
    let frames: usize = reports.iter().map(|r| r.frames).sum();
    let seconds: f64 = reports.iter().map(|r| r.seconds).sum();
    let tris = reports.iter().map(|r| r.triangles).sum::<usize>() / reports.len().max(1);
    let first = &reports[0];
    let out = serde_json::json!({
        "bench": "render",
        "profile": profile.name,
        "backend": first.backend,
        "adapter": first.adapter,
        "width": first.width,
        "height": first.height,
        "border": first.border,
        "houses": reports.len(),
        "triangles": tris,
        "threads": first.threads,
        "frames": frames,
        "seconds": seconds,
        "frames_per_second": frames as f64 / seconds,
    });
    println!("{out}");
    Ok(())
}

fn houses(profile: &str, queries: usize, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let mut ids = Vec::new();
    for s in Split::ALL {
        ids.extend(lists.for_profile(&profile, s)?);
    }
    let t0 = Instant::now();
    let built: Vec<World> = ids
        .par_iter()
        .map(|id| World::generate(&profile, id))
        .collect::<evr_generator::Result<_>>()?;
    let synth_s = t0.elapsed().as_secs_f64();
    let attempts: u32 = built.iter().map(|w| w.house.attempt + 1).sum();
    // Queries: round-robin over houses and their target objects, seeded.
    let mut jobs = Vec::new();
    let mut rng = Rng::derived(profile.seed, "bench/paths", 0);
    let mut k = 0usize;
    while jobs.len() < queries && !built.is_empty() {
        let w = &built[k % built.len()];
        let (h, g) = (&w.house, &w.grid);
        let targets: Vec<_> = h
            .objects
            .iter()
            .filter(|o| o.category().is_some())
            .collect();
        let o = targets[rng.below(targets.len())];
        let c = (o.center[0], o.center[1]);
        let s = &profile.spawn;
        let pose = nav::sample_pose_near(
            g,
            &mut rng,
            c,
            (s.min_dist_m, s.max_dist_m),
            (0.0, 20.0),
            50,
        );
        // Spawns must see their target (visibility ≥ 0.2), so time queries with a wall-free
        // line of sight, like the generator's spawns.
        if let Some(p) = pose.filter(|p| h.wall_line_of_sight((p.x, p.z), c)) {
            jobs.push((k % built.len(), p, w.goal(o.id())?));
        }
        k += 1;
    }
    let t1 = Instant::now();
    let mut times: Vec<(f64, usize, bool)> = jobs
        .par_iter()
        .map(|(hi, p, goal)| {
            let t = Instant::now();
            let r = built[*hi].plan(*p, goal);
            let len = r.as_ref().map(|a| a.len()).unwrap_or(0);
            (t.elapsed().as_secs_f64() * 1000.0, len, r.is_ok())
        })
        .collect();
    let paths_s = t1.elapsed().as_secs_f64();
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    let q = |f: f64| {
        times
            .get(((times.len() as f64 - 1.0) * f).round() as usize)
            .map(|t| t.0)
            .unwrap_or(0.0)
    };
    let found = times.iter().filter(|t| t.2).count();
    let mut lens: Vec<usize> = times.iter().filter(|t| t.2).map(|t| t.1).collect();
    lens.sort_unstable();
    let out = serde_json::json!({
        "bench": "houses",
        "profile": profile.name,
        "houses": built.len(),
        "attempts": attempts,
        "threads": rayon::current_num_threads(),
        "seconds": synth_s,
        "houses_per_second": built.len() as f64 / synth_s,
        "shortest_path_queries": times.len(),
        "shortest_path_found": found,
        "shortest_path_median_len": lens.get(lens.len() / 2).copied().unwrap_or(0),
        "shortest_path_median_ms": q(0.5),
        "shortest_path_p90_ms": q(0.9),
        "shortest_path_max_ms": q(1.0),
        "shortest_path_seconds": paths_s,
    });
    println!("{out}");
    Ok(())
}

/// The bench profile: the first `houses` train houses of `full`, its train quotas scaled to
/// them, every episode kind of the full profile.
fn bench_profile(full: &Profile, houses: usize) -> (Profile, usize) {
    let mut p = full.clone();
    p.name = format!("{}-bench", full.name);
    let train = full.split(Split::Train).clone();
    let n = houses.clamp(1, train.houses);
    let mut sc = train.clone();
    sc.houses = n;
    for q in sc.quota.values_mut() {
        *q = ((*q as f64) * n as f64 / train.houses as f64).round() as u32;
    }
    p.splits.insert(Split::Train, sc);
    (p, n)
}

/// `<out>/<profile>`: a train-only dataset of the first `houses` houses, generated once.
fn scratch_dataset(
    profile: &str,
    houses: usize,
    out: &Path,
    render: &super::render::RenderArgs,
    manifests: &Path,
) -> Result<std::path::PathBuf> {
    use evr_generator::dataset::{GenerateOptions, ShardSpec};
    let full = Profile::resolve(profile, manifests)?;
    let dir = out.join(&full.name);
    if dir.join(evr_core::shards::MANIFEST_FILE).is_file() {
        return Ok(dir);
    }
    let (p, _) = bench_profile(&full, houses);
    let lists = HouseLists::load(manifests)?;
    let opts = GenerateOptions {
        out: dir.clone(),
        shard: ShardSpec::ALL,
        workers: 2,
        renderer: render.options()?,
        splits: vec![Split::Train],
        plan_only: false,
    };
    let bars = super::generate::Bars(std::sync::Mutex::new(None));
    evr_generator::dataset::generate(&p, &lists, &opts, &bars)?;
    Ok(dir)
}

/// pyarrow + Pillow decoding the same shards (`scripts/bench_loader_peer.py`): frames/s.
fn loader_peer(data: &Path, threads: usize) -> Result<f64> {
    let python = std::env::var("EVR_PYTHON").unwrap_or_else(|_| ".deps/venv/bin/python".into());
    let o = std::process::Command::new(&python)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scripts/bench_loader_peer.py"
        ))
        .arg(data)
        .args(["--threads", &threads.to_string()])
        .output()
        .map_err(|e| anyhow::anyhow!("{python}: {e} (set EVR_PYTHON or pass --no-peer)"))?;
    if !o.status.success() {
        anyhow::bail!(
            "bench_loader_peer.py failed: {}",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    let text = String::from_utf8_lossy(&o.stdout);
    let v: serde_json::Value = serde_json::from_str(text.lines().last().unwrap_or("{}"))?;
    v["decoded_frames_per_second"]
        .as_f64()
        .ok_or_else(|| anyhow::anyhow!("bench_loader_peer.py printed no frame rate"))
}

fn generate_bench(
    profile: &str,
    houses: usize,
    out: &Path,
    workers: Option<usize>,
    render: &super::render::RenderArgs,
    manifests: &Path,
) -> Result<()> {
    use evr_generator::dataset::{GenerateOptions, ShardSpec};
    let full = Profile::resolve(profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    // The bench profile: N train houses, the train quotas scaled to them, every episode kind of
    // the full profile (random paths as in its test split) so that per-frame costs are real.
    let (p, n) = bench_profile(&full, houses);
    let _ = std::fs::remove_dir_all(out);
    let opts = GenerateOptions {
        out: out.to_path_buf(),
        shard: ShardSpec::ALL,
        workers: workers.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        }),
        renderer: render.options()?,
        splits: vec![Split::Train],
        plan_only: false,
    };
    let t = Instant::now();
    let bars = super::generate::Bars(std::sync::Mutex::new(None));
    let r = evr_generator::dataset::generate(&p, &lists, &opts, &bars)?;
    let secs = t.elapsed().as_secs_f64();
    let frames = r.frames_rendered as f64;
    // Projection to the full profile: spawn sampling per house, episode time and bytes per frame.
    let full_houses: usize = Split::ALL.iter().map(|s| full.split(*s).houses).sum();
    let full_frames: f64 = Split::ALL
        .iter()
        .map(|s| {
            let c = full.split(*s);
            c.total() as f64 * (1 + c.random_paths) as f64 * (full.nav.steps + 1) as f64
        })
        .sum();
    let spawn_per_house = r.spawn_seconds / n as f64;
    let frame_s = r.episode_seconds / frames.max(1.0);
    let bytes_per_frame = r.bytes as f64 / frames.max(1.0);
    let projected_s = spawn_per_house * full_houses as f64 + frame_s * full_frames;
    let out = serde_json::json!({
        "bench": "generate",
        "profile": full.name,
        "houses": n,
        "workers": opts.workers,
        "instances": r.instances.values().sum::<u64>(),
        "frames": r.frames_rendered,
        "bytes": r.bytes,
        "seconds": secs,
        "spawn_seconds": r.spawn_seconds,
        "episode_seconds": r.episode_seconds,
        "frames_per_second": frames / r.episode_seconds.max(1e-9),
        "mb_per_second": r.bytes as f64 / 1e6 / r.episode_seconds.max(1e-9),
        "projected_paper_frames": full_frames,
        "projected_paper_minutes": projected_s / 60.0,
        "projected_paper_gb": bytes_per_frame * full_frames / 1e9,
    });
    println!("{out}");
    Ok(())
}
