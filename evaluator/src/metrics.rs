//! The paper's per-prediction metrics (spec §8): the shared scoring of `evr_core::score`, the
//! one definition the trainer's validation and the policy's reward use too. AMask-Occ-IoU is
//! the IoU of the predicted and the true invisible parts (`docs/evaluation.md`).
pub use evr_core::score::{Prediction, Scores, Truth, score};
