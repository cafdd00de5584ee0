// Shading part "PEM sum": the per-pixel sum of Knuth et al. 2014, Eq. 5, with
// docs/design.md's two lobes,
//
//   c = kd · Σ_i VIS_i · PEM_i(n, λ(0)) / scale_i  +  ks · Σ_i VIS_i · PEM_i(r, λ(g)) / scale_i
//
// over lights first_light .. first_light + light_count (all N in the single-pass mode; twelve
// per pass, added by blending, in the paper's multi-pass mode). n is the interpolated vertex
// normal on the side of the triangle the viewer sees (two-sided surfaces, surface.wgsl),
// r = reflect(−v, n), λ(g) the calibrated MIP level of the PEM pyramid, scale_i the factor
// PEM i is stored multiplied by (pemlight_gpu::pem). VIS_i is the variance-shadow-map test
// (visibility.wgsl, render/shadow.rs). The lookup is pem_sample of pem/sparse_lookup.wgsl
// (the paper's Fig. 3). Read by the paper's method (paper.wgsl), its unshadowed and
// ambient-occlusion baselines (none.wgsl, ao.wgsl) and, for the PEM lookup alone, the
// regions method. CPU twin: render::cpu_twin::shade_unshadowed (the unshadowed sum; the
// lookup's is pemlight_core::pem::SparsePems::sample).
//
// A glTF material takes the same two lookups, the glossy one at the calibrated level of its
// GGX lobe (AlbedoTables::paper_level), each weighted by its lobe's tabulated albedo: the
// diffuse lobe's E_d(μ) and the sheen's E_s(μ) on the diffuse lookup about n, the specular
// lobe's F0·A + B on the glossy lookup about r, the base layer dimmed by the sheen's albedo
// scaling at the view (the specification's simplified form); the occlusion texture darkens
// what the shadow maps do not, and emission is added.

// PEM i at direction dir and MIP level `level`, undone from its storage scale.
fn pem(dir: vec3<f32>, i: u32, level: f32) -> vec3<f32> {
    return pem_sample(i, dir, level) / pem_scales[i];
}

// Eq. 5 over this pass's lights at `surface`, each PEM weighted by its light's visibility
// where `shadowed`, else by 1. A light's visibility is read only where one of its lookups is
// not zero (the result is the same; the shadow lookups are most of a light's cost).
fn pem_sum(surface: Surface, shadowed: bool) -> vec3<f32> {
    if (mesh.model == MODEL_GLTF) {
        return pem_sum_gltf(surface, shadowed);
    }
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    var diffuse = vec3<f32>(0.0);
    var glossy = vec3<f32>(0.0);
    for (var i = first; i < last; i++) {
        let d = pem(surface.n, i, frame.diffuse_level);
        let g = pem(surface.r, i, mesh.glossy_level);
        if (any(d != vec3<f32>(0.0)) || any(g != vec3<f32>(0.0))) {
            let vis = shadow(shadowed, i, surface.x);
            diffuse += vis * d;
            glossy += vis * g;
        }
    }
    return surface.kd * diffuse + mesh.ks * glossy;
}

fn pem_sum_gltf(surface: Surface, shadowed: bool) -> vec3<f32> {
    let px = pbr_pixel(surface.n, surface.v, surface.gltf, frame.n_lights);
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    let level = small_lookup(ROW_PAPER_LEVEL, px.p.roughness);
    var d_seen = vec3<f32>(0.0);
    var d_all = vec3<f32>(0.0);
    var g_seen = vec3<f32>(0.0);
    var g_all = vec3<f32>(0.0);
    for (var i = first; i < last; i++) {
        let d = pem(surface.n, i, frame.diffuse_level);
        let g = pem(surface.r, i, level);
        if (any(d != vec3<f32>(0.0)) || any(g != vec3<f32>(0.0))) {
            let vis = shadow(shadowed, i, surface.x);
            d_seen += vis * d;
            d_all += d;
            g_seen += vis * g;
            g_all += g;
        }
    }
    let base = px.sheen_view_scaling;
    let kd = px.p.base_color * (1.0 - px.p.metallic) * (px.diffuse_albedo * base);
    let ks = px.specular_albedo * base;
    let ksh = px.p.sheen_color * px.sheen_albedo;
    let ao = px.p.occlusion;
    return occluded(kd * d_seen, kd * d_all, ao) + occluded(ks * g_seen, ks * g_all, ao)
        + occluded(ksh * d_seen, ksh * d_all, ao) + px.p.emissive;
}
