//! Scene files (TOML) and command-line overrides → a [`Scene`] and its [`RenderSettings`].
//!
//! Every table rejects unknown keys, so a typo is an error that names the file, the line and
//! the key ([`SceneError::SceneFile`]). Values out of range are errors that name the key and
//! the file, or the flag when a flag set them ([`SceneError::Invalid`]). Flags
//! ([`Overrides`]) win over the file, the file over the defaults of [`RenderSettings`] and of
//! this module.
//!
//! # Schema
//!
//! - `[environment]`: `file` (path relative to the scene file, or `"default"` for the
//!   built-in environment) or `constant` (a radiance, number or `[r, g, b]`); `rotate_deg`
//!   about +Y (0); `scale` > 0 (1); `face_size`, a power of two (256); `sanitize` (false).
//!   Without `file` and `constant`, the built-in environment.
//! - `[[mesh]]` (any number): `path` (required; `.obj`, `.ply`, `.gltf`, `.glb`, relative
//!   to the scene file); `transform = { translate = [x, y, z], rotate_deg = [rx, ry, rz],
//!   quaternion = [x, y, z, w], scale = s | [sx, sy, sz] }` — `world_from_object =
//!   T · R · S`, where `rotate_deg` rotates about the fixed X, then Y, then Z axes
//!   (`R = Rz·Ry·Rx`) and `quaternion` is the alternative (not both); `material = { kd, ks,
//!   gloss }` — `kd`, `ks` a number (grey) or `[r, g, b]` in [0, 1], `gloss` in [0, 1]. A key
//!   that is set replaces the file's value (glTF materials, see
//!   [`super::gltf_file::material_from_metallic_roughness`]); setting `kd` also drops the
//!   file's base-colour texture (a flat colour was asked for). OBJ and PLY meshes start from
//!   [`super::Material::default`].
//!   **No `[[mesh]]` at all** (and no `--mesh`) means the built-in animated knot of
//!   [`super::procedural`], which `pemlight render` without arguments shows.
//! - `[[mesh]]` also takes `shadows`: `"both"` (the default), `"caster"` (casts shadows, is
//!   lit as if unshadowed) or `"receiver"` (receives shadows, casts none).
//! - `[[mesh]] path` may name a **mesh sequence**: a folder of `.obj` or `.ply` frames, or a
//!   pattern with `%d` / `%0Nd` (`frames/shirt_%04d.obj`), every frame with the same
//!   topology ([`super::sequence`]); `fps` (> 0, 24; flag `--sequence-fps`) is its frame
//!   rate. A glTF file's skins, morph targets and animations are played
//!   ([`super::motion`]): every moving mesh is posed at `--time` (0) of the animation
//!   `--animation` names (by name or index; the first by default).
//! - `[ground]`: `enabled` (true); `height` (`"auto"`: right under the meshes' bounds, or
//!   metres); `size` (> 0, side = size × the diagonal of the meshes' bounds; 2); `material`
//!   (matte grey 0.5); `shadows` (`"both"`: being flat, it casts only onto what lies below
//!   it, so it costs the shadow maps nothing; see [`crate::shadow_fit`]). The ground is **on by default** — also without a `[ground]` table —
//!   so that shadows have somewhere to fall; `enabled = false` or `--no-ground` removes it.
//! - `[camera]`: `origin`, `target` (`"auto"` or `[x, y, z]`; auto frames the bounding
//!   sphere of the meshes — the ground excluded — from [`super::camera`]'s default
//!   direction), `up` (`[0, 1, 0]`), `fov_y_deg` in (0, 180) (40), `width`, `height`
//!   (960 × 540).
//! - `[render]`: `lights` ≥ 1 (64), `split` (`"global"` | `"paper"`), `filter`
//!   (`"sqrtcos"`, or `none`, `gauss`, `gauss:SIGMA`, `box`, `cos`, `fitted`), `mode`
//!   (`"single"` | `"paper-multipass"`), `pems_per_pass` (12), `background` (true), `msaa`
//!   (1, 2, 4 or 8 samples per pixel of the real-time renderer; 4), `exposure` (0 stops), `tonemap` (`"pbr-neutral"` | `"aces"` | `"clamp"`).
//! - `[shadows]`: `mode` (`"pem"` | `"none"` | `"ao"` | `"lights"`), `map_size`
//!   (16..=16384, 512), `format` (`"rg32f"` | `"rg16f"`), `budget_mib` (memory of all
//!   shadow maps, 1..=65536 MiB, 512), `blur` (true), `blur_scale` (> 0,
//!   1), `bleed_reduction` ([0, 1), 0.2). See [`super::settings`].
//!
//! A complete example (every key, with its meaning):
//!
//! ```toml
#![doc = include_str!("example.toml")]
//! ```

use super::camera::{
    auto_view_direction, bounding_sphere, frame_sphere, DEFAULT_FOV_Y_DEG, DEFAULT_HEIGHT,
    DEFAULT_WIDTH,
};
use super::load::load_mesh_motion;
use super::procedural::{
    default_ground, default_knot, ground_material, ground_plane, knot_bounds, DEFAULT_GROUND_SIZE,
    KNOT_BOUND_RADIUS, KNOT_CENTRE,
};
use super::settings::{
    RenderMode, RenderSettings, ShadowFormat, ShadowMode, MAX_SHADOW_BUDGET_MIB, MSAA_COUNTS,
};
use super::{Aabb, Camera, EnvSource, EnvSpec, Material, Mesh, Scene, SceneError, ShadowRole};
use crate::median_cut::SplitMode;
use crate::pem::FilterKind;
use crate::tonemap::ToneMapper;
use glam::{EulerRot, Mat4, Quat, Vec3};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer};
use std::path::{Path, PathBuf};

/// Largest accepted image side and shadow-map size, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Smallest accepted shadow-map size, texels.
pub const MIN_SHADOW_MAP_SIZE: u32 = 16;
/// Largest accepted cube face size.
pub const MAX_FACE_SIZE: usize = 8192;
/// Largest accepted exposure, stops either way: 2⁶⁴ spans every radiance an `f32` image
/// holds in practice (suns reach 1.4·10⁵ ≈ 2¹⁷), and `2^±64` times any finite texel below
/// 2⁶⁴ stays finite.
pub const MAX_EXPOSURE_STOPS: f32 = 64.0;
/// Largest accepted `--blur-scale`: the penumbra's width grows linearly with it, and at 64
/// times the region's own the blur of even the smallest region covers the whole shadow map.
pub const MAX_BLUR_SCALE: f32 = 64.0;
/// Most `--pems-per-pass`: no device binds more than 2¹⁶ array layers.
pub const MAX_PEMS_PER_PASS: usize = 1 << 16;
/// Largest `--time` of the built-in animation, seconds either way (a day): an `f32` time of
/// that size is exact to 8 ms, under a frame at 120 frames per second.
pub const MAX_TIME_S: f32 = 86_400.0;
/// Largest camera coordinate, metres: coordinates of 10⁹ m keep `f32` differences exact to
/// 64 m, already no use for a scene of metres; beyond, directions between camera and target
/// overflow or vanish.
pub const MAX_CAMERA_COORDINATE: f32 = 1e9;
/// Default cube face size (the same as [`Scene::new`]'s).
pub const DEFAULT_FACE_SIZE: usize = 256;

/// A number (grey, or a uniform scale) or a triple (`[r, g, b]`, `[sx, sy, sz]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScalarOr3 {
    /// One value for all three components.
    Scalar(f32),
    /// Three components.
    Triple([f32; 3]),
}

impl ScalarOr3 {
    /// As a vector (a scalar repeated).
    pub fn to_vec3(self) -> Vec3 {
        match self {
            ScalarOr3::Scalar(s) => Vec3::splat(s),
            ScalarOr3::Triple(t) => Vec3::from(t),
        }
    }
}

impl<'de> Deserialize<'de> for ScalarOr3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Helper {
            Scalar(f32),
            Triple([f32; 3]),
        }
        match Helper::deserialize(d) {
            Ok(Helper::Scalar(s)) => Ok(ScalarOr3::Scalar(s)),
            Ok(Helper::Triple(t)) => Ok(ScalarOr3::Triple(t)),
            Err(_) => Err(D::Error::custom(
                "expected a number or an array of three numbers",
            )),
        }
    }
}

/// `"auto"` or a value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum AutoOr<T> {
    /// Chosen from the scene (documented per key).
    #[default]
    Auto,
    /// Given.
    Value(T),
}

impl<T> AutoOr<T> {
    /// The value, or `None` for `Auto`.
    pub fn value(self) -> Option<T> {
        match self {
            AutoOr::Auto => None,
            AutoOr::Value(v) => Some(v),
        }
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for AutoOr<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Helper<T> {
            Word(String),
            Value(T),
        }
        match Helper::<T>::deserialize(d) {
            Ok(Helper::Word(w)) if w == "auto" => Ok(AutoOr::Auto),
            Ok(Helper::Value(v)) => Ok(AutoOr::Value(v)),
            Ok(Helper::Word(w)) => Err(D::Error::custom(format!(
                "expected \"auto\" or a value, found \"{w}\""
            ))),
            Err(_) => Err(D::Error::custom("expected \"auto\" or a value")),
        }
    }
}

/// Deserializes a filter name through [`FilterKind`]'s `FromStr` (one list of names).
fn de_filter<'de, D: Deserializer<'de>>(d: D) -> Result<Option<FilterKind>, D::Error> {
    let s = String::deserialize(d)?;
    s.parse::<FilterKind>()
        .map(Some)
        .map_err(|e| D::Error::custom(e.with_flag("render.filter")))
}

/// A scene file (module docs). Build one in code with `SceneDesc::default()` and struct
/// update syntax.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// `[environment]`.
    #[serde(default)]
    pub environment: EnvDesc,
    /// `[[mesh]]` entries; none means the built-in knot.
    #[serde(default, rename = "mesh")]
    pub meshes: Vec<MeshDesc>,
    /// `[ground]`; absent means the default ground (on).
    #[serde(default)]
    pub ground: Option<GroundDesc>,
    /// `[camera]`.
    #[serde(default)]
    pub camera: CameraDesc,
    /// `[render]`.
    #[serde(default)]
    pub render: RenderDesc,
    /// `[shadows]`.
    #[serde(default)]
    pub shadows: ShadowDesc,
    /// The file this came from, for messages (set by [`load_scene`]).
    #[serde(skip)]
    pub source: Option<PathBuf>,
}

/// `[environment]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvDesc {
    /// A path relative to the scene file, or `"default"`.
    pub file: Option<String>,
    /// A constant radiance instead of a file.
    pub constant: Option<ScalarOr3>,
    /// Rotation about +Y, degrees.
    pub rotate_deg: Option<f32>,
    /// Radiance scale.
    pub scale: Option<f32>,
    /// Cube face size.
    pub face_size: Option<usize>,
    /// Replace bad texels by 0.
    pub sanitize: Option<bool>,
}

/// `[[mesh]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDesc {
    /// The mesh file, relative to the scene file.
    pub path: PathBuf,
    /// Object → world placement.
    #[serde(default)]
    pub transform: TransformDesc,
    /// Material keys replacing the file's.
    #[serde(default)]
    pub material: MaterialDesc,
    /// Casts and receives shadows (`"both"`, the default), only casts (`"caster"`) or only
    /// receives (`"receiver"`).
    pub shadows: Option<ShadowRole>,
    /// Frames per second of a mesh sequence (`path` a folder or a `%d` pattern).
    pub fps: Option<f32>,
}

/// A mesh's `transform`: `world_from_object = T · R · S`.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformDesc {
    /// Translation, metres.
    pub translate: Option<[f32; 3]>,
    /// Rotation about the fixed X, then Y, then Z axes, degrees.
    pub rotate_deg: Option<[f32; 3]>,
    /// Rotation as a quaternion `[x, y, z, w]` (normalised here).
    pub quaternion: Option<[f32; 4]>,
    /// Uniform or per-axis scale.
    pub scale: Option<ScalarOr3>,
}

/// A `material` table: each key that is set replaces the file's value.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    /// Diffuse albedo.
    pub kd: Option<ScalarOr3>,
    /// Glossy weight.
    pub ks: Option<ScalarOr3>,
    /// Glossiness g.
    pub gloss: Option<f32>,
}

/// `[ground]`.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundDesc {
    /// Whether to add it (default true).
    pub enabled: Option<bool>,
    /// Height, or `"auto"` (under the bounds).
    pub height: Option<AutoOr<f32>>,
    /// Side relative to the bounds' diagonal.
    pub size: Option<f32>,
    /// Its material.
    #[serde(default)]
    pub material: MaterialDesc,
    /// Its shadow role (`"both"` by default: as a flat mesh it casts only onto what lies
    /// below it, see [`crate::shadow_fit`]).
    pub shadows: Option<ShadowRole>,
}

/// `[camera]`.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// Eye position or `"auto"`.
    pub origin: Option<AutoOr<[f32; 3]>>,
    /// Look-at point or `"auto"`.
    pub target: Option<AutoOr<[f32; 3]>>,
    /// Up vector.
    pub up: Option<[f32; 3]>,
    /// Vertical field of view, degrees.
    pub fov_y_deg: Option<f32>,
    /// Image width, pixels.
    pub width: Option<u32>,
    /// Image height, pixels.
    pub height: Option<u32>,
}

/// `[render]`.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderDesc {
    /// Number of lights / PEMs.
    pub lights: Option<usize>,
    /// Median-cut scheme.
    pub split: Option<SplitMode>,
    /// PEM filter.
    #[serde(default, deserialize_with = "de_filter")]
    pub filter: Option<FilterKind>,
    /// Single or multi-pass.
    pub mode: Option<RenderMode>,
    /// PEMs per pass in multi-pass mode.
    pub pems_per_pass: Option<usize>,
    /// Show the environment behind the scene.
    pub background: Option<bool>,
    /// Multisample count of the real-time renderer.
    pub msaa: Option<u32>,
    /// Exposure, stops.
    pub exposure: Option<f32>,
    /// Tone-mapping curve.
    pub tonemap: Option<ToneMapper>,
}

/// `[shadows]`.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadowDesc {
    /// Lighting and visibility mode.
    pub mode: Option<ShadowMode>,
    /// Apply the shadow maps (`false`: every region fully visible).
    pub visibility: Option<bool>,
    /// Shadow-map size, texels.
    pub map_size: Option<u32>,
    /// Moment format.
    pub format: Option<ShadowFormat>,
    /// Memory budget of the shadow maps, MiB.
    pub budget_mib: Option<u32>,
    /// Blur on or off.
    pub blur: Option<bool>,
    /// Blur kernel factor.
    pub blur_scale: Option<f32>,
    /// Contact-hardening penumbrae (regions method).
    pub contact: Option<bool>,
    /// VSM light-bleeding reduction.
    pub bleed_reduction: Option<f32>,
}

/// A camera given on the command line: `--camera ox,oy,oz:tx,ty,tz[:ux,uy,uz]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraOverride {
    /// Eye position.
    pub origin: Vec3,
    /// Look-at point.
    pub target: Vec3,
    /// Up vector (the scene's, +Y by default, when `None`).
    pub up: Option<Vec3>,
}

impl std::str::FromStr for CameraOverride {
    type Err = String;

    /// Parses `ox,oy,oz:tx,ty,tz` or `ox,oy,oz:tx,ty,tz:ux,uy,uz`.
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(format!(
                "expected ox,oy,oz:tx,ty,tz[:ux,uy,uz], found '{s}'"
            ));
        }
        let v = |p: &str| parse_triple(p).map(Vec3::from);
        Ok(CameraOverride {
            origin: v(parts[0])?,
            target: v(parts[1])?,
            up: parts.get(2).map(|p| v(p)).transpose()?,
        })
    }
}

/// Parses `x,y,z` (three finite numbers).
fn parse_triple(s: &str) -> Result<[f32; 3], String> {
    let vals: Vec<&str> = s.split(',').map(str::trim).collect();
    if vals.len() != 3 {
        return Err(format!(
            "expected three comma-separated numbers, found '{s}'"
        ));
    }
    let mut out = [0.0; 3];
    for (o, v) in out.iter_mut().zip(&vals) {
        *o = parse_finite(v)?;
    }
    Ok(out)
}

/// Parses one finite number.
fn parse_finite(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("'{s}' is not a finite number")),
    }
}

/// Parses `R,G,B` or a single `X` (grey) as a colour: finite numbers (range checked by
/// [`build_scene`]).
pub fn parse_rgb_or_scalar(s: &str) -> Result<Vec3, String> {
    if s.contains(',') {
        parse_triple(s).map(Vec3::from)
    } else {
        parse_finite(s).map(Vec3::splat)
    }
}

/// Parses an image size `WxH` (also `W×H` or `W*H`), both ≥ 1.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("expected WIDTHxHEIGHT such as 960x540, found '{s}'");
    let (w, h) = s.split_once(['x', 'X', '×', '*']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(format!("image size must be at least 1x1, found '{s}'"));
    }
    Ok((w, h))
}

/// Optional values from the command line; each one that is set wins over the scene file.
/// Paths are used as given (relative to the working directory).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `--mesh`: replaces the file's meshes by this one (identity transform).
    pub mesh: Option<PathBuf>,
    /// `--env`: the environment.
    pub env: Option<EnvSource>,
    /// `--env-rotate`, degrees about +Y.
    pub env_rotate_deg: Option<f32>,
    /// `--env-scale`.
    pub env_scale: Option<f32>,
    /// `--sanitize`.
    pub sanitize: Option<bool>,
    /// `--face`.
    pub face_size: Option<usize>,
    /// `--kd`: diffuse albedo of every mesh except the ground.
    pub kd: Option<Vec3>,
    /// `--ks`: glossy weight of every mesh except the ground.
    pub ks: Option<Vec3>,
    /// `--gloss`: glossiness of every mesh except the ground.
    pub gloss: Option<f32>,
    /// `--lights`.
    pub lights: Option<usize>,
    /// `--split`.
    pub split: Option<SplitMode>,
    /// `--filter`.
    pub filter: Option<FilterKind>,
    /// `--size`, (width, height).
    pub size: Option<(u32, u32)>,
    /// `--camera`.
    pub camera: Option<CameraOverride>,
    /// `--fov`, degrees.
    pub fov_y_deg: Option<f32>,
    /// `--ground` / `--no-ground`.
    pub ground: Option<bool>,
    /// `--shadow-role`: the shadow role of every mesh except the ground.
    pub shadow_role: Option<ShadowRole>,
    /// `--ground-shadow-role`.
    pub ground_shadow_role: Option<ShadowRole>,
    /// `--shadows`.
    pub shadows: Option<ShadowMode>,
    /// `--no-visibility` (`Some(false)`).
    pub visibility: Option<bool>,
    /// `--shadow-map`.
    pub shadow_map_size: Option<u32>,
    /// `--shadow-format`.
    pub shadow_format: Option<ShadowFormat>,
    /// `--shadow-budget`.
    pub shadow_budget_mib: Option<u32>,
    /// `--blur` / `--no-blur`.
    pub blur: Option<bool>,
    /// `--blur-scale`.
    pub blur_scale: Option<f32>,
    /// `--no-contact-shadows` (`Some(false)`).
    pub contact: Option<bool>,
    /// `--bleed`.
    pub bleed_reduction: Option<f32>,
    /// `--mode`.
    pub mode: Option<RenderMode>,
    /// `--pems-per-pass`.
    pub pems_per_pass: Option<usize>,
    /// `--background` / `--no-background`.
    pub background: Option<bool>,
    /// `--msaa`: samples per pixel of the real-time renderer.
    pub msaa: Option<u32>,
    /// `--exposure`, stops.
    pub exposure: Option<f32>,
    /// `--tonemap`.
    pub tonemap: Option<ToneMapper>,
    /// `--time`: seconds; the built-in knot, the chosen glTF animation and mesh sequences
    /// are shown at this time.
    pub time: Option<f32>,
    /// `--animation`: the glTF animation to play, by name or index (the first by default).
    pub animation: Option<String>,
    /// `--sequence-fps`: frames per second of every mesh sequence.
    pub sequence_fps: Option<f32>,
}

/// Reads and parses the scene file at `path`, then builds it with [`build_scene`] (paths in
/// the file are relative to its folder). Syntax errors, unknown keys and wrong types are
/// [`SceneError::SceneFile`] with the 1-based line and column.
pub fn load_scene(
    path: &Path,
    overrides: &Overrides,
) -> Result<(Scene, RenderSettings), SceneError> {
    /// A scene file is a few kilobytes of TOML; 16 MiB leaves room for any hand-written or
    /// generated one while bounding what a wrong path (a device, a mesh) makes us read.
    const MAX_SCENE_FILE_BYTES: u64 = 16 << 20;
    let bytes = crate::input::read_bounded(path, MAX_SCENE_FILE_BYTES)?;
    let text = String::from_utf8(bytes).map_err(|e| SceneError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
    })?;
    let mut desc = parse_scene_toml(&text, path)?;
    desc.source = Some(path.to_path_buf());
    let base = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    build_scene(desc, &base, overrides)
}

/// Parses scene-file text; `path` only names the file in errors.
pub fn parse_scene_toml(text: &str, path: &Path) -> Result<SceneDesc, SceneError> {
    toml::from_str::<SceneDesc>(text).map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => line_column(text, span.start),
            None => (1, 1),
        };
        SceneError::SceneFile {
            path: path.to_path_buf(),
            line,
            column,
            message: e.message().to_string(),
        }
    })
}

/// 1-based line and column (in characters) of byte offset `at` in `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Names a value's origin for messages: the flag when one set it, else the key and file.
struct Namer<'a> {
    file: Option<&'a Path>,
}

impl Namer<'_> {
    fn key(&self, key: &str) -> String {
        match self.file {
            Some(f) => format!("`{key}` in {}", f.display()),
            None => format!("`{key}`"),
        }
    }

    /// Picks flag > file > default and names where the value came from.
    fn pick<T>(
        &self,
        flag: Option<T>,
        flag_name: &str,
        file: Option<T>,
        key: &str,
        default: T,
    ) -> (T, String) {
        match (flag, file) {
            (Some(v), _) => (v, format!("`{flag_name}`")),
            (None, Some(v)) => (v, self.key(key)),
            (None, None) => (default, format!("default `{key}`")),
        }
    }
}

fn invalid(what: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        what: what.into(),
        message: message.into(),
    }
}

fn check(ok: bool, what: &str, message: impl FnOnce() -> String) -> Result<(), SceneError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(what, message()))
    }
}

fn check_unit_rgb(v: Vec3, what: &str) -> Result<(), SceneError> {
    check(
        v.is_finite() && v.min_element() >= 0.0 && v.max_element() <= 1.0,
        what,
        || format!("must be in [0, 1] per channel, found {v}"),
    )
}

fn check_gloss(g: f32, what: &str) -> Result<(), SceneError> {
    check((0.0..=1.0).contains(&g), what, || {
        format!("glossiness must be in [0, 1], found {g}")
    })
}

/// Resolves the render settings (flags > file > defaults) and checks their ranges.
fn resolve_settings(
    desc: &SceneDesc,
    o: &Overrides,
    n: &Namer,
) -> Result<RenderSettings, SceneError> {
    let d = RenderSettings::default();
    let (r, s) = (&desc.render, &desc.shadows);
    let (lights, w) = n.pick(o.lights, "--lights", r.lights, "render.lights", d.lights);
    check(lights >= 1, &w, || {
        "the number of lights must be at least 1".into()
    })?;
    let (pems_per_pass, w) = n.pick(
        o.pems_per_pass,
        "--pems-per-pass",
        r.pems_per_pass,
        "render.pems_per_pass",
        d.pems_per_pass,
    );
    check((1..=MAX_PEMS_PER_PASS).contains(&pems_per_pass), &w, || {
        format!("must be in 1..={MAX_PEMS_PER_PASS}, found {pems_per_pass}")
    })?;
    let (msaa, w) = n.pick(o.msaa, "--msaa", r.msaa, "render.msaa", d.msaa);
    check(MSAA_COUNTS.contains(&msaa), &w, || {
        format!("the sample count must be 1, 2, 4 or 8, found {msaa}")
    })?;
    let (exposure, w) = n.pick(o.exposure, "--exposure", r.exposure, "render.exposure", 0.0);
    check(
        exposure.is_finite() && exposure.abs() <= MAX_EXPOSURE_STOPS,
        &w,
        || format!("must be finite and within ±{MAX_EXPOSURE_STOPS} stops, found {exposure}"),
    )?;

    let ds = d.shadows;
    let (map_size, w) = n.pick(
        o.shadow_map_size,
        "--shadow-map",
        s.map_size,
        "shadows.map_size",
        ds.map_size,
    );
    check(
        (MIN_SHADOW_MAP_SIZE..=MAX_IMAGE_SIDE).contains(&map_size),
        &w,
        || format!("must be in {MIN_SHADOW_MAP_SIZE}..={MAX_IMAGE_SIDE} texels, found {map_size}"),
    )?;
    let (budget_mib, w) = n.pick(
        o.shadow_budget_mib,
        "--shadow-budget",
        s.budget_mib,
        "shadows.budget_mib",
        ds.budget_mib,
    );
    check(
        (1..=MAX_SHADOW_BUDGET_MIB).contains(&budget_mib),
        &w,
        || format!("must be in 1..={MAX_SHADOW_BUDGET_MIB} MiB, found {budget_mib}"),
    )?;
    let (blur_scale, w) = n.pick(
        o.blur_scale,
        "--blur-scale",
        s.blur_scale,
        "shadows.blur_scale",
        ds.blur_scale,
    );
    check(
        blur_scale.is_finite() && blur_scale > 0.0 && blur_scale <= MAX_BLUR_SCALE,
        &w,
        || format!("must be in (0, {MAX_BLUR_SCALE}], found {blur_scale}"),
    )?;
    let (bleed, w) = n.pick(
        o.bleed_reduction,
        "--bleed",
        s.bleed_reduction,
        "shadows.bleed_reduction",
        ds.bleed_reduction,
    );
    check((0.0..1.0).contains(&bleed), &w, || {
        format!("must be in [0, 1), found {bleed}")
    })?;

    Ok(RenderSettings {
        lights,
        split: o.split.or(r.split).unwrap_or(d.split),
        filter: o.filter.or(r.filter).unwrap_or(d.filter),
        shadows: super::settings::ShadowSettings {
            mode: o.shadows.or(s.mode).unwrap_or(ds.mode),
            visibility: o.visibility.or(s.visibility).unwrap_or(ds.visibility),
            map_size,
            format: o.shadow_format.or(s.format).unwrap_or(ds.format),
            budget_mib,
            blur: o.blur.or(s.blur).unwrap_or(ds.blur),
            blur_scale,
            contact: o.contact.or(s.contact).unwrap_or(ds.contact),
            bleed_reduction: bleed,
        },
        mode: o.mode.or(r.mode).unwrap_or(d.mode),
        pems_per_pass,
        background: o.background.or(r.background).unwrap_or(d.background),
        msaa,
        exposure,
        tonemap: o.tonemap.or(r.tonemap).unwrap_or(d.tonemap),
        sanitize: o
            .sanitize
            .or(desc.environment.sanitize)
            .unwrap_or(d.sanitize),
    })
}

/// Resolves the environment (flags > file > built-in) and the face size.
fn resolve_env(
    desc: &SceneDesc,
    base_dir: &Path,
    o: &Overrides,
    n: &Namer,
) -> Result<(EnvSpec, usize), SceneError> {
    let e = &desc.environment;
    let source = match (&o.env, &e.file, e.constant) {
        (Some(src), _, _) => src.clone(),
        (None, Some(_), Some(_)) => {
            return Err(invalid(
                n.key("environment"),
                "set either `file` or `constant`, not both",
            ))
        }
        (None, Some(f), None) if f == "default" => EnvSource::Default,
        (None, Some(f), None) => EnvSource::File(base_dir.join(f)),
        (None, None, Some(c)) => {
            let c = c.to_vec3();
            check(
                c.is_finite() && c.min_element() >= 0.0,
                &n.key("environment.constant"),
                || format!("must be finite and ≥ 0, found {c}"),
            )?;
            EnvSource::Constant(c)
        }
        (None, None, None) => EnvSource::Default,
    };
    let (rotate_deg, w) = n.pick(
        o.env_rotate_deg,
        "--env-rotate",
        e.rotate_deg,
        "environment.rotate_deg",
        0.0,
    );
    check(
        rotate_deg.is_finite() && rotate_deg.abs() <= crate::env::MAX_ROTATE_DEG,
        &w,
        || {
            format!(
                "must be finite and within ±{} degrees, found {rotate_deg}",
                crate::env::MAX_ROTATE_DEG
            )
        },
    )?;
    let (scale, w) = n.pick(
        o.env_scale,
        "--env-scale",
        e.scale,
        "environment.scale",
        1.0,
    );
    check(scale.is_finite() && scale > 0.0, &w, || {
        format!("must be finite and > 0, found {scale}")
    })?;
    let (face, w) = n.pick(
        o.face_size,
        "--face",
        e.face_size,
        "environment.face_size",
        DEFAULT_FACE_SIZE,
    );
    check(face.is_power_of_two() && face <= MAX_FACE_SIZE, &w, || {
        format!("the cube face size must be a power of two ≤ {MAX_FACE_SIZE}, found {face}")
    })?;
    Ok((
        EnvSpec {
            source,
            rotate_deg,
            scale,
        },
        face,
    ))
}

/// `world_from_object = T · R · S` of a mesh's transform table; `key` names it.
fn world_from_object(t: &TransformDesc, n: &Namer, key: &str) -> Result<Mat4, SceneError> {
    let translate = Vec3::from(t.translate.unwrap_or([0.0; 3]));
    check(
        translate.is_finite(),
        &n.key(&format!("{key}.translate")),
        || format!("must be finite, found {translate}"),
    )?;
    let rotation = match (t.rotate_deg, t.quaternion) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                n.key(key),
                "set either `rotate_deg` or `quaternion`, not both",
            ))
        }
        (Some(deg), None) => {
            let d = Vec3::from(deg);
            check(d.is_finite(), &n.key(&format!("{key}.rotate_deg")), || {
                format!("must be finite, found {d}")
            })?;
            // Fixed axes X, then Y, then Z: R = Rz · Ry · Rx.
            Quat::from_euler(
                EulerRot::ZYX,
                d.z.to_radians(),
                d.y.to_radians(),
                d.x.to_radians(),
            )
        }
        (None, Some(q)) => {
            let q = Quat::from_array(q);
            let len = q.length();
            check(
                len.is_finite() && len > 0.0,
                &n.key(&format!("{key}.quaternion")),
                || format!("must be a finite, non-zero quaternion [x, y, z, w], found {q}"),
            )?;
            q / len
        }
        (None, None) => Quat::IDENTITY,
    };
    let scale = t.scale.map_or(Vec3::ONE, ScalarOr3::to_vec3);
    check(
        scale.is_finite() && scale.x != 0.0 && scale.y != 0.0 && scale.z != 0.0,
        &n.key(&format!("{key}.scale")),
        || format!("must be finite and non-zero, found {scale}"),
    )?;
    Ok(Mat4::from_scale_rotation_translation(
        scale, rotation, translate,
    ))
}

/// Applies a material table and then the flags to `m`; names problems by `key`. Setting
/// kd (either way) drops the file's texture (returns whether it did).
fn apply_material(
    m: &mut Material,
    desc: &MaterialDesc,
    flags: (Option<Vec3>, Option<Vec3>, Option<f32>),
    n: &Namer,
    key: &str,
) -> Result<bool, SceneError> {
    let any_set = flags.0.is_some()
        || flags.1.is_some()
        || flags.2.is_some()
        || desc.kd.is_some()
        || desc.ks.is_some()
        || desc.gloss.is_some();
    let cur = match m {
        Material::Phong(p) => *p,
        Material::Pbr(_) if !any_set => return Ok(false),
        Material::Pbr(_) => crate::scene::Phong::default(),
    };
    let (kd, w) = n.pick(
        flags.0,
        "--kd",
        desc.kd.map(ScalarOr3::to_vec3),
        &format!("{key}.kd"),
        cur.kd,
    );
    check_unit_rgb(kd, &w)?;
    let (ks, w) = n.pick(
        flags.1,
        "--ks",
        desc.ks.map(ScalarOr3::to_vec3),
        &format!("{key}.ks"),
        cur.ks,
    );
    check_unit_rgb(ks, &w)?;
    let (gloss, w) = n.pick(
        flags.2,
        "--gloss",
        desc.gloss,
        &format!("{key}.gloss"),
        cur.gloss,
    );
    check_gloss(gloss, &w)?;
    let gloss_set = flags.2.is_some() || desc.gloss.is_some();
    let ks_set = flags.1.is_some() || desc.ks.is_some();
    let ks = if gloss_set && !ks_set && ks == Vec3::ZERO {
        tracing::info!(
            mesh = key,
            ks = GLOSS_ONLY_KS,
            "a glossiness without a glossy weight: ks set so that it shows (give --ks to choose)"
        );
        Vec3::splat(GLOSS_ONLY_KS)
    } else {
        ks
    };
    let kd_set = flags.0.is_some() || desc.kd.is_some();
    *m = Material::phong(kd, ks, gloss);
    Ok(kd_set)
}

/// The glossy weight a mesh gets when a glossiness is asked for (`--gloss` or `gloss` in the
/// scene file) but no `ks` is given anywhere and the mesh's own is zero: without it the
/// glossiness would change nothing. 0.25 next to the default kd = 0.5 keeps kd + ks ≤ 1
/// (energy conserving, docs/design.md) and reads as a coated, plastic-like surface.
pub const GLOSS_ONLY_KS: f32 = 0.25;

/// Builds the scene a [`SceneDesc`] describes, with `overrides` applied (module docs).
/// Relative paths in `desc` are taken from `base_dir`; paths in `overrides` as given.
/// Mesh files are loaded here (their [`super::load::LoadReport`]s end up in
/// [`Scene::sources`]); the environment is only named (`Scene::env`), not loaded.
pub fn build_scene(
    desc: SceneDesc,
    base_dir: &Path,
    overrides: &Overrides,
) -> Result<(Scene, RenderSettings), SceneError> {
    let o = overrides;
    let n = Namer {
        file: desc.source.as_deref(),
    };
    let settings = resolve_settings(&desc, o, &n)?;
    let (env, face_size) = resolve_env(&desc, base_dir, o, &n)?;

    // Meshes: --mesh replaces the list; an empty list is the built-in knot.
    let entries: Vec<(MeshDesc, PathBuf, String)> = match &o.mesh {
        Some(p) => vec![(
            MeshDesc {
                path: p.clone(),
                transform: TransformDesc::default(),
                material: MaterialDesc::default(),
                shadows: None,
                fps: None,
            },
            p.clone(),
            "--mesh".to_string(),
        )],
        None => desc
            .meshes
            .iter()
            .enumerate()
            .map(|(i, m)| (m.clone(), base_dir.join(&m.path), format!("mesh[{i}]")))
            .collect(),
    };
    let builtin = entries.is_empty();
    let mut meshes: Vec<Mesh> = Vec::new();
    let mut sources = Vec::new();
    let mut motion = super::motion::Motion::default();
    let flags = (o.kd, o.ks, o.gloss);
    let t = o.time.unwrap_or(0.0);
    check(t.is_finite() && t.abs() <= MAX_TIME_S, "`--time`", || {
        format!("must be finite and within ±{MAX_TIME_S} s, found {t}")
    })?;
    if builtin {
        if o.animation.is_some() {
            return Err(invalid(
                "`--animation`",
                "the built-in scene has no glTF animations (it moves with --time alone)",
            ));
        }
        let mut knot = default_knot(t);
        knot.shadows = o.shadow_role.unwrap_or_default();
        apply_material(
            &mut knot.material,
            &MaterialDesc::default(),
            flags,
            &n,
            "knot",
        )?;
        meshes.push(knot);
        motion.knot = Some(0);
        motion.time = t;
    } else {
        for (entry, path, key) in &entries {
            let world = world_from_object(&entry.transform, &n, &format!("{key}.transform"))?;
            let first = meshes.len();
            let (mut loaded, report) = if super::sequence::is_sequence(path) {
                let (fps, w) = n.pick(
                    o.sequence_fps,
                    "--sequence-fps",
                    entry.fps,
                    &format!("{key}.fps"),
                    super::sequence::DEFAULT_SEQUENCE_FPS,
                );
                let max = super::sequence::MAX_SEQUENCE_FPS;
                check(fps.is_finite() && fps > 0.0 && fps <= max, &w, || {
                    format!("frames per second must be in (0, {max}], found {fps}")
                })?;
                let (mesh, report, seq) = super::sequence::load_sequence(path, world, fps)?;
                motion.sequences.push(super::motion::SequenceMesh {
                    mesh: first,
                    sequence: std::sync::Arc::new(seq),
                });
                (vec![mesh], report)
            } else {
                let (loaded, report, file_motion) = load_mesh_motion(path, world)?;
                if let Some(m) = file_motion {
                    motion.add_file(path, m, first);
                }
                (loaded, report)
            };
            for m in &mut loaded {
                let kd_set = apply_material(
                    &mut m.material,
                    &entry.material,
                    flags,
                    &n,
                    &format!("{key}.material"),
                )?;
                if kd_set {
                    m.textures.base_color = None;
                }
                m.shadows = o.shadow_role.or(entry.shadows).unwrap_or_default();
            }
            meshes.extend(loaded);
            sources.push(report);
        }
        // The chosen animation (the first by default), and every moving mesh at `--time`.
        motion.selected = match &o.animation {
            Some(choice) => Some(
                motion
                    .find(choice)
                    .map_err(|e| invalid("`--animation`", e))?,
            ),
            None => (!motion.animations.is_empty()).then_some(0),
        };
        motion.time = t;
        for (mesh, p, nn) in motion.posed_vertices(motion.selected, t)? {
            meshes[mesh].positions = p;
            meshes[mesh].normals = nn;
        }
    }

    // What the camera and the ground fit: the meshes (the knot: its all-time sphere).
    let (bounds, sphere) = if builtin {
        (knot_bounds(), (KNOT_CENTRE, KNOT_BOUND_RADIUS))
    } else {
        let b = meshes.iter().fold(Aabb::EMPTY, |b, m| b.union(m.bounds()));
        (b, bounding_sphere(b))
    };

    // Ground.
    let gd = desc.ground.unwrap_or_default();
    let ground_on = o.ground.or(gd.enabled).unwrap_or(true);
    if ground_on {
        let size = gd.size.unwrap_or(DEFAULT_GROUND_SIZE);
        check(
            size.is_finite() && size > 0.0,
            &n.key("ground.size"),
            || format!("must be finite and > 0, found {size}"),
        )?;
        let height = gd.height.and_then(AutoOr::value);
        if let Some(h) = height {
            check(
                h.is_finite() && h.abs() <= MAX_CAMERA_COORDINATE,
                &n.key("ground.height"),
                || {
                    format!(
                        "must be \"auto\" or a height within ±{MAX_CAMERA_COORDINATE:e} m, \
                         found {h}"
                    )
                },
            )?;
        }
        let mut material = ground_material();
        apply_material(
            &mut material,
            &gd.material,
            (None, None, None),
            &n,
            "ground.material",
        )?;
        let mut ground = if builtin && desc.ground.is_none() {
            default_ground()
        } else {
            ground_plane(bounds, height, size, material)
        };
        // The side is `size` times the meshes' diagonal: bounded like a camera coordinate,
        // so that the corners (and the shadow fit's boxes around them) stay finite.
        let reach = ground
            .positions
            .iter()
            .map(|p| {
                if p.is_finite() {
                    p.abs().max_element()
                } else {
                    f32::INFINITY
                }
            })
            .fold(0.0f32, f32::max);
        check(
            reach <= MAX_CAMERA_COORDINATE,
            &n.key("ground.size"),
            || {
                format!(
                    "the ground ({size} × the meshes' diagonal) reaches {reach:e} m, beyond \
                 ±{MAX_CAMERA_COORDINATE:e} m"
                )
            },
        )?;
        ground.shadows = o.ground_shadow_role.or(gd.shadows).unwrap_or_default();
        meshes.push(ground);
    }

    let camera = resolve_camera(&desc.camera, o, &n, sphere)?;
    let mut scene = Scene::new(meshes, camera, env);
    scene.face_size = face_size;
    scene.sources = sources;
    scene.motion = motion;
    Ok((scene, settings))
}

/// Resolves the camera: explicit parts from flags or file, automatic parts framing the
/// bounding `sphere` (centre, radius) from the default direction.
fn resolve_camera(
    c: &CameraDesc,
    o: &Overrides,
    n: &Namer,
    sphere: (Vec3, f32),
) -> Result<Camera, SceneError> {
    let (fov, w) = n.pick(
        o.fov_y_deg,
        "--fov",
        c.fov_y_deg,
        "camera.fov_y_deg",
        DEFAULT_FOV_Y_DEG,
    );
    check(fov.is_finite() && fov > 0.0 && fov < 180.0, &w, || {
        format!("the field of view must be in (0, 180) degrees, found {fov}")
    })?;
    let (width, height, w) = match o.size {
        Some((wd, ht)) => (wd, ht, "`--size`".to_string()),
        None => (
            c.width.unwrap_or(DEFAULT_WIDTH),
            c.height.unwrap_or(DEFAULT_HEIGHT),
            n.key("camera.width/height"),
        ),
    };
    check(
        (1..=MAX_IMAGE_SIDE).contains(&width) && (1..=MAX_IMAGE_SIDE).contains(&height),
        &w,
        || format!("the image size must be 1..={MAX_IMAGE_SIDE} per side, found {width}x{height}"),
    )?;
    let (origin, target, up, w) = match o.camera {
        Some(cam) => (
            Some(cam.origin),
            Some(cam.target),
            cam.up.or(c.up.map(Vec3::from)).unwrap_or(Vec3::Y),
            "`--camera`".to_string(),
        ),
        None => (
            c.origin.and_then(AutoOr::value).map(Vec3::from),
            c.target.and_then(AutoOr::value).map(Vec3::from),
            c.up.map(Vec3::from).unwrap_or(Vec3::Y),
            n.key("camera"),
        ),
    };
    for (v, name) in [(origin, "origin"), (target, "target"), (Some(up), "up")] {
        if let Some(v) = v {
            let bound = if name == "up" {
                f32::MAX
            } else {
                MAX_CAMERA_COORDINATE
            };
            check(v.is_finite() && v.abs().max_element() <= bound, &w, || {
                format!("{name} must be finite and within ±{MAX_CAMERA_COORDINATE:e} m, found {v}")
            })?;
        }
    }
    let (centre, radius) = sphere;
    let target = target.unwrap_or(centre);
    let mut camera = match origin {
        Some(origin) => Camera {
            origin,
            target,
            up,
            fov_y_deg: fov,
            width,
            height,
        },
        None => frame_sphere(
            centre,
            radius,
            target,
            auto_view_direction(),
            fov,
            width,
            height,
        ),
    };
    camera.up = up;
    let forward = camera.target - camera.origin;
    check(forward.length() > 0.0, &w, || {
        "origin and target must differ".into()
    })?;
    check(
        forward.normalize().cross(up.normalize_or_zero()).length() > 1e-6,
        &w,
        || format!("up {up} must be non-zero and not parallel to the view direction"),
    )?;
    Ok(camera)
}

/// The scene `pemlight render` and `pemlight reference` draw: the scene file when given,
/// else the flags alone (`--mesh`, or the built-in knot without it), with `overrides`
/// applied either way.
pub fn resolve_scene(
    scene_file: Option<&Path>,
    overrides: &Overrides,
) -> Result<(Scene, RenderSettings), SceneError> {
    match scene_file {
        Some(path) => load_scene(path, overrides),
        None => build_scene(SceneDesc::default(), Path::new("."), overrides),
    }
}
