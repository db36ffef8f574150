//! RoIAlign on `grid_sampler_2d` (libtorch has no RoIAlign: it is torchvision's).
//!
//! Semantics are torchvision's `roi_align` (and so detectron2's ROIAlignV2 when `aligned`):
//! each output bin averages n_h × n_w bilinear samples at regularly spaced points; a sample more
//! than one cell outside the map reads 0, a closer one clamps to the border cell. Clamping is
//! `grid_sampler`'s border padding and the "more than one cell out" rule is a mask multiplied in
//! afterwards (against a scalar port of torchvision's `roi_align`, zero padding alone was off
//! by up to 0.8, border alone by 2.4). Boxes are read on the host (the sample counts depend on
//! them), so no gradient flows to the boxes, only to the feature map.
use crate::{Error, Result};
use std::collections::BTreeMap;
use tch::{Kind, Tensor};

/// RoIAlign parameters (torchvision's arguments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoiAlign {
    /// Output side (square bins grid).
    pub output_size: i64,
    /// Map cells per input pixel (1/16 for C4).
    pub spatial_scale: f64,
    /// Samples per bin side; 0 = adaptive ceil(box / output_size) per box.
    pub sampling_ratio: i64,
    /// Half-pixel offset (torchvision `aligned=True`); false is the legacy op with boxes ≥ 1 cell.
    pub aligned: bool,
}

/// Sample positions along one axis of one box: centres in map cells, and the sample count per bin.
fn axis_samples(p: &RoiAlign, lo: f64, hi: f64) -> (Vec<f64>, i64) {
    let off = if p.aligned { 0.5 } else { 0.0 };
    let start = lo * p.spatial_scale - off;
    let mut size = (hi - lo) * p.spatial_scale;
    if !p.aligned {
        size = size.max(1.0);
    }
    let n = if p.sampling_ratio > 0 {
        p.sampling_ratio
    } else {
        // torchvision: ceil(roi_size / pooled_size); ≤ 0 for inverted boxes, which give zeros.
        (size / p.output_size as f64).ceil() as i64
    };
    if n <= 0 {
        return (Vec::new(), 0);
    }
    let total = p.output_size * n;
    let step = size / total as f64;
    let centres = (0..total)
        .map(|j| start + (j as f64 + 0.5) * step)
        .collect();
    (centres, n)
}

/// Sample centres `p` (pixels) on an axis of `size` pixels as grid_sampler coordinates, and
/// whether each is on the map (torchvision zeroes samples beyond one pixel outside).
fn normalised(p: &[f64], size: i64) -> (Vec<f32>, Vec<bool>) {
    let s = size as f64;
    let g = p
        .iter()
        .map(|&x| ((2.0 * x + 1.0) / s - 1.0) as f32)
        .collect();
    let inside = p.iter().map(|x| (-1.0..=s).contains(x)).collect();
    (g, inside)
}

impl RoiAlign {
    /// Pools `boxes` [K,4] (x0, y0, x1, y1 in input pixels) from `input` [N,C,H,W]; box k reads
    /// image `batch_index[k]` (or image k when `None`). Returns [K,C,out,out].
    pub fn apply(
        &self,
        input: &Tensor,
        boxes: &Tensor,
        batch_index: Option<&[i64]>,
    ) -> Result<Tensor> {
        let size = input.size();
        let bsize = boxes.size();
        if size.len() != 4 || bsize.len() != 2 || bsize[1] != 4 {
            return Err(Error::Shape(format!(
                "roi_align wants input [N,C,H,W] and boxes [K,4], got {size:?} and {bsize:?}"
            )));
        }
        let (n, c, h, w) = (size[0], size[1], size[2], size[3]);
        let k = bsize[0];
        let index: Vec<i64> = match batch_index {
            Some(ix) => ix.to_vec(),
            None => (0..k).collect(),
        };
        if index.len() as i64 != k || index.iter().any(|&i| i < 0 || i >= n) {
            return Err(Error::Shape(format!(
                "roi_align: {} batch indices for {k} boxes on {n} images",
                index.len()
            )));
        }
        if self.output_size < 1 {
            return Err(Error::Shape(format!(
                "roi_align: output size {}",
                self.output_size
            )));
        }
        let host: Vec<f64> = Vec::<f64>::try_from(
            boxes
                .detach()
                .to_kind(Kind::Double)
                .to_device(tch::Device::Cpu)
                .reshape([-1]),
        )?;
        let opts = (input.kind(), input.device());
        let out = self.output_size;

        // Boxes with equal sample counts share one grid_sampler call.
        struct Group {
            members: Vec<usize>,
            grid: Vec<f32>,
            // 1 for a sample on the map, 0 off it; empty while every sample is on it.
            mask: Vec<f32>,
        }
        let mut groups: BTreeMap<(i64, i64), Group> = BTreeMap::new();
        let mut empty: Vec<usize> = Vec::new();
        for b in 0..k as usize {
            let r = &host[4 * b..4 * b + 4];
            let (xs, nw) = axis_samples(self, r[0], r[2]);
            let (ys, nh) = axis_samples(self, r[1], r[3]);
            if nw == 0 || nh == 0 {
                empty.push(b);
                continue;
            }
            let g = groups.entry((nh, nw)).or_insert_with(|| Group {
                members: Vec::new(),
                grid: Vec::new(),
                mask: Vec::new(),
            });
            g.members.push(b);
            // Unnormalise of align_corners=false: pixel = ((g + 1)·W − 1) / 2.
            let (gx, inside_x) = normalised(&xs, w);
            let (gy, inside_y) = normalised(&ys, h);
            let before = g.grid.len() / 2;
            g.grid.reserve(2 * gx.len() * gy.len());
            for &y in &gy {
                for &x in &gx {
                    g.grid.extend_from_slice(&[x, y]);
                }
            }
            if inside_x.contains(&false) || inside_y.contains(&false) || !g.mask.is_empty() {
                g.mask.resize(before, 1.0);
                for &iy in &inside_y {
                    g.mask
                        .extend(inside_x.iter().map(|&ix| if ix && iy { 1.0 } else { 0.0 }));
                }
            }
        }

        let mut pieces: Vec<Tensor> = Vec::new();
        let mut order: Vec<i64> = Vec::new();
        for ((nh, nw), g) in groups {
            let m = g.members.len() as i64;
            let (ho, wo) = (out * nh, out * nw);
            let grid = Tensor::from_slice(&g.grid)
                .reshape([m, ho, wo, 2])
                .to_kind(opts.0)
                .to_device(opts.1);
            let idx: Vec<i64> = g.members.iter().map(|&b| index[b]).collect();
            // Every image in order needs no copy (a copy of a whole canvas per crop, else).
            let maps = if idx.iter().copied().eq(0..n) {
                input.shallow_clone()
            } else {
                input.index_select(0, &Tensor::from_slice(&idx).to_device(opts.1))
            };
            // interpolation 0 = bilinear, padding 1 = border, align_corners = false.
            let sampled = maps.f_grid_sampler_2d(&grid, 0, 1, false)?;
            // Multiplying by a mask of ones changes no bit, so it is skipped.
            let samples = if g.mask.is_empty() {
                sampled
            } else {
                let mask = Tensor::from_slice(&g.mask)
                    .reshape([m, 1, ho, wo])
                    .to_kind(opts.0)
                    .to_device(opts.1);
                sampled * mask
            };
            // One sample per bin (small maps, e.g. every box of the ci model) needs no pooling:
            // the 1x1 average is the sample itself, bit for bit.
            pieces.push(if (nh, nw) == (1, 1) {
                samples
            } else {
                samples.avg_pool2d([nh, nw], [nh, nw], [0, 0], false, true, None::<i64>)
            });
            order.extend(g.members.iter().map(|&b| b as i64));
        }
        if !empty.is_empty() {
            pieces.push(Tensor::zeros([empty.len() as i64, c, out, out], opts));
            order.extend(empty.iter().map(|&b| b as i64));
        }
        if pieces.is_empty() {
            return Ok(Tensor::zeros([0, c, out, out], opts));
        }
        // Undo the grouping: row j of the concatenation is box order[j].
        let mut inverse = vec![0i64; k as usize];
        for (j, &b) in order.iter().enumerate() {
            inverse[b as usize] = j as i64;
        }
        let cat = Tensor::cat(&pieces, 0);
        Ok(cat.index_select(0, &Tensor::from_slice(&inverse).to_device(opts.1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// torchvision `bilinear_interpolate` (CPU kernel): (flat index, weight) of the ≤ 4 taps.
    fn taps(h: usize, w: usize, y: f64, x: f64) -> Vec<(usize, f64)> {
        if y < -1.0 || y > h as f64 || x < -1.0 || x > w as f64 {
            return Vec::new();
        }
        let (mut y, mut x) = (y.max(0.0), x.max(0.0));
        let mut yl = y.floor() as usize;
        let mut xl = x.floor() as usize;
        let (yh, xh);
        if yl >= h - 1 {
            yl = h - 1;
            yh = h - 1;
            y = yl as f64;
        } else {
            yh = yl + 1;
        }
        if xl >= w - 1 {
            xl = w - 1;
            xh = w - 1;
            x = xl as f64;
        } else {
            xh = xl + 1;
        }
        let (ly, lx) = (y - yl as f64, x - xl as f64);
        let (hy, hx) = (1.0 - ly, 1.0 - lx);
        vec![
            (yl * w + xl, hy * hx),
            (yl * w + xh, hy * lx),
            (yh * w + xl, ly * hx),
            (yh * w + xh, ly * lx),
        ]
    }

    /// A direct scalar port of torchvision's roi_align forward and backward for one channel map:
    /// returns (output [out·out], d output / d map as a list of (out index, map index, weight)).
    fn reference(p: &RoiAlign, h: usize, w: usize, b: [f64; 4]) -> Vec<Vec<(usize, f64)>> {
        let off = if p.aligned { 0.5 } else { 0.0 };
        let (sx, sy) = (b[0] * p.spatial_scale - off, b[1] * p.spatial_scale - off);
        let (mut rw, mut rh) = (
            b[2] * p.spatial_scale - off - sx,
            b[3] * p.spatial_scale - off - sy,
        );
        if !p.aligned {
            rw = rw.max(1.0);
            rh = rh.max(1.0);
        }
        let o = p.output_size as usize;
        let (bw, bh) = (rw / o as f64, rh / o as f64);
        let gh = if p.sampling_ratio > 0 {
            p.sampling_ratio
        } else {
            (rh / o as f64).ceil() as i64
        };
        let gw = if p.sampling_ratio > 0 {
            p.sampling_ratio
        } else {
            (rw / o as f64).ceil() as i64
        };
        let count = (gh * gw).max(1) as f64;
        let mut bins = Vec::new();
        for ph in 0..o {
            for pw in 0..o {
                let mut t = Vec::new();
                for iy in 0..gh.max(0) {
                    let y = sy + ph as f64 * bh + (iy as f64 + 0.5) * bh / gh as f64;
                    for ix in 0..gw.max(0) {
                        let x = sx + pw as f64 * bw + (ix as f64 + 0.5) * bw / gw as f64;
                        for (i, wt) in taps(h, w, y, x) {
                            t.push((i, wt / count));
                        }
                    }
                }
                bins.push(t);
            }
        }
        bins
    }

    #[test]
    fn matches_the_bilinear_reference_in_values_and_gradients() {
        tch::manual_seed(3);
        let (n, c, h, w) = (2i64, 3i64, 9i64, 11i64);
        let boxes: Vec<[f64; 4]> = vec![
            [16.0, 16.0, 120.0, 100.0],   // inside
            [-40.0, 30.0, 60.0, 200.0],   // partly outside (left, bottom)
            [150.0, -60.0, 260.0, 40.0],  // partly outside (right, top)
            [400.0, 400.0, 480.0, 470.0], // wholly outside
            [-90.0, -90.0, -20.0, -30.0], // wholly outside, negative
            [50.0, 50.0, 53.0, 51.0],     // tiny (sub-cell)
            [0.0, 0.0, 176.0, 144.0],     // exactly the map
        ];
        let index: Vec<i64> = (0..boxes.len() as i64).map(|i| i % n).collect();
        for aligned in [true, false] {
            for ratio in [0, 2] {
                for out in [4i64, 7] {
                    let p = RoiAlign {
                        output_size: out,
                        spatial_scale: 1.0 / 16.0,
                        sampling_ratio: ratio,
                        aligned,
                    };
                    let input = Tensor::randn([n, c, h, w], (Kind::Float, tch::Device::Cpu))
                        .set_requires_grad(true);
                    let flat: Vec<f32> = boxes.iter().flatten().map(|&v| v as f32).collect();
                    let bt = Tensor::from_slice(&flat).reshape([-1, 4]);
                    let y = p.apply(&input, &bt, Some(&index)).unwrap();
                    assert_eq!(y.size(), vec![boxes.len() as i64, c, out, out]);
                    let g = Tensor::randn(y.size(), (Kind::Float, tch::Device::Cpu));
                    (&y * &g).sum(Kind::Float).backward();
                    let grad = input.grad();

                    let data: Vec<f32> = Vec::try_from(input.detach().reshape([-1])).unwrap();
                    let yv: Vec<f32> = Vec::try_from(y.detach().reshape([-1])).unwrap();
                    let gv: Vec<f32> = Vec::try_from(g.reshape([-1])).unwrap();
                    let gradv: Vec<f32> = Vec::try_from(grad.reshape([-1])).unwrap();
                    let plane = (h * w) as usize;
                    let mut want_grad = vec![0f64; data.len()];
                    let mut worst = 0f64;
                    for (k, b) in boxes.iter().enumerate() {
                        let bins = reference(&p, h as usize, w as usize, *b);
                        for ch in 0..c as usize {
                            let base = (index[k] as usize * c as usize + ch) * plane;
                            for (bi, taps) in bins.iter().enumerate() {
                                let o = (k * c as usize + ch) * bins.len() + bi;
                                let v: f64 =
                                    taps.iter().map(|&(i, wt)| wt * data[base + i] as f64).sum();
                                worst = worst.max((v - yv[o] as f64).abs());
                                for &(i, wt) in taps {
                                    want_grad[base + i] += wt * gv[o] as f64;
                                }
                            }
                        }
                    }
                    assert!(
                        worst < 1e-5,
                        "aligned={aligned} ratio={ratio}: value error {worst}"
                    );
                    let gworst = want_grad
                        .iter()
                        .zip(&gradv)
                        .map(|(a, b)| (a - *b as f64).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        gworst < 1e-5,
                        "aligned={aligned} ratio={ratio}: grad error {gworst}"
                    );
                    // Wholly-outside boxes read zeros; the others do not.
                    assert_eq!(y.get(3).abs().max().double_value(&[]), 0.0);
                    assert!(y.get(0).abs().max().double_value(&[]) > 0.0);
                }
            }
        }
    }

    #[test]
    fn rejects_bad_shapes_and_indices() {
        let p = RoiAlign {
            output_size: 2,
            spatial_scale: 1.0,
            sampling_ratio: 0,
            aligned: true,
        };
        let x = Tensor::zeros([1, 1, 4, 4], (Kind::Float, tch::Device::Cpu));
        let b = Tensor::zeros([1, 4], (Kind::Float, tch::Device::Cpu));
        assert!(p.apply(&x, &b.reshape([4]), None).is_err());
        assert!(p.apply(&x, &b, Some(&[1])).is_err());
        assert!(p.apply(&x.reshape([4, 4]), &b, None).is_err());
    }
}
