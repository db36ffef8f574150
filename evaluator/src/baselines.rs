//! The copy baselines on the evaluated split, what a row must beat to have learnt anything:
//! the most frequent training category as the class, the visible box b₀ as the amodal box,
//! and b₀ filled as the amodal mask — the prediction of a model that completes nothing.
//! Scored with the same metrics and groups as Table 1 (`baselines.json`, `report.md`).
use crate::predictions::SplitTruth;
use crate::protocol::{Group, InstanceScore, Metric};
use crate::{Error, Result};
use evr_core::categories::Category;
use evr_core::mask::Mask;
use evr_core::score::{Prediction, score};
use serde_json::{Value, json};

/// The baselines' mean of each metric per group of Table 1 (percent; None: no instance).
#[derive(Debug, Clone, PartialEq)]
pub struct CopyBaselines {
    /// The class every instance is given.
    pub class: Category,
    /// `values[group][metric]`, groups in [`Group::TABLE`] order.
    pub values: [[Option<f64>; Metric::COUNT]; 3],
}

/// Scores the copy baselines on `truth` with `majority` as the class.
pub fn copy_baselines(truth: &SplitTruth, majority: Category) -> Result<CopyBaselines> {
    let canvas = &truth.canvas;
    let mut scores = Vec::with_capacity(truth.instances.len());
    for (id, t) in &truth.instances {
        let terr = |message: String| Error::Truth {
            path: truth.dir.clone(),
            message: format!("{id}: {message}"),
        };
        let tr = t.truth(canvas).map_err(terr)?;
        let visible = Mask::from_rle(&t.visible_mask).map_err(|e| terr(e.to_string()))?;
        let b0 = visible.bbox((0, 0)).unwrap_or_default();
        let p = Prediction {
            category: majority,
            amodal_box: b0,
            amodal_mask: canvas.filled_box(&b0),
        };
        let s = score(&p, &tr);
        scores.push(InstanceScore {
            category: t.category,
            difficulty: t.difficulty,
            values: Metric::ALL.map(|m| m.of(&s)),
        });
    }
    let mut values = [[None; Metric::COUNT]; 3];
    for (g, group) in Group::TABLE.iter().enumerate() {
        for (m, _) in Metric::ALL.iter().enumerate() {
            let v: Vec<f64> = scores
                .iter()
                .filter(|s| group.contains(s))
                .filter_map(|s| s.values[m])
                .collect();
            if !v.is_empty() {
                values[g][m] = Some(100.0 * v.iter().sum::<f64>() / v.len() as f64);
            }
        }
    }
    Ok(CopyBaselines {
        class: majority,
        values,
    })
}

impl CopyBaselines {
    /// `{class, groups: {all: {class_acc: …}, …}}`.
    pub fn to_json(&self) -> Value {
        let groups: serde_json::Map<String, Value> = Group::TABLE
            .iter()
            .enumerate()
            .map(|(g, group)| {
                let m: serde_json::Map<String, Value> = Metric::ALL
                    .iter()
                    .enumerate()
                    .map(|(k, metric)| (metric.key().to_string(), json!(self.values[g][k])))
                    .collect();
                (group.name().to_string(), Value::Object(m))
            })
            .collect();
        json!({"class": self.class.name(), "groups": groups})
    }

    /// A markdown table: one line per group, a column per metric.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "Copy baselines (class = `{}`, the most frequent training category; amodal box = \
             b₀; amodal mask = b₀ filled), percent:\n\n| group |",
            self.class.name()
        );
        for m in Metric::ALL {
            s.push_str(&format!(" {} |", m.label()));
        }
        s.push_str("\n|---|");
        s.push_str(&"---:|".repeat(Metric::ALL.len()));
        s.push('\n');
        for (g, group) in Group::TABLE.iter().enumerate() {
            s.push_str(&format!("| {} |", group.name()));
            for v in self.values[g] {
                match v {
                    Some(v) => s.push_str(&format!(" {v:.1} |")),
                    None => s.push_str(" — |"),
                }
            }
            s.push('\n');
        }
        s
    }
}
