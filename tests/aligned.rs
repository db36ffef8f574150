//! End-to-end tests of the aligned fusion (issue 37) on the fixture dataset: a stage-1 run
//! with `fixture-aligned.json` trains its depth head (the metrics log its loss) from the
//! stored poses, `evr predict` reports the depth estimate's error and predicts the oracle bound
//! at the true depth, and the oracle is refused for a model with the paper's fusion, and a
//! config whose camera is not the dataset's is refused before any training.
use evr_core::shards::{PredictionRecord, read_file};
use std::path::Path;

mod common;
use common::*;

const ALIGNED_MODEL: &str = "manifests/models/fixture-aligned.json";

fn train(out: &Path, config: &str) -> serde_json::Value {
    let args = train_args(
        fixture(),
        out,
        &[
            "--train-instances",
            "4",
            "--val-instances",
            "4",
            "--epochs",
            "2",
        ],
    );
    let config_path = Path::new(env!("CARGO_MANIFEST_DIR")).join(config);
    last_json(&ok(&with_config(args, &config_path)))
}

fn predict(model: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "predict",
        "--model",
        s(model),
        "--data",
        s(fixture()),
        "--split",
        "train",
        "--paths",
        "shortest",
        "--instances",
        "4",
        "--threads",
        threads(),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn the_aligned_fusion_trains_predicts_and_bounds_itself_with_the_true_depth() {
    let run_dir = tmp("aligned-train");
    let line = train(&run_dir, ALIGNED_MODEL);
    assert_eq!(line["finished"], true);
    let lines = metric_lines(&run_dir);
    let depth: Vec<f64> = lines
        .iter()
        .filter(|v| v["kind"] == "train")
        .map(|v| {
            v["loss_depth"]
                .as_f64()
                .expect("a depth loss on every step")
        })
        .collect();
    assert!(!depth.is_empty() && depth.iter().all(|d| d.is_finite() && *d >= 0.0));
    let model = run_dir.join("checkpoints/last.safetensors");

    let learned = tmp("aligned-pred");
    let o = predict(&model, &learned, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = last_json(&String::from_utf8_lossy(&o.stdout));
    let err = report["depth_abs_rel"].as_f64().expect("depth_abs_rel");
    assert!(err.is_finite() && err >= 0.0, "{report}");
    assert!(report.get("oracle_depth").is_none(), "{report}");

    let oracle = tmp("aligned-oracle");
    let o = predict(&model, &oracle, &["--oracle-depth"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = last_json(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(report["oracle_depth"], true);
    // Step 0 does not depend on the depth (frame 0's warp is the identity, up to float
    // rounding in the grid); later steps do.
    let file = "predictions-train-shortest-00000.parquet";
    let a: Vec<PredictionRecord> = read_file(&learned.join(file)).unwrap();
    let b: Vec<PredictionRecord> = read_file(&oracle.join(file)).unwrap();
    assert_eq!(a.len(), b.len());
    let largest_change = |step: u32| {
        let mut worst = 0.0f32;
        for (x, y) in a.iter().zip(&b).filter(|(x, _)| x.step == step) {
            for (p, q) in x.class_probs.iter().zip(&y.class_probs) {
                worst = worst.max((p - q).abs());
            }
            for (p, q) in x.amodal_box.to_array().iter().zip(y.amodal_box.to_array()) {
                worst = worst.max((p - q).abs() / 100.0);
            }
        }
        worst
    };
    assert!(largest_change(0) < 1e-4, "step 0 changed with the depth");
    assert!(
        largest_change(10) > 1e-3,
        "the true depth changed nothing after ten steps"
    );

    // The paper's fusion has no depth to replace.
    let paper = tmp("aligned-paper-train");
    train(&paper, FIXTURE_MODEL);
    let o = predict(
        &paper.join("checkpoints/last.safetensors"),
        &tmp("aligned-paper-pred"),
        &["--oracle-depth"],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--oracle-depth") && e.contains("paper"), "{e}");
    for d in [run_dir, learned, oracle, paper] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn an_aligned_config_for_another_camera_is_refused_before_training() {
    let config = edited_config(ALIGNED_MODEL, "aligned-camera.json", |c| {
        c["fusion"]["hfov_deg"] = serde_json::json!(90.0);
    });
    let out = tmp("aligned-camera");
    let args = with_config(train_args(fixture(), &out, &["--epochs", "1"]), &config);
    let o = run(&args);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("90") && e.contains("60"), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(
        !out.join("run.json").exists(),
        "a refused start left a run behind"
    );
    std::fs::remove_file(config).ok();
}
