//! The agent's pose on the floor plane and the frame conventions used everywhere.
//!
//! World: metres, y up, floor at y = 0. Yaw is in degrees, counter-clockwise seen from above;
//! yaw 0 faces −z, yaw 90 faces −x. In top-down maps x grows to the right and z grows downwards,
//! so yaw 0 points up the map.
use serde::{Deserialize, Serialize};

/// Agent position (x, z) in metres and heading in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// x in metres.
    pub x: f32,
    /// z in metres.
    pub z: f32,
    /// Heading in degrees, normalised to [0, 360).
    pub yaw_deg: f32,
}

impl Pose {
    /// A pose with its yaw normalised.
    pub fn new(x: f32, z: f32, yaw_deg: f32) -> Pose {
        Pose {
            x,
            z,
            yaw_deg: normalize_deg(yaw_deg),
        }
    }
    /// The exact bits of x, z and yaw: a key that matches a pose only by itself (no rounding).
    pub fn bits(&self) -> [u32; 3] {
        [self.x.to_bits(), self.z.to_bits(), self.yaw_deg.to_bits()]
    }
    /// Unit forward vector on the floor plane as (x, z).
    pub fn forward(&self) -> (f32, f32) {
        let r = self.yaw_deg.to_radians();
        (-r.sin(), -r.cos())
    }
    /// Unit right vector on the floor plane as (x, z).
    pub fn right(&self) -> (f32, f32) {
        let r = self.yaw_deg.to_radians();
        (r.cos(), -r.sin())
    }
    /// Floor-plane distance to (x, z).
    pub fn dist_to(&self, x: f32, z: f32) -> f32 {
        ((self.x - x).powi(2) + (self.z - z).powi(2)).sqrt()
    }
    /// Yaw that faces the point (x, z) from this position.
    pub fn yaw_towards(&self, x: f32, z: f32) -> f32 {
        let (dx, dz) = (x - self.x, z - self.z);
        normalize_deg((-dx).atan2(-dz).to_degrees())
    }
    /// Parses "X,Z,YAW" (metres, metres, degrees).
    pub fn parse(s: &str) -> Option<Pose> {
        let v: Vec<f32> = s
            .split(',')
            .map(|p| p.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .ok()?;
        match v.as_slice() {
            [x, z, yaw] if x.is_finite() && z.is_finite() && yaw.is_finite() => {
                Some(Pose::new(*x, *z, *yaw))
            }
            _ => None,
        }
    }
}

impl std::fmt::Display for Pose {
    /// The `X,Z,YAW` form [`Pose::parse`] reads.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.3},{:.3},{:.1}", self.x, self.z, self.yaw_deg)
    }
}

/// Normalises degrees to [0, 360).
pub fn normalize_deg(d: f32) -> f32 {
    let r = d.rem_euclid(360.0);
    if r >= 360.0 { 0.0 } else { r }
}

/// Signed smallest difference a − b in degrees, in (−180, 180].
pub fn angle_diff_deg(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(360.0);
    if d > 180.0 { d - 360.0 } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn frame_conventions() {
        let p = Pose::new(0.0, 0.0, 0.0);
        let (fx, fz) = p.forward();
        assert!((fx - 0.0).abs() < 1e-6 && (fz + 1.0).abs() < 1e-6);
        let (rx, rz) = p.right();
        assert!((rx - 1.0).abs() < 1e-6 && rz.abs() < 1e-6);
        let l = Pose::new(0.0, 0.0, 90.0);
        let (fx, fz) = l.forward();
        assert!(
            (fx + 1.0).abs() < 1e-6 && fz.abs() < 1e-6,
            "turning left faces -x"
        );
        assert!((p.yaw_towards(-1.0, 0.0) - 90.0).abs() < 1e-4);
        assert!((p.yaw_towards(0.0, -1.0)).abs() < 1e-4);
        assert_eq!(normalize_deg(-2.0), 358.0);
        assert!((angle_diff_deg(1.0, 359.0) - 2.0).abs() < 1e-5);
        assert_eq!(Pose::parse("1,2,30"), Some(Pose::new(1.0, 2.0, 30.0)));
        assert_eq!(Pose::parse("1,2"), None);
        assert_eq!(Pose::parse("1,x,2"), None);
    }
}
