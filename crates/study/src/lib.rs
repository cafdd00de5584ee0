//! # pemlight-study
//!
//! The studies of pemlight as a library: each takes resolved settings, reports its progress
//! through a callback and returns a typed report, and writes no file (the `pemlight` tool
//! parses the flags, draws the progress bars and writes the reports). The one file a study
//! may touch is the on-disk calibration cache of `pemlight_core::cache`, which building the
//! lights and PEMs reads and fills.
//!
//! - [`eval`]: the quality matrix, every method against the reference (`pemlight eval`).
//! - [`bench`](mod@bench): frame time against N, memory and the PEM rebuild (`pemlight bench`).
//! - [`data`]: the named scenes and environments of the data folder.
//! - [`lobes`]: the filter study, each pyramid filter against the Phong lobe
//!   (`pemlight lobes`).
//! - [`plot`]: the figures, as images.
//! - [`limits`]: the bounds of the flags the studies share with the reference renderer.
//! - [`pem_build`]: build time and bytes of PEM sets on the CPU and the GPU
//!   (`cargo bench -p pemlight-study --bench pem_build`).
//! - [`shadow_strategies`]: the shadow depth strategies timed against each other
//!   (`tests/shadow_strategies.rs`, an ignored test that only reports).
//!
//! Timings are reported, never asserted (docs/design.md, "Testing without a GPU").

pub mod bench;
pub mod data;
pub mod eval;
pub mod limits;
pub mod lobes;
pub mod pem_build;
pub mod plot;
pub mod shadow_strategies;
