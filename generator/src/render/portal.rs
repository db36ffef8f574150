//! Which parts of a house a line of sight from the eye can reach: the eye's room, and through
//! each chain of doorways the wedge of the rooms beyond that the doorways leave open. The full
//! frames and the mask path draw only triangles that meet one of these regions.
//!
//! Why this is exact: a room ([`Cell`]) is closed by opaque walls from the floor to the ceiling
//! except at its doorways ([`Portal`]), so a ray from the eye leaves the room only by crossing
//! a doorway's segment on the wall line, and enters the room on the other side there. A straight
//! ray meets a convex room once, so the rooms it visits form a chain without repeats, and past
//! the k-th doorway it lies in the wedge from the eye through every doorway of the chain. A
//! triangle whose floor-plane box meets none of these regions (each region a room's rectangle
//! cut by its chain's wedges) is therefore hidden behind walls at every pixel, and leaving it
//! out changes no pixel, because it was nowhere the nearest surface. Regions, doorways and boxes
//! are widened by [`MARGIN_M`], far more than the rasteriser's sub-pixel rounding of a wall's
//! edge; the lintels above the doorways, which also block sight, are ignored (more is kept).
use crate::scene::Cell;

/// Widening of every region, doorway and box (metres).
pub(super) const MARGIN_M: f64 = 0.05;
/// More regions than this (a house of many chained doorways) and the pose keeps everything.
const MAX_REGIONS: usize = 256;

/// A half-plane `n·p + c ≥ 0` on the floor plane, `n` of unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HalfPlane {
    n: [f64; 2],
    c: f64,
}

impl HalfPlane {
    /// The half-plane bounded by the line through `p` and `q` that holds `inside`; None when
    /// the three points are (nearly) collinear.
    fn through(p: [f64; 2], q: [f64; 2], inside: [f64; 2]) -> Option<HalfPlane> {
        let d = [q[0] - p[0], q[1] - p[1]];
        let len = d[0].hypot(d[1]);
        if len < 1e-9 {
            return None;
        }
        let n = [-d[1] / len, d[0] / len];
        let mut h = HalfPlane {
            n,
            c: -(n[0] * p[0] + n[1] * p[1]),
        };
        let s = h.eval(inside);
        if s.abs() < 1e-9 {
            return None;
        }
        if s < 0.0 {
            h = HalfPlane {
                n: [-n[0], -n[1]],
                c: -h.c,
            };
        }
        Some(h)
    }
    fn eval(&self, p: [f64; 2]) -> f64 {
        self.n[0] * p[0] + self.n[1] * p[1] + self.c
    }
    /// False only when the whole box `[x0, z0, x1, z1]` lies more than `margin` outside.
    fn meets_box(&self, b: [f64; 4], margin: f64) -> bool {
        // The box corner furthest along n.
        let x = if self.n[0] >= 0.0 { b[2] } else { b[0] };
        let z = if self.n[1] >= 0.0 { b[3] } else { b[1] };
        self.eval([x, z]) >= -margin
    }
}

/// One reachable region: a room's rectangle (widened) cut by the wedges of its chain.
#[derive(Debug, Clone, PartialEq)]
struct Region {
    rect: [f64; 4],
    planes: Vec<HalfPlane>,
}

/// The regions a line of sight from one eye position can reach.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Sight {
    regions: Vec<Region>,
}

impl Sight {
    /// The regions seen from `eye` (floor-plane `(x, z)`) in `cells`; None when nothing can be
    /// left out (no cells, the eye in no room, or too many chains).
    pub fn from(cells: &[Cell], eye: [f32; 2]) -> Option<Sight> {
        let e = [eye[0] as f64, eye[1] as f64];
        let m = MARGIN_M;
        let mut regions = Vec::new();
        let mut chain = Vec::new();
        let mut planes = Vec::new();
        let mut any = false;
        for (i, c) in cells.iter().enumerate() {
            let r = widen(c.rect, m);
            if e[0] >= r[0] && e[0] <= r[2] && e[1] >= r[1] && e[1] <= r[3] {
                any = true;
                if !visit(cells, e, i, &mut chain, &mut planes, &mut regions) {
                    return None;
                }
            }
        }
        any.then_some(Sight { regions })
    }

    /// Whether a triangle with floor-plane box `b` (`[x0, z0, x1, z1]`) may be seen.
    pub fn may_see(&self, b: [f32; 4]) -> bool {
        let b = b.map(f64::from);
        self.regions.iter().any(|r| {
            b[2] >= r.rect[0]
                && b[0] <= r.rect[2]
                && b[3] >= r.rect[1]
                && b[1] <= r.rect[3]
                && r.planes.iter().all(|h| h.meets_box(b, MARGIN_M))
        })
    }

    /// Number of regions (for tests and logs).
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.regions.len()
    }
}

fn widen(r: [f32; 4], m: f64) -> [f64; 4] {
    [
        r[0] as f64 - m,
        r[1] as f64 - m,
        r[2] as f64 + m,
        r[3] as f64 + m,
    ]
}

/// Adds cell `i` seen through `planes` and recurses through its doorways; false when the
/// number of regions passes [`MAX_REGIONS`].
fn visit(
    cells: &[Cell],
    e: [f64; 2],
    i: usize,
    chain: &mut Vec<usize>,
    planes: &mut Vec<HalfPlane>,
    regions: &mut Vec<Region>,
) -> bool {
    if regions.len() >= MAX_REGIONS {
        return false;
    }
    let m = MARGIN_M;
    regions.push(Region {
        rect: widen(cells[i].rect, m),
        planes: planes.clone(),
    });
    chain.push(i);
    for p in &cells[i].portals {
        if chain.contains(&p.to) || p.to >= cells.len() {
            continue;
        }
        // The doorway lengthened by the margin at both ends.
        let (a, b) = (p.a.map(f64::from), p.b.map(f64::from));
        let d = [b[0] - a[0], b[1] - a[1]];
        let len = d[0].hypot(d[1]).max(1e-12);
        let u = [d[0] / len * m, d[1] / len * m];
        let (a, b) = ([a[0] - u[0], a[1] - u[1]], [b[0] + u[0], b[1] + u[1]]);
        // A doorway wholly outside the wedge so far is not seen through.
        let seg = [
            a[0].min(b[0]),
            a[1].min(b[1]),
            a[0].max(b[0]),
            a[1].max(b[1]),
        ];
        if !planes.iter().all(|h| h.meets_box(seg, m)) {
            continue;
        }
        let before = planes.len();
        // With the eye in (or next to) the doorway, everything beyond may be seen.
        if dist_to_segment(e, a, b) > m {
            let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            // (With the eye on the doorway's line it is seen edge-on: the room stays whole.)
            if let (Some(ha), Some(hb)) = (HalfPlane::through(e, a, b), HalfPlane::through(e, b, a))
            {
                planes.push(ha);
                planes.push(hb);
                // Beyond the wall line: the side of the doorway away from the eye.
                let beyond = [2.0 * mid[0] - e[0], 2.0 * mid[1] - e[1]];
                if let Some(h) = HalfPlane::through(a, b, beyond) {
                    planes.push(h);
                }
            }
        }
        let ok = visit(cells, e, p.to, chain, planes, regions);
        planes.truncate(before);
        if !ok {
            return false;
        }
    }
    chain.pop();
    true
}

fn dist_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * d[0]).hypot(p[1] - a[1] - t * d[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Portal;

    /// Three rooms in a row along x, 4 m each, joined by 1 m doorways at z ∈ [1.5, 2.5].
    fn row() -> Vec<Cell> {
        let door = |at: f32, to: usize| Portal {
            to,
            a: [at, 1.5],
            b: [at, 2.5],
        };
        vec![
            Cell {
                rect: [0.0, 0.0, 4.0, 4.0],
                portals: vec![door(4.0, 1)],
            },
            Cell {
                rect: [4.0, 0.0, 8.0, 4.0],
                portals: vec![door(4.0, 0), door(8.0, 2)],
            },
            Cell {
                rect: [8.0, 0.0, 12.0, 4.0],
                portals: vec![door(8.0, 1)],
            },
        ]
    }

    #[test]
    fn the_eyes_room_is_seen_whole_and_the_rooms_beyond_through_the_doorways() {
        let cells = row();
        let s = Sight::from(&cells, [2.0, 2.0]).expect("inside");
        assert_eq!(s.len(), 3);
        // Anywhere in the eye's room.
        assert!(s.may_see([0.1, 0.1, 0.2, 0.2]));
        assert!(s.may_see([3.8, 3.8, 3.9, 3.9]));
        // Straight through both doorways.
        assert!(s.may_see([11.0, 1.9, 11.2, 2.1]));
        // The corners of the next room beside the door wall, out of the wedge.
        assert!(!s.may_see([4.3, 0.1, 4.5, 0.3]));
        assert!(!s.may_see([4.3, 3.7, 4.5, 3.9]));
        // The far room's corners: the second doorway narrows the wedge further.
        assert!(!s.may_see([11.7, 0.1, 11.9, 0.3]));
        // Outside every room.
        assert!(!s.may_see([20.0, 2.0, 21.0, 2.1]));
    }

    #[test]
    fn the_wedge_grows_as_the_eye_nears_the_doorway_and_is_whole_in_it() {
        let cells = row();
        let corner = [4.3, 0.1, 4.5, 0.3];
        assert!(!Sight::from(&cells, [1.0, 2.0]).expect("in").may_see(corner));
        // From 0.2 m before the doorway, the wedge through it reaches the next room's corner.
        assert!(Sight::from(&cells, [3.8, 2.0]).expect("in").may_see(corner));
        // Standing in the doorway: both rooms whole.
        let s = Sight::from(&cells, [4.0, 2.0]).expect("in");
        assert!(s.may_see(corner));
        assert!(s.may_see([7.8, 3.8, 7.9, 3.9]));
        // No cells, or the eye outside them: nothing is left out.
        assert!(Sight::from(&[], [0.0, 0.0]).is_none());
        assert!(Sight::from(&cells, [-5.0, 2.0]).is_none());
    }

    #[test]
    fn a_box_straddling_a_wedge_edge_is_kept() {
        let cells = row();
        let s = Sight::from(&cells, [2.0, 2.0]).expect("in");
        // The wedge from (2, 2) through (4, 1.45)..(4, 2.55) spreads to z ∈ [0.9, 3.1] at x = 6.
        assert!(s.may_see([6.0, 0.5, 6.1, 0.95]));
        assert!(!s.may_see([6.0, 0.5, 6.1, 0.7]));
    }
}
