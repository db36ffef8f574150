//! Procedural houses (spec §2): a pure function of (profile seed, house index).
//!
//! Stages, ProcTHOR-style: room programme → floorplan by recursive subdivision → doorways along
//! a spanning tree of room adjacencies (every room reachable) → furniture per room type from
//! parametric shape families, placed against walls / in corners / free-standing with clearance,
//! doorways kept free. A candidate that fails a check (a room too thin, a target category
//! missing, a room cut off by furniture) is redrawn with the next attempt seed; the reason of
//! every rejection is logged at debug level.
mod families;
mod floorplan;
mod materials;
mod mesh;
mod placement;

use crate::error::{Error, Result};
use crate::geom::Rect;
use crate::scene::Material;
use evr_core::categories::{Category, Kind};
use evr_core::profile::house_index;
use evr_core::rng::Rng;
use serde::{Deserialize, Serialize};

pub use mesh::build_scene;

/// Room types of the programme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoomKind {
    Living,
    Kitchen,
    Dining,
    Bedroom,
    Study,
    Laundry,
    Bathroom,
}

impl RoomKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            RoomKind::Living => "living",
            RoomKind::Kitchen => "kitchen",
            RoomKind::Dining => "dining",
            RoomKind::Bedroom => "bedroom",
            RoomKind::Study => "study",
            RoomKind::Laundry => "laundry",
            RoomKind::Bathroom => "bathroom",
        }
    }
}

/// A rectangular room. `rect` runs along the wall centre lines; `interior` is the free floor
/// inside the wall faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Index in [`HouseSpec::rooms`].
    pub index: usize,
    /// Room type.
    pub kind: RoomKind,
    /// Rectangle on the wall centre lines.
    pub rect: Rect,
    /// Free floor inside the walls.
    pub interior: Rect,
    /// Floor material.
    pub floor: Material,
    /// Wall paint on this room's side of its walls.
    pub wall: Material,
}

/// An open doorway between two rooms on their shared wall line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Door {
    /// The two rooms joined.
    pub rooms: [usize; 2],
    /// True for a wall along z (constant x), false for a wall along x (constant z).
    pub vertical: bool,
    /// The wall line coordinate (x for vertical walls, z otherwise).
    pub at: f32,
    /// Start and end of the opening along the wall.
    pub from: f32,
    /// End of the opening.
    pub to: f32,
    /// Opening height (a lintel fills the wall above).
    pub height: f32,
}

impl Door {
    /// The doorway's floor rectangle across the wall, grown `depth` into both rooms.
    pub fn zone(&self, depth: f32) -> Rect {
        if self.vertical {
            Rect::new(self.at - depth, self.from, self.at + depth, self.to)
        } else {
            Rect::new(self.from, self.at - depth, self.to, self.at + depth)
        }
    }
}

/// One box of an object's shape, in the object's local frame (origin at the footprint centre
/// on the floor, front facing local +z).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Box centre (local metres).
    pub center: [f32; 3],
    /// Half sizes.
    pub half: [f32; 3],
    /// Index into the object's materials.
    pub material: u8,
}

/// A piece of furniture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Object {
    /// Index in [`HouseSpec::objects`]; the render instance id is `index + 1`.
    pub index: usize,
    /// Target category or clutter kind.
    pub kind: Kind,
    /// Parametric shape family, e.g. `bed/platform`.
    pub family: String,
    /// Room it stands in.
    pub room: usize,
    /// Footprint centre (x, z).
    pub center: [f32; 2],
    /// Rotation in quarter turns (front = local +z rotated by `rotation · 90°` about y).
    pub rotation: u8,
    /// Local size (width along local x, height, depth along local z).
    pub size: [f32; 3],
    /// World footprint (axis-aligned because rotations are quarter turns).
    pub footprint: Rect,
    /// Materials used by the parts.
    pub materials: Vec<Material>,
    /// The shape.
    pub parts: Vec<Part>,
}

impl Object {
    /// Yaw of the object in radians.
    pub fn yaw_rad(&self) -> f32 {
        self.rotation as f32 * std::f32::consts::FRAC_PI_2
    }
    /// The target category, if it is a target.
    pub fn category(&self) -> Option<Category> {
        self.kind.category()
    }
    /// World centre of the object's bounding box (x, y, z).
    pub fn center3(&self) -> glam::Vec3 {
        glam::Vec3::new(self.center[0], self.size[1] / 2.0, self.center[1])
    }
    /// Render instance id.
    pub fn id(&self) -> u32 {
        crate::scene::object_id(self.index)
    }
}

/// Wall thickness in metres (each room owns half of it on its side).
pub const WALL_THICKNESS: f32 = 0.1;

/// A complete house: serialises to JSON and rebuilds its meshes with [`build_scene`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HouseSpec {
    /// Id, e.g. `house-0042`.
    pub id: String,
    /// House index (from the id).
    pub index: u64,
    /// Seed of the attempt that produced this house.
    pub seed: u64,
    /// Generation attempt that succeeded (0 = first).
    pub attempt: u32,
    /// Outer rectangle of the house (wall centre lines).
    pub bounds: Rect,
    /// Wall height in metres.
    pub wall_height: f32,
    /// Ceiling material.
    pub ceiling: Material,
    /// Rooms.
    pub rooms: Vec<Room>,
    /// Doorways.
    pub doors: Vec<Door>,
    /// Furniture.
    pub objects: Vec<Object>,
}

/// Maximum number of attempts before a house is declared impossible.
pub const MAX_ATTEMPTS: u32 = 64;

impl HouseSpec {
    /// Generates house `id` (`house-NNNN`) of a profile with master seed `seed`: the first
    /// attempt whose layout is valid and that `navigable` accepts (the navigation check lives
    /// with the navigation code and the profile's agent; see `world::generate_house`).
    pub fn generate(
        seed: u64,
        id: &str,
        navigable: &dyn Fn(&HouseSpec) -> std::result::Result<(), String>,
    ) -> Result<HouseSpec> {
        let index = house_index(id).ok_or_else(|| Error::House {
            id: id.to_string(),
            message: "not a house id like house-0042".into(),
        })?;
        let mut reasons = Vec::new();
        for attempt in 0..MAX_ATTEMPTS {
            let s = evr_core::rng::derive(seed, &format!("house/{index}"), attempt as u64);
            match generate_attempt(id, index, s, attempt).and_then(|h| navigable(&h).map(|()| h)) {
                Ok(h) => return Ok(h),
                Err(why) => {
                    tracing::debug!(house = id, attempt, "rejected: {why}");
                    reasons.push(why);
                }
            }
        }
        Err(Error::House {
            id: id.to_string(),
            message: format!(
                "no valid house in {MAX_ATTEMPTS} attempts; last reason: {}",
                reasons.last().map(String::as_str).unwrap_or("?")
            ),
        })
    }

    /// Parses a house spec from JSON.
    pub fn from_json(text: &str, origin: &std::path::Path) -> Result<HouseSpec> {
        serde_json::from_str(text).map_err(|e| {
            Error::from(evr_core::Error::Json {
                path: origin.to_path_buf(),
                message: e.to_string(),
            })
        })
    }

    /// Canonical JSON (deterministic bytes).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Objects of a target category.
    pub fn targets(&self, c: Category) -> impl Iterator<Item = &Object> {
        self.objects.iter().filter(move |o| o.category() == Some(c))
    }

    /// The object with render instance id `id`.
    pub fn object_by_id(&self, id: u32) -> Option<&Object> {
        self.objects.get((id as usize).checked_sub(1)?)
    }

    /// Floor-plane rectangles of the wall pieces that reach the floor.
    pub fn walls(&self) -> Vec<Rect> {
        mesh::wall_rects(self)
    }

    /// True when the floor segment between two points crosses no wall (doorways are open).
    pub fn wall_line_of_sight(&self, a: (f32, f32), b: (f32, f32)) -> bool {
        self.walls().iter().all(|w| !w.intersects_segment(a, b))
    }

    /// The floor-plane rectangles that block the agent: wall pieces and furniture footprints.
    pub fn obstacles(&self) -> Vec<Rect> {
        let mut v = mesh::wall_rects(self);
        v.extend(self.objects.iter().map(|o| o.footprint));
        v
    }

    /// Geometric validity: objects inside their rooms, no two footprints overlapping, parts
    /// inside their footprint, doorways free. Returns the first violation.
    pub fn check_layout(&self) -> std::result::Result<(), String> {
        for o in &self.objects {
            let room = self
                .rooms
                .get(o.room)
                .ok_or(format!("object {} has no room", o.index))?;
            if !room.interior.contains_rect(&o.footprint, 1e-4) {
                return Err(format!(
                    "object {} ({}) leaves room {}",
                    o.index, o.family, o.room
                ));
            }
            for d in &self.doors {
                if d.zone(placement::DOOR_KEEP_OUT).overlaps(&o.footprint) {
                    return Err(format!(
                        "object {} ({}) blocks a doorway",
                        o.index, o.family
                    ));
                }
            }
            for p in &o.parts {
                let inside = (0..3).all(|k| {
                    let lim = if k == 1 { o.size[1] } else { o.size[k] / 2.0 };
                    let (lo, hi) = (p.center[k] - p.half[k], p.center[k] + p.half[k]);
                    if k == 1 {
                        lo >= -1e-4 && hi <= lim + 1e-4
                    } else {
                        lo >= -lim - 1e-4 && hi <= lim + 1e-4
                    }
                });
                if !inside {
                    return Err(format!(
                        "a part of object {} ({}) leaves its bounds",
                        o.index, o.family
                    ));
                }
            }
        }
        for (i, a) in self.objects.iter().enumerate() {
            for b in &self.objects[i + 1..] {
                if a.footprint.overlaps(&b.footprint) {
                    return Err(format!(
                        "objects {} and {} interpenetrate",
                        a.index, b.index
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Per-house counts, for statistics.
#[derive(Debug, Clone, Default, Serialize)]
pub struct HouseStats {
    /// Rooms.
    pub rooms: usize,
    /// Target objects per category (label order).
    pub targets: [usize; Category::COUNT],
    /// Clutter objects.
    pub clutter: usize,
    /// Floor area inside the walls, m².
    pub floor_area_m2: f32,
}

impl HouseSpec {
    /// Counts for statistics.
    pub fn stats(&self) -> HouseStats {
        let mut s = HouseStats {
            rooms: self.rooms.len(),
            floor_area_m2: self.rooms.iter().map(|r| r.interior.area()).sum(),
            ..Default::default()
        };
        for o in &self.objects {
            match o.category() {
                Some(c) => s.targets[c.index()] += 1,
                None => s.clutter += 1,
            }
        }
        s
    }
}

fn generate_attempt(
    id: &str,
    index: u64,
    seed: u64,
    attempt: u32,
) -> std::result::Result<HouseSpec, String> {
    let mut rng = Rng::new(seed);
    let plan = floorplan::generate(&mut rng)?;
    let ceiling = materials::ceiling(&mut rng);
    let mut house = HouseSpec {
        id: id.to_string(),
        index,
        seed,
        attempt,
        bounds: plan.bounds,
        wall_height: rng.range(2.5, 2.9),
        ceiling,
        rooms: plan.rooms,
        doors: plan.doors,
        objects: Vec::new(),
    };
    placement::furnish(&mut house, &mut rng)?;
    for c in Category::ALL {
        if house.targets(c).next().is_none() {
            return Err(format!("no {c} placed"));
        }
    }
    house.check_layout()?;
    Ok(house)
}

#[cfg(test)]
mod tests;
