//! The unshadowed GGX lobe of the regions method for glTF materials: the environment
//! prefiltered once per environment for a ladder of roughness values, one MIP level each, so
//! that one trilinear cube lookup at a fractional level answers any roughness a texture
//! gives a pixel (the "split sum": Karis 2013; the lobe's energy comes from the directional
//! albedo tables, [`crate::model::tables`]).
//!
//! **Levels.** Level k has faces of `R_k = R_0 / 2^k` texels (`R_0` the environment's face,
//! at most [`MAX_FACE`]) and holds the lobe of `α_k = `[`TEXELS_ALPHA`]`/R_k`, so that every
//! level resolves its lobe by the same number of texels (the lobe's full width at half
//! maximum, about `2.6α` radians, spans 5.5 texels of `2/R_k` radians); the last level (at
//! most faces of 4) holds `r = 1`. Roughness below level 0's is read between the environment
//! itself (the mirror, `r = 0`) and level 0, linearly in r ([`GgxCube::level`]).
//!
//! **Prefiltering** (Křivánek and Colbert 2008, filtered importance sampling): with the
//! split-sum assumption `n = v = r`, texel r of level k is
//! `Σ_j L(l_j) (r·l_j) / Σ_j (r·l_j)` over [`SAMPLES`] directions `l_j` reflected about
//! microfacet normals drawn from `D(h)(n·h)` on a Hammersley set; each sample reads the
//! environment's box-filtered MIP chain at the level whose texels are as large as the
//! sample's share of the lobe, `Ω_j = 1/(SAMPLES · pdf(l_j))` with `pdf = D/4`, so that few
//! samples integrate the lobe without aliasing bright texels. A constant environment stays
//! constant to rounding (the weights are normalised).

use super::glossy::downsample;
use crate::cube::{Face, Rgb};
use crate::model::{ggx, tables::hammersley};
use crate::pem::sample_bilinear_seamless;
use crate::CubeMap;
use glam::Vec3;
use rayon::prelude::*;

/// The largest face of the prefiltered cube's first level.
pub const MAX_FACE: usize = 128;
/// The smallest face of its last level.
pub const MIN_FACE: usize = 4;
/// `α_k · R_k` of every level (module docs).
pub const TEXELS_ALPHA: f64 = 4.24;
/// Importance samples per prefiltered texel.
pub const SAMPLES: usize = 256;

/// The environment prefiltered with the GGX lobe at a ladder of roughness values (module
/// docs).
#[derive(Clone, Debug, PartialEq)]
pub struct GgxCube {
    /// Level 0 (the sharpest lobe) first, faces halving.
    pub levels: Vec<CubeMap>,
    /// The perceptual roughness of each level, increasing; the last is 1.
    pub roughness: Vec<f32>,
}

/// The roughness level `k` of a cube whose first level has faces of `face` texels holds.
pub fn level_roughness(face: usize) -> f32 {
    ((TEXELS_ALPHA / face as f64).sqrt() as f32).min(1.0)
}

/// `cube` and its box-filtered MIP chain down to 1 × 1 (each level keeps `Σ L Ω`).
fn mip_chain(cube: &CubeMap) -> Vec<CubeMap> {
    let mut chain = vec![cube.clone()];
    let mut size = cube.size;
    while size > 1 && size.is_power_of_two() {
        size /= 2;
        chain.push(downsample(cube, size));
    }
    chain
}

/// The chain read at fractional level `lod` (clamped to it): seamless bilinear within the
/// two nearest levels, blended linearly.
fn sample_chain(chain: &[CubeMap], d: Vec3, lod: f32) -> Rgb {
    let top = (chain.len() - 1) as f32;
    let lod = lod.clamp(0.0, top);
    let k = lod.floor() as usize;
    let t = lod - k as f32;
    let a = sample_bilinear_seamless(&chain[k], d);
    if t <= 0.0 || k + 1 >= chain.len() {
        return a;
    }
    a.lerp(sample_bilinear_seamless(&chain[k + 1], d), t)
}

/// A microfacet normal of the GGX distribution `D(h)(n·h)` about +Z from two uniform
/// numbers: `cos² θ_h = (1 − u₁)/(1 + (α² − 1)u₁)`, `φ = 2πu₂`.
fn sample_normal(alpha: f64, u: [f64; 2]) -> glam::DVec3 {
    let a2 = alpha * alpha;
    let cos2 = ((1.0 - u[0]) / (1.0 + (a2 - 1.0) * u[0])).clamp(0.0, 1.0);
    let (c, s) = (cos2.sqrt(), (1.0 - cos2).sqrt());
    let phi = 2.0 * std::f64::consts::PI * u[1];
    glam::DVec3::new(s * phi.cos(), s * phi.sin(), c)
}

/// An orthonormal basis `(t, b)` completing the unit vector `n` (Duff et al. 2017).
fn basis(n: glam::DVec3) -> (glam::DVec3, glam::DVec3) {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        glam::DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        glam::DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Level `face` of the cube: the lobe of `roughness` at every texel centre (module docs).
fn prefilter_level(chain: &[CubeMap], face: usize, roughness: f32) -> CubeMap {
    let alpha = ggx::alpha(roughness).max(1e-6);
    let texel0 = 4.0 * std::f64::consts::PI / (6.0 * (chain[0].size * chain[0].size) as f64);
    // The lobe's samples in the local frame, with the source level each reads.
    let samples: Vec<(glam::DVec3, f32)> = (0..SAMPLES)
        .filter_map(|k| {
            let h = sample_normal(alpha, hammersley(k, SAMPLES));
            let l = 2.0 * h.z * h - glam::DVec3::Z;
            if l.z <= 0.0 {
                return None;
            }
            let pdf = ggx::distribution(alpha, h.z) / 4.0;
            let omega = 1.0 / (SAMPLES as f64 * pdf);
            let lod = (0.5 * (omega / texel0).log2() + 1.0).max(0.0) as f32;
            Some((l, lod))
        })
        .collect();
    let n = face * face;
    let data = (0..6 * n)
        .into_par_iter()
        .map(|i| {
            let f = Face::ALL[i / n];
            let (x, y) = ((i % n) % face, (i % n) / face);
            let r = f
                .direction(
                    crate::cube::texel_centre(x, face),
                    crate::cube::texel_centre(y, face),
                )
                .normalize()
                .as_dvec3();
            let (t, b) = basis(r);
            let (mut sum, mut weight) = (glam::DVec3::ZERO, 0.0f64);
            for &(l, lod) in &samples {
                let d = (t * l.x + b * l.y + r * l.z).as_vec3();
                sum += sample_chain(chain, d, lod).as_dvec3() * l.z;
                weight += l.z;
            }
            if weight > 0.0 {
                (sum / weight).as_vec3()
            } else {
                Rgb::ZERO
            }
        })
        .collect();
    CubeMap { size: face, data }
}

impl GgxCube {
    /// The ladder of `env` (module docs).
    pub fn new(env: &CubeMap) -> GgxCube {
        let chain = mip_chain(env);
        let first = env.size.clamp(1, MAX_FACE);
        let mut faces = vec![first];
        while let Some(&f) = faces.last() {
            if f / 2 < MIN_FACE || level_roughness(f) >= 1.0 {
                break;
            }
            faces.push(f / 2);
        }
        let mut roughness: Vec<f32> = faces.iter().map(|&f| level_roughness(f)).collect();
        if let Some(last) = roughness.last_mut() {
            *last = 1.0;
        }
        let levels = faces
            .iter()
            .zip(&roughness)
            .map(|(&f, &r)| prefilter_level(&chain, f, r))
            .collect();
        GgxCube { levels, roughness }
    }

    /// Where roughness `r` reads the ladder: `(k, t)` for `(1 − t)·level k + t·level k+1`,
    /// or `k = None` for `(1 − t)·environment + t·level 0` below level 0's roughness
    /// (linear in r between the ladder's roughness values).
    pub fn level(&self, r: f32) -> (Option<usize>, f32) {
        let r = if r.is_nan() { 1.0 } else { r.clamp(0.0, 1.0) };
        let first = self.roughness[0];
        if r < first {
            return (None, r / first);
        }
        let k = self
            .roughness
            .partition_point(|&x| x <= r)
            .saturating_sub(1)
            .min(self.roughness.len() - 1);
        if k + 1 >= self.roughness.len() {
            return (Some(k), 0.0);
        }
        let (a, b) = (self.roughness[k], self.roughness[k + 1]);
        (Some(k), ((r - a) / (b - a)).clamp(0.0, 1.0))
    }

    /// The fractional MIP level of roughness `r` (for `r` ≥ level 0's), as the shader's
    /// trilinear lookup takes it; below level 0, 0 (and [`GgxCube::level`] says how much of
    /// the environment itself to blend in).
    pub fn mip(&self, r: f32) -> f32 {
        match self.level(r) {
            (None, _) => 0.0,
            (Some(k), t) => k as f32 + t,
        }
    }

    /// `U(r_dir)` of roughness `r`: the CPU twin of the shader's lookup (seamless
    /// bilinear within levels, linear between them, as Vulkan's trilinear cube sampling;
    /// the environment's own texel along `d` at `r = 0`).
    pub fn sample(&self, env: &CubeMap, d: Vec3, r: f32) -> Rgb {
        match self.level(r) {
            (None, t) => {
                let mirror = env.sample_nearest(d);
                mirror.lerp(sample_bilinear_seamless(&self.levels[0], d), t)
            }
            (Some(k), t) => {
                let a = sample_bilinear_seamless(&self.levels[k], d);
                if t <= 0.0 || k + 1 >= self.levels.len() {
                    return a;
                }
                a.lerp(sample_bilinear_seamless(&self.levels[k + 1], d), t)
            }
        }
    }

    /// Bytes of the ladder in RGBA16F.
    pub fn bytes(&self) -> u64 {
        self.levels
            .iter()
            .map(|l| 6 * (l.size * l.size) as u64 * 8)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant environment prefilters to itself at every level (the weights are
    /// normalised), and the ladder's faces halve down to its last level at r = 1.
    #[test]
    fn constant_environment_stays_constant() {
        let env = CubeMap::filled(32, Rgb::new(0.5, 1.0, 2.0));
        let g = GgxCube::new(&env);
        let faces: Vec<usize> = g.levels.iter().map(|l| l.size).collect();
        assert_eq!(faces, [32, 16, 8, 4]);
        assert_eq!(*g.roughness.last().unwrap(), 1.0);
        assert!(g.roughness.windows(2).all(|w| w[0] < w[1]));
        for l in &g.levels {
            for c in &l.data {
                assert!(
                    (*c - Rgb::new(0.5, 1.0, 2.0)).abs().max_element() < 1e-5,
                    "{c}"
                );
            }
        }
    }

    /// The prefiltered lobe of one bright texel against the lobe it should be: at the
    /// roughest level the response along a direction θ from the texel follows
    /// `D(cos(θ/2))·cos θ`, normalised — checked as ratios at three angles against the
    /// directly evaluated lobe of the level's roughness (filtered importance sampling blurs
    /// the lobe by about one source texel, hence 15 %).
    #[test]
    fn a_bright_texel_spreads_into_the_ggx_lobe() {
        let size = 32;
        let mut env = CubeMap::filled(size, Rgb::ZERO);
        // The four texels at the centre of +Z: a small source along +Z.
        for (x, y) in [(15, 15), (16, 15), (15, 16), (16, 16)] {
            *env.get_mut(Face::PosZ, x, y) = Rgb::splat(1.0);
        }
        let g = GgxCube::new(&env);
        let k = g.levels.len() - 2;
        let alpha = ggx::alpha(g.roughness[k]);
        let at = |theta: f64| {
            let d = Vec3::new(theta.sin() as f32, 0.0, theta.cos() as f32);
            sample_bilinear_seamless(&g.levels[k], d).x as f64
        };
        let centre = at(0.0);
        for theta in [0.3, 0.6, 0.9] {
            let want = ggx::reflected_lobe(alpha, theta) / ggx::reflected_lobe(alpha, 0.0);
            let got = at(theta) / centre;
            assert!(
                (got - want).abs() < 0.15 * want.max(0.05),
                "r = {}, θ = {theta}: {got} against {want}",
                g.roughness[k]
            );
        }
    }

    #[test]
    fn levels_interpolate_in_roughness() {
        let g = GgxCube {
            levels: vec![CubeMap::filled(4, Rgb::ZERO); 3],
            roughness: vec![0.2, 0.5, 1.0],
        };
        assert_eq!(g.level(0.0), (None, 0.0));
        assert_eq!(g.level(0.1), (None, 0.5));
        assert_eq!(g.level(0.2), (Some(0), 0.0));
        assert!((g.level(0.35).1 - 0.5).abs() < 1e-6 && g.level(0.35).0 == Some(0));
        assert_eq!(g.level(1.0), (Some(2), 0.0));
        assert!((g.mip(0.75) - 1.5).abs() < 1e-6);
    }
}
