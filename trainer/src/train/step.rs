//! One optimiser step's forward and backward passes, whole or in micro-batches whose gradients
//! accumulate: each micro-batch's loss is weighted by its share of the batch, so the gradient
//! is the whole batch's (every loss term is a mean over episodes, `model::loss`).
use crate::model::{Targets, TemporalMaskRcnn};
use crate::{Error, Result};
use tch::{Kind, Tensor};

/// The losses and train accuracy of one step, means over the whole batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLosses {
    /// Weighted total (what was backpropagated).
    pub total: f64,
    /// Cross-entropy.
    pub class: f64,
    /// Smooth-L1 of the box deltas.
    pub box_reg: f64,
    /// Mask BCE.
    pub mask: f64,
    /// Share of (episode, step) class predictions that are right.
    pub acc: f64,
    /// The aligned fusion's depth loss (None for the paper's fusion).
    pub depth: Option<f64>,
}

/// What a step's rows are given as: `f(start, n)` returns rows `start..start+n`.
pub enum StepInput<'a> {
    /// Frames [n,S,3,H,W], through the whole model.
    Frames(&'a dyn Fn(usize, usize) -> Result<Tensor>),
    /// The frozen trunk's C4 maps [n,S,C4,h,w] ([`crate::train::c4_cache`]), through the
    /// layers after it.
    C4(&'a dyn Fn(usize, usize) -> Result<Tensor>),
}

/// Runs forward and backward over `b` episodes in micro-batches of `micro` (the last may be
/// smaller), adding to the gradients already in the model's variables (the caller zeroes them
/// before and steps after). A non-finite loss is an error before anything is backpropagated
/// from it.
pub fn accumulate(
    model: &TemporalMaskRcnn,
    input: StepInput,
    motion: &Tensor,
    b0: &Tensor,
    targets: &Targets,
    micro: usize,
) -> Result<StepLosses> {
    let b = usize::try_from(b0.size()[0]).unwrap_or(0);
    let micro = micro.clamp(1, b.max(1));
    let mut sum = StepLosses {
        total: 0.0,
        class: 0.0,
        box_reg: 0.0,
        mask: 0.0,
        acc: 0.0,
        depth: None,
    };
    for start in (0..b).step_by(micro) {
        let n = micro.min(b - start);
        let (s, k) = (start as i64, n as i64);
        let whole = n == b;
        let (b0_i, motion_i, targets_i) = if whole {
            (
                b0.shallow_clone(),
                motion.shallow_clone(),
                targets.narrow(0, k),
            )
        } else {
            (
                b0.narrow(0, s, k),
                motion.narrow(0, s, k),
                targets.narrow(s, k),
            )
        };
        let out = match &input {
            StepInput::Frames(f) => {
                model.forward_train(&f(start, n)?, &motion_i, &b0_i, &targets_i, true)?
            }
            StepInput::C4(f) => {
                model.forward_train_c4(&f(start, n)?, &motion_i, &b0_i, &targets_i, true)?
            }
        };
        let total = out.losses.total.double_value(&[]);
        if !total.is_finite() {
            return Err(Error::Diverged {
                step: None,
                epoch: None,
                loss: total,
            });
        }
        // The whole batch at once backpropagates the loss as it is (bit-identical to a run
        // without micro-batches); a part is weighted by its share.
        let w = n as f64 / b as f64;
        if whole {
            out.losses.total.backward();
        } else {
            (&out.losses.total * w).backward();
        }
        let acc = out
            .class_logits
            .argmax(-1, false)
            .eq_tensor(
                &targets_i
                    .class
                    .to_device(out.class_logits.device())
                    .unsqueeze(1),
            )
            .to_kind(Kind::Float)
            .mean(Kind::Float)
            .double_value(&[]);
        sum.total += w * total;
        sum.class += w * out.losses.class.double_value(&[]);
        sum.box_reg += w * out.losses.box_reg.double_value(&[]);
        sum.mask += w * out.losses.mask.double_value(&[]);
        sum.acc += w * acc;
        if let Some(d) = &out.depth_loss {
            *sum.depth.get_or_insert(0.0) += w * d.double_value(&[]);
        }
    }
    Ok(sum)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::{ModelConfig, NormKind};
    use tch::{Device, nn};

    fn grads(vs: &nn::VarStore) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .map(|(n, t)| (n, t.grad().copy()))
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// With frozen BatchNorm, micro-batches of 1, 2 and 3 (3 + 1: uneven) accumulate the
    /// gradient of the whole batch of 4, and report its losses.
    #[test]
    fn micro_batches_accumulate_the_whole_batch_gradient() {
        tch::set_num_threads(1);
        let mut cfg = crate::model::config::fixture();
        cfg.backbone.norm = NormKind::FrozenBn;
        let (b, s) = (4i64, 3i64);
        let (h, w) = (cfg.input.height, cfg.input.width);
        tch::manual_seed(7);
        let o = (Kind::Float, Device::Cpu);
        let frames = Tensor::rand([b, s, 3, h, w], o);
        let x0 = Tensor::rand([b, 1], o) * (w as f64 / 2.0);
        let y0 = Tensor::rand([b, 1], o) * (h as f64 / 2.0);
        let b0 = Tensor::cat(&[&x0, &y0, &(&x0 + 12.0), &(&y0 + 10.0)], 1);
        let m = cfg.mask.size;
        let targets = Targets {
            class: Tensor::from_slice(&[0i64, 3, 5, 7]),
            amodal_box: &b0 + Tensor::from_slice(&[-2.0f32, -1.0, 3.0, 2.0]).view([1, 4]),
            mask: Tensor::rand([b, m, m], o).ge(0.5).to_kind(Kind::Float),
            depth: Tensor::full([b], 2.0, o),
        };
        let motion = crate::model::still(b, s);
        let run = |micro: usize, cfg: &ModelConfig| {
            tch::manual_seed(1);
            let vs = nn::VarStore::new(Device::Cpu);
            let model = TemporalMaskRcnn::new(&vs, cfg).unwrap();
            let f = |start: usize, n: usize| Ok(frames.narrow(0, start as i64, n as i64));
            let l =
                accumulate(&model, StepInput::Frames(&f), &motion, &b0, &targets, micro).unwrap();
            (l, grads(&vs))
        };
        let (whole, g) = run(4, &cfg);
        assert!(whole.total > 0.0 && !g.is_empty());
        for micro in [1, 2, 3] {
            let (l, gm) = run(micro, &cfg);
            assert!(
                (l.total - whole.total).abs() < 1e-5 * whole.total,
                "{micro}: {l:?} vs {whole:?}"
            );
            assert!(
                (l.acc - whole.acc).abs() < 1e-6,
                "{micro}: {l:?} vs {whole:?}"
            );
            let mut worst = 0.0f64;
            for ((name, a), (_, c)) in g.iter().zip(&gm) {
                let scale = a.abs().max().double_value(&[]).max(1e-6);
                let d = (a - c).abs().max().double_value(&[]) / scale;
                assert!(
                    d < 1e-4,
                    "micro {micro}: {name} differs by {d:e} (relative)"
                );
                worst = worst.max(d);
            }
            println!("micro-batch {micro}: worst relative gradient difference {worst:e}");
        }
        // Trained BatchNorm normalises with each micro-batch's statistics: another gradient
        // (the documented difference), which this comparison would see.
        cfg.backbone.norm = NormKind::BatchNorm;
        let (_, g) = run(4, &cfg);
        let (_, gm) = run(2, &cfg);
        let moved = g.iter().zip(&gm).any(|((_, a), (_, c))| {
            let scale = a.abs().max().double_value(&[]).max(1e-6);
            (a - c).abs().max().double_value(&[]) / scale > 1e-2
        });
        assert!(
            moved,
            "batch statistics over 2 of 4 episodes changed no gradient"
        );
    }
}
