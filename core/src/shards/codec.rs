//! RGB frame codecs for the shards: JPEG (lossy, default quality 90, 4:2:0) and PNG (lossless).
//!
//! Encoding uses the `jpeg-encoder` crate (pure Rust, AVX2 paths with its `simd` feature, chosen
//! by measurement: see `docs/dataset-format.md` and the ignored `codec_speed` test); decoding
//! goes through the `image` crate (zune-jpeg / png). Both are deterministic: the same pixels
//! give the same bytes.
use crate::error::{Error, Result};
use crate::profile::ImageFormat;

fn img_err(what: &str, message: impl std::fmt::Display) -> Error {
    Error::Image {
        what: what.to_string(),
        message: message.to_string(),
    }
}

fn check_len(rgb: &[u8], w: u32, h: u32) -> Result<()> {
    let want = w as usize * h as usize * 3;
    if rgb.len() != want || w == 0 || h == 0 {
        return Err(img_err(
            "encode",
            format!(
                "{} bytes for a {w}×{h} RGB image (need {want}, sizes > 0)",
                rgb.len()
            ),
        ));
    }
    Ok(())
}

/// Encodes row-major RGB8 pixels as a baseline JPEG with 4:2:0 chroma subsampling: with the
/// system libjpeg-turbo when the crate feature `turbojpeg` is on, else with `jpeg-encoder`.
/// (The two encoders give different bytes, so a dataset's checksums depend on the feature.)
pub fn encode_jpeg(rgb: &[u8], w: u32, h: u32, quality: u8) -> Result<Vec<u8>> {
    #[cfg(feature = "turbojpeg")]
    {
        encode_jpeg_turbo(rgb, w, h, quality)
    }
    #[cfg(not(feature = "turbojpeg"))]
    {
        encode_jpeg_pure(rgb, w, h, quality)
    }
}

/// JPEG through libjpeg-turbo's TurboJPEG API (feature `turbojpeg`, Debian `libturbojpeg0-dev`).
#[cfg(feature = "turbojpeg")]
pub fn encode_jpeg_turbo(rgb: &[u8], w: u32, h: u32, quality: u8) -> Result<Vec<u8>> {
    check_len(rgb, w, h)?;
    let image = turbojpeg::Image {
        pixels: rgb,
        width: w as usize,
        pitch: w as usize * 3,
        height: h as usize,
        format: turbojpeg::PixelFormat::RGB,
    };
    let out = turbojpeg::compress(
        image,
        quality.clamp(1, 100) as i32,
        turbojpeg::Subsamp::Sub2x2,
    )
    .map_err(|e| img_err("encode", e))?;
    Ok(out.to_vec())
}

/// JPEG through the pure-Rust `jpeg-encoder` crate (AVX2 paths detected at run time).
pub fn encode_jpeg_pure(rgb: &[u8], w: u32, h: u32, quality: u8) -> Result<Vec<u8>> {
    check_len(rgb, w, h)?;
    let (w16, h16) = match (u16::try_from(w), u16::try_from(h)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(img_err("encode", "JPEG sides must be below 65536")),
    };
    let mut out = Vec::with_capacity(rgb.len() / 8);
    let mut enc = jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100));
    enc.set_sampling_factor(jpeg_encoder::SamplingFactor::F_2_2);
    enc.encode(rgb, w16, h16, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| img_err("encode", e))?;
    Ok(out)
}

/// Encodes row-major RGB8 pixels as PNG (fast zlib level, adaptive filters; lossless).
pub fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    check_len(rgb, w, h)?;
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| img_err("encode", e))?;
    Ok(out)
}

/// Encodes a row-major 8-bit grey plane (the views' class labels) as PNG, losslessly.
pub fn encode_png_grey8(px: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    png_plane(px, w, h, image::ExtendedColorType::L8)
}

/// Encodes a row-major 16-bit grey plane (the views' depth in millimetres) as PNG, losslessly.
pub fn encode_png_grey16(px: &[u16], w: u32, h: u32) -> Result<Vec<u8>> {
    // PNG stores 16-bit samples big-endian; `image` expects native-endian u16s as bytes.
    let bytes: Vec<u8> = px.iter().flat_map(|v| v.to_ne_bytes()).collect();
    png_plane(&bytes, w, h, image::ExtendedColorType::L16)
}

fn png_plane(bytes: &[u8], w: u32, h: u32, colour: image::ExtendedColorType) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let per = colour.bits_per_pixel() as usize / 8;
    if bytes.len() != w as usize * h as usize * per || w == 0 || h == 0 {
        return Err(img_err(
            "encode",
            format!(
                "{} bytes for a {w}×{h} grey plane of {per} byte(s) a pixel",
                bytes.len()
            ),
        ));
    }
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(bytes, w, h, colour)
        .map_err(|e| img_err("encode", e))?;
    Ok(out)
}

fn load_png(bytes: &[u8]) -> Result<image::DynamicImage> {
    if sniff(bytes) != Some(ImageFormat::Png) {
        return Err(img_err("decode", "not a PNG"));
    }
    image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .map_err(|e| img_err("decode", e))
}

/// Decodes an 8-bit grey PNG to `(width, height, row-major pixels)`; any other colour type is
/// an error (a converted image would not hold class indices).
pub fn decode_png_grey8(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>)> {
    match load_png(bytes)? {
        image::DynamicImage::ImageLuma8(g) => Ok((g.width(), g.height(), g.into_raw())),
        other => Err(img_err(
            "decode",
            format!("{:?}, want 8-bit grey", other.color()),
        )),
    }
}

/// Decodes a 16-bit grey PNG to `(width, height, row-major pixels)`.
pub fn decode_png_grey16(bytes: &[u8]) -> Result<(u32, u32, Vec<u16>)> {
    match load_png(bytes)? {
        image::DynamicImage::ImageLuma16(g) => Ok((g.width(), g.height(), g.into_raw())),
        other => Err(img_err(
            "decode",
            format!("{:?}, want 16-bit grey", other.color()),
        )),
    }
}

/// Encodes a frame in the profile's format (`quality` is used for JPEG only).
pub fn encode_rgb(rgb: &[u8], w: u32, h: u32, format: ImageFormat, quality: u8) -> Result<Vec<u8>> {
    match format {
        ImageFormat::Jpeg => encode_jpeg(rgb, w, h, quality),
        ImageFormat::Png => encode_png(rgb, w, h),
    }
}

/// File extension for a format (`jpg` / `png`), used in the Image struct's `path`.
pub fn extension(format: ImageFormat) -> &'static str {
    match format {
        ImageFormat::Jpeg => "jpg",
        ImageFormat::Png => "png",
    }
}

/// The format of encoded bytes, from their magic number.
pub fn sniff(bytes: &[u8]) -> Option<ImageFormat> {
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some(ImageFormat::Jpeg)
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some(ImageFormat::Png)
    } else {
        None
    }
}

/// Decodes JPEG or PNG bytes to `(width, height, row-major RGB8)`.
pub fn decode_rgb(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>)> {
    let fmt = match sniff(bytes) {
        Some(ImageFormat::Jpeg) => image::ImageFormat::Jpeg,
        Some(ImageFormat::Png) => image::ImageFormat::Png,
        None => return Err(img_err("decode", "neither JPEG nor PNG")),
    };
    let img = image::load_from_memory_with_format(bytes, fmt).map_err(|e| img_err("decode", e))?;
    let rgb = img.into_rgb8();
    Ok((rgb.width(), rgb.height(), rgb.into_raw()))
}

/// Decodes JPEG or PNG bytes of a `w × h` RGB image into `out` (`w·h·3` bytes, row-major): the
/// loader's path, writing straight into a batch buffer. JPEG goes through libjpeg-turbo when
/// the `turbojpeg` feature is on (about twice as fast as zune-jpeg), else through `image`.
pub fn decode_rgb_into(bytes: &[u8], w: u32, h: u32, out: &mut [u8]) -> Result<()> {
    if out.len() != w as usize * h as usize * 3 {
        return Err(img_err(
            "decode",
            format!("buffer of {} bytes for a {w}x{h} RGB image", out.len()),
        ));
    }
    let check = |found| expect_size(found, w, h);
    #[cfg(feature = "turbojpeg")]
    if sniff(bytes) == Some(ImageFormat::Jpeg) {
        return with_turbo(|dec| {
            check(turbo_dimensions(dec, bytes)?)?;
            let image = turbojpeg::Image {
                pixels: out,
                width: w as usize,
                pitch: w as usize * 3,
                height: h as usize,
                format: turbojpeg::PixelFormat::RGB,
            };
            dec.decompress(bytes, image)
                .map_err(|e| img_err("decode", e))
        });
    }
    check(dimensions(bytes)?)?;
    let (_, _, rgb) = decode_rgb(bytes)?;
    out.copy_from_slice(&rgb);
    Ok(())
}

/// Ok when a frame's `(width, height)` is the expected `w × h`.
fn expect_size((fw, fh): (u32, u32), w: u32, h: u32) -> Result<()> {
    if (fw, fh) == (w, h) {
        Ok(())
    } else {
        Err(img_err(
            "decode",
            format!("frame is {fw}x{fh}, expected {w}x{h}"),
        ))
    }
}

/// Runs `f` with this thread's libjpeg-turbo decompressor (created on first use).
#[cfg(feature = "turbojpeg")]
fn with_turbo<R>(f: impl FnOnce(&mut turbojpeg::Decompressor) -> Result<R>) -> Result<R> {
    thread_local! {
        static DEC: std::cell::RefCell<Option<turbojpeg::Decompressor>> =
            const { std::cell::RefCell::new(None) };
    }
    DEC.with(|d| {
        let mut d = d.borrow_mut();
        if d.is_none() {
            *d = Some(turbojpeg::Decompressor::new().map_err(|e| img_err("decode", e))?);
        }
        let Some(dec) = d.as_mut() else {
            return Err(img_err("decode", "no decompressor"));
        };
        f(dec)
    })
}

/// `(width, height)` from libjpeg-turbo's own header read: the image crate's parses every
/// Huffman table, ~1 % of the loader's CPU at paper size.
#[cfg(feature = "turbojpeg")]
fn turbo_dimensions(dec: &mut turbojpeg::Decompressor, bytes: &[u8]) -> Result<(u32, u32)> {
    let header = dec.read_header(bytes).map_err(|e| img_err("decode", e))?;
    match (u32::try_from(header.width), u32::try_from(header.height)) {
        (Ok(fw), Ok(fh)) => Ok((fw, fh)),
        _ => Err(img_err("decode", "frame size overflows u32")),
    }
}

/// Checks that JPEG or PNG bytes are a `w × h` image that decodes without error or warning,
/// every byte of its entropy-coded data. With libjpeg-turbo a JPEG is decoded at 1/8 scale:
/// every coefficient is still Huffman-decoded, but the inverse DCT keeps only the DC terms and
/// the colour conversion touches 1/64 of the pixels, which makes `evr verify`'s frame check
/// about half the cost of a full decode (`docs/generate.md`). Other formats and builds
/// decode fully.
pub fn check_decodes(bytes: &[u8], w: u32, h: u32) -> Result<()> {
    let check = |found| expect_size(found, w, h);
    #[cfg(feature = "turbojpeg")]
    if sniff(bytes) == Some(ImageFormat::Jpeg) {
        thread_local! {
            static BUF: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        return with_turbo(|dec| {
            check(turbo_dimensions(dec, bytes)?)?;
            // libjpeg-turbo picks the largest scale that fits the output: 1/8 for ⌈w/8⌉×⌈h/8⌉.
            let (sw, sh) = (w.div_ceil(8) as usize, h.div_ceil(8) as usize);
            BUF.with(|b| {
                let mut b = b.borrow_mut();
                b.resize(sw * sh * 3, 0);
                let image = turbojpeg::Image {
                    pixels: &mut b[..],
                    width: sw,
                    pitch: sw * 3,
                    height: sh,
                    format: turbojpeg::PixelFormat::RGB,
                };
                dec.decompress(bytes, image)
                    .map_err(|e| img_err("decode", e))
            })
        });
    }
    let (fw, fh, _) = decode_rgb(bytes)?;
    check((fw, fh))
}

/// Reads only the header: `(width, height)` of JPEG or PNG bytes.
pub fn dimensions(bytes: &[u8]) -> Result<(u32, u32)> {
    let fmt = match sniff(bytes) {
        Some(ImageFormat::Jpeg) => image::ImageFormat::Jpeg,
        Some(ImageFormat::Png) => image::ImageFormat::Png,
        None => return Err(img_err("decode", "neither JPEG nor PNG")),
    };
    image::ImageReader::with_format(std::io::Cursor::new(bytes), fmt)
        .into_dimensions()
        .map_err(|e| img_err("decode", e))
}

/// A deterministic render-like test picture: smooth gradients, a few flat boxes and mild
/// per-pixel texture noise (used by tests and the codec measurement).
pub fn test_pattern(w: u32, h: u32, seed: u64) -> Vec<u8> {
    let mut out = Vec::with_capacity(w as usize * h as usize * 3);
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    for y in 0..h {
        for x in 0..w {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let n = (s % 17) as i32 - 8;
            let (fx, fy) = (x as f32 / w as f32, y as f32 / h as f32);
            let boxed = ((x / 97 + y / 71 + seed as u32) % 5) as i32 * 20;
            let r = 60.0 + 150.0 * fx;
            let g = 40.0 + 120.0 * fy;
            let b = 90.0 + 60.0 * (fx * 7.0 + fy * 3.0).sin();
            for c in [r, g, b] {
                out.push((c as i32 + boxed + n).clamp(0, 255) as u8);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_planes_round_trip_exactly_and_refuse_other_types() {
        let (w, h) = (7u32, 5u32);
        let l: Vec<u8> = (0..35).map(|i| (i * 7 % 20) as u8).collect();
        let d: Vec<u16> = (0..35).map(|i| (i * 1871) as u16).collect();
        let lb = encode_png_grey8(&l, w, h).unwrap();
        let db = encode_png_grey16(&d, w, h).unwrap();
        assert_eq!(decode_png_grey8(&lb).unwrap(), (w, h, l));
        assert_eq!(decode_png_grey16(&db).unwrap(), (w, h, d));
        assert!(decode_png_grey8(&db).is_err());
        assert!(decode_png_grey16(&lb).is_err());
        let rgb = encode_png(&[0; 35 * 3], w, h).unwrap();
        assert!(decode_png_grey8(&rgb).is_err());
        assert!(encode_png_grey8(&[0; 3], w, h).is_err());
    }

    #[test]
    fn jpeg_round_trip_is_close_and_deterministic() {
        let (w, h) = (120, 96);
        let px = test_pattern(w, h, 3);
        let a = encode_jpeg(&px, w, h, 90).unwrap();
        assert_eq!(a, encode_jpeg(&px, w, h, 90).unwrap());
        assert_eq!(dimensions(&a).unwrap(), (w, h));
        let (dw, dh, back) = decode_rgb(&a).unwrap();
        assert_eq!((dw, dh), (w, h));
        let mad: f64 = px
            .iter()
            .zip(&back)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .sum::<f64>()
            / px.len() as f64;
        assert!(mad < 6.0, "mean abs error {mad}");
    }

    #[test]
    fn png_is_lossless() {
        let (w, h) = (33, 17);
        let px = test_pattern(w, h, 1);
        let p = encode_png(&px, w, h).unwrap();
        assert_eq!(decode_rgb(&p).unwrap(), (w, h, px));
    }

    #[test]
    fn decoding_into_a_buffer_matches_decode_and_checks_the_size() {
        let (w, h) = (48, 40);
        let px = test_pattern(w, h, 5);
        for bytes in [
            encode_jpeg(&px, w, h, 90).unwrap(),
            encode_png(&px, w, h).unwrap(),
        ] {
            let mut out = vec![0u8; (w * h * 3) as usize];
            decode_rgb_into(&bytes, w, h, &mut out).unwrap();
            // libjpeg-turbo and zune-jpeg may round a few pixels differently; PNG is exact.
            let (_, _, back) = decode_rgb(&bytes).unwrap();
            let mad = back
                .iter()
                .zip(&out)
                .map(|(a, b)| a.abs_diff(*b) as f64)
                .sum::<f64>()
                / out.len() as f64;
            assert!(mad < 0.5, "mean abs difference {mad}");
            if sniff(&bytes) == Some(ImageFormat::Png) {
                assert_eq!(back, out);
            }
            let mut other = vec![0u8; (h * w * 3) as usize];
            let err = decode_rgb_into(&bytes, h, w, &mut other).unwrap_err();
            assert!(
                err.to_string().contains("frame is 48x40, expected 40x48"),
                "{err}"
            );
            assert!(decode_rgb_into(&bytes, w, h, &mut out[1..]).is_err());
        }
        let mut out = vec![0u8; 12];
        assert!(decode_rgb_into(&[0xFF, 0xD8, 0xFF, 0, 1, 2], 2, 2, &mut out).is_err());
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(encode_jpeg(&[0; 10], 2, 2, 90).is_err());
        assert!(decode_rgb(b"hello").is_err());
        assert!(decode_rgb(&[0xFF, 0xD8, 0xFF, 0, 1, 2]).is_err());
        let px = test_pattern(16, 16, 0);
        let mut j = encode_jpeg(&px, 16, 16, 90).unwrap();
        j.truncate(j.len() / 2);
        let _ = decode_rgb(&j); // may decode partially, must not panic
    }

    /// Verify's check accepts a frame of the right size (also one whose sides are not
    /// multiples of 8, where the 1/8-scale decode rounds up) and rejects another size and a
    /// truncated stream, as the full decode does.
    #[test]
    fn check_decodes_agrees_with_the_full_decode() {
        for (w, h) in [(37, 29), (64, 48)] {
            let px = test_pattern(w, h, 3);
            let j = encode_jpeg(&px, w, h, 90).unwrap();
            check_decodes(&j, w, h).unwrap();
            assert!(check_decodes(&j, w + 1, h).is_err());
            let mut full = vec![0u8; (w * h * 3) as usize];
            decode_rgb_into(&j, w, h, &mut full).unwrap();
            let mut cut = j.clone();
            cut.truncate(j.len() * 2 / 3);
            assert_eq!(
                check_decodes(&cut, w, h).is_err(),
                decode_rgb_into(&cut, w, h, &mut full).is_err()
            );
            #[cfg(feature = "turbojpeg")]
            assert!(
                check_decodes(&cut, w, h).is_err(),
                "a truncated JPEG passed"
            );
            let p = encode_png(&px, w, h).unwrap();
            check_decodes(&p, w, h).unwrap();
            assert!(check_decodes(&p, w, h + 1).is_err());
        }
    }
}

/// One codec measurement of [`bench_codecs`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct CodecTiming {
    /// Encoder or decoder name.
    pub codec: String,
    /// Output size in KB (encoders).
    pub kb: f64,
    /// Milliseconds per frame.
    pub ms: f64,
}

/// Times every available encoder (and the decoders) on a `w × h` textured test frame, `n`
/// repetitions each; `evr bench codec` prints the result.
pub fn bench_codecs(w: u32, h: u32, n: usize) -> Result<Vec<CodecTiming>> {
    use std::time::Instant;
    let px = test_pattern(w, h, 7);
    let n = n.max(1);
    let mut out = Vec::new();
    let mut time = |name: &str, f: &dyn Fn() -> Result<Vec<u8>>| -> Result<Vec<u8>> {
        let bytes = f()?;
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(f()?);
        }
        out.push(CodecTiming {
            codec: name.to_string(),
            kb: bytes.len() as f64 / 1024.0,
            ms: t.elapsed().as_secs_f64() * 1000.0 / n as f64,
        });
        Ok(bytes)
    };
    let j = time("jpeg-encoder q90 4:2:0", &|| {
        encode_jpeg_pure(&px, w, h, 90)
    })?;
    #[cfg(feature = "turbojpeg")]
    time("libjpeg-turbo q90 4:2:0", &|| {
        encode_jpeg_turbo(&px, w, h, 90)
    })?;
    time("image JpegEncoder q90", &|| {
        let mut o = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut o, 90)
            .encode(&px, w, h, image::ExtendedColorType::Rgb8)
            .map_err(|e| Error::Image {
                what: "jpeg".into(),
                message: e.to_string(),
            })?;
        Ok(o)
    })?;
    let p = time("png fast", &|| encode_png(&px, w, h))?;
    for (name, bytes) in [("decode jpeg", &j), ("decode png", &p)] {
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(decode_rgb(bytes)?);
        }
        out.push(CodecTiming {
            codec: name.to_string(),
            kb: 0.0,
            ms: t.elapsed().as_secs_f64() * 1000.0 / n as f64,
        });
    }
    // The loader's decode (libjpeg-turbo into a buffer) and verify's check of the same frame.
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    let t = Instant::now();
    for _ in 0..n {
        decode_rgb_into(&j, w, h, &mut buf)?;
    }
    let full = t.elapsed().as_secs_f64() * 1000.0 / n as f64;
    let t = Instant::now();
    for _ in 0..n {
        check_decodes(&j, w, h)?;
    }
    let checked = t.elapsed().as_secs_f64() * 1000.0 / n as f64;
    for (name, ms) in [("decode jpeg into", full), ("check jpeg (verify)", checked)] {
        out.push(CodecTiming {
            codec: name.to_string(),
            kb: 0.0,
            ms,
        });
    }
    // A target's mask: an ellipse over about a sixth of the frame with an occluder's notch.
    let mask = object_mask(w, h);
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(crate::shards::rle::Rle::encode(&mask, w, h)?);
    }
    let enc = t.elapsed().as_secs_f64() * 1000.0 / n as f64;
    let rle = crate::shards::rle::Rle::encode(&mask, w, h)?;
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(rle.decode()?);
    }
    let dec = t.elapsed().as_secs_f64() * 1000.0 / n as f64;
    let kb = rle.counts.len() as f64 / 1024.0;
    out.push(CodecTiming {
        codec: "rle encode (object mask)".into(),
        kb,
        ms: enc,
    });
    out.push(CodecTiming {
        codec: "rle decode (object mask)".into(),
        kb: 0.0,
        ms: dec,
    });
    // Its area and box, as the renderer's readback accumulates them row by row.
    let m = crate::mask::Mask {
        width: w,
        height: h,
        data: mask,
    };
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(std::hint::black_box(&m).area_and_bbox((0, 0)));
    }
    out.push(CodecTiming {
        codec: "mask area + box (object mask)".into(),
        kb: 0.0,
        ms: t.elapsed().as_secs_f64() * 1000.0 / n as f64,
    });
    Ok(out)
}

/// A `w × h` object-like mask for [`bench_codecs`]: an ellipse with a rectangular bite.
fn object_mask(w: u32, h: u32) -> Vec<u8> {
    let (cx, cy, rx, ry) = (
        w as f32 * 0.45,
        h as f32 * 0.55,
        w as f32 * 0.25,
        h as f32 * 0.22,
    );
    let mut m = vec![0u8; w as usize * h as usize];
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = ((x as f32 - cx) / rx, (y as f32 - cy) / ry);
            let bite = x as f32 > cx && (y as f32) < cy;
            m[(y * w + x) as usize] = u8::from(dx * dx + dy * dy <= 1.0 && !bite);
        }
    }
    m
}
