//! Stage 0's dataset: every view of a views dataset decoded once into memory at the model's
//! input size (frames as u8, labels and depth at a quarter of it), split by house into the
//! views stage 0 fits on and the views of its held-out training houses; and its batcher, whose
//! order and flips are a function of (seed, epoch) only.
use crate::data::frames_to_input;
use crate::model::config::InputConfig;
use crate::{Error, Result};
use evr_core::dense::ViewsInfo;
use evr_core::rng::Rng;
use evr_core::shards::schema::{DensePlanes, ViewRecord};
use evr_core::shards::{Manifest, ShardReader, TableKind, codec};
use rayon::prelude::*;
use std::path::Path;
use tch::{Device, Kind, Tensor};

/// Labels and depth are kept at 1/LABEL_STRIDE of the input: the C4 logits (stride 16) are
/// upsampled to it, finer than C4 but 16× cheaper than the input's pixels.
pub const LABEL_STRIDE: i64 = 4;

/// One part of the views (fit or holdout), in table order.
#[derive(Debug)]
pub struct ViewSet {
    /// Frames [N,3,H,W] u8 at the model input.
    pub frames: Tensor,
    /// Dense class per label pixel [N,h,w] int64.
    pub labels: Tensor,
    /// Metres per label pixel [N,h,w] float (0: nothing hit).
    pub depth: Tensor,
}

impl ViewSet {
    /// Views in the set.
    pub fn len(&self) -> usize {
        self.frames.size()[0] as usize
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Views `idx` as model inputs: frames [B,3,H,W] float in [0,1], labels, depth, on
    /// `device`, mirrored left-right where `flip` says so.
    pub fn batch(&self, idx: &[i64], flip: &[bool], device: Device) -> (Tensor, Tensor, Tensor) {
        let i = Tensor::from_slice(idx);
        let mut f = self.frames.index_select(0, &i).to_kind(Kind::Float) / 255.0;
        let mut l = self.labels.index_select(0, &i);
        let mut d = self.depth.index_select(0, &i);
        if flip.iter().any(|&x| x) {
            let m = Tensor::from_slice(flip);
            let mf = m.view([-1, 1, 1, 1]);
            f = f.flip([3]).where_self(&mf, &f);
            let ml = m.view([-1, 1, 1]);
            l = l.flip([2]).where_self(&ml, &l);
            d = d.flip([2]).where_self(&ml, &d);
        }
        (
            f.to_device(device),
            l.to_device(device),
            d.to_device(device),
        )
    }
}

/// The views stage 0 fits on and those it validates on.
#[derive(Debug)]
pub struct Views {
    /// Views of the fit houses.
    pub fit: ViewSet,
    /// Views of the held-out houses.
    pub holdout: ViewSet,
    /// The views dataset's houses.
    pub info: ViewsInfo,
}

/// One decoded view: frame [H,W,3] u8 at camera size, labels and depth at the label size.
struct Decoded {
    frame: Vec<u8>,
    labels: Vec<i64>,
    depth: Vec<f32>,
}

/// Reads a views dataset (its files checked against `dataset.json` first) for `input`.
pub fn load(dir: &Path, input: &InputConfig, threads: usize) -> Result<Views> {
    let m = Manifest::load_dir(dir)?;
    let info = m.views.clone().ok_or_else(|| Error::Data {
        path: dir.to_path_buf(),
        message: "not a views dataset (its dataset.json has no `views`; make one with evr views)"
            .into(),
    })?;
    m.verify_files(dir)?;
    let (cw, ch) = (m.profile.camera.width, m.profile.camera.height);
    let (lh, lw) = label_size(input);
    check_memory(dir, &m, input)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::Loader(e.to_string()))?;
    let mut fit = Vec::new();
    let mut holdout = Vec::new();
    for f in m.files.iter().filter(|f| f.table == TableKind::Views) {
        let path = f.verified(dir)?;
        let mut reader = ShardReader::<ViewRecord>::open(&path)?;
        while let Some(group) = reader.next_group()? {
            let first = reader.rows_done() - group.len();
            let decoded: Vec<Result<Decoded>> = pool.install(|| {
                group
                    .par_iter()
                    .map(|r| decode(r, (cw, ch), (lw, lh)))
                    .collect()
            });
            for (k, (r, d)) in group.iter().zip(decoded).enumerate() {
                let d = d.map_err(|e| Error::Data {
                    path: path.clone(),
                    message: format!("row {}: {e}", first + k),
                })?;
                if info.is_holdout(&r.house_id) {
                    holdout.push(d);
                } else {
                    fit.push(d);
                }
            }
        }
    }
    let fit = stack(fit, (ch, cw), (lh, lw), input)?;
    let holdout = stack(holdout, (ch, cw), (lh, lw), input)?;
    if fit.is_empty() || holdout.is_empty() {
        return Err(Error::Data {
            path: dir.to_path_buf(),
            message: format!(
                "{} fit and {} held-out views: stage 0 needs both",
                fit.len(),
                holdout.len()
            ),
        });
    }
    Ok(Views { fit, holdout, info })
}

/// Refuses a views dataset whose decoded frames would not fit in memory (they are all kept,
/// at the model input): the one-line error names the bytes and what is available, before
/// anything is allocated. The paper's 38,000 views at 640×800 would need 58 GB.
fn check_memory(dir: &Path, m: &Manifest, input: &InputConfig) -> Result<()> {
    let views: u64 = m.files.iter().map(|f| f.rows).sum();
    let (lh, lw) = label_size(input);
    let per_view = 3 * input.height * input.width + lh * lw * (8 + 4);
    let need = views * per_view as u64;
    let Some(available) = crate::bench::train::available_bytes() else {
        return Ok(());
    };
    if need > available / 10 * 8 {
        return Err(Error::Data {
            path: dir.to_path_buf(),
            message: format!(
                "{views} views at {}x{} need {:.1} GB in memory, {:.1} GB are available: \
                 render fewer views per house (manifests/views/<profile>.json)",
                input.width,
                input.height,
                need as f64 / 1e9,
                available as f64 / 1e9
            ),
        });
    }
    Ok(())
}

/// The label grid of an input: a quarter of it, rounded up.
pub fn label_size(input: &InputConfig) -> (i64, i64) {
    (
        (input.height + LABEL_STRIDE - 1) / LABEL_STRIDE,
        (input.width + LABEL_STRIDE - 1) / LABEL_STRIDE,
    )
}

fn decode(r: &ViewRecord, cam: (u32, u32), label: (i64, i64)) -> Result<Decoded> {
    let (w, h, frame) = codec::decode_rgb(&r.image.bytes)?;
    let planes = DensePlanes::decode(r)?;
    if (w, h) != cam || (planes.width, planes.height) != cam {
        return Err(Error::Loader(format!(
            "{}: frame {w}x{h}, labels {}x{}, the camera {}x{}",
            r.view_id, planes.width, planes.height, cam.0, cam.1
        )));
    }
    // Nearest sample at each label pixel's centre (a class cannot be averaged).
    let (lw, lh) = label;
    let mut labels = Vec::with_capacity((lw * lh) as usize);
    let mut depth = Vec::with_capacity((lw * lh) as usize);
    for y in 0..lh {
        let sy = (((y as f64 + 0.5) * h as f64 / lh as f64) as usize).min(h as usize - 1);
        for x in 0..lw {
            let sx = (((x as f64 + 0.5) * w as f64 / lw as f64) as usize).min(w as usize - 1);
            let k = sy * w as usize + sx;
            labels.push(planes.labels[k] as i64);
            depth.push(planes.depth_mm[k] as f32 / 1000.0);
        }
    }
    Ok(Decoded {
        frame,
        labels,
        depth,
    })
}

/// Stacks decoded views, resizing the frames to the input (as the episode loader does) and
/// keeping them as u8.
fn stack(
    views: Vec<Decoded>,
    cam: (u32, u32),
    label: (i64, i64),
    input: &InputConfig,
) -> Result<ViewSet> {
    let n = views.len() as i64;
    let (ch, cw) = (cam.0 as i64, cam.1 as i64);
    let mut frames = Vec::new();
    // Resized in chunks so only a chunk's float frames are in memory at once.
    for chunk in views.chunks(256) {
        let raw: Vec<u8> = chunk.iter().flat_map(|d| d.frame.iter().copied()).collect();
        let t = Tensor::from_slice(&raw).view([chunk.len() as i64, ch, cw, 3]);
        let x = frames_to_input(&t, input, Device::Cpu)?;
        frames.push((x * 255.0).round().clamp(0.0, 255.0).to_kind(Kind::Uint8));
    }
    let frames = if frames.is_empty() {
        Tensor::zeros(
            [0, 3, input.height, input.width],
            (Kind::Uint8, Device::Cpu),
        )
    } else {
        Tensor::cat(&frames, 0)
    };
    let labels: Vec<i64> = views
        .iter()
        .flat_map(|d| d.labels.iter().copied())
        .collect();
    let depth: Vec<f32> = views.iter().flat_map(|d| d.depth.iter().copied()).collect();
    Ok(ViewSet {
        frames,
        labels: Tensor::from_slice(&labels).view([n, label.0, label.1]),
        depth: Tensor::from_slice(&depth).view([n, label.0, label.1]),
    })
}

/// Epoch `epoch`'s batches of the fit views: a seeded shuffle cut into full batches (the last
/// partial batch is dropped), each view mirrored with probability one half.
pub fn epoch_plan(n: usize, batch: usize, seed: u64, epoch: u64) -> Vec<(Vec<i64>, Vec<bool>)> {
    let mut rng = Rng::derived(seed, "stage0/order", epoch);
    let mut order: Vec<i64> = (0..n as i64).collect();
    rng.shuffle(&mut order);
    order
        .chunks_exact(batch.max(1))
        .map(|c| (c.to_vec(), c.iter().map(|_| rng.chance(0.5)).collect()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_that_would_not_fit_in_memory_are_refused_before_loading() {
        use evr_core::profile::{Profile, Split};
        use evr_core::shards::FileEntry;
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests");
        let mut m = Manifest::new(&Profile::resolve("fixture", &root).unwrap());
        let entry = |rows: u64| FileEntry {
            name: "views-train-00000.parquet".into(),
            table: TableKind::Views,
            split: Split::Train,
            rows,
            bytes: 0,
            sha256: String::new(),
        };
        let input = InputConfig {
            height: 640,
            width: 800,
        };
        m.files = vec![entry(10)];
        check_memory(Path::new("v"), &m, &input).unwrap();
        // A billion views at 640×800: petabytes, refused with the numbers.
        m.files = vec![entry(1_000_000_000)];
        let e = check_memory(Path::new("v"), &m, &input)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("GB in memory") && e.contains("views per house"),
            "{e}"
        );
    }

    #[test]
    fn plans_are_a_function_of_seed_and_epoch() {
        let a = epoch_plan(37, 8, 7, 2);
        assert_eq!(a, epoch_plan(37, 8, 7, 2));
        assert_ne!(a, epoch_plan(37, 8, 7, 3));
        assert_eq!(a.len(), 4);
        let mut seen: Vec<i64> = a.iter().flat_map(|(i, _)| i.clone()).collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 32, "no view twice in an epoch");
    }

    #[test]
    fn a_flipped_view_is_mirrored_in_frame_labels_and_depth() {
        let frames = Tensor::arange(2 * 3 * 2 * 4, (Kind::Int64, Device::Cpu))
            .view([2, 3, 2, 4])
            .to_kind(Kind::Uint8);
        let labels = Tensor::arange(2 * 2 * 4, (Kind::Int64, Device::Cpu)).view([2, 2, 4]);
        let depth = labels.to_kind(Kind::Float);
        let set = ViewSet {
            frames,
            labels,
            depth,
        };
        let (f, l, d) = set.batch(&[0, 1], &[false, true], Device::Cpu);
        assert_eq!(l.int64_value(&[0, 0, 0]), 0);
        assert_eq!(l.int64_value(&[1, 0, 0]), 8 + 3);
        assert_eq!(d.double_value(&[1, 1, 3]), 12.0);
        let want = (2 * 3 * 2 * 4 / 2 + 3) as f64 / 255.0;
        assert!((f.double_value(&[1, 0, 0, 0]) - want).abs() < 1e-6);
    }
}
