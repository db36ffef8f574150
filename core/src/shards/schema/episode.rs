//! Table `episodes`: one row per (instance, path) — the T + 1 frames along the path with the
//! agent's poses and actions and the target's masks, boxes and visibility at every frame — and
//! [`EpisodeKey`], the few columns a loader indexes episodes by.
use super::decode::{
    BoxCol, DecodeError, PoseCols, RleCol, check_schema, child, child_nullable, col, derr, field,
    list_items, list_range, p_at, parse_split, s_at, slice,
};
use super::encode::{
    batch, boxes_array, images_array, list_array, poses_array, rles_array, strings,
};
use super::fields::{box_type, f, image_fields, list_of, pose_fields, rle_fields};
use super::{PathKind, PixelBox, Table, TableKind};
use crate::error::{Error, Result};
use crate::pose::Pose;
use crate::profile::Split;
use crate::shards::rle::Rle;
use arrow_array::{
    Array, ArrayRef, BinaryArray, BooleanArray, FixedSizeListArray, Float32Array, ListArray,
    RecordBatch, StringArray, StructArray, UInt8Array, UInt32Array,
};
use arrow_schema::{DataType, Schema, SchemaRef};
use std::sync::{Arc, OnceLock};

/// One encoded frame in the Hugging Face `Image` layout `struct<bytes, path>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameImage {
    /// Encoded JPEG or PNG bytes.
    pub bytes: Vec<u8>,
    /// Informational file name (e.g. `…/shortest-0/03.jpg`); null allowed.
    pub path: Option<String>,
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
        let mut cols = identity_columns(rows);
        cols.extend(path_columns(rows)?);
        cols.extend(target_columns(rows)?);
        batch(Self::schema(), cols)
    }

    fn from_batch(b: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError> {
        check_schema::<Self>(b)?;
        let cols = EpisodeColumns::new(b)?;
        (0..b.num_rows()).map(|i| cols.row(i)).collect()
    }

    fn split(&self) -> Split {
        self.split
    }
}

// ---------------------------------------------------------------------------------------------
// Writing: the columns in schema order, in three groups.

/// Which episode a row is: `episode_id` … `path_index`.
fn identity_columns(rows: &[EpisodeRecord]) -> Vec<ArrayRef> {
    vec![
        strings(rows.iter().map(|r| r.episode_id.as_str())),
        strings(rows.iter().map(|r| r.instance_id.as_str())),
        strings(rows.iter().map(|r| r.split.name())),
        strings(rows.iter().map(|r| r.house_id.as_str())),
        strings(rows.iter().map(|r| r.path_kind.name())),
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.path_index),
        )),
    ]
}

/// What the agent saw and did along the path: `frames` … `distance_m`.
fn path_columns(rows: &[EpisodeRecord]) -> Result<Vec<ArrayRef>> {
    Ok(vec![
        list_column(
            "frames",
            rows.iter().map(|r| r.frames.len()),
            Arc::new(images_array(rows.iter().flat_map(|r| r.frames.iter()))?),
        )?,
        list_column(
            "poses",
            rows.iter().map(|r| r.poses.len()),
            Arc::new(poses_array(rows.iter().flat_map(|r| r.poses.iter()))?),
        )?,
        list_column(
            "actions",
            rows.iter().map(|r| r.actions.len()),
            Arc::new(UInt8Array::from_iter_values(
                rows.iter().flat_map(|r| r.actions.iter().copied()),
            )),
        )?,
        list_column(
            "collided",
            rows.iter().map(|r| r.collided.len()),
            Arc::new(BooleanArray::from(
                rows.iter()
                    .flat_map(|r| r.collided.iter().copied())
                    .collect::<Vec<bool>>(),
            )),
        )?,
        list_column(
            "distance_m",
            rows.iter().map(|r| r.distance_m.len()),
            Arc::new(Float32Array::from_iter_values(
                rows.iter().flat_map(|r| r.distance_m.iter().copied()),
            )),
        )?,
    ])
}

/// The target in every frame: `visible_mask` … `visibility`.
fn target_columns(rows: &[EpisodeRecord]) -> Result<Vec<ArrayRef>> {
    Ok(vec![
        list_column(
            "visible_mask",
            rows.iter().map(|r| r.visible_mask.len()),
            Arc::new(rles_array(rows.iter().flat_map(|r| r.visible_mask.iter()))?),
        )?,
        list_column(
            "amodal_mask",
            rows.iter().map(|r| r.amodal_mask.len()),
            Arc::new(rles_array(rows.iter().flat_map(|r| r.amodal_mask.iter()))?),
        )?,
        list_column(
            "visible_box",
            rows.iter().map(|r| r.visible_box.len()),
            Arc::new(boxes_array(rows.iter().flat_map(|r| r.visible_box.iter()))?),
        )?,
        list_column(
            "amodal_box",
            rows.iter().map(|r| r.amodal_box.len()),
            Arc::new(boxes_array(rows.iter().flat_map(|r| r.amodal_box.iter()))?),
        )?,
        list_column(
            "visibility",
            rows.iter().map(|r| r.visibility.len()),
            Arc::new(Float32Array::from_iter_values(
                rows.iter().flat_map(|r| r.visibility.iter().copied()),
            )),
        )?,
    ])
}

/// The list column `name`, typed as the schema declares it: row r holds the next `lengths[r]`
/// items of `values`.
fn list_column(
    name: &str,
    lengths: impl Iterator<Item = usize>,
    values: ArrayRef,
) -> Result<ArrayRef> {
    let schema = EpisodeRecord::schema();
    let dt = schema
        .field_with_name(name)
        .map_err(|e| Error::invalid("schema", e.to_string()))?
        .data_type();
    Ok(Arc::new(list_array(dt, lengths, values)?))
}

// ---------------------------------------------------------------------------------------------
// Reading

/// The checked columns of an episodes batch, read once; [`EpisodeColumns::row`] then decodes a
/// row from them.
struct EpisodeColumns<'a> {
    ids: &'a StringArray,
    inst: &'a StringArray,
    split: &'a StringArray,
    house: &'a StringArray,
    kind: &'a StringArray,
    pidx: &'a UInt32Array,
    frames: &'a ListArray,
    f_bytes: &'a BinaryArray,
    f_path: &'a StringArray,
    poses: &'a ListArray,
    pose_cols: PoseCols<'a>,
    actions: &'a ListArray,
    actions_v: &'a UInt8Array,
    collided: &'a ListArray,
    collided_v: &'a BooleanArray,
    dist: &'a ListArray,
    dist_v: &'a Float32Array,
    vmask: &'a ListArray,
    vmask_c: RleCol<'a>,
    amask: &'a ListArray,
    amask_c: RleCol<'a>,
    vbox: &'a ListArray,
    vbox_c: BoxCol<'a>,
    abox: &'a ListArray,
    abox_c: BoxCol<'a>,
    vis: &'a ListArray,
    vis_v: &'a Float32Array,
}

impl<'a> EpisodeColumns<'a> {
    /// Every column of `b`, in schema order (so a batch with several faults names the first).
    fn new(b: &'a RecordBatch) -> std::result::Result<Self, DecodeError> {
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
        Ok(EpisodeColumns {
            ids,
            inst,
            split,
            house,
            kind,
            pidx,
            frames,
            f_bytes,
            f_path,
            poses,
            pose_cols,
            actions,
            actions_v,
            collided,
            collided_v,
            dist,
            dist_v,
            vmask,
            vmask_c,
            amask,
            amask_c,
            vbox,
            vbox_c,
            abox,
            abox_c,
            vis,
            vis_v,
        })
    }

    /// Row `i`, every list and element access checked.
    fn row(&self, i: usize) -> std::result::Result<EpisodeRecord, DecodeError> {
        let r = Some(i);
        let frames = self.frames(i)?;
        let poses = list_items(self.poses, i, |j| self.pose_cols.get_child(j, i))?;
        let visible_mask = list_items(self.vmask, i, |j| self.vmask_c.get(j, i))?;
        let amodal_mask = list_items(self.amask, i, |j| self.amask_c.get(j, i))?;
        let visible_box = list_items(self.vbox, i, |j| self.vbox_c.get_child(j, i))?;
        let amodal_box = list_items(self.abox, i, |j| self.abox_c.get_child(j, i))?;
        let cr = list_range(self.collided, i)?;
        if cr.end > self.collided_v.len() {
            return Err(derr(r, "collided list out of bounds"));
        }
        Ok(EpisodeRecord {
            episode_id: s_at(self.ids, i)?.to_string(),
            instance_id: s_at(self.inst, i)?.to_string(),
            split: parse_split(s_at(self.split, i)?, i)?,
            house_id: s_at(self.house, i)?.to_string(),
            path_kind: PathKind::from_name(s_at(self.kind, i)?)
                .ok_or_else(|| derr(r, "unknown path_kind"))?,
            path_index: p_at(self.pidx, i)?,
            frames,
            poses,
            actions: slice(self.actions_v.values(), list_range(self.actions, i)?, i)?.to_vec(),
            collided: cr.map(|j| self.collided_v.value(j)).collect(),
            distance_m: slice(self.dist_v.values(), list_range(self.dist, i)?, i)?.to_vec(),
            visible_mask,
            amodal_mask,
            visible_box,
            amodal_box,
            visibility: slice(self.vis_v.values(), list_range(self.vis, i)?, i)?.to_vec(),
        })
    }

    /// Row `i`'s frames; only a frame's path may be null.
    fn frames(&self, i: usize) -> std::result::Result<Vec<FrameImage>, DecodeError> {
        list_items(self.frames, i, |j| {
            if j >= self.f_bytes.len() || j >= self.f_path.len() || self.f_bytes.is_null(j) {
                return Err(derr(Some(i), "frame without bytes"));
            }
            Ok(FrameImage {
                bytes: self.f_bytes.value(j).to_vec(),
                path: (!self.f_path.is_null(j)).then(|| self.f_path.value(j).to_string()),
            })
        })
    }
}
