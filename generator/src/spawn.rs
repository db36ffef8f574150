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
use crate::render::{GpuScene, Renderer, TargetMasks};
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
}

impl Rejections {
    /// Adds another count.
    pub fn add(&mut self, o: &Rejections) {
        self.no_free_pose += o.no_free_pose;
        self.low_visibility += o.low_visibility;
        self.unreachable += o.unreachable;
        self.hidden_at_goal += o.hidden_at_goal;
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

/// A drawn pose with its wanted difficulty.
struct Draw {
    object_id: u32,
    pose: Pose,
    wants_hard: bool,
}

/// Accepted candidates of one category, by difficulty, plus the ones that came out the other
/// way than wanted (used only when a class runs short).
#[derive(Default)]
struct Pools {
    hard: Vec<Spawn>,
    easy: Vec<Spawn>,
}

impl Pools {
    fn done(&self, want: usize) -> bool {
        self.hard.len() >= want.div_ceil(2) && self.easy.len() >= want / 2
    }
    /// Interleaves hard and easy (hard first), then whatever is left of the longer pool.
    fn into_candidates(self, want: usize) -> Vec<Spawn> {
        let (mut h, mut e) = (self.hard.into_iter(), self.easy.into_iter());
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
            // A batch of draws, rendered together; accepted in draw order.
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
                        wants_hard,
                    }),
                    None => out.rejections.no_free_pose += 1,
                }
            }
            let masks = masks_per_target(renderer, scene, cam, &batch, |d| d.pose)?;
            // Candidates that pass visibility and planning; their goal frames are checked next.
            let mut planned = Vec::new();
            for (d, m) in batch.into_iter().zip(masks) {
                let (Some(vb), Some(ab)) = (m.visible_box, m.amodal_box) else {
                    out.rejections.low_visibility += 1;
                    continue;
                };
                if m.visibility < sp.min_visibility {
                    out.rejections.low_visibility += 1;
                    continue;
                }
                let is_hard = Difficulty::of(m.visibility, sp.hard_below) == Difficulty::Hard;
                let pool = if is_hard { &pools.hard } else { &pools.easy };
                if pool.len() >= want {
                    continue; // this class is full; no need to plan
                }
                let goal = world.goal(d.object_id)?;
                let path = match world.plan(d.pose, &goal) {
                    Ok(p) => p,
                    Err(_) => {
                        out.rejections.unreachable += 1;
                        continue;
                    }
                };
                let end = (path.len() <= world.steps()).then(|| {
                    *world
                        .trajectory(d.pose, &path)
                        .poses
                        .last()
                        .unwrap_or(&d.pose)
                });
                planned.push((
                    d.wants_hard,
                    end,
                    Spawn {
                        house_id: house.id.clone(),
                        object_id: d.object_id,
                        category: c,
                        pose: d.pose,
                        distance_m: d.pose.dist_to(goal.center.0, goal.center.1),
                        visibility: m.visibility,
                        visible_area: m.visible_area,
                        amodal_area: m.amodal_area,
                        visible_box: vb,
                        amodal_box: ab,
                        shortest_path: path,
                    },
                ));
            }
            let ends: Vec<(u32, Pose)> = planned
                .iter()
                .filter_map(|(_, e, s)| e.map(|p| (s.object_id, p)))
                .collect();
            let end_masks = masks_per_target(renderer, scene, cam, &ends, |e| e.1)?;
            let mut end_vis = end_masks.into_iter().map(|m| m.visible_area);
            for (_, end, s) in planned {
                if end.is_some() && end_vis.next() == Some(0) {
                    out.rejections.hidden_at_goal += 1;
                    continue;
                }
                let pool = match s.difficulty(sp.hard_below) {
                    Difficulty::Hard => &mut pools.hard,
                    Difficulty::Easy => &mut pools.easy,
                };
                if pool.len() < want {
                    pool.push(s);
                }
            }
        }
        out.candidates.insert(c, pools.into_candidates(want));
    }
    Ok(out)
}

/// Target masks of many (object, pose) items, one render batch per target object, in item order.
fn masks_per_target<T>(
    renderer: &mut Renderer,
    scene: &GpuScene,
    cam: &CameraConfig,
    items: &[T],
    pose: impl Fn(&T) -> Pose,
) -> Result<Vec<TargetMasks>>
where
    T: HasObject,
{
    let mut out: Vec<Option<TargetMasks>> = vec![None; items.len()];
    let mut ids: Vec<u32> = items.iter().map(|i| i.object_id()).collect();
    ids.sort_unstable();
    ids.dedup();
    for id in ids {
        let idx: Vec<usize> = (0..items.len())
            .filter(|&i| items[i].object_id() == id)
            .collect();
        let poses: Vec<Pose> = idx.iter().map(|&i| pose(&items[i])).collect();
        for (i, m) in idx
            .into_iter()
            .zip(renderer.target_masks_batch(scene, cam, &poses, id)?)
        {
            out[i] = Some(m);
        }
    }
    out.into_iter()
        .map(|m| m.ok_or_else(|| crate::error::Error::Render("missing target mask".into())))
        .collect()
}

/// Something rendered for one target object.
trait HasObject {
    fn object_id(&self) -> u32;
}
impl HasObject for Draw {
    fn object_id(&self) -> u32 {
        self.object_id
    }
}
impl HasObject for (u32, Pose) {
    fn object_id(&self) -> u32 {
        self.0
    }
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
