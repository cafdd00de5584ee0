// Shading part "bindings": the constants, the structs shared with Rust and every resource of
// the shading pass's three bind groups (render::shade::shading_layouts, checked binding by
// binding against every method's module by tests/render_layout.rs). Every method's module
// holds this part first (render::shade::manifest).
//
// Each struct is the twin of a `#[repr(C)]` Rust struct, its layout checked by
// tests/render_layout.rs: FrameUniforms, GpuLight and PassRange of render::shade, GpuRegion
// and GpuCell of render::regions (MeshUniforms is in mesh_uniforms.wgsl, which the masked
// shadow pass reads too).

const PI: f32 = 3.14159265358979;

// Codes of mesh.glossy_kind (render::regions::GLOSSY_*).
const GLOSSY_NONE: u32 = 0u;
const GLOSSY_PHONG: u32 = 1u;
const GLOSSY_MIRROR: u32 = 2u;
const GLOSSY_MOMENT: u32 = 3u;
// Entries of mesh.horizon (pemlight_core::model::HORIZON_TABLE_LEN).
const HORIZON_TABLE_LEN: u32 = 64u;

// Twin of the Rust `render::shade::FrameUniforms` (layout checked by tests/render_layout.rs).
struct FrameUniforms {
    // Clip coordinates from world coordinates (perspective, wgpu depth range).
    clip_from_world: mat4x4<f32>,
    // Camera position, world space.
    camera_origin: vec3<f32>,
    // Number of lights N.
    n_lights: u32,
    // Camera right vector (image +x).
    camera_right: vec3<f32>,
    // tan(fov_y / 2).
    tan_half_fov: f32,
    // Camera up vector (image −y).
    camera_up: vec3<f32>,
    // Width / height.
    aspect: f32,
    // Camera viewing direction.
    camera_forward: vec3<f32>,
    // 1 to apply the shadow maps, 0 for every region fully visible (`--no-visibility`).
    visibility: u32,
    // Image size in pixels.
    image_size: vec2<f32>,
    // λ(0): the MIP level of the diffuse lobe.
    diffuse_level: f32,
    // Light-bleeding reduction of the VSM test, in [0, 1).
    bleed: f32,
    // Smallest variance of the VSM test.
    min_variance: f32,
    // Receiver depth bias of the VSM test.
    depth_bias: f32,
    // Shadow-map edge in texels.
    shadow_map_size: u32,
    // Face size of the environment cube (background, mirror of the regions method).
    env_face_size: u32,
}

// Twin of the Rust `render::shade::GpuLight`.
struct GpuLight {
    // World → light clip coordinates (x, y in [−1, 1], depth in [0, 1]).
    light_from_world: mat4x4<f32>,
    // Unit direction towards the light (the region's centroid).
    direction: vec3<f32>,
    // Solid angle of the region, sr.
    solid_angle: f32,
    // RGB power of the region, Σ radiance × solid angle.
    power: vec3<f32>,
    // 1 to blend the fine and wide tests by the blockers' distance.
    contact: u32,
    // World-space depth range of its view, metres per unit of light depth.
    depth_range: f32,
    // Penumbra σ per metre of blocker distance.
    penumbra_slope: f32,
    // World-space σ of the fine moments' blur.
    sigma_fine: f32,
    // World-space σ of the wide moments' blur.
    sigma_wide: f32,
    // The wide moments' tile in the atlas: texel origin x, y, edge in texels, page.
    wide_tile: vec4<u32>,
    // The fine moments' tile (contact hardening; the wide tile without).
    fine_tile: vec4<u32>,
}

// Twin of the Rust `render::regions::GpuRegion`.
struct GpuRegion {
    // ∫_R L_red ω dω (xyz) and the mean red radiance (w).
    red: vec4<f32>,
    // The same for green.
    green: vec4<f32>,
    // The same for blue.
    blue: vec4<f32>,
    // Axis (xyz) and sin of the radius (w) of a cone holding the region.
    cone: vec4<f32>,
    // First quadrilateral in `corners` (four corners each).
    first_quad: u32,
    // Quadrilaterals (one per face the region covers).
    quad_count: u32,
    // First cell in `cells`.
    first_cell: u32,
    // Cells (the region's texel rectangle cut into at most 4 × 4).
    cell_count: u32,
    // Face coordinates of the cells' first column edges (the first `columns`).
    cell_u: vec4<f32>,
    // The same for the rows.
    cell_v: vec4<f32>,
    // Face coordinate where the last column ends.
    cell_u_end: f32,
    // Face coordinate where the last row ends.
    cell_v_end: f32,
    // Columns (bits 0–7) and rows (bits 8–15) of cells on each face.
    cell_grid: u32,
    // Face of quadrilateral q in bits 3q to 3q + 2.
    faces: u32,
    // ∫_R ω dω, the region's vector solid angle (xyz), and its solid angle (w).
    solid: vec4<f32>,
}

// Twin of the Rust `render::regions::GpuCell`: a texel rectangle inside a region.
struct GpuCell {
    // ∫_c L_red ω dω (xyz) and the cell's mean red radiance (w).
    red: vec4<f32>,
    // The same for green.
    green: vec4<f32>,
    // The same for blue.
    blue: vec4<f32>,
    // Unit corner directions in order around the cell (xyz).
    corners: array<vec4<f32>, 4>,
}

// Twin of the Rust `render::shade::PassRange`.
struct PassRange {
    // First light of the pass.
    first_light: u32,
    // Lights in the pass.
    light_count: u32,
    // Padding to 16 bytes.
    _pad0: u32,
    // Padding to 16 bytes.
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> frame: FrameUniforms;
@group(0) @binding(1) var<storage, read> lights: array<GpuLight>;
// Bindings 2 and 9, the sparse PEMs' texels and pages, are declared by the part that reads
// them, pem/sparse_lookup.wgsl (pemlight_gpu::pem::sparse), which the manifest puts in every
// method's module.
@group(0) @binding(3) var pem_sampler: sampler;
@group(0) @binding(4) var<storage, read> pem_scales: array<f32>;
@group(0) @binding(5) var moments: texture_2d_array<f32>;
@group(0) @binding(6) var environment: texture_2d_array<f32>;
@group(0) @binding(7) var<storage, read> regions: array<GpuRegion>;
@group(0) @binding(8) var<storage, read> corners: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> cells: array<GpuCell>;
@group(0) @binding(11) var<uniform> tables: AlbedoTables;

@group(1) @binding(0) var<uniform> mesh: MeshUniforms;
// The Phong material's prefiltered lobe, or the environment's GGX ladder for a glTF one.
@group(1) @binding(1) var glossy_env: texture_cube<f32>;
// The material's textures (render::material::SLOTS), each with its sampler.
@group(1) @binding(2) var tex_base: texture_2d<f32>;
@group(1) @binding(3) var smp_base: sampler;
@group(1) @binding(4) var tex_mr: texture_2d<f32>;
@group(1) @binding(5) var smp_mr: sampler;
@group(1) @binding(6) var tex_normal: texture_2d<f32>;
@group(1) @binding(7) var smp_normal: sampler;
@group(1) @binding(8) var tex_occlusion: texture_2d<f32>;
@group(1) @binding(9) var smp_occlusion: sampler;
@group(1) @binding(10) var tex_emissive: texture_2d<f32>;
@group(1) @binding(11) var smp_emissive: sampler;
@group(1) @binding(12) var tex_sheen_color: texture_2d<f32>;
@group(1) @binding(13) var smp_sheen_color: sampler;
@group(1) @binding(14) var tex_sheen_roughness: texture_2d<f32>;
@group(1) @binding(15) var smp_sheen_roughness: sampler;

@group(2) @binding(0) var<uniform> range: PassRange;
