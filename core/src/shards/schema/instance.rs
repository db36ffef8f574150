//! Table `instances`: one row per target seen from its spawn pose — what every episode of that
//! target shares.
use super::decode::{
    BoxCol, DecodeError, PoseCols, check_schema, child, col, derr, list_range, p_at, parse_split,
    s_at, slice,
};
use super::encode::{batch, boxes_array, list_array, poses_array, strings};
use super::fields::{box_type, f, list_of, pose_fields};
use super::{Difficulty, PixelBox, Table, TableKind};
use crate::categories::Category;
use crate::error::Result;
use crate::pose::Pose;
use crate::profile::Split;
use arrow_array::{
    ArrayRef, FixedSizeListArray, Float32Array, ListArray, RecordBatch, StringArray, StructArray,
    UInt8Array, UInt32Array,
};
use arrow_schema::{DataType, Schema, SchemaRef};
use std::sync::{Arc, OnceLock};

/// One row of the instance table: a target seen from its spawn pose.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceRecord {
    /// `split/house/category/NN`, e.g. `train/house-0003/bed/02`.
    pub instance_id: String,
    /// The split.
    pub split: Split,
    /// `house-NNNN`.
    pub house_id: String,
    /// Object index inside the house.
    pub object_id: u32,
    /// Target category (the `label` column is `category.index()`).
    pub category: Category,
    /// Easy or hard.
    pub difficulty: Difficulty,
    /// Visible px (image) / amodal px (canvas) at the spawn pose.
    pub visibility: f32,
    /// Spawn pose.
    pub spawn: Pose,
    /// Floor distance spawn → target centre, metres.
    pub distance_m: f32,
    /// b_0: box of the visible region in I_0.
    pub visible_box: PixelBox,
    /// Amodal box in I_0 (image coordinates, may leave the image).
    pub amodal_box: PixelBox,
    /// Visible pixels in I_0.
    pub visible_area: u32,
    /// Amodal pixels in I_0 (canvas).
    pub amodal_area: u32,
    /// The full (unpadded) shortest path, action indices.
    pub shortest_actions: Vec<u8>,
    /// Length of the shortest path.
    pub shortest_len: u32,
    /// Number of random paths stored for this instance.
    pub random_paths: u32,
}

impl Table for InstanceRecord {
    const KIND: TableKind = TableKind::Instances;
    fn schema() -> SchemaRef {
        static S: OnceLock<SchemaRef> = OnceLock::new();
        S.get_or_init(|| {
            Arc::new(Schema::new(vec![
                f("instance_id", DataType::Utf8),
                f("split", DataType::Utf8),
                f("house_id", DataType::Utf8),
                f("object_id", DataType::UInt32),
                f("category", DataType::Utf8),
                f("label", DataType::UInt8),
                f("difficulty", DataType::Utf8),
                f("visibility", DataType::Float32),
                f("spawn_pose", DataType::Struct(pose_fields())),
                f("distance_m", DataType::Float32),
                f("visible_box", box_type()),
                f("amodal_box", box_type()),
                f("visible_area", DataType::UInt32),
                f("amodal_area", DataType::UInt32),
                f("shortest_actions", list_of(DataType::UInt8)),
                f("shortest_len", DataType::UInt32),
                f("random_paths", DataType::UInt32),
            ]))
        })
        .clone()
    }

    fn to_batch(rows: &[Self]) -> Result<RecordBatch> {
        let cols: Vec<ArrayRef> = vec![
            strings(rows.iter().map(|r| r.instance_id.as_str())),
            strings(rows.iter().map(|r| r.split.name())),
            strings(rows.iter().map(|r| r.house_id.as_str())),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.object_id),
            )),
            strings(rows.iter().map(|r| r.category.name())),
            Arc::new(UInt8Array::from_iter_values(
                rows.iter().map(|r| r.category.index() as u8),
            )),
            strings(rows.iter().map(|r| r.difficulty.name())),
            Arc::new(Float32Array::from_iter_values(
                rows.iter().map(|r| r.visibility),
            )),
            Arc::new(poses_array(rows.iter().map(|r| &r.spawn))?),
            Arc::new(Float32Array::from_iter_values(
                rows.iter().map(|r| r.distance_m),
            )),
            Arc::new(boxes_array(rows.iter().map(|r| &r.visible_box))?),
            Arc::new(boxes_array(rows.iter().map(|r| &r.amodal_box))?),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.visible_area),
            )),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.amodal_area),
            )),
            Arc::new(list_array(
                &list_of(DataType::UInt8),
                rows.iter().map(|r| r.shortest_actions.len()),
                Arc::new(UInt8Array::from_iter_values(
                    rows.iter().flat_map(|r| r.shortest_actions.iter().copied()),
                )),
            )?),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.shortest_len),
            )),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.random_paths),
            )),
        ];
        batch(Self::schema(), cols)
    }

    fn from_batch(b: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError> {
        check_schema::<Self>(b)?;
        let ids = col::<StringArray>(b, "instance_id")?;
        let split = col::<StringArray>(b, "split")?;
        let house = col::<StringArray>(b, "house_id")?;
        let obj = col::<UInt32Array>(b, "object_id")?;
        let cat = col::<StringArray>(b, "category")?;
        let label = col::<UInt8Array>(b, "label")?;
        let diff = col::<StringArray>(b, "difficulty")?;
        let vis = col::<Float32Array>(b, "visibility")?;
        let spawn = col::<StructArray>(b, "spawn_pose")?;
        let dist = col::<Float32Array>(b, "distance_m")?;
        let vbox = col::<FixedSizeListArray>(b, "visible_box")?;
        let abox = col::<FixedSizeListArray>(b, "amodal_box")?;
        let varea = col::<UInt32Array>(b, "visible_area")?;
        let aarea = col::<UInt32Array>(b, "amodal_area")?;
        let acts = col::<ListArray>(b, "shortest_actions")?;
        let acts_v = child::<UInt8Array>(acts.values(), "shortest_actions")?;
        let slen = col::<UInt32Array>(b, "shortest_len")?;
        let rp = col::<UInt32Array>(b, "random_paths")?;
        let poses = PoseCols::new(spawn)?;
        let vboxes = BoxCol::new(vbox)?;
        let aboxes = BoxCol::new(abox)?;
        let mut out = Vec::with_capacity(b.num_rows());
        for i in 0..b.num_rows() {
            let r = Some(i);
            let category = Category::from_name(s_at(cat, i)?)
                .ok_or_else(|| derr(r, format!("unknown category {:?}", s_at(cat, i))))?;
            let l = p_at(label, i)?;
            if l as usize != category.index() {
                return Err(derr(
                    r,
                    format!("label {l} does not match category {category}"),
                ));
            }
            let acts_range = list_range(acts, i)?;
            out.push(InstanceRecord {
                instance_id: s_at(ids, i)?.to_string(),
                split: parse_split(s_at(split, i)?, i)?,
                house_id: s_at(house, i)?.to_string(),
                object_id: p_at(obj, i)?,
                category,
                difficulty: Difficulty::from_name(s_at(diff, i)?)
                    .ok_or_else(|| derr(r, "difficulty is neither easy nor hard"))?,
                visibility: p_at(vis, i)?,
                spawn: poses.get(i)?,
                distance_m: p_at(dist, i)?,
                visible_box: vboxes.get(i)?,
                amodal_box: aboxes.get(i)?,
                visible_area: p_at(varea, i)?,
                amodal_area: p_at(aarea, i)?,
                shortest_actions: slice(acts_v.values(), acts_range, i)?.to_vec(),
                shortest_len: p_at(slen, i)?,
                random_paths: p_at(rp, i)?,
            });
        }
        Ok(out)
    }

    fn split(&self) -> Split {
        self.split
    }
}
