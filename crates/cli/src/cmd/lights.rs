//! `pemlight lights`: median-cut light extraction (paper §3.1) with a JSON report and a
//! Debevec-style figure of the regions.

use super::common::{check_output_dir, write_json, EnvArgs};
use anyhow::Context;
use pemlight_core::median_cut::{median_cut, SplitMode};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct LightsArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Number of lights (regions).
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub lights: usize,
    /// How the environment is cut: `global` (any N, over the whole sphere) or `paper`
    /// (per cube face, N = 6·2^k).
    #[arg(long, value_enum, default_value_t = SplitArg::Global)]
    pub split: SplitArg,
    /// Write the lights as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write the environment with region boundaries and light positions as a PNG.
    #[arg(long, value_name = "OUT")]
    pub png: Option<PathBuf>,
    /// Width of the PNG in pixels (its height is half of it), 2 to 16384.
    #[arg(long, default_value_t = 1024, value_name = "W")]
    pub png_width: usize,
}

/// The widest `--png-width`: a 16384 × 8192 figure (512 MiB of RGB8 at most) is checked
/// before anything is allocated.
pub const MAX_PNG_WIDTH: usize = 16384;

/// `--split` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplitArg {
    /// Always split the region with the most importance (any N).
    Global,
    /// Global, with a region's solid angle counted in its claim to be split.
    Bounded,
    /// Global, with no region crossing the horizon (N ≥ 10).
    Horizon,
    /// The paper's per-face median cut (N = 6·2^k).
    Paper,
}

impl From<SplitArg> for SplitMode {
    fn from(s: SplitArg) -> Self {
        match s {
            SplitArg::Global => SplitMode::Global,
            SplitArg::Bounded => SplitMode::Bounded,
            SplitArg::Horizon => SplitMode::Horizon,
            SplitArg::Paper => SplitMode::Paper,
        }
    }
}

pub fn run(args: &LightsArgs) -> anyhow::Result<()> {
    if let Some(p) = &args.json {
        check_output_dir(p, "--json")?;
    }
    if let Some(p) = &args.png {
        check_output_dir(p, "--png")?;
    }
    if !(2..=MAX_PNG_WIDTH).contains(&args.png_width) {
        anyhow::bail!(
            "--png-width {}: the figure's width must be between 2 and {MAX_PNG_WIDTH} pixels",
            args.png_width
        );
    }
    let cube = args.env.load()?;
    let t0 = Instant::now();
    let set = median_cut(&cube, args.lights, args.split.into())
        .with_context(|| format!("median cut of --env {}", args.env.env))?;
    let cut_ms = t0.elapsed().as_secs_f64() * 1e3;

    let mut figure = None;
    if args.png.is_some() {
        figure = Some(pemlight_core::lights_figure::draw_lights_figure(
            &cube,
            &set,
            args.png_width,
        ));
    }

    print_table(&set, cut_ms);
    if let Some(p) = &args.json {
        write_json(p, &set.to_json())?;
    }
    if let (Some(p), Some(img)) = (&args.png, figure) {
        pemlight_core::image_io::write_png_rgb8(p, img.width(), img.height(), img.as_raw())
            .with_context(|| format!("--png {}", p.display()))?;
    }
    Ok(())
}

/// A short table: the brightest lights and a summary line.
fn print_table(set: &pemlight_core::median_cut::LightSet, cut_ms: f64) {
    const SHOWN: usize = 12;
    let mut order: Vec<usize> = (0..set.lights.len()).collect();
    order.sort_by(|&a, &b| {
        set.lights[b]
            .energy_share
            .total_cmp(&set.lights[a].energy_share)
            .then(a.cmp(&b))
    });
    println!(
        "{:>5}  {:>4}  {:>22}  {:>8}  {:>10}  {:>26}",
        "light", "face", "direction", "share", "solid ang", "power (R, G, B)"
    );
    for &i in order.iter().take(SHOWN) {
        let l = &set.lights[i];
        println!(
            "{:>5}  {:>4}  ({:>6.3},{:>6.3},{:>6.3})  {:>7.3}%  {:>10.3e}  ({:>8.3e},{:>8.3e},{:>8.3e})",
            i,
            l.face.short_name(),
            l.direction.x,
            l.direction.y,
            l.direction.z,
            100.0 * l.energy_share,
            l.solid_angle,
            l.power[0],
            l.power[1],
            l.power[2]
        );
    }
    if set.lights.len() > SHOWN {
        println!("  … {} more", set.lights.len() - SHOWN);
    }
    println!(
        "{} lights ({:?} split) on a {}² cube in {:.2} ms; max/min energy share {:.3}; {} region(s) at the one-texel floor",
        set.lights.len(),
        set.split,
        set.face_size,
        cut_ms,
        set.max_min_energy_ratio(),
        set.floor_regions
    );
}
