//! Materials on the GPU (docs/design.md "The glTF model", "Textures"): each mesh's textures
//! as sampled textures with their MIP chains and samplers, the per-environment GGX ladder
//! ([`pemlight_core::regions::ggx::GgxCube`]) as one cube texture whose MIP levels are its
//! roughness steps, and the directional-albedo tables the glTF lobes are scaled by.
//!
//! Textures are stored as their texels are (`Rgba8UnormSrgb` for colour, `Rgba8Unorm` for
//! data: [`pemlight_core::scene::texture`]), every level uploaded from the CPU's own MIP
//! chain, so that the shader's filtered lookup and its CPU twin
//! ([`pemlight_core::scene::texture::TextureRef::sample`]) read the same numbers. A slot
//! without a texture binds a 1 × 1 texel that changes nothing (white; the flat normal
//! `(½, ½, 1)` for the normal slot).

use super::error::RenderError;
use crate::context::GpuContext;
use crate::error::GpuError;
use pemlight_core::regions::ggx::GgxCube;
use pemlight_core::scene::texture::{ColorSpace, Filter, MaterialTextures, Texture, Wrap};
use pemlight_core::scene::Mesh;
use std::collections::HashMap;
use std::sync::Arc;

/// The texture slots of a material, in binding order (`MaterialTextures`' fields).
pub const SLOTS: [&str; 7] = [
    "base colour",
    "metallic-roughness",
    "normal",
    "occlusion",
    "emission",
    "sheen colour",
    "sheen roughness",
];

/// Index of the normal slot in [`SLOTS`].
pub const NORMAL_SLOT: usize = 2;

/// One slot's texture and sampler on the device.
pub(crate) struct SlotTexture {
    /// The texture's view (all levels).
    pub view: wgpu::TextureView,
    /// Its sampler (the material's wrap modes and filters).
    pub sampler: wgpu::Sampler,
}

/// A mesh's textures on the device, one per slot of [`SLOTS`].
pub(crate) struct GpuTextures {
    /// The slots, in [`SLOTS`] order.
    pub slots: Vec<SlotTexture>,
    /// Bytes of the textures this mesh uploaded (a texture shared with an earlier mesh
    /// counts once, where it was first uploaded).
    pub bytes: u64,
}

/// Textures already on the device, by the address of their CPU texels, so that meshes
/// sharing an image share its texture (a glTF file's primitives often do).
#[derive(Default)]
pub(crate) struct TextureCache {
    uploaded: HashMap<usize, Arc<wgpu::Texture>>,
}

/// The slots of `t` in [`SLOTS`] order.
pub fn slots(t: &MaterialTextures) -> [&Option<pemlight_core::scene::texture::TextureRef>; 7] {
    [
        &t.base_color,
        &t.metallic_roughness,
        &t.normal,
        &t.occlusion,
        &t.emissive,
        &t.sheen_color,
        &t.sheen_roughness,
    ]
}

/// The wgpu address mode of a glTF wrap mode.
fn address(w: Wrap) -> wgpu::AddressMode {
    match w {
        Wrap::Repeat => wgpu::AddressMode::Repeat,
        Wrap::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
        Wrap::ClampToEdge => wgpu::AddressMode::ClampToEdge,
    }
}

fn filter(f: Filter) -> wgpu::FilterMode {
    match f {
        Filter::Nearest => wgpu::FilterMode::Nearest,
        Filter::Linear => wgpu::FilterMode::Linear,
    }
}

/// The format a texture of `color_space` is stored in.
pub fn texture_format(color_space: ColorSpace) -> wgpu::TextureFormat {
    match color_space {
        ColorSpace::Srgb => wgpu::TextureFormat::Rgba8UnormSrgb,
        ColorSpace::Linear => wgpu::TextureFormat::Rgba8Unorm,
    }
}

/// Uploads `tex` with all its levels, refusing sizes beyond the device's
/// `max_texture_dimension_2d` (naming the mesh, the slot and the texture).
fn upload(
    ctx: &GpuContext,
    index: usize,
    mesh: &Mesh,
    slot: &str,
    tex: &Texture,
) -> Result<wgpu::Texture, RenderError> {
    let (w, h) = tex.size();
    let max = ctx.device.limits().max_texture_dimension_2d as usize;
    if w > max || h > max {
        return Err(RenderError::Mesh {
            index,
            name: mesh.name.clone(),
            reason: format!(
                "{slot} texture {} of {w}×{h} texels is beyond the device's \
                 max_texture_dimension_2d of {max}",
                tex.name
            ),
        });
    }
    let levels: Vec<&[u8]> = tex
        .levels
        .iter()
        .map(|l| bytemuck::cast_slice(&l.texels))
        .collect();
    Ok(crate::plumbing::upload_texture(
        ctx,
        &format!("mesh {index} {slot} texture ({})", tex.name),
        texture_format(tex.color_space),
        [w as u32, h as u32, 1],
        &levels,
        wgpu::TextureUsages::TEXTURE_BINDING,
    )?)
}

/// A 1 × 1 texture of one texel (the empty slots').
fn single(ctx: &GpuContext, label: &str, texel: [u8; 4]) -> Result<wgpu::Texture, GpuError> {
    crate::plumbing::upload_texture(
        ctx,
        label,
        wgpu::TextureFormat::Rgba8Unorm,
        [1, 1, 1],
        &[&texel],
        wgpu::TextureUsages::TEXTURE_BINDING,
    )
}

impl GpuTextures {
    /// Uploads the textures of scene mesh `index` (or shares them through `cache`).
    pub fn new(
        ctx: &GpuContext,
        index: usize,
        mesh: &Mesh,
        cache: &mut TextureCache,
    ) -> Result<GpuTextures, RenderError> {
        let mut out = Vec::with_capacity(SLOTS.len());
        let mut bytes = 0;
        for (k, (slot, t)) in SLOTS.iter().zip(slots(&mesh.textures)).enumerate() {
            let label = format!("mesh {index} {slot}");
            let (texture, sampler) = match t {
                Some(t) => {
                    let key = Arc::as_ptr(&t.texture) as usize;
                    let texture = match cache.uploaded.get(&key) {
                        Some(tex) => tex.clone(),
                        None => {
                            let tex = Arc::new(upload(ctx, index, mesh, slot, &t.texture)?);
                            bytes += t.texture.bytes();
                            cache.uploaded.insert(key, tex.clone());
                            tex
                        }
                    };
                    let s = t.sampler;
                    let sampler = ctx.checked(&format!("{label} sampler"), 0, || {
                        ctx.device.create_sampler(&wgpu::SamplerDescriptor {
                            label: Some(&format!("{label} sampler")),
                            address_mode_u: address(s.wrap_u),
                            address_mode_v: address(s.wrap_v),
                            mag_filter: filter(s.mag),
                            min_filter: filter(s.min),
                            mipmap_filter: match s.mipmap {
                                Some(Filter::Linear) => wgpu::MipmapFilterMode::Linear,
                                _ => wgpu::MipmapFilterMode::Nearest,
                            },
                            lod_max_clamp: if s.mipmap.is_some() { 32.0 } else { 0.0 },
                            ..Default::default()
                        })
                    })?;
                    (texture, sampler)
                }
                None => {
                    let texel = if k == NORMAL_SLOT {
                        [128, 128, 255, 255]
                    } else {
                        [255; 4]
                    };
                    let texture = Arc::new(single(ctx, &format!("{label} (none)"), texel)?);
                    let sampler = ctx.checked(&format!("{label} sampler (none)"), 0, || {
                        ctx.device.create_sampler(&wgpu::SamplerDescriptor {
                            label: Some(&format!("{label} sampler (none)")),
                            ..Default::default()
                        })
                    })?;
                    (texture, sampler)
                }
            };
            let view = texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some(&format!("{label} view")),
                ..Default::default()
            });
            out.push(SlotTexture { view, sampler });
        }
        Ok(GpuTextures { slots: out, bytes })
    }
}

/// The GGX ladder of one environment on the device.
pub(crate) struct GpuGgxCube {
    /// Cube view of all levels.
    pub view: wgpu::TextureView,
    /// The factor the texels are stored multiplied by ([`super::regions::half_scale`]).
    pub scale: f32,
    /// Bytes on the device.
    pub bytes: u64,
}

/// Uploads `cube`'s levels as the MIP levels of one `Rgba16Float` cube texture.
pub(crate) fn upload_ggx_cube(ctx: &GpuContext, cube: &GgxCube) -> Result<GpuGgxCube, RenderError> {
    let max = cube
        .levels
        .iter()
        .flat_map(|l| l.data.iter())
        .map(|c| c.max_element())
        .fold(0.0f32, f32::max);
    let scale = super::regions::half_scale(max);
    let levels: Vec<Vec<[half::f16; 4]>> = cube
        .levels
        .iter()
        .map(|l| {
            l.data
                .iter()
                .map(|c| {
                    let c = *c * scale;
                    [
                        half::f16::from_f32(c.x),
                        half::f16::from_f32(c.y),
                        half::f16::from_f32(c.z),
                        half::f16::ONE,
                    ]
                })
                .collect()
        })
        .collect();
    let slices: Vec<&[u8]> = levels.iter().map(|l| bytemuck::cast_slice(l)).collect();
    let s = cube.levels[0].size as u32;
    let texture = crate::plumbing::upload_texture(
        ctx,
        "GGX prefiltered environment",
        wgpu::TextureFormat::Rgba16Float,
        [s, s, 6],
        &slices,
        wgpu::TextureUsages::TEXTURE_BINDING,
    )?;
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        label: Some("GGX prefiltered environment view"),
        dimension: Some(wgpu::TextureViewDimension::Cube),
        ..Default::default()
    });
    Ok(GpuGgxCube {
        view,
        scale,
        bytes: cube.bytes(),
    })
}

/// Vectors of four floats in a 32 × 32 table.
const TABLE_VECTORS: usize = 256;

/// The tables the glTF lobes read, as the shader's uniform (`AlbedoTables` in
/// `material.wgsl`); four entries to a vector, roughness-major as
/// [`pemlight_core::model::tables::AlbedoTables`] stores them.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuTables {
    /// `A(μ, r)` of the GGX lobe.
    pub specular_a: [[f32; 4]; TABLE_VECTORS],
    /// `B(μ, r)`.
    pub specular_b: [[f32; 4]; TABLE_VECTORS],
    /// `E(μ, r_s)` of the sheen.
    pub sheen: [[f32; 4]; TABLE_VECTORS],
    /// `T(μ)`, the diffuse lobe's Fresnel weight.
    pub diffuse_fresnel: [[f32; 4]; 8],
    /// The PEM level of the GGX shares per roughness node
    /// ([`super::Lighting::ggx_levels`]).
    pub share_level: [[f32; 4]; 8],
    /// The calibrated PEM level of the GGX lobe per roughness node (the paper's lookup).
    pub paper_level: [[f32; 4]; 8],
    /// The roughness of each level of the GGX ladder (at most eight; the rest 2).
    pub ggx_roughness: [[f32; 4]; 2],
    /// Levels of the ladder.
    pub ggx_levels: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding to 16 bytes.
    pub _pad1: u32,
    /// Padding to 16 bytes.
    pub _pad2: u32,
}

/// `values` packed four to a vector (the rest zero).
fn pack<const N: usize>(values: &[f32]) -> [[f32; 4]; N] {
    std::array::from_fn(|k| std::array::from_fn(|j| values.get(4 * k + j).copied().unwrap_or(0.0)))
}

impl GpuTables {
    /// The tables for the roughness of each level of the GGX ladder
    /// ([`pemlight_core::regions::ggx::ladder`]) and the PEM levels of the GGX lobe per
    /// roughness node, `(calibrated, shares)` ([`super::Lighting::ggx_levels`]).
    pub fn new(ladder: &[f32], levels: &(Vec<f32>, Vec<f32>)) -> GpuTables {
        let t = pemlight_core::model::tables::albedo_tables();
        let mut rough = [2.0f32; 8];
        for (r, &x) in rough.iter_mut().zip(ladder) {
            *r = x;
        }
        GpuTables {
            specular_a: pack(&t.specular_a),
            specular_b: pack(&t.specular_b),
            sheen: pack(&t.sheen),
            diffuse_fresnel: pack(&t.diffuse_fresnel),
            share_level: pack(&levels.1),
            paper_level: pack(&levels.0),
            ggx_roughness: pack(&rough),
            ggx_levels: ladder.len().min(8) as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        }
    }
}
