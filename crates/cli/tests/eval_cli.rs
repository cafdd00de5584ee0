//! `pemlight eval --quick` end to end: the markdown table, the JSON and the CSV are
//! well-formed, hold exactly one cell per (scene, environment, material case, method) with
//! finite metrics and the case's fields, and report the references' noise floor; the grid is
//! a PNG of the expected shape. And a bad flag fails naming it, before writing anything.
//!
//! The run needs a GPU adapter (lavapipe in CI). Without one the test prints why and passes,
//! unless `PEMLIGHT_REQUIRE_GPU` is set (`pemlight_gpu::testing::test_context`). `--quick`
//! needs no data folder (the built-in scene and environment).

use std::collections::HashSet;
use std::path::Path;
use std::process::{Command, Output};

/// The eight bytes every PNG file starts with.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

fn pemlight(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args(args)
        .current_dir(dir)
        // The quick run must not depend on the data folder: point it at nothing.
        .env("PEMLIGHT_DATA", dir.join("no-data"))
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn strings(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|s| s.as_str().expect("a string").to_string())
        .collect()
}

/// A number of a table cell, without the bold markers.
fn number(text: &str) -> f64 {
    let t = text.trim().trim_matches('*');
    t.parse()
        .unwrap_or_else(|_| panic!("'{text}' is not a number"))
}

/// The rows of the markdown table under the heading `## {title}`: the cells of each line
/// between the header rule and the next blank line.
fn table_rows(md: &str, title: &str) -> Vec<Vec<String>> {
    let heading = format!("## {title}");
    let mut lines = md.lines().skip_while(|l| !l.starts_with(&heading)).skip(1);
    let mut rows = Vec::new();
    let mut header_seen = false;
    for line in lines.by_ref() {
        if line.trim().is_empty() {
            if header_seen {
                break;
            }
            continue;
        }
        if !line.starts_with('|') {
            continue;
        }
        let cells: Vec<String> = line
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect();
        if !header_seen {
            header_seen = true; // the header
            continue;
        }
        if cells
            .iter()
            .all(|c| !c.is_empty() && c.chars().all(|ch| ch == '-' || ch == ':'))
        {
            continue; // the rule
        }
        rows.push(cells);
    }
    rows
}

/// FLIP in [0, 1], a finite non-negative relative MSE, at least one pixel.
fn finite_metrics(m: &serde_json::Value) {
    let flip = m["flip"].as_f64().unwrap_or(f64::NAN);
    let rel = m["rel_mse"].as_f64().unwrap_or(f64::NAN);
    assert!((0.0..=1.0).contains(&flip), "FLIP out of [0, 1]: {m}");
    assert!(rel.is_finite() && rel >= 0.0, "{m}");
    assert!(m["pixels"].as_u64().unwrap_or(0) > 0, "{m}");
}

#[test]
fn quick_eval_writes_one_cell_per_case_with_finite_metrics() {
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = pemlight(dir.path(), &["eval", "--quick", "--quiet", "--out", "run"]);
    assert!(
        out.status.success(),
        "eval --quick failed: {}",
        stderr(&out)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("Mrays/s") && stdout.contains("noise floor"),
        "{stdout}"
    );
    let run = dir.path().join("run");

    // JSON: the settings say what the matrix is; one cell per case, finite metrics.
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("results.json")).unwrap()).unwrap();
    let s = &v["settings"];
    let (scenes, envs, methods) = (
        strings(&s["scenes"]),
        strings(&s["envs"]),
        strings(&s["methods"]),
    );
    let labels: Vec<String> = s["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["label"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(scenes, ["built-in"]);
    assert_eq!(envs, ["default"]);
    // One Phong case and one glTF case.
    assert_eq!(labels, ["phong:g=0.9", "gltf:r=0.25,m=1"]);
    assert_eq!(methods, ["regions6", "paper6", "none", "ao"]);
    let cells = v["cells"].as_array().unwrap();
    let cases = scenes.len() * envs.len() * labels.len() * methods.len();
    assert_eq!(cells.len(), cases);
    let mut seen = HashSet::new();
    for c in cells {
        let key = (
            c["scene"].as_str().unwrap().to_string(),
            c["env"].as_str().unwrap().to_string(),
            c["case"].as_str().unwrap().to_string(),
            c["method"].as_str().unwrap().to_string(),
        );
        assert!(scenes.contains(&key.0) && envs.contains(&key.1), "{c}");
        assert!(labels.contains(&key.2), "{c}");
        assert!(methods.contains(&key.3), "{c}");
        // The case's fields beside the cell.
        if key.2 == "phong:g=0.9" {
            assert_eq!(c["model"], "phong", "{c}");
            assert_eq!(c["gloss"].as_f64(), Some(0.9), "{c}");
            assert!(c["roughness"].is_null() && c["metallic"].is_null(), "{c}");
        } else {
            assert_eq!(c["model"], "gltf", "{c}");
            assert!(c["gloss"].is_null(), "{c}");
            assert_eq!(c["roughness"].as_f64(), Some(0.25), "{c}");
            assert_eq!(c["metallic"].as_f64(), Some(1.0), "{c}");
        }
        assert_eq!(c["sheen"], false, "{c}");
        assert!(seen.insert(key), "a case appears twice: {c}");
        // The built-in knot is in view above its ground: both regions have pixels, the
        // object fewer than the whole mask.
        finite_metrics(&c["mask"]);
        finite_metrics(&c["object"]);
        assert!(
            c["object"]["pixels"].as_u64() < c["mask"]["pixels"].as_u64(),
            "{c}"
        );
    }
    // The noise floor: one reference row per (scene, environment, case), finite.
    let refs = v["references"].as_array().unwrap();
    assert_eq!(refs.len(), scenes.len() * envs.len() * labels.len());
    for r in refs {
        finite_metrics(&r["noise"]);
        finite_metrics(&r["object_noise"]);
    }
    assert!(v["reference_rays_per_second"].as_f64().unwrap() > 0.0);
    // A summary per case for each of the two regions.
    assert_eq!(v["summary"].as_array().unwrap().len(), 2 * labels.len());

    // Markdown: per scene × environment a table for each region, a row per case, noise
    // floor + methods, each cell two numbers.
    let md = std::fs::read_to_string(run.join("table.md")).unwrap();
    assert!(md.contains("noise floor"), "{md}");
    for (scene, env, region) in scenes.iter().flat_map(|s| {
        envs.iter()
            .flat_map(move |e| ["whole hit mask", "object only"].map(|r| (s, e, r)))
    }) {
        {
            let rows = table_rows(&md, &format!("{scene} · {env} · {region}"));
            assert_eq!(rows.len(), labels.len(), "{scene} · {env}:\n{md}");
            for (row, label) in rows.iter().zip(&labels) {
                assert_eq!(&row[0], label, "{row:?}");
                assert_eq!(row.len(), 2 + methods.len(), "{row:?}");
                for cell in &row[1..] {
                    let (flip, rel) = cell
                        .split_once(" / ")
                        .unwrap_or_else(|| panic!("'{cell}' is not 'FLIP / relMSE'"));
                    let (flip, rel) = (number(flip), number(rel));
                    assert!((0.0..=1.0).contains(&flip) && rel.is_finite(), "{cell}");
                }
            }
        }
    }
    for region in ["whole hit mask", "object only"] {
        let summary = table_rows(&md, &format!("Which method wins per case: {region}"));
        assert_eq!(summary.len(), labels.len(), "{md}");
        for row in &summary {
            assert!(
                methods.contains(&row[1]) && methods.contains(&row[2]),
                "{row:?}"
            );
        }
    }

    // CSV: a header and one row per cell, all of equal width.
    let mut csv = csv::Reader::from_path(run.join("results.csv")).unwrap();
    let header = csv.headers().unwrap().clone();
    for key in [
        "scene",
        "env",
        "case",
        "model",
        "gloss",
        "roughness",
        "metallic",
        "sheen",
        "method",
        "flip",
        "rel_mse",
        "object_flip",
        "noise_flip",
    ] {
        assert!(header.iter().any(|h| h == key), "no {key} in {header:?}");
    }
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), cases);
    assert!(rows.iter().all(|r| r.len() == header.len()));

    // The grid: a PNG with one row per case and one column per method plus the reference,
    // so wider than that many thumbnails side by side.
    let png = std::fs::read(run.join("grid.png")).unwrap();
    assert_eq!(png[..8], PNG_SIGNATURE);
    let img = image::load_from_memory(&png).unwrap();
    let thumb = s["thumb"].as_u64().unwrap() as u32;
    let (w, h) = (s["width"].as_u64().unwrap(), s["height"].as_u64().unwrap());
    let thumb_h = (thumb as f64 * h as f64 / w as f64).round() as u32;
    assert!(
        img.width() > thumb * (1 + methods.len() as u32),
        "{}",
        img.width()
    );
    assert!(
        img.height() > thumb_h * labels.len() as u32,
        "{}",
        img.height()
    );
}

/// An unknown method is refused before any work: exit status 2, the flag and value named,
/// no output folder.
#[test]
fn unknown_method_names_the_flag_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = pemlight(
        dir.path(),
        &["eval", "--quick", "--methods", "pem6,phong", "--out", "run"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(e.contains("--methods phong"), "{e}");
    assert!(
        !dir.path().join("run").exists(),
        "an output folder was created"
    );
}

/// A bad material case is refused before any work: exit status 2, the flag and the bad
/// token named, no output folder.
#[test]
fn bad_material_case_names_the_flag_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (
            &["--materials", "gltf:r=0.5", "gltf:r=0.5,m=3"][..],
            "--materials gltf:r=0.5,m=3: 'm=3'",
        ),
        (
            &["--materials", "velvet:r=1"][..],
            "--materials velvet:r=1: unknown model 'velvet'",
        ),
        (
            &["--grid-materials", "gltf:rough=1"][..],
            "--grid-materials gltf:rough=1: unknown key 'rough'",
        ),
    ] {
        let mut all = vec!["eval", "--quick", "--out", "run"];
        all.extend_from_slice(args);
        let out = pemlight(dir.path(), &all);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains(expected), "{args:?}: {e}");
        assert!(
            !dir.path().join("run").exists(),
            "an output folder was created"
        );
    }
}
