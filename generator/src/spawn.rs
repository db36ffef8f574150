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
use std::collections::{BTreeMap, HashMap};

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
    pub candidates: BTreeMap<Category, Vec<Candidate>>,
    /// Rejected draws.
    pub rejections: Rejections,
    /// Every draw planned so far and what its planning found, so that sampling the house again
    /// reaches the same decisions without planning them again.
    #[serde(default)]
    pub planned: Vec<Planned>,
    /// The target's numbers of every draw rendered so far (kept in memory only), so that
    /// sampling the house again renders only draws it has not seen.
    #[serde(skip)]
    pub measured: HashMap<DrawKey, TargetStats>,
}

/// What an earlier sampling of a house found: its planned draws and measured views.
#[derive(Debug, Default)]
pub struct Known {
    /// Planned draws and their outcomes.
    pub planned: Vec<Planned>,
    /// The target's numbers per draw.
    pub measured: HashMap<DrawKey, TargetStats>,
}

/// A candidate of a house: a visible draw whose shortest path is planned (`confirmed`), or one
/// that waits, assumed to pass, until an allocation takes it (`shortest_path` empty).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// The spawn.
    pub spawn: Spawn,
    /// Whether its path is planned and its goal frame checked.
    pub confirmed: bool,
}

/// What planning a visible draw found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Outcome {
    /// A shortest path whose goal frame (when it ends within T) shows the target.
    Path(Vec<Action>),
    /// No path to the goal set.
    Unreachable,
    /// A path within T whose last frame shows nothing of the target.
    HiddenAtGoal,
}

/// A planned draw: its target, pose and outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Planned {
    /// Target instance id.
    pub object_id: u32,
    /// The draw's pose.
    pub pose: Pose,
    /// What planning found.
    pub outcome: Outcome,
}

/// A draw's key: its target and the exact bits of its pose.
pub type DrawKey = (u32, [u32; 3]);

fn draw_key(object_id: u32, p: &Pose) -> DrawKey {
    (object_id, p.bits())
}

impl HouseSpawns {
    /// The planned outcomes by draw.
    fn known(&self) -> HashMap<DrawKey, Outcome> {
        self.planned
            .iter()
            .map(|d| (draw_key(d.object_id, &d.pose), d.outcome.clone()))
            .collect()
    }
    /// Candidates per category, as the allocation counts them.
    pub fn counts(&self) -> BTreeMap<Category, usize> {
        self.candidates.iter().map(|(c, v)| (*c, v.len())).collect()
    }
    /// The candidates an allocation's `take` picks: the first `take[c]` of each category, with
    /// their index in it.
    pub fn taken<'a>(
        &'a self,
        take: &'a Take,
    ) -> impl Iterator<Item = (Category, usize, &'a Candidate)> + 'a {
        self.candidates.iter().flat_map(move |(&c, v)| {
            let n = take.get(&c).copied().unwrap_or(0);
            v.iter().take(n).enumerate().map(move |(k, x)| (c, k, x))
        })
    }
}

/// Which visible draws [`sample_house`] plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planning {
    /// Every one a class has room for: every candidate comes back confirmed.
    Eager,
    /// Only those already in [`HouseSpawns::planned`]; the others come back unconfirmed, and
    /// [`confirm_taken`] plans the ones an allocation takes.
    OnDemand,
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
    accepted: [Vec<Candidate>; 2],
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
    fn into_candidates(self, want: usize) -> Vec<Candidate> {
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
///
/// With [`Planning::OnDemand`] a draw not in `planned` is assumed to pass: it is listed
/// unconfirmed, and whether it passes is found out only if an allocation takes it
/// ([`confirm_taken`]), which then samples the house again knowing the outcome.
pub fn sample_house(
    profile: &Profile,
    split: Split,
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    planning: Planning,
    known: Known,
) -> Result<HouseSpawns> {
    let mut plan = planner(profile.camera);
    sample_house_with(
        profile, split, world, renderer, scene, planning, known, &mut plan,
    )
}

/// The run's planner: [`plan_draw`] with camera `cam`.
fn planner(
    cam: CameraConfig,
) -> impl FnMut(&World, &mut Renderer, &GpuScene, u32, Pose) -> Result<Outcome> {
    move |w, r, gs, id, pose| plan_draw(w, r, gs, &cam, id, pose)
}

/// Plans one draw of a house: (world, renderer, scene, target, pose) → outcome. [`plan_draw`]
/// in a run; tests wrap it to make chosen draws fail.
pub type PlanFn<'a> =
    dyn FnMut(&World, &mut Renderer, &GpuScene, u32, Pose) -> Result<Outcome> + 'a;

/// [`sample_house`] planning its draws with `plan`.
#[allow(clippy::too_many_arguments)]
pub fn sample_house_with(
    profile: &Profile,
    split: Split,
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    planning: Planning,
    known: Known,
    plan: &mut PlanFn,
) -> Result<HouseSpawns> {
    let cam: &CameraConfig = &profile.camera;
    let sp = &profile.spawn;
    let house = &world.house;
    let want = sp.max_per_category_per_house as usize;
    let half = cam.hfov_deg / 2.0;
    let mut out = HouseSpawns {
        house_id: house.id.clone(),
        planned: known.planned,
        measured: known.measured,
        ..Default::default()
    };
    let mut known = out.known();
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
            let stats = match batch
                .iter()
                .map(|d| out.measured.get(&draw_key(d.object_id, &d.pose)).copied())
                .collect::<Option<Vec<_>>>()
            {
                Some(stats) => stats,
                None => {
                    let stats = stats_per_target(renderer, scene, cam, &batch)?;
                    for (d, m) in batch.iter().zip(&stats) {
                        out.measured.insert(draw_key(d.object_id, &d.pose), *m);
                    }
                    stats
                }
            };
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
                } else if let Some(s) = decide(
                    world, renderer, scene, plan, c, seen, &mut out, &mut known, planning,
                )? {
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
                if let Some(s) = decide(
                    world, renderer, scene, plan, c, seen, &mut out, &mut known, planning,
                )? {
                    pools.accepted[k].push(s);
                }
            }
            out.rejections.unneeded += left as u64;
        }
        out.candidates.insert(c, pools.into_candidates(want));
    }
    Ok(out)
}

/// Plans a draw's shortest path and, when the path ends within T, checks that its last frame
/// shows some of the target.
pub fn plan_draw(
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    cam: &CameraConfig,
    object_id: u32,
    pose: Pose,
) -> Result<Outcome> {
    let goal = world.goal(object_id)?;
    let Ok(path) = world.plan(pose, &goal) else {
        return Ok(Outcome::Unreachable);
    };
    if path.len() <= world.steps() {
        let traj = world.trajectory(pose, &path);
        let end = traj.poses.last().copied().unwrap_or(pose);
        let m = renderer.target_stats_batch(scene, cam, &[end], object_id)?;
        if m.first().is_none_or(|m| m.visible_area == 0) {
            return Ok(Outcome::HiddenAtGoal);
        }
    }
    Ok(Outcome::Path(path))
}

/// A visible draw a class has room for: its outcome (planned now when `planning` is eager and
/// it is not known yet, recorded in `out.planned`), as a candidate, or None (counted in
/// `out.rejections`). Unknown with on-demand planning: an unconfirmed candidate.
#[allow(clippy::too_many_arguments)]
fn decide(
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    plan: &mut PlanFn,
    category: Category,
    seen: Seen,
    out: &mut HouseSpawns,
    known: &mut HashMap<DrawKey, Outcome>,
    planning: Planning,
) -> Result<Option<Candidate>> {
    let key = draw_key(seen.object_id, &seen.pose);
    if !known.contains_key(&key) && planning == Planning::Eager {
        let outcome = plan(world, renderer, scene, seen.object_id, seen.pose)?;
        out.planned.push(Planned {
            object_id: seen.object_id,
            pose: seen.pose,
            outcome: outcome.clone(),
        });
        known.insert(key, outcome);
    }
    let (path, confirmed) = match known.get(&key) {
        Some(Outcome::Unreachable) => {
            out.rejections.unreachable += 1;
            return Ok(None);
        }
        Some(Outcome::HiddenAtGoal) => {
            out.rejections.hidden_at_goal += 1;
            return Ok(None);
        }
        Some(Outcome::Path(p)) => (p.clone(), true),
        None => (Vec::new(), false),
    };
    let goal = world.goal(seen.object_id)?;
    let spawn = Spawn {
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
    };
    Ok(Some(Candidate { spawn, confirmed }))
}

/// Plans the unconfirmed candidates among the first `take[c]` of each category of `hs` (the
/// allocation's picks). When all pass they are confirmed in place; when one fails, the house is
/// sampled again knowing every outcome found so far, so its lists become what planning every
/// draw would have made of them (`docs/generate.md`, "Planning on demand"). Returns whether
/// anything was planned.
pub fn confirm_taken(
    profile: &Profile,
    split: Split,
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    hs: &mut HouseSpawns,
    take: &BTreeMap<Category, usize>,
) -> Result<bool> {
    let mut plan = planner(profile.camera);
    confirm_taken_with(profile, split, world, renderer, scene, hs, take, &mut plan)
}

/// [`confirm_taken`] planning with `plan`.
#[allow(clippy::too_many_arguments)]
pub fn confirm_taken_with(
    profile: &Profile,
    split: Split,
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    hs: &mut HouseSpawns,
    take: &BTreeMap<Category, usize>,
    plan: &mut PlanFn,
) -> Result<bool> {
    let mut failed = false;
    let mut planned_any = false;
    let known = hs.known();
    for (c, cands) in hs.candidates.iter_mut() {
        let n = take.get(c).copied().unwrap_or(0);
        for cand in cands.iter_mut().take(n).filter(|x| !x.confirmed) {
            let s = &mut cand.spawn;
            // A draw is planned once (a list built without its outcome still lists it).
            let outcome = match known.get(&draw_key(s.object_id, &s.pose)) {
                Some(o) => o.clone(),
                None => {
                    let o = plan(world, renderer, scene, s.object_id, s.pose)?;
                    planned_any = true;
                    hs.planned.push(Planned {
                        object_id: s.object_id,
                        pose: s.pose,
                        outcome: o.clone(),
                    });
                    o
                }
            };
            match outcome {
                Outcome::Path(p) => {
                    s.shortest_path = p;
                    cand.confirmed = true;
                }
                Outcome::Unreachable | Outcome::HiddenAtGoal => failed = true,
            }
        }
    }
    if failed {
        let known = Known {
            planned: std::mem::take(&mut hs.planned),
            measured: std::mem::take(&mut hs.measured),
        };
        *hs = sample_house_with(
            profile,
            split,
            world,
            renderer,
            scene,
            Planning::OnDemand,
            known,
            plan,
        )?;
    }
    Ok(planned_any)
}

/// The picks of an allocation: per house, candidates taken per category.
pub type Take = BTreeMap<Category, usize>;

/// Plans on demand until every candidate an allocation of `plans` takes is confirmed: allocate,
/// hand the houses with unconfirmed picks, with their indices, to `confirm` (which calls [`confirm_taken`] on each,
/// in parallel in a run), and again while a failed pick moved a house's lists. The allocation
/// then is the one planning every draw would have given: a house's first n candidates are the
/// same once they all pass, and its count can only have shrunk to no fewer than n
/// (`docs/generate.md`, "Planning on demand"). Returns the rounds that handed houses over.
pub fn settle(
    plans: &mut [HouseSpawns],
    allocation: impl Fn(&[HouseSpawns]) -> Result<Vec<Take>>,
    mut confirm: impl FnMut(Vec<(usize, &mut HouseSpawns, &Take)>) -> Result<()>,
) -> Result<usize> {
    let mut rounds = 0;
    let mut before: usize = plans.iter().map(|h| h.planned.len()).sum();
    loop {
        let take = allocation(plans)?;
        let work: Vec<(usize, &mut HouseSpawns, &Take)> = plans
            .iter_mut()
            .zip(&take)
            .enumerate()
            .filter(|(_, (h, t))| h.taken(t).any(|(_, _, x)| !x.confirmed))
            .map(|(i, (h, t))| (i, h, t))
            .collect();
        if work.is_empty() {
            return Ok(rounds);
        }
        rounds += 1;
        confirm(work)?;
        // Each round plans at least one pick, and a house has finitely many draws: a round that
        // planned nothing would repeat forever.
        let now: usize = plans.iter().map(|h| h.planned.len()).sum();
        if now == before {
            return Err(crate::error::Error::invalid(
                "plan",
                "planning on demand made no progress".to_string(),
            ));
        }
        before = now;
    }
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
                        pools.accepted[k].push(Candidate {
                            spawn: s,
                            confirmed: true,
                        });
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
                let fast = sample_house(
                    &p,
                    split,
                    &world,
                    &mut r,
                    &gs,
                    Planning::Eager,
                    Known::default(),
                )
                .expect("sample");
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
                            .filter(|s| s.spawn.visibility < p.spawn.hard_below)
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

    /// Planning on demand picks exactly what planning every draw picks — the same spawns, paths
    /// and instance numbers — when planning fails often: over four ci houses whose planner is
    /// made to call every draw with a pose hash ≡ 0 mod 4 unreachable, with one category's quota
    /// taking every candidate there is (houses used up) and the others about half.
    #[test]
    fn planning_on_demand_picks_what_planning_every_draw_picks() {
        let p = Profile::resolve("ci", &manifests()).expect("ci profile");
        let (lists, mut r) = houses_and_renderer();
        let cam = p.camera;
        let split = Split::Train;
        let planned = std::cell::Cell::new(0usize);
        let mut plan = |w: &World, r: &mut Renderer, gs: &GpuScene, id: u32, pose: Pose| {
            planned.set(planned.get() + 1);
            let h = (pose.x.to_bits() ^ pose.z.to_bits().rotate_left(7)).wrapping_mul(0x9e37_79b9);
            if (h >> 28) % 4 == 0 {
                return Ok(Outcome::Unreachable);
            }
            plan_draw(w, r, gs, &cam, id, pose)
        };
        let houses: Vec<(World, GpuScene)> = lists.splits[&split]
            .iter()
            .take(4)
            .map(|id| {
                let world = World::generate(&p, id).expect("house");
                let gs = r
                    .upload(&crate::house::build_scene(&world.house))
                    .expect("upload");
                (world, gs)
            })
            .collect();
        let sample = |r: &mut Renderer, planning, plan: &mut PlanFn| -> Vec<HouseSpawns> {
            houses
                .iter()
                .map(|(w, gs)| {
                    sample_house_with(&p, split, w, r, gs, planning, Known::default(), plan)
                        .expect("sample")
                })
                .collect()
        };
        let eager = sample(&mut r, Planning::Eager, &mut plan);
        let planned_eagerly = planned.replace(0);
        let counts: Vec<BTreeMap<Category, usize>> =
            eager.iter().map(HouseSpawns::counts).collect();
        let quota: BTreeMap<Category, u32> = Category::ALL
            .iter()
            .enumerate()
            .map(|(k, &c)| {
                let all: usize = counts.iter().map(|m| m[&c]).sum();
                (c, if k == 0 { all } else { all.div_ceil(2) } as u32)
            })
            .collect();
        let alloc = |plans: &[HouseSpawns]| -> Result<Vec<Take>> {
            let counts: Vec<_> = plans.iter().map(HouseSpawns::counts).collect();
            Ok(allocate(&counts, &quota).expect("quota within the candidates"))
        };
        let picks = |plans: &[HouseSpawns]| -> Vec<Vec<Candidate>> {
            let take = alloc(plans).expect("allocation");
            plans
                .iter()
                .zip(&take)
                .map(|(h, t)| h.taken(t).map(|(_, _, x)| x.clone()).collect())
                .collect()
        };
        let mut lazy = sample(&mut r, Planning::OnDemand, &mut plan);
        let rounds = settle(&mut lazy, alloc, |work| {
            for (i, hs, t) in work {
                let (w, gs) = &houses[i];
                confirm_taken_with(&p, split, w, &mut r, gs, hs, t, &mut plan)?;
            }
            Ok(())
        })
        .expect("settle");
        let planned_on_demand = planned.get();
        let (a, b) = (picks(&eager), picks(&lazy));
        assert!(b.iter().flatten().all(|c| c.confirmed));
        assert_eq!(a, b, "the picks differ");
        let failed: u64 = lazy.iter().map(|h| h.rejections.unreachable).sum();
        eprintln!(
            "{} picks; planned {planned_eagerly} draws eagerly, {planned_on_demand} on demand in \
             {rounds} rounds ({failed} failed)",
            a.iter().flatten().count()
        );
        assert!(rounds >= 2 && failed > 0, "no failing pick exercised");
        assert!(planned_on_demand < planned_eagerly);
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
