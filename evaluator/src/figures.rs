//! The training and policy curves as PNG (plotters, bitmap backend), and the house style the
//! other figures share (font, colours, chart frame, legend): `dataset_stats` draws Figure 3 and
//! `paper_figures` the result figures with it. Text uses DejaVu Sans from the system (Debian's
//! `fonts-dejavu-core`, installed by `scripts/setup.sh`), or the TTF named by `$EVR_FONT`.
use crate::error::{Error, Result};
use evr_core::run::{MetricsLine, read_metrics};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Where DejaVu Sans is looked for, after `$EVR_FONT`.
const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// The paper's bar colours: easy (upper, blue), hard (lower, orange).
pub(crate) const EASY: RGBColor = RGBColor(31, 119, 180);
pub(crate) const HARD: RGBColor = RGBColor(255, 127, 14);

/// Registers the sans-serif font once; the error names where it was looked for.
pub(crate) fn ensure_font(out: &Path) -> Result<()> {
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let mut tried: Vec<PathBuf> = std::env::var_os("EVR_FONT")
            .map(PathBuf::from)
            .into_iter()
            .collect();
        tried.extend(FONT_PATHS.iter().map(PathBuf::from));
        let found = tried.iter().find_map(|p| std::fs::read(p).ok());
        let Some(bytes) = found else {
            return Err(format!(
                "no TTF font found (tried {}); install fonts-dejavu-core or set EVR_FONT",
                tried
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        };
        // plotters keeps registered fonts for the process's lifetime.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "the font file is not a valid TTF".to_string())
    })
    .clone()
    .map_err(|message| Error::Figure {
        path: out.to_path_buf(),
        message,
    })
}

pub(crate) fn fig_err(out: &Path) -> impl Fn(String) -> Error + '_ {
    move |message| Error::Figure {
        path: out.to_path_buf(),
        message,
    }
}

/// An x-y chart of `f64` ranges on `area` with the house style: caption, mesh, axis labels.
pub(crate) fn line_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    out: &Path,
) -> Result<
    ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
> {
    let err = fig_err(out);
    let mut c = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .caption(caption, ("sans-serif", 18))
        .build_cartesian_2d(x, y)
        .map_err(|e| err(e.to_string()))?;
    // Steps, epochs and updates are whole numbers: no "2.0" under the axis.
    let whole = |x: &f64| {
        if x.fract() == 0.0 {
            format!("{x:.0}")
        } else {
            format!("{x}")
        }
    };
    c.configure_mesh()
        .x_desc(x_desc)
        .x_label_formatter(&whole)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    Ok(c)
}

/// Draws the series labels of `c` in a framed box at `pos`.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    c: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    pos: SeriesLabelPosition,
    out: &Path,
) -> Result<()> {
    c.configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| fig_err(out)(e.to_string()))
}

/// Training curves of a run from its `metrics.jsonl`: the training loss per step (left) and
/// the validation metrics per epoch with the copy baselines dashed (right). Written atomically.
pub fn training_curves(metrics: &Path, out: &Path) -> Result<()> {
    ensure_font(out)?;
    let err = fig_err(out);
    let mut loss: Vec<(f64, f64)> = Vec::new();
    let mut val: Vec<(f64, [f64; 3], [f64; 3])> = Vec::new();
    for line in read_metrics(metrics)? {
        match line {
            MetricsLine::Train(l) => loss.push((l.step as f64, l.loss)),
            MetricsLine::Val(v) => val.push((
                v.epoch as f64,
                [v.class_acc, v.box_iou, v.mask_iou],
                [
                    v.baseline_class_acc,
                    v.baseline_box_iou,
                    v.baseline_mask_iou,
                ],
            )),
            MetricsLine::PolicyTrain(_)
            | MetricsLine::PolicyVal(_)
            | MetricsLine::DenseTrain(_)
            | MetricsLine::DenseVal(_) => {}
        }
    }
    let tmp = out.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (1200, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (left, right) = root.split_horizontally(600);
        let max_step = loss.iter().map(|p| p.0).fold(1.0, f64::max);
        let max_loss = loss
            .iter()
            .map(|p| p.1)
            .filter(|x| x.is_finite())
            .fold(1e-3, f64::max);
        let mut c = line_chart(
            &left,
            "training loss",
            0f64..max_step,
            0f64..max_loss * 1.05,
            "step",
            out,
        )?;
        c.draw_series(LineSeries::new(loss.iter().copied(), EASY.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?;

        let max_epoch = val.iter().map(|p| p.0).fold(1.0, f64::max);
        let mut c = line_chart(
            &right,
            "validation (dashed: copy baselines)",
            0.5f64..max_epoch + 0.5,
            0f64..1f64,
            "epoch",
            out,
        )?;
        let colours = [
            RGBColor(31, 119, 180),
            RGBColor(255, 127, 14),
            RGBColor(44, 160, 44),
        ];
        for (k, name) in ["Clss-Acc", "ABox-IoU", "AMask-IoU"].iter().enumerate() {
            let col = colours[k];
            c.draw_series(LineSeries::new(
                val.iter().map(|p| (p.0, p.1[k])),
                col.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
            if let Some(b) = val.last().map(|p| p.2[k]).filter(|b| b.is_finite()) {
                c.draw_series(DashedLineSeries::new(
                    [(0.5, b), (max_epoch + 0.5, b)],
                    6,
                    4,
                    col.stroke_width(1),
                ))
                .map_err(|e| err(e.to_string()))?;
            }
        }
        legend(&mut c, SeriesLabelPosition::LowerRight, out)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| err(e.to_string()))
}

/// Stage-2 curves of a run from its `metrics.jsonl`: the mean episode reward per update
/// (training episodes thin, the greedy policy on val thick, the random policy and the shortest
/// paths on val dashed) and the share of each action in the training episodes per update.
pub fn policy_curves(metrics: &Path, out: &Path) -> Result<()> {
    ensure_font(out)?;
    let err = fig_err(out);
    let mut train: Vec<(f64, f64, Vec<f64>)> = Vec::new();
    let mut val: Vec<(f64, f64)> = Vec::new();
    let mut refs = (f64::NAN, f64::NAN);
    for line in read_metrics(metrics)? {
        match line {
            MetricsLine::PolicyTrain(u) => {
                let total = (u.actions.iter().sum::<u64>() as f64).max(1.0);
                train.push((
                    u.step as f64,
                    u.reward,
                    u.actions.iter().map(|&c| c as f64 / total).collect(),
                ));
            }
            MetricsLine::PolicyVal(v) => {
                val.push((v.step as f64, v.reward));
                refs = (v.random_reward, v.shortest_reward);
            }
            MetricsLine::Train(_)
            | MetricsLine::Val(_)
            | MetricsLine::DenseTrain(_)
            | MetricsLine::DenseVal(_) => {}
        }
    }
    let tmp = out.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (1200, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (left, right) = root.split_horizontally(600);
        let max_step = train.iter().map(|p| p.0).fold(1.0, f64::max);
        let ys = train
            .iter()
            .map(|p| p.1)
            .chain(val.iter().map(|p| p.1))
            .chain([refs.0, refs.1])
            .filter(|x| x.is_finite());
        let (lo, hi) = ys.fold((0f64, 1e-3f64), |(a, b), y| (a.min(y), b.max(y)));
        let pad = 0.05 * (hi - lo).max(1e-3);
        let mut c = line_chart(
            &left,
            "episode reward (thick: val; dashed: random, shortest)",
            0f64..max_step,
            (lo - pad)..(hi + pad),
            "update",
            out,
        )?;
        c.draw_series(LineSeries::new(
            train.iter().map(|p| (p.0, p.1)),
            EASY.mix(0.4).stroke_width(1),
        ))
        .map_err(|e| err(e.to_string()))?;
        c.draw_series(LineSeries::new(val.iter().copied(), EASY.stroke_width(3)))
            .map_err(|e| err(e.to_string()))?;
        for (r, col) in [(refs.0, BLACK), (refs.1, HARD)] {
            if r.is_finite() {
                c.draw_series(DashedLineSeries::new(
                    [(0.0, r), (max_step, r)],
                    6,
                    4,
                    col.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?;
            }
        }

        let mut c = line_chart(
            &right,
            "actions in training episodes",
            0f64..max_step,
            0f64..1f64,
            "update",
            out,
        )?;
        for (k, a) in evr_core::actions::Action::ALL.iter().enumerate() {
            let col = Palette99::pick(k).to_rgba();
            c.draw_series(LineSeries::new(
                train.iter().filter_map(|p| p.2.get(k).map(|f| (p.0, *f))),
                col.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(a.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
        }
        legend(&mut c, SeriesLabelPosition::UpperRight, out)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_curves_draw_from_metrics_jsonl() {
        let dir = std::env::temp_dir().join(format!("evr-curves-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let m = dir.join("metrics.jsonl");
        let mut lines = String::new();
        for s in 1..=20 {
            let l = MetricsLine::Train(evr_core::run::PerceptionStep {
                step: s,
                epoch: (s - 1) / 10,
                lr: 0.01,
                loss: 3.0 / s as f64,
                loss_class: 1.0,
                loss_box: 1.0,
                loss_mask: 1.0,
                loss_depth: None,
                train_acc: 0.5,
                step_seconds: 0.1,
            });
            lines += &(serde_json::to_string(&l).unwrap() + "\n");
        }
        for e in 1..=2 {
            let l = MetricsLine::Val(evr_core::run::PerceptionVal {
                epoch: e,
                step: 10 * e,
                class_acc: 0.1 * e as f64,
                box_iou: 0.5,
                mask_iou: 0.4,
                score: 0.5,
                best: true,
                baseline_class_acc: 0.2,
                baseline_box_iou: 0.3,
                baseline_mask_iou: 0.3,
            });
            lines += &(serde_json::to_string(&l).unwrap() + "\n");
        }
        std::fs::write(&m, lines).unwrap();
        let p = dir.join("curves.png");
        training_curves(&m, &p).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (1200, 480));
        // The loss line (blue) is drawn.
        assert!(img.pixels().any(|px| px.0 == [EASY.0, EASY.1, EASY.2]));
        std::fs::write(&m, "not json\n").unwrap();
        let e = training_curves(&m, &p).unwrap_err().to_string();
        assert!(e.contains("metrics.jsonl") && e.contains("line 1"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
