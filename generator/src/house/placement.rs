//! Furniture placement, ProcTHOR-like: per room type a recipe of items, each anchored against a
//! wall (back to the wall, front into the room), in a corner, or free-standing with clearance;
//! quarter-turn rotations; footprints never overlap each other, other items' front clearances,
//! or the keep-out zones in front of doorways. Groups (table + chairs, desk + chair) are placed
//! together.
use super::families::{self, TableUse};
use super::{HouseSpec, Object, RoomKind};
use crate::geom::Rect;
use evr_core::categories::{Category, Clutter, Kind};
use evr_core::rng::Rng;

/// Depth of the keep-out zone on each side of a doorway, metres.
pub const DOOR_KEEP_OUT: f32 = 0.6;
/// Gap between an object's back and the wall face.
const WALL_GAP: f32 = 0.02;
/// Candidate positions tried per item.
const TRIES: usize = 40;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Anchor {
    Wall,
    Corner,
    Free,
}

#[derive(Clone, Copy, Debug)]
enum Group {
    None,
    /// A dining table with this many chairs around it.
    Dining(usize),
    /// A desk with a chair in front.
    Desk,
}

#[derive(Clone, Copy)]
struct Item {
    kind: Kind,
    anchor: Anchor,
    /// Free floor needed in front of the object (all around for free-standing ones).
    clear: f32,
    table_use: TableUse,
    group: Group,
}

fn item(kind: Kind, anchor: Anchor, clear: f32) -> Item {
    Item {
        kind,
        anchor,
        clear,
        table_use: TableUse::Dining,
        group: Group::None,
    }
}

fn t(c: Category) -> Kind {
    Kind::Target(c)
}
fn k(c: Clutter) -> Kind {
    Kind::Clutter(c)
}

fn dining(rng: &mut Rng, chairs_lo: usize, chairs_hi: usize) -> Item {
    let n = rng.int(chairs_lo as i64, chairs_hi as i64) as usize;
    Item {
        group: Group::Dining(n),
        ..item(t(Category::Table), Anchor::Free, 0.7)
    }
}

fn desk() -> Item {
    Item {
        group: Group::Desk,
        ..item(t(Category::Desk), Anchor::Wall, 0.75)
    }
}

fn coffee() -> Item {
    Item {
        table_use: TableUse::Coffee,
        ..item(t(Category::Table), Anchor::Free, 0.45)
    }
}

/// The furniture list of a room, drawn from its type's recipe.
fn recipe(kind: RoomKind, rng: &mut Rng) -> Vec<Item> {
    use Anchor::*;
    let mut v = Vec::new();
    let maybe = |v: &mut Vec<Item>, rng: &mut Rng, p: f32, it: Item| {
        if rng.chance(p) {
            v.push(it);
        }
    };
    match kind {
        RoomKind::Living => {
            v.push(item(t(Category::Sofa), Wall, 0.6));
            maybe(&mut v, rng, 0.4, item(t(Category::Sofa), Wall, 0.6));
            maybe(&mut v, rng, 0.8, coffee());
            maybe(&mut v, rng, 0.7, item(k(Clutter::TvStand), Wall, 0.5));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Armchair), Free, 0.4));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Shelf), Wall, 0.4));
            maybe(&mut v, rng, 0.3, item(k(Clutter::Cabinet), Wall, 0.4));
            maybe(&mut v, rng, 0.3, item(t(Category::Chair), Free, 0.3));
            let d = dining(rng, 2, 4);
            maybe(&mut v, rng, 0.25, d);
            maybe(&mut v, rng, 0.15, desk());
            maybe(&mut v, rng, 0.7, item(k(Clutter::Plant), Corner, 0.0));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Lamp), Corner, 0.0));
            maybe(&mut v, rng, 0.2, item(k(Clutter::Box), Corner, 0.0));
        }
        RoomKind::Kitchen => {
            v.push(item(t(Category::Fridge), Wall, 0.7));
            v.push(item(k(Clutter::Counter), Wall, 0.7));
            maybe(&mut v, rng, 0.6, item(k(Clutter::Counter), Wall, 0.7));
            let d = dining(rng, 2, 4);
            maybe(&mut v, rng, 0.5, d);
            maybe(&mut v, rng, 0.4, item(k(Clutter::Cabinet), Wall, 0.4));
            maybe(&mut v, rng, 0.15, item(t(Category::Washer), Wall, 0.6));
            maybe(&mut v, rng, 0.2, item(k(Clutter::Plant), Corner, 0.0));
        }
        RoomKind::Dining => {
            v.push(dining(rng, 2, 6));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Cabinet), Wall, 0.4));
            maybe(&mut v, rng, 0.4, item(k(Clutter::Shelf), Wall, 0.4));
            maybe(&mut v, rng, 0.3, item(t(Category::Dresser), Wall, 0.5));
            maybe(&mut v, rng, 0.6, item(k(Clutter::Plant), Corner, 0.0));
            maybe(&mut v, rng, 0.3, item(k(Clutter::Lamp), Corner, 0.0));
        }
        RoomKind::Bedroom => {
            v.push(item(t(Category::Bed), Wall, 0.6));
            maybe(&mut v, rng, 0.85, item(t(Category::Dresser), Wall, 0.5));
            maybe(&mut v, rng, 0.7, item(k(Clutter::Nightstand), Wall, 0.2));
            maybe(&mut v, rng, 0.6, item(k(Clutter::Wardrobe), Wall, 0.6));
            maybe(&mut v, rng, 0.35, desk());
            maybe(&mut v, rng, 0.2, item(t(Category::Chair), Corner, 0.0));
            maybe(&mut v, rng, 0.4, item(k(Clutter::Lamp), Corner, 0.0));
            maybe(&mut v, rng, 0.3, item(k(Clutter::Plant), Corner, 0.0));
            maybe(&mut v, rng, 0.3, item(k(Clutter::Box), Corner, 0.0));
        }
        RoomKind::Study => {
            v.push(desk());
            maybe(&mut v, rng, 0.3, desk());
            maybe(&mut v, rng, 0.8, item(k(Clutter::Shelf), Wall, 0.4));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Cabinet), Wall, 0.4));
            maybe(&mut v, rng, 0.3, item(t(Category::Sofa), Wall, 0.6));
            maybe(&mut v, rng, 0.3, item(k(Clutter::Armchair), Free, 0.4));
            maybe(&mut v, rng, 0.2, item(t(Category::Dresser), Wall, 0.5));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Lamp), Corner, 0.0));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Plant), Corner, 0.0));
        }
        RoomKind::Laundry => {
            v.push(item(t(Category::Washer), Wall, 0.6));
            maybe(&mut v, rng, 0.5, item(t(Category::Washer), Wall, 0.6));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Cabinet), Wall, 0.4));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Shelf), Wall, 0.4));
            maybe(&mut v, rng, 0.5, item(k(Clutter::Box), Corner, 0.0));
        }
        RoomKind::Bathroom => {
            v.push(item(k(Clutter::Toilet), Wall, 0.5));
            maybe(&mut v, rng, 0.6, item(k(Clutter::Cabinet), Wall, 0.4));
            maybe(&mut v, rng, 0.3, item(t(Category::Washer), Wall, 0.6));
        }
    }
    v
}

/// Where a missing target category is added: the room types that host it, in preference order.
fn home_of(c: Category) -> &'static [RoomKind] {
    use RoomKind::*;
    match c {
        Category::Bed => &[Bedroom],
        Category::Chair => &[Dining, Study, Kitchen, Living],
        Category::Desk => &[Study, Bedroom, Living],
        Category::Dresser => &[Bedroom, Dining, Study],
        Category::Fridge => &[Kitchen],
        Category::Sofa => &[Living, Study],
        Category::Table => &[Dining, Kitchen, Living],
        Category::Washer => &[Laundry, Bathroom, Kitchen],
    }
}

fn default_item(c: Category, rng: &mut Rng) -> Item {
    match c {
        Category::Chair => item(t(c), Anchor::Corner, 0.0),
        Category::Desk => desk(),
        Category::Table => dining(rng, 2, 4),
        Category::Bed => item(t(c), Anchor::Wall, 0.6),
        Category::Sofa => item(t(c), Anchor::Wall, 0.6),
        Category::Fridge => item(t(c), Anchor::Wall, 0.7),
        Category::Dresser => item(t(c), Anchor::Wall, 0.5),
        Category::Washer => item(t(c), Anchor::Wall, 0.6),
    }
}

/// State of one room while it is furnished.
struct Layout {
    interior: Rect,
    /// Footprints of placed objects and the door keep-outs (hard obstacles).
    solid: Vec<Rect>,
    /// Clearance zones: (zone, owner object index in the house).
    zones: Vec<(Rect, usize)>,
}

impl Layout {
    /// Whether `fp` (with its clearance `zone`) fits; `group` exempts its leader's zone.
    fn fits(&self, fp: &Rect, zone: Option<&Rect>, group: Option<usize>) -> bool {
        if !self.interior.contains_rect(fp, 1e-4) {
            return false;
        }
        if self.solid.iter().any(|s| s.overlaps(fp)) {
            return false;
        }
        if self
            .zones
            .iter()
            .any(|(z, owner)| Some(*owner) != group && z.overlaps(fp))
        {
            return false;
        }
        if let Some(z) = zone {
            if !self.interior.contains_rect(z, 1e-4) {
                return false;
            }
            // Door keep-outs are in `solid` too; a clearance zone may not hide an object.
            if self.solid.iter().any(|s| s.overlaps(z)) {
                return false;
            }
        }
        true
    }
}

/// World footprint size (x, z) of a local w×d box after `rot` quarter turns.
fn world_size(w: f32, d: f32, rot: u8) -> (f32, f32) {
    if rot % 2 == 0 { (w, d) } else { (d, w) }
}

/// The clearance zone in front of a footprint for an object facing `rot`.
fn front_zone(fp: &Rect, rot: u8, depth: f32) -> Rect {
    match rot % 4 {
        0 => Rect::new(fp.x0, fp.z1, fp.x1, fp.z1 + depth),
        1 => Rect::new(fp.x1, fp.z0, fp.x1 + depth, fp.z1),
        2 => Rect::new(fp.x0, fp.z0 - depth, fp.x1, fp.z0),
        _ => Rect::new(fp.x0 - depth, fp.z0, fp.x0, fp.z1),
    }
}

/// Candidate (centre, rotation) for an anchored placement against wall `side`
/// (0 = −z wall, 1 = −x wall, 2 = +z wall, 3 = +x wall); `corner` pins it to a wall end.
fn wall_candidate(
    r: &Rect,
    side: usize,
    w: f32,
    d: f32,
    rng: &mut Rng,
    corner: bool,
) -> (f32, f32, u8) {
    // Rotation making the front face into the room from that wall.
    let rot = [0u8, 1, 2, 3][side];
    let (fw, fd) = world_size(w, d, rot);
    let along = |lo: f32, hi: f32, size: f32, rng: &mut Rng| {
        let (a, b) = (lo + size / 2.0 + WALL_GAP, hi - size / 2.0 - WALL_GAP);
        if b <= a {
            (lo + hi) / 2.0
        } else if corner {
            if rng.chance(0.5) { a } else { b }
        } else {
            rng.range(a, b)
        }
    };
    match side {
        0 => (along(r.x0, r.x1, fw, rng), r.z0 + fd / 2.0 + WALL_GAP, rot),
        1 => (r.x0 + fw / 2.0 + WALL_GAP, along(r.z0, r.z1, fd, rng), rot),
        2 => (along(r.x0, r.x1, fw, rng), r.z1 - fd / 2.0 - WALL_GAP, rot),
        _ => (r.x1 - fw / 2.0 - WALL_GAP, along(r.z0, r.z1, fd, rng), rot),
    }
}

fn make_object(
    house: &HouseSpec,
    room: usize,
    shape: &families::Shape,
    kind: Kind,
    cx: f32,
    cz: f32,
    rot: u8,
) -> Object {
    let (fw, fd) = world_size(shape.size[0], shape.size[2], rot);
    Object {
        index: house.objects.len(),
        kind,
        family: shape.family.clone(),
        room,
        center: [cx, cz],
        rotation: rot,
        size: shape.size,
        footprint: Rect::centered(cx, cz, fw, fd),
        materials: shape.materials.clone(),
        parts: shape.parts.clone(),
    }
}

/// Tries to place one shape; returns the new object's index.
fn place_one(
    house: &mut HouseSpec,
    lay: &mut Layout,
    room: usize,
    it: &Item,
    shape: &families::Shape,
    rng: &mut Rng,
) -> Option<usize> {
    let (w, d) = (shape.size[0], shape.size[2]);
    for _ in 0..TRIES {
        let (cx, cz, rot) = match it.anchor {
            Anchor::Wall | Anchor::Corner => {
                let side = rng.below(4);
                wall_candidate(&lay.interior, side, w, d, rng, it.anchor == Anchor::Corner)
            }
            Anchor::Free => {
                let rot = rng.below(4) as u8;
                let (fw, fd) = world_size(w, d, rot);
                let m = it.clear + 0.05;
                let r = lay.interior.expand(-m);
                if r.w() < fw || r.d() < fd {
                    continue;
                }
                (
                    rng.range(r.x0 + fw / 2.0, r.x1 - fw / 2.0),
                    rng.range(r.z0 + fd / 2.0, r.z1 - fd / 2.0),
                    rot,
                )
            }
        };
        let (fw, fd) = world_size(w, d, rot);
        let fp = Rect::centered(cx, cz, fw, fd);
        let zone = match it.anchor {
            Anchor::Free if it.clear > 0.0 => Some(fp.expand(it.clear)),
            Anchor::Wall if it.clear > 0.0 => Some(front_zone(&fp, rot, it.clear)),
            _ => None,
        };
        if lay.fits(&fp, zone.as_ref(), None) {
            let obj = make_object(house, room, shape, it.kind, cx, cz, rot);
            let idx = obj.index;
            house.objects.push(obj);
            lay.solid.push(fp);
            if let Some(z) = zone {
                lay.zones.push((z, idx));
            }
            return Some(idx);
        }
    }
    None
}

/// Places a chair facing the leader's footprint from side `side` at offset `t` (0..1) along it.
fn place_chair_at(
    house: &mut HouseSpec,
    lay: &mut Layout,
    room: usize,
    leader: usize,
    side: u8,
    t: f32,
    rng: &mut Rng,
) -> bool {
    let shape = families::build(Kind::Target(Category::Chair), rng, TableUse::Dining);
    let lfp = house.objects[leader].footprint;
    // The chair's front faces the leader: rotation such that its front points at the table.
    let rot = (side + 2) % 4;
    let (fw, fd) = world_size(shape.size[0], shape.size[2], rot);
    const GAP: f32 = 0.05;
    let (cx, cz) = match side {
        0 => (lfp.x0 + t * lfp.w(), lfp.z1 + GAP + fd / 2.0),
        2 => (lfp.x0 + t * lfp.w(), lfp.z0 - GAP - fd / 2.0),
        1 => (lfp.x1 + GAP + fw / 2.0, lfp.z0 + t * lfp.d()),
        _ => (lfp.x0 - GAP - fw / 2.0, lfp.z0 + t * lfp.d()),
    };
    let fp = Rect::centered(cx, cz, fw, fd);
    if !lay.fits(&fp, None, Some(leader)) {
        return false;
    }
    let obj = make_object(
        house,
        room,
        &shape,
        Kind::Target(Category::Chair),
        cx,
        cz,
        rot,
    );
    house.objects.push(obj);
    lay.solid.push(fp);
    true
}

fn place_group(
    house: &mut HouseSpec,
    lay: &mut Layout,
    room: usize,
    leader: usize,
    group: Group,
    rng: &mut Rng,
) {
    match group {
        Group::None => {}
        Group::Desk => {
            // The desk faces into the room: the chair sits on its front side, facing it.
            // Side indices of `place_chair_at` follow the rotation's front direction.
            let front_side = house.objects[leader].rotation % 4;
            place_chair_at(house, lay, room, leader, front_side, 0.5, rng);
        }
        Group::Dining(n) => {
            let lfp = house.objects[leader].footprint;
            // Long sides first (0/2 when the table is wider along x), then the ends.
            let (long, ends) = if lfp.w() >= lfp.d() {
                ([0u8, 2], [1u8, 3])
            } else {
                ([1u8, 3], [0u8, 2])
            };
            let per_long = n.div_ceil(2).min(3);
            let mut slots = Vec::new();
            for s in long {
                for i in 0..per_long {
                    slots.push((s, (i as f32 + 0.5) / per_long as f32));
                }
            }
            for s in ends {
                slots.push((s, 0.5));
            }
            let mut placed = 0;
            for (side, tt) in slots {
                if placed == n {
                    break;
                }
                if place_chair_at(house, lay, room, leader, side, tt, rng) {
                    placed += 1;
                }
            }
        }
    }
}

/// Furnishes every room of `house`. Fails when a required target could not be placed.
pub fn furnish(house: &mut HouseSpec, rng: &mut Rng) -> Result<(), String> {
    let mut lists: Vec<Vec<Item>> = house.rooms.iter().map(|r| recipe(r.kind, rng)).collect();
    // Guarantee every target category a place in the house.
    for c in Category::ALL {
        let present = lists.iter().flatten().any(|it| {
            it.kind == Kind::Target(c) || (c == Category::Chair && !matches!(it.group, Group::None))
        });
        if present {
            continue;
        }
        let room = home_of(c)
            .iter()
            .find_map(|k| house.rooms.iter().position(|r| r.kind == *k))
            .ok_or(format!("no room can host a {c}"))?;
        let it = default_item(c, rng);
        lists[room].push(it);
    }
    for (room, mut items) in lists.into_iter().enumerate() {
        let interior = house.rooms[room].interior;
        let solid = house
            .doors
            .iter()
            .filter(|d| d.rooms.contains(&room))
            .map(|d| d.zone(DOOR_KEEP_OUT))
            .collect();
        let mut lay = Layout {
            interior,
            solid,
            zones: Vec::new(),
        };
        // Anchored and big things first: they have the fewest places to go.
        items.sort_by_key(|it| (it.anchor == Anchor::Corner, it.anchor == Anchor::Free));
        for it in items {
            let shape = families::build(it.kind, rng, it.table_use);
            match place_one(house, &mut lay, room, &it, &shape, rng) {
                Some(idx) => place_group(house, &mut lay, room, idx, it.group, rng),
                None => tracing::trace!(room, kind = it.kind.name(), "no place found"),
            }
        }
    }
    Ok(())
}
