//! End-to-end dataset tests on the fixture profile: determinism, resume after SIGKILL,
//! --shard + merge, verify catching corruption, and Python (pyarrow + pycocotools) reading it.
mod common;
use common::{evr, fixture_args, last_json, ok, run, s, tmp};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::OnceLock;

/// The reference: one uninterrupted single-machine run.
fn reference() -> &'static Path {
    static R: OnceLock<PathBuf> = OnceLock::new();
    R.get_or_init(|| {
        let d = tmp("reference");
        ok(&fixture_args(&d));
        d
    })
}

/// Every parquet file and the manifest, by name → bytes.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "parquet")
                || p.file_name().is_some_and(|n| n == "dataset.json")
        })
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn two_runs_give_identical_bytes_and_verify() {
    let r = reference();
    let d = tmp("second");
    // One worker with two lavapipe rasteriser threads, against the reference's two workers
    // (on a 2-core box without rasteriser threads: `render::lavapipe`).
    let o = evr()
        .args([
            "generate",
            "--profile",
            "fixture",
            "--out",
            s(&d),
            "--workers",
            "1",
        ])
        .env("LP_NUM_THREADS", "2")
        .output()
        .expect("run evr");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        contents(r),
        contents(&d),
        "same profile and seed → same bytes (any worker and rasteriser thread count)"
    );
    let out = ok(&["verify", r.to_str().unwrap()]);
    assert!(out.contains("24 instances"), "{out}");
    // The appendix table equals the fixture's quotas (one per category and split).
    let stats = ok(&["stats", r.to_str().unwrap()]);
    let js: serde_json::Value = serde_json::from_str(stats.lines().last().unwrap()).unwrap();
    for split in ["train", "val", "test"] {
        for c in [
            "bed", "chair", "desk", "dresser", "fridge", "sofa", "table", "washer",
        ] {
            assert_eq!(js[split][c]["total"], 1, "{split} {c}");
        }
    }
}

#[test]
fn sigkill_and_restart_ends_identical() {
    let r = reference();
    let d = tmp("killed");
    let mut child = evr()
        .args([
            "generate",
            "--profile",
            "fixture",
            "--out",
            d.to_str().unwrap(),
            "--workers",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill as soon as the first episode file is complete (mid-way through the episodes).
    let t = std::time::Instant::now();
    loop {
        let done = std::fs::read_dir(&d).ok().is_some_and(|rd| {
            rd.flatten().any(|e| {
                e.file_name().to_string_lossy().starts_with("episodes-")
                    && e.file_name().to_string_lossy().ends_with(".parquet")
            })
        });
        if done || t.elapsed().as_secs() > 120 || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    assert!(
        !d.join("dataset.json").exists(),
        "killed before the manifest was written"
    );
    // A half-written file under a temp name, as a crash leaves it.
    std::fs::write(
        d.join("episodes-val-00000-00000.parquet.tmp"),
        b"PAR1 partial",
    )
    .unwrap();
    ok(&[
        "generate",
        "--profile",
        "fixture",
        "--out",
        d.to_str().unwrap(),
        "--workers",
        "1",
    ]);
    assert!(
        !d.join("episodes-val-00000-00000.parquet.tmp").exists(),
        "partial files are discarded"
    );
    assert_eq!(contents(r), contents(&d));
    // A truncated finished file is detected on restart and regenerated.
    let f = d.join("episodes-train-00001-00000.parquet");
    let b = std::fs::read(&f).unwrap();
    std::fs::write(&f, &b[..b.len() / 2]).unwrap();
    ok(&[
        "generate",
        "--profile",
        "fixture",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(contents(r), contents(&d));
}

#[test]
fn shards_merge_to_the_single_run() {
    let r = reference();
    let d = tmp("sharded");
    let s = d.to_str().unwrap();
    ok(&[
        "generate",
        "--profile",
        "fixture",
        "--out",
        s,
        "--shard",
        "1/2",
    ]);
    ok(&[
        "generate",
        "--profile",
        "fixture",
        "--out",
        s,
        "--shard",
        "2/2",
    ]);
    let p2: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("dataset.part-2-of-2.json")).unwrap())
            .unwrap();
    assert!(
        !p2["files"].as_array().unwrap().is_empty(),
        "part 2 did some of the work"
    );
    ok(&["merge", s]);
    assert_eq!(contents(r), contents(&d));
    assert!(
        !run(&[
            "generate",
            "--profile",
            "fixture",
            "--out",
            s,
            "--shard",
            "3/2"
        ])
        .status
        .success()
    );
}

fn verify_fails(dir: &Path, needle: &str) {
    let o = run(&["verify", dir.to_str().unwrap()]);
    assert!(!o.status.success(), "verify must fail ({needle})");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains(needle), "error names {needle}: {e}");
    assert_eq!(
        e.lines().filter(|l| l.starts_with("error")).count(),
        1,
        "{e}"
    );
}

#[test]
fn verify_catches_corruption() {
    let r = reference();
    let name = "episodes-train-00000-00000.parquet";
    // Flipped byte.
    let d = tmp("flip");
    copy_dir(r, &d);
    let mut b = std::fs::read(d.join(name)).unwrap();
    let mid = b.len() / 2;
    b[mid] ^= 0x40;
    std::fs::write(d.join(name), &b).unwrap();
    verify_fails(&d, name);
    // Truncated file.
    let d = tmp("trunc");
    copy_dir(r, &d);
    let b = std::fs::read(d.join(name)).unwrap();
    std::fs::write(d.join(name), &b[..b.len() - 100]).unwrap();
    verify_fails(&d, name);
    // Missing file.
    let d = tmp("missing");
    copy_dir(r, &d);
    std::fs::remove_file(d.join(name)).unwrap();
    verify_fails(&d, name);
    // Wrong schema version in the manifest.
    let d = tmp("schema");
    copy_dir(r, &d);
    let mut m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("dataset.json")).unwrap()).unwrap();
    m["schema_version"] = 99.into();
    std::fs::write(d.join("dataset.json"), m.to_string()).unwrap();
    verify_fails(&d, "schema");
    // A doctored mask, rewritten with a valid checksum: only the row invariants can catch it.
    let d = tmp("doctored");
    copy_dir(r, &d);
    doctor_mask(&d, name);
    verify_fails(&d, "row");
}

/// Replaces frame 3's visible mask of row 0 by a full-image mask and rewrites the file and its
/// manifest entry, as a careless edit would.
fn doctor_mask(dir: &Path, name: &str) {
    use evr_core::shards::manifest::{Manifest, sha256_file};
    use evr_core::shards::read::read_file;
    use evr_core::shards::rle::Rle;
    use evr_core::shards::schema::EpisodeRecord;
    use evr_core::shards::write::{ShardWriter, WriterOptions};
    let path = dir.join(name);
    let mut rows: Vec<EpisodeRecord> = read_file(&path).unwrap();
    let [h, w] = rows[0].visible_mask[3].size;
    rows[0].visible_mask[3] = Rle::encode(&vec![1u8; (h * w) as usize], w, h).unwrap();
    let split = rows[0].split;
    std::fs::remove_file(&path).unwrap();
    let stem = name.trim_end_matches("-00000.parquet");
    let mut wr = ShardWriter::<EpisodeRecord>::with_stem(
        dir,
        split,
        stem,
        WriterOptions {
            rows_per_group: 4,
            max_file_bytes: u64::MAX,
        },
    )
    .unwrap();
    for r in rows {
        wr.append(r).unwrap();
    }
    wr.finish().unwrap();
    let mut m = Manifest::load_dir(dir).unwrap();
    for f in &mut m.files {
        if f.name == name {
            f.sha256 = sha256_file(&path).unwrap();
            f.bytes = std::fs::metadata(&path).unwrap().len();
        }
    }
    m.save_dir(dir).unwrap();
}

/// Runs `tests/python/<script> <dir>` with the project's Python, asserts success, returns
/// stdout.
fn python_script(script: &str, dir: &Path) -> String {
    let o = common::python()
        .arg(Path::new("tests/python").join(script))
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{script}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn python_reads_the_generated_dataset() {
    python_script("read_shards.py", reference());
}

/// The card `evr generate` writes is what `datasets` needs: `load_dataset(DIR, "episodes")`
/// gives the three splits with the manifest's row counts and frames as images, the YAML
/// features are the Parquet files' own; `evr card` rewrites the same bytes.
#[test]
fn the_dataset_card_loads_with_hugging_face_datasets() {
    let r = reference();
    let card = std::fs::read(r.join("README.md")).expect("evr generate writes README.md");
    assert!(r.join("stats/figure3.png").is_file(), "the card's figure");
    let text = String::from_utf8(card.clone()).unwrap();
    assert!(text.starts_with("---\npretty_name:") && text.contains("arXiv:1904.04404"));
    let out = python_script("load_card.py", r);
    let got: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    let m = evr_core::shards::manifest::Manifest::load_dir(r).unwrap();
    let rows = |table: &str, split: &str| -> u64 {
        m.files
            .iter()
            .filter(|f| f.table.name() == table && f.split.name() == split)
            .map(|f| f.rows)
            .sum()
    };
    assert_eq!(got["train"], rows("episodes", "train"));
    assert_eq!(got["validation"], rows("episodes", "val"));
    assert_eq!(got["test"], rows("episodes", "test"));
    assert_eq!(got["instances_test"], rows("instances", "test"));
    assert!(rows("episodes", "test") > 0);
    ok(&["card", r.to_str().unwrap()]);
    assert_eq!(
        std::fs::read(r.join("README.md")).unwrap(),
        card,
        "the card is deterministic"
    );
}

#[test]
fn plan_only_checks_quotas_without_rendering() {
    let d = tmp("plan");
    let out = ok(&[
        "generate",
        "--profile",
        "fixture",
        "--out",
        d.to_str().unwrap(),
        "--plan-only",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(v["instances"]["train"], 8);
    let hard: u64 = v["hard"]["train"]
        .as_object()
        .unwrap()
        .values()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert!(
        hard <= 8,
        "hard instances are counted among the chosen ones"
    );
    assert_eq!(
        v["hard"]["train"].as_object().unwrap().len(),
        8,
        "every category"
    );
    assert!(d.join("plan/train/house-0000.json").exists());
    assert!(
        !d.join("dataset.json").exists(),
        "nothing rendered, no manifest"
    );
    // An impossible quota fails naming the field.
    let mut p: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("manifests/profiles/fixture.json"),
        )
        .unwrap(),
    )
    .unwrap();
    p["splits"]["val"]["quota"]["bed"] = 6.into();
    // Fully visible from 5.95–6 m, six times in one house: far beyond what the house offers.
    p["spawn"]["min_dist_m"] = 5.95.into();
    p["spawn"]["max_dist_m"] = 6.0.into();
    p["spawn"]["min_visibility"] = 1.0.into();
    p["spawn"]["hard_below"] = 1.0.into();
    let pf = d.join("tight.json");
    std::fs::write(&pf, p.to_string()).unwrap();
    let o = run(&[
        "generate",
        "--profile",
        pf.to_str().unwrap(),
        "--out",
        d.join("t").to_str().unwrap(),
        "--plan-only",
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("quota.bed`: only"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The public `World` and `Episode` functions reproduce the generator's stored rows: shortest
/// and random actions from the same seeds, poses and collisions, and (for the first episode of
/// each split and path kind) the whole episode record byte for byte; no stored shortest path
/// that finishes within T ends with the target hidden. The generator renders an instance's
/// episodes together, each distinct pose once; a random path's start frame (and any pose it
/// shares with the shortest path) comes from that sharing, so rendering it alone checks it.
#[test]
fn world_and_episode_reproduce_the_stored_rows() {
    use evr_core::actions::Action;
    use evr_core::shards::manifest::{Manifest, TableKind};
    use evr_core::shards::read::read_file;
    use evr_core::shards::schema::{EpisodeRecord, InstanceRecord, PathKind};
    use evr_generator::episode::{EpisodeSpec, render_episode, render_episodes};
    use evr_generator::house::build_scene;
    use evr_generator::render::{Renderer, RendererOptions};
    use evr_generator::world::{World, random_path_rng};
    use std::collections::BTreeMap;
    /// What the generator rendered for stored episode `e` of instance `inst`.
    fn spec_of<'a>(
        e: &'a EpisodeRecord,
        inst: &InstanceRecord,
        actions: &'a [Action],
    ) -> EpisodeSpec<'a> {
        EpisodeSpec {
            instance_id: &e.instance_id,
            split: e.split,
            object_id: inst.object_id,
            start: inst.spawn,
            kind: e.path_kind,
            index: e.path_index,
            actions,
        }
    }
    let dir = reference();
    let m = Manifest::load_dir(dir).unwrap();
    let p = &m.profile;
    let mut instances = BTreeMap::new();
    let mut episodes = Vec::new();
    for f in &m.files {
        let path = dir.join(&f.name);
        match f.table {
            TableKind::Instances => {
                for r in read_file::<InstanceRecord>(&path).unwrap() {
                    instances.insert(r.instance_id.clone(), r);
                }
            }
            TableKind::Episodes => episodes.extend(read_file::<EpisodeRecord>(&path).unwrap()),
            TableKind::Predictions | TableKind::Views => {
                panic!("a dataset lists no predictions or views")
            }
        }
    }
    let mut worlds: BTreeMap<String, World> = BTreeMap::new();
    let mut renderer = Renderer::new(&RendererOptions::default()).unwrap();
    let mut rendered = std::collections::HashSet::new();
    let t = p.nav.steps;
    for e in &episodes {
        let inst = &instances[&e.instance_id];
        let w = worlds
            .entry(e.house_id.clone())
            .or_insert_with(|| World::generate(p, &e.house_id).unwrap());
        let actions: Vec<Action> = match e.path_kind {
            PathKind::Shortest => {
                let sp = w.shortest_path(inst.spawn, inst.object_id).unwrap();
                let stored: Vec<u8> = sp.iter().map(|a| a.index()).collect();
                assert_eq!(stored, inst.shortest_actions, "{}", e.episode_id);
                if sp.len() <= t {
                    assert!(
                        e.visibility[t] > 0.0,
                        "{}: a shortest path of {} steps ends with the target hidden",
                        e.episode_id,
                        sp.len()
                    );
                }
                sp
            }
            PathKind::Random => {
                w.random_path(&mut random_path_rng(p, &e.instance_id, e.path_index))
            }
            PathKind::Active => unreachable!("the generator stores no active paths"),
        };
        let traj = w.trajectory(inst.spawn, &actions);
        let idx: Vec<u8> = traj.actions.iter().map(|a| a.index()).collect();
        assert_eq!(idx, e.actions, "{}", e.episode_id);
        assert_eq!(traj.poses, e.poses, "{}", e.episode_id);
        assert_eq!(traj.collided, e.collided, "{}", e.episode_id);
        if rendered.insert((e.split, e.path_kind)) {
            let gs = renderer.upload(&build_scene(&w.house)).unwrap();
            let spec = spec_of(e, inst, &actions);
            let rec = render_episode(w, &mut renderer, &gs, &p.shards, &spec).unwrap();
            assert!(rec == *e, "{}: re-rendered record differs", e.episode_id);
        }
    }
    // One test instance's paths rendered together: the stored records, with the start frame
    // (and any revisited pose) drawn once.
    let first_test = episodes
        .iter()
        .find(|e| e.path_kind == PathKind::Random)
        .map(|e| e.instance_id.clone())
        .expect("a random path");
    let inst = &instances[&first_test];
    let own: Vec<&EpisodeRecord> = episodes
        .iter()
        .filter(|e| e.instance_id == first_test)
        .collect();
    let w = &worlds[&inst.house_id];
    let acts: Vec<Vec<Action>> = own
        .iter()
        .map(|e| {
            e.actions
                .iter()
                .map(|&a| Action::from_index(a).unwrap())
                .collect()
        })
        .collect();
    let specs: Vec<EpisodeSpec> = own
        .iter()
        .zip(&acts)
        .map(|(e, a)| spec_of(e, inst, a))
        .collect();
    let gs = renderer.upload(&build_scene(&w.house)).unwrap();
    let together = render_episodes(w, &mut renderer, &gs, &p.shards, &specs).unwrap();
    for (r, e) in together.records.iter().zip(&own) {
        assert!(
            r == *e,
            "{}: rendered with its siblings, differs",
            e.episode_id
        );
    }
    let frames: usize = own.iter().map(|e| e.frames.len()).sum();
    assert!(
        together.frames_drawn < frames,
        "{} frames drawn for {frames} stored: the start frame is shared",
        together.frames_drawn
    );
    let splits: std::collections::BTreeSet<_> = rendered.iter().map(|&(s, _)| s).collect();
    assert_eq!(splits.len(), 3);
    assert!(
        rendered.iter().any(|&(_, k)| k == PathKind::Random),
        "the fixture stores random paths"
    );
}

/// `evr render --instance` finds a dataset instance and renders its shortest-path episode.
#[test]
fn render_a_dataset_instance() {
    let r = reference();
    let out = tmp("render-instance");
    let s = ok(&[
        "render",
        "--instance",
        "val/house-0400/bed/00",
        "--data",
        r.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(s.contains("shortest-path actions"), "{s}");
    let img = image::open(out.join("episode.png")).unwrap();
    assert!(img.width() > img.height(), "a row of frames");
    let o = run(&[
        "render",
        "--instance",
        "val/house-0400/bed/99",
        "--data",
        r.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no instance"));
}

/// The benchmark must regenerate to the same bytes on every machine: the fixture's files (and
/// `dataset.json`, which holds every file's sha256) match `tests/fixture.sha256`, recorded on
/// the developers' box (AMD EPYC, AVX2 without AVX-512; see docs/generate.md). llvmpipe
/// compiles its rasteriser for the CPU it runs on, so this is the test that tells when another
/// CPU renders other pixels. A change of generation on purpose updates that file and the docs.
#[test]
fn the_fixture_regenerates_to_the_recorded_bytes() {
    use evr_core::shards::manifest::sha256_file;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let recorded = std::fs::read_to_string(root.join("tests/fixture.sha256")).unwrap();
    let mut differ = Vec::new();
    let mut n = 0;
    for line in recorded.lines().filter(|l| !l.starts_with('#')) {
        let (want, name) = line.split_once("  ").expect("sha256sum format");
        let got = sha256_file(&reference().join(name)).unwrap();
        n += 1;
        if got != want {
            differ.push(format!("{name}: {got} (recorded {want})"));
        }
    }
    assert!(n > 5, "only {n} recorded files");
    // Instance tables hold the poses, visibility and difficulty; episode tables the pixels
    // (the manifest and the card list the episode files' sizes).
    let pixels_only = differ.iter().all(|d| {
        d.starts_with("episodes-") || d.starts_with("dataset.json") || d.starts_with("README.md")
    });
    assert!(
        differ.is_empty(),
        "the fixture's bytes differ from tests/fixture.sha256{}:\n{}",
        if pixels_only {
            " (only frames and masks: the instances are the same)"
        } else {
            ""
        },
        differ.join("\n")
    );
}

/// The `quick` profile (the README demo) regenerates to the `dataset.json` recorded in
/// docs/generate.md on the developers' box; that manifest holds every file's sha256.
#[test]
fn the_quick_profile_regenerates_to_the_recorded_manifest() {
    use evr_core::shards::manifest::sha256_file;
    let d = tmp("quick");
    ok(&[
        "generate",
        "--profile",
        "quick",
        "--out",
        d.to_str().unwrap(),
        "--workers",
        "2",
    ]);
    let got = sha256_file(&d.join("dataset.json")).unwrap();
    assert_eq!(
        got, "07231699c95a31cdb88858eb45f4ea692e732beb94a10c7105a2d7e2894a0e55",
        "quick's dataset.json differs from docs/generate.md (see there what can differ by CPU)"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// A group whose file cannot be written fails the run with that file named, without waiting on
/// or losing the others: the groups finished before it are kept by the rerun, which then makes
/// the recorded dataset.
#[test]
fn a_group_that_cannot_be_written_fails_the_run_and_the_rerun_keeps_the_rest() {
    let d = tmp("blocked");
    // A directory where the val group's file goes: its rename into place fails.
    let blocker = d.join("episodes-val-00000-00000.parquet");
    std::fs::create_dir_all(&blocker).unwrap();
    let args = fixture_args(&d);
    let o = run(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a blocked group must fail the run");
    assert!(
        err.contains("episodes-val-00000"),
        "the file is named: {err}"
    );
    assert!(
        !d.join("dataset.json").exists(),
        "no manifest for a failed run"
    );
    std::fs::remove_dir_all(&blocker).unwrap();
    let v = last_json(&ok(&args));
    assert_eq!(
        v["groups_written"].as_u64().unwrap() + v["groups_kept"].as_u64().unwrap(),
        4
    );
    assert!(v["groups_written"].as_u64().unwrap() >= 1, "{v}");
    let reference = reference();
    for f in [
        "dataset.json",
        "episodes-val-00000-00000.parquet",
        "episodes-train-00001-00000.parquet",
    ] {
        assert_eq!(
            std::fs::read(d.join(f)).unwrap(),
            std::fs::read(reference.join(f)).unwrap(),
            "{f} differs from the fixture's"
        );
    }
}
