//! `evr profiles`: list and validate the profiles, or print one.
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile, Split, list_profiles};
use std::path::Path;

/// Arguments of `evr profiles`.
#[derive(clap::Args)]
pub struct Args {
    /// Print this profile (name or path) as canonical JSON instead of the table.
    #[arg(long)]
    show: Option<String>,
}

/// Runs the subcommand.
pub fn run(args: Args, manifests: &Path) -> Result<()> {
    if let Some(name) = args.show {
        println!("{}", Profile::resolve(&name, manifests)?.to_json());
        return Ok(());
    }
    let lists = HouseLists::load(manifests)?;
    println!(
        "| profile | houses (train/val/test) | instances (train/val/test) | image | description |"
    );
    println!("|---|---|---|---|---|");
    for name in list_profiles(manifests)? {
        let p = Profile::resolve(&name, manifests)?;
        for s in Split::ALL {
            lists.for_profile(&p, s)?;
        }
        let h: Vec<String> = Split::ALL
            .iter()
            .map(|s| p.split(*s).houses.to_string())
            .collect();
        let n: Vec<String> = Split::ALL
            .iter()
            .map(|s| p.split(*s).total().to_string())
            .collect();
        println!(
            "| {} | {} | {} | {}×{} +{} | {} |",
            p.name,
            h.join("/"),
            n.join("/"),
            p.camera.width,
            p.camera.height,
            p.camera.border,
            p.description
        );
    }
    Ok(())
}
