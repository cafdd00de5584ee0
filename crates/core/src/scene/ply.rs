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
use crate::input::{read_bounded, MAX_INPUT_BYTES};
use glam::{Mat4, Vec2, Vec3};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Encoding, Header, Property, PropertyType, ScalarType};
use std::path::Path;

/// Bytes of one binary sample of `t`.
fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Where the payload starts: after the line `end_header` (`\n` or `\r\n`).
fn payload_start(bytes: &[u8]) -> Option<usize> {
    let key = b"\nend_header";
    let at = bytes.windows(key.len()).position(|w| w == key)? + key.len();
    let rest = &bytes[at..];
    match rest {
        [b'\n', ..] => Some(at + 1),
        [b'\r', b'\n', ..] => Some(at + 2),
        [] => Some(at),
        _ => None,
    }
}

/// Checks what the header declares against the payload actually present, before `ply-rs-bw`
/// allocates anything for it (it reads `count` elements of an element even when each takes
/// no bytes: a property-less element of count 4·10⁹ in a 242-byte file allocated 8.9 GB):
/// an element with instances but no properties is refused; in a binary file every element
/// instance is walked (scalars by size, lists by their stored length), so that a count or a
/// list length the remaining bytes cannot hold is refused where it occurs; in an ASCII file
/// each property of each instance takes at least one byte. Allocates nothing, and each step
/// consumes at least one byte of the file.
fn check_payload(header: &Header, payload: &[u8]) -> Result<(), String> {
    let big_endian = match header.encoding {
        Encoding::Ascii => {
            let mut needed = 0usize;
            for (name, def) in &header.elements {
                if def.count > 0 && def.properties.is_empty() {
                    return Err(format!(
                        "element '{name}' has {} instances but no properties",
                        def.count
                    ));
                }
                needed = needed.saturating_add(def.count.saturating_mul(def.properties.len()));
            }
            if needed > payload.len() {
                return Err(format!(
                    "the header declares at least {needed} values, but the payload has only {} bytes",
                    payload.len()
                ));
            }
            return Ok(());
        }
        Encoding::BinaryBigEndian => true,
        Encoding::BinaryLittleEndian => false,
    };
    let mut pos = 0usize;
    for (name, def) in &header.elements {
        if def.count > 0 && def.properties.is_empty() {
            return Err(format!(
                "element '{name}' has {} instances but no properties",
                def.count
            ));
        }
        let short = |i: usize| {
            format!(
                "the payload ends in element '{name}' {i} of {} (file truncated or counts wrong)",
                def.count
            )
        };
        for i in 0..def.count {
            for prop in def.properties.values() {
                match &prop.data_type {
                    PropertyType::Scalar(t) => pos += scalar_size(t),
                    PropertyType::List(count_type, item) => {
                        let n = scalar_size(count_type);
                        let b = payload.get(pos..pos + n).ok_or_else(|| short(i))?;
                        let mut v = [0u8; 8];
                        if big_endian {
                            v[8 - n..].copy_from_slice(b);
                        } else {
                            v[..n].copy_from_slice(b);
                        }
                        let raw = if big_endian {
                            u64::from_be_bytes(v)
                        } else {
                            u64::from_le_bytes(v)
                        };
                        let len = match count_type {
                            ScalarType::Char => raw as u8 as i8 as i64,
                            ScalarType::Short => raw as u16 as i16 as i64,
                            ScalarType::Int => raw as u32 as i32 as i64,
                            ScalarType::UChar | ScalarType::UShort | ScalarType::UInt => {
                                raw as i64
                            }
                            ScalarType::Float | ScalarType::Double => {
                                return Err(format!(
                                    "property '{}' of element '{name}' has a non-integer list length type",
                                    prop.name
                                ))
                            }
                        };
                        let len = usize::try_from(len).map_err(|_| {
                            format!("element '{name}' {i}: negative list length {len}")
                        })?;
                        pos = len
                            .checked_mul(scalar_size(item))
                            .and_then(|b| b.checked_add(pos + n))
                            .ok_or_else(|| short(i))?;
                    }
                }
                if pos > payload.len() {
                    return Err(short(i));
                }
            }
        }
    }
    Ok(())
}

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
    let raw = read_ply(path, report)?;
    Ok(finish_mesh(raw, world_from_object, path, report)?
        .into_iter()
        .collect())
}

/// The PLY file at `path` as it holds it, before validation (a frame of a sequence is
/// checked against the first frame's topology on this).
pub fn read_ply(path: &Path, report: &mut LoadReport) -> Result<RawMesh, SceneError> {
    let err = |message: String| SceneError::Ply {
        path: path.to_path_buf(),
        message,
    };
    let bytes = read_bounded(path, MAX_INPUT_BYTES)?;
    let parser = Parser::<DefaultElement>::new();
    let header = parser
        .read_ply_header(&mut bytes.as_slice())
        .map_err(|e| err(e.to_string()))?;
    let start = payload_start(&bytes).ok_or_else(|| err("no 'end_header' line".into()))?;
    check_payload(&header, &bytes[start..]).map_err(err)?;
    let ply = parser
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
    Ok(raw)
}
