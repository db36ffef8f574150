//! One-layer convolutional GRU (GRU-RCN, Ballas et al. 2016) fusing C4 maps over steps.
//!
//! z, r = σ(conv_zr([x, h])), h̃ = tanh(conv_h([x, r ⊙ h])), h' = (1 − z) ⊙ h + z ⊙ h̃, with
//! zero-padded "same" convolutions, so the fused map keeps the C4 size. Concatenating [x, h] into
//! one convolution per gate group is the common implementation and equals separate W∗x + U∗h.
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// The conv-GRU cell: variables `gates` (z and r) and `candidate` below its path.
#[derive(Debug)]
pub struct ConvGru {
    gates: nn::Conv2D,
    candidate: nn::Conv2D,
    /// Hidden channels (= fused map channels).
    pub hidden: i64,
}

impl ConvGru {
    /// A cell from `input` channels to `hidden` channels with an odd `kernel`; the update
    /// gate's bias starts at `update_bias` (0: PyTorch's default initialisation kept).
    pub fn new(p: &nn::Path, input: i64, hidden: i64, kernel: i64, update_bias: f64) -> ConvGru {
        let cfg = nn::ConvConfig {
            padding: kernel / 2,
            ..Default::default()
        };
        let gates = nn::conv2d(p / "gates", input + hidden, 2 * hidden, kernel, cfg);
        match &gates.bs {
            // z is the first `hidden` output channels (see `step`).
            Some(bs) if update_bias != 0.0 => tch::no_grad(|| {
                let _ = bs.narrow(0, 0, hidden).fill_(update_bias);
            }),
            _ => {}
        }
        ConvGru {
            gates,
            candidate: nn::conv2d(p / "candidate", input + hidden, hidden, kernel, cfg),
            hidden,
        }
    }

    /// The zero state [B, hidden, h, w] for maps of size (h, w).
    pub fn zero_state(&self, batch: i64, h: i64, w: i64, device: tch::Device) -> Tensor {
        Tensor::zeros([batch, self.hidden, h, w], (Kind::Float, device))
    }

    /// One step: input map `x` [B,C,h,w] and state `h` [B,hidden,h,w] → the new state.
    pub fn step(&self, x: &Tensor, h: &Tensor) -> Tensor {
        let zr = self.gates.forward(&Tensor::cat(&[x, h], 1)).sigmoid();
        let parts = zr.chunk(2, 1);
        let (z, r) = (&parts[0], &parts[1]);
        let cand = self
            .candidate
            .forward(&Tensor::cat(&[x, &(r * h)], 1))
            .tanh();
        h * (1.0 - z) + cand * z
    }

    /// Runs the steps of `xs` [B,S,C,h,w] from the zero state; output s [B,S,hidden,h,w] has
    /// seen inputs 0..=s only.
    pub fn seq(&self, xs: &Tensor) -> Tensor {
        let s = xs.size();
        let mut h = self.zero_state(s[0], s[3], s[4], xs.device());
        let mut outs = Vec::with_capacity(s[1] as usize);
        for t in 0..s[1] {
            h = self.step(&xs.select(1, t), &h);
            outs.push(h.shallow_clone());
        }
        Tensor::stack(&outs, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn state_shapes_and_causality() {
        tch::manual_seed(1);
        let vs = nn::VarStore::new(Device::Cpu);
        let g = ConvGru::new(&(vs.root() / "gru"), 6, 5, 3, 0.0);
        let names = vs.variables();
        for n in ["gru.gates.weight", "gru.gates.bias", "gru.candidate.weight"] {
            assert!(names.contains_key(n), "{n}");
        }
        let xs = Tensor::randn([2, 4, 6, 3, 7], (Kind::Float, Device::Cpu));
        let h0 = g.zero_state(2, 3, 7, Device::Cpu);
        assert_eq!(h0.size(), vec![2, 5, 3, 7]);
        let h1 = g.step(&xs.select(1, 0), &h0);
        assert_eq!(h1.size(), vec![2, 5, 3, 7]);
        let ys = g.seq(&xs);
        assert_eq!(ys.size(), vec![2, 4, 5, 3, 7]);
        assert!(ys.select(1, 0).allclose(&h1, 1e-6, 1e-6, false));

        // Changing frame 2 leaves outputs 0 and 1 bit-identical and changes 2 and 3.
        let xs2 = xs.copy();
        let _ = xs2.select(1, 2).fill_(3.0);
        let ys2 = g.seq(&xs2);
        for t in 0..2 {
            assert!(
                ys.select(1, t).equal(&ys2.select(1, t)),
                "step {t} saw the future"
            );
        }
        for t in 2..4 {
            let d = (ys.select(1, t) - ys2.select(1, t))
                .abs()
                .max()
                .double_value(&[]);
            assert!(d > 1e-4, "step {t} ignored frame 2");
        }
        // The state is a convex mix of tanh outputs: bounded by 1.
        assert!(ys.abs().max().double_value(&[]) <= 1.0);
    }

    #[test]
    fn a_negative_update_bias_makes_a_fresh_cell_keep_its_state() {
        let change = |bias: f64| {
            tch::manual_seed(3);
            let vs = nn::VarStore::new(Device::Cpu);
            let g = ConvGru::new(&(vs.root() / "gru"), 6, 5, 3, bias);
            let b = vs.variables()["gru.gates.bias"].copy();
            if bias != 0.0 {
                assert!(b.narrow(0, 0, 5).eq(bias).all().int64_value(&[]) == 1);
            }
            let xs = Tensor::randn([2, 2, 6, 3, 7], (Kind::Float, Device::Cpu));
            let ys = g.seq(&xs);
            (ys.select(1, 1) - ys.select(1, 0))
                .abs()
                .mean(Kind::Float)
                .double_value(&[])
        };
        // With z ≈ σ(−3) ≈ 0.05 the second step moves the state far less than with z ≈ 0.5.
        assert!(change(-3.0) < 0.3 * change(0.0));
    }
}
