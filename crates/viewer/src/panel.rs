//! The control panel (egui): a file to open, the animation (only for a scene that moves),
//! display, environment, lights and shadows, materials, the frame-time graph by pass, and
//! messages (errors in red).

use crate::playback::{Playback, MAX_SPEED, PANEL_FPS_RANGE};
use crate::rebuild::LightingSpec;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{EnvSource, Material, RenderSettings};
use pemlight_core::tonemap::ToneMapper;
use pemlight_gpu::render::{PassTime, RendererOptions};
use std::collections::VecDeque;

/// Shadow-map sizes the panel offers.
pub const SHADOW_MAP_SIZES: [u32; 5] = [128, 256, 512, 1024, 2048];

/// Most lights the panel's slider reaches (the renderer accepts more from flags).
pub const MAX_PANEL_LIGHTS: usize = 1024;

/// The panel's controls (what the user wants; the viewer applies them).
#[derive(Clone, Debug, PartialEq)]
pub struct Controls {
    /// Exposure, stops.
    pub exposure: f32,
    /// Tone-mapping curve.
    pub tonemap: ToneMapper,
    /// Extra environment rotation, degrees.
    pub env_rotate: f32,
    /// Environment radiance scale.
    pub env_scale: f32,
    /// The environment.
    pub env: EnvSource,
    /// The text of the environment field.
    pub env_path: String,
    /// Shadow mode.
    pub shadows: ShadowMode,
    /// N.
    pub lights: usize,
    /// Median-cut scheme.
    pub split: SplitMode,
    /// Shadow-map size.
    pub shadow_map: u32,
    /// Background.
    pub background: bool,
    /// One material per mesh.
    pub materials: Vec<Material>,
    /// The animation's playback.
    pub playback: Playback,
    /// The text of the "open a file" field.
    pub open_path: String,
}

impl Controls {
    /// The controls of what is drawn.
    pub fn new(
        settings: &RenderSettings,
        spec: &LightingSpec,
        options: &RendererOptions,
        materials: &[Material],
    ) -> Controls {
        let mut c = Controls {
            exposure: settings.exposure,
            tonemap: settings.tonemap,
            env_rotate: 0.0,
            env_scale: spec.env_options.scale,
            env: spec.env.clone(),
            env_path: match &spec.env {
                EnvSource::File(p) => p.display().to_string(),
                _ => "default".into(),
            },
            shadows: options.shadows.mode,
            lights: spec.lights,
            split: spec.split,
            shadow_map: options.shadows.map_size,
            background: options.background,
            materials: materials.to_vec(),
            playback: Playback::new(&Default::default(), false),
            open_path: String::new(),
        };
        c.reset_rebuilt(spec, options);
        c
    }

    /// Sets the controls that rebuild to what is built.
    pub fn reset_rebuilt(&mut self, spec: &LightingSpec, options: &RendererOptions) {
        self.env_scale = spec.env_options.scale;
        self.env = spec.env.clone();
        self.shadows = options.shadows.mode;
        self.lights = spec.lights;
        self.split = spec.split;
        self.shadow_map = options.shadows.map_size;
        self.background = options.background;
    }
}

/// What a button asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Load the environment named by the text (a path or `default`).
    OpenEnv(String),
    /// Open the file named by the text as a dropped file (environment, mesh, sequence or
    /// scene).
    Open(String),
    /// Frame the scene.
    Frame,
    /// Save a screenshot.
    Screenshot,
}

/// A line of the message area.
#[derive(Clone, Debug)]
pub struct Message {
    /// The text.
    pub text: String,
    /// Shown in red.
    pub error: bool,
}

/// The times of one frame.
#[derive(Clone, Debug)]
pub struct FrameTimes {
    /// The renderer's passes.
    pub passes: Vec<PassTime>,
    /// CPU wall time of the whole frame (panel, passes, tone map, present), ms.
    pub wall_ms: f64,
}

/// What the panel shows besides the controls.
pub struct PanelInfo<'a> {
    /// Adapter name.
    pub adapter: &'a str,
    /// Messages, oldest first.
    pub messages: &'a [Message],
    /// The rebuild running and its seconds so far.
    pub progress: Option<(&'a str, f64)>,
    /// Recent frames.
    pub history: &'a VecDeque<FrameTimes>,
    /// The meshes' names.
    pub mesh_names: Vec<&'a str>,
    /// Triangles drawn.
    pub triangles: usize,
    /// Frame size.
    pub size: (u32, u32),
    /// Whether the scene moves (the animation controls are shown only then).
    pub moves: bool,
    /// The scene's glTF animations: name and duration, seconds.
    pub animations: Vec<(&'a str, f32)>,
    /// The length of the time slider, seconds (the motion's period), if any.
    pub period: Option<f32>,
}

/// The animation controls: play / pause, the time, the speed, the animation and the
/// sequences' rate.
fn animation_controls(ui: &mut egui::Ui, p: &mut Playback, info: &PanelInfo<'_>) {
    ui.horizontal(|ui| {
        // Words, not symbols: egui's default fonts have no glyphs for ▶ and ⏸.
        let label = if p.playing { "pause" } else { "play" };
        if ui.button(label).clicked() {
            p.playing = !p.playing;
        }
        ui.label(format!("{:.3} s", p.time));
    });
    if let Some(period) = info.period {
        ui.add(egui::Slider::new(&mut p.time, 0.0..=period).text("time (s)"));
    }
    ui.add(egui::Slider::new(&mut p.speed, -MAX_SPEED..=MAX_SPEED).text("speed (×)"));
    if !info.animations.is_empty() {
        let name = |a: Option<usize>| match a.and_then(|i| info.animations.get(i)) {
            Some((n, d)) => format!("{n} ({d:.2} s)"),
            None => "none (rest pose)".to_string(),
        };
        egui::ComboBox::from_label("animation")
            .selected_text(name(p.animation))
            .show_ui(ui, |ui| {
                for i in 0..info.animations.len() {
                    ui.selectable_value(&mut p.animation, Some(i), name(Some(i)));
                }
                ui.selectable_value(&mut p.animation, None, name(None));
            });
    }
    if let Some(fps) = p.sequence_fps.as_mut() {
        ui.add(
            egui::Slider::new(fps, PANEL_FPS_RANGE.0..=PANEL_FPS_RANGE.1)
                .logarithmic(true)
                .text("sequence fps"),
        );
    }
}

/// Colour of pass category `name` in the graph.
fn pass_colour(name: &str) -> egui::Color32 {
    match name {
        "shadow render" => egui::Color32::from_rgb(230, 120, 50),
        "shadow blur" => egui::Color32::from_rgb(230, 200, 60),
        "depth pre-pass" => egui::Color32::from_rgb(90, 160, 230),
        "shading" => egui::Color32::from_rgb(110, 200, 110),
        _ => egui::Color32::from_rgb(170, 170, 170),
    }
}

fn frame_graph(ui: &mut egui::Ui, history: &VecDeque<FrameTimes>) {
    let height = 80.0;
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(ui.available_width(), height),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_gray(25));
    let max_ms = history.iter().map(|f| f.wall_ms).fold(1.0f64, f64::max);
    let n = crate::app::HISTORY_FRAMES as f32;
    let bar = rect.width() / n;
    for (i, f) in history.iter().enumerate() {
        let x = rect.left() + i as f32 * bar;
        let mut y = rect.bottom();
        let scale = rect.height() / max_ms as f32;
        let mut drawn = 0.0;
        for p in &f.passes {
            let h = p.ms as f32 * scale;
            painter.rect_filled(
                egui::Rect::from_min_max(egui::pos2(x, y - h), egui::pos2(x + bar, y)),
                0.0,
                pass_colour(&p.name),
            );
            y -= h;
            drawn += p.ms;
        }
        // The rest of the frame (panel, tone map, present, waits).
        let rest = (f.wall_ms - drawn).max(0.0) as f32 * scale;
        painter.rect_filled(
            egui::Rect::from_min_max(egui::pos2(x, y - rest), egui::pos2(x + bar, y)),
            0.0,
            egui::Color32::from_gray(90),
        );
    }
    ui.label(format!("graph top: {max_ms:.1} ms"));
    // Legend: the mean of each pass over the graph's frames.
    let count = history.len().max(1) as f64;
    let mut names: Vec<(String, f64)> = Vec::new();
    for f in history {
        for p in &f.passes {
            match names.iter_mut().find(|(n, _)| *n == p.name) {
                Some((_, ms)) => *ms += p.ms,
                None => names.push((p.name.clone(), p.ms)),
            }
        }
    }
    for (name, ms) in names {
        ui.colored_label(
            pass_colour(&name),
            format!("■ {name}: {:.2} ms", ms / count),
        );
    }
    let wall = history.iter().map(|f| f.wall_ms).sum::<f64>() / count;
    ui.colored_label(
        egui::Color32::from_gray(150),
        format!(
            "■ whole frame: {wall:.2} ms ({:.1} fps)",
            1e3 / wall.max(1e-6)
        ),
    );
}

fn named<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Draws the panel; returns the buttons pressed.
pub fn show(ui: &mut egui::Ui, c: &mut Controls, info: &PanelInfo<'_>) -> Vec<Action> {
    let mut actions = Vec::new();
    egui::Panel::right("controls")
        .default_size(300.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("pemlight");
                ui.label(format!(
                    "{}×{}, {} triangles, {}",
                    info.size.0, info.size.1, info.triangles, info.adapter
                ));
                ui.label(
                    "drag: orbit · right drag: pan · wheel: zoom · F: frame · S/F12: screenshot",
                );
                if let Some((what, secs)) = info.progress {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.label(format!("rebuilding {what} ({secs:.1} s)"));
                    });
                }
                for m in info.messages {
                    if m.error {
                        ui.colored_label(egui::Color32::from_rgb(255, 90, 90), &m.text);
                    } else {
                        ui.label(&m.text);
                    }
                }
                ui.separator();

                ui.label("open a file: .hdr/.exr, .obj/.ply/.gltf/.glb, a sequence folder or %d pattern, .toml");
                ui.horizontal(|ui| {
                    ui.text_edit_singleline(&mut c.open_path);
                    if ui.button("open…").clicked() {
                        actions.push(Action::Open(c.open_path.clone()));
                    }
                });

                if info.moves {
                    egui::CollapsingHeader::new("Animation")
                        .default_open(true)
                        .show(ui, |ui| animation_controls(ui, &mut c.playback, info));
                }

                egui::CollapsingHeader::new("Display")
                    .default_open(true)
                    .show(ui, |ui| {
                        ui.add(
                            egui::Slider::new(&mut c.exposure, -8.0..=8.0).text("exposure (stops)"),
                        );
                        egui::ComboBox::from_label("tone map")
                            .selected_text(named(&c.tonemap))
                            .show_ui(ui, |ui| {
                                for t in
                                    [ToneMapper::PbrNeutral, ToneMapper::Aces, ToneMapper::Clamp]
                                {
                                    ui.selectable_value(&mut c.tonemap, t, named(&t));
                                }
                            });
                        ui.checkbox(&mut c.background, "background");
                        ui.horizontal(|ui| {
                            if ui.button("frame (F)").clicked() {
                                actions.push(Action::Frame);
                            }
                            if ui.button("screenshot (S)").clicked() {
                                actions.push(Action::Screenshot);
                            }
                        });
                    });

                egui::CollapsingHeader::new("Environment")
                    .default_open(true)
                    .show(ui, |ui| {
                        ui.label(format!("now: {}", c.env));
                        ui.horizontal(|ui| {
                            ui.text_edit_singleline(&mut c.env_path);
                            if ui.button("open").clicked() {
                                actions.push(Action::OpenEnv(c.env_path.clone()));
                            }
                        });
                        ui.label("or drop an .hdr / .exr (or a mesh / scene file) on the window");
                        ui.add(
                            egui::Slider::new(&mut c.env_rotate, -180.0..=180.0)
                                .text("rotation (°)"),
                        );
                        ui.add(
                            egui::Slider::new(&mut c.env_scale, 0.01..=100.0)
                                .logarithmic(true)
                                .text("radiance scale"),
                        );
                    });

                egui::CollapsingHeader::new("Lights and shadows")
                    .default_open(true)
                    .show(ui, |ui| {
                        egui::ComboBox::from_label("shadows")
                            .selected_text(named(&c.shadows))
                            .show_ui(ui, |ui| {
                                for m in [
                                    ShadowMode::Regions,
                                    ShadowMode::Paper,
                                    ShadowMode::None,
                                    ShadowMode::Ao,
                                    ShadowMode::Lights,
                                ] {
                                    ui.selectable_value(&mut c.shadows, m, named(&m));
                                }
                            });
                        ui.add(
                            egui::Slider::new(&mut c.lights, 1..=MAX_PANEL_LIGHTS)
                                .logarithmic(true)
                                .text("N lights"),
                        );
                        egui::ComboBox::from_label("split")
                            .selected_text(named(&c.split))
                            .show_ui(ui, |ui| {
                                for s in [
                                    SplitMode::Global,
                                    SplitMode::Bounded,
                                    SplitMode::Horizon,
                                    SplitMode::Paper,
                                ] {
                                    ui.selectable_value(&mut c.split, s, named(&s));
                                }
                            });
                        egui::ComboBox::from_label("shadow map")
                            .selected_text(c.shadow_map.to_string())
                            .show_ui(ui, |ui| {
                                for s in SHADOW_MAP_SIZES {
                                    ui.selectable_value(&mut c.shadow_map, s, s.to_string());
                                }
                            });
                    });

                egui::CollapsingHeader::new("Materials").show(ui, |ui| {
                    for (i, m) in c.materials.iter_mut().enumerate() {
                        let name = info.mesh_names.get(i).copied().unwrap_or("mesh");
                        ui.label(format!("{i}: {name}"));
                        let pemlight_core::scene::Material::Phong(m) = m else {
                            ui.label("glTF material");
                            continue;
                        };
                        ui.horizontal(|ui| {
                            let mut kd = m.kd.to_array();
                            ui.label("kd");
                            if ui.color_edit_button_rgb(&mut kd).changed() {
                                m.kd = glam::Vec3::from_array(kd);
                            }
                            let mut ks = m.ks.to_array();
                            ui.label("ks");
                            if ui.color_edit_button_rgb(&mut ks).changed() {
                                m.ks = glam::Vec3::from_array(ks);
                            }
                        });
                        ui.add(egui::Slider::new(&mut m.gloss, 0.0..=1.0).text("g"));
                    }
                });

                egui::CollapsingHeader::new("Frame time by pass")
                    .default_open(true)
                    .show(ui, |ui| frame_graph(ui, info.history));
            });
        });
    actions
}
