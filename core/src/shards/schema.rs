//! The one definition of the shard tables: typed records, their Arrow schemas, the conversions
//! between them, and the Parquet key-value metadata (`huggingface`, `evr`). The writer, the
//! reader and `verify` all go through this module.
//!
//! Conventions (see `camera.rs`): boxes are `[x0, y0, x1, y1]` f32 in *image* pixel
//! coordinates with exclusive ends; amodal boxes may leave the image (negative or beyond W/H).
//! The box of an empty mask is `[0, 0, 0, 0]`. Visible masks are RLEs of the image (W × H),
//! amodal masks RLEs of the canvas ((W + 2b) × (H + 2b)).
use super::rle::Rle;
use crate::categories::Category;
use crate::error::{Error, Result};
use crate::pose::Pose;
use crate::profile::Split;
use arrow_array::{
    Array, ArrayRef, BinaryArray, BooleanArray, FixedSizeListArray, Float32Array, Int32Array,
    ListArray, RecordBatch, StringArray, StructArray, UInt8Array, UInt32Array,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, Field, FieldRef, Fields, Schema, SchemaRef};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::{Arc, OnceLock};

/// Version of the shard schema; bumped on any incompatible change of columns or meaning.
pub const SCHEMA_VERSION: u32 = 1;
/// Parquet key-value metadata key holding the Hugging Face `datasets` features.
pub const HF_METADATA_KEY: &str = "huggingface";
/// Parquet key-value metadata key holding `{"schema_version", "table", "generator_version"}`.
pub const EVR_METADATA_KEY: &str = "evr";

pub mod columns;
mod predictions;
mod views;
pub use crate::bbox::PixelBox;
pub use predictions::PredictionRecord;
pub use views::{DensePlanes, ViewRecord};

/// Instance difficulty (spec §4): hard when visibility < `spawn.hard_below`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Difficulty {
    /// Visibility ≥ hard_below.
    Easy,
    /// Visibility < hard_below.
    Hard,
}

impl Difficulty {
    /// Lower-case name stored in the shards.
    pub fn name(self) -> &'static str {
        match self {
            Difficulty::Easy => "easy",
            Difficulty::Hard => "hard",
        }
    }
    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<Difficulty> {
        match s {
            "easy" => Some(Difficulty::Easy),
            "hard" => Some(Difficulty::Hard),
            _ => None,
        }
    }
    /// The difficulty of a visibility given the profile's `hard_below`.
    pub fn of(visibility: f32, hard_below: f32) -> Difficulty {
        if visibility < hard_below {
            Difficulty::Hard
        } else {
            Difficulty::Easy
        }
    }
}

/// Which trajectory an episode follows (spec §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PathKind {
    /// Shortest path to the goal set, padded with turn-left/turn-right.
    Shortest,
    /// Uniformly random actions.
    Random,
    /// The learned policy's path.
    Active,
}

impl PathKind {
    /// Lower-case name stored in the shards.
    pub fn name(self) -> &'static str {
        match self {
            PathKind::Shortest => "shortest",
            PathKind::Random => "random",
            PathKind::Active => "active",
        }
    }
    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<PathKind> {
        match s {
            "shortest" => Some(PathKind::Shortest),
            "random" => Some(PathKind::Random),
            "active" => Some(PathKind::Active),
            _ => None,
        }
    }
}

/// One encoded frame in the Hugging Face `Image` layout `struct<bytes, path>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameImage {
    /// Encoded JPEG or PNG bytes.
    pub bytes: Vec<u8>,
    /// Informational file name (e.g. `…/shortest-0/03.jpg`); null allowed.
    pub path: Option<String>,
}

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

/// One row of an episode table: an instance followed along one path, T + 1 frames.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// `<instance_id>/<kind>-<k>`, e.g. `test/house-0450/sofa/00/random-3`.
    pub episode_id: String,
    /// The instance this episode belongs to.
    pub instance_id: String,
    /// The split.
    pub split: Split,
    /// `house-NNNN`.
    pub house_id: String,
    /// Which path.
    pub path_kind: PathKind,
    /// Index k among paths of the same kind.
    pub path_index: u32,
    /// Frames I_0 … I_T.
    pub frames: Vec<FrameImage>,
    /// Agent pose at each frame (T + 1).
    pub poses: Vec<Pose>,
    /// Action t (1-based step) leads from frame t−1 to frame t (T).
    pub actions: Vec<u8>,
    /// Whether action t collided (T).
    pub collided: Vec<bool>,
    /// Floor distance to the target centre at each frame (T + 1).
    pub distance_m: Vec<f32>,
    /// Target's visible mask on the image per frame (T + 1).
    pub visible_mask: Vec<Rle>,
    /// Target's amodal mask on the canvas per frame (T + 1).
    pub amodal_mask: Vec<Rle>,
    /// Visible box per frame (T + 1), `[0; 4]` when not visible.
    pub visible_box: Vec<PixelBox>,
    /// Amodal box per frame (T + 1), image coordinates.
    pub amodal_box: Vec<PixelBox>,
    /// Visibility per frame (T + 1).
    pub visibility: Vec<f32>,
}

/// A decoding failure inside a record batch, at a row of the batch when known.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeError {
    /// Row within the batch.
    pub row: Option<usize>,
    /// What is wrong.
    pub message: String,
}

fn derr(row: Option<usize>, message: impl Into<String>) -> DecodeError {
    DecodeError {
        row,
        message: message.into(),
    }
}

/// The tables of the shards (a dataset's two, and the predictions the trainer writes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TableKind {
    /// One row per instance (`instances-*.parquet`).
    Instances,
    /// One row per episode (`episodes-*.parquet`).
    Episodes,
    /// One row per (episode, step) of a model's predictions (`predictions-*.parquet`).
    Predictions,
    /// One row per view of a training house with dense labels, stage 0's data
    /// (`views-*.parquet`).
    Views,
}

impl TableKind {
    /// The name used in file names and in the Parquet metadata.
    pub const fn name(self) -> &'static str {
        match self {
            TableKind::Instances => "instances",
            TableKind::Episodes => "episodes",
            TableKind::Predictions => "predictions",
            TableKind::Views => "views",
        }
    }
}

/// A table stored in shards: its name, Arrow schema and batch conversions.
pub trait Table: Sized + Clone + PartialEq + std::fmt::Debug + Send + 'static {
    /// Which table this is.
    const KIND: TableKind;
    /// Table name used in file names and metadata (`episodes`, `instances`).
    const NAME: &'static str = Self::KIND.name();
    /// The Arrow schema (without metadata).
    fn schema() -> SchemaRef;
    /// Records → one record batch.
    fn to_batch(rows: &[Self]) -> Result<RecordBatch>;
    /// One record batch → records; every failure is an error, never a panic.
    fn from_batch(batch: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError>;
    /// Split of a record (used for file naming checks).
    fn split(&self) -> Split;
}

// ---------------------------------------------------------------------------------------------
// Types

// Every field is declared nullable (as pyarrow and `datasets` do): `datasets` applies the
// `huggingface` features only to columns whose Arrow field equals the one it derives, and it
// derives nullable fields. Nulls are still rejected on reading (except `frames.path`).
fn f(name: &str, dt: DataType) -> Field {
    Field::new(name, dt, true)
}
fn list_of(item: DataType) -> DataType {
    DataType::List(Arc::new(Field::new("item", item, true)))
}
fn box_type() -> DataType {
    DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float32, true)), 4)
}
fn pose_fields() -> Fields {
    Fields::from(vec![
        f("x", DataType::Float32),
        f("z", DataType::Float32),
        f("yaw_deg", DataType::Float32),
    ])
}
fn image_fields() -> Fields {
    Fields::from(vec![
        Field::new("bytes", DataType::Binary, true),
        Field::new("path", DataType::Utf8, true),
    ])
}
fn rle_fields() -> Fields {
    Fields::from(vec![
        f("size", list_of(DataType::Int32)),
        f("counts", DataType::Utf8),
    ])
}
fn item_field(dt: &DataType) -> FieldRef {
    match dt {
        DataType::List(f) | DataType::FixedSizeList(f, _) => f.clone(),
        _ => Arc::new(Field::new("item", dt.clone(), true)),
    }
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

impl Table for EpisodeRecord {
    const KIND: TableKind = TableKind::Episodes;
    fn schema() -> SchemaRef {
        static S: OnceLock<SchemaRef> = OnceLock::new();
        S.get_or_init(|| {
            Arc::new(Schema::new(vec![
                f("episode_id", DataType::Utf8),
                f("instance_id", DataType::Utf8),
                f("split", DataType::Utf8),
                f("house_id", DataType::Utf8),
                f("path_kind", DataType::Utf8),
                f("path_index", DataType::UInt32),
                f("frames", list_of(DataType::Struct(image_fields()))),
                f("poses", list_of(DataType::Struct(pose_fields()))),
                f("actions", list_of(DataType::UInt8)),
                f("collided", list_of(DataType::Boolean)),
                f("distance_m", list_of(DataType::Float32)),
                f("visible_mask", list_of(DataType::Struct(rle_fields()))),
                f("amodal_mask", list_of(DataType::Struct(rle_fields()))),
                f("visible_box", list_of(box_type())),
                f("amodal_box", list_of(box_type())),
                f("visibility", list_of(DataType::Float32)),
            ]))
        })
        .clone()
    }

    fn to_batch(rows: &[Self]) -> Result<RecordBatch> {
        let sch = Self::schema();
        let dt = |name: &str| -> Result<DataType> {
            Ok(sch
                .field_with_name(name)
                .map_err(|e| Error::invalid("schema", e.to_string()))?
                .data_type()
                .clone())
        };
        let frames = StructArray::try_new(
            image_fields(),
            vec![
                Arc::new(BinaryArray::from_iter_values(
                    rows.iter()
                        .flat_map(|r| r.frames.iter().map(|f| f.bytes.as_slice())),
                )),
                Arc::new(StringArray::from_iter(
                    rows.iter()
                        .flat_map(|r| r.frames.iter().map(|f| f.path.as_deref())),
                )),
            ],
            None,
        )
        .map_err(arrow_err)?;
        let cols: Vec<ArrayRef> = vec![
            strings(rows.iter().map(|r| r.episode_id.as_str())),
            strings(rows.iter().map(|r| r.instance_id.as_str())),
            strings(rows.iter().map(|r| r.split.name())),
            strings(rows.iter().map(|r| r.house_id.as_str())),
            strings(rows.iter().map(|r| r.path_kind.name())),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.path_index),
            )),
            Arc::new(list_array(
                &dt("frames")?,
                rows.iter().map(|r| r.frames.len()),
                Arc::new(frames),
            )?),
            Arc::new(list_array(
                &dt("poses")?,
                rows.iter().map(|r| r.poses.len()),
                Arc::new(poses_array(rows.iter().flat_map(|r| r.poses.iter()))?),
            )?),
            Arc::new(list_array(
                &dt("actions")?,
                rows.iter().map(|r| r.actions.len()),
                Arc::new(UInt8Array::from_iter_values(
                    rows.iter().flat_map(|r| r.actions.iter().copied()),
                )),
            )?),
            Arc::new(list_array(
                &dt("collided")?,
                rows.iter().map(|r| r.collided.len()),
                Arc::new(BooleanArray::from(
                    rows.iter()
                        .flat_map(|r| r.collided.iter().copied())
                        .collect::<Vec<bool>>(),
                )),
            )?),
            Arc::new(list_array(
                &dt("distance_m")?,
                rows.iter().map(|r| r.distance_m.len()),
                Arc::new(Float32Array::from_iter_values(
                    rows.iter().flat_map(|r| r.distance_m.iter().copied()),
                )),
            )?),
            Arc::new(list_array(
                &dt("visible_mask")?,
                rows.iter().map(|r| r.visible_mask.len()),
                Arc::new(rles_array(rows.iter().flat_map(|r| r.visible_mask.iter()))?),
            )?),
            Arc::new(list_array(
                &dt("amodal_mask")?,
                rows.iter().map(|r| r.amodal_mask.len()),
                Arc::new(rles_array(rows.iter().flat_map(|r| r.amodal_mask.iter()))?),
            )?),
            Arc::new(list_array(
                &dt("visible_box")?,
                rows.iter().map(|r| r.visible_box.len()),
                Arc::new(boxes_array(rows.iter().flat_map(|r| r.visible_box.iter()))?),
            )?),
            Arc::new(list_array(
                &dt("amodal_box")?,
                rows.iter().map(|r| r.amodal_box.len()),
                Arc::new(boxes_array(rows.iter().flat_map(|r| r.amodal_box.iter()))?),
            )?),
            Arc::new(list_array(
                &dt("visibility")?,
                rows.iter().map(|r| r.visibility.len()),
                Arc::new(Float32Array::from_iter_values(
                    rows.iter().flat_map(|r| r.visibility.iter().copied()),
                )),
            )?),
        ];
        batch(sch, cols)
    }

    fn from_batch(b: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError> {
        check_schema::<Self>(b)?;
        let ids = col::<StringArray>(b, "episode_id")?;
        let inst = col::<StringArray>(b, "instance_id")?;
        let split = col::<StringArray>(b, "split")?;
        let house = col::<StringArray>(b, "house_id")?;
        let kind = col::<StringArray>(b, "path_kind")?;
        let pidx = col::<UInt32Array>(b, "path_index")?;
        let frames = col::<ListArray>(b, "frames")?;
        let frames_s = child::<StructArray>(frames.values(), "frames")?;
        let f_bytes = child::<BinaryArray>(field(frames_s, 0, "frames.bytes")?, "frames.bytes")?;
        let f_path =
            child_nullable::<StringArray>(field(frames_s, 1, "frames.path")?, "frames.path")?;
        let poses = col::<ListArray>(b, "poses")?;
        let pose_cols = PoseCols::new(child::<StructArray>(poses.values(), "poses")?)?;
        let actions = col::<ListArray>(b, "actions")?;
        let actions_v = child::<UInt8Array>(actions.values(), "actions")?;
        let collided = col::<ListArray>(b, "collided")?;
        let collided_v = child::<BooleanArray>(collided.values(), "collided")?;
        let dist = col::<ListArray>(b, "distance_m")?;
        let dist_v = child::<Float32Array>(dist.values(), "distance_m")?;
        let vmask = col::<ListArray>(b, "visible_mask")?;
        let vmask_c = RleCol::new(child::<StructArray>(vmask.values(), "visible_mask")?)?;
        let amask = col::<ListArray>(b, "amodal_mask")?;
        let amask_c = RleCol::new(child::<StructArray>(amask.values(), "amodal_mask")?)?;
        let vbox = col::<ListArray>(b, "visible_box")?;
        let vbox_c = BoxCol::new(child::<FixedSizeListArray>(vbox.values(), "visible_box")?)?;
        let abox = col::<ListArray>(b, "amodal_box")?;
        let abox_c = BoxCol::new(child::<FixedSizeListArray>(abox.values(), "amodal_box")?)?;
        let vis = col::<ListArray>(b, "visibility")?;
        let vis_v = child::<Float32Array>(vis.values(), "visibility")?;

        let mut out = Vec::with_capacity(b.num_rows());
        for i in 0..b.num_rows() {
            let r = Some(i);
            let mut frames_out = Vec::new();
            for j in list_range(frames, i)? {
                if j >= f_bytes.len() || j >= f_path.len() || f_bytes.is_null(j) {
                    return Err(derr(r, "frame without bytes"));
                }
                frames_out.push(FrameImage {
                    bytes: f_bytes.value(j).to_vec(),
                    path: (!f_path.is_null(j)).then(|| f_path.value(j).to_string()),
                });
            }
            let poses_out = list_range(poses, i)?
                .map(|j| pose_cols.get_child(j, i))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let vm = list_range(vmask, i)?
                .map(|j| vmask_c.get(j, i))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let am = list_range(amask, i)?
                .map(|j| amask_c.get(j, i))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let vb = list_range(vbox, i)?
                .map(|j| vbox_c.get_child(j, i))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let ab = list_range(abox, i)?
                .map(|j| abox_c.get_child(j, i))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let cr = list_range(collided, i)?;
            if cr.end > collided_v.len() {
                return Err(derr(r, "collided list out of bounds"));
            }
            out.push(EpisodeRecord {
                episode_id: s_at(ids, i)?.to_string(),
                instance_id: s_at(inst, i)?.to_string(),
                split: parse_split(s_at(split, i)?, i)?,
                house_id: s_at(house, i)?.to_string(),
                path_kind: PathKind::from_name(s_at(kind, i)?)
                    .ok_or_else(|| derr(r, "unknown path_kind"))?,
                path_index: p_at(pidx, i)?,
                frames: frames_out,
                poses: poses_out,
                actions: slice(actions_v.values(), list_range(actions, i)?, i)?.to_vec(),
                collided: cr.map(|j| collided_v.value(j)).collect(),
                distance_m: slice(dist_v.values(), list_range(dist, i)?, i)?.to_vec(),
                visible_mask: vm,
                amodal_mask: am,
                visible_box: vb,
                amodal_box: ab,
                visibility: slice(vis_v.values(), list_range(vis, i)?, i)?.to_vec(),
            });
        }
        Ok(out)
    }

    fn split(&self) -> Split {
        self.split
    }
}

// ---------------------------------------------------------------------------------------------
// Building arrays

fn arrow_err(e: arrow_schema::ArrowError) -> Error {
    Error::invalid("record batch", e.to_string())
}

fn strings<'a>(it: impl Iterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(it))
}

fn batch(schema: SchemaRef, cols: Vec<ArrayRef>) -> Result<RecordBatch> {
    RecordBatch::try_new(schema, cols).map_err(arrow_err)
}

fn list_array(
    dt: &DataType,
    lengths: impl Iterator<Item = usize>,
    values: ArrayRef,
) -> Result<ListArray> {
    let offsets = OffsetBuffer::<i32>::from_lengths(lengths);
    ListArray::try_new(item_field(dt), offsets, values, None).map_err(arrow_err)
}

fn poses_array<'a>(it: impl Iterator<Item = &'a Pose> + Clone) -> Result<StructArray> {
    StructArray::try_new(
        pose_fields(),
        vec![
            Arc::new(Float32Array::from_iter_values(it.clone().map(|p| p.x))),
            Arc::new(Float32Array::from_iter_values(it.clone().map(|p| p.z))),
            Arc::new(Float32Array::from_iter_values(it.map(|p| p.yaw_deg))),
        ],
        None,
    )
    .map_err(arrow_err)
}

fn boxes_array<'a>(it: impl Iterator<Item = &'a PixelBox>) -> Result<FixedSizeListArray> {
    let values = Float32Array::from_iter_values(it.flat_map(|b| b.to_array()));
    FixedSizeListArray::try_new(item_field(&box_type()), 4, Arc::new(values), None)
        .map_err(arrow_err)
}

fn rles_array<'a>(it: impl Iterator<Item = &'a Rle> + Clone) -> Result<StructArray> {
    let sizes = list_array(
        &list_of(DataType::Int32),
        it.clone().map(|_| 2),
        Arc::new(Int32Array::from_iter_values(
            it.clone()
                .flat_map(|r| [r.size[0] as i32, r.size[1] as i32]),
        )),
    )?;
    StructArray::try_new(
        rle_fields(),
        vec![
            Arc::new(sizes),
            Arc::new(StringArray::from_iter_values(it.map(|r| r.counts.as_str()))),
        ],
        None,
    )
    .map_err(arrow_err)
}

// ---------------------------------------------------------------------------------------------
// Reading arrays (every access bounds-checked)

fn check_schema<T: Table>(b: &RecordBatch) -> std::result::Result<(), DecodeError> {
    let want = T::schema();
    let got = b.schema();
    if got.fields() != want.fields() {
        return Err(derr(
            None,
            format!(
                "columns differ from the {} schema v{SCHEMA_VERSION}",
                T::NAME
            ),
        ));
    }
    Ok(())
}

/// Which instance and path an episode row is: the few columns a loader indexes episodes by,
/// read by projection ([`crate::shards::ShardReader::read_keys`]) without the frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EpisodeKey {
    /// The instance (row of `instances`).
    pub instance_id: String,
    /// Path kind.
    pub path_kind: PathKind,
    /// k among paths of that kind.
    pub path_index: u32,
}

impl EpisodeKey {
    /// The projected columns.
    pub const COLUMNS: [&'static str; 3] = ["instance_id", "path_kind", "path_index"];

    /// Keys of a batch holding (at least) [`EpisodeKey::COLUMNS`].
    pub fn from_batch(b: &RecordBatch) -> std::result::Result<Vec<EpisodeKey>, DecodeError> {
        let inst = col::<StringArray>(b, "instance_id")?;
        let kind = col::<StringArray>(b, "path_kind")?;
        let pidx = col::<UInt32Array>(b, "path_index")?;
        (0..b.num_rows())
            .map(|i| {
                let k = s_at(kind, i)?;
                Ok(EpisodeKey {
                    instance_id: s_at(inst, i)?.to_string(),
                    path_kind: PathKind::from_name(k)
                        .ok_or_else(|| derr(Some(i), format!("unknown path_kind {k:?}")))?,
                    path_index: p_at(pidx, i)?,
                })
            })
            .collect()
    }
}

fn col<'a, A: Array + 'static>(
    b: &'a RecordBatch,
    name: &str,
) -> std::result::Result<&'a A, DecodeError> {
    let c = b
        .column_by_name(name)
        .ok_or_else(|| derr(None, format!("missing column {name}")))?;
    if c.len() != b.num_rows() {
        return Err(derr(None, format!("column {name} has the wrong length")));
    }
    child(c, name)
}

fn child<'a, A: Array + 'static>(
    a: &'a ArrayRef,
    name: &str,
) -> std::result::Result<&'a A, DecodeError> {
    if a.logical_null_count() > 0 {
        return Err(derr(None, format!("column {name} holds nulls")));
    }
    child_nullable(a, name)
}

fn child_nullable<'a, A: Array + 'static>(
    a: &'a ArrayRef,
    name: &str,
) -> std::result::Result<&'a A, DecodeError> {
    a.as_any()
        .downcast_ref::<A>()
        .ok_or_else(|| derr(None, format!("column {name} has the wrong type")))
}

fn field<'a>(
    s: &'a StructArray,
    i: usize,
    name: &str,
) -> std::result::Result<&'a ArrayRef, DecodeError> {
    s.columns()
        .get(i)
        .ok_or_else(|| derr(None, format!("missing field {name}")))
}

fn s_at(a: &StringArray, i: usize) -> std::result::Result<&str, DecodeError> {
    if i >= a.len() || a.is_null(i) {
        return Err(derr(Some(i), "missing string"));
    }
    Ok(a.value(i))
}

fn p_at<T: arrow_array::types::ArrowPrimitiveType>(
    a: &arrow_array::PrimitiveArray<T>,
    i: usize,
) -> std::result::Result<T::Native, DecodeError> {
    a.values()
        .get(i)
        .copied()
        .ok_or_else(|| derr(Some(i), "value out of bounds"))
}

fn slice<T>(v: &[T], r: Range<usize>, row: usize) -> std::result::Result<&[T], DecodeError> {
    v.get(r)
        .ok_or_else(|| derr(Some(row), "list out of bounds"))
}

fn list_range(l: &ListArray, i: usize) -> std::result::Result<Range<usize>, DecodeError> {
    let o = l.value_offsets();
    match (o.get(i), o.get(i + 1)) {
        (Some(&a), Some(&b)) if 0 <= a && a <= b => Ok(a as usize..b as usize),
        _ => Err(derr(Some(i), "bad list offsets")),
    }
}

fn parse_split(s: &str, i: usize) -> std::result::Result<Split, DecodeError> {
    Split::from_name(s).ok_or_else(|| derr(Some(i), format!("unknown split {s:?}")))
}

struct PoseCols<'a>(&'a Float32Array, &'a Float32Array, &'a Float32Array);
impl<'a> PoseCols<'a> {
    fn new(s: &'a StructArray) -> std::result::Result<Self, DecodeError> {
        Ok(PoseCols(
            child(field(s, 0, "x")?, "x")?,
            child(field(s, 1, "z")?, "z")?,
            child(field(s, 2, "yaw_deg")?, "yaw_deg")?,
        ))
    }
    fn get(&self, i: usize) -> std::result::Result<Pose, DecodeError> {
        self.get_child(i, i)
    }
    fn get_child(&self, j: usize, row: usize) -> std::result::Result<Pose, DecodeError> {
        let at = |a: &Float32Array| {
            a.values()
                .get(j)
                .copied()
                .ok_or_else(|| derr(Some(row), "pose out of bounds"))
        };
        Ok(Pose {
            x: at(self.0)?,
            z: at(self.1)?,
            yaw_deg: at(self.2)?,
        })
    }
}

struct BoxCol<'a>(&'a [f32]);
impl<'a> BoxCol<'a> {
    fn new(a: &'a FixedSizeListArray) -> std::result::Result<Self, DecodeError> {
        if a.value_length() != 4 {
            return Err(derr(None, "box is not 4 floats"));
        }
        let v: &Float32Array = child(a.values(), "box")?;
        Ok(BoxCol(v.values()))
    }
    fn get(&self, i: usize) -> std::result::Result<PixelBox, DecodeError> {
        self.get_child(i, i)
    }
    fn get_child(&self, j: usize, row: usize) -> std::result::Result<PixelBox, DecodeError> {
        let s = self
            .0
            .get(j * 4..j * 4 + 4)
            .ok_or_else(|| derr(Some(row), "box out of bounds"))?;
        Ok(PixelBox::new(s[0], s[1], s[2], s[3]))
    }
}

struct RleCol<'a> {
    sizes: &'a ListArray,
    size_v: &'a Int32Array,
    counts: &'a StringArray,
}
impl<'a> RleCol<'a> {
    fn new(s: &'a StructArray) -> std::result::Result<Self, DecodeError> {
        let sizes: &ListArray = child(field(s, 0, "size")?, "size")?;
        Ok(RleCol {
            sizes,
            size_v: child(sizes.values(), "size")?,
            counts: child(field(s, 1, "counts")?, "counts")?,
        })
    }
    fn get(&self, j: usize, row: usize) -> std::result::Result<Rle, DecodeError> {
        let r = list_range(self.sizes, j).map_err(|e| derr(Some(row), e.message))?;
        let hw = slice(self.size_v.values(), r, row)?;
        let [h, w] = hw else {
            return Err(derr(Some(row), "mask size is not [h, w]"));
        };
        if *h < 0 || *w < 0 {
            return Err(derr(Some(row), "negative mask size"));
        }
        if j >= self.counts.len() || self.counts.is_null(j) {
            return Err(derr(Some(row), "mask without counts"));
        }
        Ok(Rle {
            size: [*h as u32, *w as u32],
            counts: self.counts.value(j).to_string(),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Metadata

fn hf_feature(name: &str, dt: &DataType) -> String {
    let value = |d: &str| format!(r#"{{"dtype": "{d}", "_type": "Value"}}"#);
    if name == "frames" {
        return r#"{"feature": {"_type": "Image"}, "_type": "Sequence"}"#.to_string();
    }
    match dt {
        DataType::Utf8 => value("string"),
        DataType::Binary => value("binary"),
        DataType::Boolean => value("bool"),
        DataType::UInt8 => value("uint8"),
        DataType::UInt32 => value("uint32"),
        DataType::Int32 => value("int32"),
        DataType::Float32 => value("float32"),
        DataType::Struct(fs) => struct_features(fs),
        // A list of structs is written as a one-element JSON list (list<struct>, not the
        // struct-of-lists that `Sequence(dict)` would mean).
        DataType::List(item) if matches!(item.data_type(), DataType::Struct(_)) => {
            format!("[{}]", hf_feature("", item.data_type()))
        }
        DataType::List(item) => format!(
            r#"{{"feature": {}, "_type": "Sequence"}}"#,
            hf_feature("", item.data_type())
        ),
        DataType::FixedSizeList(item, n) => format!(
            r#"{{"feature": {}, "length": {n}, "_type": "Sequence"}}"#,
            hf_feature("", item.data_type())
        ),
        other => value(&other.to_string().to_lowercase()),
    }
}

fn struct_features(fs: &Fields) -> String {
    let parts: Vec<String> = fs
        .iter()
        .map(|f| {
            format!(
                "{}: {}",
                serde_json::Value::String(f.name().clone()),
                hf_feature(f.name(), f.data_type())
            )
        })
        .collect();
    format!("{{{}}}", parts.join(", "))
}

/// The `huggingface` metadata value for a table: `{"info": {"features": {...}}}`, columns in
/// schema order, `frames` declared as a `Sequence` of `Image`.
pub fn hf_metadata<T: Table>() -> String {
    format!(
        r#"{{"info": {{"features": {}}}}}"#,
        struct_features(T::schema().fields())
    )
}

/// The table's features in the YAML form of a dataset card's `dataset_info.features` (what
/// `datasets.Features._to_yaml_list` writes for [`hf_metadata`]'s features), as lines indented
/// by `indent` spaces.
pub fn hf_yaml_features<T: Table>(indent: usize) -> String {
    let pad = " ".repeat(indent);
    T::schema()
        .fields()
        .iter()
        .flat_map(|f| yaml_field(f.name(), f.data_type()))
        .map(|l| format!("{pad}{l}\n"))
        .collect()
}

fn yaml_dtype(dt: &DataType) -> Option<String> {
    Some(
        match dt {
            DataType::Utf8 => "string",
            DataType::Binary => "binary",
            DataType::Boolean => "bool",
            DataType::UInt8 => "uint8",
            DataType::UInt32 => "uint32",
            DataType::Int32 => "int32",
            DataType::Float32 => "float32",
            DataType::Struct(_) | DataType::List(_) | DataType::FixedSizeList(..) => return None,
            other => return Some(other.to_string().to_lowercase()),
        }
        .to_string(),
    )
}

fn yaml_field(name: &str, dt: &DataType) -> Vec<String> {
    let mut v = vec![format!("- name: {name}")];
    v.extend(yaml_body(name, dt).into_iter().map(|l| format!("  {l}")));
    v
}

// The mapping of one feature, simplified as `datasets` does: `list: <dtype>` for a list of
// values, the struct's fields directly under `list:` for a list of structs.
fn yaml_body(name: &str, dt: &DataType) -> Vec<String> {
    if name == "frames" {
        return vec!["list: image".into()];
    }
    if let Some(d) = yaml_dtype(dt) {
        return vec![format!("dtype: {d}")];
    }
    let fields = |fs: &Fields| -> Vec<String> {
        fs.iter()
            .flat_map(|f| yaml_field(f.name(), f.data_type()))
            .collect()
    };
    let list = |item: &DataType| -> Vec<String> {
        match (yaml_dtype(item), item) {
            (Some(d), _) => vec![format!("list: {d}")],
            (None, DataType::Struct(fs)) => std::iter::once("list:".to_string())
                .chain(fields(fs))
                .collect(),
            (None, other) => std::iter::once("list:".to_string())
                .chain(yaml_body("", other).into_iter().map(|l| format!("  {l}")))
                .collect(),
        }
    };
    match dt {
        DataType::Struct(fs) => std::iter::once("struct:".to_string())
            .chain(fields(fs))
            .collect(),
        DataType::List(item) => list(item.data_type()),
        DataType::FixedSizeList(item, n) => {
            let mut v = list(item.data_type());
            v.push(format!("length: {n}"));
            v
        }
        _ => unreachable!("yaml_dtype covers every other type"),
    }
}

/// The `evr` metadata value for a table.
pub fn evr_metadata<T: Table>() -> String {
    serde_json::json!({
        "schema_version": SCHEMA_VERSION,
        "table": T::NAME,
        "generator_version": crate::GENERATOR_VERSION,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_is_json_and_declares_images() {
        let v: serde_json::Value = serde_json::from_str(&hf_metadata::<EpisodeRecord>()).unwrap();
        let feats = &v["info"]["features"];
        assert_eq!(feats["frames"]["feature"]["_type"], "Image");
        assert_eq!(feats["frames"]["_type"], "Sequence");
        assert_eq!(feats["visible_box"]["feature"]["length"], 4);
        assert!(feats["poses"].is_array());
        assert_eq!(
            feats.as_object().unwrap().len(),
            EpisodeRecord::schema().fields().len()
        );
        let v: serde_json::Value = serde_json::from_str(&hf_metadata::<InstanceRecord>()).unwrap();
        assert_eq!(v["info"]["features"]["label"]["dtype"], "uint8");
        let e: serde_json::Value = serde_json::from_str(&evr_metadata::<InstanceRecord>()).unwrap();
        assert_eq!(e["schema_version"], SCHEMA_VERSION);
    }

    #[test]
    fn card_features_are_the_yaml_datasets_writes() {
        // As `datasets.Features._to_yaml_list` prints them (checked against datasets 5.2).
        let y = hf_yaml_features::<EpisodeRecord>(0);
        for part in [
            "- name: frames\n  list: image\n",
            "- name: poses\n  list:\n  - name: x\n    dtype: float32\n",
            "- name: visible_box\n  list:\n    list: float32\n    length: 4\n",
            "- name: actions\n  list: uint8\n",
            "- name: visible_mask\n  list:\n  - name: size\n    list: int32\n  - name: counts\n    dtype: string\n",
        ] {
            assert!(y.contains(part), "missing {part:?} in\n{y}");
        }
        let y = hf_yaml_features::<InstanceRecord>(2);
        assert!(y.contains("  - name: spawn_pose\n    struct:\n    - name: x\n"));
        assert!(y.contains("  - name: amodal_box\n    list: float32\n    length: 4\n"));
        assert_eq!(
            y.matches("- name: ").count(),
            InstanceRecord::schema().fields().len() + 3
        );
    }

    #[test]
    fn wrong_schema_is_an_error() {
        let b = InstanceRecord::to_batch(&[]).unwrap();
        assert!(EpisodeRecord::from_batch(&b).is_err());
        assert_eq!(InstanceRecord::from_batch(&b).unwrap(), vec![]);
    }
}
