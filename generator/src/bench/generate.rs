//! `evr bench generate`: end-to-end generation (spawns, renders, JPEG, RLE, Parquet) of each
//! split's first houses with proportional quotas, each split projected to its full size; and
//! the scratch datasets of the trainer's benchmarks.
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
    /// Houses to generate in all, shared among the splits in proportion to their house counts
    /// (at least one each).
    pub houses: usize,
    /// Scratch output folder (emptied first).
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    pub workers: Option<usize>,
    /// Backend and adapter.
    pub renderer: RendererOptions,
}

/// One split's sample: its first houses, generated alone.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitSample {
    /// The split.
    pub split: String,
    /// Houses generated (of the full split's).
    pub houses: usize,
    /// Houses of the full split.
    pub full_houses: usize,
    /// Instances generated.
    pub instances: u64,
    /// Frames written.
    pub frames: u64,
    /// Distinct frames drawn for them (an instance's paths share repeated poses).
    pub frames_drawn: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Seconds sampling spawns.
    pub spawn_seconds: f64,
    /// Seconds rendering and writing episodes.
    pub episode_seconds: f64,
    /// Frames of the full split, every episode kind.
    pub full_frames: f64,
    /// Minutes the full split would take: its spawn seconds per house times its houses, its
    /// episode seconds per frame times its frames.
    pub projected_minutes: f64,
}

/// The measurements (the JSON line of `evr bench generate`, less its `bench` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GenerateBench {
    /// The full profile's name.
    pub profile: String,
    /// Houses generated, all splits.
    pub houses: usize,
    /// Worker threads.
    pub workers: usize,
    /// Instances generated.
    pub instances: u64,
    /// Frames written.
    pub frames: u64,
    /// Distinct frames drawn for them.
    pub frames_drawn: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Wall seconds of the whole benchmark.
    pub seconds: f64,
    /// Seconds sampling spawns.
    pub spawn_seconds: f64,
    /// Seconds rendering and writing episodes.
    pub episode_seconds: f64,
    /// Frames written per episode second.
    pub frames_per_second: f64,
    /// Frames drawn per episode second: the rate to set against `evr bench render`'s.
    pub drawn_per_second: f64,
    /// MB written per episode second.
    pub mb_per_second: f64,
    /// Each split's sample and projection.
    pub splits: Vec<SplitSample>,
    /// Frames of the full profile, all splits and episode kinds.
    pub projected_paper_frames: f64,
    /// Minutes the full profile would take: the splits' projections added.
    pub projected_paper_minutes: f64,
    /// GB the full profile would take at the measured bytes per frame.
    pub projected_paper_gb: f64,
}

/// The houses each split's sample takes from `houses` in all: in proportion to the splits'
/// house counts, rounded, at least one and at most the split's.
pub fn houses_per_split(full: &Profile, houses: usize) -> Vec<(Split, usize)> {
    let total: usize = Split::ALL.iter().map(|s| full.split(*s).houses).sum();
    Split::ALL
        .iter()
        .map(|&s| {
            let n = full.split(s).houses;
            let share = (houses as f64 * n as f64 / total.max(1) as f64).round() as usize;
            (s, share.clamp(1, n.max(1)))
        })
        .collect()
}

/// Frames of a split, every episode kind (the shortest path and its random paths, T + 1 each).
fn split_frames(p: &Profile, s: Split) -> f64 {
    let c = p.split(s);
    c.total() as f64 * (1 + c.random_paths) as f64 * (p.nav.steps + 1) as f64
}

/// Generates each split's first houses of `full` (quotas scaled, [`houses_per_split`]) into
/// `o.out` (removed first), one split at a time, and projects each split to its full size:
/// planning costs differ by split (the test split's easy/hard balance, its random paths), so a
/// train-only sample would misjudge the whole.
pub fn generate_bench(
    full: &Profile,
    lists: &HouseLists,
    o: &GenerateBenchOptions,
    progress: &dyn Progress,
) -> Result<GenerateBench> {
    let workers = o.workers.unwrap_or_else(all_cores);
    // A missing folder is what we want; any other problem shows when generating into it.
    let _ = std::fs::remove_dir_all(&o.out);
    let t = Instant::now();
    let mut splits = Vec::new();
    for (s, n) in houses_per_split(full, o.houses) {
        let mut p = full.clone();
        p.name = format!("{}-bench", full.name);
        p.splits.insert(s, full.split(s).first_houses(n));
        let opts = GenerateOptions {
            out: o.out.join(s.name()),
            shard: ShardSpec::ALL,
            workers,
            renderer: o.renderer.clone(),
            splits: vec![s],
            plan_only: false,
        };
        let r = dataset::generate(&p, lists, &opts, progress)?;
        splits.push(sample(full, s, n, &r));
    }
    let sum = |f: fn(&SplitSample) -> f64| splits.iter().map(f).sum::<f64>();
    let (frames, bytes) = (sum(|x| x.frames as f64), sum(|x| x.bytes as f64));
    let (spawn_seconds, episode_seconds) = (sum(|x| x.spawn_seconds), sum(|x| x.episode_seconds));
    let full_frames = sum(|x| x.full_frames);
    Ok(GenerateBench {
        profile: full.name.clone(),
        houses: splits.iter().map(|x| x.houses).sum(),
        workers,
        instances: splits.iter().map(|x| x.instances).sum(),
        frames: frames as u64,
        frames_drawn: splits.iter().map(|x| x.frames_drawn).sum(),
        bytes: bytes as u64,
        seconds: t.elapsed().as_secs_f64(),
        spawn_seconds,
        episode_seconds,
        frames_per_second: frames / episode_seconds.max(1e-9),
        drawn_per_second: sum(|x| x.frames_drawn as f64) / episode_seconds.max(1e-9),
        mb_per_second: bytes / 1e6 / episode_seconds.max(1e-9),
        projected_paper_frames: full_frames,
        projected_paper_minutes: sum(|x| x.projected_minutes),
        projected_paper_gb: bytes / frames.max(1.0) * full_frames / 1e9,
        splits,
    })
}

/// One split's sample from its generation report, projected to the full split.
fn sample(full: &Profile, s: Split, houses: usize, r: &dataset::GenerateReport) -> SplitSample {
    let full_houses = full.split(s).houses;
    let full_frames = split_frames(full, s);
    let frames = r.frames_written;
    let projected_s = r.spawn_seconds / houses.max(1) as f64 * full_houses as f64
        + r.episode_seconds / frames.max(1) as f64 * full_frames;
    SplitSample {
        split: s.name().into(),
        houses,
        full_houses,
        instances: r.instances.values().sum(),
        frames,
        frames_drawn: r.frames_drawn,
        bytes: r.bytes,
        spawn_seconds: r.spawn_seconds,
        episode_seconds: r.episode_seconds,
        full_frames,
        projected_minutes: projected_s / 60.0,
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Profile {
        let m = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests");
        Profile::resolve("paper", &m).unwrap()
    }

    #[test]
    fn the_sample_takes_every_split_in_proportion() {
        let p = paper();
        // 400 / 50 / 100 houses.
        let n = houses_per_split(&p, 22);
        assert_eq!(
            n,
            vec![(Split::Train, 16), (Split::Val, 2), (Split::Test, 4)]
        );
        // Never an empty split, never more than a split holds.
        assert_eq!(
            houses_per_split(&p, 1),
            vec![(Split::Train, 1), (Split::Val, 1), (Split::Test, 1)]
        );
        assert_eq!(houses_per_split(&p, 10_000)[1], (Split::Val, 50));
    }

    #[test]
    fn each_split_is_projected_from_its_own_costs() {
        let p = paper();
        let r = dataset::GenerateReport {
            frames_written: 1_100,
            spawn_seconds: 20.0,
            episode_seconds: 11.0,
            ..Default::default()
        };
        let s = sample(&p, Split::Test, 4, &r);
        // Test: 2,170 instances × (1 + 5 random paths) × 11 frames; 100 houses.
        assert_eq!(s.full_frames, 2170.0 * 6.0 * 11.0);
        let want = (20.0 / 4.0 * 100.0 + 11.0 / 1100.0 * s.full_frames) / 60.0;
        assert!(
            (s.projected_minutes - want).abs() < 1e-9,
            "{}",
            s.projected_minutes
        );
    }
}
