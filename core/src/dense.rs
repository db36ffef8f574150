//! The data of stage 0 (the backbone's pretraining on dense labels, the stand-in for
//! ImageNet): how many views of each training house the generator renders and which training
//! houses stage 0 holds out to validate on. `manifests/views/<profile>.json` holds one
//! [`ViewsConfig`] per profile; a views dataset's `dataset.json` records it with the houses it
//! used ([`ViewsInfo`]). Only houses of the benchmark's train split ever appear: stage 0 must
//! not have seen a val or test house before the benchmark's models are tested on them.
use crate::error::{Error, Result};
use crate::profile::{HouseLists, Profile, Split};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the views of stage 0 are drawn (`manifests/views/<profile>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewsConfig {
    /// What the config is for.
    pub description: String,
    /// Views rendered in each training house.
    pub views_per_house: usize,
    /// The last this many training houses are stage 0's validation houses.
    pub holdout_houses: usize,
    /// Floor distance [min, max] from the looked-at object, metres.
    pub distance_m: [f32; 2],
    /// The camera faces the object up to this many degrees off either side.
    pub yaw_jitter_deg: f32,
    /// Share of views looking at a target-category object (the rest at clutter).
    pub target_share: f32,
}

impl ViewsConfig {
    /// The file of a profile's config below `manifests/`.
    pub fn path(manifests: &Path, profile: &str) -> PathBuf {
        manifests.join("views").join(format!("{profile}.json"))
    }

    /// Loads and validates `path`; errors name the file and the field.
    pub fn load(path: &Path) -> Result<ViewsConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let c: ViewsConfig = serde_json::from_str(&text).map_err(|e| Error::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        c.validate().map_err(|(field, message)| Error::Json {
            path: path.to_path_buf(),
            message: format!("{field}: {message}"),
        })?;
        Ok(c)
    }

    /// The range of every field.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        if !(1..=100_000).contains(&self.views_per_house) {
            return Err(("views_per_house", "must be within 1..=100000".into()));
        }
        let [lo, hi] = self.distance_m;
        if !(lo >= 0.3 && lo <= hi && hi <= 30.0) {
            return Err((
                "distance_m",
                "must be [min, max] with 0.3 <= min <= max <= 30".into(),
            ));
        }
        if !(0.0..=90.0).contains(&self.yaw_jitter_deg) {
            return Err(("yaw_jitter_deg", "must be within [0, 90]".into()));
        }
        if !(0.0..=1.0).contains(&self.target_share) {
            return Err(("target_share", "must be within [0, 1]".into()));
        }
        Ok(())
    }

    /// The houses of stage 0 for `profile`: its training houses, the first to fit on and the
    /// last `holdout_houses` to validate on (at least one of each).
    pub fn houses(&self, profile: &Profile, lists: &HouseLists) -> Result<ViewsInfo> {
        let train = lists.for_profile(profile, Split::Train)?;
        if self.holdout_houses == 0 || self.holdout_houses >= train.len() {
            return Err(Error::Profile {
                profile: profile.name.clone(),
                field: "views.holdout_houses".into(),
                message: format!(
                    "{} of {} training houses: stage 0 needs at least one house to fit on and \
                     one to validate on",
                    self.holdout_houses,
                    train.len()
                ),
            });
        }
        let cut = train.len() - self.holdout_houses;
        Ok(ViewsInfo {
            config: self.clone(),
            fit_houses: train[..cut].to_vec(),
            holdout_houses: train[cut..].to_vec(),
        })
    }
}

/// What a views dataset holds (its `dataset.json`'s `views`): the config and its houses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewsInfo {
    /// The config the views were drawn with.
    pub config: ViewsConfig,
    /// Training houses stage 0 fits on.
    pub fit_houses: Vec<String>,
    /// Training houses stage 0 validates on.
    pub holdout_houses: Vec<String>,
}

impl ViewsInfo {
    /// Every house, fit houses first.
    pub fn all_houses(&self) -> impl Iterator<Item = &String> {
        self.fit_houses.iter().chain(&self.holdout_houses)
    }

    /// Whether `house` is one of stage 0's validation houses.
    pub fn is_holdout(&self, house: &str) -> bool {
        self.holdout_houses.iter().any(|h| h == house)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifests() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("manifests")
    }

    #[test]
    fn shipped_configs_load_and_use_training_houses_only() {
        let lists = HouseLists::load(&manifests()).unwrap();
        let dir = manifests().join("views");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            let cfg = ViewsConfig::load(&path).unwrap();
            let p = Profile::resolve(&name, &manifests()).unwrap();
            let info = cfg.houses(&p, &lists).unwrap();
            let train = &lists.splits[&Split::Train];
            for h in info.all_houses() {
                assert!(train.contains(h), "{name}: {h} is not a training house");
            }
            assert_eq!(info.holdout_houses.len(), cfg.holdout_houses);
            assert_eq!(info.all_houses().count(), p.split(Split::Train).houses);
            n += 1;
        }
        assert!(n >= 2, "the fixture's and ci's configs at least");
    }

    #[test]
    fn bad_fields_are_named() {
        let dir = std::env::temp_dir().join(format!("evr-views-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.json");
        let cfg = ViewsConfig::load(&ViewsConfig::path(&manifests(), "fixture")).unwrap();
        let mut bad = serde_json::to_value(&cfg).unwrap();
        bad["distance_m"] = serde_json::json!([5.0, 1.0]);
        std::fs::write(&path, bad.to_string()).unwrap();
        let e = ViewsConfig::load(&path).unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains("distance_m"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
