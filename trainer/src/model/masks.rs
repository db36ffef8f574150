//! Amodal masks between the head's box-relative M×M grid and the canvas: pasting predicted
//! probabilities into their boxes on the canvas, and cropping canvas masks to the M×M targets.
use super::box_coder::MIN_SIDE;
use super::roi::RoiAlign;
use crate::{Error, Result};
use evr_core::canvas::Canvas;
use tch::{Kind, Tensor};

pub(crate) fn check_boxes(what: &str, boxes: &Tensor, k: i64) -> Result<()> {
    if boxes.size() != [k, 4] {
        return Err(Error::Shape(format!(
            "{what}: boxes {:?}, want [{k}, 4]",
            boxes.size()
        )));
    }
    Ok(())
}

/// Pastes mask probabilities `probs` [K,M,M] (box coordinates) into boxes `boxes` [K,4] (image
/// pixel coordinates of `canvas`'s image) on the canvas: [K, H + 2b, W + 2b] probabilities, zero
/// outside the box. detectron2's `_do_paste_mask`: bilinear, half-pixel centres, zero padding;
/// threshold at 0.5 for a binary mask.
pub fn paste_masks(probs: &Tensor, boxes: &Tensor, canvas: &Canvas) -> Result<Tensor> {
    let s = probs.size();
    if s.len() != 3 {
        return Err(Error::Shape(format!(
            "paste_masks: masks {s:?}, want [K, M, M]"
        )));
    }
    let k = s[0];
    check_boxes("paste_masks", boxes, k)?;
    let dev = probs.device();
    let (hc, wc) = (canvas.canvas_height() as i64, canvas.canvas_width() as i64);
    let b = boxes_on_canvas(boxes, canvas);
    let host = Vec::<f64>::try_from(
        b.to_kind(Kind::Double)
            .to_device(tch::Device::Cpu)
            .reshape([-1]),
    )?;
    let probs = probs.to_kind(Kind::Float);
    // Only the pixels near a box can be non-zero (a sample more than one mask cell outside
    // reads only the zero padding), so each box samples its own window of the canvas and the
    // rest stays exactly 0; each pixel's grid coordinate is computed by the same operations as
    // over the whole canvas, so the window's values are the same bits.
    let out = Tensor::zeros([k, hc, wc], (Kind::Float, dev));
    for i in 0..k {
        let r = &host[4 * i as usize..4 * i as usize + 4];
        // A box that is not finite makes every grid coordinate NaN: the whole canvas.
        let finite = r.iter().all(|v| v.is_finite());
        let (xa, xb) = paste_window(r[0], r[2], s[2], wc, finite);
        let (ya, yb) = paste_window(r[1], r[3], s[1], hc, finite);
        if xb <= xa || yb <= ya {
            continue;
        }
        let bi = b.narrow(0, i, 1);
        let x0 = bi.narrow(1, 0, 1);
        let y0 = bi.narrow(1, 1, 1);
        let bw = (bi.narrow(1, 2, 1) - &x0).clamp_min(MIN_SIDE);
        let bh = (bi.narrow(1, 3, 1) - &y0).clamp_min(MIN_SIDE);
        let (nw, nh) = (xb - xa, yb - ya);
        let u = Tensor::arange_start(xa, xb, (Kind::Float, dev)).view([1, nw]) + 0.5;
        let v = Tensor::arange_start(ya, yb, (Kind::Float, dev)).view([1, nh]) + 0.5;
        let gx = ((u - x0) / bw * 2.0 - 1.0)
            .view([1, 1, nw])
            .expand([1, nh, nw], false);
        let gy = ((v - y0) / bh * 2.0 - 1.0)
            .view([1, nh, 1])
            .expand([1, nh, nw], false);
        let grid = Tensor::stack(&[gx, gy], -1);
        // interpolation 0 = bilinear, padding 0 = zeros, align_corners = false.
        let window = probs
            .narrow(0, i, 1)
            .unsqueeze(1)
            .f_grid_sampler_2d(&grid, 0, 0, false)?;
        out.narrow(0, i, 1)
            .narrow(1, ya, nh)
            .narrow(2, xa, nw)
            .copy_(&window.squeeze_dim(1));
    }
    Ok(out)
}

/// The canvas pixels `[a, b)` along one axis (`len` pixels) that a box side `[lo, hi]` (canvas
/// coordinates) pasted from `cells` mask cells can make non-zero: the box widened by a cell
/// (bilinear reach is half a cell) and 2 pixels for rounding; the whole axis unless `finite`.
fn paste_window(lo: f64, hi: f64, cells: i64, len: i64, finite: bool) -> (i64, i64) {
    if !finite {
        return (0, len);
    }
    let side = (hi - lo).max(MIN_SIDE);
    let cell = side / cells.max(1) as f64;
    let clamp = |v: f64| v.clamp(0.0, len as f64) as i64;
    (
        clamp((lo - cell).floor() - 2.0),
        clamp((lo + side + cell).ceil() + 2.0),
    )
}

/// Mask targets [K,M,M] in {0,1}: canvas masks `masks` [K, H+2b, W+2b] cropped to `boxes` [K,4]
/// (image coordinates) and resized, as detectron2's `crop_and_resize` (aligned RoIAlign, ≥ 0.5).
pub fn crop_mask_targets(
    masks: &Tensor,
    boxes: &Tensor,
    canvas: &Canvas,
    size: i64,
) -> Result<Tensor> {
    let s = masks.size();
    let want = [canvas.canvas_height() as i64, canvas.canvas_width() as i64];
    if s.len() != 3 || s[1..] != want {
        return Err(Error::Shape(format!(
            "crop_mask_targets: masks {s:?}, want [K, {}, {}]",
            want[0], want[1]
        )));
    }
    check_boxes("crop_mask_targets", boxes, s[0])?;
    let m = crop_mask_targets_roi(size).apply(
        &masks.to_kind(Kind::Float).unsqueeze(1),
        &boxes_on_canvas(boxes, canvas),
        None,
    )?;
    Ok(binarise_targets(&m))
}

/// The RoIAlign of [`crop_mask_targets`]: aligned, adaptive sampling, canvas pixels.
pub(crate) fn crop_mask_targets_roi(size: i64) -> RoiAlign {
    RoiAlign {
        output_size: size,
        spatial_scale: 1.0,
        sampling_ratio: 0,
        aligned: true,
    }
}

/// Image-coordinate boxes [K,4] as float canvas coordinates.
pub(crate) fn boxes_on_canvas(boxes: &Tensor, canvas: &Canvas) -> Tensor {
    boxes.to_kind(Kind::Float) + canvas.border as f64
}

/// Pooled masks [K,1,M,M] → targets [K,M,M] in {0,1} (≥ 0.5).
pub(crate) fn binarise_targets(pooled: &Tensor) -> Tensor {
    pooled.squeeze_dim(1).ge(0.5).to_kind(Kind::Float)
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;

    /// An ellipse canvas mask filling its box (image coordinates) on a small canvas.
    pub(crate) fn ellipse(canvas: &Canvas, b: [f32; 4]) -> Tensor {
        let (hc, wc) = (
            canvas.canvas_height() as usize,
            canvas.canvas_width() as usize,
        );
        let o = canvas.border as f32;
        let (cx, cy) = ((b[0] + b[2]) / 2.0 + o, (b[1] + b[3]) / 2.0 + o);
        let (rx, ry) = ((b[2] - b[0]) / 2.0, (b[3] - b[1]) / 2.0);
        let mut v = vec![0f32; hc * wc];
        for y in 0..hc {
            for x in 0..wc {
                let (dx, dy) = ((x as f32 + 0.5 - cx) / rx, (y as f32 + 0.5 - cy) / ry);
                if dx * dx + dy * dy <= 1.0 {
                    v[y * wc + x] = 1.0;
                }
            }
        }
        Tensor::from_slice(&v).view([1, hc as i64, wc as i64])
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::ellipse;
    use super::*;

    /// The paste over the whole canvas at once (the implementation before the windows).
    fn paste_whole_canvas(probs: &Tensor, boxes: &Tensor, canvas: &Canvas) -> Tensor {
        let k = probs.size()[0];
        let (hc, wc) = (canvas.canvas_height() as i64, canvas.canvas_width() as i64);
        let b = boxes.to_kind(Kind::Float) + canvas.border as f64;
        let x0 = b.narrow(1, 0, 1);
        let y0 = b.narrow(1, 1, 1);
        let bw = (b.narrow(1, 2, 1) - &x0).clamp_min(MIN_SIDE);
        let bh = (b.narrow(1, 3, 1) - &y0).clamp_min(MIN_SIDE);
        let u = Tensor::arange(wc, (Kind::Float, probs.device())).view([1, wc]) + 0.5;
        let v = Tensor::arange(hc, (Kind::Float, probs.device())).view([1, hc]) + 0.5;
        let gx = ((u - x0) / bw * 2.0 - 1.0)
            .view([k, 1, wc])
            .expand([k, hc, wc], false);
        let gy = ((v - y0) / bh * 2.0 - 1.0)
            .view([k, hc, 1])
            .expand([k, hc, wc], false);
        let grid = Tensor::stack(&[gx, gy], -1);
        probs
            .to_kind(Kind::Float)
            .unsqueeze(1)
            .grid_sampler_2d(&grid, 0, 0, false)
            .squeeze_dim(1)
    }

    #[test]
    fn pasting_box_windows_gives_the_whole_canvas_bits() {
        let canvas = Canvas {
            width: 80,
            height: 60,
            border: 14,
        };
        tch::manual_seed(3);
        // Image coordinates: inside, across the border, past the canvas, tiny, inverted,
        // fractional, wholly outside, and not finite.
        let boxes: [[f32; 4]; 9] = [
            [10.0, 8.0, 50.0, 40.0],
            [-14.0, -14.0, 94.0, 74.0],
            [-40.0, 20.5, 12.25, 90.0],
            [33.3, 21.7, 33.9, 22.1],
            [60.0, 50.0, 20.0, 10.0],
            [0.1, 59.9, 79.9, 60.2],
            [200.0, 200.0, 260.0, 240.0],
            [5.0, 5.0, 5.0, 5.0],
            [f32::NAN, 3.0, 30.0, 40.0],
        ];
        let flat: Vec<f32> = boxes.iter().flatten().copied().collect();
        let bt = Tensor::from_slice(&flat).view([9, 4]);
        for m in [14, 28, 5] {
            let probs = Tensor::rand([9, m, m], (Kind::Float, tch::Device::Cpu));
            let want = paste_whole_canvas(&probs, &bt, &canvas);
            let got = paste_masks(&probs, &bt, &canvas).unwrap();
            assert_eq!(got.size(), want.size());
            // Bit for bit, NaNs included (`equal` would call NaN unequal to itself).
            let (a, b) = (
                Vec::<f32>::try_from(got.reshape([-1])).unwrap(),
                Vec::<f32>::try_from(want.reshape([-1])).unwrap(),
            );
            let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());

            assert!(same, "mask size {m}");
            assert!(want.narrow(0, 0, 1).sum(Kind::Float).double_value(&[]) > 0.0);
        }
    }

    #[test]
    fn crop_then_paste_recovers_an_amodal_mask_beyond_the_image() {
        let canvas = Canvas {
            width: 60,
            height: 40,
            border: 12,
        };
        // Reaches 10 px left of and 8 px below the image, onto the border.
        let b = [-10.0f32, 6.0, 30.0, 48.0];
        let m = ellipse(&canvas, b);
        let bt = Tensor::from_slice(&b).view([1, 4]);
        let t = crop_mask_targets(&m, &bt, &canvas, 28).unwrap();
        assert_eq!(t.size(), vec![1, 28, 28]);
        // Corners of the box are outside the ellipse, the centre inside.
        assert_eq!(t.double_value(&[0, 0, 0]), 0.0);
        assert_eq!(t.double_value(&[0, 14, 14]), 1.0);
        let p = paste_masks(&t, &bt, &canvas).unwrap();
        assert_eq!(p.size(), vec![1, 64, 84]);
        let pm = p.ge(0.5).to_kind(Kind::Float);
        let inter = (&pm * &m).sum(Kind::Float).double_value(&[]);
        let union = (&pm + &m).clamp_max(1.0).sum(Kind::Float).double_value(&[]);
        assert!(inter / union > 0.9, "IoU {}", inter / union);
        // Nothing outside the box.
        let outside = p.narrow(2, 0, 1).sum(Kind::Float).double_value(&[])
            + p.narrow(1, 62, 2).sum(Kind::Float).double_value(&[]);
        assert_eq!(outside, 0.0);
        assert!(paste_masks(&t, &bt.view([4]), &canvas).is_err());
        assert!(crop_mask_targets(&m.narrow(1, 0, 10), &bt, &canvas, 14).is_err());
    }
}
