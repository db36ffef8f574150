//! The one binary-mask type: one byte per pixel (0 or 1), row-major, shared by the renderer, the
//! spawn sampler, the shards (as COCO RLE), the metrics and the reward.
use crate::bbox::PixelBox;
use crate::error::Result;
use crate::shards::rle::Rle;
use serde::{Deserialize, Serialize};

/// A binary mask of `width × height` pixels, row-major, one byte (0 or 1) per pixel.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mask {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels, 0 = outside, 1 = inside.
    pub data: Vec<u8>,
}

impl Mask {
    /// An empty (all-zero) mask.
    pub fn new(width: u32, height: u32) -> Mask {
        Mask {
            width,
            height,
            data: vec![0; width as usize * height as usize],
        }
    }

    /// The mask of pixels of `ids` equal to `id` (ids row-major, `width × height`).
    pub fn from_ids(ids: &[u32], width: u32, height: u32, id: u32) -> Mask {
        debug_assert_eq!(ids.len(), width as usize * height as usize);
        Mask {
            width,
            height,
            data: ids.iter().map(|&x| u8::from(x == id)).collect(),
        }
    }

    /// Whether pixel (x, y) is set; false outside the mask.
    pub fn get(&self, x: i64, y: i64) -> bool {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return false;
        }
        self.data[y as usize * self.width as usize + x as usize] != 0
    }

    /// Number of set pixels.
    pub fn area(&self) -> u64 {
        count_set(&self.data)
    }

    /// Box `[x0, y0, x1, y1]` (exclusive ends) of the set pixels, shifted by `offset` (pass
    /// `(-border, -border)` for a canvas mask to get image coordinates); None when empty.
    pub fn bbox(&self, offset: (i32, i32)) -> Option<PixelBox> {
        self.area_and_bbox(offset).1
    }

    /// [`Mask::area`] and [`Mask::bbox`] in one pass over the pixels.
    pub fn area_and_bbox(&self, offset: (i32, i32)) -> (u64, Option<PixelBox>) {
        let mut acc = BoxAcc::default();
        for (y, row) in self
            .data
            .chunks_exact((self.width as usize).max(1))
            .enumerate()
        {
            acc.add_row(y, row);
        }
        (acc.area, acc.bbox(offset))
    }

    /// True when every set pixel of `other` is set here (same size required; false otherwise).
    pub fn contains(&self, other: &Mask) -> bool {
        self.width == other.width
            && self.height == other.height
            && self
                .data
                .iter()
                .zip(&other.data)
                .all(|(&a, &b)| b == 0 || a != 0)
    }

    /// Number of pixels set in `other` but not here (same size required; None otherwise).
    pub fn missing(&self, other: &Mask) -> Option<u64> {
        (self.width == other.width && self.height == other.height).then(|| {
            self.data
                .iter()
                .zip(&other.data)
                .map(|(&a, &b)| u64::from(b != 0 && a == 0))
                .sum()
        })
    }

    /// The `w × h` window whose top-left corner is pixel (x, y) of this mask; pixels outside
    /// are 0. For a canvas mask, `crop(border, border, width, height)` is its part in the image.
    pub fn crop(&self, x: i64, y: i64, w: u32, h: u32) -> Mask {
        let mut out = Mask::new(w, h);
        for oy in 0..h as i64 {
            for ox in 0..w as i64 {
                if self.get(x + ox, y + oy) {
                    out.data[oy as usize * w as usize + ox as usize] = 1;
                }
            }
        }
        out
    }

    /// The mask of a COCO RLE (row-major again).
    pub fn from_rle(rle: &Rle) -> Result<Mask> {
        Ok(Mask {
            width: rle.width(),
            height: rle.height(),
            data: rle.decode()?,
        })
    }

    /// The mask as COCO RLE (pycocotools-compatible).
    pub fn to_rle(&self) -> Result<Rle> {
        Rle::encode(&self.data, self.width, self.height)
    }

    /// Intersection over union with `other` (same size); 0 when both are empty or the sizes
    /// differ. The paper's AMask-IoU and the reward's mask term.
    pub fn iou(&self, other: &Mask) -> f32 {
        let (inter, union) = self.inter_union(other);
        ratio(inter, union).unwrap_or(0.0)
    }

    /// The invisible parts of a prediction P = self and a GT amodal mask G given the GT visible
    /// mask V, all three on the canvas (V placed there with [`Mask::union_at`] or
    /// `Canvas::place_on_canvas`): P_occ = P ∖ V and O = G ∖ V. Its [`InvisibleParts::iou`] is
    /// the paper's AMask-Occ-IoU (spec §8). Masks of different sizes share no pixel.
    pub fn invisible_parts(&self, gt: &Mask, visible: &Mask) -> InvisibleParts {
        let mut parts = InvisibleParts::default();
        let same = |m: &Mask| m.width == self.width && m.height == self.height;
        if !same(gt) || !same(visible) {
            return parts;
        }
        for ((&p, &g), &v) in self.data.iter().zip(&gt.data).zip(&visible.data) {
            let (p, g) = (p != 0 && v == 0, g != 0 && v == 0);
            parts.inter += u64::from(p && g);
            parts.union += u64::from(p || g);
            parts.occluded += u64::from(g);
        }
        parts
    }

    fn inter_union(&self, other: &Mask) -> (u64, u64) {
        if self.width != other.width || self.height != other.height {
            return (0, 0);
        }
        let (mut inter, mut union) = (0u64, 0u64);
        for (&p, &g) in self.data.iter().zip(&other.data) {
            let (p, g) = (p != 0, g != 0);
            inter += u64::from(p && g);
            union += u64::from(p || g);
        }
        (inter, union)
    }

    /// Sets every pixel set in `other` placed with its top-left corner at (x, y) here; returns
    /// how many pixels were newly set.
    pub fn union_at(&mut self, other: &Mask, x: i64, y: i64) -> u64 {
        // Row slices of the overlap, so the inner loop is a plain byte-wise OR.
        let x0 = x.max(0);
        let x1 = (x + other.width as i64).min(self.width as i64);
        if x1 <= x0 {
            return 0;
        }
        let (sw, ow) = (self.width as usize, other.width as usize);
        let mut added = 0;
        for oy in 0..other.height as i64 {
            let ty = y + oy;
            if ty < 0 || ty >= self.height as i64 {
                continue;
            }
            let so = oy as usize * ow + (x0 - x) as usize;
            let src = &other.data[so..so + (x1 - x0) as usize];
            // Most rows of a visible mask are empty: skip them with a vectorisable test.
            if count_set(src) == 0 {
                continue;
            }
            let dst =
                &mut self.data[ty as usize * sw + x0 as usize..ty as usize * sw + x1 as usize];
            let mut n = 0u64;
            for (d, s) in dst.iter_mut().zip(src) {
                let (dv, sv) = (*d != 0, *s != 0);
                n += u64::from(sv && !dv);
                *d = u8::from(dv || sv);
            }
            added += n;
        }
        added
    }
}

/// Pixel counts of the invisible parts P_occ = P ∖ V and O = G ∖ V (see
/// [`Mask::invisible_parts`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InvisibleParts {
    /// |P_occ ∩ O| (also |P ∩ O|: O lies outside V).
    pub inter: u64,
    /// |P_occ ∪ O|.
    pub union: u64,
    /// |O|: the target's occluded (or out-of-image) pixels.
    pub occluded: u64,
}

impl InvisibleParts {
    /// AMask-Occ-IoU, |P_occ ∩ O| / |P_occ ∪ O|; None when O is empty (the instance is left out).
    /// A prediction equal to G scores 1, one equal to V scores 0, a full canvas |O| / |canvas ∖ V|.
    pub fn iou(&self) -> Option<f32> {
        (self.occluded > 0).then(|| self.inter as f32 / self.union as f32)
    }

    /// |P ∩ O| / |O|: the share of occluded pixels covered. Not an IoU (a full-canvas prediction
    /// scores 1); spec §8's earlier formula for AMask-Occ-IoU reduced to it.
    pub fn coverage(&self) -> Option<f32> {
        (self.occluded > 0).then(|| self.inter as f32 / self.occluded as f32)
    }
}

fn ratio(a: u64, b: u64) -> Option<f32> {
    (b > 0).then(|| a as f32 / b as f32)
}

/// Number of non-zero bytes, written without early exits so that it compiles to SIMD compares
/// and adds: u8 partial sums over runs of 255 bytes, which cannot overflow. (Measured against a
/// word-at-a-time count: the release build vectorises this to 3× its speed; opt-level 1, the
/// workspace's dev profile, does not vectorise at all.)
pub(crate) fn count_set(bytes: &[u8]) -> u64 {
    bytes
        .chunks(255)
        .map(|run| {
            u64::from(
                run.iter()
                    .fold(0u8, |a, &b| a.wrapping_add(u8::from(b != 0))),
            )
        })
        .sum()
}

/// A little-endian word of eight mask bytes.
fn word(b: &[u8]) -> u64 {
    u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
}

/// Index of the first non-zero byte, eight bytes at a time (the lowest set bit of a
/// little-endian word lies in its first non-zero byte).
fn first_set(row: &[u8]) -> Option<usize> {
    let words = row.chunks_exact(8);
    let tail = row.len() - words.remainder().len();
    for (k, w) in words.enumerate() {
        let v = word(w);
        if v != 0 {
            return Some(k * 8 + (v.trailing_zeros() / 8) as usize);
        }
    }
    row[tail..].iter().position(|&b| b != 0).map(|i| tail + i)
}

/// Index of the last non-zero byte, eight bytes at a time from the end.
fn last_set(row: &[u8]) -> Option<usize> {
    let words = row.chunks_exact(8);
    let tail = row.len() - words.remainder().len();
    if let Some(i) = row[tail..].iter().rposition(|&b| b != 0) {
        return Some(tail + i);
    }
    for (k, w) in row[..tail].chunks_exact(8).enumerate().rev() {
        let v = word(w);
        if v != 0 {
            return Some(k * 8 + 7 - (v.leading_zeros() / 8) as usize);
        }
    }
    None
}

/// Running area and box of a mask fed row by row.
#[derive(Debug, Clone, Copy)]
pub struct BoxAcc {
    /// Set pixels so far.
    pub area: u64,
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Default for BoxAcc {
    fn default() -> BoxAcc {
        BoxAcc {
            area: 0,
            x0: usize::MAX,
            y0: usize::MAX,
            x1: 0,
            y1: 0,
        }
    }
}

impl BoxAcc {
    /// Adds row `y` (0/1 bytes).
    pub fn add_row(&mut self, y: usize, row: &[u8]) {
        let n = count_set(row);
        if n == 0 {
            return;
        }
        self.area += n;
        // Only rows with set pixels are searched for their ends.
        let first = first_set(row).unwrap_or(0);
        let last = last_set(row).unwrap_or(first);
        self.x0 = self.x0.min(first);
        self.x1 = self.x1.max(last + 1);
        self.y0 = self.y0.min(y);
        self.y1 = y + 1;
    }

    /// The box so far, shifted by `offset`.
    pub fn bbox(&self, offset: (i32, i32)) -> Option<PixelBox> {
        (self.area > 0).then(|| {
            PixelBox::from([
                self.x0 as i32 + offset.0,
                self.y0 as i32 + offset.1,
                self.x1 as i32 + offset.0,
                self.y1 as i32 + offset.1,
            ])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn word_scans_find_the_ends_a_byte_scan_finds() {
        // Every length up to three words and a tail, every pair of set positions, and set
        // values whose bits sit at either end of the byte.
        for len in 0..29 {
            for a in 0..=len {
                for b in a..=len {
                    for v in [1u8, 0x80, 0xff] {
                        let mut row = vec![0u8; len];
                        for i in [a, b] {
                            if i < len {
                                row[i] = v;
                            }
                        }
                        assert_eq!(first_set(&row), row.iter().position(|&x| x != 0));
                        assert_eq!(last_set(&row), row.iter().rposition(|&x| x != 0));
                    }
                }
            }
        }
    }

    #[test]
    fn area_bbox_contains_crop() {
        let mut m = Mask::new(6, 4);
        m.data[6 + 2] = 1; // (2, 1)
        m.data[2 * 6 + 4] = 1; // (4, 2)
        assert_eq!(m.area(), 2);
        assert_eq!(m.bbox((0, 0)), Some([2, 1, 5, 3].into()));
        assert_eq!(m.bbox((-1, -1)), Some([1, 0, 4, 2].into()));
        assert_eq!(Mask::new(3, 3).bbox((0, 0)), None);
        let mut one = Mask::new(6, 4);
        one.data[6 + 2] = 1;
        assert!(m.contains(&one) && !one.contains(&m));
        assert_eq!(one.missing(&m), Some(1));
        let c = m.crop(1, 1, 3, 2);
        assert_eq!(c.data, vec![0, 1, 0, 0, 0, 0]);
        let mut u = Mask::new(6, 4);
        u.union_at(&c, 1, 1);
        assert_eq!(u.area(), 1);
        assert!(!m.contains(&Mask::new(2, 2)));
        // Runs longer than one u8 accumulator can hold.
        assert_eq!(count_set(&[0, 1, 1, 0, 2]), 3);
        assert_eq!(count_set(&vec![1u8; 600]), 600);
        // Past the counters' flush (255 words), every byte value, any length's tail.
        let bytes: Vec<u8> = (0..9000u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        for len in [0, 7, 8, 2039, 2040, 2041, 2047, 9000] {
            let want = bytes[..len].iter().filter(|&&b| b != 0).count() as u64;
            assert_eq!(count_set(&bytes[..len]), want, "length {len}");
        }
        assert_eq!(count_set(&vec![0x80u8; 4000]), 4000);
        assert_eq!(
            Mask {
                width: 30,
                height: 20,
                data: vec![1; 600]
            }
            .area(),
            600
        );
    }

    fn mask(w: u32, h: u32, px: &[u8]) -> Mask {
        Mask {
            width: w,
            height: h,
            data: px.to_vec(),
        }
    }

    #[test]
    fn iou_and_invisible_part_iou_by_hand() {
        let gt_a = mask(5, 1, &[1, 1, 1, 1, 0]);
        let gt_v = mask(5, 1, &[1, 1, 0, 0, 0]);
        let pred = mask(5, 1, &[1, 0, 1, 0, 1]);
        // P∩G = {0, 2}; P∪G = {0..4}.
        assert!((pred.iou(&gt_a) - 2.0 / 5.0).abs() < 1e-6);
        // O = G ∖ V = {2, 3}; P_occ = P ∖ V = {2, 4}; ∩ = {2}, ∪ = {2, 3, 4}.
        let parts = pred.invisible_parts(&gt_a, &gt_v);
        assert_eq!((parts.inter, parts.union, parts.occluded), (1, 3, 2));
        assert!((parts.iou().unwrap() - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(parts.coverage(), Some(0.5));
        // A fully visible target has no occluded region: left out (None).
        assert_eq!(pred.invisible_parts(&gt_v, &gt_v).iou(), None);
        // Empty masks: IoU 0, never NaN.
        let empty = Mask::new(5, 1);
        assert_eq!(empty.iou(&empty), 0.0);
        assert_eq!(empty.iou(&gt_a), 0.0);
        assert_eq!(empty.invisible_parts(&gt_a, &gt_v).iou(), Some(0.0));
        // Different sizes never compare equal.
        assert_eq!(Mask::new(4, 1).iou(&gt_a), 0.0);
        assert_eq!(Mask::new(4, 1).invisible_parts(&gt_a, &gt_v).iou(), None);
    }

    #[test]
    fn invisible_parts_of_full_visible_and_exact_predictions() {
        // 2×2 image in a 4×4 canvas (border 1); V = image (1, 1) = canvas (2, 2).
        let mut visible = Mask::new(4, 4);
        visible.union_at(&mask(2, 2, &[0, 0, 0, 1]), 1, 1);
        let mut gt = Mask::new(4, 4);
        for (x, y) in [(2, 2), (3, 2), (3, 3), (2, 3)] {
            gt.data[y * 4 + x] = 1;
        }
        // O = G ∖ V = 3 pixels. P = V: nothing invisible predicted.
        let mut p_v = Mask::new(4, 4);
        p_v.data[2 * 4 + 2] = 1;
        assert_eq!(p_v.invisible_parts(&gt, &visible).iou(), Some(0.0));
        // The full canvas: |O| / |canvas ∖ V| = 3 / 15; coverage 1.
        let full = Mask {
            width: 4,
            height: 4,
            data: vec![1; 16],
        };
        let parts = full.invisible_parts(&gt, &visible);
        assert_eq!(parts.iou(), Some(3.0 / 15.0));
        assert_eq!(parts.coverage(), Some(1.0));
        assert_eq!(gt.invisible_parts(&gt, &visible).iou(), Some(1.0));
    }

    #[test]
    fn rle_round_trip() {
        let visible = mask(2, 2, &[1, 0, 0, 1]);
        let r = visible.to_rle().unwrap();
        assert_eq!(r.size, [2, 2]);
        assert_eq!(Mask::from_rle(&r).unwrap(), visible);
    }
}
