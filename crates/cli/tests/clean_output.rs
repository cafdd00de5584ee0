//! What a run prints on stderr: `error:` only for a failed run (exit 2), never on success,
//! and each OS error once.
//!
//! The `info` tests need a GPU adapter (lavapipe in CI); without one they print why and
//! pass, unless `PEMLIGHT_REQUIRE_GPU` is set.

use std::path::Path;
use std::process::{Command, Output};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `pemlight info --backend <backend>` with `XDG_RUNTIME_DIR` set to `runtime_dir` (or
/// removed) and `TMPDIR` set to `tmp`; `None` (after printing why) when there is no adapter
/// and none is required.
fn info(backend: &str, runtime_dir: Option<&str>, tmp: &Path) -> Option<Output> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_pemlight"));
    cmd.args(["info", "--backend", backend])
        .env("TMPDIR", tmp)
        .env_remove("RUST_LOG");
    match runtime_dir {
        Some(v) => cmd.env("XDG_RUNTIME_DIR", v),
        None => cmd.env_remove("XDG_RUNTIME_DIR"),
    };
    let out = cmd.output().expect("the pemlight binary runs");
    if !out.status.success() && !pemlight_gpu::testing::gpu_required() {
        eprintln!(
            "skipping: pemlight info --backend {backend} found no adapter: {}",
            stderr(&out)
        );
        return None;
    }
    Some(out)
}

fn assert_no_error_line(what: &str, out: &Output) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(0), "{what}: {err}");
    // Our own `error:` lines, and the log's `ERROR` level (a library's complaint, such as
    // the GL backend's EGL probe failing on a machine without GL drivers, while Vulkan works).
    let bad: Vec<&str> = err
        .lines()
        .filter(|l| {
            let l = l.trim_start();
            l.starts_with("error:") || l.contains("ERROR")
        })
        .collect();
    assert!(
        bad.is_empty(),
        "{what} exited 0 but printed error lines {bad:?}; stderr:\n{err}"
    );
}

#[test]
fn info_without_xdg_runtime_dir_prints_no_error_line() {
    for backend in ["any", "vulkan"] {
        let tmp = tempfile::tempdir().unwrap();
        let Some(out) = info(backend, None, tmp.path()) else {
            continue;
        };
        assert_no_error_line(
            &format!("info --backend {backend}, no XDG_RUNTIME_DIR"),
            &out,
        );
    }
}

#[test]
fn info_with_an_invalid_xdg_runtime_dir_prints_no_error_line() {
    for value in ["", "relative/run", "/nonexistent/pemlight-run"] {
        let tmp = tempfile::tempdir().unwrap();
        let Some(out) = info("any", Some(value), tmp.path()) else {
            return;
        };
        assert_no_error_line(&format!("info, XDG_RUNTIME_DIR={value:?}"), &out);
    }
}

#[cfg(target_os = "linux")]
#[test]
fn the_substitute_runtime_dir_is_private() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let tmp = tempfile::tempdir().unwrap();
    if info("any", None, tmp.path()).is_none() {
        return;
    }
    let uid = std::fs::metadata("/proc/self").unwrap().uid();
    let dir = tmp.path().join(format!("pemlight-runtime-{uid}"));
    let meta = std::fs::symlink_metadata(&dir).expect("the runtime folder was created");
    assert!(meta.is_dir(), "{}", dir.display());
    assert_eq!(
        meta.permissions().mode() & 0o777,
        0o700,
        "{}",
        dir.display()
    );
}

#[test]
fn a_missing_mesh_prints_its_os_error_once() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("nonexistent.obj");
    let png = dir.path().join("r.png");
    let out = Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args(["render", "--mesh", mesh.to_str().unwrap()])
        .args(["--out", png.to_str().unwrap()])
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs");
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_else(|| panic!("no error line: {err}"));
    assert!(line.contains("nonexistent.obj"), "{line}");
    let os_error = std::io::Error::from_raw_os_error(2).to_string();
    assert_eq!(
        line.matches(&os_error).count(),
        1,
        "the OS error {os_error:?} should appear once: {line}"
    );
    assert!(!png.exists());
}
