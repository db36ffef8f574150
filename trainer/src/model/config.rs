//! Model and training configuration (`manifests/models/*.json`), typed and validated.
//!
//! Every field is required (no silent defaults) and unknown fields are rejected, so a typo in a
//! manifest is a one-line error naming the file and the field.
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole model description: architecture, loss and the stage-1 / stage-3 training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Short name (`paper`, `ci`, `quick`, `fixture`).
    pub name: String,
    /// Free text: what the config is for.
    pub description: String,
    /// ResNet trunk to C4.
    pub backbone: BackboneConfig,
    /// Size the frames are resized to before the backbone.
    pub input: InputConfig,
    /// The conv-GRU fusing C4 maps over steps.
    pub gru: GruConfig,
    /// RoIAlign of b_0 / the amodal box on the fused map.
    pub roi: RoiConfig,
    /// Amodal mask branch.
    pub mask: MaskConfig,
    /// Box regression encoding.
    pub box_coder: BoxCoderConfig,
    /// Loss weights.
    pub loss: LossConfig,
    /// Optimiser settings of the perception stages.
    pub training: TrainingConfig,
    /// How later frames enter the conv-GRU (default `paper`: as they are; `aligned`: warped
    /// into frame 0's pixel coordinates first, `model::align`).
    #[serde(default, skip_serializing_if = "FusionConfig::is_paper")]
    pub fusion: FusionConfig,
}

/// How the conv-GRU fuses the frames of a path (`docs/model.md`, "Aligned fusion").
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FusionConfig {
    /// The paper's: each frame's C4 map in its own pixel coordinates.
    #[default]
    Paper,
    /// Each frame's C4 map warped into frame 0's pixel coordinates by the homography of the
    /// fronto-parallel plane at the target's estimated depth, from the agent's motion since
    /// frame 0; a validity channel marks the cells frame t does not see.
    Aligned {
        /// The camera's horizontal field of view the model was trained for (the dataset's
        /// must match).
        hfov_deg: f64,
        /// The camera's height above the floor (the depth head's ground-contact cue).
        camera_height_m: f64,
        /// Weight of the depth head's loss (smooth-L1 on the log of the target's depth).
        depth_weight: f64,
        /// The fused map's resolution in C4 cells per side (1, the default: the C4 map's; 2:
        /// frames are sampled onto a twice finer grid of frame 0, so views shifted by a
        /// fraction of a cell fill in detail one C4 map does not hold).
        #[serde(default = "one_u32", skip_serializing_if = "is_one_u32")]
        upsample: u32,
    },
}

fn one_u32() -> u32 {
    1
}

fn is_one_u32(v: &u32) -> bool {
    *v == 1
}

impl FusionConfig {
    /// Whether this is the paper's fusion.
    pub fn is_paper(&self) -> bool {
        matches!(self, FusionConfig::Paper)
    }
}

/// Normalisation layers of the ResNet trunk and head.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormKind {
    /// Affine with fixed statistics (maskrcnn-benchmark FrozenBatchNorm2d): the right choice for
    /// pretrained weights, where per-GPU batches are too small to re-estimate statistics.
    FrozenBn,
    /// Ordinary BatchNorm (batch statistics in training, running ones at inference): needed when
    /// training from scratch, where an un-normalised deep ResNet does not train. Statistics are
    /// taken over all B·(T+1) frames of a batch, so "small batch" still means ≥ 11 images.
    BatchNorm,
}

/// ResNet trunk settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BackboneConfig {
    /// ResNet depth: 18, 34 (basic blocks) or 50 (bottlenecks).
    pub depth: u32,
    /// Width multiplier: stem channels are round(64·width).
    pub width: f64,
    /// maskrcnn-benchmark FREEZE_CONV_BODY_AT: 0 nothing, 1 stem, 2 stem+res2, 3 +res3, 4 +res4.
    pub freeze_at: u32,
    /// Normalisation layer kind.
    pub norm: NormKind,
}

/// Input frame size the caller resizes frames to (pixels).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputConfig {
    /// Frame height H.
    pub height: i64,
    /// Frame width W.
    pub width: i64,
}

/// Conv-GRU settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GruConfig {
    /// Hidden (= fused map) channels; the res5 head reads this many channels.
    pub hidden: i64,
    /// Odd square kernel of the gate and candidate convolutions.
    pub kernel: i64,
    /// Initial bias of the update gate z (h' = (1 − z) h + z h̃): negative starts the cell
    /// keeping its state, as the LSTM forget-gate bias of 1 does (Jozefowicz et al. 2015);
    /// 0 (the default) is PyTorch's plain initialisation. Only a fresh model uses it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub update_bias: f64,
}

fn one() -> usize {
    1
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

fn is_zero_u64(v: &u64) -> bool {
    *v == 0
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// RoIAlign settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoiConfig {
    /// Output side (14 in the C4 design: res5 halves it to 7).
    pub output_size: i64,
    /// Samples per bin side; 0 = adaptive ceil(box/output) as maskrcnn-benchmark.
    pub sampling_ratio: i64,
    /// Half-pixel offset (detectron2 ROIAlignV2). Our boxes are continuous with exclusive ends,
    /// for which aligned is the exact choice; false gives the legacy maskrcnn-benchmark op.
    pub aligned: bool,
}

/// Mask branch settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskConfig {
    /// Mask side M (14 in C4: RoI 14 → res5 7 → deconv 14).
    pub size: i64,
    /// Channels of the 2× transposed convolution (256 in maskrcnn-benchmark).
    pub deconv_channels: i64,
}

/// Box coder settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxCoderConfig {
    /// (wx, wy, ww, wh) = (10, 10, 5, 5) in Mask R-CNN.
    pub weights: [f64; 4],
}

/// Loss settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossConfig {
    /// Weight of the cross-entropy term.
    pub class_weight: f64,
    /// Weight of the smooth-L1 box term.
    pub box_weight: f64,
    /// Weight of the mask BCE term.
    pub mask_weight: f64,
    /// Smooth-L1 β (1.0 in maskrcnn-benchmark's box head, 0 gives plain L1 as detectron2).
    pub smooth_l1_beta: f64,
    /// First step included in the average (0: steps 0..=T; 1: the paper's printed 1/T Σ_{t=1..T}).
    pub first_step: usize,
}

/// Optimiser settings of stage 1 and stage 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingConfig {
    /// Where a stage-1 run on moving paths (SP) starts: `scratch` (the default) or `passive`,
    /// the passive run's best checkpoint (the stand-in all rows share for the paper's ImageNet
    /// start, spec §7). `evr reproduce` reads it; `evr train --from` does the same by hand.
    #[serde(default, skip_serializing_if = "WarmStart::is_scratch")]
    pub warm_start: WarmStart,
    /// Training seeds per model in `evr reproduce` (default 1; `--seeds` overrides): every
    /// perception run (PP, SP, AP) is trained once per seed, so Table 1 can show the spread.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub seeds: usize,
    /// Stage 0: the backbone's pretraining on the views' dense labels (`evr train --stage 0`;
    /// `batch` counts views). Absent: the config has no stage 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage0: Option<StageConfig>,
    /// Stage 1: perception on shortest-path (or passive) episodes.
    pub stage1: StageConfig,
    /// Stage 3: fine-tuning on active paths.
    pub stage3: StageConfig,
}

/// The start of a stage-1 run on moving paths.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmStart {
    /// Random initialisation (or `--weights`).
    #[default]
    Scratch,
    /// The passive (PP) run's best checkpoint.
    Passive,
}

impl WarmStart {
    fn is_scratch(&self) -> bool {
        *self == WarmStart::Scratch
    }
}

/// SGD settings and schedule of one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageConfig {
    /// Base learning rate.
    pub lr: f64,
    /// SGD momentum.
    pub momentum: f64,
    /// L2 weight decay.
    pub weight_decay: f64,
    /// Apply weight decay to biases and normalisation parameters too (maskrcnn-benchmark: no).
    pub decay_bias_and_norm: bool,
    /// Episodes per batch (per optimiser step).
    pub batch: usize,
    /// Episodes per forward/backward pass: the batch is run in micro-batches of this size and
    /// their gradients accumulated, the loss weighted so that the step equals the whole
    /// batch's (exactly so with frozen BatchNorm; trained BatchNorm sees micro-batch
    /// statistics). Absent or null: the whole batch at once.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub micro_batch: Option<usize>,
    /// Passes over the training episodes (the most; see `patience`).
    pub epochs: usize,
    /// Early stopping: end once this many epochs in a row bring no better validation score
    /// (the best checkpoint is kept); absent or null: train all `epochs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patience: Option<u64>,
    /// Early stopping never ends a run before this many epochs (default 0).
    #[serde(default, skip_serializing_if = "is_zero_u64")]
    pub min_epochs: u64,
    /// Learning-rate schedule.
    pub schedule: LrSchedule,
}

/// maskrcnn-benchmark WarmupMultiStepLR: linear warm-up, then ×gamma at each milestone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrSchedule {
    /// Warm-up iterations (0: none).
    pub warmup_iters: u64,
    /// Learning-rate factor at iteration 0 of the warm-up.
    pub warmup_factor: f64,
    /// Epochs (fractions allowed) after which the rate is multiplied by `gamma`.
    pub milestones_epochs: Vec<f64>,
    /// Decay factor.
    pub gamma: f64,
}

impl StageConfig {
    /// Learning rate at optimiser iteration `iter` given `iters_per_epoch`.
    pub fn lr_at(&self, iter: u64, iters_per_epoch: u64) -> f64 {
        let s = &self.schedule;
        let warm = if iter < s.warmup_iters {
            let a = iter as f64 / s.warmup_iters as f64;
            s.warmup_factor * (1.0 - a) + a
        } else {
            1.0
        };
        let epoch = iter as f64 / iters_per_epoch.max(1) as f64;
        let passed = s.milestones_epochs.iter().filter(|&&m| epoch >= m).count();
        self.lr * warm * s.gamma.powi(passed as i32)
    }
}

/// v > 0, false for NaN (so a NaN in a manifest is rejected, not waved through).
fn gt0(v: f64) -> bool {
    v > 0.0
}

/// v ≥ 0, false for NaN.
fn ge0(v: f64) -> bool {
    v >= 0.0
}

impl ModelConfig {
    /// Reads and validates a config file; errors name the file and the field.
    pub fn load(path: impl AsRef<Path>) -> Result<ModelConfig> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.into(),
            message: e.to_string(),
        })?;
        Self::from_json(&text).map_err(|message| Error::Config {
            path: path.into(),
            message,
        })
    }

    /// Parses and validates JSON text; the error is one line naming the field.
    pub fn from_json(text: &str) -> std::result::Result<ModelConfig, String> {
        let cfg: ModelConfig = serde_json::from_str(text).map_err(|e| e.to_string())?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks that a dataset's `camera` is the one the fusion assumes (the paper's takes any;
    /// the aligned one needs its field of view and height, and the images' aspect on the model
    /// input, since it takes the input's pixels as square).
    pub fn check_camera(&self, camera: &evr_core::camera::CameraConfig) -> Result<()> {
        let FusionConfig::Aligned {
            hfov_deg,
            camera_height_m,
            ..
        } = self.fusion
        else {
            return Ok(());
        };
        let (h, c) = (f64::from(camera.hfov_deg), f64::from(camera.height_m));
        let message = if (hfov_deg - h).abs() > 1e-3 || (camera_height_m - c).abs() > 1e-3 {
            format!(
                "the aligned fusion was built for a {hfov_deg}° camera {camera_height_m} m high, \
                 the data's is {h}° at {c} m"
            )
        } else {
            let image = f64::from(camera.width) / f64::from(camera.height);
            let input = self.input.width as f64 / self.input.height as f64;
            if (image / input - 1.0).abs() <= 0.01 {
                return Ok(());
            }
            format!(
                "the aligned fusion needs the input's aspect ({}x{}) to be the images' ({}x{})",
                self.input.width, self.input.height, camera.width, camera.height
            )
        };
        Err(Error::InvalidConfig {
            config: "model",
            message,
        })
    }

    /// Checks value ranges; returns `field: why` on the first bad one.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let bad = |f: &str, m: String| Err(format!("field `{f}`: {m}"));
        let b = &self.backbone;
        if ![18, 34, 50].contains(&b.depth) {
            return bad("backbone.depth", format!("{} is not 18, 34 or 50", b.depth));
        }
        if !(b.width > 0.0 && b.width <= 4.0) || self.base_channels() < 1 {
            return bad("backbone.width", format!("{} must be in (0, 4]", b.width));
        }
        if b.freeze_at > 4 {
            return bad(
                "backbone.freeze_at",
                format!("{} > 4 (res5 belongs to the head)", b.freeze_at),
            );
        }
        if let FusionConfig::Aligned {
            hfov_deg,
            camera_height_m,
            depth_weight,
            upsample,
        } = self.fusion
        {
            if !(1..=4).contains(&upsample) {
                return bad("fusion.upsample", format!("{upsample} must be in 1..=4"));
            }
            if !(hfov_deg > 1.0 && hfov_deg < 179.0) {
                return bad("fusion.hfov_deg", format!("{hfov_deg} must be in (1, 179)"));
            }
            if !(camera_height_m > 0.0 && camera_height_m < 100.0) {
                return bad(
                    "fusion.camera_height_m",
                    format!("{camera_height_m} must be in (0, 100)"),
                );
            }
            if !(0.0..=100.0).contains(&depth_weight) {
                return bad(
                    "fusion.depth_weight",
                    format!("{depth_weight} must be in [0, 100]"),
                );
            }
        }
        let i = &self.input;
        if i.height < 32 || i.width < 32 {
            return bad(
                "input",
                format!("{}x{} is below 32 px (C4 is stride 16)", i.height, i.width),
            );
        }
        if self.gru.hidden < 1 {
            return bad("gru.hidden", format!("{} < 1", self.gru.hidden));
        }
        if self.gru.kernel < 1 || self.gru.kernel % 2 == 0 {
            return bad(
                "gru.kernel",
                format!("{} must be odd and positive", self.gru.kernel),
            );
        }
        if !self.gru.update_bias.is_finite() || self.gru.update_bias.abs() > 10.0 {
            return bad(
                "gru.update_bias",
                format!("{} must be within ±10", self.gru.update_bias),
            );
        }
        if self.roi.output_size < 2 || self.roi.output_size % 2 != 0 {
            return bad(
                "roi.output_size",
                format!("{} must be even (res5 halves it)", self.roi.output_size),
            );
        }
        if self.roi.sampling_ratio < 0 {
            return bad(
                "roi.sampling_ratio",
                format!("{} < 0", self.roi.sampling_ratio),
            );
        }
        if self.mask.size != self.roi.output_size {
            return bad(
                "mask.size",
                format!(
                    "{} must equal roi.output_size {} (res5 halves, the deconvolution doubles)",
                    self.mask.size, self.roi.output_size
                ),
            );
        }
        if self.mask.deconv_channels < 1 {
            return bad(
                "mask.deconv_channels",
                format!("{} < 1", self.mask.deconv_channels),
            );
        }
        if self.box_coder.weights.iter().any(|w| !gt0(*w)) {
            return bad(
                "box_coder.weights",
                format!("{:?} must be positive", self.box_coder.weights),
            );
        }
        let l = &self.loss;
        for (f, v) in [
            ("loss.class_weight", l.class_weight),
            ("loss.box_weight", l.box_weight),
            ("loss.mask_weight", l.mask_weight),
            ("loss.smooth_l1_beta", l.smooth_l1_beta),
        ] {
            if !ge0(v) {
                return bad(f, format!("{v} must be ≥ 0"));
            }
        }
        if l.first_step > 1 {
            return bad("loss.first_step", format!("{} is not 0 or 1", l.first_step));
        }
        if !(1..=100).contains(&self.training.seeds) {
            return bad(
                "training.seeds",
                format!("{} not in 1..=100", self.training.seeds),
            );
        }
        let stage0 = self.training.stage0.iter().map(|s| ("training.stage0", s));
        for (name, s) in stage0.chain([
            ("training.stage1", &self.training.stage1),
            ("training.stage3", &self.training.stage3),
        ]) {
            if !gt0(s.lr) {
                return bad(&format!("{name}.lr"), format!("{} must be > 0", s.lr));
            }
            if !(0.0..1.0).contains(&s.momentum) {
                return bad(
                    &format!("{name}.momentum"),
                    format!("{} not in [0, 1)", s.momentum),
                );
            }
            if !ge0(s.weight_decay) {
                return bad(
                    &format!("{name}.weight_decay"),
                    format!("{} < 0", s.weight_decay),
                );
            }
            if s.batch == 0 {
                return bad(&format!("{name}.batch"), "0".into());
            }
            if let Some(m) = s.micro_batch.filter(|&m| m == 0 || m > s.batch) {
                return bad(
                    &format!("{name}.micro_batch"),
                    format!("{m}: want 1..={} (the batch)", s.batch),
                );
            }
            if !gt0(s.schedule.gamma) || !gt0(s.schedule.warmup_factor) {
                return bad(
                    &format!("{name}.schedule"),
                    "gamma and warmup_factor must be > 0".into(),
                );
            }
        }
        Ok(())
    }

    /// Stem channels: round(64·width), at least 1.
    pub fn base_channels(&self) -> i64 {
        (64.0 * self.backbone.width).round() as i64
    }

    /// Blocks per stage res2..res5 for the depth.
    pub fn blocks(&self) -> [usize; 4] {
        match self.backbone.depth {
            18 => [2, 2, 2, 2],
            34 | 50 => [3, 4, 6, 3],
            // validate() rejects other depths; keep a sane fallback instead of panicking.
            _ => [2, 2, 2, 2],
        }
    }

    /// Whether the blocks are bottlenecks (ResNet-50) rather than basic blocks.
    pub fn bottleneck(&self) -> bool {
        self.backbone.depth >= 50
    }

    /// Channels of the C4 map (res4 output): 256·w (basic) or 1024·w (bottleneck).
    pub fn c4_channels(&self) -> i64 {
        self.base_channels() * if self.bottleneck() { 16 } else { 4 }
    }

    /// Channels of the res5 output: 512·w (basic) or 2048·w (bottleneck).
    pub fn c5_channels(&self) -> i64 {
        self.base_channels() * if self.bottleneck() { 32 } else { 8 }
    }

    /// C4 map size (h, w) for the input size (four stride-2 stages with padding).
    pub fn c4_size(&self) -> (i64, i64) {
        let down = |mut s: i64| {
            // conv1 (k7 s2 p3), maxpool (k3 s2 p1), res3 and res4 (3×3 or 1×1 stride 2, p1 / p0).
            for _ in 0..4 {
                s = (s - 1) / 2 + 1;
            }
            s
        };
        (down(self.input.height), down(self.input.width))
    }
}

/// The fixture model config (`manifests/models/fixture.json`), for unit tests.
#[cfg(test)]
pub(crate) fn fixture() -> ModelConfig {
    ModelConfig::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests/models/fixture.json"),
    )
    .expect("manifests/models/fixture.json loads")
}

/// The fixture model with the aligned fusion (`manifests/models/fixture-aligned.json`).
#[cfg(test)]
pub(crate) fn fixture_aligned() -> ModelConfig {
    ModelConfig::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests/models/fixture-aligned.json"),
    )
    .expect("manifests/models/fixture-aligned.json loads")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../manifests/models")
            .join(format!("{name}.json"))
    }

    #[test]
    fn every_manifest_loads() {
        for name in ["paper", "paper-smoke", "ci", "quick", "fixture"] {
            let c = ModelConfig::load(manifest(name)).unwrap();
            assert_eq!(c.name, name);
            assert!(c.fusion.is_paper(), "{name}");
        }
        // The aligned variants are their base configs with the fusion changed.
        for (name, base) in [("ci-aligned", "ci"), ("fixture-aligned", "fixture")] {
            let mut c = ModelConfig::load(manifest(name)).unwrap();
            assert!(matches!(c.fusion, FusionConfig::Aligned { .. }), "{name}");
            let b = ModelConfig::load(manifest(base)).unwrap();
            (c.name, c.description, c.fusion) = (b.name.clone(), b.description.clone(), b.fusion);
            assert_eq!(c, b, "{name} differs from {base} beyond its fusion");
        }
        // The smoke run's model is the paper's; only the training lengths differ.
        let mut smoke = ModelConfig::load(manifest("paper-smoke")).unwrap();
        let paper = ModelConfig::load(manifest("paper")).unwrap();
        assert_eq!(smoke.training.stage1.micro_batch, Some(1));
        (smoke.name, smoke.description) = (paper.name.clone(), paper.description.clone());
        smoke.training = paper.training.clone();
        assert_eq!(smoke, paper);
        let p = ModelConfig::load(manifest("paper")).unwrap();
        assert_eq!((p.input.height, p.input.width), (640, 800));
        assert_eq!(p.backbone.depth, 50);
        assert_eq!(p.c4_channels(), 1024);
        assert_eq!(p.c4_size(), (40, 50));
        assert_eq!(p.training.stage1.lr, 0.0025);
        assert_eq!(p.training.stage1.momentum, 0.99);
        assert_eq!(p.training.stage3.lr, 0.0005);
    }

    #[test]
    fn errors_name_the_file_and_field() {
        let dir = std::env::temp_dir().join(format!("evr-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = std::fs::read_to_string(manifest("fixture")).unwrap();
        let cases = [
            (
                text.replace("\"depth\": 18", "\"depth\": 19"),
                "backbone.depth",
            ),
            (
                text.replace("\"kernel\": 3", "\"kernel\": 3, \"kernal\": 3"),
                "kernal",
            ),
            (text.replace("\"kernel\": 3", "\"kernel\": 4"), "gru.kernel"),
        ];
        for (i, (t, field)) in cases.iter().enumerate() {
            let p = dir.join(format!("bad{i}.json"));
            std::fs::write(&p, t).unwrap();
            let e = ModelConfig::load(&p).unwrap_err().to_string();
            assert!(e.contains(&*p.to_string_lossy()), "{e}");
            assert!(e.contains(field), "{e}");
            assert!(!e.contains('\n'), "{e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn schedule_warms_up_and_steps() {
        let mut c = ModelConfig::load(manifest("fixture"))
            .unwrap()
            .training
            .stage1;
        c.lr = 1.0;
        c.schedule = LrSchedule {
            warmup_iters: 10,
            warmup_factor: 0.1,
            milestones_epochs: vec![2.0],
            gamma: 0.1,
        };
        assert!((c.lr_at(0, 100) - 0.1).abs() < 1e-12);
        assert!((c.lr_at(5, 100) - 0.55).abs() < 1e-12);
        assert_eq!(c.lr_at(150, 100), 1.0);
        assert!((c.lr_at(200, 100) - 0.1).abs() < 1e-12);
    }
}
