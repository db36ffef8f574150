//! Table 1 in the paper's layout (booktabs, grouped headers, percent with one decimal, the best
//! of each column in bold), its intervals and paired differences, and the per-category table.
//! Each is a `table*` that compiles in a plain `article` with `\usepackage{booktabs}`.
use crate::evaluation::Evaluation;
use crate::protocol::{Group, Metric, PairResult, RowName, RowResult};
use evr_core::categories::Category;

/// A fraction as percent with one decimal (`0.9287` → `92.9`); never `-0.0`.
pub fn pct(x: f64) -> String {
    let s = format!("{:.1}", 100.0 * x);
    if s == "-0.0" { "0.0".into() } else { s }
}

/// A difference of fractions as signed percent (`+1.2`, `-0.4`, `0.0`).
pub fn signed_pct(x: f64) -> String {
    let s = pct(x);
    if s.starts_with('-') || s == "0.0" {
        s
    } else {
        format!("+{s}")
    }
}

/// Percent cells of a rows × columns matrix, the best shown value of each column in LaTeX bold;
/// see [`best_cells`].
pub fn percent_cells(values: &[Vec<Option<f64>>]) -> Vec<Vec<String>> {
    best_cells(values, |s| format!("\\textbf{{{s}}}"))
}

/// Percent cells of a rows × columns matrix, the best shown value of each column passed
/// through `bold` (every row that ties it: the comparison is on the printed one-decimal value,
/// as a reader sees it); `--` where a cell is empty.
pub fn best_cells(values: &[Vec<Option<f64>>], bold: impl Fn(&str) -> String) -> Vec<Vec<String>> {
    let shown: Vec<Vec<Option<String>>> = values
        .iter()
        .map(|r| r.iter().map(|v| v.map(pct)).collect())
        .collect();
    let cols = values.iter().map(Vec::len).max().unwrap_or(0);
    let best: Vec<Option<f64>> = (0..cols)
        .map(|c| {
            shown
                .iter()
                .filter_map(|r| r.get(c)?.as_ref()?.parse::<f64>().ok())
                .reduce(f64::max)
        })
        .collect();
    shown
        .into_iter()
        .map(|r| {
            r.into_iter()
                .enumerate()
                .map(|(c, s)| match s {
                    None => "--".into(),
                    Some(s) if s.parse::<f64>().ok() == best[c] => bold(&s),
                    Some(s) => s,
                })
                .collect()
        })
        .collect()
}

/// Escapes LaTeX's special characters in free text (profile names, paths).
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' => out += "\\textbackslash{}",
            '~' => out += "\\textasciitilde{}",
            '^' => out += "\\textasciicircum{}",
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                out.push('\\');
                out.push(c);
            }
            _ => out.push(c),
        }
    }
    out
}

/// "Train & Test" cells of a row.
fn path_cells(r: RowName) -> String {
    format!("\\small{{{}}} & \\small{{{}}}", r.train(), r.test())
}

/// The caption's provenance: step, split, profile, manifest hash.
fn provenance(e: &Evaluation) -> String {
    format!(
        "Step {} of {}, {} split; profile \\texttt{{{}}}, dataset manifest sha256 \\texttt{{{}}}.",
        e.step,
        e.last_step,
        e.split.name(),
        escape(&e.profile),
        &e.manifest_sha256[..e.manifest_sha256.len().min(12)]
    )
}

/// How many instances each row scored and how many AMask-Occ-IoU left out.
fn counts(e: &Evaluation) -> String {
    let per = |r: &RowResult| {
        format!(
            "{} instances, {} without occluded pixels",
            r.instances, r.occ_excluded
        )
    };
    let first = e.rows.first().map(per).unwrap_or_default();
    if e.rows.iter().all(|r| per(r) == first) {
        format!("Each row: {first} (left out of AMask-Occ-IoU).")
    } else {
        let each: Vec<String> = e
            .rows
            .iter()
            .map(|r| format!("{}: {}", r.row.name(), per(r)))
            .collect();
        format!("{} (left out of AMask-Occ-IoU).", each.join("; "))
    }
}

/// Inserts the paper's rule between the passive-test rows and the moving ones.
fn block_rule(prev: Option<&RowResult>, r: &RowResult, cols: usize) -> String {
    match prev {
        Some(p) if !p.row.moves() && r.row.moves() => format!("    \\cmidrule(r){{1-{cols}}}\n"),
        _ => String::new(),
    }
}

/// Table 1's numbers: per row, each metric × (all, easy, hard).
pub fn table1_values(e: &Evaluation) -> Vec<Vec<Option<f64>>> {
    e.rows
        .iter()
        .map(|r| {
            Metric::ALL
                .iter()
                .flat_map(|&m| Group::TABLE.map(|g| r.mean(m, g)))
                .collect()
        })
        .collect()
}

/// `table1.tex`: Table 1 in the paper's layout.
pub fn table1(e: &Evaluation) -> String {
    let cells = percent_cells(&table1_values(e));
    let mut out = String::from(
        "% Table 1, written by `evr eval` (evaluator/src/latex.rs); needs \\usepackage{booktabs}.\n\
         \\begin{table*}[!t]\n    \\centering\n    \\small\n    \\setlength{\\tabcolsep}{4pt}\n    \\begin{tabular}{c c c c c c c c c c c c c c}\n    \\toprule\n    \\multicolumn{2}{c}{Moving Path}",
    );
    for m in Metric::ALL {
        out += &format!(" & \\multicolumn{{3}}{{c}}{{{}}}", m.label());
    }
    out += " \\\\\n";
    for (a, b) in [(1, 2), (3, 5), (6, 8), (9, 11), (12, 14)] {
        out += &format!("    \\cmidrule(r){{{a}-{b}}}\n");
    }
    out += "    Train & Test";
    for _ in Metric::ALL {
        out += " & all & easy & hard";
    }
    out += " \\\\\n    \\midrule\n";
    for (i, (r, c)) in e.rows.iter().zip(&cells).enumerate() {
        out += &block_rule(i.checked_sub(1).map(|p| &e.rows[p]), r, 14);
        out += &format!("    {} & {} \\\\\n", path_cells(r.row), c.join(" & "));
    }
    out += &format!(
        "    \\bottomrule\n    \\end{{tabular}}\n    \\caption{{Quantitative comparison of visual \
         recognition using different models (percent). ``Train'' denotes the source of moving \
         path used to train the perception model; ``Test'' denotes the moving path in the \
         testing stage; the best of each column is in bold. {} {}}}\n    \
         \\label{{table:results_all}}\n\\end{{table*}}\n",
        provenance(e),
        counts(e)
    );
    out
}

/// `mean {\scriptsize[lo, hi]}` in percent.
fn interval(e: Option<&crate::bootstrap::Estimate>, signed: bool) -> String {
    let f = if signed { signed_pct } else { pct };
    match e {
        None => "--".into(),
        Some(e) => format!(
            "${}$ {{\\scriptsize$[{}, {}]$}}",
            f(e.mean),
            f(e.lo),
            f(e.hi)
        ),
    }
}

/// The cells after "Set" of one group: n, three metrics, n_occ, AMask-Occ-IoU.
fn ci_cells(
    cells: &std::collections::BTreeMap<(Metric, Group), crate::bootstrap::Estimate>,
    g: Group,
    signed: bool,
) -> String {
    let v = |m: Metric| interval(cells.get(&(m, g)), signed);
    format!(
        "{} & {} & {} & {} & {} & {}",
        group_n(cells, g),
        v(Metric::ClassAcc),
        v(Metric::BoxIou),
        v(Metric::MaskIou),
        cells.get(&(Metric::OccIou, g)).map_or(0, |e| e.n),
        v(Metric::OccIou)
    )
}

/// Instances of a group: the n of its first metric present other than AMask-Occ-IoU (the three
/// are defined for every instance).
pub fn group_n(
    cells: &std::collections::BTreeMap<(Metric, Group), crate::bootstrap::Estimate>,
    g: Group,
) -> usize {
    [Metric::ClassAcc, Metric::BoxIou, Metric::MaskIou]
        .iter()
        .find_map(|&m| cells.get(&(m, g)))
        .map_or(0, |e| e.n)
}

/// `table1_ci.tex`: every Table 1 cell with its 95 % interval, then the paired differences.
pub fn table1_ci(e: &Evaluation) -> String {
    let mut out = String::from(
        "% Table 1 with bootstrap intervals, written by `evr eval`; needs \\usepackage{booktabs}.\n\
         \\begin{table*}[!t]\n    \\centering\n    \\footnotesize\n    \\setlength{\\tabcolsep}{3pt}\n    \
         \\begin{tabular}{l l l r c c c r c}\n    \\toprule\n    Train & Test & Set & $n$",
    );
    out += " & Clss-Acc & ABox-IoU & AMask-IoU & $n_{\\mathrm{occ}}$ & AMask-Occ-IoU \\\\\n    \\midrule\n";
    for (i, r) in e.rows.iter().enumerate() {
        out += &block_rule(i.checked_sub(1).map(|p| &e.rows[p]), r, 9);
        for (j, g) in Group::TABLE.into_iter().enumerate() {
            let lead = if j == 0 {
                path_cells(r.row)
            } else {
                " & ".into()
            };
            out += &format!(
                "    {lead} & {} & {} \\\\\n",
                g.name(),
                ci_cells(&r.cells, g, false)
            );
        }
    }
    if !e.pairs.is_empty() {
        out += "    \\midrule\n    \\multicolumn{2}{l}{Paired difference} & Set & $n$ & \\multicolumn{5}{c}{} \\\\\n    \\midrule\n";
        for p in &e.pairs {
            out += &pair_lines(p);
        }
    }
    out += &format!(
        "    \\bottomrule\n    \\end{{tabular}}\n    \\caption{{Table~1 with 95\\,\\% bootstrap \
         percentile intervals over instances ({} resamples, seed {}), percent. Paired \
         differences resample the instances both rows scored. $n$: instances; \
         $n_{{\\mathrm{{occ}}}}$: those with occluded pixels. {}}}\n    \
         \\label{{table:results_ci}}\n\\end{{table*}}\n",
        e.bootstrap.resamples,
        e.bootstrap.seed,
        provenance(e)
    );
    out
}

/// `table1_controls.tex`: the within-model controls, each a paired difference with its 95 %
/// interval — the moving gain of one model at equal frame count (SP/SP − SP/PP*, AP/AP −
/// AP/PP*) and what each moving row's steps added (step T − step 0). Only these credit moving.
pub fn table1_controls(e: &Evaluation) -> String {
    let mut out = String::from(
        "% Within-model controls, written by `evr eval`; needs \\usepackage{booktabs}.\n\
         \\begin{table*}[!t]\n    \\centering\n    \\footnotesize\n    \\setlength{\\tabcolsep}{3pt}\n    \
         \\begin{tabular}{l l r c c c r c}\n    \\toprule\n    Control & Set & $n$",
    );
    out += " & Clss-Acc & ABox-IoU & AMask-IoU & $n_{\\mathrm{occ}}$ & AMask-Occ-IoU \\\\\n    \\midrule\n";
    if e.controls.is_empty() {
        out += "    \\multicolumn{8}{l}{no control: the run lacks the rows they compare} \\\\\n";
    }
    for c in &e.controls {
        let label = escape(&c.kind.label()).replace(" - ", " $-$ ");
        out += &difference_lines(&label, "", &c.cells);
    }
    out += &format!(
        "    \\bottomrule\n    \\end{{tabular}}\n    \\caption{{Within-model controls (percent): \
         paired differences over the instances both sides scored, with 95\\,\\% bootstrap \
         percentile intervals ({} resamples, seed {}). $A - B^{{*}}$: one model moving against \
         the same model on its first frame replicated as often, so only the views differ; \
         ``step $T$ $-$ step 0'': what a moving row's steps added to its own first-frame \
         prediction. {}}}\n    \\label{{table:controls}}\n\\end{{table*}}\n",
        e.bootstrap.resamples,
        e.bootstrap.seed,
        provenance(e)
    );
    out
}

/// `table1_seeds.tex`: with several training seeds, every Table 1 cell and every control as
/// the mean of the seeds' own estimates ± their standard deviation — the training noise the
/// instance intervals of `table1_ci.tex` do not contain.
pub fn table1_seeds(e: &Evaluation) -> String {
    let mut out = String::from(
        "% Seed spread of Table 1 and the controls, written by `evr eval`; needs \\usepackage{booktabs}.\n\
         \\begin{table*}[!t]\n    \\centering\n    \\scriptsize\n    \\setlength{\\tabcolsep}{2pt}\n    \\begin{tabular}{l c c c c c c c c c c c c}\n    \\toprule\n    ",
    );
    for m in Metric::ALL {
        out += &format!(" & \\multicolumn{{3}}{{c}}{{{}}}", m.label());
    }
    out += " \\\\\n    ";
    for _ in Metric::ALL {
        out += " & all & easy & hard";
    }
    out += " \\\\\n    \\midrule\n";
    let Some(sp) = &e.seeds else {
        out += "    \\multicolumn{13}{l}{one training seed: no spread to show} \\\\\n";
        return out + "    \\bottomrule\n    \\end{tabular}\n\\end{table*}\n";
    };
    let line = |c: &crate::seeds::SeedCells, signed: bool| {
        let f = if signed { signed_pct } else { pct };
        let cells: Vec<String> = Metric::ALL
            .iter()
            .flat_map(|&m| Group::TABLE.map(move |g| (m, g)))
            .map(|(m, g)| {
                let v = c.values(m, g);
                match (crate::seeds::mean(v), crate::seeds::sd(v)) {
                    (Some(m), Some(sd)) => format!("${}\\pm{}$", f(m), pct(sd)),
                    _ => "--".into(),
                }
            })
            .collect();
        let label = escape(&c.label).replace(" - ", " $-$ ");
        format!("    {label} & {} \\\\\n", cells.join(" & "))
    };
    for c in &sp.rows {
        out += &line(c, false);
    }
    if !sp.controls.is_empty() {
        out += "    \\midrule\n";
        for c in &sp.controls {
            out += &line(c, true);
        }
    }
    out += &format!(
        "    \\bottomrule\n    \\end{{tabular}}\n    \\caption{{Training-seed spread (percent): \
         each row's and each within-model control's point estimate computed for each of the {} \
         training seeds on its own, shown as their mean $\\pm$ their standard deviation. \
         Table~1 and its intervals are of the seed-averaged model. {}}}\n    \
         \\label{{table:seeds}}\n\\end{{table*}}\n",
        sp.seeds,
        provenance(e)
    );
    out
}

fn pair_lines(p: &PairResult) -> String {
    let label = format!(
        "\\multicolumn{{2}}{{l}}{{{} $-$ {}}}",
        p.a.name(),
        p.b.name()
    );
    difference_lines(&label, "\\multicolumn{2}{l}{}", &p.cells)
}

/// One line per Table 1 group of a signed difference: `first` leads the first line, `rest` the
/// others.
fn difference_lines(
    first: &str,
    rest: &str,
    cells: &std::collections::BTreeMap<(Metric, Group), crate::bootstrap::Estimate>,
) -> String {
    let mut out = String::new();
    for (j, g) in Group::TABLE.into_iter().enumerate() {
        let lead = if j == 0 { first } else { rest };
        out += &format!(
            "    {lead} & {} & {} \\\\\n",
            g.name(),
            ci_cells(cells, g, true)
        );
    }
    out
}

/// `category_table.tex`: rows × categories (and all) for each metric, as the paper's appendix
/// lays out categories; the best of each column within a metric in bold.
pub fn category_table(e: &Evaluation) -> String {
    let cols = Category::COUNT + 3;
    let groups: Vec<Group> = Group::categories().chain([Group::All]).collect();
    let mut out = format!(
        "% Per-category results, written by `evr eval`; needs \\usepackage{{booktabs}}.\n\
         \\begin{{table*}}[!ht]\n    \\small\n    \\setlength{{\\tabcolsep}}{{3pt}}\n    \\centering\n    \
         \\begin{{tabular}}{{l l {}}}\n    \\toprule\n    Train & Test & {} & all \\\\\n",
        "c ".repeat(Category::COUNT + 1).trim_end(),
        Category::ALL.map(|c| c.name()).join(" & ")
    );
    for m in Metric::ALL {
        out += &format!(
            "    \\midrule\n    \\multicolumn{{{cols}}}{{l}}{{\\textit{{{}}}}} \\\\\n",
            m.label()
        );
        let values: Vec<Vec<Option<f64>>> = e
            .rows
            .iter()
            .map(|r| groups.iter().map(|&g| r.mean(m, g)).collect())
            .collect();
        for (r, c) in e.rows.iter().zip(percent_cells(&values)) {
            out += &format!("    {} & {} \\\\\n", path_cells(r.row), c.join(" & "));
        }
    }
    out += &format!(
        "    \\bottomrule\n    \\end{{tabular}}\n    \\caption{{Results per object category \
         (percent), the best of each column per metric in bold. {} {}}}\n    \
         \\label{{table:results_category}}\n\\end{{table*}}\n",
        provenance(e),
        counts(e)
    );
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::bootstrap::{Bootstrap, Estimate};
    use crate::protocol::{ControlKind, ControlResult};
    use evr_core::profile::Split;
    use std::collections::BTreeMap;

    #[test]
    fn percent_formatting() {
        assert_eq!(pct(0.9287), "92.9");
        assert_eq!(pct(1.0), "100.0");
        assert_eq!(pct(0.0), "0.0");
        assert_eq!(pct(-0.0001), "0.0");
        assert_eq!(pct(0.00049), "0.0");
        assert_eq!(signed_pct(0.012), "+1.2");
        assert_eq!(signed_pct(-0.004), "-0.4");
        assert_eq!(signed_pct(0.0), "0.0");
    }

    #[test]
    fn best_of_each_column_is_bold_including_ties_on_the_shown_value() {
        let v = vec![
            vec![Some(0.5), Some(0.10), None],
            vec![Some(0.7), Some(0.1004), Some(0.2)],
            vec![Some(0.6), Some(0.0999), None],
        ];
        let c = percent_cells(&v);
        assert_eq!(c[0], ["50.0", "\\textbf{10.0}", "--"]);
        assert_eq!(c[1], ["\\textbf{70.0}", "\\textbf{10.0}", "\\textbf{20.0}"]);
        assert_eq!(c[2], ["60.0", "\\textbf{10.0}", "--"]);
        assert!(percent_cells(&[]).is_empty());
    }

    #[test]
    fn escapes_specials() {
        assert_eq!(escape("a_b&c%"), "a\\_b\\&c\\%");
        assert_eq!(escape("x\\y"), "x\\textbackslash{}y");
    }

    /// An evaluation with made-up numbers over every row (`missing` rows left out).
    pub(crate) fn sample(missing: &[RowName]) -> Evaluation {
        let mut rows = Vec::new();
        for (i, row) in RowName::ALL.into_iter().enumerate() {
            if missing.contains(&row) || !row.in_table1() {
                continue;
            }
            let mut cells = BTreeMap::new();
            for (j, m) in Metric::ALL.into_iter().enumerate() {
                for (k, g) in Group::every().enumerate() {
                    let mean = 0.4 + 0.05 * i as f64 + 0.01 * j as f64 + 0.003 * k as f64;
                    let e = Estimate {
                        n: 10,
                        mean,
                        lo: mean - 0.02,
                        hi: mean + 0.02,
                    };
                    cells.insert((m, g), e);
                }
            }
            rows.push(RowResult {
                row,
                predictions: format!("{}.parquet", i).into(),
                episodes: 10,
                instances: 10,
                occ_excluded: 0,
                cells,
                per_step: BTreeMap::new(),
            });
        }
        let mut pc = BTreeMap::new();
        pc.insert(
            (Metric::BoxIou, Group::All),
            Estimate {
                n: 10,
                mean: 0.012,
                lo: -0.003,
                hi: 0.02,
            },
        );
        Evaluation {
            profile: "ci_test".into(),
            split: Split::Test,
            dataset: "data/ci".into(),
            manifest_sha256: "0123456789abcdef".into(),
            step: 10,
            last_step: 10,
            bootstrap: Bootstrap::default(),
            rows,
            control_rows: Vec::new(),
            pairs: vec![PairResult {
                a: RowName::ApAp,
                b: RowName::PpPp,
                instances: 10,
                cells: pc.clone(),
            }],
            seeds: None,
            controls: vec![
                ControlResult {
                    kind: ControlKind::Moving {
                        a: RowName::SpSp,
                        b: RowName::SpPpStar,
                    },
                    instances: 10,
                    cells: pc.clone(),
                },
                ControlResult {
                    kind: ControlKind::Steps {
                        row: RowName::ApAp,
                        from: 0,
                        to: 10,
                    },
                    instances: 10,
                    cells: pc,
                },
            ],
        }
    }

    #[test]
    fn controls_table_lists_each_control_with_intervals() {
        let t = table1_controls(&sample(&[]));
        assert!(t.contains("SP/SP $-$ SP/PP*"), "{t}");
        assert!(t.contains("AP/AP: step 10 $-$ step 0"), "{t}");
        assert!(t.contains("$+1.2$ {\\scriptsize$[-0.3, +2.0]$}"), "{t}");
        assert!(t.contains("\\label{table:controls}"), "{t}");
        // No controls: a table that says so, still valid LaTeX.
        let mut e = sample(&[]);
        e.controls.clear();
        assert!(table1_controls(&e).contains("no control"), "none");
    }

    #[test]
    fn table1_layout() {
        let t = table1(&sample(&[]));
        assert!(t.contains("\\multicolumn{3}{c}{AMask-Occ-IoU}"), "{t}");
        assert!(t.contains("Train & Test & all & easy & hard & all"), "{t}");
        // AP/AP (last, highest) is bold everywhere; the rule separates the passive tests.
        let ap = t
            .lines()
            .find(|l| l.contains("{ActivePath} & \\small{ActivePath}"))
            .unwrap();
        assert_eq!(ap.matches("\\textbf").count(), 12, "{ap}");
        assert!(t.contains("\\small{Passive*} & 50.0"), "{t}");
        assert_eq!(t.matches("\\cmidrule(r){1-14}").count(), 1);
        assert!(t.contains("\\texttt{ci\\_test}") && t.contains("\\texttt{0123456789ab}"));
        // Missing rows are simply absent; with no passive row there is no block rule.
        let t = table1(&sample(&[
            RowName::PpPp,
            RowName::SpPp,
            RowName::SpPpStar,
            RowName::ApAp,
        ]));
        assert!(
            !t.contains("{Passive}") && !t.contains("\\cmidrule(r){1-14}"),
            "{t}"
        );
        assert!(
            t.lines().filter(|l| l.contains("\\textbf")).count() == 1,
            "{t}"
        );
    }

    #[test]
    fn ci_and_category_tables() {
        let e = sample(&[RowName::SpAp]);
        let t = table1_ci(&e);
        assert!(t.contains("$40.0$ {\\scriptsize$[38.0, 42.0]$}"), "{t}");
        assert!(
            t.contains("AP/AP $-$ PP/PP} & all & 10 & -- & $+1.2$ {\\scriptsize$[-0.3, +2.0]$}"),
            "{t}"
        );
        let c = category_table(&e);
        assert!(c.contains(
            "Train & Test & bed & chair & desk & dresser & fridge & sofa & table & washer & all"
        ));
        assert_eq!(c.matches("\\multicolumn{11}{l}").count(), 4);
        assert!(!c.contains("{ShortestPath} & \\small{ActivePath}"));
    }
}

#[cfg(test)]
mod pdflatex {
    use super::*;
    use std::path::PathBuf;
    use std::process::Command;

    /// `$EVR_PDFLATEX`, else `pdflatex` on PATH, else /usr/bin/pdflatex.
    fn pdflatex() -> PathBuf {
        if let Some(p) = std::env::var_os("EVR_PDFLATEX") {
            return p.into();
        }
        let on_path = std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join("pdflatex"))
                .find(|p| p.is_file())
        });
        on_path.unwrap_or_else(|| "/usr/bin/pdflatex".into())
    }

    #[test]
    fn the_three_tables_compile_with_pdflatex() {
        let exe = pdflatex();
        assert!(
            exe.is_file(),
            "pdflatex not found ({}): this test needs it to check that the tables compile; \
             install TeX Live (Debian: texlive-latex-base texlive-latex-recommended) or set \
             EVR_PDFLATEX",
            exe.display()
        );
        let dir = std::env::temp_dir().join(format!("evr-latex-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let e = super::tests::sample(&[RowName::SpAp]);
        std::fs::write(dir.join("table1.tex"), table1(&e)).unwrap();
        std::fs::write(dir.join("table1_ci.tex"), table1_ci(&e)).unwrap();
        std::fs::write(dir.join("category_table.tex"), category_table(&e)).unwrap();
        std::fs::write(
            dir.join("main.tex"),
            "\\documentclass{article}\n\\usepackage{booktabs}\n\\begin{document}\n\
             \\input{table1.tex}\n\\input{table1_ci.tex}\n\\input{category_table.tex}\n\
             \\end{document}\n",
        )
        .unwrap();
        let out = Command::new(&exe)
            .args(["-interaction=nonstopmode", "-halt-on-error", "main.tex"])
            .current_dir(&dir)
            .output()
            .unwrap_or_else(|e| panic!("running {}: {e}", exe.display()));
        let log = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "pdflatex failed:\n{log}");
        assert!(dir.join("main.pdf").is_file(), "no PDF:\n{log}");
        assert!(!log.contains("Undefined control sequence"), "{log}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
