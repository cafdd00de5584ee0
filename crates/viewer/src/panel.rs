//! The control panel (egui), on the right of the window beside the 3D view
//! ([`crate::layout`]): a file to open, the animation (only for a scene that moves),
//! display, the view's frame-time target and quality ([`crate::adaptive`]), environment,
//! lights and shadows, materials (either model, with undo and "save scene"), recording ([`crate::record`]), the frame-time graph by
//! pass, and messages (errors in red). It can be resized by its edge and hidden (its "hide"
//! button, the `P` key); hidden, a "panel" button in the view's corner shows it again.

use crate::adaptive::MAX_TARGET_MS;
use crate::layout::{PanelState, MIN_PANEL_WIDTH};
use crate::playback::{Playback, MAX_SPEED, PANEL_FPS_RANGE};
use crate::rebuild::LightingSpec;
use crate::record::{RecordMotion, RecordRequest, MAX_RECORD_FPS, MAX_RECORD_S};
use crate::turntable::TurntableMode;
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
    /// The frame-time target, ms (0: every frame at full quality).
    pub frame_target_ms: f64,
    /// The recording the "record" button starts.
    pub record: RecordRequest,
    /// The text of the "save scene" field.
    pub save_path: String,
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
            frame_target_ms: crate::adaptive::DEFAULT_TARGET_MS,
            record: RecordRequest {
                path: "turntable.gif".into(),
                motion: RecordMotion::Turntable(TurntableMode::Camera),
                seconds: 4.0,
                fps: 12.0,
            },
            save_path: "scene.toml".into(),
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
    /// Start a recording.
    Record(RecordRequest),
    /// Stop the recording under way (nothing is written).
    StopRecording,
    /// Show or hide the panel.
    TogglePanel,
    /// Put the materials back as they were before the last change.
    Undo,
    /// Write the scene file of the view to the file the text names.
    SaveScene(String),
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
    /// How the frame on screen was drawn: a line for the panel.
    pub quality: String,
    /// The recording under way: frames done, frames in all, the file.
    pub recording: Option<(usize, usize, String)>,
}

/// What [`show`] drew besides the actions.
#[derive(Clone, Debug, Default)]
pub struct PanelOutput {
    /// The buttons pressed.
    pub actions: Vec<Action>,
    /// The panel's left edge, logical points (`None`: hidden).
    pub left: Option<f32>,
    /// The "panel" button over the view while the panel is hidden, logical points.
    pub overlay: Option<egui::Rect>,
}

/// Room a field leaves for the "open" button beside it, logical points.
const OPEN_BUTTON_WIDTH: f32 = 80.0;

/// A one-line text field as wide as the panel leaves it (less `beside` for a button), so
/// that a path never widens the panel over the view.
fn path_field(ui: &mut egui::Ui, text: &mut String, beside: f32) -> egui::Response {
    // The field's frame and the spacing take a few points beyond its text width.
    let width = (ui.available_width() - beside - 2.0 * ui.spacing().item_spacing.x).max(40.0);
    ui.add(egui::TextEdit::singleline(text).desired_width(width))
}

/// The panel's frame-time target and quality lines.
fn quality_controls(ui: &mut egui::Ui, c: &mut Controls, info: &PanelInfo<'_>) {
    ui.add(
        egui::Slider::new(&mut c.frame_target_ms, 0.0..=MAX_TARGET_MS)
            .logarithmic(true)
            .smallest_positive(10.0)
            .text("target (ms)"),
    )
    .on_hover_text(
        "while the view moves, draw at a reduced resolution to take about this long per \
         frame, then refine to full quality; 0: always full quality",
    );
    ui.label(&info.quality);
}

/// The recording controls.
fn record_controls(
    ui: &mut egui::Ui,
    c: &mut Controls,
    info: &PanelInfo<'_>,
    out: &mut Vec<Action>,
) {
    if let Some((done, total, path)) = &info.recording {
        ui.horizontal(|ui| {
            ui.add(
                egui::ProgressBar::new(*done as f32 / (*total).max(1) as f32)
                    .text(format!("{done}/{total} → {path}")),
            );
        });
        if ui.button("stop recording").clicked() {
            out.push(Action::StopRecording);
        }
        return;
    }
    let r = &mut c.record;
    ui.label("file (.gif, .mp4):");
    let mut text = r.path.display().to_string();
    if path_field(ui, &mut text, 0.0).changed() {
        r.path = text.into();
    }
    let names = [
        RecordMotion::Turntable(TurntableMode::Camera),
        RecordMotion::Turntable(TurntableMode::Environment),
        RecordMotion::Animation,
    ];
    egui::ComboBox::from_label("motion")
        .selected_text(r.motion.to_string())
        .show_ui(ui, |ui| {
            for m in names {
                ui.selectable_value(&mut r.motion, m, m.to_string());
            }
        });
    ui.add(
        egui::Slider::new(&mut r.seconds, 0.5..=MAX_RECORD_S)
            .logarithmic(true)
            .text("seconds"),
    );
    ui.add(egui::Slider::new(&mut r.fps, 1.0..=MAX_RECORD_FPS).text("fps"));
    if ui.button("record").clicked() {
        out.push(Action::Record(r.clone()));
    }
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
/// A linear RGB colour button (egui's picker works in linear RGB for `[f32; 3]`).
fn rgb_button(ui: &mut egui::Ui, label: &str, v: &mut glam::Vec3) {
    let mut a = v.to_array();
    ui.label(label);
    if ui.color_edit_button_rgb(&mut a).changed() {
        *v = glam::Vec3::from_array(a);
    }
}

/// Every mesh's material, of either model (the glTF factors multiply its textures), the
/// undo button and "save scene".
fn material_controls(
    ui: &mut egui::Ui,
    c: &mut Controls,
    info: &PanelInfo<'_>,
    actions: &mut Vec<Action>,
) {
    ui.horizontal(|ui| {
        if ui.button("undo (Ctrl+Z)").clicked() {
            actions.push(Action::Undo);
        }
    });
    for (i, m) in c.materials.iter_mut().enumerate() {
        let name = info.mesh_names.get(i).copied().unwrap_or("mesh");
        match m {
            Material::Phong(m) => {
                ui.label(format!("{i}: {name} (the paper's model)"));
                ui.horizontal(|ui| {
                    rgb_button(ui, "kd", &mut m.kd);
                    rgb_button(ui, "ks", &mut m.ks);
                });
                ui.add(egui::Slider::new(&mut m.gloss, 0.0..=1.0).text("g"));
            }
            Material::Pbr(p) => {
                ui.label(format!("{i}: {name} (glTF)"));
                ui.horizontal(|ui| {
                    rgb_button(ui, "base colour", &mut p.base_color);
                    rgb_button(ui, "sheen", &mut p.sheen_color);
                });
                ui.add(egui::Slider::new(&mut p.metallic, 0.0..=1.0).text("metallic"));
                ui.add(egui::Slider::new(&mut p.roughness, 0.0..=1.0).text("roughness"));
                ui.add(
                    egui::Slider::new(&mut p.sheen_roughness, 0.0..=1.0).text("sheen roughness"),
                );
                ui.horizontal(|ui| {
                    // Emission in [0, 1] per channel here; brighter emission from a file or a
                    // scene key is kept until it is edited.
                    let mut e = p.emissive.min(glam::Vec3::ONE);
                    let before = e;
                    rgb_button(ui, "emissive", &mut e);
                    if e != before {
                        p.emissive = e;
                    }
                });
            }
        }
    }
    ui.separator();
    ui.label("save scene: a scene file `pemlight render --scene` draws as this view");
    ui.horizontal(|ui| {
        path_field(ui, &mut c.save_path, OPEN_BUTTON_WIDTH);
        if ui.button("save").clicked() {
            actions.push(Action::SaveScene(c.save_path.clone()));
        }
    });
}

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

/// Draws the panel as `panel` asks when the window holds it (`max_width`: the widest it may
/// be, logical points; `None`: the window is too small, [`crate::layout::panel_fits`]), or the
/// "panel" button over the view; `set_width` forces its width this frame (a script's
/// `panel WIDTH`). The user's resizing is kept in `panel.width`.
pub fn show(
    ui: &mut egui::Ui,
    c: &mut Controls,
    info: &PanelInfo<'_>,
    panel: &mut PanelState,
    max_width: Option<f32>,
    set_width: Option<f32>,
) -> PanelOutput {
    let mut actions = Vec::new();
    let Some(max_width) = max_width.filter(|_| panel.open) else {
        let label = if max_width.is_none() {
            "panel (P): the window is too small"
        } else {
            "panel (P)"
        };
        let area = egui::Area::new(egui::Id::unique("show the panel"))
            .anchor(egui::Align2::RIGHT_TOP, [-4.0, 4.0])
            .order(egui::Order::Foreground)
            .show(ui.ctx(), |ui| {
                if ui.button(label).clicked() {
                    actions.push(Action::TogglePanel);
                }
            });
        return PanelOutput {
            actions,
            left: None,
            overlay: Some(area.response.rect),
        };
    };
    let width = panel
        .width
        .clamp(MIN_PANEL_WIDTH, max_width.max(MIN_PANEL_WIDTH));
    let mut side = egui::Panel::right("controls")
        .resizable(true)
        .default_size(width)
        .size_range(MIN_PANEL_WIDTH..=max_width.max(MIN_PANEL_WIDTH));
    if let Some(w) = set_width {
        side = side.exact_size(w.clamp(MIN_PANEL_WIDTH, max_width.max(MIN_PANEL_WIDTH)));
    }
    let shown = side
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.heading("pemlight");
                    if ui.button("hide (P)").clicked() {
                        actions.push(Action::TogglePanel);
                    }
                });
                ui.label(format!(
                    "{}×{}, {} triangles, {}",
                    info.size.0, info.size.1, info.triangles, info.adapter
                ));
                ui.label(
                    "drag: orbit · right drag: pan · wheel: zoom · F: frame · S/F12: screenshot \
                     · P: panel",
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
                    path_field(ui, &mut c.open_path, OPEN_BUTTON_WIDTH);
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
                        quality_controls(ui, c, info);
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
                            path_field(ui, &mut c.env_path, OPEN_BUTTON_WIDTH);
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
                    material_controls(ui, c, info, &mut actions)
                });

                egui::CollapsingHeader::new("Record")
                    .default_open(info.recording.is_some())
                    .show(ui, |ui| record_controls(ui, c, info, &mut actions));

                egui::CollapsingHeader::new("Frame time by pass")
                    .default_open(true)
                    .show(ui, |ui| frame_graph(ui, info.history));
            });
        });
    panel.width = shown.response.rect.width();
    PanelOutput {
        actions,
        left: Some(shown.response.rect.left()),
        overlay: None,
    }
}
