//! End to end: `evr eval` on a synthetic fixture dataset and hand-made predictions tables (no
//! training), checking the numbers it must produce, its outputs and its one-line errors.
use evr_core::bbox::PixelBox;
use evr_core::categories::Category;
use evr_core::profile::{Profile, Split};
use evr_core::shards::manifest::sha256_file;
use evr_core::shards::synth::{synthetic_instance, write_synthetic_dataset};
use evr_core::shards::{
    EpisodeRecord, InstanceRecord, MANIFEST_FILE, Manifest, PathKind, PredictionRecord, Rle,
    RolloutInfo, ShardWriter, WriterOptions,
};
use serde_json::Value;
mod common;
use common::{run as evr, tmp};
use std::path::{Path, PathBuf};

/// Instances per split of the synthetic dataset.
const PER_SPLIT: usize = 4;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// How a hand-made prediction relates to the truth.
#[derive(Clone, Copy)]
enum Quality {
    /// The true class, box and mask.
    Perfect,
    /// Another class, an empty box and mask.
    Wrong,
}

fn prediction(
    inst: &InstanceRecord,
    frame0: &EpisodeRecord,
    kind: PathKind,
    k: u32,
    step: u32,
    replicated: bool,
    q: Quality,
) -> PredictionRecord {
    let am = &frame0.amodal_mask[0];
    let (cat, amodal_box, amodal_mask) = match q {
        Quality::Perfect => (inst.category, inst.amodal_box, am.clone()),
        Quality::Wrong => (
            Category::ALL[(inst.category.index() + 1) % Category::COUNT],
            PixelBox::EMPTY,
            Rle::empty(am.width(), am.height()),
        ),
    };
    let mut class_probs = vec![0.0; Category::COUNT];
    class_probs[cat.index()] = 1.0;
    PredictionRecord {
        instance_id: inst.instance_id.clone(),
        split: Split::Test,
        path_kind: kind,
        path_index: k,
        replicated,
        step,
        class_probs,
        amodal_box,
        amodal_mask,
    }
}

/// One hand-made predictions table: which paths, how many steps, the PP* switch.
struct Table<'a> {
    stem: &'a str,
    kind: PathKind,
    paths: &'a [u32],
    steps: u32,
    replicated: bool,
}

/// Writes `table` with `quality(instance n, path k, step)` for every test instance.
fn write_table(
    p: &Profile,
    dir: &Path,
    table: Table,
    quality: impl Fn(usize, u32, u32) -> Quality,
) -> PathBuf {
    let opts = WriterOptions {
        rows_per_group: 4096,
        max_file_bytes: 1 << 40,
    };
    let mut w =
        ShardWriter::<PredictionRecord>::with_stem(dir, Split::Test, table.stem, opts).unwrap();
    for n in 0..PER_SPLIT {
        let (inst, eps) = synthetic_instance(p, Split::Test, n).unwrap();
        for &k in table.paths {
            for t in 0..=table.steps {
                let q = quality(n, k, t);
                let r = prediction(&inst, &eps[0], table.kind, k, t, table.replicated, q);
                w.append(r).unwrap();
            }
        }
    }
    let files = w.finish().unwrap();
    dir.join(&files[0].name)
}

/// A rollout directory of `data`'s test instances as `evr rollout` lays it out: one active
/// episode each (the shortest episode's frames, every action backward, the distance constant).
fn write_rollout(p: &Profile, dir: &Path, data: &Path) {
    let opts = WriterOptions::from_config(&p.shards);
    let stem = "episodes-test-active-0000";
    let mut w = ShardWriter::<EpisodeRecord>::with_stem(dir, Split::Test, stem, opts).unwrap();
    for n in 0..PER_SPLIT {
        let (_, eps) = synthetic_instance(p, Split::Test, n).unwrap();
        let mut e = eps[0].clone();
        e.episode_id = format!("{}/active-0", e.instance_id);
        e.path_kind = PathKind::Active;
        e.actions = vec![1; e.actions.len()];
        e.distance_m = vec![4.0; e.distance_m.len()];
        w.append(e).unwrap();
    }
    let mut m = Manifest::new(p);
    m.add_files(w.finish().unwrap());
    m.rollout = Some(RolloutInfo {
        policy: "policy.pt".into(),
        policy_sha256: "0".repeat(64),
        source_manifest_sha256: sha256_file(&data.join(MANIFEST_FILE)).unwrap(),
        actions: "greedy".into(),
    });
    m.save_dir(dir).unwrap();
}

fn cell(m: &Value, row: &str, metric: &str, group: &str) -> f64 {
    let r = m["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == row)
        .unwrap_or_else(|| panic!("no row {row}"));
    r["metrics"][metric][group]["mean"]
        .as_f64()
        .unwrap_or_else(|| panic!("{row} {metric} {group}: {}", r["metrics"][metric][group]))
}

#[test]
fn eval_recomputes_table1_from_saved_predictions() {
    let p = Profile::load(&root().join("manifests/profiles/fixture.json")).unwrap();
    let t = p.nav.steps as u32;
    let base = tmp("run");
    let data = base.join("data");
    write_synthetic_dataset(&p, &data, PER_SPLIT).unwrap();
    let run = base.join("run");
    let preds = run.join("pred");
    use Quality::{Perfect, Wrong};
    // PP/PP: perfect (one frame). SP/PP*: always wrong. SP/SP: instances 0 and 1 right.
    // SP/RP: right only at the last step.
    let table = |stem, kind, paths, steps, replicated| Table {
        stem,
        kind,
        paths,
        steps,
        replicated,
    };
    let (sp, rp) = (PathKind::Shortest, PathKind::Random);
    write_table(&p, &preds, table("pp", sp, &[0], 0, false), |_, _, _| {
        Perfect
    });
    write_table(&p, &preds, table("pps", sp, &[0], t, true), |_, _, _| Wrong);
    write_table(&p, &preds, table("sp", sp, &[0], t, false), |n, _, _| {
        if n < 2 { Perfect } else { Wrong }
    });
    let k: Vec<u32> = (0..p.split(Split::Test).random_paths).collect();
    write_table(&p, &preds, table("rp", rp, &k, t, false), |_, _, s| {
        if s == t { Perfect } else { Wrong }
    });
    let rows = serde_json::json!({
        "data": "../data",
        "rows": [
            {"name": "SP/SP", "predictions": "pred/sp-00000.parquet"},
            {"name": "PP/PP", "predictions": "pred/pp-00000.parquet"},
            {"name": "SP/PP*", "predictions": "pred/pps-00000.parquet"},
            {"name": "SP/RP", "predictions": "pred/rp-00000.parquet"},
        ],
        "bootstrap": {"resamples": 200, "seed": 7},
        "rollout": "../rollout",
    });
    std::fs::write(run.join("rows.json"), rows.to_string()).unwrap();
    write_rollout(&p, &base.join("rollout"), &data);

    let o = evr(&["eval", "--run", run.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line: Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(line["step"], t);
    assert_eq!(line["split"], "test");
    assert_eq!(
        line["rows"],
        serde_json::json!(["PP/PP", "SP/PP*", "SP/RP", "SP/SP"])
    );
    let results = run.join("results");
    for f in [
        "table1.tex",
        "table1_ci.tex",
        "category_table.tex",
        "metrics.json",
        "metrics.csv",
        "scores.parquet",
        "report.md",
    ] {
        assert!(results.join(f).is_file(), "{f} missing");
        let listed = line["files"].as_array().unwrap();
        assert!(
            listed.iter().any(|x| x.as_str().unwrap().ends_with(f)),
            "{f} not listed"
        );
    }
    // The paper's figures, PNG and SVG, embedded in the report.
    let md = std::fs::read_to_string(results.join("report.md")).unwrap();
    for stem in [
        "fig_steps_hard",
        "fig_category_gain",
        "fig_actions",
        "fig_distance",
    ] {
        let pdf = std::fs::read(results.join(format!("{stem}.pdf"))).unwrap();
        assert!(pdf.starts_with(b"%PDF"), "{stem}.pdf is not a PDF");
        for ext in ["png", "svg", "pdf"] {
            let f = format!("{stem}.{ext}");
            assert!(results.join(&f).is_file(), "{f} missing: {md}");
            let listed = line["files"].as_array().unwrap();
            assert!(listed.iter().any(|x| x.as_str().unwrap().ends_with(&f)));
        }
        assert!(
            md.contains(&format!("]({stem}.png)")),
            "{stem} not embedded: {md}"
        );
    }
    // The same predictions give the same bytes, the PDFs included (cairo would stamp them with
    // the time, in seconds).
    let figures = |ext: &str| -> Vec<Vec<u8>> {
        [
            "fig_steps_hard",
            "fig_category_gain",
            "fig_actions",
            "fig_distance",
        ]
        .iter()
        .map(|stem| std::fs::read(results.join(format!("{stem}.{ext}"))).unwrap())
        .collect()
    };
    let (pdfs, svgs) = (figures("pdf"), figures("svg"));
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let again = evr(&["eval", "--run", run.to_str().unwrap()]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(figures("pdf") == pdfs, "the PDFs differ between two runs");
    assert!(figures("svg") == svgs, "the SVGs differ between two runs");
    let img = image::open(results.join("fig_actions.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(
        img.dimensions(),
        (2 * 700 + 170, 500),
        "shortest and active panels"
    );
    assert!(img.pixels().any(|p| p.0 != [255, 255, 255]));
    assert!(!md.contains("Note: rows.json names no `rollout`"), "{md}");
    let left: Vec<_> = std::fs::read_dir(&results)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");

    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("metrics.json")).unwrap())
            .unwrap();
    assert_eq!(m["profile"], "fixture");
    for metric in ["class_acc", "box_iou", "mask_iou"] {
        assert_eq!(cell(&m, "PP/PP", metric, "all"), 1.0, "{metric}");
        assert_eq!(cell(&m, "SP/PP*", metric, "all"), 0.0, "{metric}");
        assert_eq!(cell(&m, "SP/RP", metric, "all"), 1.0, "{metric}");
        assert_eq!(cell(&m, "SP/SP", metric, "all"), 0.5, "{metric}");
    }
    // The synthetic targets are all cut by a bar, so every instance has occluded pixels.
    let pp = &m["rows"][0];
    assert_eq!(
        (pp["instances"].as_u64(), pp["occ_excluded"].as_u64()),
        (Some(4), Some(0))
    );
    assert_eq!(cell(&m, "PP/PP", "occ_iou", "all"), 1.0);
    // Per-category: instance n has category n (bed, chair, desk, dresser); SP/SP gets 0 and 1.
    assert_eq!(cell(&m, "SP/SP", "class_acc", "chair"), 1.0);
    assert_eq!(cell(&m, "SP/SP", "class_acc", "desk"), 0.0);
    assert!(m["rows"][3]["metrics"]["class_acc"]["washer"].is_null());
    // Per-step curve of SP/RP: wrong until the last step.
    let curve = &m["rows"][2]["per_step"]["class_acc"]["all"];
    assert_eq!(curve[0], 0.0);
    assert_eq!(curve[t as usize], 1.0);
    // The default differences among the present rows: only SP/SP − SP/RP, paired.
    let pairs = m["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 1, "{pairs:?}");
    assert_eq!(
        (pairs[0]["a"].as_str(), pairs[0]["b"].as_str()),
        (Some("SP/SP"), Some("SP/RP"))
    );
    assert_eq!(pairs[0]["instances"], 4);
    assert_eq!(pairs[0]["difference"]["class_acc"]["all"]["mean"], -0.5);

    let tex = std::fs::read_to_string(results.join("table1.tex")).unwrap();
    assert!(
        tex.contains("\\small{Passive} & \\small{Passive} & \\textbf{100.0}"),
        "{tex}"
    );
    assert!(tex.contains("\\small{Passive*} & 0.0 & "), "{tex}");
    assert!(tex.contains("\\texttt{fixture}"), "{tex}");
    assert!(!tex.contains("ActivePath"), "absent rows are left out");
    let md = std::fs::read_to_string(results.join("report.md")).unwrap();
    assert!(
        md.contains("| ShortestPath | RandomPath | **100.0** |"),
        "{md}"
    );

    // Every scored prediction is in scores.parquet, readable by pyarrow.
    let rows_expected = PER_SPLIT * (1 + 2 * (t as usize + 1) + k.len() * (t as usize + 1));
    let o = common::python()
        .args([
            "-c",
            "import sys, pyarrow.parquet as pq; t = pq.read_table(sys.argv[1]); \
             print(t.num_rows, ','.join(t.schema.names), t.column('occ_iou').null_count)",
        ])
        .arg(results.join("scores.parquet"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        format!(
            "{rows_expected} row,instance_id,category,difficulty,path_kind,path_index,step,\
             class_hit,box_iou,mask_iou,occ_iou,occ_coverage 0"
        )
    );

    // --step 0: SP/RP is wrong there; the single-frame PP/PP row is the same at every step.
    let o = evr(&["eval", "--run", run.to_str().unwrap(), "--step", "0"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("metrics.json")).unwrap())
            .unwrap();
    assert_eq!(m["step"], 0);
    assert_eq!(cell(&m, "SP/RP", "class_acc", "all"), 0.0);
    assert_eq!(cell(&m, "PP/PP", "class_acc", "all"), 1.0);

    // Errors: one line naming the cause, non-zero exit.
    let one_line_error = |args: &[&str], want: &str| {
        let o = evr(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        let last = err.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("error: ") && last.contains(want),
            "{args:?}: {err}"
        );
    };
    let r = run.to_str().unwrap();
    one_line_error(&["eval", "--run", r, "--step", "11"], "--step 11");
    // A rollout that is not one fails before scoring; without a rollout the path figures
    // still show the dataset's paths, and the report says what is missing.
    let mut not_rollout = rows.clone();
    not_rollout["rollout"] = "../data".into();
    std::fs::write(run.join("rows.json"), not_rollout.to_string()).unwrap();
    one_line_error(&["eval", "--run", r], "rows.json: field `rollout`: ");
    let mut no_rollout = rows.clone();
    no_rollout.as_object_mut().unwrap().remove("rollout");
    std::fs::write(run.join("rows.json"), no_rollout.to_string()).unwrap();
    let o = evr(&["eval", "--run", r]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(results.join("report.md")).unwrap();
    assert!(md.contains("Note: rows.json names no `rollout`"), "{md}");
    assert!(results.join("fig_distance.png").is_file());
    let img = image::open(results.join("fig_actions.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(
        img.dimensions(),
        (700 + 170, 500),
        "the shortest panel alone"
    );
    let bad = base.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    one_line_error(
        &["eval", "--run", bad.to_str().unwrap()],
        "rows.json: cannot read",
    );
    let swapped = serde_json::json!({
        "data": data,
        "rows": [{"name": "SP/RP", "predictions": preds.join("sp-00000.parquet")}],
    });
    std::fs::write(bad.join("rows.json"), swapped.to_string()).unwrap();
    one_line_error(
        &["eval", "--run", bad.to_str().unwrap()],
        "sp-00000.parquet row 0: shortest path, but row SP/RP tests on random paths",
    );
    std::fs::write(
        bad.join("rows.json"),
        r#"{"data": "x", "rows": [{"name": "SP/XP", "predictions": "p"}]}"#,
    )
    .unwrap();
    one_line_error(
        &["eval", "--run", bad.to_str().unwrap()],
        "rows.json: field `rows[0].name`: unknown row \"SP/XP\"",
    );
    let _ = std::fs::remove_dir_all(&base);
}
