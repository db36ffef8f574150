//! SGD as `torch.optim.SGD` (momentum, L2 weight decay, no dampening, no Nesterov), written out
//! because tch's optimiser keeps its momentum buffers inside libtorch where a checkpoint cannot
//! reach them. Here they are ordinary tensors, saved and restored with the
//! weights, so a resumed run takes exactly the steps an uninterrupted one takes.
use crate::model::config::StageConfig;
use crate::{Error, Result};
use std::collections::HashMap;
use tch::{Tensor, nn};

/// Prefix of the momentum buffers in a checkpoint.
pub const MOMENTUM_PREFIX: &str = "sgd.momentum.";

/// One optimised variable.
#[derive(Debug)]
struct Param {
    name: String,
    var: Tensor,
    decay: bool,
    momentum: Tensor,
}

/// The optimiser over a VarStore's trainable variables.
#[derive(Debug)]
pub struct Sgd {
    params: Vec<Param>,
    momentum: f64,
    weight_decay: f64,
}

impl Sgd {
    /// SGD over the variables of `vs` that require gradients (name order) with `cfg`'s momentum and decay.
    /// Without `decay_bias_and_norm`, 1-D parameters (biases, norm scales) get no weight decay,
    /// as maskrcnn-benchmark's `WEIGHT_DECAY_BIAS = 0`.
    pub fn new(vs: &nn::VarStore, cfg: &StageConfig) -> Sgd {
        // requires_grad, not tch's trainable list: `freeze_at` switches it off per variable.
        let mut params: Vec<Param> = vs
            .variables()
            .into_iter()
            .filter(|(_, v)| v.requires_grad())
            .map(|(name, var)| Param {
                decay: cfg.decay_bias_and_norm || var.dim() > 1,
                momentum: var.zeros_like(),
                name,
                var,
            })
            .collect();
        params.sort_by(|a, b| a.name.cmp(&b.name));
        Sgd {
            params,
            momentum: cfg.momentum,
            weight_decay: cfg.weight_decay,
        }
    }

    /// Variables optimised.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether nothing is optimised (everything frozen).
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Clears the gradients.
    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            let mut g = p.var.grad();
            if g.defined() {
                let _ = g.detach_().zero_();
            }
        }
    }

    /// One update with learning rate `lr`: d = g + wd·w; m = μ·m + d; w -= lr·m.
    pub fn step(&mut self, lr: f64) {
        let _guard = tch::no_grad_guard();
        for p in &mut self.params {
            let g = p.var.grad();
            if !g.defined() {
                continue;
            }
            let d = if p.decay && self.weight_decay != 0.0 {
                g + &p.var * self.weight_decay
            } else {
                g
            };
            let _ = p.momentum.g_mul_scalar_(self.momentum).g_add_(&d);
            let _ = p.var.g_sub_(&(&p.momentum * lr));
        }
    }
}

impl super::checkpoint::OptimizerState for Sgd {
    fn prefix(&self) -> &'static str {
        MOMENTUM_PREFIX
    }

    /// The momentum buffers, named `sgd.momentum.<variable>`.
    fn state(&self) -> Vec<(String, Tensor)> {
        self.params
            .iter()
            .map(|p| {
                (
                    format!("{MOMENTUM_PREFIX}{}", p.name),
                    p.momentum.shallow_clone(),
                )
            })
            .collect()
    }

    /// Restores the buffers from `tensors` (as `state` names them); every buffer must be
    /// there with its variable's shape.
    fn load_state(&mut self, tensors: &HashMap<String, Tensor>) -> Result<()> {
        let _guard = tch::no_grad_guard();
        for p in &mut self.params {
            let key = format!("{MOMENTUM_PREFIX}{}", p.name);
            let t = tensors
                .get(&key)
                .ok_or_else(|| Error::Checkpoint(format!("no momentum buffer `{key}`")))?;
            if t.size() != p.momentum.size() {
                return Err(Error::Checkpoint(format!(
                    "`{key}` is {:?}, the variable is {:?}",
                    t.size(),
                    p.momentum.size()
                )));
            }
            p.momentum.copy_(t);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::checkpoint::OptimizerState;
    use tch::{Device, Kind};

    #[test]
    fn matches_the_torch_sgd_update_by_hand() {
        let vs = nn::VarStore::new(Device::Cpu);
        let w = vs.root().var("w", &[2, 2], nn::Init::Const(1.0));
        let b = vs.root().var("b", &[2], nn::Init::Const(1.0));
        let mut cfg = crate::model::config::fixture().training.stage1;
        cfg.momentum = 0.5;
        cfg.weight_decay = 0.1;
        cfg.decay_bias_and_norm = false;
        let mut sgd = Sgd::new(&vs, &cfg);
        assert_eq!(sgd.len(), 2);
        for _ in 0..2 {
            sgd.zero_grad();
            let loss = (&w * 2.0).sum(Kind::Float) + (&b * 3.0).sum(Kind::Float);
            loss.backward();
            sgd.step(0.1);
        }
        // w: d = 2 + 0.1·w. Step 1: m = 2.1, w = 1 − 0.21 = 0.79.
        // Step 2: d = 2.079, m = 0.5·2.1 + 2.079 = 3.129, w = 0.79 − 0.3129 = 0.4771.
        let wv = f64::try_from(w.get(0).get(0)).unwrap();
        assert!((wv - 0.4771).abs() < 1e-6, "{wv}");
        // b (1-D: no decay): m = 3, b = 0.7; m = 4.5, b = 0.25.
        let bv = f64::try_from(b.get(0)).unwrap();
        assert!((bv - 0.25).abs() < 1e-6, "{bv}");
        // The buffers round-trip.
        let state: HashMap<String, Tensor> = sgd.state().into_iter().collect();
        let mut again = Sgd::new(&vs, &cfg);
        again.load_state(&state).unwrap();
        assert!(again.state()[0].1.equal(&sgd.state()[0].1));
        let empty = HashMap::new();
        assert!(
            again
                .load_state(&empty)
                .unwrap_err()
                .to_string()
                .contains("sgd.momentum.b")
        );
    }
}
