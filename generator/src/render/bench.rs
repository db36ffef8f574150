//! Renderer throughput measurement: full frames (RGB + ids + depth read back, plus the target's
//! amodal mask on the canvas) over a list of poses, on 1..N worker threads each owning a
//! [`Renderer`]. The `bench_render` example prints the [`BenchReport`] as one JSON line;
//! `evr bench render` sums it over a profile's houses ([`crate::bench::render`]).
use super::{Renderer, RendererOptions};
use crate::error::{Error, Result};
use crate::scene::{ID_CEILING, ID_FLOOR, ID_WALL, Material, Scene, Surface, object_id};
use evr_core::camera::CameraConfig;
use evr_core::pose::Pose;
use evr_core::rng::Rng;
use glam::Vec3;
use serde::Serialize;
use std::sync::Barrier;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone, Default)]
pub struct BenchOptions {
    /// Backend and adapter of every worker's renderer.
    pub renderer: RendererOptions,
    /// Worker threads, each with its own device (0 counts as 1).
    pub threads: usize,
    /// Target instance id whose amodal mask is rendered per frame; None = the scene's first
    /// object that is not structure (floor, wall, ceiling), if any.
    pub target: Option<u32>,
}

/// One benchmark result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// Backend in use ("vulkan" or "gl").
    pub backend: String,
    /// Adapter description.
    pub adapter: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Canvas border.
    pub border: u32,
    /// Triangles in the scene.
    pub triangles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Frames rendered (all threads together).
    pub frames: usize,
    /// Wall-clock seconds of the rendering (device setup and warm-up excluded).
    pub seconds: f64,
    /// frames / seconds.
    pub frames_per_second: f64,
}

/// Renders every pose once (split across `opts.threads` workers) and times it.
pub fn bench(
    scene: &Scene,
    cam: &CameraConfig,
    poses: &[Pose],
    opts: &BenchOptions,
) -> Result<BenchReport> {
    if poses.is_empty() {
        return Err(Error::invalid("bench", "no poses"));
    }
    let threads = opts.threads.max(1).min(poses.len());
    let target = opts.target.or_else(|| {
        scene
            .objects
            .iter()
            .find(|o| ![ID_FLOOR, ID_WALL, ID_CEILING].contains(&o.id))
            .map(|o| o.id)
    });
    let barrier = Barrier::new(threads + 1);
    // Workers take the next batch of poses from a shared counter, as the generator's workers
    // take the next episode: views differ in cost, and fixed halves left one thread idle at
    // the end (up to a fifth of the wall time with 50 poses each).
    let next = AtomicUsize::new(0);
    let results: Vec<Result<(String, String, usize)>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                let (barrier, next) = (&barrier, &next);
                s.spawn(move || {
                    // Set up (device, upload, shader compilation on the first draw) before the
                    // clock starts; wait at the barrier even on failure so nobody deadlocks.
                    let setup = (|| {
                        let mut r = Renderer::new(&opts.renderer)?;
                        let gs = r.upload(scene)?;
                        r.render(&gs, cam, &poses[0], target)?;
                        Ok::<_, Error>((r, gs))
                    })();
                    barrier.wait();
                    let (mut r, gs) = setup?;
                    // Consume batch by batch, reusing the frame buffers, as a generator would:
                    // holding every frame (~7 MB each at 800×640) would measure page zeroing.
                    let mut frames = 0;
                    let mut out = Vec::new();
                    let n = r.full_batch();
                    loop {
                        let start = next.fetch_add(n, Ordering::Relaxed);
                        if start >= poses.len() {
                            break;
                        }
                        let batch = &poses[start..(start + n).min(poses.len())];
                        r.render_batch_into(&gs, cam, batch, target, &mut out)?;
                        frames += out.len();
                    }
                    Ok((r.backend().name().to_string(), r.adapter_info(), frames))
                })
            })
            .collect();
        barrier.wait();
        let t0 = Instant::now();
        let mut out: Vec<Result<(String, String, usize)>> = handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Error::Render("bench worker panicked".into())))
            })
            .collect();
        let secs = t0.elapsed().as_secs_f64();
        out.push(Ok((String::new(), secs.to_string(), 0)));
        out
    });
    let mut backend = String::new();
    let mut adapter = String::new();
    let mut frames = 0;
    let mut seconds = 0.0;
    let n = results.len();
    for (k, r) in results.into_iter().enumerate() {
        let (b, a, f) = r?;
        if k + 1 == n {
            seconds = a.parse::<f64>().unwrap_or(0.0);
        } else {
            backend = b;
            adapter = a;
            frames += f;
        }
    }
    Ok(BenchReport {
        backend,
        adapter,
        width: cam.width,
        height: cam.height,
        border: cam.border,
        triangles: scene.triangles(),
        threads,
        frames,
        seconds,
        frames_per_second: if seconds > 0.0 {
            frames as f64 / seconds
        } else {
            0.0
        },
    })
}

/// A furnished-room stand-in for a house: a 10 m × 8 m room (floor, ceiling, four walls) and
/// `boxes` pieces of box furniture (12 triangles each) with all surface kinds, deterministic in
/// `seed`. Object ids of the furniture are `object_id(0..boxes)`.
pub fn demo_scene(boxes: usize, seed: u64) -> Scene {
    let mut rng = Rng::new(seed);
    let mut s = Scene::default();
    let mat = |rng: &mut Rng, surface: Surface| Material {
        surface,
        base: [
            rng.range(0.2, 0.9),
            rng.range(0.2, 0.9),
            rng.range(0.2, 0.9),
        ],
        accent: [
            rng.range(0.1, 0.6),
            rng.range(0.1, 0.6),
            rng.range(0.1, 0.6),
        ],
        scale: rng.range(2.0, 8.0),
        seed: rng.next_u64() as u32,
    };
    let (hx, hz, h) = (5.0f32, 4.0f32, 2.7f32);
    let floor = {
        let m = mat(&mut rng, Surface::Tile);
        s.add_material(m)
    };
    let wall = {
        let m = mat(&mut rng, Surface::Paint);
        s.add_material(m)
    };
    s.begin_object(ID_FLOOR, None);
    s.add_box(
        Vec3::new(0.0, -0.05, 0.0),
        Vec3::new(hx, 0.05, hz),
        0.0,
        Vec3::ZERO,
        ID_FLOOR,
        floor,
        &[],
    );
    s.end_object();
    s.begin_object(ID_CEILING, None);
    s.add_box(
        Vec3::new(0.0, h + 0.05, 0.0),
        Vec3::new(hx, 0.05, hz),
        0.0,
        Vec3::ZERO,
        ID_CEILING,
        wall,
        &[],
    );
    s.end_object();
    s.begin_object(ID_WALL, None);
    for (c, half) in [
        (
            Vec3::new(-hx - 0.05, h / 2.0, 0.0),
            Vec3::new(0.05, h / 2.0, hz),
        ),
        (
            Vec3::new(hx + 0.05, h / 2.0, 0.0),
            Vec3::new(0.05, h / 2.0, hz),
        ),
        (
            Vec3::new(0.0, h / 2.0, -hz - 0.05),
            Vec3::new(hx, h / 2.0, 0.05),
        ),
        (
            Vec3::new(0.0, h / 2.0, hz + 0.05),
            Vec3::new(hx, h / 2.0, 0.05),
        ),
    ] {
        s.add_box(c, half, 0.0, Vec3::ZERO, ID_WALL, wall, &[]);
    }
    s.end_object();
    for k in 0..boxes {
        // Wood, Fabric, … Carpet, then Paint: the demo furniture order since the first bench.
        let surface = Surface::ALL[(k + 1) % Surface::ALL.len()];
        let m = mat(&mut rng, surface);
        let m = s.add_material(m);
        let id = object_id(k);
        let half = Vec3::new(
            rng.range(0.1, 0.5),
            rng.range(0.1, 0.6),
            rng.range(0.1, 0.5),
        );
        let c = Vec3::new(
            rng.range(-hx + 0.5, hx - 0.5),
            half.y,
            rng.range(-hz + 0.5, hz - 0.5),
        );
        s.begin_object(id, None);
        s.add_box(c, half, rng.range(0.0, 3.1), c, id, m, &[]);
        s.end_object();
    }
    s
}

/// `n` poses on a circle of radius 2 m around the room centre, turning as they go.
pub fn demo_poses(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|k| {
            let a = k as f32 / n.max(1) as f32 * std::f32::consts::TAU;
            Pose::new(2.0 * a.cos(), 1.5 * a.sin(), k as f32 * 7.0)
        })
        .collect()
}
