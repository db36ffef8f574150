//! Figure 6 (`fig:step_perf`): the hard-sample mean of each metric at every step, per row.
use super::*;
use crate::error::Result;
use crate::evaluation::Evaluation;
use crate::figures::line_chart;
use crate::protocol::{Group, Metric, RowName, RowResult};
use plotters::coord::Shift;
use std::path::Path;

/// Figure 6's data: per row, the hard-sample mean of each metric at steps 0…T (fractions).
#[derive(Debug, Clone, PartialEq)]
pub struct StepCurves {
    /// T, the last step.
    pub last_step: u32,
    /// The rows in the paper's order, each with its curves in [`Metric::ALL`] order.
    pub rows: Vec<(RowName, [Vec<Option<f64>>; 4])>,
}

/// Figure 6's curves from an evaluation's per-step means, or why there are none.
pub fn steps_hard(e: &Evaluation) -> std::result::Result<StepCurves, String> {
    if !e.rows.iter().any(|r| r.row.moves()) {
        return Err("no row moves at test time (SP/RP, SP/SP, SP/AP or AP/AP)".into());
    }
    let curve = |r: &RowResult, m: Metric| r.per_step.get(&(m, Group::Hard)).cloned();
    let rows: Vec<_> = e
        .rows
        .iter()
        .map(|r| (r.row, Metric::ALL.map(|m| curve(r, m).unwrap_or_default())))
        .collect();
    if rows
        .iter()
        .all(|(_, c)| c.iter().flatten().all(Option::is_none))
    {
        return Err("no hard instance was evaluated".into());
    }
    Ok(StepCurves {
        last_step: e.last_step,
        rows,
    })
}

impl Figure for StepCurves {
    fn size(&self) -> (u32, u32) {
        (1200 + LEGEND_W, 900)
    }

    /// Four panels (one per metric), percent against step; moving rows solid with dots, the
    /// passive-test rows (their step-0 prediction, or PP*'s repeated frame) dashed.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, out: &Path) -> Result<()> {
        let err = ferr(out);
        root.fill(&WHITE).map_err(&err)?;
        let body = root
            .titled(
                "Hard samples: metrics per step (dashed: passive test)",
                ("sans-serif", 22),
            )
            .map_err(&err)?;
        let (panels, key) = body.split_horizontally(1200);
        side_legend(
            &key,
            &row_entries(self.rows.iter().map(|r| &r.0), false),
            out,
        )?;
        let x = 0.0..self.last_step.max(1) as f64;
        for (i, (area, m)) in panels
            .split_evenly((2, 2))
            .iter()
            .zip(Metric::ALL)
            .enumerate()
        {
            let values = self.rows.iter().flat_map(|(_, c)| c[i].iter().flatten());
            let y = y_range(values.map(|v| v * 100.0), None, 2.0, 0.0..100.0);
            let mut c = line_chart(area, m.label(), x.clone(), y, "step", out)?;
            for (row, curves) in &self.rows {
                let pct: Vec<Option<f64>> =
                    curves[i].iter().map(|v| v.map(|v| v * 100.0)).collect();
                draw_curve(
                    &mut c,
                    &pct,
                    row.name(),
                    row_colour(*row),
                    !row.moves(),
                    out,
                )?;
            }
        }
        Ok(())
    }
}
