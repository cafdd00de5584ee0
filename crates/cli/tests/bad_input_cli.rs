//! The hostile files end to end (bad input must be refused clearly, quickly and within a
//! memory budget): each file of `$PEMLIGHT_DATA/bad-input/`
//! (default `../shared/data` beside the workspace; skipped with a printed reason when
//! absent), passed as `--env` to `lights` or as `--mesh` to `render`, must give `error: …`
//! naming the file, exit status 2, no output file, within the time and memory budgets below.
//! The loaders' typed errors are tested file by file in `pemlight-core`'s `tests/bad_input.rs`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Wall time per run, in seconds: a refusal must come within a second. A refusal takes about 10 ms
/// (debug build); the faults took 0.4 s (panics) to minutes.
const TIME_BUDGET: Duration = Duration::from_secs(1);

/// Data-segment limit per run, in KiB (256 MiB: a refusal must not need more), set with
/// `ulimit -d` (RLIMIT_DATA, which counts heap and private anonymous mappings): an
/// allocation beyond it fails and aborts the process, which the exit status then shows. A
/// refusal stays near 10 MiB resident; the faults asked for 0.3–16 GiB.
const MEMORY_BUDGET_KIB: u64 = 256 * 1024;

/// Files that load (with valid data after the fix): they go on to render on the GPU, so they
/// are left to the core test, which checks their normals.
const LOADS: [&str; 1] = ["bad-gltf-65dde217842efa22.glb"];

fn bad_input() -> Option<PathBuf> {
    let dir = std::env::var_os("PEMLIGHT_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
        .join("bad-input");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: no test data at {} (set PEMLIGHT_DATA)",
            dir.display()
        );
        None
    }
}

#[test]
fn every_bad_input_file_fails_cleanly() {
    let Some(dir) = bad_input() else { return };
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "README.md" && !LOADS.contains(&n.as_str()))
        .collect();
    names.sort();
    assert!(names.len() >= 14, "bad-input holds only {names:?}");
    for name in names {
        let file = dir.join(&name);
        let out = tempfile::tempdir().unwrap();
        let o = |f: &str| out.path().join(f).to_string_lossy().into_owned();
        let args: Vec<String> = if name.ends_with(".exr") || name.ends_with(".hdr") {
            vec![
                "lights".into(),
                "--env".into(),
                file.to_string_lossy().into_owned(),
                "--json".into(),
                o("l.json"),
                "--png".into(),
                o("l.png"),
            ]
        } else {
            vec![
                "render".into(),
                "--mesh".into(),
                file.to_string_lossy().into_owned(),
                "--size".into(),
                "32x24".into(),
                "--out".into(),
                o("x.png"),
            ]
        };
        let start = Instant::now();
        let output = Command::new("sh")
            .arg("-c")
            .arg(format!("ulimit -d {MEMORY_BUDGET_KIB}; exec \"$0\" \"$@\""))
            .arg(env!("CARGO_BIN_EXE_pemlight"))
            .args(&args)
            .env("RUST_LOG", "error")
            .output()
            .expect("sh runs");
        let took = start.elapsed();
        let err = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{name}: {err}");
        assert!(err.starts_with("error: "), "{name}: {err}");
        assert!(
            err.contains(&name),
            "{name}: the message should name it: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(took < TIME_BUDGET, "{name}: took {took:?}");
        let left: Vec<_> = std::fs::read_dir(out.path()).unwrap().collect();
        assert!(left.is_empty(), "{name}: output left behind: {left:?}");
    }
}
