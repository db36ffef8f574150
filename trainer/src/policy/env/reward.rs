//! The shaped reward's per-step score (paper §3.2): r_t = λ_c·Acc_t + λ_b·IoU^box_t +
//! λ_m·IoU^mask_t of the perception's prediction against the instance's first-frame ground
//! truth, with the one scoring function of `evr_core::score`.
use super::super::config::RewardWeights;
use crate::train::validate::RowPrediction;
use evr_core::bbox::PixelBox;
use evr_core::mask::Mask;
use evr_core::score::{Amodal, AmodalScores, score_amodal};

/// One step's scores of an episode against its first frame's ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// The predicted class is the target's.
    pub correct: bool,
    /// Amodal box IoU (image coordinates).
    pub box_iou: f32,
    /// Amodal mask IoU (canvas, probabilities ≥ 0.5).
    pub mask_iou: f32,
    /// r_t.
    pub reward: f64,
}

/// Scores one prediction against frame 0's ground truth (class, amodal box in image
/// coordinates, amodal mask on the canvas) with the shared IoUs, and weighs them into r_t.
pub fn score(
    row: &RowPrediction,
    class: usize,
    amodal_box: &PixelBox,
    amodal_mask: &Mask,
    w: &RewardWeights,
) -> Score {
    let AmodalScores {
        correct,
        box_iou,
        mask_iou,
    } = score_amodal(
        row.amodal(),
        Amodal {
            class,
            amodal_box,
            amodal_mask,
        },
    );
    Score {
        correct,
        box_iou,
        mask_iou,
        reward: w.reward(correct, box_iou, mask_iou),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reward_weighs_hand_computed_ious() {
        let mut pred = Mask::new(4, 2);
        pred.data = vec![1, 1, 1, 1, 0, 0, 0, 0];
        let mut gt = Mask::new(4, 2);
        gt.data = vec![0, 0, 1, 1, 1, 1, 0, 0];
        let row = RowPrediction {
            class_probs: vec![0.0; 8],
            class: 3,
            amodal_box: PixelBox::new(0.0, 0.0, 10.0, 10.0),
            amodal_mask: pred,
        };
        let w = RewardWeights {
            class: 0.1,
            box_iou: 10.0,
            mask_iou: 20.0,
        };
        let gt_box = PixelBox::new(5.0, 0.0, 15.0, 10.0);
        // Box: 50 / 150 = 1/3. Mask: 2 common of 6 = 1/3. Class right: 0.1.
        let s = score(&row, 3, &gt_box, &gt, &w);
        assert!(s.correct);
        assert!((s.box_iou - 1.0 / 3.0).abs() < 1e-6);
        assert!((s.mask_iou - 1.0 / 3.0).abs() < 1e-6);
        assert!(
            (s.reward - (0.1 + 10.0 / 3.0 + 20.0 / 3.0)).abs() < 1e-5,
            "{}",
            s.reward
        );
        let wrong = score(&row, 2, &gt_box, &gt, &w);
        assert!(!wrong.correct);
        assert!((s.reward - wrong.reward - 0.1).abs() < 1e-9);
    }
}
