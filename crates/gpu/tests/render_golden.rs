//! Golden images of the real-time renderer: small linear EXRs under `tests/golden/`, each
//! with its tolerance as data beside it (`NAME.json`), compared pixel by pixel. A failing
//! comparison writes the actual image and the difference image (EXR and PNG) and names them.
//!
//! Regenerate (after a deliberate change, looking at the new PNGs first):
//!
//! ```text
//! PEMLIGHT_REGENERATE_GOLDEN=1 cargo test -p pemlight-gpu --test render_golden
//! ```
//!
//! The goldens were made on lavapipe; another device filters with other rounding, which the
//! tolerances allow for.

mod render_support;

use glam::Vec3;
use pemlight_core::image_io::RgbImage;
use pemlight_core::scene::settings::{RenderMode, ShadowMode};
use pemlight_core::Rgb;
use pemlight_gpu::render::fixtures::{axis_box, quad, uv_sphere};
use pemlight_gpu::render::{Renderer, RendererOptions};
use render_support::*;
use std::path::{Path, PathBuf};

/// Set to regenerate the goldens instead of comparing.
const REGENERATE_ENV: &str = "PEMLIGHT_REGENERATE_GOLDEN";

/// The tolerance file of a golden (`NAME.json`): a pixel fails when its largest channel
/// differs by more than `rel_tol · |golden| + abs_tol`; the test fails when more than
/// `max_fail_fraction` of the pixels fail.
#[derive(Debug)]
struct Tolerance {
    rel_tol: f32,
    abs_tol: f32,
    max_fail_fraction: f32,
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn read_tolerance(path: &Path) -> Tolerance {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let v: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let get = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{}: no number {k}", path.display())) as f32
    };
    Tolerance {
        rel_tol: get("rel_tol"),
        abs_tol: get("abs_tol"),
        max_fail_fraction: get("max_fail_fraction"),
    }
}

fn read_exr(path: &Path) -> RgbImage {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| RgbImage::filled(res.width(), res.height(), Rgb::ZERO),
        |img: &mut RgbImage, p, (r, g, b, _a): (f32, f32, f32, f32)| {
            *img.get_mut(p.x(), p.y()) = Rgb::new(r, g, b)
        },
    )
    .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    image.layer_data.channel_data.pixels
}

/// Compares `actual` with the golden `name` (or writes it when regenerating).
fn check_golden(name: &str, actual: &RgbImage) {
    let dir = golden_dir();
    let golden_path = dir.join(format!("{name}.exr"));
    if std::env::var_os(REGENERATE_ENV).is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        pemlight_core::image_io::write_exr(&golden_path, actual).unwrap();
        pemlight_core::image_io::write_png_tonemapped(
            &dir.join(format!("{name}.png")),
            actual,
            Default::default(),
            0.0,
        )
        .unwrap();
        eprintln!("regenerated {}", golden_path.display());
        return;
    }
    let tol = read_tolerance(&dir.join(format!("{name}.json")));
    let golden = read_exr(&golden_path);
    assert_eq!(
        (golden.width, golden.height),
        (actual.width, actual.height),
        "{name}: size"
    );
    let failed = golden
        .data
        .iter()
        .zip(&actual.data)
        .filter(|(g, a)| {
            (**a - **g).abs().max_element() > tol.rel_tol * g.max_element() + tol.abs_tol
        })
        .count();
    let fraction = failed as f32 / golden.data.len() as f32;
    if fraction > tol.max_fail_fraction {
        let a = save(&format!("{name}_actual"), actual);
        let d = save(&format!("{name}_difference"), &difference(actual, &golden));
        panic!(
            "{name}: {failed} pixels ({:.2} %) outside {tol:?}; actual {}, difference {}",
            100.0 * fraction,
            a.display(),
            d.display()
        );
    }
}

/// A glossy sphere and a diffuse box on a ground plane under the test environment.
fn golden_scene() -> pemlight_core::scene::Scene {
    scene(
        vec![
            uv_sphere(
                Vec3::new(-0.6, 1.0, 0.0),
                1.0,
                32,
                48,
                material(0.25, 0.6, 0.9),
            ),
            axis_box(
                Vec3::new(0.8, 0.0, -0.6),
                Vec3::new(1.8, 1.2, 0.4),
                material(0.6, 0.05, 0.5),
            ),
            quad(0.0, 0.0, 0.0, 3.5, material(0.5, 0.1, 0.6)),
        ],
        camera(Vec3::new(1.5, 2.8, 5.0), Vec3::new(0.2, 0.6, 0.0), 45.0),
    )
}

#[test]
fn golden_images_match() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 24);
    let s = golden_scene();
    for (name, mode, render_mode) in [
        ("render_pem", ShadowMode::Paper, RenderMode::Single),
        ("render_none", ShadowMode::None, RenderMode::Single),
        ("render_ao", ShadowMode::Ao, RenderMode::Single),
        ("render_lights", ShadowMode::Lights, RenderMode::Single),
    ] {
        let o = RendererOptions {
            mode: render_mode,
            ..options(mode)
        };
        let frame = Renderer::new(&ctx, &s, &lighting, o)
            .unwrap()
            .render(&ctx)
            .unwrap();
        check_golden(name, &frame.image);
    }
}
