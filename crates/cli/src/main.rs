//! `pemlight`: the command-line tool. It parses arguments, calls the libraries and reports;
//! all the work lives in `pemlight-core`, `pemlight-gpu` and `pemlight-reference`.
//!
//! Every failure caused by input (a missing or corrupt file, a bad flag value, a request
//! beyond the device's limits) is printed as `error: …` naming the file or flag, and the
//! process exits with status 2 without leaving a partial output file.

mod cmd;
mod plot;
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
    /// Render a scene in real time on the GPU: PEM lighting with variance-shadow-map
    /// visibility per region, or one of the baselines (`--shadows none|ao|lights`).
    Render(cmd::render::RenderArgs),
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
    let result = match &cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Lights(a) => cmd::lights::run(a),
        Command::Lobes(a) => cmd::lobes::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::Reference(a) => cmd::reference::run(a),
        Command::Compare(a) => cmd::compare::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Eval(a) => cmd::eval::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// Warnings from every crate and progress information from pemlight's own, on stderr;
/// `RUST_LOG` overrides (for example `RUST_LOG=debug`).
fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        EnvFilter::new(
            "warn,pemlight=info,pemlight_core=info,pemlight_gpu=info,pemlight_reference=info",
        )
    });
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .init();
}
