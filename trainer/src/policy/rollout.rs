//! `evr rollout`: the learned policy's paths for every instance of a split, rendered into
//! episode shards of the dataset's schema (path kind `active`, one per instance) beside a copy
//! of the split's instance table, with the policy checkpoint's sha256 in the manifest.
//!
//! Actions are greedy (the most probable action at every step), so a rollout is a function of
//! the checkpoint and the dataset. Instances are written in chunks, one file per chunk; a file
//! appears under its name only when complete, and a restarted rollout keeps the chunks whose
//! files hold the expected rows.
use super::reinforce::{build_env, load_policy};
use super::{Chooser, play};
use crate::data::read_instances;
use crate::device::DeviceSpec;
use crate::precision::Precision;
use crate::{Error, Result};
use evr_core::profile::Split;
use evr_core::shards::manifest::sha256_file;
use evr_core::shards::{
    EpisodeRecord, FileEntry, Manifest, RolloutInfo, ShardWriter, TableKind, WriterOptions,
    read_file_info,
};
use evr_generator::render::RendererOptions;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Instances per episode file of a rollout.
pub const CHUNK: usize = 64;

/// What to roll out.
#[derive(Debug, Clone)]
pub struct RolloutOptions {
    /// Policy checkpoint or stage-2 run directory (its best checkpoint).
    pub policy: PathBuf,
    /// Source dataset.
    pub data: PathBuf,
    /// Split to roll out.
    pub split: Split,
    /// Output directory.
    pub out: PathBuf,
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: DeviceSpec,
    /// Forward passes of the perception in fp32 or bf16 autocast (`--precision`).
    pub precision: Precision,
    /// libtorch threads (0: default).
    pub threads: usize,
    /// Render workers.
    pub workers: usize,
    /// Adapter selection.
    pub renderer: RendererOptions,
    /// Roll out the first N instances only.
    pub instances: Option<usize>,
}

/// What a rollout did (the JSON line of `evr rollout`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RolloutReport {
    /// Output directory.
    pub out: PathBuf,
    /// Split.
    pub split: Split,
    /// Episodes in the directory.
    pub episodes: usize,
    /// Chunks kept from an earlier run.
    pub chunks_kept: usize,
    /// Chunks rendered now.
    pub chunks_written: usize,
    /// sha256 of the policy checkpoint.
    pub policy_sha256: String,
    /// Seconds.
    pub seconds: f64,
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Data {
        path: path.into(),
        message: e.to_string(),
    }
}

/// The file that marks a folder as `evr rollout`'s output.
pub const ROLLOUT_MARKER: &str = ".evr-rollout";

/// Rolls out the policy on every instance of the split.
pub fn rollout(o: &RolloutOptions) -> Result<RolloutReport> {
    let started = Instant::now();
    // The folder is the rollout's alone: new, empty, marked, or an earlier rollout (checked
    // before anything is loaded, claimed once the inputs are known to be good).
    let earlier = |d: &Path| Manifest::load_dir(d).is_ok_and(|m| m.rollout.is_some());
    evr_core::out_dir::check(&o.out, ROLLOUT_MARKER, "rollout", earlier)?;
    let device = o.device.device()?;
    if o.threads > 0 {
        tch::set_num_threads(o.threads as i32);
    }
    let (_vs, net, ckpt, run) = load_policy(&o.policy, device)?;
    let cfg = net.config().clone();
    let (source, mut instances) = read_instances(&o.data, o.split)?;
    if let Some(n) = o.instances {
        instances.truncate(n);
    }
    if instances.is_empty() {
        return Err(io_err(&o.data, format!("no {} instances", o.split.name())));
    }
    let mut env = build_env(
        &o.data,
        &run.perception,
        &cfg,
        o.workers,
        o.renderer.clone(),
        device,
        o.precision,
    )?;
    evr_core::out_dir::claim(&o.out, ROLLOUT_MARKER, "rollout", earlier)?;

    let mut files: Vec<FileEntry> = Vec::new();
    // The split's instance table: the source's files byte for byte, or with `instances` the
    // first N rows (verify wants exactly one active episode per listed instance).
    if o.instances.is_some() {
        let mut w = ShardWriter::<evr_core::shards::InstanceRecord>::new(
            &o.out,
            o.split,
            WriterOptions::from_config(&source.profile.shards),
        )?;
        for i in &instances {
            w.append(i.clone())?;
        }
        files.extend(w.finish()?);
    } else {
        for f in source.files_of(TableKind::Instances, o.split) {
            let (from, to) = (o.data.join(&f.name), o.out.join(&f.name));
            let tmp = o.out.join(format!("{}.tmp", f.name));
            std::fs::copy(&from, &tmp)
                .and_then(|_| std::fs::rename(&tmp, &to))
                .map_err(|e| io_err(&to, e))?;
            files.push(f.clone());
        }
    }

    let envs = cfg.training.envs.max(1);
    let (mut kept, mut written) = (0, 0);
    let bar = crate::learner::progress_bar(
        std::io::IsTerminal::is_terminal(&std::io::stderr()),
        instances.len() as u64,
        0,
    );
    for (c, chunk) in instances.chunks(CHUNK).enumerate() {
        let stem = format!("episodes-{}-active-{c:04}", o.split.name());
        let name = format!("{stem}-00000.parquet");
        let path = o.out.join(&name);
        if let Ok(info) = read_file_info(&path)
            && info.rows == chunk.len() as u64
        {
            let bytes = std::fs::metadata(&path)
                .map_err(|e| io_err(&path, e))?
                .len();
            files.push(FileEntry {
                name,
                table: TableKind::Episodes,
                split: o.split,
                rows: info.rows,
                bytes,
                sha256: sha256_file(&path)?,
            });
            kept += 1;
            bar.inc(chunk.len() as u64);
            continue;
        }
        let mut w = ShardWriter::<EpisodeRecord>::with_stem(
            &o.out,
            o.split,
            &stem,
            WriterOptions::from_config(&source.profile.shards),
        )?;
        for part in chunk.chunks(envs) {
            let played = play(&mut env, Some(&net), part, Chooser::Greedy, false, device)?;
            for rec in env.render_records(part, &played.actions)? {
                w.append(rec)?;
            }
            bar.inc(part.len() as u64);
        }
        files.extend(w.finish()?);
        written += 1;
    }
    bar.finish_and_clear();

    let policy_sha256 = sha256_file(&ckpt)?;
    let mut m = Manifest::new(&source.profile);
    m.seed = source.seed;
    m.add_files(files);
    m.rollout = Some(RolloutInfo {
        policy: ckpt.display().to_string(),
        policy_sha256: policy_sha256.clone(),
        source_manifest_sha256: sha256_file(&o.data.join(evr_core::shards::MANIFEST_FILE))?,
        actions: "greedy".into(),
    });
    m.save_dir(&o.out)?;
    Ok(RolloutReport {
        out: o.out.clone(),
        split: o.split,
        episodes: instances.len(),
        chunks_kept: kept,
        chunks_written: written,
        policy_sha256,
        seconds: started.elapsed().as_secs_f64(),
    })
}
