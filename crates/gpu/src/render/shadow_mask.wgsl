// Variance shadow maps, step 1 for a material that masks by alpha (render/shadow.rs): the
// depth pass of shadow.wgsl with a fragment stage that drops what the base colour's alpha
// (factor × texture) puts below the cutoff, so that a masked-out part casts no shadow
// (AlphaMode::Mask, docs/design.md "The glTF model"). Appended to shadow.wgsl and the
// shading pass's MeshUniforms (shade/mesh_uniforms.wgsl); group 1 is the mesh's shading bind
// group, of which it reads the uniforms and the base-colour slot. CPU twin:
// pemlight_core::scene::surface::material_at's alpha, as the reference renderer's shadow
// rays test it.

@group(1) @binding(0) var<uniform> mesh: MeshUniforms;
@group(1) @binding(2) var tex_base: texture_2d<f32>;
@group(1) @binding(3) var smp_base: sampler;

struct MaskedOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) uv1: vec2<f32>,
}

@vertex
fn vs_shadow_masked(
    @location(0) position: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) uv1: vec2<f32>,
    @builtin(instance_index) light: u32,
) -> MaskedOut {
    var out: MaskedOut;
    out.clip = views[light].clip_from_world * vec4<f32>(position, 1.0);
    out.uv = uv;
    out.uv1 = uv1;
    return out;
}

@fragment
fn fs_shadow_mask(in: MaskedOut) {
    // The base-colour slot's transform and set (mesh.textures rows 0 and 1; material.wgsl's
    // slot_uv).
    let a = mesh.textures[0];
    let b = mesh.textures[1];
    var uv = in.uv;
    if (a.w != 0.0) {
        uv = in.uv1;
    }
    let m = mat2x2<f32>(vec2<f32>(a.x, b.x), vec2<f32>(a.y, b.y));
    let t = m * uv + vec2<f32>(a.z, b.z);
    // The light's view has no screen derivatives worth filtering by: the first level.
    let alpha = mesh.base_color.a * textureSampleLevel(tex_base, smp_base, t, 0.0).a;
    if (alpha < mesh.alpha_cutoff) {
        discard;
    }
}
