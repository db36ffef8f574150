//! A run's predictions for the selected instances: per Table 1 row, per path the model saw,
//! the prediction after each step, its mask as an overlay for frame 0 and its scores against
//! frame 0's truth (the evaluator's own [`to_prediction`] and [`score`], so the page shows what
//! Table 1 averages).
use super::images::{self, PREDICTED};
use super::site::{Kind, Site};
use crate::error::{Error, Result};
use crate::metrics::{Scores, score};
use crate::predictions::{InstanceTruth, to_prediction};
use crate::protocol::{self, RowName};
use crate::run::RowSpec;
use evr_core::bbox::PixelBox;
use evr_core::canvas::Canvas;
use evr_core::categories::Category;
use evr_core::shards::{PathKind, PredictionRecord, read_file};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// The prediction after one step.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct StepView {
    /// Step t.
    pub step: u32,
    /// Class probabilities, label order.
    pub probs: Vec<f32>,
    /// The predicted (most probable) class.
    pub class: Category,
    /// Predicted amodal box, image coordinates.
    pub amodal_box: PixelBox,
    /// Predicted amodal mask overlay (canvas-sized); None when empty.
    pub mask: Option<String>,
    /// Scores against frame 0's truth; None without truth for the instance.
    pub scores: Option<Scores>,
}

/// One path a row's model saw, step by step.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PathPreds {
    /// Kind of the path.
    pub kind: PathKind,
    /// k among paths of that kind.
    pub index: u32,
    /// Frame 0 repeated (the PP* view).
    pub replicated: bool,
    /// Steps in order.
    pub steps: Vec<StepView>,
}

/// One row's predictions for one instance.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RowPreds {
    /// The row.
    pub row: RowName,
    /// Paths in (kind, index) order.
    pub paths: Vec<PathPreds>,
}

/// A file-name-safe name of a row: `SP/PP*` → `sp-ppstar` (as `evr reproduce` names folders).
pub(super) fn row_slug(row: RowName) -> String {
    row.name()
        .to_ascii_lowercase()
        .replace('/', "-")
        .replace('*', "star")
}

/// Reads one row's predictions table and, for each selected instance (`slug` gives its folder),
/// writes the mask overlays and scores every step. Instances of other splits or not selected
/// are skipped. The truth comes from `truth` (frame 0 of shortest-0 of the browsed dataset).
pub(super) fn load_row(
    spec: &RowSpec,
    site: &Site,
    canvas: &Canvas,
    slug: &(dyn Fn(&str) -> Option<String> + Sync),
    truth: &BTreeMap<String, InstanceTruth>,
) -> Result<BTreeMap<String, RowPreds>> {
    let path = &spec.predictions;
    let records = read_file::<PredictionRecord>(path)?;
    protocol::check_view(spec.row, path, &records)?;
    // Group the selected instances' rows: instance → (kind, index) → record indices.
    let mut groups: BTreeMap<&str, BTreeMap<(u8, u32), Vec<usize>>> = BTreeMap::new();
    for (i, r) in records.iter().enumerate() {
        if slug(&r.instance_id).is_some() {
            let kind = r.path_kind as u8;
            groups
                .entry(&r.instance_id)
                .or_default()
                .entry((kind, r.path_index))
                .or_default()
                .push(i);
        }
    }
    let decoded_truth: BTreeMap<&str, _> = groups
        .keys()
        .filter_map(|id| truth.get(*id).map(|t| (*id, t)))
        .map(|(id, t)| {
            t.truth(canvas)
                .map(|t| (id, t))
                .map_err(|message| Error::Truth {
                    path: spec.predictions.clone(),
                    message: format!("{id}: {message}"),
                })
        })
        .collect::<Result<_>>()?;
    let rs = row_slug(spec.row);
    let out: Vec<(String, RowPreds)> = groups
        .into_par_iter()
        .map(|(id, paths)| {
            let Some(slug) = slug(id) else {
                return Ok(None);
            };
            let mut views = Vec::new();
            for idx in paths.into_values() {
                let mut steps: Vec<(u32, usize)> =
                    idx.iter().map(|&i| (records[i].step, i)).collect();
                steps.sort_unstable();
                let first = &records[steps[0].1];
                let mut view = PathPreds {
                    kind: first.path_kind,
                    index: first.path_index,
                    replicated: first.replicated,
                    steps: Vec::with_capacity(steps.len()),
                };
                for (step, i) in steps {
                    let r = &records[i];
                    let err = |message: String| Error::Predictions {
                        path: path.clone(),
                        row: Some(i),
                        message,
                    };
                    let p = to_prediction(r, canvas).map_err(err)?;
                    let scores = decoded_truth.get(id).map(|t| score(&p, t));
                    let name = format!(
                        "img/{slug}/pred-{rs}-{}-{}-{step:02}.png",
                        r.path_kind.name(),
                        r.path_index
                    );
                    let mask = match images::mask_png(&r.amodal_mask, PREDICTED).map_err(err)? {
                        Some(png) => {
                            site.write(&name, &png, Kind::Image)?;
                            Some(name)
                        }
                        None => None,
                    };
                    view.steps.push(StepView {
                        step,
                        probs: r.class_probs.clone(),
                        class: p.category,
                        amodal_box: r.amodal_box,
                        mask,
                        scores,
                    });
                }
                views.push(view);
            }
            Ok(Some((
                id.to_string(),
                RowPreds {
                    row: spec.row,
                    paths: views,
                },
            )))
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    Ok(out.into_iter().collect())
}
