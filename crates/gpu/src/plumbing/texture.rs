//! Textures filled from the CPU and read back to it.
//!
//! Uploads go through `Queue::write_texture`, which takes tightly packed rows. A copy from a
//! texture into a buffer needs rows padded to `wgpu::COPY_BYTES_PER_ROW_ALIGNMENT` (256
//! bytes); [`TexelRows`] holds that arithmetic, and [`read_texture`] copies a region of any
//! level and layers of a texture, maps it ([`super::readback::map_read`]) and returns its
//! texels tightly packed again.

use super::buffer::readback_buffer;
use super::readback::map_read;
use crate::context::GpuContext;
use crate::error::GpuError;

/// Bytes of a buffer row of `row_bytes` texel bytes, padded to the copy alignment.
pub fn padded_row_bytes(row_bytes: u32) -> u32 {
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    row_bytes.div_ceil(align) * align
}

/// `[width, height, depth or layers]` as a wgpu extent.
fn extent([width, height, depth_or_array_layers]: [u32; 3]) -> wgpu::Extent3d {
    wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers,
    }
}

/// The rows of a copy of `width × height` texels of `texel_bytes` bytes, `layers` images one
/// after the other, between a texture and a buffer (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TexelRows {
    /// Texels per row.
    pub width: u32,
    /// Rows per image.
    pub height: u32,
    /// Images (array layers).
    pub layers: u32,
    /// Bytes per texel.
    pub texel_bytes: u32,
}

impl TexelRows {
    /// The rows of `width × height × layers` texels of `texel_bytes` bytes.
    pub fn new(width: u32, height: u32, layers: u32, texel_bytes: u32) -> TexelRows {
        TexelRows {
            width,
            height,
            layers,
            texel_bytes,
        }
    }

    /// Bytes of one row of texels.
    pub fn row_bytes(&self) -> u32 {
        self.width * self.texel_bytes
    }

    /// Bytes of one row in the buffer: [`TexelRows::row_bytes`] padded to the copy alignment.
    pub fn padded_row(&self) -> u32 {
        padded_row_bytes(self.row_bytes())
    }

    /// Bytes of the padded copy in the buffer.
    pub fn padded_bytes(&self) -> u64 {
        self.padded_row() as u64 * self.height as u64 * self.layers as u64
    }

    /// Bytes of the texels, tightly packed.
    pub fn tight_bytes(&self) -> u64 {
        self.row_bytes() as u64 * self.height as u64 * self.layers as u64
    }

    /// The buffer layout of the padded copy.
    pub fn buffer_layout(&self) -> wgpu::TexelCopyBufferLayout {
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(self.padded_row()),
            rows_per_image: Some(self.height),
        }
    }

    /// The texels of a padded copy (`bytes`, at least [`TexelRows::padded_bytes`] long),
    /// tightly packed: rows of [`TexelRows::row_bytes`], image after image.
    pub fn unpad(&self, bytes: &[u8]) -> Vec<u8> {
        let (row, padded) = (self.row_bytes() as usize, self.padded_row() as usize);
        let rows = self.height as usize * self.layers as usize;
        let mut out = Vec::with_capacity(row * rows);
        for r in 0..rows {
            out.extend_from_slice(&bytes[r * padded..r * padded + row]);
        }
        out
    }
}

/// A box of texels of one MIP level of a texture: `size = [width, height, layers]` from
/// `origin = [x, y, first layer]`, of one aspect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextureRegion {
    /// The MIP level.
    pub mip_level: u32,
    /// Texel x, y and first array layer.
    pub origin: [u32; 3],
    /// Width, height and layers.
    pub size: [u32; 3],
    /// The aspect copied (`DepthOnly` for a depth format).
    pub aspect: wgpu::TextureAspect,
}

impl TextureRegion {
    /// All texels and layers of level `mip_level` of `texture`, aspect `All`.
    pub fn level(texture: &wgpu::Texture, mip_level: u32) -> TextureRegion {
        let size = texture
            .size()
            .mip_level_size(mip_level, texture.dimension());
        TextureRegion {
            mip_level,
            origin: [0; 3],
            size: [size.width, size.height, size.depth_or_array_layers],
            aspect: wgpu::TextureAspect::All,
        }
    }

    /// The `width × height` texels at `[x, y]` of layer `layer` of level 0, aspect `All`.
    pub fn rect(origin: [u32; 2], layer: u32, width: u32, height: u32) -> TextureRegion {
        TextureRegion {
            mip_level: 0,
            origin: [origin[0], origin[1], layer],
            size: [width, height, 1],
            aspect: wgpu::TextureAspect::All,
        }
    }

    /// The same region of `aspect`.
    pub fn with_aspect(self, aspect: wgpu::TextureAspect) -> TextureRegion {
        TextureRegion { aspect, ..self }
    }

    /// The rows of this region of `texture` in a buffer.
    ///
    /// Errors: [`GpuError::InvalidInput`] (`texture`) for a format without a copyable texel
    /// size in this aspect (compressed, or a combined depth-stencil `All`).
    pub fn rows(&self, texture: &wgpu::Texture) -> Result<TexelRows, GpuError> {
        let format = texture.format();
        let texel = format
            .block_copy_size(Some(self.aspect))
            .filter(|_| format.block_dimensions() == (1, 1))
            .ok_or_else(|| GpuError::InvalidInput {
                parameter: "texture",
                reason: format!("{format:?} ({:?}) has no texel size to copy", self.aspect),
            })?;
        let [w, h, layers] = self.size;
        Ok(TexelRows::new(w, h, layers, texel))
    }

    fn copy_info<'a>(&self, texture: &'a wgpu::Texture) -> wgpu::TexelCopyTextureInfo<'a> {
        let [x, y, z] = self.origin;
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: self.mip_level,
            origin: wgpu::Origin3d { x, y, z },
            aspect: self.aspect,
        }
    }

    fn extent(&self) -> wgpu::Extent3d {
        extent(self.size)
    }
}

/// Records the copy of `region` of `texture` into `buffer` (usage `COPY_DST`, at least
/// `rows.padded_bytes()` long) in rows padded as `rows` ([`TextureRegion::rows`]) says.
pub fn encode_read(
    encoder: &mut wgpu::CommandEncoder,
    texture: &wgpu::Texture,
    region: &TextureRegion,
    rows: &TexelRows,
    buffer: &wgpu::Buffer,
) {
    encoder.copy_texture_to_buffer(
        region.copy_info(texture),
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: rows.buffer_layout(),
        },
        region.extent(),
    );
}

/// Reads `region` of `texture` (usage `COPY_SRC`) back: its texels tightly packed, row after
/// row from the top, layer after layer. `label` names the staging buffer and the copy.
///
/// Errors: those of [`TextureRegion::rows`]; [`GpuError::Wgpu`] for a copy wgpu refuses
/// (a region beyond the level, a depth region that is not the whole subresource); device and
/// mapping errors.
pub fn read_texture(
    ctx: &GpuContext,
    texture: &wgpu::Texture,
    region: &TextureRegion,
    label: &str,
) -> Result<Vec<u8>, GpuError> {
    let rows = region.rows(texture)?;
    let buffer = readback_buffer(ctx, label, rows.padded_bytes())?;
    let copy = format!("{label} copy");
    ctx.checked(&copy, 0, || {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(&copy) });
        encode_read(&mut encoder, texture, region, &rows, &buffer);
        ctx.queue.submit([encoder.finish()]);
    })?;
    let bytes = map_read(ctx, &buffer, rows.padded_bytes(), label)?;
    Ok(rows.unpad(&bytes))
}

/// What a 2-D texture is: its format, size, levels, samples and usages ([`texture`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextureSpec {
    /// Texel format.
    pub format: wgpu::TextureFormat,
    /// Width, height and array layers of level 0.
    pub size: [u32; 3],
    /// MIP levels.
    pub mip_levels: u32,
    /// Samples per texel.
    pub samples: u32,
    /// Usages.
    pub usage: wgpu::TextureUsages,
}

impl TextureSpec {
    /// One level and one sample of `size = [width, height, layers]` texels of `format`.
    pub fn new(
        format: wgpu::TextureFormat,
        size: [u32; 3],
        usage: wgpu::TextureUsages,
    ) -> TextureSpec {
        TextureSpec {
            format,
            size,
            mip_levels: 1,
            samples: 1,
            usage,
        }
    }

    /// The same with `levels` MIP levels.
    pub fn mips(self, levels: u32) -> TextureSpec {
        TextureSpec {
            mip_levels: levels,
            ..self
        }
    }

    /// The same with `samples` samples per texel.
    pub fn multisampled(self, samples: u32) -> TextureSpec {
        TextureSpec { samples, ..self }
    }

    fn extent(&self) -> wgpu::Extent3d {
        extent(self.size)
    }

    /// Bytes of every level, layer and sample (4 a texel for a format without a copy size).
    pub fn bytes(&self) -> u64 {
        let texel = self.format.block_copy_size(None).unwrap_or(4) as u64;
        let extent = self.extent();
        (0..self.mip_levels)
            .map(|l| {
                let e = extent.mip_level_size(l, wgpu::TextureDimension::D2);
                e.width as u64 * e.height as u64 * e.depth_or_array_layers as u64
            })
            .sum::<u64>()
            * self.samples as u64
            * texel
    }

    fn descriptor<'a>(&self, label: &'a str) -> wgpu::TextureDescriptor<'a> {
        wgpu::TextureDescriptor {
            label: Some(label),
            size: self.extent(),
            mip_level_count: self.mip_levels,
            sample_count: self.samples,
            dimension: wgpu::TextureDimension::D2,
            format: self.format,
            usage: self.usage,
            view_formats: &[],
        }
    }
}

/// The texture `spec` labelled `label`, created inside the context's error scopes (an
/// allocation failure is [`GpuError::OutOfMemory`] naming it and [`TextureSpec::bytes`]).
pub fn texture(
    ctx: &GpuContext,
    label: &str,
    spec: &TextureSpec,
) -> Result<wgpu::Texture, GpuError> {
    ctx.checked(label, spec.bytes(), || {
        ctx.device.create_texture(&spec.descriptor(label))
    })
}

/// A 2-D texture of `format` and `size = [width, height, layers]` with one MIP level per
/// entry of `levels` (each the level's texels tightly packed, rows from the top, layer after
/// layer), usage `usage | COPY_DST`, labelled `label`, created and filled inside the
/// context's error scopes. Every texture the renderer fills from the CPU is made here.
///
/// Errors: [`GpuError::InvalidInput`] (`texels`) where a level's length is not its size,
/// or for a format without a texel size; [`GpuError::OutOfMemory`], [`GpuError::Wgpu`].
pub fn upload_texture(
    ctx: &GpuContext,
    label: &str,
    format: wgpu::TextureFormat,
    size: [u32; 3],
    levels: &[&[u8]],
    usage: wgpu::TextureUsages,
) -> Result<wgpu::Texture, GpuError> {
    let texel = format
        .block_copy_size(None)
        .filter(|_| format.block_dimensions() == (1, 1))
        .ok_or_else(|| GpuError::InvalidInput {
            parameter: "texels",
            reason: format!("{format:?} has no texel size to upload"),
        })?;
    let [width, height, layers] = size;
    let extent = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: layers,
    };
    let mut rows = Vec::with_capacity(levels.len());
    for (l, texels) in levels.iter().enumerate() {
        let level = extent.mip_level_size(l as u32, wgpu::TextureDimension::D2);
        let r = TexelRows::new(level.width, level.height, layers, texel);
        if texels.len() as u64 != r.tight_bytes() {
            return Err(GpuError::InvalidInput {
                parameter: "texels",
                reason: format!(
                    "{label}: level {l} has {} bytes, but {}x{}x{layers} texels of {texel} \
                     bytes take {}",
                    texels.len(),
                    level.width,
                    level.height,
                    r.tight_bytes()
                ),
            });
        }
        rows.push((level, r));
    }
    let bytes: u64 = levels.iter().map(|t| t.len() as u64).sum();
    let spec = TextureSpec::new(format, size, usage | wgpu::TextureUsages::COPY_DST)
        .mips(levels.len() as u32);
    ctx.checked(label, bytes, || {
        let texture = ctx.device.create_texture(&spec.descriptor(label));
        for (l, (texels, (level, r))) in levels.iter().zip(&rows).enumerate() {
            ctx.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: l as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                texels,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(r.row_bytes()),
                    rows_per_image: Some(level.height),
                },
                *level,
            );
        }
        texture
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes count every level, layer and sample.
    #[test]
    fn spec_bytes_count_levels_layers_and_samples() {
        let usage = wgpu::TextureUsages::TEXTURE_BINDING;
        let f32x4 = wgpu::TextureFormat::Rgba32Float;
        assert_eq!(
            TextureSpec::new(f32x4, [4, 2, 3], usage).bytes(),
            4 * 2 * 3 * 16
        );
        // 8², 4², 2², 1² texels of 6 layers.
        let mips = TextureSpec::new(f32x4, [8, 8, 6], usage).mips(4);
        assert_eq!(mips.bytes(), (64 + 16 + 4 + 1) * 6 * 16);
        let depth = TextureSpec::new(wgpu::TextureFormat::Depth32Float, [10, 10, 1], usage);
        assert_eq!(depth.multisampled(4).bytes(), 10 * 10 * 4 * 4);
    }

    #[test]
    fn rows_are_padded_to_the_copy_alignment() {
        assert_eq!(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT, 256);
        assert_eq!(padded_row_bytes(0), 0);
        assert_eq!(padded_row_bytes(1), 256);
        assert_eq!(padded_row_bytes(256), 256);
        assert_eq!(padded_row_bytes(257), 512);
        // 20 Rg16Float texels (80 bytes) in 3 layers of 5 rows.
        let rows = TexelRows::new(20, 5, 3, 4);
        assert_eq!(rows.row_bytes(), 80);
        assert_eq!(rows.padded_row(), 256);
        assert_eq!(rows.padded_bytes(), 256 * 15);
        assert_eq!(rows.tight_bytes(), 80 * 15);
        assert_eq!(rows.buffer_layout().bytes_per_row, Some(256));
        assert_eq!(rows.buffer_layout().rows_per_image, Some(5));
    }

    /// Unpadding keeps each row's texels, in order, and drops the padding after them.
    #[test]
    fn unpad_drops_the_padding_of_every_row() {
        let rows = TexelRows::new(3, 2, 2, 2);
        let padded_row = rows.padded_row() as usize;
        let mut bytes = vec![0xEEu8; rows.padded_bytes() as usize];
        for r in 0..4 {
            for b in 0..6 {
                bytes[r * padded_row + b] = (10 * r + b) as u8;
            }
        }
        let tight = rows.unpad(&bytes);
        let expected: Vec<u8> = (0..4)
            .flat_map(|r| (0..6).map(move |b| (10 * r + b) as u8))
            .collect();
        assert_eq!(tight, expected);
    }
}
