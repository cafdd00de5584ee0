//! Benchmark of the shadow-map strategies (not a pass/fail test: it is `#[ignore]`d and
//! only reports). Run:
//!
//! ```text
//! cargo test --release -p pemlight-study --test shadow_strategies -- --ignored --nocapture
//! ```
//!
//! Environment: `PEMLIGHT_BENCH_LIGHTS` (default 64), `PEMLIGHT_BENCH_MAP` (shadow-map size,
//! default 512), `PEMLIGHT_BENCH_RUNS` (default 5), `PEMLIGHT_BENCH_JSON` (write the report
//! there instead of stdout). When the data folder given by `PEMLIGHT_DATA` (`docs/data.md`)
//! holds `mesh/dragon_vrip_res3.ply` the scene is the dragon on the default environment, else
//! a sphere on a ground plane, and the dragon is recorded as skipped
//! (`pemlight_core::test_data::skip`).

use glam::Vec3;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::pem::FilterKind;
use pemlight_core::scene::settings::{ShadowMode, ShadowSettings};
use pemlight_core::scene::{Camera, EnvSource, EnvSpec, Material, Mesh, Scene};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::{Lighting, RendererOptions};
use pemlight_gpu::PemFormat;
use pemlight_study::shadow_strategies::bench_shadow_strategies;

/// A grey material.
fn material(kd: f32, ks: f32, gloss: f32) -> Material {
    Material::phong(Vec3::splat(kd), Vec3::splat(ks), gloss)
}

/// `meshes` seen by a camera at `origin` looking at `target` (the image size is set below).
fn scene(meshes: Vec<Mesh>, camera: Camera) -> Scene {
    let env = EnvSpec {
        source: EnvSource::Constant(Vec3::ONE),
        ..EnvSpec::default()
    };
    Scene::new(meshes, camera, env)
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
#[ignore = "benchmark: run with --ignored --nocapture"]
fn bench_shadow_map_strategies() {
    let Some(ctx) = pemlight_gpu::testing::test_context() else {
        return;
    };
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
            "pemlight-study::shadow_strategies::bench_shadow_map_strategies",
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
            scene(
                meshes,
                Camera {
                    origin: Vec3::new(3.0, 3.0, 4.0),
                    target: Vec3::ZERO,
                    up: Vec3::Y,
                    fov_y_deg: 45.0,
                    width: 256,
                    height: 256,
                },
            ),
            "sphere",
        )
    };
    s.camera.width = 256;
    s.camera.height = 256;
    let lighting = Lighting::new(
        &ctx,
        pemlight_core::env::default_environment(128),
        n,
        SplitMode::Global,
        &FilterKind::SqrtCos,
        PemFormat::Rgba16Float,
    )
    .expect("lighting builds");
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
