//! Tests of material loading (issue 33): glTF materials with every texture, OBJ + MTL,
//! scene-file material keys, tangents on every mesh kind, and the bad-input rule (module
//! docs of [`super::gltf_file`]): each bad case is a small file written here, refused with
//! an error naming the file and the material (or warned about, with its fallback), without
//! a panic and without writing anything.

use super::test_assets::{write_textured_gltf, TEXTURED_GRID};
use super::texture::{ColorSpace, Filter, Wrap};
use super::*;
use glam::{Mat4, Vec2, Vec3};
use std::path::{Path, PathBuf};

/// Factors read from JSON or MTL text are exact in f32 or a rounding away (0.9 is not
/// exactly representable): 1e-6 is a few ulps of numbers of order 1.
const EPS: f32 = 1e-6;

fn load(path: &Path) -> (Vec<Mesh>, LoadReport) {
    load_mesh_file(path, Mat4::IDENTITY).unwrap()
}

/// The names of the files in `dir`, sorted (to check that a failed load wrote nothing).
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// Loads `path`, expecting an error whose message holds every one of `needles`; checks
/// that the folder is unchanged.
fn refused(path: &Path, needles: &[&str]) -> SceneError {
    let dir = path.parent().unwrap();
    let before = listing(dir);
    let e = match load_mesh_file(path, Mat4::IDENTITY) {
        Ok((m, _)) => panic!("{}: loaded {} mesh(es)", path.display(), m.len()),
        Err(e) => e,
    };
    let msg = e.to_string();
    for n in needles {
        assert!(msg.contains(n), "{n:?} missing from: {msg}");
    }
    assert_eq!(listing(dir), before, "a failed load wrote nothing");
    e
}

/// The textured asset with `edit` applied to its JSON (each `from` must occur), in a new
/// folder.
fn edited(edit: &[(&str, &str)]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let files = write_textured_gltf(dir.path()).unwrap();
    let mut json = std::fs::read_to_string(&files.gltf).unwrap();
    for (from, to) in edit {
        assert!(json.contains(from), "{from}");
        json = json.replacen(from, to, 1);
    }
    std::fs::write(&files.gltf, json).unwrap();
    (dir, files.gltf)
}

// ---------------------------------------------------------------------------------------
// glTF

#[test]
fn every_texture_kind_loads_with_its_channel_space_set_and_transform() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_textured_gltf(dir.path()).unwrap();
    let (meshes, report) = load(&files.gltf);
    assert_eq!(meshes.len(), 1);
    let m = &meshes[0];
    let n = (TEXTURED_GRID + 1) * (TEXTURED_GRID + 1);
    assert_eq!((m.uvs.len(), m.uvs1.len()), (n, n), "both sets read");
    assert_eq!(m.uvs1[n - 1], Vec2::splat(0.5));
    let p = *m.material.as_pbr().expect("glTF's model by default");
    assert_eq!(p.alpha_mode, AlphaMode::Mask { cutoff: 0.5 });
    assert_eq!((p.metallic, p.roughness), (1.0, 1.0));
    assert_eq!(p.normal_scale, 0.5);
    assert_eq!(p.occlusion_strength, 0.75);
    // emissiveFactor × emissiveStrength.
    assert!(
        (p.emissive - Vec3::new(4.0, 2.0, 1.0)).length() < EPS,
        "{}",
        p.emissive
    );
    assert!((p.sheen_color - Vec3::new(0.9, 0.8, 0.7)).length() < EPS);
    assert!((p.sheen_roughness - 0.6).abs() < EPS);
    let t = &m.textures;
    let base = t.base_color.as_ref().unwrap();
    assert_eq!(base.texture.color_space, ColorSpace::Srgb);
    assert_eq!(base.transform.scale, Vec2::splat(2.0));
    assert_eq!(base.transform.offset, Vec2::new(0.25, 0.0));
    // Alpha 0 in the image's left quarter.
    assert_eq!(base.texture.levels[0].texels[0][3], 0);
    let mr = t.metallic_roughness.as_ref().unwrap();
    let occ = t.occlusion.as_ref().unwrap();
    assert_eq!(mr.texture.color_space, ColorSpace::Linear);
    assert_eq!((mr.texcoord, occ.texcoord), (0, 1));
    assert!(
        std::sync::Arc::ptr_eq(&mr.texture, &occ.texture),
        "one image, one colour space: decoded once"
    );
    let sc = t.sheen_color.as_ref().unwrap();
    let sr = t.sheen_roughness.as_ref().unwrap();
    assert_eq!(
        (sc.texture.color_space, sr.texture.color_space),
        (ColorSpace::Srgb, ColorSpace::Linear),
        "one image in two colour spaces: decoded twice"
    );
    assert_eq!(
        (sc.sampler.wrap_u, sc.sampler.mag),
        (Wrap::ClampToEdge, Filter::Nearest)
    );
    // minFilter 9984 is NEAREST_MIPMAP_NEAREST.
    assert_eq!(
        (sc.sampler.min, sc.sampler.mipmap),
        (Filter::Nearest, Some(Filter::Nearest))
    );
    assert_eq!(
        base.sampler,
        texture::Sampler::DEFAULT,
        "no sampler: trilinear repeat"
    );
    assert_eq!(
        t.emissive.as_ref().unwrap().texture.color_space,
        ColorSpace::Srgb
    );
    // The normal texture: tangents generated along u with the bitangent up the image (v
    // grows downwards, the plane's y upwards): (1, 0, 0, +1).
    assert_eq!(
        t.normal.as_ref().unwrap().texture.color_space,
        ColorSpace::Linear
    );
    assert_eq!(m.tangents.len(), n);
    for tg in &m.tangents {
        assert!(
            (*tg - glam::Vec4::new(1.0, 0.0, 0.0, 1.0)).length() < 1e-5,
            "{tg}"
        );
    }
    assert_eq!(report.tangents_generated, n);
    assert!(report.unsupported.is_empty(), "{:?}", report.unsupported);
    m.validate().unwrap();
    // The surface there: base colour texel × factor, ORM channels, emission.
    let a = m.attributes_at(0, 0.3, 0.3);
    let surface::SurfacePoint::Pbr {
        point, occlusion, ..
    } = m.surface_at(&a, 0.0)
    else {
        panic!("a glTF point");
    };
    assert!((point.roughness - 160.0 / 255.0).abs() < 1e-5);
    assert!((point.metallic - 64.0 / 255.0).abs() < 1e-5);
    assert!((occlusion - (1.0 + 0.75 * (128.0 / 255.0 - 1.0))).abs() < 1e-5);
}

/// File tangents move like directions under the node transform and flip with a mirror.
#[test]
fn file_tangents_are_transformed_and_mirrors_flip_their_handedness() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_textured_gltf(dir.path()).unwrap();
    let n = (TEXTURED_GRID + 1) * (TEXTURED_GRID + 1);
    // Append n tangents (0, 1, 0, 1) to the buffer and mirror the node in x.
    let mut bin = std::fs::read(&files.bin).unwrap();
    let at = bin.len();
    for _ in 0..n {
        for c in [0.0f32, 1.0, 0.0, 1.0] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    std::fs::write(&files.bin, &bin).unwrap();
    let mut json = std::fs::read_to_string(&files.gltf).unwrap();
    json = json.replacen(
        &format!(r#""uri": "textured.bin", "byteLength": {at}"#),
        &format!(r#""uri": "textured.bin", "byteLength": {}"#, bin.len()),
        1,
    );
    json = json.replacen(
        r#""TEXCOORD_1": 3}"#,
        r#""TEXCOORD_1": 3, "TANGENT": 5}"#,
        1,
    );
    json = json.replacen(
        r#"{"mesh": 0, "name": "plane"}"#,
        r#"{"mesh": 0, "name": "plane", "scale": [-2.0, 1.0, 1.0]}"#,
        1,
    );
    json = json.replacen(
        "\n  ],\n  \"accessors\"",
        &format!(
            ",\n    {{\"buffer\": 0, \"byteOffset\": {at}, \"byteLength\": {}}}\n  ],\n  \"accessors\"",
            16 * n
        ),
        1,
    );
    json = json.replacen(
        r#""count": 96, "type": "SCALAR"}"#,
        &format!(
            r#""count": 96, "type": "SCALAR"}},
    {{"bufferView": 5, "componentType": 5126, "count": {n}, "type": "VEC4"}}"#
        ),
        1,
    );
    std::fs::write(&files.gltf, json).unwrap();
    let (m, report) = load(&files.gltf);
    assert_eq!(report.tangents_from_file, n, "{report:?}");
    for t in &m[0].tangents {
        assert_eq!(
            *t,
            glam::Vec4::new(0.0, 1.0, 0.0, -1.0),
            "mirrored: w flips"
        );
    }
}

#[test]
fn blend_is_a_warning_drawn_as_a_mask() {
    let (_d, path) = edited(&[(
        r#""alphaMode": "MASK", "alphaCutoff": 0.5"#,
        r#""alphaMode": "BLEND""#,
    )]);
    let (m, report) = load(&path);
    assert_eq!(report.unsupported_count("alphaMode BLEND"), 1);
    assert_eq!(m[0].material.alpha_mode(), AlphaMode::Mask { cutoff: 0.5 });
}

#[test]
fn a_third_texture_coordinate_set_is_a_warning_and_the_texture_left_out() {
    let (_d, path) = edited(&[(
        r#""emissiveTexture": {"index": 3}"#,
        r#""emissiveTexture": {"index": 3, "texCoord": 2}"#,
    )]);
    let (m, report) = load(&path);
    assert_eq!(
        report.unsupported_count("texture coordinates TEXCOORD_2"),
        1
    );
    assert!(m[0].textures.emissive.is_none());
    assert!(m[0].textures.base_color.is_some());
}

#[test]
fn missing_corrupt_unsupported_and_oversized_textures_are_errors() {
    // Missing.
    let (d, path) = edited(&[(r#"{"uri": "normal.png"}"#, r#"{"uri": "absent.png"}"#)]);
    let e = refused(&path, &["textured.gltf", "absent.png"]);
    assert!(matches!(e, SceneError::MissingTexture { .. }), "{e:?}");
    drop(d);
    // Corrupt: the PNG's bytes cut in half.
    let (d, path) = edited(&[]);
    let png = d.path().join("emissive.png");
    let bytes = std::fs::read(&png).unwrap();
    std::fs::write(&png, &bytes[..bytes.len() / 2]).unwrap();
    let e = refused(
        &path,
        &[
            "textured.gltf",
            "emissive.png",
            "emissiveTexture",
            "every texture",
        ],
    );
    assert!(matches!(e, SceneError::Texture { .. }), "{e:?}");
    // Unsupported kind: a GIF header.
    std::fs::write(&png, b"GIF89a\x01\x00\x01\x00\x00\x00\x00;").unwrap();
    let e = refused(&path, &["emissive.png", "unsupported image format Gif"]);
    assert!(matches!(e, SceneError::Texture { .. }), "{e:?}");
    // Beyond the pixel budget (a header declaring 2¹⁵ × 2¹⁵).
    std::fs::write(&png, crate::input::png_declaring(1 << 15, 1 << 15)).unwrap();
    let e = refused(&path, &["emissive.png", "32768"]);
    assert!(matches!(e, SceneError::Texture { .. }), "{e:?}");
}

#[test]
fn out_of_range_and_non_finite_factors_are_errors_naming_the_material() {
    for (from, to, needle) in [
        (
            r#""roughnessFactor": 1.0"#,
            r#""roughnessFactor": 1.5"#,
            "roughnessFactor",
        ),
        (
            r#""metallicFactor": 1.0"#,
            r#""metallicFactor": -0.5"#,
            "metallicFactor",
        ),
        (
            r#""baseColorFactor": [1.0, 1.0, 1.0, 1.0]"#,
            r#""baseColorFactor": [1.0, 1e39, 1.0, 1.0]"#,
            "baseColorFactor",
        ),
        (
            r#""strength": 0.75"#,
            r#""strength": 2"#,
            "occlusionTexture.strength",
        ),
        (
            r#""emissiveStrength": 4.0"#,
            r#""emissiveStrength": -1"#,
            "emissiveStrength",
        ),
        (
            r#""sheenRoughnessFactor": 0.6"#,
            r#""sheenRoughnessFactor": 7"#,
            "sheenRoughnessFactor",
        ),
        (r#""scale": 0.5"#, r#""scale": 1e39"#, "normalTexture.scale"),
    ] {
        let (_d, path) = edited(&[(from, to)]);
        let e = refused(&path, &["textured.gltf", "every texture", needle]);
        assert!(matches!(e, SceneError::Material { .. }), "{to}: {e:?}");
    }
}

#[test]
fn extensions_of_the_wrong_json_type_are_errors_naming_the_member() {
    for (from, to, needle) in [
        (
            r#""sheenColorFactor": [0.9, 0.8, 0.7]"#,
            r#""sheenColorFactor": "red""#,
            "KHR_materials_sheen.sheenColorFactor must be an array of 3 numbers, found a string",
        ),
        (
            r#""KHR_materials_sheen": {"#,
            r#""KHR_materials_sheen": 3, "unused": {"#,
            "KHR_materials_sheen must be an object, found a number",
        ),
        (
            r#""sheenColorTexture": {"index": 4}"#,
            r#""sheenColorTexture": {"index": 40}"#,
            "sheenColorTexture.index 40",
        ),
        (
            r#""sheenRoughnessTexture": {"index": 5}"#,
            r#""sheenRoughnessTexture": [5]"#,
            "sheenRoughnessTexture must be a textureInfo object",
        ),
        (
            r#"{"scale": [2.0, 2.0], "offset": [0.25, 0.0]}"#,
            r#"{"scale": 2.0, "offset": [0.25, 0.0]}"#,
            "baseColorTexture KHR_texture_transform.scale must be an array of 2 numbers",
        ),
        (
            r#""emissiveStrength": 4.0"#,
            r#""emissiveStrength": "bright""#,
            "emissiveStrength must be a number",
        ),
    ] {
        let (_d, path) = edited(&[(from, to)]);
        let e = refused(&path, &["textured.gltf", "every texture", needle]);
        assert!(matches!(e, SceneError::Material { .. }), "{to}: {e:?}");
    }
}

#[test]
fn textures_reading_sets_the_mesh_lacks_are_errors() {
    // The occlusion texture reads set 1, which the primitive no longer has.
    let (_d, path) = edited(&[(r#", "TEXCOORD_1": 3}"#, "}")]);
    refused(
        &path,
        &[
            "textured.gltf",
            "every texture",
            "occlusionTexture",
            "TEXCOORD_1",
        ],
    );
    // No set 0 at all: the normal texture cannot get tangents.
    let (_d, path) = edited(&[(r#""TEXCOORD_0": 2, "TEXCOORD_1": 3"#, r#""TEXCOORD_1": 3"#)]);
    refused(&path, &["textured.gltf", "every texture", "TEXCOORD_0"]);
}

#[test]
fn phong_in_the_scene_file_converts_a_gltf_material_reproducibly() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_textured_gltf(dir.path()).unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[[mesh]]\npath = \"textured.gltf\"\nmaterial = { model = \"phong\" }\n[ground]\nenabled = false\n",
    )
    .unwrap();
    let (s, _) = load_scene(&scene, &Overrides::default()).unwrap();
    let want = gltf_file::material_from_metallic_roughness(Vec3::ONE, 1.0, 1.0);
    assert_eq!(s.meshes[0].material, want);
    assert!(
        s.meshes[0].textures.base_color.is_some(),
        "kd × base colour"
    );
    drop(files);
}

// ---------------------------------------------------------------------------------------
// OBJ + MTL

/// A quad (two triangles) with texture coordinates in two groups of two materials.
const QUAD_OBJ: &str = "mtllib quad.mtl
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0
vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0 0\nvt 0 1
vn 0 0 1
usemtl cloth
f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1
usemtl metal
f 2/2/1 5/5/1 6/6/1\nf 2/2/1 6/6/1 3/3/1
";

fn obj_with(mtl: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("quad.obj"), QUAD_OBJ).unwrap();
    std::fs::write(dir.path().join("quad.mtl"), mtl).unwrap();
    let png = |texels: Vec<[u8; 4]>| test_assets::png_rgba(4, 4, &texels).unwrap();
    std::fs::write(dir.path().join("kd.png"), png(vec![[255, 128, 0, 255]; 16])).unwrap();
    std::fs::write(
        dir.path().join("n.png"),
        png(vec![[128, 128, 255, 255]; 16]),
    )
    .unwrap();
    // A height ramp to the right: grey.
    let ramp: Vec<[u8; 4]> = (0..16)
        .map(|k| {
            let v = (k % 4) as u8 * 60;
            [v, v, v, 255]
        })
        .collect();
    std::fs::write(dir.path().join("h.png"), png(ramp)).unwrap();
    std::fs::write(
        dir.path().join("a.png"),
        png((0..16)
            .map(|k| [255, 255, 255, if k % 4 < 2 { 0 } else { 255 }])
            .collect()),
    )
    .unwrap();
    let p = dir.path().join("quad.obj");
    (dir, p)
}

#[test]
fn mtl_materials_map_to_the_gltf_model_one_mesh_each() {
    let (_d, path) = obj_with(
        "newmtl cloth\nKd 0.5 0.25 1\nKs 0.5 0.5 0.5\nNs 30\nmap_Kd kd.png\nbump -bm 2 h.png\n\
         map_d a.png\nPs 0.4\nKe 0.1 0 0\nillum 2\n\
         newmtl metal\nKd 0 0 0\nKs 0.9 0.6 0.2\nPr 0.3\nnorm -bm 0.5 n.png\n",
    );
    let (m, report) = load(&path);
    assert_eq!(m.len(), 2, "one mesh per material");
    assert_eq!(m[0].name, "quad.obj (cloth)");
    let cloth = m[0].material.as_pbr().unwrap();
    assert_eq!(cloth.base_color, Vec3::new(0.5, 0.25, 1.0));
    assert_eq!(cloth.metallic, 0.0, "a bright Kd: a dielectric, Ks unused");
    // Ns 30: r = (2/32)^¼ = 0.5.
    assert!((cloth.roughness - 0.5).abs() < EPS, "{}", cloth.roughness);
    assert_eq!(cloth.sheen_color, Vec3::splat(0.4));
    assert_eq!(cloth.sheen_roughness, cloth.roughness);
    assert_eq!(cloth.emissive, Vec3::new(0.1, 0.0, 0.0));
    assert_eq!(cloth.alpha_mode, AlphaMode::Mask { cutoff: 0.5 });
    let base = m[0].textures.base_color.as_ref().unwrap();
    assert_eq!(base.texture.color_space, ColorSpace::Srgb);
    assert_eq!(
        base.texture.levels[0].texels[0],
        [255, 128, 0, 0],
        "map_d in alpha"
    );
    assert_eq!(base.texture.levels[0].texels[3], [255, 128, 0, 255]);
    // The grey bump is a height ramp rising to the right: its normals lean left (R < 128),
    // by −bm·∂h/∂x = −2·(60/255) per texel inside the ramp.
    let normal = m[0].textures.normal.as_ref().unwrap();
    let px = normal.texture.levels[0].texels[5];
    let slope = 2.0 * 60.0 / 255.0;
    let want = Vec3::new(-slope, 0.0, 1.0).normalize();
    assert!(
        (px[0] as f32 / 255.0 * 2.0 - 1.0 - want.x).abs() < 0.01,
        "{px:?}"
    );
    assert_eq!(cloth.normal_scale, 1.0, "bm went into the heights");
    assert!(
        !m[0].tangents.is_empty(),
        "tangents generated for the normal texture"
    );
    let metal = m[1].material.as_pbr().unwrap();
    assert_eq!(
        (metal.metallic, metal.base_color),
        (1.0, Vec3::new(0.9, 0.6, 0.2)),
        "black Kd, bright Ks: a metal"
    );
    assert_eq!(metal.roughness, 0.3);
    assert_eq!(metal.normal_scale, 0.5, "norm's -bm is its scale");
    assert_eq!(report.unsupported_count("MTL statement `illum`"), 1);
    assert_eq!(report.unsupported_count("MTL map_d (dissolve texture)"), 1);
}

#[test]
fn a_missing_mtl_is_a_warning_and_keeps_the_phong_default() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("q.obj");
    std::fs::write(&path, QUAD_OBJ).unwrap();
    let (m, report) = load(&path);
    assert_eq!(m.len(), 1, "without materials, one mesh");
    assert_eq!(m[0].material, Material::default());
    assert_eq!(
        report.unsupported_count("missing OBJ material library (mtllib)"),
        1
    );
}

#[test]
fn bad_mtl_files_are_errors_naming_file_line_and_material() {
    for (mtl, needles) in [
        (
            "newmtl cloth\nKd nan 0 0\n",
            vec![
                "quad.mtl",
                "cloth",
                "line 2",
                "'nan' is not a finite number",
            ],
        ),
        (
            "newmtl cloth\nKd 2 0 0\n",
            vec!["quad.mtl", "cloth", "`Kd`", "[0, 1]"],
        ),
        (
            "newmtl cloth\nPr 0.5 0.5\n",
            vec!["quad.mtl", "cloth", "`Pr` takes one number"],
        ),
        (
            "newmtl cloth\nmap_Kd absent.png\n",
            vec!["quad.mtl", "absent.png"],
        ),
        (
            "newmtl cloth\nmap_Kd ../outside.png\n",
            vec!["quad.mtl", "cloth", "outside.png"],
        ),
        ("newmtl cloth\nbump -bm\n", vec!["quad.mtl", "cloth", "-bm"]),
    ] {
        let (_d, path) = obj_with(mtl);
        refused(&path, &needles);
    }
    // A library outside the folder.
    let (d, path) = obj_with("newmtl cloth\n");
    std::fs::write(
        &path,
        QUAD_OBJ.replace("mtllib quad.mtl", "mtllib ../x.mtl"),
    )
    .unwrap();
    let e = refused(&path, &["quad.obj", "../x.mtl"]);
    assert!(matches!(e, SceneError::Confined { .. }), "{e:?}");
    drop(d);
}

#[test]
fn a_sequence_with_a_normal_texture_gets_tangents_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let mtl = "newmtl cloth\nnorm n.png\n";
    std::fs::write(frames.join("quad.mtl"), mtl).unwrap();
    std::fs::write(
        frames.join("n.png"),
        test_assets::png_rgba(1, 1, &[[128, 128, 255, 255]]).unwrap(),
    )
    .unwrap();
    // Frame 1: the quad turned a quarter about z (tangents turn with it).
    let turned = QUAD_OBJ.replace(
        "v 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0",
        "v 0 1 0\nv -1 1 0\nv -1 0 0\nv 0 2 0\nv -1 2 0",
    );
    std::fs::write(frames.join("f_0.obj"), QUAD_OBJ).unwrap();
    std::fs::write(frames.join("f_1.obj"), turned).unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[[mesh]]\npath = \"frames/f_%d.obj\"\n[ground]\nenabled = false\n",
    )
    .unwrap();
    let (s, _) = load_scene(&scene, &Overrides::default()).unwrap();
    assert!(!s.meshes[0].tangents.is_empty());
    let t0 = s.meshes[0].tangents[0];
    let updates = s.pose(None, 1.0 / 24.0).unwrap();
    let MeshUpdate::Vertices {
        tangents: Some(t), ..
    } = &updates[0]
    else {
        panic!("a sequence frame with tangents: {updates:?}");
    };
    assert_eq!(t.len(), s.meshes[0].positions.len());
    // u ran along +x; turned a quarter it runs along +y.
    assert!((t0.truncate() - Vec3::X).length() < 1e-5, "{t0}");
    assert!((t[0].truncate() - Vec3::Y).length() < 1e-5, "{}", t[0]);
}

// ---------------------------------------------------------------------------------------
// Scene files

#[test]
fn scene_file_gltf_keys_and_textures_on_a_garment_like_obj() {
    let dir = tempfile::tempdir().unwrap();
    let obj = QUAD_OBJ.replace("mtllib quad.mtl\n", "");
    std::fs::write(dir.path().join("g.obj"), obj).unwrap();
    test_assets::write_fabric_weave_png(&dir.path().join("weave.png")).unwrap();
    let scene = dir.path().join("s.toml");
    let write = |material: &str| {
        std::fs::write(
            &scene,
            format!("[[mesh]]\npath = \"g.obj\"\nmaterial = {{ {material} }}\n[ground]\nenabled = false\n"),
        )
        .unwrap()
    };
    write("model = \"gltf\", base_color = [0.6, 0.1, 0.1], roughness = 0.8, sheen_color = 0.5, sheen_roughness = 0.4, normal_texture = \"weave.png\", uv_scale = 24");
    let (s, _) = load_scene(&scene, &Overrides::default()).unwrap();
    let m = &s.meshes[0];
    let p = m.material.as_pbr().unwrap();
    assert_eq!(
        (p.base_color, p.roughness, p.metallic),
        (Vec3::new(0.6, 0.1, 0.1), 0.8, 0.0)
    );
    assert_eq!((p.sheen_color, p.sheen_roughness), (Vec3::splat(0.5), 0.4));
    let n = m.textures.normal.as_ref().unwrap();
    assert_eq!(n.transform.scale, Vec2::splat(24.0));
    assert_eq!(m.tangents.len(), m.positions.len());
    m.validate().unwrap();
    // A gltf key on the phong default names the key and the model to set.
    write("roughness = 0.5");
    let e = load_scene(&scene, &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mesh[0].material.roughness") && e.contains("model = \"gltf\""),
        "{e}"
    );
    // A phong key on a glTF material.
    write("model = \"gltf\", kd = 0.5");
    let e = load_scene(&scene, &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mesh[0].material.kd") && e.contains("model = \"phong\""),
        "{e}"
    );
    // Ranges and NaN, naming the key.
    for (m, key) in [
        ("model = \"gltf\", base_color = 1.5", "base_color"),
        ("model = \"gltf\", metallic = nan", "metallic"),
        (
            "model = \"gltf\", emissive_strength = -1",
            "emissive_strength",
        ),
        ("model = \"gltf\", alpha_cutoff = 2", "alpha_cutoff"),
        ("model = \"gltf\", uv_scale = 0", "uv_scale"),
    ] {
        write(m);
        let e = load_scene(&scene, &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("mesh[0].material.{key}")), "{m}: {e}");
    }
    // A texture that does not exist names the scene file and the texture.
    write("model = \"gltf\", base_color_texture = \"nope.png\"");
    let e = load_scene(&scene, &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("s.toml") && e.contains("nope.png"), "{e}");
}

/// The fabric weave tiles (the height is periodic) and the committed PNG is what the
/// generator makes, so that it can be regenerated.
#[test]
fn the_fabric_weave_tiles_and_matches_the_committed_png() {
    for (u, v) in [(0.1, 0.2), (0.37, 0.91), (0.0, 0.5)] {
        let h = test_assets::weave_height(u, v, 8);
        assert!((h - test_assets::weave_height(u + 1.0, v, 8)).abs() < 1e-4);
        assert!((h - test_assets::weave_height(u, v + 1.0, 8)).abs() < 1e-4);
    }
    let (size, threads, strength) = test_assets::FABRIC_WEAVE;
    let map = test_assets::fabric_weave_normal_map(size, threads, strength);
    // Not flat: the threads tilt the normals both ways.
    assert!(map.iter().any(|p| p[0] < 100) && map.iter().any(|p| p[0] > 156));
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/fabric_weave.png");
    let img = image::open(&committed).unwrap().to_rgba8();
    assert_eq!((img.width() as usize, img.height() as usize), (size, size));
    let same = img.pixels().zip(&map).all(|(a, b)| a.0 == *b);
    assert!(same, "regenerate with test_assets::write_fabric_weave_png");
}

/// The garment scene of the eval loads (with the data), its weave on the garment.
#[test]
fn the_fabric_tshirt_scene_loads() {
    let Some(data) = crate::test_data::require(
        "pemlight-core::scene::loader_tests::the_fabric_tshirt_scene_loads",
        &["mesh/tshirt.obj"],
    ) else {
        return;
    };
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let text = std::fs::read_to_string(scenes.join("fabric_tshirt.toml")).unwrap();
    // The data folder may lie elsewhere than beside the repository: point the copy at it.
    let text = text
        .replace(
            "../../shared/data/mesh/tshirt.obj",
            &data.join("mesh/tshirt.obj").display().to_string(),
        )
        .replace(
            "\"fabric_weave.png\"",
            &format!(
                "{:?}",
                scenes.join("fabric_weave.png").display().to_string()
            ),
        );
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("fabric_tshirt.toml");
    std::fs::write(&scene, text).unwrap();
    let (s, _) = load_scene(&scene, &Overrides::default()).unwrap();
    let m = &s.meshes[0];
    assert!(m.textures.normal.is_some() && m.tangents.len() == m.positions.len());
    m.validate().unwrap();
}

/// Writes `scenes/fabric_weave.png` from the generator (run with `--ignored` after changing
/// [`test_assets::FABRIC_WEAVE`] or the weave).
#[test]
#[ignore]
fn regenerate_fabric_weave_png() {
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/fabric_weave.png");
    test_assets::write_fabric_weave_png(&committed).unwrap();
}
