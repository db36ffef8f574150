//! The aligned fusion's geometry (`fusion.kind = "aligned"`, `docs/model.md`): the agent's
//! motion since frame 0, and the warp that brings frame t's C4 map into frame 0's pixel
//! coordinates through the fronto-parallel plane at the target's depth d,
//! p_t ~ K (R + t nᵀ/d) K⁻¹ p_0 with n frame 0's optical axis.
//!
//! Camera frame (OpenCV): x right, y down, z forward. The camera has no pitch or roll and a
//! fixed height (`evr_core::camera`), so frame t differs from frame 0 by a yaw φ about y and a
//! floor translation; y is the same in both.
use evr_core::pose::Pose;
use tch::{Device, Kind, Tensor};

/// Numbers per step of a motion tensor: (right, forward) metres of frame t's camera in frame
/// 0's camera frame and its yaw relative to frame 0 in radians (counter-clockwise, a left turn
/// is positive).
pub const MOTION_DIMS: i64 = 3;

/// Depths the warp uses are clamped to this range (metres): an estimate outside it is
/// certainly wrong, and a plane nearer than the near limit sends frame 0's cells behind frame
/// t's camera after a step forward.
pub const DEPTH_RANGE: (f64, f64) = (0.3, 30.0);

/// Frame t's camera nearer than this to a point (metres along its axis) does not see it.
const NEAR_M: f64 = 0.05;

/// The motion of `pose` relative to `start`: [right m, forward m, yaw rad] in `start`'s
/// camera frame ([`MOTION_DIMS`]). What the agent knows from its own actions and collisions.
pub fn relative_motion(start: &Pose, pose: &Pose) -> [f32; 3] {
    let (dx, dz) = (pose.x - start.x, pose.z - start.z);
    let (fx, fz) = start.forward();
    let (rx, rz) = start.right();
    let yaw = evr_core::pose::angle_diff_deg(pose.yaw_deg, start.yaw_deg).to_radians();
    [dx * rx + dz * rz, dx * fx + dz * fz, yaw]
}

/// Motions [S,3] of the poses of one path relative to its first ([`relative_motion`]).
pub fn path_motion(poses: &[Pose]) -> Vec<f32> {
    match poses.first() {
        Some(start) => poses
            .iter()
            .flat_map(|p| relative_motion(start, p))
            .collect(),
        None => Vec::new(),
    }
}

/// Pinhole intrinsics in model-input pixels (continuous coordinates, pixel (u, v) centred at
/// (u + ½, v + ½), as every box in the project).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal lengths in pixels.
    pub fx: f64,
    /// Vertical focal length in pixels.
    pub fy: f64,
    /// Principal point.
    pub cx: f64,
    /// Principal point, vertical.
    pub cy: f64,
}

impl Intrinsics {
    /// The camera of horizontal field of view `hfov_deg` whose W×H image is resized to the
    /// model input `width × height` (the aspect may change: fx and fy scale apart).
    pub fn of(hfov_deg: f64, image: (u32, u32), width: i64, height: i64) -> Intrinsics {
        let f = (f64::from(image.0) / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        let (sx, sy) = (
            width as f64 / f64::from(image.0),
            height as f64 / f64::from(image.1),
        );
        Intrinsics {
            fx: f * sx,
            fy: f * sy,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        }
    }

    /// Where frame-0 pixels `(u, v)` (any shape) on the plane at depth `d` (broadcast) land in
    /// a frame moved by `motion` [..., 3] (broadcast): `(u_t, v_t, z_t)`, z_t the depth there.
    pub fn transfer(
        &self,
        u: &Tensor,
        v: &Tensor,
        d: &Tensor,
        motion: &Tensor,
    ) -> (Tensor, Tensor, Tensor) {
        let (right, fwd, yaw) = (
            motion.select(-1, 0),
            motion.select(-1, 1),
            motion.select(-1, 2),
        );
        let x = (u - self.cx) / self.fx * d;
        let y = (v - self.cy) / self.fy * d;
        let (qx, qz) = (x - right, d - fwd);
        let (c, s) = (yaw.cos(), yaw.sin());
        let xt = &qx * &c + &qz * &s;
        let zt = -(&qx * &s) + &qz * &c;
        let ut = &xt / &zt * self.fx + self.cx;
        let vt = y / &zt * self.fy + self.cy;
        (ut, vt, zt)
    }

    /// The box of the plane patch `b0` [N,4] (frame-0 pixels) at depth `d` [N] in frames moved
    /// by `motion` [N,3]: the hull of its four corners' images, as the homography maps them.
    pub fn transfer_boxes(&self, b0: &Tensor, d: &Tensor, motion: &Tensor) -> Tensor {
        let xs = Tensor::stack(&[b0.select(1, 0), b0.select(1, 2)], 1);
        let ys = Tensor::stack(&[b0.select(1, 1), b0.select(1, 3)], 1);
        let u = xs.unsqueeze(2).expand([-1, 2, 2], false).reshape([-1, 4]);
        let v = ys.unsqueeze(1).expand([-1, 2, 2], false).reshape([-1, 4]);
        let (ut, vt, _) = self.transfer(&u, &v, &d.unsqueeze(1), &motion.unsqueeze(1));
        let lo = |t: &Tensor| t.amin([1i64].as_slice(), false);
        let hi = |t: &Tensor| t.amax([1i64].as_slice(), false);
        Tensor::stack(&[lo(&ut), lo(&vt), hi(&ut), hi(&vt)], 1)
    }
}

/// Frame t's C4 maps `c4` [N,C,h,w] (stride `stride` input pixels) brought into frame 0's
/// coordinates on a grid `up` times finer: for every cell of that grid (its centre at
/// ((j + ½)·stride/up, (i + ½)·stride/up) input pixels, RoIAlign's convention) the bilinear
/// sample of `c4` where the plane at depth `depth` [N] puts it after `motion` [N,3]. Returns
/// [N,C+1,h·up,w·up]: the warped channels and a last one that is 1 where frame t saw the cell
/// and falls to 0 outside its view (zero padding).
pub fn warp(
    c4: &Tensor,
    motion: &Tensor,
    depth: &Tensor,
    k: &Intrinsics,
    stride: f64,
    up: i64,
) -> Tensor {
    let s = c4.size();
    let (n, h, w) = (s[0], s[2], s[3]);
    let dev = c4.device();
    let (u, v) = cell_centres(h * up, w * up, stride / up as f64, dev);
    let d = depth
        .to_kind(Kind::Float)
        .clamp(DEPTH_RANGE.0, DEPTH_RANGE.1)
        .view([n, 1, 1]);
    let m = motion.to_kind(Kind::Float).view([n, 1, 1, MOTION_DIMS]);
    let (ut, vt, zt) = k.transfer(&u, &v, &d, &m);
    // Normalised coordinates of grid_sample (align_corners false): feature coordinate
    // u/stride − ½ of a map w cells wide is 2(u/stride)/w − 1.
    let gx = &ut * (2.0 / (stride * w as f64)) - 1.0;
    let gy = &vt * (2.0 / (stride * h as f64)) - 1.0;
    // Behind frame t's camera: far outside, so zero padding reads nothing.
    let behind = zt.lt(NEAR_M);
    let out = Tensor::full([1], -4.0, (Kind::Float, dev));
    let grid = Tensor::stack(&[gx.where_self(&behind.logical_not(), &out), gy], -1);
    let ones = Tensor::ones([n, 1, h, w], (c4.kind(), dev));
    let x = Tensor::cat(&[c4, &ones], 1);
    x.grid_sampler_2d(&grid.to_kind(c4.kind()), 0, 0, false)
}

/// [`warp`] without motion: at `up` 1 the maps themselves with a validity channel of ones; on
/// a finer grid the warp of a frame that did not move (whatever the depth).
pub fn unwarped(c4: &Tensor, k: &Intrinsics, stride: f64, up: i64) -> Tensor {
    let s = c4.size();
    if up == 1 {
        let ones = Tensor::ones([s[0], 1, s[2], s[3]], (c4.kind(), c4.device()));
        return Tensor::cat(&[c4, &ones], 1);
    }
    let still = Tensor::zeros([s[0], MOTION_DIMS], (Kind::Float, c4.device()));
    let depth = Tensor::ones([s[0]], (Kind::Float, c4.device()));
    warp(c4, &still, &depth, k, stride, up)
}

/// Input-pixel centres (u [h,w], v [h,w]) of a C4 map's cells.
fn cell_centres(h: i64, w: i64, stride: f64, dev: Device) -> (Tensor, Tensor) {
    let opts = (Kind::Float, dev);
    let u = (Tensor::arange(w, opts) + 0.5) * stride;
    let v = (Tensor::arange(h, opts) + 0.5) * stride;
    (
        u.view([1, w]).expand([h, w], false),
        v.view([h, 1]).expand([h, w], false),
    )
}

/// The depth of a target in frame 0 (metres along the optical axis) from the floor distance to
/// its centre and the column of its amodal box's centre `u_centre` in a `width`-pixel image of
/// horizontal field of view `hfov_deg`: the training target of the depth head and the oracle's
/// input.
pub fn target_depth(floor_distance_m: f32, u_centre: f32, width: u32, hfov_deg: f32) -> f32 {
    let f = (width as f32 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
    let tan = (u_centre - width as f32 / 2.0) / f;
    floor_distance_m / (1.0 + tan * tan).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use evr_core::camera::CameraConfig;
    use glam::Vec3;

    fn ci_camera() -> CameraConfig {
        CameraConfig {
            width: 200,
            height: 160,
            border: 20,
            hfov_deg: 60.0,
            height_m: 1.2,
        }
    }

    #[test]
    fn motion_is_in_the_start_frame() {
        // Yaw 90 faces −x; its right is −z.
        let start = Pose::new(1.0, 2.0, 90.0);
        let m = relative_motion(&start, &Pose::new(0.0, 1.5, 120.0));
        assert!(
            (m[0] - 0.5).abs() < 1e-6 && (m[1] - 1.0).abs() < 1e-6,
            "{m:?}"
        );
        assert!((m[2] - 30f32.to_radians()).abs() < 1e-6);
        let m = relative_motion(&start, &Pose::new(1.0, 2.0, 80.0));
        assert!(m[0].abs() < 1e-6 && m[1].abs() < 1e-6 && (m[2] + 10f32.to_radians()).abs() < 1e-6);
        assert_eq!(path_motion(&[start, start]), vec![0.0; 6]);
    }

    /// The propagated box of a fronto-parallel rectangle at a known depth matches the camera's
    /// projection of its corners in the moved frame within one pixel (ci camera, model input
    /// 120×96), for turns, strafes and forward and backward steps.
    #[test]
    fn propagated_boxes_match_the_renderer_projection() {
        let cam = ci_camera();
        let k = Intrinsics::of(60.0, (cam.width, cam.height), 120, 96);
        let (sx, sy) = (120.0 / 200.0, 96.0 / 160.0);
        let start = Pose::new(0.3, -0.2, 20.0);
        let d = 2.5f32;
        // A 0.8 × 0.6 m rectangle facing the start camera, centred 0.3 m right of its axis and
        // 0.2 m below its height, d metres ahead.
        let (f, r) = (start.forward(), start.right());
        let corner = |a: f32, b: f32| {
            let lateral = 0.3 + a;
            Vec3::new(
                start.x + f.0 * d + r.0 * lateral,
                cam.height_m - 0.2 + b,
                start.z + f.1 * d + r.1 * lateral,
            )
        };
        let corners = [
            corner(-0.4, -0.3),
            corner(0.4, -0.3),
            corner(-0.4, 0.3),
            corner(0.4, 0.3),
        ];
        let bbox = |pose: &Pose| {
            let pts: Vec<(f32, f32)> = corners
                .iter()
                .map(|c| {
                    let (u, v, _) = cam.project(pose, *c).unwrap();
                    (u * sx, v * sy)
                })
                .collect();
            let fold = |g: fn(f32, f32) -> f32, i: usize, init: f32| {
                pts.iter()
                    .map(|p| if i == 0 { p.0 } else { p.1 })
                    .fold(init, g)
            };
            [
                fold(f32::min, 0, f32::MAX),
                fold(f32::min, 1, f32::MAX),
                fold(f32::max, 0, f32::MIN),
                fold(f32::max, 1, f32::MIN),
            ]
        };
        let b0 = bbox(&start);
        let step = |fwd: f32, right: f32, turn: f32| {
            Pose::new(
                start.x + f.0 * fwd + r.0 * right,
                start.z + f.1 * fwd + r.1 * right,
                start.yaw_deg + turn,
            )
        };
        let poses = [
            start,
            step(0.25, 0.0, 0.0),
            step(1.0, 0.0, 0.0),
            step(-0.5, 0.0, 0.0),
            step(0.0, 0.25, 0.0),
            step(0.0, -0.75, 0.0),
            step(0.0, 0.0, 10.0),
            step(0.0, 0.0, -20.0),
            step(0.5, -0.25, 30.0),
        ];
        let n = poses.len() as i64;
        let motion: Vec<f32> = poses
            .iter()
            .flat_map(|p| relative_motion(&start, p))
            .collect();
        let got = k.transfer_boxes(
            &Tensor::from_slice(&b0).view([1, 4]).expand([n, 4], false),
            &Tensor::full([n], f64::from(d), (Kind::Float, Device::Cpu)),
            &Tensor::from_slice(&motion).view([n, 3]),
        );
        let got = Vec::<f32>::try_from(got.reshape([-1])).unwrap();
        for (i, p) in poses.iter().enumerate() {
            let want = bbox(p);
            for c in 0..4 {
                let e = (got[i * 4 + c] - want[c]).abs();
                assert!(
                    e < 1.0,
                    "pose {p}: {:?} vs {want:?}",
                    &got[i * 4..i * 4 + 4]
                );
            }
        }
    }

    #[test]
    fn no_motion_warps_to_the_map_itself() {
        let c4 = Tensor::randn([3, 5, 6, 8], (Kind::Float, Device::Cpu));
        let k = Intrinsics::of(60.0, (200, 160), 120, 96);
        let w = warp(
            &c4,
            &Tensor::zeros([3, 3], (Kind::Float, Device::Cpu)),
            &Tensor::from_slice(&[1.0f32, 2.5, 7.0]),
            &k,
            16.0,
            1,
        );
        assert!(w.allclose(&unwarped(&c4, &k, 16.0, 1), 1e-5, 1e-5, false));
        // On a twice finer grid, no motion is bilinear upsampling inside the map.
        let w2 = warp(
            &c4,
            &Tensor::zeros([3, 3], (Kind::Float, Device::Cpu)),
            &Tensor::from_slice(&[1.0f32, 2.5, 7.0]),
            &k,
            16.0,
            2,
        );
        assert_eq!(w2.size(), vec![3, 6, 12, 16]);
        let up = c4.upsample_bilinear2d([12, 16], false, None, None);
        let inner = |t: &Tensor| t.narrow(2, 1, 10).narrow(3, 1, 14);
        assert!(inner(&w2.narrow(1, 0, 5)).allclose(&inner(&up), 1e-5, 1e-5, false));
        assert!(w2.allclose(&unwarped(&c4, &k, 16.0, 2), 1e-6, 1e-6, false));
    }

    #[test]
    fn a_turn_shifts_the_map_and_marks_what_left_the_view() {
        // Turning left by the angle of two cells moves the content two cells to the right in
        // the new frame: frame 0's cell j reads frame t's cell j + 2.
        let k = Intrinsics::of(60.0, (200, 160), 120, 96);
        let c4 = Tensor::arange(8, (Kind::Float, Device::Cpu))
            .view([1, 1, 1, 8])
            .expand([1, 1, 6, 8], false)
            .contiguous();
        // A yaw small enough that the column mapping stays near-linear around the centre.
        let yaw = (32.0 / k.fx).atan() as f32;
        let w = warp(
            &c4,
            &Tensor::from_slice(&[0.0f32, 0.0, yaw]).view([1, 3]),
            &Tensor::from_slice(&[2.0f32]),
            &k,
            16.0,
            1,
        );
        let row = Vec::<f32>::try_from(w.select(1, 0).select(1, 3).reshape([-1])).unwrap();
        assert!((row[3] - 5.0).abs() < 0.15, "{row:?}");
        let valid = Vec::<f32>::try_from(w.select(1, 1).select(1, 3).reshape([-1])).unwrap();
        assert!(valid[0] > 0.99 && valid[7] < 0.01, "{valid:?}");
    }

    #[test]
    fn target_depth_is_the_axis_component() {
        // Straight ahead: the floor distance; at the image edge (30°): d·cos 30°.
        assert!((target_depth(3.0, 100.0, 200, 60.0) - 3.0).abs() < 1e-6);
        let d = target_depth(3.0, 200.0, 200, 60.0);
        assert!((d - 3.0 * 30f32.to_radians().cos()).abs() < 1e-4, "{d}");
    }
}
