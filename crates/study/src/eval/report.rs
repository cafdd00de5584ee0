//! The report of the quality matrix: the metrics of each cell and reference row, the
//! summaries of which method wins in each material case, and the report's markdown and CSV
//! forms.

use super::cases::{CaseFields, MaterialCase};
use super::EvalSettings;
use anyhow::Context;
use pemlight_core::scene::Material;
use pemlight_reference::compare::Comparison;
use serde::Serialize;

/// The metrics of one comparison over one region.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean LDR-FLIP over the region.
    pub flip: f64,
    /// Relative MSE over the region.
    pub rel_mse: f64,
    /// RMSE over the region.
    pub rmse: f64,
    /// PSNR of the tone-mapped images in dB; `None` when they are identical.
    pub psnr: Option<f64>,
    /// Pixels compared.
    pub pixels: usize,
}

impl Metrics {
    pub(crate) fn of(c: &Comparison) -> Metrics {
        Metrics {
            flip: c.flip,
            rel_mse: c.rel_mse,
            rmse: c.rmse,
            psnr: c.psnr.is_finite().then_some(c.psnr),
            pixels: c.pixels,
        }
    }
}

/// Which pixels a metric covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageRegion {
    /// The reference's hit mask: every pixel whose primary ray hits a mesh, the ground
    /// included (the geometry mask).
    Mask,
    /// The pixels of the meshes other than the ground: where the case's material acts.
    /// Scenes without a ground (the garment) have the same numbers in both regions.
    Object,
}

impl ImageRegion {
    /// Both, in report order.
    pub const ALL: [ImageRegion; 2] = [ImageRegion::Mask, ImageRegion::Object];

    /// What the region is, for headings.
    pub fn describe(self) -> &'static str {
        match self {
            ImageRegion::Mask => "whole hit mask (meshes and ground)",
            ImageRegion::Object => "object only (ground excluded)",
        }
    }

    /// The cell's metrics over this region (`None`: the region is empty in the image).
    pub fn of_cell(self, c: &Cell) -> Option<&Metrics> {
        match self {
            ImageRegion::Mask => Some(&c.mask),
            ImageRegion::Object => c.object.as_ref(),
        }
    }

    /// The noise floor over this region.
    pub fn of_reference(self, r: &ReferenceRow) -> Option<&Metrics> {
        match self {
            ImageRegion::Mask => Some(&r.noise),
            ImageRegion::Object => r.object_noise.as_ref(),
        }
    }
}

/// A reference row: the reference of one (scene, environment, material case) and its noise
/// floor (the metrics between the references of the two seeds).
#[derive(Clone, Debug, Serialize)]
pub struct ReferenceRow {
    /// Scene name.
    pub scene: String,
    /// Environment name.
    pub env: String,
    /// The material case (its label and fields, flattened into the JSON object).
    #[serde(flatten)]
    pub case: CaseFields,
    /// Noise floor over the hit mask.
    pub noise: Metrics,
    /// Noise floor over the object alone.
    pub object_noise: Option<Metrics>,
    /// Rays traced by the two references together.
    pub rays: u64,
    /// Render seconds of the two references together (wall clock, all threads).
    pub seconds: f64,
    /// `rays / seconds`.
    pub rays_per_second: f64,
}

/// One cell of the matrix.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    /// Scene name.
    pub scene: String,
    /// Environment name.
    pub env: String,
    /// The material case (its label and fields, flattened into the JSON object).
    #[serde(flatten)]
    pub case: CaseFields,
    /// Method name.
    pub method: String,
    /// Lights the method rendered with.
    pub lights: usize,
    /// Metrics over the hit mask.
    pub mask: Metrics,
    /// Metrics over the object alone (`None` when no object pixel is visible).
    pub object: Option<Metrics>,
}

/// A method's standing in one material case over all scenes and environments, in one
/// region.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MethodSummary {
    /// Method name.
    pub method: String,
    /// Mean of the cells' FLIP.
    pub mean_flip: f64,
    /// Mean of the cells' relative MSE.
    pub mean_rel_mse: f64,
    /// In how many (scene, environment) pairs it has the lowest FLIP (ties count for all).
    pub wins: usize,
}

/// Which method wins in one material case, in one region.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CaseSummary {
    /// The pixels the metrics cover.
    pub region: ImageRegion,
    /// The material case (its label and fields, flattened into the JSON object).
    #[serde(flatten)]
    pub case: CaseFields,
    /// The method of the lowest mean FLIP.
    pub winner_flip: String,
    /// The method of the lowest mean relative MSE.
    pub winner_rel_mse: String,
    /// Number of (scene, environment) pairs with cells in this region.
    pub pairs: usize,
    /// Every method, in column order.
    pub methods: Vec<MethodSummary>,
    /// The largest noise-floor FLIP in this case.
    pub max_noise_flip: f64,
    /// The largest noise-floor relative MSE in this case.
    pub max_noise_rel_mse: f64,
}

/// Timings of the run, seconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timing {
    /// The whole run.
    pub total_s: f64,
    /// Loading scenes and environments.
    pub load_s: f64,
    /// Reference renders (both seeds).
    pub reference_s: f64,
    /// Lighting builds (median cut, GPU PEMs, calibration).
    pub lighting_s: f64,
    /// Renderer set-up and GPU frames.
    pub gpu_s: f64,
    /// Comparisons.
    pub compare_s: f64,
}

/// The device the GPU methods ran on (from `pemlight_gpu::context::AdapterReport`).
#[derive(Clone, Debug, Serialize)]
pub struct Device {
    /// Adapter name as the driver reports it.
    pub name: String,
    /// wgpu backend.
    pub backend: String,
    /// Discrete, integrated, virtual, CPU or other.
    pub device_type: String,
    /// Driver name and version.
    pub driver: String,
}

impl Device {
    pub(crate) fn of(info: &pemlight_gpu::context::AdapterReport) -> Device {
        Device {
            name: info.name.clone(),
            backend: info.backend.clone(),
            device_type: info.device_type.clone(),
            driver: format!("{} {}", info.driver, info.driver_info),
        }
    }
}

/// Everything the run measured.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    /// The command that reproduces the run.
    pub command: String,
    /// The device the GPU methods ran on.
    pub device: Device,
    /// The settings.
    pub settings: EvalSettings,
    /// Reference rays per second over all references (rays / render seconds).
    pub reference_rays_per_second: f64,
    /// One row per (scene, environment, material case).
    pub references: Vec<ReferenceRow>,
    /// One cell per (scene, environment, material case, method).
    pub cells: Vec<Cell>,
    /// Which method wins in each material case, over the hit mask then over the object
    /// alone.
    pub summary: Vec<CaseSummary>,
    /// Where the time went.
    pub timing: Timing,
}

/// Summarises `cells` per material case of `cases` over all (scene, environment) pairs in
/// `region`, with the methods in the order of `methods`. Cells without pixels in the region
/// are left out of the means.
pub fn summarise(
    cases: &[MaterialCase],
    methods: &[String],
    cells: &[Cell],
    references: &[ReferenceRow],
    region: ImageRegion,
) -> Vec<CaseSummary> {
    let mut out = Vec::new();
    for case in cases {
        let label = &case.label;
        let at: Vec<(&Cell, &Metrics)> = cells
            .iter()
            .filter(|c| c.case.case == *label)
            .filter_map(|c| region.of_cell(c).map(|m| (c, m)))
            .collect();
        let mut pairs: Vec<(&str, &str)> = Vec::new();
        for (c, _) in &at {
            if !pairs.contains(&(&c.scene, &c.env)) {
                pairs.push((&c.scene, &c.env));
            }
        }
        let mut wins = vec![0usize; methods.len()];
        for (scene, env) in &pairs {
            let row: Vec<&(&Cell, &Metrics)> = at
                .iter()
                .filter(|(c, _)| c.scene == *scene && c.env == *env)
                .collect();
            let best = row
                .iter()
                .map(|(_, m)| m.flip)
                .fold(f64::INFINITY, f64::min);
            for (c, _) in row.iter().filter(|(_, m)| m.flip == best) {
                if let Some(k) = methods.iter().position(|m| *m == c.method) {
                    wins[k] += 1;
                }
            }
        }
        let summaries: Vec<MethodSummary> = methods
            .iter()
            .zip(&wins)
            .map(|(name, &w)| {
                let mine: Vec<&Metrics> = at
                    .iter()
                    .filter(|(c, _)| c.method == *name)
                    .map(|(_, m)| *m)
                    .collect();
                let n = mine.len().max(1) as f64;
                MethodSummary {
                    method: name.clone(),
                    mean_flip: mine.iter().map(|m| m.flip).sum::<f64>() / n,
                    mean_rel_mse: mine.iter().map(|m| m.rel_mse).sum::<f64>() / n,
                    wins: w,
                }
            })
            .collect();
        let argmin = |key: fn(&MethodSummary) -> f64| {
            summaries
                .iter()
                .min_by(|a, b| key(a).total_cmp(&key(b)))
                .map(|s| s.method.clone())
                .unwrap_or_default()
        };
        let noise: Vec<&Metrics> = references
            .iter()
            .filter(|r| r.case.case == *label)
            .filter_map(|r| region.of_reference(r))
            .collect();
        out.push(CaseSummary {
            region,
            case: case.fields(),
            winner_flip: argmin(|s| s.mean_flip),
            winner_rel_mse: argmin(|s| s.mean_rel_mse),
            pairs: pairs.len(),
            max_noise_flip: noise.iter().map(|m| m.flip).fold(0.0, f64::max),
            max_noise_rel_mse: noise.iter().map(|m| m.rel_mse).fold(0.0, f64::max),
            methods: summaries,
        });
    }
    out
}

/// `x` with three significant digits (fixed notation from 10⁻³ to 10³, else scientific).
pub fn sig3(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let e = x.abs().log10().floor() as i32;
    if (-3..3).contains(&e) {
        format!("{:.*}", (2 - e).max(0) as usize, x)
    } else {
        format!("{x:.2e}")
    }
}

/// FLIP as printed in the tables (three decimals: FLIP lies in [0, 1]).
pub fn flip_text(x: f64) -> String {
    format!("{x:.3}")
}

fn bold_if(text: String, bold: bool) -> String {
    if bold {
        format!("**{text}**")
    } else {
        text
    }
}

/// The serde name of a unit enum value (`pbr-neutral`, `global`), for prose.
fn serde_name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The markdown report: how to read it, the material cases, the summaries (hit mask,
/// object only), the default method against the lights, the largest cell of each method,
/// then per scene × environment one table for each region.
pub fn markdown(report: &EvalReport) -> String {
    use std::fmt::Write;
    let s = &report.settings;
    let mut md = String::new();
    let _ = writeln!(md, "# pemlight eval: quality against the reference\n");
    let _ = writeln!(md, "Command:\n\n```sh\n{}\n```\n", report.command);
    let _ = writeln!(
        md,
        "GPU methods on **{}** ({}); references on the CPU: {} spp, seeds {} and {}, {:.2} \
         Mrays/s over all references. {}×{} pixels, anti-aliasing: the methods {} sample(s) \
         per pixel (`--msaa`), the references pixel filter {} (`--pixel-filter`); environment \
         faces of {}², shadow maps of \
         {}² ({}, blurred: {}), PEM filter {}, {} median cut. Meshes: every mesh but the \
         ground gets the material case of the row (below), keeping its textures; the ground \
         plane, where the scene has one, stays matte (kd = {}). The baselines none, ao and \
         lights use N = {}. Environments: {}.\n",
        report.device.name,
        report.device.backend,
        s.spp,
        s.seeds[0],
        s.seeds[1],
        report.reference_rays_per_second / 1e6,
        s.width,
        s.height,
        s.msaa,
        s.pixel_filter.as_str(),
        s.face,
        s.shadow_map,
        serde_name(&s.shadow_format),
        s.blur,
        s.filter,
        serde_name(&s.split),
        rgb_text(s.ground.as_phong().map_or([0.0; 3], |p| p.kd.to_array())),
        s.baseline_lights,
        s.envs
            .iter()
            .zip(&s.env_sources)
            .map(|(n, src)| format!("{n} = `{src}`"))
            .collect::<Vec<_>>()
            .join(", "),
    );
    let _ = writeln!(
        md,
        "Each cell is **mean FLIP / relative MSE** against the reference over a region of the \
         image: the reference's **hit mask** (pixels at least half covered by meshes, the \
         ground included: at least half of the reference's primary rays hit one, with the \
         centre filter the centre ray; the background is left out), and the **object only** \
         (those of its pixels whose centre ray hits a mesh other than the ground: where the \
         material acts). FLIP is LDR-FLIP of the tone-mapped images ({}, exposure {}), the \
         relative MSE is `mean((t − r)² / (r² + {}))` on linear radiance, both as \
         `pemlight compare` computes them. Lower is better; the lowest FLIP and the lowest \
         relative MSE of each row are in bold. The **noise floor** compares the reference with \
         a second one of another seed: a method at the noise floor is as close as the \
         reference can tell. (For the relative MSE the floor is about twice the reference's own \
         variance, of which every cell also carries one share.)\n",
        serde_name(&s.tonemap),
        s.exposure,
        s.rel_mse_epsilon
    );

    cases_table(&mut md, &s.cases);

    for region in ImageRegion::ALL {
        let rows: Vec<&CaseSummary> = report
            .summary
            .iter()
            .filter(|g| g.region == region)
            .collect();
        let _ = writeln!(md, "## Which method wins per case: {}\n", region.describe());
        let _ = writeln!(
            md,
            "Mean FLIP / mean relative MSE over the {} scene × environment pairs, and (in \
             parentheses) in how many pairs the method has the lowest FLIP.\n",
            rows.first().map_or(0, |g| g.pairs)
        );
        let mut header =
            "| case | winner (FLIP) | winner (relMSE) | noise floor (max) |".to_string();
        let mut rule = "|:---|:---|:---|---:|".to_string();
        for m in &s.methods {
            let _ = write!(header, " {m} |");
            rule.push_str("---:|");
        }
        let _ = writeln!(md, "{header}\n{rule}");
        for g in rows {
            let best_flip = g
                .methods
                .iter()
                .map(|m| m.mean_flip)
                .fold(f64::INFINITY, f64::min);
            let best_rel = g
                .methods
                .iter()
                .map(|m| m.mean_rel_mse)
                .fold(f64::INFINITY, f64::min);
            let mut line = format!(
                "| {} | {} | {} | {} / {} |",
                g.case.case,
                g.winner_flip,
                g.winner_rel_mse,
                flip_text(g.max_noise_flip),
                sig3(g.max_noise_rel_mse)
            );
            for m in &g.methods {
                let _ = write!(
                    line,
                    " {} / {} ({}) |",
                    bold_if(flip_text(m.mean_flip), m.mean_flip == best_flip),
                    bold_if(sig3(m.mean_rel_mse), m.mean_rel_mse == best_rel),
                    m.wins
                );
            }
            let _ = writeln!(md, "{line}");
        }
        let _ = writeln!(md);
    }

    default_against_lights(&mut md, report);
    largest_cells(&mut md, report);

    for env in &s.envs {
        for scene in &s.scenes {
            // A scene without ground (the garment): the object is the whole mask.
            let same = report
                .cells
                .iter()
                .filter(|c| c.scene == *scene && c.env == *env)
                .all(|c| c.object == Some(c.mask));
            for region in ImageRegion::ALL {
                let _ = writeln!(md, "## {scene} · {env} · {}\n", region.describe());
                if region == ImageRegion::Object && same {
                    let _ = writeln!(
                        md,
                        "No ground in this scene: the object is the whole hit mask, as above.\n"
                    );
                    continue;
                }
                scene_table(&mut md, report, scene, env, region);
            }
        }
    }
    let t = &report.timing;
    let _ = writeln!(
        md,
        "Wall time {:.0} s: references {:.0} s, lights and PEMs {:.0} s, GPU frames {:.0} s, \
         comparisons {:.0} s, loading {:.0} s.",
        t.total_s, t.reference_s, t.lighting_s, t.gpu_s, t.compare_s, t.load_s
    );
    md
}

/// The legend of the rows: each case's label and the factors it gives the meshes.
fn cases_table(md: &mut String, cases: &[MaterialCase]) {
    use std::fmt::Write;
    let _ = writeln!(md, "## Material cases\n");
    let _ = writeln!(
        md,
        "The rows (`--gloss` values are the cases `phong:g=G`; `--materials`, module docs of \
         `pemlight_study::eval::cases`). Colours are linear RGB. A glTF case gives base colour, \
         metallic, roughness (perceptual, α = r²) and sheen; every texture of a mesh (the \
         fabric's normal map) multiplies them.\n"
    );
    let _ = writeln!(
        md,
        "| case | model | base colour / kd | metallic / ks | roughness / g | sheen colour | \
         sheen roughness |\n|:---|:---|:---|:---|---:|:---|---:|"
    );
    for c in cases {
        let line = match &c.material {
            Material::Phong(p) => format!(
                "| {} | phong | {} | {} | g = {} | – | – |",
                c.label,
                rgb_text(p.kd.to_array()),
                rgb_text(p.ks.to_array()),
                p.gloss
            ),
            Material::Pbr(p) => {
                let sheen = p.point().has_sheen();
                format!(
                    "| {} | gltf | {} | {} | {} | {} | {} |",
                    c.label,
                    rgb_text(p.base_color.to_array()),
                    p.metallic,
                    p.roughness,
                    if sheen {
                        rgb_text(p.sheen_color.to_array())
                    } else {
                        "–".into()
                    },
                    if sheen {
                        p.sheen_roughness.to_string()
                    } else {
                        "–".into()
                    }
                )
            }
        };
        let _ = writeln!(md, "{line}");
    }
    let _ = writeln!(md);
}

/// The default method at the baselines' N against the directional lights of the same
/// regions, per case (the summary's two columns side by side, with which is lower), when
/// both are among the methods.
fn default_against_lights(md: &mut String, report: &EvalReport) {
    use std::fmt::Write;
    let s = &report.settings;
    let ours = format!("regions{}", s.baseline_lights);
    if !s.methods.contains(&ours) || !s.methods.iter().any(|m| m == "lights") {
        return;
    }
    let _ = writeln!(md, "## The default method against the lights\n");
    let _ = writeln!(
        md,
        "{ours} and lights share the N = {} regions and their shadow maps; the means are \
         those of the summary above. *lower* says whether {ours} has the lower mean FLIP and \
         the lower mean relative MSE.\n",
        s.baseline_lights
    );
    for region in ImageRegion::ALL {
        let _ = writeln!(md, "*{}:*\n", region.describe());
        let _ = writeln!(
            md,
            "| case | model | roughness | metallic | sheen | {ours} | lights | lower (FLIP, \
             relMSE) |\n|:---|:---|---:|---:|:---|---:|---:|:---|"
        );
        let (mut wins, mut rows) = (0, 0);
        for g in report.summary.iter().filter(|g| g.region == region) {
            let find = |name: &str| g.methods.iter().find(|m| m.method == name);
            let (Some(a), Some(b)) = (find(&ours), find("lights")) else {
                continue;
            };
            let yes = |x: bool| if x { "yes" } else { "**no**" };
            let (f, r) = (a.mean_flip < b.mean_flip, a.mean_rel_mse < b.mean_rel_mse);
            rows += 1;
            wins += usize::from(f);
            let opt = |x: Option<f32>| x.map_or("–".to_string(), |x| x.to_string());
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} / {} | {} / {} | {}, {} |",
                g.case.case,
                g.case.model.name(),
                opt(g.case.roughness),
                opt(g.case.metallic),
                if g.case.sheen { "yes" } else { "–" },
                bold_if(flip_text(a.mean_flip), f),
                bold_if(sig3(a.mean_rel_mse), r),
                bold_if(flip_text(b.mean_flip), !f),
                bold_if(sig3(b.mean_rel_mse), !r),
                yes(f),
                yes(r)
            );
        }
        let _ = writeln!(
            md,
            "\n{ours} has the lower mean FLIP in {wins} of {rows} cases.\n"
        );
    }
}

/// Per method, the cell of the largest FLIP over every scene, environment and case, in
/// each region.
fn largest_cells(md: &mut String, report: &EvalReport) {
    use std::fmt::Write;
    let s = &report.settings;
    let _ = writeln!(md, "## The largest FLIP of each method\n");
    let _ = writeln!(
        md,
        "The cell of the largest FLIP over all {} scenes × {} environments × {} cases, with its \
         relative MSE and that cell's noise floor.\n",
        s.scenes.len(),
        s.envs.len(),
        s.cases.len()
    );
    let mut header = "| method |".to_string();
    let mut rule = "|:---|".to_string();
    for region in ImageRegion::ALL {
        let _ = write!(header, " {}: largest FLIP / relMSE | at | noise floor |", {
            match region {
                ImageRegion::Mask => "hit mask",
                ImageRegion::Object => "object",
            }
        });
        rule.push_str("---:|:---|---:|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for m in &s.methods {
        let mut line = format!("| {m} |");
        for region in ImageRegion::ALL {
            let worst = report
                .cells
                .iter()
                .filter(|c| c.method == *m)
                .filter_map(|c| region.of_cell(c).map(|x| (c, x)))
                .max_by(|a, b| a.1.flip.total_cmp(&b.1.flip));
            match worst {
                Some((c, x)) => {
                    let noise = report
                        .references
                        .iter()
                        .find(|r| r.scene == c.scene && r.env == c.env && r.case == c.case)
                        .and_then(|r| region.of_reference(r))
                        .map_or("–".to_string(), |n| flip_text(n.flip));
                    let _ = write!(
                        line,
                        " {} / {} | {} · {} · {} | {} |",
                        flip_text(x.flip),
                        sig3(x.rel_mse),
                        c.scene,
                        c.env,
                        c.case.case,
                        noise
                    );
                }
                None => line.push_str(" – | – | – |"),
            }
        }
        let _ = writeln!(md, "{line}");
    }
    let _ = writeln!(md);
}

/// One scene × environment table of `region`: rows the cases, columns the noise floor and
/// methods.
fn scene_table(md: &mut String, report: &EvalReport, scene: &str, env: &str, region: ImageRegion) {
    use std::fmt::Write;
    let s = &report.settings;
    let mut header = "| case | noise floor |".to_string();
    let mut rule = "|:---|---:|".to_string();
    for m in &s.methods {
        let _ = write!(header, " {m} |");
        rule.push_str("---:|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for case in &s.cases {
        let label = &case.label;
        let row: Vec<Option<&Metrics>> = s
            .methods
            .iter()
            .map(|m| {
                report
                    .cells
                    .iter()
                    .find(|c| {
                        c.scene == scene && c.env == env && c.case.case == *label && c.method == *m
                    })
                    .and_then(|c| region.of_cell(c))
            })
            .collect();
        let best_flip = row
            .iter()
            .flatten()
            .map(|m| m.flip)
            .fold(f64::INFINITY, f64::min);
        let best_rel = row
            .iter()
            .flatten()
            .map(|m| m.rel_mse)
            .fold(f64::INFINITY, f64::min);
        let noise = report
            .references
            .iter()
            .find(|r| r.scene == scene && r.env == env && r.case.case == *label)
            .and_then(|r| region.of_reference(r))
            .map_or("–".to_string(), |m| {
                format!("{} / {}", flip_text(m.flip), sig3(m.rel_mse))
            });
        let mut line = format!("| {label} | {noise} |");
        for m in &row {
            match m {
                Some(m) => {
                    let _ = write!(
                        line,
                        " {} / {} |",
                        bold_if(flip_text(m.flip), m.flip == best_flip),
                        bold_if(sig3(m.rel_mse), m.rel_mse == best_rel)
                    );
                }
                None => line.push_str(" – |"),
            }
        }
        let _ = writeln!(md, "{line}");
    }
    let _ = writeln!(md);
}

fn rgb_text(c: [f32; 3]) -> String {
    if c[0] == c[1] && c[1] == c[2] {
        c[0].to_string()
    } else {
        format!("({}, {}, {})", c[0], c[1], c[2])
    }
}

/// One CSV row: a cell with its row's noise floor; the object columns are empty where no
/// object pixel is visible, `gloss` is empty in a glTF case and `roughness`, `metallic` in a
/// Phong one ([`CaseFields`]).
#[derive(Clone, Debug, Serialize)]
pub struct EvalCsvRow {
    pub scene: String,
    pub env: String,
    /// The case's label.
    pub case: String,
    /// `phong` or `gltf`.
    pub model: String,
    pub gloss: Option<f32>,
    pub roughness: Option<f32>,
    pub metallic: Option<f32>,
    /// Whether the sheen layer is on.
    pub sheen: bool,
    pub method: String,
    pub lights: usize,
    pub flip: f64,
    pub rel_mse: f64,
    pub rmse: f64,
    /// Empty when the images are identical.
    pub psnr: Option<f64>,
    pub pixels: usize,
    pub object_flip: Option<f64>,
    pub object_rel_mse: Option<f64>,
    pub object_pixels: Option<usize>,
    pub noise_flip: Option<f64>,
    pub noise_rel_mse: Option<f64>,
    pub object_noise_flip: Option<f64>,
    pub object_noise_rel_mse: Option<f64>,
}

/// The CSV rows of `report`, one per cell.
pub fn csv_rows(report: &EvalReport) -> Vec<EvalCsvRow> {
    report
        .cells
        .iter()
        .map(|c| {
            let r = report
                .references
                .iter()
                .find(|r| r.scene == c.scene && r.env == c.env && r.case == c.case);
            let noise = r.map(|r| &r.noise);
            let object_noise = r.and_then(|r| r.object_noise.as_ref());
            EvalCsvRow {
                scene: c.scene.clone(),
                env: c.env.clone(),
                case: c.case.case.clone(),
                model: c.case.model.name().to_string(),
                gloss: c.case.gloss,
                roughness: c.case.roughness,
                metallic: c.case.metallic,
                sheen: c.case.sheen,
                method: c.method.clone(),
                lights: c.lights,
                flip: c.mask.flip,
                rel_mse: c.mask.rel_mse,
                rmse: c.mask.rmse,
                psnr: c.mask.psnr,
                pixels: c.mask.pixels,
                object_flip: c.object.map(|m| m.flip),
                object_rel_mse: c.object.map(|m| m.rel_mse),
                object_pixels: c.object.map(|m| m.pixels),
                noise_flip: noise.map(|m| m.flip),
                noise_rel_mse: noise.map(|m| m.rel_mse),
                object_noise_flip: object_noise.map(|m| m.flip),
                object_noise_rel_mse: object_noise.map(|m| m.rel_mse),
            }
        })
        .collect()
}

/// The CSV text of `report`: a header and [`csv_rows`].
pub fn csv_text(report: &EvalReport) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in csv_rows(report) {
        w.serialize(row).context("cannot encode a CSV row")?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| anyhow::anyhow!("cannot encode the CSV: {e}"))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

#[cfg(test)]
mod tests {
    use super::super::{EvalPlan, EvalRequest};
    use super::*;
    use std::path::Path;

    #[test]
    fn three_significant_digits() {
        assert_eq!(sig3(0.0), "0");
        assert_eq!(sig3(0.012345), "0.0123");
        assert_eq!(sig3(0.5), "0.500");
        assert_eq!(sig3(1.0), "1.00");
        assert_eq!(sig3(123.4), "123");
        assert_eq!(sig3(0.001234), "0.00123");
        assert_eq!(sig3(0.0001234), "1.23e-4");
        assert_eq!(sig3(12345.0), "1.23e4");
        assert_eq!(sig3(f64::NAN), "n/a");
    }

    fn metrics(flip: f64, rel_mse: f64) -> Metrics {
        Metrics {
            flip,
            rel_mse,
            rmse: 0.0,
            psnr: None,
            pixels: 10,
        }
    }

    /// A cell whose object metrics are those of the mask scaled by 2 (a different ordering
    /// would need more hand-made data than this test is about).
    /// The Phong case of a `--gloss` value g.
    fn case(g: f32) -> MaterialCase {
        MaterialCase::phong(g, glam::Vec3::splat(0.3), glam::Vec3::splat(0.5))
    }

    fn cell(scene: &str, g: f32, method: &str, flip: f64, rel_mse: f64) -> Cell {
        cell_of(&case(g), scene, method, flip, rel_mse)
    }

    fn cell_of(c: &MaterialCase, scene: &str, method: &str, flip: f64, rel_mse: f64) -> Cell {
        Cell {
            scene: scene.into(),
            env: "sunny".into(),
            case: c.fields(),
            method: method.into(),
            lights: 6,
            mask: metrics(flip, rel_mse),
            object: Some(metrics(2.0 * flip, 2.0 * rel_mse)),
        }
    }

    fn reference(scene: &str, g: f32, noise: f64) -> ReferenceRow {
        reference_of(&case(g), scene, noise)
    }

    fn reference_of(c: &MaterialCase, scene: &str, noise: f64) -> ReferenceRow {
        ReferenceRow {
            scene: scene.into(),
            env: "sunny".into(),
            case: c.fields(),
            noise: metrics(noise, noise / 10.0),
            object_noise: None,
            rays: 1,
            seconds: 1.0,
            rays_per_second: 1.0,
        }
    }

    /// Hand-made cells where FLIP and relative MSE disagree: the summary's means, wins and
    /// winners follow each metric.
    #[test]
    fn summary_counts_wins_and_means_per_metric() {
        let methods = vec!["pem6".to_string(), "ao".to_string()];
        let mut cells = vec![
            cell("a", 0.0, "pem6", 0.10, 0.5),
            cell("a", 0.0, "ao", 0.20, 0.1),
            cell("b", 0.0, "pem6", 0.30, 0.5),
            cell("b", 0.0, "ao", 0.30, 0.3),
            cell("a", 1.0, "pem6", 0.40, 0.2),
            cell("a", 1.0, "ao", 0.10, 0.9),
        ];
        let refs = vec![
            reference("a", 0.0, 0.01),
            reference("b", 0.0, 0.03),
            reference("a", 1.0, 0.02),
        ];
        let s = summarise(
            &[case(0.0), case(1.0)],
            &methods,
            &cells,
            &refs,
            ImageRegion::Mask,
        );
        assert_eq!(s.len(), 2);
        let g0 = &s[0];
        assert_eq!(g0.pairs, 2);
        assert_eq!(g0.methods[0].mean_flip, 0.2);
        assert_eq!(g0.methods[1].mean_flip, 0.25);
        assert_eq!(g0.methods[1].mean_rel_mse, 0.2);
        // Pair a: pem6 wins; pair b: a tie counts for both.
        assert_eq!((g0.methods[0].wins, g0.methods[1].wins), (2, 1));
        assert_eq!(
            (g0.winner_flip.as_str(), g0.winner_rel_mse.as_str()),
            ("pem6", "ao")
        );
        assert_eq!(g0.max_noise_flip, 0.03);
        let g1 = &s[1];
        assert_eq!(
            (g1.winner_flip.as_str(), g1.winner_rel_mse.as_str()),
            ("ao", "pem6")
        );
        assert_eq!((g1.methods[0].wins, g1.methods[1].wins), (0, 1));

        // The object region reads the object metrics; a cell without object pixels drops
        // out of its means and pairs, and the references have no object noise here.
        cells[2].object = None;
        cells[3].object = None;
        let o = summarise(&[case(0.0)], &methods, &cells, &refs, ImageRegion::Object);
        assert_eq!(o[0].region, ImageRegion::Object);
        assert_eq!(o[0].pairs, 1);
        assert_eq!(o[0].methods[0].mean_flip, 0.2);
        assert_eq!(o[0].methods[1].mean_rel_mse, 0.2);
        assert_eq!(o[0].max_noise_flip, 0.0);
    }

    /// A report of `cells` and `references` with the settings of `request` on scene `a`
    /// under sunny.
    fn report_of(
        request: EvalRequest,
        cells: Vec<Cell>,
        references: Vec<ReferenceRow>,
    ) -> EvalReport {
        let mut settings = EvalPlan::resolve(&request, Path::new("/unused"))
            .unwrap()
            .settings;
        settings.scenes = vec!["a".into()];
        settings.envs = vec!["sunny".into()];
        let summary = ImageRegion::ALL
            .iter()
            .flat_map(|&r| summarise(&settings.cases, &settings.methods, &cells, &references, r))
            .collect();
        EvalReport {
            command: settings.command(),
            device: Device {
                name: "test device".into(),
                backend: "none".into(),
                device_type: String::new(),
                driver: String::new(),
            },
            summary,
            settings,
            reference_rays_per_second: 1e6,
            references,
            cells,
            timing: Timing::default(),
        }
    }

    /// The lowest FLIP and the lowest relative MSE of a row are bold, each on its own; the
    /// rows are the cases' labels; the JSON writes glossiness as the decimals given.
    #[test]
    fn markdown_bolds_the_best_of_each_metric() {
        let request = EvalRequest {
            quick: true,
            gloss: Some(vec![0.9]),
            methods: Some(vec!["paper6".into(), "ao".into()]),
            ..EvalRequest::default()
        };
        let cells = vec![
            cell("a", 0.9, "paper6", 0.10, 0.5),
            cell("a", 0.9, "ao", 0.20, 0.1),
        ];
        let references = vec![reference("a", 0.9, 0.01)];
        let report = report_of(request, cells, references);
        let md = markdown(&report);
        let rows: Vec<&str> = md
            .lines()
            .filter(|l| l.starts_with("| phong:g=0.9 | 0.010 / 0.00100 |"))
            .collect();
        assert_eq!(
            rows,
            ["| phong:g=0.9 | 0.010 / 0.00100 | **0.100** / 0.500 | 0.200 / **0.100** |"],
            "{md}"
        );
        // The object table: its own numbers, and no object noise floor.
        assert!(
            md.contains("| phong:g=0.9 | – | **0.200** / 1.00 | 0.400 / **0.200** |"),
            "{md}"
        );
        assert!(md.contains("## a · sunny · whole hit mask"), "{md}");
        assert!(md.contains("## a · sunny · object only"), "{md}");
        assert!(md.contains("| phong:g=0.9 | paper6 | ao |"), "{md}");
        // The legend of the cases.
        assert!(
            md.contains("| phong:g=0.9 | phong | 0.3 | 0.5 | g = 0.9 | – | – |"),
            "{md}"
        );
        // Without regions64 and lights, no comparison of the two; the largest cells.
        assert!(
            !md.contains("## The default method against the lights"),
            "{md}"
        );
        assert!(
            md.contains("| ao | 0.200 / 0.100 | a · sunny · phong:g=0.9 | 0.010 |"),
            "{md}"
        );
        let rows = csv_rows(&report);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].noise_flip, Some(0.01));
        assert_eq!(rows[1].object_flip, Some(0.4));
        assert_eq!(
            (rows[1].case.as_str(), rows[1].model.as_str(), rows[1].gloss),
            ("phong:g=0.9", "phong", Some(0.9))
        );
        assert_eq!(
            (rows[1].roughness, rows[1].metallic, rows[1].sheen),
            (None, None, false)
        );
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["cells"][0]["gloss"], serde_json::json!(0.9));
        assert_eq!(json["cells"][0]["case"], serde_json::json!("phong:g=0.9"));
        assert_eq!(json["cells"][0]["model"], serde_json::json!("phong"));
        assert_eq!(json["settings"]["gloss"], serde_json::json!([0.9]));
        assert_eq!(json["summary"][0]["case"], serde_json::json!("phong:g=0.9"));

        // A scene whose object is its whole mask (no ground) gets a note, not a second
        // copy of the same table.
        let mut report = report;
        for c in &mut report.cells {
            c.object = Some(c.mask);
        }
        let md = markdown(&report);
        assert!(md.contains("No ground in this scene"), "{md}");
        assert_eq!(
            md.matches("| phong:g=0.9 | 0.010 / 0.00100 |").count(),
            1,
            "{md}"
        );
    }

    /// glTF cases: the default method against the lights says which is lower per case, the
    /// largest FLIP of each method names its cell, and the CSV carries the case's fields.
    #[test]
    fn markdown_compares_the_default_method_with_the_lights() {
        let materials = vec!["gltf:r=0.5,m=1".to_string(), "sheen".to_string()];
        let request = EvalRequest {
            quick: true,
            materials: Some(materials.clone()),
            methods: Some(vec![
                "regions64".into(),
                "regions256".into(),
                "lights".into(),
            ]),
            ..EvalRequest::default()
        };
        let metal =
            MaterialCase::parse(&materials[0], glam::Vec3::ONE, glam::Vec3::ONE, "x").unwrap();
        let cloth = MaterialCase::parse("sheen", glam::Vec3::ONE, glam::Vec3::ONE, "x").unwrap();
        let cells = vec![
            cell_of(&metal, "a", "regions64", 0.05, 0.1),
            cell_of(&metal, "a", "regions256", 0.03, 0.05),
            cell_of(&metal, "a", "lights", 0.07, 0.08),
            cell_of(&cloth, "a", "regions64", 0.06, 0.2),
            cell_of(&cloth, "a", "regions256", 0.045, 0.1),
            cell_of(&cloth, "a", "lights", 0.04, 0.3),
        ];
        let references = vec![
            reference_of(&metal, "a", 0.01),
            reference_of(&cloth, "a", 0.02),
        ];
        let report = report_of(request, cells, references);
        let md = markdown(&report);
        assert!(
            md.contains("## The default method against the lights"),
            "{md}"
        );
        assert!(
            md.contains(
                "| gltf:r=0.5,m=1 | gltf | 0.5 | 1 | – | **0.050** / 0.100 | 0.070 / **0.0800** \
                 | yes, **no** |"
            ),
            "{md}"
        );
        assert!(
            md.contains(
                "| sheen | gltf | 0.85 | 0 | yes | 0.060 / **0.200** | **0.040** / 0.300 | \
                 **no**, yes |"
            ),
            "{md}"
        );
        assert!(
            md.contains("regions64 has the lower mean FLIP in 1 of 2 cases."),
            "{md}"
        );
        assert!(
            md.contains("| regions256 | 0.045 / 0.100 | a · sunny · sheen | 0.020 |"),
            "{md}"
        );
        assert!(md.contains("| sheen | lights | regions256 |"), "{md}");
        assert!(
            md.contains("| gltf:r=0.5,m=1 | gltf | (0.9, 0.69, 0.3) | 1 | 0.5 | – | – |"),
            "{md}"
        );
        let rows = csv_rows(&report);
        assert_eq!(
            (rows[3].case.as_str(), rows[3].model.as_str(), rows[3].gloss),
            ("sheen", "gltf", None)
        );
        assert_eq!(
            (rows[3].roughness, rows[3].metallic, rows[3].sheen),
            (Some(0.85), Some(0.0), true)
        );
        let csv = csv_text(&report).unwrap();
        assert!(
            csv.starts_with("scene,env,case,model,gloss,roughness,metallic,sheen,method,"),
            "{csv}"
        );
        assert!(
            csv.contains("a,sunny,sheen,gltf,,0.85,0.0,true,regions64,"),
            "{csv}"
        );
    }
}
