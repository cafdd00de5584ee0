// Shading part "main": the fragment entry point of the shading pass, last in every method's
// module (render::shade::manifest). It gathers the surface (surface.wgsl) and hands it to
// `shade_pixel`, which exactly one part of the module defines — the method's own (paper.wgsl,
// none.wgsl, ao.wgsl, lights.wgsl or regions.wgsl) — so the method is chosen when the module
// is assembled, not per pixel.

@fragment
fn fs_shade(in: VsOut) -> @location(0) vec4<f32> {
    return vec4<f32>(shade_pixel(surface_at(in)), 1.0);
}
