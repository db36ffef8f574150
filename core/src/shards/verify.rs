//! Row invariants of the shard tables, as pure functions over records, plus streaming checks of
//! whole files and datasets that name the file and row of the first failure.
use super::codec;
use super::manifest::Manifest;
use super::read::ShardReader;
use super::rle::{Ones, Rle};
use super::schema::{
    DensePlanes, Difficulty, EpisodeRecord, InstanceRecord, PathKind, PixelBox, Table, ViewRecord,
};
use crate::actions::Action;
use crate::error::{Error, Result};
use crate::pose::Pose;
use crate::profile::Profile;
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::Path;

/// Relative tolerance of the stored visibility against the masks' area ratio.
pub const VISIBILITY_RTOL: f64 = 1e-6;

/// A table whose rows can be checked against a profile.
pub trait Verify: Table {
    /// Checks one record; the message says what is wrong.
    fn check(&self, profile: &Profile) -> std::result::Result<(), String>;
}

impl Verify for InstanceRecord {
    fn check(&self, profile: &Profile) -> std::result::Result<(), String> {
        check_instance(self, profile)
    }
}

impl Verify for ViewRecord {
    fn check(&self, profile: &Profile) -> std::result::Result<(), String> {
        check_view(self, profile)
    }
}

impl Verify for EpisodeRecord {
    fn check(&self, profile: &Profile) -> std::result::Result<(), String> {
        check_episode(self, profile)
    }
}

/// The box `[x0, y0, x1, y1]` (image coordinates) of a mask whose pixel (0, 0) is image pixel
/// (−offset, −offset): offset 0 for visible masks, `border` for amodal ones; `[0; 4]` if empty.
pub fn mask_box(rle: &Rle, offset: u32) -> Result<PixelBox> {
    Ok(ones_box(&rle.ones()?, offset))
}

/// [`mask_box`] of already-parsed runs.
fn ones_box(ones: &Ones, offset: u32) -> PixelBox {
    let o = offset as f32;
    ones.bbox().map_or(PixelBox::EMPTY, |b| b.shifted(-o, -o))
}

/// Visibility as stored: visible px / amodal px, 0 when the amodal mask is empty.
pub fn visibility_of(visible_area: u64, amodal_area: u64) -> f32 {
    if amodal_area == 0 {
        0.0
    } else {
        (visible_area as f64 / amodal_area as f64) as f32
    }
}

fn close_rel(stored: f32, want: f64) -> bool {
    (stored as f64 - want).abs() <= VISIBILITY_RTOL * want.abs() + 1e-12
}

fn check_pose(p: &Pose, what: &str) -> std::result::Result<(), String> {
    if !(p.x.is_finite() && p.z.is_finite() && p.yaw_deg >= 0.0 && p.yaw_deg < 360.0) {
        return Err(format!(
            "{what}: pose {p:?} is not finite with yaw in [0, 360)"
        ));
    }
    Ok(())
}

fn check_actions(a: &[u8], what: &str) -> std::result::Result<(), String> {
    if let Some((t, x)) = a
        .iter()
        .enumerate()
        .find(|(_, x)| Action::from_index(**x).is_none())
    {
        return Err(format!(
            "{what}[{t}] = {x} is not an action (0..{})",
            Action::COUNT
        ));
    }
    Ok(())
}

fn check_box_order(b: &PixelBox, what: &str) -> std::result::Result<(), String> {
    if !b.is_ordered() {
        return Err(format!("{what} {b:?} is not an ordered finite box"));
    }
    Ok(())
}

/// Checks an instance row: label/difficulty/visibility consistency, spawn rules, boxes and the
/// shortest path.
pub fn check_instance(r: &InstanceRecord, p: &Profile) -> std::result::Result<(), String> {
    let prefix = format!("{}/{}/{}/", r.split.name(), r.house_id, r.category);
    if !r.instance_id.starts_with(&prefix) {
        return Err(format!(
            "instance_id {} does not start with {prefix}",
            r.instance_id
        ));
    }
    if r.amodal_area == 0 || r.visible_area > r.amodal_area {
        return Err(format!(
            "areas visible {} / amodal {} impossible",
            r.visible_area, r.amodal_area
        ));
    }
    let want = r.visible_area as f64 / r.amodal_area as f64;
    if !close_rel(r.visibility, want) {
        return Err(format!("visibility {} but areas give {want}", r.visibility));
    }
    if r.visibility < p.spawn.min_visibility {
        return Err(format!(
            "visibility {} below the spawn minimum {}",
            r.visibility, p.spawn.min_visibility
        ));
    }
    let d = Difficulty::of(r.visibility, p.spawn.hard_below);
    if d != r.difficulty {
        return Err(format!(
            "difficulty {} but visibility {} (hard below {}) means {}",
            r.difficulty.name(),
            r.visibility,
            p.spawn.hard_below,
            d.name()
        ));
    }
    check_pose(&r.spawn, "spawn")?;
    let tol = 1e-3;
    if !(r.distance_m >= p.spawn.min_dist_m - tol && r.distance_m <= p.spawn.max_dist_m + tol) {
        return Err(format!(
            "distance {} m outside [{}, {}]",
            r.distance_m, p.spawn.min_dist_m, p.spawn.max_dist_m
        ));
    }
    check_box_order(&r.visible_box, "visible_box")?;
    check_box_order(&r.amodal_box, "amodal_box")?;
    let (w, h) = (p.camera.width as f32, p.camera.height as f32);
    let vb = &r.visible_box;
    if vb.is_empty() || !PixelBox::new(0.0, 0.0, w, h).contains(vb, 0.0) {
        return Err(format!(
            "visible_box {vb:?} empty or outside the {w}×{h} image"
        ));
    }
    let ab = &r.amodal_box;
    if !ab.contains(vb, 0.0) {
        return Err(format!(
            "amodal_box {ab:?} does not contain visible_box {vb:?}"
        ));
    }
    check_actions(&r.shortest_actions, "shortest_actions")?;
    if r.shortest_len as usize != r.shortest_actions.len() {
        return Err(format!(
            "shortest_len {} but {} actions",
            r.shortest_len,
            r.shortest_actions.len()
        ));
    }
    let rp = p.split(r.split).random_paths;
    if r.random_paths != rp {
        return Err(format!(
            "random_paths {} but the profile stores {rp}",
            r.random_paths
        ));
    }
    Ok(())
}

/// Checks that a frame decodes (every byte of the entropy-coded data, [`codec::check_decodes`])
/// to the camera's size; on failure the general decoder says what is wrong when it can.
fn check_frame(bytes: &[u8], w: u32, h: u32) -> std::result::Result<(), String> {
    let Err(fast) = codec::check_decodes(bytes, w, h) else {
        return Ok(());
    };
    let (iw, ih, _) = codec::decode_rgb(bytes).map_err(|e| format!(": {e}"))?;
    if (iw, ih) != (w, h) {
        return Err(format!(" is {iw}×{ih}, expected {w}×{h}"));
    }
    Err(format!(": {fast}"))
}

/// Checks an episode row: list lengths, actions, poses, frame sizes, masks vs boxes and
/// visibility, and amodal ⊇ visible.
pub fn check_episode(r: &EpisodeRecord, p: &Profile) -> std::result::Result<(), String> {
    let t = p.nav.steps;
    let cam = &p.camera;
    if !r.episode_id.starts_with(&format!("{}/", r.instance_id)) {
        return Err(format!(
            "episode_id {} not under instance {}",
            r.episode_id, r.instance_id
        ));
    }
    if !r
        .instance_id
        .starts_with(&format!("{}/{}/", r.split.name(), r.house_id))
    {
        return Err(format!("instance_id {} not of split/house", r.instance_id));
    }
    for (name, n, want) in [
        ("frames", r.frames.len(), t + 1),
        ("poses", r.poses.len(), t + 1),
        ("actions", r.actions.len(), t),
        ("collided", r.collided.len(), t),
        ("distance_m", r.distance_m.len(), t + 1),
        ("visible_mask", r.visible_mask.len(), t + 1),
        ("amodal_mask", r.amodal_mask.len(), t + 1),
        ("visible_box", r.visible_box.len(), t + 1),
        ("amodal_box", r.amodal_box.len(), t + 1),
        ("visibility", r.visibility.len(), t + 1),
    ] {
        if n != want {
            return Err(format!("{name} has {n} entries, expected {want} (T = {t})"));
        }
    }
    check_actions(&r.actions, "actions")?;
    for (j, pose) in r.poses.iter().enumerate() {
        check_pose(pose, &format!("poses[{j}]"))?;
    }
    if let Some((j, d)) = r
        .distance_m
        .iter()
        .enumerate()
        .find(|(_, d)| !(d.is_finite() && **d >= 0.0))
    {
        return Err(format!("distance_m[{j}] = {d} is not a distance"));
    }
    let (w, h) = (cam.width, cam.height);
    let (cw, ch) = (cam.canvas_width(), cam.canvas_height());
    for j in 0..=t {
        check_frame(&r.frames[j].bytes, w, h).map_err(|e| format!("frames[{j}]{e}"))?;
        let vm = &r.visible_mask[j];
        let am = &r.amodal_mask[j];
        if vm.size != [h, w] {
            return Err(format!(
                "visible_mask[{j}] size {:?}, expected [{h}, {w}]",
                vm.size
            ));
        }
        if am.size != [ch, cw] {
            return Err(format!(
                "amodal_mask[{j}] size {:?}, expected [{ch}, {cw}]",
                am.size
            ));
        }
        // On the runs, parsed once per mask, without decoding: the masks are most of a
        // frame's checking cost.
        let vo = vm.ones().map_err(|e| format!("visible_mask[{j}]: {e}"))?;
        let ao = am.ones().map_err(|e| format!("amodal_mask[{j}]: {e}"))?;
        let uncovered = ao
            .first_uncovered(&vo, cam.border)
            .map_err(|e| format!("visible_mask[{j}] in amodal_mask[{j}]: {e}"))?;
        if let Some((x, y)) = uncovered {
            return Err(format!(
                "visible_mask[{j}] pixel ({x}, {y}) lies outside the amodal mask"
            ));
        }
        let (va, aa) = (vo.area(), ao.area());
        let vbox = ones_box(&vo, 0);
        let abox = ones_box(&ao, cam.border);
        if vbox != r.visible_box[j] {
            return Err(format!(
                "visible_box[{j}] {:?} but the mask's box is {vbox:?}",
                r.visible_box[j]
            ));
        }
        if abox != r.amodal_box[j] {
            return Err(format!(
                "amodal_box[{j}] {:?} but the mask's box is {abox:?}",
                r.amodal_box[j]
            ));
        }
        let want = if aa == 0 { 0.0 } else { va as f64 / aa as f64 };
        if !close_rel(r.visibility[j], want) {
            return Err(format!(
                "visibility[{j}] {} but the masks give {va}/{aa} = {want}",
                r.visibility[j]
            ));
        }
    }
    Ok(())
}

/// Checks that an episode starts where its instance does (pose, b_0, visibility) and that a
/// shortest-path episode follows the instance's shortest path.
pub fn check_episode_against_instance(
    e: &EpisodeRecord,
    i: &InstanceRecord,
) -> std::result::Result<(), String> {
    if e.instance_id != i.instance_id || e.split != i.split || e.house_id != i.house_id {
        return Err(format!(
            "episode does not belong to instance {}",
            i.instance_id
        ));
    }
    if e.poses.first() != Some(&i.spawn) {
        return Err("first pose is not the instance's spawn pose".into());
    }
    if e.visible_box.first() != Some(&i.visible_box) || e.amodal_box.first() != Some(&i.amodal_box)
    {
        return Err("first-frame boxes differ from the instance's".into());
    }
    if e.visibility.first() != Some(&i.visibility) {
        return Err("first-frame visibility differs from the instance's".into());
    }
    if e.path_kind == PathKind::Shortest {
        let n = e.actions.len().min(i.shortest_actions.len());
        if e.actions[..n] != i.shortest_actions[..n] {
            return Err(
                "shortest-path episode does not follow the instance's shortest path".into(),
            );
        }
    }
    Ok(())
}

/// A views row: a training-split row whose frame, labels and depth all decode at the camera's
/// size, every label a dense class.
pub fn check_view(r: &ViewRecord, p: &Profile) -> std::result::Result<(), String> {
    if r.split != crate::profile::Split::Train {
        return Err(format!(
            "{}: a view of a {} house",
            r.view_id,
            r.split.name()
        ));
    }
    let (w, h) = (p.camera.width, p.camera.height);
    codec::check_decodes(&r.image.bytes, w, h).map_err(|e| format!("{}: image: {e}", r.view_id))?;
    let planes = DensePlanes::decode(r).map_err(|e| e.to_string())?;
    if (planes.width, planes.height) != (w, h) {
        return Err(format!(
            "{}: labels are {}x{}, the camera {w}x{h}",
            r.view_id, planes.width, planes.height
        ));
    }
    Ok(())
}

/// Checks every row of one shard file; returns the row count. Errors name file and row.
pub fn verify_file<T: Verify>(path: &Path, profile: &Profile) -> Result<u64> {
    let mut reader = ShardReader::<T>::open(path)?;
    let mut n = 0u64;
    while let Some(group) = reader.next_group()? {
        let first = reader.rows_done() - group.len();
        for (k, rec) in group.iter().enumerate() {
            rec.check(profile)
                .map_err(|m| Error::shard(path, Some(first + k), m))?;
        }
        n += group.len() as u64;
    }
    Ok(n)
}

/// What [`verify_dataset`] counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DatasetSummary {
    /// Shard files.
    pub files: usize,
    /// Instance rows.
    pub instances: u64,
    /// Episode rows.
    pub episodes: u64,
    /// Frames over all episodes.
    pub frames: u64,
    /// Rows of the views table (a views dataset, stage 0's data).
    pub views: u64,
}

/// Verifies a dataset directory: the manifest's files (sizes, checksums, versions), every row's
/// invariants, and episodes against their instances (existence, first frame, shortest path,
/// number of random paths). Uses every core: the checksums are computed while the rows are
/// checked, and episode files are checked in parallel; the error reported is still the first
/// in file and row order (a bad checksum first, since it explains any row error).
pub fn verify_dataset(dir: &Path) -> Result<DatasetSummary> {
    let m = Manifest::load_dir(dir)?;
    let (files, rows) = rayon::join(|| m.verify_files(dir), || verify_rows(dir, &m));
    files?;
    rows
}

/// What one episode file held: rows, frames, and the random (or active) episodes per instance.
#[derive(Default)]
struct EpisodeCounts {
    episodes: u64,
    frames: u64,
    extra: HashMap<String, u32>,
}

fn verify_rows(dir: &Path, m: &Manifest) -> Result<DatasetSummary> {
    let p = &m.profile;
    let rollout = m.rollout.is_some();
    let mut s = DatasetSummary {
        files: m.files.len(),
        ..Default::default()
    };
    let mut instances: HashMap<String, InstanceRecord> = HashMap::new();
    for f in m.files.iter().filter(|f| f.table == InstanceRecord::KIND) {
        let path = dir.join(&f.name);
        let mut reader = ShardReader::<InstanceRecord>::open(&path)?;
        while let Some(group) = reader.next_group()? {
            let first = reader.rows_done() - group.len();
            for (k, rec) in group.into_iter().enumerate() {
                let row = Some(first + k);
                check_instance(&rec, p).map_err(|msg| Error::shard(&path, row, msg))?;
                if rec.split != f.split {
                    return Err(Error::shard(&path, row, "row of another split"));
                }
                if instances.contains_key(&rec.instance_id) {
                    return Err(Error::shard(
                        &path,
                        row,
                        format!("duplicate {}", rec.instance_id),
                    ));
                }
                s.instances += 1;
                instances.insert(rec.instance_id.clone(), rec);
            }
        }
    }
    s.views = verify_views(dir, m)?;
    let episode_files: Vec<_> = m
        .files
        .iter()
        .filter(|f| f.table == EpisodeRecord::KIND)
        .collect();
    let per_file: Vec<Result<EpisodeCounts>> = episode_files
        .par_iter()
        .map(|f| verify_episode_file(&dir.join(&f.name), f.split, p, rollout, &instances))
        .collect();
    let mut extra: HashMap<String, u32> = HashMap::new();
    for counts in per_file {
        let c = counts?;
        s.episodes += c.episodes;
        s.frames += c.frames;
        for (id, n) in c.extra {
            *extra.entry(id).or_default() += n;
        }
    }
    let has_episodes = episode_files.iter().any(|f| f.rows > 0);
    if has_episodes {
        let mut ids: Vec<_> = instances.iter().collect();
        ids.sort_by(|a, b| a.0.cmp(b.0));
        for (id, inst) in ids {
            // A dataset stores `random_paths` random episodes per instance; a rollout
            // directory exactly one active episode.
            let (want, what) = if rollout {
                (1, "active")
            } else {
                (inst.random_paths, "random")
            };
            let counted = extra.get(id).copied().unwrap_or(0);
            if counted != want {
                return Err(Error::shard(
                    dir,
                    None,
                    format!("{id}: {counted} {what} episodes, expected {want}"),
                ));
            }
        }
    }
    Ok(s)
}

/// A views dataset's rows: each valid, each of one of its houses, and every house with exactly
/// `views_per_house` views (a file missing from the manifest shows here). Returns the rows.
fn verify_views(dir: &Path, m: &Manifest) -> Result<u64> {
    let files: Vec<_> = m
        .files
        .iter()
        .filter(|f| f.table == ViewRecord::KIND)
        .collect();
    let Some(info) = &m.views else {
        return match files.first() {
            Some(f) => Err(Error::shard(
                dir.join(&f.name),
                None,
                "a views table in a dataset.json without `views`",
            )),
            None => Ok(0),
        };
    };
    let mut per_house: HashMap<&str, u64> = info.all_houses().map(|h| (h.as_str(), 0)).collect();
    let mut n = 0;
    for f in files {
        let path = dir.join(&f.name);
        let mut reader = ShardReader::<ViewRecord>::open(&path)?;
        while let Some(group) = reader.next_group()? {
            let first = reader.rows_done() - group.len();
            let checked: Vec<std::result::Result<(), String>> = group
                .par_iter()
                .map(|r| check_view(r, &m.profile))
                .collect();
            for (k, (rec, c)) in group.iter().zip(checked).enumerate() {
                let row = Some(first + k);
                c.map_err(|msg| Error::shard(&path, row, msg))?;
                let Some(count) = per_house.get_mut(rec.house_id.as_str()) else {
                    return Err(Error::shard(
                        &path,
                        row,
                        format!("{} is not one of the views' houses", rec.house_id),
                    ));
                };
                *count += 1;
                n += 1;
            }
        }
    }
    let want = info.config.views_per_house as u64;
    let mut houses: Vec<_> = per_house.into_iter().collect();
    houses.sort();
    if let Some((h, got)) = houses.into_iter().find(|&(_, got)| got != want) {
        return Err(Error::shard(
            dir,
            None,
            format!("{h}: {got} views, the config asks {want}"),
        ));
    }
    Ok(n)
}

/// Checks one episode file's rows (in order: the first bad row is the one named), the rows of
/// each row group in parallel.
fn verify_episode_file(
    path: &Path,
    split: crate::profile::Split,
    p: &Profile,
    rollout: bool,
    instances: &HashMap<String, InstanceRecord>,
) -> Result<EpisodeCounts> {
    let mut c = EpisodeCounts::default();
    let mut reader = ShardReader::<EpisodeRecord>::open(path)?;
    while let Some(group) = reader.next_group()? {
        let first = reader.rows_done() - group.len();
        let checked: Vec<std::result::Result<bool, (usize, String)>> = group
            .par_iter()
            .enumerate()
            .map(|(k, rec)| {
                check_one_episode(rec, split, p, rollout, instances).map_err(|m| (k, m))
            })
            .collect();
        for (rec, r) in group.iter().zip(checked) {
            let extra = r.map_err(|(k, msg)| Error::shard(path, Some(first + k), msg))?;
            if extra {
                *c.extra.entry(rec.instance_id.clone()).or_default() += 1;
            }
            c.episodes += 1;
            c.frames += rec.frames.len() as u64;
        }
    }
    Ok(c)
}

/// One episode row's checks; true when it counts towards its instance's random (or, in a
/// rollout directory, active) episodes.
fn check_one_episode(
    rec: &EpisodeRecord,
    split: crate::profile::Split,
    p: &Profile,
    rollout: bool,
    instances: &HashMap<String, InstanceRecord>,
) -> std::result::Result<bool, String> {
    check_episode(rec, p)?;
    if rec.split != split {
        return Err("row of another split".into());
    }
    let Some(inst) = instances.get(&rec.instance_id) else {
        return Err(format!("unknown instance {}", rec.instance_id));
    };
    check_episode_against_instance(rec, inst)?;
    match (rollout, rec.path_kind) {
        (false, PathKind::Random) | (true, PathKind::Active) => Ok(true),
        (true, kind) => Err(format!(
            "{} episode in a rollout directory (only active paths)",
            kind.name()
        )),
        (false, _) => Ok(false),
    }
}
