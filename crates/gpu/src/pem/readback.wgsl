// Read-back of one MIP level of a PEM set into a storage buffer (GpuPemSet::read_level):
// every texel of layers first_layer .. first_layer + layers as vec4<f32>, layer after layer,
// rows from the top. A compute copy rather than copy_texture_to_buffer, which wgpu's GL
// backend answers with zeros for array textures (gfx-rs/wgpu#10015); half-float texels load
// as exact f32.

// Twin of the Rust `pem::ReadbackParams` (layout checked by tests/wgsl_valid.rs).
struct ReadbackParams {
    size: u32,
    first_layer: u32,
    layers: u32,
    _padding: u32,
}

@group(0) @binding(0) var<uniform> params: ReadbackParams;
@group(0) @binding(1) var level: texture_2d_array<f32>;
@group(0) @binding(2) var<storage, read_write> texels: array<vec4<f32>>;

@compute @workgroup_size(16, 16, 1)
fn read_level(@builtin(global_invocation_id) gid: vec3<u32>) {
    let size = params.size;
    if (gid.x >= size || gid.y >= size || gid.z >= params.layers) {
        return;
    }
    let value = textureLoad(level, gid.xy, params.first_layer + gid.z, 0);
    texels[(gid.z * size + gid.y) * size + gid.x] = value;
}
