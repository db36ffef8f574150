//! ResNet trunk to C4 (stride 16) and the res stages the head reuses, with torchvision names.
//!
//! Variable names are torchvision's `ResNet` state-dict names below the `backbone` path
//! (`conv1`, `bn1`, `layer1.0.conv1`, `layer1.0.downsample.0`, …), so a torchvision safetensors
//! file maps one to one ([`load_torchvision`]). Strides sit on the 3×3 convolution
//! (torchvision, "ResNet v1.5"), not on the 1×1 (maskrcnn-benchmark STRIDE_IN_1X1), because the
//! weights we can load are torchvision's.
use super::config::{ModelConfig, NormKind};
use super::pool::relu_pooled;
use crate::{Error, Result};
use std::collections::HashMap;
use std::path::Path;
use tch::nn::{self, ModuleT};
use tch::{Kind, Tensor};

/// BatchNorm / FrozenBatchNorm eps (torchvision's, which its weights were trained with).
const BN_EPS: f64 = 1e-5;

/// Convolution init of torchvision's ResNet: Kaiming normal, fan-out, ReLU gain.
pub(crate) const CONV_INIT: nn::Init = nn::Init::Kaiming {
    dist: nn::init::NormalOrUniform::Normal,
    fan: nn::init::FanInOut::FanOut,
    non_linearity: nn::init::NonLinearity::ReLU,
};

/// A normalisation layer: trainable BatchNorm or affine FrozenBatchNorm (same variable names).
#[derive(Debug)]
pub enum Norm {
    /// Batch statistics in training, running statistics otherwise.
    Batch(nn::BatchNorm),
    /// y = (x − running_mean)/√(running_var + eps)·weight + bias with nothing trained.
    Frozen {
        /// γ.
        weight: Tensor,
        /// β.
        bias: Tensor,
        /// Running mean.
        running_mean: Tensor,
        /// Running variance.
        running_var: Tensor,
    },
}

impl Norm {
    /// A normalisation layer of `kind` over `c` channels at path `p`.
    pub fn new(p: nn::Path, c: i64, kind: NormKind) -> Norm {
        match kind {
            NormKind::BatchNorm => Norm::Batch(nn::batch_norm2d(
                p,
                c,
                // tch initialises γ from U(0,1); torchvision (and every ResNet recipe) uses 1.
                nn::BatchNormConfig {
                    ws_init: nn::Init::Const(1.0),
                    eps: BN_EPS,
                    ..Default::default()
                },
            )),
            NormKind::FrozenBn => Norm::Frozen {
                weight: p.ones_no_train("weight", &[c]),
                bias: p.zeros_no_train("bias", &[c]),
                running_mean: p.zeros_no_train("running_mean", &[c]),
                running_var: p.ones_no_train("running_var", &[c]),
            },
        }
    }

    /// Normalises `x` [N,C,H,W]; `train` selects batch statistics (BatchNorm only).
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        match self {
            Norm::Batch(bn) => bn.forward_t(x, train),
            Norm::Frozen {
                weight,
                bias,
                running_mean,
                running_var,
            } => {
                let scale = weight * (running_var + BN_EPS).rsqrt();
                let shift = bias - running_mean * &scale;
                x * scale.view([1, -1, 1, 1]) + shift.view([1, -1, 1, 1])
            }
        }
    }
}

fn conv(p: nn::Path, i: i64, o: i64, k: i64, stride: i64, padding: i64) -> nn::Conv2D {
    nn::conv2d(
        p,
        i,
        o,
        k,
        nn::ConvConfig {
            stride,
            padding,
            bias: false,
            ws_init: CONV_INIT,
            ..Default::default()
        },
    )
}

/// One residual block (basic or bottleneck) with torchvision names.
#[derive(Debug)]
pub struct Block {
    convs: Vec<(nn::Conv2D, Norm)>,
    downsample: Option<(nn::Conv2D, Norm)>,
}

impl Block {
    fn new(
        p: &nn::Path,
        in_c: i64,
        planes: i64,
        stride: i64,
        bottleneck: bool,
        norm: NormKind,
    ) -> Block {
        let out_c = if bottleneck { planes * 4 } else { planes };
        let convs = if bottleneck {
            vec![
                (
                    conv(p / "conv1", in_c, planes, 1, 1, 0),
                    Norm::new(p / "bn1", planes, norm),
                ),
                (
                    conv(p / "conv2", planes, planes, 3, stride, 1),
                    Norm::new(p / "bn2", planes, norm),
                ),
                (
                    conv(p / "conv3", planes, out_c, 1, 1, 0),
                    Norm::new(p / "bn3", out_c, norm),
                ),
            ]
        } else {
            vec![
                (
                    conv(p / "conv1", in_c, planes, 3, stride, 1),
                    Norm::new(p / "bn1", planes, norm),
                ),
                (
                    conv(p / "conv2", planes, planes, 3, 1, 1),
                    Norm::new(p / "bn2", planes, norm),
                ),
            ]
        };
        let downsample = (stride != 1 || in_c != out_c).then(|| {
            let d = p / "downsample";
            (
                conv(&d / "0", in_c, out_c, 1, stride, 0),
                Norm::new(&d / "1", out_c, norm),
            )
        });
        Block { convs, downsample }
    }

    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let mut y = x.shallow_clone();
        let last = self.convs.len() - 1;
        for (i, (c, n)) in self.convs.iter().enumerate() {
            y = n.forward(&y.apply(c), train);
            if i < last {
                y = y.relu();
            }
        }
        let skip = match &self.downsample {
            Some((c, n)) => n.forward(&x.apply(c), train),
            None => x.shallow_clone(),
        };
        (y + skip).relu()
    }
}

/// A ResNet stage (`layerN`): blocks, the first with the stride.
#[derive(Debug)]
pub struct Stage {
    blocks: Vec<Block>,
    /// Output channels.
    pub out_channels: i64,
}

impl Stage {
    /// A stage of `blocks` blocks at path `p` (e.g. `…/layer4`).
    pub fn new(
        p: &nn::Path,
        in_c: i64,
        planes: i64,
        blocks: usize,
        stride: i64,
        bottleneck: bool,
        norm: NormKind,
    ) -> Stage {
        let expansion = if bottleneck { 4 } else { 1 };
        let mut v = Vec::with_capacity(blocks);
        let mut c = in_c;
        for i in 0..blocks {
            let s = if i == 0 { stride } else { 1 };
            v.push(Block::new(&(p / i), c, planes, s, bottleneck, norm));
            c = planes * expansion;
        }
        Stage {
            blocks: v,
            out_channels: c,
        }
    }

    /// Runs the blocks; `train` selects batch statistics.
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        self.blocks
            .iter()
            .fold(x.shallow_clone(), |y, b| b.forward(&y, train))
    }
}

/// Stem + res2..res4 (torchvision `conv1 … layer3`), output C4 at stride 16.
#[derive(Debug)]
pub struct ResNetC4 {
    conv1: nn::Conv2D,
    bn1: Norm,
    layers: Vec<Stage>,
    freeze_at: u32,
    /// Channels of C4.
    pub out_channels: i64,
}

impl ResNetC4 {
    /// The trunk described by `cfg.backbone`, variables under `p` (the model uses `backbone`).
    pub fn new(p: &nn::Path, cfg: &ModelConfig) -> ResNetC4 {
        let c = cfg.base_channels();
        let norm = cfg.backbone.norm;
        let bottleneck = cfg.bottleneck();
        let blocks = cfg.blocks();
        let conv1 = conv(p / "conv1", 3, c, 7, 2, 3);
        let bn1 = Norm::new(p / "bn1", c, norm);
        let mut layers = Vec::new();
        let mut in_c = c;
        for (i, &n) in blocks.iter().take(3).enumerate() {
            let stride = if i == 0 { 1 } else { 2 };
            let s = Stage::new(
                &(p / format!("layer{}", i + 1)),
                in_c,
                c << i,
                n,
                stride,
                bottleneck,
                norm,
            );
            in_c = s.out_channels;
            layers.push(s);
        }
        ResNetC4 {
            conv1,
            bn1,
            layers,
            freeze_at: cfg.backbone.freeze_at,
            out_channels: in_c,
        }
    }

    /// C4 features [N,C4,⌈H/16⌉,⌈W/16⌉] of normalised images [N,3,H,W]. Frozen parts always use
    /// running statistics, so freezing also fixes their BatchNorm statistics.
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let stem = self
            .bn1
            .forward(&x.apply(&self.conv1), train && self.freeze_at < 1);
        let mut y = relu_pooled(&stem, |t| {
            t.max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false)
        });
        for (i, l) in self.layers.iter().enumerate() {
            y = l.forward(&y, train && self.freeze_at < i as u32 + 2);
        }
        y
    }

    /// Name prefixes (below the trunk's path) frozen by maskrcnn-benchmark's FREEZE_CONV_BODY_AT.
    pub fn frozen_prefixes(freeze_at: u32) -> Vec<String> {
        let mut v = Vec::new();
        if freeze_at >= 1 {
            v.push("conv1.".to_string());
            v.push("bn1.".to_string());
        }
        for i in 1..freeze_at.min(4) {
            v.push(format!("layer{i}."));
        }
        v
    }
}

/// What [`load_torchvision`] copied.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadReport {
    /// Tensors copied into the model.
    pub loaded: usize,
    /// Whether `layer4` (res5, the head's trunk) was in the file and loaded.
    pub res5: bool,
    /// File tensors deliberately not used (`fc.*`, `*.num_batches_tracked`).
    pub ignored: Vec<String>,
}

/// Where a torchvision ResNet name lives in the model's VarStore, `None` for names we skip.
pub fn torchvision_to_model(name: &str) -> Option<String> {
    if name.starts_with("fc.") || name.ends_with(".num_batches_tracked") {
        return None;
    }
    if name.starts_with("layer4.") {
        Some(format!("head.{name}"))
    } else {
        Some(format!("backbone.{name}"))
    }
}

/// Copies a torchvision-named ResNet safetensors file into the model's `backbone` (stem,
/// layer1–3) and, when present, `head.layer4`. Every trunk variable must be in the file with its
/// exact shape; unknown names are errors (a prefixed file such as `module.conv1.weight` is
/// caught instead of silently loading nothing).
pub fn load_torchvision(vs: &nn::VarStore, path: &Path) -> Result<LoadReport> {
    let err = |message: String| Error::Weights {
        path: path.into(),
        message,
    };
    let file = Tensor::read_safetensors(path).map_err(|e| err(e.to_string()))?;
    let vars: HashMap<String, Tensor> = vs.variables();
    // Checked in name order (the first error is the same on every run) and in full before
    // anything is copied, so a bad file leaves the model as it was.
    let mut file = file;
    file.sort_by(|a, b| a.0.cmp(&b.0));
    let mut ignored = Vec::new();
    let mut plan = Vec::new();
    for (name, t) in &file {
        let Some(target) = torchvision_to_model(name) else {
            ignored.push(name.clone());
            continue;
        };
        let Some(var) = vars.get(&target) else {
            return Err(err(format!(
                "tensor `{name}` has no place in the model (expected torchvision ResNet names)"
            )));
        };
        if var.size() != t.size() {
            return Err(err(format!(
                "tensor `{name}` is {:?}, the model's `{target}` is {:?} (check depth and width)",
                t.size(),
                var.size()
            )));
        }
        plan.push((name, t, target, var));
    }
    let mut loaded = std::collections::HashSet::new();
    let _guard = tch::no_grad_guard();
    for (name, t, target, var) in plan {
        let mut var = var.shallow_clone();
        var.f_copy_(&t.to_kind(var.kind()).to_device(var.device()))
            .map_err(|e| err(format!("copying `{name}`: {e}")))?;
        loaded.insert(target);
    }
    let missing = |prefix: &str| -> Vec<&String> {
        let mut m: Vec<&String> = vars
            .keys()
            .filter(|k| k.starts_with(prefix) && !loaded.contains(*k))
            .collect();
        m.sort();
        m
    };
    let trunk = missing("backbone.");
    if !trunk.is_empty() {
        return Err(err(format!(
            "{} trunk tensors missing, first `{}`",
            trunk.len(),
            trunk[0].trim_start_matches("backbone.")
        )));
    }
    let res5_loaded = loaded.iter().any(|k| k.starts_with("head.layer4."));
    let res5 = missing("head.layer4.");
    if res5_loaded && !res5.is_empty() {
        return Err(err(format!(
            "layer4 is only partly in the file: {} tensors missing, first `{}`",
            res5.len(),
            res5[0].trim_start_matches("head.")
        )));
    }
    Ok(LoadReport {
        loaded: loaded.len(),
        res5: res5_loaded,
        ignored,
    })
}

/// ImageNet normalisation of RGB frames in [0, 1] (torchvision's weights expect it).
pub fn normalize(x: &Tensor) -> Tensor {
    let opts = (Kind::Float, x.device());
    let mean = Tensor::from_slice(&[0.485f32, 0.456, 0.406])
        .to_device(opts.1)
        .view([1, 3, 1, 1]);
    let std = Tensor::from_slice(&[0.229f32, 0.224, 0.225])
        .to_device(opts.1)
        .view([1, 3, 1, 1]);
    (x.to_kind(opts.0) - mean) / std
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    fn cfg(depth: u32, width: f64, norm: NormKind) -> ModelConfig {
        let mut c = crate::model::config::fixture();
        c.backbone.depth = depth;
        c.backbone.width = width;
        c.backbone.norm = norm;
        c
    }

    #[test]
    fn c4_shapes_and_torchvision_names() {
        for (depth, width, c4) in [(18, 0.125, 32), (34, 0.125, 32), (50, 0.0625, 64)] {
            let c = cfg(depth, width, NormKind::BatchNorm);
            let vs = nn::VarStore::new(Device::Cpu);
            let net = ResNetC4::new(&(vs.root() / "backbone"), &c);
            assert_eq!(net.out_channels, c4);
            assert_eq!(net.out_channels, c.c4_channels());
            let x = Tensor::randn([2, 3, 96, 120], (Kind::Float, Device::Cpu));
            let y = net.forward(&x, true);
            assert_eq!(y.size(), vec![2, c4, 6, 8]);
            assert_eq!((6, 8), c.c4_size());
            let v = vs.variables();
            for n in [
                "backbone.conv1.weight",
                "backbone.bn1.running_var",
                "backbone.layer1.0.conv1.weight",
                "backbone.layer2.0.downsample.0.weight",
                "backbone.layer3.1.bn2.bias",
            ] {
                assert!(v.contains_key(n), "{n} missing in depth {depth}");
            }
            assert_eq!(
                v.contains_key("backbone.layer1.0.conv3.weight"),
                depth == 50
            );
            let blocks = if depth == 18 { 2 } else { 6 };
            assert!(v.contains_key(&format!("backbone.layer3.{}.conv1.weight", blocks - 1)));
            assert!(!v.contains_key(&format!("backbone.layer3.{blocks}.conv1.weight")));
        }
    }

    #[test]
    fn frozen_bn_is_the_affine_of_its_statistics() {
        let vs = nn::VarStore::new(Device::Cpu);
        let n = Norm::new(vs.root() / "bn", 2, NormKind::FrozenBn);
        assert!(vs.trainable_variables().is_empty());
        if let Norm::Frozen { running_var, .. } = &n {
            let _g = tch::no_grad_guard();
            let _ = running_var.shallow_clone().fill_(4.0 - BN_EPS);
        }
        let x = Tensor::from_slice(&[2.0f32, 4.0]).view([1, 2, 1, 1]);
        let y = n.forward(&x, true);
        assert_eq!(
            Vec::<f32>::try_from(y.reshape([-1])).unwrap(),
            vec![1.0, 2.0]
        );
    }

    #[test]
    fn freeze_prefixes_follow_maskrcnn_benchmark() {
        assert!(ResNetC4::frozen_prefixes(0).is_empty());
        assert_eq!(ResNetC4::frozen_prefixes(1), vec!["conv1.", "bn1."]);
        assert_eq!(
            ResNetC4::frozen_prefixes(3),
            vec!["conv1.", "bn1.", "layer1.", "layer2."]
        );
        assert_eq!(ResNetC4::frozen_prefixes(4).len(), 5);
    }

    #[test]
    fn a_torchvision_file_loads_and_changes_the_outputs() {
        let c = cfg(18, 0.125, NormKind::FrozenBn);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ResNetC4::new(&(vs.root() / "backbone"), &c);
        // A head.layer4 as the model has, so the file's layer4 has a home.
        let _l4 = Stage::new(
            &(vs.root() / "head" / "layer4"),
            32,
            64,
            2,
            2,
            false,
            c.backbone.norm,
        );
        let x = Tensor::randn([1, 3, 64, 64], (Kind::Float, Device::Cpu));
        let before = net.forward(&x, false);

        // The file another program would write: torchvision names, no prefix, plus fc and
        // num_batches_tracked, which are skipped.
        let dir = std::env::temp_dir().join(format!("evr-weights-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("resnet18.safetensors");
        let mut named: Vec<(String, Tensor)> = Vec::new();
        for (k, v) in vs.variables() {
            let tv = k
                .strip_prefix("backbone.")
                .or_else(|| k.strip_prefix("head."))
                .unwrap()
                .to_string();
            let t = if tv.ends_with("running_var") {
                Tensor::rand(v.size(), (Kind::Float, Device::Cpu)) + 0.5
            } else {
                Tensor::randn(v.size(), (Kind::Float, Device::Cpu)) * 0.1
            };
            named.push((tv, t));
        }
        named.push((
            "fc.weight".into(),
            Tensor::zeros([10, 64], (Kind::Float, Device::Cpu)),
        ));
        named.push((
            "bn1.num_batches_tracked".into(),
            Tensor::zeros([], (Kind::Int64, Device::Cpu)),
        ));
        let refs: Vec<(&str, &Tensor)> = named.iter().map(|(n, t)| (n.as_str(), t)).collect();
        Tensor::write_safetensors(&refs, &path).unwrap();

        let report = load_torchvision(&vs, &path).unwrap();
        assert!(report.res5);
        assert_eq!(report.loaded, vs.variables().len());
        assert_eq!(report.ignored.len(), 2);
        let after = net.forward(&x, false);
        assert!((&after - &before).abs().max().double_value(&[]) > 1e-3);
        let file: HashMap<String, Tensor> = named.into_iter().collect();
        let w = vs.variables()["backbone.layer2.0.conv1.weight"].shallow_clone();
        assert!(w.equal(&file["layer2.0.conv1.weight"]));

        // A width mismatch names the tensor and both shapes.
        let wide = cfg(18, 0.25, NormKind::FrozenBn);
        let vs2 = nn::VarStore::new(Device::Cpu);
        let _n2 = ResNetC4::new(&(vs2.root() / "backbone"), &wide);
        let _l4b = Stage::new(
            &(vs2.root() / "head" / "layer4"),
            64,
            128,
            2,
            2,
            false,
            wide.backbone.norm,
        );
        let e = load_torchvision(&vs2, &path).unwrap_err().to_string();
        assert!(
            e.contains("resnet18.safetensors") && e.contains("the model's"),
            "{e}"
        );
        // A prefixed file is rejected by name.
        let t = Tensor::zeros([1], (Kind::Float, Device::Cpu));
        let bad = dir.join("prefixed.safetensors");
        Tensor::write_safetensors(&[("module.conv1.weight", &t)], &bad).unwrap();
        let e = load_torchvision(&vs, &bad).unwrap_err().to_string();
        assert!(e.contains("module.conv1.weight"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
