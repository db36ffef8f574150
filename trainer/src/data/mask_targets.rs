//! The loader's mask targets: [`masks::crop_mask_targets`] for u8 canvas masks, without turning
//! whole canvases into floats. At paper size a batch's canvases are 27 MB of floats, and
//! converting and copying them was most of the loader's work after decoding.
use crate::model::masks::{self, crop_mask_targets_roi};
use crate::{Error, Result};
use evr_core::canvas::Canvas;
use evr_core::mask::Mask;
use tch::{IndexOp, Kind, Tensor};

/// Pixels of margin around a box's samples that are filled: bilinear taps reach one pixel past
/// a sample, and the f32 grid coordinates move a sample by far less than a pixel.
const MARGIN: f64 = 2.0;

/// Crops mask targets through one reused float canvas, bit for bit as
/// [`masks::crop_mask_targets`] on the stacked float masks: RoIAlign only reads the pixels
/// around a box's samples, so only those are converted, and every other value of the canvas
/// is never read.
pub struct MaskTargets {
    canvas: Canvas,
    size: i64,
    // [1, 1, H + 2b, W + 2b] floats.
    scratch: Tensor,
}

impl MaskTargets {
    /// A cropper for `canvas`'s masks at `size` × `size`.
    pub fn new(canvas: Canvas, size: i64) -> MaskTargets {
        let (hc, wc) = (canvas.canvas_height() as i64, canvas.canvas_width() as i64);
        MaskTargets {
            canvas,
            size,
            scratch: Tensor::zeros([1, 1, hc, wc], (Kind::Float, tch::Device::Cpu)),
        }
    }

    /// Targets [K,M,M] in {0,1} for canvas masks `masks` and amodal boxes `boxes` [K,4]
    /// (image coordinates).
    pub fn crop(&mut self, masks: &[Mask], boxes: &Tensor) -> Result<Tensor> {
        let c = &self.canvas;
        let (hc, wc) = (c.canvas_height(), c.canvas_width());
        if let Some(m) = masks.iter().find(|m| (m.width, m.height) != (wc, hc)) {
            return Err(Error::Shape(format!(
                "mask targets: a {}x{} mask on a {wc}x{hc} canvas",
                m.width, m.height
            )));
        }
        let k = masks.len() as i64;
        masks::check_boxes("mask targets", boxes, k)?;
        let on_canvas = masks::boxes_on_canvas(boxes, c);
        let host = Vec::<f64>::try_from(on_canvas.to_kind(Kind::Double).reshape([-1]))?;
        let roi = crop_mask_targets_roi(self.size);
        let mut out = Vec::with_capacity(masks.len());
        for (i, m) in masks.iter().enumerate() {
            let r = &host[4 * i..4 * i + 4];
            let (x0, x1) = span(r[0], r[2], wc);
            let (y0, y1) = span(r[1], r[3], hc);
            if x1 > x0 && y1 > y0 {
                let mut px = Vec::with_capacity((x1 - x0) * (y1 - y0));
                for y in y0..y1 {
                    let row = y * wc as usize;
                    px.extend_from_slice(&m.data[row + x0..row + x1]);
                }
                let region = Tensor::from_slice(&px).view([(y1 - y0) as i64, (x1 - x0) as i64]);
                self.scratch
                    .i((0, 0, y0 as i64..y1 as i64, x0 as i64..x1 as i64))
                    .copy_(&region);
            }
            out.push(roi.apply(&self.scratch, &on_canvas.narrow(0, i as i64, 1), None)?);
        }
        if out.is_empty() {
            return Ok(Tensor::zeros(
                [0, self.size, self.size],
                (Kind::Float, tch::Device::Cpu),
            ));
        }
        Ok(masks::binarise_targets(&Tensor::cat(&out, 0)))
    }
}

/// The pixels `[a, b)` of an axis of `len` pixels that an aligned RoIAlign of the box side
/// `[lo, hi]` (canvas pixels) can read, with [`MARGIN`].
fn span(lo: f64, hi: f64, len: u32) -> (usize, usize) {
    let clamp = |v: f64| v.clamp(0.0, f64::from(len)) as usize;
    let a = clamp((lo - 0.5).floor() - MARGIN);
    let b = clamp((hi - 0.5).ceil() + 1.0 + MARGIN);
    (a, b.max(a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::masks::crop_mask_targets;

    /// A blobby random mask: filled ellipses and a few isolated pixels, so the targets have
    /// edges at every angle and values exactly at the 0.5 threshold.
    fn random_mask(c: &Canvas, seed: u64) -> Mask {
        let (wc, hc) = (c.canvas_width(), c.canvas_height());
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 10_000) as f64 / 10_000.0
        };
        let mut m = Mask::new(wc, hc);
        for _ in 0..4 {
            let (cx, cy) = (next() * wc as f64, next() * hc as f64);
            let (rx, ry) = (
                3.0 + next() * wc as f64 / 3.0,
                3.0 + next() * hc as f64 / 3.0,
            );
            for y in 0..hc {
                for x in 0..wc {
                    let (dx, dy) = ((x as f64 + 0.5 - cx) / rx, (y as f64 + 0.5 - cy) / ry);
                    if dx * dx + dy * dy <= 1.0 {
                        m.data[(y * wc + x) as usize] = 1;
                    }
                }
            }
        }
        for _ in 0..50 {
            let (x, y) = ((next() * wc as f64) as u32, (next() * hc as f64) as u32);
            m.data[(y * wc + x) as usize] ^= 1;
        }
        m
    }

    #[test]
    fn crops_the_same_bits_as_the_whole_canvas_reference() {
        let c = Canvas {
            width: 90,
            height: 70,
            border: 16,
        };
        let masks: Vec<Mask> = (0..12).map(|i| random_mask(&c, i)).collect();
        // Image coordinates: inside, on the border, past the canvas, tiny, fractional, inverted.
        let boxes: [[f32; 4]; 12] = [
            [10.0, 10.0, 60.0, 50.0],
            [-16.0, -16.0, 106.0, 86.0],
            [-30.0, 5.0, 20.5, 44.25],
            [70.3, 50.7, 120.0, 100.0],
            [40.0, 30.0, 41.0, 31.0],
            [12.25, 7.75, 13.5, 60.0],
            [0.0, 0.0, 90.0, 70.0],
            [33.3, 21.1, 77.7, 69.9],
            [-15.5, -15.5, -2.0, 3.0],
            [50.0, 40.0, 20.0, 10.0],
            [-100.0, -100.0, -50.0, -60.0],
            [5.5, 60.5, 88.5, 85.9],
        ];
        let flat: Vec<f32> = boxes.iter().flatten().copied().collect();
        let bt = Tensor::from_slice(&flat).view([12, 4]);
        let (hc, wc) = (c.canvas_height() as i64, c.canvas_width() as i64);
        let stacked: Vec<u8> = masks.iter().flat_map(|m| m.data.iter().copied()).collect();
        let reference_masks = Tensor::from_slice(&stacked).view([12, hc, wc]);
        let mut cropper = MaskTargets::new(c, 14);
        for size in [14, 28, 5] {
            cropper.size = size;
            let want = crop_mask_targets(&reference_masks, &bt, &c, size).unwrap();
            // Twice: the second pass reads a canvas full of the first pass's values.
            for _ in 0..2 {
                let got = cropper.crop(&masks, &bt).unwrap();
                assert_eq!(got.size(), want.size());
                assert!(got.equal(&want), "size {size}");
            }
            // One box at a time, in reverse, leaving other masks' pixels around each.
            for i in (0..12).rev() {
                let got = cropper
                    .crop(&masks[i..i + 1], &bt.narrow(0, i as i64, 1))
                    .unwrap();
                assert!(
                    got.equal(&want.narrow(0, i as i64, 1)),
                    "box {i} size {size}"
                );
            }
        }
        let on = cropper.crop(&masks, &bt).unwrap().sum(Kind::Float);
        assert!(
            on.double_value(&[]) > 0.0,
            "the fixture has no target pixels"
        );
        assert_eq!(
            cropper.crop(&[], &bt.narrow(0, 0, 0)).unwrap().size(),
            [0, 5, 5]
        );
    }

    #[test]
    fn rejects_masks_of_another_canvas_and_bad_boxes() {
        let c = Canvas {
            width: 20,
            height: 10,
            border: 4,
        };
        let mut cropper = MaskTargets::new(c, 7);
        let bt = Tensor::from_slice(&[0.0f32, 0.0, 5.0, 5.0]).view([1, 4]);
        let err = cropper.crop(&[Mask::new(20, 10)], &bt).unwrap_err();
        assert!(
            err.to_string().contains("20x10 mask on a 28x18 canvas"),
            "{err}"
        );
        let ok = Mask::new(28, 18);
        assert!(cropper.crop(&[ok.clone(), ok], &bt).is_err());
    }
}
