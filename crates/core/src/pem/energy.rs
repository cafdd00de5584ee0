//! Energy and seam diagnostics of the pyramid: how much of a light's power each level keeps
//! (the plain 2×2 mean ignores that corner texels subtend less solid angle than central
//! ones), and how large the value steps across the 12 cube edges are.

use super::{build_pyramid, pad_table, FilterKind, LevelTaps, PyramidSpec, Weighting};
use crate::cube::{CubeMap, Face};
use crate::Rgb;
use serde::Serialize;

/// Power of each pyramid level of a one-texel light, relative to level 0.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnergyDrift {
    /// `P_l / P_0` for a light in texel `(S/2, S/2)` of +Z, next to the face centre.
    pub per_level_centre: Vec<f64>,
    /// `P_l / P_0` for a light in texel `(0, 0)` of +X, which touches the cube corner
    /// `(1, 1, 1)`.
    pub per_level_corner: Vec<f64>,
}

/// Measures [`EnergyDrift`]: builds the pyramid (`f32` storage) of a one-texel unit light at a
/// face centre and at a cube corner, and integrates every level against the exact texel
/// solid angles of that level ([`CubeMap::total_power`]), as a ratio to level 0.
///
/// With [`Weighting::Uniform`] the shrink keeps the mean value, so the power scales with
/// `ω(parent) / Σ ω(children)`: above 1 at a corner (the corner child is the smallest), below
/// 1 at a face centre. With [`Weighting::SolidAngle`] the shrink conserves power exactly and
/// only the filter's normalisation moves it ([module docs](super), "Energy").
pub fn energy_drift(face_size: usize, filter: &FilterKind, weighting: Weighting) -> EnergyDrift {
    energy_drift_taps(face_size, &filter.taps(), weighting)
}

/// [`energy_drift`] for arbitrary taps (such as a fit result).
pub fn energy_drift_taps(face_size: usize, taps: &LevelTaps, weighting: Weighting) -> EnergyDrift {
    let spec = PyramidSpec {
        taps: *taps,
        weighting,
        storage: super::Storage::F32,
    };
    let ratios = |face: Face, x: usize, y: usize| -> Vec<f64> {
        let mut cube = CubeMap::filled(face_size, Rgb::ZERO);
        if face_size > 0 {
            *cube.get_mut(face, x, y) = Rgb::ONE;
        }
        let pyr = build_pyramid(&cube, &spec);
        let p0 = cube.total_power()[0];
        pyr.levels.iter().map(|l| l.total_power()[0] / p0).collect()
    };
    EnergyDrift {
        per_level_centre: ratios(Face::PosZ, face_size / 2, face_size / 2),
        per_level_corner: ratios(Face::PosX, 0, 0),
    }
}

/// Value steps of one cube level: between neighbouring texels inside faces, and across each
/// of the 12 cube edges.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeamStatistics {
    /// 95th percentile of `max_channel |c_i − c_j|` over all horizontally and vertically
    /// neighbouring texel pairs inside the faces; `None` for one texel per face.
    pub interior_p95: Option<f32>,
    /// Mean of `max_channel |c_i − c_j|` over the `S` texel pairs that touch across each cube
    /// edge, one entry per edge (12), in the order the faces meet.
    pub edge_mean: Vec<f32>,
}

/// The padded coordinates of the `k`-th border texel of face side `side` (left, right, top,
/// bottom) and of the first pad ring beyond it, on faces of `s` texels.
fn side_pair(side: usize, k: usize, s: usize) -> ((usize, usize), (usize, usize)) {
    match side {
        0 => ((2, k + 2), (1, k + 2)),
        1 => ((s + 1, k + 2), (s + 2, k + 2)),
        2 => ((k + 2, 2), (k + 2, 1)),
        _ => ((k + 2, s + 1), (k + 2, s + 2)),
    }
}

/// Measures [`SeamStatistics`] of `level`. The cross-edge pairs are the texels along each face
/// border and the first ring of [`pad_table`] beyond it; each edge is counted once, from the
/// face with the lower index.
pub fn seam_statistics(level: &CubeMap) -> SeamStatistics {
    let s = level.size;
    let step = |i: usize, j: usize| (level.data[i] - level.data[j]).abs().max_element();
    let mut interior = Vec::new();
    for f in 0..6 {
        let base = f * s * s;
        for y in 0..s {
            for x in 0..s {
                let i = base + y * s + x;
                if x + 1 < s {
                    interior.push(step(i, i + 1));
                }
                if y + 1 < s {
                    interior.push(step(i, i + s));
                }
            }
        }
    }
    interior.sort_by(f32::total_cmp);
    let interior_p95 = if interior.is_empty() {
        None
    } else {
        Some(interior[((interior.len() - 1) as f64 * 0.95).round() as usize])
    };
    let p = s + 4;
    let pad = pad_table(s);
    let mut edge_mean = Vec::new();
    for f in 0..6 {
        let at = |x: usize, y: usize| pad[f * p * p + y * p + x] as usize;
        for side in 0..4 {
            let ((_, _), (nx, ny)) = side_pair(side, 0, s);
            let neighbour = at(nx, ny) / (s * s);
            if neighbour < f {
                continue;
            }
            let total: f32 = (0..s)
                .map(|k| {
                    let ((ax, ay), (bx, by)) = side_pair(side, k, s);
                    step(at(ax, ay), at(bx, by))
                })
                .sum();
            edge_mean.push(total / s as f32);
        }
    }
    SeamStatistics {
        interior_p95,
        edge_mean,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::texel_solid_angle;
    use glam::Vec3;

    /// Known answer: with the identity filter and uniform weights, the corner light stays in
    /// texel (0, 0) with value `4^−l`, so `P_l / P_0 = ω_l(0, 0) / (4^l ω_0(0, 0))` with the
    /// exact solid angles of the corner texel at each level.
    #[test]
    fn uniform_mip_drift_is_the_solid_angle_ratio() {
        const RATIO_TOL: f64 = 1e-6; // f32 values 4^-l are exact; solid angles in f64
        let size = 16;
        let d = energy_drift(size, &FilterKind::None, Weighting::Uniform);
        assert_eq!(d.per_level_corner.len(), 5);
        let w0 = texel_solid_angle(0, 0, size);
        for (l, r) in d.per_level_corner.iter().enumerate() {
            let expect = texel_solid_angle(0, 0, size >> l) / (4f64.powi(l as i32) * w0);
            assert!((r - expect).abs() < RATIO_TOL, "level {l}: {r} vs {expect}");
        }
        // Derived: at the 1×1 level a whole face (4π/6) against 256 corner texels of 16²
        // faces, each ≈ (2/16)² / (1 + 2·(15/16)²)^{3/2}: the ratio is about 2.40.
        let last = *d.per_level_corner.last().unwrap();
        assert!(last > 2.3 && last < 2.5, "{last}");
    }

    /// The identity filter with solid-angle weights conserves power exactly (exact solid
    /// angles are additive), up to f32 rounding of the weights.
    #[test]
    fn solid_angle_shrink_conserves_power() {
        const CONSERVE_TOL: f64 = 1e-5; // f32 solid angles and means over ≤ 5 levels
        let d = energy_drift(16, &FilterKind::None, Weighting::SolidAngle);
        for r in d.per_level_centre.iter().chain(&d.per_level_corner) {
            assert!((r - 1.0).abs() < CONSERVE_TOL, "{r}");
        }
    }

    /// With the paper's filter, solid-angle weighting keeps the corner light's power far
    /// better than the plain mean.
    ///
    /// Derived lower bound for the plain mean: the identity-filter ratio of the test above,
    /// `ω_L(0,0) / (4^L ω_0(0,0))` = (4π/6) / (256 · (2/16)² / (1 + 2·(15/16)²)^{3/2}) ≈ 2.40
    /// at the 1×1 level of 16² faces, is what the shrink alone does; a uniform filter spreads
    /// the corner texel's value evenly over neighbours that subtend more solid angle, which
    /// adds power, so the drift is at least 1.40. With solid-angle weights the shrink is exact
    /// (previous test), and power moves only through the normalisation of the filter (the
    /// curvature of ω across a footprint, module docs "Energy"), far less than the plain
    /// mean's: the test asks it to be at least five times smaller.
    #[test]
    fn solid_angle_weighting_beats_uniform_at_the_corner() {
        let size = 16;
        let worst = |v: &[f64]| v.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max);
        let u = energy_drift(size, &FilterKind::SqrtCos, Weighting::Uniform);
        let s = energy_drift(size, &FilterKind::SqrtCos, Weighting::SolidAngle);
        let (wu, ws) = (worst(&u.per_level_corner), worst(&s.per_level_corner));
        assert!(wu >= 1.40, "uniform corner drift {wu}");
        assert!(
            ws * 5.0 < wu,
            "solid-angle corner drift {ws} vs uniform {wu}"
        );
        // At the face centre the plain mean loses power (the centre children are the largest):
        // at most the identity filter's (4π/6) / (256 · (2/16)² / (1 + 2·(1/32)²)^{3/2}) ≈ 0.53
        // at the 1×1 level, up to the filter's own loss.
        let identity_centre =
            (4.0 * std::f64::consts::PI / 6.0) / (256.0 * texel_solid_angle(8, 8, 16));
        assert!(*u.per_level_centre.last().unwrap() < identity_centre + 0.05);
        assert!(worst(&s.per_level_centre) < worst(&u.per_level_centre));
    }

    /// A smooth, random-phase map: a few low-frequency plane waves over the sphere.
    fn smooth_map(size: usize) -> CubeMap {
        let waves = [
            (Vec3::new(1.3, -0.4, 0.7), 0.3f32, 1.0f32),
            (Vec3::new(-0.5, 2.1, 0.9), 1.7, 0.6),
            (Vec3::new(0.2, 0.8, -2.6), 4.1, 0.4),
        ];
        let mut cube = CubeMap::filled(size, Rgb::ZERO);
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    let d = cube.texel_direction(face, x, y);
                    let v = |phase: f32| {
                        2.0 + waves
                            .iter()
                            .map(|(k, p, a)| a * (k.dot(d) + p + phase).sin())
                            .sum::<f32>()
                    };
                    *cube.get_mut(face, x, y) = Rgb::new(v(0.0), v(1.0), v(2.0));
                }
            }
        }
        cube
    }

    /// The seam criterion: at every level with interior pairs, the mean step across each of
    /// the 12 edges is at most `SEAM_K` times the 95th percentile of the interior steps.
    /// `SEAM_K = 1.5`: texel centres across an edge are as far apart in angle as interior
    /// neighbours near that edge, so a seamless pyramid of a smooth map has edge steps like
    /// interior ones (≤ 1); the margin covers the corner pads, which read a mean of the three
    /// texels at a cube corner and so slightly change the steps near the corners. A seam, a face read with the wrong
    /// orientation, or clamping instead of gathering breaks the bound by far (checked below
    /// with a map whose faces are constants).
    const SEAM_K: f32 = 1.5;

    fn worst_seam_ratio(level: &CubeMap) -> Option<f32> {
        let st = seam_statistics(level);
        assert_eq!(st.edge_mean.len(), 12);
        let p95 = st.interior_p95?;
        Some(st.edge_mean.iter().fold(0.0f32, |m, e| m.max(e / p95)))
    }

    #[test]
    fn pyramid_has_no_seams() {
        let cube = smooth_map(32);
        for w in [Weighting::Uniform, Weighting::SolidAngle] {
            for f in [
                FilterKind::SqrtCos,
                FilterKind::Gauss { sigma: 1.0 },
                FilterKind::Box,
            ] {
                let pyr = build_pyramid(&cube, &PyramidSpec::new(&f, w));
                for (l, level) in pyr.levels.iter().enumerate() {
                    if let Some(r) = worst_seam_ratio(level) {
                        assert!(r <= SEAM_K, "{f} {w} level {l}: ratio {r}");
                    }
                }
            }
        }
    }

    /// The criterion sees a seam: the same smooth map with one face stored rotated by 90°
    /// (a wrong orientation) breaks the bound at level 0, and so do faces of different
    /// constants (no interior steps at all).
    #[test]
    fn seam_criterion_detects_seams() {
        let size = 32;
        let mut cube = smooth_map(size);
        let src = cube.clone();
        for y in 0..size {
            for x in 0..size {
                *cube.get_mut(Face::PosY, x, y) = src.get(Face::PosY, y, size - 1 - x);
            }
        }
        let r = worst_seam_ratio(&cube).unwrap();
        assert!(r > SEAM_K, "rotated face: ratio {r}");
        assert!(worst_seam_ratio(&src).unwrap() <= SEAM_K);
        let blocks = CubeMap::from_fn(16, |f, _, _| Rgb::splat(f.index() as f32));
        let st = seam_statistics(&blocks);
        assert_eq!(st.interior_p95, Some(0.0));
        assert!(st.edge_mean.iter().all(|&e| e >= 1.0));
    }
}
