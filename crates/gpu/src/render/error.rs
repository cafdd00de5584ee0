//! The error type of the real-time renderer.
//!
//! Every variant names what the user can change — the command-line flag (`--size`,
//! `--lights`, `--shadow-map`, `--bleed`, …), the parameter of the call, or the device limit
//! with its value and the largest value that fits — so that the binary can print it as is
//! (docs/design.md: libraries return typed errors and never exit or panic on user input).

use crate::error::GpuError;
use pemlight_core::median_cut::MedianCutError;

/// Errors of [`super::Renderer`], [`super::Lighting`] and their passes.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// Device setup, the PEM builder or a wgpu call failed.
    #[error(transparent)]
    Gpu(#[from] GpuError),

    /// The median cut of the environment refused its input.
    #[error("median cut of the environment: {0}")]
    MedianCut(#[from] MedianCutError),

    /// The image size is zero or beyond the device's largest render target.
    #[error("--size {width}x{height}: {reason}")]
    ImageSize {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
        /// What is wrong with it.
        reason: String,
    },

    /// The shadow-map size is zero or does not fit the device.
    #[error("--shadow-map {size}: {reason}")]
    ShadowMapSize {
        /// Requested texels per side.
        size: u32,
        /// What is wrong with it, naming the limit and the largest size that fits.
        reason: String,
    },

    /// The number of lights needs more than a device limit allows.
    #[error(
        "--lights {lights} needs {needed} {what}, but the device's {limit} is {value}; \
         at most --lights {max_lights} fits"
    )]
    LightsExceedLimit {
        /// The number of lights asked for.
        lights: usize,
        /// What the lights need (`shadow-map layers`, …).
        what: &'static str,
        /// How much of it.
        needed: u64,
        /// wgpu's name of the limit.
        limit: &'static str,
        /// The limit's value on this device.
        value: u64,
        /// The largest number of lights that fits.
        max_lights: usize,
    },

    /// A setting is outside its range.
    #[error("{flag} {value}: {reason}")]
    Setting {
        /// The flag (or scene-file key) of the setting.
        flag: &'static str,
        /// The value given, as text.
        value: String,
        /// The accepted range.
        reason: String,
    },

    /// The scene has nothing to draw.
    #[error("the scene has no triangles to render (all of its {meshes} meshes are empty)")]
    EmptyScene {
        /// Meshes in the scene.
        meshes: usize,
    },

    /// A mesh of the scene cannot be uploaded (a non-finite vertex, a bad index, mismatched
    /// attribute counts, a texture beyond the device's limits).
    #[error("mesh {index} ({name}): {reason}")]
    Mesh {
        /// Index of the mesh in the scene.
        index: usize,
        /// Its name (where it came from).
        name: String,
        /// What is wrong.
        reason: String,
    },

    /// [`super::Renderer::update_mesh`] was given a mesh index the scene does not have.
    #[error("update_mesh: mesh index {index} is beyond the scene's {meshes} meshes")]
    NoSuchMesh {
        /// The index given.
        index: usize,
        /// Meshes in the scene.
        meshes: usize,
    },
}
