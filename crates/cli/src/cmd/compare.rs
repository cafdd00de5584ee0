//! `pemlight compare`: error metrics of a render against a reference (RMSE and relative MSE
//! on linear values, PSNR and mean FLIP on the tone-mapped images), optionally inside a
//! mask, with a JSON report and a false-colour FLIP image.

use super::common::{check_exposure, check_output_dir, write_json};
use anyhow::{bail, Context};
use pemlight_core::tonemap::ToneMapper;
use pemlight_reference::compare::{
    compare, load_image, mask_from_image, Comparison, REL_MSE_EPSILON,
};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The reference image: linear OpenEXR, or an sRGB PNG (linearised first).
    #[arg(value_name = "REF")]
    pub reference: PathBuf,
    /// The image to judge, of the same size.
    #[arg(value_name = "TEST")]
    pub test: PathBuf,
    /// Compare only where this image is bright (any channel above 0.5 linear), such as the
    /// `.mask.png` that `pemlight reference --aov-prefix` writes.
    #[arg(long, value_name = "FILE")]
    pub mask: Option<PathBuf>,
    /// Write the metrics as JSON (keys `rmse`, `rel_mse`, `psnr`, `flip`, …; `psnr` is null
    /// for identical images).
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write the per-pixel FLIP error in false colour (magma) as a PNG; masked-out pixels
    /// are grey.
    #[arg(long, value_name = "PNG")]
    pub diff: Option<PathBuf>,
    /// Tone mapping applied to both images before PSNR and FLIP.
    #[arg(long, value_enum, default_value_t = TonemapArg::PbrNeutral)]
    pub tonemap: TonemapArg,
    /// Exposure in stops applied before tone mapping.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "STOPS",
        allow_negative_numbers = true
    )]
    pub exposure: f32,
}

/// `--tonemap` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TonemapArg {
    PbrNeutral,
    Aces,
    Clamp,
}

impl From<TonemapArg> for ToneMapper {
    fn from(t: TonemapArg) -> Self {
        match t {
            TonemapArg::PbrNeutral => ToneMapper::PbrNeutral,
            TonemapArg::Aces => ToneMapper::Aces,
            TonemapArg::Clamp => ToneMapper::Clamp,
        }
    }
}

fn load(path: &Path, role: &str) -> anyhow::Result<pemlight_core::image_io::RgbImage> {
    load_image(path).with_context(|| format!("cannot use {role} image {}", path.display()))
}

/// The JSON report.
fn report(args: &CompareArgs, c: &Comparison) -> serde_json::Value {
    serde_json::json!({
        "reference": args.reference,
        "test": args.test,
        "mask": args.mask,
        "width": c.width,
        "height": c.height,
        "pixels": c.pixels,
        "rmse": c.rmse,
        "rel_mse": c.rel_mse,
        "rel_mse_epsilon": REL_MSE_EPSILON,
        // JSON has no infinity: identical images give null.
        "psnr": if c.psnr.is_finite() { Some(c.psnr) } else { None },
        "flip": c.flip,
        "tonemap": ToneMapper::from(args.tonemap),
        "exposure": args.exposure,
    })
}

pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    check_exposure("--exposure", args.exposure)?;
    if let Some(p) = &args.json {
        check_output_dir(p, "--json")?;
    }
    if let Some(p) = &args.diff {
        check_output_dir(p, "--diff")?;
    }
    let reference = load(&args.reference, "reference")?;
    let test = load(&args.test, "test")?;
    let mask = match &args.mask {
        Some(path) => {
            let m = load(path, "mask")?;
            if (m.width, m.height) != (reference.width, reference.height) {
                bail!(
                    "mask {} is {}×{}, but the reference {} is {}×{}",
                    path.display(),
                    m.width,
                    m.height,
                    args.reference.display(),
                    reference.width,
                    reference.height
                );
            }
            Some(mask_from_image(&m))
        }
        None => None,
    };
    let c = compare(
        &reference,
        &test,
        mask.as_deref(),
        args.tonemap.into(),
        args.exposure,
    )
    .with_context(|| {
        format!(
            "cannot compare {} (reference) with {} (test)",
            args.reference.display(),
            args.test.display()
        )
    })?;

    let psnr = if c.psnr.is_finite() {
        format!("{:.2} dB", c.psnr)
    } else {
        "inf (identical)".to_string()
    };
    println!(
        "{} vs {}: {}×{}, {} pixels compared",
        args.test.display(),
        args.reference.display(),
        c.width,
        c.height,
        c.pixels
    );
    println!("  rmse     {:.6}", c.rmse);
    println!("  rel_mse  {:.6}  (ε = {REL_MSE_EPSILON})", c.rel_mse);
    println!("  psnr     {psnr}");
    println!("  flip     {:.6}", c.flip);

    if let Some(p) = &args.json {
        write_json(p, &report(args, &c))?;
    }
    if let Some(p) = &args.diff {
        c.write_error_png(p)
            .with_context(|| format!("cannot write --diff {}", p.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use pemlight_core::image_io::{write_exr, write_png_rgb8, RgbImage};

    fn args(dir: &Path, reference: &str, test: &str) -> CompareArgs {
        CompareArgs {
            reference: dir.join(reference),
            test: dir.join(test),
            mask: None,
            json: Some(dir.join("metrics.json")),
            diff: Some(dir.join("diff.png")),
            tonemap: TonemapArg::PbrNeutral,
            exposure: 0.0,
        }
    }

    fn setup(dir: &Path) {
        let a = RgbImage::filled(6, 4, Vec3::splat(0.5));
        let mut b = a.clone();
        *b.get_mut(1, 1) = Vec3::splat(2.0);
        write_exr(&dir.join("a.exr"), &a).unwrap();
        write_exr(&dir.join("b.exr"), &b).unwrap();
        write_exr(&dir.join("small.exr"), &RgbImage::filled(3, 4, Vec3::ONE)).unwrap();
        // Mask: everything but pixel (1, 1).
        let mut m = vec![255u8; 6 * 4 * 3];
        m[(6 + 1) * 3..(6 + 1) * 3 + 3].fill(0);
        write_png_rgb8(&dir.join("mask.png"), 6, 4, &m).unwrap();
        std::fs::write(dir.join("corrupt.exr"), [0x76, 0x2f, 0x31, 0x01, 0, 0, 0]).unwrap();
    }

    fn json(dir: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
    }

    #[test]
    fn writes_the_metrics_and_the_error_image() {
        let dir = tempfile::tempdir().unwrap();
        setup(dir.path());
        run(&args(dir.path(), "a.exr", "b.exr")).unwrap();
        let j = json(dir.path());
        // One pixel of 24 differs by 1.5 in every channel: RMSE = 1.5/√24.
        let rmse = j["rmse"].as_f64().unwrap();
        assert!((rmse - 1.5 / 24f64.sqrt()).abs() < 1e-6, "{rmse}");
        for key in ["rel_mse", "psnr", "flip"] {
            assert!(j[key].as_f64().unwrap() > 0.0, "{key}: {}", j[key]);
        }
        let diff = pemlight_reference::compare::load_image(&dir.path().join("diff.png")).unwrap();
        assert_eq!((diff.width, diff.height), (6, 4));

        // Masking the one differing pixel out leaves identical images: PSNR is null.
        let mut a = args(dir.path(), "a.exr", "b.exr");
        a.mask = Some(dir.path().join("mask.png"));
        run(&a).unwrap();
        let j = json(dir.path());
        assert_eq!(j["rmse"].as_f64(), Some(0.0));
        assert!(j["psnr"].is_null());
        assert_eq!(j["pixels"], 23);
    }

    #[test]
    fn bad_input_names_the_file_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        setup(dir.path());
        let before = std::fs::read_dir(dir.path()).unwrap().count();
        let cases = [
            (args(dir.path(), "a.exr", "missing.exr"), "missing.exr"),
            (args(dir.path(), "corrupt.exr", "a.exr"), "corrupt.exr"),
            (args(dir.path(), "a.exr", "small.exr"), "3×4"),
        ];
        for (a, needle) in cases {
            let e = format!("{:#}", run(&a).unwrap_err());
            assert!(e.contains(needle), "{e}");
        }
        let e = format!(
            "{:#}",
            run(&args(dir.path(), "a.exr", "small.exr")).unwrap_err()
        );
        assert!(e.contains("6×4") && e.contains("small.exr"), "{e}");
        let mut a = args(dir.path(), "small.exr", "small.exr");
        a.mask = Some(dir.path().join("mask.png"));
        let e = format!("{:#}", run(&a).unwrap_err());
        assert!(e.contains("mask.png"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), before);
    }
}
