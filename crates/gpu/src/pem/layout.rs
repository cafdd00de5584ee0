//! Sizes of a GPU PEM set and the device limits they must fit, as pure functions of
//! `wgpu::Limits` (so the limit logic is tested without a device).
//!
//! A set of N PEMs with faces of S texels is one 2-D array texture of 6·N layers and
//! `log2(S) + 1` MIP levels, beside per-set upload buffers whose sizes depend on S only (the
//! cube, the region map, the pad and weight tables of every level) and a scale buffer of N
//! factors. The limits that can refuse it:
//!
//! | what | limit | depends on |
//! | --- | --- | --- |
//! | face edge | `max_texture_dimension_2d` | `--face` |
//! | cube upload, `16·6·S²` bytes, bound whole | `max_storage_buffer_binding_size`, `max_buffer_size` | `--face` |
//! | 6·N texture layers | `max_texture_array_layers` | `--lights` |
//! | 6·N workgroups along z of every dispatch | `max_compute_workgroups_per_dimension` | `--lights` |
//! | the texture's bytes | `max_buffer_size` | `--lights`, `--face` |
//!
//! wgpu reports no limit on texture memory. The texture is one allocation, and
//! `max_buffer_size` is wgpu's bound on one allocation: on Vulkan it is
//! `min(maxBufferSize, maxMemoryAllocationSize)`, capped at 2 GiB − 1 on Mesa and most
//! non-NVIDIA Linux drivers. It is taken as the largest texture a set may occupy; an
//! allocation that passes this check but exceeds the device's free memory is reported as
//! [`GpuError::OutOfMemory`] when the texture is created.

use crate::error::GpuError;
use pemlight_core::pem::{check_face_size, level_count, Storage};
use std::str::FromStr;

/// Output texels per workgroup edge of the fused level kernel (`TILE` in `pem.wgsl`).
pub const TILE: u32 = 16;

/// Workgroup edge of both PEM kernels (`@workgroup_size(16, 16, 1)` in `pem.wgsl`).
pub const WORKGROUP_EDGE: u32 = 16;

/// Workgroup memory of the fused level kernel, bytes: `(TILE+4)²` shrunk texels and
/// `(TILE+4)·TILE` row sums, one `vec4<f32>` each.
pub const WORKGROUP_STORAGE_BYTES: u32 = ((TILE + 4) * (TILE + 4) + (TILE + 4) * TILE) * 16;

/// Bytes per texel of the cube upload (`vec4<f32>`, `w` unused).
pub const CUBE_TEXEL_BYTES: u64 = 16;

/// Texture format of a PEM set (`--pem-format f16|f32`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
pub enum PemFormat {
    /// Half-float RGBA, 8 bytes a texel: the default, filterable everywhere.
    #[default]
    #[serde(rename = "rgba16float")]
    Rgba16Float,
    /// Single-float RGBA, 16 bytes a texel; trilinear sampling needs `FLOAT32_FILTERABLE`.
    #[serde(rename = "rgba32float")]
    Rgba32Float,
}

impl PemFormat {
    /// The wgpu texture format.
    pub fn texture_format(self) -> wgpu::TextureFormat {
        match self {
            PemFormat::Rgba16Float => wgpu::TextureFormat::Rgba16Float,
            PemFormat::Rgba32Float => wgpu::TextureFormat::Rgba32Float,
        }
    }

    /// Bytes per texel.
    pub fn bytes_per_texel(self) -> u64 {
        match self {
            PemFormat::Rgba16Float => 8,
            PemFormat::Rgba32Float => 16,
        }
    }

    /// The WGSL texel format name of the storage texture.
    pub fn wgsl_name(self) -> &'static str {
        match self {
            PemFormat::Rgba16Float => "rgba16float",
            PemFormat::Rgba32Float => "rgba32float",
        }
    }

    /// The CPU twin's storage precision of this format.
    pub fn storage(self) -> Storage {
        match self {
            PemFormat::Rgba16Float => Storage::F16,
            PemFormat::Rgba32Float => Storage::F32,
        }
    }

    /// The format that stores with the CPU twin's precision `storage`.
    pub fn from_storage(storage: Storage) -> PemFormat {
        match storage {
            Storage::F16 => PemFormat::Rgba16Float,
            Storage::F32 => PemFormat::Rgba32Float,
        }
    }
}

impl FromStr for PemFormat {
    type Err = GpuError;

    /// Parses `f16`/`rgba16float` or `f32`/`rgba32float`; the error names `--pem-format`.
    fn from_str(s: &str) -> Result<Self, GpuError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "f16" | "rgba16float" => Ok(PemFormat::Rgba16Float),
            "f32" | "rgba32float" => Ok(PemFormat::Rgba32Float),
            _ => Err(GpuError::InvalidInput {
                parameter: "--pem-format",
                reason: format!("unknown format {s:?} (expected f16 or f32)"),
            }),
        }
    }
}

/// Bytes of one PEM (6 faces, full MIP chain) with faces of `face_size` texels.
pub fn bytes_per_pem(face_size: usize, format: PemFormat) -> u64 {
    let texels: u64 = (0..level_count(face_size))
        .map(|l| ((face_size >> l) as u64).pow(2))
        .sum();
    6 * texels * format.bytes_per_texel()
}

/// Where each level's tables start in the concatenated pad and weight buffers, and how big
/// everything is. Level `l` has faces of `face_size >> l` texels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PemLayout {
    /// Face size of level 0.
    pub face_size: usize,
    /// Number of PEMs (lights).
    pub n_regions: usize,
    /// Texture format.
    pub format: PemFormat,
    /// MIP levels, `log2(face_size) + 1`.
    pub levels: usize,
    /// Texture layers, `6 · n_regions`.
    pub layers: u32,
    /// Bytes of the PEM texture (all layers, all levels).
    pub texture_bytes: u64,
    /// Bytes of the cube upload buffer.
    pub cube_bytes: u64,
    /// Bytes of the region-map buffer.
    pub region_map_bytes: u64,
    /// Index of the first pad-table entry of level `l` (`pad_table(face_size >> l)`, for
    /// `l ≥ 1`; entry 0 is unused and 0).
    pub pad_offsets: Vec<u32>,
    /// Entries of the concatenated pad tables.
    pub pad_len: usize,
    /// Index of the first texel weight of level `l` (one face, `(face_size >> l)²` weights).
    pub weight_offsets: Vec<u32>,
    /// Entries of the concatenated weight tables.
    pub weight_len: usize,
}

impl PemLayout {
    /// Face size of level `l`.
    pub fn level_size(&self, level: usize) -> usize {
        self.face_size >> level
    }

    /// Bytes of everything the set allocates on the device: the texture and its buffers.
    pub fn device_bytes(&self) -> u64 {
        self.texture_bytes
            + self.cube_bytes
            + self.region_map_bytes
            + 4 * (self.pad_len + self.weight_len + self.n_regions) as u64
    }
}

/// The largest power of two `f ≤ max_face` with `need(f) ≤ limit` (0 if even 1 does not fit).
fn largest_face(limit: u64, max_face: u64, need: impl Fn(u64) -> u64) -> usize {
    let mut best = 0u64;
    let mut f = 1u64;
    while f <= max_face && need(f) <= limit {
        best = f;
        f *= 2;
    }
    best as usize
}

/// The largest number of PEMs with faces of `face_size` texels that `limits` allow (0 if
/// none; the face itself may still be refused by [`pem_layout`]).
pub fn max_lights(limits: &wgpu::Limits, face_size: usize, format: PemFormat) -> usize {
    let per_pem = bytes_per_pem(face_size, format).max(1);
    let by_layers = (limits.max_texture_array_layers / 6) as u64;
    let by_dispatch = (limits.max_compute_workgroups_per_dimension / 6) as u64;
    let by_bytes = limits.max_buffer_size / per_pem;
    let by_scales = limits.max_storage_buffer_binding_size / 4;
    by_layers.min(by_dispatch).min(by_bytes).min(by_scales) as usize
}

/// Checks a set of `n_regions` PEMs with faces of `face_size` texels in `format` against
/// `limits` and lays it out.
///
/// Errors, in this order: [`GpuError::FaceNotPowerOfTwo`] (`--face`),
/// [`GpuError::FaceExceedsLimit`] for the face edge and the face-sized buffers (naming the
/// limit, its value and the largest face that fits), [`GpuError::NoLights`],
/// [`GpuError::LightsExceedLimit`] for the layers, the dispatch size and the texture's bytes
/// (naming the limit, its value and the largest `--lights` that fits).
pub fn pem_layout(
    limits: &wgpu::Limits,
    face_size: usize,
    n_regions: usize,
    format: PemFormat,
) -> Result<PemLayout, GpuError> {
    if check_face_size(face_size, 1).is_err() {
        return Err(GpuError::FaceNotPowerOfTwo { face: face_size });
    }
    let face = face_size as u64;
    let max_dim = limits.max_texture_dimension_2d as u64;
    if face > max_dim {
        return Err(GpuError::FaceExceedsLimit {
            face: face_size,
            limit: "max_texture_dimension_2d",
            value: max_dim,
            needed: face,
            max_face: largest_face(max_dim, max_dim, |f| f),
        });
    }
    let cube_need = |f: u64| 6 * f * f * CUBE_TEXEL_BYTES;
    for (limit, value) in [
        (
            "max_storage_buffer_binding_size",
            limits.max_storage_buffer_binding_size,
        ),
        ("max_buffer_size", limits.max_buffer_size),
    ] {
        if cube_need(face) > value {
            return Err(GpuError::FaceExceedsLimit {
                face: face_size,
                limit,
                value,
                needed: cube_need(face),
                max_face: largest_face(value, max_dim, cube_need),
            });
        }
    }
    if n_regions == 0 {
        return Err(GpuError::NoLights);
    }
    let max = max_lights(limits, face_size, format);
    let lights = n_regions as u64;
    let texture_bytes = lights * bytes_per_pem(face_size, format);
    let checks: [(&'static str, u64, u64); 4] = [
        (
            "max_texture_array_layers",
            limits.max_texture_array_layers as u64,
            6 * lights,
        ),
        (
            "max_compute_workgroups_per_dimension",
            limits.max_compute_workgroups_per_dimension as u64,
            6 * lights,
        ),
        ("max_buffer_size", limits.max_buffer_size, texture_bytes),
        (
            "max_storage_buffer_binding_size",
            limits.max_storage_buffer_binding_size,
            4 * lights,
        ),
    ];
    for (limit, value, needed) in checks {
        if needed > value {
            return Err(GpuError::LightsExceedLimit {
                lights: n_regions,
                face: face_size,
                limit,
                value,
                needed,
                max_lights: max,
            });
        }
    }

    let levels = level_count(face_size);
    let mut pad_offsets = vec![0u32; levels];
    let mut weight_offsets = vec![0u32; levels];
    let (mut pad_len, mut weight_len) = (0usize, 0usize);
    for l in 0..levels {
        let s = face_size >> l;
        weight_offsets[l] = weight_len as u32;
        weight_len += s * s;
        if l > 0 {
            pad_offsets[l] = pad_len as u32;
            pad_len += 6 * (s + 4) * (s + 4);
        }
    }
    Ok(PemLayout {
        face_size,
        n_regions,
        format,
        levels,
        layers: 6 * n_regions as u32,
        texture_bytes,
        cube_bytes: cube_need(face),
        region_map_bytes: 6 * face * face * 4,
        pad_offsets,
        pad_len,
        weight_offsets,
        weight_len,
    })
}

/// Checks that the device can run the PEM kernels at all: workgroup size and memory.
/// The error names the limit, its value and what the kernels need.
pub fn check_kernel_limits(limits: &wgpu::Limits) -> Result<(), GpuError> {
    let needs: [(&'static str, u64, u64); 4] = [
        (
            "max_compute_workgroup_storage_size",
            limits.max_compute_workgroup_storage_size as u64,
            WORKGROUP_STORAGE_BYTES as u64,
        ),
        (
            "max_compute_invocations_per_workgroup",
            limits.max_compute_invocations_per_workgroup as u64,
            (WORKGROUP_EDGE * WORKGROUP_EDGE) as u64,
        ),
        (
            "max_compute_workgroup_size_x",
            limits.max_compute_workgroup_size_x as u64,
            WORKGROUP_EDGE as u64,
        ),
        (
            "max_compute_workgroup_size_y",
            limits.max_compute_workgroup_size_y as u64,
            WORKGROUP_EDGE as u64,
        ),
    ];
    for (limit, value, needed) in needs {
        if needed > value {
            return Err(GpuError::KernelExceedsLimit {
                kernel: "PEM build",
                limit,
                value,
                needed,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device with WebGPU's default limits, except those given.
    fn limits(layers: u32, buffer: u64) -> wgpu::Limits {
        wgpu::Limits {
            max_texture_array_layers: layers,
            max_buffer_size: buffer,
            ..wgpu::Limits::default()
        }
    }

    /// Known answer: a 4² face has levels 4², 2², 1²: 21 texels a face, 126 a PEM.
    #[test]
    fn bytes_per_pem_sums_the_mip_chain() {
        assert_eq!(bytes_per_pem(4, PemFormat::Rgba16Float), 126 * 8);
        assert_eq!(bytes_per_pem(4, PemFormat::Rgba32Float), 126 * 16);
        // docs/design.md: one full-MIP cube of 512² faces in RGBA16F is 16 MiB (4/3 of 12 MiB,
        // minus the geometric tail).
        let b = bytes_per_pem(512, PemFormat::Rgba16Float);
        assert!(b < 16 << 20 && b > (16 << 20) - (1 << 10), "{b}");
    }

    #[test]
    fn face_must_be_a_power_of_two() {
        for bad in [0usize, 3, 96, 100] {
            let e =
                pem_layout(&wgpu::Limits::default(), bad, 4, PemFormat::Rgba16Float).unwrap_err();
            assert!(matches!(e, GpuError::FaceNotPowerOfTwo { face } if face == bad));
            assert!(e.to_string().starts_with(&format!("--face {bad} ")), "{e}");
        }
    }

    #[test]
    fn face_beyond_the_texture_dimension_names_the_limit() {
        let l = wgpu::Limits {
            max_texture_dimension_2d: 1000,
            ..wgpu::Limits::default()
        };
        let e = pem_layout(&l, 1024, 1, PemFormat::Rgba16Float).unwrap_err();
        match &e {
            GpuError::FaceExceedsLimit {
                limit,
                value,
                max_face,
                ..
            } => {
                assert_eq!(*limit, "max_texture_dimension_2d");
                assert_eq!(*value, 1000);
                assert_eq!(*max_face, 512);
            }
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().contains("--face 1024"), "{e}");
    }

    /// The cube upload binds 16·6·S² bytes whole: S = 1024 needs 96 MiB, S = 2048 384 MiB,
    /// beyond WebGPU's default 128 MiB binding, so 1024 is the largest face that fits.
    #[test]
    fn face_beyond_the_binding_size_names_the_limit_and_the_largest_face() {
        let l = wgpu::Limits {
            max_texture_dimension_2d: 8192,
            ..wgpu::Limits::default()
        };
        assert!(pem_layout(&l, 1024, 1, PemFormat::Rgba16Float).is_ok());
        let e = pem_layout(&l, 2048, 1, PemFormat::Rgba16Float).unwrap_err();
        match e {
            GpuError::FaceExceedsLimit {
                limit,
                value,
                needed,
                max_face,
                ..
            } => {
                assert_eq!(limit, "max_storage_buffer_binding_size");
                assert_eq!(value, 128 << 20);
                assert_eq!(needed, 6 * 2048 * 2048 * 16);
                assert_eq!(max_face, 1024);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn zero_lights_is_refused() {
        let e = pem_layout(&wgpu::Limits::default(), 16, 0, PemFormat::Rgba16Float).unwrap_err();
        assert!(matches!(e, GpuError::NoLights));
        assert!(e.to_string().contains("--lights"));
    }

    /// 6·N layers: with 256 layers (WebGPU's default) 42 lights fit and 43 do not.
    #[test]
    fn layers_limit_gives_the_largest_light_count() {
        let l = limits(256, 1 << 40);
        assert!(pem_layout(&l, 16, 42, PemFormat::Rgba16Float).is_ok());
        let e = pem_layout(&l, 16, 43, PemFormat::Rgba16Float).unwrap_err();
        match &e {
            GpuError::LightsExceedLimit {
                limit,
                value,
                needed,
                max_lights,
                ..
            } => {
                assert_eq!(*limit, "max_texture_array_layers");
                assert_eq!((*value, *needed, *max_lights), (256, 258, 42));
            }
            other => panic!("{other:?}"),
        }
        let msg = e.to_string();
        assert!(
            msg.contains("--lights 43") && msg.contains("--lights 42"),
            "{msg}"
        );
        assert!(msg.contains("max_texture_array_layers is 256"), "{msg}");
    }

    /// Texture bytes: a 256² RGBA16F PEM is 4 194 288 bytes; with a 64 MiB largest
    /// allocation 16 fit (16 × 4 194 288 < 2²⁶ = 67 108 864) and 17 do not.
    #[test]
    fn allocation_limit_gives_the_largest_light_count() {
        let per = bytes_per_pem(256, PemFormat::Rgba16Float);
        assert_eq!(
            per,
            6 * 8 * (65536 + 16384 + 4096 + 1024 + 256 + 64 + 16 + 4 + 1)
        );
        let l = limits(2048, 64 << 20);
        assert!(pem_layout(&l, 256, 16, PemFormat::Rgba16Float).is_ok());
        match pem_layout(&l, 256, 17, PemFormat::Rgba16Float).unwrap_err() {
            GpuError::LightsExceedLimit {
                limit,
                value,
                needed,
                max_lights,
                ..
            } => {
                assert_eq!(limit, "max_buffer_size");
                assert_eq!(value, 64 << 20);
                assert_eq!(needed, 17 * per);
                assert_eq!(max_lights, 16);
            }
            other => panic!("{other:?}"),
        }
        // Twice the bytes per texel: half the lights.
        assert_eq!(max_lights(&l, 256, PemFormat::Rgba32Float), 8);
    }

    /// The largest count reported is the smallest over all limits, not the violated one's.
    #[test]
    fn reported_light_count_fits_every_limit() {
        // Layers allow 100 lights, bytes only 3.
        let per = bytes_per_pem(64, PemFormat::Rgba32Float);
        let l = limits(600, 3 * per + per / 2);
        let n = max_lights(&l, 64, PemFormat::Rgba32Float);
        assert_eq!(n, 3);
        assert!(pem_layout(&l, 64, n, PemFormat::Rgba32Float).is_ok());
        assert!(pem_layout(&l, 64, n + 1, PemFormat::Rgba32Float).is_err());
    }

    /// Offsets are running sums of the per-level table sizes.
    #[test]
    fn layout_offsets_are_running_sums() {
        let l = pem_layout(&wgpu::Limits::default(), 8, 3, PemFormat::Rgba16Float).unwrap();
        assert_eq!(l.levels, 4);
        assert_eq!(l.layers, 18);
        assert_eq!(l.weight_offsets, vec![0, 64, 80, 84]);
        assert_eq!(l.weight_len, 85);
        // Pad tables of sizes 4, 2, 1: 6·8², 6·6², 6·5².
        assert_eq!(l.pad_offsets, vec![0, 0, 384, 600]);
        assert_eq!(l.pad_len, 750);
        assert_eq!(l.texture_bytes, 3 * 6 * 85 * 8);
        // A one-texel face has a single level and no pad table.
        let one = pem_layout(&wgpu::Limits::default(), 1, 1, PemFormat::Rgba16Float).unwrap();
        assert_eq!((one.levels, one.pad_len, one.weight_len), (1, 0, 1));
    }

    #[test]
    fn kernel_limits_name_the_limit() {
        assert!(check_kernel_limits(&wgpu::Limits::default()).is_ok());
        let l = wgpu::Limits {
            max_compute_workgroup_storage_size: 8192,
            ..wgpu::Limits::default()
        };
        let e = check_kernel_limits(&l).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("max_compute_workgroup_storage_size") && msg.contains("8192"));
        assert!(msg.contains(&WORKGROUP_STORAGE_BYTES.to_string()), "{msg}");
    }

    #[test]
    fn format_parses_flag_values() {
        assert_eq!("f16".parse::<PemFormat>().unwrap(), PemFormat::Rgba16Float);
        assert_eq!(
            "RGBA32FLOAT".parse::<PemFormat>().unwrap(),
            PemFormat::Rgba32Float
        );
        let e = "f8".parse::<PemFormat>().unwrap_err();
        assert!(e.to_string().contains("--pem-format"), "{e}");
        for f in [PemFormat::Rgba16Float, PemFormat::Rgba32Float] {
            assert_eq!(PemFormat::from_storage(f.storage()), f);
        }
    }
}
