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
use crate::plumbing::buffer_with;
use glam::Vec3;
use pemlight_core::scene::{check_finite, Aabb, Mesh, ShadowRole};
use pemlight_core::shadow_fit::{flat_plane, FitMesh, Plane};

/// Bytes of one position or normal (three `f32`).
pub(crate) const VEC3_BYTES: u64 = 12;
/// Bytes of one texture coordinate (two `f32`).
pub(crate) const VEC2_BYTES: u64 = 8;

/// Bytes of one tangent (four `f32`).
pub(crate) const VEC4_BYTES: u64 = 16;

/// Vertex-buffer layouts of the mesh pipelines: slot 0 positions, 1 normals, 2 and 3 the
/// texture coordinates of sets 0 and 1, 4 tangents, each tightly packed `f32` vectors.
pub(crate) fn vertex_layouts() -> [wgpu::VertexBufferLayout<'static>; 5] {
    const POSITION: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
    const NORMAL: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![1 => Float32x3];
    const UV: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![2 => Float32x2];
    const UV1: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![3 => Float32x2];
    const TANGENT: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![4 => Float32x4];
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
        wgpu::VertexBufferLayout {
            array_stride: VEC2_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &UV1,
        },
        wgpu::VertexBufferLayout {
            array_stride: VEC4_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &TANGENT,
        },
    ]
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
    /// Texture coordinates of set 0, `vec2<f32>` per vertex (zeros without).
    pub uvs: wgpu::Buffer,
    /// Texture coordinates of set 1, `vec2<f32>` per vertex (zeros without).
    pub uvs1: wgpu::Buffer,
    /// Tangents, `vec4<f32>` per vertex (zeros without: the shader then leaves the normal
    /// unbent); written by the skinning kernel for a posed mesh.
    pub tangents: wgpu::Buffer,
    /// Triangle indices, `u32`.
    pub indices: wgpu::Buffer,
    /// Bounds of the current positions.
    pub bounds: Aabb,
    /// The material's textures.
    pub textures: super::material::GpuTextures,
    /// Whether its material masks by alpha (drawn by the masked pre-pass and shadow pass).
    pub masked: bool,
    /// What the shader needs of each texture slot: transform, set, presence
    /// ([`super::shade::texture_rows`]).
    pub texture_rows: [[f32; 4]; 14],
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
            + self.uvs1.size()
            + self.tangents.size()
            + self.indices.size()
            + self.textures.bytes
    }
}

impl GpuMesh {
    /// Uploads scene mesh `index` (its textures shared through `cache` with the meshes that
    /// use the same images).
    pub fn new(
        ctx: &GpuContext,
        index: usize,
        mesh: &Mesh,
        cache: &mut super::material::TextureCache,
    ) -> Result<GpuMesh, RenderError> {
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
        let uvs1_data = if mesh.uvs1.is_empty() {
            vec![glam::Vec2::ZERO; mesh.positions.len()]
        } else {
            mesh.uvs1.clone()
        };
        let uvs1 = buffer_with(
            ctx,
            &label("texture coordinates of set 1"),
            bytemuck::cast_slice(&uvs1_data),
            vertex,
        )?;
        let tangents_data = if mesh.tangents.is_empty() {
            vec![glam::Vec4::ZERO; mesh.positions.len()]
        } else {
            mesh.tangents.clone()
        };
        let tangents = buffer_with(
            ctx,
            &label("tangents"),
            bytemuck::cast_slice(&tangents_data),
            posed,
        )?;
        let indices = buffer_with(
            ctx,
            &label("indices"),
            bytemuck::cast_slice(&mesh.indices),
            wgpu::BufferUsages::INDEX,
        )?;
        let textures = super::material::GpuTextures::new(ctx, index, mesh, cache)?;
        Ok(GpuMesh {
            name: mesh.name.clone(),
            vertex_count: mesh.positions.len(),
            index_count: (mesh.indices.len() * 3) as u32,
            positions,
            normals,
            uvs,
            uvs1,
            tangents,
            indices,
            bounds: mesh.bounds(),
            texture_rows: super::shade::texture_rows(&mesh.textures),
            textures,
            masked: matches!(
                mesh.material.alpha_mode(),
                pemlight_core::scene::AlphaMode::Mask { .. }
            ),
            shadows: mesh.shadows,
            plane: flat_plane(&mesh.positions),
        })
    }

    /// Replaces the tangents (same vertex count), for the next frame.
    pub fn update_tangents(
        &mut self,
        queue: &wgpu::Queue,
        index: usize,
        tangents: &[glam::Vec4],
    ) -> Result<(), RenderError> {
        let bad = |reason: String| RenderError::Mesh {
            index,
            name: self.name.clone(),
            reason: format!("update_tangents: {reason}"),
        };
        if tangents.len() != self.vertex_count {
            return Err(bad(format!(
                "{} tangents, but the mesh has {} vertices",
                tangents.len(),
                self.vertex_count
            )));
        }
        if let Some(i) = tangents.iter().position(|t| !t.is_finite()) {
            return Err(bad(format!("tangent {i} is {} (not finite)", tangents[i])));
        }
        if self.vertex_count > 0 {
            queue.write_buffer(&self.tangents, 0, bytemuck::cast_slice(tangents));
        }
        Ok(())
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
