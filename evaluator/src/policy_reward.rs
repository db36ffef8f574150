//! The policy's reward on the test split (issue 37): the shaped return Σ_t R_t = r_T − r_0 of
//! the learned paths against random and shortest paths, all seen by the same SP model, with
//! paired intervals over instances — what stage 2 optimises, on instances it never saw (its
//! own selection score, the best of its validations, is not evidence).
//!
//! r_t = λ_c·Acc_t + λ_b·IoU^box_t + λ_m·IoU^mask_t with the policy config's weights, which
//! `rows.json` carries (`reward`). A row's instance return is the mean over its episodes, which
//! is the weighted sum of the instance's metric means at step T minus step 0 (r is linear), so
//! it comes from the same instance scores as Table 1.
use crate::bootstrap::{Bootstrap, Estimate, mean_ci, paired_ci};
use crate::protocol::{Metric, RowName, RowScores};

pub use evr_core::score::RewardWeights;

/// The weight of metric `m` in the reward (AMask-Occ-IoU is not in it).
fn weight(w: &RewardWeights, m: Metric) -> f64 {
    match m {
        Metric::ClassAcc => w.class,
        Metric::BoxIou => w.box_iou,
        Metric::MaskIou => w.mask_iou,
        Metric::OccIou => 0.0,
    }
}

/// The paths compared, each seen by the SP model: (key in JSON, label, the row holding them).
/// The untrained policy's paths are no row of Table 1; `rows.json`'s `untrained` names them.
pub const PATHS: [(&str, &str, Option<RowName>); 4] = [
    ("learned", "learned (SP/AP)", Some(RowName::SpAp)),
    ("untrained", "untrained policy (SP on its paths)", None),
    ("random", "random (SP/RP)", Some(RowName::SpRp)),
    ("shortest", "shortest (SP/SP)", Some(RowName::SpSp)),
];

/// The returns on test: each set of paths' mean and the learned paths' paired differences.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyReward {
    /// The weights used.
    pub weights: RewardWeights,
    /// Per set of paths ([`PATHS`] key): its mean return over instances.
    pub rows: Vec<(&'static str, Estimate)>,
    /// Learned minus each other set, paired over instances.
    pub pairs: Vec<(&'static str, Estimate)>,
}

/// Each instance's return r_T − r_0 at step `step`, where every reward metric is defined.
fn returns(s: &RowScores, step: u32, w: &RewardWeights) -> StepReturns {
    let (last, first) = (&s.steps[step as usize], &s.steps[0]);
    last.iter()
        .filter_map(|(id, x)| {
            let y = first.get(id)?;
            let mut r = 0.0;
            for m in Metric::ALL {
                let wm = weight(w, m);
                if wm != 0.0 {
                    r += wm * (x.values[m.index()]? - y.values[m.index()]?);
                }
            }
            Some((id.clone(), r))
        })
        .collect()
}

type StepReturns = std::collections::BTreeMap<String, f64>;

/// The returns of the [`PATHS`] present — the rows in `rows`, the untrained policy's paths in
/// `untrained` (the SP model's scores on them) — at `step`; None without the learned paths.
pub fn policy_reward(
    rows: &[RowScores],
    untrained: Option<&RowScores>,
    step: u32,
    w: &RewardWeights,
    bs: &Bootstrap,
) -> Option<PolicyReward> {
    let of = |r: Option<RowName>| {
        let s = match r {
            Some(r) => rows.iter().find(|s| s.row == r),
            None => untrained,
        };
        s.map(|s| returns(s, step, w))
    };
    let learned = of(Some(RowName::SpAp))?;
    let mut out = PolicyReward {
        weights: *w,
        rows: Vec::new(),
        pairs: Vec::new(),
    };
    for (key, _, row) in PATHS {
        let Some(r) = of(row) else { continue };
        let xs: Vec<f64> = r.values().copied().collect();
        if let Some(e) = mean_ci(&xs, bs, &format!("reward {key}")) {
            out.rows.push((key, e));
        }
        if key != "learned" {
            let pairs: Vec<(f64, f64)> = learned
                .iter()
                .filter_map(|(id, a)| Some((*a, *r.get(id)?)))
                .collect();
            if let Some(e) = paired_ci(&pairs, bs, &format!("reward learned - {key}")) {
                out.pairs.push((key, e));
            }
        }
    }
    Some(out)
}

fn name(key: &str) -> &'static str {
    PATHS
        .iter()
        .find(|(k, _, _)| *k == key)
        .map_or("?", |(_, n, _)| n)
}

/// The section of `report.md`.
pub fn markdown(p: &PolicyReward) -> String {
    let f = |e: &Estimate, signed: bool| {
        let s = |x: f64| {
            if signed {
                format!("{x:+.3}")
            } else {
                format!("{x:.3}")
            }
        };
        format!("{} [{}, {}]", s(e.mean), s(e.lo), s(e.hi))
    };
    let w = &p.weights;
    let mut out = format!(
        "\n## The policy's reward on test\n\nΣ_t R_t = r_T − r_0, r_t = {}·Acc + {}·IoU_box + \
         {}·IoU_mask, per instance (mean over its episodes), under the SP model; 95 % \
         intervals over instances.\n\n| paths | n | return |\n|---|---:|---:|\n",
        w.class, w.box_iou, w.mask_iou
    );
    for (r, e) in &p.rows {
        out += &format!("| {} | {} | {} |\n", name(r), e.n, f(e, false));
    }
    out += "\n| learned − | n | difference |\n|---|---:|---:|\n";
    for (r, e) in &p.pairs {
        out += &format!("| {} | {} | {} |\n", name(r), e.n, f(e, true));
    }
    out
}

/// `policy_reward.json`.
pub fn json(p: &PolicyReward) -> serde_json::Value {
    let est = |e: &Estimate| serde_json::json!({"n": e.n, "mean": e.mean, "ci95": [e.lo, e.hi]});
    serde_json::json!({
        "weights": p.weights,
        "returns": p.rows.iter().map(|(k, e)| (k.to_string(), est(e)))
            .collect::<serde_json::Map<_, _>>(),
        "learned_minus": p.pairs.iter().map(|(k, e)| (k.to_string(), est(e)))
            .collect::<serde_json::Map<_, _>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{InstanceScore, StepScores};
    use evr_core::categories::Category;
    use evr_core::shards::Difficulty;

    fn row(row: RowName, first: [f64; 3], last: [f64; 3]) -> RowScores {
        let at = |v: [f64; 3]| {
            let mut s = StepScores::new();
            for (i, id) in ["a", "b"].iter().enumerate() {
                let k = i as f64 * 0.1;
                s.insert(
                    id.to_string(),
                    InstanceScore {
                        category: Category::ALL[0],
                        difficulty: Difficulty::Easy,
                        values: [Some(v[0]), Some(v[1] + k), Some(v[2] + k), None],
                    },
                );
            }
            s
        };
        RowScores {
            row,
            predictions: "p".into(),
            episodes: 2,
            steps: vec![at(first), at(last)],
        }
    }

    #[test]
    fn returns_weigh_the_metrics_from_step_zero() {
        let w = RewardWeights {
            class: 0.1,
            box_iou: 10.0,
            mask_iou: 20.0,
        };
        let rows = [
            row(RowName::SpAp, [0.0, 0.5, 0.4], [1.0, 0.6, 0.5]),
            row(RowName::SpSp, [0.0, 0.5, 0.4], [0.0, 0.5, 0.45]),
        ];
        let untrained = row(RowName::SpAp, [0.0, 0.5, 0.4], [0.0, 0.6, 0.4]);
        let p = policy_reward(&rows, Some(&untrained), 1, &w, &Bootstrap::default()).unwrap();
        // Learned: 0.1·1 + 10·0.1 + 20·0.1 = 3.1 for both instances; shortest: 20·0.05 = 1.
        assert!((p.rows[0].1.mean - 3.1).abs() < 1e-9, "{p:?}");
        // Untrained: 10·0.1 = 1; shortest: 20·0.05 = 1.
        assert_eq!(p.rows[1].0, "untrained");
        assert!((p.rows[1].1.mean - 1.0).abs() < 1e-9, "{p:?}");
        assert!((p.rows[2].1.mean - 1.0).abs() < 1e-9, "{p:?}");
        assert_eq!(p.pairs.len(), 2);
        assert!((p.pairs[0].1.mean - 2.1).abs() < 1e-9);
        assert!((p.pairs[1].1.mean - 2.1).abs() < 1e-9);
        let md = markdown(&p);
        assert!(
            md.contains("shortest (SP/SP)") && md.contains("+2.100"),
            "{md}"
        );
        let j = json(&p);
        assert!(j["learned_minus"]["shortest"]["mean"].as_f64().is_some());
        assert!(j["learned_minus"]["untrained"]["mean"].as_f64().is_some());
        // Without the learned paths there is nothing to report.
        assert!(policy_reward(&rows[1..], None, 1, &w, &Bootstrap::default()).is_none());
    }
}
