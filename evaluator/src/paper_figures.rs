//! The paper's result figures (spec §8) from an evaluation: metrics per step on hard samples
//! (Figure 6, `fig:step_perf`), the relative improvement per category over PP/PP (Figure 7,
//! `fig:amask_barchart`), the action distributions at steps 1/3/5/7/10 (`fig:action_dist`) and
//! the distance to the target per step (`fig:step_vis_dist`). Each figure is drawn once per
//! backend from the same code, as PNG and as SVG ([`SvgBackend`]); one whose inputs are absent
//! is skipped with the reason, never failing the evaluation.
use crate::error::{Error, Result};
use crate::figures::{ensure_font, legend, line_chart};
use crate::protocol::{Evaluation, Group, Metric, RowName, RowResult};
use arrow_array::{Array, Float32Array, ListArray, RecordBatch, StringArray, UInt8Array};
use evr_generator::actions::Action;
use evr_generator::error::write_atomic;
use evr_generator::profile::Split;
use evr_generator::shards::{EpisodeRecord, Manifest, PathKind, ShardReader, TableKind};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::{Path, PathBuf};

mod svg;
pub use svg::SvgBackend;

/// The steps whose action distribution the paper shows (`actions::REPORTED_STEPS`, as the
/// step numbers of the predictions tables).
pub const ACTION_STEPS: [u32; 5] = {
    let s = evr_generator::actions::REPORTED_STEPS;
    [
        s[0] as u32,
        s[1] as u32,
        s[2] as u32,
        s[3] as u32,
        s[4] as u32,
    ]
};

/// The panels of the category figure: the paper's mean of the first three metrics, then each
/// metric on its own.
pub const GAIN_PANELS: [&str; 5] = [
    "mean of Clss-Acc, ABox-IoU, AMask-IoU (the paper's Figure 7)",
    "Clss-Acc",
    "ABox-IoU",
    "AMask-IoU",
    "AMask-Occ-IoU",
];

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
/// renders our SVG exactly as the PNG looks.
fn svg_to_pdf(svg: &Path, pdf: &Path) -> Result<()> {
    let err = |message: String| Error::Output {
        path: pdf.to_path_buf(),
        message,
    };
    let tmp = pdf.with_extension("tmp.pdf");
    let out = std::process::Command::new("rsvg-convert")
        .args(["-f", "pdf", "-o"])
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
fn relative(a: Option<f64>, b: Option<f64>) -> Option<f64> {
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

/// The actions and floor distances of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// T action indices ([`Action::ALL`] order).
    pub actions: Vec<u8>,
    /// T + 1 floor distances to the target's centre, metres.
    pub distance_m: Vec<f32>,
}

/// The episodes the path figures show, by path kind (shortest, random, active).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathSet {
    /// The split they come from.
    pub split: Option<Split>,
    /// Episodes per kind; a kind absent or empty is not shown.
    pub kinds: Vec<(PathKind, Vec<Trajectory>)>,
    /// The rollout directory the active paths were read from, if `rows.json` names one.
    pub rollout: Option<PathBuf>,
}

impl PathSet {
    /// The episodes of kind `k` (empty if none).
    pub fn of(&self, k: PathKind) -> &[Trajectory] {
        self.kinds
            .iter()
            .find(|(x, _)| *x == k)
            .map(|(_, t)| t.as_slice())
            .unwrap_or(&[])
    }
}

/// The episode columns read for the path figures (never the frames or masks).
const PATH_COLUMNS: [&str; 3] = ["path_kind", "actions", "distance_m"];

/// The episodes of `split` in the dataset (or rollout) at `dir` whose kind is one of `kinds`,
/// by kind in `kinds` order, reading only the three columns they need.
pub fn load_trajectories(
    dir: &Path,
    manifest: &Manifest,
    split: Split,
    kinds: &[PathKind],
) -> Result<Vec<(PathKind, Vec<Trajectory>)>> {
    let mut out: Vec<(PathKind, Vec<Trajectory>)> =
        kinds.iter().map(|&k| (k, Vec::new())).collect();
    for f in manifest.files_of(TableKind::Episodes, split) {
        let path = dir.join(&f.name);
        let reader = ShardReader::<EpisodeRecord>::open(&path)?;
        for g in 0..reader.info().row_groups {
            for batch in reader.read_group_columns(g, &PATH_COLUMNS)? {
                let rows = trajectories(&batch).map_err(|m| {
                    evr_generator::Error::shard(&path, None, format!("row group {g}: {m}"))
                })?;
                for (k, t) in rows {
                    if let Some((_, ts)) = out.iter_mut().find(|(x, _)| *x == k) {
                        ts.push(t);
                    }
                }
            }
        }
    }
    Ok(out)
}

/// The (kind, trajectory) of every row of a batch of [`PATH_COLUMNS`].
fn trajectories(b: &RecordBatch) -> std::result::Result<Vec<(PathKind, Trajectory)>, String> {
    fn col<'a, A: 'static>(b: &'a RecordBatch, name: &str) -> std::result::Result<&'a A, String> {
        b.column_by_name(name)
            .and_then(|c| c.as_any().downcast_ref::<A>())
            .ok_or_else(|| format!("column {name}: missing or of another type"))
    }
    fn items<A: Array + Clone + 'static>(l: &ListArray, i: usize) -> Option<A> {
        l.value(i).as_any().downcast_ref::<A>().cloned()
    }
    let kinds = col::<StringArray>(b, "path_kind")?;
    let actions = col::<ListArray>(b, "actions")?;
    let dist = col::<ListArray>(b, "distance_m")?;
    (0..b.num_rows())
        .map(|i| {
            let kind = PathKind::from_name(kinds.value(i))
                .ok_or_else(|| format!("unknown path_kind {:?}", kinds.value(i)))?;
            let a = items::<UInt8Array>(actions, i).ok_or("actions are not uint8")?;
            let d = items::<Float32Array>(dist, i).ok_or("distance_m is not float32")?;
            let t = Trajectory {
                actions: a.values().to_vec(),
                distance_m: d.values().to_vec(),
            };
            Ok((kind, t))
        })
        .collect()
}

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
    use super::*;
    use crate::latex::tests::sample;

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
