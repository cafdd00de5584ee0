//! Build-time benchmark of PEM sets on the CPU ([`pemlight_core::pem::build_pems`]) and the
//! GPU ([`GpuPemSet::build`], including the wait for the device to finish), and the bytes
//! they occupy (`crates/study/benches/pem_build.rs` runs it).
//!
//! Timings are reported, never asserted (docs/design.md, "Testing without a GPU").

use pemlight_core::cube::texel_centre;
use pemlight_core::pem::{build_pems, level_count, FilterKind, PyramidSpec, Weighting};
use pemlight_core::{CubeMap, Face, Rgb};
use pemlight_gpu::context::{AdapterReport, GpuContext};
use pemlight_gpu::pem::{pem_layout, GpuPemSet, PemFormat};
use pemlight_gpu::GpuError;
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Face sizes (powers of two).
    pub faces: Vec<usize>,
    /// Numbers of PEMs.
    pub lights: Vec<usize>,
    /// Timed runs per case (the median is reported); one untimed warm-up run precedes them.
    pub runs: usize,
    /// GPU texture format; the CPU builds with the matching precision.
    pub format: PemFormat,
    /// Filter and weighting of the pyramid.
    pub filter: FilterKind,
    /// Texel weighting.
    pub weighting: Weighting,
    /// Whether to time the CPU builder.
    pub cpu: bool,
}

impl Default for BenchConfig {
    /// The default grid: N = 6, 24, 64, 256 at faces 128 and 256, three runs, RGBA16F, the
    /// paper's square-root-cosine filter, solid-angle weighting, CPU and GPU.
    fn default() -> Self {
        BenchConfig {
            faces: vec![128, 256],
            lights: vec![6, 24, 64, 256],
            runs: 3,
            format: PemFormat::Rgba16Float,
            filter: FilterKind::SqrtCos,
            weighting: Weighting::SolidAngle,
            cpu: true,
        }
    }
}

/// One measured (or skipped) case.
#[derive(Clone, Debug, Serialize)]
pub struct BenchEntry {
    /// `cpu` or `gpu`.
    pub builder: &'static str,
    /// Face size.
    pub face: usize,
    /// Number of PEMs.
    pub lights: usize,
    /// Seconds of each timed run.
    pub seconds: Vec<f64>,
    /// Median of `seconds`; `None` when skipped.
    pub median_s: Option<f64>,
    /// Bytes of the built PEMs: the GPU texture, or the CPU pyramids' `f32` RGB texels.
    pub bytes: u64,
    /// Bytes of everything the GPU set allocates (texture, uploads, tables); 0 on the CPU.
    pub device_bytes: u64,
    /// Why the case was not measured (a device limit, out of memory).
    pub skipped: Option<String>,
}

/// The whole benchmark, as written to JSON.
#[derive(Clone, Debug, Serialize)]
pub struct PemBuildReport {
    /// The GPU adapter, `None` when run without one.
    pub adapter: Option<AdapterReport>,
    /// CPU threads available to the CPU builder (rayon).
    pub cpu_threads: usize,
    /// GPU texture format.
    pub format: PemFormat,
    /// Filter name.
    pub filter: String,
    /// Texel weighting.
    pub weighting: Weighting,
    /// Timed runs per case.
    pub runs: usize,
    /// One entry per builder, face and light count.
    pub entries: Vec<BenchEntry>,
}

/// A deterministic sky: a smooth gradient over the sphere plus a sun of 5·10⁴ (below
/// half-float's maximum, so that the CPU's half-precision build stays finite) spanning a few
/// texels. The content does not change the work of either builder.
pub fn bench_cube(face: usize) -> CubeMap {
    let sun = Rgb::new(5.0e4, 4.5e4, 4.0e4);
    let mut cube = CubeMap::from_fn(face, |f, x, y| {
        let d = f
            .direction(texel_centre(x, face), texel_centre(y, face))
            .normalize();
        let sky = 0.5 + 0.5 * d.y;
        Rgb::new(0.2 + sky, 0.3 + sky, 0.5 + 1.5 * sky)
    });
    let c = face / 2;
    for y in c.saturating_sub(1)..(c + 1).min(face) {
        for x in c.saturating_sub(1)..(c + 1).min(face) {
            *cube.get_mut(Face::PosZ, x, y) = sun;
        }
    }
    cube
}

/// `n` compact regions of nearly equal texel count: texel `i` of the `6·S²` in
/// [`CubeMap::index`] order belongs to region `i·n / 6S²` (bands of rows, like the blocks of a
/// median cut).
pub fn bench_regions(face: usize, n: usize) -> Vec<u32> {
    let total = 6 * face * face;
    (0..total).map(|i| (i * n / total) as u32).collect()
}

fn median(v: &[f64]) -> Option<f64> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => None,
        n if n % 2 == 1 => Some(s[n / 2]),
        n => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

fn skipped(builder: &'static str, face: usize, lights: usize, why: String) -> BenchEntry {
    BenchEntry {
        builder,
        face,
        lights,
        seconds: Vec::new(),
        median_s: None,
        bytes: 0,
        device_bytes: 0,
        skipped: Some(why),
    }
}

/// Runs the benchmark of `config` on the CPU (if `config.cpu`) and on `ctx` (if given).
/// Cases beyond the device's limits or memory, or that the adapter cannot build at all, are
/// recorded as skipped with the reason;
/// progress goes to the `tracing` log.
///
/// Errors: only device failures other than limits and memory (a lost device, a mapping
/// failure), which end the run.
pub fn bench_pem_build(
    ctx: Option<&GpuContext>,
    config: &BenchConfig,
) -> Result<PemBuildReport, GpuError> {
    let spec = PyramidSpec {
        taps: config.filter.taps(),
        weighting: config.weighting,
        storage: config.format.storage(),
    };
    let mut entries = Vec::new();
    for &face in &config.faces {
        let cube = bench_cube(face);
        let texels: u64 = (0..level_count(face))
            .map(|l| 6 * ((face >> l) as u64).pow(2))
            .sum();
        for &lights in &config.lights {
            let regions = bench_regions(face, lights);
            if config.cpu {
                let mut seconds = Vec::with_capacity(config.runs);
                drop(build_pems(&cube, &regions, lights, &spec));
                for _ in 0..config.runs {
                    let t = Instant::now();
                    let pems = build_pems(&cube, &regions, lights, &spec);
                    seconds.push(t.elapsed().as_secs_f64());
                    drop(pems);
                }
                tracing::info!(face, lights, ?seconds, "cpu pem build");
                entries.push(BenchEntry {
                    builder: "cpu",
                    face,
                    lights,
                    median_s: median(&seconds),
                    seconds,
                    bytes: lights as u64 * texels * 12,
                    device_bytes: 0,
                    skipped: None,
                });
            }
            let Some(ctx) = ctx else { continue };
            if let Err(e) = pem_layout(&ctx.device.limits(), face, lights, config.format) {
                entries.push(skipped("gpu", face, lights, e.to_string()));
                continue;
            }
            let mut set = match GpuPemSet::new(ctx, face, lights, config.format) {
                Ok(set) => set,
                Err(
                    e @ (GpuError::OutOfMemory { .. }
                    | GpuError::LightsExceedLimit { .. }
                    | GpuError::Unsupported { .. }),
                ) => {
                    entries.push(skipped("gpu", face, lights, e.to_string()));
                    continue;
                }
                Err(e) => return Err(e),
            };
            set.build(ctx, &cube, &regions, &spec)?;
            ctx.wait()?;
            let mut seconds = Vec::with_capacity(config.runs);
            for _ in 0..config.runs {
                let t = Instant::now();
                set.build(ctx, &cube, &regions, &spec)?;
                ctx.wait()?;
                seconds.push(t.elapsed().as_secs_f64());
            }
            tracing::info!(face, lights, ?seconds, "gpu pem build");
            entries.push(BenchEntry {
                builder: "gpu",
                face,
                lights,
                median_s: median(&seconds),
                seconds,
                bytes: set.bytes(),
                device_bytes: set.layout().device_bytes(),
                skipped: None,
            });
        }
    }
    Ok(PemBuildReport {
        adapter: ctx.map(|c| c.info.clone()),
        cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        format: config.format,
        filter: config.filter.name(),
        weighting: config.weighting,
        runs: config.runs,
        entries,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    /// Every region gets texels, and their counts differ by at most one.
    #[test]
    fn bench_regions_are_nearly_equal() {
        let map = bench_regions(8, 6 * 8 + 1);
        let mut counts = vec![0usize; 49];
        for r in map {
            counts[r as usize] += 1;
        }
        let (lo, hi) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
        assert!(*lo > 0 && hi - lo <= 1, "{counts:?}");
    }

    #[test]
    fn bench_cube_has_a_sun_below_half_max() {
        let c = bench_cube(16);
        let max = c.data.iter().map(|t| t.max_element()).fold(0.0, f32::max);
        assert_eq!(max, 5.0e4);
        assert!(max < half::f16::MAX.to_f32());
    }
}
