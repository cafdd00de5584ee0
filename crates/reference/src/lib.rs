//! # pemlight-reference
//!
//! The ground truth of pemlight (docs/design.md "Ground truth"): a CPU Monte Carlo renderer of
//! exactly docs/design.md's shading models (the paper's Phong model and glTF's
//! metallic-roughness model with sheen), with exact visibility by ray casting, and the image
//! metrics that compare any render against it.
//!
//! - [`mod@render`]: the renderer ([`render()`](fn@render), [`Renderer`],
//!   [`ReferenceSettings`]) with its AOVs and statistics;
//! - [`sampling`]: environment, cosine and Phong-lobe sampling and the MIS weights (the GGX
//!   visible normals of glTF materials are sampled by `pemlight_core::model::ggx`);
//! - [`accel`]: the BVH (`obvhs`), the triangle test and the hit filter of alpha masks;
//! - [`mod@compare`]: RMSE, relative MSE, PSNR and FLIP between two images, and image loading.
//!
//! Every fallible function returns a typed error naming the input at fault; nothing here
//! panics or exits on user input.

pub mod accel;
pub mod compare;
pub mod render;
pub mod sampling;

#[cfg(test)]
mod test_scenes;

pub use compare::{compare, CompareError, Comparison};
pub use render::{
    render, Aovs, PixelFilter, Progress, ReferenceError, ReferenceImage, ReferenceSettings,
    RenderStats, Renderer, Strategy,
};
