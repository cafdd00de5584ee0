// Lookup probe of the sparse PEMs (pemlight_gpu::pem::GpuSparsePems::probe): one
// pem_sample (sparse_lookup.wgsl, appended) per query, for the parity test against the CPU
// twin pemlight_core::pem::SparsePems::sample. Results are the stored (scaled) values.

// Direction (xyz) and fractional level (w) of each query.
@group(0) @binding(0) var<storage, read> queries: array<vec4<f32>>;
// PEM of each query.
@group(0) @binding(1) var<storage, read> query_regions: array<u32>;
// rgb of each lookup (w = 0).
@group(0) @binding(3) var<storage, read_write> results: array<vec4<f32>>;

@compute @workgroup_size(64, 1, 1)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&queries)) {
        return;
    }
    let q = queries[i];
    results[i] = vec4<f32>(pem_sample(query_regions[i], q.xyz, q.w), 0.0);
}
