//! The episode index of one split: which rows of which row groups hold the episodes a view
//! wants, and the instance facts (label, difficulty) of each. Built from the manifest and a
//! projected read of three small columns per row group, so opening a paper-size split does not
//! touch its frames.
use super::{Paths, View};
use crate::{Error, Result};
use evr_core::camera::CameraConfig;
use evr_core::canvas::Canvas;
use evr_core::categories::Category;
use evr_core::profile::Split;
use evr_core::shards::{
    Difficulty, EpisodeRecord, InstanceRecord, Manifest, PathKind, ShardReader, TableKind,
};
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What the index keeps of an instance.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceInfo {
    /// `split/house/category/NN`.
    pub instance_id: String,
    /// Target category (the class label is `category.index()`).
    pub category: Category,
    /// Easy or hard (visibility at the spawn below `hard_below`).
    pub difficulty: Difficulty,
    /// Visibility at the spawn.
    pub visibility: f32,
}

/// One episode row the view uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeRef {
    /// Index into [`EpisodeIndex::files`].
    pub file: usize,
    /// Row group inside the file.
    pub group: usize,
    /// Row inside the row group.
    pub row: usize,
    /// Index into [`EpisodeIndex::instances`].
    pub instance: usize,
    /// Path kind of the row.
    pub path_kind: PathKind,
    /// k among paths of that kind.
    pub path_index: u32,
}

/// The episodes of one split that a [`View`] reads, in file order.
#[derive(Debug)]
pub struct EpisodeIndex {
    /// The dataset (or rollout) directory.
    pub dir: PathBuf,
    /// Split indexed.
    pub split: Split,
    /// The view the index was built for.
    pub view: View,
    /// Image size and amodal border of the frames.
    pub canvas: Canvas,
    /// The camera the frames were rendered with (the aligned fusion's intrinsics).
    pub camera: CameraConfig,
    /// T: actions per episode (frames are T + 1).
    pub steps: usize,
    /// Episode files of the split, in manifest order.
    pub files: Vec<PathBuf>,
    /// Their readers (footers parsed once, when the index is built; reads of row groups open
    /// their own file handles, so the loader's threads share them).
    pub readers: Vec<ShardReader<EpisodeRecord>>,
    /// Row count of every row group of every file.
    pub group_sizes: Vec<Vec<usize>>,
    /// Instances of the split, in instance-table order.
    pub instances: Vec<InstanceInfo>,
    /// The selected episodes, in file / row order.
    pub episodes: Vec<EpisodeRef>,
}

fn data_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Data {
        path: path.into(),
        message: message.into(),
    }
}

/// The manifest of the dataset in `dir` and the instance rows of `split`, in table order.
pub fn read_instances(dir: &Path, split: Split) -> Result<(Manifest, Vec<InstanceRecord>)> {
    let manifest = Manifest::load_dir(dir)?;
    let rows = manifest.read_instances(dir, split)?;
    Ok((manifest, rows))
}

impl EpisodeIndex {
    /// Indexes `split` of the dataset in `dir` for `view`. Every listed file must exist and
    /// match its manifest entry's row count; an episode whose instance is missing from the
    /// instance table, or a view with no episodes, is an error naming the file.
    pub fn open(dir: &Path, split: Split, view: View) -> Result<EpisodeIndex> {
        let (manifest, records) = read_instances(dir, split)?;
        let profile = &manifest.profile;
        let canvas = Canvas::of(&profile.camera);
        let steps = profile.nav.steps;
        let instances: Vec<InstanceInfo> = records
            .into_iter()
            .map(|r| InstanceInfo {
                instance_id: r.instance_id,
                category: r.category,
                difficulty: r.difficulty,
                visibility: r.visibility,
            })
            .collect();
        let by_id: HashMap<&str, usize> = instances
            .iter()
            .enumerate()
            .map(|(i, x)| (x.instance_id.as_str(), i))
            .collect();

        let entries: Vec<_> = manifest.files_of(TableKind::Episodes, split).collect();
        // Each file's bytes against the manifest first (in parallel): a changed file is an
        // error naming it, not a different batch.
        let files: Vec<PathBuf> = entries
            .par_iter()
            .map(|f| f.verified(dir).map_err(Error::from))
            .collect::<Result<_>>()?;
        // Readers and the keys of every row group, files in parallel (footer + three small
        // columns each).
        let opened: Vec<(ShardReader<EpisodeRecord>, Vec<Vec<_>>)> = files
            .par_iter()
            .zip(entries.par_iter())
            .map(|(path, entry)| {
                let reader = ShardReader::<EpisodeRecord>::open(path)?;
                if reader.info().rows != entry.rows {
                    return Err(data_err(
                        path,
                        format!(
                            "holds {} rows, the manifest says {}",
                            reader.info().rows,
                            entry.rows
                        ),
                    ));
                }
                let keys = (0..reader.group_sizes().len())
                    .map(|g| reader.read_keys(g).map_err(Error::from))
                    .collect::<Result<Vec<_>>>()?;
                Ok((reader, keys))
            })
            .collect::<Result<_>>()?;
        let (readers, keys): (Vec<_>, Vec<_>) = opened.into_iter().unzip();

        let mut group_sizes = Vec::with_capacity(files.len());
        let mut episodes = Vec::new();
        for (file, groups) in keys.iter().enumerate() {
            group_sizes.push(groups.iter().map(Vec::len).collect());
            for (group, rows) in groups.iter().enumerate() {
                for (row, key) in rows.iter().enumerate() {
                    let Some(&instance) = by_id.get(key.instance_id.as_str()) else {
                        return Err(data_err(
                            &files[file],
                            format!(
                                "row group {group} row {row}: instance {} is not in the {} \
                                 instance table",
                                key.instance_id,
                                split.name()
                            ),
                        ));
                    };
                    if view.wants(key.path_kind, key.path_index) {
                        episodes.push(EpisodeRef {
                            file,
                            group,
                            row,
                            instance,
                            path_kind: key.path_kind,
                            path_index: key.path_index,
                        });
                    }
                }
            }
        }
        if episodes.is_empty() {
            return Err(data_err(
                dir,
                format!(
                    "no {} episodes in split {} ({} episode files)",
                    view.paths.kind().name(),
                    split.name(),
                    files.len()
                ),
            ));
        }
        Ok(EpisodeIndex {
            dir: dir.into(),
            split,
            view,
            canvas,
            camera: profile.camera,
            steps,
            files,
            readers,
            group_sizes,
            instances,
            episodes,
        })
    }

    /// Frames per sample the view yields: 1 for passive, else T + 1.
    pub fn frames_per_sample(&self) -> usize {
        match (self.view.paths, self.view.replicate_first) {
            (Paths::Passive, false) => 1,
            _ => self.steps + 1,
        }
    }

    /// Keeps only the episodes of the first `n` instances (in table order): small, fixed
    /// subsets for tests and benchmarks.
    pub fn truncate_instances(&mut self, n: usize) {
        self.episodes.retain(|e| e.instance < n);
    }
}
