//! Top-down map PNG: rooms tinted by type, walls, doorways, furniture coloured by category,
//! the agent's free space (light) vs. floor it cannot stand on (shaded), and optional paths.
use crate::geom::Rect;
use crate::house::{HouseSpec, RoomKind};
use crate::nav::NavGrid;
use evr_core::categories::{Category, Kind};
use evr_core::pose::Pose;
use image::{Rgb, RgbImage};

/// Fixed colour per target category (also used by contact sheets and figures).
pub fn category_color(c: Category) -> [u8; 3] {
    match c {
        Category::Bed => [228, 26, 28],
        Category::Chair => [55, 126, 184],
        Category::Desk => [77, 175, 74],
        Category::Dresser => [152, 78, 163],
        Category::Fridge => [255, 127, 0],
        Category::Sofa => [230, 200, 40],
        Category::Table => [166, 86, 40],
        Category::Washer => [247, 129, 191],
    }
}

fn room_tint(k: RoomKind) -> [u8; 3] {
    match k {
        RoomKind::Living => [245, 238, 220],
        RoomKind::Kitchen => [225, 240, 230],
        RoomKind::Dining => [240, 230, 215],
        RoomKind::Bedroom => [228, 232, 248],
        RoomKind::Study => [238, 228, 240],
        RoomKind::Laundry => [222, 238, 242],
        RoomKind::Bathroom => [220, 235, 250],
    }
}

/// A top-down drawing of a house at `px_per_m`.
pub struct TopDown<'a> {
    house: &'a HouseSpec,
    img: RgbImage,
    scale: f32,
    margin: f32,
}

impl<'a> TopDown<'a> {
    /// Draws the house (and, when given, the free space of `grid`).
    pub fn new(house: &'a HouseSpec, grid: Option<&NavGrid>, px_per_m: f32) -> TopDown<'a> {
        let margin = 0.3;
        let w = ((house.bounds.w() + 2.0 * margin) * px_per_m).ceil() as u32;
        let h = ((house.bounds.d() + 2.0 * margin) * px_per_m).ceil() as u32;
        let mut t = TopDown {
            house,
            img: RgbImage::from_pixel(w.max(1), h.max(1), Rgb([60, 60, 60])),
            scale: px_per_m,
            margin,
        };
        for r in &house.rooms {
            t.fill(&r.interior, room_tint(r.kind));
        }
        if let Some(g) = grid {
            // Shade floor the agent's centre cannot reach.
            for r in &house.rooms {
                for (x, z, c) in g.cells_in(&r.interior) {
                    if c != g.main_component() {
                        let (px, pz) = t.to_px(x, z);
                        let half = (g.cell * px_per_m / 2.0).ceil() as i64;
                        for dy in -half..half {
                            for dx in -half..half {
                                t.shade(px as i64 + dx, pz as i64 + dy, 0.88);
                            }
                        }
                    }
                }
            }
        }
        for o in &house.objects {
            let col = match o.kind {
                Kind::Target(c) => category_color(c),
                Kind::Clutter(_) => [150, 150, 150],
            };
            t.fill(&o.footprint, col);
            t.outline(&o.footprint, [40, 40, 40]);
            // A tick on the front side shows the orientation.
            let (cx, cz) = o.footprint.center();
            let (s, c) = o.yaw_rad().sin_cos();
            let (fx, fz) = (cx + s * o.size[2] * 0.45, cz + c * o.size[2] * 0.45);
            t.line(cx, cz, fx, fz, [20, 20, 20]);
        }
        for w in house
            .obstacles()
            .iter()
            .take(house.obstacles().len() - house.objects.len())
        {
            t.fill(w, [25, 25, 25]);
        }
        t
    }

    fn to_px(&self, x: f32, z: f32) -> (f32, f32) {
        (
            (x - self.house.bounds.x0 + self.margin) * self.scale,
            (z - self.house.bounds.z0 + self.margin) * self.scale,
        )
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, Rgb(c));
        }
    }

    fn shade(&mut self, x: i64, y: i64, k: f32) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            let p = self.img.get_pixel_mut(x as u32, y as u32);
            for v in p.0.iter_mut() {
                *v = (*v as f32 * k) as u8;
            }
        }
    }

    fn fill(&mut self, r: &Rect, c: [u8; 3]) {
        let (x0, y0) = self.to_px(r.x0, r.z0);
        let (x1, y1) = self.to_px(r.x1, r.z1);
        for y in y0.round() as i64..(y1.round() as i64).max(y0.round() as i64 + 1) {
            for x in x0.round() as i64..(x1.round() as i64).max(x0.round() as i64 + 1) {
                self.put(x, y, c);
            }
        }
    }

    fn outline(&mut self, r: &Rect, c: [u8; 3]) {
        self.line(r.x0, r.z0, r.x1, r.z0, c);
        self.line(r.x1, r.z0, r.x1, r.z1, c);
        self.line(r.x1, r.z1, r.x0, r.z1, c);
        self.line(r.x0, r.z1, r.x0, r.z0, c);
    }

    /// A line between two floor points.
    pub fn line(&mut self, xa: f32, za: f32, xb: f32, zb: f32, c: [u8; 3]) {
        let (pa, pb) = (self.to_px(xa, za), self.to_px(xb, zb));
        let n = ((pb.0 - pa.0).abs().max((pb.1 - pa.1).abs()).ceil() as usize).max(1);
        for k in 0..=n {
            let t = k as f32 / n as f32;
            self.put(
                (pa.0 + (pb.0 - pa.0) * t) as i64,
                (pa.1 + (pb.1 - pa.1) * t) as i64,
                c,
            );
        }
    }

    /// A filled disc at a floor point, radius in metres.
    pub fn dot(&mut self, x: f32, z: f32, radius_m: f32, c: [u8; 3]) {
        let (px, py) = self.to_px(x, z);
        let r = (radius_m * self.scale).max(1.0);
        let ri = r.ceil() as i64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if ((dx * dx + dy * dy) as f32) <= r * r {
                    self.put(px as i64 + dx, py as i64 + dy, c);
                }
            }
        }
    }

    /// Draws a path: the polyline of poses, a heading arrow at the start and at the end.
    pub fn path(&mut self, poses: &[Pose], c: [u8; 3]) {
        for w in poses.windows(2) {
            self.line(w[0].x, w[0].z, w[1].x, w[1].z, c);
        }
        if let (Some(a), Some(b)) = (poses.first(), poses.last()) {
            for (p, col) in [(a, [0, 160, 0]), (b, [200, 0, 0])] {
                self.dot(p.x, p.z, 0.08, col);
                let (fx, fz) = p.forward();
                self.line(p.x, p.z, p.x + fx * 0.5, p.z + fz * 0.5, col);
            }
        }
    }

    /// The finished image.
    pub fn image(self) -> RgbImage {
        self.img
    }
}
