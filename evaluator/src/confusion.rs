//! Where classification fails: per row of Table 1, the confusion matrix of the categories at
//! the evaluated step (rows: the true category, columns: the predicted one), for all, easy and
//! hard instances. Every episode of every training seed counts once (SP/RP's random paths
//! each), so a row's matrix is the pool of its seeds' answers. Written as `confusion.md`
//! (percent of each true category, with counts) and `confusion.json` (counts).
use crate::predictions::{ScoredStep, SplitTruth};
use crate::protocol::{Group, RowName};
use evr_core::categories::Category;
use evr_core::shards::schema::Difficulty;
use serde_json::{Value, json};
use std::fmt::Write;

const K: usize = Category::COUNT;

/// One row's counts: `counts[group][truth][predicted]`, groups in [`Group::TABLE`] order.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Confusion {
    counts: [[[u64; K]; K]; 3],
}

impl Confusion {
    /// Adds the episodes of `scored` at `step`: each episode's last prediction at or before
    /// it (a passive row predicts at step 0 only, and that prediction stands at every step, as
    /// in Table 1). Instances missing from `truth` are skipped: scoring has refused them.
    pub fn add(&mut self, scored: &[ScoredStep], truth: &SplitTruth, step: u32) {
        let mut last: std::collections::BTreeMap<(&str, &str, u32), &ScoredStep> =
            Default::default();
        for s in scored.iter().filter(|s| s.step <= step) {
            let key = (s.instance_id.as_str(), s.path_kind.name(), s.path_index);
            let e = last.entry(key).or_insert(s);
            if s.step > e.step {
                *e = s;
            }
        }
        for s in last.into_values() {
            let Some(t) = truth.instances.get(&s.instance_id) else {
                continue;
            };
            let (c, p) = (t.category.index(), s.predicted.index());
            self.counts[0][c][p] += 1;
            let g = if t.difficulty == Difficulty::Easy {
                1
            } else {
                2
            };
            self.counts[g][c][p] += 1;
        }
    }

    /// The counts of one of Table 1's groups (`counts[truth][predicted]`).
    pub fn group(&self, g: Group) -> &[[u64; K]; K] {
        match g {
            Group::Easy => &self.counts[1],
            Group::Hard => &self.counts[2],
            _ => &self.counts[0],
        }
    }

    /// Share of episodes on the diagonal of a group.
    pub fn accuracy(&self, g: Group) -> f64 {
        let m = self.group(g);
        let all: u64 = m.iter().flatten().sum();
        let right: u64 = (0..K).map(|c| m[c][c]).sum();
        right as f64 / all.max(1) as f64
    }
}

/// `confusion.md`: one table per row and group.
pub fn confusion_md(rows: &[(RowName, Confusion)], step: u32) -> String {
    let mut s = format!(
        "# Confusion matrices at step {step}\n\nRows: the true category; columns: the predicted \
         one; percent of the true category's episodes (every seed's), counts in brackets.\n"
    );
    let head: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
    for (row, m) in rows {
        for g in Group::TABLE {
            let _ = write!(
                s,
                "\n## {} — {} (Clss-Acc {:.1})\n\n| true \\ predicted | {} |\n|---|{}\n",
                row.name(),
                g.name(),
                100.0 * m.accuracy(g),
                head.join(" | "),
                "---:|".repeat(K)
            );
            for (c, counts) in m.group(g).iter().enumerate() {
                let n: u64 = counts.iter().sum();
                let cells: Vec<String> = counts
                    .iter()
                    .map(|&v| format!("{:.0} ({v})", 100.0 * v as f64 / n.max(1) as f64))
                    .collect();
                let _ = writeln!(s, "| **{}** | {} |", head[c], cells.join(" | "));
            }
        }
    }
    s
}

/// `confusion.json`: `{step, categories, rows: {name: {group: counts[truth][predicted]}}}`.
pub fn confusion_json(rows: &[(RowName, Confusion)], step: u32) -> Value {
    let rows: serde_json::Map<String, Value> = rows
        .iter()
        .map(|(r, m)| {
            let groups: serde_json::Map<String, Value> = Group::TABLE
                .iter()
                .map(|&g| (g.name().to_string(), json!(m.group(g))))
                .collect();
            (r.name().to_string(), Value::Object(groups))
        })
        .collect();
    json!({
        "step": step,
        "categories": Category::ALL.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "rows": rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predictions::InstanceTruth;
    use evr_core::canvas::Canvas;
    use evr_core::score::Scores;
    use evr_core::shards::Rle;
    use evr_core::shards::schema::{PathKind, PixelBox};

    fn truth(cats: &[(Category, Difficulty)]) -> SplitTruth {
        let rle = Rle {
            size: [1, 1],
            counts: "1".into(),
        };
        SplitTruth {
            dir: "d".into(),
            split: evr_core::profile::Split::Test,
            canvas: Canvas {
                width: 4,
                height: 4,
                border: 0,
            },
            instances: cats
                .iter()
                .enumerate()
                .map(|(i, &(category, difficulty))| {
                    let t = InstanceTruth {
                        category,
                        difficulty,
                        random_paths: 0,
                        amodal_box: PixelBox::new(0.0, 0.0, 1.0, 1.0),
                        amodal_mask: rle.clone(),
                        visible_mask: rle.clone(),
                    };
                    (format!("i{i}"), t)
                })
                .collect(),
        }
    }

    fn scored(i: usize, step: u32, predicted: Category) -> ScoredStep {
        ScoredStep {
            instance_id: format!("i{i}"),
            path_kind: PathKind::Shortest,
            path_index: 0,
            step,
            predicted,
            scores: Scores {
                class_hit: 0.0,
                box_iou: 0.0,
                mask_iou: 0.0,
                occ_iou: None,
                occ_coverage: None,
            },
        }
    }

    #[test]
    fn counts_land_in_truth_by_prediction_per_group_at_the_step() {
        use Category::*;
        let t = truth(&[(Bed, Difficulty::Easy), (Sofa, Difficulty::Hard)]);
        let mut m = Confusion::default();
        m.add(
            &[
                scored(0, 0, Bed),  // a passive row: its step-0 answer stands at step 10
                scored(1, 3, Sofa), // an earlier step of an episode that goes on: not counted
                scored(1, 10, Bed),
            ],
            &t,
            10,
        );
        let all = m.group(Group::All);
        assert_eq!(all[Bed.index()][Bed.index()], 1);
        assert_eq!(all[Sofa.index()][Bed.index()], 1);
        assert_eq!(all.iter().flatten().sum::<u64>(), 2);
        assert_eq!(m.group(Group::Hard)[Sofa.index()][Bed.index()], 1);
        assert_eq!(m.group(Group::Easy).iter().flatten().sum::<u64>(), 1);
        assert_eq!(m.accuracy(Group::All), 0.5);
        let md = confusion_md(&[(RowName::PpPp, m.clone())], 10);
        assert!(md.contains("## PP/PP — hard (Clss-Acc 0.0)"), "{md}");
        let j = confusion_json(&[(RowName::PpPp, m)], 10);
        assert_eq!(j["rows"]["PP/PP"]["all"][Sofa.index()][Bed.index()], 1);
    }
}
