//! Multiply-accumulates (MACs) of one frame through the Temporal Mask R-CNN, counted from the
//! layer shapes the model builds (`backbone`, `conv_gru`, `heads`): every convolution, transposed
//! convolution and linear layer, as fvcore and ptflops count them (one MAC per weight use;
//! BatchNorm, ReLU, pooling, RoIAlign and the GRU's gating arithmetic are left out, a few per
//! cent at most). FLOPs = 2 × MACs. Checked against torchvision's ResNet-50 (4.09 GMACs at 224²).
use super::config::ModelConfig;
use serde::Serialize;

/// One frame's forward MACs, by part.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameMacs {
    /// Stem and res2–res4 to C4 at the model's input size.
    pub backbone: f64,
    /// The conv-GRU step on the C4 map.
    pub gru: f64,
    /// The res5 head on the two RoIs a step pools (b_0 for class and box, the predicted amodal
    /// box for the mask), with the box and mask predictors.
    pub head: f64,
}

impl FrameMacs {
    /// All parts.
    pub fn total(&self) -> f64 {
        self.backbone + self.gru + self.head
    }
}

/// MACs of a k×k convolution from `cin` to `cout` channels with an output of h × w.
fn conv(cin: i64, cout: i64, k: i64, (h, w): (i64, i64)) -> f64 {
    (cin * cout * k * k) as f64 * (h * w) as f64
}

/// Output side of a stride-`s` convolution that keeps the side at stride 1 (3×3 pad 1, 1×1
/// pad 0, 7×7 pad 3 at stride 2 alike).
fn down(side: i64, s: i64) -> i64 {
    (side - 1) / s + 1
}

/// MACs of a ResNet stage (torchvision v1.5: the stride on the 3×3 convolution) from `in_c`
/// channels at `size`; returns (MACs, output channels, output size).
fn stage(
    in_c: i64,
    planes: i64,
    blocks: usize,
    stride: i64,
    bottleneck: bool,
    size: (i64, i64),
) -> (f64, i64, (i64, i64)) {
    let out_c = if bottleneck { 4 * planes } else { planes };
    let (mut c, mut hw, mut macs) = (in_c, size, 0.0);
    for i in 0..blocks {
        let s = if i == 0 { stride } else { 1 };
        let out = (down(hw.0, s), down(hw.1, s));
        macs += if bottleneck {
            conv(c, planes, 1, hw) + conv(planes, planes, 3, out) + conv(planes, out_c, 1, out)
        } else {
            conv(c, planes, 3, out) + conv(planes, planes, 3, out)
        };
        if s != 1 || c != out_c {
            macs += conv(c, out_c, 1, out);
        }
        (c, hw) = (out_c, out);
    }
    (macs, c, hw)
}

/// MACs of the trunk to C4 for an input of `size` (height, width); returns (MACs, C4 size).
pub fn backbone_c4(cfg: &ModelConfig, size: (i64, i64)) -> (f64, (i64, i64)) {
    let c = cfg.base_channels();
    let stem = (down(size.0, 2), down(size.1, 2));
    let mut macs = conv(3, c, 7, stem);
    let (mut in_c, mut hw) = (c, (down(stem.0, 2), down(stem.1, 2)));
    for (i, &n) in cfg.blocks().iter().take(3).enumerate() {
        let (m, out_c, out) = stage(
            in_c,
            c << i,
            n,
            if i == 0 { 1 } else { 2 },
            cfg.bottleneck(),
            hw,
        );
        macs += m;
        (in_c, hw) = (out_c, out);
    }
    (macs, hw)
}

/// MACs of res5 (`layer4`, stride 2) on one RoI of `in_c` channels and side `side`.
pub fn res5(cfg: &ModelConfig, in_c: i64, side: i64) -> f64 {
    let planes = cfg.base_channels() * 8;
    stage(
        in_c,
        planes,
        cfg.blocks()[3],
        2,
        cfg.bottleneck(),
        (side, side),
    )
    .0
}

/// One view's forward MACs through stage 0's network ([`crate::pretrain::net`]): the trunk,
/// res5 on the whole C4 map when its widths fit, and the 1×1 dense predictors of `classes`
/// classes (and depth).
pub fn stage0_frame_macs(cfg: &ModelConfig, classes: i64) -> f64 {
    let (trunk, c4) = backbone_c4(cfg, (cfg.input.height, cfg.input.width));
    let c = cfg.c4_channels();
    let mut macs = trunk + conv(c, classes + 1, 1, c4);
    if cfg.gru.hidden == c {
        let planes = cfg.base_channels() * 8;
        let (m, c5, hw) = stage(c, planes, cfg.blocks()[3], 2, cfg.bottleneck(), c4);
        macs += m + conv(c5, classes, 1, hw);
    }
    macs
}

/// One frame's forward MACs through the model with `classes` output classes.
pub fn frame_macs(cfg: &ModelConfig, classes: i64) -> FrameMacs {
    let (backbone, c4) = backbone_c4(cfg, (cfg.input.height, cfg.input.width));
    let (x, h, k) = (cfg.c4_channels(), cfg.gru.hidden, cfg.gru.kernel);
    // Update and reset gates (2·hidden outputs) and the candidate (hidden), each over [x, h].
    let gru = conv(x + h, 3 * h, k, c4);
    let s = cfg.roi.output_size;
    let c5 = cfg.c5_channels();
    let d = cfg.mask.deconv_channels;
    let predictors = (c5 * classes + c5 * 4 * classes) as f64;
    // The 2×2 stride-2 transposed convolution reads the res5 map (side s/2) once per weight.
    let mask = conv(c5, d, 2, (s / 2, s / 2)) + conv(d, classes, 1, (s, s));
    FrameMacs {
        backbone,
        gru,
        head: 2.0 * res5(cfg, h, s) + predictors + mask,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::NormKind;

    fn resnet(depth: u32) -> ModelConfig {
        let mut c = crate::model::config::fixture();
        c.backbone.depth = depth;
        c.backbone.width = 1.0;
        c.backbone.norm = NormKind::BatchNorm;
        c
    }

    /// torchvision's ResNet-50 and ResNet-18 at 224²: conv1 … layer4 and the 1000-way fc,
    /// 4.089 and 1.814 GMACs as fvcore counts them.
    #[test]
    fn the_count_is_torchvisions_for_resnet_50_and_18() {
        for (depth, want) in [(50u32, 4.0892e9), (18, 1.8142e9)] {
            let cfg = resnet(depth);
            let (c4, hw) = backbone_c4(&cfg, (224, 224));
            assert_eq!(hw, (14, 14));
            let fc = (cfg.c5_channels() * 1000) as f64;
            let got = c4 + res5(&cfg, cfg.c4_channels(), 14) + fc;
            assert!(
                (got - want).abs() / want < 0.002,
                "ResNet-{depth}: {got:.4e} MACs, torchvision {want:.4e}"
            );
        }
    }

    /// The conv-GRU is counted over [x, h]: at the paper's size (C4 1024 × 40 × 50, hidden
    /// 1024, 3×3) it costs more than the backbone, as the memory measurements suggested.
    #[test]
    fn the_paper_models_gru_outweighs_its_backbone() {
        let mut cfg = resnet(50);
        (cfg.input.height, cfg.input.width) = (640, 800);
        (cfg.gru.hidden, cfg.gru.kernel) = (1024, 3);
        let m = frame_macs(&cfg, 8);
        assert_eq!(m.gru, (2048i64 * 3072 * 9 * 40 * 50) as f64);
        assert!(m.gru > 3.0 * m.backbone, "{m:?}");
        assert!(m.head < 0.05 * m.total(), "{m:?}");
    }
}
