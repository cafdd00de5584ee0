//! The memory study (the paper's Fig. 8): the bytes of dense PEM sets and of the shadow maps
//! from the renderer's layout functions, checked against a device's limits, and the bytes of
//! the sparse PEMs of the run's environment (module docs of [`super`]).

use super::{
    MEMORY_PEM_FORMAT, MEMORY_SHADOW_FORMATS, MIB, PAPER_MEMORY_LIGHTS, PAPER_PEM_MIB,
    PAPER_VSM_MIB_ONE_LIGHT, SHADOW_MEMORY_LIGHTS, SPARSE_MEMORY_LIGHTS,
};
use anyhow::Context;
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::median_cut::{median_cut, MedianCutError, SplitMode};
use pemlight_core::pem::{build_sparse_pems, PyramidSpec};
use pemlight_core::scene::settings::{ShadowFormat, ShadowSettings};
use pemlight_core::scene::EnvSource;
use pemlight_gpu::pem::{bytes_per_pem, pem_layout, PemFormat};
use pemlight_gpu::render::shadow::{plan_bytes, plan_shadows, texel_bytes};
use pemlight_gpu::render::ShadowStrategy;
use serde::Serialize;

/// One PEM entry of the memory table.
#[derive(Clone, Debug, Serialize)]
pub struct PemMemoryRow {
    /// Number of PEMs.
    pub lights: usize,
    /// Face size.
    pub face: usize,
    /// Texture format.
    pub format: PemFormat,
    /// Bytes of the PEM texture (all layers, all levels): `N · bytes_per_pem`.
    pub bytes: u64,
    /// `bytes` in MiB.
    pub mib: f64,
    /// Bytes of everything the set allocates (texture, upload buffers, tables), where it fits.
    pub device_bytes: Option<u64>,
    /// The paper's Fig. 8 value, MiB.
    pub paper_mib: Option<f64>,
    /// `mib / paper_mib`.
    pub ratio_to_paper: Option<f64>,
    /// Whether this device can hold the set.
    pub fits: bool,
    /// Why not, naming the limit.
    pub reason: Option<String>,
}

/// One shadow-map entry of the memory table.
#[derive(Clone, Debug, Serialize)]
pub struct ShadowMemoryRow {
    /// Number of lights (maps).
    pub lights: usize,
    /// Map size, texels per side.
    pub map_size: u32,
    /// Moments format.
    pub format: ShadowFormat,
    /// Bytes of the moments array (`N · size² · texel`): what the paper's VSM column counts.
    pub moments_bytes: u64,
    /// `moments_bytes` in MiB.
    pub moments_mib: f64,
    /// Bytes of the depth pages the light views are rendered into, where the plan fits.
    pub depth_bytes: Option<u64>,
    /// Bytes of the blur's scratch buffers, where the plan fits.
    pub scratch_bytes: Option<u64>,
    /// Depth pages, moments and scratch together, where the plan fits.
    pub total_bytes: Option<u64>,
    /// The moments atlas and the depth pages together (what `--shadow-budget` bounds), where
    /// the plan fits.
    pub atlas_bytes: Option<u64>,
    /// The paper's Fig. 8 value (`rg16f` only), MiB.
    pub paper_mib: Option<f64>,
    /// `moments_mib / paper_mib`.
    pub ratio_to_paper: Option<f64>,
    /// Whether this device can hold the maps.
    pub fits: bool,
    /// Why not, naming the limit.
    pub reason: Option<String>,
}

/// The device limits the memory table was checked against.
#[derive(Clone, Debug, Serialize)]
pub struct LimitsUsed {
    /// Layers of one array texture (6 per PEM, 1 per shadow map).
    pub max_texture_array_layers: u32,
    /// Largest 2-D texture edge.
    pub max_texture_dimension_2d: u32,
    /// wgpu's bound on one allocation.
    pub max_buffer_size: u64,
    /// Largest storage binding.
    pub max_storage_buffer_binding_size: u64,
}

/// The memory study (Fig. 8).
#[derive(Clone, Debug, Serialize)]
pub struct MemoryTable {
    /// Limits of the device the table was checked against.
    pub limits: LimitsUsed,
    /// PEM sets: faces 128 and 256, [`MEMORY_PEM_FORMAT`], per N.
    pub pems: Vec<PemMemoryRow>,
    /// Shadow maps: 64² to 1024², [`MEMORY_SHADOW_FORMATS`], per N.
    pub shadow_maps: Vec<ShadowMemoryRow>,
}

fn paper_pem_mib(face: usize, lights: usize) -> Option<f64> {
    let row = PAPER_MEMORY_LIGHTS.iter().position(|&n| n == lights)?;
    PAPER_PEM_MIB
        .iter()
        .find(|(f, _)| *f == face)
        .map(|(_, v)| v[row])
}

fn paper_vsm_mib(size: u32, format: ShadowFormat, lights: usize) -> Option<f64> {
    if format != ShadowFormat::Rg16f {
        return None;
    }
    PAPER_VSM_MIB_ONE_LIGHT
        .iter()
        .find(|(s, _)| *s == size)
        .map(|(_, v)| v * lights as f64)
}

/// One texture of `bytes` against wgpu's bound on one allocation, `max_buffer_size` (the
/// bound `pem_layout` puts on the PEM texture; wgpu reports no texture-memory limit).
fn one_allocation(what: &str, bytes: u64, limits: &wgpu::Limits) -> Result<(), String> {
    if bytes > limits.max_buffer_size {
        Err(format!(
            "the {what} needs {bytes} bytes in one allocation, but the device's \
             max_buffer_size is {}",
            limits.max_buffer_size
        ))
    } else {
        Ok(())
    }
}

/// The memory table (module docs) for a device with `limits`, from the renderer's own layout
/// functions; nothing is allocated.
pub fn memory_table(limits: &wgpu::Limits) -> MemoryTable {
    let mut pems = Vec::new();
    for (face, _) in PAPER_PEM_MIB {
        for n in PAPER_MEMORY_LIGHTS {
            let bytes = n as u64 * bytes_per_pem(face, MEMORY_PEM_FORMAT);
            let layout = pem_layout(limits, face, n, MEMORY_PEM_FORMAT);
            let mib = bytes as f64 / MIB;
            let paper = paper_pem_mib(face, n);
            pems.push(PemMemoryRow {
                lights: n,
                face,
                format: MEMORY_PEM_FORMAT,
                bytes,
                mib,
                device_bytes: layout.as_ref().ok().map(|l| l.device_bytes()),
                paper_mib: paper,
                ratio_to_paper: paper.map(|p| mib / p),
                fits: layout.is_ok(),
                reason: layout.err().map(|e| e.to_string()),
            });
        }
    }
    let mut shadow_maps = Vec::new();
    for format in MEMORY_SHADOW_FORMATS {
        for (size, _) in PAPER_VSM_MIB_ONE_LIGHT {
            for n in SHADOW_MEMORY_LIGHTS {
                let settings = ShadowSettings {
                    map_size: size,
                    format,
                    ..ShadowSettings::default()
                };
                let moments_bytes = n as u64 * (size as u64).pow(2) * texel_bytes(format);
                let planned = plan_shadows(limits, n, &settings, ShadowStrategy::default())
                    .map_err(|e| e.to_string())
                    .map(|plan| plan_bytes(&plan, &settings))
                    .and_then(|(depth, moments, scratch)| {
                        one_allocation("shadow moments array", moments, limits)?;
                        one_allocation("shadow depth page array", depth, limits)?;
                        Ok((depth, moments, scratch))
                    });
                let moments_mib = moments_bytes as f64 / MIB;
                let paper = paper_vsm_mib(size, format, n);
                let ok = planned.as_ref().ok().copied();
                shadow_maps.push(ShadowMemoryRow {
                    lights: n,
                    map_size: size,
                    format,
                    moments_bytes,
                    moments_mib,
                    depth_bytes: ok.map(|b| b.0),
                    scratch_bytes: ok.map(|b| b.2),
                    total_bytes: ok.map(|(d, m, s)| d + m + s),
                    atlas_bytes: ok.map(|(d, m, _)| d + m),
                    paper_mib: paper,
                    ratio_to_paper: paper.map(|p| moments_mib / p),
                    fits: planned.is_ok(),
                    reason: planned.err(),
                });
            }
        }
    }
    MemoryTable {
        limits: LimitsUsed {
            max_texture_array_layers: limits.max_texture_array_layers,
            max_texture_dimension_2d: limits.max_texture_dimension_2d,
            max_buffer_size: limits.max_buffer_size,
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        },
        pems,
        shadow_maps,
    }
}

/// One entry of the sparse memory table: what the renderer's sparse PEMs take for the run's
/// environment (they depend on where its regions fall, unlike the dense layout).
#[derive(Clone, Debug, Serialize)]
pub struct SparseMemoryRow {
    /// Number of PEMs.
    pub lights: usize,
    /// Face size.
    pub face: usize,
    /// Texel format.
    pub format: PemFormat,
    /// Texels stored.
    pub texels: usize,
    /// Bytes on the device: texels, pages, factors ([`pemlight_gpu::pem::sparse::sparse_bytes`]).
    pub bytes: u64,
    /// `bytes` in MiB.
    pub mib: f64,
    /// `bytes` over one full-MIP cube of the same face size in the same format.
    pub cubes: f64,
    /// The dense layout of the same set, MiB.
    pub dense_mib: f64,
    /// The paper's Fig. 8 value, MiB, where it has one.
    pub paper_mib: Option<f64>,
}

/// The sparse memory table of the environment `source` at faces of 128² and 256²
/// ([`SPARSE_MEMORY_LIGHTS`]; under `quick` faces of 128² and N ≤ 256 only): each set is cut
/// and built on the CPU, nothing is allocated on the device.
pub(crate) fn sparse_memory(
    source: &EnvSource,
    split: SplitMode,
    spec: &PyramidSpec,
    format: PemFormat,
    quick: bool,
) -> anyhow::Result<Vec<SparseMemoryRow>> {
    let mut rows = Vec::new();
    for (face, _) in PAPER_PEM_MIB.into_iter().take(if quick { 1 } else { 2 }) {
        let (cube, _) = load_environment(
            source,
            &EnvOptions {
                face_size: face,
                rotate_deg: 0.0,
                scale: 1.0,
                sanitize: false,
            },
        )
        .context("environment of the sparse memory table")?;
        for n in SPARSE_MEMORY_LIGHTS
            .into_iter()
            .filter(|&n| !quick || n <= 256)
        {
            let lights = match median_cut(&cube, n, split) {
                Ok(l) => l,
                Err(MedianCutError::TooManyLights { .. }) => continue,
                Err(e) => return Err(e).context("median cut of the sparse memory table"),
            };
            let set = build_sparse_pems(&cube, &lights.region_map(), n, spec)?;
            let bytes =
                pemlight_gpu::pem::sparse::sparse_bytes(set.texel_count(), n, set.levels, format);
            let cube_bytes = bytes_per_pem(face, format);
            rows.push(SparseMemoryRow {
                lights: n,
                face,
                format,
                texels: set.texel_count(),
                bytes,
                mib: bytes as f64 / MIB,
                cubes: bytes as f64 / cube_bytes as f64,
                dense_mib: (n as u64 * cube_bytes) as f64 / MIB,
                paper_mib: paper_pem_mib(face, n),
            });
        }
    }
    Ok(rows)
}

/// wgpu's default limits: 256 layers hold 42 PEMs (6 layers each), 256 MiB per allocation.
#[cfg(test)]
pub(crate) fn small_limits() -> wgpu::Limits {
    wgpu::Limits::default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The PEM bytes are the full MIP chain of six RGBA16F faces, worked out by hand here; the
    /// paper's RG16F VSM column is reproduced exactly; what exceeds the limits is marked.
    #[test]
    fn memory_table_matches_hand_counts_and_limits() {
        let limits = small_limits();
        let t = memory_table(&limits);
        assert_eq!(t.pems.len(), 2 * PAPER_MEMORY_LIGHTS.len());
        // One PEM of 128² faces: 6 faces × (128² + 64² + … + 1²) texels × 8 bytes.
        let chain_128: u64 = (0..=7).map(|l| (128u64 >> l).pow(2)).sum();
        assert_eq!(chain_128, 21845);
        let one = t
            .pems
            .iter()
            .find(|p| p.face == 128 && p.lights == 1)
            .unwrap();
        assert_eq!(one.bytes, 6 * chain_128 * 8);
        assert!(one.fits && one.reason.is_none());
        assert_eq!(one.paper_mib, Some(1.5));
        let p12 = t
            .pems
            .iter()
            .find(|p| p.face == 256 && p.lights == 12)
            .unwrap();
        let chain_256: u64 = (0..=8).map(|l| (256u64 >> l).pow(2)).sum();
        assert_eq!(p12.bytes, 12 * 6 * chain_256 * 8);
        // 64 PEMs need 384 layers, more than the 256 of the default limits.
        let p64 = t
            .pems
            .iter()
            .find(|p| p.face == 128 && p.lights == 64)
            .unwrap();
        assert!(!p64.fits);
        assert!(p64
            .reason
            .as_deref()
            .unwrap()
            .contains("max_texture_array_layers"));
        for m in t
            .shadow_maps
            .iter()
            .filter(|m| m.format == ShadowFormat::Rg16f)
        {
            let paper_bytes = m.paper_mib.unwrap() * MIB;
            assert_eq!(m.moments_bytes as f64, paper_bytes, "{m:?}");
        }
        let rg32 = t
            .shadow_maps
            .iter()
            .find(|m| m.format == ShadowFormat::Rg32f && m.map_size == 512 && m.lights == 12)
            .unwrap();
        assert_eq!(rg32.moments_bytes, 12 * 512 * 512 * 8);
        assert!(rg32.paper_mib.is_none() && rg32.fits);
        // 256 maps of 1024² in rg32f are 2 GiB in one texture, above 256 MiB.
        let big = t
            .shadow_maps
            .iter()
            .find(|m| m.format == ShadowFormat::Rg32f && m.map_size == 1024 && m.lights == 256)
            .unwrap();
        assert!(!big.fits && big.total_bytes.is_none());
        assert!(
            big.reason.as_deref().unwrap().contains("max_buffer_size"),
            "{big:?}"
        );
    }
}
