//! The image ↔ amodal-canvas geometry (spec §3): the canvas is the image with `border` extra
//! pixels on every side, so canvas pixel (u, v) is image pixel (u − border, v − border). Every
//! conversion between the two goes through [`Canvas`], never through a hand-added offset.
use crate::bbox::PixelBox;
use crate::camera::CameraConfig;
use crate::mask::Mask;

/// Image size and canvas border of one camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Canvas {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Border on every side.
    pub border: u32,
}

impl Canvas {
    /// The canvas of a camera.
    pub fn of(cam: &CameraConfig) -> Canvas {
        Canvas {
            width: cam.width,
            height: cam.height,
            border: cam.border,
        }
    }

    /// Canvas width (image + 2·border).
    pub fn canvas_width(&self) -> u32 {
        self.width + 2 * self.border
    }

    /// Canvas height (image + 2·border).
    pub fn canvas_height(&self) -> u32 {
        self.height + 2 * self.border
    }

    /// A box in image coordinates moved onto canvas pixel coordinates.
    pub fn to_canvas(&self, b: &PixelBox) -> PixelBox {
        let o = self.border as f32;
        b.shifted(o, o)
    }

    /// A box in canvas pixel coordinates moved back to image coordinates.
    pub fn to_image(&self, b: &PixelBox) -> PixelBox {
        let o = self.border as f32;
        b.shifted(-o, -o)
    }

    /// The offset to pass to [`Mask::bbox`] for a canvas mask so the box is in image
    /// coordinates.
    pub fn canvas_offset(&self) -> (i32, i32) {
        (-(self.border as i32), -(self.border as i32))
    }

    /// The image-sized window of a canvas mask.
    pub fn image_part(&self, canvas_mask: &Mask) -> Mask {
        let b = self.border as i64;
        canvas_mask.crop(b, b, self.width, self.height)
    }

    /// An image mask placed on an empty canvas.
    pub fn place_on_canvas(&self, image_mask: &Mask) -> Mask {
        let mut m = Mask::new(self.canvas_width(), self.canvas_height());
        let b = self.border as i64;
        m.union_at(image_mask, b, b);
        m
    }

    /// A filled box drawn on an empty canvas (box in image coordinates, pixels whose centre lies
    /// inside): the "b_0 filled" copy baseline of the amodal mask.
    pub fn filled_box(&self, b: &PixelBox) -> Mask {
        let (cw, ch) = (self.canvas_width(), self.canvas_height());
        let mut m = Mask::new(cw, ch);
        let c = self.to_canvas(b);
        let x0 = (c.x0 - 0.5).ceil().max(0.0) as u32;
        let y0 = (c.y0 - 0.5).ceil().max(0.0) as u32;
        let x1 = ((c.x1 - 0.5).ceil().max(0.0) as u32).min(cw);
        let y1 = ((c.y1 - 0.5).ceil().max(0.0) as u32).min(ch);
        for y in y0..y1 {
            let row = y as usize * cw as usize;
            m.data[row + x0 as usize..row + x1.max(x0) as usize].fill(1);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_and_masks_move_between_image_and_canvas() {
        let c = Canvas {
            width: 4,
            height: 3,
            border: 2,
        };
        assert_eq!((c.canvas_width(), c.canvas_height()), (8, 7));
        let b = PixelBox::new(-1.0, 0.0, 3.0, 2.0);
        assert_eq!(c.to_canvas(&b).to_array(), [1.0, 2.0, 5.0, 4.0]);
        assert_eq!(c.to_image(&c.to_canvas(&b)), b);
        let filled = c.filled_box(&b);
        assert_eq!(filled.area(), 8);
        assert_eq!(filled.bbox(c.canvas_offset()), Some(b));
        let img = c.image_part(&filled);
        assert_eq!((img.width, img.height, img.area()), (4, 3, 6));
        let back = c.place_on_canvas(&img);
        assert_eq!(
            back.bbox(c.canvas_offset()),
            Some(PixelBox::new(0.0, 0.0, 3.0, 2.0))
        );
        // Boxes beyond the canvas are clipped, never a panic.
        let huge = c.filled_box(&PixelBox::new(-50.0, -50.0, 50.0, 50.0));
        assert_eq!(huge.area(), 56);
        assert_eq!(c.filled_box(&PixelBox::EMPTY).area(), 0);
    }
}
