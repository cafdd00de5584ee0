//! Meshes on the GPU: one vertex buffer per attribute (positions, normals, texture
//! coordinates), an index buffer and the base-colour texture, per scene mesh.
//!
//! Positions and normals are separate buffers so that a deforming mesh
//! ([`super::Renderer::update_mesh`]) replaces exactly those two with one
//! `Queue::write_buffer` each (or the skinning kernel writes them,
//! [`super::Renderer::pose_mesh`]) and nothing else: no per-mesh precomputation exists to redo
//! (docs/design.md, "What the system does").

use super::error::RenderError;
use crate::context::GpuContext;
use crate::plumbing::{buffer_with, upload_texture};
use glam::Vec3;
use pemlight_core::scene::{check_finite, Aabb, Mesh, ShadowRole};
use pemlight_core::shadow_fit::{flat_plane, FitMesh, Plane};

/// Bytes of one position or normal (three `f32`).
pub(crate) const VEC3_BYTES: u64 = 12;
/// Bytes of one texture coordinate (two `f32`).
pub(crate) const VEC2_BYTES: u64 = 8;

/// Vertex-buffer layouts of the mesh pipelines: slot 0 positions, 1 normals, 2 texture
/// coordinates, each tightly packed `f32` vectors.
pub(crate) fn vertex_layouts() -> [wgpu::VertexBufferLayout<'static>; 3] {
    const POSITION: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
    const NORMAL: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![1 => Float32x3];
    const UV: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![2 => Float32x2];
    [
        wgpu::VertexBufferLayout {
            array_stride: VEC3_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &POSITION,
        },
        wgpu::VertexBufferLayout {
            array_stride: VEC3_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &NORMAL,
        },
        wgpu::VertexBufferLayout {
            array_stride: VEC2_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &UV,
        },
    ]
}

/// The base-colour texture of a mesh as uploaded: linear RGB in `Rgba32Float`, read with
/// `textureLoad` and filtered in the shader exactly as
/// [`pemlight_core::scene::sample_texture_bilinear`] does (so both renderers agree).
pub(crate) struct KdTexture {
    /// The texture (1×1 white for a mesh without one).
    pub view: wgpu::TextureView,
    /// Its size in texels.
    pub size: [u32; 2],
    /// Whether the mesh has a texture and texture coordinates.
    pub present: bool,
    /// Bytes on the device.
    pub bytes: u64,
}

/// One scene mesh on the device.
pub(crate) struct GpuMesh {
    /// Where it came from, for messages.
    pub name: String,
    /// Vertices (positions, normals and texture coordinates each have this many).
    pub vertex_count: usize,
    /// Indices (three per triangle).
    pub index_count: u32,
    /// World-space positions, `vec3<f32>` per vertex.
    pub positions: wgpu::Buffer,
    /// Unit shading normals, `vec3<f32>` per vertex.
    pub normals: wgpu::Buffer,
    /// Texture coordinates, `vec2<f32>` per vertex (zeros without a texture).
    pub uvs: wgpu::Buffer,
    /// Triangle indices, `u32`.
    pub indices: wgpu::Buffer,
    /// Bounds of the current positions.
    pub bounds: Aabb,
    /// Base-colour texture.
    pub kd: KdTexture,
    /// Whether it casts shadows, receives them, or both.
    pub shadows: ShadowRole,
    /// Its plane while all its vertices lie in one (the shadow fit's flat casters).
    pub plane: Option<Plane>,
}

impl GpuMesh {
    /// What the shadow fit needs of it.
    pub fn fit_mesh(&self) -> FitMesh {
        FitMesh {
            bounds: self.bounds,
            role: self.shadows,
            plane: self.plane,
        }
    }

    /// Bytes of the mesh's buffers and texture on the device.
    pub fn bytes(&self) -> u64 {
        self.positions.size()
            + self.normals.size()
            + self.uvs.size()
            + self.indices.size()
            + self.kd.bytes
    }
}

/// Uploads the base-colour texture of `mesh` (or a 1×1 white texel).
fn upload_kd_texture(
    ctx: &GpuContext,
    index: usize,
    mesh: &Mesh,
) -> Result<KdTexture, RenderError> {
    let tex = mesh
        .textures
        .base_color
        .as_ref()
        .map(|t| &t.texture)
        .filter(|_| !mesh.uvs.is_empty());
    let (w, h, texels): (u32, u32, Vec<[f32; 4]>) = match tex {
        Some(t) => {
            let (w, h) = t.size();
            let texels = (0..w * h)
                .map(|k| {
                    let c = t.texel(0, k % w, k / w);
                    [c.x, c.y, c.z, 1.0]
                })
                .collect();
            (w as u32, h as u32, texels)
        }
        None => (1, 1, vec![[1.0; 4]]),
    };
    let max = ctx.device.limits().max_texture_dimension_2d;
    if w > max || h > max {
        return Err(RenderError::Mesh {
            index,
            name: mesh.name.clone(),
            reason: format!(
                "kd texture of {w}x{h} texels is beyond the device's \
                 max_texture_dimension_2d of {max}"
            ),
        });
    }
    let label = format!("mesh {index} kd texture");
    let bytes = w as u64 * h as u64 * 16;
    let texture = upload_texture(
        ctx,
        &label,
        wgpu::TextureFormat::Rgba32Float,
        [w, h, 1],
        &[bytemuck::cast_slice(&texels)],
        wgpu::TextureUsages::TEXTURE_BINDING,
    )?;
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        label: Some(&format!("mesh {index} kd texture view")),
        ..Default::default()
    });
    Ok(KdTexture {
        view,
        size: [w, h],
        present: tex.is_some(),
        bytes,
    })
}

impl GpuMesh {
    /// Uploads scene mesh `index`.
    pub fn new(ctx: &GpuContext, index: usize, mesh: &Mesh) -> Result<GpuMesh, RenderError> {
        mesh.validate().map_err(|reason| RenderError::Mesh {
            index,
            name: mesh.name.clone(),
            reason,
        })?;
        let vertex = wgpu::BufferUsages::VERTEX;
        // Positions and normals are also written by the skinning kernel (`crate::skin`)
        // and read back by tests.
        let posed = vertex | wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        let label = |what: &str| format!("mesh {index} {what}");
        let positions = buffer_with(
            ctx,
            &label("positions"),
            bytemuck::cast_slice(&mesh.positions),
            posed,
        )?;
        let normals = buffer_with(
            ctx,
            &label("normals"),
            bytemuck::cast_slice(&mesh.normals),
            posed,
        )?;
        let uvs_data = if mesh.uvs.is_empty() {
            vec![glam::Vec2::ZERO; mesh.positions.len()]
        } else {
            mesh.uvs.clone()
        };
        let uvs = buffer_with(
            ctx,
            &label("texture coordinates"),
            bytemuck::cast_slice(&uvs_data),
            vertex,
        )?;
        let indices = buffer_with(
            ctx,
            &label("indices"),
            bytemuck::cast_slice(&mesh.indices),
            wgpu::BufferUsages::INDEX,
        )?;
        let kd = upload_kd_texture(ctx, index, mesh)?;
        Ok(GpuMesh {
            name: mesh.name.clone(),
            vertex_count: mesh.positions.len(),
            index_count: (mesh.indices.len() * 3) as u32,
            positions,
            normals,
            uvs,
            indices,
            bounds: mesh.bounds(),
            kd,
            shadows: mesh.shadows,
            plane: flat_plane(&mesh.positions),
        })
    }

    /// Replaces positions and normals (same vertex count), for the next frame.
    pub fn update(
        &mut self,
        queue: &wgpu::Queue,
        index: usize,
        positions: &[Vec3],
        normals: &[Vec3],
    ) -> Result<(), RenderError> {
        let bad = |reason: String| RenderError::Mesh {
            index,
            name: self.name.clone(),
            reason: format!("update_mesh: {reason}"),
        };
        if positions.len() != self.vertex_count || normals.len() != self.vertex_count {
            return Err(bad(format!(
                "{} positions and {} normals, but the mesh has {} vertices (the topology \
                 must stay the same)",
                positions.len(),
                normals.len(),
                self.vertex_count
            )));
        }
        check_finite(positions, "position").map_err(bad)?;
        check_finite(normals, "normal").map_err(bad)?;
        if self.vertex_count > 0 {
            queue.write_buffer(&self.positions, 0, bytemuck::cast_slice(positions));
            queue.write_buffer(&self.normals, 0, bytemuck::cast_slice(normals));
        }
        let mut b = Aabb::EMPTY;
        for &p in positions {
            b.grow(p);
        }
        self.bounds = b;
        self.plane = flat_plane(positions);
        Ok(())
    }
}
