//! Mask R-CNN's box coder: a box as deltas (dx, dy, dw, dh) relative to a reference box (here
//! b_0), and back.
use tch::Tensor;

/// Widths and heights below this (pixels) are clamped so log/divide stay finite.
pub(crate) const MIN_SIDE: f64 = 1e-3;

/// Mask R-CNN's box coder: deltas (dx, dy, dw, dh) of a box relative to a reference box.
///
/// Boxes are continuous `[x0, y0, x1, y1]` with exclusive ends, so width is x1 − x0 (no
/// maskrcnn-benchmark "+1", which belongs to integer inclusive boxes; detectron2 dropped it too).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxCoder {
    /// (wx, wy, ww, wh), (10, 10, 5, 5) in Mask R-CNN.
    pub weights: [f64; 4],
    /// Upper clamp of dw, dh before exp: log(1000/16) in Mask R-CNN.
    pub clamp: f64,
}

fn centre_size(b: &Tensor) -> [Tensor; 4] {
    let x0 = b.narrow(-1, 0, 1);
    let y0 = b.narrow(-1, 1, 1);
    let w = (b.narrow(-1, 2, 1) - &x0).clamp_min(MIN_SIDE);
    let h = (b.narrow(-1, 3, 1) - &y0).clamp_min(MIN_SIDE);
    [x0 + &w * 0.5, y0 + &h * 0.5, w, h]
}

impl BoxCoder {
    /// The coder with the config's weights and Mask R-CNN's clamp.
    pub fn new(weights: [f64; 4]) -> BoxCoder {
        BoxCoder {
            weights,
            clamp: (1000.0f64 / 16.0).ln(),
        }
    }

    /// Deltas [...,4] that take `refs` [...,4] to `boxes` [...,4].
    pub fn encode(&self, boxes: &Tensor, refs: &Tensor) -> Tensor {
        let [gx, gy, gw, gh] = centre_size(boxes);
        let [rx, ry, rw, rh] = centre_size(refs);
        let [wx, wy, ww, wh] = self.weights;
        Tensor::cat(
            &[
                (gx - rx) / &rw * wx,
                (gy - ry) / &rh * wy,
                (gw / &rw).log() * ww,
                (gh / &rh).log() * wh,
            ],
            -1,
        )
    }

    /// Boxes [...,4] from deltas [...,4] relative to `refs` [...,4].
    pub fn decode(&self, deltas: &Tensor, refs: &Tensor) -> Tensor {
        let [rx, ry, rw, rh] = centre_size(refs);
        let [wx, wy, ww, wh] = self.weights;
        let d = |i| deltas.narrow(-1, i, 1);
        let cx = d(0) / wx * &rw + rx;
        let cy = d(1) / wy * &rh + ry;
        let w = (d(2) / ww).clamp_max(self.clamp).exp() * rw;
        let h = (d(3) / wh).clamp_max(self.clamp).exp() * rh;
        Tensor::cat(
            &[
                &cx - &w * 0.5,
                &cy - &h * 0.5,
                &cx + &w * 0.5,
                &cy + &h * 0.5,
            ],
            -1,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn encode_and_decode_are_inverses() {
        tch::manual_seed(5);
        let c = BoxCoder::new([10.0, 10.0, 5.0, 5.0]);
        let o = (Kind::Float, Device::Cpu);
        let refs =
            Tensor::from_slice(&[10.0f32, 20.0, 50.0, 90.0, -30.0, 5.0, 12.0, 40.0]).view([2, 4]);
        let boxes =
            Tensor::from_slice(&[0.0f32, 10.0, 80.0, 130.0, -60.0, -20.0, 30.0, 35.0]).view([2, 4]);
        let d = c.encode(&boxes, &refs);
        assert!(c.decode(&d, &refs).allclose(&boxes, 1e-4, 1e-4, false));
        // The identity box encodes to zero; the weights scale the deltas.
        assert!(c.encode(&refs, &refs).abs().max().double_value(&[]) < 1e-6);
        let dx = d.double_value(&[0, 0]);
        let want = 10.0 * ((40.0 - 30.0) / 40.0);
        assert!((dx - want).abs() < 1e-5, "{dx} vs {want}");
        // Random deltas decode then encode back ([B,classes,4] shapes broadcast).
        let r = Tensor::randn([2, 3, 4], o);
        let refs3 = refs.unsqueeze(1).expand([2, 3, 4], false);
        let back = c.encode(&c.decode(&r, &refs3), &refs3);
        assert!(back.allclose(&r, 1e-4, 1e-4, false));
        // Huge dw is clamped instead of overflowing.
        let big = Tensor::from_slice(&[0.0f32, 0.0, 1e4, 1e4]).view([1, 4]);
        let out = c.decode(&big, &refs.narrow(0, 0, 1));
        assert!(out.isfinite().all().int64_value(&[]) == 1);
    }
}
