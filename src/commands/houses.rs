//! `evr houses`: synthesise every house of a profile and print statistics per split, showing
//! whether the instance quotas can be met.
use crate::progress::Bars;
use anyhow::Result;
use evr_core::profile::{HouseLists, Profile};
use evr_generator::viz::survey::survey;
use std::path::Path;

/// Arguments of `evr houses`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path).
    #[arg(long, default_value = "paper")]
    profile: String,
    /// Also print the statistics as one JSON line.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let cap = profile.spawn.max_per_category_per_house;
    // The header first: the houses' progress bars (stderr) follow it.
    println!(
        "| split | houses | rooms/house | objects/house | free m²/house | category | objects | houses with it | quota | max instances (≤{cap}/house) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let s = survey(&profile, &lists, &Bars::default())?;
    for (split, sp) in &s.0 {
        for (ci, (c, cs)) in sp.categories.iter().enumerate() {
            let head = if ci == 0 {
                let (r, o, f) = (
                    sp.rooms_per_house,
                    sp.objects_per_house,
                    sp.free_m2_per_house,
                );
                format!(
                    "| {} | {} | {r:.1} | {o:.1} | {f:.1} ",
                    split.name(),
                    sp.houses
                )
            } else {
                "| | | | | ".to_string()
            };
            let short = if cs.meets_quota() { "" } else { " (short!)" };
            println!(
                "{head}| {c} | {} | {} | {} | {}{short} |",
                cs.objects, cs.houses, cs.quota, cs.capacity
            );
        }
    }
    if a.json {
        println!("{}", serde_json::to_value(&s)?);
    }
    Ok(())
}
