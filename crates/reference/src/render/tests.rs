//! Known-answer tests of the reference renderer (pbrt style): white furnace, a single bright
//! texel computed on paper, a hard shadow, determinism, MIS against each single strategy.

use super::*;
use crate::test_scenes::{camera, floor, material, scene, sphere};
use pemlight_core::cube::Face;
use pemlight_core::scene::Camera;
use pemlight_core::scene::ShadowRole;

/// Standard errors of the mean allowed between a Monte Carlo mean over many pixels and its
/// known answer. Such a mean is Gaussian to good accuracy (hundreds of independent pixels);
/// 5σ has a false-alarm probability of 6e-7 per check, while a bias of a few percent (a
/// missing MIS weight, a wrong pdf) exceeds it many times over at these sample counts.
pub(super) const K_SIGMA: f64 = 5.0;

/// Pixels pooled into one block of the z-score check. 16 pixels of ≥ 16 samples pool
/// ≥ 256 samples, enough for a block mean to be close to Gaussian even where single samples
/// are very skewed (environment-only sampling of a glossy lobe: most samples zero, a few
/// large), which makes per-pixel z-scores at these sample counts meaningless.
const BLOCK: usize = 16;

/// Largest root-mean-square block z-score `(mean − expected)/σ̂_mean` accepted. For an
/// unbiased estimator the block z-scores are close to N(0, 1), so over the 25–60 blocks of
/// these tests their RMS is 1 ± 0.15; 1.5 is more than three of those spreads away, and a
/// bias of 1.5σ in every block (which a mean over the whole image could average away where
/// it changes sign) raises the RMS to 1.8.
const Z_RMS_MAX: f64 = 1.5;

/// Rounding of a deterministic f32 estimate (sums of a few f32 products of values ≤ 1):
/// relative.
pub(super) const F32_REL: f32 = 1e-5;

/// A pixel with its known answer: the expectation lies in `[lo, hi]` (equal bounds for an
/// exact answer; an interval where only bounds are known on paper).
pub(super) struct Expect {
    pub pixel: usize,
    pub lo: Vec3,
    pub hi: Vec3,
}

/// Mean value, mean bounds and standard error of the mean of one channel over `expects`.
fn pooled(out: &ReferenceImage, expects: &[Expect], c: usize) -> (f64, f64, f64, f64) {
    let (mut v, mut lo, mut hi, mut var) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for e in expects {
        v += out.image.data[e.pixel][c] as f64;
        lo += e.lo[c] as f64;
        hi += e.hi[c] as f64;
        var += (out.aovs.std_error.data[e.pixel][c] as f64).powi(2);
    }
    let n = expects.len() as f64;
    (v / n, lo / n, hi / n, var.sqrt() / n)
}

/// Checks that the mean over `expects` of the rendered values lies within [`K_SIGMA`]
/// standard errors of the mean of the known intervals, per channel; with `blocks`, also
/// that the RMS z-score of blocks of [`BLOCK`] pixels stays below [`Z_RMS_MAX`] (a block of
/// zero standard error must then be exact up to [`F32_REL`]).
pub(super) fn check(out: &ReferenceImage, expects: &[Expect], blocks: bool, what: &str) {
    assert!(expects.len() >= 50, "{what}: only {} pixels", expects.len());
    for c in 0..3 {
        let (v, lo, hi, sigma) = pooled(out, expects, c);
        let slack = K_SIGMA * sigma + F32_REL as f64 * hi.abs();
        assert!(
            v >= lo - slack && v <= hi + slack,
            "{what}: channel {c}: mean {v} outside [{lo}, {hi}] ± {slack} (σ {sigma})"
        );
        if !blocks {
            continue;
        }
        let mut z2 = 0.0f64;
        let chunks = expects.chunks_exact(BLOCK);
        let count = chunks.len();
        for (b, chunk) in chunks.enumerate() {
            let (v, lo, hi, sigma) = pooled(out, chunk, c);
            let outside = if v < lo {
                v - lo
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            if sigma > 0.0 {
                z2 += (outside / sigma).powi(2);
            } else {
                assert!(
                    outside.abs() <= F32_REL as f64 * hi.abs().max(1e-3),
                    "{what}: block {b} channel {c} = {v}, expected [{lo}, {hi}] exactly"
                );
            }
        }
        let z_rms = (z2 / count as f64).sqrt();
        assert!(
            z_rms < Z_RMS_MAX,
            "{what}: channel {c}: RMS block z-score {z_rms}"
        );
    }
}

/// Settings of the tests that check pixels against values on paper at the pixel centres:
/// the centre filter (the box filter has its own tests below).
pub(super) fn settings(spp: u32, strategy: Strategy) -> ReferenceSettings {
    ReferenceSettings {
        spp,
        seed: 1,
        threads: 0,
        show_background: true,
        strategy,
        visibility: true,
        pixel_filter: PixelFilter::Center,
    }
}

pub(super) const ALL: [Strategy; 3] = [
    Strategy::Mis,
    Strategy::EnvironmentOnly,
    Strategy::MaterialOnly,
];

/// View direction (towards the eye) at a hit pixel, from its AOV position.
pub(super) fn view_dir(cam: &Camera, out: &ReferenceImage, k: usize) -> Vec3 {
    (cam.origin - out.aovs.position.data[k]).normalize()
}

pub(super) fn hit_pixels(out: &ReferenceImage) -> impl Iterator<Item = usize> + '_ {
    (0..out.aovs.hit.len()).filter(|&k| out.aovs.hit[k])
}

fn furnace_camera() -> Camera {
    camera(Vec3::new(0.3, 0.4, 3.5), Vec3::ZERO, 40.0, 32, 32)
}

/// Largest angle (radians) between a vertex normal and its triangle's face normal.
fn max_normal_tilt(mesh: &Mesh) -> f32 {
    let mut worst = 0.0f32;
    for idx in &mesh.indices {
        let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
        let ng = (p1 - p0).cross(p2 - p0).normalize();
        for &i in idx {
            worst = worst.max(mesh.normals[i as usize].dot(ng).clamp(-1.0, 1.0).acos());
        }
    }
    worst
}

/// White furnace, diffuse: with L ≡ 1 and nothing in the way, the kd term is exactly kd.
/// On a faceted sphere (shading normals = face normals, a convex polyhedron) nothing is in
/// the way. On a smooth sphere the directions between the shading and the geometric
/// horizon hit the sphere itself; for a tilt δ they carry the cosine-weighted fraction
/// `(1 − cos δ)/2` (the lune between the two horizons projects onto the unit disk as the
/// region between a half-circle and a half-ellipse of semi-axis cos δ), so the expectation
/// lies in `[kd·(1 − (1 − cos δ_max)/2), kd]`.
#[test]
fn white_furnace_diffuse_sphere_is_kd() {
    let env = CubeMap::filled(4, Vec3::ONE);
    let kd = Vec3::new(0.8, 0.5, 0.2);
    let m = material(kd, Vec3::ZERO, 0.0);
    for smooth in [false, true] {
        let mesh = sphere(Vec3::ZERO, 1.0, 24, 48, smooth, m);
        let tilt = if smooth { max_normal_tilt(&mesh) } else { 0.0 };
        let occluded = (1.0 - tilt.cos()) / 2.0;
        let s = scene(vec![mesh], furnace_camera());
        let r = Renderer::new(&s, &env).unwrap();
        for strategy in ALL {
            let out = r.render(&settings(16, strategy)).unwrap();
            let expects: Vec<Expect> = hit_pixels(&out)
                .map(|pixel| Expect {
                    pixel,
                    lo: kd * (1.0 - occluded),
                    hi: kd,
                })
                .collect();
            let what = format!("furnace diffuse smooth={smooth} {strategy:?}");
            check(&out, &expects, true, &what);
            // Misses show the environment, exactly 1.
            let misses = (0..32 * 32).filter(|&k| !out.aovs.hit[k]);
            assert!(misses.clone().all(
                |k| out.image.data[k] == Vec3::ONE && out.aovs.std_error.data[k] == Vec3::ZERO
            ));
            assert!(misses.count() > 100, "{what}: the sphere fills the image");
        }
    }
}

/// White furnace, glossy, on a faceted sphere (closed) and on an open floor seen at grazing
/// angles (where nothing below the horizon blocks the lobe, so only the horizon clip of the
/// model removes it). For s = 1 the lobe above the horizon is
/// `∫_{n·ω>0} (1/π) max(0, r·ω) dω = (1 + cos α)/2` with α the angle between n and r, which
/// is the view angle (n·r = n·v): the clamped-cosine lobe loses the lune between the two
/// horizons, whose projection onto the plane normal to r has area (π/2)(1 − cos α). For
/// s = 10 only bounds are simple: directions below the horizon are at least π/2 − θ_v from
/// r, and the lobe's mass beyond angle β is cos^{s+1} β, so the expectation lies in
/// `ks·[1 − sin^{s+1} θ_v, 1]`.
#[test]
fn white_furnace_glossy_sphere_keeps_the_lobe_above_the_horizon() {
    let env = CubeMap::filled(4, Vec3::ONE);
    let ks = Vec3::new(0.7, 0.6, 0.5);
    let floor_cam = camera(
        Vec3::new(0.0, 0.5, 3.0),
        Vec3::new(0.0, 0.0, 0.0),
        40.0,
        32,
        32,
    );
    for (gloss, open) in [(0.0f32, false), (0.9, false), (0.0, true), (0.9, true)] {
        let s_exp = 1.0 / (1.0 - gloss);
        let m = material(Vec3::ZERO, ks, gloss);
        let (mesh, cam) = if open {
            (floor("floor", 20.0, 0.0, m), floor_cam)
        } else {
            (sphere(Vec3::ZERO, 1.0, 24, 48, false, m), furnace_camera())
        };
        let s = scene(vec![mesh], cam);
        let r = Renderer::new(&s, &env).unwrap();
        for strategy in ALL {
            let out = r.render(&settings(16, strategy)).unwrap();
            let expects: Vec<Expect> = hit_pixels(&out)
                .map(|pixel| {
                    let cos_v = out.aovs.normal.data[pixel].dot(view_dir(&cam, &out, pixel));
                    if gloss == 0.0 {
                        let e = ks * (1.0 + cos_v) / 2.0;
                        Expect {
                            pixel,
                            lo: e,
                            hi: e,
                        }
                    } else {
                        let sin_v = (1.0 - cos_v * cos_v).max(0.0).sqrt();
                        Expect {
                            pixel,
                            lo: ks * (1.0 - sin_v.powf(s_exp + 1.0)),
                            hi: ks,
                        }
                    }
                })
                .collect();
            check(
                &out,
                &expects,
                true,
                &format!("furnace glossy g={gloss} open={open} {strategy:?}"),
            );
        }
    }
}

/// White furnace, mirror (g = 1): `ks·L(r) = ks` at every pixel of a faceted sphere (r
/// leaves the face outwards, so nothing occludes it), deterministically; misses are black
/// without the background.
#[test]
fn white_furnace_mirror_sphere_reflects_ks() {
    let env = CubeMap::filled(4, Vec3::ONE);
    let ks = Vec3::new(0.9, 0.4, 0.1);
    let mesh = sphere(
        Vec3::ZERO,
        1.0,
        24,
        48,
        false,
        material(Vec3::ZERO, ks, 1.0),
    );
    let s = scene(vec![mesh], furnace_camera());
    let mut set = settings(4, Strategy::Mis);
    set.show_background = false;
    let out = render(&s, &env, &set).unwrap();
    let mut hits = 0;
    for k in 0..out.image.data.len() {
        if out.aovs.hit[k] {
            hits += 1;
            let v = out.image.data[k];
            assert!((v - ks).abs().max_element() <= F32_REL, "pixel {k}: {v}");
            assert_eq!(out.aovs.std_error.data[k], Vec3::ZERO);
        } else {
            assert_eq!(out.image.data[k], Vec3::ZERO, "background pixel {k}");
        }
    }
    assert!(hits > 200, "{hits}");
}

/// A textured kd is the texture times kd (the loader's `Mesh::kd_at`), in the furnace.
#[test]
fn white_furnace_reads_the_kd_texture() {
    let env = CubeMap::filled(2, Vec3::ONE);
    let mut plane = floor(
        "textured",
        1.0,
        0.0,
        material(Vec3::splat(0.5), Vec3::ZERO, 0.0),
    );
    plane.uvs = vec![glam::Vec2::ZERO; 4];
    // Linear texels (the texture's colour space is data) give exact values.
    let texel = Vec3::new(1.0, 0.5, 0.25);
    let tex = pemlight_core::scene::texture::Texture::new(
        "texel",
        1,
        1,
        vec![[255, 128, 64, 255]],
        pemlight_core::scene::texture::ColorSpace::Linear,
    )
    .unwrap();
    let texel = texel * Vec3::new(1.0, 128.0 / 127.5, 64.0 / 63.75);
    plane.textures.base_color = Some(pemlight_core::scene::texture::TextureRef::new(
        std::sync::Arc::new(tex),
    ));
    let cam = camera(Vec3::new(0.0, 2.0, 1.0), Vec3::ZERO, 40.0, 12, 12);
    let s = scene(vec![plane], cam);
    // Cosine sampling of a white furnace over an unoccluded plane is exact per sample.
    let out = render(&s, &env, &settings(2, Strategy::MaterialOnly)).unwrap();
    let expected = 0.5 * texel;
    for k in hit_pixels(&out) {
        let v = out.image.data[k];
        assert!((v - expected).abs().max_element() <= F32_REL, "{v}");
    }
}

/// `G(a, b) = ∫_0^a ∫_0^b (1 + x² + y²)^{−2} dx dy`: the cosine-weighted solid angle of the
/// rectangle [0, a] × [0, b] on the plane at unit distance above the shading point (the
/// classic form factor from a differential area to a parallel rectangle, times π). Odd in
/// each argument, so rectangles anywhere follow by inclusion–exclusion.
fn corner_integral(a: f64, b: f64) -> f64 {
    let sa = (1.0 + a * a).sqrt();
    let sb = (1.0 + b * b).sqrt();
    0.5 * (a / sa * (b / sa).atan() + b / sb * (a / sb).atan())
}

/// `∫_P ω dω` over the spherical polygon with (unit) vertices `p`: Lambert's formula
/// `½ Σ θ_i û_i`, θ_i the arc of edge i and û_i the unit normal of its great circle, with the
/// orientation that points into the polygon.
fn vector_irradiance(p: &[glam::DVec3]) -> glam::DVec3 {
    let mut phi = glam::DVec3::ZERO;
    for i in 0..p.len() {
        let (a, b) = (p[i], p[(i + 1) % p.len()]);
        phi += 0.5 * a.dot(b).clamp(-1.0, 1.0).acos() * a.cross(b).normalize();
    }
    let centre: glam::DVec3 = p.iter().copied().sum();
    if phi.dot(centre) < 0.0 {
        -phi
    } else {
        phi
    }
}

/// Corners of texel (x, y) of the +Y face of a cube of `size`, as unit vectors, and its
/// face-coordinate rectangle.
pub(super) fn texel_on_top(x: usize, y: usize, size: usize) -> ([glam::DVec3; 4], [f64; 4]) {
    let f = |i: usize| 2.0 * i as f64 / size as f64 - 1.0;
    let (a0, a1, b0, b1) = (f(x), f(x + 1), f(y), f(y + 1));
    // +Y face: direction (a, 1, b).
    let c = |a: f64, b: f64| glam::DVec3::new(a, 1.0, b).normalize();
    (
        [c(a0, b0), c(a1, b0), c(a1, b1), c(a0, b1)],
        [a0, a1, b0, b1],
    )
}

/// Lambert's vector formula and the corner formula are two derivations of the same
/// integral; they must agree with each other and with brute-force quadrature.
#[test]
fn paper_formulas_for_a_texel_agree() {
    let (corners, [a0, a1, b0, b1]) = texel_on_top(5, 2, 8);
    let lambert = vector_irradiance(&corners).y;
    let corner = corner_integral(a1, b1) - corner_integral(a0, b1) - corner_integral(a1, b0)
        + corner_integral(a0, b0);
    let n = 400;
    let mut quad = 0.0;
    for i in 0..n {
        for j in 0..n {
            let a = a0 + (a1 - a0) * (i as f64 + 0.5) / n as f64;
            let b = b0 + (b1 - b0) * (j as f64 + 0.5) / n as f64;
            quad += (a1 - a0) * (b1 - b0) / (n * n) as f64 / (1.0 + a * a + b * b).powi(2);
        }
    }
    // Midpoint rule on 400² cells of a smooth integrand: error ~1e-7 relative.
    assert!(
        (lambert / corner - 1.0).abs() < 1e-9,
        "{lambert} vs {corner}"
    );
    assert!((quad / corner - 1.0).abs() < 1e-6, "{quad} vs {corner}");
}

/// The single bright texel of `size`-cube at (x, y) on +Y, of radiance `l0`.
pub(super) fn one_texel_env(size: usize, x: usize, y: usize, l0: Vec3) -> CubeMap {
    CubeMap::from_fn(size, |f, i, j| {
        if (f, i, j) == (Face::PosY, x, y) {
            l0
        } else {
            Vec3::ZERO
        }
    })
}

/// One bright texel (radiance L0 over the spherical rectangle P) above a plane: the diffuse
/// value is `kd·L0·(n·Φ)/π` with `Φ = ∫_P ω dω`, the same at every point (the light is at
/// infinity and nothing occludes it), and the glossy value for s = 1 is
/// `ks·L0·(r·Φ)/π` wherever all of P lies in front of r (true for these views).
#[test]
fn single_texel_lights_a_plane_as_computed_on_paper() {
    let l0 = Vec3::new(100.0, 80.0, 60.0);
    let env = one_texel_env(8, 5, 2, l0);
    let (corners, _) = texel_on_top(5, 2, 8);
    let phi = vector_irradiance(&corners);
    let cam = camera(
        Vec3::new(0.0, 2.5, 3.5),
        Vec3::new(0.0, 0.0, 0.3),
        50.0,
        32,
        24,
    );
    let kd = Vec3::new(0.6, 0.5, 0.4);
    let ks = Vec3::new(0.5, 0.7, 0.3);
    for (name, m) in [
        ("diffuse", material(kd, Vec3::ZERO, 0.0)),
        ("glossy", material(Vec3::ZERO, ks, 0.0)),
    ] {
        let s = scene(vec![floor("floor", 4.0, 0.0, m)], cam);
        let r = Renderer::new(&s, &env).unwrap();
        for strategy in ALL {
            let out = r.render(&settings(256, strategy)).unwrap();
            let expects: Vec<Expect> = hit_pixels(&out)
                .map(|pixel| {
                    let n = out.aovs.normal.data[pixel];
                    assert_eq!(n, Vec3::Y);
                    let e = if name == "diffuse" {
                        kd * l0 * (phi.y as f32 / std::f32::consts::PI)
                    } else {
                        let v = view_dir(&cam, &out, pixel).as_dvec3();
                        let rr = 2.0 * v.y * glam::DVec3::Y - v;
                        assert!(corners.iter().all(|c| c.dot(rr) > 0.0));
                        ks * l0 * (rr.dot(phi) / std::f64::consts::PI) as f32
                    };
                    Expect {
                        pixel,
                        lo: e,
                        hi: e,
                    }
                })
                .collect();
            // Material-only sampling finds the small texel in ~1 % of its samples, too
            // rarely for block standard errors; its mean over all pixels is still checked.
            let blocks = strategy != Strategy::MaterialOnly;
            check(
                &out,
                &expects,
                blocks,
                &format!("texel {name} {strategy:?}"),
            );
        }
    }
}

/// A square occluder at height 1 above a plane, lit by one texel: points whose whole view
/// of the texel is blocked are exactly black, points that see all of it get the analytic
/// value. For the texel's rectangle [a0, a1] × [b0, b1] on +Y, a point p sees the texel
/// through the points (p.x + h·a, p.z + h·b) of the occluder's plane at height h, so the
/// classification is exact rectangle geometry.
#[test]
fn occluder_casts_a_black_shadow() {
    let l0 = Vec3::new(50.0, 50.0, 50.0);
    let (tx, ty) = (4, 4);
    let env = one_texel_env(8, tx, ty, l0);
    let (corners, [a0, a1, b0, b1]) = texel_on_top(tx, ty, 8);
    let phi = vector_irradiance(&corners);
    let kd = Vec3::splat(0.7);
    let (h, half) = (1.0f64, 0.5f64);
    let occluder = floor(
        "occluder",
        half as f32,
        h as f32,
        material(kd, Vec3::ZERO, 0.0),
    );
    let ground = floor("ground", 3.0, 0.0, material(kd, Vec3::ZERO, 0.0));
    // From −Z the camera sees under the occluder's shadow.
    let cam = camera(Vec3::new(0.0, 5.0, -4.0), Vec3::ZERO, 30.0, 64, 48);
    let s = scene(vec![occluder, ground], cam);
    let out = render(&s, &env, &settings(64, Strategy::Mis)).unwrap();
    // Distance (m) kept from the shadow's edges: pixel positions are exact to ~1e-6 m and
    // the shadow-ray offset is 1e-4 m.
    const MARGIN: f64 = 1e-3;
    let inside =
        |lo: f64, hi: f64, p: f64| p + h * lo >= -half + MARGIN && p + h * hi <= half - MARGIN;
    let apart =
        |lo: f64, hi: f64, p: f64| p + h * lo > half + MARGIN || p + h * hi < -half - MARGIN;
    let (mut shadowed, mut lit) = (0, Vec::new());
    for k in hit_pixels(&out) {
        let p = out.aovs.position.data[k].as_dvec3();
        if p.y > 0.5 {
            continue; // the occluder itself
        }
        if inside(a0, a1, p.x) && inside(b0, b1, p.z) {
            shadowed += 1;
            assert_eq!(out.image.data[k], Vec3::ZERO, "shadowed pixel {k} at {p}");
        } else if apart(a0, a1, p.x) || apart(b0, b1, p.z) {
            let e = kd * l0 * (phi.y as f32 / std::f32::consts::PI);
            lit.push(Expect {
                pixel: k,
                lo: e,
                hi: e,
            });
        }
    }
    assert!(shadowed >= 30, "only {shadowed} fully shadowed pixels");
    check(&out, &lit, true, "lit around the occluder");

    // Without visibility (`--no-visibility`) the shadow is gone: every ground pixel, under
    // the occluder or not, is the unshadowed value on paper, and no shadow ray is traced.
    let open = render(
        &s,
        &env,
        &ReferenceSettings {
            visibility: false,
            ..settings(64, Strategy::Mis)
        },
    )
    .unwrap();
    let e = kd * l0 * (phi.y as f32 / std::f32::consts::PI);
    // Every ground pixel at the unshadowed value.
    let unshadowed_ground = |out: &ReferenceImage| -> Vec<Expect> {
        hit_pixels(out)
            .filter(|&k| out.aovs.position.data[k].y < 0.5)
            .map(|k| Expect {
                pixel: k,
                lo: e,
                hi: e,
            })
            .collect()
    };
    let all = unshadowed_ground(&open);
    assert!(all.len() > shadowed, "{} ground pixels", all.len());
    check(&open, &all, true, "unshadowed ground");
    assert_eq!(open.stats.shadow_rays, 0);

    // Shadow roles: a receiver-only occluder casts nothing, and a caster-only ground
    // receives nothing; either way the ground is the unshadowed value everywhere.
    for (occluder_role, ground_role) in [
        (ShadowRole::Receiver, ShadowRole::Both),
        (ShadowRole::Both, ShadowRole::Caster),
    ] {
        let mut s = s.clone();
        s.meshes[0].shadows = occluder_role;
        s.meshes[1].shadows = ground_role;
        let out = render(&s, &env, &settings(64, Strategy::Mis)).unwrap();
        let all = unshadowed_ground(&out);
        check(
            &out,
            &all,
            true,
            &format!("ground with roles {occluder_role:?}, {ground_role:?}"),
        );
    }
}

/// The same seed gives a bit-identical image (and AOVs) on any number of threads; another
/// seed gives another image.
#[test]
fn same_seed_gives_the_same_image_on_any_thread_count() {
    let env = CubeMap::from_fn(4, |f, x, y| {
        Vec3::new(0.2 + x as f32, 0.5 + y as f32, 1.0 + f.index() as f32)
    });
    let m = material(Vec3::splat(0.5), Vec3::splat(0.3), 0.6);
    let s = scene(
        vec![
            sphere(Vec3::new(0.0, 1.0, 0.0), 0.8, 12, 24, true, m),
            floor("floor", 3.0, 0.0, m),
        ],
        camera(
            Vec3::new(0.5, 2.0, 4.0),
            Vec3::new(0.0, 0.8, 0.0),
            45.0,
            24,
            16,
        ),
    );
    let r = Renderer::new(&s, &env).unwrap();
    for filter in [PixelFilter::Center, PixelFilter::Box] {
        let run = |threads: usize, seed: u64| {
            let mut set = settings(8, Strategy::Mis);
            set.threads = threads;
            set.seed = seed;
            set.pixel_filter = filter;
            r.render(&set).unwrap()
        };
        let bits = |img: &RgbImage| -> Vec<[u32; 3]> {
            img.data
                .iter()
                .map(|c| c.to_array().map(f32::to_bits))
                .collect()
        };
        let one = run(1, 9);
        for threads in [2, 3] {
            let other = run(threads, 9);
            assert_eq!(
                bits(&one.image),
                bits(&other.image),
                "{filter:?}, {threads} threads"
            );
            assert_eq!(bits(&one.aovs.std_error), bits(&other.aovs.std_error));
            assert_eq!(one.aovs.hit, other.aovs.hit);
            assert_eq!(one.aovs.coverage, other.aovs.coverage);
            assert_eq!(one.stats.rays_traced, other.stats.rays_traced);
        }
        assert_ne!(bits(&one.image), bits(&run(1, 10).image));
    }
}

/// Rounding allowed on a box-filtered edge pixel's coverage beyond its Monte Carlo error:
/// the covered area is integrated on 2000 rows (error below 10⁻⁶) and the rays are f32.
const COVERAGE_ROUNDING: f64 = 1e-4;

/// The box filter: a pixel cut by the straight edge of a flat, uniformly lit quad converges
/// to the quad's value times the pixel's covered area (on paper: the area of the pixel
/// square left of the edge's line), and its coverage AOV to that area; the centre filter
/// gives 0 or 1. Misses are black, and cosine sampling under radiance 1 makes every hit
/// sample exactly kd, so the value is kd times the coverage. The bound on
/// |coverage − area| is 4σ of i.i.d. samples, 4·√(a(1−a)/spp), plus 1/8: stratified on an
/// 8×8 grid, only the strata the line crosses are random, so the error is smaller still.
#[test]
fn box_filter_converges_to_the_covered_area() {
    // The quad x ≤ 0.02 + y/16 in the plane z = 0, seen head-on from (0, 0, 3): the plane is
    // parallel to the image, so the edge is a straight line in pixels.
    let edge = |y: f32| 0.02 + y / 16.0;
    let m = material(Vec3::splat(0.5), Vec3::ZERO, 0.0);
    let quad = Mesh::new(
        "edge quad",
        vec![
            Vec3::new(-20.0, -20.0, 0.0),
            Vec3::new(edge(-20.0), -20.0, 0.0),
            Vec3::new(edge(20.0), 20.0, 0.0),
            Vec3::new(-20.0, 20.0, 0.0),
        ],
        vec![Vec3::Z; 4],
        vec![[0, 1, 2], [0, 2, 3]],
        m,
    );
    let (w, h) = (16u32, 16u32);
    let cam = camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 30.0, w, h);
    let s = scene(vec![quad], cam);
    // Constant radiance 1: the diffuse value is kd everywhere on the quad, exactly.
    let env = CubeMap::filled(4, Vec3::ONE);
    let r = Renderer::new(&s, &env).unwrap();
    let spp = 64;
    let boxed = r
        .render(&ReferenceSettings {
            show_background: false,
            pixel_filter: PixelFilter::Box,
            ..settings(spp, Strategy::MaterialOnly)
        })
        .unwrap();
    let centre = r
        .render(&ReferenceSettings {
            show_background: false,
            ..settings(spp, Strategy::MaterialOnly)
        })
        .unwrap();
    // The edge in pixels: where the camera's rays meet the plane z = 0.
    let to_pixel = |y_world: f32| {
        // Head-on, a ray's point on the plane is affine in the pixel position: invert it
        // from the points of pixels (0, 0), (1, 0) and (0, 1).
        let target = Vec3::new(edge(y_world), y_world, 0.0);
        let (o, d0) = cam.ray(0.0, 0.0);
        let (_, dx) = cam.ray(1.0, 0.0);
        let (_, dy) = cam.ray(0.0, 1.0);
        let at = |d: Vec3| o + d * (-o.z / d.z);
        let (p0, px, py) = (at(d0), at(dx), at(dy));
        (
            (target.x - p0.x) / (px.x - p0.x),
            (target.y - p0.y) / (py.y - p0.y),
        )
    };
    let (a, b) = (to_pixel(-1.0), to_pixel(1.0));
    let area = |i: u32, j: u32| {
        let rows = 2000;
        let mut sum = 0.0f64;
        for k in 0..rows {
            let y = j as f64 + (k as f64 + 0.5) / rows as f64;
            let t = (y - a.1 as f64) / (b.1 - a.1) as f64;
            let x = a.0 as f64 + t * (b.0 - a.0) as f64;
            sum += (x - i as f64).clamp(0.0, 1.0);
        }
        sum / rows as f64
    };
    let mut cut = 0;
    for j in 0..h {
        for i in 0..w {
            let k = (j * w + i) as usize;
            let a = area(i, j);
            let cov = boxed.aovs.coverage[k] as f64;
            let value = boxed.image.data[k].x as f64 / 0.5;
            let tol = 4.0 * (a * (1.0 - a) / spp as f64).sqrt() + 1.0 / 8.0 + COVERAGE_ROUNDING;
            assert!(
                (cov - a).abs() <= tol,
                "({i}, {j}): coverage {cov}, area {a}"
            );
            // The radiance of a hit is exactly kd, of a miss 0: the value is the coverage.
            assert!(
                (value - cov).abs() < 1e-5,
                "({i}, {j}): value {value}, coverage {cov}"
            );
            assert_eq!(boxed.aovs.hit[k], cov >= 0.5);
            let c = centre.aovs.coverage[k];
            assert!(c == 0.0 || c == 1.0);
            assert_eq!(centre.aovs.hit[k], c == 1.0);
            if a > 0.05 && a < 0.95 {
                cut += 1;
                assert!(
                    cov > 0.0 && cov < 1.0,
                    "({i}, {j}): area {a}, coverage {cov}"
                );
            }
        }
    }
    assert!(cut >= 8, "the edge cuts {cut} pixels");
    // The box filter traces spp + 1 primary rays a pixel, the centre filter one.
    assert_eq!(boxed.stats.primary_rays, (w * h) as u64 * (spp as u64 + 1));
    assert_eq!(centre.stats.primary_rays, (w * h) as u64);
}

/// The jitter is stratified: with a square spp every stratum of the grid holds exactly one
/// sample, and every position lies in the pixel square.
#[test]
fn jitter_fills_each_stratum_once() {
    let spp = 16;
    let mut seen = [false; 16];
    for k in 0..spp {
        let (u, v) = jitter(k, spp, 0.999, 0.0);
        assert!((0.0..1.0).contains(&u) && (0.0..1.0).contains(&v));
        let cell = (v * 4.0) as usize * 4 + (u * 4.0) as usize;
        assert!(!seen[cell], "sample {k} in a filled stratum");
        seen[cell] = true;
    }
    // 10 samples: a 3×3 grid and one uniform sample.
    assert_eq!(jitter(9, 10, 0.3, 0.7), (0.3, 0.7));
    assert_eq!(jitter(4, 10, 0.5, 0.5), (0.5, 0.5));
}

/// MIS, environment-only and material-only sampling estimate the same integral: their
/// means agree within noise over every 8×8 block of a scene with occlusion, glossy and
/// diffuse materials and a structured environment.
#[test]
fn mis_agrees_with_each_single_strategy() {
    let env = CubeMap::from_fn(8, |f, x, y| match (f, x, y) {
        (Face::PosY, 5..=6, 2..=3) => Vec3::new(40.0, 35.0, 30.0),
        (Face::PosX, 3, 1..=2) => Vec3::new(2.0, 6.0, 12.0),
        (Face::NegY, _, _) => Vec3::splat(0.05),
        _ => Vec3::new(0.3, 0.5, 0.9) * (1.0 + 0.1 * x as f32),
    });
    let s = scene(
        vec![
            sphere(
                Vec3::new(0.0, 0.7, 0.0),
                0.6,
                16,
                32,
                true,
                material(Vec3::splat(0.3), Vec3::splat(0.5), 0.8),
            ),
            floor(
                "floor",
                3.0,
                0.0,
                material(Vec3::new(0.5, 0.4, 0.3), Vec3::splat(0.2), 0.5),
            ),
        ],
        camera(
            Vec3::new(0.4, 1.8, 3.0),
            Vec3::new(0.0, 0.5, 0.0),
            45.0,
            32,
            24,
        ),
    );
    let r = Renderer::new(&s, &env).unwrap();
    let mis = r.render(&settings(64, Strategy::Mis)).unwrap();
    for strategy in [Strategy::EnvironmentOnly, Strategy::MaterialOnly] {
        let other = r.render(&settings(64, strategy)).unwrap();
        for (bx, by) in (0..4).flat_map(|x| (0..3).map(move |y| (x, y))) {
            let pixels: Vec<usize> = (0..8)
                .flat_map(|dy| (0..8).map(move |dx| (by * 8 + dy) * 32 + bx * 8 + dx))
                .collect();
            for c in 0..3 {
                let (mut d, mut var) = (0.0f64, 0.0f64);
                for &k in &pixels {
                    d += (mis.image.data[k][c] - other.image.data[k][c]) as f64;
                    var += (mis.aovs.std_error.data[k][c] as f64).powi(2)
                        + (other.aovs.std_error.data[k][c] as f64).powi(2);
                }
                let n = pixels.len() as f64;
                let (d, sigma) = (d / n, var.sqrt() / n);
                assert!(
                    d.abs() <= K_SIGMA * sigma + 1e-6,
                    "{strategy:?} block ({bx}, {by}) channel {c}: MIS − other = {d}, σ {sigma}"
                );
            }
        }
    }
}

/// AOVs are taken at the exact pixel centres: the position is the intersection of
/// `camera.ray(i + ½, j + ½)` with the plane, and the normal is the interpolated vertex
/// normal flipped towards the viewer.
#[test]
fn aovs_sit_at_pixel_centres_with_interpolated_two_sided_normals() {
    // One big triangle in the plane z = 0 with three different vertex normals.
    let normals = [
        Vec3::new(0.3, 0.0, 1.0).normalize(),
        Vec3::new(-0.2, 0.4, 1.0).normalize(),
        Vec3::new(0.0, -0.5, 1.0).normalize(),
    ];
    let p = [
        Vec3::new(-4.0, -3.0, 0.0),
        Vec3::new(4.0, -3.0, 0.0),
        Vec3::new(0.0, 4.0, 0.0),
    ];
    let mesh = Mesh::new(
        "triangle",
        p.to_vec(),
        normals.to_vec(),
        vec![[0, 1, 2]],
        material(Vec3::splat(0.5), Vec3::ZERO, 0.0),
    );
    let env = CubeMap::filled(2, Vec3::ONE);
    // Seen from the front (+Z) and from behind (−Z): behind, the normal flips.
    for (z, sign) in [(3.0f32, 1.0f32), (-3.0, -1.0)] {
        let cam = camera(Vec3::new(0.2, 0.1, z), Vec3::ZERO, 60.0, 16, 12);
        let s = scene(vec![mesh.clone()], cam);
        let out = render(&s, &env, &settings(1, Strategy::Mis)).unwrap();
        let mut checked = 0;
        for j in 0..12 {
            for i in 0..16 {
                let k = j * 16 + i;
                let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
                let t = -o.z / d.z;
                let x = o + t * d;
                // Barycentrics of x in the triangle (z = 0), on paper: solve
                // x = p0 + b1 (p1 − p0) + b2 (p2 − p0) in the plane.
                let (e1, e2, q) = (p[1] - p[0], p[2] - p[0], x - p[0]);
                let det = e1.x * e2.y - e1.y * e2.x;
                let b1 = (q.x * e2.y - q.y * e2.x) / det;
                let b2 = (e1.x * q.y - e1.y * q.x) / det;
                let inside = b1 > 1e-3 && b2 > 1e-3 && b1 + b2 < 1.0 - 1e-3;
                if !inside {
                    continue;
                }
                assert!(out.aovs.hit[k]);
                // f32 ray–plane intersection at ~3 m: a few ulps of 3.
                let pos = out.aovs.position.data[k];
                assert!((pos - x).length() < 1e-5, "pixel ({i}, {j}): {pos} vs {x}");
                let n = (normals[0] * (1.0 - b1 - b2) + normals[1] * b1 + normals[2] * b2)
                    .normalize()
                    * sign;
                // Barycentric rounding moves the normal by ~1e-6.
                let got = out.aovs.normal.data[k];
                assert!((got - n).length() < 1e-5, "pixel ({i}, {j}): {got} vs {n}");
                checked += 1;
            }
        }
        assert!(checked > 50, "{checked}");
    }
}

/// Statistics count what was traced: with material-only sampling of a diffuse furnace
/// every sample of a hit pixel casts exactly one shadow ray; progress reaches every row.
#[test]
fn statistics_and_progress_count_the_work() {
    let env = CubeMap::filled(2, Vec3::ONE);
    let s = scene(
        vec![sphere(
            Vec3::ZERO,
            1.0,
            8,
            16,
            false,
            material(Vec3::ONE, Vec3::ZERO, 0.0),
        )],
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 50.0, 20, 10),
    );
    let r = Renderer::new(&s, &env).unwrap();
    let rows = AtomicUsize::new(0);
    let last = AtomicUsize::new(0);
    let out = r
        .render_with_progress(&settings(5, Strategy::MaterialOnly), &|p| {
            assert_eq!(p.rows_total, 10);
            rows.fetch_add(1, Ordering::Relaxed);
            last.fetch_max(p.rows_done, Ordering::Relaxed);
        })
        .unwrap();
    let hits = out.aovs.hit.iter().filter(|&&h| h).count() as u64;
    assert!(hits > 20);
    assert_eq!(out.stats.primary_rays, 200);
    assert_eq!(out.stats.shadow_rays, hits * 5);
    assert_eq!(out.stats.rays_traced, 200 + hits * 5);
    assert_eq!(out.stats.triangles, s.triangle_count());
    assert!(out.stats.rays_per_second > 0.0);
    assert_eq!(rows.load(Ordering::Relaxed), 10);
    assert_eq!(last.load(Ordering::Relaxed), 10);
}

/// One sample per pixel has no estimate of its spread.
#[test]
fn one_sample_has_no_standard_error() {
    let env = CubeMap::filled(2, Vec3::ONE);
    let s = scene(
        vec![floor(
            "floor",
            1.0,
            0.0,
            material(Vec3::ONE, Vec3::ZERO, 0.0),
        )],
        camera(Vec3::new(0.0, 2.0, 1.0), Vec3::ZERO, 40.0, 4, 4),
    );
    let out = render(&s, &env, &settings(1, Strategy::Mis)).unwrap();
    let k = hit_pixels(&out).next().unwrap();
    assert!(out.aovs.std_error.data[k].is_nan());
}

#[test]
fn bad_inputs_are_errors_naming_the_culprit() {
    let env = CubeMap::filled(2, Vec3::ONE);
    let cam = camera(Vec3::new(0.0, 2.0, 1.0), Vec3::ZERO, 40.0, 4, 4);
    let good = floor("floor", 1.0, 0.0, material(Vec3::ONE, Vec3::ZERO, 0.0));

    let s = scene(vec![good.clone()], cam);
    let e = render(&s, &env, &settings(0, Strategy::Mis)).unwrap_err();
    assert!(
        matches!(e, ReferenceError::Setting { name: "spp", .. }),
        "{e}"
    );

    let mut bad = good.clone();
    bad.name = "broken.obj".into();
    bad.indices.push([0, 1, 7]);
    let e = render(&scene(vec![bad], cam), &env, &settings(1, Strategy::Mis)).unwrap_err();
    assert!(
        e.to_string().contains("broken.obj") && e.to_string().contains("7"),
        "{e}"
    );

    let mut bad = good.clone();
    bad.normals.pop();
    let e = render(&scene(vec![bad], cam), &env, &settings(1, Strategy::Mis)).unwrap_err();
    assert!(matches!(e, ReferenceError::Mesh { .. }), "{e}");

    let mut bad = good.clone();
    bad.material = pemlight_core::scene::Material::phong(Vec3::splat(0.5), Vec3::ZERO, 1.5);
    let e = render(&scene(vec![bad], cam), &env, &settings(1, Strategy::Mis)).unwrap_err();
    assert!(e.to_string().contains("gloss"), "{e}");

    let mut bad = good.clone();
    bad.positions[2].x = f32::NAN;
    let e = render(&scene(vec![bad], cam), &env, &settings(1, Strategy::Mis)).unwrap_err();
    assert!(e.to_string().contains("vertex 2"), "{e}");

    let mut c = cam;
    c.target = c.origin;
    let e = render(
        &scene(vec![good.clone()], c),
        &env,
        &settings(1, Strategy::Mis),
    )
    .unwrap_err();
    assert!(matches!(e, ReferenceError::Camera(_)), "{e}");
    let mut c = cam;
    c.width = 0;
    let e = render(
        &scene(vec![good.clone()], c),
        &env,
        &settings(1, Strategy::Mis),
    )
    .unwrap_err();
    assert!(matches!(e, ReferenceError::Camera(_)), "{e}");

    let mut bad_env = env.clone();
    bad_env.data[3] = Vec3::new(-1.0, 0.0, 0.0);
    let e = render(&s, &bad_env, &settings(1, Strategy::Mis)).unwrap_err();
    assert!(matches!(e, ReferenceError::Environment(_)), "{e}");
}

/// An empty scene shows the environment (or black) and traces only primary rays.
#[test]
fn empty_scene_shows_the_background() {
    let env = CubeMap::from_fn(2, |f, _, _| Vec3::splat(f.index() as f32));
    let cam = camera(Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), 60.0, 8, 8);
    let s = scene(vec![], cam);
    let out = render(&s, &env, &settings(2, Strategy::Mis)).unwrap();
    for j in 0..8 {
        for i in 0..8 {
            let (_, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
            assert_eq!(out.image.get(i, j), env.sample_nearest(d));
        }
    }
    assert_eq!(out.stats.rays_traced, 64);
}
