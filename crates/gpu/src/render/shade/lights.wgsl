// Shading method "lights" (`--shadows lights`): the many-lights baseline, no PEMs — the N
// region lights as directional lights of their region's power Φ_i, each with its variance
// shadow map (visibility.wgsl; `--no-visibility` sets every VIS_i to 1):
//
//   c = Σ_i VIS_i Φ_i (kd (n·l_i)⁺/π + ks (s+1)/(2π) (r·l_i)⁺^s)
//
// with docs/design.md's normalised Phong lobe K_s, s = 1/(1 − g) (Knuth et al. 2014, Eq. 3)
// capped at render::shade::MAX_PHONG_EXPONENT. No CPU twin of its own: tests/render_gpu.rs
// checks it against kd Φ (n·l)/π worked out by hand.

fn shade_pixel(surface: Surface) -> vec3<f32> {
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
