//! `evr predict`: a trained perception model over every episode of a split, one row per
//! (episode, step) in the `predictions` table (`docs/dataset-format.md`), plus a JSON file of
//! the same stem naming the model (checkpoint sha256), the data and the view.
use crate::Result;
use crate::data::{EpisodeIndex, Loader, LoaderConfig, Paths, View};
use crate::device::DeviceSpec;
use crate::model::TemporalMaskRcnn;
use crate::model::config::ModelConfig;
use crate::precision::Precision;
use crate::train::checkpoint;
use crate::train::validate::{MetricSums, ValMetrics, rows_on_canvas};
use evr_core::profile::Split;
use evr_core::shards::manifest::sha256_file;
use evr_core::shards::{FileEntry, PredictionRecord, ShardWriter, WriterOptions};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, nn};

/// What to predict.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictOptions {
    /// A checkpoint file or a run directory (its best checkpoint).
    pub model: PathBuf,
    /// Dataset or rollout directory.
    pub data: PathBuf,
    /// Split to predict.
    pub split: Split,
    /// Episodes to read.
    pub paths: Paths,
    /// Frame 0 repeated T + 1 times (PP*).
    pub replicate_first: bool,
    /// Output directory.
    pub out: PathBuf,
    /// `cpu`, `cuda` or `cuda:N`.
    pub device: DeviceSpec,
    /// Forward passes of the perception in fp32 or bf16 autocast (`--precision`).
    pub precision: Precision,
    /// Threads (libtorch and decoding).
    pub threads: usize,
    /// Episodes per batch.
    pub batch: usize,
    /// Only the first N instances of the split.
    pub instances: Option<usize>,
    /// The aligned fusion warps at the target's true depth instead of its estimate (the
    /// oracle bound, reported apart from Table 1); an error for the paper's fusion.
    pub oracle_depth: bool,
}

/// `predictions.json` and the JSON line of `evr predict`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PredictReport {
    /// Output directory.
    pub out: PathBuf,
    /// The checkpoint used.
    pub checkpoint: PathBuf,
    /// Its sha256.
    pub checkpoint_sha256: String,
    /// Data directory.
    pub data: PathBuf,
    /// Split.
    pub split: String,
    /// Paths read.
    pub paths: String,
    /// PP* view.
    pub replicated: bool,
    /// Warped at the true depth (`--oracle-depth`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub oracle_depth: bool,
    /// The aligned fusion's depth estimate against the truth: mean |d̂ − d| / d over the
    /// episodes (absent for the paper's fusion and with `--oracle-depth`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth_abs_rel: Option<f64>,
    /// Episodes predicted.
    pub episodes: usize,
    /// Rows written (episodes × steps).
    pub rows: u64,
    /// Files written.
    pub files: Vec<FileEntry>,
    /// Metrics at the last step (a quick look; the evaluator computes the real tables).
    pub last_step: ValMetrics,
    /// Seconds.
    pub seconds: f64,
}

/// Loads a trained perception model (a checkpoint, or a run directory's best) for inference.
pub fn load_model(
    model: &Path,
    device: Device,
    precision: Precision,
) -> Result<(nn::VarStore, TemporalMaskRcnn, PathBuf)> {
    let mut t = checkpoint::load_trained(
        model,
        device,
        |p| ModelConfig::load(p),
        TemporalMaskRcnn::new,
    )?;
    t.net.set_precision(precision);
    Ok((t.vs, t.net, t.checkpoint))
}

/// The file-name stem of a view's predictions: `predictions-test-shortest[-replicated]`.
pub fn stem(split: Split, paths: Paths, replicated: bool) -> String {
    format!(
        "predictions-{}-{}{}",
        split.name(),
        paths.name(),
        if replicated { "-replicated" } else { "" }
    )
}

/// Predicts every episode of the view and writes the table.
pub fn predict(opts: &PredictOptions) -> Result<PredictReport> {
    let started = Instant::now();
    let device = opts.device.device()?;
    if opts.threads > 0 {
        tch::set_num_threads(opts.threads as i32);
    }
    let (_vs, model, ckpt) = load_model(&opts.model, device, opts.precision)?;
    let cfg = model.config().clone();
    if opts.oracle_depth && !model.is_aligned() {
        return Err(crate::Error::InvalidConfig {
            config: "model",
            message: format!(
                "--oracle-depth needs a model with the aligned fusion; {} has the paper's",
                ckpt.display()
            ),
        });
    }
    let view = View {
        paths: opts.paths,
        replicate_first: opts.replicate_first,
    };
    let mut index = EpisodeIndex::open(&opts.data, opts.split, view)?;
    if let Some(n) = opts.instances {
        index.truncate_instances(n);
    }
    let episodes = index.episodes.len();
    let loader = Loader::new(
        index,
        LoaderConfig::evaluation(&cfg, opts.batch.max(1), opts.threads),
    )?;
    let canvas = loader.index().canvas;
    model.check_camera(&loader.index().camera)?;
    let (mut depth_err, mut depth_n) = (0.0f64, 0usize);
    let mut writer = ShardWriter::<PredictionRecord>::with_stem(
        &opts.out,
        opts.split,
        &stem(opts.split, opts.paths, opts.replicate_first),
        WriterOptions {
            rows_per_group: 4096,
            max_file_bytes: 1 << 40,
        },
    )?;
    let mut sums = MetricSums::default();
    let _guard = tch::no_grad_guard();
    for batch in loader.epoch(0, 0) {
        let batch = batch?;
        let frames = batch.input_frames(&cfg.input, device)?;
        let preds = if opts.replicate_first {
            // Every step shows frame 0: its backbone pass is shared by the steps.
            let steps = frames.size()[1];
            model.predict_repeated(&frames.select(1, 0), steps, &batch.b0)?
        } else {
            let oracle = opts.oracle_depth.then_some(&batch.targets.depth);
            model.predict_sequence(&frames, &batch.motion, &batch.b0, oracle)?
        };
        // The depth the episodes were warped at is the estimate unless the oracle gave it.
        if let (Some(d), false) = (
            preds.first().and_then(|p| p.depth.as_ref()),
            opts.oracle_depth,
        ) {
            let truth = batch.targets.depth.to_device(d.device());
            let rel = ((d - &truth).abs() / &truth).sum(tch::Kind::Double);
            depth_err += rel.double_value(&[]);
            depth_n += batch.len();
        }
        let gt = Vec::<i64>::try_from(&batch.targets.class)?;
        let last = preds.len().saturating_sub(1);
        for (t, p) in preds.iter().enumerate() {
            let rows = rows_on_canvas(p, &cfg.input, &canvas)?;
            for (i, (meta, row)) in batch.meta.iter().zip(rows).enumerate() {
                if t == last {
                    sums.add_row(&row, &batch, gt[i], i);
                }
                writer.append(PredictionRecord {
                    instance_id: loader.index().instances[meta.instance].instance_id.clone(),
                    split: opts.split,
                    path_kind: meta.path_kind,
                    path_index: meta.path_index,
                    replicated: opts.replicate_first,
                    step: t as u32,
                    amodal_mask: row.amodal_mask.to_rle()?,
                    class_probs: row.class_probs,
                    amodal_box: row.amodal_box,
                })?;
            }
        }
    }
    let files = writer.finish()?;
    let report = PredictReport {
        out: opts.out.clone(),
        checkpoint_sha256: sha256_file(&ckpt)?,
        checkpoint: ckpt,
        data: opts.data.clone(),
        split: opts.split.name().into(),
        paths: opts.paths.name().into(),
        replicated: opts.replicate_first,
        oracle_depth: opts.oracle_depth,
        depth_abs_rel: (depth_n > 0).then(|| depth_err / depth_n as f64),
        episodes,
        rows: files.iter().map(|f| f.rows).sum(),
        files,
        last_step: sums.mean(),
        seconds: started.elapsed().as_secs_f64(),
    };
    let name = format!(
        "{}.json",
        stem(opts.split, opts.paths, opts.replicate_first)
    );
    evr_core::run::write_json(&opts.out.join(name), &report)?;
    Ok(report)
}
