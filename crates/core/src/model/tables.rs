//! Directional albedos of the glTF model's lobes, tabulated once per process: what a lobe
//! reflects of a white environment with nothing in the way, as a function of `μ = n·v` and
//! a roughness. The real-time renderer scales its lobes by them (the "split sum": the
//! environment's share comes from the PEMs and the prefiltered lobe, the lobe's energy from
//! here), the sheen layer's albedo scaling reads them (its `E(x)`), and the furnace tests
//! compare against them.
//!
//! Every table has [`TABLE_SIZE`]² nodes on the grid `μ_i = i/(S−1)`, `r_j = j/(S−1)` and
//! is read by bilinear interpolation between nodes ([`lookup`], the twin of the shader's
//! `albedo_lookup`):
//!
//! - **specular** `A(μ, r)`, `B(μ, r)`: the GGX lobe's albedo with Schlick's Fresnel is
//!   `E_spec = F0·A + B` ([`super::ggx`]), `A = ∫ (1 − (1 − v·h)⁵) D V (n·l) dl`,
//!   `B = ∫ (1 − v·h)⁵ D V (n·l) dl`, integrated by sampling the visible normals (the
//!   estimator `G₂/G₁` per sample) at 1024 Hammersley points per node; `r = 0` is the
//!   mirror, exactly `A = 1 − (1 − μ)⁵`, `B = (1 − μ)⁵`;
//! - **diffuse Fresnel** `T(μ) = (1/π) ∫ (1 − v·h)⁵ (n·l) dl` (no roughness: the dielectric
//!   base's Fresnel weight depends on the half vector only): the glTF diffuse lobe of a
//!   white base reflects `1 − (0.04 + 0.96·T(μ))` of a white environment;
//! - **sheen** `E(μ, r_s)`: `∫ D_c V_c (n·l) dl` of the Charlie lobe ([`super::sheen`]) at
//!   sheen roughness `r_s`, by uniform sampling of the hemisphere at 4096 Hammersley points.
//!
//! The node at `μ = 0` is evaluated at `μ = 10⁻⁴` (a view exactly in the tangent plane has no
//! visible normals).

use super::{ggx, sheen};
use glam::DVec3;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// Nodes per side of every table.
pub const TABLE_SIZE: usize = 32;

/// Samples per node of the specular table.
const SPECULAR_SAMPLES: usize = 1024;
/// Samples per entry of the diffuse Fresnel table.
const DIFFUSE_SAMPLES: usize = 16384;
/// Samples per node of the sheen table.
const SHEEN_SAMPLES: usize = 4096;

/// The tables (module docs), each row-major with the roughness as the row: entry
/// `j·TABLE_SIZE + i` holds roughness node j and cosine node i.
#[derive(Clone, Debug, PartialEq)]
pub struct AlbedoTables {
    /// `A(μ, r)`.
    pub specular_a: Vec<f32>,
    /// `B(μ, r)`.
    pub specular_b: Vec<f32>,
    /// `T(μ)`, [`TABLE_SIZE`] entries.
    pub diffuse_fresnel: Vec<f32>,
    /// `E(μ, r_s)`.
    pub sheen: Vec<f32>,
}

/// The `k`-th of `n` points of the Hammersley set in [0, 1)²: `((k + ½)/n, φ₂(k))` with φ₂
/// the base-2 radical inverse.
pub fn hammersley(k: usize, n: usize) -> [f64; 2] {
    let bits = (k as u32).reverse_bits();
    [(k as f64 + 0.5) / n as f64, bits as f64 / 4294967296.0]
}

/// The cosine of node `i` (module docs).
fn node_cosine(i: usize) -> f64 {
    (i as f64 / (TABLE_SIZE - 1) as f64).max(1e-4)
}

/// The roughness of node `j`.
fn node_roughness(j: usize) -> f64 {
    j as f64 / (TABLE_SIZE - 1) as f64
}

/// The view at `n·v = mu` in the local frame (n = +Z).
fn view(mu: f64) -> DVec3 {
    DVec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu)
}

/// `(A, B)` of the GGX lobe at `n·v = mu` and `α` (module docs).
pub fn specular_albedo(mu: f64, alpha: f64, samples: usize) -> (f64, f64) {
    if alpha <= 0.0 {
        let x = (1.0 - mu).powi(5);
        return (1.0 - x, x);
    }
    let v = view(mu);
    let g1 = ggx::masking(alpha, v.z);
    let (mut a, mut b) = (0.0, 0.0);
    for k in 0..samples {
        let h = ggx::sample_visible_normal(alpha, v, hammersley(k, samples));
        let l = 2.0 * v.dot(h) * h - v;
        if l.z <= 0.0 {
            continue;
        }
        let g2 = 1.0 / (1.0 + ggx::lambda(alpha, v.z) + ggx::lambda(alpha, l.z));
        let w = g2 / g1;
        let x = (1.0 - v.dot(h).clamp(0.0, 1.0)).powi(5);
        a += (1.0 - x) * w;
        b += x * w;
    }
    (a / samples as f64, b / samples as f64)
}

/// `T(μ)` (module docs), by cosine-weighted Hammersley samples.
pub fn diffuse_fresnel_weight(mu: f64, samples: usize) -> f64 {
    let v = view(mu);
    let mut sum = 0.0;
    for k in 0..samples {
        let [u1, u2] = hammersley(k, samples);
        let s = u1.sqrt();
        let l = DVec3::new(
            s * (2.0 * PI * u2).cos(),
            s * (2.0 * PI * u2).sin(),
            (1.0 - u1).sqrt(),
        );
        let h = (v + l).normalize();
        sum += (1.0 - v.dot(h).clamp(0.0, 1.0)).powi(5);
    }
    sum / samples as f64
}

/// `E(μ)` of the sheen lobe of `α` (module docs), by uniform hemisphere samples.
pub fn sheen_albedo(mu: f64, alpha: f64, samples: usize) -> f64 {
    let v = view(mu);
    let mut sum = 0.0;
    for k in 0..samples {
        let [u1, u2] = hammersley(k, samples);
        let z = u1;
        let s = (1.0 - z * z).max(0.0).sqrt();
        let l = DVec3::new(s * (2.0 * PI * u2).cos(), s * (2.0 * PI * u2).sin(), z);
        sum += sheen::sheen(alpha, DVec3::Z, v, l) * l.z;
    }
    sum * 2.0 * PI / samples as f64
}

impl AlbedoTables {
    fn compute() -> AlbedoTables {
        use rayon::prelude::*;
        let s = TABLE_SIZE;
        let spec: Vec<(f64, f64)> = (0..s * s)
            .into_par_iter()
            .map(|k| {
                let (j, i) = (k / s, k % s);
                let r = node_roughness(j);
                specular_albedo(node_cosine(i), r * r, SPECULAR_SAMPLES)
            })
            .collect();
        let sheen: Vec<f32> = (0..s * s)
            .into_par_iter()
            .map(|k| {
                let (j, i) = (k / s, k % s);
                let alpha = sheen::alpha(node_roughness(j) as f32);
                sheen_albedo(node_cosine(i), alpha, SHEEN_SAMPLES) as f32
            })
            .collect();
        AlbedoTables {
            specular_a: spec.iter().map(|p| p.0 as f32).collect(),
            specular_b: spec.iter().map(|p| p.1 as f32).collect(),
            diffuse_fresnel: (0..s)
                .map(|i| diffuse_fresnel_weight(node_cosine(i), DIFFUSE_SAMPLES) as f32)
                .collect(),
            sheen,
        }
    }

    /// `(A, B)` at `n·v = mu` and perceptual roughness `r`.
    pub fn specular(&self, mu: f32, roughness: f32) -> (f32, f32) {
        (
            lookup(&self.specular_a, mu, roughness),
            lookup(&self.specular_b, mu, roughness),
        )
    }

    /// What the GGX lobe with Schlick's Fresnel of `f0` reflects of a white environment at
    /// `n·v = mu`: `F0·A + B`.
    pub fn specular_albedo(&self, mu: f32, roughness: f32, f0: glam::Vec3) -> glam::Vec3 {
        let (a, b) = self.specular(mu, roughness);
        f0 * a + glam::Vec3::splat(b)
    }

    /// `T(μ)` by linear interpolation.
    pub fn diffuse_fresnel(&self, mu: f32) -> f32 {
        lookup_row(&self.diffuse_fresnel, mu)
    }

    /// `E(μ)` of the sheen lobe at sheen roughness `r_s`.
    pub fn sheen(&self, mu: f32, sheen_roughness: f32) -> f32 {
        lookup(&self.sheen, mu, sheen_roughness)
    }
}

/// The tables, computed on first use (about a second of two cores) and shared.
pub fn albedo_tables() -> &'static AlbedoTables {
    static TABLES: OnceLock<AlbedoTables> = OnceLock::new();
    TABLES.get_or_init(AlbedoTables::compute)
}

/// Node index and weight of `x` ∈ [0, 1] on the grid `k/(S−1)`.
fn cell(x: f32) -> (usize, f32) {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) } * (TABLE_SIZE - 1) as f32;
    let k = (x.floor() as usize).min(TABLE_SIZE - 2);
    (k, x - k as f32)
}

/// A one-row table at `mu` (linear interpolation between nodes).
pub fn lookup_row(row: &[f32], mu: f32) -> f32 {
    let (i, t) = cell(mu);
    row[i] * (1.0 - t) + row[i + 1] * t
}

/// A table at (`mu`, `roughness`) by bilinear interpolation between its nodes (the twin of
/// the shader's `albedo_lookup`).
pub fn lookup(table: &[f32], mu: f32, roughness: f32) -> f32 {
    let (j, tr) = cell(roughness);
    let s = TABLE_SIZE;
    let lo = lookup_row(&table[j * s..(j + 1) * s], mu);
    let hi = lookup_row(&table[(j + 1) * s..(j + 2) * s], mu);
    lo * (1.0 - tr) + hi * tr
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Midpoint sums over the hemisphere of `l` in (θ, φ), an integrator independent of the
    /// tables' sampling.
    fn brute(nt: usize, np: usize, f: impl Fn(DVec3) -> f64) -> f64 {
        let (dt, dp) = (0.5 * PI / nt as f64, 2.0 * PI / np as f64);
        let mut sum = 0.0;
        for i in 0..nt {
            let t = (i as f64 + 0.5) * dt;
            for j in 0..np {
                let p = (j as f64 + 0.5) * dp;
                let l = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                sum += f(l) * t.sin() * dt * dp;
            }
        }
        sum
    }

    /// The specular albedo against a brute-force quadrature of `F D V (n·l)` on a
    /// 1500 × 360 grid, at roughness where that grid resolves the lobe (α ≥ 0.06: at least
    /// ten θ steps across it). Tolerance 2·10⁻³ absolute: the tables' 1024 samples per node
    /// give errors near 10⁻⁴, the grid a few 10⁻⁴ at the narrowest lobe.
    #[test]
    fn specular_albedo_matches_quadrature() {
        for (mu, r) in [
            (1.0, 0.25),
            (0.5, 0.5),
            (0.2, 0.75),
            (0.05, 1.0),
            (0.8, 0.9),
        ] {
            let alpha: f64 = r * r;
            let (a, b) = specular_albedo(mu, alpha, SPECULAR_SAMPLES);
            let v = view(mu);
            let f = |l: DVec3, f0: f64| {
                let h = (v + l).normalize();
                let x = (1.0 - v.dot(h)).powi(5);
                (f0 + (1.0 - f0) * x) * ggx::specular(alpha, DVec3::Z, v, l) * l.z
            };
            for f0 in [0.04, 1.0] {
                let want = brute(1500, 360, |l| f(l, f0));
                let got = f0 * a + b;
                assert!(
                    (got - want).abs() < 2e-3,
                    "μ = {mu}, r = {r}, F0 = {f0}: {got} against {want}"
                );
            }
        }
    }

    /// A white furnace of the lobe alone: with F ≡ 1 the albedo is `∫ D V cos = A + B`,
    /// at most 1 and 1 at normal incidence for a smooth lobe (no energy lost to masking),
    /// decreasing with roughness at views up to 75° (single scattering loses more as the
    /// microsurface gets rougher). At grazing views it is not monotone: at μ = 0.032 it
    /// rises from 0.8918 at r = 0.16 to 0.8932 at r = 0.19 (both confirmed with 65 536
    /// samples), so those views are left out of the order check. 2·10⁻³: the sampling
    /// error of 1024 samples per node.
    #[test]
    fn specular_albedo_loses_energy_with_roughness_only() {
        let t = albedo_tables();
        for i in 0..TABLE_SIZE {
            let mu = i as f32 / (TABLE_SIZE - 1) as f32;
            let mut last = f32::INFINITY;
            for j in 0..TABLE_SIZE {
                let r = j as f32 / (TABLE_SIZE - 1) as f32;
                let (a, b) = t.specular(mu, r);
                let e = a + b;
                assert!(e <= 1.0 + 2e-3, "μ = {mu}, r = {r}: {e}");
                if mu >= 0.25 {
                    assert!(e <= last + 2e-3, "μ = {mu}, r = {r}: {e} after {last}");
                }
                last = e;
            }
        }
        let (a, b) = t.specular(1.0, 0.0);
        assert!((a + b - 1.0).abs() < 1e-6);
        // The mirror's Fresnel at normal incidence: A = 1, B = 0.
        assert!((a - 1.0).abs() < 1e-6 && b.abs() < 1e-6);
    }

    /// `T(μ)` against the quadrature, and its values at the ends known on paper: at normal
    /// view `h` leans half-way from n to l, `T(1) = (1/π)∫ (1 − cos(θ/2))⁵ cos θ dω`, computed
    /// here by a 1-D sum in θ.
    #[test]
    fn diffuse_fresnel_matches_quadrature() {
        for mu in [1.0, 0.6, 0.1] {
            let v = view(mu);
            let want = brute(1000, 360, |l| {
                let h = (v + l).normalize();
                (1.0 - v.dot(h)).powi(5) * l.z / PI
            });
            let got = diffuse_fresnel_weight(mu, DIFFUSE_SAMPLES);
            assert!((got - want).abs() < 1e-4, "μ = {mu}: {got} against {want}");
        }
        let n = 100_000;
        let mut one = 0.0;
        for k in 0..n {
            let t = (k as f64 + 0.5) * 0.5 * PI / n as f64;
            one += (1.0 - (0.5 * t).cos()).powi(5) * t.cos() * 2.0 * t.sin() * 0.5 * PI / n as f64;
        }
        assert!((diffuse_fresnel_weight(1.0, DIFFUSE_SAMPLES) - one).abs() < 1e-5);
    }

    /// The sheen albedo against the quadrature at sheen roughness where the grid resolves
    /// the lobe, and at most 1 wherever the view is not grazing (μ ≥ 0.1; the Charlie
    /// visibility keeps the layer energy-conserving there, the reason the specification
    /// prefers it). At grazing views of the smoothest sheens the fit gains energy: at
    /// μ = 10⁻⁴ and α = 10⁻³ the albedo is 5.8, which the albedo scaling clamps to a black
    /// base ([`sheen::albedo_scaling`]).
    #[test]
    fn sheen_albedo_matches_quadrature_and_conserves_energy() {
        for (mu, r) in [(1.0f64, 0.5f32), (0.5, 1.0), (0.1, 0.7), (0.9, 0.3)] {
            let alpha = sheen::alpha(r);
            let v = view(mu);
            let want = brute(1500, 360, |l| sheen::sheen(alpha, DVec3::Z, v, l) * l.z);
            let got = sheen_albedo(mu, alpha, SHEEN_SAMPLES);
            assert!(
                (got - want).abs() < 2e-3 + 0.01 * want,
                "μ = {mu}, r = {r}: {got} against {want}"
            );
        }
        let t = albedo_tables();
        for (k, &e) in t.sheen.iter().enumerate() {
            let mu = node_cosine(k % TABLE_SIZE);
            assert!(e >= 0.0, "node {k}: {e}");
            assert!(
                mu < 0.1 || e <= 1.0,
                "μ = {mu}, r node {}: {e}",
                k / TABLE_SIZE
            );
        }
    }

    /// Lookups hit the nodes exactly and interpolate linearly between them.
    #[test]
    fn lookup_is_bilinear_on_the_nodes() {
        let s = TABLE_SIZE;
        let table: Vec<f32> = (0..s * s)
            .map(|k| (k / s) as f32 * 10.0 + (k % s) as f32)
            .collect();
        let at = |i: usize| i as f32 / (s - 1) as f32;
        assert_eq!(lookup(&table, at(3), at(5)), 53.0);
        assert_eq!(lookup(&table, 1.0, 1.0), ((s - 1) * 10 + s - 1) as f32);
        let mid = lookup(&table, 0.5 * (at(3) + at(4)), at(5));
        assert!((mid - 53.5).abs() < 1e-4, "{mid}");
        assert_eq!(lookup(&table, -1.0, f32::NAN), 0.0);
    }
}
