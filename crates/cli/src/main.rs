//! `pemlight`: the command-line tool. It parses arguments, calls the libraries and reports;
//! all the work lives in `pemlight-core`, `pemlight-gpu`, `pemlight-reference`,
//! `pemlight-viewer` and the studies' `pemlight-study`.
//!
//! Every failure caused by input (a missing or corrupt file, a bad flag value, a request
//! beyond the device's limits) is printed as `error: …` naming the file or flag, and the
//! process exits with status 2 without leaving a partial output file.

mod cmd;
mod scene_args;

use clap::{Parser, Subcommand};

/// Image-based lighting with self-shadowing on glossy surfaces (Knuth et al., VMV 2014).
#[derive(Parser, Debug)]
#[command(name = "pemlight", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the GPU adapter, backend, driver and the limits pemlight relies on.
    Info(cmd::info::InfoArgs),
    /// Cut an environment into N equal-energy regions by median cut and report their lights.
    Lights(cmd::lights::LightsArgs),
    /// The filter study: how well each pyramid filter approximates the Phong lobe
    /// (the paper's Figures 4 and 5), the calibration λ(g), and the fitted filter.
    Lobes(cmd::lobes::LobesArgs),
    /// Render a scene in real time on the GPU: by default each median-cut region's light
    /// computed exactly where it can be, with its variance shadow map (`--shadows regions`);
    /// the paper's PEM pipeline (`--shadows paper`) or a baseline (`none`, `ao`, `lights`).
    Render(cmd::render::RenderArgs),
    /// Open the real-time renderer in a window with live controls (the same scene flags as
    /// `render`); `--script FILE` drives it without a person.
    View(cmd::view::ViewArgs),
    /// Render the ground truth of the shading model on the CPU by Monte Carlo.
    Reference(cmd::reference::ReferenceArgs),
    /// Compare two images: RMSE, relative MSE, PSNR and FLIP, with a false-colour error image.
    Compare(cmd::compare::CompareArgs),
    /// Frame time against the number of lights, memory, PEM rebuild time.
    Bench(cmd::bench::BenchArgs),
    /// The quality matrix: every method against the reference over scenes, environments
    /// and glossiness; a markdown table (FLIP and relative MSE), JSON, CSV and an image grid.
    Eval(cmd::eval::EvalArgs),
}

fn main() -> std::process::ExitCode {
    init_logging();
    let cli = Cli::parse();
    ensure_runtime_dir();
    let result = match &cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Lights(a) => cmd::lights::run(a),
        Command::Lobes(a) => cmd::lobes::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::View(a) => cmd::view::run(a),
        Command::Reference(a) => cmd::reference::run(a),
        Command::Compare(a) => cmd::compare::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Eval(a) => cmd::eval::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_message(&e));
            std::process::ExitCode::from(2)
        }
    }
}

/// Warnings from every crate and progress information from pemlight's own, on stderr;
/// `RUST_LOG` overrides (for example `RUST_LOG=debug`). The GL backend's EGL messages are
/// left out: adapter selection probes every backend, and on a machine without GL drivers
/// EGL reports its failed initialisation at error level although the run goes on through
/// Vulkan (a run that finds no adapter at all says so itself).
fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        EnvFilter::new(
            "warn,wgpu_hal::gles::egl=off,pemlight=info,pemlight_core=info,pemlight_gpu=info,\
             pemlight_reference=info,pemlight_study=info",
        )
    });
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .init();
}

/// The error and its causes on one line, `outer: cause: …`, each cause once. Many error types
/// both print their source in their own message (`cannot read x: No such file …`) and return
/// it as `source()`, so anyhow's `{:#}` would print the OS error twice; a cause whose text is
/// already in the line is left out.
fn error_message(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.is_empty() {
            line = text;
        } else if !text.is_empty() && !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

/// Gives the Vulkan drivers a valid `XDG_RUNTIME_DIR` when the environment has none (a CI
/// job, `sudo`, a container, an ssh session without a login manager).
///
/// Mesa installs an implicit Vulkan layer, `VK_LAYER_MESA_device_select`, that the loader puts
/// under every Vulkan application. In `vkEnumeratePhysicalDevices` (which wgpu calls twice,
/// for the count and for the list) it asks the Wayland client library for a compositor, to
/// put the display's GPU first; without a valid `XDG_RUNTIME_DIR` that library prints
/// `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` on stderr, although no
/// window is wanted and the run succeeds, while our own `error:` lines mean a failed run
/// (exit 2). With a valid folder and no compositor in it the probe fails silently. So when
/// the variable is unset, empty, relative or not a folder, it is pointed at a private one,
/// `$TMPDIR/pemlight-runtime-<uid>` (mode 0700, created if missing, used only if it is a real
/// folder of ours that nobody else can enter), before any wgpu instance exists and before any
/// thread starts. A valid value is left alone, and so is the layer (disabling it with
/// `NODEVICE_SELECT=1` would also silence it, but would override a user's
/// `MESA_VK_DEVICE_SELECT`).
fn ensure_runtime_dir() {
    #[cfg(target_os = "linux")]
    {
        let valid = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|v| {
            let p = std::path::Path::new(&v);
            p.is_absolute() && p.is_dir()
        });
        if !valid {
            if let Some(dir) = private_runtime_dir() {
                std::env::set_var("XDG_RUNTIME_DIR", dir);
            }
        }
    }
}

/// `$TMPDIR/pemlight-runtime-<uid>`, created with mode 0700 if missing; `None` when it cannot
/// be created or is not a folder owned by this user with no access for others (then the
/// environment is left as it is).
#[cfg(target_os = "linux")]
fn private_runtime_dir() -> Option<std::path::PathBuf> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    // /proc/self belongs to the process's effective user.
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = std::env::temp_dir().join(format!("pemlight-runtime-{uid}"));
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(_) => return None,
    }
    let meta = std::fs::symlink_metadata(&dir).ok()?;
    (meta.is_dir() && meta.uid() == uid && meta.mode() & 0o077 == 0).then_some(dir)
}

#[cfg(test)]
mod tests {
    use super::error_message;
    use std::fmt;

    /// An error that prints its source in its own message and also returns it, as the
    /// loaders' `cannot read {path}: {source}` variants do.
    #[derive(Debug)]
    struct CannotRead(std::io::Error);

    impl fmt::Display for CannotRead {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "cannot read /x.obj: {}", self.0)
        }
    }

    impl std::error::Error for CannotRead {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    fn not_found() -> std::io::Error {
        std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory")
    }

    #[test]
    fn a_cause_already_in_the_message_is_printed_once() {
        let e = anyhow::Error::new(CannotRead(not_found())).context("--mesh");
        assert_eq!(
            error_message(&e),
            "--mesh: cannot read /x.obj: No such file or directory"
        );
    }

    #[test]
    fn causes_not_in_the_message_are_all_printed() {
        let e = anyhow::Error::new(not_found())
            .context("cannot read /x.obj")
            .context("--mesh");
        assert_eq!(
            error_message(&e),
            "--mesh: cannot read /x.obj: No such file or directory"
        );
        assert_eq!(error_message(&anyhow::anyhow!("plain")), "plain");
    }
}
