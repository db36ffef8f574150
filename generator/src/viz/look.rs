//! `evr house`'s look at one house: its counts, and the files asked for — the spec JSON, the
//! glTF binary, the top-down map with an optional shortest path drawn on it.
use super::{TopDown, write_glb};
use crate::error::{Error, Result};
use crate::world::World;
use evr_core::actions::Action;
use evr_core::pose::Pose;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Colour of the shortest path on the top-down map.
const PATH_COLOUR: [u8; 3] = [20, 60, 220];

/// A house's counts (the first line `evr house` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HouseSummary {
    /// House id.
    pub id: String,
    /// Rooms.
    pub rooms: usize,
    /// Objects, targets and clutter.
    pub objects: usize,
    /// Clutter objects.
    pub clutter: usize,
    /// Floor area inside the walls, m².
    pub floor_area_m2: f32,
    /// Floor the agent can stand on, m².
    pub free_area_m2: f32,
}

/// The counts of `world`'s house.
pub fn summary(world: &World) -> HouseSummary {
    let s = world.house.stats();
    HouseSummary {
        id: world.house.id.clone(),
        rooms: s.rooms,
        objects: world.house.objects.len(),
        clutter: s.clutter,
        floor_area_m2: s.floor_area_m2,
        free_area_m2: world.grid.free_area_m2(),
    }
}

/// Which files to write.
#[derive(Debug, Clone, Default)]
pub struct HouseFiles {
    /// The house spec JSON.
    pub json: Option<PathBuf>,
    /// The house as glTF binary.
    pub gltf: Option<PathBuf>,
    /// The top-down map PNG.
    pub topdown: Option<PathBuf>,
    /// Map resolution, pixels per metre.
    pub px_per_m: f32,
    /// Draw the shortest path from this pose to this object id on the map.
    pub route: Option<(Pose, u32)>,
}

/// What [`write_files`] did beyond writing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HouseFilesReport {
    /// The shortest path drawn on the map, when one was asked for.
    pub shortest_path: Option<Vec<Action>>,
}

/// Writes the files asked for (the route only matters with a top-down map).
pub fn write_files(world: &World, f: &HouseFiles) -> Result<HouseFilesReport> {
    let house = &world.house;
    if let Some(p) = &f.json {
        evr_core::error::write_atomic(p, house.to_json().as_bytes())?;
    }
    if let Some(p) = &f.gltf {
        write_glb(house, p)?;
    }
    let mut shortest_path = None;
    if let Some(p) = &f.topdown {
        let mut td = TopDown::new(house, Some(&world.grid), f.px_per_m);
        if let Some((start, to)) = f.route {
            // Named by the option, as the user gave the object there.
            let actions = world.shortest_path(start, to).map_err(|e| Error::Options {
                option: format!("--to {to}"),
                message: e.to_string(),
            })?;
            td.path(&world.execute(start, &actions).poses, PATH_COLOUR);
            shortest_path = Some(actions);
        }
        save_image(&td.image(), p)?;
    }
    Ok(HouseFilesReport { shortest_path })
}

/// Saves an image at `path`, in the format its extension names.
pub(crate) fn save_image(img: &image::RgbImage, path: &Path) -> Result<()> {
    img.save(path).map_err(|e| {
        evr_core::Error::Image {
            what: format!("writing {}", path.display()),
            message: e.to_string(),
        }
        .into()
    })
}
