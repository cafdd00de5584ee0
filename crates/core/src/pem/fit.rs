//! Fitting the symmetric 5-tap filter (`pemlight lobes --fit`): the normalised taps
//! `[w2, w1, w0, w1, w2]` (two free parameters) that minimise the worst lobe error over a range
//! of exponents and both calibration impulses, by Nelder–Mead (argmin).

use super::calibrate::calibrate_parts;
use super::{LobeTargets, PemError, Weighting};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The normalised symmetric taps `[r2, r1, 1, r1, r2] / (1 + 2r1 + 2r2)` for the ratios
/// `r1 = w1/w0`, `r2 = w2/w0` of the outer taps to the centre one; negative ratios are taken
/// by magnitude, so every real pair gives a valid non-negative filter.
pub fn taps_from_ratios(r1: f64, r2: f64) -> [f32; 5] {
    let (r1, r2) = (r1.abs(), r2.abs());
    let sum = 1.0 + 2.0 * r1 + 2.0 * r2;
    [r2 / sum, r1 / sum, 1.0 / sum, r1 / sum, r2 / sum].map(|v| v as f32)
}

/// The worst `E(s)` of the filter over the targets' exponents `s ≤ s_max` and both impulses
/// (face centre, cube corner), each at its L1-optimal λ ([`super::calibrate`]).
pub fn max_error(targets: &LobeTargets, taps: &[f32; 5], weighting: Weighting, s_max: f64) -> f64 {
    max_error_per_level(targets, &[*taps], weighting, s_max)
}

/// [`max_error`] of a pyramid with taps chosen per level
/// ([`super::build_pyramid_per_level`]).
pub fn max_error_per_level(
    targets: &LobeTargets,
    level_taps: &[[f32; 5]],
    weighting: Weighting,
    s_max: f64,
) -> f64 {
    let (fit, _) = calibrate_parts(targets, level_taps, weighting, false);
    targets
        .s()
        .iter()
        .enumerate()
        .filter(|(_, s)| **s <= s_max * (1.0 + 1e-9))
        .flat_map(|(j, _)| [fit[0][j].1, fit[1][j].1])
        .fold(0.0, f64::max)
}

/// The outcome of [`fit_symmetric_taps`].
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    /// The best taps found.
    pub taps: [f32; 5],
    /// Their worst error ([`max_error`]).
    pub max_error: f64,
    /// The worst error of the starting taps.
    pub start_max_error: f64,
    /// Objective evaluations (each one calibration of both impulses).
    pub evaluations: usize,
}

struct Objective<'a> {
    targets: &'a LobeTargets,
    weighting: Weighting,
    s_max: f64,
    evaluations: AtomicUsize,
    progress: &'a (dyn Fn(usize, &[f32; 5], f64) + Sync),
}

impl CostFunction for Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        let taps = taps_from_ratios(p[0], p[1]);
        let e = max_error(self.targets, &taps, self.weighting, self.s_max);
        let n = self.evaluations.fetch_add(1, Ordering::Relaxed) + 1;
        (self.progress)(n, &taps, e);
        Ok(e)
    }
}

/// Minimises [`max_error`] over symmetric normalised taps by Nelder–Mead in the ratios
/// `(w1/w0, w2/w0)` ([`taps_from_ratios`]), starting from `start` (symmetric, positive
/// centre) with an initial simplex of ±0.1 in each ratio, for at most `max_iterations`
/// iterations. `progress(evaluation, taps, error)` is called after each evaluation.
pub fn fit_symmetric_taps(
    targets: &LobeTargets,
    start: &[f32; 5],
    weighting: Weighting,
    s_max: f64,
    max_iterations: u64,
    progress: &(dyn Fn(usize, &[f32; 5], f64) + Sync),
) -> Result<FitResult, PemError> {
    if start[2].is_nan() || start[2] <= 0.0 {
        return Err(PemError::Fit(format!(
            "start taps {start:?} need a positive centre tap"
        )));
    }
    let (r1, r2) = ((start[1] / start[2]) as f64, (start[0] / start[2]) as f64);
    let simplex = vec![vec![r1, r2], vec![r1 + 0.1, r2], vec![r1, r2 + 0.1]];
    let objective = Objective {
        targets,
        weighting,
        s_max,
        evaluations: AtomicUsize::new(0),
        progress,
    };
    let start_max_error = max_error(targets, &taps_from_ratios(r1, r2), weighting, s_max);
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-7)
        .map_err(|e| PemError::Fit(e.to_string()))?;
    let result = Executor::new(objective, solver)
        .configure(|state| state.max_iters(max_iterations))
        .run()
        .map_err(|e| PemError::Fit(e.to_string()))?;
    let state = result.state();
    let best = state
        .get_best_param()
        .ok_or_else(|| PemError::Fit("Nelder-Mead returned no parameters".into()))?;
    let evaluations = result
        .problem
        .problem
        .as_ref()
        .map_or(0, |o| o.evaluations.load(Ordering::Relaxed));
    Ok(FitResult {
        taps: taps_from_ratios(best[0], best[1]),
        max_error: state.get_best_cost(),
        start_max_error,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pem::{calibrate::default_s_grid, FilterKind, MAX_FIT_S};

    #[test]
    fn ratios_give_normalised_symmetric_taps() {
        let t = taps_from_ratios(0.5, -0.25);
        let expect = [0.25, 0.5, 1.0, 0.5, 0.25].map(|v| v / 2.5);
        for (a, b) in t.iter().zip(expect) {
            assert!((*a as f64 - b).abs() < 1e-7);
        }
        let sq = FilterKind::SqrtCos.taps();
        let back = taps_from_ratios((sq[1] / sq[2]) as f64, (sq[0] / sq[2]) as f64);
        for (a, b) in back.iter().zip(sq) {
            assert!((a - b).abs() < 1e-7);
        }
    }

    /// The stored fitted taps improve on the fit's start, the paper's square-root-cosine
    /// filter, on the worst error over s ∈ [1, 1000] and both impulses, also on 16² faces
    /// (the fit was made on 128² faces). They do not beat the plain MIP pyramid (see
    /// [`crate::pem::FITTED_TAPS`]).
    #[test]
    fn fitted_taps_improve_on_the_paper_filter() {
        let s: Vec<f64> = default_s_grid()
            .into_iter()
            .filter(|&s| s <= MAX_FIT_S)
            .collect();
        let targets = LobeTargets::new(16, &s);
        let w = Weighting::SolidAngle;
        let fitted = max_error(&targets, &FilterKind::Fitted.taps(), w, MAX_FIT_S);
        let paper = max_error(&targets, &FilterKind::SqrtCos.taps(), w, MAX_FIT_S);
        assert!(fitted < paper, "fitted {fitted} vs sqrtcos {paper}");
    }

    /// The optimiser improves on its start (a few iterations on a tiny face).
    #[test]
    fn fit_improves_on_its_start() {
        let targets = LobeTargets::new(8, &[1.0, 10.0, 100.0]);
        let start = FilterKind::Cos.taps();
        let r = fit_symmetric_taps(
            &targets,
            &start,
            Weighting::SolidAngle,
            100.0,
            15,
            &|_, _, _| {},
        )
        .unwrap();
        assert!(r.max_error <= r.start_max_error, "{r:?}");
        assert!(r.evaluations > 3);
        assert!((r.taps.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let err = fit_symmetric_taps(
            &targets,
            &[0.5, 0.5, 0.0, 0.5, 0.5],
            Weighting::Uniform,
            1.0,
            1,
            &|_, _, _| {},
        );
        assert!(matches!(err, Err(PemError::Fit(_))));
    }
}
