//! Large uploads that keep their memory: [`GpuContext::upload`] fills a host buffer (in
//! parallel, if the caller likes), copies it into a mapped staging buffer and submits the
//! copy into the destination; both buffers are kept for the next upload.
//!
//! Why not `Queue::write_buffer_with`: it allocates fresh staging memory for every call, and
//! its mapped view can be written by one thread only. On a machine where the first touch of
//! fresh memory costs a page fault per 4 KiB (a virtual machine, lavapipe), an upload of a
//! sparse PEM set of a few MiB after a rebuild that allocated and freed as much spent most of
//! its time in those faults (docs/decisions.md, "The sparse PEM upload"). Kept buffers are
//! touched once; later uploads of at most the same size reuse them. They hold the largest
//! upload's bytes twice (host and staging) for the context's lifetime.

use crate::context::GpuContext;
use crate::error::GpuError;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, PoisonError};

/// The staging buffer's map, after a copy from it was submitted.
const MAP_PENDING: u8 = 0;
/// Mapped for writing.
const MAP_READY: u8 = 1;
/// The map failed; the buffer is dropped and a new one made.
const MAP_FAILED: u8 = 2;

/// The buffers [`GpuContext::upload`] keeps between uploads.
#[derive(Default)]
pub(crate) struct Uploads {
    /// Host words the caller fills.
    host: Vec<u32>,
    /// The mapped staging buffer, if one was made.
    staging: Option<Staging>,
}

/// A `MAP_WRITE | COPY_SRC` buffer and the state of its map.
struct Staging {
    buffer: wgpu::Buffer,
    state: Arc<AtomicU8>,
}

impl GpuContext {
    /// Writes `size` bytes to the start of `dst` (which needs `COPY_DST`): `fill` gets a host
    /// slice of exactly `size / 4` 32-bit words (reused from the last upload, so with any
    /// contents) to write in full; their bytes in host order (little-endian, as the device
    /// reads them, on every host this project builds for) go to `dst` through a staging
    /// buffer kept from the last upload, the copy submitted (with any pending `write_buffer`
    /// calls) before this returns (module docs); for `size` 0 nothing is filled or submitted.
    /// `size` must be a multiple of [`wgpu::COPY_BUFFER_ALIGNMENT`].
    ///
    /// Errors name `what`: a size not a multiple of 4, [`GpuError::OutOfMemory`] for the
    /// staging buffer, a validation error of the copy, a lost device while waiting for the
    /// staging buffer's map.
    pub fn upload(
        &self,
        what: &str,
        dst: &wgpu::Buffer,
        size: u64,
        fill: impl FnOnce(&mut [u32]),
    ) -> Result<(), GpuError> {
        if !size.is_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT) {
            return Err(GpuError::InvalidInput {
                parameter: "size",
                reason: format!("{what}: {size} bytes is not a multiple of 4"),
            });
        }
        if size == 0 {
            return Ok(());
        }
        let mut uploads = self.uploads.lock().unwrap_or_else(PoisonError::into_inner);
        let uploads = &mut *uploads;
        uploads.host.resize((size / 4) as usize, 0);
        fill(&mut uploads.host);
        let staging = match uploads.staging.take() {
            Some(st) if st.buffer.size() >= size => match self.wait_for_map(&st)? {
                true => st,
                false => self.new_staging(what, size)?,
            },
            _ => self.new_staging(what, size)?,
        };
        {
            let mut view =
                staging
                    .buffer
                    .get_mapped_range_mut(..size)
                    .map_err(|e| GpuError::Wgpu {
                        what: format!("{what} staging"),
                        message: e.to_string(),
                    })?;
            view.slice(..)
                .copy_from_slice(bytemuck::cast_slice(&uploads.host));
        }
        staging.buffer.unmap();
        self.checked(what, size, || {
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(what) });
            encoder.copy_buffer_to_buffer(&staging.buffer, 0, dst, 0, size);
            self.queue.submit([encoder.finish()]);
        })?;
        staging.state.store(MAP_PENDING, Ordering::Release);
        let state = Arc::clone(&staging.state);
        staging
            .buffer
            .slice(..)
            .map_async(wgpu::MapMode::Write, move |result| {
                let s = if result.is_ok() {
                    MAP_READY
                } else {
                    MAP_FAILED
                };
                state.store(s, Ordering::Release);
            });
        uploads.staging = Some(staging);
        Ok(())
    }

    /// A staging buffer of `size` bytes, mapped.
    fn new_staging(&self, what: &str, size: u64) -> Result<Staging, GpuError> {
        let buffer = self.checked(what, size, || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{what} staging")),
                size,
                usage: wgpu::BufferUsages::MAP_WRITE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: true,
            })
        })?;
        Ok(Staging {
            buffer,
            state: Arc::new(AtomicU8::new(MAP_READY)),
        })
    }

    /// Waits until the map issued after the last copy from `staging` has completed: whether
    /// it is mapped (false: the map failed).
    fn wait_for_map(&self, staging: &Staging) -> Result<bool, GpuError> {
        loop {
            match staging.state.load(Ordering::Acquire) {
                MAP_READY => return Ok(true),
                MAP_FAILED => return Ok(false),
                _ => self.wait()?,
            }
        }
    }
}
