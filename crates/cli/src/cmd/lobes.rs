//! `pemlight lobes`: the filter study of `pemlight_study::lobes` (the paper's §5 "Filter
//! Quality", Figs. 4, 5). This module holds the flags and the progress bars, prints the
//! tables (and with `--fit` the table to store as `pemlight_core::pem::FITTED_TAPS`), and
//! writes the JSON tables (`--json`) and the two figures (`--png`).

use super::common::{check_output_dir, check_output_folder, create_output_folder};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use pemlight_core::image_io::write_png_rgb8;
use pemlight_study::lobes::{self, LobesRequest, LobesSettings};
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
    /// Write `lobes_s1.png` (Fig. 4) and `error_vs_s.png` (Fig. 5) into this folder (made
    /// if missing; its parent must exist).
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

/// Runs `pemlight lobes`.
pub fn run(args: &LobesArgs) -> Result<()> {
    // The output paths first (the rule of `check_output_dir`): a missing folder is an error
    // before the study runs, never created.
    if let Some(p) = &args.json {
        check_output_dir(p, "--json")?;
    }
    if let Some(dir) = &args.png {
        check_output_folder(dir, "--png")?;
    }
    let settings = LobesSettings::resolve(&LobesRequest {
        face: args.face,
        filters: args.filters.clone(),
        weighting: args.weighting.clone(),
        fit: args.fit,
        fit_start: args.fit_start.clone(),
        fit_entries: args.fit_entries,
        fit_evaluations: args.fit_evaluations,
    })?;
    let (face, weighting) = (settings.face, settings.weighting);
    let fit = match &settings.fit {
        Some(f) => {
            let bar = ProgressBar::new(f.evaluations as u64).with_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations {elapsed} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let names: Vec<String> = f.starts.iter().map(|k| k.name()).collect();
            let r = lobes::fit(&settings, f, &mut |p| {
                bar.set_position(p.evaluations as u64);
                let stage = p.beta.map_or("max".to_string(), |b| format!("β = {b}"));
                bar.set_message(format!(
                    "from {}, {stage}, step {:.4}: best max E {:.4}",
                    names[p.start], p.step, p.best_max_error
                ));
            });
            bar.finish_and_clear();
            let r = r?;
            print!("{}", lobes::fit_text(face, weighting, &r));
            Some(r)
        }
        None => None,
    };

    let extra = fit.as_ref().map(|r| ("fit-result".to_string(), r.taps));
    let count = settings.filters.len() + usize::from(extra.is_some());
    let bar = ProgressBar::new(count as u64).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut started = false;
    let results = lobes::study(&settings, extra, &mut |name| {
        if std::mem::replace(&mut started, true) {
            bar.inc(1);
        }
        bar.set_message(name.to_string());
    });
    bar.finish_and_clear();

    print!("{}", lobes::tables_text(face, weighting, &results));
    print!("{}", lobes::margin_text(&results));

    if let Some(path) = &args.json {
        let report = lobes::report(face, weighting, &results, fit);
        pemlight_core::image_io::write_atomically(path, |w| {
            serde_json::to_writer_pretty(&mut *w, &report).map_err(|e| {
                pemlight_core::image_io::ImageWriteError::Encode {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                }
            })
        })
        .with_context(|| format!("--json: writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(dir) = &args.png {
        create_output_folder(dir, "--png")?;
        let calibrations: Vec<_> = results.iter().map(|(c, _)| c).collect();
        let lobes_png = dir.join("lobes_s1.png");
        write_plot(
            &lobes_png,
            lobes::lobes_figure(face, weighting, &calibrations)?,
        )?;
        let errors = dir.join("error_vs_s.png");
        write_plot(
            &errors,
            lobes::errors_figure(face, weighting, &calibrations)?,
        )?;
        println!("wrote {} and {}", lobes_png.display(), errors.display());
    }
    Ok(())
}

/// Writes a figure as PNG.
fn write_plot(path: &Path, img: image::RgbImage) -> Result<()> {
    write_png_rgb8(path, img.width(), img.height(), img.as_raw())
        .with_context(|| format!("writing plot {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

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
