//! The within-model controls split by the type of the test path (issue 37): does moving help
//! on paths that mostly turn as on paths that mostly translate?
//!
//! Rule, fixed before any result was seen: an episode is **turning** when at least half of its
//! T actions are turns (turn-left, turn-right), else **translating**. Shortest paths are almost
//! all translating (they walk to the target; 104 of ci's 111 val shortest paths have no turn),
//! random paths draw each action uniformly (a third turns on average, so about one in five is
//! turning), the policy's paths are what it learnt. A row's instance score of one type averages
//! the instance's episodes of that type only; instances with none are left out of that type's
//! controls, and the table says how many each holds.
use crate::bootstrap::Bootstrap;
use crate::error::Result;
use crate::predictions::ScoredStep;
use crate::protocol::{
    ControlKind, ControlResult, InstanceScore, Metric, RowName, RowScores, StepScores, paired_cells,
};
use arrow_array::{Array, ListArray, StringArray, UInt8Array, UInt32Array};
use evr_core::actions::Action;
use evr_core::profile::Split;
use evr_core::shards::{EpisodeRecord, Manifest, PathKind, ShardReader, TableKind};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// What an episode's actions mostly do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PathType {
    /// At least half of the actions are turns.
    Turning,
    /// Fewer than half are turns.
    Translating,
}

impl PathType {
    /// Both types, in table order.
    pub const ALL: [PathType; 2] = [PathType::Turning, PathType::Translating];

    /// The type of a path of `actions` (action indices).
    pub fn of(actions: &[u8]) -> PathType {
        let turns = actions
            .iter()
            .filter(|&&a| Action::from_index(a).is_some_and(|a| a.turn_steps() != 0))
            .count();
        if 2 * turns >= actions.len().max(1) {
            PathType::Turning
        } else {
            PathType::Translating
        }
    }

    /// Name in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            PathType::Turning => "turning",
            PathType::Translating => "translating",
        }
    }
}

/// Each episode's type, by (instance id, path kind, path index).
pub type PathTypes = HashMap<(String, PathKind, u32), PathType>;

/// The episode columns read (never the frames or masks).
const COLUMNS: [&str; 4] = ["instance_id", "path_kind", "path_index", "actions"];

/// The types of every episode of `split` in the dataset (or rollout) at `dir`, added to `out`.
pub fn load_path_types(
    dir: &Path,
    manifest: &Manifest,
    split: Split,
    out: &mut PathTypes,
) -> Result<()> {
    for f in manifest.files_of(TableKind::Episodes, split) {
        let path = f.verified(dir)?;
        let reader = ShardReader::<EpisodeRecord>::open(&path)?;
        for g in 0..reader.info().row_groups {
            for batch in reader.read_group_columns(g, &COLUMNS)? {
                let bad =
                    |m: &str| evr_core::Error::shard(&path, None, format!("row group {g}: {m}"));
                let col = |name: &str| batch.column_by_name(name).ok_or_else(|| bad(name));
                let ids = col("instance_id")?
                    .as_any()
                    .downcast_ref::<StringArray>()
                    .ok_or_else(|| bad("instance_id is not a string"))?;
                let kinds = col("path_kind")?
                    .as_any()
                    .downcast_ref::<StringArray>()
                    .ok_or_else(|| bad("path_kind is not a string"))?;
                let index = col("path_index")?
                    .as_any()
                    .downcast_ref::<UInt32Array>()
                    .ok_or_else(|| bad("path_index is not uint32"))?;
                let actions = col("actions")?
                    .as_any()
                    .downcast_ref::<ListArray>()
                    .ok_or_else(|| bad("actions is not a list"))?;
                for i in 0..batch.num_rows() {
                    let kind = PathKind::from_name(kinds.value(i))
                        .ok_or_else(|| bad("unknown path_kind"))?;
                    let a = actions.value(i);
                    let a = a
                        .as_any()
                        .downcast_ref::<UInt8Array>()
                        .ok_or_else(|| bad("actions are not uint8"))?;
                    out.insert(
                        (ids.value(i).to_string(), kind, index.value(i)),
                        PathType::of(a.values()),
                    );
                }
            }
        }
    }
    Ok(())
}

/// Instance scores at every step 0..=`last_step` of `row`'s episodes of type `ty` (each
/// instance's mean over those of its episodes); its `episodes` counts those episodes.
pub fn typed_scores(
    row: RowName,
    scored: &[ScoredStep],
    base: &RowScores,
    types: &PathTypes,
    ty: PathType,
) -> RowScores {
    // instance → episode → step → scores, of the episodes of type `ty`.
    let mut tree: BTreeMap<&str, BTreeMap<u32, BTreeMap<u32, _>>> = BTreeMap::new();
    for s in scored {
        let key = (s.instance_id.clone(), s.path_kind, s.path_index);
        if types.get(&key) == Some(&ty) {
            tree.entry(s.instance_id.as_str())
                .or_default()
                .entry(s.path_index)
                .or_default()
                .insert(s.step, &s.scores);
        }
    }
    let episodes = tree.values().map(BTreeMap::len).sum();
    let steps = (0..base.steps.len())
        .map(|t| {
            let mut out = StepScores::new();
            for (id, eps) in &tree {
                let Some(known) = base.steps[t].get(*id) else {
                    continue;
                };
                let values = Metric::ALL.map(|m| {
                    let xs: Vec<f64> = eps
                        .values()
                        .filter_map(|e| e.get(&(t as u32)).and_then(|s| m.of(s)))
                        .collect();
                    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
                });
                out.insert(
                    id.to_string(),
                    InstanceScore {
                        category: known.category,
                        difficulty: known.difficulty,
                        values,
                    },
                );
            }
            out
        })
        .collect();
    RowScores {
        row,
        predictions: base.predictions.clone(),
        episodes,
        steps,
    }
}

/// A control over the instances with paths of one type.
#[derive(Debug, Clone, PartialEq)]
pub struct TypedControl {
    /// The path type.
    pub path_type: PathType,
    /// The moving row's episodes of that type (first seed's count; every seed has the same
    /// paths).
    pub episodes: usize,
    /// The control's differences over those instances.
    pub control: ControlResult,
}

/// The moving rows whose paths are split, each with the row its replicated first frame is.
pub const SPLIT_ROWS: [(RowName, RowName); 4] = [
    (RowName::SpSp, RowName::SpPpStar),
    (RowName::SpRp, RowName::SpPpStar),
    (RowName::SpAp, RowName::SpPpStar),
    (RowName::ApAp, RowName::ApPpStar),
];

/// Per type: each split row against its replicated first frame (the same model, equal frame
/// counts), and its step `step` against step 0. `typed` holds the seed-averaged typed scores
/// of the split rows, `rows` the seed-averaged scores of every row.
pub fn typed_controls(
    typed: &BTreeMap<(RowName, PathType), RowScores>,
    rows: &[RowScores],
    step: u32,
    bs: &Bootstrap,
) -> Vec<TypedControl> {
    let find = |r: RowName| rows.iter().find(|s| s.row == r);
    let mut out = Vec::new();
    for ty in PathType::ALL {
        for (a, b) in SPLIT_ROWS {
            let (Some(sa), Some(rb)) = (typed.get(&(a, ty)), find(b)) else {
                continue;
            };
            let t = step as usize;
            let mut push = |kind: ControlKind, x: &StepScores, y: &StepScores| {
                let label = format!("{} {}", kind.label(), ty.name());
                let (instances, cells) = paired_cells(x, y, &label, bs);
                out.push(TypedControl {
                    path_type: ty,
                    episodes: sa.episodes,
                    control: ControlResult {
                        kind,
                        instances,
                        cells,
                    },
                });
            };
            push(ControlKind::Moving { a, b }, &sa.steps[t], &rb.steps[t]);
            if step > 0 {
                let kind = ControlKind::Steps {
                    row: a,
                    from: 0,
                    to: step,
                };
                push(kind, &sa.steps[t], &sa.steps[0]);
            }
        }
    }
    out
}

/// The typed controls as a markdown section: one line per (control, path type, group), one
/// column per metric ([`Metric::ALL`]), each a signed mean with its 95 % interval in percent.
pub fn markdown(controls: &[TypedControl]) -> String {
    let mut out = String::from(
        "\n## Controls by path type (turning: at least half the actions are turns)\n\n\
         Each moving row's episodes of one type only, against the same model on its replicated \
         first frame and against its own step 0; paired over the instances with such a path, \
         95 % intervals.\n\n| Control | paths | episodes | set | n |",
    );
    for m in Metric::ALL {
        out += &format!(" {} |", m.label());
    }
    out += "\n|---|---|---:|---|---:|";
    out += &"---:|".repeat(Metric::COUNT);
    out += "\n";
    if controls.is_empty() {
        out += "| (none: the run lacks the moving rows or their path tables) |\n";
    }
    for c in controls {
        for g in crate::protocol::Group::TABLE {
            let n = c
                .control
                .cells
                .get(&(Metric::ClassAcc, g))
                .map_or(0, |e| e.n);
            out += &format!(
                "| {} | {} | {} | {} | {n} |",
                c.control.kind.label().replace(" - ", " − "),
                c.path_type.name(),
                c.episodes,
                g.name()
            );
            for m in Metric::ALL {
                let cell = c.control.cells.get(&(m, g)).map_or("–".into(), |e| {
                    let f = crate::latex::signed_pct;
                    format!("{} [{}, {}]", f(e.mean), f(e.lo), f(e.hi))
                });
                out += &format!(" {cell} |");
            }
            out += "\n";
        }
    }
    out
}

/// The typed controls as JSON (fractions, as `metrics.json`).
pub fn json(controls: &[TypedControl]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = controls
        .iter()
        .map(|c| {
            let mut metrics = serde_json::Map::new();
            for m in Metric::ALL {
                let mut groups = serde_json::Map::new();
                for g in crate::protocol::Group::TABLE {
                    let v = c.control.cells.get(&(m, g)).map_or(
                        serde_json::Value::Null,
                        |e| serde_json::json!({"n": e.n, "mean": e.mean, "ci95": [e.lo, e.hi]}),
                    );
                    groups.insert(g.name().into(), v);
                }
                metrics.insert(m.key().into(), groups.into());
            }
            serde_json::json!({
                "control": c.control.kind.label(),
                "path_type": c.path_type.name(),
                "episodes": c.episodes,
                "instances": c.control.instances,
                "difference": metrics,
            })
        })
        .collect();
    serde_json::json!({
        "rule": "turning: at least half of the episode's actions are turns",
        "controls": list,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_turns_or_more_is_turning() {
        let (f, l, tl, tr) = (
            Action::Forward.index(),
            Action::Left.index(),
            Action::TurnLeft.index(),
            Action::TurnRight.index(),
        );
        assert_eq!(PathType::of(&[f, f, l, tl]), PathType::Translating);
        assert_eq!(PathType::of(&[f, tr, l, tl]), PathType::Turning);
        assert_eq!(PathType::of(&[tl; 10]), PathType::Turning);
        assert_eq!(PathType::of(&[f; 10]), PathType::Translating);
    }

    #[test]
    fn the_markdown_has_a_column_per_metric() {
        use crate::bootstrap::Estimate;
        use crate::protocol::Group;
        let mut cells = BTreeMap::new();
        for m in Metric::ALL {
            for g in Group::TABLE {
                let e = Estimate {
                    n: 3,
                    mean: 0.01,
                    lo: -0.02,
                    hi: 0.04,
                };
                cells.insert((m, g), e);
            }
        }
        let c = TypedControl {
            path_type: PathType::Turning,
            episodes: 7,
            control: ControlResult {
                kind: ControlKind::Moving {
                    a: RowName::SpRp,
                    b: RowName::SpPpStar,
                },
                instances: 3,
                cells,
            },
        };
        let md = markdown(std::slice::from_ref(&c));
        let line = md.lines().find(|l| l.starts_with("| SP/RP")).unwrap();
        // label, paths, episodes, set, n, then one cell per metric.
        assert_eq!(line.matches(" | ").count() + 1, 5 + Metric::COUNT, "{line}");
        assert!(line.contains("turning") && line.contains("| 7 |"), "{line}");
        let j = json(&[c]);
        assert_eq!(
            j["controls"][0]["difference"].as_object().unwrap().len(),
            Metric::COUNT
        );
    }
}
