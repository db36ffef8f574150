//! Validation during training: Clss-Acc, ABox-IoU and AMask-IoU at the last step, over a
//! loader in file order, with the shared box and mask IoUs of the generator library. The copy
//! baselines (most frequent class, b_0 as the amodal box, b_0 filled as the amodal mask) are
//! scored on the same episodes, so a model's numbers always come with the bar to clear.
use crate::Result;
use crate::data::{Batch, Loader};
use crate::model::config::InputConfig;
use crate::model::{CLASSES, Prediction, TemporalMaskRcnn};
use evr_core::bbox::PixelBox;
use evr_core::canvas::Canvas;
use evr_core::mask::Mask;
use evr_core::score::{Amodal, score_amodal};
use serde::Serialize;
use tch::{Device, Kind, Tensor};

/// Mean metrics over validation episodes (fractions in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ValMetrics {
    /// Episodes scored.
    pub episodes: usize,
    /// Clss-Acc.
    pub class_acc: f64,
    /// ABox-IoU.
    pub box_iou: f64,
    /// AMask-IoU (probabilities ≥ 0.5, on the canvas).
    pub mask_iou: f64,
}

impl ValMetrics {
    /// The model-selection score: the mean of the three metrics.
    pub fn score(&self) -> f64 {
        (self.class_acc + self.box_iou + self.mask_iou) / 3.0
    }
}

/// Running sums of the three metrics, for [`ValMetrics`].
#[derive(Debug, Default)]
pub struct MetricSums {
    n: usize,
    acc: f64,
    boxes: f64,
    masks: f64,
}

impl MetricSums {
    /// Adds one episode's result.
    pub fn add(&mut self, correct: bool, box_iou: f32, mask_iou: f32) {
        self.n += 1;
        self.acc += f64::from(u8::from(correct));
        self.boxes += f64::from(box_iou);
        self.masks += f64::from(mask_iou);
    }

    /// Adds the prediction for row `i` of `batch`, scored against frame 0's ground truth.
    pub fn add_row(&mut self, p: &RowPrediction, batch: &Batch, gt_class: i64, i: usize) {
        let s = score_amodal(
            p.amodal(),
            Amodal {
                class: usize::try_from(gt_class).unwrap_or(usize::MAX),
                amodal_box: &batch.amodal_boxes[i],
                amodal_mask: &batch.amodal_masks[i],
            },
        );
        self.add(s.correct, s.box_iou, s.mask_iou);
    }

    /// The means (zeros when nothing was added).
    pub fn mean(&self) -> ValMetrics {
        let n = self.n.max(1) as f64;
        ValMetrics {
            episodes: self.n,
            class_acc: self.acc / n,
            box_iou: self.boxes / n,
            mask_iou: self.masks / n,
        }
    }
}

/// One batch row's prediction at the shards' resolution.
#[derive(Debug, Clone, PartialEq)]
pub struct RowPrediction {
    /// Class probabilities in label order.
    pub class_probs: Vec<f32>,
    /// The most probable class (the first of equal maxima, as `argmax`).
    pub class: usize,
    /// Amodal box, image pixels.
    pub amodal_box: PixelBox,
    /// Amodal mask (probabilities ≥ 0.5) on the canvas.
    pub amodal_mask: Mask,
}

impl RowPrediction {
    /// The prediction as the shared scoring takes it.
    pub fn amodal(&self) -> Amodal<'_> {
        Amodal {
            class: self.class,
            amodal_box: &self.amodal_box,
            amodal_mask: &self.amodal_mask,
        }
    }
}

/// A step's prediction per batch row: the box scaled to the canvas's image and the mask pasted
/// on the canvas ([`crate::model::Prediction::on_canvas`]).
pub fn rows_on_canvas(
    p: &Prediction,
    input: &InputConfig,
    canvas: &Canvas,
) -> Result<Vec<RowPrediction>> {
    let on = p.on_canvas(input, canvas)?;
    let probs = Vec::<f32>::try_from(
        p.class_probs
            .to_kind(Kind::Float)
            .to_device(Device::Cpu)
            .reshape([-1]),
    )?;
    let k = CLASSES as usize;
    let boxes = pixel_boxes(&on.amodal_box)?;
    let masks = binary_masks(&on.mask_probs)?;
    Ok(probs
        .chunks(k)
        .zip(boxes)
        .zip(masks)
        .map(|((pr, amodal_box), amodal_mask)| RowPrediction {
            class: (0..pr.len()).fold(0, |best, c| if pr[c] > pr[best] { c } else { best }),
            class_probs: pr.to_vec(),
            amodal_box,
            amodal_mask,
        })
        .collect())
}

/// Canvas mask probabilities [B,Hc,Wc] → binary masks (threshold 0.5).
pub fn binary_masks(probs: &Tensor) -> Result<Vec<Mask>> {
    let s = probs.size();
    let (h, w) = (s[1] as u32, s[2] as u32);
    let bits = probs
        .ge(0.5)
        .to_kind(Kind::Uint8)
        .to_device(Device::Cpu)
        .contiguous();
    let data = Vec::<u8>::try_from(bits.reshape([-1]))?;
    Ok(data
        .chunks(h as usize * w as usize)
        .map(|d| Mask {
            width: w,
            height: h,
            data: d.to_vec(),
        })
        .collect())
}

/// [B,4] float boxes → pixel boxes.
pub fn pixel_boxes(t: &Tensor) -> Result<Vec<PixelBox>> {
    let v = Vec::<f32>::try_from(t.to_kind(Kind::Float).to_device(Device::Cpu).reshape([-1]))?;
    Ok(v.chunks(4)
        .map(|c| PixelBox::new(c[0], c[1], c[2], c[3]))
        .collect())
}

/// Scores `model` on every episode of `loader` at the last step.
pub fn validate(model: &TemporalMaskRcnn, loader: &Loader, device: Device) -> Result<ValMetrics> {
    let _guard = tch::no_grad_guard();
    let input = model.config().input;
    let canvas = loader.index().canvas;
    let mut sums = MetricSums::default();
    for batch in loader.epoch(0, 0) {
        let batch = batch?;
        let frames = batch.input_frames(&input, device)?;
        let preds = model.predict_sequence(&frames, &batch.motion, &batch.b0, None)?;
        let Some(last) = preds.last() else {
            continue;
        };
        let gt_class = Vec::<i64>::try_from(&batch.targets.class)?;
        for (i, row) in rows_on_canvas(last, &input, &canvas)?.iter().enumerate() {
            sums.add_row(row, &batch, gt_class[i], i);
        }
    }
    Ok(sums.mean())
}

/// The copy baselines on `loader`'s episodes: class `majority`, amodal box = b_0, amodal
/// mask = b_0 filled on the canvas.
pub fn copy_baselines(loader: &Loader, majority: usize) -> Result<ValMetrics> {
    let canvas = loader.index().canvas;
    let mut sums = MetricSums::default();
    for batch in loader.epoch(0, 0) {
        let batch = batch?;
        let gt_class = Vec::<i64>::try_from(&batch.targets.class)?;
        for (i, &gt) in gt_class.iter().enumerate() {
            let b0 = batch.b0_image[i];
            let copy = RowPrediction {
                class_probs: Vec::new(),
                class: majority,
                amodal_box: b0,
                amodal_mask: canvas.filled_box(&b0),
            };
            sums.add_row(&copy, &batch, gt, i);
        }
    }
    Ok(sums.mean())
}
