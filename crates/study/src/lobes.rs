//! The filter study of the paper's §5 "Filter Quality" (Figs. 4, 5), `pemlight lobes`: each
//! filter calibrates the pyramid (`pemlight_core::pem::calibrate`), with its lobe errors and
//! energy drift ([`study`]); [`fit`] finds the fitted filter's per-level taps
//! (`pemlight_core::pem::fit_level_taps`). The results come back as [`FilterResult`]s and a
//! [`FitReport`], with their tables as text ([`tables_text`], [`margin_text`], [`fit_text`]),
//! the JSON output ([`report`]) and the two figures ([`lobes_figure`], [`errors_figure`]).
//! Nothing here writes a file.

use crate::plot::{self, Curve, Panel};
use anyhow::Result;
use image::RgbImage;
use pemlight_core::pem::{
    self, phong_lobe, Calibration, EnergyDrift, FilterKind, FitOptions, FitProgress, Impulse,
    ImpulseResponse, LevelTaps, LobeTargets, Weighting, MAX_FIT_S,
};
use plotters::style::RGBColor;
use serde::Serialize;
use std::collections::BTreeMap;

/// Largest `--face` of the study: every filter's impulse responses are computed on the CPU
/// for the whole s grid, which at 2048² faces already takes hours (the paper's study used
/// 128²); a larger face is a typo that would allocate gigabytes.
pub const MAX_STUDY_FACE: usize = 2048;

/// Most `--fit-evaluations`: the default fit converges in 3,000, and each evaluation is one
/// calibration of both impulses.
pub const MAX_FIT_EVALUATIONS: usize = 1_000_000;

/// The flags of `pemlight lobes`, as given.
#[derive(Clone, Debug)]
pub struct LobesRequest {
    /// `--face`: face size of the impulse cube maps.
    pub face: usize,
    /// `--filters`: a list, `paper` or `all`.
    pub filters: String,
    /// `--weighting`: `uniform` or `solid-angle`.
    pub weighting: String,
    /// `--fit`.
    pub fit: bool,
    /// `--fit-start`: the starting filters of the fit.
    pub fit_start: String,
    /// `--fit-entries` (default log2 of the face).
    pub fit_entries: Option<usize>,
    /// `--fit-evaluations`.
    pub fit_evaluations: usize,
}

/// The fit's settings.
#[derive(Clone, Debug)]
pub struct FitSettings {
    /// The starting filters.
    pub starts: Vec<FilterKind>,
    /// Entries of the fitted table, from the 1×1 level up.
    pub entries: usize,
    /// Objective evaluations at most.
    pub evaluations: usize,
}

/// The resolved settings of a study.
#[derive(Clone, Debug)]
pub struct LobesSettings {
    /// Face size of the impulse cube maps.
    pub face: usize,
    /// The filters, in study order.
    pub filters: Vec<FilterKind>,
    /// Texel weighting of the pyramid.
    pub weighting: Weighting,
    /// The fit, when asked for.
    pub fit: Option<FitSettings>,
}

impl LobesSettings {
    /// Checks `req` and resolves its lists; errors name the flag.
    pub fn resolve(req: &LobesRequest) -> Result<LobesSettings> {
        pem::check_face_size(req.face, 2)?;
        if req.face > MAX_STUDY_FACE {
            anyhow::bail!(
                "--face {}: the study's impulse cubes are at most {MAX_STUDY_FACE}² per face",
                req.face
            );
        }
        if let Some(n) = req.fit_entries {
            if !(1..=pem::MAX_LEVEL_TAPS).contains(&n) {
                anyhow::bail!(
                    "--fit-entries {n}: the fitted table has 1 to {} entries",
                    pem::MAX_LEVEL_TAPS
                );
            }
        }
        if !(1..=MAX_FIT_EVALUATIONS).contains(&req.fit_evaluations) {
            anyhow::bail!(
                "--fit-evaluations {}: must be in 1..={MAX_FIT_EVALUATIONS}",
                req.fit_evaluations
            );
        }
        let weighting: Weighting = req.weighting.parse()?;
        let filters = parse_filters(&req.filters)?;
        let fit = if req.fit {
            let starts = parse_filters(&req.fit_start).map_err(|e| {
                anyhow::anyhow!(e.to_string().replacen("--filters", "--fit-start", 1))
            })?;
            Some(FitSettings {
                starts,
                entries: req.fit_entries.unwrap_or(req.face.ilog2() as usize),
                evaluations: req.fit_evaluations,
            })
        } else {
            None
        };
        Ok(LobesSettings {
            face: req.face,
            filters,
            weighting,
            fit,
        })
    }
}

/// One filter of the study: its calibration and its energy drift under both weightings.
pub type FilterResult = (Calibration, BTreeMap<&'static str, EnergyDrift>);

/// Calibrates every filter of `s`, then `extra` (the fit's result), telling `progress` the
/// name of each before it starts.
pub fn study(
    s: &LobesSettings,
    extra: Option<(String, LevelTaps)>,
    progress: &mut dyn FnMut(&str),
) -> Vec<FilterResult> {
    let mut filters: Vec<(String, LevelTaps)> =
        s.filters.iter().map(|f| (f.name(), f.taps())).collect();
    filters.extend(extra);
    let grid = pem::default_s_grid();
    let targets = LobeTargets::new(s.face, &grid);
    let mut results = Vec::new();
    for (name, taps) in &filters {
        progress(name);
        let mut c = pem::calibrate_with(&targets, taps, s.weighting);
        c.filter = name.clone();
        let drift = |w| pem::energy_drift_taps(s.face, taps, w);
        let energy = BTreeMap::from([
            ("uniform", drift(Weighting::Uniform)),
            ("solid-angle", drift(Weighting::SolidAngle)),
        ]);
        results.push((c, energy));
    }
    results
}

/// The fit of `fit` (pattern search from each start) on faces of `s`, telling `progress`
/// how it goes.
pub fn fit(
    s: &LobesSettings,
    fit: &FitSettings,
    progress: &mut dyn FnMut(&FitProgress),
) -> Result<FitReport> {
    let grid = pem::default_s_grid();
    let s_fit: Vec<f64> = grid.iter().copied().filter(|&s| s <= MAX_FIT_S).collect();
    let clock = std::time::Instant::now();
    let targets = LobeTargets::new(s.face, &s_fit);
    let mut options = FitOptions::new(fit.entries, MAX_FIT_S);
    options.max_evaluations = fit.evaluations;
    let start_taps: Vec<LevelTaps> = fit.starts.iter().map(|f| f.taps()).collect();
    let r = pem::fit_level_taps(&targets, &start_taps, s.weighting, &options, progress)?;
    Ok(FitReport {
        starts: fit.starts.iter().map(|f| f.name()).collect(),
        entries: fit.entries,
        taps: r.taps,
        max_error: r.max_error,
        start_max_errors: r.start_max_errors,
        end_max_errors: r.end_max_errors,
        evaluations: r.evaluations,
        wall_seconds: clock.elapsed().as_secs_f64(),
    })
}

/// The fit's result as printed: the worst error, each start's improvement, and the table to
/// store as `pemlight_core::pem::FITTED_TAPS`.
pub fn fit_text(face: usize, weighting: Weighting, r: &FitReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "fit on {face}² faces, {weighting} weighting, {} entries from the 1×1 level up: \
         max E over s ∈ [1, {MAX_FIT_S}] and both impulses {:.4} ({} evaluations, {:.0} s)",
        r.entries, r.max_error, r.evaluations, r.wall_seconds
    );
    for ((name, a), b) in r
        .starts
        .iter()
        .zip(&r.start_max_errors)
        .zip(&r.end_max_errors)
    {
        let _ = writeln!(out, "  from {name}: {a:.4} → {b:.4}");
    }
    let table = r.taps.entries();
    let _ = writeln!(
        out,
        "pub const FITTED_TAPS: [[f32; 5]; {}] = [",
        table.len()
    );
    for (k, t) in table.iter().enumerate() {
        let _ = writeln!(out, "    {t:?}, // {0}×{0} level", 1usize << k);
    }
    let _ = writeln!(out, "];");
    out
}

/// The JSON output of the study.
pub fn report<'a>(
    face: usize,
    weighting: Weighting,
    results: &'a [FilterResult],
    fit: Option<FitReport>,
) -> Report<'a> {
    Report {
        face,
        weighting,
        filters: results
            .iter()
            .map(|(c, energy)| {
                (
                    c.filter.clone(),
                    FilterReport {
                        weights: c.taps,
                        s: &c.s,
                        lambda: &c.lambda,
                        rel_l1: &c.rel_l1,
                        rel_l1_corner: &c.rel_l1_corner,
                        rel_l1_volume_matched: &c.rel_l1_volume_matched,
                        lambda_corner: &c.lambda_corner,
                        lambda_volume_matched: &c.lambda_volume_matched,
                        summary: summary(c),
                        energy_drift: energy.clone(),
                    },
                )
            })
            .collect(),
        fit,
    }
}

/// Parses `--filters`: a comma-separated list, `paper` or `all`; errors name `--filters`.
pub fn parse_filters(list: &str) -> Result<Vec<FilterKind>> {
    let mut out = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        match item.to_ascii_lowercase().as_str() {
            "all" => out.extend(FilterKind::ALL),
            "paper" => out.extend(FilterKind::ALL_PAPER),
            _ => out.push(
                item.parse::<FilterKind>()
                    .map_err(|e| e.with_flag("--filters"))?,
            ),
        }
    }
    if out.is_empty() {
        anyhow::bail!("--filters: no filter given (expected a list such as sqrtcos,box or all)");
    }
    let mut seen = Vec::new();
    out.retain(|f| {
        let new = !seen.contains(f);
        seen.push(*f);
        new
    });
    Ok(out)
}

/// One filter's entry in the JSON output.
#[derive(Serialize)]
pub struct FilterReport<'a> {
    /// One 5-tap list, or one per level from the 1×1 level up ([`LevelTaps`]).
    weights: LevelTaps,
    s: &'a [f64],
    lambda: &'a [f64],
    rel_l1: &'a [f64],
    rel_l1_corner: &'a [f64],
    rel_l1_volume_matched: &'a [f64],
    lambda_corner: &'a [f64],
    lambda_volume_matched: &'a [f64],
    summary: Summary,
    energy_drift: BTreeMap<&'static str, EnergyDrift>,
}

/// The headline numbers of one filter.
#[derive(Serialize, Clone, Copy)]
pub struct Summary {
    e_s1: f64,
    e_s1_corner: f64,
    max_e_to_100: f64,
    max_e_to_1000: f64,
    max_e_to_1000_corner: f64,
    max_e_to_1000_both: f64,
    max_e_to_1000_volume_matched: f64,
}

fn max_up_to(s: &[f64], e: &[f64], s_max: f64) -> f64 {
    s.iter()
        .zip(e)
        .filter(|(s, _)| **s <= s_max * (1.0 + 1e-9))
        .map(|(_, e)| *e)
        .fold(0.0, f64::max)
}

/// The headline numbers of one calibration.
pub fn summary(c: &Calibration) -> Summary {
    Summary {
        e_s1: c.rel_l1[0],
        e_s1_corner: c.rel_l1_corner[0],
        max_e_to_100: max_up_to(&c.s, &c.rel_l1, 100.0).max(max_up_to(
            &c.s,
            &c.rel_l1_corner,
            100.0,
        )),
        max_e_to_1000: max_up_to(&c.s, &c.rel_l1, MAX_FIT_S),
        max_e_to_1000_corner: max_up_to(&c.s, &c.rel_l1_corner, MAX_FIT_S),
        max_e_to_1000_both: c.max_error_up_to(MAX_FIT_S),
        max_e_to_1000_volume_matched: max_up_to(&c.s, &c.rel_l1_volume_matched, MAX_FIT_S),
    }
}

/// The fit's result (`--fit`), as the JSON output holds it.
#[derive(Serialize, Clone, Debug)]
pub struct FitReport {
    /// Names of the starting filters.
    pub starts: Vec<String>,
    /// Entries of the fitted table, from the 1×1 level up.
    pub entries: usize,
    /// The fitted taps.
    pub taps: LevelTaps,
    /// Worst E over s ∈ [1, MAX_FIT_S] and both impulses.
    pub max_error: f64,
    /// That worst E of each start.
    pub start_max_errors: Vec<f64>,
    /// That worst E at the end of the search from each start.
    pub end_max_errors: Vec<f64>,
    /// Objective evaluations spent.
    pub evaluations: usize,
    /// Wall time of the fit, seconds.
    pub wall_seconds: f64,
}

/// The JSON output: every filter's calibration tables and the fit.
#[derive(Serialize)]
pub struct Report<'a> {
    face: usize,
    weighting: Weighting,
    filters: BTreeMap<String, FilterReport<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fit: Option<FitReport>,
}

/// By how much the per-level filters of the study (`fitted`, `fit-result`) beat the
/// best filter of the paper on the worst E over s ≤ 1000 and both impulses, when the study
/// has both kinds.
pub fn margin_text(results: &[FilterResult]) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let paper: Vec<String> = FilterKind::ALL_PAPER.iter().map(|f| f.name()).collect();
    let worst = |c: &Calibration| c.max_error_up_to(MAX_FIT_S);
    let best_paper = results
        .iter()
        .filter(|(c, _)| paper.contains(&c.filter))
        .min_by(|a, b| worst(&a.0).total_cmp(&worst(&b.0)));
    let Some((best, _)) = best_paper else {
        return out;
    };
    for (c, _) in results.iter().filter(|(c, _)| !paper.contains(&c.filter)) {
        let (a, b) = (worst(c), worst(best));
        let _ = writeln!(
            out,
            "{}: max E over s ≤ {MAX_FIT_S}, both impulses, {a:.4} against {b:.4} for the best \
             paper filter ({}): {:+.4} ({:+.1} %)",
            c.filter,
            best.filter,
            a - b,
            100.0 * (a - b) / b
        );
    }
    out
}

/// The lobe-error and energy-drift tables of the study's filters (faces of `face`).
pub fn tables_text(face: usize, weighting: Weighting, results: &[FilterResult]) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "lobe error E = ∫|K_s − K̃_λ| dω, {face}² faces, {weighting} weighting"
    );
    let _ = writeln!(
        out,
        "(E(1): s = 1 at the face centre / cube corner; both≤100, both≤1000: worst over s ≤ 100, \
         s ≤ 1000 and both impulses; ctr/crn≤1000: worst over s ≤ 1000 at the face centre / cube \
         corner; vol≤1000: face centre at the volume-matched λ)"
    );
    let _ = writeln!(
        out,
        "{:<12} {:>8} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>7}",
        "filter",
        "E(1)",
        "E(1)crn",
        "both≤100",
        "both≤1000",
        "ctr≤1000",
        "crn≤1000",
        "vol≤1000",
        "λ(1)"
    );
    for (c, _) in results {
        let s = summary(c);
        let _ = writeln!(
            out,
            "{:<12} {:>8.4} {:>8.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>7.3}",
            c.filter,
            s.e_s1,
            s.e_s1_corner,
            s.max_e_to_100,
            s.max_e_to_1000_both,
            s.max_e_to_1000,
            s.max_e_to_1000_corner,
            s.max_e_to_1000_volume_matched,
            c.lambda[0]
        );
    }
    for (c, _) in results {
        if c.taps.single().is_none() {
            let _ = writeln!(out, "{} taps per level, from the 1×1 level up:", c.filter);
            for (k, t) in c.taps.entries().iter().enumerate() {
                let _ = writeln!(out, "  {0:>4}×{0:<4} {t:?}", 1usize << k);
            }
        }
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "energy drift P_l/P_0 of a one-texel light at the 1×1 level (worst level in brackets)"
    );
    let _ = writeln!(
        out,
        "{:<12} {:>22} {:>22} {:>22} {:>22}",
        "filter", "uniform centre", "uniform corner", "solid-angle centre", "solid-angle corner"
    );
    let cell = |v: &[f64]| {
        let worst = v.iter().copied().fold(1.0f64, |m, r| {
            if (r - 1.0).abs() > (m - 1.0).abs() {
                r
            } else {
                m
            }
        });
        format!(
            "{:.4} ({:.4})",
            v.last().copied().unwrap_or(f64::NAN),
            worst
        )
    };
    for (c, energy) in results {
        let (u, sa) = (&energy["uniform"], &energy["solid-angle"]);
        let _ = writeln!(
            out,
            "{:<12} {:>22} {:>22} {:>22} {:>22}",
            c.filter,
            cell(&u.per_level_centre),
            cell(&u.per_level_corner),
            cell(&sa.per_level_centre),
            cell(&sa.per_level_corner)
        );
    }
    out
}

/// Blue for targets, as in the paper's Fig. 4.
const TARGET_BLUE: RGBColor = RGBColor(20, 60, 230);
/// Red for approximations.
const APPROX_RED: RGBColor = RGBColor(220, 20, 20);
/// Samples of each cross section over θ ∈ [−π, π].
const CROSS_SECTION_SAMPLES: usize = 721;

/// Fig. 4: cross sections of the s = 1 lobe and of each filter's approximation at its fitted
/// λ, for both impulses (each in its own plane through the impulse axis).
pub fn lobes_figure(face: usize, weighting: Weighting, cals: &[&Calibration]) -> Result<RgbImage> {
    let thetas: Vec<f64> = (0..CROSS_SECTION_SAMPLES)
        .map(|i| (i as f64 / (CROSS_SECTION_SAMPLES - 1) as f64 * 2.0 - 1.0) * std::f64::consts::PI)
        .collect();
    let target: Vec<(f64, f64)> = thetas
        .iter()
        .map(|&t| (t, phong_lobe(1.0, t.cos())))
        .collect();
    let panels: Vec<Panel> = cals
        .iter()
        .map(|c| {
            let mut curves = vec![Curve {
                label: "K_1 target".into(),
                points: target.clone(),
                color: TARGET_BLUE,
                dashed: false,
            }];
            for (imp, lambda, label, dashed) in [
                (Impulse::FaceCentre, c.lambda[0], "face centre", false),
                (Impulse::CubeCorner, c.lambda_corner[0], "cube corner", true),
            ] {
                let resp = ImpulseResponse::new(face, imp, &c.taps, weighting);
                let points = thetas
                    .iter()
                    .map(|&t| (t, resp.value(imp.cross_section_direction(t), lambda)))
                    .collect();
                curves.push(Curve {
                    label: format!("{label}, λ = {lambda:.2}"),
                    points,
                    color: APPROX_RED,
                    dashed,
                });
            }
            Panel {
                title: format!(
                    "{}: E = {:.3} / {:.3}",
                    c.filter, c.rel_l1[0], c.rel_l1_corner[0]
                ),
                curves,
            }
        })
        .collect();
    plot::polar_panels(
        &format!(
            "s = 1 lobe cross sections, {face}² faces, {weighting} weighting (E: centre / corner)"
        ),
        &panels,
        3,
    )
}

/// Fig. 5: E(s) against s for every filter, face-centre and cube-corner impulses in two panels.
pub fn errors_figure(face: usize, weighting: Weighting, cals: &[&Calibration]) -> Result<RgbImage> {
    let panel = |title: &str, corner: bool| Panel {
        title: title.into(),
        curves: cals
            .iter()
            .enumerate()
            .map(|(i, c)| Curve {
                label: c.filter.clone(),
                points: c
                    .s
                    .iter()
                    .zip(if corner { &c.rel_l1_corner } else { &c.rel_l1 })
                    .map(|(s, e)| (*s, *e))
                    .collect(),
                color: plot::palette(i),
                dashed: corner,
            })
            .collect(),
    };
    plot::log_x_panels(
        &format!("Lobe error against Phong exponent, {face}² faces, {weighting} weighting"),
        "s (Phong exponent)",
        "E = ∫|K_s − K̃_λ| dω",
        &[panel("face centre", false), panel("cube corner", true)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_lists_parse_and_errors_name_the_flag() {
        assert_eq!(parse_filters("all").unwrap().len(), 6);
        assert_eq!(parse_filters("paper").unwrap().len(), 5);
        assert_eq!(
            parse_filters("box, sqrtcos,box").unwrap(),
            vec![FilterKind::Box, FilterKind::SqrtCos]
        );
        let e = parse_filters("box,lanczos").unwrap_err().to_string();
        assert!(e.starts_with("--filters: unknown filter 'lanczos'"), "{e}");
        assert!(parse_filters(" , ")
            .unwrap_err()
            .to_string()
            .starts_with("--filters"));
    }

    fn request(face: usize, filters: &str) -> LobesRequest {
        LobesRequest {
            face,
            filters: filters.into(),
            weighting: "solid-angle".into(),
            fit: false,
            fit_start: "none".into(),
            fit_entries: None,
            fit_evaluations: 1,
        }
    }

    #[test]
    fn bad_face_weighting_and_fit_start_are_reported() {
        let e = LobesSettings::resolve(&request(96, "box"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--face"), "{e}");
        let mut r = request(8, "box");
        r.weighting = "area".into();
        let e = LobesSettings::resolve(&r).unwrap_err().to_string();
        assert!(e.starts_with("--weighting"), "{e}");
        let mut r = request(4, "none");
        r.fit = true;
        r.fit_start = "lanczos".into();
        let e = LobesSettings::resolve(&r).unwrap_err().to_string();
        assert!(e.starts_with("--fit-start"), "{e}");
    }
}
