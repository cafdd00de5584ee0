//! # pemlight-gpu
//!
//! The GPU half of pemlight on wgpu 30: headless device setup, then one module per pass with
//! its WGSL beside it.
