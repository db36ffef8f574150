//! `evr render`: render one pose of a house (RGB, id map, depth, target masks as PNG), or a
//! whole shortest-path episode as a contact sheet — for any pose, or for a dataset instance.
mod subject;

use anyhow::{Result, bail};
use evr_generator::viz::view::View;
use std::path::{Path, PathBuf};

pub use super::RenderArgs;

/// Arguments of `evr render`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path): image size, camera, seed. Ignored with `--instance` (the
    /// dataset's own profile applies).
    #[arg(long, default_value = "paper")]
    profile: String,
    /// House id, e.g. house-0042 (not needed with `--instance`).
    #[arg(long, required_unless_present = "instance")]
    house: Option<String>,
    /// Camera pose "X,Z,YAW" (metres, metres, degrees; yaw 0 faces −z, 90 faces −x); the
    /// instance's spawn with `--instance`.
    #[arg(long, required_unless_present = "instance")]
    pose: Option<String>,
    /// Object id of the target whose visible/amodal masks are drawn: the 1-based `id` of an
    /// object in `evr house --json` (a dataset instance goes to `--instance`).
    #[arg(long, conflicts_with = "instance")]
    target: Option<String>,
    /// A dataset instance id (`split/house/category/NN`): its spawn, target and shortest-path
    /// episode, read from `--data`.
    #[arg(long, requires = "data")]
    instance: Option<String>,
    /// Dataset folder holding `--instance`.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Also render the shortest-path episode from the pose to the target as a contact sheet.
    #[arg(long)]
    episode: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    render: RenderArgs,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let mut view = View::open(&subject::of(&a, manifests)?, &a.out, &a.render.options()?)?;
    let f = view.frame()?;
    if let Some(t) = &f.target {
        println!(
            "target {}: visible {} px, amodal {} px, visibility {:.3}, visible box {:?}, amodal box {:?}",
            t.id, t.visible_area, t.amodal_area, t.visibility, t.visible_box, t.amodal_box
        );
    }
    for f in &f.files {
        println!("wrote {}", f.display());
    }
    if a.episode || a.instance.is_some() {
        if a.instance.is_none() && a.target.is_none() {
            bail!("--episode needs --target or --instance");
        }
        let e = view.episode()?;
        let names: Vec<&str> = e.actions.iter().map(|a| a.name()).collect();
        let n = e.shortest_path;
        println!("episode ({n} shortest-path actions): {}", names.join(" "));
        println!("wrote {}", e.sheet.display());
    }
    Ok(())
}
