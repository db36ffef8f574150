//! `evr bench houses`: every house of a profile synthesised with its navigation grid (in
//! parallel), then shortest-path queries timed from spawn-like poses.
use super::{random_target, spawn_like_pose};
use crate::error::Result;
use crate::world::World;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::rng::Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// The measurements (the JSON line of `evr bench houses`, less its `bench` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HousesBench {
    /// Profile name.
    pub profile: String,
    /// Houses synthesised (all splits).
    pub houses: usize,
    /// Synthesis attempts (a house is redrawn until its layout is valid).
    pub attempts: u32,
    /// Rayon threads.
    pub threads: usize,
    /// Wall seconds of the synthesis.
    pub seconds: f64,
    /// houses / seconds.
    pub houses_per_second: f64,
    /// Queries timed.
    pub shortest_path_queries: usize,
    /// Queries that found a path.
    pub shortest_path_found: usize,
    /// Median actions of the paths found.
    pub shortest_path_median_len: usize,
    /// Median ms per query.
    pub shortest_path_median_ms: f64,
    /// 90th percentile ms per query.
    pub shortest_path_p90_ms: f64,
    /// Slowest query, ms.
    pub shortest_path_max_ms: f64,
    /// Wall seconds of all queries (in parallel).
    pub shortest_path_seconds: f64,
}

/// Synthesises every house of `profile`, then times `queries` shortest-path queries.
pub fn houses_bench(profile: &Profile, lists: &HouseLists, queries: usize) -> Result<HousesBench> {
    let mut ids = Vec::new();
    for s in Split::ALL {
        ids.extend(lists.for_profile(profile, s)?);
    }
    let t0 = Instant::now();
    let built: Vec<World> = ids
        .par_iter()
        .map(|id| World::generate(profile, id))
        .collect::<Result<_>>()?;
    let synth_s = t0.elapsed().as_secs_f64();
    let attempts: u32 = built.iter().map(|w| w.house.attempt + 1).sum();
    // Queries: round-robin over houses and their target objects, seeded. Houses without
    // targets are passed over; with none at all there is nothing to query.
    let any_target = built
        .iter()
        .any(|w| w.house.objects.iter().any(|o| o.category().is_some()));
    let mut jobs = Vec::new();
    let mut rng = Rng::derived(profile.seed, "bench/paths", 0);
    let mut k = 0usize;
    while jobs.len() < queries && any_target {
        let w = &built[k % built.len()];
        if let Some(o) = random_target(&w.house, &mut rng) {
            let c = (o.center[0], o.center[1]);
            // Spawns must see their target (visibility ≥ 0.2), so time queries with a
            // wall-free line of sight, like the generator's spawns.
            let pose = spawn_like_pose(profile, w, &mut rng, c)
                .filter(|p| w.house.wall_line_of_sight((p.x, p.z), c));
            if let Some(p) = pose {
                jobs.push((k % built.len(), p, w.goal(o.id())?));
            }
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
    let mut lens: Vec<usize> = times.iter().filter(|t| t.2).map(|t| t.1).collect();
    lens.sort_unstable();
    Ok(HousesBench {
        profile: profile.name.clone(),
        houses: built.len(),
        attempts,
        threads: rayon::current_num_threads(),
        seconds: synth_s,
        houses_per_second: built.len() as f64 / synth_s,
        shortest_path_queries: times.len(),
        shortest_path_found: lens.len(),
        shortest_path_median_len: lens.get(lens.len() / 2).copied().unwrap_or(0),
        shortest_path_median_ms: q(0.5),
        shortest_path_p90_ms: q(0.9),
        shortest_path_max_ms: q(1.0),
        shortest_path_seconds: paths_s,
    })
}
