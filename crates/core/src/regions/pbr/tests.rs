use super::*;
use crate::median_cut::{median_cut, SplitMode};
use crate::model::pbr::{brdf, PbrPoint};
use crate::model::tables::albedo_tables;
use crate::regions::{region_lights, region_terms, RegionLight};
use crate::CubeMap;
use glam::{DVec3, Vec3};

fn point(c: f32, m: f32, r: f32) -> PbrPoint {
    PbrPoint {
        base_color: Vec3::splat(c),
        metallic: m,
        roughness: r,
        sheen_color: Vec3::ZERO,
        sheen_roughness: 0.0,
    }
}

/// Deterministic unit vectors spread over the sphere (a Fibonacci lattice).
fn directions(n: usize) -> Vec<Vec3> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).sqrt();
            let p = golden * k as f32;
            Vec3::new(r * p.cos(), r * p.sin(), z)
        })
        .collect()
}

/// Views on the normal's side, from normal to grazing.
fn views(n: Vec3) -> Vec<Vec3> {
    let t = n.any_orthonormal_vector();
    [0.0f32, 0.5, 1.0, 1.4]
        .iter()
        .map(|&a| (n * a.cos() + t * a.sin()).normalize())
        .collect()
}

/// Every region of `regions` at pixel `px` with visibility `vis(i)` and PEM weight 1 (a
/// share weight that does not matter where a test says so).
fn sums(
    px: &PbrPixel,
    regions: &[RegionLight],
    vis: impl Fn(usize) -> f32,
    weight: impl Fn(usize) -> Rgb,
) -> PbrSums {
    let t = albedo_tables();
    let mut s = PbrSums::default();
    for (i, reg) in regions.iter().enumerate() {
        s.add(
            px,
            &PbrRegion {
                terms: region_terms(reg, px.n),
                direction: reg.direction,
                weight: weight(i),
                mean_radiance: reg.mean_radiance,
                solid_angle: reg.solid_angle,
                visibility: vis(i),
            },
            t,
        );
    }
    s
}

fn regions_of(cube: &CubeMap, n: usize) -> Vec<RegionLight> {
    let set = median_cut(cube, n, SplitMode::Global).unwrap();
    region_lights(cube, &set)
}

/// The white furnace: under a constant environment of radiance L with nothing in the way,
/// the diffuse lobe gives `(1 − m) c E_d(μ) L` and the specular lobe's split sum shared out by
/// the PEMs `(F0·A + B) L` — the tabulated albedos, whatever the regions and the PEM weights,
/// to f32 rounding of sums over 24 regions (10⁻⁵ relative). The roughness values lie below
/// the wide-lobe band at N = 24 (`wide = 0`), where nothing else takes part; the quadrature's
/// furnace is [`white_furnace_of_the_quadrature_lobes`].
#[test]
fn white_furnace_holds_for_every_lobe() {
    let l = 1.7f32;
    let cube = CubeMap::filled(16, Rgb::splat(l));
    let regions = regions_of(&cube, 24);
    let t = albedo_tables();
    for n in directions(12) {
        for v in views(n) {
            for (c, m, r) in [(0.8, 0.0, 0.05), (0.5, 1.0, 0.15), (0.3, 0.5, 0.2)] {
                let p = point(c, m, r);
                let px = PbrPixel::new(n, v, p, regions.len(), t);
                assert_eq!(px.wide, 0.0, "r = {r} lies below the band at N = 24");
                let s = sums(&px, &regions, |_| 1.0, |i| Rgb::splat(1.0 + i as f32));
                let terms = s.finish(&px, Rgb::splat(l));
                let close = |got: Rgb, want: Rgb, what: &str| {
                    let err = (got - want).abs().max_element();
                    assert!(
                        err <= 1e-5 * want.max_element().max(1e-3),
                        "{what}, n = {n}, v = {v}, r = {r}: {got} against {want}"
                    );
                };
                close(
                    terms.diffuse[0],
                    p.diffuse_color() * px.diffuse_albedo * l,
                    "diffuse",
                );
                close(terms.specular[0], px.specular_albedo * l, "specular");
                assert_eq!(terms.diffuse[0], terms.diffuse[1]);
                assert_eq!(terms.specular[0], terms.specular[1]);
            }
        }
    }
}

/// The white furnace of the quadrature lobes (the wide specular lobe and the sheen, module
/// docs): not exact, since each region's part of the lobe is taken at one direction, but
/// within 5 % of the tabulated albedo for every normal and view from the normal to 80° at
/// N = 256 for metal of GGX r ≥ 0.7 and sheen roughness 0.6: the lobes' densities vary by a
/// few percent across a region of about 0.22 rad there (measured: 2 % at worst; a
/// dielectric's Fresnel factor, steep at grazing views, adds to it: 7 % at 80°). The diffuse
/// lobe stays exact beside them (10⁻⁵) where no sheen scales it.
#[test]
fn white_furnace_of_the_quadrature_lobes() {
    const QUADRATURE_FURNACE_TOL: f32 = 0.05;
    let l = 1.7f32;
    let cube = CubeMap::filled(32, Rgb::splat(l));
    let regions = regions_of(&cube, 256);
    let t = albedo_tables();
    let mut sheen = point(0.5, 0.0, 0.5);
    sheen.sheen_color = Vec3::new(0.9, 0.6, 0.3);
    sheen.sheen_roughness = 0.6;
    for n in directions(12) {
        for v in views(n) {
            for p in [point(0.9, 1.0, 0.7), point(0.5, 1.0, 1.0), sheen] {
                let px = PbrPixel::new(n, v, p, regions.len(), t);
                let terms = sums(&px, &regions, |_| 1.0, |_| Rgb::ONE).finish(&px, Rgb::splat(l));
                let rel = |got: Rgb, want: Rgb| ((got - want).abs() / want).max_element();
                let want = p.diffuse_color() * px.diffuse_albedo * l;
                let err = (terms.diffuse[0] - want).abs().max_element();
                // (The sheen scales the base layer region by region: its diffuse is not E_d.)
                assert!(
                    p.has_sheen() || err <= 1e-5 * want.max_element().max(1e-3),
                    "diffuse, {p:?}"
                );
                let (got, want) = if p.has_sheen() {
                    (terms.sheen[0], p.sheen_color * px.sheen_albedo * l)
                } else {
                    assert_eq!(px.wide, 1.0);
                    (terms.specular[0], px.specular_albedo * l)
                };
                assert!(
                    rel(got, want) <= QUADRATURE_FURNACE_TOL,
                    "{p:?}, n = {n}, v = {v}: {got} against {want}"
                );
            }
        }
    }
}

/// Per-region terms add up to the whole: the lobes are linear in the visibilities, so the
/// pixels lit by one region at a time sum to the pixel lit by all (diffuse, the wide
/// specular quadrature, sheen, and the PEM shares where their clamp to the visible lobe is
/// not reached: tested with a roughness served by the quadrature alone, since the shares'
/// clamp makes them sub-additive by design). 10⁻⁵ relative: f32 sums over 32 regions in two
/// orders.
#[test]
fn one_region_at_a_time_sums_to_all_regions() {
    let cube = CubeMap::from_fn(16, |f, x, y| {
        Rgb::new(
            1.0 + f.index() as f32,
            0.5 + x as f32 / 8.0,
            2.0 + (y as f32 / 4.0).sin(),
        )
    });
    let regions = regions_of(&cube, 32);
    let t = albedo_tables();
    let n = Vec3::new(0.3, 0.9, -0.2).normalize();
    let v = Vec3::new(-0.2, 0.8, 0.5).normalize();
    let mut p = point(0.7, 0.0, 0.9);
    p.sheen_color = Vec3::splat(0.5);
    p.sheen_roughness = 0.4;
    let px = PbrPixel::new(n, v, p, regions.len(), t);
    let lobe = Rgb::splat(3.0);
    let all = sums(&px, &regions, |_| 1.0, |_| Rgb::ONE).finish(&px, lobe);
    let mut parts = PbrTerms::default();
    for k in 0..regions.len() {
        let one = sums(&px, &regions, |i| (i == k) as u8 as f32, |_| Rgb::ONE).finish(&px, lobe);
        parts.diffuse[0] += one.diffuse[0];
        parts.specular[0] += one.specular[0];
        parts.sheen[0] += one.sheen[0];
    }
    for (what, a, b) in [
        ("diffuse", parts.diffuse[0], all.diffuse[0]),
        ("specular", parts.specular[0], all.specular[0]),
        ("sheen", parts.sheen[0], all.sheen[0]),
    ] {
        assert!(
            (a - b).abs().max_element() <= 1e-5 * b.max_element(),
            "{what}: {a} against {b}"
        );
    }
}

/// `∫ L(ω) w(ω) (n·ω)⁺ dω` over the cube's texels (their exact solid angles), the
/// brute-force integral of a lobe with weight `w` (an independent path: no regions).
fn brute(cube: &CubeMap, n: Vec3, w: impl Fn(Vec3) -> f64) -> DVec3 {
    let mut sum = DVec3::ZERO;
    for face in crate::cube::Face::ALL {
        for y in 0..cube.size {
            for x in 0..cube.size {
                let d = cube.texel_direction(face, x, y);
                let c = n.dot(d);
                if c <= 0.0 {
                    continue;
                }
                let a = crate::cube::texel_solid_angle(x, y, cube.size);
                sum += cube.get(face, x, y).as_dvec3() * (w(d) * c as f64 * a);
            }
        }
    }
    sum
}

/// An environment with a bright patch and a gradient: a sky over a dim ground.
fn sky(size: usize) -> CubeMap {
    CubeMap::from_fn(size, |f, x, y| {
        let d = f
            .direction(
                crate::cube::texel_centre(x, size),
                crate::cube::texel_centre(y, size),
            )
            .normalize();
        let sun = Vec3::new(0.5, 0.7, 0.3).normalize();
        let base = if d.y > 0.0 {
            Rgb::new(0.4, 0.6, 1.0) * (0.5 + d.y)
        } else {
            Rgb::splat(0.15)
        };
        if d.dot(sun) > 0.97 {
            base + Rgb::splat(40.0)
        } else {
            base
        }
    })
}

/// Unshadowed, the diffuse lobe by region is the brute-force integral of the glTF diffuse
/// lobe, `(1 − m) c (1/π) ∫ L (1 − F_d(v·h)) (n·ω) dω`, up to the Fresnel weight's variation
/// inside a region (the quadrature takes it at the region's light): at N = 256 on faces of 32
/// the weight changes by less than 2 % across a region for views up to 70°, so the mean of
/// the error over normals and views is below 1 % and its largest below 3 % of the integral.
#[test]
fn unshadowed_diffuse_is_the_lobe_integral() {
    let cube = sky(32);
    let regions = regions_of(&cube, 256);
    let t = albedo_tables();
    let p = point(1.0, 0.0, 0.5);
    let (mut worst, mut total, mut count) = (0.0f64, 0.0f64, 0);
    for n in directions(10) {
        for v in views(n).into_iter().take(3) {
            let px = PbrPixel::new(n, v, p, regions.len(), t);
            let terms = sums(&px, &regions, |_| 1.0, |_| Rgb::ONE).finish(&px, Rgb::ONE);
            let want = brute(&cube, n, |l| {
                let h = (v + l).normalize();
                let x = (1.0 - v.dot(h).clamp(0.0, 1.0) as f64).powi(5);
                (1.0 - (0.04 + 0.96 * x)) / std::f64::consts::PI
            });
            let got = terms.diffuse[1].as_dvec3();
            let err = ((got - want).abs() / want.max(DVec3::splat(1e-6))).max_element();
            worst = worst.max(err);
            total += err;
            count += 1;
        }
    }
    let mean = total / count as f64;
    assert!(mean < 0.01 && worst < 0.03, "mean {mean}, worst {worst}");
}

/// Unshadowed, the widest specular lobe (r = 1, served by the quadrature alone) against the
/// brute-force integral of `f_spec (n·ω)` over the texels: the GGX lobe at α = 1 is smooth
/// over a region (its density varies by a few percent across one of N = 256), so the mean
/// error over normals and views stays below 3 % and the largest below 8 % (grazing views,
/// where the lobe leans to the horizon and few regions carry it).
#[test]
fn unshadowed_wide_specular_is_the_lobe_integral() {
    let cube = sky(32);
    let regions = regions_of(&cube, 256);
    let t = albedo_tables();
    let p = point(1.0, 1.0, 1.0);
    let (mut worst, mut total, mut count) = (0.0f64, 0.0f64, 0);
    for n in directions(10) {
        for v in views(n).into_iter().take(3) {
            let px = PbrPixel::new(n, v, p, regions.len(), t);
            let terms = sums(&px, &regions, |_| 1.0, |_| Rgb::ONE).finish(&px, Rgb::ONE);
            let (nd, vd) = (n.as_dvec3(), v.as_dvec3());
            let want = brute(&cube, n, |l| brdf(&p, nd, vd, l.as_dvec3()).specular.x);
            let got = terms.specular[1].as_dvec3();
            let err = ((got - want).abs() / want.max(DVec3::splat(1e-6))).max_element();
            worst = worst.max(err);
            total += err;
            count += 1;
        }
    }
    let mean = total / count as f64;
    assert!(mean < 0.03 && worst < 0.08, "mean {mean}, worst {worst}");
}

/// The occlusion texture darkens to `ao` of the unshadowed light, never below what the
/// shadow maps give: a pixel already in shadow keeps its shadow.
#[test]
fn occlusion_never_darkens_twice() {
    let terms = PbrTerms {
        diffuse: [Rgb::splat(0.3), Rgb::splat(1.0)],
        specular: [Rgb::splat(0.5), Rgb::splat(0.5)],
        sheen: [Rgb::ZERO, Rgb::ZERO],
    };
    assert_eq!(terms.occluded(1.0), Rgb::splat(0.8));
    // ao = 0.5: the diffuse lobe is already darker (0.3 < 0.5), the specular is halved.
    assert_eq!(terms.occluded(0.5), Rgb::splat(0.3 + 0.25));
    assert_eq!(terms.occluded(0.2), Rgb::splat(0.2 + 0.1));
}
