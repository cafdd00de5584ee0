//! Flags and helpers shared by several subcommands.

use anyhow::Context;
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::scene::EnvSource;
use pemlight_core::CubeMap;
use std::path::{Path, PathBuf};

/// Where the environment comes from and how it is placed.
#[derive(clap::Args, Debug, Clone)]
pub struct EnvArgs {
    /// Environment map: an equirectangular `.hdr`/`.exr`, a folder of six faces
    /// (px, nx, py, ny, pz, nz), or `default` for the built-in procedural environment.
    #[arg(long, default_value = "default", value_name = "FILE|default")]
    pub env: String,
    /// Rotation of the environment about +Y, in degrees.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "DEG",
        allow_negative_numbers = true
    )]
    pub env_rotate: f32,
    /// Scale applied to the environment's radiance.
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub env_scale: f32,
    /// Cube-map face size in texels (a power of two).
    #[arg(long, default_value_t = 256, value_name = "S")]
    pub face: usize,
    /// Replace NaN, infinite and negative texels by 0 (with a warning) instead of failing.
    #[arg(long)]
    pub sanitize: bool,
}

impl EnvArgs {
    /// The environment source named by `--env`.
    pub fn source(&self) -> EnvSource {
        if self.env == "default" {
            EnvSource::Default
        } else {
            EnvSource::File(PathBuf::from(&self.env))
        }
    }

    /// Loads and resamples the environment to a cube map.
    pub fn load(&self) -> anyhow::Result<CubeMap> {
        let opts = EnvOptions {
            face_size: self.face,
            rotate_deg: self.env_rotate,
            scale: self.env_scale,
            sanitize: self.sanitize,
        };
        let (cube, _report) = load_environment(&self.source(), &opts)
            .with_context(|| format!("cannot use --env {}", self.env))?;
        Ok(cube)
    }
}

/// Writes `value` as pretty JSON to `path` without leaving a partial file on failure.
pub fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(value)?;
    text.push('\n');
    write_text(path, &text)
}

/// Writes `text` to `path` without leaving a partial file on failure.
pub fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    pemlight_core::image_io::write_atomically(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes()).map_err(|source| {
            pemlight_core::image_io::ImageWriteError::Io {
                path: path.to_path_buf(),
                source,
            }
        })
    })
    .with_context(|| format!("cannot write {}", path.display()))
}

/// Fails early, before any work, when an output's folder does not exist, so that a long run
/// does not end in a write error.
///
/// **The rule for output paths** (every command, every flag that names a file to write): the
/// folder an output goes into must exist; pemlight never creates missing folders on its way,
/// so that a typo in a path is an error rather than a new tree of folders. A flag that names
/// an output *folder* (`lobes --png`, `eval --out`) may name one that does not exist yet:
/// that folder is the output and is created, but its parent must exist
/// ([`check_output_folder`], [`create_output_folder`]).
pub fn check_output_dir(path: &Path, flag: &str) -> anyhow::Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => anyhow::bail!(
            "{flag} {}: folder {} does not exist (pemlight does not create missing folders)",
            path.display(),
            dir.display()
        ),
        _ => Ok(()),
    }
}

/// Fails early when `dir`, an output folder, cannot be made by [`create_output_folder`]: it
/// exists and is not a folder, or its parent does not exist (the rule of
/// [`check_output_dir`]).
pub fn check_output_folder(dir: &Path, flag: &str) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!("{flag} {}: exists and is not a folder", dir.display());
    }
    check_output_dir(dir, flag)
}

/// Creates the output folder `dir` (one level: its parent must exist), or keeps it when it
/// exists.
pub fn create_output_folder(dir: &Path, flag: &str) -> anyhow::Result<()> {
    check_output_folder(dir, flag)?;
    match std::fs::create_dir(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
            Err(e).with_context(|| format!("{flag}: cannot create folder {}", dir.display()))
        }
        _ => Ok(()),
    }
}

pub use pemlight_study::limits::{check_range, MAX_SPP, MAX_THREADS};

/// Fails unless the exposure is finite and within ±[`MAX_EXPOSURE_STOPS`] stops, naming
/// `flag`.
///
/// [`MAX_EXPOSURE_STOPS`]: pemlight_core::scene::file::MAX_EXPOSURE_STOPS
pub fn check_exposure(flag: &str, stops: f32) -> anyhow::Result<()> {
    use pemlight_core::scene::file::MAX_EXPOSURE_STOPS;
    if !(stops.is_finite() && stops.abs() <= MAX_EXPOSURE_STOPS) {
        anyhow::bail!(
            "{flag} {stops}: the exposure must be finite and within ±{MAX_EXPOSURE_STOPS} stops"
        );
    }
    Ok(())
}

/// A spinner on stderr for one step of a command that can take seconds (loading, building
/// the lights and PEMs, setting up the shadow maps, a single frame), with the time spent so
/// far; cleared when the step ends. Hidden with `quiet`, and drawn only on a terminal (so
/// nothing of it reaches logs or pipes).
pub struct Step {
    bar: indicatif::ProgressBar,
}

impl Step {
    /// Starts the spinner for `label` (a phrase such as `"building the lights and PEMs"`).
    pub fn start(quiet: bool, label: &str) -> Step {
        let bar = if quiet {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new_spinner()
        };
        if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
            bar.set_style(style);
        }
        bar.set_message(label.to_string());
        bar.enable_steady_tick(std::time::Duration::from_millis(120));
        Step { bar }
    }
}

impl Drop for Step {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
