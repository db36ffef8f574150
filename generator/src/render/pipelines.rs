//! The render pipelines of one device and the GPU-side layouts they read: per-pose uniforms,
//! materials, and the per-surface specialisation of the shaded pass.
//!
//! The shaded pass is one pipeline per [`Surface`] family, each compiled with the family's
//! pattern constants (WGSL `override`s): lavapipe shades on the CPU and runs every side of a
//! branch under a lane mask, so a single shader computing all patterns with weights paid for
//! all of them on every pixel. Specialised, a painted wall only computes its faint waves.
use crate::scene::{Surface, Vertex};

/// Per-pose uniforms, laid out as the shader's `Frame` struct.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct FrameUniform {
    pub view_proj: [[f32; 4]; 4],
    pub view_proj_canvas: [[f32; 4]; 4],
    pub view: [[f32; 4]; 4],
    pub eye: [f32; 4],
    pub target_id: u32,
    pub _pad: [u32; 3],
}

/// A material as the shader's storage buffer holds it (48 bytes, `Material` in the shader).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct GpuMaterial {
    /// rgb = base colour, w = pattern scale (cycles per metre).
    pub base: [f32; 4],
    /// rgb = accent colour, w = frequency multiplier of the smooth waves.
    pub accent: [f32; 4],
    /// x = phase offset of the waves, y = noise seed (bits).
    pub extra: [u32; 4],
}

impl GpuMaterial {
    /// The shader's view of a scene material.
    pub fn of(m: &crate::scene::Material) -> GpuMaterial {
        GpuMaterial {
            base: [m.base[0], m.base[1], m.base[2], m.scale],
            accent: [
                m.accent[0],
                m.accent[1],
                m.accent[2],
                SurfacePattern::of(m.surface).wave_freq,
            ],
            extra: [((m.seed & 1023) as f32 * 0.618).to_bits(), m.seed, 0, 0],
        }
    }
}

/// Pattern constants of a surface family (the shader's `override`s, see `pattern` there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SurfacePattern {
    /// Weights of the cell noise, smooth waves, wood rings and tile grout.
    pub weights: [f32; 4],
    /// Cell-noise frequency per local axis (0 on an axis = streaks along it).
    pub cell: [f32; 3],
    /// Frequency multiplier of the smooth waves (per material, read by the vertex stage).
    pub wave_freq: f32,
    /// Smoothstep window of the waves.
    pub window: [f32; 2],
}

impl SurfacePattern {
    /// The constants of one family.
    pub fn of(s: Surface) -> SurfacePattern {
        let p = |weights, cell, wave_freq, window| SurfacePattern {
            weights,
            cell,
            wave_freq,
            window,
        };
        match s {
            // Faint smooth variation.
            Surface::Paint => p([0.0, 0.12, 0.0, 0.0], [1.0; 3], 1.0, [0.0, 1.0]),
            // Rings around local x, warped by the waves, a little speckle.
            Surface::Wood => p([0.1, 0.0, 0.8, 0.0], [6.0; 3], 0.9, [0.0, 1.0]),
            // Fine cell noise over a weave (high-frequency waves).
            Surface::Fabric => p([0.35, 0.25, 0.0, 0.0], [12.0; 3], 25.0, [0.0, 1.0]),
            // Soft blotches: thresholded waves.
            Surface::Leather => p([0.0, 0.7, 0.0, 0.0], [1.0; 3], 1.5, [0.45, 0.75]),
            // Streaks along local x: cells infinitely long in x.
            Surface::Metal => p([0.6, 0.0, 0.0, 0.0], [0.0, 30.0, 30.0], 1.0, [0.0, 1.0]),
            // Almost flat.
            Surface::Plastic => p([0.0, 0.04, 0.0, 0.0], [1.0; 3], 1.0, [0.0, 1.0]),
            // Grout lines, tiles slightly varied.
            Surface::Tile => p([0.1, 0.0, 0.0, 1.0], [1.0; 3], 1.0, [0.0, 1.0]),
            // Coarse cells plus fine speckle from fast waves.
            Surface::Carpet => p([0.45, 0.25, 0.0, 0.0], [3.0; 3], 20.0, [0.0, 1.0]),
        }
    }

    /// The fragment stage's pipeline constants.
    fn constants(&self) -> [(&'static str, f64); 9] {
        let w = self.weights.map(f64::from);
        [
            ("CELL_W", w[0]),
            ("WAVE_W", w[1]),
            ("RING_W", w[2]),
            ("GROUT_W", w[3]),
            ("CELL_FX", self.cell[0].into()),
            ("CELL_FY", self.cell[1].into()),
            ("CELL_FZ", self.cell[2].into()),
            ("WAVE_LO", self.window[0].into()),
            ("WAVE_HI", self.window[1].into()),
        ]
    }
}

/// Every surface family, in the order of the shaded pipelines and the sorted index buffer.
pub(super) const SURFACES: [Surface; 8] = Surface::ALL;

/// Colour targets of the shaded pass, in `@location` order.
pub(super) const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Instance-id target.
pub(super) const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
/// Metric depth target: metres along the view axis as f32 bits (GL ES cannot render to
/// R32Float without an extension).
pub(super) const DEPTH_M_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
/// Mask targets (visible and amodal cover): 0 or 1 per pixel.
pub(super) const MASK_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Uint;
/// The depth buffer.
pub(super) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The pipelines and layouts of one device.
pub(super) struct Pipelines {
    /// Per-pose uniforms (dynamic offset).
    pub frame_bgl: wgpu::BindGroupLayout,
    /// A scene's material storage buffer.
    pub material_bgl: wgpu::BindGroupLayout,
    /// Shaded frame (colour, id, metric depth) per surface family, back faces culled.
    pub shaded: Vec<wgpu::RenderPipeline>,
    /// The same without the metric depth target (frames whose depth is not read back).
    pub plain: Vec<wgpu::RenderPipeline>,
    /// Visible mask of the target with its own depth test (mask-only path).
    pub visible: wgpu::RenderPipeline,
    /// The target alone on the canvas, no culling, no depth.
    pub cover: wgpu::RenderPipeline,
    /// Resets the visible mask to 0 and the depth to 1.0 inside the scissor (a render pass's
    /// clear fills the whole attachment: at 800×640 that was the mask path's largest memset).
    pub fill_visible: wgpu::RenderPipeline,
    /// Resets the cover mask to 0 inside the scissor.
    pub fill_cover: wgpu::RenderPipeline,
}

impl Pipelines {
    /// Compiles the shader and builds every pipeline.
    pub fn new(device: &wgpu::Device) -> Pipelines {
        let frame_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(
                        std::mem::size_of::<FrameUniform>() as u64
                    ),
                },
                count: None,
            }],
        });
        let material_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("materials"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                // Read per vertex (flat varyings), not per pixel.
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: true },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("evr shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("evr"),
            bind_group_layouts: &[Some(&frame_bgl), Some(&material_bgl)],
            immediate_size: 0,
        });
        let attrs = wgpu::vertex_attr_array![
            0 => Float32x3, 1 => Float32x3, 2 => Float32x3, 3 => Uint32, 4 => Uint32
        ];
        let vbl = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs,
        };
        // Every depth-tested pass writes depth and keeps the nearest fragment.
        let less = || {
            Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            })
        };
        let target = |format| {
            Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })
        };
        let pipeline = |label: &str,
                        vs: &str,
                        fs: (&str, &[(&str, f64)]),
                        targets: &[Option<wgpu::ColorTargetState>],
                        depth: Option<wgpu::DepthStencilState>,
                        cull: Option<wgpu::Face>| {
            let (entry, constants) = fs;
            let fragment = Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                targets,
            });
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(vbl.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: depth,
                multisample: wgpu::MultisampleState::default(),
                fragment,
                multiview_mask: None,
                cache: None,
            })
        };
        // Scene geometry is closed with counter-clockwise front faces, so the full view culls
        // back faces (half the rasterisation); the target drawn alone does not, so an object
        // with a skipped face still has a hole-free silhouette.
        // No depth pre-pass: with the specialised shaders, rasterising the scene twice cost more
        // on lavapipe than the overdraw it saved (measured in docs/benchmarks.md).
        let back = Some(wgpu::Face::Back);
        let per_surface = |entry: &str, targets: &[Option<wgpu::ColorTargetState>]| {
            SURFACES
                .iter()
                .map(|&s| {
                    let constants = SurfacePattern::of(s).constants();
                    pipeline(
                        entry,
                        "vs_image",
                        (entry, &constants),
                        targets,
                        less(),
                        back,
                    )
                })
                .collect()
        };
        let (colour, id, depth_m) = (
            target(COLOUR_FORMAT),
            target(ID_FORMAT),
            target(DEPTH_M_FORMAT),
        );
        let shaded = per_surface("fs_shaded", &[colour.clone(), id.clone(), depth_m]);
        let plain = per_surface("fs_plain", &[colour, id]);
        // The same depth test over the same surface-sorted triangles as the shaded pass, so at
        // exact depth ties the same (first) triangle wins and the mask-only path gives the
        // visible mask of the full frames.
        let visible = pipeline(
            "visible",
            "vs_image",
            ("fs_visible", &[]),
            &[target(MASK_FORMAT)],
            less(),
            back,
        );
        let cover = pipeline(
            "cover",
            "vs_canvas",
            ("fs_cover", &[]),
            &[target(MASK_FORMAT)],
            None,
            None,
        );
        // A viewport-covering triangle at the far plane, drawn with depth compare Always.
        let fill = |label: &str, depth: Option<wgpu::DepthStencilState>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_fill"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: depth,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_zero"),
                    compilation_options: Default::default(),
                    targets: &[target(MASK_FORMAT)],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let always = Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Always),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        });
        let fill_visible = fill("fill visible", always);
        let fill_cover = fill("fill cover", None);
        Pipelines {
            frame_bgl,
            material_bgl,
            shaded,
            plain,
            visible,
            cover,
            fill_visible,
            fill_cover,
        }
    }
}
