// Shading part "surface": what every lighting method reads of the point it shades — the
// two-sided shading frame (n, r, v), bent by the normal texture of a glTF material, and the
// material there (material.wgsl): the Phong albedo kd times the base-colour texture, or the
// glTF point — gathered into a Surface by `surface_at`; in every method's module. CPU twins:
// render::cpu_twin::shading_frame (n and r, after pemlight_core::scene::two_sided_normal),
// pemlight_core::scene::Mesh::shading_normal and pemlight_core::scene::surface::material_at.

// The point a fragment shades, as the lighting methods read it (docs/design.md "The shading
// model", "The glTF model").
struct Surface {
    // World position (where the shadow maps are tested).
    x: vec3<f32>,
    // Unit shading normal, turned towards the viewer (`two_sided_normal`).
    n: vec3<f32>,
    // The mirror direction reflect(−v, n).
    r: vec3<f32>,
    // The unit direction towards the viewer.
    v: vec3<f32>,
    // Phong: diffuse albedo kd (linear RGB), times the base-colour texture.
    kd: vec3<f32>,
    // glTF: the material here (unused for Phong).
    gltf: GltfPoint,
}

// The shading normal of a two-sided surface (twin: pemlight_core::scene::two_sided_normal):
// the interpolated normal on the side of the triangle the viewer sees, decided by the
// geometric normal ng and not by n·v, and where it still faces away (a silhouette) tilted
// perpendicular to v. Flipping by n·v turned silhouette normals into the surface: dark
// single-pixel specks along lit silhouettes. A zero normal falls back to ng.
fn two_sided_normal(normal: vec3<f32>, ng_any: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    var ng = ng_any;
    if (dot(ng, v) < 0.0) {
        ng = -ng;
    }
    let len = length(normal);
    var n = ng;
    if (len > 0.0) {
        n = normal / len;
    }
    if (dot(n, ng) < 0.0) {
        n = -n;
    }
    let nv = dot(n, v);
    if (nv >= 0.0) {
        return n;
    }
    let t = n - nv * v;
    let tl = length(t);
    if (tl > 1e-6) {
        return t / tl;
    }
    return ng / max(length(ng), 1e-30);
}

// The surface at a fragment of the shading pass (called by fs_shade in uniform control flow,
// as its screen derivatives need).
fn surface_at(in: VsOut) -> Surface {
    let v = normalize(frame.camera_origin - in.world);
    // The triangle's plane from the screen derivatives of the interpolated position (exact
    // for a plane, whichever way the mesh is wound).
    let ng = cross(dpdx(in.world), dpdy(in.world));
    let f = uv_frame(in.uv, in.uv1);
    let bent = mapped_normal(in.normal, vec4<f32>(in.tangent, in.handedness), f);
    let n = two_sided_normal(bent, ng, v);
    let r = reflect(-v, n);
    var s: Surface;
    s.x = in.world;
    s.n = n;
    s.r = r;
    s.v = v;
    if (mesh.model == MODEL_GLTF) {
        s.gltf = gltf_point(f);
        s.kd = vec3<f32>(0.0);
    } else {
        s.kd = mesh.kd * slot_sample(SLOT_BASE, f).rgb;
    }
    return s;
}

// The alpha test of a masked material's depth pre-pass: a fragment whose base-colour alpha
// (factor × texture) is below the cutoff is not there (AlphaMode::Mask).
@fragment
fn fs_mask(in: VsOut) {
    let f = uv_frame(in.uv, in.uv1);
    let alpha = mesh.base_color.a * slot_sample(SLOT_BASE, f).a;
    if (alpha < mesh.alpha_cutoff) {
        discard;
    }
}
