//! `pemlight lobes`: the filter study of the paper's §5 "Filter Quality" (Figs. 4, 5). For each
//! filter it calibrates the pyramid (`pemlight_core::pem::calibrate`), prints the lobe errors
//! and energy drift, and optionally writes the JSON tables and the two figures; `--fit` finds
//! the fitted filter's taps.

use crate::plot::{self, Curve, Panel};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use pemlight_core::pem::{
    self, phong_lobe, Calibration, EnergyDrift, FilterKind, Impulse, ImpulseResponse, LobeTargets,
    Weighting, MAX_FIT_S,
};
use plotters::style::RGBColor;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Arguments of `pemlight lobes`.
#[derive(clap::Args, Debug)]
pub struct LobesArgs {
    /// Face size of the impulse cube maps (a power of two, at least 2).
    #[arg(long, default_value_t = 128)]
    pub face: usize,
    /// Comma-separated filters: none, gauss, gauss:SIGMA, box, cos, sqrtcos, fitted; `paper`
    /// for the paper's five, `all` for those and the fitted one.
    #[arg(long, default_value = "all")]
    pub filters: String,
    /// Texel weighting of the pyramid: uniform (the paper's plain mean) or solid-angle.
    #[arg(long, default_value = "solid-angle")]
    pub weighting: String,
    /// Write the calibration tables of every filter as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write `lobes_s1.png` (Fig. 4) and `error_vs_s.png` (Fig. 5) into this folder.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Fit the symmetric 5-tap filter minimising the worst E(s) over s ∈ [1, 1000] and both
    /// impulses (Nelder–Mead from --fit-start), print its taps and add it to the study as
    /// `fit-result`.
    #[arg(long)]
    pub fit: bool,
    /// Starting filter of the fit.
    #[arg(long, default_value = "sqrtcos")]
    pub fit_start: String,
    /// Nelder–Mead iterations of the fit.
    #[arg(long, default_value_t = 60)]
    pub fit_iterations: u64,
}

/// Parses `--filters`: a comma-separated list, `paper` or `all`; errors name `--filters`.
fn parse_filters(list: &str) -> Result<Vec<FilterKind>> {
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
struct FilterReport<'a> {
    weights: [f32; 5],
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
struct Summary {
    e_s1: f64,
    e_s1_corner: f64,
    max_e_to_100: f64,
    max_e_to_1000: f64,
    max_e_to_1000_corner: f64,
    max_e_to_1000_volume_matched: f64,
}

fn max_up_to(s: &[f64], e: &[f64], s_max: f64) -> f64 {
    s.iter()
        .zip(e)
        .filter(|(s, _)| **s <= s_max * (1.0 + 1e-9))
        .map(|(_, e)| *e)
        .fold(0.0, f64::max)
}

fn summary(c: &Calibration) -> Summary {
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
        max_e_to_1000_volume_matched: max_up_to(&c.s, &c.rel_l1_volume_matched, MAX_FIT_S),
    }
}

#[derive(Serialize)]
struct FitReport {
    start: String,
    taps: [f32; 5],
    max_error: f64,
    start_max_error: f64,
    evaluations: usize,
}

#[derive(Serialize)]
struct Report<'a> {
    face: usize,
    weighting: Weighting,
    filters: BTreeMap<String, FilterReport<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fit: Option<FitReport>,
}

/// Runs `pemlight lobes`.
pub fn run(args: &LobesArgs) -> Result<()> {
    pem::check_face_size(args.face, 2)?;
    let weighting: Weighting = args.weighting.parse()?;
    let mut filters: Vec<(String, [f32; 5])> = parse_filters(&args.filters)?
        .into_iter()
        .map(|f| (f.name(), f.taps()))
        .collect();
    let grid = pem::default_s_grid();

    let fit = if args.fit {
        let start: FilterKind = args
            .fit_start
            .parse()
            .map_err(|e: pem::FilterParseError| e.with_flag("--fit-start"))?;
        let s_fit: Vec<f64> = grid.iter().copied().filter(|&s| s <= MAX_FIT_S).collect();
        let targets = LobeTargets::new(args.face, &s_fit);
        let bar = ProgressBar::new_spinner();
        bar.set_message(format!("fitting from {start}"));
        let best = std::sync::Mutex::new(f64::INFINITY);
        let progress = |n: usize, taps: &[f32; 5], e: f64| {
            let mut b = best.lock().unwrap_or_else(|p| p.into_inner());
            if e < *b {
                *b = e;
            }
            bar.set_message(format!(
                "evaluation {n}: max E {e:.4} (best {:.4}) {taps:?}",
                *b
            ));
            bar.tick();
        };
        let r = pem::fit_symmetric_taps(
            &targets,
            &start.taps(),
            weighting,
            MAX_FIT_S,
            args.fit_iterations,
            &progress,
        )?;
        bar.finish_and_clear();
        println!(
            "fit on {}² faces, {} weighting, from {start}: max E over s ∈ [1, {MAX_FIT_S}] and both \
             impulses {:.4} (start {:.4}, {} evaluations)",
            args.face, weighting, r.max_error, r.start_max_error, r.evaluations
        );
        println!("pub const FITTED_TAPS: [f32; 5] = {:?};", r.taps);
        filters.push(("fit-result".to_string(), r.taps));
        Some(FitReport {
            start: start.name(),
            taps: r.taps,
            max_error: r.max_error,
            start_max_error: r.start_max_error,
            evaluations: r.evaluations,
        })
    } else {
        None
    };

    let targets = LobeTargets::new(args.face, &grid);
    let bar = ProgressBar::new(filters.len() as u64).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut results = Vec::new();
    for (name, taps) in &filters {
        bar.set_message(name.clone());
        let mut c = pem::calibrate_with(&targets, taps, weighting);
        c.filter = name.clone();
        let drift = |w| match FilterKind::from_taps(taps) {
            Some(f) => pem::energy_drift(args.face, &f, w),
            None => pem::energy_drift_taps(args.face, taps, w),
        };
        let energy = BTreeMap::from([
            ("uniform", drift(Weighting::Uniform)),
            ("solid-angle", drift(Weighting::SolidAngle)),
        ]);
        results.push((c, energy));
        bar.inc(1);
    }
    bar.finish_and_clear();

    print_tables(args.face, weighting, &results);

    if let Some(path) = &args.json {
        let report = Report {
            face: args.face,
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
        };
        write_json(path, &report)?;
        println!("wrote {}", path.display());
    }
    if let Some(dir) = &args.png {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--png: cannot create folder {}", dir.display()))?;
        let calibrations: Vec<&Calibration> = results.iter().map(|(c, _)| c).collect();
        let lobes = dir.join("lobes_s1.png");
        plot_lobes(&lobes, args.face, weighting, &calibrations)?;
        let errors = dir.join("error_vs_s.png");
        plot_errors(&errors, args.face, weighting, &calibrations)?;
        println!("wrote {} and {}", lobes.display(), errors.display());
    }
    Ok(())
}

fn print_tables(
    face: usize,
    weighting: Weighting,
    results: &[(Calibration, BTreeMap<&str, EnergyDrift>)],
) {
    println!("lobe error E = ∫|K_s − K̃_λ| dω, {face}² faces, {weighting} weighting");
    println!(
        "(E(1): s = 1; both≤100: worst over s ≤ 100 and both impulses; ctr/crn≤1000: worst over \
         s ≤ 1000 at the face centre / cube corner; vol≤1000: face centre at the volume-matched λ)"
    );
    println!(
        "{:<12} {:>8} {:>8} {:>10} {:>11} {:>11} {:>11} {:>7}",
        "filter", "E(1)", "E(1)crn", "both≤100", "ctr≤1000", "crn≤1000", "vol≤1000", "λ(1)"
    );
    for (c, _) in results {
        let s = summary(c);
        println!(
            "{:<12} {:>8.4} {:>8.4} {:>10.4} {:>11.4} {:>11.4} {:>11.4} {:>7.3}",
            c.filter,
            s.e_s1,
            s.e_s1_corner,
            s.max_e_to_100,
            s.max_e_to_1000,
            s.max_e_to_1000_corner,
            s.max_e_to_1000_volume_matched,
            c.lambda[0]
        );
    }
    println!();
    println!(
        "energy drift P_l/P_0 of a one-texel light at the 1×1 level (worst level in brackets)"
    );
    println!(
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
        println!(
            "{:<12} {:>22} {:>22} {:>22} {:>22}",
            c.filter,
            cell(&u.per_level_centre),
            cell(&u.per_level_corner),
            cell(&sa.per_level_centre),
            cell(&sa.per_level_corner)
        );
    }
}

fn write_json(path: &Path, report: &Report<'_>) -> Result<()> {
    pemlight_core::image_io::write_atomically(path, |w| {
        serde_json::to_writer_pretty(&mut *w, report).map_err(|e| {
            pemlight_core::image_io::ImageWriteError::Encode {
                path: path.to_path_buf(),
                message: e.to_string(),
            }
        })
    })
    .with_context(|| format!("--json: writing {}", path.display()))
}

/// Blue for targets, as in the paper's Fig. 4.
const TARGET_BLUE: RGBColor = RGBColor(20, 60, 230);
/// Red for approximations.
const APPROX_RED: RGBColor = RGBColor(220, 20, 20);
/// Samples of each cross section over θ ∈ [−π, π].
const CROSS_SECTION_SAMPLES: usize = 721;

/// Fig. 4: cross sections of the s = 1 lobe and of each filter's approximation at its fitted
/// λ, for both impulses (each in its own plane through the impulse axis).
fn plot_lobes(path: &Path, face: usize, weighting: Weighting, cals: &[&Calibration]) -> Result<()> {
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
        path,
        &format!(
            "s = 1 lobe cross sections, {face}² faces, {weighting} weighting (E: centre / corner)"
        ),
        &panels,
        3,
    )
}

/// Fig. 5: E(s) against s for every filter, face-centre and cube-corner impulses in two panels.
fn plot_errors(
    path: &Path,
    face: usize,
    weighting: Weighting,
    cals: &[&Calibration],
) -> Result<()> {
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
        path,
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

    fn args(face: usize, filters: &str) -> LobesArgs {
        LobesArgs {
            face,
            filters: filters.into(),
            weighting: "solid-angle".into(),
            json: None,
            png: None,
            fit: false,
            fit_start: "sqrtcos".into(),
            fit_iterations: 1,
        }
    }

    #[test]
    fn bad_face_and_weighting_are_reported() {
        let e = run(&args(96, "box")).unwrap_err().to_string();
        assert!(e.starts_with("--face"), "{e}");
        let mut a = args(8, "box");
        a.weighting = "area".into();
        let e = run(&a).unwrap_err().to_string();
        assert!(e.starts_with("--weighting"), "{e}");
    }

    /// A small study end to end: JSON with the documented keys, and both figures.
    #[test]
    fn small_study_writes_json_and_figures() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = args(8, "none,sqrtcos");
        a.json = Some(dir.path().join("lobes.json"));
        a.png = Some(dir.path().join("figs"));
        run(&a).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("lobes.json")).unwrap())
                .unwrap();
        assert_eq!(v["face"], 8);
        for name in ["none", "sqrtcos"] {
            let f = &v["filters"][name];
            for key in [
                "weights",
                "s",
                "lambda",
                "rel_l1",
                "rel_l1_corner",
                "rel_l1_volume_matched",
            ] {
                assert!(f[key].is_array(), "{name}.{key}");
            }
            assert_eq!(f["s"].as_array().unwrap().len(), 41);
        }
        assert!(dir.path().join("figs/lobes_s1.png").exists());
        assert!(dir.path().join("figs/error_vs_s.png").exists());
    }
}
