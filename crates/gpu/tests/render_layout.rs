//! CPU-only checks of the renderer's WGSL (no device needed): every struct shared with Rust
//! has the size and member offsets of its `#[repr(C)]` `Pod` twin by naga's layouter, every
//! bound struct is checked, and the constants the Rust side dispatches with are the shaders'.
//! The shading shader is checked in the module of every lighting method
//! (`render::shade::manifest`), as the renderer compiles it.

mod common;

use common::check_layout;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_gpu::render::material::{GpuTables, NORMAL_SLOT, SLOTS};
use pemlight_gpu::render::regions::{
    GpuCell, GpuRegion, GLOSSY_MIRROR, GLOSSY_MOMENT, GLOSSY_NONE, GLOSSY_PHONG,
};
use pemlight_gpu::render::shade::{
    shading_source, FrameUniforms, GpuLight, MeshUniforms, PassRange, MODEL_GLTF, MODEL_PHONG,
    SHADING_METHODS,
};
use pemlight_gpu::render::shadow::{
    BlurBatch, BlurLight, ShadowView, BLUR_WG, BLUR_WGSL, MAX_BLUR_RADIUS, SHADOW_WGSL,
};

/// The shading module of every lighting method, validated, with its name.
fn shading_modules() -> Vec<(String, naga::Module)> {
    SHADING_METHODS
        .iter()
        .map(|&method| {
            let name = format!("shading module ({method:?})");
            let module = common::validate(&name, &shading_source(method));
            (name, module)
        })
        .collect()
}

#[test]
fn shade_structs_match_their_rust_twins() {
    for (_, module) in shading_modules() {
        shade_structs_match(&module);
    }
}

fn shade_structs_match(module: &naga::Module) {
    let frame = check_layout!(
        module,
        "FrameUniforms",
        FrameUniforms,
        [
            clip_from_world,
            camera_origin,
            n_lights,
            camera_right,
            tan_half_fov,
            camera_up,
            aspect,
            camera_forward,
            visibility,
            image_size,
            diffuse_level,
            bleed,
            min_variance,
            depth_bias,
            shadow_map_size,
            env_face_size,
        ]
    );
    let light = check_layout!(
        module,
        "GpuLight",
        GpuLight,
        [
            light_from_world,
            direction,
            solid_angle,
            power,
            contact,
            depth_range,
            penumbra_slope,
            sigma_fine,
            sigma_wide,
            wide_tile,
            fine_tile
        ]
    );
    let mesh = check_layout!(
        module,
        "MeshUniforms",
        MeshUniforms,
        [
            kd,
            glossy_level,
            ks,
            phong_exponent,
            base_color,
            emissive,
            model,
            sheen_color,
            sheen_roughness,
            metallic,
            roughness,
            normal_scale,
            occlusion_strength,
            alpha_cutoff,
            glossy_kind,
            glossy_scale,
            receives_shadows,
            textures,
            horizon
        ]
    );
    let region = check_layout!(
        module,
        "GpuRegion",
        GpuRegion,
        [
            red, green, blue, cone, first_quad, quad_count, first_cell, cell_count, cell_u, cell_v,
            cell_u_end, cell_v_end, cell_grid, faces, solid
        ]
    );
    let cell = check_layout!(module, "GpuCell", GpuCell, [red, green, blue, corners]);
    let range = check_layout!(
        module,
        "PassRange",
        PassRange,
        [first_light, light_count, _pad0, _pad1]
    );
    let tables = check_layout!(
        module,
        "AlbedoTables",
        GpuTables,
        [
            specular_a,
            specular_b,
            sheen,
            diffuse_fresnel,
            share_level,
            paper_level,
            ggx_roughness,
            ggx_levels,
            _pad0,
            _pad1,
            _pad2
        ]
    );
    common::assert_bound_structs_checked(
        module,
        &[frame, light, mesh, range, region, cell, tables],
    );
}

/// The glossy-kind codes the Rust side writes are the ones the shading modules test for, and
/// the horizon table has the length the shader interpolates over.
#[test]
fn shade_codes_match_the_rust_side() {
    for (name, module) in shading_modules() {
        shade_codes_match(&name, &module);
    }
}

fn shade_codes_match(module_name: &str, module: &naga::Module) {
    for (name, value) in [
        ("GLOSSY_NONE", GLOSSY_NONE),
        ("GLOSSY_PHONG", GLOSSY_PHONG),
        ("GLOSSY_MIRROR", GLOSSY_MIRROR),
        ("GLOSSY_MOMENT", GLOSSY_MOMENT),
        (
            "HORIZON_TABLE_LEN",
            pemlight_core::model::HORIZON_TABLE_LEN as u32,
        ),
        ("MODEL_PHONG", MODEL_PHONG),
        ("MODEL_GLTF", MODEL_GLTF),
        ("SLOT_NORMAL", NORMAL_SLOT as u32),
        ("SLOT_SHEEN_ROUGHNESS", SLOTS.len() as u32 - 1),
        (
            "TABLE_SIZE",
            pemlight_core::model::tables::TABLE_SIZE as u32,
        ),
    ] {
        assert_eq!(
            common::wgsl_u32_const(module, name),
            value,
            "{module_name}: {name}"
        );
    }
    // The glTF lobes' constants are the CPU twin's.
    use pemlight_core::regions::pbr;
    for (name, value) in [
        ("DIELECTRIC_F0", pemlight_core::model::pbr::DIELECTRIC_F0),
        ("MIN_NL", pbr::MIN_NL),
        ("WIDE_START", pbr::WIDE_START),
        ("WIDE_END", pbr::WIDE_END),
        (
            "SHEEN_MIN_ALPHA",
            pemlight_core::model::sheen::MIN_ALPHA as f32,
        ),
    ] {
        assert_eq!(
            common::wgsl_f32_const(module, name),
            value,
            "{module_name}: {name}"
        );
    }
}

/// Every shading module has the entry points the pipelines name, with the stages they are
/// bound to.
#[test]
fn shading_modules_have_the_pipelines_entry_points() {
    for (name, module) in shading_modules() {
        for (entry, stage) in [
            ("vs_mesh", naga::ShaderStage::Vertex),
            ("fs_shade", naga::ShaderStage::Fragment),
            ("vs_background", naga::ShaderStage::Vertex),
            ("fs_background", naga::ShaderStage::Fragment),
            ("fs_mask", naga::ShaderStage::Fragment),
        ] {
            assert!(
                module
                    .entry_points
                    .iter()
                    .any(|e| e.name == entry && e.stage == stage),
                "{name}: no {stage:?} entry point {entry}"
            );
        }
    }
}

#[test]
fn shadow_structs_match_their_rust_twins() {
    let module = common::validate("shadow.wgsl", SHADOW_WGSL);
    let view = check_layout!(module, "ShadowView", ShadowView, [clip_from_world]);
    common::assert_bound_structs_checked(&module, &[view]);

    let module = common::validate("blur.wgsl", BLUR_WGSL);
    let batch = check_layout!(
        module,
        "BlurBatch",
        BlurBatch,
        [
            first,
            layers,
            size,
            packed_f16,
            out_row_words,
            level,
            _pad0,
            _pad1
        ]
    );
    let light = check_layout!(
        module,
        "BlurLight",
        BlurLight,
        [
            origin,
            source_layer,
            radius_x,
            radius_y,
            weights_x,
            weights_y,
            _pad
        ]
    );
    common::assert_bound_structs_checked(&module, &[batch, light]);
}

/// The blur's radius cap and workgroup are what the Rust side sizes kernels and dispatches
/// with (`MAX_BLUR_RADIUS`, `BLUR_WG`); its workgroup memory holds a segment plus the reach on
/// both sides.
#[test]
fn blur_constants_match_the_rust_side() {
    let module = common::validate("blur.wgsl", BLUR_WGSL);
    assert_eq!(
        common::wgsl_u32_const(&module, "MAX_RADIUS"),
        MAX_BLUR_RADIUS
    );
    let wg = common::wgsl_u32_const(&module, "WG");
    assert_eq!(wg, BLUR_WG, "the dispatch divides by BLUR_WG");
    assert_eq!(common::workgroup_size(&module, "blur_h"), [wg, 1, 1]);
    assert_eq!(common::workgroup_size(&module, "blur_v"), [1, wg, 1]);
    assert_eq!(
        common::workgroup_bytes(&module),
        (wg + 2 * MAX_BLUR_RADIUS) * 8,
        "one vec2<f32> per texel of a segment and its reach"
    );
}

/// The layout check is not vacuous for these structs: a swapped member is caught.
#[test]
fn a_drifted_member_is_caught() {
    let source = shading_source(ShadowMode::Regions);
    let drifted = source.replacen(
        "    diffuse_level: f32,\n    // Light-bleeding reduction of the VSM test, in [0, 1).\n    bleed: f32,",
        "    bleed: f32,\n    diffuse_level: f32,",
        1,
    );
    assert_ne!(drifted, source, "the replacement applies");
    let module = common::validate("drifted shading module", &drifted);
    let (size, members) = common::rust_layout!(
        FrameUniforms,
        [
            clip_from_world,
            camera_origin,
            n_lights,
            camera_right,
            tan_half_fov,
            camera_up,
            aspect,
            camera_forward,
            visibility,
            image_size,
            diffuse_level,
            bleed,
            min_variance,
            depth_bias,
            shadow_map_size,
            env_face_size,
        ]
    );
    assert!(common::compare_layout(&module, "FrameUniforms", size, &members).is_err());
}

/// Every bind-group layout the Rust side builds has the binding numbers and kinds of the
/// resources its shader declares (naga's reflection), and leaves none of them out; the two
/// PEM kernels share a module, so each covers part of its group 0 and together all of it.
#[test]
fn bind_group_layouts_match_the_shaders() {
    use pemlight_gpu::pem::{pem_layouts, shader_source, PemFormat, READBACK_WGSL};
    use pemlight_gpu::render::shade::shading_layouts;
    use pemlight_gpu::render::shadow::{blur_layout, depth_layout, shadow_mask_source};
    use pemlight_gpu::render::{tone_map_layout, TONEMAP_WGSL};
    use pemlight_gpu::skin::{skin_layout, SKIN_WGSL};
    use pemlight_gpu::smoke::{smoke_layout, SMOKE_WGSL};
    let check = |name: &str, source: &str, layouts: &[pemlight_gpu::plumbing::LayoutBuilder]| {
        let module = common::validate(name, source);
        for (group, layout) in layouts.iter().enumerate() {
            if let Err(e) = common::check_bindings(&module, group as u32, layout.entries(), true) {
                panic!("{name}: {e}");
            }
        }
    };
    for method in SHADING_METHODS {
        let name = format!("shading module ({method:?})");
        check(&name, &shading_source(method), &shading_layouts());
    }
    // The sparse lookup's part declares the two PEM buffers it reads, bindings 2 and 9 of
    // the shading pass's group 0, and nothing else.
    let lookup = common::validate("sparse_lookup.wgsl", pemlight_gpu::pem::SPARSE_LOOKUP_WGSL);
    let pages: Vec<_> = shading_layouts()[0]
        .entries()
        .iter()
        .filter(|e| [2, 9].contains(&e.binding))
        .copied()
        .collect();
    assert_eq!(pages.len(), 2);
    if let Err(e) = common::check_bindings(&lookup, 0, &pages, true) {
        panic!("sparse_lookup.wgsl: {e}");
    }
    check("shadow.wgsl", SHADOW_WGSL, &[depth_layout()]);
    // The masked depth pass reads the uniforms and the base-colour slot of the shading pass's
    // mesh group, and nothing else of it.
    let masked = common::validate("masked shadow module", &shadow_mask_source());
    if let Err(e) = common::check_bindings(&masked, 0, depth_layout().entries(), true) {
        panic!("masked shadow module: {e}");
    }
    let read: Vec<_> = shading_layouts()[1]
        .entries()
        .iter()
        .filter(|e| [0, 2, 3].contains(&e.binding))
        .copied()
        .collect();
    if let Err(e) = common::check_bindings(&masked, 1, &read, true) {
        panic!("masked shadow module: {e}");
    }
    check("blur.wgsl", BLUR_WGSL, &[blur_layout()]);
    check("tonemap.wgsl", TONEMAP_WGSL, &[tone_map_layout()]);
    check("skin.wgsl", SKIN_WGSL, &[skin_layout()]);
    check("smoke.wgsl", SMOKE_WGSL, &[smoke_layout()]);
    for format in [PemFormat::Rgba16Float, PemFormat::Rgba32Float] {
        let [level0, level, readback] = pem_layouts(format);
        check("readback.wgsl", READBACK_WGSL, &[readback]);
        let module = common::validate("pem.wgsl", &shader_source(format));
        let mut both = level0.entries().to_vec();
        both.extend_from_slice(level.entries());
        for (entries, all) in [
            (level0.entries(), false),
            (level.entries(), false),
            (&both, true),
        ] {
            if let Err(e) = common::check_bindings(&module, 0, entries, all) {
                panic!("pem.wgsl ({format:?}): {e}");
            }
        }
    }
}

/// The binding check is not vacuous: a moved binding and a read-only buffer made writable
/// are both caught.
#[test]
fn a_drifted_binding_is_caught() {
    use pemlight_gpu::render::shade::shading_layouts;
    let layouts = shading_layouts();
    let source = shading_source(ShadowMode::Regions);
    let module = common::validate("shading module", &source);
    assert!(common::check_bindings(&module, 0, layouts[0].entries(), true).is_ok());
    let moved = source.replacen("@group(0) @binding(1)", "@group(0) @binding(12)", 1);
    assert_ne!(moved, source, "the replacement applies");
    let module = common::validate("shading module", &moved);
    assert!(common::check_bindings(&module, 0, layouts[0].entries(), true).is_err());
    let writable = source.replacen("var<storage, read>", "var<storage, read_write>", 1);
    assert_ne!(writable, source, "the replacement applies");
    let module = naga::front::wgsl::parse_str(&writable).expect("still parses");
    assert!(common::check_bindings(&module, 0, layouts[0].entries(), true).is_err());
}
