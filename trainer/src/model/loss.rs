//! The per-step loss: cross-entropy + smooth-L1 on the GT class's box deltas + per-pixel BCE on
//! the GT class's mask logits, each averaged over the batch, then averaged over the steps.
use super::config::LossConfig;
use super::heads::select_class;
use tch::{Kind, Reduction, Tensor};

/// The head outputs of S steps for B episodes, flattened step-major as [B·S, …] (row b·S + s).
#[derive(Debug)]
pub struct HeadOutputs {
    /// Class logits [B·S, classes].
    pub class_logits: Tensor,
    /// Box deltas relative to b_0 [B·S, classes, 4].
    pub box_deltas: Tensor,
    /// Mask logits in the amodal box [B·S, classes, M, M].
    pub mask_logits: Tensor,
}

impl HeadOutputs {
    /// The outputs in fp32 (those of a bf16 forward pass are bf16; fp32 ones are kept as they
    /// are, no copy).
    pub fn to_float(&self) -> HeadOutputs {
        HeadOutputs {
            class_logits: self.class_logits.to_kind(Kind::Float),
            box_deltas: self.box_deltas.to_kind(Kind::Float),
            mask_logits: self.mask_logits.to_kind(Kind::Float),
        }
    }
}

/// The loss terms (0-d tensors, `total` differentiable) and the total per step.
#[derive(Debug)]
pub struct Losses {
    /// Weighted sum of the three terms, averaged over steps.
    pub total: Tensor,
    /// Cross-entropy, averaged over steps.
    pub class: Tensor,
    /// Smooth-L1 on the deltas (summed over the 4 coordinates, mean over episodes).
    pub box_reg: Tensor,
    /// Per-pixel BCE (mean over pixels and episodes).
    pub mask: Tensor,
    /// The weighted total of each step [S] (detached), for curves.
    pub per_step: Tensor,
}

/// Loss of S steps: `out` rows b·S + s; targets per episode: `class` [B] (Int64), `deltas` [B,4]
/// (the encoded GT amodal box), `mask` [B,M,M] in {0,1} — the same for every step, since every
/// step predicts the first frame's target.
pub fn temporal_loss(
    out: &HeadOutputs,
    class: &Tensor,
    deltas: &Tensor,
    mask: &Tensor,
    steps: i64,
    cfg: &LossConfig,
) -> Losses {
    let b = class.size()[0];
    // Targets repeated per step in the same row order as the outputs.
    let rep = |t: &Tensor| t.repeat_interleave_self_int(steps, 0, None::<i64>);
    let cls = rep(&class.to_kind(Kind::Int64));
    let ce = out
        .class_logits
        .to_kind(Kind::Float)
        .cross_entropy_loss::<Tensor>(&cls, None, Reduction::None, -100, 0.0)
        .view([b, steps]);
    // maskrcnn-benchmark: smooth-L1 summed over coordinates, divided by the number of RoIs.
    let sl1 = select_class(&out.box_deltas, &cls)
        .smooth_l1_loss(&rep(deltas), Reduction::None, cfg.smooth_l1_beta)
        .sum_dim_intlist([1i64].as_slice(), false, Kind::Float)
        .view([b, steps]);
    let bce = select_class(&out.mask_logits, &cls)
        .binary_cross_entropy_with_logits::<Tensor>(&rep(mask), None, None, Reduction::None)
        .mean_dim([1i64, 2].as_slice(), false, Kind::Float)
        .view([b, steps]);
    // Mean over episodes gives per-step terms [S]; the loss is their mean over steps.
    let step_mean = |t: Tensor| t.mean_dim([0i64].as_slice(), false, Kind::Float);
    let (ce, sl1, bce) = (step_mean(ce), step_mean(sl1), step_mean(bce));
    let per_step = &ce * cfg.class_weight + &sl1 * cfg.box_weight + &bce * cfg.mask_weight;
    Losses {
        total: per_step.mean(Kind::Float),
        class: ce.mean(Kind::Float),
        box_reg: sl1.mean(Kind::Float),
        mask: bce.mean(Kind::Float),
        per_step: per_step.detach(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn average_of_per_step_losses() {
        tch::manual_seed(2);
        let o = (Kind::Float, Device::Cpu);
        let (b, s, k, m) = (2i64, 3i64, 8i64, 4i64);
        let out = HeadOutputs {
            class_logits: Tensor::randn([b * s, k], o),
            box_deltas: Tensor::randn([b * s, k, 4], o),
            mask_logits: Tensor::randn([b * s, k, m, m], o),
        };
        let class = Tensor::from_slice(&[3i64, 6]);
        let deltas = Tensor::randn([b, 4], o);
        let mask = Tensor::rand([b, m, m], o).ge(0.5).to_kind(Kind::Float);
        let cfg = LossConfig {
            class_weight: 1.0,
            box_weight: 2.0,
            mask_weight: 0.5,
            smooth_l1_beta: 1.0,
            first_step: 0,
        };
        let l = temporal_loss(&out, &class, &deltas, &mask, s, &cfg);
        assert_eq!(l.per_step.size(), vec![s]);

        // The same numbers step by step with the stock reductions.
        let mut total = 0.0;
        for t in 0..s {
            let rows = Tensor::from_slice(&[t, s + t]);
            let lg = out.class_logits.index_select(0, &rows);
            let ce = lg.cross_entropy_for_logits(&class).double_value(&[]);
            let d = select_class(&out.box_deltas.index_select(0, &rows), &class);
            let sl1 = d
                .smooth_l1_loss(&deltas, Reduction::Sum, 1.0)
                .double_value(&[])
                / b as f64;
            let ml = select_class(&out.mask_logits.index_select(0, &rows), &class);
            let bce = ml
                .binary_cross_entropy_with_logits::<Tensor>(&mask, None, None, Reduction::Mean)
                .double_value(&[]);
            let step = ce + 2.0 * sl1 + 0.5 * bce;
            assert!((l.per_step.double_value(&[t]) - step).abs() < 1e-5);
            total += step / s as f64;
        }
        assert!((l.total.double_value(&[]) - total).abs() < 1e-5);
    }
}
