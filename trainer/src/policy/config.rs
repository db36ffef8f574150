//! Policy and stage-2 configuration (`manifests/policies/*.json`), typed and validated like the
//! perception's: every field required, unknown fields rejected, errors name file and field.
use crate::model::config::InputConfig;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The policy network, the reward and the REINFORCE settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyConfig {
    /// Short name (`paper`, `ci`, `quick`, `fixture`).
    pub name: String,
    /// Free text: what the config is for.
    pub description: String,
    /// Size [I^b, I_0, I_t] are resized to (the paper: 320×384).
    pub input: InputConfig,
    /// Output channels of the four {conv, BatchNorm, ReLU, 2×2 max-pool} blocks.
    pub channels: [i64; 4],
    /// Convolution kernel (the paper: 5, no padding).
    pub kernel: i64,
    /// Width of the embedding of a_{t−1}.
    pub action_embedding: i64,
    /// Hidden units of the one-layer GRU.
    pub gru_hidden: i64,
    /// The reward r_t = class·Acc_t + box·IoU^box_t + mask·IoU^mask_t.
    pub reward: RewardWeights,
    /// Stage-2 settings.
    pub training: ReinforceConfig,
}

/// The reward's weights: one type for the policy's config, its environment and the
/// evaluator's return on test.
pub use evr_core::score::RewardWeights;

/// What REINFORCE subtracts from the return to reduce its variance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Baseline {
    /// Nothing (plain REINFORCE).
    None,
    /// The mean return of the update's episodes at the same step.
    BatchMean,
    /// An exponential moving average of the return per step, over updates.
    Ema,
    /// The mean return, at the same step, of the other samples of the same instance in the
    /// update (needs `samples_per_instance` ≥ 2; Kool et al. 2019, "Buy 4 REINFORCE samples,
    /// get a baseline for free"): it removes the instance's own level from the advantage.
    LeaveOneOut,
}

/// REINFORCE with RMSProp (paper §4.2: lr 0.00004, eps 0.00005, T = 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReinforceConfig {
    /// Learning rate.
    pub lr: f64,
    /// RMSProp smoothing α.
    pub alpha: f64,
    /// RMSProp ε.
    pub eps: f64,
    /// Episodes stepped together per update (the vector of environments).
    pub envs: usize,
    /// Episodes played per training instance in an update (`envs` / this many instances each);
    /// 1 for one episode each.
    pub samples_per_instance: usize,
    /// Policy updates in all.
    pub updates: u64,
    /// Variance-reducing baseline.
    pub baseline: Baseline,
    /// Decay of the `ema` baseline (weight of the old value).
    pub baseline_decay: f64,
    /// Weight β of the entropy bonus (0: none).
    pub entropy: f64,
    /// Global gradient-norm bound (0: no clipping).
    pub grad_clip_norm: f64,
    /// Evaluate the greedy policy on val every this many updates.
    pub val_every: u64,
}

impl PolicyConfig {
    /// Reads and validates a config file; errors name the file and the field.
    pub fn load(path: impl AsRef<Path>) -> Result<PolicyConfig> {
        let path = path.as_ref();
        let err = |message: String| Error::Config {
            path: path.into(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        Self::from_json(&text).map_err(err)
    }

    /// Parses and validates JSON text; the error is one line naming the field.
    pub fn from_json(text: &str) -> std::result::Result<PolicyConfig, String> {
        let cfg: PolicyConfig = serde_json::from_str(text).map_err(|e| e.to_string())?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks value ranges; returns `field: why` on the first bad one.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let bad = |f: &str, m: String| Err(format!("field `{f}`: {m}"));
        if self.kernel < 1 || self.kernel % 2 == 0 {
            return bad(
                "kernel",
                format!("{} is not a positive odd size", self.kernel),
            );
        }
        if self.channels.iter().any(|&c| c < 1) {
            return bad("channels", format!("{:?} must be positive", self.channels));
        }
        if self.feature_size().is_none() {
            return bad(
                "input",
                format!(
                    "{}x{} is too small for four {k}x{k} unpadded convs with 2x2 pooling",
                    self.input.height,
                    self.input.width,
                    k = self.kernel
                ),
            );
        }
        if self.action_embedding < 1 || self.gru_hidden < 1 {
            return bad("gru_hidden", "widths must be positive".into());
        }
        let t = &self.training;
        if !(t.lr > 0.0 && t.lr.is_finite()) {
            return bad("training.lr", format!("{} must be positive", t.lr));
        }
        if !(0.0..1.0).contains(&t.alpha) {
            return bad("training.alpha", format!("{} is not in [0, 1)", t.alpha));
        }
        if t.eps <= 0.0 {
            return bad("training.eps", format!("{} must be positive", t.eps));
        }
        if t.envs == 0 || t.updates == 0 || t.val_every == 0 {
            return bad(
                "training",
                "envs, updates and val_every must be positive".into(),
            );
        }
        if t.samples_per_instance == 0 || t.envs % t.samples_per_instance != 0 {
            return bad(
                "training.samples_per_instance",
                format!(
                    "{} must be positive and divide envs ({})",
                    t.samples_per_instance, t.envs
                ),
            );
        }
        if t.baseline == Baseline::LeaveOneOut && t.samples_per_instance < 2 {
            return bad(
                "training.baseline",
                "leave_one_out needs samples_per_instance ≥ 2".into(),
            );
        }
        if !(0.0..1.0).contains(&t.baseline_decay) {
            return bad(
                "training.baseline_decay",
                format!("{} is not in [0, 1)", t.baseline_decay),
            );
        }
        if t.entropy < 0.0 || t.grad_clip_norm < 0.0 {
            return bad(
                "training.entropy",
                "entropy and grad_clip_norm must be ≥ 0".into(),
            );
        }
        Ok(())
    }

    /// (channels, height, width) of the last block's output; None when the input is too small.
    pub fn feature_size(&self) -> Option<(i64, i64, i64)> {
        let (mut h, mut w) = (self.input.height, self.input.width);
        for _ in 0..4 {
            h = (h - self.kernel + 1) / 2;
            w = (w - self.kernel + 1) / 2;
            if h < 1 || w < 1 {
                return None;
            }
        }
        Some((self.channels[3], h, w))
    }
}

/// The fixture policy config (`manifests/policies/fixture.json`), for unit tests.
#[cfg(test)]
pub(crate) fn fixture() -> PolicyConfig {
    PolicyConfig::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests/policies/fixture.json"),
    )
    .expect("manifests/policies/fixture.json loads")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifests() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests/policies")
    }

    #[test]
    fn every_manifest_config_loads_and_the_paper_one_is_the_papers() {
        for name in ["paper", "paper-smoke", "ci", "quick", "fixture"] {
            let c = PolicyConfig::load(manifests().join(format!("{name}.json"))).unwrap();
            assert_eq!(c.name, name);
        }
        let p = PolicyConfig::load(manifests().join("paper.json")).unwrap();
        // The smoke run's policy is the paper's; only the lengths differ.
        let mut smoke = PolicyConfig::load(manifests().join("paper-smoke.json")).unwrap();
        (smoke.name, smoke.description) = (p.name.clone(), p.description.clone());
        let t = &mut smoke.training;
        (t.envs, t.updates, t.val_every) =
            (p.training.envs, p.training.updates, p.training.val_every);
        assert_eq!(smoke, p);
        assert_eq!((p.input.height, p.input.width), (320, 384));
        // EQA's MultitaskCNN: 32 × 16 × 20 = 10240 features.
        assert_eq!(p.feature_size(), Some((32, 16, 20)));
        assert_eq!((p.training.lr, p.training.eps), (4e-5, 5e-5));
        assert_eq!(
            (p.reward.class, p.reward.box_iou, p.reward.mask_iou),
            (0.1, 10.0, 20.0)
        );
    }

    #[test]
    fn bad_fields_are_named() {
        let text = std::fs::read_to_string(manifests().join("fixture.json")).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["input"]["height"] = 40.into();
        let e = PolicyConfig::from_json(&v.to_string()).unwrap_err();
        assert!(e.contains("`input`"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["training"]["lr_typo"] = 1.into();
        let e = PolicyConfig::from_json(&v.to_string()).unwrap_err();
        assert!(e.contains("lr_typo"), "{e}");
        // Samples per instance must divide envs (8); leave-one-out needs two or more.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["training"]["samples_per_instance"] = 3.into();
        let e = PolicyConfig::from_json(&v.to_string()).unwrap_err();
        assert!(e.contains("samples_per_instance"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["training"]["baseline"] = "leave_one_out".into();
        v["training"]["samples_per_instance"] = 1.into();
        let e = PolicyConfig::from_json(&v.to_string()).unwrap_err();
        assert!(e.contains("leave_one_out"), "{e}");
        v["training"]["samples_per_instance"] = 4.into();
        assert!(PolicyConfig::from_json(&v.to_string()).is_ok());
    }
}
