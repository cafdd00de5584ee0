//! The one error type of the GPU crate.
//!
//! Every variant names what the user can change: the command-line flag (`--backend`,
//! `--face`, `--lights`), the parameter of the call, or the device limit and its value, so
//! that the binary can print it as is (docs/design.md: libraries return typed errors and never
//! exit or panic on user input).

/// How to get an adapter on Debian, quoted by [`GpuError::NoAdapter`].
pub const INSTALL_HINT: &str = "install one on Debian with \
`sudo apt-get install mesa-vulkan-drivers libvulkan1` (software Vulkan, lavapipe), \
or install the driver of your GPU";

/// Errors of device setup and of every GPU pass.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter of the requested backends was found.
    #[error("no GPU adapter found for --backend {backend}; {hint}", hint = INSTALL_HINT)]
    NoAdapter {
        /// The backend choice that found nothing (`vulkan`, `gl` or `any`).
        backend: String,
    },

    /// `--backend` is none of `vulkan`, `gl`, `any`.
    #[error("unknown --backend {value:?}: expected one of vulkan, gl, any")]
    UnknownBackend {
        /// The value given.
        value: String,
    },

    /// The adapter refused to open a device with the features and limits asked for.
    #[error("adapter {adapter:?} refused to open a device: {source}")]
    RequestDevice {
        /// Adapter name.
        adapter: String,
        /// wgpu's reason.
        #[source]
        source: wgpu::RequestDeviceError,
    },

    /// The adapter lacks a capability a pass cannot do without.
    #[error("adapter {adapter:?} does not support {capability}, which {needed_by} needs")]
    Unsupported {
        /// Adapter name.
        adapter: String,
        /// The missing capability, as wgpu names it.
        capability: &'static str,
        /// The pass or resource that needs it.
        needed_by: &'static str,
    },

    /// A kernel needs more of a per-workgroup resource than the device has.
    #[error("the {kernel} kernel needs {needed} but the device's {limit} is {value}")]
    KernelExceedsLimit {
        /// The kernel.
        kernel: &'static str,
        /// wgpu's name of the limit.
        limit: &'static str,
        /// The limit's value on this device.
        value: u64,
        /// What the kernel needs.
        needed: u64,
    },

    /// A cube-map face size that is not a power of two (the PEM pyramid halves it down to 1).
    #[error("--face {face} is not a power of two (the PEM pyramid halves it down to one texel)")]
    FaceNotPowerOfTwo {
        /// The face size given.
        face: usize,
    },

    /// A size or count that depends on the face size alone exceeds a device limit.
    #[error("--face {face} needs {needed} but the device's {limit} is {value}; the largest face that fits is {max_face}")]
    FaceExceedsLimit {
        /// The face size given.
        face: usize,
        /// wgpu's name of the limit.
        limit: &'static str,
        /// The limit's value on this device.
        value: u64,
        /// What the face size needs.
        needed: u64,
        /// The largest power-of-two face size that fits (0 if none).
        max_face: usize,
    },

    /// `--lights` is zero.
    #[error("--lights must be at least 1")]
    NoLights,

    /// The number of PEMs (`--lights`) needs more than a device limit allows.
    #[error("--lights {lights} at --face {face} needs {needed} but the device's {limit} is {value}; at most --lights {max_lights} fits")]
    LightsExceedLimit {
        /// The number of lights given.
        lights: usize,
        /// The face size.
        face: usize,
        /// wgpu's name of the limit (or `largest allocation` for the texture bytes).
        limit: &'static str,
        /// The limit's value on this device.
        value: u64,
        /// What `lights` PEMs need.
        needed: u64,
        /// The largest number of lights that fits at this face size (0 if none).
        max_lights: usize,
    },

    /// An argument of a call does not fit the object it is given to.
    #[error("invalid {parameter}: {reason}")]
    InvalidInput {
        /// The parameter, as named in the call (`cube`, `region_map`, `spec.taps`, …).
        parameter: &'static str,
        /// What is wrong with it.
        reason: String,
    },

    /// A MIP level beyond the pyramid.
    #[error("level {level} is beyond the pyramid's {levels} levels")]
    LevelOutOfRange {
        /// The level asked for.
        level: usize,
        /// Number of levels.
        levels: usize,
    },

    /// The device ran out of memory creating a resource.
    #[error(
        "out of GPU memory creating {what} ({bytes} bytes); try fewer --lights or a smaller --face"
    )]
    OutOfMemory {
        /// The resource's label.
        what: String,
        /// Its size.
        bytes: u64,
    },

    /// wgpu rejected a call (a bug of this crate, reported rather than panicking).
    #[error("wgpu rejected {what}: {message}")]
    Wgpu {
        /// The operation, by the label of its object.
        what: String,
        /// wgpu's message.
        message: String,
    },

    /// A bind group's resources do not fit its layout (a bug of this crate, reported rather
    /// than panicking).
    #[error("{what} does not fit its layout: {reason}")]
    BindGroupMismatch {
        /// The bind group or layout, by its label.
        what: String,
        /// Which entry differs, and how.
        reason: String,
    },

    /// Mapping a read-back buffer failed.
    #[error("cannot map {what} for reading: {message}")]
    Map {
        /// The buffer's label.
        what: String,
        /// wgpu's reason.
        message: String,
    },

    /// Waiting for the device failed (device lost or timeout).
    #[error("waiting for the GPU failed: {0}")]
    Poll(#[from] wgpu::PollError),
}
