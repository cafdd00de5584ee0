//! `pemlight bench`: the performance study of the paper's §5 (Knuth et al. 2014, Figs. 7–8).
//!
//! Three measurements, written as one report (text on stdout, `--json`, `--csv`, `--png`):
//!
//! 1. **Frame time against N** for each scene (`--scene teapot|dragon|FILE`, default both
//!    data scenes) and render mode (`--mode single|paper-multipass|both`): for every N of
//!    `--lights`, one [`Lighting`] (median cut, GPU PEMs, calibration) is built and shared by
//!    all scenes and modes; a [`Renderer`] renders `--warmup` untimed frames, then `--frames`
//!    K timed ones, and the report gives the **median** of the K frames of each quantity.
//!    A frame is split into the renderer's pass categories ([`Frame::passes`]): *shadow
//!    render* (the N light views), *blur* (the moment blur), *shading* (all shading passes),
//!    and *other* = the frame's CPU wall time minus those three (the depth pre-pass, uniform
//!    updates, encoding, submission and the read-back), so that the four add up to the
//!    frame's wall time. The pass times are GPU timestamps where the device has them, else
//!    per-category wall times, and the report says which ([`TimeSource`]). Each quantity's
//!    median is taken on its own, so the medians need not add up exactly.
//! 2. **Memory** (Fig. 8): the bytes the renderer allocates for the PEMs (faces of 128² and
//!    256², `rgba16float`, full MIP chain: [`pem_layout`]) and for the variance shadow maps
//!    (64² to 1024², `rg16f` and `rg32f`: [`plan_shadows`] and [`plan_bytes`]) for the
//!    paper's N = 1, 12, 32, 64, 128, 256, beside the paper's numbers. Nothing is allocated:
//!    the sizes come from the same layout functions the allocations use, checked against
//!    this device's limits; a case the device refuses is reported as not fitting, with the
//!    limit. The paper's "MB" are MiB (2²⁰ bytes): its VSM column is exactly `size²·4` bytes.
//!    Beside it, the **sparse memory table**: the bytes of the renderer's sparse PEMs
//!    ([`GpuSparsePems`]) for this run's environment at faces of 128² and 256², N = 1 … 4096,
//!    as a multiple of one full-MIP cube (cut and built on the CPU, nothing allocated).
//! 3. **PEM rebuild for a new environment**: at each N of `--rebuild-lights` (default
//!    `--lights`) and face of `--rebuild-faces` (default `--face`), the environment rotated by
//!    [`REBUILD_ROTATION_DEG`] about +Y is cut again (median cut, on the CPU) and its PEMs
//!    built: the sparse pages on the CPU ([`build_sparse_pems`]), the renderer's sparse GPU
//!    set ([`GpuSparsePems::build`]: pages, upload, wait), and for comparison the dense GPU set
//!    ([`GpuPemSet::build`], waited for, after one untimed build, where it fits the device and
//!    [`DENSE_GPU_REBUILD_BUDGET_BYTES`]) and the dense CPU pyramids ([`build_pems`], within
//!    [`CPU_REBUILD_BUDGET_BYTES`]), each the median of `--rebuild-runs` runs. `--no-frames`
//!    skips section 1, for a memory and rebuild run.
//!
//! The scenes: `teapot` is `$PEMLIGHT_DATA/mesh/teapot.obj`, `dragon` is
//! `$PEMLIGHT_DATA/mesh/dragon_vrip_res3.ply` (the data folder from the environment variable
//! [`DATA_ENV`], default [`DEFAULT_DATA_DIR`] relative to the working directory); any other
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

use super::common::{check_output_dir, write_json};
use super::info::BackendArg;
use anyhow::{bail, Context};
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::median_cut::{median_cut, MedianCutError, SplitMode};
use pemlight_core::pem::{build_pems, build_sparse_pems, level_count, PyramidSpec};
use pemlight_core::scene::file::{parse_size, MAX_IMAGE_SIDE, MIN_SHADOW_MAP_SIZE};
use pemlight_core::scene::settings::{
    parse_name, RenderMode, RenderSettings, ShadowFormat, ShadowMode, ShadowSettings,
    DEFAULT_PEMS_PER_PASS, DEFAULT_SHADOW_MAP_SIZE,
};
use pemlight_core::scene::{load_scene, resolve_scene, EnvSource, Overrides, Scene};
use pemlight_core::CubeMap;
use pemlight_gpu::context::{AdapterReport, ContextOptions, GpuContext};
use pemlight_gpu::pem::{bytes_per_pem, pem_layout, GpuPemSet, GpuSparsePems, PemFormat};
use pemlight_gpu::render::shadow::{plan_bytes, plan_shadows, texel_bytes};
use pemlight_gpu::render::{
    Frame, FrameTotals, Lighting, MemoryReport, RenderError, RenderStats, Renderer,
    RendererOptions, ShadowStrategy, TimeSource, WEIGHTING,
};
use pemlight_gpu::GpuError;
use pemlight_study::plot::{log_x_plot, palette, Curve, Panel};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Environment variable naming the data folder (`mesh/teapot.obj`, `mesh/dragon_vrip_res3.ply`).
pub const DATA_ENV: &str = "PEMLIGHT_DATA";
/// The data folder when [`DATA_ENV`] is unset, relative to the working directory
/// (docs/data.md says what it holds and how to get it).
pub const DEFAULT_DATA_DIR: &str = "../shared/data";
/// The teapot of the paper's Fig. 7, inside the data folder.
pub const TEAPOT_MESH: &str = "mesh/teapot.obj";
/// The Stanford dragon of the paper's Fig. 7, inside the data folder.
pub const DRAGON_MESH: &str = "mesh/dragon_vrip_res3.ply";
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
const SHADOW_RENDER: &str = "shadow render";
const SHADOW_BLUR: &str = "shadow blur";
const SHADING: &str = "shading";
const DEPTH_PREPASS: &str = "depth pre-pass";
const READ_BACK: &str = "read-back";

/// Bytes in a MiB, the paper's "MB".
const MIB: f64 = (1u64 << 20) as f64;

/// `--mode` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeArg {
    /// All PEMs and shadow maps in one shading pass.
    Single,
    /// The paper's scheme: `--pems-per-pass` PEMs and shadow maps per pass.
    PaperMultipass,
    /// Both, one after the other.
    Both,
}

impl ModeArg {
    /// The render modes this value stands for.
    pub fn modes(self) -> Vec<RenderMode> {
        match self {
            ModeArg::Single => vec![RenderMode::Single],
            ModeArg::PaperMultipass => vec![RenderMode::PaperMultipass],
            ModeArg::Both => vec![RenderMode::Single, RenderMode::PaperMultipass],
        }
    }
}

fn parse_pem_format(s: &str) -> Result<PemFormat, String> {
    s.parse::<PemFormat>().map_err(|e| e.to_string())
}

fn parse_shadow_format(s: &str) -> Result<ShadowFormat, String> {
    parse_name(s)
}

fn parse_shadow_mode(s: &str) -> Result<ShadowMode, String> {
    parse_name(s)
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

/// Default `--shadows`.
pub const DEFAULT_SHADOWS: [ShadowMode; 2] = [ShadowMode::Regions, ShadowMode::Lights];

/// The serde name of a shadow mode (`regions`, `paper`, …).
pub fn shadows_name(m: ShadowMode) -> String {
    serde_json::to_value(m)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The flags of `pemlight bench` (module docs). Every flag left out takes the value of
/// [`QUICK`] under `--quick`, else its documented default.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scenes: `teapot`, `dragon` (from the data folder, $PEMLIGHT_DATA, default
    /// ../shared/data) or a mesh/scene file; repeat the flag or separate by commas.
    /// Default: teapot and dragon (the teapot alone with --quick).
    #[arg(
        long = "scene",
        value_name = "teapot|dragon|FILE",
        value_delimiter = ','
    )]
    pub scenes: Vec<String>,
    /// Numbers of lights N, comma separated (sorted, duplicates dropped).
    /// Default: 6,12,24,48,96,192,384,768.
    #[arg(long, value_name = "N,N,…", value_delimiter = ',')]
    pub lights: Option<Vec<usize>>,
    /// Image size. Default: 960x540.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Timed frames per case; the median is reported. Default: 10.
    #[arg(long, value_name = "K")]
    pub frames: Option<usize>,
    /// Untimed frames before the timed ones. Default: 2.
    #[arg(long, value_name = "W")]
    pub warmup: Option<usize>,
    /// Lighting and shadow modes to time, comma separated (`regions`, `paper`, `none`, `ao`,
    /// `lights`). Default: regions,lights (the default method and its cheapest baseline, so
    /// that their frame-time ratio comes from one run).
    #[arg(long, value_name = "MODE,…", value_delimiter = ',', value_parser = parse_shadow_mode)]
    pub shadows: Option<Vec<ShadowMode>>,
    /// Render mode: `single`, `paper-multipass` or `both` (the default).
    #[arg(long, value_enum, value_name = "MODE")]
    pub mode: Option<ModeArg>,
    /// A short run for software Vulkan: 160x120, N = 6,24, 3 frames, the teapot (or the
    /// built-in scene without the data folder), faces of 64, shadow maps of 64.
    #[arg(long)]
    pub quick: bool,
    /// Environment map (.hdr/.exr, a folder of six faces) or `default` (the built-in one,
    /// the default).
    #[arg(long, value_name = "FILE|default")]
    pub env: Option<String>,
    /// Cube-map face size of the environment and the PEMs (a power of two). Default: 128.
    #[arg(long, value_name = "S")]
    pub face: Option<usize>,
    /// PEM texture format: `f16` (rgba16float, the default) or `f32`.
    #[arg(long, value_name = "f16|f32", value_parser = parse_pem_format)]
    pub pem_format: Option<PemFormat>,
    /// Shadow-map size, texels per side. Default: 512.
    #[arg(long, value_name = "N")]
    pub shadow_map: Option<u32>,
    /// Shadow-map format: `rg32f` (the default) or `rg16f`.
    #[arg(long, value_name = "FORMAT", value_parser = parse_shadow_format)]
    pub shadow_format: Option<ShadowFormat>,
    /// PEMs per pass in paper-multipass mode. Default: 12 (the paper's).
    #[arg(long, value_name = "N")]
    pub pems_per_pass: Option<usize>,
    /// Timed runs of each PEM rebuild; the median is reported. Default: 3.
    #[arg(long, value_name = "R")]
    pub rebuild_runs: Option<usize>,
    /// Numbers of lights of the PEM rebuild section, comma separated. Default: --lights.
    #[arg(long, value_name = "N,N,…", value_delimiter = ',')]
    pub rebuild_lights: Option<Vec<usize>>,
    /// Face sizes of the PEM rebuild section, comma separated (powers of two). Default:
    /// --face.
    #[arg(long, value_name = "S,S,…", value_delimiter = ',')]
    pub rebuild_faces: Option<Vec<usize>>,
    /// Skip the frame-time section (memory and rebuild only).
    #[arg(long)]
    pub no_frames: bool,
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// Write the whole report as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write the whole report as CSV (one measurement per row).
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Plot frame time against N (one line per scene and mode) as PNG.
    #[arg(long, value_name = "OUT")]
    pub png: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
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

impl BenchArgs {
    /// The settings of this run: each flag given, else the [`QUICK`] value under `--quick`,
    /// else the default; `data_dir` resolves `teapot` and `dragon`.
    ///
    /// Errors name the flag: `--lights` empty or with a 0, `--frames 0`, `--rebuild-runs 0`,
    /// `--pems-per-pass 0`, `--shadow-map` outside 16..=16384, a count beyond its bound
    /// ([`MAX_FRAMES`], [`MAX_REBUILD_RUNS`], [`MAX_PEMS_PER_PASS`], [`MAX_LIGHTS`]), and `--png` with fewer than two
    /// light counts (a line needs two points).
    pub fn settings(&self, data_dir: &Path) -> anyhow::Result<BenchSettings> {
        let q = self.quick;
        let scenes: Vec<String> = match (self.scenes.is_empty(), q) {
            (false, _) => self.scenes.clone(),
            (true, true) => QUICK.scenes.iter().map(|s| s.to_string()).collect(),
            (true, false) => vec!["teapot".into(), "dragon".into()],
        };
        let mut lights = match (&self.lights, q) {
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
        let frames = pick(self.frames, QUICK.frames, DEFAULT_FRAMES);
        if frames == 0 {
            bail!("--frames 0: at least one timed frame is needed for a median");
        }
        if frames > MAX_FRAMES {
            bail!("--frames {frames}: at most {MAX_FRAMES} timed frames per case");
        }
        let warmup = pick(self.warmup, QUICK.warmup, DEFAULT_WARMUP);
        if warmup > MAX_FRAMES {
            bail!("--warmup {warmup}: at most {MAX_FRAMES} untimed frames per case");
        }
        let rebuild_runs = pick(self.rebuild_runs, QUICK.rebuild_runs, DEFAULT_REBUILD_RUNS);
        if rebuild_runs == 0 {
            bail!("--rebuild-runs 0: at least one timed rebuild is needed for a median");
        }
        if rebuild_runs > MAX_REBUILD_RUNS {
            bail!("--rebuild-runs {rebuild_runs}: at most {MAX_REBUILD_RUNS} timed rebuilds");
        }
        let mut rebuild_lights = self
            .rebuild_lights
            .clone()
            .unwrap_or_else(|| lights.clone());
        if rebuild_lights.is_empty() || rebuild_lights.contains(&0) {
            bail!("--rebuild-lights {rebuild_lights:?}: every number of lights must be at least 1");
        }
        // Without --rebuild-lights the rebuild takes --lights (and --face for the faces).
        let lights_flag = match self.rebuild_lights {
            Some(_) => "--rebuild-lights",
            None => "--lights",
        };
        if let Some(&n) = rebuild_lights.iter().find(|&&n| n > MAX_LIGHTS) {
            bail!("{lights_flag} {n}: at most {MAX_LIGHTS} lights");
        }
        rebuild_lights.sort_unstable();
        rebuild_lights.dedup();
        let face = pick(self.face, QUICK.face, DEFAULT_FACE);
        let mut rebuild_faces = self.rebuild_faces.clone().unwrap_or_else(|| vec![face]);
        let max_face = pemlight_core::env::MAX_FACE_SIZE;
        let faces_flag = match self.rebuild_faces {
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
        let pems_per_pass = self.pems_per_pass.unwrap_or(DEFAULT_PEMS_PER_PASS);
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
        let shadow_map = self.shadow_map.unwrap_or(if q {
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
        if let Some(png) = self.png.as_ref().filter(|_| !self.no_frames) {
            if lights.len() < 2 {
                bail!(
                    "--png {}: the plot of time against N needs at least two --lights values, \
                     got {lights:?}",
                    png.display()
                );
            }
        }
        let (width, height) = self.size.unwrap_or(if q {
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
            modes: self.mode.unwrap_or(ModeArg::Both).modes(),
            shadows: dedup(
                self.shadows
                    .clone()
                    .unwrap_or_else(|| DEFAULT_SHADOWS.to_vec()),
            ),
            env: self.env.clone().unwrap_or_else(|| "default".into()),
            face,
            pem_format: self.pem_format.unwrap_or_default(),
            shadow_map,
            shadow_format: self.shadow_format.unwrap_or(defaults.shadows.format),
            shadow_strategy: ShadowStrategy::default(),
            pems_per_pass,
            split: defaults.split,
            filter: defaults.filter.name(),
            rebuild_runs,
            rebuild_rotation_deg: REBUILD_ROTATION_DEG,
            rebuild_lights,
            rebuild_faces,
            frames_section: !self.no_frames,
            data_dir: data_dir.to_path_buf(),
        })
    }
}

/// The data folder: [`DATA_ENV`] when set and not empty, else [`DEFAULT_DATA_DIR`].
pub fn data_dir() -> PathBuf {
    std::env::var_os(DATA_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(DEFAULT_DATA_DIR))
}

/// What a `--scene` value names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneSpec {
    /// One of the paper's scenes in the data folder.
    Data {
        /// `teapot` or `dragon`.
        name: &'static str,
        /// The mesh file.
        path: PathBuf,
    },
    /// A mesh file or a scene file (`.toml`).
    File(PathBuf),
}

/// Resolves a `--scene` value against the data folder `data`.
pub fn scene_spec(value: &str, data: &Path) -> SceneSpec {
    match value {
        "teapot" => SceneSpec::Data {
            name: "teapot",
            path: data.join(TEAPOT_MESH),
        },
        "dragon" => SceneSpec::Data {
            name: "dragon",
            path: data.join(DRAGON_MESH),
        },
        other => SceneSpec::File(PathBuf::from(other)),
    }
}

/// A scene of the bench, loaded.
#[derive(Clone, Debug)]
pub struct BenchScene {
    /// Short name: `teapot`, `dragon`, the file's stem, or `built-in`.
    pub name: String,
    /// The scene itself (camera at the bench's size).
    pub scene: Scene,
    /// What it was loaded from: a path or `built-in`.
    pub source: String,
    /// Why it is not what was asked for (the `--quick` fallback), if it is not.
    pub fallback: Option<String>,
}

/// Loads the scene `spec` framed at `size` (module docs). Under `quick`, a data scene whose
/// file is missing is replaced by the built-in scene, with the reason in
/// [`BenchScene::fallback`].
///
/// Errors name the flag and the file: a missing data file (outside `--quick`, with the
/// variable that moves the data folder), a missing `FILE`, and every loader error.
pub fn load_bench_scene(
    spec: &SceneSpec,
    size: (u32, u32),
    quick: bool,
) -> anyhow::Result<BenchScene> {
    let overrides = Overrides {
        size: Some(size),
        ..Overrides::default()
    };
    let from_mesh = |path: &Path| -> anyhow::Result<Scene> {
        let o = Overrides {
            mesh: Some(path.to_path_buf()),
            ..overrides.clone()
        };
        Ok(resolve_scene(None, &o)
            .with_context(|| format!("cannot load --scene {}", path.display()))?
            .0)
    };
    match spec {
        SceneSpec::Data { name, path } if !path.is_file() => {
            if !quick {
                bail!(
                    "--scene {name}: {} does not exist; set {DATA_ENV} to the data folder \
                     (default {DEFAULT_DATA_DIR}) or pass --quick to fall back to the built-in \
                     scene",
                    path.display()
                );
            }
            let (scene, _) =
                resolve_scene(None, &overrides).context("cannot build the built-in scene")?;
            Ok(BenchScene {
                name: "built-in".into(),
                scene,
                source: "built-in".into(),
                fallback: Some(format!(
                    "--scene {name}: {} does not exist, so --quick uses the built-in scene \
                     (set {DATA_ENV} to the data folder to bench the {name})",
                    path.display()
                )),
            })
        }
        SceneSpec::Data { name, path } => Ok(BenchScene {
            name: name.to_string(),
            scene: from_mesh(path)?,
            source: path.display().to_string(),
            fallback: None,
        }),
        SceneSpec::File(path) => {
            if !path.is_file() {
                bail!(
                    "--scene {}: no such file (the named scenes are teapot and dragon)",
                    path.display()
                );
            }
            let is_toml = path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
            let scene = if is_toml {
                load_scene(path, &overrides)
                    .with_context(|| format!("cannot load --scene {}", path.display()))?
                    .0
            } else {
                from_mesh(path)?
            };
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.display().to_string());
            Ok(BenchScene {
                name,
                scene,
                source: path.display().to_string(),
                fallback: None,
            })
        }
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

/// One frame's time by pass category (module docs), milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PassBreakdown {
    /// CPU wall time of the whole frame ([`Frame::wall_ms`]).
    pub frame_ms: f64,
    /// The N light views (`shadow render`).
    pub shadow_render_ms: f64,
    /// The moment blur (`shadow blur`).
    pub shadow_blur_ms: f64,
    /// All shading passes (`shading`).
    pub shading_ms: f64,
    /// `frame_ms` minus the three above: pre-pass, updates, encoding, submission, read-back.
    pub other_ms: f64,
    /// Of `other_ms`: the depth pre-pass (`depth pre-pass`).
    pub depth_prepass_ms: f64,
    /// Of `other_ms`: the read-back, always wall time (`read-back`).
    pub readback_ms: f64,
}

impl PassBreakdown {
    /// The breakdown of `frame`. Errors when the frame has no `shading` category (the
    /// renderer's categories have changed under the bench).
    pub fn of(frame: &Frame) -> anyhow::Result<PassBreakdown> {
        let ms = |name: &str| -> f64 {
            frame
                .passes
                .iter()
                .filter(|p| p.name == name)
                .map(|p| p.ms)
                .sum()
        };
        if !frame.passes.iter().any(|p| p.name == SHADING) {
            let names: Vec<&str> = frame.passes.iter().map(|p| p.name.as_str()).collect();
            bail!("the renderer reported no `{SHADING}` pass time (categories: {names:?})");
        }
        let (shadow, blur, shading) = (ms(SHADOW_RENDER), ms(SHADOW_BLUR), ms(SHADING));
        Ok(PassBreakdown {
            frame_ms: frame.wall_ms,
            shadow_render_ms: shadow,
            shadow_blur_ms: blur,
            shading_ms: shading,
            other_ms: (frame.wall_ms - shadow - blur - shading).max(0.0),
            depth_prepass_ms: ms(DEPTH_PREPASS),
            readback_ms: ms(READ_BACK),
        })
    }

    /// The median of each field over `frames` on its own; `None` when there are none.
    pub fn median(frames: &[PassBreakdown]) -> Option<PassBreakdown> {
        let m = |f: fn(&PassBreakdown) -> f64| median(&frames.iter().map(f).collect::<Vec<_>>());
        Some(PassBreakdown {
            frame_ms: m(|b| b.frame_ms)?,
            shadow_render_ms: m(|b| b.shadow_render_ms)?,
            shadow_blur_ms: m(|b| b.shadow_blur_ms)?,
            shading_ms: m(|b| b.shading_ms)?,
            other_ms: m(|b| b.other_ms)?,
            depth_prepass_ms: m(|b| b.depth_prepass_ms)?,
            readback_ms: m(|b| b.readback_ms)?,
        })
    }
}

/// One case of the frame-time study.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRow {
    /// Scene name.
    pub scene: String,
    /// Render mode.
    pub mode: RenderMode,
    /// Lighting and shadow mode.
    pub shadows: ShadowMode,
    /// Number of lights N.
    pub lights: usize,
    /// Why the case was not measured (a device limit, out of memory); `None` when it was.
    pub skipped: Option<String>,
    /// Medians over the timed frames.
    pub median: Option<PassBreakdown>,
    /// Frames per second of the median frame time.
    pub fps: Option<f64>,
    /// How the pass times were measured.
    pub time_source: Option<TimeSource>,
    /// Shading passes per frame (1 in single mode, ⌈N / pems-per-pass⌉ in the paper's).
    pub shading_passes: Option<usize>,
    /// Every timed frame's breakdown, in order.
    pub per_frame: Vec<PassBreakdown>,
    /// Bytes the renderer allocated, by category.
    pub memory: Option<MemoryReport>,
    /// The renderer's own statistics of the timed frames (means, not medians).
    pub stats: Option<RenderStats>,
}

/// Single-pass against multi-pass frame time of one scene at one N.
#[derive(Clone, Debug, Serialize)]
pub struct RatioRow {
    /// Scene name.
    pub scene: String,
    /// Lighting and shadow mode of both.
    pub shadows: ShadowMode,
    /// Number of lights.
    pub lights: usize,
    /// Median frame time in single mode, ms.
    pub single_ms: f64,
    /// Median frame time in paper-multipass mode, ms.
    pub paper_multipass_ms: f64,
    /// `single_ms / paper_multipass_ms` (below 1: one pass is faster).
    pub ratio: f64,
}

/// A shadow mode's frame time against the `lights` baseline's in the same run.
#[derive(Clone, Debug, Serialize)]
pub struct LightsRatioRow {
    /// Scene name.
    pub scene: String,
    /// Number of lights.
    pub lights: usize,
    /// Render mode of both.
    pub mode: RenderMode,
    /// The shadow mode compared.
    pub shadows: ShadowMode,
    /// Its median frame time, ms.
    pub frame_ms: f64,
    /// The median frame time of `lights`, ms.
    pub lights_ms: f64,
    /// `frame_ms / lights_ms`.
    pub ratio: f64,
}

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

/// Numbers of lights of the sparse memory table: the paper's Fig. 8 rows and beyond.
pub const SPARSE_MEMORY_LIGHTS: [usize; 8] = [1, 12, 32, 64, 128, 256, 1024, 4096];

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
fn sparse_memory(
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

/// A scene as the report lists it.
#[derive(Clone, Debug, Serialize)]
pub struct SceneInfo {
    /// Short name.
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// Meshes, ground included.
    pub meshes: usize,
    /// Triangles, ground included.
    pub triangles: usize,
    /// Why it is not the scene asked for, if it is not.
    pub fallback: Option<String>,
}

/// The whole report, as written to JSON.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The adapter the frames ran on.
    pub device: AdapterReport,
    /// CPU threads available to the CPU work (median cut, CPU PEM build).
    pub cpu_threads: usize,
    /// The resolved settings.
    pub settings: BenchSettings,
    /// The scenes.
    pub scenes: Vec<SceneInfo>,
    /// Frame time against N, per scene and mode.
    pub frames: Vec<FrameRow>,
    /// Single against paper-multipass, where both were measured.
    pub ratios: Vec<RatioRow>,
    /// Each shadow mode against `lights` (same scene, N and render mode), where both were
    /// measured.
    pub against_lights: Vec<LightsRatioRow>,
    /// The memory table.
    pub memory: MemoryTable,
    /// The sparse PEMs' memory for this run's environment, per face size and N.
    pub sparse_memory: Vec<SparseMemoryRow>,
    /// PEM rebuild times, per N.
    pub rebuild: Vec<RebuildRow>,
    /// Fallbacks and other remarks made during the run.
    pub notes: Vec<String>,
}

/// Whether `e` says the case exceeds the device (skipped and reported) rather than an error.
fn exceeds_device(e: &RenderError) -> bool {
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

fn shadow_format_name(f: ShadowFormat) -> &'static str {
    match f {
        ShadowFormat::Rg32f => "rg32f",
        ShadowFormat::Rg16f => "rg16f",
    }
}

fn pem_format_name(f: PemFormat) -> &'static str {
    f.wgsl_name()
}

fn source_name(s: TimeSource) -> &'static str {
    match s {
        TimeSource::GpuTimestamp => "gpu-timestamp",
        TimeSource::WallClock => "wall-clock",
    }
}

/// Single over paper-multipass median frame time, per scene and N where both were measured.
pub fn ratios(frames: &[FrameRow]) -> Vec<RatioRow> {
    let frame_ms = |r: &FrameRow| r.median.map(|m| m.frame_ms);
    let mut out = Vec::new();
    for single in frames.iter().filter(|r| r.mode == RenderMode::Single) {
        let multi = frames.iter().find(|r| {
            r.mode == RenderMode::PaperMultipass
                && r.scene == single.scene
                && r.lights == single.lights
                && r.shadows == single.shadows
        });
        if let (Some(s), Some(m)) = (frame_ms(single), multi.and_then(frame_ms)) {
            out.push(RatioRow {
                scene: single.scene.clone(),
                shadows: single.shadows,
                lights: single.lights,
                single_ms: s,
                paper_multipass_ms: m,
                ratio: s / m,
            });
        }
    }
    out
}

/// Every measured shadow mode but `lights` against `lights` of the same scene, N and render
/// mode.
pub fn lights_ratios(frames: &[FrameRow]) -> Vec<LightsRatioRow> {
    let frame_ms = |r: &FrameRow| r.median.map(|m| m.frame_ms);
    let mut out = Vec::new();
    for f in frames.iter().filter(|r| r.shadows != ShadowMode::Lights) {
        let base = frames.iter().find(|r| {
            r.shadows == ShadowMode::Lights
                && r.scene == f.scene
                && r.lights == f.lights
                && r.mode == f.mode
        });
        if let (Some(a), Some(b)) = (frame_ms(f), base.and_then(frame_ms)) {
            out.push(LightsRatioRow {
                scene: f.scene.clone(),
                lights: f.lights,
                mode: f.mode,
                shadows: f.shadows,
                frame_ms: a,
                lights_ms: b,
                ratio: a / b,
            });
        }
    }
    out
}

/// Milliseconds since `t`.
fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// What one measured case produced.
struct Measured {
    per_frame: Vec<PassBreakdown>,
    time_source: Option<TimeSource>,
    memory: MemoryReport,
    stats: RenderStats,
}

/// Renders `warmup` untimed and `frames` timed frames of `scene` under `lighting`.
fn measure(
    ctx: &GpuContext,
    scene: &Scene,
    lighting: &Lighting,
    options: RendererOptions,
    s: &BenchSettings,
) -> anyhow::Result<Result<Measured, RenderError>> {
    let mut renderer = match Renderer::new(ctx, scene, lighting, options) {
        Ok(r) => r,
        Err(e) if exceeds_device(&e) => return Ok(Err(e)),
        Err(e) => return Err(e.into()),
    };
    for _ in 0..s.warmup {
        renderer.render(ctx)?;
    }
    // Each frame's image is dropped as soon as its times are taken: only the breakdowns (a
    // few numbers per frame) and the running totals are kept.
    let mut per_frame = Vec::with_capacity(s.frames);
    let mut totals = FrameTotals::new();
    let mut time_source = None;
    for _ in 0..s.frames {
        let frame = renderer.render(ctx)?;
        per_frame.push(PassBreakdown::of(&frame)?);
        if time_source.is_none() {
            time_source = frame
                .passes
                .iter()
                .find(|p| p.name == SHADING)
                .map(|p| p.source);
        }
        totals.add(&frame);
    }
    Ok(Ok(Measured {
        per_frame,
        time_source,
        memory: renderer.memory().clone(),
        stats: renderer.stats_of(ctx, lighting, &totals),
    }))
}

fn frame_row(
    scene: &str,
    (mode, shadows): (RenderMode, ShadowMode),
    lights: usize,
    m: Result<Measured, String>,
) -> FrameRow {
    match m {
        Ok(m) => {
            let median = PassBreakdown::median(&m.per_frame);
            FrameRow {
                scene: scene.to_string(),
                mode,
                shadows,
                lights,
                skipped: None,
                fps: median.map(|b| 1e3 / b.frame_ms),
                median,
                time_source: m.time_source,
                shading_passes: Some(m.stats.shading_passes),
                per_frame: m.per_frame,
                memory: Some(m.memory),
                stats: Some(m.stats),
            }
        }
        Err(reason) => FrameRow {
            scene: scene.to_string(),
            mode,
            shadows,
            lights,
            skipped: Some(reason),
            median: None,
            fps: None,
            time_source: None,
            shading_passes: None,
            per_frame: Vec::new(),
            memory: None,
            stats: None,
        },
    }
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
fn rebuild(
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

/// Frame-time cases of a run.
fn frame_runs(s: &BenchSettings) -> usize {
    if s.frames_section {
        s.lights.len() * s.scenes.len() * s.modes.len() * s.shadows.len()
    } else {
        0
    }
}

/// Runs `pemlight bench` (module docs).
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    // Every check that can fail on input comes before the first frame.
    let s = args.settings(&data_dir())?;
    for (path, flag) in [
        (&args.json, "--json"),
        (&args.csv, "--csv"),
        (&args.png, "--png"),
    ] {
        if let Some(p) = path {
            check_output_dir(p, flag)?;
        }
    }
    let size = (s.width, s.height);
    let scenes: Vec<BenchScene> = s
        .scenes
        .iter()
        .map(|v| load_bench_scene(&scene_spec(v, &s.data_dir), size, s.quick))
        .collect::<anyhow::Result<_>>()?;
    let mut notes: Vec<String> = scenes.iter().filter_map(|b| b.fallback.clone()).collect();
    for n in &notes {
        eprintln!("note: {n}");
    }
    let source = if s.env == "default" {
        EnvSource::Default
    } else {
        EnvSource::File(PathBuf::from(&s.env))
    };
    let env_options = |rotate_deg: f32| EnvOptions {
        face_size: s.face,
        rotate_deg,
        scale: 1.0,
        sanitize: false,
    };
    let (cube, _) = load_environment(&source, &env_options(0.0))
        .with_context(|| format!("cannot use --env {}", s.env))?;

    let ctx = GpuContext::new(&ContextOptions {
        backend: args.backend.into(),
    })
    .context("pemlight bench needs a GPU adapter")?;
    let memory = memory_table(&ctx.device.limits());
    let filter = RenderSettings::default().filter;
    let spec = PyramidSpec {
        taps: filter.taps(),
        weighting: WEIGHTING,
        storage: s.pem_format.storage(),
    };
    let sparse_memory = sparse_memory(&source, s.split, &spec, s.pem_format, s.quick)?;
    let options = |mode: RenderMode, shadows: ShadowMode| RendererOptions {
        shadows: ShadowSettings {
            mode: shadows,
            map_size: s.shadow_map,
            format: s.shadow_format,
            ..ShadowSettings::default()
        },
        mode,
        pems_per_pass: s.pems_per_pass,
        background: true,
        strategy: s.shadow_strategy,
        // The frame-time curves are of the paper's pipeline, one sample per pixel as the
        // paper drew it and as the published tables were measured.
        msaa: 1,
    };

    let runs = frame_runs(&s) + s.rebuild_lights.len() * s.rebuild_faces.len();
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(runs as u64)
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "bench {bar:30} {pos}/{len} runs, {elapsed} ({eta} left): {msg}",
    ) {
        bar.set_style(style);
    }
    let mut frames = Vec::new();
    let mut rebuilds = Vec::new();
    let frame_lights: &[usize] = if s.frames_section { &s.lights } else { &[] };
    for &n in frame_lights {
        bar.set_message(format!("N = {n}: median cut, PEMs, calibration"));
        let lighting = match Lighting::new(&ctx, cube.clone(), n, s.split, &filter, s.pem_format) {
            Ok(l) => Ok(l),
            Err(e) if exceeds_device(&e) => {
                bar.println(format!("N = {n} does not fit: {e}"));
                Err(e.to_string())
            }
            Err(e) => {
                return Err(e).with_context(|| format!("cannot build the lighting of --lights {n}"))
            }
        };
        for b in &scenes {
            for &shadows in &s.shadows {
                for &mode in &s.modes {
                    let case = format!(
                        "{} N = {n} {} {}",
                        b.name,
                        shadows_name(shadows),
                        mode_name(mode)
                    );
                    bar.set_message(case.clone());
                    let m = match &lighting {
                        Ok(l) => measure(&ctx, &b.scene, l, options(mode, shadows), &s)
                            .with_context(|| {
                                format!(
                                    "scene {}, --lights {n}, --shadows {}, --mode {}",
                                    b.name,
                                    shadows_name(shadows),
                                    mode_name(mode)
                                )
                            })?
                            .map_err(|e| e.to_string()),
                        Err(reason) => Err(reason.clone()),
                    };
                    if let Err(reason) = &m {
                        if lighting.is_ok() {
                            bar.println(format!("{case}: skipped: {reason}"));
                        }
                    }
                    frames.push(frame_row(&b.name, (mode, shadows), n, m));
                    bar.inc(1);
                }
            }
        }
    }
    for &face in &s.rebuild_faces {
        let (new_cube, _) = load_environment(
            &source,
            &EnvOptions {
                face_size: face,
                ..env_options(REBUILD_ROTATION_DEG)
            },
        )
        .with_context(|| format!("cannot use --env {} rotated for the rebuild", s.env))?;
        for &n in &s.rebuild_lights {
            bar.set_message(format!("N = {n}, faces of {face}: PEM rebuild"));
            rebuilds.push(
                rebuild(&ctx, &new_cube, n, &spec, &s)
                    .with_context(|| format!("PEM rebuild of --lights {n} at faces of {face}"))?,
            );
            bar.inc(1);
        }
    }
    bar.finish_and_clear();

    if s.frames_section && frames.iter().all(|r| r.skipped.is_some()) {
        notes.push("no case fitted the device: every frame-time case was skipped".into());
    }
    let report = BenchReport {
        device: ctx.info.clone(),
        cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        scenes: scenes
            .iter()
            .map(|b| SceneInfo {
                name: b.name.clone(),
                source: b.source.clone(),
                meshes: b.scene.meshes.len(),
                triangles: b.scene.triangle_count(),
                fallback: b.fallback.clone(),
            })
            .collect(),
        ratios: ratios(&frames),
        against_lights: lights_ratios(&frames),
        frames,
        memory,
        sparse_memory,
        rebuild: rebuilds,
        notes,
        settings: s,
    };
    print!("{}", text_report(&report));
    if let Some(p) = &args.json {
        write_json(p, &serde_json::to_value(&report)?)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &args.csv {
        write_csv(p, &report)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &args.png {
        write_plot(p, &report).with_context(|| format!("--png {}", p.display()))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn opt_ms(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.2}"))
}

/// The human-readable report printed on stdout.
pub fn text_report(r: &BenchReport) -> String {
    use std::fmt::Write;
    let s = &r.settings;
    let mut out = String::new();
    let d = &r.device;
    let timing = match r.frames.iter().find_map(|f| f.time_source) {
        Some(TimeSource::GpuTimestamp) => "GPU timestamps",
        Some(TimeSource::WallClock) => "wall time per pass category (no GPU timestamps)",
        None => "none measured",
    };
    let _ = writeln!(
        out,
        "pemlight bench on {} ({}, {}), {} CPU threads; pass times: {timing}",
        d.name, d.backend, d.device_type, r.cpu_threads
    );
    let _ = writeln!(
        out,
        "{}x{}, faces of {}, {} PEMs, shadow maps {}² {}, {} PEMs per pass in paper-multipass; \
         median of {} frames after {} warm-up",
        s.width,
        s.height,
        s.face,
        pem_format_name(s.pem_format),
        s.shadow_map,
        shadow_format_name(s.shadow_format),
        s.pems_per_pass,
        s.frames,
        s.warmup
    );
    for sc in &r.scenes {
        let _ = writeln!(
            out,
            "scene {}: {} triangles from {}",
            sc.name, sc.triangles, sc.source
        );
    }
    let _ = writeln!(
        out,
        "\nframe time (ms){}",
        if s.frames_section {
            ""
        } else {
            ": not measured (--no-frames)"
        }
    );
    let _ = writeln!(
        out,
        "{:<10} {:<8} {:<16} {:>5} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "scene",
        "shadows",
        "mode",
        "N",
        "passes",
        "frame",
        "shadow",
        "blur",
        "shading",
        "other",
        "fps"
    );
    for f in &r.frames {
        match (&f.median, &f.skipped) {
            (Some(m), _) => {
                let _ = writeln!(
                    out,
                    "{:<10} {:<8} {:<16} {:>5} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>8.1}",
                    f.scene,
                    shadows_name(f.shadows),
                    mode_name(f.mode),
                    f.lights,
                    f.shading_passes.unwrap_or(0),
                    m.frame_ms,
                    m.shadow_render_ms,
                    m.shadow_blur_ms,
                    m.shading_ms,
                    m.other_ms,
                    f.fps.unwrap_or(0.0)
                );
            }
            (None, reason) => {
                let _ = writeln!(
                    out,
                    "{:<10} {:<8} {:<16} {:>5}  does not fit: {}",
                    f.scene,
                    shadows_name(f.shadows),
                    mode_name(f.mode),
                    f.lights,
                    reason.as_deref().unwrap_or("not measured")
                );
            }
        }
    }
    if !r.ratios.is_empty() {
        let _ = writeln!(out, "\nsingle / paper-multipass frame time");
        for q in &r.ratios {
            let _ = writeln!(
                out,
                "{:<10} {:<8} N = {:>4}: {:>9.2} / {:>9.2} ms = {:.3}",
                q.scene,
                shadows_name(q.shadows),
                q.lights,
                q.single_ms,
                q.paper_multipass_ms,
                q.ratio
            );
        }
    }
    if !r.against_lights.is_empty() {
        let _ = writeln!(out, "\nframe time against lights (same scene, N and mode)");
        for q in &r.against_lights {
            let _ = writeln!(
                out,
                "{:<10} {:<8} {:<16} N = {:>4}: {:>9.2} / {:>9.2} ms = {:.3}",
                q.scene,
                shadows_name(q.shadows),
                mode_name(q.mode),
                q.lights,
                q.frame_ms,
                q.lights_ms,
                q.ratio
            );
        }
    }
    let _ = writeln!(
        out,
        "\nPEM rebuild for a new environment (median of {} runs, ms; sparse GPU = pages, upload \
         and wait; x first = sparse GPU against the smallest N of the same face)",
        s.rebuild_runs
    );
    let _ = writeln!(
        out,
        "{:>5} {:>5} {:>10} {:>10} {:>10} {:>8} {:>10} {:>10} {:>10}",
        "face",
        "N",
        "median cut",
        "sparse CPU",
        "sparse GPU",
        "x first",
        "dense GPU",
        "dense CPU",
        "sparse MiB"
    );
    for b in &r.rebuild {
        let first = r
            .rebuild
            .iter()
            .find(|f| f.face == b.face)
            .and_then(|f| f.sparse_gpu_ms);
        let ratio = match (b.sparse_gpu_ms, first) {
            (Some(a), Some(f)) if f > 0.0 => format!("{:.2}", a / f),
            _ => "-".into(),
        };
        let _ = writeln!(
            out,
            "{:>5} {:>5} {:>10} {:>10} {:>10} {:>8} {:>10} {:>10} {:>10.2}",
            b.face,
            b.lights,
            opt_ms(b.median_cut_ms),
            opt_ms(b.sparse_build_ms),
            opt_ms(b.sparse_gpu_ms),
            ratio,
            opt_ms(b.gpu_build_ms),
            opt_ms(b.cpu_build_ms),
            b.sparse_bytes as f64 / MIB
        );
    }
    let _ = writeln!(
        out,
        "\nmemory, MiB (the paper's Fig. 8 in brackets; * does not fit this device)"
    );
    let cell = |mib: f64, paper: Option<f64>, fits: bool| {
        let mark = if fits { "" } else { "*" };
        match paper {
            Some(p) => format!("{mib:.4}{mark} [{p}]"),
            None => format!("{mib:.4}{mark}"),
        }
    };
    let mut header = format!("{:>5}", "N");
    for (face, _) in PAPER_PEM_MIB {
        let _ = write!(header, " {:>22}", format!("PEM {face}² rgba16f"));
    }
    let _ = writeln!(out, "{header}");
    for n in PAPER_MEMORY_LIGHTS {
        let mut line = format!("{n:>5}");
        for (face, _) in PAPER_PEM_MIB {
            if let Some(p) = r
                .memory
                .pems
                .iter()
                .find(|p| p.lights == n && p.face == face)
            {
                let _ = write!(line, " {:>22}", cell(p.mib, p.paper_mib, p.fits));
            }
        }
        let _ = writeln!(out, "{line}");
    }
    shadow_table(&mut out, r, "VSM", &PAPER_MEMORY_LIGHTS, |m| {
        cell(m.moments_mib, m.paper_mib, m.fits)
    });
    let _ = writeln!(
        out,
        "\nshadow atlas: moments and depth pages within --shadow-budget {} MiB, MiB (one map of \
         each light at full size, N · size² · texel, in brackets; * does not fit this device)",
        pemlight_core::scene::settings::DEFAULT_SHADOW_BUDGET_MIB
    );
    shadow_table(&mut out, r, "atlas", &SHADOW_MEMORY_LIGHTS, |m| {
        let atlas = m.atlas_bytes.map_or(0.0, |b| b as f64 / MIB);
        let mark = if m.fits { "" } else { "*" };
        format!("{atlas:.2}{mark} [{:.2}]", m.moments_mib)
    });
    let _ = writeln!(
        out,
        "\nsparse PEMs for this run's environment, MiB (× one full-MIP cube of the face; dense \
         layout; the paper's Fig. 8)"
    );
    let _ = writeln!(
        out,
        "{:>5} {:>5} {:>10} {:>8} {:>10} {:>8}",
        "face", "N", "sparse", "× cube", "dense", "paper"
    );
    for m in &r.sparse_memory {
        let _ = writeln!(
            out,
            "{:>5} {:>5} {:>10.2} {:>8.2} {:>10.1} {:>8}",
            m.face,
            m.lights,
            m.mib,
            m.cubes,
            m.dense_mib,
            m.paper_mib.map_or_else(|| "-".into(), |p| format!("{p}"))
        );
    }
    for note in &r.notes {
        let _ = writeln!(out, "note: {note}");
    }
    out
}

/// One CSV row: one measured quantity (module docs of [`csv_rows`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchCsvRow {
    /// `frame_time`, `ratio`, `memory_pem`, `memory_shadow` or `rebuild`.
    pub table: &'static str,
    /// Scene name (frame times and ratios).
    pub scene: String,
    /// Render mode (frame times).
    pub mode: String,
    /// Number of lights N.
    pub lights: usize,
    /// Face size (PEMs, rebuilds) or map size (shadow maps), texels per side.
    pub size: Option<u64>,
    /// Texture format.
    pub format: String,
    /// What `value` is.
    pub quantity: &'static str,
    /// The value; empty where the case was skipped.
    pub value: Option<f64>,
    /// Its unit.
    pub unit: &'static str,
    /// How a time was measured, or where a number comes from (`paper` for Fig. 8).
    pub source: String,
    /// Why a case was skipped or does not fit.
    pub note: String,
}

/// Every number of the report as CSV rows (`table, scene, mode, lights, size, format,
/// quantity, value, unit, source, note`), one quantity per row so that the tables share one
/// header; skipped cases have an empty value and the reason in `note`.
pub fn csv_rows(r: &BenchReport) -> Vec<BenchCsvRow> {
    let mut rows = Vec::new();
    let base = |table, lights| BenchCsvRow {
        table,
        scene: String::new(),
        mode: String::new(),
        lights,
        size: None,
        format: String::new(),
        quantity: "",
        value: None,
        unit: "",
        source: String::new(),
        note: String::new(),
    };
    for f in &r.frames {
        let row = |quantity, value, unit| BenchCsvRow {
            scene: f.scene.clone(),
            mode: format!("{}/{}", shadows_name(f.shadows), mode_name(f.mode)),
            quantity,
            value,
            unit,
            source: f.time_source.map(source_name).unwrap_or_default().into(),
            note: f.skipped.clone().unwrap_or_default(),
            ..base("frame_time", f.lights)
        };
        match &f.median {
            Some(m) => {
                for (q, v) in [
                    ("frame_ms", m.frame_ms),
                    ("shadow_render_ms", m.shadow_render_ms),
                    ("shadow_blur_ms", m.shadow_blur_ms),
                    ("shading_ms", m.shading_ms),
                    ("other_ms", m.other_ms),
                    ("depth_prepass_ms", m.depth_prepass_ms),
                    ("readback_ms", m.readback_ms),
                ] {
                    rows.push(row(q, Some(v), "ms"));
                }
                rows.push(row("fps", f.fps, "1/s"));
                if let Some(p) = f.shading_passes {
                    rows.push(row("shading_passes", Some(p as f64), "passes"));
                }
                if let Some(mem) = &f.memory {
                    rows.push(row("device_bytes", Some(mem.total as f64), "bytes"));
                }
            }
            None => rows.push(row("frame_ms", None, "ms")),
        }
    }
    for q in &r.against_lights {
        rows.push(BenchCsvRow {
            scene: q.scene.clone(),
            mode: format!(
                "{}/{} vs lights",
                shadows_name(q.shadows),
                mode_name(q.mode)
            ),
            quantity: "frame_time_ratio",
            value: Some(q.ratio),
            unit: "1",
            ..base("ratio", q.lights)
        });
    }
    for q in &r.ratios {
        rows.push(BenchCsvRow {
            scene: q.scene.clone(),
            mode: format!("{} single/paper-multipass", shadows_name(q.shadows)),
            quantity: "frame_time_ratio",
            value: Some(q.ratio),
            unit: "1",
            ..base("ratio", q.lights)
        });
    }
    for p in &r.memory.pems {
        let row = |quantity, value, unit, source: &str| BenchCsvRow {
            size: Some(p.face as u64),
            format: pem_format_name(p.format).into(),
            quantity,
            value,
            unit,
            source: source.into(),
            note: p.reason.clone().unwrap_or_default(),
            ..base("memory_pem", p.lights)
        };
        rows.push(row("bytes", Some(p.bytes as f64), "bytes", "layout"));
        rows.push(row("mib", Some(p.mib), "MiB", "layout"));
        rows.push(row(
            "fits",
            Some(p.fits as u8 as f64),
            "bool",
            "device limits",
        ));
        if let Some(b) = p.device_bytes {
            rows.push(row("device_bytes", Some(b as f64), "bytes", "layout"));
        }
        if let Some(m) = p.paper_mib {
            rows.push(row("mib", Some(m), "MiB", "paper"));
        }
    }
    for m in &r.sparse_memory {
        let row = |quantity, value, unit| BenchCsvRow {
            size: Some(m.face as u64),
            format: pem_format_name(m.format).into(),
            quantity,
            value,
            unit,
            source: "sparse build".into(),
            ..base("memory_pem_sparse", m.lights)
        };
        rows.push(row("bytes", Some(m.bytes as f64), "bytes"));
        rows.push(row("mib", Some(m.mib), "MiB"));
        rows.push(row("cubes", Some(m.cubes), "1"));
        rows.push(row("texels", Some(m.texels as f64), "texels"));
    }
    for m in &r.memory.shadow_maps {
        let row = |quantity, value, unit, source: &str| BenchCsvRow {
            size: Some(m.map_size as u64),
            format: shadow_format_name(m.format).into(),
            quantity,
            value,
            unit,
            source: source.into(),
            note: m.reason.clone().unwrap_or_default(),
            ..base("memory_shadow", m.lights)
        };
        rows.push(row(
            "moments_bytes",
            Some(m.moments_bytes as f64),
            "bytes",
            "layout",
        ));
        rows.push(row("moments_mib", Some(m.moments_mib), "MiB", "layout"));
        rows.push(row(
            "fits",
            Some(m.fits as u8 as f64),
            "bool",
            "device limits",
        ));
        if let Some(b) = m.total_bytes {
            rows.push(row("total_bytes", Some(b as f64), "bytes", "layout"));
        }
        if let Some(b) = m.atlas_bytes {
            rows.push(row("atlas_bytes", Some(b as f64), "bytes", "layout"));
        }
        if let Some(p) = m.paper_mib {
            rows.push(row("moments_mib", Some(p), "MiB", "paper"));
        }
    }
    for b in &r.rebuild {
        let row = |quantity, value, note: &Option<String>| BenchCsvRow {
            size: Some(b.face as u64),
            format: pem_format_name(r.settings.pem_format).into(),
            quantity,
            value,
            unit: "ms",
            source: "wall-clock".into(),
            note: note.clone().unwrap_or_default(),
            ..base("rebuild", b.lights)
        };
        rows.push(row("median_cut_ms", b.median_cut_ms, &None));
        rows.push(row("sparse_cpu_build_ms", b.sparse_build_ms, &None));
        rows.push(row(
            "sparse_gpu_build_ms",
            b.sparse_gpu_ms,
            &b.sparse_skipped,
        ));
        rows.push(row("gpu_build_ms", b.gpu_build_ms, &b.gpu_skipped));
        rows.push(row("cpu_build_ms", b.cpu_build_ms, &b.cpu_skipped));
        rows.push(BenchCsvRow {
            unit: "bytes",
            source: "layout".into(),
            ..row(
                "sparse_bytes",
                Some(b.sparse_bytes as f64),
                &b.sparse_skipped,
            )
        });
    }
    rows
}

/// Writes [`csv_rows`] to `path` with a header, atomically.
fn write_csv(path: &Path, r: &BenchReport) -> anyhow::Result<()> {
    use pemlight_core::image_io::{write_atomically, ImageWriteError};
    let rows = csv_rows(r);
    write_atomically(path, |w| {
        let io = |e: csv::Error| ImageWriteError::Io {
            path: path.to_path_buf(),
            source: e.into(),
        };
        let mut out = csv::Writer::from_writer(w);
        for row in &rows {
            out.serialize(row).map_err(io)?;
        }
        out.flush().map_err(|source| ImageWriteError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
    .with_context(|| format!("cannot write --csv {}", path.display()))
}

/// The colour of scene `i` in the plot: the paper's Fig. 7 draws the teapot red and the dragon
/// blue, so the first two scenes take those.
fn scene_colour(i: usize) -> plotters::style::RGBColor {
    const ORDER: [usize; 8] = [2, 4, 3, 5, 0, 6, 7, 1];
    palette(ORDER[i % ORDER.len()])
}

/// One table per shadow format of the memory report: a row per N of `lights`, a column per
/// map size of the paper's table, `cell` the text of each entry (`label` heads the columns).
fn shadow_table(
    out: &mut String,
    r: &BenchReport,
    label: &str,
    lights: &[usize],
    cell: impl Fn(&ShadowMemoryRow) -> String,
) {
    use std::fmt::Write;
    for format in MEMORY_SHADOW_FORMATS {
        let mut header = format!("{:>5}", "N");
        for (size, _) in PAPER_VSM_MIB_ONE_LIGHT {
            let name = format!("{label} {size}² {}", shadow_format_name(format));
            let _ = write!(header, " {name:>22}");
        }
        let _ = writeln!(out, "{header}");
        for &n in lights {
            let mut line = format!("{n:>5}");
            for (size, _) in PAPER_VSM_MIB_ONE_LIGHT {
                let row = r
                    .memory
                    .shadow_maps
                    .iter()
                    .find(|m| m.lights == n && m.map_size == size && m.format == format);
                if let Some(m) = row {
                    let _ = write!(line, " {:>22}", cell(m));
                }
            }
            let _ = writeln!(out, "{line}");
        }
    }
}

/// The curves of the plot: median frame time against N, one per scene and mode (dashed for
/// paper-multipass), over the cases that were measured.
pub fn plot_curves(r: &BenchReport) -> Vec<Curve> {
    let mut curves = Vec::new();
    let mut k = 0;
    for sc in &r.scenes {
        for &shadows in &r.settings.shadows {
            for &mode in &r.settings.modes {
                let points: Vec<(f64, f64)> = r
                    .frames
                    .iter()
                    .filter(|f| f.scene == sc.name && f.mode == mode && f.shadows == shadows)
                    .filter_map(|f| f.median.map(|m| (f.lights as f64, m.frame_ms)))
                    .collect();
                if points.is_empty() {
                    continue;
                }
                curves.push(Curve {
                    label: format!(
                        "{}, {}, {}",
                        sc.name,
                        shadows_name(shadows),
                        mode_name(mode)
                    ),
                    points,
                    color: scene_colour(k),
                    dashed: mode == RenderMode::PaperMultipass,
                });
            }
            k += 1;
        }
    }
    curves
}

/// Writes the Fig. 7-style plot to `path`.
fn write_plot(path: &Path, r: &BenchReport) -> anyhow::Result<()> {
    let curves = plot_curves(r);
    let measured: std::collections::BTreeSet<usize> = r
        .frames
        .iter()
        .filter(|f| f.median.is_some())
        .map(|f| f.lights)
        .collect();
    if measured.len() < 2 {
        bail!(
            "nothing to plot: fewer than two numbers of lights fitted the device (measured: {:?})",
            measured
        );
    }
    let s = &r.settings;
    let title = format!(
        "Frame time against N ({}x{}, median of {} frames)",
        s.width, s.height, s.frames
    );
    // Beside the frame time, the frame time per light: flat or falling where the frame
    // grows at most linearly in N.
    let per_light: Vec<Curve> = curves
        .iter()
        .map(|c| Curve {
            points: c.points.iter().map(|&(n, ms)| (n, ms / n)).collect(),
            ..c.clone()
        })
        .collect();
    let frame = Panel {
        title: "solid: single pass, dashed: paper multi-pass".into(),
        curves,
    };
    let per = Panel {
        title: "frame time / N".into(),
        curves: per_light,
    };
    let img = log_x_plot(
        &title,
        "number of lights N",
        &[(&frame, "frame time (ms)"), (&per, "ms per light")],
        false,
    )?;
    pemlight_core::image_io::write_png_rgb8(path, img.width(), img.height(), img.as_raw())
        .with_context(|| format!("writing plot {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use pemlight_gpu::render::PassTime;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn parse(args: &[&str]) -> BenchArgs {
        Cli::try_parse_from(std::iter::once("bench").chain(args.iter().copied()))
            .unwrap()
            .bench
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
        let data = Path::new("/data");
        let q = parse(&["--quick"]).settings(data).unwrap();
        assert_eq!((q.width, q.height), (160, 120));
        assert_eq!(q.lights, vec![6, 24]);
        assert_eq!(q.frames, 3);
        assert_eq!(q.scenes, vec!["teapot".to_string()]);
        assert_eq!(
            q.modes,
            vec![RenderMode::Single, RenderMode::PaperMultipass]
        );
        let e = parse(&[
            "--quick", "--lights", "48,12,12", "--frames", "7", "--mode", "single",
        ])
        .settings(data)
        .unwrap();
        assert_eq!(e.lights, vec![12, 48], "sorted, duplicates dropped");
        assert_eq!(e.frames, 7);
        assert_eq!(e.modes, vec![RenderMode::Single]);
        assert_eq!((e.width, e.height), (160, 120));
        let d = parse(&[]).settings(data).unwrap();
        assert_eq!(d.lights, DEFAULT_LIGHTS.to_vec());
        assert_eq!(d.scenes, vec!["teapot".to_string(), "dragon".to_string()]);
        assert_eq!(d.face, DEFAULT_FACE);
        assert_eq!(d.shadow_map, DEFAULT_SHADOW_MAP_SIZE);
        let both = parse(&["--scene", "teapot,dragon", "--scene", "x.obj"])
            .settings(data)
            .unwrap();
        assert_eq!(both.scenes, vec!["teapot", "dragon", "x.obj"]);
    }

    #[test]
    fn bad_values_name_the_flag() {
        let data = Path::new("/data");
        for (args, flag) in [
            (&["--lights", "0,6"][..], "--lights"),
            (&["--frames", "0"][..], "--frames"),
            (&["--rebuild-runs", "0"][..], "--rebuild-runs"),
            (&["--pems-per-pass", "0"][..], "--pems-per-pass"),
            (&["--shadow-map", "8"][..], "--shadow-map"),
            (&["--png", "p.png", "--lights", "6"][..], "--png"),
        ] {
            let e = parse(args).settings(data).unwrap_err().to_string();
            assert!(e.contains(flag), "{args:?}: {e}");
        }
        let e = Cli::try_parse_from(["bench", "--mode", "triple"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--mode"), "{e}");
    }

    #[test]
    fn named_scenes_resolve_in_the_data_folder() {
        let data = Path::new("/some/data");
        assert_eq!(
            scene_spec("teapot", data),
            SceneSpec::Data {
                name: "teapot",
                path: PathBuf::from("/some/data/mesh/teapot.obj")
            }
        );
        assert_eq!(
            scene_spec("dragon", data),
            SceneSpec::Data {
                name: "dragon",
                path: PathBuf::from("/some/data/mesh/dragon_vrip_res3.ply")
            }
        );
        assert_eq!(
            scene_spec("a/b.ply", data),
            SceneSpec::File("a/b.ply".into())
        );
    }

    /// Without the data, a named scene is an error naming the file and the variable, except
    /// under `--quick`, which falls back to the built-in scene and says so.
    #[test]
    fn missing_data_fails_or_falls_back_under_quick() {
        let dir = tempfile::tempdir().unwrap();
        let spec = scene_spec("teapot", dir.path());
        let e = format!(
            "{:#}",
            load_bench_scene(&spec, (16, 12), false).unwrap_err()
        );
        assert!(e.contains("mesh/teapot.obj") && e.contains(DATA_ENV), "{e}");
        let b = load_bench_scene(&spec, (16, 12), true).unwrap();
        assert_eq!(b.name, "built-in");
        assert!(b.fallback.unwrap().contains("teapot.obj"));
        assert_eq!((b.scene.camera.width, b.scene.camera.height), (16, 12));
        let e = format!(
            "{:#}",
            load_bench_scene(&SceneSpec::File(dir.path().join("no.obj")), (16, 12), true)
                .unwrap_err()
        );
        assert!(e.contains("no.obj"), "{e}");
    }

    fn pass(name: &str, ms: f64) -> PassTime {
        PassTime {
            name: name.into(),
            passes: 1,
            ms,
            source: TimeSource::GpuTimestamp,
        }
    }

    fn frame(wall_ms: f64, passes: Vec<PassTime>) -> Frame {
        Frame {
            image: pemlight_core::image_io::RgbImage::filled(1, 1, pemlight_core::Rgb::ZERO),
            passes,
            wall_ms,
        }
    }

    /// Breakdown of a frame with known pass times: "other" is the wall time not spent in the
    /// three named categories, and the medians are taken per field.
    #[test]
    fn breakdown_splits_the_wall_time() {
        let f = frame(
            10.0,
            vec![
                pass(SHADOW_RENDER, 2.0),
                pass(SHADOW_BLUR, 1.0),
                pass(DEPTH_PREPASS, 0.5),
                pass(SHADING, 4.0),
                pass(READ_BACK, 1.5),
            ],
        );
        let b = PassBreakdown::of(&f).unwrap();
        assert_eq!(
            (
                b.shadow_render_ms,
                b.shadow_blur_ms,
                b.shading_ms,
                b.other_ms
            ),
            (2.0, 1.0, 4.0, 3.0)
        );
        assert_eq!((b.depth_prepass_ms, b.readback_ms), (0.5, 1.5));
        let slow = PassBreakdown {
            frame_ms: 30.0,
            shading_ms: 1.0,
            ..b
        };
        let fast = PassBreakdown {
            frame_ms: 5.0,
            shading_ms: 9.0,
            ..b
        };
        let m = PassBreakdown::median(&[slow, b, fast]).unwrap();
        assert_eq!((m.frame_ms, m.shading_ms), (10.0, 4.0));
        assert!(PassBreakdown::median(&[]).is_none());
        let e = PassBreakdown::of(&frame(1.0, vec![pass("blit", 1.0)])).unwrap_err();
        assert!(e.to_string().contains("blit"), "{e}");
    }

    /// wgpu's default limits: 256 layers hold 42 PEMs (6 layers each), 256 MiB per allocation.
    fn small_limits() -> wgpu::Limits {
        wgpu::Limits::default()
    }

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

    fn measured_row(scene: &str, mode: RenderMode, lights: usize, frame_ms: f64) -> FrameRow {
        let mut r = frame_row(
            scene,
            (mode, ShadowMode::Regions),
            lights,
            Err(String::new()),
        );
        r.skipped = None;
        r.median = Some(PassBreakdown {
            frame_ms,
            ..PassBreakdown::default()
        });
        r
    }

    /// Each shadow mode is paired with `lights` of the same scene, N and render mode, and
    /// only where both were measured: 6 ms against 4 ms is 1.5.
    #[test]
    fn lights_ratios_pair_each_mode_with_the_baseline() {
        let row = |shadows, mode, n, ms| {
            let mut r = measured_row("teapot", mode, n, ms);
            r.shadows = shadows;
            r
        };
        let rows = vec![
            row(ShadowMode::Regions, RenderMode::Single, 64, 6.0),
            row(ShadowMode::Lights, RenderMode::Single, 64, 4.0),
            row(ShadowMode::Paper, RenderMode::Single, 64, 10.0),
            row(ShadowMode::Regions, RenderMode::PaperMultipass, 64, 9.0),
            row(ShadowMode::Regions, RenderMode::Single, 6, 1.0),
        ];
        let q = lights_ratios(&rows);
        assert_eq!(q.len(), 2, "{q:?}");
        assert_eq!(
            (q[0].shadows, q[0].lights, q[0].ratio),
            (ShadowMode::Regions, 64, 1.5)
        );
        assert_eq!((q[1].shadows, q[1].ratio), (ShadowMode::Paper, 2.5));
    }

    #[test]
    fn ratios_pair_the_modes_of_one_scene_and_n() {
        let rows = vec![
            measured_row("teapot", RenderMode::Single, 6, 3.0),
            measured_row("teapot", RenderMode::PaperMultipass, 6, 4.0),
            measured_row("dragon", RenderMode::PaperMultipass, 6, 8.0),
            measured_row("teapot", RenderMode::Single, 24, 5.0),
            frame_row(
                "teapot",
                (RenderMode::PaperMultipass, ShadowMode::Regions),
                24,
                Err("too big".into()),
            ),
        ];
        let q = ratios(&rows);
        assert_eq!(q.len(), 1, "{q:?}");
        assert_eq!(
            (q[0].scene.as_str(), q[0].lights, q[0].ratio),
            ("teapot", 6, 0.75)
        );
    }

    fn tiny_report() -> BenchReport {
        let settings = parse(&["--quick"]).settings(Path::new("/data")).unwrap();
        let frames = vec![
            measured_row("teapot", RenderMode::Single, 6, 3.0),
            measured_row("teapot", RenderMode::PaperMultipass, 6, 4.0),
            frame_row(
                "teapot",
                (RenderMode::Single, ShadowMode::Regions),
                24,
                Err("does not fit, really".into()),
            ),
        ];
        BenchReport {
            device: AdapterReport {
                name: "test".into(),
                backend: "vulkan".into(),
                device_type: "CPU".into(),
                driver: String::new(),
                driver_info: String::new(),
                max_texture_array_layers: 256,
                max_texture_dimension_2d: 8192,
                max_storage_buffer_binding_size: 1 << 27,
                max_buffer_size: 1 << 28,
                max_uniform_buffer_binding_size: 1 << 16,
                max_compute_workgroup_storage_size: 16384,
                max_compute_invocations_per_workgroup: 256,
                max_compute_workgroups_per_dimension: 65535,
                timestamp_query: false,
                timestamp_query_inside_encoders: false,
                timestamp_query_inside_passes: false,
                timestamp_period_ns: 0.0,
                float32_filterable: false,
                cube_array_textures: true,
            },
            cpu_threads: 2,
            scenes: vec![SceneInfo {
                name: "teapot".into(),
                source: "t.obj".into(),
                meshes: 2,
                triangles: 10,
                fallback: None,
            }],
            ratios: ratios(&frames),
            against_lights: lights_ratios(&frames),
            frames,
            memory: memory_table(&small_limits()),
            sparse_memory: vec![],
            rebuild: vec![],
            notes: vec![],
            settings,
        }
    }

    /// The CSV has one header and rows of equal width that read back; a skipped case keeps its
    /// reason (with a comma, quoted) and an empty value.
    #[test]
    fn csv_reads_back_with_one_header() {
        let r = tiny_report();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.csv");
        write_csv(&p, &r).unwrap();
        let mut rd = csv::Reader::from_path(&p).unwrap();
        let header = rd.headers().unwrap().clone();
        assert_eq!(header.iter().next(), Some("table"));
        let rows: Vec<csv::StringRecord> = rd.records().map(|x| x.unwrap()).collect();
        assert_eq!(rows.len(), csv_rows(&r).len());
        assert!(rows.iter().all(|x| x.len() == header.len()));
        let skipped = rows
            .iter()
            .find(|x| &x[0] == "frame_time" && &x[3] == "24")
            .unwrap();
        assert_eq!(&skipped[7], "");
        assert_eq!(&skipped[10], "does not fit, really");
        assert!(rows.iter().any(|x| &x[0] == "ratio" && &x[7] == "0.75"));
    }

    /// One curve per scene and mode, over the measured N only; the multi-pass curve dashed.
    #[test]
    fn plot_curves_follow_scenes_and_modes() {
        let r = tiny_report();
        let c = plot_curves(&r);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].points, vec![(6.0, 3.0)]);
        assert!(!c[0].dashed && c[1].dashed);
        assert_eq!(c[0].color, c[1].color);
        let text = text_report(&r);
        assert!(text.contains("does not fit, really"), "{text}");
        assert!(text.contains("0.750"), "{text}");
    }
}
