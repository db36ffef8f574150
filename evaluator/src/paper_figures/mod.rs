//! The paper's result figures (spec §8) from an evaluation: metrics per step on hard samples
//! (Figure 6, `fig:step_perf`), the relative improvement per category over PP/PP (Figure 7,
//! `fig:amask_barchart`), the action distributions at steps 1/3/5/7/10 (`fig:action_dist`) and
//! the distance to the target per step (`fig:step_vis_dist`). Each figure is drawn once per
//! backend from the same code, as PNG and as SVG ([`SvgBackend`]); one whose inputs are absent
//! is skipped with the reason, never failing the evaluation.
use crate::error::{Error, Result};
use crate::evaluation::Evaluation;
use crate::figures::ensure_font;
use crate::protocol::RowName;
use evr_core::error::write_atomic;
use evr_core::profile::Split;
use evr_core::shards::PathKind;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::{Path, PathBuf};

mod svg;
pub use svg::SvgBackend;
mod actions;
mod category;
mod distance;
mod paths;
mod steps;
pub use actions::{ACTION_STEPS, ActionShares, action_shares};
pub use category::{CategoryGains, GAIN_PANELS, category_gain};
pub use distance::{DistanceCurves, distance_curves};
pub use paths::{PathSet, Trajectory, load_trajectories};
pub use steps::{StepCurves, steps_hard};

/// A figure that draws itself on any plotters backend, so PNG and SVG come from one code path.
pub trait Figure {
    /// Size in pixels (the SVG's user units).
    fn size(&self) -> (u32, u32);
    /// Draws the whole figure on `root`; `out` names the file in errors.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, out: &Path) -> Result<()>;
}

/// Maps any drawing error to [`Error::Figure`] naming `out`.
fn ferr<E: ToString>(out: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::Figure {
        path: out.to_path_buf(),
        message: e.to_string(),
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Writes `f` as `<stem>.png` and `<stem>.svg`, each atomically; returns both paths.
pub fn write_figure(f: &impl Figure, stem: &Path) -> Result<Vec<PathBuf>> {
    let (png, svg) = (stem.with_extension("png"), stem.with_extension("svg"));
    ensure_font(&png)?;
    // BitMapBackend picks the encoder from the extension, so the temporary name ends in .png.
    let tmp = stem.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, f.size()).into_drawing_area();
        f.draw(&root, &png)?;
        root.present().map_err(ferr(&png))?;
    }
    std::fs::rename(&tmp, &png).map_err(ferr(&png))?;
    let mut text = String::new();
    {
        let root = SvgBackend::new(&mut text, f.size()).into_drawing_area();
        f.draw(&root, &svg)?;
        root.present().map_err(ferr(&svg))?;
    }
    write_atomic(&svg, text.as_bytes())?;
    let pdf = stem.with_extension("pdf");
    svg_to_pdf(&svg, &pdf)?;
    Ok(vec![png, svg, pdf])
}

/// The vector PDF of an SVG, by librsvg's `rsvg-convert` (Debian `librsvg2-bin`, installed by
/// `scripts/setup.sh`): no PDF backend for plotters exists in the registry, and librsvg
/// renders our SVG exactly as the PNG looks. cairo stamps the PDF with its creation time unless
/// `SOURCE_DATE_EPOCH` is set, so it is set to 0: the same results give the same bytes.
fn svg_to_pdf(svg: &Path, pdf: &Path) -> Result<()> {
    let err = |message: String| Error::Output {
        path: pdf.to_path_buf(),
        message,
    };
    let tmp = pdf.with_extension("tmp.pdf");
    let out = std::process::Command::new("rsvg-convert")
        .args(["-f", "pdf", "-o"])
        .env("SOURCE_DATE_EPOCH", "0")
        .arg(&tmp)
        .arg(svg)
        .output()
        .map_err(|e| {
            err(format!(
                "cannot run rsvg-convert ({e}): install librsvg2-bin (scripts/setup.sh does)"
            ))
        })?;
    if !out.status.success() {
        return Err(err(format!(
            "rsvg-convert failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    std::fs::rename(&tmp, pdf).map_err(|e| err(e.to_string()))
}

/// One colour per Table 1 row, the same in every figure.
pub fn row_colour(r: RowName) -> RGBColor {
    match r {
        RowName::PpPp => RGBColor(0, 0, 0),
        RowName::SpPp => RGBColor(127, 127, 127),
        RowName::SpPpStar => RGBColor(140, 86, 75),
        RowName::SpRp => RGBColor(44, 160, 44),
        RowName::SpSp => RGBColor(31, 119, 180),
        RowName::SpAp => RGBColor(255, 127, 14),
        RowName::ApAp => RGBColor(214, 39, 40),
        RowName::ApPpStar => RGBColor(148, 103, 189),
    }
}

/// One colour per path kind (shortest blue, random green, active red, as their rows).
pub fn kind_colour(k: PathKind) -> RGBColor {
    match k {
        PathKind::Shortest => row_colour(RowName::SpSp),
        PathKind::Random => row_colour(RowName::SpRp),
        PathKind::Active => row_colour(RowName::ApAp),
    }
}

/// A path kind as the paper names it.
pub fn kind_label(k: PathKind) -> &'static str {
    match k {
        PathKind::Shortest => "ShortestPath",
        PathKind::Random => "RandomPath",
        PathKind::Active => "ActivePath (learned)",
    }
}

/// One colour per action (plotters' palette, as in the stage-2 training curves).
fn action_colour(k: usize) -> RGBColor {
    let c = Palette99::pick(k).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// Width of the legend column beside a figure's panels.
const LEGEND_W: u32 = 170;

/// How a legend entry shows its series.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Swatch {
    /// A solid line (a moving row, a path kind).
    Line,
    /// A dashed line (a passive-test row).
    Dashed,
    /// A filled box (a bar series).
    Bar,
}

/// A legend column on `area`: one swatch and label per entry, top down. Beside the panels
/// rather than inside them, so it never hides a line or bar.
fn side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor, Swatch)],
    out: &Path,
) -> Result<()> {
    let err = ferr(out);
    let font = ("sans-serif", 15)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (label, col, swatch)) in entries.iter().enumerate() {
        let y = 60 + 26 * i as i32;
        match swatch {
            Swatch::Bar => area.draw(&Rectangle::new([(8, y - 7), (30, y + 7)], col.filled())),
            Swatch::Line => area.draw(&PathElement::new([(6, y), (32, y)], col.stroke_width(3))),
            Swatch::Dashed => area
                .draw(&PathElement::new([(6, y), (14, y)], col.stroke_width(3)))
                .and_then(|_| {
                    area.draw(&PathElement::new([(22, y), (32, y)], col.stroke_width(3)))
                }),
        }
        .map_err(&err)?;
        area.draw(&Text::new(label.clone(), (40, y), font.clone()))
            .map_err(&err)?;
    }
    Ok(())
}

/// The legend entries of the rows.
fn row_entries<'a>(
    rows: impl Iterator<Item = &'a RowName>,
    bars: bool,
) -> Vec<(String, RGBColor, Swatch)> {
    rows.map(|r| {
        let swatch = match (bars, r.moves()) {
            (true, _) => Swatch::Bar,
            (false, true) => Swatch::Line,
            (false, false) => Swatch::Dashed,
        };
        (r.name().to_string(), row_colour(*r), swatch)
    })
    .collect()
}

/// A y range over `values` with 6 % headroom, `base` included (bars grow from it), never
/// narrower than `min_span`, clamped to `clamp`.
fn y_range(
    values: impl Iterator<Item = f64>,
    base: Option<f64>,
    min_span: f64,
    clamp: Range<f64>,
) -> Range<f64> {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .chain(base)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        (lo, hi) = (clamp.start.max(0.0), clamp.end.min(1.0));
    }
    let pad = 0.06 * (hi - lo);
    (lo, hi) = (lo - pad, hi + pad);
    if hi - lo < min_span {
        let mid = (lo + hi) / 2.0;
        (lo, hi) = (mid - min_span / 2.0, mid + min_span / 2.0);
    }
    lo.max(clamp.start)..hi.min(clamp.end)
}

/// Draws `curve` (one value per step, gaps at None), dotted unless dashed; `label` names it
/// once for a plotters legend.
fn draw_curve<DB: DrawingBackend>(
    c: &mut Chart<'_, DB>,
    curve: &[Option<f64>],
    label: &str,
    col: RGBColor,
    dashed: bool,
    out: &Path,
) -> Result<()> {
    let err = ferr(out);
    // Runs of defined values, split where a step has none.
    let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (t, v) in curve.iter().enumerate() {
        match (v, segments.last_mut()) {
            (Some(v), Some(seg)) => seg.push((t as f64, *v)),
            _ => segments.push(Vec::new()),
        }
    }
    let style = col.stroke_width(2);
    let mut labelled = false;
    for seg in segments.into_iter().filter(|s| !s.is_empty()) {
        let anno = if dashed {
            c.draw_series(DashedLineSeries::new(seg.clone(), 8, 5, style))
        } else {
            c.draw_series(LineSeries::new(seg.clone(), style))
        }
        .map_err(&err)?;
        if !labelled {
            anno.label(label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
            });
            labelled = true;
        }
        if !dashed {
            let dots = seg.into_iter().map(|p| Circle::new(p, 3, col.filled()));
            c.draw_series(dots).map_err(&err)?;
        }
    }
    Ok(())
}

/// One series of a grouped bar chart: its colour and a value per group (None: no bar).
struct Bars<'a> {
    colour: RGBColor,
    values: &'a [Option<f64>],
}

/// A grouped bar chart on `area`: one group per label (named under the axis, drawn on `page`,
/// the figure's whole area), one bar per series in each group, a zero line when y goes
/// negative.
fn bar_panel<DB: DrawingBackend>(
    page: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    groups: &[String],
    series: &[Bars],
    (y, y_desc): (Range<f64>, &str),
    out: &Path,
) -> Result<()> {
    let err = ferr(out);
    let n = groups.len().max(1) as f64;
    let mut c = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(34)
        .y_label_area_size(60)
        .caption(caption, ("sans-serif", 18))
        .build_cartesian_2d(-0.5..n - 0.5, y.clone())
        .map_err(&err)?;
    c.configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(&err)?;
    let width = 0.8 / series.len().max(1) as f64;
    for (j, s) in series.iter().enumerate() {
        let col = s.colour;
        let rects = s.values.iter().enumerate().filter_map(|(k, v)| {
            let x0 = k as f64 - 0.4 + j as f64 * width;
            v.map(|v| Rectangle::new([(x0, 0.0), (x0 + 0.9 * width, v)], col.filled()))
        });
        c.draw_series(rects).map_err(&err)?;
    }
    if y.start < 0.0 {
        c.draw_series(LineSeries::new([(-0.5, 0.0), (n - 0.5, 0.0)], BLACK))
            .map_err(&err)?;
    }
    let font = ("sans-serif", 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (k, g) in groups.iter().enumerate() {
        let (px, py) = c.backend_coord(&(k as f64, y.start));
        page.draw(&Text::new(g.clone(), (px, py + 8), font.clone()))
            .map_err(&err)?;
    }
    Ok(())
}

/// One paper figure of an evaluation: its files, or why it was not drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureOutcome {
    /// File stem in `results/` (`fig_steps_hard`).
    pub stem: &'static str,
    /// What it shows, for the report.
    pub title: &'static str,
    /// The PNG and SVG written, or the reason it was skipped.
    pub drawn: std::result::Result<Vec<PathBuf>, String>,
    /// A remark on what it leaves out (no active paths), if any.
    pub note: Option<String>,
}

/// Draws `data` as `<dir>/<stem>.{png,svg}`, or on a skip removes the files an earlier run
/// left (a rerun must not show a stale figure).
fn outcome<F: Figure>(
    dir: &Path,
    stem: &'static str,
    title: &'static str,
    data: std::result::Result<F, String>,
    note: Option<String>,
) -> Result<FigureOutcome> {
    let base = dir.join(stem);
    let drawn = match data {
        Ok(f) => Ok(write_figure(&f, &base)?),
        Err(why) => {
            for ext in ["png", "svg", "pdf"] {
                let _ = std::fs::remove_file(base.with_extension(ext));
            }
            Err(why)
        }
    };
    Ok(FigureOutcome {
        stem,
        title,
        drawn,
        note,
    })
}

/// Why the active paths are missing from the path figures, if they are.
fn active_note(paths: &PathSet) -> Option<String> {
    if !paths.of(PathKind::Active).is_empty() {
        return None;
    }
    let split = paths.split.map_or("evaluated", Split::name);
    Some(match &paths.rollout {
        None => "rows.json names no `rollout`, so the learned policy's (active) paths are \
                 not shown"
            .into(),
        Some(d) => format!(
            "the rollout {} holds no active episodes of the {split} split",
            d.display()
        ),
    })
}

/// Draws every paper figure of `e` (and of `paths`) into `dir`.
pub fn draw_all(dir: &Path, e: &Evaluation, paths: &PathSet) -> Result<Vec<FigureOutcome>> {
    let note = active_note(paths);
    Ok(vec![
        outcome(
            dir,
            "fig_steps_hard",
            "Metrics per step on hard samples (the paper's Figure 6)",
            steps_hard(e),
            None,
        )?,
        outcome(
            dir,
            "fig_category_gain",
            "Relative improvement over PP/PP per category (the paper's Figure 7)",
            category_gain(e),
            None,
        )?,
        outcome(
            dir,
            "fig_actions",
            "Distribution of actions at steps 1, 3, 5, 7, 10 (shortest vs learned paths)",
            action_shares(paths, &ACTION_STEPS, e.last_step),
            note.clone(),
        )?,
        outcome(
            dir,
            "fig_distance",
            "Mean distance to the target per step",
            distance_curves(paths),
            note,
        )?,
    ])
}

#[cfg(test)]
mod tests {
    use super::category::relative;
    use super::*;
    use crate::latex::tests::sample;
    use crate::protocol::{Group, Metric};

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("evr-paperfig-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Draws `f` into a fresh folder and returns the PNG's pixels; the SVG has the same size and
    /// the PDF is one.
    fn render(f: &impl Figure, name: &str) -> image::RgbImage {
        let dir = tmp(name);
        let files = write_figure(f, &dir.join(name)).unwrap();
        assert_eq!(files.len(), 3);
        let pdf = std::fs::read(&files[2]).unwrap();
        assert!(pdf.starts_with(b"%PDF"), "{name}.pdf");
        let img = image::open(&files[0]).unwrap().to_rgb8();
        let (w, h) = f.size();
        assert_eq!(img.dimensions(), (w, h));
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        assert!(
            svg.contains(&format!("width=\"{w}\" height=\"{h}\"")),
            "{name}"
        );
        assert!(svg.contains("<text") && svg.ends_with("</svg>\n"), "{name}");
        let _ = std::fs::remove_dir_all(&dir);
        img
    }

    fn has(img: &image::RgbImage, c: RGBColor) -> bool {
        img.pixels().any(|p| p.0 == [c.0, c.1, c.2])
    }

    /// An evaluation with every row; the moving rows' hard curves rise, each at its own slope.
    fn evaluation() -> Evaluation {
        let mut e = sample(&[]);
        for (i, r) in e.rows.iter_mut().enumerate() {
            for m in Metric::ALL {
                let slope = if r.row.moves() { 0.01 * i as f64 } else { 0.0 };
                let curve = (0..=10).map(|t| Some(0.3 + slope * t as f64)).collect();
                r.per_step.insert((m, Group::Hard), curve);
            }
        }
        e
    }

    #[test]
    fn steps_hard_draws_a_line_per_row() {
        let e = evaluation();
        let s = steps_hard(&e).unwrap();
        assert_eq!(s.rows.len(), 7);
        let img = render(&s, "steps");
        for r in [RowName::SpSp, RowName::SpAp, RowName::ApAp, RowName::PpPp] {
            assert!(has(&img, row_colour(r)), "{}", r.name());
        }
        let passive = sample(&[RowName::SpRp, RowName::SpSp, RowName::SpAp, RowName::ApAp]);
        assert!(steps_hard(&passive).unwrap_err().contains("no row moves"));
        // Moving rows without hard instances: nothing to draw.
        assert!(steps_hard(&sample(&[])).unwrap_err().contains("no hard"));
    }

    #[test]
    fn category_gain_is_relative_to_pp_pp() {
        let e = evaluation();
        let g = category_gain(&e).unwrap();
        assert_eq!(g.groups.len(), 9);
        assert_eq!(g.groups[8], Group::All);
        assert_eq!(g.rows.len(), 6);
        // sample(): a row's every cell is 0.05 above the previous row's, so SP/PP's Clss-Acc
        // on `all` is 0.45 against PP/PP's 0.40: +12.5 %.
        let (row, s) = &g.rows[0];
        assert_eq!(*row, RowName::SpPp);
        assert!((s[1][8].unwrap() - 12.5).abs() < 1e-9, "{:?}", s[1][8]);
        let img = render(&g, "gain");
        assert!(has(&img, row_colour(RowName::ApAp)) && has(&img, row_colour(RowName::SpRp)));
        assert!(category_gain(&sample(&[RowName::PpPp])).is_err());
        assert_eq!(relative(Some(1.0), Some(0.0)), None);
    }

    fn paths() -> PathSet {
        let traj = |a: u8, d0: f32, slope: f32| Trajectory {
            actions: vec![a; 10],
            distance_m: (0..=10).map(|t| d0 + slope * t as f32).collect(),
        };
        PathSet {
            split: Some(Split::Test),
            kinds: vec![
                (
                    PathKind::Shortest,
                    vec![traj(0, 4.0, -0.2), traj(4, 5.0, -0.1)],
                ),
                (PathKind::Random, vec![traj(2, 4.0, 0.0)]),
                (PathKind::Active, vec![traj(1, 4.0, 0.05)]),
            ],
            rollout: Some("r".into()),
        }
    }

    #[test]
    fn action_shares_count_the_step_t_action() {
        let a = action_shares(&paths(), &ACTION_STEPS, 10).unwrap();
        assert_eq!(a.steps, ACTION_STEPS);
        assert_eq!(a.kinds.len(), 2, "shortest and active only");
        let (k, n, shares) = &a.kinds[0];
        assert_eq!((*k, *n), (PathKind::Shortest, 2));
        assert_eq!(shares[0], [0.5, 0.0, 0.0, 0.0, 0.5, 0.0]);
        assert_eq!(a.kinds[1].2[4][1], 1.0);
        let img = render(&a, "actions");
        assert_eq!(img.dimensions(), (1400 + LEGEND_W, 500));
        assert!(has(&img, action_colour(0)) && has(&img, action_colour(1)));
        // Steps past T are left out.
        assert_eq!(
            action_shares(&paths(), &ACTION_STEPS, 4).unwrap().steps,
            [1, 3]
        );
        assert!(action_shares(&PathSet::default(), &ACTION_STEPS, 10).is_err());
    }

    #[test]
    fn distance_curves_average_per_step() {
        let d = distance_curves(&paths()).unwrap();
        assert_eq!(d.kinds.len(), 3);
        let (_, n, c) = &d.kinds[0];
        assert_eq!(*n, 2);
        assert_eq!(c.len(), 11);
        // (4 − 10 · 0.2 + 5 − 10 · 0.1) / 2
        assert!((c[10].unwrap() - 3.0).abs() < 1e-6, "{c:?}");
        let img = render(&d, "distance");
        for k in [PathKind::Shortest, PathKind::Random, PathKind::Active] {
            assert!(has(&img, kind_colour(k)), "{}", k.name());
        }
        assert!(distance_curves(&PathSet::default()).is_err());
    }

    #[test]
    fn draw_all_skips_what_is_missing_and_removes_stale_files() {
        let dir = tmp("all");
        let e = evaluation();
        let full = draw_all(&dir, &e, &paths()).unwrap();
        assert!(full.iter().all(|f| f.drawn.is_ok() && f.note.is_none()));
        assert!(dir.join("fig_steps_hard.png").is_file());
        let mut no_rollout = paths();
        no_rollout.kinds.pop();
        no_rollout.rollout = None;
        let e = sample(&[RowName::PpPp]);
        let part = draw_all(&dir, &e, &no_rollout).unwrap();
        assert!(part[0].drawn.as_ref().unwrap_err().contains("no hard"));
        assert!(part[1].drawn.as_ref().unwrap_err().contains("PP/PP"));
        assert!(
            !dir.join("fig_steps_hard.png").exists(),
            "stale figure removed"
        );
        assert!(part[2].drawn.is_ok());
        assert!(part[3].note.as_ref().unwrap().contains("no `rollout`"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
