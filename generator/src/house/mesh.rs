//! A house's triangle meshes for the renderer, built from its spec alone.
use super::{HouseSpec, WALL_THICKNESS};
use crate::geom::Rect;
use crate::scene::{Cell, ID_CEILING, ID_FLOOR, ID_WALL, Portal, Scene};
use glam::{Mat3, Vec3};

/// Box faces in [`Scene::add_box`] order.
const FACE_BOTTOM: usize = 2;
const FACE_TOP: usize = 3;
const EPS: f32 = 1e-3;

/// One piece of wall: its floor rectangle, vertical extent and owning room.
struct WallPiece {
    rect: Rect,
    y0: f32,
    y1: f32,
    room: usize,
}

/// Splits [lo, hi] by removing the gaps, returning what is left.
fn subtract(lo: f32, hi: f32, gaps: &[(f32, f32)]) -> Vec<(f32, f32)> {
    let mut gaps: Vec<(f32, f32)> = gaps.to_vec();
    gaps.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    let mut cur = lo;
    for (a, b) in gaps {
        if a > cur + EPS {
            out.push((cur, a.min(hi)));
        }
        cur = cur.max(b);
    }
    if hi > cur + EPS {
        out.push((cur, hi));
    }
    out
}

/// Every room's half-thickness wall strips along its four edges, with doorway gaps and lintels.
fn wall_pieces(house: &HouseSpec) -> Vec<WallPiece> {
    let half = WALL_THICKNESS / 2.0;
    let mut out = Vec::new();
    for room in &house.rooms {
        let r = room.rect;
        // (vertical, line, inner side sign, lo, hi)
        let edges = [
            (false, r.z0, 1.0, r.x0, r.x1),
            (false, r.z1, -1.0, r.x0, r.x1),
            (true, r.x0, 1.0, r.z0, r.z1),
            (true, r.x1, -1.0, r.z0, r.z1),
        ];
        for (vertical, at, sign, lo, hi) in edges {
            let doors: Vec<_> = house
                .doors
                .iter()
                .filter(|d| {
                    d.vertical == vertical
                        && (d.at - at).abs() < EPS
                        && d.rooms.contains(&room.index)
                })
                .collect();
            let gaps: Vec<(f32, f32)> = doors.iter().map(|d| (d.from, d.to)).collect();
            let strip = |a: f32, b: f32| {
                let (t0, t1) = if sign > 0.0 {
                    (at, at + half)
                } else {
                    (at - half, at)
                };
                if vertical {
                    Rect::new(t0, a, t1, b)
                } else {
                    Rect::new(a, t0, b, t1)
                }
            };
            for (a, b) in subtract(lo, hi, &gaps) {
                out.push(WallPiece {
                    rect: strip(a, b),
                    y0: 0.0,
                    y1: house.wall_height,
                    room: room.index,
                });
            }
            for d in doors {
                out.push(WallPiece {
                    rect: strip(d.from, d.to),
                    y0: d.height,
                    y1: house.wall_height,
                    room: room.index,
                });
            }
        }
    }
    out
}

/// Floor-plane rectangles of the wall pieces that reach the floor (the agent's obstacles).
pub fn wall_rects(house: &HouseSpec) -> Vec<Rect> {
    wall_pieces(house)
        .into_iter()
        .filter(|p| p.y0 <= EPS)
        .map(|p| p.rect)
        .collect()
}

/// Builds the renderer's scene: furniture (instance id = object index + 1), then floors,
/// ceilings and walls as three structure objects.
pub fn build_scene(house: &HouseSpec) -> Scene {
    let mut s = Scene::default();
    for o in &house.objects {
        let mats: Vec<u32> = o.materials.iter().map(|m| s.add_material(*m)).collect();
        let origin = Vec3::new(o.center[0], 0.0, o.center[1]);
        let yaw = o.yaw_rad();
        let rot = Mat3::from_rotation_y(yaw);
        s.begin_object(o.id(), Some(o.kind));
        for p in &o.parts {
            let c = origin + rot * Vec3::from(p.center);
            let on_floor = p.center[1] - p.half[1] <= EPS;
            let skip: &[usize] = if on_floor { &[FACE_BOTTOM] } else { &[] };
            let m = mats.get(p.material as usize).copied().unwrap_or(0);
            s.add_box(c, Vec3::from(p.half), yaw, origin, o.id(), m, skip);
        }
        s.end_object();
    }
    let slab = 0.05;
    s.begin_object(ID_FLOOR, None);
    for r in &house.rooms {
        let m = s.add_material(r.floor);
        let (cx, cz) = r.rect.center();
        let c = Vec3::new(cx, -slab / 2.0, cz);
        let h = Vec3::new(r.rect.w() / 2.0, slab / 2.0, r.rect.d() / 2.0);
        s.add_box(c, h, 0.0, Vec3::ZERO, ID_FLOOR, m, &[FACE_BOTTOM]);
    }
    s.end_object();
    s.begin_object(ID_CEILING, None);
    let m = s.add_material(house.ceiling);
    for r in &house.rooms {
        let (cx, cz) = r.rect.center();
        let c = Vec3::new(cx, house.wall_height + slab / 2.0, cz);
        let h = Vec3::new(r.rect.w() / 2.0, slab / 2.0, r.rect.d() / 2.0);
        s.add_box(c, h, 0.0, Vec3::ZERO, ID_CEILING, m, &[FACE_TOP]);
    }
    s.end_object();
    s.cells = cells(house);
    s.begin_object(ID_WALL, None);
    for p in wall_pieces(house) {
        let m = s.add_material(house.rooms[p.room].wall);
        let (cx, cz) = p.rect.center();
        let c = Vec3::new(cx, (p.y0 + p.y1) / 2.0, cz);
        let h = Vec3::new(p.rect.w() / 2.0, (p.y1 - p.y0) / 2.0, p.rect.d() / 2.0);
        s.add_box(c, h, 0.0, Vec3::ZERO, ID_WALL, m, &[]);
    }
    s.end_object();
    s
}

/// The rooms as cells and their doorways as portals: each room's rectangle on the wall centre
/// lines holds its floor, ceiling, furniture and its half of every wall, and its walls (full
/// height but for the doorways) close it.
fn cells(house: &HouseSpec) -> Vec<Cell> {
    house
        .rooms
        .iter()
        .map(|r| Cell {
            rect: [r.rect.x0, r.rect.z0, r.rect.x1, r.rect.z1],
            portals: house
                .doors
                .iter()
                .filter_map(|d| {
                    let k = d.rooms.iter().position(|&x| x == r.index)?;
                    let (a, b) = if d.vertical {
                        ([d.at, d.from], [d.at, d.to])
                    } else {
                        ([d.from, d.at], [d.to, d.at])
                    };
                    Some(Portal {
                        to: d.rooms[1 - k],
                        a,
                        b,
                    })
                })
                .collect(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::subtract;
    #[test]
    fn subtract_gaps() {
        assert_eq!(
            subtract(0.0, 4.0, &[(1.0, 2.0)]),
            vec![(0.0, 1.0), (2.0, 4.0)]
        );
        assert_eq!(
            subtract(0.0, 4.0, &[(0.0, 1.0), (3.0, 4.0)]),
            vec![(1.0, 3.0)]
        );
        assert_eq!(subtract(0.0, 4.0, &[]), vec![(0.0, 4.0)]);
    }
}
