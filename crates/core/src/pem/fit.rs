//! Fitting the per-level filter (`pemlight lobes --fit`): one symmetric normalised 5-tap set
//! `[w2, w1, 1 − 2w1 − 2w2, w1, w2]` per filtered level ([`LevelTaps`], coarsest first), with
//! non-negative taps, minimising the worst lobe error over a range of exponents and both
//! calibration impulses, so that one pyramid serves every glossiness within a stated error
//! ([`super::calibrate`] defines `E(s)`).
//!
//! # The method
//!
//! The objective `max_j E_j` over the exponents `s_j ≤ s_max` and both impulses is a maximum of
//! piecewise smooth functions, so it has kinks wherever the worst case changes hands, and
//! gradient methods stall on them. The fit is a derivative-free *pattern search* (compass
//! search with expansion, Kolda, Lewis & Torczon, SIAM Review 45, 2003) over the two outer
//! taps `(w1, w2)` of every level, on the feasible triangle `w1, w2 ≥ 0, w1 + w2 ≤ 1/2`:
//!
//! 1. From each start, polls the directions `±w1`, `±w2` and `±(w1 − w2)` of every level at
//!    step `h`, taking the first that improves and then doubling along it while it keeps
//!    improving; when no direction improves, `h` halves, down to `min_step`.
//! 2. Runs that search first on smooth surrogates of the maximum, the log-sum-exp
//!    `max_j E_j + (1/β)·ln Σ_j e^{β(E_j − max)}` for each `β` of [`FitOptions::temperatures`]
//!    (the surrogate lies within `ln(n)/β` above the maximum and has no kinks, so the compass
//!    moves do not stop at the first one), then on the true maximum.
//! 3. Returns the point with the lowest true maximum among all evaluations, the starts
//!    included, so with `none` among the starts the result is never worse than `none`. Each
//!    start runs until its last stage converges or the shared evaluation budget is spent.

use super::calibrate::calibrate_parts;
use super::{LevelTaps, LobeTargets, PemError, Weighting, MAX_LEVEL_TAPS};
use std::collections::HashMap;

/// The symmetric normalised taps `[w2, w1, 1 − 2w1 − 2w2, w1, w2]` for the outer taps `w1`
/// (next to the centre) and `w2` (outermost), projected onto the feasible triangle first:
/// negative values become 0, and a pair with `w1 + w2 > 1/2` is scaled down to the edge, so
/// every pair gives a valid non-negative filter.
pub fn symmetric_taps(w1: f64, w2: f64) -> [f32; 5] {
    let (w1, w2) = project(w1, w2);
    let c = (1.0 - 2.0 * w1 - 2.0 * w2).max(0.0);
    [w2, w1, c, w1, w2].map(|v| v as f32)
}

/// `(w1, w2)` projected onto `w1, w2 ≥ 0, w1 + w2 ≤ 1/2` (NaN counts as 0).
fn project(w1: f64, w2: f64) -> (f64, f64) {
    let clean = |v: f64| if v.is_nan() { 0.0 } else { v.max(0.0) };
    let (w1, w2) = (clean(w1), clean(w2));
    let sum = w1 + w2;
    if sum > 0.5 {
        (w1 * 0.5 / sum, w2 * 0.5 / sum)
    } else {
        (w1, w2)
    }
}

/// The worst `E(s)` of the pyramid with `taps` over the targets' exponents `s ≤ s_max` and
/// both impulses (face centre, cube corner), each at its L1-optimal λ ([`super::calibrate`]).
pub fn max_error(targets: &LobeTargets, taps: &LevelTaps, weighting: Weighting, s_max: f64) -> f64 {
    errors(targets, taps, weighting, s_max)
        .into_iter()
        .fold(0.0, f64::max)
}

/// `E` of every exponent `s ≤ s_max`, face centre then cube corner.
fn errors(targets: &LobeTargets, taps: &LevelTaps, weighting: Weighting, s_max: f64) -> Vec<f64> {
    let (fit, _) = calibrate_parts(targets, taps, weighting, false);
    let keep = |j: &usize| targets.s()[*j] <= s_max * (1.0 + 1e-9);
    let n = targets.s().len();
    fit.iter()
        .flat_map(|per_s| (0..n).filter(keep).map(move |j| per_s[j].1))
        .collect()
}

/// Settings of [`fit_level_taps`].
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Entries of the fitted table ([`LevelTaps`], from the 1×1 level up); the finer levels
    /// share the last entry. `log2(face)` gives every filtered level its own taps.
    pub entries: usize,
    /// The largest exponent of the objective.
    pub s_max: f64,
    /// Initial step of the pattern search, in tap units.
    pub initial_step: f64,
    /// The search of a stage ends when its step falls below this, in tap units.
    pub min_step: f64,
    /// Log-sum-exp sharpness `β` of the surrogate stages, in order; the true maximum follows.
    pub temperatures: Vec<f64>,
    /// Objective evaluations at most, over all starts and stages (each one calibration of
    /// both impulses).
    pub max_evaluations: usize,
}

impl FitOptions {
    /// The defaults for a table of `entries` entries and the objective up to `s_max`: steps
    /// from 1/16 down to 1/512 of the unit tap sum, surrogates with `β` = 30, 100 and 300
    /// (within `ln 62/β` ≈ 0.14, 0.04, 0.014 of the maximum over 31 exponents and two
    /// impulses), and at most 3000 evaluations.
    pub fn new(entries: usize, s_max: f64) -> FitOptions {
        FitOptions {
            entries,
            s_max,
            initial_step: 1.0 / 16.0,
            min_step: 1.0 / 512.0,
            temperatures: vec![30.0, 100.0, 300.0],
            max_evaluations: 3000,
        }
    }
}

/// Where a fit stands, for [`fit_level_taps`]'s progress callback.
#[derive(Clone, Debug, PartialEq)]
pub struct FitProgress {
    /// Evaluations so far.
    pub evaluations: usize,
    /// The start being searched from (index into the starts).
    pub start: usize,
    /// The stage: the `β` of a surrogate, or `None` for the true maximum.
    pub beta: Option<f64>,
    /// The current step, in tap units.
    pub step: f64,
    /// The best true maximum seen so far, over every evaluation.
    pub best_max_error: f64,
}

/// The outcome of [`fit_level_taps`].
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    /// The best taps found (trimmed, [`LevelTaps`]).
    pub taps: LevelTaps,
    /// Their worst error ([`max_error`]).
    pub max_error: f64,
    /// The worst error of each start, in order.
    pub start_max_errors: Vec<f64>,
    /// The worst error reached from each start, in order.
    pub end_max_errors: Vec<f64>,
    /// Objective evaluations (each one calibration of both impulses).
    pub evaluations: usize,
}

/// The objective with a cache of evaluated points.
struct Objective<'a> {
    targets: &'a LobeTargets,
    weighting: Weighting,
    s_max: f64,
    cache: HashMap<Vec<u64>, Vec<f64>>,
    evaluations: usize,
    max_evaluations: usize,
    best: (f64, Vec<f64>),
}

impl Objective<'_> {
    /// The table of parameters `x = [w1_0, w2_0, w1_1, w2_1, …]`, coarsest first.
    fn taps(&self, x: &[f64]) -> LevelTaps {
        let entries: Vec<[f32; 5]> = x.chunks(2).map(|p| symmetric_taps(p[0], p[1])).collect();
        LevelTaps::from_coarsest(&entries).unwrap_or(LevelTaps::uniform(entries[0]))
    }

    /// `E_j` at `x` (cached); `None` once the evaluation budget is spent.
    fn errors(&mut self, x: &[f64]) -> Option<&[f64]> {
        let key: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
        if !self.cache.contains_key(&key) {
            if self.evaluations >= self.max_evaluations {
                return None;
            }
            self.evaluations += 1;
            let e = errors(self.targets, &self.taps(x), self.weighting, self.s_max);
            let m = e.iter().copied().fold(0.0, f64::max);
            if m < self.best.0 {
                self.best = (m, x.to_vec());
            }
            self.cache.insert(key.clone(), e);
        }
        self.cache.get(&key).map(Vec::as_slice)
    }
}

/// The stage objective: log-sum-exp with sharpness `beta`, or the maximum for `None`.
fn stage_value(e: &[f64], beta: Option<f64>) -> f64 {
    let m = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    match beta {
        None => m,
        Some(b) => m + e.iter().map(|v| (b * (v - m)).exp()).sum::<f64>().ln() / b,
    }
}

/// The pattern-search directions: `±w1`, `±w2`, `±(w1 − w2)` of every entry.
fn directions(entries: usize) -> Vec<Vec<f64>> {
    let mut out = Vec::with_capacity(6 * entries);
    for k in 0..entries {
        for (d1, d2) in [(1.0, 0.0), (0.0, 1.0), (1.0, -1.0)] {
            for sign in [1.0, -1.0] {
                let mut d = vec![0.0; 2 * entries];
                d[2 * k] = sign * d1;
                d[2 * k + 1] = sign * d2;
                out.push(d);
            }
        }
    }
    out
}

/// `x + h·d`, projected onto the feasible triangle of every entry.
fn step(x: &[f64], d: &[f64], h: f64) -> Vec<f64> {
    projected(x.iter().zip(d).map(|(a, b)| a + h * b).collect())
}

/// `x` with every entry's `(w1, w2)` projected onto the feasible triangle.
fn projected(mut x: Vec<f64>) -> Vec<f64> {
    for p in x.chunks_mut(2) {
        let (a, b) = project(p[0], p[1]);
        p[0] = a;
        p[1] = b;
    }
    x
}

/// One pattern search of stage `beta` from `x` (module docs, step 1); returns the final point.
fn pattern_search(
    obj: &mut Objective<'_>,
    mut x: Vec<f64>,
    beta: Option<f64>,
    options: &FitOptions,
    report: &mut dyn FnMut(&Objective<'_>, f64),
) -> Vec<f64> {
    let dirs = directions(options.entries);
    let mut order: Vec<usize> = (0..dirs.len()).collect();
    let Some(e) = obj.errors(&x) else { return x };
    let mut fx = stage_value(e, beta);
    let mut h = options.initial_step;
    while h >= options.min_step {
        let mut moved = false;
        for pos in 0..order.len() {
            let d = &dirs[order[pos]];
            let y = step(&x, d, h);
            if y == x {
                continue;
            }
            let Some(e) = obj.errors(&y) else { return x };
            let fy = stage_value(e, beta);
            report(obj, h);
            if fy < fx {
                (x, fx) = (y, fy);
                // Expansion: keep doubling along the successful direction.
                let mut g = 2.0 * h;
                loop {
                    let z = step(&x, d, g);
                    if z == x {
                        break;
                    }
                    let Some(e) = obj.errors(&z) else { return x };
                    let fz = stage_value(e, beta);
                    report(obj, h);
                    if fz < fx {
                        (x, fx) = (z, fz);
                        g *= 2.0;
                    } else {
                        break;
                    }
                }
                // Poll the successful direction first next time.
                let d = order.remove(pos);
                order.insert(0, d);
                moved = true;
                break;
            }
        }
        if !moved {
            h *= 0.5;
        }
    }
    x
}

/// Fits a table of [`FitOptions::entries`] symmetric normalised non-negative 5-tap sets that
/// minimises [`max_error`] on `targets` with `weighting` (module docs), from each of `starts`
/// (their taps at the entries' levels, symmetrised and normalised). `progress` is called after
/// every evaluation.
///
/// Errors ([`PemError::Fit`]): no start, a table length outside `1..=MAX_LEVEL_TAPS`, a start
/// whose taps are negative or sum to zero at some entry, steps that are not positive with
/// `min_step ≤ initial_step`, or a budget of no evaluation.
pub fn fit_level_taps(
    targets: &LobeTargets,
    starts: &[LevelTaps],
    weighting: Weighting,
    options: &FitOptions,
    progress: &mut dyn FnMut(&FitProgress),
) -> Result<FitResult, PemError> {
    let fail = |m: String| Err(PemError::Fit(m));
    if starts.is_empty() {
        return fail("no start filter".into());
    }
    if options.entries == 0 || options.entries > MAX_LEVEL_TAPS {
        return fail(format!(
            "a table of {} entries (expected 1 to {MAX_LEVEL_TAPS})",
            options.entries
        ));
    }
    if !(options.min_step > 0.0 && options.initial_step >= options.min_step) {
        return fail(format!(
            "steps {} to {} (expected 0 < min_step ≤ initial_step)",
            options.initial_step, options.min_step
        ));
    }
    if options.max_evaluations == 0 {
        return fail("an evaluation budget of 0".into());
    }
    let mut points = Vec::with_capacity(starts.len());
    for (i, start) in starts.iter().enumerate() {
        let mut x = Vec::with_capacity(2 * options.entries);
        for k in 0..options.entries {
            let t = start.for_face_size(1 << k);
            let sum: f32 = t.iter().sum();
            if t.iter().any(|v| v.is_nan() || *v < 0.0) || !(sum > 0.0 && sum.is_finite()) {
                return fail(format!("start {i} has taps {t:?} at entry {k}"));
            }
            x.push(((t[1] + t[3]) / (2.0 * sum)) as f64);
            x.push(((t[0] + t[4]) / (2.0 * sum)) as f64);
        }
        points.push(projected(x));
    }
    let mut obj = Objective {
        targets,
        weighting,
        s_max: options.s_max,
        cache: HashMap::new(),
        evaluations: 0,
        max_evaluations: options.max_evaluations,
        best: (f64::INFINITY, points[0].clone()),
    };
    let mut start_max_errors = Vec::new();
    let mut end_max_errors = Vec::new();
    for (i, x0) in points.into_iter().enumerate() {
        let Some(e) = obj.errors(&x0) else { break };
        start_max_errors.push(stage_value(e, None));
        let mut x = x0;
        let stages = options.temperatures.iter().map(|&b| Some(b)).chain([None]);
        for beta in stages {
            let mut report = |o: &Objective<'_>, h: f64| {
                progress(&FitProgress {
                    evaluations: o.evaluations,
                    start: i,
                    beta,
                    step: h,
                    best_max_error: o.best.0,
                })
            };
            x = pattern_search(&mut obj, x, beta, options, &mut report);
        }
        let Some(e) = obj.errors(&x) else { break };
        end_max_errors.push(stage_value(e, None));
    }
    let (max_error, best) = obj.best.clone();
    Ok(FitResult {
        taps: obj.taps(&best),
        max_error,
        start_max_errors,
        end_max_errors,
        evaluations: obj.evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pem::{calibrate::default_s_grid, FilterKind, FITTED_TAPS, MAX_FIT_S};

    #[test]
    fn outer_taps_give_projected_normalised_symmetric_taps() {
        const TAP_TOL: f64 = 1e-7; // f32 rounding of values ≤ 1
        let t = symmetric_taps(0.2, 0.1);
        for (a, b) in t.iter().zip([0.1, 0.2, 0.4, 0.2, 0.1]) {
            assert!((*a as f64 - b).abs() < TAP_TOL, "{t:?}");
        }
        // Negative and NaN outer taps become 0; too large ones are scaled to the edge.
        assert_eq!(symmetric_taps(-0.3, f64::NAN), [0.0, 0.0, 1.0, 0.0, 0.0]);
        let edge = symmetric_taps(0.6, 0.4);
        for (a, b) in edge.iter().zip([0.2, 0.3, 0.0, 0.3, 0.2]) {
            assert!((*a as f64 - b).abs() < TAP_TOL, "{edge:?}");
        }
    }

    /// The fitted table beats every paper filter on the worst error over s ∈ [1, 1000] and
    /// both impulses on 128² faces, the size it was fitted for, against the paper's filters
    /// computed here.
    #[test]
    fn fitted_beats_every_paper_filter() {
        let face = 128;
        let s: Vec<f64> = default_s_grid()
            .into_iter()
            .filter(|&s| s <= MAX_FIT_S)
            .collect();
        let targets = LobeTargets::new(face, &s);
        let w = Weighting::SolidAngle;
        let fitted = max_error(&targets, &FilterKind::Fitted.taps(), w, MAX_FIT_S);
        for f in FilterKind::ALL_PAPER {
            let paper = max_error(&targets, &f.taps(), w, MAX_FIT_S);
            assert!(
                fitted < paper,
                "{face}² faces: fitted {fitted} vs {f} {paper}"
            );
        }
        assert_eq!(FilterKind::Fitted.taps().entries().len(), FITTED_TAPS.len());
    }

    /// The search improves on a poor start (`box`, which blurs the mirror end), never ends
    /// worse than its best start, returns the objective value of the taps it returns, and
    /// stops within its budget.
    #[test]
    fn fit_improves_on_its_start_within_budget() {
        let targets = LobeTargets::new(8, &[1.0, 3.0, 10.0, 30.0, 100.0]);
        let w = Weighting::SolidAngle;
        let mut calls = 0;
        let mut options = FitOptions::new(3, 100.0);
        options.max_evaluations = 60;
        let starts = [FilterKind::Box.taps(), FilterKind::None.taps()];
        let r = fit_level_taps(&targets, &starts, w, &options, &mut |p| {
            calls += 1;
            assert!(p.evaluations <= 60);
        })
        .unwrap();
        assert!(r.evaluations <= 60 && calls > 0, "{r:?}");
        assert!(r.end_max_errors[0] < r.start_max_errors[0], "{r:?}");
        let best_start = r
            .start_max_errors
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        assert!(r.max_error <= best_start, "{r:?}");
        assert_eq!(max_error(&targets, &r.taps, w, 100.0), r.max_error);
        for t in r.taps.entries() {
            assert!(t.iter().all(|v| *v >= 0.0));
            assert!((t.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
        assert!(r.taps.is_symmetric());
    }

    #[test]
    fn fit_refuses_bad_settings() {
        let targets = LobeTargets::new(4, &[1.0]);
        let none = [FilterKind::None.taps()];
        let w = Weighting::Uniform;
        let run = |starts: &[LevelTaps], o: &FitOptions| {
            fit_level_taps(&targets, starts, w, o, &mut |_| {})
        };
        let ok = FitOptions::new(2, 1.0);
        assert!(matches!(run(&[], &ok), Err(PemError::Fit(_))));
        for bad in [
            FitOptions {
                entries: 0,
                ..ok.clone()
            },
            FitOptions {
                entries: MAX_LEVEL_TAPS + 1,
                ..ok.clone()
            },
            FitOptions {
                min_step: 0.0,
                ..ok.clone()
            },
            FitOptions {
                initial_step: 1e-4,
                min_step: 1e-3,
                ..ok.clone()
            },
            FitOptions {
                max_evaluations: 0,
                ..ok.clone()
            },
        ] {
            let e = run(&none, &bad).unwrap_err();
            assert!(e.to_string().starts_with("--fit"), "{e}");
        }
        let negative = LevelTaps::uniform([0.5, -0.1, 0.2, 0.2, 0.2]);
        assert!(matches!(run(&[negative], &ok), Err(PemError::Fit(_))));
    }
}
