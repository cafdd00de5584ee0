//! `Renderer::set_materials`: changing the materials between frames gives exactly the frame of
//! a renderer built with the new materials (for the paper's PEM shading and for the
//! directional-light baseline, whose Phong exponent depends on g), and bad input is refused
//! without changing anything; every renderer (the GPU renderer when built and in
//! `set_materials`, the CPU reference) accepts exactly the materials of the shared rule
//! (`Material::validate`). Small on purpose (64×64, faces of 32, N = 6, 64² shadow maps);
//! each test prints why and passes without a device (unless `PEMLIGHT_REQUIRE_GPU=1`).

mod render_support;

use glam::Vec3;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{Material, Scene};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::{RenderError, Renderer};
use render_support::*;

/// Lights of the test lighting: few, so the test stays fast; the claim does not depend on N.
const LIGHTS: usize = 6;

/// The smallest mean difference (largest channel, linear radiance) between the frames of the
/// two materials below, so that a `set_materials` that changed nothing fails. The two differ
/// by 0.4 in kd and 0.6 in ks on a sphere that fills about a third of the image under an
/// environment of mean radiance ≈ 0.2, which moves the mean by well over 0.01.
const MIN_MATERIAL_EFFECT: f32 = 0.01;

/// A glossy-capable sphere over a matte ground with `sphere` as the sphere's material.
fn sphere_on_ground(sphere: Material) -> Scene {
    scene(
        vec![
            uv_sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 24, 36, sphere),
            quad(0.0, 0.0, 0.0, 3.0, ground()),
        ],
        camera(Vec3::new(2.5, 2.5, 4.0), Vec3::new(0.0, 0.7, 0.0), 45.0),
    )
}

fn ground() -> Material {
    material(0.5, 0.0, 0.0)
}

/// A matte sphere.
fn matte() -> Material {
    material(0.6, 0.0, 0.0)
}

/// A glossy sphere (g = 0.9, s = 10).
fn glossy() -> Material {
    material(0.2, 0.6, 0.9)
}

#[test]
fn new_materials_give_the_frame_of_a_renderer_built_with_them() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    for mode in [ShadowMode::Paper, ShadowMode::Lights] {
        let before = sphere_on_ground(matte());
        let after = sphere_on_ground(glossy());
        let mut swapped = Renderer::new(&ctx, &before, &lighting, options(mode)).unwrap();
        let first = swapped.render(&ctx).unwrap().image;
        swapped
            .set_materials(&ctx, &lighting, &[glossy(), ground()])
            .unwrap();
        let changed = swapped.render(&ctx).unwrap().image;
        let built = Renderer::new(&ctx, &after, &lighting, options(mode))
            .unwrap()
            .render(&ctx)
            .unwrap()
            .image;
        if changed != built {
            save(&format!("set_materials_{mode:?}_swapped"), &changed);
            save(&format!("set_materials_{mode:?}_built"), &built);
        }
        // The same passes on the same inputs: a deterministic device gives the same bits (as
        // `render_gpu.rs`'s determinism test asserts for two renderers).
        assert_eq!(
            changed, built,
            "{mode:?}: swapped materials vs built with them"
        );
        let effect = mean_abs_difference(&first, &changed);
        assert!(
            effect > MIN_MATERIAL_EFFECT,
            "{mode:?}: the new materials changed the frame by only {effect}"
        );
        // And back: the first frame again.
        swapped
            .set_materials(&ctx, &lighting, &[matte(), ground()])
            .unwrap();
        assert_eq!(swapped.render(&ctx).unwrap().image, first, "{mode:?}: back");
    }
}

#[test]
fn bad_materials_are_refused_and_change_nothing() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    let s = sphere_on_ground(glossy());
    let mut r = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Paper)).unwrap();
    let first = r.render(&ctx).unwrap().image;

    let e = r.set_materials(&ctx, &lighting, &[matte()]).unwrap_err();
    assert!(matches!(e, RenderError::Setting { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("materials 1") && msg.contains("2 meshes"),
        "{msg}"
    );

    // The second mesh is bad: the first must not have been changed either.
    let cases = [
        (material(0.5, 0.0, 1.5), "gloss 1.5"),
        (material(-0.1, 0.0, 0.0), "kd"),
        (material(0.5, f32::NAN, 0.0), "ks"),
    ];
    for (bad, needle) in cases {
        let e = r
            .set_materials(&ctx, &lighting, &[matte(), bad])
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, RenderError::Mesh { index: 1, .. }) && msg.contains(needle),
            "{needle}: {msg}"
        );
    }
    assert_eq!(
        r.render(&ctx).unwrap().image,
        first,
        "refused calls changed the frame"
    );
}

/// Materials at and beyond the edges of the rule, each with the answer derived from the rule
/// itself (kd and ks finite and ≥ 0 per channel, g ∈ [0, 1]), not from any renderer.
fn edge_materials() -> Vec<(&'static str, Material, bool)> {
    let rgb = |kd: Vec3, ks: Vec3, gloss: f32| Material::phong(kd, ks, gloss);
    vec![
        ("matte", material(0.5, 0.0, 0.0), true),
        ("black", material(0.0, 0.0, 0.0), true),
        ("mirror g = 1", material(0.2, 0.6, 1.0), true),
        ("kd above 1", material(2.0, 0.0, 0.0), true),
        ("negative zero kd", material(-0.0, 0.0, 0.0), true),
        ("negative kd", material(-0.1, 0.0, 0.0), false),
        (
            "one negative channel",
            rgb(Vec3::new(0.5, -1e-6, 0.5), Vec3::ZERO, 0.0),
            false,
        ),
        ("NaN ks", material(0.5, f32::NAN, 0.5), false),
        ("infinite ks", material(0.5, f32::INFINITY, 0.5), false),
        ("g above 1", material(0.5, 0.5, 1.5), false),
        ("negative g", material(0.5, 0.5, -0.01), false),
        ("NaN g", material(0.5, 0.5, f32::NAN), false),
    ]
}

#[test]
fn every_renderer_accepts_exactly_the_materials_of_the_rule() {
    let env = test_environment();
    for (what, m, valid) in edge_materials() {
        assert_eq!(
            m.validate().is_ok(),
            valid,
            "rule, {what}: {:?}",
            m.validate()
        );
        let s = sphere_on_ground(m);
        let cpu = pemlight_reference::Renderer::new(&s, &env).map(|_| ());
        assert_eq!(cpu.is_ok(), valid, "reference renderer, {what}: {cpu:?}");
    }
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, env.clone(), LIGHTS);
    let mut swapped = Renderer::new(
        &ctx,
        &sphere_on_ground(matte()),
        &lighting,
        options(ShadowMode::Regions),
    )
    .unwrap();
    for (what, m, valid) in edge_materials() {
        let built = Renderer::new(
            &ctx,
            &sphere_on_ground(m),
            &lighting,
            options(ShadowMode::Regions),
        )
        .map(|_| ());
        assert_eq!(built.is_ok(), valid, "Renderer::new, {what}: {built:?}");
        let set = swapped.set_materials(&ctx, &lighting, &[m, ground()]);
        assert_eq!(set.is_ok(), valid, "set_materials, {what}: {set:?}");
    }
}
