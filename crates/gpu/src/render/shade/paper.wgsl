// Shading method "paper" (`--shadows paper`): the paper's pipeline exactly, Knuth et al. 2014,
// Eq. 5 — every region's PEM at the diffuse and the glossy level weighted by its variance
// shadow map, c = Σ_i VIS_i · PEM_i (pem_sum.wgsl); `--no-visibility` sets every VIS_i to 1.
// CPU twin: render::cpu_twin::shade_unshadowed (with every VIS_i = 1).

fn shade_pixel(surface: Surface) -> vec3<f32> {
    return pem_sum(surface, frame.visibility == 1u);
}
