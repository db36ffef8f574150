//! Arrow arrays → values for the `from_batch` codecs: every column looked up by name, checked
//! for length, type and nulls, and every element access bounds-checked, so a corrupt file is a
//! [`DecodeError`] naming the row, never a panic.
use super::{SCHEMA_VERSION, Table};
use crate::bbox::PixelBox;
use crate::pose::Pose;
use crate::profile::Split;
use crate::shards::rle::Rle;
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Int32Array, ListArray, RecordBatch,
    StringArray, StructArray,
};
use std::ops::Range;

/// A decoding failure inside a record batch, at a row of the batch when known.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeError {
    /// Row within the batch.
    pub row: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// A [`DecodeError`] at `row`.
pub(super) fn derr(row: Option<usize>, message: impl Into<String>) -> DecodeError {
    DecodeError {
        row,
        message: message.into(),
    }
}

/// The batch's columns are exactly `T`'s (names, types, order).
pub(super) fn check_schema<T: Table>(b: &RecordBatch) -> std::result::Result<(), DecodeError> {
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

/// The batch's column `name` as `A`, of the batch's length and without nulls.
pub(super) fn col<'a, A: Array + 'static>(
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

/// A child array (a list's values, a struct's field) as `A`, without nulls.
pub(super) fn child<'a, A: Array + 'static>(
    a: &'a ArrayRef,
    name: &str,
) -> std::result::Result<&'a A, DecodeError> {
    if a.logical_null_count() > 0 {
        return Err(derr(None, format!("column {name} holds nulls")));
    }
    child_nullable(a, name)
}

/// A child array as `A`, nulls allowed (only `frames.path` may hold them).
pub(super) fn child_nullable<'a, A: Array + 'static>(
    a: &'a ArrayRef,
    name: &str,
) -> std::result::Result<&'a A, DecodeError> {
    a.as_any()
        .downcast_ref::<A>()
        .ok_or_else(|| derr(None, format!("column {name} has the wrong type")))
}

/// Field `i` of a struct array, `name` naming it in the error.
pub(super) fn field<'a>(
    s: &'a StructArray,
    i: usize,
    name: &str,
) -> std::result::Result<&'a ArrayRef, DecodeError> {
    s.columns()
        .get(i)
        .ok_or_else(|| derr(None, format!("missing field {name}")))
}

/// String `i`.
pub(super) fn s_at(a: &StringArray, i: usize) -> std::result::Result<&str, DecodeError> {
    if i >= a.len() || a.is_null(i) {
        return Err(derr(Some(i), "missing string"));
    }
    Ok(a.value(i))
}

/// Primitive value `i`.
pub(super) fn p_at<T: arrow_array::types::ArrowPrimitiveType>(
    a: &arrow_array::PrimitiveArray<T>,
    i: usize,
) -> std::result::Result<T::Native, DecodeError> {
    a.values()
        .get(i)
        .copied()
        .ok_or_else(|| derr(Some(i), "value out of bounds"))
}

/// The items `r` of a list's values, for row `row`.
pub(super) fn slice<T>(
    v: &[T],
    r: Range<usize>,
    row: usize,
) -> std::result::Result<&[T], DecodeError> {
    v.get(r)
        .ok_or_else(|| derr(Some(row), "list out of bounds"))
}

/// Which of a list's values row `i` holds.
pub(super) fn list_range(
    l: &ListArray,
    i: usize,
) -> std::result::Result<Range<usize>, DecodeError> {
    let o = l.value_offsets();
    match (o.get(i), o.get(i + 1)) {
        (Some(&a), Some(&b)) if 0 <= a && a <= b => Ok(a as usize..b as usize),
        _ => Err(derr(Some(i), "bad list offsets")),
    }
}

/// The items of row `row`'s list in `l`, item `j` of the list's values read by `get(j)`.
pub(super) fn list_items<T>(
    l: &ListArray,
    row: usize,
    get: impl Fn(usize) -> std::result::Result<T, DecodeError>,
) -> std::result::Result<Vec<T>, DecodeError> {
    list_range(l, row)?.map(get).collect()
}

/// A split by name, at row `i`.
pub(super) fn parse_split(s: &str, i: usize) -> std::result::Result<Split, DecodeError> {
    Split::from_name(s).ok_or_else(|| derr(Some(i), format!("unknown split {s:?}")))
}

/// A pose column's three float arrays.
pub(super) struct PoseCols<'a>(&'a Float32Array, &'a Float32Array, &'a Float32Array);
impl<'a> PoseCols<'a> {
    /// The fields of a pose struct array.
    pub(super) fn new(s: &'a StructArray) -> std::result::Result<Self, DecodeError> {
        Ok(PoseCols(
            child(field(s, 0, "x")?, "x")?,
            child(field(s, 1, "z")?, "z")?,
            child(field(s, 2, "yaw_deg")?, "yaw_deg")?,
        ))
    }
    /// The pose of row `i` (a column of one pose per row).
    pub(super) fn get(&self, i: usize) -> std::result::Result<Pose, DecodeError> {
        self.get_child(i, i)
    }
    /// Pose `j` of the values of a list of poses, for row `row`.
    pub(super) fn get_child(&self, j: usize, row: usize) -> std::result::Result<Pose, DecodeError> {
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

/// A box column's floats, four per box.
pub(super) struct BoxCol<'a>(&'a [f32]);
impl<'a> BoxCol<'a> {
    /// The floats of a box array.
    pub(super) fn new(a: &'a FixedSizeListArray) -> std::result::Result<Self, DecodeError> {
        if a.value_length() != 4 {
            return Err(derr(None, "box is not 4 floats"));
        }
        let v: &Float32Array = child(a.values(), "box")?;
        Ok(BoxCol(v.values()))
    }
    /// The box of row `i` (a column of one box per row).
    pub(super) fn get(&self, i: usize) -> std::result::Result<PixelBox, DecodeError> {
        self.get_child(i, i)
    }
    /// Box `j` of the values of a list of boxes, for row `row`.
    pub(super) fn get_child(
        &self,
        j: usize,
        row: usize,
    ) -> std::result::Result<PixelBox, DecodeError> {
        let s = self
            .0
            .get(j * 4..j * 4 + 4)
            .ok_or_else(|| derr(Some(row), "box out of bounds"))?;
        Ok(PixelBox::new(s[0], s[1], s[2], s[3]))
    }
}

/// An RLE column's sizes and counts.
pub(super) struct RleCol<'a> {
    sizes: &'a ListArray,
    size_v: &'a Int32Array,
    counts: &'a StringArray,
}
impl<'a> RleCol<'a> {
    /// The fields of an RLE struct array.
    pub(super) fn new(s: &'a StructArray) -> std::result::Result<Self, DecodeError> {
        let sizes: &ListArray = child(field(s, 0, "size")?, "size")?;
        Ok(RleCol {
            sizes,
            size_v: child(sizes.values(), "size")?,
            counts: child(field(s, 1, "counts")?, "counts")?,
        })
    }
    /// RLE `j` of the column (or of a list's values), for row `row`.
    pub(super) fn get(&self, j: usize, row: usize) -> std::result::Result<Rle, DecodeError> {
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

#[cfg(test)]
mod tests {
    use super::super::{EpisodeRecord, InstanceRecord};
    use super::*;

    #[test]
    fn wrong_schema_is_an_error() {
        let b = InstanceRecord::to_batch(&[]).unwrap();
        assert!(EpisodeRecord::from_batch(&b).is_err());
        assert_eq!(InstanceRecord::from_batch(&b).unwrap(), vec![]);
    }
}
