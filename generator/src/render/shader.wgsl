// Scene shader: two vertex stages (image, canvas), four fragment entry points (shaded frame
// with and without metric depth, visible mask of the target, amodal coverage). The shaded frame writes colour, instance id and
// depth in metres along the view axis (as f32 bits) to three targets.

struct Frame {
    view_proj: mat4x4<f32>,
    view_proj_canvas: mat4x4<f32>,
    view: mat4x4<f32>,
    eye: vec4<f32>,
    target_id: u32,
    _p0: u32,
    _p1: u32,
    _p2: u32,
};

// A material: its two colours, pattern scale, wave frequency, phase and seed. The pattern's
// weights and frequencies are per surface family and arrive as pipeline constants (below).
struct Material {
    // rgb = base colour, w = pattern scale (cycles per metre).
    base: vec4<f32>,
    // rgb = accent colour, w = frequency multiplier of the smooth waves.
    accent: vec4<f32>,
    // x = phase offset of the waves (f32 bits), y = noise seed.
    extra: vec4<u32>,
};

// Pattern constants of the surface family this shaded pipeline draws (see `SurfacePattern` in
// pipelines.rs): weights of cell noise, smooth waves, wood rings and tile grout; cell-noise
// frequency per local axis; smoothstep window of the waves. A zero weight removes its term
// from the compiled shader.
override CELL_W: f32 = 0.0;
override WAVE_W: f32 = 0.0;
override RING_W: f32 = 0.0;
override GROUT_W: f32 = 0.0;
override CELL_FX: f32 = 1.0;
override CELL_FY: f32 = 1.0;
override CELL_FZ: f32 = 1.0;
override WAVE_LO: f32 = 0.0;
override WAVE_HI: f32 = 1.0;

@group(0) @binding(0) var<uniform> fr: Frame;
@group(1) @binding(0) var<storage, read> materials: array<Material>;

struct VIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) local: vec3<f32>,
    @location(3) id: u32,
    @location(4) material: u32,
};

// Everything per face is computed per vertex and passed flat: on lavapipe the fragment shader
// runs on the CPU, and a storage-buffer gather plus lighting per pixel cost more than the
// pattern. Lambert on flat faces is constant per face, so per-vertex lighting is exact.
struct VOut {
    @builtin(position) clip: vec4<f32>,
    // Solid-texture point: local coordinate × pattern scale.
    @location(0) p: vec3<f32>,
    @location(1) depth: f32,
    // Phases of the two smooth waves (in periods): linear in `p`, so interpolated instead of
    // computed per pixel.
    @location(2) waves: vec2<f32>,
    @location(3) @interpolate(flat, either) id: u32,
    // x = light factor, yzw = 1 on the axes lying in the face plane (for tile grout).
    @location(4) @interpolate(flat, either) face: vec4<f32>,
    @location(5) @interpolate(flat, either) base: vec3<f32>,
    @location(6) @interpolate(flat, either) accent: vec3<f32>,
    @location(7) @interpolate(flat, either) seed: u32,
};

@vertex
fn vs_image(v: VIn) -> VOut {
    var o: VOut;
    let pos = vec4<f32>(v.pos, 1.0);
    o.clip = fr.view_proj * pos;
    o.depth = -(fr.view * pos).z;
    o.id = v.id;
    let m = materials[v.material];
    o.p = v.local * m.base.w;
    let q = o.p * m.accent.w;
    let ph = bitcast<f32>(m.extra.x);
    // × 1/2π: the phases count periods of the cheap `wave` below.
    o.waves = vec2<f32>(dot(q, vec3<f32>(1.0, 0.37, 0.71)) + ph,
        dot(q, vec3<f32>(-0.53, 1.1, 0.29)) * 1.7 + ph * 1.3) * 0.15915494;
    // Unit length already (scene.rs): no `normalize`, whose rsqrt is the CPU's approximation.
    let n = v.normal;
    // Fixed light setup: a warm key light from above-front-left, a weak fill from the other side.
    let key = max(dot(n, normalize(vec3<f32>(0.35, 0.85, 0.4))), 0.0);
    let fill = max(dot(n, normalize(vec3<f32>(-0.5, 0.3, -0.6))), 0.0);
    o.face = vec4<f32>(0.35 + 0.55 * key + 0.2 * fill, vec3<f32>(abs(n) < vec3<f32>(0.5)));
    o.base = m.base.rgb;
    o.accent = m.accent.rgb;
    o.seed = m.extra.y;
    return o;
}

@vertex
fn vs_canvas(v: VIn) -> @builtin(position) vec4<f32> {
    return fr.view_proj_canvas * vec4<f32>(v.pos, 1.0);
}

// ---- procedural surface variation ----
// lavapipe shades on the CPU: one integer hash and two cheap waves per pixel, whatever the
// surface.

fn hash3(c: vec3<f32>, seed: u32) -> f32 {
    let i = vec3<u32>(bitcast<vec3<u32>>(vec3<i32>(c)));
    var h = (i.x * 0x8da6b343u) ^ (i.y * 0xd8163841u) ^ (i.z * 0xcb1ab31fu) ^ (seed * 0x9e3779b9u);
    h = (h ^ (h >> 15u)) * 0x2c1b3c6du;
    h = h ^ (h >> 12u);
    return f32(h & 0xffffu) / 65535.0;
}

// A smooth periodic hump in [-1, 1] with period 1, shaped like a cosine: a smoothstep of a
// triangle wave costs a handful of instructions where llvmpipe's `sin` costs dozens.
fn wave(x: f32) -> f32 {
    let t = abs(fract(x) - 0.5) * 2.0;
    return t * t * (6.0 - 4.0 * t) - 1.0;
}

// Blend weight of the accent colour at solid-texture point `m.p`: cell noise (fabric, carpet,
// metal streaks, wood speckle), smooth waves (paint, leather blotches, fabric weave), rings
// around local x (wood), grout on the face's two in-plane axes (tiles). The branches are on
// pipeline constants, so each family's shader holds only its own terms.
fn pattern(m: VOut) -> f32 {
    let p = m.p;
    var a = 0.0;
    if CELL_W != 0.0 {
        a += CELL_W * hash3(floor(p * vec3<f32>(CELL_FX, CELL_FY, CELL_FZ)), m.seed);
    }
    if WAVE_W != 0.0 || RING_W != 0.0 {
        let wv = 0.5 + 0.25 * (wave(m.waves.x) + wave(m.waves.y));
        if WAVE_W != 0.0 {
            a += WAVE_W * smoothstep(WAVE_LO, WAVE_HI, wv);
        }
        if RING_W != 0.0 {
            a += RING_W * smoothstep(0.55, 0.95, fract(length(p.yz) + 0.6 * wv));
        }
    }
    if GROUT_W != 0.0 {
        let f = abs(fract(p) - 0.5);
        let grout = select(0.0, 1.0, any(f * m.face.yzw > vec3<f32>(0.46)));
        a = max(a, GROUT_W * grout);
    }
    return a;
}

struct ShadedOut {
    @location(0) colour: vec4<f32>,
    @location(1) id: u32,
    @location(2) depth: u32,
};

// The display colour of a fragment.
fn shade(v: VOut) -> vec4<f32> {
    let w = clamp(pattern(v), 0.0, 1.0);
    let albedo = mix(v.base, v.accent, w);
    // Linear → display with gamma 2 (sqrt is far cheaper than pow on the CPU) since the target
    // is a plain UNORM texture.
    let c = sqrt(clamp(albedo * v.face.x, vec3<f32>(0.0), vec3<f32>(1.0)));
    return vec4<f32>(c, 1.0);
}

@fragment
fn fs_shaded(v: VOut) -> ShadedOut {
    var o: ShadedOut;
    o.colour = shade(v);
    o.id = v.id;
    o.depth = bitcast<u32>(v.depth);
    return o;
}

struct PlainOut {
    @location(0) colour: vec4<f32>,
    @location(1) id: u32,
};

// The shaded frame without the metric depth target (episodes store no depth): one attachment
// less to write per fragment.
@fragment
fn fs_plain(v: VOut) -> PlainOut {
    var o: PlainOut;
    o.colour = shade(v);
    o.id = v.id;
    return o;
}

@fragment
fn fs_visible(v: VOut) -> @location(0) u32 {
    return select(0u, 1u, v.id == fr.target_id);
}

@fragment
fn fs_cover() -> @location(0) u32 {
    return 1u;
}

// A triangle covering the whole viewport on the far plane (depth exactly 1.0, as the depth
// clear writes): drawn with depth compare Always inside a scissor it resets depth and mask there
// only, where a render pass's clear fills the whole attachment.
@vertex
fn vs_fill(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 1.0, 1.0);
}

@fragment
fn fs_zero() -> @location(0) u32 {
    return 0u;
}
