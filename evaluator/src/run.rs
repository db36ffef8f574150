//! An evaluation run: `rows.json` in a directory names the dataset and one predictions table
//! per Table 1 row; [`evaluate_run`] scores them, aggregates them and writes `results/`. Nothing
//! is retrained: saved predictions are the only input besides the dataset.
use crate::bootstrap::Bootstrap;
use crate::error::{Error, Result};
use crate::evaluation::{Computed, Evaluation};
use crate::paper_figures::{PathSet, load_trajectories};
use crate::path_types::{self, PathType, PathTypes};
use crate::predictions::{SplitTruth, load_truth, score_records};
use crate::protocol::{self, DEFAULT_PAIRS, RowName};
use evr_core::categories::Category;
use evr_core::profile::Split;
use evr_core::shards::manifest::sha256_file;
use evr_core::shards::{MANIFEST_FILE, Manifest, PathKind, PredictionRecord, read_file};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The run file's name inside a run directory.
pub const RUN_FILE: &str = "rows.json";
/// The output folder inside a run directory.
pub const RESULTS_DIR: &str = "results";

/// `rows.json`, the run file (`docs/evaluation.md`): what `evr reproduce` writes and
/// `evr eval` reads. Relative paths are taken from the run directory; [`parse_run`] checks
/// the fields and resolves them into a [`RunSpec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunFile {
    /// Dataset directory (holding `dataset.json`); may be left to `evr eval --data`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<PathBuf>,
    /// The rollout directory whose active paths the path figures show.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout: Option<PathBuf>,
    /// The rows, each a name of [`RowName`] and its predictions table.
    pub rows: Vec<RunRow>,
    /// Paired differences `[a, b]` (`a − b`); default [`DEFAULT_PAIRS`] of the rows present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pairs: Option<Vec<[String; 2]>>,
    /// Interval settings (left out when they are [`Bootstrap::default`]).
    #[serde(default, skip_serializing_if = "is_default")]
    pub bootstrap: Bootstrap,
    /// The policy's reward weights, for its return on test (`policy_reward`); absent: not
    /// reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward: Option<crate::policy_reward::RewardWeights>,
    /// The SP model's predictions on the untrained policy's paths (one table per training
    /// seed, as the rows): the policy's return against its own start (`policy_reward`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub untrained: Option<Tables>,
}

fn is_default(b: &Bootstrap) -> bool {
    *b == Bootstrap::default()
}

/// One row of `rows.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRow {
    /// The row's short name ([`RowName::name`]: `SP/PP*`).
    pub name: String,
    /// Its predictions table, or a list of them: one per training seed.
    pub predictions: Tables,
}

/// A row's predictions: one table (a string in JSON) or one per training seed (a list).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Tables {
    /// One model.
    One(PathBuf),
    /// One model per training seed, in seed order (the same order in every row).
    Seeds(Vec<PathBuf>),
}

impl Tables {
    /// The tables in seed order.
    pub fn paths(&self) -> &[PathBuf] {
        match self {
            Tables::One(p) => std::slice::from_ref(p),
            Tables::Seeds(ps) => ps,
        }
    }
}

impl RunRow {
    /// The entry of `row`, its predictions at `predictions`.
    pub fn new(row: RowName, predictions: impl Into<PathBuf>) -> RunRow {
        RunRow {
            name: row.name().into(),
            predictions: Tables::One(predictions.into()),
        }
    }

    /// The entry of `row` with one table per training seed (a single one written as a string).
    pub fn seeds(row: RowName, mut tables: Vec<PathBuf>) -> RunRow {
        let predictions = match tables.len() {
            1 => Tables::One(tables.remove(0)),
            _ => Tables::Seeds(tables),
        };
        RunRow {
            name: row.name().into(),
            predictions,
        }
    }
}

/// Writes `f` as `DIR/rows.json` (pretty JSON, through a temporary file and a rename); returns
/// the path written.
pub fn write_run(dir: &Path, f: &RunFile) -> Result<PathBuf> {
    let path = dir.join(RUN_FILE);
    let text = serde_json::to_string_pretty(f).map_err(|e| Error::Output {
        path: path.clone(),
        message: e.to_string(),
    })?;
    evr_core::error::write_atomic(&path, format!("{text}\n").as_bytes())?;
    Ok(path)
}

/// One Table 1 row of a run: its name and predictions file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowSpec {
    /// The row.
    pub row: RowName,
    /// Its predictions table (resolved against the run directory); the first seed's.
    pub predictions: PathBuf,
    /// The tables of the further training seeds, in seed order.
    pub other_seeds: Vec<PathBuf>,
}

impl RowSpec {
    /// Every table in seed order (the first is `predictions`).
    pub fn tables(&self) -> impl Iterator<Item = &PathBuf> {
        std::iter::once(&self.predictions).chain(&self.other_seeds)
    }
}

/// A run, resolved: the dataset, the rows in the paper's order, the differences to compute.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Dataset directory (holding `dataset.json`).
    pub data: PathBuf,
    /// The rows present.
    pub rows: Vec<RowSpec>,
    /// Paired differences `a − b`.
    pub pairs: Vec<(RowName, RowName)>,
    /// Interval settings.
    pub bootstrap: Bootstrap,
    /// The policy's reward weights, if `rows.json` names them.
    pub reward: Option<crate::policy_reward::RewardWeights>,
    /// The SP model's tables on the untrained policy's paths, per seed (empty: none).
    pub untrained: Vec<PathBuf>,
    /// The rollout directory (`evr rollout`) whose active paths the action and distance
    /// figures show, if any (resolved against the run directory).
    pub rollout: Option<PathBuf>,
}

/// Parses `rows.json` text; relative paths are taken from `dir`, `data` (if given) replaces
/// the file's dataset, `origin` names the file in errors.
pub fn parse_run(text: &str, dir: &Path, data: Option<&Path>, origin: &Path) -> Result<RunSpec> {
    let err = |field: &str, message: String| Error::RunField {
        path: origin.to_path_buf(),
        field: field.into(),
        message,
    };
    let f: RunFile = serde_json::from_str(text).map_err(|e| Error::RunFile {
        path: origin.to_path_buf(),
        message: format!("not a run file ({e}); see docs/evaluation.md"),
    })?;
    let data = match (data, f.data) {
        (Some(d), _) => d.to_path_buf(),
        (None, Some(d)) => dir.join(d),
        (None, None) => {
            return Err(err("data", "missing (or pass --data)".into()));
        }
    };
    if f.rows.is_empty() {
        return Err(err("rows", "no rows".into()));
    }
    let mut rows: Vec<RowSpec> = Vec::new();
    for (i, r) in f.rows.iter().enumerate() {
        let row = RowName::from_name(&r.name).ok_or_else(|| {
            err(
                &format!("rows[{i}].name"),
                format!("unknown row {:?} (want one of {})", r.name, names()),
            )
        })?;
        if rows.iter().any(|x| x.row == row) {
            return Err(err(&format!("rows[{i}].name"), format!("{} twice", r.name)));
        }
        let tables: Vec<PathBuf> = r.predictions.paths().iter().map(|p| dir.join(p)).collect();
        let Some((first, others)) = tables.split_first() else {
            return Err(err(
                &format!("rows[{i}].predictions"),
                "an empty list".into(),
            ));
        };
        if let Some(r0) = rows.first() {
            let want = r0.other_seeds.len() + 1;
            if tables.len() != want {
                return Err(err(
                    &format!("rows[{i}].predictions"),
                    format!(
                        "{} tables, but rows[0] has {want} (one per training seed in each row)",
                        tables.len()
                    ),
                ));
            }
        }
        rows.push(RowSpec {
            row,
            predictions: first.clone(),
            other_seeds: others.to_vec(),
        });
    }
    let untrained_tables: Vec<PathBuf> = f.untrained.as_ref().map_or(Vec::new(), |t| {
        t.paths().iter().map(|p| dir.join(p)).collect()
    });
    if let (Some(r0), false) = (rows.first(), untrained_tables.is_empty()) {
        let want = r0.other_seeds.len() + 1;
        if untrained_tables.len() != want {
            return Err(err(
                "untrained",
                format!(
                    "{} tables, but rows[0] has {want} (one per training seed)",
                    untrained_tables.len()
                ),
            ));
        }
    }
    rows.sort_by_key(|r| r.row);
    let present = |r: RowName| rows.iter().any(|x| x.row == r);
    let pairs = match f.pairs {
        None => DEFAULT_PAIRS
            .into_iter()
            .filter(|&(a, b)| present(a) && present(b))
            .collect(),
        Some(ps) => {
            let mut out = Vec::new();
            for (i, [a, b]) in ps.iter().enumerate() {
                let get = |s: &String| {
                    RowName::from_name(s)
                        .filter(|&r| present(r))
                        .ok_or_else(|| {
                            err(
                                &format!("pairs[{i}]"),
                                format!("{s:?} is not one of this run's rows"),
                            )
                        })
                };
                let (a, b) = (get(a)?, get(b)?);
                if a == b {
                    return Err(err(&format!("pairs[{i}]"), "a row against itself".into()));
                }
                out.push((a, b));
            }
            out
        }
    };
    Ok(RunSpec {
        data,
        rows,
        pairs,
        bootstrap: f.bootstrap,
        rollout: f.rollout.map(|r| dir.join(r)),
        reward: f.reward,
        untrained: untrained_tables,
    })
}

fn names() -> String {
    RowName::ALL.map(RowName::name).join(", ")
}

/// Loads `DIR/rows.json`.
pub fn load_run(dir: &Path, data: Option<&Path>) -> Result<RunSpec> {
    let path = dir.join(RUN_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::RunFile {
        path: path.clone(),
        message: format!("cannot read: {e}"),
    })?;
    parse_run(&text, dir, data, &path)
}

/// Scores and aggregates a run at `step` (default: the episodes' last step T).
pub fn evaluate(spec: &RunSpec, step: Option<u32>) -> Result<Computed> {
    let manifest = Manifest::load_dir(&spec.data)?;
    let manifest_sha256 = sha256_file(&spec.data.join(MANIFEST_FILE))?;
    let last_step = u32::try_from(manifest.profile.nav.steps).unwrap_or(u32::MAX);
    let step = step.unwrap_or(last_step);
    if step > last_step {
        return Err(Error::Step {
            step,
            last: last_step,
        });
    }
    let mut truth: Option<SplitTruth> = None;
    let mut scored = Vec::new();
    // per_seed[k][i]: seed k's scores of row i.
    let seeds = spec.rows.first().map_or(1, |r| r.other_seeds.len() + 1);
    let mut per_seed: Vec<Vec<protocol::RowScores>> = vec![Vec::new(); seeds];
    let mut confusions = Vec::new();
    // The episodes' path types of the split rows, loaded once per source (dataset, rollout).
    let mut types = PathTypes::new();
    let mut typed_sources: Vec<PathBuf> = Vec::new();
    let mut typed_per_seed: BTreeMap<(RowName, PathType), Vec<protocol::RowScores>> =
        BTreeMap::new();
    for r in &spec.rows {
        let mut confusion = crate::confusion::Confusion::default();
        for (k, table) in r.tables().enumerate() {
            let records = read_file::<PredictionRecord>(table)?;
            protocol::check_view(r.row, table, &records)?;
            // The first row fixes the split; the others must match it (score_records checks).
            let t = match truth.take() {
                Some(t) => t,
                None => load_truth(&spec.data, &manifest, records[0].split)?,
            };
            let s = score_records(table, &records, &t)?;
            drop(records);
            confusion.add(&s, &t, step);
            let scores = protocol::row_scores(r.row, table, &s, &t, last_step)?;
            let source = match r.row.test_paths() {
                evr_core::view::Paths::Active => spec.rollout.clone(),
                _ => Some(spec.data.clone()),
            };
            let split_row = path_types::SPLIT_ROWS.iter().any(|(a, _)| *a == r.row);
            if let (true, Some(dir)) = (split_row, source) {
                if !typed_sources.contains(&dir) {
                    let m = Manifest::load_dir(&dir)?;
                    path_types::load_path_types(&dir, &m, t.split, &mut types)?;
                    typed_sources.push(dir);
                }
                for ty in PathType::ALL {
                    let typed = path_types::typed_scores(r.row, &s, &scores, &types, ty);
                    typed_per_seed.entry((r.row, ty)).or_default().push(typed);
                }
            }
            per_seed[k].push(scores);
            if k == 0 {
                // The episode-level scores file and the figures keep the first seed's tables.
                scored.push((r.row, s));
            }
            truth = Some(t);
        }
        confusions.push((r.row, confusion));
    }
    let truth = truth.ok_or_else(|| Error::RunFile {
        path: spec.data.clone(),
        message: "the run has no rows".into(),
    })?;
    // Table 1 is the seed-averaged model: each instance's score averaged over the seeds.
    let row_scores = (0..spec.rows.len())
        .map(|i| {
            let of_row: Vec<_> = per_seed.iter().map(|s| s[i].clone()).collect();
            crate::seeds::mean_over_seeds(&of_row)
        })
        .collect::<Result<Vec<_>>>()?;
    let (rows, control_rows) = row_scores
        .iter()
        .map(|s| protocol::aggregate(s, step, &spec.bootstrap))
        .partition(|r| r.row.in_table1());
    let find = |r: RowName| row_scores.iter().find(|s| s.row == r);
    let pairs = spec
        .pairs
        .iter()
        .filter_map(|&(a, b)| Some(protocol::pair(find(a)?, find(b)?, step, &spec.bootstrap)))
        .collect();
    let evaluation = Evaluation {
        profile: manifest.profile.name.clone(),
        split: truth.split,
        dataset: spec.data.clone(),
        manifest_sha256,
        step,
        last_step,
        bootstrap: spec.bootstrap,
        rows,
        control_rows,
        pairs,
        controls: protocol::controls(&row_scores, step, &spec.bootstrap),
        seeds: crate::seeds::spread(&per_seed, step),
    };
    let baselines = majority_class(&manifest, &spec.data)?
        .map(|c| crate::baselines::copy_baselines(&truth, c))
        .transpose()?;
    let mut typed = BTreeMap::new();
    for (key, seeds) in typed_per_seed {
        // The seed mean keeps the first seed's episode count (every seed has the same paths).
        typed.insert(key, crate::seeds::mean_over_seeds(&seeds)?);
    }
    let typed_controls =
        path_types::typed_controls(&typed, &row_scores, evaluation.step, &spec.bootstrap);
    let untrained = untrained_scores(spec, &truth, last_step)?;
    let policy_reward = spec.reward.and_then(|w| {
        crate::policy_reward::policy_reward(
            &row_scores,
            untrained.as_ref(),
            evaluation.step,
            &w,
            &spec.bootstrap,
        )
    });
    Ok(Computed {
        evaluation,
        typed_controls,
        policy_reward,
        scored,
        truth,
        confusions,
        baselines,
    })
}

/// The seed-averaged scores of the SP model on the untrained policy's paths (`rows.json`'s
/// `untrained`; they are active paths, checked as SP/AP's), None without them.
fn untrained_scores(
    spec: &RunSpec,
    truth: &SplitTruth,
    last_step: u32,
) -> Result<Option<protocol::RowScores>> {
    if spec.untrained.is_empty() {
        return Ok(None);
    }
    let mut per_seed = Vec::new();
    for table in &spec.untrained {
        let records = read_file::<PredictionRecord>(table)?;
        protocol::check_view(RowName::SpAp, table, &records)?;
        let s = score_records(table, &records, truth)?;
        per_seed.push(protocol::row_scores(
            RowName::SpAp,
            table,
            &s,
            truth,
            last_step,
        )?);
    }
    Ok(Some(crate::seeds::mean_over_seeds(&per_seed)?))
}

/// The most frequent category of the dataset's training instances (the lowest label on a
/// tie, as the trainer's copy baseline), None without any.
fn majority_class(manifest: &Manifest, dir: &Path) -> Result<Option<Category>> {
    let train = manifest.read_instances(dir, Split::Train)?;
    Ok(Category::most_frequent(train.iter().map(|r| r.category)))
}

/// What `evr eval` asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvalOptions {
    /// The run directory (holding `rows.json`).
    pub run: PathBuf,
    /// The step to tabulate (default T).
    pub step: Option<u32>,
    /// A dataset directory replacing `rows.json`'s `data`.
    pub data: Option<PathBuf>,
}

/// Where the outputs went: the JSON line of `evr eval`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// `DIR/results`.
    pub results: PathBuf,
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// The rows evaluated.
    pub rows: Vec<String>,
    /// Split.
    pub split: String,
    /// The tabulated step.
    pub step: u32,
}

/// The manifest of the run's `rollout`, checked to be a rollout of the run's dataset (its
/// active paths must start where the dataset's do); None without one. `origin` names
/// `rows.json` in errors: a rollout named but unusable is an error, not a silent omission.
pub fn check_rollout(spec: &RunSpec, origin: &Path) -> Result<Option<Manifest>> {
    let Some(dir) = &spec.rollout else {
        return Ok(None);
    };
    let err = |message: String| Error::RunField {
        path: origin.to_path_buf(),
        field: "rollout".into(),
        message,
    };
    let m = Manifest::load_dir(dir).map_err(|e| err(e.to_string()))?;
    let Some(info) = &m.rollout else {
        return Err(err(format!(
            "{} is not a rollout directory (its {MANIFEST_FILE} has no `rollout`)",
            dir.display()
        )));
    };
    let data = sha256_file(&spec.data.join(MANIFEST_FILE))?;
    if info.source_manifest_sha256 != data {
        return Err(err(format!(
            "{} was rolled out from another dataset (source sha256 {}, {}'s is {data})",
            dir.display(),
            info.source_manifest_sha256,
            spec.data.display()
        )));
    }
    Ok(Some(m))
}

/// The episodes of `split` the path figures show: the dataset's shortest and random paths
/// and, with a rollout (from [`check_rollout`]), its active ones. Only three columns are read.
pub fn load_paths(spec: &RunSpec, rollout: Option<&Manifest>, split: Split) -> Result<PathSet> {
    let data = Manifest::load_dir(&spec.data)?;
    let passive = [PathKind::Shortest, PathKind::Random];
    let mut kinds = load_trajectories(&spec.data, &data, split, &passive)?;
    if let (Some(dir), Some(m)) = (&spec.rollout, rollout) {
        kinds.extend(load_trajectories(dir, m, split, &[PathKind::Active])?);
    }
    Ok(PathSet {
        split: Some(split),
        kinds,
        rollout: spec.rollout.clone(),
    })
}

/// Loads the run, evaluates it and writes every output into `DIR/results/`.
pub fn evaluate_run(o: &EvalOptions) -> Result<EvalReport> {
    let spec = load_run(&o.run, o.data.as_deref())?;
    // Checked before scoring, so a wrong `rollout` fails in a second, not after the scoring.
    let rollout = check_rollout(&spec, &o.run.join(RUN_FILE))?;
    let c = evaluate(&spec, o.step)?;
    let paths = load_paths(&spec, rollout.as_ref(), c.evaluation.split)?;
    let results = o.run.join(RESULTS_DIR);
    let files = crate::results::write_all(&results, &c, &paths)?;
    Ok(EvalReport {
        results,
        files,
        rows: c
            .evaluation
            .rows
            .iter()
            .map(|r| r.row.name().to_string())
            .collect(),
        split: c.evaluation.split.name().into(),
        step: c.evaluation.step,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RunSpec> {
        parse_run(
            text,
            Path::new("/runs/x"),
            None,
            Path::new("/runs/x/rows.json"),
        )
    }

    #[test]
    fn rows_json_resolves_paths_orders_rows_and_defaults_pairs() {
        let s = parse(
            r#"{"data": "../../data/ci", "rows": [
                {"name": "AP/AP", "predictions": "ap/p.parquet"},
                {"name": "PP/PP", "predictions": "/abs/pp.parquet"},
                {"name": "SP/AP", "predictions": "sp.parquet"}]}"#,
        )
        .unwrap();
        assert_eq!(s.data, Path::new("/runs/x/../../data/ci"));
        let rows: Vec<RowName> = s.rows.iter().map(|r| r.row).collect();
        assert_eq!(rows, [RowName::PpPp, RowName::SpAp, RowName::ApAp]);
        assert_eq!(s.rows[0].predictions, Path::new("/abs/pp.parquet"));
        assert_eq!(s.rows[2].predictions, Path::new("/runs/x/ap/p.parquet"));
        assert_eq!(
            s.pairs,
            [
                (RowName::ApAp, RowName::SpAp),
                (RowName::ApAp, RowName::PpPp)
            ]
        );
        assert_eq!(s.bootstrap, Bootstrap::default());
        assert_eq!(s.rollout, None);
        let s = parse_run(
            r#"{"rows": [{"name": "SP/SP", "predictions": "a"}, {"name": "SP/RP", "predictions": "b"}],
                "pairs": [["SP/RP", "SP/SP"]], "bootstrap": {"resamples": 50},
                "rollout": "../rollout-test"}"#,
            Path::new("r"),
            Some(Path::new("d")),
            Path::new("r/rows.json"),
        )
        .unwrap();
        assert_eq!(s.data, Path::new("d"));
        assert_eq!(s.pairs, [(RowName::SpRp, RowName::SpSp)]);
        assert_eq!((s.bootstrap.resamples, s.bootstrap.seed), (50, 0));
        assert_eq!(s.rollout.as_deref(), Some(Path::new("r/../rollout-test")));
    }

    #[test]
    fn rows_json_errors_name_the_field() {
        let cases = [
            (r#"{"rows": []}"#, "field `data`"),
            (r#"{"data": "d", "rows": []}"#, "field `rows`: no rows"),
            (
                r#"{"data": "d", "rows": [{"name": "XX/PP", "predictions": "a"}]}"#,
                "field `rows[0].name`: unknown row \"XX/PP\" (want one of PP/PP,",
            ),
            (
                r#"{"data": "d", "rows": [{"name": "SP/SP", "predictions": "a"}, {"name": "SP/SP", "predictions": "b"}]}"#,
                "field `rows[1].name`: SP/SP twice",
            ),
            (
                r#"{"data": "d", "rows": [{"name": "SP/SP", "predictions": "a"}], "pairs": [["SP/SP", "AP/AP"]]}"#,
                "field `pairs[0]`: \"AP/AP\" is not one of this run's rows",
            ),
            (
                r#"{"data": "d", "rows": [{"name": "SP/SP", "predictions": ["a", "b"]}, {"name": "SP/RP", "predictions": "c"}]}"#,
                "field `rows[1].predictions`: 1 tables, but rows[0] has 2 (one per training seed",
            ),
            (
                r#"{"data": "d", "rows": [{"name": "SP/SP", "predictions": []}]}"#,
                "field `rows[0].predictions`: an empty list",
            ),
        ];
        for (text, want) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with("/runs/x/rows.json: field `"), "{e}");
            assert!(e.contains(want), "{text}: {e}");
        }
        for (text, want) in [
            (
                r#"{"data": "d", "rows": [], "extra": 1}"#,
                "unknown field `extra`",
            ),
            (
                r#"{"data": "d", "rows": [{"name": "SP/SP"}]}"#,
                "missing field `predictions`",
            ),
            ("{", "EOF"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with("/runs/x/rows.json: not a run file ("), "{e}");
            assert!(e.contains(want), "{text}: {e}");
        }
        let e = load_run(Path::new("/nonexistent-run"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("/nonexistent-run/rows.json: cannot read: "),
            "{e}"
        );
    }

    #[test]
    fn a_row_may_name_one_table_per_training_seed() {
        let s = parse(
            r#"{"data": "d", "rows": [
                {"name": "SP/SP", "predictions": ["s1/a.parquet", "s2/a.parquet", "/abs/a.parquet"]},
                {"name": "PP/PP", "predictions": ["s1/b.parquet", "s2/b.parquet", "s3/b.parquet"]}]}"#,
        )
        .unwrap();
        assert_eq!(s.rows[0].row, RowName::PpPp);
        let sp: Vec<&PathBuf> = s.rows[1].tables().collect();
        assert_eq!(
            sp,
            [
                Path::new("/runs/x/s1/a.parquet"),
                Path::new("/runs/x/s2/a.parquet"),
                Path::new("/abs/a.parquet")
            ]
        );
        assert_eq!(s.rows[1].predictions, Path::new("/runs/x/s1/a.parquet"));
        // Written back: one table as a string, several as a list.
        let one = serde_json::to_value(RunRow::seeds(RowName::SpSp, vec!["a".into()])).unwrap();
        assert_eq!(one["predictions"], "a");
        let two = RunRow::seeds(RowName::SpSp, vec!["a".into(), "b".into()]);
        let v = serde_json::to_value(&two).unwrap();
        assert_eq!(v["predictions"], serde_json::json!(["a", "b"]));
        assert_eq!(serde_json::from_value::<RunRow>(v).unwrap(), two);
    }

    #[test]
    fn run_file_is_written_in_the_documented_form_and_read_back() {
        let dir = std::env::temp_dir().join(format!("evr-run-file-{}", std::process::id()));
        let f = RunFile {
            data: Some(".".into()),
            rollout: Some("rollouts/test".into()),
            rows: vec![
                RunRow::new(RowName::PpPp, "predictions/pp-pp/a.parquet"),
                RunRow::new(RowName::SpPpStar, "predictions/sp-ppstar/b.parquet"),
            ],
            pairs: None,
            bootstrap: Bootstrap::default(),
            reward: None,
            untrained: None,
        };
        let path = write_run(&dir, &f).unwrap();
        assert_eq!(path, dir.join(RUN_FILE));
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            r#"{
  "data": ".",
  "rollout": "rollouts/test",
  "rows": [
    {
      "name": "PP/PP",
      "predictions": "predictions/pp-pp/a.parquet"
    },
    {
      "name": "SP/PP*",
      "predictions": "predictions/sp-ppstar/b.parquet"
    }
  ]
}
"#
        );
        assert_eq!(serde_json::from_str::<RunFile>(&text).unwrap(), f);
        let s = load_run(&dir, None).unwrap();
        assert_eq!(s.data, dir.join("."));
        assert_eq!(s.rollout, Some(dir.join("rollouts/test")));
        let rows: Vec<RowName> = s.rows.iter().map(|r| r.row).collect();
        assert_eq!(rows, [RowName::PpPp, RowName::SpPpStar]);
        std::fs::remove_dir_all(&dir).ok();
    }
}
