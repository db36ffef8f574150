//! The one pixel-box type: `[x0, y0, x1, y1]` with exclusive ends, in image pixel coordinates
//! (an amodal box may reach below 0 or beyond the image, onto the canvas border). Stored in the
//! shards as `fixed_size_list<float32, 4>`; the renderer's integer boxes convert exactly.
use serde::{Deserialize, Serialize};

/// An axis-aligned pixel box, exclusive ends; the all-zero box is the empty box.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "[f32; 4]", into = "[f32; 4]")]
pub struct PixelBox {
    /// Left edge.
    pub x0: f32,
    /// Top edge.
    pub y0: f32,
    /// Right edge (exclusive).
    pub x1: f32,
    /// Bottom edge (exclusive).
    pub y1: f32,
}

impl From<[f32; 4]> for PixelBox {
    fn from(b: [f32; 4]) -> PixelBox {
        PixelBox::new(b[0], b[1], b[2], b[3])
    }
}

impl From<PixelBox> for [f32; 4] {
    fn from(b: PixelBox) -> [f32; 4] {
        b.to_array()
    }
}

impl From<[i32; 4]> for PixelBox {
    fn from(b: [i32; 4]) -> PixelBox {
        PixelBox::new(b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32)
    }
}

impl PixelBox {
    /// The empty box (all zeros), stored where a target is not visible.
    pub const EMPTY: PixelBox = PixelBox {
        x0: 0.0,
        y0: 0.0,
        x1: 0.0,
        y1: 0.0,
    };

    /// A box from its edges.
    pub const fn new(x0: f32, y0: f32, x1: f32, y1: f32) -> PixelBox {
        PixelBox { x0, y0, x1, y1 }
    }

    /// `[x0, y0, x1, y1]`.
    pub fn to_array(&self) -> [f32; 4] {
        [self.x0, self.y0, self.x1, self.y1]
    }

    /// Width (0 when inverted).
    pub fn width(&self) -> f32 {
        (self.x1 - self.x0).max(0.0)
    }

    /// Height (0 when inverted).
    pub fn height(&self) -> f32 {
        (self.y1 - self.y0).max(0.0)
    }

    /// Area in square pixels.
    pub fn area(&self) -> f32 {
        self.width() * self.height()
    }

    /// True when the box covers no pixel.
    pub fn is_empty(&self) -> bool {
        self.area() <= 0.0
    }

    /// True when the edges are finite and ordered (x0 ≤ x1, y0 ≤ y1).
    pub fn is_ordered(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite()) && self.x0 <= self.x1 && self.y0 <= self.y1
    }

    /// Centre (x, y).
    pub fn center(&self) -> (f32, f32) {
        ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)
    }

    /// The overlap of two boxes (empty, possibly inverted-clamped, when they are disjoint).
    pub fn intersection(&self, o: &PixelBox) -> PixelBox {
        PixelBox::new(
            self.x0.max(o.x0),
            self.y0.max(o.y0),
            self.x1.min(o.x1),
            self.y1.min(o.y1),
        )
    }

    /// The smallest box containing both (an empty box adds nothing).
    pub fn hull(&self, o: &PixelBox) -> PixelBox {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        PixelBox::new(
            self.x0.min(o.x0),
            self.y0.min(o.y0),
            self.x1.max(o.x1),
            self.y1.max(o.y1),
        )
    }

    /// True when `o` lies inside this box (within `eps`).
    pub fn contains(&self, o: &PixelBox, eps: f32) -> bool {
        o.x0 >= self.x0 - eps
            && o.y0 >= self.y0 - eps
            && o.x1 <= self.x1 + eps
            && o.y1 <= self.y1 + eps
    }

    /// Intersection over union; 0 when both are empty (the paper's ABox-IoU and the reward's
    /// box term).
    pub fn iou(&self, o: &PixelBox) -> f32 {
        let inter = self.intersection(o).area();
        let union = self.area() + o.area() - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// The box moved by (dx, dy): image → canvas coordinates with `dx = dy = border`.
    pub fn shifted(&self, dx: f32, dy: f32) -> PixelBox {
        PixelBox::new(self.x0 + dx, self.y0 + dy, self.x1 + dx, self.y1 + dy)
    }

    /// The box scaled by (sx, sy) about the origin: from one image size to another.
    pub fn scaled(&self, sx: f32, sy: f32) -> PixelBox {
        PixelBox::new(self.x0 * sx, self.y0 * sy, self.x1 * sx, self.y1 * sy)
    }

    /// The box clipped to `[0, w] × [0, h]`.
    pub fn clipped(&self, w: f32, h: f32) -> PixelBox {
        PixelBox::new(
            self.x0.clamp(0.0, w),
            self.y0.clamp(0.0, h),
            self.x1.clamp(0.0, w),
            self.y1.clamp(0.0, h),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_cases() {
        let a = PixelBox::new(0.0, 0.0, 2.0, 2.0);
        assert_eq!(a.iou(&a), 1.0);
        assert!((a.iou(&PixelBox::new(1.0, 0.0, 3.0, 2.0)) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(
            PixelBox::new(0.0, 0.0, 1.0, 1.0).iou(&PixelBox::new(2.0, 2.0, 3.0, 3.0)),
            0.0
        );
        // Amodal boxes may leave the image: negative coordinates are fine.
        let out = PixelBox::new(-2.0, 0.0, 2.0, 1.0);
        assert!((out.iou(&PixelBox::new(0.0, 0.0, 2.0, 1.0)) - 0.5).abs() < 1e-6);
        assert_eq!(PixelBox::EMPTY.iou(&PixelBox::EMPTY), 0.0);
        assert_eq!(PixelBox::EMPTY.iou(&a), 0.0);
    }

    #[test]
    fn conversions_hull_and_shift() {
        let b: PixelBox = [1, 2, 5, 7].into();
        assert_eq!(b.to_array(), [1.0, 2.0, 5.0, 7.0]);
        assert_eq!(b.area(), 20.0);
        assert_eq!(b.shifted(20.0, 20.0).to_array(), [21.0, 22.0, 25.0, 27.0]);
        assert_eq!(b.scaled(0.5, 2.0).to_array(), [0.5, 4.0, 2.5, 14.0]);
        assert_eq!(b.hull(&PixelBox::EMPTY), b);
        let h = b.hull(&PixelBox::new(-3.0, 4.0, 2.0, 9.0));
        assert_eq!(h.to_array(), [-3.0, 2.0, 5.0, 9.0]);
        assert!(h.contains(&b, 0.0) && !b.contains(&h, 0.0));
        assert_eq!(h.clipped(4.0, 8.0).to_array(), [0.0, 2.0, 4.0, 8.0]);
        let json = serde_json::to_string(&b).unwrap();
        assert_eq!(json, "[1.0,2.0,5.0,7.0]");
        assert_eq!(serde_json::from_str::<PixelBox>(&json).unwrap(), b);
        assert!(!PixelBox::new(2.0, 0.0, 1.0, 1.0).is_ordered());
    }
}
