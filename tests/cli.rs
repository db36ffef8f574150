//! End-to-end checks of the `evr` command line: help, version, errors, houses, benchmarks.
mod common;
use common::{run, tmp};
use std::path::PathBuf;

/// A fresh, existing scratch directory.
fn scratch(name: &str) -> PathBuf {
    let d = tmp(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn help_and_version() {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    for cmd in ["profiles", "house", "houses", "bench"] {
        assert!(s.contains(cmd), "--help lists {cmd}");
    }
    let o = run(&["--version"]);
    let v = String::from_utf8_lossy(&o.stdout);
    assert!(v.starts_with("evr 0.1.0 ("), "{v}");
    for sub in ["house", "houses", "bench", "profiles"] {
        assert!(run(&[sub, "--help"]).status.success());
    }
}

#[test]
fn bad_input_is_one_line_and_nonzero() {
    for args in [
        vec!["house", "house-12", "--profile", "fixture"],
        vec!["house", "house-0001", "--profile", "nope"],
        vec![
            "house",
            "house-0001",
            "--profile",
            "fixture",
            "--topdown",
            "/tmp/x.png",
            "--from",
            "1,2",
            "--to",
            "3",
        ],
        vec!["profiles", "--show", "/nonexistent/p.json"],
    ] {
        let o = run(&args);
        assert!(!o.status.success(), "{args:?} must fail");
        let e = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = e.lines().filter(|l| l.starts_with("error")).collect();
        assert_eq!(lines.len(), 1, "{args:?}: one error line, got {e}");
    }
    // An OS error names its cause once; a worker count out of range is refused before
    // anything starts (100,000 threads never did), with the range.
    let o = run(&["verify", "/nonexistent-evr-dataset"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(e.matches("No such file or directory").count(), 1, "{e}");
    let out = scratch("many-workers");
    let o = run(&[
        "generate",
        "--profile",
        "fixture",
        "--out",
        out.join("d").to_str().unwrap(),
        "--workers",
        "100000",
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("1..=256"), "{e}");
    assert!(!out.join("d").exists(), "nothing made");
    let o = run(&[
        "house",
        "house-0001",
        "--profile",
        "fixture",
        "--topdown",
        out.join("t.png").to_str().unwrap(),
        "--px-per-m",
        "100000",
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("1..=400"), "{e}");
    // A device that cannot start leaves no run behind, so the plain rerun is not refused.
    if !tch::Cuda::is_available() {
        let runs = scratch("cuda-run");
        let r = runs.join("r");
        let args = [
            "train",
            "--stage",
            "1",
            "--data",
            "/nonexistent-evr-dataset",
            "--seed",
            "1",
            "--out",
            r.to_str().unwrap(),
            "--device",
            "cuda",
        ];
        let o = run(&args);
        assert!(!o.status.success());
        assert!(!r.join("run.json").exists(), "a failed start left run.json");
    }
    // A malformed profile names the file and field.
    let d = scratch("badprofile");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("manifests/profiles/fixture.json").unwrap())
            .unwrap();
    v["nav"]["steps"] = 0.into();
    let p = d.join("bad.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let o = run(&["profiles", "--show", p.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nav.steps"));
    // A dataset instance id given to --target points at --instance; no ANSI codes in logs.
    let o = run(&[
        "render",
        "--profile",
        "fixture",
        "--house",
        "house-0000",
        "--pose",
        "1,1,0",
        "--target",
        "train/house-0000/bed/00",
        "--out",
        "/tmp/evr-never",
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(
        e.lines().filter(|l| l.starts_with("error")).count(),
        1,
        "{e}"
    );
    assert!(e.contains("--instance"), "{e}");
    assert!(!e.contains('\u{1b}'), "ANSI escape in piped stderr: {e}");
}

#[test]
fn house_topdown_gltf_and_path() {
    let d = scratch("house");
    let (png, glb, json) = (d.join("top.png"), d.join("h.glb"), d.join("h.json"));
    let o = run(&[
        "house",
        "house-0002",
        "--profile",
        "fixture",
        "--topdown",
        png.to_str().unwrap(),
        "--gltf",
        glb.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&png).unwrap();
    assert!(img.width() > 100 && img.height() > 100);
    let b = std::fs::read(&glb).unwrap();
    assert_eq!(&b[..4], b"glTF");
    let spec: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(spec["id"], "house-0002");
}

#[test]
fn bench_houses_prints_json_last() {
    let o = run(&["bench", "houses", "--profile", "fixture", "--queries", "10"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let last = out.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    assert_eq!(v["houses"], 4);
    // The tests run a dev build, and the line says so (its numbers are not release numbers).
    assert_eq!(v["build"], "dev");
    assert!(v["seconds"].as_f64().unwrap() > 0.0);
    assert!(v["shortest_path_median_ms"].as_f64().is_some());
    assert!(v["shortest_path_found"].as_u64().unwrap() >= 8);
}

#[test]
fn houses_stats_show_capacity() {
    let o = run(&["houses", "--profile", "fixture", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let v: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    for split in ["train", "val", "test"] {
        for c in [
            "bed", "chair", "desk", "dresser", "fridge", "sofa", "table", "washer",
        ] {
            let cell = &v[split]["categories"][c];
            assert!(
                cell["capacity"].as_u64().unwrap() >= cell["quota"].as_u64().unwrap(),
                "{split} {c}"
            );
        }
    }
}

#[test]
fn render_pngs_episode_sheet_and_bench() {
    let d = scratch("render");
    // A pose that sees the fixture's house-0000 bed comes from `evr house`; use the grid centre
    // of its first room instead and draw any target: the command must succeed either way.
    let spec: serde_json::Value = {
        let j = d.join("h.json");
        assert!(
            run(&[
                "house",
                "house-0000",
                "--profile",
                "fixture",
                "--json",
                j.to_str().unwrap()
            ])
            .status
            .success()
        );
        serde_json::from_slice(&std::fs::read(j).unwrap()).unwrap()
    };
    let bed = spec["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["kind"] == "bed")
        .unwrap();
    let id = (bed["index"].as_u64().unwrap() + 1).to_string();
    let room = &spec["rooms"][bed["room"].as_u64().unwrap() as usize]["interior"];
    let (cx, cz) = (
        (room["x0"].as_f64().unwrap() + room["x1"].as_f64().unwrap()) / 2.0,
        (room["z0"].as_f64().unwrap() + room["z1"].as_f64().unwrap()) / 2.0,
    );
    let pose = format!("{cx},{cz},0");
    let o = run(&[
        "render",
        "--profile",
        "fixture",
        "--house",
        "house-0000",
        "--pose",
        &pose,
        "--target",
        &id,
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "frame_rgb.png",
        "frame_ids.png",
        "frame_depth_mm.png",
        "frame_visible.png",
        "frame_amodal.png",
    ] {
        assert!(d.join(f).exists(), "{f}");
    }
    let amodal = image::open(d.join("frame_amodal.png")).unwrap();
    assert_eq!(
        (amodal.width(), amodal.height()),
        (144, 120),
        "canvas = 120×96 + 12 px border"
    );
    let o = run(&[
        "bench",
        "render",
        "--profile",
        "fixture",
        "--houses",
        "1",
        "--frames",
        "8",
        "--threads",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let v: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(v["backend"], "vulkan");
    assert_eq!(v["width"], 120);
    assert!(
        v["frames_per_second"].as_f64().unwrap() > 0.0 && v["triangles"].as_u64().unwrap() > 100
    );
}

#[test]
fn bench_codec_prints_json_last() {
    let o = run(&[
        "bench", "codec", "--width", "64", "--height", "48", "--n", "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let v: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    let codecs = v["codecs"].as_array().unwrap();
    assert!(
        codecs
            .iter()
            .any(|c| c["codec"].as_str().unwrap().starts_with("libjpeg-turbo"))
    );
    assert!(codecs.iter().all(|c| c["ms"].as_f64().unwrap() >= 0.0));
}

#[test]
fn bench_loader_prints_its_rates_and_the_training_overhead_json_last() {
    let d = scratch("bench-loader");
    let out = d.to_str().unwrap();
    let run = |steps: &str| {
        let o = run(&[
            "bench",
            "loader",
            "--profile",
            "fixture",
            "--houses",
            "2",
            "--out",
            out,
            "--config",
            "manifests/models/fixture.json",
            "--batch",
            "2",
            "--batches",
            "5",
            "--train-steps",
            steps,
            "--no-peer",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        serde_json::from_str::<serde_json::Value>(text.lines().last().unwrap()).unwrap()
    };
    let v = run("2");
    for k in [
        "decoded_frames_per_second",
        "decode_only_frames_per_second",
        "step_seconds_preloaded",
        "step_seconds_loader",
    ] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}: {v}");
    }
    assert!(v["overhead_fraction"].as_f64().unwrap().is_finite());
    // Without training steps only the loader is measured; the training fields are null.
    let v = run("0");
    assert!(v["decoded_frames_per_second"].as_f64().unwrap() > 0.0);
    assert!(v["overhead_fraction"].is_null() && v["step_seconds_loader"].is_null());
    std::fs::remove_dir_all(&d).ok();
}
