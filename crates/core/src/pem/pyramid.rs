//! The PEM pyramid: seamless padding, shrink, filter, masking (paper §3.2, Fig. 2; the exact
//! arithmetic is written out in the [module docs](super)).

use super::{sample, PemError, PyramidSpec, Storage, Weighting};
use crate::cube::{face_solid_angles, CubeMap, Face};
use crate::Rgb;
use glam::Vec3;
use rayon::prelude::*;

/// Width of the border gathered around each face for the 5-tap filter, texels.
pub(super) const PAD: usize = 2;

/// Number of pyramid levels for faces of `face_size` texels: `floor(log2(S)) + 1`, so that the
/// last level has one texel per face (`log2(S) + 1` for the powers of two the pyramid is
/// built on). `0` for `face_size = 0`.
pub fn level_count(face_size: usize) -> usize {
    if face_size == 0 {
        0
    } else {
        face_size.ilog2() as usize + 1
    }
}

/// ω per texel of one face of `size` texels, row-major: the `f32` of the exact solid angle
/// [`crate::cube::texel_solid_angle`] (the same on all six faces).
pub fn solid_angle_table(size: usize) -> Vec<f32> {
    face_solid_angles(size)
        .into_iter()
        .map(|w| w as f32)
        .collect()
}

/// The texel weights ω of one face of `size` texels under `weighting`: all 1 for
/// [`Weighting::Uniform`], [`solid_angle_table`] for [`Weighting::SolidAngle`].
pub fn texel_weights(size: usize, weighting: Weighting) -> Vec<f32> {
    match weighting {
        Weighting::Uniform => vec![1.0; size * size],
        Weighting::SolidAngle => solid_angle_table(size),
    }
}

type IVec = [i64; 3];

fn dot(a: IVec, b: IVec) -> i64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The integer frame `(u, v, n)` of a face with `Face::direction(a, b) = a·u + b·v + n`,
/// read off [`Face::direction`] itself (its components are exactly 0 or ±1).
fn face_frame(face: Face) -> (IVec, IVec, IVec) {
    let to_i = |v: Vec3| [v.x as i64, v.y as i64, v.z as i64];
    let n = face.direction(0.0, 0.0);
    let u = face.direction(1.0, 0.0) - n;
    let v = face.direction(0.0, 1.0) - n;
    (to_i(u), to_i(v), to_i(n))
}

/// The source texel of padded position `(x, y)` (face coordinates, each in `−2..S+2`) of
/// `face`, by exact integer geometry on a cube of half-edge `S` measured in half-texels:
/// texel centres sit at odd coordinates `2x + 1 − S`, the face edges at `±S`.
///
/// * Inside the face: the texel itself.
/// * Past one edge by `d` half-texels (`d = 1` for the first pad ring, 3 for the second): the
///   point is folded over the cube edge onto the neighbouring face, `d` half-texels in from
///   that edge, so one step across lands on the neighbour's outermost row or column and two
///   steps on the next one. On faces too small for that (`S = 1`) the fold stops at the
///   neighbour's far row.
/// * Past two edges (a corner pad): the row is first clamped into the face (`y` for the
///   left/right pads), then the texel is stepped across the left or right edge. The corner pad
///   thus repeats the x-neighbour's texel next to it; a cube corner has no fourth face to read.
pub(super) fn pad_source_index(face: Face, x: i64, y: i64, size: usize) -> u32 {
    let s = size as i64;
    let inside = |v: i64| (0..s).contains(&v);
    let y = if !inside(x) { y.clamp(0, s - 1) } else { y };
    if inside(x) && inside(y) {
        return (face.index() * size * size) as u32 + (y * s + x) as u32;
    }
    let (u, v, n) = face_frame(face);
    let (a, b) = (2 * x + 1 - s, 2 * y + 1 - s);
    let mut p: IVec = [0; 3];
    for i in 0..3 {
        p[i] = a * u[i] + b * v[i] + s * n[i];
    }
    // Exactly one component leaves the cube: the axis of the neighbouring face.
    let axis = (0..3)
        .find(|&i| p[i].abs() > s)
        .expect("a pad texel lies past exactly one face edge");
    let sign = p[axis].signum();
    let d = (p[axis].abs() - s).min(2 * s - 1);
    p[axis] = sign * s;
    for i in 0..3 {
        // Move inwards along this face's normal by d: the fold over the edge.
        p[i] -= d * n[i];
    }
    let mut normal: IVec = [0; 3];
    normal[axis] = sign;
    let neighbour = Face::ALL
        .into_iter()
        .find(|&f| face_frame(f).2 == normal)
        .expect("every axis direction is a face normal");
    let (nu, nv, _) = face_frame(neighbour);
    let (na, nb) = (dot(p, nu), dot(p, nv));
    let (nx, ny) = ((na + s - 1) / 2, (nb + s - 1) / 2);
    debug_assert!(
        inside(nx) && inside(ny),
        "{face:?} ({x}, {y}) -> {neighbour:?} ({nx}, {ny})"
    );
    (neighbour.index() * size * size) as u32 + (ny * s + nx) as u32
}

/// The gather table of the seamless filter: for each face `f` (0..6), each padded row `py` in
/// `0..S+4` and padded column `px` in `0..S+4` (row-major, face after face), the index
/// `face·S² + sy·S + sx` of the texel read at face position `(px − 2, py − 2)`.
///
/// Inside the face that is the texel itself; in the two-texel border it is the texel of the
/// neighbouring face that touches this face across the edge (one step across: the
/// neighbour's outermost row or column; two steps: the next one), derived with exact integer
/// arithmetic from [`Face::direction`]. Corner pads, outside in both x and y, have no true
/// neighbour (they lie past a cube corner): they clamp the row into the face and then step
/// across the left or right edge (the texel of the adjacent x-pad); [`filter`] reads them as
/// the mean of that texel, the y-pad at the clamped column and the face's corner texel. At
/// `S = 1` (where two steps would leave the
/// neighbouring face) the fold stops at the neighbour's far row; every entry is a valid index
/// for all `S ≥ 1`.
pub fn pad_table(size: usize) -> Vec<u32> {
    let p = size + 2 * PAD;
    let mut out = Vec::with_capacity(6 * p * p);
    for face in Face::ALL {
        for py in 0..p {
            for px in 0..p {
                out.push(pad_source_index(
                    face,
                    px as i64 - PAD as i64,
                    py as i64 - PAD as i64,
                    size,
                ));
            }
        }
    }
    out
}

/// One shrink step (paper Fig. 2): each texel of the half-size level is
/// `Σ_j ω_j c_j / Σ_j ω_j` over its 2×2 block in the order (2x, 2y), (2x+1, 2y), (2x, 2y+1),
/// (2x+1, 2y+1), with ω from [`texel_weights`] of the input level. The face size must be a
/// power of two; a level of one texel per face is returned unchanged (an odd size drops its
/// last row and column).
pub fn shrink(level: &CubeMap, weighting: Weighting) -> CubeMap {
    let s = level.size;
    if s <= 1 {
        return level.clone();
    }
    let h = s / 2;
    let w = texel_weights(s, weighting);
    let mut data = Vec::with_capacity(6 * h * h);
    for f in 0..6 {
        let base = f * s * s;
        for y in 0..h {
            for x in 0..h {
                let mut num = Rgb::ZERO;
                let mut den = 0.0f32;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let i = (2 * y + dy) * s + 2 * x + dx;
                    num += w[i] * level.data[base + i];
                    den += w[i];
                }
                data.push(num / den);
            }
        }
    }
    CubeMap { size: h, data }
}

/// The value `c` and weight `ω` the filter reads at padded position `(px, py)` of one face
/// (`table` is that face's part of [`pad_table`], `p = S + 4`): the source texel's, except at a
/// corner pad (outside the face in both x and y, past a cube corner, where no fourth face
/// exists), which reads the mean of the three texels that meet at the corner, as the seamless
/// bilinear lookup does ([module docs](super), "Sampling"): the x-pad at the clamped row (the
/// table's entry), the y-pad at the clamped column, and the face's own corner texel, with
/// `c = Σ ω_i c_i / Σ ω_i` and `ω = Σ ω_i / 3`, each sum in that order in `f32`.
fn padded_sample(
    level: &CubeMap,
    table: &[u32],
    w: &[f32],
    (px, py): (usize, usize),
) -> (Rgb, f32) {
    let s = level.size;
    let p = s + 2 * PAD;
    let n = s * s;
    let inside = |v: usize| (PAD..s + PAD).contains(&v);
    if inside(px) || inside(py) {
        let src = table[py * p + px] as usize;
        return (level.data[src], w[src % n]);
    }
    let (cx, cy) = (px.clamp(PAD, s + PAD - 1), py.clamp(PAD, s + PAD - 1));
    let mut num = Rgb::ZERO;
    let mut den = 0.0f32;
    for src in [table[py * p + px], table[py * p + cx], table[cy * p + cx]] {
        let wi = w[src as usize % n];
        num += wi * level.data[src as usize];
        den += wi;
    }
    (num / den, den / 3.0)
}

/// The seamless separable 5-tap filter of one level (module docs, "filter"): the padded face
/// gathered through [`pad_table`] (corner pads as `padded_sample` reads them), a row pass
/// over all `S + 4` padded rows, then a column pass, each tap weighted by the sample's ω,
/// normalised by the summed weights. `taps` must be non-negative with a positive sum (every
/// [`super::FilterKind`]'s are).
pub fn filter(level: &CubeMap, taps: &[f32; 5], weighting: Weighting) -> CubeMap {
    let s = level.size;
    let p = s + 2 * PAD;
    let pad = pad_table(s);
    let w = texel_weights(s, weighting);
    let n = s * s;
    let mut data = vec![Rgb::ZERO; 6 * n];
    let mut padded = vec![(Rgb::ZERO, 0.0f32); p * p];
    let mut rows = vec![Rgb::ZERO; p * s];
    let mut row_w = vec![0.0f32; p * s];
    for f in 0..6 {
        let table = &pad[f * p * p..(f + 1) * p * p];
        for py in 0..p {
            for px in 0..p {
                padded[py * p + px] = padded_sample(level, table, &w, (px, py));
            }
        }
        for py in 0..p {
            for x in 0..s {
                let mut r = Rgb::ZERO;
                let mut wsum = 0.0f32;
                for (k, &t) in taps.iter().enumerate() {
                    let (c, omega) = padded[py * p + x + k];
                    let wk = t * omega;
                    r += wk * c;
                    wsum += wk;
                }
                rows[py * s + x] = r;
                row_w[py * s + x] = wsum;
            }
        }
        let out = &mut data[f * n..(f + 1) * n];
        for y in 0..s {
            for x in 0..s {
                let mut num = Rgb::ZERO;
                let mut den = 0.0f32;
                for (k, &t) in taps.iter().enumerate() {
                    num += t * rows[(y + k) * s + x];
                    den += t * row_w[(y + k) * s + x];
                }
                out[y * s + x] = num / den;
            }
        }
    }
    CubeMap { size: s, data }
}

/// Rounds every channel of every texel to half precision (`half::f16::from_f32(v).to_f32()`,
/// round to nearest even; beyond ±65504 it becomes ±∞).
pub fn round_to_f16(cube: &mut CubeMap) {
    let r = |v: f32| half::f16::from_f32(v).to_f32();
    for c in &mut cube.data {
        *c = Rgb::new(r(c.x), r(c.y), r(c.z));
    }
}

/// A MIP pyramid of a cube map: `levels[0]` has faces of size `S`, each next level half the
/// size, the last one texel per face.
#[derive(Clone, Debug, PartialEq)]
pub struct Pyramid {
    /// The levels, finest first.
    pub levels: Vec<CubeMap>,
}

impl Pyramid {
    /// Face size of level 0.
    pub fn face_size(&self) -> usize {
        self.levels.first().map_or(0, |l| l.size)
    }

    /// Trilinear, seamless lookup at direction `d` and fractional level `lambda` (clamped to
    /// `[0, levels − 1]`): bilinear within levels `⌊λ⌋` and `⌊λ⌋ + 1`
    /// ([`super::sample_bilinear_seamless`]), blended linearly, as a hardware
    /// `textureSampleLevel` on a cube map does. An empty pyramid gives black.
    pub fn sample(&self, d: Vec3, lambda: f32) -> Rgb {
        sample::trilinear(self.levels.len(), lambda, |l| {
            sample::sample_level(&self.levels[l], d)
        })
    }
}

/// Builds the pyramid of `level0` (module docs): level `l + 1 = filter(shrink(level l))` down
/// to one texel per face, each level filtered with its own taps
/// ([`super::LevelTaps::for_face_size`] of the level made), rounding each level to half
/// precision first when `spec.storage` is [`Storage::F16`]. The face size should be a power of
/// two ([`super::check_face_size`]); otherwise the levels shrink by integer halving.
pub fn build_pyramid(level0: &CubeMap, spec: &PyramidSpec) -> Pyramid {
    let store = |mut c: CubeMap| {
        if spec.storage == Storage::F16 {
            round_to_f16(&mut c);
        }
        c
    };
    let mut levels = vec![store(level0.clone())];
    while let Some(prev) = levels.last().filter(|l| l.size > 1) {
        let shrunk = shrink(prev, spec.weighting);
        let taps = spec.taps.for_face_size(shrunk.size);
        let next = filter(&shrunk, &taps, spec.weighting);
        levels.push(store(next));
    }
    Pyramid { levels }
}

/// A copy of `cube` with every texel whose `region_map` entry is not `region` set to zero
/// (paper §4: each PEM starts as the whole map with the other regions blackened).
/// `region_map` holds one region per texel in [`CubeMap::index`] order (median cut's
/// `LightSet::region_map`); texels without an entry (a short map) count as outside.
pub fn mask_region(cube: &CubeMap, region_map: &[u32], region: u32) -> CubeMap {
    let mut data = vec![Rgb::ZERO; cube.data.len()];
    for ((out, &c), &r) in data.iter_mut().zip(&cube.data).zip(region_map) {
        if r == region {
            *out = c;
        }
    }
    CubeMap {
        size: cube.size,
        data,
    }
}

/// Checks that `region_map` has one entry per texel of `cube` and that every entry is below
/// `n_regions`; the error names `region_map`.
pub fn check_region_map(
    cube: &CubeMap,
    region_map: &[u32],
    n_regions: usize,
) -> Result<(), PemError> {
    if region_map.len() != cube.data.len() {
        return Err(PemError::RegionMapLength {
            got: region_map.len(),
            expected: cube.data.len(),
        });
    }
    match region_map.iter().position(|&r| r as usize >= n_regions) {
        Some(index) => Err(PemError::RegionOutOfRange {
            index,
            region: region_map[index],
            n_regions,
        }),
        None => Ok(()),
    }
}

/// The PEM pyramids of all `n_regions` regions, in region order, built in parallel (rayon):
/// `build_pyramid(mask_region(cube, region_map, i), spec)` for each region `i`. Texels whose
/// region is `≥ n_regions` belong to no PEM; [`check_region_map`] reports such maps.
pub fn build_pems(
    cube: &CubeMap,
    region_map: &[u32],
    n_regions: usize,
    spec: &PyramidSpec,
) -> Vec<Pyramid> {
    (0..n_regions)
        .into_par_iter()
        .map(|r| build_pyramid(&mask_region(cube, region_map, r as u32), spec))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pem::{FilterKind, LevelTaps, IDENTITY_TAPS};

    /// The four corners of texel `i` (a `pad_table`-style index) on the cube of half-edge `S`
    /// in half-texel units: exact integer points, shared between texels that touch.
    fn corners(i: u32, size: usize) -> Vec<IVec> {
        let n = size * size;
        let face = Face::from_index(i as usize / n).unwrap();
        let (x, y) = (
            (i as usize % n % size) as i64,
            (i as usize % n / size) as i64,
        );
        let s = size as i64;
        let (u, v, nn) = face_frame(face);
        let mut out = Vec::new();
        for (da, db) in [(0, 0), (2, 0), (0, 2), (2, 2)] {
            let (a, b) = (2 * x - s + da, 2 * y - s + db);
            out.push([0, 1, 2].map(|k| a * u[k] + b * v[k] + s * nn[k]));
        }
        out
    }

    /// Two texels share an edge iff they share exactly two corners.
    fn edge_adjacent(i: u32, j: u32, size: usize) -> bool {
        let ci = corners(i, size);
        corners(j, size).iter().filter(|c| ci.contains(c)).count() == 2
    }

    #[test]
    fn level_count_reaches_one_texel() {
        assert_eq!(level_count(1), 1);
        assert_eq!(level_count(2), 2);
        assert_eq!(level_count(128), 8);
        assert_eq!(level_count(512), 10);
    }

    #[test]
    fn pad_table_is_identity_inside_and_valid_everywhere() {
        for size in [1usize, 2, 3, 4, 8] {
            let p = size + 4;
            let t = pad_table(size);
            assert_eq!(t.len(), 6 * p * p);
            assert!(
                t.iter().all(|&i| (i as usize) < 6 * size * size),
                "size {size}"
            );
            for f in 0..6 {
                for y in 0..size {
                    for x in 0..size {
                        let got = t[f * p * p + (y + 2) * p + x + 2] as usize;
                        assert_eq!(got, f * size * size + y * size + x);
                    }
                }
            }
        }
    }

    /// Every edge pad texel's source touches, across an edge in 3D, the texel next to it
    /// towards the face (the face's border texel for the first ring, the first ring's source
    /// for the second), and is not a texel of the face itself.
    #[test]
    fn pad_sources_are_adjacent_across_cube_edges() {
        for size in [2usize, 4, 8] {
            let p = size + 4;
            let t = pad_table(size);
            let s = size as i64;
            for f in 0..6 {
                let at = |x: i64, y: i64| t[f * p * p + ((y + 2) * p as i64 + x + 2) as usize];
                let own = |i: u32| i as usize / (size * size) == f;
                for along in 0..s {
                    for (step_x, step_y, start_x, start_y) in [
                        (-1i64, 0i64, 0i64, along),
                        (1, 0, s - 1, along),
                        (0, -1, along, 0),
                        (0, 1, along, s - 1),
                    ] {
                        let mut prev = at(start_x, start_y);
                        for k in 1..=2 {
                            let src = at(start_x + k * step_x, start_y + k * step_y);
                            assert!(!own(src), "size {size} face {f}: pad reads its own face");
                            assert!(
                                edge_adjacent(prev, src, size),
                                "size {size} face {f} along {along} step {k}"
                            );
                            prev = src;
                        }
                    }
                }
            }
        }
    }

    /// The corner rule: a corner pad repeats the x-pad of the same side at the clamped row.
    #[test]
    fn corner_pads_repeat_the_x_neighbour() {
        for size in [1usize, 2, 4] {
            let p = size + 4;
            let t = pad_table(size);
            for f in 0..6 {
                for py in (0..2).chain(size + 2..size + 4) {
                    for px in (0..2).chain(size + 2..size + 4) {
                        let row = py.clamp(2, size + 1);
                        assert_eq!(
                            t[f * p * p + py * p + px],
                            t[f * p * p + row * p + px],
                            "size {size} face {f} ({px}, {py})"
                        );
                    }
                }
            }
        }
    }

    /// At S = 1 the first ring of each face is its four neighbours (every face but itself and
    /// its opposite), each once.
    #[test]
    fn single_texel_faces_read_their_four_neighbours() {
        let t = pad_table(1);
        for f in 0..6 {
            let ring: Vec<u32> = [(1, 2), (3, 2), (2, 1), (2, 3)]
                .iter()
                .map(|&(x, y)| t[f * 25 + y * 5 + x])
                .collect();
            let mut sorted = ring.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), 4, "face {f}: {ring:?}");
            assert!(!ring.contains(&(f as u32)) && !ring.contains(&((f ^ 1) as u32)));
        }
    }

    /// A constant map stays constant at every level, for every filter and both weightings:
    /// every output texel is a normalised weighted mean of equal values.
    #[test]
    fn constant_map_stays_constant() {
        const CONST_TOL: f32 = 1e-6; // relative; a weighted mean of equal f32 values
        let c = Rgb::new(0.25, 1.0, 3.0);
        let cube = CubeMap::filled(16, c);
        for f in FilterKind::ALL {
            for w in [Weighting::Uniform, Weighting::SolidAngle] {
                let pyr = build_pyramid(&cube, &PyramidSpec::new(&f, w));
                assert_eq!(pyr.levels.len(), 5);
                for (l, level) in pyr.levels.iter().enumerate() {
                    assert_eq!(level.size, 16 >> l);
                    for v in &level.data {
                        let rel = ((*v - c) / c).abs().max_element();
                        assert!(rel <= CONST_TOL, "{f} {w} level {l}: {v}");
                    }
                }
            }
        }
    }

    /// Known answer of the shrink: uniform weights give the plain mean; solid-angle weights
    /// give `Σ ω c / Σ ω` with the exact solid angles of the four children.
    #[test]
    fn shrink_is_the_weighted_two_by_two_mean() {
        const MEAN_TOL: f32 = 1e-6;
        let cube = CubeMap::from_fn(4, |f, x, y| Rgb::splat((f.index() * 16 + y * 4 + x) as f32));
        let u = shrink(&cube, Weighting::Uniform);
        assert_eq!(u.size, 2);
        // Face 0, texel (1, 0): children (2,0)=2, (3,0)=3, (2,1)=6, (3,1)=7 → mean 4.5.
        assert!((u.get(Face::PosX, 1, 0).x - 4.5).abs() < MEAN_TOL);
        let sa = shrink(&cube, Weighting::SolidAngle);
        let w = |x, y| crate::cube::texel_solid_angle(x, y, 4);
        let expect = (2.0 * w(2, 0) + 3.0 * w(3, 0) + 6.0 * w(2, 1) + 7.0 * w(3, 1))
            / (w(2, 0) + w(3, 0) + w(2, 1) + w(3, 1));
        assert!((sa.get(Face::PosX, 1, 0).x as f64 - expect).abs() < 1e-5);
        // The heavier children are those nearer the face centre, (2, 1) more than (3, 0).
        assert!((sa.get(Face::PosX, 1, 0).x as f64) > 4.5);
    }

    /// With the identity taps the filter returns its input: exactly with uniform weights
    /// (`1·c / 1`), to rounding with solid-angle weights (`(ω·c)/ω`, two roundings).
    #[test]
    fn identity_filter_returns_its_input() {
        const ROUNDING_TOL: f32 = 2.5e-7; // relative, two f32 roundings (2 × 2⁻²⁴ ≈ 1.2e-7)
        let cube = CubeMap::from_fn(8, |f, x, y| {
            Rgb::new(
                f.index() as f32 + 1.0,
                x as f32 * 0.5 + 0.1,
                y as f32 + 0.25,
            )
        });
        assert_eq!(filter(&cube, &IDENTITY_TAPS, Weighting::Uniform), cube);
        let sa = filter(&cube, &IDENTITY_TAPS, Weighting::SolidAngle);
        for (a, b) in sa.data.iter().zip(&cube.data) {
            assert!(
                ((*a - *b) / *b).abs().max_element() <= ROUNDING_TOL,
                "{a} vs {b}"
            );
        }
    }

    /// Known answer of the filter with uniform weights inside a face: the separable 5×5
    /// convolution of a texel impulse is the outer product of the taps.
    #[test]
    fn uniform_filter_of_an_impulse_is_the_outer_product() {
        const PRODUCT_TOL: f32 = 1e-7; // products of two taps ≤ 1, a few ulps
        let mut cube = CubeMap::filled(16, Rgb::ZERO);
        *cube.get_mut(Face::PosZ, 7, 9) = Rgb::ONE;
        let taps = FilterKind::Cos.taps().single().unwrap();
        let out = filter(&cube, &taps, Weighting::Uniform);
        for dy in 0..5 {
            for dx in 0..5 {
                let v = out.get(Face::PosZ, 7 + 2 - dx, 9 + 2 - dy).x;
                let expect = taps[dx] * taps[dy];
                assert!(
                    (v - expect).abs() < PRODUCT_TOL,
                    "({dx},{dy}) {v} vs {expect}"
                );
            }
        }
        let total: f32 = out.data.iter().map(|c| c.x).sum();
        assert!((total - 1.0).abs() < 1e-5);
    }

    /// Power on the coarsest faces. At one and two texels a face every texel has the same
    /// solid angle, and each texel reads every other with the same tap weight as it is read
    /// by it (folding over an edge is its own inverse, and a corner pad reads the three
    /// texels around its cube corner alike), so for symmetric taps the filter is doubly
    /// stochastic and conserves power exactly, for every texel of every face. Repeating the
    /// x-neighbour's texel into the corner pads instead (the old rule) gave a one-texel light
    /// on ±X 1.64 times its power on 1² faces with the box filter: the faces that are the
    /// x-neighbours of others were counted again in their corner pads.
    #[test]
    fn filter_conserves_power_on_the_coarsest_faces() {
        // f32 rounding of ≤ 25 products of taps and weights, relative.
        const CONSERVE_TOL: f64 = 1e-6;
        for size in [1usize, 2] {
            for f in FilterKind::ALL {
                for taps in f.taps().entries() {
                    for w in [Weighting::Uniform, Weighting::SolidAngle] {
                        for i in 0..6 * size * size {
                            let mut cube = CubeMap::filled(size, Rgb::ZERO);
                            cube.data[i] = Rgb::ONE;
                            let p0 = cube.total_power()[0];
                            let p1 = filter(&cube, taps, w).total_power()[0];
                            assert!(
                                (p1 / p0 - 1.0).abs() < CONSERVE_TOL,
                                "{f} {w} S = {size} texel {i}: power ratio {}",
                                p1 / p0
                            );
                        }
                    }
                }
            }
        }
    }

    /// The cube's symmetries: the 2×2 texels at the centre of any face, or the three texels
    /// at any cube corner, are mapped onto each other by rotations and reflections of the
    /// cube that map the texel grid onto itself, and symmetric taps are unchanged by them,
    /// so a light there keeps the same power at every level of the pyramid whichever face or
    /// corner it is on. The old corner rule (repeating the x-neighbour into the corner pads)
    /// broke this: on 16² faces a centre light on +Y ended at 0.99 of its power at the 1×1
    /// level, one on +Z at 1.22 (Gauss, solid-angle weights).
    #[test]
    fn lights_at_equivalent_places_keep_equal_power() {
        // Relative f32 rounding of sums over the ≤ 1536 texels of a level.
        const SYMMETRY_TOL: f64 = 1e-5;
        let size = 16;
        let h = size / 2;
        let centre = |f: Face| -> Vec<(Face, usize, usize)> {
            vec![(f, h - 1, h - 1), (f, h, h - 1), (f, h - 1, h), (f, h, h)]
        };
        let corner = |sx: f32, sy: f32, sz: f32| -> Vec<(Face, usize, usize)> {
            // The texel of each face whose centre direction has the signs of the corner.
            let cube = CubeMap::filled(size, Rgb::ZERO);
            let want = Vec3::new(sx, sy, sz);
            Face::ALL
                .into_iter()
                .flat_map(|f| {
                    [(0, 0), (size - 1, 0), (0, size - 1), (size - 1, size - 1)]
                        .map(|(x, y)| (f, x, y))
                })
                .filter(|&(f, x, y)| {
                    let d = cube.texel_direction(f, x, y);
                    (d * want).min_element() > 0.0
                })
                .collect()
        };
        let mut groups: Vec<Vec<Vec<(Face, usize, usize)>>> =
            vec![Face::ALL.into_iter().map(centre).collect(), Vec::new()];
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    groups[1].push(corner(sx, sy, sz));
                }
            }
        }
        assert!(groups[1].iter().all(|g| g.len() == 3));
        for f in [
            FilterKind::Gauss { sigma: 1.0 },
            FilterKind::Box,
            FilterKind::Fitted,
        ] {
            for w in [Weighting::Uniform, Weighting::SolidAngle] {
                for group in &groups {
                    let powers: Vec<Vec<f64>> = group
                        .iter()
                        .map(|texels| {
                            let mut cube = CubeMap::filled(size, Rgb::ZERO);
                            for &(face, x, y) in texels {
                                *cube.get_mut(face, x, y) = Rgb::ONE;
                            }
                            let pyr = build_pyramid(&cube, &PyramidSpec::new(&f, w));
                            pyr.levels.iter().map(|l| l.total_power()[0]).collect()
                        })
                        .collect();
                    for p in &powers[1..] {
                        for (l, (a, b)) in p.iter().zip(&powers[0]).enumerate() {
                            assert!(
                                ((a - b) / b).abs() < SYMMETRY_TOL,
                                "{f} {w} level {l}: {a} vs {b}"
                            );
                        }
                    }
                }
            }
        }
    }

    /// A texel next to a cube edge spreads onto the neighbouring face, at the texels that
    /// `pad_table` says touch it, with the cross-edge tap weight.
    #[test]
    fn filter_crosses_face_edges() {
        let size = 8;
        let mut cube = CubeMap::filled(size, Rgb::ZERO);
        // +Z, rightmost column: its right neighbour is +X's leftmost column (direction
        // (1, −b, 1) for a = 1 on +Z is a = −1 on +X).
        *cube.get_mut(Face::PosZ, size - 1, 3) = Rgb::ONE;
        let taps = FilterKind::Box.taps().single().unwrap();
        let out = filter(&cube, &taps, Weighting::Uniform);
        let v = out.get(Face::PosX, 0, 3).x;
        // One tap across in the row pass (1/5), the centre tap in the column pass (1/5).
        assert!((v - 0.04).abs() < 1e-6, "{v}");
        assert!(out.get(Face::PosX, 1, 3).x > 0.0);
        assert_eq!(out.get(Face::PosX, 2, 3).x, 0.0);
    }

    /// Linearity (paper §3.2): the PEMs of a partition sum to the pyramid of the whole map at
    /// every level.
    #[test]
    fn pems_sum_to_the_pyramid_of_the_whole_map() {
        // f32 rounding of a sum of 8 region pyramids against one pyramid, relative to the
        // level's largest value.
        const LINEARITY_TOL: f32 = 1e-5;
        let size = 16;
        let cube = CubeMap::from_fn(size, |f, x, y| {
            let h = (f.index() * 977 + y * 131 + x * 17) % 101;
            Rgb::new(
                h as f32 * 0.3 + 0.1,
                (h * h % 23) as f32,
                1.0 + (x * y) as f32,
            )
        });
        // Eight blocky regions that cross faces.
        let region_map: Vec<u32> = (0..cube.data.len())
            .map(|i| ((i / 37) % 8) as u32)
            .collect();
        check_region_map(&cube, &region_map, 8).unwrap();
        for w in [Weighting::Uniform, Weighting::SolidAngle] {
            let spec = PyramidSpec::new(&FilterKind::SqrtCos, w);
            let pems = build_pems(&cube, &region_map, 8, &spec);
            let whole = build_pyramid(&cube, &spec);
            for (l, level) in whole.levels.iter().enumerate() {
                let scale = level
                    .data
                    .iter()
                    .map(|c| c.max_element())
                    .fold(0.0, f32::max);
                for (i, c) in level.data.iter().enumerate() {
                    let sum: Rgb = pems.iter().map(|p| p.levels[l].data[i]).sum();
                    let err = (sum - *c).abs().max_element() / scale;
                    assert!(
                        err <= LINEARITY_TOL,
                        "{w} level {l} texel {i}: {sum} vs {c}"
                    );
                }
            }
        }
    }

    #[test]
    fn mask_keeps_only_its_region() {
        let cube = CubeMap::filled(2, Rgb::ONE);
        let map: Vec<u32> = (0..24).map(|i| (i % 3) as u32).collect();
        let m = mask_region(&cube, &map, 1);
        for (i, c) in m.data.iter().enumerate() {
            assert_eq!(*c, if i % 3 == 1 { Rgb::ONE } else { Rgb::ZERO });
        }
        assert!(matches!(
            check_region_map(&cube, &map[..5], 3),
            Err(PemError::RegionMapLength { got: 5, .. })
        ));
        assert!(matches!(
            check_region_map(&cube, &map, 2),
            Err(PemError::RegionOutOfRange {
                index: 2,
                region: 2,
                ..
            })
        ));
    }

    /// Per-level taps: each level is filtered with the entry of its face size, counted from
    /// the 1×1 end, the finer levels with the last entry.
    #[test]
    fn per_level_taps_apply_to_their_level() {
        let cube = CubeMap::from_fn(8, |f, x, y| Rgb::splat((f.index() * 64 + y * 8 + x) as f32));
        let w = Weighting::SolidAngle;
        let sq = FilterKind::SqrtCos.taps().single().unwrap();
        let none = FilterKind::None.taps().single().unwrap();
        let bx = FilterKind::Box.taps().single().unwrap();
        // Entry 0 makes the 1×1 level, entry 1 the 2×2 level, finer ones use entry 1 too.
        let spec = PyramidSpec {
            taps: LevelTaps::from_coarsest(&[bx, sq]).unwrap(),
            weighting: w,
            storage: Storage::F32,
        };
        let mixed = build_pyramid(&cube, &spec);
        let l1 = filter(&shrink(&cube, w), &sq, w);
        assert_eq!(mixed.levels[1], l1);
        let l2 = filter(&shrink(&l1, w), &sq, w);
        assert_eq!(mixed.levels[2], l2);
        assert_eq!(mixed.levels[3], filter(&shrink(&l2, w), &bx, w));
        // The entries really differ in effect: with `none` at the 1×1 level the top differs.
        let other = PyramidSpec {
            taps: LevelTaps::from_coarsest(&[none, sq]).unwrap(),
            ..spec
        };
        let alt = build_pyramid(&cube, &other);
        assert_eq!(alt.levels[2], mixed.levels[2]);
        assert_ne!(alt.levels[3], mixed.levels[3]);
    }

    /// Half-precision storage: every stored value is a half, and each level is built from
    /// the rounded level before it.
    #[test]
    fn f16_levels_are_built_from_rounded_levels() {
        let cube = CubeMap::from_fn(8, |f, x, y| {
            Rgb::new(
                0.1 + x as f32 / 3.0,
                1.0 / (1 + y) as f32,
                f.index() as f32 * 7.77,
            )
        });
        let spec = PyramidSpec {
            taps: FilterKind::SqrtCos.taps(),
            weighting: Weighting::SolidAngle,
            storage: Storage::F16,
        };
        let sq = FilterKind::SqrtCos.taps().single().unwrap();
        let pyr = build_pyramid(&cube, &spec);
        let is_half = |v: f32| half::f16::from_f32(v).to_f32() == v;
        for level in &pyr.levels {
            assert!(level
                .data
                .iter()
                .all(|c| is_half(c.x) && is_half(c.y) && is_half(c.z)));
        }
        for l in 0..pyr.levels.len() - 1 {
            let mut next = filter(&shrink(&pyr.levels[l], spec.weighting), &sq, spec.weighting);
            round_to_f16(&mut next);
            assert_eq!(next, pyr.levels[l + 1], "level {}", l + 1);
        }
        // And it differs from the f32 pyramid (the rounding is really applied).
        let full = build_pyramid(
            &cube,
            &PyramidSpec {
                storage: Storage::F32,
                ..spec
            },
        );
        assert_ne!(full.levels[0], pyr.levels[0]);
    }
}
