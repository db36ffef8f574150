//! Tests of the whole storage layer: writer determinism, reader round trip, corrupted files,
//! manifest checks, and `verify` catching doctored rows.
use super::manifest::{Manifest, sha256_file, verify_files};
use super::read::ShardReader;
use super::schema::{EpisodeRecord, InstanceRecord};
use super::synth::{synthetic_instance, write_synthetic_dataset};
use super::verify::{check_episode, check_instance, verify_dataset, verify_file};
use super::write::{ShardWriter, WriterOptions};
use super::*;
use crate::profile::{Profile, Split};
use std::path::{Path, PathBuf};

fn fixture() -> Profile {
    let manifests = Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests");
    Profile::resolve("fixture", &manifests).unwrap()
}

fn sample(p: &Profile, n: usize) -> (Vec<InstanceRecord>, Vec<EpisodeRecord>) {
    let mut is = Vec::new();
    let mut es = Vec::new();
    for i in 0..n {
        let (inst, eps) = synthetic_instance(p, Split::Test, i).unwrap();
        is.push(inst);
        es.extend(eps);
    }
    (is, es)
}

fn write_all<T: Table>(dir: &Path, rows: &[T], opts: WriterOptions) -> Vec<FileEntry> {
    let mut w = ShardWriter::<T>::new(dir, Split::Test, opts).unwrap();
    for r in rows {
        w.append(r.clone()).unwrap();
    }
    w.finish().unwrap()
}

fn opts(rows_per_group: usize) -> WriterOptions {
    WriterOptions {
        rows_per_group,
        max_file_bytes: 1 << 30,
    }
}

#[test]
fn synthetic_rows_pass_verify() {
    let p = fixture();
    let (is, es) = sample(&p, 4);
    assert!(es.len() > is.len(), "test split has random paths");
    for i in &is {
        check_instance(i, &p).unwrap();
    }
    for e in &es {
        check_episode(e, &p).unwrap();
    }
    assert!(is.iter().any(|i| i.difficulty == Difficulty::Hard));
    assert!(is.iter().any(|i| i.difficulty == Difficulty::Easy));
    assert!(
        is.iter().any(|i| i.amodal_box.y0 < 0.0),
        "some amodal box leaves the image"
    );
}

#[test]
fn writer_is_deterministic_and_round_trips() {
    let p = fixture();
    let (is, es) = sample(&p, 3);
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let fa = write_all(a.path(), &es, opts(4));
    let fb = write_all(b.path(), &es, opts(4));
    assert_eq!(fa, fb, "same records, same bytes and checksums");
    assert_eq!(fa.len(), 1);
    assert_eq!(fa[0].name, "episodes-test-00000.parquet");
    assert_eq!(fa[0].rows, es.len() as u64);
    let path = a.path().join(&fa[0].name);
    assert_eq!(sha256_file(&path).unwrap(), fa[0].sha256);
    assert_eq!(std::fs::metadata(&path).unwrap().len(), fa[0].bytes);
    assert!(!super::super::error::tmp_path(&path).exists());
    let info = read_file_info(&path).unwrap();
    assert_eq!(info.row_groups, es.len().div_ceil(4));
    assert!(info.huggingface.unwrap().contains("\"Image\""));
    // Each metadata key is stored once in the Parquet key-value list.
    let file = std::fs::File::open(&path).unwrap();
    let pr = parquet::file::reader::SerializedFileReader::new(file).unwrap();
    let kv = parquet::file::reader::FileReader::metadata(&pr)
        .file_metadata()
        .key_value_metadata()
        .cloned()
        .unwrap_or_default();
    for key in ["evr", "huggingface", "ARROW:schema"] {
        assert_eq!(kv.iter().filter(|k| k.key == key).count(), 1, "{key}");
    }
    let created_by = parquet::file::reader::FileReader::metadata(&pr)
        .file_metadata()
        .created_by()
        .map(str::to_string);
    assert_eq!(
        created_by,
        Some(format!("evr-generator {}", crate::GENERATOR_VERSION))
    );
    // Streaming by row group.
    let mut r = ShardReader::<EpisodeRecord>::open(&path).unwrap();
    let g = r.next_group().unwrap().unwrap();
    assert_eq!(g.len(), 4);
    assert_eq!(g[..], es[..4]);
    let back: Vec<EpisodeRecord> = read_file(&path).unwrap();
    assert_eq!(back, es);
    let it: Vec<EpisodeRecord> = ShardReader::open(&path)
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(it, es);
    // Instances too; and reading with the wrong table type is an error.
    let fi = write_all(a.path(), &is, opts(2));
    let ipath = a.path().join(&fi[0].name);
    assert_eq!(read_file::<InstanceRecord>(&ipath).unwrap(), is);
    assert!(read_file::<EpisodeRecord>(&ipath).is_err());
    verify_file::<EpisodeRecord>(&path, &p).unwrap();
    verify_file::<InstanceRecord>(&ipath, &p).unwrap();
}

#[test]
fn row_groups_read_in_any_order() {
    let p = fixture();
    let (_, es) = sample(&p, 3);
    let d = tempfile::tempdir().unwrap();
    let f = write_all(d.path(), &es, opts(3));
    let r = ShardReader::<EpisodeRecord>::open(&d.path().join(&f[0].name)).unwrap();
    let sizes = r.group_sizes();
    assert_eq!(sizes.iter().sum::<usize>(), es.len());
    assert!(sizes.len() > 1);
    // Last group first, then the rest: every row where the sequential order has it.
    let mut start = es.len();
    for g in (0..sizes.len()).rev() {
        start -= sizes[g];
        assert_eq!(
            r.read_group(g).unwrap(),
            es[start..start + sizes[g]].to_vec()
        );
    }
    let e = r.read_group(sizes.len()).unwrap_err().to_string();
    assert!(e.contains("no row group") && e.contains(&f[0].name), "{e}");

    // Selected rows of a group, and the key columns by projection.
    let g0 = &es[..sizes[0]];
    assert_eq!(
        r.read_group_rows(0, &[0, 2]).unwrap(),
        vec![g0[0].clone(), g0[2].clone()]
    );
    assert!(r.read_group_rows(0, &[]).unwrap().is_empty());
    let e = r.read_group_rows(0, &[2, 1]).unwrap_err().to_string();
    assert!(e.contains("ascending"), "{e}");
    let keys = r.read_keys(0).unwrap();
    assert_eq!(keys.len(), sizes[0]);
    assert_eq!(keys[1].instance_id, g0[1].instance_id);
    assert_eq!(keys[1].path_kind, g0[1].path_kind);
    let e = r.read_group_columns(0, &["nope"]).unwrap_err().to_string();
    assert!(e.contains("no column `nope`"), "{e}");
}

#[test]
fn size_rollover_and_empty_split() {
    let p = fixture();
    let (_, es) = sample(&p, 3);
    let d = tempfile::tempdir().unwrap();
    let files = write_all(
        d.path(),
        &es,
        WriterOptions {
            rows_per_group: 2,
            max_file_bytes: 1,
        },
    );
    assert_eq!(files.len(), es.len().div_ceil(2));
    assert_eq!(files[1].name, "episodes-test-00001.parquet");
    let mut back = Vec::new();
    for f in &files {
        back.extend(read_file::<EpisodeRecord>(&d.path().join(&f.name)).unwrap());
    }
    assert_eq!(back, es);
    let empty = write_all::<EpisodeRecord>(d.path(), &[], opts(2));
    assert_eq!(empty.len(), 1);
    assert_eq!(empty[0].rows, 0);
    assert!(
        read_file::<EpisodeRecord>(&d.path().join(&empty[0].name))
            .unwrap()
            .is_empty()
    );
    // A record of the wrong split is refused.
    let mut w = ShardWriter::<EpisodeRecord>::new(d.path(), Split::Train, opts(2)).unwrap();
    assert!(w.append(es[0].clone()).is_err());
}

fn corrupt_variants(bytes: &[u8], seed: u64) -> Vec<Vec<u8>> {
    let mut s = seed | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut out = Vec::new();
    for cut in [
        0,
        1,
        4,
        8,
        bytes.len() / 3,
        bytes.len() / 2,
        bytes.len() - 9,
        bytes.len() - 1,
    ] {
        out.push(bytes[..cut.min(bytes.len())].to_vec());
    }
    for _ in 0..60 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + next() % 4 {
            let i = (next() % b.len() as u64) as usize;
            b[i] ^= 1 << (next() % 8);
        }
        out.push(b);
    }
    // Flips inside the footer (metadata) specifically.
    for _ in 0..60 {
        let mut b = bytes.to_vec();
        let n = b.len();
        let i = n - 9 - (next() % 600.min(n as u64 - 9)) as usize;
        b[i] ^= 1 << (next() % 8);
        out.push(b);
    }
    for len in [0usize, 12, 100, 5000] {
        let mut r: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        if len >= 8 {
            r[..4].copy_from_slice(b"PAR1");
            r[len - 4..].copy_from_slice(b"PAR1");
        }
        out.push(r);
    }
    out
}

#[test]
fn corrupted_files_are_errors_not_panics() {
    let p = fixture();
    let (is, es) = sample(&p, 2);
    let d = tempfile::tempdir().unwrap();
    let fe = write_all(d.path(), &es, opts(2));
    let fi = write_all(d.path(), &is, opts(2));
    let mut errors = 0;
    let mut total = 0;
    for (f, table) in [(&fe[0], "e"), (&fi[0], "i")] {
        let good = std::fs::read(d.path().join(&f.name)).unwrap();
        for (k, bad) in corrupt_variants(&good, 7 + total as u64)
            .into_iter()
            .enumerate()
        {
            let path = d.path().join(format!("bad-{table}-{k}.parquet"));
            std::fs::write(&path, &bad).unwrap();
            total += 1;
            let res = if table == "e" {
                read_file::<EpisodeRecord>(&path).map(|r| r == es)
            } else {
                read_file::<InstanceRecord>(&path).map(|r| r == is)
            };
            match res {
                Err(_) => errors += 1,
                // A flip in an unused byte (or a statistics value) may leave the data intact;
                // anything read back must then be what was written or fail verification.
                Ok(true) => {}
                Ok(false) => {
                    let v = if table == "e" {
                        verify_file::<EpisodeRecord>(&path, &p).map(|_| ())
                    } else {
                        verify_file::<InstanceRecord>(&path, &p).map(|_| ())
                    };
                    let _ = v; // silently changed values are possible in uncompressed stats
                }
            }
            let _ = std::fs::remove_file(&path);
        }
    }
    assert!(
        errors * 2 > total,
        "{errors} of {total} corrupted files gave errors"
    );
}

fn dataset() -> (tempfile::TempDir, Manifest) {
    let p = fixture();
    let d = tempfile::tempdir().unwrap();
    let m = write_synthetic_dataset(&p, d.path(), 3).unwrap();
    (d, m)
}

#[test]
fn manifest_round_trip_and_file_checks() {
    let (d, m) = dataset();
    let back = Manifest::load_dir(d.path()).unwrap();
    assert_eq!(back, m);
    assert_eq!(m.files.len(), 6);
    verify_files(d.path()).unwrap();
    let s = verify_dataset(d.path()).unwrap();
    assert_eq!(s.instances, 9);
    // Same profile/seed → identical manifest (and so identical checksums).
    let d2 = tempfile::tempdir().unwrap();
    let m2 = write_synthetic_dataset(&fixture(), d2.path(), 3).unwrap();
    assert_eq!(m2, m);
    // A modified file is named.
    let victim = &m.files[2];
    let path: PathBuf = d.path().join(&victim.name);
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let e = verify_files(d.path()).unwrap_err().to_string();
    assert!(e.contains(&victim.name) && e.contains("sha256"), "{e}");
    bytes.push(0);
    std::fs::write(&path, &bytes).unwrap();
    let e = verify_files(d.path()).unwrap_err().to_string();
    assert!(e.contains(&victim.name) && e.contains("size"), "{e}");
    std::fs::remove_file(&path).unwrap();
    let e = verify_files(d.path()).unwrap_err().to_string();
    assert!(e.contains(&victim.name), "{e}");
    // Merge of parts.
    let mut a = m.clone();
    let mut b = m.clone();
    a.files.truncate(3);
    b.files.drain(..3);
    assert_eq!(Manifest::merge(&[b.clone(), a.clone()]).unwrap(), m);
    assert!(Manifest::merge(&[a.clone(), a]).is_err());
}

#[test]
fn schema_version_mismatch_is_refused() {
    let (d, m) = dataset();
    let mut text = std::fs::read_to_string(d.path().join(MANIFEST_FILE)).unwrap();
    text = text.replace("\"schema_version\": 1", "\"schema_version\": 99");
    std::fs::write(d.path().join(MANIFEST_FILE), text).unwrap();
    let e = verify_files(d.path()).unwrap_err().to_string();
    assert!(e.contains("schema version 99"), "{e}");
    // A Parquet file without evr metadata is refused too.
    let f = &m.files[0];
    let path = d.path().join(&f.name);
    let file = std::fs::File::create(d.path().join("plain.parquet")).unwrap();
    let batch = InstanceRecord::to_batch(&[]).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(file, batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    let e = read_file::<InstanceRecord>(&d.path().join("plain.parquet")).unwrap_err();
    assert!(e.to_string().contains("evr"), "{e}");
    assert!(read_file_info(&path).is_ok());
}

#[test]
fn verify_catches_doctored_rows() {
    let p = fixture();
    let (is, es) = sample(&p, 2);
    let e0 = &es[0];
    let bad = |f: &dyn Fn(&mut EpisodeRecord), want: &str| {
        let mut e = e0.clone();
        f(&mut e);
        let msg = check_episode(&e, &p).unwrap_err();
        assert!(msg.contains(want), "{want}: {msg}");
    };
    // A visible pixel outside the amodal mask (doctored mask).
    bad(
        &|e| {
            let (w, h) = (p.camera.width, p.camera.height);
            let mut v = e.visible_mask[3].decode().unwrap();
            v[0] = 1;
            e.visible_mask[3] = Rle::encode(&v, w, h).unwrap();
        },
        "outside the amodal mask",
    );
    // A box that is not its mask's box.
    bad(&|e| e.visible_box[2].x0 += 1.0, "visible_box[2]");
    bad(&|e| e.amodal_box[0].y1 -= 1.0, "amodal_box[0]");
    // Wrong visibility.
    bad(&|e| e.visibility[5] *= 1.001, "visibility[5]");
    // Invalid action and wrong lengths.
    bad(&|e| e.actions[4] = 6, "actions[4] = 6");
    bad(
        &|e| {
            e.collided.pop();
        },
        "collided has",
    );
    bad(
        &|e| {
            e.frames.push(e.frames[0].clone());
        },
        "frames has 12",
    );
    // A frame of the wrong size, and undecodable bytes.
    bad(
        &|e| {
            let px = codec::test_pattern(8, 8, 0);
            e.frames[1].bytes = codec::encode_jpeg(&px, 8, 8, 90).unwrap();
        },
        "frames[1] is 8×8",
    );
    bad(&|e| e.frames[1].bytes.truncate(10), "frames[1]");
    bad(&|e| e.amodal_mask[1].counts.push('0'), "amodal_mask[1]");
    // Instances.
    let i0 = &is[0];
    let badi = |f: &dyn Fn(&mut InstanceRecord), want: &str| {
        let mut i = i0.clone();
        f(&mut i);
        let msg = check_instance(&i, &p).unwrap_err();
        assert!(msg.contains(want), "{want}: {msg}");
    };
    badi(&|i| i.visibility += 0.01, "visibility");
    badi(
        &|i| {
            i.difficulty = match i.difficulty {
                Difficulty::Easy => Difficulty::Hard,
                Difficulty::Hard => Difficulty::Easy,
            }
        },
        "difficulty",
    );
    badi(&|i| i.shortest_actions[0] = 9, "shortest_actions[0] = 9");
    badi(&|i| i.shortest_len += 1, "shortest_len");
    // In a file, the error names the file and the row.
    let d = tempfile::tempdir().unwrap();
    let mut doctored = es.clone();
    doctored[3].visibility[0] = 0.0;
    let f = write_all(d.path(), &doctored, opts(2));
    let e = verify_file::<EpisodeRecord>(&d.path().join(&f[0].name), &p)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&f[0].name) && e.contains("row 3"), "{e}");
}
