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

/// What the message must say besides the file's name, for the files whose refusal names an
/// element of the file (the JSON path of a glTF element, the skin) or a property of the
/// whole map: a refusal for some other reason would leave the fault untested.
const ELEMENTS: [(&str, &str); 5] = [
    (
        "panic-gltf-anim-target-path.gltf",
        "animations[0].channels[0].target.path: not one of",
    ),
    (
        "panic-gltf-anim-target-node.gltf",
        "animations[0].channels[0].target.node 9: the file has no nodes",
    ),
    // The accessor's component type must be checked before the gltf crate reads it.
    ("panic-gltf-texcoord-i8.gltf", "TEXCOORD_0"),
    (
        "bad-gltf-skin-huge-ibm-zero-normal.gltf",
        "skin 0: inverse bind matrix 1",
    ),
    // Valid and black: refused as black, within the budget (it used to be resampled for
    // more than ten minutes first).
    ("hang-exr-wide-32768x32-rle.exr", "black everywhere"),
];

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
    assert!(names.len() >= 19, "bad-input holds only {names:?}");
    for (n, _) in ELEMENTS {
        assert!(names.iter().any(|m| m == n), "{n} is missing from the data");
    }
    let mut failures = Vec::new();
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
        let left: Vec<_> = std::fs::read_dir(out.path()).unwrap().collect();
        let element = ELEMENTS.iter().find(|(n, _)| *n == name).map(|e| e.1);
        let faults = [
            (output.status.code() != Some(2), "exit status not 2"),
            (!err.starts_with("error: "), "no `error:` line first"),
            (!err.contains(&name), "the message does not name the file"),
            (err.contains("panicked"), "a panic"),
            (
                element.is_some_and(|e| !err.contains(e)),
                "the message does not name the element",
            ),
            (took >= TIME_BUDGET, "over the time budget"),
            (!left.is_empty(), "output left behind"),
        ];
        for (_, what) in faults.iter().filter(|f| f.0) {
            failures.push(format!(
                "{name}: {what} (exit {:?}, {took:?}, expected {element:?}): {err}",
                output.status.code()
            ));
        }
    }
    // Every file is tried, so that one report names every file that fails.
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
