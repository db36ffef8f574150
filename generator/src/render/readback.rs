//! Layout of the readback buffer and its conversion into [`Frame`]s and [`Mask`]s.
//!
//! This runs once per frame on the same cores that rasterise (lavapipe), so every plane is
//! converted in one pass of plain slice loops the compiler vectorises, into buffers reused
//! from the previous frame.
use super::{Frame, Mask, TargetMasks};
use crate::scene::ID_NONE;
use evr_core::mask::BoxAcc;

/// Readback rows must start on 256-byte boundaries.
const ROW_ALIGN: u32 = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;

/// Byte layout of one pose's slot in the readback buffer for full frames: the colour, id and
/// depth planes then the cover (amodal) plane. (The mask path reads back windows instead.)
#[derive(Debug, Clone, Copy)]
pub(super) struct Slot {
    /// Image width.
    pub w: u32,
    /// Image height.
    pub h: u32,
    /// Canvas width.
    pub cw: u32,
    /// Canvas height.
    pub ch: u32,
}

impl Slot {
    /// The slot of a camera's image and canvas.
    pub fn of(cam: &evr_core::camera::CameraConfig) -> Slot {
        Slot {
            w: cam.width,
            h: cam.height,
            cw: cam.canvas_width(),
            ch: cam.canvas_height(),
        }
    }
    /// Bytes of a readback row of `bytes` payload.
    pub fn pad(bytes: u32) -> u64 {
        (bytes.div_ceil(ROW_ALIGN) * ROW_ALIGN) as u64
    }
    /// One image plane of 4-byte texels (colour, ids, depth).
    pub fn plane_size(&self) -> u64 {
        Self::pad(self.w * 4) * self.h as u64
    }
    /// The cover plane on the canvas (1 byte per pixel).
    pub fn cover_size(&self) -> u64 {
        Self::pad(self.cw) * self.ch as u64
    }
    /// A full frame: three image planes and the cover.
    pub fn full_size(&self) -> u64 {
        3 * self.plane_size() + self.cover_size()
    }
}

/// Unpacks one pose's full-frame slot into `f`, reusing its buffers; the depth plane only when
/// `depth` (else `f.depth` is left empty). Pixels with no geometry (id [`ID_NONE`]) get black
/// RGB and depth 0 here: the colour and depth targets are not cleared between frames, only the
/// id target is.
pub(super) fn unpack_frame(
    data: &[u8],
    slot: &Slot,
    target: Option<u32>,
    border: u32,
    depth: bool,
    f: &mut Frame,
) {
    let (w, h) = (slot.w as usize, slot.h as usize);
    let n = w * h;
    f.width = slot.w;
    f.height = slot.h;
    let pad = Slot::pad(slot.w * 4) as usize;
    let plane = slot.plane_size() as usize;
    let (colour, rest) = data.split_at(plane);
    let (ids, rest) = rest.split_at(plane);
    let (depths, cover) = rest.split_at(plane);
    f.rgb.resize(n * 3, 0);
    f.ids.resize(n, 0);
    f.depth.resize(if depth { n } else { 0 }, 0.0);
    for y in 0..h {
        let at = y * pad..y * pad + w * 4;
        let rgb = &mut f.rgb[y * w * 3..(y + 1) * w * 3];
        let id_row = &mut f.ids[y * w..(y + 1) * w];
        rgba_to_rgb(&colour[at.clone()], rgb);
        copy_words(&ids[at.clone()], id_row, u32::from_le_bytes);
        let mut depth_row = depth.then(|| &mut f.depth[y * w..(y + 1) * w]);
        if let Some(d) = depth_row.as_deref_mut() {
            copy_words(&depths[at], d, f32::from_le_bytes);
        }
        // Background is rare (a view through a gap to the outside, or the near plane): find
        // rows with any with a vectorisable test, then clear those pixels.
        if id_row.iter().fold(false, |a, &i| a | (i == ID_NONE)) {
            for (x, (i, c)) in id_row.iter().zip(rgb.chunks_exact_mut(3)).enumerate() {
                if *i == ID_NONE {
                    c.fill(0);
                    if let Some(d) = depth_row.as_deref_mut() {
                        d[x] = 0.0;
                    }
                }
            }
        }
    }
    let old = f.target.take();
    f.target = target.map(|id| {
        let (mut visible, mut amodal) = old
            .map(|t| (t.visible, t.amodal))
            .unwrap_or_else(|| (Mask::new(0, 0), Mask::new(0, 0)));
        visible.width = slot.w;
        visible.height = slot.h;
        visible.data.resize(n, 0);
        let mut vis = BoxAcc::default();
        for (y, (row, ids)) in visible
            .data
            .chunks_exact_mut(w)
            .zip(f.ids.chunks_exact(w))
            .enumerate()
        {
            for (m, &i) in row.iter_mut().zip(ids) {
                *m = u8::from(i == id);
            }
            vis.add_row(y, row);
        }
        let raw = read_mask_into(&mut amodal, cover, slot.cw, slot.ch);
        TargetMasks::new(id, border, visible, vis, (0, 0), amodal, raw, (0, 0))
    });
}

/// `m` placed with its top-left pixel at `at` on an otherwise empty `size.0 × size.1` mask.
pub(super) fn place(m: Mask, at: (u32, u32), size: (u32, u32)) -> Mask {
    if (m.width, m.height) == size {
        return m;
    }
    let mut out = Mask::new(size.0, size.1);
    let (w, mw) = (size.0 as usize, m.width as usize);
    for (r, src) in m.data.chunks_exact(mw.max(1)).enumerate() {
        let at_row = (at.1 as usize + r) * w + at.0 as usize;
        out.data[at_row..at_row + mw].copy_from_slice(src);
    }
    out
}

/// RGBA8 row → RGB8 row (`dst.len() / 3` pixels).
fn rgba_to_rgb(src: &[u8], dst: &mut [u8]) {
    // Four pixels at a time as one fixed 16 → 12 byte shuffle on arrays (three-byte slice
    // copies compiled to a `memcpy` call each: 6 % of an episode's CPU).
    let mut s = src.chunks_exact(16);
    let mut d = dst.chunks_exact_mut(12);
    for (s, d) in (&mut s).zip(&mut d) {
        let (Ok(s), Ok(d)) = (<&[u8; 16]>::try_from(s), <&mut [u8; 12]>::try_from(d)) else {
            continue; // exact chunks: never taken
        };
        *d = [
            s[0], s[1], s[2], s[4], s[5], s[6], s[8], s[9], s[10], s[12], s[13], s[14],
        ];
    }
    for (s, d) in s
        .remainder()
        .chunks_exact(4)
        .zip(d.into_remainder().chunks_exact_mut(3))
    {
        d.copy_from_slice(&s[..3]);
    }
}

/// Little-endian 4-byte words → values (`dst.len()` of them).
fn copy_words<T: Copy + bytemuck::Pod>(src: &[u8], dst: &mut [T], decode: fn([u8; 4]) -> T) {
    if cfg!(target_endian = "little") {
        // Same bytes: a plain copy (the mapped buffer need not be aligned for `T`).
        let n = dst.len() * 4;
        bytemuck::cast_slice_mut::<T, u8>(dst).copy_from_slice(&src[..n]);
    } else {
        for (s, d) in src.chunks_exact(4).zip(dst) {
            *d = decode([s[0], s[1], s[2], s[3]]);
        }
    }
}

/// Strips the row padding of an R8 readback into `m` (reusing its buffer) and returns its area
/// and box, accumulated in the same pass.
pub(super) fn read_mask_into(m: &mut Mask, data: &[u8], w: u32, h: u32) -> BoxAcc {
    let pad = Slot::pad(w) as usize;
    let wu = w as usize;
    m.width = w;
    m.height = h;
    m.data.resize(wu * h as usize, 0);
    let mut acc = BoxAcc::default();
    if wu == 0 {
        return acc; // an empty window: nothing was read back
    }
    for (y, (src, dst)) in data
        .chunks_exact(pad)
        .zip(m.data.chunks_exact_mut(wu.max(1)))
        .enumerate()
        .take(h as usize)
    {
        // The shaders write exactly 0 or 1, so this is a plain copy.
        dst.copy_from_slice(&src[..wu]);
        acc.add_row(y, dst);
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use evr_core::bbox::PixelBox;

    #[test]
    fn rgba_rows_and_words_convert() {
        let src: Vec<u8> = (0..4 * 7).map(|i| i as u8).collect();
        let mut dst = vec![0u8; 3 * 7];
        rgba_to_rgb(&src, &mut dst);
        let want: Vec<u8> = (0..7)
            .flat_map(|p| [4 * p as u8, 4 * p as u8 + 1, 4 * p as u8 + 2])
            .collect();
        assert_eq!(dst, want);
        let words: Vec<u8> = [7u32, 1 << 31]
            .iter()
            .flat_map(|w| w.to_le_bytes())
            .collect();
        let mut out = [0u32; 2];
        copy_words(&words, &mut out, u32::from_le_bytes);
        assert_eq!(out, [7, 1 << 31]);
    }

    #[test]
    fn mask_rows_lose_their_padding_and_give_area_and_box() {
        let (w, h) = (3u32, 2u32);
        let pad = Slot::pad(w) as usize;
        let mut data = vec![0u8; pad * h as usize];
        data[1] = 1;
        data[pad + 2] = 1;
        data[pad + 5] = 1; // in the padding: ignored
        let mut m = Mask::new(0, 0);
        let acc = read_mask_into(&mut m, &data, w, h);
        assert_eq!(m.data, vec![0, 1, 0, 0, 0, 1]);
        assert_eq!(acc.area, 2);
        assert_eq!(acc.bbox((0, 0)), Some(PixelBox::from([1, 0, 3, 2])));
    }
}
