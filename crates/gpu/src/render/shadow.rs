//! Visibility: one variance shadow map per light (Knuth et al. 2014, §3.3 and §4; Donnelly &
//! Lauritzen 2006; docs/design.md "Pipeline" step 3).
//!
//! # The light's view
//!
//! Light `i` looks along `−direction_i` (its direction points from the scene towards the
//! region of the environment it stands for). Its orthographic `light_from_world` is fitted
//! every frame by [`pemlight_core::shadow_fit::fit_light`] to the casters that can shadow a
//! receiver the camera sees (a flat ground is no caster for the lights above it), padded by
//! the blur's reach and snapped to its texel grid so that shadows do not shimmer: x, y ∈
//! [−1, 1], depth z ∈ [0, 1] (wgpu's range), depth growing away from the light. Each light is
//! drawn into its own viewport, so geometry outside its window is clipped there; the
//! shading pass treats points outside the window as lit and clamps depths beyond the far
//! plane to it (an empty texel lies there too).
//!
//! # Soft shadows from area lights
//!
//! A region is an area light, not a point: it is treated as a spherical cap of the same solid
//! angle Ω, whose angular radius is `α = acos(1 − Ω/2π)` ([`cap_half_angle`]; a cap of
//! half-angle α subtends `2π(1 − cos α)`). An occluder edge at distance `d` above a receiver
//! facing the light casts a penumbra of half-width `R = d · tan α`: each receiver point sees a
//! disc of radius `R` of the occluder's plane. The visibility across the penumbra is the
//! fraction of that disc on the open side; [`penumbra_sigma`] replaces the disc by the
//! Gaussian whose one-dimensional marginal has the same variance, `σ = R/2` (a uniform disc of
//! radius `R` has variance `R²/4` along any axis), and the moments of the shadow map are
//! blurred by it. The occluder–receiver distance is not known per texel; we take a typical
//! one, `d = OCCLUDER_DISTANCE_FRACTION · |diagonal of the occluders' bounds|` (the casters
//! that are not flat: [`pemlight_core::shadow_fit::occluder_bounds`]; a ground's size says
//! nothing about how far an object's shadows are cast) with
//! [`OCCLUDER_DISTANCE_FRACTION`] = 0.1 (self-shadows of an object are cast over a tenth of its
//! size), so `σ = blur_scale · 0.1 · D · tan α / 2`. α is capped at [`MAX_CAP_ANGLE_DEG`]
//! (a region of a hemisphere or more would otherwise blur without bound). In texels of the
//! map, σ differs along x and y when the fitted window is not square.
//!
//! The blur runs on the moments (z, z²), as variance shadow maps allow, and is separable
//! (rows, then columns). A wide penumbra needs no full-resolution map: each light's moments
//! are kept at the MIP level `k` of its map where its σ is at most [`BLUR_LEVEL_SIGMA`]
//! texels ([`blur_level`]; level sizes no smaller than [`MIN_LEVEL_SIZE`]). A level-k texel
//! is the mean of the moments of the `2^k × 2^k` depth texels under it (a box prefilter of
//! variance `(4^k − 1)/12` fine texels², exact for moments), followed by a Gaussian of
//! `σ_k = √(σ² − (4^k − 1)/12) / 2^k` level texels, so that the total variance is σ² exactly;
//! its radius is `⌈3σ_k⌉` capped at [`MAX_BLUR_RADIUS`]. The cost per light is then about one
//! read of its depth map plus a few taps per level texel, whatever the penumbra's size, where
//! a full-resolution Gaussian would cost `2·(6σ + 1)` taps per texel.
//!
//! # Contact hardening
//!
//! A penumbra is as wide as the blocker is far from the receiver: σ = d · tan α / 2. The
//! single blur above assumes a typical d for the whole map, which fills the shadow where an
//! object touches the ground. With contact hardening (the regions method's default,
//! `--no-contact-shadows` turns it off) each light keeps a second, *fine* copy of its
//! moments, at level 0 blurred by [`FINE_SIGMA_TEXELS`], beside the wide one. The shading
//! pass estimates the mean depth of the blockers from the wide moments (Yang et al. 2010:
//! with Chebyshev's bound p as the unblocked fraction, `μ = p z + (1 − p) z_b`), turns the
//! receiver–blocker distance into the σ it would cast, and blends the fine and the wide test
//! by where that σ lies between their two blurs ([`pemlight_core::vsm::contact_visibility`]).
//! A blocker touching the receiver gets the fine, sharp test; one at the typical distance or
//! beyond, the wide test of before.
//!
//! # The test
//!
//! The shading pass reads the blurred moments `(μ, m₂)` bilinearly at the receiver's texel
//! and applies Chebyshev's one-sided bound: `VIS = 1` where `z ≤ μ`, otherwise
//! `p = σ²/(σ² + (z − μ)²)` with `σ² = max(m₂ − μ², min_variance)`; light bleeding is reduced by
//! `VIS = linstep(bleed, 1, p)` (Lauritzen 2007), `bleed` the `--bleed` setting
//! ([`pemlight_core::vsm::chebyshev`] is the CPU twin of the test in `shade/visibility.wgsl`).
//!
//! # Storage: maps sized by their region, in one atlas
//!
//! A light's moments are read at one level only (its blur level, or two with contact
//! hardening), so only those are kept: each is a square tile of `map_size >> level` texels in
//! the pages of ONE texture array (`Rg32Float`, or `Rg16Float` as in the paper's Fig. 8),
//! packed by [`pemlight_core::vsm::atlas`]. A large region's wide penumbra takes a small
//! tile, a small bright region (a sun) a sharp one. All maps together stay within
//! `--shadow-budget` (moments and depth): the pages are as many as every light at full size
//! needs, but no more than the budget pays for, and when this frame's tiles do not fit, the
//! largest are halved first ([`pemlight_core::vsm::atlas::plan_frame`]); the depth is then
//! rendered at a coarser level too (each moments texel stays a box mean of whole depth
//! texels, [`pemlight_core::vsm::blur_at_level`]). Under the budget every light keeps the
//! level its penumbra asks for and its depth is rendered at the full map size, so the budget
//! changes nothing. The number of lights is bounded by memory, not by the device's array
//! layers: the tiles of thousands of lights share a few pages.
//!
//! The shading pass finds a light's tile in its [`super::shade::GpuLight`] and reads it
//! bilinearly, clamped to the tile ([`pemlight_core::vsm::moments_at`] is its CPU twin).
//!
//! # Strategies
//!
//! Depth is rendered first, by one of two strategies ([`ShadowStrategy`]):
//! * **atlas** (the default): the depth maps are tiles of the depth pages (packed like the
//!   moments); one render pass per page draws every mesh into each of the page's tiles, each
//!   light in its own viewport;
//! * **per-layer**: N render passes, one per layer of an N-layer depth array of full-size
//!   maps, each drawing every mesh once (`first_instance` = the light). Its depth is outside
//!   the budget, and its N layers must fit the device's `max_texture_array_layers`.
//!
//! The atlas is the default because it drew the depth faster on an idle machine
//! (docs/decisions.md, "Depth strategy"); measure on the target device with
//! `--shadow-strategy`.
//!
//! Then one compute pass per batch of lights of one tile size and depth level (`blur.wgsl`)
//! forms the moments, blurs rows, blurs columns, and one copy per tile writes it into its
//! place in the moments atlas. A batch is as many tiles as fit [`SCRATCH_BUDGET_BYTES`] and
//! the storage-binding limit.

use super::error::RenderError;
use super::geometry::GpuMesh;
use super::timing::{compute_writes, render_writes, Timestamps};
use crate::context::GpuContext;
use crate::plumbing::{
    compute_pipeline, pipeline_layout, read_texture, shader_module, storage_buffer, texture,
    LayoutBuilder, TextureRegion, TextureSpec, UniformArray,
};
use glam::Vec3;
use pemlight_core::scene::settings::{ShadowFormat, ShadowSettings};
use pemlight_core::shadow_fit::{FitMesh, Hexahedron, ShadowFit};
pub use pemlight_core::vsm::atlas::{Planned, Pool, Tile};
pub use pemlight_core::vsm::plan::{
    level_row_bytes, plan_bytes, texel_bytes, EntryBlur, LightShadow, ShadowPlan,
    SCRATCH_BUDGET_BYTES,
};
use pemlight_core::vsm::plan::{
    plan_frame_shadows, weight_offsets, Batch, DepthLayout, PlanError, ShadowLimits,
};
use serde::Serialize;

pub use pemlight_core::vsm::{
    blur_at_level, blur_level, cap_half_angle, fit_on_level, fit_snapped, gaussian_half_kernel,
    min_variance, moment_levels, penumbra_sigma, penumbra_slope, BlurLevel, BLUR_LEVEL_SIGMA,
    BLUR_REACH_SIGMAS, DEPTH_BIAS, FINE_SIGMA_TEXELS, MAX_BLUR_RADIUS, MAX_CAP_ANGLE_DEG,
    MIN_LEVEL_SIZE, OCCLUDER_DISTANCE_FRACTION,
};

/// WGSL of the depth pass.
pub const SHADOW_WGSL: &str = include_str!("shadow.wgsl");

/// WGSL of the masked depth pass: [`SHADOW_WGSL`], the mesh uniforms' struct and
/// `shadow_mask.wgsl` (the alpha test of a material that masks by alpha).
pub fn shadow_mask_source() -> String {
    [
        SHADOW_WGSL,
        super::shade::manifest::MESH_UNIFORMS.source,
        include_str!("shadow_mask.wgsl"),
    ]
    .join("\n")
}
/// WGSL of the moment blur.
pub const BLUR_WGSL: &str = include_str!("blur.wgsl");

/// Texels per blur workgroup along the blurred axis (`WG` in `blur.wgsl`).
pub const BLUR_WG: u32 = 64;
/// The depth pass's bind-group layout (group 0 of `shadow.wgsl`: the light views).
pub fn depth_layout() -> LayoutBuilder {
    LayoutBuilder::new("shadow depth", wgpu::ShaderStages::VERTEX).storage()
}

/// The moment blur's bind-group layout (group 0 of `blur.wgsl`, both entry points).
pub fn blur_layout() -> LayoutBuilder {
    LayoutBuilder::new("shadow blur", wgpu::ShaderStages::COMPUTE)
        .dynamic_uniform::<BlurBatch>()
        .storage()
        .storage()
        .depth_texture(wgpu::TextureViewDimension::D2Array)
        .storage_mut()
        .storage_mut()
        .storage()
}

/// Depth format of the shadow depth pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The texture format of `format`.
pub fn texture_format(format: ShadowFormat) -> wgpu::TextureFormat {
    match format {
        ShadowFormat::Rg32f => wgpu::TextureFormat::Rg32Float,
        ShadowFormat::Rg16f => wgpu::TextureFormat::Rg16Float,
    }
}

/// How the depth of the N light views is rendered (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShadowStrategy {
    /// Tiles of a few depth pages, one instanced draw per mesh and page (the default: the
    /// faster in the benchmark, module docs).
    #[default]
    Atlas,
    /// One render pass per layer.
    PerLayer,
}

impl ShadowStrategy {
    /// Both strategies, the default first.
    pub const ALL: [ShadowStrategy; 2] = [ShadowStrategy::Atlas, ShadowStrategy::PerLayer];

    /// Where it renders the depth maps, as the plan sees it.
    pub fn depth_layout(self) -> DepthLayout {
        match self {
            ShadowStrategy::Atlas => DepthLayout::Atlas,
            ShadowStrategy::PerLayer => DepthLayout::PerLayer,
        }
    }

    /// The flag spelling: `atlas` or `per-layer`.
    pub fn name(self) -> &'static str {
        match self {
            ShadowStrategy::Atlas => "atlas",
            ShadowStrategy::PerLayer => "per-layer",
        }
    }
}

impl std::str::FromStr for ShadowStrategy {
    type Err = RenderError;

    /// Parses `atlas` or `per-layer` (`--shadow-strategy`).
    fn from_str(s: &str) -> Result<Self, RenderError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "atlas" => Ok(ShadowStrategy::Atlas),
            "per-layer" | "layers" => Ok(ShadowStrategy::PerLayer),
            _ => Err(RenderError::Setting {
                flag: "--shadow-strategy",
                value: s.to_string(),
                reason: "expected atlas or per-layer".into(),
            }),
        }
    }
}

/// One light's entry of the depth pass (`ShadowView` in `shadow.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ShadowView {
    /// The light's clip coordinates from world coordinates (column-major): its
    /// `light_from_world`; the draw's viewport places it in its tile.
    pub clip_from_world: [[f32; 4]; 4],
}

/// Per-batch parameters of the blur (`BlurBatch` in `blur.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BlurBatch {
    /// Index in the light order of the batch's first light.
    pub first: u32,
    /// Tiles (lights) in the batch.
    pub layers: u32,
    /// Edge in texels of the batch's tiles.
    pub size: u32,
    /// 1 when the output takes `rg16float` texels, 0 for `rg32float`.
    pub packed_f16: u32,
    /// 32-bit words per output row (the level's texture row padded to the copy alignment).
    pub out_row_words: u32,
    /// Levels between the batch's depth and its moments: a moments texel is the mean of
    /// `2^level × 2^level` depth texels.
    pub level: u32,
    /// Padding to 32 bytes.
    pub _pad0: u32,
    /// Padding to 32 bytes.
    pub _pad1: u32,
}

/// Per-light parameters of the blur (`BlurLight` in `blur.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BlurLight {
    /// Texel origin of the light's depth tile in its depth page.
    pub origin: [u32; 2],
    /// Layer (page) of the depth texture holding the light's depth tile.
    pub source_layer: u32,
    /// Kernel radius along rows, texels of the light's level.
    pub radius_x: u32,
    /// Kernel radius along columns, texels of the light's level.
    pub radius_y: u32,
    /// Index in the weight buffer of w₀ of the row kernel.
    pub weights_x: u32,
    /// Index in the weight buffer of w₀ of the column kernel.
    pub weights_y: u32,
    /// Padding to 32 bytes.
    pub _pad: u32,
}

/// The limits of `limits` the shadow maps depend on.
pub fn shadow_limits(limits: &wgpu::Limits) -> ShadowLimits {
    ShadowLimits {
        max_texture_dimension_2d: limits.max_texture_dimension_2d,
        max_texture_array_layers: limits.max_texture_array_layers,
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
    }
}

/// Checks `n` shadow maps of `settings` against `limits` and sizes their pools within
/// `settings.budget_mib` ([`pemlight_core::vsm::plan::plan_shadows`], tested there without a
/// device).
///
/// Errors: [`RenderError::ShadowMapSize`] for a size of 0, beyond `max_texture_dimension_2d`,
/// or whose scratch row does not fit `max_storage_buffer_binding_size` (naming the largest
/// size that fits); [`RenderError::Setting`] naming `--shadow-budget` when the budget cannot
/// hold every light at its coarsest level; [`RenderError::LightsExceedLimit`] when the
/// per-layer strategy's `n` depth layers exceed `max_texture_array_layers`.
pub fn plan_shadows(
    limits: &wgpu::Limits,
    n: usize,
    settings: &ShadowSettings,
    strategy: ShadowStrategy,
) -> Result<ShadowPlan, RenderError> {
    let limits = shadow_limits(limits);
    pemlight_core::vsm::plan::plan_shadows(&limits, n, settings, strategy.depth_layout()).map_err(
        |e| match e {
            PlanError::MapSize { size, reason } => RenderError::ShadowMapSize { size, reason },
            PlanError::DepthLayers { lights, max_layers } => RenderError::LightsExceedLimit {
                lights,
                what: "depth layers with --shadow-strategy per-layer",
                needed: lights as u64,
                limit: "max_texture_array_layers",
                value: max_layers as u64,
                max_lights: max_layers,
            },
            PlanError::Budget { budget_mib, reason } => RenderError::Setting {
                flag: "--shadow-budget",
                value: format!("{budget_mib} MiB"),
                reason,
            },
        },
    )
}

/// A tile as the shading pass reads it ([`super::shade::GpuLight::wide_tile`]): origin x,
/// y, edge, page.
pub fn tile_words(tile: Tile) -> [u32; 4] {
    [tile.origin[0], tile.origin[1], tile.size, tile.page]
}

/// The error of a read-back of `what` number `i` that the last frame did not make.
fn not_in_last_frame(what: &'static str, i: usize) -> RenderError {
    RenderError::Setting {
        flag: what,
        value: i.to_string(),
        reason: "not made by the last frame".into(),
    }
}

/// The N shadow maps of a frame, their passes and buffers.
pub struct ShadowMaps {
    /// Lights the maps were made for.
    n: usize,
    /// The settings the maps were made with.
    settings: ShadowSettings,
    /// How the depth is rendered.
    strategy: ShadowStrategy,
    /// The pools and batch size of the maps.
    plan: ShadowPlan,
    /// Depth attachment views, one per page.
    depth_targets: Vec<wgpu::TextureView>,
    /// The moments atlas: `plan.moments.pages` layers.
    moments: wgpu::Texture,
    /// Its `D2Array` view, read by the shading pass.
    moments_view: wgpu::TextureView,
    /// Per light its [`ShadowView`], read by the depth pass.
    views_buffer: wgpu::Buffer,
    /// Per blur entry its [`BlurLight`].
    blur_lights_buffer: wgpu::Buffer,
    /// The blur kernels of every entry.
    weights_buffer: wgpu::Buffer,
    /// Per blur batch its parameters, bound at a dynamic offset per batch.
    batch_uniforms: UniformArray<BlurBatch>,
    /// The entries in the order the batches run them.
    order_buffer: wgpu::Buffer,
    /// The blurred moments of one batch, rows padded for the copies into the atlas.
    out_buffer: wgpu::Buffer,
    /// This frame's batches, set by [`ShadowMaps::update`].
    batches: Vec<Batch>,
    /// This frame's blur of every entry (wide ones, then fine ones; `None` for a light
    /// without fine moments), set by [`ShadowMaps::update`].
    blurs: Vec<Option<EntryBlur>>,
    /// This frame's levels and tiles per light, set by [`ShadowMaps::update`].
    planned: Vec<Planned>,
    /// Per depth page, the lights whose depth tiles it holds.
    page_lights: Vec<Vec<u32>>,
    /// Per light, per mesh: whether this frame draws the mesh into the light's map.
    draw: Vec<Vec<bool>>,
    /// The depth pages (or one layer per light).
    depth_texture: wgpu::Texture,
    /// The depth pass.
    depth_pipeline: wgpu::RenderPipeline,
    /// The depth pipeline of meshes whose material masks by alpha (`shadow_mask.wgsl`).
    masked_depth_pipeline: wgpu::RenderPipeline,
    /// The mesh bind-group layout of that pipeline, kept alive so that wgpu keeps it
    /// deduplicated with the shading pass's.
    _mask_mesh_layout: crate::plumbing::BindLayout<{ super::shade::MESH_ENTRIES }>,
    /// Its bind group: the views.
    depth_bind_group: wgpu::BindGroup,
    /// The row blur (it also forms the moments from the depth).
    blur_h: wgpu::ComputePipeline,
    /// The column blur.
    blur_v: wgpu::ComputePipeline,
    /// The bind group of both blurs.
    blur_bind_group: wgpu::BindGroup,
    /// Bytes of the depth pages, the moments atlas and the blur scratch ([`plan_bytes`]).
    bytes: (u64, u64, u64),
}

impl ShadowMaps {
    /// Allocates the maps of `n` lights with `settings`, laid out by `strategy`, checked by
    /// [`plan_shadows`]; the blur output format must be copyable into the texture format
    /// (always true for `Rg32Float` and `Rg16Float`).
    pub fn new(
        ctx: &GpuContext,
        n: usize,
        settings: &ShadowSettings,
        strategy: ShadowStrategy,
    ) -> Result<ShadowMaps, RenderError> {
        let device = &ctx.device;
        let limits = device.limits();
        let plan = plan_shadows(&limits, n, settings, strategy)?;
        let bytes = plan_bytes(&plan, settings);
        let m = settings.map_size;

        let depth_texture = texture(
            ctx,
            "shadow depth pages",
            &TextureSpec::new(
                DEPTH_FORMAT,
                [plan.depth_side, plan.depth_side, plan.depth_pages],
                wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_SRC,
            ),
        )?;
        let depth_targets = (0..plan.depth_pages)
            .map(|p| {
                depth_texture.create_view(&wgpu::TextureViewDescriptor {
                    label: Some(&format!("shadow depth page {p} target")),
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: p,
                    array_layer_count: Some(1),
                    ..Default::default()
                })
            })
            .collect();
        let depth_sampled = depth_texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("shadow depth pages sampled view"),
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            aspect: wgpu::TextureAspect::DepthOnly,
            ..Default::default()
        });

        let moments = texture(
            ctx,
            "shadow moments atlas",
            &TextureSpec::new(
                texture_format(settings.format),
                [plan.moments.side, plan.moments.side, plan.moments.pages],
                wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_DST
                    | wgpu::TextureUsages::COPY_SRC,
            ),
        )?;
        let moments_view = moments.create_view(&wgpu::TextureViewDescriptor {
            label: Some("shadow moments atlas view"),
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });

        let storage =
            |label: &str, size: u64| storage_buffer(ctx, label, size, wgpu::BufferUsages::empty());
        let views_buffer = storage(
            "shadow views",
            (n * std::mem::size_of::<ShadowView>()) as u64,
        )?;
        let entries = if settings.contact && settings.blur {
            2 * n
        } else {
            n
        };
        let blur_lights_buffer = storage(
            "shadow blur lights",
            (entries * std::mem::size_of::<BlurLight>()) as u64,
        )?;
        let weights_buffer = storage(
            "shadow blur weights",
            (entries * 2 * (MAX_BLUR_RADIUS as usize + 1) * 4) as u64,
        )?;
        // At most one batch per entry (each level's entries are cut into batches).
        let batch_uniforms = UniformArray::new(ctx, "shadow blur batches", entries)?;
        let order_buffer = storage("shadow blur light order", entries as u64 * 4)?;
        let temp_bytes = plan.batch as u64 * m as u64 * m as u64 * 8;
        let out_bytes = plan.batch as u64 * m as u64 * plan.out_row_bytes as u64;
        let temp_buffer = storage("shadow blur rows", temp_bytes)?;
        let out_buffer = storage_buffer(
            ctx,
            "shadow blur columns",
            out_bytes,
            wgpu::BufferUsages::COPY_SRC,
        )?;

        // Depth pipeline.
        let shadow_module = shader_module(ctx, "shadow depth shader", SHADOW_WGSL)?;
        let depth_layout = depth_layout().build::<1>(ctx)?;
        let depth_pipeline_layout = pipeline_layout(ctx, "shadow depth", &[depth_layout.layout()])?;
        let vertex_layouts = super::geometry::vertex_layouts();
        let depth_pipeline = ctx.checked("shadow depth pipeline", 0, || {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("shadow depth pipeline"),
                layout: Some(&depth_pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &shadow_module,
                    entry_point: Some("vs_shadow"),
                    compilation_options: Default::default(),
                    buffers: &[Some(vertex_layouts[0].clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    // Two-sided surfaces (open shells) cast shadows from both sides.
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: None,
                multiview_mask: None,
                cache: None,
            })
        })?;
        // The masked depth pipeline: the mesh's shading bind group (group 1) gives the alpha
        // test its uniforms and base-colour texture; its layout is built from the shading
        // pass's builder, so the two are group-equivalent and share the mesh bind groups.
        let mask_module = shader_module(ctx, "masked shadow depth shader", &shadow_mask_source())?;
        let mask_mesh_layout = super::shade::shading_layouts()[1]
            .clone()
            .build::<{ super::shade::MESH_ENTRIES }>(ctx)?;
        let mask_pipeline_layout = pipeline_layout(
            ctx,
            "masked shadow depth",
            &[depth_layout.layout(), mask_mesh_layout.layout()],
        )?;
        let masked_depth_pipeline = ctx.checked("masked shadow depth pipeline", 0, || {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("masked shadow depth pipeline"),
                layout: Some(&mask_pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &mask_module,
                    entry_point: Some("vs_shadow_masked"),
                    compilation_options: Default::default(),
                    buffers: &[
                        Some(vertex_layouts[0].clone()),
                        None,
                        Some(vertex_layouts[2].clone()),
                        Some(vertex_layouts[3].clone()),
                    ],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &mask_module,
                    entry_point: Some("fs_shadow_mask"),
                    compilation_options: Default::default(),
                    targets: &[],
                }),
                multiview_mask: None,
                cache: None,
            })
        })?;
        let depth_bind_group = depth_layout.bind(
            ctx,
            "shadow depth bind group",
            [views_buffer.as_entire_binding()],
        )?;

        // Blur pipelines (one layout for both entry points).
        let blur_module = shader_module(ctx, "shadow blur shader", BLUR_WGSL)?;
        let blur_layout = blur_layout().build::<7>(ctx)?;
        let blur_pipeline_layout = pipeline_layout(ctx, "shadow blur", &[blur_layout.layout()])?;
        let blur_pipeline = |entry: &str| {
            let label = format!("shadow {entry} pipeline");
            compute_pipeline(ctx, &label, &blur_pipeline_layout, &blur_module, entry, &[])
        };
        let blur_h = blur_pipeline("blur_h")?;
        let blur_v = blur_pipeline("blur_v")?;
        let blur_bind_group = blur_layout.bind(
            ctx,
            "shadow blur bind group",
            [
                batch_uniforms.binding(),
                blur_lights_buffer.as_entire_binding(),
                weights_buffer.as_entire_binding(),
                wgpu::BindingResource::TextureView(&depth_sampled),
                temp_buffer.as_entire_binding(),
                out_buffer.as_entire_binding(),
                order_buffer.as_entire_binding(),
            ],
        )?;

        Ok(ShadowMaps {
            n,
            settings: *settings,
            strategy,
            plan,
            depth_targets,
            moments,
            moments_view,
            views_buffer,
            blur_lights_buffer,
            weights_buffer,
            batch_uniforms,
            order_buffer,
            out_buffer,
            batches: Vec::new(),
            blurs: Vec::new(),
            planned: Vec::new(),
            page_lights: Vec::new(),
            draw: Vec::new(),
            depth_texture,
            depth_pipeline,
            masked_depth_pipeline,
            _mask_mesh_layout: mask_mesh_layout,
            depth_bind_group,
            blur_h,
            blur_v,
            blur_bind_group,
            bytes,
        })
    }

    /// The moments atlas (`D2Array` of its pages) for the shading pass.
    pub fn moments_view(&self) -> &wgpu::TextureView {
        &self.moments_view
    }

    /// The moments texture (for read-back in tests).
    pub fn moments_texture(&self) -> &wgpu::Texture {
        &self.moments
    }

    /// The layout plan.
    pub fn plan(&self) -> &ShadowPlan {
        &self.plan
    }

    /// The strategy in use.
    pub fn strategy(&self) -> ShadowStrategy {
        self.strategy
    }

    /// Bytes on the device: depth pages, moments atlas, blur scratch, and the small
    /// per-light buffers.
    pub fn bytes(&self) -> u64 {
        self.bytes.0
            + self.bytes.1
            + self.bytes.2
            + self.views_buffer.size()
            + self.blur_lights_buffer.size()
            + self.weights_buffer.size()
            + self.batch_uniforms.buffer().size()
    }

    /// Fits every light to the `meshes` as the camera's `frustum` sees them (module docs),
    /// chooses its blur level and kernel, forms this frame's batches and uploads it all.
    /// `lights` gives (direction towards the light, solid angle in sr) per light; `meshes`
    /// are in the order `ShadowMaps::encode_depth` gets them. Returns each light's fit
    /// (its `light_from_world` is what the shading pass tests against) and its
    /// [`LightShadow`].
    pub fn update(
        &mut self,
        ctx: &GpuContext,
        lights: &[(Vec3, f64)],
        meshes: &[FitMesh],
        frustum: Option<&Hexahedron>,
    ) -> Vec<(ShadowFit, LightShadow)> {
        let frame = plan_frame_shadows(&self.plan, &self.settings, self.n, lights, meshes, frustum);
        let views: Vec<ShadowView> = frame
            .lights
            .iter()
            .map(|(fit, _)| ShadowView {
                clip_from_world: fit.light_from_world.to_cols_array_2d(),
            })
            .collect();
        // Entry e is light e's wide moments, or for e = n + i light i's fine ones.
        let light_of = |e: usize| if e < self.n { e } else { e - self.n };
        let blur: Vec<BlurLight> = frame
            .blurs
            .iter()
            .enumerate()
            .map(|(e, b)| match b {
                Some(b) => {
                    let depth_tile = frame.planned[light_of(e)].depth_tile;
                    let (wx, wy) = weight_offsets(e);
                    BlurLight {
                        origin: depth_tile.origin,
                        source_layer: depth_tile.page,
                        radius_x: b.kx.len() as u32 - 1,
                        radius_y: b.ky.len() as u32 - 1,
                        weights_x: wx as u32,
                        weights_y: wy as u32,
                        _pad: 0,
                    }
                }
                None => <BlurLight as bytemuck::Zeroable>::zeroed(),
            })
            .collect();
        let batch_entries: Vec<BlurBatch> = frame
            .batches
            .iter()
            .map(|batch| BlurBatch {
                first: batch.first,
                layers: batch.lights.len() as u32,
                size: batch.size,
                packed_f16: (self.settings.format == ShadowFormat::Rg16f) as u32,
                out_row_words: level_row_bytes(batch.size, self.settings.format) / 4,
                level: batch.level,
                _pad0: 0,
                _pad1: 0,
            })
            .collect();
        let q = &ctx.queue;
        self.batch_uniforms.write(q, &batch_entries);
        q.write_buffer(&self.order_buffer, 0, bytemuck::cast_slice(&frame.order));
        q.write_buffer(&self.views_buffer, 0, bytemuck::cast_slice(&views));
        q.write_buffer(&self.blur_lights_buffer, 0, bytemuck::cast_slice(&blur));
        q.write_buffer(
            &self.weights_buffer,
            0,
            bytemuck::cast_slice(&frame.weights),
        );
        self.draw = frame
            .lights
            .iter()
            .map(|(fit, _)| fit.draw.clone())
            .collect();
        self.blurs = frame.blurs;
        self.batches = frame.batches;
        self.planned = frame.planned;
        self.page_lights = frame.page_lights;
        frame.lights
    }

    /// How entry `e` (light `e`'s wide moments, or for `e = n + i` light i's fine ones) was
    /// blurred in the last frame, for tests ([`pemlight_core::vsm::blur_moments`]).
    pub fn entry_blur(&self, e: usize) -> Option<&EntryBlur> {
        self.blurs.get(e).and_then(Option::as_ref)
    }

    /// Light `i`'s levels and tiles in the last frame.
    pub fn planned(&self, i: usize) -> Option<&Planned> {
        self.planned.get(i)
    }

    /// Reads light `i`'s depth tile of the last frame back (`size²` depths, rows from the
    /// top, `size` its [`EntryBlur::depth_size`]), for tests. Depth formats copy only whole:
    /// the tile's page is read and the tile cut out.
    pub fn read_depth(&self, ctx: &GpuContext, i: usize) -> Result<Vec<f32>, RenderError> {
        let tile = self
            .planned
            .get(i)
            .map(|p| p.depth_tile)
            .ok_or_else(|| not_in_last_frame("light", i))?;
        let side = self.plan.depth_side;
        let page = TextureRegion::rect([0, 0], tile.page, side, side)
            .with_aspect(wgpu::TextureAspect::DepthOnly);
        let bytes = read_texture(ctx, &self.depth_texture, &page, "shadow depth read-back")?;
        let whole: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
        let (side, size) = (side as usize, tile.size as usize);
        let [ox, oy] = tile.origin.map(|o| o as usize);
        Ok((0..size)
            .flat_map(|y| whole[(oy + y) * side + ox..(oy + y) * side + ox + size].to_vec())
            .collect())
    }

    /// Reads the moments of entry `e` ([`ShadowMaps::entry_blur`]) back as `(μ, m₂)` pairs
    /// (its tile, rows from the top), for tests.
    pub fn read_moments(&self, ctx: &GpuContext, e: usize) -> Result<Vec<[f32; 2]>, RenderError> {
        let tile = self
            .entry_blur(e)
            .map(|b| b.tile)
            .ok_or_else(|| not_in_last_frame("shadow entry", e))?;
        let region = TextureRegion::rect(tile.origin, tile.page, tile.size, tile.size);
        let bytes = read_texture(ctx, &self.moments, &region, "shadow moments read-back")?;
        Ok(match self.settings.format {
            ShadowFormat::Rg32f => bytemuck::pod_collect_to_vec(&bytes),
            ShadowFormat::Rg16f => bytemuck::pod_collect_to_vec::<u8, [half::f16; 2]>(&bytes)
                .into_iter()
                .map(|[a, b]| [a.to_f32(), b.to_f32()])
                .collect(),
        })
    }

    /// Records the depth passes (timestamp category `k`): one per page; a mesh whose
    /// material masks by alpha is drawn with its shading bind group `groups[k]`. Returns the
    /// number of passes.
    pub(crate) fn encode_depth(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        meshes: &[GpuMesh],
        groups: &[wgpu::BindGroup],
        ts: Option<&Timestamps>,
        k: u32,
    ) -> usize {
        let pages = self.plan.depth_pages;
        for (p, target) in self.depth_targets.iter().enumerate() {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some(&format!("shadow depth page {p} pass")),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: target,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: render_writes(ts, k, p == 0, p as u32 + 1 == pages),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.depth_bind_group, &[]);
            // Each light draws into its own tile's viewport, which clips what lies outside
            // its window (the fit need not hold every caster).
            for &light in self.page_lights.get(p).map_or(&[][..], Vec::as_slice) {
                let tile = self.planned[light as usize].depth_tile;
                let ([x, y], size) = (tile.origin, tile.size);
                pass.set_viewport(x as f32, y as f32, size as f32, size as f32, 0.0, 1.0);
                pass.set_scissor_rect(x, y, size, size);
                let draw = self.draw.get(light as usize);
                for (k, mesh) in meshes.iter().enumerate() {
                    let wanted = draw.and_then(|d| d.get(k)).copied().unwrap_or(false);
                    if mesh.index_count == 0 || !wanted {
                        continue;
                    }
                    match groups.get(k).filter(|_| mesh.masked) {
                        Some(group) => {
                            pass.set_pipeline(&self.masked_depth_pipeline);
                            pass.set_bind_group(1, group, &[]);
                            pass.set_vertex_buffer(2, mesh.uvs.slice(..));
                            pass.set_vertex_buffer(3, mesh.uvs1.slice(..));
                        }
                        None => pass.set_pipeline(&self.depth_pipeline),
                    }
                    pass.set_vertex_buffer(0, mesh.positions.slice(..));
                    pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(0..mesh.index_count, 0, light..light + 1);
                }
            }
        }
        pages as usize
    }

    /// Records the blur passes and the copies into the moments array (timestamp category
    /// `k`): one compute pass per batch. Returns the number of passes.
    pub(crate) fn encode_blur(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        ts: Option<&Timestamps>,
        k: u32,
    ) -> usize {
        let batches = self.batches.len();
        for (b, batch) in self.batches.iter().enumerate() {
            let size = batch.size;
            let groups = size.div_ceil(BLUR_WG);
            let layers = batch.lights.len() as u32;
            let offset = self.batch_uniforms.offset(b);
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(&format!(
                        "shadow blur batch {b} ({size}² from {}× depth) pass",
                        1u32 << batch.level
                    )),
                    timestamp_writes: compute_writes(ts, k, b == 0, b + 1 == batches),
                });
                pass.set_bind_group(0, &self.blur_bind_group, &[offset]);
                pass.set_pipeline(&self.blur_h);
                pass.dispatch_workgroups(groups, size, layers);
                pass.set_pipeline(&self.blur_v);
                pass.dispatch_workgroups(size, groups, layers);
            }
            let row = level_row_bytes(size, self.settings.format);
            for (j, &entry) in batch.lights.iter().enumerate() {
                let Some(tile) = self.entry_blur(entry as usize).map(|b| b.tile) else {
                    continue;
                };
                encoder.copy_buffer_to_texture(
                    wgpu::TexelCopyBufferInfo {
                        buffer: &self.out_buffer,
                        layout: wgpu::TexelCopyBufferLayout {
                            offset: j as u64 * size as u64 * row as u64,
                            bytes_per_row: Some(row),
                            rows_per_image: Some(size),
                        },
                    },
                    wgpu::TexelCopyTextureInfo {
                        texture: &self.moments,
                        mip_level: 0,
                        origin: wgpu::Origin3d {
                            x: tile.origin[0],
                            y: tile.origin[1],
                            z: tile.page,
                        },
                        aspect: wgpu::TextureAspect::All,
                    },
                    wgpu::Extent3d {
                        width: size,
                        height: size,
                        depth_or_array_layers: 1,
                    },
                );
            }
        }
        batches
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan pads rows as wgpu's copies need.
    #[test]
    fn plan_rows_use_the_copy_alignment() {
        assert_eq!(
            pemlight_core::vsm::plan::COPY_ROW_ALIGNMENT,
            wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
        );
    }

    /// The plan's refusals come back as the renderer's errors, naming the flag and the limit.
    #[test]
    fn plan_refusals_are_render_errors() {
        let limits = wgpu::Limits {
            max_texture_array_layers: 256,
            max_texture_dimension_2d: 8192,
            max_storage_buffer_binding_size: 128 << 20,
            max_buffer_size: 256 << 20,
            ..wgpu::Limits::default()
        };
        let s = ShadowSettings::default();
        let e = plan_shadows(&limits, 257, &s, ShadowStrategy::PerLayer).unwrap_err();
        assert!(
            matches!(
                e,
                RenderError::LightsExceedLimit {
                    lights: 257,
                    max_lights: 256,
                    ..
                }
            ),
            "{e}"
        );
        let msg = e.to_string();
        assert!(msg.contains("--lights 257 needs 257 depth layers"), "{msg}");
        assert!(msg.contains("max_texture_array_layers is 256"), "{msg}");
        let tight = ShadowSettings { budget_mib: 2, ..s };
        let e = plan_shadows(&limits, 4096, &tight, ShadowStrategy::Atlas).unwrap_err();
        assert!(
            matches!(
                e,
                RenderError::Setting {
                    flag: "--shadow-budget",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().starts_with("--shadow-budget 2 MiB: "), "{e}");
        let zero = ShadowSettings { map_size: 0, ..s };
        let e = plan_shadows(&limits, 4, &zero, ShadowStrategy::Atlas).unwrap_err();
        assert!(
            matches!(e, RenderError::ShadowMapSize { size: 0, .. }),
            "{e}"
        );
        assert!(plan_shadows(&limits, 4096, &s, ShadowStrategy::Atlas).is_ok());
    }
}
