//! One episode rendered into its shard record: the start pose followed along a T-step path,
//! frames I_0 … I_T with the target's visible and amodal masks. Used by dataset generation,
//! `evr render` and policy rollouts (path kind `active`), so the three store identical rows.
use crate::error::{Error, Result};
use crate::render::{GpuScene, Renderer};
use crate::world::World;
use evr_core::actions::Action;
use evr_core::pose::Pose;
use evr_core::profile::{ShardConfig, Split};
use evr_core::shards::codec;
use evr_core::shards::schema::{EpisodeRecord, FrameImage, PathKind};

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
    let traj = world.trajectory(spec.start, spec.actions);
    let obj = world.object(spec.object_id)?;
    let cam = &world.camera;
    let poses = traj.poses.clone();
    renderer.with_frames(scene, cam, &poses, spec.object_id, |frames| {
        encode_episode(world, shards, spec, traj, obj.center, frames)
    })?
}

/// The shard record of `spec`'s rendered `frames`.
fn encode_episode(
    world: &World,
    shards: &ShardConfig,
    spec: &EpisodeSpec,
    traj: crate::world::Trajectory,
    target_centre: [f32; 2],
    frames: &[crate::render::Frame],
) -> Result<EpisodeRecord> {
    let episode_id = spec.episode_id();
    let ext = codec::extension(shards.image_format);
    let n = frames.len();
    let mut rec = EpisodeRecord {
        episode_id,
        instance_id: spec.instance_id.to_string(),
        split: spec.split,
        house_id: world.house.id.clone(),
        path_kind: spec.kind,
        path_index: spec.index,
        frames: Vec::with_capacity(n),
        distance_m: traj
            .poses
            .iter()
            .map(|q| q.dist_to(target_centre[0], target_centre[1]))
            .collect(),
        poses: traj.poses,
        actions: traj.actions.iter().map(|a| a.index()).collect(),
        collided: traj.collided,
        visible_mask: Vec::with_capacity(n),
        amodal_mask: Vec::with_capacity(n),
        visible_box: Vec::with_capacity(n),
        amodal_box: Vec::with_capacity(n),
        visibility: Vec::with_capacity(n),
    };
    for (i, f) in frames.iter().enumerate() {
        let bytes = codec::encode_rgb(
            &f.rgb,
            f.width,
            f.height,
            shards.image_format,
            shards.jpeg_quality,
        )?;
        rec.frames.push(FrameImage {
            bytes,
            path: Some(format!("{}/{i:02}.{ext}", rec.episode_id)),
        });
        let m = f
            .target
            .as_ref()
            .ok_or_else(|| Error::Render("frame without target masks".into()))?;
        rec.visible_mask.push(m.visible.to_rle()?);
        rec.amodal_mask.push(m.amodal.to_rle()?);
        rec.visible_box.push(m.visible_box.unwrap_or_default());
        rec.amodal_box.push(m.amodal_box.unwrap_or_default());
        rec.visibility.push(m.visibility);
    }
    Ok(rec)
}
