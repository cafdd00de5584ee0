//! A long `pemlight render --frames` run of the animated built-in scene keeps its resident
//! memory flat: every frame is written as it is rendered and only its times are kept.
//!
//! The process measures itself: `--json` reports its `VmRSS` (from `/proc/self/status`)
//! after frames 1, 2, 4, 8, … and after the last, so the samples are taken at points of the
//! run's progress, not of the clock. After the warm-up no sample may exceed the one at the
//! end of the warm-up by more than [`RSS_MARGIN_KIB`].
//!
//! The run is tiny (32×24 pixels, N = 1, faces of 8 texels, shadow maps of 16²), so that
//! [`FRAMES`] frames of the default method take well under a minute on lavapipe. It needs a
//! GPU adapter (lavapipe in CI); without one the test prints why and passes, unless
//! `PEMLIGHT_REQUIRE_GPU` is set. Linux only (`/proc`).

use std::process::Command;

/// Frames of the run.
const FRAMES: usize = 2000;

/// The sample that ends the warm-up (the driver's pools, the allocator's arenas and the
/// output folder's directory blocks have grown to their working size by then).
const WARMUP_FRAMES: usize = 128;

/// KiB that resident memory may rise above the warm-up sample, at any later sample. Runs on
/// lavapipe swing by up to 3.4 MiB between samples (the driver's and the allocator's pools);
/// keeping each 32×24 frame's linear image (9 KiB) and its times, as `render` once did, rises
/// by about 18 MiB over the [`FRAMES`] − [`WARMUP_FRAMES`] frames after the warm-up, so the
/// margin catches that with room to spare.
const RSS_MARGIN_KIB: u64 = 6 * 1024;

#[test]
fn a_long_render_keeps_resident_memory_flat() {
    if !std::path::Path::new("/proc/self/status").exists() {
        eprintln!("skipping: no /proc/self/status to read resident memory from");
        return;
    }
    if pemlight_gpu::testing::test_context().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let frames = FRAMES.to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_pemlight"))
        .args([
            "render",
            "--size",
            "32x24",
            "--lights",
            "1",
            "--face",
            "8",
            "--shadow-map",
            "16",
            "--no-background",
            "--frames",
            &frames,
            "--fps",
            "30",
            "--out",
            "f_%04d.png",
            "--json",
            "stats.json",
            "--quiet",
        ])
        .current_dir(dir.path())
        .env("RUST_LOG", "warn")
        .output()
        .expect("the pemlight binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "render failed: {err}");
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["frames"].as_u64(), Some(FRAMES as u64));
    assert_eq!(stats["outputs"]["count"].as_u64(), Some(2 * FRAMES as u64));
    let samples: Vec<(usize, u64)> = stats["resident_kib"]
        .as_array()
        .expect("resident_kib samples")
        .iter()
        .map(|s| {
            (
                s["frames"].as_u64().unwrap() as usize,
                s["kib"].as_u64().unwrap(),
            )
        })
        .collect();
    let base = samples
        .iter()
        .find(|s| s.0 == WARMUP_FRAMES)
        .unwrap_or_else(|| panic!("no sample at frame {WARMUP_FRAMES}: {samples:?}"))
        .1;
    let later: Vec<&(usize, u64)> = samples.iter().filter(|s| s.0 > WARMUP_FRAMES).collect();
    assert!(
        later.len() >= 3 && later.last().unwrap().0 == FRAMES,
        "{samples:?}"
    );
    for &&(frame, kib) in &later {
        assert!(
            kib <= base + RSS_MARGIN_KIB,
            "resident memory rose from {base} KiB after {WARMUP_FRAMES} frames to {kib} KiB \
             after {frame} (margin {RSS_MARGIN_KIB} KiB); samples {samples:?}"
        );
    }
    eprintln!("resident KiB by frames: {samples:?}");
}
