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
//! For a region that straddles the horizon,
//! `∫_R L (n·ω)⁺ = n·D_R + ∫_{R, n·ω<0} L |n·ω|`, and only the second part, the light of R
//! below the horizon, is approximated: by the region's mean radiance `L̄_R = P_R/Ω_R` times
//! the clipped cosine integral of its polygon towards −n ([`polygon::clipped_cosine`]),
//! exact for a region of constant radiance. Median cut makes bright regions small, so the
//! straddling band is narrow where the radiance varies most. [`region_diffuse`] is the twin
//! of the shader's `region_diffuse`.
//!
//! # Glossy: the exact unshadowed lobe, shared out by the PEMs
//!
//! See [`glossy`]: the unshadowed glossy integral `U_s(r) = ∫ L K_s(r, ·)` is prefiltered
//! per material exponent, and the PEMs give each region's share of it for the visibility.

pub mod glossy;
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
    /// The region's spherical quadrilaterals: one per face it covers (one, except for
    /// whole-face regions of N < 6), unit corner directions in order around the rectangle.
    pub quads: Vec<[Vec3; 4]>,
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
            let mut d = [DVec3::ZERO; 3];
            let mut quads = Vec::with_capacity(light.faces.len());
            for &face in &light.faces {
                for y in y0..y1 {
                    for x in x0..x1 {
                        let phi = polygon::vector_solid_angle(&rect_corners(
                            face,
                            [x, y, x + 1, y + 1],
                            size,
                        ));
                        let l = cube.get(face, x, y);
                        d[0] += phi * l.x as f64;
                        d[1] += phi * l.y as f64;
                        d[2] += phi * l.z as f64;
                    }
                }
                quads.push(rect_corners(face, light.rect, size).map(|c| c.as_vec3()));
            }
            let omega = light.solid_angle.max(f64::MIN_POSITIVE);
            RegionLight {
                vector_irradiance: d.map(|v| v.as_vec3()),
                mean_radiance: Rgb::from_array(light.power.map(|p| (p / omega) as f32)),
                quads,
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
}

/// The diffuse term and horizon fraction of `region` at unit normal `n`; the diffuse term
/// is exact for a region above the horizon (module docs). The twin of `region_terms` in the
/// renderer's `shade.wgsl`.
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
        },
        Side::Above => RegionTerms {
            diffuse: d.max(Rgb::ZERO) / PI,
            above: 1.0,
        },
        Side::Straddles => {
            let (mut up, mut down) = (0.0f32, 0.0f32);
            for q in &region.quads {
                up += polygon::clipped_cosine(q, n);
                down += polygon::clipped_cosine(q, -n);
            }
            RegionTerms {
                diffuse: (d + region.mean_radiance * down).max(Rgb::ZERO) / PI,
                above: if up + down > 0.0 {
                    up / (up + down)
                } else {
                    0.5
                },
            }
        }
    }
}

/// The diffuse term of `region` at unit normal `n` ([`region_terms`]).
pub fn region_diffuse(region: &RegionLight, n: Vec3) -> Rgb {
    region_terms(region, n).diffuse
}

#[cfg(test)]
mod tests;
