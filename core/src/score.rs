//! The paper's per-prediction metrics (spec §8) on one frame, defined once for everyone who
//! scores a prediction: the evaluator ([`score`]: classification hit, amodal box IoU, amodal
//! mask IoU and the IoU of the invisible parts), and the trainer's validation and the policy's
//! reward ([`score_amodal`]: the first three, which need no visible mask). The pixel counts
//! themselves are [`PixelBox::iou`], [`Mask::iou`] and [`Mask::invisible_parts`]; this module
//! only says which masks meet which.
//!
//! AMask-Occ-IoU is the IoU of the predicted and the true *invisible* parts, P ∖ V and G ∖ V
//! (V the GT visible mask on the canvas), as amodal-segmentation work scores the invisible
//! region. The formula |P∩G∩O| / |(P∪G)∩O| with O = G ∖ V, an earlier reading, reduces to
//! |P∩O| / |O| (coverage: a full-canvas prediction scores 1); it is kept as `occ_coverage`,
//! never under Occ-IoU's name.
use crate::bbox::PixelBox;
use crate::categories::Category;
use crate::mask::Mask;
use serde::{Deserialize, Serialize};

/// Weights of stage 2's reward r_t = λ_c·Acc_t + λ_b·IoU^box_t + λ_m·IoU^mask_t (the paper:
/// 0.1, 10, 20): the policy config's `reward`, carried into `rows.json` for the evaluator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardWeights {
    /// λ_c, on Acc_t ∈ {0, 1}.
    pub class: f64,
    /// λ_b, on the amodal box IoU.
    pub box_iou: f64,
    /// λ_m, on the amodal mask IoU.
    pub mask_iou: f64,
}

impl RewardWeights {
    /// r_t of one step's scores.
    pub fn reward(&self, correct: bool, box_iou: f32, mask_iou: f32) -> f64 {
        self.class * f64::from(u8::from(correct))
            + self.box_iou * f64::from(box_iou)
            + self.mask_iou * f64::from(mask_iou)
    }
}

/// What a model predicted for the target in one frame (amodal box in image coordinates,
/// amodal mask on the canvas).
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Predicted category.
    pub category: Category,
    /// Predicted amodal box.
    pub amodal_box: PixelBox,
    /// Predicted amodal mask on the amodal canvas.
    pub amodal_mask: Mask,
}

/// The ground truth of the target in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The target's category.
    pub category: Category,
    /// Amodal box.
    pub amodal_box: PixelBox,
    /// Amodal mask on the canvas.
    pub amodal_mask: Mask,
    /// Visible mask on the image.
    pub visible_mask: Mask,
    /// Canvas border (image pixel (u, v) = canvas pixel (u + border, v + border)).
    pub border: u32,
}

/// Scores of one prediction against its truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scores {
    /// 1 when the category is right.
    pub class_hit: f32,
    /// ABox-IoU.
    pub box_iou: f32,
    /// AMask-IoU.
    pub mask_iou: f32,
    /// AMask-Occ-IoU; None when the target has no occluded (or out-of-image) pixels.
    pub occ_iou: Option<f32>,
    /// |P ∩ O| / |O|, the share of the occluded pixels the prediction covers (not a metric of
    /// Table 1: over-prediction maximises it); None with Occ-IoU.
    pub occ_coverage: Option<f32>,
}

/// The amodal part of a prediction or of the truth, borrowed: class index (label order), box
/// in image coordinates, mask on the canvas.
#[derive(Debug, Clone, Copy)]
pub struct Amodal<'a> {
    /// Class index in label order.
    pub class: usize,
    /// Amodal box (image coordinates).
    pub amodal_box: &'a PixelBox,
    /// Amodal mask on the canvas.
    pub amodal_mask: &'a Mask,
}

/// Class hit, ABox-IoU and AMask-IoU of one prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmodalScores {
    /// The predicted class is the target's.
    pub correct: bool,
    /// ABox-IoU.
    pub box_iou: f32,
    /// AMask-IoU.
    pub mask_iou: f32,
}

/// Scores the amodal part of prediction `p` against truth `t`: what validation and the
/// reward use, and the first three metrics of [`score`].
pub fn score_amodal(p: Amodal<'_>, t: Amodal<'_>) -> AmodalScores {
    AmodalScores {
        correct: p.class == t.class,
        box_iou: p.amodal_box.iou(t.amodal_box),
        mask_iou: p.amodal_mask.iou(t.amodal_mask),
    }
}

/// Scores `p` against `t`.
pub fn score(p: &Prediction, t: &Truth) -> Scores {
    let a = score_amodal(
        Amodal {
            class: p.category.index(),
            amodal_box: &p.amodal_box,
            amodal_mask: &p.amodal_mask,
        },
        Amodal {
            class: t.category.index(),
            amodal_box: &t.amodal_box,
            amodal_mask: &t.amodal_mask,
        },
    );
    // V placed on the canvas, where P and G live.
    let mut visible = Mask::new(t.amodal_mask.width, t.amodal_mask.height);
    let b = i64::from(t.border);
    visible.union_at(&t.visible_mask, b, b);
    let invisible = p.amodal_mask.invisible_parts(&t.amodal_mask, &visible);
    Scores {
        class_hit: f32::from(u8::from(a.correct)),
        box_iou: a.box_iou,
        mask_iou: a.mask_iou,
        occ_iou: invisible.iou(),
        occ_coverage: invisible.coverage(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(w: u32, h: u32, on: &[(u32, u32)]) -> Mask {
        let mut m = Mask::new(w, h);
        for &(x, y) in on {
            m.data[(y * w + x) as usize] = 1;
        }
        m
    }

    #[test]
    fn hand_computed_scores() {
        // Canvas 4×3 with border 1 → image 2×1 at canvas (1, 1)–(2, 1).
        let gt_amodal = mask(4, 3, &[(1, 1), (2, 1), (3, 1), (3, 2)]);
        let gt_visible = mask(2, 1, &[(0, 0)]); // canvas (1, 1)
        // O = {(2,1), (3,1), (3,2)}; P = {(1,1), (2,1), (0,0)}.
        let pred = mask(4, 3, &[(1, 1), (2, 1), (0, 0)]);
        let t = Truth {
            category: Category::Bed,
            amodal_box: PixelBox::new(0.0, 0.0, 3.0, 2.0),
            amodal_mask: gt_amodal,
            visible_mask: gt_visible,
            border: 1,
        };
        let p = Prediction {
            category: Category::Bed,
            amodal_box: PixelBox::new(1.0, 0.0, 4.0, 2.0),
            amodal_mask: pred,
        };
        let s = score(&p, &t);
        assert_eq!(s.class_hit, 1.0);
        assert!((s.box_iou - 4.0 / 8.0).abs() < 1e-6);
        // P∩G = {(1,1), (2,1)} = 2; P∪G = 5.
        assert!((s.mask_iou - 2.0 / 5.0).abs() < 1e-6);
        // Outside V = {(1,1)}: P_occ = {(2,1), (0,0)}, O = {(2,1), (3,1), (3,2)}; ∩ 1, ∪ 4.
        assert!((s.occ_iou.unwrap() - 1.0 / 4.0).abs() < 1e-6);
        // The earlier formula, |P∩G∩O| / |(P∪G)∩O| = 1/3, is the coverage |P∩O| / |O|.
        assert!((s.occ_coverage.unwrap() - 1.0 / 3.0).abs() < 1e-6);
        let wrong = Prediction {
            category: Category::Sofa,
            ..p
        };
        assert_eq!(score(&wrong, &t).class_hit, 0.0);
    }

    /// spec §8's cases: a full canvas scores |O| / |canvas ∖ V| (the earlier formula gave it 1),
    /// a prediction equal to G scores 1, one equal to V scores 0.
    #[test]
    fn occ_iou_punishes_over_prediction() {
        // Canvas 6×5, border 1 → image 4×3 at canvas (1..5, 1..4).
        let gt_visible = mask(4, 3, &[(0, 0), (1, 0), (0, 1), (1, 1)]); // canvas (1..3, 1..3)
        let mut on = vec![(1, 1), (2, 1), (1, 2), (2, 2)];
        on.extend([(3, 1), (3, 2), (0, 1), (0, 2)]); // occluded in the image and off it
        let gt_amodal = mask(6, 5, &on);
        let v_on_canvas = mask(6, 5, &[(1, 1), (2, 1), (1, 2), (2, 2)]);
        let t = Truth {
            category: Category::Chair,
            amodal_box: PixelBox::new(0.0, 0.0, 3.0, 2.0),
            amodal_mask: gt_amodal.clone(),
            visible_mask: gt_visible,
            border: 1,
        };
        let with = |m: Mask| {
            score(
                &Prediction {
                    category: Category::Chair,
                    amodal_box: t.amodal_box,
                    amodal_mask: m,
                },
                &t,
            )
        };
        let full = with(mask(
            6,
            5,
            &(0..30).map(|i| (i % 6, i / 6)).collect::<Vec<_>>(),
        ));
        // |O| = 4, |canvas ∖ V| = 30 − 4.
        assert!((full.occ_iou.unwrap() - 4.0 / 26.0).abs() < 1e-6);
        assert_eq!(full.occ_coverage, Some(1.0), "the old formula's failure");
        assert_eq!(with(gt_amodal).occ_iou, Some(1.0));
        let visible_only = with(v_on_canvas);
        assert_eq!(visible_only.occ_iou, Some(0.0));
        assert_eq!(visible_only.mask_iou, 0.5);
    }
}
