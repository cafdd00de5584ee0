//! The glossy term of the regions method: the exact unshadowed lobe integral, shared out
//! among the regions by their PEMs.
//!
//! The unshadowed glossy integral `U_s(r) = ∫ L(ω) K_s(r, ω) dω` depends on the environment
//! and the material's exponent only, so it is *prefiltered* once per exponent into a small
//! cube map ([`prefilter_phong`]): a direct sum of the lobe over the environment's texels,
//! normalised by the lobe's discrete mass, so that a constant environment comes out
//! constant to rounding. The lobe's horizon is accounted for by the factor `H_s(n·r)` of
//! [`crate::model::horizon_fraction`] (exact for an environment that is constant over the
//! clipped part).
//!
//! Visibility is per region, and the PEM pyramid is what tells, for a lobe about r, how much
//! of it falls in each region: `w_i = PEM_i(r, λ(g))`. The pyramid's lobes are only an
//! approximation of `K_s` (and its coarse levels do not conserve a region's power exactly),
//! but as *shares* `w_i / Σ_j w_j` those errors largely cancel, and the total is exact:
//!
//! `glossy = H_s(n·r) · U_s(r) · (Σ_i VIS_i a_i w_i / Σ_i w_i) / ρ₁`,
//!
//! where `a_i` is region i's fraction above the horizon of n
//! ([`super::RegionTerms::above`]) and `ρ₁ = Σ_i a_i w_i/L̄_i / Σ_i w_i/L̄_i` is what the
//! same clipped shares would be under a constant environment (`w_i / L̄_i`, the share
//! divided by the region's mean radiance, is the region's share of the lobe at unit
//! radiance). `H_s` alone assumes the radiance is the same on both sides of the horizon; the
//! factor `ρ_L/ρ₁` (with `ρ_L = Σ a_i w_i / Σ w_i`) corrects that at the regions'
//! granularity, so that a sun just above (or below) the horizon of a grazing reflection is
//! kept (or dropped). Under a constant environment the factor is exactly 1 whatever the
//! pyramid's lobes, so the white furnace gives `ks · H_s(n·r)`; with every VIS_i = 1 the term
//! is the exact unshadowed lobe up to that horizon approximation. It never exceeds the
//! visible part of the unclipped lobe, `U_s · Σ_i VIS_i w_i / Σ_i w_i`. The mirror (g = 1)
//! uses the environment itself for U (the texel along r, as the reference has it).
//!
//! # Wide lobes: the regions' moments
//!
//! A lobe much wider than the regions is better served by the regions' own moments than by
//! shares read from the pyramid's coarsest levels. The Phong lobe is
//! `K_s(r, ω) = (s+1)/(2π) (r·ω)^s`; for s = 1 (g = 0) it is the clamped cosine about r
//! over π, linear in ω where it is not zero, so each region's part is exactly
//! `C_i = (1/π) ∫_{R_i ∩ H_n ∩ H_r} L (r·ω) dω`: `r·D_i/π` for a region above both horizons,
//! summed over the cells ([`super::CELLS_PER_SIDE`]) otherwise, the same computation as the
//! diffuse term about r instead of n, clipped by n's horizon as well
//! ([`super::polygon::clipped_cosine_within`]). For `s ≤` [`MOMENT_MAX_EXPONENT`] the lobe is
//! `(r·ω)·(r·ω)^(s−1)` with the second factor nearly constant over a region, taken at the
//! region's light direction ĉ_i: `G_i = (s+1)/2 · (r·ĉ_i)^(s−1) · C_i` ([`moment_glossy`]),
//! exact at s = 1 for any radiance, and the glossy term is `Σ_i VIS_i G_i`, with each
//! region's visibility applied to its own part of the lobe, as the diffuse term does.

use crate::cube::{face_solid_angles, Face, Rgb};
use crate::model::Lobe;
use crate::CubeMap;
use glam::Vec3;
use rayon::prelude::*;

/// The smallest face of a prefiltered cube.
pub const MIN_PREFILTER_FACE: usize = 8;
/// Prefiltered texels per lobe width `1/√s` (radians): the face is the power of two of at
/// least `PREFILTER_TEXELS_PER_LOBE · √s` texels (a texel of a face of R spans about 2/R
/// radians at its centre), so that bilinear interpolation of `U_s` between texel centres
/// stays well inside the lobe's own smoothing.
pub const PREFILTER_TEXELS_PER_LOBE: f64 = 6.0;
/// The lobe is summed where it exceeds this fraction of its peak: `cos^s θ > 10⁻⁴`.
pub const LOBE_CUTOFF: f64 = 1e-4;
/// Source texels per tile edge of the culling grid.
const TILE: usize = 8;

/// The face size of the prefiltered cube of exponent `s` from an environment of faces of
/// `env_face` texels.
pub fn prefilter_face(s: f64, env_face: usize) -> usize {
    let want = (PREFILTER_TEXELS_PER_LOBE * s.max(1.0).sqrt()).ceil() as usize;
    want.next_power_of_two()
        .max(MIN_PREFILTER_FACE)
        .min(env_face.max(1))
}

/// `cube` box-filtered to faces of `size` texels (a divisor of its face size), each coarse
/// texel the solid-angle-weighted mean of the fine texels under it, so that `Σ L Ω` is kept.
pub fn downsample(cube: &CubeMap, size: usize) -> CubeMap {
    if size >= cube.size || size == 0 || !cube.size.is_multiple_of(size) {
        return cube.clone();
    }
    let k = cube.size / size;
    let sa = face_solid_angles(cube.size);
    CubeMap::from_fn(size, |face, x, y| {
        let (mut sum, mut w) = (Rgb::ZERO, 0.0f64);
        for yy in y * k..(y + 1) * k {
            for xx in x * k..(x + 1) * k {
                let a = sa[yy * cube.size + xx];
                sum += cube.get(face, xx, yy) * a as f32;
                w += a;
            }
        }
        sum / w as f32
    })
}

/// A square tile of source texels with its bounding cone.
struct Tile {
    face: Face,
    x0: usize,
    y0: usize,
    size: usize,
    axis: Vec3,
    /// Angular radius of the cone about `axis` that holds the tile, radians.
    radius: f32,
}

/// `U_s(r) = ∫ L(ω) K_s(r, ω) dω` at the texel centres of a cube of
/// [`prefilter_face`]`(s, cube.size)` texels a face (module docs). For the mirror the
/// environment itself is returned.
///
/// The source is `cube` box-filtered to twice the output face (at most its own), so that a
/// lobe spans several source texels; a source texel contributes `K_s(r, ω_t) Ω_t`, and the
/// sum is divided by `Σ_t K_s(r, ω_t) Ω_t` (→ 1 as the texels shrink), which keeps a constant
/// environment constant. Tiles of 8×8 source texels whose bounding cone is farther from r
/// than the lobe's cutoff angle ([`LOBE_CUTOFF`]) are skipped.
pub fn prefilter_phong(cube: &CubeMap, lobe: Lobe) -> CubeMap {
    let s = match lobe {
        Lobe::Mirror => return cube.clone(),
        Lobe::Phong { exponent } => exponent.max(1.0),
    };
    let out_face = prefilter_face(s, cube.size);
    let src = downsample(cube, (2 * out_face).min(cube.size));
    let sa = face_solid_angles(src.size);
    let dirs: Vec<Vec3> = Face::ALL
        .iter()
        .flat_map(|&f| {
            let src = &src;
            (0..src.size)
                .flat_map(move |y| (0..src.size).map(move |x| src.texel_direction(f, x, y)))
        })
        .collect();
    let tile = TILE.min(src.size);
    let mut tiles = Vec::new();
    for face in Face::ALL {
        for y0 in (0..src.size).step_by(tile) {
            for x0 in (0..src.size).step_by(tile) {
                let corners = super::rect_corners(face, [x0, y0, x0 + tile, y0 + tile], src.size);
                let axis = corners
                    .iter()
                    .fold(glam::DVec3::ZERO, |a, &c| a + c)
                    .normalize();
                let radius = corners
                    .iter()
                    .map(|c| c.dot(axis).clamp(-1.0, 1.0).acos())
                    .fold(0.0, f64::max);
                tiles.push(Tile {
                    face,
                    x0,
                    y0,
                    size: tile,
                    axis: axis.as_vec3(),
                    // A small margin for rounding: a tile is never skipped by mistake.
                    radius: (radius * 1.01 + 1e-4) as f32,
                });
            }
        }
    }
    let cutoff = LOBE_CUTOFF.powf(1.0 / s).clamp(0.0, 1.0).acos() as f32;
    let n = src.size * src.size;
    let out_n = out_face * out_face;
    let data: Vec<Rgb> = (0..6 * out_n)
        .into_par_iter()
        .map(|i| {
            let face = Face::ALL[i / out_n];
            let (x, y) = ((i % out_n) % out_face, (i % out_n) / out_face);
            let r = face
                .direction(
                    crate::cube::texel_centre(x, out_face),
                    crate::cube::texel_centre(y, out_face),
                )
                .normalize();
            let (mut sum, mut mass) = ([0.0f64; 3], 0.0f64);
            for t in &tiles {
                let reach = t.radius + cutoff;
                if reach < std::f32::consts::PI && r.dot(t.axis) < reach.cos() {
                    continue;
                }
                let base = t.face.index() * n;
                for yy in t.y0..t.y0 + t.size {
                    for xx in t.x0..t.x0 + t.size {
                        let k = base + yy * src.size + xx;
                        let c = r.dot(dirs[k]);
                        if c <= 0.0 {
                            continue;
                        }
                        let w = (c as f64).powf(s) * sa[yy * src.size + xx];
                        let l = src.data[k];
                        sum[0] += w * l.x as f64;
                        sum[1] += w * l.y as f64;
                        sum[2] += w * l.z as f64;
                        mass += w;
                    }
                }
            }
            if mass > 0.0 {
                Rgb::new(
                    (sum[0] / mass) as f32,
                    (sum[1] / mass) as f32,
                    (sum[2] / mass) as f32,
                )
            } else {
                Rgb::ZERO
            }
        })
        .collect();
    CubeMap {
        size: out_face,
        data,
    }
}

/// One region's part in [`shared_glossy`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Share {
    /// The region's visibility VIS_i.
    pub visibility: f32,
    /// Its fraction above the horizon, `a_i`.
    pub above: f32,
    /// Its share of the lobe, `w_i = PEM_i(r, λ(g))`.
    pub weight: Rgb,
    /// Its mean radiance `L̄_i`.
    pub mean_radiance: Rgb,
}

/// Running sums of [`shared_glossy`], per channel (the shader's accumulators).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShareSums {
    /// `Σ VIS_i a_i w_i`.
    pub seen: Rgb,
    /// `Σ VIS_i w_i`.
    pub visible: Rgb,
    /// `Σ w_i`.
    pub total: Rgb,
    /// `Σ a_i w_i / L̄_i`.
    pub above_unit: Rgb,
    /// `Σ w_i / L̄_i`.
    pub total_unit: Rgb,
}

impl ShareSums {
    /// Adds one region.
    pub fn add(&mut self, s: &Share) {
        self.seen += s.weight * (s.visibility * s.above);
        self.visible += s.weight * s.visibility;
        self.total += s.weight;
        let unit = Rgb::from_array(std::array::from_fn(|c| {
            let l = s.mean_radiance[c];
            if l > 0.0 {
                s.weight[c] / l
            } else {
                0.0
            }
        }));
        self.above_unit += unit * s.above;
        self.total_unit += unit;
    }

    /// `H_s U_s · (Σ VIS a w / Σ w) / ρ₁`, at most `U_s · Σ VIS w / Σ w`, from
    /// `lobe = U_s` and `horizon = H_s(n·r)` (module docs). A channel without shares keeps
    /// `H_s U_s` (it is then about zero).
    pub fn glossy(&self, lobe: Rgb, horizon: f32) -> Rgb {
        Rgb::from_array(std::array::from_fn(|c| {
            let (seen, total) = (self.seen[c], self.total[c]);
            if total <= 0.0 {
                return lobe[c] * horizon;
            }
            let share = (seen / total).clamp(0.0, 1.0);
            let visible = (self.visible[c] / total).clamp(0.0, 1.0);
            let rho = if self.total_unit[c] > 0.0 {
                self.above_unit[c] / self.total_unit[c]
            } else {
                1.0
            };
            (lobe[c] * horizon * share / rho.max(1e-4)).min(lobe[c] * visible)
        }))
    }
}

/// The glossy term of the regions method before `ks` (module docs) from the unshadowed lobe
/// `lobe = U_s(r)`, the horizon factor `horizon = H_s(n·r)` and every region's [`Share`]. The
/// twin of the shader's share loop.
pub fn shared_glossy(lobe: Rgb, horizon: f32, shares: impl IntoIterator<Item = Share>) -> Rgb {
    let mut sums = ShareSums::default();
    for s in shares {
        sums.add(&s);
    }
    sums.glossy(lobe, horizon)
}

/// Phong exponents up to which the glossy term is taken from the regions' moments
/// ([`moment_glossy`], module docs) instead of the prefiltered lobe shared out by the PEMs:
/// exact at s = 1 (g = 0); g = 0.5 (s = 2) is already served better by the shares.
pub const MOMENT_MAX_EXPONENT: f64 = 1.5;

/// `(1/π) ∫_{c ∩ H_n ∩ H_r} L (r·ω) dω` of one cell: exact where neither horizon crosses
/// it, exact for a cell of constant radiance otherwise.
pub fn cell_cosine_lobe(cell: &super::RegionCell, n: Vec3, r: Vec3) -> Rgb {
    use super::{side, Side};
    let quad = std::slice::from_ref(&cell.quad);
    let (sn, sr) = (side(quad, n), side(quad, r));
    if sn == Side::Below || sr == Side::Below {
        return Rgb::ZERO;
    }
    let v = &cell.vector_irradiance;
    let d = Rgb::new(r.dot(v[0]), r.dot(v[1]), r.dot(v[2]));
    let e = match (sn, sr) {
        (Side::Above, Side::Above) => d,
        (Side::Above, _) => d + cell.mean_radiance * super::polygon::clipped_cosine(&cell.quad, -r),
        _ => cell.mean_radiance * super::polygon::clipped_cosine_within(&cell.quad, n, r),
    };
    e.max(Rgb::ZERO) / std::f32::consts::PI
}

/// `C_i = (1/π) ∫_{R_i ∩ H_n ∩ H_r} L (r·ω) dω` (module docs): `r·D_i/π` for a region above
/// both horizons, 0 for one below either, else the sum over its cells.
pub fn region_cosine_lobe(region: &super::RegionLight, n: Vec3, r: Vec3) -> Rgb {
    use super::{side, Side};
    let (sn, sr) = (side(&region.quads, n), side(&region.quads, r));
    if sn == Side::Below || sr == Side::Below {
        return Rgb::ZERO;
    }
    if sn == Side::Above && sr == Side::Above {
        let v = &region.vector_irradiance;
        let d = Rgb::new(r.dot(v[0]), r.dot(v[1]), r.dot(v[2]));
        return d.max(Rgb::ZERO) / std::f32::consts::PI;
    }
    region
        .cells
        .iter()
        .map(|c| cell_cosine_lobe(c, n, r))
        .fold(Rgb::ZERO, |a, b| a + b)
}

/// `G_i = (s+1)/2 · (r·ĉ_i)^(s−1) · C_i`, region i's part of the Phong lobe of exponent `s`
/// about `r` above n's horizon, from its moments (module docs); exact at s = 1. The twin of
/// the shader's `moment_glossy`.
pub fn moment_glossy(region: &super::RegionLight, n: Vec3, r: Vec3, s: f32) -> Rgb {
    let c = region_cosine_lobe(region, n, r);
    let rc = r.dot(region.direction).max(1e-8);
    c * (0.5 * (s + 1.0) * ((s - 1.0) * rc.log2()).exp2())
}
