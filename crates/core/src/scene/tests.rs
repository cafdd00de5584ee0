//! Tests of mesh loading, scene files, automatic framing and the built-in scene. Inputs are
//! written to temporary folders; tests with real data take it from the data folder given by
//! `PEMLIGHT_DATA` (`docs/data.md`) through [`crate::test_data::require`], which records a
//! skip when a file is absent, or fails the test with `PEMLIGHT_REQUIRE_DATA=1`.

use super::camera::{auto_view_direction, narrow_half_fov, AUTO_MARGIN};
use super::file::{parse_rgb_or_scalar, parse_size, CameraOverride};
use super::geometry::srgb_decode;
use super::gltf_file::material_from_metallic_roughness;
use super::load::MeshFormat;
use super::procedural::{default_knot, KNOT_BOUND_RADIUS, KNOT_CENTRE, KNOT_SIDES};
use super::settings::{RenderMode, ShadowFormat, ShadowMode};
use super::*;
use crate::median_cut::SplitMode;
use crate::pem::FilterKind;
use glam::{Mat4, Quat, Vec3};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Position and direction comparisons of values computed in f32 from exact inputs
/// (a few roundings of numbers of order 1): 1e-5 is ~100 ulps, far below any geometric
/// error a wrong transform or normal would make.
const EPS: f32 = 1e-5;

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::File::create(&p)
        .unwrap()
        .write_all(bytes.as_ref())
        .unwrap();
    p
}

fn load(path: &Path) -> (Vec<Mesh>, LoadReport) {
    load_mesh_file(path, Mat4::IDENTITY).unwrap()
}

/// The unit cube [0, 1]³: 8 vertices, 12 counter-clockwise (outward) triangles, 1-based.
const CUBE_OBJ: &str = "\
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 4 3\nf 1 3 2
f 5 6 7\nf 5 7 8
f 1 2 6\nf 1 6 5
f 4 8 7\nf 4 7 3
f 1 5 8\nf 1 8 4
f 2 3 7\nf 2 7 6
";

/// A tetrahedron with outward winding: vertices and 0-based faces.
const TETRA_V: [[f32; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
];
const TETRA_F: [[u32; 3]; 4] = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];

fn tetra_ply_ascii(normals: Option<[[f32; 3]; 4]>) -> String {
    let mut s = String::from("ply\nformat ascii 1.0\ncomment test\nelement vertex 4\n");
    s += "property float x\nproperty float y\nproperty float z\n";
    if normals.is_some() {
        s += "property float nx\nproperty float ny\nproperty float nz\n";
    }
    s += "element face 4\nproperty list uchar int vertex_indices\nend_header\n";
    for (i, v) in TETRA_V.iter().enumerate() {
        s += &format!("{} {} {}", v[0], v[1], v[2]);
        if let Some(n) = normals {
            // An infinite component is written as 1e39, which overflows f32 on reading
            // (the PLY grammar has no word for infinity).
            let w = |x: f32| {
                if x.is_infinite() {
                    "1e39".to_string()
                } else {
                    x.to_string()
                }
            };
            s += &format!(" {} {} {}", w(n[i][0]), w(n[i][1]), w(n[i][2]));
        }
        s += "\n";
    }
    for f in TETRA_F {
        s += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    s
}

fn tetra_ply_binary_le() -> Vec<u8> {
    let header = "ply\nformat binary_little_endian 1.0\nelement vertex 4\n\
        property float x\nproperty float y\nproperty float z\n\
        element face 4\nproperty list uchar int vertex_indices\nend_header\n";
    let mut b = header.as_bytes().to_vec();
    for v in TETRA_V {
        for c in v {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in TETRA_F {
        b.push(3);
        for i in f {
            b.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    b
}

/// Standard base64 (RFC 4648) for data URIs.
fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Binary buffer of the tetrahedron for glTF: positions (48 bytes), u16 indices (24 bytes),
/// texture coordinates (32 bytes).
fn tetra_buffer() -> Vec<u8> {
    let mut b = Vec::new();
    for v in TETRA_V {
        for c in v {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in TETRA_F {
        for i in f {
            b.extend_from_slice(&(i as u16).to_le_bytes());
        }
    }
    for uv in [[0.0f32, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]] {
        for c in uv {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    b
}

/// glTF JSON for the tetrahedron under a parent node (translation) and a child node
/// (scale), with a material; `buffer_uri` is `None` for GLB. `extra` is spliced into the
/// root object (more members, leading comma included).
fn tetra_gltf_json(buffer_uri: Option<&str>, material: &str, extra: &str) -> String {
    let uri = buffer_uri.map_or(String::new(), |u| format!(r#""uri": "{u}","#));
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0]}}],
  "nodes": [
    {{"translation": [1.0, 2.0, 3.0], "children": [1]}},
    {{"scale": [2.0, 2.0, 2.0], "mesh": 0}}
  ],
  "meshes": [{{"name": "tetra", "primitives": [{{
    "attributes": {{"POSITION": 0, "TEXCOORD_0": 2}}, "indices": 1, "material": 0}}]}}],
  "materials": [{material}],
  "buffers": [{{{uri} "byteLength": 104}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 24}},
    {{"buffer": 0, "byteOffset": 72, "byteLength": 32}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 1]}},
    {{"bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR"}},
    {{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}}
  ]{extra}
}}"#
    )
}

/// A GLB container (glTF 2.0 §4.4): 12-byte header, JSON chunk padded with spaces, BIN
/// chunk padded with zeros.
fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// A 2×1 RGB PNG with sRGB bytes (0, 128, 255) and (255, 255, 255), encoded in memory.
fn tiny_png() -> Vec<u8> {
    use image::ImageEncoder;
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(
            &[0, 128, 255, 255, 255, 255],
            2,
            1,
            image::ExtendedColorType::Rgb8,
        )
        .unwrap();
    png
}

// ---------------------------------------------------------------------------------------
// Formats

#[test]
fn obj_cube_gets_outward_angle_weighted_normals() {
    let dir = tempfile::tempdir().unwrap();
    let (meshes, report) = load(&write(dir.path(), "cube.obj", CUBE_OBJ));
    assert_eq!(meshes.len(), 1);
    let m = &meshes[0];
    assert_eq!((m.positions.len(), m.indices.len()), (8, 12));
    assert_eq!(report.format, MeshFormat::Obj);
    assert_eq!((report.normals_computed, report.normals_from_file), (8, 0));
    // At a cube corner each of the three faces meets with a total angle of 90° (one
    // triangle of 90° or two of 45°), so the angle-weighted normal is the corner's
    // diagonal direction from the centre.
    let centre = Vec3::splat(0.5);
    for (p, n) in m.positions.iter().zip(&m.normals) {
        let expected = (*p - centre).normalize();
        assert!((*n - expected).length() < EPS, "{p}: {n} vs {expected}");
    }
}

#[test]
fn obj_sphere_normals_point_outward() {
    // A UV sphere of radius 2 around (1, 2, 3), written without normals.
    let (c, r, rings, segs) = (Vec3::new(1.0, 2.0, 3.0), 2.0f32, 12, 24);
    let mut s = String::new();
    s += &format!("v {} {} {}\n", c.x, c.y + r, c.z);
    for i in 1..rings {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segs {
            let ph = std::f32::consts::TAU * j as f32 / segs as f32;
            let d = Vec3::new(th.sin() * ph.sin(), th.cos(), th.sin() * ph.cos());
            let p = c + r * d;
            s += &format!("v {} {} {}\n", p.x, p.y, p.z);
        }
    }
    s += &format!("v {} {} {}\n", c.x, c.y - r, c.z);
    let ring = |i: usize, j: usize| 2 + (i - 1) * segs + (j % segs); // 1-based
    let bottom = 2 + (rings - 1) * segs;
    for j in 0..segs {
        s += &format!("f 1 {} {}\n", ring(1, j), ring(1, j + 1));
        s += &format!(
            "f {bottom} {} {}\n",
            ring(rings - 1, j + 1),
            ring(rings - 1, j)
        );
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            let (a, b, cc, d) = (
                ring(i, j),
                ring(i + 1, j),
                ring(i + 1, j + 1),
                ring(i, j + 1),
            );
            s += &format!("f {a} {b} {cc}\nf {a} {cc} {d}\n");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let (meshes, _) = load(&write(dir.path(), "sphere.obj", s));
    let m = &meshes[0];
    // Outward = within a facet's angular size (π/12 = 15°) of the radial direction:
    // cos 15° ≈ 0.966; an inward normal would give ≈ −1.
    const MIN_COS: f32 = 0.96;
    for (p, n) in m.positions.iter().zip(&m.normals) {
        let radial = (*p - c).normalize();
        assert!(n.dot(radial) > MIN_COS, "{p}: {n}");
    }
    // And every triangle is counter-clockwise seen from outside.
    for t in &m.indices {
        let [a, b, cc] = t.map(|i| m.positions[i as usize]);
        let centroid = (a + b + cc) / 3.0;
        assert!((b - a).cross(cc - a).dot(centroid - c) > 0.0);
    }
}

#[test]
fn obj_with_normal_indices_unlike_vertex_indices() {
    // As in poncho.obj: `f v//vn` where the normal index differs from the position index.
    let mut s = String::new();
    for v in TETRA_V {
        s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    // Normals listed in reverse vertex order: vertex k uses normal 4 − k.
    let normals = [
        [0.0, 0.0, -1.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    for n in normals.iter().rev() {
        s += &format!("vn {} {} {}\n", n[0], n[1], n[2]);
    }
    s += "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n";
    for f in TETRA_F {
        let v = f.map(|i| i + 1);
        let vn = f.map(|i| 4 - i);
        s += &format!(
            "f {}/{}/{} {}/{}/{} {}/{}/{}\n",
            v[0], v[0], vn[0], v[1], v[1], vn[1], v[2], v[2], vn[2]
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let (meshes, report) = load(&write(dir.path(), "t.obj", s));
    let m = &meshes[0];
    assert_eq!(m.indices.len(), 4);
    assert_eq!(report.normals_from_file, m.positions.len());
    for (p, n) in m.positions.iter().zip(&m.normals) {
        let k = TETRA_V.iter().position(|v| Vec3::from(*v) == *p).unwrap();
        assert!(
            (*n - Vec3::from(normals[k])).length() < EPS,
            "vertex {k}: {n}"
        );
    }
    // Texture coordinates flipped to v down: vt (x, y) → (x, 1 − y); vertex k used vt k.
    let vts = [[0.0, 1.0], [1.0, 1.0], [0.0, 0.0], [1.0, 0.0]];
    for (p, uv) in m.positions.iter().zip(&m.uvs) {
        let k = TETRA_V.iter().position(|v| Vec3::from(*v) == *p).unwrap();
        assert_eq!(uv.to_array(), vts[k]);
    }
}

#[test]
fn ply_ascii_and_binary_give_the_same_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let (a, ra) = load(&write(dir.path(), "a.ply", tetra_ply_ascii(None)));
    let (b, rb) = load(&write(dir.path(), "b.ply", tetra_ply_binary_le()));
    assert_eq!(ra.format, MeshFormat::Ply);
    assert_eq!(a[0].positions, b[0].positions);
    assert_eq!(a[0].indices, b[0].indices);
    assert_eq!(rb.triangles, 4);
    let expected: Vec<Vec3> = TETRA_V.iter().map(|v| Vec3::from(*v)).collect();
    assert_eq!(a[0].positions, expected);
    assert_eq!(a[0].indices, TETRA_F.to_vec());
}

#[test]
fn ply_file_normals_are_normalised_and_bad_ones_repaired() {
    let normals = [
        [0.0, 0.0, -3.0], // valid, not unit
        [0.0, 0.0, 0.0],  // zero-length
        [f32::INFINITY, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let dir = tempfile::tempdir().unwrap();
    let (m, report) = load(&write(dir.path(), "n.ply", tetra_ply_ascii(Some(normals))));
    let m = &m[0];
    assert_eq!(report.normals_repaired, 2);
    assert_eq!(report.normals_from_file, 2);
    assert!((m.normals[0] - Vec3::new(0.0, 0.0, -1.0)).length() < EPS);
    assert!((m.normals[3] - Vec3::Z).length() < EPS);
    let computed = geometry::angle_weighted_normals(&m.positions, &m.indices);
    for k in [1, 2] {
        assert!((m.normals[k] - computed[k]).length() < EPS);
        assert!((m.normals[k].length() - 1.0).abs() < EPS);
    }
}

#[test]
fn gltf_with_embedded_buffer_composes_node_transforms_and_maps_the_material() {
    let material = r#"{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0],
        "metallicFactor": 0.0, "roughnessFactor": 0.5}}"#;
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&tetra_buffer())
    );
    let json = tetra_gltf_json(Some(&uri), material, "");
    let dir = tempfile::tempdir().unwrap();
    let extra = Mat4::from_translation(Vec3::new(0.0, -2.0, 0.0));
    let (meshes, report) = load_mesh_file(&write(dir.path(), "t.gltf", json), extra).unwrap();
    assert_eq!(report.format, MeshFormat::Gltf);
    assert_eq!(meshes.len(), 1);
    let m = &meshes[0];
    // world = extra · translate(1, 2, 3) · scale(2): p ↦ 2p + (1, 0, 3).
    for (p, v) in m.positions.iter().zip(TETRA_V) {
        let expected = 2.0 * Vec3::from(v) + Vec3::new(1.0, 0.0, 3.0);
        assert!((*p - expected).length() < EPS, "{p} vs {expected}");
    }
    assert_eq!(m.indices, TETRA_F.to_vec());
    // glTF materials load as glTF's model (issue 33; the Phong mapping of the paper's model
    // is `metallic_roughness_mapping_end_points` and `model = "phong"`).
    let p = m.material.as_pbr().expect("a glTF material");
    assert_eq!(p.base_color, Vec3::new(0.8, 0.6, 0.4));
    assert_eq!((p.metallic, p.roughness, p.alpha), (0.0, 0.5, 1.0));
    assert_eq!(m.uvs.len(), 4);
    assert!(report.unsupported.is_empty(), "{:?}", report.unsupported);
}

#[test]
fn glb_with_texture_loads_it_linear_and_reports_unsupported_features() {
    let png = tiny_png();
    let mut bin = tetra_buffer();
    let png_offset = bin.len();
    bin.extend_from_slice(&png);
    let material = r#"{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
        "metallicFactor": 1.0, "roughnessFactor": 1.0}, "emissiveFactor": [1, 0, 0]}"#;
    let extra = r#",
  "textures": [{"source": 0}],
  "images": [{"bufferView": 3, "mimeType": "image/png"}],
  "skins": [{"joints": [1]}],
  "extensionsUsed": ["KHR_materials_emissive_strength"]"#;
    let mut json = tetra_gltf_json(None, material, extra);
    // One more buffer view for the PNG, and a second primitive in line mode.
    json = json.replace(
        r#"{"buffer": 0, "byteOffset": 72, "byteLength": 32}"#,
        &format!(
            r#"{{"buffer": 0, "byteOffset": 72, "byteLength": 32}},
    {{"buffer": 0, "byteOffset": {png_offset}, "byteLength": {}}}"#,
            png.len()
        ),
    );
    json = json.replace(
        r#""byteLength": 104}"#,
        &format!(r#""byteLength": {}}}"#, bin.len()),
    );
    json = json.replace(
        r#""indices": 1, "material": 0}]"#,
        r#""indices": 1, "material": 0},
    {"attributes": {"POSITION": 0}, "mode": 1}]"#,
    );
    let dir = tempfile::tempdir().unwrap();
    let (meshes, report) = load(&write(dir.path(), "t.glb", glb(&json, &bin)));
    assert_eq!(report.format, MeshFormat::Glb);
    assert_eq!(meshes.len(), 1, "the line primitive is skipped");
    let m = &meshes[0];
    let tex = &m
        .textures
        .base_color
        .as_ref()
        .expect("texture loaded")
        .texture;
    assert_eq!(tex.size(), (2, 1));
    // sRGB 128/255 decodes to ((128/255 + 0.055)/1.055)^2.4 = 0.2158605 (IEC 61966-2-1).
    let expected = Vec3::new(0.0, 0.215_860_5, 1.0);
    assert!(
        (tex.texel(0, 0, 0).truncate() - expected).length() < 1e-6,
        "{}",
        tex.texel(0, 0, 0)
    );
    assert_eq!(tex.texel(0, 1, 0).truncate(), Vec3::ONE);
    // The factors as the file gives them; the emission and its extension are read now.
    let p = m.material.as_pbr().expect("a glTF material");
    assert_eq!(
        (p.base_color, p.metallic, p.roughness),
        (Vec3::ONE, 1.0, 1.0)
    );
    assert_eq!(p.emissive, Vec3::X);
    assert_eq!(report.textured_meshes, 1);
    assert_eq!(
        report.unsupported_count("extension KHR_materials_emissive_strength"),
        0,
        "read, not ignored"
    );
    assert_eq!(
        report.unsupported_count("primitive mode Lines"),
        1,
        "{:?}",
        report.unsupported
    );
}

#[test]
fn metallic_roughness_mapping_end_points() {
    let base = Vec3::new(0.9, 0.5, 0.1);
    let dielectric = material_from_metallic_roughness(base, 0.0, 0.0);
    assert_eq!(
        (
            dielectric.as_phong().unwrap().kd,
            dielectric.as_phong().unwrap().ks,
            dielectric.as_phong().unwrap().gloss
        ),
        (base, Vec3::splat(0.04), 1.0)
    );
    let metal = material_from_metallic_roughness(base, 1.0, 1.0);
    assert_eq!(
        (
            metal.as_phong().unwrap().kd,
            metal.as_phong().unwrap().ks,
            metal.as_phong().unwrap().gloss
        ),
        (Vec3::ZERO, base, 0.0)
    );
    // Half metallic: kd = base/2, ks = (0.04 + base)/2; roughness 0.8: α = 0.64,
    // s = 2/0.4096 − 2 = 2.8828, g = 1 − 1/s = 0.65312.
    let half = material_from_metallic_roughness(base, 0.5, 0.8);
    assert!((half.as_phong().unwrap().kd - 0.5 * base).length() < EPS);
    assert!((half.as_phong().unwrap().ks - 0.5 * (Vec3::splat(0.04) + base)).length() < EPS);
    assert!((half.as_phong().unwrap().gloss - (1.0 - 1.0 / (2.0 / 0.4096 - 2.0))).abs() < EPS);
}

#[test]
fn srgb_decode_inverts_the_encoder() {
    // Round trip through tonemap::srgb_encode; 1e-5 ≈ a few ulps after pow in f32.
    for i in 0..=20 {
        let x = i as f32 / 20.0;
        let back = srgb_decode(crate::tonemap::srgb_encode(x));
        assert!((back - x).abs() < EPS, "{x} → {back}");
    }
}

// ---------------------------------------------------------------------------------------
// Transforms

#[test]
fn transform_moves_positions_and_normals_by_the_inverse_transpose() {
    // A single triangle in the plane x + y = 1 with file normals (1, 1, 0)/√2.
    let s = "v 1 0 0\nv 0 1 0\nv 0 1 1\nvn 1 1 0\nf 1//1 2//1 3//1\n";
    let dir = tempfile::tempdir().unwrap();
    let scale = Mat4::from_scale(Vec3::new(2.0, 1.0, 1.0));
    let (m, _) = load_mesh_file(&write(dir.path(), "p.obj", s), scale).unwrap();
    let m = &m[0];
    assert_eq!(m.positions[0], Vec3::new(2.0, 0.0, 0.0));
    // The plane becomes x/2 + y = 1, normal ∝ (1/2, 1, 0).
    let expected = Vec3::new(0.5, 1.0, 0.0).normalize();
    assert!((m.normals[0] - expected).length() < EPS, "{}", m.normals[0]);
}

#[test]
fn mirroring_transform_keeps_triangles_counter_clockwise() {
    let dir = tempfile::tempdir().unwrap();
    let mirror = Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    let (m, _) = load_mesh_file(&write(dir.path(), "cube.obj", CUBE_OBJ), mirror).unwrap();
    let m = &m[0];
    let centre = Vec3::new(-0.5, 0.5, 0.5);
    for t in &m.indices {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let centroid = (a + b + c) / 3.0;
        assert!(
            (b - a).cross(c - a).dot(centroid - centre) > 0.0,
            "inward triangle {t:?}"
        );
    }
    for (p, n) in m.positions.iter().zip(&m.normals) {
        assert!(n.dot(*p - centre) > 0.0);
    }
}

#[test]
fn scene_file_transform_is_translate_rotate_scale() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.ply", tetra_ply_ascii(None));
    let scene = write(
        dir.path(),
        "s.toml",
        "[[mesh]]\npath = \"t.ply\"\n\
         transform = { translate = [0, 1, 0], rotate_deg = [0, 90, 0], scale = 2 }\n\
         [ground]\nenabled = false\n",
    );
    let (s, _) = load_scene(&scene, &Overrides::default()).unwrap();
    assert_eq!(s.meshes.len(), 1);
    // (1, 0, 0): scale → (2, 0, 0); 90° about +Y takes +X to −Z → (0, 0, −2); + (0, 1, 0).
    let p = s.meshes[0].positions[1];
    assert!((p - Vec3::new(0.0, 1.0, -2.0)).length() < EPS, "{p}");
    // (0, 0, 1): → (0, 0, 2) → +Z goes to +X → (2, 1, 0).
    let p = s.meshes[0].positions[3];
    assert!((p - Vec3::new(2.0, 1.0, 0.0)).length() < EPS, "{p}");
}

#[test]
fn quaternion_and_xyz_rotation_agree() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.ply", tetra_ply_ascii(None));
    let q = Quat::from_rotation_x(30f32.to_radians());
    let a = write(
        dir.path(),
        "a.toml",
        "[[mesh]]\npath = \"t.ply\"\ntransform = { rotate_deg = [30, 0, 0] }\n",
    );
    let b = write(
        dir.path(),
        "b.toml",
        format!(
            "[[mesh]]\npath = \"t.ply\"\ntransform = {{ quaternion = [{}, {}, {}, {}] }}\n",
            q.x, q.y, q.z, q.w
        ),
    );
    let (sa, _) = load_scene(&a, &Overrides::default()).unwrap();
    let (sb, _) = load_scene(&b, &Overrides::default()).unwrap();
    for (pa, pb) in sa.meshes[0].positions.iter().zip(&sb.meshes[0].positions) {
        assert!((*pa - *pb).length() < EPS);
    }
    // (0, 1, 0) rotated 30° about +X: (0, cos 30°, sin 30°).
    let p = sa.meshes[0].positions[2];
    assert!(
        (p - Vec3::new(0.0, 30f32.to_radians().cos(), 0.5)).length() < EPS,
        "{p}"
    );
}

// ---------------------------------------------------------------------------------------
// Bad input

#[test]
fn non_finite_vertices_are_an_error_with_count_and_first_index() {
    let s = "v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 inf 1\nf 1 2 3\nf 1 2 4\n";
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "nan.obj", s);
    match load_mesh_file(&path, Mat4::IDENTITY) {
        Err(SceneError::NonFiniteVertices {
            path: p,
            count,
            first,
            ..
        }) => {
            assert_eq!((count, first), (2, 2));
            assert_eq!(p, path);
        }
        other => panic!("expected NonFiniteVertices, got {other:?}"),
    }
}

#[test]
fn out_of_range_and_negative_indices_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (bad, expected) in [("3 0 1 7", 7i64), ("3 0 -1 2", -1)] {
        let text = tetra_ply_ascii(None).replace("3 1 2 3", bad);
        let path = write(dir.path(), "bad.ply", text);
        match load_mesh_file(&path, Mat4::IDENTITY) {
            Err(e @ SceneError::IndexOutOfRange { .. }) => {
                let SceneError::IndexOutOfRange {
                    index,
                    triangle,
                    vertex_count,
                    ..
                } = &e
                else {
                    unreachable!()
                };
                assert_eq!((*index, *triangle, *vertex_count), (expected, 3, 4));
                assert!(e.to_string().contains("bad.ply"), "{e}");
            }
            other => panic!("expected IndexOutOfRange, got {other:?}"),
        }
    }
    // OBJ: tobj refuses the index itself; the error still names the file.
    let path = write(
        dir.path(),
        "bad.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    );
    let e = load_mesh_file(&path, Mat4::IDENTITY).unwrap_err();
    assert!(matches!(e, SceneError::Obj { .. }), "{e:?}");
    assert!(e.to_string().contains("bad.obj"), "{e}");
}

#[test]
fn no_triangles_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    assert!(matches!(
        load_mesh_file(&path, Mat4::IDENTITY),
        Err(SceneError::NoTriangles { degenerate: 0, .. })
    ));
    // Only degenerate triangles: repeated index, and three collinear points.
    let path = write(
        dir.path(),
        "flat.obj",
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 1 2\nf 1 2 3\n",
    );
    assert!(matches!(
        load_mesh_file(&path, Mat4::IDENTITY),
        Err(SceneError::NoTriangles { degenerate: 2, .. })
    ));
}

#[test]
fn degenerate_triangles_are_skipped_and_counted() {
    let s = format!("{CUBE_OBJ}v 0.5 0.5 0.5\nf 1 1 2\nf 1 7 9\n");
    let dir = tempfile::tempdir().unwrap();
    let (m, report) = load(&write(dir.path(), "cube.obj", s));
    // f 1 1 2 repeats an index; f 1 7 9 is collinear (9 is the midpoint of 1 and 7).
    assert_eq!(report.degenerate_skipped, 2);
    assert_eq!(m[0].indices.len(), 12);
}

#[test]
fn vertices_no_triangle_uses_are_dropped() {
    // PLY keeps every vertex of the file (tobj already drops OBJ vertices no face uses):
    // vertex 2 is used by no face, vertex 4 only by a degenerate one.
    let s = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n\
             property float z\nelement face 2\nproperty list uchar int vertex_indices\n\
             end_header\n0 0 0\n1 0 0\n9 9 9\n0 1 0\n5 5 5\n3 0 1 3\n3 4 4 0\n";
    let dir = tempfile::tempdir().unwrap();
    let (m, report) = load(&write(dir.path(), "u.ply", s));
    assert_eq!(report.unused_vertices_removed, 2);
    assert_eq!(report.vertices, 3);
    assert_eq!(
        m[0].positions,
        vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        "the others keep their order"
    );
    assert_eq!(m[0].indices, vec![[0, 1, 2]]);
    assert_eq!(m[0].bounds().max, Vec3::new(1.0, 1.0, 0.0));
}

#[test]
fn missing_texture_file_is_an_error_naming_it() {
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&tetra_buffer())
    );
    let material = r#"{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}"#;
    let extra = r#",
  "textures": [{"source": 0}],
  "images": [{"uri": "no%20such.png"}]"#;
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "t.gltf",
        tetra_gltf_json(Some(&uri), material, extra),
    );
    match load_mesh_file(&path, Mat4::IDENTITY) {
        Err(SceneError::MissingTexture { path: p, texture }) => {
            assert_eq!(p, path);
            assert_eq!(texture, dir.path().join("no such.png"));
        }
        other => panic!("expected MissingTexture, got {other:?}"),
    }
}

#[test]
fn required_geometry_extension_is_an_error_naming_it() {
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&tetra_buffer())
    );
    let extra = r#",
  "extensionsUsed": ["KHR_draco_mesh_compression"],
  "extensionsRequired": ["KHR_draco_mesh_compression"]"#;
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "d.gltf",
        tetra_gltf_json(Some(&uri), "{}", extra),
    );
    let e = load_mesh_file(&path, Mat4::IDENTITY).unwrap_err();
    assert!(matches!(e, SceneError::Gltf { .. }), "{e:?}");
    assert!(e.to_string().contains("KHR_draco_mesh_compression"), "{e}");
}

#[test]
fn unknown_extension_and_missing_file_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "mesh.stl", "solid");
    let e = load_mesh_file(&path, Mat4::IDENTITY).unwrap_err();
    assert!(matches!(e, SceneError::UnknownFormat { .. }));
    assert!(
        e.to_string().contains("mesh.stl") && e.to_string().contains(".obj"),
        "{e}"
    );
    let missing = dir.path().join("absent.obj");
    let e = load_mesh_file(&missing, Mat4::IDENTITY).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }));
    assert!(e.to_string().contains("absent.obj"), "{e}");
}

// ---------------------------------------------------------------------------------------
// Scene files and overrides

#[test]
fn toml_typo_reports_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "typo.toml",
        "[environment]\nfile = \"default\"\n\n[camera]\nfov_y_degs = 40\n",
    );
    let e = load_scene(&path, &Overrides::default()).unwrap_err();
    match &e {
        SceneError::SceneFile {
            path: p,
            line,
            message,
            ..
        } => {
            assert_eq!(p, &path);
            assert_eq!(*line, 5);
            assert!(message.contains("fov_y_degs"), "{message}");
        }
        other => panic!("expected SceneFile, got {other:?}"),
    }
    assert!(
        e.to_string().starts_with(&format!("{}:5:", path.display())),
        "{e}"
    );
}

#[test]
fn toml_bad_enum_value_and_bad_filter_report_the_line() {
    let dir = tempfile::tempdir().unwrap();
    for (text, line, word) in [
        ("[render]\nlights = 8\nsplit = \"median\"\n", 3, "median"),
        ("[render]\nfilter = \"triangle\"\n", 2, "triangle"),
        ("[shadows]\n\nmode = \"soft\"\n", 3, "soft"),
        ("[ground]\nheight = \"low\"\n", 2, "low"),
    ] {
        let path = write(dir.path(), "e.toml", text);
        match load_scene(&path, &Overrides::default()) {
            Err(SceneError::SceneFile {
                line: l, message, ..
            }) => {
                assert_eq!(l, line, "{text}: {message}");
                assert!(message.contains(word), "{message}");
            }
            other => panic!("{text}: expected SceneFile, got {other:?}"),
        }
    }
}

#[test]
fn out_of_range_values_name_the_key_or_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.ply", tetra_ply_ascii(None));
    let path = write(
        dir.path(),
        "s.toml",
        "[[mesh]]\npath = \"t.ply\"\nmaterial = { gloss = 1.5 }\n",
    );
    let e = load_scene(&path, &Overrides::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("mesh[0].material.gloss") && msg.contains("s.toml"),
        "{msg}"
    );
    // The same bad value from the flag names the flag.
    let ok = write(dir.path(), "ok.toml", "[[mesh]]\npath = \"t.ply\"\n");
    let o = Overrides {
        gloss: Some(-0.1),
        ..Overrides::default()
    };
    let msg = load_scene(&ok, &o).unwrap_err().to_string();
    assert!(msg.contains("--gloss"), "{msg}");
    let o = Overrides {
        face_size: Some(100),
        ..Overrides::default()
    };
    let msg = load_scene(&ok, &o).unwrap_err().to_string();
    assert!(
        msg.contains("--face") && msg.contains("power of two"),
        "{msg}"
    );
    let o = Overrides {
        fov_y_deg: Some(180.0),
        ..Overrides::default()
    };
    assert!(load_scene(&ok, &o)
        .unwrap_err()
        .to_string()
        .contains("--fov"));
}

#[test]
fn overrides_win_over_the_file() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.ply", tetra_ply_ascii(None));
    let path = write(
        dir.path(),
        "s.toml",
        "[environment]\nfile = \"sky.hdr\"\nrotate_deg = 10\nface_size = 64\n\
         [[mesh]]\npath = \"t.ply\"\nmaterial = { kd = 0.2, ks = [0.1, 0.2, 0.3], gloss = 0.5 }\n\
         [camera]\nfov_y_deg = 30\nwidth = 320\nheight = 200\n\
         [render]\nlights = 16\nsplit = \"paper\"\nfilter = \"box\"\n\
         [shadows]\nmode = \"ao\"\nformat = \"rg16f\"\n",
    );
    // The file alone.
    let (s, r) = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!(s.env.source, EnvSource::File(dir.path().join("sky.hdr")));
    assert_eq!((s.env.rotate_deg, s.face_size), (10.0, 64));
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().kd,
        Vec3::splat(0.2)
    );
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().ks,
        Vec3::new(0.1, 0.2, 0.3)
    );
    assert_eq!(
        (s.camera.fov_y_deg, s.camera.width, s.camera.height),
        (30.0, 320, 200)
    );
    assert_eq!(
        (r.lights, r.split, r.filter),
        (16, SplitMode::Paper, FilterKind::Box)
    );
    assert_eq!(
        (r.shadows.mode, r.shadows.format),
        (ShadowMode::Ao, ShadowFormat::Rg16f)
    );
    assert_eq!(s.meshes.len(), 2, "ground on by default");
    assert_eq!(s.sources.len(), 1);
    // Every flag wins.
    let o = Overrides {
        env: Some(EnvSource::Default),
        env_rotate_deg: Some(45.0),
        face_size: Some(32),
        kd: Some(Vec3::new(0.9, 0.8, 0.7)),
        gloss: Some(0.75),
        fov_y_deg: Some(50.0),
        size: Some((64, 48)),
        lights: Some(8),
        split: Some(SplitMode::Global),
        filter: Some(FilterKind::SqrtCos),
        shadows: Some(ShadowMode::Paper),
        mode: Some(RenderMode::PaperMultipass),
        ground: Some(false),
        ..Overrides::default()
    };
    let (s, r) = load_scene(&path, &o).unwrap();
    assert_eq!(s.env.source, EnvSource::Default);
    assert_eq!((s.env.rotate_deg, s.face_size), (45.0, 32));
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().kd,
        Vec3::new(0.9, 0.8, 0.7)
    );
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().ks,
        Vec3::new(0.1, 0.2, 0.3),
        "no --ks: file's ks"
    );
    assert_eq!(s.meshes[0].material.as_phong().unwrap().gloss, 0.75);
    assert_eq!(
        (s.camera.fov_y_deg, s.camera.width, s.camera.height),
        (50.0, 64, 48)
    );
    assert_eq!(
        (r.lights, r.split, r.filter),
        (8, SplitMode::Global, FilterKind::SqrtCos)
    );
    assert_eq!(
        (r.shadows.mode, r.mode),
        (ShadowMode::Paper, RenderMode::PaperMultipass)
    );
    assert_eq!(
        r.shadows.format,
        ShadowFormat::Rg16f,
        "not overridden: the file's"
    );
    assert_eq!(s.meshes.len(), 1, "--no-ground");
    // --mesh replaces the file's meshes, --camera the camera.
    let cube = write(dir.path(), "cube.obj", CUBE_OBJ);
    let o = Overrides {
        mesh: Some(cube.clone()),
        camera: Some("5,5,5:0,0,0".parse().unwrap()),
        ..Overrides::default()
    };
    let (s, _) = load_scene(&path, &o).unwrap();
    assert_eq!(s.sources[0].path, cube);
    assert_eq!(s.meshes[0].indices.len(), 12);
    assert_eq!(
        (s.camera.origin, s.camera.target),
        (Vec3::splat(5.0), Vec3::ZERO)
    );
}

#[test]
fn documented_example_parses_and_builds() {
    let text = include_str!("example.toml");
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "scene.toml", text);
    write(dir.path(), "teapot.obj", CUBE_OBJ);
    let json = tetra_gltf_json(None, r#"{"name": "m"}"#, "");
    write(dir.path(), "figure.glb", glb(&json, &tetra_buffer()));
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    for k in 0..2 {
        write(dir.path(), &format!("frames/shirt_{k:04}.obj"), CUBE_OBJ);
    }
    let (s, r) = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!(s.motion.sequences.len(), 1);
    assert_eq!(s.motion.sequences[0].sequence.len(), 2);
    assert_eq!(s.motion.sequences[0].sequence.fps, 24.0);
    assert_eq!(s.env.source, EnvSource::File(dir.path().join("park.hdr")));
    assert_eq!(s.env.rotate_deg, 90.0);
    assert_eq!(s.meshes.len(), 4, "three meshes and the ground");
    // The [[part]] table's kd replaces the entry's.
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().kd,
        Vec3::new(0.6, 0.2, 0.1)
    );
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().ks,
        Vec3::splat(0.3)
    );
    assert_eq!(
        s.meshes.iter().map(|m| m.shadows).collect::<Vec<_>>(),
        [
            ShadowRole::Both,
            ShadowRole::Caster,
            ShadowRole::Both,
            ShadowRole::Both
        ],
        "roles as the example sets them"
    );
    // The teapot entry is the unit cube scaled by 0.1 and turned 30° about +Y.
    let e = s.meshes[0].bounds().extent();
    assert!(e.y > 0.1 - EPS && e.y < 0.1 + EPS, "{e}");
    assert_eq!(
        r,
        RenderSettings::default(),
        "the example spells out the defaults"
    );
    // Ground right under the meshes' bounds.
    let objects = s.meshes[..3]
        .iter()
        .fold(Aabb::EMPTY, |b, m| b.union(m.bounds()));
    assert!((s.meshes[3].positions[0].y - objects.min.y).abs() < EPS);
}

#[test]
fn command_line_value_parsers() {
    assert_eq!(parse_size("960x540"), Ok((960, 540)));
    assert!(parse_size("960").is_err());
    assert!(parse_size("0x10").is_err());
    assert_eq!(parse_rgb_or_scalar("0.5"), Ok(Vec3::splat(0.5)));
    assert_eq!(
        parse_rgb_or_scalar("0.1, 0.2,0.3"),
        Ok(Vec3::new(0.1, 0.2, 0.3))
    );
    assert!(parse_rgb_or_scalar("0.1,0.2").is_err());
    assert!(parse_rgb_or_scalar("nan").is_err());
    let c: CameraOverride = "1,2,3:4,5,6:0,0,1".parse().unwrap();
    assert_eq!(
        (c.origin, c.target, c.up),
        (
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(4.0, 5.0, 6.0),
            Some(Vec3::Z)
        )
    );
    assert!("1,2,3".parse::<CameraOverride>().is_err());
    assert_eq!(
        settings::parse_name::<RenderMode>("paper-multipass"),
        Ok(RenderMode::PaperMultipass)
    );
    let e = settings::parse_name::<ShadowMode>("soft").unwrap_err();
    assert!(e.contains("pem") && e.contains("lights"), "{e}");
}

// ---------------------------------------------------------------------------------------
// Camera

#[test]
fn auto_camera_sees_the_whole_bounding_sphere() {
    let boxes = [
        Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        },
        Aabb {
            min: Vec3::new(-10.0, 0.0, -1.0),
            max: Vec3::new(10.0, 0.5, 1.0),
        },
        Aabb {
            min: Vec3::new(0.0, 0.0, 0.0),
            max: Vec3::new(0.1, 3.0, 0.1),
        },
    ];
    for b in boxes {
        for (w, h, fov) in [(960u32, 540u32, 40.0f32), (300, 900, 60.0), (64, 64, 20.0)] {
            let cam = auto_camera(b, fov, w, h);
            let centre = b.centre();
            let radius = 0.5 * b.extent().length();
            let (right, up, forward) = cam.basis();
            let hy = 0.5 * fov.to_radians();
            let hx = (hy.tan() * w as f32 / h as f32).atan();
            // Inward normals of the four side planes of the frustum.
            let planes = [
                forward * hx.sin() - right * hx.cos(),
                forward * hx.sin() + right * hx.cos(),
                forward * hy.sin() - up * hy.cos(),
                forward * hy.sin() + up * hy.cos(),
            ];
            let rel = centre - cam.origin;
            let mut closest = f32::INFINITY;
            for n in planes {
                let d = rel.dot(n);
                assert!(d >= radius * (1.0 - EPS), "{b:?} {w}x{h}: {d} < {radius}");
                closest = closest.min(d);
            }
            // Tight: the nearest plane is AUTO_MARGIN · radius away.
            assert!(
                (closest / radius - AUTO_MARGIN).abs() < 1e-3,
                "{closest} / {radius}"
            );
            // From the documented direction: azimuth 30° from +Z to +X, elevation 20°.
            let (az, el) = (30f32.to_radians(), 20f32.to_radians());
            let dir = Vec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
            assert!(((cam.origin - centre).normalize() - dir).length() < 1e-4);
            assert_eq!(cam.up, Vec3::Y);
        }
    }
    assert!(
        (narrow_half_fov(40.0, 100, 200) - (20f32.to_radians().tan() * 0.5).atan()).abs() < EPS
    );
}

#[test]
fn camera_from_the_file_and_auto_origin_with_a_given_target() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "cube.obj", CUBE_OBJ);
    let path = write(
        dir.path(),
        "s.toml",
        "[[mesh]]\npath = \"cube.obj\"\n[camera]\ntarget = [0.5, 0.0, 0.5]\n",
    );
    let (s, _) = load_scene(&path, &Overrides::default()).unwrap();
    assert_eq!(s.camera.target, Vec3::new(0.5, 0.0, 0.5));
    let towards_eye = (s.camera.origin - s.camera.target).normalize();
    assert!((towards_eye - auto_view_direction()).length() < 1e-4);
    let bad = write(
        dir.path(),
        "b.toml",
        "[[mesh]]\npath = \"cube.obj\"\n[camera]\norigin = [0, 5, 0]\ntarget = [0, 0, 0]\n",
    );
    let msg = load_scene(&bad, &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("parallel") && msg.contains("b.toml"), "{msg}");
}

// ---------------------------------------------------------------------------------------
// Built-in scene

#[test]
fn default_scene_deforms_with_fixed_topology() {
    let a = default_scene(0.0);
    let b = default_scene(1.0);
    assert_eq!(a.meshes.len(), 2);
    assert_eq!(a.env.source, EnvSource::Default);
    let (ka, kb) = (&a.meshes[0], &b.meshes[0]);
    assert_eq!(ka.indices, kb.indices);
    assert_eq!(ka.positions.len(), kb.positions.len());
    assert_eq!(ka.uvs, kb.uvs);
    let moved = ka
        .positions
        .iter()
        .zip(&kb.positions)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0f32, f32::max);
    // The bulge alone moves surface points by up to 2·0.25·0.34·0.25 m ≈ 4 cm over a
    // sixth of its period; 1 cm is well inside that.
    assert!(moved > 0.01, "max displacement {moved} m");
    assert_eq!(a.meshes[1], b.meshes[1], "the ground does not move");
    assert_eq!(a.camera, b.camera, "the camera does not move");
}

#[test]
fn default_knot_stays_in_its_bound_above_the_ground_with_outward_normals() {
    for t in [0.0, 0.7, 2.3, 5.1, 9.9] {
        let k = default_knot(t);
        for (p, n) in k.positions.iter().zip(&k.normals) {
            assert!(p.distance(KNOT_CENTRE) <= KNOT_BOUND_RADIUS, "t = {t}: {p}");
            assert!(p.y > 0.0);
            assert!((n.length() - 1.0).abs() < EPS);
        }
        // Each ring of KNOT_SIDES vertices surrounds the curve; its centroid is near the
        // curve point, and outward normals point away from it.
        for ring in k
            .positions
            .chunks(KNOT_SIDES)
            .zip(k.normals.chunks(KNOT_SIDES))
        {
            let c = ring.0.iter().copied().sum::<Vec3>() / KNOT_SIDES as f32;
            for (p, n) in ring.0.iter().zip(ring.1) {
                assert!(n.dot((*p - c).normalize()) > 0.5, "t = {t}");
            }
        }
        let ground = default_scene(t).meshes[1].clone();
        assert!(ground.positions.iter().all(|p| p.y == 0.0));
        assert!(ground.normals.iter().all(|n| *n == Vec3::Y));
    }
}

/// The built-in scene's knot is part of its motion: posing the scene at `t` gives the knot
/// of `t` (and nothing for the ground), and its period is the sway's.
#[test]
fn the_built_in_knot_moves_with_the_scene_motion() {
    let (s, _) = resolve_scene(None, &Overrides::default()).unwrap();
    assert!(s.motion.moves());
    assert_eq!(s.motion.knot, Some(0));
    assert!(s.motion.moves_mesh(0) && !s.motion.moves_mesh(1));
    let knot = default_knot(1.5);
    assert_eq!(
        s.pose(None, 1.5).unwrap(),
        vec![MeshUpdate::Vertices {
            mesh: 0,
            positions: knot.positions,
            normals: knot.normals,
            tangents: None,
        }]
    );
    assert_eq!(
        s.motion.period(None),
        Some(super::procedural::KNOT_SWAY_PERIOD_S)
    );
    assert_eq!(Motion::default().period(None), None);
    assert!(!Motion::default().moves());
}

#[test]
fn no_scene_file_and_no_mesh_is_the_default_scene() {
    let (s, r) = resolve_scene(None, &Overrides::default()).unwrap();
    let d = default_scene(0.0);
    assert_eq!(s.meshes, d.meshes);
    assert_eq!(s.camera, d.camera);
    assert_eq!(s.env, d.env);
    assert_eq!(r, RenderSettings::default());
    // Flags apply to it too.
    let o = Overrides {
        time: Some(1.0),
        ks: Some(Vec3::splat(0.5)),
        ground: Some(false),
        ..Overrides::default()
    };
    let (s, _) = resolve_scene(None, &o).unwrap();
    assert_eq!(s.meshes.len(), 1);
    assert_eq!(
        s.meshes[0].positions,
        default_scene(1.0).meshes[0].positions
    );
    assert_eq!(
        s.meshes[0].material.as_phong().unwrap().ks,
        Vec3::splat(0.5)
    );
}

// ---------------------------------------------------------------------------------------
// Real data (skipped when absent)

/// The mesh folder of the data, when `file` is in it; else `None` after the skip is recorded
/// (or the test fails, with `PEMLIGHT_REQUIRE_DATA=1`): [`crate::test_data::require`].
fn data_dir(test: &str, file: &str) -> Option<PathBuf> {
    crate::test_data::require(
        &format!("pemlight-core::scene::tests::{test}"),
        &[&format!("mesh/{file}")],
    )
    .map(|d| d.join("mesh"))
}

#[test]
fn real_teapot_obj() {
    let Some(dir) = data_dir("real_teapot_obj", "teapot.obj") else {
        return;
    };
    let (m, r) = load(&dir.join("teapot.obj"));
    // The data README: 6,320 triangles, no normals.
    assert_eq!(r.triangles + r.degenerate_skipped, 6320);
    assert_eq!((r.normals_from_file, r.normals_computed), (0, r.vertices));
    assert!(m[0].normals.iter().all(|n| (n.length() - 1.0).abs() < EPS));
}

#[test]
fn real_dragon_ply_repairs_zero_normals() {
    let Some(dir) = data_dir(
        "real_dragon_ply_repairs_zero_normals",
        "dragon_vrip_res3.ply",
    ) else {
        return;
    };
    let (m, r) = load(&dir.join("dragon_vrip_res3.ply"));
    // The data README: 47,794 triangles, normals in the file, 68 of them zero-length.
    assert_eq!(r.triangles + r.degenerate_skipped, 47_794);
    assert_eq!(r.normals_repaired, 68);
    assert_eq!(r.normals_from_file + r.normals_repaired, r.vertices);
    assert!(m[0].normals.iter().all(|n| (n.length() - 1.0).abs() < EPS));
}

#[test]
fn real_poncho_obj_with_separate_normal_indices() {
    let Some(dir) = data_dir("real_poncho_obj_with_separate_normal_indices", "poncho.obj") else {
        return;
    };
    let (m, r) = load(&dir.join("poncho.obj"));
    assert_eq!(r.triangles + r.degenerate_skipped, 16_822);
    assert_eq!(r.normals_from_file + r.normals_repaired, r.vertices);
    assert_eq!(m[0].uvs.len(), m[0].positions.len());
}

#[test]
fn real_cesium_man_glb_is_skinned_and_loads_its_texture() {
    let Some(dir) = data_dir(
        "real_cesium_man_glb_is_skinned_and_loads_its_texture",
        "CesiumMan.glb",
    ) else {
        return;
    };
    let (m, r) = load(&dir.join("CesiumMan.glb"));
    assert_eq!(r.unsupported_count("skins"), 0, "{:?}", r.unsupported);
    assert_eq!(r.unsupported_count("animations"), 0, "{:?}", r.unsupported);
    assert_eq!(r.triangles + r.degenerate_skipped, 4672);
    let tex = &m[0]
        .textures
        .base_color
        .as_ref()
        .expect("embedded JPEG loaded")
        .texture;
    let (w, h) = tex.size();
    assert!(w > 1 && h > 1);
    assert_eq!(m[0].uvs.len(), m[0].positions.len());
    // Standing up after the node transforms (glTF is +Y up): tallest along Y.
    let e = m
        .iter()
        .fold(Aabb::EMPTY, |b, m| b.union(m.bounds()))
        .extent();
    assert!(e.y > e.x && e.y > e.z, "{e}");
}

#[test]
fn real_fox_glb_gets_computed_normals() {
    let Some(dir) = data_dir("real_fox_glb_gets_computed_normals", "Fox.glb") else {
        return;
    };
    let (_, r) = load(&dir.join("Fox.glb"));
    assert_eq!(r.triangles + r.degenerate_skipped, 576);
    assert_eq!(r.normals_computed, r.vertices);
    assert_eq!(r.unsupported_count("skins"), 0);
}

/// A fan of four triangles around the origin in the plane y = 0, wound so that every face
/// normal is +Y, plus a twin of opposite winding of each: the twins must not cancel the
/// centre's normal into rounding noise (before, its direction was whatever the residual was).
fn fan_with_twins() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let positions = vec![
        Vec3::ZERO,
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    let mut triangles = Vec::new();
    for k in 0..4u32 {
        let (a, b) = (1 + k, 1 + (k + 1) % 4);
        triangles.push([0, a, b]); // (x, -z) → +Y by the right-hand rule
        triangles.push([b, 0, a].map(|i| i)); // same winding, rotated: a repeat, not a twin
        triangles.push([0, b, a]); // the twin of opposite winding
    }
    (positions, triangles)
}

#[test]
fn twin_triangles_of_opposite_winding_do_not_cancel_the_normal() {
    // Vertex 0 is the right-angled corner of A (normal +Y) and of B (normal +X): counted once
    // each, its normal is (1, 1, 0)/√2. A twin of B (opposite winding) would cancel B and
    // leave +Y; a repeat of B (same winding) counted twice would give (2, 1, 0)/√5.
    let positions = vec![
        Vec3::ZERO,
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    let (a, b) = ([0, 1, 2], [0, 3, 4]);
    let expected = Vec3::new(1.0, 1.0, 0.0).normalize();
    for (what, extra) in [("twin", [0, 4, 3]), ("repeat", [3, 4, 0])] {
        let n = geometry::angle_weighted_normals(&positions, &[a, b, extra]);
        assert!((n[0] - expected).length() < EPS, "{what}: {}", n[0]);
    }
}

#[test]
fn repaired_normals_follow_the_valid_neighbours_not_the_winding() {
    let (positions, mut triangles) = fan_with_twins();
    // Wind every first occurrence the other way: the plain angle-weighted normal is −Y.
    for t in triangles.iter_mut() {
        t.swap(1, 2);
    }
    assert!((geometry::angle_weighted_normals(&positions, &triangles)[0] + Vec3::Y).length() < EPS);
    // The file says +Y at the rim and nothing usable at the centre: the repair agrees with
    // the rim.
    let file: Vec<Option<Vec3>> = (0..5).map(|v| (v > 0).then_some(Vec3::Y)).collect();
    let n = geometry::repair_normals(&positions, &triangles, &file);
    assert!((n[0] - Vec3::Y).length() < EPS, "{}", n[0]);
    assert!(n[1..].iter().all(|&v| v == Vec3::Y));
}

#[test]
fn real_dragon_repaired_normals_agree_with_their_neighbours() {
    let Some(dir) = data_dir(
        "real_dragon_repaired_normals_agree_with_their_neighbours",
        "dragon_vrip_res3.ply",
    ) else {
        return;
    };
    let path = dir.join("dragon_vrip_res3.ply");
    let (m, r) = load(&path);
    assert_eq!(r.normals_repaired, 68);
    let m = &m[0];
    // The file's zero normals, found by reading the ASCII PLY here (x y z nx ny nz per
    // vertex line), matched to the loaded vertices by position.
    let text = std::fs::read_to_string(&path).unwrap();
    let body = text.split("end_header").nth(1).unwrap();
    let zero_at: Vec<[u32; 3]> = body
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .take(22_998)
        .filter_map(|l| {
            let v: Vec<f32> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            (v[3] == 0.0 && v[4] == 0.0 && v[5] == 0.0)
                .then(|| [v[0], v[1], v[2]].map(f32::to_bits))
        })
        .collect();
    let index: std::collections::HashMap<[u32; 3], usize> = m
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| (p.to_array().map(f32::to_bits), i))
        .collect();
    let repaired: Vec<usize> = zero_at
        .iter()
        .filter_map(|k| index.get(k).copied())
        .collect();
    assert_eq!(
        repaired.len(),
        68,
        "every zero normal of the file is a loaded vertex"
    );
    // Each repaired normal against the mean normal of the vertices it shares a triangle with.
    let mut mean = vec![Vec3::ZERO; m.positions.len()];
    for t in &m.indices {
        for k in 0..3 {
            for j in 1..3 {
                mean[t[k] as usize] += m.normals[t[(k + j) % 3] as usize];
            }
        }
    }
    // 0 = the same side as the neighbourhood. Not tighter: 12 of the 68 sit only on an
    // isolated triangle and its twin (a flap), whose face normal is 60–80° from the file
    // normals of its other corners. A normal from cancellation noise points anywhere and
    // fails this for about half of the vertices (dark single-pixel dots in renders).
    const MIN_COS_TO_NEIGHBOURS: f32 = 0.0;
    let bad: Vec<usize> = repaired
        .into_iter()
        .filter(|&v| m.normals[v].dot(mean[v].normalize_or_zero()) < MIN_COS_TO_NEIGHBOURS)
        .collect();
    assert!(
        bad.is_empty(),
        "repaired normals unlike their neighbours at {bad:?}"
    );
}

#[test]
fn a_glossiness_without_a_glossy_weight_gets_one() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "cube.obj", CUBE_OBJ);
    let build = |ks: Option<Vec3>, gloss: Option<f32>| {
        let o = Overrides {
            mesh: Some(mesh.clone()),
            env: Some(EnvSource::Default),
            ks,
            gloss,
            ground: Some(false),
            ..Overrides::default()
        };
        let (s, _) = file::build_scene(file::SceneDesc::default(), dir.path(), &o).unwrap();
        *s.meshes[0].material.as_phong().unwrap()
    };
    // The OBJ has no material: ks = 0 (Material::default), so --gloss alone would show nothing.
    assert_eq!(Material::default().as_phong().unwrap().ks, Vec3::ZERO);
    assert_eq!(
        build(None, None).ks,
        Vec3::ZERO,
        "no gloss asked: ks stays 0"
    );
    let m = build(None, Some(0.9));
    assert_eq!((m.ks, m.gloss), (Vec3::splat(file::GLOSS_ONLY_KS), 0.9));
    assert!(
        m.kd.max_element() + file::GLOSS_ONLY_KS <= 1.0,
        "energy conserving"
    );
    let m = build(Some(Vec3::ZERO), Some(0.9));
    assert_eq!(m.ks, Vec3::ZERO, "an explicit --ks 0 is kept");
}

// ---------------------------------------------------------------------------------------
// Hostile files, each built in a few bytes; the shared files themselves are in
// `tests/bad_input.rs`.

/// Time a hostile file may take to be refused, in seconds: the checks run before anything
/// is allocated for what the file declares (microseconds); before the fix these took from
/// seconds to minutes, or aborted, and a debug test beside others on two cores needs slack.
const HOSTILE_TIME_BUDGET: std::time::Duration = std::time::Duration::from_secs(2);

/// Loads `path`, expecting an error that names it, within [`HOSTILE_TIME_BUDGET`].
fn refused(path: &Path) -> SceneError {
    let start = std::time::Instant::now();
    let e = match load_mesh_file(path, Mat4::IDENTITY) {
        Ok((m, _)) => panic!("{}: loaded {} mesh(es)", path.display(), m.len()),
        Err(e) => e,
    };
    assert!(
        start.elapsed() < HOSTILE_TIME_BUDGET,
        "took {:?}",
        start.elapsed()
    );
    assert!(
        e.to_string().contains(&*path.to_string_lossy()),
        "the message should name the file: {e}"
    );
    e
}

#[test]
fn overflowing_cross_product_is_degenerate() {
    // Finite coordinates whose cross product overflows f32: no usable face normal (before
    // the fix: loaded with all normals (0, −0, 0)).
    let a = Vec3::new(1.0, 0.0, 0.0);
    let b = Vec3::new(922_036_854_775_807.0, 1.0, 0.0);
    let c = Vec3::new(0.0, 84467.0, 0.0);
    assert!(geometry::is_degenerate([0, 1, 2], a, b, c));
    assert!(!geometry::is_degenerate(
        [0, 1, 2],
        Vec3::ZERO,
        Vec3::X,
        Vec3::Y
    ));
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "huge.obj",
        "v 1 0 0\nv 922036854775807 1 0\nv 0 84467 0\nf 1 2 3",
    );
    match refused(&path) {
        SceneError::NoTriangles { degenerate: 1, .. } => {}
        e => panic!("{e:?}"),
    }
}

#[test]
fn obj_face_indices_out_of_range_are_errors() {
    // tobj multiplies a wrapped normal or texture-coordinate index unchecked (an overflow
    // panic in a debug build): 0, a relative index before the first, or past the end, in a
    // face, a line or a point element.
    let dir = tempfile::tempdir().unwrap();
    let head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n";
    load(&write(
        dir.path(),
        "ok.obj",
        format!("{head}f 1/1/1 2/-1/1 -1//-1\n"),
    ));
    for (name, face) in [
        ("zero.obj", "f 1//1 2//0 3//1"),
        ("before.obj", "f 1//1 3//1 2//-11"),
        ("past.obj", "f 1/9223372036854775807 2/1 3/1"),
        ("vertex.obj", "f 1 2 -4"),
        // Line and point elements resolve their indices as faces do (found by the fuzzer).
        ("line.obj", "l 3 2/-8 1"),
        ("point.obj", "p 1/5"),
    ] {
        let e = refused(&write(dir.path(), name, format!("{head}{face}\n")));
        assert!(matches!(e, SceneError::Obj { .. }), "{face}: {e:?}");
        assert!(e.to_string().contains("line 6"), "{face}: {e}");
    }
}

#[test]
fn tiny_file_normals_come_out_unit_length() {
    // A normal whose squared length is subnormal (1e-44): plain normalisation comes out about
    // 1 % long (the data folder's bad glTF had normals 5.8 % long).
    assert!(((Vec3::Z * 1e-22).normalize().length() - 1.0).abs() > 1e-3);
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "tiny.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 1e-23 1e-22\nf 1//1 2//1 3//1",
    );
    let (m, _) = load(&path);
    for n in &m[0].normals {
        assert!(
            (n.length() - 1.0).abs() < EPS,
            "{n} has length {}",
            n.length()
        );
    }
    assert_eq!(geometry::unit(Vec3::ZERO), None);
    assert_eq!(geometry::unit(Vec3::new(f32::INFINITY, 0.0, 0.0)), None);
    assert_eq!(
        geometry::unit(Vec3::splat(f32::MAX)),
        Some(Vec3::splat(1.0 / 3f32.sqrt()))
    );
}

#[test]
fn ply_counts_the_payload_cannot_hold_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
                property float y\nproperty float z\nelement face 1\n\
                property list uchar int vertex_indices\n";
    let mut body = Vec::new();
    for v in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            body.extend_from_slice(&c.to_le_bytes());
        }
    }
    body.push(3);
    for i in 0..3i32 {
        body.extend_from_slice(&i.to_le_bytes());
    }
    let file = |extra: &str, body: &[u8]| {
        let mut b = format!("{head}{extra}end_header\n").into_bytes();
        b.extend_from_slice(body);
        b
    };
    // The same file without the hostile element loads: the check refuses only what it must.
    load(&write(dir.path(), "ok.ply", file("", &body)));
    // A property-less element of count 4·10⁹ (was: 8.9 GB allocated, then SIGABRT).
    let e = refused(&write(
        dir.path(),
        "noprop.ply",
        file("element junk 4000000000\n", &body),
    ));
    assert!(e.to_string().contains("junk"), "{e}");
    // More vertices than bytes, and a list longer than the file.
    let e = refused(&write(
        dir.path(),
        "count.ply",
        file("", &body).replace_slice("vertex 3", "vertex 3000000000"),
    ));
    assert!(matches!(e, SceneError::Ply { .. }), "{e:?}");
    let mut long = body.clone();
    long[36] = 255;
    refused(&write(dir.path(), "list.ply", file("", &long[..40])));
    // ASCII: more values declared than bytes present.
    let ascii = "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\n\
                 property float y\nproperty float z\nend_header\n0 0 0\n";
    refused(&write(dir.path(), "ascii.ply", ascii));
}

/// `replace` on bytes, for patching a header in place.
trait ReplaceSlice {
    fn replace_slice(&self, from: &str, to: &str) -> Vec<u8>;
}
impl ReplaceSlice for Vec<u8> {
    fn replace_slice(&self, from: &str, to: &str) -> Vec<u8> {
        let at = self
            .windows(from.len())
            .position(|w| w == from.as_bytes())
            .unwrap();
        let mut out = self[..at].to_vec();
        out.extend_from_slice(to.as_bytes());
        out.extend_from_slice(&self[at + from.len()..]);
        out
    }
}

/// The tetrahedron glTF with an embedded buffer, `edit` applied to its JSON, written as
/// `name` in `dir`.
fn hostile_gltf(
    dir: &Path,
    name: &str,
    material: &str,
    extra: &str,
    edit: &[(&str, &str)],
) -> PathBuf {
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&tetra_buffer())
    );
    let mut json = tetra_gltf_json(Some(&uri), material, extra);
    for (from, to) in edit {
        assert!(json.contains(from), "{from}");
        json = json.replace(from, to);
    }
    write(dir, name, json)
}

/// A material with a base-colour texture, and the texture and image members for `image`.
const TEXTURED: &str = r#"{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}"#;
fn texture_extra(image: &str) -> String {
    format!(",\n  \"textures\": [{{\"source\": 0}}],\n  \"images\": [{image}]")
}

#[test]
fn gltf_files_that_used_to_panic_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The unedited file loads: each case below differs from it by its one fault.
    load(&hostile_gltf(d, "ok.gltf", "{}", "", &[]));
    // POSITION refers to accessor 4 of 3 (panicked in gltf-json's validation).
    let e = refused(&hostile_gltf(
        d,
        "a.gltf",
        "{}",
        "",
        &[(r#""POSITION": 0"#, r#""POSITION": 4"#)],
    ));
    assert!(e.to_string().contains("accessor 4"), "{e}");
    // An image with neither uri nor bufferView, and one with a bufferView but no mimeType.
    let e = refused(&hostile_gltf(
        d,
        "b.gltf",
        TEXTURED,
        &texture_extra("{}"),
        &[],
    ));
    assert!(
        e.to_string().contains("exactly one of uri and bufferView"),
        "{e}"
    );
    let e = refused(&hostile_gltf(
        d,
        "c.gltf",
        TEXTURED,
        &texture_extra(r#"{"bufferView": 0}"#),
        &[],
    ));
    assert!(e.to_string().contains("mimeType"), "{e}");
    // A buffer view at byte 2³¹ of a 104-byte buffer.
    let e = refused(&hostile_gltf(
        d,
        "d.gltf",
        TEXTURED,
        &texture_extra(r#"{"bufferView": 3, "mimeType": "image/png"}"#),
        &[(
            r#"{"buffer": 0, "byteOffset": 72, "byteLength": 32}"#,
            r#"{"buffer": 0, "byteOffset": 72, "byteLength": 32},
    {"buffer": 0, "byteOffset": 2147483648, "byteLength": 4}"#,
        )],
    ));
    assert!(e.to_string().contains("bufferView 3"), "{e}");
    // An embedded PNG declaring 16384² in 70 bytes: refused before its pixels are allocated.
    let png = crate::input::png_declaring(16384, 16384);
    let uri = format!("data:image/png;base64,{}", base64(&png));
    let e = refused(&hostile_gltf(
        d,
        "png.gltf",
        TEXTURED,
        &texture_extra(&format!(r#"{{"uri": "{uri}"}}"#)),
        &[],
    ));
    assert!(matches!(e, SceneError::Texture { .. }), "{e:?}");
    assert!(e.to_string().contains("16384"), "{e}");
    // A GLB whose header declares a length shorter than the header itself.
    let mut short = glb(&tetra_gltf_json(None, "{}", ""), &tetra_buffer());
    short[8..12].copy_from_slice(&4u32.to_le_bytes());
    let e = refused(&write(d, "short.glb", short));
    assert!(e.to_string().contains("GLB header"), "{e}");
    // Indices of type float MAT4 (`unreachable!()` in the gltf crate's index reader).
    let e = refused(&hostile_gltf(
        d,
        "e.gltf",
        "{}",
        "",
        &[
            (r#""indices": 1"#, r#""indices": 3"#),
            (
                r#"{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}"#,
                r#"{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
    {"bufferView": 3, "componentType": 5126, "count": 1, "type": "MAT4"}"#,
            ),
            (
                r#"{"buffer": 0, "byteOffset": 72, "byteLength": 32}"#,
                r#"{"buffer": 0, "byteOffset": 72, "byteLength": 32},
    {"buffer": 0, "byteOffset": 0, "byteLength": 104}"#,
            ),
        ],
    ));
    assert!(e.to_string().contains("indices"), "{e}");
    // An accessor reaching past its view.
    let e = refused(&hostile_gltf(
        d,
        "f.gltf",
        "{}",
        "",
        &[(
            r#""count": 4, "type": "VEC3""#,
            r#""count": 400, "type": "VEC3""#,
        )],
    ));
    assert!(e.to_string().contains("accessor 0"), "{e}");
    // Children listed many times at each of 40 levels: 2⁴⁰ instances without a budget.
    let nodes: Vec<String> = (0..40)
        .map(|i| format!(r#"{{"children": [{0}, {0}]}}"#, i + 1))
        .chain([r#"{"mesh": 0}"#.to_string()])
        .collect();
    let e = refused(&hostile_gltf(
        d,
        "g.gltf",
        "{}",
        "",
        &[(
            r#"{"translation": [1.0, 2.0, 3.0], "children": [1]},
    {"scale": [2.0, 2.0, 2.0], "mesh": 0}"#,
            &nodes.join(",\n"),
        )],
    ));
    assert!(e.to_string().contains("nodes"), "{e}");
    // 2¹⁵ instances (15 levels of doubled children, 65,535 nodes: within the node budget) of
    // a 4096-vertex mesh: 1.3·10⁸ vertices from a 64 KB buffer, over the element budget.
    let n = 4096;
    let positions: Vec<u8> = (0..n)
        .flat_map(|i| {
            let t = i as f32;
            [t, (t * 0.37).sin(), (t * 0.73).cos()]
        })
        .flat_map(f32::to_le_bytes)
        .collect();
    let nodes: Vec<String> = (0..15)
        .map(|i| format!(r#"{{"children": [{0}, {0}]}}"#, i + 1))
        .chain([r#"{"mesh": 0}"#.to_string()])
        .collect();
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scenes": [{{"nodes": [0]}}], "nodes": [{}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}}}]}}],
  "buffers": [{{"uri": "data:application/octet-stream;base64,{}", "byteLength": {}}}],
  "bufferViews": [{{"buffer": 0, "byteLength": {}}}],
  "accessors": [{{"bufferView": 0, "componentType": 5126, "count": {n}, "type": "VEC3",
    "min": [0, -1, -1], "max": [4096, 1, 1]}}]}}"#,
        nodes.join(", "),
        base64(&positions),
        positions.len(),
        positions.len()
    );
    let e = refused(&write(d, "instances.gltf", json));
    assert!(e.to_string().contains("budget"), "{e}");
}

#[test]
fn gltf_references_outside_the_folder_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let inner = dir.path().join("scene");
    std::fs::create_dir(&inner).unwrap();
    write(dir.path(), "outside.bin", tetra_buffer());
    write(&inner, "inside.bin", tetra_buffer());
    let with_buffer =
        |name: &str, uri: &str| write(&inner, name, tetra_gltf_json(Some(uri), "{}", ""));
    // Inside the folder: loads.
    load(&with_buffer("ok.gltf", "inside.bin"));
    for (name, uri) in [
        ("up.gltf", "../outside.bin"),
        ("up-encoded.gltf", "sub/..%2F..%2Foutside.bin"),
        ("absolute.gltf", "file:///dev/zero"),
        ("file-up.gltf", "file:../outside.bin"),
    ] {
        let e = refused(&with_buffer(name, uri));
        assert!(matches!(e, SceneError::Confined { .. }), "{uri}: {e:?}");
        assert!(e.to_string().contains(uri), "{uri}: {e}");
    }
    // A link inside the folder to a device, and an image URI that leaves the folder.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("/dev/zero", inner.join("zero.bin")).unwrap();
        let e = refused(&with_buffer("link.gltf", "zero.bin"));
        assert!(matches!(e, SceneError::Confined { .. }), "{e:?}");
    }
    write(dir.path(), "t.png", tiny_png());
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&tetra_buffer())
    );
    let path = write(
        &inner,
        "img.gltf",
        tetra_gltf_json(
            Some(&uri),
            TEXTURED,
            &texture_extra(r#"{"uri": "../t.png"}"#),
        ),
    );
    let e = refused(&path);
    assert!(matches!(e, SceneError::Confined { .. }), "{e:?}");
    assert!(e.to_string().contains("../t.png"), "{e}");
}

/// The two-sided normal keeps the side of the triangle the viewer sees: a silhouette normal
/// that faces slightly away is tilted to grazing, not flipped into the surface; a back face
/// flips; a front-facing normal stays as it is.
#[test]
fn two_sided_normal_keeps_the_seen_side() {
    use super::two_sided_normal;
    let v = Vec3::Z;
    let ng = Vec3::new(0.0, 0.6, 0.8);
    // Front-facing: unchanged.
    let ns = Vec3::new(0.0, 0.8, 0.6);
    assert_eq!(two_sided_normal(ns, ng, v), ns);
    // The back of the triangle (ng faces away): ns flips with it.
    assert_eq!(two_sided_normal(ns, -ng, -v), -ns);
    // A silhouette: the triangle faces the viewer, ns faces slightly away. The old rule
    // (flip where ns·v < 0) gave (0, −0.995, 0.0998), pointing down into the surface.
    let ns = Vec3::new(0.0, 0.995, -0.0998).normalize();
    let n = two_sided_normal(ns, ng, v);
    assert!((n - Vec3::Y).length() < 1e-6, "{n}");
    // Either winding of the triangle gives the same normal.
    assert_eq!(two_sided_normal(ns, -ng, v), n);
    // A normal exactly opposite the view on an edge-on triangle: the geometric normal.
    let n = two_sided_normal(-Vec3::Z, Vec3::new(0.0, 2.0, 0.0), v);
    assert_eq!(n, Vec3::Y);
}

/// One triangle with a normal per vertex and a valid material.
fn one_triangle() -> Mesh {
    Mesh {
        name: "tri".into(),
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        normals: vec![Vec3::Z; 3],
        indices: vec![[0, 1, 2]],
        uvs: Vec::new(),
        uvs1: Vec::new(),
        tangents: Vec::new(),
        material: Material::default(),
        textures: Default::default(),
        shadows: ShadowRole::Both,
    }
}

#[test]
fn mesh_validation_names_the_first_offending_element() {
    assert_eq!(one_triangle().validate(), Ok(()));
    let empty = Mesh {
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::new(),
        ..one_triangle()
    };
    assert_eq!(
        empty.validate(),
        Ok(()),
        "a mesh without triangles draws nothing"
    );
    let fails = |edit: &dyn Fn(&mut Mesh), needle: &str| {
        let mut m = one_triangle();
        edit(&mut m);
        let e = m.validate().unwrap_err();
        assert!(e.contains(needle), "{needle}: {e}");
    };
    fails(&|m| m.normals.truncate(2), "2 normals for 3 vertices");
    fails(
        &|m| m.uvs = vec![glam::Vec2::ZERO; 2],
        "2 texture coordinates",
    );
    fails(&|m| m.positions[2].y = f32::NAN, "position of vertex 2");
    fails(&|m| m.normals[1].x = f32::INFINITY, "normal of vertex 1");
    fails(
        &|m| m.indices.push([0, 1, 3]),
        "triangle 1 uses vertex [0, 1, 3]",
    );
    fails(
        &|m| m.uvs1 = vec![glam::Vec2::ZERO; 1],
        "1 texture coordinates of set 1",
    );
    fails(
        &|m| m.tangents = vec![glam::Vec4::X; 3 - 1],
        "2 tangents for 3 vertices",
    );
    fails(
        &|m| m.tangents = vec![glam::Vec4::new(f32::NAN, 0.0, 0.0, 1.0); 3],
        "tangent 0",
    );
    let white = std::sync::Arc::new(
        crate::scene::texture::Texture::new(
            "white",
            1,
            1,
            vec![[255; 4]],
            crate::scene::texture::ColorSpace::Linear,
        )
        .unwrap(),
    );
    fails(
        &|m| m.textures.occlusion = Some(crate::scene::texture::TextureRef::new(white.clone())),
        "occlusionTexture reads texture coordinates TEXCOORD_0",
    );
    fails(
        &|m| {
            m.uvs = vec![glam::Vec2::ZERO; 3];
            m.textures.normal = Some(crate::scene::texture::TextureRef::new(white.clone()));
        },
        "normalTexture without tangents",
    );
    fails(
        &|m| m.material = Material::phong(Vec3::ONE, Vec3::ZERO, 2.0),
        "gloss 2 must lie in [0, 1]",
    );
}

#[test]
fn material_validation_follows_the_rule() {
    let m = |kd: f32, ks: f32, gloss: f32| Material::phong(Vec3::splat(kd), Vec3::splat(ks), gloss);
    // kd and ks finite and ≥ 0 in every channel (no upper bound: a renderer draws kd = 2),
    // g in [0, 1] with both ends included.
    for ok in [m(0.0, 0.0, 0.0), m(2.0, 0.0, 1.0), m(0.5, 0.5, 0.5)] {
        assert_eq!(ok.validate(), Ok(()), "{ok:?}");
    }
    for (bad, needle) in [
        (m(-0.5, 0.0, 0.0), "kd"),
        (m(0.5, f32::NAN, 0.0), "ks"),
        (m(0.5, f32::INFINITY, 0.0), "ks"),
        (m(0.5, 0.0, 1.01), "gloss 1.01"),
        (m(0.5, 0.0, f32::NAN), "gloss NaN"),
    ] {
        let e = bad.validate().unwrap_err();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn the_material_lobe_is_the_model_lobe() {
    let m = |gloss: f32| crate::scene::Phong {
        gloss,
        ..Default::default()
    };
    assert_eq!(m(0.0).phong_exponent(), 1.0);
    assert!((m(0.9).phong_exponent() - 10.0).abs() < 1e-5);
    assert_eq!(m(1.0).phong_exponent(), f32::INFINITY);
    assert_eq!(m(1.0).lobe(), crate::model::Lobe::Mirror);
}

/// Found by the structure-aware fuzzer: `ground.size = 3.4e38` made a ground with infinite
/// corners, which the renderers then refused without naming the key. The ground's reach and
/// `ground.height` are bounded like a camera coordinate (10⁹ m), naming the key.
#[test]
fn a_ground_beyond_f32_names_its_key() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.ply", tetra_ply_ascii(None));
    for (table, key) in [
        ("[ground]\nsize = 3.4e38\n", "ground.size"),
        ("[ground]\nsize = 1e12\n", "ground.size"),
        ("[ground]\nheight = 1e30\n", "ground.height"),
    ] {
        let path = write(
            dir.path(),
            "s.toml",
            format!("[[mesh]]\npath = \"t.ply\"\n{table}"),
        );
        let msg = load_scene(&path, &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(msg.contains(key) && msg.contains("s.toml"), "{msg}");
    }
    let path = write(
        dir.path(),
        "s.toml",
        "[[mesh]]\npath = \"t.ply\"\n[ground]\nsize = 1e6\n",
    );
    load_scene(&path, &Overrides::default()).unwrap();
}
