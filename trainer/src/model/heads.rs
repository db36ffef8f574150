//! The res5 head (maskrcnn-benchmark C4): class logits, class-specific amodal box deltas
//! relative to b_0 ([`super::box_coder`]), class-specific amodal mask logits (pasted on the
//! canvas by [`super::masks`]).
use super::backbone::{CONV_INIT, Stage};
use super::config::ModelConfig;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// res5 (torchvision `layer4`) on RoI features, then the box and mask predictors.
#[derive(Debug)]
pub struct Res5Head {
    layer4: Stage,
    cls_score: nn::Linear,
    bbox_pred: nn::Linear,
    conv5_mask: nn::ConvTranspose2D,
    mask_fcn_logits: nn::Conv2D,
    classes: i64,
}

impl Res5Head {
    /// The head at path `p` (the model uses `head`) reading `in_channels` RoI channels.
    pub fn new(p: &nn::Path, cfg: &ModelConfig, in_channels: i64, classes: i64) -> Res5Head {
        let layer4 = Stage::new(
            &(p / "layer4"),
            in_channels,
            cfg.base_channels() << 3,
            cfg.blocks()[3],
            2,
            cfg.bottleneck(),
            cfg.backbone.norm,
        );
        let c5 = layer4.out_channels;
        let lin = |std: f64| nn::LinearConfig {
            ws_init: nn::Init::Randn {
                mean: 0.0,
                stdev: std,
            },
            bs_init: Some(nn::Init::Const(0.0)),
            bias: true,
        };
        let d = cfg.mask.deconv_channels;
        Res5Head {
            // maskrcnn-benchmark FastRCNNPredictor / MaskRCNNC4Predictor initialisation.
            cls_score: nn::linear(p / "cls_score", c5, classes, lin(0.01)),
            bbox_pred: nn::linear(p / "bbox_pred", c5, 4 * classes, lin(0.001)),
            conv5_mask: nn::conv_transpose2d(
                p / "conv5_mask",
                c5,
                d,
                2,
                nn::ConvTransposeConfig {
                    stride: 2,
                    // Kaiming normal fan-out with PyTorch's fan of a transposed weight
                    // [in, out, k, k]: fan_out = in·k·k.
                    ws_init: nn::Init::Randn {
                        mean: 0.0,
                        stdev: (2.0 / (c5 * 4) as f64).sqrt(),
                    },
                    ..Default::default()
                },
            ),
            mask_fcn_logits: nn::conv2d(
                p / "mask_fcn_logits",
                d,
                classes,
                1,
                nn::ConvConfig {
                    ws_init: CONV_INIT,
                    bs_init: nn::Init::Const(0.0),
                    ..Default::default()
                },
            ),
            layer4,
            classes,
        }
    }

    /// res5 features [K,C5,S/2,S/2] of RoI features [K,C,S,S].
    pub fn res5(&self, rois: &Tensor, train: bool) -> Tensor {
        self.layer4.forward(rois, train)
    }

    /// Class logits [K,classes] and box deltas [K,classes,4] from res5 features.
    pub fn box_outputs(&self, feats: &Tensor) -> (Tensor, Tensor) {
        let pooled = feats.mean_dim([2i64, 3].as_slice(), false, Kind::Float);
        let logits = self.cls_score.forward(&pooled);
        let deltas = self.bbox_pred.forward(&pooled).view([-1, self.classes, 4]);
        (logits, deltas)
    }

    /// Mask logits [K,classes,M,M] (M = 2·res5 side) from res5 features.
    pub fn mask_logits(&self, feats: &Tensor) -> Tensor {
        self.mask_fcn_logits
            .forward(&self.conv5_mask.forward(feats).relu())
    }
}

/// Picks row k's entry `class[k]` along dim 1 of `t` [K,classes,…] → [K,…].
pub fn select_class(t: &Tensor, class: &Tensor) -> Tensor {
    let k = t.size()[0];
    let rows = Tensor::arange(k, (Kind::Int64, t.device()));
    t.index(&[Some(rows), Some(class.to_kind(Kind::Int64))])
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn head_shapes() {
        let cfg = crate::model::config::fixture();
        let vs = nn::VarStore::new(Device::Cpu);
        let h = Res5Head::new(&(vs.root() / "head"), &cfg, cfg.gru.hidden, 8);
        let rois = Tensor::randn([3, cfg.gru.hidden, 14, 14], (Kind::Float, Device::Cpu));
        let f = h.res5(&rois, true);
        assert_eq!(f.size(), vec![3, cfg.c5_channels(), 7, 7]);
        let (l, d) = h.box_outputs(&f);
        assert_eq!(l.size(), vec![3, 8]);
        assert_eq!(d.size(), vec![3, 8, 4]);
        let m = h.mask_logits(&f);
        assert_eq!(m.size(), vec![3, 8, cfg.mask.size, cfg.mask.size]);
        let pick = select_class(&d, &Tensor::from_slice(&[0i64, 7, 2]));
        assert!(pick.get(1).equal(&d.get(1).get(7)));
        for n in [
            "head.layer4.0.downsample.0.weight",
            "head.cls_score.weight",
            "head.bbox_pred.bias",
        ] {
            assert!(vs.variables().contains_key(n), "{n}");
        }
    }
}
