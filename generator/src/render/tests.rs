//! Tests on real renders (lavapipe / llvmpipe): geometry against the analytic camera model,
//! mask invariants, determinism (Vulkan against GL: tests/gl_backend.rs).
use super::*;
use crate::scene::{ID_NONE, Material, Surface};
use glam::{Mat3, Vec3, Vec4};

fn renderer(backend: Backend) -> Option<Renderer> {
    match Renderer::new(&RendererOptions {
        backend,
        adapter_filter: None,
    }) {
        Ok(r) => {
            eprintln!("renderer: {}", r.adapter_info());
            Some(r)
        }
        Err(e) => {
            eprintln!("SKIP: no {} adapter: {e}", backend.name());
            None
        }
    }
}

/// A box as the tests describe it: centre, half extents, yaw about y.
#[derive(Clone, Copy)]
struct B {
    c: Vec3,
    half: Vec3,
    yaw: f32,
}

impl B {
    fn corners(&self) -> Vec<Vec3> {
        let rot = Mat3::from_rotation_y(self.yaw);
        let mut v = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    v.push(self.c + rot * (Vec3::new(sx, sy, sz) * self.half));
                }
            }
        }
        v
    }
}

fn scene_of(boxes: &[B]) -> Scene {
    let mut s = Scene::default();
    for (k, b) in boxes.iter().enumerate() {
        let m = s.add_material(Material {
            surface: [
                Surface::Wood,
                Surface::Fabric,
                Surface::Tile,
                Surface::Metal,
            ][k % 4],
            base: [0.6, 0.4, 0.3],
            accent: [0.2, 0.3, 0.5],
            scale: 4.0,
            seed: k as u32,
        });
        let id = crate::scene::object_id(k);
        s.begin_object(id, None);
        s.add_box(b.c, b.half, b.yaw, b.c, id, m, &[]);
        s.end_object();
    }
    s
}

/// Area of the convex hull of 2-D points (the silhouette of a convex box).
fn hull_area(mut p: Vec<(f64, f64)>) -> f64 {
    p.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    let n = hull.len();
    (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum::<f64>()
        .abs()
        / 2.0
}

/// Depth along the view axis where the ray through pixel centre (u, v) first hits box `b`.
fn ray_box_depth(cam: &CameraConfig, pose: &Pose, b: &B, u: u32, v: u32) -> Option<f32> {
    let f = cam.focal_px();
    let dir_cam = Vec3::new(
        (u as f32 + 0.5 - cam.width as f32 / 2.0) / f,
        -(v as f32 + 0.5 - cam.height as f32 / 2.0) / f,
        -1.0,
    );
    let inv = cam.view(pose).inverse();
    let o = cam.eye(pose);
    let d = (inv * Vec4::new(dir_cam.x, dir_cam.y, dir_cam.z, 0.0)).truncate();
    // Slab test in the box frame; t is in units of dir_cam, whose view-axis length is 1.
    let rot_inv = Mat3::from_rotation_y(-b.yaw);
    let (lo, ld) = (rot_inv * (o - b.c), rot_inv * d);
    let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
    for k in 0..3 {
        let (a, c) = ((-b.half[k] - lo[k]) / ld[k], (b.half[k] - lo[k]) / ld[k]);
        t0 = t0.max(a.min(c));
        t1 = t1.min(a.max(c));
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

fn cluttered() -> Vec<B> {
    vec![
        B {
            c: Vec3::new(0.0, 0.8, -5.0),
            half: Vec3::new(0.8, 0.8, 0.4),
            yaw: 0.3,
        },
        B {
            c: Vec3::new(0.6, 1.0, -3.5),
            half: Vec3::new(0.3, 0.5, 0.3),
            yaw: 0.9,
        },
        B {
            c: Vec3::new(-0.5, 1.4, -3.0),
            half: Vec3::new(0.4, 0.2, 0.2),
            yaw: -0.4,
        },
        B {
            c: Vec3::new(0.1, 1.2, -2.2),
            half: Vec3::new(0.15, 0.15, 0.15),
            yaw: 0.7,
        },
        B {
            c: Vec3::new(-1.6, 0.9, -4.0),
            half: Vec3::new(0.6, 0.9, 0.5),
            yaw: 0.1,
        },
        B {
            c: Vec3::new(1.9, 1.1, -4.5),
            half: Vec3::new(0.7, 0.4, 0.6),
            yaw: 1.2,
        },
        B {
            c: Vec3::new(0.0, -0.05, -4.0),
            half: Vec3::new(4.0, 0.05, 4.0),
            yaw: 0.0,
        },
    ]
}

#[test]
fn box_area_and_depth_match_the_camera_model() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let cam = CameraConfig::default();
    let pose = Pose::new(0.2, 0.5, 10.0);
    let b = B {
        c: Vec3::new(0.0, 1.0, -4.0),
        half: Vec3::new(0.5, 0.4, 0.3),
        yaw: 0.4,
    };
    let scene = scene_of(&[b]);
    let gs = r.upload(&scene).expect("upload");
    let frame = r.render(&gs, &cam, &pose, Some(1)).expect("render");
    let t = frame.target.as_ref().expect("target masks");
    let pts: Vec<(f64, f64)> = b
        .corners()
        .iter()
        .map(|p| {
            let (u, v, _) = cam.project(&pose, *p).expect("in front");
            (u as f64, v as f64)
        })
        .collect();
    let analytic = hull_area(pts);
    let rel = (t.visible_area as f64 - analytic).abs() / analytic;
    eprintln!(
        "mask {} px, analytic {analytic:.1} px, rel {rel:.4}",
        t.visible_area
    );
    assert!(
        rel < 0.01,
        "mask area {} vs analytic {analytic}",
        t.visible_area
    );
    assert_eq!(
        t.visible_area, t.amodal_area,
        "unoccluded, inside the image"
    );
    // Depth at the pixel under the projected centre.
    let (u, v, _) = cam.project(&pose, b.c).expect("in front");
    let (u, v) = (u as u32, v as u32);
    let want = ray_box_depth(&cam, &pose, &b, u, v).expect("ray hits the box");
    let got = frame.depth[(v * cam.width + u) as usize];
    eprintln!("depth at ({u},{v}): {got} vs analytic {want}");
    assert!((got - want).abs() < 0.01, "depth {got} vs {want}");
    assert_eq!(frame.ids[(v * cam.width + u) as usize], 1);
}

#[test]
fn amodal_contains_visible_in_clutter_and_paths_agree() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let cam = CameraConfig::default();
    let pose = Pose::new(0.0, 0.0, 0.0);
    let boxes = cluttered();
    let scene = scene_of(&boxes);
    let gs = r.upload(&scene).expect("upload");
    for (k, _) in boxes.iter().enumerate() {
        let id = crate::scene::object_id(k);
        let full = r.render(&gs, &cam, &pose, Some(id)).expect("render");
        let t = full.target.as_ref().expect("masks");
        let m = r.target_masks(&gs, &cam, &pose, id).expect("masks");
        eprintln!(
            "object {id}: visible {} amodal {} visibility {:.3} fixups {}",
            t.visible_area, t.amodal_area, t.visibility, t.amodal_fixups
        );
        assert!(t.visible_area > 0, "object {id} is in view");
        let in_image = t
            .amodal
            .crop(cam.border as i64, cam.border as i64, cam.width, cam.height);
        assert!(in_image.contains(&t.visible));
        // The raw alone-drawn pass must already cover the visible mask but for rounding on a
        // handful of edge pixels.
        assert!(
            t.amodal_fixups <= 2 + t.visible_area / 1000,
            "fixups {}",
            t.amodal_fixups
        );
        assert!(t.visibility <= 1.0);
        assert!(
            &m == t,
            "mask-only path disagrees: {} vs {} visible px",
            m.visible_area,
            t.visible_area
        );
    }
    // Occlusion is real in this view: the back box is partly hidden.
    let back = r.target_masks(&gs, &cam, &pose, 1).expect("masks");
    assert!(back.visibility < 0.95, "visibility {}", back.visibility);
}

#[test]
fn unoccluded_visible_is_amodal_within_image_and_straddling_box_is_right() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let cam = CameraConfig::default();
    let pose = Pose::new(0.0, 0.0, 0.0);
    // Straddles the right and bottom image edges.
    let b = B {
        c: Vec3::new(1.5, 0.2, -3.5),
        half: Vec3::new(0.5, 0.4, 0.4),
        yaw: 0.5,
    };
    let scene = scene_of(&[b]);
    let gs = r.upload(&scene).expect("upload");
    let t = r.target_masks(&gs, &cam, &pose, 1).expect("masks");
    let in_image = t
        .amodal
        .crop(cam.border as i64, cam.border as i64, cam.width, cam.height);
    let diff = in_image.missing(&t.visible).unwrap_or(u64::MAX)
        + t.visible.missing(&in_image).unwrap_or(u64::MAX);
    eprintln!(
        "visible {} amodal {} in-image amodal {} diff {diff} fixups {}",
        t.visible_area,
        t.amodal_area,
        in_image.area(),
        t.amodal_fixups
    );
    assert_eq!(diff, 0, "visible == amodal ∩ image");
    assert!(
        t.amodal_area > in_image.area() + 100,
        "amodal pixels in the border band"
    );
    let pts: Vec<(f32, f32)> = b
        .corners()
        .iter()
        .map(|p| {
            let (u, v, _) = cam.project(&pose, *p).expect("in front");
            (u, v)
        })
        .collect();
    let min_u = pts.iter().map(|p| p.0).fold(f32::INFINITY, f32::min);
    let max_u = pts.iter().map(|p| p.0).fold(f32::NEG_INFINITY, f32::max);
    let min_v = pts.iter().map(|p| p.1).fold(f32::INFINITY, f32::min);
    let max_v = pts.iter().map(|p| p.1).fold(f32::NEG_INFINITY, f32::max);
    assert!(
        max_u > cam.width as f32 && max_v > cam.height as f32,
        "box straddles the edges"
    );
    let (cw, ch) = (cam.width + cam.border, cam.height + cam.border);
    assert!(
        max_u < cw as f32 && max_v < ch as f32,
        "box stays on the canvas"
    );
    let want = [min_u, min_v, max_u, max_v];
    let got = t.amodal_box.expect("amodal box").to_array();
    eprintln!("amodal box {got:?} vs projected corners {want:?}");
    for k in 0..4 {
        assert!(
            (got[k] - want[k]).abs() <= 1.0,
            "coord {k}: {} vs {}",
            got[k],
            want[k]
        );
    }
    let vb = t.visible_box.expect("visible box");
    assert_eq!(vb.x1, cam.width as f32);
    assert_eq!(vb.y1, cam.height as f32);
}

#[test]
fn background_agrees_between_ids_and_depth_and_rgb_is_deterministic() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let cam = CameraConfig {
        width: 320,
        height: 256,
        border: 32,
        ..CameraConfig::default()
    };
    let pose = Pose::new(0.0, 0.0, 5.0);
    let scene = scene_of(&cluttered()[..6]);
    let gs = r.upload(&scene).expect("upload");
    let f = r.render(&gs, &cam, &pose, None).expect("render");
    assert_eq!(f.rgb.len(), (cam.width * cam.height * 3) as usize);
    let mut bg = 0;
    for ((id, d), c) in f.ids.iter().zip(&f.depth).zip(f.rgb.chunks_exact(3)) {
        if *id == ID_NONE {
            bg += 1;
            assert_eq!(*d, 0.0);
            assert_eq!(c, [0, 0, 0], "background is black");
        } else {
            assert!(*d >= evr_core::camera::NEAR_M && d.is_finite(), "depth {d}");
        }
    }
    assert!(
        bg > 0 && bg < f.ids.len(),
        "both background and objects in view"
    );
    // Colour and depth targets are not cleared between frames: a view drawn after another one
    // (whose pixels cover this one's background) must come out the same.
    let elsewhere = r
        .render(&gs, &cam, &Pose::new(0.5, 0.8, 35.0), None)
        .expect("render");
    assert!(elsewhere.ids != f.ids);
    let again = r.render(&gs, &cam, &pose, None).expect("render");
    assert!(
        f.rgb == again.rgb && f.ids == again.ids && f.depth == again.depth,
        "same renderer, same bytes, nothing left from the previous frame"
    );
    let mut r2 = renderer(Backend::Vulkan).expect("second renderer");
    let gs2 = r2.upload(&scene).expect("upload");
    let other = r2.render(&gs2, &cam, &pose, None).expect("render");
    assert!(f.rgb == other.rgb && f.ids == other.ids && f.depth == other.depth);
    // Batching gives the same frames as one at a time, whatever the batch size (CPU adapters
    // default to 1 pose per submission, GPUs to 8).
    let poses = [
        pose,
        Pose::new(0.3, 0.1, 20.0),
        pose,
        Pose::new(-0.4, 0.2, -15.0),
    ];
    r.set_full_batch(1);
    let single = r.render_batch(&gs, &cam, &poses, Some(2)).expect("batch");
    assert!(single[0].rgb == f.rgb && single[2].rgb == f.rgb && single[1].rgb != f.rgb);
    for n in [3, 8] {
        r.set_full_batch(n);
        let batch = r.render_batch(&gs, &cam, &poses, Some(2)).expect("batch");
        assert!(batch == single, "batch of {n} differs from one at a time");
    }
    // The episode path: the same frames without depth (drawn by the pipelines without the
    // metric-depth target), in buffers reused across calls (a longer call, then a shorter one,
    // then the first again).
    let without_depth = |f: &Frame| Frame {
        depth: Vec::new(),
        ..f.clone()
    };
    let want: Vec<Frame> = single.iter().map(without_depth).collect();
    for ps in [&poses[..], &poses[1..2], &poses[..]] {
        let got = r
            .with_frames(&gs, &cam, ps, 2, |fs| fs.to_vec())
            .expect("with_frames");
        let first = if ps.len() == 1 { 1 } else { 0 };
        assert!(
            got[..] == want[first..first + ps.len()],
            "with_frames differs"
        );
    }
    assert!(
        r.render(&gs2, &cam, &pose, None).is_err(),
        "scene of another renderer"
    );
    assert!(
        r.render(&gs, &cam, &pose, Some(999)).is_err(),
        "unknown target"
    );
}

#[test]
fn sheet_pngs_and_bench_smoke() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let cam = CameraConfig {
        width: 200,
        height: 160,
        border: 20,
        ..CameraConfig::default()
    };
    let scene = bench::demo_scene(30, 7);
    let gs = r.upload(&scene).expect("upload");
    let poses = bench::demo_poses(3);
    let frames = r.render_batch(&gs, &cam, &poses, Some(1)).expect("render");
    let cells: Vec<_> = frames
        .iter()
        .map(|f| sheet::SheetCell::from_frame(f, cam.border))
        .collect();
    let img = sheet::contact_sheet(&cells, 1).expect("sheet");
    assert_eq!(img.height(), cam.canvas_height() + 16);
    assert_eq!(img.width(), 3 * (cam.canvas_width() + 8) + 8);
    let dir = std::env::temp_dir().join(format!("evr-render-test-{}", std::process::id()));
    let written = sheet::save_frame_pngs(&frames[0], &dir, "f0").expect("pngs");
    assert_eq!(written.len(), 5);
    for p in &written {
        assert!(
            std::fs::metadata(p).map(|m| m.len() > 0).unwrap_or(false),
            "{p:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    let rep = bench::bench(
        &scene,
        &cam,
        &bench::demo_poses(8),
        &bench::BenchOptions {
            threads: 2,
            ..Default::default()
        },
    )
    .expect("bench");
    assert_eq!(rep.frames, 8);
    assert!(rep.frames_per_second > 0.0);
    assert!(serde_json::to_string(&rep).is_ok());
}

#[test]
fn every_surface_family_varies_across_a_flat_face() {
    // One box per family, their front faces square to the camera: lighting is constant over a
    // face, so any colour variation is the family's procedural pattern, compiled into its own
    // specialised pipeline (a missing or wrong set of constants leaves a flat colour).
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let cam = CameraConfig {
        width: 640,
        height: 160,
        border: 16,
        hfov_deg: 90.0,
        ..CameraConfig::default()
    };
    let mut s = Scene::default();
    let families = pipelines::SURFACES;
    for (k, &surface) in families.iter().enumerate() {
        let m = s.add_material(Material {
            surface,
            base: [0.7, 0.5, 0.3],
            accent: [0.2, 0.3, 0.6],
            scale: 3.0,
            seed: 7 + k as u32,
        });
        let id = crate::scene::object_id(k);
        let c = Vec3::new(-3.5 + k as f32, cam.height_m, -4.0);
        s.begin_object(id, None);
        s.add_box(c, Vec3::new(0.45, 0.45, 0.1), 0.0, c, id, m, &[]);
        s.end_object();
    }
    let gs = r.upload(&s).expect("upload");
    let f = r
        .render(&gs, &cam, &Pose::new(0.0, 0.0, 0.0), None)
        .expect("render");
    for (k, surface) in families.iter().enumerate() {
        let id = crate::scene::object_id(k);
        let mut colours = std::collections::BTreeSet::new();
        let mut pixels = 0;
        for (i, c) in f.ids.iter().zip(f.rgb.chunks_exact(3)) {
            if *i == id {
                pixels += 1;
                colours.insert([c[0], c[1], c[2]]);
            }
        }
        assert!(pixels > 1000, "{surface:?}: {pixels} pixels in view");
        // Plastic is "almost flat" by design (4% accent); every other family is a pattern.
        let want = if *surface == Surface::Plastic { 2 } else { 12 };
        assert!(
            colours.len() >= want,
            "{surface:?}: {} distinct colours over {pixels} pixels",
            colours.len()
        );
    }
}

/// Full frames drawn from only the triangles that can reach the image (the default) are the
/// frames of every triangle, byte for byte, in generated houses at both profiles' cameras, one
/// pose per submission and eight; and the culling does leave most triangles out of some views.
#[test]
fn culled_full_frames_equal_the_frames_of_every_triangle() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let manifests = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests");
    let lists = evr_core::profile::HouseLists::load(&manifests).expect("house lists");
    let mut fewest = 1.0f64;
    for (name, houses) in [("ci", 2), ("paper", 1)] {
        let p = evr_core::profile::Profile::resolve(name, &manifests).expect("profile");
        let cam = p.camera;
        for id in lists
            .for_profile(&p, evr_core::profile::Split::Train)
            .expect("ids")
            .iter()
            .take(houses)
        {
            let w = crate::world::World::generate(&p, id).expect("house");
            let mut rng = evr_core::rng::Rng::derived(7, "test/cull", w.house.index);
            let target = crate::bench::random_target(&w.house, &mut rng).expect("target");
            let c = (target.center[0], target.center[1]);
            let mut poses: Vec<Pose> = (0..200)
                .filter_map(|_| crate::bench::spawn_like_pose(&p, &w, &mut rng, c))
                .take(6)
                .collect();
            // Views away from the target too: the same places turned round.
            let turned: Vec<Pose> = poses
                .iter()
                .map(|q| Pose::new(q.x, q.z, q.yaw_deg + 150.0))
                .collect();
            poses.extend(turned);
            let gs = r
                .upload(&crate::house::build_scene(&w.house))
                .expect("upload");
            let total = gs.cpu_sorted.len() as f64;
            for q in &poses {
                let mut codes = Vec::new();
                let mut kept = Vec::new();
                window::outcodes(
                    &cam,
                    q,
                    window::Window::full(cam.width, cam.height),
                    &gs.positions,
                    &mut codes,
                );
                window::keep_into(&gs.cpu_sorted, &codes, None, &mut kept);
                fewest = fewest.min(kept.len() as f64 / total);
            }
            for n in [1, 8] {
                r.set_full_batch(n);
                r.set_full_culling(false);
                let every = r
                    .render_batch(&gs, &cam, &poses, Some(target.id()))
                    .expect("render");
                r.set_full_culling(true);
                let culled = r
                    .render_batch(&gs, &cam, &poses, Some(target.id()))
                    .expect("render");
                for (k, (a, b)) in every.iter().zip(&culled).enumerate() {
                    assert!(
                        a == b,
                        "{name} {id} pose {k} ({:?}), batch {n}: culled frame differs",
                        poses[k]
                    );
                }
                let episode = r
                    .with_frames(&gs, &cam, &poses, target.id(), |fs| fs.to_vec())
                    .expect("with_frames");
                assert!(
                    episode
                        .iter()
                        .zip(&every)
                        .all(|(e, a)| e.rgb == a.rgb && e.ids == a.ids)
                );
            }
        }
    }
    assert!(
        fewest < 0.5,
        "every view kept {:.0} % of the triangles or more",
        fewest * 100.0
    );
}

/// Frames and masks with sight-line culling (walls hide the rooms no doorway opens onto and the
/// parts of rooms outside the doorways' wedges) equal those without it, byte for byte, in
/// generated houses at both profiles' cameras: from every doorway (in it and either side of it,
/// looking four ways) and from free poses across each house. And it does leave triangles out.
#[test]
fn sight_culled_frames_equal_the_frames_without_it() {
    let Some(mut r) = renderer(Backend::Vulkan) else {
        return;
    };
    let manifests = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../manifests");
    let lists = evr_core::profile::HouseLists::load(&manifests).expect("house lists");
    let (mut with, mut without, mut poses_seen) = (0usize, 0usize, 0usize);
    for (name, houses) in [("ci", 3), ("paper", 1)] {
        let p = evr_core::profile::Profile::resolve(name, &manifests).expect("profile");
        let cam = p.camera;
        for id in lists
            .for_profile(&p, evr_core::profile::Split::Test)
            .expect("ids")
            .iter()
            .take(houses)
        {
            let w = crate::world::World::generate(&p, id).expect("house");
            let mut rng = evr_core::rng::Rng::derived(11, "test/sight", w.house.index);
            let target = crate::bench::random_target(&w.house, &mut rng).expect("target");
            let mut poses = Vec::new();
            for (k, d) in w.house.doors.iter().enumerate() {
                let mid = (d.from + d.to) / 2.0;
                for off in [0.0, -0.3, 0.3] {
                    let (x, z) = if d.vertical {
                        (d.at + off, mid)
                    } else {
                        (mid, d.at + off)
                    };
                    if w.grid.is_free(x, z) {
                        for q in 0..4 {
                            poses.push(Pose::new(x, z, 10.0 + 37.0 * k as f32 + 90.0 * q as f32));
                        }
                    }
                }
            }
            let b = w.house.bounds;
            let mut free = 0;
            for _ in 0..400 {
                let (x, z) = (rng.range(b.x0, b.x1), rng.range(b.z0, b.z1));
                if w.grid.is_free(x, z) {
                    poses.push(Pose::new(x, z, rng.range(0.0, 360.0)));
                    free += 1;
                    if free == 24 {
                        break;
                    }
                }
            }
            let gs = r
                .upload(&crate::house::build_scene(&w.house))
                .expect("upload");
            assert!(!gs.cells.is_empty(), "{id}: a house has rooms");
            r.set_sight_culling(false);
            let plain = r
                .render_batch(&gs, &cam, &poses, Some(target.id()))
                .expect("render");
            let plain_masks = r
                .target_masks_batch(&gs, &cam, &poses, target.id())
                .expect("masks");
            r.set_sight_culling(true);
            let culled = r
                .render_batch(&gs, &cam, &poses, Some(target.id()))
                .expect("render");
            let culled_masks = r
                .target_masks_batch(&gs, &cam, &poses, target.id())
                .expect("masks");
            for (k, q) in poses.iter().enumerate() {
                assert!(
                    plain[k] == culled[k],
                    "{name} {id} pose {k} ({q:?}): the sight-culled frame differs"
                );
                assert!(
                    plain_masks[k] == culled_masks[k],
                    "{name} {id} pose {k} ({q:?}): the sight-culled masks differ"
                );
                let full = window::Window::full(cam.width, cam.height);
                let mut codes = Vec::new();
                let (mut a, mut c) = (Vec::new(), Vec::new());
                window::outcodes(&cam, q, full, &gs.positions, &mut codes);
                window::keep_into(&gs.cpu_sorted, &codes, None, &mut a);
                let sight = r.sight(&gs, &cam, q).expect("the eye is in a room");
                let seen = Some((gs.sorted_boxes.as_slice(), &sight));
                window::keep_into(&gs.cpu_sorted, &codes, seen, &mut c);
                without += a.len() / 3;
                with += c.len() / 3;
            }
            poses_seen += poses.len();
        }
    }
    eprintln!(
        "sight culling: {poses_seen} poses, {with} of {without} frustum-kept triangles drawn \
         ({:.0} %)",
        100.0 * with as f64 / without.max(1) as f64
    );
    assert!(poses_seen > 100, "only {poses_seen} poses");
    assert!(
        (with as f64) < 0.8 * without as f64,
        "sight culling kept {with} of {without} triangles"
    );
}
