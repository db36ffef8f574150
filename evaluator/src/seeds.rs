//! Training seeds: a row trained with several seeds has one predictions table per seed. Table 1
//! shows the seed-averaged model (each instance's score is its mean over the seeds, so the
//! bootstrap intervals cover the test instances of that average), and [`SeedSpread`] beside it
//! shows how far each seed's own point estimate lies from the others — the training noise that
//! bootstrapping over instances cannot see.
use crate::bootstrap::Bootstrap;
use crate::error::{Error, Result};
use crate::protocol::{self, Group, Metric, RowScores, StepScores};
use std::collections::BTreeMap;

/// Each instance's scores averaged over the seeds' tables of one row (all score the same
/// instances: a table that lacks one, or holds another, is an error naming it).
pub fn mean_over_seeds(per_seed: &[RowScores]) -> Result<RowScores> {
    let Some(first) = per_seed.first() else {
        return Err(Error::RunFile {
            path: "rows.json".into(),
            message: "a row with no predictions table".into(),
        });
    };
    if per_seed.len() == 1 {
        return Ok(first.clone());
    }
    let mut steps = Vec::with_capacity(first.steps.len());
    for (t, at) in first.steps.iter().enumerate() {
        let mut out = StepScores::new();
        for (id, s0) in at {
            let mut values = s0.values;
            for (m, v) in values.iter_mut().enumerate() {
                let mut sum = 0.0;
                for other in per_seed {
                    let x = other.steps[t].get(id).ok_or_else(|| Error::Predictions {
                        path: other.predictions.clone(),
                        row: None,
                        message: format!(
                            "instance {id} is missing, but {} (another seed of row {}) has it",
                            first.predictions.display(),
                            first.row.name()
                        ),
                    })?;
                    // Undefined AMask-Occ-IoU depends on the truth only: the same in every seed.
                    sum += x.values[m].unwrap_or(0.0);
                }
                *v = v.map(|_| sum / per_seed.len() as f64);
            }
            let mut s = *s0;
            s.values = values;
            out.insert(id.clone(), s);
        }
        for other in per_seed {
            if let Some(extra) = other.steps[t].keys().find(|id| !at.contains_key(*id)) {
                return Err(Error::Predictions {
                    path: other.predictions.clone(),
                    row: None,
                    message: format!(
                        "instance {extra} is not in {} (another seed of row {})",
                        first.predictions.display(),
                        first.row.name()
                    ),
                });
            }
        }
        steps.push(out);
    }
    Ok(RowScores {
        row: first.row,
        predictions: first.predictions.clone(),
        episodes: first.episodes,
        steps,
    })
}

/// One estimate (a row's cell, a control's difference) per seed.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedCells {
    /// The row's name or the control's label.
    pub label: String,
    /// Per (metric, group): the point estimate of each seed, in seed order.
    pub cells: BTreeMap<(Metric, Group), Vec<f64>>,
}

impl SeedCells {
    /// The per-seed values of a cell (empty where the group has no instance).
    pub fn values(&self, m: Metric, g: Group) -> &[f64] {
        self.cells.get(&(m, g)).map_or(&[], Vec::as_slice)
    }
}

/// The mean; None without values.
pub fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// The sample standard deviation (n − 1); None below two values.
pub fn sd(xs: &[f64]) -> Option<f64> {
    let n = xs.len();
    if n < 2 {
        return None;
    }
    let mean = mean(xs)?;
    Some((xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt())
}

/// What the seeds did to every estimate of Table 1 and the controls.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedSpread {
    /// Training seeds.
    pub seeds: usize,
    /// Table 1's rows and the control-only rows, in the paper's order.
    pub rows: Vec<SeedCells>,
    /// The within-model controls, in [`protocol::controls`]' order.
    pub controls: Vec<SeedCells>,
}

/// Every point estimate of each seed on its own: `per_seed[k]` holds seed k's scores of every
/// row (same rows in the same order for each seed). None with a single seed.
pub fn spread(per_seed: &[Vec<RowScores>], step: u32) -> Option<SeedSpread> {
    if per_seed.len() < 2 {
        return None;
    }
    let points = Bootstrap {
        resamples: 0,
        seed: 0,
    };
    let mut rows: Vec<SeedCells> = Vec::new();
    let mut controls: Vec<SeedCells> = Vec::new();
    let push = |into: &mut Vec<SeedCells>, i: usize, label: String, cells: Vec<_>| {
        if into.len() <= i {
            into.push(SeedCells {
                label,
                cells: BTreeMap::new(),
            });
        }
        for (key, mean) in cells {
            into[i].cells.entry(key).or_default().push(mean);
        }
    };
    for seed_rows in per_seed {
        for (i, s) in seed_rows.iter().enumerate() {
            let r = protocol::aggregate(s, step, &points);
            let cells = r.cells.iter().map(|(&k, e)| (k, e.mean)).collect();
            push(&mut rows, i, s.row.name().to_string(), cells);
        }
        for (i, c) in protocol::controls(seed_rows, step, &points)
            .into_iter()
            .enumerate()
        {
            let cells = c.cells.iter().map(|(&k, e)| (k, e.mean)).collect();
            push(&mut controls, i, c.kind.label(), cells);
        }
    }
    Some(SeedSpread {
        seeds: per_seed.len(),
        rows,
        controls,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{InstanceScore, RowName};
    use evr_core::categories::Category;
    use evr_core::shards::Difficulty;

    fn scores(row: RowName, file: &str, vals: &[(&str, f64)]) -> RowScores {
        let at: StepScores = vals
            .iter()
            .map(|&(id, v)| {
                let s = InstanceScore {
                    category: Category::Bed,
                    difficulty: Difficulty::Hard,
                    values: [Some(v), Some(v), Some(v / 2.0), None],
                };
                (id.to_string(), s)
            })
            .collect();
        RowScores {
            row,
            predictions: file.into(),
            episodes: vals.len(),
            steps: vec![at.clone(), at],
        }
    }

    #[test]
    fn instance_scores_are_averaged_over_seeds_and_mismatches_named() {
        let a = scores(RowName::SpSp, "s1.parquet", &[("i1", 0.2), ("i2", 0.6)]);
        let b = scores(RowName::SpSp, "s2.parquet", &[("i1", 0.4), ("i2", 1.0)]);
        let m = mean_over_seeds(&[a.clone(), b]).unwrap();
        let v = m.steps[1]["i1"].values;
        assert!((v[0].unwrap() - 0.3).abs() < 1e-12 && (v[2].unwrap() - 0.15).abs() < 1e-12);
        assert_eq!(v[3], None, "undefined stays undefined");
        assert!((m.steps[0]["i2"].values[1].unwrap() - 0.8).abs() < 1e-12);
        assert_eq!(mean_over_seeds(std::slice::from_ref(&a)).unwrap(), a);

        let short = scores(RowName::SpSp, "s3.parquet", &[("i1", 0.4)]);
        let e = mean_over_seeds(&[a.clone(), short.clone()]).unwrap_err();
        assert!(
            e.to_string().contains("s3.parquet") && e.to_string().contains("i2"),
            "{e}"
        );
        let e = mean_over_seeds(&[short, a]).unwrap_err();
        assert!(
            e.to_string().contains("instance i2 is not in s3.parquet"),
            "{e}"
        );
    }

    #[test]
    fn the_spread_holds_each_seeds_point_estimate() {
        let seed = |x: f64| {
            vec![
                scores(RowName::SpSp, "sp", &[("i1", x), ("i2", x + 0.2)]),
                scores(RowName::SpPpStar, "star", &[("i1", 0.1), ("i2", 0.1)]),
            ]
        };
        assert_eq!(spread(&[seed(0.2)], 1), None);
        let s = spread(&[seed(0.2), seed(0.4), seed(0.6)], 1).unwrap();
        assert_eq!(s.seeds, 3);
        assert_eq!(s.rows[0].label, "SP/SP");
        let acc = s.rows[0].values(Metric::ClassAcc, Group::All);
        assert_eq!(acc.len(), 3);
        for (x, want) in acc.iter().zip([0.3, 0.5, 0.7]) {
            assert!((x - want).abs() < 1e-12, "{acc:?}");
        }
        assert!((sd(acc).unwrap() - 0.2).abs() < 1e-12);
        let c = &s.controls[0];
        assert_eq!(c.label, "SP/SP - SP/PP*");
        let d = c.values(Metric::ClassAcc, Group::Hard);
        for (x, want) in d.iter().zip([0.2, 0.4, 0.6]) {
            assert!((x - want).abs() < 1e-12, "{d:?}");
        }
        // Step 1 − step 0 of SP/SP is a control too (0 here: both steps hold the same scores).
        assert_eq!(
            s.controls[1].values(Metric::BoxIou, Group::All),
            [0.0, 0.0, 0.0]
        );
        assert_eq!(sd(&[1.0]), None);
    }
}
