//! The one camera model: pose → view/projection, image and amodal-canvas intrinsics.
//!
//! Pixel conventions used everywhere (renderer, masks, boxes, shards, metrics): pixel (u, v) has
//! its centre at (u + 0.5, v + 0.5); u grows right, v grows down. Boxes are `[x0, y0, x1, y1]`
//! in *image* pixel coordinates with exclusive ends (a one-pixel mask at (u, v) has the box
//! `[u, v, u+1, v+1]`). The amodal canvas is the same camera with `border` extra pixels on every
//! side, so canvas pixel (u, v) is image pixel (u − border, v − border); amodal boxes may
//! therefore have coordinates below 0 or beyond the image size.
use crate::pose::Pose;
use glam::{Mat4, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// Camera parameters (profile fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width in pixels (800).
    pub width: u32,
    /// Image height in pixels (640).
    pub height: u32,
    /// Amodal canvas border on every side in pixels (80).
    pub border: u32,
    /// Horizontal field of view in degrees (60).
    pub hfov_deg: f32,
    /// Camera height above the floor in metres (1.2).
    pub height_m: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width: 800,
            height: 640,
            border: 80,
            hfov_deg: 60.0,
            height_m: 1.2,
        }
    }
}

/// Near clipping plane in metres.
pub const NEAR_M: f32 = 0.05;
/// Far clipping plane in metres.
pub const FAR_M: f32 = 100.0;

impl CameraConfig {
    /// Canvas width (image + 2·border).
    pub fn canvas_width(&self) -> u32 {
        self.width + 2 * self.border
    }
    /// Canvas height (image + 2·border).
    pub fn canvas_height(&self) -> u32 {
        self.height + 2 * self.border
    }
    /// Focal length in pixels (square pixels).
    pub fn focal_px(&self) -> f32 {
        (self.width as f32 / 2.0) / (self.hfov_deg.to_radians() / 2.0).tan()
    }
    /// Vertical field of view of the image in degrees.
    pub fn vfov_deg(&self) -> f32 {
        (2.0 * ((self.height as f32 / 2.0) / self.focal_px()).atan()).to_degrees()
    }
    /// Camera position in the world for a pose.
    pub fn eye(&self, pose: &Pose) -> Vec3 {
        Vec3::new(pose.x, self.height_m, pose.z)
    }
    /// World → camera (right-handed, camera looks down −z).
    pub fn view(&self, pose: &Pose) -> Mat4 {
        let (fx, fz) = pose.forward();
        look_to_rh(self.eye(pose), Vec3::new(fx, 0.0, fz), Vec3::Y)
    }
    /// Camera → clip for a film of `w × h` pixels around the principal point (depth 0..1).
    fn projection_for(&self, w: u32, h: u32) -> Mat4 {
        let f = self.focal_px();
        let fovy = 2.0 * ((h as f32 / 2.0) / f).atan();
        perspective_rh(fovy, w as f32 / h as f32, NEAR_M, FAR_M)
    }
    /// Camera → clip for the image.
    pub fn projection_image(&self) -> Mat4 {
        self.projection_for(self.width, self.height)
    }
    /// Camera → clip for the amodal canvas.
    pub fn projection_canvas(&self) -> Mat4 {
        self.projection_for(self.canvas_width(), self.canvas_height())
    }
    /// Projects a world point to image pixel coordinates and camera depth (metres along the
    /// view axis); None when the point is behind the near plane.
    pub fn project(&self, pose: &Pose, p: Vec3) -> Option<(f32, f32, f32)> {
        let c = self.view(pose) * Vec4::new(p.x, p.y, p.z, 1.0);
        let depth = -c.z;
        if depth < NEAR_M {
            return None;
        }
        let f = self.focal_px();
        let u = self.width as f32 / 2.0 + f * c.x / depth;
        let v = self.height as f32 / 2.0 - f * c.y / depth;
        Some((u, v, depth))
    }
    /// True when the world point projects inside the image and in front of the camera.
    pub fn sees(&self, pose: &Pose, p: Vec3) -> bool {
        matches!(self.project(pose, p), Some((u, v, _))
            if u >= 0.0 && v >= 0.0 && u < self.width as f32 && v < self.height as f32)
    }
    /// Ratio of canvas to image size, used to scale pixel-sized profile numbers.
    pub fn scale_vs_paper(&self) -> f32 {
        self.width as f32 / 800.0
    }
}

/// Right-handed view matrix looking along `dir` (written out: glam 0.34 moved its camera helpers).
fn look_to_rh(eye: Vec3, dir: Vec3, up: Vec3) -> Mat4 {
    let f = dir.normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// Right-handed perspective projection with wgpu's 0..1 depth range.
fn perspective_rh(fovy: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let h = 1.0 / (fovy / 2.0).tan();
    let w = h / aspect;
    let r = far / (near - far);
    Mat4::from_cols(
        Vec4::new(w, 0.0, 0.0, 0.0),
        Vec4::new(0.0, h, 0.0, 0.0),
        Vec4::new(0.0, 0.0, r, -1.0),
        Vec4::new(0.0, 0.0, r * near, 0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_matches_pinhole() {
        let cam = CameraConfig::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        // A point straight ahead at camera height projects to the image centre.
        let (u, v, d) = cam.project(&pose, Vec3::new(0.0, 1.2, -3.0)).unwrap();
        assert!((u - 400.0).abs() < 1e-3 && (v - 320.0).abs() < 1e-3 && (d - 3.0).abs() < 1e-5);
        // At the half-fov angle the point lands on the right image edge.
        let x = 3.0 * (30f32).to_radians().tan();
        let (u, _, _) = cam.project(&pose, Vec3::new(x, 1.2, -3.0)).unwrap();
        assert!((u - 800.0).abs() < 1e-2, "u = {u}");
        assert!(cam.project(&pose, Vec3::new(0.0, 1.2, 1.0)).is_none());
        assert_eq!(cam.canvas_width(), 960);
        assert_eq!(cam.canvas_height(), 800);
    }

    #[test]
    fn clip_space_agrees_with_pixel_projection() {
        let cam = CameraConfig::default();
        let pose = Pose::new(1.0, 2.0, 37.0);
        let p = Vec3::new(-0.3, 0.7, -1.5);
        let (u, v, _) = cam.project(&pose, p).unwrap();
        for (proj, w, h, off) in [
            (cam.projection_image(), cam.width, cam.height, 0.0),
            (
                cam.projection_canvas(),
                cam.canvas_width(),
                cam.canvas_height(),
                80.0,
            ),
        ] {
            let c = proj * cam.view(&pose) * p.extend(1.0);
            let (nx, ny) = (c.x / c.w, c.y / c.w);
            let pu = (nx + 1.0) / 2.0 * w as f32;
            let pv = (1.0 - ny) / 2.0 * h as f32;
            assert!((pu - (u + off)).abs() < 1e-2 && (pv - (v + off)).abs() < 1e-2);
        }
    }
}
