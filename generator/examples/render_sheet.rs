//! Renders a few poses of the demo room and writes a contact sheet and the first frame's PNGs.
//!
//! `cargo run --release -p evr-generator --example render_sheet -- OUT_DIR`
use evr_core::camera::CameraConfig;
use evr_generator::render::bench::{demo_poses, demo_scene};
use evr_generator::render::sheet::{SheetCell, contact_sheet, save_frame_pngs, save_rgb_png};
use evr_generator::render::{Renderer, RendererOptions};
use evr_generator::{Error, Result};
use std::path::PathBuf;

fn main() -> Result<()> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "render-demo".into()),
    );
    let cam = CameraConfig::default();
    let mut r = Renderer::new(&RendererOptions::default())?;
    eprintln!("adapter: {}", r.adapter_info());
    let scene = demo_scene(60, 3);
    let gs = r.upload(&scene)?;
    let poses = demo_poses(4);
    let frames = r.render_batch(&gs, &cam, &poses, Some(5))?;
    let cells: Vec<SheetCell> = frames
        .iter()
        .map(|f| SheetCell::from_frame(f, cam.border))
        .collect();
    let sheet = contact_sheet(&cells, 2)?;
    save_rgb_png(
        &dir.join("sheet.png"),
        sheet.width(),
        sheet.height(),
        sheet.as_raw(),
    )?;
    for p in save_frame_pngs(&frames[0], &dir, "frame0")? {
        println!("{}", p.display());
    }
    let t = frames[0]
        .target
        .as_ref()
        .ok_or_else(|| Error::Render("no target masks".into()))?;
    println!(
        "{} visibility {:.3} visible box {:?} amodal box {:?}",
        dir.join("sheet.png").display(),
        t.visibility,
        t.visible_box,
        t.amodal_box
    );
    Ok(())
}
