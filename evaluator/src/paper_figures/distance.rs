//! The distance to the target per step (`fig:step_vis_dist`), per path kind.
use super::*;
use crate::error::Result;
use crate::figures::{legend, line_chart};
use evr_core::shards::PathKind;
use plotters::coord::Shift;
use std::path::Path;

/// The distance to the target per step (`fig:step_vis_dist`): per path kind, its episodes
/// and the mean floor distance at steps 0…T.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceCurves {
    /// Per kind (shortest, random, active; those with episodes).
    pub kinds: Vec<(PathKind, usize, Vec<Option<f64>>)>,
}

/// The mean of the finite distances at each step over the episodes.
fn mean_distance(ts: &[Trajectory]) -> Vec<Option<f64>> {
    let len = ts.iter().map(|t| t.distance_m.len()).max().unwrap_or(0);
    (0..len)
        .map(|s| {
            let xs: Vec<f64> = ts
                .iter()
                .filter_map(|t| t.distance_m.get(s).map(|&d| f64::from(d)))
                .filter(|d| d.is_finite())
                .collect();
            (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
        })
        .collect()
}

/// The mean distance curves of every path kind with episodes, or why none.
pub fn distance_curves(paths: &PathSet) -> std::result::Result<DistanceCurves, String> {
    let kinds: Vec<_> = [PathKind::Shortest, PathKind::Random, PathKind::Active]
        .into_iter()
        .map(|k| (k, paths.of(k)))
        .filter(|(_, ts)| !ts.is_empty())
        .map(|(k, ts)| (k, ts.len(), mean_distance(ts)))
        .collect();
    if kinds.is_empty() {
        return Err("no episodes of the evaluated split".into());
    }
    Ok(DistanceCurves { kinds })
}

impl Figure for DistanceCurves {
    fn size(&self) -> (u32, u32) {
        (900, 540)
    }

    /// One line per path kind: metres against step, from 0.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, out: &Path) -> Result<()> {
        root.fill(&WHITE).map_err(ferr(out))?;
        let last = self.kinds.iter().map(|k| k.2.len()).max().unwrap_or(1);
        let values = self
            .kinds
            .iter()
            .flat_map(|k| k.2.iter().flatten().copied());
        let y = y_range(values, Some(0.0), 0.5, 0.0..f64::MAX);
        let x = 0.0..last.saturating_sub(1).max(1) as f64;
        let caption = "Mean distance to the target per step (m)";
        let mut c = line_chart(root, caption, x, y, "step", out)?;
        for (kind, n, curve) in &self.kinds {
            let label = format!("{}, n = {n}", kind_label(*kind));
            draw_curve(&mut c, curve, &label, kind_colour(*kind), false, out)?;
        }
        legend(&mut c, SeriesLabelPosition::LowerLeft, out)
    }
}
