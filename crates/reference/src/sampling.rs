//! The three sampling strategies of the reference renderer and their densities, all in
//! solid angle (sr⁻¹):
//!
//! - the environment, texel by texel, with probability ∝ luminance × solid angle plus a
//!   uniform floor ([`EnvSampler`]);
//! - the clamped cosine around the shading normal, for the `kd` term ([`sample_cosine`]);
//! - the Phong lobe `K_s(r, ω) = (s+1)/(2π)·max(0, r·ω)^s` around the mirror direction, for
//!   the `ks` term ([`sample_phong`]), sampled exactly with `cos θ = u^{1/(s+1)}`;
//!
//! and the balance heuristic that combines them (Veach and Guibas 1995, "Optimally
//! combining sampling techniques for Monte Carlo rendering").
//!
//! The environment radiance is piecewise constant: `L(ω)` is the value of the cube-map texel
//! that `ω` falls in (no filtering). That is exactly the function that median cut
//! partitions and that the PEMs hold at MIP level 0, so the reference and the real-time
//! renderer integrate the same light.

use glam::Vec3;
use pemlight_core::cube::{luminance, CubeMap, Face};
use rand::Rng;
use rand::RngExt;
use rand_distr::weighted::WeightedAliasIndex;
use rand_distr::Distribution;
use std::f32::consts::{FRAC_1_PI, TAU};

/// Fraction of the environment samples spread uniformly over the sphere (dimensionless).
/// It keeps the environment density above zero in every direction, which the estimator
/// needs to stay unbiased when the environment strategy is used alone (radiance that the
/// luminance misses, such as a pure blue texel, still gets sampled), at the price of 10 %
/// of the samples on a map whose light is concentrated.
pub const ENV_UNIFORM_FRACTION: f64 = 0.1;

/// Errors of building the environment sampler.
#[derive(Debug, thiserror::Error)]
pub enum SamplingError {
    /// The cube map's data does not have `6 · size²` texels.
    #[error("environment cube map of face size {size} has {len} texels, expected {expected}")]
    BadCubeLength {
        size: usize,
        len: usize,
        expected: usize,
    },
    /// A texel is negative, NaN or infinite.
    #[error("environment texel {index} (face {face:?}, x {x}, y {y}) is {value}: radiance must be finite and non-negative")]
    BadTexel {
        index: usize,
        face: Face,
        x: usize,
        y: usize,
        value: Vec3,
    },
    /// The alias table refused the weights.
    #[error("cannot build the environment's alias table: {0}")]
    Alias(String),
}

/// A uniform `f32` in `[0, 1)`.
#[inline]
pub fn uniform<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    rng.random::<f32>()
}

/// An orthonormal frame `(t, b, n)` around the unit vector `n` (Duff et al. 2017, as glam's
/// `any_orthonormal_pair`), mapping local `(x, y, z)` to `x·t + y·b + z·n`.
#[derive(Clone, Copy, Debug)]
pub struct Basis {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Basis {
    /// The frame whose local +Z is the unit vector `n`.
    #[inline]
    pub fn new(n: Vec3) -> Basis {
        let (t, b) = n.any_orthonormal_pair();
        Basis { t, b, n }
    }

    /// Local `(x, y, z)` to world.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        v.x * self.t + v.y * self.b + v.z * self.n
    }
}

/// A direction around the axis `frame.n` at polar cosine `cos_theta` and azimuth `phi`;
/// `one_minus_cos` is `1 − cos θ`, passed separately so that narrow lobes keep their
/// precision (`sin² θ = (1 − cos θ)(1 + cos θ)`).
#[inline]
fn around(frame: &Basis, cos_theta: f32, one_minus_cos: f32, phi: f32) -> Vec3 {
    let sin_theta = (one_minus_cos * (1.0 + cos_theta)).max(0.0).sqrt();
    let (sp, cp) = phi.sin_cos();
    frame
        .to_world(Vec3::new(sin_theta * cp, sin_theta * sp, cos_theta))
        .normalize()
}

/// Samples the clamped-cosine density `max(0, n·ω)/π` around the unit normal `n` by
/// Malley's method (`cos θ = √(1 − u₁)`, `φ = 2π u₂`). Returns `(ω, pdf)`.
#[inline]
pub fn sample_cosine(n: Vec3, u1: f32, u2: f32) -> (Vec3, f32) {
    let frame = Basis::new(n);
    let cos_theta = (1.0 - u1).sqrt();
    let w = around(&frame, cos_theta, 1.0 - cos_theta, TAU * u2);
    (w, cosine_pdf(n, w))
}

/// The clamped-cosine density `max(0, n·ω)/π` (sr⁻¹); it integrates to 1 over the sphere.
#[inline]
pub fn cosine_pdf(n: Vec3, w: Vec3) -> f32 {
    n.dot(w).max(0.0) * FRAC_1_PI
}

/// Samples the normalised Phong lobe `K_s(r, ω) = (s+1)/(2π)·max(0, r·ω)^s` around the unit
/// mirror direction `r` exactly: `cos θ = u₁^{1/(s+1)}`, `φ = 2π u₂` (the inverse of the
/// lobe's polar CDF `cos^{s+1} θ`). `1 − cos θ` is evaluated as `−expm1(ln u₁/(s+1))` so
/// that lobes of very high exponent keep their width. Returns `(ω, pdf)`; the direction may
/// lie below the surface, where the integrand is zero.
#[inline]
pub fn sample_phong(r: Vec3, s: f32, u1: f32, u2: f32) -> (Vec3, f32) {
    let frame = Basis::new(r);
    // u1 ∈ [0, 1): use 1 − u1 ∈ (0, 1] so that the logarithm is finite.
    let l = (1.0 - u1).ln() / (s + 1.0);
    let one_minus_cos = -l.exp_m1();
    let cos_theta = 1.0 - one_minus_cos;
    let w = around(&frame, cos_theta, one_minus_cos, TAU * u2);
    (w, phong_pdf(r, s, w))
}

/// The Phong lobe `K_s(r, ω) = (s+1)/(2π)·max(0, r·ω)^s` of docs/design.md (sr⁻¹), which is
/// also the density of [`sample_phong`]; it integrates to 1 over the sphere.
#[inline]
pub fn phong_pdf(r: Vec3, s: f32, w: Vec3) -> f32 {
    let c = r.dot(w);
    if c <= 0.0 {
        0.0
    } else {
        (s + 1.0) / TAU * c.powf(s)
    }
}

/// The balance heuristic weight of a sample drawn with density `p` when the other strategy
/// has density `q` at the same direction: `p / (p + q)`.
#[inline]
pub fn balance_heuristic(p: f32, q: f32) -> f32 {
    if p + q > 0.0 {
        p / (p + q)
    } else {
        0.0
    }
}

/// Importance sampling of a cube-map environment, texel by texel.
///
/// Texel `t` is chosen (by an alias table, Walker/Vose) with probability
/// `q_t = (1 − α)·Y_t Ω_t / Σ Y Ω + α·Ω_t / 4π`, where `Y_t` is its luminance, `Ω_t` its
/// exact solid angle and `α` = [`ENV_UNIFORM_FRACTION`]. Within the texel a point is drawn
/// uniformly in face coordinates `(a, b)`; since `dω = da db / (1 + a² + b²)^{3/2}`, the
/// density in solid angle is exactly `q_t · (1 + a² + b²)^{3/2} / ΔA` with the texel's
/// face-coordinate area `ΔA = (2/R)²`, and it integrates to 1 over the sphere.
#[derive(Clone, Debug)]
pub struct EnvSampler {
    size: usize,
    /// Probability of each texel, in cube-map order.
    prob: Vec<f32>,
    alias: WeightedAliasIndex<f64>,
    /// `1 / ΔA = R² / 4`.
    inv_cell_area: f32,
}

impl EnvSampler {
    /// The sampler of `cube`. Fails on a malformed cube or on negative or non-finite texels.
    pub fn new(cube: &CubeMap) -> Result<EnvSampler, SamplingError> {
        let size = cube.size;
        let n = size * size;
        if size == 0 || cube.data.len() != 6 * n {
            return Err(SamplingError::BadCubeLength {
                size,
                len: cube.data.len(),
                expected: 6 * n,
            });
        }
        if let Some((index, &value)) = cube
            .data
            .iter()
            .enumerate()
            .find(|(_, c)| !c.is_finite() || c.min_element() < 0.0)
        {
            let face = Face::from_index(index / n).unwrap_or(Face::PosX);
            return Err(SamplingError::BadTexel {
                index,
                face,
                x: index % size,
                y: (index % n) / size,
                value,
            });
        }
        let sa = pemlight_core::cube::face_solid_angles(size);
        let power: Vec<f64> = cube
            .data
            .iter()
            .enumerate()
            .map(|(i, &c)| luminance(c) as f64 * sa[i % n])
            .collect();
        let total: f64 = power.iter().sum();
        let four_pi = 4.0 * std::f64::consts::PI;
        let (alpha, norm) = if total > 0.0 {
            (ENV_UNIFORM_FRACTION, total)
        } else {
            // A black map: sample uniformly.
            (1.0, 1.0)
        };
        let weights: Vec<f64> = power
            .iter()
            .enumerate()
            .map(|(i, &p)| (1.0 - alpha) * p / norm + alpha * sa[i % n] / four_pi)
            .collect();
        let prob = weights.iter().map(|&w| w as f32).collect();
        let alias =
            WeightedAliasIndex::new(weights).map_err(|e| SamplingError::Alias(e.to_string()))?;
        Ok(EnvSampler {
            size,
            prob,
            alias,
            inv_cell_area: (size * size) as f32 / 4.0,
        })
    }

    /// Face size of the cube map this samples.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Probability `q_t` of choosing texel `index` (cube-map order).
    pub fn texel_probability(&self, index: usize) -> f32 {
        self.prob[index]
    }

    /// The texel that direction `d` (any length) falls in, as an index into
    /// `CubeMap::data`, with the face coordinates `(a, b)` of `d`. The same rule as
    /// `CubeMap::texel_at`, so `L(ω) = cube.data[index]`.
    #[inline]
    pub fn lookup(&self, d: Vec3) -> (usize, f32, f32) {
        let (face, a, b) = Face::from_direction(d);
        let r = self.size as f32;
        let last = self.size as isize - 1;
        let x = (((a + 1.0) * 0.5 * r) as isize).clamp(0, last) as usize;
        let y = (((b + 1.0) * 0.5 * r) as isize).clamp(0, last) as usize;
        (
            face.index() * self.size * self.size + y * self.size + x,
            a,
            b,
        )
    }

    /// Density (sr⁻¹) of [`EnvSampler::sample`] at direction `d`.
    #[inline]
    pub fn pdf(&self, d: Vec3) -> f32 {
        let (i, a, b) = self.lookup(d);
        self.pdf_at(i, a, b)
    }

    /// Density at face coordinates `(a, b)` inside texel `index`.
    #[inline]
    fn pdf_at(&self, index: usize, a: f32, b: f32) -> f32 {
        let j = 1.0 + a * a + b * b;
        self.prob[index] * j * j.sqrt() * self.inv_cell_area
    }

    /// Draws a direction: returns `(ω, pdf, texel index)`. The density and the texel are
    /// those of [`EnvSampler::lookup`] at `ω`, so that they agree with [`EnvSampler::pdf`]
    /// and with the radiance lookup even where rounding puts a sample drawn next to a texel
    /// edge into the neighbouring texel.
    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> (Vec3, f32, usize) {
        let index = self.alias.sample(rng);
        let n = self.size * self.size;
        let face = Face::ALL[index / n];
        let x = index % self.size;
        let y = (index % n) / self.size;
        let cell = 2.0 / self.size as f32;
        let a = -1.0 + (x as f32 + uniform(rng)) * cell;
        let b = -1.0 + (y as f32 + uniform(rng)) * cell;
        let w = face.direction(a, b).normalize();
        let (i, a, b) = self.lookup(w);
        (w, self.pdf_at(i, a, b), i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pemlight_core::cube::{face_solid_angles, texel_centre};
    use rand::SeedableRng;
    use rand_pcg::Pcg32;

    /// Midpoint quadrature of a density over the sphere on a cube grid of `size²` cells per
    /// face with exact cell solid angles.
    fn integrate(size: usize, f: impl Fn(Vec3) -> f64) -> f64 {
        let sa = face_solid_angles(size);
        let mut total = 0.0;
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    let d = face
                        .direction(texel_centre(x, size), texel_centre(y, size))
                        .normalize();
                    total += f(d) * sa[y * size + x];
                }
            }
        }
        total
    }

    /// Quadrature error of the midpoint rule on a 256² grid for the smooth densities below
    /// (the cosine lobe's kink at the horizon costs O(cell) on a band of O(cell) width):
    /// about 1e-4 in practice; 2e-3 leaves room without hiding a wrong normalisation, which
    /// would be off by a factor such as 2 or π.
    const QUADRATURE_TOL: f64 = 2e-3;

    #[test]
    fn cosine_density_integrates_to_one() {
        let n = Vec3::new(0.3, 0.8, -0.52).normalize();
        let total = integrate(256, |w| cosine_pdf(n, w) as f64);
        assert!((total - 1.0).abs() < QUADRATURE_TOL, "{total}");
    }

    #[test]
    fn phong_density_integrates_to_one() {
        let r = Vec3::new(-0.2, 0.5, 0.84).normalize();
        // The grid resolves lobes up to s = 100 (width ≈ 1/√s = 0.1 rad over cells of
        // 0.008 rad).
        for s in [1.0f32, 2.0, 10.0, 100.0] {
            let total = integrate(256, |w| phong_pdf(r, s, w) as f64);
            assert!((total - 1.0).abs() < QUADRATURE_TOL, "s = {s}: {total}");
        }
    }

    /// An environment with a bright patch, a blue-only texel and black texels, so that
    /// every branch of the texel probabilities is exercised.
    fn test_env(size: usize) -> CubeMap {
        CubeMap::from_fn(size, |face, x, y| match (face, x, y) {
            (Face::PosY, 1, 2) => Vec3::new(50.0, 40.0, 30.0),
            (Face::NegZ, 0, 3) => Vec3::new(0.0, 0.0, 2.0),
            (Face::NegX, _, _) => Vec3::ZERO,
            _ => Vec3::splat(0.1 + 0.05 * (x + 2 * y) as f32),
        })
    }

    #[test]
    fn environment_density_integrates_to_one() {
        let sampler = EnvSampler::new(&test_env(4)).unwrap();
        // 256 is a multiple of 4: every quadrature cell lies inside one texel, where the
        // density is smooth.
        let total = integrate(256, |w| sampler.pdf(w) as f64);
        assert!((total - 1.0).abs() < QUADRATURE_TOL, "{total}");
        let p: f64 = sampler.prob.iter().map(|&p| p as f64).sum();
        // f32 rounding of 96 probabilities.
        assert!((p - 1.0).abs() < 1e-5, "{p}");
    }

    #[test]
    fn environment_density_is_never_zero() {
        let sampler = EnvSampler::new(&test_env(4)).unwrap();
        let black = sampler.lookup(Vec3::new(-1.0, 0.1, 0.2)).0;
        assert!(sampler.texel_probability(black) > 0.0);
        // The floor: α·Ω_t/4π for a black texel.
        let sa = face_solid_angles(4);
        let expected = ENV_UNIFORM_FRACTION * sa[black % 16] / (4.0 * std::f64::consts::PI);
        let got = sampler.texel_probability(black) as f64;
        assert!((got / expected - 1.0).abs() < 1e-5, "{got} vs {expected}");
    }

    #[test]
    fn bright_texel_gets_probability_by_power() {
        let cube = test_env(4);
        let sampler = EnvSampler::new(&cube).unwrap();
        let i = cube.index(Face::PosY, 1, 2);
        let sa = face_solid_angles(4);
        let n = 16;
        let total: f64 = cube
            .data
            .iter()
            .enumerate()
            .map(|(k, &c)| luminance(c) as f64 * sa[k % n])
            .sum();
        let expected = (1.0 - ENV_UNIFORM_FRACTION) * luminance(cube.data[i]) as f64 * sa[i % n]
            / total
            + ENV_UNIFORM_FRACTION * sa[i % n] / (4.0 * std::f64::consts::PI);
        let got = sampler.texel_probability(i) as f64;
        assert!((got / expected - 1.0).abs() < 1e-5, "{got} vs {expected}");
    }

    /// Pearson's statistic of `counts` against `expected` probabilities, over bins with an
    /// expectation of at least 5 samples.
    fn chi_square(counts: &[u64], expected: &[f64], n: u64) -> (f64, usize) {
        let mut chi = 0.0;
        let mut bins = 0;
        for (&c, &p) in counts.iter().zip(expected) {
            let e = p * n as f64;
            if e >= 5.0 {
                chi += (c as f64 - e).powi(2) / e;
                bins += 1;
            }
        }
        (chi, bins)
    }

    /// Chi-square acceptance: the statistic of `k` degrees of freedom has mean `k` and
    /// standard deviation `√(2k)`; a sampler that follows its density stays below
    /// `k + 6√(2k)` (a Gaussian 6σ, false-alarm rate ~1e-9), while a wrong density (a
    /// missing Jacobian, a swapped axis) exceeds it by orders of magnitude at 200k samples.
    fn chi_square_limit(bins: usize) -> f64 {
        let k = bins as f64 - 1.0;
        k + 6.0 * (2.0 * k).sqrt()
    }

    /// Bins samples on a coarse cube grid and checks the counts against the density's
    /// integral over each bin (8× finer midpoint quadrature).
    fn check_sampler(
        mut sample: impl FnMut(&mut Pcg32) -> (Vec3, f32),
        pdf: impl Fn(Vec3) -> f32,
        name: &str,
    ) {
        const BINS: usize = 8;
        const FINE: usize = 8;
        const N: u64 = 200_000;
        let grid = CubeMap::filled(BINS, Vec3::ZERO);
        let fine = BINS * FINE;
        let sa = face_solid_angles(fine);
        let mut expected = vec![0.0f64; 6 * BINS * BINS];
        for face in Face::ALL {
            for y in 0..fine {
                for x in 0..fine {
                    let d = face
                        .direction(texel_centre(x, fine), texel_centre(y, fine))
                        .normalize();
                    let bin = grid.index(face, x / FINE, y / FINE);
                    expected[bin] += pdf(d) as f64 * sa[y * fine + x];
                }
            }
        }
        let mut rng = Pcg32::seed_from_u64(7);
        let mut counts = vec![0u64; 6 * BINS * BINS];
        for _ in 0..N {
            let (w, p) = sample(&mut rng);
            assert!(
                (w.length() - 1.0).abs() < 1e-5,
                "{name}: |ω| = {}",
                w.length()
            );
            // The returned density must be the density function's value.
            let q = pdf(w);
            assert!(
                (p - q).abs() <= 1e-4 * q.max(1.0),
                "{name}: sample pdf {p} vs pdf() {q} at {w}"
            );
            let (f, x, y) = grid.texel_at(w);
            counts[grid.index(f, x, y)] += 1;
        }
        let (chi, bins) = chi_square(&counts, &expected, N);
        assert!(bins > 10, "{name}: only {bins} populated bins");
        assert!(
            chi < chi_square_limit(bins),
            "{name}: χ² = {chi} over {bins} bins (limit {})",
            chi_square_limit(bins)
        );
    }

    #[test]
    fn cosine_samples_follow_the_cosine_density() {
        let n = Vec3::new(0.3, 0.8, -0.52).normalize();
        check_sampler(
            |rng| sample_cosine(n, uniform(rng), uniform(rng)),
            |w| cosine_pdf(n, w),
            "cosine",
        );
    }

    #[test]
    fn phong_samples_follow_the_lobe() {
        let r = Vec3::new(-0.2, 0.5, 0.84).normalize();
        for s in [1.0f32, 10.0] {
            check_sampler(
                |rng| sample_phong(r, s, uniform(rng), uniform(rng)),
                |w| phong_pdf(r, s, w),
                &format!("phong s={s}"),
            );
        }
    }

    #[test]
    fn environment_samples_follow_the_environment_density() {
        let sampler = EnvSampler::new(&test_env(4)).unwrap();
        check_sampler(
            |rng| {
                let (w, p, _) = sampler.sample(rng);
                (w, p)
            },
            |w| sampler.pdf(w),
            "environment",
        );
    }

    /// For a narrow lobe the polar angle follows `P(cos θ > c) = 1 − c^{s+1}`: the median of
    /// `1 − cos θ` is `1 − 2^{−1/(s+1)}`.
    #[test]
    fn narrow_phong_lobe_keeps_its_width() {
        let s = 1.0e5f32;
        let r = Vec3::Y;
        let mut rng = Pcg32::seed_from_u64(3);
        let mut d: Vec<f64> = (0..20_001)
            .map(|_| 1.0 - r.dot(sample_phong(r, s, uniform(&mut rng), uniform(&mut rng)).0) as f64)
            .collect();
        d.sort_by(|a, b| a.total_cmp(b));
        let median = d[d.len() / 2];
        let expected = 1.0 - 2f64.powf(-1.0 / (s as f64 + 1.0));
        // The sample median of 20k draws has a relative standard error of about 1 %; f32
        // directions add about 6e-8 absolute on 1 − cos θ ≈ 7e-6 (1 %). 10 % is far from
        // the factor-of-several error of a lobe that collapsed to r or widened.
        assert!(
            (median / expected - 1.0).abs() < 0.1,
            "{median} vs {expected}"
        );
    }

    #[test]
    fn bad_texels_are_rejected_with_their_place() {
        let mut cube = CubeMap::filled(2, Vec3::ONE);
        *cube.get_mut(Face::NegY, 1, 0) = Vec3::new(1.0, f32::NAN, 0.0);
        let e = EnvSampler::new(&cube).unwrap_err();
        assert!(matches!(
            e,
            SamplingError::BadTexel {
                face: Face::NegY,
                x: 1,
                y: 0,
                ..
            }
        ));
        let bad = CubeMap {
            size: 2,
            data: vec![Vec3::ONE; 5],
        };
        assert!(matches!(
            EnvSampler::new(&bad),
            Err(SamplingError::BadCubeLength { len: 5, .. })
        ));
    }

    #[test]
    fn black_environment_samples_uniformly() {
        let sampler = EnvSampler::new(&CubeMap::filled(2, Vec3::ZERO)).unwrap();
        let total = integrate(64, |w| sampler.pdf(w) as f64);
        assert!((total - 1.0).abs() < QUADRATURE_TOL, "{total}");
        let sa = face_solid_angles(2);
        let p = sampler.texel_probability(0) as f64;
        assert!((p - sa[0] / (4.0 * std::f64::consts::PI)).abs() < 1e-6);
    }
}
