//! The paper's Table 1 protocol (spec §8): named rows (training / test paths), each a scored
//! predictions table; an instance's score at step t is the mean over its episodes in the table
//! (RP: its random paths), a row's value is the mean over instances, for all / easy / hard and
//! per category, with bootstrap intervals over instances and paired differences between rows.
use crate::bootstrap::{Bootstrap, Estimate, mean_ci, paired_ci};
use crate::error::{Error, Result};
use crate::metrics::Scores;
use crate::predictions::{ScoredStep, SplitTruth};
use evr_core::categories::Category;
use evr_core::shards::{Difficulty, PathKind, PredictionRecord};
use evr_core::view::Paths;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The trained perception model a row tests: one of `evr reproduce`'s training runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum TrainRun {
    /// Stage 1 on passive views.
    Pp,
    /// Stage 1 on shortest paths.
    Sp,
    /// Stage 3: the SP model fine-tuned on the policy's active paths.
    Ap,
}

impl TrainRun {
    /// The run's directory name under `runs/`: `pp`, `sp`, `ap`.
    pub fn dir(self) -> &'static str {
        match self {
            TrainRun::Pp => "pp",
            TrainRun::Sp => "sp",
            TrainRun::Ap => "ap",
        }
    }

    /// The paths the run trains on.
    pub fn paths(self) -> Paths {
        match self {
            TrainRun::Pp => Paths::Passive,
            TrainRun::Sp => Paths::Shortest,
            TrainRun::Ap => Paths::Active,
        }
    }
}

/// Everything that defines a row, in one place: its name, the model it tests, the view of
/// the test episodes that model sees, and where `evr reproduce` puts its predictions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RowDef {
    /// Short name, as in `rows.json`: `SP/PP*`.
    pub name: &'static str,
    /// The trained model.
    pub train: TrainRun,
    /// The test paths the model is run on.
    pub test: Paths,
    /// Whether frame 0 is replicated along the test path (the PP* view).
    pub replicated: bool,
    /// The predictions folder `evr reproduce` writes (`predictions/<dir>/`).
    pub predictions_dir: &'static str,
}

/// A row of Table 1: the moving paths the perception model was trained and tested on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RowName {
    /// Passive / Passive.
    PpPp,
    /// ShortestPath / Passive.
    SpPp,
    /// ShortestPath / Passive* (frame 0 replicated along the path).
    SpPpStar,
    /// ShortestPath / RandomPath (mean over the random paths).
    SpRp,
    /// ShortestPath / ShortestPath.
    SpSp,
    /// ShortestPath / ActivePath.
    SpAp,
    /// ActivePath / ActivePath.
    ApAp,
    /// ActivePath / Passive*: the AP model on the first frame of its own paths, replicated. Not
    /// a row of Table 1: the control that holds its frame count equal to AP/AP's.
    ApPpStar,
}

impl RowName {
    /// Every row: Table 1's seven in the paper's order, then the control-only AP/PP*.
    pub const ALL: [RowName; 8] = [
        RowName::PpPp,
        RowName::SpPp,
        RowName::SpPpStar,
        RowName::SpRp,
        RowName::SpSp,
        RowName::SpAp,
        RowName::ApAp,
        RowName::ApPpStar,
    ];

    /// The row's definition; every other property of a row derives from it.
    pub fn def(self) -> RowDef {
        use Paths::{Active, Passive, Random, Shortest};
        use TrainRun::{Ap, Pp, Sp};
        let (name, train, test, replicated, predictions_dir) = match self {
            RowName::PpPp => ("PP/PP", Pp, Passive, false, "pp-pp"),
            RowName::SpPp => ("SP/PP", Sp, Passive, false, "sp-pp"),
            RowName::SpPpStar => ("SP/PP*", Sp, Shortest, true, "sp-ppstar"),
            RowName::SpRp => ("SP/RP", Sp, Random, false, "sp-rp"),
            RowName::SpSp => ("SP/SP", Sp, Shortest, false, "sp-sp"),
            RowName::SpAp => ("SP/AP", Sp, Active, false, "sp-ap"),
            RowName::ApAp => ("AP/AP", Ap, Active, false, "ap-ap"),
            RowName::ApPpStar => ("AP/PP*", Ap, Active, true, "ap-ppstar"),
        };
        RowDef {
            name,
            train,
            test,
            replicated,
            predictions_dir,
        }
    }

    /// Whether the row is one of Table 1's seven (AP/PP* only feeds the controls).
    pub fn in_table1(self) -> bool {
        self != RowName::ApPpStar
    }

    /// Short name, as in `rows.json`: `SP/PP*`.
    pub fn name(self) -> &'static str {
        self.def().name
    }

    /// Parses a short name.
    pub fn from_name(s: &str) -> Option<RowName> {
        Self::ALL.into_iter().find(|r| r.name() == s)
    }

    /// The trained model the row tests.
    pub fn train_run(self) -> TrainRun {
        self.def().train
    }

    /// The test paths the row's model is run on.
    pub fn test_paths(self) -> Paths {
        self.def().test
    }

    /// The predictions folder `evr reproduce` writes for the row (`pp-pp`, `sp-ppstar`, …).
    pub fn predictions_dir(self) -> &'static str {
        self.def().predictions_dir
    }

    /// The training path as the paper writes it.
    pub fn train(self) -> &'static str {
        self.train_run().paths().paper()
    }

    /// The test path as the paper writes it (`Passive*` where frame 0 is replicated).
    pub fn test(self) -> &'static str {
        if self.replicated() {
            "Passive*"
        } else {
            self.test_paths().paper()
        }
    }

    /// The stored path kind the row's predictions must come from.
    pub fn test_kind(self) -> PathKind {
        self.test_paths().kind()
    }

    /// Whether the model saw frame 0 repeated (the PP* view).
    pub fn replicated(self) -> bool {
        self.def().replicated
    }

    /// A passive test without replication sees one frame: only step 0 exists, and it is the
    /// row's prediction at every step (an agent that does not move learns nothing more).
    pub fn single_frame(self) -> bool {
        self.test_paths() == Paths::Passive && !self.replicated()
    }

    /// Whether the agent moves at test time (the paper's lower block of rows).
    pub fn moves(self) -> bool {
        self.test_paths() != Paths::Passive && !self.replicated()
    }
}

/// The paper's four metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Metric {
    /// Clss-Acc.
    ClassAcc,
    /// ABox-IoU.
    BoxIou,
    /// AMask-IoU.
    MaskIou,
    /// AMask-Occ-IoU.
    OccIou,
}

impl Metric {
    /// How many metrics Table 1 has (the length of every per-metric array).
    pub const COUNT: usize = 4;

    /// Every metric in Table 1's order.
    pub const ALL: [Metric; Metric::COUNT] = [
        Metric::ClassAcc,
        Metric::BoxIou,
        Metric::MaskIou,
        Metric::OccIou,
    ];

    /// Position in [`Metric::ALL`] (and in [`InstanceScore::values`]).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Key in JSON and CSV.
    pub fn key(self) -> &'static str {
        match self {
            Metric::ClassAcc => "class_acc",
            Metric::BoxIou => "box_iou",
            Metric::MaskIou => "mask_iou",
            Metric::OccIou => "occ_iou",
        }
    }

    /// The paper's column header.
    pub fn label(self) -> &'static str {
        match self {
            Metric::ClassAcc => "Clss-Acc",
            Metric::BoxIou => "ABox-IoU",
            Metric::MaskIou => "AMask-IoU",
            Metric::OccIou => "AMask-Occ-IoU",
        }
    }

    /// This metric of one prediction; None for AMask-Occ-IoU without occluded pixels.
    pub fn of(self, s: &Scores) -> Option<f64> {
        match self {
            Metric::ClassAcc => Some(s.class_hit.into()),
            Metric::BoxIou => Some(s.box_iou.into()),
            Metric::MaskIou => Some(s.mask_iou.into()),
            Metric::OccIou => s.occ_iou.map(f64::from),
        }
    }
}

/// A set of instances a metric is averaged over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Group {
    /// Every instance.
    All,
    /// Easy instances.
    Easy,
    /// Hard instances.
    Hard,
    /// Instances of one category.
    Category(Category),
}

impl Group {
    /// Table 1's groups.
    pub const TABLE: [Group; 3] = [Group::All, Group::Easy, Group::Hard];

    /// The per-category groups in label order.
    pub fn categories() -> impl Iterator<Item = Group> {
        Category::ALL.into_iter().map(Group::Category)
    }

    /// Table 1's groups, then the categories.
    pub fn every() -> impl Iterator<Item = Group> {
        Self::TABLE.into_iter().chain(Self::categories())
    }

    /// Name in JSON, CSV and tables: `all`, `easy`, `hard`, `bed`, ….
    pub fn name(self) -> &'static str {
        match self {
            Group::All => "all",
            Group::Easy => "easy",
            Group::Hard => "hard",
            Group::Category(c) => c.name(),
        }
    }

    /// Whether an instance belongs to the group.
    pub fn contains(self, s: &InstanceScore) -> bool {
        match self {
            Group::All => true,
            Group::Easy => s.difficulty == Difficulty::Easy,
            Group::Hard => s.difficulty == Difficulty::Hard,
            Group::Category(c) => s.category == c,
        }
    }
}

/// One instance's score at one step: each metric's mean over the instance's episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstanceScore {
    /// Target category.
    pub category: Category,
    /// Easy or hard.
    pub difficulty: Difficulty,
    /// By [`Metric::ALL`] order; AMask-Occ-IoU is None without occluded pixels.
    pub values: [Option<f64>; Metric::COUNT],
}

/// Instance scores of one row at one step, by instance id.
pub type StepScores = BTreeMap<String, InstanceScore>;

/// A row's scored table, checked against the row and the dataset, as instance scores.
#[derive(Debug, Clone, PartialEq)]
pub struct RowScores {
    /// The row.
    pub row: RowName,
    /// Its predictions file.
    pub predictions: PathBuf,
    /// Episodes in the table.
    pub episodes: usize,
    /// Instance scores at steps 0..=T.
    pub steps: Vec<StepScores>,
}

/// Checks that a predictions table holds the row's view: the path kind and the PP* switch.
pub fn check_view(row: RowName, path: &Path, records: &[PredictionRecord]) -> Result<()> {
    if records.is_empty() {
        return Err(Error::Predictions {
            path: path.to_path_buf(),
            row: None,
            message: format!("no predictions (row {})", row.name()),
        });
    }
    for (i, r) in records.iter().enumerate() {
        let message = if r.path_kind != row.test_kind() {
            format!(
                "{} path, but row {} tests on {} paths",
                r.path_kind.name(),
                row.name(),
                row.test_kind().name()
            )
        } else if r.replicated != row.replicated() {
            format!(
                "replicated = {}, but row {} wants {}",
                r.replicated,
                row.name(),
                row.replicated()
            )
        } else {
            continue;
        };
        return Err(Error::Predictions {
            path: path.to_path_buf(),
            row: Some(i),
            message,
        });
    }
    Ok(())
}

/// Reduces a scored table to instance scores at every step 0..=`last_step`, after checking
/// that each instance has its episodes (RP: every random path of the instance, else exactly one)
/// and each episode its steps (0..=T; step 0 for a single-frame row).
pub fn row_scores(
    row: RowName,
    path: &Path,
    scored: &[ScoredStep],
    truth: &SplitTruth,
    last_step: u32,
) -> Result<RowScores> {
    let perr = |message: String| Error::Predictions {
        path: path.to_path_buf(),
        row: None,
        message,
    };
    // instance → episode (path index) → step → scores
    let mut tree: BTreeMap<&str, BTreeMap<u32, BTreeMap<u32, &Scores>>> = BTreeMap::new();
    for s in scored {
        tree.entry(&s.instance_id)
            .or_default()
            .entry(s.path_index)
            .or_default()
            .insert(s.step, &s.scores);
    }
    let want_steps: BTreeSet<u32> = if row.single_frame() {
        BTreeSet::from([0])
    } else {
        (0..=last_step).collect()
    };
    let mut steps = vec![StepScores::new(); last_step as usize + 1];
    let mut episodes = 0;
    for (id, eps) in &tree {
        let it = truth
            .instances
            .get(*id)
            .ok_or_else(|| perr(format!("instance {id} is not in the dataset")))?;
        let want = if row == RowName::SpRp {
            it.random_paths as usize
        } else {
            1
        };
        if eps.len() != want {
            return Err(perr(format!(
                "instance {id} has {} {} episodes, row {} wants {want}",
                eps.len(),
                row.test_kind().name(),
                row.name()
            )));
        }
        for (k, by_step) in eps {
            let have: BTreeSet<u32> = by_step.keys().copied().collect();
            if !want_steps.is_subset(&have) || (!row.single_frame() && have != want_steps) {
                return Err(perr(format!(
                    "episode {id} {}-{k} has steps {:?}, row {} wants {:?}",
                    row.test_kind().name(),
                    have,
                    row.name(),
                    want_steps
                )));
            }
        }
        episodes += eps.len();
        for (t, out) in steps.iter_mut().enumerate() {
            let at = if row.single_frame() { 0 } else { t as u32 };
            // One value per metric by construction: a metric added to `Metric::ALL` is filled
            // here without a second list to keep in step.
            let values = Metric::ALL.map(|m| {
                let xs: Vec<f64> = eps.values().filter_map(|e| m.of(e[&at])).collect();
                (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
            });
            out.insert(
                id.to_string(),
                InstanceScore {
                    category: it.category,
                    difficulty: it.difficulty,
                    values,
                },
            );
        }
    }
    Ok(RowScores {
        row,
        predictions: path.to_path_buf(),
        episodes,
        steps,
    })
}

/// The values of metric `m` over the instances of group `g` (instances where it is undefined
/// left out).
pub fn values(scores: &StepScores, m: Metric, g: Group) -> Vec<f64> {
    scores
        .values()
        .filter(|s| g.contains(s))
        .filter_map(|s| s.values[m.index()])
        .collect()
}

/// One row of the evaluation: every metric over every group at the evaluated step.
#[derive(Debug, Clone, PartialEq)]
pub struct RowResult {
    /// The row.
    pub row: RowName,
    /// Its predictions file.
    pub predictions: PathBuf,
    /// Episodes scored.
    pub episodes: usize,
    /// Instances scored.
    pub instances: usize,
    /// Instances without occluded pixels, left out of AMask-Occ-IoU.
    pub occ_excluded: usize,
    /// Mean and interval per (metric, group); absent where the group has no instance.
    pub cells: BTreeMap<(Metric, Group), Estimate>,
    /// Means per step 0..=T for Table 1's groups (None where the group is empty).
    pub per_step: BTreeMap<(Metric, Group), Vec<Option<f64>>>,
}

impl RowResult {
    /// The mean of a cell, if any instance is in it.
    pub fn mean(&self, m: Metric, g: Group) -> Option<f64> {
        self.cells.get(&(m, g)).map(|e| e.mean)
    }
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Aggregates a row at `step` (bootstrap intervals for every cell) and its per-step means.
pub fn aggregate(s: &RowScores, step: u32, b: &Bootstrap) -> RowResult {
    let at = &s.steps[step as usize];
    let mut cells = BTreeMap::new();
    for m in Metric::ALL {
        for g in Group::every() {
            let label = format!("{} {} {}", s.row.name(), m.key(), g.name());
            if let Some(e) = mean_ci(&values(at, m, g), b, &label) {
                cells.insert((m, g), e);
            }
        }
    }
    let mut per_step = BTreeMap::new();
    for m in Metric::ALL {
        for g in Group::TABLE {
            let curve = s.steps.iter().map(|t| mean(&values(t, m, g))).collect();
            per_step.insert((m, g), curve);
        }
    }
    RowResult {
        row: s.row,
        predictions: s.predictions.clone(),
        episodes: s.episodes,
        instances: at.len(),
        occ_excluded: at
            .values()
            .filter(|x| x.values[Metric::OccIou.index()].is_none())
            .count(),
        cells,
        per_step,
    }
}

/// A paired difference `a − b` over the instances both rows scored.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// Minuend row.
    pub a: RowName,
    /// Subtrahend row.
    pub b: RowName,
    /// Instances common to both rows.
    pub instances: usize,
    /// Mean difference and interval per (metric, Table 1 group).
    pub cells: BTreeMap<(Metric, Group), Estimate>,
}

/// The paired difference of rows `a` and `b` at `step`.
pub fn pair(a: &RowScores, b: &RowScores, step: u32, bs: &Bootstrap) -> PairResult {
    let (sa, sb) = (&a.steps[step as usize], &b.steps[step as usize]);
    let label = format!("{} - {}", a.row.name(), b.row.name());
    let (instances, cells) = paired_cells(sa, sb, &label, bs);
    PairResult {
        a: a.row,
        b: b.row,
        instances,
        cells,
    }
}

/// Paired differences `a − b` over the instances both score sets hold, per (metric, Table 1
/// group), with their bootstrap intervals (the resampling stream named by `label`).
pub(crate) fn paired_cells(
    sa: &StepScores,
    sb: &StepScores,
    label: &str,
    bs: &Bootstrap,
) -> (usize, BTreeMap<(Metric, Group), Estimate>) {
    let common: Vec<(&InstanceScore, &InstanceScore)> = sa
        .iter()
        .filter_map(|(id, x)| sb.get(id).map(|y| (x, y)))
        .collect();
    let mut cells = BTreeMap::new();
    for m in Metric::ALL {
        let i = m.index();
        for g in Group::TABLE {
            let pairs: Vec<(f64, f64)> = common
                .iter()
                .filter(|(x, _)| g.contains(x))
                .filter_map(|(x, y)| Some((x.values[i]?, y.values[i]?)))
                .collect();
            let label = format!("{label} {} {}", m.key(), g.name());
            if let Some(e) = paired_ci(&pairs, bs, &label) {
                cells.insert((m, g), e);
            }
        }
    }
    (common.len(), cells)
}

/// What a within-model control compares: each isolates moving from everything else a row
/// pair of Table 1 also changes (the model, its training length, the frames' count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlKind {
    /// One model, the same number of frames: row `a` moves, row `b` sees its first frame
    /// replicated (SP/SP − SP/PP*, AP/AP − AP/PP*).
    Moving {
        /// The moving row.
        a: RowName,
        /// The same model on the replicated first frame.
        b: RowName,
    },
    /// One row, its prediction after step `to` minus after step `from` (0): what the steps
    /// taken added.
    Steps {
        /// The moving row.
        row: RowName,
        /// Earlier step.
        from: u32,
        /// Later step.
        to: u32,
    },
}

impl ControlKind {
    /// Label in tables and JSON: `SP/SP - SP/PP*`, `SP/SP: step 10 - step 0`.
    pub fn label(self) -> String {
        match self {
            ControlKind::Moving { a, b } => format!("{} - {}", a.name(), b.name()),
            ControlKind::Steps { row, from, to } => {
                format!("{}: step {to} - step {from}", row.name())
            }
        }
    }
}

/// A control's paired differences.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlResult {
    /// What is compared.
    pub kind: ControlKind,
    /// Instances in both score sets.
    pub instances: usize,
    /// Mean difference and interval per (metric, Table 1 group).
    pub cells: BTreeMap<(Metric, Group), Estimate>,
}

/// The moving-gain controls at equal frame count: (moving row, its model on frame 0 replicated).
/// SP/RP − SP/PP* asks the paper's "even random moves help" of one model.
pub const MOVING_CONTROLS: [(RowName, RowName); 3] = [
    (RowName::SpSp, RowName::SpPpStar),
    (RowName::SpRp, RowName::SpPpStar),
    (RowName::ApAp, RowName::ApPpStar),
];

/// The within-model controls of the rows present at `step`: [`MOVING_CONTROLS`] whose rows are
/// both there, then every moving row's step-`step` minus step-0 (none at step 0).
pub fn controls(rows: &[RowScores], step: u32, bs: &Bootstrap) -> Vec<ControlResult> {
    let find = |r: RowName| rows.iter().find(|s| s.row == r);
    let mut out = Vec::new();
    for (a, b) in MOVING_CONTROLS {
        if let (Some(ra), Some(rb)) = (find(a), find(b)) {
            let kind = ControlKind::Moving { a, b };
            let (sa, sb) = (&ra.steps[step as usize], &rb.steps[step as usize]);
            let (instances, cells) = paired_cells(sa, sb, &kind.label(), bs);
            out.push(ControlResult {
                kind,
                instances,
                cells,
            });
        }
    }
    if step > 0 {
        for r in rows.iter().filter(|r| r.row.moves()) {
            let kind = ControlKind::Steps {
                row: r.row,
                from: 0,
                to: step,
            };
            let (instances, cells) =
                paired_cells(&r.steps[step as usize], &r.steps[0], &kind.label(), bs);
            out.push(ControlResult {
                kind,
                instances,
                cells,
            });
        }
    }
    out
}

/// The differences computed when `rows.json` names none, each answering one of the paper's
/// questions: more unlabeled data (SP/PP − PP/PP), recurrence alone (SP/PP* − SP/PP), moving at
/// test (SP/SP − SP/PP), strategic moves (SP/SP − SP/RP, SP/AP − SP/RP), the learned policy
/// against the oracle path (SP/AP − SP/SP), fine-tuning on active paths (AP/AP − SP/AP) and
/// embodiment overall (AP/AP − PP/PP). Pairs with an absent row are skipped.
pub const DEFAULT_PAIRS: [(RowName, RowName); 9] = [
    (RowName::SpPp, RowName::PpPp),
    (RowName::SpPpStar, RowName::SpPp),
    (RowName::SpSp, RowName::SpPp),
    (RowName::SpSp, RowName::SpRp),
    (RowName::SpAp, RowName::SpRp),
    (RowName::SpAp, RowName::SpSp),
    (RowName::ApAp, RowName::SpAp),
    (RowName::ApAp, RowName::SpSp),
    (RowName::ApAp, RowName::PpPp),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predictions::InstanceTruth;
    use evr_core::bbox::PixelBox;
    use evr_core::canvas::Canvas;
    use evr_core::profile::Split;
    use evr_core::shards::Rle;

    fn truth(ids: &[(&str, Category, Difficulty)]) -> SplitTruth {
        let instances = ids
            .iter()
            .map(|&(id, category, difficulty)| {
                let it = InstanceTruth {
                    category,
                    difficulty,
                    random_paths: 2,
                    amodal_box: PixelBox::EMPTY,
                    amodal_mask: Rle::empty(1, 1),
                    visible_mask: Rle::empty(1, 1),
                };
                (id.to_string(), it)
            })
            .collect();
        SplitTruth {
            dir: "d".into(),
            split: Split::Test,
            canvas: Canvas {
                width: 1,
                height: 1,
                border: 0,
            },
            instances,
        }
    }

    fn sc(class_hit: f32, iou: f32, occ: Option<f32>) -> Scores {
        Scores {
            class_hit,
            box_iou: iou,
            mask_iou: iou,
            occ_iou: occ,
            occ_coverage: occ,
        }
    }

    fn step(id: &str, kind: PathKind, k: u32, t: u32, s: Scores) -> ScoredStep {
        ScoredStep {
            instance_id: id.into(),
            path_kind: kind,
            path_index: k,
            step: t,
            predicted: evr_core::categories::Category::Bed,
            scores: s,
        }
    }

    /// Equal up to the f32 rounding of the scores.
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-6
    }

    #[test]
    fn random_paths_are_averaged_before_instances() {
        let t = truth(&[
            ("a", Category::Bed, Difficulty::Easy),
            ("b", Category::Sofa, Difficulty::Hard),
        ]);
        let r = PathKind::Random;
        // a: class 1 and 0 → 0.5, IoU 0.2 and 0.4 → 0.3; b: class 1, IoU 0.9. Row: class
        // 0.75, IoU 0.6 (easy = a, hard = b).
        let scored = vec![
            step("a", r, 0, 0, sc(1.0, 0.2, None)),
            step("a", r, 1, 0, sc(0.0, 0.4, None)),
            step("b", r, 0, 0, sc(1.0, 1.0, Some(0.5))),
            step("b", r, 1, 0, sc(1.0, 0.8, Some(0.25))),
        ];
        let rs = row_scores(RowName::SpRp, Path::new("p"), &scored, &t, 0).unwrap();
        assert_eq!(rs.episodes, 4);
        let a = &rs.steps[0]["a"];
        assert_eq!(a.values[0], Some(0.5));
        assert!(close(a.values[1].unwrap(), 0.3));
        assert_eq!(a.values[3], None, "no occluded pixels");
        let res = aggregate(&rs, 0, &Bootstrap::default());
        assert!(close(res.mean(Metric::ClassAcc, Group::All).unwrap(), 0.75));
        assert!(close(res.mean(Metric::BoxIou, Group::All).unwrap(), 0.6));
        assert!(close(res.mean(Metric::BoxIou, Group::Easy).unwrap(), 0.3));
        assert!(close(res.mean(Metric::BoxIou, Group::Hard).unwrap(), 0.9));
        assert!(close(
            res.mean(Metric::BoxIou, Group::Category(Category::Sofa))
                .unwrap(),
            0.9
        ));
        assert_eq!(
            res.mean(Metric::BoxIou, Group::Category(Category::Desk)),
            None
        );
        // AMask-Occ-IoU leaves a out and counts it.
        assert_eq!(res.occ_excluded, 1);
        let occ = res.cells[&(Metric::OccIou, Group::All)];
        assert_eq!(occ.n, 1);
        assert!(close(occ.mean, 0.375));
        assert_eq!(res.cells.get(&(Metric::OccIou, Group::Easy)), None);
        assert_eq!(res.cells[&(Metric::ClassAcc, Group::All)].n, 2);
    }

    #[test]
    fn unequal_path_counts_average_per_instance_not_per_episode() {
        let mut t = truth(&[
            ("a", Category::Bed, Difficulty::Easy),
            ("b", Category::Bed, Difficulty::Easy),
        ]);
        t.instances.get_mut("a").unwrap().random_paths = 3;
        t.instances.get_mut("b").unwrap().random_paths = 1;
        let r = PathKind::Random;
        let scored = vec![
            step("a", r, 0, 0, sc(0.0, 0.0, None)),
            step("a", r, 1, 0, sc(0.0, 0.0, None)),
            step("a", r, 2, 0, sc(0.0, 0.0, None)),
            step("b", r, 0, 0, sc(1.0, 1.0, None)),
        ];
        let rs = row_scores(RowName::SpRp, Path::new("p"), &scored, &t, 0).unwrap();
        let res = aggregate(&rs, 0, &Bootstrap::default());
        // Per instance: (0 + 1) / 2; per episode it would be 1/4.
        assert!(close(res.mean(Metric::ClassAcc, Group::All).unwrap(), 0.5));
    }

    #[test]
    fn steps_are_checked_and_single_frame_rows_hold_step_zero() {
        let t = truth(&[("a", Category::Bed, Difficulty::Easy)]);
        let s = PathKind::Shortest;
        let pp = vec![step("a", s, 0, 0, sc(1.0, 0.5, None))];
        let rs = row_scores(RowName::PpPp, Path::new("p"), &pp, &t, 2).unwrap();
        assert_eq!(rs.steps.len(), 3);
        assert_eq!(rs.steps[2]["a"].values[1], Some(0.5));
        let res = aggregate(&rs, 2, &Bootstrap::default());
        assert_eq!(
            res.per_step[&(Metric::BoxIou, Group::All)],
            vec![Some(0.5); 3]
        );
        assert_eq!(res.per_step[&(Metric::BoxIou, Group::Hard)], vec![None; 3]);
        // A moving row needs every step 0..=T of every episode.
        let e = row_scores(RowName::SpSp, Path::new("p.parquet"), &pp, &t, 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.parquet") && e.contains("steps {0}"), "{e}");
        let sp: Vec<_> = (0..=2)
            .map(|k| step("a", s, 0, k, sc(1.0, k as f32 / 2.0, None)))
            .collect();
        let rs = row_scores(RowName::SpSp, Path::new("p"), &sp, &t, 2).unwrap();
        let res = aggregate(&rs, 1, &Bootstrap::default());
        assert_eq!(res.mean(Metric::BoxIou, Group::All), Some(0.5));
        assert_eq!(
            res.per_step[&(Metric::BoxIou, Group::All)],
            vec![Some(0.0), Some(0.5), Some(1.0)]
        );
        // Two shortest episodes of one instance, or a missing random path, are errors.
        let mut two = sp.clone();
        two.push(step("a", s, 1, 0, sc(1.0, 1.0, None)));
        let e = row_scores(RowName::SpSp, Path::new("p"), &two, &t, 2).unwrap_err();
        assert!(e.to_string().contains("has 2 shortest episodes"), "{e}");
        let rp = vec![step("a", PathKind::Random, 0, 0, sc(1.0, 1.0, None))];
        let e = row_scores(RowName::SpRp, Path::new("p"), &rp, &t, 0).unwrap_err();
        assert!(e.to_string().contains("wants 2"), "{e}");
    }

    #[test]
    fn view_checks_name_the_row() {
        let rec = PredictionRecord {
            instance_id: "a".into(),
            split: Split::Test,
            path_kind: PathKind::Shortest,
            path_index: 0,
            replicated: false,
            step: 0,
            class_probs: vec![0.125; 8],
            amodal_box: PixelBox::EMPTY,
            amodal_mask: Rle::empty(1, 1),
        };
        let p = Path::new("p");
        check_view(RowName::SpSp, p, std::slice::from_ref(&rec)).unwrap();
        let e = check_view(RowName::SpRp, p, std::slice::from_ref(&rec)).unwrap_err();
        assert!(e.to_string().contains("row SP/RP tests on random"), "{e}");
        let e = check_view(RowName::SpPpStar, p, std::slice::from_ref(&rec)).unwrap_err();
        assert!(e.to_string().contains("replicated = false"), "{e}");
        assert!(check_view(RowName::SpSp, p, &[]).is_err());
    }

    #[test]
    fn paired_differences_use_common_instances() {
        let t = truth(&[
            ("a", Category::Bed, Difficulty::Easy),
            ("b", Category::Bed, Difficulty::Hard),
            ("c", Category::Bed, Difficulty::Hard),
        ]);
        let s = PathKind::Shortest;
        let pp = vec![
            step("a", s, 0, 0, sc(0.0, 0.5, Some(0.5))),
            step("b", s, 0, 0, sc(1.0, 0.25, None)),
            step("c", s, 0, 0, sc(1.0, 0.0, None)),
        ];
        let sp = vec![
            step("a", s, 0, 0, sc(1.0, 0.75, Some(1.0))),
            step("b", s, 0, 0, sc(1.0, 0.75, None)),
        ];
        let b = row_scores(RowName::PpPp, Path::new("pp"), &pp, &t, 0).unwrap();
        let a = row_scores(RowName::SpSp, Path::new("sp"), &sp, &t, 0).unwrap();
        let d = pair(&a, &b, 0, &Bootstrap::default());
        assert_eq!((d.a, d.b, d.instances), (RowName::SpSp, RowName::PpPp, 2));
        let all = d.cells[&(Metric::BoxIou, Group::All)];
        assert_eq!(all.n, 2);
        assert!(close(all.mean, 0.375));
        assert!(all.lo <= all.mean && all.mean <= all.hi);
        assert!(close(d.cells[&(Metric::ClassAcc, Group::Easy)].mean, 1.0));
        assert!(close(d.cells[&(Metric::ClassAcc, Group::Hard)].mean, 0.0));
        assert_eq!(d.cells[&(Metric::OccIou, Group::All)].n, 1);
        assert!(!d.cells.contains_key(&(Metric::OccIou, Group::Hard)));
    }

    #[test]
    fn row_names_round_trip() {
        for r in RowName::ALL {
            assert_eq!(RowName::from_name(r.name()), Some(r));
        }
        assert_eq!(RowName::from_name("SP/XX"), None);
        assert_eq!(RowName::SpPpStar.test(), "Passive*");
        assert!(RowName::SpRp.moves() && !RowName::SpPpStar.moves());
        let ap_star = RowName::ApPpStar;
        assert!(!ap_star.in_table1() && !ap_star.moves() && ap_star.replicated());
        assert_eq!(ap_star.test_kind(), PathKind::Active);
        assert_eq!(RowName::ALL.iter().filter(|r| r.in_table1()).count(), 7);
    }

    #[test]
    fn controls_pair_one_model_moving_against_its_replicated_frame_and_step_t_against_zero() {
        let t = truth(&[
            ("a", Category::Bed, Difficulty::Easy),
            ("b", Category::Sofa, Difficulty::Hard),
        ]);
        let (sh, act) = (PathKind::Shortest, PathKind::Active);
        // SP/SP's box IoU rises 0.2 → 0.6 (a) and 0.4 → 0.5 (b) over steps 0..2.
        let curve = |id: &str, kind, lo: f32, hi: f32| -> Vec<ScoredStep> {
            (0..=2)
                .map(|k| {
                    let x = lo + (hi - lo) * k as f32 / 2.0;
                    step(id, kind, 0, k, sc(1.0, x, Some(x)))
                })
                .collect()
        };
        let mut sp = curve("a", sh, 0.2, 0.6);
        sp.extend(curve("b", sh, 0.4, 0.5));
        let mut star = curve("a", sh, 0.25, 0.25);
        star.extend(curve("b", sh, 0.5, 0.5));
        let rows = [
            row_scores(RowName::SpSp, Path::new("sp"), &sp, &t, 2).unwrap(),
            row_scores(RowName::SpPpStar, Path::new("st"), &star, &t, 2).unwrap(),
            row_scores(
                RowName::ApAp,
                Path::new("ap"),
                &curve("a", act, 0.5, 0.5),
                &t,
                2,
            )
            .unwrap(),
        ];
        let c = controls(&rows, 2, &Bootstrap::default());
        // AP/AP has no AP/PP*: only SP's moving control, then one step control per moving row.
        let labels: Vec<String> = c.iter().map(|x| x.kind.label()).collect();
        assert_eq!(
            labels,
            [
                "SP/SP - SP/PP*",
                "SP/SP: step 2 - step 0",
                "AP/AP: step 2 - step 0"
            ]
        );
        // (0.6 − 0.25 + 0.5 − 0.5) / 2 at equal frames; (0.4 + 0.1) / 2 over the steps.
        let mv = c[0].cells[&(Metric::BoxIou, Group::All)];
        assert!(close(mv.mean, 0.175) && mv.n == 2, "{mv:?}");
        assert!(close(c[0].cells[&(Metric::BoxIou, Group::Hard)].mean, 0.0));
        assert!(close(c[1].cells[&(Metric::MaskIou, Group::All)].mean, 0.25));
        assert!(close(c[1].cells[&(Metric::OccIou, Group::Easy)].mean, 0.4));
        assert!(close(c[2].cells[&(Metric::BoxIou, Group::All)].mean, 0.0));
        assert_eq!(c[2].instances, 1);
        // At step 0 the step controls are empty, so left out.
        assert_eq!(controls(&rows, 0, &Bootstrap::default()).len(), 1);
    }

    #[test]
    fn row_definitions_give_the_paper_labels_views_and_folders() {
        // (row, train, test, stored kind, single frame, moves, predictions folder)
        let want = [
            (
                "PP/PP", "Passive", "Passive", "shortest", true, false, "pp-pp",
            ),
            (
                "SP/PP",
                "ShortestPath",
                "Passive",
                "shortest",
                true,
                false,
                "sp-pp",
            ),
            (
                "SP/PP*",
                "ShortestPath",
                "Passive*",
                "shortest",
                false,
                false,
                "sp-ppstar",
            ),
            (
                "SP/RP",
                "ShortestPath",
                "RandomPath",
                "random",
                false,
                true,
                "sp-rp",
            ),
            (
                "SP/SP",
                "ShortestPath",
                "ShortestPath",
                "shortest",
                false,
                true,
                "sp-sp",
            ),
            (
                "SP/AP",
                "ShortestPath",
                "ActivePath",
                "active",
                false,
                true,
                "sp-ap",
            ),
            (
                "AP/AP",
                "ActivePath",
                "ActivePath",
                "active",
                false,
                true,
                "ap-ap",
            ),
            (
                "AP/PP*",
                "ActivePath",
                "Passive*",
                "active",
                false,
                false,
                "ap-ppstar",
            ),
        ];
        for (r, w) in RowName::ALL.into_iter().zip(want) {
            let got = (
                r.name(),
                r.train(),
                r.test(),
                r.test_kind().name(),
                r.single_frame(),
                r.moves(),
                r.predictions_dir(),
            );
            assert_eq!(got, w);
            assert_eq!(RowName::from_name(r.name()), Some(r));
            assert_eq!(r.replicated(), r.name().ends_with('*'));
        }
    }
}
