// Shading method "lights" (`--shadows lights`): the many-lights baseline, no PEMs — the N
// region lights as directional lights of their region's power Φ_i, each with its variance
// shadow map (visibility.wgsl; `--no-visibility` sets every VIS_i to 1):
//
//   c = Σ_i VIS_i Φ_i (kd (n·l_i)⁺/π + ks (s+1)/(2π) (r·l_i)⁺^s)
//
// with docs/design.md's normalised Phong lobe K_s, s = 1/(1 − g) (Knuth et al. 2014, Eq. 3)
// capped at render::shade::MAX_PHONG_EXPONENT; a glTF material's BRDF is evaluated at each
// light in full (gltf_brdf_cos, material.wgsl), its occlusion texture darkening what the
// shadow maps do not and its emission added. No CPU twin of its own: tests/render_gpu.rs
// checks it against kd Φ (n·l)/π worked out by hand.

fn shade_pixel(surface: Surface) -> vec3<f32> {
    if (mesh.model == MODEL_GLTF) {
        return shade_gltf_lights(surface);
    }
    let n = surface.n;
    let r = surface.r;
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    let shadowed = frame.visibility == 1u;
    var diffuse = vec3<f32>(0.0);
    var glossy = vec3<f32>(0.0);
    // A light's visibility is read only where one of its terms is not zero (the result is
    // the same; the shadow lookups are most of a light's cost).
    for (var i = first; i < last; i++) {
        let l = lights[i].direction;
        let s = mesh.phong_exponent;
        let d = max(dot(n, l), 0.0) / PI;
        let g = (s + 1.0) / (2.0 * PI) * pow(max(dot(r, l), 0.0), s);
        if (d > 0.0 || g > 0.0) {
            let phi = lights[i].power * shadow(shadowed, i, surface.x);
            diffuse += phi * d;
            glossy += phi * g;
        }
    }
    return surface.kd * diffuse + mesh.ks * glossy;
}

fn shade_gltf_lights(surface: Surface) -> vec3<f32> {
    let px = pbr_pixel(surface.n, surface.v, surface.gltf, frame.n_lights);
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    let shadowed = frame.visibility == 1u;
    var seen = GltfLobes(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    var all = seen;
    for (var i = first; i < last; i++) {
        let f = gltf_brdf_cos(px, lights[i].direction);
        if (any(f.diffuse != vec3<f32>(0.0)) || any(f.specular != vec3<f32>(0.0))
            || any(f.sheen != vec3<f32>(0.0))) {
            let phi = lights[i].power;
            let vis = shadow(shadowed, i, surface.x);
            all.diffuse += phi * f.diffuse;
            all.specular += phi * f.specular;
            all.sheen += phi * f.sheen;
            seen.diffuse += vis * phi * f.diffuse;
            seen.specular += vis * phi * f.specular;
            seen.sheen += vis * phi * f.sheen;
        }
    }
    let ao = px.p.occlusion;
    return occluded(seen.diffuse, all.diffuse, ao) + occluded(seen.specular, all.specular, ao)
        + occluded(seen.sheen, all.sheen, ao) + px.p.emissive;
}
