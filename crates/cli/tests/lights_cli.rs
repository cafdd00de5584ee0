//! `pemlight lights` end to end, and every bad input of its flags and files: each must exit
//! with status 2, name the file or flag in its message, not panic, and leave no output file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pemlight(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `lights` with JSON and PNG outputs in a fresh folder, expecting a failure with exit
/// status 2 whose message contains every string of `mentions`; checks that nothing was
/// written and that the process did not panic.
fn expect_failure(extra: &[&str], mentions: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("l.json");
    let png = dir.path().join("l.png");
    let mut args = vec![
        "lights",
        "--json",
        json.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = pemlight(&args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "args {extra:?}: stderr {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    for m in mentions {
        assert!(
            err.contains(m),
            "args {extra:?}: message should name {m:?}: {err}"
        );
    }
    let left: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(left.is_empty(), "output left behind: {left:?}");
}

/// Writes an RGB f32 EXR of `w × h` with `f(x, y)`.
fn write_exr(path: &Path, w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3] + Sync) {
    use exr::prelude::*;
    write_rgb_file(path, w, h, |x, y| {
        let c = f(x, y);
        (c[0], c[1], c[2])
    })
    .unwrap();
}

#[test]
fn default_environment_gives_json_png_and_table() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("l.json");
    let png = dir.path().join("l.png");
    let out = pemlight(&[
        "lights",
        "--face",
        "32",
        "--lights",
        "24",
        "--json",
        json.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
        "--png-width",
        "128",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("24 lights"), "{stdout}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(v["n_lights"], 24);
    assert_eq!(v["face_size"], 32);
    assert_eq!(v["split"], "global");
    let lights = v["lights"].as_array().unwrap();
    assert_eq!(lights.len(), 24);
    for key in [
        "direction",
        "power",
        "solid_angle",
        "face",
        "rect",
        "energy_share",
    ] {
        assert!(lights[0].get(key).is_some(), "light lacks {key}");
    }
    for key in ["total_power", "max_min_energy_ratio"] {
        assert!(v.get(key).is_some(), "report lacks {key}");
    }
    let share: f64 = lights
        .iter()
        .map(|l| l["energy_share"].as_f64().unwrap())
        .sum();
    assert!((share - 1.0).abs() < 1e-9, "shares sum to {share}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn paper_split_on_exr_file() {
    let dir = tempfile::tempdir().unwrap();
    let env = dir.path().join("e.exr");
    write_exr(&env, 64, 32, |x, y| [1.0 + x as f32, 1.0 + y as f32, 0.5]);
    let json = dir.path().join("l.json");
    let out = pemlight(&[
        "lights",
        "--env",
        env.to_str().unwrap(),
        "--face",
        "16",
        "--lights",
        "12",
        "--split",
        "paper",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(v["split"], "paper");
    assert_eq!(v["lights"].as_array().unwrap().len(), 12);
}

#[test]
fn missing_file() {
    expect_failure(
        &["--env", "/nonexistent/sky.hdr"],
        &["/nonexistent/sky.hdr"],
    );
}

#[test]
fn unknown_extension() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sky.tiff");
    std::fs::write(&p, b"not an image").unwrap();
    expect_failure(&["--env", p.to_str().unwrap()], &["sky.tiff"]);
}

#[test]
fn truncated_hdr() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cut.hdr");
    // A valid Radiance header that promises 16 × 8 pixels, followed by too few bytes.
    let mut bytes = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 8 +X 16\n".to_vec();
    bytes.extend_from_slice(&[128u8; 20]);
    std::fs::write(&p, bytes).unwrap();
    expect_failure(&["--env", p.to_str().unwrap()], &["cut.hdr"]);
}

#[test]
fn corrupt_exr() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("noise.exr");
    let junk: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    std::fs::write(&p, junk).unwrap();
    expect_failure(&["--env", p.to_str().unwrap()], &["noise.exr"]);
}

#[test]
fn zero_size_image() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("empty.hdr");
    std::fs::write(&p, b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 0 +X 0\n").unwrap();
    expect_failure(&["--env", p.to_str().unwrap()], &["empty.hdr"]);
}

#[test]
fn nan_texels_fail_then_sanitize_recovers() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nan.exr");
    write_exr(&p, 32, 16, |x, y| {
        if (x, y) == (5, 3) || (x, y) == (9, 9) {
            [f32::NAN, 1.0, 1.0]
        } else if (x, y) == (1, 1) {
            [-1.0, 1.0, 1.0]
        } else {
            [1.0, 1.0, 1.0]
        }
    });
    // Count of bad texels and the first position are both reported.
    expect_failure(
        &["--env", p.to_str().unwrap(), "--face", "8"],
        &["nan.exr", "--sanitize"],
    );
    let out = pemlight(&[
        "lights",
        "--env",
        p.to_str().unwrap(),
        "--face",
        "8",
        "--lights",
        "6",
        "--sanitize",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).to_lowercase().contains("warn"),
        "sanitize should warn: {}",
        stderr(&out)
    );
}

#[test]
fn all_black_map() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("black.exr");
    write_exr(&p, 32, 16, |_, _| [0.0, 0.0, 0.0]);
    expect_failure(
        &["--env", p.to_str().unwrap(), "--face", "8"],
        &["black.exr"],
    );
}

/// A figure width beyond the limit is refused by name before anything is allocated (it
/// used to abort the process trying to allocate the image).
#[test]
fn huge_png_width() {
    expect_failure(
        &["--face", "8", "--lights", "6", "--png-width", "1000000000"],
        &["--png-width", "16384"],
    );
}

#[test]
fn zero_lights() {
    expect_failure(&["--face", "8", "--lights", "0"], &["--lights"]);
}

#[test]
fn more_lights_than_texels() {
    // 6 · 2² = 24 texels.
    expect_failure(&["--face", "2", "--lights", "25"], &["--lights", "24"]);
}

#[test]
fn paper_split_needs_six_times_power_of_two() {
    expect_failure(
        &["--face", "8", "--lights", "13", "--split", "paper"],
        &["--lights", "paper"],
    );
}

#[test]
fn face_size_not_power_of_two() {
    expect_failure(&["--face", "100"], &["--face"]);
}

#[test]
fn output_folder_missing() {
    let out = pemlight(&["lights", "--face", "8", "--json", "/nonexistent/dir/l.json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--json"), "{}", stderr(&out));
}
