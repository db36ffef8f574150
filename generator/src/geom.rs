//! Small floor-plane geometry: axis-aligned rectangles in (x, z) metres.
use serde::{Deserialize, Serialize};

/// An axis-aligned rectangle on the floor plane, `x0 <= x1`, `z0 <= z1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Minimum x.
    pub x0: f32,
    /// Minimum z.
    pub z0: f32,
    /// Maximum x.
    pub x1: f32,
    /// Maximum z.
    pub z1: f32,
}

impl Rect {
    /// A rectangle from its corners (any order).
    pub fn new(xa: f32, za: f32, xb: f32, zb: f32) -> Rect {
        Rect {
            x0: xa.min(xb),
            z0: za.min(zb),
            x1: xa.max(xb),
            z1: za.max(zb),
        }
    }
    /// A rectangle from its centre and full sizes.
    pub fn centered(cx: f32, cz: f32, w: f32, d: f32) -> Rect {
        Rect::new(cx - w / 2.0, cz - d / 2.0, cx + w / 2.0, cz + d / 2.0)
    }
    /// Width along x.
    pub fn w(&self) -> f32 {
        self.x1 - self.x0
    }
    /// Depth along z.
    pub fn d(&self) -> f32 {
        self.z1 - self.z0
    }
    /// Area in m².
    pub fn area(&self) -> f32 {
        self.w().max(0.0) * self.d().max(0.0)
    }
    /// Centre (x, z).
    pub fn center(&self) -> (f32, f32) {
        ((self.x0 + self.x1) / 2.0, (self.z0 + self.z1) / 2.0)
    }
    /// True when the interiors overlap (touching edges do not count).
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.z0 < o.z1 && o.z0 < self.z1
    }
    /// True when `o` lies inside this rectangle (with tolerance `eps`).
    pub fn contains_rect(&self, o: &Rect, eps: f32) -> bool {
        o.x0 >= self.x0 - eps
            && o.x1 <= self.x1 + eps
            && o.z0 >= self.z0 - eps
            && o.z1 <= self.z1 + eps
    }
    /// True when the point lies inside (closed).
    pub fn contains(&self, x: f32, z: f32) -> bool {
        x >= self.x0 && x <= self.x1 && z >= self.z0 && z <= self.z1
    }
    /// Grown by `m` on every side (shrunk for negative `m`).
    pub fn expand(&self, m: f32) -> Rect {
        Rect {
            x0: self.x0 - m,
            z0: self.z0 - m,
            x1: self.x1 + m,
            z1: self.z1 + m,
        }
    }
    /// Euclidean distance from a point to the rectangle (0 inside).
    pub fn dist(&self, x: f32, z: f32) -> f32 {
        let dx = (self.x0 - x).max(0.0).max(x - self.x1);
        let dz = (self.z0 - z).max(0.0).max(z - self.z1);
        (dx * dx + dz * dz).sqrt()
    }
    /// True when the segment a → b meets the rectangle (closed; slab test, exact).
    pub fn intersects_segment(&self, a: (f32, f32), b: (f32, f32)) -> bool {
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        for (p, d, lo, hi) in [
            (a.0, b.0 - a.0, self.x0, self.x1),
            (a.1, b.1 - a.1, self.z0, self.z1),
        ] {
            if d == 0.0 {
                if p < lo || p > hi {
                    return false;
                }
                continue;
            }
            let (mut u, mut v) = ((lo - p) / d, (hi - p) / d);
            if u > v {
                std::mem::swap(&mut u, &mut v);
            }
            t0 = t0.max(u);
            t1 = t1.min(v);
            if t0 > t1 {
                return false;
            }
        }
        true
    }
    /// Smallest rectangle holding both.
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.min(o.x0),
            z0: self.z0.min(o.z0),
            x1: self.x1.max(o.x1),
            z1: self.z1.max(o.z1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn rect_basics() {
        let a = Rect::new(0.0, 0.0, 2.0, 1.0);
        let b = Rect::new(2.0, 0.0, 3.0, 1.0);
        assert!(!a.overlaps(&b), "touching is not overlapping");
        assert!(a.overlaps(&Rect::new(1.9, 0.5, 3.0, 2.0)));
        assert_eq!(a.area(), 2.0);
        assert_eq!(a.dist(1.0, 0.5), 0.0);
        assert!((a.dist(3.0, 2.0) - 2f32.sqrt()).abs() < 1e-6);
        assert!(a.expand(0.5).contains_rect(&a, 0.0));
        assert!(a.intersects_segment((-1.0, 0.5), (3.0, 0.5)), "crosses");
        assert!(a.intersects_segment((1.0, 0.5), (1.5, 0.6)), "inside");
        assert!(
            !a.intersects_segment((-1.0, 2.0), (3.0, 1.5)),
            "passes above"
        );
        assert!(
            !a.intersects_segment((-1.0, -1.0), (-0.5, 3.0)),
            "passes left"
        );
        assert!(
            a.intersects_segment((-1.0, -1.0), (3.0, 2.0)),
            "diagonal through"
        );
        assert!(
            !a.intersects_segment((2.5, -1.0), (2.5, 3.0)),
            "vertical, outside"
        );
    }
}
