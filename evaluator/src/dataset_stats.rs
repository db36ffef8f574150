//! Statistics of a dataset's instance tables: instances per split, category and difficulty (the
//! paper's appendix table and Figure 3), the hard fractions spec §4 aims at, and the
//! visibility histogram.
use crate::error::Result;
use evr_core::categories::Category;
use evr_core::profile::Split;
use evr_core::shards::manifest::Manifest;
use evr_core::shards::schema::{Difficulty, InstanceRecord};
use std::collections::BTreeMap;
use std::path::Path;

/// Visibility histogram bins: [0, 0.1), …, [0.9, 1.0].
pub const VIS_BINS: usize = 10;

/// spec §4's balance target: hard fraction per split.
pub const HARD_SPLIT_RANGE: (f64, f64) = (0.40, 0.60);
/// spec §4's balance target: minimum hard fraction per category (in every split).
pub const HARD_CATEGORY_MIN: f64 = 0.25;

/// Counts of one split.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SplitStats {
    /// `[easy, hard]` per category.
    pub per_category: BTreeMap<Category, [u64; 2]>,
    /// Instances per visibility bin (see [`VIS_BINS`]).
    pub visibility: [u64; VIS_BINS],
}

impl SplitStats {
    /// `[easy, hard]` over all categories.
    pub fn totals(&self) -> [u64; 2] {
        self.per_category
            .values()
            .fold([0, 0], |a, c| [a[0] + c[0], a[1] + c[1]])
    }
    /// `[easy, hard]` of every category in [`Category::ALL`] order (zeros where absent).
    pub fn category_counts(&self) -> impl Iterator<Item = [u64; 2]> + '_ {
        Category::ALL
            .iter()
            .map(|k| self.per_category.get(k).copied().unwrap_or([0, 0]))
    }
    /// Hard fraction of the split (0 when empty).
    pub fn hard_fraction(&self) -> f64 {
        fraction(self.totals())
    }
}

/// The statistics of a dataset, per split.
pub type DatasetStats = BTreeMap<Split, SplitStats>;

fn fraction([e, h]: [u64; 2]) -> f64 {
    if e + h == 0 {
        0.0
    } else {
        h as f64 / (e + h) as f64
    }
}

/// Reads the instance tables of the dataset in `dir`.
pub fn read(dir: &Path) -> Result<DatasetStats> {
    let m = Manifest::load_dir(dir)?;
    let mut out = DatasetStats::new();
    for r in m.read_all_instances(dir)? {
        add(&mut out, &r);
    }
    Ok(out)
}

/// Counts one instance row.
pub fn add(s: &mut DatasetStats, r: &InstanceRecord) {
    let split = s.entry(r.split).or_default();
    let c = split.per_category.entry(r.category).or_insert([0, 0]);
    c[usize::from(r.difficulty == Difficulty::Hard)] += 1;
    let bin = ((r.visibility.clamp(0.0, 1.0) * VIS_BINS as f32) as usize).min(VIS_BINS - 1);
    split.visibility[bin] += 1;
}

/// Where the data misses spec §4's balance target, one line each (empty when it meets it).
pub fn balance_violations(s: &DatasetStats) -> Vec<String> {
    let mut v = Vec::new();
    for (split, st) in s {
        let f = st.hard_fraction();
        if f < HARD_SPLIT_RANGE.0 || f > HARD_SPLIT_RANGE.1 {
            v.push(format!("{}: {:.1} % hard", split.name(), 100.0 * f));
        }
        for (c, n) in &st.per_category {
            if fraction(*n) < HARD_CATEGORY_MIN {
                v.push(format!(
                    "{} {}: {:.1} % hard",
                    split.name(),
                    c.name(),
                    100.0 * fraction(*n)
                ));
            }
        }
    }
    v
}

/// The appendix table as Markdown (cells: total (easy/hard)), the hard fractions and the
/// visibility histogram.
pub fn markdown(s: &DatasetStats) -> String {
    let names: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
    let mut out = format!(
        "| split | {} | total | hard |\n|---|{}\n",
        names.join(" | "),
        "---|".repeat(Category::COUNT + 2)
    );
    for split in Split::ALL {
        let st = s.get(&split).cloned().unwrap_or_default();
        let cells: Vec<String> = st
            .category_counts()
            .map(|[e, h]| format!("{} ({e}/{h})", e + h))
            .collect();
        let [e, h] = st.totals();
        out += &format!(
            "| {} | {} | {} ({e}/{h}) | {:.1} % |\n",
            split.name(),
            cells.join(" | "),
            e + h,
            100.0 * st.hard_fraction()
        );
    }
    out += "\nCells: total (easy/hard). Hard: visibility < the profile's `hard_below`.\n\n";
    out += "| split |";
    for b in 0..VIS_BINS {
        out += &format!(" {:.1}–{:.1} |", b as f32 / 10.0, (b + 1) as f32 / 10.0);
    }
    out += &format!("\n|---|{}\n", "---|".repeat(VIS_BINS));
    for split in Split::ALL {
        let st = s.get(&split).cloned().unwrap_or_default();
        let cells: Vec<String> = st.visibility.iter().map(|n| n.to_string()).collect();
        out += &format!("| {} | {} |\n", split.name(), cells.join(" | "));
    }
    out += "\nInstances per visibility bin (visible px / amodal px at the spawn).\n";
    out
}

/// The appendix table as a LaTeX booktabs tabular (totals per split and category).
pub fn latex(s: &DatasetStats) -> String {
    let names: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
    let mut out = format!(
        "\\begin{{tabular}}{{l{}}}\n\\toprule\n & {} & total \\\\\n\\midrule\n",
        "r".repeat(Category::COUNT + 1),
        names.join(" & ")
    );
    for split in Split::ALL {
        let st = s.get(&split).cloned().unwrap_or_default();
        let cells: Vec<String> = st
            .category_counts()
            .map(|[e, h]| (e + h).to_string())
            .collect();
        let [e, h] = st.totals();
        out += &format!(
            "{} & {} & {} \\\\\n",
            split.name(),
            cells.join(" & "),
            e + h
        );
    }
    out + "\\bottomrule\n\\end{tabular}\n"
}

/// The statistics as JSON: split → {category → {total, easy, hard}, hard_fraction, visibility}.
pub fn json(s: &DatasetStats) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for (split, st) in s {
        let mut r = serde_json::Map::new();
        for (c, [e, h]) in &st.per_category {
            r.insert(
                c.name().into(),
                serde_json::json!({"total": e + h, "easy": e, "hard": h}),
            );
        }
        r.insert("hard_fraction".into(), st.hard_fraction().into());
        r.insert("visibility_histogram".into(), st.visibility.to_vec().into());
        out.insert(split.name().into(), r.into());
    }
    out.into()
}

/// Figure 3: per category, three grouped bars (train / val / test), each stacked hard (lower,
/// orange) below easy (upper, blue). Written to `out` atomically.
pub fn object_occurrences(s: &DatasetStats, out: &Path) -> Result<()> {
    use crate::figures::{EASY, HARD, ensure_font, fig_err};
    use plotters::prelude::*;
    ensure_font(out)?;
    let err = fig_err(out);
    let tmp = out.with_extension("tmp.png");
    let (w, h) = (1200u32, 520u32);
    let max = s
        .values()
        .flat_map(|st| st.per_category.values())
        .map(|[e, h]| e + h)
        .max()
        .unwrap_or(1)
        .max(1);
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        // x: category k occupies [4k, 4k + 3) with one gap unit; bars are one unit wide.
        let groups = Category::COUNT as f64;
        let mut chart = ChartBuilder::on(&root)
            .margin(16)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .caption(
                "Object occurrences per category (train / val / test)",
                ("sans-serif", 22),
            )
            .build_cartesian_2d(-0.5f64..groups * 4.0 - 0.5, 0f64..max as f64 * 1.08)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .light_line_style(TRANSPARENT)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .y_desc("instances")
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for (k, c) in Category::ALL.iter().enumerate() {
            for (j, split) in Split::ALL.iter().enumerate() {
                let [e, hd] = s
                    .get(split)
                    .and_then(|st| st.per_category.get(c))
                    .copied()
                    .unwrap_or([0, 0]);
                let x0 = k as f64 * 4.0 + j as f64 - 0.45;
                let x1 = x0 + 0.9;
                let bars = [
                    Rectangle::new([(x0, 0.0), (x1, hd as f64)], HARD.filled()),
                    Rectangle::new([(x0, hd as f64), (x1, (hd + e) as f64)], EASY.filled()),
                ];
                chart.draw_series(bars).map_err(|e| err(e.to_string()))?;
            }
            // Category names centred under their group, in the label area below the axis.
            let (px, py) = chart.backend_coord(&(k as f64 * 4.0 + 1.0, 0.0));
            let label = Text::new(
                c.name().to_string(),
                (px - 4 * c.name().len() as i32, py + 10),
                ("sans-serif", 16).into_font().color(&BLACK),
            );
            root.draw(&label).map_err(|e| err(e.to_string()))?;
        }
        for (name, col) in [("easy", EASY), ("hard", HARD)] {
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(|e| err(e.to_string()))?
                .label(name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], col.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| err(e.to_string()))
}

/// Writes `stats.md`, `stats.tex`, `stats.json` and `figure3.png` into `dir`.
pub fn write_report(s: &DatasetStats, dir: &Path) -> Result<()> {
    use evr_core::error::{Error as CoreError, write_atomic};
    std::fs::create_dir_all(dir).map_err(|e| CoreError::io(dir, e))?;
    write_atomic(&dir.join("stats.md"), markdown(s).as_bytes())?;
    write_atomic(&dir.join("stats.tex"), latex(s).as_bytes())?;
    write_atomic(&dir.join("stats.json"), json(s).to_string().as_bytes())?;
    object_occurrences(s, &dir.join("figure3.png"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use evr_core::bbox::PixelBox;
    use evr_core::pose::Pose;

    fn row(split: Split, c: Category, vis: f32) -> InstanceRecord {
        InstanceRecord {
            instance_id: String::new(),
            split,
            house_id: String::new(),
            object_id: 1,
            category: c,
            difficulty: Difficulty::of(vis, 0.5),
            visibility: vis,
            spawn: Pose::new(0.0, 0.0, 0.0),
            distance_m: 3.0,
            visible_box: PixelBox::EMPTY,
            amodal_box: PixelBox::EMPTY,
            visible_area: 0,
            amodal_area: 0,
            shortest_actions: Vec::new(),
            shortest_len: 0,
            random_paths: 0,
        }
    }

    #[test]
    fn counts_fractions_and_violations() {
        let mut s = DatasetStats::new();
        for v in [0.25, 0.45, 0.7, 1.0] {
            add(&mut s, &row(Split::Train, Category::Bed, v));
        }
        add(&mut s, &row(Split::Train, Category::Sofa, 0.9));
        let t = &s[&Split::Train];
        assert_eq!(t.per_category[&Category::Bed], [2, 2]);
        assert_eq!(t.totals(), [3, 2]);
        assert!((t.hard_fraction() - 0.4).abs() < 1e-9);
        assert_eq!(t.visibility[2] + t.visibility[4], 2);
        assert_eq!(t.visibility[9], 2, "0.9 and 1.0 share the last bin");
        assert_eq!(balance_violations(&s), vec!["train sofa: 0.0 % hard"]);
        assert!(markdown(&s).contains("| train | 4 (2/2) |"));
        assert_eq!(json(&s)["train"]["bed"]["hard"], 2);
    }

    #[test]
    fn figure_3_is_a_png_with_both_colours() {
        let mut s = DatasetStats::new();
        for (i, split) in Split::ALL.iter().enumerate() {
            let st = s.entry(*split).or_default();
            for c in Category::ALL {
                st.per_category.insert(c, [10 + i as u64, 5]);
            }
        }
        let dir = std::env::temp_dir().join(format!("evr-fig3-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("figure3.png");
        object_occurrences(&s, &p).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (1200, 520));
        let has = |c: plotters::style::RGBColor| img.pixels().any(|p| p.0 == [c.0, c.1, c.2]);
        assert!(
            has(crate::figures::EASY) && has(crate::figures::HARD),
            "both bar colours drawn"
        );
    }
}
