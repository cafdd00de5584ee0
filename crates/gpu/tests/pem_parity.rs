//! The GPU PEM builder against analytic answers and against its CPU twin
//! `pemlight_core::pem::build_pems`, on a small cube with a texel
//! brighter than half-float's maximum, for both weightings and both formats, with one tap set
//! for all levels and with per-level tables (`fitted`, `pemlight lobes --fit`). Skips without an
//! adapter unless `PEMLIGHT_REQUIRE_GPU=1`.

use pemlight_core::pem::{
    build_pems, FilterKind, LevelTaps, Pyramid, PyramidSpec, Storage, Weighting,
};
use pemlight_core::{CubeMap, Face, Rgb};
use pemlight_gpu::pem::{max_lights, GpuPemSet, PemFormat, SCALE_TARGET};
use pemlight_gpu::testing::{supported, test_context};
use pemlight_gpu::{GpuContext, GpuError};

/// Face size of the test cubes: five levels (16² … 1²), every pad-table case (edges,
/// corners, one-texel faces), fast on lavapipe.
const FACE: usize = 16;
/// PEMs in the set; the last region is given no texel (an all-black PEM).
const N: usize = 5;
/// The bright texel: a sun of sunrise.hdr, above half-float's 65504 (docs/design.md).
const SUN: f32 = 1.4e5;

/// f32 parity, relative to the level's maximum (the bound the builders promise). Both sides sum the same
/// terms in the same order; the GPU may contract multiply-adds, so they differ by a few
/// f32 ulps (≈1e-7) per level, compounded over five levels: far below 1e-4.
const F32_PARITY_TOL: f32 = 1e-4;
/// One half-precision ulp relative to the value: neighbouring halves of magnitude v are at
/// most v·2⁻¹⁰ apart. The kernel rounds to nearest-even itself, as the CPU does, but a GPU
/// whose f32 sums differ by an ulp (contracted multiply-adds) can land on the other side of
/// a rounding boundary: one such ulp per level written.
const HALF_ULP_REL: f32 = 1.0 / 1024.0;
/// Spacing of half-precision subnormals (2⁻²⁴), in scaled units.
const HALF_SUBNORMAL_STEP: f32 = 1.0 / 16_777_216.0;

/// Random-ish HDR content from an integer hash, with `SUN` at +Z (5, 6) and a second texel
/// above 65504 on −X near a cube corner.
fn test_cube(seed: u32) -> CubeMap {
    let mut cube = CubeMap::from_fn(FACE, |f, x, y| {
        let mut h = (f.index() as u32).wrapping_mul(2_654_435_761)
            ^ (y as u32).wrapping_mul(40_503)
            ^ (x as u32).wrapping_mul(9_973);
        h = h.wrapping_add(seed.wrapping_mul(0x9e37_79b9));
        h ^= h >> 13;
        h = h.wrapping_mul(0x5bd1_e995);
        h ^= h >> 15;
        let u = |k: u32| ((h >> k) & 0xff) as f32 / 255.0;
        Rgb::new(
            0.05 + 3.0 * u(0),
            0.1 + u(8) * u(8) * 20.0,
            0.02 + 0.5 * u(16),
        )
    });
    *cube.get_mut(Face::PosZ, 5, 6) = Rgb::new(SUN, 0.9 * SUN, 0.7 * SUN);
    *cube.get_mut(Face::NegX, 0, FACE - 1) = Rgb::new(7.0e4, 8.0e4, 9.0e4);
    cube
}

/// Blocks of 4×4 texels assigned to regions 0..N−1 (region N−1 gets none), crossing faces.
fn test_regions() -> Vec<u32> {
    let mut map = Vec::with_capacity(6 * FACE * FACE);
    for f in 0..6 {
        for y in 0..FACE {
            for x in 0..FACE {
                map.push(((f * 7 + (y / 4) * 3 + x / 4) % (N - 1)) as u32);
            }
        }
    }
    map
}

/// Non-negative taps with a positive sum, deliberately asymmetric: a kernel that reversed the
/// taps, or swapped rows and columns of a face, would pass with any symmetric filter.
const ASYMMETRIC_TAPS: [f32; 5] = [0.05, 0.2, 0.4, 0.25, 0.1];

/// A different asymmetric set for each level of the 16² test cube, coarsest (the 1×1 level)
/// first: a kernel that gave a level another level's taps would fail parity.
const ASYMMETRIC_TABLE: [[f32; 5]; 4] = [
    [0.3, 0.1, 0.2, 0.15, 0.25],
    [0.0, 0.35, 0.3, 0.05, 0.3],
    ASYMMETRIC_TAPS,
    [0.1, 0.1, 0.5, 0.3, 0.0],
];

fn spec(weighting: Weighting, storage: Storage) -> PyramidSpec {
    PyramidSpec {
        taps: ASYMMETRIC_TAPS.into(),
        weighting,
        storage,
    }
}

/// The tap tables of the f32 parity test: one asymmetric set for all levels, one per level,
/// and the `fitted` filter's per-level table.
fn parity_taps() -> [(&'static str, LevelTaps); 3] {
    [
        ("asymmetric", ASYMMETRIC_TAPS.into()),
        (
            "asymmetric per level",
            LevelTaps::from_coarsest(&ASYMMETRIC_TABLE).expect("four entries"),
        ),
        ("fitted", FilterKind::Fitted.taps()),
    ]
}

fn max_abs(c: &CubeMap) -> f32 {
    c.data
        .iter()
        .map(|t| t.abs().max_element())
        .fold(0.0, f32::max)
}

fn max_diff(a: &CubeMap, b: &CubeMap) -> f32 {
    assert_eq!(a.size, b.size);
    a.data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .fold(0.0, f32::max)
}

/// All levels of the GPU set, per PEM: `[pem][level]`.
fn read_all(ctx: &GpuContext, set: &GpuPemSet) -> Vec<Vec<CubeMap>> {
    let mut out: Vec<Vec<CubeMap>> = vec![Vec::new(); set.n_regions()];
    for l in 0..set.levels() {
        for (p, level) in set
            .read_level(ctx, l)
            .expect("read back")
            .into_iter()
            .enumerate()
        {
            out[p].push(level);
        }
    }
    out
}

/// `Rgba32Float` against the CPU's f32 pyramids, both weightings, each tap table of
/// [`parity_taps`] (one set for all levels, one per level, `fitted`), rebuilding the same set
/// for a different cube each time (allocations reused, nothing left from the last build).
#[test]
fn f32_pems_match_the_cpu_twin() {
    let Some(ctx) = test_context() else { return };
    let regions = test_regions();
    let Some(mut set) = supported(
        "PEM set",
        GpuPemSet::new(&ctx, FACE, N, PemFormat::Rgba32Float),
    ) else {
        return;
    };
    let mut worst = 0.0f32;
    let cases = parity_taps()
        .into_iter()
        .enumerate()
        .flat_map(|(i, (name, taps))| {
            [(Weighting::Uniform, 1), (Weighting::SolidAngle, 2)]
                .map(move |(w, seed)| (name, taps, w, seed + 2 * i as u32))
        });
    for (name, taps, weighting, seed) in cases {
        let cube = test_cube(seed);
        let spec = PyramidSpec {
            taps,
            ..spec(weighting, Storage::F32)
        };
        set.build(&ctx, &cube, &regions, &spec).expect("build");
        let cpu = build_pems(&cube, &regions, N, &spec);
        let gpu = read_all(&ctx, &set);
        for (p, (c, g)) in cpu.iter().zip(&gpu).enumerate() {
            assert_eq!(g.len(), c.levels.len());
            for (l, (cl, gl)) in c.levels.iter().zip(g).enumerate() {
                let m = max_abs(cl);
                let d = max_diff(cl, gl);
                if m > 0.0 {
                    worst = worst.max(d / m);
                }
                assert!(
                    d <= F32_PARITY_TOL * m,
                    "{name} {weighting} PEM {p} level {l}: max |gpu − cpu| = {d}, level max {m}"
                );
            }
        }
        // The empty region's PEM is exactly black; the sun's PEM keeps the sun at level 0.
        assert!(gpu[N - 1].iter().all(|l| max_abs(l) == 0.0));
        let sun_region = regions[cube.index(Face::PosZ, 5, 6)] as usize;
        assert_eq!(gpu[sun_region][0].get(Face::PosZ, 5, 6).x, SUN);
    }
    eprintln!("f32 parity: worst max |gpu − cpu| / level max = {worst:e}");
}

/// The per-PEM factors: powers of two mapping each level-0 maximum into
/// (TARGET/2, TARGET]; 1 for the black PEM.
#[test]
fn scales_are_powers_of_two_below_the_target() {
    let Some(ctx) = test_context() else { return };
    let cube = test_cube(3);
    let regions = test_regions();
    let Some(mut set) = supported(
        "PEM set",
        GpuPemSet::new(&ctx, FACE, N, PemFormat::Rgba16Float),
    ) else {
        return;
    };
    assert_eq!(set.scales(), &[1.0; N]);
    set.build(
        &ctx,
        &cube,
        &regions,
        &spec(Weighting::SolidAngle, Storage::F16),
    )
    .expect("build");
    let mut max = [0.0f32; N];
    for (c, &r) in cube.data.iter().zip(&regions) {
        max[r as usize] = max[r as usize].max(c.max_element());
    }
    for (i, (&s, &m)) in set.scales().iter().zip(&max).enumerate() {
        assert_eq!(s.to_bits() & 0x007f_ffff, 0, "scale {s} of PEM {i}");
        if m == 0.0 {
            assert_eq!(s, 1.0);
        } else {
            assert!(
                m * s <= SCALE_TARGET && m * s > SCALE_TARGET / 2.0,
                "PEM {i}"
            );
        }
    }
    // The GPU buffer holds the same factors.
    let bytes =
        pemlight_gpu::readback::read_buffer(&ctx, set.scales_buffer(), 4 * N as u64, "pem scales")
            .expect("read scales");
    let gpu_scales: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
    assert_eq!(gpu_scales, set.scales());
}

/// `Rgba16Float` against the CPU's half-precision pyramid of the *scaled* cube (what the GPU
/// stores), unscaled, and against the CPU's f32 pyramid of the unscaled cube.
///
/// Bound: level `l` is a convex combination (non-negative normalised weights) of level
/// `l − 1`, so a difference carried in does not grow; each level's own rounding adds at most
/// one half ulp of its largest value, `2⁻¹⁰·M_l`, or one subnormal step. Hence
/// `|gpu − ref|_l ≤ Σ_{j≤l} (2⁻¹⁰·M_j + 2⁻²⁴/scale) + F32_PARITY_TOL·M_l`, with `M_j` the
/// reference's level maxima. Against the scaled half-precision reference the texels agree
/// exactly where the f32 arithmetic does (lavapipe: everywhere); against f32 the bound is
/// what half rounding itself allows.
#[test]
fn f16_pems_match_the_cpu_twin_within_half_rounding() {
    let Some(ctx) = test_context() else { return };
    let regions = test_regions();
    let Some(mut set) = supported(
        "PEM set",
        GpuPemSet::new(&ctx, FACE, N, PemFormat::Rgba16Float),
    ) else {
        return;
    };
    // Worst max |gpu − ref| / level max against [f16 of scaled, f32].
    let mut worst = [0.0f32; 2];
    for (seed, weighting) in [(4, Weighting::Uniform), (5, Weighting::SolidAngle)] {
        let cube = test_cube(seed);
        let half_spec = spec(weighting, Storage::F16);
        set.build(&ctx, &cube, &regions, &half_spec).expect("build");
        let gpu = read_all(&ctx, &set);
        let f32_ref = build_pems(&cube, &regions, N, &spec(weighting, Storage::F32));
        for p in 0..N {
            let scale = set.scales()[p];
            let mut scaled = cube.clone();
            scaled.scale(scale);
            let mut half_ref: Pyramid = build_pems(&scaled, &regions, N, &half_spec).swap_remove(p);
            for level in &mut half_ref.levels {
                level.scale(1.0 / scale);
            }
            for (name, reference) in [("f16 of scaled", &half_ref), ("f32", &f32_ref[p])] {
                let mut carried = 0.0f32;
                for (l, (rl, gl)) in reference.levels.iter().zip(&gpu[p]).enumerate() {
                    let m = max_abs(rl);
                    carried += HALF_ULP_REL * m + HALF_SUBNORMAL_STEP / scale;
                    let bound = carried + F32_PARITY_TOL * m;
                    let d = max_diff(rl, gl);
                    if m > 0.0 {
                        worst[usize::from(name == "f32")] =
                            worst[usize::from(name == "f32")].max(d / m);
                    }
                    assert!(
                        d <= bound,
                        "{weighting} PEM {p} level {l} vs {name}: {d} > {bound}"
                    );
                }
            }
        }
        // Without the factor the sun would not survive half precision: the CPU twin's
        // unscaled F16 pyramid turns it infinite, the GPU keeps it to half precision.
        let sun_region = regions[cube.index(Face::PosZ, 5, 6)] as usize;
        let unscaled = build_pems(&cube, &regions, N, &half_spec);
        assert!(unscaled[sun_region].levels[0]
            .get(Face::PosZ, 5, 6)
            .x
            .is_infinite());
        let kept = gpu[sun_region][0].get(Face::PosZ, 5, 6).x;
        assert!(
            (kept - SUN).abs() <= HALF_ULP_REL * SUN,
            "sun stored as {kept}"
        );
    }
    eprintln!(
        "f16 parity: worst max |gpu − ref| / level max = {:e} (f16 of scaled), {:e} (f32)",
        worst[0], worst[1]
    );
}

/// Analytic answers, independent of the CPU twin: with the identity taps and uniform
/// weights every level is the plain 2×2 mean, so an impulse of value v at level 0 is
/// v/4^l at its ancestor texel and zero elsewhere; and a constant map stays constant at
/// every level for any normalised filter and either weighting.
#[test]
fn impulse_and_constant_maps_have_known_pyramids() {
    /// Rounding of a few f32 means of equal or one-hot values, relative.
    const ANALYTIC_TOL: f32 = 1e-6;
    let Some(ctx) = test_context() else { return };
    let Some(mut set) = supported(
        "PEM set",
        GpuPemSet::new(&ctx, FACE, 1, PemFormat::Rgba32Float),
    ) else {
        return;
    };
    let one_region = vec![0u32; 6 * FACE * FACE];

    let (x, y, v) = (11, 6, 1000.0f32);
    let mut impulse = CubeMap::filled(FACE, Rgb::ZERO);
    *impulse.get_mut(Face::NegY, x, y) = Rgb::splat(v);
    let identity = PyramidSpec {
        taps: FilterKind::None.taps(),
        weighting: Weighting::Uniform,
        storage: Storage::F32,
    };
    set.build(&ctx, &impulse, &one_region, &identity)
        .expect("build");
    for l in 0..set.levels() {
        let level = &set.read_level(&ctx, l).expect("read")[0];
        let expect = v / 4f32.powi(l as i32);
        for face in Face::ALL {
            for ty in 0..level.size {
                for tx in 0..level.size {
                    let got = level.get(face, tx, ty);
                    let ancestor = face == Face::NegY && tx == x >> l && ty == y >> l;
                    let want = if ancestor { expect } else { 0.0 };
                    assert!(
                        (got - Rgb::splat(want)).abs().max_element() <= ANALYTIC_TOL * v,
                        "level {l} {face:?} ({tx}, {ty}): {got}, want {want}"
                    );
                }
            }
        }
    }

    let c = Rgb::new(0.5, 2.0, 8.0);
    let constant = CubeMap::filled(FACE, c);
    for weighting in [Weighting::Uniform, Weighting::SolidAngle] {
        let spec = PyramidSpec {
            taps: FilterKind::Cos.taps(),
            weighting,
            storage: Storage::F32,
        };
        set.build(&ctx, &constant, &one_region, &spec)
            .expect("build");
        for l in 0..set.levels() {
            let level = &set.read_level(&ctx, l).expect("read")[0];
            for t in &level.data {
                let rel = ((*t - c) / c).abs().max_element();
                assert!(rel <= ANALYTIC_TOL, "{weighting} level {l}: {t}");
            }
        }
    }
}

/// The kernel's own half rounding is round-to-nearest, ties to even, as `half::f16::from_f32`
/// (whatever the driver does on a half store): halfway cases in the normal range, halfway
/// cases among subnormals, negative values and plain values, at level 0 with a factor of 1.
#[test]
fn half_rounding_is_to_nearest_even() {
    let Some(ctx) = test_context() else { return };
    let Some(mut set) = supported(
        "PEM set",
        GpuPemSet::new(&ctx, 4, 1, PemFormat::Rgba16Float),
    ) else {
        return;
    };
    let texels = 6 * 4 * 4;
    let mut cube = CubeMap::filled(4, Rgb::ZERO);
    for (i, t) in cube.data.iter_mut().enumerate() {
        let k = i as f32;
        // Halves near 1 are 2⁻¹⁰ apart: 1 + (2k+1)·2⁻¹¹ is a tie; subnormal halves are 2⁻²⁴
        // apart: (2k+1)·2⁻²⁵ is a tie; the third channel is no tie.
        let tie = 1.0 + (2.0 * k + 1.0) / 2048.0;
        let subnormal_tie = (2.0 * k + 1.0) / 33_554_432.0;
        *t = Rgb::new(tie, -subnormal_tie, 3.0 + k * 0.123_457);
    }
    // Level-0 maximum 4096 exactly: the factor is 1, so the stored values are the rounded ones.
    cube.data[texels - 1] = Rgb::new(SCALE_TARGET, 1.0, 1.0);
    let spec = PyramidSpec {
        taps: FilterKind::None.taps(),
        weighting: Weighting::Uniform,
        storage: Storage::F16,
    };
    set.build(&ctx, &cube, &vec![0; texels], &spec)
        .expect("build");
    assert_eq!(set.scales(), &[1.0]);
    let level0 = &set.read_level(&ctx, 0).expect("read")[0];
    let rne = |v: f32| half::f16::from_f32(v).to_f32();
    for (i, (a, b)) in cube.data.iter().zip(&level0.data).enumerate() {
        let want = Rgb::new(rne(a.x), rne(a.y), rne(a.z));
        assert_eq!(*b, want, "texel {i}: {a} stored as {b}");
    }
}

/// Bad input on a real device: every error names the flag or parameter.
#[test]
fn device_refuses_bad_sets_and_inputs() {
    let Some(ctx) = test_context() else { return };
    let limits = ctx.device.limits();
    let fits = max_lights(&limits, FACE, PemFormat::Rgba16Float);
    let e = GpuPemSet::new(&ctx, FACE, fits + 1, PemFormat::Rgba16Float).unwrap_err();
    match &e {
        GpuError::LightsExceedLimit { max_lights, .. } => assert_eq!(*max_lights, fits),
        other => panic!("{other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.contains(&format!("--lights {fits} fits")), "{msg}");
    assert!(matches!(
        GpuPemSet::new(&ctx, 24, 1, PemFormat::Rgba16Float),
        Err(GpuError::FaceNotPowerOfTwo { face: 24 })
    ));

    let Some(mut set) = supported(
        "PEM set",
        GpuPemSet::new(&ctx, 4, 2, PemFormat::Rgba16Float),
    ) else {
        return;
    };
    let cube = CubeMap::filled(4, Rgb::ONE);
    let regions = vec![0u32; 96];
    let half = spec(Weighting::Uniform, Storage::F16);
    let parameter = |r: Result<(), GpuError>| match r {
        Err(GpuError::InvalidInput { parameter, .. }) => parameter,
        other => panic!("{other:?}"),
    };
    assert!(matches!(
        set.read_level(&ctx, 0),
        Err(GpuError::InvalidInput {
            parameter: "level",
            ..
        })
    ));
    let small = CubeMap::filled(2, Rgb::ONE);
    assert_eq!(
        parameter(set.build(&ctx, &small, &regions[..24], &half)),
        "cube"
    );
    assert_eq!(
        parameter(set.build(&ctx, &cube, &regions[..95], &half)),
        "region_map"
    );
    let mut outside = regions.clone();
    outside[7] = 2;
    assert_eq!(
        parameter(set.build(&ctx, &cube, &outside, &half)),
        "region_map"
    );
    let mut nan = cube.clone();
    nan.data[5].y = f32::NAN;
    assert_eq!(parameter(set.build(&ctx, &nan, &regions, &half)), "cube");
    let negative = PyramidSpec {
        taps: [0.5, -0.1, 0.2, 0.2, 0.2].into(),
        ..half
    };
    assert_eq!(
        parameter(set.build(&ctx, &cube, &regions, &negative)),
        "spec.taps"
    );
    let single = spec(Weighting::Uniform, Storage::F32);
    assert_eq!(
        parameter(set.build(&ctx, &cube, &regions, &single)),
        "spec.storage"
    );
    // After all that the set still builds, and reads back what it built.
    set.build(&ctx, &cube, &regions, &half).expect("build");
    assert!(matches!(
        set.read_level(&ctx, 3),
        Err(GpuError::LevelOutOfRange {
            level: 3,
            levels: 3
        })
    ));
    let top = set.read_level(&ctx, 2).expect("read");
    assert_eq!(top[0].data, vec![Rgb::ONE; 6]);
    assert_eq!(top[1].data, vec![Rgb::ZERO; 6]);
}
