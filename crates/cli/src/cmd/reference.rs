//! `pemlight reference`: the ground-truth image of a scene (docs/design.md "Ground truth"), by
//! Monte Carlo with exact visibility, from exactly the scene flags of `pemlight render`.
//!
//! Writes the linear radiance as OpenEXR (`--out`), a tone-mapped PNG preview beside it
//! (same name, `.png`), and with `--aov-prefix P` the AOVs: at the pixel centres
//! `P.position.exr` (world position, metres) and `P.normal.exr` (shading normal after the
//! two-sided rule); `P.mask.png` (white where meshes cover at least half of the pixel's
//! primary rays: with `--pixel-filter center`, where the centre ray hits) and `P.stderr.exr`
//! (standard error of each pixel's estimate).

use super::common::{check_output_dir, check_range, write_json, MAX_SPP, MAX_THREADS};
use crate::scene_args::SceneArgs;
use anyhow::{bail, Context};
use pemlight_core::env::load_environment;
use pemlight_core::image_io::{write_exr, write_image_pair, write_png_rgb8};
use pemlight_reference::{PixelFilter, ReferenceImage, ReferenceSettings, Renderer, Strategy};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ReferenceArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Samples per pixel (≥ 1); each sample traces up to three shadow rays.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub spp: u32,
    /// Seed of the random streams: the same seed gives the same image on any thread count.
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Worker threads; 0 uses every core.
    #[arg(long, default_value_t = 0, value_name = "T")]
    pub threads: usize,
    /// Output image: linear OpenEXR (`.exr`); the PNG preview goes beside it.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Also write the AOVs as `P.position.exr`, `P.normal.exr`, `P.mask.png`, `P.stderr.exr`.
    #[arg(long, value_name = "P")]
    pub aov_prefix: Option<PathBuf>,
    /// Pixel filter: `box` (each sample through its own stratified, jittered point of the
    /// pixel: the mean over the pixel square, what `render`'s multisampling resolves) or
    /// `center` (every sample through the pixel centre, no anti-aliasing, as `--msaa 1`).
    #[arg(long, value_enum, default_value_t = PixelFilterArg::Box, value_name = "F")]
    pub pixel_filter: PixelFilterArg,
    /// Sampling strategy: `mis` (environment and material lobes combined), or one alone
    /// (`environment`, `material`) to check the estimator.
    #[arg(long, value_enum, default_value_t = StrategyArg::Mis)]
    pub strategy: StrategyArg,
    /// Write the settings and statistics (rays, seconds, rays per second) as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `--pixel-filter` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFilterArg {
    Box,
    Center,
}

impl From<PixelFilterArg> for PixelFilter {
    fn from(f: PixelFilterArg) -> Self {
        match f {
            PixelFilterArg::Box => PixelFilter::Box,
            PixelFilterArg::Center => PixelFilter::Center,
        }
    }
}

/// `--strategy` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrategyArg {
    Mis,
    Environment,
    Material,
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Self {
        match s {
            StrategyArg::Mis => Strategy::Mis,
            StrategyArg::Environment => Strategy::EnvironmentOnly,
            StrategyArg::Material => Strategy::MaterialOnly,
        }
    }
}

/// `P` + `suffix` (the prefix may contain dots, so this appends rather than replacing an
/// extension).
fn with_suffix(prefix: &Path, suffix: &str) -> PathBuf {
    let mut s: OsString = prefix.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// The AOV files of `--aov-prefix`, in writing order.
fn aov_paths(prefix: &Path) -> [PathBuf; 4] {
    [".position.exr", ".normal.exr", ".mask.png", ".stderr.exr"].map(|s| with_suffix(prefix, s))
}

/// Thousands separators for counts in the summary.
fn grouped(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    out
}

fn write_aovs(prefix: &Path, out: &ReferenceImage) -> anyhow::Result<()> {
    let [position, normal, mask, stderr] = aov_paths(prefix);
    let a = &out.aovs;
    write_exr(&position, &a.position)
        .with_context(|| format!("cannot write {}", position.display()))?;
    write_exr(&normal, &a.normal).with_context(|| format!("cannot write {}", normal.display()))?;
    let bytes: Vec<u8> = a
        .hit
        .iter()
        .flat_map(|&h| [if h { 255 } else { 0 }; 3])
        .collect();
    write_png_rgb8(
        &mask,
        a.position.width as u32,
        a.position.height as u32,
        &bytes,
    )
    .with_context(|| format!("cannot write {}", mask.display()))?;
    write_exr(&stderr, &a.std_error)
        .with_context(|| format!("cannot write {}", stderr.display()))?;
    Ok(())
}

pub fn run(args: &ReferenceArgs) -> anyhow::Result<()> {
    // Every check that can fail on input comes before the render, so that a bad flag or
    // file costs nothing and leaves no output.
    let is_exr = args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !is_exr {
        bail!(
            "--out {}: the reference is written as OpenEXR; name a .exr file",
            args.out.display()
        );
    }
    check_output_dir(&args.out, "--out")?;
    if let Some(p) = &args.aov_prefix {
        check_output_dir(&with_suffix(p, ".mask.png"), "--aov-prefix")?;
    }
    if let Some(p) = &args.json {
        check_output_dir(p, "--json")?;
    }
    if args.spp == 0 {
        bail!("--spp 0: at least one sample per pixel is needed");
    }
    check_range("--spp", args.spp, 1, MAX_SPP)?;
    check_range("--threads", args.threads, 0, MAX_THREADS)?;
    let (scene, settings) = args.scene.resolve()?;
    let (env, _report) = load_environment(&scene.env.source, &settings.env_options(&scene))
        .with_context(|| format!("cannot load the environment {}", scene.env.source))?;
    let renderer = Renderer::new(&scene, &env).context("cannot render the reference")?;

    let reference_settings = ReferenceSettings {
        spp: args.spp,
        seed: args.seed,
        threads: args.threads,
        show_background: settings.background,
        strategy: args.strategy.into(),
        visibility: settings.shadows.visibility,
        pixel_filter: args.pixel_filter.into(),
    };
    let rows = scene.camera.height as u64;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(rows)
    };
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("reference {bar:40} {pos}/{len} rows, {eta} left")
    {
        bar.set_style(style);
    }
    let out = renderer
        .render_with_progress(&reference_settings, &|p| {
            bar.set_position(p.rows_done as u64)
        })
        .context("cannot render the reference")?;
    bar.finish_and_clear();

    let preview = args.out.with_extension("png");
    write_image_pair(
        &preview,
        &args.out,
        &out.image,
        settings.tonemap,
        settings.exposure,
    )
    .with_context(|| {
        format!(
            "cannot write --out {} and its preview {}",
            args.out.display(),
            preview.display()
        )
    })?;
    if let Some(p) = &args.aov_prefix {
        write_aovs(p, &out)?;
    }

    let s = &out.stats;
    println!(
        "reference: {}×{}, {} spp, {} triangles, seed {}, pixel filter {}",
        s.width,
        s.height,
        s.spp,
        grouped(s.triangles as u64),
        args.seed,
        reference_settings.pixel_filter.as_str()
    );
    println!(
        "  {} rays ({} primary, {} shadow) in {:.2} s: {:.3} Mrays/s (setup {:.2} s)",
        grouped(s.rays_traced),
        grouped(s.primary_rays),
        grouped(s.shadow_rays),
        s.render_seconds,
        s.rays_per_second / 1e6,
        s.setup_seconds
    );
    let mut written = vec![args.out.clone(), preview];
    if let Some(p) = &args.aov_prefix {
        written.extend(aov_paths(p));
    }
    println!(
        "  wrote {}",
        written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(p) = &args.json {
        let report = serde_json::json!({
            "out": args.out,
            "settings": reference_settings,
            "stats": s,
        });
        write_json(p, &report)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_append_to_dotted_prefixes() {
        let [p, n, m, s] = aov_paths(Path::new("out/run.v2"));
        assert_eq!(p, PathBuf::from("out/run.v2.position.exr"));
        assert_eq!(n, PathBuf::from("out/run.v2.normal.exr"));
        assert_eq!(m, PathBuf::from("out/run.v2.mask.png"));
        assert_eq!(s, PathBuf::from("out/run.v2.stderr.exr"));
    }

    #[test]
    fn counts_are_grouped_by_thousands() {
        assert_eq!(grouped(0), "0");
        assert_eq!(grouped(999), "999");
        assert_eq!(grouped(1000), "1,000");
        assert_eq!(grouped(12_345_678), "12,345,678");
    }

    fn args(dir: &Path, out: &str) -> ReferenceArgs {
        ReferenceArgs {
            scene: SceneArgs {
                size: Some((12, 8)),
                face: Some(8),
                ..SceneArgs::default()
            },
            spp: 2,
            seed: 3,
            threads: 1,
            out: dir.join(out),
            aov_prefix: Some(dir.join("aov")),
            pixel_filter: PixelFilterArg::Box,
            strategy: StrategyArg::Mis,
            json: Some(dir.join("stats.json")),
            quiet: true,
        }
    }

    fn files(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn writes_the_image_its_preview_the_aovs_and_the_statistics() {
        let dir = tempfile::tempdir().unwrap();
        run(&args(dir.path(), "ref.exr")).unwrap();
        assert_eq!(
            files(dir.path()),
            [
                "aov.mask.png",
                "aov.normal.exr",
                "aov.position.exr",
                "aov.stderr.exr",
                "ref.exr",
                "ref.png",
                "stats.json"
            ]
        );
        let img = pemlight_reference::compare::load_image(&dir.path().join("ref.exr")).unwrap();
        assert_eq!((img.width, img.height), (12, 8));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap())
                .unwrap();
        // 12×8 pixels, each with its 2 box-filtered samples' rays and the centre ray of the AOVs.
        assert_eq!(json["stats"]["primary_rays"], 96 * 3);
        assert_eq!(json["settings"]["pixel_filter"], "box");
        assert!(json["stats"]["rays_per_second"].as_f64().unwrap() > 0.0);
    }

    #[test]
    fn bad_input_names_the_culprit_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let e = run(&args(dir.path(), "ref.png")).unwrap_err();
        assert!(format!("{e:#}").contains("--out"), "{e:#}");

        let mut a = args(dir.path(), "ref.exr");
        a.scene.mesh = Some(dir.path().join("no-such-mesh.obj"));
        let e = run(&a).unwrap_err();
        assert!(format!("{e:#}").contains("no-such-mesh.obj"), "{e:#}");

        let mut a = args(dir.path(), "ref.exr");
        a.scene.env = Some(pemlight_core::scene::EnvSource::File(
            dir.path().join("no-sky.hdr"),
        ));
        let e = run(&a).unwrap_err();
        assert!(format!("{e:#}").contains("no-sky.hdr"), "{e:#}");

        let mut a = args(dir.path(), "ref.exr");
        a.spp = 0;
        let e = run(&a).unwrap_err();
        assert!(format!("{e:#}").contains("--spp"), "{e:#}");

        let mut a = args(dir.path(), "missing-folder/ref.exr");
        a.aov_prefix = None;
        let e = run(&a).unwrap_err();
        assert!(format!("{e:#}").contains("missing-folder"), "{e:#}");

        assert!(files(dir.path()).is_empty(), "{:?}", files(dir.path()));
    }
}
