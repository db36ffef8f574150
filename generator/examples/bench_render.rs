//! Renderer throughput through `render::bench`: prints one JSON line per configuration.
//!
//! `cargo run --release -p evr-generator --example bench_render -- [--size paper|ci|WxH+B]
//!  [--threads N] [--frames N] [--boxes N] [--backend vulkan|gl|auto] [--adapter NAME]
//!  [--masks]` — `--masks` times the mask-only path (`target_masks_batch`, one thread) instead.
use evr_core::camera::CameraConfig;
use evr_generator::render::bench::{BenchOptions, bench, demo_poses, demo_scene};
use evr_generator::render::{Backend, Renderer, RendererOptions};
use evr_generator::{Error, Result};

fn parse_size(s: &str) -> Result<CameraConfig> {
    let bad = || Error::invalid("size", format!("`{s}` (expected paper, ci or WxH+B)"));
    match s {
        "paper" => Ok(CameraConfig::default()),
        "ci" => Ok(CameraConfig {
            width: 200,
            height: 160,
            border: 20,
            ..CameraConfig::default()
        }),
        _ => {
            let (wh, b) = s.split_once('+').ok_or_else(bad)?;
            let (w, h) = wh.split_once('x').ok_or_else(bad)?;
            Ok(CameraConfig {
                width: w.parse().map_err(|_| bad())?,
                height: h.parse().map_err(|_| bad())?,
                border: b.parse().map_err(|_| bad())?,
                ..CameraConfig::default()
            })
        }
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let num = |name: &str, default: usize| -> Result<usize> {
        get(name).map_or(Ok(default), |v| {
            v.parse()
                .map_err(|_| Error::invalid(name.to_string(), format!("`{v}` is not a number")))
        })
    };
    let cam = parse_size(&get("--size").unwrap_or_else(|| "paper".into()))?;
    let opts = BenchOptions {
        renderer: RendererOptions {
            backend: Backend::parse(&get("--backend").unwrap_or_else(|| "vulkan".into()))?,
            adapter_filter: get("--adapter"),
        },
        threads: num("--threads", 1)?,
        target: None,
    };
    // ~250 boxes + the room: about 3,100 triangles, inside the 2,000–5,000 of a house.
    let scene = demo_scene(num("--boxes", 250)?, 1);
    let poses = demo_poses(num("--frames", 400)?);
    if args.iter().any(|a| a == "--masks") {
        let mut r = Renderer::new(&opts.renderer)?;
        let gs = r.upload(&scene)?;
        r.target_masks_batch(&gs, &cam, &poses[..1], 1)?;
        let t0 = std::time::Instant::now();
        let masks = r.target_masks_batch(&gs, &cam, &poses, 1)?;
        let secs = t0.elapsed().as_secs_f64();
        println!(
            "{{\"path\":\"target_masks\",\"width\":{},\"height\":{},\"border\":{},\"frames\":{},\"seconds\":{secs},\"frames_per_second\":{}}}",
            cam.width,
            cam.height,
            cam.border,
            masks.len(),
            masks.len() as f64 / secs
        );
        return Ok(());
    }
    let report = bench(&scene, &cam, &poses, &opts)?;
    println!(
        "{}",
        serde_json::to_string(&report).map_err(|e| Error::Render(e.to_string()))?
    );
    Ok(())
}
