//! Navigation (spec §3, §5): the occupancy grid with the agent's radius, collision-checked
//! actions, shortest paths to the goal set and random paths.
mod grid;
mod path;

pub use grid::{Axes, NavGrid};
pub use path::{Goal, PlanError, StepRecord, pad_path, random_actions, rollout, shortest_path};

use crate::house::HouseSpec;

/// Navigation validity of a house for an agent of `radius` on a grid of `cell` metres: every
/// room and every doorway lies in one connected free space, and every target object has free,
/// reachable floor within `goal_m` of its footprint (so it is within 6 m of reachable free
/// space, too).
pub fn check_house(house: &HouseSpec, radius: f32, cell: f32, goal_m: f32) -> Result<(), String> {
    let grid = NavGrid::build(house, radius, cell);
    let main = grid.main_component();
    if main == 0 {
        return Err("no free floor at all".into());
    }
    for room in &house.rooms {
        if !grid.any_in(&room.interior, |c| c == main) {
            return Err(format!(
                "room {} ({}) is cut off",
                room.index,
                room.kind.name()
            ));
        }
    }
    for (i, d) in house.doors.iter().enumerate() {
        if !grid.any_in(&d.zone(0.05), |c| c == main) {
            return Err(format!("doorway {i} is not passable"));
        }
    }
    for o in house.objects.iter().filter(|o| o.category().is_some()) {
        let near = o.footprint.expand(goal_m);
        let ok = grid.any_cell_in(&near, |x, z, c| {
            c == main && o.footprint.dist(x, z) <= goal_m
        });
        if !ok {
            return Err(format!(
                "target {} ({}) has no reachable floor within {goal_m} m",
                o.index, o.family
            ));
        }
    }
    Ok(())
}

/// Position quantum of the shortest-path search's state deduplication, metres.
pub const PLAN_QUANTUM_M: f32 = 0.02;
/// Expansion budget of one shortest-path search.
pub const PLAN_BUDGET: usize = 400_000;

/// Draws a free pose in the main component at a floor distance in `dist_m` = [min, max] from
/// `target` (x, z), facing it with a yaw offset whose magnitude lies in `yaw_off_deg` = [lo, hi]
/// (either side); None after `tries` failures.
pub fn sample_pose_near(
    grid: &NavGrid,
    rng: &mut evr_core::rng::Rng,
    target: (f32, f32),
    dist_m: (f32, f32),
    yaw_off_deg: (f32, f32),
    tries: usize,
) -> Option<evr_core::pose::Pose> {
    for _ in 0..tries {
        let r = rng.range(dist_m.0, dist_m.1);
        let a = rng.range(0.0, std::f32::consts::TAU);
        let (x, z) = (target.0 + r * a.cos(), target.1 + r * a.sin());
        if grid.component(x, z) != grid.main_component() || grid.main_component() == 0 {
            continue;
        }
        let off = rng.range(-1.0, 1.0);
        let mag = yaw_off_deg.0 + (yaw_off_deg.1 - yaw_off_deg.0) * off.abs();
        let facing = evr_core::pose::Pose::new(x, z, 0.0).yaw_towards(target.0, target.1);
        return Some(evr_core::pose::Pose::new(x, z, facing + mag.copysign(off)));
    }
    None
}
