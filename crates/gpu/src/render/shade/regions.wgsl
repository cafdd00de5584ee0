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
    if (mesh.model == MODEL_GLTF) {
        return shade_gltf_regions(surface);
    }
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

// The radiance-weighted mean cosine of region i's part above the horizon, π ΣD / (ΣL̄ Ω a),
// or under unit radiance π D¹ / (Ω a) for a dark region, in [MIN_NL, 1] (twin:
// regions::pbr::region_cosine).
fn region_cosine(i: u32, t: UnitTerms) -> f32 {
    let reg = regions[i];
    let footprint = reg.solid.w * t.above;
    if (footprint <= 0.0) {
        return MIN_NL;
    }
    let power = (reg.red.w + reg.green.w + reg.blue.w) * footprint;
    var c = PI * t.unit / footprint;
    if (power > 0.0) {
        c = PI * (t.diffuse.x + t.diffuse.y + t.diffuse.z) / power;
    }
    return clamp(c, MIN_NL, 1.0);
}

// π F(v·h) q at a region: what its light D_i is weighted by in the wide specular lobe.
fn specular_weight(px: PbrPixel, f0: vec3<f32>, q: RegionWeights) -> vec3<f32> {
    return (f0 + (vec3<f32>(1.0) - f0) * q.schlick) * (q.specular * q.scaling * PI);
}

// The regions method for a glTF material (pemlight_core::regions::pbr, whose module docs
// give the terms; twin: regions::pbr::{PbrSums::add, PbrSums::finish, PbrTerms::occluded}):
// the diffuse lobe, the wide specular lobe and the sheen as quadratures over the regions
// (the diffuse lobe: each region's light weighted by its Fresnel weight, normalised by the
// same sum under unit radiance, times the lobe's tabulated albedo; the wide specular lobe and
// the sheen: each region's light π D_i weighted by the BRDF at its light direction, not
// normalised), the rest of the
// specular lobe as the split sum shared out by the PEMs, each region's share weighted by its
// visibility; the occlusion texture darkens only what the shadow maps do not; emission is
// added unshadowed.
fn shade_gltf_regions(surface: Surface) -> vec3<f32> {
    let px = pbr_pixel(surface.n, surface.v, surface.gltf, frame.n_lights);
    let n = surface.n;
    let r = surface.r;
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    let shadowed = frame.visibility == 1u;
    let shares = px.wide < 1.0;
    let level = small_lookup(ROW_SHARE_LEVEL, px.p.roughness);
    // Quadratures: Σ VIS q D, Σ q D, Σ q' D¹ of the diffuse lobe; π Σ VIS f D and π Σ f D of
    // the wide specular lobe (q) and the sheen (c).
    var d_seen = vec3<f32>(0.0);
    var d_all = vec3<f32>(0.0);
    var d_unit = 0.0;
    var q_seen = vec3<f32>(0.0);
    var q_all = vec3<f32>(0.0);
    var c_seen = vec3<f32>(0.0);
    var c_all = vec3<f32>(0.0);
    let f0 = f0_of(px.p);
    // Share sums of shared_glossy, with the visibilities and (seen_all) without.
    var seen = vec3<f32>(0.0);
    var visible = vec3<f32>(0.0);
    var seen_all = vec3<f32>(0.0);
    var total = vec3<f32>(0.0);
    var above_unit = vec3<f32>(0.0);
    var total_unit = vec3<f32>(0.0);
    for (var i = first; i < last; i++) {
        let t = region_terms_unit(i, n);
        var w = vec3<f32>(0.0);
        if (shares) {
            w = pem(r, i, level);
            let reg = regions[i];
            let unit = unit_share(w, vec3<f32>(reg.red.w, reg.green.w, reg.blue.w));
            total += w;
            above_unit += t.above * unit;
            total_unit += unit;
            seen_all += t.above * w;
        }
        let lit = t.unit > 0.0 || any(t.diffuse != vec3<f32>(0.0));
        if (lit || any(w != vec3<f32>(0.0))) {
            let vis = shadow(shadowed, i, surface.x);
            seen += vis * t.above * w;
            visible += vis * w;
            if (lit) {
                let q = region_weights(px, lights[i].direction, region_cosine(i, t));
                let qd = q.fresnel * q.scaling;
                d_seen += t.diffuse * (qd * vis);
                d_all += t.diffuse * qd;
                d_unit += q.fresnel * t.unit;
                if (q.specular > 0.0) {
                    let f = specular_weight(px, f0, q);
                    q_seen += t.diffuse * f * vis;
                    q_all += t.diffuse * f;
                }
                if (q.sheen > 0.0) {
                    let f = px.p.sheen_color * (q.sheen * PI);
                    c_seen += t.diffuse * f * vis;
                    c_all += t.diffuse * f;
                }
            }
        }
    }
    if (first != 0u || last != frame.n_lights) {
        // A pass of the paper's multi-pass mode covers some of the lights: the diffuse
        // quadrature's normaliser and the shares are over all N (the occlusion texture's min
        // is then taken per pass).
        d_unit = 0.0;
        total = vec3<f32>(0.0);
        above_unit = vec3<f32>(0.0);
        total_unit = vec3<f32>(0.0);
        for (var i = 0u; i < frame.n_lights; i++) {
            let t = region_terms_unit(i, n);
            if (t.unit > 0.0) {
                let q = region_weights(px, lights[i].direction, region_cosine(i, t));
                d_unit += q.fresnel * t.unit;
            }
            if (shares) {
                let w = pem(r, i, level);
                let reg = regions[i];
                let unit = unit_share(w, vec3<f32>(reg.red.w, reg.green.w, reg.blue.w));
                total += w;
                above_unit += t.above * unit;
                total_unit += unit;
            }
        }
    }
    let diffuse_colour = px.p.base_color * (1.0 - px.p.metallic) * px.diffuse_albedo;
    var diffuse = array<vec3<f32>, 2>(vec3<f32>(0.0), vec3<f32>(0.0));
    if (d_unit > 0.0) {
        diffuse = array<vec3<f32>, 2>(diffuse_colour * d_seen / d_unit,
                                      diffuse_colour * d_all / d_unit);
    }
    var shared_lobe = array<vec3<f32>, 2>(vec3<f32>(0.0), vec3<f32>(0.0));
    if (shares) {
        let u = ggx_lobe(r, px.p.roughness);
        shared_lobe = array<vec3<f32>, 2>(
            shared_glossy(u, 1.0, seen, visible, total, above_unit, total_unit)
                * px.sheen_view_scaling,
            shared_glossy(u, 1.0, seen_all, total, total, above_unit, total_unit)
                * px.sheen_view_scaling);
    }
    let spec_seen = mix(px.specular_albedo * shared_lobe[0], q_seen, px.wide);
    let spec_all = mix(px.specular_albedo * shared_lobe[1], q_all, px.wide);
    let ao = px.p.occlusion;
    return occluded(diffuse[0], diffuse[1], ao) + occluded(spec_seen, spec_all, ao)
        + occluded(c_seen, c_all, ao) + px.p.emissive;
}
