//! Support for GPU tests: one place that decides whether a test without an adapter skips or
//! fails (docs/design.md, "Testing without a GPU").
//!
//! CI runs every GPU test on Mesa's lavapipe and sets `PEMLIGHT_REQUIRE_GPU=1`, so that a
//! missing driver fails the run instead of skipping every GPU test silently. On a developer
//! machine without any adapter the tests print why and pass.

use crate::context::{BackendChoice, ContextOptions, GpuContext};
use crate::error::GpuError;

/// Environment variable that turns a missing adapter into a test failure.
pub const REQUIRE_GPU_ENV: &str = "PEMLIGHT_REQUIRE_GPU";

/// Environment variable naming the backend tests use (`vulkan`, `gl` or `any`, default `any`).
pub const TEST_BACKEND_ENV: &str = "PEMLIGHT_TEST_BACKEND";

/// `true` when `PEMLIGHT_REQUIRE_GPU` is set to anything but empty or `0`.
pub fn gpu_required() -> bool {
    std::env::var(REQUIRE_GPU_ENV)
        .map(|v| !v.is_empty() && v != "0")
        .unwrap_or(false)
}

/// A device for a test, or `None` (after printing why) when there is none and
/// `PEMLIGHT_REQUIRE_GPU` is not set.
///
/// # Panics
///
/// By design, to fail the calling test: when `PEMLIGHT_REQUIRE_GPU=1` and no device opens, or
/// when `PEMLIGHT_TEST_BACKEND` is not a backend name.
pub fn test_context() -> Option<GpuContext> {
    let backend = match std::env::var(TEST_BACKEND_ENV) {
        Ok(v) if !v.is_empty() => match v.parse::<BackendChoice>() {
            Ok(b) => b,
            Err(e) => panic!("{TEST_BACKEND_ENV}: {e}"),
        },
        _ => BackendChoice::Any,
    };
    match GpuContext::new(&ContextOptions { backend }) {
        Ok(ctx) => Some(ctx),
        Err(e) if gpu_required() => {
            panic!("{REQUIRE_GPU_ENV} is set but no GPU device opened: {e}")
        }
        Err(e) => {
            eprintln!("skipping GPU test: {e} (set {REQUIRE_GPU_ENV}=1 to fail instead)");
            None
        }
    }
}

/// The value of `result` (the creation of what a test needs, named `what`), or `None` after
/// printing why when the device lacks a capability for it ([`GpuError::Unsupported`]) and
/// `PEMLIGHT_REQUIRE_GPU` is not set.
///
/// # Panics
///
/// By design, to fail the calling test: on any other error, and on
/// [`GpuError::Unsupported`] when `PEMLIGHT_REQUIRE_GPU=1`.
pub fn supported<T>(what: &str, result: Result<T, GpuError>) -> Option<T> {
    match result {
        Ok(value) => Some(value),
        Err(e @ GpuError::Unsupported { .. }) if !gpu_required() => {
            eprintln!("skipping GPU test: {what}: {e} (set {REQUIRE_GPU_ENV}=1 to fail instead)");
            None
        }
        Err(e) => panic!("{what}: {e}"),
    }
}
