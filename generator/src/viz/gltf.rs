//! glTF 2.0 binary (.glb) export: one node and mesh per object named `<kind>-<id>`, vertex
//! colours from the materials' base colours, so a house opens in Blender, trimesh or pyrender.
use crate::error::{Error, Result};
use crate::house::{HouseSpec, build_scene};
use crate::scene::{ID_CEILING, ID_FLOOR, ID_WALL};
use evr_core::error::write_atomic;
use serde_json::json;
use std::path::Path;

fn node_name(house: &HouseSpec, id: u32) -> String {
    match id {
        ID_FLOOR => "floor".into(),
        ID_CEILING => "ceiling".into(),
        ID_WALL => "walls".into(),
        _ => match house.object_by_id(id) {
            Some(o) => format!("{}-{}", o.kind.name(), id),
            None => format!("object-{id}"),
        },
    }
}

/// The .glb bytes of a house.
pub fn glb_bytes(house: &HouseSpec) -> Vec<u8> {
    let scene = build_scene(house);
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, data: &[u8], target: u32| -> usize {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let off = bin.len();
        bin.extend_from_slice(data);
        views.push(
            json!({"buffer": 0, "byteOffset": off, "byteLength": data.len(), "target": target}),
        );
        views.len() - 1
    };
    for obj in &scene.objects {
        let idx =
            &scene.indices[obj.first_index as usize..(obj.first_index + obj.index_count) as usize];
        let (Some(&lo), Some(&hi)) = (idx.iter().min(), idx.iter().max()) else {
            continue;
        };
        let verts = &scene.vertices[lo as usize..=hi as usize];
        let mut pos = Vec::with_capacity(verts.len() * 12);
        let mut nrm = Vec::with_capacity(verts.len() * 12);
        let mut col = Vec::with_capacity(verts.len() * 12);
        let (mut mn, mut mx) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for v in verts {
            for k in 0..3 {
                mn[k] = mn[k].min(v.pos[k]);
                mx[k] = mx[k].max(v.pos[k]);
            }
            pos.extend(v.pos.iter().flat_map(|f| f.to_le_bytes()));
            nrm.extend(v.normal.iter().flat_map(|f| f.to_le_bytes()));
            let base = scene
                .materials
                .get(v.material as usize)
                .map(|m| m.base)
                .unwrap_or([0.5; 3]);
            col.extend(base.iter().flat_map(|f| f.to_le_bytes()));
        }
        let ind: Vec<u8> = idx.iter().flat_map(|i| (i - lo).to_le_bytes()).collect();
        let n = verts.len();
        let a0 = accessors.len();
        let vp = push_view(&mut bin, &pos, 34962);
        accessors.push(json!({"bufferView": vp, "componentType": 5126, "count": n, "type": "VEC3", "min": mn, "max": mx}));
        let vn = push_view(&mut bin, &nrm, 34962);
        accessors
            .push(json!({"bufferView": vn, "componentType": 5126, "count": n, "type": "VEC3"}));
        let vc = push_view(&mut bin, &col, 34962);
        accessors
            .push(json!({"bufferView": vc, "componentType": 5126, "count": n, "type": "VEC3"}));
        let vi = push_view(&mut bin, &ind, 34963);
        accessors.push(
            json!({"bufferView": vi, "componentType": 5125, "count": idx.len(), "type": "SCALAR"}),
        );
        meshes.push(json!({"name": node_name(house, obj.id), "primitives": [{
            "attributes": {"POSITION": a0, "NORMAL": a0 + 1, "COLOR_0": a0 + 2},
            "indices": a0 + 3, "material": 0, "mode": 4}]}));
        nodes.push(
            json!({"name": node_name(house, obj.id), "mesh": meshes.len() - 1,
            "extras": {"instance_id": obj.id}}),
        );
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": format!("evr-generator {}", evr_core::GENERATOR_VERSION)},
        "scene": 0,
        "scenes": [{"name": house.id, "nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [{"name": "vertex-colour", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.9}}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    let mut js = serde_json::to_vec(&doc).unwrap_or_default();
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    let total = 12 + 8 + js.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&js);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// Writes the house as a .glb file (atomically).
pub fn write_glb(house: &HouseSpec, path: &Path) -> Result<()> {
    let bytes = glb_bytes(house);
    if bytes.len() > u32::MAX as usize {
        return Err(Error::invalid("glb", "house too large for one glb"));
    }
    Ok(write_atomic(path, &bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glb_is_well_formed() {
        let h = HouseSpec::generate(2019, "house-0003", &|_| Ok(())).unwrap();
        let b = glb_bytes(&h);
        assert_eq!(&b[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes(b[8..12].try_into().unwrap()) as usize,
            b.len()
        );
        let jl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
        let doc: serde_json::Value = serde_json::from_slice(&b[20..20 + jl]).unwrap();
        let names: Vec<&str> = doc["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n["name"].as_str().unwrap())
            .collect();
        assert_eq!(names.len(), h.objects.len() + 3);
        let bed = h
            .targets(evr_core::categories::Category::Bed)
            .next()
            .unwrap();
        assert!(names.contains(&format!("bed-{}", bed.id()).as_str()));
        let bin_len = doc["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
        assert_eq!(20 + jl + 8 + bin_len, b.len());
    }
}
