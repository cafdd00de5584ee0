//! Smoke test of the device (Foundation item 3): a per-element kernel over 100 000 values on
//! the GPU, checked against the CPU. Skips without an adapter unless `PEMLIGHT_REQUIRE_GPU=1`.

use pemlight_gpu::smoke::{run_smoke, smoke_cpu};
use pemlight_gpu::testing::test_context;

/// Elements: enough for more than one workgroup row of a typical GPU, small enough for
/// lavapipe on two cores.
const COUNT: usize = 100_003;

/// Relative tolerance of `(x²)·s + o + k`: the GPU may contract the multiply-add into a
/// fused one (one rounding fewer), which moves the result by at most one ulp of the largest
/// intermediate; 4 ulps of f32 (2⁻²¹) bound that with margin.
const SMOKE_REL_TOL: f32 = 4.0 * f32::EPSILON;

#[test]
fn kernel_matches_cpu() {
    let Some(ctx) = test_context() else { return };
    eprintln!("{}", ctx.info);
    // Deterministic values of both signs and several magnitudes.
    let values: Vec<f32> = (0..COUNT)
        .map(|i| ((i as f32 * 0.618_034).fract() - 0.5) * (1 + i % 13) as f32)
        .collect();
    let (scale, offset) = (1.75, -0.25);
    let got = run_smoke(&ctx, &values, scale, offset).expect("smoke kernel runs");
    assert_eq!(got.len(), COUNT);
    for (i, (&x, &g)) in values.iter().zip(&got).enumerate() {
        let want = smoke_cpu(x, i as u32, scale, offset);
        let bound = SMOKE_REL_TOL * (x * x * scale).abs().max(want.abs()).max(1.0);
        assert!(
            (g - want).abs() <= bound,
            "element {i}: gpu {g}, cpu {want} (x = {x})"
        );
    }
    // The index term really comes from the GPU's invocation ids: element 6 has i mod 7 = 6.
    assert!((got[6] - smoke_cpu(values[6], 6, scale, offset)).abs() <= 1e-5);
    assert!((got[6] - smoke_cpu(values[6], 0, scale, offset)).abs() > 5.0);
}

/// Bad input is a typed error, not a panic.
#[test]
fn empty_input_is_an_error() {
    let Some(ctx) = test_context() else { return };
    let e = run_smoke(&ctx, &[], 1.0, 0.0).unwrap_err();
    assert!(e.to_string().contains("values"), "{e}");
}
