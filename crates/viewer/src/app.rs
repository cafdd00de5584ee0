//! The window: event handling, the frame loop, and the script runner (crate docs).

use crate::adaptive::{scaled_size, Activity, Adaptive, FrameCost, Plan};
use crate::env_frame::{camera_in_env_frame, env_from_scene, mesh_in_env_frame};
use crate::layout::{self, PanelState, Rect};
use crate::panel::{self, Action, Controls, FrameTimes, Message, PanelInfo};
use crate::playback::{Playback, Posed};
use crate::rebuild::{Built, Job, LightingSpec, RebuildRecord, Rebuilder, Source};
use crate::record::{Recording, Restore};
use crate::script::{Control, PanelStep, Script, Step};
use crate::undo::MaterialHistory;
use crate::{orbit, SceneLoader, ViewerConfig, ViewerError};
use pemlight_core::env::load_environment;
use pemlight_core::image_io::{write_image_pair, write_png_rgb8};
use pemlight_core::scene::save::{self, Shown};
use pemlight_core::scene::{Camera, EnvSource, Material, RenderSettings, Scene};
use pemlight_gpu::context::{ContextOptions, GpuContext};
use pemlight_gpu::plumbing::{encode_read, readback_buffer, TexelRows, TextureRegion};
use pemlight_gpu::readback::map_read;
use pemlight_gpu::render::{
    Lighting, Renderer, RendererOptions, ShadowUpdate, ToneMapPass, ToneMapRegion,
};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

/// Frames kept for the frame-time graph and the report.
pub const HISTORY_FRAMES: usize = 240;

/// Longest a script's `wait-rebuild` waits, seconds: a rebuild of the largest environment
/// lavapipe builds in the tests takes well under a minute; ten minutes means it hangs.
pub const MAX_REBUILD_WAIT_S: f64 = 600.0;

/// Most messages the panel keeps.
const MAX_MESSAGES: usize = 8;

/// Presented frames kept for the report's per-frame log.
pub const FRAME_LOG: usize = 4096;

/// How often an idle window (nothing moving, full quality on screen) draws its panel, when no
/// input wakes it sooner.
const IDLE_REDRAW: Duration = Duration::from_millis(100);

/// One presented frame, for the report.
#[derive(Clone, Debug, serde::Serialize)]
struct Presented {
    /// Milliseconds since the window opened, when the frame was presented.
    t_ms: f64,
    /// Whether the 3D frame was drawn anew (else the last one was shown again).
    drawn: bool,
    /// The resolution of the frame shown, a fraction of the view's.
    scale: f32,
    /// What its frame did with the shadow maps: `render`, `reuse` or `off`.
    shadows: &'static str,
    /// Whether it had one sample per pixel (a preview).
    single_sample: bool,
    /// The size of the frame shown.
    width: u32,
    height: u32,
    /// The wall time of this pass of the loop, ms.
    wall_ms: f64,
    /// The time of each category of the renderer's passes when the frame was drawn, ms.
    pass_ms: Vec<(String, f64)>,
}

fn shadow_name(u: ShadowUpdate) -> &'static str {
    match u {
        ShadowUpdate::Render => "render",
        ShadowUpdate::Reuse => "reuse",
        ShadowUpdate::Off => "off",
    }
}

/// What the frame on screen shows: the camera (in the environment's frame) and the counts of
/// changes to the view and to the meshes when it was drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DrawKey {
    camera: Camera,
    view_gen: u64,
    mesh_gen: u64,
}

/// What the device reports outside any error scope: uncaptured errors and its loss.
#[derive(Default)]
struct DeviceReports {
    errors: Vec<String>,
    lost: Option<String>,
}

/// The scene as drawn now.
struct Live {
    /// The scene in the user's frame (unrotated).
    scene: Scene,
    lighting: Arc<Lighting>,
    spec: LightingSpec,
    renderer: Renderer,
    options: RendererOptions,
    /// The camera in the user's frame, at the window's size.
    camera: Camera,
    /// The environment rotation the renderer's meshes were turned by.
    uploaded_rotation: f32,
    /// The materials the renderer has.
    materials: Vec<Material>,
}

/// The window's GPU side.
struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    tonemap: ToneMapPass,
    tonemap_group: wgpu::BindGroup,
    egui_renderer: egui_wgpu::Renderer,
    egui_state: egui_winit::State,
}

/// The script's progress.
struct Runner {
    script: Script,
    next: usize,
    wait_frames: u32,
    waiting_rebuild: Option<Instant>,
    waiting_refined: Option<Instant>,
    /// Frames in a row found at full quality while `waiting_refined`.
    refined_frames: u32,
    waiting_record: bool,
}

/// Mouse state for navigation.
#[derive(Default)]
struct Mouse {
    position: Option<(f64, f64)>,
    orbiting: bool,
    panning: bool,
}

struct App {
    ctx: Arc<GpuContext>,
    loader: Arc<SceneLoader>,
    live: Live,
    controls: Controls,
    /// What the last rebuild request asked for (so that a control changed once asks once).
    requested: (LightingSpec, RendererOptions),
    rebuilder: Rebuilder,
    gpu: Option<Gpu>,
    egui_ctx: egui::Context,
    mouse: Mouse,
    messages: Vec<Message>,
    history: VecDeque<FrameTimes>,
    frames: u64,
    runner: Option<Runner>,
    pending_screenshot: Option<PathBuf>,
    pending_capture: Option<PathBuf>,
    screenshot_count: u32,
    /// A fatal error that ends the run.
    fatal: Option<ViewerError>,
    /// Errors met while a script ran (also shown in the window).
    script_errors: Vec<String>,
    scripted: bool,
    /// What the renderer's moving meshes show (`None`: pose them at the next frame).
    posed: Option<Posed>,
    /// When the last frame advanced the animation's clock.
    last_frame: Option<Instant>,
    /// Frames that posed the moving meshes (for the report).
    poses: u64,
    /// What the user asked of the panel.
    panel: PanelState,
    /// A width a script asked for, applied at the next frame.
    panel_set: Option<f32>,
    /// The 3D view, window pixels.
    view: Rect,
    /// The "panel" button over the view while the panel is hidden, window pixels.
    overlay: Option<Rect>,
    /// Whether the window was too small for the panel at the last frame.
    too_small: bool,
    /// The frame-time controller.
    adaptive: Adaptive,
    /// Changes to what the view shows other than the meshes (camera size, materials, the
    /// renderer), and to the meshes.
    view_gen: u64,
    mesh_gen: u64,
    /// What the frame on screen shows.
    drawn: Option<DrawKey>,
    /// The presented frames, for the report.
    presented: VecDeque<Presented>,
    /// When the window opened.
    opened: Instant,
    /// When the panel was last drawn.
    last_redraw: Instant,
    /// The recording under way.
    recording: Option<Recording>,
    /// Errors and loss reported by the device.
    device: Arc<Mutex<DeviceReports>>,
    /// The materials before each change, for undo.
    material_history: MaterialHistory,
    /// The keyboard's modifiers (Ctrl+Z: undo).
    modifiers: winit::keyboard::ModifiersState,
    /// What made the pending change of the materials, when not the panel.
    material_change: Option<MaterialChange>,
}

/// What changed the materials, for [`MaterialHistory`].
#[derive(Clone, Copy, Debug, PartialEq)]
enum MaterialChange {
    /// A script's `set` step: a change of its own.
    Script,
    /// An undo: no change to record.
    Undo,
}

/// Opens the window and runs until it is closed or the script quits.
///
/// Errors: no display ([`ViewerError::NoDisplay`]), a device, environment or renderer that
/// cannot be set up for the first scene, and a script that cannot finish.
pub fn run(config: ViewerConfig) -> Result<(), ViewerError> {
    let event_loop = EventLoop::new().map_err(|e| ViewerError::NoDisplay(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let ctx = Arc::new(GpuContext::new(&ContextOptions {
        backend: config.backend,
    })?);
    let settings = &config.settings;
    let scene = config.scene;
    let spec = LightingSpec {
        env: scene.env.source.clone(),
        env_options: settings.env_options(&scene),
        lights: settings.lights,
        split: settings.split,
        filter: settings.filter,
        pem_format: config.pem_format,
    };
    let (cube, _) =
        load_environment(&spec.env, &spec.env_options).map_err(|e| ViewerError::Env {
            source_name: spec.env.to_string(),
            message: e.to_string(),
        })?;
    let lighting = Lighting::new(
        &ctx,
        cube,
        spec.lights,
        spec.split,
        &spec.filter,
        spec.pem_format,
    )?;
    ctx.wait()?;
    let options = RendererOptions {
        strategy: config.strategy,
        ..RendererOptions::from_settings(settings)
    };
    let mut renderer = Renderer::new(&ctx, &scene, &lighting, options)?;
    renderer.add_scene_skins(&ctx, &scene)?;
    // The previews' pipelines now, not at the first drag.
    warm_up_previews(&ctx, &mut renderer)?;
    let materials: Vec<Material> = scene.meshes.iter().map(|m| m.material).collect();
    let mut controls = Controls::new(settings, &spec, &options, &materials);
    let scripted = config.script.is_some();
    // A person sees the scene move at once; a script starts paused at `--time` (`play`).
    controls.playback = Playback::new(&scene.motion, !scripted);
    controls.frame_target_ms = config.frame_target_ms;
    // Errors outside the context's error scopes (the window's surface, the panel's renderer)
    // and the loss of the device become messages instead of wgpu's default panic.
    let device = Arc::new(Mutex::new(DeviceReports::default()));
    {
        let d = device.clone();
        ctx.device.on_uncaptured_error(Arc::new(move |e| {
            if let Ok(mut d) = d.lock() {
                d.errors.push(e.to_string());
            }
        }));
        let d = device.clone();
        ctx.device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut d) = d.lock() {
                d.lost.get_or_insert(format!("{reason:?}: {message}"));
            }
        });
    }
    let live = Live {
        camera: scene.camera,
        scene,
        lighting: Arc::new(lighting),
        spec: spec.clone(),
        renderer,
        options,
        uploaded_rotation: 0.0,
        materials,
    };
    let mut app = App {
        rebuilder: Rebuilder::new(ctx.clone()),
        ctx,
        loader: config.loader,
        live,
        controls,
        requested: (spec, options),
        gpu: None,
        egui_ctx: egui::Context::default(),
        mouse: Mouse::default(),
        messages: Vec::new(),
        history: VecDeque::with_capacity(HISTORY_FRAMES),
        frames: 0,
        runner: config.script.map(|script| Runner {
            script,
            next: 0,
            wait_frames: 0,
            waiting_rebuild: None,
            waiting_refined: None,
            refined_frames: 0,
            waiting_record: false,
        }),
        pending_screenshot: None,
        pending_capture: None,
        screenshot_count: 0,
        fatal: None,
        script_errors: Vec::new(),
        scripted,
        posed: None,
        last_frame: None,
        poses: 0,
        panel: PanelState::default(),
        panel_set: None,
        view: Rect {
            x: 0,
            y: 0,
            width: 1,
            height: 1,
        },
        overlay: None,
        too_small: false,
        adaptive: Adaptive::new(config.frame_target_ms),
        view_gen: 0,
        mesh_gen: 0,
        drawn: None,
        presented: VecDeque::with_capacity(FRAME_LOG),
        opened: Instant::now(),
        last_redraw: Instant::now(),
        recording: None,
        device,
        material_history: MaterialHistory::default(),
        modifiers: Default::default(),
        material_change: None,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::Window(e.to_string()))?;
    match app.fatal.take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

impl App {
    /// Shows `text` in the panel (and on stderr in a scripted run, so that a test's log has
    /// it).
    fn message(&mut self, text: String, error: bool) {
        if self.scripted || error {
            eprintln!("pemlight view: {text}");
        }
        if error && self.runner.is_some() {
            self.script_errors.push(text.clone());
        }
        self.messages.push(Message { text, error });
        if self.messages.len() > MAX_MESSAGES {
            self.messages.remove(0);
        }
    }

    fn create_gpu(&mut self, event_loop: &ActiveEventLoop) -> Result<Gpu, ViewerError> {
        let cam = self.live.camera;
        let attributes = Window::default_attributes()
            .with_title("pemlight view")
            .with_inner_size(winit::dpi::PhysicalSize::new(cam.width, cam.height));
        let window = Arc::new(
            event_loop
                .create_window(attributes)
                .map_err(|e| ViewerError::Window(e.to_string()))?,
        );
        let surface = self
            .ctx
            .instance
            .create_surface(window.clone())
            .map_err(|e| ViewerError::Window(format!("cannot create the surface: {e}")))?;
        let size = window.inner_size();
        let (w, h) = (size.width.max(1), size.height.max(1));
        let caps = surface.get_capabilities(&self.ctx.adapter);
        let mut config = surface
            .get_default_config(&self.ctx.adapter, w, h)
            .ok_or_else(|| {
                ViewerError::Window(format!(
                    "the adapter {} cannot present to this window",
                    self.ctx.info.name
                ))
            })?;
        // An 8-bit format that stores values as they are, where there is one: the tone-map pass
        // applies the sRGB curve itself, and egui blends in the gamma space it expects.
        if let Some(f) = caps.formats.iter().find(|f| {
            matches!(
                f,
                wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Rgba8Unorm
            )
        }) {
            config.format = *f;
        }
        // The window capture of scripts copies the presented image.
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        config.present_mode = if self.scripted {
            wgpu::PresentMode::AutoNoVsync
        } else {
            wgpu::PresentMode::AutoVsync
        };
        surface.configure(&self.ctx.device, &config);
        let tonemap = ToneMapPass::new(&self.ctx, config.format)?;
        let tonemap_group = tonemap.bind(&self.ctx, self.live.renderer.color_view());
        let egui_renderer = egui_wgpu::Renderer::new(
            &self.ctx.device,
            config.format,
            egui_wgpu::RendererOptions::default(),
        );
        let egui_state = egui_winit::State::new(
            self.egui_ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(self.ctx.device.limits().max_texture_dimension_2d as usize),
        );
        Ok(Gpu {
            window,
            surface,
            config,
            tonemap,
            tonemap_group,
            egui_renderer,
            egui_state,
        })
    }

    /// Resizes the renderer's frame to `w × h` (a view's size at a scale) and binds the new
    /// frame to `gpu`'s tone-map pass; `false` (with a message) when the device refuses it.
    fn resize_renderer(&mut self, gpu: &mut Gpu, w: u32, h: u32) -> bool {
        let now = (
            self.live.renderer.camera().width,
            self.live.renderer.camera().height,
        );
        if now == (w, h) {
            return true;
        }
        if let Err(e) = self.live.renderer.resize(&self.ctx, w, h) {
            self.message(format!("cannot resize the frame to {w}x{h}: {e}"), true);
            return false;
        }
        gpu.tonemap_group = gpu.tonemap.bind(&self.ctx, self.live.renderer.color_view());
        true
    }

    /// Mesh bounds for framing: the meshes that cast shadows (the ground receives only), or
    /// all of them.
    fn frame_bounds(&self) -> pemlight_core::scene::Aabb {
        crate::turntable::subject_bounds(&self.live.scene)
    }

    /// Whether the view is drawn at full quality and nothing changed since.
    fn refined(&self) -> bool {
        let key = DrawKey {
            camera: camera_in_env_frame(&self.live.camera, self.live.uploaded_rotation),
            view_gen: self.view_gen,
            mesh_gen: self.mesh_gen,
        };
        self.drawn == Some(key) && self.adaptive.shown().is_some_and(|p| p.is_full())
    }

    /// The rebuild the controls ask for, if it differs from the last request.
    fn wanted(&self) -> (LightingSpec, RendererOptions) {
        let c = &self.controls;
        let mut spec = self.live.spec.clone();
        spec.env = c.env.clone();
        spec.lights = c.lights;
        spec.split = c.split;
        spec.env_options.scale = c.env_scale;
        let mut options = self.live.options;
        options.shadows.mode = c.shadows;
        options.shadows.map_size = c.shadow_map;
        options.background = c.background;
        (spec, options)
    }

    /// Applies the controls: immediate ones now, the others by a rebuild request.
    fn apply_controls(&mut self) {
        let wanted = self.wanted();
        if wanted != self.requested {
            let lighting_changed = wanted.0 != self.requested.0;
            let what = if lighting_changed {
                format!(
                    "lights and PEMs: {} lights, {} split, environment {}",
                    wanted.0.lights,
                    serde_name(&wanted.0.split),
                    wanted.0.env
                )
            } else {
                format!(
                    "renderer: --shadows {}, shadow map {}, background {}",
                    serde_name(&wanted.1.shadows.mode),
                    wanted.1.shadows.map_size,
                    if wanted.1.background { "on" } else { "off" }
                )
            };
            let job = Job {
                what,
                source: Source::Current(Box::new(self.live.scene.clone())),
                lighting: (wanted.0 != self.live.spec).then(|| wanted.0.clone()),
                current: (self.live.lighting.clone(), self.live.spec.clone()),
                options: wanted.1,
            };
            self.rebuilder.request(job, self.frames);
            self.requested = wanted;
        }
        if self.controls.env_rotate != self.live.uploaded_rotation {
            let rot = self.controls.env_rotate;
            let mut failed = None;
            for (i, m) in self.live.scene.meshes.iter().enumerate() {
                if self.live.scene.motion.moves_mesh(i) {
                    // Posed again, turned, by the next `animate`.
                    continue;
                }
                let (p, n) = mesh_in_env_frame(m, rot);
                if let Err(e) = self.live.renderer.update_mesh(i, &p, &n) {
                    failed = Some(e.to_string());
                    break;
                }
            }
            match failed {
                Some(e) => self.message(format!("cannot rotate the environment: {e}"), true),
                None => {
                    self.live.uploaded_rotation = rot;
                    self.mesh_gen += 1;
                }
            }
        }
        self.adaptive.target_ms = self.controls.frame_target_ms;
        self.apply_materials();
    }

    /// Gives the renderer the panel's materials if they changed, recording the change for
    /// undo ([`MaterialHistory`]).
    fn apply_materials(&mut self) {
        if self.controls.materials != self.live.materials {
            let materials = self.controls.materials.clone();
            match self
                .live
                .renderer
                .set_materials(&self.ctx, &self.live.lighting, &materials)
            {
                Ok(()) => {
                    let before = std::mem::replace(&mut self.live.materials, materials);
                    match self.material_change.take() {
                        Some(MaterialChange::Undo) => {}
                        Some(MaterialChange::Script) => {
                            self.material_history
                                .changed(&before, Instant::now(), false)
                        }
                        None => self.material_history.changed(&before, Instant::now(), true),
                    }
                    self.view_gen += 1;
                }
                Err(e) => {
                    self.material_change = None;
                    self.message(format!("cannot set the materials: {e}"), true);
                    self.controls.materials = self.live.materials.clone();
                }
            }
        }
    }

    /// Swaps in a finished rebuild, or reports its error and keeps the current scene.
    fn install(&mut self, result: Result<Built, String>) {
        let built = match result {
            Ok(b) => b,
            Err(e) => {
                self.message(format!("{e}; the current scene is kept"), true);
                // The controls go back to what is drawn.
                let (spec, options) = (self.live.spec.clone(), self.live.options);
                self.controls.reset_rebuilt(&spec, &options);
                if !self.rebuilder.busy() {
                    self.requested = (spec, options);
                }
                return;
            }
        };
        let opened = built.scene.meshes.len() != self.live.scene.meshes.len()
            || built.settings.is_some()
            || built
                .scene
                .meshes
                .iter()
                .zip(&self.live.scene.meshes)
                .any(|(a, b)| a.name != b.name || a.positions.len() != b.positions.len());
        let size = (self.live.camera.width, self.live.camera.height);
        let built_size = (built.scene.camera.width, built.scene.camera.height);
        self.live.renderer = built.renderer;
        if let Err(e) = warm_up_previews(&self.ctx, &mut self.live.renderer) {
            self.message(format!("cannot build the preview pipelines: {e}"), true);
        }
        self.live.lighting = built.lighting.0;
        self.live.spec = built.lighting.1;
        self.live.options = built.options;
        self.live.uploaded_rotation = 0.0;
        self.live.materials = built.scene.meshes.iter().map(|m| m.material).collect();
        if opened {
            // The new scene's camera was framed for the window; fit it to the view.
            self.live.camera = layout::refit(&built.scene.camera, built_size, size);
            self.controls.materials = self.live.materials.clone();
            self.material_history.clear();
            self.controls.playback = Playback::new(&built.scene.motion, !self.scripted);
        }
        self.live.scene = built.scene;
        self.posed = None;
        if let Some(s) = &built.settings {
            self.controls.exposure = s.exposure;
            self.controls.tonemap = s.tonemap;
        }
        self.view_gen += 1;
        self.mesh_gen += 1;
        self.drawn = None;
        self.adaptive.invalidate();
        let (spec, options) = (self.live.spec.clone(), self.live.options);
        if !self.rebuilder.busy() {
            self.controls.reset_rebuilt(&spec, &options);
            self.requested = (spec, options);
        }
        if let Some(gpu) = &mut self.gpu {
            gpu.tonemap_group = gpu.tonemap.bind(&self.ctx, self.live.renderer.color_view());
        }
        self.message(format!("rebuilt in {:.0} ms", built.ms), false);
        // Rotation and materials are applied to the new renderer by the next apply_controls.
    }

    /// Puts the materials back as they were before the last change.
    fn undo_materials(&mut self) {
        match self.material_history.undo() {
            Some(before) => {
                self.controls.materials = before;
                self.material_change = Some(MaterialChange::Undo);
                self.apply_materials();
                let left = self.material_history.len();
                self.message(
                    format!("undo: the materials before the last change ({left} more)"),
                    false,
                );
            }
            None => self.message("nothing to undo".into(), false),
        }
    }

    fn act(&mut self, action: Action) {
        match action {
            Action::Open(text) => {
                let text = text.trim();
                if text.is_empty() {
                    self.message(
                        "name a file to open: an environment, a mesh, a mesh sequence or a \
                         scene file"
                            .into(),
                        true,
                    );
                } else {
                    self.open(PathBuf::from(text));
                }
            }
            Action::OpenEnv(text) => {
                let text = text.trim().to_string();
                if text.is_empty() {
                    self.message(
                        "name an environment file (.hdr, .exr) or `default`".into(),
                        true,
                    );
                } else if text == "default" {
                    self.controls.env = EnvSource::Default;
                } else {
                    let path = PathBuf::from(&text);
                    match env_file_problem(&path) {
                        Some(problem) => self.message(problem, true),
                        None => self.controls.env = EnvSource::File(path),
                    }
                }
            }
            Action::Frame => {
                self.live.camera = orbit::frame(&self.live.camera, self.frame_bounds());
            }
            Action::TogglePanel => {
                if self.too_small && !self.panel.open {
                    let (w, h) = self.window_size();
                    self.warn(format!(
                        "the window ({w}x{h}) is too small for the panel beside the view: \
                         widen it to at least {} pixels",
                        layout::MIN_VIEW_WIDTH as f32 + layout::MIN_PANEL_WIDTH
                    ));
                }
                self.panel.open = !self.panel.open;
            }
            Action::Record(request) => self.start_recording(request),
            Action::StopRecording => {
                if let Some(rec) = self.recording.take() {
                    let path = rec.request.path.display().to_string();
                    self.end_recording(rec.restore);
                    // Dropping the writer removes its partial file (and ends ffmpeg).
                    drop(rec);
                    self.message(format!("recording stopped; {path} not written"), false);
                }
            }
            Action::Undo => {
                // A panel edit not yet drawn is recorded first, so that it is what goes.
                self.apply_materials();
                self.undo_materials();
            }

            Action::SaveScene(text) => {
                let text = text.trim();
                if text.is_empty() {
                    self.message("name a .toml file to save the scene to".into(), true);
                } else {
                    self.save_scene(Path::new(text));
                }
            }
            Action::Screenshot => {
                let path = loop {
                    self.screenshot_count += 1;
                    let p =
                        PathBuf::from(format!("pemlight-view-{:04}.png", self.screenshot_count));
                    if !p.exists() && !p.with_extension("exr").exists() {
                        break p;
                    }
                };
                self.pending_screenshot = Some(path);
            }
        }
    }

    /// The window's inner size, pixels.
    fn window_size(&self) -> (u32, u32) {
        match &self.gpu {
            Some(g) => (g.config.width, g.config.height),
            None => (self.live.camera.width, self.live.camera.height),
        }
    }

    /// A message shown in the panel and always printed on stderr (a state the user should
    /// know of although it is no error, such as a window too small for the panel).
    fn warn(&mut self, text: String) {
        if !self.scripted {
            eprintln!("pemlight view: {text}");
        }
        self.message(text, false);
    }

    /// Starts `request`, or says why it cannot start.
    fn start_recording(&mut self, request: crate::record::RecordRequest) {
        if self.recording.is_some() {
            self.message("a recording is under way; stop it first".into(), true);
            return;
        }
        if let Err(e) = request.check() {
            self.message(
                format!("cannot record {}: {e}", request.path.display()),
                true,
            );
            return;
        }
        if request.motion == crate::record::RecordMotion::Animation
            && !self.live.scene.motion.moves()
        {
            self.message(
                format!(
                    "cannot record {}: the scene has no animation (record a turntable)",
                    request.path.display()
                ),
                true,
            );
            return;
        }
        let restore = Restore {
            camera: self.live.camera,
            env_rotate: self.controls.env_rotate,
            time: self.controls.playback.time,
            playing: self.controls.playback.playing,
        };
        let view = (self.view.width, self.view.height);
        match Recording::start(request, &self.live.scene, restore, view) {
            Ok(rec) => {
                self.message(
                    format!(
                        "recording {} frames of {}x{} into {}",
                        rec.frames,
                        rec.size.0,
                        rec.size.1,
                        rec.request.path.display()
                    ),
                    false,
                );
                self.recording = Some(rec);
            }
            Err(e) => self.message(format!("cannot record: {e}"), true),
        }
    }

    /// Puts back what a recording changed.
    fn end_recording(&mut self, restore: Restore) {
        self.live.camera = restore.camera;
        self.controls.env_rotate = restore.env_rotate;
        self.controls.playback.time = restore.time;
        self.controls.playback.playing = restore.playing;
    }

    /// Hands the frame just read back to the recording; ends it after its last frame or an
    /// error.
    fn record_frame(&mut self, image: &pemlight_core::image_io::RgbImage) {
        let Some(rec) = self.recording.as_mut() else {
            return;
        };
        let (tm, exposure) = (self.controls.tonemap, self.controls.exposure);
        let rgb: Vec<u8> = image
            .data
            .iter()
            .flat_map(|&c| tm.to_srgb8(c, exposure))
            .collect();
        let result = rec.push(&rgb);
        match result {
            Ok(false) => {}
            Ok(true) => {
                let Some(rec) = self.recording.take() else {
                    return;
                };
                let restore = rec.restore;
                let path = rec.request.path.clone();
                let finished = rec.finish();
                self.end_recording(restore);
                match finished {
                    Ok(n) => self.message(format!("wrote {} ({n} frames)", path.display()), false),
                    Err(e) => self.message(format!("cannot record: {e}"), true),
                }
            }
            Err(e) => {
                if let Some(rec) = self.recording.take() {
                    self.end_recording(rec.restore);
                }
                self.message(format!("cannot record: {e}; nothing written"), true);
            }
        }
    }

    /// A dropped or opened file: an environment, a mesh or a scene file by its extension;
    /// anything else is refused with a message.
    fn open(&mut self, path: PathBuf) {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        match ext.as_str() {
            "hdr" | "exr" => match env_file_problem(&path) {
                Some(problem) => self.message(problem, true),
                None => {
                    self.controls.env_path = path.display().to_string();
                    self.controls.env = EnvSource::File(path);
                }
            },
            _ if pemlight_core::scene::sequence::is_sequence(&path) => self.open_mesh(path),
            "obj" | "ply" | "gltf" | "glb" | "toml" => {
                if !path.is_file() {
                    self.message(format!("{}: no such file", path.display()), true);
                    return;
                }
                self.open_mesh(path);
            }
            _ => self.message(
                format!(
                    "{}: unsupported file type (environments: .hdr, .exr; meshes: .obj, .ply, \
                     .gltf, .glb; mesh sequences: a folder or a %d pattern; scenes: .toml)",
                    path.display()
                ),
                true,
            ),
        }
    }

    /// Opens a mesh, a mesh sequence or a scene file off the render thread.
    fn open_mesh(&mut self, path: PathBuf) {
        let job = Job {
            what: format!("opening {}", path.display()),
            source: Source::Open(path, self.loader.clone()),
            lighting: None,
            current: (self.live.lighting.clone(), self.live.spec.clone()),
            options: self.live.options,
        };
        self.rebuilder.request(job, self.frames);
    }

    /// Moves the animation's clock on and poses the moving meshes when what they should show
    /// (time, animation, sequence rate, environment rotation) differs from what they show:
    /// every frame while playing ([`crate::playback`]).
    fn animate(&mut self) {
        let now = Instant::now();
        let dt = self
            .last_frame
            .map_or(0.0, |last| (now - last).as_secs_f64());
        self.last_frame = Some(now);
        if !self.live.scene.motion.moves() {
            return;
        }
        if let Some(fps) = self.controls.playback.sequence_fps {
            for s in &mut self.live.scene.motion.sequences {
                if s.sequence.fps != fps {
                    Arc::make_mut(&mut s.sequence).fps = fps;
                }
            }
        }
        let period = self
            .live
            .scene
            .motion
            .period(self.controls.playback.animation);
        self.controls.playback.advance(dt, period);
        let key = Posed::of(&self.controls.playback, self.live.uploaded_rotation);
        if self.posed == Some(key) {
            return;
        }
        let updates = self
            .live
            .scene
            .pose(key.animation, key.time)
            .map_err(|e| e.to_string());
        let result = updates.and_then(|u| {
            self.live
                .renderer
                .apply_motion(&self.ctx, &u, env_from_scene(key.rotation))
                .map_err(|e| e.to_string())
        });
        self.posed = Some(key);
        self.mesh_gen += 1;
        match result {
            Ok(()) => self.poses += 1,
            Err(e) => {
                self.controls.playback.playing = false;
                self.message(
                    format!("cannot pose the scene at {:.3} s: {e}; paused", key.time),
                    true,
                );
            }
        }
    }

    /// Runs script steps until one waits for frames (module docs of [`crate::script`]).
    fn run_script(&mut self, event_loop: &ActiveEventLoop) {
        loop {
            let Some(runner) = self.runner.as_mut() else {
                return;
            };
            if runner.wait_frames > 0 {
                runner.wait_frames -= 1;
                return;
            }
            if let Some(since) = runner.waiting_rebuild {
                if self.rebuilder.busy() {
                    if since.elapsed().as_secs_f64() > MAX_REBUILD_WAIT_S {
                        self.fatal = Some(ViewerError::Script {
                            path: runner.script.path.display().to_string(),
                            message: format!(
                                "wait-rebuild: the rebuild still runs after {MAX_REBUILD_WAIT_S} s"
                            ),
                        });
                        event_loop.exit();
                    }
                    return;
                }
                runner.waiting_rebuild = None;
            }
            if let Some(since) = runner.waiting_refined {
                let path = runner.script.path.display().to_string();
                let before = runner.refined_frames;
                // A playing scene is never still: it counts as refined.
                let playing = self.live.scene.motion.moves() && self.controls.playback.playing;
                // Two frames in a row: the panel may settle its width in the first.
                let refined = self.refined() || playing;
                let streak = if refined { before + 1 } else { 0 };
                if let Some(r) = self.runner.as_mut() {
                    r.refined_frames = streak;
                }
                if streak < 2 {
                    if since.elapsed().as_secs_f64() > MAX_REBUILD_WAIT_S {
                        self.fatal = Some(ViewerError::Script {
                            path,
                            message: format!(
                                "wait-refined: not at full quality after {MAX_REBUILD_WAIT_S} s"
                            ),
                        });
                        event_loop.exit();
                    }
                    return;
                }
                if let Some(r) = self.runner.as_mut() {
                    r.waiting_refined = None;
                    r.refined_frames = 0;
                }
            }
            let recording = self.recording.is_some();
            let Some(runner) = self.runner.as_mut() else {
                return;
            };
            if runner.waiting_record && recording {
                return;
            }
            runner.waiting_record = false;
            let Some((line, step)) = runner.script.steps.get(runner.next).cloned() else {
                // The script ran out without `quit`: close as if it had one.
                event_loop.exit();
                return;
            };
            runner.next += 1;
            match step {
                Step::Camera(c) => {
                    let cam = &mut self.live.camera;
                    cam.origin = c.origin;
                    cam.target = c.target;
                    cam.up = c.up.unwrap_or(glam::Vec3::Y);
                }
                Step::Orbit(yaw, pitch) => {
                    self.live.camera =
                        orbit::orbit(&self.live.camera, yaw.to_radians(), pitch.to_radians())
                }
                Step::Pan(dx, dy) => self.live.camera = orbit::pan(&self.live.camera, dx, dy),
                Step::Zoom(s) => self.live.camera = orbit::zoom(&self.live.camera, s),
                Step::Frame => self.act(Action::Frame),
                Step::Set(control) => self.set_control(control, line),
                Step::Env(text) => self.act(Action::OpenEnv(text)),
                Step::Open(path) => self.open(path),
                Step::Play => {
                    if !self.live.scene.motion.moves() {
                        let msg = format!("script line {line}: the scene has no motion to play");
                        self.message(msg, true);
                    }
                    self.controls.playback.playing = self.live.scene.motion.moves();
                }
                Step::Pause => self.controls.playback.playing = false,
                Step::Time(t) => {
                    let period = self
                        .live
                        .scene
                        .motion
                        .period(self.controls.playback.animation);
                    self.controls.playback.set_time(t, period);
                }
                Step::Speed(x) => self.controls.playback.speed = x,
                Step::Animation(name) => match self.live.scene.motion.find(&name) {
                    Ok(i) => self.controls.playback.animation = Some(i),
                    Err(e) => self.message(format!("script line {line}: {e}"), true),
                },
                Step::Wait(n) => {
                    if let Some(r) = self.runner.as_mut() {
                        r.wait_frames = n;
                    }
                }
                Step::WaitRefined => {
                    self.apply_controls();
                    if let Some(r) = self.runner.as_mut() {
                        r.waiting_refined = Some(Instant::now());
                    }
                    // At least one frame: the steps before may change the view only there.
                    return;
                }
                Step::Panel(p) => match p {
                    PanelStep::Open => self.panel.open = true,
                    PanelStep::Closed => self.panel.open = false,
                    PanelStep::Width(w) => {
                        self.panel.open = true;
                        self.panel.width = w;
                        self.panel_set = Some(w);
                    }
                },
                Step::Record(request) => {
                    self.start_recording(request);
                    if let Some(r) = self.runner.as_mut() {
                        r.waiting_record = true;
                    }
                    return;
                }
                Step::WaitRebuild => {
                    // The requests of the steps before are made now, so that the wait sees them.
                    self.apply_controls();
                    if let Some(r) = self.runner.as_mut() {
                        r.waiting_rebuild = Some(Instant::now());
                    }
                }
                Step::Screenshot(p) => {
                    self.pending_screenshot = Some(p);
                    return;
                }
                Step::Capture(p) => {
                    self.pending_capture = Some(p);
                    return;
                }
                Step::Report(p) => self.write_report(&p),
                Step::Undo => self.act(Action::Undo),
                Step::SaveScene(p) => self.save_scene(&p),
                Step::Quit => {
                    event_loop.exit();
                    return;
                }
            }
        }
    }

    fn set_control(&mut self, control: Control, line: usize) {
        let is_material = control.mesh().is_some();
        let c = &mut self.controls;
        let meshes = c.materials.len();
        let mesh_ok = |i: usize| i < meshes;
        match control {
            Control::Exposure(x) => c.exposure = x,
            Control::ToneMap(t) => c.tonemap = t,
            Control::EnvRotate(d) => c.env_rotate = d,
            Control::EnvScale(x) => c.env_scale = x,
            Control::Shadows(m) => c.shadows = m,
            Control::Lights(n) => c.lights = n,
            Control::Split(s) => c.split = s,
            Control::ShadowMap(s) => c.shadow_map = s,
            Control::Background(b) => c.background = b,
            Control::FrameTarget(ms) => c.frame_target_ms = ms,
            Control::Kd(i, v) if mesh_ok(i) => phong_mut(&mut c.materials[i]).kd = v,
            Control::Ks(i, v) if mesh_ok(i) => phong_mut(&mut c.materials[i]).ks = v,
            Control::Gloss(i, g) if mesh_ok(i) => phong_mut(&mut c.materials[i]).gloss = g,
            Control::BaseColor(i, v) if mesh_ok(i) => pbr_mut(&mut c.materials[i]).base_color = v,
            Control::Metallic(i, x) if mesh_ok(i) => pbr_mut(&mut c.materials[i]).metallic = x,
            Control::Roughness(i, x) if mesh_ok(i) => pbr_mut(&mut c.materials[i]).roughness = x,
            Control::SheenColor(i, v) if mesh_ok(i) => pbr_mut(&mut c.materials[i]).sheen_color = v,
            Control::SheenRoughness(i, x) if mesh_ok(i) => {
                pbr_mut(&mut c.materials[i]).sheen_roughness = x
            }
            Control::Emissive(i, v) if mesh_ok(i) => pbr_mut(&mut c.materials[i]).emissive = v,
            Control::SequenceFps(f) => match c.playback.sequence_fps.as_mut() {
                Some(fps) => *fps = f,
                None => {
                    let msg = format!("script line {line}: the scene has no mesh sequence");
                    self.message(msg, true);
                }
            },
            other => {
                let i = other.mesh().unwrap_or(meshes);
                let msg = format!("script line {line}: no mesh {i} (the scene has {meshes})");
                self.message(msg, true);
                return;
            }
        }
        if is_material {
            // Applied now: a script's steps may run several to a frame, and each is a
            // change of its own.
            self.material_change = Some(MaterialChange::Script);
            self.apply_materials();
        }
    }

    /// The settings the view is drawn with, as a scene file's `[render]` and `[shadows]`
    /// say them.
    fn shown_settings(&self) -> RenderSettings {
        let (spec, o) = (&self.live.spec, &self.live.options);
        RenderSettings {
            lights: spec.lights,
            split: spec.split,
            filter: spec.filter,
            shadows: o.shadows,
            mode: o.mode,
            pems_per_pass: o.pems_per_pass,
            background: o.background,
            msaa: o.msaa,
            exposure: self.controls.exposure,
            tonemap: self.controls.tonemap,
            sanitize: spec.env_options.sanitize,
        }
    }

    /// Writes the scene file of the view ([`pemlight_core::scene::save`]).
    fn save_scene(&mut self, path: &Path) {
        let settings = self.shown_settings();
        let shown = Shown {
            scene: &self.live.scene,
            materials: &self.live.materials,
            camera: &self.live.camera,
            env: &self.live.spec.env,
            env_rotate_deg: self.live.spec.env_options.rotate_deg + self.controls.env_rotate,
            env_scale: self.live.spec.env_options.scale,
            settings: &settings,
        };
        let saved = save::describe(&shown).and_then(|d| save::save_scene(path, &d));
        match saved {
            Ok(()) => self.message(
                format!(
                    "saved the scene as {0}: `pemlight render --scene {0}` draws this view",
                    path.display()
                ),
                false,
            ),
            Err(e) => self.message(format!("cannot save the scene: {e}"), true),
        }
    }

    fn write_report(&mut self, path: &Path) {
        let records: Vec<&RebuildRecord> = self.rebuilder.records.iter().collect();
        let frames = self.history.len().max(1) as f64;
        let mut passes: Vec<(String, f64)> = Vec::new();
        for f in &self.history {
            for p in &f.passes {
                match passes.iter_mut().find(|(n, _)| *n == p.name) {
                    Some((_, ms)) => *ms += p.ms,
                    None => passes.push((p.name.clone(), p.ms)),
                }
            }
        }
        let mean_frame_ms = self.history.iter().map(|f| f.wall_ms).sum::<f64>() / frames;
        let report = serde_json::json!({
            "frames": self.frames,
            "width": self.live.camera.width,
            "height": self.live.camera.height,
            "adapter": self.ctx.info.name,
            "lights": self.live.spec.lights,
            "environment": self.live.spec.env.to_string(),
            "rebuilds": records,
            "errors": self.script_errors,
            "messages": self.messages.iter().map(|m| m.text.clone()).collect::<Vec<_>>(),
            "playback": {
                "moves": self.live.scene.motion.moves(),
                "playing": self.controls.playback.playing,
                "time_s": self.controls.playback.time,
                "speed": self.controls.playback.speed,
                "animation": self
                    .controls
                    .playback
                    .animation
                    .and_then(|a| self.live.scene.animations().get(a))
                    .map(|a| a.name.clone()),
                "sequence_fps": self.controls.playback.sequence_fps,
                "poses": self.poses,
            },
            "history_frames": self.history.len(),
            "mean_frame_ms": mean_frame_ms,
            // Each frame of the history, oldest first: a mean over part of it (the frames
            // after a warm-up) can be taken from these.
            "frame_wall_ms": self.history.iter().map(|f| f.wall_ms).collect::<Vec<_>>(),
            "window": {
                "width": self.window_size().0,
                "height": self.window_size().1,
            },
            "view": self.view,
            "overlay": self.overlay,
            "panel": {
                "open": self.panel.open,
                "width": self.panel.width,
                "shown": self.panel.open && !self.too_small,
                "too_small": self.too_small,
            },
            "frame_target_ms": self.adaptive.target_ms,
            "quality": self.adaptive.shown().map(|p| serde_json::json!({
                "scale": p.scale,
                "shadows": shadow_name(p.shadows),
                "single_sample": p.single_sample,
                "full": p.is_full(),
            })),
            "refined": self.refined(),
            // Every presented frame, oldest first (at most FRAME_LOG): when it was presented,
            // whether the 3D frame was drawn anew, at which scale, with which shadows.
            "presented": self.presented,
            "mean_pass_ms": passes
                .iter()
                .map(|(n, ms)| (n.clone(), serde_json::Value::from(ms / frames)))
                .collect::<serde_json::Map<_, _>>(),
        });
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        if let Err(e) = std::fs::write(path, text) {
            self.message(
                format!("cannot write the report {}: {e}", path.display()),
                true,
            );
        }
    }

    /// One frame: rebuilds, script, panel, controls, the layout, the renderer's passes (at
    /// the scale the frame-time target allows, [`crate::adaptive`]), the tone map into the
    /// view, the panel, present.
    fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        let start = Instant::now();
        self.last_redraw = start;
        if self.device_reports(event_loop) {
            return;
        }
        if let Some(result) = self.rebuilder.poll(self.frames) {
            self.install(result);
        }
        self.run_script(event_loop);
        // A recording shows its frame's environment rotation and time.
        let record_state = self.recording.as_ref().map(|r| r.state());
        if let Some(state) = &record_state {
            self.controls.env_rotate = state.env_rotate;
            self.controls.playback.time = state.time;
            self.controls.playback.playing = false;
        }
        self.apply_controls();
        let Some(mut gpu) = self.gpu.take() else {
            return;
        };

        // The panel, beside the view when the window holds both.
        let window = (gpu.config.width, gpu.config.height);
        let ppp = self.egui_ctx.pixels_per_point();
        let fits = layout::panel_fits(window, ppp);
        if !fits && !self.too_small && self.panel.open {
            self.warn(format!(
                "the window ({}x{}) is too small for the panel beside the view: the panel is \
                 hidden (widen the window to at least {} pixels and press P)",
                window.0,
                window.1,
                layout::MIN_VIEW_WIDTH as f32 + layout::MIN_PANEL_WIDTH * ppp
            ));
        }
        self.too_small = !fits;
        let raw = gpu.egui_state.take_egui_input(&gpu.window);
        let quality = self.quality_line();
        let info = PanelInfo {
            adapter: &self.ctx.info.name,
            messages: &self.messages,
            progress: self.rebuilder.progress(),
            history: &self.history,
            mesh_names: self
                .live
                .scene
                .meshes
                .iter()
                .map(|m| m.name.as_str())
                .collect(),
            triangles: self.live.renderer.triangles(),
            size: (self.live.camera.width, self.live.camera.height),
            moves: self.live.scene.motion.moves(),
            animations: self
                .live
                .scene
                .animations()
                .iter()
                .map(|a| (a.name.as_str(), a.duration))
                .collect(),
            period: self
                .live
                .scene
                .motion
                .period(self.controls.playback.animation),
            quality,
            recording: self
                .recording
                .as_ref()
                .map(|r| (r.next, r.frames, r.request.path.display().to_string())),
        };
        let controls = &mut self.controls;
        let panel_state = &mut self.panel;
        let max_width = fits.then(|| layout::max_panel_width(window.0, ppp));
        let set_width = self.panel_set.take();
        let mut shown = panel::PanelOutput::default();
        let output = self.egui_ctx.run_ui(raw, |ui| {
            shown = panel::show(ui, controls, &info, panel_state, max_width, set_width);
        });
        let ppp = output.pixels_per_point;
        self.overlay = shown.overlay.map(|r| Rect {
            x: (r.left() * ppp).max(0.0) as u32,
            y: (r.top() * ppp).max(0.0) as u32,
            width: (r.width() * ppp).ceil() as u32,
            height: (r.height() * ppp).ceil() as u32,
        });
        for a in shown.actions {
            self.act(a);
        }
        self.apply_controls();
        // After the panel, whose slider and buttons may have changed the animation's time.
        self.animate();

        // The view: the window left of the panel; the camera follows its size.
        let view = layout::view_rect(window, shown.left, ppp);
        if view != self.view {
            let now = (self.live.camera.width, self.live.camera.height);
            let to = (view.width, view.height);
            if now != to {
                self.live.camera = layout::refit(&self.live.camera, now, to);
                self.view_gen += 1;
            }
            self.view = view;
        }

        // The frame: drawn anew when something changed, at the scale the frame-time target
        // allows, or refined towards full quality; a screenshot or a recording's frame is
        // always drawn at full quality.
        let shot = self.pending_screenshot.take();
        let recording = record_state.is_some();
        let user_camera = match &record_state {
            Some(s) => s.camera,
            None => self.live.camera,
        };
        let key = DrawKey {
            camera: camera_in_env_frame(&user_camera, self.live.uploaded_rotation),
            view_gen: self.view_gen,
            mesh_gen: self.mesh_gen,
        };
        let held =
            self.mouse.orbiting || self.mouse.panning || self.egui_ctx.egui_is_using_pointer();
        let activity = match self.drawn {
            None => Activity::Meshes,
            Some(d) if d.mesh_gen != key.mesh_gen => Activity::Meshes,
            Some(d) if d != key => Activity::View,
            Some(_) if held => Activity::Held,
            Some(_) => Activity::Still,
        };
        let full_size = (user_camera.width, user_camera.height);
        let plan = if shot.is_some() || recording {
            // The controller still learns whether the meshes moved (its maps go stale).
            self.adaptive.plan(activity, full_size);
            Some(Plan::FULL)
        } else {
            self.adaptive.plan(activity, full_size)
        };
        let mut drawn_plan = None;
        let mut passes = Vec::new();
        if let Some(plan) = plan {
            let size = scaled_size(full_size, plan.scale);
            if self.resize_renderer(&mut gpu, size.0, size.1) {
                let camera = Camera {
                    width: size.0,
                    height: size.1,
                    ..key.camera
                };
                let copy = shot.is_some() || recording;
                let renderer = &mut self.live.renderer;
                let frame: Result<pemlight_gpu::render::FrameOptions, String> = (|| {
                    renderer.set_camera(camera).map_err(|e| e.to_string())?;
                    let done = renderer
                        .prepare_with(&self.ctx, plan.frame())
                        .map_err(|e| e.to_string())?;
                    let encoded = renderer
                        .encode(&self.ctx, None)
                        .map_err(|e| e.to_string())?;
                    passes = renderer
                        .submit(&self.ctx, encoded, copy)
                        .map_err(|e| e.to_string())?;
                    Ok(done)
                })(
                );
                match frame {
                    Err(e) => self.message(format!("cannot render the frame: {e}"), true),
                    Ok(done) => {
                        // Without shadow maps (`--shadows none`) every frame is `Off`: the
                        // plan's choice is what it would have done.
                        let shadows = match self.live.renderer.shadow_maps() {
                            Some(_) => done.shadows,
                            None => plan.shadows,
                        };
                        drawn_plan = Some(Plan {
                            scale: plan.scale,
                            shadows,
                            // A single-sample renderer's frames are single-sample anyway.
                            single_sample: plan.single_sample
                                && self.live.renderer.options().msaa > 1,
                        });
                        self.drawn = Some(key);
                        if let Some(path) = &shot {
                            self.save_screenshot(path);
                        }
                        if recording {
                            match self.live.renderer.read_back(&self.ctx) {
                                Ok(image) => self.record_frame(&image),
                                Err(e) => {
                                    self.recording = None;
                                    self.message(format!("cannot record: {e}"), true);
                                }
                            }
                        }
                    }
                }
            }
        }

        // Present: tone map into the view, panel, optional capture.
        let surface_texture = match gpu.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => Some(t),
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                gpu.surface.configure(&self.ctx.device, &gpu.config);
                None
            }
            _ => None,
        };
        let mut full_output = output;
        let texture_sets = std::mem::take(&mut full_output.textures_delta.set);
        let texture_frees = std::mem::take(&mut full_output.textures_delta.free);
        gpu.egui_state
            .handle_platform_output(&gpu.window, full_output.platform_output);
        let jobs = self
            .egui_ctx
            .tessellate(full_output.shapes, full_output.pixels_per_point);
        for (id, deltas) in &texture_sets {
            for delta in deltas {
                gpu.egui_renderer
                    .update_texture(&self.ctx.device, &self.ctx.queue, *id, delta);
            }
        }
        let shown_size = (
            self.live.renderer.camera().width,
            self.live.renderer.camera().height,
        );
        if let Some(texture) = surface_texture {
            let view = texture.texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some("swapchain view"),
                ..Default::default()
            });
            let screen = egui_wgpu::ScreenDescriptor {
                size_in_pixels: [gpu.config.width, gpu.config.height],
                pixels_per_point: full_output.pixels_per_point,
            };
            let mut encoder =
                self.ctx
                    .device
                    .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                        label: Some("present encoder"),
                    });
            let region = ToneMapRegion {
                x: self.view.x,
                y: self.view.y,
                width: self.view.width,
                height: self.view.height,
                source: shown_size,
            };
            gpu.tonemap.encode_region(
                &self.ctx.queue,
                &mut encoder,
                &gpu.tonemap_group,
                &view,
                &region,
                self.controls.tonemap,
                self.controls.exposure,
            );
            let extra = gpu.egui_renderer.update_buffers(
                &self.ctx.device,
                &self.ctx.queue,
                &mut encoder,
                &jobs,
                &screen,
            );
            {
                let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("panel pass"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                let mut pass = pass.forget_lifetime();
                gpu.egui_renderer.render(&mut pass, &jobs, &screen);
            }
            let capture = self.pending_capture.take();
            let capture_copy = capture
                .as_ref()
                .map(|_| encode_capture(&self.ctx, &mut encoder, &texture.texture));
            self.ctx
                .queue
                .submit(extra.into_iter().chain(std::iter::once(encoder.finish())));
            if let (Some(path), Some(copy)) = (capture, capture_copy) {
                let saved = copy.and_then(|(buffer, rows)| {
                    save_capture(&self.ctx, &buffer, &rows, &texture.texture, &path)
                });
                if let Err(e) = saved {
                    self.message(format!("cannot capture the window: {e}"), true);
                }
            }
            gpu.window.pre_present_notify();
            self.ctx.queue.present(texture);
            self.frames += 1;
        }
        for id in &texture_frees {
            gpu.egui_renderer.free_texture(id);
        }
        let wall_ms = start.elapsed().as_secs_f64() * 1e3;
        let pass_ms: Vec<(String, f64)> = passes.iter().map(|p| (p.name.clone(), p.ms)).collect();
        if let Some(plan) = drawn_plan {
            let pixels = shown_size.0 as u64 * shown_size.1 as u64;
            let rendered =
                plan.shadows == ShadowUpdate::Render && self.live.renderer.shadow_maps().is_some();
            self.adaptive
                .observe(plan, &FrameCost::of(pixels, &passes, wall_ms, rendered));
            if self.history.len() == HISTORY_FRAMES {
                self.history.pop_front();
            }
            self.history.push_back(FrameTimes { passes, wall_ms });
        }
        if self.presented.len() == FRAME_LOG {
            self.presented.pop_front();
        }
        let on_screen = self.adaptive.shown().unwrap_or(Plan::FULL);
        self.presented.push_back(Presented {
            t_ms: self.opened.elapsed().as_secs_f64() * 1e3,
            drawn: drawn_plan.is_some(),
            scale: on_screen.scale,
            shadows: shadow_name(on_screen.shadows),
            single_sample: on_screen.single_sample,
            width: shown_size.0,
            height: shown_size.1,
            wall_ms,
            pass_ms,
        });
        self.gpu = Some(gpu);
    }

    /// The panel's line on the frame on screen: its scale and size, shadows, and time.
    fn quality_line(&self) -> String {
        let Some(p) = self.adaptive.shown() else {
            return "no frame drawn yet".into();
        };
        let r = self.live.renderer.camera();
        let ms = self.history.back().map_or(0.0, |f| f.wall_ms);
        let target = self.adaptive.target_ms;
        let state = if p.is_full() {
            "full quality".to_string()
        } else if p.single_sample && p.scale >= 1.0 {
            "preview, one sample a pixel".to_string()
        } else {
            let shadows = match p.shadows {
                ShadowUpdate::Render => "shadows drawn",
                ShadowUpdate::Reuse => "shadows of the last full frame",
                ShadowUpdate::Off => "no shadows",
            };
            format!("preview at {:.0} %, {shadows}", 100.0 * p.scale)
        };
        let target = if target > 0.0 {
            format!("target {target:.0} ms")
        } else {
            "no target: always full quality".into()
        };
        format!(
            "{state} ({}x{}); last frame {ms:.0} ms, {target}",
            r.width, r.height
        )
    }

    /// Turns the device's reports into messages; `true` when the device is lost (the run
    /// ends with [`ViewerError::DeviceLost`]; a recording's partial file is removed).
    fn device_reports(&mut self, event_loop: &ActiveEventLoop) -> bool {
        let (errors, lost) = match self.device.lock() {
            Ok(mut d) => (std::mem::take(&mut d.errors), d.lost.clone()),
            Err(_) => (Vec::new(), None),
        };
        for e in errors {
            self.message(format!("GPU error: {e}"), true);
        }
        if let Some(why) = lost {
            self.recording = None;
            eprintln!("pemlight view: the GPU device was lost ({why})");
            self.fatal = Some(ViewerError::DeviceLost(why));
            event_loop.exit();
            return true;
        }
        false
    }

    fn save_screenshot(&mut self, path: &Path) {
        let (png, exr) = (path.with_extension("png"), path.with_extension("exr"));
        let result = self
            .live
            .renderer
            .read_back(&self.ctx)
            .map_err(|e| e.to_string())
            .and_then(|image| {
                write_image_pair(
                    &png,
                    &exr,
                    &image,
                    self.controls.tonemap,
                    self.controls.exposure,
                )
                .map_err(|e| e.to_string())
            });
        match result {
            Ok(()) => self.message(
                format!("saved {} and {}", png.display(), exr.display()),
                false,
            ),
            Err(e) => self.message(
                format!("cannot save the screenshot {}: {e}", png.display()),
                true,
            ),
        }
    }
}

/// Builds the single-sample pipelines of the previews and draws one tiny preview frame, so
/// that the driver has compiled what the first drag needs (on lavapipe the pipelines take
/// about 0.4 s and the first draw with them another 0.2 s, which the first preview frame
/// would otherwise wait for). The renderer is left at its size and camera.
fn warm_up_previews(
    ctx: &GpuContext,
    renderer: &mut Renderer,
) -> Result<(), pemlight_gpu::render::RenderError> {
    renderer.build_single_sample(ctx)?;
    let camera = *renderer.camera();
    let side = crate::adaptive::MIN_SIDE;
    renderer.resize(ctx, side, side)?;
    renderer.set_camera(Camera {
        width: side,
        height: side,
        ..camera
    })?;
    let frame = pemlight_gpu::render::FrameOptions {
        shadows: ShadowUpdate::Off,
        single_sample: true,
    };
    renderer.prepare_with(ctx, frame)?;
    let encoded = renderer.encode(ctx, None)?;
    renderer.submit(ctx, encoded, false)?;
    renderer.resize(ctx, camera.width, camera.height)?;
    renderer.set_camera(camera)
}

/// What keeps `path` from being an environment file, checked before a rebuild starts (the
/// rebuild's own load reports a corrupt file).
fn env_file_problem(path: &Path) -> Option<String> {
    if path.is_dir() {
        // A folder of six faces is a valid environment.
        return None;
    }
    if !path.is_file() {
        return Some(format!("{}: no such environment file", path.display()));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("hdr" | "exr") => None,
        _ => Some(format!(
            "{}: an environment is an equirectangular .hdr or .exr file",
            path.display()
        )),
    }
}

/// The serde name of a unit enum value (`regions`, `global`), as flags spell it.
fn serde_name<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Encodes the copy of the presented texture into a new buffer; `Err` says why it cannot be
/// copied.
fn encode_capture(
    ctx: &GpuContext,
    encoder: &mut wgpu::CommandEncoder,
    texture: &wgpu::Texture,
) -> Result<(wgpu::Buffer, TexelRows), String> {
    if !texture.usage().contains(wgpu::TextureUsages::COPY_SRC) {
        return Err("its surface cannot be copied".into());
    }
    let region = TextureRegion::level(texture, 0);
    let rows = region.rows(texture).map_err(|e| e.to_string())?;
    let buffer =
        readback_buffer(ctx, "window capture", rows.padded_bytes()).map_err(|e| e.to_string())?;
    encode_read(encoder, texture, &region, &rows, &buffer);
    Ok((buffer, rows))
}

/// Writes the captured presented image (8-bit RGBA or BGRA, already display-encoded) as a PNG.
fn save_capture(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    rows: &TexelRows,
    texture: &wgpu::Texture,
    path: &Path,
) -> Result<(), String> {
    let size = texture.size();
    let bgra = matches!(
        texture.format(),
        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
    );
    let rgba = matches!(
        texture.format(),
        wgpu::TextureFormat::Rgba8Unorm | wgpu::TextureFormat::Rgba8UnormSrgb
    );
    if !bgra && !rgba {
        return Err(format!(
            "the surface format {:?} is not 8-bit RGBA",
            texture.format()
        ));
    }
    ctx.wait().map_err(|e| e.to_string())?;
    let bytes =
        map_read(ctx, buffer, rows.padded_bytes(), "window capture").map_err(|e| e.to_string())?;
    let rgb: Vec<u8> = rows
        .unpad(&bytes)
        .chunks_exact(4)
        .flat_map(|p| {
            if bgra {
                [p[2], p[1], p[0]]
            } else {
                [p[0], p[1], p[2]]
            }
        })
        .collect();
    write_png_rgb8(path, size.width, size.height, &rgb).map_err(|e| e.to_string())
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gpu.is_some() {
            return;
        }
        match self.create_gpu(event_loop) {
            Ok(gpu) => {
                gpu.window.request_redraw();
                self.gpu = Some(gpu);
            }
            Err(e) => {
                self.fatal = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let consumed = match self.gpu.as_mut() {
            Some(gpu) => gpu.egui_state.on_window_event(&gpu.window, &event).consumed,
            None => return,
        };
        let over_panel = self.egui_ctx.egui_wants_pointer_input() || consumed;
        if !matches!(event, WindowEvent::RedrawRequested) {
            // Input wakes an idle window (`about_to_wait`).
            if let Some(gpu) = &self.gpu {
                gpu.window.request_redraw();
            }
        }
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) if size.width > 0 && size.height > 0 => {
                // The view (and with it the frame and the camera) follows at the next frame
                // (`redraw`: the window left of the panel).
                if let Some(gpu) = &mut self.gpu {
                    gpu.config.width = size.width;
                    gpu.config.height = size.height;
                    gpu.surface.configure(&self.ctx.device, &gpu.config);
                }
            }
            WindowEvent::RedrawRequested => self.redraw(event_loop),
            WindowEvent::DroppedFile(path) => self.open(path),
            WindowEvent::ModifiersChanged(m) => self.modifiers = m.state(),
            WindowEvent::KeyboardInput { event, .. } => {
                if event.state != ElementState::Pressed || self.egui_ctx.egui_wants_keyboard_input()
                {
                    return;
                }
                match &event.logical_key {
                    Key::Character(c) if c.eq_ignore_ascii_case("f") => self.act(Action::Frame),
                    Key::Character(c) if c.eq_ignore_ascii_case("s") => {
                        self.act(Action::Screenshot)
                    }
                    Key::Named(NamedKey::F12) => self.act(Action::Screenshot),
                    Key::Character(c) if c.eq_ignore_ascii_case("p") => {
                        self.act(Action::TogglePanel)
                    }
                    Key::Character(c)
                        if c.eq_ignore_ascii_case("z") && self.modifiers.control_key() =>
                    {
                        self.act(Action::Undo)
                    }
                    _ => {}
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                if down && over_panel {
                    return;
                }
                match button {
                    MouseButton::Left => self.mouse.orbiting = down,
                    MouseButton::Right | MouseButton::Middle => self.mouse.panning = down,
                    _ => {}
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let p = (position.x, position.y);
                if let Some((x0, y0)) = self.mouse.position {
                    let (dx, dy) = ((p.0 - x0) as f32, (p.1 - y0) as f32);
                    let cam = &mut self.live.camera;
                    if self.mouse.orbiting {
                        *cam = orbit::orbit(
                            cam,
                            -dx * orbit::ORBIT_RADIANS_PER_PIXEL,
                            dy * orbit::ORBIT_RADIANS_PER_PIXEL,
                        );
                    } else if self.mouse.panning {
                        *cam = orbit::pan(cam, dx, dy);
                    }
                }
                self.mouse.position = Some(p);
            }
            WindowEvent::MouseWheel { delta, .. } => {
                if over_panel {
                    return;
                }
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 50.0,
                };
                self.live.camera = orbit::zoom(&self.live.camera, steps);
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let Some(gpu) = &self.gpu else {
            return;
        };
        // Busy: draw the next frame at once. Idle (full quality on screen, nothing playing,
        // rebuilding or recording, no script): draw the panel now and then, and at input.
        let busy = self.scripted
            || self.recording.is_some()
            || self.rebuilder.busy()
            || self.controls.playback.playing
            || !self.refined();
        if busy {
            event_loop.set_control_flow(ControlFlow::Poll);
            gpu.window.request_redraw();
        } else {
            let next = self.last_redraw + IDLE_REDRAW;
            if Instant::now() >= next {
                gpu.window.request_redraw();
            }
            event_loop.set_control_flow(ControlFlow::WaitUntil(next.max(Instant::now())));
        }
    }
}

/// The Phong parameters of `m`, which a Phong control turns it into (a glTF material becomes
/// Phong's matte default first).
/// The glTF material of `m`, made from the paper's as a scene file's `model = "gltf"`
/// makes it (its diffuse colour as a dielectric's base colour, its lobe's roughness).
fn pbr_mut(m: &mut pemlight_core::scene::Material) -> &mut pemlight_core::scene::Pbr {
    use pemlight_core::scene::{Material, Pbr};
    if let Material::Phong(q) = *m {
        *m = Material::Pbr(Pbr::from_phong(&q));
    }
    match m {
        Material::Pbr(p) => p,
        Material::Phong(_) => unreachable!("made glTF above"),
    }
}

fn phong_mut(m: &mut pemlight_core::scene::Material) -> &mut pemlight_core::scene::Phong {
    use pemlight_core::scene::Material;
    if !matches!(m, Material::Phong(_)) {
        *m = Material::default();
    }
    match m {
        Material::Phong(p) => p,
        Material::Pbr(_) => unreachable!("made Phong above"),
    }
}
