//! `evr house`: look at one house — spec JSON, top-down map (optionally with a shortest path),
//! glTF export.
use anyhow::{Context, Result, anyhow};
use evr_core::pose::Pose;
use evr_core::profile::Profile;
use evr_generator::viz::{TopDown, write_glb};
use evr_generator::world::World;
use std::path::{Path, PathBuf};

/// Arguments of `evr house`.
#[derive(clap::Args)]
pub struct Args {
    /// House id, e.g. house-0042.
    id: String,
    /// Profile (name or path) whose seed and agent settings apply.
    #[arg(long, default_value = "paper")]
    profile: String,
    /// Write the top-down map PNG here.
    #[arg(long)]
    topdown: Option<PathBuf>,
    /// Write the house as glTF binary (.glb) here.
    #[arg(long)]
    gltf: Option<PathBuf>,
    /// Write the house spec JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overlay the shortest path from this pose "X,Z,YAW" to `--to`.
    #[arg(long, requires = "to")]
    from: Option<String>,
    /// Instance id of the target object for `--from`.
    #[arg(long)]
    to: Option<u32>,
    /// Map resolution in pixels per metre.
    #[arg(long, default_value_t = 40.0)]
    px_per_m: f32,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let world = World::generate(&profile, &a.id)?;
    let (house, grid) = (&world.house, &world.grid);
    let s = house.stats();
    println!(
        "{}: {} rooms, {} objects ({} clutter), {:.1} m² floor, {:.1} m² free for the agent",
        house.id,
        s.rooms,
        house.objects.len(),
        s.clutter,
        s.floor_area_m2,
        grid.free_area_m2()
    );
    if let Some(p) = &a.json {
        evr_core::error::write_atomic(p, house.to_json().as_bytes())?;
    }
    if let Some(p) = &a.gltf {
        write_glb(house, p)?;
    }
    if let Some(p) = &a.topdown {
        let mut td = TopDown::new(house, Some(grid), a.px_per_m);
        if let (Some(from), Some(to)) = (&a.from, a.to) {
            let start = Pose::parse(from)
                .ok_or_else(|| anyhow!("--from: expected X,Z,YAW, got `{from}`"))?;
            let actions = world
                .shortest_path(start, to)
                .with_context(|| format!("--to {to}"))?;
            let poses = world.execute(start, &actions).poses;
            td.path(&poses, [20, 60, 220]);
            let names: Vec<&str> = actions.iter().map(|a| a.name()).collect();
            println!(
                "shortest path ({} actions): {}",
                actions.len(),
                names.join(" ")
            );
        }
        td.image()
            .save(p)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
