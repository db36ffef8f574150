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
}

impl EarlyStop {
    /// Records the validation `score` of the epoch that just ended (`pos.epoch` already counts
    /// it) and says whether it is the best and whether training should end.
    pub fn observe(&self, pos: &mut Position, score: f64) -> Verdict {
        let improved = score > pos.best_score;
        if improved {
            pos.best_score = score;
            pos.best_epoch = pos.epoch;
        }
        Verdict {
            improved,
            stop: self.exhausted(pos),
        }
    }

    /// Whether the run at `pos` has already waited `patience` epochs since its best.
    pub fn exhausted(&self, pos: &Position) -> bool {
        self.patience
            .is_some_and(|p| pos.best_epoch > 0 && pos.epoch >= pos.best_epoch + p.max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a scripted sequence of validation scores; returns (epochs run, best epoch).
    fn run(scores: &[f64], patience: Option<u64>, max_epochs: u64) -> (u64, u64) {
        let stop = EarlyStop { patience };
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
        // A tie is no improvement.
        assert_eq!(run(&[0.5, 0.5, 0.5], Some(2), 3), (3, 1));
    }

    #[test]
    fn a_resumed_run_that_had_stopped_stays_stopped() {
        let stop = EarlyStop { patience: Some(2) };
        let mut pos = Position::START;
        for (e, score) in [0.4, 0.3, 0.2].into_iter().enumerate() {
            pos.epoch = e as u64 + 1;
            stop.observe(&mut pos, score);
        }
        assert!(stop.exhausted(&pos));
        assert!(!EarlyStop { patience: None }.exhausted(&pos));
        assert!(!stop.exhausted(&Position::START));
    }
}
