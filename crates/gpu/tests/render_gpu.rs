//! The real-time renderer on a device (lavapipe in CI): analytic cases, CPU/GPU parity,
//! shadows, the baselines, the paper's multi-pass mode, the shadow strategies, dynamic meshes
//! and determinism. Small on purpose: 64×64 images, faces of 32 texels, N ≤ 30, 64² shadow
//! maps. Each test prints why and passes when there is no device (unless
//! `PEMLIGHT_REQUIRE_GPU=1`).

mod render_support;

use glam::Vec3;
use pemlight_core::image_io::RgbImage;
use pemlight_core::scene::settings::{RenderMode, ShadowFormat, ShadowMode};
use pemlight_core::scene::Scene;
use pemlight_core::vsm::blur_moments;
use pemlight_core::{CubeMap, Face, Rgb};
use pemlight_gpu::render::cpu_twin::{
    cast, geometric_normal, pixel_ray, read_pyramids, shade_unshadowed, surface_at,
};
use pemlight_gpu::render::fixtures::{axis_box, quad, uv_sphere};
use pemlight_gpu::render::{Frame, Lighting, Renderer, RendererOptions, ShadowStrategy};
use pemlight_gpu::GpuContext;
use render_support::*;

fn render(ctx: &GpuContext, scene: &Scene, lighting: &Lighting, options: RendererOptions) -> Frame {
    Renderer::new(ctx, scene, lighting, options)
        .expect("renderer")
        .render(ctx)
        .expect("frame")
}

// ---------------------------------------------------------------------------------------
// White furnace

/// Unshadowed white-furnace tolerance, relative: the half-float PEMs round every one of the
/// log2(32) + 1 = 6 levels once (2⁻¹¹ ≈ 4.9·10⁻⁴ each, the next level built from the rounded
/// one, so at most 6·2⁻¹¹ ≈ 2.9·10⁻³), plus the rounding of the filter weights.
const FURNACE_TOL: f32 = 4e-3;

/// Shadowed white furnace on a convex sphere, relative loss allowed in the diffuse term:
/// VIS_i is one test per region at its centroid, so a region straddling the horizon is either
/// wholly kept or wholly dropped. With N = 24 equal regions (Ω = 4π/24, cap radius
/// α = acos(1 − Ω/2π) ≈ 23.6°) the cosine-weighted share of the band within α of the horizon
/// is sin²α ≈ 0.16 of the diffuse lobe; we allow 0.2 for the VSM's own softness.
const FURNACE_SHADOW_LOSS: f32 = 0.2;

#[test]
fn white_furnace_sphere_gives_kd_and_at_most_ks() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, CubeMap::filled(FACE, Rgb::ONE), 24);
    let cam = camera(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 40.0);
    for (kd, ks, gloss) in [(0.5f32, 0.0f32, 0.0f32), (0.0, 0.5, 0.8)] {
        let s = scene(
            vec![uv_sphere(Vec3::ZERO, 1.0, 48, 64, material(kd, ks, gloss))],
            cam,
        );
        let cover = coverage(&s);
        for mode in [ShadowMode::None, ShadowMode::Paper] {
            let frame = render(&ctx, &s, &lighting, options(mode));
            let img = &frame.image;
            let mut hits = 0;
            for (p, c) in img.data.iter().zip(&cover) {
                let Some(_) = c else {
                    // The background shows L = 1.
                    assert_eq!(*p, Rgb::ONE, "background pixel");
                    continue;
                };
                hits += 1;
                let v = p.max_element();
                let min = p.min_element();
                assert!(v - min < 1e-6, "a grey furnace gives grey pixels: {p}");
                match (mode, kd > 0.0) {
                    (ShadowMode::None, true) => {
                        assert!((v - kd).abs() <= kd * FURNACE_TOL, "diffuse {v} vs kd {kd}")
                    }
                    (ShadowMode::None, false) => {
                        assert!((v - ks).abs() <= ks * FURNACE_TOL, "glossy {v} vs ks {ks}")
                    }
                    (_, true) => assert!(
                        v <= kd * (1.0 + FURNACE_TOL) && v >= kd * (1.0 - FURNACE_SHADOW_LOSS),
                        "shadowed diffuse {v} vs kd {kd}"
                    ),
                    (_, false) => assert!(v <= ks * (1.0 + FURNACE_TOL), "glossy {v} > ks {ks}"),
                }
            }
            assert!(hits > 500, "the sphere covers the image: {hits} pixels");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Parity with the CPU twin

/// GPU vs CPU twin of the unshadowed PEM sum, relative to the pixel: the PEM values are the
/// same (read back from the device); what differs is the hardware's filtering arithmetic —
/// lavapipe's bilinear and level weights carry 8 fractional bits (Vulkan
/// `subTexelPrecisionBits` and `mipmapPrecisionBits`), so a weight may be off by 2⁻⁹, which
/// moves a lookup by at most 2⁻⁹ ≈ 0.2 % of the range of the 2×2×2 texels it blends; the
/// smooth PEM levels vary by far less than the pixel value across a footprint except at the
/// discs' rims, so 1 % of the pixel plus an absolute floor of 10⁻³ of the mean.
const PARITY_REL_TOL: f32 = 1e-2;

#[test]
fn unshadowed_render_matches_the_cpu_twin() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let mut ground = quad(0.0, -1.0, 0.0, 3.0, material(0.5, 0.2, 0.5));
    // A 2×2 checker texture exercises the base-colour texture (bilinear, repeat) on the
    // ground.
    let checker = pemlight_core::scene::texture::Texture::new(
        "checker",
        2,
        2,
        vec![
            [255, 124, 124, 255],
            [124, 255, 124, 255],
            [124, 124, 255, 255],
            [255, 255, 255, 255],
        ],
        pemlight_core::scene::texture::ColorSpace::Srgb,
    )
    .unwrap();
    ground.textures.base_color = Some(pemlight_core::scene::texture::TextureRef::new(
        std::sync::Arc::new(checker),
    ));
    let s = scene(
        vec![
            uv_sphere(Vec3::ZERO, 1.0, 48, 64, material(0.3, 0.6, 0.9)),
            ground,
        ],
        camera(Vec3::new(1.0, 1.5, 4.0), Vec3::new(0.0, -0.3, 0.0), 50.0),
    );
    let frame = render(&ctx, &s, &lighting, options(ShadowMode::None));
    let pyramids = read_pyramids(&ctx, &lighting.pems).expect("read PEMs back");
    let cal = &lighting.calibration;
    let diffuse_level = cal.level_for_gloss(0.0);
    let cam = s.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    let cover = coverage(&s);
    let inside = interior(&cover, w, h);
    let mean = frame
        .image
        .data
        .iter()
        .map(|c| c.max_element())
        .sum::<f32>()
        / (w * h) as f32;
    let (mut checked, mut background) = (0, 0);
    let mut expected_img = RgbImage::filled(w, h, Rgb::ZERO);
    let mut failures = Vec::new();
    for j in 0..h {
        for i in 0..w {
            if !inside[j * w + i] {
                continue;
            }
            let (o, d) = pixel_ray(&cam, i as u32, j as u32);
            let got = frame.image.get(i, j);
            let expect = match cast(&s, o, d) {
                None => {
                    // Nearest texel of the unmasked environment; skip directions within
                    // rounding of a texel boundary.
                    let texel = lighting.cube.texel_at(d);
                    let stable = [Vec3::X, Vec3::Y, Vec3::Z].iter().all(|e| {
                        lighting.cube.texel_at(d + 1e-4 * *e) == texel
                            && lighting.cube.texel_at(d - 1e-4 * *e) == texel
                    });
                    if !stable {
                        continue;
                    }
                    background += 1;
                    lighting.cube.sample_nearest(d)
                }
                Some(hit) => {
                    let mesh = &s.meshes[hit.mesh];
                    let (p, n) = surface_at(mesh, &hit);
                    let v = (cam.origin - p).normalize();
                    let attrs = mesh.attributes_at(hit.triangle, hit.b1, hit.b2);
                    let kd = match mesh.surface_at(&attrs, 0.0) {
                        pemlight_core::scene::surface::SurfacePoint::Phong { kd, .. } => kd,
                        other => panic!("a Phong scene, got {other:?}"),
                    };
                    let phong = *mesh.material.as_phong().expect("a Phong scene");
                    let glossy_level = cal.level_for_gloss(phong.gloss);
                    shade_unshadowed(
                        &pyramids,
                        n,
                        geometric_normal(mesh, &hit),
                        v,
                        kd,
                        &phong,
                        diffuse_level,
                        glossy_level,
                    )
                }
            };
            *expected_img.get_mut(i, j) = expect;
            checked += 1;
            let err = (got - expect).abs().max_element();
            if err > PARITY_REL_TOL * expect.max_element() + 1e-3 * mean {
                failures.push(format!("({i}, {j}): GPU {got} vs CPU {expect}"));
            }
        }
    }
    if !failures.is_empty() {
        let a = save("parity_gpu", &frame.image);
        save("parity_cpu", &expected_img);
        save("parity_diff", &difference(&frame.image, &expected_img));
        panic!(
            "{} of {checked} pixels differ (images beside {}):\n{}",
            failures.len(),
            a.display(),
            failures[..failures.len().min(10)].join("\n")
        );
    }
    assert!(
        checked > 1500 && background > 100,
        "{checked} pixels, {background} background"
    );
}

// ---------------------------------------------------------------------------------------
// Shadows

/// A ground quad (kd 0.6) under a slab, lit only by the +Y face (radiance 2): with N = 6 the
/// regions are the six faces, and the +Y face is the one that carries light.
fn slab_scene(camera_origin: Vec3, ground_ks: f32) -> Scene {
    scene(
        vec![
            quad(0.0, 0.0, 0.0, 2.0, material(0.6, ground_ks, 0.8)),
            axis_box(
                Vec3::new(-0.5, 0.4, -0.5),
                Vec3::new(0.5, 0.6, 0.5),
                material(0.6, 0.0, 0.0),
            ),
        ],
        camera(camera_origin, Vec3::ZERO, 45.0),
    )
}

/// Ground pixels by where they hit: `Some(true)` well inside the slab's shadow (straight
/// below it: the light is the +Y axis), `Some(false)` well outside, `None` elsewhere. The
/// margin of 0.15 m is two and a half shadow texels (4 m / 64), the reach of the bilinear
/// moment lookup.
fn shadow_classes(s: &Scene) -> Vec<Option<bool>> {
    const MARGIN: f32 = 0.15;
    let cam = s.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    let cover = coverage(s);
    let inside = interior(&cover, w, h);
    let mut out = vec![None; w * h];
    for j in 0..h {
        for i in 0..w {
            if !inside[j * w + i] {
                continue;
            }
            let (o, d) = pixel_ray(&cam, i as u32, j as u32);
            let Some(hit) = cast(s, o, d) else { continue };
            if hit.mesh != 0 {
                continue;
            }
            let (p, _) = surface_at(&s.meshes[0], &hit);
            let m = p.x.abs().max(p.z.abs());
            if m < 0.5 - MARGIN {
                out[j * w + i] = Some(true);
            } else if m > 0.5 + MARGIN && m < 1.8 {
                out[j * w + i] = Some(false);
            }
        }
    }
    out
}

/// Relative tolerance of values the shadow test leaves untouched (VIS exactly 1): f32
/// rounding only.
const LIT_TOL: f32 = 1e-5;

#[test]
fn occluder_removes_its_regions_share_and_blur_softens_the_edge() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, faces_lit(&[(Face::PosY, Rgb::splat(2.0))]), 6);
    let s = slab_scene(Vec3::new(0.0, 2.0, 4.0), 0.0);
    let classes = shadow_classes(&s);
    assert!(classes.iter().filter(|c| **c == Some(true)).count() > 20);
    assert!(classes.iter().filter(|c| **c == Some(false)).count() > 200);

    let hard = |mode| RendererOptions {
        shadows: pemlight_core::scene::settings::ShadowSettings {
            blur: false,
            ..options(mode).shadows
        },
        ..options(mode)
    };
    let none = render(&ctx, &s, &lighting, hard(ShadowMode::None)).image;
    let pem = render(&ctx, &s, &lighting, hard(ShadowMode::Paper)).image;
    let lights = render(&ctx, &s, &lighting, hard(ShadowMode::Lights)).image;
    let soft = render(&ctx, &s, &lighting, options(ShadowMode::Paper)).image;

    // The +Y region's diffuse share at the ground, by the CPU twin of the lookup.
    let pyramids = read_pyramids(&ctx, &lighting.pems).unwrap();
    let up = lighting
        .lights
        .lights
        .iter()
        .position(|l| l.face == Face::PosY)
        .unwrap();
    let share = 0.6
        * pyramids[up]
            .sample(Vec3::Y, lighting.calibration.level_for_gloss(0.0))
            .x;
    // Directional-light baseline: kd · Φ · (n·l)/π with l = +Y (the face's centroid).
    let phi = lighting.lights.lights[up].power[0] as f32;
    let analytic = 0.6 * phi / std::f32::consts::PI;

    for (k, class) in classes.iter().enumerate() {
        let (n, p, l) = (none.data[k].x, pem.data[k].x, lights.data[k].x);
        match class {
            Some(true) => {
                // In the umbra the pixel loses the region's share: nothing else lights it.
                assert!(
                    (n - share).abs() <= PARITY_REL_TOL * share,
                    "none {n} vs share {share}"
                );
                assert_eq!(p, 0.0, "umbra, pem");
                assert_eq!(l, 0.0, "umbra, lights");
            }
            Some(false) => {
                assert!((p - n).abs() <= LIT_TOL * n, "lit: pem {p} vs none {n}");
                assert!(
                    (l - analytic).abs() <= LIT_TOL * analytic,
                    "lit: lights {l} vs {analytic}"
                );
            }
            None => {}
        }
        assert!(
            p <= n * (1.0 + LIT_TOL),
            "shadows only remove light: {p} > {n}"
        );
    }

    // With the blur the +Y face (a 48° cap) still leaves an umbra under the slab's centre:
    // the darkest umbra pixel keeps under a tenth of its light.
    let darkest = classes
        .iter()
        .zip(soft.data.iter().zip(&none.data))
        .filter(|(c, _)| **c == Some(true))
        .map(|(_, (s, n))| s.x / n.x)
        .fold(f32::INFINITY, f32::min);
    assert!(darkest < 0.1, "soft umbra keeps {darkest} of the light");

    // The blur widens the penumbra: more ground pixels are partly lit.
    let partial = |img: &RgbImage| {
        img.data
            .iter()
            .zip(&none.data)
            .zip(coverage(&s))
            .filter(|((c, n), m)| *m == Some(0) && c.x > 0.05 * n.x && c.x < 0.95 * n.x)
            .count()
    };
    let (hard_partial, soft_partial) = (partial(&pem), partial(&soft));
    assert!(
        soft_partial > 2 * hard_partial.max(1),
        "penumbra pixels: soft {soft_partial}, hard {hard_partial}"
    );
}

/// Relative residue of the AO factor where the only region above the horizon is occluded:
/// regions on the horizon get weights of the order of f32 rounding (10⁻⁷) of the occluded
/// one's.
const AO_RESIDUE: f32 = 1e-6;

#[test]
fn baselines_differ_from_pem_where_they_should() {
    let Some(ctx) = ctx() else { return };
    // +Y lights from above, −X from the side: the glossy ground seen from +X reflects −X.
    let lighting = lighting(
        &ctx,
        faces_lit(&[(Face::PosY, Rgb::splat(2.0)), (Face::NegX, Rgb::splat(1.0))]),
        6,
    );
    let s = slab_scene(Vec3::new(4.0, 2.0, 0.0), 0.5);
    let classes = shadow_classes(&s);
    let hard = |mode| RendererOptions {
        shadows: pemlight_core::scene::settings::ShadowSettings {
            blur: false,
            ..options(mode).shadows
        },
        ..options(mode)
    };
    let none = render(&ctx, &s, &lighting, hard(ShadowMode::None)).image;
    let pem = render(&ctx, &s, &lighting, hard(ShadowMode::Paper)).image;
    let ao = render(&ctx, &s, &lighting, hard(ShadowMode::Ao)).image;
    let lights = render(&ctx, &s, &lighting, hard(ShadowMode::Lights)).image;
    let (mut umbra, mut lit) = (0, 0);
    for (k, class) in classes.iter().enumerate() {
        let (n, p, a) = (none.data[k].x, pem.data[k].x, ao.data[k].x);
        match class {
            Some(true) => {
                umbra += 1;
                // PEM loses the +Y share but keeps the −X region (its diffuse share and its
                // reflection): strictly between 0 and the unshadowed value.
                assert!(p > 0.05 * n && p < 0.9 * n, "umbra: pem {p}, none {n}");
                // AO weights by solid angle × n·l: only +Y is above the ground's horizon, so
                // its one factor is VIS_+Y = 0 and darkens the reflection too (paper Fig. 6).
                // (The side faces' centroids lie on the horizon up to f32 rounding, n·l ~
                // 10⁻⁷, so their weights leave a residue of that order.)
                assert!(a <= AO_RESIDUE * n, "umbra: ao {a} vs none {n}");
            }
            Some(false) => {
                lit += 1;
                assert!((p - n).abs() <= 1e-3 * n, "lit: pem {p} vs none {n}");
                assert!((a - n).abs() <= 1e-3 * n, "lit: ao {a} vs none {n}");
            }
            None => {}
        }
    }
    assert!(
        umbra > 10 && lit > 100,
        "{umbra} umbra and {lit} lit pixels"
    );
    // The directional lights have no prefiltered lobes: a different picture.
    let mean = none.data.iter().map(|c| c.x).sum::<f32>() / none.data.len() as f32;
    assert!(mean_abs_difference(&lights, &pem) > 0.05 * mean);
}

/// GPU moments vs the CPU twin of the blur, absolute in moment units (depths in [0, 1]):
/// the same f32 operations in the same order, except that the GPU may fuse multiply-adds —
/// a few ulps (≤ 10⁻⁷) of values ≤ 1 for each of the ≤ 2·(1 + 12) taps and the box mean.
const BLUR_TOL: f32 = 1e-5;

#[test]
fn moments_blur_matches_its_cpu_twin() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let s = sphere_on_ground();
    for format in [ShadowFormat::Rg32f, ShadowFormat::Rg16f] {
        let mut o = options(ShadowMode::Paper);
        // A wide blur sends some lights to coarser levels (64² maps: down to 8²).
        o.shadows.blur_scale = 4.0;
        o.shadows.format = format;
        let mut renderer = Renderer::new(&ctx, &s, &lighting, o).unwrap();
        renderer.render(&ctx).unwrap();
        let maps = renderer.shadow_maps().unwrap();
        let mut levels = Vec::new();
        for i in 0..12 {
            let depth = maps.read_depth(&ctx, i).unwrap();
            assert!(depth.iter().any(|&z| z < 1.0), "light {i} sees the scene");
            let b = maps.entry_blur(i).unwrap().clone();
            let level = maps.planned(i).unwrap().wide;
            let gpu = maps.read_moments(&ctx, i).unwrap();
            let cpu = blur_moments(&depth, b.depth_size as usize, b.levels, &b.kx, &b.ky);
            assert_eq!(gpu.len(), cpu.len());
            for (k, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
                for ch in 0..2 {
                    // Half precision rounds to 2⁻¹¹ of the value.
                    let tol = match format {
                        ShadowFormat::Rg32f => BLUR_TOL,
                        ShadowFormat::Rg16f => BLUR_TOL + c[ch].abs() * 2f32.powi(-11),
                    };
                    assert!(
                        (g[ch] - c[ch]).abs() <= tol,
                        "{format:?} light {i} level {level} texel {k}: GPU {g:?} vs CPU {c:?}"
                    );
                }
            }
            levels.push(level);
        }
        assert!(
            levels.iter().any(|&l| l > 0),
            "levels {levels:?}: none coarse"
        );
    }
}

/// The GPU moments of every entry (wide and fine) of `maps` against the CPU twin of the blur
/// made from the same depth tile, within [`BLUR_TOL`] (f32 moments).
fn assert_entries_match_the_cpu_twin(
    ctx: &GpuContext,
    maps: &pemlight_gpu::render::shadow::ShadowMaps,
    n: usize,
) -> usize {
    let mut checked = 0;
    for e in 0..2 * n {
        let Some(b) = maps.entry_blur(e) else {
            continue;
        };
        let depth = maps.read_depth(ctx, e % n).unwrap();
        assert_eq!(depth.len(), (b.depth_size * b.depth_size) as usize);
        let gpu = maps.read_moments(ctx, e).unwrap();
        let cpu = blur_moments(&depth, b.depth_size as usize, b.levels, &b.kx, &b.ky);
        assert_eq!(gpu.len(), cpu.len(), "entry {e}");
        assert_eq!(gpu.len(), (b.tile.size * b.tile.size) as usize, "entry {e}");
        for (k, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
            for ch in 0..2 {
                assert!(
                    (g[ch] - c[ch]).abs() <= BLUR_TOL,
                    "entry {e} texel {k}: GPU {g:?} vs CPU {c:?}"
                );
            }
        }
        checked += 1;
    }
    checked
}

/// How much of the shadows a tight budget may change, as a fraction of what the shadows
/// themselves change (the unshadowed picture against the default one): the budget blurs the
/// penumbrae of the largest maps, it must not move or lose the shadows.
const BUDGET_CHANGE: f32 = 0.25;

#[test]
fn a_tight_budget_coarsens_the_largest_maps_and_keeps_the_shadows() {
    let Some(ctx) = ctx() else { return };
    let n = 12;
    let lighting = lighting(&ctx, test_environment(), n);
    let s = sphere_on_ground();
    let with = |budget_mib: u32, visibility: bool| {
        let mut o = options(ShadowMode::Regions);
        o.shadows.map_size = 128;
        o.shadows.budget_mib = budget_mib;
        o.shadows.visibility = visibility;
        let mut renderer = Renderer::new(&ctx, &s, &lighting, o).unwrap();
        let frame = renderer.render(&ctx).unwrap();
        (renderer, frame)
    };
    // 12 lights of 128² with fine tiles ask for up to 12 · (128² + 64²) = 240 Ki texels of
    // moments and 192 Ki of depth; 2 MiB at 12 bytes a texel pays for two pages of 256²
    // (128 Ki texels) of each: the fine tiles and the depth must coarsen.
    let (roomy, roomy_frame) = with(512, true);
    let (tight, tight_frame) = with(2, true);
    let (_, unshadowed) = with(512, false);
    let (roomy_maps, tight_maps) = (roomy.shadow_maps().unwrap(), tight.shadow_maps().unwrap());
    for i in 0..n {
        let p = roomy_maps.planned(i).unwrap();
        assert_eq!(
            (p.depth, p.fine.unwrap_or(0)),
            (0, 0),
            "light {i} under the budget: {p:?}"
        );
    }
    // Coarser: a fine tile above level 0 or gone, or depth below the full size.
    let coarser = (0..n)
        .filter(|&i| {
            let (p, q) = (
                roomy_maps.planned(i).unwrap(),
                tight_maps.planned(i).unwrap(),
            );
            q.depth > 0 || q.fine != p.fine
        })
        .count();
    assert!(coarser > 0, "the 2 MiB budget coarsened no light");
    assert!(tight_maps.bytes() < roomy_maps.bytes());
    let (depth, moments, _) =
        pemlight_gpu::render::shadow::plan_bytes(tight_maps.plan(), &tight.options().shadows);
    assert!(depth + moments <= 2 << 20, "{depth} + {moments} bytes");
    // Every tile is the blur of its own depth tile, at whatever level the budget set.
    assert!(assert_entries_match_the_cpu_twin(&ctx, tight_maps, n) > n);
    assert!(assert_entries_match_the_cpu_twin(&ctx, roomy_maps, n) > n);
    let shadows = mean_abs_difference(&roomy_frame.image, &unshadowed.image);
    let budget = mean_abs_difference(&roomy_frame.image, &tight_frame.image);
    assert!(shadows > 0.0);
    assert!(
        budget <= BUDGET_CHANGE * shadows,
        "the budget changed the picture by {budget}, the shadows by {shadows}"
    );
}

// ---------------------------------------------------------------------------------------
// Modes, strategies, dynamic meshes, determinism

/// A glossy sphere on a ground plane under the test environment.
fn sphere_on_ground() -> Scene {
    scene(
        vec![
            uv_sphere(
                Vec3::new(0.0, 1.0, 0.0),
                1.0,
                32,
                48,
                material(0.3, 0.5, 0.85),
            ),
            quad(0.0, 0.0, 0.0, 3.0, material(0.5, 0.0, 0.0)),
        ],
        camera(Vec3::new(2.5, 2.5, 4.0), Vec3::new(0.0, 0.7, 0.0), 45.0),
    )
}

/// Paper multi-pass vs single pass, relative: the passes add in the blended target, which is
/// `Rgba16Float` without `FLOAT32_BLENDABLE` (as on lavapipe here). Each of the ⌈30/12⌉ = 3
/// passes rounds twice — its own output to half, then the blended sum — by at most half an
/// ulp of the final value's binade each (partial sums are no larger), and a half-float ulp is
/// at most 2⁻¹⁰ of the value: 3 · 2 · ½ · 2⁻¹⁰ ≈ 2.9·10⁻³, plus f32 reassociation.
const MULTIPASS_TOL: f32 = 3e-3;

#[test]
fn paper_multipass_adds_up_to_the_single_pass() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 30);
    let s = sphere_on_ground();
    let single = render(&ctx, &s, &lighting, options(ShadowMode::Paper));
    let multi_options = RendererOptions {
        mode: RenderMode::PaperMultipass,
        ..options(ShadowMode::Paper)
    };
    let multi = render(&ctx, &s, &lighting, multi_options);
    let shading = |f: &Frame| {
        f.passes
            .iter()
            .find(|p| p.name == "shading")
            .unwrap()
            .passes
    };
    assert_eq!(shading(&single), 1);
    assert_eq!(shading(&multi), 3);
    for (a, b) in single.image.data.iter().zip(&multi.image.data) {
        let tol = MULTIPASS_TOL * a.max_element() + 1e-6;
        assert!(
            (*a - *b).abs().max_element() <= tol,
            "single {a} vs multi {b}"
        );
    }
}

/// Atlas vs per-layer depth views: the same depths, rasterised through a different (tile)
/// transform, so depths may differ in the last bits; the VSM test is continuous in them.
const STRATEGY_TOL: f32 = 1e-3;

#[test]
fn shadow_strategies_render_the_same_picture() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let s = sphere_on_ground();
    let mut frames = Vec::new();
    for strategy in ShadowStrategy::ALL {
        let o = RendererOptions {
            strategy,
            ..options(ShadowMode::Paper)
        };
        frames.push(render(&ctx, &s, &lighting, o));
    }
    let depth = |f: &Frame| {
        f.passes
            .iter()
            .find(|p| p.name == "shadow render")
            .unwrap()
            .passes
    };
    assert_eq!(
        ShadowStrategy::ALL,
        [ShadowStrategy::Atlas, ShadowStrategy::PerLayer]
    );
    assert_eq!(depth(&frames[0]), 1, "atlas: one page for 12 maps");
    assert_eq!(depth(&frames[1]), 12, "per-layer: one pass per map");
    let mean = frames[0]
        .image
        .data
        .iter()
        .map(|c| c.max_element())
        .sum::<f32>()
        / frames[0].image.data.len() as f32;
    let d = mean_abs_difference(&frames[0].image, &frames[1].image);
    assert!(
        d <= STRATEGY_TOL * mean,
        "mean difference {d} (mean {mean})"
    );
}

#[test]
fn update_mesh_equals_building_the_deformed_scene() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, pemlight_core::env::default_environment(FACE), 12);
    let small = |mut s: Scene| {
        s.camera.width = IMAGE;
        s.camera.height = IMAGE;
        s
    };
    let s0 = small(pemlight_core::scene::default_scene(0.0));
    let s1 = small(pemlight_core::scene::default_scene(1.0));
    let mut renderer = Renderer::new(&ctx, &s0, &lighting, options(ShadowMode::Paper)).unwrap();
    let f0 = renderer.render(&ctx).unwrap();
    for (i, m) in s1.meshes.iter().enumerate() {
        renderer.update_mesh(i, &m.positions, &m.normals).unwrap();
    }
    let f1 = renderer.render(&ctx).unwrap();
    let direct = render(&ctx, &s1, &lighting, options(ShadowMode::Paper));
    assert_ne!(f0.image, f1.image, "the default scene deforms");
    assert_eq!(f1.image, direct.image, "updating equals rebuilding");
}

#[test]
fn output_is_deterministic() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let s = sphere_on_ground();
    let mut renderer = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Paper)).unwrap();
    let a = renderer.render(&ctx).unwrap().image;
    let b = renderer.render(&ctx).unwrap().image;
    let c = render(&ctx, &s, &lighting, options(ShadowMode::Paper)).image;
    assert_eq!(a, b, "same renderer, two frames");
    assert_eq!(a, c, "a second renderer");
    assert!(a.data.iter().all(|p| p.is_finite()));
}

#[test]
fn stats_report_passes_and_memory() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let s = sphere_on_ground();
    let mut renderer = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Paper)).unwrap();
    let frames = vec![
        renderer.render(&ctx).unwrap(),
        renderer.render(&ctx).unwrap(),
    ];
    let stats = renderer.stats(&ctx, &lighting, &frames);
    assert_eq!(stats.lights, 12);
    assert_eq!((stats.width, stats.height), (IMAGE, IMAGE));
    assert_eq!(stats.triangles, s.triangle_count());
    assert_eq!(stats.frames, 2);
    let names: Vec<&str> = stats.passes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "shadow render",
            "shadow blur",
            "depth pre-pass",
            "shading",
            "read-back"
        ]
    );
    assert!(stats.passes.iter().all(|p| p.ms >= 0.0 && p.ms.is_finite()));
    let m = &stats.memory;
    assert_eq!(m.pems, lighting.pems.bytes());
    // 12 moments layers of 64² Rg32Float at least.
    assert!(m.shadow_maps >= 12 * 64 * 64 * 8);
    // Colour (16 B) and depth (4 B) per pixel at least.
    assert!(m.frame_buffers >= (IMAGE * IMAGE * 20) as u64);
    assert_eq!(
        m.total,
        m.pems + m.shadow_maps + m.frame_buffers + m.geometry + m.environment + m.uniforms
    );
    let json = serde_json::to_value(&stats).unwrap();
    assert_eq!(json["shadows"], "paper");
    let source = json["passes"][0]["source"].as_str();
    assert!(
        matches!(source, Some("gpu-timestamp" | "wall-clock")),
        "{source:?}"
    );
}
