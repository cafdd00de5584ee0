// Shading method "ao" (`--shadows ao`): the baseline of Knuth et al. 2014, Fig. 6 — the
// unshadowed PEM sum (pem_sum.wgsl) times one occlusion factor per pixel, the mean of the N
// visibilities weighted by solid angle × max(0, n·l_i), which ignores where the light comes
// from; `--no-visibility` leaves the factor out. In the paper's multi-pass mode each pass
// computes the factor over all N lights. CPU twin of the sum: render::cpu_twin::shade_unshadowed
// (the factor is checked against the other methods' shadows by tests/render_gpu.rs).

fn shade_pixel(surface: Surface) -> vec3<f32> {
    var c = pem_sum(surface, false);
    if (frame.visibility == 1u) {
        // One occlusion factor from all N lights (not only this pass's).
        var lit = 0.0;
        var weight = 0.0;
        for (var i = 0u; i < frame.n_lights; i++) {
            let w = lights[i].solid_angle * max(dot(surface.n, lights[i].direction), 0.0);
            if (w > 0.0) {
                lit += w * visibility(i, surface.x);
                weight += w;
            }
        }
        if (weight > 0.0) {
            // A glTF material's emission is not occluded.
            var emitted = vec3<f32>(0.0);
            if (mesh.model == MODEL_GLTF) {
                emitted = surface.gltf.emissive;
            }
            c = (c - emitted) * (lit / weight) + emitted;
        }
    }
    return c;
}
