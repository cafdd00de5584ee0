//! Each kind of finding is caught: `pemlight-fuzz replay selftest` on inputs that panic,
//! hang, allocate 1 GiB or abort exits with the kind's status and saves the input as that
//! kind's artifact. (Replay needs no coverage instrumentation, so this runs in the ordinary
//! test build.)

use std::process::Command;

fn replay(dir: &std::path::Path, input: &[u8], extra: &[&str]) -> (Option<i32>, String) {
    let file = dir.join("input");
    std::fs::write(&file, input).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pemlight-fuzz"))
        .args(["replay", "selftest"])
        .arg(&file)
        .arg("--artifacts")
        .arg(dir.join("artifacts"))
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_kind_of_finding_fails_the_run_and_keeps_its_input() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[u8], i32, &str, &[&str]); 4] = [
        (b"panic!", 71, "crash", &[]),
        (b"abort", 71, "crash", &[]),
        (b"hang", 72, "hang", &["--hang-ms", "300"]),
        (b"alloc", 73, "alloc", &[]),
    ];
    for (input, code, kind, extra) in cases {
        let (status, err) = replay(dir.path(), input, extra);
        assert_eq!(
            status,
            Some(code),
            "{}: {err}",
            String::from_utf8_lossy(input)
        );
        let saved = dir
            .path()
            .join("artifacts")
            .join(format!("{kind}-selftest"));
        assert_eq!(std::fs::read(&saved).unwrap(), input, "{err}");
        std::fs::remove_file(saved).unwrap();
    }
    let (status, err) = replay(dir.path(), b"fine", &[]);
    assert_eq!(status, Some(0), "{err}");
}

/// Every input the fuzzer once found (`fuzz/regressions/TARGET/`) now runs within the
/// budget, the time limit and without a panic.
#[test]
fn past_findings_stay_fixed() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("regressions");
    let dir = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for target in std::fs::read_dir(&root).unwrap() {
        let target = target.unwrap().path();
        let name = target.file_name().unwrap().to_string_lossy().into_owned();
        for file in std::fs::read_dir(&target).unwrap() {
            let file = file.unwrap().path();
            let out = Command::new(env!("CARGO_BIN_EXE_pemlight-fuzz"))
                .args(["replay", &name])
                .arg(&file)
                .arg("--artifacts")
                .arg(dir.path())
                .output()
                .unwrap();
            assert_eq!(
                out.status.code(),
                Some(0),
                "{}: {}",
                file.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            checked += 1;
        }
    }
    assert!(checked > 0);
}
