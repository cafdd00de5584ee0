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
pub mod gltf_material;
pub mod load;
pub mod material;
pub mod motion;
pub mod mtl;
pub mod obj;
pub mod ply;
pub mod procedural;
pub mod save;
pub mod sequence;
pub mod settings;
pub mod surface;
pub mod tangents;
pub mod test_assets;
pub mod texture;
pub mod texture_file;

#[cfg(test)]
mod anim_tests;
#[cfg(test)]
mod loader_tests;
#[cfg(test)]
mod save_tests;
#[cfg(test)]
mod tests;

pub use camera::auto_camera;
pub use error::SceneError;
pub use file::{build_scene, load_scene, resolve_scene, Overrides, SceneDesc};
pub use load::{load_mesh_file, LoadReport};
pub use material::{AlphaMode, Material, ModelKind, Pbr, Phong};
pub use motion::{AnimationInfo, MeshUpdate, Motion};
pub use procedural::default_scene;
pub use settings::RenderSettings;

use glam::{Vec2, Vec3, Vec4};
use std::path::PathBuf;
use texture::MaterialTextures;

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
    /// Texture coordinates of set 0 (`TEXCOORD_0`), one per vertex, or empty when the mesh
    /// has none.
    pub uvs: Vec<Vec2>,
    /// Texture coordinates of set 1 (`TEXCOORD_1`), one per vertex, or empty.
    pub uvs1: Vec<Vec2>,
    /// Tangents for the normal texture, one per vertex (xyz unit, w = ±1 the handedness of
    /// the bitangent `w · n × t`), or empty: from the file, else generated the MikkTSpace way
    /// where a normal texture needs them.
    pub tangents: Vec<Vec4>,
    /// One material for the whole mesh.
    pub material: Material,
    /// The textures that multiply the material's factors.
    pub textures: MaterialTextures,
    /// Whether it casts shadows, receives them, or both (the default).
    pub shadows: ShadowRole,
}

impl Mesh {
    /// The rules every renderer applies to a mesh before drawing it: one normal per vertex,
    /// one texture coordinate (of each set) and tangent per vertex where there are any,
    /// finite positions, normals, coordinates and tangents, every index naming a vertex,
    /// every texture reading a set the mesh has (and a normal texture its tangents), and a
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
        for (set, uvs) in [(0, &self.uvs), (1, &self.uvs1)] {
            if !uvs.is_empty() && uvs.len() != n {
                return Err(format!(
                    "{} texture coordinates of set {set} for {n} vertices",
                    uvs.len()
                ));
            }
            if let Some(i) = uvs.iter().position(|uv| !uv.is_finite()) {
                return Err(format!(
                    "texture coordinate {i} of set {set} is {} (not finite)",
                    uvs[i]
                ));
            }
        }
        if !self.tangents.is_empty() && self.tangents.len() != n {
            return Err(format!("{} tangents for {n} vertices", self.tangents.len()));
        }
        if let Some(i) = self.tangents.iter().position(|t| !t.is_finite()) {
            return Err(format!("tangent {i} is {} (not finite)", self.tangents[i]));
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
        for (slot, t) in self.textures.iter() {
            let has = match t.texcoord {
                0 => !self.uvs.is_empty(),
                1 => !self.uvs1.is_empty(),
                _ => false,
            };
            if !has && n > 0 {
                return Err(format!(
                    "{slot} reads texture coordinates TEXCOORD_{}, which the mesh does not have",
                    t.texcoord
                ));
            }
        }
        if self.textures.normal.is_some() && self.tangents.is_empty() && n > 0 {
            return Err("normalTexture without tangents".into());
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
            uvs1: Vec::new(),
            tangents: Vec::new(),
            material,
            textures: MaterialTextures::default(),
            shadows: ShadowRole::Both,
        }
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
    /// The scene file and flags it was built from ([`resolve_scene`]; `None` for scenes
    /// built in code), for [`save::describe`].
    pub origin: Option<save::SceneOrigin>,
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
            origin: None,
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
