//! Shading: the per-pixel PEM sum (Knuth et al. 2014, §3.4, Eq. 5; docs/design.md "The shading
//! model") and its baselines, drawn after a depth pre-pass. The WGSL is a set of parts in
//! `render/shade/`, one per lighting method besides the shared ones; [`manifest`] lists them
//! and assembles the module of the renderer's own method, the only one it compiles (see the
//! parts for the arithmetic).
//!
//! # Passes
//!
//! 1. **Depth pre-pass**: every mesh, depth only, with the camera's `clip_from_world`.
//! 2. **Shading** (single-pass mode): one render pass that draws the environment where the
//!    pre-pass left the far plane (a full-screen triangle at depth 1, depth test
//!    `LessEqual`; optional, default on) and every mesh with depth test `Equal`, so each
//!    pixel is shaded once, by a fragment shader that loops over all N PEMs of the cube
//!    array: there is no per-pass limit on N.
//! 3. **Paper multi-pass** (`--mode paper-multipass`, Knuth et al. §5 "Performance"): the
//!    paper's implementation, `pems_per_pass` (12) PEMs and shadow maps per pass, each pass
//!    re-drawing the geometry and *adding* its lights' share by blending (`One + One`). The
//!    PEMs and maps of a pass are a range of the same arrays here (the paper bound twelve
//!    separate textures, which GL's texture-unit count forced); what the mode reproduces is
//!    the cost: ⌈N/12⌉ geometry passes and blending. The blended target is `Rgba32Float`
//!    where the device can blend it (`FLOAT32_BLENDABLE`), else `Rgba16Float` (values beyond
//!    65504 saturate to infinity there). The ambient-occlusion baseline needs all N
//!    visibilities for its one factor, so each of its passes computes the factor over all N.
//!
//! The single-pass target is `Rgba32Float`; the frame is read back as linear radiance.
//!
//! # Multisampling
//!
//! With `--msaa N` > 1 (default 4) the pre-pass and the shading passes draw into an N-sample
//! depth target and an N-sample colour target, resolved (the mean of the N samples: a box
//! filter over the pixel, as `pemlight reference --pixel-filter box` has it) into the
//! single-sample frame at the end of the last shading pass. The fragment shader still runs
//! once per pixel and triangle, at the pixel centre; coverage and depth are per sample, so the
//! `Equal` depth test of the shading pass holds per sample, and a silhouette pixel gets the
//! share of its samples each surface covers. Where the device cannot multisample
//! `Rgba32Float` with N samples (WebGPU guarantees none; lavapipe can), the colour targets
//! are `Rgba16Float` ([`frame_color_format`]), which every device multisamples 4×.

use super::error::RenderError;
use super::geometry::{vertex_layouts, GpuMesh};
use super::timing::{render_writes, Timestamps};
use crate::context::GpuContext;
use crate::error::GpuError;
use crate::plumbing::{
    buffer_with, pipeline_layout, shader_module, storage_buffer, uniform_buffer, upload_texture,
    BindLayout, LayoutBuilder, UniformArray,
};
use pemlight_core::scene::settings::{RenderMode, ShadowMode};
use pemlight_core::CubeMap;
use std::ops::Range;

pub mod manifest;

pub use manifest::{shading_parts, shading_source, ShaderPart, SHADING_METHODS};

/// Depth format of the camera's depth buffer.
pub const CAMERA_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The largest Phong exponent of the directional-light baseline: the calibration grid's
/// mirror end (`s = 10⁴`); a perfect mirror (`g = 1`, `s = ∞`) would reflect a directional
/// light into a set of measure zero.
pub const MAX_PHONG_EXPONENT: f32 = 1e4;

/// Per-frame uniforms (`FrameUniforms` in `shade/bindings.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FrameUniforms {
    /// Clip coordinates from world coordinates (column-major).
    pub clip_from_world: [[f32; 4]; 4],
    /// Camera position, world space.
    pub camera_origin: [f32; 3],
    /// Number of lights N.
    pub n_lights: u32,
    /// Camera right vector (image +x).
    pub camera_right: [f32; 3],
    /// `tan(fov_y / 2)`.
    pub tan_half_fov: f32,
    /// Camera up vector (image −y).
    pub camera_up: [f32; 3],
    /// Width / height.
    pub aspect: f32,
    /// Camera viewing direction.
    pub camera_forward: [f32; 3],
    /// 1 to apply the shadow maps, 0 for every region fully visible (`--no-visibility`).
    pub visibility: u32,
    /// Image size in pixels.
    pub image_size: [f32; 2],
    /// λ(0), the MIP level of the diffuse lobe.
    pub diffuse_level: f32,
    /// Light-bleeding reduction of the VSM test, in [0, 1).
    pub bleed: f32,
    /// Smallest variance of the VSM test.
    pub min_variance: f32,
    /// Receiver depth bias of the VSM test.
    pub depth_bias: f32,
    /// Shadow-map edge in texels.
    pub shadow_map_size: u32,
    /// Face size of the environment cube (background, and the mirror of the regions
    /// method).
    pub env_face_size: u32,
}

/// One light (`GpuLight` in `shade/bindings.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuLight {
    /// World → light clip coordinates (column-major), from
    /// [`pemlight_core::shadow_fit::fit_light`].
    pub light_from_world: [[f32; 4]; 4],
    /// Unit direction towards the light.
    pub direction: [f32; 3],
    /// Solid angle of the region, sr.
    pub solid_angle: f32,
    /// RGB power of the region, Σ radiance × solid angle.
    pub power: [f32; 3],
    /// 1 to blend the fine and wide tests by the blockers' distance (contact hardening).
    pub contact: u32,
    /// World-space depth range of its view, metres per unit of light depth.
    pub depth_range: f32,
    /// Penumbra σ per metre of blocker distance ([`super::shadow::penumbra_slope`]).
    pub penumbra_slope: f32,
    /// World-space σ of the fine moments' blur.
    pub sigma_fine: f32,
    /// World-space σ of the wide moments' blur.
    pub sigma_wide: f32,
    /// The wide moments' tile in the atlas ([`super::shadow`], "Storage"): texel origin x,
    /// y, edge in texels, page.
    pub wide_tile: [u32; 4],
    /// The fine moments' tile (contact hardening; the wide tile without), as `wide_tile`.
    pub fine_tile: [u32; 4],
}

/// Per-mesh uniforms (`MeshUniforms` in `shade/bindings.wgsl`): the material's factors (one
/// model's fields are used, the other's are zero) and what the shader needs of its textures.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MeshUniforms {
    /// Phong: diffuse albedo (linear RGB), multiplied by the base-colour texture.
    pub kd: [f32; 3],
    /// Phong: λ(g), the MIP level of the glossy lobe.
    pub glossy_level: f32,
    /// Phong: glossy weight (linear RGB).
    pub ks: [f32; 3],
    /// Phong: exponent `min(1/(1 − g), MAX_PHONG_EXPONENT)` of the directional-light
    /// baseline.
    pub phong_exponent: f32,
    /// glTF: `baseColorFactor` (RGB, alpha).
    pub base_color: [f32; 4],
    /// glTF: emitted radiance (`emissiveFactor` × `emissiveStrength`).
    pub emissive: [f32; 3],
    /// [`MODEL_PHONG`] or [`MODEL_GLTF`].
    pub model: u32,
    /// glTF: `sheenColorFactor`.
    pub sheen_color: [f32; 3],
    /// glTF: `sheenRoughnessFactor`.
    pub sheen_roughness: f32,
    /// glTF: `metallicFactor`.
    pub metallic: f32,
    /// glTF: `roughnessFactor` (perceptual).
    pub roughness: f32,
    /// glTF: `normalTexture.scale`.
    pub normal_scale: f32,
    /// glTF: `occlusionTexture.strength`.
    pub occlusion_strength: f32,
    /// glTF: the `alphaCutoff` of a masked material, −1 for an opaque one.
    pub alpha_cutoff: f32,
    /// Phong, regions method: [`super::regions::GLOSSY_NONE`], [`super::regions::GLOSSY_PHONG`]
    /// (the mesh's prefiltered cube), [`super::regions::GLOSSY_MIRROR`] (the environment
    /// along r) or [`super::regions::GLOSSY_MOMENT`] (the regions' moments, for the widest
    /// lobes).
    pub glossy_kind: u32,
    /// The factor the mesh's glossy cube (the Phong lobe's, or the GGX ladder) is stored
    /// multiplied by.
    pub glossy_scale: f32,
    /// 1 when the shadow maps' visibility applies to the mesh; 0 for a caster-only mesh,
    /// which is lit as if nothing stood in its way.
    pub receives_shadows: u32,
    /// Per texture slot k ([`super::material::SLOTS`]): rows 2k and 2k + 1 of its
    /// `KHR_texture_transform`, `(m00, m01, m02, texcoord set)` and `(m10, m11, m12,
    /// present)` ([`texture_rows`]).
    pub textures: [[f32; 4]; 14],
    /// Phong: the lobe's fraction above the horizon `H_s(μ)` at `√μ = k/63`, k = 0 … 63
    /// ([`pemlight_core::model::HorizonTable`]), four to a vector.
    pub horizon: [[f32; 4]; 16],
}

/// `MeshUniforms::model` of a Phong material (`MODEL_PHONG` in `shade/material.wgsl`).
pub const MODEL_PHONG: u32 = 0;
/// `MeshUniforms::model` of a glTF material (`MODEL_GLTF`).
pub const MODEL_GLTF: u32 = 1;

/// The rows of [`MeshUniforms::textures`] for `textures`: each slot's transform (the
/// identity without a texture), its texture-coordinate set and whether it is present.
pub fn texture_rows(textures: &pemlight_core::scene::texture::MaterialTextures) -> [[f32; 4]; 14] {
    let mut rows = [[0.0f32; 4]; 14];
    for (k, slot) in super::material::slots(textures).into_iter().enumerate() {
        let (m, set, present) = match slot {
            Some(t) => (t.transform.matrix(), t.texcoord as f32, 1.0),
            None => (glam::Mat3::IDENTITY, 0.0, 0.0),
        };
        // Column-major: column c holds (m0c, m1c, m2c).
        rows[2 * k] = [m.x_axis.x, m.y_axis.x, m.z_axis.x, set];
        rows[2 * k + 1] = [m.x_axis.y, m.y_axis.y, m.z_axis.y, present];
    }
    rows
}

/// The lights of one shading pass (`PassRange` in `shade/bindings.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PassRange {
    /// First light of the pass.
    pub first_light: u32,
    /// Lights in the pass.
    pub light_count: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding to 16 bytes.
    pub _pad1: u32,
}

/// The light ranges of the shading passes: one range of all `n` lights, or ranges of
/// `per_pass` lights in the paper's multi-pass mode.
pub fn pass_ranges(mode: RenderMode, n: usize, per_pass: usize) -> Vec<Range<u32>> {
    match mode {
        RenderMode::Single => std::iter::once(0..n as u32).collect(),
        RenderMode::PaperMultipass => {
            let per = per_pass.max(1);
            (0..n.div_ceil(per))
                .map(|p| (p * per) as u32..((p + 1) * per).min(n) as u32)
                .collect()
        }
    }
}

/// The colour format of the shading target for `mode` on a device with `features`.
pub fn color_format(mode: RenderMode, features: wgpu::Features) -> wgpu::TextureFormat {
    match mode {
        RenderMode::Single => wgpu::TextureFormat::Rgba32Float,
        RenderMode::PaperMultipass if features.contains(wgpu::Features::FLOAT32_BLENDABLE) => {
            wgpu::TextureFormat::Rgba32Float
        }
        RenderMode::PaperMultipass => wgpu::TextureFormat::Rgba16Float,
    }
}

/// The format features of `format` on `ctx`'s device: the adapter's own where the device
/// was opened with `TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES`, else the ones WebGPU
/// guarantees (what wgpu validates against either way).
pub fn format_features(
    ctx: &GpuContext,
    format: wgpu::TextureFormat,
) -> wgpu::TextureFormatFeatures {
    let features = ctx.device.features();
    if features.contains(wgpu::Features::TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES) {
        ctx.adapter.get_texture_format_features(format)
    } else {
        format.guaranteed_format_features(features)
    }
}

/// The colour format of the frame for `mode` with `samples` samples per pixel on `ctx`'s
/// device ([`pick_frame_format`]).
///
/// Errors: [`RenderError::Setting`] (`--msaa`) when the device cannot multisample any
/// candidate with that many samples, naming the missing flag and the counts it can do.
pub fn frame_color_format(
    ctx: &GpuContext,
    mode: RenderMode,
    samples: u32,
) -> Result<wgpu::TextureFormat, RenderError> {
    pick_frame_format(mode, ctx.device.features(), samples, |f| {
        format_features(ctx, f)
    })
}

/// The colour format of the frame: with one sample [`color_format`]; with more, the first
/// of [`color_format`] and `Rgba16Float` whose `features` allow `samples` samples
/// (`MULTISAMPLE_X{samples}`), resolving (`MULTISAMPLE_RESOLVE`) and, in the paper's
/// multi-pass mode, blending, while the depth format [`CAMERA_DEPTH_FORMAT`] allows
/// `samples` too. `Rgba16Float` keeps 11 significant bits (a relative rounding of 2⁻¹¹) and
/// saturates beyond 65504, which no test scene reaches.
pub fn pick_frame_format(
    mode: RenderMode,
    device_features: wgpu::Features,
    samples: u32,
    features: impl Fn(wgpu::TextureFormat) -> wgpu::TextureFormatFeatures,
) -> Result<wgpu::TextureFormat, RenderError> {
    use wgpu::TextureFormatFeatureFlags as F;
    let base = color_format(mode, device_features);
    if samples == 1 {
        return Ok(base);
    }
    let depth_ok = |n: u32| {
        features(CAMERA_DEPTH_FORMAT)
            .flags
            .sample_count_supported(n)
    };
    let usable = |f: wgpu::TextureFormat, n: u32| {
        let flags = features(f).flags;
        flags.sample_count_supported(n)
            && flags.contains(F::MULTISAMPLE_RESOLVE)
            && (mode == RenderMode::Single || flags.contains(F::BLENDABLE))
            && depth_ok(n)
    };
    let candidates = [base, wgpu::TextureFormat::Rgba16Float];
    if let Some(f) = candidates.into_iter().find(|&f| usable(f, samples)) {
        return Ok(f);
    }
    let counts: Vec<String> = pemlight_core::scene::settings::MSAA_COUNTS
        .into_iter()
        .filter(|&n| n == 1 || candidates.into_iter().any(|f| usable(f, n)))
        .map(|n| n.to_string())
        .collect();
    Err(RenderError::Setting {
        flag: "--msaa",
        value: samples.to_string(),
        reason: format!(
            "the device cannot draw {samples} samples per pixel: neither {base:?} nor \
             Rgba16Float (with {CAMERA_DEPTH_FORMAT:?} depth) has \
             TextureFormatFeatureFlags::MULTISAMPLE_X{samples} with MULTISAMPLE_RESOLVE; \
             it can do --msaa {}",
            counts.join(", ")
        ),
    })
}

/// Where the shading passes draw: the single-sample frame colour `color`, or with
/// multisampling `multisampled`, resolved into `color` by the last pass; `depth` has the
/// colour's sample count.
pub(crate) struct ShadeTarget<'a> {
    /// The single-sample colour target (the frame, or a caller's target).
    pub color: &'a wgpu::TextureView,
    /// The multisampled colour target, `None` with one sample.
    pub multisampled: Option<&'a wgpu::TextureView>,
    /// The depth target the pre-pass filled.
    pub depth: &'a wgpu::TextureView,
}

/// What the shading passes bind besides the meshes.
pub(crate) struct ShadeInputs<'a> {
    /// The sparse PEM texels (`array<vec2<u32>>`, [`crate::pem::sparse`]).
    pub pem_texels: &'a wgpu::Buffer,
    /// The sparse PEM pages with their header (`array<vec4<u32>>`).
    pub pem_pages: &'a wgpu::Buffer,
    /// The PEM scale factors (`array<f32>`).
    pub pem_scales: &'a wgpu::Buffer,
    /// The shadow moments array (any `D2Array` of an unfilterable float format when there
    /// are no shadows).
    pub moments: &'a wgpu::TextureView,
    /// The unmasked environment for the background.
    pub environment: &'a CubeMap,
    /// The regions of the regions method, their quadrilaterals' corners and their cells.
    pub regions: &'a super::regions::RegionData,
    /// The glTF lobes' tables.
    pub tables: &'a super::material::GpuTables,
}

/// Pipelines, bind groups and uniform buffers of the pre-pass and the shading passes.
pub(crate) struct Shading {
    pub frame_buffer: wgpu::Buffer,
    pub lights_buffer: wgpu::Buffer,
    ranges: Vec<Range<u32>>,
    global_group: wgpu::BindGroup,
    range_group: wgpu::BindGroup,
    mesh_layout: BindLayout<MESH_ENTRIES>,
    /// The pipelines at the renderer's sample count.
    pipelines: ShadePipelines,
    /// The same with one sample per pixel, for single-sample frames of a multisampled
    /// renderer ([`Shading::ensure_single`]); `None` until the first.
    single: Option<ShadePipelines>,
    /// What the pipelines are built from.
    module: wgpu::ShaderModule,
    layout: wgpu::PipelineLayout,
    mode: RenderMode,
    samples: u32,
    /// Format of the colour target.
    pub color_format: wgpu::TextureFormat,
    /// Bytes of the environment texture.
    pub env_bytes: u64,
    /// Per shading pass its range of lights, bound at a dynamic offset per pass.
    range_uniforms: UniformArray<PassRange>,
    regions_buffer: wgpu::Buffer,
    corners_buffer: wgpu::Buffer,
    cells_buffer: wgpu::Buffer,
    tables_buffer: wgpu::Buffer,
    /// A 1×1 cube bound by meshes that have no prefiltered glossy cube.
    pub no_glossy: wgpu::TextureView,
    /// Whether the first shading pass draws the environment behind the scene.
    draw_background: bool,
}

/// Uploads the environment cube as a 6-layer `Rgba32Float` array (face order of
/// [`pemlight_core::Face`]).
fn upload_environment(
    ctx: &GpuContext,
    cube: &CubeMap,
) -> Result<(wgpu::TextureView, u64), RenderError> {
    let s = cube.size as u32;
    let bytes = 6 * s as u64 * s as u64 * 16;
    let texels: Vec<[f32; 4]> = cube.data.iter().map(|c| [c.x, c.y, c.z, 1.0]).collect();
    let texture = upload_texture(
        ctx,
        "environment texture",
        wgpu::TextureFormat::Rgba32Float,
        [s, s, 6],
        &[bytemuck::cast_slice(&texels)],
        wgpu::TextureUsages::TEXTURE_BINDING,
    )?;
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        label: Some("environment texture view"),
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        ..Default::default()
    });
    Ok((view, bytes))
}

/// The layout of a mesh's bind group (group 1): its uniforms, its glossy cube, then every
/// texture slot's texture and sampler ([`super::material::SLOTS`]).
fn mesh_layout() -> LayoutBuilder {
    let mut b = LayoutBuilder::new("shading mesh", wgpu::ShaderStages::VERTEX_FRAGMENT)
        .uniform::<MeshUniforms>()
        .visible(wgpu::ShaderStages::FRAGMENT)
        .float_texture(wgpu::TextureViewDimension::Cube, true);
    for _ in super::material::SLOTS {
        b = b
            .float_texture(wgpu::TextureViewDimension::D2, true)
            .sampler(wgpu::SamplerBindingType::Filtering);
    }
    b
}

/// Entries of the mesh group: uniforms, glossy cube, a texture and a sampler per slot.
pub const MESH_ENTRIES: usize = 2 + 2 * super::material::SLOTS.len();

/// The shading pass's bind-group layouts, groups 0, 1 and 2 of `shade/bindings.wgsl` (and
/// the PEM pages of `pem/sparse_lookup.wgsl`), the same for every method: the frame
/// (uniforms, lights, PEMs, shadow atlas, regions, the glTF lobes' tables), the mesh
/// (uniforms, glossy cube, textures) and the pass range.
pub fn shading_layouts() -> [LayoutBuilder; 3] {
    let d = wgpu::TextureViewDimension::D2Array;
    let fragment = wgpu::ShaderStages::FRAGMENT;
    [
        LayoutBuilder::new("shading global", wgpu::ShaderStages::VERTEX_FRAGMENT)
            .uniform::<FrameUniforms>()
            .visible(fragment)
            .storage()
            .storage()
            .sampler(wgpu::SamplerBindingType::Filtering)
            .storage()
            .float_texture(d, false)
            .float_texture(d, false)
            .storage()
            .storage()
            .storage()
            .storage()
            .uniform::<super::material::GpuTables>(),
        mesh_layout(),
        LayoutBuilder::new("shading pass-range", wgpu::ShaderStages::VERTEX_FRAGMENT)
            .dynamic_uniform::<PassRange>(),
    ]
}

impl Shading {
    /// Pipelines and bind groups of lighting method `method` ([`shading_source`]) for `n`
    /// lights in `mode` with `per_pass` lights a pass, drawing the environment behind the
    /// scene when `draw_background`, into colour targets of `color_format`
    /// ([`frame_color_format`]) with `samples` samples per pixel.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ctx: &GpuContext,
        method: ShadowMode,
        n: usize,
        mode: RenderMode,
        per_pass: usize,
        draw_background: bool,
        color_format: wgpu::TextureFormat,
        samples: u32,
        inputs: &ShadeInputs<'_>,
    ) -> Result<Shading, RenderError> {
        let device = &ctx.device;
        let module = shader_module(
            ctx,
            &format!("shading shader ({method:?})"),
            &shading_source(method),
        )?;
        let [global_layout, mesh_layout, range_layout] = shading_layouts();
        let global_layout = global_layout.build::<12>(ctx)?;
        let mesh_layout = mesh_layout.build::<MESH_ENTRIES>(ctx)?;
        let range_layout = range_layout.build::<1>(ctx)?;
        let layout = pipeline_layout(
            ctx,
            "shading",
            &[
                global_layout.layout(),
                mesh_layout.layout(),
                range_layout.layout(),
            ],
        )?;

        let frame_buffer = uniform_buffer(
            ctx,
            "shading frame uniforms",
            std::mem::size_of::<FrameUniforms>() as u64,
        )?;
        let lights_buffer = storage_buffer(
            ctx,
            "shading lights",
            (n * std::mem::size_of::<GpuLight>()) as u64,
            wgpu::BufferUsages::empty(),
        )?;
        let ranges = pass_ranges(mode, n, per_pass);
        let range_uniforms = UniformArray::new(ctx, "shading pass ranges", ranges.len())?;
        let range_entries: Vec<PassRange> = ranges
            .iter()
            .map(|r| PassRange {
                first_light: r.start,
                light_count: r.end - r.start,
                _pad0: 0,
                _pad1: 0,
            })
            .collect();
        range_uniforms.write(&ctx.queue, &range_entries);

        let (env_view, env_bytes) = upload_environment(ctx, inputs.environment)?;
        let regions_buffer = buffer_with(
            ctx,
            "shading regions",
            bytemuck::cast_slice(&inputs.regions.regions),
            wgpu::BufferUsages::STORAGE,
        )?;
        let corners_buffer = buffer_with(
            ctx,
            "shading region corners",
            bytemuck::cast_slice(&inputs.regions.corners),
            wgpu::BufferUsages::STORAGE,
        )?;
        let cells_buffer = buffer_with(
            ctx,
            "shading region cells",
            bytemuck::cast_slice(&inputs.regions.cells),
            wgpu::BufferUsages::STORAGE,
        )?;
        let tables_buffer = buffer_with(
            ctx,
            "shading albedo tables",
            bytemuck::bytes_of(inputs.tables),
            wgpu::BufferUsages::UNIFORM,
        )?;
        let no_glossy = super::regions::upload_glossy_cube(
            ctx,
            "unused glossy cube",
            &CubeMap::filled(1, pemlight_core::Rgb::ZERO),
        )?
        .view;
        let sampler = ctx.checked("glossy cube trilinear sampler", 0, || {
            device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("glossy cube trilinear sampler"),
                address_mode_u: wgpu::AddressMode::ClampToEdge,
                address_mode_v: wgpu::AddressMode::ClampToEdge,
                address_mode_w: wgpu::AddressMode::ClampToEdge,
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                mipmap_filter: wgpu::MipmapFilterMode::Linear,
                ..Default::default()
            })
        })?;
        let global_group = global_layout.bind(
            ctx,
            "shading global bind group",
            [
                frame_buffer.as_entire_binding(),
                lights_buffer.as_entire_binding(),
                inputs.pem_texels.as_entire_binding(),
                wgpu::BindingResource::Sampler(&sampler),
                inputs.pem_scales.as_entire_binding(),
                wgpu::BindingResource::TextureView(inputs.moments),
                wgpu::BindingResource::TextureView(&env_view),
                regions_buffer.as_entire_binding(),
                corners_buffer.as_entire_binding(),
                inputs.pem_pages.as_entire_binding(),
                cells_buffer.as_entire_binding(),
                tables_buffer.as_entire_binding(),
            ],
        )?;
        let range_group = range_layout.bind(
            ctx,
            "shading pass-range bind group",
            [range_uniforms.binding()],
        )?;

        let pipelines = build_pipelines(ctx, &module, &layout, mode, color_format, samples)?;
        Ok(Shading {
            frame_buffer,
            lights_buffer,
            ranges,
            global_group,
            range_group,
            mesh_layout,
            pipelines,
            single: None,
            module,
            layout,
            mode,
            samples,
            color_format,
            env_bytes,
            range_uniforms,
            regions_buffer,
            corners_buffer,
            cells_buffer,
            tables_buffer,
            no_glossy,
            draw_background,
        })
    }

    /// Builds the single-sample pipelines of a multisampled shading (once; nothing for a
    /// single-sample one, whose own pipelines are single-sample).
    pub fn ensure_single(&mut self, ctx: &GpuContext) -> Result<(), RenderError> {
        if self.samples > 1 && self.single.is_none() {
            self.single = Some(build_pipelines(
                ctx,
                &self.module,
                &self.layout,
                self.mode,
                self.color_format,
                1,
            )?);
        }
        Ok(())
    }

    /// The pipelines of a frame with `single_sample` (the renderer's own when it is
    /// single-sample, or before [`Shading::ensure_single`]).
    fn pipelines(&self, single_sample: bool) -> &ShadePipelines {
        match (&self.single, single_sample) {
            (Some(p), true) => p,
            _ => &self.pipelines,
        }
    }

    /// The bind group of one mesh: its uniforms, kd texture and prefiltered glossy cube
    /// ([`Shading::no_glossy`] when it has none).
    pub fn mesh_bind_group(
        &self,
        ctx: &GpuContext,
        index: usize,
        uniforms: &wgpu::Buffer,
        mesh: &GpuMesh,
        glossy: &wgpu::TextureView,
    ) -> Result<wgpu::BindGroup, GpuError> {
        let mut entries = vec![
            uniforms.as_entire_binding(),
            wgpu::BindingResource::TextureView(glossy),
        ];
        for slot in &mesh.textures.slots {
            entries.push(wgpu::BindingResource::TextureView(&slot.view));
            entries.push(wgpu::BindingResource::Sampler(&slot.sampler));
        }
        let entries: [wgpu::BindingResource<'_>; MESH_ENTRIES] =
            entries.try_into().map_err(|_| GpuError::InvalidInput {
                parameter: "textures",
                reason: format!("mesh {index}: a texture slot is missing"),
            })?;
        self.mesh_layout
            .bind(ctx, &format!("mesh {index} shading bind group"), entries)
    }

    /// Bytes of the uniform and light buffers.
    pub fn buffer_bytes(&self) -> u64 {
        self.frame_buffer.size()
            + self.lights_buffer.size()
            + self.range_uniforms.buffer().size()
            + self.regions_buffer.size()
            + self.corners_buffer.size()
            + self.cells_buffer.size()
            + self.tables_buffer.size()
    }

    /// Number of shading passes per frame.
    pub fn pass_count(&self) -> usize {
        self.ranges.len()
    }

    /// Records the depth pre-pass (timestamp category `k`), single-sample when
    /// `single_sample` (into a single-sample `depth`).
    #[allow(clippy::too_many_arguments)]
    pub fn encode_prepass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        depth: &wgpu::TextureView,
        meshes: &[(&GpuMesh, &wgpu::BindGroup)],
        ts: Option<&Timestamps>,
        k: u32,
        single_sample: bool,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("depth pre-pass"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: render_writes(ts, k, true, true),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.global_group, &[]);
        pass.set_bind_group(2, &self.range_group, &[0]);
        for (mesh, group) in meshes {
            if mesh.index_count == 0 {
                continue;
            }
            let pipelines = self.pipelines(single_sample);
            pass.set_pipeline(if mesh.masked {
                &pipelines.masked_prepass
            } else {
                &pipelines.prepass
            });
            pass.set_bind_group(1, *group, &[]);
            bind_vertices(&mut pass, mesh);
            pass.draw_indexed(0..mesh.index_count, 0, 0..1);
        }
    }

    /// Records the shading passes (timestamp category `k`): the background (when the
    /// shading was made with it) and every mesh, once per light range; single-sample when
    /// `single_sample` (into a target without a multisampled colour).
    #[allow(clippy::too_many_arguments)]
    pub fn encode_shading(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &ShadeTarget<'_>,
        meshes: &[(&GpuMesh, &wgpu::BindGroup)],
        ts: Option<&Timestamps>,
        k: u32,
        single_sample: bool,
    ) {
        let pipelines = self.pipelines(single_sample);
        let passes = self.ranges.len();
        for p in 0..passes {
            let last = p + 1 == passes;
            // Multisampled, the passes add into the samples (kept between passes) and the last
            // one resolves them into the frame; the samples themselves are not needed after.
            let (view, resolve_target, store) = match target.multisampled {
                Some(ms) if last => (ms, Some(target.color), wgpu::StoreOp::Discard),
                Some(ms) => (ms, None, wgpu::StoreOp::Store),
                None => (target.color, None, wgpu::StoreOp::Store),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some(&format!("shading pass {p}")),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target,
                    ops: wgpu::Operations {
                        load: if p == 0 {
                            wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT)
                        } else {
                            wgpu::LoadOp::Load
                        },
                        store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: target.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: render_writes(ts, k, p == 0, last),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.global_group, &[]);
            pass.set_bind_group(2, &self.range_group, &[self.range_uniforms.offset(p)]);
            if p == 0 && self.draw_background {
                if let Some((_, group)) = meshes.first() {
                    pass.set_bind_group(1, *group, &[]);
                    pass.set_pipeline(&pipelines.background);
                    pass.draw(0..3, 0..1);
                }
            }
            pass.set_pipeline(&pipelines.shade);
            for (mesh, group) in meshes {
                if mesh.index_count == 0 {
                    continue;
                }
                pass.set_bind_group(1, *group, &[]);
                bind_vertices(&mut pass, mesh);
                pass.draw_indexed(0..mesh.index_count, 0, 0..1);
            }
        }
    }
}

/// The depth pre-pass, shading and background pipelines of `mode` into `color_format`
/// targets with `samples` samples per pixel.
fn build_pipelines(
    ctx: &GpuContext,
    module: &wgpu::ShaderModule,
    layout: &wgpu::PipelineLayout,
    mode: RenderMode,
    color_format: wgpu::TextureFormat,
    samples: u32,
) -> Result<ShadePipelines, RenderError> {
    let device = &ctx.device;
    let buffers = vertex_layouts().map(Some);
    let depth = |compare, write| wgpu::DepthStencilState {
        format: CAMERA_DEPTH_FORMAT,
        depth_write_enabled: Some(write),
        depth_compare: Some(compare),
        stencil: Default::default(),
        bias: Default::default(),
    };
    let primitive = wgpu::PrimitiveState {
        topology: wgpu::PrimitiveTopology::TriangleList,
        // Two-sided surfaces: garments are open shells (docs/design.md "Conventions").
        cull_mode: None,
        ..Default::default()
    };
    let blend = match mode {
        RenderMode::Single => None,
        RenderMode::PaperMultipass => Some(wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent::REPLACE,
        }),
    };
    let targets = [Some(wgpu::ColorTargetState {
        format: color_format,
        blend,
        write_mask: wgpu::ColorWrites::ALL,
    })];
    let pipeline = |label: &str,
                    vs: &str,
                    fs: Option<&str>,
                    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                    depth_state: wgpu::DepthStencilState| {
        ctx.checked(label, 0, || {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive,
                depth_stencil: Some(depth_state),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    mask: !0,
                    alpha_to_coverage_enabled: false,
                },
                fragment: fs.map(|fs| wgpu::FragmentState {
                    module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    // The masked pre-pass writes depth only.
                    targets: if fs == "fs_mask" { &[] } else { &targets },
                }),
                multiview_mask: None,
                cache: None,
            })
        })
    };
    let prepass = pipeline(
        "depth pre-pass pipeline",
        "vs_mesh",
        None,
        &buffers,
        depth(wgpu::CompareFunction::Less, true),
    )?;
    let masked_prepass = pipeline(
        "masked depth pre-pass pipeline",
        "vs_mesh",
        Some("fs_mask"),
        &buffers,
        depth(wgpu::CompareFunction::Less, true),
    )?;
    let shade = pipeline(
        "shading pipeline",
        "vs_mesh",
        Some("fs_shade"),
        &buffers,
        depth(wgpu::CompareFunction::Equal, false),
    )?;
    let background = pipeline(
        "background pipeline",
        "vs_background",
        Some("fs_background"),
        &[],
        depth(wgpu::CompareFunction::LessEqual, false),
    )?;
    Ok(ShadePipelines {
        prepass,
        masked_prepass,
        shade,
        background,
    })
}

/// The pipelines of one sample count.
struct ShadePipelines {
    prepass: wgpu::RenderPipeline,
    /// The pre-pass of meshes whose material masks by alpha (`fs_mask`).
    masked_prepass: wgpu::RenderPipeline,
    background: wgpu::RenderPipeline,
    shade: wgpu::RenderPipeline,
}

fn bind_vertices(pass: &mut wgpu::RenderPass<'_>, mesh: &GpuMesh) {
    pass.set_vertex_buffer(0, mesh.positions.slice(..));
    pass.set_vertex_buffer(1, mesh.normals.slice(..));
    pass.set_vertex_buffer(2, mesh.uvs.slice(..));
    pass.set_vertex_buffer(3, mesh.uvs1.slice(..));
    pass.set_vertex_buffer(4, mesh.tangents.slice(..));
    pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multipass_ranges_cover_every_light_once() {
        let r = pass_ranges(RenderMode::PaperMultipass, 30, 12);
        assert_eq!(r, vec![0..12, 12..24, 24..30]);
        assert_eq!(pass_ranges(RenderMode::Single, 30, 12), vec![0..30]);
        assert_eq!(pass_ranges(RenderMode::PaperMultipass, 12, 12), vec![0..12]);
    }

    #[test]
    fn multipass_blends_in_f32_only_where_the_device_can() {
        let f = wgpu::Features::empty();
        assert_eq!(
            color_format(RenderMode::PaperMultipass, f),
            wgpu::TextureFormat::Rgba16Float
        );
        assert_eq!(
            color_format(
                RenderMode::PaperMultipass,
                wgpu::Features::FLOAT32_BLENDABLE
            ),
            wgpu::TextureFormat::Rgba32Float
        );
        assert_eq!(
            color_format(RenderMode::Single, f),
            wgpu::TextureFormat::Rgba32Float
        );
    }

    /// Features of a device that multisamples only the formats of `ms` (4 samples, with
    /// resolve), blending none of them.
    fn fake(
        ms: &'static [wgpu::TextureFormat],
    ) -> impl Fn(wgpu::TextureFormat) -> wgpu::TextureFormatFeatures {
        use wgpu::TextureFormatFeatureFlags as F;
        move |f| wgpu::TextureFormatFeatures {
            allowed_usages: wgpu::TextureUsages::all(),
            flags: if ms.contains(&f) {
                F::MULTISAMPLE_X4 | F::MULTISAMPLE_RESOLVE
            } else {
                F::empty()
            },
        }
    }

    /// The frame keeps `Rgba32Float` where the device multisamples it, falls back to
    /// `Rgba16Float`, and a count no format allows is refused naming `--msaa`, the flag and
    /// the counts that work.
    #[test]
    fn frame_format_follows_the_device() {
        use wgpu::TextureFormat::{Depth32Float, Rgba16Float, Rgba32Float};
        let single = RenderMode::Single;
        let none = wgpu::Features::empty();
        let all = fake(&[Rgba32Float, Rgba16Float, Depth32Float]);
        assert_eq!(
            pick_frame_format(single, none, 1, &all).unwrap(),
            Rgba32Float
        );
        assert_eq!(
            pick_frame_format(single, none, 4, &all).unwrap(),
            Rgba32Float
        );
        let webgpu = fake(&[Rgba16Float, Depth32Float]);
        assert_eq!(
            pick_frame_format(single, none, 4, &webgpu).unwrap(),
            Rgba16Float
        );
        // One sample needs no multisampling at all.
        assert_eq!(
            pick_frame_format(single, none, 1, fake(&[])).unwrap(),
            Rgba32Float
        );
        let msg = pick_frame_format(single, none, 8, &webgpu)
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("--msaa 8"), "{msg}");
        assert!(
            msg.contains("MULTISAMPLE_X8") && msg.contains("--msaa 1, 4"),
            "{msg}"
        );
        // Without multisampled depth no colour format helps.
        let msg = pick_frame_format(single, none, 4, fake(&[Rgba16Float]))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("--msaa 1") && !msg.contains("1, 4"), "{msg}");
        // The multi-pass mode blends: a format that cannot is passed over.
        let multi = RenderMode::PaperMultipass;
        assert!(pick_frame_format(multi, none, 4, &webgpu).is_err());
    }
}
