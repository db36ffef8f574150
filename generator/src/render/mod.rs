//! Headless wgpu renderer: RGB, instance ids, metric depth and the target's visible and amodal
//! masks for a pose, on lavapipe (Vulkan on the CPU), GL/EGL, or a real GPU when present.
//!
//! One [`Renderer`] owns one device; it is `Send`, so each worker thread owns its own (sharing a
//! device between threads gains nothing on lavapipe). A [`Scene`] is uploaded once as a
//! [`GpuScene`] and reused for every pose of that house. On a GPU several poses share one queue
//! submission and readback map; on a CPU adapter one pose goes at a time, so that its readback
//! is unpacked while still in cache. The design and its measurements: `docs/render.md`.
//! Layout: `pipelines.rs` (shader interface and pipelines), `readback.rs` (buffer layout and
//! unpacking), `sheet.rs` (PNGs), `bench.rs`.
//!
//! Conventions (see [`evr_core::camera`]): ids use [`crate::scene::ID_NONE`] (0) where nothing was
//! hit; depth is metres along the view axis and **0.0 where nothing was hit**; the amodal mask
//! lives on the canvas (image + `border` on every side), boxes are in image pixel coordinates.
pub mod bench;
pub mod lavapipe;
mod pipelines;
mod portal;
mod readback;
pub mod sheet;
#[cfg(test)]
mod tests;
mod window;

use evr_core::bbox::PixelBox;
use evr_core::mask::BoxAcc;
pub use evr_core::mask::Mask;
use pipelines::{FrameUniform, GpuMaterial, Pipelines, SURFACES};
use readback::Slot;
use window::Window;

use crate::error::{Error, Result};
use crate::scene::Scene;
use evr_core::camera::CameraConfig;
use evr_core::pose::Pose;
use glam::{Mat4, Vec3};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Which graphics API to render with; `--backend` and `run.json` name it (`vulkan`, `gl`,
/// `auto`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// Vulkan (lavapipe on a CPU-only machine, the GPU's driver otherwise).
    #[default]
    #[serde(alias = "vk")]
    Vulkan,
    /// OpenGL ES through EGL (Mesa llvmpipe without a GPU); needs no display.
    #[serde(alias = "gles", alias = "egl", alias = "opengl")]
    Gl,
    /// The best adapter of any backend: a real GPU first, Vulkan before GL.
    Auto,
}

impl std::str::FromStr for Backend {
    type Err = Error;

    fn from_str(s: &str) -> Result<Backend> {
        Backend::parse(s)
    }
}

impl Backend {
    /// Parses "vulkan", "gl" (or "gles", "egl") or "auto".
    pub fn parse(s: &str) -> Result<Backend> {
        match s.to_ascii_lowercase().as_str() {
            "vulkan" | "vk" => Ok(Backend::Vulkan),
            "gl" | "gles" | "egl" | "opengl" => Ok(Backend::Gl),
            "auto" => Ok(Backend::Auto),
            other => Err(Error::invalid(
                "backend",
                format!("`{other}` (expected vulkan, gl or auto)"),
            )),
        }
    }
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Vulkan => "vulkan",
            Backend::Gl => "gl",
            Backend::Auto => "auto",
        }
    }
    fn wgpu_backends(self) -> wgpu::Backends {
        match self {
            Backend::Vulkan => wgpu::Backends::VULKAN,
            Backend::Gl => wgpu::Backends::GL,
            Backend::Auto => wgpu::Backends::VULKAN | wgpu::Backends::GL,
        }
    }
}

/// How to pick the adapter.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RendererOptions {
    /// Backend to use.
    pub backend: Backend,
    /// Only adapters whose name contains this (case-insensitive), e.g. "llvmpipe" or "NVIDIA".
    pub adapter_filter: Option<String>,
}

/// Poses per submission for full frames (RGB + ids + depth) on a real GPU: amortises the
/// submit/map round trip (~7 MB of readback a frame at 800×640).
const FULL_BATCH: usize = 8;
/// Poses per submission on the mask-only path on a real GPU (~1.3 MB a pose at 800×640).
const MASK_BATCH: usize = 32;
/// Full frames per submission on a CPU adapter (lavapipe / llvmpipe): the round trip costs
/// next to nothing there, and unpacking a frame while its readback is still in cache beats
/// batching (172 vs 163 frames/s at paper size, docs/benchmarks.md). Masks keep their batch:
/// 1 or 32 measured alike.
const CPU_FULL_BATCH: usize = 1;
const UNIFORM_SLOTS: usize = MASK_BATCH;
/// Gives every renderer a distinct number so a GpuScene is never used on another device.
static NEXT_RENDERER: AtomicU64 = AtomicU64::new(1);

/// A scene uploaded to one renderer's device, reusable for every pose of that house.
pub struct GpuScene {
    renderer: u64,
    vertices: wgpu::Buffer,
    /// Triangles in object order: an object's triangles are one range (the amodal pass).
    indices: wgpu::Buffer,
    /// The same triangles grouped by surface family (the specialised shaded pipelines).
    sorted: wgpu::Buffer,
    /// Range `(first, count)` of each family of [`SURFACES`] in `sorted`.
    surface_ranges: Vec<(u32, u32)>,
    index_count: u32,
    material_bg: wgpu::BindGroup,
    objects: HashMap<u32, (u32, u32)>,
    triangles: usize,
    /// CPU copies for the mask path's windows and culling: vertex positions, the object-order
    /// indices (an object's corners) and the surface-sorted indices (the visible pass).
    positions: Vec<Vec3>,
    cpu_indices: Vec<u32>,
    cpu_sorted: Vec<u32>,
    /// The floor-plane box of each triangle of `cpu_sorted`, and the rooms and doorways they
    /// lie in (empty: no sight-line culling; see `portal.rs`).
    sorted_boxes: Vec<[f32; 4]>,
    cells: Vec<crate::scene::Cell>,
}

impl GpuScene {
    /// Number of triangles uploaded.
    pub fn triangles(&self) -> usize {
        self.triangles
    }
    /// Index range `(first, count)` of the object with instance id `id`.
    pub fn object_range(&self, id: u32) -> Option<(u32, u32)> {
        self.objects.get(&id).copied()
    }
}

/// The target object's masks in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetMasks {
    /// Instance id of the target.
    pub id: u32,
    /// Canvas border in pixels (canvas pixel (u, v) = image pixel (u − border, v − border)).
    pub border: u32,
    /// Visible mask on the image (= ids == id).
    pub visible: Mask,
    /// Amodal mask on the canvas: the target drawn alone with the canvas projection, united
    /// with the visible mask so edge-pixel rounding can never make visibility exceed 1.
    pub amodal: Mask,
    /// Visible pixel count.
    pub visible_area: u64,
    /// Amodal pixel count (canvas).
    pub amodal_area: u64,
    /// Box of the visible mask, image pixels, exclusive ends; None when not visible.
    pub visible_box: Option<PixelBox>,
    /// Box of the amodal mask in image pixel coordinates (may be < 0 or beyond the image).
    pub amodal_box: Option<PixelBox>,
    /// visible_area / amodal_area (0 when the amodal mask is empty).
    pub visibility: f32,
    /// Visible pixels the alone-drawn amodal pass missed before the union (rasterisation
    /// rounding on edges; expected 0 or a handful).
    pub amodal_fixups: u64,
}

impl TargetMasks {
    /// Assembles the masks from the visible mask and the alone-drawn amodal pass, with their
    /// areas and boxes already accumulated while they were read back (one pass over the pixels).
    /// The planes may be windows of the image and canvas: `vis_at` and `raw_at` are their
    /// top-left pixels there ((0, 0) for whole planes).
    #[allow(clippy::too_many_arguments)]
    fn new(
        id: u32,
        border: u32,
        visible: Mask,
        vis: BoxAcc,
        vis_at: (u32, u32),
        raw_amodal: Mask,
        raw: BoxAcc,
        raw_at: (u32, u32),
    ) -> TargetMasks {
        let mut amodal = raw_amodal;
        let b = border as i32;
        let amodal_fixups = if vis.area > 0 {
            // Where the visible plane's corner falls in the amodal plane.
            let dx = vis_at.0 as i64 + border as i64 - raw_at.0 as i64;
            let dy = vis_at.1 as i64 + border as i64 - raw_at.1 as i64;
            amodal.union_at(&visible, dx, dy)
        } else {
            0
        };
        let visible_box = vis.bbox((vis_at.0 as i32, vis_at.1 as i32));
        let raw_box = raw.bbox((raw_at.0 as i32 - b, raw_at.1 as i32 - b));
        let amodal_box = match (raw_box, visible_box) {
            (Some(r), Some(v)) if amodal_fixups > 0 => Some(r.hull(&v)),
            (None, v) => v,
            (r, _) => r,
        };
        let amodal_area = raw.area + amodal_fixups;
        TargetMasks {
            id,
            border,
            visible_box,
            amodal_box,
            visibility: if amodal_area == 0 {
                0.0
            } else {
                vis.area as f32 / amodal_area as f32
            },
            amodal_fixups,
            visible_area: vis.area,
            amodal_area,
            visible,
            amodal,
        }
    }
}

/// What spawn sampling needs of the target in a view: [`TargetMasks`] without the planes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetStats {
    /// Visible pixel count.
    pub visible_area: u64,
    /// Amodal pixel count (canvas).
    pub amodal_area: u64,
    /// Box of the visible mask, image pixels, exclusive ends; None when not visible.
    pub visible_box: Option<PixelBox>,
    /// Box of the amodal mask in image pixel coordinates (may be < 0 or beyond the image).
    pub amodal_box: Option<PixelBox>,
    /// visible_area / amodal_area (0 when the amodal mask is empty).
    pub visibility: f32,
    /// Visible pixels the alone-drawn amodal pass missed before the union.
    pub amodal_fixups: u64,
}

impl From<&TargetMasks> for TargetStats {
    fn from(m: &TargetMasks) -> TargetStats {
        TargetStats {
            visible_area: m.visible_area,
            amodal_area: m.amodal_area,
            visible_box: m.visible_box,
            amodal_box: m.amodal_box,
            visibility: m.visibility,
            amodal_fixups: m.amodal_fixups,
        }
    }
}

/// One rendered view.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// RGB8, row-major, `width × height × 3`.
    pub rgb: Vec<u8>,
    /// Instance id per pixel ([`crate::scene::ID_NONE`] where nothing).
    pub ids: Vec<u32>,
    /// Metres along the view axis per pixel; 0.0 where nothing was hit. Empty from
    /// [`Renderer::with_frames`], which does not read depth back.
    pub depth: Vec<f32>,
    /// The target's masks when a target was asked for.
    pub target: Option<TargetMasks>,
}

/// Textures and the readback buffer for one camera size.
struct Targets {
    key: (u32, u32, u32),
    colour: wgpu::Texture,
    ids: wgpu::Texture,
    depth_m: wgpu::Texture,
    _depth: wgpu::Texture,
    visible: wgpu::Texture,
    cover: wgpu::Texture,
    /// Views of colour, ids, metric depth, depth buffer, visible, cover.
    views: [wgpu::TextureView; 6],
    readback: wgpu::Buffer,
}

/// One draw of a render pass: a pipeline over an index range of one of the scene's buffers,
/// or (no buffer) over a range of vertex numbers alone.
#[derive(Clone, Copy)]
struct Draw<'a> {
    pipeline: &'a wgpu::RenderPipeline,
    indices: Option<&'a wgpu::Buffer>,
    range: (u32, u32),
}

/// A headless renderer owning one wgpu device.
pub struct Renderer {
    uid: u64,
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    pipelines: Pipelines,
    uniforms: wgpu::Buffer,
    uniform_stride: u64,
    uniform_bg: wgpu::BindGroup,
    /// Poses per submission: full frames, masks.
    batch: (usize, usize),
    targets: Option<Targets>,
    /// Validation errors reported by wgpu; turned into [`Error::Render`] instead of panics.
    errors: Arc<Mutex<Vec<String>>>,
    /// Index buffer of the culled triangles (grown as needed) and its CPU side.
    culled: Option<wgpu::Buffer>,
    /// Whether full frames draw only the triangles that can reach the image (the default; the
    /// same pixels, switched off by the test that shows it).
    full_culling: bool,
    /// Whether the culling also leaves out what walls hide from the eye (scenes with rooms;
    /// see `portal.rs`).
    sight_culling: bool,
    culled_cpu: Vec<u32>,
    /// Per-vertex outcodes, scratch of the culling.
    codes: Vec<u8>,
    /// Frames of [`Renderer::with_frames`], kept so their buffers are reused.
    frames: Vec<Frame>,
}

const _: () = {
    // Each worker thread owns a Renderer, so it must be Send.
    const fn assert_send<T: Send>() {}
    assert_send::<Renderer>();
    assert_send::<GpuScene>();
};

fn render_err(what: impl std::fmt::Display) -> Error {
    Error::Render(what.to_string())
}

/// Preference order of device types: a real GPU first, lavapipe/llvmpipe after.
fn type_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn wgpu_backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Gl => 1,
        _ => 2,
    }
}

impl Renderer {
    /// Opens a device on the chosen backend and adapter; fails with [`Error::Render`] when no
    /// adapter matches.
    pub fn new(opts: &RendererOptions) -> Result<Renderer> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: opts.backend.wgpu_backends(),
            // No debug labels or API validation layers: they cost time and are not installed.
            flags: wgpu::InstanceFlags::empty(),
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let mut adapters =
            pollster::block_on(instance.enumerate_adapters(opts.backend.wgpu_backends()));
        let names: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?})", i.name, i.backend)
            })
            .collect();
        if let Some(f) = &opts.adapter_filter {
            let f = f.to_lowercase();
            adapters.retain(|a| a.get_info().name.to_lowercase().contains(&f));
        }
        adapters.sort_by_key(|a| {
            let i = a.get_info();
            (type_rank(i.device_type), wgpu_backend_rank(i.backend))
        });
        let adapter = adapters.into_iter().next().ok_or_else(|| {
            render_err(format!(
                "no {} adapter{} (found: {})",
                opts.backend.name(),
                opts.adapter_filter
                    .as_ref()
                    .map(|f| format!(" matching `{f}`"))
                    .unwrap_or_default(),
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ))
        })?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("evr-render"),
            required_features: wgpu::Features::empty(),
            // Everything the adapter offers: large canvases need more than the WebGPU defaults.
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| render_err(format!("{}: request_device: {e}", info.name)))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        {
            let sink = errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut v) = sink.lock() {
                    // wgpu's Display is only "Validation Error": the cause is in the description.
                    let msg = match &e {
                        wgpu::Error::Validation { description, .. }
                        | wgpu::Error::Internal { description, .. } => description
                            .lines()
                            .map(str::trim)
                            .filter(|l| !l.is_empty())
                            .collect::<Vec<_>>()
                            .join(": "),
                        other => other.to_string(),
                    };
                    v.push(msg);
                }
            }));
        }
        let limits = device.limits();
        if limits.max_storage_buffers_per_shader_stage == 0 {
            return Err(render_err(format!(
                "{}: adapter has no storage buffers in shaders",
                info.name
            )));
        }
        let uniform_stride = (std::mem::size_of::<FrameUniform>() as u64)
            .max(limits.min_uniform_buffer_offset_alignment as u64)
            .next_multiple_of(limits.min_uniform_buffer_offset_alignment as u64);

        let pipelines = Pipelines::new(&device);
        let info_is_cpu = info.device_type == wgpu::DeviceType::Cpu;
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame uniforms"),
            size: uniform_stride * UNIFORM_SLOTS as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &pipelines.frame_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &uniforms,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<FrameUniform>() as u64),
                }),
            }],
        });
        let r = Renderer {
            uid: NEXT_RENDERER.fetch_add(1, Ordering::Relaxed),
            device,
            queue,
            info,
            pipelines,
            uniforms,
            uniform_stride,
            uniform_bg,
            batch: if info_is_cpu {
                (CPU_FULL_BATCH, MASK_BATCH)
            } else {
                (FULL_BATCH, MASK_BATCH)
            },
            targets: None,
            errors,
            culled: None,
            full_culling: true,
            sight_culling: true,
            culled_cpu: Vec::new(),
            frames: Vec::new(),
            codes: Vec::new(),
        };
        r.check_errors("pipeline setup")?;
        Ok(r)
    }

    /// "name (backend, device type, driver info)" of the adapter, for logs.
    pub fn adapter_info(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
        .replace(" )", ")")
    }

    /// Poses per queue submission for full frames on this adapter: callers that render in
    /// pieces (the generator, the benchmark) hand over this many at a time.
    pub fn full_batch(&self) -> usize {
        self.batch.0
    }

    /// Sets the poses per submission for full frames (at least 1).
    pub fn set_full_batch(&mut self, n: usize) {
        self.batch.0 = n.clamp(1, UNIFORM_SLOTS);
    }

    /// Whether full frames draw only the triangles that can reach the image (on by default:
    /// the same pixels for less vertex and setup work); off draws every triangle, as the
    /// reference the culled frames are tested against.
    pub fn set_full_culling(&mut self, on: bool) {
        self.full_culling = on;
    }

    /// Whether culling (full frames and the mask path's windows) also leaves out the triangles
    /// that walls hide from the eye, in scenes with rooms (on by default: the same pixels).
    pub fn set_sight_culling(&mut self, on: bool) {
        self.sight_culling = on;
    }

    /// What a line of sight can reach from `pose` in `gs`, when sight-line culling is on and the
    /// scene has rooms (None: nothing is left out for walls).
    fn sight(&self, gs: &GpuScene, cam: &CameraConfig, pose: &Pose) -> Option<portal::Sight> {
        if !self.sight_culling {
            return None;
        }
        let eye = cam.eye(pose);
        portal::Sight::from(&gs.cells, [eye.x, eye.z])
    }

    /// The adapter's name alone.
    pub fn adapter_name(&self) -> &str {
        &self.info.name
    }

    /// The backend actually in use (never [`Backend::Auto`]).
    pub fn backend(&self) -> Backend {
        match self.info.backend {
            wgpu::Backend::Gl => Backend::Gl,
            _ => Backend::Vulkan,
        }
    }

    fn check_errors(&self, when: &str) -> Result<()> {
        let mut v = self
            .errors
            .lock()
            .map_err(|_| render_err("error sink poisoned"))?;
        if v.is_empty() {
            return Ok(());
        }
        let msg = v.join("; ");
        v.clear();
        Err(render_err(format!("{when}: {msg}")))
    }

    /// Uploads a scene's vertices, indices and materials once.
    pub fn upload(&self, scene: &Scene) -> Result<GpuScene> {
        use wgpu::util::DeviceExt;
        let n_mat = scene.materials.len() as u32;
        for (k, o) in scene.objects.iter().enumerate() {
            if (o.first_index as usize + o.index_count as usize) > scene.indices.len() {
                return Err(render_err(format!(
                    "object {k} (id {}) index range beyond the index buffer",
                    o.id
                )));
            }
        }
        if let Some(i) = scene
            .indices
            .iter()
            .find(|&&i| i as usize >= scene.vertices.len())
        {
            return Err(render_err(format!(
                "index {i} beyond {} vertices",
                scene.vertices.len()
            )));
        }
        if let Some(v) = scene.vertices.iter().find(|v| v.material >= n_mat) {
            return Err(render_err(format!(
                "vertex material {} beyond {n_mat} materials",
                v.material
            )));
        }
        if scene.indices.len() % 3 != 0 {
            return Err(render_err(format!(
                "{} indices is not a whole number of triangles",
                scene.indices.len()
            )));
        }
        let mut mats: Vec<GpuMaterial> = scene.materials.iter().map(GpuMaterial::of).collect();
        // Triangles grouped by the surface family of their first vertex's material (a
        // stable bucket sort, so the order within a family is the scene's).
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); SURFACES.len()];
        for tri in scene.indices.chunks_exact(3) {
            let m = scene.vertices[tri[0] as usize].material as usize;
            let family = SURFACES
                .iter()
                .position(|&f| f == scene.materials[m].surface)
                .unwrap_or(0);
            buckets[family].extend_from_slice(tri);
        }
        let mut surface_ranges = Vec::with_capacity(SURFACES.len());
        let mut sorted = Vec::with_capacity(scene.indices.len());
        for b in &buckets {
            surface_ranges.push((sorted.len() as u32, b.len() as u32));
            sorted.extend_from_slice(b);
        }
        // Zero-sized buffers are invalid: keep one dummy entry in empty scenes.
        if mats.is_empty() {
            mats.push(bytemuck::Zeroable::zeroed());
        }
        let vbytes: &[u8] = if scene.vertices.is_empty() {
            &[0u8; 48]
        } else {
            bytemuck::cast_slice(&scene.vertices)
        };
        // Zero-sized buffers are invalid: an empty scene gets one dummy index.
        let index_bytes = |v: &[u32]| -> Vec<u8> {
            if v.is_empty() {
                vec![0u8; 4]
            } else {
                bytemuck::cast_slice(v).to_vec()
            }
        };
        let vertices = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("vertices"),
                contents: vbytes,
                usage: wgpu::BufferUsages::VERTEX,
            });
        let index_buffer = |label, v: &[u32]| {
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: &index_bytes(v),
                    usage: wgpu::BufferUsages::INDEX,
                })
        };
        let indices = index_buffer("indices", &scene.indices);
        let sorted_buffer = index_buffer("indices by surface", &sorted);
        let materials = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("materials"),
                contents: bytemuck::cast_slice(&mats),
                usage: wgpu::BufferUsages::STORAGE,
            });
        let material_bg = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("materials"),
            layout: &self.pipelines.material_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: materials.as_entire_binding(),
            }],
        });
        self.check_errors("scene upload")?;
        let positions: Vec<Vec3> = scene.vertices.iter().map(|v| Vec3::from(v.pos)).collect();
        let sorted_boxes = if scene.cells.is_empty() {
            Vec::new()
        } else {
            window::floor_boxes(&positions, &sorted)
        };
        Ok(GpuScene {
            renderer: self.uid,
            vertices,
            indices,
            sorted: sorted_buffer,
            surface_ranges,
            index_count: scene.indices.len() as u32,
            material_bg,
            objects: scene
                .objects
                .iter()
                .map(|o| (o.id, (o.first_index, o.index_count)))
                .collect(),
            triangles: scene.triangles(),
            positions,
            cpu_indices: scene.indices.clone(),
            cpu_sorted: sorted,
            sorted_boxes,
            cells: scene.cells.clone(),
        })
    }

    /// Makes sure targets for this camera exist and the readback buffer holds `bytes`.
    fn ensure_targets(&mut self, cam: &CameraConfig, bytes: u64) -> Result<()> {
        let key = (cam.width, cam.height, cam.border);
        if cam.width == 0 || cam.height == 0 {
            return Err(Error::invalid("camera", "image size must be positive"));
        }
        let max = self.device.limits().max_texture_dimension_2d;
        if cam.canvas_width() > max || cam.canvas_height() > max {
            return Err(render_err(format!(
                "canvas {}×{} exceeds the adapter's {max} px texture limit",
                cam.canvas_width(),
                cam.canvas_height()
            )));
        }
        let fits = self
            .targets
            .as_ref()
            .is_some_and(|t| t.key == key && t.readback.size() >= bytes);
        if fits {
            return Ok(());
        }
        let tex = |label, w, h, format, extra: wgpu::TextureUsages| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | extra,
                view_formats: &[],
            })
        };
        let src = wgpu::TextureUsages::COPY_SRC;
        let (w, h) = (cam.width, cam.height);
        let colour = tex("colour", w, h, pipelines::COLOUR_FORMAT, src);
        let ids = tex("ids", w, h, pipelines::ID_FORMAT, src);
        let depth_m = tex("depth metres", w, h, pipelines::DEPTH_M_FORMAT, src);
        let none = wgpu::TextureUsages::empty();
        let depth = tex("depth", w, h, pipelines::DEPTH_FORMAT, none);
        let visible = tex("visible", w, h, pipelines::MASK_FORMAT, src);
        let (cw, ch) = (cam.canvas_width(), cam.canvas_height());
        let cover = tex("cover", cw, ch, pipelines::MASK_FORMAT, src);
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        let views = [
            view(&colour),
            view(&ids),
            view(&depth_m),
            view(&depth),
            view(&visible),
            view(&cover),
        ];
        // Grow the readback buffer geometrically so alternating batch sizes do not reallocate.
        let old = self
            .targets
            .as_ref()
            .filter(|t| t.key == key)
            .map_or(0, |t| t.readback.size());
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes.max(old * 2),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.targets = Some(Targets {
            key,
            colour,
            ids,
            depth_m,
            _depth: depth,
            visible,
            cover,
            views,
            readback,
        });
        self.check_errors("render targets")
    }

    fn write_uniforms(&self, cam: &CameraConfig, poses: &[Pose], target: u32) {
        let mut bytes = vec![0u8; self.uniform_stride as usize * poses.len()];
        let (pi, pc) = (cam.projection_image(), cam.projection_canvas());
        for (k, pose) in poses.iter().enumerate() {
            let view: Mat4 = cam.view(pose);
            let eye = cam.eye(pose);
            let u = FrameUniform {
                view_proj: (pi * view).to_cols_array_2d(),
                view_proj_canvas: (pc * view).to_cols_array_2d(),
                view: view.to_cols_array_2d(),
                eye: [eye.x, eye.y, eye.z, 1.0],
                target_id: target,
                _pad: [0; 3],
            };
            let at = k * self.uniform_stride as usize;
            bytes[at..at + std::mem::size_of::<FrameUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&u));
        }
        self.queue.write_buffer(&self.uniforms, 0, &bytes);
    }

    fn check_scene(&self, gs: &GpuScene) -> Result<()> {
        if gs.renderer != self.uid {
            return Err(render_err("GpuScene was uploaded by another Renderer"));
        }
        Ok(())
    }

    fn target_range(gs: &GpuScene, target: u32) -> Result<(u32, u32)> {
        gs.object_range(target)
            .ok_or_else(|| render_err(format!("target id {target} is not an object of the scene")))
    }

    /// Renders one pose: RGB, ids, depth, and the target's masks when `target` is given.
    pub fn render(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        pose: &Pose,
        target: Option<u32>,
    ) -> Result<Frame> {
        let mut v = self.render_batch(gs, cam, std::slice::from_ref(pose), target)?;
        v.pop().ok_or_else(|| render_err("empty batch"))
    }

    /// Renders several poses of one scene, [`Renderer::full_batch`] per queue submission.
    pub fn render_batch(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: Option<u32>,
    ) -> Result<Vec<Frame>> {
        let mut out = Vec::new();
        self.render_batch_into(gs, cam, poses, target, &mut out)?;
        Ok(out)
    }

    /// [`Renderer::render_batch`] into `out` (resized to `poses.len()`), reusing the pixel
    /// buffers of the frames already there: at 800×640 a frame is ~7 MB, and fresh allocations
    /// every frame cost as much kernel page-zeroing time as a fifth of the rendering.
    pub fn render_batch_into(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: Option<u32>,
        out: &mut Vec<Frame>,
    ) -> Result<()> {
        self.render_planes_into(gs, cam, poses, target, true, out)
    }

    /// RGB, ids and the target's masks of `poses`, without depth ([`Frame::depth`] is empty),
    /// handed to `f`: what an episode stores. The frames live in buffers this renderer keeps
    /// and reuses on the next call, and the metric depth is neither drawn, copied out nor
    /// unpacked.
    pub fn with_frames<R>(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: u32,
        f: impl FnOnce(&[Frame]) -> R,
    ) -> Result<R> {
        let mut frames = std::mem::take(&mut self.frames);
        let done = self.render_planes_into(gs, cam, poses, Some(target), false, &mut frames);
        let out = done.map(|()| f(&frames));
        self.frames = frames;
        out
    }

    fn render_planes_into(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: Option<u32>,
        depth: bool,
        out: &mut Vec<Frame>,
    ) -> Result<()> {
        self.check_scene(gs)?;
        let range = target.map(|t| Self::target_range(gs, t)).transpose()?;
        out.resize_with(poses.len(), Frame::default);
        let n = self.batch.0;
        for (k, chunk) in poses.chunks(n).enumerate() {
            let start = k * n;
            let frames = &mut out[start..start + chunk.len()];
            self.render_chunk(gs, cam, chunk, target.zip(range), depth, frames)?;
        }
        Ok(())
    }

    /// The target's visible and amodal masks for one pose, without RGB or depth (cheap path for
    /// spawn sampling).
    pub fn target_masks(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        pose: &Pose,
        target: u32,
    ) -> Result<TargetMasks> {
        let mut v = self.target_masks_batch(gs, cam, std::slice::from_ref(pose), target)?;
        v.pop().ok_or_else(|| render_err("empty batch"))
    }

    /// [`Renderer::target_masks`] for many poses, in batches per queue submission.
    pub fn target_masks_batch(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: u32,
    ) -> Result<Vec<TargetMasks>> {
        self.check_scene(gs)?;
        let range = Self::target_range(gs, target)?;
        let mut out = Vec::with_capacity(poses.len());
        for chunk in poses.chunks(self.batch.1) {
            self.mask_chunk(gs, cam, chunk, target, range, true, &mut |m, vis, cov| {
                // Whole planes for callers that keep the masks.
                let mut m = m;
                let image = (cam.width, cam.height);
                let canvas = (cam.canvas_width(), cam.canvas_height());
                let v = std::mem::replace(&mut m.visible, Mask::new(0, 0));
                m.visible = readback::place(v, (vis.x0, vis.y0), image);
                let a = std::mem::replace(&mut m.amodal, Mask::new(0, 0));
                m.amodal = readback::place(a, (cov.x0, cov.y0), canvas);
                out.push(m);
            })?;
        }
        Ok(out)
    }

    /// The target's areas, boxes and visibility for many poses: the same numbers as
    /// [`Renderer::target_masks_batch`] without building the whole mask planes (spawn sampling).
    pub fn target_stats_batch(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: u32,
    ) -> Result<Vec<TargetStats>> {
        self.check_scene(gs)?;
        let range = Self::target_range(gs, target)?;
        let mut out = Vec::with_capacity(poses.len());
        for chunk in poses.chunks(self.batch.1) {
            self.mask_chunk(gs, cam, chunk, target, range, true, &mut |m, _, _| {
                out.push(TargetStats::from(&m));
            })?;
        }
        Ok(out)
    }

    /// [`Renderer::target_masks_batch`] drawing and reading back the whole image and canvas
    /// (no windows, no culling): the reference the windowed path is tested against.
    #[cfg(test)]
    pub(crate) fn target_masks_batch_whole(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: u32,
    ) -> Result<Vec<TargetMasks>> {
        self.check_scene(gs)?;
        let range = Self::target_range(gs, target)?;
        let mut out = Vec::with_capacity(poses.len());
        for chunk in poses.chunks(self.batch.1) {
            self.mask_chunk(gs, cam, chunk, target, range, false, &mut |m, _, _| {
                out.push(m)
            })?;
        }
        Ok(out)
    }

    /// Copies the window `win` of a one-byte-per-pixel texture to `buf` at `offset`, rows
    /// padded to the copy alignment.
    fn copy_window(
        enc: &mut wgpu::CommandEncoder,
        tex: &wgpu::Texture,
        buf: &wgpu::Buffer,
        offset: u64,
        win: Window,
    ) {
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: tex,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: win.x0,
                    y: win.y0,
                    z: 0,
                },
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: buf,
                layout: wgpu::TexelCopyBufferLayout {
                    offset,
                    bytes_per_row: Some(Slot::pad(win.w()) as u32),
                    rows_per_image: Some(win.h()),
                },
            },
            wgpu::Extent3d {
                width: win.w(),
                height: win.h(),
                depth_or_array_layers: 1,
            },
        );
    }

    fn copy_out(
        enc: &mut wgpu::CommandEncoder,
        tex: &wgpu::Texture,
        buf: &wgpu::Buffer,
        offset: u64,
        row_bytes: u32,
    ) {
        let size = tex.size();
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: tex,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: buf,
                layout: wgpu::TexelCopyBufferLayout {
                    offset,
                    bytes_per_row: Some(Slot::pad(row_bytes) as u32),
                    rows_per_image: Some(size.height),
                },
            },
            size,
        );
    }

    /// One render pass of pose `slot` over `draws`, drawing only inside `scissor` when given.
    #[allow(clippy::too_many_arguments)]
    fn pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        gs: &GpuScene,
        colour: &[Option<wgpu::RenderPassColorAttachment<'_>>],
        depth: Option<(&wgpu::TextureView, wgpu::LoadOp<f32>, wgpu::StoreOp)>,
        slot: usize,
        draws: &[Draw<'_>],
        scissor: Option<Window>,
    ) {
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: None,
            color_attachments: colour,
            depth_stencil_attachment: depth.map(|(view, load, store)| {
                wgpu::RenderPassDepthStencilAttachment {
                    view,
                    depth_ops: Some(wgpu::Operations { load, store }),
                    stencil_ops: None,
                }
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(
            0,
            &self.uniform_bg,
            &[(slot as u64 * self.uniform_stride) as u32],
        );
        pass.set_bind_group(1, &gs.material_bg, &[]);
        pass.set_vertex_buffer(0, gs.vertices.slice(..));
        if let Some(w) = scissor {
            pass.set_scissor_rect(w.x0, w.y0, w.w(), w.h());
        }
        for d in draws.iter().filter(|d| d.range.1 > 0) {
            pass.set_pipeline(d.pipeline);
            let range = d.range.0..d.range.0 + d.range.1;
            match d.indices {
                Some(b) => {
                    pass.set_index_buffer(b.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(range, 0, 0..1);
                }
                None => pass.draw(range, 0..1),
            }
        }
    }

    /// A colour attachment, cleared to zero or loaded (kept from the previous frame).
    fn attachment(
        view: &wgpu::TextureView,
        clear: bool,
    ) -> Option<wgpu::RenderPassColorAttachment<'_>> {
        Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: if clear {
                    wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT)
                } else {
                    wgpu::LoadOp::Load
                },
                store: wgpu::StoreOp::Store,
            },
        })
    }

    /// Submits the encoder, waits, maps `bytes` of the readback buffer, hands them to `read`
    /// and unmaps.
    fn submit_and_read(
        &self,
        enc: wgpu::CommandEncoder,
        bytes: u64,
        read: impl FnOnce(&[u8]),
    ) -> Result<()> {
        let t = self
            .targets
            .as_ref()
            .ok_or_else(|| render_err("no targets"))?;
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        t.readback
            .map_async(wgpu::MapMode::Read, 0..bytes, move |r| {
                let _ = tx.send(r);
            });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| render_err(format!("poll: {e}")))?;
        self.check_errors("render")?;
        rx.recv()
            .map_err(|_| render_err("readback callback dropped"))?
            .map_err(|e| render_err(format!("map readback: {e}")))?;
        {
            let data = t
                .readback
                .get_mapped_range(0..bytes)
                .map_err(|e| render_err(format!("mapped range: {e}")))?;
            read(&data);
        }
        t.readback.unmap();
        Ok(())
    }

    /// The shaded draws of surface-sorted triangles in `indices`: one specialised pipeline per
    /// surface family, over that family's `(first, count)` of `ranges`.
    fn shaded_draws<'a>(
        &'a self,
        indices: &'a wgpu::Buffer,
        ranges: &[(u32, u32)],
        depth: bool,
    ) -> Vec<Draw<'a>> {
        let pipelines = if depth {
            &self.pipelines.shaded
        } else {
            &self.pipelines.plain
        };
        pipelines
            .iter()
            .zip(ranges)
            .map(|(pipeline, &range)| Draw {
                pipeline,
                indices: Some(indices),
                range,
            })
            .collect()
    }

    /// Culls the scene for each pose against the whole image and uploads the kept triangles
    /// (surface-sorted, in their order, so depth ties resolve as without culling; see
    /// `window.rs`): per pose, each surface family's `(first, count)` in the culled buffer.
    fn cull_full(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
    ) -> Vec<Vec<(u32, u32)>> {
        let image = Window::full(cam.width, cam.height);
        let mut culled = std::mem::take(&mut self.culled_cpu);
        culled.clear();
        let ranges = poses
            .iter()
            .map(|pose| {
                window::outcodes(cam, pose, image, &gs.positions, &mut self.codes);
                let sight = self.sight(gs, cam, pose);
                gs.surface_ranges
                    .iter()
                    .map(|&(first, count)| {
                        let start = culled.len();
                        let (a, b) = (first as usize, (first + count) as usize);
                        let tris = &gs.cpu_sorted[a..b];
                        let seen = sight.as_ref().map(|s| (&gs.sorted_boxes[a / 3..b / 3], s));
                        window::keep_into(tris, &self.codes, seen, &mut culled);
                        (start as u32, (culled.len() - start) as u32)
                    })
                    .collect()
            })
            .collect();
        self.upload_culled(&culled);
        self.culled_cpu = culled;
        ranges
    }

    /// Writes `indices` into the culled-index buffer, grown as needed (kept as it is when
    /// there are none).
    fn upload_culled(&mut self, indices: &[u32]) {
        if indices.is_empty() {
            return;
        }
        let need = (indices.len() * 4) as u64;
        if self.culled.as_ref().is_none_or(|b| b.size() < need) {
            self.culled = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("culled indices"),
                size: need.next_power_of_two(),
                usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        if let Some(b) = &self.culled {
            self.queue.write_buffer(b, 0, bytemuck::cast_slice(indices));
        }
    }

    fn render_chunk(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: Option<(u32, (u32, u32))>,
        depth: bool,
        out: &mut [Frame],
    ) -> Result<()> {
        let slot = Slot::of(cam);
        let bytes = slot.full_size() * poses.len() as u64;
        self.ensure_targets(cam, bytes)?;
        self.write_uniforms(cam, poses, target.map_or(0, |t| t.0));
        // Per pose, each surface family's range of the triangles that can reach the image, in
        // the sorted order (None: every triangle).
        let culled = self.full_culling.then(|| self.cull_full(gs, cam, poses));
        let t = self
            .targets
            .as_ref()
            .ok_or_else(|| render_err("no targets"))?;
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor::default());
        let plane = slot.plane_size();
        let [colour, ids, depth_m, depth_b, _, cover] = &t.views;
        for k in 0..poses.len() {
            let base = k as u64 * slot.full_size();
            let clear = wgpu::LoadOp::Clear(1.0);
            // Only the id target is cleared: the unpacking blanks colour and depth wherever
            // the id says nothing was drawn, which saves two full-frame clears per pose.
            let targets = [
                Self::attachment(colour, false),
                Self::attachment(ids, true),
                Self::attachment(depth_m, false),
            ];
            // Without depth the plain pipelines draw into the first two targets only.
            let targets = &targets[..if depth { 3 } else { 2 }];
            let depth_buffer = Some((depth_b, clear, wgpu::StoreOp::Discard));
            let shaded = match (&culled, &self.culled) {
                (None, _) => self.shaded_draws(&gs.sorted, &gs.surface_ranges, depth),
                (Some(ranges), Some(b)) => self.shaded_draws(b, &ranges[k], depth),
                // No triangle of the batch reaches the image: nothing to draw.
                (Some(_), None) => Vec::new(),
            };
            self.pass(&mut enc, gs, targets, depth_buffer, k, &shaded, None);
            let planes = [&t.colour, &t.ids, &t.depth_m];
            for (n, tex) in planes
                .into_iter()
                .enumerate()
                .take(if depth { 3 } else { 2 })
            {
                Self::copy_out(
                    &mut enc,
                    tex,
                    &t.readback,
                    base + n as u64 * plane,
                    slot.w * 4,
                );
            }
            if let Some((_, range)) = target {
                let cover_draw = [Draw {
                    pipeline: &self.pipelines.cover,
                    indices: Some(&gs.indices),
                    range,
                }];
                self.pass(
                    &mut enc,
                    gs,
                    &[Self::attachment(cover, true)],
                    None,
                    k,
                    &cover_draw,
                    None,
                );
                Self::copy_out(&mut enc, &t.cover, &t.readback, base + 3 * plane, slot.cw);
            }
        }
        let border = cam.border;
        self.submit_and_read(enc, bytes, |data| {
            let size = slot.full_size() as usize;
            for (f, chunk) in out.iter_mut().zip(data.chunks_exact(size)) {
                readback::unpack_frame(chunk, &slot, target.map(|t| t.0), border, depth, f);
            }
        })
    }

    /// The masks of up to a batch of poses, handed to `out` in pose order with their image
    /// and canvas windows. `windowed`: each pose draws and reads back only the target's windows
    /// (see `window.rs`), its visible pass over the triangles that can reach the image window,
    /// and the masks' planes are those windows; otherwise the whole image and canvas over every
    /// triangle.
    #[allow(clippy::too_many_arguments)]
    fn mask_chunk(
        &mut self,
        gs: &GpuScene,
        cam: &CameraConfig,
        poses: &[Pose],
        target: u32,
        range: (u32, u32),
        windowed: bool,
        out: &mut dyn FnMut(TargetMasks, Window, Window),
    ) -> Result<()> {
        let slot = Slot::of(cam);
        let whole = (Window::full(slot.w, slot.h), Window::full(slot.cw, slot.ch));
        let corners = &gs.cpu_indices[range.0 as usize..(range.0 + range.1) as usize];
        let mut culled = std::mem::take(&mut self.culled_cpu);
        culled.clear();
        // Per pose: image and canvas windows, the culled triangles' range in `culled` (None:
        // all of the sorted buffer), and the two windows' offsets in the readback buffer.
        let mut layout = Vec::with_capacity(poses.len());
        let mut bytes = 0u64;
        for pose in poses {
            let (vis, cov) = if windowed {
                window::target_windows(cam, pose, corners.iter().map(|&i| gs.positions[i as usize]))
            } else {
                whole
            };
            let tris = (windowed && !vis.is_empty()).then(|| {
                let first = culled.len();
                let sight = self.sight(gs, cam, pose);
                window::cull_into(
                    cam,
                    pose,
                    vis,
                    &gs.positions,
                    &gs.cpu_sorted,
                    sight.as_ref().map(|s| (gs.sorted_boxes.as_slice(), s)),
                    &mut self.codes,
                    &mut culled,
                );
                (first as u32, (culled.len() - first) as u32)
            });
            let size = |w: &Window| Slot::pad(w.w()) * w.h() as u64;
            let offsets = (bytes, bytes + size(&vis));
            bytes += size(&vis) + size(&cov);
            layout.push((vis, cov, tris, offsets));
        }
        let border = cam.border;
        if bytes == 0 {
            // The target projects nowhere near the canvas: nothing to draw or read.
            for (vis, cov, _, _) in &layout {
                let m = TargetMasks::new(
                    target,
                    border,
                    Mask::new(vis.w(), vis.h()),
                    BoxAcc::default(),
                    (vis.x0, vis.y0),
                    Mask::new(cov.w(), cov.h()),
                    BoxAcc::default(),
                    (cov.x0, cov.y0),
                );
                out(m, *vis, *cov);
            }
            self.culled_cpu = culled;
            return Ok(());
        }
        self.ensure_targets(cam, bytes)?;
        self.upload_culled(&culled);
        self.culled_cpu = culled;
        self.write_uniforms(cam, poses, target);
        let t = self
            .targets
            .as_ref()
            .ok_or_else(|| render_err("no targets"))?;
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor::default());
        let cover_draw = Draw {
            pipeline: &self.pipelines.cover,
            indices: Some(&gs.indices),
            range,
        };
        let [_, _, _, depth, visible, cover] = &t.views;
        for (k, (vis, cov, tris, (vis_at, cov_at))) in layout.iter().enumerate() {
            if !vis.is_empty() {
                // The surface-sorted triangles (all, or the culled ones in the same order), as
                // the full frames draw them, so depth ties resolve alike.
                // (No culled buffer: no triangle reaches any window of the batch.)
                let visible_draw = match tris {
                    None => Some(Draw {
                        pipeline: &self.pipelines.visible,
                        indices: Some(&gs.sorted),
                        range: (0, gs.index_count),
                    }),
                    Some(r) => self.culled.as_ref().map(|b| Draw {
                        pipeline: &self.pipelines.visible,
                        indices: Some(b),
                        range: *r,
                    }),
                };
                // Windowed: mask and depth are reset inside the window only (the fill draw);
                // kept (Load, Store) outside it, where nothing is read. Depth is stored, or
                // wgpu would zero the whole texture again before the next Load.
                let (fill, load, store) = if windowed {
                    let fill = Draw {
                        pipeline: &self.pipelines.fill_visible,
                        indices: None,
                        range: (0, 3),
                    };
                    (Some(fill), wgpu::LoadOp::Load, wgpu::StoreOp::Store)
                } else {
                    (None, wgpu::LoadOp::Clear(1.0), wgpu::StoreOp::Discard)
                };
                let draws: Vec<Draw<'_>> = fill.into_iter().chain(visible_draw).collect();
                self.pass(
                    &mut enc,
                    gs,
                    &[Self::attachment(visible, !windowed)],
                    Some((depth, load, store)),
                    k,
                    &draws,
                    Some(*vis),
                );
                Self::copy_window(&mut enc, &t.visible, &t.readback, *vis_at, *vis);
            }
            if !cov.is_empty() {
                let fill = windowed.then_some(Draw {
                    pipeline: &self.pipelines.fill_cover,
                    indices: None,
                    range: (0, 3),
                });
                let draws: Vec<Draw<'_>> = fill.into_iter().chain([cover_draw]).collect();
                self.pass(
                    &mut enc,
                    gs,
                    &[Self::attachment(cover, !windowed)],
                    None,
                    k,
                    &draws,
                    Some(*cov),
                );
                Self::copy_window(&mut enc, &t.cover, &t.readback, *cov_at, *cov);
            }
        }
        self.submit_and_read(enc, bytes, |data| {
            for (vis, cov, _, (vis_at, cov_at)) in &layout {
                let mut visible = Mask::new(0, 0);
                let va = readback::read_mask_into(
                    &mut visible,
                    &data[*vis_at as usize..],
                    vis.w(),
                    vis.h(),
                );
                let mut amodal = Mask::new(0, 0);
                let ca = readback::read_mask_into(
                    &mut amodal,
                    &data[*cov_at as usize..],
                    cov.w(),
                    cov.h(),
                );
                let at = |w: &Window| (w.x0, w.y0);
                let m = TargetMasks::new(target, border, visible, va, at(vis), amodal, ca, at(cov));
                out(m, *vis, *cov);
            }
        })
    }
}
