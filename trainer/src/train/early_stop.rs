//! Early stopping on the validation score: every model trains until it stops improving, so no
//! row of Table 1 wins by having been given more epochs (the best checkpoint is what is used).
use super::checkpoint::Position;

/// What one validation did to the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verdict {
    /// The score beat every earlier one (the best checkpoint is this epoch's).
    pub improved: bool,
    /// `patience` epochs in a row without improvement: training ends.
    pub stop: bool,
}

/// Early stopping with `patience` epochs (None: never stops early). Its state lives in the
/// checkpointed [`Position`], so a resumed run stops where the uninterrupted one does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EarlyStop {
    /// Epochs without a better validation score before training ends.
    pub patience: Option<u64>,
    /// Training never ends early before this many epochs: in the first epochs (warm-up, the
    /// first lr step) a noisy validation score can fail to beat an early lucky one.
    pub min_epochs: u64,
}

impl EarlyStop {
    /// Records the validation `score` of the round that just ended (`pos.epoch` already counts
    /// it) and says whether it is the best and whether training should end. The first
    /// validation is always the best so far (a reward may lie below any fixed sentinel).
    pub fn observe(&self, pos: &mut Position, score: f64) -> Verdict {
        let improved = pos.best_step.is_none() || score > pos.best_score;
        if improved {
            pos.best_score = score;
            pos.best_epoch = pos.epoch;
            pos.best_step = Some(pos.step);
        }
        Verdict {
            improved,
            stop: self.exhausted(pos),
        }
    }

    /// Whether the run at `pos` has already waited `patience` epochs since its best.
    pub fn exhausted(&self, pos: &Position) -> bool {
        self.patience.is_some_and(|p| {
            pos.best_epoch > 0
                && pos.epoch >= self.min_epochs
                && pos.epoch >= pos.best_epoch + p.max(1)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a scripted sequence of validation scores; returns (epochs run, best epoch).
    fn run(scores: &[f64], patience: Option<u64>, max_epochs: u64) -> (u64, u64) {
        run_min(scores, patience, 0, max_epochs)
    }

    fn run_min(scores: &[f64], patience: Option<u64>, min_epochs: u64, max: u64) -> (u64, u64) {
        let stop = EarlyStop {
            patience,
            min_epochs,
        };
        let max_epochs = max;
        let mut pos = Position::START;
        while pos.epoch < max_epochs && !stop.exhausted(&pos) {
            let score = scores[pos.epoch as usize];
            pos.epoch += 1;
            if stop.observe(&mut pos, score).stop {
                break;
            }
        }
        (pos.epoch, pos.best_epoch)
    }

    #[test]
    fn stops_after_patience_epochs_without_a_better_score_and_keeps_the_best() {
        let s = [0.10, 0.30, 0.20, 0.25, 0.29, 0.40, 0.50];
        // Best at epoch 2; epochs 3, 4, 5 do not beat it.
        assert_eq!(run(&s, Some(3), 7), (5, 2));
        assert_eq!(run(&s, Some(4), 7), (7, 7), "epoch 6 improves in time");
        assert_eq!(run(&s, Some(1), 7), (3, 2));
        // No patience, or more patience than epochs: the maximum, best the last improvement.
        assert_eq!(run(&s, None, 7), (7, 7));
        assert_eq!(run(&s, Some(10), 5), (5, 2));
        // Not before `min_epochs`: a lucky first epoch does not end the run at epoch 3 (the
        // ci PP of seed 2020 did, at 21.6 % val Clss-Acc); the best is still the best.
        let lucky = [0.40, 0.30, 0.35, 0.38, 0.50, 0.45, 0.44, 0.43];
        assert_eq!(run(&lucky, Some(2), 8), (3, 1));
        assert_eq!(run_min(&lucky, Some(2), 5, 8), (7, 5));
        assert_eq!(run_min(&[0.5, 0.4, 0.3, 0.2], Some(1), 3, 4), (3, 1));
        // A tie is no improvement.
        assert_eq!(run(&[0.5, 0.5, 0.5], Some(2), 3), (3, 1));
    }

    #[test]
    fn a_resumed_run_that_had_stopped_stays_stopped() {
        let stop = EarlyStop {
            patience: Some(2),
            min_epochs: 0,
        };
        let mut pos = Position::START;
        for (e, score) in [0.4, 0.3, 0.2].into_iter().enumerate() {
            pos.epoch = e as u64 + 1;
            stop.observe(&mut pos, score);
        }
        assert!(stop.exhausted(&pos));
        let never = EarlyStop {
            patience: None,
            min_epochs: 0,
        };
        assert!(!never.exhausted(&pos));
        assert!(!stop.exhausted(&Position::START));
    }
}
