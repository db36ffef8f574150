//! `evr browse`: a static site for looking at a dataset and, optionally, a reproduce run —
//! plain HTML, CSS and JavaScript that opens from `file://` (no server, no network, no
//! libraries). See `docs/browse.md`.
//!
//! ```text
//! SITE/index.html          sortable, filterable table of the instances (filters in the #hash)
//! SITE/data/index.js       its rows (a script, not JSON: fetch() of local files is blocked)
//! SITE/inst/<id>.html      one page per instance: facts, top-down map, every path's frames with
//!                          mask and box overlays and actions; with a run, each Table 1 row's
//!                          prediction after every step drawn on frame 0, with its scores
//! SITE/img/<id>/…          frames (the shards' bytes as they are), mask overlays, the map
//! SITE/run.html, run/…     with a run: its rows, tables, report and figures
//! SITE/app.js, style.css
//! ```
//!
//! Only the selected instances (`--split`, `--instances`, `--ids`) get pages and images; the
//! episodes are decoded one row group at a time and only for their rows, in parallel. The same
//! inputs give the same bytes; the index is written last, so a site with an index is complete.
mod episodes;
mod images;
mod pages;
mod preds;
mod site;

use crate::error::{Error, Result};
use crate::predictions::InstanceTruth;
use crate::run::{RESULTS_DIR, RUN_FILE, RunSpec, check_rollout, load_run};
use episodes::EpisodeView;
use evr_core::canvas::Canvas;
use evr_core::categories::Category;
use evr_core::profile::Split;
use evr_core::progress::Progress;
use evr_core::shards::manifest::sha256_file;
use evr_core::shards::{Difficulty, InstanceRecord, MANIFEST_FILE, Manifest};
use evr_generator::world::World;
use preds::RowPreds;
use rayon::prelude::*;
use serde::Serialize;
use site::{Kind, Site};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The stylesheet every page links.
const STYLE: &str = include_str!("assets/style.css");
/// The one script: the index table, the overlay toggles.
const APP: &str = include_str!("assets/app.js");

/// What `evr browse` asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BrowseOptions {
    /// The dataset folder (holding `dataset.json`).
    pub data: PathBuf,
    /// A run folder (holding `rows.json`, e.g. `evr reproduce --out`): predictions and results.
    pub run: Option<PathBuf>,
    /// Where the site goes.
    pub out: PathBuf,
    /// Only these splits (None: every split).
    pub splits: Option<Vec<Split>>,
    /// Only the first N instances of each split, in instance-table order.
    pub instances: Option<usize>,
    /// Only these instance ids.
    pub ids: Option<Vec<String>>,
}

/// What was written: the JSON line of `evr browse`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SiteReport {
    /// The site folder.
    pub out: PathBuf,
    /// Its entry page.
    pub index: PathBuf,
    /// Instances with pages.
    pub instances: usize,
    /// Instances in the dataset.
    pub dataset_instances: usize,
    /// Episodes shown.
    pub episodes: usize,
    /// The run's rows shown (Table 1 order).
    pub rows: Vec<String>,
    /// HTML pages written.
    pub pages: u64,
    /// Images written (frames, overlays, maps, figures).
    pub images: u64,
    /// Every file written.
    pub files: u64,
    /// Their bytes.
    pub bytes: u64,
}

/// A run opened for the site: its rows and, if it names one, its rollout's manifest.
struct Run {
    dir: PathBuf,
    spec: RunSpec,
    rollout: Option<Manifest>,
}

/// The file that marks a folder as `evr browse`'s site.
pub const SITE_MARKER: &str = ".evr-browse";

/// Writes the site of `o.data` (and `o.run`) into `o.out`; `progress` sees each phase.
pub fn write_site(o: &BrowseOptions, progress: &dyn Progress) -> Result<SiteReport> {
    let manifest = Manifest::load_dir(&o.data)?;
    let canvas = Canvas::of(&manifest.profile.camera);
    let steps = manifest.profile.nav.steps;
    let all = manifest.read_all_instances(&o.data)?;
    let total = all.len();
    let selected = select(all, o)?;
    let slugs = page_names(&selected)?;
    let slug_of: BTreeMap<&str, &str> = selected
        .iter()
        .zip(&slugs)
        .map(|(r, s)| (r.instance_id.as_str(), s.as_str()))
        .collect();
    let find_slug = |id: &str| slug_of.get(id).map(|s| s.to_string());
    let splits: Vec<Split> = Split::ALL
        .into_iter()
        .filter(|s| selected.iter().any(|r| r.split == *s))
        .collect();
    let run = o.run.as_deref().map(|d| open_run(d, &o.data)).transpose()?;
    // The folder is the browser's alone: new, empty, marked, or an earlier site.
    evr_core::out_dir::check(&o.out, SITE_MARKER, "browse", |d| {
        d.join("index.html").is_file() && d.join("inst").is_dir()
    })?;
    let site = Site::new(&o.out);
    site.write(SITE_MARKER, b"written by evr browse\n", site::Kind::Other)?;

    // Frames and masks of every path of the selected instances.
    let mut sources = vec![(o.data.clone(), &manifest)];
    if let Some(Run {
        spec,
        rollout: Some(m),
        ..
    }) = &run
        && let Some(dir) = &spec.rollout
    {
        sources.push((dir.clone(), m));
    }
    let plan = episodes::plan(&sources, &splits, &|id| slug_of.contains_key(id))?;
    progress.start("episodes", plan.jobs.len() as u64);
    let parts = plan
        .jobs
        .par_iter()
        .map(|j| {
            let r = plan.run(j, &site, &find_slug);
            progress.inc(1);
            r
        })
        .collect::<Result<Vec<_>>>()?;
    progress.finish();
    let eps = episodes::collect(parts);
    let no_episodes: &[EpisodeView] = &[];
    let episodes_of = |id: &str| eps.get(id).map_or(no_episodes, |e| &e.episodes[..]);

    // One top-down map per instance, the house generated once for its instances.
    let mut by_house: BTreeMap<&str, Vec<(&InstanceRecord, &str)>> = BTreeMap::new();
    for (r, s) in selected.iter().zip(&slugs) {
        by_house.entry(&r.house_id).or_default().push((r, s));
    }
    progress.start("maps", by_house.len() as u64);
    let maps: BTreeMap<String, String> = by_house
        .par_iter()
        .map(|(house, recs)| {
            let world = World::generate(&manifest.profile, house)?;
            let mut out = Vec::new();
            for (r, slug) in recs {
                let paths: Vec<_> = episodes_of(&r.instance_id)
                    .iter()
                    .map(|e| (e.kind, e.index, &e.poses[..]))
                    .collect();
                // `object_id` is the render instance id; framed only when it is the target.
                let target = world
                    .object(r.object_id)
                    .ok()
                    .filter(|o| o.kind == evr_core::categories::Kind::Target(r.category));
                let name = format!("img/{slug}/map.png");
                let png =
                    images::map_png(&world, target, &paths).map_err(|message| Error::Output {
                        path: o.out.join(&name),
                        message,
                    })?;
                site.write(&name, &png, Kind::Image)?;
                out.push((r.instance_id.clone(), name));
            }
            progress.inc(1);
            Ok(out)
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    progress.finish();

    // The run's predictions, scored against frame 0 of each instance's shortest path 0.
    let mut row_preds: Vec<BTreeMap<String, RowPreds>> = Vec::new();
    if let Some(run) = &run {
        let truth: BTreeMap<String, InstanceTruth> = selected
            .iter()
            .filter_map(|r| {
                let (visible, amodal) = eps.get(&r.instance_id)?.frame0.clone()?;
                Some((
                    r.instance_id.clone(),
                    InstanceTruth {
                        category: r.category,
                        difficulty: r.difficulty,
                        random_paths: r.random_paths,
                        amodal_box: r.amodal_box,
                        amodal_mask: amodal,
                        visible_mask: visible,
                    },
                ))
            })
            .collect();
        let rows: Vec<_> = run.spec.rows.iter().filter(|r| r.row.in_table1()).collect();
        progress.start("predictions", rows.len() as u64);
        for r in rows {
            row_preds.push(preds::load_row(r, &site, &canvas, &find_slug, &truth)?);
            progress.inc(1);
        }
        progress.finish();
    }

    // The instance pages.
    progress.start("pages", selected.len() as u64);
    let files: Vec<String> = slugs.iter().map(|s| format!("{s}.html")).collect();
    (0..selected.len())
        .into_par_iter()
        .map(|i| {
            let r = &selected[i];
            let rows: Vec<&RowPreds> = row_preds
                .iter()
                .filter_map(|m| m.get(&r.instance_id))
                .collect();
            let near = |j: usize| Some((files[j].as_str(), selected[j].instance_id.as_str()));
            let page = pages::InstancePage {
                rec: r,
                episodes: episodes_of(&r.instance_id),
                map: maps.get(&r.instance_id).map(String::as_str),
                preds: run.as_ref().map(|_| &rows[..]),
                prev: i.checked_sub(1).and_then(near),
                next: (i + 1 < selected.len()).then(|| near(i + 1)).flatten(),
                run_page: run.is_some(),
            };
            let html = pages::instance_page(&page, &canvas, steps);
            site.write(&format!("inst/{}", files[i]), html.as_bytes(), Kind::Page)?;
            progress.inc(1);
            Ok(())
        })
        .collect::<Result<Vec<()>>>()?;
    progress.finish();

    if let Some(run) = &run {
        write_run_page(&site, run)?;
    }
    site.write("style.css", STYLE.as_bytes(), Kind::Other)?;
    site.write("app.js", APP.as_bytes(), Kind::Other)?;
    let data = index_data(&manifest, &selected, &slugs, total, |id| episodes_of(id));
    site.write("data/index.js", data.as_bytes(), Kind::Other)?;
    let data_name = o.data.display().to_string();
    let run_name = o.run.as_ref().map(|d| d.display().to_string());
    let index = pages::index_page(&pages::IndexPage {
        profile: &manifest.profile.name,
        data: &data_name,
        run: run_name.as_deref(),
        listed: selected.len(),
        total,
        canvas,
        steps,
    });
    // Last: a site with an index.html is a finished one.
    site.write("index.html", index.as_bytes(), Kind::Page)?;
    let (pages, images, files, bytes) = site.totals();
    Ok(SiteReport {
        out: site.root().to_path_buf(),
        index: site.root().join("index.html"),
        instances: selected.len(),
        dataset_instances: total,
        episodes: eps.values().map(|e| e.episodes.len()).sum(),
        rows: run
            .as_ref()
            .map(|r| {
                r.spec
                    .rows
                    .iter()
                    .filter(|x| x.row.in_table1())
                    .map(|x| x.row.name().to_string())
                    .collect()
            })
            .unwrap_or_default(),
        pages,
        images,
        files,
        bytes,
    })
}

/// The instances `o` asks for, in split and then instance-table order.
fn select(all: Vec<InstanceRecord>, o: &BrowseOptions) -> Result<Vec<InstanceRecord>> {
    if let Some(ids) = &o.ids {
        let known: BTreeSet<&str> = all.iter().map(|r| r.instance_id.as_str()).collect();
        let missing: Vec<&str> = ids
            .iter()
            .map(String::as_str)
            .filter(|id| !known.contains(id))
            .collect();
        if !missing.is_empty() {
            return Err(Error::Selection {
                option: "--ids".into(),
                message: format!(
                    "{} not in {}",
                    missing.join(", "),
                    o.data.join(MANIFEST_FILE).display()
                ),
            });
        }
    }
    let ids: Option<BTreeSet<&str>> = o
        .ids
        .as_ref()
        .map(|v| v.iter().map(String::as_str).collect());
    let mut per_split: BTreeMap<Split, usize> = BTreeMap::new();
    let mut out = Vec::new();
    for r in all {
        let wanted = o.splits.as_ref().is_none_or(|s| s.contains(&r.split))
            && ids
                .as_ref()
                .is_none_or(|s| s.contains(r.instance_id.as_str()));
        let n = per_split.entry(r.split).or_default();
        if wanted && o.instances.is_none_or(|max| *n < max) {
            *n += 1;
            out.push(r);
        }
    }
    if out.is_empty() {
        return Err(Error::Selection {
            option: "--split/--instances/--ids".into(),
            message: format!("no instance of {} selected", o.data.display()),
        });
    }
    Ok(out)
}

/// A file name for each instance's page and image folder: the id with `/` as `.` and anything
/// but letters, digits, `-` and `_` as `_` (ids come from files; they must not make paths).
fn page_names(selected: &[InstanceRecord]) -> Result<Vec<String>> {
    let names: Vec<String> = selected
        .iter()
        .map(|r| {
            r.instance_id
                .chars()
                .map(|c| match c {
                    '/' => '.',
                    c if c.is_ascii_alphanumeric() || c == '-' || c == '_' => c,
                    _ => '_',
                })
                .collect()
        })
        .collect();
    let mut seen: BTreeMap<&str, &str> = BTreeMap::new();
    for (n, r) in names.iter().zip(selected) {
        if let Some(other) = seen.insert(n, &r.instance_id) {
            return Err(Error::Selection {
                option: "instance ids".into(),
                message: format!("{other} and {} give the same page name {n}", r.instance_id),
            });
        }
    }
    Ok(names)
}

/// Opens `dir/rows.json`, checks that its dataset is the one browsed (the predictions are
/// scored against the browsed truth) and its rollout, if any, is of that dataset.
fn open_run(dir: &Path, data: &Path) -> Result<Run> {
    let spec = load_run(dir, None)?;
    let origin = dir.join(RUN_FILE);
    let ours = sha256_file(&data.join(MANIFEST_FILE))?;
    let theirs = sha256_file(&spec.data.join(MANIFEST_FILE))?;
    if ours != theirs {
        return Err(Error::RunField {
            path: origin,
            field: "data".into(),
            message: format!(
                "{} is another dataset than {} (dataset.json sha256 {theirs} vs {ours})",
                spec.data.display(),
                data.display()
            ),
        });
    }
    let rollout = check_rollout(&spec, &origin)?;
    Ok(Run {
        dir: dir.to_path_buf(),
        spec,
        rollout,
    })
}

/// `run.html`: the rows, `results/`'s LaTeX tables and report as text, its PNG figures (copied).
fn write_run_page(site: &Site, run: &Run) -> Result<()> {
    let results = run.dir.join(RESULTS_DIR);
    let mut names: Vec<String> = match std::fs::read_dir(&results) {
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter_map(|e| e.file_name().into_string().ok())
            .collect(),
        // A run not evaluated yet: the page says so.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => {
            return Err(Error::RunFile {
                path: results,
                message: e.to_string(),
            });
        }
    };
    names.sort();
    let read = |name: &str| -> Result<Vec<u8>> {
        let p = results.join(name);
        std::fs::read(&p).map_err(|e| Error::RunFile {
            path: p,
            message: e.to_string(),
        })
    };
    let text = |name: &str| -> Result<pages::Shown> {
        Ok(pages::Shown {
            name: name.to_string(),
            text: String::from_utf8_lossy(&read(name)?).into_owned(),
        })
    };
    let mut tables = Vec::new();
    // Table 1 first, the others by name.
    names.sort_by_key(|n| n != "table1.tex");
    let mut figures = Vec::new();
    let mut report = None;
    for n in &names {
        if n.ends_with(".tex") {
            tables.push(text(n)?);
        } else if n == "report.md" {
            report = Some(text(n)?);
        } else if n.ends_with(".png") {
            site.write(&format!("run/{n}"), &read(n)?, Kind::Image)?;
            figures.push(n.clone());
        }
    }
    figures.sort();
    let shown = |p: &Path| p.strip_prefix(&run.dir).unwrap_or(p).display().to_string();
    let rows = run
        .spec
        .rows
        .iter()
        .map(|r| {
            (
                r.row.name().to_string(),
                r.row.train().to_string(),
                r.row.test().to_string(),
                shown(&r.predictions),
            )
        })
        .collect();
    let run_name = run.dir.display().to_string();
    let html = pages::run_page(&pages::RunPage {
        run: &run_name,
        rows,
        report,
        tables,
        figures,
    });
    site.write("run.html", html.as_bytes(), Kind::Page)
}

/// One row of the index table.
#[derive(Serialize)]
struct IndexRow<'a> {
    id: &'a str,
    split: &'static str,
    house: &'a str,
    category: &'static str,
    difficulty: &'static str,
    visibility: f64,
    distance: f64,
    shortest: u32,
    paths: usize,
    page: String,
    thumb: Option<&'a str>,
}

/// The index's data.
#[derive(Serialize)]
struct IndexData<'a> {
    profile: &'a str,
    total: usize,
    splits: Vec<&'static str>,
    categories: Vec<&'static str>,
    difficulties: Vec<&'static str>,
    instances: Vec<IndexRow<'a>>,
}

/// `data/index.js`: `window.EVR_INDEX = {…};` (rounded numbers keep it small).
fn index_data<'a>(
    m: &'a Manifest,
    selected: &'a [InstanceRecord],
    slugs: &[String],
    total: usize,
    episodes_of: impl Fn(&str) -> &'a [EpisodeView],
) -> String {
    let round = |v: f32, k: f64| {
        let v = f64::from(v);
        if v.is_finite() {
            (v * k).round() / k
        } else {
            0.0
        }
    };
    let instances = selected
        .iter()
        .zip(slugs)
        .map(|(r, s)| {
            let eps = episodes_of(&r.instance_id);
            IndexRow {
                id: &r.instance_id,
                split: r.split.name(),
                house: &r.house_id,
                category: r.category.name(),
                difficulty: r.difficulty.name(),
                visibility: round(r.visibility, 1e4),
                distance: round(r.distance_m, 1e3),
                shortest: r.shortest_len,
                paths: eps.len(),
                page: format!("inst/{s}.html"),
                thumb: eps
                    .first()
                    .and_then(|e| e.frames.first())
                    .map(|f| f.image.as_str()),
            }
        })
        .collect();
    let data = IndexData {
        profile: &m.profile.name,
        total,
        splits: Split::ALL
            .into_iter()
            .filter(|s| selected.iter().any(|r| r.split == *s))
            .map(Split::name)
            .collect(),
        categories: Category::ALL
            .into_iter()
            .filter(|c| selected.iter().any(|r| r.category == *c))
            .map(Category::name)
            .collect(),
        difficulties: [Difficulty::Easy, Difficulty::Hard]
            .into_iter()
            .filter(|d| selected.iter().any(|r| r.difficulty == *d))
            .map(Difficulty::name)
            .collect(),
        instances,
    };
    // serde_json cannot fail on these types; `</` is escaped so the text is safe in any script.
    let json = serde_json::to_string(&data)
        .unwrap_or_else(|_| "null".into())
        .replace("</", "<\\/");
    format!("window.EVR_INDEX = {json};\n")
}
