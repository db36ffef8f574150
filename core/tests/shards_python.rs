//! Writes a small synthetic dataset with the shard writer, verifies it in Rust, then reads it
//! back with `tests/python/read_shards.py` (pyarrow, Pillow, pycocotools) and asserts success.
use evr_core::profile::Profile;
use evr_core::shards::synth::write_synthetic_dataset;
use evr_core::shards::verify::verify_dataset;
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `$EVR_PYTHON`, else `<workspace>/.deps/venv/bin/python`; panics (fails) if neither exists.
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("EVR_PYTHON") {
        let p = PathBuf::from(p);
        assert!(
            p.exists(),
            "EVR_PYTHON={} does not exist; run scripts/setup.sh",
            p.display()
        );
        return p;
    }
    let p = workspace().join(".deps/venv/bin/python");
    assert!(
        p.exists(),
        "no Python venv at {} and EVR_PYTHON unset: run scripts/setup.sh",
        p.display()
    );
    p
}

#[test]
fn python_reads_the_shards() {
    let py = python();
    let profile = Profile::resolve("fixture", &workspace().join("manifests")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    // EVR_SHARDS_KEEP=DIR writes the dataset there instead, to look at it afterwards.
    let keep = std::env::var_os("EVR_SHARDS_KEEP").map(PathBuf::from);
    let dir = keep.as_deref().unwrap_or(tmp.path());
    let m = write_synthetic_dataset(&profile, dir, 3).unwrap();
    assert!(
        m.files
            .iter()
            .any(|f| f.table == evr_core::shards::TableKind::Episodes && f.rows > 0)
    );
    verify_dataset(dir).unwrap();
    let script = workspace().join("tests/python/read_shards.py");
    let out = Command::new(&py)
        .arg(&script)
        .arg(dir)
        .output()
        .expect("run the venv python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    eprintln!("{stderr}");
    assert!(out.status.success(), "read_shards.py failed: {stderr}");
    assert!(stdout.contains("OK"), "{stdout}");
}

/// `Mask::iou`, `Mask::invisible_parts` (AMask-Occ-IoU) and `PixelBox::iou` on the synthetic
/// dataset's masks agree with pycocotools and numpy.
#[test]
fn ious_match_pycocotools() {
    use evr_core::mask::Mask;
    use evr_core::shards::read::read_file;
    use evr_core::shards::schema::EpisodeRecord;
    let py = python();
    let profile = Profile::resolve("fixture", &workspace().join("manifests")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let m = write_synthetic_dataset(&profile, tmp.path(), 3).unwrap();
    let canvas = evr_core::canvas::Canvas::of(&profile.camera);
    let mut cases = Vec::new();
    for f in m
        .files
        .iter()
        .filter(|f| f.table == evr_core::shards::TableKind::Episodes)
    {
        let eps: Vec<EpisodeRecord> = read_file(&tmp.path().join(&f.name)).unwrap();
        for e in &eps {
            for i in 0..e.frames.len().saturating_sub(1) {
                // Amodal masks of consecutive frames, and frame i + 1's visible mask.
                let a = Mask::from_rle(&e.amodal_mask[i]).unwrap();
                let b = Mask::from_rle(&e.amodal_mask[i + 1]).unwrap();
                let vis = Mask::from_rle(&e.visible_mask[i + 1]).unwrap();
                // V on the canvas: the invisible parts are what lies outside it.
                let v_canvas = canvas.place_on_canvas(&vis);
                let (ba, bb) = (e.amodal_box[i], e.amodal_box[i + 1]);
                cases.push(serde_json::json!({
                    "a": a.to_rle().unwrap(),
                    "b": b.to_rle().unwrap(),
                    "visible": v_canvas.to_rle().unwrap(),
                    "box_a": ba,
                    "box_b": bb,
                    "mask_iou": a.iou(&b),
                    "box_iou": ba.iou(&bb),
                    "occ_iou": a.invisible_parts(&b, &v_canvas).iou(),
                }));
            }
        }
    }
    assert!(cases.len() > 10, "only {} cases", cases.len());
    let path = tmp.path().join("cases.json");
    std::fs::write(&path, serde_json::to_vec(&cases).unwrap()).unwrap();
    let out = Command::new(&py)
        .arg(workspace().join("tests/python/check_iou.py"))
        .arg(&path)
        .output()
        .expect("run the venv python");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "check_iou.py failed: {stderr}{}",
        String::from_utf8_lossy(&out.stdout)
    );
}
