//! Median cut of an environment into N equal-importance regions (Knuth et al. 2014, §3.1;
//! Debevec 2008; docs/design.md "Pipeline" step 1): `cargo bench -p pemlight-core --bench
//! median_cut`.
//!
//! The input is the built-in default environment ([`default_environment`]) on a cube of 256²
//! faces, cut into N = 64 (the renderer's default `--lights`) and N = 1024 regions with
//! [`SplitMode::Global`] (the default split). The cube is built once, outside the timed
//! loop; what is timed is [`median_cut`] alone (summed-area tables, the splits, the lights).
//! Sample counts are kept small so that `cargo bench` finishes in minutes on two cores.
//! Timings are reported, never asserted (docs/design.md "Testing without a GPU").

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pemlight_core::env::default_environment;
use pemlight_core::median_cut::{median_cut, SplitMode};
use std::hint::black_box;
use std::time::Duration;

/// Face size of the cube that is cut (256², the renderer's default).
const FACE: usize = 256;
/// Numbers of regions.
const LIGHTS: [usize; 2] = [64, 1024];

fn bench_median_cut(c: &mut Criterion) {
    let cube = default_environment(FACE);
    let mut group = c.benchmark_group(format!("median_cut/face{FACE}"));
    // One element per texel of the cube: criterion reports texels per second.
    group.throughput(Throughput::Elements((6 * FACE * FACE) as u64));
    for n in LIGHTS {
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| {
                median_cut(black_box(&cube), n, SplitMode::Global)
                    .expect("the default environment has positive luminance and enough texels")
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = bench_median_cut
}
criterion_main!(benches);
