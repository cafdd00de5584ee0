//! Sparse PEM sets on the GPU: the pages of [`pemlight_core::pem::SparsePems`] (every PEM
//! stored only where it can be non-zero) in two storage buffers, read by the manual
//! trilinear lookup of `sparse_lookup.wgsl` (CPU twin [`SparsePems::sample`], which equals
//! the dense pyramid's lookup bit for bit).
//!
//! # Why buffers, not an array texture
//!
//! The lookup must read zero outside a PEM's pages and fold its bilinear footprint across
//! cube edges onto pages of other faces, so hardware filtering cannot do it; a manual lookup
//! reads texels by index, and a buffer holds the pages back to back with no packing slack
//! and no limit from texture array layers. The set's size is that of its pages: about one
//! environment at the fine levels plus a few dozen texels per region at the coarse ones
//! (`pemlight bench`'s memory table), whatever N.
//!
//! # Storage
//!
//! * `pem texels`: every page's texels, page after page. [`PemFormat::Rgba16Float`]: one
//!   `vec2<u32>` a texel (`pack2x16float(r, g)`, `pack2x16float(b, 0)`), 8 bytes;
//!   [`PemFormat::Rgba32Float`]: two (`r, g` bits; `b` bits, 0), 16 bytes.
//! * `pem pages`: `vec4<u32>` entries; entry 0 is the header (face size, levels, regions,
//!   format code [`FORMAT_HALF`] or [`FORMAT_FLOAT`]), entry `1 + (region · levels + level) ·
//!   6 + face` the page (first texel, `x0 | y0 << 16`, `width | height << 16`, 0).
//! * `pem scales`: one `f32` per PEM, the power of two each PEM is stored multiplied by
//!   ([`super::pem_scale`], as for the dense set: suns beyond half-float's 65504 survive).
//!
//! # Build
//!
//! [`GpuSparsePems::build`] builds the pages on the CPU ([`build_sparse`], in parallel over
//! regions, at a cost that follows the stored texels), packs each region's texels in parallel
//! into the host memory of [`GpuContext::upload`], which keeps it and its staging buffer from
//! one rebuild to the next, and submits the upload; the buffers are allocated to the size of
//! the build.

use super::{check_taps, pem_scale, PemFormat};
use crate::context::GpuContext;
use crate::error::GpuError;
use crate::readback::read_buffer;
use pemlight_core::pem::{
    build_sparse, check_face_size, check_region_map, Page, Pyramid, PyramidSpec, SparsePems,
};
use pemlight_core::{CubeMap, Rgb};
use rayon::prelude::*;

/// WGSL of the sparse lookup (`pem_sample(region, direction, level)`) with the two bindings
/// it reads: a part of every shading module ([`crate::render::shade::manifest`]) and
/// appended to the lookup probe.
pub const SPARSE_LOOKUP_WGSL: &str = include_str!("sparse_lookup.wgsl");

/// WGSL of the lookup probe ([`GpuSparsePems::probe`]), the lookup appended.
pub const PROBE_WGSL: &str = concat!(
    include_str!("sparse_probe.wgsl"),
    include_str!("sparse_lookup.wgsl")
);

/// Workgroup size of the probe kernel (`@workgroup_size(64, 1, 1)` in `sparse_probe.wgsl`).
pub const PROBE_WORKGROUP: u32 = 64;

/// Header format code of half-float texels.
pub const FORMAT_HALF: u32 = 0;
/// Header format code of single-float texels.
pub const FORMAT_FLOAT: u32 = 1;

/// Bytes of one page entry (and of the header), `vec4<u32>`.
pub const PAGE_BYTES: u64 = 16;

/// Bytes per texel of the texel buffer in `format`.
pub fn texel_bytes(format: PemFormat) -> u64 {
    match format {
        PemFormat::Rgba16Float => 8,
        PemFormat::Rgba32Float => 16,
    }
}

/// Bytes a sparse set of `texels` texels, `n_regions` PEMs of `levels` levels takes on the
/// device in `format`: texels, page index with its header, scale factors.
pub fn sparse_bytes(texels: usize, n_regions: usize, levels: usize, format: PemFormat) -> u64 {
    texels as u64 * texel_bytes(format)
        + (1 + 6 * n_regions * levels) as u64 * PAGE_BYTES
        + 4 * n_regions as u64
}

/// The texel buffer's words for `texels` in `format` (module docs, "Storage").
pub fn pack_texels(texels: &[Rgb], format: PemFormat) -> Vec<[u32; 2]> {
    let words = texels.len() * (texel_bytes(format) / 8) as usize;
    let mut out = vec![[0u32; 2]; words];
    pack_into(
        texels,
        format,
        bytemuck::cast_slice_mut(&mut out),
        &mut Vec::new(),
    );
    out
}

/// Writes `texels` in `format` to `out` (exactly `texels.len()` × [`texel_bytes`] / 4 words,
/// as [`pack_texels`] gives them); `half` is scratch for the conversion, which runs a slice
/// at a time.
fn pack_into(texels: &[Rgb], format: PemFormat, out: &mut [u32], half: &mut Vec<half::f16>) {
    use half::slice::HalfFloatSliceExt;
    let flat: &[f32] = bytemuck::cast_slice(texels);
    match format {
        PemFormat::Rgba16Float => {
            half.clear();
            half.resize(flat.len(), half::f16::ZERO);
            half.convert_from_f32_slice(flat);
            for (c, o) in half.chunks_exact(3).zip(out.chunks_exact_mut(2)) {
                let [r, g, b] = [c[0], c[1], c[2]].map(|v| v.to_bits() as u32);
                o[0] = r | g << 16;
                o[1] = b;
            }
        }
        PemFormat::Rgba32Float => {
            for (c, o) in flat.chunks_exact(3).zip(out.chunks_exact_mut(4)) {
                o[..3].copy_from_slice(&[c[0], c[1], c[2]].map(f32::to_bits));
                o[3] = 0;
            }
        }
    }
}

/// The texels of `words` (as [`pack_texels`] wrote them).
pub fn unpack_texels(words: &[[u32; 2]], format: PemFormat) -> Vec<Rgb> {
    let h = |v: u32| half::f16::from_bits((v & 0xffff) as u16).to_f32();
    match format {
        PemFormat::Rgba16Float => words
            .iter()
            .map(|w| Rgb::new(h(w[0]), h(w[0] >> 16), h(w[1])))
            .collect(),
        PemFormat::Rgba32Float => words
            .chunks_exact(2)
            .map(|p| {
                Rgb::new(
                    f32::from_bits(p[0][0]),
                    f32::from_bits(p[0][1]),
                    f32::from_bits(p[1][0]),
                )
            })
            .collect(),
    }
}

/// The page buffer's entries of a set with faces of `face_size`, `levels` levels and
/// `pages` (6 per region and level): the header, then every page (module docs, "Storage").
pub fn page_entries(
    face_size: usize,
    levels: usize,
    pages: &[Page],
    format: PemFormat,
) -> Vec<[u32; 4]> {
    let code = match format {
        PemFormat::Rgba16Float => FORMAT_HALF,
        PemFormat::Rgba32Float => FORMAT_FLOAT,
    };
    let n_regions = pages.len() / (6 * levels);
    let mut out = Vec::with_capacity(1 + pages.len());
    out.push([face_size as u32, levels as u32, n_regions as u32, code]);
    out.extend(
        pages
            .iter()
            .map(|p| [p.offset, p.x0 | p.y0 << 16, p.width | p.height << 16, 0]),
    );
    out
}

/// A sparse set of N PEMs on the device (module docs).
pub struct GpuSparsePems {
    face_size: usize,
    levels: usize,
    n_regions: usize,
    format: PemFormat,
    texel_count: usize,
    level_texels: Vec<usize>,
    pages: Vec<Page>,
    texels_buffer: wgpu::Buffer,
    pages_buffer: wgpu::Buffer,
    scales_buffer: wgpu::Buffer,
    scales: Vec<f32>,
    spec: PyramidSpec,
}

impl std::fmt::Debug for GpuSparsePems {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuSparsePems")
            .field("face_size", &self.face_size)
            .field("n_regions", &self.n_regions)
            .field("texels", &self.texel_count)
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl GpuSparsePems {
    /// Builds the sparse PEMs of `n_regions` regions of `region_map` (one region below N per
    /// texel of `cube`) with `spec` and uploads them in `format`.
    ///
    /// Errors name what to change: `--face` (not a power of two, or its texels beyond the
    /// largest storage binding), `cube` (a non-finite texel), `region_map`, `spec.taps`,
    /// `spec.storage` (not the precision of `format`), `--lights` when the pages exceed
    /// `max_storage_buffer_binding_size` or `max_buffer_size`, and [`GpuError::OutOfMemory`].
    pub fn build(
        ctx: &GpuContext,
        cube: &CubeMap,
        region_map: &[u32],
        n_regions: usize,
        spec: &PyramidSpec,
        format: PemFormat,
    ) -> Result<GpuSparsePems, GpuError> {
        let s = cube.size;
        if check_face_size(s, 1).is_err() {
            return Err(GpuError::FaceNotPowerOfTwo { face: s });
        }
        if n_regions == 0 {
            return Err(GpuError::NoLights);
        }
        check_region_map(cube, region_map, n_regions).map_err(|e| GpuError::InvalidInput {
            parameter: "region_map",
            reason: e.to_string(),
        })?;
        check_taps(&spec.taps)?;
        if spec.storage != format.storage() {
            return Err(GpuError::InvalidInput {
                parameter: "spec.storage",
                reason: format!(
                    "{:?} asked of a set stored as {format:?} (which stores {:?})",
                    spec.storage,
                    format.storage()
                ),
            });
        }
        let max = super::region_maxima(cube, region_map, n_regions)?;
        let scales: Vec<f32> = max.iter().map(|&m| pem_scale(m)).collect();
        let set = build_sparse(cube, region_map, n_regions, spec, &scales).map_err(|e| {
            GpuError::InvalidInput {
                parameter: "region_map",
                reason: e.to_string(),
            }
        })?;
        let texel_count = set.texel_count();
        let per = texel_bytes(format);
        let entries = page_entries(set.face_size, set.levels, &set.pages, format);
        let limits = ctx.device.limits();
        let texel_bytes = (texel_count as u64 * per).max(8);
        let page_bytes = entries.len() as u64 * PAGE_BYTES;
        for (what, bytes) in [("texels", texel_bytes), ("pages", page_bytes)] {
            for (limit, value) in [
                (
                    "max_storage_buffer_binding_size",
                    limits.max_storage_buffer_binding_size,
                ),
                ("max_buffer_size", limits.max_buffer_size),
            ] {
                if bytes > value {
                    return Err(GpuError::InvalidInput {
                        parameter: "--lights",
                        reason: format!(
                            "{n_regions} PEMs of {s}² faces need {bytes} bytes of sparse {what}, \
                             but {limit} is {value} on this device (use fewer --lights or a \
                             smaller --face)"
                        ),
                    });
                }
            }
        }
        let device = &ctx.device;
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let buffer = |label: &str, size: u64| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(16),
                usage: storage,
                mapped_at_creation: false,
            })
        };
        let total = texel_bytes + page_bytes + 4 * n_regions as u64;
        let (texels_buffer, pages_buffer, scales_buffer) =
            ctx.checked("sparse pem buffers", total, || {
                (
                    buffer("sparse pem texels", texel_bytes),
                    buffer("sparse pem pages", page_bytes),
                    buffer("sparse pem scales", 4 * n_regions as u64),
                )
            })?;
        ctx.queue
            .write_buffer(&pages_buffer, 0, bytemuck::cast_slice(&entries));
        ctx.queue
            .write_buffer(&scales_buffer, 0, bytemuck::cast_slice(&scales));
        // Each region's pages are packed by a task of their own into the upload's host
        // memory, which the upload then copies and submits with the writes above.
        let size = texel_count as u64 * per;
        let per_words = (per / 4) as usize;
        ctx.upload("sparse pem texel upload", &texels_buffer, size, |words| {
            let mut parts = Vec::with_capacity(n_regions);
            let mut rest = words;
            for r in 0..n_regions {
                let (part, tail) = rest.split_at_mut(set.region_range(r).len() * per_words);
                parts.push(part);
                rest = tail;
            }
            parts
                .into_par_iter()
                .enumerate()
                .for_each_init(Vec::new, |half, (r, part)| {
                    let mut at = 0;
                    for data in set.region_texels(r) {
                        let len = data.len() * per_words;
                        pack_into(data, format, &mut part[at..at + len], half);
                        at += len;
                    }
                });
        })?;
        let level_texels = (0..set.levels).map(|l| set.level_texel_count(l)).collect();
        Ok(GpuSparsePems {
            face_size: s,
            levels: set.levels,
            n_regions,
            format,
            texel_count,
            level_texels,
            pages: set.pages,
            texels_buffer,
            pages_buffer,
            scales_buffer,
            scales,
            spec: *spec,
        })
    }

    /// Face size of level 0.
    pub fn face_size(&self) -> usize {
        self.face_size
    }

    /// Number of PEMs.
    pub fn n_regions(&self) -> usize {
        self.n_regions
    }

    /// Levels of every pyramid.
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// Texel format.
    pub fn format(&self) -> PemFormat {
        self.format
    }

    /// The spec the set was built with.
    pub fn spec(&self) -> &PyramidSpec {
        &self.spec
    }

    /// Texels stored, all PEMs and levels.
    pub fn texel_count(&self) -> usize {
        self.texel_count
    }

    /// Texels stored per level, all PEMs.
    pub fn level_texels(&self) -> &[usize] {
        &self.level_texels
    }

    /// The factor PEM `i` is stored multiplied by.
    pub fn scales(&self) -> &[f32] {
        &self.scales
    }

    /// The texel buffer (`array<vec2<u32>>`, module docs).
    pub fn texels_buffer(&self) -> &wgpu::Buffer {
        &self.texels_buffer
    }

    /// The page buffer (`array<vec4<u32>>`, header first).
    pub fn pages_buffer(&self) -> &wgpu::Buffer {
        &self.pages_buffer
    }

    /// The scale factors (`array<f32>`, one per PEM).
    pub fn scales_buffer(&self) -> &wgpu::Buffer {
        &self.scales_buffer
    }

    /// Bytes the set occupies on the device: texels, pages and header, scale factors.
    pub fn bytes(&self) -> u64 {
        sparse_bytes(self.texel_count, self.n_regions, self.levels, self.format)
    }

    /// Reads the texels back from the device as a [`SparsePems`] (still scaled by
    /// [`GpuSparsePems::scales`]).
    pub fn read_back(&self, ctx: &GpuContext) -> Result<SparsePems, GpuError> {
        let per = texel_bytes(self.format);
        let bytes = read_buffer(
            ctx,
            &self.texels_buffer,
            (self.texel_count as u64 * per).max(8),
            "sparse pem texels",
        )?;
        let words: Vec<[u32; 2]> = bytes
            .chunks_exact(8)
            .map(|c| {
                [
                    u32::from_le_bytes([c[0], c[1], c[2], c[3]]),
                    u32::from_le_bytes([c[4], c[5], c[6], c[7]]),
                ]
            })
            .collect();
        let mut texels = unpack_texels(&words, self.format);
        texels.truncate(self.texel_count);
        Ok(SparsePems {
            face_size: self.face_size,
            levels: self.levels,
            n_regions: self.n_regions,
            pages: self.pages.clone(),
            texels,
        })
    }

    /// Runs the WGSL lookup `pem_sample` once per query `(region, direction, level)` and
    /// returns the stored (scaled) values: the device side of the lookup's parity test.
    /// Errors: `queries` naming a region ≥ N; device and mapping errors.
    pub fn probe(
        &self,
        ctx: &GpuContext,
        queries: &[(usize, glam::Vec3, f32)],
    ) -> Result<Vec<Rgb>, GpuError> {
        if let Some(q) = queries.iter().find(|q| q.0 >= self.n_regions) {
            return Err(GpuError::InvalidInput {
                parameter: "queries",
                reason: format!("region {} of a set of {}", q.0, self.n_regions),
            });
        }
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        let device = &ctx.device;
        let module = ctx.checked("sparse pem probe shader", 0, || {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("sparse pem probe shader"),
                source: wgpu::ShaderSource::Wgsl(PROBE_WGSL.into()),
            })
        })?;
        let pipeline = ctx.checked("sparse pem probe pipeline", 0, || {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("sparse pem probe pipeline"),
                layout: None,
                module: &module,
                entry_point: Some("probe"),
                compilation_options: Default::default(),
                cache: None,
            })
        })?;
        let dirs: Vec<[f32; 4]> = queries
            .iter()
            .map(|&(_, d, l)| [d.x, d.y, d.z, l])
            .collect();
        let regions: Vec<u32> = queries.iter().map(|q| q.0 as u32).collect();
        let upload = |label: &str, bytes: &[u8]| {
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.len() as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            ctx.queue.write_buffer(&b, 0, bytes);
            b
        };
        let q_buf = upload("sparse pem probe queries", bytemuck::cast_slice(&dirs));
        let r_buf = upload("sparse pem probe regions", bytemuck::cast_slice(&regions));
        let out_bytes = 16 * queries.len() as u64;
        let out = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sparse pem probe results"),
            size: out_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let group = ctx.checked("sparse pem probe bind group", 0, || {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("sparse pem probe bind group"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: q_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: r_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: self.texels_buffer.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: out.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 9,
                        resource: self.pages_buffer.as_entire_binding(),
                    },
                ],
            })
        })?;
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("sparse pem probe encoder"),
        });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sparse pem probe pass"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups((queries.len() as u32).div_ceil(PROBE_WORKGROUP), 1, 1);
        }
        ctx.queue.submit([encoder.finish()]);
        let bytes = read_buffer(ctx, &out, out_bytes, "sparse pem probe results")?;
        let values: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&bytes);
        Ok(values.iter().map(|v| Rgb::new(v[0], v[1], v[2])).collect())
    }

    /// Every PEM read back from the device as an unscaled dense pyramid (divided by its
    /// factor, exact for a power of two): for tests and reports.
    pub fn read_pyramids(&self, ctx: &GpuContext) -> Result<Vec<Pyramid>, GpuError> {
        let set = self.read_back(ctx)?;
        Ok((0..self.n_regions)
            .map(|r| {
                let mut p = set.to_pyramid(r);
                for level in &mut p.levels {
                    for c in &mut level.data {
                        *c /= self.scales[r];
                    }
                }
                p
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Packing round-trips half-representable values in both formats.
    #[test]
    fn texels_round_trip() {
        let t = vec![Rgb::new(1.5, -0.25, 4096.0), Rgb::new(0.0, 1e-3, 65504.0)];
        let t16: Vec<Rgb> = t
            .iter()
            .map(|c| c.to_array().map(|v| half::f16::from_f32(v).to_f32()).into())
            .collect();
        assert_eq!(
            unpack_texels(
                &pack_texels(&t16, PemFormat::Rgba16Float),
                PemFormat::Rgba16Float
            ),
            t16
        );
        assert_eq!(
            unpack_texels(
                &pack_texels(&t, PemFormat::Rgba32Float),
                PemFormat::Rgba32Float
            ),
            t
        );
    }

    /// Bytes: texels, one page per region, level and face plus the header, and the factors.
    #[test]
    fn bytes_count_every_buffer() {
        assert_eq!(
            sparse_bytes(100, 2, 3, PemFormat::Rgba16Float),
            800 + (1 + 36) * 16 + 8
        );
        assert_eq!(
            sparse_bytes(100, 2, 3, PemFormat::Rgba32Float),
            1600 + (1 + 36) * 16 + 8
        );
    }
}
