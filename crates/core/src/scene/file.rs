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
//!   (`R = Rz·Ry·Rx`) and `quaternion` is the alternative (not both); `material = { … }`,
//!   below. OBJ (without a material library) and PLY meshes start from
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
//! # The `material` table
//!
//! Each key that is set replaces the file's value; flags (`--kd`, `--base-color`, …) win
//! over the keys and apply to every mesh but the ground. `model` (`"phong"` | `"gltf"`,
//! flag `--model`) is the model the mesh is drawn with; without it, its file's (glTF, and
//! OBJ with a material library: gltf; others: phong). **Keys and flags of the other model
//! are errors** naming the key or flag and the `model` to set (rather than silently
//! converting, which would change a material the user did not ask to change).
//!
//! - phong: `kd`, `ks` (a number or `[r, g, b]` in [0, 1]), `gloss` in [0, 1]. Setting `kd`
//!   drops the base-colour texture (a flat colour was asked for). `model = "phong"` on a
//!   glTF material converts it with [`super::gltf_file::material_from_metallic_roughness`]
//!   (the paper's results stay reproducible).
//! - gltf: `base_color`, `sheen_color`, `emissive` (a number or `[r, g, b]` in [0, 1]; the
//!   base colour multiplies its texture), `metallic`, `roughness`, `sheen_roughness`,
//!   `occlusion_strength` in [0, 1], `emissive_strength` ≥ 0, `alpha_cutoff` in [0, 1] (the
//!   material becomes masked), `normal_scale` finite; textures `base_color_texture`,
//!   `metallic_roughness_texture`, `normal_texture`, `occlusion_texture`,
//!   `emissive_texture`, `sheen_color_texture` (PNG or JPEG, relative to the scene file,
//!   read from texture coordinates 0; a mesh without any is an error), scaled by `uv_scale`
//!   (a number or `[su, sv]`, non-zero). A normal texture gets MikkTSpace tangents
//!   ([`super::tangents`]), also on every frame of a sequence. `model = "gltf"` on a Phong
//!   material starts from a dielectric of base colour `kd` with its lobe's roughness
//!   ([`roughness_from_gloss`]).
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
use super::{
    Aabb, Camera, EnvSource, EnvSpec, Material, Mesh, ModelKind, Pbr, Phong, Scene, SceneError,
    ShadowRole,
};
use crate::median_cut::SplitMode;
use crate::pem::FilterKind;
use crate::tonemap::ToneMapper;
use glam::{EulerRot, Mat4, Quat, Vec3};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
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

impl Serialize for ScalarOr3 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            ScalarOr3::Scalar(v) => v.serialize(s),
            ScalarOr3::Triple(t) => t.serialize(s),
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

impl<T: Serialize> Serialize for AutoOr<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            AutoOr::Auto => s.serialize_str("auto"),
            AutoOr::Value(v) => v.serialize(s),
        }
    }
}

/// Writes a filter by the name [`de_filter`] reads.
fn ser_filter<S: Serializer>(f: &Option<FilterKind>, s: S) -> Result<S::Ok, S::Error> {
    match f {
        Some(f) => s.serialize_str(&f.to_string()),
        None => s.serialize_none(),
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
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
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
    /// `[[part]]` entries: material keys and shadow role of one mesh of the built scene, by
    /// its place in the scene's list (what `pemlight view`'s "save scene" writes).
    #[serde(default, rename = "part", skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<PartDesc>,
    /// The file this came from, for messages (set by [`load_scene`]).
    #[serde(skip)]
    pub source: Option<PathBuf>,
}

/// `[environment]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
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
#[derive(Clone, Debug, Deserialize, Serialize)]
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

/// `[[part]]`: one mesh of the built scene, by its index in the scene's list of meshes (the
/// meshes of every `[[mesh]]` entry in order, a glTF file's primitives in the file's order,
/// the ground last). Applied after the entries' own tables and before the flags, so that a
/// flag still wins; textures belong to the entries' tables and are refused here.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartDesc {
    /// Index in the scene's meshes.
    pub index: usize,
    /// The mesh's name there: a part whose mesh has another name is an error, so that a
    /// scene file saved for another version of a mesh file is not applied to the wrong part.
    pub name: String,
    /// Material keys replacing the mesh's (no textures).
    #[serde(default)]
    pub material: MaterialDesc,
    /// Shadow role.
    pub shadows: Option<ShadowRole>,
}

/// A mesh's `transform`: `world_from_object = T · R · S`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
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

/// A `material` table: each key that is set replaces the file's value (module docs, "The
/// `material` table").
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    /// `"phong"` or `"gltf"`: the model the mesh is drawn with (default: its file's).
    pub model: Option<ModelKind>,
    /// Diffuse albedo (phong).
    pub kd: Option<ScalarOr3>,
    /// Glossy weight (phong).
    pub ks: Option<ScalarOr3>,
    /// Glossiness g (phong).
    pub gloss: Option<f32>,
    /// Base colour factor, linear (gltf).
    pub base_color: Option<ScalarOr3>,
    /// Metallic factor (gltf).
    pub metallic: Option<f32>,
    /// Perceptual roughness factor (gltf).
    pub roughness: Option<f32>,
    /// Emission factor, linear (gltf).
    pub emissive: Option<ScalarOr3>,
    /// `KHR_materials_emissive_strength` (gltf).
    pub emissive_strength: Option<f32>,
    /// Sheen colour (gltf).
    pub sheen_color: Option<ScalarOr3>,
    /// Sheen roughness (gltf).
    pub sheen_roughness: Option<f32>,
    /// Alpha cutoff: the material becomes masked (gltf).
    pub alpha_cutoff: Option<f32>,
    /// Normal texture scale (gltf).
    pub normal_scale: Option<f32>,
    /// Occlusion strength (gltf).
    pub occlusion_strength: Option<f32>,
    /// Base-colour texture (sRGB PNG or JPEG, relative to the scene file).
    pub base_color_texture: Option<PathBuf>,
    /// Metallic-roughness texture (linear; B metallic, G roughness).
    pub metallic_roughness_texture: Option<PathBuf>,
    /// Tangent-space normal texture (linear).
    pub normal_texture: Option<PathBuf>,
    /// Occlusion texture (linear, R).
    pub occlusion_texture: Option<PathBuf>,
    /// Emissive texture (sRGB).
    pub emissive_texture: Option<PathBuf>,
    /// Sheen colour texture (sRGB).
    pub sheen_color_texture: Option<PathBuf>,
    /// Texture-coordinate scale of the textures this table sets (a number or `[su, sv]`).
    pub uv_scale: Option<ScalarOr2>,
}

/// A number (both) or a pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarOr2(pub [f32; 2]);

impl Serialize for ScalarOr2 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(s)
    }
}

impl<'de> Deserialize<'de> for ScalarOr2 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Helper {
            Scalar(f32),
            Pair([f32; 2]),
        }
        match Helper::deserialize(d) {
            Ok(Helper::Scalar(s)) => Ok(ScalarOr2([s, s])),
            Ok(Helper::Pair(p)) => Ok(ScalarOr2(p)),
            Err(_) => Err(D::Error::custom(
                "expected a number or an array of two numbers",
            )),
        }
    }
}

/// `[ground]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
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
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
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
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RenderDesc {
    /// Number of lights / PEMs.
    pub lights: Option<usize>,
    /// Median-cut scheme.
    pub split: Option<SplitMode>,
    /// PEM filter.
    #[serde(
        default,
        deserialize_with = "de_filter",
        serialize_with = "ser_filter",
        skip_serializing_if = "Option::is_none"
    )]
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
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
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
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// `--model`: the shading model of every mesh except the ground.
    pub model: Option<ModelKind>,
    /// `--base-color` (gltf).
    pub base_color: Option<Vec3>,
    /// `--metallic` (gltf).
    pub metallic: Option<f32>,
    /// `--roughness` (gltf).
    pub roughness: Option<f32>,
    /// `--sheen-color` (gltf).
    pub sheen_color: Option<Vec3>,
    /// `--sheen-roughness` (gltf).
    pub sheen_roughness: Option<f32>,
    /// `--emissive` (gltf).
    pub emissive: Option<Vec3>,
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

/// The material flags (every mesh but the ground), or none.
#[derive(Clone, Copy, Debug, Default)]
struct MaterialFlags {
    model: Option<ModelKind>,
    kd: Option<Vec3>,
    ks: Option<Vec3>,
    gloss: Option<f32>,
    base_color: Option<Vec3>,
    metallic: Option<f32>,
    roughness: Option<f32>,
    sheen_color: Option<Vec3>,
    sheen_roughness: Option<f32>,
    emissive: Option<Vec3>,
}

impl MaterialFlags {
    fn of(o: &Overrides) -> MaterialFlags {
        MaterialFlags {
            model: o.model,
            kd: o.kd,
            ks: o.ks,
            gloss: o.gloss,
            base_color: o.base_color,
            metallic: o.metallic,
            roughness: o.roughness,
            sheen_color: o.sheen_color,
            sheen_roughness: o.sheen_roughness,
            emissive: o.emissive,
        }
    }
}

/// The roughness whose lobe matches glossiness `g` (the inverse of
/// [`super::gltf_file::material_from_metallic_roughness`]'s Phong–Beckmann relation:
/// `s = 1/(1 − g)`, `r = (2/(s + 2))^¼`; `g = 1` is roughness 0).
pub fn roughness_from_gloss(g: f32) -> f32 {
    if g >= 1.0 {
        return 0.0;
    }
    let s = 1.0 / (1.0 - g.clamp(0.0, 1.0));
    (2.0 / (s + 2.0)).powf(0.25)
}

/// Applies a material table and then the flags to `mesh` (module docs, "The `material`
/// table"); names problems by `key` or the flag. Textures named by the table are read from
/// `base_dir` through `files`.
fn apply_material(
    mesh: &mut Mesh,
    desc: &MaterialDesc,
    flags: &MaterialFlags,
    n: &Namer,
    key: &str,
    base_dir: &Path,
    files: &mut super::texture_file::TextureFiles,
) -> Result<(), SceneError> {
    let k = |name: &str| format!("{key}.{name}");
    // The model: flag > key > the file's.
    let (model, model_from) = match (flags.model, desc.model) {
        (Some(m), _) => (m, "`--model`".to_string()),
        (None, Some(m)) => (m, n.key(&k("model"))),
        (None, None) => (
            mesh.material.kind(),
            format!("the file's material ({})", mesh.name),
        ),
    };
    // Keys and flags of the other model are errors naming them.
    let phong_given = [
        ("--kd", flags.kd.is_some(), "kd", desc.kd.is_some()),
        ("--ks", flags.ks.is_some(), "ks", desc.ks.is_some()),
        (
            "--gloss",
            flags.gloss.is_some(),
            "gloss",
            desc.gloss.is_some(),
        ),
    ];
    let gltf_given = [
        (
            "--base-color",
            flags.base_color.is_some(),
            "base_color",
            desc.base_color.is_some(),
        ),
        (
            "--metallic",
            flags.metallic.is_some(),
            "metallic",
            desc.metallic.is_some(),
        ),
        (
            "--roughness",
            flags.roughness.is_some(),
            "roughness",
            desc.roughness.is_some(),
        ),
        (
            "--sheen-color",
            flags.sheen_color.is_some(),
            "sheen_color",
            desc.sheen_color.is_some(),
        ),
        (
            "--sheen-roughness",
            flags.sheen_roughness.is_some(),
            "sheen_roughness",
            desc.sheen_roughness.is_some(),
        ),
        (
            "--emissive",
            flags.emissive.is_some(),
            "emissive",
            desc.emissive.is_some(),
        ),
        (
            "",
            false,
            "emissive_strength",
            desc.emissive_strength.is_some(),
        ),
        ("", false, "alpha_cutoff", desc.alpha_cutoff.is_some()),
        ("", false, "normal_scale", desc.normal_scale.is_some()),
        (
            "",
            false,
            "occlusion_strength",
            desc.occlusion_strength.is_some(),
        ),
        (
            "",
            false,
            "metallic_roughness_texture",
            desc.metallic_roughness_texture.is_some(),
        ),
        ("", false, "normal_texture", desc.normal_texture.is_some()),
        (
            "",
            false,
            "occlusion_texture",
            desc.occlusion_texture.is_some(),
        ),
        (
            "",
            false,
            "emissive_texture",
            desc.emissive_texture.is_some(),
        ),
        (
            "",
            false,
            "sheen_color_texture",
            desc.sheen_color_texture.is_some(),
        ),
    ];
    let (wrong, other) = match model {
        ModelKind::Gltf => (&phong_given[..], "phong"),
        ModelKind::Phong => (&gltf_given[..], "gltf"),
    };
    for &(flag, flag_set, name, key_set) in wrong {
        if flag_set || key_set {
            let what = if flag_set {
                format!("`{flag}`")
            } else {
                n.key(&k(name))
            };
            return Err(invalid(
                what,
                format!(
                    "belongs to the {other} model, but the material of {} follows the {} model \
                     ({model_from}); set `model = \"{other}\"` (or `--model {other}`) to use it",
                    mesh.name,
                    model.name()
                ),
            ));
        }
    }

    match model {
        ModelKind::Phong => {
            let cur = match &mesh.material {
                Material::Phong(p) => *p,
                Material::Pbr(p) => match super::gltf_file::material_from_metallic_roughness(
                    p.base_color,
                    p.metallic,
                    p.roughness,
                ) {
                    Material::Phong(q) => q,
                    Material::Pbr(_) => Phong::default(),
                },
            };
            let (kd, w) = n.pick(
                flags.kd,
                "--kd",
                desc.kd.map(ScalarOr3::to_vec3),
                &k("kd"),
                cur.kd,
            );
            check_unit_rgb(kd, &w)?;
            let (ks, w) = n.pick(
                flags.ks,
                "--ks",
                desc.ks.map(ScalarOr3::to_vec3),
                &k("ks"),
                cur.ks,
            );
            check_unit_rgb(ks, &w)?;
            let (gloss, w) = n.pick(flags.gloss, "--gloss", desc.gloss, &k("gloss"), cur.gloss);
            check_gloss(gloss, &w)?;
            let gloss_set = flags.gloss.is_some() || desc.gloss.is_some();
            let ks_set = flags.ks.is_some() || desc.ks.is_some();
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
            if flags.kd.is_some() || desc.kd.is_some() {
                // A flat colour was asked for.
                mesh.textures.base_color = None;
            }
            mesh.material = Material::phong(kd, ks, gloss);
        }
        ModelKind::Gltf => {
            let mut p = match &mesh.material {
                Material::Pbr(p) => *p,
                Material::Phong(q) => Pbr::from_phong(q),
            };
            let rgb =
                |flag: Option<Vec3>, fname: &str, v: Option<ScalarOr3>, name: &str, cur: Vec3| {
                    let (c, w) = n.pick(flag, fname, v.map(ScalarOr3::to_vec3), &k(name), cur);
                    check_unit_rgb(c, &w).map(|()| c)
                };
            let unit = |flag: Option<f32>, fname: &str, v: Option<f32>, name: &str, cur: f32| {
                let (x, w) = n.pick(flag, fname, v, &k(name), cur);
                check((0.0..=1.0).contains(&x), &w, || {
                    format!("must be in [0, 1], found {x}")
                })
                .map(|()| x)
            };
            p.base_color = rgb(
                flags.base_color,
                "--base-color",
                desc.base_color,
                "base_color",
                p.base_color,
            )?;
            p.metallic = unit(
                flags.metallic,
                "--metallic",
                desc.metallic,
                "metallic",
                p.metallic,
            )?;
            p.roughness = unit(
                flags.roughness,
                "--roughness",
                desc.roughness,
                "roughness",
                p.roughness,
            )?;
            p.sheen_color = rgb(
                flags.sheen_color,
                "--sheen-color",
                desc.sheen_color,
                "sheen_color",
                p.sheen_color,
            )?;
            p.sheen_roughness = unit(
                flags.sheen_roughness,
                "--sheen-roughness",
                desc.sheen_roughness,
                "sheen_roughness",
                p.sheen_roughness,
            )?;
            p.occlusion_strength = unit(
                None,
                "",
                desc.occlusion_strength,
                "occlusion_strength",
                p.occlusion_strength,
            )?;
            let emission_set = flags.emissive.is_some()
                || desc.emissive.is_some()
                || desc.emissive_strength.is_some();
            if emission_set {
                let e = rgb(
                    flags.emissive,
                    "--emissive",
                    desc.emissive,
                    "emissive",
                    p.emissive.min(Vec3::ONE),
                )?;
                let strength = desc.emissive_strength.unwrap_or(1.0);
                check(
                    strength.is_finite() && strength >= 0.0,
                    &n.key(&k("emissive_strength")),
                    || format!("must be finite and ≥ 0, found {strength}"),
                )?;
                p.emissive = e * strength;
            }
            if let Some(c) = desc.alpha_cutoff {
                check((0.0..=1.0).contains(&c), &n.key(&k("alpha_cutoff")), || {
                    format!("must be in [0, 1], found {c}")
                })?;
                p.alpha_mode = super::AlphaMode::Mask { cutoff: c };
            }
            if let Some(s) = desc.normal_scale {
                check(s.is_finite(), &n.key(&k("normal_scale")), || {
                    format!("must be finite, found {s}")
                })?;
                p.normal_scale = s;
            }
            mesh.material = Material::Pbr(p);
        }
    }

    // Textures named by the table.
    let scale = match desc.uv_scale {
        Some(ScalarOr2([su, sv])) => {
            let v = glam::Vec2::new(su, sv);
            check(
                v.is_finite() && su != 0.0 && sv != 0.0,
                &n.key(&k("uv_scale")),
                || format!("must be finite and non-zero, found {v}"),
            )?;
            v
        }
        None => glam::Vec2::ONE,
    };
    use super::texture::{ColorSpace, TexTransform, TextureRef};
    let slots: [(&str, &Option<PathBuf>, ColorSpace); 6] = [
        (
            "base_color_texture",
            &desc.base_color_texture,
            ColorSpace::Srgb,
        ),
        (
            "metallic_roughness_texture",
            &desc.metallic_roughness_texture,
            ColorSpace::Linear,
        ),
        ("normal_texture", &desc.normal_texture, ColorSpace::Linear),
        (
            "occlusion_texture",
            &desc.occlusion_texture,
            ColorSpace::Linear,
        ),
        ("emissive_texture", &desc.emissive_texture, ColorSpace::Srgb),
        (
            "sheen_color_texture",
            &desc.sheen_color_texture,
            ColorSpace::Srgb,
        ),
    ];
    let referrer = n
        .file
        .map_or_else(|| PathBuf::from("(flags)"), Path::to_path_buf);
    for (name, file, space) in slots {
        let Some(file) = file else { continue };
        let what = n.key(&k(name));
        if mesh.uvs.is_empty() {
            return Err(invalid(
                what,
                format!(
                    "{} has no texture coordinates to read a texture with",
                    mesh.name
                ),
            ));
        }
        let texture = files.load(&referrer, &base_dir.join(file), space, &what)?;
        let r = Some(TextureRef {
            transform: TexTransform {
                scale,
                ..TexTransform::IDENTITY
            },
            ..TextureRef::new(texture)
        });
        match name {
            "base_color_texture" => mesh.textures.base_color = r,
            "metallic_roughness_texture" => mesh.textures.metallic_roughness = r,
            "normal_texture" => mesh.textures.normal = r,
            "occlusion_texture" => mesh.textures.occlusion = r,
            "emissive_texture" => mesh.textures.emissive = r,
            _ => mesh.textures.sheen_color = r,
        }
        if name == "emissive_texture"
            && mesh
                .material
                .as_pbr()
                .is_some_and(|p| p.emissive == Vec3::ZERO)
        {
            if let Material::Pbr(p) = &mut mesh.material {
                p.emissive = Vec3::ONE * desc.emissive_strength.unwrap_or(1.0);
            }
        }
        if name == "sheen_color_texture"
            && mesh
                .material
                .as_pbr()
                .is_some_and(|p| p.sheen_color == Vec3::ZERO)
        {
            if let Material::Pbr(p) = &mut mesh.material {
                p.sheen_color = Vec3::ONE;
            }
        }
    }
    // A normal texture needs tangents (super::tangents), built from set 0 if the file gave
    // none.
    if let Some(t) = &mesh.textures.normal {
        if mesh.tangents.is_empty() {
            let set = if t.texcoord == 1 {
                &mesh.uvs1
            } else {
                &mesh.uvs
            };
            let g = super::tangents::generate(&mesh.positions, &mesh.normals, set, &mesh.indices)
                .map_err(|e| {
                invalid(n.key(&k("normal_texture")), format!("{}: {e}", mesh.name))
            })?;
            mesh.tangents = g.tangents;
        }
    }
    mesh.validate()
        .map_err(|e| invalid(n.key(key), format!("{}: {e}", mesh.name)))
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
    let flags = MaterialFlags::of(o);
    let mut texture_files = super::texture_file::TextureFiles::new();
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
            &mut knot,
            &MaterialDesc::default(),
            &flags,
            &n,
            "knot",
            base_dir,
            &mut texture_files,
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
                apply_material(
                    m,
                    &entry.material,
                    &flags,
                    &n,
                    &format!("{key}.material"),
                    base_dir,
                    &mut texture_files,
                )?;
                m.shadows = o.shadow_role.or(entry.shadows).unwrap_or_default();
            }
            // A sequence whose material gained a normal texture here generates tangents for
            // every frame too.
            if let (Some(seq), Some(m)) = (
                motion.sequences.iter_mut().find(|s| s.mesh == first),
                loaded.first(),
            ) {
                if let Some(t) = &m.textures.normal {
                    if !seq.sequence.has_tangents() {
                        let uvs = if t.texcoord == 1 { &m.uvs1 } else { &m.uvs };
                        std::sync::Arc::make_mut(&mut seq.sequence).set_tangent_uvs(uvs.clone());
                    }
                }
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
        for p in motion.posed(motion.selected, t)? {
            let Some(m) = meshes.get_mut(p.mesh) else {
                continue;
            };
            m.positions = p.positions;
            m.normals = p.normals;
            if let Some(tangents) = p.tangents {
                m.tangents = tangents;
            }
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
    let gd = desc.ground.clone().unwrap_or_default();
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
        let mut ground = if builtin && desc.ground.is_none() {
            default_ground()
        } else {
            ground_plane(bounds, height, size, ground_material())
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
        apply_material(
            &mut ground,
            &gd.material,
            &MaterialFlags::default(),
            &n,
            "ground.material",
            base_dir,
            &mut texture_files,
        )?;
        ground.shadows = o.ground_shadow_role.or(gd.shadows).unwrap_or_default();
        meshes.push(ground);
    }
    apply_parts(
        &desc.parts,
        &mut meshes,
        ground_on,
        &flags,
        o,
        &n,
        base_dir,
        &mut texture_files,
    )?;

    let camera = resolve_camera(&desc.camera, o, &n, sphere)?;
    let mut scene = Scene::new(meshes, camera, env);
    scene.face_size = face_size;
    scene.sources = sources;
    scene.motion = motion;
    Ok((scene, settings))
}

/// Applies the `[[part]]` tables to the built meshes (the ground, last when `ground_on`,
/// takes no material flags, as in its own table).
#[allow(clippy::too_many_arguments)]
fn apply_parts(
    parts: &[PartDesc],
    meshes: &mut [Mesh],
    ground_on: bool,
    flags: &MaterialFlags,
    o: &Overrides,
    n: &Namer,
    base_dir: &Path,
    files: &mut super::texture_file::TextureFiles,
) -> Result<(), SceneError> {
    let count = meshes.len();
    for (k, part) in parts.iter().enumerate() {
        let key = format!("part[{k}]");
        let Some(mesh) = meshes.get_mut(part.index) else {
            return Err(invalid(
                n.key(&format!("{key}.index")),
                format!("{}: the scene has {count} meshes", part.index),
            ));
        };
        if mesh.name != part.name {
            return Err(invalid(
                n.key(&format!("{key}.name")),
                format!(
                    "\"{}\", but mesh {} of the scene is \"{}\" (the scene file was saved for \
                     other mesh files)",
                    part.name, part.index, mesh.name
                ),
            ));
        }
        let m = &part.material;
        let textures = [
            ("base_color_texture", m.base_color_texture.is_some()),
            (
                "metallic_roughness_texture",
                m.metallic_roughness_texture.is_some(),
            ),
            ("normal_texture", m.normal_texture.is_some()),
            ("occlusion_texture", m.occlusion_texture.is_some()),
            ("emissive_texture", m.emissive_texture.is_some()),
            ("sheen_color_texture", m.sheen_color_texture.is_some()),
            ("uv_scale", m.uv_scale.is_some()),
        ];
        if let Some((name, _)) = textures.iter().find(|(_, set)| *set) {
            return Err(invalid(
                n.key(&format!("{key}.material.{name}")),
                "textures belong to the [[mesh]] entry's own material table",
            ));
        }
        let is_ground = ground_on && part.index + 1 == count;
        let none = MaterialFlags::default();
        let f = if is_ground { &none } else { flags };
        // A part's colour keeps the entry's textures (a `kd` there drops a base-colour
        // texture, a flat colour being asked for; a part only sets the factors).
        let textures = mesh.textures.clone();
        apply_material(mesh, m, f, n, &format!("{key}.material"), base_dir, files)?;
        mesh.textures = textures;
        let role = if is_ground {
            o.ground_shadow_role
        } else {
            o.shadow_role
        };
        if let Some(r) = role.or(part.shadows) {
            mesh.shadows = r;
        }
    }
    Ok(())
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
    let (mut scene, settings) = match scene_file {
        Some(path) => load_scene(path, overrides)?,
        None => build_scene(SceneDesc::default(), Path::new("."), overrides)?,
    };
    scene.origin = Some(super::save::SceneOrigin {
        file: scene_file.map(Path::to_path_buf),
        overrides: overrides.clone(),
    });
    Ok((scene, settings))
}
