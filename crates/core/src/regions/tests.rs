use super::glossy::{downsample, prefilter_face, prefilter_phong, shared_glossy};
use super::polygon::clipped_cosine;
use super::*;
use crate::median_cut::{median_cut, Light, SplitMode};
use crate::model::Lobe;

/// A light set of one region: the whole of `face`.
fn one_face_set(cube: &CubeMap, face: Face) -> LightSet {
    let size = cube.size;
    let sa = crate::cube::face_solid_angles(size);
    let mut power = [0.0f64; 3];
    for y in 0..size {
        for x in 0..size {
            let l = cube.get(face, x, y);
            let a = sa[y * size + x];
            power[0] += l.x as f64 * a;
            power[1] += l.y as f64 * a;
            power[2] += l.z as f64 * a;
        }
    }
    LightSet {
        lights: vec![Light {
            direction: face.direction(0.0, 0.0),
            power,
            solid_angle: sa.iter().sum(),
            face,
            faces: vec![face],
            rect: [0, 0, size, size],
            energy_share: 1.0,
        }],
        split: SplitMode::Global,
        face_size: size,
        total_power: power,
        floor_regions: 0,
    }
}

/// Derived on paper: the +Y face of constant radiance L seen from a point with normal +Y is
/// a square of half-side 1 at unit height, centred above it. Its cosine-weighted solid
/// angle is π times the point-to-parallel-square form factor, summed over the four corner
/// rectangles 1 × 1 of Howell's catalogue, F = (1/2π)·2·(1/√2)·atan(1/√2) each:
/// `∫ (n·ω) dω = 2√2·atan(1/√2) = 1.7408395…`, so the diffuse term is
/// `L · 2√2·atan(1/√2)/π = 0.55412642… · L`. For a tilted normal still seeing the whole face
/// the integral is linear in n: `L · n_y · 1.7408395…/π`.
#[test]
fn diffuse_of_a_face_above_the_horizon_is_the_form_factor() {
    let l = 2.5f32;
    let cube = CubeMap::from_fn(16, |f, x, y| {
        // Non-constant radiance elsewhere must not matter; the face itself is constant.
        if f == Face::PosY {
            Rgb::splat(l)
        } else {
            Rgb::new(x as f32, y as f32, 1.0)
        }
    });
    let set = one_face_set(&cube, Face::PosY);
    let region = &region_lights(&cube, &set)[0];
    let form = 2.0 * 2f64.sqrt() * (1.0 / 2f64.sqrt()).atan() / std::f64::consts::PI;
    assert!((form - 0.554_126_42).abs() < 1e-8);
    let got = region_diffuse(region, Vec3::Y);
    let expect = (l as f64 * form) as f32;
    // Float rounding: the vector irradiance is summed in f64 over 256 texels and rounded to
    // f32 once, then dotted in f32; 1e-6 relative covers both.
    for c in got.to_array() {
        assert!((c - expect).abs() <= 1e-6 * expect, "{c} against {expect}");
    }
    let n = Vec3::new(0.1, 1.0, 0.05).normalize();
    assert_eq!(side(&region.quads, n), Side::Above);
    let expect = (l as f64 * n.y as f64 * form) as f32;
    for c in region_diffuse(region, n).to_array() {
        assert!((c - expect).abs() <= 1e-6 * expect, "{c} against {expect}");
    }
}

/// Above the horizon the region's vector irradiance equals the per-texel clipped cosine
/// integrals (an independent path: polygon clipping instead of vector solid angles) for any
/// radiance inside the region, to float rounding.
#[test]
fn diffuse_above_the_horizon_is_exact_for_any_radiance() {
    let cube = CubeMap::from_fn(8, |f, x, y| {
        Rgb::new(
            1.0 + (x * 7 + y * 3) as f32,
            0.5 + (f.index() + y) as f32,
            ((x * y) % 5) as f32,
        )
    });
    let set = median_cut(&cube, 24, SplitMode::Global).unwrap();
    let regions = region_lights(&cube, &set);
    let normals = [
        Vec3::new(0.2, 0.9, 0.1),
        Vec3::new(-0.7, 0.1, 0.7),
        Vec3::new(0.0, -1.0, 0.05),
    ]
    .map(Vec3::normalize);
    let mut checked = 0;
    for n in normals {
        for (light, region) in set.lights.iter().zip(&regions) {
            if side(&region.quads, n) != Side::Above {
                continue;
            }
            let [x0, y0, x1, y1] = light.rect;
            let mut sum = glam::DVec3::ZERO;
            for &face in &light.faces {
                for y in y0..y1 {
                    for x in x0..x1 {
                        let q = rect_corners(face, [x, y, x + 1, y + 1], cube.size)
                            .map(|c| c.as_vec3());
                        let c = clipped_cosine(&q, n) as f64;
                        sum += cube.get(face, x, y).as_dvec3() * c;
                    }
                }
            }
            let expect = sum / std::f64::consts::PI;
            let got = region_diffuse(region, n).as_dvec3();
            let err = (got - expect).abs().max_element();
            assert!(
                err <= 2e-5 * expect.max_element().max(1e-3),
                "{got} against {expect}"
            );
            checked += 1;
        }
    }
    assert!(checked > 10, "only {checked} regions above the horizon");
}

/// White furnace of the diffuse term: under L ≡ 1 the regions' diffuse terms sum to exactly
/// 1 for every normal, straddling regions included (their below-horizon part is exact for
/// constant radiance).
#[test]
fn diffuse_furnace_sums_to_one() {
    let cube = CubeMap::filled(16, Rgb::ONE);
    for n_lights in [6, 24, 64] {
        let set = median_cut(&cube, n_lights, SplitMode::Global).unwrap();
        let regions = region_lights(&cube, &set);
        for n in [
            Vec3::Y,
            Vec3::new(0.3, 0.4, -0.86),
            Vec3::new(-0.9, 0.05, 0.43),
            Vec3::new(0.577, -0.577, 0.577),
        ] {
            let n = n.normalize();
            let sum: Rgb = regions.iter().map(|r| region_diffuse(r, n)).sum();
            for c in sum.to_array() {
                // f32 polygon clipping of up to 64 regions: 1e-4.
                assert!((c - 1.0).abs() < 1e-4, "N = {n_lights}, n = {n}: {sum}");
            }
        }
    }
}

#[test]
fn prefilter_keeps_a_constant_environment_constant() {
    let cube = CubeMap::filled(32, Rgb::new(0.5, 1.0, 2.0));
    for g in [0.0, 0.5, 0.9, 0.99] {
        let u = prefilter_phong(&cube, Lobe::from_gloss(g));
        for c in &u.data {
            assert!(
                (*c - Rgb::new(0.5, 1.0, 2.0)).abs().max_element() < 1e-5,
                "g = {g}: {c}"
            );
        }
    }
}

/// One bright texel: the prefiltered value along r is the lobe at the texel, `L Ω K_s(r·ω)`
/// (the normalising mass is 1 to within the discretisation, checked at 3 %).
#[test]
fn prefilter_of_one_texel_is_the_lobe() {
    let size = 32;
    let mut cube = CubeMap::filled(size, Rgb::ZERO);
    let (face, x, y) = (Face::PosZ, 13, 17);
    *cube.get_mut(face, x, y) = Rgb::splat(1000.0);
    let omega = crate::cube::texel_solid_angle(x, y, size);
    let w = cube.texel_direction(face, x, y);
    let s = 10.0;
    let u = prefilter_phong(&cube, Lobe::Phong { exponent: s });
    assert_eq!(u.size, prefilter_face(s, size));
    for (f, ux, uy) in [(Face::PosZ, 8, 8), (Face::PosZ, 3, 12), (Face::PosX, 10, 9)] {
        let r = u.texel_direction(f, ux, uy);
        let expect = 1000.0 * omega * crate::model::phong_lobe(s, r.dot(w) as f64);
        let got = u.get(f, ux, uy).x as f64;
        assert!(
            (got - expect).abs() <= 0.03 * expect + 1e-6,
            "{f:?} {ux} {uy}: {got} against {expect}"
        );
    }
}

#[test]
fn downsample_keeps_power() {
    let cube = CubeMap::from_fn(16, |f, x, y| {
        Rgb::splat((f.index() * 31 + x * 7 + y) as f32)
    });
    let small = downsample(&cube, 4);
    let (a, b) = (cube.total_power(), small.total_power());
    for c in 0..3 {
        assert!((a[c] - b[c]).abs() < 1e-4 * a[c], "{a:?} {b:?}");
    }
}

fn share(visibility: f32, above: f32, w: f32, l: f32) -> super::glossy::Share {
    super::glossy::Share {
        visibility,
        above,
        weight: Rgb::splat(w),
        mean_radiance: Rgb::splat(l),
    }
}

#[test]
fn shares_weight_the_unshadowed_lobe() {
    let u = Rgb::new(2.0, 4.0, 0.0);
    // All visible and above: the lobe times the horizon factor.
    let all_lit = shared_glossy(
        u,
        0.8,
        [share(1.0, 1.0, 0.3, 1.0), share(1.0, 1.0, 0.7, 2.0)],
    );
    assert!((all_lit - u * 0.8).abs().max_element() < 1e-6, "{all_lit}");
    // Half the lobe's light in a shadowed region.
    let half = shared_glossy(
        u,
        1.0,
        [share(0.0, 1.0, 0.5, 1.0), share(1.0, 1.0, 0.5, 1.0)],
    );
    assert!((half - u * 0.5).abs().max_element() < 1e-6, "{half}");
    // A channel without shares keeps its (zero) value; no NaN.
    let none = shared_glossy(
        u,
        1.0,
        [super::glossy::Share {
            weight: Rgb::new(1.0, 1.0, 0.0),
            ..share(0.0, 1.0, 0.0, 1.0)
        }],
    );
    assert_eq!(none, Rgb::ZERO);
}

/// Derived on paper: two regions of equal unit-radiance share, one above the horizon and
/// one below. Under a constant environment (equal radiance) ρ_L = ρ₁ = ½ and the term is
/// `H·U` whatever H is; with the upper region four times as bright, ρ_L = 4/5 against
/// ρ₁ = ½, and the term is `H·U·(4/5)/(1/2) = 1.6·H·U` (capped at the visible unclipped
/// lobe, U).
#[test]
fn horizon_ratio_keeps_the_bright_side() {
    let u = Rgb::ONE;
    let constant = shared_glossy(
        u,
        0.5,
        [share(1.0, 1.0, 1.0, 1.0), share(1.0, 0.0, 1.0, 1.0)],
    );
    assert!(
        (constant - Rgb::splat(0.5)).abs().max_element() < 1e-6,
        "{constant}"
    );
    let bright = shared_glossy(
        u,
        0.4,
        [share(1.0, 1.0, 4.0, 4.0), share(1.0, 0.0, 1.0, 1.0)],
    );
    assert!(
        (bright - Rgb::splat(0.64)).abs().max_element() < 1e-6,
        "{bright}"
    );
    let capped = shared_glossy(
        u,
        0.7,
        [share(1.0, 1.0, 4.0, 4.0), share(1.0, 0.0, 1.0, 1.0)],
    );
    assert!((capped - Rgb::ONE).abs().max_element() < 1e-6, "{capped}");
    // With the bright region shadowed the cap is the dim region's part of the lobe, 1/5.
    let dark = shared_glossy(
        u,
        0.7,
        [share(0.0, 1.0, 4.0, 4.0), share(1.0, 0.0, 1.0, 1.0)],
    );
    assert!(dark.max_element() <= 0.2 + 1e-6, "{dark}");
}

/// The horizon fraction of a straddling region is its cosine-weighted fraction: the +Y face
/// seen from a normal along +X is cut in half by the plane x = 0.
#[test]
fn straddling_face_is_half_above() {
    let cube = CubeMap::filled(8, Rgb::ONE);
    let set = one_face_set(&cube, Face::PosY);
    let region = &region_lights(&cube, &set)[0];
    let t = region_terms(region, Vec3::X);
    assert!((t.above - 0.5).abs() < 1e-5, "{}", t.above);
    assert_eq!(region_terms(region, Vec3::Y).above, 1.0);
    assert_eq!(region_terms(region, -Vec3::Y).above, 0.0);
}

/// Relative tolerance of the cell sum against the per-texel integral when radiance is
/// constant over each cell: both are exact, and differ by f32 rounding of the clipped cosine
/// integrals (a few ulps of each of 16 cells against 256 texels, summed).
const CELL_EXACT_REL: f32 = 2e-4;

/// The diffuse term of a straddling region is summed over its cells, so where radiance is
/// constant over each cell (here 16 cells of 4×4 texels, values 1 … 31) it is the exact
/// clipped integral, `Σ_t L_t ∫_t (n·ω)⁺ dω / π` summed texel by texel, for normals whose
/// horizon crosses the face anywhere. The region's mean radiance alone (one cell) misses it
/// by several per cent for the same normals, so the case tells the two apart.
#[test]
fn straddling_diffuse_is_exact_for_radiance_constant_per_cell() {
    let size = 16;
    let cube = CubeMap::from_fn(size, |_, x, y| {
        Rgb::splat(1.0 + 2.0 * ((x / 4) + 4 * (y / 4)) as f32)
    });
    let set = one_face_set(&cube, Face::PosZ);
    let region = &region_lights(&cube, &set)[0];
    assert_eq!(region.cells.len(), CELLS_PER_SIDE * CELLS_PER_SIDE);
    let normals = [
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.3, 0.8, 0.2),
        Vec3::new(-0.7, 0.4, -0.1),
        Vec3::new(0.2, -0.9, 0.35),
    ];
    for n in normals.map(Vec3::normalize) {
        let mut exact = 0.0f64;
        for y in 0..size {
            for x in 0..size {
                let q = rect_corners(Face::PosZ, [x, y, x + 1, y + 1], size).map(|c| c.as_vec3());
                exact += cube.get(Face::PosZ, x, y).x as f64 * clipped_cosine(&q, n) as f64;
            }
        }
        let exact = (exact / std::f64::consts::PI) as f32;
        assert_eq!(side(&region.quads, n), Side::Straddles, "{n}");
        let got = region_terms(region, n).diffuse.x;
        assert!(
            (got - exact).abs() <= CELL_EXACT_REL * exact,
            "n = {n}: {got} against {exact}"
        );
        let d = n.dot(region.vector_irradiance[0]);
        let one_cell = (d + region.mean_radiance.x * clipped_cosine(&region.quads[0], -n)) / PI;
        assert!(
            (one_cell - exact).abs() > 0.02 * exact,
            "n = {n}: one cell {one_cell} is already within 2 % of {exact}"
        );
    }
}

/// The g = 0 lobe from the regions' moments under a constant environment of radiance 1 is
/// the lobe's fraction above the horizon, derived on paper for two cases: r = n keeps the
/// whole clamped-cosine lobe (1), and r in n's horizon plane keeps the half of it on n's side
/// (0.5, by the symmetry of the lobe about the plane). Every region of a 24-region cut
/// takes part, straddling ones through their cells. Tolerance: rounding of 24 regions' sums.
#[test]
fn moment_glossy_furnace_at_g0() {
    use super::glossy::moment_glossy;
    let cube = CubeMap::filled(16, Rgb::ONE);
    let set = median_cut(&cube, 24, SplitMode::Global).unwrap();
    let regions = region_lights(&cube, &set);
    let total =
        |n: Vec3, r: Vec3| -> f32 { regions.iter().map(|g| moment_glossy(g, n, r, 1.0).x).sum() };
    for n in [
        Vec3::Y,
        Vec3::new(0.3, 0.9, -0.2).normalize(),
        Vec3::new(-0.6, -0.1, 0.7).normalize(),
    ] {
        let t = n.any_orthonormal_vector();
        assert!(
            (total(n, n) - 1.0).abs() < 1e-4,
            "r = n = {n}: {}",
            total(n, n)
        );
        assert!(
            (total(n, t) - 0.5).abs() < 1e-4,
            "n = {n}, r = {t}: {}",
            total(n, t)
        );
    }
}

/// With radiance constant over each cell the moment lobe at g = 0 is the exact integral
/// `Σ_t L_t ∫_{t ∩ H_n ∩ H_r} (r·ω) dω / π`, summed texel by texel, for pairs (n, r) whose
/// horizons both cross the region. Tolerance as [`CELL_EXACT_REL`].
#[test]
fn moment_glossy_is_exact_for_radiance_constant_per_cell() {
    use super::glossy::moment_glossy;
    use super::polygon::clipped_cosine_within;
    let size = 16;
    let cube = CubeMap::from_fn(size, |_, x, y| {
        Rgb::splat(1.0 + 2.0 * ((x / 4) + 4 * (y / 4)) as f32)
    });
    let set = one_face_set(&cube, Face::PosZ);
    let region = &region_lights(&cube, &set)[0];
    let pairs = [
        (Vec3::new(1.0, 0.0, 0.2), Vec3::new(0.2, 0.9, 0.1)),
        (Vec3::new(0.3, 0.8, 0.2), Vec3::new(-0.5, -0.2, 0.3)),
        (Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.7, 0.0, 0.1)),
    ];
    for (n, r) in pairs.map(|(a, b)| (a.normalize(), b.normalize())) {
        let mut exact = 0.0f64;
        for y in 0..size {
            for x in 0..size {
                let q = rect_corners(Face::PosZ, [x, y, x + 1, y + 1], size).map(|c| c.as_vec3());
                exact +=
                    cube.get(Face::PosZ, x, y).x as f64 * clipped_cosine_within(&q, n, r) as f64;
            }
        }
        let exact = (exact / std::f64::consts::PI) as f32;
        let got = moment_glossy(region, n, r, 1.0).x;
        assert!(
            (got - exact).abs() <= CELL_EXACT_REL * exact,
            "n = {n}, r = {r}: {got} against {exact}"
        );
    }
}

/// The cell grid describes the cells it sits beside: cell `(face q, row j, column i)`, at
/// index `(q·rows + j)·columns + i`, has for corners the unit directions through the grid's
/// edges (the layout the shading pass classifies cells by, without reading their corners).
/// Checked on every region of a 64-region cut, several of which span their rectangle on
/// fewer texels than cells a side, and on a cut of 3 regions spanning several faces each.
#[test]
fn the_cell_grid_locates_every_cell() {
    let size = 32;
    let cube = CubeMap::from_fn(size, |f, x, y| {
        Rgb::splat(0.1 + (f.index() * 7 + x * 3 + y) as f32 % 11.0)
    });
    for n in [3usize, 64] {
        let set = median_cut(&cube, n, SplitMode::Global).expect("median cut");
        for region in region_lights(&cube, &set) {
            let g = &region.grid;
            let (cols, rows) = (g.x_edges.len() - 1, g.y_edges.len() - 1);
            assert_eq!(g.faces.len(), region.quads.len());
            assert_eq!(region.cells.len(), g.faces.len() * rows * cols);
            for (q, &face) in g.faces.iter().enumerate() {
                for j in 0..rows {
                    for i in 0..cols {
                        let cell = &region.cells[(q * rows + j) * cols + i];
                        let at = |x: usize, y: usize| {
                            face.direction(g.coordinate(g.x_edges[x]), g.coordinate(g.y_edges[y]))
                                .normalize()
                        };
                        let want = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                        for (c, w) in cell.quad.iter().zip(want) {
                            assert!(
                                (*c - w).length() < 1e-6,
                                "N = {n}, face {q}, cell ({i}, {j}): corner {c} is not {w}"
                            );
                        }
                    }
                }
            }
        }
    }
}
