//! PEM build time on the CPU and the GPU, and the bytes the PEMs occupy
//! (`cargo bench -p pemlight-study --bench pem_build`).
//!
//! Writes the JSON report ([`pemlight_study::pem_build::PemBuildReport`]) to the path in
//! `PEMLIGHT_BENCH_JSON`, or to stdout; a human-readable table goes to stderr. Without a GPU
//! adapter only the CPU is measured. Environment overrides (all optional):
//! `PEMLIGHT_BENCH_FACES` (e.g. `128,256`), `PEMLIGHT_BENCH_LIGHTS` (e.g. `6,24,64,256`),
//! `PEMLIGHT_BENCH_RUNS` (e.g. `3`), `PEMLIGHT_BENCH_FORMAT` (`f16` or `f32`),
//! `PEMLIGHT_BENCH_CPU` (`0` to skip the CPU builder), `PEMLIGHT_TEST_BACKEND` as for tests.

use pemlight_gpu::{BackendChoice, ContextOptions, GpuContext};
use pemlight_study::pem_build::{bench_pem_build, BenchConfig, PemBuildReport};
use std::process::ExitCode;

fn list(name: &str, default: Vec<usize>) -> Result<Vec<usize>, String> {
    match std::env::var(name) {
        Ok(v) if !v.trim().is_empty() => v
            .split(',')
            .map(|s| {
                s.trim()
                    .parse::<usize>()
                    .map_err(|e| format!("{name}: {s:?}: {e}"))
            })
            .collect(),
        _ => Ok(default),
    }
}

fn config() -> Result<(BenchConfig, BackendChoice), String> {
    let mut c = BenchConfig::default();
    c.faces = list("PEMLIGHT_BENCH_FACES", c.faces)?;
    c.lights = list("PEMLIGHT_BENCH_LIGHTS", c.lights)?;
    c.runs = list("PEMLIGHT_BENCH_RUNS", vec![c.runs])?
        .first()
        .copied()
        .unwrap_or(c.runs);
    if let Ok(f) = std::env::var("PEMLIGHT_BENCH_FORMAT") {
        c.format = f
            .parse()
            .map_err(|e| format!("PEMLIGHT_BENCH_FORMAT: {e}"))?;
    }
    c.cpu = std::env::var("PEMLIGHT_BENCH_CPU").map_or(true, |v| v != "0");
    let backend = match std::env::var("PEMLIGHT_TEST_BACKEND") {
        Ok(v) if !v.is_empty() => v
            .parse()
            .map_err(|e| format!("PEMLIGHT_TEST_BACKEND: {e}"))?,
        _ => BackendChoice::Any,
    };
    Ok((c, backend))
}

fn print_table(report: &PemBuildReport) {
    match &report.adapter {
        Some(a) => eprintln!("adapter: {} ({}, {})", a.name, a.backend, a.device_type),
        None => eprintln!("adapter: none (CPU only)"),
    }
    eprintln!(
        "cpu threads: {}, format {:?}, filter {}, weighting {}, median of {} runs",
        report.cpu_threads, report.format, report.filter, report.weighting, report.runs
    );
    eprintln!(
        "{:<5} {:>5} {:>7} {:>12} {:>14}",
        "", "face", "lights", "median ms", "bytes"
    );
    for e in &report.entries {
        match (&e.skipped, e.median_s) {
            (Some(why), _) => eprintln!(
                "{:<5} {:>5} {:>7}  skipped: {why}",
                e.builder, e.face, e.lights
            ),
            (None, Some(m)) => eprintln!(
                "{:<5} {:>5} {:>7} {:>12.1} {:>14}",
                e.builder,
                e.face,
                e.lights,
                m * 1e3,
                e.bytes
            ),
            (None, None) => eprintln!("{:<5} {:>5} {:>7}  no runs", e.builder, e.face, e.lights),
        }
    }
}

fn main() -> ExitCode {
    // `cargo bench` passes `--bench`; this harness takes no arguments.
    let (config, backend) = match config() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("pem_build: {e}");
            return ExitCode::FAILURE;
        }
    };
    let ctx = match GpuContext::new(&ContextOptions { backend }) {
        Ok(ctx) => Some(ctx),
        Err(e) => {
            eprintln!("pem_build: measuring the CPU only: {e}");
            None
        }
    };
    let report = match bench_pem_build(ctx.as_ref(), &config) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("pem_build: {e}");
            return ExitCode::FAILURE;
        }
    };
    print_table(&report);
    let json = match serde_json::to_string_pretty(&report) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("pem_build: cannot serialise the report: {e}");
            return ExitCode::FAILURE;
        }
    };
    match std::env::var("PEMLIGHT_BENCH_JSON") {
        Ok(path) if !path.is_empty() => {
            if let Err(e) = std::fs::write(&path, json + "\n") {
                eprintln!("pem_build: cannot write {path}: {e}");
                return ExitCode::FAILURE;
            }
            eprintln!("wrote {path}");
        }
        _ => println!("{json}"),
    }
    ExitCode::SUCCESS
}
