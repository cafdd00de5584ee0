//! PEMs on the GPU (Knuth et al. 2014, §3.2, Fig. 2; docs/design.md "Pipeline" step 2).
//!
//! The renderer reads the **sparse** sets of [`sparse`] ([`GpuSparsePems`]): every PEM stored
//! only where it can be non-zero, so that memory and rebuild follow the environment, not N.
//! This module's dense builder, [`GpuPemSet`], is kept as the twin of
//! [`pemlight_core::pem::build_pems`] with the same arithmetic (see `pem.wgsl` and the module
//! docs of `pemlight_core::pem`) and as the baseline of `pemlight bench`'s rebuild section.
//!
//! # Storage
//!
//! All N PEMs of a set are **one** 2-D array texture of 6·N layers — layer `6·i + face`
//! holds face `face` (Vulkan order +X, −X, +Y, −Y, +Z, −Z) of PEM `i` — with the full MIP
//! chain down to one texel a face. [`GpuPemSet::cube_array_view`] is its
//! `TextureViewDimension::CubeArray` view for sampling (cube index `i`, any fractional level).
//! The format is [`PemFormat::Rgba16Float`] by default or [`PemFormat::Rgba32Float`]; the
//! alpha channel is 1.
//!
//! # Per-PEM scale factors
//!
//! Environment texels exceed half-float's 65504 (suns reach 1.4·10⁵, docs/design.md), and a
//! half-float store would clip them to infinity. So PEM `i` is stored **multiplied by its own
//! factor** `scales()[i]`: the power of two that brings its level-0 maximum (the largest
//! channel of any of its texels) into `(SCALE_TARGET/2, SCALE_TARGET]`, `SCALE_TARGET = 4096`
//! (1 for an all-black PEM). Every level of a pyramid is a convex combination of level 0, so
//! no level exceeds it either. A power of two is exact in binary floating point: scaling
//! commutes with every shrink, filter and half rounding (as long as values stay in the normal
//! range, which 4096 leaves 26 binades of room below), so the stored pyramid is exactly the
//! scaled pyramid of the unscaled one. The shading pass **divides** what it samples from PEM
//! `i` by `scales()[i]`, available on the GPU as [`GpuPemSet::scales_buffer`]
//! (`array<f32>`, one factor per PEM). Both formats are scaled the same way, so the shading
//! code does not depend on the format.
//!
//! # Half-precision rounding
//!
//! With [`PemFormat::Rgba16Float`] the kernels round every texel to the nearest half, ties to
//! even, before storing it (`round_to_half` in `pem.wgsl`), exactly as the CPU twin's
//! `Storage::F16`; the next level is built from the stored, rounded level. The store itself is
//! then exact: Vulkan lets drivers convert f32 → f16 by rounding to nearest *or towards zero*
//! (lavapipe does the latter), which would otherwise bias every level down by up to one half
//! ulp and break parity with the CPU.
//!
//! # Passes
//!
//! [`GpuPemSet::build`] uploads the cube, the region map and the factors once for all PEMs,
//! then runs one compute pass per level: `write_level0` writes mip 0 of all 6·N layers from
//! the masked, scaled cube; `build_level` writes mip `l` of all layers from mip `l − 1` in one
//! fused dispatch (gather through the pad table into workgroup memory, shrink, row pass,
//! column pass, store). That is `log2(S) + 1` dispatches per build, whatever N. Every
//! allocation is made by [`GpuPemSet::new`] and reused by each build.

mod layout;
pub mod sparse;

pub use layout::{
    bytes_per_pem, check_kernel_limits, max_lights, pem_layout, PemFormat, PemLayout,
    CUBE_TEXEL_BYTES, TILE, WORKGROUP_EDGE, WORKGROUP_STORAGE_BYTES,
};

pub use sparse::{GpuSparsePems, SPARSE_LOOKUP_WGSL};

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::plumbing::{
    buffer, compute_pipeline, pipeline_layout, shader_module, storage_buffer, texture,
    uniform_buffer, BindLayout, LayoutBuilder, TextureSpec, UniformArray,
};
use crate::readback::read_buffer;
use pemlight_core::pem::{check_region_map, pad_table, texel_weights, LevelTaps, PyramidSpec};
use pemlight_core::{CubeMap, Rgb};

/// WGSL source of the PEM kernels, with the `rgba16float` storage format.
pub const PEM_WGSL: &str = include_str!("pem.wgsl");

/// WGSL source of the level read-back kernel of [`GpuPemSet::read_level`].
pub const READBACK_WGSL: &str = include_str!("readback.wgsl");

/// The storage-texture declaration whose format [`shader_source`] substitutes.
const STORAGE_DECL: &str = "texture_storage_2d_array<rgba16float, write>";

/// Each PEM's level-0 maximum is scaled to at most this value (module docs).
pub const SCALE_TARGET: f32 = 4096.0;

/// The bind-group layouts of the PEM kernels in `format`: `write_level0` and `build_level`
/// (one module, group 0 each; the bindings of write_level0, 2-4, are not those of
/// build_level) and the read-back kernel.
pub fn pem_layouts(format: PemFormat) -> [LayoutBuilder; 3] {
    let compute = wgpu::ShaderStages::COMPUTE;
    let level_array = wgpu::TextureViewDimension::D2Array;
    let tex_format = format.texture_format();
    [
        LayoutBuilder::new("pem level-0", compute)
            .uniform::<LevelParams>()
            .storage_texture(tex_format, level_array)
            .storage()
            .storage()
            .storage(),
        LayoutBuilder::new("pem level", compute)
            .uniform::<LevelParams>()
            .storage_texture(tex_format, level_array)
            .skip(3)
            .float_texture(level_array, false)
            .storage()
            .storage(),
        LayoutBuilder::new("pem read-back", compute)
            .uniform::<ReadbackParams>()
            .float_texture(level_array, false)
            .storage_mut(),
    ]
}

/// The PEM kernels' WGSL for `format` (the storage texture's texel format substituted).
pub fn shader_source(format: PemFormat) -> String {
    PEM_WGSL.replace(
        STORAGE_DECL,
        &format!("texture_storage_2d_array<{}, write>", format.wgsl_name()),
    )
}

/// The pipeline-overridable constants of `pem.wgsl` for `format`: `ROUND_TO_HALF` is 1 for
/// [`PemFormat::Rgba16Float`] (round each texel to the nearest half, ties to even, before the
/// store, as the CPU twin does) and 0 for [`PemFormat::Rgba32Float`].
pub fn pipeline_constants(format: PemFormat) -> [(&'static str, f64); 1] {
    let round = match format {
        PemFormat::Rgba16Float => 1.0,
        PemFormat::Rgba32Float => 0.0,
    };
    [("ROUND_TO_HALF", round)]
}

/// Per-level parameters of the PEM kernels; twin of the WGSL struct `LevelParams`. Entry `l`
/// drives the pass that writes level `l` (entry 0: `write_level0`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LevelParams {
    /// Filter taps `t_0..t_3` (`t_4` is [`LevelParams::tap4`]).
    pub taps: [f32; 4],
    /// Filter tap `t_4`.
    pub tap4: f32,
    /// Face size of the level written, texels.
    pub size: u32,
    /// Layers of the texture, `6 · N`.
    pub layers: u32,
    /// First entry of this level's pad table in the pad buffer.
    pub pad_offset: u32,
    /// First texel weight of the level read (`l − 1`) in the weight buffer.
    pub weight_src_offset: u32,
    /// First texel weight of the level written in the weight buffer.
    pub weight_dst_offset: u32,
    /// Explicit padding to the WGSL struct size (48 bytes).
    pub _padding0: u32,
    /// Explicit padding to the WGSL struct size (48 bytes).
    pub _padding1: u32,
}

/// Parameters of the level read-back kernel; twin of the WGSL struct `ReadbackParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ReadbackParams {
    /// Face size of the level read, texels.
    pub size: u32,
    /// First texture layer read.
    pub first_layer: u32,
    /// Number of layers read.
    pub layers: u32,
    /// Explicit padding to the WGSL struct size (16 bytes).
    pub _padding: u32,
}

/// The power of two `2^e` with `max_abs · 2^e ∈ (SCALE_TARGET/2, SCALE_TARGET]`, for
/// `e ∈ [−126, 126]`; 1 for a maximum that is zero, negative or not finite.
pub fn pem_scale(max_abs: f32) -> f32 {
    if !(max_abs > 0.0 && max_abs.is_finite()) {
        return 1.0;
    }
    let pow2 = |e: i32| f32::from_bits(((e + 127) as u32) << 23);
    let mut e = ((SCALE_TARGET / max_abs).log2().floor() as i32).clamp(-126, 126);
    // log2 may round across an integer: settle e exactly.
    while e > -126 && max_abs * pow2(e) > SCALE_TARGET {
        e -= 1;
    }
    while e < 126 && max_abs * pow2(e + 1) <= SCALE_TARGET {
        e += 1;
    }
    pow2(e)
}

/// The largest |channel| of each of `n` regions' texels of `cube` (`region_map` gives a
/// texel's region), from which [`pem_scale`] sets each PEM's scale.
///
/// Errors: [`GpuError::InvalidInput`] naming the first non-finite texel.
pub(crate) fn region_maxima(
    cube: &CubeMap,
    region_map: &[u32],
    n: usize,
) -> Result<Vec<f32>, GpuError> {
    let s = cube.size;
    let mut max = vec![0.0f32; n];
    for (i, (c, &r)) in cube.data.iter().zip(region_map).enumerate() {
        if !c.is_finite() {
            let (face, rest) = (i / (s * s), i % (s * s));
            return Err(GpuError::InvalidInput {
                parameter: "cube",
                reason: format!("texel ({}, {}) of face {face} is {c}", rest % s, rest / s),
            });
        }
        let m = &mut max[r as usize];
        *m = m.max(c.abs().max_element());
    }
    Ok(max)
}

/// Checks every tap set of `taps` as the CPU twin requires them: finite, non-negative,
/// positive sum.
pub(crate) fn check_taps(taps: &LevelTaps) -> Result<(), GpuError> {
    let bad = |reason: String| GpuError::InvalidInput {
        parameter: "spec.taps",
        reason,
    };
    for set in taps.entries() {
        if let Some(t) = set.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
            return Err(bad(format!("{set:?}: tap {t} is negative or not finite")));
        }
        if set.iter().sum::<f32>() <= 0.0 {
            return Err(bad(format!("{set:?}: the taps sum to zero")));
        }
    }
    Ok(())
}

/// A set of N GPU PEMs with faces of S texels (module docs).
pub struct GpuPemSet {
    layout: PemLayout,
    texture: wgpu::Texture,
    cube_array_view: wgpu::TextureView,
    level0_pipeline: wgpu::ComputePipeline,
    level_pipeline: wgpu::ComputePipeline,
    readback_pipeline: wgpu::ComputePipeline,
    readback_layout: BindLayout<3>,
    /// One bind group per level written (index = level).
    bind_groups: Vec<wgpu::BindGroup>,
    /// Per level its parameters, each bound by that level's bind group.
    params: UniformArray<LevelParams>,
    cube_buffer: wgpu::Buffer,
    region_buffer: wgpu::Buffer,
    scales_buffer: wgpu::Buffer,
    weight_buffer: wgpu::Buffer,
    scales: Vec<f32>,
    /// CPU staging of the cube upload, reused by every build.
    upload: Vec<[f32; 4]>,
    spec: Option<PyramidSpec>,
}

impl std::fmt::Debug for GpuPemSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuPemSet")
            .field("layout", &self.layout)
            .field("scales", &self.scales)
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl GpuPemSet {
    /// Allocates a set of `n_regions` PEMs with faces of `face_size` texels in `format`:
    /// the texture, its views, the upload buffers, the pad tables (filled here once), the
    /// pipelines and one bind group per level.
    ///
    /// Errors: everything [`pem_layout`] and [`check_kernel_limits`] refuse on this device's
    /// limits (`--face`, `--lights`, with the limit and the largest value that fits),
    /// [`GpuError::Unsupported`] without cube-array views or storage support for `format`,
    /// and on wgpu's GL backend (which creates the texture as a cube-map array that compute
    /// shaders cannot store to; Vulkan, Metal and DX12 work), [`GpuError::OutOfMemory`] when
    /// the device cannot allocate the texture.
    pub fn new(
        ctx: &GpuContext,
        face_size: usize,
        n_regions: usize,
        format: PemFormat,
    ) -> Result<GpuPemSet, GpuError> {
        let limits = ctx.device.limits();
        let layout = pem_layout(&limits, face_size, n_regions, format)?;
        check_kernel_limits(&limits)?;
        if !ctx.info.cube_array_textures {
            return Err(GpuError::Unsupported {
                adapter: ctx.info.name.clone(),
                capability: "DownlevelFlags::CUBE_ARRAY_TEXTURES",
                needed_by: "sampling a PEM set",
            });
        }
        if ctx.adapter.get_info().backend == wgpu::Backend::Gl {
            return Err(GpuError::Unsupported {
                adapter: ctx.info.name.clone(),
                capability: "compute stores to a cube-compatible array texture (wgpu's GL \
                             backend makes every square texture of 6·N layers a cube-map array, \
                             which a 2-D array storage binding cannot write, gfx-rs/wgpu#1614; \
                             use --backend vulkan)",
                needed_by: "the PEM build kernels",
            });
        }
        let tex_format = format.texture_format();
        let usages = ctx
            .adapter
            .get_texture_format_features(tex_format)
            .allowed_usages;
        if !usages.contains(wgpu::TextureUsages::STORAGE_BINDING) {
            return Err(GpuError::Unsupported {
                adapter: ctx.info.name.clone(),
                capability: "storage binding of the PEM texture format",
                needed_by: "the PEM build kernels",
            });
        }
        let spec = TextureSpec::new(
            tex_format,
            [face_size as u32, face_size as u32, layout.layers],
            wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::STORAGE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        )
        .mips(layout.levels as u32);
        let texture = texture(ctx, "pem texture", &spec)?;
        let cube_array_view = texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("pem cube-array view"),
            dimension: Some(wgpu::TextureViewDimension::CubeArray),
            ..Default::default()
        });
        let level_view = |level: usize, what: &str| {
            texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some(&format!("pem level {level} {what} view")),
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                base_mip_level: level as u32,
                mip_level_count: Some(1),
                ..Default::default()
            })
        };

        let params = UniformArray::new(ctx, "pem level params", layout.levels)?;
        let storage =
            |label: &str, size: u64| storage_buffer(ctx, label, size, wgpu::BufferUsages::empty());
        let cube_buffer = storage("pem cube upload", layout.cube_bytes)?;
        let region_buffer = storage("pem region map", layout.region_map_bytes)?;
        let scales_buffer = storage_buffer(
            ctx,
            "pem scales",
            4 * n_regions as u64,
            wgpu::BufferUsages::COPY_SRC,
        )?;
        let pad_buffer = storage("pem pad tables", 4 * layout.pad_len as u64)?;
        let weight_buffer = storage("pem texel weights", 4 * layout.weight_len as u64)?;
        // The pad tables depend on the face size only: written once.
        let mut pads = Vec::with_capacity(layout.pad_len);
        for l in 1..layout.levels {
            pads.extend(pad_table(layout.level_size(l)));
        }
        if !pads.is_empty() {
            ctx.queue
                .write_buffer(&pad_buffer, 0, bytemuck::cast_slice(&pads));
        }

        let [level0_layout, level_layout, readback_layout] = pem_layouts(format);
        let level0_layout = level0_layout.build::<5>(ctx)?;
        let level_layout = level_layout.build::<5>(ctx)?;
        let readback_layout = readback_layout.build::<3>(ctx)?;
        let module = shader_module(ctx, "pem shader", &shader_source(format))?;
        let overrides = pipeline_constants(format);
        let pipeline = |group: &wgpu::BindGroupLayout, entry: &str| {
            let pl = pipeline_layout(ctx, &format!("pem {entry}"), &[group])?;
            let label = format!("pem {entry} pipeline");
            compute_pipeline(ctx, &label, &pl, &module, entry, &overrides)
        };
        let level0_pipeline = pipeline(level0_layout.layout(), "write_level0")?;
        let level_pipeline = pipeline(level_layout.layout(), "build_level")?;
        let readback_module = shader_module(ctx, "pem read-back shader", READBACK_WGSL)?;
        let readback_pipeline = compute_pipeline(
            ctx,
            "pem read-back pipeline",
            &pipeline_layout(ctx, "pem read-back", &[readback_layout.layout()])?,
            &readback_module,
            "read_level",
            &[],
        )?;

        let mut bind_groups = Vec::with_capacity(layout.levels);
        let dst0 = level_view(0, "storage");
        bind_groups.push(level0_layout.bind(
            ctx,
            "pem level 0 bind group",
            [
                params.element(0),
                wgpu::BindingResource::TextureView(&dst0),
                cube_buffer.as_entire_binding(),
                region_buffer.as_entire_binding(),
                scales_buffer.as_entire_binding(),
            ],
        )?);
        for l in 1..layout.levels {
            let dst = level_view(l, "storage");
            let src = level_view(l - 1, "source");
            bind_groups.push(level_layout.bind(
                ctx,
                &format!("pem level {l} bind group"),
                [
                    params.element(l),
                    wgpu::BindingResource::TextureView(&dst),
                    wgpu::BindingResource::TextureView(&src),
                    pad_buffer.as_entire_binding(),
                    weight_buffer.as_entire_binding(),
                ],
            )?);
        }

        Ok(GpuPemSet {
            scales: vec![1.0; n_regions],
            upload: Vec::with_capacity(6 * face_size * face_size),
            layout,
            texture,
            cube_array_view,
            level0_pipeline,
            level_pipeline,
            readback_pipeline,
            readback_layout,
            bind_groups,
            params,
            cube_buffer,
            region_buffer,
            scales_buffer,
            weight_buffer,
            spec: None,
        })
    }

    /// Builds every PEM of the set from `cube` and `region_map` (one region index below N per
    /// texel, in [`CubeMap::index`] order) with `spec`, reusing all allocations. Returns once
    /// the work is submitted; [`GpuContext::wait`] (or a read-back) waits for it.
    ///
    /// `spec.storage` must be the precision of the set's format ([`PemFormat::storage`]).
    /// Errors name the parameter: `cube` (face size, texel count, a non-finite texel),
    /// `region_map` (length, a region ≥ N), `spec.taps` (negative, non-finite, zero sum),
    /// `spec.storage`.
    pub fn build(
        &mut self,
        ctx: &GpuContext,
        cube: &CubeMap,
        region_map: &[u32],
        spec: &PyramidSpec,
    ) -> Result<(), GpuError> {
        let s = self.layout.face_size;
        let n = self.layout.n_regions;
        if cube.size != s || cube.data.len() != 6 * s * s {
            return Err(GpuError::InvalidInput {
                parameter: "cube",
                reason: format!(
                    "face size {} with {} texels, but the set has faces of {s} texels ({} texels)",
                    cube.size,
                    cube.data.len(),
                    6 * s * s
                ),
            });
        }
        check_region_map(cube, region_map, n).map_err(|e| GpuError::InvalidInput {
            parameter: "region_map",
            reason: e.to_string(),
        })?;
        check_taps(&spec.taps)?;
        if spec.storage != self.layout.format.storage() {
            return Err(GpuError::InvalidInput {
                parameter: "spec.storage",
                reason: format!(
                    "{:?} asked of a set stored as {:?} (which stores {:?})",
                    spec.storage,
                    self.layout.format,
                    self.layout.format.storage()
                ),
            });
        }

        // Per-PEM level-0 maxima → scale factors, then the cube upload.
        let max = region_maxima(cube, region_map, n)?;
        self.upload.clear();
        self.upload
            .extend(cube.data.iter().map(|c| [c.x, c.y, c.z, 0.0]));
        self.scales = max.iter().map(|&m| pem_scale(m)).collect();

        let mut weights = Vec::with_capacity(self.layout.weight_len);
        for l in 0..self.layout.levels {
            weights.extend(texel_weights(self.layout.level_size(l), spec.weighting));
        }
        let params: Vec<LevelParams> = (0..self.layout.levels)
            .map(|l| {
                // Each level's own taps, those of its face size as on the CPU twin (entry 0
                // drives write_level0, which does not filter).
                let taps = spec.taps.for_face_size(self.layout.level_size(l));
                LevelParams {
                    taps: [taps[0], taps[1], taps[2], taps[3]],
                    tap4: taps[4],
                    size: self.layout.level_size(l) as u32,
                    layers: self.layout.layers,
                    pad_offset: self.layout.pad_offsets[l],
                    weight_src_offset: if l > 0 {
                        self.layout.weight_offsets[l - 1]
                    } else {
                        0
                    },
                    weight_dst_offset: self.layout.weight_offsets[l],
                    _padding0: 0,
                    _padding1: 0,
                }
            })
            .collect();

        let queue = &ctx.queue;
        self.params.write(queue, &params);
        queue.write_buffer(&self.cube_buffer, 0, bytemuck::cast_slice(&self.upload));
        queue.write_buffer(&self.region_buffer, 0, bytemuck::cast_slice(region_map));
        queue.write_buffer(&self.scales_buffer, 0, bytemuck::cast_slice(&self.scales));
        queue.write_buffer(&self.weight_buffer, 0, bytemuck::cast_slice(&weights));

        let layers = self.layout.layers;
        ctx.checked("pem build", 0, || {
            let mut encoder = ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("pem build encoder"),
                });
            for (l, group) in self.bind_groups.iter().enumerate() {
                let size = self.layout.level_size(l) as u32;
                let label = format!("pem level {l} pass");
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(&label),
                    timestamp_writes: None,
                });
                let (pipeline, edge) = if l == 0 {
                    (&self.level0_pipeline, WORKGROUP_EDGE)
                } else {
                    (&self.level_pipeline, TILE)
                };
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, group, &[]);
                let groups = size.div_ceil(edge);
                pass.dispatch_workgroups(groups, groups, layers);
            }
            queue.submit([encoder.finish()]);
        })?;
        self.spec = Some(*spec);
        Ok(())
    }

    /// The layout: sizes, levels, table offsets.
    pub fn layout(&self) -> &PemLayout {
        &self.layout
    }

    /// Face size of level 0.
    pub fn face_size(&self) -> usize {
        self.layout.face_size
    }

    /// Number of PEMs.
    pub fn n_regions(&self) -> usize {
        self.layout.n_regions
    }

    /// MIP levels, `log2(S) + 1`.
    pub fn levels(&self) -> usize {
        self.layout.levels
    }

    /// Texture format.
    pub fn format(&self) -> PemFormat {
        self.layout.format
    }

    /// The spec of the last build, `None` before the first.
    pub fn spec(&self) -> Option<&PyramidSpec> {
        self.spec.as_ref()
    }

    /// The PEM texture: 6·N layers (layer `6·i + face`), full MIP chain, scaled by
    /// [`GpuPemSet::scales`].
    pub fn texture(&self) -> &wgpu::Texture {
        &self.texture
    }

    /// The `CubeArray` view of every PEM and every level, for sampling.
    pub fn cube_array_view(&self) -> &wgpu::TextureView {
        &self.cube_array_view
    }

    /// The factor PEM `i` is stored multiplied by: divide a sample of cube `i` by it.
    /// All 1 before the first build.
    pub fn scales(&self) -> &[f32] {
        &self.scales
    }

    /// [`GpuPemSet::scales`] on the device: `array<f32>` of N factors (usage `STORAGE`,
    /// `COPY_SRC`).
    pub fn scales_buffer(&self) -> &wgpu::Buffer {
        &self.scales_buffer
    }

    /// Bytes the PEM texture occupies (all layers and levels). The upload and table buffers
    /// beside it are [`PemLayout::device_bytes`] minus this.
    pub fn bytes(&self) -> u64 {
        self.layout.texture_bytes
    }

    /// Reads level `level` of every PEM back, unscaled (divided by its factor): one
    /// [`CubeMap`] of `S >> level` texels per PEM, in region order. For tests and reports.
    /// Copies with a compute pass (`readback.wgsl`) into a storage buffer, in chunks of whole
    /// PEMs that fit the device's largest storage binding.
    ///
    /// Errors: [`GpuError::LevelOutOfRange`]; [`GpuError::InvalidInput`] (`level`) before the
    /// first build; device and mapping errors.
    pub fn read_level(&self, ctx: &GpuContext, level: usize) -> Result<Vec<CubeMap>, GpuError> {
        if level >= self.layout.levels {
            return Err(GpuError::LevelOutOfRange {
                level,
                levels: self.layout.levels,
            });
        }
        if self.spec.is_none() {
            return Err(GpuError::InvalidInput {
                parameter: "level",
                reason: "the set has not been built yet".into(),
            });
        }
        let size = self.layout.level_size(level);
        let texels_per_pem = 6 * size * size;
        let pem_bytes = texels_per_pem as u64 * 16;
        let limits = ctx.device.limits();
        let max_binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let pems_per_chunk = (max_binding / pem_bytes).clamp(1, self.layout.n_regions as u64);
        let chunk_bytes = pems_per_chunk * pem_bytes;
        let label = format!("pem level {level} read-back");
        let view = self.texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some(&format!("pem level {level} read-back view")),
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            base_mip_level: level as u32,
            mip_level_count: Some(1),
            ..Default::default()
        });
        let params = uniform_buffer(
            ctx,
            &format!("{label} params"),
            std::mem::size_of::<ReadbackParams>() as u64,
        )?;
        let texels = buffer(
            ctx,
            &format!("{label} texels"),
            chunk_bytes,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        )?;
        let bind_group = self.readback_layout.bind(
            ctx,
            &format!("{label} bind group"),
            [
                params.as_entire_binding(),
                wgpu::BindingResource::TextureView(&view),
                texels.as_entire_binding(),
            ],
        )?;
        let mut out = Vec::with_capacity(self.layout.n_regions);
        let mut first = 0usize;
        while first < self.layout.n_regions {
            let count = (pems_per_chunk as usize).min(self.layout.n_regions - first);
            let p = ReadbackParams {
                size: size as u32,
                first_layer: 6 * first as u32,
                layers: 6 * count as u32,
                _padding: 0,
            };
            ctx.queue.write_buffer(&params, 0, bytemuck::bytes_of(&p));
            ctx.checked(&label, 0, || {
                let mut encoder =
                    ctx.device
                        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                            label: Some(&label),
                        });
                {
                    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some(&format!("{label} pass")),
                        timestamp_writes: None,
                    });
                    pass.set_pipeline(&self.readback_pipeline);
                    pass.set_bind_group(0, &bind_group, &[]);
                    let groups = (size as u32).div_ceil(WORKGROUP_EDGE);
                    pass.dispatch_workgroups(groups, groups, p.layers);
                }
                ctx.queue.submit([encoder.finish()]);
            })?;
            let bytes = read_buffer(ctx, &texels, count as u64 * pem_bytes, &label)?;
            let values: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&bytes);
            for (k, pem) in values.chunks_exact(texels_per_pem).enumerate() {
                let inv = 1.0 / self.scales[first + k];
                let data = pem
                    .iter()
                    .map(|t| Rgb::new(t[0], t[1], t[2]) * inv)
                    .collect();
                out.push(CubeMap { size, data });
            }
            first += count;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The factor is a power of two that maps the maximum into (TARGET/2, TARGET].
    #[test]
    fn scale_maps_the_maximum_below_the_target() {
        for max in [1.4e5f32, 65504.0, 4096.0, 4095.9, 1.0, 0.3, 1e-6, 3.0e30] {
            let s = pem_scale(max);
            assert_eq!(
                s.to_bits() & 0x007f_ffff,
                0,
                "{max}: {s} is not a power of two"
            );
            let scaled = max * s;
            assert!(
                scaled <= SCALE_TARGET && scaled > SCALE_TARGET / 2.0,
                "{max} → {scaled}"
            );
        }
        // The sun of sunrise.hdr: 1.4e5 / 64 = 2187.5.
        assert_eq!(pem_scale(1.4e5), 1.0 / 64.0);
        for degenerate in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert_eq!(pem_scale(degenerate), 1.0);
        }
    }

    #[test]
    fn shader_source_substitutes_the_storage_format() {
        assert_eq!(PEM_WGSL.matches(STORAGE_DECL).count(), 1);
        let f32_src = shader_source(PemFormat::Rgba32Float);
        assert!(f32_src.contains("texture_storage_2d_array<rgba32float, write>"));
        assert!(!f32_src.contains(STORAGE_DECL));
        assert_eq!(shader_source(PemFormat::Rgba16Float), PEM_WGSL);
    }

    #[test]
    fn taps_are_checked_like_the_cpu_twin() {
        let good = [0.1, 0.2, 0.4, 0.2, 0.1];
        assert!(check_taps(&good.into()).is_ok());
        for bad in [
            [0.0; 5],
            [-0.1, 0.3, 0.6, 0.1, 0.1],
            [f32::NAN, 0.2, 0.4, 0.2, 0.1],
        ] {
            let e = check_taps(&bad.into()).unwrap_err();
            assert!(e.to_string().contains("spec.taps"), "{e}");
            // A bad set anywhere in a per-level table is refused too.
            let table = LevelTaps::from_coarsest(&[good, bad, good]).unwrap();
            let e = check_taps(&table).unwrap_err();
            assert!(e.to_string().contains("spec.taps"), "{e}");
        }
    }
}
