//! The quality matrix (`pemlight eval`). Every method of the real-time
//! renderer is compared with the CPU Monte Carlo reference (docs/design.md "Ground truth") over
//! scenes × environments × material cases, and the result is written as a markdown table,
//! JSON, CSV and an image grid.
//!
//! **The matrix.** Scenes (`--scenes`): `garment` (`mesh/polo.obj`, an open shell in
//! centimetres, scaled by [`GARMENT_SCALE`](crate::data::GARMENT_SCALE) to metres, shaded two-sided as every surface, no
//! ground), `dragon` (`mesh/dragon_vrip_res3.ply`) and `teapot` (`mesh/teapot.obj`), both on
//! the default ground plane exactly as `pemlight bench` loads them, `fabric`
//! ([`fabric_scene`](crate::data::fabric_scene): the t-shirt `mesh/tshirt.obj` of
//! `scenes/fabric_tshirt.toml` with a woven tangent-space normal map, on the default ground;
//! its weave is [`FabricWeave::EVAL`](crate::data::FabricWeave::EVAL), coarse enough that the
//! eval's pixels resolve it: with the asset's fine weave the references and the methods would
//! differ by how they filter a minified texture rather than by their light),
//! `built-in` (the knot on its ground), or any mesh file (on the default ground). Each is
//! framed by the automatic camera at `--size`. Environments (`--envs`): `sunny`
//! ([`SUNNY_ENV`]), `studio` ([`STUDIO_ENV`]), `default` (the built-in procedural one) or a
//! file; named data comes from the folder of `PEMLIGHT_DATA` (default `../shared/data`).
//!
//! **Material cases** (the rows, [`cases`]): each gives every mesh but the ground its
//! material; the ground stays the default matte grey. `--materials` lists cases written
//! `MODEL[:KEY=VALUE,…]`: `phong:g=0.9` (the paper's model; `kd`, `ks` default to `--kd`,
//! `--ks`), `gltf:r=0.5,m=1` (glTF's metallic-roughness: `r` roughness, `m` metallic, `c`
//! base colour, `sc`, `sr` sheen), `sheen` (a cloth: a rough red dielectric with sheen);
//! [`cases`] documents the keys and their defaults. A mesh keeps its textures, which multiply
//! the case's factors (the fabric's normal map acts in every case). `--gloss G,…` adds the
//! Phong cases `phong:g=G` before them. A case's label (its canonical spelling) names its row
//! in the tables, the grid and the files, and `results.csv`/`.json` carry its fields (model,
//! gloss, roughness, metallic, sheen) beside every cell.
//!
//! **The default matrix** is the glTF sweep ([`DEFAULT_MATERIALS`]): roughness 0, 0.1, 0.25,
//! 0.5, 0.75, 1 × metallic 0, 1 (a slate-blue dielectric, a gold-like metal) and the cloth,
//! on garment, teapot, dragon and fabric, under sunny and studio, with regions64, regions256,
//! paper64 and lights ([`DEFAULT_METHODS`]). **The Phong matrix** (docs/eval/table.md, the
//! paper's model) stays one flag away: `--gloss` given without `--materials` makes the scenes
//! and methods left out the Phong matrix's ([`PHONG_SCENES`], [`PHONG_METHODS`]), so
//! `pemlight eval --gloss 0,0.5,0.9,0.95,0.99,1` is exactly that matrix (its command in
//! docs/eval/table.md spells every flag out and also still runs as it did).
//!
//! Methods (`--methods`): `regionsN` (the default method, N regions;
//! suffixes `-nocontact`, `-bounded`, `-global`, `-horizon` switch its parts for ablations), `paperN`
//! (the paper, N regions and PEMs with their variance shadow maps; `pemN` is accepted), and
//! the baselines `none` (unshadowed PEMs), `ao` (ambient
//! occlusion) and `lights` (the N region lights as directional lights with shadow maps), all
//! three with N = `--baseline-lights` (default [`BASELINE_LIGHTS`] = 64).
//!
//! **Per environment** the cube map is loaded once at `--face`; the reference renderer and
//! every GPU method see that same cube. For each scene and case the reference is rendered twice,
//! with seeds `--seed` and `--seed + 1` (`--spp` samples per pixel each); the first is the
//! reference, and the difference of the two is the **noise floor** of the row. For each
//! number of lights needed, one [`Lighting`](pemlight_gpu::render::Lighting) (median cut, GPU PEMs, calibration) is built and
//! shared by all scenes and methods of that N; per scene and method one [`Renderer`](pemlight_gpu::render::Renderer) is made
//! and reused across the cases through [`Renderer::set_materials`](pemlight_gpu::render::Renderer::set_materials) (the PEMs, lights and shadow maps
//! do not depend on the materials).
//!
//! **Metrics** per cell: mean LDR-FLIP of the tone-mapped images and the relative MSE of the
//! linear values, exactly as `pemlight compare` computes them with its defaults
//! ([`EVAL_TONEMAP`], [`EVAL_EXPOSURE`], `pemlight_reference::compare::REL_MSE_EPSILON`), over
//! two regions ([`ImageRegion`]): the reference's hit mask (the pixels at least half covered by
//! meshes, the ground included: `pemlight_reference::Aovs::hit`, at least half of the
//! reference's primary rays hit a mesh; the background is left out), and the object alone
//! (those pixels whose centre ray hits a mesh other than the ground: where the case's
//! material acts).
//!
//! **Anti-aliasing**: like with like. By default the methods render one sample per pixel
//! ([`EVAL_MSAA`] = 1) and the references send every sample through the pixel centre
//! ([`EVAL_PIXEL_FILTER`]): each pixel compares the shading and the visibility of one
//! surface point, which is what the matrix measures. `--msaa 4 --pixel-filter box` compares
//! the anti-aliased frames (the renderer's default) with box-filtered references instead;
//! on a software rasteriser that costs an order of magnitude more, because lavapipe runs
//! the fragment shader once per sample (docs/decisions.md, "Eval at pixel centres"), and
//! the silhouettes it adds are the renderer's
//! anti-aliasing, which its own tests check. The noise floor is the same pair between the two references: for
//! the relative MSE that is about twice a reference's own variance against the truth, which
//! every cell's relative MSE also contains once.
//!
//! **Outputs** in `--out DIR`: `table.md` (the legend of the cases; the summaries of which
//! method wins in each case over all scenes, per region; the default method at the
//! baselines' N against `lights`, case by case, when both are among the methods; the cell of
//! the largest FLIP of each method; then per scene × environment a table per region: rows the
//! cases, columns the noise floor and the methods, cells "FLIP / relMSE", the lowest of each
//! metric among the methods in bold), `results.json`, `results.csv` (one row per cell, with
//! its case's fields and its row's noise floor) and `grid.png` (thumbnails: rows scene ×
//! environment × the cases of `--grid-materials` and `--grid-gloss`, columns the reference
//! and the methods, the hit-mask FLIP under each). `--keep-images` also writes every image
//! (EXR and PNG, and a FLIP error PNG per cell) under `DIR/images/`, named
//! `scene_env_case_method` with the case's [`MaterialCase::tag`] (`g0.9` for a `--gloss`
//! value, as before).
//!
//! `--quick` is the smoke-sized run the CLI test uses: [`QUICK`] (the built-in scene and
//! environment, the cases `phong:g=0.9` and `gltf:r=0.25,m=1`, methods regions6, paper6,
//! none, ao, 40×30 pixels, 16 spp, faces of 32², shadow maps of 64²; `--quick --gloss 0,0.9`
//! is the quick run of the Phong matrix). `--no-visibility` measures the lighting alone: the
//! references without shadow rays and every method with every region visible. Flags given
//! explicitly win over it.
//!
//! Every flag and every input file is checked before any rendering, so a bad request fails
//! at once naming the flag or file and writes nothing.
//!
//! **As a library**: [`EvalPlan::resolve`] turns an [`EvalRequest`] (the flags, each
//! optional) into the settings and what they name; [`EvalInputs::load`] loads the scenes and
//! environments; [`run`] renders and measures the matrix, reports its progress through a
//! callback ([`EvalProgress`], which also hands over the images `--keep-images` keeps), and
//! returns the [`EvalReport`] with the grid image. Nothing here writes a file: the caller
//! writes [`markdown`], the report as JSON, [`csv_text`] and the grid.

use crate::data::{
    DATA_ENV, DEFAULT_DATA_DIR, DRAGON_MESH, GARMENT_MESH, STUDIO_ENV, SUNNY_ENV, TEAPOT_MESH,
    TSHIRT_MESH,
};
use crate::limits::{check_range, MAX_SPP, MAX_THREADS};
use anyhow::bail;
use glam::Vec3;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::scene::file::{MAX_FACE_SIZE, MAX_IMAGE_SIDE, MIN_SHADOW_MAP_SIZE};
use pemlight_core::scene::settings::{
    RenderSettings, ShadowMode, ShadowSettings, DEFAULT_SHADOW_BUDGET_MIB, MAX_SHADOW_BUDGET_MIB,
};
use pemlight_core::scene::{EnvSource, Material};
use pemlight_core::tonemap::ToneMapper;
use pemlight_gpu::PemFormat;
use pemlight_reference::compare::REL_MSE_EPSILON;
use pemlight_reference::PixelFilter;
use serde::Serialize;
use std::path::{Path, PathBuf};

pub mod cases;
mod grid;
mod report;
mod run;

pub use cases::{CaseError, CaseFields, MaterialCase};
pub use grid::{grid_image, GridRow, Thumb};
pub use report::{
    csv_rows, csv_text, flip_text, markdown, sig3, summarise, CaseSummary, Cell, Device,
    EvalCsvRow, EvalReport, ImageRegion, MethodSummary, Metrics, ReferenceRow, Timing,
};
pub use run::{run, EvalInputs, EvalOutput, EvalProgress};

/// Default `--scenes`: the garment, the paper's dragon and teapot, and the textured fabric.
pub const DEFAULT_SCENES: [&str; 4] = ["garment", "teapot", "dragon", "fabric"];
/// Default `--envs`.
pub const DEFAULT_ENVS: [&str; 2] = ["sunny", "studio"];
/// Default `--materials`: the glTF sweep, roughness (0, 0.1, 0.25, 0.5, 0.75, 1) of a
/// dielectric then of a metal (their default base colours, [`cases::DIELECTRIC_COLOR`] and
/// [`cases::METAL_COLOR`]), then the cloth with sheen ([`cases`] module docs).
pub const DEFAULT_MATERIALS: [&str; 13] = [
    "gltf:r=0,m=0",
    "gltf:r=0.1,m=0",
    "gltf:r=0.25,m=0",
    "gltf:r=0.5,m=0",
    "gltf:r=0.75,m=0",
    "gltf:r=1,m=0",
    "gltf:r=0,m=1",
    "gltf:r=0.1,m=1",
    "gltf:r=0.25,m=1",
    "gltf:r=0.5,m=1",
    "gltf:r=0.75,m=1",
    "gltf:r=1,m=1",
    "sheen",
];
/// Default `--grid-materials` (those among the rows): a glossy dielectric, the mirror metal,
/// a glossy metal and the cloth.
pub const DEFAULT_GRID_MATERIALS: [&str; 4] =
    ["gltf:r=0.25,m=0", "gltf:r=0,m=1", "gltf:r=0.5,m=1", "sheen"];
/// Default `--methods`: the default method at the baseline N and at 256, the paper's
/// pipeline and the directional lights at the baseline N.
pub const DEFAULT_METHODS: [&str; 4] = ["regions64", "regions256", "paper64", "lights"];
/// The Phong matrix's rows (`--gloss`): glossiness values from diffuse to mirror, denser
/// where lobes narrow. Not a default any more: `--gloss` gives these rows (module docs,
/// "The Phong matrix").
pub const DEFAULT_GLOSS: [f32; 6] = [0.0, 0.5, 0.9, 0.95, 0.99, 1.0];
/// `--scenes` left out when the rows are Phong only (`--gloss` without `--materials`): the
/// Phong matrix's.
pub const PHONG_SCENES: [&str; 3] = ["garment", "dragon", "teapot"];
/// `--methods` left out when the rows are Phong only: the Phong matrix's, the default method
/// over N, the paper's pipeline at the baseline N and at 256, and the three baselines.
pub const PHONG_METHODS: [&str; 9] = [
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

/// The values `--quick` gives the flags that are left out.
#[derive(Clone, Copy, Debug)]
pub struct QuickEval {
    /// Scenes.
    pub scenes: &'static [&'static str],
    /// Environments.
    pub envs: &'static [&'static str],
    /// Material cases ([`cases`]).
    pub materials: &'static [&'static str],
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
    materials: &["phong:g=0.9", "gltf:r=0.25,m=1"],
    methods: &["regions6", "paper6", "none", "ao"],
    size: (40, 30),
    spp: 16,
    face: 32,
    shadow_map: 64,
};

/// The flags of `pemlight eval` (module docs), each `None` (or `false`) when left out: it
/// then takes the value of [`QUICK`] under `quick`, else its documented default.
#[derive(Clone, Debug, Default)]
pub struct EvalRequest {
    /// `--scenes`: `garment`, `dragon`, `teapot`, `built-in` or mesh files.
    pub scenes: Option<Vec<String>>,
    /// `--envs`: `sunny`, `studio`, `default` or files.
    pub envs: Option<Vec<String>>,
    /// `--gloss`: glossiness values in [0, 1], each the Phong case `phong:g=G`.
    pub gloss: Option<Vec<f32>>,
    /// `--materials`: material cases ([`cases`]).
    pub materials: Option<Vec<String>>,
    /// `--methods`: [`Method::parse`] values.
    pub methods: Option<Vec<String>>,
    /// `--baseline-lights`.
    pub baseline_lights: Option<usize>,
    /// `--size`, pixels.
    pub size: Option<(u32, u32)>,
    /// `--spp` of each reference.
    pub spp: Option<u32>,
    /// `--seed` of the first reference.
    pub seed: Option<u64>,
    /// `--face`.
    pub face: Option<usize>,
    /// `--shadow-map`.
    pub shadow_map: Option<u32>,
    /// `--shadow-budget`, MiB.
    pub shadow_budget: Option<u32>,
    /// `--kd` of the meshes.
    pub kd: Option<Vec3>,
    /// `--ks` of the meshes.
    pub ks: Option<Vec3>,
    /// `--grid-gloss`.
    pub grid_gloss: Option<Vec<f32>>,
    /// `--grid-materials`.
    pub grid_materials: Option<Vec<String>>,
    /// `--thumb`.
    pub thumb: Option<u32>,
    /// `--out`.
    pub out: Option<PathBuf>,
    /// `--keep-images`.
    pub keep_images: bool,
    /// `--no-visibility`.
    pub no_visibility: bool,
    /// `--quick`.
    pub quick: bool,
    /// `--msaa` of the methods.
    pub msaa: Option<u32>,
    /// `--pixel-filter` of the references.
    pub pixel_filter: Option<PixelFilter>,
    /// `--threads` of the reference renderer (0: every core).
    pub threads: usize,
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
    /// The fabric of the data folder ([`crate::data::fabric_scene`]): the t-shirt with the
    /// woven normal map, on the ground.
    Fabric(PathBuf),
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
            "fabric" => SceneChoice::Fabric(data.join(TSHIRT_MESH)),
            "built-in" => SceneChoice::BuiltIn,
            other => SceneChoice::File(PathBuf::from(other)),
        }
    }

    /// The scene's short name in tables and file names.
    pub fn name(&self) -> String {
        match self {
            SceneChoice::Garment(_) => "garment".into(),
            SceneChoice::Data { name, .. } => name.to_string(),
            SceneChoice::Fabric(_) => "fabric".into(),
            SceneChoice::BuiltIn => "built-in".into(),
            SceneChoice::File(p) => stem(p),
        }
    }

    /// The file it needs, if any.
    fn file(&self) -> Option<&Path> {
        match self {
            SceneChoice::Garment(p)
            | SceneChoice::Data { path: p, .. }
            | SceneChoice::Fabric(p)
            | SceneChoice::File(p) => Some(p),
            SceneChoice::BuiltIn => None,
        }
    }

    /// Whether the value named data in the data folder (rather than a file of the user's).
    fn is_data(&self) -> bool {
        matches!(
            self,
            SceneChoice::Garment(_) | SceneChoice::Data { .. } | SceneChoice::Fabric(_)
        )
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
    /// The `--gloss` values, ascending (the first rows, `phong:g=G`).
    #[serde(serialize_with = "decimals")]
    pub gloss: Vec<f32>,
    /// The labels of the `--materials` cases, in the order given (the rows after those of
    /// `--gloss`; a case equal to one of those is dropped).
    pub materials: Vec<String>,
    /// Every row of the matrix in table order: the cases of `--gloss`, then those of
    /// `--materials`.
    pub cases: Vec<MaterialCase>,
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
    /// The `--grid-gloss` values of the image grid.
    #[serde(serialize_with = "decimals")]
    pub grid_gloss: Vec<f32>,
    /// The labels of the `--grid-materials` cases of the image grid (as the rows label
    /// them).
    pub grid_materials: Vec<String>,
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
pub struct EvalPlan {
    /// The settings (written into the report).
    pub settings: EvalSettings,
    /// The scenes, in table order.
    pub scenes: Vec<SceneChoice>,
    /// The environments, in table order.
    pub envs: Vec<EnvChoice>,
    /// The methods, in column order.
    pub methods: Vec<Method>,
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

/// The rows of the image grid: the `--grid-gloss` values (each among `--gloss`) and the
/// labels of the `--grid-materials` cases (each equal to a row). Left out, both come from
/// the defaults among the rows ([`DEFAULT_GRID_GLOSS`] among `--gloss`,
/// [`DEFAULT_GRID_MATERIALS`] among the `--materials` cases), and every row when none of
/// them is.
fn grid_rows(
    req: &EvalRequest,
    gloss: &[f32],
    materials: &[String],
    cases: &[MaterialCase],
    kd: Vec3,
    ks: Vec3,
) -> anyhow::Result<(Vec<f32>, Vec<String>)> {
    let given = req.grid_gloss.is_some() || req.grid_materials.is_some();
    let grid_gloss = match &req.grid_gloss {
        Some(v) => {
            let v = check_gloss(v, "--grid-gloss")?;
            if let Some(g) = v.iter().find(|g| !gloss.contains(g)) {
                bail!("--grid-gloss {g}: not among the --gloss values {gloss:?}");
            }
            v
        }
        None if given => Vec::new(),
        None => DEFAULT_GRID_GLOSS
            .iter()
            .copied()
            .filter(|g| gloss.contains(g))
            .collect(),
    };
    // The label of the row of the same material as `c`.
    let row_of = |c: &MaterialCase| {
        cases
            .iter()
            .find(|k| k.material == c.material)
            .map(|k| k.label.clone())
    };
    let grid_materials = match &req.grid_materials {
        Some(values) => {
            if values.is_empty() {
                bail!("--grid-materials: give at least one material case");
            }
            let mut out: Vec<String> = Vec::new();
            for v in values {
                let c = MaterialCase::parse(v, kd, ks, "--grid-materials")?;
                let Some(label) = row_of(&c) else {
                    bail!(
                        "--grid-materials {v}: not among the rows ({})",
                        cases
                            .iter()
                            .map(|c| c.label.as_str())
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                };
                if !out.contains(&label) {
                    out.push(label);
                }
            }
            out
        }
        None if given => Vec::new(),
        None => DEFAULT_GRID_MATERIALS
            .iter()
            .filter_map(|v| MaterialCase::parse(v, kd, ks, "--grid-materials").ok())
            .filter_map(|c| row_of(&c))
            .filter(|label| materials.contains(label))
            .collect(),
    };
    if grid_gloss.is_empty() && grid_materials.is_empty() {
        return Ok((gloss.to_vec(), materials.to_vec()));
    }
    Ok((grid_gloss, grid_materials))
}

impl EvalPlan {
    /// The settings of `req`: each flag given, else the [`QUICK`] value under `--quick`,
    /// else the default; `data` resolves the named scenes and environments. Checks every
    /// value and that every input file exists, naming the flag (and the file).
    pub fn resolve(req: &EvalRequest, data: &Path) -> anyhow::Result<EvalPlan> {
        let q = req.quick;
        // Phong rows alone: the Phong matrix's scenes and methods (module docs).
        let phong = req.gloss.is_some() && req.materials.is_none();
        let scene_values = req.scenes.clone().unwrap_or_else(|| {
            strings(match (q, phong) {
                (true, _) => QUICK.scenes,
                (false, true) => &PHONG_SCENES,
                (false, false) => &DEFAULT_SCENES,
            })
        });
        let env_values = req
            .envs
            .clone()
            .unwrap_or_else(|| strings(if q { QUICK.envs } else { &DEFAULT_ENVS }));
        let method_values = req.methods.clone().unwrap_or_else(|| {
            strings(match (q, phong) {
                (true, _) => QUICK.methods,
                (false, true) => &PHONG_METHODS,
                (false, false) => &DEFAULT_METHODS,
            })
        });
        // Neither --gloss nor --materials: the default cases.
        let material_values = match (&req.gloss, &req.materials) {
            (None, None) => Some(strings(if q {
                QUICK.materials
            } else {
                &DEFAULT_MATERIALS
            })),
            (_, m) => m.clone(),
        };

        let methods: Vec<Method> = method_values
            .iter()
            .map(|m| Method::parse(m).map_err(anyhow::Error::msg))
            .collect::<anyhow::Result<_>>()?;
        let methods = dedup_keep_order(&methods);
        if methods.is_empty() {
            bail!("--methods: give at least one method");
        }
        let gloss = match &req.gloss {
            Some(v) => check_gloss(v, "--gloss")?,
            None => Vec::new(),
        };
        let msaa = req.msaa.unwrap_or(EVAL_MSAA);
        if !pemlight_core::scene::settings::MSAA_COUNTS.contains(&msaa) {
            bail!("--msaa {msaa}: the sample count must be 1, 2, 4 or 8");
        }
        let pixel_filter = req.pixel_filter.unwrap_or(EVAL_PIXEL_FILTER);
        let baseline_lights = req.baseline_lights.unwrap_or(BASELINE_LIGHTS);
        if baseline_lights == 0 {
            bail!("--baseline-lights 0: the baselines need at least one light");
        }
        let (width, height) = req
            .size
            .unwrap_or(if q { QUICK.size } else { DEFAULT_SIZE });
        if width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
            bail!("--size {width}x{height}: at most {MAX_IMAGE_SIDE} pixels per side");
        }
        let spp = req.spp.unwrap_or(if q { QUICK.spp } else { DEFAULT_SPP });
        if spp == 0 {
            bail!("--spp 0: each reference needs at least one sample per pixel");
        }
        check_range("--spp", spp, 1, MAX_SPP)?;
        check_range("--threads", req.threads, 0, MAX_THREADS)?;
        let seed = req.seed.unwrap_or(DEFAULT_SEED);
        let Some(seed2) = seed.checked_add(1) else {
            bail!("--seed {seed}: the second reference needs seed + 1; give a smaller seed");
        };
        let face = req
            .face
            .unwrap_or(if q { QUICK.face } else { DEFAULT_FACE });
        if !face.is_power_of_two() || face > MAX_FACE_SIZE {
            bail!("--face {face}: the face size must be a power of two up to {MAX_FACE_SIZE}");
        }
        let shadow_map = req.shadow_map.unwrap_or(if q {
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
        let shadow_budget_mib = req.shadow_budget.unwrap_or(DEFAULT_SHADOW_BUDGET_MIB);
        if !(1..=MAX_SHADOW_BUDGET_MIB).contains(&shadow_budget_mib) {
            bail!(
                "--shadow-budget {shadow_budget_mib}: the shadow-map budget must be \
                 1..={MAX_SHADOW_BUDGET_MIB} MiB"
            );
        }
        let kd = req.kd.unwrap_or(Vec3::splat(DEFAULT_KD));
        let ks = req.ks.unwrap_or(Vec3::splat(DEFAULT_KS));
        for (flag, v) in [("--kd", kd), ("--ks", ks)] {
            if !(v.min_element() >= 0.0 && v.max_element() <= 1.0) {
                bail!("{flag} {v}: every channel must lie in [0, 1]");
            }
        }
        // The rows: the cases of --gloss, then those of --materials (a repeated material
        // dropped).
        let mut cases: Vec<MaterialCase> = gloss
            .iter()
            .map(|&g| MaterialCase::phong(g, kd, ks))
            .collect();
        let mut materials = Vec::new();
        if let Some(values) = &material_values {
            if values.is_empty() {
                bail!("--materials: give at least one material case");
            }
            for v in values {
                let c = MaterialCase::parse(v, kd, ks, "--materials")?;
                if !cases.iter().any(|k| k.material == c.material) {
                    materials.push(c.label.clone());
                    cases.push(c);
                }
            }
        }
        let (grid_gloss, grid_materials) = grid_rows(req, &gloss, &materials, &cases, kd, ks)?;
        let thumb = req.thumb.unwrap_or(DEFAULT_THUMB);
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
                     teapot, fabric and built-in)",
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
            materials,
            cases,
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
            grid_materials,
            thumb,
            out: req
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT)),
            keep_images: req.keep_images,
            visibility: !req.no_visibility,
            threads: req.threads,
            data_dir: data.to_path_buf(),
        };
        Ok(EvalPlan {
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
        // The rows: --gloss and --materials, each where it gives any (the cases are
        // written without spaces, so they need no quotes).
        let rows = |flag_gloss: &str, g: &[f32], flag_cases: &str, m: &[String]| {
            let mut out = String::new();
            if !g.is_empty() {
                out.push_str(&format!(" {flag_gloss} {}", gloss(g)));
            }
            if !m.is_empty() {
                out.push_str(&format!(" {flag_cases} {}", m.join(" ")));
            }
            out
        };
        let mut cmd = format!(
            "pemlight eval --scenes {} --envs {}{} --methods {} --baseline-lights {} \
             --size {}x{} --spp {} --msaa {} --pixel-filter {} --seed {} --face {} \
             --shadow-map {} --kd {} --ks {}{} --thumb {} --out {}",
            list(&scenes),
            self.env_arg_list(),
            rows("--gloss", &self.gloss, "--materials", &self.materials),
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
            rows(
                "--grid-gloss",
                &self.grid_gloss,
                "--grid-materials",
                &self.grid_materials
            ),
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

    /// Whether row `i` of [`EvalSettings::cases`] is a row of the image grid.
    pub fn in_grid(&self, i: usize) -> bool {
        let Some(case) = self.cases.get(i) else {
            return false;
        };
        self.grid_materials.contains(&case.label)
            || self
                .gloss
                .get(i)
                .is_some_and(|g| self.grid_gloss.contains(g))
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

/// Serialises a glossiness (or another decimal flag value) as the decimal number it was
/// written as (`0.9`, not the `f32`'s `0.899999976…`).
pub(crate) fn decimal<S: serde::Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(x.to_string().parse().unwrap_or(*x as f64))
}

/// [`decimal`] for a list.
pub(crate) fn decimals<S: serde::Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for x in v {
        seq.serialize_element(&x.to_string().parse::<f64>().unwrap_or(*x as f64))?;
    }
    seq.end()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quick() -> EvalRequest {
        EvalRequest {
            quick: true,
            ..EvalRequest::default()
        }
    }

    fn resolve(req: &EvalRequest, data: &Path) -> anyhow::Result<EvalPlan> {
        EvalPlan::resolve(req, data)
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
        let p = resolve(&quick(), data).unwrap();
        assert_eq!(p.settings.scenes, ["built-in"]);
        assert_eq!(p.settings.envs, ["default"]);
        let labels: Vec<&str> = p.settings.cases.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels, QUICK.materials);
        assert_eq!(p.settings.materials, QUICK.materials);
        assert!(p.settings.gloss.is_empty());
        assert_eq!(p.settings.methods, QUICK.methods);
        assert_eq!((p.settings.width, p.settings.height), QUICK.size);
        assert_eq!(p.settings.spp, QUICK.spp);
        assert_eq!(p.settings.seeds, [DEFAULT_SEED, DEFAULT_SEED + 1]);
        assert_eq!(
            p.settings.grid_materials, QUICK.materials,
            "none of the default grid cases is a row: every row"
        );
        assert!((0..2).all(|i| p.settings.in_grid(i)));
        let req = EvalRequest {
            gloss: Some(vec![1.0, 0.5, 0.5]),
            methods: Some(strings(&["lights", "pem12", "lights"])),
            spp: Some(3),
            ..quick()
        };
        let p = resolve(&req, data).unwrap();
        assert_eq!(p.settings.gloss, [0.5, 1.0]);
        let labels: Vec<&str> = p.settings.cases.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(
            labels,
            ["phong:g=0.5", "phong:g=1"],
            "--gloss alone: no other case"
        );
        assert_eq!(p.methods, [Method::Lights, Method::Pem(12)]);
        assert_eq!(p.settings.spp, 3);
        assert_eq!(
            p.settings.grid_gloss,
            [1.0],
            "the defaults' g among --gloss"
        );
        assert!(!p.settings.in_grid(0) && p.settings.in_grid(1));
    }

    /// `--gloss` and `--materials` together: the Phong rows first, then the cases in the order
    /// given, a repeated material dropped; `--grid-materials` names any row, canonically.
    #[test]
    fn gloss_and_materials_make_the_rows_together() {
        let data = Path::new("/no/data");
        let req = EvalRequest {
            gloss: Some(vec![0.9]),
            materials: Some(strings(&[
                "sheen",
                "phong:g=0.9",
                "gltf:m=1,r=0.5",
                "gltf:r=0.5,m=1",
                "phong:g=0.9,kd=0.1",
            ])),
            grid_materials: Some(strings(&["gltf:r=0.50,m=1", "phong:g=0.9"])),
            ..quick()
        };
        let p = resolve(&req, data).unwrap();
        let labels: Vec<&str> = p.settings.cases.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "phong:g=0.9",
                "sheen",
                "gltf:r=0.5,m=1",
                "phong:g=0.9,kd=0.1"
            ]
        );
        assert_eq!(
            p.settings.materials,
            ["sheen", "gltf:r=0.5,m=1", "phong:g=0.9,kd=0.1"]
        );
        assert_eq!(p.settings.grid_materials, ["gltf:r=0.5,m=1", "phong:g=0.9"]);
        assert!(p.settings.grid_gloss.is_empty());
        let grid: Vec<bool> = (0..4).map(|i| p.settings.in_grid(i)).collect();
        assert_eq!(grid, [true, false, true, false]);
        let cmd = p.settings.command();
        assert!(
            cmd.contains(
                " --gloss 0.9 --materials sheen gltf:r=0.5,m=1 phong:g=0.9,kd=0.1 --methods "
            ),
            "{cmd}"
        );
        assert!(
            cmd.contains(" --grid-materials gltf:r=0.5,m=1 phong:g=0.9 --thumb "),
            "{cmd}"
        );
        assert!(!cmd.contains("--grid-gloss"), "{cmd}");
        // The command resolves to the same rows.
        let again = EvalRequest {
            gloss: Some(vec![0.9]),
            materials: Some(p.settings.materials.clone()),
            grid_materials: Some(p.settings.grid_materials.clone()),
            ..quick()
        };
        let q = resolve(&again, data).unwrap();
        assert_eq!(q.settings.cases, p.settings.cases);
        assert_eq!(q.settings.grid_materials, p.settings.grid_materials);
    }

    /// The defaults are the documented matrix, and named data resolves in the data folder;
    /// `--gloss` alone gives the Phong matrix.
    #[test]
    fn defaults_are_the_documented_matrix() {
        let dir = tempfile::tempdir().unwrap();
        for f in [
            GARMENT_MESH,
            DRAGON_MESH,
            TEAPOT_MESH,
            TSHIRT_MESH,
            SUNNY_ENV,
            STUDIO_ENV,
        ] {
            let p = dir.path().join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, b"").unwrap();
        }
        let p = resolve(&EvalRequest::default(), dir.path()).unwrap();
        assert_eq!(p.settings.scenes, DEFAULT_SCENES);
        assert_eq!(p.settings.envs, DEFAULT_ENVS);
        assert!(p.settings.gloss.is_empty());
        assert_eq!(p.settings.materials, DEFAULT_MATERIALS);
        assert_eq!(p.settings.cases.len(), 13);
        // Roughness × metallic, then the cloth.
        let rm: Vec<(f32, f32)> = p.settings.cases[..12]
            .iter()
            .map(|c| {
                let f = c.fields();
                assert!(!f.sheen && f.model == pemlight_core::scene::ModelKind::Gltf);
                (f.roughness.unwrap(), f.metallic.unwrap())
            })
            .collect();
        let r = [0.0, 0.1, 0.25, 0.5, 0.75, 1.0];
        let expected: Vec<(f32, f32)> = [0.0, 1.0]
            .iter()
            .flat_map(|&m| r.iter().map(move |&r| (r, m)))
            .collect();
        assert_eq!(rm, expected);
        assert!(p.settings.cases[12].fields().sheen);
        assert_eq!(p.settings.methods, DEFAULT_METHODS);
        assert_eq!(p.settings.baseline_lights, 64);
        assert_eq!(
            p.scenes[0],
            SceneChoice::Garment(dir.path().join(GARMENT_MESH))
        );
        assert_eq!(
            p.scenes[3],
            SceneChoice::Fabric(dir.path().join(TSHIRT_MESH))
        );
        assert_eq!(
            p.envs[0].source,
            EnvSource::File(dir.path().join(SUNNY_ENV))
        );
        assert_eq!(p.settings.grid_materials, DEFAULT_GRID_MATERIALS);
        assert!(p.settings.grid_gloss.is_empty());
        let cmd = p.settings.command();
        assert!(
            cmd.starts_with(
                "pemlight eval --scenes garment,teapot,dragon,fabric --envs sunny,studio \
                 --materials gltf:r=0,m=0 gltf:r=0.1,m=0 "
            ),
            "{cmd}"
        );
        assert!(
            cmd.contains(" gltf:r=1,m=1 sheen --methods regions64,regions256,paper64,lights "),
            "{cmd}"
        );
        assert!(!cmd.contains("--gloss"), "{cmd}");
        assert!(
            cmd.contains(
                " --grid-materials gltf:r=0.25,m=0 gltf:r=0,m=1 gltf:r=0.5,m=1 sheen --thumb 96 "
            ),
            "{cmd}"
        );
        assert_eq!(p.settings.msaa, 1);
        assert_eq!(p.settings.pixel_filter, PixelFilter::Center);
        assert!(cmd.contains("--msaa 1 --pixel-filter center"), "{cmd}");

        // --gloss alone: the Phong matrix of docs/eval/table.md, command and all.
        let phong = EvalRequest {
            gloss: Some(DEFAULT_GLOSS.to_vec()),
            out: Some("docs/eval".into()),
            ..EvalRequest::default()
        };
        let p = resolve(&phong, dir.path()).unwrap();
        assert_eq!(p.settings.scenes, PHONG_SCENES);
        assert_eq!(p.settings.methods, PHONG_METHODS);
        assert!(p.settings.materials.is_empty());
        assert_eq!(p.settings.grid_gloss, DEFAULT_GRID_GLOSS);
        assert_eq!(
            p.settings.command(),
            "pemlight eval --scenes garment,dragon,teapot --envs sunny,studio --gloss \
             0,0.5,0.9,0.95,0.99,1 --methods \
             regions6,regions24,regions64,regions256,paper64,paper256,none,ao,lights \
             --baseline-lights 64 --size 160x120 --spp 1024 --msaa 1 --pixel-filter center \
             --seed 1 --face 128 --shadow-map 128 --kd 0.3 --ks 0.5 --grid-gloss 0,0.9,1 \
             --thumb 96 --out docs/eval"
        );
    }

    #[test]
    fn bad_values_and_missing_files_name_the_flag() {
        let data = Path::new("/no/data");
        let err = |r: EvalRequest| format!("{:#}", resolve(&r, data).unwrap_err());
        let e = err(EvalRequest {
            methods: Some(strings(&["pem6", "phong"])),
            ..quick()
        });
        assert!(e.contains("--methods phong"), "{e}");
        let e = err(EvalRequest {
            gloss: Some(vec![1.5]),
            ..quick()
        });
        assert!(e.contains("--gloss 1.5"), "{e}");
        let e = err(EvalRequest {
            spp: Some(0),
            ..quick()
        });
        assert!(e.contains("--spp 0"), "{e}");
        let e = err(EvalRequest {
            face: Some(100),
            ..quick()
        });
        assert!(e.contains("--face 100"), "{e}");
        let e = err(EvalRequest {
            shadow_map: Some(8),
            ..quick()
        });
        assert!(e.contains("--shadow-map 8"), "{e}");
        let e = err(EvalRequest {
            baseline_lights: Some(0),
            ..quick()
        });
        assert!(e.contains("--baseline-lights 0"), "{e}");
        let e = err(EvalRequest {
            kd: Some(Vec3::splat(2.0)),
            ..quick()
        });
        assert!(e.contains("--kd"), "{e}");
        let e = err(EvalRequest {
            grid_gloss: Some(vec![0.5]),
            gloss: Some(vec![0.9]),
            ..quick()
        });
        assert!(e.contains("--grid-gloss 0.5"), "{e}");
        let e = err(EvalRequest {
            materials: Some(strings(&["gltf:r=0.5", "gltf:r=2,m=1"])),
            ..quick()
        });
        assert!(
            e.starts_with("--materials gltf:r=2,m=1: ") && e.contains("'r=2'"),
            "{e}"
        );
        let e = err(EvalRequest {
            materials: Some(strings(&["velvet"])),
            ..quick()
        });
        assert!(
            e.contains("--materials velvet") && e.contains("'velvet'"),
            "{e}"
        );
        let e = err(EvalRequest {
            grid_materials: Some(strings(&["gltf:r=0.75,m=1"])),
            ..quick()
        });
        assert!(
            e.contains("--grid-materials gltf:r=0.75,m=1: not among the rows"),
            "{e}"
        );
        let e = err(EvalRequest {
            grid_materials: Some(strings(&["gltf:x=1"])),
            ..quick()
        });
        assert!(
            e.contains("--grid-materials gltf:x=1") && e.contains("'x'"),
            "{e}"
        );
        let e = err(EvalRequest {
            materials: Some(Vec::new()),
            ..quick()
        });
        assert!(e.contains("--materials"), "{e}");
        let e = err(EvalRequest {
            scenes: Some(strings(&["fabric"])),
            ..EvalRequest::default()
        });
        assert!(
            e.contains("--scenes fabric") && e.contains("/no/data/mesh/tshirt.obj"),
            "{e}"
        );
        let e = err(EvalRequest {
            thumb: Some(0),
            ..quick()
        });
        assert!(e.contains("--thumb 0"), "{e}");
        let e = err(EvalRequest {
            seed: Some(u64::MAX),
            ..quick()
        });
        assert!(e.contains("--seed"), "{e}");
        let e = err(EvalRequest {
            scenes: Some(strings(&["teapot"])),
            envs: Some(strings(&["default"])),
            ..EvalRequest::default()
        });
        assert!(
            e.contains("--scenes teapot")
                && e.contains("/no/data/mesh/teapot.obj")
                && e.contains(DATA_ENV),
            "{e}"
        );
        let e = err(EvalRequest {
            envs: Some(strings(&["sunny"])),
            ..quick()
        });
        assert!(
            e.contains("--envs sunny") && e.contains("/no/data/env/park.hdr"),
            "{e}"
        );
        let e = err(EvalRequest {
            scenes: Some(strings(&["/no/such.obj"])),
            ..quick()
        });
        assert!(
            e.contains("--scenes /no/such.obj") && e.contains("no such file"),
            "{e}"
        );
        let e = err(EvalRequest {
            envs: Some(strings(&["/no/sky.hdr"])),
            ..quick()
        });
        assert!(e.contains("--envs /no/sky.hdr"), "{e}");
    }
}
