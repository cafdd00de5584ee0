//! One rule for output paths (`check_output_dir` in `crates/cli/src/cmd/common.rs`): every
//! command refuses an output whose folder does not exist, before any work, naming the flag
//! and the folder, and creates nothing. A flag that names an output folder (`lobes --png`,
//! `eval --out`) may name a new folder, whose parent must exist. (`pemlight lobes --png
//! nodir/sub` used to create both folders, where `render` and `lights` refused.)

use std::path::Path;
use std::process::Command;

fn pemlight(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .current_dir(dir)
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .expect("pemlight runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_writer_refuses_a_missing_folder_and_creates_none() {
    let cases: &[(&str, &[&str])] = &[
        ("--out", &["render", "--out", "nodir/sub/x.png"]),
        ("--json", &["render", "--json", "nodir/sub/x.json"]),
        ("--json", &["lights", "--json", "nodir/sub/l.json"]),
        ("--png", &["lights", "--png", "nodir/sub/l.png"]),
        ("--json", &["lobes", "--json", "nodir/sub/lobes.json"]),
        ("--png", &["lobes", "--png", "nodir/sub"]),
        ("--out", &["eval", "--quick", "--out", "nodir/sub"]),
        ("--out", &["reference", "--out", "nodir/sub/r.exr"]),
        (
            "--json",
            &["reference", "--out", "r.exr", "--json", "nodir/sub/r.json"],
        ),
        (
            "--aov-prefix",
            &[
                "reference",
                "--out",
                "r.exr",
                "--aov-prefix",
                "nodir/sub/aov",
            ],
        ),
        (
            "--json",
            &["compare", "a.exr", "b.exr", "--json", "nodir/sub/c.json"],
        ),
        (
            "--diff",
            &["compare", "a.exr", "b.exr", "--diff", "nodir/sub/d.png"],
        ),
        ("--json", &["info", "--json", "nodir/sub/i.json"]),
        ("--json", &["bench", "--json", "nodir/sub/b.json"]),
        ("--csv", &["bench", "--csv", "nodir/sub/b.csv"]),
        ("--png", &["bench", "--png", "nodir/sub/b.png"]),
    ];
    let mut failures = Vec::new();
    for (flag, args) in cases {
        let dir = tempfile::tempdir().unwrap();
        let (code, err) = pemlight(dir.path(), args);
        let named = err.starts_with("error: ")
            && err.contains(flag)
            && err.contains("nodir")
            && err.contains("does not exist");
        if code != Some(2) || !named {
            failures.push(format!("{args:?}: exit {code:?}: {err}"));
        }
        if dir.path().join("nodir").exists() {
            failures.push(format!("{args:?}: created nodir"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A frame index in a folder name (`--out f%d/x.png`) would need a folder per frame: refused
/// by the same rule, whether or not the first frame's folder exists.
#[test]
fn a_frame_pattern_in_a_folder_name_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("f0")).unwrap();
    let (code, err) = pemlight(
        dir.path(),
        &["render", "--frames", "2", "--out", "f%d/x.png"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--out") && err.contains("not in a folder"),
        "{err}"
    );
    assert!(!dir.path().join("f1").exists());
}

/// An output folder itself may be new (it is the output), but not one that is a file.
#[test]
fn an_output_folder_may_be_new_but_not_a_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("file"), b"").unwrap();
    let (code, err) = pemlight(dir.path(), &["lobes", "--png", "file"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--png file: exists and is not a folder"),
        "{err}"
    );
    // A new folder (under one that exists) is made, and an existing one is written into.
    for _ in 0..2 {
        let (code, err) = pemlight(
            dir.path(),
            &["lobes", "--face", "8", "--filters", "box", "--png", "new"],
        );
        assert_eq!(code, Some(0), "{err}");
        assert!(dir.path().join("new/lobes_s1.png").is_file());
        assert!(dir.path().join("new/error_vs_s.png").is_file());
    }
}
