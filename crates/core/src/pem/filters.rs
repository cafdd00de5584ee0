//! The 5-tap low-pass filters applied between MIP levels (paper §4 "Implementation" and §5
//! "Filter Quality"), and the fitted filter found by `pemlight lobes --fit`.

/// The fitted filter (`fitted`): one symmetric normalised 5-tap set `[w2, w1, w0, w1, w2]` per
/// filtered level, **coarsest first** ([`LevelTaps`]: entry `k` makes the level whose faces
/// have `2^k` texels, so entry 0 makes the 1×1 level; levels finer than the table use its last
/// entry). Found by `pemlight lobes --fit` ([`super::fit_level_taps`], a pattern search from
/// `none` and `box`): the non-negative taps minimising the maximum over `s ∈ [1, 1000]` (the
/// 31 points of [`super::default_s_grid`] up to 1000) and both calibration impulses (face
/// centre, cube corner) of the lobe error `E(s) = ∫|K_s − K̃_λ(s)| dω`
/// ([`super::calibrate`]), with solid-angle weighting on 128² faces. Regenerate with
///
/// ```text
/// cargo run --release -p pemlight -- lobes --face 128 --filters all --fit
/// ```
///
/// (3000 evaluations, 16 minutes on two busy cores), which prints this table and the study.
///
/// Result on 128² faces: a worst `E` of 0.2360 against 0.3402 for the best filter of the
/// paper, the plain MIP pyramid `none` (−0.104, −31 %); box 0.6437, sqrtcos 0.5521, cos
/// 0.4666, gauss 0.4188. The fit leaves the 1×1 level unfiltered, filters the next levels
/// ever wider up to the 8×8 and 16×16 levels (whose sets put their weight on the taps next
/// to the centre, widening the lobes that the plain pyramid cannot reach between levels), and
/// filters the two finest levels less, so that the mirror end is not blurred: `none` fails at
/// the cube corner around `s ≈ 10`, the filters of the paper at the face centre at
/// `s = 1000`; the fitted table spreads the error evenly, the equal ripple of a minimax fit:
/// its worst values, 0.234 to 0.236, recur at `s = 1` (face centre), near `s = 3, 16, 80`
/// (cube corner) and near `s = 400` (both).
///
/// Other face sizes (same table, indexed from the 1×1 end; `pemlight lobes --face S`): on
/// 256² faces fitted 0.2361 against none 0.3403 over `s ∈ [1, 1000]`; on 64² faces 0.2361
/// against 0.3398 over `s ≤ 100`, but over `s ≤ 1000` none wins (0.3398 against 0.6706, and
/// every filter of the paper does worse still, box 0.8641): lobes of `s` near 1000 are
/// narrower than a 64² texel, only the unfiltered level 0 and its plain mean match them, and
/// the table filters the level just below. The same holds more so on 32² faces.
///
/// The fit does not look at energy: its wide coarse levels move more power than the paper's
/// filters do (a one-texel light keeps 1.28 of its power at the 1×1 level at a face centre,
/// 0.72 at a cube corner; [module docs](super), "Energy").
pub const FITTED_TAPS: [[f32; 5]; 7] = [
    [0.0, 0.0, 1.0, 0.0, 0.0],
    [0.0, 0.173_828_13, 0.652_343_75, 0.173_828_13, 0.0],
    [0.0, 0.320_312_5, 0.359_375, 0.320_312_5, 0.0],
    [
        0.028_188_616,
        0.471_811_38,
        0.0,
        0.471_811_38,
        0.028_188_616,
    ],
    [0.045_011_74, 0.454_988_27, 0.0, 0.454_988_27, 0.045_011_74],
    [
        0.054_687_5,
        0.345_703_13,
        0.199_218_75,
        0.345_703_13,
        0.054_687_5,
    ],
    [
        0.033_203_125,
        0.277_343_75,
        0.378_906_25,
        0.277_343_75,
        0.033_203_125,
    ],
];

/// Most entries of a [`LevelTaps`] table: one per filtered level of faces up to 2¹⁶ texels.
pub const MAX_LEVEL_TAPS: usize = 16;

/// The identity taps `[0, 0, 1, 0, 0]` (no filtering).
pub const IDENTITY_TAPS: [f32; 5] = [0.0, 0.0, 1.0, 0.0, 0.0];

/// The 5-tap filters of a pyramid, one per filtered level, indexed **from the coarse end**:
/// entry `k` filters the level whose faces have `2^k` texels (entry 0 makes the 1×1 level,
/// entry 1 the 2×2 level, …), and levels finer than the table use its last entry. One entry
/// is the paper's single filter for every level.
///
/// Why from the coarse end: the texels of the level with `2^k`-texel faces subtend the same
/// angle whatever the face size of level 0, and the calibration sends a given exponent `s` to
/// about the same such level (`s = 1` to the 1×1 level on every face size), so a table fitted
/// on 128² faces keeps its meaning, lobe width for lobe width, on 64² or 512² faces; the extra
/// fine levels of larger faces, which only serve `s` beyond the fitted range, get the finest
/// fitted entry. Counted from level 0, a 512² pyramid would instead apply the filters fitted
/// for the 8×8 level to its 32×32 level.
///
/// The table is stored trimmed (trailing entries equal to the one before are dropped: they
/// are what the last-entry rule gives anyway), so two tables that filter every pyramid alike
/// compare equal. Serialised as one 5-tap list when it has one entry, else as the list of
/// entries, coarsest first.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "TapsRepr", into = "TapsRepr")]
pub struct LevelTaps {
    table: [[f32; 5]; MAX_LEVEL_TAPS],
    len: usize,
}

/// The serialised form of [`LevelTaps`].
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
enum TapsRepr {
    One([f32; 5]),
    Table(Vec<[f32; 5]>),
}

impl From<LevelTaps> for TapsRepr {
    fn from(t: LevelTaps) -> TapsRepr {
        match t.single() {
            Some(one) => TapsRepr::One(one),
            None => TapsRepr::Table(t.entries().to_vec()),
        }
    }
}

impl TryFrom<TapsRepr> for LevelTaps {
    type Error = super::PemError;

    fn try_from(r: TapsRepr) -> Result<LevelTaps, Self::Error> {
        match r {
            TapsRepr::One(t) => Ok(LevelTaps::uniform(t)),
            TapsRepr::Table(v) => LevelTaps::from_coarsest(&v),
        }
    }
}

impl From<[f32; 5]> for LevelTaps {
    fn from(taps: [f32; 5]) -> LevelTaps {
        LevelTaps::uniform(taps)
    }
}

impl LevelTaps {
    /// The same taps at every level.
    pub const fn uniform(taps: [f32; 5]) -> LevelTaps {
        let mut table = [[0.0; 5]; MAX_LEVEL_TAPS];
        table[0] = taps;
        LevelTaps { table, len: 1 }
    }

    /// A table, coarsest entry first (type docs). Errors: an empty table or one of more than
    /// [`MAX_LEVEL_TAPS`] entries ([`super::PemError::TapTable`]).
    pub fn from_coarsest(entries: &[[f32; 5]]) -> Result<LevelTaps, super::PemError> {
        if entries.is_empty() || entries.len() > MAX_LEVEL_TAPS {
            return Err(super::PemError::TapTable {
                len: entries.len(),
                max: MAX_LEVEL_TAPS,
            });
        }
        Ok(LevelTaps::trimmed(entries))
    }

    /// The trimmed table of `entries` (1 to [`MAX_LEVEL_TAPS`] of them, which the callers
    /// check): trailing entries equal to the one before are dropped.
    fn trimmed(entries: &[[f32; 5]]) -> LevelTaps {
        let mut len = entries.len().clamp(1, MAX_LEVEL_TAPS);
        while len > 1 && entries[len - 1] == entries[len - 2] {
            len -= 1;
        }
        let mut table = [[0.0; 5]; MAX_LEVEL_TAPS];
        table[..len].copy_from_slice(&entries[..len]);
        LevelTaps { table, len }
    }

    /// The entries, coarsest first (at least one).
    pub fn entries(&self) -> &[[f32; 5]] {
        &self.table[..self.len]
    }

    /// The taps when every level has the same ones (a table of one entry).
    pub fn single(&self) -> Option<[f32; 5]> {
        (self.len == 1).then_some(self.table[0])
    }

    /// The taps that make the level with faces of `face_size` texels: entry `log2(face_size)`
    /// (rounded down), the last entry beyond the table.
    pub fn for_face_size(&self, face_size: usize) -> [f32; 5] {
        let k = face_size.max(1).ilog2() as usize;
        self.table[k.min(self.len - 1)]
    }

    /// The taps that make level `level` of a pyramid of `levels` levels on power-of-two faces
    /// (faces of `2^(levels − 1 − level)` texels); [`IDENTITY_TAPS`] for level 0, which is
    /// never filtered, and for levels beyond the pyramid.
    pub fn for_level(&self, level: usize, levels: usize) -> [f32; 5] {
        if level == 0 || level >= levels {
            return IDENTITY_TAPS;
        }
        self.for_face_size(1 << (levels - 1 - level))
    }

    /// Whether every entry is symmetric (`t_0 = t_4`, `t_1 = t_3`).
    pub fn is_symmetric(&self) -> bool {
        self.entries().iter().all(|t| t[0] == t[4] && t[1] == t[3])
    }
}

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
    /// [`FITTED_TAPS`], one set per level.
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

/// [`FITTED_TAPS`] as a [`LevelTaps`]. The table is a constant of at most [`MAX_LEVEL_TAPS`]
/// entries (checked at compile time), so the conversion cannot fail.
fn fitted_taps() -> LevelTaps {
    const { assert!(!FITTED_TAPS.is_empty() && FITTED_TAPS.len() <= MAX_LEVEL_TAPS) };
    LevelTaps::trimmed(&FITTED_TAPS)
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

    /// The normalised taps `t_0..t_4` of every level (each set sums to 1 up to rounding): one
    /// set for the paper's filters, the per-level [`FITTED_TAPS`] for `fitted`
    /// ([`LevelTaps::for_level`] gives a level's set). A Gauss with `σ ≤ 0` or a non-finite σ
    /// (only constructible directly, never parsed) gives the `none` taps, the limit σ → 0.
    pub fn taps(&self) -> LevelTaps {
        match *self {
            FilterKind::None => LevelTaps::uniform(IDENTITY_TAPS),
            FilterKind::Gauss { sigma } => {
                if !(sigma.is_finite() && sigma > 0.0) {
                    return FilterKind::None.taps();
                }
                LevelTaps::uniform(normalised(
                    [-2.0f32, -1.0, 0.0, 1.0, 2.0].map(|k| (-k * k / (2.0 * sigma * sigma)).exp()),
                ))
            }
            FilterKind::Box => LevelTaps::uniform([0.2; 5]),
            FilterKind::Cos => {
                LevelTaps::uniform(normalised(COS_ANGLES_DEG.map(|a| a.to_radians().cos())))
            }
            FilterKind::SqrtCos => LevelTaps::uniform(normalised(
                COS_ANGLES_DEG.map(|a| a.to_radians().cos().sqrt()),
            )),
            FilterKind::Fitted => fitted_taps(),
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
    pub fn from_taps(taps: &LevelTaps) -> Option<FilterKind> {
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

    /// The one tap set of a filter of the paper.
    fn one(f: FilterKind) -> [f32; 5] {
        f.taps()
            .single()
            .expect("the paper's filters have one set for all levels")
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
        assert!(close(one(FilterKind::Cos), cos));
        let (a, b) = (0.5f64.sqrt(), (r3 / 2.0).sqrt());
        let sq = [a, b, 1.0, b, a].map(|v| v / (2.0 * a + 2.0 * b + 1.0));
        assert!(close(one(FilterKind::SqrtCos), sq));
        let (e2, e1) = ((-2f64).exp(), (-0.5f64).exp());
        let ga = [e2, e1, 1.0, e1, e2].map(|v| v / (2.0 * e2 + 2.0 * e1 + 1.0));
        assert!(close(one(FilterKind::Gauss { sigma: 1.0 }), ga));
        assert_eq!(one(FilterKind::None), [0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(one(FilterKind::Box), [0.2; 5]);
    }

    #[test]
    fn every_filter_is_symmetric_non_negative_and_normalised() {
        for f in FilterKind::ALL {
            let taps = f.taps();
            assert!(taps.is_symmetric(), "{f}");
            for t in taps.entries() {
                assert!(t.iter().all(|&v| v >= 0.0), "{f}");
                assert!((t.iter().sum::<f32>() - 1.0).abs() < SUM_TOL, "{f}");
            }
        }
        assert!(!LevelTaps::uniform([0.1, 0.2, 0.4, 0.2, 0.2]).is_symmetric());
    }

    /// The indexing rule: entry `k` makes the level of `2^k`-texel faces, counted from the
    /// 1×1 end; finer levels repeat the last entry; level 0 is never filtered.
    #[test]
    fn level_taps_are_indexed_from_the_coarse_end() {
        let e = |v: f32| [0.0, v, 1.0 - 2.0 * v, v, 0.0];
        let t = LevelTaps::from_coarsest(&[e(0.1), e(0.2), e(0.3)]).unwrap();
        assert_eq!(t.entries().len(), 3);
        assert_eq!(t.single(), None);
        for (size, want) in [(1, 0.1), (2, 0.2), (4, 0.3), (8, 0.3), (512, 0.3), (3, 0.2)] {
            assert_eq!(t.for_face_size(size), e(want), "size {size}");
        }
        // A pyramid of 128² faces has 8 levels: level 7 is 1×1, level 5 is 4×4.
        assert_eq!(t.for_level(7, 8), e(0.1));
        assert_eq!(t.for_level(6, 8), e(0.2));
        assert_eq!(t.for_level(5, 8), e(0.3));
        assert_eq!(t.for_level(1, 8), e(0.3));
        assert_eq!(t.for_level(0, 8), IDENTITY_TAPS);
        assert_eq!(t.for_level(8, 8), IDENTITY_TAPS);
        // On 2² faces (two levels) only the coarsest entry is used.
        assert_eq!(t.for_level(1, 2), e(0.1));
        // One entry is the same filter at every level.
        let u = LevelTaps::uniform(e(0.25));
        assert!((1..10).all(|l| u.for_level(l, 10) == e(0.25)));
    }

    /// Trailing repeats are trimmed, so equal effect means equal value; bad lengths are
    /// refused with an error that names the table.
    #[test]
    fn level_tables_trim_and_check_their_length() {
        let (a, b) = ([0.2; 5], IDENTITY_TAPS);
        assert_eq!(
            LevelTaps::from_coarsest(&[a, b, b, b]).unwrap(),
            LevelTaps::from_coarsest(&[a, b]).unwrap()
        );
        assert_eq!(
            LevelTaps::from_coarsest(&[a, a]).unwrap(),
            LevelTaps::uniform(a)
        );
        assert_eq!(
            LevelTaps::from_coarsest(&[b, a]).unwrap().entries(),
            &[b, a]
        );
        for bad in [0usize, MAX_LEVEL_TAPS + 1] {
            let err = LevelTaps::from_coarsest(&vec![a; bad]).unwrap_err();
            assert!(err.to_string().contains(&format!("{bad} entries")), "{err}");
        }
        assert!(LevelTaps::from_coarsest(&[a; MAX_LEVEL_TAPS]).is_ok());
    }

    /// JSON: one list for one set, a list of lists (coarsest first) for a table; both read
    /// back; an empty table is refused.
    #[test]
    fn level_taps_serialise_as_lists() {
        let one = LevelTaps::uniform([0.2; 5]);
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            "[0.2,0.2,0.2,0.2,0.2]"
        );
        let t = LevelTaps::from_coarsest(&[[0.2; 5], IDENTITY_TAPS]).unwrap();
        let json = serde_json::to_string(&t).unwrap();
        assert_eq!(json, "[[0.2,0.2,0.2,0.2,0.2],[0.0,0.0,1.0,0.0,0.0]]");
        assert_eq!(serde_json::from_str::<LevelTaps>(&json).unwrap(), t);
        assert_eq!(
            serde_json::from_str::<LevelTaps>("[0.2,0.2,0.2,0.2,0.2]").unwrap(),
            one
        );
        assert!(serde_json::from_str::<LevelTaps>("[]").is_err());
    }

    /// The fitted filter is a table whose named filter reads back from its taps.
    #[test]
    fn fitted_filter_reads_back_from_its_taps() {
        for f in FilterKind::ALL {
            assert_eq!(FilterKind::from_taps(&f.taps()), Some(f), "{f}");
        }
        assert_eq!(FilterKind::Fitted.taps().entries(), &FITTED_TAPS[..]);
    }

    #[test]
    fn degenerate_gauss_is_the_identity_filter() {
        for sigma in [0.0, -1.0, f32::NAN] {
            assert_eq!(FilterKind::Gauss { sigma }.taps(), FilterKind::None.taps());
        }
    }
}
