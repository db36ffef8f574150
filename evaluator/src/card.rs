//! The dataset card: `README.md` in a dataset directory, in the Hugging Face dataset-card form
//! (YAML front matter with `configs` and `dataset_info`, then the text), so that
//! `datasets.load_dataset(DIR, "episodes", split="test")` works and a reader learns what the
//! files are without this repository. Written from the manifest and the instance tables only,
//! so the same dataset gives the same bytes.
//!
//! It lives in the evaluator beside the dataset statistics it prints (the appendix table and
//! Figure 3); `evr generate`, `evr merge` and `evr rollout` call [`write`].
use crate::dataset_stats::{self, DatasetStats};
use crate::error::Result;
use evr_core::profile::Split;
use evr_core::shards::TableKind;
use evr_core::shards::manifest::Manifest;
use evr_core::shards::schema::columns::{episode_columns, instance_columns};
use evr_core::shards::schema::{EpisodeRecord, InstanceRecord, hf_yaml_features};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

mod views;

/// File name of the card inside the dataset directory.
pub const CARD_FILE: &str = "README.md";
/// Folder (inside the dataset directory) of the statistics the card shows.
pub const STATS_DIR: &str = "stats";

/// The paper the benchmark comes from.
const CITATION: &str = "@article{yang2019embodied,
  title   = {Embodied Visual Recognition},
  author  = {Yang, Jianwei and Ren, Zhile and Xu, Mingze and Chen, Xinlei and Crandall, David
             and Parikh, Devi and Batra, Dhruv},
  journal = {arXiv preprint arXiv:1904.04404},
  year    = {2019}
}";

/// The Hugging Face split name of a split (`val` is `validation` there).
pub fn hf_split(s: Split) -> &'static str {
    match s {
        Split::Train => "train",
        Split::Val => "validation",
        Split::Test => "test",
    }
}

/// What the card says about the instances, computed once from the instance tables.
struct Facts {
    stats: DatasetStats,
    instances: u64,
    /// Instances whose frame-0 amodal mask reaches the canvas edge (so it is cut there).
    canvas_cut: u64,
    distance_m: (f32, f32),
    houses: Vec<(Split, usize, String, String)>,
}

fn facts(dir: &Path, m: &Manifest) -> Result<Facts> {
    let cam = &m.profile.camera;
    let b = cam.border as f32;
    let (w, h) = (cam.width as f32, cam.height as f32);
    let mut stats = DatasetStats::new();
    let (mut instances, mut canvas_cut) = (0, 0);
    let mut distance_m = (f32::INFINITY, f32::NEG_INFINITY);
    let mut houses = Vec::new();
    for split in Split::ALL {
        let mut ids: Vec<String> = Vec::new();
        for r in m.read_instances(dir, split)? {
            dataset_stats::add(&mut stats, &r);
            instances += 1;
            let a = r.amodal_box;
            if a.x0 <= -b || a.y0 <= -b || a.x1 >= w + b || a.y1 >= h + b {
                canvas_cut += 1;
            }
            distance_m = (
                distance_m.0.min(r.distance_m),
                distance_m.1.max(r.distance_m),
            );
            ids.push(r.house_id);
        }
        ids.sort();
        ids.dedup();
        if let (Some(first), Some(last)) = (ids.first(), ids.last()) {
            houses.push((split, ids.len(), first.clone(), last.clone()));
        }
    }
    Ok(Facts {
        stats,
        instances,
        canvas_cut,
        distance_m,
        houses,
    })
}

fn size_category(n: u64) -> &'static str {
    match n {
        0..1_000 => "n<1K",
        1_000..10_000 => "1K<n<10K",
        10_000..100_000 => "10K<n<100K",
        _ => "100K<n<1M",
    }
}

/// The splits of `table` that have files, with their row counts and Parquet bytes.
fn splits_of(m: &Manifest, table: TableKind) -> Vec<(Split, u64, u64)> {
    Split::ALL
        .into_iter()
        .filter_map(|s| {
            let files: Vec<_> = m.files_of(table, s).collect();
            (!files.is_empty()).then(|| {
                let rows = files.iter().map(|f| f.rows).sum();
                (s, rows, files.iter().map(|f| f.bytes).sum())
            })
        })
        .collect()
}

fn front_matter(m: &Manifest, f: &Facts) -> String {
    let mut y = String::from("---\n");
    let _ = writeln!(
        y,
        "pretty_name: \"EVR: Embodied Visual Recognition, regenerated (profile {})\"",
        m.profile.name
    );
    y.push_str("license:\n- mit\n- apache-2.0\n");
    y.push_str(
        "task_categories:\n- object-detection\n- image-segmentation\n- image-classification\n",
    );
    y.push_str("tags:\n- embodied-ai\n- amodal-segmentation\n- active-vision\n- synthetic\n- procedurally-generated\n");
    let _ = writeln!(y, "size_categories:\n- {}", size_category(f.instances));
    let tables = [
        (TableKind::Episodes, "episodes", true),
        (TableKind::Instances, "instances", false),
    ];
    y.push_str("configs:\n");
    for (table, name, default) in tables {
        let _ = writeln!(y, "- config_name: {name}");
        if default {
            y.push_str("  default: true\n");
        }
        y.push_str("  data_files:\n");
        for (s, _, _) in splits_of(m, table) {
            let _ = writeln!(
                y,
                "  - split: {}\n    path: {name}-{}-*.parquet",
                hf_split(s),
                s.name()
            );
        }
    }
    y.push_str("dataset_info:\n");
    for (table, name, _) in tables {
        let _ = writeln!(y, "- config_name: {name}\n  features:");
        y.push_str(&match table {
            TableKind::Episodes => hf_yaml_features::<EpisodeRecord>(2),
            _ => hf_yaml_features::<InstanceRecord>(2),
        });
        // `num_bytes` is the size of the (compressed) Parquet files, the one size we know
        // without decoding; `datasets` needs the field and checks only `num_examples`.
        y.push_str("  splits:\n");
        let splits = splits_of(m, table);
        for (s, rows, bytes) in &splits {
            let _ = writeln!(
                y,
                "  - name: {}\n    num_bytes: {bytes}\n    num_examples: {rows}",
                hf_split(*s)
            );
        }
        let total: u64 = splits.iter().map(|x| x.2).sum();
        let _ = writeln!(y, "  download_size: {total}\n  dataset_size: {total}");
    }
    y.push_str("---\n");
    y
}

fn columns_table(cols: &[(String, &str)]) -> String {
    let mut t = String::from("| column | meaning |\n|---|---|\n");
    for (n, m) in cols {
        let _ = writeln!(t, "| `{n}` | {m} |");
    }
    t
}

/// The card's text for the dataset in `dir` (from `dataset.json` and the instance tables) and
/// the statistics it shows.
fn card(dir: &Path) -> Result<(String, DatasetStats)> {
    let m = Manifest::load_dir(dir)?;
    let f = facts(dir, &m)?;
    let p = &m.profile;
    let cam = &p.camera;
    let steps = p.nav.steps;
    let mut t = front_matter(&m, &f);
    let kind = if m.rollout.is_some() {
        "the active paths of a trained policy (`evr rollout`) for"
    } else {
        "a regeneration of"
    };
    let _ = write!(
        t,
        "\n# EVR: Embodied Visual Recognition — profile `{name}`\n\n\
         This dataset is {kind} the benchmark of Yang et al., *Embodied Visual Recognition*\n\
         (arXiv:1904.04404, 2019), made from scratch by the open-source `evr` toolkit: an agent is spawned\n\
         in a procedurally generated house looking at a partly occluded target object; it may move\n\
         {steps} steps, and a model must recognise the target — its category, its **amodal** box and\n\
         mask (the whole object, occluded parts included) in the first frame — from what it saw.\n\n\
         Profile `{name}`: {desc}\n\n",
        name = p.name,
        desc = p.description,
    );
    t.push_str("## Contents\n\n| split | instances | episodes | frames |\n|---|---:|---:|---:|\n");
    let episodes = splits_of(&m, TableKind::Episodes);
    for (s, n, _) in splits_of(&m, TableKind::Instances) {
        let e = episodes.iter().find(|(x, _, _)| *x == s).map_or(0, |x| x.1);
        let _ = writeln!(
            t,
            "| {} | {n} | {e} | {} |",
            hf_split(s),
            e * (steps as u64 + 1)
        );
    }
    let _ = write!(
        t,
        "\nEach instance has one *shortest-path* episode (towards a pose that sees the target\n\
         well) and the profile's *random-path* episodes ({random}); every episode has T + 1 = {frames}\n\
         frames of {w}×{h} pixels and T = {steps} actions. Amodal masks lie on a *canvas* of\n\
         {cw}×{ch} pixels (the image plus {b} pixels on every side).\n\n\
         Instances per category and difficulty (*hard*: visibility below {hard} in frame 0):\n\n{table}\n\
         ![Instances per category, split and difficulty]({STATS_DIR}/figure3.png)\n\n",
        random = p
            .splits
            .iter()
            .map(|(s, c)| format!("{}: {}", s.name(), c.random_paths))
            .collect::<Vec<_>>()
            .join(", "),
        frames = steps + 1,
        w = cam.width,
        h = cam.height,
        cw = cam.width + 2 * cam.border,
        ch = cam.height + 2 * cam.border,
        b = cam.border,
        hard = p.spawn.hard_below,
        table = dataset_stats::markdown(&f.stats),
    );
    t.push_str("## How it was made\n\n");
    let _ = writeln!(
        t,
        "- Command: `evr generate --profile {} --out DIR` (evr generator {}, Parquet schema v{}).",
        p.name, m.generator_version, m.schema_version
    );
    if let Some(r) = &m.rollout {
        let _ = writeln!(
            t,
            "- Active paths: `evr rollout` with the policy `{}` (sha256 `{}`), actions `{}`, from the \
             dataset whose `dataset.json` has sha256 `{}`.",
            r.policy, r.policy_sha256, r.actions, r.source_manifest_sha256
        );
    }
    let _ = writeln!(t, "- Seed: {} (every random choice flows from it).", m.seed);
    for (s, n, first, last) in &f.houses {
        let _ = writeln!(
            t,
            "- {}: {n} houses, `{first}` … `{last}` (the first houses of the project's \
             `manifests/houses/{}.txt`).",
            hf_split(*s),
            s.name()
        );
    }
    let _ = writeln!(
        t,
        "- Spawns: target {:.0}–{:.0} m away (measured {:.2}–{:.2} m), visibility at least {}, at most \
         {} instances per category and house; easy and hard balanced per category.",
        p.spawn.min_dist_m,
        p.spawn.max_dist_m,
        f.distance_m.0,
        f.distance_m.1,
        p.spawn.min_visibility,
        p.spawn.max_per_category_per_house
    );
    let _ = writeln!(
        t,
        "- Frames rendered with wgpu (camera {}° horizontal field of view, {} m above the floor), \
         stored as {:?} (quality {}); masks as COCO RLE; files listed with sha256 in \
         `dataset.json` (`evr verify DIR` checks them and every row).\n",
        cam.hfov_deg, cam.height_m, p.shards.image_format, p.shards.jpeg_quality
    );
    t.push_str("## Columns\n\n### `episodes` (one row per instance × path)\n\n");
    t.push_str(&columns_table(&episode_columns()));
    t.push_str("\n### `instances` (one row per instance)\n\n");
    t.push_str(&columns_table(&instance_columns()));
    t.push_str(
        "\nBoxes are `[x0, y0, x1, y1]` in image pixels with exclusive ends. Poses are `(x, z,\n\
         yaw_deg)` in metres and degrees, y up, yaw counter-clockwise seen from above, yaw 0\n\
         facing −z.\n\n",
    );
    t.push_str(READING);
    let cut = if f.instances == 0 {
        0.0
    } else {
        100.0 * f.canvas_cut as f64 / f.instances as f64
    };
    let _ = write!(
        t,
        "## Known limits\n\n{}\n## Citation\n\n```bibtex\n{CITATION}\n```\n",
        [
            format!(
                "- The houses are procedural (furniture built from boxes and simple parts, procedural solid \
                 textures in random colours, {} target \
                 categories), not scans: appearance is far simpler than the paper's SUNCG houses, \
                 and results are not comparable in absolute terms.",
                evr_core::categories::Category::ALL.len()
            ),
            format!(
                "- Amodal masks end at the canvas border: an object reaching past it is cut there. \
                 In frame 0 that is {} of {} instances ({cut:.1} %).",
                f.canvas_cut, f.instances
            ),
            "- Difficulty is a threshold on frame-0 visibility only.".into(),
            "- JPEG bytes depend on the JPEG library the generator was built with; the masks, \
             boxes, poses and actions do not."
                .into(),
        ]
        .iter()
        .map(|l| format!("{l}\n"))
        .collect::<String>(),
    );
    Ok((t, f.stats))
}

const READING: &str = r#"## Reading it

`DIR` is this folder. With `datasets` (frames decode to PIL images):

```python
from datasets import load_dataset
test = load_dataset("DIR", "episodes", split="test")
ep = test[0]
ep["frames"][0]          # PIL image of frame 0
ep["actions"]            # T action indices
```

With pandas or DuckDB (frames stay encoded bytes):

```python
import glob, pandas as pd, duckdb
inst = pd.concat(pd.read_parquet(f) for f in sorted(glob.glob("DIR/instances-*.parquet")))
duckdb.sql("SELECT category, difficulty, count(*) FROM 'DIR/instances-*.parquet' GROUP BY ALL")
```

Masks with pycocotools (the RLE is pycocotools' own format):

```python
from pycocotools import mask as mask_util
rle = dict(ep["amodal_mask"][0]); rle["counts"] = rle["counts"].encode()
m = mask_util.decode(rle)   # canvas-sized uint8 array
```

"#;

/// Writes the card (`README.md`) and the statistics it shows (`stats/`) into `dir` (a views
/// dataset's card has no statistics: it holds no instances).
pub fn write(dir: &Path) -> Result<PathBuf> {
    let m = Manifest::load_dir(dir)?;
    if let Some(info) = &m.views {
        let path = dir.join(CARD_FILE);
        evr_core::error::write_atomic(&path, views::card(&m, info).as_bytes())?;
        return Ok(path);
    }
    let (text, stats) = card(dir)?;
    dataset_stats::write_report(&stats, &dir.join(STATS_DIR))?;
    let path = dir.join(CARD_FILE);
    evr_core::error::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_categories_follow_the_hub_bins() {
        assert_eq!(size_category(999), "n<1K");
        assert_eq!(size_category(8_940 + 1_113 + 2_170), "10K<n<100K");
    }
}
