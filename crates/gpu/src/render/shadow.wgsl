// Variance shadow maps, step 1 of 2: the depth of every light's orthographic view
// (render/shadow.rs; Knuth et al. 2014 §3.3; docs/design.md "Pipeline" step 3).
//
// One depth-only pipeline serves both layout strategies. Instance `i` of a draw renders the
// mesh as light `i` sees it, through `views[i]`: the light's `light_from_world` (orthographic,
// fitted to the casters whose shadows the camera sees, depth in [0, 1]). The draw's viewport
// is the light's tile of its depth page, which clips what lies outside the light's window.
// The blur pass (blur.wgsl) turns these depths into moments.

// Twin of the Rust `render::shadow::ShadowView` (layout checked by tests/render_layout.rs).
struct ShadowView {
    // The light's clip coordinates from world coordinates (its `light_from_world`).
    clip_from_world: mat4x4<f32>,
}

@group(0) @binding(0) var<storage, read> views: array<ShadowView>;

@vertex
fn vs_shadow(
    @location(0) position: vec3<f32>,
    @builtin(instance_index) light: u32,
) -> @builtin(position) vec4<f32> {
    return views[light].clip_from_world * vec4<f32>(position, 1.0);
}
