//! `evr reproduce` on the fixture profile with two training seeds: every output of the pipeline
//! appears, SP starts from PP (the config's warm start), Table 1 has seven rows of finite
//! numbers with the seed spread beside it, and a second run skips every step.
mod common;
use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[test]
fn reproduce_makes_every_output_and_a_second_run_skips_every_step() {
    let out = tmp("reproduce");
    let args = [
        "reproduce",
        "--profile",
        "fixture",
        "--out",
        s(&out),
        "--workers",
        "2",
        "--seeds",
        "2",
    ];
    let line = last_json(&ok(&args));
    let results = out.join("results");
    assert_eq!(line["results"], s(&results));
    for f in [
        "table1.tex",
        "table1_ci.tex",
        "table1_controls.tex",
        "table1_seeds.tex",
        "category_table.tex",
        "metrics.json",
        "metrics.csv",
        "scores.parquet",
        "report.md",
    ] {
        assert!(results.join(f).is_file(), "missing results/{f}");
    }
    // The manifest's seed (2019) keeps the plain names; the second seed has its own runs and
    // predictions, the policy is trained once.
    for d in [
        "runs/pp",
        "runs/sp",
        "runs/policy",
        "runs/ap",
        "runs/pp-seed2020",
        "runs/sp-seed2020",
        "runs/ap-seed2020",
    ] {
        assert!(out.join(d).join("report.json").is_file(), "{d} unfinished");
    }
    assert!(!out.join("runs/policy-seed2020").exists());
    for (run, from) in [("sp", "runs/pp"), ("sp-seed2020", "runs/pp-seed2020")] {
        let opts: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("runs").join(run).join("run.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(opts["from"], s(&out.join(from)), "{run} warm start");
    }
    let rows_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("rows.json")).unwrap()).unwrap();
    let tables = rows_json["rows"][0]["predictions"].as_array().unwrap();
    assert_eq!(tables.len(), 2, "{rows_json}");
    assert!(
        tables[1]
            .as_str()
            .unwrap()
            .starts_with("predictions-seed2020/")
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("metrics.json")).unwrap())
            .unwrap();
    let rows = metrics["rows"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "PP/PP", "SP/PP", "SP/PP*", "SP/RP", "SP/SP", "SP/AP", "AP/AP"
        ]
    );
    let mut numbers = 0;
    for r in rows {
        collect_finite(&r["metrics"], &mut numbers);
    }
    assert!(numbers >= 7 * 9, "only {numbers} numbers in the rows");
    let table = std::fs::read_to_string(results.join("table1.tex")).unwrap();
    assert!(table.contains("ActivePath") && table.contains("\\toprule"));
    assert!(
        !table.contains("AP/PP*"),
        "the control row stays out of Table 1"
    );
    // The within-model controls: the three moving gains at equal frames and the four moving rows'
    // step T − step 0, each with finite numbers.
    let controls = metrics["controls"].as_array().unwrap();
    let labels: Vec<&str> = controls
        .iter()
        .map(|c| c["control"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        [
            "SP/SP - SP/PP*",
            "SP/RP - SP/PP*",
            "AP/AP - AP/PP*",
            "SP/RP: step 10 - step 0",
            "SP/SP: step 10 - step 0",
            "SP/AP: step 10 - step 0",
            "AP/AP: step 10 - step 0"
        ]
    );
    let mut numbers = 0;
    for c in controls {
        collect_finite(&c["difference"], &mut numbers);
    }
    assert!(numbers >= 7 * 4, "only {numbers} numbers in the controls");
    assert_eq!(metrics["control_rows"][0]["name"], "AP/PP*");
    let tex = std::fs::read_to_string(results.join("table1_controls.tex")).unwrap();
    assert!(tex.contains("AP/AP $-$ AP/PP*"), "{tex}");
    // The seed spread: each seed's own estimate of every row and control, and their sd.
    let seeds = &metrics["seeds"];
    assert_eq!(seeds["seeds"], 2, "{seeds}");
    assert_eq!(
        seeds["rows"].as_array().unwrap().len(),
        8,
        "seven rows and AP/PP*"
    );
    assert_eq!(seeds["controls"].as_array().unwrap().len(), labels.len());
    let cell = &seeds["controls"][0]["metrics"]["mask_iou"]["hard"];
    assert_eq!(cell["per_seed"].as_array().unwrap().len(), 2, "{cell}");
    assert!(cell["sd"].as_f64().unwrap().is_finite(), "{cell}");
    let tex = std::fs::read_to_string(results.join("table1_seeds.tex")).unwrap();
    assert!(
        tex.contains("\\pm") && tex.contains("SP/SP $-$ SP/PP*"),
        "{tex}"
    );

    // Stage 0 ran once: its views and trunk, where every seed's PP started.
    assert!(out.join("views/dataset.json").is_file());
    let backbone = out.join("runs/stage0/backbone.safetensors");
    assert!(backbone.is_file());
    for pp in ["runs/pp/run.json", "runs/pp-seed2020/run.json"] {
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(pp)).unwrap()).unwrap();
        assert_eq!(run["weights"].as_str(), backbone.to_str(), "{pp}: {run}");
    }

    // A second run finds everything done.
    let o = evr().args(args).output().unwrap();
    assert!(o.status.success());
    let log = String::from_utf8_lossy(&o.stderr);
    for (k, word) in [
        (2, "already verified"),
        (3, "kept"),
        (4, "views kept, the backbone kept"),
        (5, "0 of 12 jobs ran; 0 predictions tables made"),
    ] {
        let tag = format!("[{k}/6]");
        assert!(
            log.lines().any(|l| l.contains(&tag) && l.contains(word)),
            "step {k} not skipped:\n{log}"
        );
    }
    // Step 5's jobs: two seeds' PP, SP and AP, the policy and three rollouts, the untrained
    // policy and its test rollout, each kept.
    let jobs: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("[5/6] ") && l.contains(": kept in "))
        .collect();
    assert_eq!(jobs.len(), 12, "{log}");
    for job in [
        "stage 1, PP seed 2019",
        "stage 1, SP seed 2020",
        "stage 3, AP seed 2020",
        "stage 2, the policy",
        "rollouts of the policy (train)",
        "stage 2, the untrained policy (update 0)",
        "rollouts of the untrained policy (test)",
    ] {
        assert!(
            jobs.iter().any(|l| l.contains(job)),
            "{job} not kept:\n{log}"
        );
    }

    // `evr browse` of this run's dataset and predictions, looked at in headless Chromium.
    check_browse(&out, names.len());
    std::fs::remove_dir_all(&out).ok();
}

/// `evr browse OUT --run OUT`: the summary line counts what the fixture holds, a second run
/// writes the same bytes, a selection writes only its pages, an unknown id is an error naming
/// it; then `tests/python/browse_site.py` drives the site in headless Chromium (index counts,
/// filters and the #hash, sorting, an instance page's frames, predictions and overlay toggles,
/// the run page, no console errors or failed requests) and saves two screenshots.
fn check_browse(out: &Path, table1_rows: usize) {
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    let instances: u64 = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["table"] == "instances")
        .map(|f| f["rows"].as_u64().unwrap())
        .sum();
    assert!(instances > 0);
    let site = tmp("browse-site");
    let args = ["browse", s(out), "--run", s(out), "--out", s(&site)];
    let line = last_json(&ok(&args));
    assert_eq!(line["instances"], instances, "{line}");
    assert_eq!(line["dataset_instances"], instances, "{line}");
    assert_eq!(
        line["rows"].as_array().unwrap().len(),
        table1_rows,
        "{line}"
    );
    // One page per instance, the index and the run page.
    assert_eq!(line["pages"], instances + 2, "{line}");
    assert!(line["images"].as_u64().unwrap() > instances, "{line}");
    assert!(site.join("index.html").is_file());
    // Deterministic: the same inputs give the same files, byte for byte.
    let again = tmp("browse-again");
    let args2 = ["browse", s(out), "--run", s(out), "--out", s(&again)];
    let line2 = last_json(&ok(&args2));
    assert_eq!(line2["bytes"], line["bytes"]);
    let (a, b) = (tree(&site), tree(&again));
    assert_eq!(a.len() as u64, line["files"].as_u64().unwrap());
    assert!(a == b, "a second `evr browse` wrote other files or bytes");
    std::fs::remove_dir_all(&again).ok();
    // Only what is asked: the first instance of the test split.
    let part = tmp("browse-part");
    let args3 = [
        "browse",
        s(out),
        "--out",
        s(&part),
        "--split",
        "test",
        "--instances",
        "1",
    ];
    let line3 = last_json(&ok(&args3));
    assert_eq!(
        (line3["instances"].as_u64(), line3["pages"].as_u64()),
        (Some(1), Some(2))
    );
    assert_eq!(std::fs::read_dir(part.join("inst")).unwrap().count(), 1);
    std::fs::remove_dir_all(&part).ok();
    let o = evr()
        .args([
            "browse",
            s(out),
            "--out",
            s(&part),
            "--ids",
            "test/house-9999/bed/00",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--ids: test/house-9999/bed/00 not in"),
        "{err}"
    );
    assert!(!part.join("index.html").exists());

    let shots = tmp("browse-shots");
    let o = python()
        .arg("tests/python/browse_site.py")
        .args([s(&site), s(out), s(&shots)])
        .args([
            "--instances",
            &instances.to_string(),
            "--rows",
            &table1_rows.to_string(),
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "browse_site.py:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    for f in ["browse-index.png", "browse-instance.png"] {
        assert!(shots.join(f).is_file(), "no screenshot {f}");
    }
    std::fs::remove_dir_all(&site).ok();
    std::fs::remove_dir_all(&shots).ok();
}

/// Every file under `root` with its bytes, by path relative to `root`.
fn tree(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![root.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Counts the numbers under `v`, asserting each is finite.
fn collect_finite(v: &serde_json::Value, n: &mut usize) {
    match v {
        serde_json::Value::Number(x) => {
            let f = x.as_f64().unwrap();
            assert!(f.is_finite(), "{f}");
            *n += 1;
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| collect_finite(x, n)),
        serde_json::Value::Object(o) => o.values().for_each(|x| collect_finite(x, n)),
        _ => {}
    }
}

/// `evr reproduce --model fixture-aligned`: the aligned fusion through every stage (the
/// policy's environment and the rollouts feed it the agent's motion), its oracle bound predicted
/// for the moving rows only and evaluated apart, and the policy's return on test reported.
#[test]
fn reproduce_with_the_aligned_fusion_evaluates_its_oracle_bound_apart() {
    let out = tmp("reproduce-aligned");
    let args = [
        "reproduce",
        "--profile",
        "fixture",
        "--model",
        "fixture-aligned",
        "--out",
        s(&out),
        "--workers",
        "2",
        "--seeds",
        "1",
    ];
    ok(&args);
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs/sp/config.json")).unwrap())
            .unwrap();
    assert_eq!(config["fusion"]["kind"], "aligned", "{config}");
    let oracle = out.join("oracle");
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(oracle.join("rows.json")).unwrap()).unwrap();
    for r in rows["rows"].as_array().unwrap() {
        let (name, table) = (
            r["name"].as_str().unwrap(),
            r["predictions"].as_str().unwrap(),
        );
        let moves = ["SP/RP", "SP/SP", "SP/AP", "AP/AP"].contains(&name);
        // The moving rows' tables are the oracle's own; the others are shared.
        assert_eq!(!table.starts_with(".."), moves, "{name}: {table}");
        assert!(oracle.join(table).is_file(), "{name}: {table}");
    }
    assert!(oracle.join("results/table1.tex").is_file());
    let report = std::fs::read_to_string(out.join("results/report.md")).unwrap();
    assert!(report.contains("The policy's reward on test"), "{report}");
    assert!(report.contains("Controls by path type"), "{report}");
    let reward: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("results/policy_reward.json")).unwrap(),
    )
    .unwrap();
    assert!(
        reward["learned_minus"]["shortest"]["mean"]
            .as_f64()
            .is_some()
            && reward["learned_minus"]["untrained"]["mean"]
                .as_f64()
                .is_some(),
        "{reward}"
    );
    std::fs::remove_dir_all(&out).ok();
}
