//! Mesh files → world-space [`Mesh`]es, by extension: `.obj` ([`super::obj`]), `.ply`
//! ([`super::ply`]), `.gltf` / `.glb` ([`super::gltf_file`]). Each load returns a
//! [`LoadReport`] of what the file held and what the loader did with it (skipped, repaired,
//! unsupported), every entry of which was also logged with `tracing::warn!`.

use super::{Mesh, SceneError};
use glam::Mat4;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Mesh file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Wavefront OBJ.
    Obj,
    /// Stanford PLY, ASCII or binary.
    Ply,
    /// glTF 2.0 JSON (`.gltf`) with external or embedded (base64) buffers.
    Gltf,
    /// Binary glTF 2.0 (`.glb`).
    Glb,
}

impl MeshFormat {
    /// The format of `path` by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<MeshFormat, SceneError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "obj" => Ok(MeshFormat::Obj),
            "ply" => Ok(MeshFormat::Ply),
            "gltf" => Ok(MeshFormat::Gltf),
            "glb" => Ok(MeshFormat::Glb),
            _ => Err(SceneError::UnknownFormat {
                path: path.to_path_buf(),
                extension: ext,
            }),
        }
    }
}

/// What loading one mesh file did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LoadReport {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: MeshFormat,
    /// Meshes produced (one per OBJ/PLY file; one per glTF primitive instance).
    pub meshes: usize,
    /// Vertices in all produced meshes.
    pub vertices: usize,
    /// Triangles kept.
    pub triangles: usize,
    /// Triangles skipped as degenerate (repeated index or zero area).
    pub degenerate_skipped: usize,
    /// Vertices dropped because no kept triangle uses them.
    pub unused_vertices_removed: usize,
    /// Vertices whose normal came from the file.
    pub normals_from_file: usize,
    /// Vertices of meshes without normals in the file: angle-weighted normals computed.
    pub normals_computed: usize,
    /// File normals that were zero-length or non-finite and were recomputed.
    pub normals_repaired: usize,
    /// Meshes with at least one texture.
    pub textured_meshes: usize,
    /// Vertices whose tangent came from the file (`TANGENT`).
    pub tangents_from_file: usize,
    /// Vertices whose tangent was generated (MikkTSpace) for a normal texture.
    pub tangents_generated: usize,
    /// Skinned vertices whose four joint weights did not sum to 1 (within 2⁻⁸) and were
    /// divided by their sum.
    pub weights_normalised: usize,
    /// Features of the file the loader does not support, by name, with how often each
    /// occurred; every one was warned about when it was met.
    pub unsupported: BTreeMap<String, usize>,
}

impl LoadReport {
    /// An empty report for `path`.
    pub fn new(path: &Path, format: MeshFormat) -> LoadReport {
        LoadReport {
            path: path.to_path_buf(),
            format,
            meshes: 0,
            vertices: 0,
            triangles: 0,
            degenerate_skipped: 0,
            unused_vertices_removed: 0,
            normals_from_file: 0,
            normals_computed: 0,
            normals_repaired: 0,
            textured_meshes: 0,
            tangents_from_file: 0,
            tangents_generated: 0,
            weights_normalised: 0,
            unsupported: BTreeMap::new(),
        }
    }

    /// Records an unsupported feature `feature` (a short name such as `"skins"`), `count`
    /// occurrences, with a `tracing::warn!` that names it and says what was done instead.
    pub fn unsupported(&mut self, feature: &str, count: usize, consequence: &str) {
        if count == 0 {
            return;
        }
        tracing::warn!(
            file = %self.path.display(),
            feature,
            count,
            "unsupported: {feature} ({count}×): {consequence}"
        );
        *self.unsupported.entry(feature.to_string()).or_insert(0) += count;
    }

    /// Occurrences of unsupported feature `feature` (0 when none).
    pub fn unsupported_count(&self, feature: &str) -> usize {
        self.unsupported.get(feature).copied().unwrap_or(0)
    }
}

/// Loads every mesh of the file at `path`, moved to world space by `world_from_object`
/// (applied after the file's own node transforms, for glTF), validated and with normals
/// (see [`super::geometry`]). Errors name the file; a file without any non-degenerate
/// triangle is [`SceneError::NoTriangles`].
pub fn load_mesh_file(
    path: &Path,
    world_from_object: Mat4,
) -> Result<(Vec<Mesh>, LoadReport), SceneError> {
    let (meshes, report, _) = load_mesh_motion(path, world_from_object)?;
    Ok((meshes, report))
}

/// [`load_mesh_file`], also returning what moves a glTF file's meshes (skins, morph
/// targets, animations: [`super::motion::FileMotion`]); skinned and morphed meshes come in
/// their rest pose.
pub fn load_mesh_motion(
    path: &Path,
    world_from_object: Mat4,
) -> Result<(Vec<Mesh>, LoadReport, Option<super::motion::FileMotion>), SceneError> {
    let format = MeshFormat::from_path(path)?;
    let mut report = LoadReport::new(path, format);
    let (meshes, motion) = match format {
        MeshFormat::Obj => (
            super::obj::load_obj(path, world_from_object, &mut report)?,
            None,
        ),
        MeshFormat::Ply => (
            super::ply::load_ply(path, world_from_object, &mut report)?,
            None,
        ),
        MeshFormat::Gltf | MeshFormat::Glb => {
            super::gltf_file::load_gltf_motion(path, world_from_object, &mut report)?
        }
    };
    // A skinned mesh was posed at rest by the loader; a rest pose beyond the range of the
    // normal transform (`crate::anim`, "Range") would have given it zero normals.
    if let Some(m) = &motion {
        let rest = m.rig.pose(None, 0.0);
        for (mesh, d) in &m.deformed {
            d.pose(&rest).check().map_err(|message| SceneError::Gltf {
                path: path.to_path_buf(),
                message: format!("skinned mesh {mesh} in its rest pose: {message}"),
            })?;
        }
    }
    if meshes.is_empty() {
        return Err(SceneError::NoTriangles {
            path: path.to_path_buf(),
            degenerate: report.degenerate_skipped,
        });
    }
    tracing::info!(
        file = %path.display(),
        meshes = report.meshes,
        vertices = report.vertices,
        triangles = report.triangles,
        "loaded mesh file"
    );
    Ok((meshes, report, motion))
}
