//! The generator's benchmarks — house synthesis and shortest paths (`evr bench houses`),
//! rendering houses (`evr bench render`), end-to-end generation (`evr bench generate`) — and
//! the scratch datasets the trainer's benchmarks read. Each returns a report that the CLI
//! prints as one JSON line.
//!
//! Benchmark poses are spawn-like: in the profile's spawn ring around a target object, facing
//! it, drawn by the spawn sampler's own [`nav::sample_pose_near`] (through [`spawn_like_pose`]).
//! They skip the visibility test of real spawns, which would need a render per pose.
#[cfg(feature = "render")]
pub mod generate;
pub mod houses;
#[cfg(feature = "render")]
pub mod render;

use crate::house::{HouseSpec, Object};
use crate::nav;
use crate::world::World;
use evr_core::pose::Pose;
use evr_core::profile::Profile;
use evr_core::rng::Rng;

/// Yaw offset of a benchmark pose from facing its target's centre, degrees: the target stays
/// in view, as a spawn's does.
pub const YAW_OFFSET_DEG: (f32, f32) = (0.0, 20.0);
/// Ring draws per benchmark pose before giving up on it.
pub const POSE_TRIES: usize = 50;

/// A target object of `house` drawn from `rng` (None, drawing nothing, when it has none).
pub fn random_target<'a>(house: &'a HouseSpec, rng: &mut Rng) -> Option<&'a Object> {
    let targets: Vec<&Object> = house
        .objects
        .iter()
        .filter(|o| o.category().is_some())
        .collect();
    if targets.is_empty() {
        return None;
    }
    Some(targets[rng.below(targets.len())])
}

/// A pose in `profile`'s spawn ring around `target` (floor x, z), facing it within
/// [`YAW_OFFSET_DEG`]; None when [`POSE_TRIES`] draws found no free cell.
pub fn spawn_like_pose(
    profile: &Profile,
    world: &World,
    rng: &mut Rng,
    target: (f32, f32),
) -> Option<Pose> {
    let s = &profile.spawn;
    nav::sample_pose_near(
        &world.grid,
        rng,
        target,
        (s.min_dist_m, s.max_dist_m),
        YAW_OFFSET_DEG,
        POSE_TRIES,
    )
}
