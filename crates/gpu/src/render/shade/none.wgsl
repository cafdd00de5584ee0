// Shading method "none" (`--shadows none`): the PEM sum with VIS_i = 1 (pem_sum.wgsl), i.e.
// prefiltered environment lighting without occlusion. CPU twin:
// render::cpu_twin::shade_unshadowed.

fn shade_pixel(surface: Surface) -> vec3<f32> {
    return pem_sum(surface, false);
}
