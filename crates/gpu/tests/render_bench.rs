//! Benchmark of the shadow-map strategies (not a pass/fail test: it is `#[ignore]`d and
//! only reports). Run:
//!
//! ```text
//! cargo test --release -p pemlight-gpu --test render_bench -- --ignored --nocapture
//! ```
//!
//! Environment: `PEMLIGHT_BENCH_LIGHTS` (default 64), `PEMLIGHT_BENCH_MAP` (shadow-map size,
//! default 512), `PEMLIGHT_BENCH_RUNS` (default 5), `PEMLIGHT_BENCH_JSON` (write the report
//! there instead of stdout). When the data folder given by `PEMLIGHT_DATA` (`docs/data.md`)
//! holds `mesh/dragon_vrip_res3.ply` the scene is the dragon on the default environment, else
//! a sphere on a ground plane, and the dragon is recorded as skipped
//! (`pemlight_core::test_data::skip`).

mod render_support;

use glam::Vec3;
use pemlight_core::scene::settings::{ShadowMode, ShadowSettings};
use pemlight_gpu::render::bench::bench_shadow_strategies;
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::RendererOptions;
use render_support::*;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
#[ignore = "benchmark: run with --ignored --nocapture"]
fn bench_shadow_map_strategies() {
    let Some(ctx) = ctx() else { return };
    let n: usize = env_or("PEMLIGHT_BENCH_LIGHTS", 64);
    let map: u32 = env_or("PEMLIGHT_BENCH_MAP", 512);
    let runs: usize = env_or("PEMLIGHT_BENCH_RUNS", 5);
    let dragon = pemlight_core::test_data::data_dir().join("mesh/dragon_vrip_res3.ply");
    let (mut s, what) = if dragon.is_file() {
        let (meshes, _) = pemlight_core::scene::load_mesh_file(&dragon, glam::Mat4::IDENTITY)
            .expect("dragon loads");
        let b = meshes
            .iter()
            .fold(pemlight_core::scene::Aabb::EMPTY, |b, m| {
                b.union(m.bounds())
            });
        let cam = pemlight_core::scene::auto_camera(b, 40.0, 256, 256);
        (scene(meshes, cam), "dragon_vrip_res3.ply")
    } else {
        pemlight_core::test_data::skip(
            "pemlight-gpu::render_bench::bench_shadow_map_strategies",
            &format!(
                "no test data: {} missing, benchmarking a sphere instead (set {} to the data \
                 folder, see docs/data.md)",
                dragon.display(),
                pemlight_core::test_data::DATA_ENV
            ),
        );
        let meshes = vec![
            uv_sphere(
                Vec3::new(0.0, 1.0, 0.0),
                1.0,
                64,
                96,
                material(0.4, 0.4, 0.8),
            ),
            quad(0.0, 0.0, 0.0, 3.0, material(0.5, 0.0, 0.0)),
        ];
        (
            scene(meshes, camera(Vec3::new(3.0, 3.0, 4.0), Vec3::ZERO, 45.0)),
            "sphere",
        )
    };
    s.camera.width = 256;
    s.camera.height = 256;
    let lighting = lighting(&ctx, pemlight_core::env::default_environment(128), n);
    let options = RendererOptions {
        shadows: ShadowSettings {
            mode: ShadowMode::Paper,
            map_size: map,
            ..ShadowSettings::default()
        },
        ..RendererOptions::default()
    };
    let timings = bench_shadow_strategies(&ctx, &s, &lighting, options, runs).expect("bench");
    let report = serde_json::json!({
        "adapter": ctx.info.name,
        "backend": ctx.info.backend,
        "scene": what,
        "triangles": s.triangle_count(),
        "lights": n,
        "shadow_map_size": map,
        "runs": runs,
        "strategies": timings,
    });
    let text = serde_json::to_string_pretty(&report).unwrap();
    match std::env::var_os("PEMLIGHT_BENCH_JSON") {
        Some(p) => std::fs::write(&p, text + "\n").expect("write the report"),
        None => println!("{text}"),
    }
}
