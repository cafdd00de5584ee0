//! Shared helpers of the renderer's integration tests (`tests/render_*.rs`): small scenes,
//! analytic environments, and image comparison that writes the actual and difference images
//! on failure.

#![allow(dead_code)]

use glam::Vec3;
use pemlight_core::image_io::RgbImage;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::pem::FilterKind;
use pemlight_core::scene::settings::{ShadowMode, ShadowSettings};
use pemlight_core::scene::{Camera, EnvSource, EnvSpec, Material, Mesh, Scene};
use pemlight_core::{CubeMap, Face, Rgb};
use pemlight_gpu::render::cpu_twin::{cast, pixel_ray};
use pemlight_gpu::render::{Lighting, RendererOptions};
use pemlight_gpu::{GpuContext, PemFormat};
use std::path::PathBuf;

/// Face size of the test environments (small, so the suite stays fast).
pub const FACE: usize = 32;
/// Image edge of the test renders (small, so the suite stays fast).
pub const IMAGE: u32 = 64;

/// A device, or `None` after printing why (`pemlight_gpu::testing::test_context`).
pub fn ctx() -> Option<GpuContext> {
    pemlight_gpu::testing::test_context()
}

/// Lights and PEMs of `cube` with the paper's filter and half-float PEMs.
pub fn lighting(ctx: &GpuContext, cube: CubeMap, n: usize) -> Lighting {
    Lighting::new(
        ctx,
        cube,
        n,
        SplitMode::Global,
        &FilterKind::SqrtCos,
        PemFormat::Rgba16Float,
    )
    .expect("lighting builds")
}

/// Renderer options with `mode` shadows and small (64²) shadow maps, one sample per pixel:
/// the parity tests compare each pixel with the CPU twin's shading at the pixel centre, and
/// the goldens were made without multisampling (tests/render_msaa.rs covers it).
pub fn options(mode: ShadowMode) -> RendererOptions {
    RendererOptions {
        shadows: ShadowSettings {
            mode,
            map_size: 64,
            ..ShadowSettings::default()
        },
        msaa: 1,
        ..RendererOptions::default()
    }
}

/// A camera at `origin` looking at `target` with +Y up, 64×64 pixels.
pub fn camera(origin: Vec3, target: Vec3, fov_y_deg: f32) -> Camera {
    Camera {
        origin,
        target,
        up: Vec3::Y,
        fov_y_deg,
        width: IMAGE,
        height: IMAGE,
    }
}

/// A scene of `meshes` seen by `camera` (the environment spec is informational: the tests
/// hand the cube to [`lighting`] themselves).
pub fn scene(meshes: Vec<Mesh>, camera: Camera) -> Scene {
    Scene::new(
        meshes,
        camera,
        EnvSpec {
            source: EnvSource::Constant(Vec3::ONE),
            ..EnvSpec::default()
        },
    )
}

/// A material.
pub fn material(kd: f32, ks: f32, gloss: f32) -> Material {
    Material::phong(Vec3::splat(kd), Vec3::splat(ks), gloss)
}

/// A cube map lit only on the faces in `lit`, each with radiance `value` (others black).
pub fn faces_lit(lit: &[(Face, Rgb)]) -> CubeMap {
    CubeMap::from_fn(FACE, |f, _, _| {
        lit.iter()
            .find(|(g, _)| *g == f)
            .map_or(Rgb::ZERO, |(_, c)| *c)
    })
}

/// A smooth environment with colour everywhere and two bright coloured discs: a warm one
/// high towards +X+Z, a blue one low towards −X. Deterministic, defined here (not the
/// project's default environment) so that golden images do not move when that changes.
pub fn test_environment() -> CubeMap {
    let warm = Vec3::new(0.5, 0.8, 0.33).normalize();
    let blue = Vec3::new(-1.0, 0.25, -0.2).normalize();
    let probe = CubeMap::filled(FACE, Rgb::ZERO);
    CubeMap::from_fn(FACE, |f, x, y| {
        let d = probe.texel_direction(f, x, y);
        let sky = Rgb::new(0.15, 0.2, 0.3) * (0.6 + 0.4 * d.y.max(0.0))
            + Rgb::new(0.08, 0.06, 0.04) * (-d.y).max(0.0);
        let mut c = sky;
        if d.dot(warm) > (12f32).to_radians().cos() {
            c += Rgb::new(40.0, 30.0, 18.0);
        }
        if d.dot(blue) > (18f32).to_radians().cos() {
            c += Rgb::new(2.0, 4.0, 12.0);
        }
        c
    })
}

/// Where failing image tests write their actual and difference images.
pub fn artefact_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("render-test-images");
    std::fs::create_dir_all(&dir).expect("artefact folder");
    dir
}

/// Writes `img` (EXR) and a tone-mapped PNG under [`artefact_dir`] as `name`, returning the
/// EXR's path.
pub fn save(name: &str, img: &RgbImage) -> PathBuf {
    let dir = artefact_dir();
    let exr = dir.join(format!("{name}.exr"));
    pemlight_core::image_io::write_exr(&exr, img).expect("write EXR");
    pemlight_core::image_io::write_png_tonemapped(
        &dir.join(format!("{name}.png")),
        img,
        Default::default(),
        0.0,
    )
    .expect("write PNG");
    exr
}

/// |a − b| per pixel and channel, as an image.
pub fn difference(a: &RgbImage, b: &RgbImage) -> RgbImage {
    RgbImage {
        width: a.width,
        height: a.height,
        data: a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| (*x - *y).abs())
            .collect(),
    }
}

/// Mean of the largest channel of |a − b| over all pixels.
pub fn mean_abs_difference(a: &RgbImage, b: &RgbImage) -> f32 {
    a.data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .sum::<f32>()
        / a.data.len() as f32
}

/// Which mesh pixel (i, j) shows (by the CPU ray cast through its centre), or `None` for the
/// background.
pub fn coverage(scene: &Scene) -> Vec<Option<usize>> {
    let cam = scene.camera;
    let mut out = Vec::new();
    for j in 0..cam.height {
        for i in 0..cam.width {
            let (o, d) = pixel_ray(&cam, i, j);
            out.push(cast(scene, o, d).map(|h| h.mesh));
        }
    }
    out
}

/// Pixels whose 3×3 neighbourhood all shows the same thing: away from silhouettes and mesh
/// boundaries, where the rasteriser and the ray cast may disagree about coverage.
pub fn interior(cover: &[Option<usize>], w: usize, h: usize) -> Vec<bool> {
    let mut out = vec![false; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = cover[y * w + x];
            out[y * w + x] =
                (0..3).all(|dy| (0..3).all(|dx| cover[(y + dy - 1) * w + x + dx - 1] == c));
        }
    }
    out
}
