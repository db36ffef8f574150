//! What an evaluation computed: the aggregates of every row, pair and control (with the
//! training seeds' spread beside them), and the scored predictions behind them — what
//! `results`, `latex` and the figures write. Defined after [`crate::protocol`] and
//! [`crate::seeds`], which compute its parts.
use crate::bootstrap::Bootstrap;
use crate::predictions::{ScoredStep, SplitTruth};
use crate::protocol::{ControlResult, PairResult, RowName, RowResult};
use crate::seeds::SeedSpread;
use evr_core::profile::Split;
use std::path::PathBuf;

/// Everything Table 1 and its companions show.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Profile name of the dataset.
    pub profile: String,
    /// Split evaluated.
    pub split: Split,
    /// Dataset directory.
    pub dataset: PathBuf,
    /// sha256 of the dataset's `dataset.json`.
    pub manifest_sha256: String,
    /// The evaluated step t.
    pub step: u32,
    /// T, the last step of the episodes.
    pub last_step: u32,
    /// How intervals were drawn.
    pub bootstrap: Bootstrap,
    /// Table 1's rows present, in the paper's order.
    pub rows: Vec<RowResult>,
    /// The control-only rows present (AP/PP*).
    pub control_rows: Vec<RowResult>,
    /// Paired differences.
    pub pairs: Vec<PairResult>,
    /// Within-model controls (`table1_controls.tex`).
    pub controls: Vec<ControlResult>,
    /// With several training seeds: each seed's own point estimates (the rows, pairs and
    /// controls above are of the seed-averaged model).
    pub seeds: Option<SeedSpread>,
}

impl Evaluation {
    /// The result of a row, if present.
    pub fn row(&self, r: RowName) -> Option<&RowResult> {
        self.rows.iter().find(|x| x.row == r)
    }
}

/// What an evaluation computed: the aggregates, every scored prediction, and the truth
/// they were scored against (what `results` writes).
#[derive(Debug, Clone)]
pub struct Computed {
    /// The aggregates.
    pub evaluation: Evaluation,
    /// Scored predictions per row (episode level, every step).
    pub scored: Vec<(RowName, Vec<ScoredStep>)>,
    /// The ground truth of the evaluated split.
    pub truth: SplitTruth,
    /// Per row, the confusion matrix of the categories at the evaluated step (every seed).
    pub confusions: Vec<(RowName, crate::confusion::Confusion)>,
    /// The copy baselines on the evaluated split (None without training instances to take
    /// the most frequent class from).
    pub baselines: Option<crate::baselines::CopyBaselines>,
    /// The moving rows' within-model controls split by path type (turning or translating;
    /// `path_types`), of the seed-averaged model.
    pub typed_controls: Vec<crate::path_types::TypedControl>,
    /// The policy's return on test against random and shortest paths (with `rows.json`'s
    /// `reward` weights and the rows present).
    pub policy_reward: Option<crate::policy_reward::PolicyReward>,
}
