// Shading part "mesh uniforms": the struct of a mesh's uniforms, group 1 binding 0 of the
// shading pass (bindings.wgsl) and of the masked shadow pass (render/shadow_mask.wgsl), the
// twin of the Rust `render::shade::MeshUniforms` (layout checked by tests/render_layout.rs).
// Its own part so that both modules hold the one definition.

// Twin of the Rust `render::shade::MeshUniforms`.
struct MeshUniforms {
    // Phong: diffuse albedo (linear RGB), multiplied by the base-colour texture.
    kd: vec3<f32>,
    // Phong: λ(g), the MIP level of the glossy lobe.
    glossy_level: f32,
    // Phong: glossy weight (linear RGB).
    ks: vec3<f32>,
    // Phong: exponent s = 1/(1 − g) for the directional-light baseline (capped).
    phong_exponent: f32,
    // glTF: baseColorFactor (RGB, alpha).
    base_color: vec4<f32>,
    // glTF: emitted radiance (emissiveFactor × emissiveStrength).
    emissive: vec3<f32>,
    // MODEL_PHONG or MODEL_GLTF (material.wgsl).
    model: u32,
    // glTF: sheenColorFactor.
    sheen_color: vec3<f32>,
    // glTF: sheenRoughnessFactor.
    sheen_roughness: f32,
    // glTF: metallicFactor.
    metallic: f32,
    // glTF: roughnessFactor (perceptual).
    roughness: f32,
    // glTF: normalTexture.scale.
    normal_scale: f32,
    // glTF: occlusionTexture.strength.
    occlusion_strength: f32,
    // glTF: alphaCutoff of a masked material, −1 for an opaque one.
    alpha_cutoff: f32,
    // Phong: GLOSSY_NONE, GLOSSY_PHONG (glossy_env), GLOSSY_MIRROR (the environment along r)
    // or GLOSSY_MOMENT.
    glossy_kind: u32,
    // The factor glossy_env's texels are stored multiplied by.
    glossy_scale: f32,
    // 1 when the shadow maps' visibility applies (0: a caster-only mesh, lit unshadowed).
    receives_shadows: u32,
    // Per texture slot k (material.wgsl's SLOT_*): rows 2k and 2k + 1 of its
    // KHR_texture_transform as (m00, m01, m02, texcoord set) and (m10, m11, m12, present).
    textures: array<vec4<f32>, 14>,
    // Phong: H_s(μ), the lobe's fraction above the horizon, at √μ = k/63, four to a vector.
    horizon: array<vec4<f32>, 16>,
}
