//! The occupancy grid: which agent-centre positions are free, and collision-checked actions.
use crate::geom::Rect;
use crate::house::HouseSpec;
use evr_core::actions::{Action, ActionConfig};
use evr_core::pose::Pose;
use std::collections::VecDeque;

/// A pose's unit forward and right vectors on the floor plane, as (x, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes {
    /// [`Pose::forward`].
    pub forward: (f32, f32),
    /// [`Pose::right`].
    pub right: (f32, f32),
}

impl Axes {
    /// The axes of `pose`.
    pub fn of(pose: &Pose) -> Axes {
        Axes {
            forward: pose.forward(),
            right: pose.right(),
        }
    }
}

/// Chebyshev distance (in cells, capped at 255) from each cell to the nearest blocked cell,
/// counting the cells outside the grid as blocked: two chamfer passes with unit weights over the
/// 8-neighbourhood, which is exact for this metric.
fn clearance(free: &[bool], nx: usize, nz: usize) -> Vec<u8> {
    let mut d: Vec<u8> = free.iter().map(|&f| if f { u8::MAX } else { 0 }).collect();
    // Forward in scan order over the neighbours already visited (left and the row above), then
    // backward over the mirrored ones; a neighbour outside the grid counts as distance 0.
    const PASSES: [(bool, [(i64, i64); 4]); 2] = [
        (false, [(-1, 0), (0, -1), (-1, -1), (1, -1)]),
        (true, [(1, 0), (0, 1), (1, 1), (-1, 1)]),
    ];
    let n = nx * nz;
    for (backward, neighbours) in PASSES {
        for step in 0..n {
            let k = if backward { n - 1 - step } else { step };
            if d[k] == 0 {
                continue;
            }
            let (i, j) = ((k % nx) as i64, (k / nx) as i64);
            let m = neighbours
                .iter()
                .map(|&(di, dj)| {
                    let (a, b) = (i + di, j + dj);
                    if a < 0 || b < 0 || a >= nx as i64 || b >= nz as i64 {
                        0
                    } else {
                        d[b as usize * nx + a as usize]
                    }
                })
                .min()
                .unwrap_or(0);
            d[k] = d[k].min(m.saturating_add(1));
        }
    }
    d
}

/// A grid over the house bounds; a cell is free when its centre is at least the agent radius
/// away from every obstacle (wall piece or furniture footprint) and inside the house.
#[derive(Debug, Clone)]
pub struct NavGrid {
    /// x of the grid's left edge.
    pub x0: f32,
    /// z of the grid's top edge.
    pub z0: f32,
    /// Cell size in metres.
    pub cell: f32,
    /// Cells along x.
    pub nx: usize,
    /// Cells along z.
    pub nz: usize,
    /// Agent radius used.
    pub radius: f32,
    /// Connected-component label per cell (0 = blocked), 4-connected.
    comp: Vec<u32>,
    /// Per cell, the Chebyshev distance in cells to the nearest blocked cell or the grid's
    /// outside (capped at 255): every cell closer than that is free. Lets `segment_free` answer
    /// a short move in open floor without sampling it.
    clear: Vec<u8>,
    /// Label of the largest component.
    main: u32,
}

impl NavGrid {
    /// The grid of a house.
    pub fn build(house: &HouseSpec, radius: f32, cell: f32) -> NavGrid {
        NavGrid::from_obstacles(house.bounds, &house.obstacles(), radius, cell)
    }

    /// A grid over `bounds` with rectangular `obstacles` (also used for hand-made test maps).
    pub fn from_obstacles(bounds: Rect, obstacles: &[Rect], radius: f32, cell: f32) -> NavGrid {
        let nx = (bounds.w() / cell).ceil().max(1.0) as usize;
        let nz = (bounds.d() / cell).ceil().max(1.0) as usize;
        let mut free = vec![true; nx * nz];
        // The house outline is a wall too: keep the agent inside the bounds by its radius.
        for j in 0..nz {
            for i in 0..nx {
                let (x, z) = (
                    bounds.x0 + (i as f32 + 0.5) * cell,
                    bounds.z0 + (j as f32 + 0.5) * cell,
                );
                if !bounds.expand(-radius).contains(x, z) {
                    free[j * nx + i] = false;
                }
            }
        }
        for r in obstacles {
            let e = r.expand(radius);
            let i0 = (((e.x0 - bounds.x0) / cell).floor().max(0.0)) as usize;
            let j0 = (((e.z0 - bounds.z0) / cell).floor().max(0.0)) as usize;
            let i1 = (((e.x1 - bounds.x0) / cell).ceil().max(0.0) as usize).min(nx);
            let j1 = (((e.z1 - bounds.z0) / cell).ceil().max(0.0) as usize).min(nz);
            for j in j0..j1 {
                for i in i0..i1 {
                    let (x, z) = (
                        bounds.x0 + (i as f32 + 0.5) * cell,
                        bounds.z0 + (j as f32 + 0.5) * cell,
                    );
                    if r.dist(x, z) < radius {
                        free[j * nx + i] = false;
                    }
                }
            }
        }
        // Connected components (4-neighbourhood), labelled in scan order for determinism.
        let mut comp = vec![0u32; nx * nz];
        let mut sizes = vec![0usize];
        let mut queue = VecDeque::new();
        for start in 0..nx * nz {
            if !free[start] || comp[start] != 0 {
                continue;
            }
            let label = sizes.len() as u32;
            sizes.push(0);
            comp[start] = label;
            queue.push_back(start);
            while let Some(c) = queue.pop_front() {
                sizes[label as usize] += 1;
                let (i, j) = (c % nx, c / nx);
                let mut visit = |n: usize| {
                    if free[n] && comp[n] == 0 {
                        comp[n] = label;
                        queue.push_back(n);
                    }
                };
                if i > 0 {
                    visit(c - 1);
                }
                if i + 1 < nx {
                    visit(c + 1);
                }
                if j > 0 {
                    visit(c - nx);
                }
                if j + 1 < nz {
                    visit(c + nx);
                }
            }
        }
        let main = (1..sizes.len())
            .max_by_key(|&l| (sizes[l], std::cmp::Reverse(l)))
            .unwrap_or(0) as u32;
        let clear = clearance(&free, nx, nz);
        NavGrid {
            x0: bounds.x0,
            z0: bounds.z0,
            cell,
            nx,
            nz,
            radius,
            comp,
            clear,
            main,
        }
    }

    /// Index of the cell holding (x, z), if inside the grid.
    pub fn cell_of(&self, x: f32, z: f32) -> Option<usize> {
        let fi = (x - self.x0) / self.cell;
        let fj = (z - self.z0) / self.cell;
        if !(fi >= 0.0 && fj >= 0.0) {
            return None;
        }
        let (i, j) = (fi as usize, fj as usize);
        (i < self.nx && j < self.nz).then_some(j * self.nx + i)
    }
    /// Centre of cell `c`.
    pub fn cell_center(&self, c: usize) -> (f32, f32) {
        let (i, j) = (c % self.nx, c / self.nx);
        (
            self.x0 + (i as f32 + 0.5) * self.cell,
            self.z0 + (j as f32 + 0.5) * self.cell,
        )
    }
    /// Component label at (x, z) (0 = blocked or outside).
    pub fn component(&self, x: f32, z: f32) -> u32 {
        self.cell_of(x, z).map(|c| self.comp[c]).unwrap_or(0)
    }
    /// Label of the largest free component.
    pub fn main_component(&self) -> u32 {
        self.main
    }
    /// True when the agent centre may stand at (x, z).
    pub fn is_free(&self, x: f32, z: f32) -> bool {
        self.component(x, z) != 0
    }
    /// True when every point of the segment is free (sampled at ≤ half a cell).
    pub fn segment_free(&self, x0: f32, z0: f32, x1: f32, z1: f32) -> bool {
        let len = ((x1 - x0).powi(2) + (z1 - z0).powi(2)).sqrt();
        // Every sample lies within len / 2 of the midpoint along each axis, so in a cell at
        // most ceil(len / 2 / cell) cells from the midpoint's (one more against rounding): when
        // all cells that close are free, so is every sample, and the answer is the sampled one.
        if let Some(c) = self.cell_of((x0 + x1) * 0.5, (z0 + z1) * 0.5) {
            let reach = (len * 0.5 / self.cell).ceil() + 1.0;
            if reach < self.clear[c] as f32 {
                return true;
            }
        }
        let n = (len / (self.cell * 0.5)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let t = k as f32 / n as f32;
            self.is_free(x0 + (x1 - x0) * t, z0 + (z1 - z0) * t)
        })
    }
    /// Applies an action: a move that would collide leaves the pose unchanged and reports
    /// `collided = true`; turns never collide.
    pub fn step(&self, pose: Pose, a: Action, cfg: &ActionConfig) -> (Pose, bool) {
        self.step_along(pose, a, cfg, Axes::of(&pose))
    }
    /// [`NavGrid::step`] with the pose's floor axes already computed (`Axes::of(&pose)`): a
    /// search expanding a pose moves it four ways and needs its sine and cosine once.
    pub fn step_along(
        &self,
        pose: Pose,
        a: Action,
        cfg: &ActionConfig,
        axes: Axes,
    ) -> (Pose, bool) {
        match a.move_dir() {
            Some((f, r)) => {
                let Axes {
                    forward: (fx, fz),
                    right: (rx, rz),
                } = axes;
                let nx = pose.x + cfg.move_m * (f * fx + r * rx);
                let nz = pose.z + cfg.move_m * (f * fz + r * rz);
                if self.segment_free(pose.x, pose.z, nx, nz) {
                    (
                        Pose {
                            x: nx,
                            z: nz,
                            yaw_deg: pose.yaw_deg,
                        },
                        false,
                    )
                } else {
                    (pose, true)
                }
            }
            None => (
                Pose::new(
                    pose.x,
                    pose.z,
                    pose.yaw_deg + a.turn_steps() as f32 * cfg.turn_deg,
                ),
                false,
            ),
        }
    }
    /// True when some cell centre inside `r` has a component label accepted by `f`.
    pub fn any_in(&self, r: &Rect, f: impl Fn(u32) -> bool) -> bool {
        self.any_cell_in(r, |_, _, c| f(c))
    }
    /// True when some cell centre (x, z) inside `r` with label c satisfies `f(x, z, c)`.
    pub fn any_cell_in(&self, r: &Rect, f: impl Fn(f32, f32, u32) -> bool) -> bool {
        self.cells_in(r).any(|(x, z, c)| f(x, z, c))
    }
    /// Cell centres inside `r` with their component labels.
    pub fn cells_in(&self, r: &Rect) -> impl Iterator<Item = (f32, f32, u32)> + '_ {
        let i0 = (((r.x0 - self.x0) / self.cell).floor().max(0.0)) as usize;
        let j0 = (((r.z0 - self.z0) / self.cell).floor().max(0.0)) as usize;
        let i1 = (((r.x1 - self.x0) / self.cell).ceil().max(0.0) as usize).min(self.nx);
        let j1 = (((r.z1 - self.z0) / self.cell).ceil().max(0.0) as usize).min(self.nz);
        let r = *r;
        (j0..j1)
            .flat_map(move |j| (i0..i1).map(move |i| j * self.nx + i))
            .filter_map(move |c| {
                let (x, z) = self.cell_center(c);
                r.contains(x, z).then_some((x, z, self.comp[c]))
            })
    }
    /// Free area of the main component in m².
    pub fn free_area_m2(&self) -> f32 {
        self.comp
            .iter()
            .filter(|&&c| c == self.main && c != 0)
            .count() as f32
            * self.cell
            * self.cell
    }
    /// Component label of every cell (row-major, z rows), for drawing.
    pub fn labels(&self) -> &[u32] {
        &self.comp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> NavGrid {
        // A 4×3 m room with a 1×1 m box in the middle.
        NavGrid::from_obstacles(
            Rect::new(0.0, 0.0, 4.0, 3.0),
            &[Rect::new(1.5, 1.0, 2.5, 2.0)],
            0.2,
            0.05,
        )
    }

    /// The sampled test `segment_free` shortcuts: every sample point's cell.
    fn sampled(g: &NavGrid, x0: f32, z0: f32, x1: f32, z1: f32) -> bool {
        let len = ((x1 - x0).powi(2) + (z1 - z0).powi(2)).sqrt();
        let n = (len / (g.cell * 0.5)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let t = k as f32 / n as f32;
            g.is_free(x0 + (x1 - x0) * t, z0 + (z1 - z0) * t)
        })
    }

    /// A cluttered map: a room with random boxes (the house generator's kind of obstacles).
    fn clutter(seed: u64) -> NavGrid {
        let mut rng = evr_core::rng::Rng::new(seed);
        let boxes: Vec<Rect> = (0..12)
            .map(|_| {
                let (x, z) = (rng.range(0.0, 5.5), rng.range(0.0, 4.5));
                let (w, d) = (rng.range(0.05, 1.2), rng.range(0.05, 1.2));
                Rect::new(x, z, x + w, z + d)
            })
            .collect();
        NavGrid::from_obstacles(Rect::new(0.0, 0.0, 6.0, 5.0), &boxes, 0.2, 0.05)
    }

    #[test]
    fn clearance_is_the_chebyshev_distance_to_the_nearest_blocked_cell() {
        for seed in 0..4 {
            let g = clutter(seed);
            let blocked = |i: i64, j: i64| {
                i < 0
                    || j < 0
                    || i >= g.nx as i64
                    || j >= g.nz as i64
                    || g.comp[j as usize * g.nx + i as usize] == 0
            };
            let mut open = 0;
            for j in 0..g.nz as i64 {
                for i in 0..g.nx as i64 {
                    // Brute force: the smallest ring around the cell that holds a blocked cell.
                    let d = (0..=255i64)
                        .find(|&r| {
                            (-r..=r).any(|a| {
                                blocked(i + a, j - r)
                                    || blocked(i + a, j + r)
                                    || blocked(i - r, j + a)
                                    || blocked(i + r, j + a)
                            })
                        })
                        .unwrap_or(255);
                    let got = g.clear[j as usize * g.nx + i as usize] as i64;
                    assert_eq!(got, d, "seed {seed}, cell ({i}, {j})");
                    open += usize::from(d > 6);
                }
            }
            assert!(open > 100, "the map has open floor for the shortcut");
        }
    }

    #[test]
    fn segment_free_answers_as_the_sampled_test() {
        let mut rng = evr_core::rng::Rng::new(9);
        let (mut shortcut, mut blocked) = (0, 0);
        for seed in 0..4 {
            let g = clutter(seed);
            for _ in 0..20_000 {
                let (x, z) = (rng.range(-0.1, 6.1), rng.range(-0.1, 5.1));
                let a = rng.range(0.0, std::f32::consts::TAU);
                // The planner's 0.25 m moves, and longer ones.
                let len = [0.25, 0.25, 0.05, 0.6, 1.5][rng.below(5)];
                let (x1, z1) = (x + len * a.cos(), z + len * a.sin());
                let want = sampled(&g, x, z, x1, z1);
                assert_eq!(
                    g.segment_free(x, z, x1, z1),
                    want,
                    "({x}, {z}) → ({x1}, {z1})"
                );
                let c = g.cell_of((x + x1) * 0.5, (z + z1) * 0.5);
                let reach = (len * 0.5 / g.cell).ceil() + 1.0;
                shortcut += usize::from(c.is_some_and(|c| reach < g.clear[c] as f32));
                blocked += usize::from(!want);
            }
        }
        assert!(
            shortcut > 10_000 && blocked > 10_000,
            "{shortcut} shortcuts, {blocked} blocked"
        );
    }

    #[test]
    fn free_space_respects_radius() {
        let g = room();
        assert!(g.is_free(0.5, 0.5));
        assert!(!g.is_free(0.1, 0.5), "within the radius of the outline");
        assert!(!g.is_free(2.0, 1.5), "inside the box");
        assert!(!g.is_free(1.4, 1.5), "within the radius of the box");
        assert!(g.is_free(1.2, 1.5));
        assert!(!g.is_free(-1.0, 1.0));
        assert_eq!(g.component(0.5, 0.5), g.main_component());
    }

    #[test]
    fn blocked_moves_leave_the_pose_and_report() {
        let g = room();
        let cfg = ActionConfig::default();
        // Facing +x (yaw 270) right in front of the box: forward collides.
        let p = Pose::new(1.1, 1.5, 270.0);
        let (q, hit) = g.step(p, Action::Forward, &cfg);
        assert!(hit && q == p);
        // Backward is free and moves exactly 0.25 m.
        let (q, hit) = g.step(p, Action::Backward, &cfg);
        assert!(!hit && (q.x - 0.85).abs() < 1e-5 && (q.z - 1.5).abs() < 1e-5);
        // Strafing right from yaw 270 (facing +x) moves towards +z.
        let (q, hit) = g.step(Pose::new(0.6, 0.6, 270.0), Action::Right, &cfg);
        assert!(!hit && (q.z - 0.85).abs() < 1e-5);
        let (q, hit) = g.step(p, Action::TurnLeft, &cfg);
        assert!(!hit && (q.yaw_deg - 272.0).abs() < 1e-4);
        let (q, _) = g.step(Pose::new(1.0, 1.0, 0.0), Action::TurnRight, &cfg);
        assert!((q.yaw_deg - 358.0).abs() < 1e-4);
    }
}
