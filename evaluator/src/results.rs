//! The files of an evaluation in `DIR/results/`: the three LaTeX tables, `metrics.json` (every
//! number with its interval and counts), `metrics.csv` (the same, flat), `scores.parquet` (every
//! scored prediction, for outside analysis), the paper's figures (`paper_figures`, PNG + SVG)
//! and `report.md`, which embeds them. Every file is written to a temporary name and renamed,
//! so a crash never leaves a half-written output.
use crate::bootstrap::Estimate;
use crate::error::{Error, Result};
use crate::evaluation::{Computed, Evaluation};
use crate::latex;
use crate::paper_figures::{self, FigureOutcome, PathSet};
use crate::protocol::{Group, Metric};
use arrow_array::{ArrayRef, Float32Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use evr_core::error::{tmp_path, write_atomic};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Writes every output into `dir` (the path figures from `paths`) and returns their paths.
pub fn write_all(dir: &Path, c: &Computed, paths: &PathSet) -> Result<Vec<PathBuf>> {
    let e = &c.evaluation;
    let texts = [
        ("table1.tex", latex::table1(e)),
        ("table1_ci.tex", latex::table1_ci(e)),
        ("table1_controls.tex", latex::table1_controls(e)),
        ("table1_seeds.tex", latex::table1_seeds(e)),
        ("category_table.tex", latex::category_table(e)),
        ("metrics.json", format!("{:#}\n", metrics_json(e))),
        ("metrics.csv", metrics_csv(e)),
        (
            "confusion.md",
            crate::confusion::confusion_md(&c.confusions, e.step),
        ),
        (
            "confusion.json",
            format!(
                "{:#}\n",
                crate::confusion::confusion_json(&c.confusions, e.step)
            ),
        ),
    ];
    let mut files = Vec::new();
    for (name, text) in texts {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes())?;
        files.push(path);
    }
    let path = dir.join("scores.parquet");
    write_scores(&path, c)?;
    files.push(path);
    // The figures after the tables (a drawing failure leaves the numbers written), the report
    // last, since it embeds the figures.
    let figures = paper_figures::draw_all(dir, e, paths)?;
    for f in &figures {
        files.extend(f.drawn.iter().flatten().cloned());
    }
    let mut report = report_md(e, &figures);
    if let Some(b) = &c.baselines {
        let path = dir.join("baselines.json");
        write_atomic(&path, format!("{:#}\n", b.to_json()).as_bytes())?;
        files.push(path);
        report.push_str("\n## Copy baselines\n\n");
        report.push_str(&b.to_markdown());
    }
    if let Some(p) = &c.policy_reward {
        let path = dir.join("policy_reward.json");
        let text = format!("{:#}\n", crate::policy_reward::json(p));
        write_atomic(&path, text.as_bytes())?;
        files.push(path);
        report.push_str(&crate::policy_reward::markdown(p));
    }
    if !c.typed_controls.is_empty() {
        let path = dir.join("controls_by_path.json");
        let text = format!("{:#}\n", crate::path_types::json(&c.typed_controls));
        write_atomic(&path, text.as_bytes())?;
        files.push(path);
        report.push_str(&crate::path_types::markdown(&c.typed_controls));
    }
    let path = dir.join("report.md");
    write_atomic(&path, report.as_bytes())?;
    files.push(path);
    Ok(files)
}

/// The report's figures section: each figure embedded (relative path, beside `report.md`)
/// with its note, or the reason it was not drawn.
pub fn figures_md(figures: &[FigureOutcome]) -> String {
    let mut out = String::from(
        "\n## Figures\n\nEach as PNG (embedded) and SVG beside it; no PDF is written (see \
         docs/evaluation.md).\n",
    );
    for f in figures {
        out += &format!("\n### {}\n\n", f.title);
        match &f.drawn {
            Ok(_) => {
                out += &format!(
                    "![{}]({}.png) ([SVG]({}.svg), [PDF]({}.pdf))\n",
                    f.title, f.stem, f.stem, f.stem
                )
            }
            Err(why) => out += &format!("Not drawn: {why}.\n"),
        }
        if let Some(n) = &f.note {
            out += &format!("\nNote: {n}.\n");
        }
    }
    out
}

fn estimate(e: Option<&Estimate>) -> Value {
    match e {
        Some(e) => json!({"n": e.n, "mean": e.mean, "ci95": [e.lo, e.hi]}),
        None => Value::Null,
    }
}

fn cells_json(cells: &BTreeMap<(Metric, Group), Estimate>, groups: &[Group]) -> Value {
    let mut out = serde_json::Map::new();
    for m in Metric::ALL {
        let mut g = serde_json::Map::new();
        for &x in groups {
            g.insert(x.name().into(), estimate(cells.get(&(m, x))));
        }
        out.insert(m.key().into(), g.into());
    }
    out.into()
}

/// `metrics.json`: provenance, then per row every (metric, group) estimate and the per-step
/// means, then the paired differences. Values are fractions (the tables show percent).
pub fn metrics_json(e: &Evaluation) -> Value {
    let every: Vec<Group> = Group::every().collect();
    let row_json = |r: &crate::protocol::RowResult| {
        let mut steps = serde_json::Map::new();
        for m in Metric::ALL {
            let mut g = serde_json::Map::new();
            for x in Group::TABLE {
                g.insert(x.name().into(), json!(r.per_step.get(&(m, x))));
            }
            steps.insert(m.key().into(), g.into());
        }
        json!({
            "name": r.row.name(),
            "train": r.row.train(),
            "test": r.row.test(),
            "predictions": r.predictions,
            "episodes": r.episodes,
            "instances": r.instances,
            "occ_excluded": r.occ_excluded,
            "metrics": cells_json(&r.cells, &every),
            "per_step": steps,
        })
    };
    let rows: Vec<Value> = e.rows.iter().map(row_json).collect();
    let control_rows: Vec<Value> = e.control_rows.iter().map(row_json).collect();
    let controls: Vec<Value> = e
        .controls
        .iter()
        .map(|c| {
            json!({
                "control": c.kind.label(),
                "instances": c.instances,
                "difference": cells_json(&c.cells, &Group::TABLE),
            })
        })
        .collect();
    let pairs: Vec<Value> = e
        .pairs
        .iter()
        .map(|p| {
            json!({
                "a": p.a.name(),
                "b": p.b.name(),
                "instances": p.instances,
                "difference": cells_json(&p.cells, &Group::TABLE),
            })
        })
        .collect();
    json!({
        "profile": e.profile,
        "split": e.split.name(),
        "dataset": e.dataset,
        "manifest_sha256": e.manifest_sha256,
        "step": e.step,
        "last_step": e.last_step,
        "unit": "fraction (the tables show percent)",
        "bootstrap": {
            "resamples": e.bootstrap.resamples,
            "seed": e.bootstrap.seed,
            "interval": "95 % percentile, instances resampled with replacement",
        },
        "rows": rows,
        "control_rows": control_rows,
        "pairs": pairs,
        "controls": controls,
        "seeds": seeds_json(e),
    })
}

/// `metrics.json`'s `seeds`: null with one seed, else per row and control each cell's
/// per-seed estimates, their mean and standard deviation.
fn seeds_json(e: &Evaluation) -> Value {
    let Some(sp) = &e.seeds else {
        return Value::Null;
    };
    let cells = |c: &crate::seeds::SeedCells| {
        let mut by_metric = serde_json::Map::new();
        for m in Metric::ALL {
            let mut by_group = serde_json::Map::new();
            for g in Group::TABLE {
                let v = c.values(m, g);
                if v.is_empty() {
                    continue;
                }
                by_group.insert(
                    g.name().into(),
                    json!({
                        "per_seed": v,
                        "mean": crate::seeds::mean(v),
                        "sd": crate::seeds::sd(v),
                    }),
                );
            }
            by_metric.insert(m.key().into(), by_group.into());
        }
        json!({ "name": c.label, "metrics": by_metric })
    };
    json!({
        "seeds": sp.seeds,
        "rows": sp.rows.iter().map(cells).collect::<Vec<_>>(),
        "controls": sp.controls.iter().map(cells).collect::<Vec<_>>(),
    })
}

/// `metrics.csv`: one line per (row or difference, metric, group), values as fractions.
pub fn metrics_csv(e: &Evaluation) -> String {
    let mut out = String::from("kind,row,baseline,metric,group,step,n,mean,ci_lo,ci_hi\n");
    let mut line =
        |kind: &str, row: &str, base: &str, cells: &BTreeMap<(Metric, Group), Estimate>| {
            for ((m, g), x) in cells {
                out += &format!(
                    "{kind},{row},{base},{},{},{},{},{},{},{}\n",
                    m.key(),
                    g.name(),
                    e.step,
                    x.n,
                    x.mean,
                    x.lo,
                    x.hi
                );
            }
        };
    for r in e.rows.iter().chain(&e.control_rows) {
        line("row", r.row.name(), "", &r.cells);
    }
    for p in &e.pairs {
        line("difference", p.a.name(), p.b.name(), &p.cells);
    }
    for c in &e.controls {
        line("control", &c.kind.label(), "", &c.cells);
    }
    out
}

/// `report.md`: Table 1 (best in bold), the intervals, the differences, the rows' files and
/// the figures.
pub fn report_md(e: &Evaluation, figures: &[FigureOutcome]) -> String {
    let mut out = format!(
        "# EVR evaluation: Table 1\n\nProfile `{}`, {} split, step {} of {}; dataset `{}` \
         (manifest sha256 `{}`). Percent; the best of each column in bold. Intervals: 95 % \
         bootstrap percentile over instances ({} resamples, seed {}).\n\n",
        e.profile,
        e.split.name(),
        e.step,
        e.last_step,
        e.dataset.display(),
        e.manifest_sha256,
        e.bootstrap.resamples,
        e.bootstrap.seed
    );
    out += "| Train | Test |";
    for m in Metric::ALL {
        out += &format!(" {} all | easy | hard |", m.label());
    }
    out += &format!("\n|---|---|{}\n", "---:|".repeat(12));
    let values = latex::table1_values(e);
    for (r, c) in e
        .rows
        .iter()
        .zip(latex::best_cells(&values, |s| format!("**{s}**")))
    {
        out += &format!(
            "| {} | {} | {} |\n",
            r.row.train(),
            r.row.test(),
            c.join(" | ")
        );
    }
    let ci = |x: Option<&Estimate>, signed: bool| {
        let f = if signed {
            latex::signed_pct
        } else {
            latex::pct
        };
        x.map_or("–".into(), |x| {
            format!("{} [{}, {}]", f(x.mean), f(x.lo), f(x.hi))
        })
    };
    let n = |x: Option<&Estimate>| x.map_or(0, |x| x.n);
    let header = "| Set | n | Clss-Acc | ABox-IoU | AMask-IoU | n occ | AMask-Occ-IoU |\n\
                  |---|---|---:|---:|---:|---:|---:|---:|\n";
    let lines = |label: &str, cells: &BTreeMap<(Metric, Group), Estimate>, signed: bool| {
        let mut s = String::new();
        for g in Group::TABLE {
            let c = |m: Metric| cells.get(&(m, g));
            s += &format!(
                "| {label} | {} | {} | {} | {} | {} | {} | {} |\n",
                g.name(),
                latex::group_n(cells, g),
                ci(c(Metric::ClassAcc), signed),
                ci(c(Metric::BoxIou), signed),
                ci(c(Metric::MaskIou), signed),
                n(c(Metric::OccIou)),
                ci(c(Metric::OccIou), signed)
            );
        }
        s
    };
    out += "\n## Intervals\n\n| Row ";
    out += header;
    for r in &e.rows {
        out += &lines(r.row.name(), &r.cells, false);
    }
    if !e.pairs.is_empty() {
        out += "\n## Paired differences (a − b, over the instances both rows scored)\n\n| a − b ";
        out += header;
        for p in &e.pairs {
            out += &lines(&format!("{} − {}", p.a.name(), p.b.name()), &p.cells, true);
        }
    }
    out += "\n## Within-model controls (the only comparisons that credit moving)\n\n\
            One model moving against the same model on its first frame replicated as often \
            (A − B*), and each moving row's step T against its own step 0; paired over \
            instances, 95 % intervals.\n\n| Control ";
    out += header;
    if e.controls.is_empty() {
        out += "| (none: the run lacks the rows they compare) | | | | | | | |\n";
    }
    for c in &e.controls {
        out += &lines(&c.kind.label().replace(" - ", " − "), &c.cells, true);
    }
    out += &seeds_md(e);
    out += "\n## Rows\n\n| Row | predictions | episodes | instances | without occluded pixels |\n\
            |---|---|---:|---:|---:|\n";
    for r in e.rows.iter().chain(&e.control_rows) {
        out += &format!(
            "| {} | `{}` | {} | {} | {} |\n",
            r.row.name(),
            r.predictions.display(),
            r.episodes,
            r.instances,
            r.occ_excluded
        );
    }
    if e.rows.windows(2).any(|w| w[0].instances != w[1].instances) {
        out += "\nThe rows scored different numbers of instances: each row's numbers are over its \
                own instances, the differences over the common ones.\n";
    }
    out += "\nAMask-Occ-IoU leaves out instances whose target has no occluded pixels (counted \
            above). Rows with a passive test (PP/PP, SP/PP) see one frame: their step-0 \
            prediction stands at every step.\n";
    out += &figures_md(figures);
    out
}

/// The report's seed section: each row's and control's estimate per training seed, with the
/// seeds' standard deviation beside the seed-averaged model's interval.
fn seeds_md(e: &Evaluation) -> String {
    let Some(sp) = &e.seeds else {
        return "\n## Training seeds\n\nOne training seed per model: the intervals above \
                cover the test instances, not training noise.\n"
            .into();
    };
    let mut out = format!(
        "\n## Training seeds\n\n{} seeds per model. Table 1 above is the seed-averaged model; \
         here each seed's own estimate (in seed order), and their standard deviation.\n\n\
         | Row or control | Set | Clss-Acc | ABox-IoU | AMask-IoU | AMask-Occ-IoU |\n\
         |---|---|---|---|---|---|\n",
        sp.seeds
    );
    for (c, signed) in sp
        .rows
        .iter()
        .map(|c| (c, false))
        .chain(sp.controls.iter().map(|c| (c, true)))
    {
        let f = if signed {
            latex::signed_pct
        } else {
            latex::pct
        };
        for g in Group::TABLE {
            let cell = |m: Metric| {
                let v = c.values(m, g);
                let each: Vec<String> = v.iter().map(|&x| f(x)).collect();
                match crate::seeds::sd(v) {
                    Some(sd) => format!("{} (sd {})", each.join(" / "), latex::pct(sd)),
                    None => "–".into(),
                }
            };
            out += &format!(
                "| {} | {} | {} | {} | {} | {} |\n",
                c.label.replace(" - ", " − "),
                g.name(),
                cell(Metric::ClassAcc),
                cell(Metric::BoxIou),
                cell(Metric::MaskIou),
                cell(Metric::OccIou)
            );
        }
    }
    out
}

/// `scores.parquet`: one row per scored prediction (row, instance, path, step) with the
/// instance's category and difficulty; `occ_iou` (and `occ_coverage`, |P ∩ O| / |O|, kept for
/// comparison with the earlier formula) are null without occluded pixels.
pub fn write_scores(path: &Path, c: &Computed) -> Result<()> {
    let oerr = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    let utf8 = |n: &str| Field::new(n, DataType::Utf8, false);
    let schema = Arc::new(Schema::new(vec![
        utf8("row"),
        utf8("instance_id"),
        utf8("category"),
        utf8("difficulty"),
        utf8("path_kind"),
        Field::new("path_index", DataType::UInt32, false),
        Field::new("step", DataType::UInt32, false),
        Field::new("class_hit", DataType::Float32, false),
        Field::new("box_iou", DataType::Float32, false),
        Field::new("mask_iou", DataType::Float32, false),
        Field::new("occ_iou", DataType::Float32, true),
        Field::new("occ_coverage", DataType::Float32, true),
    ]));
    let level = ZstdLevel::try_new(3).map_err(|e| oerr(e.to_string()))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(level))
        .build();
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| oerr(e.to_string()))?;
    }
    let tmp = tmp_path(path);
    let file = std::fs::File::create(&tmp).map_err(|e| oerr(e.to_string()))?;
    let mut w =
        ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(|e| oerr(e.to_string()))?;
    for (row, steps) in &c.scored {
        let inst = |id: &str| c.truth.instances.get(id);
        let strs = |f: &dyn Fn(&crate::predictions::ScoredStep) -> &str| -> ArrayRef {
            Arc::new(StringArray::from_iter_values(steps.iter().map(f)))
        };
        let cols: Vec<ArrayRef> = vec![
            strs(&|_| row.name()),
            strs(&|s| &s.instance_id),
            strs(&|s| inst(&s.instance_id).map_or("", |i| i.category.name())),
            strs(&|s| inst(&s.instance_id).map_or("", |i| i.difficulty.name())),
            strs(&|s| s.path_kind.name()),
            Arc::new(UInt32Array::from_iter_values(
                steps.iter().map(|s| s.path_index),
            )),
            Arc::new(UInt32Array::from_iter_values(steps.iter().map(|s| s.step))),
            Arc::new(Float32Array::from_iter_values(
                steps.iter().map(|s| s.scores.class_hit),
            )),
            Arc::new(Float32Array::from_iter_values(
                steps.iter().map(|s| s.scores.box_iou),
            )),
            Arc::new(Float32Array::from_iter_values(
                steps.iter().map(|s| s.scores.mask_iou),
            )),
            Arc::new(Float32Array::from(
                steps.iter().map(|s| s.scores.occ_iou).collect::<Vec<_>>(),
            )),
            Arc::new(Float32Array::from(
                steps
                    .iter()
                    .map(|s| s.scores.occ_coverage)
                    .collect::<Vec<_>>(),
            )),
        ];
        let batch = RecordBatch::try_new(schema.clone(), cols).map_err(|e| oerr(e.to_string()))?;
        w.write(&batch).map_err(|e| oerr(e.to_string()))?;
    }
    let file = w.into_inner().map_err(|e| oerr(e.to_string()))?;
    file.sync_all().map_err(|e| oerr(e.to_string()))?;
    drop(file);
    std::fs::rename(&tmp, path).map_err(|e| oerr(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_csv_and_markdown_hold_every_number() {
        let e = crate::latex::tests::sample(&[crate::protocol::RowName::SpRp]);
        let j = metrics_json(&e);
        assert_eq!(j["rows"].as_array().unwrap().len(), 6);
        let pp = &j["rows"][0];
        assert_eq!(pp["name"], "PP/PP");
        assert_eq!(pp["metrics"]["class_acc"]["all"]["n"], 10);
        assert!((pp["metrics"]["class_acc"]["all"]["mean"].as_f64().unwrap() - 0.4).abs() < 1e-12);
        assert_eq!(
            pp["metrics"]["occ_iou"]["washer"]["ci95"]
                .as_array()
                .unwrap()
                .len(),
            2
        );
        assert_eq!(j["pairs"][0]["difference"]["box_iou"]["all"]["n"], 10);
        assert_eq!(j["pairs"][0]["difference"]["class_acc"]["all"], Value::Null);
        assert_eq!(j["manifest_sha256"], "0123456789abcdef");
        let csv = metrics_csv(&e);
        // 6 rows × 4 metrics × 11 groups + the one difference cell + two control cells, plus
        // the header.
        assert_eq!(csv.lines().count(), 1 + 6 * 4 * 11 + 1 + 2);
        assert!(csv.contains("\ncontrol,SP/SP - SP/PP*,,box_iou,all,10,10,0.012,"));
        assert_eq!(j["controls"][1]["control"], "AP/AP: step 10 - step 0");
        assert_eq!(
            j["controls"][0]["difference"]["box_iou"]["hard"],
            Value::Null
        );
        assert!(
            csv.contains("\nrow,PP/PP,,class_acc,all,10,10,0.4,"),
            "{csv}"
        );
        assert!(csv.contains("\ndifference,AP/AP,PP/PP,box_iou,all,10,10,0.012,-0.003,0.02\n"));
        let figures = [
            FigureOutcome {
                stem: "fig_a",
                title: "A",
                drawn: Ok(vec!["fig_a.png".into()]),
                note: Some("no active paths".into()),
            },
            FigureOutcome {
                stem: "fig_b",
                title: "B",
                drawn: Err("no PP/PP row".into()),
                note: None,
            },
        ];
        let md = report_md(&e, &figures);
        assert!(
            md.contains("### A\n\n![A](fig_a.png) ([SVG](fig_a.svg), [PDF](fig_a.pdf))\n\nNote: no active paths.\n")
        );
        assert!(md.contains("### B\n\nNot drawn: no PP/PP row.\n"), "{md}");
        assert!(md.contains("| ActivePath | ActivePath | **"), "{md}");
        assert!(
            md.contains("| AP/AP − PP/PP | all | 10 | – | +1.2 [-0.3, +2.0] |"),
            "{md}"
        );
        assert!(!md.contains("RandomPath"));
    }
}
