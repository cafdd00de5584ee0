//! Turning the environment in the viewer rebuilds nothing: the scene and the camera are turned
//! the other way (`env_frame`). The frame that gives must be the frame of lights and PEMs
//! built from the rotated map (`--env-rotate`), up to the median cut of a turned cube and the
//! shadow-map texel grids, which do not turn with it. Small on purpose (96×64, faces of 32,
//! N = 12, 128² shadow maps); prints why and passes without a device (unless
//! `PEMLIGHT_REQUIRE_GPU=1`).

use glam::Vec3;
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::median_cut::SplitMode;
use pemlight_core::pem::FilterKind;
use pemlight_core::scene::settings::{ShadowMode, ShadowSettings};
use pemlight_core::scene::{Camera, EnvSource, EnvSpec, Material, Scene};
use pemlight_core::tonemap::ToneMapper;
use pemlight_gpu::render::fixtures::{axis_box, quad, uv_sphere};
use pemlight_gpu::render::{Lighting, Renderer, RendererOptions};
use pemlight_gpu::{GpuContext, PemFormat};
use pemlight_viewer::env_frame::{camera_in_env_frame, mesh_in_env_frame};

/// Largest mean FLIP between the turned scene and the rotated map. With a quarter turn the
/// rotated cube is the unrotated one with its faces permuted (texel centres land on texel
/// centres), so the lookups agree exactly; what differs is the median cut of the permuted
/// cube (the regions' boundaries and lights, hence the soft shadows) and the shadow maps'
/// texel grids, which move the soft shadows' edges by a fraction of a penumbra. Measured
/// 0.0037 on lavapipe (the unrotated frame: 0.24); 0.03 leaves room for other devices and
/// stays well below the difference the rotation makes (checked below to exceed 4× this).
const MAX_MEAN_FLIP: f64 = 0.03;

const DEGREES: f32 = 90.0;

fn lighting(ctx: &GpuContext, rotate_deg: f32) -> Lighting {
    let opts = EnvOptions {
        face_size: 32,
        rotate_deg,
        scale: 1.0,
        sanitize: false,
    };
    let (cube, _) = load_environment(&EnvSource::Default, &opts).unwrap();
    Lighting::new(
        ctx,
        cube,
        12,
        SplitMode::Global,
        &FilterKind::SqrtCos,
        PemFormat::Rgba16Float,
    )
    .unwrap()
}

fn scene() -> Scene {
    let m = |kd: f32, ks: f32, g: f32| Material::phong(Vec3::splat(kd), Vec3::splat(ks), g);
    Scene::new(
        vec![
            uv_sphere(Vec3::new(-0.6, 0.7, 0.0), 0.7, 24, 36, m(0.3, 0.5, 0.85)),
            axis_box(
                Vec3::new(0.4, 0.0, -0.5),
                Vec3::new(1.2, 1.1, 0.3),
                m(0.6, 0.0, 0.0),
            ),
            quad(0.0, 0.0, 0.0, 3.0, m(0.5, 0.0, 0.0)),
        ],
        Camera {
            origin: Vec3::new(2.0, 2.2, 3.5),
            target: Vec3::new(0.0, 0.5, 0.0),
            up: Vec3::Y,
            fov_y_deg: 45.0,
            width: 96,
            height: 64,
        },
        EnvSpec::default(),
    )
}

fn options() -> RendererOptions {
    RendererOptions {
        shadows: ShadowSettings {
            mode: ShadowMode::Regions,
            map_size: 128,
            ..ShadowSettings::default()
        },
        ..RendererOptions::default()
    }
}

#[test]
fn turning_the_scene_is_rotating_the_environment() {
    let Some(ctx) = pemlight_gpu::testing::test_context() else {
        return;
    };
    let s = scene();
    let rotated = lighting(&ctx, DEGREES);
    let want = Renderer::new(&ctx, &s, &rotated, options())
        .unwrap()
        .render(&ctx)
        .unwrap()
        .image;

    let plain = lighting(&ctx, 0.0);
    let mut turned = Renderer::new(&ctx, &s, &plain, options()).unwrap();
    let unrotated = turned.render(&ctx).unwrap().image;
    for (i, m) in s.meshes.iter().enumerate() {
        let (p, n) = mesh_in_env_frame(m, DEGREES);
        turned.update_mesh(i, &p, &n).unwrap();
    }
    turned
        .set_camera(camera_in_env_frame(&s.camera, DEGREES))
        .unwrap();
    let got = turned.render(&ctx).unwrap().image;

    let flip = |a, b| {
        pemlight_reference::compare::compare(a, b, None, ToneMapper::PbrNeutral, 0.0)
            .unwrap()
            .flip
    };
    let err = flip(&want, &got);
    let moved = flip(&want, &unrotated);
    eprintln!("turned scene against rotated map: mean FLIP {err:.4}; unrotated: {moved:.4}");
    assert!(err <= MAX_MEAN_FLIP, "mean FLIP {err} > {MAX_MEAN_FLIP}");
    assert!(
        moved > 4.0 * MAX_MEAN_FLIP,
        "the rotation changes too little to test ({moved})"
    );
}
