//! The shading models in one place, used by every renderer (docs/design.md "The shading
//! model" and "The glTF model").
//!
//! - **Phong** (the paper's model, `model = "phong"`): this module. At a surface point with
//!   normal n and mirrored view direction r, the glossy term is
//!   `ks · ∫_{n·ω>0} L(ω) V(ω) K_s(r, ω) dω` with `K_s(r, ω) = (s+1)/(2π) · max(0, r·ω)^s` and
//!   `s = 1/(1 − g)`; `g = 1` is a perfect mirror. `K_s` integrates to exactly 1 over the
//!   sphere, so under a constant environment `L ≡ 1` with nothing in the way the glossy term
//!   is `ks · H_s(n·r)`, the lobe's fraction above the horizon ([`horizon_fraction`]).
//! - **glTF metallic-roughness with sheen** (`model = "gltf"`, the default of glTF assets):
//!   [`pbr`] (the BRDF of a point), [`ggx`] (the microfacet specular), [`sheen`] (the fibre
//!   layer) and [`tables`] (their directional albedos).

pub mod ggx;
pub mod pbr;
pub mod sheen;
pub mod tables;

use std::f64::consts::PI;

/// The glossy lobe of a material: a normalised Phong lobe or the perfect mirror.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lobe {
    /// `K_s` with exponent `s ≥ 1` (`g < 1`).
    Phong {
        /// The exponent `s = 1/(1 − g)`.
        exponent: f64,
    },
    /// The perfect mirror (`g = 1`): all of the glossy weight along r.
    Mirror,
}

impl Lobe {
    /// The lobe of glossiness `g` ∈ [0, 1]: `s = 1/(1 − g)`, the mirror at `g ≥ 1`. Values
    /// below 0 (and NaN) are treated as 0, the widest lobe.
    pub fn from_gloss(g: f32) -> Lobe {
        let g = if g.is_nan() { 0.0 } else { g.max(0.0) };
        if g >= 1.0 {
            Lobe::Mirror
        } else {
            Lobe::Phong {
                exponent: 1.0 / (1.0 - g as f64),
            }
        }
    }

    /// The exponent, `f64::INFINITY` for the mirror.
    pub fn exponent(self) -> f64 {
        match self {
            Lobe::Phong { exponent } => exponent,
            Lobe::Mirror => f64::INFINITY,
        }
    }
}

/// `K_s(r, ω)` for `cos = r·ω`: `(s+1)/(2π) · max(0, cos)^s`.
pub fn phong_lobe(s: f64, cos: f64) -> f64 {
    if cos <= 0.0 {
        0.0
    } else {
        (s + 1.0) / (2.0 * PI) * cos.powf(s)
    }
}

/// `H_s(μ) = ∫_{n·ω>0} K_s(r, ω) dω` for `μ = n·r` ∈ [0, 1]: the fraction of the lobe about
/// r that lies above the plane of n (1 at `μ = 1`, ½ at `μ = 0`).
///
/// On the circle of directions at angle θ from r (parametrised by φ about r), `n·ω =
/// μ cos θ + √(1−μ²) sin θ cos φ`, which is positive for `cos φ > −cot θ_r cot θ`, a fraction
/// `acos(c)/π` of the circle (clamped to [0, 1]). With `w = cos^{s+1} θ` the lobe's measure
/// becomes `dw` on [0, 1], so `H_s(μ) = ∫_0^1 frac(θ(w)) dw`, integrated here by Simpson's
/// rule on 4096 intervals (error below 10⁻⁵ for every s ≥ 1 at the kink of frac).
pub fn horizon_fraction(s: f64, mu: f64) -> f64 {
    let mu = mu.clamp(0.0, 1.0);
    if mu >= 1.0 {
        return 1.0;
    }
    let sin_r = (1.0 - mu * mu).sqrt();
    let frac = |w: f64| -> f64 {
        // cos θ = w^(1/(s+1)).
        let c = w.max(0.0).powf(1.0 / (s + 1.0)).min(1.0);
        let st = (1.0 - c * c).max(0.0).sqrt();
        // n·ω > 0 ⟺ cos φ > −μ c / (sin_r st).
        let den = sin_r * st;
        if den <= 0.0 {
            return if mu * c > 0.0 { 1.0 } else { 0.5 };
        }
        let x = -(mu * c) / den;
        if x <= -1.0 {
            1.0
        } else if x >= 1.0 {
            0.0
        } else {
            x.acos() / PI
        }
    };
    const STEPS: usize = 4096;
    let h = 1.0 / STEPS as f64;
    let mut sum = frac(0.0) + frac(1.0);
    for k in 1..STEPS {
        let w = k as f64 * h;
        sum += if k % 2 == 1 { 4.0 } else { 2.0 } * frac(w);
    }
    sum * h / 3.0
}

/// Entries of a [`HorizonTable`].
pub const HORIZON_TABLE_LEN: usize = 64;

/// `H_s` tabulated at `t = √μ = k / (LEN − 1)`, k = 0 … LEN − 1, for linear interpolation
/// in `t` (the square root spreads the entries where a narrow lobe's fraction changes, near
/// grazing reflection). The renderer uploads it with each material; [`HorizonTable::lookup`]
/// is the twin of the shader's lookup.
#[derive(Clone, Debug, PartialEq)]
pub struct HorizonTable {
    /// `H_s((k/(LEN−1))²)`.
    pub values: [f32; HORIZON_TABLE_LEN],
}

impl HorizonTable {
    /// The table of `lobe` (all ones for the mirror, which is never cut: `n·r ≥ 0`).
    pub fn new(lobe: Lobe) -> HorizonTable {
        let mut values = [1.0f32; HORIZON_TABLE_LEN];
        if let Lobe::Phong { exponent } = lobe {
            for (k, v) in values.iter_mut().enumerate() {
                let t = k as f64 / (HORIZON_TABLE_LEN - 1) as f64;
                *v = horizon_fraction(exponent, t * t) as f32;
            }
        }
        HorizonTable { values }
    }

    /// `H_s(μ)` by linear interpolation in `t = √μ`.
    pub fn lookup(&self, mu: f32) -> f32 {
        let x = mu.clamp(0.0, 1.0).sqrt() * (HORIZON_TABLE_LEN - 1) as f32;
        let k = (x.floor() as usize).min(HORIZON_TABLE_LEN - 2);
        let t = x - k as f32;
        self.values[k] * (1.0 - t) + self.values[k + 1] * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gloss_maps_to_exponent_and_mirror() {
        assert_eq!(Lobe::from_gloss(0.0), Lobe::Phong { exponent: 1.0 });
        assert_eq!(
            Lobe::from_gloss(0.9).exponent(),
            1.0 / (1.0 - 0.9f32 as f64)
        );
        assert_eq!(Lobe::from_gloss(1.0), Lobe::Mirror);
        assert_eq!(Lobe::from_gloss(-1.0), Lobe::Phong { exponent: 1.0 });
    }

    /// The lobe integrates to 1 over the sphere: ∫ (s+1)/(2π) cos^s θ · 2π sin θ dθ = 1.
    #[test]
    fn phong_lobe_is_normalised() {
        for s in [1.0, 10.0, 100.0] {
            let steps = 200_000;
            let h = (PI / 2.0) / steps as f64;
            let sum: f64 = (0..steps)
                .map(|k| {
                    let t = (k as f64 + 0.5) * h;
                    phong_lobe(s, t.cos()) * 2.0 * PI * t.sin() * h
                })
                .sum();
            assert!((sum - 1.0).abs() < 1e-6, "s = {s}: {sum}");
        }
    }

    /// Known values on paper: H = 1 at normal reflection (the whole lobe is above) and ½ at
    /// grazing reflection (the plane halves a lobe symmetric about r), for any s; in between,
    /// an independent brute-force count over a θ/φ grid about r.
    #[test]
    fn horizon_fraction_known_values() {
        for s in [1.0, 2.0, 10.0, 100.0, 1000.0] {
            assert!((horizon_fraction(s, 1.0) - 1.0).abs() < 1e-9);
            assert!((horizon_fraction(s, 0.0) - 0.5).abs() < 1e-4, "s = {s}");
        }
        // Brute force: a fine θ/φ grid about r, counting n·ω > 0.
        for (s, mu) in [(1.0, 0.3), (10.0, 0.2), (100.0, 0.05), (2.0, 0.7)] {
            let sin_r = (1.0f64 - mu * mu).sqrt();
            let (nt, np) = (4000, 720);
            let mut sum = 0.0;
            for i in 0..nt {
                let t = (i as f64 + 0.5) * (PI / 2.0) / nt as f64;
                let k = phong_lobe(s, t.cos()) * t.sin() * (PI / 2.0) / nt as f64;
                let mut above = 0;
                for j in 0..np {
                    let p = (j as f64 + 0.5) * 2.0 * PI / np as f64;
                    if mu * t.cos() + sin_r * t.sin() * p.cos() > 0.0 {
                        above += 1;
                    }
                }
                sum += k * 2.0 * PI * above as f64 / np as f64;
            }
            let h = horizon_fraction(s, mu);
            assert!(
                (h - sum).abs() < 2e-3,
                "s = {s}, μ = {mu}: {h} against {sum}"
            );
        }
    }

    #[test]
    fn table_interpolates_within_a_thousandth() {
        for s in [1.0, 20.0, 1000.0] {
            let table = HorizonTable::new(Lobe::Phong { exponent: s });
            for k in 0..50 {
                let mu = (k as f64 + 0.37) / 50.0;
                let exact = horizon_fraction(s, mu);
                let got = table.lookup(mu as f32) as f64;
                // 64 entries in √μ: the interpolation error of a function that bends over
                // Δμ ≈ 1/√s stays below 1 % of the fraction at s = 1000 (the furnace's
                // tolerance), a thousandth for the wide lobes.
                let tol = if s > 100.0 { 1e-2 } else { 1e-3 };
                assert!(
                    (got - exact).abs() < tol,
                    "s = {s}, μ = {mu}: {got} vs {exact}"
                );
            }
        }
    }
}
