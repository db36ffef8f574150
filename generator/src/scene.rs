//! Scene geometry for the renderer: one triangle soup per house, objects as contiguous index
//! ranges (so one object can be drawn alone for its amodal mask), a material table for shading.
use evr_core::categories::Kind;
use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// Instance id of "no surface" in id maps.
pub const ID_NONE: u32 = 0;
/// Instance id of floors.
pub const ID_FLOOR: u32 = 0xFFFF_FFF0;
/// Instance id of ceilings.
pub const ID_CEILING: u32 = 0xFFFF_FFF1;
/// Instance id of walls.
pub const ID_WALL: u32 = 0xFFFF_FFF2;

/// Instance id of furniture object `index` of a house (ids start at 1).
pub fn object_id(index: usize) -> u32 {
    index as u32 + 1
}

/// Surface families the renderer shades procedurally, so that a category is never told apart
/// by a flat colour alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u32)]
pub enum Surface {
    /// Flat paint with faint noise (walls, ceilings).
    Paint = 0,
    /// Wood with grain rings along the object's local x axis.
    Wood = 1,
    /// Woven fabric: fine high-frequency noise.
    Fabric = 2,
    /// Leather: soft blotchy noise.
    Leather = 3,
    /// Brushed metal: streaks.
    Metal = 4,
    /// Plastic / enamel: almost flat with a glossy look.
    Plastic = 5,
    /// Tiles: grid of grout lines.
    Tile = 6,
    /// Carpet: coarse noise.
    Carpet = 7,
}

impl Surface {
    /// Every family, in discriminant order.
    pub const ALL: [Surface; 8] = [
        Surface::Paint,
        Surface::Wood,
        Surface::Fabric,
        Surface::Leather,
        Surface::Metal,
        Surface::Plastic,
        Surface::Tile,
        Surface::Carpet,
    ];
}

/// A material: surface family, two colours the pattern blends, pattern scale and a seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Pattern family.
    pub surface: Surface,
    /// Base colour, linear RGB in 0..1.
    pub base: [f32; 3],
    /// Secondary colour of the pattern.
    pub accent: [f32; 3],
    /// Pattern frequency in cycles per metre.
    pub scale: f32,
    /// Per-material noise seed.
    pub seed: u32,
}

/// One vertex as the renderer uploads it (`#[repr(C)]`, 48 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// World position.
    pub pos: [f32; 3],
    /// World normal.
    pub normal: [f32; 3],
    /// Object-local position, the coordinate of the solid (3D) procedural texture.
    pub local: [f32; 3],
    /// Instance id (see [`object_id`], [`ID_WALL`] …).
    pub id: u32,
    /// Index into [`Scene::materials`].
    pub material: u32,
    /// Padding to 48 bytes.
    pub _pad: u32,
}

/// A drawable object: its contiguous index range and world bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Instance id.
    pub id: u32,
    /// What it is, for furniture; None for structure.
    pub kind: Option<Kind>,
    /// First index in [`Scene::indices`].
    pub first_index: u32,
    /// Number of indices.
    pub index_count: u32,
    /// World-space axis-aligned bounds (min, max).
    pub bounds: (Vec3, Vec3),
}

/// A cell of the scene's visibility partition: a floor rectangle closed on every side by
/// opaque walls from the floor to the ceiling, except at its portals. Every triangle of a
/// scene with cells lies inside some cell's rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Floor rectangle `[x0, z0, x1, z1]` (metres).
    pub rect: [f32; 4],
    /// Openings in its walls.
    pub portals: Vec<Portal>,
}

/// An opening in a cell's wall, from the floor up: the segment `a`–`b` on the wall line,
/// leading into cell `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Portal {
    /// The cell on the other side.
    pub to: usize,
    /// One end of the opening on the floor plane `(x, z)`.
    pub a: [f32; 2],
    /// The other end.
    pub b: [f32; 2],
}

/// A house's triangles, ready to upload.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// All vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle list indices (counter-clockwise front faces).
    pub indices: Vec<u32>,
    /// Material table.
    pub materials: Vec<Material>,
    /// Objects in index order.
    pub objects: Vec<SceneObject>,
    /// The rooms and doorways, when the scene is a house: the renderer then leaves out the
    /// triangles that no line of sight through the doorways can reach. Empty: no such culling.
    pub cells: Vec<Cell>,
}

impl Scene {
    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }
    /// The object with instance id `id`.
    pub fn object(&self, id: u32) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.id == id)
    }
    /// Adds a material and returns its index.
    pub fn add_material(&mut self, m: Material) -> u32 {
        if let Some(i) = self.materials.iter().position(|x| *x == m) {
            return i as u32;
        }
        self.materials.push(m);
        (self.materials.len() - 1) as u32
    }
    /// Starts an object; every box added until [`Scene::end_object`] belongs to it.
    pub fn begin_object(&mut self, id: u32, kind: Option<Kind>) {
        self.objects.push(SceneObject {
            id,
            kind,
            first_index: self.indices.len() as u32,
            index_count: 0,
            bounds: (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        });
    }
    /// Closes the current object.
    pub fn end_object(&mut self) {
        let n = self.indices.len() as u32;
        if let Some(o) = self.objects.last_mut() {
            o.index_count = n - o.first_index;
        }
    }
    /// Adds an oriented box to the current object: `center` and `half` in world metres, rotated
    /// by `yaw_rad` about y; `origin` is the object's local origin (for the solid texture).
    /// Faces listed in `skip` (0..6: −x, +x, −y, +y, −z, +z in box frame) are left out.
    #[allow(clippy::too_many_arguments)]
    pub fn add_box(
        &mut self,
        center: Vec3,
        half: Vec3,
        yaw_rad: f32,
        origin: Vec3,
        id: u32,
        material: u32,
        skip: &[usize],
    ) {
        let rot = Mat3::from_rotation_y(yaw_rad);
        let inv = rot.transpose();
        // (normal axis, sign) for the 6 faces.
        let faces: [(usize, f32); 6] = [
            (0, -1.0),
            (0, 1.0),
            (1, -1.0),
            (1, 1.0),
            (2, -1.0),
            (2, 1.0),
        ];
        for (fi, (axis, sign)) in faces.iter().enumerate() {
            if skip.contains(&fi) {
                continue;
            }
            let mut n = Vec3::ZERO;
            n[*axis] = *sign;
            // Two tangents such that (t1 × t2) = n for counter-clockwise winding.
            let t1 = {
                let mut t = Vec3::ZERO;
                t[(axis + 1) % 3] = 1.0;
                t
            };
            let t2 = n.cross(t1);
            let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
            let base = self.vertices.len() as u32;
            for (a, b) in corners {
                let p_local = (n + t1 * a + t2 * b) * half;
                let p = center + rot * p_local;
                // Normalised here (IEEE sqrt and division), not in the shader: llvmpipe's
                // normalize uses the CPU's approximate rsqrt, whose bits differ by vendor.
                let wn = (rot * n).normalize();
                let local = inv * (p - origin);
                self.vertices.push(Vertex {
                    pos: p.to_array(),
                    normal: wn.to_array(),
                    local: local.to_array(),
                    id,
                    material,
                    _pad: 0,
                });
                if let Some(o) = self.objects.last_mut() {
                    o.bounds.0 = o.bounds.0.min(p);
                    o.bounds.1 = o.bounds.1.max(p);
                }
            }
            // Winding: check orientation so the face is counter-clockwise seen from outside.
            let v = |k: u32| Vec3::from(self.vertices[(base + k) as usize].pos);
            let ccw = (v(1) - v(0)).cross(v(2) - v(0)).dot(rot * n) > 0.0;
            let tri: [u32; 6] = if ccw {
                [0, 1, 2, 0, 2, 3]
            } else {
                [0, 2, 1, 0, 3, 2]
            };
            self.indices.extend(tri.iter().map(|k| base + k));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_faces_point_outwards() {
        let mut s = Scene::default();
        let m = s.add_material(Material {
            surface: Surface::Wood,
            base: [0.5; 3],
            accent: [0.3; 3],
            scale: 4.0,
            seed: 1,
        });
        s.begin_object(1, None);
        let c = Vec3::new(1.0, 0.5, -2.0);
        s.add_box(c, Vec3::new(0.5, 0.5, 0.25), 0.3, c, 1, m, &[]);
        s.end_object();
        assert_eq!(s.triangles(), 12);
        for t in s.indices.chunks(3) {
            let p: Vec<Vec3> = t
                .iter()
                .map(|i| Vec3::from(s.vertices[*i as usize].pos))
                .collect();
            let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
            let centroid = (p[0] + p[1] + p[2]) / 3.0;
            assert!(n.dot(centroid - c) > 0.0, "triangle faces inwards");
            let vn = Vec3::from(s.vertices[t[0] as usize].normal);
            assert!((n - vn).length() < 1e-4);
        }
        let (lo, hi) = s.objects[0].bounds;
        assert!(lo.y.abs() < 1e-6 && (hi.y - 1.0).abs() < 1e-6);
    }
}
