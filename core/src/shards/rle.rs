//! COCO run-length encoding, compatible with pycocotools' compressed `counts` strings.
//!
//! A mask is flattened in column-major (Fortran) order and stored as alternating runs of 0s and
//! 1s, starting with a (possibly empty) run of 0s. The compressed string writes every run length
//! in little-endian 5-bit groups, `0x20` marking "more groups follow", each group offset by 48
//! into printable ASCII; from the fourth run on (index > 2, exactly as pycocotools'
//! `rleToString`) the difference to the run two before is written instead, sign-extended.
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// A COCO RLE mask: `size = [h, w]` and the compressed `counts` string.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Rle {
    /// `[height, width]` of the mask, as in COCO.
    pub size: [u32; 2],
    /// The compressed counts string.
    pub counts: String,
}

fn rle_err(message: impl Into<String>) -> Error {
    Error::Rle {
        message: message.into(),
    }
}

impl Rle {
    /// Height of the mask.
    pub fn height(&self) -> u32 {
        self.size[0]
    }
    /// Width of the mask.
    pub fn width(&self) -> u32 {
        self.size[1]
    }

    /// Encodes a row-major mask of `w × h` pixels (non-zero = inside).
    ///
    /// The runs are column-major but the mask is row-major, so instead of walking it with a
    /// stride (one pixel per cache line), each row is compared with the one above it a word at
    /// a time; the pixels that differ are exactly the run boundaries inside columns. They are
    /// then sorted into column-major order, where a boundary at the bottom of one column and one
    /// at the top of the next cancel.
    pub fn encode(mask: &[u8], w: u32, h: u32) -> Result<Rle> {
        let (wu, hu) = (w as usize, h as usize);
        if mask.len() != wu * hu {
            return Err(rle_err(format!(
                "mask has {} pixels, expected {w}×{h} = {}",
                mask.len(),
                wu * hu
            )));
        }
        let total = wu as u64 * hu as u64;
        if total == 0 {
            return Ok(Rle::from_runs(&[0], w, h));
        }
        // Boundaries as column-major positions x·h + y (y = h: below the column's last pixel).
        let mut toggles: Vec<u64> = Vec::new();
        let zeros = vec![0u8; wu];
        for y in 0..=hu {
            let above = if y == 0 {
                &zeros[..]
            } else {
                &mask[(y - 1) * wu..y * wu]
            };
            let row = if y == hu {
                &zeros[..]
            } else {
                &mask[y * wu..(y + 1) * wu]
            };
            row_changes(above, row, |x| {
                toggles.push(x as u64 * hu as u64 + y as u64)
            });
        }
        toggles.sort_unstable();
        let mut runs = Vec::with_capacity(toggles.len() + 1);
        let mut last = 0u64;
        let mut i = 0;
        while i < toggles.len() {
            let t = toggles[i];
            if toggles.get(i + 1) == Some(&t) {
                // The column ends inside the mask and the next begins inside it: one run.
                i += 2;
                continue;
            }
            if t == total {
                break; // the last pixel is inside: its run ends with the mask
            }
            runs.push((t - last) as u32);
            last = t;
            i += 1;
        }
        runs.push((total - last) as u32);
        Ok(Rle::from_runs(&runs, w, h))
    }

    /// An all-zero mask of `w × h`.
    pub fn empty(w: u32, h: u32) -> Rle {
        Rle::from_runs(&[w * h], w, h)
    }

    /// Builds the compressed string from uncompressed runs (0-run first). The caller guarantees
    /// the runs sum to `w · h`; [`Rle::runs`] checks it when reading.
    pub fn from_runs(runs: &[u32], w: u32, h: u32) -> Rle {
        let mut s = String::with_capacity(runs.len() * 2);
        for (i, &c) in runs.iter().enumerate() {
            let mut x = c as i64;
            if i > 2 {
                x -= runs[i - 2] as i64;
            }
            loop {
                let mut c = (x & 0x1f) as u8;
                x >>= 5;
                let more = if c & 0x10 != 0 { x != -1 } else { x != 0 };
                if more {
                    c |= 0x20;
                }
                s.push((c + 48) as char);
                if !more {
                    break;
                }
            }
        }
        Rle {
            size: [h, w],
            counts: s,
        }
    }

    /// Parses the counts string into run lengths and checks they cover exactly `h · w` pixels.
    pub fn runs(&self) -> Result<Vec<u32>> {
        let total = self.size[0] as u64 * self.size[1] as u64;
        let bytes = self.counts.as_bytes();
        let mut runs: Vec<u32> = Vec::new();
        let mut sum: u64 = 0;
        let mut p = 0;
        while p < bytes.len() {
            let mut x: i64 = 0;
            let mut k = 0u32;
            loop {
                let Some(&b) = bytes.get(p) else {
                    return Err(rle_err("counts string ends inside a number"));
                };
                if !(48..48 + 64).contains(&b) {
                    return Err(rle_err(format!(
                        "invalid character {:?} in counts",
                        b as char
                    )));
                }
                if k >= 8 {
                    return Err(rle_err("run length too long"));
                }
                let c = (b - 48) as i64;
                x |= (c & 0x1f) << (5 * k);
                p += 1;
                k += 1;
                if c & 0x20 == 0 {
                    if c & 0x10 != 0 {
                        x |= -1i64 << (5 * k);
                    }
                    break;
                }
            }
            let i = runs.len();
            if i > 2 {
                x += runs[i - 2] as i64;
            }
            if x < 0 || x > u32::MAX as i64 {
                return Err(rle_err(format!("run {i} has impossible length {x}")));
            }
            sum += x as u64;
            if sum > total {
                return Err(rle_err(format!("runs exceed the mask's {total} pixels")));
            }
            runs.push(x as u32);
        }
        if sum != total {
            return Err(rle_err(format!(
                "runs cover {sum} pixels, mask has {total}"
            )));
        }
        Ok(runs)
    }

    /// Decodes to a row-major mask of 0/1 bytes (`w × h`).
    pub fn decode(&self) -> Result<Vec<u8>> {
        let ones = self.ones()?;
        let w = ones.width as usize;
        let mut out = vec![0u8; w * ones.height as usize];
        for (x, y0, y1) in ones.pieces() {
            for y in y0 as usize..y1 as usize {
                out[y * w + x as usize] = 1;
            }
        }
        Ok(out)
    }

    /// Number of pixels inside the mask (no decoding).
    pub fn area(&self) -> Result<u64> {
        Ok(self.ones()?.area())
    }

    /// The mask's 1-runs, parsed once: area, box and coverage are computed from them.
    pub fn ones(&self) -> Result<Ones> {
        let runs = self.runs()?;
        let mut ranges: Vec<(u64, u64)> = Vec::with_capacity(runs.len() / 2);
        let mut pos = 0u64;
        for (i, &r) in runs.iter().enumerate() {
            let r = r as u64;
            if i % 2 == 1 && r > 0 {
                // A zero-length 0-run (legal, if unusual) joins two 1-runs into one range.
                match ranges.last_mut() {
                    Some(last) if last.1 == pos => last.1 = pos + r,
                    _ => ranges.push((pos, pos + r)),
                }
            }
            pos += r;
        }
        Ok(Ones {
            ranges,
            height: self.height() as u64,
            width: self.width() as u64,
        })
    }

    /// The first pixel of `inner` this mask does not cover ([`Ones::first_uncovered`]).
    pub fn first_uncovered(&self, inner: &Rle, offset: u32) -> Result<Option<(u32, u32)>> {
        self.ones()?.first_uncovered(&inner.ones()?, offset)
    }

    /// Tight pixel box `[x0, y0, x1, y1]` (exclusive ends, mask coordinates) without decoding;
    /// None for an empty mask.
    pub fn bbox(&self) -> Result<Option<crate::bbox::PixelBox>> {
        Ok(self.ones()?.bbox())
    }
}

/// A mask's 1-runs as half-open column-major pixel ranges `(start, end)`, in order and
/// maximal, with the mask's size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ones {
    /// The ranges.
    pub ranges: Vec<(u64, u64)>,
    height: u64,
    width: u64,
}

impl Ones {
    /// Number of pixels inside the mask.
    pub fn area(&self) -> u64 {
        self.ranges.iter().map(|(s, e)| e - s).sum()
    }

    /// The ranges cut at column ends: `(x, y0, y1)` for rows `y0..y1` of column `x`, in
    /// column-major order (one division per piece, not per pixel).
    pub fn pieces(&self) -> impl Iterator<Item = (u64, u64, u64)> + '_ {
        let h = self.height;
        self.ranges.iter().flat_map(move |&(s, e)| {
            let mut p = s;
            std::iter::from_fn(move || {
                (p < e).then(|| {
                    let (x, y0) = (p / h, p % h);
                    let y1 = (y0 + (e - p)).min(h);
                    p += y1 - y0;
                    (x, y0, y1)
                })
            })
        })
    }

    /// Tight pixel box `[x0, y0, x1, y1]` (exclusive ends, mask coordinates); None if empty.
    pub fn bbox(&self) -> Option<crate::bbox::PixelBox> {
        let h = self.height;
        let (mut x0, mut y0, mut x1, mut y1) = (u64::MAX, u64::MAX, 0u64, 0u64);
        for &(s, e) in &self.ranges {
            let e = e - 1;
            let (xs, xe) = (s / h, e / h);
            let (ys, ye) = if xs == xe { (s % h, e % h) } else { (0, h - 1) };
            x0 = x0.min(xs);
            x1 = x1.max(xe + 1);
            y0 = y0.min(ys);
            y1 = y1.max(ye + 1);
        }
        (!self.ranges.is_empty())
            .then(|| crate::bbox::PixelBox::new(x0 as f32, y0 as f32, x1 as f32, y1 as f32))
    }

    /// The first pixel `(x, y)` of `inner` (column-major order) that this mask does not cover
    /// when `inner`'s pixel (0, 0) is this mask's `(offset, offset)`; None when it covers all of
    /// `inner`. Walks both masks' runs once.
    pub fn first_uncovered(&self, inner: &Ones, offset: u32) -> Result<Option<(u32, u32)>> {
        let (ih, iw) = (inner.height, inner.width);
        let (oh, o) = (self.height, offset as u64);
        if ih + o > oh || iw + o > self.width {
            return Err(rle_err(format!(
                "a {iw}×{ih} mask at offset {o} does not fit in {}×{oh}",
                self.width
            )));
        }
        let outer = &self.ranges;
        let mut k = 0usize;
        // Each column piece of an inner run maps to a contiguous outer range, in increasing
        // order, so the outer runs are walked once.
        for (x, y0, y1) in inner.pieces() {
            let (a0, a1) = ((x + o) * oh + y0 + o, (x + o) * oh + y1 + o);
            while k < outer.len() && outer[k].1 <= a0 {
                k += 1;
            }
            // Outer runs are maximal, so a covered range lies inside one of them.
            let miss = match outer.get(k) {
                Some(&(r0, _)) if r0 > a0 => Some(a0),
                Some(&(_, r1)) if r1 < a1 => Some(r1),
                Some(_) => None,
                None => Some(a0),
            };
            if let Some(m) = miss {
                let (ax, ay) = (m / oh, m % oh);
                return Ok(Some(((ax - o) as u32, (ay - o) as u32)));
            }
        }
        Ok(None)
    }
}

/// Calls `f(x)` for every `x` where `above[x]` and `row[x]` differ in being non-zero, in
/// increasing order. Most rows equal the one above (empty rows, a shape's straight sides), so
/// rows and then 64-pixel blocks are first compared whole (a vectorised `memcmp`); only blocks
/// that differ are walked eight pixels at a time.
fn row_changes(above: &[u8], row: &[u8], mut f: impl FnMut(usize)) {
    if above == row {
        return;
    }
    // High bit of each byte set where the byte is non-zero.
    const LOW: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    const BLOCK: usize = 64;
    let nonzero = |v: u64| ((v & LOW).wrapping_add(LOW) | v) & HIGH;
    let word = |b: &[u8]| u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]);
    let n = above.len().min(row.len());
    let (above, row) = (&above[..n], &row[..n]);
    for (b, (ba, br)) in above.chunks(BLOCK).zip(row.chunks(BLOCK)).enumerate() {
        if ba == br {
            continue;
        }
        let at = b * BLOCK;
        let (mut a, mut r) = (ba.chunks_exact(8), br.chunks_exact(8));
        for (k, (wa, wr)) in (&mut a).zip(&mut r).enumerate() {
            let (va, vr) = (word(wa), word(wr));
            if va == vr {
                continue;
            }
            let mut d = nonzero(va) ^ nonzero(vr);
            while d != 0 {
                f(at + k * 8 + (d.trailing_zeros() / 8) as usize);
                d &= d - 1;
            }
        }
        let base = at + br.len() - r.remainder().len();
        for (i, (&x, &y)) in a.remainder().iter().zip(r.remainder()).enumerate() {
            if (x != 0) != (y != 0) {
                f(base + i);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_area_bbox(mask: &[u8], w: usize, h: usize) -> (u64, Option<[u32; 4]>) {
        let mut area = 0;
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for y in 0..h {
            for x in 0..w {
                if mask[y * w + x] != 0 {
                    area += 1;
                    x0 = x0.min(x);
                    y0 = y0.min(y);
                    x1 = x1.max(x + 1);
                    y1 = y1.max(y + 1);
                }
            }
        }
        let b = (area > 0).then_some([x0 as u32, y0 as u32, x1 as u32, y1 as u32]);
        (area, b)
    }

    #[test]
    fn known_strings() {
        // pycocotools: encode(np.asfortranarray([[0,1],[1,1]], uint8)) -> b'112' ... checked by
        // the Python test too; here the simplest cases.
        assert_eq!(Rle::empty(3, 2).counts, "6");
        let full = Rle::encode(&[1, 1, 1, 1], 2, 2).unwrap();
        assert_eq!(full.counts, "04");
        assert_eq!(full.size, [2, 2]);
        // Large counts use continuation groups: 100 = 0b11_00100 -> 'T' (36+48 with 0x20) then '3'.
        let big = Rle::empty(10, 10);
        assert_eq!(big.counts, "T3");
        assert_eq!(big.runs().unwrap(), vec![100]);
    }

    #[test]
    fn first_uncovered_joins_runs_split_by_an_empty_zero_run_and_checks_the_fit() {
        // 3×4 outer: runs 0, 6, 0, 6 (all ones, written as two 1-runs); inner 1×2 at offset 1.
        let outer = Rle::from_runs(&[0, 6, 0, 6], 3, 4);
        let inner = Rle::from_runs(&[0, 2], 1, 2);
        assert_eq!(outer.ones().unwrap().ranges, vec![(0, 12)]);
        assert_eq!(outer.first_uncovered(&inner, 1).unwrap(), None);
        assert!(outer.first_uncovered(&inner, 3).is_err());
    }

    #[test]
    fn rejects_garbage() {
        let bad = |c: &str, w, h| Rle {
            size: [h, w],
            counts: c.to_string(),
        };
        assert!(bad("6", 2, 2).runs().is_err()); // too many pixels
        assert!(bad("1", 2, 2).runs().is_err()); // too few
        assert!(bad("T", 10, 10).runs().is_err()); // ends inside a number
        assert!(bad("1 3", 2, 2).runs().is_err()); // bad character
        assert!(bad("ooooooooooo0", 2, 2).runs().is_err()); // overlong
        assert!(bad("00000", 0, 0).runs().is_ok()); // empty runs are fine
    }

    /// The definition: a column-major walk over the pixels.
    fn reference_runs(mask: &[u8], w: usize, h: usize) -> Vec<u32> {
        let mut runs = Vec::new();
        let (mut cur, mut n) = (false, 0u32);
        for x in 0..w {
            for y in 0..h {
                let v = mask[y * w + x] != 0;
                if v != cur {
                    runs.push(n);
                    n = 0;
                    cur = v;
                }
                n += 1;
            }
        }
        runs.push(n);
        runs
    }

    #[test]
    fn empty_sizes_and_any_nonzero_byte() {
        assert_eq!(Rle::encode(&[], 0, 5).unwrap().runs().unwrap(), vec![0]);
        // Non-zero bytes other than 1 count as inside, and 0x80 / 0x7f must not confuse the
        // word test.
        let m = [0x80, 0, 0x7f, 0xff, 1, 0, 0, 0, 2, 0, 0x80, 0];
        let rle = Rle::encode(&m, 12, 1).unwrap();
        assert_eq!(rle.runs().unwrap(), reference_runs(&m, 12, 1));
    }

    proptest! {
        /// The row-difference encoder gives exactly the runs of the column-major walk, for
        /// widths that are and are not multiples of the 8-pixel word and the 64-pixel block,
        /// with arbitrary byte values as "inside".
        #[test]
        fn encode_matches_the_column_walk(
            w in 1usize..200, h in 1usize..30, seed in any::<u64>(), density in 0u8..5,
        ) {
            let mut s = seed | 1;
            let mask: Vec<u8> = (0..w * h).map(|_| {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                let inside = match density { 0 => false, 4 => true, d => (s % 4) < d as u64 };
                if inside { (s >> 8) as u8 | 1 } else { 0 }
            }).collect();
            let rle = Rle::encode(&mask, w as u32, h as u32).unwrap();
            prop_assert_eq!(rle.runs().unwrap(), reference_runs(&mask, w, h));
        }

        #[test]
        fn round_trip(w in 1usize..24, h in 1usize..24, seed in any::<u64>(), density in 0u8..4) {
            let mut s = seed | 1;
            let mask: Vec<u8> = (0..w * h).map(|_| {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                match density { 0 => 0, 3 => 1, d => ((s % 4) < d as u64) as u8 }
            }).collect();
            let rle = Rle::encode(&mask, w as u32, h as u32).unwrap();
            prop_assert_eq!(rle.decode().unwrap(), mask.clone());
            let (area, bbox) = brute_area_bbox(&mask, w, h);
            prop_assert_eq!(rle.area().unwrap(), area);
            prop_assert_eq!(rle.bbox().unwrap().map(|b| b.to_array()), bbox.map(|b| b.map(|v| v as f32)));
        }

        #[test]
        fn rectangles(w in 1u32..300, h in 1u32..300, a in any::<(u16, u16, u16, u16)>()) {
            let (x0, x1) = ((a.0 as u32 % w).min(a.1 as u32 % w), (a.0 as u32 % w).max(a.1 as u32 % w) + 1);
            let (y0, y1) = ((a.2 as u32 % h).min(a.3 as u32 % h), (a.2 as u32 % h).max(a.3 as u32 % h) + 1);
            let mut mask = vec![0u8; (w * h) as usize];
            for y in y0..y1 { for x in x0..x1 { mask[(y * w + x) as usize] = 1; } }
            let rle = Rle::encode(&mask, w, h).unwrap();
            prop_assert_eq!(rle.bbox().unwrap().map(|b| b.to_array()), Some([x0, y0, x1, y1].map(|v| v as f32)));
            prop_assert_eq!(rle.area().unwrap(), ((x1 - x0) * (y1 - y0)) as u64);
            prop_assert_eq!(rle.decode().unwrap(), mask);
        }

        /// The run walk names the same pixel as a brute-force scan of the decoded masks in
        /// column-major order, for outer masks that cover the inner one, or all but some pixels.
        #[test]
        fn first_uncovered_is_the_brute_force_one(
            w in 1usize..20, h in 1usize..20, o in 0usize..4, seed in any::<u64>(),
            density in 0u8..4, holes in 0usize..3,
        ) {
            let mut s = seed | 1;
            let mut next = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let inner: Vec<u8> = (0..w * h).map(|_| match density {
                0 => 0, 3 => 1, d => ((next() % 4) < d as u64) as u8,
            }).collect();
            let (ow, oh) = (w + 2 * o, h + 2 * o);
            let mut outer: Vec<u8> = (0..ow * oh).map(|_| (next() % 3 == 0) as u8).collect();
            for y in 0..h { for x in 0..w {
                if inner[y * w + x] != 0 { outer[(y + o) * ow + x + o] = 1; }
            } }
            for _ in 0..holes {
                let (x, y) = (next() as usize % w, next() as usize % h);
                outer[(y + o) * ow + x + o] = 0;
            }
            let mut want = None;
            'scan: for x in 0..w { for y in 0..h {
                if inner[y * w + x] != 0 && outer[(y + o) * ow + x + o] == 0 {
                    want = Some((x as u32, y as u32));
                    break 'scan;
                }
            } }
            let (ri, ro) = (
                Rle::encode(&inner, w as u32, h as u32).unwrap(),
                Rle::encode(&outer, ow as u32, oh as u32).unwrap(),
            );
            prop_assert_eq!(ro.first_uncovered(&ri, o as u32).unwrap(), want);
        }

        #[test]
        fn arbitrary_strings_never_panic(s in "[0-o]{0,40}", w in 0u32..50, h in 0u32..50) {
            let r = Rle { size: [h, w], counts: s };
            if let Ok(runs) = r.runs() {
                let total: u64 = runs.iter().map(|&x| x as u64).sum();
                prop_assert_eq!(total, w as u64 * h as u64);
                prop_assert!(r.decode().is_ok());
            }
        }
    }
}
