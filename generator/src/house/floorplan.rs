//! Room programme, floorplan by recursive subdivision, doorways on a spanning tree.
use super::{Door, Room, RoomKind, WALL_THICKNESS, materials};
use crate::geom::Rect;
use evr_core::rng::Rng;

/// The rooms, doors and outline of a house before furnishing.
pub struct Plan {
    pub bounds: Rect,
    pub rooms: Vec<Room>,
    pub doors: Vec<Door>,
}

/// Target area range (m²) and minimum side (m) per room type.
fn area_range(k: RoomKind) -> (f32, f32, f32) {
    match k {
        RoomKind::Living => (26.0, 40.0, 4.0),
        RoomKind::Kitchen => (12.0, 18.0, 3.0),
        RoomKind::Dining => (13.0, 20.0, 3.2),
        RoomKind::Bedroom => (14.0, 22.0, 3.2),
        RoomKind::Study => (11.0, 16.0, 3.0),
        RoomKind::Laundry => (7.0, 10.0, 2.4),
        RoomKind::Bathroom => (5.0, 8.0, 2.0),
    }
}

/// The programme: living, kitchen, bedroom and laundry always (every target category needs a
/// home), at least one of dining/study (chairs, tables, desks), plus 0–3 extra rooms.
fn programme(rng: &mut Rng) -> Vec<RoomKind> {
    let mut p = vec![
        RoomKind::Living,
        RoomKind::Kitchen,
        RoomKind::Bedroom,
        RoomKind::Laundry,
    ];
    match rng.below(3) {
        0 => p.push(RoomKind::Dining),
        1 => p.push(RoomKind::Study),
        _ => p.extend([RoomKind::Dining, RoomKind::Study]),
    }
    let extras = [
        RoomKind::Bedroom,
        RoomKind::Bedroom,
        RoomKind::Bathroom,
        RoomKind::Study,
        RoomKind::Dining,
    ];
    let n_extra = rng.below(3);
    for _ in 0..n_extra {
        p.push(*rng.pick(&extras));
    }
    p
}

fn snap(v: f32) -> f32 {
    (v * 10.0).round() / 10.0
}

/// Splits `rect` among `rooms` (kind, area) recursively; None if a cut would be too thin.
fn subdivide(
    rect: Rect,
    rooms: &[(RoomKind, f32)],
    rng: &mut Rng,
    out: &mut Vec<(RoomKind, Rect)>,
) -> bool {
    if rooms.len() == 1 {
        out.push((rooms[0].0, rect));
        return true;
    }
    let total: f32 = rooms.iter().map(|r| r.1).sum();
    // Balanced prefix split of the given order.
    let mut best = (f32::INFINITY, 1);
    let mut acc = 0.0;
    for k in 1..rooms.len() {
        acc += rooms[k - 1].1;
        let err = (acc - total / 2.0).abs();
        if err < best.0 {
            best = (err, k);
        }
    }
    let k = best.1;
    let left: f32 = rooms[..k].iter().map(|r| r.1).sum();
    let frac = left / total;
    // Cut across the longer side, with a little randomness when nearly square.
    let vertical_cut = if (rect.w() - rect.d()).abs() < 0.8 {
        rng.chance(0.5)
    } else {
        rect.w() > rect.d()
    };
    let (a, b) = if vertical_cut {
        let x = snap(rect.x0 + rect.w() * frac);
        (
            Rect::new(rect.x0, rect.z0, x, rect.z1),
            Rect::new(x, rect.z0, rect.x1, rect.z1),
        )
    } else {
        let z = snap(rect.z0 + rect.d() * frac);
        (
            Rect::new(rect.x0, rect.z0, rect.x1, z),
            Rect::new(rect.x0, z, rect.x1, rect.z1),
        )
    };
    if a.w() < 1.0 || a.d() < 1.0 || b.w() < 1.0 || b.d() < 1.0 {
        return false;
    }
    subdivide(a, &rooms[..k], rng, out) && subdivide(b, &rooms[k..], rng, out)
}

/// Shared wall between two room rectangles: (vertical, line, from, to) when they touch along
/// at least `min` metres.
fn shared_edge(a: &Rect, b: &Rect, min: f32) -> Option<(bool, f32, f32, f32)> {
    const EPS: f32 = 1e-3;
    for (x_a, x_b) in [(a.x1, b.x0), (a.x0, b.x1)] {
        if (x_a - x_b).abs() < EPS {
            let (lo, hi) = (a.z0.max(b.z0), a.z1.min(b.z1));
            if hi - lo >= min {
                return Some((true, x_a, lo, hi));
            }
        }
    }
    for (z_a, z_b) in [(a.z1, b.z0), (a.z0, b.z1)] {
        if (z_a - z_b).abs() < EPS {
            let (lo, hi) = (a.x0.max(b.x0), a.x1.min(b.x1));
            if hi - lo >= min {
                return Some((false, z_a, lo, hi));
            }
        }
    }
    None
}

fn open_plan(a: RoomKind, b: RoomKind) -> bool {
    use RoomKind::*;
    matches!(
        (a, b),
        (Living, Kitchen)
            | (Kitchen, Living)
            | (Living, Dining)
            | (Dining, Living)
            | (Kitchen, Dining)
            | (Dining, Kitchen)
    )
}

/// A complete floorplan: rooms whose shapes fit their types, doorways joining all of them.
pub fn generate(rng: &mut Rng) -> Result<Plan, String> {
    let prog = programme(rng);
    let mut rooms_area: Vec<(RoomKind, f32)> = prog
        .iter()
        .map(|k| {
            let (lo, hi, _) = area_range(*k);
            (*k, rng.range(lo, hi))
        })
        .collect();
    let total: f32 = rooms_area.iter().map(|r| r.1).sum();
    let aspect = rng.range(1.0, 1.5);
    let w = snap((total * aspect).sqrt());
    let d = snap(total / w);
    let bounds = Rect::new(0.0, 0.0, w, d);
    // Try orders until every room has a usable shape.
    let mut layout = None;
    for _ in 0..60 {
        rng.shuffle(&mut rooms_area);
        let mut out = Vec::new();
        if !subdivide(bounds, &rooms_area, rng, &mut out) {
            continue;
        }
        let ok = out.iter().all(|(k, r)| {
            let (_, _, min_side) = area_range(*k);
            r.w().min(r.d()) >= min_side && r.w().max(r.d()) / r.w().min(r.d()) <= 2.6
        });
        if ok {
            layout = Some(out);
            break;
        }
    }
    let layout = layout.ok_or("no floorplan order gave rooms of usable shape")?;
    let half = WALL_THICKNESS / 2.0;
    let rooms: Vec<Room> = layout
        .iter()
        .enumerate()
        .map(|(i, (k, r))| Room {
            index: i,
            kind: *k,
            rect: *r,
            interior: r.expand(-half),
            floor: materials::floor(*k, rng),
            wall: materials::wall(rng),
        })
        .collect();
    // Adjacency edges wide enough for a door with margins.
    let mut edges = Vec::new();
    for i in 0..rooms.len() {
        for j in i + 1..rooms.len() {
            if let Some(e) = shared_edge(&rooms[i].rect, &rooms[j].rect, 1.6) {
                edges.push((i, j, e));
            }
        }
    }
    // Random spanning tree grown from the living room (Prim with random edge order), then a
    // few extra doors so that houses have loops.
    let start = rooms
        .iter()
        .position(|r| r.kind == RoomKind::Living)
        .unwrap_or(0);
    let mut in_tree = vec![false; rooms.len()];
    in_tree[start] = true;
    let mut chosen = Vec::new();
    loop {
        let frontier: Vec<usize> = (0..edges.len())
            .filter(|&e| in_tree[edges[e].0] != in_tree[edges[e].1])
            .collect();
        if frontier.is_empty() {
            break;
        }
        let e = *rng.pick(&frontier);
        in_tree[edges[e].0] = true;
        in_tree[edges[e].1] = true;
        chosen.push(e);
    }
    if in_tree.iter().any(|t| !t) {
        return Err("a room shares no wall long enough for a door".into());
    }
    for e in 0..edges.len() {
        if !chosen.contains(&e) && rng.chance(0.3) {
            chosen.push(e);
        }
    }
    chosen.sort_unstable();
    let mut doors = Vec::new();
    for e in chosen {
        let (i, j, (vertical, at, lo, hi)) = edges[e];
        let avail = hi - lo - 0.6;
        let width = if open_plan(rooms[i].kind, rooms[j].kind) && avail > 2.2 && rng.chance(0.6) {
            snap(rng.range(1.6, avail.min(3.0)))
        } else {
            snap(rng.range(0.9, 1.1))
        };
        let start = snap(rng.range(lo + 0.3, hi - 0.3 - width));
        doors.push(Door {
            rooms: [i, j],
            vertical,
            at,
            from: start,
            to: start + width,
            height: 2.1,
        });
    }
    Ok(Plan {
        bounds,
        rooms,
        doors,
    })
}
