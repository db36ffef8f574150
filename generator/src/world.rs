//! The world an agent lives in: one house with its navigation grid, built from a profile's
//! agent radius, grid cell and goal radius. Everything that moves an agent — spawn sampling,
//! dataset episodes, `evr render`, the RL environment and rollouts — goes through [`World`], so
//! "build the grid", "plan the shortest path" and "roll out, then prepend the start" exist once.
use crate::error::{Error, Result};
use crate::house::{HouseSpec, Object};
use crate::nav::{self, Goal, NavGrid, PlanError};
use evr_core::actions::{Action, ActionConfig};
use evr_core::camera::CameraConfig;
use evr_core::pose::Pose;
use evr_core::profile::{NavConfig, Profile};
use evr_core::rng::Rng;
use std::sync::Arc;

/// Generates house `id` of a profile: the first attempt that is a valid layout and passes the
/// navigation check for the profile's agent radius, grid cell and goal radius.
pub fn generate_house(p: &Profile, id: &str) -> Result<HouseSpec> {
    let (radius, cell, goal) = (p.actions.agent_radius_m, p.nav.cell_m, p.nav.goal_radius_m);
    HouseSpec::generate(p.seed, id, &|h| nav::check_house(h, radius, cell, goal))
}

/// The random stream of the `k`-th random path of an instance (spec §5).
pub fn random_path_rng(p: &Profile, instance_id: &str, k: u32) -> Rng {
    Rng::derived(p.seed, &format!("random/{instance_id}"), k as u64)
}

/// A T-step path executed from its start: T actions, T+1 poses (the start first) and a
/// collision flag per action.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The executed actions a_1 … a_T.
    pub actions: Vec<Action>,
    /// Poses p_0 (the start) … p_T.
    pub poses: Vec<Pose>,
    /// True where action t was blocked and the pose did not change.
    pub collided: Vec<bool>,
}

/// A house, its navigation grid and the agent and camera settings of a profile.
#[derive(Debug, Clone)]
pub struct World {
    /// The house.
    pub house: HouseSpec,
    /// Occupancy grid for the profile's agent radius and cell size.
    pub grid: NavGrid,
    /// Action magnitudes and agent radius.
    pub actions: ActionConfig,
    /// Grid cell, goal radius and episode length T.
    pub nav: NavConfig,
    /// The camera (field of view for the goal set).
    pub camera: CameraConfig,
    /// Wall rectangles, shared by every goal's line-of-sight test.
    walls: Arc<[crate::geom::Rect]>,
}

impl World {
    /// Generates house `id` of the profile and builds its world.
    pub fn generate(p: &Profile, id: &str) -> Result<World> {
        Ok(World::new(p, generate_house(p, id)?))
    }

    /// The world of an existing house under a profile's settings.
    pub fn new(p: &Profile, house: HouseSpec) -> World {
        let grid = NavGrid::build(&house, p.actions.agent_radius_m, p.nav.cell_m);
        let walls = house.walls().into();
        World {
            house,
            grid,
            actions: p.actions,
            nav: p.nav,
            camera: p.camera,
            walls,
        }
    }

    /// Episode length T.
    pub fn steps(&self) -> usize {
        self.nav.steps
    }

    /// The target object with instance id `object_id`.
    pub fn object(&self, object_id: u32) -> Result<&Object> {
        self.house
            .object_by_id(object_id)
            .ok_or_else(|| Error::House {
                id: self.house.id.clone(),
                message: format!("no object with instance id {object_id}"),
            })
    }

    /// The goal set of a target (spec §5, `docs/world.md`): near its footprint, facing it, with
    /// no wall between the camera and its centre.
    pub fn goal(&self, object_id: u32) -> Result<Goal> {
        let o = self.object(object_id)?;
        Ok(Goal::for_target(
            o,
            self.nav.goal_radius_m,
            self.camera.hfov_deg,
            self.walls.clone(),
        ))
    }

    /// Fewest actions from `from` to the goal set of `object_id` (unpadded).
    pub fn shortest_path(&self, from: Pose, object_id: u32) -> Result<Vec<Action>> {
        let goal = self.goal(object_id)?;
        self.plan(from, &goal).map_err(|e| Error::House {
            id: self.house.id.clone(),
            message: format!("no path to object {object_id} from {from}: {e}"),
        })
    }

    /// Like [`World::shortest_path`] with a prepared goal, keeping the planner's reason.
    pub fn plan(&self, from: Pose, goal: &Goal) -> std::result::Result<Vec<Action>, PlanError> {
        nav::shortest_path(
            &self.grid,
            from,
            goal,
            &self.actions,
            nav::PLAN_QUANTUM_M,
            nav::PLAN_BUDGET,
        )
    }

    /// T uniformly random actions drawn from `rng` (see [`random_path_rng`]).
    pub fn random_path(&self, rng: &mut Rng) -> Vec<Action> {
        nav::random_actions(rng, self.nav.steps)
    }

    /// One collision-checked action: the new pose and whether the move was blocked.
    pub fn step(&self, pose: Pose, action: Action) -> (Pose, bool) {
        self.grid.step(pose, action, &self.actions)
    }

    /// Executes a path from `start` as a T-step episode: a shorter path is padded with
    /// alternating turns (spec §5), a longer one cut at T.
    pub fn trajectory(&self, start: Pose, actions: &[Action]) -> Trajectory {
        let t = self.nav.steps;
        self.execute(start, &nav::pad_path(&actions[..t.min(actions.len())], t))
    }

    /// Executes `actions` from `start` as they are (any length).
    pub fn execute(&self, start: Pose, actions: &[Action]) -> Trajectory {
        let steps = nav::rollout(&self.grid, start, actions, &self.actions);
        let mut poses = Vec::with_capacity(actions.len() + 1);
        poses.push(start);
        poses.extend(steps.iter().map(|s| s.pose));
        Trajectory {
            actions: actions.to_vec(),
            poses,
            collided: steps.iter().map(|s| s.collided).collect(),
        }
    }
}
