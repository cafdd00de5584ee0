//! Rebuilds off the render thread: a new environment, N, the split or the radiance scale
//! rebuild the lights and PEMs ([`Lighting::new`]) and then the renderer; a new shadow mode,
//! shadow-map size or background only the renderer ([`Renderer::new`], with the lighting
//! kept); a dropped mesh or scene file is loaded here too. The window keeps drawing the
//! current renderer meanwhile and swaps in the new one when it is complete; a failed rebuild
//! leaves the current scene as it was and reports its error. One rebuild runs at a time; a
//! request made while one runs waits, and a newer request replaces a waiting one.

use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::median_cut::SplitMode;
use pemlight_core::pem::FilterKind;
use pemlight_core::scene::{EnvSource, RenderSettings, Scene};
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::render::{Lighting, Renderer, RendererOptions};
use pemlight_gpu::PemFormat;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::sync::Arc;
use std::time::Instant;

/// Opens a mesh or scene file (a dropped file, `open` in a script) with the viewer's other
/// flags, as `pemlight render --mesh FILE` or `--scene FILE` would; the error names the file.
pub type SceneLoader =
    dyn Fn(&std::path::Path) -> Result<(Scene, RenderSettings), String> + Send + Sync;

/// What the lights and PEMs are made from.
#[derive(Clone, Debug, PartialEq)]
pub struct LightingSpec {
    /// The environment.
    pub env: EnvSource,
    /// Face size, rotation at load, scale, sanitising.
    pub env_options: EnvOptions,
    /// N.
    pub lights: usize,
    /// Median-cut scheme.
    pub split: SplitMode,
    /// PEM filter.
    pub filter: FilterKind,
    /// PEM storage format.
    pub pem_format: PemFormat,
}

/// What to rebuild.
pub enum Source {
    /// The scene as it is.
    Current(Box<Scene>),
    /// A mesh or scene file to open with the loader.
    Open(PathBuf, Arc<SceneLoader>),
}

/// One rebuild request.
pub struct Job {
    /// What the progress indicator says.
    pub what: String,
    /// The scene.
    pub source: Source,
    /// The lighting to build, or `None` to keep `current` (also for an opened mesh; an opened
    /// scene file brings its own).
    pub lighting: Option<LightingSpec>,
    /// The lighting in use and its spec.
    pub current: (Arc<Lighting>, LightingSpec),
    /// The renderer's options (for an opened scene file, its settings win).
    pub options: RendererOptions,
}

/// A finished rebuild.
pub struct Built {
    /// The scene (the user's frame, unrotated).
    pub scene: Scene,
    /// Its settings, when a scene file was opened (its display settings then apply).
    pub settings: Option<RenderSettings>,
    /// The lighting and what it was made from.
    pub lighting: (Arc<Lighting>, LightingSpec),
    /// The renderer (at the scene camera's size; the window resizes it).
    pub renderer: Renderer,
    /// Its options.
    pub options: RendererOptions,
    /// Wall time of the rebuild, ms.
    pub ms: f64,
}

fn build(ctx: &GpuContext, job: Job) -> Result<Built, String> {
    let start = Instant::now();
    let mut options = job.options;
    let (scene, settings) = match job.source {
        Source::Current(scene) => (*scene, None),
        Source::Open(path, loader) => {
            let (scene, settings) = loader(&path)?;
            // A scene file brings its environment and settings; a mesh keeps the current ones.
            (scene, is_scene_file(&path).then_some(settings))
        }
    };
    let mut spec = job.lighting;
    if let Some(s) = &settings {
        // A scene file brings its environment and settings.
        options = RendererOptions {
            strategy: options.strategy,
            ..RendererOptions::from_settings(s)
        };
        spec = Some(LightingSpec {
            env: scene.env.source.clone(),
            env_options: s.env_options(&scene),
            lights: s.lights,
            split: s.split,
            filter: s.filter,
            pem_format: job.current.1.pem_format,
        });
    }
    let lighting = match spec {
        Some(spec) => {
            let (cube, _) = load_environment(&spec.env, &spec.env_options)
                .map_err(|e| format!("cannot load the environment {}: {e}", spec.env))?;
            let lighting = Lighting::new(
                ctx,
                cube,
                spec.lights,
                spec.split,
                &spec.filter,
                spec.pem_format,
            )
            .map_err(|e| format!("cannot build the lights and PEMs: {e}"))?;
            ctx.wait().map_err(|e| format!("building the PEMs: {e}"))?;
            (Arc::new(lighting), spec)
        }
        None => job.current,
    };
    let mut renderer = Renderer::new(ctx, &scene, &lighting.0, options)
        .map_err(|e| format!("cannot set up the renderer: {e}"))?;
    renderer
        .add_scene_skins(ctx, &scene)
        .map_err(|e| format!("cannot upload the skinned meshes: {e}"))?;
    Ok(Built {
        scene,
        settings,
        lighting,
        renderer,
        options,
        ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// Whether `path` names a scene file (`.toml`) rather than a mesh.
pub fn is_scene_file(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// A rebuild in flight.
struct Running {
    what: String,
    started: Instant,
    frames_at_start: u64,
    rx: Receiver<Result<Built, String>>,
}

/// What one finished rebuild did, for the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RebuildRecord {
    /// What was rebuilt.
    pub what: String,
    /// Wall time, ms.
    pub ms: f64,
    /// Frames presented while it ran.
    pub frames_during: u64,
    /// Its error, if it failed.
    pub error: Option<String>,
}

/// The rebuild queue (module docs).
pub struct Rebuilder {
    ctx: Arc<GpuContext>,
    running: Option<Running>,
    waiting: Option<Job>,
    /// Every finished rebuild, oldest first.
    pub records: Vec<RebuildRecord>,
}

impl Rebuilder {
    /// A queue building on `ctx`.
    pub fn new(ctx: Arc<GpuContext>) -> Rebuilder {
        Rebuilder {
            ctx,
            running: None,
            waiting: None,
            records: Vec::new(),
        }
    }

    /// Queues `job`: starts it now when nothing runs, else it waits (replacing a waiting one).
    pub fn request(&mut self, job: Job, frames: u64) {
        if self.running.is_some() {
            self.waiting = Some(job);
        } else {
            self.start(job, frames);
        }
    }

    fn start(&mut self, job: Job, frames: u64) {
        let (tx, rx) = channel();
        let ctx = self.ctx.clone();
        let what = job.what.clone();
        let spawned = std::thread::Builder::new()
            .name("pemlight rebuild".into())
            .spawn(move || {
                // A panic in the build (a bug, never an input) becomes an error message.
                let result =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| build(&ctx, job)))
                        .unwrap_or_else(|_| Err("the rebuild failed unexpectedly (a bug)".into()));
                let _ = tx.send(result);
            });
        match spawned {
            Ok(_) => {
                self.running = Some(Running {
                    what,
                    started: Instant::now(),
                    frames_at_start: frames,
                    rx,
                })
            }
            Err(e) => self.records.push(RebuildRecord {
                what,
                ms: 0.0,
                frames_during: 0,
                error: Some(format!("cannot start the rebuild thread: {e}")),
            }),
        }
    }

    /// What runs now and for how long, for the progress indicator.
    pub fn progress(&self) -> Option<(&str, f64)> {
        self.running
            .as_ref()
            .map(|r| (r.what.as_str(), r.started.elapsed().as_secs_f64()))
    }

    /// Whether a rebuild runs or waits.
    pub fn busy(&self) -> bool {
        self.running.is_some() || self.waiting.is_some()
    }

    /// A finished rebuild, if one finished, after `frames` frames in all; starts the waiting
    /// one then.
    pub fn poll(&mut self, frames: u64) -> Option<Result<Built, String>> {
        let running = self.running.as_ref()?;
        let result = match running.rx.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return None,
            Err(TryRecvError::Disconnected) => {
                Err("the rebuild thread ended without a result".into())
            }
        };
        let running = self.running.take()?;
        self.records.push(RebuildRecord {
            what: running.what,
            ms: running.started.elapsed().as_secs_f64() * 1e3,
            frames_during: frames - running.frames_at_start,
            error: result.as_ref().err().cloned(),
        });
        if let Some(job) = self.waiting.take() {
            self.start(job, frames);
        }
        Some(result)
    }
}
