//! Bad input to the renderer, on a device: N beyond the device's limits (the limit and the
//! largest N that fits named), a zero-size image, a shadow map beyond the device, an empty
//! scene, and misuse of `update_mesh`. (The limit logic itself is also tested as pure
//! functions in `render::shadow` and `render`.)

mod render_support;

use glam::Vec3;
use pemlight_core::scene::settings::{ShadowMode, ShadowSettings};
use pemlight_core::{CubeMap, Rgb};
use pemlight_gpu::pem::max_lights;
use pemlight_gpu::render::fixtures::uv_sphere;
use pemlight_gpu::render::{Lighting, RenderError, Renderer, RendererOptions, ShadowStrategy};
use pemlight_gpu::PemFormat;
use render_support::*;

/// Neither the sparse PEMs nor the shadow atlas put a limit on N from texture array layers:
/// one PEM more than a dense cube array of 6·N layers could hold builds and renders, and so
/// do more lights than the device has layers, their shadow maps sharing a few atlas pages.
/// Only the per-layer depth strategy (one depth layer per light) refuses them, naming the
/// limit.
#[test]
fn neither_pems_nor_shadow_maps_put_a_layer_limit_on_n() {
    let Some(ctx) = ctx() else { return };
    let limits = ctx.device.limits();
    // Faces with enough texels for one region each at the largest N below.
    const BIG_FACE: usize = 32;
    let dense_max = max_lights(&limits, BIG_FACE, PemFormat::Rgba16Float);
    let build = |n: usize| {
        Lighting::new(
            &ctx,
            CubeMap::filled(BIG_FACE, Rgb::ONE),
            n,
            pemlight_core::median_cut::SplitMode::Global,
            &pemlight_core::pem::FilterKind::SqrtCos,
            PemFormat::Rgba16Float,
        )
    };
    let lighting = build(dense_max + 1).expect("sparse PEMs beyond the dense layer limit");
    assert_eq!(lighting.pems.n_regions(), dense_max + 1);
    let layers = limits.max_texture_array_layers as usize;
    if 6 * BIG_FACE * BIG_FACE <= layers {
        return;
    }
    let n = layers + 1;
    let lighting = build(n).expect("sparse PEMs beyond the layer count");
    let options = |strategy| RendererOptions {
        shadows: ShadowSettings {
            mode: ShadowMode::Regions,
            map_size: 16,
            ..ShadowSettings::default()
        },
        strategy,
        msaa: 1,
        ..RendererOptions::default()
    };
    let scene = sphere_scene(8, 8);
    let mut renderer = Renderer::new(&ctx, &scene, &lighting, options(ShadowStrategy::Atlas))
        .expect("the atlas holds more lights than the device has layers");
    renderer.render(&ctx).expect("and renders them");
    let plan = *renderer.shadow_maps().unwrap().plan();
    assert!(
        (plan.moments.pages as usize) < layers && (plan.depth_pages as usize) < layers,
        "{plan:?}"
    );
    let err =
        Renderer::new(&ctx, &scene, &lighting, options(ShadowStrategy::PerLayer)).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&format!("--lights {n}")), "{msg}");
    assert!(msg.contains("per-layer"), "{msg}");
    assert!(msg.contains("max_texture_array_layers"), "{msg}");
}

fn small_lighting(ctx: &pemlight_gpu::GpuContext) -> Lighting {
    lighting(ctx, CubeMap::filled(FACE, Rgb::ONE), 6)
}

fn sphere_scene(width: u32, height: u32) -> pemlight_core::scene::Scene {
    let mut cam = camera(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 40.0);
    cam.width = width;
    cam.height = height;
    scene(
        vec![uv_sphere(Vec3::ZERO, 1.0, 8, 12, material(0.5, 0.0, 0.0))],
        cam,
    )
}

#[test]
fn zero_size_image_names_the_size_flag() {
    let Some(ctx) = ctx() else { return };
    let lighting = small_lighting(&ctx);
    let err = Renderer::new(
        &ctx,
        &sphere_scene(0, 10),
        &lighting,
        options(ShadowMode::Paper),
    )
    .unwrap_err();
    assert!(matches!(err, RenderError::ImageSize { .. }), "{err:?}");
    assert!(err.to_string().contains("--size 0x10"), "{err}");
    let max = ctx.device.limits().max_texture_dimension_2d;
    let err = Renderer::new(
        &ctx,
        &sphere_scene(max + 1, 4),
        &lighting,
        options(ShadowMode::None),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("max_texture_dimension_2d"),
        "{err}"
    );
}

#[test]
fn shadow_map_beyond_the_device_names_its_flag() {
    let Some(ctx) = ctx() else { return };
    let lighting = small_lighting(&ctx);
    let max = ctx.device.limits().max_texture_dimension_2d;
    for size in [0, max + 1] {
        let o = RendererOptions {
            shadows: ShadowSettings {
                map_size: size,
                ..options(ShadowMode::Paper).shadows
            },
            ..options(ShadowMode::Paper)
        };
        let err = Renderer::new(&ctx, &sphere_scene(8, 8), &lighting, o).unwrap_err();
        assert!(
            err.to_string().contains(&format!("--shadow-map {size}")),
            "{err}"
        );
    }
}

#[test]
fn empty_scene_is_refused() {
    let Some(ctx) = ctx() else { return };
    let lighting = small_lighting(&ctx);
    let mut s = sphere_scene(8, 8);
    s.meshes[0].indices.clear();
    let err = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Paper)).unwrap_err();
    assert!(
        matches!(err, RenderError::EmptyScene { meshes: 1 }),
        "{err:?}"
    );
}

#[test]
fn update_mesh_refuses_what_does_not_fit_the_mesh() {
    let Some(ctx) = ctx() else { return };
    let lighting = small_lighting(&ctx);
    let s = sphere_scene(8, 8);
    let mut r = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Paper)).unwrap();
    let m = &s.meshes[0];
    let err = r.update_mesh(1, &m.positions, &m.normals).unwrap_err();
    assert!(
        matches!(
            err,
            RenderError::NoSuchMesh {
                index: 1,
                meshes: 1
            }
        ),
        "{err:?}"
    );
    let err = r
        .update_mesh(0, &m.positions[1..], &m.normals[1..])
        .unwrap_err();
    assert!(
        err.to_string().contains("the topology must stay the same"),
        "{err}"
    );
    let mut bad = m.positions.clone();
    bad[3] = Vec3::new(f32::NAN, 0.0, 0.0);
    let err = r.update_mesh(0, &bad, &m.normals).unwrap_err();
    assert!(err.to_string().contains("position 3"), "{err}");
    // A valid update still works afterwards.
    r.update_mesh(0, &m.positions, &m.normals).unwrap();
    r.render(&ctx).unwrap();
}
