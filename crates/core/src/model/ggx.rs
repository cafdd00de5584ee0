//! The microfacet specular lobe of glTF 2.0's metallic-roughness material (the
//! specification's Appendix B, "BRDF implementation"): the GGX / Trowbridge-Reitz normal
//! distribution `D` with Smith's height-correlated masking-shadowing, as its visibility
//! `V = G₂ / (4 |n·l| |n·v|)` (docs/design.md "The glTF model").
//!
//! Conventions: the perceptual roughness `r` ∈ [0, 1] of a material is squared into the
//! distribution's width, `α = r²`; `r = 0` is the perfect mirror. All functions take cosines
//! measured against the shading normal n and work in `f64` (the reference renderer's
//! precision; the real-time renderer's twins are `f32`).
//!
//! ```text
//! D(h) = α² χ⁺(n·h) / (π ((n·h)² (α² − 1) + 1)²)
//! Λ(θ) = (−1 + √(1 + α² tan² θ)) / 2            G₁(θ) = 1 / (1 + Λ(θ))
//! G₂(v, l) = 1 / (1 + Λ(v) + Λ(l))              (height-correlated, Heitz 2014, Eq. 99)
//! V(v, l) = G₂ / (4 n·v n·l) = ½ / (n·l √((n·v)²(1 − α²) + α²) + n·v √((n·l)²(1 − α²) + α²))
//! ```

use glam::DVec3;
use std::f64::consts::PI;

/// `α = r²` from the perceptual roughness `r`, clamped to [0, 1] (NaN counts as 1, the
/// widest lobe).
pub fn alpha(roughness: f32) -> f64 {
    let r = if roughness.is_nan() {
        1.0
    } else {
        roughness.clamp(0.0, 1.0) as f64
    };
    r * r
}

/// The GGX normal distribution `D(h)` at `n·h`; zero for `n·h ≤ 0`. `α` must be positive
/// (`α = 0` is the mirror's delta, which has no density).
pub fn distribution(alpha: f64, n_dot_h: f64) -> f64 {
    if n_dot_h <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    a2 / (PI * d * d)
}

/// Smith's `Λ(θ)` of GGX for `cos θ` ∈ (0, 1].
pub fn lambda(alpha: f64, cos: f64) -> f64 {
    let c2 = (cos * cos).clamp(1e-300, 1.0);
    let tan2 = (1.0 - c2) / c2;
    0.5 * (-1.0 + (1.0 + alpha * alpha * tan2).sqrt())
}

/// Smith's masking `G₁ = 1 / (1 + Λ)` in the form `2 cos / (cos + √(α² + (1 − α²) cos²))`,
/// which stays finite at `cos = 0` (where it is 0).
pub fn masking(alpha: f64, cos: f64) -> f64 {
    if cos <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    2.0 * cos / (cos + (a2 + (1.0 - a2) * cos * cos).sqrt())
}

/// The height-correlated visibility `V = G₂ / (4 n·v n·l)` (module docs); zero where either
/// cosine is negative. At `n·v = n·l = 0` it is taken as zero.
pub fn visibility(alpha: f64, n_dot_v: f64, n_dot_l: f64) -> f64 {
    if n_dot_v < 0.0 || n_dot_l <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let gv = n_dot_l * (n_dot_v * n_dot_v * (1.0 - a2) + a2).sqrt();
    let gl = n_dot_v * (n_dot_l * n_dot_l * (1.0 - a2) + a2).sqrt();
    let den = gv + gl;
    if den <= 0.0 {
        0.0
    } else {
        0.5 / den
    }
}

/// The specular BRDF without Fresnel, `D · V`, for unit `n`, `v`, `l` (zero below either
/// horizon).
pub fn specular(alpha: f64, n: DVec3, v: DVec3, l: DVec3) -> f64 {
    let (nv, nl) = (n.dot(v), n.dot(l));
    if nl <= 0.0 || nv < 0.0 {
        return 0.0;
    }
    let h = (v + l).normalize_or_zero();
    distribution(alpha, n.dot(h)) * visibility(alpha, nv, nl)
}

/// A microfacet normal drawn from the distribution of normals visible from `v` (Heitz 2018,
/// "Sampling the GGX Distribution of Visible Normals"), in the local frame where the
/// shading normal is +Z; `v` is unit with `v.z > 0`, `u` two uniform numbers in [0, 1).
///
/// The view is stretched into the configuration of unit roughness, where the visible
/// normals are the projection of a uniformly sampled disk onto the hemisphere seen from the
/// stretched view: half of the disk is squeezed towards the silhouette by `(1 + v_h.z)/2`.
/// The sampled normal is unstretched back. Its density is [`visible_normal_pdf`].
pub fn sample_visible_normal(alpha: f64, v: DVec3, u: [f64; 2]) -> DVec3 {
    let vh = DVec3::new(alpha * v.x, alpha * v.y, v.z).normalize();
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        DVec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        DVec3::X
    };
    let t2 = vh.cross(t1);
    let radius = u[0].sqrt();
    let phi = 2.0 * PI * u[1];
    let p1 = radius * phi.cos();
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * radius * phi.sin();
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
    DVec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(0.0)).normalize()
}

/// The density of [`sample_visible_normal`] over microfacet normals `h` (local frame):
/// `D_v(h) = G₁(v) · max(0, v·h) · D(h) / v.z`.
pub fn visible_normal_pdf(alpha: f64, v: DVec3, h: DVec3) -> f64 {
    if v.z <= 0.0 {
        return 0.0;
    }
    masking(alpha, v.z) * v.dot(h).max(0.0) * distribution(alpha, h.z) / v.z
}

/// The reflected lobe of the split-sum approximation at `θ` from the mirror direction:
/// with `n = v = r`, the half vector of `r` and `ω` makes `θ/2` with n, and the lobe is
/// `D(cos(θ/2)) · cos θ` (un-normalised).
pub fn reflected_lobe(alpha: f64, theta: f64) -> f64 {
    if theta >= 0.5 * PI {
        return 0.0;
    }
    distribution(alpha, (0.5 * theta).cos()) * theta.cos()
}

/// The normalised Phong exponent `s` whose lobe `K_s` about the mirror direction is closest
/// to the GGX lobe of `α` reflected about it ([`reflected_lobe`]), in the L1 distance of two
/// unit-mass lobes — the criterion by which the PEM pyramid's levels are calibrated against
/// `K_s` (`pemlight_core::pem::calibrate`), so that `λ(s(α))` is the level whose footprint
/// matches the GGX lobe. Both lobes are symmetric about the mirror direction, so the
/// distance is a 1-D integral in θ (trapezoids on 3000 points spaced geometrically from
/// 10⁻⁷ rad, which resolve lobes down to α = 10⁻⁵); the minimum over `ln s` ∈ [0, ln 10⁸]
/// is found by golden-section search (the distance is unimodal in s). `s ≥ 1`: a GGX lobe
/// wider than the widest Phong lobe (α near 1) maps to `s = 1`.
pub fn equivalent_phong_exponent(alpha: f64) -> f64 {
    let alpha = alpha.clamp(1e-5, 1.0);
    const POINTS: usize = 3000;
    let (lo, hi) = (1e-7f64.ln(), (0.5 * PI).ln());
    let thetas: Vec<f64> = (0..POINTS)
        .map(|k| (lo + (hi - lo) * k as f64 / (POINTS - 1) as f64).exp())
        .collect();
    let integrate = |f: &dyn Fn(f64) -> f64| -> f64 {
        let g = |t: f64| f(t) * 2.0 * PI * t.sin();
        let mut sum = 0.0;
        for w in thetas.windows(2) {
            sum += 0.5 * (g(w[0]) + g(w[1])) * (w[1] - w[0]);
        }
        sum
    };
    let mass = integrate(&|t| reflected_lobe(alpha, t));
    let distance = |ln_s: f64| -> f64 {
        let s = ln_s.exp();
        integrate(&|t| {
            let ggx = reflected_lobe(alpha, t) / mass;
            let phong = (s + 1.0) / (2.0 * PI) * t.cos().max(0.0).powf(s);
            (ggx - phong).abs()
        })
    };
    let (mut a, mut b) = (0.0f64, 8.0 * 10f64.ln());
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (distance(c), distance(d));
    for _ in 0..60 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = distance(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = distance(d);
        }
    }
    (0.5 * (a + b)).exp().max(1.0)
}

/// [`equivalent_phong_exponent`] at the roughness nodes `j/(S − 1)` of the albedo tables
/// (`S =` [`super::tables::TABLE_SIZE`]; node 0, the mirror, is infinite), computed once per
/// process.
pub fn node_exponents() -> &'static [f64] {
    static NODES: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    NODES.get_or_init(|| {
        let s = super::tables::TABLE_SIZE;
        (0..s)
            .map(|j| {
                let r = j as f64 / (s - 1) as f64;
                if j == 0 {
                    f64::INFINITY
                } else {
                    equivalent_phong_exponent(r * r)
                }
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Midpoint sums over the hemisphere in θ, φ (Jacobian sin θ).
    fn hemisphere(nt: usize, np: usize, f: impl Fn(DVec3) -> f64) -> f64 {
        let (dt, dp) = (0.5 * PI / nt as f64, 2.0 * PI / np as f64);
        let mut sum = 0.0;
        for i in 0..nt {
            let t = (i as f64 + 0.5) * dt;
            for j in 0..np {
                let p = (j as f64 + 0.5) * dp;
                let w = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                sum += f(w) * t.sin() * dt * dp;
            }
        }
        sum
    }

    /// The projected normal distribution integrates to one: `∫ D(h) (n·h) dh = 1`, a
    /// property of every microfacet distribution; and `∫ D_v(h) dh = 1` for the visible
    /// normals seen from several directions. Midpoint sums on a 2000 × 64 grid (θ, φ), whose
    /// error stays below 10⁻³ for α ≥ 0.1 (the lobe spans tens of θ steps).
    #[test]
    fn distributions_are_normalised() {
        for alpha in [0.1, 0.3, 0.7, 1.0] {
            let proj = hemisphere(2000, 64, |h| distribution(alpha, h.z) * h.z);
            assert!((proj - 1.0).abs() < 1e-3, "α = {alpha}: ∫ D cos = {proj}");
            for theta in [0.0f64, 0.7, 1.4] {
                let v = DVec3::new(theta.sin(), 0.0, theta.cos());
                let vis = hemisphere(2000, 64, |h| visible_normal_pdf(alpha, v, h));
                assert!(
                    (vis - 1.0).abs() < 1e-3,
                    "α = {alpha}, θ_v = {theta}: ∫ D_v = {vis}"
                );
            }
        }
    }

    /// The two forms of the visibility agree: `G₂/(4 n·v n·l)` with Λ against the closed
    /// form, and `G₁ = 1/(1 + Λ)` against the rationalised one.
    #[test]
    fn visibility_matches_its_definition() {
        for alpha in [0.05, 0.4, 1.0] {
            for (nv, nl) in [(0.9, 0.2), (0.3, 0.7), (1.0, 1.0), (0.05, 0.6)] {
                let g2 = 1.0 / (1.0 + lambda(alpha, nv) + lambda(alpha, nl));
                let want = g2 / (4.0 * nv * nl);
                let got = visibility(alpha, nv, nl);
                assert!((got - want).abs() < 1e-12 * want.max(1.0), "{got} {want}");
                let g1 = 1.0 / (1.0 + lambda(alpha, nv));
                assert!((masking(alpha, nv) - g1).abs() < 1e-12);
            }
        }
    }

    /// The equivalent exponent follows the small-angle relation of the two lobes: near
    /// the mirror direction `D(cos(θ/2)) ∝ (1 + θ²/(4α²))⁻²` and `K_s ∝ exp(−sθ²/2)`, so for
    /// narrow lobes `s·α²` tends to a constant (whatever the L1 optimum makes it, it must
    /// not drift with α: within 5 % from α = 10⁻³ to 10⁻²); s falls as α grows, and the
    /// widest GGX lobe maps to the widest Phong one.
    #[test]
    fn equivalent_exponent_scales_as_one_over_alpha_squared() {
        let k = |a: f64| equivalent_phong_exponent(a) * a * a;
        let (k1, k2) = (k(1e-3), k(1e-2));
        assert!((k1 / k2 - 1.0).abs() < 0.05, "{k1} {k2}");
        assert!(k1 > 0.1 && k1 < 2.0, "{k1}");
        let mut last = f64::INFINITY;
        for a in [0.01, 0.05, 0.1, 0.3, 0.6, 1.0] {
            let s = equivalent_phong_exponent(a);
            assert!(s < last && s >= 1.0, "α = {a}: s = {s}");
            last = s;
        }
        assert!(equivalent_phong_exponent(1.0) < 2.0);
    }

    /// The sampler draws from the density it claims: the histogram of 400 000 sampled
    /// normals over 8 × 8 cells of (cos θ_h, φ_h) against the integral of `D_v` over each
    /// cell. Expected counts are ≥ 1000 in every compared cell, so the Poisson error is
    /// about 3 %; the tolerance is 5 σ of each cell plus 0.5 % of its expectation for the
    /// quadrature.
    #[test]
    fn visible_normals_follow_their_density() {
        let samples = 400_000usize;
        for (alpha, theta) in [(0.3f64, 0.5f64), (0.8, 1.2), (0.15, 0.0)] {
            let v = DVec3::new(theta.sin(), 0.0, theta.cos());
            let (nc, np) = (8usize, 8usize);
            let mut counts = vec![0usize; nc * np];
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            let mut next = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            for _ in 0..samples {
                let h = sample_visible_normal(alpha, v, [next(), next()]);
                assert!((h.length() - 1.0).abs() < 1e-9 && h.z >= 0.0);
                let c = ((h.z * nc as f64) as usize).min(nc - 1);
                let p = h.y.atan2(h.x).rem_euclid(2.0 * PI);
                let k = ((p / (2.0 * PI) * np as f64) as usize).min(np - 1);
                counts[c * np + k] += 1;
            }
            for c in 0..nc {
                for k in 0..np {
                    // ∫ over the cell in (cos θ, φ): dω = d(cos θ) dφ, 40 × 40 midpoints.
                    let m = 40;
                    let mut e = 0.0;
                    for a in 0..m {
                        let z = (c as f64 + (a as f64 + 0.5) / m as f64) / nc as f64;
                        for b in 0..m {
                            let p = (k as f64 + (b as f64 + 0.5) / m as f64) / np as f64 * 2.0 * PI;
                            let s = (1.0 - z * z).sqrt();
                            let h = DVec3::new(s * p.cos(), s * p.sin(), z);
                            e += visible_normal_pdf(alpha, v, h);
                        }
                    }
                    let expected =
                        e / (m * m) as f64 / (nc * np) as f64 * 2.0 * PI * samples as f64;
                    if expected < 1000.0 {
                        continue;
                    }
                    let got = counts[c * np + k] as f64;
                    let tol = 5.0 * expected.sqrt() + 0.005 * expected;
                    assert!(
                        (got - expected).abs() < tol,
                        "α = {alpha}, θ_v = {theta}, cell ({c}, {k}): {got} against {expected}"
                    );
                }
            }
        }
    }
}
