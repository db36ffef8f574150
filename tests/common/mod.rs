//! Helpers shared by the end-to-end tests that train models on the fixture dataset.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The fixture perception config.
pub const FIXTURE_MODEL: &str = "manifests/models/fixture.json";
/// The fixture policy config.
pub const FIXTURE_POLICY: &str = "manifests/policies/fixture.json";

/// The `evr` binary, run from the repository root.
pub fn evr() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_evr"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A command running the project's Python (`$EVR_PYTHON`, else `.deps/venv/bin/python`, which
/// `scripts/setup.sh` makes) from the repository root.
pub fn python() -> Command {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let py = std::env::var_os("EVR_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(".deps/venv/bin/python"));
    assert!(
        py.exists(),
        "no Python at {} — run scripts/setup.sh",
        py.display()
    );
    let mut c = Command::new(py);
    c.current_dir(root);
    c
}

/// Runs `evr args` and returns what it did (status, stdout, stderr), success or not.
pub fn run(args: &[&str]) -> Output {
    evr().args(args).output().expect("run evr")
}

/// Runs `evr args`, asserts success, returns stdout.
pub fn ok(args: &[&str]) -> String {
    let o: Output = evr().args(args).output().expect("run evr");
    assert!(
        o.status.success(),
        "evr {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The last stdout line as JSON.
pub fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().expect("a JSON line")).expect("JSON")
}

/// A fresh (removed) temporary path for this test binary.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("evr-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A path as &str.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `evr generate` of the fixture profile into `out` on two workers (the reference runs).
pub fn fixture_args(out: &Path) -> [&str; 7] {
    [
        "generate",
        "--profile",
        "fixture",
        "--out",
        s(out),
        "--workers",
        "2",
    ]
}

/// The fixture dataset, generated once per test binary.
pub fn fixture() -> &'static Path {
    static R: OnceLock<PathBuf> = OnceLock::new();
    R.get_or_init(|| {
        let d = tmp("data");
        ok(&fixture_args(&d));
        d
    })
}

/// Kills `child` once `metrics` holds `n` lines containing `"train"` (or after two minutes).
pub fn kill_after_train_lines(mut child: Child, metrics: &Path, n: usize) {
    let t0 = Instant::now();
    loop {
        let lines = std::fs::read_to_string(metrics)
            .map(|t| {
                t.lines()
                    .filter(|l| {
                        l.contains("\"kind\":\"train\"")
                            || l.contains("\"kind\":\"policy_train\"")
                            || l.contains("\"kind\":\"dense_train\"")
                    })
                    .count()
            })
            .unwrap_or(0);
        if lines >= n || t0.elapsed() > Duration::from_secs(120) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "killed before it finished");
}

/// The lines of a metrics.jsonl without their wall-clock fields.
pub fn metric_lines(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("step_seconds");
            v
        })
        .collect()
}

/// Starts `evr args` into `run`, kills it with SIGKILL after 3 logged updates, resumes it, and
/// asserts that its checkpoints and metrics equal the uninterrupted `reference` run's.
pub fn kill_resume_and_compare(args: &[&str], run: &Path, reference: &Path) {
    let child = evr()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    kill_after_train_lines(child, &run.join("metrics.jsonl"), 3);
    let line = last_json(&ok(&["train", "--resume", s(run)]));
    assert_eq!(line["finished"], true);
    for f in [
        "checkpoints/last.safetensors",
        "checkpoints/best.safetensors",
    ] {
        let a = std::fs::read(reference.join(f)).unwrap();
        let b = std::fs::read(run.join(f)).unwrap();
        assert!(a == b, "{f} differs after kill + resume");
    }
    assert_eq!(
        metric_lines(reference),
        metric_lines(run),
        "metrics.jsonl differs"
    );
}

/// A copy of the config at `config` (repository-relative) with `edit` applied, written to
/// [`tmp`]`(name)`: a fixture config with one setting changed.
pub fn edited_config(
    config: &str,
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value),
) -> PathBuf {
    let path = tmp(name);
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(config)).unwrap();
    let mut cfg: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut cfg);
    std::fs::write(&path, cfg.to_string()).unwrap();
    path
}

/// `args` with the value after `--config` replaced by `config`.
pub fn with_config<'a>(mut args: Vec<&'a str>, config: &'a Path) -> Vec<&'a str> {
    let at = args
        .iter()
        .position(|a| *a == "--config")
        .expect("a --config argument");
    args[at + 1] = s(config);
    args
}

/// The libtorch thread count the training tests pass to `evr`: `EVR_TEST_THREADS` (set by
/// `scripts/test-portability.sh`), else 2.
pub fn threads() -> &'static str {
    static T: OnceLock<String> = OnceLock::new();
    T.get_or_init(|| std::env::var("EVR_TEST_THREADS").unwrap_or_else(|_| "2".into()))
}

/// `evr train` arguments of a fixture stage-1 run on shortest paths (seed 3, [`threads`]) into
/// `out`, followed by `extra`.
pub fn train_args<'a>(data: &'a Path, out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "train",
        "--stage",
        "1",
        "--paths",
        "shortest",
        "--data",
        s(data),
        "--config",
        FIXTURE_MODEL,
        "--out",
        s(out),
        "--threads",
        threads(),
        "--seed",
        "3",
    ];
    v.extend_from_slice(extra);
    v
}
