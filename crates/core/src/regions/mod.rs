//! Per-region lighting computed exactly where it can be (the renderer's default method,
//! `--shadows regions`): what each median-cut region contributes to a surface point, apart
//! from its visibility.
//!
//! # Diffuse: exact above the horizon
//!
//! The environment is piecewise constant over texels, and a region R is a set of texels.
//! Its diffuse contribution at normal n is `(1/π) ∫_R L(ω) (n·ω)⁺ dω`. Where R lies wholly
//! above n's horizon the clamp is inactive and the integral is linear in n:
//! `n · D_R / π` with the region's *vector irradiance* `D_R = ∫_R L(ω) ω dω = Σ_t L_t Φ_t`,
//! `Φ_t` the vector solid angle of texel t ([`polygon::vector_solid_angle`], exact). So the
//! diffuse term needs no lookup and no approximation for such regions: three dot products
//! per region and channel. A region wholly below contributes nothing. Whether R is above or
//! below is decided exactly from its corners: a great-circle polygon lies in the cone of its
//! vertices, so it is above the horizon when every corner is.
//!
//! A region that straddles the horizon is summed over its *cells*: its texel rectangle cut
//! into at most [`CELLS_PER_SIDE`]² smaller texel rectangles, each with its own vector
//! irradiance `D_c` and mean radiance `L̄_c = P_c/Ω_c`. A cell wholly above contributes
//! `n·D_c` (exact), one wholly below nothing, and for a straddling cell
//! `∫_c L (n·ω)⁺ = n·D_c + ∫_{c, n·ω<0} L |n·ω|`, of which only the second part, the cell's
//! light below the horizon, is approximated: by `L̄_c` times the clipped cosine integral of
//! its polygon towards −n ([`polygon::clipped_cosine`]), exact for a cell of constant
//! radiance (so exact for a region of at most [`CELLS_PER_SIDE`] texels a side). The error
//! is confined to the cells the horizon crosses. Taking the region's mean radiance for the
//! whole region instead (one cell) was the largest error of the diffuse term under large
//! regions of uneven radiance: under a studio's softboxes, N = 64, faces of 128², it was
//! 5.4 % of the irradiance on average over random normals (p90 +12 %, worst +98 %); with 4×4
//! cells 0.35 % (worst 10 %), with 8×8 0.08 %, against the per-texel integral.
//! [`region_terms`] is the twin of the shader's `region_terms`.
//!
//! # Glossy: the exact unshadowed lobe, shared out by the PEMs
//!
//! See [`glossy`]: the unshadowed glossy integral `U_s(r) = ∫ L K_s(r, ·)` is prefiltered
//! per material exponent, and the PEMs give each region's share of it for the visibility.

pub mod ggx;
pub mod glossy;
pub mod pbr;
pub mod polygon;

use crate::cube::{Face, Rgb};
use crate::median_cut::LightSet;
use crate::CubeMap;
use glam::{DVec3, Vec3};
use std::f32::consts::PI;

/// What the regions method knows of one region besides its light.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionLight {
    /// `D_R = ∫_R L_c(ω) ω dω` for the channels c = red, green, blue (module docs).
    pub vector_irradiance: [Vec3; 3],
    /// `L̄_R = P_R / Ω_R`, the region's mean radiance (RGB).
    pub mean_radiance: Rgb,
    /// `Φ_R = ∫_R ω dω`, the region's vector solid angle: `n·Φ_R` is the cosine integral of
    /// a region wholly above n's horizon under unit radiance ([`RegionTerms::unit`]).
    pub vector_solid_angle: Vec3,
    /// `Ω_R`, the region's solid angle (steradians).
    pub solid_angle: f32,
    /// The region's spherical quadrilaterals: one per face it covers (one, except for
    /// whole-face regions of N < 6), unit corner directions in order around the rectangle.
    pub quads: Vec<[Vec3; 4]>,
    /// The region cut into cells ([`CELLS_PER_SIDE`] a side at most, per face), for the
    /// diffuse term of a region that straddles the horizon (module docs).
    pub cells: Vec<RegionCell>,
    /// The direction of the region's light ([`crate::median_cut::Light::direction`]).
    pub direction: Vec3,
    /// Where [`RegionLight::cells`] lie on the cube.
    pub grid: CellGrid,
}

/// The layout of a region's cells: the same texel rectangle cut the same way on each of the
/// region's faces, cells ordered by face, then row, then column.
#[derive(Clone, Debug, PartialEq)]
pub struct CellGrid {
    /// The faces, in the order of [`RegionLight::quads`].
    pub faces: Vec<Face>,
    /// Texel columns where the cells begin, then where the last one ends (cells + 1 values).
    pub x_edges: Vec<usize>,
    /// Texel rows where the cells begin, then where the last one ends.
    pub y_edges: Vec<usize>,
    /// The cube's face size, texels.
    pub face_size: usize,
}

impl CellGrid {
    /// The face coordinate (`2i/R − 1`, [`Face::direction`]'s) of texel edge `i`.
    pub fn coordinate(&self, i: usize) -> f32 {
        2.0 * i as f32 / self.face_size as f32 - 1.0
    }
}

/// Cells a side a region's texel rectangle is cut into for the straddling diffuse term
/// (module docs): fewer where the rectangle has fewer texels.
pub const CELLS_PER_SIDE: usize = 4;

/// A texel rectangle inside a region ([`RegionLight::cells`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RegionCell {
    /// `D_c = ∫_c L_ch(ω) ω dω` for the channels red, green, blue.
    pub vector_irradiance: [Vec3; 3],
    /// `L̄_c = P_c / Ω_c`, the cell's mean radiance (RGB).
    pub mean_radiance: Rgb,
    /// Unit corner directions in order around the cell.
    pub quad: [Vec3; 4],
}

/// Bounds `[a, b)` of part `k` of `parts` equal parts of `[lo, hi)`, in whole texels.
fn cut(lo: usize, hi: usize, parts: usize, k: usize) -> (usize, usize) {
    (lo + (hi - lo) * k / parts, lo + (hi - lo) * (k + 1) / parts)
}

/// Unit corner directions of texel rectangle `[x0, y0, x1, y1]` of `face` on faces of `size`
/// texels, in order around it.
pub fn rect_corners(face: Face, rect: [usize; 4], size: usize) -> [DVec3; 4] {
    let [x0, y0, x1, y1] = rect;
    let c = |i: usize| 2.0 * i as f64 / size as f64 - 1.0;
    // Face coordinates 2i/R − 1 are exact in f32 (R a power of two), and Face::direction is
    // a signed permutation, so only the normalisation needs f64.
    [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| {
        face.direction(c(x) as f32, c(y) as f32)
            .as_dvec3()
            .normalize()
    })
}

/// The [`RegionLight`] of every light of `lights`, in light order, from the cube they were
/// cut from.
pub fn region_lights(cube: &CubeMap, lights: &LightSet) -> Vec<RegionLight> {
    let size = cube.size;
    lights
        .lights
        .iter()
        .map(|light| {
            let [x0, y0, x1, y1] = light.rect;
            let (sx, sy) = (CELLS_PER_SIDE.min(x1 - x0), CELLS_PER_SIDE.min(y1 - y0));
            let mut d = [DVec3::ZERO; 3];
            let mut phi_sum = DVec3::ZERO;
            let mut quads = Vec::with_capacity(light.faces.len());
            let mut cells = Vec::with_capacity(light.faces.len() * sx * sy);
            for &face in &light.faces {
                for j in 0..sy {
                    let (cy0, cy1) = cut(y0, y1, sy, j);
                    for i in 0..sx {
                        let (cx0, cx1) = cut(x0, x1, sx, i);
                        let mut dc = [DVec3::ZERO; 3];
                        let (mut power, mut omega) = ([0.0f64; 3], 0.0f64);
                        for y in cy0..cy1 {
                            for x in cx0..cx1 {
                                let phi = polygon::vector_solid_angle(&rect_corners(
                                    face,
                                    [x, y, x + 1, y + 1],
                                    size,
                                ));
                                let w = crate::cube::texel_solid_angle(x, y, size);
                                phi_sum += phi;
                                let l = cube.get(face, x, y).to_array();
                                for ch in 0..3 {
                                    dc[ch] += phi * l[ch] as f64;
                                    power[ch] += w * l[ch] as f64;
                                }
                                omega += w;
                            }
                        }
                        for ch in 0..3 {
                            d[ch] += dc[ch];
                        }
                        let omega = omega.max(f64::MIN_POSITIVE);
                        cells.push(RegionCell {
                            vector_irradiance: dc.map(|v| v.as_vec3()),
                            mean_radiance: Rgb::from_array(power.map(|p| (p / omega) as f32)),
                            quad: rect_corners(face, [cx0, cy0, cx1, cy1], size)
                                .map(|c| c.as_vec3()),
                        });
                    }
                }
                quads.push(rect_corners(face, light.rect, size).map(|c| c.as_vec3()));
            }
            let omega = light.solid_angle.max(f64::MIN_POSITIVE);
            let edges = |lo: usize, hi: usize, parts: usize| -> Vec<usize> {
                (0..parts)
                    .map(|k| cut(lo, hi, parts, k).0)
                    .chain([hi])
                    .collect()
            };
            RegionLight {
                grid: CellGrid {
                    faces: light.faces.clone(),
                    x_edges: edges(x0, x1, sx),
                    y_edges: edges(y0, y1, sy),
                    face_size: size,
                },
                vector_irradiance: d.map(|v| v.as_vec3()),
                mean_radiance: Rgb::from_array(light.power.map(|p| (p / omega) as f32)),
                vector_solid_angle: phi_sum.as_vec3(),
                solid_angle: omega as f32,
                quads,
                cells,
                direction: light.direction,
            }
        })
        .collect()
}

/// Where a region lies relative to the horizon of n.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Every corner at or above: the region is wholly above.
    Above,
    /// No corner above: the region is wholly below.
    Below,
    /// Corners on both sides.
    Straddles,
}

/// The side of `quads` relative to the horizon of `n`.
pub fn side(quads: &[[Vec3; 4]], n: Vec3) -> Side {
    let (mut above, mut below) = (false, false);
    for q in quads {
        for c in q {
            if n.dot(*c) > 0.0 {
                above = true;
            } else if n.dot(*c) < 0.0 {
                below = true;
            }
        }
    }
    match (above, below) {
        (true, false) => Side::Above,
        (false, _) => Side::Below,
        (true, true) => Side::Straddles,
    }
}

/// What a region gives a surface point of normal n apart from the glossy lobe: its diffuse
/// term and the part of it above the horizon ([`region_terms`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionTerms {
    /// `(1/π) ∫_R L (n·ω)⁺ dω` (module docs).
    pub diffuse: Rgb,
    /// The region's fraction above n's horizon, 1 above, 0 below; for a straddling region
    /// the cosine-weighted fraction `A / (A + B)` with A, B the clipped cosine integrals of
    /// its polygon towards n and −n. It clips each region's share of the glossy lobe
    /// ([`glossy`]).
    pub above: f32,
    /// `(1/π) ∫_{R, n·ω>0} (n·ω) dω`, the diffuse term under unit radiance: `n·Φ_R/π`
    /// above, the clipped cosine integral of its polygons for a straddling region, 0 below.
    /// The glTF model's lobes weigh regions by it ([`pbr`]).
    pub unit: f32,
}

/// The diffuse term and horizon fraction of `region` at unit normal `n`; the diffuse term
/// is exact for a region above the horizon (module docs). The twin of `region_terms` in the
/// renderer's `render/shade/region_terms.wgsl`.
pub fn region_terms(region: &RegionLight, n: Vec3) -> RegionTerms {
    let d = Rgb::new(
        n.dot(region.vector_irradiance[0]),
        n.dot(region.vector_irradiance[1]),
        n.dot(region.vector_irradiance[2]),
    );
    match side(&region.quads, n) {
        Side::Below => RegionTerms {
            diffuse: Rgb::ZERO,
            above: 0.0,
            unit: 0.0,
        },
        Side::Above => RegionTerms {
            diffuse: d.max(Rgb::ZERO) / PI,
            above: 1.0,
            unit: n.dot(region.vector_solid_angle).max(0.0) / PI,
        },
        Side::Straddles => {
            let (mut up, mut down) = (0.0f32, 0.0f32);
            for q in &region.quads {
                up += polygon::clipped_cosine(q, n);
                down += polygon::clipped_cosine(q, -n);
            }
            let diffuse = region
                .cells
                .iter()
                .map(|c| cell_diffuse(c, n))
                .fold(Rgb::ZERO, |a, b| a + b);
            RegionTerms {
                diffuse: diffuse / PI,
                above: if up + down > 0.0 {
                    up / (up + down)
                } else {
                    0.5
                },
                unit: up / PI,
            }
        }
    }
}

/// `∫_c L (n·ω)⁺ dω` of one cell (module docs): exact unless the horizon crosses it, and
/// then exact for a cell of constant radiance.
pub fn cell_diffuse(cell: &RegionCell, n: Vec3) -> Rgb {
    let quad = std::slice::from_ref(&cell.quad);
    let d = Rgb::new(
        n.dot(cell.vector_irradiance[0]),
        n.dot(cell.vector_irradiance[1]),
        n.dot(cell.vector_irradiance[2]),
    );
    match side(quad, n) {
        Side::Below => Rgb::ZERO,
        Side::Above => d.max(Rgb::ZERO),
        Side::Straddles => {
            (d + cell.mean_radiance * polygon::clipped_cosine(&cell.quad, -n)).max(Rgb::ZERO)
        }
    }
}

/// The diffuse term of `region` at unit normal `n` ([`region_terms`]).
pub fn region_diffuse(region: &RegionLight, n: Vec3) -> Rgb {
    region_terms(region, n).diffuse
}

#[cfg(test)]
mod tests;
