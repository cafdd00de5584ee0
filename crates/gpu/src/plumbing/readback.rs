//! Reading GPU buffers back to the CPU (for tests, reports and the CLI; never per frame).

use crate::context::GpuContext;
use crate::error::GpuError;
use std::sync::mpsc;

/// Maps `buffer` (usage `MAP_READ`) after all submitted work and returns a copy of its first
/// `size` bytes. `label` names the buffer in errors.
pub fn map_read(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    size: u64,
    label: &str,
) -> Result<Vec<u8>, GpuError> {
    let slice = buffer.slice(..size);
    let (tx, rx) = mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        // The receiver lives until after the poll below, so the send cannot fail.
        let _ = tx.send(r);
    });
    ctx.wait()?;
    let map_error = |message: String| GpuError::Map {
        what: label.to_string(),
        message,
    };
    rx.recv()
        .map_err(|e| map_error(e.to_string()))?
        .map_err(|e| map_error(e.to_string()))?;
    let bytes = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| map_error(e.to_string()))?;
        view.to_vec()
    };
    buffer.unmap();
    Ok(bytes)
}

/// Copies `size` bytes of `source` (usage `COPY_SRC`) into a fresh staging buffer and reads
/// them back. A rejected copy (wrong usage, out of range) is a [`GpuError::Wgpu`].
pub fn read_buffer(
    ctx: &GpuContext,
    source: &wgpu::Buffer,
    size: u64,
    label: &str,
) -> Result<Vec<u8>, GpuError> {
    let staging_label = format!("{label} staging");
    let staging = ctx.checked(&staging_label, size, || {
        ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(&staging_label),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    })?;
    let copy_label = format!("{label} read-back");
    ctx.checked(&copy_label, 0, || {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some(&copy_label),
            });
        encoder.copy_buffer_to_buffer(source, 0, &staging, 0, size);
        ctx.queue.submit([encoder.finish()]);
    })?;
    map_read(ctx, &staging, size, &staging_label)
}
