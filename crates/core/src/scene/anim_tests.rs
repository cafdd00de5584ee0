//! glTF skins, morph targets and animations read from small files written by the tests,
//! mesh sequences in a temporary folder, and the real skinned figures of the test data.

use super::file::{build_scene, Overrides, SceneDesc};
use super::load::load_mesh_file;
use super::*;
use glam::{Mat4, Quat, Vec3};
use std::path::{Path, PathBuf};

/// Tolerance on hand-derived positions, metres: f32 rounding of values of order 1 through
/// a quaternion, two matrix products and the blend (a few 2⁻²⁴ each).
const EPS: f32 = 1e-5;

fn b64(data: &[u8]) -> String {
    base64::encode(data)
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Knobs of [`skinned_gltf`]: what goes wrong, and how node 1 is interpolated.
#[derive(Clone, Copy)]
struct Knobs {
    interpolation: &'static str,
    joint_of_top: u16,
    weight_of_top: f32,
    /// Scale of joint 1's inverse bind matrix (1: the bind pose above).
    ibm_scale: f32,
}

const GOOD: Knobs = Knobs {
    interpolation: "LINEAR",
    joint_of_top: 1,
    weight_of_top: 1.0,
    ibm_scale: 1.0,
};

/// A quad of four vertices, (0,0,0) and (1,0,0) bound to joint 0 (node 0 at the origin),
/// (0,2,0) and (1,2,0) to joint 1 (node 1, one metre above node 0; inverse bind matrix: one
/// metre down). The skinned mesh's own node is translated by (5,5,5), which glTF says to
/// ignore. Animation "bend" turns node 1 from 0 to 90° about +Z in one second.
fn skinned_gltf(k: Knobs) -> String {
    let mut bin = Vec::new();
    let positions = f32s(&[0., 0., 0., 1., 0., 0., 0., 2., 0., 1., 2., 0.]);
    let j = k.joint_of_top;
    let joints: Vec<u8> = [0u16, 0, 0, 0, 0, 0, 0, 0, j, 0, 0, 0, j, 0, 0, 0]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let w = k.weight_of_top;
    let weights = f32s(&[1., 0., 0., 0., 1., 0., 0., 0., w, 0., 0., 0., w, 0., 0., 0.]);
    let indices: Vec<u8> = [0u16, 1, 2, 1, 3, 2]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let mut ibm = Mat4::IDENTITY.to_cols_array().to_vec();
    ibm.extend(
        (Mat4::from_scale(Vec3::splat(k.ibm_scale)) * Mat4::from_translation(-Vec3::Y))
            .to_cols_array(),
    );
    let ibm = f32s(&ibm);
    let times = f32s(&[0.0, 1.0]);
    let q = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    let rotations = f32s(&[0., 0., 0., 1., q.x, q.y, q.z, q.w]);
    let mut views = Vec::new();
    for part in [
        &positions, &joints, &weights, &indices, &ibm, &times, &rotations,
    ] {
        views.push(format!(
            r#"{{"buffer": 0, "byteOffset": {}, "byteLength": {}}}"#,
            bin.len(),
            part.len()
        ));
        bin.extend_from_slice(part);
    }
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 2]}}],
  "nodes": [
    {{"name": "hip", "children": [1]}},
    {{"name": "knee", "translation": [0, 1, 0]}},
    {{"name": "body", "translation": [5, 5, 5], "mesh": 0, "skin": 0}}
  ],
  "meshes": [{{"name": "quad", "primitives": [{{
    "attributes": {{"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}}, "indices": 3}}]}}],
  "skins": [{{"joints": [0, 1], "inverseBindMatrices": 4}}],
  "animations": [{{"name": "bend", "channels": [{{"sampler": 0,
    "target": {{"node": 1, "path": "rotation"}}}}],
    "samplers": [{{"input": 5, "output": 6, "interpolation": "{interp}"}}]}}],
  "buffers": [{{"uri": "data:application/octet-stream;base64,{data}", "byteLength": {len}}}],
  "bufferViews": [{views}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 2, 0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 4, "type": "VEC4"}},
    {{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC4"}},
    {{"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}},
    {{"bufferView": 4, "componentType": 5126, "count": 2, "type": "MAT4"}},
    {{"bufferView": 5, "componentType": 5126, "count": 2, "type": "SCALAR",
      "min": [0], "max": [1]}},
    {{"bufferView": 6, "componentType": 5126, "count": 2, "type": "VEC4"}}
  ]
}}"#,
        interp = k.interpolation,
        data = b64(&bin),
        len = bin.len(),
        views = views.join(", "),
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn scene_of(path: &Path, time: f32, animation: Option<&str>) -> Result<Scene, SceneError> {
    let o = Overrides {
        mesh: Some(path.to_path_buf()),
        time: Some(time),
        animation: animation.map(str::to_string),
        ground: Some(false),
        ..Overrides::default()
    };
    build_scene(SceneDesc::default(), Path::new("."), &o).map(|(s, _)| s)
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < EPS
}

/// The rest pose ignores the mesh node's own translation; at t = 0.5 s the knee has turned
/// 45°: (0, 2, 0), one metre above it, goes to (−sin 45°, 1 + cos 45°, 0) and (1, 2, 0)
/// to (cos 45° − sin 45°, 1 + sin 45° + cos 45°, 0) = (0, 1 + √2, 0). The computed normal
/// of the quad, +Z, stays +Z under a turn about Z.
#[test]
fn a_skinned_gltf_is_posed_at_the_asked_time() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "skin.gltf", &skinned_gltf(GOOD));
    let (rest, report) = load_mesh_file(&path, Mat4::IDENTITY).unwrap();
    assert!(report.unsupported.is_empty(), "{:?}", report.unsupported);
    assert!(
        close(rest[0].positions[2], Vec3::new(0.0, 2.0, 0.0)),
        "{}",
        rest[0].positions[2]
    );

    let scene = scene_of(&path, 0.5, None).unwrap();
    let a = scene.animations();
    assert_eq!(a.len(), 1);
    assert_eq!((a[0].name.as_str(), a[0].duration), ("bend", 1.0));
    assert_eq!(scene.motion.selected, Some(0));
    let m = &scene.meshes[0];
    let h = std::f32::consts::FRAC_1_SQRT_2;
    assert!(close(m.positions[0], Vec3::ZERO), "{}", m.positions[0]);
    assert!(
        close(m.positions[2], Vec3::new(-h, 1.0 + h, 0.0)),
        "{}",
        m.positions[2]
    );
    assert!(
        close(m.positions[3], Vec3::new(0.0, 1.0 + 2.0 * h, 0.0)),
        "{}",
        m.positions[3]
    );
    assert!(
        m.normals.iter().all(|n| close(*n, Vec3::Z)),
        "{:?}",
        m.normals
    );
    // The same through the scene's API, and the GPU's inputs give the same on the CPU.
    let posed = scene.posed_vertices(Some(0), 0.5).unwrap();
    assert_eq!(posed.len(), 1);
    assert_eq!(posed[0].1, m.positions);
    // Looping: t = 1.5 s of a 1 s animation is t = 0.5 s.
    assert_eq!(
        scene.posed_vertices(Some(0), 1.5).unwrap()[0].1,
        m.positions
    );
    // A scene file's caller transform moves the posed figure as a whole.
    let (moved, _) = load_mesh_file(&path, Mat4::from_translation(Vec3::X)).unwrap();
    assert!(close(moved[0].positions[2], Vec3::new(1.0, 2.0, 0.0)));
}

/// STEP keeps the first key (the rest rotation) until t = 1 s.
#[test]
fn step_interpolation_from_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let k = Knobs {
        interpolation: "STEP",
        ..GOOD
    };
    let path = write(dir.path(), "step.gltf", &skinned_gltf(k));
    let scene = scene_of(&path, 0.9, None).unwrap();
    assert!(close(
        scene.meshes[0].positions[2],
        Vec3::new(0.0, 2.0, 0.0)
    ));
}

/// `--animation` takes a name or an index; an unknown one names the flag and lists the
/// animations there are.
#[test]
fn animations_are_chosen_by_name_or_index() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "skin.gltf", &skinned_gltf(GOOD));
    assert_eq!(
        scene_of(&path, 0.0, Some("bend")).unwrap().motion.selected,
        Some(0)
    );
    assert_eq!(
        scene_of(&path, 0.0, Some("0")).unwrap().motion.selected,
        Some(0)
    );
    for bad in ["walk", "3"] {
        let e = scene_of(&path, 0.0, Some(bad)).unwrap_err().to_string();
        assert!(e.contains("--animation") && e.contains("\"bend\""), "{e}");
    }
    let e = build_scene(
        SceneDesc::default(),
        Path::new("."),
        &Overrides {
            animation: Some("x".into()),
            ..Overrides::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--animation") && e.contains("built-in"), "{e}");
}

/// A joint index beyond the skin, NaN weights and all-zero weights are errors naming the
/// file and the vertex; weights summing to 0.5 are divided by their sum and counted.
#[test]
fn bad_skins_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (5u16, 1.0f32, "joint index 5"),
        (1, f32::NAN, "NaN"),
        (1, 0.0, "all 0"),
    ];
    for (joint, weight, expected) in cases {
        let k = Knobs {
            joint_of_top: joint,
            weight_of_top: weight,
            ..GOOD
        };
        let path = write(dir.path(), "bad.gltf", &skinned_gltf(k));
        let e = load_mesh_file(&path, Mat4::IDENTITY)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.gltf") && e.contains("vertex 2") && e.contains(expected),
            "{e}"
        );
    }
    let k = Knobs {
        weight_of_top: 0.5,
        ..GOOD
    };
    let path = write(dir.path(), "half.gltf", &skinned_gltf(k));
    let (m, report) = load_mesh_file(&path, Mat4::IDENTITY).unwrap();
    assert_eq!(report.weights_normalised, 2);
    assert!(close(m[0].positions[2], Vec3::new(0.0, 2.0, 0.0)));
}

/// Animation channel targets that the `gltf` crate's validation leaves unchecked (and its
/// getters unwrap): an invalid `path` and a `node` out of range are errors naming the file
/// and the element by its JSON path.
#[test]
fn bad_channel_targets_are_errors_naming_the_element() {
    let dir = tempfile::tempdir().unwrap();
    let target = r#""target": {"node": 1, "path": "rotation"}"#;
    let cases = [
        (
            r#""target": {"node": 9, "path": "rotation"}"#,
            "animations[0].channels[0].target.node 9: the file has 3 nodes (0 to 2)",
        ),
        (
            r#""target": {"node": 1, "path": "colour"}"#,
            "animations[0].channels[0].target.path: not one of translation, rotation, scale, weights",
        ),
    ];
    for (replacement, expected) in cases {
        let text = skinned_gltf(GOOD).replace(target, replacement);
        assert_ne!(text, skinned_gltf(GOOD));
        let path = write(dir.path(), "target.gltf", &text);
        let e = load_mesh_file(&path, Mat4::IDENTITY)
            .unwrap_err()
            .to_string();
        assert!(e.contains("target.gltf") && e.contains(expected), "{e}");
    }
    // No nodes at all (the hostile file's case), checked without the gltf crate's getters.
    let root: gltf::json::Root = serde_json::from_str(
        r#"{"asset": {"version": "2.0"}, "accessors": [], "animations": [{"channels":
            [{"sampler": 0, "target": {"node": 9, "path": "scale"}}], "samplers":
            [{"input": 0, "output": 0}]}]}"#,
    )
    .unwrap();
    let e = super::gltf_anim::check_channels(&root).unwrap_err();
    assert_eq!(
        e,
        "animations[0].channels[0].target.node 9: the file has no nodes"
    );
}

/// A skin whose inverse bind matrix scales by 10³⁷ (the hostile file's) would pose to zero
/// normals: it is refused, naming the file, the skin and the matrix; 10⁶ still loads, with
/// unit normals.
#[test]
fn a_huge_inverse_bind_matrix_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let k = Knobs {
        ibm_scale: 1e37,
        ..GOOD
    };
    let path = write(dir.path(), "huge.gltf", &skinned_gltf(k));
    let e = load_mesh_file(&path, Mat4::IDENTITY)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("huge.gltf") && e.contains("skin 0") && e.contains("inverse bind matrix 1"),
        "{e}"
    );
    let k = Knobs {
        ibm_scale: 1e6,
        ..GOOD
    };
    let path = write(dir.path(), "large.gltf", &skinned_gltf(k));
    let (m, _) = load_mesh_file(&path, Mat4::IDENTITY).unwrap();
    for n in &m[0].normals {
        assert!((n.length() - 1.0).abs() < 1e-5, "{n}");
    }
}

/// An animation that scales a joint beyond the normal transform's range at some time: the
/// pose at that time is an error naming the file and the time; earlier poses are fine.
#[test]
fn a_pose_beyond_the_normal_range_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "grow.gltf", &skinned_gltf(GOOD));
    let mut scene = scene_of(&path, 0.0, None).unwrap();
    // Replace the rig's animation by one that scales the knee from 1 to 10¹² over a second.
    let rig = std::sync::Arc::make_mut(&mut scene.motion.rigs[0]);
    rig.animations[0].channels[0] = crate::anim::Channel {
        node: 1,
        property: crate::anim::Property::Scale,
        sampler: crate::anim::Sampler {
            times: vec![0.0, 1.0],
            values: vec![1.0, 1.0, 1.0, 1e12, 1e12, 1e12],
            width: 3,
            interpolation: crate::anim::Interpolation::Linear,
        },
    };
    assert!(scene.pose(Some(0), 0.0).is_ok());
    let e = scene.pose(Some(0), 0.99).unwrap_err().to_string();
    assert!(
        e.contains("grow.gltf") && e.contains("t = 0.99 s") && e.contains("2^60"),
        "{e}"
    );
}

/// A corrupt animation (a key-time accessor of the wrong type) is an error naming the file.
#[test]
fn a_corrupt_animation_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let text = skinned_gltf(GOOD).replace(
        r#""componentType": 5126, "count": 2, "type": "SCALAR""#,
        r#""componentType": 5123, "count": 2, "type": "SCALAR""#,
    );
    let path = write(dir.path(), "corrupt.gltf", &text);
    let e = load_mesh_file(&path, Mat4::IDENTITY)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("corrupt.gltf") && e.contains("animation 0") && e.contains("input"),
        "{e}"
    );
}

/// A triangle with one morph target moving vertex 0 by (0, 0, 2) and the mesh's default
/// weight 0.5: vertex 0 sits at z = 1 (no animation needed).
#[test]
fn a_morph_target_at_its_default_weight() {
    let mut bin = f32s(&[0., 0., 0., 1., 0., 0., 0., 1., 0.]);
    bin.extend(f32s(&[0., 0., 2., 0., 0., 0., 0., 0., 0.]));
    let text = format!(
        r#"{{
  "asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0}}],
  "meshes": [{{"weights": [0.5], "primitives": [{{"attributes": {{"POSITION": 0}},
    "targets": [{{"POSITION": 1}}]}}]}}],
  "buffers": [{{"uri": "data:application/octet-stream;base64,{}", "byteLength": 72}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 36}},
    {{"buffer": 0, "byteOffset": 36, "byteLength": 36}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3",
      "min": [0, 0, 0], "max": [0, 0, 2]}}
  ]
}}"#,
        b64(&bin)
    );
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "morph.gltf", &text);
    let (m, report) = load_mesh_file(&path, Mat4::IDENTITY).unwrap();
    assert!(report.unsupported.is_empty(), "{:?}", report.unsupported);
    assert!(
        close(m[0].positions[0], Vec3::new(0.0, 0.0, 1.0)),
        "{}",
        m[0].positions[0]
    );
    assert!(close(m[0].positions[1], Vec3::X));
}

/// A small OBJ frame: a triangle whose apex is at height `h`, optionally with a fourth,
/// extra vertex.
fn frame_obj(h: f32, extra: bool) -> String {
    let mut s = format!("v 0 0 0\nv 1 0 0\nv 0 {h} 0\n");
    if extra {
        s.push_str("v 1 1 0\nf 2 4 3\n");
    }
    s.push_str("f 1 2 3\n");
    s
}

fn sequence_scene(spec: &Path, time: f32, fps: Option<f32>) -> Result<Scene, SceneError> {
    let o = Overrides {
        mesh: Some(spec.to_path_buf()),
        time: Some(time),
        sequence_fps: fps,
        ground: Some(false),
        ..Overrides::default()
    };
    build_scene(SceneDesc::default(), Path::new("."), &o).map(|(s, _)| s)
}

/// A `%04d` pattern and a folder give the same frames; frame k shows from k/fps on, looping;
/// the ignored file beside them does not count.
#[test]
fn obj_sequences_play_by_pattern_and_by_folder() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    for k in 0..3 {
        write(
            &frames,
            &format!("shirt_{k:04}.obj"),
            &frame_obj(1.0 + k as f32, false),
        );
    }
    write(&frames, "notes.txt", "not a frame");
    let pattern = frames.join("shirt_%04d.obj");
    for spec in [&pattern, &frames] {
        for (t, fps, h) in [
            (0.0, None, 1.0),
            (1.0 / 24.0, None, 2.0),
            (0.75, Some(2.0), 2.0),
        ] {
            let s = sequence_scene(spec, t, fps).unwrap();
            assert!(
                close(s.meshes[0].positions[2], Vec3::new(0.0, h, 0.0)),
                "{} at {t}: {}",
                spec.display(),
                s.meshes[0].positions[2]
            );
            assert!(close(s.meshes[0].normals[0], Vec3::Z));
        }
        let s = sequence_scene(spec, 0.0, None).unwrap();
        let seq = &s.motion.sequences[0].sequence;
        assert_eq!(seq.len(), 3);
        assert_eq!(seq.frame_at(3.0 / 24.0), 0, "loops");
        // Through the scene's API at frame 2.
        let v = s.posed_vertices(None, 2.0 / 24.0).unwrap();
        assert!(close(v[0].1[2], Vec3::new(0.0, 3.0, 0.0)));
    }
}

/// A frame with another topology, a missing frame number, an empty pattern and a bad rate
/// are errors naming the file or the flag.
#[test]
fn bad_sequences_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    std::fs::create_dir(&a).unwrap();
    write(&a, "f_0.obj", &frame_obj(1.0, false));
    write(&a, "f_1.obj", &frame_obj(1.0, true));
    let e = sequence_scene(&a.join("f_%d.obj"), 0.0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("f_1.obj") && e.contains("same topology"), "{e}");

    let b = dir.path().join("b");
    std::fs::create_dir(&b).unwrap();
    write(&b, "f_0.obj", &frame_obj(1.0, false));
    write(&b, "f_2.obj", &frame_obj(1.0, false));
    let e = sequence_scene(&b.join("f_%d.obj"), 0.0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 1 is missing"), "{e}");

    let e = sequence_scene(&b.join("g_%d.obj"), 0.0, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("g_%d.obj") && e.contains("no frame files"),
        "{e}"
    );

    let e = sequence_scene(&b, 0.0, Some(0.0)).unwrap_err().to_string();
    assert!(e.contains("--sequence-fps"), "{e}");

    // Other triangles with the same counts.
    let c = dir.path().join("c");
    std::fs::create_dir(&c).unwrap();
    write(&c, "f_0.obj", &frame_obj(1.0, true));
    write(
        &c,
        "f_1.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4\nf 1 2 3\n",
    );
    let e = sequence_scene(&c, 0.0, None).unwrap_err().to_string();
    assert!(e.contains("f_1.obj") && e.contains("same triangles"), "{e}");
}

fn data_mesh(test: &str, file: &str) -> Option<PathBuf> {
    crate::test_data::require(
        &format!("pemlight-core::scene::anim_tests::{test}"),
        &[&format!("mesh/{file}")],
    )
    .map(|d| d.join("mesh").join(file))
}

/// Bounds of a scene's meshes.
fn extent(s: &Scene) -> Aabb {
    s.bounds()
}

/// CesiumMan's walk at t = 0.5 s: every vertex finite and changed from the rest pose, the
/// figure still about as tall as at rest (a walking man: between 0.8 and 1.2 of his rest
/// height, and no wider than that height), normals of unit length.
#[test]
fn real_cesium_man_walks() {
    let Some(path) = data_mesh("real_cesium_man_walks", "CesiumMan.glb") else {
        return;
    };
    let rest = scene_of(&path, 0.0, None).unwrap();
    assert_eq!(rest.animations().len(), 1);
    let d = rest.animations()[0].duration;
    assert!(d > 0.5 && d < 10.0, "{d}");
    let walk = scene_of(&path, 0.5, None).unwrap();
    let (a, b) = (&rest.meshes[0], &walk.meshes[0]);
    assert!(b.positions.iter().all(|p| p.is_finite()));
    assert!(b.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-4));
    let moved = a
        .positions
        .iter()
        .zip(&b.positions)
        .filter(|(p, q)| (**p - **q).length() > 1e-4)
        .count();
    assert!(
        moved > a.positions.len() / 2,
        "{moved} of {} moved",
        a.positions.len()
    );
    let (ea, eb) = (extent(&rest).extent(), extent(&walk).extent());
    assert!(ea.y > ea.x && ea.y > ea.z, "standing: {ea}");
    assert!(eb.y > 0.8 * ea.y && eb.y < 1.2 * ea.y, "{eb} vs {ea}");
    assert!(eb.x < ea.y && eb.z < ea.y, "{eb} vs {ea}");
}

/// Fox has three animations, chosen by name; each gives finite vertices, and the pose
/// bounds the GPU path uses hold every CPU-skinned vertex.
#[test]
fn real_fox_animations_by_name_with_bounds() {
    let Some(path) = data_mesh("real_fox_animations_by_name_with_bounds", "Fox.glb") else {
        return;
    };
    let scene = scene_of(&path, 0.0, None).unwrap();
    assert_eq!(scene.animations().len(), 3);
    for (i, a) in scene.animations().iter().enumerate() {
        let s = scene_of(&path, 0.3, Some(&a.name)).unwrap();
        assert_eq!(s.motion.selected, Some(i));
        for u in s.pose(Some(i), 0.3).unwrap() {
            let MeshUpdate::Skinned { mesh, pose } = u else {
                panic!("the fox is skinned")
            };
            let d = &s
                .motion
                .skinned
                .iter()
                .find(|m| m.mesh == mesh)
                .unwrap()
                .deformer;
            let (p, _) = crate::anim::skin_vertices(d, &pose);
            let pad = 1e-4 * pose.bounds.extent().length();
            for q in p {
                assert!(q.is_finite());
                assert!(
                    pose.bounds.min.cmple(q + pad).all() && pose.bounds.max.cmpge(q - pad).all()
                );
            }
        }
    }
}

/// RiggedSimple's one animation moves it; its vertices stay finite.
#[test]
fn real_rigged_simple_moves() {
    let Some(path) = data_mesh("real_rigged_simple_moves", "RiggedSimple.glb") else {
        return;
    };
    let s0 = scene_of(&path, 0.0, None).unwrap();
    let d = s0.animations()[0].duration;
    let s1 = scene_of(&path, 0.37 * d, None).unwrap();
    assert!(s1.meshes[0].positions.iter().all(|p| p.is_finite()));
    assert_ne!(s0.meshes[0].positions, s1.meshes[0].positions);
}
