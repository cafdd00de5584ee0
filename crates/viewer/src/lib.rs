//! `pemlight view`: the real-time renderer in a window (winit) with a control panel (egui).
//!
//! The renderer draws each frame into its own linear HDR target
//! ([`pemlight_gpu::render::Renderer::prepare`], `encode`, `submit`); the tone-map pass
//! ([`pemlight_gpu::render::ToneMapPass`]) draws it into the swapchain with the panel's
//! exposure and curve, and egui draws the panel over it. Mouse and keys move the camera
//! ([`orbit`]); turning the environment turns the scene instead ([`env_frame`]), so nothing is
//! rebuilt; controls that change the lights, the PEMs or the renderer rebuild them on another
//! thread while the window keeps drawing ([`rebuild`]). A scene that moves (glTF animations,
//! mesh sequences, the built-in knot) plays ([`playback`]): its moving meshes are posed every
//! frame, skinned ones on the GPU. A script ([`script`]) drives the same
//! window without a person, for tests under Xvfb.
//!
//! The 3D view is the window beside the panel ([`layout`]); while it changes, frames are drawn
//! at a reduced resolution that holds a frame-time target, then refined to full quality
//! ([`adaptive`]). Turntables and animations are recorded as videos ([`record`],
//! [`turntable`], [`pemlight_core::video`]). Materials are edited live, with undo
//! ([`undo`]), and "save scene" writes the scene file of the view
//! ([`pemlight_core::scene::save`]).

pub mod adaptive;
mod app;
pub mod env_frame;
pub mod layout;
pub mod orbit;
mod panel;
pub mod playback;
pub mod rebuild;
pub mod record;
pub mod script;
pub mod turntable;
pub mod undo;

pub use app::run;
pub use rebuild::SceneLoader;

use pemlight_core::scene::{RenderSettings, Scene};
use pemlight_gpu::context::BackendChoice;
use pemlight_gpu::render::ShadowStrategy;
use pemlight_gpu::PemFormat;
use std::sync::Arc;

/// What the viewer opens.
pub struct ViewerConfig {
    /// The scene (from the same flags and scene files as `pemlight render`); its camera's
    /// size is the window's first inner size.
    pub scene: Scene,
    /// Its settings.
    pub settings: RenderSettings,
    /// How the shadow depth views are drawn.
    pub strategy: ShadowStrategy,
    /// PEM storage format.
    pub pem_format: PemFormat,
    /// Graphics API.
    pub backend: BackendChoice,
    /// The script to run, if any.
    pub script: Option<script::Script>,
    /// Opens dropped mesh and scene files.
    pub loader: Arc<SceneLoader>,
    /// The frame-time target of interaction frames, ms (0: always full quality;
    /// [`adaptive`]).
    pub frame_target_ms: f64,
}

/// Why the viewer could not run (errors in the window, such as a bad dropped file, are shown
/// there and are no error of [`run`]).
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// No display to open a window on.
    #[error("cannot open a window: {0} (is DISPLAY set to a running X server? `Xvfb :99 &` and DISPLAY=:99 give a virtual one)")]
    NoDisplay(String),
    /// The window or its surface could not be made.
    #[error("cannot set up the window: {0}")]
    Window(String),
    /// The device.
    #[error(transparent)]
    Gpu(#[from] pemlight_gpu::GpuError),
    /// The first renderer or lighting.
    #[error(transparent)]
    Render(#[from] pemlight_gpu::render::RenderError),
    /// The first environment.
    #[error("cannot load the environment {source_name}: {message}")]
    Env {
        /// The environment.
        source_name: String,
        /// Why.
        message: String,
    },
    /// The GPU device was lost (a driver reset, a removed GPU): nothing more can be drawn.
    #[error("the GPU device was lost ({0}); restart pemlight view")]
    DeviceLost(String),
    /// A scripted run that could not finish (a step that failed, a rebuild that never ended).
    #[error("--script {path}: {message}")]
    Script {
        /// The script.
        path: String,
        /// What failed.
        message: String,
    },
}
