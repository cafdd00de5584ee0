//! `pemlight eval --quick` and `pemlight bench --quick` through the binary against the same
//! studies run directly through `pemlight_study` with the same settings: the reports agree
//! in every field but the timings (every metric of every cell, the CSV and the grid of the
//! eval; the scenes, N, memory bytes and table rows of the bench).
//!
//! Numbers agree to within [`LAST_BITS`] of their size, not bit for bit: the two are different
//! executables, and FLIP's colour conversion calls `cbrtf`, which the linker resolves to the
//! Rust runtime's own copy (compiler-builtins' `libm`) in the `pemlight` binary and to the
//! system's C library in this test's; the two may round the last bit differently.
//! Everything else — names, counts, pixels, bytes, the markdown's tables, the grid's
//! pixels — is compared exactly.
//!
//! The runs need a GPU adapter (lavapipe in CI). Without one the tests print why and pass,
//! unless `PEMLIGHT_REQUIRE_GPU` is set (`pemlight_gpu::testing::test_context`). Both sides
//! use the data folder of `PEMLIGHT_DATA` (`pemlight_core::test_data`) and the backend of
//! `PEMLIGHT_TEST_BACKEND`.

use pemlight_core::test_data;
use pemlight_gpu::context::GpuContext;
use pemlight_study::bench::{BenchInputs, BenchRequest, BenchSettings};
use pemlight_study::eval::{EvalInputs, EvalPlan, EvalRequest};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Runs the binary in `dir` with `args` and the data folder `data`; panics with its stderr
/// unless it succeeds.
fn pemlight(dir: &Path, data: &Path, args: &[&str]) {
    let backend = std::env::var("PEMLIGHT_TEST_BACKEND").unwrap_or_default();
    let backend = if backend.is_empty() { "any" } else { &backend };
    let out = Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args(args)
        .args(["--backend", &backend.to_ascii_lowercase()])
        .current_dir(dir)
        .env("PEMLIGHT_DATA", data)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs");
    assert!(
        out.status.success(),
        "pemlight {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// CSV text as a JSON array of rows (the header first), each field a number where it reads
/// as one, else a string.
fn csv_value(text: &str) -> Value {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(text.as_bytes());
    let field = |f: &str| match f.parse::<f64>() {
        Ok(x) if f.contains(['.', 'e']) => serde_json::json!(x),
        _ => Value::String(f.to_string()),
    };
    Value::Array(
        r.records()
            .map(|row| Value::Array(row.unwrap().iter().map(field).collect()))
            .collect(),
    )
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `v` without the members named by `timing` (at any depth).
fn without(v: &Value, timing: &dyn Fn(&str) -> bool) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| !timing(k))
                .map(|(k, x)| (k.clone(), without(x, timing)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(|x| without(x, timing)).collect()),
        other => other.clone(),
    }
}

/// Relative difference allowed between two numbers of the reports (module docs): a few
/// units in the last place of an `f64`.
const LAST_BITS: f64 = 1e-13;

/// Fails, naming the first place where they differ, unless `a` and `b` have the same
/// members, lengths, strings and integers, and floats within [`LAST_BITS`].
fn assert_same(a: &Value, b: &Value, at: &str) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys = |m: &serde_json::Map<String, Value>| m.keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(x), keys(y), "members of {at}");
            for (k, v) in x {
                assert_same(v, &y[k], &format!("{at}.{k}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "length of {at}");
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                assert_same(v, w, &format!("{at}[{i}]"));
            }
        }
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= LAST_BITS * x.abs().max(y.abs()),
                "{at}: {x} against {y}"
            );
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn context() -> Option<GpuContext> {
    pemlight_gpu::testing::test_context()
}

#[test]
fn quick_eval_gives_the_library_report() {
    let Some(ctx) = context() else { return };
    let dir = tempfile::tempdir().unwrap();
    let data = test_data::data_dir();
    let out = dir.path().join("eval");
    let out_arg = out.to_str().unwrap();
    pemlight(
        dir.path(),
        &data,
        &["eval", "--quick", "--quiet", "--out", out_arg],
    );

    let request = EvalRequest {
        quick: true,
        out: Some(out.clone()),
        ..EvalRequest::default()
    };
    let plan = EvalPlan::resolve(&request, &data).unwrap();
    let inputs = EvalInputs::load(&plan).unwrap();
    let mut renders = (0, 0);
    let lib = pemlight_study::eval::run(&plan, &inputs, &ctx, &mut |p| {
        match p {
            pemlight_study::eval::EvalProgress::Start { renders: n } => renders.0 = n,
            pemlight_study::eval::EvalProgress::Rendered => renders.1 += 1,
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(renders.0, renders.1, "the progress counts every render");
    assert_eq!(
        renders.0,
        2 * 2 + 2 * 4,
        "two references and four methods per case"
    );

    let timing = |k: &str| {
        matches!(
            k,
            "timing" | "seconds" | "rays_per_second" | "reference_rays_per_second"
        )
    };
    let cli = read_json(&out.join("results.json"));
    let report = serde_json::to_value(&lib.report).unwrap();
    assert_eq!(cli["cells"].as_array().unwrap().len(), 8, "{cli}");
    assert_same(
        &without(&cli, &timing),
        &without(&report, &timing),
        "results.json",
    );

    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lib_csv = pemlight_study::eval::csv_text(&lib.report).unwrap();
    assert_same(&csv_value(&csv), &csv_value(&lib_csv), "results.csv");

    // The markdown but its two lines of timings (the rays per second, the wall times).
    let untimed = |md: &str| -> Vec<String> {
        md.lines()
            .filter(|l| !l.contains("Mrays/s") && !l.starts_with("Wall time"))
            .map(str::to_string)
            .collect()
    };
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert_eq!(
        untimed(&md),
        untimed(&pemlight_study::eval::markdown(&lib.report))
    );

    let grid = image::open(out.join("grid.png")).unwrap().to_rgb8();
    assert!(grid == lib.grid, "grid.png differs from the library's grid");
}

#[test]
fn quick_bench_gives_the_library_report() {
    let Some(ctx) = context() else { return };
    let dir = tempfile::tempdir().unwrap();
    let data = test_data::data_dir();
    pemlight(
        dir.path(),
        &data,
        &[
            "bench", "--quick", "--quiet", "--json", "b.json", "--csv", "b.csv",
        ],
    );

    let request = BenchRequest {
        quick: true,
        ..BenchRequest::default()
    };
    let settings = BenchSettings::resolve(&request, &data).unwrap();
    let inputs = BenchInputs::load(&settings).unwrap();
    let report = pemlight_study::bench::run(&settings, inputs, &ctx, &mut |_| {}).unwrap();

    let timing = |k: &str| k == "ms" || k.ends_with("_ms") || matches!(k, "fps" | "ratio");
    let cli = read_json(&dir.path().join("b.json"));
    let lib = serde_json::to_value(&report).unwrap();
    let frames = cli["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 2 * 2 * 2, "N × shadows × modes: {cli}");
    assert!(frames
        .iter()
        .all(|f| f["per_frame"].as_array().unwrap().len() == 3));
    let timing_or_frames = |k: &str| timing(k) || k == "per_frame";
    assert_same(
        &without(&cli, &timing_or_frames),
        &without(&lib, &timing_or_frames),
        "b.json",
    );

    // The CSV row by row, each time's value left out.
    let rows = |text: &str| -> Value {
        let mut v = csv_value(text);
        for row in v.as_array_mut().unwrap().iter_mut().skip(1) {
            let q = row[6].as_str().unwrap().to_string();
            if timing(&q) || q == "frame_time_ratio" {
                row[7] = Value::Null;
            }
        }
        v
    };
    let csv = std::fs::read_to_string(dir.path().join("b.csv")).unwrap();
    let lib_csv = pemlight_study::bench::csv_text(&report).unwrap();
    assert!(rows(&csv).as_array().unwrap().len() > 1, "{csv}");
    assert_same(&rows(&csv), &rows(&lib_csv), "b.csv");
}
