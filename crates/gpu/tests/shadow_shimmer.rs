//! Shadows do not shimmer when the camera moves: each light's shadow map is fitted to what
//! the camera sees (`pemlight_core::shadow_fit`), and a fit that followed the camera by
//! fractions of a texel would move every shadow edge a little on every frame. That includes
//! the texels of the MIP level a light's blur is read from: a window moved by one level-0
//! texel moves a level-2 texel by a quarter of itself and changes every blurred moment
//! (before the fit snapped to the blur level's grid, a penumbra point here changed by 13 %
//! of the lit value after a one-pixel move).
//!
//! The camera looks straight down at the ground, so that a translation of the camera by one
//! pixel's footprint on the ground moves the ground's image by exactly one pixel: pixel
//! (i, j) of the moved frame and pixel (i ± k, j) of the first one show the same ground
//! point, and no resampling is needed to compare them. The view is close, so that the
//! camera's frustum cuts through the sphere's shadow and the fit depends on the camera. A
//! matte ground under an environment at infinity has the same unshadowed radiance at every
//! point, so the difference of the two pixels is the difference of the visibilities.
//! Small on purpose (96×96, faces of 32, 6 regions, maps of 64²).

mod render_support;

use glam::Vec3;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{Camera, Scene, ShadowRole};
use pemlight_core::{CubeMap, Rgb};
use pemlight_gpu::render::cpu_twin::{cast, pixel_ray};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::Renderer;
use render_support::*;

/// Image edge, pixels.
const SIZE: u32 = 96;
/// Camera height above the ground, metres, and vertical field of view, degrees.
const HEIGHT: f32 = 3.5;
const FOV_DEG: f32 = 40.0;
/// Camera steps of one pixel's footprint each.
const STEPS: i32 = 6;

/// Where the ground is lit or in umbra in both frames (shadow fraction below 1 % or above
/// 99 % of the lit value), its radiance must agree to 10⁻³ of the lit value: the same
/// point, the same texels, only f32 rounding of the moved light views between them.
const CORE_TOL: f32 = 1e-3;
/// In the penumbra it may differ by 1 % of the lit value. A fit that keeps its texel grid
/// (moved by whole texels or not at all) gives the same moments at the same point, up to a
/// caster edge's coverage of one texel flipping under rounding; a grid that followed the
/// camera by fractions of a texel moves each edge by up to half a texel, here 0.6 pixels,
/// which changes a penumbra only a few pixels wide by tens of per cent.
const PENUMBRA_TOL: f32 = 1e-2;

/// A dim sky and a small bright sun low in the −X direction, so that the sphere casts a
/// long, fairly hard shadow towards +X.
fn sun_environment() -> CubeMap {
    let sun = Vec3::new(-1.0, 0.9, 0.25).normalize();
    let probe = CubeMap::filled(FACE, Rgb::ZERO);
    CubeMap::from_fn(FACE, |f, x, y| {
        let d = probe.texel_direction(f, x, y);
        let mut c = Rgb::splat(0.05) * (0.5 + 0.5 * d.y.max(0.0));
        if d.dot(sun) > (5f32).to_radians().cos() {
            c += Rgb::splat(60.0);
        }
        c
    })
}

/// The top-down camera centred above `(x, 0, 0)` (image +x along world +X, image up along
/// world −Z).
fn top_down(x: f32) -> Camera {
    Camera {
        origin: Vec3::new(x, HEIGHT, 0.0),
        target: Vec3::new(x, 0.0, 0.0),
        up: -Vec3::Z,
        fov_y_deg: FOV_DEG,
        width: SIZE,
        height: SIZE,
    }
}

#[test]
fn small_camera_moves_change_the_shadows_only_in_the_penumbra() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, sun_environment(), 6);
    let mut ground = quad(0.0, 0.0, 0.0, 6.0, material(0.5, 0.0, 0.0));
    ground.shadows = ShadowRole::Receiver;
    let sphere = uv_sphere(
        Vec3::new(0.0, 1.0, 0.0),
        1.0,
        32,
        48,
        material(0.5, 0.0, 0.0),
    );
    // One pixel's footprint on the ground (the image plane is parallel to it).
    let footprint = 2.0 * HEIGHT * (0.5 * FOV_DEG).to_radians().tan() / SIZE as f32;
    // The view starts right of the sphere's centre, over its shadow, and cuts through it.
    let x0 = 1.3;
    let base = Scene {
        camera: top_down(x0),
        ..scene(vec![ground, sphere], top_down(x0))
    };
    let mut renderer =
        Renderer::new(&ctx, &base, &lighting, options(ShadowMode::Regions)).expect("renderer");
    let first = renderer.render(&ctx).expect("frame").image;
    let w = SIZE as usize;
    // Ground pixels of a frame, away from the sphere's silhouette (3×3 neighbourhood on the
    // ground), with their ground points.
    let ground_points = |cam: &Camera| -> Vec<Option<Vec3>> {
        let s = Scene {
            camera: *cam,
            ..base.clone()
        };
        let cover = coverage(&s);
        let inner = interior(&cover, w, w);
        (0..w * w)
            .map(|p| {
                let (i, j) = ((p % w) as u32, (p / w) as u32);
                if cover[p] != Some(0) || !inner[p] {
                    return None;
                }
                let (o, d) = pixel_ray(cam, i, j);
                cast(&s, o, d).map(|h| o + d * h.t)
            })
            .collect()
    };
    let first_points = ground_points(&top_down(x0));
    let lit = first
        .data
        .iter()
        .zip(&first_points)
        .filter(|(_, p)| p.is_some())
        .map(|(c, _)| c.x)
        .fold(0.0f32, f32::max);
    assert!(lit > 0.0, "the ground is lit somewhere");
    let mut compared = 0usize;
    let mut penumbra = 0usize;
    // Largest differences seen, in units of the lit value (core, penumbra).
    let mut worst = (0.0f32, 0.0f32);
    for k in 1..=STEPS {
        let cam = top_down(x0 + k as f32 * footprint);
        renderer.set_camera(cam).expect("camera");
        let moved = renderer.render(&ctx).expect("frame").image;
        let points = ground_points(&cam);
        for j in 0..w {
            for i in 0..w {
                let Some(p) = points[j * w + i] else { continue };
                // The same ground point k pixels to the right in the first frame.
                let i0 = i + k as usize;
                if i0 >= w {
                    continue;
                }
                let Some(q) = first_points[j * w + i0] else {
                    continue;
                };
                assert!(
                    (p - q).length() < 1e-3 * footprint.max(1.0),
                    "pixel ({i}, {j}) after {k} steps: {p} is not {q}"
                );
                let (a, b) = (first.get(i0, j).x, moved.get(i, j).x);
                let (sa, sb) = (1.0 - a / lit, 1.0 - b / lit);
                let core = |s: f32| !(0.01..=0.99).contains(&s);
                let diff = (a - b).abs() / lit;
                let tol = if core(sa) && core(sb) {
                    worst.0 = worst.0.max(diff);
                    CORE_TOL
                } else {
                    penumbra += 1;
                    worst.1 = worst.1.max(diff);
                    PENUMBRA_TOL
                };
                assert!(
                    (a - b).abs() <= tol * lit,
                    "ground pixel ({i0}, {j}) → ({i}, {j}) after a move of {k} pixels: \
                     {a} then {b} (lit {lit}; shadow fractions {sa:.3}, {sb:.3})"
                );
                compared += 1;
            }
        }
    }
    eprintln!(
        "compared {compared} pixels ({penumbra} in the penumbra); largest change: {:.2e} of lit \
         outside the penumbra, {:.2e} inside",
        worst.0, worst.1
    );
    // The case must exercise what it tests: most of the view compared, a penumbra in it.
    assert!(
        compared > STEPS as usize * w * w / 3,
        "compared {compared} pixels"
    );
    assert!(penumbra > 50, "only {penumbra} penumbra pixels compared");
}
