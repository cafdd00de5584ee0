//! `pemlight bench --quick` end to end: the run finishes and its outputs are well-formed
//! (the JSON parses and has the report's keys, the CSV has a header and rows of equal width,
//! the PNG has the PNG signature). Nothing about the timings themselves is checked.
//!
//! The run needs a GPU adapter (lavapipe in CI). Without one the test prints why and passes,
//! unless `PEMLIGHT_REQUIRE_GPU` is set (`pemlight_gpu::testing::test_context`). The data
//! folder is the one given by `PEMLIGHT_DATA` (`docs/data.md`,
//! `pemlight_core::test_data`); without it `--quick` benches the built-in scene instead of
//! the teapot, which the test checks too, and records the teapot part as skipped (a failure
//! with `PEMLIGHT_REQUIRE_DATA=1`).

use pemlight_core::test_data;
use std::path::Path;
use std::process::{Command, Output};

/// The eight bytes every PNG file starts with.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// The teapot of the paper's benchmark, relative to the data folder.
const TEAPOT: &str = "mesh/teapot.obj";

fn pemlight(dir: &Path, data: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args(args)
        .current_dir(dir)
        .env("PEMLIGHT_DATA", data)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn quick_bench_writes_well_formed_json_csv_and_png() {
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let data = test_data::data_dir();
    let teapot = data.join(TEAPOT).is_file();
    if !teapot {
        test_data::skip(
            "pemlight::bench_smoke::quick_bench_writes_well_formed_json_csv_and_png",
            &format!(
                "no test data: {} missing, so `bench --quick` benches the built-in scene \
                 instead of the teapot (set {} to the data folder, see docs/data.md)",
                data.join(TEAPOT).display(),
                test_data::DATA_ENV
            ),
        );
    }
    let out = pemlight(
        dir.path(),
        &data,
        &[
            "bench", "--quick", "--quiet", "--json", "b.json", "--csv", "b.csv", "--png", "b.png",
        ],
    );
    assert!(
        out.status.success(),
        "bench --quick failed: {}",
        stderr(&out)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("frame time"), "{stdout}");

    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("b.json")).unwrap()).unwrap();
    for key in [
        "device",
        "settings",
        "scenes",
        "frames",
        "ratios",
        "against_lights",
        "memory",
        "rebuild",
        "notes",
    ] {
        assert!(v.get(key).is_some(), "report lacks {key}");
    }
    let scene = v["scenes"][0]["name"].as_str().unwrap();
    assert_eq!(scene, if teapot { "teapot" } else { "built-in" });
    // Two N × two modes × two shadow modes (regions, lights) of one scene, each measured or
    // skipped with a reason.
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 8, "{frames:?}");
    for f in frames {
        let measured = f["median"].is_object();
        assert!(measured || f["skipped"].is_string(), "{f}");
        if measured {
            for key in [
                "frame_ms",
                "shadow_render_ms",
                "shadow_blur_ms",
                "shading_ms",
                "other_ms",
            ] {
                assert!(f["median"][key].is_number(), "{key} missing in {f}");
            }
            assert!(f["time_source"].is_string(), "{f}");
        }
    }
    for key in ["limits", "pems", "shadow_maps"] {
        assert!(v["memory"].get(key).is_some(), "memory lacks {key}");
    }
    assert_eq!(v["memory"]["pems"].as_array().unwrap().len(), 12);
    // Two formats × five map sizes × the eight numbers of lights of the shadow table.
    assert_eq!(
        v["memory"]["shadow_maps"].as_array().unwrap().len(),
        2 * 5 * 8
    );
    assert_eq!(v["rebuild"].as_array().unwrap().len(), 2);
    // The renderer's sparse rebuild is measured at every N, and the sparse memory table
    // (faces of 128², N ≤ 256 under --quick) is not empty.
    for row in v["rebuild"].as_array().unwrap() {
        assert!(row["sparse_gpu_ms"].as_f64().is_some(), "{row}");
        assert!(row["sparse_bytes"].as_u64().unwrap() > 0, "{row}");
    }
    let sparse = v["sparse_memory"].as_array().unwrap();
    assert_eq!(sparse.len(), 6);
    assert!(sparse.iter().all(|m| m["cubes"].as_f64().unwrap() >= 1.0));

    let mut csv = csv::Reader::from_path(dir.path().join("b.csv")).unwrap();
    let header = csv.headers().unwrap().clone();
    assert_eq!(
        header.iter().collect::<Vec<_>>(),
        [
            "table", "scene", "mode", "lights", "size", "format", "quantity", "value", "unit",
            "source", "note"
        ]
    );
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.unwrap()).collect();
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|r| r.len() == header.len()));
    for table in ["frame_time", "memory_pem", "memory_shadow", "rebuild"] {
        assert!(rows.iter().any(|r| &r[0] == table), "no {table} rows");
    }

    let png = std::fs::read(dir.path().join("b.png")).unwrap();
    assert_eq!(png[..8], PNG_SIGNATURE);
}

/// Outside `--quick`, a missing data folder is an error that names the missing file and the
/// variable to set, before any GPU work and without writing anything.
#[test]
fn missing_data_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("no-data");
    let out = pemlight(
        dir.path(),
        &data,
        &["bench", "--scene", "dragon", "--json", "b.json"],
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no-data/mesh/dragon_vrip_res3.ply"), "{err}");
    assert!(err.contains("PEMLIGHT_DATA"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!dir.path().join("b.json").exists());
}
