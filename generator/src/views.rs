//! `evr views`: stage 0's data — single frames of the profile's training houses with the
//! semantic class and the depth of every pixel (table `views`, `docs/dataset-format.md`), in a
//! dataset folder of their own. Each view looks at one object of the house (a target category
//! with the config's `target_share`, else clutter) from a free floor pose within
//! `distance_m`, up to `yaw_jitter_deg` off centre, that shows it on at least half a percent of
//! the frame (else another draw), at the profile's camera, so the frames
//! resemble the benchmark's first frames without being any of them. Every draw flows from
//! `(profile seed, "views/<house>")`: the same inputs give the same bytes.
use crate::dataset::RendererPool;
use crate::house::{Object, build_scene};
use crate::nav::sample_pose_near;
use crate::render::{Frame, GpuScene, Renderer, RendererOptions};
use crate::scene::{ID_NONE, object_id};
use crate::world::World;
use crate::{Error, Result};
use evr_core::categories::{DenseClass, Kind};
use evr_core::dense::{ViewsConfig, ViewsInfo};
use evr_core::pose::Pose;
use evr_core::profile::{HouseLists, Profile, Split};
use evr_core::progress::Progress;
use evr_core::rng::Rng;
use evr_core::shards::codec;
use evr_core::shards::schema::{DensePlanes, FrameImage, ViewRecord};
use evr_core::shards::{MANIFEST_FILE, Manifest, ShardWriter, WriterOptions};
use std::path::{Path, PathBuf};

/// Where and how `evr views` renders.
#[derive(Debug, Clone)]
pub struct ViewsOptions {
    /// Output folder (its own dataset: `dataset.json` and `views-train-*.parquet`).
    pub out: PathBuf,
    /// Worker threads, each with its own render device.
    pub workers: usize,
    /// Renderer selection.
    pub renderer: RendererOptions,
}

/// What `evr views` did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ViewsReport {
    /// The output folder.
    pub out: PathBuf,
    /// Whether a finished views dataset of the same inputs was found and kept.
    pub kept: bool,
    /// Houses rendered (fit + holdout).
    pub houses: usize,
    /// Views in the table.
    pub views: u64,
    /// Bytes of the Parquet files.
    pub bytes: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Attempts to find a free pose looking at some object before a view is given up.
const POSE_TRIES: usize = 64;
/// A view must show its object on at least this share of its pixels.
const MIN_OBJECT_SHARE: f64 = 0.005;

/// Renders (or keeps) the views dataset of `p` with `cfg` in `opts.out`.
pub fn generate_views(
    p: &Profile,
    lists: &HouseLists,
    cfg: &ViewsConfig,
    opts: &ViewsOptions,
    progress: &dyn Progress,
) -> Result<ViewsReport> {
    let t0 = std::time::Instant::now();
    let info = cfg.houses(p, lists)?;
    let mut report = ViewsReport {
        out: opts.out.clone(),
        houses: info.all_houses().count(),
        ..Default::default()
    };
    if let Some(m) = finished(&opts.out, p, &info)? {
        report.kept = true;
        report.views = m.files.iter().map(|f| f.rows).sum();
        report.bytes = m.files.iter().map(|f| f.bytes).sum();
        report.seconds = t0.elapsed().as_secs_f64();
        return Ok(report);
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.workers.max(1))
        .build()
        .map_err(|e| Error::invalid("workers", e.to_string()))?;
    let renders = RendererPool::new(opts.renderer.clone());
    let houses: Vec<&String> = info.all_houses().collect();
    let mut w = ShardWriter::<ViewRecord>::new(
        &opts.out,
        Split::Train,
        WriterOptions::from_config(&p.shards),
    )?;
    progress.start("views", (houses.len() * cfg.views_per_house) as u64);
    // A few houses per worker at a time, appended in house order: the file does not depend on
    // the number of workers, and only those houses' views are in memory.
    for chunk in houses.chunks(opts.workers.max(1) * 2) {
        use rayon::prelude::*;
        let rendered: Vec<Result<Vec<ViewRecord>>> = pool.install(|| {
            chunk
                .par_iter()
                .map(|id| renders.with(|r| house_views(p, cfg, id, r, progress)))
                .collect()
        });
        for views in rendered {
            for v in views? {
                w.append(v)?;
            }
        }
    }
    progress.finish();
    let mut manifest = Manifest::new(p);
    manifest.views = Some(info);
    manifest.add_files(w.finish()?);
    manifest.save(&opts.out.join(MANIFEST_FILE))?;
    report.views = manifest.files.iter().map(|f| f.rows).sum();
    report.bytes = manifest.files.iter().map(|f| f.bytes).sum();
    report.seconds = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// The manifest of a finished views dataset of the same inputs in `dir` (its files checked
/// against it), None for a folder without one. A folder holding another dataset is refused.
fn finished(dir: &Path, p: &Profile, info: &ViewsInfo) -> Result<Option<Manifest>> {
    let path = dir.join(MANIFEST_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let m = Manifest::load_dir(dir)?;
    if m.views.as_ref() != Some(info) || &m.profile != p {
        return Err(Error::invalid(
            "--out",
            format!(
                "{} holds another dataset (not the views of profile {} with this config); \
                 choose another --out",
                dir.display(),
                p.name
            ),
        ));
    }
    match m.verify_files(dir) {
        Ok(()) => Ok(Some(m)),
        Err(e) => {
            tracing::warn!("re-rendering the views: {e}");
            Ok(None)
        }
    }
}

/// The views of one house, in view order.
fn house_views(
    p: &Profile,
    cfg: &ViewsConfig,
    id: &str,
    r: &mut Renderer,
    progress: &dyn Progress,
) -> Result<Vec<ViewRecord>> {
    let world = World::generate(p, id)?;
    let gs = r.upload(&build_scene(&world.house))?;
    let mut rng = Rng::derived(p.seed, &format!("views/{id}"), 0);
    let objects = Objects::of(&world);
    let mut out = Vec::with_capacity(cfg.views_per_house);
    for k in 0..cfg.views_per_house {
        let (pose, frame) =
            draw_view(p, &world, &objects, cfg, r, &gs, &mut rng)?.ok_or_else(|| {
                Error::Render(format!(
                    "{id}: no free pose sees any object ({POSE_TRIES} tries)"
                ))
            })?;
        out.push(view_record(p, &world, id, k, pose, &frame)?);
        progress.inc(1);
    }
    Ok(out)
}

/// Draws poses until one shows the object it looks at on at least [`MIN_OBJECT_SHARE`] of
/// the frame (a wall may stand between a free pose and its object); the pose and its frame.
fn draw_view(
    p: &Profile,
    world: &World,
    objects: &Objects,
    cfg: &ViewsConfig,
    r: &mut Renderer,
    gs: &GpuScene,
    rng: &mut Rng,
) -> Result<Option<(Pose, Frame)>> {
    for _ in 0..POSE_TRIES {
        let Some((pose, object)) = draw_pose(world, objects, cfg, rng) else {
            return Ok(None);
        };
        let frame = r.render(gs, &p.camera, &pose, None)?;
        let seen = frame.ids.iter().filter(|&&i| i == object).count();
        if seen as f64 >= MIN_OBJECT_SHARE * frame.ids.len() as f64 {
            return Ok(Some((pose, frame)));
        }
    }
    Ok(None)
}

/// A house's objects split once into targets and clutter, for every draw of its views.
struct Objects<'a> {
    targets: Vec<&'a Object>,
    clutter: Vec<&'a Object>,
}

impl<'a> Objects<'a> {
    fn of(world: &'a World) -> Objects<'a> {
        let (targets, clutter) = world
            .house
            .objects
            .iter()
            .partition(|o| matches!(o.kind, Kind::Target(_)));
        Objects { targets, clutter }
    }
}

/// A free pose looking at an object of the house (a target with `target_share`), and that
/// object's instance id.
fn draw_pose(
    world: &World,
    objects: &Objects,
    cfg: &ViewsConfig,
    rng: &mut Rng,
) -> Option<(Pose, u32)> {
    let (targets, clutter) = (&objects.targets, &objects.clutter);
    let [lo, hi] = cfg.distance_m;
    for _ in 0..POSE_TRIES {
        let from = if !targets.is_empty() && (clutter.is_empty() || rng.chance(cfg.target_share)) {
            targets
        } else if !clutter.is_empty() {
            clutter
        } else {
            return None;
        };
        let o = rng.pick(from);
        let centre = (o.center[0], o.center[1]);
        let jitter = (0.0, cfg.yaw_jitter_deg);
        if let Some(pose) = sample_pose_near(&world.grid, rng, centre, (lo, hi), jitter, 8) {
            return Some((pose, object_id(o.index)));
        }
    }
    None
}

/// One row: the frame encoded as the profile's episodes are, the labels and depth as PNGs.
fn view_record(
    p: &Profile,
    world: &World,
    house: &str,
    k: usize,
    pose: Pose,
    frame: &Frame,
) -> Result<ViewRecord> {
    let planes = DensePlanes {
        width: frame.width,
        height: frame.height,
        labels: frame.ids.iter().map(|&id| dense_label(world, id)).collect(),
        depth_mm: frame
            .depth
            .iter()
            .map(|&d| (d * 1000.0).round().clamp(0.0, u16::MAX as f32) as u16)
            .collect(),
    };
    let (labels, depth) = planes.encode()?;
    let view_id = format!("{house}/v{k:04}");
    let image = codec::encode_rgb(
        &frame.rgb,
        frame.width,
        frame.height,
        p.shards.image_format,
        p.shards.jpeg_quality,
    )?;
    Ok(ViewRecord {
        split: Split::Train,
        house_id: house.to_string(),
        pose,
        image: FrameImage {
            bytes: image,
            path: Some(format!(
                "{view_id}.{}",
                codec::extension(p.shards.image_format)
            )),
        },
        labels: FrameImage {
            bytes: labels,
            path: None,
        },
        depth_mm: FrameImage {
            bytes: depth,
            path: None,
        },
        view_id,
    })
}

/// The dense class of a pixel showing instance `id` (walls, floors, ceilings and nothing are
/// structure).
fn dense_label(world: &World, id: u32) -> u8 {
    let kind = if id == ID_NONE {
        None
    } else {
        world.house.objects.get(id as usize - 1).map(|o| o.kind)
    };
    DenseClass::of(kind).index()
}
