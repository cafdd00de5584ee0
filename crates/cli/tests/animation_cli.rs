//! `pemlight render --frames K` on scene-file animations: an OBJ sequence written by the test
//! renders one image per frame, and the frames differ as the mesh moves; a sequence with a
//! bad frame, or an unknown `--animation`, fails naming the file or the flag and writes
//! nothing; CesiumMan's walk (test data) renders a numbered sequence skinned on the GPU.
//! The renders need a GPU adapter (lavapipe in CI); without one they print why and pass,
//! unless `PEMLIGHT_REQUIRE_GPU` is set.

use std::path::Path;
use std::process::{Command, Output};

/// A tiny render: everything small, so that a frame takes milliseconds.
const TINY: &[&str] = &[
    "--size",
    "24x16",
    "--face",
    "8",
    "--lights",
    "2",
    "--shadow-map",
    "16",
    "--quiet",
];

fn pemlight(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args(args)
        .current_dir(dir)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A box whose top rises with `k`, as an OBJ frame (eight vertices, twelve triangles).
fn frame(k: usize) -> String {
    let h = 0.5 + 0.5 * k as f32;
    let mut s = String::new();
    for (x, y, z) in [
        (0., 0., 0.),
        (1., 0., 0.),
        (1., h, 0.),
        (0., h, 0.),
        (0., 0., 1.),
        (1., 0., 1.),
        (1., h, 1.),
        (0., h, 1.),
    ] {
        s += &format!("v {x} {y} {z}\n");
    }
    s += "f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n";
    s += "f 4 8 7\nf 4 7 3\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n";
    s
}

#[test]
fn an_obj_sequence_renders_one_image_per_frame() {
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    for k in 0..3 {
        std::fs::write(dir.path().join(format!("frames/box_{k:03}.obj")), frame(k)).unwrap();
    }
    let mut args = vec![
        "render",
        "--mesh",
        "frames/box_%03d.obj",
        "--frames",
        "3",
        "--camera",
        "3,2,4:0.5,0.5,0.5",
        "--out",
        "seq_%d.png",
    ];
    args.extend(TINY);
    let out = pemlight(dir.path(), &args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let read = |k: usize| std::fs::read(dir.path().join(format!("seq_{k}.exr"))).unwrap();
    let (a, b, c) = (read(0), read(1), read(2));
    assert!(a != b && b != c, "the frames follow the sequence");
}

#[test]
fn a_bad_frame_or_animation_fails_naming_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    std::fs::write(dir.path().join("frames/box_0.obj"), frame(0)).unwrap();
    std::fs::write(
        dir.path().join("frames/box_1.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let before = files_in(dir.path());
    let mut args = vec![
        "render",
        "--mesh",
        "frames",
        "--frames",
        "2",
        "--out",
        "seq_%d.png",
    ];
    args.extend(TINY);
    let out = pemlight(dir.path(), &args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("box_1.obj") && err.contains("same topology"),
        "{err}"
    );
    assert_eq!(files_in(dir.path()), before, "no output");

    let mut args = vec![
        "render",
        "--mesh",
        "frames/box_0.obj",
        "--animation",
        "walk",
    ];
    args.extend(TINY);
    let out = pemlight(dir.path(), &args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--animation") && err.contains("no animations"),
        "{err}"
    );
    assert_eq!(files_in(dir.path()), before, "no output");
}

#[test]
fn cesium_man_walks_through_a_numbered_sequence() {
    let Some(data) = pemlight_core::test_data::require(
        "pemlight::animation_cli::cesium_man_walks_through_a_numbered_sequence",
        &["mesh/CesiumMan.glb"],
    ) else {
        return;
    };
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mesh = data.join("mesh/CesiumMan.glb");
    let mesh = mesh.to_string_lossy();
    let mut args = vec![
        "render",
        "--mesh",
        &mesh,
        "--frames",
        "2",
        "--fps",
        "4",
        "--animation",
        "0",
        "--out",
        "walk_%02d.png",
        "--json",
        "walk.json",
    ];
    args.extend(TINY);
    let out = pemlight(dir.path(), &args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let a = std::fs::read(dir.path().join("walk_00.exr")).unwrap();
    let b = std::fs::read(dir.path().join("walk_01.exr")).unwrap();
    assert_ne!(a, b, "he moves between t = 0 and 0.25 s");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("walk.json")).unwrap()).unwrap();
    assert!(
        json["animation"]["duration_s"].as_f64().unwrap() > 0.5,
        "{json}"
    );
}
