//! A small object on a ground 1× and 20× its size (`scenes/ground-1x.toml`,
//! `scenes/ground-20x.toml`): each light's shadow map is fitted to the casters whose shadows
//! the camera sees, and a flat ground casts nothing onto the object above it, so a larger
//! ground must not change the object's shadows; both must match the CPU reference.
//!
//! Compared over the pixels that see the same surface in both scenes (the object and the
//! small ground), for every method that uses shadow maps.

use pemlight_core::env::load_environment;
use pemlight_core::image_io::{write_png_tonemapped, RgbImage};
use pemlight_core::median_cut::SplitMode;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{load_scene, Overrides, Scene};
use pemlight_core::tonemap::ToneMapper;
use pemlight_gpu::render::{Lighting, Renderer, RendererOptions};
use pemlight_gpu::PemFormat;
use pemlight_reference::{ReferenceSettings, Renderer as Reference};
use std::path::Path;

/// Image size: large enough that the knot's shadow on the ground spans hundreds of pixels.
const SIZE: (u32, u32) = (96, 72);
/// Regions (N) and shadow-map texels: the eval's headline N and its 128² maps.
const LIGHTS: usize = 64;
const MAP: u32 = 128;
/// Samples per pixel of the references: two seeds differ by 0.049 mean FLIP over the hit
/// mask (`PEMLIGHT_MEASURE_NOISE=1` prints it).
const SPP: u32 = 256;
/// Largest |y| of a ground pixel's position, metres (the ground lies at y = 0; the reference
/// writes positions in f32).
const GROUND_EPS: f32 = 1e-4;
/// Largest mean FLIP between the renders of the two scenes over the ground, where the
/// knot's shadow falls, in FLIP units. The maps of the lights above the ground are fitted
/// identically (`pemlight_core::shadow_fit` tests), so only rounding remains: measured
/// 0.0001–0.0014 on lavapipe, while a fit that counts the ground as a caster (as all
/// shadow maps were once fitted) gives 0.14–0.15. 0.005 is a tenth of the references' noise.
const SAME_FLIP: f64 = 0.005;
/// Largest mean FLIP of either render against its reference over the hit mask: the default
/// eval's error of regions64 and lights (hit mask, 1024-spp references) is 0.07–0.08 at
/// g = 0.9, and the 256-spp reference here adds about 0.035 (two seeds differ by 0.049).
/// Measured: regions 0.076 / 0.081, lights 0.058 / 0.063 (1× / 20×); with the ground
/// fitted as a caster the 20× scene gave 0.17 and 0.16.
const REFERENCE_FLIP: f64 = 0.10;
/// Largest difference between the two scenes' errors against their references, in FLIP
/// units. The knot itself is lit differently over the two grounds (light from below passes
/// the small ground's edge: the two references differ by 0.054 on the knot), which moves
/// the errors by 0.005–0.011; a ground fitted as a caster moved them by 0.03–0.10.
const REFERENCE_DELTA: f64 = 0.02;

fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn load(name: &str) -> Scene {
    let overrides = Overrides {
        size: Some(SIZE),
        face_size: Some(32),
        ..Overrides::default()
    };
    load_scene(&repo().join("scenes").join(name), &overrides)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .0
}

#[test]
fn a_larger_ground_leaves_the_shadows_alone() {
    let Some(ctx) = pemlight_gpu::testing::test_context() else {
        return;
    };
    let small = load("ground-1x.toml");
    let large = load("ground-20x.toml");
    assert_eq!(
        small.camera, large.camera,
        "the camera frames the knot alone"
    );
    let settings = pemlight_core::scene::settings::RenderSettings::default();
    let (cube, _) = load_environment(&small.env.source, &settings.env_options(&small)).unwrap();
    let lighting = Lighting::new(
        &ctx,
        cube.clone(),
        LIGHTS,
        SplitMode::Global,
        &settings.filter,
        PemFormat::Rgba16Float,
    )
    .unwrap();
    let reference = |scene: &Scene, seed: u64| {
        Reference::new(scene, &cube)
            .unwrap()
            .render(&ReferenceSettings {
                spp: SPP,
                seed,
                show_background: true,
                // At the pixel centres, as the renders below: the small ground's far edge
                // is anti-aliased against the sky in one scene and not in the other, which
                // is not what this test is about.
                pixel_filter: pemlight_reference::PixelFilter::Center,
                ..ReferenceSettings::default()
            })
            .unwrap()
    };
    let (ref_small, ref_large) = (reference(&small, 1), reference(&large, 1));
    // The pixels that see the object or the small ground, which the large ground contains;
    // of them, those on the ground (at y = 0, facing up), where the object's shadow falls.
    let hit: Vec<bool> = ref_small.aovs.hit.clone();
    assert!(hit.iter().zip(&ref_large.aovs.hit).all(|(s, l)| !s || *l));
    let ground: Vec<bool> = (0..hit.len())
        .map(|k| {
            let (p, n) = (
                ref_small.aovs.position.data[k],
                ref_small.aovs.normal.data[k],
            );
            hit[k] && p[1].abs() < GROUND_EPS && n[1] > 0.999
        })
        .collect();
    let object: Vec<bool> = hit.iter().zip(&ground).map(|(h, g)| *h && !g).collect();
    let count = |m: &[bool]| m.iter().filter(|&&b| b).count();
    assert!(
        count(&ground) > 1000 && count(&object) > 1000,
        "the masks select the scene"
    );
    // Mean FLIP of `b` against `a` over the mask. FLIP looks at neighbourhoods: outside the
    // mask `b` gets `a`'s pixels, so that only the masked pixels' differences count (the
    // small ground's far edge against the sky would otherwise weigh on every masked pixel
    // near it).
    let flip = |a: &RgbImage, b: &RgbImage, mask: &[bool]| {
        let mut b_on_a = b.clone();
        for (k, px) in b_on_a.data.iter_mut().enumerate() {
            if !mask[k] {
                *px = a.data[k];
            }
        }
        pemlight_reference::compare(a, &b_on_a, Some(mask), ToneMapper::PbrNeutral, 0.0)
            .unwrap()
            .flip
    };
    if std::env::var_os("PEMLIGHT_MEASURE_NOISE").is_some() {
        let other = reference(&small, 2);
        eprintln!(
            "reference noise: {:.4} FLIP",
            flip(&ref_small.image, &other.image, &hit)
        );
    }
    eprintln!(
        "references 1x vs 20x: object {:.4}, ground {:.4} FLIP",
        flip(&ref_small.image, &ref_large.image, &object),
        flip(&ref_small.image, &ref_large.image, &ground)
    );
    let mut results = Vec::new();
    for mode in [ShadowMode::Regions, ShadowMode::Paper, ShadowMode::Lights] {
        let options = RendererOptions {
            shadows: pemlight_core::scene::settings::ShadowSettings {
                mode,
                map_size: MAP,
                ..Default::default()
            },
            msaa: 1,
            ..RendererOptions::default()
        };
        let render = |scene: &Scene| {
            Renderer::new(&ctx, scene, &lighting, options)
                .unwrap()
                .render(&ctx)
                .unwrap()
                .image
        };
        let (a, b) = (render(&small), render(&large));
        // Pictures to look at when it fails.
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ground-size");
        std::fs::create_dir_all(&dir).unwrap();
        for (name, img) in [
            ("1x", &a),
            ("20x", &b),
            ("1x_reference", &ref_small.image),
            ("20x_reference", &ref_large.image),
        ] {
            let path = dir.join(format!("{mode:?}_{name}.png"));
            write_png_tonemapped(&path, img, ToneMapper::PbrNeutral, 0.0).unwrap();
        }
        let same = flip(&a, &b, &ground);
        let (ea, eb) = (
            flip(&ref_small.image, &a, &hit),
            flip(&ref_large.image, &b, &hit),
        );
        eprintln!(
            "{mode:?}: 1x vs 20x on the ground {same:.4}; against the reference 1x {ea:.4}, 20x {eb:.4}"
        );
        results.push((mode, same, ea, eb));
    }
    // Every mode is rendered (and its pictures written) before any check.
    for (mode, same, ea, eb) in results {
        let name = format!("{mode:?}");
        assert!(
            same <= SAME_FLIP,
            "{name}: the renders differ by {same:.4} FLIP"
        );
        if mode != ShadowMode::Paper {
            // The paper's pipeline keeps its known lighting error (README "Quality"); it
            // is held to the same-ground check and to the delta alone.
            assert!(
                ea <= REFERENCE_FLIP && eb <= REFERENCE_FLIP,
                "{name}: {ea:.4}, {eb:.4}"
            );
        }
        assert!(
            (eb - ea).abs() <= REFERENCE_DELTA,
            "{name}: the 20× ground changes the error from {ea:.4} to {eb:.4}"
        );
    }
}
