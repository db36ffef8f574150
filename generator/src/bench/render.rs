//! `evr bench render`: spawn-like views of a profile's first train houses rendered at its size
//! (RGB + ids + depth read back, plus the target's amodal mask on the canvas) through
//! [`crate::render::bench`], summed over the houses.
use super::{random_target, spawn_like_pose};
use crate::error::{Error, Result};
use crate::house::build_scene;
use crate::render::RendererOptions;
use crate::render::bench::{BenchOptions, bench};
use crate::world::World;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::rng::Rng;
use serde::Serialize;

/// What to measure.
#[derive(Debug, Clone, Default)]
pub struct RenderBenchOptions {
    /// Houses to render, the first ones of the train list (0 counts as 1).
    pub houses: usize,
    /// Frames per house.
    pub frames: usize,
    /// Worker threads, each with its own device.
    pub threads: usize,
    /// Backend and adapter.
    pub renderer: RendererOptions,
}

/// The measurements (the JSON line of `evr bench render`, less its `bench` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RenderBench {
    /// Profile name.
    pub profile: String,
    /// Backend in use.
    pub backend: String,
    /// Adapter description.
    pub adapter: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Canvas border.
    pub border: u32,
    /// Houses rendered.
    pub houses: usize,
    /// Mean triangles per house.
    pub triangles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Frames rendered, all houses.
    pub frames: usize,
    /// Seconds of rendering, all houses (set-up excluded).
    pub seconds: f64,
    /// frames / seconds.
    pub frames_per_second: f64,
}

/// Renders `o.frames` spawn-like poses around one random target of each house.
pub fn render_bench(
    profile: &Profile,
    lists: &HouseLists,
    o: &RenderBenchOptions,
) -> Result<RenderBench> {
    let ids = lists.for_profile(profile, Split::Train)?;
    let mut reports = Vec::new();
    for id in ids.iter().take(o.houses.max(1)) {
        let w = World::generate(profile, id)?;
        let h = &w.house;
        let mut rng = Rng::derived(profile.seed, "bench/render", h.index);
        let target = random_target(h, &mut rng).ok_or_else(|| Error::House {
            id: id.clone(),
            message: "no target object to look at".into(),
        })?;
        let c = (target.center[0], target.center[1]);
        // A bounded number of draws: a target in a cramped corner may have few free poses.
        let poses: Vec<_> = (0..o.frames * 20)
            .filter_map(|_| spawn_like_pose(profile, &w, &mut rng, c))
            .take(o.frames)
            .collect();
        let opts = BenchOptions {
            renderer: o.renderer.clone(),
            threads: o.threads,
            target: Some(target.id()),
        };
        let r = bench(&build_scene(h), &profile.camera, &poses, &opts)?;
        tracing::info!(
            "{id}: {:.1} frames/s ({} triangles)",
            r.frames_per_second,
            r.triangles
        );
        reports.push(r);
    }
    let first = reports
        .first()
        .ok_or_else(|| Error::invalid("bench render", "the profile has no train houses"))?;
    let frames: usize = reports.iter().map(|r| r.frames).sum();
    let seconds: f64 = reports.iter().map(|r| r.seconds).sum();
    Ok(RenderBench {
        profile: profile.name.clone(),
        backend: first.backend.clone(),
        adapter: first.adapter.clone(),
        width: first.width,
        height: first.height,
        border: first.border,
        houses: reports.len(),
        triangles: reports.iter().map(|r| r.triangles).sum::<usize>() / reports.len(),
        threads: first.threads,
        frames,
        seconds,
        frames_per_second: frames as f64 / seconds,
    })
}
