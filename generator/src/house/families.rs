//! Parametric shape families: every target category has several, each with randomised
//! dimensions and materials, built from boxes in the object's local frame (origin at the
//! footprint centre on the floor, front towards +z, back towards −z).
use super::Part;
use super::materials::{self as mats, LEAVES, LINENS, WOODS};
use crate::scene::{Material, Surface};
use evr_core::categories::{Category, Clutter, Kind};
use evr_core::rng::Rng;

/// A built shape: family name, size (w, h, d), materials and parts.
pub struct Shape {
    pub family: String,
    pub size: [f32; 3],
    pub materials: Vec<Material>,
    pub parts: Vec<Part>,
}

impl Shape {
    fn new(family: &str, w: f32, h: f32, d: f32) -> Shape {
        Shape {
            family: family.to_string(),
            size: [w, h, d],
            materials: Vec::new(),
            parts: Vec::new(),
        }
    }
    fn mat(&mut self, m: Material) -> u8 {
        self.materials.push(m);
        (self.materials.len() - 1) as u8
    }
    /// Adds the box spanning (x0, y0, z0) .. (x1, y1, z1).
    #[allow(clippy::too_many_arguments)]
    fn bx(&mut self, x0: f32, y0: f32, z0: f32, x1: f32, y1: f32, z1: f32, m: u8) {
        self.parts.push(Part {
            center: [(x0 + x1) / 2.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0],
            half: [
                (x1 - x0).abs() / 2.0,
                (y1 - y0).abs() / 2.0,
                (z1 - z0).abs() / 2.0,
            ],
            material: m,
        });
    }
    /// Four square legs of side `t` at the corners of the w×d footprint inset by `inset`.
    fn legs(&mut self, w: f32, d: f32, h: f32, t: f32, inset: f32, m: u8) {
        let (x, z) = (w / 2.0 - inset, d / 2.0 - inset);
        for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
            self.bx(
                sx * x - t / 2.0,
                0.0,
                sz * z - t / 2.0,
                sx * x + t / 2.0,
                h,
                sz * z + t / 2.0,
                m,
            );
        }
    }
}

/// Which variant of a table a room wants.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum TableUse {
    Dining,
    Coffee,
}

/// Builds a random shape of `kind`.
pub fn build(kind: Kind, rng: &mut Rng, table_use: TableUse) -> Shape {
    match kind {
        Kind::Target(c) => match c {
            Category::Bed => bed(rng),
            Category::Chair => chair(rng),
            Category::Desk => desk(rng),
            Category::Dresser => dresser(rng),
            Category::Fridge => fridge(rng),
            Category::Sofa => sofa(rng, false),
            Category::Table => table(rng, table_use),
            Category::Washer => washer(rng),
        },
        Kind::Clutter(c) => clutter(c, rng),
    }
}

fn bed(rng: &mut Rng) -> Shape {
    let double = rng.chance(0.6);
    let w = if double {
        rng.range(1.4, 1.9)
    } else {
        rng.range(0.9, 1.1)
    };
    let l = rng.range(1.95, 2.15);
    let head_t = rng.range(0.05, 0.1);
    let head_h = rng.range(0.85, 1.2);
    let fam = ["bed/platform", "bed/posts", "bed/made"][rng.below(3)];
    let mut s = Shape::new(fam, w, head_h, l);
    let frame = s.mat(mats::furniture(rng));
    let sheet = s.mat(mats::pick(rng, Surface::Fabric, LINENS));
    let (z0, z1) = (-l / 2.0, l / 2.0);
    let frame_h = rng.range(0.22, 0.35);
    let mat_t = rng.range(0.18, 0.26);
    s.bx(-w / 2.0, 0.0, z0, w / 2.0, head_h, z0 + head_t, frame);
    match fam {
        "bed/platform" => {
            s.bx(-w / 2.0, 0.0, z0 + head_t, w / 2.0, frame_h, z1, frame);
            s.bx(
                -w / 2.0 + 0.03,
                frame_h,
                z0 + head_t,
                w / 2.0 - 0.03,
                frame_h + mat_t,
                z1 - 0.03,
                sheet,
            );
        }
        "bed/posts" => {
            let t = rng.range(0.06, 0.09);
            s.legs(w, l - head_t, frame_h, t, t / 2.0, frame);
            // Shift legs behind the headboard line is unnecessary: they sit inside the footprint.
            s.bx(
                -w / 2.0,
                frame_h - 0.12,
                z0 + head_t,
                w / 2.0,
                frame_h,
                z1,
                frame,
            );
            s.bx(
                -w / 2.0 + 0.03,
                frame_h,
                z0 + head_t,
                w / 2.0 - 0.03,
                frame_h + mat_t,
                z1 - 0.08,
                sheet,
            );
            let foot_h = rng.range(0.5, 0.75);
            s.bx(-w / 2.0, 0.0, z1 - 0.06, w / 2.0, foot_h, z1, frame);
        }
        _ => {
            s.bx(-w / 2.0, 0.0, z0 + head_t, w / 2.0, frame_h, z1, frame);
            s.bx(
                -w / 2.0 + 0.03,
                frame_h,
                z0 + head_t,
                w / 2.0 - 0.03,
                frame_h + mat_t,
                z1 - 0.03,
                sheet,
            );
            let blanket = s.mat(mats::pick(rng, Surface::Fabric, mats::FABRICS));
            let top = frame_h + mat_t;
            s.bx(
                -w / 2.0,
                frame_h * 0.6,
                z0 + l * 0.35,
                w / 2.0,
                top + 0.04,
                z1,
                blanket,
            );
            let pillow = s.mat(mats::pick(rng, Surface::Fabric, LINENS));
            let n = if w > 1.3 { 2 } else { 1 };
            let pw = (w - 0.2) / n as f32;
            for i in 0..n {
                let x = -w / 2.0 + 0.1 + i as f32 * pw;
                s.bx(
                    x + 0.02,
                    top,
                    z0 + head_t + 0.05,
                    x + pw - 0.02,
                    top + 0.12,
                    z0 + head_t + 0.45,
                    pillow,
                );
            }
        }
    }
    s
}

fn chair(rng: &mut Rng) -> Shape {
    let fam = ["chair/legs", "chair/arms", "chair/slab"][rng.below(3)];
    let w = if fam == "chair/arms" {
        rng.range(0.55, 0.65)
    } else {
        rng.range(0.42, 0.52)
    };
    let d = rng.range(0.46, 0.56);
    let seat_h = rng.range(0.42, 0.48);
    let h = rng.range(0.8, 1.0);
    let mut s = Shape::new(fam, w, h, d);
    let wood = s.mat(mats::furniture(rng));
    let seat = s.mat(if rng.chance(0.5) {
        mats::upholstery(rng)
    } else {
        mats::furniture(rng)
    });
    let t = rng.range(0.03, 0.05);
    let (z0, z1) = (-d / 2.0, d / 2.0);
    match fam {
        "chair/slab" => {
            s.bx(-w / 2.0, 0.0, z0, -w / 2.0 + t, seat_h, z1, wood);
            s.bx(w / 2.0 - t, 0.0, z0, w / 2.0, seat_h, z1, wood);
        }
        _ => s.legs(w, d, seat_h, t, t / 2.0, wood),
    }
    s.bx(-w / 2.0, seat_h, z0, w / 2.0, seat_h + 0.05, z1, seat);
    // Back: posts with a panel or slats.
    s.bx(-w / 2.0, seat_h, z0, -w / 2.0 + t, h, z0 + t, wood);
    s.bx(w / 2.0 - t, seat_h, z0, w / 2.0, h, z0 + t, wood);
    if fam == "chair/slab" {
        let n = 2 + rng.below(2);
        for i in 0..n {
            let y = seat_h + 0.12 + i as f32 * (h - seat_h - 0.15) / n as f32;
            s.bx(
                -w / 2.0 + t,
                y,
                z0,
                w / 2.0 - t,
                y + 0.06,
                z0 + t * 0.8,
                wood,
            );
        }
    } else {
        s.bx(
            -w / 2.0 + t,
            seat_h + 0.15,
            z0,
            w / 2.0 - t,
            h - 0.02,
            z0 + t * 0.8,
            seat,
        );
    }
    if fam == "chair/arms" {
        let arm_h = seat_h + rng.range(0.18, 0.25);
        for sx in [-1.0, 1.0] {
            let x = sx * (w / 2.0 - t / 2.0);
            s.bx(
                x - t / 2.0,
                arm_h - 0.04,
                z0,
                x + t / 2.0,
                arm_h,
                z1 - 0.04,
                wood,
            );
            s.bx(
                x - t / 2.0,
                seat_h,
                z1 - 0.08,
                x + t / 2.0,
                arm_h,
                z1 - 0.04,
                wood,
            );
        }
    }
    s
}

fn desk(rng: &mut Rng) -> Shape {
    let fam = ["desk/legs", "desk/panels", "desk/pedestal"][rng.below(3)];
    let w = rng.range(1.0, 1.6);
    let d = rng.range(0.55, 0.75);
    let h = rng.range(0.72, 0.77);
    let top_t = rng.range(0.03, 0.05);
    let mut s = Shape::new(fam, w, h, d);
    let top = s.mat(mats::furniture(rng));
    let body = s.mat(if rng.chance(0.5) {
        mats::furniture(rng)
    } else {
        mats::trim(rng)
    });
    s.bx(-w / 2.0, h - top_t, -d / 2.0, w / 2.0, h, d / 2.0, top);
    match fam {
        "desk/legs" => s.legs(w, d, h - top_t, rng.range(0.04, 0.06), 0.05, body),
        "desk/panels" => {
            let t = rng.range(0.025, 0.04);
            s.bx(
                -w / 2.0,
                0.0,
                -d / 2.0,
                -w / 2.0 + t,
                h - top_t,
                d / 2.0,
                body,
            );
            s.bx(
                w / 2.0 - t,
                0.0,
                -d / 2.0,
                w / 2.0,
                h - top_t,
                d / 2.0,
                body,
            );
            s.bx(
                -w / 2.0 + t,
                h * 0.35,
                -d / 2.0,
                w / 2.0 - t,
                h - top_t,
                -d / 2.0 + t,
                body,
            );
        }
        _ => {
            let pw = rng.range(0.38, 0.45);
            let side = if rng.chance(0.5) { 1.0 } else { -1.0 };
            let (px0, px1) = if side > 0.0 {
                (w / 2.0 - pw, w / 2.0)
            } else {
                (-w / 2.0, -w / 2.0 + pw)
            };
            s.bx(px0, 0.0, -d / 2.0, px1, h - top_t, d / 2.0 - 0.02, body);
            let front = s.mat(mats::furniture(rng));
            for i in 0..3 {
                let y0 = 0.05 + i as f32 * (h - top_t - 0.07) / 3.0;
                s.bx(
                    px0 + 0.02,
                    y0,
                    d / 2.0 - 0.02,
                    px1 - 0.02,
                    y0 + (h - top_t - 0.07) / 3.0 - 0.02,
                    d / 2.0,
                    front,
                );
            }
            let lx = -side * (w / 2.0 - 0.05);
            for sz in [-1.0, 1.0] {
                let z = sz * (d / 2.0 - 0.05);
                s.bx(
                    lx - 0.025,
                    0.0,
                    z - 0.025,
                    lx + 0.025,
                    h - top_t,
                    z + 0.025,
                    body,
                );
            }
        }
    }
    s
}

#[allow(clippy::too_many_arguments)]
fn drawer_grid(
    s: &mut Shape,
    x0: f32,
    x1: f32,
    y0: f32,
    y1: f32,
    z: f32,
    cols: usize,
    rows: usize,
    front: u8,
    knob: u8,
) {
    let cw = (x1 - x0) / cols as f32;
    let rh = (y1 - y0) / rows as f32;
    for c in 0..cols {
        for r in 0..rows {
            let (ax, ay) = (x0 + c as f32 * cw, y0 + r as f32 * rh);
            s.bx(
                ax + 0.01,
                ay + 0.01,
                z - 0.02,
                ax + cw - 0.01,
                ay + rh - 0.01,
                z,
                front,
            );
            let (kx, ky) = (ax + cw / 2.0, ay + rh / 2.0);
            s.bx(
                kx - 0.04,
                ky - 0.01,
                z - 0.001,
                kx + 0.04,
                ky + 0.01,
                z,
                knob,
            );
        }
    }
}

fn dresser(rng: &mut Rng) -> Shape {
    let fam = [
        "dresser/drawers",
        "dresser/two-column",
        "dresser/tall-chest",
    ][rng.below(3)];
    let (w, h) = match fam {
        "dresser/tall-chest" => (rng.range(0.6, 0.9), rng.range(1.1, 1.4)),
        "dresser/two-column" => (rng.range(1.2, 1.7), rng.range(0.75, 0.95)),
        _ => (rng.range(0.8, 1.2), rng.range(0.8, 1.1)),
    };
    let d = rng.range(0.42, 0.55);
    let mut s = Shape::new(fam, w, h, d);
    let body = s.mat(mats::furniture(rng));
    let front = s.mat(mats::furniture(rng));
    let knob = s.mat(mats::trim(rng));
    let foot = if fam == "dresser/tall-chest" {
        0.1
    } else {
        0.04
    };
    if foot > 0.05 {
        s.legs(w - 0.04, d - 0.04, foot, 0.05, 0.03, body);
    } else {
        s.bx(
            -w / 2.0 + 0.02,
            0.0,
            -d / 2.0 + 0.02,
            w / 2.0 - 0.02,
            foot,
            d / 2.0 - 0.04,
            body,
        );
    }
    s.bx(
        -w / 2.0 + 0.01,
        foot,
        -d / 2.0,
        w / 2.0 - 0.01,
        h - 0.03,
        d / 2.0 - 0.02,
        body,
    );
    s.bx(-w / 2.0, h - 0.03, -d / 2.0, w / 2.0, h, d / 2.0, body);
    let (cols, rows) = match fam {
        "dresser/two-column" => (2, 3),
        "dresser/tall-chest" => (1, 5),
        _ => (1, 3 + rng.below(2)),
    };
    drawer_grid(
        &mut s,
        -w / 2.0 + 0.03,
        w / 2.0 - 0.03,
        foot + 0.02,
        h - 0.05,
        d / 2.0,
        cols,
        rows,
        front,
        knob,
    );
    s
}

fn fridge(rng: &mut Rng) -> Shape {
    let fam = ["fridge/single", "fridge/top-freezer", "fridge/side-by-side"][rng.below(3)];
    let w = if fam == "fridge/side-by-side" {
        rng.range(0.85, 0.95)
    } else {
        rng.range(0.6, 0.8)
    };
    let d = rng.range(0.62, 0.75);
    let h = rng.range(1.6, 1.9);
    let mut s = Shape::new(fam, w, h, d);
    let body = s.mat(mats::appliance(rng));
    let handle = s.mat(mats::trim(rng));
    let z = d / 2.0;
    s.bx(-w / 2.0, 0.0, -d / 2.0, w / 2.0, h, z - 0.05, body);
    let door = |s: &mut Shape, x0: f32, x1: f32, y0: f32, y1: f32, hx: f32| {
        s.bx(
            x0 + 0.005,
            y0 + 0.005,
            z - 0.05,
            x1 - 0.005,
            y1 - 0.005,
            z - 0.01,
            body,
        );
        s.bx(
            hx - 0.015,
            y0 + 0.1,
            z - 0.01,
            hx + 0.015,
            (y1 - 0.1).min(y0 + 0.6).max(y0 + 0.15),
            z,
            handle,
        );
    };
    match fam {
        "fridge/single" => door(&mut s, -w / 2.0, w / 2.0, 0.05, h, w / 2.0 - 0.06),
        "fridge/top-freezer" => {
            let split = h * rng.range(0.66, 0.74);
            door(&mut s, -w / 2.0, w / 2.0, 0.05, split, w / 2.0 - 0.06);
            door(&mut s, -w / 2.0, w / 2.0, split, h, w / 2.0 - 0.06);
        }
        _ => {
            door(&mut s, -w / 2.0, -0.01, 0.05, h, -0.05);
            door(&mut s, 0.01, w / 2.0, 0.05, h, 0.05);
        }
    }
    s
}

fn sofa(rng: &mut Rng, single: bool) -> Shape {
    let fam = if single {
        ["armchair/classic", "armchair/cushions", "armchair/low"][rng.below(3)]
    } else {
        ["sofa/classic", "sofa/cushions", "sofa/low"][rng.below(3)]
    };
    let w = if single {
        rng.range(0.75, 0.95)
    } else {
        rng.range(1.6, 2.4)
    };
    let d = rng.range(0.8, 0.95);
    let low = fam.ends_with("/low");
    let h = if low {
        rng.range(0.7, 0.8)
    } else {
        rng.range(0.8, 0.95)
    };
    let mut s = Shape::new(fam, w, h, d);
    let cover = s.mat(mats::upholstery(rng));
    let leg_m = s.mat(mats::pick(rng, Surface::Wood, WOODS));
    let leg_h = if low { rng.range(0.12, 0.2) } else { 0.05 };
    let seat_h = rng.range(0.4, 0.46);
    let arm_w = if low {
        rng.range(0.06, 0.1)
    } else {
        rng.range(0.12, 0.22)
    };
    let arm_h = seat_h + rng.range(0.12, 0.22);
    let back_t = rng.range(0.15, 0.25);
    s.legs(w - 0.05, d - 0.05, leg_h, 0.05, 0.03, leg_m);
    let (z0, z1) = (-d / 2.0, d / 2.0);
    s.bx(-w / 2.0, leg_h, z0, w / 2.0, seat_h - 0.1, z1, cover);
    s.bx(-w / 2.0, leg_h, z0, w / 2.0, h, z0 + back_t, cover);
    for sx in [-1.0, 1.0] {
        let x = sx * (w / 2.0 - arm_w / 2.0);
        s.bx(
            x - arm_w / 2.0,
            leg_h,
            z0 + back_t,
            x + arm_w / 2.0,
            arm_h,
            z1,
            cover,
        );
    }
    let inner = (-w / 2.0 + arm_w, w / 2.0 - arm_w);
    if fam.ends_with("/cushions") {
        let cushion = s.mat(mats::upholstery(rng));
        let n = if single { 1 } else { 2 + rng.below(2) };
        let cw = (inner.1 - inner.0) / n as f32;
        for i in 0..n {
            let x = inner.0 + i as f32 * cw;
            s.bx(
                x + 0.01,
                seat_h - 0.1,
                z0 + back_t,
                x + cw - 0.01,
                seat_h,
                z1 - 0.02,
                cushion,
            );
            s.bx(
                x + 0.02,
                seat_h,
                z0 + back_t,
                x + cw - 0.02,
                h - 0.05,
                z0 + back_t + 0.15,
                cushion,
            );
        }
    } else {
        s.bx(
            inner.0,
            seat_h - 0.1,
            z0 + back_t,
            inner.1,
            seat_h,
            z1,
            cover,
        );
    }
    s
}

fn table(rng: &mut Rng, usage: TableUse) -> Shape {
    let fam = match usage {
        TableUse::Coffee => "table/coffee",
        TableUse::Dining => ["table/four-legs", "table/pedestal", "table/trestle"][rng.below(3)],
    };
    let (w, d, h) = match fam {
        "table/coffee" => (
            rng.range(0.9, 1.3),
            rng.range(0.5, 0.7),
            rng.range(0.38, 0.48),
        ),
        "table/pedestal" => {
            let a = rng.range(0.8, 1.1);
            (a, a, rng.range(0.72, 0.76))
        }
        _ => (
            rng.range(1.2, 1.8),
            rng.range(0.75, 1.0),
            rng.range(0.72, 0.77),
        ),
    };
    let mut s = Shape::new(fam, w, h, d);
    let top = s.mat(mats::furniture(rng));
    let leg = s.mat(if rng.chance(0.6) {
        mats::furniture(rng)
    } else {
        mats::trim(rng)
    });
    let top_t = rng.range(0.03, 0.06);
    s.bx(-w / 2.0, h - top_t, -d / 2.0, w / 2.0, h, d / 2.0, top);
    match fam {
        "table/coffee" => {
            s.legs(w, d, h - top_t, 0.05, 0.04, leg);
            s.bx(
                -w / 2.0 + 0.06,
                0.1,
                -d / 2.0 + 0.06,
                w / 2.0 - 0.06,
                0.13,
                d / 2.0 - 0.06,
                top,
            );
        }
        "table/pedestal" => {
            s.bx(-0.05, 0.04, -0.05, 0.05, h - top_t, 0.05, leg);
            s.bx(-w * 0.3, 0.0, -d * 0.3, w * 0.3, 0.04, d * 0.3, leg);
        }
        "table/trestle" => {
            for sx in [-1.0, 1.0] {
                let x = sx * (w / 2.0 - 0.15);
                s.bx(
                    x - 0.03,
                    0.0,
                    -d / 2.0 + 0.08,
                    x + 0.03,
                    h - top_t,
                    d / 2.0 - 0.08,
                    leg,
                );
            }
            s.bx(
                -w / 2.0 + 0.15,
                0.25,
                -0.03,
                w / 2.0 - 0.15,
                0.33,
                0.03,
                leg,
            );
        }
        _ => {
            s.legs(w, d, h - top_t, rng.range(0.05, 0.08), 0.06, leg);
            s.bx(
                -w / 2.0 + 0.06,
                h - top_t - 0.08,
                -d / 2.0 + 0.06,
                w / 2.0 - 0.06,
                h - top_t,
                d / 2.0 - 0.06,
                leg,
            );
        }
    }
    s
}

fn washer(rng: &mut Rng) -> Shape {
    let fam = ["washer/front-load", "washer/top-load", "washer/stacked"][rng.below(3)];
    let w = rng.range(0.58, 0.68);
    let d = rng.range(0.55, 0.68);
    let unit_h = rng.range(0.82, 0.9);
    let h = if fam == "washer/stacked" {
        unit_h * 2.0 + 0.02
    } else if fam == "washer/top-load" {
        unit_h + 0.18
    } else {
        unit_h
    };
    let mut s = Shape::new(fam, w, h, d);
    let body = s.mat(mats::appliance(rng));
    let glass = s.mat(mats::pick(
        rng,
        Surface::Plastic,
        &[[0.12, 0.14, 0.18], [0.25, 0.28, 0.32]],
    ));
    let trim = s.mat(mats::trim(rng));
    let z = d / 2.0;
    let unit = |s: &mut Shape, y0: f32| {
        s.bx(-w / 2.0, y0, -d / 2.0, w / 2.0, y0 + unit_h, z - 0.02, body);
        s.bx(
            -w / 2.0 + 0.02,
            y0 + unit_h - 0.12,
            z - 0.02,
            w / 2.0 - 0.02,
            y0 + unit_h - 0.02,
            z,
            trim,
        );
        let r = w * 0.3;
        let cy = y0 + unit_h * 0.45;
        s.bx(-r, cy - r, z - 0.02, r, cy + r, z, glass);
        s.bx(
            -r * 0.6,
            cy - r * 1.15,
            z - 0.02,
            r * 0.6,
            cy + r * 1.15,
            z - 0.005,
            glass,
        );
    };
    match fam {
        "washer/top-load" => {
            s.bx(-w / 2.0, 0.0, -d / 2.0, w / 2.0, unit_h, z, body);
            s.bx(
                -w / 2.0 + 0.04,
                unit_h,
                -d / 2.0 + 0.15,
                w / 2.0 - 0.04,
                unit_h + 0.02,
                z - 0.04,
                glass,
            );
            s.bx(
                -w / 2.0,
                unit_h,
                -d / 2.0,
                w / 2.0,
                h,
                -d / 2.0 + 0.12,
                trim,
            );
        }
        "washer/stacked" => {
            unit(&mut s, 0.0);
            unit(&mut s, unit_h + 0.02);
            s.bx(
                -w / 2.0,
                unit_h,
                -d / 2.0,
                w / 2.0,
                unit_h + 0.02,
                z - 0.02,
                trim,
            );
        }
        _ => unit(&mut s, 0.0),
    }
    s
}

fn clutter(c: Clutter, rng: &mut Rng) -> Shape {
    match c {
        Clutter::Armchair => sofa(rng, true),
        Clutter::Cabinet | Clutter::Wardrobe | Clutter::Nightstand => {
            let (w, h, d) = match c {
                Clutter::Wardrobe => (
                    rng.range(1.0, 1.8),
                    rng.range(1.9, 2.2),
                    rng.range(0.55, 0.65),
                ),
                Clutter::Nightstand => (
                    rng.range(0.4, 0.55),
                    rng.range(0.5, 0.62),
                    rng.range(0.35, 0.45),
                ),
                _ => (
                    rng.range(0.6, 1.2),
                    rng.range(0.8, 1.0),
                    rng.range(0.4, 0.5),
                ),
            };
            let mut s = Shape::new(&format!("{}/doors", c.name()), w, h, d);
            let body = s.mat(mats::furniture(rng));
            let front = s.mat(mats::furniture(rng));
            let knob = s.mat(mats::trim(rng));
            s.bx(-w / 2.0, 0.0, -d / 2.0, w / 2.0, h, d / 2.0 - 0.02, body);
            let cols = if c == Clutter::Nightstand {
                1
            } else if w > 1.3 {
                3
            } else {
                2
            };
            let rows = if c == Clutter::Nightstand { 2 } else { 1 };
            drawer_grid(
                &mut s,
                -w / 2.0 + 0.02,
                w / 2.0 - 0.02,
                0.05,
                h - 0.03,
                d / 2.0,
                cols,
                rows,
                front,
                knob,
            );
            s
        }
        Clutter::Shelf => {
            let (w, h, d) = (
                rng.range(0.6, 1.2),
                rng.range(1.2, 2.0),
                rng.range(0.3, 0.4),
            );
            let mut s = Shape::new("shelf/books", w, h, d);
            let wood = s.mat(mats::furniture(rng));
            let t = 0.025;
            s.bx(-w / 2.0, 0.0, -d / 2.0, -w / 2.0 + t, h, d / 2.0, wood);
            s.bx(w / 2.0 - t, 0.0, -d / 2.0, w / 2.0, h, d / 2.0, wood);
            s.bx(
                -w / 2.0 + t,
                0.0,
                -d / 2.0,
                w / 2.0 - t,
                h,
                -d / 2.0 + 0.01,
                wood,
            );
            let n = (h / 0.35) as usize;
            let books: Vec<u8> = (0..3)
                .map(|_| s.mat(mats::pick(rng, Surface::Plastic, mats::FABRICS)))
                .collect();
            for i in 0..=n {
                let y = i as f32 * (h - t) / n as f32;
                s.bx(-w / 2.0 + t, y, -d / 2.0, w / 2.0 - t, y + t, d / 2.0, wood);
                if i < n {
                    let mut x = -w / 2.0 + t + 0.01;
                    while x < w / 2.0 - t - 0.08 {
                        let bw = rng.range(0.03, 0.07);
                        let bh = rng.range(0.15, 0.28);
                        if rng.chance(0.8) {
                            s.bx(
                                x,
                                y + t,
                                -d / 2.0 + 0.02,
                                x + bw,
                                y + t + bh,
                                d / 2.0 - 0.03,
                                books[rng.below(3)],
                            );
                        }
                        x += bw + 0.005;
                    }
                }
            }
            s
        }
        Clutter::Plant => {
            let pot = rng.range(0.28, 0.42);
            let h = rng.range(0.6, 1.5);
            let mut s = Shape::new("plant/potted", pot, h, pot);
            let clay = s.mat(mats::pick(
                rng,
                Surface::Plastic,
                &[[0.7, 0.4, 0.25], [0.9, 0.9, 0.88], [0.2, 0.2, 0.22]],
            ));
            let leaf = s.mat(mats::pick(rng, Surface::Fabric, LEAVES));
            let ph = pot * rng.range(0.8, 1.1);
            s.bx(-pot / 2.0, 0.0, -pot / 2.0, pot / 2.0, ph, pot / 2.0, clay);
            let mut y = ph;
            let mut a = pot;
            while y < h - 0.05 {
                let lh = ((h - ph) / 3.0).max(0.05).min(h - y);
                s.bx(-a / 2.0, y, -a / 2.0, a / 2.0, y + lh, a / 2.0, leaf);
                y += lh;
                a *= 0.75;
            }
            s
        }
        Clutter::Lamp => {
            let f = rng.range(0.35, 0.45);
            let h = rng.range(1.4, 1.7);
            let mut s = Shape::new("lamp/floor", f, h, f);
            let metal = s.mat(mats::trim(rng));
            let shade = s.mat(mats::pick(rng, Surface::Fabric, LINENS));
            s.bx(-f * 0.35, 0.0, -f * 0.35, f * 0.35, 0.03, f * 0.35, metal);
            s.bx(-0.015, 0.03, -0.015, 0.015, h - 0.3, 0.015, metal);
            s.bx(-f / 2.0, h - 0.32, -f / 2.0, f / 2.0, h, f / 2.0, shade);
            s
        }
        Clutter::TvStand => {
            let (w, d) = (rng.range(1.2, 1.8), rng.range(0.38, 0.48));
            let sh = rng.range(0.4, 0.55);
            let tv_h = rng.range(0.5, 0.75);
            let mut s = Shape::new("tv_stand/tv", w, sh + tv_h + 0.08, d);
            let body = s.mat(mats::furniture(rng));
            let screen = s.mat(mats::pick(rng, Surface::Plastic, &[[0.05, 0.05, 0.06]]));
            s.bx(-w / 2.0, 0.0, -d / 2.0, w / 2.0, sh, d / 2.0, body);
            let tw = w * rng.range(0.6, 0.85);
            s.bx(-0.1, sh, -0.08, 0.1, sh + 0.08, 0.08, screen);
            s.bx(
                -tw / 2.0,
                sh + 0.08,
                -0.03,
                tw / 2.0,
                sh + 0.08 + tv_h,
                0.03,
                screen,
            );
            s
        }
        Clutter::Box => {
            let a = rng.range(0.4, 0.7);
            let n = 1 + rng.below(3);
            let mut s = Shape::new("box/stack", a, 0.0, a);
            let card = s.mat(mats::pick(
                rng,
                Surface::Fabric,
                &[[0.65, 0.5, 0.32], [0.55, 0.42, 0.28]],
            ));
            let mut y = 0.0;
            let mut b = a;
            for _ in 0..n {
                let bh = rng.range(0.25, 0.45);
                s.bx(-b / 2.0, y, -b / 2.0, b / 2.0, y + bh, b / 2.0, card);
                y += bh;
                b *= rng.range(0.7, 0.95);
            }
            s.size[1] = y;
            s
        }
        Clutter::Counter => {
            let (w, d, h) = (
                rng.range(1.2, 2.4),
                rng.range(0.58, 0.65),
                rng.range(0.88, 0.94),
            );
            let mut s = Shape::new("counter/base-cabinets", w, h, d);
            let body = s.mat(mats::furniture(rng));
            let top = s.mat(mats::pick(
                rng,
                Surface::Tile,
                &[[0.2, 0.2, 0.22], [0.85, 0.85, 0.82], [0.5, 0.45, 0.4]],
            ));
            let knob = s.mat(mats::trim(rng));
            s.bx(-w / 2.0, 0.0, -d / 2.0, w / 2.0, 0.1, d / 2.0 - 0.06, body);
            s.bx(
                -w / 2.0,
                0.1,
                -d / 2.0,
                w / 2.0,
                h - 0.04,
                d / 2.0 - 0.03,
                body,
            );
            s.bx(-w / 2.0, h - 0.04, -d / 2.0, w / 2.0, h, d / 2.0, top);
            let cols = (w / 0.5) as usize;
            drawer_grid(
                &mut s,
                -w / 2.0 + 0.01,
                w / 2.0 - 0.01,
                0.11,
                h - 0.05,
                d / 2.0 - 0.01,
                cols.max(1),
                1,
                body,
                knob,
            );
            s
        }
        Clutter::Toilet => {
            let (w, d, h) = (
                rng.range(0.38, 0.45),
                rng.range(0.6, 0.7),
                rng.range(0.7, 0.8),
            );
            let mut s = Shape::new("toilet/two-piece", w, h, d);
            let white = s.mat(mats::pick(rng, Surface::Plastic, &[[0.95, 0.95, 0.95]]));
            let z0 = -d / 2.0;
            s.bx(-w / 2.0, 0.0, z0, w / 2.0, h, z0 + 0.18, white);
            s.bx(
                -w * 0.3,
                0.0,
                z0 + 0.18,
                w * 0.3,
                0.3,
                d / 2.0 - 0.05,
                white,
            );
            s.bx(-w / 2.0, 0.3, z0 + 0.18, w / 2.0, 0.42, d / 2.0, white);
            s
        }
    }
}
