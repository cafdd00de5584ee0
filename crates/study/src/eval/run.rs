//! The run of the quality matrix: the scenes loaded once with their object masks, the
//! references and their noise floor, the GPU methods, the comparisons (module docs of
//! [`super`]).

use super::cases::MaterialCase;
use super::grid::{grid_image, thumb_of, GridRow, Thumb};
use super::report::summarise;
use super::report::{
    CaseSummary, Cell, Device, EvalReport, ImageRegion, Metrics, ReferenceRow, Timing,
};
use super::{EvalPlan, Method, RegionsVariant, SceneChoice, EVAL_EXPOSURE, EVAL_TONEMAP};
use crate::data::{fabric_scene, load_bench_scene, FabricWeave, SceneSpec, GARMENT_SCALE};
use anyhow::Context;
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::image_io::RgbImage;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::scene::file::{GroundDesc, MaterialDesc, MeshDesc, ScalarOr3, TransformDesc};
use pemlight_core::scene::settings::{RenderSettings, ShadowSettings};
use pemlight_core::scene::{build_scene, resolve_scene, Material, Overrides, Scene, SceneDesc};
use pemlight_core::CubeMap;
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::render::{Lighting, Renderer, RendererOptions};
use pemlight_reference::compare::{compare, Comparison};
use pemlight_reference::{ReferenceImage, ReferenceSettings};
use std::path::Path;
use std::time::Instant;

/// A scene of the matrix, loaded once.
#[derive(Clone, Debug)]
struct EvalScene {
    name: String,
    /// The scene with every mesh's material as loaded; [`EvalScene::with_case`] sets them.
    scene: Scene,
    /// Whether the last mesh is the ground plane (which keeps its own material).
    ground: bool,
    /// Row-major, per pixel: whether the primary ray through the pixel centre hits a mesh
    /// other than the ground (the [`ImageRegion::Object`] pixels), cast exactly as the reference
    /// renderer casts it.
    object: Vec<bool>,
}

impl EvalScene {
    /// The materials of the meshes in `case` ([`MaterialCase::material_for`] of each mesh's
    /// own), the ground (the last mesh, when there is one) keeping its own. The meshes keep
    /// their textures.
    fn materials(&self, case: &MaterialCase) -> Vec<Material> {
        let n = self.scene.meshes.len();
        self.scene
            .meshes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                if self.ground && i + 1 == n {
                    m.material
                } else {
                    case.material_for(&m.material)
                }
            })
            .collect()
    }

    /// The scene with [`EvalScene::materials`] applied.
    fn with_case(&self, case: &MaterialCase) -> Scene {
        let mut s = self.scene.clone();
        for (m, mat) in s.meshes.iter_mut().zip(self.materials(case)) {
            m.material = mat;
        }
        s
    }
}

/// Loads scene `choice` framed by the automatic camera at `size` (module docs).
fn load_eval_scene(choice: &SceneChoice, size: (u32, u32)) -> anyhow::Result<EvalScene> {
    let name = choice.name();
    let overrides = Overrides {
        size: Some(size),
        ..Overrides::default()
    };
    let (scene, ground) = match choice {
        SceneChoice::Garment(path) => {
            let desc = SceneDesc {
                meshes: vec![MeshDesc {
                    path: path.clone(),
                    transform: TransformDesc {
                        scale: Some(ScalarOr3::Scalar(GARMENT_SCALE)),
                        ..TransformDesc::default()
                    },
                    material: MaterialDesc::default(),
                    shadows: None,
                    fps: None,
                }],
                ground: Some(GroundDesc {
                    enabled: Some(false),
                    ..GroundDesc::default()
                }),
                ..SceneDesc::default()
            };
            let (scene, _) = build_scene(desc, Path::new("."), &overrides)
                .with_context(|| format!("cannot load --scenes garment ({})", path.display()))?;
            (scene, false)
        }
        SceneChoice::Data { name, path } => {
            let spec = SceneSpec::Data {
                name,
                path: path.clone(),
            };
            let s = load_bench_scene(&spec, size, false)
                .with_context(|| format!("cannot load --scenes {name}"))?;
            (s.scene, true)
        }
        SceneChoice::Fabric(path) => (
            fabric_scene(path, size, FabricWeave::EVAL).context("cannot load --scenes fabric")?,
            true,
        ),
        SceneChoice::BuiltIn => {
            let (scene, _) =
                resolve_scene(None, &overrides).context("cannot build the built-in scene")?;
            (scene, true)
        }
        SceneChoice::File(path) => {
            let s = load_bench_scene(&SceneSpec::File(path.clone()), size, false)
                .with_context(|| format!("cannot load --scenes {}", path.display()))?;
            (s.scene, true)
        }
    };
    let object = object_pixels(&scene, ground)
        .with_context(|| format!("cannot trace the pixels of --scenes {name}"))?;
    Ok(EvalScene {
        name,
        scene,
        ground,
        object,
    })
}

/// Per pixel (row-major): whether the primary ray through its centre (docs/design.md "Camera")
/// hits a mesh other than the ground (the last mesh when `ground`), by the reference
/// renderer's own BVH.
fn object_pixels(scene: &Scene, ground: bool) -> anyhow::Result<Vec<bool>> {
    let accel = pemlight_reference::accel::Accel::new(scene)?;
    let cam = &scene.camera;
    let ground_index = ground.then(|| scene.meshes.len().saturating_sub(1));
    let mut out = Vec::with_capacity(cam.width as usize * cam.height as usize);
    for j in 0..cam.height {
        for i in 0..cam.width {
            let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
            let hit = accel.intersect(o, d, 0.0, f32::INFINITY);
            out.push(hit.is_some_and(|h| Some(h.mesh) != ground_index));
        }
    }
    Ok(out)
}

/// The comparison of `test` with `reference` over the hit mask, and the metrics over the
/// object ([`ImageRegion`]; `None` when no object pixel is visible).
fn compare_regions(
    reference: &ReferenceImage,
    test: &pemlight_core::image_io::RgbImage,
    object: &[bool],
    what: &str,
) -> anyhow::Result<(Comparison, Option<Metrics>)> {
    let hit = &reference.aovs.hit;
    let run = |mask: &[bool]| {
        compare(
            &reference.image,
            test,
            Some(mask),
            EVAL_TONEMAP,
            EVAL_EXPOSURE,
        )
        .with_context(|| format!("cannot compare {what} with its reference"))
    };
    let whole = run(hit)?;
    let object: Vec<bool> = hit.iter().zip(object).map(|(&h, &o)| h && o).collect();
    let object = if object.contains(&true) {
        Some(Metrics::of(&run(&object)?))
    } else {
        None
    };
    Ok((whole, object))
}

/// The reference of one (scene, environment, case), kept for the GPU cells.
struct RefEntry {
    scene: usize,
    case: usize,
    image: ReferenceImage,
}

/// The scenes and environments of a plan, loaded (module docs): everything that can fail on
/// an input file, before the caller creates any output.
pub struct EvalInputs {
    scenes: Vec<EvalScene>,
    cubes: Vec<CubeMap>,
    /// When loading started (the report's total time counts from here).
    start: Instant,
    load_s: f64,
}

impl EvalInputs {
    /// Loads every scene of `plan` framed at its size, and every environment at its face size.
    /// Errors name the flag and the file.
    pub fn load(plan: &EvalPlan) -> anyhow::Result<EvalInputs> {
        let start = Instant::now();
        let s = &plan.settings;
        let scenes: Vec<EvalScene> = plan
            .scenes
            .iter()
            .map(|c| load_eval_scene(c, (s.width, s.height)))
            .collect::<anyhow::Result<_>>()?;
        let env_options = EnvOptions {
            face_size: s.face,
            rotate_deg: 0.0,
            scale: 1.0,
            sanitize: false,
        };
        let cubes: Vec<CubeMap> = plan
            .envs
            .iter()
            .map(|e| {
                load_environment(&e.source, &env_options)
                    .map(|(cube, _)| cube)
                    .with_context(|| format!("cannot use --envs {}", e.source_text()))
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(EvalInputs {
            scenes,
            cubes,
            start,
            load_s: start.elapsed().as_secs_f64(),
        })
    }
}

/// What [`run`] tells its caller as it goes. The images are the caller's to keep (under
/// `images/` of the output folder with `--keep-images`); an error returned from the callback
/// ends the run with that error.
pub enum EvalProgress<'a> {
    /// The run starts: this many renders (references and method frames) follow.
    Start {
        /// References (two per row) plus cells.
        renders: usize,
    },
    /// What is being rendered now.
    Step(String),
    /// One render finished.
    Rendered,
    /// A reference or a method's frame, when the settings keep images: the file stem
    /// (`scene_env_case_method`, `…_reference`, `…_reference2`, with the case's
    /// [`MaterialCase::tag`]) and the image.
    Image {
        /// File stem.
        name: String,
        /// The linear image.
        image: &'a RgbImage,
    },
    /// A cell's comparison with its reference, when the settings keep images: the file stem
    /// of its FLIP error image (`…_flip`) and the comparison that draws it.
    ErrorImage {
        /// File stem.
        name: String,
        /// The comparison over the hit mask.
        comparison: &'a Comparison,
    },
}

/// What a run returns: the report and the image grid.
pub struct EvalOutput {
    /// Everything measured.
    pub report: EvalReport,
    /// The grid of thumbnails (module docs), for `grid.png`.
    pub grid: image::RgbImage,
}

/// Runs the quality matrix of `plan` (module docs) on `ctx` with the loaded `inputs`,
/// telling `progress` what it does. Writes nothing.
pub fn run(
    plan: &EvalPlan,
    inputs: &EvalInputs,
    ctx: &GpuContext,
    progress: &mut dyn FnMut(EvalProgress<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<EvalOutput> {
    let s = &plan.settings;
    let scenes = &inputs.scenes;
    let cubes = &inputs.cubes;
    let mut timing = Timing {
        load_s: inputs.load_s,
        ..Timing::default()
    };

    let cases = &s.cases;
    let n_refs = plan.envs.len() * scenes.len() * cases.len();
    let n_cells = n_refs * plan.methods.len();
    progress(EvalProgress::Start {
        renders: 2 * n_refs + n_cells,
    })?;
    tracing::info!(
        "eval: {} scenes × {} environments × {} material cases × {} methods = {n_cells} \
         cells, {} references of {} spp at {}×{}",
        scenes.len(),
        plan.envs.len(),
        cases.len(),
        plan.methods.len(),
        2 * n_refs,
        s.spp,
        s.width,
        s.height
    );

    let mut references = Vec::new();
    let mut cells = Vec::new();
    let mut grid_rows = Vec::new();
    let (mut rays, mut ray_seconds) = (0u64, 0f64);
    let mut ns: Vec<(usize, SplitMode)> = plan
        .methods
        .iter()
        .map(|m| (m.lights(s.baseline_lights), m.split()))
        .collect();
    ns.sort_unstable_by_key(|&(n, split)| (n, split.name()));
    ns.dedup();

    let defaults = RenderSettings::default();
    for (env, cube) in plan.envs.iter().zip(cubes) {
        // References: two seeds per (scene, case).
        let mut refs: Vec<RefEntry> = Vec::new();
        for (si, scene) in scenes.iter().enumerate() {
            for (ci, case) in cases.iter().enumerate() {
                let label = &case.label;
                progress(EvalProgress::Step(format!(
                    "reference {} · {} · {label}",
                    scene.name, env.name
                )))?;
                let t = Instant::now();
                let lit = scene.with_case(case);
                let renderer =
                    pemlight_reference::Renderer::new(&lit, cube).with_context(|| {
                        format!(
                            "cannot render the reference of {} · {}",
                            scene.name, env.name
                        )
                    })?;
                let mut render = |seed: u64| {
                    let r = renderer
                        .render(&ReferenceSettings {
                            spp: s.spp,
                            seed,
                            threads: s.threads,
                            show_background: true,
                            visibility: s.visibility,
                            pixel_filter: s.pixel_filter,
                            ..ReferenceSettings::default()
                        })
                        .with_context(|| {
                            format!(
                                "cannot render the reference of {} · {} · {label}",
                                scene.name, env.name
                            )
                        });
                    progress(EvalProgress::Rendered)?;
                    r
                };
                let first = render(s.seeds[0])?;
                let second = render(s.seeds[1])?;
                timing.reference_s += t.elapsed().as_secs_f64();
                let t = Instant::now();
                let what = format!(
                    "{} · {} · {label} (seed {})",
                    scene.name, env.name, s.seeds[1]
                );
                let (noise, object_noise) =
                    compare_regions(&first, &second.image, &scene.object, &what)?;
                let noise = Metrics::of(&noise);
                timing.compare_s += t.elapsed().as_secs_f64();
                let (r, sec) = (
                    first.stats.rays_traced + second.stats.rays_traced,
                    first.stats.render_seconds + second.stats.render_seconds,
                );
                rays += r;
                ray_seconds += sec;
                references.push(ReferenceRow {
                    scene: scene.name.clone(),
                    env: env.name.clone(),
                    case: case.fields(),
                    noise,
                    object_noise,
                    rays: r,
                    seconds: sec,
                    rays_per_second: r as f64 / sec.max(1e-9),
                });
                if s.keep_images {
                    let base = format!("{}_{}_{}", scene.name, env.name, case.tag());
                    for (suffix, r) in [("reference", &first), ("reference2", &second)] {
                        progress(EvalProgress::Image {
                            name: format!("{base}_{suffix}"),
                            image: &r.image,
                        })?;
                    }
                }
                refs.push(RefEntry {
                    scene: si,
                    case: ci,
                    image: first,
                });
            }
        }

        // Grid rows of this environment: the references now, the methods as they come.
        let row_base = grid_rows.len();
        let mut row_of = std::collections::HashMap::new();
        for (si, scene) in scenes.iter().enumerate() {
            for (ci, case) in cases.iter().enumerate() {
                if !s.in_grid(ci) {
                    continue;
                }
                let r = refs
                    .iter()
                    .find(|r| r.scene == si && r.case == ci)
                    .context("every reference was rendered")?;
                row_of.insert((si, ci), grid_rows.len());
                grid_rows.push(GridRow {
                    label: [scene.name.clone(), env.name.clone(), case.label.clone()],
                    images: vec![(thumb_of(&r.image.image), None)],
                });
            }
        }
        let mut env_cells: Vec<(usize, usize, usize, Cell, Thumb)> = Vec::new();

        // The GPU methods: one Lighting per N, one Renderer per (scene, method).
        for &(n, split) in &ns {
            progress(EvalProgress::Step(format!(
                "lights and PEMs, N = {n}, {}",
                env.name
            )))?;
            let t = Instant::now();
            let lighting =
                Lighting::new(ctx, cube.clone(), n, split, &defaults.filter, s.pem_format)
                    .with_context(|| {
                        format!("cannot build N = {n} lights and PEMs of {}", env.name)
                    })?;
            ctx.wait().context("building the PEMs")?;
            timing.lighting_s += t.elapsed().as_secs_f64();
            for (si, scene) in scenes.iter().enumerate() {
                for (mi, method) in plan.methods.iter().enumerate() {
                    if method.lights(s.baseline_lights) != n || method.split() != split {
                        continue;
                    }
                    let t = Instant::now();
                    let options = RendererOptions {
                        shadows: ShadowSettings {
                            mode: method.shadow_mode(),
                            visibility: s.visibility,
                            contact: !matches!(
                                method,
                                Method::Regions(_, RegionsVariant { contact: false, .. })
                            ),
                            map_size: s.shadow_map,
                            budget_mib: s.shadow_budget_mib,
                            ..ShadowSettings::default()
                        },
                        msaa: s.msaa,
                        ..RendererOptions::default()
                    };
                    let first = scene.with_case(&cases[0]);
                    let mut renderer = Renderer::new(ctx, &first, &lighting, options)
                        .with_context(|| {
                            format!(
                                "cannot set up {} for {} · {}",
                                method.name(),
                                scene.name,
                                env.name
                            )
                        })?;
                    timing.gpu_s += t.elapsed().as_secs_f64();
                    for (ci, case) in cases.iter().enumerate() {
                        let what = format!(
                            "{} · {} · {} · {}",
                            scene.name,
                            env.name,
                            case.label,
                            method.name()
                        );
                        progress(EvalProgress::Step(what.clone()))?;
                        let t = Instant::now();
                        renderer
                            .set_materials(ctx, &lighting, &scene.materials(case))
                            .with_context(|| format!("cannot set the materials of {what}"))?;
                        let frame = renderer
                            .render(ctx)
                            .with_context(|| format!("cannot render {what}"))?;
                        timing.gpu_s += t.elapsed().as_secs_f64();
                        let t = Instant::now();
                        let reference = refs
                            .iter()
                            .find(|r| r.scene == si && r.case == ci)
                            .context("every reference was rendered")?;
                        let (c, object) =
                            compare_regions(&reference.image, &frame.image, &scene.object, &what)?;
                        timing.compare_s += t.elapsed().as_secs_f64();
                        if s.keep_images {
                            let base = format!(
                                "{}_{}_{}_{}",
                                scene.name,
                                env.name,
                                case.tag(),
                                method.name()
                            );
                            progress(EvalProgress::Image {
                                name: base.clone(),
                                image: &frame.image,
                            })?;
                            progress(EvalProgress::ErrorImage {
                                name: format!("{base}_flip"),
                                comparison: &c,
                            })?;
                        }
                        let cell = Cell {
                            scene: scene.name.clone(),
                            env: env.name.clone(),
                            case: case.fields(),
                            method: method.name(),
                            lights: n,
                            mask: Metrics::of(&c),
                            object,
                        };
                        env_cells.push((si, ci, mi, cell, thumb_of(&frame.image)));
                        progress(EvalProgress::Rendered)?;
                    }
                }
            }
        }
        // Cells in table order (scene, case, method), whatever order the N loop made them in.
        env_cells.sort_by_key(|(si, ci, mi, _, _)| (*si, *ci, *mi));
        for (si, ci, _, cell, thumb) in env_cells {
            if let Some(&r) = row_of.get(&(si, ci)) {
                grid_rows[r].images.push((thumb, Some(cell.mask.flip)));
            }
            cells.push(cell);
        }
        debug_assert!(grid_rows[row_base..]
            .iter()
            .all(|r| r.images.len() == plan.methods.len() + 1));
        tracing::info!("eval: {} done", env.name);
    }

    let reference_rays_per_second = rays as f64 / ray_seconds.max(1e-9);
    let summary: Vec<CaseSummary> = ImageRegion::ALL
        .iter()
        .flat_map(|&region| summarise(cases, &s.methods, &cells, &references, region))
        .collect();
    timing.total_s = inputs.start.elapsed().as_secs_f64();
    let report = EvalReport {
        command: s.command(),
        device: Device::of(&ctx.info),
        settings: s.clone(),
        reference_rays_per_second,
        references,
        cells,
        summary,
        timing,
    };

    let mut columns = vec!["reference".to_string()];
    columns.extend(s.methods.iter().cloned());
    let title = format!(
        "pemlight eval · FLIP over the hit mask · none/ao/lights at N = {}",
        s.baseline_lights
    );
    let grid = grid_image(&title, &columns, &grid_rows, s.thumb)?;
    Ok(EvalOutput { report, grid })
}
