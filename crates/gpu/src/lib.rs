//! # pemlight-gpu
//!
//! The GPU half of pemlight on wgpu 30: headless device setup ([`context`]), then one module
//! per pass with its WGSL beside it ([`pem`]: the PEM pyramid builder; [`smoke`]: a device
//! self-test), all built on the layouts, buffers and texture copies of [`plumbing`]. Every
//! GPU kernel has a CPU twin in `pemlight-core` and a parity test, every WGSL module is
//! validated by naga in a CPU-only test (`tests/wgsl_valid.rs`), and every struct shared
//! with WGSL is a `#[repr(C)]` `Pod` struct whose layout that test checks against naga's
//! (docs/design.md, "Shape of the code").
//!
//! Errors are [`GpuError`]; nothing here exits or panics on user input.

pub mod context;
pub mod error;
pub mod pem;
pub mod plumbing;
pub mod render;
pub mod skin;
pub mod smoke;
#[cfg(any(test, feature = "test-support"))]
pub mod testing;

pub use plumbing::readback;

pub use context::{AdapterReport, BackendChoice, ContextOptions, GpuContext};
pub use error::GpuError;
pub use pem::{GpuPemSet, PemFormat};
