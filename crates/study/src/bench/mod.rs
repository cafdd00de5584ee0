//! The performance study of the paper's §5 (Knuth et al. 2014, Figs. 7–8), `pemlight bench`.
//!
//! Three measurements, one report ([`BenchReport`]; the tool prints [`text_report`] and writes
//! the report as JSON, [`csv_text`] and [`plot_image`] with `--json`, `--csv`, `--png`):
//!
//! 1. **Frame time against N** for each scene (`--scene teapot|dragon|FILE`, default both
//!    data scenes) and render mode (`--mode single|paper-multipass|both`): for every N of
//!    `--lights`, one [`Lighting`](pemlight_gpu::render::Lighting) (median cut, GPU PEMs, calibration) is built and shared by
//!    all scenes and modes; a [`Renderer`](pemlight_gpu::render::Renderer) renders `--warmup` untimed frames, then `--frames`
//!    K timed ones, and the report gives the **median** of the K frames of each quantity.
//!    A frame is split into the renderer's pass categories ([`Frame::passes`](pemlight_gpu::render::Frame::passes)): *shadow
//!    render* (the N light views), *blur* (the moment blur), *shading* (all shading passes),
//!    and *other* = the frame's CPU wall time minus those three (the depth pre-pass, uniform
//!    updates, encoding, submission and the read-back), so that the four add up to the
//!    frame's wall time. The pass times are GPU timestamps where the device has them, else
//!    per-category wall times, and the report says which ([`TimeSource`]). Each quantity's
//!    median is taken on its own, so the medians need not add up exactly.
//! 2. **Memory** (Fig. 8): the bytes the renderer allocates for the PEMs (faces of 128² and
//!    256², `rgba16float`, full MIP chain: [`pem_layout`](pemlight_gpu::pem::pem_layout)) and for the variance shadow maps
//!    (64² to 1024², `rg16f` and `rg32f`: [`plan_shadows`](pemlight_gpu::render::shadow::plan_shadows) and [`plan_bytes`](pemlight_gpu::render::shadow::plan_bytes)) for the
//!    paper's N = 1, 12, 32, 64, 128, 256, beside the paper's numbers. Nothing is allocated:
//!    the sizes come from the same layout functions the allocations use, checked against
//!    this device's limits; a case the device refuses is reported as not fitting, with the
//!    limit. The paper's "MB" are MiB (2²⁰ bytes): its VSM column is exactly `size²·4` bytes.
//!    Beside it, the **sparse memory table**: the bytes of the renderer's sparse PEMs
//!    ([`GpuSparsePems`](pemlight_gpu::pem::GpuSparsePems)) for this run's environment at faces of 128² and 256², N = 1 … 4096,
//!    as a multiple of one full-MIP cube (cut and built on the CPU, nothing allocated).
//! 3. **PEM rebuild for a new environment**: at each N of `--rebuild-lights` (default
//!    `--lights`) and face of `--rebuild-faces` (default `--face`), the environment rotated by
//!    [`REBUILD_ROTATION_DEG`] about +Y is cut again (median cut, on the CPU) and its PEMs
//!    built: the sparse pages on the CPU ([`build_sparse_pems`](pemlight_core::pem::build_sparse_pems)), the renderer's sparse GPU
//!    set ([`GpuSparsePems::build`](pemlight_gpu::pem::GpuSparsePems::build): pages, upload, wait), and for comparison the dense GPU set
//!    ([`GpuPemSet::build`](pemlight_gpu::pem::GpuPemSet::build), waited for, after one untimed build, where it fits the device and
//!    [`DENSE_GPU_REBUILD_BUDGET_BYTES`]) and the dense CPU pyramids ([`build_pems`](pemlight_core::pem::build_pems), within
//!    [`CPU_REBUILD_BUDGET_BYTES`]), each the median of `--rebuild-runs` runs. `--no-frames`
//!    skips section 1, for a memory and rebuild run.
//!
//! The scenes: `teapot` is `$PEMLIGHT_DATA/mesh/teapot.obj`, `dragon` is
//! `$PEMLIGHT_DATA/mesh/dragon_vrip_res3.ply` (the data folder from the environment variable
//! [`DATA_ENV`](crate::data::DATA_ENV), default [`DEFAULT_DATA_DIR`](crate::data::DEFAULT_DATA_DIR) relative to the working directory); any other
//! value is a mesh file (`.obj`, `.ply`, `.gltf`, `.glb`) or a scene file (`.toml`). Each is
//! framed by the automatic camera at `--size`, on the default ground plane, with its own or
//! the default material; the environment is always `--env` (the scene file's is not used), at
//! `--face`. Every other render setting is the renderer's default (global median cut, the
//! paper's square-root-cosine filter, PEM shadows with blur, the atlas shadow strategy).
//!
//! `--quick` is a run for software Vulkan (lavapipe on two cores) that takes well under a
//! few minutes: [`QUICK`] (160×120, N ∈ {6, 24}, 3 frames after 1 warm-up, the teapot only,
//! faces of 64², shadow maps of 64², one rebuild run). The small maps matter most: on a
//! software rasteriser the moment blur dominates a frame, and its cost grows with the map's
//! area times the kernel radius (which grows with the map's size too). When the data folder
//! lacks the teapot it falls back to the built-in scene (the trefoil knot) and says so.
//! Flags given explicitly win over `--quick`.
//!
//! Cases that exceed the device (too many texture layers or bytes for N PEMs or shadow maps,
//! out of memory) are recorded as skipped with the reason, like the paper's curves that bend
//! where memory runs out; anything else is an error. Timings are reported, never asserted.
//!
//! **As a library**: [`BenchSettings::resolve`] turns a [`BenchRequest`] (the flags, each
//! optional) into the settings; [`BenchInputs::load`] loads the scenes and the environment;
//! [`run`] measures, reports its progress through a callback ([`BenchProgress`]) and returns
//! the report. Nothing here writes a file.

use anyhow::bail;
use pemlight_core::median_cut::{MedianCutError, SplitMode};
use pemlight_core::scene::file::{MAX_IMAGE_SIDE, MIN_SHADOW_MAP_SIZE};
use pemlight_core::scene::settings::{
    RenderMode, RenderSettings, ShadowFormat, ShadowMode, DEFAULT_PEMS_PER_PASS,
    DEFAULT_SHADOW_MAP_SIZE,
};
use pemlight_gpu::pem::PemFormat;
use pemlight_gpu::render::{RenderError, ShadowStrategy, TimeSource};
use pemlight_gpu::GpuError;
use serde::Serialize;
use std::path::{Path, PathBuf};

mod frames;
mod memory;
mod rebuild;
mod report;
mod run;

pub use frames::{lights_ratios, ratios, FrameRow, LightsRatioRow, PassBreakdown, RatioRow};
pub use memory::{
    memory_table, LimitsUsed, MemoryTable, PemMemoryRow, ShadowMemoryRow, SparseMemoryRow,
};
pub use rebuild::RebuildRow;
pub use report::{
    csv_rows, csv_text, plot_curves, plot_image, text_report, BenchCsvRow, BenchReport, SceneInfo,
};
pub use run::{run, BenchInputs, BenchProgress};

/// Default `--lights`: doublings from 6 (the paper's smallest per-face split) to 768, past
/// the paper's knee at about 170 lights.
pub const DEFAULT_LIGHTS: [usize; 8] = [6, 12, 24, 48, 96, 192, 384, 768];
/// Default `--frames`: timed frames per case.
pub const DEFAULT_FRAMES: usize = 10;
/// Most `--frames` and `--warmup` per case: at the renderer's slowest (seconds per frame
/// on a software rasteriser at full size) a day's run; a larger count is a typo.
pub const MAX_FRAMES: usize = 100_000;

/// Most `--rebuild-runs`.
pub const MAX_REBUILD_RUNS: usize = 10_000;

/// Most `--pems-per-pass` (and most `--lights` of one case): no device binds more than
/// 2¹⁶ array layers, so larger values can only fail later.
pub const MAX_PEMS_PER_PASS: usize = 1 << 16;

/// Most lights of one case ([`MAX_PEMS_PER_PASS`]'s reason).
pub const MAX_LIGHTS: usize = 1 << 16;

/// Default `--warmup`: untimed frames before the timed ones (pipeline caches, first-use
/// allocations).
pub const DEFAULT_WARMUP: usize = 2;
/// Default `--face`: the smaller PEM face of the paper's Fig. 8, so that the default sweep's
/// PEM sets stay below 1 GiB up to N = 768.
pub const DEFAULT_FACE: usize = 128;
/// Default `--rebuild-runs`.
pub const DEFAULT_REBUILD_RUNS: usize = 3;
/// Rotation about +Y, degrees, that turns the bench environment into the "new" one whose
/// PEMs are rebuilt: the same map seen from a quarter turn, so every region moves.
pub const REBUILD_ROTATION_DEG: f32 = 90.0;
/// Largest size of the CPU rebuild's `f32` pyramids (12 bytes a texel); larger cases are
/// skipped with the reason rather than risk exhausting the host's memory.
pub const CPU_REBUILD_BUDGET_BYTES: u64 = 2 << 30;
/// Largest dense GPU set the rebuild section allocates for comparison; larger ones are
/// skipped with the reason (they take tens of seconds a build on a software rasteriser).
pub const DENSE_GPU_REBUILD_BUDGET_BYTES: u64 = 1 << 30;

/// The paper's Fig. 8 rows: numbers of lights.
pub const PAPER_MEMORY_LIGHTS: [usize; 6] = [1, 12, 32, 64, 128, 256];
/// The paper's Fig. 8 PEM columns (`GL_RGBA16F` cube maps with MIP maps), MiB, per face size,
/// one value per row of [`PAPER_MEMORY_LIGHTS`].
pub const PAPER_PEM_MIB: [(usize, [f64; 6]); 2] = [
    (128, [1.5, 18.0, 48.0, 96.0, 192.0, 384.0]),
    (256, [6.0, 72.0, 192.0, 384.0, 768.0, 1536.0]),
];
/// The paper's Fig. 8 VSM columns (`GL_RG16F`) for one light, MiB, per map size; the table is
/// linear in N.
pub const PAPER_VSM_MIB_ONE_LIGHT: [(u32, f64); 5] = [
    (64, 0.015625),
    (128, 0.0625),
    (256, 0.25),
    (512, 1.0),
    (1024, 4.0),
];
/// The PEM format of the memory table (the paper's `GL_RGBA16F`).
pub const MEMORY_PEM_FORMAT: PemFormat = PemFormat::Rgba16Float;
/// The shadow formats of the memory table: the paper's `rg16f`, then the renderer's default.
pub const MEMORY_SHADOW_FORMATS: [ShadowFormat; 2] = [ShadowFormat::Rg16f, ShadowFormat::Rg32f];
/// The numbers of lights of the shadow-map memory table: the paper's rows, then the counts
/// the atlas makes possible.
pub const SHADOW_MEMORY_LIGHTS: [usize; 8] = [1, 12, 32, 64, 128, 256, 1024, 4096];

/// Pass categories of [`Frame::passes`] (see `pemlight_gpu::render::PassTime::name`).
pub(crate) const SHADOW_RENDER: &str = "shadow render";
pub(crate) const SHADOW_BLUR: &str = "shadow blur";
pub(crate) const SHADING: &str = "shading";
pub(crate) const DEPTH_PREPASS: &str = "depth pre-pass";
pub(crate) const READ_BACK: &str = "read-back";

/// Bytes in a MiB, the paper's "MB".
pub(crate) const MIB: f64 = (1u64 << 20) as f64;

/// Numbers of lights of the sparse memory table: the paper's Fig. 8 rows and beyond.
pub const SPARSE_MEMORY_LIGHTS: [usize; 8] = [1, 12, 32, 64, 128, 256, 1024, 4096];

/// Default `--shadows`.
pub const DEFAULT_SHADOWS: [ShadowMode; 2] = [ShadowMode::Regions, ShadowMode::Lights];

/// The serde name of a shadow mode (`regions`, `paper`, …).
pub fn shadows_name(m: ShadowMode) -> String {
    serde_json::to_value(m)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// `v` without repeats, in first-seen order.
fn dedup<T: PartialEq>(v: Vec<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(v.len());
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// The flags of `pemlight bench` (module docs), each `None` (or empty, or `false`) when left
/// out: it then takes the value of [`QUICK`] under `quick`, else its documented default.
#[derive(Clone, Debug, Default)]
pub struct BenchRequest {
    /// `--scene` values: `teapot`, `dragon` or files.
    pub scenes: Vec<String>,
    /// `--lights`.
    pub lights: Option<Vec<usize>>,
    /// `--size`, pixels.
    pub size: Option<(u32, u32)>,
    /// `--frames`.
    pub frames: Option<usize>,
    /// `--warmup`.
    pub warmup: Option<usize>,
    /// `--shadows`.
    pub shadows: Option<Vec<ShadowMode>>,
    /// The render modes of `--mode` (default both, single first).
    pub modes: Option<Vec<RenderMode>>,
    /// `--quick`.
    pub quick: bool,
    /// `--env`: a file or `default`.
    pub env: Option<String>,
    /// `--face`.
    pub face: Option<usize>,
    /// `--pem-format`.
    pub pem_format: Option<PemFormat>,
    /// `--shadow-map`.
    pub shadow_map: Option<u32>,
    /// `--shadow-format`.
    pub shadow_format: Option<ShadowFormat>,
    /// `--pems-per-pass`.
    pub pems_per_pass: Option<usize>,
    /// `--rebuild-runs`.
    pub rebuild_runs: Option<usize>,
    /// `--rebuild-lights`.
    pub rebuild_lights: Option<Vec<usize>>,
    /// `--rebuild-faces`.
    pub rebuild_faces: Option<Vec<usize>>,
    /// `--no-frames`.
    pub no_frames: bool,
}

/// The values `--quick` gives the flags that are left out.
#[derive(Clone, Copy, Debug)]
pub struct QuickBench {
    /// Scenes.
    pub scenes: &'static [&'static str],
    /// Numbers of lights.
    pub lights: &'static [usize],
    /// Image size.
    pub size: (u32, u32),
    /// Timed frames.
    pub frames: usize,
    /// Warm-up frames.
    pub warmup: usize,
    /// Face size.
    pub face: usize,
    /// Shadow-map size.
    pub shadow_map: u32,
    /// Rebuild runs.
    pub rebuild_runs: usize,
}

/// `--quick` (module docs).
pub const QUICK: QuickBench = QuickBench {
    scenes: &["teapot"],
    lights: &[6, 24],
    size: (160, 120),
    frames: 3,
    warmup: 1,
    face: 64,
    shadow_map: 64,
    rebuild_runs: 1,
};

/// Everything a bench run uses, resolved from the flags (written into the report).
#[derive(Clone, Debug, Serialize)]
pub struct BenchSettings {
    /// Whether `--quick` was given.
    pub quick: bool,
    /// The `--scene` values.
    pub scenes: Vec<String>,
    /// Numbers of lights, ascending.
    pub lights: Vec<usize>,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Timed frames per case.
    pub frames: usize,
    /// Untimed frames before them.
    pub warmup: usize,
    /// Render modes, in run order.
    pub modes: Vec<RenderMode>,
    /// Lighting and shadow modes, in run order.
    pub shadows: Vec<ShadowMode>,
    /// The environment: a path or `default`.
    pub env: String,
    /// Face size of the environment cube and the PEMs.
    pub face: usize,
    /// PEM texture format.
    pub pem_format: PemFormat,
    /// Shadow-map size.
    pub shadow_map: u32,
    /// Shadow-map format.
    pub shadow_format: ShadowFormat,
    /// Shadow depth strategy (the renderer's default).
    pub shadow_strategy: ShadowStrategy,
    /// PEMs per pass in paper-multipass mode.
    pub pems_per_pass: usize,
    /// Median-cut scheme (the renderer's default).
    pub split: SplitMode,
    /// PEM filter name (the renderer's default).
    pub filter: String,
    /// Timed runs per rebuild.
    pub rebuild_runs: usize,
    /// Rotation of the rebuild's new environment, degrees about +Y.
    pub rebuild_rotation_deg: f32,
    /// Numbers of lights of the rebuild section, ascending.
    pub rebuild_lights: Vec<usize>,
    /// Face sizes of the rebuild section, ascending.
    pub rebuild_faces: Vec<usize>,
    /// Whether the frame-time section runs (not `--no-frames`).
    pub frames_section: bool,
    /// The data folder the named scenes come from.
    pub data_dir: PathBuf,
}

impl BenchSettings {
    /// The settings of `req`: each flag given, else the [`QUICK`] value under `--quick`,
    /// else the default; `data_dir` resolves `teapot` and `dragon`.
    ///
    /// Errors name the flag: `--lights` empty or with a 0, `--frames 0`, `--rebuild-runs 0`,
    /// `--pems-per-pass 0`, `--shadow-map` outside 16..=16384, and a count beyond its bound
    /// ([`MAX_FRAMES`], [`MAX_REBUILD_RUNS`], [`MAX_PEMS_PER_PASS`], [`MAX_LIGHTS`]).
    pub fn resolve(req: &BenchRequest, data_dir: &Path) -> anyhow::Result<BenchSettings> {
        let q = req.quick;
        let scenes: Vec<String> = match (req.scenes.is_empty(), q) {
            (false, _) => req.scenes.clone(),
            (true, true) => QUICK.scenes.iter().map(|s| s.to_string()).collect(),
            (true, false) => vec!["teapot".into(), "dragon".into()],
        };
        let mut lights = match (&req.lights, q) {
            (Some(l), _) => l.clone(),
            (None, true) => QUICK.lights.to_vec(),
            (None, false) => DEFAULT_LIGHTS.to_vec(),
        };
        if lights.is_empty() || lights.contains(&0) {
            bail!("--lights {lights:?}: every number of lights must be at least 1");
        }
        lights.sort_unstable();
        lights.dedup();
        let pick = |given: Option<usize>, quick: usize, default: usize| {
            given.unwrap_or(if q { quick } else { default })
        };
        let frames = pick(req.frames, QUICK.frames, DEFAULT_FRAMES);
        if frames == 0 {
            bail!("--frames 0: at least one timed frame is needed for a median");
        }
        if frames > MAX_FRAMES {
            bail!("--frames {frames}: at most {MAX_FRAMES} timed frames per case");
        }
        let warmup = pick(req.warmup, QUICK.warmup, DEFAULT_WARMUP);
        if warmup > MAX_FRAMES {
            bail!("--warmup {warmup}: at most {MAX_FRAMES} untimed frames per case");
        }
        let rebuild_runs = pick(req.rebuild_runs, QUICK.rebuild_runs, DEFAULT_REBUILD_RUNS);
        if rebuild_runs == 0 {
            bail!("--rebuild-runs 0: at least one timed rebuild is needed for a median");
        }
        if rebuild_runs > MAX_REBUILD_RUNS {
            bail!("--rebuild-runs {rebuild_runs}: at most {MAX_REBUILD_RUNS} timed rebuilds");
        }
        let mut rebuild_lights = req.rebuild_lights.clone().unwrap_or_else(|| lights.clone());
        if rebuild_lights.is_empty() || rebuild_lights.contains(&0) {
            bail!("--rebuild-lights {rebuild_lights:?}: every number of lights must be at least 1");
        }
        // Without --rebuild-lights the rebuild takes --lights (and --face for the faces).
        let lights_flag = match req.rebuild_lights {
            Some(_) => "--rebuild-lights",
            None => "--lights",
        };
        if let Some(&n) = rebuild_lights.iter().find(|&&n| n > MAX_LIGHTS) {
            bail!("{lights_flag} {n}: at most {MAX_LIGHTS} lights");
        }
        rebuild_lights.sort_unstable();
        rebuild_lights.dedup();
        let face = pick(req.face, QUICK.face, DEFAULT_FACE);
        let mut rebuild_faces = req.rebuild_faces.clone().unwrap_or_else(|| vec![face]);
        let max_face = pemlight_core::env::MAX_FACE_SIZE;
        let faces_flag = match req.rebuild_faces {
            Some(_) => "--rebuild-faces",
            None => "--face",
        };
        if let Some(bad) = rebuild_faces
            .iter()
            .find(|f| !f.is_power_of_two() || **f > max_face)
        {
            bail!("{faces_flag} {bad}: a face size must be a power of two ≤ {max_face}");
        }
        if rebuild_faces.is_empty() {
            bail!("--rebuild-faces: give at least one face size");
        }
        rebuild_faces.sort_unstable();
        rebuild_faces.dedup();
        let pems_per_pass = req.pems_per_pass.unwrap_or(DEFAULT_PEMS_PER_PASS);
        if pems_per_pass == 0 {
            bail!("--pems-per-pass 0: a pass needs at least one PEM");
        }
        if pems_per_pass > MAX_PEMS_PER_PASS {
            bail!("--pems-per-pass {pems_per_pass}: at most {MAX_PEMS_PER_PASS}");
        }
        if let Some(&n) = lights.last() {
            if n > MAX_LIGHTS {
                bail!("--lights {n}: at most {MAX_LIGHTS} lights");
            }
        }
        let shadow_map = req.shadow_map.unwrap_or(if q {
            QUICK.shadow_map
        } else {
            DEFAULT_SHADOW_MAP_SIZE
        });
        if !(MIN_SHADOW_MAP_SIZE..=MAX_IMAGE_SIDE).contains(&shadow_map) {
            bail!(
                "--shadow-map {shadow_map}: the shadow-map size must be \
                 {MIN_SHADOW_MAP_SIZE}..={MAX_IMAGE_SIDE}"
            );
        }
        let (width, height) = req.size.unwrap_or(if q {
            QUICK.size
        } else {
            (
                pemlight_core::scene::camera::DEFAULT_WIDTH,
                pemlight_core::scene::camera::DEFAULT_HEIGHT,
            )
        });
        let defaults = RenderSettings::default();
        Ok(BenchSettings {
            quick: q,
            scenes,
            lights,
            width,
            height,
            frames,
            warmup,
            modes: req
                .modes
                .clone()
                .unwrap_or_else(|| vec![RenderMode::Single, RenderMode::PaperMultipass]),
            shadows: dedup(
                req.shadows
                    .clone()
                    .unwrap_or_else(|| DEFAULT_SHADOWS.to_vec()),
            ),
            env: req.env.clone().unwrap_or_else(|| "default".into()),
            face,
            pem_format: req.pem_format.unwrap_or_default(),
            shadow_map,
            shadow_format: req.shadow_format.unwrap_or(defaults.shadows.format),
            shadow_strategy: ShadowStrategy::default(),
            pems_per_pass,
            split: defaults.split,
            filter: defaults.filter.name(),
            rebuild_runs,
            rebuild_rotation_deg: REBUILD_ROTATION_DEG,
            rebuild_lights,
            rebuild_faces,
            frames_section: !req.no_frames,
            data_dir: data_dir.to_path_buf(),
        })
    }
}

/// Median of `values` (mean of the two middle ones for an even count); `None` when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    match v.len() {
        0 => None,
        n if n % 2 == 1 => Some(v[m]),
        _ => Some(0.5 * (v[m - 1] + v[m])),
    }
}

/// Whether `e` says the case exceeds the device (skipped and reported) rather than an error.
pub(crate) fn exceeds_device(e: &RenderError) -> bool {
    matches!(
        e,
        RenderError::LightsExceedLimit { .. }
            | RenderError::MedianCut(MedianCutError::TooManyLights { .. })
            | RenderError::Gpu(GpuError::LightsExceedLimit { .. } | GpuError::OutOfMemory { .. })
    )
}

/// The flag spelling of a render mode.
pub fn mode_name(mode: RenderMode) -> &'static str {
    match mode {
        RenderMode::Single => "single",
        RenderMode::PaperMultipass => "paper-multipass",
    }
}

pub(crate) fn shadow_format_name(f: ShadowFormat) -> &'static str {
    match f {
        ShadowFormat::Rg32f => "rg32f",
        ShadowFormat::Rg16f => "rg16f",
    }
}

pub(crate) fn pem_format_name(f: PemFormat) -> &'static str {
    f.wgsl_name()
}

pub(crate) fn source_name(s: TimeSource) -> &'static str {
    match s {
        TimeSource::GpuTimestamp => "gpu-timestamp",
        TimeSource::WallClock => "wall-clock",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quick() -> BenchRequest {
        BenchRequest {
            quick: true,
            ..BenchRequest::default()
        }
    }

    fn resolve(req: &BenchRequest) -> anyhow::Result<BenchSettings> {
        BenchSettings::resolve(req, Path::new("/data"))
    }

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    /// `--quick` gives its preset to every flag left out; flags given win; the defaults
    /// hold otherwise.
    #[test]
    fn quick_preset_and_explicit_flags() {
        let q = resolve(&quick()).unwrap();
        assert_eq!((q.width, q.height), (160, 120));
        assert_eq!(q.lights, vec![6, 24]);
        assert_eq!(q.frames, 3);
        assert_eq!(q.scenes, vec!["teapot".to_string()]);
        assert_eq!(
            q.modes,
            vec![RenderMode::Single, RenderMode::PaperMultipass]
        );
        let e = resolve(&BenchRequest {
            lights: Some(vec![48, 12, 12]),
            frames: Some(7),
            modes: Some(vec![RenderMode::Single]),
            ..quick()
        })
        .unwrap();
        assert_eq!(e.lights, vec![12, 48], "sorted, duplicates dropped");
        assert_eq!(e.frames, 7);
        assert_eq!(e.modes, vec![RenderMode::Single]);
        assert_eq!((e.width, e.height), (160, 120));
        let d = resolve(&BenchRequest::default()).unwrap();
        assert_eq!(d.lights, DEFAULT_LIGHTS.to_vec());
        assert_eq!(d.scenes, vec!["teapot".to_string(), "dragon".to_string()]);
        assert_eq!(d.face, DEFAULT_FACE);
        assert_eq!(d.shadow_map, DEFAULT_SHADOW_MAP_SIZE);
        let both = resolve(&BenchRequest {
            scenes: vec!["teapot".into(), "dragon".into(), "x.obj".into()],
            ..BenchRequest::default()
        })
        .unwrap();
        assert_eq!(both.scenes, vec!["teapot", "dragon", "x.obj"]);
    }

    #[test]
    fn bad_values_name_the_flag() {
        for (req, flag) in [
            (
                BenchRequest {
                    lights: Some(vec![0, 6]),
                    ..BenchRequest::default()
                },
                "--lights",
            ),
            (
                BenchRequest {
                    frames: Some(0),
                    ..BenchRequest::default()
                },
                "--frames",
            ),
            (
                BenchRequest {
                    rebuild_runs: Some(0),
                    ..BenchRequest::default()
                },
                "--rebuild-runs",
            ),
            (
                BenchRequest {
                    pems_per_pass: Some(0),
                    ..BenchRequest::default()
                },
                "--pems-per-pass",
            ),
            (
                BenchRequest {
                    shadow_map: Some(8),
                    ..BenchRequest::default()
                },
                "--shadow-map",
            ),
        ] {
            let e = resolve(&req).unwrap_err().to_string();
            assert!(e.contains(flag), "{req:?}: {e}");
        }
    }
}
