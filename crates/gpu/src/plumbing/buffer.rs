//! Labelled buffers, each created inside the context's error scopes, and arrays of uniform
//! structs at the device's dynamic-offset stride.

use crate::context::GpuContext;
use crate::error::GpuError;
use std::marker::PhantomData;
use std::num::NonZeroU64;

/// Smallest size of a uniform or storage buffer made here: wgpu refuses a binding of zero
/// bytes, so a buffer for no items still has one `vec4`.
pub const MIN_BINDING_BYTES: u64 = 16;

/// A buffer of exactly `size` bytes with exactly `usage`, labelled `label`, created inside
/// the context's error scopes (an allocation failure is [`GpuError::OutOfMemory`] naming
/// `label` and `size`).
pub fn buffer(
    ctx: &GpuContext,
    label: &str,
    size: u64,
    usage: wgpu::BufferUsages,
) -> Result<wgpu::Buffer, GpuError> {
    ctx.checked(label, size, || {
        ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    })
}

/// A uniform buffer of `size` bytes (at least [`MIN_BINDING_BYTES`]) written from the CPU.
pub fn uniform_buffer(ctx: &GpuContext, label: &str, size: u64) -> Result<wgpu::Buffer, GpuError> {
    let usage = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
    buffer(ctx, label, size.max(MIN_BINDING_BYTES), usage)
}

/// A storage buffer of `size` bytes (at least [`MIN_BINDING_BYTES`]) written from the CPU,
/// with the `extra` usages besides (`COPY_SRC` for one that is read back or copied from).
pub fn storage_buffer(
    ctx: &GpuContext,
    label: &str,
    size: u64,
    extra: wgpu::BufferUsages,
) -> Result<wgpu::Buffer, GpuError> {
    let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra;
    buffer(ctx, label, size.max(MIN_BINDING_BYTES), usage)
}

/// A buffer of `size` bytes the GPU copies into and the CPU maps for reading
/// ([`super::readback::map_read`]).
pub fn readback_buffer(ctx: &GpuContext, label: &str, size: u64) -> Result<wgpu::Buffer, GpuError> {
    let usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
    buffer(ctx, label, size, usage)
}

/// Bytes of a buffer made of `len` bytes of contents: a non-zero multiple of 4, as wgpu's
/// writes need.
pub fn contents_size(len: usize) -> u64 {
    (len as u64).max(4).div_ceil(4) * 4
}

/// A buffer holding `contents` (padded with zeros to [`contents_size`]) with
/// `usage | COPY_DST`, labelled `label` (vertex, index, uniform or storage data uploaded
/// once).
pub fn buffer_with(
    ctx: &GpuContext,
    label: &str,
    contents: &[u8],
    usage: wgpu::BufferUsages,
) -> Result<wgpu::Buffer, GpuError> {
    let size = contents_size(contents.len());
    let buffer = buffer(ctx, label, size, usage | wgpu::BufferUsages::COPY_DST)?;
    if !contents.is_empty() {
        let mut padded = contents.to_vec();
        padded.resize(size as usize, 0);
        ctx.queue.write_buffer(&buffer, 0, &padded);
    }
    Ok(buffer)
}

/// `size` rounded up to a multiple of `align` (a zero alignment counts as 1).
pub fn aligned_stride(size: u64, align: u64) -> u64 {
    let align = align.max(1);
    size.div_ceil(align) * align
}

/// `items` laid out `stride` bytes apart (zeros between them).
pub fn pack_at_stride<T: bytemuck::Pod>(items: &[T], stride: u64) -> Vec<u8> {
    let size = std::mem::size_of::<T>();
    let stride = stride as usize;
    debug_assert!(stride >= size, "stride {stride} below the item size {size}");
    let mut bytes = vec![0u8; items.len() * stride];
    for (i, item) in items.iter().enumerate() {
        bytes[i * stride..i * stride + size].copy_from_slice(bytemuck::bytes_of(item));
    }
    bytes
}

/// Room for `len` uniform structs `T` in one buffer, each at a multiple of the device's
/// `min_uniform_buffer_offset_alignment`: bound once with a dynamic offset per draw or
/// dispatch ([`UniformArray::offset`]), or one element per bind group
/// ([`UniformArray::element`]).
#[derive(Debug)]
pub struct UniformArray<T> {
    buffer: wgpu::Buffer,
    stride: u64,
    len: usize,
    _item: PhantomData<T>,
}

impl<T: bytemuck::Pod> UniformArray<T> {
    /// A buffer labelled `label` for `len` items (at least [`MIN_BINDING_BYTES`]).
    pub fn new(ctx: &GpuContext, label: &str, len: usize) -> Result<UniformArray<T>, GpuError> {
        let align = ctx.device.limits().min_uniform_buffer_offset_alignment as u64;
        let stride = aligned_stride(std::mem::size_of::<T>() as u64, align);
        let buffer = uniform_buffer(ctx, label, len as u64 * stride)?;
        Ok(UniformArray {
            buffer,
            stride,
            len,
            _item: PhantomData,
        })
    }

    /// Bytes from one item to the next.
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// Items the buffer holds.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The dynamic offset of item `i`.
    pub fn offset(&self, i: usize) -> u32 {
        (i as u64 * self.stride) as u32
    }

    /// Writes `items` from item 0 on (at most [`UniformArray::len`] of them).
    pub fn write(&self, queue: &wgpu::Queue, items: &[T]) {
        let items = &items[..items.len().min(self.len)];
        if !items.is_empty() {
            queue.write_buffer(&self.buffer, 0, &pack_at_stride(items, self.stride));
        }
    }

    /// The binding of one item at a dynamic offset (a `dynamic_uniform::<T>` entry).
    pub fn binding(&self) -> wgpu::BindingResource<'_> {
        self.element(0)
    }

    /// The binding of item `i` alone.
    pub fn element(&self, i: usize) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &self.buffer,
            offset: i as u64 * self.stride,
            size: NonZeroU64::new(std::mem::size_of::<T>() as u64),
        })
    }

    /// The buffer.
    pub fn buffer(&self) -> &wgpu::Buffer {
        &self.buffer
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_round_up_to_the_alignment() {
        assert_eq!(aligned_stride(32, 256), 256);
        assert_eq!(aligned_stride(256, 256), 256);
        assert_eq!(aligned_stride(257, 256), 512);
        assert_eq!(aligned_stride(48, 32), 64);
        assert_eq!(aligned_stride(16, 0), 16);
        assert_eq!(aligned_stride(0, 64), 0);
    }

    #[test]
    fn items_are_packed_at_the_stride() {
        let bytes = pack_at_stride(&[[1u32, 2], [3, 4], [5, 6]], 16);
        assert_eq!(bytes.len(), 48);
        let words: &[u32] = bytemuck::cast_slice(&bytes);
        assert_eq!(words, [1, 2, 0, 0, 3, 4, 0, 0, 5, 6, 0, 0]);
        assert!(pack_at_stride::<[u32; 2]>(&[], 16).is_empty());
    }

    #[test]
    fn contents_are_padded_to_whole_words() {
        assert_eq!(contents_size(0), 4);
        assert_eq!(contents_size(1), 4);
        assert_eq!(contents_size(12), 12);
        assert_eq!(contents_size(13), 16);
    }
}
