//! `evr bench flops`: what `evr reproduce` asks of a GPU, from the layer shapes. Each step's
//! perception frames (forward only, or forward and backward when it trains) times the model's
//! per-frame MACs ([`crate::model::flops`]), at an assumed sustained throughput: a projection
//! with its assumptions written out, not a measurement. Rendering (generation, stage 2's live
//! frames, rollouts) and data loading are not in it.
use crate::model::CLASSES;
use crate::model::config::ModelConfig;
use crate::model::flops::{FrameMacs, frame_macs, stage0_frame_macs};
use crate::policy::config::PolicyConfig;
use evr_core::categories::DenseClass;
use evr_core::dense::ViewsConfig;
use evr_core::profile::{Profile, Split};
use serde::Serialize;

/// A backward pass costs about twice the forward (the gradients of the inputs and of the
/// weights), so a training frame is three forward frames.
pub const TRAIN_FACTOR: f64 = 3.0;

/// One step of `evr reproduce` (one training seed).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepWork {
    /// The step, as `reproduce` names it.
    pub step: String,
    /// Frames through the perception with a backward pass.
    pub train_frames: f64,
    /// Frames through the perception forward only (validation, the frozen perception of
    /// stage 2, rollouts, predictions).
    pub forward_frames: f64,
    /// Floating-point operations, 10¹⁵.
    pub pflop: f64,
    /// Hours at the assumed throughput.
    pub hours: f64,
}

/// The projection of a whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Projection {
    /// Model config.
    pub config: String,
    /// Policy config.
    pub policy: String,
    /// Profile.
    pub profile: String,
    /// Forward MACs of one frame, by part.
    pub frame_macs: FrameMacs,
    /// Forward GFLOP of one frame (2 × MACs).
    pub frame_gflop: f64,
    /// The sustained throughput assumed, 10¹² FLOP/s.
    pub tflops: f64,
    /// The steps.
    pub steps: Vec<StepWork>,
    /// All steps, hours.
    pub hours: f64,
    /// What the numbers assume.
    pub assumptions: Vec<String>,
}

/// Projects `evr reproduce` of `profile` with `model` and `policy` (one seed, every training
/// run its maximum epochs) at `tflops` sustained; with `views` (and the model's
/// `training.stage0`), stage 0 first, on its own network's per-view cost.
pub fn project(
    model: &ModelConfig,
    policy: &PolicyConfig,
    profile: &Profile,
    views: Option<&ViewsConfig>,
    tflops: f64,
) -> Projection {
    let frame = frame_macs(model, CLASSES);
    let gflop = 2.0 * frame.total() / 1e9;
    let n = |s: Split| f64::from(profile.split(s).total());
    let (train, val, test) = (n(Split::Train), n(Split::Val), n(Split::Test));
    // A path runs T + 1 steps; PP trains and validates on frame 0 alone (the passive view),
    // and its T + 1-step predictions replicate frame 0 (PP*), counted with the tables.
    let t1 = (profile.nav.steps + 1) as f64;
    let e1 = model.training.stage1.epochs as f64;
    let e3 = model.training.stage3.epochs as f64;
    let pt = &policy.training;
    let val_rounds = (pt.updates / pt.val_every.max(1)) as f64 + 1.0;
    let random = f64::from(profile.split(Split::Test).random_paths);
    let work = [
        ("stage 1, passive (PP)", (train * e1, val * e1)),
        (
            "stage 1, shortest paths (SP)",
            (train * t1 * e1, val * t1 * e1),
        ),
        (
            "stage 2, the policy",
            // The updates' episodes, the validation rounds, the two reference policies.
            (
                0.0,
                (pt.updates as f64 * pt.envs as f64 + (val_rounds + 2.0) * val) * t1,
            ),
        ),
        (
            "rollouts (val, test, train)",
            (0.0, (train + val + test) * t1),
        ),
        (
            "stage 3, active paths (AP)",
            (train * t1 * e3, val * t1 * e3),
        ),
        // Eight tables: seven of one episode per test instance, SP/RP of `random` each.
        ("predictions (8 tables)", (0.0, (7.0 + random) * test * t1)),
    ];
    let step_work = |step: &str, train_frames: f64, forward_frames: f64, gflop: f64| {
        let pflop = (TRAIN_FACTOR * train_frames + forward_frames) * gflop / 1e6;
        StepWork {
            step: step.into(),
            train_frames,
            forward_frames,
            pflop,
            hours: pflop * 1e15 / (tflops * 1e12) / 3600.0,
        }
    };
    let stage0 = views.zip(model.training.stage0.as_ref()).map(|(v, s0)| {
        let houses = profile.split(Split::Train).houses;
        let holdout = v.holdout_houses.min(houses) as f64;
        let per = v.views_per_house as f64;
        let e0 = s0.epochs as f64;
        let gflop0 = 2.0 * stage0_frame_macs(model, DenseClass::COUNT as i64) / 1e9;
        let fit = (houses as f64 - holdout) * per;
        step_work(
            "stage 0, the backbone (views)",
            fit * e0,
            holdout * per * e0,
            gflop0,
        )
    });
    let steps: Vec<StepWork> = stage0
        .into_iter()
        .chain(
            work.iter()
                .map(|&(step, (tr, fw))| step_work(step, tr, fw, gflop)),
        )
        .collect();
    Projection {
        config: model.name.clone(),
        policy: policy.name.clone(),
        profile: profile.name.clone(),
        frame_macs: frame,
        frame_gflop: gflop,
        tflops,
        hours: steps.iter().map(|s| s.hours).sum(),
        steps,
        assumptions: vec![
            "MACs of every convolution and linear layer from the layer shapes (fvcore's count; \
             BatchNorm, activations, RoIAlign and the GRU's gate arithmetic left out)"
                .into(),
            format!("a training frame costs {TRAIN_FACTOR}× a forward frame; nothing frozen"),
            "every training run takes its config's maximum epochs (early stopping only shortens)"
                .into(),
            "one training seed; the policy's own network (a few hundred MMACs per frame) and \
             rendering, decoding and data loading are not counted"
                .into(),
            format!("{tflops} TFLOP/s sustained for the whole run"),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn the_paper_projection_adds_up_and_scales_with_the_throughput() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let model = ModelConfig::load(root.join("manifests/models/paper.json")).unwrap();
        let policy = PolicyConfig::load(root.join("manifests/policies/paper.json")).unwrap();
        let profile = Profile::resolve("paper", &root.join("manifests")).unwrap();
        let p = project(&model, &policy, &profile, None, 100.0);
        assert_eq!(p.steps.len(), 6);
        // SP: 8,940 train instances × 11 frames × 12 epochs, three forward frames each.
        let sp = &p.steps[1];
        assert_eq!(sp.train_frames, 8940.0 * 11.0 * 12.0);
        // PP: frame 0 alone.
        assert_eq!(p.steps[0].train_frames, 8940.0 * 12.0);
        assert_eq!(p.steps[0].forward_frames, 1113.0 * 12.0);
        let want = (3.0 * sp.train_frames + sp.forward_frames) * p.frame_gflop / 1e6;
        assert!((sp.pflop - want).abs() < 1e-9 * want);
        let sum: f64 = p.steps.iter().map(|s| s.hours).sum();
        assert!((p.hours - sum).abs() < 1e-9);
        let twice = project(&model, &policy, &profile, None, 200.0);
        assert!((twice.hours * 2.0 - p.hours).abs() < 1e-9 * p.hours);
    }

    #[test]
    fn stage0_is_counted_first_with_its_views_and_epochs() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let model = ModelConfig::load(root.join("manifests/models/ci.json")).unwrap();
        let policy = PolicyConfig::load(root.join("manifests/policies/ci.json")).unwrap();
        let profile = Profile::resolve("ci", &root.join("manifests")).unwrap();
        let views = ViewsConfig::load(&root.join("manifests/views/ci.json")).unwrap();
        let p = project(&model, &policy, &profile, Some(&views), 100.0);
        assert_eq!(p.steps.len(), 7);
        let s0 = &p.steps[0];
        assert!(s0.step.starts_with("stage 0"));
        let e0 = model.training.stage0.as_ref().unwrap().epochs as f64;
        let fit = (40 - views.holdout_houses) as f64 * views.views_per_house as f64;
        assert_eq!(s0.train_frames, fit * e0);
        assert!(s0.pflop > 0.0);
        let without = project(&model, &policy, &profile, None, 100.0);
        assert!((p.hours - without.hours - s0.hours).abs() < 1e-9 * p.hours);
    }
}
