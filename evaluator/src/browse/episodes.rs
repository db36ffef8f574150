//! The episodes of the selected instances: found by their keys (three projected columns),
//! decoded one row group at a time and only for the rows wanted, their frames and masks written
//! straight into the site. What the pages need of them (boxes, poses, actions, file names) is
//! kept; the pixels are not, so memory stays one row group per thread.
use super::images::{self, AMODAL, VISIBLE};
use super::site::{Kind, Site};
use crate::error::{Error, Result};
use evr_core::bbox::PixelBox;
use evr_core::pose::Pose;
use evr_core::profile::Split;
use evr_core::shards::{EpisodeRecord, Manifest, PathKind, Rle, ShardReader, TableKind};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One frame of a path as the page shows it (file names relative to the site root).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct FrameView {
    /// The encoded frame, written as stored.
    pub image: String,
    /// Visible-mask overlay (image-sized); None when the target is not visible.
    pub visible_mask: Option<String>,
    /// Amodal-mask overlay (canvas-sized); None when empty.
    pub amodal_mask: Option<String>,
    /// Visible box, image coordinates.
    pub visible_box: PixelBox,
    /// Amodal box, image coordinates.
    pub amodal_box: PixelBox,
    /// Visibility of the target.
    pub visibility: f32,
    /// Floor distance to the target centre.
    pub distance_m: f32,
}

/// One path of an instance.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct EpisodeView {
    /// Path kind.
    pub kind: PathKind,
    /// k among paths of that kind.
    pub index: u32,
    /// Actions a_1 … a_T (indices).
    pub actions: Vec<u8>,
    /// Whether action t collided.
    pub collided: Vec<bool>,
    /// Poses p_0 … p_T.
    pub poses: Vec<Pose>,
    /// Frames I_0 … I_T.
    pub frames: Vec<FrameView>,
}

impl EpisodeView {
    /// `shortest-0`, `random-3`, …
    pub(super) fn name(&self) -> String {
        format!("{}-{}", self.kind.name(), self.index)
    }
}

/// Frame 0's masks of an episode (the truth predictions are scored against).
pub(super) type Frame0 = (Rle, Rle);

/// What was read for one instance.
#[derive(Debug, Default)]
pub(super) struct InstanceEpisodes {
    /// Its paths, shortest first, then random, then active, by index.
    pub episodes: Vec<EpisodeView>,
    /// Visible and amodal mask of frame 0 of shortest-path episode 0, if read.
    pub frame0: Option<Frame0>,
}

/// A row group to read: which file, which group, which rows of it.
pub(super) struct Job {
    reader: usize,
    group: usize,
    rows: Vec<usize>,
}

/// The episode files of some splits of some datasets, and which of their rows belong to the
/// selected instances.
pub(super) struct Plan {
    readers: Vec<ShardReader<EpisodeRecord>>,
    /// The row groups to decode.
    pub jobs: Vec<Job>,
}

/// Finds the rows of `wanted` instances in the episode files of `splits` of each dataset
/// `(dir, manifest)`.
pub(super) fn plan(
    sources: &[(PathBuf, &Manifest)],
    splits: &[Split],
    wanted: &dyn Fn(&str) -> bool,
) -> Result<Plan> {
    let mut readers = Vec::new();
    let mut jobs = Vec::new();
    for (dir, m) in sources {
        for &split in splits {
            for f in m.files_of(TableKind::Episodes, split) {
                let reader = ShardReader::<EpisodeRecord>::open(&f.verified(dir)?)?;
                for g in 0..reader.info().row_groups {
                    let rows: Vec<usize> = reader
                        .read_keys(g)?
                        .iter()
                        .enumerate()
                        .filter(|(_, k)| wanted(&k.instance_id))
                        .map(|(i, _)| i)
                        .collect();
                    if !rows.is_empty() {
                        jobs.push(Job {
                            reader: readers.len(),
                            group: g,
                            rows,
                        });
                    }
                }
                readers.push(reader);
            }
        }
    }
    Ok(Plan { readers, jobs })
}

impl Plan {
    /// Decodes one job's rows and writes their frames and masks; `slug` names an instance's
    /// folder. Returns (instance id, view, frame 0 masks of shortest-0).
    pub(super) fn run(
        &self,
        job: &Job,
        site: &Site,
        slug: &dyn Fn(&str) -> Option<String>,
    ) -> Result<Vec<(String, EpisodeView, Option<Frame0>)>> {
        let reader = &self.readers[job.reader];
        let records = reader.read_group_rows(job.group, &job.rows)?;
        let mut out = Vec::with_capacity(records.len());
        for r in records {
            let Some(slug) = slug(&r.instance_id) else {
                continue;
            };
            let view = write_episode(site, &slug, &r, reader.path())?;
            let frame0 = (r.path_kind == PathKind::Shortest && r.path_index == 0)
                .then(|| {
                    Some((
                        r.visible_mask.first()?.clone(),
                        r.amodal_mask.first()?.clone(),
                    ))
                })
                .flatten();
            out.push((r.instance_id, view, frame0));
        }
        Ok(out)
    }
}

/// Gathers the jobs' outputs per instance, paths in page order.
pub(super) fn collect(
    parts: Vec<Vec<(String, EpisodeView, Option<Frame0>)>>,
) -> BTreeMap<String, InstanceEpisodes> {
    let mut by: BTreeMap<String, InstanceEpisodes> = BTreeMap::new();
    for (id, view, frame0) in parts.into_iter().flatten() {
        let e = by.entry(id).or_default();
        e.episodes.push(view);
        if frame0.is_some() {
            e.frame0 = frame0;
        }
    }
    let order = |k: PathKind| match k {
        PathKind::Shortest => 0,
        PathKind::Random => 1,
        PathKind::Active => 2,
    };
    for e in by.values_mut() {
        e.episodes.sort_by_key(|v| (order(v.kind), v.index));
    }
    by
}

/// Writes an episode's frames (bytes as stored) and mask overlays under `img/<slug>/`.
fn write_episode(site: &Site, slug: &str, r: &EpisodeRecord, file: &Path) -> Result<EpisodeView> {
    let bad = |t: usize, message: String| Error::Truth {
        path: file.to_path_buf(),
        message: format!("episode {} frame {t}: {message}", r.episode_id),
    };
    let stem = format!("img/{slug}/{}-{}", r.path_kind.name(), r.path_index);
    let mut frames = Vec::with_capacity(r.frames.len());
    for (t, f) in r.frames.iter().enumerate() {
        let image = format!("{stem}-{t:02}.{}", images::frame_ext(&f.bytes));
        site.write(&image, &f.bytes, Kind::Image)?;
        let overlay = |rle: Option<&Rle>, colour, suffix: &str| -> Result<Option<String>> {
            let Some(rle) = rle else { return Ok(None) };
            let Some(png) = images::mask_png(rle, colour).map_err(|m| bad(t, m))? else {
                return Ok(None);
            };
            let name = format!("{stem}-{t:02}-{suffix}.png");
            site.write(&name, &png, Kind::Image)?;
            Ok(Some(name))
        };
        let visible_mask = overlay(r.visible_mask.get(t), VISIBLE, "v")?;
        let amodal_mask = overlay(r.amodal_mask.get(t), AMODAL, "a")?;
        frames.push(FrameView {
            image,
            visible_mask,
            amodal_mask,
            visible_box: r.visible_box.get(t).copied().unwrap_or_default(),
            amodal_box: r.amodal_box.get(t).copied().unwrap_or_default(),
            visibility: r.visibility.get(t).copied().unwrap_or(f32::NAN),
            distance_m: r.distance_m.get(t).copied().unwrap_or(f32::NAN),
        });
    }
    Ok(EpisodeView {
        kind: r.path_kind,
        index: r.path_index,
        actions: r.actions.clone(),
        collided: r.collided.clone(),
        poses: r.poses.clone(),
        frames,
    })
}
