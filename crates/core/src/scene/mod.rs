//! Scenes: triangle meshes with materials in world space, a camera, the environment, and the
//! render settings shared by `pemlight render` and `pemlight reference`.
//!
//! The types here are the contract between the loaders (OBJ, PLY, glTF, scene files), the
//! real-time renderer and the CPU reference renderer: both renderers read the same `Scene`,
//! so that their images line up pixel for pixel.

pub mod camera;
pub mod error;
pub mod file;
pub mod geometry;
pub mod gltf_anim;
pub mod gltf_file;
pub mod load;
pub mod motion;
pub mod obj;
pub mod ply;
pub mod procedural;
pub mod sequence;
pub mod settings;

#[cfg(test)]
mod anim_tests;
#[cfg(test)]
mod tests;

pub use camera::auto_camera;
pub use error::SceneError;
pub use file::{build_scene, load_scene, resolve_scene, Overrides, SceneDesc};
pub use load::{load_mesh_file, LoadReport};
pub use motion::{AnimationInfo, MeshUpdate, Motion};
pub use procedural::default_scene;
pub use settings::RenderSettings;

use glam::Vec3;
use std::path::PathBuf;

/// The material of docs/design.md's shading model:
/// `L_o = kd·∫L V (n·ω)/π dω + ks·∫L V K_s(r, ω) dω`, `K_s = (s+1)/(2π)·max(0, r·ω)^s`,
/// `s = 1/(1 − g)`; `g = 1` is a perfect mirror.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Material {
    /// Diffuse albedo, linear RGB in [0, 1].
    pub kd: Vec3,
    /// Glossy weight, linear RGB in [0, 1].
    pub ks: Vec3,
    /// Glossiness g ∈ [0, 1]; 1 means a perfect mirror.
    pub gloss: f32,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            kd: Vec3::splat(0.5),
            ks: Vec3::splat(0.0),
            gloss: 0.0,
        }
    }
}

impl Material {
    /// The glossy lobe of this material ([`crate::model::Lobe::from_gloss`]).
    pub fn lobe(&self) -> crate::model::Lobe {
        crate::model::Lobe::from_gloss(self.gloss)
    }

    /// Phong exponent `s = 1/(1 − g)` of [`Material::lobe`]; `f32::INFINITY` for the mirror.
    pub fn phong_exponent(&self) -> f32 {
        self.lobe().exponent() as f32
    }

    /// The rules every renderer applies to a material before drawing it (the GPU renderer
    /// when it is built and in `set_materials`, the reference renderer when it is built):
    /// `kd` and `ks` finite and non-negative in every channel, `g` in [0, 1]. `Err` is the
    /// reason, naming the field and its value. (Scene files and flags are held to the
    /// stricter [0, 1] per channel where they are read, naming the flag or key.)
    pub fn validate(&self) -> Result<(), String> {
        if !(self.kd.is_finite() && self.kd.min_element() >= 0.0) {
            return Err(format!("kd {} must be finite and non-negative", self.kd));
        }
        if !(self.ks.is_finite() && self.ks.min_element() >= 0.0) {
            return Err(format!("ks {} must be finite and non-negative", self.ks));
        }
        if !(0.0..=1.0).contains(&self.gloss) {
            return Err(format!("gloss {} must lie in [0, 1]", self.gloss));
        }
        Ok(())
    }
}

/// A triangle mesh in world space (its transform already applied).
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Where it came from, for messages.
    pub name: String,
    /// World-space vertex positions (metres).
    pub positions: Vec<Vec3>,
    /// Unit shading normals, one per vertex.
    pub normals: Vec<Vec3>,
    /// Counter-clockwise triangles as vertex indices.
    pub indices: Vec<[u32; 3]>,
    /// Texture coordinates, one per vertex, or empty when the mesh has none.
    pub uvs: Vec<glam::Vec2>,
    /// One material for the whole mesh.
    pub material: Material,
    /// Optional base-colour texture (linear RGB), multiplied onto `material.kd` at `uvs`.
    pub kd_texture: Option<std::sync::Arc<crate::image_io::RgbImage>>,
    /// Whether it casts shadows, receives them, or both (the default).
    pub shadows: ShadowRole,
}

impl Mesh {
    /// The rules every renderer applies to a mesh before drawing it: one normal per vertex,
    /// one texture coordinate per vertex where there are any, finite positions and normals,
    /// every index naming a vertex, a kd texture whose texel count matches its size, and a
    /// valid [`Material`]. `Err` is the reason, naming the first offending element. (A mesh
    /// without triangles is valid: it draws nothing.)
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        if self.normals.len() != n {
            return Err(format!(
                "{} normals for {n} vertices (one normal per vertex expected)",
                self.normals.len()
            ));
        }
        if !self.uvs.is_empty() && self.uvs.len() != n {
            return Err(format!(
                "{} texture coordinates for {n} vertices",
                self.uvs.len()
            ));
        }
        check_finite(&self.positions, "position of vertex")?;
        check_finite(&self.normals, "normal of vertex")?;
        if let Some((t, tri)) = self
            .indices
            .iter()
            .enumerate()
            .find(|(_, tri)| tri.iter().any(|&i| i as usize >= n))
        {
            return Err(format!(
                "triangle {t} uses vertex {tri:?}, but there are only {n} vertices"
            ));
        }
        if let Some(t) = &self.kd_texture {
            if t.width == 0 || t.height == 0 || t.data.len() != t.width * t.height {
                return Err(format!(
                    "kd texture of {}×{} has {} texels",
                    t.width,
                    t.height,
                    t.data.len()
                ));
            }
        }
        self.material.validate()
    }
}

/// Checks that every value is finite; `Err` names the first offender as `"{what} {i} is
/// {value} (not finite)"` (used by [`Mesh::validate`] and by renderers that take new vertex
/// data for a mesh).
pub fn check_finite(values: &[Vec3], what: &str) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("{what} {i} is {} (not finite)", values[i])),
        None => Ok(()),
    }
}

/// Whether a mesh casts shadows, receives them, or both (scene key `shadows`, flags
/// `--shadow-role` and `--ground-shadow-role`; [`crate::shadow_fit`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShadowRole {
    /// Casts and receives.
    #[default]
    Both,
    /// Casts shadows but is lit as if nothing stood in its way.
    Caster,
    /// Receives shadows but casts none (it is left out of the shadow maps).
    Receiver,
}

impl ShadowRole {
    /// Every role, in the order `--help` lists them.
    pub const ALL: [ShadowRole; 3] = [ShadowRole::Both, ShadowRole::Caster, ShadowRole::Receiver];

    /// Whether a mesh of this role is drawn into the shadow maps.
    pub fn casts(self) -> bool {
        self != ShadowRole::Receiver
    }

    /// Whether a mesh of this role is shaded with the shadow maps' visibility.
    pub fn receives(self) -> bool {
        self != ShadowRole::Caster
    }

    /// The name scene files and flags use.
    pub fn name(self) -> &'static str {
        match self {
            ShadowRole::Both => "both",
            ShadowRole::Caster => "caster",
            ShadowRole::Receiver => "receiver",
        }
    }
}

impl std::str::FromStr for ShadowRole {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        ShadowRole::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| format!("expected both, caster or receiver, found '{s}'"))
    }
}

/// Bilinear sample of a linear texture at `uv` with repeat wrapping; texel centres at
/// `(i + 0.5)/W`. The GPU samples the same way (`AddressMode::Repeat`, linear filter).
pub fn sample_texture_bilinear(tex: &crate::image_io::RgbImage, uv: glam::Vec2) -> Vec3 {
    let (w, h) = (tex.width as f32, tex.height as f32);
    let fx = uv.x * w - 0.5;
    let fy = uv.y * h - 0.5;
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let wrap = |i: f32, n: usize| (i as i64).rem_euclid(n as i64) as usize;
    let (xa, xb) = (wrap(x0, tex.width), wrap(x0 + 1.0, tex.width));
    let (ya, yb) = (wrap(y0, tex.height), wrap(y0 + 1.0, tex.height));
    let top = tex.get(xa, ya).lerp(tex.get(xb, ya), tx);
    let bottom = tex.get(xa, yb).lerp(tex.get(xb, yb), tx);
    top.lerp(bottom, ty)
}

/// The shading normal of a two-sided surface seen along `v` (unit, from the surface towards
/// the eye): the unit interpolated normal `ns` turned to the side of the triangle that the
/// viewer sees — decided by the geometric normal `ng` (any length, either winding), not by
/// `ns·v` — and, where it still faces away from the viewer, tilted into the plane
/// perpendicular to `v` (so `n·v = 0`).
///
/// Why the triangle decides: at a silhouette the camera sees the front of a triangle whose
/// vertex normals come partly from the far side of the curve, so the interpolated normal can
/// face away (`ns·v < 0`) although the surface faces the camera. Flipping such a normal turns
/// it into the surface: the pixel is lit as if it faced the other way (a dark speck on a lit
/// silhouette). Keeping its side and removing only the part that faces away keeps it pointing
/// out of the surface, at grazing incidence. Where `ns` is zero or antiparallel to `v` the
/// geometric normal stands in.
pub fn two_sided_normal(ns: Vec3, ng: Vec3, v: Vec3) -> Vec3 {
    let ng = if ng.dot(v) < 0.0 { -ng } else { ng };
    let n = if ns.dot(ng) < 0.0 { -ns } else { ns };
    let nv = n.dot(v);
    if nv >= 0.0 {
        return n;
    }
    let t = n - nv * v;
    let len = t.length();
    if len > 1e-6 {
        t / len
    } else {
        ng.normalize_or_zero()
    }
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    /// The empty box (min = +∞, max = −∞), the identity of [`Aabb::union`].
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Grows the box to hold `p`.
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// The smallest box holding both.
    pub fn union(self, o: Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Whether no point was added.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }

    pub fn centre(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }
}

impl Mesh {
    /// A mesh without texture coordinates or texture. Build meshes through this (or set the
    /// optional fields afterwards) so that fields added later keep their defaults.
    pub fn new(
        name: impl Into<String>,
        positions: Vec<Vec3>,
        normals: Vec<Vec3>,
        indices: Vec<[u32; 3]>,
        material: Material,
    ) -> Mesh {
        Mesh {
            name: name.into(),
            positions,
            normals,
            indices,
            uvs: Vec::new(),
            material,
            kd_texture: None,
            shadows: ShadowRole::Both,
        }
    }

    /// Diffuse albedo at barycentric coordinates `(b1, b2)` of triangle `tri` (the point is
    /// `(1 − b1 − b2)·p0 + b1·p1 + b2·p2`): `kd` times the texture, sampled bilinearly with
    /// repeat wrapping at the interpolated texture coordinate (v down the image, as glTF).
    pub fn kd_at(&self, tri: usize, b1: f32, b2: f32) -> Vec3 {
        let kd = self.material.kd;
        let (Some(tex), false) = (&self.kd_texture, self.uvs.is_empty()) else {
            return kd;
        };
        let [i0, i1, i2] = self.indices[tri];
        let uv = self.uvs[i0 as usize] * (1.0 - b1 - b2)
            + self.uvs[i1 as usize] * b1
            + self.uvs[i2 as usize] * b2;
        kd * sample_texture_bilinear(tex, uv)
    }

    /// Bounds of the positions.
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        for &p in &self.positions {
            b.grow(p);
        }
        b
    }
}

/// A pinhole camera: look-at, vertical field of view, image size (docs/design.md "Camera").
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    pub origin: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// Orthonormal camera basis `(right, up, forward)`; +X of the camera is the image's right.
    pub fn basis(&self) -> (Vec3, Vec3, Vec3) {
        let forward = (self.target - self.origin).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        (right, up, forward)
    }

    /// The primary ray through image position `(px, py)` in pixels from the top-left corner;
    /// pixel `(i, j)` is shaded along `ray(i + 0.5, j + 0.5)`. Returns (origin, unit direction).
    pub fn ray(&self, px: f32, py: f32) -> (Vec3, Vec3) {
        let (right, up, forward) = self.basis();
        let t = (0.5 * self.fov_y_deg.to_radians()).tan();
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * px / self.width as f32 - 1.0) * t * aspect;
        let sy = (1.0 - 2.0 * py / self.height as f32) * t;
        (self.origin, (forward + sx * right + sy * up).normalize())
    }

    /// `view_from_world` as a right-handed look-at matrix (camera looks along −Z).
    pub fn view_from_world(&self) -> glam::Mat4 {
        glam::Mat4::look_at_rh(self.origin, self.target, self.up)
    }

    /// `clip_from_view` for wgpu's depth range [0, 1], with the given near and far planes.
    pub fn clip_from_view(&self, near: f32, far: f32) -> glam::Mat4 {
        glam::Mat4::perspective_rh(
            self.fov_y_deg.to_radians(),
            self.width as f32 / self.height as f32,
            near,
            far,
        )
    }
}

/// Where the environment comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvSource {
    /// The built-in procedural environment (`--env default`).
    Default,
    /// A file: `.hdr`, `.exr`, or a folder of six faces.
    File(PathBuf),
    /// A constant radiance everywhere (white furnace tests).
    Constant(Vec3),
}

impl std::fmt::Display for EnvSource {
    /// What messages call it: the file's path, `default (built in)` or `constant R,G,B`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EnvSource::Default => write!(f, "default (built in)"),
            EnvSource::File(p) => write!(f, "{}", p.display()),
            EnvSource::Constant(c) => write!(f, "constant {},{},{}", c.x, c.y, c.z),
        }
    }
}

/// The environment and how it is placed.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvSpec {
    pub source: EnvSource,
    /// Rotation about +Y in degrees.
    pub rotate_deg: f32,
    /// Radiance scale.
    pub scale: f32,
}

impl Default for EnvSpec {
    fn default() -> Self {
        EnvSpec {
            source: EnvSource::Default,
            rotate_deg: 0.0,
            scale: 1.0,
        }
    }
}

/// Everything both renderers need to make the same picture. Loaders build it from files and
/// flags; the ground plane, when asked for, is one more mesh in `meshes`.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// World-space meshes, each with its material.
    pub meshes: Vec<Mesh>,
    pub camera: Camera,
    pub env: EnvSpec,
    /// Cube-map face size the environment is resampled to (power of two).
    pub face_size: usize,
    /// What loading each mesh file did (skipped, repaired, unsupported), in load order;
    /// empty for scenes built in code.
    pub sources: Vec<load::LoadReport>,
    /// What moves: rigs, skinned and morphed meshes, sequences, the animations
    /// ([`motion`]); empty for a static scene.
    pub motion: Motion,
}

impl Scene {
    /// A scene from its parts, with the default face size of 256. Other fields that later
    /// issues add take their defaults here, so code that builds scenes keeps compiling.
    pub fn new(meshes: Vec<Mesh>, camera: Camera, env: EnvSpec) -> Scene {
        Scene {
            meshes,
            camera,
            env,
            face_size: 256,
            sources: Vec::new(),
            motion: Motion::default(),
        }
    }

    /// Bounds of all meshes.
    pub fn bounds(&self) -> Aabb {
        self.meshes
            .iter()
            .fold(Aabb::EMPTY, |b, m| b.union(m.bounds()))
    }

    /// Total triangle count.
    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum()
    }
}
