//! One episode rendered into its shard record: the start pose followed along a T-step path,
//! frames I_0 … I_T with the target's visible and amodal masks. Used by dataset generation,
//! `evr render` and policy rollouts (path kind `active`), so the three store identical rows.
use crate::error::{Error, Result};
use crate::render::{Frame, GpuScene, Renderer};
use crate::world::{Trajectory, World};
use evr_core::actions::Action;
use evr_core::bbox::PixelBox;
use evr_core::pose::Pose;
use evr_core::profile::{ShardConfig, Split};
use evr_core::shards::codec;
use evr_core::shards::rle::Rle;
use evr_core::shards::schema::{EpisodeRecord, FrameImage, PathKind};
use std::collections::HashMap;

/// What to render: an instance's start, its target and the path taken.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeSpec<'a> {
    /// `split/house/category/NN`.
    pub instance_id: &'a str,
    /// The instance's split.
    pub split: Split,
    /// Target instance id in the house.
    pub object_id: u32,
    /// Start pose p_0.
    pub start: Pose,
    /// Shortest, random or the policy's path.
    pub kind: PathKind,
    /// Index among the instance's paths of this kind.
    pub index: u32,
    /// The path (padded or cut to T by [`World::trajectory`]).
    pub actions: &'a [Action],
}

impl EpisodeSpec<'_> {
    /// `instance_id/kind-index`.
    pub fn episode_id(&self) -> String {
        format!("{}/{}-{}", self.instance_id, self.kind.name(), self.index)
    }
}

/// Renders the T+1 frames of `spec` in `world` (uploaded as `scene`) and encodes them with the
/// profile's image settings.
pub fn render_episode(
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    shards: &ShardConfig,
    spec: &EpisodeSpec,
) -> Result<EpisodeRecord> {
    let mut v = render_episodes(world, renderer, scene, shards, std::slice::from_ref(spec))?;
    v.records
        .pop()
        .ok_or_else(|| Error::Render("no episode rendered".into()))
}

/// Episodes rendered together, and how many frames that took.
#[derive(Debug)]
pub struct Episodes {
    /// One record per spec, in the specs' order.
    pub records: Vec<EpisodeRecord>,
    /// Distinct (target, pose) frames rendered and encoded for them.
    pub frames_drawn: usize,
}

/// Renders and encodes several episodes of one house, each distinct (target, pose) once.
///
/// A frame is a function of the house, the pose and the target alone (the renderer keeps
/// nothing between frames), so an instance's paths share their start frame and every pose they
/// revisit (a turn and its undo, a blocked move, the padding's alternating turns): in the `ci`
/// test split, with five random paths per instance, a third of the frames repeat one already
/// rendered. Poses are matched by their exact bits, so the records are the same bytes as
/// rendering every episode on its own.
pub fn render_episodes(
    world: &World,
    renderer: &mut Renderer,
    scene: &GpuScene,
    shards: &ShardConfig,
    specs: &[EpisodeSpec],
) -> Result<Episodes> {
    let cam = &world.camera;
    let trajs: Vec<_> = specs
        .iter()
        .map(|s| world.trajectory(s.start, s.actions))
        .collect();
    // The distinct (target, pose) pairs in first-seen order, and each frame's index among them.
    let mut index: HashMap<(u32, [u32; 3]), usize> = HashMap::new();
    let mut unique: Vec<(u32, Pose)> = Vec::new();
    let slots: Vec<Vec<usize>> = specs
        .iter()
        .zip(&trajs)
        .map(|(s, t)| {
            t.poses
                .iter()
                .map(|q| {
                    *index.entry((s.object_id, q.bits())).or_insert_with(|| {
                        unique.push((s.object_id, *q));
                        unique.len() - 1
                    })
                })
                .collect()
        })
        .collect();
    // Render in runs of one target, at most an episode's length at a time: the renderer keeps
    // a call's frames (7 MB each at paper size) for the next call.
    let chunk = trajs
        .iter()
        .map(|t| t.poses.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let mut encoded: Vec<EncodedFrame> = Vec::with_capacity(unique.len());
    for run in unique.chunk_by(|a, b| a.0 == b.0) {
        let target = run[0].0;
        for part in run.chunks(chunk) {
            let poses: Vec<Pose> = part.iter().map(|&(_, q)| q).collect();
            let frames = renderer.with_frames(scene, cam, &poses, target, |frames| {
                frames
                    .iter()
                    .map(|f| EncodedFrame::new(shards, f))
                    .collect::<Result<Vec<_>>>()
            })??;
            encoded.extend(frames);
        }
    }
    let records = specs
        .iter()
        .zip(trajs)
        .zip(&slots)
        .map(|((spec, traj), slots)| {
            let centre = world.object(spec.object_id)?.center;
            Ok(episode_record(
                world, shards, spec, traj, centre, slots, &encoded,
            ))
        })
        .collect::<Result<_>>()?;
    Ok(Episodes {
        records,
        frames_drawn: encoded.len(),
    })
}

/// One frame as a record stores it.
struct EncodedFrame {
    bytes: Vec<u8>,
    visible: Rle,
    amodal: Rle,
    visible_box: PixelBox,
    amodal_box: PixelBox,
    visibility: f32,
}

impl EncodedFrame {
    fn new(shards: &ShardConfig, f: &Frame) -> Result<EncodedFrame> {
        let bytes = codec::encode_rgb(
            &f.rgb,
            f.width,
            f.height,
            shards.image_format,
            shards.jpeg_quality,
        )?;
        let m = f
            .target
            .as_ref()
            .ok_or_else(|| Error::Render("frame without target masks".into()))?;
        Ok(EncodedFrame {
            bytes,
            visible: m.visible.to_rle()?,
            amodal: m.amodal.to_rle()?,
            visible_box: m.visible_box.unwrap_or_default(),
            amodal_box: m.amodal_box.unwrap_or_default(),
            visibility: m.visibility,
        })
    }
}

/// The shard record of `spec`, whose frame `i` is `encoded[slots[i]]`.
fn episode_record(
    world: &World,
    shards: &ShardConfig,
    spec: &EpisodeSpec,
    traj: Trajectory,
    target_centre: [f32; 2],
    slots: &[usize],
    encoded: &[EncodedFrame],
) -> EpisodeRecord {
    let episode_id = spec.episode_id();
    let ext = codec::extension(shards.image_format);
    let frames: Vec<&EncodedFrame> = slots.iter().map(|&k| &encoded[k]).collect();
    EpisodeRecord {
        instance_id: spec.instance_id.to_string(),
        split: spec.split,
        house_id: world.house.id.clone(),
        path_kind: spec.kind,
        path_index: spec.index,
        frames: frames
            .iter()
            .enumerate()
            .map(|(i, f)| FrameImage {
                bytes: f.bytes.clone(),
                path: Some(format!("{episode_id}/{i:02}.{ext}")),
            })
            .collect(),
        distance_m: traj
            .poses
            .iter()
            .map(|q| q.dist_to(target_centre[0], target_centre[1]))
            .collect(),
        poses: traj.poses,
        actions: traj.actions.iter().map(|a| a.index()).collect(),
        collided: traj.collided,
        visible_mask: frames.iter().map(|f| f.visible.clone()).collect(),
        amodal_mask: frames.iter().map(|f| f.amodal.clone()).collect(),
        visible_box: frames.iter().map(|f| f.visible_box).collect(),
        amodal_box: frames.iter().map(|f| f.amodal_box).collect(),
        visibility: frames.iter().map(|f| f.visibility).collect(),
        episode_id,
    }
}
