//! The regions method (`--shadows regions`, the default) on a device: the white furnace at
//! every glossiness, parity with its CPU twin, and visibility. Small on purpose (64×64
//! images, faces of 32). Each test prints why and passes when there is no device (unless
//! `PEMLIGHT_REQUIRE_GPU=1`).

mod render_support;

use glam::Vec3;
use pemlight_core::image_io::RgbImage;
use pemlight_core::model::{horizon_fraction, Lobe};
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{Scene, ShadowRole};
use pemlight_core::{CubeMap, Face, Rgb};
use pemlight_gpu::render::cpu_twin::{
    cast, geometric_normal, pixel_ray, read_pyramids, shade_regions_unshadowed, shading_frame,
    surface_at,
};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::{Frame, Lighting, Renderer, RendererOptions};
use pemlight_gpu::GpuContext;
use render_support::*;

fn render(ctx: &GpuContext, scene: &Scene, lighting: &Lighting, options: RendererOptions) -> Frame {
    Renderer::new(ctx, scene, lighting, options)
        .expect("renderer")
        .render(ctx)
        .expect("frame")
}

fn unshadowed(mode: ShadowMode) -> RendererOptions {
    let mut o = options(mode);
    o.shadows.visibility = false;
    o
}

/// White-furnace tolerance, relative (the acceptance bound: 1 %). What it has to cover:
/// the diffuse term is exact up to f32 polygon clipping (≈10⁻⁵); the glossy term is the
/// prefiltered constant (exactly 1 up to the half-float store, 2⁻¹¹) times the horizon table
/// (interpolation error below 10⁻³ for s ≤ 100, below 10⁻² at s = 1000, see
/// `pemlight_core::model`'s tests) times a share ratio of exactly 1; at g = 0 the glossy
/// term comes from the regions' moments, exact up to f32 polygon clipping like the diffuse.
const FURNACE_TOL: f32 = 1e-2;

/// Under L ≡ 1 with nothing in the way, every pixel of a sphere is
/// `kd + ks · H_s(n·r)`, the lobe's fraction above the horizon, at every glossiness; with the
/// sphere's own shadow maps on (it can only shadow itself below each point's horizon) the
/// same holds within the visibility's softness at the terminator of each region.
#[test]
fn white_furnace_gives_kd_plus_the_lobe_above_the_horizon() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, CubeMap::filled(FACE, Rgb::ONE), 24);
    let cam = camera(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 40.0);
    let (kd, ks) = (0.3f32, 0.6f32);
    for g in [0.0f32, 0.5, 0.9, 0.99, 0.999, 1.0] {
        let s = scene(
            vec![uv_sphere(Vec3::ZERO, 1.0, 48, 64, material(kd, ks, g))],
            cam,
        );
        let frame = render(&ctx, &s, &lighting, unshadowed(ShadowMode::Regions));
        let (w, h) = (cam.width, cam.height);
        let mut hits = 0;
        let mut worst = 0.0f32;
        for j in 0..h {
            for i in 0..w {
                let (o, d) = pixel_ray(&cam, i, j);
                let got = frame.image.get(i as usize, j as usize);
                let Some(hit) = cast(&s, o, d) else {
                    assert_eq!(got, Rgb::ONE, "background ({i}, {j})");
                    continue;
                };
                let (p, normal) = surface_at(&s.meshes[0], &hit);
                let ng = geometric_normal(&s.meshes[0], &hit);
                let (n, r) = shading_frame(normal, ng, (cam.origin - p).normalize());
                let lobe = match Lobe::from_gloss(g) {
                    Lobe::Mirror => 1.0,
                    Lobe::Phong { exponent } => horizon_fraction(exponent, n.dot(r) as f64),
                };
                let expect = kd + ks * lobe as f32;
                let err = (got.max_element() - expect).abs() / expect;
                assert!(
                    got.max_element() - got.min_element() < 1e-5,
                    "a grey furnace gives grey pixels: {got}"
                );
                worst = worst.max(err);
                hits += 1;
            }
        }
        assert!(hits > 1000, "the sphere covers the image: {hits}");
        assert!(
            worst <= FURNACE_TOL,
            "g = {g}: worst relative error {worst} against kd + ks·H"
        );
    }
}

/// GPU against the CPU twin of the unshadowed regions method: the PEM values and region
/// data are the same; what differs is the hardware's filtering (8 fractional bits of bilinear
/// and level weights, 2⁻⁹ of the blended texels' range, as in `render_gpu.rs`), the
/// half-float store of the prefiltered lobe (2⁻¹¹) and f32 summation order: 1 % of the
/// pixel plus 10⁻³ of the mean.
const PARITY_REL_TOL: f32 = 1e-2;

#[test]
fn unshadowed_regions_match_the_cpu_twin() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let pyramids = read_pyramids(&ctx, &lighting.pems).expect("read PEMs back");
    for g in [0.0f32, 0.9, 1.0] {
        let tables = [
            pemlight_core::model::HorizonTable::new(Lobe::from_gloss(g)),
            pemlight_core::model::HorizonTable::new(Lobe::from_gloss(0.5)),
        ];
        let s = scene(
            vec![
                uv_sphere(Vec3::ZERO, 1.0, 48, 64, material(0.3, 0.6, g)),
                quad(0.0, -1.0, 0.0, 3.0, material(0.5, 0.2, 0.5)),
            ],
            camera(Vec3::new(1.0, 1.5, 4.0), Vec3::new(0.0, -0.3, 0.0), 50.0),
        );
        let frame = render(&ctx, &s, &lighting, unshadowed(ShadowMode::Regions));
        let cam = s.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let mean = frame
            .image
            .data
            .iter()
            .map(|c| c.max_element())
            .sum::<f32>()
            / (w * h) as f32;
        let mut expected = RgbImage::filled(w, h, Rgb::ZERO);
        let (mut checked, mut failures) = (0, Vec::new());
        let cover = coverage(&s);
        let inside = interior(&cover, w, h);
        for j in 1..h - 1 {
            for i in 1..w - 1 {
                // Interior mesh pixels only: all 3×3 neighbours show the same mesh.
                if cover[j * w + i].is_none() || !inside[j * w + i] {
                    continue;
                }
                let (o, d) = pixel_ray(&cam, i as u32, j as u32);
                let hit = cast(&s, o, d).expect("hit");
                let mesh = &s.meshes[hit.mesh];
                let (p, n) = surface_at(mesh, &hit);
                let phong = *mesh.material.as_phong().expect("a Phong scene");
                let lobe = Lobe::from_gloss(phong.gloss);
                let expect = shade_regions_unshadowed(
                    &lighting.regions,
                    &pyramids,
                    &lighting.prefiltered(lobe),
                    &tables[hit.mesh],
                    &lighting.cube,
                    n,
                    geometric_normal(mesh, &hit),
                    (cam.origin - p).normalize(),
                    phong.kd,
                    &phong,
                    pemlight_gpu::render::regions::share_level(
                        lighting.calibration.level_for_gloss(phong.gloss),
                        lobe,
                    ),
                );
                let got = frame.image.get(i, j);
                *expected.get_mut(i, j) = expect;
                checked += 1;
                let err = (got - expect).abs().max_element();
                if err > PARITY_REL_TOL * expect.max_element() + 1e-3 * mean {
                    failures.push(format!("({i}, {j}): GPU {got} vs CPU {expect}"));
                }
            }
        }
        if failures.len() > checked / 200 {
            let a = save(&format!("regions_parity_gpu_g{g}"), &frame.image);
            save(&format!("regions_parity_cpu_g{g}"), &expected);
            panic!(
                "g = {g}: {} of {checked} pixels differ (images beside {}):\n{}",
                failures.len(),
                a.display(),
                failures[..failures.len().min(10)].join("\n")
            );
        }
        assert!(checked > 1500, "{checked} pixels");
    }
}

/// A slab over a ground lit by the +Y face alone: under the slab the regions method is dark
/// (the face's region is occluded), beside it lit with the face's exact irradiance; with
/// `--no-visibility` the shadow disappears.
#[test]
fn occluded_region_is_removed_and_visibility_can_be_switched_off() {
    let Some(ctx) = ctx() else { return };
    let l = 2.0f32;
    let lighting = lighting(&ctx, faces_lit(&[(Face::PosY, Rgb::splat(l))]), 6);
    let kd = 0.6f32;
    let s = scene(
        vec![
            quad(0.0, 0.0, 0.0, 2.0, material(kd, 0.0, 0.0)),
            pemlight_gpu::render::fixtures::axis_box(
                Vec3::new(-0.5, 0.4, -0.5),
                Vec3::new(0.5, 0.6, 0.5),
                material(0.6, 0.0, 0.0),
            ),
        ],
        camera(Vec3::new(0.0, 2.0, 4.0), Vec3::ZERO, 45.0),
    );
    // Hard shadow maps: the region is the whole +Y face, whose solid-angle blur would spread
    // the penumbra over the whole ground.
    let mut hard = options(ShadowMode::Regions);
    hard.shadows.blur = false;
    let shadowed = render(&ctx, &s, &lighting, hard).image;
    let open = render(&ctx, &s, &lighting, unshadowed(ShadowMode::Regions)).image;
    let cam = s.camera;
    // The +Y face's irradiance at n = +Y is L · 2√2·atan(1/√2)/π (the form factor of
    // pemlight_core::regions' test): the lit ground shows kd times that.
    let form = 2.0 * 2f32.sqrt() * (1.0 / 2f32.sqrt()).atan() / std::f32::consts::PI;
    let lit = kd * l * form;
    let (mut under, mut beside) = (0, 0);
    for j in 0..cam.height {
        for i in 0..cam.width {
            let (o, d) = pixel_ray(&cam, i, j);
            let Some(hit) = cast(&s, o, d) else { continue };
            if hit.mesh != 0 {
                continue;
            }
            let p = o + d * hit.t;
            let (x, z) = (p.x.abs(), p.z.abs());
            let c = (i as usize, j as usize);
            if x < 0.3 && z < 0.3 {
                under += 1;
                assert!(
                    shadowed.get(c.0, c.1).x < 0.05 * lit,
                    "under the slab {c:?}"
                );
            } else if x > 0.8 || z > 0.8 {
                beside += 1;
                let v = shadowed.get(c.0, c.1).x;
                assert!(
                    (v - lit).abs() < 0.02 * lit,
                    "beside the slab {c:?}: {v} vs {lit}"
                );
            }
            if x < 0.3 && z < 0.3 || x > 0.8 || z > 0.8 {
                let v = open.get(c.0, c.1).x;
                assert!(
                    (v - lit).abs() < 1e-3 * lit,
                    "unshadowed {c:?}: {v} vs {lit}"
                );
            }
        }
    }
    assert!(under > 20 && beside > 200, "{under} under, {beside} beside");

    // Shadow roles: a receiver-only slab casts nothing and a caster-only ground receives
    // nothing, so either way the ground under the slab is lit as if unshadowed.
    for (ground_role, slab_role) in [
        (ShadowRole::Both, ShadowRole::Receiver),
        (ShadowRole::Caster, ShadowRole::Both),
    ] {
        let mut s = s.clone();
        s.meshes[0].shadows = ground_role;
        s.meshes[1].shadows = slab_role;
        let mut hard = options(ShadowMode::Regions);
        hard.shadows.blur = false;
        let img = render(&ctx, &s, &lighting, hard).image;
        for j in 0..cam.height {
            for i in 0..cam.width {
                let (o, d) = pixel_ray(&cam, i, j);
                let Some(hit) = cast(&s, o, d) else { continue };
                let p = o + d * hit.t;
                if hit.mesh == 0 && p.x.abs() < 0.3 && p.z.abs() < 0.3 {
                    let v = img.get(i as usize, j as usize).x;
                    assert!(
                        (v - lit).abs() < 0.02 * lit,
                        "roles {ground_role:?}/{slab_role:?}, under the slab ({i}, {j}): {v} vs {lit}"
                    );
                }
            }
        }
    }
}
