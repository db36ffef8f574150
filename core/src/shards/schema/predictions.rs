//! Table `predictions`: what a perception model says about the first frame's target after
//! each step of an episode — the trainer's output and the evaluator's only input from it.
use super::decode::{
    BoxCol, DecodeError, RleCol, check_schema, child, col, derr, list_range, p_at, parse_split,
    s_at, slice,
};
use super::encode::{batch, boxes_array, list_array, rles_array, strings};
use super::fields::{box_type, f, list_of, rle_fields};
use super::{PathKind, PixelBox, Table, TableKind};
use crate::categories::Category;
use crate::error::Result;
use crate::profile::Split;
use crate::shards::rle::Rle;
use arrow_array::{
    ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, ListArray, RecordBatch, StringArray,
    StructArray, UInt32Array,
};
use arrow_schema::{DataType, Schema, SchemaRef};
use std::sync::{Arc, OnceLock};

/// One prediction: instance × path × step.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionRecord {
    /// The instance (row of `instances`).
    pub instance_id: String,
    /// Split.
    pub split: Split,
    /// Kind of the path the model saw.
    pub path_kind: PathKind,
    /// k among paths of that kind.
    pub path_index: u32,
    /// Whether the model saw frame 0 repeated instead of the path's frames (the PP* view).
    pub replicated: bool,
    /// Step t: the prediction after frames 0…t.
    pub step: u32,
    /// Class probabilities in label order (`Category::ALL`).
    pub class_probs: Vec<f32>,
    /// Amodal box, image pixel coordinates (may leave the image).
    pub amodal_box: PixelBox,
    /// Amodal mask (probabilities ≥ 0.5) as COCO RLE on the canvas.
    pub amodal_mask: Rle,
}

impl Table for PredictionRecord {
    const KIND: TableKind = TableKind::Predictions;
    fn schema() -> SchemaRef {
        static S: OnceLock<SchemaRef> = OnceLock::new();
        S.get_or_init(|| {
            Arc::new(Schema::new(vec![
                f("instance_id", DataType::Utf8),
                f("split", DataType::Utf8),
                f("path_kind", DataType::Utf8),
                f("path_index", DataType::UInt32),
                f("replicated", DataType::Boolean),
                f("step", DataType::UInt32),
                f("class_probs", list_of(DataType::Float32)),
                f("amodal_box", box_type()),
                f("amodal_mask", DataType::Struct(rle_fields())),
            ]))
        })
        .clone()
    }

    fn to_batch(rows: &[Self]) -> Result<RecordBatch> {
        let sch = Self::schema();
        let cols: Vec<ArrayRef> = vec![
            strings(rows.iter().map(|r| r.instance_id.as_str())),
            strings(rows.iter().map(|r| r.split.name())),
            strings(rows.iter().map(|r| r.path_kind.name())),
            Arc::new(UInt32Array::from_iter_values(
                rows.iter().map(|r| r.path_index),
            )),
            Arc::new(BooleanArray::from(
                rows.iter().map(|r| r.replicated).collect::<Vec<bool>>(),
            )),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.step))),
            Arc::new(list_array(
                &list_of(DataType::Float32),
                rows.iter().map(|r| r.class_probs.len()),
                Arc::new(Float32Array::from_iter_values(
                    rows.iter().flat_map(|r| r.class_probs.iter().copied()),
                )),
            )?),
            Arc::new(boxes_array(rows.iter().map(|r| &r.amodal_box))?),
            Arc::new(rles_array(rows.iter().map(|r| &r.amodal_mask))?),
        ];
        batch(sch, cols)
    }

    fn from_batch(b: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError> {
        check_schema::<Self>(b)?;
        let inst = col::<StringArray>(b, "instance_id")?;
        let split = col::<StringArray>(b, "split")?;
        let kind = col::<StringArray>(b, "path_kind")?;
        let pidx = col::<UInt32Array>(b, "path_index")?;
        let rep = col::<BooleanArray>(b, "replicated")?;
        let step = col::<UInt32Array>(b, "step")?;
        let probs = col::<ListArray>(b, "class_probs")?;
        let probs_v = child::<Float32Array>(probs.values(), "class_probs")?;
        let boxes = BoxCol::new(col::<FixedSizeListArray>(b, "amodal_box")?)?;
        let masks = RleCol::new(col::<StructArray>(b, "amodal_mask")?)?;
        let mut out = Vec::with_capacity(b.num_rows());
        for i in 0..b.num_rows() {
            let r = Some(i);
            let p = slice(probs_v.values(), list_range(probs, i)?, i)?;
            if p.len() != Category::COUNT {
                return Err(derr(
                    r,
                    format!("{} class probabilities, want {}", p.len(), Category::COUNT),
                ));
            }
            if i >= rep.len() {
                return Err(derr(r, "replicated out of bounds"));
            }
            out.push(PredictionRecord {
                instance_id: s_at(inst, i)?.to_string(),
                split: parse_split(s_at(split, i)?, i)?,
                path_kind: PathKind::from_name(s_at(kind, i)?)
                    .ok_or_else(|| derr(r, "unknown path_kind"))?,
                path_index: p_at(pidx, i)?,
                replicated: rep.value(i),
                step: p_at(step, i)?,
                class_probs: p.to_vec(),
                amodal_box: boxes.get(i)?,
                amodal_mask: masks.get(i, i)?,
            });
        }
        Ok(out)
    }

    fn split(&self) -> Split {
        self.split
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(step: u32) -> PredictionRecord {
        PredictionRecord {
            instance_id: "test/house-0001/bed/00".into(),
            split: Split::Test,
            path_kind: PathKind::Shortest,
            path_index: 0,
            replicated: step % 2 == 0,
            step,
            class_probs: vec![0.125; Category::COUNT],
            amodal_box: PixelBox::new(-3.0, 1.0, 40.5, 30.0),
            amodal_mask: Rle {
                size: [4, 5],
                counts: "52".into(),
            },
        }
    }

    #[test]
    fn records_round_trip_and_wrong_lengths_are_named() {
        let rows: Vec<_> = (0..3).map(rec).collect();
        let b = PredictionRecord::to_batch(&rows).unwrap();
        assert_eq!(PredictionRecord::from_batch(&b).unwrap(), rows);
        let mut bad = rows.clone();
        bad[1].class_probs.pop();
        let b = PredictionRecord::to_batch(&bad).unwrap();
        let e = PredictionRecord::from_batch(&b).unwrap_err();
        assert_eq!(e.row, Some(1));
        assert!(e.message.contains("class probabilities"), "{}", e.message);
    }
}
