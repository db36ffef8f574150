//! Smoke test: both toolchains work on this machine — one real wgpu frame of a generated house
//! and one libtorch forward pass.
use evr_core::profile::Profile;
use evr_core::rng::Rng;
use evr_generator::house::build_scene;
use evr_generator::nav::sample_pose_near;
use evr_generator::render::{Renderer, RendererOptions};
use evr_generator::world::World;

#[test]
fn wgpu_renders_a_house_frame() {
    let manifests = evr_core::profile::default_manifests_dir();
    let p = Profile::resolve("fixture", &manifests).unwrap();
    let w = World::generate(&p, "house-0000").unwrap();
    let (h, g) = (&w.house, &w.grid);
    let bed = h
        .targets(evr_core::categories::Category::Bed)
        .next()
        .unwrap();
    let pose = sample_pose_near(
        g,
        &mut Rng::new(1),
        (bed.center[0], bed.center[1]),
        (1.5, 4.0),
        (0.0, 0.0),
        500,
    )
    .unwrap();
    let mut r = Renderer::new(&RendererOptions::default()).unwrap();
    let gs = r.upload(&build_scene(h)).unwrap();
    let f = r.render(&gs, &p.camera, &pose, Some(bed.id())).unwrap();
    assert_eq!(f.rgb.len(), (p.camera.width * p.camera.height * 3) as usize);
    // A real image: not one flat colour, and every pixel sees some surface indoors.
    let first = &f.rgb[..3];
    assert!(f.rgb.chunks(3).any(|px| px != first));
    assert!(f.ids.iter().all(|&id| id != evr_generator::scene::ID_NONE));
    let t = f.target.unwrap();
    assert!(t.amodal_area >= t.visible_area);
}

#[test]
fn tch_forward_pass() {
    let d = evr_trainer::device::best_device();
    let x = tch::Tensor::randn([2, 3, 16, 16], (tch::Kind::Float, d));
    let y = x.relu().mean(tch::Kind::Float);
    assert!(y.double_value(&[]) > 0.0);
}
