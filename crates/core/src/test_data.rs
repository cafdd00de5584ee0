//! The one place where a test that needs the test data (real environment maps and meshes,
//! listed with their sources in `docs/data.md`) finds it, or decides what to do without it.
//!
//! The data folder is `PEMLIGHT_DATA` when set and not empty, else `../shared/data` beside the
//! workspace. A test asks [`require`] for the files it reads. When one is missing:
//!
//! - with `PEMLIGHT_REQUIRE_DATA=1` (CI sets it) the test fails, naming the file;
//! - otherwise the test prints why it skips and, when `PEMLIGHT_SKIP_LOG` names a file, appends
//!   the line `<crate>::<test>: <reason>` to it, so that `scripts/test.sh` can say at the end
//!   of a run which tests did not run (cargo shows a skipped test as passed and hides what it
//!   printed).
//!
//! Test support only: nothing in the libraries calls it.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Environment variable naming the data folder.
pub const DATA_ENV: &str = "PEMLIGHT_DATA";

/// Environment variable that turns a missing data file into a test failure.
pub const REQUIRE_DATA_ENV: &str = "PEMLIGHT_REQUIRE_DATA";

/// Environment variable naming the file that skipped tests append their line to.
pub const SKIP_LOG_ENV: &str = "PEMLIGHT_SKIP_LOG";

/// The data folder of the tests: [`DATA_ENV`] when set and not empty, else `../shared/data`
/// beside the workspace root.
pub fn data_dir() -> PathBuf {
    match std::env::var_os(DATA_ENV) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
}

/// `true` when [`REQUIRE_DATA_ENV`] is set to anything but empty or `0`.
pub fn data_required() -> bool {
    std::env::var(REQUIRE_DATA_ENV)
        .map(|v| !v.is_empty() && v != "0")
        .unwrap_or(false)
}

/// What [`require`] and [`skip`] read from the environment, explicit so that it can be
/// tested without changing the process's environment (which the data tests read in parallel).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DataSettings {
    /// The data folder ([`data_dir`]).
    pub dir: PathBuf,
    /// A missing file fails the test ([`data_required`]).
    pub required: bool,
    /// The file skipped tests append their line to ([`SKIP_LOG_ENV`]), if any.
    pub skip_log: Option<PathBuf>,
}

impl DataSettings {
    /// The settings of this process's environment.
    pub fn from_env() -> Self {
        DataSettings {
            dir: data_dir(),
            required: data_required(),
            skip_log: std::env::var_os(SKIP_LOG_ENV)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from),
        }
    }

    /// [`require`] under these settings.
    ///
    /// # Panics
    ///
    /// As [`require`].
    pub fn require(&self, test: &str, files: &[&str]) -> Option<PathBuf> {
        let missing: Vec<String> = files
            .iter()
            .map(|f| self.dir.join(f))
            .filter(|p| !p.exists())
            .map(|p| p.display().to_string())
            .collect();
        if missing.is_empty() {
            return Some(self.dir.clone());
        }
        self.skip(
            test,
            &format!(
                "no test data: {} missing (set {DATA_ENV} to the data folder, see docs/data.md)",
                missing.join(", ")
            ),
        );
        None
    }

    /// [`skip`] under these settings.
    ///
    /// # Panics
    ///
    /// As [`skip`].
    pub fn skip(&self, test: &str, reason: &str) {
        if self.required {
            panic!("{test}: {reason}; {REQUIRE_DATA_ENV}=1 forbids skipping");
        }
        eprintln!("skipping {test}: {reason}; {REQUIRE_DATA_ENV}=1 fails instead");
        if let Some(log) = &self.skip_log {
            // One write of one line in append mode: lines of tests running in parallel
            // (threads or test binaries) do not interleave.
            let line = format!("{test}: {}\n", reason.replace('\n', " "));
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(log)
                .and_then(|mut f| f.write_all(line.as_bytes()))
                .unwrap_or_else(|e| panic!("{SKIP_LOG_ENV}={}: {e}", log.display()));
        }
    }
}

/// The data folder when every one of `files` (paths relative to it) exists, else `None`
/// after [`skip`] has recorded why. `test` names the calling test as `<crate>::<test>`,
/// e.g. `pemlight-core::scene::tests::real_teapot_obj`.
///
/// # Panics
///
/// By design, to fail the calling test: when a file is missing and `PEMLIGHT_REQUIRE_DATA=1`;
/// and when the skip log cannot be written, so that a skip is never lost silently.
pub fn require(test: &str, files: &[&str]) -> Option<PathBuf> {
    DataSettings::from_env().require(test, files)
}

/// Records that `test` (`<crate>::<test>`) did not run, all or part of it, for lack of data:
/// panics when [`data_required`], else prints `reason` and appends `<test>: <reason>` to the
/// file named by [`SKIP_LOG_ENV`], if set. For tests that fall back to something without the
/// data; [`require`] calls it for the others.
///
/// # Panics
///
/// By design, when `PEMLIGHT_REQUIRE_DATA=1`; and when the skip log cannot be written.
pub fn skip(test: &str, reason: &str) {
    DataSettings::from_env().skip(test, reason)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(dir: &Path, required: bool, log: &Path) -> DataSettings {
        DataSettings {
            dir: dir.to_path_buf(),
            required,
            skip_log: Some(log.to_path_buf()),
        }
    }

    #[test]
    fn present_files_give_the_folder_and_log_nothing() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("mesh")).unwrap();
        std::fs::write(dir.path().join("mesh/a.obj"), "").unwrap();
        let log = dir.path().join("skips.log");
        let s = settings(dir.path(), true, &log);
        assert_eq!(
            s.require("c::t", &["mesh/a.obj", "mesh"]).as_deref(),
            Some(dir.path())
        );
        assert!(!log.exists());
    }

    #[test]
    fn a_missing_file_is_logged_once_per_call_with_crate_and_test() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("skips.log");
        let s = settings(&dir.path().join("no-data"), false, &log);
        assert_eq!(
            s.require("pemlight-core::x::first", &["env/park.hdr"]),
            None
        );
        assert_eq!(
            s.require("pemlight-core::x::second", &["mesh/teapot.obj"]),
            None
        );
        let text = std::fs::read_to_string(&log).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2, "{text}");
        assert!(
            lines[0].starts_with("pemlight-core::x::first: no test data: "),
            "{text}"
        );
        assert!(lines[0].contains("no-data/env/park.hdr"), "{text}");
        assert!(lines[1].starts_with("pemlight-core::x::second: "), "{text}");
        assert!(lines[1].contains(DATA_ENV), "{text}");
    }

    #[test]
    fn required_data_turns_a_skip_into_a_failure_and_logs_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("skips.log");
        let s = settings(&dir.path().join("no-data"), true, &log);
        let r = std::panic::catch_unwind(|| s.require("c::t", &["mesh/teapot.obj"]));
        let payload = r.expect_err("a missing file must fail the test");
        let msg = payload
            .downcast_ref::<String>()
            .cloned()
            .unwrap_or_default();
        assert!(msg.contains("c::t") && msg.contains("teapot.obj"), "{msg}");
        assert!(msg.contains(REQUIRE_DATA_ENV), "{msg}");
        assert!(!log.exists());
    }
}
