//! Stage 0's network: the perception model's own trunk (`backbone.*`, torchvision's `conv1 …
//! layer3`) and, where the model's res5 reads C4-wide features, its `head.layer4`, with linear
//! dense predictors on top — per-pixel classes from C4 and from res5, log depth from C4. The
//! predictors are deliberately linear: the classes must be legible in the features themselves,
//! which is what the RoI head of stages 1–3 then reads. Only the trunk and res5 leave stage 0
//! ([`export_backbone`]), under torchvision's names, so stage 1 loads them as it would load
//! ImageNet weights.
use super::data::label_size;
use crate::model::backbone::{self, ResNetC4, Stage};
use crate::model::config::ModelConfig;
use crate::{Error, Result};
use evr_core::categories::{Category, DenseClass};
use std::path::Path;
use tch::{Kind, Reduction, Tensor, nn};

/// Weight of the res5 classes' loss and of the depth loss beside the C4 classes'.
pub const RES5_WEIGHT: f64 = 0.5;
/// See [`RES5_WEIGHT`].
pub const DEPTH_WEIGHT: f64 = 0.5;

/// The trunk, res5 (when exportable) and the dense predictors.
#[derive(Debug)]
pub struct DenseNet {
    backbone: ResNetC4,
    layer4: Option<Stage>,
    c4_cls: nn::Conv2D,
    c5_cls: Option<nn::Conv2D>,
    depth: nn::Conv2D,
    label: (i64, i64),
}

/// One forward pass's losses and its C4 class logits at the label size.
pub struct DenseOut {
    /// Weighted sum.
    pub total: Tensor,
    /// C4 classes' cross-entropy.
    pub c4: Tensor,
    /// res5 classes' cross-entropy (0 without res5).
    pub c5: Tensor,
    /// L1 of log depth over pixels that hit something.
    pub depth: Tensor,
    /// [B,K,h,w] C4 class logits.
    pub logits: Tensor,
    /// [B,h,w] predicted depth, metres.
    pub depth_m: Tensor,
}

fn head_conv(p: nn::Path, i: i64, o: i64) -> nn::Conv2D {
    nn::conv2d(p, i, o, 1, Default::default())
}

impl DenseNet {
    /// The network of `cfg`'s trunk in `vs`, nothing frozen (stage 0 trains every block; the
    /// stage-1 config's `freeze_at` applies when its models load the result).
    pub fn new(vs: &nn::VarStore, cfg: &ModelConfig) -> DenseNet {
        let mut cfg = cfg.clone();
        cfg.backbone.freeze_at = 0;
        let root = vs.root();
        let backbone = ResNetC4::new(&(&root / "backbone"), &cfg);
        let c4 = backbone.out_channels;
        // The model's res5 reads the conv-GRU's `hidden` channels: res5 weights trained on C4
        // fit it only when the two widths agree.
        let layer4 = (cfg.gru.hidden == c4).then(|| {
            Stage::new(
                &(&root / "head" / "layer4"),
                c4,
                cfg.base_channels() << 3,
                cfg.blocks()[3],
                2,
                cfg.bottleneck(),
                cfg.backbone.norm,
            )
        });
        let k = DenseClass::COUNT as i64;
        let dense = &root / "dense";
        let c5_cls = layer4
            .as_ref()
            .map(|l| head_conv(&dense / "c5_cls", l.out_channels, k));
        DenseNet {
            c4_cls: head_conv(&dense / "c4_cls", c4, k),
            depth: head_conv(&dense / "depth", c4, 1),
            c5_cls,
            layer4,
            backbone,
            label: label_size(&cfg.input),
        }
    }

    /// Losses of frames [B,3,H,W] in [0,1] against labels [B,h,w] and depth [B,h,w].
    pub fn forward(
        &self,
        frames: &Tensor,
        labels: &Tensor,
        depth: &Tensor,
        train: bool,
    ) -> Result<DenseOut> {
        let (h, w) = self.label;
        let up = |t: &Tensor| t.f_upsample_bilinear2d([h, w], false, None, None);
        let c4 = self.backbone.forward(&backbone::normalize(frames), train);
        let logits = up(&c4.apply(&self.c4_cls))?;
        let ce =
            |l: &Tensor| l.f_cross_entropy_loss::<Tensor>(labels, None, Reduction::Mean, -100, 0.0);
        let loss_c4 = ce(&logits)?;
        let loss_c5 = match (&self.layer4, &self.c5_cls) {
            (Some(l4), Some(cls)) => ce(&up(&l4.forward(&c4, train).apply(cls))?)?,
            _ => Tensor::zeros([], (Kind::Float, frames.device())),
        };
        let log_d = up(&c4.apply(&self.depth))?.squeeze_dim(1);
        let hit = depth.gt(0.0);
        let target = depth.clamp_min(1e-3).log();
        let n = hit.sum(Kind::Float).clamp_min(1.0);
        let loss_d = ((&log_d - target).abs() * hit.to_kind(Kind::Float)).sum(Kind::Float) / n;
        let total = &loss_c4 + RES5_WEIGHT * &loss_c5 + DEPTH_WEIGHT * &loss_d;
        Ok(DenseOut {
            total,
            c4: loss_c4,
            c5: loss_c5,
            depth: loss_d,
            logits,
            depth_m: log_d.exp(),
        })
    }
}

/// What a stage-0 validation measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DenseMetrics {
    /// Share of label pixels whose class is right.
    pub pixel_acc: f64,
    /// Mean IoU over the classes that occur or are predicted.
    pub miou: f64,
    /// Mean IoU over the 8 target categories.
    pub target_miou: f64,
    /// Mean absolute depth error over pixels that hit something, metres.
    pub depth_mae_m: f64,
}

/// A confusion matrix over the dense classes and depth error sums.
#[derive(Debug, Clone)]
pub struct Confusion {
    /// `counts[truth * K + predicted]`.
    counts: Vec<u64>,
    depth_abs: f64,
    depth_n: f64,
}

impl Default for Confusion {
    fn default() -> Self {
        Confusion {
            counts: vec![0; DenseClass::COUNT * DenseClass::COUNT],
            depth_abs: 0.0,
            depth_n: 0.0,
        }
    }
}

impl Confusion {
    /// Adds a batch's predictions.
    pub fn add(&mut self, out: &DenseOut, labels: &Tensor, depth: &Tensor) -> Result<()> {
        let k = DenseClass::COUNT as i64;
        let pred = out.logits.argmax(1, false);
        let idx = (labels * k + pred).flatten(0, -1);
        let bins = idx.f_bincount::<Tensor>(None, k * k)?;
        let bins = Vec::<i64>::try_from(&bins.to_kind(Kind::Int64))
            .map_err(|e| Error::Loader(format!("confusion: {e}")))?;
        for (c, b) in self.counts.iter_mut().zip(bins) {
            *c += b as u64;
        }
        let hit = depth.gt(0.0).to_kind(Kind::Float);
        self.depth_abs += ((&out.depth_m - depth).abs() * &hit)
            .sum(Kind::Double)
            .double_value(&[]);
        self.depth_n += hit.sum(Kind::Double).double_value(&[]);
        Ok(())
    }

    /// Pixel accuracy, IoUs and depth error.
    pub fn metrics(&self) -> DenseMetrics {
        let k = DenseClass::COUNT;
        let total: u64 = self.counts.iter().sum();
        let right: u64 = (0..k).map(|c| self.counts[c * k + c]).sum();
        let iou = |c: usize| -> Option<f64> {
            let tp = self.counts[c * k + c];
            let truth: u64 = (0..k).map(|p| self.counts[c * k + p]).sum();
            let pred: u64 = (0..k).map(|t| self.counts[t * k + c]).sum();
            let union = truth + pred - tp;
            (union > 0).then(|| tp as f64 / union as f64)
        };
        let mean = |cs: &mut dyn Iterator<Item = usize>| {
            let v: Vec<f64> = cs.filter_map(iou).collect();
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let targets = Category::ALL.map(|c| DenseClass::Target(c).index() as usize);
        DenseMetrics {
            pixel_acc: right as f64 / total.max(1) as f64,
            miou: mean(&mut (0..k)),
            target_miou: mean(&mut targets.into_iter()),
            depth_mae_m: self.depth_abs / self.depth_n.max(1.0),
        }
    }
}

/// Writes the trunk (and res5) of a stage-0 VarStore to `path` under torchvision's names
/// (`conv1.weight`, `layer4.0.bn1.running_var`, …): what `evr train --stage 1 --weights`
/// loads. Written to a temporary file and renamed.
pub fn export_backbone(vs: &nn::VarStore, path: &Path) -> Result<usize> {
    let mut named: Vec<(String, Tensor)> = vs
        .variables()
        .into_iter()
        .filter_map(|(k, v)| {
            let name = k
                .strip_prefix("backbone.")
                .map(str::to_string)
                .or_else(|| k.strip_prefix("head.").map(str::to_string))?;
            Some((name, v.detach().to_device(tch::Device::Cpu).contiguous()))
        })
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let tmp = path.with_extension("safetensors.tmp");
    Tensor::write_safetensors(&named, &tmp)
        .map_err(|e| Error::Checkpoint(format!("{}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| evr_core::Error::io(path, e))?;
    Ok(named.len())
}
