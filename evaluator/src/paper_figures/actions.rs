//! The action distributions at steps 1/3/5/7/10 (`fig:action_dist`), per path kind.
use super::*;
use crate::error::Result;
use evr_core::actions::Action;
use evr_core::shards::PathKind;
use plotters::coord::Shift;
use std::path::Path;

/// The steps whose action distribution the paper shows (`actions::REPORTED_STEPS`, as the
/// step numbers of the predictions tables).
pub const ACTION_STEPS: [u32; 5] = {
    let s = evr_core::actions::REPORTED_STEPS;
    [
        s[0] as u32,
        s[1] as u32,
        s[2] as u32,
        s[3] as u32,
        s[4] as u32,
    ]
};

/// The action distributions (`fig:action_dist`): per path kind, each action's share of the
/// episodes' actions at the chosen steps.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionShares {
    /// The steps shown (the action taken at step t, which leads to frame t).
    pub steps: Vec<u32>,
    /// Per kind: its episodes and, per step, the share of each action ([`Action::ALL`] order).
    pub kinds: Vec<(PathKind, usize, Vec<[f64; Action::COUNT]>)>,
}

/// The share of each action among the `t`-th actions of the episodes that have one.
fn shares_at(ts: &[Trajectory], t: u32) -> [f64; Action::COUNT] {
    let mut counts = [0usize; Action::COUNT];
    for a in ts.iter().filter_map(|x| x.actions.get(t as usize - 1)) {
        if let Some(c) = counts.get_mut(*a as usize) {
            *c += 1;
        }
    }
    let n = counts.iter().sum::<usize>().max(1) as f64;
    counts.map(|c| c as f64 / n)
}

/// The shortest and active paths' action shares at `steps` (those in 1..=T), or why none.
pub fn action_shares(
    paths: &PathSet,
    steps: &[u32],
    last_step: u32,
) -> std::result::Result<ActionShares, String> {
    let shown: Vec<u32> = steps
        .iter()
        .copied()
        .filter(|&t| (1..=last_step).contains(&t))
        .collect();
    if shown.is_empty() {
        return Err(format!(
            "the episodes (steps 0..={last_step}) have no step among {steps:?}"
        ));
    }
    let kinds: Vec<_> = [PathKind::Shortest, PathKind::Active]
        .into_iter()
        .map(|k| (k, paths.of(k)))
        .filter(|(_, ts)| !ts.is_empty())
        .map(|(k, ts)| {
            (
                k,
                ts.len(),
                shown.iter().map(|&t| shares_at(ts, t)).collect(),
            )
        })
        .collect();
    if kinds.is_empty() {
        return Err("no shortest or active episodes".into());
    }
    Ok(ActionShares {
        steps: shown,
        kinds,
    })
}

impl Figure for ActionShares {
    fn size(&self) -> (u32, u32) {
        (700 * self.kinds.len() as u32 + LEGEND_W, 500)
    }

    /// One panel per path kind: per step, a bar per action (the share of episodes taking it).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, out: &Path) -> Result<()> {
        let err = ferr(out);
        root.fill(&WHITE).map_err(&err)?;
        let body = root
            .titled("Distribution of actions per step", ("sans-serif", 22))
            .map_err(&err)?;
        let groups: Vec<String> = self.steps.iter().map(|t| format!("step {t}")).collect();
        let (panels, key) = body.split_horizontally(700 * self.kinds.len() as u32);
        let entries: Vec<_> = Action::ALL
            .iter()
            .enumerate()
            .map(|(a, act)| (act.name().to_string(), action_colour(a), Swatch::Bar))
            .collect();
        side_legend(&key, &entries, out)?;
        let panels = panels.split_evenly((1, self.kinds.len()));
        for ((kind, n, shares), area) in self.kinds.iter().zip(&panels) {
            let values: Vec<Vec<Option<f64>>> = (0..Action::COUNT)
                .map(|a| shares.iter().map(|s| Some(s[a])).collect())
                .collect();
            let series: Vec<Bars> = values
                .iter()
                .enumerate()
                .map(|(a, v)| Bars {
                    colour: action_colour(a),
                    values: v,
                })
                .collect();
            let caption = format!("{}, n = {n}", kind_label(*kind));
            let y = (0.0..1.05, "share of episodes");
            bar_panel(root, area, &caption, &groups, &series, y, out)?;
        }
        Ok(())
    }
}
