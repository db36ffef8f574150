//! Vulkan (lavapipe) and GL (EGL, llvmpipe) give the same ids, masks and depth.
//!
//! This runs without libtest's harness, on the main thread alone: libglvnd frees a thread's EGL
//! state when that thread exits, and with other threads rendering at the time that teardown
//! crashes now and then (gfx-rs/wgpu#4285; one CI run of this suite died of it with SIGSEGV
//! while the check sat among the generator's unit tests). A GL context on the main thread lives
//! until the process ends, which is how wgpu's own GL tests stay green.
use evr_core::camera::CameraConfig;
use evr_core::pose::Pose;
use evr_generator::render::{Backend, Renderer, RendererOptions, bench};
use evr_generator::scene::object_id;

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

fn main() {
    let (Some(mut vk), Some(mut gl)) = (renderer(Backend::Vulkan), renderer(Backend::Gl)) else {
        return;
    };
    assert_eq!(vk.backend(), Backend::Vulkan);
    assert_eq!(gl.backend(), Backend::Gl);
    let cam = CameraConfig {
        width: 400,
        height: 320,
        border: 40,
        ..CameraConfig::default()
    };
    let boxes = 12;
    let scene = bench::demo_scene(boxes, 7);
    let (gv, gg) = (
        vk.upload(&scene).expect("upload"),
        gl.upload(&scene).expect("upload"),
    );
    let (mut ties, mut frames, mut seen) = (0, 0, 0);
    // Four headings from each of three points: every box is in some view.
    let poses = bench::demo_poses(3)
        .into_iter()
        .flat_map(|p| (0..4).map(move |q| Pose::new(p.x, p.z, q as f32 * 90.0)));
    for pose in poses {
        for k in 0..boxes {
            let id = object_id(k);
            let a = vk.render(&gv, &cam, &pose, Some(id)).expect("vulkan");
            let b = gl.render(&gg, &cam, &pose, Some(id)).expect("gl");
            frames += 1;
            // GL maps depth through [-1, 1], so two surfaces meeting exactly (a box standing on
            // the floor, two boxes touching) can resolve their contact pixels differently by
            // one ulp. Any other difference is a bug: ids may differ only where both depths
            // agree to 1e-4.
            let diff: Vec<usize> = (0..a.ids.len()).filter(|&i| a.ids[i] != b.ids[i]).collect();
            for &i in &diff {
                let (da, db) = (a.depth[i], b.depth[i]);
                assert!(
                    (da - db).abs() <= 1e-4 * da.max(db),
                    "pose {pose:?} object {id} pixel {i}: ids {} vs {}, depth {da} vs {db}",
                    a.ids[i],
                    b.ids[i]
                );
            }
            // Contact lines are a few pixels long; a shifted raster would differ along every
            // edge of the frame (thousands of pixels).
            assert!(
                diff.len() <= 64,
                "pose {pose:?} object {id}: {} differing id pixels",
                diff.len()
            );
            ties = ties.max(diff.len());
            let (ta, tb) = (
                a.target.as_ref().expect("masks"),
                b.target.as_ref().expect("masks"),
            );
            seen += usize::from(ta.visible.area() > 0);
            let vis_diff = ta.visible.missing(&tb.visible).unwrap_or(u64::MAX)
                + tb.visible.missing(&ta.visible).unwrap_or(u64::MAX);
            assert!(
                vis_diff as usize <= diff.len(),
                "visible masks of {id} differ off ties"
            );
            // The amodal pass has no depth test: identical but for the union with those ties.
            let am_diff = ta.amodal.missing(&tb.amodal).unwrap_or(u64::MAX)
                + tb.amodal.missing(&ta.amodal).unwrap_or(u64::MAX);
            assert!(
                am_diff <= vis_diff,
                "amodal masks of {id} differ by {am_diff} px"
            );
            assert_eq!(ta.amodal_box, tb.amodal_box, "amodal box of {id}");
            let max_dd = a
                .depth
                .iter()
                .zip(&b.depth)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max);
            assert!(
                max_dd < 1e-3 || !diff.is_empty(),
                "object {id}: depth differs by {max_dd}"
            );
        }
    }
    // The mask checks mean something only if many targets are on screen (every frame's ids and
    // depth are compared whatever its target).
    assert!(
        seen * 8 > frames,
        "only {seen} of {frames} frames see their target"
    );
    eprintln!(
        "vulkan vs gl: {frames} frames ({seen} with the target visible) agree; at most {ties} \
         contact-tie pixels differ per frame"
    );
    println!("gl_backend: ok");
}
