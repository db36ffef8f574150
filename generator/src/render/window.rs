//! The target's pixel windows for the mask-only path: conservative rectangles, computed on the
//! CPU from the target's projected corners, outside which the target covers no pixel; and the
//! scene's triangles that can draw inside such a window (or inside the whole image: the full
//! frames draw only the triangles that can reach it).
//!
//! Why this is exact: with every corner of a triangle in front of the eye, its rasterised
//! pixels lie inside the box of its projected corners, so the target's visible and amodal
//! pixels lie inside the window (widened by [`MARGIN`] pixels against rounding). Rendering only
//! inside the window (scissor) and reading back only the window therefore gives the same
//! masks, areas and boxes as the whole image. A triangle is left out of the visible pass only
//! when all three corners lie beyond the same side plane of the window's pyramid (or before the
//! near plane), so it would have drawn no pixel inside the window; the kept ones are drawn in
//! their original order, so depth ties inside the window resolve as before.
use super::portal::Sight;
use evr_core::camera::{CameraConfig, NEAR_M};
use evr_core::pose::Pose;
use glam::Vec3;

/// Pixels added on every side of the projected box: far more than the CPU-versus-GPU rounding
/// of a projected corner (a thousandth of a pixel) plus the rasteriser's pixel-centre rule.
pub(super) const MARGIN: i64 = 2;

/// A pixel rectangle `[x0, x1) × [y0, y1)`; empty when either side is zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Window {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Window {
    /// Nothing at all.
    pub const EMPTY: Window = Window {
        x0: 0,
        y0: 0,
        x1: 0,
        y1: 0,
    };
    /// The whole `w × h` surface.
    pub fn full(w: u32, h: u32) -> Window {
        Window {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        }
    }
    /// Width in pixels.
    pub fn w(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }
    /// Height in pixels.
    pub fn h(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }
    /// True when it holds no pixel.
    pub fn is_empty(&self) -> bool {
        self.w() == 0 || self.h() == 0
    }
    /// The box `[u0, u1] × [v0, v1]` (pixel coordinates, offset by `shift`) widened by
    /// [`MARGIN`] and clipped to a `w × h` surface.
    fn around(b: [f64; 4], shift: f64, w: u32, h: u32) -> Window {
        let clip = |x: f64, lim: u32| (x as i64).clamp(0, lim as i64) as u32;
        let m = MARGIN as f64;
        let win = Window {
            x0: clip((b[0] + shift).floor() - m, w),
            y0: clip((b[1] + shift).floor() - m, h),
            x1: clip((b[2] + shift).ceil() + m, w),
            y1: clip((b[3] + shift).ceil() + m, h),
        };
        if win.is_empty() { Window::EMPTY } else { win }
    }
}

/// Camera-space point (x right, y up, d forward along the view axis), in f64.
fn to_camera(view: &[[f64; 4]; 4], p: Vec3) -> (f64, f64, f64) {
    let (px, py, pz) = (p.x as f64, p.y as f64, p.z as f64);
    let row = |r: usize| view[0][r] * px + view[1][r] * py + view[2][r] * pz + view[3][r];
    (row(0), row(1), -row(2))
}

fn view_f64(cam: &CameraConfig, pose: &Pose) -> [[f64; 4]; 4] {
    cam.view(pose)
        .to_cols_array_2d()
        .map(|c| c.map(|v| v as f64))
}

/// The windows (image, canvas) outside which the object with corners `points` covers no pixel.
/// The whole image and canvas when a corner is close to or behind the eye (a triangle crossing
/// the eye plane does not project inside its corners' box); both empty without corners.
pub(super) fn target_windows(
    cam: &CameraConfig,
    pose: &Pose,
    points: impl Iterator<Item = Vec3>,
) -> (Window, Window) {
    let (cw, ch) = (cam.canvas_width(), cam.canvas_height());
    let full = (Window::full(cam.width, cam.height), Window::full(cw, ch));
    let view = view_f64(cam, pose);
    let f = cam.focal_px() as f64;
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in points {
        let (x, y, d) = to_camera(&view, p);
        if d < NEAR_M as f64 * 0.5 {
            return full;
        }
        // Canvas pixel coordinates (the canvas shares the image's focal length and centre).
        let u = cw as f64 / 2.0 + f * x / d;
        let v = ch as f64 / 2.0 - f * y / d;
        b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
    }
    if b[0] > b[2] {
        return (Window::EMPTY, Window::EMPTY);
    }
    let canvas = Window::around(b, 0.0, cw, ch);
    let image = Window::around(b, -(cam.border as f64), cam.width, cam.height);
    (image, canvas)
}

/// Appends to `out`, in their order, the triangles of `tris` (index triples into `positions`)
/// that can draw a pixel inside the image window `win` and, with `seen` (the triangles'
/// floor-plane boxes and the pose's sight lines), that a line of sight reaches. `codes` is
/// scratch space.
#[allow(clippy::too_many_arguments)]
pub(super) fn cull_into(
    cam: &CameraConfig,
    pose: &Pose,
    win: Window,
    positions: &[Vec3],
    tris: &[u32],
    seen: Option<(&[[f32; 4]], &Sight)>,
    codes: &mut Vec<u8>,
    out: &mut Vec<u32>,
) {
    outcodes(cam, pose, win, positions, codes);
    keep_into(tris, codes, seen, out);
}

/// Sets `codes` to each position's outcode against the pyramid of the image window `win` (one
/// bit per side plane it lies beyond, and one for lying before half the near plane).
pub(super) fn outcodes(
    cam: &CameraConfig,
    pose: &Pose,
    win: Window,
    positions: &[Vec3],
    codes: &mut Vec<u8>,
) {
    let view = view_f64(cam, pose);
    let f = cam.focal_px() as f64;
    let m = MARGIN as f64;
    // Side planes through the eye at the window's edges (pixel edges, widened by the margin),
    // as offsets from the principal point: a point (x, y, d) projects left of the window when
    // f·x < left·d, and so on; these half-spaces are exact for points behind the eye too.
    let (cx, cy) = (cam.width as f64 / 2.0, cam.height as f64 / 2.0);
    let left = win.x0 as f64 - m - cx;
    let right = win.x1 as f64 + m - cx;
    let top = win.y0 as f64 - m - cy;
    let bottom = win.y1 as f64 + m - cy;
    let near = NEAR_M as f64 * 0.5;
    codes.clear();
    codes.extend(positions.iter().map(|&p| {
        let (x, y, d) = to_camera(&view, p);
        let (fx, fy) = (f * x, -f * y);
        u8::from(fx < left * d)
            | u8::from(fx > right * d) << 1
            | u8::from(fy < top * d) << 2
            | u8::from(fy > bottom * d) << 3
            | u8::from(d < near) << 4
    }));
}

/// Appends to `out`, in their order, the triangles of `tris` whose corners' `codes` share no
/// plane (the others lie wholly beyond one plane and draw no pixel inside the window) and, with
/// `seen`, whose floor-plane box (`seen.0[k]` for the k-th triangle of `tris`) a line of sight
/// reaches (the others are behind walls).
pub(super) fn keep_into(
    tris: &[u32],
    codes: &[u8],
    seen: Option<(&[[f32; 4]], &Sight)>,
    out: &mut Vec<u32>,
) {
    for (k, t) in tris.chunks_exact(3).enumerate() {
        let c = |i: u32| codes.get(i as usize).copied().unwrap_or(0);
        if c(t[0]) & c(t[1]) & c(t[2]) == 0
            && seen.is_none_or(|(boxes, sight)| boxes.get(k).is_none_or(|&b| sight.may_see(b)))
        {
            out.extend_from_slice(t);
        }
    }
}

/// The floor-plane box `[x0, z0, x1, z1]` of each triangle of `tris`.
pub(super) fn floor_boxes(positions: &[Vec3], tris: &[u32]) -> Vec<[f32; 4]> {
    tris.chunks_exact(3)
        .map(|t| {
            let mut b = [
                f32::INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::NEG_INFINITY,
            ];
            for &i in t {
                if let Some(p) = positions.get(i as usize) {
                    b = [b[0].min(p.x), b[1].min(p.z), b[2].max(p.x), b[3].max(p.z)];
                }
            }
            b
        })
        .collect()
}
