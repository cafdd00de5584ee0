// Shading part "surface": what every lighting method reads of the point it shades — the
// two-sided shading frame (n, r) and the diffuse albedo from the kd texture — gathered into
// a Surface by `surface_at`; in every method's module. CPU twins:
// render::cpu_twin::shading_frame (n and r, after pemlight_core::scene::two_sided_normal)
// and pemlight_core::scene::sample_texture_bilinear (kd_at).

// The point a fragment shades, as the lighting methods read it (docs/design.md "The shading
// model").
struct Surface {
    // World position (where the shadow maps are tested).
    x: vec3<f32>,
    // Unit shading normal, turned towards the viewer (`two_sided_normal`).
    n: vec3<f32>,
    // The mirror direction reflect(−v, n), v the unit direction towards the viewer.
    r: vec3<f32>,
    // Diffuse albedo kd (linear RGB), times the kd texture where the mesh has one.
    kd: vec3<f32>,
}

// Bilinear texel fetch with repeat wrapping, texel centres at (i + 0.5)/W: the twin of
// pemlight_core::scene::sample_texture_bilinear.
fn kd_at(uv: vec2<f32>) -> vec3<f32> {
    if (mesh.has_texture == 0u) {
        return mesh.kd;
    }
    let size = vec2<f32>(mesh.texture_size);
    let f = uv * size - 0.5;
    let f0 = floor(f);
    let t = f - f0;
    let n = vec2<i32>(mesh.texture_size);
    let a = vec2<i32>(f0);
    let xa = ((a.x % n.x) + n.x) % n.x;
    let xb = ((a.x + 1) % n.x + n.x) % n.x;
    let ya = ((a.y % n.y) + n.y) % n.y;
    let yb = ((a.y + 1) % n.y + n.y) % n.y;
    let top = mix(textureLoad(kd_texture, vec2<i32>(xa, ya), 0).rgb,
                  textureLoad(kd_texture, vec2<i32>(xb, ya), 0).rgb, t.x);
    let bottom = mix(textureLoad(kd_texture, vec2<i32>(xa, yb), 0).rgb,
                     textureLoad(kd_texture, vec2<i32>(xb, yb), 0).rgb, t.x);
    return mesh.kd * mix(top, bottom, t.y);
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
    let n = two_sided_normal(in.normal, ng, v);
    let r = reflect(-v, n);
    return Surface(in.world, n, r, kd_at(in.uv));
}
