//! The shading shader's parts, and which of them make up each lighting method's module.
//!
//! The shading pass's WGSL is a set of files beside this one (`render/shade/*.wgsl`) and the
//! sparse PEM lookup (`pem/sparse_lookup.wgsl`). A renderer compiles one module, that of its
//! own method ([`ShadowMode`], `--shadows`): the [`COMMON_PARTS`], then the method's parts
//! ([`method_parts`]), then [`MAIN_PART`] ([`shading_source`]). Each method's own part
//! defines `fn shade_pixel(surface: Surface) -> vec3<f32>`, which the main part's fragment
//! entry point `fs_shade` calls, so no shader branches on the method per pixel. What stays a
//! uniform is what may change without rebuilding the renderer or differs per mesh: the
//! light range of a pass (the paper's multi-pass mode), `--no-visibility`, a mesh's
//! `receives_shadows` and the regions method's glossy kind.
//!
//! | part | holds | CPU twin |
//! |---|---|---|
//! | `mesh_uniforms.wgsl` | the struct of a mesh's uniforms (also in the masked shadow pass's module) | [`crate::render::shade::MeshUniforms`] |
//! | `bindings.wgsl` | constants, the structs shared with Rust, the bind groups (all but the PEM pages) | the `#[repr(C)]` structs of [`crate::render::shade`] and [`crate::render::regions`] |
//! | `pem/sparse_lookup.wgsl` | the sparse PEM lookup `pem_sample` (Knuth et al. 2014, Fig. 3) and its two bindings, `pem_cube_face` | [`pemlight_core::pem::SparsePems::sample`] |
//! | `vertex_background.wgsl` | `vs_mesh`, the environment behind the scene (`vs_background`, `fs_background`, `environment_texel`) | [`pemlight_core::scene::Camera::ray`], [`pemlight_core::CubeMap::texel_at`] |
//! | `material.wgsl` | glTF materials: the texture slots and their transforms, the material at a pixel, the normal texture, the GGX and Charlie lobes, the albedo tables, the GGX ladder, the regions' lobe weights | [`pemlight_core::scene::surface`], [`pemlight_core::scene::texture::TextureRef::sample`], [`pemlight_core::model`], [`pemlight_core::regions::ggx::GgxCube::sample`], [`pemlight_core::regions::pbr`] |
//! | `surface.wgsl` | the `Surface` a method shades: two-sided normal bent by the normal texture, mirror direction, the material there; the masked pre-pass's alpha test `fs_mask` | `render::cpu_twin::shading_frame`, [`pemlight_core::scene::surface::material_at`] |
//! | `visibility.wgsl` | the VSM test: moments, Chebyshev, blocker depth, contact hardening | [`pemlight_core::vsm`] |
//! | `pem_sum.wgsl` | the paper's Eq. 5, `Σ VIS_i · PEM_i` | `render::cpu_twin::shade_unshadowed` |
//! | `region_terms.wgsl` | the regions' geometry and terms: `region_terms`, clipping, cells, `moment_glossy`, `shared_glossy`, the horizon table | [`pemlight_core::regions`] |
//! | `paper.wgsl`, `none.wgsl`, `ao.wgsl`, `lights.wgsl`, `regions.wgsl` | one lighting method each: its `shade_pixel` | named in each file |
//! | `main.wgsl` | `fs_shade` | — |
//!
//! # Adding a part or a method
//!
//! A part shared by every method is one line in [`COMMON_PARTS`]; a part of some methods is
//! one `const` and its name in their rows of [`method_parts`]; a method is one row there
//! (and its place in [`SHADING_METHODS`]). WGSL resolves names across the whole module
//! whatever the order, so the order is for readers and naga's line numbers only. The tests
//! check every assembled module (naga validation, struct layouts, bind groups) and fail on a
//! file in `render/shade/` that no method's module holds (`tests/wgsl_valid.rs`,
//! `tests/render_layout.rs`).
//!
//! # Why a manifest, not `override` constants
//!
//! One module specialised by an `override` method code would keep the five methods' loops in
//! one fragment shader behind branches on a constant, every method's code in every module
//! and one file to read for all of them; with a manifest each method is a file of its own
//! that names only what it calls, and what a module holds is this table. Overrides are left
//! for what is a number rather than a choice of code.

use pemlight_core::scene::settings::ShadowMode;

/// One WGSL file of the shading shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShaderPart {
    /// The file, relative to `crates/gpu/src` (as the tests and the assembled source name it).
    pub path: &'static str,
    /// Its text.
    pub source: &'static str,
}

/// The part in file `$file` of this folder.
macro_rules! part {
    ($file:literal) => {
        ShaderPart {
            path: concat!("render/shade/", $file),
            source: include_str!($file),
        }
    };
}

/// The parts every method's module starts with, in order.
pub const COMMON_PARTS: &[ShaderPart] = &[
    MESH_UNIFORMS,
    part!("bindings.wgsl"),
    // Declares bindings 2 and 9 of group 0, the PEM texels and pages, beside the lookup that
    // reads them; the background reads its `pem_cube_face` in every method.
    ShaderPart {
        path: "pem/sparse_lookup.wgsl",
        source: crate::pem::SPARSE_LOOKUP_WGSL,
    },
    part!("vertex_background.wgsl"),
    part!("material.wgsl"),
    part!("surface.wgsl"),
    part!("visibility.wgsl"),
];

/// The struct of a mesh's uniforms, shared with the masked shadow pass
/// (`render/shadow_mask.wgsl`).
pub const MESH_UNIFORMS: ShaderPart = part!("mesh_uniforms.wgsl");

/// The part every method's module ends with: the fragment entry point `fs_shade`.
pub const MAIN_PART: ShaderPart = part!("main.wgsl");

/// The paper's PEM sum (Eq. 5) and the scaled PEM lookup `pem`.
const PEM_SUM: ShaderPart = part!("pem_sum.wgsl");
/// The regions' geometry and terms.
const REGION_TERMS: ShaderPart = part!("region_terms.wgsl");

/// Every lighting method, in the order of `--shadows`'s documentation (the default first).
pub const SHADING_METHODS: [ShadowMode; 5] = [
    ShadowMode::Regions,
    ShadowMode::Paper,
    ShadowMode::None,
    ShadowMode::Ao,
    ShadowMode::Lights,
];

/// The parts of `method`'s module between [`COMMON_PARTS`] and [`MAIN_PART`]: those it shares
/// with other methods, then its own, which defines `shade_pixel`.
pub fn method_parts(method: ShadowMode) -> &'static [ShaderPart] {
    match method {
        ShadowMode::Regions => &[PEM_SUM, REGION_TERMS, part!("regions.wgsl")],
        ShadowMode::Paper => &[PEM_SUM, part!("paper.wgsl")],
        ShadowMode::None => &[PEM_SUM, part!("none.wgsl")],
        ShadowMode::Ao => &[PEM_SUM, part!("ao.wgsl")],
        ShadowMode::Lights => &[part!("lights.wgsl")],
    }
}

/// Every part of `method`'s module, in order.
pub fn shading_parts(method: ShadowMode) -> Vec<ShaderPart> {
    COMMON_PARTS
        .iter()
        .chain(method_parts(method))
        .chain(std::iter::once(&MAIN_PART))
        .copied()
        .collect()
}

/// The WGSL of `method`'s shading module: its parts in order, each after a comment line
/// naming its file (so that a capture or a naga report can be traced to the part).
pub fn shading_source(method: ShadowMode) -> String {
    let mut source = String::new();
    for part in shading_parts(method) {
        source.push_str("// ---- ");
        source.push_str(part.path);
        source.push_str(" ----\n");
        source.push_str(part.source);
        if !part.source.ends_with('\n') {
            source.push('\n');
        }
    }
    source
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each module holds its parts once each, and exactly one of them defines `shade_pixel`.
    #[test]
    fn every_module_has_one_method() {
        for method in SHADING_METHODS {
            let parts = shading_parts(method);
            for (k, part) in parts.iter().enumerate() {
                assert!(
                    !parts[..k].contains(part),
                    "{method:?}: {} twice",
                    part.path
                );
            }
            let defining: Vec<&str> = parts
                .iter()
                .filter(|p| p.source.contains("\nfn shade_pixel("))
                .map(|p| p.path)
                .collect();
            assert_eq!(defining.len(), 1, "{method:?}: {defining:?}");
            assert_eq!(
                Some(&defining[0]),
                method_parts(method).last().map(|p| &p.path),
                "{method:?}: its own part comes last"
            );
        }
    }
}
