//! The site's generated images: masks as RGBA PNG overlays (the mask's pixels in one colour,
//! the rest transparent, so the page stacks them on the frame and toggles them with CSS) and
//! the instance's top-down map with its paths.
use evr_core::mask::Mask;
use evr_core::pose::Pose;
use evr_core::shards::{PathKind, Rle};
use evr_generator::house::Object;
use evr_generator::viz::TopDown;
use evr_generator::world::World;
use image::ImageEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};

/// Colour and opacity of the ground-truth visible mask.
pub(super) const VISIBLE: [u8; 4] = [40, 220, 90, 120];
/// Colour and opacity of the ground-truth amodal mask.
pub(super) const AMODAL: [u8; 4] = [235, 60, 215, 100];
/// Colour and opacity of a predicted amodal mask.
pub(super) const PREDICTED: [u8; 4] = [30, 150, 255, 125];

/// Map resolution: the `evr house` default, a few hundred pixels across for a house.
const MAP_PX_PER_M: f32 = 40.0;

/// PNG bytes of an RGBA image (best compression: overlays are mostly one transparent run).
pub(super) fn png_rgba(w: u32, h: u32, rgba: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Best, FilterType::Adaptive)
        .write_image(rgba, w, h, image::ExtendedColorType::Rgba8)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// The overlay PNG of a mask in `colour`; None for an empty mask (the page then draws nothing).
pub(super) fn mask_png(rle: &Rle, colour: [u8; 4]) -> Result<Option<Vec<u8>>, String> {
    let m = Mask::from_rle(rle).map_err(|e| e.to_string())?;
    if m.data.iter().all(|&v| v == 0) {
        return Ok(None);
    }
    let mut rgba = vec![0u8; m.data.len() * 4];
    for (px, &v) in rgba.chunks_exact_mut(4).zip(&m.data) {
        if v != 0 {
            px.copy_from_slice(&colour);
        }
    }
    png_rgba(m.width, m.height, &rgba).map(Some)
}

/// The file extension of encoded frame bytes (frames are JPEG or PNG, `shards.image_format`).
pub(super) fn frame_ext(bytes: &[u8]) -> &'static str {
    if bytes.starts_with(b"\x89PNG") {
        "png"
    } else {
        "jpg"
    }
}

/// Colour of a path on the map (and of its legend swatch on the page).
pub(super) fn path_colour(kind: PathKind, index: u32) -> [u8; 3] {
    match kind {
        PathKind::Shortest => [20, 70, 230],
        // Random paths in shades of orange, so several stay apart.
        PathKind::Random => {
            let k = (index % 5) as u8;
            [240 - 20 * k, 140 - 15 * k, 20 + 10 * k]
        }
        PathKind::Active => [200, 0, 200],
    }
}

/// The top-down map of `world` with each `(kind, index, poses)` path drawn and the target's
/// footprint outlined, as PNG.
pub(super) fn map_png(
    world: &World,
    target: Option<&Object>,
    paths: &[(PathKind, u32, &[Pose])],
) -> Result<Vec<u8>, String> {
    let mut td = TopDown::new(&world.house, Some(&world.grid), MAP_PX_PER_M);
    if let Some(o) = target {
        // A thick black-and-white frame around the footprint: visible on every category colour.
        let r = &o.footprint;
        for (d, c) in [
            (0.12, [255, 255, 255]),
            (0.09, [0, 0, 0]),
            (0.06, [255, 255, 255]),
        ] {
            let (x0, z0, x1, z1) = (r.x0 - d, r.z0 - d, r.x1 + d, r.z1 + d);
            td.line(x0, z0, x1, z0, c);
            td.line(x1, z0, x1, z1, c);
            td.line(x1, z1, x0, z1, c);
            td.line(x0, z1, x0, z0, c);
        }
    }
    // Three pixels wide (the path drawn five times, a pixel apart): a 1-pixel line vanishes
    // on the room tints.
    let px = 1.0 / MAP_PX_PER_M;
    for &(kind, index, poses) in paths {
        for (dx, dz) in [(0.0, 0.0), (px, 0.0), (-px, 0.0), (0.0, px), (0.0, -px)] {
            let shifted: Vec<Pose> = poses
                .iter()
                .map(|p| Pose {
                    x: p.x + dx,
                    z: p.z + dz,
                    ..*p
                })
                .collect();
            td.path(&shifted, path_colour(kind, index));
        }
    }
    let img = td.image();
    let (w, h) = img.dimensions();
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Best, FilterType::Adaptive)
        .write_image(img.as_raw(), w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// `#rrggbb` of a colour.
pub(super) fn css(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_overlay_is_coloured_where_the_mask_is_and_empty_masks_give_none() {
        let mut data = vec![0u8; 6 * 4];
        data[6 + 2] = 1; // (x 2, y 1)
        let rle = Rle::encode(&data, 6, 4).unwrap();
        let png = mask_png(&rle, VISIBLE).unwrap().unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (6, 4));
        assert_eq!(img.get_pixel(2, 1).0, VISIBLE);
        assert_eq!(img.get_pixel(3, 1).0, [0, 0, 0, 0]);
        assert_eq!(mask_png(&Rle::empty(6, 4), VISIBLE).unwrap(), None);
        assert_eq!(frame_ext(b"\x89PNG\r\n"), "png");
        assert_eq!(frame_ext(&[0xff, 0xd8, 0xff]), "jpg");
    }
}
