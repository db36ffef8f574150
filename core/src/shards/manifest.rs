//! `dataset.json`: what a dataset directory holds (profile, seed, schema and generator
//! versions, every shard file with rows, bytes and sha256) and the check that the files on
//! disk are exactly those.
use super::read::{read_file, read_file_info};
pub use super::schema::TableKind;
use super::schema::{InstanceRecord, SCHEMA_VERSION};
use crate::error::{Error, Result, write_atomic};
use crate::profile::{Profile, Split};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// File name of the manifest inside a dataset directory.
pub const MANIFEST_FILE: &str = "dataset.json";

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// One shard file of a dataset.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// File name relative to the dataset directory.
    pub name: String,
    /// Table.
    pub table: TableKind,
    /// Split of every row in the file.
    pub split: Split,
    /// Row count.
    pub rows: u64,
    /// Size in bytes.
    pub bytes: u64,
    /// sha256 of the file, lower-case hex.
    pub sha256: String,
}

impl FileEntry {
    /// The file's path under `dir` once its bytes hash to this entry's sha256: what every
    /// reader of a dataset calls before trusting a file, so that a flipped byte is an error
    /// naming the file, never a different number.
    pub fn verified(&self, dir: &Path) -> Result<PathBuf> {
        let path = dir.join(&self.name);
        if self.name.contains('/') || self.name.contains('\\') || self.name.contains("..") {
            return Err(Error::shard(&path, None, "file name must be a plain name"));
        }
        let sha = sha256_file(&path)?;
        if sha != self.sha256 {
            return Err(Error::shard(
                &path,
                None,
                format!(
                    "sha256 {} is not dataset.json's {}: the file changed after it was written (`evr verify` checks every file; regenerate or restore it)",
                    &sha[..12],
                    &self.sha256[..self.sha256.len().min(12)]
                ),
            ));
        }
        Ok(path)
    }
}

/// The dataset manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Shard schema version ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Version of the generator that wrote the data.
    pub generator_version: String,
    /// The dataset seed.
    pub seed: u64,
    /// The full profile the data was generated with.
    pub profile: Profile,
    /// Every shard file, sorted by name.
    pub files: Vec<FileEntry>,
    /// Set on a rollout directory (`evr rollout`): the policy whose active paths it holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout: Option<RolloutInfo>,
    /// Set on a views directory (`evr views`, stage 0's data): its config and houses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub views: Option<crate::dense::ViewsInfo>,
}

/// Where a rollout directory's active paths come from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RolloutInfo {
    /// The policy checkpoint, as given on the command line.
    pub policy: String,
    /// sha256 of the policy checkpoint file, lower-case hex.
    pub policy_sha256: String,
    /// sha256 of the source dataset's `dataset.json`.
    pub source_manifest_sha256: String,
    /// How actions were chosen (`greedy`: the most probable action at every step).
    pub actions: String,
}

impl Manifest {
    /// An empty manifest for `profile` (seed from the profile, current versions).
    pub fn new(profile: &Profile) -> Manifest {
        Manifest {
            schema_version: SCHEMA_VERSION,
            generator_version: crate::GENERATOR_VERSION.to_string(),
            seed: profile.seed,
            profile: profile.clone(),
            files: Vec::new(),
            rollout: None,
            views: None,
        }
    }

    /// Adds files (keeps the list sorted by name; a name added twice is replaced).
    pub fn add_files(&mut self, files: impl IntoIterator<Item = FileEntry>) {
        for f in files {
            self.files.retain(|g| g.name != f.name);
            self.files.push(f);
        }
        self.files.sort_by(|a, b| a.name.cmp(&b.name));
    }

    /// Files of one table and split, in name order.
    pub fn files_of(&self, table: TableKind, split: Split) -> impl Iterator<Item = &FileEntry> {
        self.files
            .iter()
            .filter(move |f| f.table == table && f.split == split)
    }

    /// The instance rows of `split` of the dataset in `dir` (this manifest's), in table order:
    /// the one reader of the instance tables.
    pub fn read_instances(&self, dir: &Path, split: Split) -> Result<Vec<InstanceRecord>> {
        let mut rows = Vec::new();
        for f in self.files_of(TableKind::Instances, split) {
            rows.extend(read_file::<InstanceRecord>(&f.verified(dir)?)?);
        }
        Ok(rows)
    }

    /// The instance rows of every split (train, val, test), in table order.
    pub fn read_all_instances(&self, dir: &Path) -> Result<Vec<InstanceRecord>> {
        let mut rows = Vec::new();
        for split in Split::ALL {
            rows.extend(self.read_instances(dir, split)?);
        }
        Ok(rows)
    }

    /// Parses a manifest from JSON text; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &Path) -> Result<Manifest> {
        let m: Manifest = serde_json::from_str(text).map_err(|e| Error::Json {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        m.profile.validate()?;
        if m.schema_version != SCHEMA_VERSION {
            return Err(Error::shard(
                origin,
                None,
                format!(
                    "schema version {} (this build reads {SCHEMA_VERSION})",
                    m.schema_version
                ),
            ));
        }
        Ok(m)
    }

    /// Loads `path` (a `dataset.json`).
    pub fn load(path: &Path) -> Result<Manifest> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Manifest::from_json(&text, path)
    }

    /// Loads `<dir>/dataset.json`.
    pub fn load_dir(dir: &Path) -> Result<Manifest> {
        Manifest::load(&dir.join(MANIFEST_FILE))
    }

    /// Pretty JSON text of the manifest.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::invalid("manifest", e.to_string()))
    }

    /// Saves atomically to `path`.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut text = self.to_json()?;
        text.push('\n');
        write_atomic(path, text.as_bytes())
    }

    /// Saves atomically to `<dir>/dataset.json`.
    pub fn save_dir(&self, dir: &Path) -> Result<()> {
        self.save(&dir.join(MANIFEST_FILE))
    }

    /// Merges the manifests of the parts of a dataset generated on several machines; they
    /// must agree on everything but their files, and no file name may repeat.
    pub fn merge(parts: &[Manifest]) -> Result<Manifest> {
        let Some(first) = parts.first() else {
            return Err(Error::invalid("manifest merge", "no manifests"));
        };
        let mut out = Manifest {
            files: Vec::new(),
            ..first.clone()
        };
        for (i, p) in parts.iter().enumerate() {
            if p.schema_version != first.schema_version
                || p.generator_version != first.generator_version
                || p.seed != first.seed
                || p.profile != first.profile
                || p.rollout != first.rollout
            {
                return Err(Error::invalid(
                    "manifest merge",
                    format!("part {i} differs in profile, seed or versions"),
                ));
            }
            for f in &p.files {
                if out.files.iter().any(|g| g.name == f.name) {
                    return Err(Error::invalid(
                        "manifest merge",
                        format!("file {} appears twice", f.name),
                    ));
                }
                out.files.push(f.clone());
            }
        }
        out.files.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(out)
    }

    /// Checks every listed file in `dir`: present, of the listed size and sha256, with this
    /// schema version, table and row count in its metadata. Files are checked in parallel;
    /// the error names the first failing file in manifest order.
    pub fn verify_files(&self, dir: &Path) -> Result<()> {
        use rayon::prelude::*;
        let checked: Vec<Result<()>> = self
            .files
            .par_iter()
            .map(|f| Self::verify_file(dir, f))
            .collect();
        checked.into_iter().collect()
    }

    /// One file of [`Manifest::verify_files`].
    fn verify_file(dir: &Path, f: &FileEntry) -> Result<()> {
        let path = dir.join(&f.name);
        if f.name.contains('/') || f.name.contains("..") {
            return Err(Error::shard(&path, None, "file name must be a plain name"));
        }
        let meta = std::fs::metadata(&path).map_err(|e| Error::io(&path, e))?;
        if meta.len() != f.bytes {
            return Err(Error::shard(
                &path,
                None,
                format!("size {} bytes, manifest says {}", meta.len(), f.bytes),
            ));
        }
        let sum = sha256_file(&path)?;
        if sum != f.sha256 {
            return Err(Error::shard(
                &path,
                None,
                format!("sha256 {sum}, manifest says {}", f.sha256),
            ));
        }
        let info = read_file_info(&path)?;
        if info.table != f.table.name() {
            return Err(Error::shard(
                &path,
                None,
                format!(
                    "holds table {}, manifest says {}",
                    info.table,
                    f.table.name()
                ),
            ));
        }
        if info.rows != f.rows {
            return Err(Error::shard(
                &path,
                None,
                format!("{} rows, manifest says {}", info.rows, f.rows),
            ));
        }
        Ok(())
    }
}

/// Loads `<dir>/dataset.json` and checks its files ([`Manifest::verify_files`]).
pub fn verify_files(dir: &Path) -> Result<Manifest> {
    let m = Manifest::load_dir(dir)?;
    m.verify_files(dir)?;
    Ok(m)
}

/// sha256 of a file, lower-case hex (streamed).
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

#[cfg(test)]
mod robustness {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// Malformed manifests and profiles are errors, never panics.
        #[test]
        fn malformed_json_is_an_error(text in ".{0,400}") {
            let _ = Manifest::from_json(&text, Path::new("dataset.json"));
            let _ = crate::profile::Profile::from_json(&text, Path::new("p.json"));
        }

        /// Valid JSON with wrong shapes and values is an error too.
        #[test]
        fn mutated_profiles_are_errors_not_panics(key in 0usize..40, val in prop_oneof![
            Just(serde_json::json!(-1)), Just(serde_json::json!(0)), Just(serde_json::json!(1e30)),
            Just(serde_json::json!("x")), Just(serde_json::json!(null)), Just(serde_json::json!([]))]) {
            let text = include_str!("../../../manifests/profiles/fixture.json");
            let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
            // Replace the key-th leaf (by JSON pointer) with the odd value.
            fn leaves(v: &serde_json::Value, at: String, out: &mut Vec<String>) {
                match v {
                    serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| leaves(x, format!("{at}/{k}"), out)),
                    _ => out.push(at),
                }
            }
            let mut ls = Vec::new();
            leaves(&v, String::new(), &mut ls);
            if let Some(slot) = v.pointer_mut(&ls[key % ls.len()]) {
                *slot = val;
            }
            let _ = crate::profile::Profile::from_json(&v.to_string(), Path::new("p.json"));
        }
    }
}
