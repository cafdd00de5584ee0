//! The built-in procedural environment (`--env default`): a dim sky-and-ground background
//! and three small, bright, coloured disc lights that carry most of its power, so that
//! shadows and glossy highlights are obvious without any file.

use super::resample::{fill_cube_supersampled, source_from_target, texel_centre_ab};
use crate::cube::equirect_direction;
use crate::{CubeMap, Face, Rgb};
use glam::Vec3;
use std::f64::consts::{PI, TAU};

/// A disc light of uniform radiance: every direction within `radius_deg` of
/// [`DiscLight::direction`] receives `radiance` on top of the background.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscLight {
    /// Short name for messages and docs.
    pub name: &'static str,
    /// Angle above the horizon (the XZ plane), degrees.
    pub elevation_deg: f32,
    /// Azimuth in degrees, measured as the equirectangular `u` of `docs/design.md`
    /// (`φ = 360°·u`): 0° looks at −Z, 90° at +X, 180° at +Z, 270° at −X.
    pub azimuth_deg: f32,
    /// Angular radius, degrees.
    pub radius_deg: f32,
    /// Radiance added inside the disc, linear Rec.709.
    pub radiance: Rgb,
}

impl DiscLight {
    /// Unit direction of the disc's centre: `(sin φ cos ε, sin ε, −cos φ cos ε)` for azimuth
    /// φ and elevation ε ([`equirect_direction`] at `u = φ/360°`, `v = (90° − ε)/180°`).
    pub fn direction(&self) -> Vec3 {
        equirect_direction(
            self.azimuth_deg / 360.0,
            (90.0 - self.elevation_deg) / 180.0,
        )
    }

    /// Solid angle of the disc, `2π(1 − cos r)` steradians.
    pub fn solid_angle(&self) -> f64 {
        TAU * (1.0 - (self.radius_deg as f64).to_radians().cos())
    }

    /// Power the disc adds, `radiance · solid angle`, per channel.
    pub fn power(&self) -> [f64; 3] {
        let sa = self.solid_angle();
        self.radiance.to_array().map(|c| c as f64 * sa)
    }
}

/// A sky-over-ground background: above the horizon the radiance goes linearly in
/// `y = d.y` from `sky_horizon` (y = 0) to `sky_zenith` (y = 1); below it from
/// `ground_horizon` (y = 0) to `ground_nadir` (y = −1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Background {
    /// Sky radiance just above the horizon (y = 0⁺).
    pub sky_horizon: Rgb,
    /// Sky radiance at the zenith (+Y).
    pub sky_zenith: Rgb,
    /// Ground radiance just below the horizon (y = 0⁻).
    pub ground_horizon: Rgb,
    /// Ground radiance at the nadir (−Y).
    pub ground_nadir: Rgb,
}

impl Background {
    /// Radiance in unit direction `d`.
    pub fn radiance(&self, d: Vec3) -> Rgb {
        if d.y >= 0.0 {
            self.sky_horizon.lerp(self.sky_zenith, d.y)
        } else {
            self.ground_horizon.lerp(self.ground_nadir, -d.y)
        }
    }

    /// Total power per channel. Solid angle is uniform in `y` (dω = 2π dy), so a radiance
    /// linear in `y` integrates over a hemisphere to 2π times its mean:
    /// `π(sky_horizon + sky_zenith) + π(ground_horizon + ground_nadir)`.
    pub fn power(&self) -> [f64; 3] {
        let sum = self.sky_horizon + self.sky_zenith + self.ground_horizon + self.ground_nadir;
        sum.to_array().map(|c| PI * c as f64)
    }
}

/// The background of [`default_environment`]: a pale horizon (0.26, 0.28, 0.30) turning
/// blue at the zenith (0.06, 0.10, 0.22); a warm dark ground (0.08, 0.06, 0.04) at the
/// horizon, darker (0.035, 0.026, 0.018) at the nadir.
pub const DEFAULT_BACKGROUND: Background = Background {
    sky_horizon: Rgb::new(0.26, 0.28, 0.30),
    sky_zenith: Rgb::new(0.06, 0.10, 0.22),
    ground_horizon: Rgb::new(0.08, 0.06, 0.04),
    ground_nadir: Rgb::new(0.035, 0.026, 0.018),
};

/// The disc lights of [`default_environment`], key, fill and rim (table in its docs).
pub const DEFAULT_LIGHTS: [DiscLight; 3] = [
    DiscLight {
        name: "key",
        elevation_deg: 50.0,
        azimuth_deg: 135.0,
        radius_deg: 4.0,
        radiance: Rgb::new(260.0, 200.0, 130.0),
    },
    DiscLight {
        name: "fill",
        elevation_deg: 20.0,
        azimuth_deg: 240.0,
        radius_deg: 6.0,
        radiance: Rgb::new(12.0, 22.0, 45.0),
    },
    DiscLight {
        name: "rim",
        elevation_deg: 8.0,
        azimuth_deg: 20.0,
        radius_deg: 3.0,
        radiance: Rgb::new(160.0, 50.0, 110.0),
    },
];

/// Radiance of the default environment in unit direction `d`: background plus every disc
/// that contains `d`.
fn default_radiance(d: Vec3, cos_radii: &[(Vec3, f32, Rgb)]) -> Rgb {
    let mut c = DEFAULT_BACKGROUND.radiance(d);
    for &(centre, cos_r, radiance) in cos_radii {
        if d.dot(centre) >= cos_r {
            c += radiance;
        }
    }
    c
}

/// Sub-samples per axis where a texel may hold a disc edge or the horizon: spacing at most
/// 1/16 of the smallest disc radius, so a disc's coverage is counted on ≥ 800 points, and
/// at least 4.
fn edge_supersampling(face_size: usize) -> usize {
    let r_min = DEFAULT_LIGHTS
        .iter()
        .map(|l| (l.radius_deg as f64).to_radians())
        .fold(f64::INFINITY, f64::min);
    let texel = 2.0 / face_size as f64;
    ((texel / (r_min / 16.0)).ceil() as usize).max(4)
}

/// The default environment rotated by `rotate_deg` about +Y ([`crate::cube::rotate_y`]
/// semantics) and scaled by `scale`, evaluated directly in the rotated frame so that the
/// disc edges stay crisp.
pub(super) fn default_environment_placed(face_size: usize, rotate_deg: f32, scale: f32) -> CubeMap {
    let mut cube = CubeMap::filled(face_size, Rgb::ZERO);
    if face_size == 0 {
        return cube;
    }
    let lights: Vec<(Vec3, f32, Rgb)> = DEFAULT_LIGHTS
        .iter()
        .map(|l| (l.direction(), l.radius_deg.to_radians().cos(), l.radiance))
        .collect();
    let q = source_from_target(rotate_deg);
    // Any point of a texel lies within `margin` radians of its centre (the half-diagonal is
    // at most √2/R, at the face centre).
    let margin = 2.0 / face_size as f32;
    let k_edge = edge_supersampling(face_size);
    let k = |face: Face, x: usize, y: usize| {
        let (a, b) = texel_centre_ab(x, y, face_size);
        let d = q * face.direction(a, b).normalize();
        let near_disc = DEFAULT_LIGHTS.iter().zip(&lights).any(|(l, &(c, _, _))| {
            d.dot(c).clamp(-1.0, 1.0).acos() < l.radius_deg.to_radians() + margin
        });
        let near_horizon = d.y.abs() < margin;
        if near_disc || near_horizon {
            k_edge
        } else {
            2
        }
    };
    fill_cube_supersampled(&mut cube, k, |d| scale * default_radiance(q * d, &lights));
    cube
}

/// The built-in procedural environment (`--env default`, no file), as a cube map of
/// `face_size`.
///
/// A dim background ([`DEFAULT_BACKGROUND`], radiance 0.018–0.30): a sky linear in `y` from
/// a pale horizon (0.26, 0.28, 0.30) to a blue zenith (0.06, 0.10, 0.22), over a warm dark
/// ground from (0.08, 0.06, 0.04) at the horizon to (0.035, 0.026, 0.018) at the nadir;
/// plus three small, bright, coloured disc lights ([`DEFAULT_LIGHTS`]), added on top of it:
///
/// | light | elevation | azimuth | direction (x, y, z) | radius | radiance (linear RGB) |
/// |---|---|---|---|---|---|
/// | key, warm   | 50° | 135° (between +X and +Z) | (0.4545, 0.7660, 0.4545)  | 4° | (260, 200, 130) |
/// | fill, blue  | 20° | 240° (−X side, towards +Z) | (−0.8138, 0.3420, 0.4698) | 6° | (12, 22, 45) |
/// | rim, magenta | 8° | 20° (behind, towards −Z) | (0.3387, 0.1392, −0.9306) | 3° | (160, 50, 110) |
///
/// Azimuth is measured as the equirectangular `u` of `docs/design.md` (0° = −Z, 90° = +X). With
/// a camera on +Z looking towards −Z, the key is high at the front right, the fill low at
/// the front left and the rim low behind the subject. The lights carry about three
/// quarters of the luminous power (key 3.2, fill 0.74, rim 0.67 against 1.5 for the
/// background, in luminance × steradian), so shadows and glossy highlights are obvious.
///
/// Texels are the solid-angle mean over a stratified grid: 2×2 where the radiance is
/// smooth, and, where a texel may hold a disc edge or the horizon, fine enough that grid
/// spacing is at most 1/16 of the smallest disc radius (antialiased edges, disc power kept
/// to within half a percent at any face size).
pub fn default_environment(face_size: usize) -> CubeMap {
    default_environment_placed(face_size, 0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::luminance;

    /// Angle between unit vectors, radians.
    fn angle(a: Vec3, b: Vec3) -> f32 {
        a.dot(b).clamp(-1.0, 1.0).acos()
    }

    /// The key light's direction and radius as the doc table states them.
    const DOC_KEY_DIRECTION: [f32; 3] = [0.4545, 0.7660, 0.4545];
    const DOC_KEY_RADIUS_DEG: f32 = 4.0;

    #[test]
    fn key_light_is_where_the_docs_say() {
        let size = 32;
        let cube = default_environment(size);
        let doc = Vec3::from_array(DOC_KEY_DIRECTION).normalize();
        // The brightest texel lies inside the documented disc, up to one texel (the texel
        // centre may sit just outside a disc that covers most of the texel).
        let (mut best, mut at) = (0.0, Vec3::ZERO);
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    let l = luminance(cube.get(face, x, y));
                    if l > best {
                        best = l;
                        at = cube.texel_direction(face, x, y);
                    }
                }
            }
        }
        let texel = 2.0 / size as f32;
        assert!(
            angle(at, doc) < DOC_KEY_RADIUS_DEG.to_radians() + texel,
            "brightest texel at {at}, doc says {doc}"
        );
        // It is warm: red > green > blue.
        let c = cube.sample_nearest(at);
        assert!(c.x > c.y && c.y > c.z, "{c}");
        // The power-weighted centroid of everything brighter than the background within
        // 10° of the doc direction is the disc's centre, to well under its radius.
        let sa = crate::cube::face_solid_angles(size);
        let mut sum = Vec3::ZERO;
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    let d = cube.texel_direction(face, x, y);
                    if angle(d, doc) < 10f32.to_radians() {
                        let excess = luminance(cube.get(face, x, y)) - 0.3;
                        sum += excess.max(0.0) * sa[y * size + x] as f32 * d;
                    }
                }
            }
        }
        const CENTROID_TOL_RAD: f32 = 0.5 * std::f32::consts::PI / 180.0; // 1/8 of the radius
        assert!(angle(sum.normalize(), doc) < CENTROID_TOL_RAD);
        // The doc table agrees with the constant the code uses.
        assert!(angle(DEFAULT_LIGHTS[0].direction(), doc) < 1e-3);
    }

    /// Disc coverage is counted on a grid of spacing ≤ r/16, ≈ 800 points per disc, whose
    /// lattice-point error is O(√ρ) ≈ 4 points (ρ = 16 spacings): ≈ 0.5 % of a disc's power;
    /// the background's linear gradient and the horizon step are integrated far better.
    /// 1 % leaves room for the three discs' errors adding up.
    const POWER_REL_TOL: f64 = 0.01;

    #[test]
    fn power_matches_the_documented_layout() {
        let mut analytic = DEFAULT_BACKGROUND.power();
        for l in &DEFAULT_LIGHTS {
            for (a, p) in analytic.iter_mut().zip(l.power()) {
                *a += p;
            }
        }
        for (size, rotate, scale) in [(8, 0.0, 1.0), (32, 0.0, 1.0), (16, 70.0, 2.5)] {
            let cube = default_environment_placed(size, rotate, scale);
            let p = cube.total_power();
            for c in 0..3 {
                let want = scale as f64 * analytic[c];
                assert!(
                    (p[c] / want - 1.0).abs() < POWER_REL_TOL,
                    "size {size}, rotate {rotate}, channel {c}: {} vs {want}",
                    p[c]
                );
            }
        }
        // The lights carry most of the power, as the docs say ("about three quarters").
        let lum = |p: [f64; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
        let lights: f64 = DEFAULT_LIGHTS.iter().map(|l| lum(l.power())).sum();
        let share = lights / (lights + lum(DEFAULT_BACKGROUND.power()));
        assert!((0.7..0.8).contains(&share), "{share}");
    }

    #[test]
    fn background_is_dim_and_disc_edges_are_antialiased() {
        let size = 32;
        let cube = default_environment(size);
        let mut partial = 0;
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    let d = cube.texel_direction(face, x, y);
                    let c = cube.get(face, x, y);
                    let nearest = DEFAULT_LIGHTS
                        .iter()
                        .map(|l| angle(d, l.direction()) - l.radius_deg.to_radians())
                        .fold(f32::INFINITY, f32::min);
                    if nearest > 0.2 {
                        // Far from every light: the documented background range.
                        assert!(
                            c.min_element() >= 0.015 && c.max_element() <= 0.31,
                            "{face:?} {x},{y}: {c}"
                        );
                        // Sky is bluer than ground.
                        if d.y > 0.1 {
                            assert!(c.z > c.x, "{c}");
                        } else if d.y < -0.1 {
                            assert!(c.x > c.z, "{c}");
                        }
                    }
                    // A texel on the key's edge is partly covered: between background and
                    // background + key radiance, neither.
                    if angle(d, DEFAULT_LIGHTS[0].direction()) < 0.15 {
                        let background = DEFAULT_BACKGROUND.radiance(d).x;
                        let f = (c.x - background) / DEFAULT_LIGHTS[0].radiance.x;
                        if f > 0.05 && f < 0.95 {
                            partial += 1;
                        }
                    }
                }
            }
        }
        assert!(partial > 0, "no partly covered texel at the key's edge");
    }

    #[test]
    fn edge_grid_is_fine_enough_at_every_size() {
        let r_min = 3f64.to_radians();
        for size in [1usize, 8, 64, 1024] {
            let k = edge_supersampling(size);
            assert!(k >= 4);
            assert!(
                2.0 / size as f64 / k as f64 <= r_min / 16.0 + 1e-12,
                "{size}"
            );
        }
    }
}
