//! `evr render`: one pose of a house rendered to PNGs (RGB, ids, depth, the target's visible
//! and amodal masks) and, on request, its shortest-path episode as a contact sheet — for any
//! pose, or for a dataset instance (its spawn, target and split).
use super::look::save_image;
use crate::episode::{EpisodeSpec, render_episode};
use crate::error::{Error, Result};
use crate::house::build_scene;
use crate::render::{GpuScene, Renderer, RendererOptions, sheet};
use crate::world::World;
use evr_core::actions::Action;
use evr_core::bbox::PixelBox;
use evr_core::pose::Pose;
use evr_core::profile::{Profile, Split};
use evr_core::shards::manifest::{Manifest, TableKind};
use evr_core::shards::read::read_file;
use evr_core::shards::schema::{InstanceRecord, PathKind};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What to render.
#[derive(Debug, Clone)]
pub enum ViewSubject {
    /// A dataset instance (`split/house/category/NN`) of the dataset in `data`: its profile,
    /// spawn, target and split.
    Instance {
        /// Dataset folder.
        data: PathBuf,
        /// Instance id.
        id: String,
    },
    /// A pose of a house under a profile, with an optional target object id.
    Pose {
        /// Profile: image size, camera, seed.
        profile: Box<Profile>,
        /// House id.
        house: String,
        /// Camera pose.
        pose: Pose,
        /// Target object id whose masks are drawn.
        target: Option<u32>,
    },
}

/// The target's masks at the pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetView {
    /// Object id.
    pub id: u32,
    /// Visible pixels.
    pub visible_area: u64,
    /// Amodal pixels (canvas).
    pub amodal_area: u64,
    /// visible / amodal.
    pub visibility: f32,
    /// Box of the visible mask, when visible.
    pub visible_box: Option<PixelBox>,
    /// Box of the amodal mask, when any.
    pub amodal_box: Option<PixelBox>,
}

/// The episode's contact sheet.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeView {
    /// Actions of the unpadded shortest path.
    pub shortest_path: usize,
    /// The episode's actions (padded to T).
    pub actions: Vec<Action>,
    /// The sheet's file.
    pub sheet: PathBuf,
}

/// The frame at the pose and its files.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameView {
    /// The target's masks, when there is a target.
    pub target: Option<TargetView>,
    /// The frame's PNGs.
    pub files: Vec<PathBuf>,
}

/// The resolved subject.
struct Subject {
    profile: Profile,
    world: World,
    pose: Pose,
    target: Option<u32>,
    instance_id: String,
    split: Split,
}

fn resolve(s: &ViewSubject) -> Result<Subject> {
    match s {
        ViewSubject::Instance { data, id } => {
            let manifest = Manifest::load_dir(data)?;
            let inst = find_instance(data, &manifest, id)?;
            let world = World::generate(&manifest.profile, &inst.house_id)?;
            Ok(Subject {
                profile: manifest.profile,
                world,
                pose: inst.spawn,
                target: Some(inst.object_id),
                instance_id: inst.instance_id,
                split: inst.split,
            })
        }
        ViewSubject::Pose {
            profile,
            house,
            pose,
            target,
        } => {
            let world = World::generate(profile, house)?;
            if let Some(id) = target {
                world.object(*id)?;
            }
            Ok(Subject {
                world,
                pose: *pose,
                target: *target,
                // Not a dataset instance: named by its house and pose.
                instance_id: format!("{house}/{}", pose.to_string().replace(',', "_")),
                split: Split::Train,
                profile: (**profile).clone(),
            })
        }
    }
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
    Err(Error::Options {
        option: "--instance".into(),
        message: format!("no instance `{id}` in {}", data.display()),
    })
}

/// A subject with its world uploaded to a renderer, ready to render into an output folder.
pub struct View {
    s: Subject,
    renderer: Renderer,
    scene: GpuScene,
    out: PathBuf,
}

impl View {
    /// Resolves the subject, sets up the renderer with its house, and creates `out`.
    pub fn open(subject: &ViewSubject, out: &Path, renderer: &RendererOptions) -> Result<View> {
        let s = resolve(subject)?;
        let r = Renderer::new(renderer)?;
        tracing::info!("renderer: {}", r.adapter_info());
        let scene = r.upload(&build_scene(&s.world.house))?;
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        Ok(View {
            s,
            renderer: r,
            scene,
            out: out.to_path_buf(),
        })
    }

    /// Renders the pose and writes its PNGs (`frame_*.png`).
    pub fn frame(&mut self) -> Result<FrameView> {
        let s = &self.s;
        let cam = s.profile.camera;
        let frame = self.renderer.render(&self.scene, &cam, &s.pose, s.target)?;
        let files = sheet::save_frame_pngs(&frame, &self.out, "frame")?;
        let target = frame.target.as_ref().map(|t| TargetView {
            id: t.id,
            visible_area: t.visible_area,
            amodal_area: t.amodal_area,
            visibility: t.visibility,
            visible_box: t.visible_box,
            amodal_box: t.amodal_box,
        });
        Ok(FrameView { target, files })
    }

    /// Renders the shortest-path episode from the pose to the target and writes its contact
    /// sheet (`episode.png`).
    pub fn episode(&mut self) -> Result<EpisodeView> {
        let s = &self.s;
        let t = s.target.ok_or_else(|| Error::Options {
            option: "--episode".into(),
            message: "needs --target or --instance".into(),
        })?;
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
        let rec = render_episode(
            &s.world,
            &mut self.renderer,
            &self.scene,
            &s.profile.shards,
            &spec,
        )?;
        let cam = s.profile.camera;
        let img = sheet::episode_sheet(&rec, cam.border, (cam.width / 240).max(1))?;
        let sheet = self.out.join("episode.png");
        save_image(&img, &sheet)?;
        Ok(EpisodeView {
            shortest_path: path.len(),
            actions: rec
                .actions
                .iter()
                .filter_map(|&i| Action::from_index(i))
                .collect(),
            sheet,
        })
    }
}
