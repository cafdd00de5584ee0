//! Known-answer tests of the glTF model in the reference renderer: white furnaces per lobe
//! against the albedo tables, the three strategies against each other, normal textures,
//! alpha masks, the occlusion texture's rule, emission, bad factors and determinism.

use super::gltf::{alpha_keeps, DIFFUSE, LOBES, SHEEN, SPECULAR};
use super::tests::{
    check, hit_pixels, one_texel_env, settings, texel_on_top, view_dir, Expect, ALL, F32_REL,
    K_SIGMA,
};
use super::*;
use crate::test_scenes::{camera, floor, material, pbr, quad, scene, sphere, texture, with_uvs};
use pemlight_core::cube::Face;
use pemlight_core::model::tables::albedo_tables;
use pemlight_core::scene::material::{AlphaMode, Material, Pbr};
use pemlight_core::scene::texture::ColorSpace;
use pemlight_core::scene::Camera;

/// Relative tolerance on a lobe's tabulated albedo. The tables hold 32 × 32 nodes and are
/// read by bilinear interpolation; against the same integrals at 65 536 samples, at the
/// views and roughness of these tests (n·v ≥ [`MIN_MU`]), their error measured at most
/// 4.7·10⁻³ relative on the specular lobe (where `(1 − μ)⁵` bends between nodes), 1.3·10⁻³ on
/// the sheen and 2·10⁻⁵ on the diffuse Fresnel weight. 10⁻² keeps a factor of two; a wrong
/// Fresnel, masking or density is off by several percent at least.
const TABLE_REL: f32 = 1e-2;
/// Absolute tolerance beside [`TABLE_REL`]: the sheen of roughness 0.3 seen near the normal
/// reflects ~10⁻³, where the table's error measured 1.2·10⁻⁴ absolute.
const TABLE_ABS: f32 = 2e-4;
/// The grazing views below this `n·v` are left out of the furnace checks: the tables'
/// interpolation error grows towards μ = 0.
const MIN_MU: f32 = 0.2;

/// The lobe mask keeping lobe `i` only.
fn only(i: usize) -> [bool; LOBES] {
    std::array::from_fn(|k| k == i)
}

/// A glTF material from its factors.
fn gltf(p: Pbr) -> Material {
    Material::Pbr(p)
}

/// Two views of an open floor (nothing below it blocks a lobe): a low one (n·v from about 0.2
/// to 0.6) and a high one (n·v from about 0.8 to 1).
fn furnace_cameras() -> [Camera; 2] {
    [
        camera(
            Vec3::new(0.0, 1.0, 3.0),
            Vec3::new(0.0, 0.0, 0.3),
            50.0,
            24,
            24,
        ),
        camera(Vec3::new(0.0, 3.0, 0.8), Vec3::ZERO, 50.0, 24, 24),
    ]
}

/// The pixels of `out` that see the floor at n·v ≥ [`MIN_MU`], each with the interval
/// `albedo(μ) · (1 ± TABLE_REL) ± TABLE_ABS`.
fn furnace_expects(
    out: &ReferenceImage,
    cam: &Camera,
    albedo: &dyn Fn(f32) -> Vec3,
) -> Vec<Expect> {
    hit_pixels(out)
        .filter_map(|pixel| {
            let mu = out.aovs.normal.data[pixel].dot(view_dir(cam, out, pixel));
            (mu >= MIN_MU).then(|| {
                let e = albedo(mu);
                let tol = e * TABLE_REL + Vec3::splat(TABLE_ABS);
                Expect {
                    pixel,
                    lo: e - tol,
                    hi: e + tol,
                }
            })
        })
        .collect()
}

/// White furnace, lobe by lobe: under L ≡ 1 over an open floor each glTF lobe reflects its
/// directional albedo (pemlight_core::model::tables): the diffuse `(1 − m) c (1 − (0.04 +
/// 0.96 T(μ)))`, the GGX specular `F0·A(μ, r) + B(μ, r)` of dielectrics (F0 = 0.04) and metals
/// (F0 = c) at roughness 0 (the mirror, deterministic), 0.2, 0.5 and 1, and the sheen
/// `c_s E(μ, r_s)`, at views from grazing to normal. Environment-only sampling is checked for
/// the wide lobes only: for a narrow lobe (r = 0.2 puts the lobe in ~0.02 sr) a block of 256
/// environment samples finds it less than once, so its block means are far from Gaussian and
/// the z-scores meaningless.
#[test]
fn white_furnace_gltf_lobes_reflect_their_tabulated_albedo() {
    let env = CubeMap::filled(4, Vec3::ONE);
    let t = albedo_tables();
    let c = Vec3::new(0.9, 0.6, 0.3);
    let sheen_c = Vec3::new(1.0, 0.8, 0.5);
    type Albedo = Box<dyn Fn(f32) -> Vec3>;
    let mut cases: Vec<(String, Pbr, usize, Albedo, bool)> = Vec::new();
    // Diffuse: a partly metallic base, so that the (1 − m) shows too.
    let m = 0.4;
    cases.push((
        "diffuse".into(),
        Pbr::new(c, m, 0.5),
        DIFFUSE,
        Box::new(move |mu| c * (1.0 - m) * (1.0 - (0.04 + 0.96 * t.diffuse_fresnel(mu)))),
        true,
    ));
    for r in [0.0f32, 0.2, 0.5, 1.0] {
        cases.push((
            format!("dielectric r = {r}"),
            Pbr::new(c, 0.0, r),
            SPECULAR,
            Box::new(move |mu| t.specular_albedo(mu, r, Vec3::splat(0.04))),
            r >= 0.5,
        ));
        cases.push((
            format!("metal r = {r}"),
            Pbr::new(c, 1.0, r),
            SPECULAR,
            Box::new(move |mu| t.specular_albedo(mu, r, c)),
            r >= 0.5,
        ));
    }
    for rs in [0.3f32, 0.6, 1.0] {
        let p = Pbr {
            sheen_color: sheen_c,
            sheen_roughness: rs,
            ..Pbr::new(c, 0.0, 0.5)
        };
        cases.push((
            format!("sheen r_s = {rs}"),
            p,
            SHEEN,
            Box::new(move |mu| sheen_c * t.sheen(mu, rs)),
            true,
        ));
    }
    for (name, p, lobe, albedo, env_only) in &cases {
        for cam in furnace_cameras() {
            let s = scene(vec![floor("floor", 20.0, 0.0, gltf(*p))], cam);
            let r = Renderer::new(&s, &env).unwrap().only_lobes(only(*lobe));
            for strategy in ALL {
                if strategy == Strategy::EnvironmentOnly && !env_only {
                    continue;
                }
                // Environment samples are spread over the whole sphere: a pixel's 16 give
                // a poor estimate of its own spread, so that strategy gets 64.
                let spp = if strategy == Strategy::EnvironmentOnly {
                    64
                } else {
                    16
                };
                let out = r.render(&settings(spp, strategy)).unwrap();
                let expects = furnace_expects(&out, &cam, albedo.as_ref());
                check(
                    &out,
                    &expects,
                    true,
                    &format!("furnace {name} {strategy:?} camera at {}", cam.origin),
                );
            }
        }
    }
}

/// What a lobe of `p` reflects of a white environment at `n·v = mu` with nothing in the way,
/// by a midpoint quadrature of [`pemlight_core::model::pbr::brdf`] times `n·l` over the
/// hemisphere in (θ, φ): an integrator independent of the renderer's sampling.
fn quadrature_albedo(p: &pemlight_core::model::pbr::PbrPoint, mu: f32, lobe: usize) -> Vec3 {
    use std::f64::consts::PI;
    let mu = mu as f64;
    let v = glam::DVec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let (nt, np) = (600, 120);
    let (dt, dp) = (0.5 * PI / nt as f64, PI / np as f64);
    let mut sum = glam::DVec3::ZERO;
    for i in 0..nt {
        let th = (i as f64 + 0.5) * dt;
        // φ over [0, π], doubled: the lobes are symmetric about the plane of incidence.
        for j in 0..np {
            let ph = (j as f64 + 0.5) * dp;
            let l = glam::DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
            let f = pemlight_core::model::pbr::brdf(p, glam::DVec3::Z, v, l);
            let f = [f.diffuse, f.specular, f.sheen][lobe];
            sum += f * (l.z * th.sin() * dt * dp * 2.0);
        }
    }
    sum.as_vec3()
}

/// Relative error of [`quadrature_albedo`] on a 600 × 120 grid for the smooth lobes it is
/// used on (diffuse, and GGX at r = 0.7, whose lobe spans tens of θ steps): checked here
/// against the tables where they apply (a base without sheen), 10⁻³ relative or better.
const QUADRATURE_REL: f32 = 2e-3;

/// The sheen's albedo scaling of the base layer: with a sheen over it, the diffuse and the
/// specular lobes reflect what the quadrature of the BRDF (with its `min(1 − c E(n·v),
/// 1 − c E(n·l))` factor) gives, which is less than without the sheen. The quadrature is first
/// checked against the tables without the sheen.
#[test]
fn sheen_scales_the_base_layer_in_the_furnace() {
    let env = CubeMap::filled(4, Vec3::ONE);
    let t = albedo_tables();
    let base = Pbr::new(Vec3::new(0.8, 0.7, 0.6), 0.0, 0.7);
    for mu in [0.3f32, 0.6, 0.95] {
        let q = quadrature_albedo(&base.point(), mu, SPECULAR);
        let e = t.specular_albedo(mu, 0.7, Vec3::splat(0.04));
        assert!(
            ((q - e) / e).abs().max_element() < TABLE_REL,
            "μ = {mu}: {q} vs {e}"
        );
        let q = quadrature_albedo(&base.point(), mu, DIFFUSE);
        let e = base.base_color * (1.0 - (0.04 + 0.96 * t.diffuse_fresnel(mu)));
        assert!(
            ((q - e) / e).abs().max_element() < QUADRATURE_REL,
            "μ = {mu}: {q} vs {e}"
        );
    }
    let p = Pbr {
        sheen_color: Vec3::new(0.9, 0.5, 0.2),
        sheen_roughness: 0.6,
        ..base
    };
    // A small image: the quadrature per pixel is the slow part.
    let cam = camera(Vec3::new(0.0, 1.6, 2.0), Vec3::ZERO, 40.0, 10, 10);
    let s = scene(vec![floor("floor", 20.0, 0.0, gltf(p))], cam);
    for lobe in [DIFFUSE, SPECULAR] {
        let r = Renderer::new(&s, &env).unwrap().only_lobes(only(lobe));
        let out = r.render(&settings(64, Strategy::Mis)).unwrap();
        let mut scaled = 0;
        let expects: Vec<Expect> = hit_pixels(&out)
            .map(|pixel| {
                let mu = out.aovs.normal.data[pixel].dot(view_dir(&cam, &out, pixel));
                let e = quadrature_albedo(&p.point(), mu, lobe);
                if e.x < 0.97 * quadrature_albedo(&base.point(), mu, lobe).x {
                    scaled += 1;
                }
                let tol = e * QUADRATURE_REL;
                Expect {
                    pixel,
                    lo: e - tol,
                    hi: e + tol,
                }
            })
            .collect();
        assert!(
            scaled >= 50,
            "lobe {lobe}: the sheen dims only {scaled} pixels"
        );
        check(
            &out,
            &expects,
            true,
            &format!("base lobe {lobe} under sheen"),
        );
    }
}

/// The environment of the strategy comparisons: a bright patch, a small blue source, a dim
/// floor below the horizon and a coloured gradient elsewhere.
fn structured_env() -> CubeMap {
    CubeMap::from_fn(8, |f, x, y| match (f, x, y) {
        (Face::PosY, 5..=6, 2..=3) => Vec3::new(40.0, 35.0, 30.0),
        (Face::PosX, 3, 1..=2) => Vec3::new(2.0, 6.0, 12.0),
        (Face::NegY, _, _) => Vec3::splat(0.05),
        _ => Vec3::new(0.3, 0.5, 0.9) * (1.0 + 0.1 * x as f32),
    })
}

/// The largest z-score over every 8 × 8 block and channel of the mean difference between
/// `a` and `b` (of `width` columns), in standard errors of that difference (the pixels'
/// estimated standard errors, independent between the two images), after an allowance of
/// 10⁻⁶ for rounding, and the same over the whole image. Two estimates of the same image
/// stay below [`K_SIGMA`].
fn block_z(a: &ReferenceImage, b: &ReferenceImage, width: usize) -> f64 {
    let height = a.image.data.len() / width;
    let mut worst = 0.0f64;
    for by in 0..height / 8 {
        for bx in 0..width / 8 {
            let pixels: Vec<usize> = (0..8)
                .flat_map(|dy| (0..8).map(move |dx| (by * 8 + dy) * width + bx * 8 + dx))
                .collect();
            for c in 0..3 {
                let (mut d, mut var) = (0.0f64, 0.0f64);
                for &k in &pixels {
                    d += (a.image.data[k][c] - b.image.data[k][c]) as f64;
                    var += (a.aovs.std_error.data[k][c] as f64).powi(2)
                        + (b.aovs.std_error.data[k][c] as f64).powi(2);
                }
                let n = pixels.len() as f64;
                let (d, sigma) = (d / n, var.sqrt() / n);
                let excess = (d.abs() - 1e-6).max(0.0);
                let z = if excess == 0.0 { 0.0 } else { excess / sigma };
                worst = worst.max(z);
            }
        }
    }
    // The whole image as one block too: a bias of one sign anywhere adds up over it.
    for c in 0..3 {
        let (mut d, mut var) = (0.0f64, 0.0f64);
        for k in 0..a.image.data.len() {
            d += (a.image.data[k][c] - b.image.data[k][c]) as f64;
            var += (a.aovs.std_error.data[k][c] as f64).powi(2)
                + (b.aovs.std_error.data[k][c] as f64).powi(2);
        }
        let n = a.image.data.len() as f64;
        let excess = (d.abs() / n - 1e-6).max(0.0);
        if excess > 0.0 {
            worst = worst.max(excess / (var.sqrt() / n));
        }
    }
    worst
}

/// MIS, environment-only and material-only sampling of the glTF lobes estimate the same
/// integral: their means agree within noise over every 8 × 8 block, and over the whole
/// image, of a scene with occlusion, a rough metal, a rough dielectric with sheen and an
/// environment with broad bright and coloured regions. The lobes are kept wide enough
/// (r ≥ 0.45) and the lights broad enough for each single strategy to find them in a
/// block's 16 384 samples; at 256 samples a pixel the comparison resolves a few percent (a
/// density of the visible normals 10 % too high shows as 5.7 σ over the image).
#[test]
fn gltf_strategies_agree() {
    let metal = gltf(Pbr::new(Vec3::new(0.95, 0.7, 0.4), 1.0, 0.45));
    let cloth = gltf(Pbr {
        sheen_color: Vec3::new(0.6, 0.6, 0.9),
        sheen_roughness: 0.5,
        ..Pbr::new(Vec3::new(0.5, 0.3, 0.2), 0.0, 0.7)
    });
    let s = scene(
        vec![
            sphere(Vec3::new(0.0, 0.8, 0.0), 0.8, 16, 32, true, metal),
            floor("floor", 3.0, 0.0, cloth),
        ],
        camera(
            Vec3::new(0.4, 1.6, 2.6),
            Vec3::new(0.0, 0.6, 0.0),
            45.0,
            32,
            24,
        ),
    );
    let env = CubeMap::from_fn(8, |f, x, y| match (f, x, y) {
        (Face::PosY, 2..=6, 1..=5) => Vec3::new(6.0, 5.0, 4.0),
        (Face::PosX, 2..=5, 1..=4) => Vec3::new(0.5, 1.5, 3.0),
        (Face::NegY, _, _) => Vec3::splat(0.05),
        _ => Vec3::new(0.3, 0.5, 0.9) * (1.0 + 0.1 * x as f32),
    });
    let r = Renderer::new(&s, &env).unwrap();
    let mis = r.render(&settings(256, Strategy::Mis)).unwrap();
    for strategy in [Strategy::EnvironmentOnly, Strategy::MaterialOnly] {
        let other = r.render(&settings(256, strategy)).unwrap();
        let z = block_z(&mis, &other, 32);
        assert!(
            z <= K_SIGMA,
            "MIS vs {strategy:?}: a block differs by {z} σ"
        );
    }
}

/// A tangent-space normal texture bends the shading normal: a flat floor whose constant
/// normal texel leans the normal by about 35° shades like a floor that is tilted by the same
/// angle, under the same environment (at infinity, so a pixel's value depends only on the
/// normal, the view along its ray and the material), pixel for pixel, within noise. The
/// flat floor without the texture does not: the comparison sees the normal.
#[test]
fn normal_texture_shades_like_a_tilted_plane() {
    let env = structured_env();
    let p = Pbr::new(Vec3::new(0.6, 0.5, 0.4), 0.0, 0.4);
    // The texel (200, 128, 230) of a linear texture: tangent-space (x, y, z) = 2·texel/255 − 1.
    let texel = [200u8, 128, 230, 255];
    let ts = Vec3::new(
        2.0 * 200.0 / 255.0 - 1.0,
        2.0 * 128.0 / 255.0 - 1.0,
        2.0 * 230.0 / 255.0 - 1.0,
    )
    .normalize();
    // The floor's frame: tangent +X (u along its first edge), normal +Y, bitangent
    // n × t = −Z (handedness +1).
    let m = (Vec3::X * ts.x + Vec3::NEG_Z * ts.y + Vec3::Y * ts.z).normalize();
    assert!(m.dot(Vec3::Y) < 0.85, "the texel tilts the normal: {m}");
    let mut mapped = with_uvs(floor("mapped floor", 20.0, 0.0, gltf(p)));
    mapped.textures.normal = Some(texture(1, 1, vec![texel], ColorSpace::Linear));
    // The tilted plane through the origin with normal m, as a big quad.
    let (a, b) = m.any_orthonormal_pair();
    let (a, b) = if a.cross(b).dot(m) > 0.0 {
        (a, b)
    } else {
        (b, a)
    };
    let h = 20.0;
    let tilted = quad(
        "tilted floor",
        [-h * a - h * b, h * a - h * b, h * a + h * b, -h * a + h * b],
        gltf(p),
    );
    assert!(tilted.normals[0].dot(m) > 0.9999);
    let cam = camera(Vec3::new(1.5, 2.0, 2.0), Vec3::ZERO, 40.0, 32, 24);
    let render = |mesh: Mesh, seed: u64| {
        let s = scene(vec![mesh], cam);
        let mut set = settings(64, Strategy::Mis);
        set.seed = seed;
        render(&s, &env, &set).unwrap()
    };
    let a_img = render(mapped.clone(), 1);
    let b_img = render(tilted, 2);
    for k in 0..a_img.image.data.len() {
        assert!(a_img.aovs.hit[k] && b_img.aovs.hit[k], "pixel {k} misses");
        let v = view_dir(&cam, &a_img, k);
        // The same shading normal, facing the viewer (no two-sided tilt on either side).
        assert!(
            (a_img.aovs.normal.data[k] - m).length() < 1e-5 && m.dot(v) > 0.05,
            "pixel {k}: normal {} against {m}",
            a_img.aovs.normal.data[k]
        );
    }
    let z = block_z(&a_img, &b_img, 32);
    assert!(
        z <= K_SIGMA,
        "normal texture vs tilted plane: a block differs by {z} σ"
    );
    // Power: without its texture the floor is not the tilted plane.
    mapped.textures.normal = None;
    let z = block_z(&render(mapped, 3), &b_img, 32);
    assert!(
        z > 4.0 * K_SIGMA,
        "the comparison does not see the normal: {z} σ"
    );
}

/// The alpha mask: a point whose alpha is below the cutoff is not there. A quad over the
/// floor whose alpha is 0 everywhere leaves the image bit for bit as without it (primary
/// and shadow rays pass through); a quad whose texture is opaque on its left half and clear
/// on its right is seen and casts a shadow on the left only. Lit by one bright texel above,
/// a floor point whose every ray towards the texel crosses the opaque half is black, and
/// one whose rays all cross the clear half (or miss the quad) is what it is without the
/// quad, bit for bit.
#[test]
fn alpha_masked_points_neither_occlude_nor_are_seen() {
    let l0 = Vec3::splat(50.0);
    let (tx, ty) = (4, 4);
    let env = one_texel_env(8, tx, ty, l0);
    let (_, [a0, a1, b0, b1]) = texel_on_top(tx, ty, 8);
    let ground = floor("ground", 3.0, 0.0, pbr(Vec3::splat(0.7), 0.0, 0.8));
    let (h, half) = (1.0f64, 0.5f64);
    let masked = |alpha: f32| {
        let mut m = with_uvs(floor(
            "masked quad",
            half as f32,
            h as f32,
            gltf(Pbr {
                alpha,
                alpha_mode: AlphaMode::Mask { cutoff: 0.5 },
                ..Pbr::new(Vec3::new(0.9, 0.2, 0.1), 0.0, 0.6)
            }),
        ));
        // u runs along +x: the left texel (x < 0) opaque, the right one clear.
        m.textures.base_color = Some(texture(
            2,
            1,
            vec![[255, 255, 255, 255], [255, 255, 255, 0]],
            ColorSpace::Srgb,
        ));
        m
    };
    let cam = camera(Vec3::new(0.0, 5.0, -4.0), Vec3::ZERO, 30.0, 64, 48);
    let set = settings(16, Strategy::Mis);
    let without = render(&scene(vec![ground.clone()], cam), &env, &set).unwrap();
    let gone = render(&scene(vec![masked(0.0), ground.clone()], cam), &env, &set).unwrap();
    assert_eq!(
        gone.image, without.image,
        "a fully masked quad changes the image"
    );
    assert_eq!(gone.aovs, without.aovs);

    let half_quad = scene(vec![masked(1.0), ground], cam);
    let out = render(&half_quad, &env, &set).unwrap();
    const MARGIN: f64 = 1e-3;
    let (mut seen, mut through, mut black, mut lit) = (0, 0, 0, 0);
    for k in 0..out.image.data.len() {
        let (i, j) = (k % 64, k / 64);
        let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
        // Where the centre ray crosses the quad's plane.
        let t = (h as f32 - o.y) / d.y;
        let x = o + t * d;
        let on_quad = x.z.abs() < half as f32 - MARGIN as f32;
        let p = out.aovs.position.data[k].as_dvec3();
        if on_quad && x.x < -(MARGIN as f32) && x.x > -(half as f32) + MARGIN as f32 {
            seen += 1;
            assert!(
                (p.y - h).abs() < 1e-4,
                "pixel {k}: the opaque half is not seen"
            );
        } else if on_quad && x.x > MARGIN as f32 && x.x < half as f32 - MARGIN as f32 {
            through += 1;
            assert!(p.y.abs() < 1e-4, "pixel {k}: the clear half is seen");
        }
        if !out.aovs.hit[k] || p.y > 0.5 {
            continue;
        }
        // The floor point's view of the texel through the plane of the quad: the rectangle
        // (p.x + h·a, p.z + h·b) for a ∈ [a0, a1], b ∈ [b0, b1].
        let (xl, xh) = (p.x + h * a0, p.x + h * a1);
        let (zl, zh) = (p.z + h * b0, p.z + h * b1);
        let within_z = zl >= -half + MARGIN && zh <= half - MARGIN;
        let opaque = within_z && xl >= -half + MARGIN && xh <= -MARGIN;
        let clear = zl > half + MARGIN || zh < -half - MARGIN || xh < -half - MARGIN || xl > MARGIN;
        if opaque {
            black += 1;
            assert_eq!(
                out.image.data[k],
                Vec3::ZERO,
                "pixel {k} at {p}: not shadowed"
            );
        } else if clear {
            lit += 1;
            assert_eq!(
                out.image.data[k], without.image.data[k],
                "pixel {k} at {p}: shadowed through the clear half"
            );
        }
    }
    assert!(
        seen >= 20 && through >= 20 && black >= 20 && lit >= 20,
        "seen {seen}, through {through}, black {black}, lit {lit}"
    );
}

/// The cheap alpha test of the hit filter reads what [`Mesh::surface_at`] gives.
#[test]
fn alpha_filter_reads_the_surface_alpha() {
    let mut q = with_uvs(floor(
        "q",
        1.0,
        0.0,
        gltf(Pbr {
            alpha: 0.8,
            alpha_mode: AlphaMode::Mask { cutoff: 0.45 },
            ..Pbr::default()
        }),
    ));
    q.textures.base_color = Some(texture(
        3,
        2,
        (0..6).map(|k| [9, 9, 9, (k * 50) as u8]).collect(),
        ColorSpace::Srgb,
    ));
    for tri in 0..2 {
        for k in 0..400 {
            let (b1, b2) = ((k % 20) as f32 / 20.0, (k / 20) as f32 / 20.0);
            if b1 + b2 > 1.0 {
                continue;
            }
            let a = q.attributes_at(tri, b1, b2);
            let SurfacePoint::Pbr { alpha, .. } = q.surface_at(&a, 0.0) else {
                panic!("a glTF point");
            };
            assert_eq!(
                alpha_keeps(&q, tri, b1, b2),
                alpha >= 0.45,
                "{tri} {b1} {b2}"
            );
        }
    }
}

/// The occlusion texture darkens only what the shadow rays do not: per pixel and lobe the
/// reference takes `min(S, ao·U)` of the means of the same samples' shadowed (S) and
/// unshadowed (U) radiance. With the same seed the three renders — with the texture, without
/// it, and without it and without visibility — draw the same directions, so per pixel the
/// first is exactly `min(second, ao·third)` (to rounding). A floor under an occluder, lit
/// by a bright texel and a dim sky, has both cases: lit points, which the texture darkens,
/// and shadowed points whose shadow is already darker than `ao·U`, which it leaves alone.
#[test]
fn occlusion_texture_takes_the_minimum_with_the_shadow() {
    let env = CubeMap::from_fn(8, |f, x, y| {
        if (f, x, y) == (Face::PosY, 4, 4) {
            Vec3::new(60.0, 50.0, 40.0)
        } else {
            Vec3::splat(0.2)
        }
    });
    let texel = 128u8;
    let ao = texel as f32 / 255.0;
    let p = Pbr::new(Vec3::new(0.7, 0.6, 0.5), 0.0, 0.6);
    let plain = floor("ground", 3.0, 0.0, gltf(p));
    let mut with_ao = with_uvs(plain.clone());
    with_ao.textures.occlusion = Some(texture(1, 1, vec![[texel, 0, 0, 255]], ColorSpace::Linear));
    let occluder = floor(
        "occluder",
        0.5,
        1.0,
        material(Vec3::splat(0.5), Vec3::ZERO, 0.0),
    );
    let cam = camera(Vec3::new(0.0, 5.0, -4.0), Vec3::ZERO, 30.0, 48, 36);
    for lobe in [DIFFUSE, SPECULAR] {
        let run = |ground: &Mesh, visibility: bool| {
            let s = scene(vec![occluder.clone(), ground.clone()], cam);
            let r = Renderer::new(&s, &env).unwrap().only_lobes(only(lobe));
            r.render(&ReferenceSettings {
                visibility,
                ..settings(32, Strategy::Mis)
            })
            .unwrap()
        };
        let a = run(&with_ao, true);
        let s = run(&plain, true);
        let u = run(&plain, false);
        let (mut darkened, mut kept) = (0, 0);
        for k in hit_pixels(&a) {
            if a.aovs.position.data[k].y > 0.5 {
                continue; // the occluder, Phong
            }
            for c in 0..3 {
                let (sv, uv) = (s.image.data[k][c], ao * u.image.data[k][c]);
                let want = sv.min(uv);
                let got = a.image.data[k][c];
                assert!(
                    (got - want).abs() <= 4.0 * F32_REL * want.max(1e-3),
                    "lobe {lobe} pixel {k} channel {c}: {got}, min({sv}, {uv}) = {want}"
                );
                if c == 0 && uv < 0.9 * sv {
                    darkened += 1;
                } else if c == 0 && sv < 0.9 * uv {
                    kept += 1;
                }
            }
        }
        assert!(
            darkened >= 50 && kept >= 20,
            "lobe {lobe}: {darkened} pixels darkened, {kept} shadowed ones kept"
        );
    }
}

/// Emission is added as it is, unshadowed: with the same seed, a floor with an emissive
/// factor and texture differs from the same floor without them by exactly the emitted
/// radiance (factor × the sRGB-decoded texel) at every pixel, in the shadow of an occluder
/// too; under a black environment it shows the emission alone.
#[test]
fn emission_is_added_unshadowed() {
    let env = structured_env();
    let e = Vec3::new(2.0, 1.0, 0.5);
    let p = Pbr::new(Vec3::new(0.4, 0.4, 0.4), 0.0, 0.5);
    let dark = with_uvs(floor("floor", 3.0, 0.0, gltf(p)));
    let mut glowing = dark.clone();
    glowing.material = gltf(Pbr { emissive: e, ..p });
    glowing.textures.emissive = Some(texture(1, 1, vec![[255, 128, 64, 255]], ColorSpace::Srgb));
    let texel = Vec3::new(
        1.0,
        pemlight_core::scene::texture::srgb_to_linear(128),
        pemlight_core::scene::texture::srgb_to_linear(64),
    );
    let emitted = e * texel;
    let occluder = floor(
        "occluder",
        0.6,
        1.0,
        material(Vec3::splat(0.5), Vec3::ZERO, 0.0),
    );
    let cam = camera(Vec3::new(0.0, 5.0, -4.0), Vec3::ZERO, 30.0, 32, 24);
    let set = settings(16, Strategy::Mis);
    let with = render(
        &scene(vec![occluder.clone(), glowing.clone()], cam),
        &env,
        &set,
    )
    .unwrap();
    let without = render(&scene(vec![occluder.clone(), dark], cam), &env, &set).unwrap();
    let black = render(
        &scene(vec![glowing], cam),
        &CubeMap::filled(2, Vec3::ZERO),
        &set,
    )
    .unwrap();
    let mut floor_pixels = 0;
    for k in hit_pixels(&with) {
        if with.aovs.position.data[k].y > 0.5 {
            assert_eq!(
                with.image.data[k], without.image.data[k],
                "the occluder emits nothing"
            );
            continue;
        }
        floor_pixels += 1;
        let d = with.image.data[k] - without.image.data[k];
        assert!(
            (d - emitted).abs().max_element() <= 4.0 * F32_REL * with.image.data[k].max_element(),
            "pixel {k}: {d} against {emitted}"
        );
    }
    assert!(floor_pixels > 200, "{floor_pixels}");
    for k in hit_pixels(&black) {
        let v = black.image.data[k];
        assert!(
            (v - emitted).abs().max_element() <= F32_REL,
            "pixel {k}: {v}"
        );
    }
}

/// A glTF material with a factor out of its range is refused before rendering, by the rule
/// every renderer applies (`Mesh::validate`), the error naming the mesh and the factor.
#[test]
fn out_of_range_gltf_factors_are_refused_naming_the_mesh() {
    let env = CubeMap::filled(2, Vec3::ONE);
    let cam = camera(Vec3::new(0.0, 2.0, 1.0), Vec3::ZERO, 40.0, 4, 4);
    let bad = [
        (
            Pbr {
                metallic: 1.5,
                ..Pbr::default()
            },
            "metallicFactor 1.5",
        ),
        (
            Pbr {
                roughness: -0.25,
                ..Pbr::default()
            },
            "roughnessFactor -0.25",
        ),
        (
            Pbr {
                base_color: Vec3::new(0.5, f32::NAN, 0.5),
                ..Pbr::default()
            },
            "baseColorFactor",
        ),
        (
            Pbr {
                sheen_roughness: 2.0,
                ..Pbr::default()
            },
            "sheenRoughnessFactor 2",
        ),
        (
            Pbr {
                alpha_mode: AlphaMode::Mask { cutoff: -1.0 },
                ..Pbr::default()
            },
            "alphaCutoff -1",
        ),
    ];
    for (p, what) in bad {
        let mut mesh = floor("floor", 1.0, 0.0, gltf(p));
        mesh.name = "shirt.gltf".into();
        let e = render(&scene(vec![mesh], cam), &env, &settings(1, Strategy::Mis)).unwrap_err();
        let text = e.to_string();
        assert!(
            matches!(&e, ReferenceError::Mesh { mesh, .. } if mesh == "shirt.gltf")
                && text.contains(what),
            "{text}"
        );
    }
}

/// The same seed gives a bit-identical image on any number of threads with glTF materials
/// too: textures, a normal texture, an occlusion texture, an alpha mask, sheen and emission,
/// with both pixel filters.
#[test]
fn gltf_images_do_not_depend_on_the_thread_count() {
    let env = structured_env();
    let mut cloth = with_uvs(floor(
        "cloth",
        3.0,
        0.0,
        gltf(Pbr {
            sheen_color: Vec3::splat(0.7),
            sheen_roughness: 0.4,
            emissive: Vec3::splat(0.1),
            ..Pbr::new(Vec3::new(0.5, 0.4, 0.3), 0.0, 0.6)
        }),
    ));
    let px = |k: usize| [(k * 37 % 256) as u8, (k * 91 % 256) as u8, 200, 255];
    cloth.textures.base_color = Some(texture(4, 4, (0..16).map(px).collect(), ColorSpace::Srgb));
    cloth.textures.normal = Some(texture(4, 4, (0..16).map(px).collect(), ColorSpace::Linear));
    cloth.textures.occlusion = Some(texture(2, 2, (0..4).map(px).collect(), ColorSpace::Linear));
    let mut leaf = with_uvs(floor(
        "leaf",
        0.7,
        0.8,
        gltf(Pbr {
            alpha_mode: AlphaMode::Mask { cutoff: 0.5 },
            ..Pbr::new(Vec3::new(0.2, 0.6, 0.2), 1.0, 0.0)
        }),
    ));
    leaf.textures.base_color = Some(texture(
        2,
        2,
        vec![[255; 4], [255, 255, 255, 0], [255, 255, 255, 0], [255; 4]],
        ColorSpace::Srgb,
    ));
    let s = scene(
        vec![cloth, leaf],
        camera(
            Vec3::new(0.5, 2.0, 3.0),
            Vec3::new(0.0, 0.4, 0.0),
            45.0,
            24,
            16,
        ),
    );
    let r = Renderer::new(&s, &env).unwrap();
    for filter in [PixelFilter::Center, PixelFilter::Box] {
        let run = |threads: usize| {
            let mut set = settings(8, Strategy::Mis);
            set.threads = threads;
            set.pixel_filter = filter;
            r.render(&set).unwrap()
        };
        let one = run(1);
        assert!(one.image.data.iter().all(|c| c.is_finite()));
        for threads in [2, 3] {
            let other = run(threads);
            assert_eq!(one.image, other.image, "{filter:?}, {threads} threads");
            assert_eq!(one.aovs, other.aovs, "{filter:?}, {threads} threads");
        }
    }
}

/// The box filter applies each sample's own `ao`: a floor whose occlusion texture is 1 left
/// of the line x = 0 and 0 right of it, seen straight from above (the floor parallel to the
/// image, so the line is straight in pixels), under a white furnace with the diffuse lobe
/// alone: an unshadowed pixel converges to `ao·U` averaged over its square, the share of the
/// square left of the line times the lobe's albedo `U` (from the tables; n·v > 0.99 here, so
/// it varies by less than 10⁻⁴ across a pixel). Taking the centre ray's `ao` for the whole
/// pixel would make the pixels along the line 0 or U instead.
#[test]
fn box_filter_takes_each_samples_occlusion() {
    let env = CubeMap::filled(4, Vec3::ONE);
    let t = albedo_tables();
    let p = Pbr::new(Vec3::splat(0.8), 0.0, 0.5);
    let mut ground = with_uvs(floor("ground", 1.0, 0.0, gltf(p)));
    // u runs along +x: texel 0 (x < 0) ao = 1, texel 1 ao = 0.
    ground.textures.occlusion = Some(texture(
        2,
        1,
        vec![[255, 0, 0, 255], [0, 0, 0, 255]],
        ColorSpace::Linear,
    ));
    // Looking straight down, the image turned by 0.3 rad so that the line crosses rows.
    let cam = Camera {
        origin: Vec3::new(0.013, 3.0, 0.0),
        target: Vec3::new(0.013, 0.0, 0.0),
        up: Vec3::new(0.3f32.sin(), 0.0, -0.3f32.cos()),
        fov_y_deg: 8.0,
        width: 16,
        height: 16,
    };
    let s = scene(vec![ground], cam);
    let r = Renderer::new(&s, &env).unwrap().only_lobes(only(DIFFUSE));
    let out = r
        .render(&ReferenceSettings {
            pixel_filter: PixelFilter::Box,
            ..settings(64, Strategy::Mis)
        })
        .unwrap();
    // The floor's x is affine in the pixel position (the floor is parallel to the image):
    // x = x0 + ax·px + ay·py, from the rays of three pixel positions.
    let floor_x = |px: f32, py: f32| {
        let (o, d) = cam.ray(px, py);
        (o + d * (-o.y / d.y)).x as f64
    };
    let x0 = floor_x(0.0, 0.0);
    let (ax, ay) = (floor_x(1.0, 0.0) - x0, floor_x(0.0, 1.0) - x0);
    // Share of pixel (i, j) where x < 0, row by row (exact per row; 2000 rows: ≤ 5·10⁻⁴).
    let share = |i: usize, j: usize| {
        let rows = 2000;
        let mut sum = 0.0;
        for k in 0..rows {
            let py = j as f64 + (k as f64 + 0.5) / rows as f64;
            // x(px) < 0 ⟺ px < −(x0 + ay·py)/ax when ax > 0.
            let edge = -(x0 + ay * py) / ax;
            let left = (edge - i as f64).clamp(0.0, 1.0);
            sum += if ax > 0.0 { left } else { 1.0 - left };
        }
        sum / rows as f64
    };
    let (mut cut, mut expects) = (0, Vec::new());
    for pixel in hit_pixels(&out) {
        let (i, j) = (pixel % 16, pixel / 16);
        let a = share(i, j) as f32;
        if a > 0.05 && a < 0.95 {
            cut += 1;
        }
        let mu = out.aovs.normal.data[pixel].dot(view_dir(&cam, &out, pixel));
        let e = a * p.base_color * (1.0 - (0.04 + 0.96 * t.diffuse_fresnel(mu)));
        // The table's tolerance, and the row quadrature's 5·10⁻⁴ of the share.
        let tol = e * TABLE_REL + Vec3::splat(TABLE_ABS) + 5e-4 * p.base_color;
        expects.push(Expect {
            pixel,
            lo: e - tol,
            hi: e + tol,
        });
    }
    assert!(cut >= 12, "the line cuts {cut} pixels");
    assert_eq!(expects.len(), 256);
    check(&out, &expects, true, "box-filtered occlusion");
}
