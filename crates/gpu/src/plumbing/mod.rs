//! The wgpu plumbing every pass shares, so that a pass constructor says what it binds and
//! allocates rather than how:
//!
//! - [`layout`]: bind-group layouts whose binding numbers come from the order of their
//!   entries, and bind groups checked against them;
//! - [`buffer`](mod@buffer): labelled buffers (uniform, storage, vertex and index data,
//!   read-back) and arrays of uniform structs at the dynamic-offset stride;
//! - [`texture`](mod@texture): textures, their upload (2-D, array layers, MIP levels) and
//!   read-back of any region, with the row padding of texture-to-buffer copies;
//! - [`pipeline`]: shader modules, pipeline layouts and compute pipelines;
//! - [`readback`]: mapping buffers back to the CPU;
//! - [`upload`]: large uploads through a host and a staging buffer kept between them
//!   ([`crate::GpuContext::upload`]).
//!
//! Every object is labelled and created inside the context's error scopes
//! ([`crate::GpuContext::checked`]), so a failure is a [`crate::GpuError`] naming it.

pub mod buffer;
pub mod layout;
pub mod pipeline;
pub mod readback;
pub mod texture;
pub mod upload;

pub use buffer::{
    buffer, buffer_with, readback_buffer, storage_buffer, uniform_buffer, UniformArray,
    MIN_BINDING_BYTES,
};
pub use layout::{BindLayout, LayoutBuilder};
pub use pipeline::{compute_pipeline, pipeline_layout, shader_module};
pub use texture::{
    encode_read, read_texture, texture, upload_texture, TexelRows, TextureRegion, TextureSpec,
};
