//! Rays per second of the CPU reference renderer (docs/design.md "Ground truth"):
//! `cargo bench -p pemlight-reference --bench rays`.
//!
//! The scene is the built-in one (the glossy trefoil-knot tube on its ground plane,
//! [`default_scene`]) seen through the default camera at 64×36 pixels, under the
//! built-in environment on 64² faces, at 4 samples per pixel with the default MIS estimator
//! on every core. The BVH and the environment sampler are built once, outside the timed loop
//! ([`Renderer::new`]); what is timed is [`Renderer::render`]. The throughput is the number
//! of rays one render traces (primary, shadow and mirror rays, [`RenderStats::rays_traced`]),
//! counted by a render before the measurement: the same seed gives the same rays, so every
//! timed render traces exactly as many. Criterion reports it as elements (rays) per second.
//! Sample counts are small so that `cargo bench` finishes in minutes on two cores; timings are
//! reported, never asserted.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pemlight_core::env::default_environment;
use pemlight_core::scene::default_scene;
use pemlight_reference::{ReferenceSettings, RenderStats, Renderer};
use std::hint::black_box;
use std::time::Duration;

/// Image size of the benchmark (the default camera's 16:9 aspect).
const SIZE: (u32, u32) = (64, 36);
/// Environment face size.
const FACE: usize = 64;
/// Samples per pixel.
const SPP: u32 = 4;

fn bench_rays(c: &mut Criterion) {
    let mut scene = default_scene(0.0);
    scene.camera.width = SIZE.0;
    scene.camera.height = SIZE.1;
    let env = default_environment(FACE);
    let renderer =
        Renderer::new(&scene, &env).expect("the built-in scene and environment are valid");
    let settings = ReferenceSettings {
        spp: SPP,
        ..ReferenceSettings::default()
    };
    let stats: RenderStats = renderer
        .render(&settings)
        .expect("the reference settings are valid")
        .stats;
    let mut group = c.benchmark_group("reference");
    group.throughput(Throughput::Elements(stats.rays_traced));
    group.bench_function(
        format!("rays/default_scene_{}x{}_{}spp", SIZE.0, SIZE.1, SPP),
        |b| {
            b.iter(|| {
                renderer
                    .render(black_box(&settings))
                    .expect("the reference settings are valid")
            })
        },
    );
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = bench_rays
}
criterion_main!(benches);
