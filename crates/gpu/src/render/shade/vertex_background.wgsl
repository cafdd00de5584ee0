// Shading part "vertex and background": the vertex stage of the meshes and the environment
// drawn behind them (render/shade.rs, "Passes"); in every method's module.
//
// Vertex stage `vs_mesh` is shared by the depth pre-pass and the shading pass (its position
// is @invariant), so the shading pass can test depth for equality and shade every pixel once.
// `vs_background`/`fs_background` draw the environment where no geometry was drawn, along the
// ray of pemlight_core::scene::Camera::ray through the pixel centre, at the texel that
// pemlight_core::CubeMap::texel_at picks (nearest: the environment is piecewise constant per
// texel, as the reference renderer has it).

// What the vertex stage hands the fragment stage of the shading pass (surface.wgsl).
struct VsOut {
    // Clip position, bit-identical in the pre-pass and the shading pass.
    @invariant @builtin(position) clip: vec4<f32>,
    // World position.
    @location(0) world: vec3<f32>,
    // Interpolated vertex normal (not normalised).
    @location(1) normal: vec3<f32>,
    // Texture coordinates of set 0.
    @location(2) uv: vec2<f32>,
    // Texture coordinates of set 1.
    @location(3) uv1: vec2<f32>,
    // Interpolated tangent (xyz) and handedness (w, from the provoking vertex: flat).
    @location(4) tangent: vec3<f32>,
    @location(5) @interpolate(flat) handedness: f32,
}

@vertex
fn vs_mesh(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) uv1: vec2<f32>,
    @location(4) tangent: vec4<f32>,
) -> VsOut {
    var out: VsOut;
    out.clip = frame.clip_from_world * vec4<f32>(position, 1.0);
    out.world = position;
    out.normal = normal;
    out.uv = uv;
    out.uv1 = uv1;
    out.tangent = tangent.xyz;
    out.handedness = tangent.w;
    return out;
}

// The environment texel along d (what misses show, and the regions method's U for a
// mirror); pem_cube_face is the sparse lookup's (pem/sparse_lookup.wgsl).
fn environment_texel(d: vec3<f32>) -> vec3<f32> {
    let f = pem_cube_face(d);
    let size = i32(frame.env_face_size);
    let r = f32(size);
    let x = clamp(i32((f.x + 1.0) * 0.5 * r), 0, size - 1);
    let y = clamp(i32((f.y + 1.0) * 0.5 * r), 0, size - 1);
    return textureLoad(environment, vec2<i32>(x, y), i32(f.z), 0).rgb;
}

// What the background's vertex stage hands its fragment stage.
struct BgOut {
    // Clip position at the far plane; in the fragment stage the pixel's position.
    @builtin(position) clip: vec4<f32>,
}

// One triangle over the whole image at the far plane (depth 1).
@vertex
fn vs_background(@builtin(vertex_index) i: u32) -> BgOut {
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: BgOut;
    out.clip = vec4<f32>(xy, 1.0, 1.0);
    return out;
}

@fragment
fn fs_background(in: BgOut) -> @location(0) vec4<f32> {
    // pemlight_core::scene::Camera::ray at the pixel centre (frag coords are i + 0.5).
    let sx = (2.0 * in.clip.x / frame.image_size.x - 1.0) * frame.tan_half_fov * frame.aspect;
    let sy = (1.0 - 2.0 * in.clip.y / frame.image_size.y) * frame.tan_half_fov;
    let d = normalize(frame.camera_forward + sx * frame.camera_right + sy * frame.camera_up);
    return vec4<f32>(environment_texel(d), 1.0);
}
