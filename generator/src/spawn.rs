//! Spawn sampling (spec §4): agent poses 3–6 m from a target, facing it with an offset that
//! keeps it in view, visibility (visible px / amodal px, from real renders) ≥ 0.2, a reachable
//! goal set whose last frame sees the target; at most 6 per category per house, half of them
//! hard (visibility < 0.5) where the house allows.
//!
//! Sampling is house-local and deterministic: per house and category it draws candidates from
//! the stream `(seed, "spawn/<split>/<house>/<category>")` until `max_per_category_per_house`
//! are accepted or the attempt budget is spent. Which of a house's candidates become instances
//! is decided afterwards by [`allocate`], from the candidate counts alone, so that every split
//! meets its quota exactly.
use crate::error::Result;
use crate::nav;
use crate::render::{GpuScene, Renderer, TargetStats};
use crate::world::World;
use evr_core::actions::Action;
use evr_core::bbox::PixelBox;
use evr_core::camera::CameraConfig;
use evr_core::categories::Category;
use evr_core::pose::Pose;
use evr_core::profile::{Profile, Split};
use evr_core::rng::Rng;
use evr_core::shards::schema::Difficulty;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Candidate draws per category and house before giving up.
pub const ATTEMPTS_PER_CATEGORY: usize = 240;
/// Poses rendered per mask batch.
const BATCH: usize = 16;
/// Yaw offset of a draw that wants an easy view, as a fraction of half the horizontal field of
/// view: the target's centre stays well inside the frame.
const EASY_YAW: (f32, f32) = (0.0, 0.8);
/// Yaw offset of a draw that wants a hard view: the centre near or past the frame's edge, so
/// the target is partly out of the image (the paper's third kind of hard view, beside
/// occluders); visibility ≥ 0.2 still keeps it in view.
const HARD_YAW: (f32, f32) = (0.6, 1.15);

/// An accepted spawn: everything about an instance except its rendered episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spawn {
    /// House id.
    pub house_id: String,
    /// Target instance id in the house.
    pub object_id: u32,
    /// Target category.
    pub category: Category,
    /// Spawn pose.
    pub pose: Pose,
    /// Floor distance to the target's centre.
    pub distance_m: f32,
    /// Visible px / amodal px at the spawn.
    pub visibility: f32,
    /// Visible pixels in I_0.
    pub visible_area: u64,
    /// Amodal pixels on the canvas.
    pub amodal_area: u64,
    /// b_0: box of the visible region in I_0 (image pixels, exclusive ends).
    pub visible_box: PixelBox,
    /// Amodal box (image pixel coordinates; may leave the image).
    pub amodal_box: PixelBox,
    /// The unpadded shortest path to the goal set.
    pub shortest_path: Vec<Action>,
}

impl Spawn {
    /// Easy or hard under the profile's threshold.
    pub fn difficulty(&self, hard_below: f32) -> Difficulty {
        Difficulty::of(self.visibility, hard_below)
    }
}

/// Why candidates were rejected (counted per house, summed per split).
///
/// Every draw is counted under `no_free_pose` or rendered; every rendered one that fails the
/// visibility rule under `low_visibility`. Only the draws that can still become candidates are
/// planned and checked at the goal, so `unreachable` and `hidden_at_goal` count among those, and
/// `unneeded` counts the visible draws that were never planned because their class (easy or
/// hard) already had what any allocation can take (not a rejection: not in [`total`]).
///
/// [`total`]: Rejections::total
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejections {
    /// No free pose in the distance ring.
    pub no_free_pose: u64,
    /// Visibility below the threshold (including not visible at all).
    pub low_visibility: u64,
    /// Goal set unreachable or search budget exhausted.
    pub unreachable: u64,
    /// A shortest path within T steps whose last frame shows nothing of the target (furniture
    /// in the way; walls are already excluded by the goal set).
    #[serde(default)]
    pub hidden_at_goal: u64,
    /// Visible draws left unplanned: their class was already full.
    #[serde(default)]
    pub unneeded: u64,
}

impl Rejections {
    /// Adds another count.
    pub fn add(&mut self, o: &Rejections) {
        self.no_free_pose += o.no_free_pose;
        self.low_visibility += o.low_visibility;
        self.unreachable += o.unreachable;
        self.hidden_at_goal += o.hidden_at_goal;
        self.unneeded += o.unneeded;
    }
    /// Total rejected draws.
    pub fn total(&self) -> u64 {
        self.no_free_pose + self.low_visibility + self.unreachable + self.hidden_at_goal
    }
}

/// A house's accepted candidates per category, hard and easy interleaved (hard first), so that
/// any prefix the allocation takes is balanced as far as the house allows.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HouseSpawns {
    /// House id.
    pub house_id: String,
    /// Candidates per category.
    pub candidates: BTreeMap<Category, Vec<Spawn>>,
    /// Rejected draws.
    pub rejections: Rejections,
}

/// A drawn pose of a target.
struct Draw {
    object_id: u32,
    pose: Pose,
}

/// A draw that passed the visibility rule, with its full-resolution numbers, not yet planned.
struct Seen {
    object_id: u32,
    pose: Pose,
    stats: TargetStats,
    visible_box: PixelBox,
    amodal_box: PixelBox,
}

/// Index of a class in [`Pools`].
const HARD: usize = 0;
const EASY: usize = 1;

/// Accepted candidates of one category by class (hard, easy), and the visible draws of a class
/// that already has enough, kept in draw order in case the other class runs short.
#[derive(Default)]
struct Pools {
    accepted: [Vec<Spawn>; 2],
    deferred: [Vec<Seen>; 2],
}

impl Pools {
    /// How many of a class any candidate list can use while the other class is not short:
    /// [`Pools::into_candidates`] takes the first ⌈want/2⌉ hard and ⌊want/2⌋ easy ones.
    fn enough(class: usize, want: usize) -> usize {
        if class == HARD {
            want.div_ceil(2)
        } else {
            want / 2
        }
    }
    fn done(&self, want: usize) -> bool {
        (0..2).all(|k| self.accepted[k].len() >= Self::enough(k, want))
    }
    /// Interleaves hard and easy (hard first), then whatever is left of the longer pool.
    fn into_candidates(self, want: usize) -> Vec<Spawn> {
        let [hard, easy] = self.accepted;
        let (mut h, mut e) = (hard.into_iter(), easy.into_iter());
        let mut out = Vec::with_capacity(want);
        while out.len() < want {
            match (h.next(), e.next()) {
                (None, None) => break,
                (a, b) => out.extend(a.into_iter().chain(b)),
            }
        }
        out.truncate(want);
        out
    }
}

/// Samples a house's spawn candidates for one split.
///
/// Draws alternate between wanting a hard and an easy view (different yaw offsets); a candidate
/// must have visibility ≥ `min_visibility`, a reachable goal set and — when its shortest path
/// ends within T — some of the target visible in its last frame.
///
/// The result is that of the plain rule "confirm every visible draw in draw order, keep the
/// first `want` of each class, stop after the batch in which both classes have enough" (see
/// `tests::reference_sample_house`), at a fraction of the cost: only the draws that can still
/// be used are planned. A visible draw whose class already has what [`Pools::into_candidates`]
/// takes is deferred; deferred draws are confirmed, in draw order, only when the attempts run
/// out with the other class short, and only as many as its shortfall leaves room for.
pub fn sample_house(
    profile: &Profile,
    split: Split,
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
) -> Result<HouseSpawns> {
    let cam: &CameraConfig = &profile.camera;
    let sp = &profile.spawn;
    let house = &world.house;
    let want = sp.max_per_category_per_house as usize;
    let half = cam.hfov_deg / 2.0;
    let mut out = HouseSpawns {
        house_id: house.id.clone(),
        ..Default::default()
    };
    let class_of = |visibility: f32| match Difficulty::of(visibility, sp.hard_below) {
        Difficulty::Hard => HARD,
        Difficulty::Easy => EASY,
    };
    for c in Category::ALL {
        let targets: Vec<_> = house.targets(c).collect();
        let mut pools = Pools::default();
        if targets.is_empty() {
            out.candidates.insert(c, Vec::new());
            continue;
        }
        let mut rng = Rng::derived(
            profile.seed,
            &format!("spawn/{}/{}/{}", split.name(), house.id, c.name()),
            0,
        );
        let mut drawn = 0;
        while !pools.done(want) && drawn < ATTEMPTS_PER_CATEGORY {
            // A batch of draws, rendered together; decided in draw order.
            let mut batch: Vec<Draw> = Vec::new();
            while batch.len() < BATCH && drawn < ATTEMPTS_PER_CATEGORY {
                drawn += 1;
                let o = targets[drawn % targets.len()];
                let wants_hard = drawn % 2 == 1;
                let (lo, hi) = if wants_hard { HARD_YAW } else { EASY_YAW };
                match nav::sample_pose_near(
                    &world.grid,
                    &mut rng,
                    (o.center[0], o.center[1]),
                    (sp.min_dist_m, sp.max_dist_m),
                    (lo * half, hi * half),
                    1,
                ) {
                    Some(pose) => batch.push(Draw {
                        object_id: o.id(),
                        pose,
                    }),
                    None => out.rejections.no_free_pose += 1,
                }
            }
            let stats = stats_per_target(renderer, scene, cam, &batch)?;
            for (d, m) in batch.into_iter().zip(stats) {
                let (Some(visible_box), Some(amodal_box)) = (m.visible_box, m.amodal_box) else {
                    out.rejections.low_visibility += 1;
                    continue;
                };
                if m.visibility < sp.min_visibility {
                    out.rejections.low_visibility += 1;
                    continue;
                }
                let seen = Seen {
                    object_id: d.object_id,
                    pose: d.pose,
                    stats: m,
                    visible_box,
                    amodal_box,
                };
                let k = class_of(m.visibility);
                if pools.accepted[k].len() >= Pools::enough(k, want) {
                    pools.deferred[k].push(seen);
                } else if let Some(s) =
                    confirm(world, renderer, scene, cam, c, seen, &mut out.rejections)?
                {
                    pools.accepted[k].push(s);
                }
            }
        }
        // Attempts spent with a class short: the other class fills the places it leaves, from
        // its deferred draws in draw order (as the plain rule would have confirmed them).
        for k in [HARD, EASY] {
            let room = want.saturating_sub(pools.accepted[1 - k].len());
            let deferred = std::mem::take(&mut pools.deferred[k]);
            let mut left = deferred.len();
            for seen in deferred {
                if pools.accepted[k].len() >= room {
                    break;
                }
                left -= 1;
                if let Some(s) = confirm(world, renderer, scene, cam, c, seen, &mut out.rejections)?
                {
                    pools.accepted[k].push(s);
                }
            }
            out.rejections.unneeded += left as u64;
        }
        out.candidates.insert(c, pools.into_candidates(want));
    }
    Ok(out)
}

/// Plans a visible draw's shortest path and, when the path ends within T, checks that its last
/// frame shows some of the target: the spawn, or None (counted in `rej`).
fn confirm(
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    cam: &CameraConfig,
    category: Category,
    seen: Seen,
    rej: &mut Rejections,
) -> Result<Option<Spawn>> {
    let goal = world.goal(seen.object_id)?;
    let Ok(path) = world.plan(seen.pose, &goal) else {
        rej.unreachable += 1;
        return Ok(None);
    };
    if path.len() <= world.steps() {
        let traj = world.trajectory(seen.pose, &path);
        let end = traj.poses.last().copied().unwrap_or(seen.pose);
        let m = renderer.target_stats_batch(scene, cam, &[end], seen.object_id)?;
        if m.first().is_none_or(|m| m.visible_area == 0) {
            rej.hidden_at_goal += 1;
            return Ok(None);
        }
    }
    Ok(Some(Spawn {
        house_id: world.house.id.clone(),
        object_id: seen.object_id,
        category,
        pose: seen.pose,
        distance_m: seen.pose.dist_to(goal.center.0, goal.center.1),
        visibility: seen.stats.visibility,
        visible_area: seen.stats.visible_area,
        amodal_area: seen.stats.amodal_area,
        visible_box: seen.visible_box,
        amodal_box: seen.amodal_box,
        shortest_path: path,
    }))
}

/// The target's numbers for each draw, one render batch per target object, in draw order.
fn stats_per_target(
    renderer: &mut Renderer,
    scene: &GpuScene,
    cam: &CameraConfig,
    draws: &[Draw],
) -> Result<Vec<TargetStats>> {
    let mut out: Vec<Option<TargetStats>> = vec![None; draws.len()];
    let mut ids: Vec<u32> = draws.iter().map(|d| d.object_id).collect();
    ids.sort_unstable();
    ids.dedup();
    for id in ids {
        let idx: Vec<usize> = (0..draws.len())
            .filter(|&i| draws[i].object_id == id)
            .collect();
        let poses: Vec<Pose> = idx.iter().map(|&i| draws[i].pose).collect();
        for (i, m) in idx
            .into_iter()
            .zip(renderer.target_stats_batch(scene, cam, &poses, id)?)
        {
            out[i] = Some(m);
        }
    }
    out.into_iter()
        .map(|m| m.ok_or_else(|| crate::error::Error::Render("missing target mask".into())))
        .collect()
}

/// Decides how many instances of each category every house contributes so that the split's
/// quota is met exactly: round-robin over the houses in list order, one instance at a time,
/// skipping houses whose candidates are used up. Deterministic from the candidate counts.
/// Returns per house (in the given order) the number taken per category, or the category
/// whose candidates fall short of its quota.
pub fn allocate(
    counts: &[BTreeMap<Category, usize>],
    quota: &BTreeMap<Category, u32>,
) -> std::result::Result<Vec<BTreeMap<Category, usize>>, (Category, usize, u32)> {
    let mut take = vec![BTreeMap::new(); counts.len()];
    for (&c, &q) in quota {
        let avail: usize = counts.iter().map(|m| m.get(&c).copied().unwrap_or(0)).sum();
        if avail < q as usize {
            return Err((c, avail, q));
        }
        let mut left = q as usize;
        let mut round = 0;
        while left > 0 {
            for (h, m) in counts.iter().enumerate() {
                if left == 0 {
                    break;
                }
                if m.get(&c).copied().unwrap_or(0) > round {
                    *take[h].entry(c).or_insert(0) += 1;
                    left -= 1;
                }
            }
            round += 1;
        }
    }
    Ok(take)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::RendererOptions;
    use std::path::Path;

    fn manifests() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests")
    }

    /// The house lists and a renderer (lavapipe on a CPU box, installed by
    /// `scripts/setup.sh`): without one these tests would check nothing, so they fail.
    fn houses_and_renderer() -> (evr_core::profile::HouseLists, Renderer) {
        let lists = evr_core::profile::HouseLists::load(&manifests()).expect("house lists");
        let r = Renderer::new(&RendererOptions::default()).expect("a renderer");
        (lists, r)
    }

    /// The spawn rules applied plainly, as `sample_house` did before it deferred planning and
    /// rendered windows: every draw's masks rendered on the whole image and canvas, every
    /// visible draw of a class with room planned and its goal frame checked, the first `want`
    /// of each class kept, sampling stopped after the batch in which both classes have enough.
    /// Returns the candidates and the rejection counts of this plain run.
    fn reference_sample_house(
        profile: &Profile,
        split: Split,
        world: &World,
        r: &mut Renderer,
        gs: &GpuScene,
    ) -> HouseSpawns {
        let (cam, sp, house) = (&profile.camera, &profile.spawn, &world.house);
        let want = sp.max_per_category_per_house as usize;
        let half = cam.hfov_deg / 2.0;
        let mut out = HouseSpawns {
            house_id: house.id.clone(),
            ..Default::default()
        };
        let whole = |r: &mut Renderer, items: &[(u32, Pose)]| -> Vec<TargetStats> {
            items
                .iter()
                .map(|&(id, pose)| {
                    let m = r
                        .target_masks_batch_whole(gs, cam, &[pose], id)
                        .expect("masks");
                    TargetStats::from(&m[0])
                })
                .collect()
        };
        for c in Category::ALL {
            let targets: Vec<_> = house.targets(c).collect();
            let mut pools = Pools::default();
            if targets.is_empty() {
                out.candidates.insert(c, Vec::new());
                continue;
            }
            let stream = format!("spawn/{}/{}/{}", split.name(), house.id, c.name());
            let mut rng = Rng::derived(profile.seed, &stream, 0);
            let mut drawn = 0;
            while !pools.done(want) && drawn < ATTEMPTS_PER_CATEGORY {
                let mut batch = Vec::new();
                while batch.len() < BATCH && drawn < ATTEMPTS_PER_CATEGORY {
                    drawn += 1;
                    let o = targets[drawn % targets.len()];
                    let (lo, hi) = if drawn % 2 == 1 { HARD_YAW } else { EASY_YAW };
                    let at = (o.center[0], o.center[1]);
                    let ring = (sp.min_dist_m, sp.max_dist_m);
                    match nav::sample_pose_near(
                        &world.grid,
                        &mut rng,
                        at,
                        ring,
                        (lo * half, hi * half),
                        1,
                    ) {
                        Some(pose) => batch.push((o.id(), pose)),
                        None => out.rejections.no_free_pose += 1,
                    }
                }
                let masks = whole(r, &batch);
                let mut planned = Vec::new();
                for (&(id, pose), m) in batch.iter().zip(masks) {
                    let (Some(vb), Some(ab)) = (m.visible_box, m.amodal_box) else {
                        out.rejections.low_visibility += 1;
                        continue;
                    };
                    if m.visibility < sp.min_visibility {
                        out.rejections.low_visibility += 1;
                        continue;
                    }
                    let k = if m.visibility < sp.hard_below {
                        HARD
                    } else {
                        EASY
                    };
                    if pools.accepted[k].len() >= want {
                        continue;
                    }
                    let goal = world.goal(id).expect("goal");
                    let Ok(path) = world.plan(pose, &goal) else {
                        out.rejections.unreachable += 1;
                        continue;
                    };
                    let end = (path.len() <= world.steps())
                        .then(|| *world.trajectory(pose, &path).poses.last().expect("poses"));
                    let s = Spawn {
                        house_id: house.id.clone(),
                        object_id: id,
                        category: c,
                        pose,
                        distance_m: pose.dist_to(goal.center.0, goal.center.1),
                        visibility: m.visibility,
                        visible_area: m.visible_area,
                        amodal_area: m.amodal_area,
                        visible_box: vb,
                        amodal_box: ab,
                        shortest_path: path,
                    };
                    planned.push((k, end, s));
                }
                for (k, end, s) in planned {
                    if let Some(e) = end {
                        if whole(r, &[(s.object_id, e)])[0].visible_area == 0 {
                            out.rejections.hidden_at_goal += 1;
                            continue;
                        }
                    }
                    if pools.accepted[k].len() < want {
                        pools.accepted[k].push(s);
                    }
                }
            }
            out.candidates.insert(c, pools.into_candidates(want));
        }
        out
    }

    /// Over a few houses of two splits, the planner (windowed masks, deferred planning) keeps
    /// exactly the candidates of the plain rules on whole-image renders — the same spawns in
    /// the same order, with the same visibility, areas, boxes and paths — and counts the same
    /// draws without free floor or below the visibility threshold; it plans no more often.
    #[test]
    fn planner_keeps_exactly_the_candidates_of_the_plain_rules() {
        let p = Profile::resolve("ci", &manifests()).expect("ci profile");
        let (lists, mut r) = houses_and_renderer();
        let (mut spawns, mut short, mut unneeded) = (0, 0, 0);
        for (split, n) in [(Split::Train, 3), (Split::Test, 2)] {
            for id in lists.splits[&split].iter().take(n) {
                let world = World::generate(&p, id).expect("house");
                let gs = r
                    .upload(&crate::house::build_scene(&world.house))
                    .expect("upload");
                let fast = sample_house(&p, split, &world, &mut r, &gs).expect("sample");
                let plain = reference_sample_house(&p, split, &world, &mut r, &gs);
                assert_eq!(fast.candidates, plain.candidates, "{id}");
                let (a, b) = (&fast.rejections, &plain.rejections);
                assert_eq!(
                    (a.no_free_pose, a.low_visibility),
                    (b.no_free_pose, b.low_visibility)
                );
                assert!(a.unreachable <= b.unreachable && a.hidden_at_goal <= b.hidden_at_goal);
                spawns += fast.candidates.values().map(Vec::len).sum::<usize>();
                short += fast
                    .candidates
                    .values()
                    .filter(|v| {
                        let hard = v
                            .iter()
                            .filter(|s| s.visibility < p.spawn.hard_below)
                            .count();
                        !v.is_empty() && (hard < 3 || v.len() - hard < 3)
                    })
                    .count();
                unneeded += a.unneeded;
            }
        }
        eprintln!(
            "{spawns} candidates ({short} categories with a class short), {unneeded} draws left unplanned"
        );
        assert!(
            spawns > 100 && unneeded > 0,
            "too little exercised: {spawns}, {unneeded}"
        );
    }

    /// Every candidate view of a few paper-size test houses — spawn draws as `sample_house`
    /// makes them (easy and hard yaw offsets, 3–6 m) and close views like goal frames (0.3–3 m)
    /// — gives exactly the same masks, areas, boxes and visibility through the windowed mask
    /// path that planning uses as through the whole-image reference render.
    #[test]
    fn windowed_masks_equal_whole_image_masks_on_real_houses() {
        let p = Profile::resolve("paper", &manifests()).expect("paper profile");
        let (lists, mut r) = houses_and_renderer();
        let cam = p.camera;
        let half = cam.hfov_deg / 2.0;
        let (mut views, mut visible, mut time_windowed, mut time_whole) = (0, 0, 0.0, 0.0);
        for id in lists.splits[&Split::Test].iter().take(3) {
            let world = World::generate(&p, id).expect("house");
            let gs = r
                .upload(&crate::house::build_scene(&world.house))
                .expect("upload");
            for c in Category::ALL {
                for (k, o) in world.house.targets(c).enumerate() {
                    let mut rng = Rng::derived(p.seed, &format!("test/windows/{id}/{c}"), k as u64);
                    let mut poses = Vec::new();
                    for n in 0..24 {
                        let (lo, hi) = [EASY_YAW, HARD_YAW][n % 2];
                        let dist = if n % 3 == 2 { (0.3, 3.0) } else { (3.0, 6.0) };
                        let at = (o.center[0], o.center[1]);
                        let yaw = (lo * half, hi * half);
                        poses.extend(nav::sample_pose_near(
                            &world.grid,
                            &mut rng,
                            at,
                            dist,
                            yaw,
                            1,
                        ));
                    }
                    let t = std::time::Instant::now();
                    let stats = r
                        .target_stats_batch(&gs, &cam, &poses, o.id())
                        .expect("stats");
                    time_windowed += t.elapsed().as_secs_f64();
                    let fast = r
                        .target_masks_batch(&gs, &cam, &poses, o.id())
                        .expect("masks");
                    let t = std::time::Instant::now();
                    let whole = r
                        .target_masks_batch_whole(&gs, &cam, &poses, o.id())
                        .expect("masks");
                    time_whole += t.elapsed().as_secs_f64();
                    for (((a, s), b), pose) in fast.iter().zip(&stats).zip(&whole).zip(&poses) {
                        assert!(
                            a == b,
                            "{id} object {} at {pose}: windowed masks differ",
                            o.id()
                        );
                        assert_eq!(*s, crate::render::TargetStats::from(b), "{id} at {pose}");
                        views += 1;
                        visible += usize::from(b.visible_area > 0);
                    }
                }
            }
        }
        eprintln!(
            "{views} views ({visible} with the target visible): windowed {:.2} ms, whole {:.2} ms a view",
            time_windowed / views as f64 * 1e3,
            time_whole / views as f64 * 1e3
        );
        assert!(
            views > 300 && visible > views / 3,
            "too few views tested: {views}, {visible}"
        );
    }

    #[test]
    fn allocation_is_exact_and_capped() {
        let counts: Vec<BTreeMap<Category, usize>> = [6usize, 0, 2, 6]
            .iter()
            .map(|&n| [(Category::Bed, n)].into_iter().collect())
            .collect();
        let quota: BTreeMap<Category, u32> = [(Category::Bed, 11)].into_iter().collect();
        let t = allocate(&counts, &quota).unwrap();
        let got: Vec<usize> = t
            .iter()
            .map(|m| m.get(&Category::Bed).copied().unwrap_or(0))
            .collect();
        assert_eq!(got.iter().sum::<usize>(), 11);
        assert_eq!(got, vec![5, 0, 2, 4]);
        let too_much: BTreeMap<Category, u32> = [(Category::Bed, 15)].into_iter().collect();
        assert_eq!(allocate(&counts, &too_much), Err((Category::Bed, 14, 15)));
    }
}
