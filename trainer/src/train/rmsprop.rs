//! RMSProp as `torch.optim.RMSprop` (no momentum, not centred, no weight decay; ε outside the
//! root as libtorch puts it), for the stage-2 policy. Written out for the same reason as
//! [`super::sgd::Sgd`]: its square averages must go into the checkpoint for an exact resume.
use super::checkpoint::OptimizerState;
use crate::{Error, Result};
use std::collections::HashMap;
use tch::{Tensor, nn};

/// Prefix of the square-average buffers in a checkpoint.
pub const SQUARE_AVG_PREFIX: &str = "rmsprop.square_avg.";

/// The optimiser over a VarStore's trainable variables.
#[derive(Debug)]
pub struct RmsProp {
    params: Vec<(String, Tensor, Tensor)>,
    alpha: f64,
    eps: f64,
}

impl RmsProp {
    /// RMSProp over the variables of `vs` that require gradients, in name order.
    pub fn new(vs: &nn::VarStore, alpha: f64, eps: f64) -> RmsProp {
        let mut params: Vec<_> = vs
            .variables()
            .into_iter()
            .filter(|(_, v)| v.requires_grad())
            .map(|(name, var)| {
                let sq = var.zeros_like();
                (name, var, sq)
            })
            .collect();
        params.sort_by(|a, b| a.0.cmp(&b.0));
        RmsProp { params, alpha, eps }
    }

    /// Clears the gradients.
    pub fn zero_grad(&mut self) {
        for (_, var, _) in &mut self.params {
            let mut g = var.grad();
            if g.defined() {
                let _ = g.detach_().zero_();
            }
        }
    }

    /// Scales the gradients so their global L2 norm is at most `max_norm` (0: no clipping);
    /// returns the norm before clipping.
    pub fn clip_grad_norm(&mut self, max_norm: f64) -> f64 {
        let _guard = tch::no_grad_guard();
        let grads: Vec<Tensor> = self
            .params
            .iter()
            .map(|(_, v, _)| v.grad())
            .filter(|g| g.defined())
            .collect();
        let norm = grads
            .iter()
            .map(|g| g.square().sum(tch::Kind::Double).double_value(&[]))
            .sum::<f64>()
            .sqrt();
        if max_norm > 0.0 && norm > max_norm {
            let scale = max_norm / (norm + 1e-6);
            for mut g in grads {
                let _ = g.g_mul_scalar_(scale);
            }
        }
        norm
    }

    /// One update: s = α·s + (1 − α)·g²; w -= lr·g / (√s + ε).
    pub fn step(&mut self, lr: f64) {
        let _guard = tch::no_grad_guard();
        for (_, var, sq) in &mut self.params {
            let g = var.grad();
            if !g.defined() {
                continue;
            }
            let _ = sq
                .g_mul_scalar_(self.alpha)
                .g_add_(&(g.square() * (1.0 - self.alpha)));
            let _ = var.g_sub_(&(&g / (sq.sqrt() + self.eps) * lr));
        }
    }
}

impl OptimizerState for RmsProp {
    fn prefix(&self) -> &'static str {
        SQUARE_AVG_PREFIX
    }

    fn state(&self) -> Vec<(String, Tensor)> {
        self.params
            .iter()
            .map(|(n, _, sq)| (format!("{SQUARE_AVG_PREFIX}{n}"), sq.shallow_clone()))
            .collect()
    }

    fn load_state(&mut self, tensors: &HashMap<String, Tensor>) -> Result<()> {
        let _guard = tch::no_grad_guard();
        for (n, _, sq) in &mut self.params {
            let key = format!("{SQUARE_AVG_PREFIX}{n}");
            let t = tensors
                .get(&key)
                .ok_or_else(|| Error::Checkpoint(format!("no square average `{key}`")))?;
            if t.size() != sq.size() {
                return Err(Error::Checkpoint(format!(
                    "`{key}` is {:?}, the variable is {:?}",
                    t.size(),
                    sq.size()
                )));
            }
            sq.copy_(t);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn matches_the_torch_rmsprop_update_by_hand() {
        let vs = nn::VarStore::new(Device::Cpu);
        let w = vs.root().var("w", &[2], nn::Init::Const(1.0));
        let mut opt = RmsProp::new(&vs, 0.9, 0.1);
        for _ in 0..2 {
            opt.zero_grad();
            (&w * 2.0).sum(Kind::Float).backward();
            opt.step(0.5);
        }
        // g = 2. Step 1: s = 0.1·4 = 0.4, w = 1 − 0.5·2/(√0.4 + 0.1) = 0.863626…
        // Step 2: s = 0.9·0.4 + 0.4 = 0.76, w -= 0.5·2/(√0.76 + 0.1).
        let s1 = 0.4f64;
        let w1 = 1.0 - 1.0 / (s1.sqrt() + 0.1);
        let s2 = 0.9 * s1 + 0.4;
        let w2 = w1 - 1.0 / (s2.sqrt() + 0.1);
        let got = f64::try_from(w.get(0)).unwrap();
        assert!((got - w2).abs() < 1e-5, "{got} vs {w2}");
        let state: HashMap<String, Tensor> = opt.state().into_iter().collect();
        let mut again = RmsProp::new(&vs, 0.9, 0.1);
        again.load_state(&state).unwrap();
        assert!(again.state()[0].1.equal(&opt.state()[0].1));
        assert!(
            again
                .load_state(&HashMap::new())
                .unwrap_err()
                .to_string()
                .contains("rmsprop.square_avg.w")
        );
        // Clipping scales the global norm down to the bound.
        opt.zero_grad();
        (&w * 30.0).sum(Kind::Float).backward();
        let before = opt.clip_grad_norm(1.0);
        assert!((before - 30.0 * 2f64.sqrt()).abs() < 1e-3);
        let after = w.grad().norm().double_value(&[]);
        assert!((after - 1.0).abs() < 1e-3, "{after}");
    }
}
