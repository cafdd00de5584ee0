//! `pemlight lobes`: the filter study of the paper's §5 "Filter Quality" (Figs. 4, 5). For each
//! filter it calibrates the pyramid (`pemlight_core::pem::calibrate`), prints the lobe errors
//! and energy drift, and optionally writes the JSON tables and the two figures; `--fit` finds
//! the fitted filter's per-level taps (`pemlight_core::pem::fit_level_taps`) and prints the
//! table to store as `pemlight_core::pem::FITTED_TAPS`.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use pemlight_core::pem::{
    self, phong_lobe, Calibration, EnergyDrift, FilterKind, FitOptions, FitProgress, Impulse,
    ImpulseResponse, LevelTaps, LobeTargets, Weighting, MAX_FIT_S,
};
use pemlight_study::plot::{self, Curve, Panel};
use plotters::style::RGBColor;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Largest `--face` of the study: every filter's impulse responses are computed on the CPU
/// for the whole s grid, which at 2048² faces already takes hours (the paper's study used
/// 128²); a larger face is a typo that would allocate gigabytes.
pub const MAX_STUDY_FACE: usize = 2048;

/// Most `--fit-evaluations`: the default fit converges in 3,000, and each evaluation is one
/// calibration of both impulses.
pub const MAX_FIT_EVALUATIONS: usize = 1_000_000;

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
    /// Fit one symmetric normalised 5-tap set per level minimising the worst E(s) over
    /// s ∈ [1, 1000] and both impulses (pattern search from each --fit-start), print the table
    /// and add it to the study as `fit-result`.
    #[arg(long)]
    pub fit: bool,
    /// Comma-separated starting filters of the fit (names as in --filters; `none` keeps the
    /// result from being worse than the plain MIP pyramid).
    #[arg(long, default_value = "none,box")]
    pub fit_start: String,
    /// Entries of the fitted table, from the 1×1 level up (the finer levels share the last
    /// one); default log2(--face), one per filtered level.
    #[arg(long)]
    pub fit_entries: Option<usize>,
    /// Objective evaluations of the fit at most (each one calibration of both impulses).
    #[arg(long, default_value_t = 3000)]
    pub fit_evaluations: usize,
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
struct Summary {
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
        max_e_to_1000_both: c.max_error_up_to(MAX_FIT_S),
        max_e_to_1000_volume_matched: max_up_to(&c.s, &c.rel_l1_volume_matched, MAX_FIT_S),
    }
}

#[derive(Serialize)]
struct FitReport {
    starts: Vec<String>,
    entries: usize,
    taps: LevelTaps,
    max_error: f64,
    start_max_errors: Vec<f64>,
    end_max_errors: Vec<f64>,
    evaluations: usize,
    wall_seconds: f64,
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
    if args.face > MAX_STUDY_FACE {
        anyhow::bail!(
            "--face {}: the study's impulse cubes are at most {MAX_STUDY_FACE}² per face",
            args.face
        );
    }
    if let Some(n) = args.fit_entries {
        if !(1..=pem::MAX_LEVEL_TAPS).contains(&n) {
            anyhow::bail!(
                "--fit-entries {n}: the fitted table has 1 to {} entries",
                pem::MAX_LEVEL_TAPS
            );
        }
    }
    if !(1..=MAX_FIT_EVALUATIONS).contains(&args.fit_evaluations) {
        anyhow::bail!(
            "--fit-evaluations {}: must be in 1..={MAX_FIT_EVALUATIONS}",
            args.fit_evaluations
        );
    }
    let weighting: Weighting = args.weighting.parse()?;
    let mut filters: Vec<(String, LevelTaps)> = parse_filters(&args.filters)?
        .into_iter()
        .map(|f| (f.name(), f.taps()))
        .collect();
    let grid = pem::default_s_grid();

    let fit = if args.fit {
        let r = run_fit(args, weighting, &grid)?;
        filters.push(("fit-result".to_string(), r.taps));
        Some(r)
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
        let drift = |w| pem::energy_drift_taps(args.face, taps, w);
        let energy = BTreeMap::from([
            ("uniform", drift(Weighting::Uniform)),
            ("solid-angle", drift(Weighting::SolidAngle)),
        ]);
        results.push((c, energy));
        bar.inc(1);
    }
    bar.finish_and_clear();

    print_tables(args.face, weighting, &results);
    print_margin(&results);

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

/// `--fit`: the per-level fit from every `--fit-start`, printed as the `FITTED_TAPS` table.
fn run_fit(args: &LobesArgs, weighting: Weighting, grid: &[f64]) -> Result<FitReport> {
    let starts = parse_filters(&args.fit_start)
        .map_err(|e| anyhow::anyhow!(e.to_string().replacen("--filters", "--fit-start", 1)))?;
    let entries = args.fit_entries.unwrap_or(args.face.ilog2() as usize);
    let s_fit: Vec<f64> = grid.iter().copied().filter(|&s| s <= MAX_FIT_S).collect();
    let clock = std::time::Instant::now();
    let targets = LobeTargets::new(args.face, &s_fit);
    let mut options = FitOptions::new(entries, MAX_FIT_S);
    options.max_evaluations = args.fit_evaluations;
    let bar = ProgressBar::new(options.max_evaluations as u64).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let names: Vec<String> = starts.iter().map(|f| f.name()).collect();
    let mut progress = |p: &FitProgress| {
        bar.set_position(p.evaluations as u64);
        let stage = p.beta.map_or("max".to_string(), |b| format!("β = {b}"));
        bar.set_message(format!(
            "from {}, {stage}, step {:.4}: best max E {:.4}",
            names[p.start], p.step, p.best_max_error
        ));
    };
    let start_taps: Vec<LevelTaps> = starts.iter().map(|f| f.taps()).collect();
    let r = pem::fit_level_taps(&targets, &start_taps, weighting, &options, &mut progress)?;
    bar.finish_and_clear();
    let wall_seconds = clock.elapsed().as_secs_f64();
    println!(
        "fit on {}² faces, {weighting} weighting, {entries} entries from the 1×1 level up: \
         max E over s ∈ [1, {MAX_FIT_S}] and both impulses {:.4} ({} evaluations, {:.0} s)",
        args.face, r.max_error, r.evaluations, wall_seconds
    );
    for ((name, a), b) in names.iter().zip(&r.start_max_errors).zip(&r.end_max_errors) {
        println!("  from {name}: {a:.4} → {b:.4}");
    }
    let table = r.taps.entries();
    println!("pub const FITTED_TAPS: [[f32; 5]; {}] = [", table.len());
    for (k, t) in table.iter().enumerate() {
        println!("    {t:?}, // {0}×{0} level", 1usize << k);
    }
    println!("];");
    Ok(FitReport {
        starts: names,
        entries,
        taps: r.taps,
        max_error: r.max_error,
        start_max_errors: r.start_max_errors,
        end_max_errors: r.end_max_errors,
        evaluations: r.evaluations,
        wall_seconds,
    })
}

/// Prints by how much the per-level filters of the study (`fitted`, `fit-result`) beat the
/// best filter of the paper on the worst E over s ≤ 1000 and both impulses, when the study
/// has both kinds.
fn print_margin(results: &[(Calibration, BTreeMap<&str, EnergyDrift>)]) {
    let paper: Vec<String> = FilterKind::ALL_PAPER.iter().map(|f| f.name()).collect();
    let worst = |c: &Calibration| c.max_error_up_to(MAX_FIT_S);
    let best_paper = results
        .iter()
        .filter(|(c, _)| paper.contains(&c.filter))
        .min_by(|a, b| worst(&a.0).total_cmp(&worst(&b.0)));
    let Some((best, _)) = best_paper else { return };
    for (c, _) in results.iter().filter(|(c, _)| !paper.contains(&c.filter)) {
        let (a, b) = (worst(c), worst(best));
        println!(
            "{}: max E over s ≤ {MAX_FIT_S}, both impulses, {a:.4} against {b:.4} for the best \
             paper filter ({}): {:+.4} ({:+.1} %)",
            c.filter,
            best.filter,
            a - b,
            100.0 * (a - b) / b
        );
    }
}

fn print_tables(
    face: usize,
    weighting: Weighting,
    results: &[(Calibration, BTreeMap<&str, EnergyDrift>)],
) {
    println!("lobe error E = ∫|K_s − K̃_λ| dω, {face}² faces, {weighting} weighting");
    println!(
        "(E(1): s = 1 at the face centre / cube corner; both≤100, both≤1000: worst over s ≤ 100, \
         s ≤ 1000 and both impulses; ctr/crn≤1000: worst over s ≤ 1000 at the face centre / cube \
         corner; vol≤1000: face centre at the volume-matched λ)"
    );
    println!(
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
        println!(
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
            println!("{} taps per level, from the 1×1 level up:", c.filter);
            for (k, t) in c.taps.entries().iter().enumerate() {
                println!("  {0:>4}×{0:<4} {t:?}", 1usize << k);
            }
        }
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
    let img = plot::polar_panels(
        &format!(
            "s = 1 lobe cross sections, {face}² faces, {weighting} weighting (E: centre / corner)"
        ),
        &panels,
        3,
    )?;
    write_plot(path, &img)
}

fn write_plot(path: &Path, img: &image::RgbImage) -> Result<()> {
    pemlight_core::image_io::write_png_rgb8(path, img.width(), img.height(), img.as_raw())
        .with_context(|| format!("writing plot {}", path.display()))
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
    let img = plot::log_x_panels(
        &format!("Lobe error against Phong exponent, {face}² faces, {weighting} weighting"),
        "s (Phong exponent)",
        "E = ∫|K_s − K̃_λ| dω",
        &[panel("face centre", false), panel("cube corner", true)],
    )?;
    write_plot(path, &img)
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
            fit_start: "none".into(),
            fit_entries: None,
            fit_evaluations: 1,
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

    /// `--fit` on a tiny face within its budget: the result joins the study, and the JSON
    /// holds the fit and the per-level weights of `fitted` (a list of 5-tap lists).
    #[test]
    fn fit_joins_the_study_and_the_json() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = args(4, "none,fitted");
        a.fit = true;
        a.fit_evaluations = 12;
        a.json = Some(dir.path().join("lobes.json"));
        run(&a).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("lobes.json")).unwrap())
                .unwrap();
        let fit = &v["fit"];
        assert!(fit["evaluations"].as_u64().unwrap() <= 12, "{fit}");
        assert_eq!(fit["entries"], 2);
        let (start, end) = (&fit["start_max_errors"][0], &fit["end_max_errors"][0]);
        assert!(end.as_f64().unwrap() <= start.as_f64().unwrap(), "{fit}");
        assert!(v["filters"]["fit-result"]["weights"].is_array());
        let fitted = &v["filters"]["fitted"]["weights"];
        assert_eq!(
            fitted.as_array().unwrap().len(),
            pemlight_core::pem::FITTED_TAPS.len()
        );
        assert!(fitted[0].is_array(), "{fitted}");
        let mut bad = args(4, "none");
        bad.fit = true;
        bad.fit_start = "lanczos".into();
        let e = run(&bad).unwrap_err().to_string();
        assert!(e.starts_with("--fit-start"), "{e}");
    }
}
