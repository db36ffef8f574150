//! Readers check what they read (issue 38): one flipped byte in a dataset's episodes or
//! instances file makes `evr train`, `evr predict` and `evr eval` fail with one line naming the
//! file and its sha256, instead of training on, predicting or scoring different bytes; one in a
//! checkpoint's weights fails `evr predict` on the checkpoint's own checksum.
use std::path::{Path, PathBuf};

mod common;
use common::*;

/// A copy of the fixture dataset's top-level files in `tmp(name)`.
fn copy_of_fixture(name: &str) -> PathBuf {
    let d = tmp(name);
    std::fs::create_dir_all(&d).unwrap();
    for e in std::fs::read_dir(fixture()).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, d.join(p.file_name().unwrap())).unwrap();
        }
    }
    d
}

/// Flips one byte in the middle of `file`.
fn flip_middle(file: &Path) {
    let mut b = std::fs::read(file).unwrap();
    let i = b.len() / 2;
    b[i] ^= 0x40;
    std::fs::write(file, b).unwrap();
}

/// The first file of the copy whose name starts with `prefix`.
fn first(dir: &Path, prefix: &str) -> PathBuf {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with(prefix) && n.ends_with(".parquet")
        })
        .collect();
    v.sort();
    v.remove(0)
}

fn fails_naming(args: &[&str], file: &Path) {
    let o = run(args);
    assert!(!o.status.success(), "evr {args:?} accepted a changed file");
    let e = String::from_utf8_lossy(&o.stderr);
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(e.contains(&*name) && e.contains("sha256"), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
}

#[test]
fn a_flipped_byte_is_an_error_naming_the_file_for_every_reader() {
    let data = copy_of_fixture("integrity-data");
    // A model and a predictions table made from the intact copy.
    let run_dir = tmp("integrity-run");
    ok(&train_args(
        &data,
        &run_dir,
        &[
            "--train-instances",
            "4",
            "--val-instances",
            "2",
            "--epochs",
            "1",
        ],
    ));
    let model = run_dir.join("checkpoints/last.safetensors");
    let pred = tmp("integrity-pred");
    let predict = |out: &Path| -> Vec<String> {
        [
            "predict",
            "--model",
            s(&model),
            "--data",
            s(&data),
            "--split",
            "train",
            "--paths",
            "shortest",
            "--instances",
            "2",
            "--out",
            s(out),
        ]
        .map(String::from)
        .to_vec()
    };
    let args = predict(&pred);
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let eval_dir = tmp("integrity-eval");
    std::fs::create_dir_all(&eval_dir).unwrap();
    std::fs::write(
        eval_dir.join("rows.json"),
        serde_json::json!({
            "data": data,
            "rows": [{"name": "SP/SP",
                      "predictions": pred.join("predictions-train-shortest-00000.parquet")}],
        })
        .to_string(),
    )
    .unwrap();

    // One byte of a train episodes file.
    let episodes = first(&data, "episodes-train");
    flip_middle(&episodes);
    let again = predict(&tmp("integrity-pred2"));
    fails_naming(
        &again.iter().map(String::as_str).collect::<Vec<_>>(),
        &episodes,
    );
    fails_naming(&["eval", "--run", s(&eval_dir)], &episodes);
    let out = tmp("integrity-run2");
    fails_naming(&train_args(&data, &out, &["--epochs", "1"]), &episodes);
    flip_middle(&episodes);

    // One byte of the model's weights (the middle of a checkpoint is tensor data): the
    // checkpoint's own checksum refuses it (every checkpoint load reads through it).
    flip_middle(&model);
    let o = run(&predict(&tmp("integrity-pred4"))
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>());
    assert!(!o.status.success(), "a changed checkpoint was accepted");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("last.safetensors") && e.contains("checksum"),
        "{e}"
    );
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    flip_middle(&model);

    // One byte of the instances file.
    let instances = first(&data, "instances-train");
    flip_middle(&instances);
    let again = predict(&tmp("integrity-pred3"));
    fails_naming(
        &again.iter().map(String::as_str).collect::<Vec<_>>(),
        &instances,
    );
    for d in [data, run_dir, pred, eval_dir] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// `--out` is the project's alone: `evr rollout` and `evr browse` refuse a folder holding a
/// user's file (left as it was) with one line naming it, and take a new folder, which they mark.
#[test]
fn rollout_and_browse_never_write_into_a_users_folder() {
    let user = tmp("integrity-user");
    std::fs::create_dir_all(&user).unwrap();
    std::fs::write(user.join("README.md"), "my notes").unwrap();
    let refused = |args: &[&str]| {
        let o = run(args);
        assert!(
            !o.status.success(),
            "evr {args:?} wrote into a user's folder"
        );
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains("integrity-user") && e.contains("did not write"),
            "{e}"
        );
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        assert_eq!(
            std::fs::read_to_string(user.join("README.md")).unwrap(),
            "my notes"
        );
        assert_eq!(std::fs::read_dir(&user).unwrap().count(), 1);
    };
    // The policy is not even loaded: the folder is checked first.
    refused(&[
        "rollout",
        "--policy",
        "no-such-policy",
        "--data",
        s(fixture()),
        "--split",
        "test",
        "--out",
        s(&user),
    ]);
    refused(&["browse", s(fixture()), "--out", s(&user)]);
    // A new folder is taken and marked; a second site into it is the browser's own.
    let site = tmp("integrity-site");
    let args = [
        "browse",
        s(fixture()),
        "--out",
        s(&site),
        "--instances",
        "1",
    ];
    ok(&args);
    assert!(site.join(".evr-browse").is_file());
    ok(&args);
    for d in [user, site] {
        std::fs::remove_dir_all(d).ok();
    }
}
