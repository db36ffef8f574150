//! `evr house`: look at one house — spec JSON, top-down map (optionally with a shortest path),
//! glTF export.
use anyhow::{Result, anyhow};
use evr_core::pose::Pose;
use evr_core::profile::Profile;
use evr_generator::viz::look::{HouseFiles, summary, write_files};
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
    /// Map resolution in pixels per metre (1 to 400: a 30 m house is then 12,000 px wide).
    #[arg(long, default_value_t = 40.0, value_parser = px_per_m)]
    px_per_m: f32,
}

/// Parses `--px-per-m` within 1..=400, before any map is allocated.
fn px_per_m(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (1.0..=400.0).contains(&v) => Ok(v),
        _ => Err(format!("`{s}` is not a resolution within 1..=400 px/m")),
    }
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let world = World::generate(&profile, &a.id)?;
    let s = summary(&world);
    println!(
        "{}: {} rooms, {} objects ({} clutter), {:.1} m² floor, {:.1} m² free for the agent",
        s.id, s.rooms, s.objects, s.clutter, s.floor_area_m2, s.free_area_m2
    );
    // The route is drawn on the map only, so without one `--from` is not read.
    let route = match (&a.topdown, &a.from, a.to) {
        (Some(_), Some(from), Some(to)) => {
            let start = Pose::parse(from)
                .ok_or_else(|| anyhow!("--from: expected X,Z,YAW, got `{from}`"))?;
            Some((start, to))
        }
        _ => None,
    };
    let files = HouseFiles {
        json: a.json,
        gltf: a.gltf,
        topdown: a.topdown,
        px_per_m: a.px_per_m,
        route,
    };
    if let Some(actions) = write_files(&world, &files)?.shortest_path {
        let names: Vec<&str> = actions.iter().map(|a| a.name()).collect();
        println!(
            "shortest path ({} actions): {}",
            actions.len(),
            names.join(" ")
        );
    }
    Ok(())
}
