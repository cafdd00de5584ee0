//! CPU-only checks of the renderer's WGSL (no device needed): every struct shared with Rust
//! has the size and member offsets of its `#[repr(C)]` `Pod` twin by naga's layouter, every
//! bound struct is checked, and the constants the Rust side dispatches with are the shaders'.

mod common;

use common::check_layout;
use pemlight_gpu::render::regions::{
    GpuCell, GpuRegion, GLOSSY_MIRROR, GLOSSY_MOMENT, GLOSSY_NONE, GLOSSY_PHONG,
};
use pemlight_gpu::render::shade::{
    FrameUniforms, GpuLight, MeshUniforms, PassRange, SHADE_WGSL, SHADOW_MODE_AO,
    SHADOW_MODE_LIGHTS, SHADOW_MODE_NONE, SHADOW_MODE_PAPER, SHADOW_MODE_REGIONS,
};
use pemlight_gpu::render::shadow::{
    BlurBatch, BlurLight, ShadowView, BLUR_WG, BLUR_WGSL, MAX_BLUR_RADIUS, SHADOW_WGSL,
};

#[test]
fn shade_structs_match_their_rust_twins() {
    let module = common::validate("shade.wgsl", SHADE_WGSL);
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
            shadow_mode,
            image_size,
            diffuse_level,
            bleed,
            min_variance,
            depth_bias,
            shadow_map_size,
            env_face_size,
            visibility,
            _pad0,
            _pad1,
            _pad2,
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
            texture_size,
            has_texture,
            glossy_kind,
            glossy_scale,
            receives_shadows,
            _pad1,
            _pad2,
            horizon
        ]
    );
    let region = check_layout!(
        module,
        "GpuRegion",
        GpuRegion,
        [
            red, green, blue, cone, first_quad, quad_count, first_cell, cell_count, cell_u, cell_v,
            cell_u_end, cell_v_end, cell_grid, faces
        ]
    );
    let cell = check_layout!(module, "GpuCell", GpuCell, [red, green, blue, corners]);
    let range = check_layout!(
        module,
        "PassRange",
        PassRange,
        [first_light, light_count, _pad0, _pad1]
    );
    common::assert_bound_structs_checked(&module, &[frame, light, mesh, range, region, cell]);
}

/// The mode and glossy-kind codes the Rust side writes are the ones `shade.wgsl` tests for,
/// and the horizon table has the length the shader interpolates over.
#[test]
fn shade_codes_match_the_rust_side() {
    let module = common::validate("shade.wgsl", SHADE_WGSL);
    for (name, value) in [
        ("MODE_PAPER", SHADOW_MODE_PAPER),
        ("MODE_NONE", SHADOW_MODE_NONE),
        ("MODE_AO", SHADOW_MODE_AO),
        ("MODE_LIGHTS", SHADOW_MODE_LIGHTS),
        ("MODE_REGIONS", SHADOW_MODE_REGIONS),
        ("GLOSSY_NONE", GLOSSY_NONE),
        ("GLOSSY_PHONG", GLOSSY_PHONG),
        ("GLOSSY_MIRROR", GLOSSY_MIRROR),
        ("GLOSSY_MOMENT", GLOSSY_MOMENT),
        (
            "HORIZON_TABLE_LEN",
            pemlight_core::model::HORIZON_TABLE_LEN as u32,
        ),
    ] {
        assert_eq!(common::wgsl_u32_const(&module, name), value, "{name}");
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
    let drifted = SHADE_WGSL.replacen(
        "    diffuse_level: f32,\n    // Light-bleeding reduction of the VSM test, in [0, 1).\n    bleed: f32,",
        "    bleed: f32,\n    diffuse_level: f32,",
        1,
    );
    assert_ne!(drifted, SHADE_WGSL, "the replacement applies");
    let module = common::validate("drifted shade.wgsl", &drifted);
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
            shadow_mode,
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
    use pemlight_gpu::render::shadow::{blur_layout, depth_layout};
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
    check("shade.wgsl", SHADE_WGSL, &shading_layouts());
    check("shadow.wgsl", SHADOW_WGSL, &[depth_layout()]);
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
    let module = common::validate("shade.wgsl", SHADE_WGSL);
    assert!(common::check_bindings(&module, 0, layouts[0].entries(), true).is_ok());
    let moved = SHADE_WGSL.replacen("@group(0) @binding(1)", "@group(0) @binding(11)", 1);
    assert_ne!(moved, SHADE_WGSL, "the replacement applies");
    let module = common::validate("shade.wgsl", &moved);
    assert!(common::check_bindings(&module, 0, layouts[0].entries(), true).is_err());
    let writable = SHADE_WGSL.replacen("var<storage, read>", "var<storage, read_write>", 1);
    assert_ne!(writable, SHADE_WGSL, "the replacement applies");
    let module = naga::front::wgsl::parse_str(&writable).expect("still parses");
    assert!(common::check_bindings(&module, 0, layouts[0].entries(), true).is_err());
}
