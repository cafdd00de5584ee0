//! `pemlight bench`: the performance study of `pemlight_study::bench` (frame time against
//! N, memory, PEM rebuild). This module holds the flags, the progress bar, the printed report
//! and the `--json`, `--csv` and `--png` files. Every check that can fail on input comes
//! before the first frame.

use super::common::{check_output_dir, write_json};
use super::info::BackendArg;
use anyhow::{bail, Context};
use pemlight_core::image_io::{write_atomically, write_png_rgb8, ImageWriteError};
use pemlight_core::scene::file::parse_size;
use pemlight_core::scene::settings::{parse_name, RenderMode, ShadowFormat, ShadowMode};
use pemlight_gpu::context::{ContextOptions, GpuContext};
use pemlight_gpu::pem::PemFormat;
use pemlight_study::bench::{
    csv_text, plot_image, text_report, BenchInputs, BenchProgress, BenchRequest, BenchSettings,
};
use pemlight_study::data::data_dir;
use std::path::{Path, PathBuf};

/// `--mode` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeArg {
    /// All PEMs and shadow maps in one shading pass.
    Single,
    /// The paper's scheme: `--pems-per-pass` PEMs and shadow maps per pass.
    PaperMultipass,
    /// Both, one after the other.
    Both,
}

impl ModeArg {
    /// The render modes this value stands for.
    pub fn modes(self) -> Vec<RenderMode> {
        match self {
            ModeArg::Single => vec![RenderMode::Single],
            ModeArg::PaperMultipass => vec![RenderMode::PaperMultipass],
            ModeArg::Both => vec![RenderMode::Single, RenderMode::PaperMultipass],
        }
    }
}

fn parse_pem_format(s: &str) -> Result<PemFormat, String> {
    s.parse::<PemFormat>().map_err(|e| e.to_string())
}

fn parse_shadow_format(s: &str) -> Result<ShadowFormat, String> {
    parse_name(s)
}

fn parse_shadow_mode(s: &str) -> Result<ShadowMode, String> {
    parse_name(s)
}

/// The flags of `pemlight bench` (`pemlight_study::bench`'s module docs). Every flag left out
/// takes the value of `QUICK` under `--quick`, else its documented default.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scenes: `teapot`, `dragon` (from the data folder, $PEMLIGHT_DATA, default
    /// ../shared/data) or a mesh/scene file; repeat the flag or separate by commas.
    /// Default: teapot and dragon (the teapot alone with --quick).
    #[arg(
        long = "scene",
        value_name = "teapot|dragon|FILE",
        value_delimiter = ','
    )]
    pub scenes: Vec<String>,
    /// Numbers of lights N, comma separated (sorted, duplicates dropped).
    /// Default: 6,12,24,48,96,192,384,768.
    #[arg(long, value_name = "N,N,…", value_delimiter = ',')]
    pub lights: Option<Vec<usize>>,
    /// Image size. Default: 960x540.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Timed frames per case; the median is reported. Default: 10.
    #[arg(long, value_name = "K")]
    pub frames: Option<usize>,
    /// Untimed frames before the timed ones. Default: 2.
    #[arg(long, value_name = "W")]
    pub warmup: Option<usize>,
    /// Lighting and shadow modes to time, comma separated (`regions`, `paper`, `none`, `ao`,
    /// `lights`). Default: regions,lights (the default method and its cheapest baseline, so
    /// that their frame-time ratio comes from one run).
    #[arg(long, value_name = "MODE,…", value_delimiter = ',', value_parser = parse_shadow_mode)]
    pub shadows: Option<Vec<ShadowMode>>,
    /// Render mode: `single`, `paper-multipass` or `both` (the default).
    #[arg(long, value_enum, value_name = "MODE")]
    pub mode: Option<ModeArg>,
    /// A short run for software Vulkan: 160x120, N = 6,24, 3 frames, the teapot (or the
    /// built-in scene without the data folder), faces of 64, shadow maps of 64.
    #[arg(long)]
    pub quick: bool,
    /// Environment map (.hdr/.exr, a folder of six faces) or `default` (the built-in one,
    /// the default).
    #[arg(long, value_name = "FILE|default")]
    pub env: Option<String>,
    /// Cube-map face size of the environment and the PEMs (a power of two). Default: 128.
    #[arg(long, value_name = "S")]
    pub face: Option<usize>,
    /// PEM texture format: `f16` (rgba16float, the default) or `f32`.
    #[arg(long, value_name = "f16|f32", value_parser = parse_pem_format)]
    pub pem_format: Option<PemFormat>,
    /// Shadow-map size, texels per side. Default: 512.
    #[arg(long, value_name = "N")]
    pub shadow_map: Option<u32>,
    /// Shadow-map format: `rg32f` (the default) or `rg16f`.
    #[arg(long, value_name = "FORMAT", value_parser = parse_shadow_format)]
    pub shadow_format: Option<ShadowFormat>,
    /// PEMs per pass in paper-multipass mode. Default: 12 (the paper's).
    #[arg(long, value_name = "N")]
    pub pems_per_pass: Option<usize>,
    /// Timed runs of each PEM rebuild; the median is reported. Default: 3.
    #[arg(long, value_name = "R")]
    pub rebuild_runs: Option<usize>,
    /// Numbers of lights of the PEM rebuild section, comma separated. Default: --lights.
    #[arg(long, value_name = "N,N,…", value_delimiter = ',')]
    pub rebuild_lights: Option<Vec<usize>>,
    /// Face sizes of the PEM rebuild section, comma separated (powers of two). Default:
    /// --face.
    #[arg(long, value_name = "S,S,…", value_delimiter = ',')]
    pub rebuild_faces: Option<Vec<usize>>,
    /// Skip the frame-time section (memory and rebuild only).
    #[arg(long)]
    pub no_frames: bool,
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// Write the whole report as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write the whole report as CSV (one measurement per row).
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Plot frame time against N (one line per scene and mode) as PNG.
    #[arg(long, value_name = "OUT")]
    pub png: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl BenchArgs {
    /// The request these flags make.
    pub fn request(&self) -> BenchRequest {
        BenchRequest {
            scenes: self.scenes.clone(),
            lights: self.lights.clone(),
            size: self.size,
            frames: self.frames,
            warmup: self.warmup,
            shadows: self.shadows.clone(),
            modes: self.mode.map(ModeArg::modes),
            quick: self.quick,
            env: self.env.clone(),
            face: self.face,
            pem_format: self.pem_format,
            shadow_map: self.shadow_map,
            shadow_format: self.shadow_format,
            pems_per_pass: self.pems_per_pass,
            rebuild_runs: self.rebuild_runs,
            rebuild_lights: self.rebuild_lights.clone(),
            rebuild_faces: self.rebuild_faces.clone(),
            no_frames: self.no_frames,
        }
    }

    /// The settings of these flags; `data_dir` resolves `teapot` and `dragon`. Besides the
    /// settings' own checks, `--png` needs at least two light counts (a line needs two
    /// points).
    pub fn settings(&self, data_dir: &Path) -> anyhow::Result<BenchSettings> {
        let s = BenchSettings::resolve(&self.request(), data_dir)?;
        if let Some(png) = self.png.as_ref().filter(|_| !self.no_frames) {
            if s.lights.len() < 2 {
                bail!(
                    "--png {}: the plot of time against N needs at least two --lights values, \
                     got {:?}",
                    png.display(),
                    s.lights
                );
            }
        }
        Ok(s)
    }
}

/// Runs `pemlight bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    // Every check that can fail on input comes before the first frame.
    let s = args.settings(&data_dir())?;
    for (path, flag) in [
        (&args.json, "--json"),
        (&args.csv, "--csv"),
        (&args.png, "--png"),
    ] {
        if let Some(p) = path {
            check_output_dir(p, flag)?;
        }
    }
    let inputs = BenchInputs::load(&s)?;
    for n in &inputs.notes {
        eprintln!("note: {n}");
    }
    let ctx = GpuContext::new(&ContextOptions {
        backend: args.backend.into(),
    })
    .context("pemlight bench needs a GPU adapter")?;

    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "bench {bar:30} {pos}/{len} runs, {elapsed} ({eta} left): {msg}",
    ) {
        bar.set_style(style);
    }
    let report = pemlight_study::bench::run(&s, inputs, &ctx, &mut |p| match p {
        BenchProgress::Start { runs } => bar.set_length(runs as u64),
        BenchProgress::Step(what) => bar.set_message(what),
        BenchProgress::Note(note) => bar.println(note),
        BenchProgress::Done => bar.inc(1),
    });
    bar.finish_and_clear();
    let report = report?;

    print!("{}", text_report(&report));
    if let Some(p) = &args.json {
        write_json(p, &serde_json::to_value(&report)?)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &args.csv {
        let text = csv_text(&report)?;
        write_atomically(p, |w| {
            std::io::Write::write_all(w, text.as_bytes()).map_err(|source| ImageWriteError::Io {
                path: p.to_path_buf(),
                source,
            })
        })
        .with_context(|| format!("cannot write --csv {}", p.display()))?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &args.png {
        plot_image(&report)
            .and_then(|img| {
                write_png_rgb8(p, img.width(), img.height(), img.as_raw())
                    .with_context(|| format!("writing plot {}", p.display()))
            })
            .with_context(|| format!("--png {}", p.display()))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn parse(args: &[&str]) -> BenchArgs {
        Cli::try_parse_from(std::iter::once("bench").chain(args.iter().copied()))
            .unwrap()
            .bench
    }

    /// The flags become the request; `--png` needs two light counts; `--mode` takes only its
    /// three values.
    #[test]
    fn flags_and_their_errors() {
        let data = Path::new("/data");
        let s = parse(&["--quick", "--mode", "single", "--lights", "48,12"])
            .settings(data)
            .unwrap();
        assert_eq!(
            (s.modes, s.lights),
            (vec![RenderMode::Single], vec![12, 48])
        );
        let e = parse(&["--png", "p.png", "--lights", "6"])
            .settings(data)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--png p.png"), "{e}");
        assert!(parse(&["--png", "p.png", "--lights", "6", "--no-frames"])
            .settings(data)
            .is_ok());
        let e = Cli::try_parse_from(["bench", "--mode", "triple"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--mode"), "{e}");
    }
}
