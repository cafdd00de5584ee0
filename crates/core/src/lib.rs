//! # pemlight-core
//!
//! The CPU half of pemlight, with no GPU dependency: the conventions of `docs/design.md`
//! (directions, cube faces, equirectangular maps), environment-map I/O, median-cut light
//! extraction (Knuth et al. 2014, §3.1; Debevec 2008), the CPU reference of every GPU kernel
//! (PEM pyramids, §3.2), the glossiness calibration, and mesh and scene loading.
//!
//! Every fallible function returns a typed error (`thiserror`); nothing here exits or panics
//! on user input.

pub mod anim;
pub mod cache;
pub mod cube;
pub mod env;
pub mod image_io;
pub mod input;
pub mod lights_figure;
pub mod median_cut;
pub mod model;
pub mod pem;
pub mod regions;
pub mod scene;
pub mod shadow_fit;
pub mod test_data;
pub mod tonemap;
pub mod video;
pub mod vsm;

pub use cube::{CubeMap, Face, Rgb};
