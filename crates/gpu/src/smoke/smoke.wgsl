// Smoke-test kernel: a per-element polynomial over a buffer, checked against
// `smoke::smoke_cpu` on the CPU (crates/gpu/tests/smoke.rs). It exercises a storage read,
// a storage write, a uniform struct shared with Rust (`SmokeParams`) and a grid-stride loop.

// Twin of the Rust `smoke::SmokeParams` (layout checked by tests/wgsl_valid.rs).
struct SmokeParams {
    count: u32,
    scale: f32,
    offset: f32,
    _padding: u32,
}

const WORKGROUP: u32 = 64u;

@group(0) @binding(0) var<uniform> params: SmokeParams;
@group(0) @binding(1) var<storage, read> input: array<f32>;
@group(0) @binding(2) var<storage, read_write> output: array<f32>;

@compute @workgroup_size(WORKGROUP)
fn smoke_main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let stride = groups.x * WORKGROUP;
    for (var i = gid.x; i < params.count; i += stride) {
        let x = input[i];
        output[i] = (x * x) * params.scale + params.offset + f32(i % 7u);
    }
}
