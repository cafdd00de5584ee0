//! `pemlight eval`: the quality matrix. Every method of the real-time
//! renderer is compared with the CPU Monte Carlo reference (docs/design.md "Ground truth") over
//! scenes × environments × glossiness g, and the result is written as a markdown table, JSON,
//! CSV and an image grid.
//!
//! **The matrix.** Scenes (`--scenes`): `garment` (`mesh/polo.obj`, an open shell in
//! centimetres, scaled by [`GARMENT_SCALE`] to metres, shaded two-sided as every surface, no
//! ground), `dragon` (`mesh/dragon_vrip_res3.ply`) and `teapot` (`mesh/teapot.obj`), both on
//! the default ground plane exactly as `pemlight bench` loads them, `built-in` (the knot on its
//! ground), or any mesh file (on the default ground). Each is framed by the automatic camera
//! at `--size`. Environments (`--envs`): `sunny` ([`SUNNY_ENV`]), `studio` ([`STUDIO_ENV`]),
//! `default` (the built-in procedural one) or a file; named data comes from the folder of
//! `PEMLIGHT_DATA` (default `../shared/data`). Every mesh but the ground gets the material
//! `kd = --kd`, `ks = --ks` and the glossiness g of the row (`--gloss`); the ground stays the
//! default matte grey. Methods (`--methods`): `regionsN` (the default method, N regions;
//! suffixes `-nocontact`, `-bounded`, `-global`, `-horizon` switch its parts for ablations), `paperN`
//! (the paper, N regions and PEMs with their variance shadow maps; `pemN` is accepted), and
//! the baselines `none` (unshadowed PEMs), `ao` (ambient
//! occlusion) and `lights` (the N region lights as directional lights with shadow maps), all
//! three with N = `--baseline-lights` (default [`BASELINE_LIGHTS`] = 64).
//!
//! **Per environment** the cube map is loaded once at `--face`; the reference renderer and
//! every GPU method see that same cube. For each scene and g the reference is rendered twice,
//! with seeds `--seed` and `--seed + 1` (`--spp` samples per pixel each); the first is the
//! reference, and the difference of the two is the **noise floor** of the row. For each
//! number of lights needed, one [`Lighting`] (median cut, GPU PEMs, calibration) is built and
//! shared by all scenes and methods of that N; per scene and method one [`Renderer`] is made
//! and reused across g through [`Renderer::set_materials`] (the PEMs, lights and shadow maps
//! do not depend on the materials).
//!
//! **Metrics** per cell: mean LDR-FLIP of the tone-mapped images and the relative MSE of the
//! linear values, exactly as `pemlight compare` computes them with its defaults
//! ([`EVAL_TONEMAP`], [`EVAL_EXPOSURE`], `pemlight_reference::compare::REL_MSE_EPSILON`), over
//! two regions ([`ImageRegion`]): the reference's hit mask (the pixels at least half covered by
//! meshes, the ground included: `pemlight_reference::Aovs::hit`, at least half of the
//! reference's primary rays hit a mesh; the background is left out), and the object alone
//! (those pixels whose centre ray hits a mesh other than the ground: where g acts).
//!
//! **Anti-aliasing**: like with like. By default the methods render one sample per pixel
//! ([`EVAL_MSAA`] = 1) and the references send every sample through the pixel centre
//! ([`EVAL_PIXEL_FILTER`]): each pixel compares the shading and the visibility of one
//! surface point, which is what the matrix measures. `--msaa 4 --pixel-filter box` compares
//! the anti-aliased frames (the renderer's default) with box-filtered references instead;
//! on a software rasteriser that costs an order of magnitude more, because lavapipe runs
//! the fragment shader once per sample (the dragon at N = 256, 160×120: shading pass 7.1 s
//! at `--msaa 1`, 78 s at 4), and the silhouettes it adds are the renderer's
//! anti-aliasing, which its own tests check. The noise floor is the same pair between the two references: for
//! the relative MSE that is about twice a reference's own variance against the truth, which
//! every cell's relative MSE also contains once.
//!
//! **Outputs** in `--out DIR`: `table.md` (the summaries of which method wins at each g over
//! all scenes, per region; then per scene × environment a table per region: rows g, columns
//! the noise floor and the methods, cells "FLIP / relMSE", the lowest of each metric among the
//! methods in bold), `results.json`, `results.csv` (one row per cell, with its row's noise
//! floor) and `grid.png` (thumbnails: rows scene × environment × the g of `--grid-gloss`,
//! columns the reference and the methods, the hit-mask FLIP under each). `--keep-images` also
//! writes every image (EXR and PNG, and a FLIP error PNG per cell) under `DIR/images/`.
//!
//! `--quick` is the smoke-sized run the CLI test uses: [`QUICK`] (the built-in scene and
//! environment, g ∈ {0, 0.9}, methods regions6, paper6, none, ao, 40×30 pixels, 16 spp,
//! faces of 32², shadow maps of 64²). `--no-visibility` measures the lighting alone: the
//! references without shadow rays and every method with every region visible. Flags given
//! explicitly win over it.
//!
//! Every flag and every input file is checked before any rendering, so a bad request fails
//! at once naming the flag or file and writes nothing.

use super::bench::{
    data_dir, load_bench_scene, SceneSpec, DATA_ENV, DEFAULT_DATA_DIR, DRAGON_MESH, TEAPOT_MESH,
};
use super::common::{write_json, write_text};
use super::info::BackendArg;
use anyhow::{bail, Context};
use glam::Vec3;
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::image_io::write_png_rgb8;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::scene::file::{
    parse_rgb_or_scalar, parse_size, GroundDesc, MaterialDesc, MeshDesc, ScalarOr3, TransformDesc,
    MAX_FACE_SIZE, MAX_IMAGE_SIDE, MIN_SHADOW_MAP_SIZE,
};
use pemlight_core::scene::settings::{
    RenderSettings, ShadowMode, ShadowSettings, DEFAULT_SHADOW_BUDGET_MIB, MAX_SHADOW_BUDGET_MIB,
};
use pemlight_core::scene::{
    build_scene, resolve_scene, EnvSource, Material, Overrides, Scene, SceneDesc,
};
use pemlight_core::tonemap::ToneMapper;
use pemlight_core::CubeMap;
use pemlight_gpu::context::{ContextOptions, GpuContext};
use pemlight_gpu::render::{Lighting, Renderer, RendererOptions};
use pemlight_gpu::PemFormat;
use pemlight_reference::compare::{compare, Comparison, REL_MSE_EPSILON};
use pemlight_reference::{PixelFilter, ReferenceImage, ReferenceSettings};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The sunny environment inside the data folder: a meadow under a small sun (~69 % of the
/// energy in 0.1 % of the texels).
pub const SUNNY_ENV: &str = "env/park.hdr";
/// The studio environment inside the data folder: softboxes.
pub const STUDIO_ENV: &str = "env/studio.hdr";
/// The garment inside the data folder (an open shell, units cm).
pub const GARMENT_MESH: &str = "mesh/polo.obj";
/// Scale from the garment's centimetres to the world's metres (docs/design.md "Conventions").
pub const GARMENT_SCALE: f32 = 0.01;

/// Default `--scenes`.
pub const DEFAULT_SCENES: [&str; 3] = ["garment", "dragon", "teapot"];
/// Default `--envs`.
pub const DEFAULT_ENVS: [&str; 2] = ["sunny", "studio"];
/// Default `--gloss`: glossiness values from diffuse to mirror, denser where lobes narrow.
pub const DEFAULT_GLOSS: [f32; 6] = [0.0, 0.5, 0.9, 0.95, 0.99, 1.0];
/// Default `--methods`: the default method (`regionsN`) over N, the paper's pipeline at the
/// baseline N and at 256, and the three baselines.
pub const DEFAULT_METHODS: [&str; 9] = [
    "regions6",
    "regions24",
    "regions64",
    "regions256",
    "paper64",
    "paper256",
    "none",
    "ao",
    "lights",
];
/// Default `--baseline-lights`: the N of the `none`, `ao` and `lights` baselines (the
/// renderer's default number of lights).
pub const BASELINE_LIGHTS: usize = 64;
/// Default `--size`: small enough that the full default matrix runs well within 25 minutes
/// on two CPU cores with lavapipe (765 s measured, release build).
pub const DEFAULT_SIZE: (u32, u32) = (160, 120);
/// Default `--spp` of each reference. Chosen so that the noise floor stays well below the
/// methods' errors (the run's table reports it beside them): on dragon · studio the floor's
/// FLIP was 0.024 at 256 spp and 0.016 at 1024, against 0.076 for the best method.
pub const DEFAULT_SPP: u32 = 1024;
/// Default `--face`: the cube-map face of the environment and the PEMs (the bench's).
pub const DEFAULT_FACE: usize = 128;
/// Default `--shadow-map`: smaller than the renderer's 512² because the moment blur and the
/// N depth views dominate a frame on a software rasteriser (README "Performance"); at
/// 160×120 pixels a 128² map is about as fine as the image, and going to 512² moved pem64's
/// FLIP on dragon · studio at g = 0.9 only from 0.140 to 0.137.
pub const DEFAULT_SHADOW_MAP: u32 = 128;
/// Default `--seed` of the first reference; the second uses `seed + 1`.
pub const DEFAULT_SEED: u64 = 1;
/// Samples per pixel of the methods (`--msaa`): one, at the pixel centre (module docs,
/// "Anti-aliasing").
pub const EVAL_MSAA: u32 = 1;
/// Pixel filter of the references (`--pixel-filter`): every sample through the pixel
/// centre, the point the methods shade at [`EVAL_MSAA`] = 1.
pub const EVAL_PIXEL_FILTER: PixelFilter = PixelFilter::Center;
/// Default `--kd`: diffuse albedo of the meshes (grey).
pub const DEFAULT_KD: f32 = 0.3;
/// Default `--ks`: glossy weight of the meshes (grey); kd + ks ≤ 1.
pub const DEFAULT_KS: f32 = 0.5;
/// Default `--grid-gloss`: the rows of the image grid (those of `--gloss`; all of `--gloss`
/// when none of these is among them), diffuse, glossy and mirror.
pub const DEFAULT_GRID_GLOSS: [f32; 3] = [0.0, 0.9, 1.0];
/// Default `--thumb`: width of a grid thumbnail in pixels (the height keeps the aspect).
pub const DEFAULT_THUMB: u32 = 96;
/// Default `--out`.
pub const DEFAULT_OUT: &str = "eval";
/// Tone map of the FLIP comparison: `pemlight compare`'s default.
pub const EVAL_TONEMAP: ToneMapper = ToneMapper::PbrNeutral;
/// Exposure (stops) of the FLIP comparison and the thumbnails: `pemlight compare`'s default.
pub const EVAL_EXPOSURE: f32 = 0.0;
/// The font family of the grid's labels: the embedded DejaVu Sans that
/// `crate::plot::register_fonts` registers.
const FONT: &str = "sans-serif";

/// The values `--quick` gives the flags that are left out.
#[derive(Clone, Copy, Debug)]
pub struct QuickEval {
    /// Scenes.
    pub scenes: &'static [&'static str],
    /// Environments.
    pub envs: &'static [&'static str],
    /// Glossiness values.
    pub gloss: &'static [f32],
    /// Methods.
    pub methods: &'static [&'static str],
    /// Image size.
    pub size: (u32, u32),
    /// Samples per pixel.
    pub spp: u32,
    /// Face size.
    pub face: usize,
    /// Shadow-map size.
    pub shadow_map: u32,
}

/// `--quick` (module docs): no data folder needed, seconds on lavapipe.
pub const QUICK: QuickEval = QuickEval {
    scenes: &["built-in"],
    envs: &["default"],
    gloss: &[0.0, 0.9],
    methods: &["regions6", "paper6", "none", "ao"],
    size: (40, 30),
    spp: 16,
    face: 32,
    shadow_map: 64,
};

/// The flags of `pemlight eval` (module docs). Every flag left out takes the value of
/// [`QUICK`] under `--quick`, else its documented default.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Scenes: `garment`, `dragon`, `teapot` (from the data folder, $PEMLIGHT_DATA, default
    /// ../shared/data), `built-in`, or mesh files; comma separated.
    /// Default: garment,dragon,teapot (built-in with --quick).
    #[arg(long, value_name = "NAME|FILE,…", value_delimiter = ',')]
    pub scenes: Option<Vec<String>>,
    /// Environments: `sunny` (env/park.hdr), `studio` (env/studio.hdr), `default` (built-in)
    /// or files; comma separated. Default: sunny,studio (default with --quick).
    #[arg(long, value_name = "NAME|FILE,…", value_delimiter = ',')]
    pub envs: Option<Vec<String>>,
    /// Glossiness values g in [0, 1] (1 is a mirror), comma separated.
    /// Default: 0,0.5,0.9,0.95,0.99,1 (0,0.9 with --quick).
    #[arg(long, value_name = "G,…", value_delimiter = ',')]
    pub gloss: Option<Vec<f32>>,
    /// Methods: `regionsN` (the default method), `paperN` (the paper's pipeline; also
    /// `pemN`), N ≥ 1, `none`, `ao`, `lights`; comma separated. Default:
    /// regions6,regions24,regions64,regions256,paper64,paper256,none,ao,lights
    /// (regions6,paper6,none,ao with --quick).
    #[arg(long, value_name = "M,…", value_delimiter = ',')]
    pub methods: Option<Vec<String>>,
    /// Number of lights N of the baselines `none`, `ao` and `lights`. Default: 64.
    #[arg(long, value_name = "N")]
    pub baseline_lights: Option<usize>,
    /// Image size. Default: 160x120 (40x30 with --quick).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Samples per pixel of each reference. Default: 1024 (16 with --quick).
    #[arg(long, value_name = "N")]
    pub spp: Option<u32>,
    /// Seed of the reference; the noise floor's second reference uses seed + 1. Default: 1.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Cube-map face size of the environment and the PEMs (a power of two).
    /// Default: 128 (32 with --quick).
    #[arg(long, value_name = "S")]
    pub face: Option<usize>,
    /// Shadow-map size, texels per side. Default: 128 (64 with --quick).
    #[arg(long, value_name = "N")]
    pub shadow_map: Option<u32>,
    /// Memory budget of all shadow maps of a method, MiB (the renderer's `--shadow-budget`).
    /// Default: 512.
    #[arg(long, value_name = "MIB")]
    pub shadow_budget: Option<u32>,
    /// Diffuse albedo of the meshes (not the ground), `R,G,B` or a grey `X`. Default: 0.3.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub kd: Option<Vec3>,
    /// Glossy weight of the meshes (not the ground), `R,G,B` or a grey `X`. Default: 0.5.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub ks: Option<Vec3>,
    /// The g values shown as rows of grid.png (those among --gloss).
    /// Default: 0,0.9,1 (all of --gloss when none of them is among it).
    #[arg(long, value_name = "G,…", value_delimiter = ',')]
    pub grid_gloss: Option<Vec<f32>>,
    /// Width of a grid thumbnail in pixels. Default: 96.
    #[arg(long, value_name = "W")]
    pub thumb: Option<u32>,
    /// Output folder (created if missing). Default: eval.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write every image (EXR, PNG and a FLIP error PNG per cell) under DIR/images/.
    #[arg(long)]
    pub keep_images: bool,
    /// Measure the lighting alone: the references without shadow rays (the exact unshadowed
    /// image of the shading model) and every method with every region fully visible.
    #[arg(long)]
    pub no_visibility: bool,
    /// A smoke-sized run: the built-in scene and environment, g = 0,0.9, methods
    /// regions6,paper6,none,ao, 40x30, 16 spp, faces of 32, shadow maps of 64.
    #[arg(long)]
    pub quick: bool,
    /// Samples per pixel of the methods' multisampling (`render --msaa`): 1, 2, 4 or 8.
    /// Default: 1 (the pixel centre, as the references' default filter).
    #[arg(long, value_name = "N")]
    pub msaa: Option<u32>,
    /// Pixel filter of the references (`reference --pixel-filter`): `box` (the mean over the
    /// pixel square, what multisampling resolves) or `center` (the pixel centre; with
    /// `--msaa 1`, the comparison without anti-aliasing). Default: center.
    #[arg(long, value_enum, value_name = "F")]
    pub pixel_filter: Option<super::reference::PixelFilterArg>,
    /// Worker threads of the reference renderer; 0 uses every core.
    #[arg(long, default_value_t = 0, value_name = "T")]
    pub threads: usize,
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The parts of the regions method that an ablation can switch off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct RegionsVariant {
    /// Contact-hardening penumbrae (`-nocontact` turns them off).
    pub contact: bool,
    /// The median-cut split (`-global`, `-bounded`, `-horizon`; the renderer's default without a
    /// suffix).
    pub split: SplitMode,
}

impl RegionsVariant {
    /// Everything as the renderer's defaults have it: the default method.
    pub fn default_method() -> RegionsVariant {
        RegionsVariant {
            contact: true,
            split: RenderSettings::default().split,
        }
    }

    /// The name suffix of the variant (empty for the default method).
    fn suffix(self) -> String {
        let mut out = String::new();
        if self.split != RenderSettings::default().split {
            out.push('-');
            out.push_str(self.split.name());
        }
        if !self.contact {
            out.push_str("-nocontact");
        }
        out
    }
}

/// A column of the matrix: a real-time method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// The default method (`--shadows regions`) with N regions.
    Regions(usize, RegionsVariant),
    /// The paper: N PEMs weighted by their variance shadow maps.
    Pem(usize),
    /// Unshadowed PEMs (N = `--baseline-lights`).
    None,
    /// PEMs scaled by ambient occlusion (N = `--baseline-lights`).
    Ao,
    /// The N region lights as directional lights with shadow maps (N = `--baseline-lights`).
    Lights,
}

impl Method {
    /// Parses a `--methods` value: `regionsN` (optionally `-nocontact`) or `paperN` (also
    /// `pemN`) with N ≥ 1, `none`, `ao` or `lights`.
    pub fn parse(s: &str) -> Result<Method, String> {
        let full = s;
        let mut variant = RegionsVariant::default_method();
        let mut s = s;
        if s.starts_with("regions") {
            if let Some(base) = s.strip_suffix("-nocontact") {
                (s, variant.contact) = (base, false);
            }
            for split in [SplitMode::Global, SplitMode::Bounded, SplitMode::Horizon] {
                if let Some(base) = s.strip_suffix(&format!("-{}", split.name())) {
                    (s, variant.split) = (base, split);
                }
            }
        }
        match s {
            "none" => return Ok(Method::None),
            "ao" => return Ok(Method::Ao),
            "lights" => return Ok(Method::Lights),
            _ => {}
        }
        let count = |prefix: &str| match s.strip_prefix(prefix).map(str::parse::<usize>) {
            Some(Ok(n)) if n >= 1 => Some(n),
            _ => None,
        };
        if let Some(n) = count("regions") {
            return Ok(Method::Regions(n, variant));
        }
        match count("paper").or_else(|| count("pem")) {
            Some(n) => Ok(Method::Pem(n)),
            None => Err(format!(
                "--methods {full}: unknown method; expected regionsN (with optional suffixes \
                 -global, -bounded or -horizon and -nocontact) or paperN (N ≥ 1, such as regions64; pemN \
                 is paperN), none, ao or lights"
            )),
        }
    }

    /// The name used in the tables and files (`regions64`, `paper64`, `none`, `ao`, `lights`).
    pub fn name(self) -> String {
        match self {
            Method::Regions(n, v) => format!("regions{n}{}", v.suffix()),
            Method::Pem(n) => format!("paper{n}"),
            Method::None => "none".into(),
            Method::Ao => "ao".into(),
            Method::Lights => "lights".into(),
        }
    }

    /// Number of lights the method renders with.
    pub fn lights(self, baseline: usize) -> usize {
        match self {
            Method::Regions(n, _) | Method::Pem(n) => n,
            Method::None | Method::Ao | Method::Lights => baseline,
        }
    }

    /// The median-cut split the method's lights come from.
    pub fn split(self) -> SplitMode {
        match self {
            Method::Regions(_, v) => v.split,
            _ => RenderSettings::default().split,
        }
    }

    /// The renderer's visibility mode (`--shadows`).
    pub fn shadow_mode(self) -> ShadowMode {
        match self {
            Method::Regions(..) => ShadowMode::Regions,
            Method::Pem(_) => ShadowMode::Paper,
            Method::None => ShadowMode::None,
            Method::Ao => ShadowMode::Ao,
            Method::Lights => ShadowMode::Lights,
        }
    }
}

/// What a `--scenes` value names.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneChoice {
    /// The garment of the data folder: the mesh file, scaled to metres, without ground.
    Garment(PathBuf),
    /// The dragon or the teapot of the data folder, on the ground (as `pemlight bench`).
    Data {
        /// `dragon` or `teapot`.
        name: &'static str,
        /// The mesh file.
        path: PathBuf,
    },
    /// The built-in knot on its ground.
    BuiltIn,
    /// A mesh file, on the default ground.
    File(PathBuf),
}

impl SceneChoice {
    /// Resolves a `--scenes` value against the data folder `data`.
    pub fn resolve(value: &str, data: &Path) -> SceneChoice {
        match value {
            "garment" => SceneChoice::Garment(data.join(GARMENT_MESH)),
            "dragon" => SceneChoice::Data {
                name: "dragon",
                path: data.join(DRAGON_MESH),
            },
            "teapot" => SceneChoice::Data {
                name: "teapot",
                path: data.join(TEAPOT_MESH),
            },
            "built-in" => SceneChoice::BuiltIn,
            other => SceneChoice::File(PathBuf::from(other)),
        }
    }

    /// The scene's short name in tables and file names.
    pub fn name(&self) -> String {
        match self {
            SceneChoice::Garment(_) => "garment".into(),
            SceneChoice::Data { name, .. } => name.to_string(),
            SceneChoice::BuiltIn => "built-in".into(),
            SceneChoice::File(p) => stem(p),
        }
    }

    /// The file it needs, if any.
    fn file(&self) -> Option<&Path> {
        match self {
            SceneChoice::Garment(p) | SceneChoice::Data { path: p, .. } | SceneChoice::File(p) => {
                Some(p)
            }
            SceneChoice::BuiltIn => None,
        }
    }

    /// Whether the value named data in the data folder (rather than a file of the user's).
    fn is_data(&self) -> bool {
        matches!(self, SceneChoice::Garment(_) | SceneChoice::Data { .. })
    }
}

/// What an `--envs` value names.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvChoice {
    /// Short name in tables and file names (`sunny`, `studio`, `default`, or the file stem).
    pub name: String,
    /// Where it comes from.
    pub source: EnvSource,
    /// Whether it names data in the data folder.
    pub data: bool,
}

impl EnvChoice {
    /// Resolves an `--envs` value against the data folder `data`.
    pub fn resolve(value: &str, data: &Path) -> EnvChoice {
        let named = |name: &str, file: &str| EnvChoice {
            name: name.into(),
            source: EnvSource::File(data.join(file)),
            data: true,
        };
        match value {
            "sunny" => named("sunny", SUNNY_ENV),
            "studio" => named("studio", STUDIO_ENV),
            "default" => EnvChoice {
                name: "default".into(),
                source: EnvSource::Default,
                data: false,
            },
            other => EnvChoice {
                name: stem(Path::new(other)),
                source: EnvSource::File(PathBuf::from(other)),
                data: false,
            },
        }
    }

    /// The source as text for the reports (`default` or the path).
    pub fn source_text(&self) -> String {
        match &self.source {
            EnvSource::File(p) => p.display().to_string(),
            EnvSource::Default => "default".into(),
            EnvSource::Constant(c) => format!("constant {c}"),
        }
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Everything a run uses, resolved from the flags (written into `results.json`).
#[derive(Clone, Debug, Serialize)]
pub struct EvalSettings {
    /// Whether `--quick` was given.
    pub quick: bool,
    /// Scene names, in table order.
    pub scenes: Vec<String>,
    /// Environment names, in table order.
    pub envs: Vec<String>,
    /// Environment sources (paths or `default`), one per name.
    pub env_sources: Vec<String>,
    /// Glossiness values, ascending.
    #[serde(serialize_with = "decimals")]
    pub gloss: Vec<f32>,
    /// Method names, in column order.
    pub methods: Vec<String>,
    /// N of the baselines `none`, `ao`, `lights`.
    pub baseline_lights: usize,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Samples per pixel of each reference.
    pub spp: u32,
    /// Samples per pixel of the methods' multisampling.
    pub msaa: u32,
    /// Pixel filter of the references.
    pub pixel_filter: PixelFilter,
    /// Seeds of the reference and of the noise floor's second reference.
    pub seeds: [u64; 2],
    /// Face size of the environment cube and the PEMs.
    pub face: usize,
    /// Shadow-map size.
    pub shadow_map: u32,
    /// Memory budget of the shadow maps, MiB.
    pub shadow_budget_mib: u32,
    /// The rest of the shadow settings (the renderer's defaults).
    pub shadow_format: pemlight_core::scene::settings::ShadowFormat,
    /// Whether the shadow maps are blurred by the region's solid angle.
    pub blur: bool,
    /// VSM light-bleeding reduction.
    #[serde(serialize_with = "decimal")]
    pub bleed_reduction: f32,
    /// Diffuse albedo of the meshes (linear RGB).
    #[serde(serialize_with = "decimals")]
    pub kd: [f32; 3],
    /// Glossy weight of the meshes (linear RGB).
    #[serde(serialize_with = "decimals")]
    pub ks: [f32; 3],
    /// The ground's material (the default matte grey).
    pub ground: Material,
    /// Median-cut scheme (the renderer's default).
    pub split: SplitMode,
    /// PEM filter (the renderer's default).
    pub filter: String,
    /// PEM texture format (the default).
    pub pem_format: PemFormat,
    /// Tone map and exposure of FLIP and the thumbnails.
    pub tonemap: ToneMapper,
    /// Exposure in stops.
    #[serde(serialize_with = "decimal")]
    pub exposure: f32,
    /// ε of the relative MSE.
    pub rel_mse_epsilon: f64,
    /// Rows of the image grid.
    #[serde(serialize_with = "decimals")]
    pub grid_gloss: Vec<f32>,
    /// Thumbnail width.
    pub thumb: u32,
    /// Output folder.
    pub out: PathBuf,
    /// Whether every image is kept.
    pub keep_images: bool,
    /// Whether visibility is on (off: `--no-visibility`, the lighting error alone).
    pub visibility: bool,
    /// Reference threads (0: every core).
    pub threads: usize,
    /// The data folder the named scenes and environments come from.
    pub data_dir: PathBuf,
}

/// The resolved flags: the settings, and the scenes, environments and methods they name.
#[derive(Clone, Debug)]
struct Plan {
    settings: EvalSettings,
    scenes: Vec<SceneChoice>,
    envs: Vec<EnvChoice>,
    methods: Vec<Method>,
}

/// Sorts glossiness values and drops duplicates; each must lie in [0, 1] (`flag` names the
/// flag in the error).
fn check_gloss(values: &[f32], flag: &str) -> anyhow::Result<Vec<f32>> {
    if values.is_empty() {
        bail!("{flag}: give at least one glossiness value");
    }
    if let Some(g) = values.iter().find(|g| !(0.0..=1.0).contains(*g)) {
        bail!("{flag} {g}: a glossiness must lie in [0, 1] (1 is a mirror)");
    }
    let mut v = values.to_vec();
    v.sort_by(f32::total_cmp);
    v.dedup();
    Ok(v)
}

/// Drops repeated values, keeping the first of each.
fn dedup_keep_order<T: PartialEq + Clone>(values: &[T]) -> Vec<T> {
    let mut out: Vec<T> = Vec::with_capacity(values.len());
    for v in values {
        if !out.contains(v) {
            out.push(v.clone());
        }
    }
    out
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

impl EvalArgs {
    /// The settings of this run: each flag given, else the [`QUICK`] value under `--quick`,
    /// else the default; `data` resolves the named scenes and environments. Checks every
    /// value and that every input file exists, naming the flag (and the file).
    fn plan(&self, data: &Path) -> anyhow::Result<Plan> {
        let q = self.quick;
        let scene_values = self
            .scenes
            .clone()
            .unwrap_or_else(|| strings(if q { QUICK.scenes } else { &DEFAULT_SCENES }));
        let env_values = self
            .envs
            .clone()
            .unwrap_or_else(|| strings(if q { QUICK.envs } else { &DEFAULT_ENVS }));
        let method_values = self
            .methods
            .clone()
            .unwrap_or_else(|| strings(if q { QUICK.methods } else { &DEFAULT_METHODS }));
        let gloss_values = self.gloss.clone().unwrap_or_else(|| {
            if q {
                QUICK.gloss.to_vec()
            } else {
                DEFAULT_GLOSS.to_vec()
            }
        });

        let methods: Vec<Method> = method_values
            .iter()
            .map(|m| Method::parse(m).map_err(anyhow::Error::msg))
            .collect::<anyhow::Result<_>>()?;
        let methods = dedup_keep_order(&methods);
        if methods.is_empty() {
            bail!("--methods: give at least one method");
        }
        let gloss = check_gloss(&gloss_values, "--gloss")?;
        let msaa = self.msaa.unwrap_or(EVAL_MSAA);
        if !pemlight_core::scene::settings::MSAA_COUNTS.contains(&msaa) {
            bail!("--msaa {msaa}: the sample count must be 1, 2, 4 or 8");
        }
        let pixel_filter = self
            .pixel_filter
            .map_or(EVAL_PIXEL_FILTER, PixelFilter::from);
        let baseline_lights = self.baseline_lights.unwrap_or(BASELINE_LIGHTS);
        if baseline_lights == 0 {
            bail!("--baseline-lights 0: the baselines need at least one light");
        }
        let (width, height) = self
            .size
            .unwrap_or(if q { QUICK.size } else { DEFAULT_SIZE });
        if width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
            bail!("--size {width}x{height}: at most {MAX_IMAGE_SIDE} pixels per side");
        }
        let spp = self.spp.unwrap_or(if q { QUICK.spp } else { DEFAULT_SPP });
        if spp == 0 {
            bail!("--spp 0: each reference needs at least one sample per pixel");
        }
        super::common::check_range("--spp", spp, 1, super::common::MAX_SPP)?;
        super::common::check_range("--threads", self.threads, 0, super::common::MAX_THREADS)?;
        let seed = self.seed.unwrap_or(DEFAULT_SEED);
        let Some(seed2) = seed.checked_add(1) else {
            bail!("--seed {seed}: the second reference needs seed + 1; give a smaller seed");
        };
        let face = self
            .face
            .unwrap_or(if q { QUICK.face } else { DEFAULT_FACE });
        if !face.is_power_of_two() || face > MAX_FACE_SIZE {
            bail!("--face {face}: the face size must be a power of two up to {MAX_FACE_SIZE}");
        }
        let shadow_map = self.shadow_map.unwrap_or(if q {
            QUICK.shadow_map
        } else {
            DEFAULT_SHADOW_MAP
        });
        if !(MIN_SHADOW_MAP_SIZE..=MAX_IMAGE_SIDE).contains(&shadow_map) {
            bail!(
                "--shadow-map {shadow_map}: the shadow-map size must be \
                 {MIN_SHADOW_MAP_SIZE}..={MAX_IMAGE_SIDE}"
            );
        }
        let shadow_budget_mib = self.shadow_budget.unwrap_or(DEFAULT_SHADOW_BUDGET_MIB);
        if !(1..=MAX_SHADOW_BUDGET_MIB).contains(&shadow_budget_mib) {
            bail!(
                "--shadow-budget {shadow_budget_mib}: the shadow-map budget must be \
                 1..={MAX_SHADOW_BUDGET_MIB} MiB"
            );
        }
        let kd = self.kd.unwrap_or(Vec3::splat(DEFAULT_KD));
        let ks = self.ks.unwrap_or(Vec3::splat(DEFAULT_KS));
        for (flag, v) in [("--kd", kd), ("--ks", ks)] {
            if !(v.min_element() >= 0.0 && v.max_element() <= 1.0) {
                bail!("{flag} {v}: every channel must lie in [0, 1]");
            }
        }
        let grid_gloss = match &self.grid_gloss {
            Some(v) => {
                let v = check_gloss(v, "--grid-gloss")?;
                if let Some(g) = v.iter().find(|g| !gloss.contains(g)) {
                    bail!("--grid-gloss {g}: not among the --gloss values {gloss:?}");
                }
                v
            }
            None => {
                let v: Vec<f32> = DEFAULT_GRID_GLOSS
                    .iter()
                    .copied()
                    .filter(|g| gloss.contains(g))
                    .collect();
                if v.is_empty() {
                    gloss.clone()
                } else {
                    v
                }
            }
        };
        let thumb = self.thumb.unwrap_or(DEFAULT_THUMB);
        if thumb == 0 || thumb > width.max(1) * 4 {
            bail!(
                "--thumb {thumb}: the thumbnail width must be 1..={}",
                width * 4
            );
        }

        let scenes: Vec<SceneChoice> = dedup_keep_order(&scene_values)
            .iter()
            .map(|s| SceneChoice::resolve(s, data))
            .collect();
        if scenes.is_empty() {
            bail!("--scenes: give at least one scene");
        }
        let envs: Vec<EnvChoice> = dedup_keep_order(&env_values)
            .iter()
            .map(|e| EnvChoice::resolve(e, data))
            .collect();
        if envs.is_empty() {
            bail!("--envs: give at least one environment");
        }
        for (value, s) in dedup_keep_order(&scene_values).iter().zip(&scenes) {
            if let Some(path) = s.file().filter(|p| !p.is_file()) {
                if s.is_data() {
                    bail!(
                        "--scenes {value}: {} does not exist; set {DATA_ENV} to the data folder \
                         (default {DEFAULT_DATA_DIR})",
                        path.display()
                    );
                }
                bail!(
                    "--scenes {value}: no such file (the named scenes are garment, dragon, \
                     teapot and built-in)",
                );
            }
        }
        for s in &scenes {
            if let SceneChoice::File(path) = s {
                if path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
                {
                    bail!(
                        "--scenes {}: scene files are not supported here (the ground and the \
                         materials are the eval's); name a mesh file",
                        path.display()
                    );
                }
            }
        }
        for (value, e) in dedup_keep_order(&env_values).iter().zip(&envs) {
            if let EnvSource::File(path) = &e.source {
                if !path.exists() {
                    if e.data {
                        bail!(
                            "--envs {value}: {} does not exist; set {DATA_ENV} to the data \
                             folder (default {DEFAULT_DATA_DIR})",
                            path.display()
                        );
                    }
                    bail!(
                        "--envs {value}: no such file (the named environments are sunny, \
                         studio and default)"
                    );
                }
            }
        }
        let unique = |names: Vec<String>, flag: &str| -> anyhow::Result<Vec<String>> {
            for (i, n) in names.iter().enumerate() {
                if names[..i].contains(n) {
                    bail!("{flag}: two values are both named {n}; rename one of the files");
                }
            }
            Ok(names)
        };
        let scene_names = unique(scenes.iter().map(SceneChoice::name).collect(), "--scenes")?;
        let env_names = unique(envs.iter().map(|e| e.name.clone()).collect(), "--envs")?;

        let defaults = RenderSettings::default();
        let shadows = ShadowSettings::default();
        let settings = EvalSettings {
            quick: q,
            scenes: scene_names,
            envs: env_names,
            env_sources: envs.iter().map(EnvChoice::source_text).collect(),
            gloss,
            methods: methods.iter().map(|m| m.name()).collect(),
            baseline_lights,
            width,
            height,
            spp,
            msaa,
            pixel_filter,
            seeds: [seed, seed2],
            face,
            shadow_map,
            shadow_budget_mib,
            shadow_format: shadows.format,
            blur: shadows.blur,
            bleed_reduction: shadows.bleed_reduction,
            kd: kd.to_array(),
            ks: ks.to_array(),
            ground: pemlight_core::scene::procedural::ground_material(),
            split: defaults.split,
            filter: defaults.filter.name(),
            pem_format: PemFormat::default(),
            tonemap: EVAL_TONEMAP,
            exposure: EVAL_EXPOSURE,
            rel_mse_epsilon: REL_MSE_EPSILON,
            grid_gloss,
            thumb,
            out: self
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT)),
            keep_images: self.keep_images,
            visibility: !self.no_visibility,
            threads: self.threads,
            data_dir: data.to_path_buf(),
        };
        Ok(Plan {
            settings,
            scenes,
            envs,
            methods,
        })
    }
}

impl EvalSettings {
    /// The full command line that reproduces this run (every setting spelled out).
    pub fn command(&self) -> String {
        let list = |v: &[String]| v.join(",");
        let gloss = |v: &[f32]| {
            v.iter()
                .map(|g| g.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let rgb = |c: [f32; 3]| {
            if c[0] == c[1] && c[1] == c[2] {
                c[0].to_string()
            } else {
                format!("{},{},{}", c[0], c[1], c[2])
            }
        };
        let scenes: Vec<String> = self.scenes.clone();
        let mut cmd = format!(
            "pemlight eval --scenes {} --envs {} --gloss {} --methods {} --baseline-lights {} \
             --size {}x{} --spp {} --msaa {} --pixel-filter {} --seed {} --face {} \
             --shadow-map {} --kd {} --ks {} --grid-gloss {} --thumb {} --out {}",
            list(&scenes),
            self.env_arg_list(),
            gloss(&self.gloss),
            list(&self.methods),
            self.baseline_lights,
            self.width,
            self.height,
            self.spp,
            self.msaa,
            self.pixel_filter.as_str(),
            self.seeds[0],
            self.face,
            self.shadow_map,
            rgb(self.kd),
            rgb(self.ks),
            gloss(&self.grid_gloss),
            self.thumb,
            self.out.display()
        );
        if self.keep_images {
            cmd.push_str(" --keep-images");
        }
        if !self.visibility {
            cmd.push_str(" --no-visibility");
        }
        if self.shadow_budget_mib != DEFAULT_SHADOW_BUDGET_MIB {
            cmd.push_str(&format!(" --shadow-budget {}", self.shadow_budget_mib));
        }
        cmd
    }

    /// `--envs` as given: the names of named environments, else the source.
    fn env_arg_list(&self) -> String {
        self.envs
            .iter()
            .zip(&self.env_sources)
            .map(|(n, s)| match n.as_str() {
                "sunny" | "studio" | "default" => n.clone(),
                _ => s.clone(),
            })
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// A scene of the matrix, loaded once.
#[derive(Clone, Debug)]
struct EvalScene {
    name: String,
    /// The scene with every mesh's material as loaded; [`EvalScene::with_gloss`] sets them.
    scene: Scene,
    /// Whether the last mesh is the ground plane (which keeps its own material).
    ground: bool,
    /// Row-major, per pixel: whether the primary ray through the pixel centre hits a mesh
    /// other than the ground (the [`ImageRegion::Object`] pixels), cast exactly as the reference
    /// renderer casts it.
    object: Vec<bool>,
}

impl EvalScene {
    /// The materials of the meshes at glossiness `g`: `kd`, `ks`, `g` on every mesh, the
    /// ground (the last mesh, when there is one) keeping its own.
    fn materials(&self, kd: Vec3, ks: Vec3, g: f32) -> Vec<Material> {
        let n = self.scene.meshes.len();
        self.scene
            .meshes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                if self.ground && i + 1 == n {
                    m.material
                } else {
                    Material { kd, ks, gloss: g }
                }
            })
            .collect()
    }

    /// The scene with [`EvalScene::materials`] applied.
    fn with_gloss(&self, kd: Vec3, ks: Vec3, g: f32) -> Scene {
        let mut s = self.scene.clone();
        for (m, mat) in s.meshes.iter_mut().zip(self.materials(kd, ks, g)) {
            m.material = mat;
        }
        s
    }
}

/// Loads scene `choice` framed by the automatic camera at `size` (module docs).
fn load_eval_scene(choice: &SceneChoice, size: (u32, u32)) -> anyhow::Result<EvalScene> {
    let name = choice.name();
    let overrides = Overrides {
        size: Some(size),
        ..Overrides::default()
    };
    let (scene, ground) = match choice {
        SceneChoice::Garment(path) => {
            let desc = SceneDesc {
                meshes: vec![MeshDesc {
                    path: path.clone(),
                    transform: TransformDesc {
                        scale: Some(ScalarOr3::Scalar(GARMENT_SCALE)),
                        ..TransformDesc::default()
                    },
                    material: MaterialDesc::default(),
                    shadows: None,
                    fps: None,
                }],
                ground: Some(GroundDesc {
                    enabled: Some(false),
                    ..GroundDesc::default()
                }),
                ..SceneDesc::default()
            };
            let (scene, _) = build_scene(desc, Path::new("."), &overrides)
                .with_context(|| format!("cannot load --scenes garment ({})", path.display()))?;
            (scene, false)
        }
        SceneChoice::Data { name, path } => {
            let spec = SceneSpec::Data {
                name,
                path: path.clone(),
            };
            let s = load_bench_scene(&spec, size, false)
                .with_context(|| format!("cannot load --scenes {name}"))?;
            (s.scene, true)
        }
        SceneChoice::BuiltIn => {
            let (scene, _) =
                resolve_scene(None, &overrides).context("cannot build the built-in scene")?;
            (scene, true)
        }
        SceneChoice::File(path) => {
            let s = load_bench_scene(&SceneSpec::File(path.clone()), size, false)
                .with_context(|| format!("cannot load --scenes {}", path.display()))?;
            (s.scene, true)
        }
    };
    let object = object_pixels(&scene, ground)
        .with_context(|| format!("cannot trace the pixels of --scenes {name}"))?;
    Ok(EvalScene {
        name,
        scene,
        ground,
        object,
    })
}

/// Per pixel (row-major): whether the primary ray through its centre (docs/design.md "Camera")
/// hits a mesh other than the ground (the last mesh when `ground`), by the reference
/// renderer's own BVH.
fn object_pixels(scene: &Scene, ground: bool) -> anyhow::Result<Vec<bool>> {
    let accel = pemlight_reference::accel::Accel::new(scene)?;
    let cam = &scene.camera;
    let ground_index = ground.then(|| scene.meshes.len().saturating_sub(1));
    let mut out = Vec::with_capacity(cam.width as usize * cam.height as usize);
    for j in 0..cam.height {
        for i in 0..cam.width {
            let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
            let hit = accel.intersect(o, d, 0.0, f32::INFINITY);
            out.push(hit.is_some_and(|h| Some(h.mesh) != ground_index));
        }
    }
    Ok(out)
}

/// Serialises a glossiness (or another decimal flag value) as the decimal number it was
/// written as (`0.9`, not the `f32`'s `0.899999976…`).
fn decimal<S: serde::Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(x.to_string().parse().unwrap_or(*x as f64))
}

/// [`decimal`] for a list.
fn decimals<S: serde::Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for x in v {
        seq.serialize_element(&x.to_string().parse::<f64>().unwrap_or(*x as f64))?;
    }
    seq.end()
}

/// The metrics of one comparison over one region.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean LDR-FLIP over the region.
    pub flip: f64,
    /// Relative MSE over the region.
    pub rel_mse: f64,
    /// RMSE over the region.
    pub rmse: f64,
    /// PSNR of the tone-mapped images in dB; `None` when they are identical.
    pub psnr: Option<f64>,
    /// Pixels compared.
    pub pixels: usize,
}

impl Metrics {
    fn of(c: &Comparison) -> Metrics {
        Metrics {
            flip: c.flip,
            rel_mse: c.rel_mse,
            rmse: c.rmse,
            psnr: c.psnr.is_finite().then_some(c.psnr),
            pixels: c.pixels,
        }
    }
}

/// Which pixels a metric covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageRegion {
    /// The reference's hit mask: every pixel whose primary ray hits a mesh, the ground
    /// included (the geometry mask).
    Mask,
    /// The pixels of the meshes other than the ground: where g acts. Scenes without a
    /// ground (the garment) have the same numbers in both regions.
    Object,
}

impl ImageRegion {
    /// Both, in report order.
    pub const ALL: [ImageRegion; 2] = [ImageRegion::Mask, ImageRegion::Object];

    /// What the region is, for headings.
    pub fn describe(self) -> &'static str {
        match self {
            ImageRegion::Mask => "whole hit mask (meshes and ground)",
            ImageRegion::Object => "object only (ground excluded)",
        }
    }

    /// The cell's metrics over this region (`None`: the region is empty in the image).
    pub fn of_cell(self, c: &Cell) -> Option<&Metrics> {
        match self {
            ImageRegion::Mask => Some(&c.mask),
            ImageRegion::Object => c.object.as_ref(),
        }
    }

    /// The noise floor over this region.
    pub fn of_reference(self, r: &ReferenceRow) -> Option<&Metrics> {
        match self {
            ImageRegion::Mask => Some(&r.noise),
            ImageRegion::Object => r.object_noise.as_ref(),
        }
    }
}

/// A reference row: the reference of one (scene, environment, g) and its noise floor (the
/// metrics between the references of the two seeds).
#[derive(Clone, Debug, Serialize)]
pub struct ReferenceRow {
    /// Scene name.
    pub scene: String,
    /// Environment name.
    pub env: String,
    /// Glossiness.
    #[serde(serialize_with = "decimal")]
    pub gloss: f32,
    /// Noise floor over the hit mask.
    pub noise: Metrics,
    /// Noise floor over the object alone.
    pub object_noise: Option<Metrics>,
    /// Rays traced by the two references together.
    pub rays: u64,
    /// Render seconds of the two references together (wall clock, all threads).
    pub seconds: f64,
    /// `rays / seconds`.
    pub rays_per_second: f64,
}

/// One cell of the matrix.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    /// Scene name.
    pub scene: String,
    /// Environment name.
    pub env: String,
    /// Glossiness.
    #[serde(serialize_with = "decimal")]
    pub gloss: f32,
    /// Method name.
    pub method: String,
    /// Lights the method rendered with.
    pub lights: usize,
    /// Metrics over the hit mask.
    pub mask: Metrics,
    /// Metrics over the object alone (`None` when no object pixel is visible).
    pub object: Option<Metrics>,
}

/// A method's standing at one g over all scenes and environments, in one region.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MethodSummary {
    /// Method name.
    pub method: String,
    /// Mean of the cells' FLIP.
    pub mean_flip: f64,
    /// Mean of the cells' relative MSE.
    pub mean_rel_mse: f64,
    /// In how many (scene, environment) pairs it has the lowest FLIP (ties count for all).
    pub wins: usize,
}

/// Which method wins at one g, in one region.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct GlossSummary {
    /// The pixels the metrics cover.
    pub region: ImageRegion,
    /// Glossiness.
    #[serde(serialize_with = "decimal")]
    pub gloss: f32,
    /// The method of the lowest mean FLIP.
    pub winner_flip: String,
    /// The method of the lowest mean relative MSE.
    pub winner_rel_mse: String,
    /// Number of (scene, environment) pairs with cells in this region.
    pub pairs: usize,
    /// Every method, in column order.
    pub methods: Vec<MethodSummary>,
    /// The largest noise-floor FLIP at this g.
    pub max_noise_flip: f64,
    /// The largest noise-floor relative MSE at this g.
    pub max_noise_rel_mse: f64,
}

/// Timings of the run, seconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timing {
    /// The whole run.
    pub total_s: f64,
    /// Loading scenes and environments.
    pub load_s: f64,
    /// Reference renders (both seeds).
    pub reference_s: f64,
    /// Lighting builds (median cut, GPU PEMs, calibration).
    pub lighting_s: f64,
    /// Renderer set-up and GPU frames.
    pub gpu_s: f64,
    /// Comparisons.
    pub compare_s: f64,
}

/// The device the GPU methods ran on (from `pemlight_gpu::context::AdapterReport`).
#[derive(Clone, Debug, Serialize)]
pub struct Device {
    /// Adapter name as the driver reports it.
    pub name: String,
    /// wgpu backend.
    pub backend: String,
    /// Discrete, integrated, virtual, CPU or other.
    pub device_type: String,
    /// Driver name and version.
    pub driver: String,
}

impl Device {
    fn of(info: &pemlight_gpu::context::AdapterReport) -> Device {
        Device {
            name: info.name.clone(),
            backend: info.backend.clone(),
            device_type: info.device_type.clone(),
            driver: format!("{} {}", info.driver, info.driver_info),
        }
    }
}

/// Everything the run measured.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    /// The command that reproduces the run.
    pub command: String,
    /// The device the GPU methods ran on.
    pub device: Device,
    /// The settings.
    pub settings: EvalSettings,
    /// Reference rays per second over all references (rays / render seconds).
    pub reference_rays_per_second: f64,
    /// One row per (scene, environment, g).
    pub references: Vec<ReferenceRow>,
    /// One cell per (scene, environment, g, method).
    pub cells: Vec<Cell>,
    /// Which method wins at each g, over the hit mask then over the object alone.
    pub summary: Vec<GlossSummary>,
    /// Where the time went.
    pub timing: Timing,
}

/// Summarises `cells` per g of `gloss` over all (scene, environment) pairs in `region`,
/// with the methods in the order of `methods`. Cells without pixels in the region are left
/// out of the means.
pub fn summarise(
    gloss: &[f32],
    methods: &[String],
    cells: &[Cell],
    references: &[ReferenceRow],
    region: ImageRegion,
) -> Vec<GlossSummary> {
    let mut out = Vec::new();
    for &g in gloss {
        let at: Vec<(&Cell, &Metrics)> = cells
            .iter()
            .filter(|c| c.gloss == g)
            .filter_map(|c| region.of_cell(c).map(|m| (c, m)))
            .collect();
        let mut pairs: Vec<(&str, &str)> = Vec::new();
        for (c, _) in &at {
            if !pairs.contains(&(&c.scene, &c.env)) {
                pairs.push((&c.scene, &c.env));
            }
        }
        let mut wins = vec![0usize; methods.len()];
        for (scene, env) in &pairs {
            let row: Vec<&(&Cell, &Metrics)> = at
                .iter()
                .filter(|(c, _)| c.scene == *scene && c.env == *env)
                .collect();
            let best = row
                .iter()
                .map(|(_, m)| m.flip)
                .fold(f64::INFINITY, f64::min);
            for (c, _) in row.iter().filter(|(_, m)| m.flip == best) {
                if let Some(k) = methods.iter().position(|m| *m == c.method) {
                    wins[k] += 1;
                }
            }
        }
        let summaries: Vec<MethodSummary> = methods
            .iter()
            .zip(&wins)
            .map(|(name, &w)| {
                let mine: Vec<&Metrics> = at
                    .iter()
                    .filter(|(c, _)| c.method == *name)
                    .map(|(_, m)| *m)
                    .collect();
                let n = mine.len().max(1) as f64;
                MethodSummary {
                    method: name.clone(),
                    mean_flip: mine.iter().map(|m| m.flip).sum::<f64>() / n,
                    mean_rel_mse: mine.iter().map(|m| m.rel_mse).sum::<f64>() / n,
                    wins: w,
                }
            })
            .collect();
        let argmin = |key: fn(&MethodSummary) -> f64| {
            summaries
                .iter()
                .min_by(|a, b| key(a).total_cmp(&key(b)))
                .map(|s| s.method.clone())
                .unwrap_or_default()
        };
        let noise: Vec<&Metrics> = references
            .iter()
            .filter(|r| r.gloss == g)
            .filter_map(|r| region.of_reference(r))
            .collect();
        out.push(GlossSummary {
            region,
            gloss: g,
            winner_flip: argmin(|s| s.mean_flip),
            winner_rel_mse: argmin(|s| s.mean_rel_mse),
            pairs: pairs.len(),
            max_noise_flip: noise.iter().map(|m| m.flip).fold(0.0, f64::max),
            max_noise_rel_mse: noise.iter().map(|m| m.rel_mse).fold(0.0, f64::max),
            methods: summaries,
        });
    }
    out
}

/// `x` with three significant digits (fixed notation from 10⁻³ to 10³, else scientific).
pub fn sig3(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let e = x.abs().log10().floor() as i32;
    if (-3..3).contains(&e) {
        format!("{:.*}", (2 - e).max(0) as usize, x)
    } else {
        format!("{x:.2e}")
    }
}

/// FLIP as printed in the tables (three decimals: FLIP lies in [0, 1]).
fn flip_text(x: f64) -> String {
    format!("{x:.3}")
}

fn bold_if(text: String, bold: bool) -> String {
    if bold {
        format!("**{text}**")
    } else {
        text
    }
}

/// The serde name of a unit enum value (`pbr-neutral`, `global`), for prose.
fn serde_name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The markdown report: how to read it, the summaries (hit mask, object only), then per
/// scene × environment one table for each region.
pub fn markdown(report: &EvalReport) -> String {
    use std::fmt::Write;
    let s = &report.settings;
    let mut md = String::new();
    let _ = writeln!(md, "# pemlight eval: quality against the reference\n");
    let _ = writeln!(md, "Command:\n\n```sh\n{}\n```\n", report.command);
    let _ = writeln!(
        md,
        "GPU methods on **{}** ({}); references on the CPU: {} spp, seeds {} and {}, {:.2} \
         Mrays/s over all references. {}×{} pixels, anti-aliasing: the methods {} sample(s) \
         per pixel (`--msaa`), the references pixel filter {} (`--pixel-filter`); environment \
         faces of {}², shadow maps of \
         {}² ({}, blurred: {}), PEM filter {}, {} median cut. Meshes: kd = {}, ks = {}, \
         glossiness g of the row; the ground plane, where the scene has one, stays matte \
         (kd = {}). The baselines none, ao and lights use N = {}. Environments: {}.\n",
        report.device.name,
        report.device.backend,
        s.spp,
        s.seeds[0],
        s.seeds[1],
        report.reference_rays_per_second / 1e6,
        s.width,
        s.height,
        s.msaa,
        s.pixel_filter.as_str(),
        s.face,
        s.shadow_map,
        serde_name(&s.shadow_format),
        s.blur,
        s.filter,
        serde_name(&s.split),
        rgb_text(s.kd),
        rgb_text(s.ks),
        rgb_text(s.ground.kd.to_array()),
        s.baseline_lights,
        s.envs
            .iter()
            .zip(&s.env_sources)
            .map(|(n, src)| format!("{n} = `{src}`"))
            .collect::<Vec<_>>()
            .join(", "),
    );
    let _ = writeln!(
        md,
        "Each cell is **mean FLIP / relative MSE** against the reference over a region of the \
         image: the reference's **hit mask** (pixels at least half covered by meshes, the \
         ground included: at least half of the reference's primary rays hit one, with the \
         centre filter the centre ray; the background is left out), and the **object only** \
         (those of its pixels whose centre ray hits a mesh other than the ground: where g \
         acts). FLIP is LDR-FLIP of the tone-mapped images ({}, exposure {}), the \
         relative MSE is `mean((t − r)² / (r² + {}))` on linear radiance, both as \
         `pemlight compare` computes them. Lower is better; the lowest FLIP and the lowest \
         relative MSE of each row are in bold. The **noise floor** compares the reference with \
         a second one of another seed: a method at the noise floor is as close as the \
         reference can tell. (For the relative MSE the floor is about twice the reference's own \
         variance, of which every cell also carries one share.)\n",
        serde_name(&s.tonemap),
        s.exposure,
        s.rel_mse_epsilon
    );

    for region in ImageRegion::ALL {
        let rows: Vec<&GlossSummary> = report
            .summary
            .iter()
            .filter(|g| g.region == region)
            .collect();
        let _ = writeln!(
            md,
            "## Which method wins at each g: {}\n",
            region.describe()
        );
        let _ = writeln!(
            md,
            "Mean FLIP / mean relative MSE over the {} scene × environment pairs, and (in \
             parentheses) in how many pairs the method has the lowest FLIP.\n",
            rows.first().map_or(0, |g| g.pairs)
        );
        let mut header = "| g | winner (FLIP) | winner (relMSE) | noise floor (max) |".to_string();
        let mut rule = "|---:|:---|:---|---:|".to_string();
        for m in &s.methods {
            let _ = write!(header, " {m} |");
            rule.push_str("---:|");
        }
        let _ = writeln!(md, "{header}\n{rule}");
        for g in rows {
            let best_flip = g
                .methods
                .iter()
                .map(|m| m.mean_flip)
                .fold(f64::INFINITY, f64::min);
            let best_rel = g
                .methods
                .iter()
                .map(|m| m.mean_rel_mse)
                .fold(f64::INFINITY, f64::min);
            let mut line = format!(
                "| {} | {} | {} | {} / {} |",
                g.gloss,
                g.winner_flip,
                g.winner_rel_mse,
                flip_text(g.max_noise_flip),
                sig3(g.max_noise_rel_mse)
            );
            for m in &g.methods {
                let _ = write!(
                    line,
                    " {} / {} ({}) |",
                    bold_if(flip_text(m.mean_flip), m.mean_flip == best_flip),
                    bold_if(sig3(m.mean_rel_mse), m.mean_rel_mse == best_rel),
                    m.wins
                );
            }
            let _ = writeln!(md, "{line}");
        }
        let _ = writeln!(md);
    }

    for env in &s.envs {
        for scene in &s.scenes {
            // A scene without ground (the garment): the object is the whole mask.
            let same = report
                .cells
                .iter()
                .filter(|c| c.scene == *scene && c.env == *env)
                .all(|c| c.object == Some(c.mask));
            for region in ImageRegion::ALL {
                let _ = writeln!(md, "## {scene} · {env} · {}\n", region.describe());
                if region == ImageRegion::Object && same {
                    let _ = writeln!(
                        md,
                        "No ground in this scene: the object is the whole hit mask, as above.\n"
                    );
                    continue;
                }
                scene_table(&mut md, report, scene, env, region);
            }
        }
    }
    let t = &report.timing;
    let _ = writeln!(
        md,
        "Wall time {:.0} s: references {:.0} s, lights and PEMs {:.0} s, GPU frames {:.0} s, \
         comparisons {:.0} s, loading {:.0} s.",
        t.total_s, t.reference_s, t.lighting_s, t.gpu_s, t.compare_s, t.load_s
    );
    md
}

/// One scene × environment table of `region`: rows g, columns the noise floor and methods.
fn scene_table(md: &mut String, report: &EvalReport, scene: &str, env: &str, region: ImageRegion) {
    use std::fmt::Write;
    let s = &report.settings;
    let mut header = "| g | noise floor |".to_string();
    let mut rule = "|---:|---:|".to_string();
    for m in &s.methods {
        let _ = write!(header, " {m} |");
        rule.push_str("---:|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for &g in &s.gloss {
        let row: Vec<Option<&Metrics>> = s
            .methods
            .iter()
            .map(|m| {
                report
                    .cells
                    .iter()
                    .find(|c| c.scene == scene && c.env == env && c.gloss == g && c.method == *m)
                    .and_then(|c| region.of_cell(c))
            })
            .collect();
        let best_flip = row
            .iter()
            .flatten()
            .map(|m| m.flip)
            .fold(f64::INFINITY, f64::min);
        let best_rel = row
            .iter()
            .flatten()
            .map(|m| m.rel_mse)
            .fold(f64::INFINITY, f64::min);
        let noise = report
            .references
            .iter()
            .find(|r| r.scene == scene && r.env == env && r.gloss == g)
            .and_then(|r| region.of_reference(r))
            .map_or("–".to_string(), |m| {
                format!("{} / {}", flip_text(m.flip), sig3(m.rel_mse))
            });
        let mut line = format!("| {g} | {noise} |");
        for m in &row {
            match m {
                Some(m) => {
                    let _ = write!(
                        line,
                        " {} / {} |",
                        bold_if(flip_text(m.flip), m.flip == best_flip),
                        bold_if(sig3(m.rel_mse), m.rel_mse == best_rel)
                    );
                }
                None => line.push_str(" – |"),
            }
        }
        let _ = writeln!(md, "{line}");
    }
    let _ = writeln!(md);
}

fn rgb_text(c: [f32; 3]) -> String {
    if c[0] == c[1] && c[1] == c[2] {
        c[0].to_string()
    } else {
        format!("({}, {}, {})", c[0], c[1], c[2])
    }
}

/// One CSV row: a cell with its row's noise floor; the object columns are empty where no
/// object pixel is visible.
#[derive(Clone, Debug, Serialize)]
pub struct EvalCsvRow {
    pub scene: String,
    pub env: String,
    pub gloss: f32,
    pub method: String,
    pub lights: usize,
    pub flip: f64,
    pub rel_mse: f64,
    pub rmse: f64,
    /// Empty when the images are identical.
    pub psnr: Option<f64>,
    pub pixels: usize,
    pub object_flip: Option<f64>,
    pub object_rel_mse: Option<f64>,
    pub object_pixels: Option<usize>,
    pub noise_flip: Option<f64>,
    pub noise_rel_mse: Option<f64>,
    pub object_noise_flip: Option<f64>,
    pub object_noise_rel_mse: Option<f64>,
}

/// The CSV rows of `report`, one per cell.
pub fn csv_rows(report: &EvalReport) -> Vec<EvalCsvRow> {
    report
        .cells
        .iter()
        .map(|c| {
            let r = report
                .references
                .iter()
                .find(|r| r.scene == c.scene && r.env == c.env && r.gloss == c.gloss);
            let noise = r.map(|r| &r.noise);
            let object_noise = r.and_then(|r| r.object_noise.as_ref());
            EvalCsvRow {
                scene: c.scene.clone(),
                env: c.env.clone(),
                gloss: c.gloss,
                method: c.method.clone(),
                lights: c.lights,
                flip: c.mask.flip,
                rel_mse: c.mask.rel_mse,
                rmse: c.mask.rmse,
                psnr: c.mask.psnr,
                pixels: c.mask.pixels,
                object_flip: c.object.map(|m| m.flip),
                object_rel_mse: c.object.map(|m| m.rel_mse),
                object_pixels: c.object.map(|m| m.pixels),
                noise_flip: noise.map(|m| m.flip),
                noise_rel_mse: noise.map(|m| m.rel_mse),
                object_noise_flip: object_noise.map(|m| m.flip),
                object_noise_rel_mse: object_noise.map(|m| m.rel_mse),
            }
        })
        .collect()
}

fn write_csv(path: &Path, report: &EvalReport) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in csv_rows(report) {
        w.serialize(row)
            .with_context(|| format!("cannot encode {}", path.display()))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| anyhow::anyhow!("cannot encode {}: {e}", path.display()))?;
    write_text(path, &String::from_utf8_lossy(&bytes))
}

/// A tone-mapped image (sRGB bytes) for the grid.
#[derive(Clone, Debug)]
struct Thumb {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

fn thumb_of(img: &pemlight_core::image_io::RgbImage) -> Thumb {
    Thumb {
        width: img.width as u32,
        height: img.height as u32,
        rgb: img
            .data
            .iter()
            .flat_map(|&c| EVAL_TONEMAP.to_srgb8(c, EVAL_EXPOSURE))
            .collect(),
    }
}

/// One row of the grid: its label lines and the reference then one image per method (with
/// the FLIP under it; `None` for the reference).
#[derive(Clone, Debug)]
struct GridRow {
    label: [String; 3],
    images: Vec<(Thumb, Option<f64>)>,
}

/// Grid geometry, pixels.
const GRID_LABEL_W: u32 = 112;
const GRID_TITLE_H: u32 = 26;
const GRID_HEADER_H: u32 = 20;
const GRID_CAPTION_H: u32 = 15;
const GRID_GAP: u32 = 4;

/// Draws the image grid (module docs) and writes it as a PNG.
fn write_grid(
    path: &Path,
    title: &str,
    columns: &[String],
    rows: &[GridRow],
    thumb_w: u32,
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let (src_w, src_h) = rows
        .first()
        .and_then(|r| r.images.first())
        .map_or((1, 1), |(t, _)| (t.width, t.height));
    let thumb_h = ((thumb_w as f64 * src_h as f64 / src_w as f64).round() as u32).max(1);
    let cell_w = thumb_w + GRID_GAP;
    let cell_h = thumb_h + GRID_CAPTION_H + GRID_GAP;
    let width = GRID_LABEL_W + cell_w * columns.len() as u32 + GRID_GAP;
    let height = GRID_TITLE_H + GRID_HEADER_H + cell_h * rows.len() as u32 + GRID_GAP;
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    let origin = |r: usize, c: usize| {
        (
            GRID_LABEL_W + cell_w * c as u32,
            GRID_TITLE_H + GRID_HEADER_H + cell_h * r as u32,
        )
    };
    for (r, row) in rows.iter().enumerate() {
        for (c, (t, _)) in row.images.iter().enumerate() {
            let src = image::RgbImage::from_raw(t.width, t.height, t.rgb.clone())
                .context("a thumbnail has the wrong number of bytes")?;
            let small = image::imageops::resize(
                &src,
                thumb_w,
                thumb_h,
                image::imageops::FilterType::Triangle,
            );
            let (x0, y0) = origin(r, c);
            for (x, y, px) in small.enumerate_pixels() {
                let k = (((y0 + y) * width + x0 + x) * 3) as usize;
                buf[k..k + 3].copy_from_slice(&px.0);
            }
        }
    }
    crate::plot::register_fonts()?;
    let draw_err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing the grid failed: {e:?}");
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let text = |size: u32| TextStyle::from((FONT, size).into_font()).color(&BLACK);
        root.draw(&Text::new(title.to_string(), (6, 5), text(15)))
            .map_err(draw_err)?;
        for (c, name) in columns.iter().enumerate() {
            let (x, _) = origin(0, c);
            root.draw(&Text::new(
                name.clone(),
                (x as i32, (GRID_TITLE_H + 3) as i32),
                text(13),
            ))
            .map_err(draw_err)?;
        }
        for (r, row) in rows.iter().enumerate() {
            let (_, y) = origin(r, 0);
            for (k, line) in row.label.iter().enumerate() {
                root.draw(&Text::new(
                    line.clone(),
                    (6, (y + 4 + 16 * k as u32) as i32),
                    text(13),
                ))
                .map_err(draw_err)?;
            }
            for (c, (_, flip)) in row.images.iter().enumerate() {
                if let Some(f) = flip {
                    let (x, y) = origin(r, c);
                    root.draw(&Text::new(
                        format!("FLIP {}", flip_text(*f)),
                        (x as i32, (y + thumb_h + 1) as i32),
                        text(11),
                    ))
                    .map_err(draw_err)?;
                }
            }
        }
        root.present().map_err(draw_err)?;
    }
    write_png_rgb8(path, width, height, &buf)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// File-name part of a g value (`0.95` → `g0.95`).
fn gloss_tag(g: f32) -> String {
    format!("g{g}")
}

/// Writes an image as EXR and tone-mapped PNG under `dir` as `name`.
fn keep_image(
    dir: &Path,
    name: &str,
    img: &pemlight_core::image_io::RgbImage,
) -> anyhow::Result<()> {
    let exr = dir.join(format!("{name}.exr"));
    let png = dir.join(format!("{name}.png"));
    pemlight_core::image_io::write_image_pair(&png, &exr, img, EVAL_TONEMAP, EVAL_EXPOSURE)
        .with_context(|| format!("cannot write {} and {}", exr.display(), png.display()))
}

/// The comparison of `test` with `reference` over the hit mask, and the metrics over the
/// object ([`ImageRegion`]; `None` when no object pixel is visible).
fn compare_regions(
    reference: &ReferenceImage,
    test: &pemlight_core::image_io::RgbImage,
    object: &[bool],
    what: &str,
) -> anyhow::Result<(Comparison, Option<Metrics>)> {
    let hit = &reference.aovs.hit;
    let run = |mask: &[bool]| {
        compare(
            &reference.image,
            test,
            Some(mask),
            EVAL_TONEMAP,
            EVAL_EXPOSURE,
        )
        .with_context(|| format!("cannot compare {what} with its reference"))
    };
    let whole = run(hit)?;
    let object: Vec<bool> = hit.iter().zip(object).map(|(&h, &o)| h && o).collect();
    let object = if object.contains(&true) {
        Some(Metrics::of(&run(&object)?))
    } else {
        None
    };
    Ok((whole, object))
}

/// The reference of one (scene, environment, g), kept for the GPU cells.
struct RefEntry {
    scene: usize,
    gloss: usize,
    image: ReferenceImage,
}

/// Runs the quality matrix of `args` (module docs) and writes its outputs into `--out`.
/// Every flag and input file is checked, and every scene and environment loaded, before the
/// output folder is created.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    let data = data_dir();
    let plan = args.plan(&data)?;
    let s = &plan.settings;
    let mut timing = Timing::default();

    // Load everything before any output exists, so that a bad file writes nothing.
    let t0 = Instant::now();
    let scenes: Vec<EvalScene> = plan
        .scenes
        .iter()
        .map(|c| load_eval_scene(c, (s.width, s.height)))
        .collect::<anyhow::Result<_>>()?;
    let env_options = EnvOptions {
        face_size: s.face,
        rotate_deg: 0.0,
        scale: 1.0,
        sanitize: false,
    };
    let cubes: Vec<CubeMap> = plan
        .envs
        .iter()
        .map(|e| {
            load_environment(&e.source, &env_options)
                .map(|(cube, _)| cube)
                .with_context(|| format!("cannot use --envs {}", e.source_text()))
        })
        .collect::<anyhow::Result<_>>()?;
    timing.load_s = t0.elapsed().as_secs_f64();
    let ctx = GpuContext::new(&ContextOptions {
        backend: args.backend.into(),
    })
    .context("no GPU adapter for pemlight eval")?;

    std::fs::create_dir_all(&s.out)
        .with_context(|| format!("cannot create --out {}", s.out.display()))?;
    let images_dir = s.out.join("images");
    if s.keep_images {
        std::fs::create_dir_all(&images_dir)
            .with_context(|| format!("cannot create {}", images_dir.display()))?;
    }

    let (kd, ks) = (Vec3::from(s.kd), Vec3::from(s.ks));
    let n_refs = plan.envs.len() * scenes.len() * s.gloss.len();
    let n_cells = n_refs * plan.methods.len();
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new((2 * n_refs + n_cells) as u64)
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "eval {bar:40} {pos}/{len} renders, {eta} left  {msg}",
    ) {
        bar.set_style(style);
    }
    tracing::info!(
        "eval: {} scenes × {} environments × {} g × {} methods = {n_cells} cells, {} \
         references of {} spp at {}×{}",
        scenes.len(),
        plan.envs.len(),
        s.gloss.len(),
        plan.methods.len(),
        2 * n_refs,
        s.spp,
        s.width,
        s.height
    );

    let mut references = Vec::new();
    let mut cells = Vec::new();
    let mut grid_rows = Vec::new();
    let (mut rays, mut ray_seconds) = (0u64, 0f64);
    let mut ns: Vec<(usize, SplitMode)> = plan
        .methods
        .iter()
        .map(|m| (m.lights(s.baseline_lights), m.split()))
        .collect();
    ns.sort_unstable_by_key(|&(n, split)| (n, split.name()));
    ns.dedup();

    let defaults = RenderSettings::default();
    for (env, cube) in plan.envs.iter().zip(&cubes) {
        // References: two seeds per (scene, g).
        let mut refs: Vec<RefEntry> = Vec::new();
        for (si, scene) in scenes.iter().enumerate() {
            for (gi, &g) in s.gloss.iter().enumerate() {
                bar.set_message(format!("reference {} · {} · g = {g}", scene.name, env.name));
                let t = Instant::now();
                let lit = scene.with_gloss(kd, ks, g);
                let renderer =
                    pemlight_reference::Renderer::new(&lit, cube).with_context(|| {
                        format!(
                            "cannot render the reference of {} · {}",
                            scene.name, env.name
                        )
                    })?;
                let render = |seed: u64| {
                    let r = renderer
                        .render(&ReferenceSettings {
                            spp: s.spp,
                            seed,
                            threads: s.threads,
                            show_background: true,
                            visibility: s.visibility,
                            pixel_filter: s.pixel_filter,
                            ..ReferenceSettings::default()
                        })
                        .with_context(|| {
                            format!(
                                "cannot render the reference of {} · {} · g = {g}",
                                scene.name, env.name
                            )
                        });
                    bar.inc(1);
                    r
                };
                let first = render(s.seeds[0])?;
                let second = render(s.seeds[1])?;
                timing.reference_s += t.elapsed().as_secs_f64();
                let t = Instant::now();
                let what = format!(
                    "{} · {} · g = {g} (seed {})",
                    scene.name, env.name, s.seeds[1]
                );
                let (noise, object_noise) =
                    compare_regions(&first, &second.image, &scene.object, &what)?;
                let noise = Metrics::of(&noise);
                timing.compare_s += t.elapsed().as_secs_f64();
                let (r, sec) = (
                    first.stats.rays_traced + second.stats.rays_traced,
                    first.stats.render_seconds + second.stats.render_seconds,
                );
                rays += r;
                ray_seconds += sec;
                references.push(ReferenceRow {
                    scene: scene.name.clone(),
                    env: env.name.clone(),
                    gloss: g,
                    noise,
                    object_noise,
                    rays: r,
                    seconds: sec,
                    rays_per_second: r as f64 / sec.max(1e-9),
                });
                if s.keep_images {
                    let base = format!("{}_{}_{}", scene.name, env.name, gloss_tag(g));
                    keep_image(&images_dir, &format!("{base}_reference"), &first.image)?;
                    keep_image(&images_dir, &format!("{base}_reference2"), &second.image)?;
                }
                refs.push(RefEntry {
                    scene: si,
                    gloss: gi,
                    image: first,
                });
            }
        }

        // Grid rows of this environment: the references now, the methods as they come.
        let row_base = grid_rows.len();
        let mut row_of = std::collections::HashMap::new();
        for (si, scene) in scenes.iter().enumerate() {
            for (gi, &g) in s.gloss.iter().enumerate() {
                if !s.grid_gloss.contains(&g) {
                    continue;
                }
                let r = refs
                    .iter()
                    .find(|r| r.scene == si && r.gloss == gi)
                    .context("every reference was rendered")?;
                row_of.insert((si, gi), grid_rows.len());
                grid_rows.push(GridRow {
                    label: [scene.name.clone(), env.name.clone(), format!("g = {g}")],
                    images: vec![(thumb_of(&r.image.image), None)],
                });
            }
        }
        let mut env_cells: Vec<(usize, usize, usize, Cell, Thumb)> = Vec::new();

        // The GPU methods: one Lighting per N, one Renderer per (scene, method).
        for &(n, split) in &ns {
            bar.set_message(format!("lights and PEMs, N = {n}, {}", env.name));
            let t = Instant::now();
            let lighting =
                Lighting::new(&ctx, cube.clone(), n, split, &defaults.filter, s.pem_format)
                    .with_context(|| {
                        format!("cannot build N = {n} lights and PEMs of {}", env.name)
                    })?;
            ctx.wait().context("building the PEMs")?;
            timing.lighting_s += t.elapsed().as_secs_f64();
            for (si, scene) in scenes.iter().enumerate() {
                for (mi, method) in plan.methods.iter().enumerate() {
                    if method.lights(s.baseline_lights) != n || method.split() != split {
                        continue;
                    }
                    let t = Instant::now();
                    let options = RendererOptions {
                        shadows: ShadowSettings {
                            mode: method.shadow_mode(),
                            visibility: s.visibility,
                            contact: !matches!(
                                method,
                                Method::Regions(_, RegionsVariant { contact: false, .. })
                            ),
                            map_size: s.shadow_map,
                            budget_mib: s.shadow_budget_mib,
                            ..ShadowSettings::default()
                        },
                        msaa: s.msaa,
                        ..RendererOptions::default()
                    };
                    let first = scene.with_gloss(kd, ks, s.gloss[0]);
                    let mut renderer = Renderer::new(&ctx, &first, &lighting, options)
                        .with_context(|| {
                            format!(
                                "cannot set up {} for {} · {}",
                                method.name(),
                                scene.name,
                                env.name
                            )
                        })?;
                    timing.gpu_s += t.elapsed().as_secs_f64();
                    for (gi, &g) in s.gloss.iter().enumerate() {
                        let what = format!(
                            "{} · {} · g = {g} · {}",
                            scene.name,
                            env.name,
                            method.name()
                        );
                        bar.set_message(what.clone());
                        let t = Instant::now();
                        renderer
                            .set_materials(&ctx, &lighting, &scene.materials(kd, ks, g))
                            .with_context(|| format!("cannot set the materials of {what}"))?;
                        let frame = renderer
                            .render(&ctx)
                            .with_context(|| format!("cannot render {what}"))?;
                        timing.gpu_s += t.elapsed().as_secs_f64();
                        let t = Instant::now();
                        let reference = refs
                            .iter()
                            .find(|r| r.scene == si && r.gloss == gi)
                            .context("every reference was rendered")?;
                        let (c, object) =
                            compare_regions(&reference.image, &frame.image, &scene.object, &what)?;
                        timing.compare_s += t.elapsed().as_secs_f64();
                        if s.keep_images {
                            let base = format!(
                                "{}_{}_{}_{}",
                                scene.name,
                                env.name,
                                gloss_tag(g),
                                method.name()
                            );
                            keep_image(&images_dir, &base, &frame.image)?;
                            let p = images_dir.join(format!("{base}_flip.png"));
                            c.write_error_png(&p)
                                .with_context(|| format!("cannot write {}", p.display()))?;
                        }
                        let cell = Cell {
                            scene: scene.name.clone(),
                            env: env.name.clone(),
                            gloss: g,
                            method: method.name(),
                            lights: n,
                            mask: Metrics::of(&c),
                            object,
                        };
                        env_cells.push((si, gi, mi, cell, thumb_of(&frame.image)));
                        bar.inc(1);
                    }
                }
            }
        }
        // Cells in table order (scene, g, method), whatever order the N loop made them in.
        env_cells.sort_by_key(|(si, gi, mi, _, _)| (*si, *gi, *mi));
        for (si, gi, _, cell, thumb) in env_cells {
            if let Some(&r) = row_of.get(&(si, gi)) {
                grid_rows[r].images.push((thumb, Some(cell.mask.flip)));
            }
            cells.push(cell);
        }
        debug_assert!(grid_rows[row_base..]
            .iter()
            .all(|r| r.images.len() == plan.methods.len() + 1));
        tracing::info!("eval: {} done", env.name);
    }
    bar.finish_and_clear();

    let reference_rays_per_second = rays as f64 / ray_seconds.max(1e-9);
    let summary: Vec<GlossSummary> = ImageRegion::ALL
        .iter()
        .flat_map(|&region| summarise(&s.gloss, &s.methods, &cells, &references, region))
        .collect();
    timing.total_s = start.elapsed().as_secs_f64();
    let report = EvalReport {
        command: s.command(),
        device: Device::of(&ctx.info),
        settings: s.clone(),
        reference_rays_per_second,
        references,
        cells,
        summary,
        timing,
    };

    let table = s.out.join("table.md");
    let json = s.out.join("results.json");
    let csv = s.out.join("results.csv");
    let grid = s.out.join("grid.png");
    write_text(&table, &markdown(&report))?;
    write_json(&json, &serde_json::to_value(&report)?)?;
    write_csv(&csv, &report)?;
    let mut columns = vec!["reference".to_string()];
    columns.extend(s.methods.iter().cloned());
    let title = format!(
        "pemlight eval · FLIP over the hit mask · none/ao/lights at N = {}",
        s.baseline_lights
    );
    write_grid(&grid, &title, &columns, &grid_rows, s.thumb)?;

    print_summary(&report);
    println!(
        "  wrote {}, {}, {}, {}",
        table.display(),
        json.display(),
        csv.display(),
        grid.display()
    );
    Ok(())
}

fn print_summary(report: &EvalReport) {
    let s = &report.settings;
    println!(
        "eval: {} cells ({} scenes × {} environments × {} g × {} methods) in {:.0} s on {} ({})",
        report.cells.len(),
        s.scenes.len(),
        s.envs.len(),
        s.gloss.len(),
        s.methods.len(),
        report.timing.total_s,
        report.device.name,
        report.device.backend
    );
    let rays: u64 = report.references.iter().map(|r| r.rays).sum();
    let secs: f64 = report.references.iter().map(|r| r.seconds).sum();
    println!(
        "  reference: {} renders of {} spp, {rays} rays in {secs:.1} s: {:.3} Mrays/s",
        2 * report.references.len(),
        s.spp,
        report.reference_rays_per_second / 1e6
    );
    for region in ImageRegion::ALL {
        let noise: Vec<&Metrics> = report
            .references
            .iter()
            .filter_map(|r| region.of_reference(r))
            .collect();
        println!(
            "  {}: noise floor (two seeds) FLIP ≤ {}, relMSE ≤ {}",
            region.describe(),
            flip_text(noise.iter().map(|m| m.flip).fold(0.0, f64::max)),
            sig3(noise.iter().map(|m| m.rel_mse).fold(0.0, f64::max))
        );
        for g in report.summary.iter().filter(|g| g.region == region) {
            let best = g
                .methods
                .iter()
                .find(|m| m.method == g.winner_flip)
                .map_or(f64::NAN, |m| m.mean_flip);
            println!(
                "    g = {:<5} winner {} (mean FLIP {}), by relMSE {}",
                g.gloss,
                g.winner_flip,
                flip_text(best),
                g.winner_rel_mse
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn parse(extra: &[&str]) -> EvalArgs {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            eval: EvalArgs,
        }
        Cli::try_parse_from(std::iter::once("pemlight").chain(extra.iter().copied()))
            .expect("flags parse")
            .eval
    }

    #[test]
    fn methods_parse_and_print_back() {
        for name in DEFAULT_METHODS {
            assert_eq!(Method::parse(name).unwrap().name(), name);
        }
        assert_eq!(Method::parse("pem1").unwrap(), Method::Pem(1));
        assert_eq!(Method::parse("pem64").unwrap().lights(7), 64);
        assert_eq!(Method::parse("ao").unwrap().lights(7), 7);
        assert_eq!(Method::Lights.shadow_mode(), ShadowMode::Lights);
        for bad in ["pem", "pem0", "pemx", "PEM6", "shadow", "pem-3", ""] {
            let e = Method::parse(bad).unwrap_err();
            assert!(e.contains("--methods") && e.contains(bad), "{bad}: {e}");
        }
    }

    /// `--quick` fills what is left out; explicit flags win; lists are deduplicated and the
    /// glossiness sorted.
    #[test]
    fn quick_preset_and_explicit_flags() {
        let data = Path::new("/no/data");
        let p = parse(&["--quick"]).plan(data).unwrap();
        assert_eq!(p.settings.scenes, ["built-in"]);
        assert_eq!(p.settings.envs, ["default"]);
        assert_eq!(p.settings.gloss, QUICK.gloss);
        assert_eq!(p.settings.methods, QUICK.methods);
        assert_eq!((p.settings.width, p.settings.height), QUICK.size);
        assert_eq!(p.settings.spp, QUICK.spp);
        assert_eq!(p.settings.seeds, [DEFAULT_SEED, DEFAULT_SEED + 1]);
        assert_eq!(
            p.settings.grid_gloss, QUICK.gloss,
            "grid rows among --gloss"
        );
        let p = parse(&[
            "--quick",
            "--gloss",
            "1,0.5,0.5",
            "--methods",
            "lights,pem12,lights",
            "--spp",
            "3",
        ])
        .plan(data)
        .unwrap();
        assert_eq!(p.settings.gloss, [0.5, 1.0]);
        assert_eq!(p.methods, [Method::Lights, Method::Pem(12)]);
        assert_eq!(p.settings.spp, 3);
        assert_eq!(
            p.settings.grid_gloss,
            [1.0],
            "the defaults' g among --gloss"
        );
    }

    /// The defaults are the documented matrix, and named data resolves in the data folder.
    #[test]
    fn defaults_are_the_documented_matrix() {
        let dir = tempfile::tempdir().unwrap();
        for f in [
            GARMENT_MESH,
            DRAGON_MESH,
            TEAPOT_MESH,
            SUNNY_ENV,
            STUDIO_ENV,
        ] {
            let p = dir.path().join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, b"").unwrap();
        }
        let p = parse(&[]).plan(dir.path()).unwrap();
        assert_eq!(p.settings.scenes, DEFAULT_SCENES);
        assert_eq!(p.settings.envs, DEFAULT_ENVS);
        assert_eq!(p.settings.gloss, DEFAULT_GLOSS);
        assert_eq!(p.settings.methods, DEFAULT_METHODS);
        assert_eq!(p.settings.baseline_lights, 64);
        assert_eq!(
            p.scenes[0],
            SceneChoice::Garment(dir.path().join(GARMENT_MESH))
        );
        assert_eq!(
            p.envs[0].source,
            EnvSource::File(dir.path().join(SUNNY_ENV))
        );
        assert_eq!(p.settings.grid_gloss, DEFAULT_GRID_GLOSS);
        let cmd = p.settings.command();
        assert!(
            cmd.starts_with("pemlight eval --scenes garment,dragon,teapot --envs sunny,studio"),
            "{cmd}"
        );
        assert!(cmd.contains("--gloss 0,0.5,0.9,0.95,0.99,1"), "{cmd}");
        assert_eq!(p.settings.msaa, 1);
        assert_eq!(p.settings.pixel_filter, PixelFilter::Center);
        assert!(cmd.contains("--msaa 1 --pixel-filter center"), "{cmd}");
    }

    #[test]
    fn bad_values_and_missing_files_name_the_flag() {
        let data = Path::new("/no/data");
        let err = |a: &[&str]| format!("{:#}", parse(a).plan(data).unwrap_err());
        let e = err(&["--quick", "--methods", "pem6,phong"]);
        assert!(e.contains("--methods phong"), "{e}");
        assert!(err(&["--quick", "--gloss", "1.5"]).contains("--gloss 1.5"));
        assert!(err(&["--quick", "--spp", "0"]).contains("--spp 0"));
        assert!(err(&["--quick", "--face", "100"]).contains("--face 100"));
        assert!(err(&["--quick", "--shadow-map", "8"]).contains("--shadow-map 8"));
        assert!(err(&["--quick", "--baseline-lights", "0"]).contains("--baseline-lights 0"));
        assert!(err(&["--quick", "--kd", "2"]).contains("--kd"));
        assert!(err(&["--quick", "--grid-gloss", "0.5"]).contains("--grid-gloss 0.5"));
        assert!(err(&["--quick", "--thumb", "0"]).contains("--thumb 0"));
        let e = err(&["--quick", "--seed", &u64::MAX.to_string()]);
        assert!(e.contains("--seed"), "{e}");
        let e = err(&["--scenes", "teapot", "--envs", "default"]);
        assert!(
            e.contains("--scenes teapot")
                && e.contains("/no/data/mesh/teapot.obj")
                && e.contains(DATA_ENV),
            "{e}"
        );
        let e = err(&["--quick", "--envs", "sunny"]);
        assert!(
            e.contains("--envs sunny") && e.contains("/no/data/env/park.hdr"),
            "{e}"
        );
        let e = err(&["--quick", "--scenes", "/no/such.obj"]);
        assert!(
            e.contains("--scenes /no/such.obj") && e.contains("no such file"),
            "{e}"
        );
        let e = err(&["--quick", "--envs", "/no/sky.hdr"]);
        assert!(e.contains("--envs /no/sky.hdr"), "{e}");
    }

    #[test]
    fn three_significant_digits() {
        assert_eq!(sig3(0.0), "0");
        assert_eq!(sig3(0.012345), "0.0123");
        assert_eq!(sig3(0.5), "0.500");
        assert_eq!(sig3(1.0), "1.00");
        assert_eq!(sig3(123.4), "123");
        assert_eq!(sig3(0.001234), "0.00123");
        assert_eq!(sig3(0.0001234), "1.23e-4");
        assert_eq!(sig3(12345.0), "1.23e4");
        assert_eq!(sig3(f64::NAN), "n/a");
    }

    fn metrics(flip: f64, rel_mse: f64) -> Metrics {
        Metrics {
            flip,
            rel_mse,
            rmse: 0.0,
            psnr: None,
            pixels: 10,
        }
    }

    /// A cell whose object metrics are those of the mask scaled by 2 (a different ordering
    /// would need more hand-made data than this test is about).
    fn cell(scene: &str, g: f32, method: &str, flip: f64, rel_mse: f64) -> Cell {
        Cell {
            scene: scene.into(),
            env: "sunny".into(),
            gloss: g,
            method: method.into(),
            lights: 6,
            mask: metrics(flip, rel_mse),
            object: Some(metrics(2.0 * flip, 2.0 * rel_mse)),
        }
    }

    fn reference(scene: &str, g: f32, noise: f64) -> ReferenceRow {
        ReferenceRow {
            scene: scene.into(),
            env: "sunny".into(),
            gloss: g,
            noise: metrics(noise, noise / 10.0),
            object_noise: None,
            rays: 1,
            seconds: 1.0,
            rays_per_second: 1.0,
        }
    }

    /// Hand-made cells where FLIP and relative MSE disagree: the summary's means, wins and
    /// winners follow each metric.
    #[test]
    fn summary_counts_wins_and_means_per_metric() {
        let methods = vec!["pem6".to_string(), "ao".to_string()];
        let mut cells = vec![
            cell("a", 0.0, "pem6", 0.10, 0.5),
            cell("a", 0.0, "ao", 0.20, 0.1),
            cell("b", 0.0, "pem6", 0.30, 0.5),
            cell("b", 0.0, "ao", 0.30, 0.3),
            cell("a", 1.0, "pem6", 0.40, 0.2),
            cell("a", 1.0, "ao", 0.10, 0.9),
        ];
        let refs = vec![
            reference("a", 0.0, 0.01),
            reference("b", 0.0, 0.03),
            reference("a", 1.0, 0.02),
        ];
        let s = summarise(&[0.0, 1.0], &methods, &cells, &refs, ImageRegion::Mask);
        assert_eq!(s.len(), 2);
        let g0 = &s[0];
        assert_eq!(g0.pairs, 2);
        assert_eq!(g0.methods[0].mean_flip, 0.2);
        assert_eq!(g0.methods[1].mean_flip, 0.25);
        assert_eq!(g0.methods[1].mean_rel_mse, 0.2);
        // Pair a: pem6 wins; pair b: a tie counts for both.
        assert_eq!((g0.methods[0].wins, g0.methods[1].wins), (2, 1));
        assert_eq!(
            (g0.winner_flip.as_str(), g0.winner_rel_mse.as_str()),
            ("pem6", "ao")
        );
        assert_eq!(g0.max_noise_flip, 0.03);
        let g1 = &s[1];
        assert_eq!(
            (g1.winner_flip.as_str(), g1.winner_rel_mse.as_str()),
            ("ao", "pem6")
        );
        assert_eq!((g1.methods[0].wins, g1.methods[1].wins), (0, 1));

        // The object region reads the object metrics; a cell without object pixels drops
        // out of its means and pairs, and the references have no object noise here.
        cells[2].object = None;
        cells[3].object = None;
        let o = summarise(&[0.0], &methods, &cells, &refs, ImageRegion::Object);
        assert_eq!(o[0].region, ImageRegion::Object);
        assert_eq!(o[0].pairs, 1);
        assert_eq!(o[0].methods[0].mean_flip, 0.2);
        assert_eq!(o[0].methods[1].mean_rel_mse, 0.2);
        assert_eq!(o[0].max_noise_flip, 0.0);
    }

    /// The lowest FLIP and the lowest relative MSE of a row are bold, each on its own; the
    /// JSON writes glossiness as the decimals given.
    #[test]
    fn markdown_bolds_the_best_of_each_metric() {
        let dir = Path::new("/unused");
        let mut settings = parse(&["--quick", "--methods", "paper6,ao"])
            .plan(dir)
            .unwrap()
            .settings;
        settings.scenes = vec!["a".into()];
        settings.envs = vec!["sunny".into()];
        settings.gloss = vec![0.9];
        let cells = vec![
            cell("a", 0.9, "paper6", 0.10, 0.5),
            cell("a", 0.9, "ao", 0.20, 0.1),
        ];
        let references = vec![reference("a", 0.9, 0.01)];
        let summary = ImageRegion::ALL
            .iter()
            .flat_map(|&r| summarise(&settings.gloss, &settings.methods, &cells, &references, r))
            .collect();
        let report = EvalReport {
            command: settings.command(),
            device: Device {
                name: "test device".into(),
                backend: "none".into(),
                device_type: String::new(),
                driver: String::new(),
            },
            summary,
            settings,
            reference_rays_per_second: 1e6,
            references,
            cells,
            timing: Timing::default(),
        };
        let md = markdown(&report);
        let rows: Vec<&str> = md
            .lines()
            .filter(|l| l.starts_with("| 0.9 | 0.010 / 0.00100 |"))
            .collect();
        assert_eq!(
            rows,
            ["| 0.9 | 0.010 / 0.00100 | **0.100** / 0.500 | 0.200 / **0.100** |"],
            "{md}"
        );
        // The object table: its own numbers, and no object noise floor.
        assert!(
            md.contains("| 0.9 | – | **0.200** / 1.00 | 0.400 / **0.200** |"),
            "{md}"
        );
        assert!(md.contains("## a · sunny · whole hit mask"), "{md}");
        assert!(md.contains("## a · sunny · object only"), "{md}");
        assert!(md.contains("| 0.9 | paper6 | ao |"), "{md}");
        let rows = csv_rows(&report);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].noise_flip, Some(0.01));
        assert_eq!(rows[1].object_flip, Some(0.4));
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["cells"][0]["gloss"], serde_json::json!(0.9));
        assert_eq!(json["settings"]["gloss"], serde_json::json!([0.9]));

        // A scene whose object is its whole mask (no ground) gets a note, not a second
        // copy of the same table.
        let mut report = report;
        for c in &mut report.cells {
            c.object = Some(c.mask);
        }
        let md = markdown(&report);
        assert!(md.contains("No ground in this scene"), "{md}");
        assert_eq!(md.matches("| 0.9 | 0.010 / 0.00100 |").count(), 1, "{md}");
    }
}
