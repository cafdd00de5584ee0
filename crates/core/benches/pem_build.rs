//! CPU PEM build (Knuth et al. 2014, §3.2, Fig. 2; docs/design.md "Pipeline" step 2), the CPU
//! twin of the GPU builder: `cargo bench -p pemlight-core --bench pem_build`.
//!
//! For N = 6 and 24 regions of the built-in default environment at faces of 64² and 128²,
//! [`build_pems`] masks the cube to each region and builds its pyramid (alternating 2×2
//! shrink and the paper's square-root-cosine 5-tap filter, solid-angle weighting, every level
//! rounded to half precision as the GPU's default `rgba16float` set stores it), in parallel
//! over the regions. The regions are the real median cut of the environment, computed once
//! outside the timed loop. Sample counts are small so that `cargo bench` stays within
//! minutes on two cores; timings are reported, never asserted.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pemlight_core::env::default_environment;
use pemlight_core::median_cut::{median_cut, SplitMode};
use pemlight_core::pem::{build_pems, FilterKind, PyramidSpec, Storage, Weighting};
use std::hint::black_box;
use std::time::Duration;

/// Face sizes of the environment cube.
const FACES: [usize; 2] = [64, 128];
/// Numbers of PEMs.
const LIGHTS: [usize; 2] = [6, 24];

fn bench_pem_build(c: &mut Criterion) {
    // The renderer's pyramid: the paper's filter, solid-angle weights, half-float levels.
    let spec = PyramidSpec {
        taps: FilterKind::SqrtCos.taps(),
        weighting: Weighting::SolidAngle,
        storage: Storage::F16,
    };
    for face in FACES {
        let cube = default_environment(face);
        let mut group = c.benchmark_group(format!("pem_build/face{face}"));
        for n in LIGHTS {
            let regions = median_cut(&cube, n, SplitMode::Global)
                .expect("the default environment has positive luminance and enough texels")
                .region_map();
            // One element per PEM: criterion reports PEMs per second.
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
                b.iter(|| build_pems(black_box(&cube), black_box(&regions), n, &spec))
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = bench_pem_build
}
criterion_main!(benches);
