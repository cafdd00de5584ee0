//! The sheen layer of `KHR_materials_sheen`: the "Charlie" fibre distribution of Estevez and
//! Kulla (2017) with its visibility term, layered over the metallic-roughness base by albedo
//! scaling (docs/design.md "The glTF model").
//!
//! ```text
//! α = sheenRoughness²                    (clamped below at MIN_ALPHA)
//! D(h) = (2 + 1/α) sin^(1/α)(θ_h) / (2π)
//! l(x) = a / (1 + b x^c) + d x + e       (a … e mixed between their α = 0 and α = 1 fits by (1 − α)²)
//! Λ(cos θ) = exp(l(cos θ))               for cos θ < ½
//!          = exp(2 l(½) − l(1 − cos θ))  otherwise
//! V(v, l) = 1 / ((1 + Λ(n·v) + Λ(n·l)) · 4 n·v n·l)
//! f_sheen = sheenColor · D · V
//! f = f_sheen + f_base · min(1 − max₃(sheenColor) E(n·v), 1 − max₃(sheenColor) E(n·l))
//! ```
//!
//! `E(μ)` is the sheen lobe's directional albedo `∫ D V (n·l) dl` at `n·v = μ`, tabulated by
//! [`super::tables`].

use std::f64::consts::PI;

/// The smallest α of the distribution: at `α → 0` the fibres stand exactly along the normal
/// and `D` becomes a density on the horizon alone, which no quadrature or shader can
/// evaluate. `sheenRoughness` below √MIN_ALPHA ≈ 0.03 behaves as it does; its directional
/// albedo there is below 10⁻³ at every view but the most grazing.
pub const MIN_ALPHA: f64 = 1e-3;

/// `α = max(sheenRoughness², MIN_ALPHA)`, the roughness clamped to [0, 1] (NaN as 1).
pub fn alpha(sheen_roughness: f32) -> f64 {
    let r = if sheen_roughness.is_nan() {
        1.0
    } else {
        sheen_roughness.clamp(0.0, 1.0) as f64
    };
    (r * r).max(MIN_ALPHA)
}

/// The Charlie distribution `D(h)` at `n·h` (any sign: the fibres are symmetric about the
/// horizon, and `sin θ_h` is what counts).
pub fn distribution(alpha: f64, n_dot_h: f64) -> f64 {
    let inv = 1.0 / alpha;
    let sin2 = (1.0 - n_dot_h * n_dot_h).max(0.0);
    (2.0 + inv) * sin2.powf(0.5 * inv) / (2.0 * PI)
}

/// The fit `l(x)` of the specification's visibility (module docs).
fn fit(x: f64, alpha: f64) -> f64 {
    let t = (1.0 - alpha) * (1.0 - alpha);
    let mix = |lo: f64, hi: f64| lo + (hi - lo) * t;
    let a = mix(21.5473, 25.3245);
    let b = mix(3.82987, 3.32435);
    let c = mix(0.19823, 0.16801);
    let d = mix(-1.97760, -1.27393);
    let e = mix(-4.32054, -4.85967);
    a / (1.0 + b * x.powf(c)) + d * x + e
}

/// The sheen's `Λ(cos θ)` (module docs), for `cos θ` ∈ [0, 1].
pub fn lambda(alpha: f64, cos: f64) -> f64 {
    let c = cos.abs();
    if c < 0.5 {
        fit(c, alpha).exp()
    } else {
        (2.0 * fit(0.5, alpha) - fit(1.0 - c, alpha)).exp()
    }
}

/// The sheen visibility `V = 1 / ((1 + Λ(n·v) + Λ(n·l)) 4 n·v n·l)`; zero where `n·l ≤ 0` or
/// `n·v < 0`. Near either horizon Λ grows like e¹⁷, so `V · n·l` stays bounded although `V`
/// alone does not; at `n·v = 0` the product is taken with `n·v` clamped to 10⁻⁶.
pub fn visibility(alpha: f64, n_dot_v: f64, n_dot_l: f64) -> f64 {
    if n_dot_v < 0.0 || n_dot_l <= 0.0 {
        return 0.0;
    }
    let nv = n_dot_v.max(1e-6);
    1.0 / ((1.0 + lambda(alpha, nv) + lambda(alpha, n_dot_l)) * 4.0 * nv * n_dot_l)
}

/// The sheen BRDF without its colour, `D · V`, for unit `n`, `v`, `l`.
pub fn sheen(alpha: f64, n: glam::DVec3, v: glam::DVec3, l: glam::DVec3) -> f64 {
    let (nv, nl) = (n.dot(v), n.dot(l));
    if nl <= 0.0 || nv < 0.0 {
        return 0.0;
    }
    let h = (v + l).normalize_or_zero();
    distribution(alpha, n.dot(h)) * visibility(alpha, nv, nl)
}

/// The base layer's albedo scaling `min(1 − c E(n·v), 1 − c E(n·l))` with `c =
/// max₃(sheenColor)` and the albedos `e_view = E(n·v)`, `e_light = E(n·l)`; clamped to
/// [0, 1] (a sheen colour above 1 would otherwise make the base negative).
pub fn albedo_scaling(max_sheen: f64, e_view: f64, e_light: f64) -> f64 {
    (1.0 - max_sheen * e_view.max(e_light)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The distribution's projected area is one for every α: `∫ D(h) (n·h) dh = (2 + 1/α)
    /// ∫ sin^(1/α + 1) θ cos θ dθ = (2 + 1/α)/(2 + 1/α)`; checked by a midpoint sum in
    /// `u = sin θ` (exact integrand `(2 + k) u^(k+1)`, 20 000 steps).
    #[test]
    fn distribution_is_normalised() {
        for alpha in [MIN_ALPHA, 0.01, 0.25, 0.6, 1.0] {
            let n = 20_000;
            let mut sum = 0.0;
            for i in 0..n {
                let u = (i as f64 + 0.5) / n as f64; // sin θ
                let cos = (1.0 - u * u).sqrt();
                // dω = 2π sin θ dθ, dθ = du / cos θ.
                sum += distribution(alpha, cos) * cos * 2.0 * PI * u / cos / n as f64;
            }
            let tol = if alpha < 0.01 { 2e-2 } else { 1e-3 };
            assert!((sum - 1.0).abs() < tol, "α = {alpha}: {sum}");
        }
    }

    /// The visibility's fit is continuous at cos θ = ½ (where its two branches meet), and
    /// Λ decreases from the horizon to the normal.
    #[test]
    fn lambda_is_continuous_and_decreasing() {
        for alpha in [MIN_ALPHA, 0.3, 1.0] {
            let below = lambda(alpha, 0.5 - 1e-9);
            let above = lambda(alpha, 0.5);
            assert!((below - above).abs() < 1e-6 * above, "{below} {above}");
            let mut last = f64::INFINITY;
            for k in 0..=100 {
                let l = lambda(alpha, k as f64 / 100.0);
                assert!(l <= last * (1.0 + 1e-12), "α = {alpha}, k = {k}");
                last = l;
            }
        }
    }

    #[test]
    fn albedo_scaling_takes_the_darker_direction() {
        assert!((albedo_scaling(0.5, 0.2, 0.4) - 0.8).abs() < 1e-15);
        assert!((albedo_scaling(0.5, 0.4, 0.2) - 0.8).abs() < 1e-15);
        assert_eq!(albedo_scaling(0.0, 0.9, 0.9), 1.0);
        assert_eq!(albedo_scaling(2.0, 0.9, 0.1), 0.0);
    }
}
