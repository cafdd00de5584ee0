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

// PEM i at direction dir and MIP level `level`, undone from its storage scale.
fn pem(dir: vec3<f32>, i: u32, level: f32) -> vec3<f32> {
    return pem_sample(i, dir, level) / pem_scales[i];
}

// Eq. 5 over this pass's lights at `surface`, each PEM weighted by its light's visibility
// where `shadowed`, else by 1. A light's visibility is read only where one of its lookups is
// not zero (the result is the same; the shadow lookups are most of a light's cost).
fn pem_sum(surface: Surface, shadowed: bool) -> vec3<f32> {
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
