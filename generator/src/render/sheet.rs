//! Looking at renders: an episode contact sheet (frames in a row, masks as overlays, boxes as
//! outlines, the amodal canvas with its border) and PNG writers for RGB, id maps, depth, masks.
use super::{Frame, Mask};
use crate::error::{Error, Result};
use evr_core::bbox::PixelBox;
use evr_core::error::write_atomic;
use image::{ImageBuffer, Luma, Rgb, RgbImage};
use std::path::{Path, PathBuf};

/// One cell of a contact sheet, borrowed from a [`Frame`] or from decoded shard data.
#[derive(Debug, Clone, Copy)]
pub struct SheetCell<'a> {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Canvas border around the image.
    pub border: u32,
    /// RGB8 row-major image.
    pub rgb: &'a [u8],
    /// Visible mask on the image.
    pub visible: Option<&'a Mask>,
    /// Amodal mask on the canvas.
    pub amodal: Option<&'a Mask>,
    /// Visible box, image coordinates.
    pub visible_box: Option<PixelBox>,
    /// Amodal box, image coordinates.
    pub amodal_box: Option<PixelBox>,
}

impl<'a> SheetCell<'a> {
    /// The cell of a rendered frame (its target's masks and boxes when it has a target).
    pub fn from_frame(f: &'a Frame, border: u32) -> SheetCell<'a> {
        let t = f.target.as_ref();
        SheetCell {
            width: f.width,
            height: f.height,
            border: t.map_or(border, |t| t.border),
            rgb: &f.rgb,
            visible: t.map(|t| &t.visible),
            amodal: t.map(|t| &t.amodal),
            visible_box: t.and_then(|t| t.visible_box),
            amodal_box: t.and_then(|t| t.amodal_box),
        }
    }
}

const GAP: u32 = 8;
const BORDER_GREY: [u8; 3] = [48, 48, 48];
const VISIBLE_TINT: [u8; 3] = [40, 230, 60];
const AMODAL_TINT: [u8; 3] = [40, 120, 255];
const VISIBLE_BOX: [u8; 3] = [0, 255, 0];
const AMODAL_BOX: [u8; 3] = [255, 60, 30];

fn blend(p: &mut Rgb<u8>, c: [u8; 3], a: f32) {
    for (q, c) in p.0.iter_mut().zip(c) {
        *q = (*q as f32 * (1.0 - a) + c as f32 * a).round() as u8;
    }
}

/// The contact sheet of a stored episode record (frames decoded, masks from their RLE).
pub fn episode_sheet(
    rec: &evr_core::shards::schema::EpisodeRecord,
    border: u32,
    downscale: u32,
) -> Result<RgbImage> {
    let mut decoded = Vec::with_capacity(rec.frames.len());
    for (i, f) in rec.frames.iter().enumerate() {
        let missing = || {
            Error::invalid(
                "episode",
                format!("{}: frame {i} lacks masks", rec.episode_id),
            )
        };
        let (w, h, rgb) = evr_core::shards::codec::decode_rgb(&f.bytes)?;
        let vis = Mask::from_rle(rec.visible_mask.get(i).ok_or_else(missing)?)?;
        let amo = Mask::from_rle(rec.amodal_mask.get(i).ok_or_else(missing)?)?;
        decoded.push((w, h, rgb, vis, amo));
    }
    let cells: Vec<SheetCell> = decoded
        .iter()
        .enumerate()
        .map(|(i, (w, h, rgb, vis, amo))| SheetCell {
            width: *w,
            height: *h,
            border,
            rgb,
            visible: Some(vis),
            amodal: Some(amo),
            visible_box: rec.visible_box.get(i).copied().filter(|b| !b.is_empty()),
            amodal_box: rec.amodal_box.get(i).copied().filter(|b| !b.is_empty()),
        })
        .collect();
    contact_sheet(&cells, downscale)
}

/// Outline of `[x0, y0, x1, y1]` (exclusive ends) in `img` coordinates, 2 px wide, clipped.
fn outline(img: &mut RgbImage, b: [i64; 4], c: [u8; 3]) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let mut put = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && x < w && y < h {
            img.put_pixel(x as u32, y as u32, Rgb(c));
        }
    };
    let [x0, y0, x1, y1] = b;
    for t in 0..2 {
        for x in x0..x1 {
            put(x, y0 + t);
            put(x, y1 - 1 - t);
        }
        for y in y0..y1 {
            put(x0 + t, y);
            put(x1 - 1 - t, y);
        }
    }
}

/// Draws one cell on its canvas: grey border band, the image inside, amodal mask tinted blue
/// (also in the band), visible mask tinted green, image edge in white, boxes outlined.
pub fn draw_cell(cell: &SheetCell<'_>) -> Result<RgbImage> {
    let (w, h, b) = (cell.width, cell.height, cell.border);
    if cell.rgb.len() != w as usize * h as usize * 3 {
        return Err(Error::from(evr_core::Error::Image {
            what: "contact sheet".into(),
            message: format!("rgb has {} bytes, expected {w}×{h}×3", cell.rgb.len()),
        }));
    }
    let (cw, ch) = (w + 2 * b, h + 2 * b);
    let mut img = RgbImage::from_pixel(cw, ch, Rgb(BORDER_GREY));
    for y in 0..h {
        for x in 0..w {
            let i = (y as usize * w as usize + x as usize) * 3;
            img.put_pixel(
                x + b,
                y + b,
                Rgb([cell.rgb[i], cell.rgb[i + 1], cell.rgb[i + 2]]),
            );
        }
    }
    if let Some(a) = cell.amodal {
        for y in 0..ch.min(a.height) {
            for x in 0..cw.min(a.width) {
                if a.get(x as i64, y as i64) {
                    blend(img.get_pixel_mut(x, y), AMODAL_TINT, 0.45);
                }
            }
        }
    }
    if let Some(v) = cell.visible {
        for y in 0..h.min(v.height) {
            for x in 0..w.min(v.width) {
                if v.get(x as i64, y as i64) {
                    blend(img.get_pixel_mut(x + b, y + b), VISIBLE_TINT, 0.5);
                }
            }
        }
    }
    if b > 0 {
        let bb = b as i64;
        outline(
            &mut img,
            [bb - 2, bb - 2, bb + w as i64 + 2, bb + h as i64 + 2],
            [255, 255, 255],
        );
    }
    let shift = |bx: PixelBox| bx.to_array().map(|v| v.round() as i64 + b as i64);
    if let Some(bx) = cell.amodal_box {
        outline(&mut img, shift(bx), AMODAL_BOX);
    }
    if let Some(bx) = cell.visible_box {
        outline(&mut img, shift(bx), VISIBLE_BOX);
    }
    Ok(img)
}

/// An episode contact sheet: the cells side by side with a gap, each reduced by the integer
/// factor `downscale` (1 = full size; nearest neighbour).
pub fn contact_sheet(cells: &[SheetCell<'_>], downscale: u32) -> Result<RgbImage> {
    let d = downscale.max(1);
    let drawn: Vec<RgbImage> = cells.iter().map(draw_cell).collect::<Result<_>>()?;
    let cell_w = drawn.iter().map(|i| i.width() / d).max().unwrap_or(0);
    let cell_h = drawn.iter().map(|i| i.height() / d).max().unwrap_or(0);
    let n = drawn.len() as u32;
    let mut sheet = RgbImage::from_pixel(
        (n * (cell_w + GAP) + GAP).max(1),
        cell_h + 2 * GAP,
        Rgb([20, 20, 20]),
    );
    for (k, img) in drawn.iter().enumerate() {
        let ox = GAP + k as u32 * (cell_w + GAP);
        for y in 0..img.height() / d {
            for x in 0..img.width() / d {
                sheet.put_pixel(ox + x, GAP + y, *img.get_pixel(x * d, y * d));
            }
        }
    }
    Ok(sheet)
}

fn png_bytes<P, C>(img: &ImageBuffer<P, C>, what: &str) -> Result<Vec<u8>>
where
    P: image::Pixel + image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| {
            Error::from(evr_core::Error::Image {
                what: what.into(),
                message: e.to_string(),
            })
        })?;
    Ok(out.into_inner())
}

fn size_err(what: &str, got: usize, w: u32, h: u32, per: usize) -> Error {
    Error::from(evr_core::Error::Image {
        what: what.into(),
        message: format!("{got} values for {w}×{h}×{per}"),
    })
}

/// Writes an RGB8 image as PNG (atomically).
pub fn save_rgb_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<()> {
    let img = RgbImage::from_raw(w, h, rgb.to_vec())
        .ok_or_else(|| size_err("rgb png", rgb.len(), w, h, 3))?;
    Ok(write_atomic(path, &png_bytes(&img, "rgb png")?)?)
}

/// Colour of an instance id in false-colour id maps (black for none, stable per id).
pub fn id_colour(id: u32) -> [u8; 3] {
    if id == crate::scene::ID_NONE {
        return [0, 0, 0];
    }
    let h = evr_core::rng::splitmix64(id as u64);
    [
        64 + (h & 0xbf) as u8,
        64 + ((h >> 8) & 0xbf) as u8,
        64 + ((h >> 16) & 0xbf) as u8,
    ]
}

/// Writes an id map as a false-colour PNG.
pub fn save_ids_png(path: &Path, w: u32, h: u32, ids: &[u32]) -> Result<()> {
    if ids.len() != w as usize * h as usize {
        return Err(size_err("id png", ids.len(), w, h, 1));
    }
    let rgb: Vec<u8> = ids.iter().flat_map(|&i| id_colour(i)).collect();
    save_rgb_png(path, w, h, &rgb)
}

/// Writes depth as a 16-bit grey PNG in millimetres (0 = nothing, saturating at 65.535 m).
pub fn save_depth_png(path: &Path, w: u32, h: u32, depth: &[f32]) -> Result<()> {
    let mm: Vec<u16> = depth
        .iter()
        .map(|&d| (d * 1000.0).round().clamp(0.0, 65535.0) as u16)
        .collect();
    let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_raw(w, h, mm)
        .ok_or_else(|| size_err("depth png", depth.len(), w, h, 1))?;
    Ok(write_atomic(path, &png_bytes(&img, "depth png")?)?)
}

/// Writes a mask as a black/white PNG.
pub fn save_mask_png(path: &Path, m: &Mask) -> Result<()> {
    let px: Vec<u8> = m
        .data
        .iter()
        .map(|&b| if b != 0 { 255 } else { 0 })
        .collect();
    let img: ImageBuffer<Luma<u8>, Vec<u8>> = ImageBuffer::from_raw(m.width, m.height, px)
        .ok_or_else(|| size_err("mask png", m.data.len(), m.width, m.height, 1))?;
    Ok(write_atomic(path, &png_bytes(&img, "mask png")?)?)
}

/// Writes `<stem>_rgb.png`, `<stem>_ids.png`, `<stem>_depth_mm.png` and, with a target,
/// `<stem>_visible.png` and `<stem>_amodal.png` into `dir`; returns the paths written.
pub fn save_frame_pngs(frame: &Frame, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let p = |s: &str| dir.join(format!("{stem}_{s}.png"));
    let (w, h) = (frame.width, frame.height);
    let mut out = vec![p("rgb"), p("ids"), p("depth_mm")];
    save_rgb_png(&out[0], w, h, &frame.rgb)?;
    save_ids_png(&out[1], w, h, &frame.ids)?;
    save_depth_png(&out[2], w, h, &frame.depth)?;
    if let Some(t) = &frame.target {
        out.push(p("visible"));
        save_mask_png(&out[3], &t.visible)?;
        out.push(p("amodal"));
        save_mask_png(&out[4], &t.amodal)?;
    }
    Ok(out)
}
