//! `pemlight eval`: the quality matrix of `pemlight_study::eval` (every method of the
//! real-time renderer against the CPU reference over scenes × environments × material
//! cases).
//! This module holds the flags, the progress bar and the output files: `table.md`,
//! `results.json`, `results.csv` and `grid.png` in `--out`, and with `--keep-images` every
//! image under `images/`. Every flag and input file is checked, and every scene and
//! environment loaded, before the output folder is created.

use super::common::{check_output_folder, create_output_folder, write_json, write_text};
use super::info::BackendArg;
use anyhow::Context;
use glam::Vec3;
use pemlight_core::image_io::write_png_rgb8;
use pemlight_core::scene::file::{parse_rgb_or_scalar, parse_size};
use pemlight_gpu::context::{ContextOptions, GpuContext};
use pemlight_reference::PixelFilter;
use pemlight_study::data::data_dir;
use pemlight_study::eval::{
    csv_text, flip_text, markdown, sig3, EvalInputs, EvalPlan, EvalProgress, EvalReport,
    EvalRequest, ImageRegion, Metrics, EVAL_EXPOSURE, EVAL_TONEMAP,
};
use std::path::{Path, PathBuf};

/// The flags of `pemlight eval` (`pemlight_study::eval`'s module docs). Every flag left out takes the value of
/// `QUICK` under `--quick`, else its documented default.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Scenes: `garment`, `dragon`, `teapot`, `fabric` (the t-shirt with a woven normal map;
    /// from the data folder, $PEMLIGHT_DATA, default ../shared/data), `built-in`, or mesh
    /// files; comma separated. Default: garment,teapot,dragon,fabric (garment,dragon,teapot
    /// with --gloss alone; built-in with --quick).
    #[arg(long, value_name = "NAME|FILE,…", value_delimiter = ',')]
    pub scenes: Option<Vec<String>>,
    /// Environments: `sunny` (env/park.hdr), `studio` (env/studio.hdr), `default` (built-in)
    /// or files; comma separated. Default: sunny,studio (default with --quick).
    #[arg(long, value_name = "NAME|FILE,…", value_delimiter = ',')]
    pub envs: Option<Vec<String>>,
    /// Phong rows: glossiness values g in [0, 1] (1 is a mirror), comma separated, each the
    /// case phong:g=G with --kd and --ks. Given without --materials, the scenes and methods
    /// left out are the Phong matrix's (`--gloss 0,0.5,0.9,0.95,0.99,1` is the Phong matrix
    /// of docs/eval/table.md).
    #[arg(long, value_name = "G,…", value_delimiter = ',')]
    pub gloss: Option<Vec<f32>>,
    /// Material cases, space separated, each MODEL[:KEY=VALUE,…]: `phong` (keys g, kd, ks),
    /// `gltf` (r roughness, m metallic, c base colour, sc sheen colour, sr sheen roughness)
    /// or `sheen` (the gltf keys with a cloth's defaults); colours R/G/B or a grey X, every
    /// value in [0, 1]. Such as `phong:g=0.9 gltf:r=0.5,m=1 sheen`. Every mesh but the ground
    /// gets the case's material and keeps its textures. Default: roughness
    /// 0,0.1,0.25,0.5,0.75,1 of gltf with m=0 then m=1, then sheen (phong:g=0.9
    /// gltf:r=0.25,m=1 with --quick; none when --gloss is given).
    #[arg(long, value_name = "CASE", num_args = 1..)]
    pub materials: Option<Vec<String>>,
    /// Methods: `regionsN` (the default method), `paperN` (the paper's pipeline; also
    /// `pemN`), N ≥ 1, `none`, `ao`, `lights`; comma separated. Default:
    /// regions64,regions256,paper64,lights (with --gloss alone
    /// regions6,regions24,regions64,regions256,paper64,paper256,none,ao,lights;
    /// regions6,paper6,none,ao with --quick).
    #[arg(long, value_name = "M,…", value_delimiter = ',')]
    pub methods: Option<Vec<String>>,
    /// Number of lights N of the baselines `none`, `ao` and `lights`. Default: 64.
    #[arg(long, value_name = "N")]
    pub baseline_lights: Option<usize>,
    /// Image size. Default: 160x120 (40x30 with --quick).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Samples per pixel of each reference. Default: 1024 (16 with --quick).
    #[arg(long, value_name = "N")]
    pub spp: Option<u32>,
    /// Seed of the reference; the noise floor's second reference uses seed + 1. Default: 1.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Cube-map face size of the environment and the PEMs (a power of two).
    /// Default: 128 (32 with --quick).
    #[arg(long, value_name = "S")]
    pub face: Option<usize>,
    /// Shadow-map size, texels per side. Default: 128 (64 with --quick).
    #[arg(long, value_name = "N")]
    pub shadow_map: Option<u32>,
    /// Memory budget of all shadow maps of a method, MiB (the renderer's `--shadow-budget`).
    /// Default: 512.
    #[arg(long, value_name = "MIB")]
    pub shadow_budget: Option<u32>,
    /// Diffuse albedo of the meshes (not the ground) in the Phong cases that give none,
    /// `R,G,B` or a grey `X`. Default: 0.3.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub kd: Option<Vec3>,
    /// Glossy weight of the meshes (not the ground) in the Phong cases that give none,
    /// `R,G,B` or a grey `X`. Default: 0.5.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub ks: Option<Vec3>,
    /// The g values shown as rows of grid.png (those among --gloss).
    /// Default: 0,0.9,1 among --gloss.
    #[arg(long, value_name = "G,…", value_delimiter = ',')]
    pub grid_gloss: Option<Vec<f32>>,
    /// The cases shown as rows of grid.png (each one of the rows), space separated.
    /// Default: gltf:r=0.25,m=0 gltf:r=0,m=1 gltf:r=0.5,m=1 sheen among --materials (every
    /// row when neither these nor the --grid-gloss defaults are among the rows).
    #[arg(long, value_name = "CASE", num_args = 1..)]
    pub grid_materials: Option<Vec<String>>,
    /// Width of a grid thumbnail in pixels. Default: 96.
    #[arg(long, value_name = "W")]
    pub thumb: Option<u32>,
    /// Output folder (created if missing). Default: eval.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write every image (EXR, PNG and a FLIP error PNG per cell) under DIR/images/.
    #[arg(long)]
    pub keep_images: bool,
    /// Measure the lighting alone: the references without shadow rays (the exact unshadowed
    /// image of the shading model) and every method with every region fully visible.
    #[arg(long)]
    pub no_visibility: bool,
    /// A smoke-sized run: the built-in scene and environment, the cases phong:g=0.9 and
    /// gltf:r=0.25,m=1, methods regions6,paper6,none,ao, 40x30, 16 spp, faces of 32, shadow
    /// maps of 64.
    #[arg(long)]
    pub quick: bool,
    /// Samples per pixel of the methods' multisampling (`render --msaa`): 1, 2, 4 or 8.
    /// Default: 1 (the pixel centre, as the references' default filter).
    #[arg(long, value_name = "N")]
    pub msaa: Option<u32>,
    /// Pixel filter of the references (`reference --pixel-filter`): `box` (the mean over the
    /// pixel square, what multisampling resolves) or `center` (the pixel centre; with
    /// `--msaa 1`, the comparison without anti-aliasing). Default: center.
    #[arg(long, value_enum, value_name = "F")]
    pub pixel_filter: Option<super::reference::PixelFilterArg>,
    /// Worker threads of the reference renderer; 0 uses every core.
    #[arg(long, default_value_t = 0, value_name = "T")]
    pub threads: usize,
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl EvalArgs {
    /// The request these flags make.
    pub fn request(&self) -> EvalRequest {
        EvalRequest {
            scenes: self.scenes.clone(),
            envs: self.envs.clone(),
            gloss: self.gloss.clone(),
            materials: self.materials.clone(),
            methods: self.methods.clone(),
            baseline_lights: self.baseline_lights,
            size: self.size,
            spp: self.spp,
            seed: self.seed,
            face: self.face,
            shadow_map: self.shadow_map,
            shadow_budget: self.shadow_budget,
            kd: self.kd,
            ks: self.ks,
            grid_gloss: self.grid_gloss.clone(),
            grid_materials: self.grid_materials.clone(),
            thumb: self.thumb,
            out: self.out.clone(),
            keep_images: self.keep_images,
            no_visibility: self.no_visibility,
            quick: self.quick,
            msaa: self.msaa,
            pixel_filter: self.pixel_filter.map(PixelFilter::from),
            threads: self.threads,
        }
    }
}

/// Writes an image as EXR and tone-mapped PNG under `dir` as `name`.
fn keep_image(
    dir: &Path,
    name: &str,
    img: &pemlight_core::image_io::RgbImage,
) -> anyhow::Result<()> {
    let exr = dir.join(format!("{name}.exr"));
    let png = dir.join(format!("{name}.png"));
    pemlight_core::image_io::write_image_pair(&png, &exr, img, EVAL_TONEMAP, EVAL_EXPOSURE)
        .with_context(|| format!("cannot write {} and {}", exr.display(), png.display()))
}

/// Runs the quality matrix of `args` and writes its outputs into `--out`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let plan = EvalPlan::resolve(&args.request(), &data_dir())?;
    let s = &plan.settings;
    // The output folder may be new, its parent must exist (`check_output_dir`'s rule).
    check_output_folder(&s.out, "--out")?;
    // Load everything before any output exists, so that a bad file writes nothing.
    let inputs = EvalInputs::load(&plan)?;
    let ctx = GpuContext::new(&ContextOptions {
        backend: args.backend.into(),
    })
    .context("no GPU adapter for pemlight eval")?;

    create_output_folder(&s.out, "--out")?;
    let images_dir = s.out.join("images");
    if s.keep_images {
        create_output_folder(&images_dir, "--keep-images")?;
    }
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "eval {bar:40} {pos}/{len} renders, {eta} left  {msg}",
    ) {
        bar.set_style(style);
    }
    let output = pemlight_study::eval::run(&plan, &inputs, &ctx, &mut |p| {
        match p {
            EvalProgress::Start { renders } => bar.set_length(renders as u64),
            EvalProgress::Step(what) => bar.set_message(what),
            EvalProgress::Rendered => bar.inc(1),
            EvalProgress::Image { name, image } => keep_image(&images_dir, &name, image)?,
            EvalProgress::ErrorImage { name, comparison } => {
                let p = images_dir.join(format!("{name}.png"));
                comparison
                    .write_error_png(&p)
                    .with_context(|| format!("cannot write {}", p.display()))?;
            }
        }
        Ok(())
    });
    bar.finish_and_clear();
    let output = output?;
    let report = &output.report;

    let table = s.out.join("table.md");
    let json = s.out.join("results.json");
    let csv = s.out.join("results.csv");
    let grid = s.out.join("grid.png");
    write_text(&table, &markdown(report))?;
    write_json(&json, &serde_json::to_value(report)?)?;
    let text = csv_text(report).with_context(|| format!("cannot encode {}", csv.display()))?;
    write_text(&csv, &text)?;
    let g = &output.grid;
    write_png_rgb8(&grid, g.width(), g.height(), g.as_raw())
        .with_context(|| format!("cannot write {}", grid.display()))?;

    print_summary(report);
    println!(
        "  wrote {}, {}, {}, {}",
        table.display(),
        json.display(),
        csv.display(),
        grid.display()
    );
    Ok(())
}

fn print_summary(report: &EvalReport) {
    let s = &report.settings;
    println!(
        "eval: {} cells ({} scenes × {} environments × {} material cases × {} methods) in \
         {:.0} s on {} ({})",
        report.cells.len(),
        s.scenes.len(),
        s.envs.len(),
        s.cases.len(),
        s.methods.len(),
        report.timing.total_s,
        report.device.name,
        report.device.backend
    );
    let rays: u64 = report.references.iter().map(|r| r.rays).sum();
    let secs: f64 = report.references.iter().map(|r| r.seconds).sum();
    println!(
        "  reference: {} renders of {} spp, {rays} rays in {secs:.1} s: {:.3} Mrays/s",
        2 * report.references.len(),
        s.spp,
        report.reference_rays_per_second / 1e6
    );
    for region in ImageRegion::ALL {
        let noise: Vec<&Metrics> = report
            .references
            .iter()
            .filter_map(|r| region.of_reference(r))
            .collect();
        println!(
            "  {}: noise floor (two seeds) FLIP ≤ {}, relMSE ≤ {}",
            region.describe(),
            flip_text(noise.iter().map(|m| m.flip).fold(0.0, f64::max)),
            sig3(noise.iter().map(|m| m.rel_mse).fold(0.0, f64::max))
        );
        for g in report.summary.iter().filter(|g| g.region == region) {
            let best = g
                .methods
                .iter()
                .find(|m| m.method == g.winner_flip)
                .map_or(f64::NAN, |m| m.mean_flip);
            println!(
                "    {:<16} winner {} (mean FLIP {}), by relMSE {}",
                g.case.case,
                g.winner_flip,
                flip_text(best),
                g.winner_rel_mse
            );
        }
    }
}
