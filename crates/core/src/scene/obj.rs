//! Wavefront OBJ through `tobj`: polygons triangulated (fan), one index per vertex (a vertex
//! is a distinct position/normal/texture-coordinate triple, so files whose normal indices
//! differ from their position indices — like DiffAvatar's poncho.obj — load correctly), all
//! objects and groups merged into one [`Mesh`] named after the file.
//!
//! Materials: the mesh gets [`Material::default`]; the scene file or flags set the material.
//! A referenced material library (`mtllib`) and per-vertex colours are reported as
//! unsupported. Texture coordinates are flipped to v down the image (`v' = 1 − v`), the
//! convention of [`Mesh::kd_at`] (OBJ's v points up).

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

/// Loads the OBJ file at `path` (see the module docs).
pub fn load_obj(
    path: &Path,
    world_from_object: Mat4,
    report: &mut LoadReport,
) -> Result<Vec<Mesh>, SceneError> {
    let raw = read_obj(path, report)?;
    Ok(finish_mesh(raw, world_from_object, path, report)?
        .into_iter()
        .collect())
}

/// The OBJ file at `path` as it holds it, before validation (a frame of a sequence is
/// checked against the first frame's topology on this).
pub fn read_obj(path: &Path, report: &mut LoadReport) -> Result<RawMesh, SceneError> {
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
    // tobj asks for each `mtllib`; we only record the names.
    let libraries = RefCell::new(Vec::<String>::new());
    let (models, _materials) = tobj::load_obj_buf(&mut bytes.as_slice(), &options, |lib| {
        libraries.borrow_mut().push(lib.display().to_string());
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| SceneError::Obj {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let libraries = libraries.into_inner();
    if !libraries.is_empty() {
        report.unsupported(
            "OBJ material library (mtllib)",
            libraries.len(),
            &format!(
                "{} not read; the material comes from the scene file or flags",
                libraries.join(", ")
            ),
        );
    }

    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    let mut raw = RawMesh {
        name,
        material: Material::default(),
        ..RawMesh::default()
    };
    let (mut normals, mut uvs) = (Vec::new(), Vec::new());
    let (mut all_normals, mut all_uvs) = (true, true);
    let mut coloured = 0;
    for model in &models {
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
        "ignored; kd comes from the material",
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
    Ok(raw)
}
