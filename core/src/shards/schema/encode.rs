//! Records' values → Arrow arrays: the builders the `to_batch` codecs assemble their columns
//! from, each typed by `fields`.
use super::FrameImage;
use super::fields::image_fields;
use super::fields::{box_type, item_field, list_of, pose_fields, rle_fields};
use crate::bbox::PixelBox;
use crate::error::{Error, Result};
use crate::pose::Pose;
use crate::shards::rle::Rle;
use arrow_array::{
    ArrayRef, BinaryArray, FixedSizeListArray, Float32Array, Int32Array, ListArray, RecordBatch,
    StringArray, StructArray,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, SchemaRef};
use std::sync::Arc;

/// An Arrow error as the crate's error.
pub(super) fn arrow_err(e: arrow_schema::ArrowError) -> Error {
    Error::invalid("record batch", e.to_string())
}

/// A string column.
pub(super) fn strings<'a>(it: impl Iterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(it))
}

/// The record batch of `cols` under `schema`.
pub(super) fn batch(schema: SchemaRef, cols: Vec<ArrayRef>) -> Result<RecordBatch> {
    RecordBatch::try_new(schema, cols).map_err(arrow_err)
}

/// A list column of type `dt`: row r holds the next `lengths[r]` items of `values`.
pub(super) fn list_array(
    dt: &DataType,
    lengths: impl Iterator<Item = usize>,
    values: ArrayRef,
) -> Result<ListArray> {
    let offsets = OffsetBuffer::<i32>::from_lengths(lengths);
    ListArray::try_new(item_field(dt), offsets, values, None).map_err(arrow_err)
}

/// One pose per item.
pub(super) fn poses_array<'a>(it: impl Iterator<Item = &'a Pose> + Clone) -> Result<StructArray> {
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

/// One box per item.
pub(super) fn boxes_array<'a>(
    it: impl Iterator<Item = &'a PixelBox>,
) -> Result<FixedSizeListArray> {
    let values = Float32Array::from_iter_values(it.flat_map(|b| b.to_array()));
    FixedSizeListArray::try_new(item_field(&box_type()), 4, Arc::new(values), None)
        .map_err(arrow_err)
}

/// One RLE per item.
pub(super) fn rles_array<'a>(it: impl Iterator<Item = &'a Rle> + Clone) -> Result<StructArray> {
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

/// Images as a `struct<bytes, path>` array, one per item (the views' image columns, the
/// episodes' frames flattened).
pub(super) fn images_array<'a>(
    it: impl Iterator<Item = &'a FrameImage> + Clone,
) -> Result<StructArray> {
    StructArray::try_new(
        image_fields(),
        vec![
            Arc::new(BinaryArray::from_iter_values(
                it.clone().map(|f| f.bytes.as_slice()),
            )),
            Arc::new(StringArray::from_iter(it.map(|f| f.path.as_deref()))),
        ],
        None,
    )
    .map_err(arrow_err)
}
