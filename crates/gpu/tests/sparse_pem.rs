//! The sparse PEM set on the device against its CPU twin: the uploaded pages read back equal
//! `pemlight_core::pem::build_sparse_pems_scaled` exactly, and the WGSL lookup `pem_sample`
//! equals `SparsePems::sample` (itself bit for bit the dense pyramid's lookup, tested in
//! `pemlight_core::pem::sparse`) at directions on every face, edge and corner and at every
//! level, whole and fractional, with a sun beyond half-float's range. Skips without an adapter
//! unless `PEMLIGHT_REQUIRE_GPU=1`.

use glam::Vec3;
use pemlight_core::pem::{build_sparse_pems_scaled, FilterKind, PyramidSpec, Storage, Weighting};
use pemlight_core::{CubeMap, Face, Rgb};
use pemlight_gpu::pem::{GpuSparsePems, PemFormat};
use pemlight_gpu::testing::{supported, test_context};

/// Face size: five levels (16² … 1²), every edge and corner case, fast on lavapipe.
const FACE: usize = 16;
/// PEMs; the last region has no texel.
const N: usize = 7;
/// A sun of sunrise.hdr, beyond half-float's 65504 (docs/design.md).
const SUN: f32 = 1.4e5;
/// Lookup parity, relative to the value: both sides sum the same ≤ 13 products in the same
/// order, but the GPU may contract multiply-adds and its division differs by up to 2.5 ulp
/// (WGSL), so they differ by a few f32 ulps (≈ 1e-7 each): far below 1e-5.
const LOOKUP_REL_TOL: f32 = 1e-5;
/// Absolute floor of the lookup tolerance, in stored (scaled, ≤ 4096) units: a few ulps of
/// the largest texel a footprint can mix with zeros.
const LOOKUP_ABS_TOL: f32 = 4096.0 * 1e-6;

fn cube() -> CubeMap {
    let mut c = CubeMap::from_fn(FACE, |f, x, y| {
        let k = ((f.index() * 131 + x * 17 + y * 29) % 23) as f32;
        Rgb::new(0.1 + k, 0.5 + k * 0.3, 20.0 / (1.0 + k))
    });
    *c.get_mut(Face::PosZ, 5, 6) = Rgb::new(SUN, 0.9 * SUN, 0.7 * SUN);
    c
}

/// Pieces of regions on several faces, one a single texel at a cube corner; region N − 1
/// gets none.
fn regions() -> Vec<u32> {
    let mut map = Vec::with_capacity(6 * FACE * FACE);
    for f in 0..6 {
        for y in 0..FACE {
            for x in 0..FACE {
                map.push(((f * 7 + x / 3 * 5 + y / 5 * 3) % (N - 2)) as u32);
            }
        }
    }
    map[FACE - 1] = (N - 2) as u32;
    map
}

fn directions() -> Vec<Vec3> {
    let ticks = [
        -1.0f32, -0.999, -0.97, -0.5, -0.13, 0.0, 0.31, 0.77, 0.99, 1.0,
    ];
    let mut out = Vec::new();
    for face in Face::ALL {
        for &a in &ticks {
            for &b in &ticks {
                out.push(face.direction(a, b).normalize());
            }
        }
    }
    out
}

#[test]
fn device_lookup_equals_the_cpu_twin() {
    let Some(ctx) = test_context() else { return };
    let (cube, map) = (cube(), regions());
    for format in [PemFormat::Rgba16Float, PemFormat::Rgba32Float] {
        let spec = PyramidSpec {
            taps: FilterKind::SqrtCos.taps(),
            weighting: Weighting::SolidAngle,
            storage: format.storage(),
        };
        let Some(set) = supported(
            "sparse pem set",
            GpuSparsePems::build(&ctx, &cube, &map, N, &spec, format),
        ) else {
            return;
        };
        let cpu = build_sparse_pems_scaled(&cube, &map, N, &spec, set.scales()).unwrap();
        // The upload is exact.
        let back = set.read_back(&ctx).unwrap();
        assert_eq!(back.pages, cpu.pages);
        assert_eq!(back.texels, cpu.texels, "{format:?}");
        assert!(cpu.texels.iter().all(|c| c.max_element() <= 4096.0));

        let last = (cpu.levels - 1) as f32;
        let mut queries = Vec::new();
        for r in 0..N {
            for d in directions() {
                for lambda in [0.0, 0.5, 1.0, 1.37, 2.0, 3.0, last - 0.25, last] {
                    queries.push((r, d, lambda));
                }
            }
        }
        let gpu = set.probe(&ctx, &queries).unwrap();
        let mut worst = 0.0f32;
        for (&(r, d, lambda), g) in queries.iter().zip(&gpu) {
            let c = cpu.sample(r, d, lambda);
            let err = (*g - c).abs().max_element();
            let tol = LOOKUP_REL_TOL * c.abs().max_element() + LOOKUP_ABS_TOL;
            assert!(
                err <= tol,
                "{format:?} region {r} at {d} level {lambda}: gpu {g} cpu {c}"
            );
            worst = worst.max(err);
        }
        // Non-trivial: the lookups see the regions (and the empty one reads black).
        assert!(gpu.iter().any(|c| c.max_element() > 1.0));
        assert!(queries
            .iter()
            .zip(&gpu)
            .filter(|q| q.0 .0 == N - 1)
            .all(|(_, g)| *g == Rgb::ZERO));
        eprintln!("{format:?}: worst lookup difference {worst}");
    }
}

/// A drifted lookup is caught: mirror the CPU twin's directions and the comparison fails.
#[test]
fn a_wrong_lookup_fails_the_comparison() {
    let Some(ctx) = test_context() else { return };
    let (cube, map) = (cube(), regions());
    let spec = PyramidSpec {
        taps: FilterKind::SqrtCos.taps(),
        weighting: Weighting::SolidAngle,
        storage: Storage::F16,
    };
    let Some(set) = supported(
        "sparse pem set",
        GpuSparsePems::build(&ctx, &cube, &map, N, &spec, PemFormat::Rgba16Float),
    ) else {
        return;
    };
    let cpu = build_sparse_pems_scaled(&cube, &map, N, &spec, set.scales()).unwrap();
    let queries: Vec<_> = directions().into_iter().map(|d| (0, d, 0.0)).collect();
    let gpu = set.probe(&ctx, &queries).unwrap();
    let mismatches = queries
        .iter()
        .zip(&gpu)
        .filter(|(&(r, d, l), g)| {
            let c = cpu.sample(r, -d, l);
            (**g - c).abs().max_element() > LOOKUP_REL_TOL * c.abs().max_element() + LOOKUP_ABS_TOL
        })
        .count();
    assert!(mismatches > 0);
    assert!(set.probe(&ctx, &[(N, Vec3::X, 0.0)]).is_err());
}
