//! `evr reproduce` on the fixture profile: every output of the pipeline appears, Table 1 has
//! seven rows of finite numbers, and a second run skips every step.
mod common;
use common::*;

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
    ];
    let line = last_json(&ok(&args));
    let results = out.join("results");
    assert_eq!(line["results"], s(&results));
    for f in [
        "table1.tex",
        "table1_ci.tex",
        "table1_controls.tex",
        "category_table.tex",
        "metrics.json",
        "metrics.csv",
        "scores.parquet",
        "report.md",
    ] {
        assert!(results.join(f).is_file(), "missing results/{f}");
    }
    for d in ["runs/pp", "runs/sp", "runs/policy", "runs/ap"] {
        assert!(out.join(d).join("report.json").is_file(), "{d} unfinished");
    }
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
    // The within-model controls: both moving gains at equal frames and the four moving rows'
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
    assert!(numbers >= 6 * 4, "only {numbers} numbers in the controls");
    assert_eq!(metrics["control_rows"][0]["name"], "AP/PP*");
    let tex = std::fs::read_to_string(results.join("table1_controls.tex")).unwrap();
    assert!(tex.contains("AP/AP $-$ AP/PP*"), "{tex}");

    // A second run finds everything done.
    let o = evr().args(args).output().unwrap();
    assert!(o.status.success());
    let log = String::from_utf8_lossy(&o.stderr);
    for (k, word) in [
        (2, "already verified"),
        (3, "kept"),
        (4, "kept"),
        (5, "kept"),
        (6, "kept"),
        (7, "kept"),
        (8, "kept"),
        (9, "0 of 8 predicted"),
    ] {
        let tag = format!("[{k}/10]");
        assert!(
            log.lines().any(|l| l.contains(&tag) && l.contains(word)),
            "step {k} not skipped:\n{log}"
        );
    }
    std::fs::remove_dir_all(&out).ok();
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
