//! Stage 0 end to end on the fixture: `evr views` renders frames of training houses only with
//! their dense labels (kept on a rerun, refused over another dataset, verified byte for byte),
//! `evr train --stage 0` pretrains the trunk on them and exports it under torchvision's names,
//! a SIGKILLed run resumes to the same bytes, and stage 1 starts from the exported trunk.
mod common;
use common::*;
use evr_core::profile::{HouseLists, Split};
use evr_core::shards::schema::{DensePlanes, ViewRecord};
use evr_core::shards::{Manifest, read_file};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The fixture's views dataset, rendered once per test binary.
fn views() -> &'static Path {
    static V: OnceLock<PathBuf> = OnceLock::new();
    V.get_or_init(|| {
        let d = tmp("views");
        let r = last_json(&ok(&[
            "views",
            "--profile",
            "fixture",
            "--out",
            s(&d),
            "--workers",
            "2",
        ]));
        assert_eq!(r["kept"], false);
        d
    })
}

fn stage0_args<'a>(out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "train",
        "--stage",
        "0",
        "--data",
        s(views()),
        "--config",
        FIXTURE_MODEL,
        "--out",
        s(out),
        "--threads",
        threads(),
        "--seed",
        "5",
    ];
    v.extend_from_slice(extra);
    v
}

#[test]
fn views_come_from_training_houses_only_and_hold_their_labels() {
    let dir = views();
    let m = Manifest::load_dir(dir).unwrap();
    let info = m.views.clone().expect("a views manifest");
    let lists = HouseLists::load(Path::new("manifests")).unwrap();
    let train = &lists.splits[&Split::Train];
    for h in info.all_houses() {
        assert!(train.contains(h), "{h} is not a training house");
        for split in [Split::Val, Split::Test] {
            assert!(
                !lists.splits[&split].contains(h),
                "{h} is a {split:?} house"
            );
        }
    }
    let mut rows: Vec<ViewRecord> = Vec::new();
    for f in &m.files {
        rows.extend(read_file::<ViewRecord>(&dir.join(&f.name)).unwrap());
    }
    assert_eq!(
        rows.len(),
        2 * 24,
        "24 views in each of the fixture's 2 training houses"
    );
    let mut seen_target = false;
    for r in &rows {
        assert!(
            info.all_houses().any(|h| *h == r.house_id),
            "{}",
            r.house_id
        );
        assert_eq!(r.split, Split::Train);
        let p = DensePlanes::decode(r).unwrap();
        assert_eq!((p.width, p.height), (120, 96));
        // A view looks at an object: some pixel is furniture, and depth is metric.
        assert!(
            p.labels.iter().any(|&l| l > 0),
            "{}: structure only",
            r.view_id
        );
        seen_target |= p.labels.iter().any(|&l| (1..=8).contains(&l));
        assert!(
            p.depth_mm.iter().any(|&d| d > 500 && d < 20_000),
            "{}",
            r.view_id
        );
    }
    assert!(seen_target, "no target category in any view");
    ok(&["verify", s(dir)]);
    // Its card loads with Hugging Face `datasets` and names only the training houses.
    let o = python()
        .arg("tests/python/load_views.py")
        .arg(dir)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let got: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(got["rows"], 48);
    for h in got["houses"].as_array().unwrap() {
        assert!(train.iter().any(|t| t == h), "{h}");
    }
}

#[test]
fn views_rerun_keeps_refuses_another_dataset_and_verify_names_a_flipped_byte() {
    let dir = views();
    let r = last_json(&ok(&["views", "--profile", "fixture", "--out", s(dir)]));
    assert_eq!(r["kept"], true);
    // Rendered again from nothing: the same bytes.
    let again = tmp("views-again");
    ok(&[
        "views",
        "--profile",
        "fixture",
        "--out",
        s(&again),
        "--workers",
        "1",
    ]);
    for f in ["dataset.json", "views-train-00000.parquet"] {
        assert!(
            std::fs::read(dir.join(f)).unwrap() == std::fs::read(again.join(f)).unwrap(),
            "{f} differs between two renders"
        );
    }
    let o = run(&["views", "--profile", "quick", "--out", s(&again)]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("holds another dataset"), "{e}");
    let file = again.join("views-train-00000.parquet");
    let mut bytes = std::fs::read(&file).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&file, bytes).unwrap();
    let o = run(&["verify", s(&again)]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("views-train-00000.parquet") && e.contains("sha256"),
        "{e}"
    );
    // A rerun re-renders the corrupted file instead of keeping it.
    let r = last_json(&ok(&["views", "--profile", "fixture", "--out", s(&again)]));
    assert_eq!(r["kept"], false);
    ok(&["verify", s(&again)]);
}

#[test]
fn stage0_trains_exports_the_trunk_and_stage1_starts_from_it() {
    let run0 = tmp("stage0");
    let line = last_json(&ok(&stage0_args(&run0, &[])));
    assert_eq!(line["finished"], true);
    assert!(line["val"]["miou"].as_f64().unwrap() > 0.0, "{line}");
    let backbone = run0.join("backbone.safetensors");
    assert!(backbone.is_file());
    // Its checkpoint is not a perception model: `predict` says what it is.
    let o = run(&[
        "predict",
        "--model",
        s(&run0),
        "--data",
        s(fixture()),
        "--split",
        "test",
        "--out",
        s(&tmp("stage0-predict")),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("a stage-0 run"), "{e}");
    let run1 = tmp("stage1-from-stage0");
    let args = train_args(
        fixture(),
        &run1,
        &["--weights", s(&backbone), "--epochs", "1"],
    );
    let line = last_json(&ok(&args));
    assert_eq!(line["finished"], true);
}

#[test]
fn stage0_sigkill_and_resume_end_bit_identical() {
    let reference = tmp("stage0-reference");
    let extra = ["--checkpoint-every", "2"];
    ok(&stage0_args(&reference, &extra));
    let run = tmp("stage0-killed");
    kill_resume_and_compare(&stage0_args(&run, &extra), &run, &reference);
    assert!(
        std::fs::read(reference.join("backbone.safetensors")).unwrap()
            == std::fs::read(run.join("backbone.safetensors")).unwrap(),
        "the exported trunk differs after kill + resume"
    );
}

#[test]
fn training_on_cached_c4_maps_gives_the_losses_of_training_through_the_frozen_trunk() {
    let cfg = edited_config(FIXTURE_MODEL, "fixture-frozen.json", |c| {
        c["backbone"]["freeze_at"] = 4.into();
    });
    let (cached, through) = (tmp("c4-cached"), tmp("c4-through"));
    let epochs = ["--epochs", "3"];
    ok(&with_config(train_args(fixture(), &cached, &epochs), &cfg));
    let mut plain = epochs.to_vec();
    plain.push("--no-c4-cache");
    ok(&with_config(train_args(fixture(), &through, &plain), &cfg));
    let losses = |dir: &Path| -> Vec<f64> {
        metric_lines(dir)
            .iter()
            .filter(|l| l["kind"] == "train")
            .map(|l| l["loss"].as_f64().unwrap())
            .collect()
    };
    let (a, b) = (losses(&cached), losses(&through));
    assert_eq!(a.len(), b.len());
    assert!(a.len() >= 3, "steps in more than one epoch");
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        // The maps of one episode alone against those of its batch: rounding only.
        assert!(
            (x - y).abs() <= 1e-4 * y.abs().max(1.0),
            "step {k}: {x} against {y}"
        );
    }
}
