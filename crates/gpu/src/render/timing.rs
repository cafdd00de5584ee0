//! Per-pass GPU times of a frame.
//!
//! Where the device has `TIMESTAMP_QUERY`, each category of passes (shadow render, shadow
//! blur, depth pre-pass, shading) writes a timestamp at the beginning of its first pass and
//! at the end of its last one, all in one submission; the times are differences of those
//! timestamps times the queue's timestamp period ([`TimeSource::GpuTimestamp`]). Without
//! timestamps every category is submitted on its own and timed on the CPU from submit to the
//! end of the device's wait ([`TimeSource::WallClock`]), which includes submission overhead
//! and is labelled as such.

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::plumbing::{buffer, readback_buffer};
use crate::readback::map_read;
use serde::Serialize;

/// How a pass time was measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeSource {
    /// Difference of GPU timestamps at the pass boundaries.
    GpuTimestamp,
    /// CPU wall time from submitting the passes to the end of the wait for them.
    WallClock,
}

/// The time of one category of passes in one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PassTime {
    /// The category: `shadow render`, `shadow blur`, `depth pre-pass`, `shading`,
    /// `read-back`.
    pub name: String,
    /// Passes in the category this frame.
    pub passes: usize,
    /// Milliseconds.
    pub ms: f64,
    /// How it was measured.
    pub source: TimeSource,
}

/// Most categories a frame has (shadow render, shadow blur, pre-pass, shading).
pub(crate) const MAX_CATEGORIES: u32 = 4;

/// Timestamp queries for one frame's categories (absent without `TIMESTAMP_QUERY`).
pub(crate) struct Timestamps {
    query_set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    period_ns: f64,
}

impl Timestamps {
    /// The query set and its buffers, or `None` when the device has no timestamp queries.
    pub fn new(ctx: &GpuContext) -> Result<Option<Timestamps>, GpuError> {
        if !ctx
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            return Ok(None);
        }
        let count = 2 * MAX_CATEGORIES;
        let bytes = count as u64 * wgpu::QUERY_SIZE as u64;
        let query_set = ctx.checked("render timestamps", 0, || {
            ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("render timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count,
            })
        })?;
        let resolve = buffer(
            ctx,
            "render timestamp resolve",
            bytes,
            wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        )?;
        let read = readback_buffer(ctx, "render timestamp read-back", bytes)?;
        Ok(Some(Timestamps {
            query_set,
            resolve,
            read,
            period_ns: ctx.queue.get_timestamp_period() as f64,
        }))
    }

    /// The query set.
    pub fn query_set(&self) -> &wgpu::QuerySet {
        &self.query_set
    }

    /// Resolves the first `categories` pairs into the read-back buffer.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder, categories: u32) {
        let n = 2 * categories;
        encoder.resolve_query_set(&self.query_set, 0..n, &self.resolve, 0);
        encoder.copy_buffer_to_buffer(
            &self.resolve,
            0,
            &self.read,
            0,
            n as u64 * wgpu::QUERY_SIZE as u64,
        );
    }

    /// Reads the resolved pairs back: milliseconds per category.
    pub fn read_ms(&self, ctx: &GpuContext, categories: u32) -> Result<Vec<f64>, GpuError> {
        let n = 2 * categories as u64;
        if n == 0 {
            return Ok(Vec::new());
        }
        let bytes = map_read(
            ctx,
            &self.read,
            n * wgpu::QUERY_SIZE as u64,
            "render timestamp read-back",
        )?;
        let ticks: &[u64] = bytemuck::cast_slice(&bytes);
        Ok(ticks
            .chunks_exact(2)
            .map(|p| p[1].saturating_sub(p[0]) as f64 * self.period_ns * 1e-6)
            .collect())
    }
}

/// Timestamp writes of a pass that is the `first` and/or `last` of category `k`.
pub(crate) fn pass_writes(
    ts: Option<&Timestamps>,
    k: u32,
    first: bool,
    last: bool,
) -> Option<(&wgpu::QuerySet, Option<u32>, Option<u32>)> {
    let ts = ts?;
    if !first && !last {
        return None;
    }
    Some((
        ts.query_set(),
        first.then_some(2 * k),
        last.then_some(2 * k + 1),
    ))
}

/// Render-pass form of [`pass_writes`].
pub(crate) fn render_writes(
    ts: Option<&Timestamps>,
    k: u32,
    first: bool,
    last: bool,
) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
    pass_writes(ts, k, first, last).map(|(query_set, b, e)| wgpu::RenderPassTimestampWrites {
        query_set,
        beginning_of_pass_write_index: b,
        end_of_pass_write_index: e,
    })
}

/// Compute-pass form of [`pass_writes`].
pub(crate) fn compute_writes(
    ts: Option<&Timestamps>,
    k: u32,
    first: bool,
    last: bool,
) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
    pass_writes(ts, k, first, last).map(|(query_set, b, e)| wgpu::ComputePassTimestampWrites {
        query_set,
        beginning_of_pass_write_index: b,
        end_of_pass_write_index: e,
    })
}
