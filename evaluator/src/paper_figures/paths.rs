//! The trajectories the path figures read: actions and floor distances per episode, by path kind.
use crate::error::Result;
use arrow_array::{Array, Float32Array, ListArray, RecordBatch, StringArray, UInt8Array};
use evr_core::profile::Split;
use evr_core::shards::{EpisodeRecord, Manifest, PathKind, ShardReader, TableKind};
use std::path::{Path, PathBuf};

/// The actions and floor distances of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// T action indices ([`Action::ALL`] order).
    pub actions: Vec<u8>,
    /// T + 1 floor distances to the target's centre, metres.
    pub distance_m: Vec<f32>,
}

/// The episodes the path figures show, by path kind (shortest, random, active).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathSet {
    /// The split they come from.
    pub split: Option<Split>,
    /// Episodes per kind; a kind absent or empty is not shown.
    pub kinds: Vec<(PathKind, Vec<Trajectory>)>,
    /// The rollout directory the active paths were read from, if `rows.json` names one.
    pub rollout: Option<PathBuf>,
}

impl PathSet {
    /// The episodes of kind `k` (empty if none).
    pub fn of(&self, k: PathKind) -> &[Trajectory] {
        self.kinds
            .iter()
            .find(|(x, _)| *x == k)
            .map(|(_, t)| t.as_slice())
            .unwrap_or(&[])
    }
}

/// The episode columns read for the path figures (never the frames or masks).
const PATH_COLUMNS: [&str; 3] = ["path_kind", "actions", "distance_m"];

/// The episodes of `split` in the dataset (or rollout) at `dir` whose kind is one of `kinds`,
/// by kind in `kinds` order, reading only the three columns they need.
pub fn load_trajectories(
    dir: &Path,
    manifest: &Manifest,
    split: Split,
    kinds: &[PathKind],
) -> Result<Vec<(PathKind, Vec<Trajectory>)>> {
    let mut out: Vec<(PathKind, Vec<Trajectory>)> =
        kinds.iter().map(|&k| (k, Vec::new())).collect();
    for f in manifest.files_of(TableKind::Episodes, split) {
        let path = f.verified(dir)?;
        let reader = ShardReader::<EpisodeRecord>::open(&path)?;
        for g in 0..reader.info().row_groups {
            for batch in reader.read_group_columns(g, &PATH_COLUMNS)? {
                let rows = trajectories(&batch).map_err(|m| {
                    evr_core::Error::shard(&path, None, format!("row group {g}: {m}"))
                })?;
                for (k, t) in rows {
                    if let Some((_, ts)) = out.iter_mut().find(|(x, _)| *x == k) {
                        ts.push(t);
                    }
                }
            }
        }
    }
    Ok(out)
}

/// The (kind, trajectory) of every row of a batch of [`PATH_COLUMNS`].
fn trajectories(b: &RecordBatch) -> std::result::Result<Vec<(PathKind, Trajectory)>, String> {
    fn col<'a, A: 'static>(b: &'a RecordBatch, name: &str) -> std::result::Result<&'a A, String> {
        b.column_by_name(name)
            .and_then(|c| c.as_any().downcast_ref::<A>())
            .ok_or_else(|| format!("column {name}: missing or of another type"))
    }
    fn items<A: Array + Clone + 'static>(l: &ListArray, i: usize) -> Option<A> {
        l.value(i).as_any().downcast_ref::<A>().cloned()
    }
    let kinds = col::<StringArray>(b, "path_kind")?;
    let actions = col::<ListArray>(b, "actions")?;
    let dist = col::<ListArray>(b, "distance_m")?;
    (0..b.num_rows())
        .map(|i| {
            let kind = PathKind::from_name(kinds.value(i))
                .ok_or_else(|| format!("unknown path_kind {:?}", kinds.value(i)))?;
            let a = items::<UInt8Array>(actions, i).ok_or("actions are not uint8")?;
            let d = items::<Float32Array>(dist, i).ok_or("distance_m is not float32")?;
            let t = Trajectory {
                actions: a.values().to_vec(),
                distance_m: d.values().to_vec(),
            };
            Ok((kind, t))
        })
        .collect()
}
