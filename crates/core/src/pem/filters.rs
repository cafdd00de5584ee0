//! The 5-tap low-pass filters applied between MIP levels (paper §4 "Implementation" and §5
//! "Filter Quality"), and the fitted filter found by `pemlight lobes --fit`.

/// The symmetric 5-tap filter `[w2, w1, w0, w1, w2]` (normalised) found by minimising the
/// maximum over `s ∈ [1, 1000]` and both calibration impulses (face centre, cube corner) of
/// the lobe error `E(s) = ∫|K_s − K̃_λ(s)| dω` ([`crate::pem::calibrate`]), with solid-angle
/// weighting on 128² faces, by Nelder–Mead from the square-root-cosine filter. Regenerate with
///
/// ```text
/// cargo run --release -p pemlight -- lobes --face 128 --fit --weighting solid-angle
/// ```
///
/// which prints the taps to paste here (`fit-result` in its table).
///
/// Finding: it beats the four filtering filters of the paper on that maximum on 128² faces
/// (0.347 against 0.385 for the best of them), but not the plain MIP pyramid (`none`,
/// 0.340): under this metric the worst case is the blend between the sharp level 0 and a
/// level 1 that any 5-tap filter has already widened, and a grid search over the two ratios
/// (32² faces, both weightings) finds no single symmetric set better than `none`. Taps chosen
/// per level (none at the fine levels, a wide filter at the coarse ones) would be needed.
pub const FITTED_TAPS: [f32; 5] = [
    0.000_598_882_97,
    0.464_827_9,
    0.069_146_44,
    0.464_827_9,
    0.000_598_882_97,
];

/// A filter of the pyramid (command-line `--filter` / `--filters`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FilterKind {
    /// `[0, 0, 1, 0, 0]`: the plain MIP pyramid ("MIP map only" in the paper's Fig. 4).
    None,
    /// `exp(−k²/(2σ²))` for `k = −2..=2`, normalised; `σ` in texels of the level filtered.
    Gauss {
        /// Standard deviation in texels; the default is 1.
        sigma: f32,
    },
    /// All taps `1/5`.
    Box,
    /// `cos(a)` for `a ∈ {−60°, −30°, 0°, 30°, 60°}`, normalised (paper §4).
    Cos,
    /// `√cos(a)` for the same angles, normalised: the paper's choice.
    SqrtCos,
    /// [`FITTED_TAPS`].
    Fitted,
}

/// Default `σ` of `gauss` without a value, in texels.
const DEFAULT_GAUSS_SIGMA: f32 = 1.0;

/// The angles of the cosine-based filters, degrees (paper §4).
const COS_ANGLES_DEG: [f32; 5] = [-60.0, -30.0, 0.0, 30.0, 60.0];

/// A `--filter` value that is not a known filter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterParseError {
    /// Not one of the names.
    #[error("{flag}: unknown filter '{name}' (expected none, gauss, box, cos, sqrtcos, fitted)")]
    Unknown { flag: &'static str, name: String },
    /// `gauss:SIGMA` with a σ that is not a positive finite number.
    #[error(
        "{flag}: bad sigma '{value}' in '{name}' (expected gauss:SIGMA with SIGMA > 0 texels)"
    )]
    BadSigma {
        flag: &'static str,
        name: String,
        value: String,
    },
}

impl FilterParseError {
    /// The same error reported against another flag (e.g. `--filters`).
    pub fn with_flag(self, flag: &'static str) -> FilterParseError {
        match self {
            FilterParseError::Unknown { name, .. } => FilterParseError::Unknown { flag, name },
            FilterParseError::BadSigma { name, value, .. } => {
                FilterParseError::BadSigma { flag, name, value }
            }
        }
    }
}

impl std::str::FromStr for FilterKind {
    type Err = FilterParseError;

    /// Parses `none`, `gauss`, `gauss:SIGMA`, `box`, `cos`, `sqrtcos` or `fitted`
    /// (case-insensitive); the error names `--filter`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let name = s.trim().to_ascii_lowercase();
        let unknown = || FilterParseError::Unknown {
            flag: "--filter",
            name: s.to_string(),
        };
        if let Some(value) = name.strip_prefix("gauss:") {
            return match value.parse::<f32>() {
                Ok(sigma) if sigma.is_finite() && sigma > 0.0 => Ok(FilterKind::Gauss { sigma }),
                _ => Err(FilterParseError::BadSigma {
                    flag: "--filter",
                    name: s.to_string(),
                    value: value.to_string(),
                }),
            };
        }
        match name.as_str() {
            "none" => Ok(FilterKind::None),
            "gauss" => Ok(FilterKind::Gauss {
                sigma: DEFAULT_GAUSS_SIGMA,
            }),
            "box" => Ok(FilterKind::Box),
            "cos" => Ok(FilterKind::Cos),
            "sqrtcos" => Ok(FilterKind::SqrtCos),
            "fitted" => Ok(FilterKind::Fitted),
            _ => Err(unknown()),
        }
    }
}

impl std::fmt::Display for FilterKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// `v / Σ v`.
fn normalised(v: [f32; 5]) -> [f32; 5] {
    let sum: f32 = v.iter().sum();
    v.map(|x| x / sum)
}

impl FilterKind {
    /// The five filters of the paper's study (Figs. 4, 5): MIP only, Gauss (σ = 1), box,
    /// cosine, square-root cosine.
    pub const ALL_PAPER: [FilterKind; 5] = [
        FilterKind::None,
        FilterKind::Gauss {
            sigma: DEFAULT_GAUSS_SIGMA,
        },
        FilterKind::Box,
        FilterKind::Cos,
        FilterKind::SqrtCos,
    ];

    /// The paper's five and the fitted filter (`--filters all`).
    pub const ALL: [FilterKind; 6] = [
        FilterKind::None,
        FilterKind::Gauss {
            sigma: DEFAULT_GAUSS_SIGMA,
        },
        FilterKind::Box,
        FilterKind::Cos,
        FilterKind::SqrtCos,
        FilterKind::Fitted,
    ];

    /// The normalised taps `t_0..t_4` (they sum to 1 up to rounding). A Gauss with `σ ≤ 0` or a
    /// non-finite σ (only constructible directly, never parsed) gives the `none` taps, the
    /// limit σ → 0.
    pub fn taps(&self) -> [f32; 5] {
        match *self {
            FilterKind::None => [0.0, 0.0, 1.0, 0.0, 0.0],
            FilterKind::Gauss { sigma } => {
                if !(sigma.is_finite() && sigma > 0.0) {
                    return FilterKind::None.taps();
                }
                normalised(
                    [-2.0f32, -1.0, 0.0, 1.0, 2.0].map(|k| (-k * k / (2.0 * sigma * sigma)).exp()),
                )
            }
            FilterKind::Box => [0.2; 5],
            FilterKind::Cos => normalised(COS_ANGLES_DEG.map(|a| a.to_radians().cos())),
            FilterKind::SqrtCos => normalised(COS_ANGLES_DEG.map(|a| a.to_radians().cos().sqrt())),
            FilterKind::Fitted => FITTED_TAPS,
        }
    }

    /// The name that [`str::parse`] reads back: `none`, `gauss` (σ = 1) or `gauss:SIGMA`,
    /// `box`, `cos`, `sqrtcos`, `fitted`.
    pub fn name(&self) -> String {
        match *self {
            FilterKind::None => "none".into(),
            FilterKind::Gauss { sigma } if sigma == DEFAULT_GAUSS_SIGMA => "gauss".into(),
            FilterKind::Gauss { sigma } => format!("gauss:{sigma}"),
            FilterKind::Box => "box".into(),
            FilterKind::Cos => "cos".into(),
            FilterKind::SqrtCos => "sqrtcos".into(),
            FilterKind::Fitted => "fitted".into(),
        }
    }

    /// The filter whose taps are exactly `taps`, if any of [`FilterKind::ALL`] has them.
    pub fn from_taps(taps: &[f32; 5]) -> Option<FilterKind> {
        FilterKind::ALL.into_iter().find(|f| f.taps() == *taps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rounding of five `f32` additions around 1.
    const SUM_TOL: f32 = 1e-6;

    #[test]
    fn names_round_trip_through_parse() {
        for f in FilterKind::ALL {
            assert_eq!(f.name().parse::<FilterKind>(), Ok(f), "{}", f.name());
        }
        let g: FilterKind = "Gauss:1.5".parse().unwrap();
        assert_eq!(g, FilterKind::Gauss { sigma: 1.5 });
        assert_eq!(g.name(), "gauss:1.5");
    }

    #[test]
    fn parse_errors_name_the_flag_and_value() {
        let e = "lanczos".parse::<FilterKind>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "--filter: unknown filter 'lanczos' (expected none, gauss, box, cos, sqrtcos, fitted)"
        );
        assert!(e
            .with_flag("--filters")
            .to_string()
            .starts_with("--filters:"));
        for bad in ["gauss:0", "gauss:-1", "gauss:x", "gauss:inf"] {
            let e = bad.parse::<FilterKind>().unwrap_err();
            assert!(matches!(e, FilterParseError::BadSigma { .. }), "{bad}");
            assert!(e.to_string().contains(bad), "{e}");
        }
    }

    /// Known answers from the definitions (paper §4): cos 60° = 1/2, cos 30° = √3/2, so the
    /// cosine filter is `[1/2, √3/2, 1, √3/2, 1/2] / (2 + √3)`; its square root version uses
    /// `√(1/2)` and `√(√3/2)`; the Gauss with σ = 1 is `[e⁻², e^{−1/2}, 1, …] / Σ`.
    #[test]
    fn taps_match_their_definitions() {
        const TAP_TOL: f32 = 1e-6; // a few f32 ulps of values ≤ 1
        let close = |a: [f32; 5], b: [f64; 5]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (*x as f64 - y).abs() < TAP_TOL as f64)
        };
        let r3 = 3f64.sqrt();
        let cos = [0.5, r3 / 2.0, 1.0, r3 / 2.0, 0.5].map(|v| v / (2.0 + r3));
        assert!(close(FilterKind::Cos.taps(), cos));
        let (a, b) = (0.5f64.sqrt(), (r3 / 2.0).sqrt());
        let sq = [a, b, 1.0, b, a].map(|v| v / (2.0 * a + 2.0 * b + 1.0));
        assert!(close(FilterKind::SqrtCos.taps(), sq));
        let (e2, e1) = ((-2f64).exp(), (-0.5f64).exp());
        let ga = [e2, e1, 1.0, e1, e2].map(|v| v / (2.0 * e2 + 2.0 * e1 + 1.0));
        assert!(close(FilterKind::Gauss { sigma: 1.0 }.taps(), ga));
        assert_eq!(FilterKind::None.taps(), [0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(FilterKind::Box.taps(), [0.2; 5]);
    }

    #[test]
    fn every_filter_is_symmetric_non_negative_and_normalised() {
        for f in FilterKind::ALL {
            let t = f.taps();
            assert!(t.iter().all(|&v| v >= 0.0), "{f}");
            assert_eq!(t[0], t[4], "{f}");
            assert_eq!(t[1], t[3], "{f}");
            assert!((t.iter().sum::<f32>() - 1.0).abs() < SUM_TOL, "{f}");
        }
    }

    #[test]
    fn degenerate_gauss_is_the_identity_filter() {
        for sigma in [0.0, -1.0, f32::NAN] {
            assert_eq!(FilterKind::Gauss { sigma }.taps(), FilterKind::None.taps());
        }
    }
}
