//! Synthetic, deterministic shard records (procedural frames and masks) for tests, examples
//! and benchmarks of the storage layer. They satisfy every invariant of [`super::verify`].
use super::codec;
use super::manifest::Manifest;
use super::rle::Rle;
use super::schema::{Difficulty, EpisodeRecord, FrameImage, InstanceRecord, PathKind};
use super::verify::{mask_box, visibility_of};
use super::write::{ShardWriter, WriterOptions};
use crate::categories::Category;
use crate::error::Result;
use crate::pose::Pose;
use crate::profile::{Profile, Split};
use std::path::Path;

/// Masks of one synthetic frame: an ellipse on the canvas, cut by an occluding bar and the
/// image border. Returns (visible RLE, amodal RLE, visible px, amodal px).
fn masks(p: &Profile, seed: u64, j: usize) -> Result<(Rle, Rle, Vec<u8>)> {
    let c = &p.camera;
    let (w, h, b) = (c.width as i64, c.height as i64, c.border as i64);
    let (cw, ch) = (c.canvas_width() as i64, c.canvas_height() as i64);
    let cx = cw as f32 * (0.35 + 0.05 * (seed % 5) as f32) + j as f32 * 2.0;
    let cy = ch as f32 * 0.4;
    let (rx, ry) = (w as f32 * 0.3, h as f32 * 0.4);
    let bar = (cw as f32 * (0.45 + 0.02 * (seed % 3) as f32) + j as f32) as i64;
    let bar_w = (w / 8).max(1) + (seed % 2) as i64 * (w / 5);
    let mut amodal = vec![0u8; (cw * ch) as usize];
    let mut visible = vec![0u8; (w * h) as usize];
    for y in 0..ch {
        for x in 0..cw {
            let (dx, dy) = ((x as f32 + 0.5 - cx) / rx, (y as f32 + 0.5 - cy) / ry);
            if dx * dx + dy * dy <= 1.0 {
                amodal[(y * cw + x) as usize] = 1;
                let (ix, iy) = (x - b, y - b);
                let in_image = ix >= 0 && iy >= 0 && ix < w && iy < h;
                if in_image && !(x >= bar && x < bar + bar_w) {
                    visible[(iy * w + ix) as usize] = 1;
                }
            }
        }
    }
    Ok((
        Rle::encode(&visible, w as u32, h as u32)?,
        Rle::encode(&amodal, cw as u32, ch as u32)?,
        visible,
    ))
}

/// One synthetic instance of `split` (index `n`) with its shortest and random episodes.
pub fn synthetic_instance(
    p: &Profile,
    split: Split,
    n: usize,
) -> Result<(InstanceRecord, Vec<EpisodeRecord>)> {
    let cat = Category::ALL[n % Category::COUNT];
    let house_id = format!("house-{:04}", n / 3);
    let instance_id = format!("{}/{house_id}/{cat}/{:02}", split.name(), n % 3);
    let t = p.nav.steps;
    let (w, h) = (p.camera.width, p.camera.height);
    let seed = n as u64 * 31 + split as u64;
    let shortest: Vec<u8> = (0..(3 + n % 12))
        .map(|k| [0u8, 0, 4, 0, 5, 2][k % 6])
        .collect();
    let spawn = Pose::new(1.0 + n as f32 * 0.1, 2.0, (n as f32 * 37.0) % 360.0);
    let random_paths = p.split(split).random_paths;
    let mut paths: Vec<(PathKind, u32, Vec<u8>)> = vec![(
        PathKind::Shortest,
        0,
        (0..t)
            .map(|k| match shortest.get(k) {
                Some(&a) => a,
                None => 4 + ((k - shortest.len()) % 2) as u8,
            })
            .collect(),
    )];
    for k in 0..random_paths {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(k as u64 + 1);
        let acts = (0..t)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % 6) as u8
            })
            .collect();
        paths.push((PathKind::Random, k, acts));
    }
    // The masks depend only on (instance, frame), so every path shares frame 0.
    let mut frame_masks = Vec::with_capacity(t + 1);
    for j in 0..=t {
        frame_masks.push(masks(p, seed, j)?);
    }
    let mut episodes = Vec::new();
    for (kind, k, actions) in paths {
        let mut e = EpisodeRecord {
            episode_id: format!("{instance_id}/{}-{k}", kind.name()),
            instance_id: instance_id.clone(),
            split,
            house_id: house_id.clone(),
            path_kind: kind,
            path_index: k,
            frames: Vec::new(),
            poses: Vec::new(),
            actions: actions.clone(),
            collided: actions.iter().map(|&a| a == 1).collect(),
            distance_m: Vec::new(),
            visible_mask: Vec::new(),
            amodal_mask: Vec::new(),
            visible_box: Vec::new(),
            amodal_box: Vec::new(),
            visibility: Vec::new(),
        };
        for (j, (vm, am, visible)) in frame_masks.iter().enumerate() {
            let mut px = codec::test_pattern(w, h, seed + j as u64 + k as u64 * 100);
            for (i, &v) in visible.iter().enumerate() {
                if v != 0 {
                    px[i * 3..i * 3 + 3].copy_from_slice(&[200, 40 + 20 * (cat as u8), 60]);
                }
            }
            let fmt = p.shards.image_format;
            e.frames.push(FrameImage {
                bytes: codec::encode_rgb(&px, w, h, fmt, p.shards.jpeg_quality)?,
                path: Some(format!("{}/{j:02}.{}", e.episode_id, codec::extension(fmt))),
            });
            e.poses.push(if j == 0 {
                spawn
            } else {
                Pose::new(spawn.x + 0.01 * j as f32, spawn.z, spawn.yaw_deg + j as f32)
            });
            e.distance_m.push(4.0 - 0.05 * j as f32);
            e.visibility.push(visibility_of(vm.area()?, am.area()?));
            e.visible_box.push(mask_box(vm, 0)?);
            e.amodal_box.push(mask_box(am, p.camera.border)?);
            e.visible_mask.push(vm.clone());
            e.amodal_mask.push(am.clone());
        }
        episodes.push(e);
    }
    let (vm, am, _) = &frame_masks[0];
    let visibility = visibility_of(vm.area()?, am.area()?);
    let inst = InstanceRecord {
        instance_id,
        split,
        house_id,
        object_id: (n * 7 % 50) as u32,
        category: cat,
        difficulty: Difficulty::of(visibility, p.spawn.hard_below),
        visibility,
        spawn,
        distance_m: 4.0,
        visible_box: mask_box(vm, 0)?,
        amodal_box: mask_box(am, p.camera.border)?,
        visible_area: vm.area()? as u32,
        amodal_area: am.area()? as u32,
        shortest_len: shortest.len() as u32,
        shortest_actions: shortest,
        random_paths,
    };
    Ok((inst, episodes))
}

/// Writes a synthetic dataset of `per_split` instances per split into `dir` (instance and
/// episode shards plus `dataset.json`) and returns its manifest.
pub fn write_synthetic_dataset(p: &Profile, dir: &Path, per_split: usize) -> Result<Manifest> {
    let mut m = Manifest::new(p);
    let opts = WriterOptions::from_config(&p.shards);
    for split in Split::ALL {
        let mut iw = ShardWriter::<InstanceRecord>::new(dir, split, opts)?;
        let mut ew = ShardWriter::<EpisodeRecord>::new(dir, split, opts)?;
        for n in 0..per_split {
            let (inst, eps) = synthetic_instance(p, split, n)?;
            iw.append(inst)?;
            for e in eps {
                ew.append(e)?;
            }
        }
        m.add_files(iw.finish()?);
        m.add_files(ew.finish()?);
    }
    m.save_dir(dir)?;
    Ok(m)
}
