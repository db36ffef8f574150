//! `evr bench generate`: end-to-end generation (spawns, renders, JPEG, RLE, Parquet) of a
//! profile's first train houses with proportional quotas, projected to the whole profile; and
//! the scratch datasets of the trainer's benchmarks, made the same way.
use crate::dataset::{self, GenerateOptions, ShardSpec, all_cores};
use crate::error::Result;
use crate::render::RendererOptions;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::progress::Progress;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The bench profile: the first `houses` train houses of `full` with its train quotas scaled
/// to them and every episode kind of the full profile (random paths as in its test split), so
/// that per-frame costs are real.
pub fn bench_profile(full: &Profile, houses: usize) -> Profile {
    let mut p = full.clone();
    p.name = format!("{}-bench", full.name);
    p.splits
        .insert(Split::Train, full.split(Split::Train).first_houses(houses));
    p
}

/// What to measure.
#[derive(Debug, Clone)]
pub struct GenerateBenchOptions {
    /// Train houses to generate.
    pub houses: usize,
    /// Scratch output folder (emptied first).
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    pub workers: Option<usize>,
    /// Backend and adapter.
    pub renderer: RendererOptions,
}

/// The measurements (the JSON line of `evr bench generate`, less its `bench` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GenerateBench {
    /// The full profile's name.
    pub profile: String,
    /// Houses generated.
    pub houses: usize,
    /// Worker threads.
    pub workers: usize,
    /// Instances generated.
    pub instances: u64,
    /// Frames rendered.
    pub frames: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Wall seconds of the whole run.
    pub seconds: f64,
    /// Seconds sampling spawns.
    pub spawn_seconds: f64,
    /// Seconds rendering and writing episodes.
    pub episode_seconds: f64,
    /// Frames per episode second.
    pub frames_per_second: f64,
    /// MB written per episode second.
    pub mb_per_second: f64,
    /// Frames of the full profile, all splits and episode kinds.
    pub projected_paper_frames: f64,
    /// Minutes the full profile would take: spawn sampling per house, episode time per frame.
    pub projected_paper_minutes: f64,
    /// GB the full profile would take at the measured bytes per frame.
    pub projected_paper_gb: f64,
}

/// Generates the bench profile of `full` into `o.out` (removed first) and projects the run
/// to the whole of `full`.
pub fn generate_bench(
    full: &Profile,
    lists: &HouseLists,
    o: &GenerateBenchOptions,
    progress: &dyn Progress,
) -> Result<GenerateBench> {
    let p = bench_profile(full, o.houses);
    let n = p.split(Split::Train).houses;
    // A missing folder is what we want; any other problem shows when generating into it.
    let _ = std::fs::remove_dir_all(&o.out);
    let opts = GenerateOptions {
        out: o.out.clone(),
        shard: ShardSpec::ALL,
        workers: o.workers.unwrap_or_else(all_cores),
        renderer: o.renderer.clone(),
        splits: vec![Split::Train],
        plan_only: false,
    };
    let t = Instant::now();
    let r = dataset::generate(&p, lists, &opts, progress)?;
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
    Ok(GenerateBench {
        profile: full.name.clone(),
        houses: n,
        workers: opts.workers,
        instances: r.instances.values().sum(),
        frames: r.frames_rendered,
        bytes: r.bytes,
        seconds: secs,
        spawn_seconds: r.spawn_seconds,
        episode_seconds: r.episode_seconds,
        frames_per_second: frames / r.episode_seconds.max(1e-9),
        mb_per_second: r.bytes as f64 / 1e6 / r.episode_seconds.max(1e-9),
        projected_paper_frames: full_frames,
        projected_paper_minutes: projected_s / 60.0,
        projected_paper_gb: bytes_per_frame * full_frames / 1e9,
    })
}

/// `<out>/<profile>`: a train-only dataset of `full`'s first `houses` houses for the trainer's
/// benchmarks, generated on first use and reused after (two workers, as on a small box).
pub fn scratch_dataset(
    full: &Profile,
    lists: &HouseLists,
    houses: usize,
    out: &Path,
    renderer: &RendererOptions,
    progress: &dyn Progress,
) -> Result<PathBuf> {
    let dir = out.join(&full.name);
    if dir.join(evr_core::shards::MANIFEST_FILE).is_file() {
        return Ok(dir);
    }
    let opts = GenerateOptions {
        out: dir.clone(),
        shard: ShardSpec::ALL,
        workers: 2,
        renderer: renderer.clone(),
        splits: vec![Split::Train],
        plan_only: false,
    };
    dataset::generate(&bench_profile(full, houses), lists, &opts, progress)?;
    Ok(dir)
}
