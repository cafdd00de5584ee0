//! GPU skinning: morph targets and linear-blend skinning with four joints per vertex, one
//! compute invocation per vertex (`skin.wgsl`), writing posed positions and normals straight
//! into a mesh's vertex buffers. The CPU twin is [`pemlight_core::anim::skin_vertices`], with
//! the same order of operations (parity: `crates/gpu/tests/skin_parity.rs`).
//!
//! What is uploaded once per mesh ([`GpuSkin::new`]): the bind-pose vertices with their
//! joints and weights ([`SkinVertex`]) and the morph displacements. What changes per frame
//! ([`GpuSkin::dispatch`]): the joint matrices and the morph weights of a
//! [`pemlight_core::anim::Pose`], a few hundred bytes, written with `Queue::write_buffer`
//! and followed by one dispatch. Nothing is read back.

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::plumbing::{
    buffer, buffer_with, compute_pipeline, pipeline_layout, shader_module, BindLayout,
    LayoutBuilder,
};
use crate::readback::read_buffer;
use glam::Vec3;
use pemlight_core::anim::{Deformer, Pose};
use pemlight_core::scene::tangents::BindTangents;

/// WGSL source of the skinning kernel.
pub const SKIN_WGSL: &str = include_str!("skin.wgsl");

/// Invocations per workgroup of `skin_main` (the WGSL constant `WORKGROUP`).
pub const WORKGROUP: u32 = 64;

/// Uniform parameters of the kernel; twin of the WGSL struct `SkinParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkinParams {
    /// Vertices to pose (one invocation each).
    pub vertex_count: u32,
    /// Morph targets (0: none; the displacement buffer then holds one unused element).
    pub target_count: u32,
    /// Joint matrices bound (at least 1); joint indices are clamped below it.
    pub joint_count: u32,
    /// Explicit padding to the WGSL struct size (16 bytes).
    pub _pad0: u32,
}

/// One bind-pose vertex as the kernel reads it; twin of the WGSL struct `SkinVertex`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkinVertex {
    /// Bind-pose position in the mesh's own space, metres.
    pub position: [f32; 3],
    /// Padding: a WGSL `vec3<f32>` is aligned to 16 bytes.
    pub _pad0: u32,
    /// Bind-pose unit normal in the mesh's own space.
    pub normal: [f32; 3],
    /// Padding to the next 16-byte member.
    pub _pad1: u32,
    /// Four joint indices into the pose's joint matrices (unused slots: 0).
    pub joints: [u32; 4],
    /// Four weights, non-negative, summing to 1.
    pub weights: [f32; 4],
    /// Bind-pose tangent (xyz) and handedness (w); zero for a mesh without tangents.
    pub tangent: [f32; 4],
}

/// The compute pipeline and its bind group layout, made once per device user (the
/// renderer keeps one for all its skinned meshes).
pub struct SkinPipeline {
    /// The layout of every mesh's bind group.
    layout: BindLayout<8>,
    pipeline: wgpu::ComputePipeline,
}

/// The skinning kernel's bind-group layout (group 0 of `skin.wgsl`).
pub fn skin_layout() -> LayoutBuilder {
    LayoutBuilder::new("skin", wgpu::ShaderStages::COMPUTE)
        .uniform::<SkinParams>()
        .storage()
        .storage()
        .storage()
        .storage()
        .storage_mut()
        .storage_mut()
        .storage_mut()
}

impl SkinPipeline {
    /// Compiles `skin.wgsl` and makes the pipeline.
    pub fn new(ctx: &GpuContext) -> Result<SkinPipeline, GpuError> {
        let module = shader_module(ctx, "skin shader", SKIN_WGSL)?;
        let layout = skin_layout().build::<8>(ctx)?;
        let pipeline = compute_pipeline(
            ctx,
            "skin pipeline",
            &pipeline_layout(ctx, "skin", &[layout.layout()])?,
            &module,
            "skin_main",
            &[],
        )?;
        Ok(SkinPipeline { layout, pipeline })
    }
}

/// One mesh's skinning data on the device, bound to the two vertex buffers it writes.
pub struct GpuSkin {
    label: String,
    params: SkinParams,
    joints: wgpu::Buffer,
    morph_weights: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    groups: u32,
    bytes: u64,
}

impl std::fmt::Debug for GpuSkin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuSkin")
            .field("label", &self.label)
            .field("params", &self.params)
            .finish_non_exhaustive()
    }
}

/// The kernel's per-vertex input of `deformer` with its bind-pose `tangents` (zero where
/// there are none).
pub fn skin_vertices_of(deformer: &Deformer, tangents: Option<&BindTangents>) -> Vec<SkinVertex> {
    (0..deformer.positions.len())
        .map(|v| SkinVertex {
            position: deformer.positions[v].to_array(),
            _pad0: 0,
            normal: deformer.normals[v].to_array(),
            _pad1: 0,
            joints: deformer.joints[v],
            weights: deformer.weights[v],
            tangent: tangents
                .and_then(|t| t.tangents.get(v))
                .map_or([0.0; 4], |t| t.to_array()),
        })
        .collect()
}

/// The morph displacements as the kernel reads them: per target, per vertex, `(Δp, 0)`,
/// `(Δn, 0)` and `(Δt, 0)` (zeros for a target without normal or tangent displacements);
/// one zero element when there are no targets (a binding cannot be empty).
pub fn morph_deltas_of(deformer: &Deformer, tangents: Option<&BindTangents>) -> Vec<[f32; 4]> {
    let n = deformer.positions.len();
    let mut out = Vec::with_capacity(deformer.targets.len() * n * 3);
    for (k, t) in deformer.targets.iter().enumerate() {
        let dt = tangents.and_then(|b| b.targets.get(k));
        for v in 0..n {
            let p = t.positions[v];
            let d = t.normals.get(v).copied().unwrap_or(Vec3::ZERO);
            let e = dt.and_then(|d| d.get(v)).copied().unwrap_or(Vec3::ZERO);
            out.push([p.x, p.y, p.z, 0.0]);
            out.push([d.x, d.y, d.z, 0.0]);
            out.push([e.x, e.y, e.z, 0.0]);
        }
    }
    if out.is_empty() {
        out.push([0.0; 4]);
    }
    out
}

/// The vertex buffers a skin writes: tightly packed `vec3<f32>` positions and normals and
/// `vec4<f32>` tangents, one per vertex, usage `STORAGE`.
#[derive(Clone, Copy, Debug)]
pub struct SkinOutputs<'a> {
    /// Posed positions.
    pub positions: &'a wgpu::Buffer,
    /// Posed unit normals.
    pub normals: &'a wgpu::Buffer,
    /// Posed tangents (zero where the mesh has none).
    pub tangents: &'a wgpu::Buffer,
}

impl GpuSkin {
    /// Uploads `deformer` with its bind-pose `tangents` and binds it to `out` (positions and
    /// normals of at least `12 · vertices` bytes each, tangents of at least `16 · vertices`).
    /// `label` names every object.
    ///
    /// Errors: [`GpuError::InvalidInput`] for no vertices, more vertices than one dispatch
    /// row reaches (`WORKGROUP · max_compute_workgroups_per_dimension`) or data beyond the
    /// device's largest storage binding, or output buffers that are too small; device errors.
    pub fn new(
        ctx: &GpuContext,
        pipeline: &SkinPipeline,
        label: &str,
        deformer: &Deformer,
        tangents: Option<&BindTangents>,
        out: SkinOutputs<'_>,
    ) -> Result<GpuSkin, GpuError> {
        let SkinOutputs {
            positions,
            normals,
            tangents: out_tangents,
        } = out;
        let n = deformer.positions.len();
        let invalid = |reason: String| GpuError::InvalidInput {
            parameter: "skin",
            reason: format!("{label}: {reason}"),
        };
        let max_groups = ctx.info.max_compute_workgroups_per_dimension as u64;
        if n == 0 || n as u64 > WORKGROUP as u64 * max_groups {
            return Err(invalid(format!(
                "{n} vertices; one dispatch poses 1 to {} vertices",
                WORKGROUP as u64 * max_groups
            )));
        }
        let out_bytes = 12 * n as u64;
        if positions.size() < out_bytes
            || normals.size() < out_bytes
            || out_tangents.size() < 16 * n as u64
        {
            return Err(invalid(format!(
                "output buffers of {}, {} and {} bytes for {n} vertices ({out_bytes}, \
                 {out_bytes} and {} bytes needed)",
                positions.size(),
                normals.size(),
                out_tangents.size(),
                16 * n as u64
            )));
        }
        let vertices = skin_vertices_of(deformer, tangents);
        let deltas = morph_deltas_of(deformer, tangents);
        let joint_count = deformer.joint_nodes.len().max(1);
        let max_binding = ctx
            .info
            .max_storage_buffer_binding_size
            .min(ctx.info.max_buffer_size);
        let sizes = [
            std::mem::size_of_val(vertices.as_slice()) as u64,
            std::mem::size_of_val(deltas.as_slice()) as u64,
            64 * joint_count as u64,
        ];
        if let Some(s) = sizes.iter().find(|&&s| s > max_binding) {
            return Err(invalid(format!(
                "{s} bytes of skinning data, beyond the device's largest storage binding of \
                 {max_binding} bytes"
            )));
        }
        let params = SkinParams {
            vertex_count: n as u32,
            target_count: deformer.targets.len() as u32,
            joint_count: joint_count as u32,
            _pad0: 0,
        };
        let bytes = sizes.iter().sum::<u64>() + 16 + 4 * params.target_count.max(1) as u64;
        let upload = |what: &str, contents: &[u8], usage| {
            buffer_with(ctx, &format!("{label} skin {what}"), contents, usage)
        };
        let storage = wgpu::BufferUsages::STORAGE;
        let params_buf = upload(
            "params",
            bytemuck::bytes_of(&params),
            wgpu::BufferUsages::UNIFORM,
        )?;
        let vertex_buf = upload(
            "bind-pose vertices",
            bytemuck::cast_slice(&vertices),
            storage,
        )?;
        let delta_buf = upload(
            "morph displacements",
            bytemuck::cast_slice(&deltas),
            storage,
        )?;
        // Joint matrices and morph weights are rewritten for every pose.
        let joints = upload(
            "joint matrices",
            bytemuck::cast_slice(&vec![glam::Mat4::IDENTITY; joint_count]),
            storage,
        )?;
        let morph_weights = upload(
            "morph weights",
            bytemuck::cast_slice(&vec![0f32; params.target_count.max(1) as usize]),
            storage,
        )?;
        let output = |buffer, bytes| {
            wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer,
                offset: 0,
                size: wgpu::BufferSize::new(bytes),
            })
        };
        let bind_group = pipeline.layout.bind(
            ctx,
            &format!("{label} skin bind group"),
            [
                params_buf.as_entire_binding(),
                vertex_buf.as_entire_binding(),
                delta_buf.as_entire_binding(),
                joints.as_entire_binding(),
                morph_weights.as_entire_binding(),
                output(positions, out_bytes),
                output(normals, out_bytes),
                output(out_tangents, 16 * n as u64),
            ],
        )?;
        Ok(GpuSkin {
            label: label.to_string(),
            params,
            joints,
            morph_weights,
            bind_group,
            groups: (n as u32).div_ceil(WORKGROUP),
            bytes,
        })
    }

    /// Vertices it poses.
    pub fn vertex_count(&self) -> usize {
        self.params.vertex_count as usize
    }

    /// Bytes it holds on the device (not counting the vertex buffers it writes).
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Writes `pose`'s joint matrices and morph weights and records the dispatch into
    /// `encoder`. `Err` when the pose's counts are not the mesh's or a value is not finite.
    pub fn encode(
        &self,
        queue: &wgpu::Queue,
        pipeline: &SkinPipeline,
        encoder: &mut wgpu::CommandEncoder,
        pose: &Pose,
    ) -> Result<(), GpuError> {
        let invalid = |reason: String| GpuError::InvalidInput {
            parameter: "pose",
            reason: format!("{}: {reason}", self.label),
        };
        let joints = pose.joint_matrices.len();
        if joints != self.params.joint_count as usize
            || pose.morph_weights.len() != self.params.target_count as usize
        {
            return Err(invalid(format!(
                "{joints} joint matrices and {} morph weights, but the mesh has {} joints and \
                 {} morph targets",
                pose.morph_weights.len(),
                self.params.joint_count,
                self.params.target_count
            )));
        }
        if pose.joint_matrices.iter().any(|m| !m.is_finite())
            || pose.morph_weights.iter().any(|w| !w.is_finite())
        {
            return Err(invalid(
                "a joint matrix or morph weight is not finite".into(),
            ));
        }
        queue.write_buffer(&self.joints, 0, bytemuck::cast_slice(&pose.joint_matrices));
        if !pose.morph_weights.is_empty() {
            queue.write_buffer(
                &self.morph_weights,
                0,
                bytemuck::cast_slice(&pose.morph_weights),
            );
        }
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(&format!("{} skin pass", self.label)),
            timestamp_writes: None,
        });
        pass.set_pipeline(&pipeline.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.dispatch_workgroups(self.groups, 1, 1);
        Ok(())
    }

    /// [`GpuSkin::encode`] into a command buffer of its own, submitted at once: the
    /// vertex buffers hold the pose for every later submission.
    pub fn dispatch(
        &self,
        ctx: &GpuContext,
        pipeline: &SkinPipeline,
        pose: &Pose,
    ) -> Result<(), GpuError> {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some(&format!("{} skin encoder", self.label)),
            });
        self.encode(&ctx.queue, pipeline, &mut encoder, pose)?;
        ctx.checked(&format!("{} skin dispatch", self.label), 0, || {
            ctx.queue.submit([encoder.finish()]);
        })
    }
}

/// What [`skin_on_gpu`] reads back: posed positions, normals and tangents.
pub type Posed = (Vec<Vec3>, Vec<Vec3>, Vec<glam::Vec4>);

/// Poses `deformer` (with its bind-pose `tangents`) in `pose` on the device into buffers of
/// its own and reads the positions, normals and tangents back (tests, benchmarks; the
/// renderer writes its vertex buffers instead, `Renderer::pose_mesh`).
pub fn skin_on_gpu(
    ctx: &GpuContext,
    deformer: &Deformer,
    tangents: Option<&BindTangents>,
    pose: &Pose,
) -> Result<Posed, GpuError> {
    let pipeline = SkinPipeline::new(ctx)?;
    let n = deformer.positions.len().max(1) as u64;
    let make = |what: &str, bytes: u64| {
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        buffer(ctx, what, bytes.div_ceil(4) * 4, usage)
    };
    let positions = make("skinned positions", 12 * n)?;
    let normals = make("skinned normals", 12 * n)?;
    let out_tangents = make("skinned tangents", 16 * n)?;
    let skin = GpuSkin::new(
        ctx,
        &pipeline,
        "skin_on_gpu",
        deformer,
        tangents,
        SkinOutputs {
            positions: &positions,
            normals: &normals,
            tangents: &out_tangents,
        },
    )?;
    skin.dispatch(ctx, &pipeline, pose)?;
    let read = |buffer: &wgpu::Buffer, what: &str| -> Result<Vec<Vec3>, GpuError> {
        let raw = read_buffer(ctx, buffer, 12 * n, what)?;
        let floats: Vec<f32> = bytemuck::pod_collect_to_vec(&raw);
        Ok(floats
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect())
    };
    let raw = read_buffer(ctx, &out_tangents, 16 * n, "skinned tangents")?;
    let floats: Vec<f32> = bytemuck::pod_collect_to_vec(&raw);
    Ok((
        read(&positions, "skinned positions")?,
        read(&normals, "skinned normals")?,
        floats
            .chunks_exact(4)
            .map(|c| glam::Vec4::new(c[0], c[1], c[2], c[3]))
            .collect(),
    ))
}
