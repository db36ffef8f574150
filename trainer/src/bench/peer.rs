//! The loader benchmark's peer: pyarrow + Pillow decoding the same shards
//! (`scripts/bench_loader_peer.py`), as a Python data loader would, and `evr bench loader`'s
//! report with the peer's rate beside ours.
use super::{LoaderBench, LoaderBenchOptions, loader_bench};
use crate::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// The peer script, in the repository's `scripts/`.
pub const PEER_SCRIPT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../scripts/bench_loader_peer.py"
);

/// The Python that runs the peer: `$EVR_PYTHON`, else the repository's `.deps/venv`.
pub fn peer_python() -> String {
    std::env::var("EVR_PYTHON").unwrap_or_else(|_| ".deps/venv/bin/python".into())
}

/// The peer's decoded frames per second on `data`'s train shards with `threads` threads.
pub fn peer_frames_per_second(python: &str, data: &Path, threads: usize) -> Result<f64> {
    let peer = |message: String| Error::Measurement(format!("bench_loader_peer.py {message}"));
    let o = std::process::Command::new(python)
        .arg(PEER_SCRIPT)
        .arg(data)
        .args(["--threads", &threads.to_string()])
        .output()
        .map_err(|e| Error::Options {
            option: python.to_string(),
            message: format!("{e} (set EVR_PYTHON or pass --no-peer)"),
        })?;
    if !o.status.success() {
        return Err(peer(format!(
            "failed: {}",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )));
    }
    let text = String::from_utf8_lossy(&o.stdout);
    let v: serde_json::Value = serde_json::from_str(text.lines().last().unwrap_or("{}"))
        .map_err(|e| peer(format!("printed no JSON: {e}")))?;
    v["decoded_frames_per_second"]
        .as_f64()
        .ok_or_else(|| peer("printed no frame rate".into()))
}

/// `evr bench loader`'s report: ours, and the peer's rate when it ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoaderReport {
    /// Our loader's measurements.
    #[serde(flatten)]
    pub ours: LoaderBench,
    /// The peer's decoded frames per second.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peer_decoded_frames_per_second: Option<f64>,
    /// Our decoded frames per second over the peer's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_to_peer: Option<f64>,
}

/// Runs [`loader_bench`], then (with `peer`, the Python to run it) the peer on the same data.
pub fn loader_bench_with_peer(o: &LoaderBenchOptions, peer: Option<&str>) -> Result<LoaderReport> {
    let ours = loader_bench(o)?;
    let mut r = LoaderReport {
        ours,
        peer_decoded_frames_per_second: None,
        ratio_to_peer: None,
    };
    if let Some(python) = peer {
        let theirs = peer_frames_per_second(python, &o.data, o.threads)?;
        // A rate that is not finite prints as null and counts as none.
        let fps = r.ours.decoded_frames_per_second;
        let fps = if fps.is_finite() { fps } else { 0.0 };
        r.peer_decoded_frames_per_second = Some(theirs);
        r.ratio_to_peer = Some(fps / theirs.max(1e-9));
    }
    Ok(r)
}
