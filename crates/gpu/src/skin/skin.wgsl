// Linear-blend skinning with morph targets (pemlight_core::anim; CPU twin
// pemlight_core::anim::skin_vertices, same order of operations). One invocation per vertex:
//   p = p0 + sum_k w_k dp_k,  n = n0 + sum_k w_k dn_k,
//   M = sum_i v_i J[j_i],  p' = M (p, 1),  n' = normalise(sign(det A) cof(A) n),
// A the linear part of M, cof(A) = det(A) A^-T with columns (b x c, c x a, a x b);
// and where the mesh has tangents (pemlight_core::scene::tangents::skin_tangents):
//   t = t0 + sum_k w_k dt_k,  t' = normalise(A normalise(t)),  w' = ±w0 (negated where A
//   mirrors), falling back to A t0 and then to a perpendicular of n'.
// Writes tightly packed vec3 positions and normals and vec4 tangents (the renderer's vertex
// buffers); a vertex without a tangent (zero) gets a zero tangent.

const WORKGROUP: u32 = 64u;

struct SkinParams {
    vertex_count: u32,
    target_count: u32,
    joint_count: u32,
    _pad0: u32,
}

struct SkinVertex {
    position: vec3<f32>,
    _pad0: u32,
    normal: vec3<f32>,
    _pad1: u32,
    joints: vec4<u32>,
    weights: vec4<f32>,
    // Bind-pose tangent (xyz) and handedness (w); zero without.
    tangent: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: SkinParams;
@group(0) @binding(1) var<storage, read> vertices: array<SkinVertex>;
// Per target, per vertex: (dp, 0), (dn, 0), (dt, 0).
@group(0) @binding(2) var<storage, read> deltas: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> joint_matrices: array<mat4x4<f32>>;
@group(0) @binding(4) var<storage, read> morph_weights: array<f32>;
@group(0) @binding(5) var<storage, read_write> out_positions: array<f32>;
@group(0) @binding(6) var<storage, read_write> out_normals: array<f32>;
@group(0) @binding(7) var<storage, read_write> out_tangents: array<vec4<f32>>;

fn joint(j: u32) -> mat4x4<f32> {
    return joint_matrices[min(j, params.joint_count - 1u)];
}

@compute @workgroup_size(WORKGROUP)
fn skin_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.vertex_count) {
        return;
    }
    let v = vertices[i];
    var p = v.position;
    var n = v.normal;
    var tan = v.tangent.xyz;
    for (var t = 0u; t < params.target_count; t = t + 1u) {
        let w = morph_weights[t];
        let base = (t * params.vertex_count + i) * 3u;
        p = p + w * deltas[base].xyz;
        n = n + w * deltas[base + 1u].xyz;
        tan = tan + w * deltas[base + 2u].xyz;
    }
    let j = v.joints;
    let w = v.weights;
    let m = joint(j.x) * w.x + joint(j.y) * w.y + joint(j.z) * w.z + joint(j.w) * w.w;
    let q = m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3];
    let a = m[0].xyz;
    let b = m[1].xyz;
    let c = m[2].xyz;
    let cof = mat3x3<f32>(cross(b, c), cross(c, a), cross(a, b));
    let det = dot(a, cross(b, c));
    var nn = cof * n;
    if (det < 0.0) {
        nn = -nn;
    }
    let l = length(nn);
    var unit = vec3<f32>(0.0, 1.0, 0.0);
    if (l > 1e-30) {
        unit = nn / l;
    }
    out_positions[3u * i] = q.x;
    out_positions[3u * i + 1u] = q.y;
    out_positions[3u * i + 2u] = q.z;
    out_normals[3u * i] = unit.x;
    out_normals[3u * i + 1u] = unit.y;
    out_normals[3u * i + 2u] = unit.z;
    if (all(v.tangent.xyz == vec3<f32>(0.0))) {
        out_tangents[i] = vec4<f32>(0.0);
        return;
    }
    let a3 = mat3x3<f32>(a, b, c);
    var handed = select(1.0, -1.0, v.tangent.w < 0.0);
    if (det < 0.0) {
        handed = -handed;
    }
    var posed = transform_direction(a3, tan);
    if (all(posed == vec3<f32>(0.0))) {
        posed = transform_direction(a3, v.tangent.xyz);
    }
    if (all(posed == vec3<f32>(0.0))) {
        // Twin: pemlight_core::scene::tangents::any_perpendicular.
        var helper = vec3<f32>(0.0, 0.0, 1.0);
        if (abs(unit.x) < 0.9) {
            helper = vec3<f32>(1.0, 0.0, 0.0);
        }
        let q = helper - unit * dot(unit, helper);
        let ql = length(q);
        posed = select(vec3<f32>(1.0, 0.0, 0.0), q / ql, ql > 0.0);
        handed = 1.0;
    }
    out_tangents[i] = vec4<f32>(posed, handed);
}

// normalise(A normalise(d)), or zero where either length vanishes (twin:
// pemlight_core::scene::tangents::transform_tangent).
fn transform_direction(a: mat3x3<f32>, d: vec3<f32>) -> vec3<f32> {
    let l = length(d);
    if (!(l > 1e-30)) {
        return vec3<f32>(0.0);
    }
    let m = a * (d / l);
    let ml = length(m);
    if (!(ml > 1e-30)) {
        return vec3<f32>(0.0);
    }
    return m / ml;
}
