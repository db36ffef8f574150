//! The batcher: episodes of an [`EpisodeIndex`] in a seeded per-epoch order, decoded on a
//! thread pool a few batches ahead of the trainer.
//!
//! Order: with `shuffle`, the row groups of all files are permuted from `(seed, epoch)`, taken
//! `window_groups` at a time, and the episodes of each window are shuffled together (a block
//! shuffle: every row group is read once per epoch, and an episode can land anywhere within
//! its window). Without it, episodes come in file order. Either way the order is a pure
//! function of the seed and the epoch, so a resumed run sees the batches it would have seen.
use super::frames::{FrameBuffer, FramePool};
use super::{EpisodeIndex, Paths};
use crate::data::mask_targets::MaskTargets;
use crate::model::config::{InputConfig, ModelConfig};
use crate::model::{Targets, align};
use crate::{Error, Result};
use evr_core::bbox::PixelBox;
use evr_core::mask::Mask;
use evr_core::rng::Rng;
use evr_core::shards::codec::decode_rgb_into;
use evr_core::shards::{EpisodeRecord, PathKind};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use tch::{Device, Kind, Tensor};

/// How batches are formed.
#[derive(Debug, Clone, PartialEq)]
pub struct LoaderConfig {
    /// Episodes per batch.
    pub batch: usize,
    /// Seeded block shuffle per epoch (training); false keeps file order (evaluation).
    pub shuffle: bool,
    /// Drop a last, smaller batch (training, so BatchNorm never sees a tiny batch).
    pub drop_last: bool,
    /// Seed of the order.
    pub seed: u64,
    /// Row groups whose episodes are shuffled together.
    pub window_groups: usize,
    /// Batches decoded ahead of the consumer.
    pub prefetch: usize,
    /// Decode threads.
    pub threads: usize,
    /// Model input size (boxes are scaled to it).
    pub input: InputConfig,
    /// Side of the mask targets.
    pub mask_size: i64,
}

impl LoaderConfig {
    /// Evaluation: every episode in file order, for `cfg`'s input and mask size (8-group
    /// windows and 2 batches of prefetch, the loader's defaults).
    pub fn evaluation(cfg: &ModelConfig, batch: usize, threads: usize) -> LoaderConfig {
        LoaderConfig {
            batch,
            shuffle: false,
            drop_last: false,
            seed: 0,
            window_groups: 8,
            prefetch: 2,
            threads,
            input: cfg.input,
            mask_size: cfg.mask.size,
        }
    }

    /// Training: the seeded block shuffle, full batches only.
    pub fn training(cfg: &ModelConfig, batch: usize, threads: usize, seed: u64) -> LoaderConfig {
        LoaderConfig {
            shuffle: true,
            drop_last: true,
            seed,
            ..LoaderConfig::evaluation(cfg, batch, threads)
        }
    }
}

/// Which episode a batch row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleMeta {
    /// Index into the index's `episodes`.
    pub episode: usize,
    /// Index into the index's `instances`.
    pub instance: usize,
    /// Stored path kind.
    pub path_kind: PathKind,
    /// k among paths of that kind.
    pub path_index: u32,
}

/// One batch of B episodes.
#[derive(Debug)]
pub struct Batch {
    /// Frames [B,S,H,W,3] u8 at the shards' image size (S = 1 passive, else T + 1), in a
    /// buffer the loader reuses once the batch is dropped; [`Batch::input_frames`] makes the
    /// model's float input of them.
    pub frames: FrameBuffer,
    /// b_0 [B,4] float in model-input pixels.
    pub b0: Tensor,
    /// Each frame's camera motion since frame 0 [B,S,3] ([`crate::model::align::path_motion`]
    /// of the stored poses; zeros when frame 0 is replicated).
    pub motion: Tensor,
    /// Class, amodal box (model-input pixels) and cropped amodal-mask targets.
    pub targets: Targets,
    /// b_0 per row, image pixels.
    pub b0_image: Vec<PixelBox>,
    /// Frame 0's amodal box per row, image pixels (ground truth of the metrics).
    pub amodal_boxes: Vec<PixelBox>,
    /// Frame 0's amodal mask per row, on the canvas (ground truth of the metrics).
    pub amodal_masks: Vec<Mask>,
    /// Which episode each row is.
    pub meta: Vec<SampleMeta>,
}

impl Batch {
    /// Rows in the batch.
    pub fn len(&self) -> usize {
        self.meta.len()
    }

    /// Whether the batch has no rows.
    pub fn is_empty(&self) -> bool {
        self.meta.is_empty()
    }

    /// The model's input: [B,S,3,h,w] float in [0,1] on `device` ([`frames_to_input`]).
    pub fn input_frames(&self, input: &InputConfig, device: Device) -> Result<Tensor> {
        self.input_frames_of(0, self.len(), input, device)
    }

    /// The model's input of rows `start .. start + n` only (a micro-batch): [n,S,3,h,w], so
    /// that only one micro-batch's float frames exist at a time.
    pub fn input_frames_of(
        &self,
        start: usize,
        n: usize,
        input: &InputConfig,
        device: Device,
    ) -> Result<Tensor> {
        let [b, steps, h, w, c] = self.frames.shape();
        if start + n > b as usize {
            return Err(Error::Loader(format!(
                "rows {start}..{} of a batch of {b}",
                start + n
            )));
        }
        let (start, n) = (start as i64, n as i64);
        self.frames.map_view(|t| {
            let rows = if start == 0 && n == b {
                t.shallow_clone()
            } else {
                t.narrow(0, start, n)
            };
            Ok(
                frames_to_input(&rows.reshape([n * steps, h, w, c]), input, device)?.view([
                    n,
                    steps,
                    3,
                    input.height,
                    input.width,
                ]),
            )
        })
    }
}

/// RGB frames [N,H,W,3] u8 → [N,3,h,w] float in [0,1] on `device`, resized (bilinear with
/// antialiasing, as torchvision's `resize`) when `input` differs from H×W; converted after the
/// transfer, so only u8 crosses to a GPU. The loader and the live environment both use it, so
/// the perception sees rendered frames exactly as it saw stored ones in training.
pub fn frames_to_input(frames: &Tensor, input: &InputConfig, device: Device) -> Result<Tensor> {
    let s = frames.size();
    let (h, w) = (s[1], s[2]);
    let x = frames
        .to_device(device)
        .permute([0, 3, 1, 2])
        .to_kind(Kind::Float)
        / 255.0;
    if (h, w) == (input.height, input.width) {
        return Ok(x.contiguous());
    }
    Ok(x.f_internal_upsample_bilinear2d_aa([input.height, input.width], false, None, None)?)
}

/// The batcher over one index.
#[derive(Debug, Clone)]
pub struct Loader {
    index: Arc<EpisodeIndex>,
    cfg: LoaderConfig,
    pool: Arc<rayon::ThreadPool>,
    buffers: Arc<FramePool>,
}

impl Loader {
    /// A loader of `index`; fails on a zero batch or a pool that cannot start.
    pub fn new(index: EpisodeIndex, cfg: LoaderConfig) -> Result<Loader> {
        if cfg.batch == 0 || cfg.window_groups == 0 {
            return Err(Error::Loader(format!(
                "batch {} and window_groups {} must be positive",
                cfg.batch, cfg.window_groups
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads.max(1))
            .thread_name(|i| format!("evr-decode-{i}"))
            .start_handler(|_| background_priority_here())
            .build()
            .map_err(|e| Error::Loader(format!("thread pool: {e}")))?;
        // Batches alive at once: the prefetch queue, the two being built (decode, finish), the
        // consumer's.
        let buffers = FramePool::new(cfg.prefetch.max(1) + 3);
        Ok(Loader {
            index: Arc::new(index),
            cfg,
            pool: Arc::new(pool),
            buffers,
        })
    }

    /// The index read.
    pub fn index(&self) -> &EpisodeIndex {
        &self.index
    }

    /// The configuration.
    pub fn config(&self) -> &LoaderConfig {
        &self.cfg
    }

    /// Episodes (indices into the index's `episodes`) of `epoch`, in the order served.
    pub fn order(&self, epoch: u64) -> Vec<usize> {
        let n = self.index.episodes.len();
        if !self.cfg.shuffle {
            return (0..n).collect();
        }
        let mut groups: Vec<((usize, usize), Vec<usize>)> = Vec::new();
        for (i, e) in self.index.episodes.iter().enumerate() {
            match groups.last_mut() {
                Some((k, v)) if *k == (e.file, e.group) => v.push(i),
                _ => groups.push(((e.file, e.group), vec![i])),
            }
        }
        let mut rng = Rng::derived(self.cfg.seed, "loader-order", epoch);
        rng.shuffle(&mut groups);
        let mut out = Vec::with_capacity(n);
        for window in groups.chunks(self.cfg.window_groups) {
            let start = out.len();
            for (_, v) in window {
                out.extend_from_slice(v);
            }
            rng.shuffle(&mut out[start..]);
        }
        out
    }

    /// Batches of `epoch` as lists of episode indices.
    pub fn plan(&self, epoch: u64) -> Vec<Vec<usize>> {
        let b = self.cfg.batch;
        self.order(epoch)
            .chunks(b)
            .filter(|c| !self.cfg.drop_last || c.len() == b)
            .map(<[usize]>::to_vec)
            .collect()
    }

    /// Batches in one epoch.
    pub fn batches_per_epoch(&self) -> usize {
        let n = self.index.episodes.len();
        if self.cfg.drop_last {
            n / self.cfg.batch
        } else {
            n.div_ceil(self.cfg.batch)
        }
    }

    /// The batches of `epoch` from batch `start` on (a resumed epoch skips what it has done
    /// without reading it), decoded on the loader's pool `prefetch` batches ahead.
    pub fn epoch(&self, epoch: u64, start: usize) -> Batches {
        let plan: Vec<Vec<usize>> = self.plan(epoch).into_iter().skip(start).collect();
        let len = plan.len();
        let (tx, rx) = sync_channel(self.cfg.prefetch.max(1));
        let me = self.clone();
        let worker = std::thread::Builder::new()
            .name("evr-loader".into())
            .spawn(move || me.produce(plan, tx));
        match worker {
            Ok(w) => Batches {
                rx: Some(rx),
                worker: Some(w),
                len,
                served: 0,
                spawn_error: None,
            },
            Err(e) => Batches {
                rx: None,
                worker: None,
                len,
                served: 0,
                spawn_error: Some(e.to_string()),
            },
        }
    }

    /// Builds the batches of `plan` and sends them; stops when the receiver hangs up.
    fn produce(&self, plan: Vec<Vec<usize>>, tx: SyncSender<Result<Batch>>) {
        background_priority_here();
        let idx = &self.index;
        // The rows of each row group this plan uses: only those are read.
        let mut uses: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        for i in plan.iter().flatten() {
            let e = &idx.episodes[*i];
            uses.entry((e.file, e.group)).or_default().push(e.row);
        }
        for rows in uses.values_mut() {
            rows.sort_unstable();
            rows.dedup();
        }
        let mut cache: HashMap<(usize, usize), HashMap<usize, EpisodeRecord>> = HashMap::new();
        // Two stages: this thread reads and decodes batch k + 1 on the pool while a second one
        // finishes batch k (mask targets, boxes), so the pool does not wait on that serial part.
        std::thread::scope(|scope| {
            // A rendezvous: at most one decoded batch waits for the second stage.
            let (dtx, drx) = sync_channel::<Result<Decoded>>(0);
            // It inherits this thread's background priority (Linux threads inherit nice).
            scope.spawn(move || {
                crate::device::single_threaded_ops_here();
                let mut targets = MaskTargets::new(idx.canvas, self.cfg.mask_size);
                for d in drx {
                    let batch = d.and_then(|d| self.finish(d, &mut targets));
                    let failed = batch.is_err();
                    if tx.send(batch).is_err() || failed {
                        return;
                    }
                }
            });
            for chunk in plan {
                let decoded = self.next_batch(&chunk, &mut cache, &uses);
                let failed = decoded.is_err();
                if dtx.send(decoded).is_err() || failed {
                    return;
                }
            }
        });
    }

    /// Reads the row groups `chunk` needs (in parallel), takes its records out of the cache
    /// and decodes their frames and masks.
    fn next_batch(
        &self,
        chunk: &[usize],
        cache: &mut HashMap<(usize, usize), HashMap<usize, EpisodeRecord>>,
        uses: &HashMap<(usize, usize), Vec<usize>>,
    ) -> Result<Decoded> {
        let idx = &self.index;
        let mut missing: Vec<(usize, usize)> = chunk
            .iter()
            .map(|&i| (idx.episodes[i].file, idx.episodes[i].group))
            .filter(|k| !cache.contains_key(k))
            .collect();
        missing.sort_unstable();
        missing.dedup();
        let no_rows = Vec::new();
        let wanted = |k: &(usize, usize)| uses.get(k).unwrap_or(&no_rows);
        let read = self.pool.install(|| {
            missing
                .par_iter()
                .map(|k| {
                    idx.readers[k.0]
                        .read_group_rows(k.1, wanted(k))
                        .map_err(Error::from)
                })
                .collect::<Result<Vec<_>>>()
        })?;
        for (k, recs) in missing.into_iter().zip(read) {
            cache.insert(k, wanted(&k).iter().copied().zip(recs).collect());
        }
        let mut records = Vec::with_capacity(chunk.len());
        for &i in chunk {
            let e = idx.episodes[i];
            let k = (e.file, e.group);
            let rows = cache.get_mut(&k);
            let rec = rows
                .and_then(|rows| rows.remove(&e.row))
                .ok_or_else(|| Error::Data {
                    path: idx.files[e.file].clone(),
                    message: format!("row group {} has no row {}", e.group, e.row),
                })?;
            if cache.get(&k).is_some_and(HashMap::is_empty) {
                cache.remove(&k);
            }
            records.push((i, rec));
        }
        self.decode(records)
    }

    /// Decodes the frames and frame 0's amodal mask of `records` on the pool.
    fn decode(&self, records: Vec<(usize, EpisodeRecord)>) -> Result<Decoded> {
        let idx = &self.index;
        let c = idx.canvas;
        let frame_len = c.width as usize * c.height as usize * 3;
        let s = idx.frames_per_sample();
        let replicate = idx.view.replicate_first || idx.view.paths == Paths::Passive;
        let b = records.len() as i64;
        let at = |i: usize, m: String| {
            let e = idx.episodes[i];
            Error::Data {
                path: idx.files[e.file].clone(),
                message: format!("row group {} row {}: {m}", e.group, e.row),
            }
        };
        for (i, rec) in &records {
            if rec.frames.len() != idx.steps + 1 || rec.amodal_mask.is_empty() {
                return Err(at(
                    *i,
                    format!(
                        "{} frames and {} amodal masks, want {}",
                        rec.frames.len(),
                        rec.amodal_mask.len(),
                        idx.steps + 1
                    ),
                ));
            }
        }
        // Frames are decoded straight into the batch's buffer, one frame per task (a sample's
        // eleven frames as one task left a thread idle at the end of a batch).
        let mut frames =
            self.buffers
                .take([b, s as i64, i64::from(c.height), i64::from(c.width), 3])?;
        let decode_n = if replicate { 1 } else { s };
        self.pool.install(|| {
            frames
                .bytes_mut()
                .par_chunks_mut(frame_len)
                .enumerate()
                .filter(|(j, _)| j % s < decode_n)
                .try_for_each(|(j, dst)| {
                    let ((i, rec), t) = (&records[j / s], j % s);
                    decode_rgb_into(&rec.frames[t].bytes, c.width, c.height, dst)
                        .map_err(|err| at(*i, format!("frame {t}: {err}")))
                })
        })?;
        if replicate && s > 1 {
            self.pool.install(|| {
                frames
                    .bytes_mut()
                    .par_chunks_mut(s * frame_len)
                    .for_each(|sample| {
                        let (first, rest) = sample.split_at_mut(frame_len);
                        for dst in rest.chunks_mut(frame_len) {
                            dst.copy_from_slice(first);
                        }
                    });
            });
        }
        // Frame 0's amodal mask per row (the evaluator reads visible masks from the shards
        // itself, so the loader does not decode them).
        let decoded: Vec<Mask> = self.pool.install(|| {
            records
                .par_iter()
                .map(|(i, rec)| {
                    let amodal = Mask::from_rle(&rec.amodal_mask[0])
                        .map_err(|err| at(*i, format!("amodal_mask[0]: {err}")))?;
                    if (amodal.width, amodal.height) != (c.canvas_width(), c.canvas_height()) {
                        return Err(at(
                            *i,
                            format!(
                                "amodal_mask[0] is {}x{}, the canvas {}x{}",
                                amodal.width,
                                amodal.height,
                                c.canvas_width(),
                                c.canvas_height()
                            ),
                        ));
                    }
                    Ok(amodal)
                })
                .collect::<Result<Vec<_>>>()
        })?;
        Ok(Decoded {
            records,
            frames,
            amodal: decoded,
        })
    }

    /// Stacks a decoded batch's boxes, mask targets and metadata.
    fn finish(&self, d: Decoded, targets: &mut MaskTargets) -> Result<Batch> {
        let Decoded {
            records,
            frames,
            amodal: decoded,
        } = d;
        let idx = &self.index;
        let c = idx.canvas;
        let b = records.len() as i64;
        let (sx, sy) = (
            self.cfg.input.width as f32 / c.width as f32,
            self.cfg.input.height as f32 / c.height as f32,
        );
        let scaled = |bx: &PixelBox| [bx.x0 * sx, bx.y0 * sy, bx.x1 * sx, bx.y1 * sy];
        let boxes = |f: &dyn Fn(&EpisodeRecord) -> PixelBox, scale: bool| -> Tensor {
            let v: Vec<f32> = records
                .iter()
                .flat_map(|(_, r)| {
                    let bx = f(r);
                    if scale { scaled(&bx) } else { bx.to_array() }
                })
                .collect();
            Tensor::from_slice(&v).view([b, 4])
        };
        let b0 = boxes(&|r| r.visible_box[0], true);
        let amodal_input = boxes(&|r| r.amodal_box[0], true);
        let amodal_image = boxes(&|r| r.amodal_box[0], false);
        let mask = targets.crop(&decoded, &amodal_image)?;
        let s = idx.frames_per_sample();
        let still = idx.view.replicate_first || idx.view.paths == Paths::Passive;
        let mut motion = Vec::with_capacity(records.len() * s * 3);
        for (i, r) in &records {
            if still {
                motion.resize(motion.len() + s * 3, 0.0);
                continue;
            }
            if r.poses.len() < s {
                let e = idx.episodes[*i];
                return Err(Error::Data {
                    path: idx.files[e.file].clone(),
                    message: format!(
                        "row group {} row {}: {} poses, want {s}",
                        e.group,
                        e.row,
                        r.poses.len()
                    ),
                });
            }
            motion.extend(align::path_motion(&r.poses[..s]));
        }
        let motion = Tensor::from_slice(&motion).view([b, s as i64, align::MOTION_DIMS]);
        let cam = &idx.camera;
        let depth = records
            .iter()
            .map(|(i, r)| match (r.distance_m.first(), r.amodal_box.first()) {
                (Some(&floor), Some(a)) if floor.is_finite() && floor > 0.0 => Ok(
                    align::target_depth(floor, (a.x0 + a.x1) / 2.0, cam.width, cam.hfov_deg),
                ),
                _ => {
                    let e = idx.episodes[*i];
                    Err(Error::Data {
                        path: idx.files[e.file].clone(),
                        message: format!(
                            "row group {} row {}: distance_m[0] {:?} is not a positive distance",
                            e.group,
                            e.row,
                            r.distance_m.first()
                        ),
                    })
                }
            })
            .collect::<Result<Vec<f32>>>()?;
        let class: Vec<i64> = records
            .iter()
            .map(|(i, _)| {
                let e = &idx.episodes[*i];
                idx.instances[e.instance].category.index() as i64
            })
            .collect();
        let meta = records
            .iter()
            .map(|(i, _)| {
                let e = &idx.episodes[*i];
                SampleMeta {
                    episode: *i,
                    instance: e.instance,
                    path_kind: e.path_kind,
                    path_index: e.path_index,
                }
            })
            .collect();
        Ok(Batch {
            frames,
            b0,
            motion,
            targets: Targets {
                class: Tensor::from_slice(&class),
                amodal_box: amodal_input,
                mask,
                depth: Tensor::from_slice(&depth),
            },
            b0_image: records.iter().map(|(_, r)| r.visible_box[0]).collect(),
            amodal_boxes: records.iter().map(|(_, r)| r.amodal_box[0]).collect(),
            amodal_masks: decoded,
            meta,
        })
    }
}

/// Lowers the calling thread's scheduling priority (nice 10; Linux applies it per thread).
/// The loader's threads then take the cores when the trainer's threads wait rather than
/// preempting one of them: a preempted thread of libtorch's OpenMP team holds up the whole
/// team at its next barrier, so a few milliseconds of decoding could cost the step more.
fn background_priority_here() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority has no memory preconditions; a failure only leaves the priority.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

/// A batch between its two stages: the records, their decoded frames and amodal masks.
struct Decoded {
    records: Vec<(usize, EpisodeRecord)>,
    frames: FrameBuffer,
    amodal: Vec<Mask>,
}

/// The batches of one epoch, produced by a background thread; dropping it stops the thread.
#[derive(Debug)]
pub struct Batches {
    rx: Option<Receiver<Result<Batch>>>,
    worker: Option<JoinHandle<()>>,
    len: usize,
    served: usize,
    spawn_error: Option<String>,
}

impl Batches {
    /// Batches this epoch will yield.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the epoch yields nothing.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Iterator for Batches {
    type Item = Result<Batch>;
    fn next(&mut self) -> Option<Result<Batch>> {
        if let Some(e) = self.spawn_error.take() {
            self.served = self.len;
            return Some(Err(Error::Loader(format!("thread: {e}"))));
        }
        if self.served >= self.len {
            return None;
        }
        let got = self.rx.as_ref()?.recv();
        match got {
            Ok(b) => {
                self.served += 1;
                if b.is_err() {
                    self.served = self.len;
                }
                Some(b)
            }
            // The producer ended before the plan was done: it panicked.
            Err(_) => {
                self.served = self.len;
                Some(Err(Error::Loader(
                    "the decode thread stopped early (it panicked)".into(),
                )))
            }
        }
    }
}

impl Drop for Batches {
    fn drop(&mut self) {
        // Hang up first, so a producer blocked on a full channel sees the error and returns.
        self.rx.take();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}
