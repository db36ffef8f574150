//! A predictions table (`evr predict`'s output) against the dataset's ground truth: one
//! [`Scores`] per (instance, path, step). The truth of every prediction is frame 0's target
//! (spec §8), read from frame 0 of the instance's shortest-path episode 0 by column projection
//! (only the two mask columns, never the frames).
use crate::error::{Error, Result};
use crate::metrics::{Prediction, Scores, Truth, score};
use arrow_array::{Array, ListArray, RecordBatch, StringArray, StructArray};
use evr_core::bbox::PixelBox;
use evr_core::canvas::Canvas;
use evr_core::categories::Category;
use evr_core::mask::Mask;
use evr_core::profile::Split;
use evr_core::shards::{
    Difficulty, EpisodeRecord, InstanceRecord, Manifest, PathKind, PredictionRecord, Rle,
    ShardReader, TableKind,
};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Ground truth of one instance: what the instance table says, and frame 0's masks.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceTruth {
    /// Target category.
    pub category: Category,
    /// Easy or hard.
    pub difficulty: Difficulty,
    /// Random paths stored for the instance (an RP row must predict each).
    pub random_paths: u32,
    /// Amodal box of frame 0, image coordinates.
    pub amodal_box: PixelBox,
    /// Amodal mask of frame 0 on the canvas.
    pub amodal_mask: Rle,
    /// Visible mask of frame 0 on the image.
    pub visible_mask: Rle,
}

/// The ground truth of one split of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitTruth {
    /// The dataset directory (named in errors).
    pub dir: PathBuf,
    /// The split.
    pub split: Split,
    /// Image size and canvas border.
    pub canvas: Canvas,
    /// Every instance of the split, by id.
    pub instances: BTreeMap<String, InstanceTruth>,
}

/// One scored prediction: an episode of an instance at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoredStep {
    /// The instance.
    pub instance_id: String,
    /// Path kind the model saw.
    pub path_kind: PathKind,
    /// k among paths of that kind.
    pub path_index: u32,
    /// Step t.
    pub step: u32,
    /// The most probable category after step t.
    pub predicted: Category,
    /// The metrics of the prediction after step t.
    pub scores: Scores,
}

/// The episode mask columns read for the truth.
const MASK_COLUMNS: [&str; 2] = ["visible_mask", "amodal_mask"];

/// Reads the ground truth of `split` from the dataset in `dir` (described by `manifest`).
pub fn load_truth(dir: &Path, manifest: &Manifest, split: Split) -> Result<SplitTruth> {
    let terr = |message: String| Error::Truth {
        path: dir.to_path_buf(),
        message,
    };
    let rows: BTreeMap<String, InstanceRecord> = manifest
        .read_instances(dir, split)?
        .into_iter()
        .map(|r| (r.instance_id.clone(), r))
        .collect();
    let mut masks: BTreeMap<String, (Rle, Rle)> = BTreeMap::new();
    for f in manifest.files_of(TableKind::Episodes, split) {
        let path = f.verified(dir)?;
        let reader = ShardReader::<EpisodeRecord>::open(&path)?;
        for g in 0..reader.info().row_groups {
            let keys = reader.read_keys(g)?;
            let wanted: BTreeSet<usize> = (0..keys.len())
                .filter(|&i| keys[i].path_kind == PathKind::Shortest && keys[i].path_index == 0)
                .collect();
            if wanted.is_empty() {
                continue;
            }
            let mut base = 0;
            for batch in reader.read_group_columns(g, &MASK_COLUMNS)? {
                let visible = frame0_rles(&batch, "visible_mask");
                let amodal = frame0_rles(&batch, "amodal_mask");
                let (visible, amodal) = match (visible, amodal) {
                    (Ok(v), Ok(a)) => (v, a),
                    (Err(m), _) | (_, Err(m)) => {
                        return Err(Error::Core(evr_core::Error::shard(
                            &path,
                            None,
                            format!("row group {g}: {m}"),
                        )));
                    }
                };
                for (i, (v, a)) in visible.into_iter().zip(amodal).enumerate() {
                    if !wanted.contains(&(base + i)) {
                        continue;
                    }
                    let id = &keys[base + i].instance_id;
                    let (Some(v), Some(a)) = (v, a) else {
                        return Err(terr(format!("{}: episode of {id} has no frames", f.name)));
                    };
                    masks.insert(id.clone(), (v, a));
                }
                base += batch.num_rows();
            }
        }
    }
    let mut instances = BTreeMap::new();
    for (id, r) in rows {
        let Some((visible_mask, amodal_mask)) = masks.remove(&id) else {
            return Err(terr(format!(
                "instance {id} has no shortest-path episode 0"
            )));
        };
        instances.insert(
            id,
            InstanceTruth {
                category: r.category,
                difficulty: r.difficulty,
                random_paths: r.random_paths,
                amodal_box: r.amodal_box,
                amodal_mask,
                visible_mask,
            },
        );
    }
    Ok(SplitTruth {
        dir: dir.to_path_buf(),
        split,
        canvas: Canvas::of(&manifest.profile.camera),
        instances,
    })
}

/// Frame 0's RLE of each row of a `list<struct<size, counts>>` mask column; None for a row
/// without frames.
fn frame0_rles(batch: &RecordBatch, column: &str) -> std::result::Result<Vec<Option<Rle>>, String> {
    let bad = |what: &str| format!("column {column}: {what}");
    let list = batch
        .column_by_name(column)
        .and_then(|c| c.as_any().downcast_ref::<ListArray>())
        .ok_or_else(|| bad("missing or not a list"))?;
    let mut out = Vec::with_capacity(list.len());
    for i in 0..list.len() {
        if list.is_null(i) || list.value_length(i) == 0 {
            out.push(None);
            continue;
        }
        let items = list.value(i);
        let s = items
            .as_any()
            .downcast_ref::<StructArray>()
            .ok_or_else(|| bad("items are not structs"))?;
        let size = s
            .column_by_name("size")
            .and_then(|c| c.as_any().downcast_ref::<ListArray>())
            .filter(|l| !l.is_null(0))
            .map(|l| l.value(0))
            .ok_or_else(|| bad("no size"))?;
        let size = size
            .as_any()
            .downcast_ref::<arrow_array::Int32Array>()
            .ok_or_else(|| bad("size is not int32"))?;
        let counts = s
            .column_by_name("counts")
            .and_then(|c| c.as_any().downcast_ref::<StringArray>())
            .filter(|c| !c.is_null(0))
            .ok_or_else(|| bad("no counts"))?;
        let [h, w] = size.values()[..] else {
            return Err(bad("size is not [h, w]"));
        };
        let (Ok(h), Ok(w)) = (u32::try_from(h), u32::try_from(w)) else {
            return Err(bad("negative size"));
        };
        out.push(Some(Rle {
            size: [h, w],
            counts: counts.value(0).to_string(),
        }));
    }
    Ok(out)
}

impl InstanceTruth {
    /// The metric's [`Truth`], masks decoded and checked against the canvas.
    pub fn truth(&self, canvas: &Canvas) -> std::result::Result<Truth, String> {
        let amodal_mask = Mask::from_rle(&self.amodal_mask).map_err(|e| e.to_string())?;
        let visible_mask = Mask::from_rle(&self.visible_mask).map_err(|e| e.to_string())?;
        let want_a = (canvas.canvas_width(), canvas.canvas_height());
        let want_v = (canvas.width, canvas.height);
        if (amodal_mask.width, amodal_mask.height) != want_a
            || (visible_mask.width, visible_mask.height) != want_v
        {
            return Err(format!(
                "frame 0 masks are {}×{} and {}×{}, the profile's canvas {}×{} and image {}×{}",
                amodal_mask.width,
                amodal_mask.height,
                visible_mask.width,
                visible_mask.height,
                want_a.0,
                want_a.1,
                want_v.0,
                want_v.1
            ));
        }
        Ok(Truth {
            category: self.category,
            amodal_box: self.amodal_box,
            amodal_mask,
            visible_mask,
            border: canvas.border,
        })
    }
}

/// The metric's [`Prediction`] of a predictions row: the most probable class (the first on a
/// tie), the box, the decoded mask checked against the canvas. Non-finite numbers are an error
/// rather than a silent zero: they mean a broken model or file.
pub fn to_prediction(
    r: &PredictionRecord,
    canvas: &Canvas,
) -> std::result::Result<Prediction, String> {
    if r.class_probs.iter().any(|p| !p.is_finite()) {
        return Err("class_probs are not all finite".into());
    }
    let best = (0..r.class_probs.len())
        .reduce(|a, b| {
            if r.class_probs[b] > r.class_probs[a] {
                b
            } else {
                a
            }
        })
        .and_then(Category::from_index)
        .ok_or("no class probabilities")?;
    if !r.amodal_box.to_array().iter().all(|v| v.is_finite()) {
        return Err("amodal_box is not finite".into());
    }
    let want = [canvas.canvas_height(), canvas.canvas_width()];
    if r.amodal_mask.size != want {
        return Err(format!(
            "amodal_mask size {:?} is not the dataset's canvas [h, w] = {want:?}",
            r.amodal_mask.size
        ));
    }
    let amodal_mask = Mask::from_rle(&r.amodal_mask).map_err(|e| e.to_string())?;
    Ok(Prediction {
        category: best,
        amodal_box: r.amodal_box,
        amodal_mask,
    })
}

/// Scores every row of a predictions table (read from `path`) against `truth`; each instance's
/// truth is decoded once. The result is sorted by (instance, path kind, path index, step).
pub fn score_records(
    path: &Path,
    records: &[PredictionRecord],
    truth: &SplitTruth,
) -> Result<Vec<ScoredStep>> {
    let perr = |row: usize, message: String| Error::Predictions {
        path: path.to_path_buf(),
        row: Some(row),
        message,
    };
    let mut by_instance: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, r) in records.iter().enumerate() {
        if r.split != truth.split {
            return Err(perr(
                i,
                format!(
                    "split {}, but the run evaluates the {} split (its first row's)",
                    r.split.name(),
                    truth.split.name()
                ),
            ));
        }
        by_instance.entry(&r.instance_id).or_default().push(i);
    }
    let mut out = Vec::with_capacity(records.len());
    let mut seen = BTreeSet::new();
    for (id, rows) in by_instance {
        let Some(it) = truth.instances.get(id) else {
            return Err(perr(
                rows[0],
                format!(
                    "instance {id} is not in the {} split of dataset {}",
                    truth.split.name(),
                    truth.dir.display()
                ),
            ));
        };
        let t = it.truth(&truth.canvas).map_err(|m| Error::Truth {
            path: truth.dir.clone(),
            message: format!("instance {id}: {m}"),
        })?;
        for i in rows {
            let r = &records[i];
            if !seen.insert((id, r.path_kind.name(), r.path_index, r.step)) {
                return Err(perr(
                    i,
                    format!(
                        "second prediction of {id} {}-{} step {}",
                        r.path_kind.name(),
                        r.path_index,
                        r.step
                    ),
                ));
            }
            let p = to_prediction(r, &truth.canvas).map_err(|m| perr(i, m))?;
            out.push(ScoredStep {
                instance_id: id.to_string(),
                path_kind: r.path_kind,
                path_index: r.path_index,
                step: r.step,
                predicted: p.category,
                scores: score(&p, &t),
            });
        }
    }
    out.sort_by(|a, b| {
        (&a.instance_id, a.path_kind.name(), a.path_index, a.step).cmp(&(
            &b.instance_id,
            b.path_kind.name(),
            b.path_index,
            b.step,
        ))
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canvas() -> Canvas {
        Canvas {
            width: 4,
            height: 2,
            border: 1,
        }
    }

    /// A `w × h` mask with the given pixels set, as RLE.
    fn rle(w: u32, h: u32, on: &[(u32, u32)]) -> Rle {
        let mut m = Mask::new(w, h);
        for &(x, y) in on {
            m.data[(y * w + x) as usize] = 1;
        }
        m.to_rle().unwrap()
    }

    fn truth() -> SplitTruth {
        let it = InstanceTruth {
            category: Category::Chair,
            difficulty: Difficulty::Hard,
            random_paths: 2,
            amodal_box: PixelBox::new(0.0, 0.0, 2.0, 1.0),
            // Canvas pixels (1,1), (2,1): image (0,0), (1,0); only (0,0) visible.
            amodal_mask: rle(6, 4, &[(1, 1), (2, 1)]),
            visible_mask: rle(4, 2, &[(0, 0)]),
        };
        let mut instances = BTreeMap::new();
        instances.insert("i".to_string(), it);
        SplitTruth {
            dir: "data".into(),
            split: Split::Test,
            canvas: canvas(),
            instances,
        }
    }

    fn rec(step: u32, probs: [f32; 8], on: &[(u32, u32)]) -> PredictionRecord {
        PredictionRecord {
            instance_id: "i".into(),
            split: Split::Test,
            path_kind: PathKind::Random,
            path_index: 1,
            replicated: false,
            step,
            class_probs: probs.to_vec(),
            amodal_box: PixelBox::new(0.0, 0.0, 1.0, 1.0),
            amodal_mask: rle(6, 4, on),
        }
    }

    const CHAIR: [f32; 8] = [0.1, 0.6, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0];

    #[test]
    fn scores_each_row_against_frame_zero() {
        let recs = vec![
            rec(1, [0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[]),
            rec(0, CHAIR, &[(1, 1), (2, 1)]),
        ];
        let s = score_records(Path::new("p.parquet"), &recs, &truth()).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].step, 0, "sorted by step");
        assert_eq!(s[0].scores.class_hit, 1.0);
        assert_eq!(s[0].scores.mask_iou, 1.0);
        assert_eq!(s[0].scores.occ_iou, Some(1.0));
        assert!((s[0].scores.box_iou - 0.5).abs() < 1e-6);
        // A tie goes to the first label (bed ≠ chair); an empty mask scores 0, not NaN.
        assert_eq!(s[1].scores.class_hit, 0.0);
        assert_eq!(s[1].scores.mask_iou, 0.0);
        assert_eq!(s[1].scores.occ_iou, Some(0.0));
    }

    #[test]
    fn a_fully_visible_target_has_no_occluded_region() {
        let mut t = truth();
        let it = t.instances.get_mut("i").unwrap();
        it.visible_mask = rle(4, 2, &[(0, 0), (1, 0)]);
        let s = score_records(Path::new("p"), &[rec(0, CHAIR, &[(1, 1)])], &t).unwrap();
        assert_eq!(s[0].scores.occ_iou, None);
        assert!((s[0].scores.mask_iou - 0.5).abs() < 1e-6);
        // Empty truth and empty prediction: IoU 0 (not NaN), nothing occluded.
        let it = t.instances.get_mut("i").unwrap();
        it.amodal_mask = rle(6, 4, &[]);
        it.visible_mask = rle(4, 2, &[]);
        let s = score_records(Path::new("p"), &[rec(0, CHAIR, &[])], &t).unwrap();
        assert_eq!((s[0].scores.mask_iou, s[0].scores.occ_iou), (0.0, None));
    }

    #[test]
    fn boxes_leaving_the_image_are_not_clipped() {
        let mut t = truth();
        let it = t.instances.get_mut("i").unwrap();
        it.amodal_box = PixelBox::new(-2.0, 0.0, 2.0, 1.0);
        let mut r = rec(0, CHAIR, &[]);
        r.amodal_box = PixelBox::new(-2.0, 0.0, 2.0, 1.0);
        let s = score_records(Path::new("p"), &[r.clone()], &t).unwrap();
        assert_eq!(s[0].scores.box_iou, 1.0);
        // Clipped to the image both would be [0, 2]: the IoU is on the canvas, so 2/4.
        r.amodal_box = PixelBox::new(0.0, 0.0, 2.0, 1.0);
        let s = score_records(Path::new("p"), &[r], &t).unwrap();
        assert!((s[0].scores.box_iou - 0.5).abs() < 1e-6);
    }

    #[test]
    fn bad_rows_are_named() {
        let path = Path::new("p.parquet");
        let mut r = rec(0, CHAIR, &[]);
        r.instance_id = "nope".into();
        let e = score_records(path, &[r], &truth()).unwrap_err().to_string();
        assert!(
            e.contains("p.parquet row 0") && e.contains("instance nope"),
            "{e}"
        );
        let e = score_records(path, &[rec(3, CHAIR, &[]), rec(3, CHAIR, &[])], &truth())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("row 1") && e.contains("second prediction"),
            "{e}"
        );
        let mut r = rec(0, CHAIR, &[]);
        r.amodal_mask = rle(4, 2, &[]);
        let e = score_records(path, &[r], &truth()).unwrap_err().to_string();
        assert!(e.contains("canvas"), "{e}");
        let mut r = rec(0, CHAIR, &[]);
        r.class_probs[2] = f32::NAN;
        let e = score_records(path, &[r], &truth()).unwrap_err().to_string();
        assert!(e.contains("finite"), "{e}");
        let mut r = rec(0, CHAIR, &[]);
        r.split = Split::Val;
        let e = score_records(path, &[r], &truth()).unwrap_err().to_string();
        assert!(e.contains("split val"), "{e}");
    }
}
