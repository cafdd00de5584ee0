//! Stanford PLY (ASCII, binary little- and big-endian) through `ply-rs-bw`.
//!
//! Read: element `vertex` with `x y z` (any numeric type), optional `nx ny nz`, optional
//! texture coordinates (`u v`, `s t` or `texture_u texture_v`, flipped to v down the image
//! like OBJ's); element `face` with a list `vertex_indices` (or `vertex_index`), polygons
//! fan-triangulated (a face of fewer than 3 vertices counts as degenerate). Vertex colours
//! and elements other than `vertex` and `face` are reported as unsupported; other vertex
//! properties (scanner `confidence`, `intensity`, …) carry no appearance and are ignored.
//! The mesh gets [`Material::default`]; the scene file or flags set the material.

use super::geometry::{finish_mesh, RawMesh};
use super::load::LoadReport;
use super::{Material, Mesh, SceneError};
use glam::{Mat4, Vec2, Vec3};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};
use std::path::Path;

/// A scalar property as f64, or `None` for lists.
fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

/// An integer list property as i64 values, or `None` for scalars and float lists.
fn index_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}

/// Loads the PLY file at `path` (see the module docs).
pub fn load_ply(
    path: &Path,
    world_from_object: Mat4,
    report: &mut LoadReport,
) -> Result<Vec<Mesh>, SceneError> {
    let err = |message: String| SceneError::Ply {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(SceneError::io(path))?;
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut bytes.as_slice())
        .map_err(|e| err(e.to_string()))?;

    for (name, def) in &ply.header.elements {
        if name != "vertex" && name != "face" {
            report.unsupported(
                &format!("PLY element '{name}'"),
                def.count,
                "ignored (only vertex and face are read)",
            );
        }
    }
    let vertex_def = ply
        .header
        .elements
        .get("vertex")
        .ok_or_else(|| err("no 'vertex' element".into()))?;
    let has = |p: &str| vertex_def.properties.contains_key(p);
    for c in ["x", "y", "z"] {
        if !has(c) {
            return Err(err(format!("the vertex element has no '{c}' property")));
        }
    }
    let with_normals = has("nx") && has("ny") && has("nz");
    let uv_names = [("u", "v"), ("s", "t"), ("texture_u", "texture_v")]
        .into_iter()
        .find(|(u, v)| has(u) && has(v));
    if has("red") || has("green") || has("blue") {
        report.unsupported(
            "PLY vertex colours",
            vertex_def.count,
            "ignored; kd comes from the material",
        );
    }

    let empty = Vec::new();
    let vertices = ply.payload.get("vertex").unwrap_or(&empty);
    let get = |e: &DefaultElement, key: &str, i: usize| -> Result<f64, SceneError> {
        e.get(key).and_then(scalar).ok_or_else(|| {
            err(format!(
                "vertex {i}: property '{key}' missing or not a scalar"
            ))
        })
    };
    let mut raw = RawMesh {
        name: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string()),
        material: Material::default(),
        ..RawMesh::default()
    };
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    for (i, v) in vertices.iter().enumerate() {
        let p = |k| get(v, k, i).map(|x| x as f32);
        raw.positions.push(Vec3::new(p("x")?, p("y")?, p("z")?));
        if with_normals {
            normals.push(Vec3::new(p("nx")?, p("ny")?, p("nz")?));
        }
        if let Some((u, w)) = uv_names {
            uvs.push(Vec2::new(p(u)?, 1.0 - p(w)?));
        }
    }
    if with_normals {
        raw.normals = Some(normals);
    }
    if uv_names.is_some() {
        raw.uvs = Some(uvs);
    }

    let faces = ply.payload.get("face").unwrap_or(&empty);
    let mut short_faces = 0usize;
    for (f, face) in faces.iter().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"))
            .ok_or_else(|| err(format!("face {f} has no 'vertex_indices' list")))?;
        let idx = index_list(list)
            .ok_or_else(|| err(format!("face {f}: 'vertex_indices' is not an integer list")))?;
        if idx.len() < 3 {
            short_faces += 1;
            continue;
        }
        for k in 1..idx.len() - 1 {
            raw.triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    if short_faces > 0 {
        tracing::warn!(
            file = %path.display(),
            short_faces,
            "skipped faces with fewer than 3 vertices"
        );
        report.degenerate_skipped += short_faces;
    }
    Ok(finish_mesh(raw, world_from_object, path, report)?
        .into_iter()
        .collect())
}
