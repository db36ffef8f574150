//! End-to-end policy tests on the fixture dataset: the live environment replays stored episodes
//! byte for byte, stage 2's updates change the policy (against a frozen one) and it resumes
//! exactly after SIGKILL, and a rollout passes `evr verify`, loads through the perception
//! loader, restarts without redoing work, and feeds stage 3.
mod common;
use common::*;
use evr_core::actions::Action;
use evr_core::profile::Split;
use evr_core::shards::{EpisodeRecord, InstanceRecord, Manifest, PathKind, codec, read_file};
use evr_generator::render::RendererOptions;
use evr_trainer::data::{EpisodeIndex, Loader, LoaderConfig, Paths, View, read_instances};
use evr_trainer::model::TemporalMaskRcnn;
use evr_trainer::model::config::ModelConfig;
use evr_trainer::policy::config::PolicyConfig;
use evr_trainer::policy::env::{EnvOptions, VecEnv};
use evr_trainer::policy::{Chooser, Played, play};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use tch::{Device, nn};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn env_for(data: &Path, workers: usize) -> VecEnv {
    let cfg = ModelConfig::load(repo(FIXTURE_MODEL)).unwrap();
    let vs = nn::VarStore::new(Device::Cpu);
    TemporalMaskRcnn::new(&vs, &cfg).unwrap();
    env_with(data, workers, &vs, &cfg)
}

/// An environment around the perception weights of `vs`.
fn env_with(data: &Path, workers: usize, vs: &nn::VarStore, cfg: &ModelConfig) -> VecEnv {
    let profile = Manifest::load_dir(data).unwrap().profile;
    let pcfg = PolicyConfig::load(repo(FIXTURE_POLICY)).unwrap();
    VecEnv::new(
        EnvOptions {
            profile,
            workers,
            renderer: RendererOptions::default(),
            device: Device::Cpu,
            precision: Default::default(),
            policy_input: pcfg.input,
            reward: pcfg.reward,
        },
        vs,
        cfg,
    )
    .unwrap()
}

/// Plays fixed paths through `env` (no policy).
fn replay(env: &mut VecEnv, insts: &[InstanceRecord], paths: &[Vec<Action>]) -> Played {
    play(env, None, insts, Chooser::Given(paths), false, Device::Cpu).unwrap()
}

#[test]
fn the_environment_replays_stored_shortest_paths_byte_for_byte() {
    let data = fixture();
    let m = Manifest::load_dir(data).unwrap();
    let (_, instances) = read_instances(data, Split::Train).unwrap();
    let mut stored: Vec<EpisodeRecord> = Vec::new();
    for f in m.files_of(evr_core::shards::TableKind::Episodes, Split::Train) {
        stored.extend(read_file::<EpisodeRecord>(&data.join(&f.name)).unwrap());
    }
    let insts: Vec<_> = instances.iter().take(5).cloned().collect();
    let recs: Vec<&EpisodeRecord> = insts
        .iter()
        .map(|i| {
            stored
                .iter()
                .find(|e| e.instance_id == i.instance_id && e.path_kind == PathKind::Shortest)
                .unwrap()
        })
        .collect();
    let sh = &m.profile.shards;
    let (w, h) = (m.profile.camera.width, m.profile.camera.height);
    let encode =
        |rgb: &[u8]| codec::encode_rgb(rgb, w, h, sh.image_format, sh.jpeg_quality).unwrap();
    // Two workers: episodes spread over two render devices give the same frames.
    let mut env = env_for(data, 2);
    let obs = env.reset(&insts).unwrap();
    assert_eq!(obs.policy_input.size(), [5, 7, 80, 96]);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(env.poses()[i], r.poses[0]);
        assert!(
            encode(&env.frames()[i]) == r.frames[0].bytes,
            "frame 0 of {}",
            r.episode_id
        );
    }
    let mut rewards = vec![0.0; insts.len()];
    let mut last = obs.scores.clone();
    for t in 0..env.steps() {
        let actions: Vec<Action> = recs
            .iter()
            .map(|r| Action::from_index(r.actions[t]).unwrap())
            .collect();
        let out = env.step(&actions).unwrap();
        for (i, r) in recs.iter().enumerate() {
            assert_eq!(
                env.poses()[i],
                r.poses[t + 1],
                "{} step {}",
                r.episode_id,
                t + 1
            );
            assert_eq!(out.collided[i], r.collided[t]);
            assert!(
                encode(&env.frames()[i]) == r.frames[t + 1].bytes,
                "{} frame {}",
                r.episode_id,
                t + 1
            );
            // The shaped reward is the change of r_t.
            let want = out.obs.scores[i].reward - last[i].reward;
            assert!((out.reward[i] - want).abs() < 1e-12);
            rewards[i] += out.reward[i];
        }
        last = out.obs.scores;
    }
    assert!(
        env.step(&[Action::Forward; 5]).is_err(),
        "T steps end the episode"
    );
    // The stored shortest path through `play` gives the same poses and rewards.
    let paths: Vec<Vec<Action>> = recs
        .iter()
        .map(|r| {
            r.actions
                .iter()
                .map(|&a| Action::from_index(a).unwrap())
                .collect()
        })
        .collect();
    let played = replay(&mut env, &insts, &paths);
    for (a, b) in played.episode_rewards().iter().zip(&rewards) {
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn the_scores_do_not_depend_on_how_episodes_are_split_over_workers() {
    // One worker perceives the whole vector on the calling thread; three perceive blocks of
    // 1, 2 and 2 episodes on their own threads with one libtorch thread each. The calling
    // thread runs at one thread too (the process's count, which tests running beside this one
    // change, gave other low bits). Bit-identity across splits still depends on the CPU:
    // oneDNN picks kernels by batch size, and under ONEDNN_MAX_CPU_ISA=AVX2 the 5-episode batch
    // and the 1/2/2 blocks differed in 4 of 270 numbers by ≤ 9e-7. So the scores must agree to
    // float rounding, which an episode perceived with another's frames or state cannot.
    assert!(evr_trainer::device::single_threaded_ops_here());
    let data = fixture();
    let (_, instances) = read_instances(data, Split::Train).unwrap();
    let insts: Vec<_> = instances.iter().take(5).cloned().collect();
    let cfg = ModelConfig::load(repo(FIXTURE_MODEL)).unwrap();
    let vs = nn::VarStore::new(Device::Cpu);
    TemporalMaskRcnn::new(&vs, &cfg).unwrap();
    let paths: Vec<Vec<Action>> = (0..insts.len())
        .map(|i| {
            (0..20)
                .map(|t| Action::ALL[(i + t) % Action::COUNT])
                .collect()
        })
        .collect();
    let run = |workers: usize| {
        let played = replay(&mut env_with(data, workers, &vs, &cfg), &insts, &paths);
        (played.scores, played.rewards)
    };
    let (one, three) = (run(1), run(3));
    assert!(
        one.0
            .iter()
            .flatten()
            .any(|s| s.mask_iou > 0.0 || s.box_iou > 0.0)
    );
    let (s1, s3) = (&one.0, &three.0);
    assert_eq!(s1.len(), s3.len());
    for (e, (a, b)) in s1.iter().zip(s3).enumerate() {
        assert_eq!(a.len(), b.len());
        for (t, (x, y)) in a.iter().zip(b).enumerate() {
            // A mask IoU may move by a pixel whose probability sits at the threshold.
            let close = x.correct == y.correct
                && (x.box_iou - y.box_iou).abs() <= 1e-4
                && (x.mask_iou - y.mask_iou).abs() <= 0.01
                && (x.reward - y.reward).abs() <= 0.25;
            assert!(close, "episode {e} step {t}: {x:?} vs {y:?}");
        }
    }
    for (a, b) in one.1.iter().flatten().zip(three.1.iter().flatten()) {
        assert!((a - b).abs() <= 0.25, "rewards {a} vs {b}");
    }
    assert_eq!(one.1.len(), three.1.len());
}

/// A tiny stage-1 perception on the fixture (shared by the policy tests).
fn perception() -> &'static Path {
    static R: OnceLock<PathBuf> = OnceLock::new();
    R.get_or_init(|| {
        let out = tmp("perception");
        ok(&train_args(fixture(), &out, &["--epochs", "2"]));
        out
    })
}

fn stage2_args<'a>(out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "train",
        "--stage",
        "2",
        "--perception",
        s(perception()),
        "--data",
        s(fixture()),
        "--config",
        FIXTURE_POLICY,
        "--out",
        s(out),
        "--threads",
        threads(),
        "--workers",
        "2",
        "--seed",
        "5",
    ];
    v.extend_from_slice(extra);
    v
}

#[test]
fn stage_two_updates_change_the_policy_and_resume_exactly_after_sigkill() {
    let reference = tmp("stage2-ref");
    let line = last_json(&ok(&stage2_args(&reference, &[])));
    assert_eq!(line["stage"], 2);
    assert_eq!(line["finished"], true);
    for k in [
        "val_reward",
        "val_reward_random",
        "val_reward_shortest",
        "seconds",
    ] {
        assert!(line[k].as_f64().is_some_and(f64::is_finite), "{k}: {line}");
    }
    assert!(reference.join("curves.png").is_file());
    // The updates change the policy: against the same run with the policy frozen at its
    // initialisation (lr 1e-12; same seed, so the same initial weights and sampling stream),
    // update 1 samples the same episodes and the later ones do not. Whether 30 updates *raise*
    // the fixture's sampled reward depends on the CPU's rounding (under SSE4.1 at one thread the
    // learned policy ended 0.2 below the frozen one; natively +0.5 to +1.9), so it is not
    // asserted here; `reinforce::tests::an_update_raises_the_probability_of_actions_with_
    // positive_advantage` checks the update's direction on the real net and optimiser.
    let rewards = |dir: &Path| -> Vec<f64> {
        metric_lines(dir)
            .iter()
            .filter(|v| v["kind"] == "policy_train")
            .map(|v| v["reward"].as_f64().unwrap())
            .collect()
    };
    let frozen_cfg = edited_config(FIXTURE_POLICY, "stage2-frozen.json", |c| {
        c["training"]["lr"] = serde_json::json!(1e-12);
    });
    let frozen = tmp("stage2-frozen");
    let args = with_config(stage2_args(&frozen, &[]), &frozen_cfg);
    ok(&args);
    let (learning, fixed) = (rewards(&reference), rewards(&frozen));
    assert_eq!(learning.len(), fixed.len());
    assert_eq!(learning[0], fixed[0], "update 1 samples the same episodes");
    assert!(
        learning[1..] != fixed[1..],
        "the updates did not change the sampled episodes:\n{learning:?}"
    );
    assert!(learning.iter().chain(&fixed).all(|r| r.is_finite()));
    std::fs::remove_dir_all(&frozen).ok();
    std::fs::remove_file(&frozen_cfg).ok();

    let run = tmp("stage2-killed");
    kill_resume_and_compare(
        &stage2_args(&run, &["--checkpoint-every", "1"]),
        &run,
        &reference,
    );
    std::fs::remove_dir_all(&run).ok();
}

fn policy_run() -> &'static Path {
    static R: OnceLock<PathBuf> = OnceLock::new();
    R.get_or_init(|| {
        let out = tmp("policy");
        ok(&stage2_args(&out, &["--updates", "3"]));
        out
    })
}

#[test]
fn rollouts_verify_load_restart_and_feed_stage_three() {
    let roll = |split: &str, out: &Path| {
        last_json(&ok(&[
            "rollout",
            "--policy",
            s(policy_run()),
            "--data",
            s(fixture()),
            "--split",
            split,
            "--out",
            s(out),
            "--workers",
            "2",
        ]))
    };
    let val = tmp("rollout-val");
    let r = roll("val", &val);
    assert_eq!(r["episodes"], 8);
    assert_eq!(r["chunks_written"], 1);
    ok(&["verify", s(&val)]);
    let m = Manifest::load_dir(&val).unwrap();
    let info = m.rollout.as_ref().expect("rollout info in the manifest");
    assert_eq!(info.actions, "greedy");
    assert_eq!(info.policy_sha256.len(), 64);
    // The perception loader reads it as active paths, T + 1 frames each.
    let cfg = ModelConfig::load(repo(FIXTURE_MODEL)).unwrap();
    let index = EpisodeIndex::open(&val, Split::Val, View::of(Paths::Active)).unwrap();
    assert_eq!(index.episodes.len(), 8);
    let loader = Loader::new(index, LoaderConfig::evaluation(&cfg, 4, 2)).unwrap();
    let b = loader.epoch(0, 0).next().unwrap().unwrap();
    assert_eq!(b.frames.shape()[1], 11);
    // Deterministic and resumable: a second run keeps the chunk, bytes unchanged.
    let name = "episodes-val-active-0000-00000.parquet";
    let before = std::fs::read(val.join(name)).unwrap();
    let again = roll("val", &val);
    assert_eq!(again["chunks_kept"], 1);
    assert_eq!(again["chunks_written"], 0);
    assert!(std::fs::read(val.join(name)).unwrap() == before);
    // A fresh rollout elsewhere writes the same bytes.
    let other = tmp("rollout-val-2");
    roll("val", &other);
    assert!(std::fs::read(other.join(name)).unwrap() == before);

    // Stage 3 fine-tunes the stage-1 model on the active paths.
    let train = tmp("rollout-train");
    roll("train", &train);
    let s3 = tmp("stage3");
    let line = last_json(&ok(&[
        "train",
        "--stage",
        "3",
        "--from",
        s(perception()),
        "--paths",
        "active",
        "--data",
        s(&train),
        "--val-data",
        s(&val),
        "--config",
        FIXTURE_MODEL,
        "--out",
        s(&s3),
        "--threads",
        threads(),
    ]));
    assert_eq!(line["finished"], true);
    assert_eq!(line["val_episodes"], 8);
    for d in [&val, &other, &train, &s3] {
        std::fs::remove_dir_all(d).ok();
    }
}
