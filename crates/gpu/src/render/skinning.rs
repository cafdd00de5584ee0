//! Skinned and morphed meshes in the renderer: [`Renderer::add_skin`] uploads a mesh's
//! [`Deformer`] once, [`Renderer::pose_mesh`] poses it for the next frame on the GPU
//! ([`crate::skin`]), writing the vertex buffers the passes draw. The light views are
//! refitted to the pose's bounds by every frame, as for [`Renderer::update_mesh`].
//!
//! [`Renderer::add_scene_skins`] and [`Renderer::apply_motion`] are what a caller that plays
//! a scene's motion needs (`pemlight render --frames`, the viewer): the skins once, then each
//! frame the updates of [`pemlight_core::scene::Scene::pose`], optionally turned by a rotation
//! (the viewer turns its meshes into the environment's frame).

use super::{RenderError, Renderer};
use crate::context::GpuContext;
use crate::readback::read_buffer;
use crate::skin::{GpuSkin, SkinPipeline};
use glam::{Mat4, Quat, Vec3};
use pemlight_core::anim::{Deformer, Pose};
use pemlight_core::scene::{Aabb, MeshUpdate, Scene};

/// `pose` with every joint matrix left-multiplied by `rotation`: the same vertices turned by
/// it (the kernel computes `Σ wᵢ Mᵢ p`, so `R·Σ wᵢ Mᵢ p = Σ wᵢ (R Mᵢ) p`; normals follow the
/// cofactor of `R Mᵢ`, which is `R` times that of `Mᵢ` for a rotation), with the bounds those
/// of the turned box's corners.
pub fn rotate_pose(pose: &Pose, rotation: Quat) -> Pose {
    let r = Mat4::from_quat(rotation);
    let mut bounds = Aabb::EMPTY;
    if !pose.bounds.is_empty() {
        let (lo, hi) = (pose.bounds.min, pose.bounds.max);
        for c in 0..8 {
            let p = Vec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            );
            bounds.grow(rotation * p);
        }
    }
    Pose {
        joint_matrices: pose.joint_matrices.iter().map(|m| r * *m).collect(),
        morph_weights: pose.morph_weights.clone(),
        bounds,
    }
}

/// The renderer's skinning state: one pipeline, made with the first skin, and each mesh's
/// skin.
#[derive(Default)]
pub(crate) struct MeshSkins {
    pipeline: Option<SkinPipeline>,
    skins: Vec<Option<GpuSkin>>,
}

impl Renderer {
    /// Uploads `deformer` as the skin of mesh `index` (replacing one it had): its bind pose,
    /// joints, weights and morph displacements, and the bind-pose `tangents` of a mesh whose
    /// normal texture needs them. The mesh keeps what it shows until
    /// [`Renderer::pose_mesh`].
    ///
    /// Errors: [`RenderError::NoSuchMesh`]; [`RenderError::Mesh`] when the deformer's vertex
    /// count is not the mesh's; device errors.
    pub fn add_skin(
        &mut self,
        ctx: &GpuContext,
        index: usize,
        deformer: &Deformer,
        tangents: Option<&pemlight_core::scene::tangents::BindTangents>,
    ) -> Result<(), RenderError> {
        let meshes = self.meshes.len();
        let mesh = self
            .meshes
            .get(index)
            .ok_or(RenderError::NoSuchMesh { index, meshes })?;
        if deformer.positions.len() != mesh.vertex_count {
            return Err(RenderError::Mesh {
                index,
                name: mesh.name.clone(),
                reason: format!(
                    "add_skin: {} skinned vertices, but the mesh has {}",
                    deformer.positions.len(),
                    mesh.vertex_count
                ),
            });
        }
        if self.skins.pipeline.is_none() {
            self.skins.pipeline = Some(SkinPipeline::new(ctx)?);
        }
        let pipeline = self.skins.pipeline.as_ref().expect("made above");
        let skin = GpuSkin::new(
            ctx,
            pipeline,
            &format!("mesh {index}"),
            deformer,
            tangents,
            crate::skin::SkinOutputs {
                positions: &mesh.positions,
                normals: &mesh.normals,
                tangents: &mesh.tangents,
            },
        )?;
        if self.skins.skins.len() <= index {
            self.skins.skins.resize_with(index + 1, || None);
        }
        self.skins.skins[index] = Some(skin);
        Ok(())
    }

    /// Poses mesh `index` (which [`Renderer::add_skin`] gave a skin) in `pose` for the next
    /// frame: one compute dispatch writes its positions and normals; its bounds become the
    /// pose's (for the shadow fit). Nothing is read back.
    ///
    /// Errors: [`RenderError::NoSuchMesh`]; [`RenderError::Mesh`] for a mesh without a skin
    /// or a pose of other counts; device errors.
    pub fn pose_mesh(
        &mut self,
        ctx: &GpuContext,
        index: usize,
        pose: &Pose,
    ) -> Result<(), RenderError> {
        let meshes = self.meshes.len();
        let mesh = self
            .meshes
            .get_mut(index)
            .ok_or(RenderError::NoSuchMesh { index, meshes })?;
        let bad = |reason: String| RenderError::Mesh {
            index,
            name: mesh.name.clone(),
            reason: format!("pose_mesh: {reason}"),
        };
        let (Some(Some(skin)), Some(pipeline)) =
            (self.skins.skins.get(index), self.skins.pipeline.as_ref())
        else {
            return Err(bad("the mesh has no skin (Renderer::add_skin)".into()));
        };
        if pose.bounds.is_empty() || !(pose.bounds.min.is_finite() && pose.bounds.max.is_finite()) {
            return Err(bad(format!(
                "the pose's bounds {:?} are not finite",
                pose.bounds
            )));
        }
        skin.dispatch(ctx, pipeline, pose)
            .map_err(|e| bad(e.to_string()))?;
        mesh.bounds = pose.bounds;
        // A posed mesh is not assumed flat: the shadow fit treats it as a general caster.
        mesh.plane = None;
        Ok(())
    }

    /// Uploads the skin of every mesh of `scene` that a rig moves ([`Renderer::add_skin`]),
    /// so that [`Renderer::apply_motion`] can pose them. The renderer must have been made
    /// from `scene`.
    ///
    /// Errors: as [`Renderer::add_skin`], naming the mesh.
    pub fn add_scene_skins(&mut self, ctx: &GpuContext, scene: &Scene) -> Result<(), RenderError> {
        for s in &scene.motion.skinned {
            self.add_skin(ctx, s.mesh, &s.deformer, s.tangents.as_deref())?;
        }
        Ok(())
    }

    /// Applies one frame of motion ([`pemlight_core::scene::Scene::pose`]'s updates): a
    /// skinned mesh is posed on the GPU ([`Renderer::pose_mesh`], its skin uploaded by
    /// [`Renderer::add_scene_skins`]), a mesh with given vertices is uploaded
    /// ([`Renderer::update_mesh`]). Everything is first turned by `rotation` (the identity
    /// for the scene as it is): the joint matrices are left-multiplied by it
    /// ([`rotate_pose`]), given vertices and normals rotated on the CPU. The shadow maps are
    /// refitted to the new bounds by the next frame.
    ///
    /// Errors: as [`Renderer::pose_mesh`] and [`Renderer::update_mesh`].
    pub fn apply_motion(
        &mut self,
        ctx: &GpuContext,
        updates: &[MeshUpdate],
        rotation: Quat,
    ) -> Result<(), RenderError> {
        let turned = rotation != Quat::IDENTITY;
        for u in updates {
            match u {
                MeshUpdate::Skinned { mesh, pose } if turned => {
                    self.pose_mesh(ctx, *mesh, &rotate_pose(pose, rotation))?
                }
                MeshUpdate::Skinned { mesh, pose } => self.pose_mesh(ctx, *mesh, pose)?,
                MeshUpdate::Vertices {
                    mesh,
                    positions,
                    normals,
                    tangents,
                } if turned => {
                    let p: Vec<Vec3> = positions.iter().map(|&p| rotation * p).collect();
                    let n: Vec<Vec3> = normals.iter().map(|&n| rotation * n).collect();
                    self.update_mesh(*mesh, &p, &n)?;
                    if let Some(t) = tangents {
                        let t: Vec<glam::Vec4> = t
                            .iter()
                            .map(|t| (rotation * t.truncate()).extend(t.w))
                            .collect();
                        self.update_tangents(*mesh, &t)?;
                    }
                }
                MeshUpdate::Vertices {
                    mesh,
                    positions,
                    normals,
                    tangents,
                } => {
                    self.update_mesh(*mesh, positions, normals)?;
                    if let Some(t) = tangents {
                        self.update_tangents(*mesh, t)?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads mesh `index`'s positions and normals back from the device (tests: what the
    /// passes draw after [`Renderer::pose_mesh`] or [`Renderer::update_mesh`]).
    pub fn read_mesh_vertices(
        &self,
        ctx: &GpuContext,
        index: usize,
    ) -> Result<(Vec<Vec3>, Vec<Vec3>), RenderError> {
        let meshes = self.meshes.len();
        let mesh = self
            .meshes
            .get(index)
            .ok_or(RenderError::NoSuchMesh { index, meshes })?;
        let bytes = 12 * mesh.vertex_count as u64;
        let read = |b: &wgpu::Buffer, what: &str| -> Result<Vec<Vec3>, RenderError> {
            let raw = read_buffer(ctx, b, bytes.div_ceil(4) * 4, what)?;
            let f: Vec<f32> = bytemuck::pod_collect_to_vec(&raw);
            Ok(f.chunks_exact(3)
                .take(mesh.vertex_count)
                .map(|c| Vec3::new(c[0], c[1], c[2]))
                .collect())
        };
        Ok((
            read(&mesh.positions, &format!("mesh {index} positions"))?,
            read(&mesh.normals, &format!("mesh {index} normals"))?,
        ))
    }
}
