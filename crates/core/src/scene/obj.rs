//! Wavefront OBJ through `tobj`: polygons triangulated (fan), one index per vertex (a vertex
//! is a distinct position/normal/texture-coordinate triple, so files whose normal indices
//! differ from their position indices — like DiffAvatar's poncho.obj — load correctly).
//!
//! Materials: the `mtllib` libraries are read ([`super::mtl`], each confined to the OBJ's
//! folder with [`crate::input::confined`] and read within a budget), and the faces of each
//! material the file uses (`usemtl`) become one [`Mesh`] of glTF's model ([`super::mtl`]'s
//! mapping), named `file.obj (material)`; a file without materials is one mesh named after
//! the file with [`Material::default`], the paper's Phong grey, which the scene file or flags
//! then set. A library that does not exist is a warning (exporters name libraries they do
//! not ship: every DiffAvatar garment does) and its materials the default; one outside the
//! folder, unreadable or invalid is an error naming it. Per-vertex colours are reported as
//! unsupported. Texture coordinates are flipped to v down the image (`v' = 1 − v`, glTF's
//! convention; OBJ's v points up), and MTL texture options follow.

use super::geometry::{finish_mesh, RawMesh};
use super::load::LoadReport;
use super::{Material, Mesh, SceneError};
use crate::input::{read_bounded, MAX_INPUT_BYTES};
use glam::{Mat4, Vec2, Vec3};
use std::cell::RefCell;
use std::path::Path;

/// Checks every element index of an OBJ file (faces `f`, and the lines `l` and points `p`,
/// whose indices `tobj` resolves the same way) before `tobj` uses it: `tobj` turns an index of 0,
/// or a relative (negative) index past the start, into a huge `usize` and multiplies it
/// unchecked for texture coordinates and normals (an overflow panic in debug builds, a
/// wrapped index otherwise). An index must lie in `1..=total` (the file's count of `v`, `vt`
/// or `vn`) or, relative, in `-so_far..=-1` (the count before the face). Tokens that do not
/// parse are left to `tobj`, which refuses them. Allocates nothing.
fn check_face_indices(bytes: &[u8]) -> Result<(), String> {
    let kinds = ["v", "vt", "vn"];
    let mut total = [0i64; 3];
    for line in bytes.split(|&b| b == b'\n') {
        let first = line
            .split(|b| b.is_ascii_whitespace())
            .find(|w| !w.is_empty());
        if let Some(k) = kinds.iter().position(|k| first == Some(k.as_bytes())) {
            total[k] += 1;
        }
    }
    let mut so_far = [0i64; 3];
    for (n, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let Ok(text) = std::str::from_utf8(line) else {
            continue;
        };
        let mut words = text.split_whitespace();
        let Some(first) = words.next() else { continue };
        if let Some(k) = kinds.iter().position(|k| *k == first) {
            so_far[k] += 1;
            continue;
        }
        if !matches!(first, "f" | "l" | "p") {
            continue;
        }
        for token in words {
            for (k, part) in token.split('/').take(3).enumerate() {
                let Ok(i) = part.parse::<i64>() else { continue };
                if !((1..=total[k]).contains(&i) || (-so_far[k]..=-1).contains(&i)) {
                    return Err(format!(
                        "line {}: index {token} (in a `{first}` statement) refers to {} {i}, but the \
                         file has {} ({} before this line)",
                        n + 1,
                        kinds[k],
                        total[k],
                        so_far[k]
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Loads the OBJ file at `path` (see the module docs): one mesh per material.
pub fn load_obj(
    path: &Path,
    world_from_object: Mat4,
    report: &mut LoadReport,
) -> Result<Vec<Mesh>, SceneError> {
    let mut meshes = Vec::new();
    for raw in read_obj_parts(path, report, true)? {
        meshes.extend(finish_mesh(raw, world_from_object, path, report)?);
    }
    Ok(meshes)
}

/// The OBJ file at `path` as it holds it, before validation, as one mesh (a frame of a
/// sequence is checked against the first frame's topology on this): every object and group
/// merged, with the first one's material (others are reported).
pub fn read_obj(path: &Path, report: &mut LoadReport) -> Result<RawMesh, SceneError> {
    let mut parts = read_obj_parts(path, report, false)?;
    Ok(if parts.is_empty() {
        RawMesh::default()
    } else {
        parts.swap_remove(0)
    })
}

/// Most bytes of one MTL file (text of a few kilobytes; 16 MiB bounds what a wrong name
/// makes us read).
const MAX_MTL_BYTES: u64 = 16 << 20;

/// What the `mtllib` loader collected for [`read_obj_parts`].
#[derive(Default)]
struct Libraries {
    /// Every material of every library read, in tobj's order.
    materials: Vec<super::mtl::MtlMaterial>,
    /// The file each material came from.
    sources: Vec<std::path::PathBuf>,
    /// Libraries named but absent.
    missing: Vec<String>,
    /// The first error (a library outside the folder, unreadable or invalid).
    error: Option<SceneError>,
    /// Statements the libraries hold that are not read, with their counts.
    unsupported: std::collections::BTreeMap<String, usize>,
}

/// The OBJ file at `path` as meshes before validation: with `split`, one per material that
/// its faces use (module docs), else all in one.
pub fn read_obj_parts(
    path: &Path,
    report: &mut LoadReport,
    split: bool,
) -> Result<Vec<RawMesh>, SceneError> {
    let bytes = read_bounded(path, MAX_INPUT_BYTES)?;
    check_face_indices(&bytes).map_err(|message| SceneError::Obj {
        path: path.to_path_buf(),
        message,
    })?;
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    // tobj asks for each `mtllib`: read here, confined to the OBJ's folder and within
    // budget; tobj gets the names only (its material ids index `libs.materials`).
    let libs = RefCell::new(Libraries::default());
    let format = report.format;
    let load_library = |lib: &Path| -> tobj::MTLLoadResult {
        let mut l = libs.borrow_mut();
        if l.error.is_some() {
            return Err(tobj::LoadError::OpenFileFailed);
        }
        let name = lib.to_string_lossy().into_owned();
        let file = match crate::input::confined(&dir, &name) {
            Ok(f) => f,
            Err(source) => {
                l.error = Some(SceneError::Confined {
                    path: path.to_path_buf(),
                    what: format!("material library (mtllib) {name:?}"),
                    source,
                });
                return Err(tobj::LoadError::OpenFileFailed);
            }
        };
        if !file.exists() {
            l.missing.push(name);
            return Err(tobj::LoadError::OpenFileFailed);
        }
        let text = match read_bounded(&file, MAX_MTL_BYTES) {
            Ok(b) => String::from_utf8_lossy(&b).into_owned(),
            Err(e) => {
                l.error = Some(e.into());
                return Err(tobj::LoadError::OpenFileFailed);
            }
        };
        let mut lib_report = LoadReport::new(&file, format);
        match super::mtl::parse_mtl(&text, &file, &mut lib_report) {
            Ok(materials) => {
                let mut map = std::collections::HashMap::new();
                let mut names = Vec::new();
                for (i, m) in materials.into_iter().enumerate() {
                    map.insert(m.name.clone(), i);
                    names.push(tobj::Material {
                        name: m.name.clone(),
                        ..tobj::Material::default()
                    });
                    l.materials.push(m);
                    l.sources.push(file.clone());
                }
                for (k, c) in lib_report.unsupported {
                    *l.unsupported.entry(k).or_insert(0) += c;
                }
                Ok((names, map))
            }
            Err(e) => {
                l.error = Some(e);
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let parsed = tobj::load_obj_buf(&mut bytes.as_slice(), &options, load_library);
    let libs = libs.into_inner();
    if let Some(e) = libs.error {
        return Err(e);
    }
    let (models, _) = parsed.map_err(|e| SceneError::Obj {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    for (k, c) in &libs.unsupported {
        report.unsupported(k, *c, "ignored (no use in the glTF model)");
    }
    if !libs.missing.is_empty() {
        report.unsupported(
            "missing OBJ material library (mtllib)",
            libs.missing.len(),
            &format!(
                "{} not found beside {}: the default material (exporters name libraries they \
                 do not ship; the scene file or flags set the material)",
                libs.missing.join(", "),
                path.display()
            ),
        );
    }

    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    // Groups of models by material (one group when not splitting).
    let mut groups: Vec<(Option<usize>, Vec<&tobj::Model>)> = Vec::new();
    for model in &models {
        let id = model.mesh.material_id.filter(|&i| i < libs.materials.len());
        let key = if split {
            id
        } else {
            groups.first().map_or(id, |g| g.0)
        };
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => g.1.push(model),
            None => groups.push((key, vec![model])),
        }
        if !split && id != key {
            report.unsupported(
                "OBJ materials after the first in a one-mesh file (a sequence frame)",
                1,
                &format!("{file_name}: drawn with the first material"),
            );
        }
    }
    if groups.is_empty() {
        groups.push((None, Vec::new()));
    }
    let several = groups.len() > 1;
    let mut textures = super::texture_file::TextureFiles::new();
    let mut out = Vec::new();
    for (id, models) in groups {
        let (material, mtextures, material_name) =
            match id.and_then(|i| Some((libs.materials.get(i)?, libs.sources.get(i)?))) {
                Some((m, source)) => {
                    let mtl_dir = match source.parent() {
                        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                        _ => std::path::PathBuf::from("."),
                    };
                    let mut files = super::mtl::MapFiles {
                        mtl: source,
                        dir: &mtl_dir,
                        files: &mut textures,
                    };
                    let (mat, t) = super::mtl::to_pbr(m, &mut files, report)?;
                    (mat, t, Some(m.name.clone()))
                }
                None => (Material::default(), Default::default(), None),
            };
        let name = match (&material_name, several) {
            (Some(m), true) => format!("{file_name} ({m})"),
            (None, true) => format!("{file_name} (no material)"),
            _ => file_name.clone(),
        };
        let mut raw = RawMesh {
            name,
            material,
            textures: mtextures,
            material_name,
            ..RawMesh::default()
        };
        append_models(&mut raw, &models, report);
        out.push(raw);
    }
    Ok(out)
}

/// `models` appended to `raw` (positions, normals and texture coordinates where every model
/// has them, triangles).
fn append_models(raw: &mut RawMesh, models: &[&tobj::Model], report: &mut LoadReport) {
    let (mut normals, mut uvs) = (Vec::new(), Vec::new());
    let (mut all_normals, mut all_uvs) = (true, true);
    let mut coloured = 0;
    for model in models {
        let m = &model.mesh;
        let base = raw.positions.len() as i64;
        let count = m.positions.len() / 3;
        raw.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        if m.normals.len() == 3 * count {
            normals.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|n| Vec3::new(n[0], n[1], n[2])),
            );
        } else {
            all_normals = false;
        }
        if m.texcoords.len() == 2 * count {
            uvs.extend(
                m.texcoords
                    .chunks_exact(2)
                    .map(|t| Vec2::new(t[0], 1.0 - t[1])),
            );
        } else {
            all_uvs = false;
        }
        if !m.vertex_color.is_empty() {
            coloured += 1;
        }
        raw.triangles.extend(
            m.indices
                .chunks_exact(3)
                .map(|t| [base + t[0] as i64, base + t[1] as i64, base + t[2] as i64]),
        );
    }
    report.unsupported(
        "OBJ vertex colours",
        coloured,
        "ignored; the colour comes from the material",
    );
    let any_normals = !normals.is_empty();
    if all_normals && any_normals {
        raw.normals = Some(normals);
    } else if any_normals {
        report.unsupported(
            "OBJ normals on only some objects",
            1,
            "all normals computed from the triangles",
        );
    }
    if all_uvs && !uvs.is_empty() {
        raw.uvs = Some(uvs);
    }
}
