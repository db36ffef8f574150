//! Figure 7 (`fig:amask_barchart`): each row's relative improvement over PP/PP per category.
use super::*;
use crate::error::Result;
use crate::evaluation::Evaluation;
use crate::protocol::{Group, Metric, RowName, RowResult};
use plotters::coord::Shift;
use std::path::Path;

/// The panels of the category figure: the paper's mean of the first three metrics, then each
/// metric on its own.
pub const GAIN_PANELS: [&str; 5] = [
    "mean of Clss-Acc, ABox-IoU, AMask-IoU (the paper's Figure 7)",
    "Clss-Acc",
    "ABox-IoU",
    "AMask-IoU",
    "AMask-Occ-IoU",
];

/// Figure 7's data: per row, its relative improvement over PP/PP in percent per group.
#[derive(Debug, Clone, PartialEq)]
pub struct CategoryGains {
    /// The evaluated step.
    pub step: u32,
    /// The categories PP/PP scored, then `all`.
    pub groups: Vec<Group>,
    /// Each row but PP/PP, with one series per [`GAIN_PANELS`] entry, a value per group
    /// (None where either row lacks the cell or PP/PP's is 0).
    pub rows: Vec<(RowName, [Vec<Option<f64>>; 5])>,
}

/// A row's value in a [`GAIN_PANELS`] panel for group `g`.
fn panel_value(r: &RowResult, panel: usize, g: Group) -> Option<f64> {
    if panel == 0 {
        let three: Option<Vec<f64>> = Metric::ALL[..3].iter().map(|&m| r.mean(m, g)).collect();
        three.map(|v| v.iter().sum::<f64>() / 3.0)
    } else {
        r.mean(Metric::ALL[panel - 1], g)
    }
}

/// `100 (a / b − 1)`: None without both values or for b = 0.
pub(super) fn relative(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    let (a, b) = (a?, b?);
    (b > 0.0).then(|| 100.0 * (a / b - 1.0))
}

/// Figure 7's gains from an evaluation's cells at the evaluated step, or why there are none.
pub fn category_gain(e: &Evaluation) -> std::result::Result<CategoryGains, String> {
    let pp = e
        .row(RowName::PpPp)
        .ok_or("no PP/PP row to compare against")?;
    if e.rows.len() < 2 {
        return Err("PP/PP is the only row".into());
    }
    let scored = |g: &Group| Metric::ALL.iter().any(|&m| pp.mean(m, *g).is_some());
    let groups: Vec<Group> = Group::categories()
        .filter(scored)
        .chain([Group::All])
        .collect();
    let rows = e
        .rows
        .iter()
        .filter(|r| r.row != RowName::PpPp)
        .map(|r| {
            let series: [Vec<Option<f64>>; 5] = std::array::from_fn(|p| {
                let gain = |g: &Group| relative(panel_value(r, p, *g), panel_value(pp, p, *g));
                groups.iter().map(gain).collect()
            });
            (r.row, series)
        })
        .collect();
    Ok(CategoryGains {
        step: e.step,
        groups,
        rows,
    })
}

impl Figure for CategoryGains {
    fn size(&self) -> (u32, u32) {
        (1400, 1180)
    }

    /// The paper's panel (mean of three metrics) across the top, the four metrics below it.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, out: &Path) -> Result<()> {
        let err = ferr(out);
        root.fill(&WHITE).map_err(&err)?;
        let title = format!(
            "Relative improvement over PP/PP per category, step {} (percent)",
            self.step
        );
        let body = root.titled(&title, ("sans-serif", 22)).map_err(&err)?;
        let (top, bottom) = body.split_vertically(440);
        let (top, key) = top.split_horizontally(1400 - LEGEND_W);
        side_legend(
            &key,
            &row_entries(self.rows.iter().map(|r| &r.0), true),
            out,
        )?;
        let mut areas = vec![top];
        areas.extend(bottom.split_evenly((2, 2)));
        let groups: Vec<String> = self.groups.iter().map(|g| g.name().to_string()).collect();
        for (p, area) in areas.iter().enumerate() {
            let series: Vec<Bars> = self
                .rows
                .iter()
                .map(|(r, s)| Bars {
                    colour: row_colour(*r),
                    values: &s[p],
                })
                .collect();
            let values = series
                .iter()
                .flat_map(|s| s.values.iter().flatten().copied());
            let y = y_range(values, Some(0.0), 1.0, f64::MIN..f64::MAX);
            let y = (y, "% vs PP/PP");
            bar_panel(root, area, GAIN_PANELS[p], &groups, &series, y, out)?;
        }
        Ok(())
    }
}
