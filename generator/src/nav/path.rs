//! Shortest paths to the goal set (A* over the pose lattice of the six actions) and random paths.
use super::NavGrid;
use crate::geom::Rect;
use evr_core::actions::{Action, ActionConfig};
use evr_core::pose::{Pose, angle_diff_deg};
use evr_core::rng::Rng;
use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::sync::Arc;

/// The goal set of spec §5: poses within `radius` of the target's floor footprint whose
/// horizontal field of view contains the target's centre, with no wall on the floor segment
/// from the camera to that centre (`docs/world.md`).
///
/// Only the horizontal field of view is tested: with the camera at 1.2 m and a 60° horizontal
/// field of view (≈ 51° vertical at 800×640), the centre of a low object (a chair seat at
/// 0.45 m) leaves the frame at the bottom whenever the agent is closer than ~1.6 m, which would
/// make small targets' goal sets empty. Walls are full-height, so a wall crossing the sight
/// line hides the centre at any eye height; furniture is not tested here (spawn sampling
/// confirms the final pose of a shortest path with the mask renderer).
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Target footprint.
    pub footprint: Rect,
    /// Target centre (x, z).
    pub center: (f32, f32),
    /// Goal radius around the footprint, metres.
    pub radius: f32,
    /// Half the horizontal field of view, degrees.
    pub half_fov_deg: f32,
    /// Floor rectangles of the walls that block the line of sight.
    pub walls: Arc<[Rect]>,
}

impl Goal {
    /// The goal set of a target object: goal radius `radius_m`, horizontal field of view
    /// `hfov_deg`, line of sight against `walls`.
    pub fn for_target(
        o: &crate::house::Object,
        radius_m: f32,
        hfov_deg: f32,
        walls: Arc<[Rect]>,
    ) -> Goal {
        Goal {
            footprint: o.footprint,
            center: (o.center[0], o.center[1]),
            radius: radius_m,
            half_fov_deg: hfov_deg / 2.0,
            walls,
        }
    }
    /// True when `p` is in the goal set (cheap tests first, the wall test last).
    pub fn reached(&self, p: &Pose) -> bool {
        self.footprint.dist(p.x, p.z) <= self.radius
            && angle_diff_deg(p.yaw_towards(self.center.0, self.center.1), p.yaw_deg).abs()
                <= self.half_fov_deg
            && self
                .walls
                .iter()
                .all(|w| !w.intersects_segment((p.x, p.z), self.center))
    }
}

/// Octile distance over-estimates the Euclidean one by at most this factor.
const OCTILE_MAX_RATIO: f32 = 1.0824;

/// Geodesic distance (metres, octile moves over free cells of one component) from every cell
/// to the goal region; `f32::INFINITY` where the region cannot be reached.
fn distance_field(grid: &NavGrid, goal: &Goal, comp: u32) -> Vec<f32> {
    let n = grid.nx * grid.nz;
    let labels = grid.labels();
    let mut dist = vec![f32::INFINITY; n];
    let mut heap = BinaryHeap::new();
    let region = goal.footprint.expand(goal.radius + grid.cell);
    for (x, z, c) in grid.cells_in(&region) {
        if c == comp && goal.footprint.dist(x, z) <= goal.radius + grid.cell {
            if let Some(i) = grid.cell_of(x, z) {
                dist[i] = 0.0;
                heap.push((Reverse(0u32), i));
            }
        }
    }
    // Integer costs (straight 1000, diagonal 1414 per cell) keep the ordering exact.
    let unit = grid.cell / 1000.0;
    const STEPS: [(i64, i64, u32); 8] = [
        (1, 0, 1000),
        (-1, 0, 1000),
        (0, 1, 1000),
        (0, -1, 1000),
        (1, 1, 1414),
        (1, -1, 1414),
        (-1, 1, 1414),
        (-1, -1, 1414),
    ];
    while let Some((Reverse(d), i)) = heap.pop() {
        if d as f32 * unit > dist[i] {
            continue;
        }
        let (ci, cj) = ((i % grid.nx) as i64, (i / grid.nx) as i64);
        for (dx, dz, w) in STEPS {
            let (ni, nj) = (ci + dx, cj + dz);
            if ni < 0 || nj < 0 || ni >= grid.nx as i64 || nj >= grid.nz as i64 {
                continue;
            }
            let k = nj as usize * grid.nx + ni as usize;
            if labels[k] != comp {
                continue;
            }
            let nd = d + w;
            if (nd as f32 * unit) < dist[k] {
                dist[k] = nd as f32 * unit;
                heap.push((Reverse(nd), k));
            }
        }
    }
    dist
}

/// Admissible A* heuristic from the geodesic field: a lower bound on the remaining moves
/// (octile ratio and one and a half cells of slack for continuous positions).
fn heuristic(grid: &NavGrid, field: &[f32], p: &Pose, move_m: f32) -> u32 {
    let d = grid.cell_of(p.x, p.z).map(|c| field[c]).unwrap_or(0.0);
    if !d.is_finite() {
        return u32::MAX / 4;
    }
    let lower = d / OCTILE_MAX_RATIO - 1.5 * grid.cell;
    if lower <= 0.0 {
        0
    } else {
        (lower / move_m - 1e-4).ceil() as u32
    }
}

/// Why no path was found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// The start pose itself is not free.
    #[error("start pose is not on free floor")]
    StartBlocked,
    /// The search space was exhausted without reaching the goal.
    #[error("goal unreachable")]
    Unreachable,
    /// The expansion budget ran out.
    #[error("search budget of {0} expansions exhausted")]
    Budget(usize),
}

struct Node {
    pose: Pose,
    parent: u32,
    action: u8,
    g: u32,
}

/// Fewest actions from `start` to the goal set. States are deduplicated on (position quantised
/// to `quantum` metres, heading); the returned poses are the exact continuous ones.
pub fn shortest_path(
    grid: &NavGrid,
    start: Pose,
    goal: &Goal,
    cfg: &ActionConfig,
    quantum: f32,
    max_expansions: usize,
) -> Result<Vec<Action>, PlanError> {
    if !grid.is_free(start.x, start.z) {
        return Err(PlanError::StartBlocked);
    }
    // Cheap exit: no goal-region floor in the start's connected component.
    let comp = grid.component(start.x, start.z);
    let region = goal.footprint.expand(goal.radius);
    if !grid.any_cell_in(&region, |x, z, c| {
        c == comp && goal.footprint.dist(x, z) <= goal.radius
    }) {
        return Err(PlanError::Unreachable);
    }
    // Phase 1: the cheap Euclidean bound solves most queries within a small budget; phase 2
    // pays for the geodesic field only when walls force a detour.
    let euclid = |p: &Pose| {
        let d = goal.footprint.dist(p.x, p.z) - goal.radius;
        if d <= 0.0 {
            0
        } else {
            (d / cfg.move_m - 1e-4).ceil() as u32
        }
    };
    let quick = (max_expansions / 10).max(1000);
    match astar(
        grid,
        start,
        goal,
        cfg,
        quantum,
        quick.min(max_expansions),
        euclid,
    ) {
        Err(PlanError::Budget(_)) if quick < max_expansions => {}
        r => return r,
    }
    let field = distance_field(grid, goal, comp);
    astar(grid, start, goal, cfg, quantum, max_expansions, |p| {
        heuristic(grid, &field, p, cfg.move_m)
    })
}

/// The collision-free successors of a lattice state: (action, pose, heading index), with the
/// yaw recomputed from the heading index so turns never accumulate rounding.
fn successors<'a>(
    grid: &'a NavGrid,
    start_yaw: f32,
    pose: Pose,
    k: i32,
    cfg: &'a ActionConfig,
) -> impl Iterator<Item = (Action, Pose, i32)> + 'a {
    let axes = super::grid::Axes::of(&pose);
    Action::ALL.into_iter().filter_map(move |a| {
        let (mut q, collided) = grid.step_along(pose, a, cfg, axes);
        if collided {
            return None;
        }
        let nk = k + a.turn_steps();
        q.yaw_deg = evr_core::pose::normalize_deg(start_yaw + nk as f32 * cfg.turn_deg);
        Some((a, q, nk))
    })
}

/// Costs f up to this go to the buckets of [`OpenList`]; larger ones (the heuristic's
/// "unreachable" value) to its heap.
const BUCKET_F: u32 = 1 << 14;

/// A* open list popping the entry of lowest f, then highest g, then lowest node index — the
/// order of a max-heap on (−f, g, −index), without its log-time sifting. f and g are small
/// integers (actions), and node indices only grow, so entries of one (f, g) are popped in the
/// order they were pushed: a queue per (f, g) in buckets by f. Entries with f beyond
/// [`BUCKET_F`] go to a heap with that order; every bucketed entry precedes them.
#[derive(Default)]
struct OpenList {
    /// Per f: a queue of node indices per g, how many entries, and the largest g used.
    buckets: Vec<(Vec<VecDeque<u32>>, usize, usize)>,
    /// No bucket below this holds an entry.
    min_f: usize,
    /// Entries in the buckets.
    bucketed: usize,
    far: BinaryHeap<(Reverse<u32>, u32, Reverse<u32>)>,
}

impl OpenList {
    /// Adds node `idx` (larger than every index pushed before) with costs `f` and `g`.
    fn push(&mut self, f: u32, g: u32, idx: u32) {
        if f > BUCKET_F {
            self.far.push((Reverse(f), g, Reverse(idx)));
            return;
        }
        let (f, gi) = (f as usize, g as usize);
        if self.buckets.len() <= f {
            self.buckets.resize_with(f + 1, Default::default);
        }
        let (by_g, count, max_g) = &mut self.buckets[f];
        if by_g.len() <= gi {
            by_g.resize_with(gi + 1, VecDeque::new);
        }
        by_g[gi].push_back(idx);
        *count += 1;
        *max_g = (*max_g).max(gi);
        self.min_f = self.min_f.min(f);
        self.bucketed += 1;
    }

    /// Removes the first entry in the order above: its (g, node index).
    fn pop(&mut self) -> Option<(u32, u32)> {
        if self.bucketed == 0 {
            return self.far.pop().map(|(_, g, Reverse(i))| (g, i));
        }
        while self.buckets[self.min_f].1 == 0 {
            self.min_f += 1;
        }
        let (by_g, count, max_g) = &mut self.buckets[self.min_f];
        while by_g[*max_g].is_empty() {
            *max_g -= 1;
        }
        let idx = by_g[*max_g].pop_front()?;
        *count -= 1;
        self.bucketed -= 1;
        Some((*max_g as u32, idx))
    }
}

/// A* over (quantised position, heading) with heuristic `h`.
fn astar(
    grid: &NavGrid,
    start: Pose,
    goal: &Goal,
    cfg: &ActionConfig,
    quantum: f32,
    max_expansions: usize,
    h: impl Fn(&Pose) -> u32,
) -> Result<Vec<Action>, PlanError> {
    let headings = (360.0 / cfg.turn_deg).round() as i32;
    let key = |p: &Pose, k: i32| {
        (
            (p.x / quantum).round() as i32,
            (p.z / quantum).round() as i32,
            k.rem_euclid(headings),
        )
    };
    let mut nodes = vec![Node {
        pose: start,
        parent: u32::MAX,
        action: 0,
        g: 0,
    }];
    let mut heading = vec![0i32];
    // FxHash: the keys are small integers we make ourselves, and SipHash was a fifth of the
    // planner's time; the map's contents (and so the search) are the same.
    let mut best: FxHashMap<(i32, i32, i32), u32> = FxHashMap::default();
    best.insert(key(&start, 0), 0);
    // Lowest f, then deepest, then oldest — deterministic.
    let mut open = OpenList::default();
    open.push(h(&start), 0, 0);
    let mut expanded = 0usize;
    while let Some((g, idx)) = open.pop() {
        let n = &nodes[idx as usize];
        if g > n.g {
            continue; // stale entry
        }
        let pose = n.pose;
        if goal.reached(&pose) {
            let mut actions = Vec::new();
            let mut i = idx;
            while nodes[i as usize].parent != u32::MAX {
                actions.push(Action::ALL[nodes[i as usize].action as usize]);
                i = nodes[i as usize].parent;
            }
            actions.reverse();
            return Ok(actions);
        }
        expanded += 1;
        if expanded > max_expansions {
            return Err(PlanError::Budget(max_expansions));
        }
        let k = heading[idx as usize];
        for (a, q, nk) in successors(grid, start.yaw_deg, pose, k, cfg) {
            let kk = key(&q, nk);
            let ng = g + 1;
            match best.get(&kk) {
                Some(&j) if nodes[j as usize].g <= ng => continue,
                _ => {}
            }
            let j = nodes.len() as u32;
            nodes.push(Node {
                pose: q,
                parent: idx,
                action: a.index(),
                g: ng,
            });
            heading.push(nk);
            best.insert(kk, j);
            open.push(ng + h(&q), ng, j);
        }
    }
    Err(PlanError::Unreachable)
}

/// Pads a path shorter than `steps` with alternating turn-left / turn-right (spec §5).
pub fn pad_path(actions: &[Action], steps: usize) -> Vec<Action> {
    let mut v = actions.to_vec();
    let mut left = true;
    while v.len() < steps {
        v.push(if left {
            Action::TurnLeft
        } else {
            Action::TurnRight
        });
        left = !left;
    }
    v
}

/// `steps` uniformly random actions.
pub fn random_actions(rng: &mut Rng, steps: usize) -> Vec<Action> {
    (0..steps)
        .map(|_| Action::ALL[rng.below(Action::COUNT)])
        .collect()
}

/// One executed step of a path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// The action taken.
    pub action: Action,
    /// Pose after the action.
    pub pose: Pose,
    /// True when the move was blocked and the pose is unchanged.
    pub collided: bool,
}

/// Executes `actions` from `start`, reporting collisions.
pub fn rollout(
    grid: &NavGrid,
    start: Pose,
    actions: &[Action],
    cfg: &ActionConfig,
) -> Vec<StepRecord> {
    let mut p = start;
    actions
        .iter()
        .map(|&a| {
            let (q, collided) = grid.step(p, a, cfg);
            p = q;
            StepRecord {
                action: a,
                pose: q,
                collided,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {

    use proptest::{prop_assert_eq, proptest};

    proptest! {
        /// The open list pops in the order of the max-heap on (−f, g, −index) it replaces, for
        /// any interleaving of pushes (growing indices, g ≤ f, some f beyond the buckets) and
        /// pops.
        #[test]
        fn open_list_pops_in_the_heaps_order(ops in proptest::collection::vec((0u32..40, 0u32..40, 0u8..10), 1..300)) {
            let mut open = OpenList::default();
            let mut heap = BinaryHeap::new();
            let mut next = 0u32;
            for (a, b, op) in ops {
                if op < 6 {
                    let g = a.min(b);
                    let f = if op == 0 { BUCKET_F + 1 + a } else { a.max(b) };
                    open.push(f, g, next);
                    heap.push((Reverse(f), g, Reverse(next)));
                    next += 1;
                } else {
                    let want = heap.pop().map(|(_, g, Reverse(i))| (g, i));
                    prop_assert_eq!(open.pop(), want);
                }
            }
            while let Some((_, g, Reverse(i))) = heap.pop() {
                prop_assert_eq!(open.pop(), Some((g, i)));
            }
            prop_assert_eq!(open.pop(), None);
        }
    }
    use super::*;
    use std::collections::{HashSet, VecDeque};

    /// Exhaustive BFS over exact poses (deduplicated at 1 mm): the reference for optimality.
    fn brute_force(
        grid: &NavGrid,
        start: Pose,
        goal: &Goal,
        cfg: &ActionConfig,
        max_depth: usize,
    ) -> Option<usize> {
        let mut seen = HashSet::new();
        let mut q = VecDeque::new();
        q.push_back((start, 0i32, 0usize));
        let key = |p: &Pose, k: i32| {
            (
                (p.x * 1000.0).round() as i64,
                (p.z * 1000.0).round() as i64,
                k.rem_euclid(180),
            )
        };
        seen.insert(key(&start, 0));
        while let Some((p, k, d)) = q.pop_front() {
            if goal.reached(&p) {
                return Some(d);
            }
            if d == max_depth {
                continue;
            }
            for (_, n, nk) in successors(grid, start.yaw_deg, p, k, cfg) {
                if seen.insert(key(&n, nk)) {
                    q.push_back((n, nk, d + 1));
                }
            }
        }
        None
    }

    fn goal(fp: Rect, radius: f32) -> Goal {
        Goal {
            footprint: fp,
            center: fp.center(),
            radius,
            half_fov_deg: 30.0,
            walls: Arc::from(Vec::new()),
        }
    }

    fn check_path(grid: &NavGrid, start: Pose, g: &Goal, cfg: &ActionConfig, path: &[Action]) {
        let steps = rollout(grid, start, path, cfg);
        assert!(
            steps.iter().all(|s| !s.collided),
            "a shortest path never collides"
        );
        let end = steps.last().map(|s| s.pose).unwrap_or(start);
        assert!(g.reached(&end), "path ends in the goal set");
    }

    #[test]
    fn straight_ahead_is_optimal() {
        let grid = NavGrid::from_obstacles(Rect::new(0.0, 0.0, 3.0, 6.0), &[], 0.2, 0.05);
        let cfg = ActionConfig::default();
        let fp = Rect::new(1.3, 0.3, 1.7, 0.7);
        let g = goal(fp, 1.0);
        let start = Pose::new(1.5, 5.5, 0.0);
        let p = shortest_path(&grid, start, &g, &cfg, 0.01, 1_000_000).unwrap();
        // 4.8 m to the footprint, 1.0 m radius → 3.8 m → 16 forward moves.
        assert_eq!(p.len(), 16);
        assert!(p.iter().all(|a| *a == Action::Forward));
        check_path(&grid, start, &g, &cfg, &p);
    }

    #[test]
    fn matches_brute_force_on_small_maps() {
        let cfg = ActionConfig::default();
        let maps: Vec<(Rect, Vec<Rect>, Pose, Rect, f32)> = vec![
            // A wall between start and goal with a gap on the right.
            (
                Rect::new(0.0, 0.0, 2.5, 2.5),
                vec![Rect::new(0.0, 1.15, 1.6, 1.35)],
                Pose::new(1.2, 2.1, 0.0),
                Rect::new(0.6, 0.2, 1.0, 0.4),
                0.6,
            ),
            // Goal close but 45° to the left: turning (or moving) brings its centre into view.
            (
                Rect::new(0.0, 0.0, 3.0, 3.0),
                vec![],
                Pose::new(1.5, 1.5, 0.0),
                Rect::new(0.75, 0.65, 0.85, 0.75),
                1.2,
            ),
            // Target sideways: strafing beats turning.
            (
                Rect::new(0.0, 0.0, 4.0, 2.0),
                vec![Rect::new(1.8, 0.0, 2.2, 0.6)],
                Pose::new(0.5, 1.0, 270.0),
                Rect::new(3.4, 0.8, 3.8, 1.2),
                0.3,
            ),
        ];
        for (bounds, obs, start, fp, radius) in maps {
            let grid = NavGrid::from_obstacles(bounds, &obs, 0.2, 0.05);
            let g = goal(fp, radius);
            let astar = shortest_path(&grid, start, &g, &cfg, 0.001, 5_000_000).unwrap();
            let bfs = brute_force(&grid, start, &g, &cfg, astar.len()).expect("bfs finds a path");
            assert_eq!(astar.len(), bfs, "A* is optimal");
            check_path(&grid, start, &g, &cfg, &astar);
        }
    }

    #[test]
    fn unreachable_and_blocked_starts_are_reported() {
        let cfg = ActionConfig::default();
        // A wall splitting the room completely.
        let grid = NavGrid::from_obstacles(
            Rect::new(0.0, 0.0, 3.0, 3.0),
            &[Rect::new(0.0, 1.4, 3.0, 1.6)],
            0.2,
            0.05,
        );
        let g = goal(Rect::new(1.3, 0.2, 1.7, 0.4), 0.3);
        let start = Pose::new(1.5, 2.5, 180.0);
        assert_eq!(
            shortest_path(&grid, start, &g, &cfg, 0.05, 200_000),
            Err(PlanError::Unreachable)
        );
        assert_eq!(
            shortest_path(&grid, Pose::new(1.5, 1.5, 0.0), &g, &cfg, 0.05, 1000),
            Err(PlanError::StartBlocked)
        );
    }

    #[test]
    fn padding_alternates_turns() {
        let p = pad_path(&[Action::Forward], 4);
        assert_eq!(
            p,
            vec![
                Action::Forward,
                Action::TurnLeft,
                Action::TurnRight,
                Action::TurnLeft
            ]
        );
        assert_eq!(pad_path(&p, 2).len(), 4, "longer paths are kept whole");
    }

    #[test]
    fn random_paths_are_seeded() {
        let a = random_actions(&mut Rng::new(3), 10);
        assert_eq!(a, random_actions(&mut Rng::new(3), 10));
        assert_ne!(a, random_actions(&mut Rng::new(4), 10));
    }
}
