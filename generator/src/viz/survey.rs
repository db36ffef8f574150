//! `evr houses`: every house of a profile synthesised, with per-split statistics and whether
//! each category's instance quota can be met (at most `max_per_category_per_house` a house).
use crate::error::Result;
use crate::house::HouseSpec;
use crate::world::World;
use evr_core::categories::Category;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::progress::Progress;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// One category of one split.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategorySurvey {
    /// Target objects of the category in the split's houses.
    pub objects: usize,
    /// Houses with at least one.
    pub houses: usize,
    /// The split's instance quota.
    pub quota: u32,
    /// Instances the houses can give: houses × the per-house cap.
    pub capacity: u32,
}

impl CategorySurvey {
    /// Whether the houses can meet the quota.
    pub fn meets_quota(&self) -> bool {
        self.capacity >= self.quota
    }
}

/// One split.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitSurvey {
    /// Houses.
    pub houses: usize,
    /// Mean rooms per house.
    pub rooms_per_house: f32,
    /// Mean objects per house.
    pub objects_per_house: f32,
    /// Mean free floor per house, m².
    pub free_m2_per_house: f32,
    /// Per category.
    pub categories: BTreeMap<Category, CategorySurvey>,
}

/// Every split of a profile (serialised as `{"train": …, "val": …, "test": …}`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Survey(pub BTreeMap<Split, SplitSurvey>);

/// Synthesises every house of every split (in parallel, one progress phase a split).
pub fn survey(profile: &Profile, lists: &HouseLists, progress: &dyn Progress) -> Result<Survey> {
    let cap = profile.spawn.max_per_category_per_house;
    let mut out = BTreeMap::new();
    for split in Split::ALL {
        let ids = lists.for_profile(profile, split)?;
        progress.start(split.name(), ids.len() as u64);
        // Only the spec and the free area are kept: a thousand navigation grids would not fit
        // in small memory.
        let houses: Vec<(HouseSpec, f32)> = ids
            .par_iter()
            .map(|id| {
                let w = World::generate(profile, id)?;
                progress.inc(1);
                let free = w.grid.free_area_m2();
                Ok((w.house, free))
            })
            .collect::<Result<_>>()?;
        progress.finish();
        let n = houses.len() as f32;
        let mean = |f: &dyn Fn(&(HouseSpec, f32)) -> f32| houses.iter().map(f).sum::<f32>() / n;
        let categories = Category::ALL
            .iter()
            .map(|&c| {
                let objects = houses.iter().map(|(h, _)| h.targets(c).count()).sum();
                let with = houses
                    .iter()
                    .filter(|(h, _)| h.targets(c).next().is_some())
                    .count();
                let s = CategorySurvey {
                    objects,
                    houses: with,
                    quota: profile.split(split).quota.get(&c).copied().unwrap_or(0),
                    capacity: with as u32 * cap,
                };
                (c, s)
            })
            .collect();
        let s = SplitSurvey {
            houses: houses.len(),
            rooms_per_house: mean(&|(h, _)| h.rooms.len() as f32),
            objects_per_house: mean(&|(h, _)| h.objects.len() as f32),
            free_m2_per_house: mean(&|(_, free)| *free),
            categories,
        };
        out.insert(split, s);
    }
    Ok(Survey(out))
}
