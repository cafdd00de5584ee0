//! The smoke test of a device: a per-element polynomial over a buffer, computed on the GPU
//! ([`run_smoke`]) and on the CPU ([`smoke_cpu`]), so that `pemlight info` and the tests can
//! check that compute shaders, storage buffers and uniforms work end to end.

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::plumbing::{
    buffer, buffer_with, compute_pipeline, pipeline_layout, shader_module, LayoutBuilder,
};
use crate::readback::read_buffer;

/// WGSL source of the smoke kernel.
pub const SMOKE_WGSL: &str = include_str!("smoke.wgsl");

/// Invocations per workgroup of `smoke_main` (the WGSL constant `WORKGROUP`).
pub const WORKGROUP: u32 = 64;

/// Uniform parameters of the smoke kernel; twin of the WGSL struct `SmokeParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SmokeParams {
    /// Number of elements to process.
    pub count: u32,
    /// Factor of the square term.
    pub scale: f32,
    /// Constant added to every element.
    pub offset: f32,
    /// Explicit padding to the WGSL struct size (16 bytes).
    pub _padding: u32,
}

/// The kernel's function, on the CPU: `(x²)·scale + offset + (i mod 7)`, evaluated in the
/// same order as the WGSL.
pub fn smoke_cpu(x: f32, i: u32, scale: f32, offset: f32) -> f32 {
    (x * x) * scale + offset + (i % 7) as f32
}

/// The smoke kernel's bind-group layout (group 0 of `smoke.wgsl`).
pub fn smoke_layout() -> LayoutBuilder {
    LayoutBuilder::new("smoke", wgpu::ShaderStages::COMPUTE)
        .uniform::<SmokeParams>()
        .storage()
        .storage_mut()
}

/// Runs the smoke kernel over `values` on the device and reads the result back.
///
/// Errors: [`GpuError::InvalidInput`] for an empty input or one longer than `u32::MAX`
/// elements or than the device's largest storage binding; wgpu and mapping errors otherwise.
pub fn run_smoke(
    ctx: &GpuContext,
    values: &[f32],
    scale: f32,
    offset: f32,
) -> Result<Vec<f32>, GpuError> {
    let bytes = std::mem::size_of_val(values) as u64;
    if values.is_empty() {
        return Err(GpuError::InvalidInput {
            parameter: "values",
            reason: "empty".into(),
        });
    }
    let max_binding = ctx
        .info
        .max_storage_buffer_binding_size
        .min(ctx.info.max_buffer_size);
    if values.len() > u32::MAX as usize || bytes > max_binding {
        return Err(GpuError::InvalidInput {
            parameter: "values",
            reason: format!(
                "{} values ({bytes} bytes) exceed the device's largest storage binding of {max_binding} bytes",
                values.len()
            ),
        });
    }
    let device = &ctx.device;
    let params = SmokeParams {
        count: values.len() as u32,
        scale,
        offset,
        _padding: 0,
    };
    let module = shader_module(ctx, "smoke shader", SMOKE_WGSL)?;
    let layout = smoke_layout().build::<3>(ctx)?;
    let pipeline = compute_pipeline(
        ctx,
        "smoke pipeline",
        &pipeline_layout(ctx, "smoke", &[layout.layout()])?,
        &module,
        "smoke_main",
        &[],
    )?;
    let params_buf = buffer_with(
        ctx,
        "smoke params",
        bytemuck::bytes_of(&params),
        wgpu::BufferUsages::UNIFORM,
    )?;
    let input = buffer_with(
        ctx,
        "smoke input",
        bytemuck::cast_slice(values),
        wgpu::BufferUsages::STORAGE,
    )?;
    let output = buffer(
        ctx,
        "smoke output",
        bytes,
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
    )?;
    let bind_group = layout.bind(
        ctx,
        "smoke bind group",
        [
            params_buf.as_entire_binding(),
            input.as_entire_binding(),
            output.as_entire_binding(),
        ],
    )?;
    let groups = (values.len() as u32)
        .div_ceil(WORKGROUP)
        .min(ctx.info.max_compute_workgroups_per_dimension);
    ctx.checked("smoke dispatch", 0, || {
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("smoke encoder"),
        });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("smoke pass"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(groups, 1, 1);
        }
        ctx.queue.submit([encoder.finish()]);
    })?;
    let out = read_buffer(ctx, &output, bytes, "smoke output")?;
    Ok(bytemuck::pod_collect_to_vec(&out))
}
