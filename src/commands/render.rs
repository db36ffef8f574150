//! `evr render`: render one pose of a house (RGB, id map, depth, target masks as PNG), or a
//! whole shortest-path episode as a contact sheet — for any pose, or for a dataset instance.
use anyhow::{Context, Result, anyhow};
use evr_core::actions::Action;
use evr_core::pose::Pose;
use evr_core::profile::{Profile, Split};
use evr_core::shards::manifest::{Manifest, TableKind};
use evr_core::shards::read::read_file;
use evr_core::shards::schema::{InstanceRecord, PathKind};
use evr_generator::episode::{EpisodeSpec, render_episode};
use evr_generator::house::build_scene;
use evr_generator::render::{Backend, Renderer, RendererOptions, sheet};
use evr_generator::world::World;
use std::path::{Path, PathBuf};

/// Renderer selection shared by the commands that render.
#[derive(clap::Args, Clone)]
pub struct RenderArgs {
    /// Graphics backend: vulkan (lavapipe on CPU boxes), gl (EGL) or auto.
    #[arg(long, default_value = "vulkan")]
    pub backend: String,
    /// Only use an adapter whose name contains this (e.g. llvmpipe, NVIDIA).
    #[arg(long)]
    pub adapter: Option<String>,
}

impl RenderArgs {
    /// A renderer as asked, with its adapter logged.
    pub fn renderer(&self) -> Result<Renderer> {
        let opts = self.options()?;
        let r = Renderer::new(&opts)?;
        tracing::info!("renderer: {}", r.adapter_info());
        Ok(r)
    }
    /// The options as asked.
    pub fn options(&self) -> Result<RendererOptions> {
        Ok(RendererOptions {
            backend: Backend::parse(&self.backend)?,
            adapter_filter: self.adapter.clone(),
        })
    }
}

/// Arguments of `evr render`.
#[derive(clap::Args)]
pub struct Args {
    /// Profile (name or path): image size, camera, seed. Ignored with `--instance` (the
    /// dataset's own profile applies).
    #[arg(long, default_value = "paper")]
    profile: String,
    /// House id, e.g. house-0042 (not needed with `--instance`).
    #[arg(long, required_unless_present = "instance")]
    house: Option<String>,
    /// Camera pose "X,Z,YAW" (metres, metres, degrees; yaw 0 faces −z, 90 faces −x); the
    /// instance's spawn with `--instance`.
    #[arg(long, required_unless_present = "instance")]
    pose: Option<String>,
    /// Object id of the target whose visible/amodal masks are drawn: the 1-based `id` of an
    /// object in `evr house --json` (a dataset instance goes to `--instance`).
    #[arg(long, conflicts_with = "instance")]
    target: Option<String>,
    /// A dataset instance id (`split/house/category/NN`): its spawn, target and shortest-path
    /// episode, read from `--data`.
    #[arg(long, requires = "data")]
    instance: Option<String>,
    /// Dataset folder holding `--instance`.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Also render the shortest-path episode from the pose to the target as a contact sheet.
    #[arg(long)]
    episode: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    render: RenderArgs,
}

/// The pose, house and target to render.
struct Subject {
    profile: Profile,
    world: World,
    pose: Pose,
    target: Option<u32>,
    instance_id: String,
    split: Split,
}

fn subject(a: &Args, manifests: &Path) -> Result<Subject> {
    if let (Some(id), Some(data)) = (&a.instance, &a.data) {
        let manifest = Manifest::load_dir(data)?;
        let inst = find_instance(data, &manifest, id)?;
        let world = World::generate(&manifest.profile, &inst.house_id)?;
        return Ok(Subject {
            profile: manifest.profile,
            world,
            pose: inst.spawn,
            target: Some(inst.object_id),
            instance_id: inst.instance_id,
            split: inst.split,
        });
    }
    let profile = Profile::resolve(&a.profile, manifests)?;
    let house = a
        .house
        .as_deref()
        .ok_or_else(|| anyhow!("--house is required"))?;
    let world = World::generate(&profile, house)?;
    let pose_s = a
        .pose
        .as_deref()
        .ok_or_else(|| anyhow!("--pose is required"))?;
    let pose =
        Pose::parse(pose_s).ok_or_else(|| anyhow!("--pose: expected X,Z,YAW, got `{pose_s}`"))?;
    let target = match &a.target {
        None => None,
        Some(t) => {
            let id: u32 = t.parse().map_err(|_| {
                anyhow!(
                    "--target: expected an object id (a number from `evr house --json`), got `{t}`; \
                     for a dataset instance use --instance ID --data DIR"
                )
            })?;
            world.object(id)?;
            Some(id)
        }
    };
    Ok(Subject {
        world,
        pose,
        target,
        instance_id: format!("{house}/{}", pose_s.replace(',', "_")),
        split: Split::Train,
        profile,
    })
}

fn find_instance(data: &Path, m: &Manifest, id: &str) -> Result<InstanceRecord> {
    for f in &m.files {
        if f.table != TableKind::Instances {
            continue;
        }
        let rows: Vec<InstanceRecord> = read_file(&data.join(&f.name))?;
        if let Some(r) = rows.into_iter().find(|r| r.instance_id == id) {
            return Ok(r);
        }
    }
    Err(anyhow!(
        "--instance: no instance `{id}` in {}",
        data.display()
    ))
}

/// Runs the subcommand.
pub fn run(a: Args, manifests: &Path) -> Result<()> {
    let s = subject(&a, manifests)?;
    let mut r = a.render.renderer()?;
    let gs = r.upload(&build_scene(&s.world.house))?;
    let cam = s.profile.camera;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let frame = r.render(&gs, &cam, &s.pose, s.target)?;
    let files = sheet::save_frame_pngs(&frame, &a.out, "frame")?;
    if let Some(t) = &frame.target {
        println!(
            "target {}: visible {} px, amodal {} px, visibility {:.3}, visible box {:?}, amodal box {:?}",
            t.id, t.visible_area, t.amodal_area, t.visibility, t.visible_box, t.amodal_box
        );
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    if a.episode || a.instance.is_some() {
        let t = s
            .target
            .ok_or_else(|| anyhow!("--episode needs --target or --instance"))?;
        let path = s.world.shortest_path(s.pose, t)?;
        let spec = EpisodeSpec {
            instance_id: &s.instance_id,
            split: s.split,
            object_id: t,
            start: s.pose,
            kind: PathKind::Shortest,
            index: 0,
            actions: &path,
        };
        let rec = render_episode(&s.world, &mut r, &gs, &s.profile.shards, &spec)?;
        let img = sheet::episode_sheet(&rec, cam.border, (cam.width / 240).max(1))?;
        let p = a.out.join("episode.png");
        img.save(&p)
            .with_context(|| format!("writing {}", p.display()))?;
        let names: Vec<&str> = rec
            .actions
            .iter()
            .filter_map(|&i| Action::from_index(i).map(|a| a.name()))
            .collect();
        println!(
            "episode ({} shortest-path actions): {}",
            path.len(),
            names.join(" ")
        );
        println!("wrote {}", p.display());
    }
    Ok(())
}
