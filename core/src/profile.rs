//! Profiles: every number a dataset (and later the models) depends on, loaded from
//! `manifests/profiles/<name>.json` and validated, plus the house lists of `manifests/houses/`.
use crate::actions::ActionConfig;
use crate::camera::CameraConfig;
use crate::categories::Category;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A dataset split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    /// All splits in order.
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<Split> {
        Self::ALL.iter().copied().find(|x| x.name() == s)
    }
}

/// Per-split settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitConfig {
    /// Number of houses (the first ones of the split's house list).
    pub houses: usize,
    /// Instances per target category; all 8 categories must be present.
    pub quota: BTreeMap<Category, u32>,
    /// Random paths stored per instance.
    pub random_paths: u32,
}

impl SplitConfig {
    /// Total instances of the split.
    pub fn total(&self) -> u32 {
        self.quota.values().sum()
    }
    /// The split cut to its first `houses` houses (at least one, at most all) with every quota
    /// scaled in proportion and rounded, so that a few houses keep the full split's mix.
    pub fn first_houses(&self, houses: usize) -> SplitConfig {
        let all = self.houses.max(1);
        let n = houses.clamp(1, all);
        let mut cut = self.clone();
        cut.houses = n;
        for q in cut.quota.values_mut() {
            *q = ((*q as f64) * n as f64 / all as f64).round() as u32;
        }
        cut
    }
}

/// Navigation grid settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavConfig {
    /// Occupancy cell size in metres (≤ 0.05).
    pub cell_m: f32,
    /// Goal set: poses within this distance of the target's floor footprint (1.0 m).
    pub goal_radius_m: f32,
    /// Episode length T (10 steps → frames I_0 … I_T).
    pub steps: usize,
}

/// Spawn sampling settings (spec §4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnConfig {
    /// Minimum floor distance agent → target centre, metres (3).
    pub min_dist_m: f32,
    /// Maximum floor distance, metres (6).
    pub max_dist_m: f32,
    /// Minimum visibility = visible px / amodal px (0.2).
    pub min_visibility: f32,
    /// Below this visibility an instance is "hard" (0.5).
    pub hard_below: f32,
    /// At most this many instances per category per house (6).
    pub max_per_category_per_house: u32,
}

/// How RGB frames are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageFormat {
    Jpeg,
    Png,
}

/// Shard layout settings (spec §6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardConfig {
    /// RGB codec.
    pub image_format: ImageFormat,
    /// JPEG quality (1..=100).
    pub jpeg_quality: u8,
    /// Episodes per Parquet row group (≈100 frames / (T+1)).
    pub episodes_per_row_group: usize,
    /// Target maximum file size in MB before a new shard file is started.
    pub max_file_mb: u64,
    /// Houses per episode file (the unit of resuming and of `--shard`); estimated from
    /// `max_file_mb` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub houses_per_file: Option<usize>,
}

/// A validated profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Profile name (file stem).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Master seed: houses, spawns and paths all derive from it.
    pub seed: u64,
    /// Camera and image sizes.
    pub camera: CameraConfig,
    /// Action sizes and agent radius.
    pub actions: ActionConfig,
    /// Navigation and episode settings.
    pub nav: NavConfig,
    /// Spawn sampling.
    pub spawn: SpawnConfig,
    /// Shard layout.
    pub shards: ShardConfig,
    /// Per split settings.
    pub splits: BTreeMap<Split, SplitConfig>,
    /// Model/training settings; owned and validated by the trainer crate.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub training: serde_json::Value,
}

impl Profile {
    /// Parses and validates a profile from JSON text; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &Path) -> Result<Profile> {
        let p: Profile = serde_json::from_str(text).map_err(|e| Error::Json {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        p.validate()?;
        Ok(p)
    }

    /// Loads and validates a profile file.
    pub fn load(path: &Path) -> Result<Profile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Profile::from_json(&text, path)
    }

    /// Resolves `name_or_path`: a path to a `.json` file, or a profile name under
    /// `<manifests>/profiles/`.
    pub fn resolve(name_or_path: &str, manifests: &Path) -> Result<Profile> {
        let p = Path::new(name_or_path);
        if name_or_path.ends_with(".json") || name_or_path.contains('/') {
            return Profile::load(p);
        }
        let path = manifests
            .join("profiles")
            .join(format!("{name_or_path}.json"));
        if !path.exists() {
            let known = list_profiles(manifests).unwrap_or_default().join(", ");
            return Err(Error::invalid(
                "profile",
                format!(
                    "no profile `{name_or_path}` in {} (known: {known})",
                    path.display()
                ),
            ));
        }
        Profile::load(&path)
    }

    /// The split's settings (all three splits exist after validation).
    pub fn split(&self, s: Split) -> &SplitConfig {
        &self.splits[&s]
    }

    fn err(&self, field: &str, message: impl Into<String>) -> Error {
        Error::Profile {
            profile: self.name.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// Checks every field for impossible values.
    pub fn validate(&self) -> Result<()> {
        let c = &self.camera;
        if c.width < 16 || c.height < 16 || c.width > 8192 || c.height > 8192 {
            return Err(self.err("camera.width/height", "must be within 16..=8192 pixels"));
        }
        if c.border > c.width {
            return Err(self.err("camera.border", "must not exceed the image width"));
        }
        if !(c.hfov_deg > 1.0 && c.hfov_deg < 170.0) {
            return Err(self.err("camera.hfov_deg", "must be within (1, 170) degrees"));
        }
        if !(c.height_m > 0.1 && c.height_m < 2.4) {
            return Err(self.err(
                "camera.height_m",
                "must be within (0.1, 2.4) m (below the ceiling)",
            ));
        }
        let a = &self.actions;
        if !(a.move_m > 0.0 && a.move_m <= 1.0) {
            return Err(self.err("actions.move_m", "must be within (0, 1] m"));
        }
        if !(a.turn_deg > 0.0 && a.turn_deg <= 90.0) || (360.0 / a.turn_deg).fract() != 0.0 {
            return Err(self.err("actions.turn_deg", "must divide 360 and be within (0, 90]"));
        }
        if !(a.agent_radius_m > 0.0 && a.agent_radius_m < 0.5) {
            return Err(self.err("actions.agent_radius_m", "must be within (0, 0.5) m"));
        }
        let n = &self.nav;
        if !(n.cell_m >= 0.01 && n.cell_m <= 0.05) {
            return Err(self.err("nav.cell_m", "must be within [0.01, 0.05] m"));
        }
        if !(n.goal_radius_m > 0.0 && n.goal_radius_m < 5.0) {
            return Err(self.err("nav.goal_radius_m", "must be within (0, 5) m"));
        }
        if n.steps == 0 || n.steps > 100 {
            return Err(self.err("nav.steps", "must be within 1..=100"));
        }
        let s = &self.spawn;
        if !(s.min_dist_m >= 0.0 && s.min_dist_m < s.max_dist_m && s.max_dist_m < 20.0) {
            return Err(self.err("spawn.min_dist_m/max_dist_m", "need 0 <= min < max < 20"));
        }
        if !(s.min_visibility > 0.0 && s.min_visibility <= 1.0) {
            return Err(self.err("spawn.min_visibility", "must be within (0, 1]"));
        }
        if !(s.hard_below >= s.min_visibility && s.hard_below <= 1.0) {
            return Err(self.err("spawn.hard_below", "must be within [min_visibility, 1]"));
        }
        if s.max_per_category_per_house == 0 {
            return Err(self.err("spawn.max_per_category_per_house", "must be at least 1"));
        }
        let sh = &self.shards;
        if sh.jpeg_quality == 0 || sh.jpeg_quality > 100 {
            return Err(self.err("shards.jpeg_quality", "must be within 1..=100"));
        }
        if sh.episodes_per_row_group == 0 {
            return Err(self.err("shards.episodes_per_row_group", "must be at least 1"));
        }
        if sh.houses_per_file == Some(0) {
            return Err(self.err("shards.houses_per_file", "must be at least 1"));
        }
        if sh.max_file_mb == 0 {
            return Err(self.err("shards.max_file_mb", "must be at least 1"));
        }
        for split in Split::ALL {
            let Some(sc) = self.splits.get(&split) else {
                return Err(self.err(&format!("splits.{}", split.name()), "missing"));
            };
            let field = |f: &str| format!("splits.{}.{f}", split.name());
            if sc.houses == 0 {
                return Err(self.err(&field("houses"), "must be at least 1"));
            }
            for cat in Category::ALL {
                let Some(q) = sc.quota.get(&cat) else {
                    return Err(self.err(&field(&format!("quota.{cat}")), "missing"));
                };
                let cap = sc.houses as u64 * s.max_per_category_per_house as u64;
                if *q as u64 > cap {
                    return Err(self.err(
                        &field(&format!("quota.{cat}")),
                        format!("{q} exceeds houses × max_per_category_per_house = {cap}"),
                    ));
                }
            }
            if sc.random_paths > 20 {
                return Err(self.err(&field("random_paths"), "must be within 0..=20"));
            }
        }
        Ok(())
    }

    /// Serialises the profile as canonical pretty JSON (used in dataset manifests).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Names of the profiles in `<manifests>/profiles/`.
pub fn list_profiles(manifests: &Path) -> Result<Vec<String>> {
    let dir = manifests.join("profiles");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .map_err(|e| Error::io(&dir, e))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let p = e.path();
            if p.extension()? != "json" {
                return None;
            }
            Some(p.file_stem()?.to_string_lossy().into_owned())
        })
        .collect();
    names.sort();
    Ok(names)
}

/// The house lists of `manifests/houses/{train,val,test}.txt`: the paper's 400/50/100 ids.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HouseLists {
    /// House ids per split, in list order.
    pub splits: BTreeMap<Split, Vec<String>>,
}

/// House ids are `house-NNNN`; the number is the house index fed to the generator.
pub fn house_index(id: &str) -> Option<u64> {
    let n = id.strip_prefix("house-")?;
    (n.len() == 4 && n.bytes().all(|b| b.is_ascii_digit())).then(|| n.parse().ok())?
}

/// The id of house `index`.
pub fn house_id(index: u64) -> String {
    format!("house-{index:04}")
}

impl HouseLists {
    /// Loads and checks the three lists (one id per line, `#` comments, no duplicates).
    pub fn load(manifests: &Path) -> Result<HouseLists> {
        let mut splits = BTreeMap::new();
        let mut seen = BTreeMap::new();
        for split in Split::ALL {
            let path = manifests
                .join("houses")
                .join(format!("{}.txt", split.name()));
            let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
            let mut ids = Vec::new();
            for (i, line) in text.lines().enumerate() {
                let line = line.trim();
                if line.is_empty() || line.starts_with('#') {
                    continue;
                }
                let bad = |message: String| Error::Manifest {
                    path: path.clone(),
                    line: i + 1,
                    message,
                };
                if house_index(line).is_none() {
                    return Err(bad(format!("`{line}` is not a house id like house-0042")));
                }
                if let Some(prev) = seen.insert(line.to_string(), split) {
                    return Err(bad(format!("{line} already listed in {}", prev.name())));
                }
                ids.push(line.to_string());
            }
            splits.insert(split, ids);
        }
        Ok(HouseLists { splits })
    }

    /// The houses a profile uses for `split`: the first `houses` ids of the list.
    pub fn for_profile(&self, profile: &Profile, split: Split) -> Result<Vec<String>> {
        let want = profile.split(split).houses;
        let list = &self.splits[&split];
        if list.len() < want {
            return Err(Error::Profile {
                profile: profile.name.clone(),
                field: format!("splits.{}.houses", split.name()),
                message: format!("{want} houses asked but the list has {}", list.len()),
            });
        }
        Ok(list[..want].to_vec())
    }
}

/// Finds the `manifests/` folder: `$EVR_MANIFESTS`, else `./manifests`, else the one of the
/// source tree this binary was built from.
pub fn default_manifests_dir() -> PathBuf {
    if let Some(p) = std::env::var_os("EVR_MANIFESTS") {
        return PathBuf::from(p);
    }
    let local = PathBuf::from("manifests");
    if local.join("profiles").is_dir() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("manifests")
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
    fn shipped_profiles_load() {
        for name in list_profiles(&manifests()).unwrap() {
            let p = Profile::resolve(&name, &manifests()).unwrap();
            assert_eq!(p.name, name);
        }
        // The smoke profile shoots the paper's frames; only the splits are smaller.
        let paper = Profile::resolve("paper", &manifests()).unwrap();
        let smoke = Profile::resolve("paper-smoke", &manifests()).unwrap();
        assert_eq!(
            (
                &smoke.camera,
                &smoke.actions,
                &smoke.nav,
                &smoke.spawn,
                smoke.seed
            ),
            (
                &paper.camera,
                &paper.actions,
                &paper.nav,
                &paper.spawn,
                paper.seed
            )
        );
    }

    #[test]
    fn first_houses_scales_the_quotas_in_proportion() {
        let p = Profile::resolve("paper", &manifests()).unwrap();
        let train = p.split(Split::Train);
        let cut = train.first_houses(train.houses / 10);
        assert_eq!(cut.houses, train.houses / 10);
        let want = (train.total() as f64 / 10.0).round() as i64;
        assert!((cut.total() as i64 - want).abs() <= cut.quota.len() as i64);
        assert_eq!(train.first_houses(0).houses, 1);
        assert_eq!(train.first_houses(usize::MAX), *train);
    }

    #[test]
    fn paper_profile_matches_the_appendix_table() {
        let p = Profile::resolve("paper", &manifests()).unwrap();
        assert_eq!(p.split(Split::Train).total(), 8940);
        assert_eq!(p.split(Split::Val).total(), 1113);
        assert_eq!(p.split(Split::Test).total(), 2170);
        assert_eq!(p.split(Split::Train).quota[&Category::Bed], 1687);
        assert_eq!(p.split(Split::Test).quota[&Category::Washer], 104);
        assert_eq!(p.split(Split::Test).random_paths, 5);
        assert_eq!(
            (p.camera.width, p.camera.height, p.camera.border),
            (800, 640, 80)
        );
    }

    #[test]
    fn ci_profile_is_a_tenth_of_the_paper_with_three_tenths_of_its_test_split() {
        let paper = Profile::resolve("paper", &manifests()).unwrap();
        let ci = Profile::resolve("ci", &manifests()).unwrap();
        for s in Split::ALL {
            let tenths = if s == Split::Test { 3 } else { 1 };
            assert_eq!(ci.split(s).houses * 10, paper.split(s).houses * tenths);
            for c in Category::ALL {
                let want = (paper.split(s).quota[&c] as f64 * tenths as f64 / 10.0).round() as u32;
                assert_eq!(ci.split(s).quota[&c], want, "{} {c}", s.name());
            }
        }
    }

    #[test]
    fn house_lists_are_the_papers_split() {
        let l = HouseLists::load(&manifests()).unwrap();
        assert_eq!(l.splits[&Split::Train].len(), 400);
        assert_eq!(l.splits[&Split::Val].len(), 50);
        assert_eq!(l.splits[&Split::Test].len(), 100);
        assert_eq!(house_index("house-0042"), Some(42));
        assert_eq!(house_index("house-42"), None);
        assert_eq!(house_index("hose-0042"), None);
    }

    #[test]
    fn bad_profiles_name_the_field() {
        let text = std::fs::read_to_string(manifests().join("profiles/ci.json")).unwrap();
        let origin = Path::new("x.json");
        // Unknown key.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["camera"]["fov"] = 3.into();
        let e = Profile::from_json(&v.to_string(), origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `fov`"), "{e}");
        // Impossible number.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["spawn"]["min_visibility"] = 1.5.into();
        let e = Profile::from_json(&v.to_string(), origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("spawn.min_visibility"), "{e}");
        // Quota beyond capacity.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["splits"]["val"]["quota"]["bed"] = 1000.into();
        let e = Profile::from_json(&v.to_string(), origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("splits.val.quota.bed"), "{e}");
        // Missing category.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["splits"]["test"]["quota"]
            .as_object_mut()
            .unwrap()
            .remove("sofa");
        let e = Profile::from_json(&v.to_string(), origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("splits.test.quota.sofa"), "{e}");
        // Not JSON at all.
        assert!(
            Profile::from_json("{", origin)
                .unwrap_err()
                .to_string()
                .starts_with("x.json")
        );
    }
}
