//! End-to-end perception tests on the fixture dataset (generated once per test binary): the
//! loader's order and batches, named errors on broken shards, a tiny model overfitting a few
//! real episodes, SIGKILL + `--resume` ending bit-identical to an uninterrupted run,
//! `evr predict` writing a predictions table that reads back, and two training runs side by
//! side ending at the bytes of the same runs one after the other.
use evr_core::categories::Category;
use evr_core::mask::Mask;
use evr_core::profile::Split;
use evr_core::queue::{Node, run_graph};
use evr_core::shards::{PredictionRecord, read_file};
use evr_trainer::data::{EpisodeIndex, Loader, LoaderConfig, Paths, View};
use evr_trainer::model::config::ModelConfig;
use evr_trainer::predict::{PredictOptions, PredictReport, predict};
use std::path::Path;

mod common;
use common::*;

fn model_cfg() -> ModelConfig {
    ModelConfig::load(Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE_MODEL)).unwrap()
}

fn loader(dir: &Path, split: Split, view: View, shuffle: bool, seed: u64, batch: usize) -> Loader {
    let cfg = model_cfg();
    let index = EpisodeIndex::open(dir, split, view).unwrap();
    let lc = if shuffle {
        LoaderConfig::training(&cfg, batch, 2, seed)
    } else {
        LoaderConfig::evaluation(&cfg, batch, 2)
    };
    // Small windows, so the fixture's few row groups still mix across windows.
    Loader::new(
        index,
        LoaderConfig {
            window_groups: 2,
            ..lc
        },
    )
    .unwrap()
}

#[test]
fn loader_order_is_seeded_and_batches_are_the_episodes() {
    let d = fixture();
    let l = loader(d, Split::Train, View::of(Paths::Shortest), true, 7, 4);
    let n = l.index().episodes.len();
    assert_eq!(n, 8, "one shortest episode per fixture train instance");
    let (e0, e1) = (l.order(0), l.order(1));
    let mut sorted = e0.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "a permutation");
    assert_ne!(e0, e1, "epochs differ");
    let again = loader(d, Split::Train, View::of(Paths::Shortest), true, 7, 4);
    assert_eq!(again.order(0), e0, "same seed, same order");
    let other = loader(d, Split::Train, View::of(Paths::Shortest), true, 8, 4);
    assert_ne!(other.order(0), e0, "another seed, another order");

    // Batches: shapes, targets from the instances, the same bytes on a second pass.
    let batches: Vec<_> = l.epoch(0, 0).map(Result::unwrap).collect();
    assert_eq!(batches.len(), 2);
    let b = &batches[0];
    assert_eq!(b.frames.shape(), [4, 11, 96, 120, 3]);
    assert_eq!(b.targets.mask.size(), [4, 14, 14]);
    for (i, m) in b.meta.iter().enumerate() {
        assert_eq!(m.episode, e0[i]);
        let inst = &l.index().instances[m.instance];
        let class = b.targets.class.int64_value(&[i as i64]);
        assert_eq!(Category::from_index(class as usize), Some(inst.category));
        assert_eq!(b.amodal_masks[i].width, 120 + 2 * 12);
    }
    // The second pass decodes into the buffers of dropped batches, which an epoch in another
    // order filled with other frames in between: every byte is written again.
    let kept: Vec<Vec<u8>> = batches.iter().map(|b| b.frames.bytes().to_vec()).collect();
    drop(batches);
    assert!(l.epoch(1, 0).map(Result::unwrap).count() == 2);
    let second: Vec<_> = l.epoch(0, 0).map(Result::unwrap).collect();
    assert!(second[0].frames.bytes() == kept[0].as_slice());
    drop(second);
    // A resumed epoch starts at its batch without reading the ones before.
    let from1: Vec<_> = l.epoch(0, 1).map(Result::unwrap).collect();
    assert_eq!(from1.len(), 1);
    assert!(from1[0].frames.bytes() == kept[1].as_slice());

    // Passive: frame 0 only; Passive*: frame 0 repeated T+1 times.
    let p = loader(d, Split::Val, View::of(Paths::Passive), false, 0, 8);
    let pb = p.epoch(0, 0).next().unwrap().unwrap();
    assert_eq!(pb.frames.shape(), [8, 1, 96, 120, 3]);
    let pf = pb.frames.to_tensor();
    let star = View {
        paths: Paths::Shortest,
        replicate_first: true,
    };
    let sb = loader(d, Split::Val, star, false, 0, 8)
        .epoch(0, 0)
        .next()
        .unwrap()
        .unwrap();
    assert_eq!(sb.frames.shape(), [8, 11, 96, 120, 3]);
    assert!(sb.frames.to_tensor().select(1, 10).equal(&pf.select(1, 0)));
    let full = loader(d, Split::Val, View::of(Paths::Shortest), false, 0, 8);
    let fb = full.epoch(0, 0).next().unwrap().unwrap();
    let ff = fb.frames.to_tensor();
    assert!(ff.select(1, 0).equal(&pf.select(1, 0)));
    assert!(!ff.select(1, 10).equal(&ff.select(1, 0)));
    // Random paths exist only in the fixture's test split.
    assert_eq!(
        loader(d, Split::Test, View::of(Paths::Random), false, 0, 8)
            .index()
            .episodes
            .len(),
        8
    );
    let e = EpisodeIndex::open(d, Split::Train, View::of(Paths::Random)).unwrap_err();
    assert!(e.to_string().contains("no random episodes"), "{e}");
}

#[test]
fn broken_shards_fail_with_the_file_named() {
    let d = tmp("broken");
    std::fs::create_dir_all(&d).unwrap();
    for e in std::fs::read_dir(fixture()).unwrap().flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), d.join(e.file_name())).unwrap();
        }
    }
    let name = "episodes-train-00000-00000.parquet";
    let path = d.join(name);
    let good = std::fs::read(&path).unwrap();

    // Bytes in the middle of the file overwritten (inside the frames column, which holds
    // nearly all of it) after the index checked the file: the batch that needs that row group
    // fails, naming it.
    let l = loader(&d, Split::Train, View::of(Paths::Shortest), false, 0, 16);
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    for b in &mut bad[mid..mid + 512] {
        *b ^= 0x5a;
    }
    std::fs::write(&path, &bad).unwrap();
    let err = l
        .epoch(0, 0)
        .find_map(|b| b.err())
        .expect("the corrupt group fails")
        .to_string();
    assert!(err.contains(name) && err.contains("row group"), "{err}");
    // Before: the index refuses the changed file by its sha256.
    let err = EpisodeIndex::open(&d, Split::Train, View::of(Paths::Shortest))
        .unwrap_err()
        .to_string();
    assert!(err.contains(name) && err.contains("sha256"), "{err}");

    // A missing shard fails when the index is built.
    std::fs::remove_file(&path).unwrap();
    let err = EpisodeIndex::open(&d, Split::Train, View::of(Paths::Shortest))
        .unwrap_err()
        .to_string();
    assert!(err.contains(name), "{err}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_tiny_model_overfits_real_episodes_and_predicts_them() {
    let out = tmp("overfit");
    let line = last_json(&ok(&train_args(
        fixture(),
        &out,
        &[
            "--train-instances",
            "4",
            "--val-instances",
            "4",
            "--epochs",
            "60",
        ],
    )));
    assert_eq!(line["finished"], true);
    assert_eq!(line["steps"], 60);
    let text = std::fs::read_to_string(out.join("metrics.jsonl")).unwrap();
    let losses: Vec<f64> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v["kind"] == "train")
        .map(|v| v["loss"].as_f64().unwrap())
        .collect();
    assert_eq!(losses.len(), 60);
    let first = losses[..3].iter().sum::<f64>() / 3.0;
    let last = losses[losses.len() - 3..].iter().sum::<f64>() / 3.0;
    assert!(
        last * 10.0 <= first,
        "loss {first:.3} → {last:.3}: not 10× lower"
    );
    assert!(out.join("curves.png").is_file());
    assert!(out.join("checkpoints/best.safetensors").is_file());
    // The assertions below are about the overfit weights: the last checkpoint. The best one is
    // chosen on 4 validation instances, and which epoch wins there depends on the CPU's
    // rounding (an AVX2-only CPU picked an early, unfit epoch).
    let last = out.join("checkpoints/last.safetensors");

    // Stage 3 starts from the stage-1 weights: its first loss is near where stage 1 ended.
    let ft = tmp("overfit-stage3");
    let line = last_json(&ok(&[
        "train",
        "--stage",
        "3",
        "--from",
        s(&last),
        "--paths",
        "shortest",
        "--data",
        s(fixture()),
        "--config",
        FIXTURE_MODEL,
        "--out",
        s(&ft),
        "--threads",
        threads(),
        "--seed",
        "3",
        "--train-instances",
        "4",
        "--val-instances",
        "4",
        "--epochs",
        "1",
    ]));
    assert_eq!(line["stage"], "Three");
    let first_ft: f64 = std::fs::read_to_string(ft.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|v| v["kind"] == "train")
        .and_then(|v| v["loss"].as_f64())
        .unwrap();
    assert!(
        first_ft * 3.0 < first,
        "stage 3 began at loss {first_ft:.3}, stage 1 at {first:.3}"
    );
    std::fs::remove_dir_all(&ft).ok();

    // Its predictions on the training instances: every class right, masks on the canvas.
    let pred = tmp("overfit-pred");
    let line = last_json(&ok(&[
        "predict",
        "--model",
        s(&last),
        "--data",
        s(fixture()),
        "--split",
        "train",
        "--paths",
        "shortest",
        "--instances",
        "4",
        "--out",
        s(&pred),
    ]));
    assert_eq!(line["episodes"], 4);
    assert_eq!(line["rows"], 4 * 11);
    // Every class is right in training mode (batch statistics: the last step's accuracy);
    // the prediction uses the running BatchNorm statistics of 60 batches of 4, and with them
    // one of the four flips on some CPUs (an AMD EPYC box here, before and after stage 0:
    // the same checkpoint bytes), so at least three of four — chance is 1 in 8 per instance.
    let final_acc = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .rfind(|v| v["kind"] == "train")
        .and_then(|v| v["train_acc"].as_f64());
    assert_eq!(final_acc, Some(1.0), "the last step's training accuracy");
    assert!(
        line["last_step"]["class_acc"].as_f64().unwrap() >= 0.75,
        "{line}"
    );
    assert!(
        line["last_step"]["box_iou"].as_f64().unwrap() > 0.5,
        "{line}"
    );
    let rows: Vec<PredictionRecord> =
        read_file(&pred.join("predictions-train-shortest-00000.parquet")).unwrap();
    assert_eq!(rows.len(), 44);
    assert_eq!(rows.iter().map(|r| r.step).max(), Some(10));
    for r in &rows {
        let m = Mask::from_rle(&r.amodal_mask).unwrap();
        assert_eq!((m.width, m.height), (144, 120));
        let total: f32 = r.class_probs.iter().sum();
        assert!((total - 1.0).abs() < 1e-4);
    }

    // Several views at once (as `evr reproduce` predicts its rows: `run_graph`, one thread
    // each) give the tables of one at a time, byte for byte; the replicated view shares its
    // backbone pass across the steps.
    let views = [
        (Paths::Shortest, false),
        (Paths::Shortest, true),
        (Paths::Passive, false),
    ];
    let jobs = |root: &Path| -> Vec<PredictOptions> {
        views
            .iter()
            .map(|&(paths, replicate_first)| PredictOptions {
                model: last.clone(),
                data: fixture().to_path_buf(),
                split: Split::Train,
                paths,
                replicate_first,
                out: root.join(format!("{}-{replicate_first}", paths.name())),
                device: Default::default(),
                precision: Default::default(),
                threads: 1,
                batch: 3,
                instances: Some(4),
                oracle_depth: false,
            })
            .collect()
    };
    let predict_all = |jobs: Vec<PredictOptions>, workers: usize| {
        let nodes: Vec<Node<PredictOptions>> = jobs
            .into_iter()
            .map(|item| Node {
                item,
                after: vec![],
            })
            .collect();
        run_graph(&nodes, workers, predict)
            .into_iter()
            .flatten()
            .collect::<evr_trainer::Result<Vec<PredictReport>>>()
    };
    let (one, many) = (tmp("pred-one"), tmp("pred-many"));
    let serial = predict_all(jobs(&one), 1).unwrap();
    let parallel = predict_all(jobs(&many), 2).unwrap();
    assert_eq!(serial.len(), 3);
    for (a, b) in serial.iter().zip(&parallel) {
        assert_eq!(a.rows, b.rows);
        for (fa, fb) in a.files.iter().zip(&b.files) {
            assert_eq!(fa.sha256, fb.sha256, "{}", fa.name);
        }
    }
    // The replicated view: every step of an episode sees frame 0 only, and its step 0 is the
    // plain view's step 0 (the same frame through the same weights).
    let read = |r: &evr_trainer::predict::PredictReport| -> Vec<PredictionRecord> {
        read_file(&r.out.join(&r.files[0].name)).unwrap()
    };
    let (plain, repl) = (read(&serial[0]), read(&serial[1]));
    assert_eq!(plain.len(), repl.len());
    for (p, q) in plain.iter().zip(&repl) {
        if p.step == 0 {
            assert_eq!(p.class_probs, q.class_probs);
            assert_eq!(p.amodal_mask, q.amodal_mask);
        }
    }
    // A bad job fails the batch with its error.
    let mut bad = jobs(&many);
    bad[1].model = many.join("no-such-model");
    assert!(predict_all(bad, 2).is_err());
    std::fs::remove_dir_all(&one).ok();
    std::fs::remove_dir_all(&many).ok();
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&pred).ok();
}

#[test]
fn sigkill_and_resume_end_bit_identical() {
    let extra = [
        "--train-instances",
        "8",
        "--val-instances",
        "2",
        "--epochs",
        "3",
        "--checkpoint-every",
        "1",
    ];
    let reference = tmp("resume-ref");
    ok(&train_args(fixture(), &reference, &extra));

    let run = tmp("resume-killed");
    // Kill once a few steps are in the log (mid-epoch-2 at the latest).
    kill_resume_and_compare(&train_args(fixture(), &run, &extra), &run, &reference);
    // A second start into the same directory is refused, not overwritten.
    let o = evr()
        .args(train_args(fixture(), &run, &extra))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    std::fs::remove_dir_all(&reference).ok();
    std::fs::remove_dir_all(&run).ok();
}

#[test]
fn early_stopping_ends_patience_epochs_after_the_best_and_keeps_it() {
    // The fixture config with patience 1 and room for 30 epochs: training ends at the first
    // epoch that does not beat the best validation score (which epoch that is depends on the
    // CPU's rounding; the invariants below do not).
    let cfg_path = edited_config(FIXTURE_MODEL, "patience.json", |c| {
        c["training"]["stage1"]["patience"] = serde_json::json!(1);
    });
    let out = tmp("patience");
    let args = with_config(
        train_args(
            fixture(),
            &out,
            &[
                "--train-instances",
                "4",
                "--val-instances",
                "4",
                "--epochs",
                "30",
            ],
        ),
        &cfg_path,
    );
    let line = last_json(&ok(&args));
    assert_eq!(line["finished"], true);
    assert_eq!(
        line["stopped_early"], true,
        "30 strictly better epochs: {line}"
    );
    let (epochs, best) = (
        line["epochs"].as_u64().unwrap(),
        line["best_epoch"].as_u64().unwrap(),
    );
    assert_eq!(epochs, best + 1, "{line}");
    // The val lines: one per epoch run, the last one not the best, the best one marked.
    let vals: Vec<serde_json::Value> = metric_lines(&out)
        .into_iter()
        .filter(|v| v["kind"] == "val")
        .collect();
    assert_eq!(vals.len() as u64, epochs);
    assert_eq!(vals[best as usize - 1]["best"], true);
    assert_eq!(vals.last().unwrap()["best"], false);
    let best_score = vals[best as usize - 1]["score"].as_f64().unwrap();
    assert!(
        vals.iter()
            .all(|v| v["score"].as_f64().unwrap() <= best_score)
    );
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_file(&cfg_path).ok();
}

/// `evr bench train --budget-gb`: the micro-batch the plan picks, run in a fresh process, peaks
/// within the budget it was given. The budget is set from a first measurement (micro-batch 1)
/// so that one episode fits and the whole batch of 4 is predicted not to.
#[test]
fn the_memory_plan_picks_a_micro_batch_that_fits_its_budget() {
    let data = fixture();
    let base = [
        "bench",
        "train",
        "--data",
        s(data),
        "--config",
        FIXTURE_MODEL,
        "--steps",
        "1",
        "--threads",
        threads(),
    ];
    let one = last_json(&ok(&[&base[..], &["--micro-batch", "1"]].concat()));
    assert_eq!(one["micro_batch"], 1);
    assert!(one["step_seconds"].as_f64().unwrap() > 0.0);
    let fixed = one["rss_before_bytes"].as_f64().unwrap();
    let peak1 = one["peak_rss_bytes"].as_f64().unwrap();
    assert!(peak1 > fixed, "a step needs memory: {one}");
    let budget = fixed + 2.5 * (peak1 - fixed);
    let gb = format!("{}", budget / 1e9);
    let r = last_json(&ok(&[&base[..], &["--budget-gb", &gb]].concat()));
    let plan = &r["plan"];
    let m = plan["micro_batch"].as_u64().expect("one episode fits");
    assert!((1..4).contains(&m), "{plan}");
    assert_eq!(plan["verified"], true);
    let measured = plan["measured_peak_bytes"].as_f64().unwrap();
    assert!(
        measured <= budget,
        "micro-batch {m} peaked at {measured} > {budget}"
    );
    let chosen = r["measurements"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["micro_batch"] == m)
        .expect("the chosen micro-batch was measured");
    assert_eq!(chosen["peak_rss_bytes"].as_f64().unwrap(), measured);
}

/// `training.stage1.micro_batch` through the real training loop: with frozen BatchNorm, two
/// optimiser steps in micro-batches of 1 and of 3 (+1) log the losses of whole batches of 4 —
/// step 2's loss also checks that step 1's accumulated update was the whole batch's.
#[test]
fn training_in_micro_batches_takes_the_whole_batch_steps() {
    let data = fixture();
    let run = |name: &str, micro: Option<u64>| {
        let cfg = edited_config(FIXTURE_MODEL, &format!("{name}.json"), |c| {
            c["backbone"]["norm"] = "frozen_bn".into();
            if let Some(m) = micro {
                c["training"]["stage1"]["micro_batch"] = m.into();
            }
        });
        let out = tmp(name);
        ok(&with_config(
            train_args(data, &out, &["--stop-after", "2"]),
            &cfg,
        ));
        metric_lines(&out)
            .into_iter()
            .filter(|l| l["kind"] == "train")
            .map(|l| l["loss"].as_f64().unwrap())
            .collect::<Vec<f64>>()
    };
    let whole = run("micro-whole", None);
    assert_eq!(whole.len(), 2);
    for m in [1, 3] {
        let parts = run(&format!("micro-{m}"), Some(m));
        for (a, b) in whole.iter().zip(&parts) {
            assert!(
                (a - b).abs() <= 1e-4 * a.abs(),
                "micro-batch {m}: {parts:?} vs {whole:?}"
            );
        }
    }
}

/// `evr train --precision bf16` (autocast; on the CPU here, CUDA in use): the same run in bf16
/// logs the fp32 run's losses to bf16's precision, validates, and `run.json` records it.
#[test]
fn a_bf16_autocast_run_follows_the_fp32_run() {
    let data = fixture();
    let run = |name: &str, precision: &str| {
        let out = tmp(name);
        ok(&train_args(
            data,
            &out,
            &["--stop-after", "2", "--precision", precision],
        ));
        let opts: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(opts["precision"], precision);
        metric_lines(&out)
            .into_iter()
            .filter(|l| l["kind"] == "train")
            .map(|l| l["loss"].as_f64().unwrap())
            .collect::<Vec<f64>>()
    };
    let fp32 = run("precision-fp32", "fp32");
    let bf16 = run("precision-bf16", "bf16");
    assert_eq!(fp32.len(), 2);
    assert_ne!(fp32, bf16, "bf16 rounds differently");
    for (a, b) in fp32.iter().zip(&bf16) {
        assert!((a - b).abs() <= 0.05 * a.abs(), "{bf16:?} vs {fp32:?}");
    }
}

/// `evr train --stage 1 --from RUN` (SP from PP in `evr reproduce`) starts from that run's best
/// weights: one step later the warm run is far closer to them than a fresh run with the same
/// seed; `--from` with `--weights` is refused.
#[test]
fn a_stage_one_run_warm_started_from_another_starts_at_its_weights() {
    let few = ["--train-instances", "4", "--val-instances", "4"];
    let source = tmp("warm-source");
    // The source has its own seed, so a fresh run of the other seed starts elsewhere.
    let mut args = train_args(fixture(), &source, &[&few[..], &["--epochs", "1"]].concat());
    let at = args.iter().position(|a| *a == "--seed").unwrap() + 1;
    args[at] = "7";
    ok(&args);
    let (warm, cold) = (tmp("warm-run"), tmp("warm-cold"));
    let one_step = [&few[..], &["--stop-after", "1"]].concat();
    ok(&train_args(
        fixture(),
        &warm,
        &[&one_step[..], &["--from", s(&source)]].concat(),
    ));
    ok(&train_args(fixture(), &cold, &one_step));
    let weights = |p: &Path| -> std::collections::BTreeMap<String, tch::Tensor> {
        tch::Tensor::read_safetensors(p)
            .unwrap()
            .into_iter()
            .filter(|(k, _)| {
                k.starts_with("model.") && !k.contains("running_") && !k.contains("num_batches")
            })
            .collect()
    };
    let start = weights(&source.join("checkpoints/best.safetensors"));
    let dist = |run: &Path| {
        let w = weights(&run.join("checkpoints/last.safetensors"));
        assert_eq!(w.len(), start.len());
        w.iter()
            .map(|(k, t)| {
                (t - &start[k])
                    .square()
                    .sum(tch::Kind::Double)
                    .double_value(&[])
            })
            .sum::<f64>()
    };
    let (dw, dc) = (dist(&warm), dist(&cold));
    assert!(dw < 0.05 * dc, "warm {dw} vs cold {dc}");
    let both = tmp("warm-both");
    let best = source.join("checkpoints/best.safetensors");
    let o = run(&train_args(
        fixture(),
        &both,
        &["--from", s(&source), "--weights", s(&best)],
    ));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("--from with --weights"),
        "{e}"
    );
    for d in [source, warm, cold, both] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// Two stage-1 runs side by side on one thread each, as `evr reproduce` runs its jobs on a
/// CPU (`evr_core::queue::run_graph`), end at the checkpoints of the same runs one after the
/// other: a job's numbers depend on its own thread count, not on the job beside it.
#[test]
fn training_runs_side_by_side_end_at_the_bytes_of_runs_one_after_the_other() {
    use evr_trainer::train::{Stage, TrainOptions, train};
    let root = tmp("side-by-side");
    let run = |tag: &str, seed: u64| root.join(format!("{tag}-{seed}"));
    let nodes = |tag: &str| -> Vec<Node<TrainOptions>> {
        [3, 4]
            .map(|seed| Node {
                item: TrainOptions {
                    stage: Stage::One,
                    paths: Paths::Shortest,
                    data: fixture().to_path_buf(),
                    val_data: fixture().to_path_buf(),
                    config: FIXTURE_MODEL.into(),
                    out: run(tag, seed),
                    from: None,
                    weights: None,
                    device: Default::default(),
                    precision: Default::default(),
                    threads: 1,
                    seed,
                    epochs: Some(1),
                    train_instances: Some(6),
                    val_instances: Some(2),
                    checkpoint_every: 25,
                    stop_after: None,
                    no_c4_cache: false,
                },
                after: vec![],
            })
            .into()
    };
    for (tag, workers) in [("serial", 1), ("parallel", 2)] {
        // Each run sets its own thread's libtorch thread count (`threads: 1`).
        let done = run_graph(&nodes(tag), workers, |o| train(o, false));
        assert!(
            done.iter().all(|r| matches!(r, Some(Ok(_)))),
            "{tag}: {done:?}"
        );
    }
    for seed in [3, 4] {
        for f in [
            "checkpoints/last.safetensors",
            "checkpoints/best.safetensors",
        ] {
            let a = std::fs::read(run("serial", seed).join(f)).unwrap();
            let b = std::fs::read(run("parallel", seed).join(f)).unwrap();
            assert!(a == b, "seed {seed}: {f} differs side by side");
        }
    }
    std::fs::remove_dir_all(&root).ok();
}
