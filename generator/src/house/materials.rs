//! Material palettes: colours and surface families per use, randomised per house and object.
use super::RoomKind;
use crate::scene::{Material, Surface};
use evr_core::rng::Rng;

fn jitter(rng: &mut Rng, c: [f32; 3], amount: f32) -> [f32; 3] {
    let k = 1.0 + rng.range(-amount, amount);
    [
        (c[0] * k + rng.range(-0.03, 0.03)).clamp(0.02, 0.98),
        (c[1] * k + rng.range(-0.03, 0.03)).clamp(0.02, 0.98),
        (c[2] * k + rng.range(-0.03, 0.03)).clamp(0.02, 0.98),
    ]
}

fn darker(c: [f32; 3], k: f32) -> [f32; 3] {
    [c[0] * k, c[1] * k, c[2] * k]
}

/// A material of `surface` with a base colour drawn from `palette`.
pub fn pick(rng: &mut Rng, surface: Surface, palette: &[[f32; 3]]) -> Material {
    let c = *rng.pick(palette);
    let base = jitter(rng, c, 0.15);
    let (accent_k, scale) = match surface {
        Surface::Wood => (0.7, rng.range(6.0, 14.0)),
        Surface::Fabric => (0.8, rng.range(40.0, 80.0)),
        Surface::Leather => (0.75, rng.range(6.0, 12.0)),
        Surface::Metal => (0.85, rng.range(30.0, 60.0)),
        Surface::Plastic => (0.92, rng.range(2.0, 4.0)),
        Surface::Tile => (0.6, rng.range(2.5, 5.0)),
        Surface::Carpet => (0.8, rng.range(20.0, 40.0)),
        Surface::Paint => (0.95, rng.range(1.0, 3.0)),
    };
    Material {
        surface,
        base,
        accent: darker(base, accent_k),
        scale,
        seed: rng.next_u64() as u32,
    }
}

/// Wood tones.
pub const WOODS: &[[f32; 3]] = &[
    [0.55, 0.36, 0.2],
    [0.7, 0.52, 0.32],
    [0.35, 0.22, 0.12],
    [0.82, 0.68, 0.48],
    [0.25, 0.16, 0.1],
];
/// Upholstery colours.
pub const FABRICS: &[[f32; 3]] = &[
    [0.45, 0.45, 0.5],
    [0.6, 0.2, 0.2],
    [0.2, 0.3, 0.55],
    [0.3, 0.5, 0.35],
    [0.75, 0.7, 0.6],
    [0.5, 0.4, 0.55],
    [0.8, 0.55, 0.3],
];
/// Leather colours.
pub const LEATHERS: &[[f32; 3]] = &[
    [0.35, 0.2, 0.12],
    [0.1, 0.1, 0.1],
    [0.6, 0.45, 0.3],
    [0.7, 0.68, 0.62],
];
/// Appliance / metal finishes.
pub const APPLIANCES: &[[f32; 3]] = &[
    [0.92, 0.92, 0.92],
    [0.7, 0.72, 0.74],
    [0.15, 0.15, 0.16],
    [0.85, 0.83, 0.78],
];
/// Painted furniture.
pub const PAINTS: &[[f32; 3]] = &[
    [0.9, 0.9, 0.88],
    [0.2, 0.25, 0.3],
    [0.6, 0.7, 0.75],
    [0.85, 0.8, 0.7],
    [0.4, 0.45, 0.35],
];
/// Bedding.
pub const LINENS: &[[f32; 3]] = &[
    [0.95, 0.95, 0.93],
    [0.7, 0.8, 0.9],
    [0.9, 0.8, 0.7],
    [0.6, 0.6, 0.65],
    [0.8, 0.6, 0.65],
];
/// Foliage.
pub const LEAVES: &[[f32; 3]] = &[[0.2, 0.45, 0.2], [0.3, 0.55, 0.25], [0.15, 0.35, 0.2]];

/// A furniture material suited to `kind` of part: wood, fabric, leather, metal, plastic or paint.
pub fn furniture(rng: &mut Rng) -> Material {
    match rng.below(3) {
        0 | 1 => pick(rng, Surface::Wood, WOODS),
        _ => pick(rng, Surface::Plastic, PAINTS),
    }
}

/// Upholstery: fabric or leather.
pub fn upholstery(rng: &mut Rng) -> Material {
    if rng.chance(0.7) {
        pick(rng, Surface::Fabric, FABRICS)
    } else {
        pick(rng, Surface::Leather, LEATHERS)
    }
}

/// Appliance enamel or brushed steel.
pub fn appliance(rng: &mut Rng) -> Material {
    if rng.chance(0.6) {
        pick(rng, Surface::Plastic, APPLIANCES)
    } else {
        pick(rng, Surface::Metal, APPLIANCES)
    }
}

/// Dark metal for handles, legs and frames.
pub fn trim(rng: &mut Rng) -> Material {
    pick(
        rng,
        Surface::Metal,
        &[[0.2, 0.2, 0.22], [0.6, 0.6, 0.62], [0.75, 0.65, 0.35]],
    )
}

/// Floor material by room type.
pub fn floor(kind: RoomKind, rng: &mut Rng) -> Material {
    match kind {
        RoomKind::Kitchen | RoomKind::Laundry | RoomKind::Bathroom => pick(
            rng,
            Surface::Tile,
            &[
                [0.8, 0.8, 0.78],
                [0.55, 0.5, 0.45],
                [0.3, 0.32, 0.35],
                [0.85, 0.75, 0.6],
            ],
        ),
        RoomKind::Bedroom if rng.chance(0.5) => pick(
            rng,
            Surface::Carpet,
            &[[0.6, 0.55, 0.5], [0.4, 0.42, 0.5], [0.7, 0.65, 0.6]],
        ),
        _ => pick(rng, Surface::Wood, WOODS),
    }
}

/// Wall paint.
pub fn wall(rng: &mut Rng) -> Material {
    pick(
        rng,
        Surface::Paint,
        &[
            [0.92, 0.9, 0.85],
            [0.85, 0.88, 0.9],
            [0.9, 0.85, 0.78],
            [0.8, 0.85, 0.8],
            [0.95, 0.95, 0.95],
        ],
    )
}

/// Ceiling paint.
pub fn ceiling(rng: &mut Rng) -> Material {
    pick(
        rng,
        Surface::Paint,
        &[[0.95, 0.95, 0.95], [0.92, 0.92, 0.9]],
    )
}
