//! Rollout recording: an episode's full shard record rendered along given actions, on the
//! env's workers (what `evr rollout` writes).
use super::VecEnv;
use crate::Result;
use evr_core::actions::Action;
use evr_core::shards::{EpisodeRecord, InstanceRecord, PathKind};
use evr_generator::episode::{EpisodeSpec, render_episode};

impl VecEnv {
    /// Renders each episode's full record (frames, masks, boxes, poses, collisions, distances)
    /// along `actions[i]` from its spawn, as the generator stores episodes, on the workers'
    /// devices. Path kind `active`, index 0.
    pub fn render_records(
        &mut self,
        instances: &[InstanceRecord],
        actions: &[Vec<Action>],
    ) -> Result<Vec<EpisodeRecord>> {
        let shards = self.opts.profile.shards;
        let mut out = Vec::with_capacity(instances.len());
        for (i, (inst, acts)) in instances.iter().zip(actions).enumerate() {
            let world = self.world(&inst.house_id)?;
            let k = i % self.workers.len();
            let w = &mut self.workers[k];
            w.ensure_scene(&world)?;
            let spec = EpisodeSpec {
                instance_id: &inst.instance_id,
                split: inst.split,
                object_id: inst.object_id,
                start: inst.spawn,
                kind: PathKind::Active,
                index: 0,
                actions: acts,
            };
            out.push(render_episode(
                &world,
                &mut w.renderer,
                &w.scenes[&world.house.id],
                &shards,
                &spec,
            )?);
        }
        Ok(out)
    }
}
