//! The edges of every run: each numeric flag of each subcommand bounded, with an error that
//! names it; a request the device cannot hold blames the flag that asked for it; two
//! identical renders give byte-identical files; and no `.partial` file outlives a run, not
//! even one left by a killed run.
//!
//! The render tests need a GPU adapter (lavapipe in CI); without one they print why and pass,
//! unless `PEMLIGHT_REQUIRE_GPU` is set. The flag table needs none: every bound is checked
//! before a device is opened.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// Longest a refused flag may take to be refused: the checks run before any work (no
/// device, no file), so a run that takes longer has started allocating or computing.
const REFUSAL_TIME: Duration = Duration::from_secs(10);

/// A tiny scene for the render runs.
const TINY: &[&str] = &[
    "--size",
    "16x12",
    "--face",
    "8",
    "--lights",
    "1",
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

/// Every numeric flag of every subcommand, at a value far beyond its range (or just
/// outside it), with the flag its error must name. Huge values are the dangerous ones: before
/// the bounds, several of these allocated gigabytes, spawned a million threads or ran for
/// days.
const OUT_OF_RANGE: &[(&str, &[&str])] = &[
    (
        "--frames",
        &["render", "--frames", "100000000000", "--out", "f_%d.png"],
    ),
    ("--fps", &["render", "--fps", "1e30"]),
    ("--time", &["render", "--time", "1e30"]),
    (
        "--sequence-fps",
        &["render", "--mesh", "f_%d.obj", "--sequence-fps", "1e30"],
    ),
    ("--animation", &["render", "--animation", "1000000000"]),
    (
        "--frames",
        &[
            "render", "--frames", "1000", "--fps", "0.001", "--out", "f_%d.png",
        ],
    ),
    ("--face", &["render", "--face", "1073741824"]),
    ("--size", &["render", "--size", "100000x100000"]),
    ("--shadow-map", &["render", "--shadow-map", "1000000"]),
    ("--shadow-budget", &["render", "--shadow-budget", "0"]),
    ("--shadow-budget", &["render", "--shadow-budget", "1000000"]),
    ("--fov", &["render", "--fov", "1e30"]),
    ("--blur-scale", &["render", "--blur-scale", "1e30"]),
    ("--bleed", &["render", "--bleed", "1e30"]),
    ("--exposure", &["render", "--exposure", "1e30"]),
    ("--env-scale", &["render", "--env-scale", "3e38"]),
    ("--env-rotate", &["render", "--env-rotate", "1e30"]),
    (
        "--pems-per-pass",
        &["render", "--pems-per-pass", "1000000000"],
    ),
    ("--camera", &["render", "--camera", "1e30,0,0:0,0,0"]),
    ("--kd", &["render", "--kd", "1e30"]),
    ("--ks", &["render", "--ks", "1e30"]),
    ("--gloss", &["render", "--gloss", "1e30"]),
    ("--lights", &["render", "--lights", "0"]),
    ("--msaa", &["render", "--msaa", "3"]),
    ("--msaa", &["render", "--msaa", "16"]),
    ("--msaa", &["render", "--msaa", "0"]),
    ("--msaa", &["eval", "--quick", "--msaa", "5"]),
    (
        "--pixel-filter",
        &["reference", "--pixel-filter", "gauss", "--out", "r.exr"],
    ),
    (
        "--spp",
        &["reference", "--spp", "4000000000", "--out", "r.exr"],
    ),
    (
        "--threads",
        &[
            "reference",
            "--spp",
            "1",
            "--threads",
            "1000000",
            "--out",
            "r.exr",
        ],
    ),
    (
        "--exposure",
        &[
            "reference",
            "--spp",
            "1",
            "--exposure",
            "1e30",
            "--out",
            "r.exr",
        ],
    ),
    (
        "--exposure",
        &["compare", "--exposure", "1e30", "a.exr", "b.exr"],
    ),
    (
        "--frames",
        &["bench", "--quick", "--frames", "1000000000000"],
    ),
    (
        "--warmup",
        &["bench", "--quick", "--warmup", "1000000000000"],
    ),
    (
        "--rebuild-runs",
        &["bench", "--quick", "--rebuild-runs", "1000000000000"],
    ),
    (
        "--pems-per-pass",
        &["bench", "--quick", "--pems-per-pass", "1000000000"],
    ),
    ("--lights", &["bench", "--quick", "--lights", "4000000000"]),
    ("--face", &["bench", "--quick", "--face", "1073741824"]),
    (
        "--rebuild-lights",
        &["bench", "--quick", "--rebuild-lights", "4000000000"],
    ),
    (
        "--rebuild-faces",
        &["bench", "--quick", "--rebuild-faces", "1073741824"],
    ),
    (
        "--shadow-map",
        &["bench", "--quick", "--shadow-map", "1000000"],
    ),
    ("--size", &["bench", "--quick", "--size", "100000x100000"]),
    ("--face", &["lobes", "--face", "1073741824"]),
    (
        "--fit-entries",
        &[
            "lobes",
            "--face",
            "16",
            "--fit",
            "--fit-entries",
            "1000000000",
        ],
    ),
    (
        "--fit-evaluations",
        &[
            "lobes",
            "--face",
            "16",
            "--fit",
            "--fit-evaluations",
            "1000000000000",
        ],
    ),
    (
        "--png-width",
        &["lights", "--png-width", "1000000000", "--png", "l.png"],
    ),
    (
        "--lights",
        &["lights", "--lights", "1000000000", "--face", "8"],
    ),
    ("--face", &["lights", "--face", "1073741824"]),
    (
        "--env-rotate",
        &["lights", "--env-rotate", "1e30", "--face", "8"],
    ),
    (
        "--env-scale",
        &["lights", "--env-scale", "3e38", "--face", "8"],
    ),
    (
        "--thumb",
        &["eval", "--quick", "--thumb", "1000000000", "--out", "ev"],
    ),
    (
        "--spp",
        &["eval", "--quick", "--spp", "4000000000", "--out", "ev"],
    ),
    (
        "--threads",
        &["eval", "--quick", "--threads", "100000000", "--out", "ev"],
    ),
    (
        "--face",
        &["eval", "--quick", "--face", "1073741824", "--out", "ev"],
    ),
    (
        "--shadow-map",
        &[
            "eval",
            "--quick",
            "--shadow-map",
            "1000000000",
            "--out",
            "ev",
        ],
    ),
    (
        "--size",
        &["eval", "--quick", "--size", "100000x100000", "--out", "ev"],
    ),
    (
        "--seed",
        &[
            "eval",
            "--quick",
            "--seed",
            "18446744073709551615",
            "--out",
            "ev",
        ],
    ),
    (
        "--gloss",
        &["eval", "--quick", "--gloss", "2", "--out", "ev"],
    ),
    (
        "--grid-gloss",
        &["eval", "--quick", "--grid-gloss", "2", "--out", "ev"],
    ),
    ("--kd", &["eval", "--quick", "--kd", "2", "--out", "ev"]),
    ("--ks", &["eval", "--quick", "--ks", "2", "--out", "ev"]),
    (
        "--methods",
        &["eval", "--quick", "--methods", "regions0", "--out", "ev"],
    ),
    (
        "--baseline-lights",
        &["eval", "--quick", "--baseline-lights", "0", "--out", "ev"],
    ),
];

#[test]
fn every_numeric_flag_is_bounded_and_its_error_names_it() {
    let mut failures = Vec::new();
    for &(flag, args) in OUT_OF_RANGE {
        let dir = tempfile::tempdir().unwrap();
        let t = Instant::now();
        let out = pemlight(dir.path(), args);
        let took = t.elapsed();
        let err = stderr(&out);
        let line = err
            .lines()
            .find(|l| l.starts_with("error: "))
            .unwrap_or("")
            .to_string();
        let names = line
            .split(|c: char| c.is_whitespace() || c == '`' || c == ':' || c == '\'')
            .any(|word| word == flag);
        if out.status.code() != Some(2) || !names || took > REFUSAL_TIME {
            failures.push(format!(
                "{args:?}: exit {:?} after {took:?}, expected exit 2 naming {flag}: {err}",
                out.status.code()
            ));
        }
        let left = files_in(dir.path());
        if !left.is_empty() {
            failures.push(format!("{args:?} left files {left:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The built-in scene rendered twice with the same flags gives the same EXR and PNG bytes.
#[test]
fn identical_renders_give_identical_files() {
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Large enough for several EXR tiles of 64², so that tile order could vary.
    let args = [
        "render", "--size", "200x150", "--face", "16", "--lights", "4",
    ];
    for name in ["a.png", "b.png"] {
        let mut a = args.to_vec();
        a.extend(["--shadow-map", "64", "--quiet", "--out", name]);
        let out = pemlight(dir.path(), &a);
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    }
    for ext in ["exr", "png"] {
        let a = std::fs::read(dir.path().join(format!("a.{ext}"))).unwrap();
        let b = std::fs::read(dir.path().join(format!("b.{ext}"))).unwrap();
        assert!(a == b, "the two {ext} files differ");
    }
}

/// A run killed during a write leaves `.NAME.PID.partial` files; the next render to the same
/// output removes them. A failed write leaves neither a partial nor half of the image pair.
#[test]
fn partials_never_outlive_a_render() {
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    for name in ["out.png", "out.exr"] {
        std::fs::write(dir.path().join(format!(".{name}.{dead}.partial")), b"half").unwrap();
    }
    let mut args = vec!["render", "--out", "out.png"];
    args.extend(TINY);
    let out = pemlight(dir.path(), &args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(files_in(dir.path()), ["out.exr", "out.png"]);

    // The PNG's destination is a folder that cannot be replaced: the write fails after the
    // EXR is complete, and the run leaves neither the EXR nor any partial.
    let fail = tempfile::tempdir().unwrap();
    std::fs::create_dir(fail.path().join("out.png")).unwrap();
    std::fs::write(fail.path().join("out.png").join("keep"), b"").unwrap();
    let out = pemlight(fail.path(), &args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("error: ") && err.contains("out.png"), "{err}");
    assert_eq!(files_in(fail.path()), ["out.png"], "{err}");
}

/// A sample count the device cannot multisample (lavapipe draws 1 and 4 samples, not 2 or
/// 8) is refused naming `--msaa` and the missing format flag, exit 2, no panic, no file; a
/// device that can renders it.
#[test]
fn an_msaa_count_the_device_cannot_draw_is_refused() {
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    for n in ["2", "8"] {
        let dir = tempfile::tempdir().unwrap();
        let mut args = vec!["render", "--msaa", n, "--out", "out.png"];
        args.extend(TINY);
        let out = pemlight(dir.path(), &args);
        let err = stderr(&out);
        assert!(!err.contains("panicked"), "{err}");
        if out.status.code() == Some(0) {
            assert_eq!(files_in(dir.path()), ["out.exr", "out.png"]);
            continue;
        }
        assert_eq!(out.status.code(), Some(2), "{err}");
        let line = err.lines().find(|l| l.starts_with("error: ")).unwrap_or("");
        assert!(line.contains(&format!("--msaa {n}")), "{err}");
        assert!(err.contains(&format!("MULTISAMPLE_X{n}")), "{err}");
        assert!(files_in(dir.path()).is_empty(), "{err}");
    }
}

/// A frame the device cannot hold blames `--size`, not `--lights` or `--face`. Runs where
/// the device's largest buffer cannot hold the 16384² frame's read-back (lavapipe's holds
/// 2 GiB); a device that can renders it, which this test does not ask of it.
#[test]
fn an_oversized_frame_blames_the_size() {
    let Some(ctx) = pemlight_gpu::testing::test_context() else {
        return;
    };
    let readback = 16384u64 * 16384 * 16;
    if ctx.device.limits().max_buffer_size >= readback {
        eprintln!("skipping: this device holds a 16384² frame's read-back");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = pemlight(
        dir.path(),
        &[
            "render",
            "--size",
            "16384x16384",
            "--face",
            "8",
            "--lights",
            "1",
            "--quiet",
        ],
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let line = err.lines().find(|l| l.starts_with("error: ")).unwrap_or("");
    assert!(line.contains("--size 16384x16384"), "{err}");
    assert!(
        !line.contains("--lights") && !line.contains("--face"),
        "{err}"
    );
    assert!(files_in(dir.path()).is_empty());

    // The same size from a scene file names the file's keys.
    let scene = dir.path().join("huge.toml");
    std::fs::write(&scene, "[camera]\nwidth = 16384\nheight = 16384\n").unwrap();
    let out = pemlight(
        dir.path(),
        &[
            "render",
            "--scene",
            scene.to_str().unwrap(),
            "--face",
            "8",
            "--lights",
            "1",
            "--quiet",
        ],
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let line = err.lines().find(|l| l.starts_with("error: ")).unwrap_or("");
    assert!(
        line.contains("camera.width/height of") && line.contains("huge.toml"),
        "{err}"
    );
    assert_eq!(files_in(dir.path()), vec!["huge.toml".to_string()]);
}
