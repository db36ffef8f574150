//! Table `views`: single frames of training houses with dense labels — the data of stage 0,
//! the backbone's pretraining (the project's stand-in for ImageNet). One row per view: the RGB
//! frame at the profile's camera (no border), the semantic class of every pixel
//! ([`crate::categories::DenseClass`]) and the metric depth, both as lossless PNGs, so every
//! image library (and `datasets`' `Image` feature) reads them.
use super::decode::{
    DecodeError, PoseCols, check_schema, child, child_nullable, col, derr, field, parse_split, s_at,
};
use super::encode::{batch, images_array, poses_array, strings};
use super::fields::{f, image_fields, pose_fields};
use super::{FrameImage, Table, TableKind};
use crate::categories::DenseClass;
use crate::error::{Error, Result};
use crate::pose::Pose;
use crate::profile::Split;
use crate::shards::codec;
use arrow_array::{Array, ArrayRef, BinaryArray, RecordBatch, StringArray, StructArray};
use arrow_schema::{DataType, Schema, SchemaRef};
use std::sync::{Arc, OnceLock};

/// One view of a house: a frame with its per-pixel labels.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewRecord {
    /// `house-NNNN/vNNNN`.
    pub view_id: String,
    /// The benchmark split of the house (always train: stage 0 never sees a val or test house).
    pub split: Split,
    /// `house-NNNN`.
    pub house_id: String,
    /// Where the camera stands.
    pub pose: Pose,
    /// The RGB frame (the profile's image format), camera width × height.
    pub image: FrameImage,
    /// 8-bit grey PNG: the [`DenseClass`] index of every pixel.
    pub labels: FrameImage,
    /// 16-bit grey PNG: millimetres along the view axis, 0 where nothing was hit.
    pub depth_mm: FrameImage,
}

/// A [`ViewRecord`]'s label and depth planes, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct DensePlanes {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Class index per pixel, row-major.
    pub labels: Vec<u8>,
    /// Millimetres per pixel, row-major.
    pub depth_mm: Vec<u16>,
}

impl DensePlanes {
    /// The two planes as the PNGs a [`ViewRecord`] stores.
    pub fn encode(&self) -> Result<(Vec<u8>, Vec<u8>)> {
        let n = self.width as usize * self.height as usize;
        if self.labels.len() != n || self.depth_mm.len() != n {
            return Err(Error::invalid(
                "dense planes",
                format!(
                    "{}x{} needs {n} pixels, got {} labels and {} depths",
                    self.width,
                    self.height,
                    self.labels.len(),
                    self.depth_mm.len()
                ),
            ));
        }
        let labels = codec::encode_png_grey8(&self.labels, self.width, self.height)?;
        let depth = codec::encode_png_grey16(&self.depth_mm, self.width, self.height)?;
        Ok((labels, depth))
    }

    /// Decodes a record's two PNGs; both must be `width × height` and every label a class.
    pub fn decode(r: &ViewRecord) -> Result<DensePlanes> {
        let (w, h, labels) = codec::decode_png_grey8(&r.labels.bytes)?;
        let (dw, dh, depth_mm) = codec::decode_png_grey16(&r.depth_mm.bytes)?;
        if (w, h) != (dw, dh) {
            return Err(Error::invalid(
                "views.depth_mm",
                format!("{dw}x{dh}, the labels are {w}x{h} ({})", r.view_id),
            ));
        }
        if let Some(bad) = labels.iter().find(|&&l| l as usize >= DenseClass::COUNT) {
            return Err(Error::invalid(
                "views.labels",
                format!(
                    "class {bad} in {} (there are {})",
                    r.view_id,
                    DenseClass::COUNT
                ),
            ));
        }
        Ok(DensePlanes {
            width: w,
            height: h,
            labels,
            depth_mm,
        })
    }
}

/// Reads one image per row of a `struct<bytes, path>` column.
struct ImageCol<'a> {
    name: &'static str,
    bytes: &'a BinaryArray,
    path: &'a StringArray,
}

impl<'a> ImageCol<'a> {
    fn new(b: &'a RecordBatch, name: &'static str) -> std::result::Result<Self, DecodeError> {
        let s = col::<StructArray>(b, name)?;
        Ok(ImageCol {
            name,
            bytes: child::<BinaryArray>(field(s, 0, name)?, name)?,
            path: child_nullable::<StringArray>(field(s, 1, name)?, name)?,
        })
    }

    fn get(&self, i: usize) -> std::result::Result<FrameImage, DecodeError> {
        if i >= self.bytes.len() || i >= self.path.len() || self.bytes.is_null(i) {
            return Err(derr(Some(i), format!("{} without bytes", self.name)));
        }
        Ok(FrameImage {
            bytes: self.bytes.value(i).to_vec(),
            path: (!self.path.is_null(i)).then(|| self.path.value(i).to_string()),
        })
    }
}

impl Table for ViewRecord {
    const KIND: TableKind = TableKind::Views;
    fn schema() -> SchemaRef {
        static S: OnceLock<SchemaRef> = OnceLock::new();
        S.get_or_init(|| {
            Arc::new(Schema::new(vec![
                f("view_id", DataType::Utf8),
                f("split", DataType::Utf8),
                f("house_id", DataType::Utf8),
                f("pose", DataType::Struct(pose_fields())),
                f("image", DataType::Struct(image_fields())),
                f("labels", DataType::Struct(image_fields())),
                f("depth_mm", DataType::Struct(image_fields())),
            ]))
        })
        .clone()
    }

    fn to_batch(rows: &[Self]) -> Result<RecordBatch> {
        let cols: Vec<ArrayRef> = vec![
            strings(rows.iter().map(|r| r.view_id.as_str())),
            strings(rows.iter().map(|r| r.split.name())),
            strings(rows.iter().map(|r| r.house_id.as_str())),
            Arc::new(poses_array(rows.iter().map(|r| &r.pose))?),
            Arc::new(images_array(rows.iter().map(|r| &r.image))?),
            Arc::new(images_array(rows.iter().map(|r| &r.labels))?),
            Arc::new(images_array(rows.iter().map(|r| &r.depth_mm))?),
        ];
        batch(Self::schema(), cols)
    }

    fn from_batch(b: &RecordBatch) -> std::result::Result<Vec<Self>, DecodeError> {
        check_schema::<Self>(b)?;
        let ids = col::<StringArray>(b, "view_id")?;
        let split = col::<StringArray>(b, "split")?;
        let house = col::<StringArray>(b, "house_id")?;
        let poses = PoseCols::new(col::<StructArray>(b, "pose")?)?;
        let image = ImageCol::new(b, "image")?;
        let labels = ImageCol::new(b, "labels")?;
        let depth = ImageCol::new(b, "depth_mm")?;
        (0..b.num_rows())
            .map(|i| {
                Ok(ViewRecord {
                    view_id: s_at(ids, i)?.to_string(),
                    split: parse_split(s_at(split, i)?, i)?,
                    house_id: s_at(house, i)?.to_string(),
                    pose: poses.get(i)?,
                    image: image.get(i)?,
                    labels: labels.get(i)?,
                    depth_mm: depth.get(i)?,
                })
            })
            .collect()
    }

    fn split(&self) -> Split {
        self.split
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(k: u32) -> ViewRecord {
        let planes = DensePlanes {
            width: 5,
            height: 3,
            labels: (0..15)
                .map(|i| (i % DenseClass::COUNT as u32) as u8)
                .collect(),
            depth_mm: (0..15).map(|i| (i * 1000 + k) as u16).collect(),
        };
        let (labels, depth) = planes.encode().unwrap();
        let rgb = vec![k as u8; 15 * 3];
        ViewRecord {
            view_id: format!("house-0001/v{k:04}"),
            split: Split::Train,
            house_id: "house-0001".into(),
            pose: Pose {
                x: 1.0 + k as f32,
                z: 2.5,
                yaw_deg: 90.0,
            },
            image: FrameImage {
                bytes: codec::encode_png(&rgb, 5, 3).unwrap(),
                path: Some(format!("house-0001/v{k:04}.png")),
            },
            labels: FrameImage {
                bytes: labels,
                path: None,
            },
            depth_mm: FrameImage {
                bytes: depth,
                path: None,
            },
        }
    }

    #[test]
    fn records_and_planes_round_trip() {
        let rows: Vec<_> = (0..3).map(rec).collect();
        let b = ViewRecord::to_batch(&rows).unwrap();
        assert_eq!(ViewRecord::from_batch(&b).unwrap(), rows);
        let p = DensePlanes::decode(&rows[2]).unwrap();
        assert_eq!((p.width, p.height), (5, 3));
        assert_eq!(p.depth_mm[14], 14_002);
        assert_eq!((p.labels[0], p.labels[14]), (0, 14));
    }

    #[test]
    fn a_label_out_of_range_and_mismatched_planes_are_named() {
        let mut r = rec(0);
        r.labels.bytes = codec::encode_png_grey8(&[DenseClass::COUNT as u8; 15], 5, 3).unwrap();
        let e = DensePlanes::decode(&r).unwrap_err().to_string();
        assert!(
            e.contains("views.labels") && e.contains("house-0001/v0000"),
            "{e}"
        );
        let mut r = rec(0);
        r.depth_mm.bytes = codec::encode_png_grey16(&[0; 12], 4, 3).unwrap();
        let e = DensePlanes::decode(&r).unwrap_err().to_string();
        assert!(e.contains("views.depth_mm"), "{e}");
    }
}
