//! The Arrow fields and data types the table schemas are built from, shared by the schemas
//! (`Table::schema`) and the array builders of `encode`, so a column is written with exactly
//! the type its schema declares.
use arrow_schema::{DataType, Field, FieldRef, Fields};
use std::sync::Arc;

// Every field is declared nullable (as pyarrow and `datasets` do): `datasets` applies the
// `huggingface` features only to columns whose Arrow field equals the one it derives, and it
// derives nullable fields. Nulls are still rejected on reading (except `frames.path`).
/// A nullable field.
pub(super) fn f(name: &str, dt: DataType) -> Field {
    Field::new(name, dt, true)
}

/// A list of nullable `item`s.
pub(super) fn list_of(item: DataType) -> DataType {
    DataType::List(Arc::new(Field::new("item", item, true)))
}

/// A pixel box: four f32, `[x0, y0, x1, y1]`.
pub(super) fn box_type() -> DataType {
    DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float32, true)), 4)
}

/// A pose: `struct<x, z, yaw_deg>`.
pub(super) fn pose_fields() -> Fields {
    Fields::from(vec![
        f("x", DataType::Float32),
        f("z", DataType::Float32),
        f("yaw_deg", DataType::Float32),
    ])
}

/// An image in the Hugging Face `Image` layout: `struct<bytes, path>`.
pub(super) fn image_fields() -> Fields {
    Fields::from(vec![
        Field::new("bytes", DataType::Binary, true),
        Field::new("path", DataType::Utf8, true),
    ])
}

/// A COCO RLE: `struct<size: [h, w], counts>`.
pub(super) fn rle_fields() -> Fields {
    Fields::from(vec![
        f("size", list_of(DataType::Int32)),
        f("counts", DataType::Utf8),
    ])
}

/// The item field of a list type (a new nullable `item` for any other type).
pub(super) fn item_field(dt: &DataType) -> FieldRef {
    match dt {
        DataType::List(f) | DataType::FixedSizeList(f, _) => f.clone(),
        _ => Arc::new(Field::new("item", dt.clone(), true)),
    }
}
