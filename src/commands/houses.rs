//! `evr houses`: synthesise every house of a profile and print statistics per split, showing
//! whether the instance quotas can be met.
use anyhow::Result;
use evr_core::categories::Category;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_generator::house::HouseSpec;
use evr_generator::world::World;
use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
use rayon::prelude::*;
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

/// Progress bar style shared by long commands.
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg:>10} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let profile = Profile::resolve(&a.profile, manifests)?;
    let lists = HouseLists::load(manifests)?;
    let mut json = serde_json::Map::new();
    println!(
        "| split | houses | rooms/house | objects/house | free m²/house | category | objects | houses with it | quota | max instances (≤{}/house) |",
        profile.spawn.max_per_category_per_house
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for split in Split::ALL {
        let ids = lists.for_profile(&profile, split)?;
        let pb = bar(ids.len() as u64, split.name());
        let houses: Vec<(HouseSpec, f32)> = ids
            .par_iter()
            .progress_with(pb)
            .map(|id| {
                let w = World::generate(&profile, id)?;
                let free = w.grid.free_area_m2();
                Ok((w.house, free))
            })
            .collect::<evr_generator::Result<_>>()?;
        let n = houses.len() as f32;
        let rooms: f32 = houses
            .iter()
            .map(|(h, _)| h.rooms.len() as f32)
            .sum::<f32>()
            / n;
        let objs: f32 = houses
            .iter()
            .map(|(h, _)| h.objects.len() as f32)
            .sum::<f32>()
            / n;
        let free: f32 = houses.iter().map(|(_, f)| *f).sum::<f32>() / n;
        let mut cats = serde_json::Map::new();
        for (ci, c) in Category::ALL.iter().enumerate() {
            let total: usize = houses.iter().map(|(h, _)| h.targets(*c).count()).sum();
            let with: usize = houses
                .iter()
                .filter(|(h, _)| h.targets(*c).next().is_some())
                .count();
            let quota = profile.split(split).quota[c];
            let cap = with as u32 * profile.spawn.max_per_category_per_house;
            let head = if ci == 0 {
                format!(
                    "| {} | {} | {rooms:.1} | {objs:.1} | {free:.1} ",
                    split.name(),
                    houses.len()
                )
            } else {
                "| | | | | ".to_string()
            };
            println!(
                "{head}| {c} | {total} | {with} | {quota} | {cap}{} |",
                if cap >= quota { "" } else { " (short!)" }
            );
            cats.insert(c.name().into(), serde_json::json!({"objects": total, "houses": with, "quota": quota, "capacity": cap}));
        }
        json.insert(
            split.name().into(),
            serde_json::json!({"houses": houses.len(), "rooms_per_house": rooms, "objects_per_house": objs, "free_m2_per_house": free, "categories": cats}),
        );
    }
    if a.json {
        println!("{}", serde_json::Value::Object(json));
    }
    Ok(())
}
