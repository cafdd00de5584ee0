//! The PEM rebuild for a new environment: the median cut, the sparse pages on the CPU, the
//! renderer's sparse GPU set, and the dense GPU and CPU builds where they fit (module docs of
//! [`super`]).

use super::{median, BenchSettings, CPU_REBUILD_BUDGET_BYTES, DENSE_GPU_REBUILD_BUDGET_BYTES};
use anyhow::Context;
use pemlight_core::median_cut::{median_cut, MedianCutError};
use pemlight_core::pem::{build_pems, build_sparse_pems, level_count, PyramidSpec};
use pemlight_core::CubeMap;
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::pem::{bytes_per_pem, pem_layout, GpuPemSet, GpuSparsePems};
use serde::Serialize;
use std::time::Instant;

/// The PEM rebuild for a new environment at one N and face size.
#[derive(Clone, Debug, Serialize)]
pub struct RebuildRow {
    /// Number of PEMs.
    pub lights: usize,
    /// Face size.
    pub face: usize,
    /// Median cut of the new environment and its region map (CPU), ms.
    pub median_cut_ms: Option<f64>,
    /// Median CPU build of the sparse pages ([`build_sparse_pems`]), ms.
    pub sparse_build_ms: Option<f64>,
    /// Every timed sparse CPU build, ms.
    pub sparse_runs_ms: Vec<f64>,
    /// Median rebuild of the renderer's sparse GPU set ([`GpuSparsePems::build`]: the pages,
    /// their upload, waited for), ms.
    pub sparse_gpu_ms: Option<f64>,
    /// Every timed sparse GPU rebuild, ms.
    pub sparse_gpu_runs_ms: Vec<f64>,
    /// Why the sparse GPU rebuild was not measured.
    pub sparse_skipped: Option<String>,
    /// Texels the sparse set stores.
    pub sparse_texels: usize,
    /// Bytes of the sparse GPU set (texels, pages, factors).
    pub sparse_bytes: u64,
    /// Median dense GPU build ([`GpuPemSet::build`], waited for), ms.
    pub gpu_build_ms: Option<f64>,
    /// Every timed dense GPU build, ms.
    pub gpu_runs_ms: Vec<f64>,
    /// Why the dense GPU build was not measured.
    pub gpu_skipped: Option<String>,
    /// Median dense CPU build ([`build_pems`]), ms.
    pub cpu_build_ms: Option<f64>,
    /// Every timed dense CPU build, ms.
    pub cpu_runs_ms: Vec<f64>,
    /// Why the dense CPU build was not measured.
    pub cpu_skipped: Option<String>,
    /// Bytes of the dense GPU set's texture.
    pub gpu_bytes: u64,
    /// Bytes of the dense CPU's `f32` pyramids.
    pub cpu_bytes: u64,
}

/// Milliseconds since `t`.
pub(crate) fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Bytes of the CPU builder's `f32` RGB pyramids of `n` PEMs with faces of `face`.
fn cpu_pyramid_bytes(face: usize, n: usize) -> u64 {
    let texels: u64 = (0..level_count(face))
        .map(|l| 6 * ((face >> l) as u64).pow(2))
        .sum();
    n as u64 * texels * std::mem::size_of::<pemlight_core::Rgb>() as u64
}

/// Median of `runs` timed calls of `f` after `warm` untimed ones, with every time, ms.
fn timed<T>(
    runs: usize,
    warm: usize,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<(Option<f64>, Vec<f64>)> {
    for _ in 0..warm {
        f()?;
    }
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        let v = f()?;
        times.push(ms_since(t));
        drop(v);
    }
    Ok((median(&times), times))
}

/// The rebuild of one N for the environment `new_cube` (module docs): the median cut, the
/// sparse pages on the CPU, the renderer's sparse GPU set, and the dense GPU and CPU builds
/// where they fit the device and the bench's budgets.
pub(crate) fn rebuild(
    ctx: &GpuContext,
    new_cube: &CubeMap,
    n: usize,
    spec: &PyramidSpec,
    s: &BenchSettings,
) -> anyhow::Result<RebuildRow> {
    let face = new_cube.size;
    let mut row = RebuildRow {
        lights: n,
        face,
        median_cut_ms: None,
        sparse_build_ms: None,
        sparse_runs_ms: Vec::new(),
        sparse_gpu_ms: None,
        sparse_gpu_runs_ms: Vec::new(),
        sparse_skipped: None,
        sparse_texels: 0,
        sparse_bytes: 0,
        gpu_build_ms: None,
        gpu_runs_ms: Vec::new(),
        gpu_skipped: None,
        cpu_build_ms: None,
        cpu_runs_ms: Vec::new(),
        cpu_skipped: None,
        gpu_bytes: n as u64 * bytes_per_pem(face, s.pem_format),
        cpu_bytes: cpu_pyramid_bytes(face, n),
    };
    let t = Instant::now();
    let regions = match median_cut(new_cube, n, s.split) {
        Ok(lights) => lights.region_map(),
        Err(e @ MedianCutError::TooManyLights { .. }) => {
            row.sparse_skipped = Some(e.to_string());
            row.gpu_skipped = Some(e.to_string());
            row.cpu_skipped = Some(e.to_string());
            return Ok(row);
        }
        Err(e) => return Err(e).context("median cut of the rebuild's environment"),
    };
    row.median_cut_ms = Some(ms_since(t));

    (row.sparse_build_ms, row.sparse_runs_ms) = timed(s.rebuild_runs, 0, || {
        build_sparse_pems(new_cube, &regions, n, spec).context("sparse PEM build")
    })?;
    match GpuSparsePems::build(ctx, new_cube, &regions, n, spec, s.pem_format) {
        Ok(set) => {
            row.sparse_texels = set.texel_count();
            row.sparse_bytes = set.bytes();
            drop(set);
            (row.sparse_gpu_ms, row.sparse_gpu_runs_ms) = timed(s.rebuild_runs, 0, || {
                let set = GpuSparsePems::build(ctx, new_cube, &regions, n, spec, s.pem_format)?;
                ctx.wait()?;
                Ok(set)
            })?;
        }
        Err(e) => row.sparse_skipped = Some(e.to_string()),
    }

    let fits = pem_layout(&ctx.device.limits(), face, n, s.pem_format)
        .map_err(|e| e.to_string())
        .and_then(|_| {
            if row.gpu_bytes > DENSE_GPU_REBUILD_BUDGET_BYTES {
                Err(format!(
                    "the dense set would take {:.2} GiB, above the bench's budget of {:.0} GiB",
                    row.gpu_bytes as f64 / (1u64 << 30) as f64,
                    DENSE_GPU_REBUILD_BUDGET_BYTES as f64 / (1u64 << 30) as f64
                ))
            } else {
                Ok(())
            }
        });
    match fits.and_then(|_| GpuPemSet::new(ctx, face, n, s.pem_format).map_err(|e| e.to_string())) {
        Ok(mut set) => {
            (row.gpu_build_ms, row.gpu_runs_ms) = timed(s.rebuild_runs, 1, || {
                set.build(ctx, new_cube, &regions, spec)?;
                ctx.wait()?;
                Ok(())
            })?;
        }
        Err(reason) => row.gpu_skipped = Some(reason),
    }
    if row.cpu_bytes > CPU_REBUILD_BUDGET_BYTES {
        row.cpu_skipped = Some(format!(
            "the CPU pyramids would take {:.2} GiB, above the bench's budget of {:.0} GiB",
            row.cpu_bytes as f64 / (1u64 << 30) as f64,
            CPU_REBUILD_BUDGET_BYTES as f64 / (1u64 << 30) as f64
        ));
    } else {
        (row.cpu_build_ms, row.cpu_runs_ms) = timed(s.rebuild_runs, 0, || {
            Ok(build_pems(new_cube, &regions, n, spec))
        })?;
    }
    Ok(row)
}
