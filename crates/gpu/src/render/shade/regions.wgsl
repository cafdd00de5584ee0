// Shading method "regions" (`--shadows regions`, the default; render/regions.rs,
// pemlight_core::regions; docs/design.md "The shading model"): each region's light computed
// exactly where it can be, weighted by its variance shadow map,
//
//   c = kd · Σ_i VIS_i · D_i(n)  +  ks · H_s(n·r) · U_s(r) · Σ_i VIS_i w_i / Σ_i w_i
//
// with D_i(n) = (1/π) ∫_{R_i} L (n·ω)⁺ dω from the region's vector irradiance (exact for a
// region above the horizon, `region_terms`), U_s the environment prefiltered with the
// material's Phong lobe (the mesh's glossy cube; the environment texel along r for a mirror),
// H_s the lobe's fraction above the horizon (the mesh's table) and w_i = PEM_i(r, λ(g)) each
// region's share of the lobe (the paper's Fig. 3 lookup, pem_sum.wgsl); each share is clipped
// by the region's part above the horizon, a_i, and renormalised by what the clipped shares
// would be under constant radiance (`shared_glossy`, pemlight_core::regions::glossy). A
// region's straddling diffuse term is summed over its cells (`straddling_diffuse`). The
// widest lobes (s ≤ 1.5, GLOSSY_MOMENT) take the glossy term from the regions' moments
// instead, ks · Σ_i VIS_i G_i (`moment_glossy`, exact at s = 1). The terms are in
// region_terms.wgsl; `--no-visibility` sets every VIS_i to 1. Its shadows harden at contact
// (visibility.wgsl). CPU twin: render::cpu_twin::shade_regions_unshadowed.

fn shade_pixel(surface: Surface) -> vec3<f32> {
    let n = surface.n;
    let r = surface.r;
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    let shadowed = frame.visibility == 1u;
    let shares = mesh.glossy_kind != GLOSSY_NONE && mesh.glossy_kind != GLOSSY_MOMENT;

    var diffuse = vec3<f32>(0.0);
    var glossy = vec3<f32>(0.0);
    // Share sums of shared_glossy.
    var seen = vec3<f32>(0.0);
    var visible = vec3<f32>(0.0);
    var total = vec3<f32>(0.0);
    var above_unit = vec3<f32>(0.0);
    var total_unit = vec3<f32>(0.0);
    // Light i's terms first, then its visibility, and that only where it multiplies a term
    // that is not zero (the result is the same; the shadow lookups are most of a light's
    // cost).
    for (var i = first; i < last; i++) {
        let t = region_terms(i, n, shares);
        var g = vec3<f32>(0.0);
        var w = vec3<f32>(0.0);
        if (mesh.glossy_kind == GLOSSY_MOMENT) {
            g = moment_glossy(i, n, r);
        } else if (shares) {
            w = pem(r, i, mesh.glossy_level);
            let reg = regions[i];
            let unit = unit_share(w, vec3<f32>(reg.red.w, reg.green.w, reg.blue.w));
            total += w;
            above_unit += t.w * unit;
            total_unit += unit;
        }
        if (any(t.xyz != vec3<f32>(0.0)) || any(g != vec3<f32>(0.0))
            || any(w != vec3<f32>(0.0))) {
            let vis = shadow(shadowed, i, surface.x);
            diffuse += vis * t.xyz;
            glossy += vis * g;
            seen += vis * t.w * w;
            visible += vis * w;
        }
    }
    if (shares) {
        // A pass of the paper's multi-pass mode covers some of the lights: its share is of
        // the lobe over all N.
        if (first != 0u || last != frame.n_lights) {
            total = vec3<f32>(0.0);
            above_unit = vec3<f32>(0.0);
            total_unit = vec3<f32>(0.0);
            for (var i = 0u; i < frame.n_lights; i++) {
                let w = pem(r, i, mesh.glossy_level);
                let reg = regions[i];
                let unit = unit_share(w, vec3<f32>(reg.red.w, reg.green.w, reg.blue.w));
                total += w;
                above_unit += region_terms(i, n, true).w * unit;
                total_unit += unit;
            }
        }
        var horizon = 1.0;
        if (mesh.glossy_kind == GLOSSY_PHONG) {
            horizon = horizon_fraction(dot(n, r));
        }
        glossy = shared_glossy(unshadowed_lobe(r), horizon, seen, visible, total, above_unit,
                               total_unit);
    }
    return surface.kd * diffuse + mesh.ks * glossy;
}
