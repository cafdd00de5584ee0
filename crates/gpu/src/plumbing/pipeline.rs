//! Shader modules, pipeline layouts and compute pipelines, each labelled and created inside
//! the context's error scopes. Render pipelines differ too much between passes to share
//! more than their layout.

use crate::context::GpuContext;
use crate::error::GpuError;

/// The WGSL module `wgsl` labelled `label`; a shader wgpu rejects is a [`GpuError::Wgpu`]
/// naming it.
pub fn shader_module(
    ctx: &GpuContext,
    label: &str,
    wgsl: &str,
) -> Result<wgpu::ShaderModule, GpuError> {
    ctx.checked(label, 0, || {
        ctx.device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(wgsl.into()),
            })
    })
}

/// The pipeline layout whose group `i` is `groups[i]`, labelled "`label` pipeline layout".
pub fn pipeline_layout(
    ctx: &GpuContext,
    label: &str,
    groups: &[&wgpu::BindGroupLayout],
) -> Result<wgpu::PipelineLayout, GpuError> {
    let label = format!("{label} pipeline layout");
    let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().copied().map(Some).collect();
    ctx.checked(&label, 0, || {
        ctx.device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(&label),
                bind_group_layouts: &groups,
                immediate_size: 0,
            })
    })
}

/// The compute pipeline running `entry` of `module` with `layout` and the
/// pipeline-overridable `constants`, labelled `label`.
pub fn compute_pipeline(
    ctx: &GpuContext,
    label: &str,
    layout: &wgpu::PipelineLayout,
    module: &wgpu::ShaderModule,
    entry: &str,
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline, GpuError> {
    ctx.checked(label, 0, || {
        ctx.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                cache: None,
            })
    })
}
