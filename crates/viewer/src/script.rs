//! The scripted mode (`pemlight view --script FILE`): one step per line, run in order, one
//! step per frame unless it waits, so that the window keeps drawing between steps. `#` starts
//! a comment; blank lines are skipped. The whole file is checked before the window opens, and
//! an error names the file, the line and the step.
//!
//! | step | what |
//! |---|---|
//! | `camera ox,oy,oz:tx,ty,tz[:ux,uy,uz]` | the camera, as `--camera` (up +Y by default) |
//! | `orbit YAW PITCH` | turn the camera about its target, degrees (as a mouse drag) |
//! | `pan DX DY` | move the view by pixels (as a right-button drag) |
//! | `zoom STEPS` | wheel steps towards the target |
//! | `frame` | frame the scene (the `F` key) |
//! | `set exposure STOPS` / `set tonemap pbr-neutral\|aces\|clamp` | display controls |
//! | `set env-rotate DEG` / `set env-scale X` | environment rotation (nothing rebuilt) and radiance scale (rebuilds) |
//! | `set shadows regions\|paper\|none\|ao\|lights` | shadow mode (rebuilds the renderer) |
//! | `set lights N` / `set split S` / `set shadow-map S` / `set background on\|off` | rebuilds |
//! | `set kd I R,G,B` / `set ks I R,G,B` / `set gloss I G` | the paper's material of mesh I (no rebuild) |
//! | `set base-color I R,G,B` / `set metallic I X` / `set roughness I X` / `set sheen-color I R,G,B` / `set sheen-roughness I X` / `set emissive I R,G,B` | glTF's material of mesh I (no rebuild) |
//! | `undo` | the materials as they were before the last change |
//! | `save-scene FILE.toml` | a scene file that `pemlight render --scene` draws as the view is drawn |
//! | `env FILE\|default` | swap the environment (rebuilt off the render thread) |
//! | `set sequence-fps F` | the rate of the scene's mesh sequences, frames per second |
//! | `open FILE` / `drop FILE` | what dropping FILE on the window does: an environment (`.hdr`, `.exr`), a mesh, a mesh sequence (a folder or a `%d` pattern) or a scene file |
//! | `play` / `pause` | run or stop the animation's clock (a scripted run starts paused) |
//! | `time SECONDS` | show the animation at this time (wrapped over its length) |
//! | `animation NAME\|INDEX` | play another of the scene's glTF animations |
//! | `speed X` | seconds of animation per second of wall clock (negative: backwards) |
//! | `panel open\|closed\|WIDTH` | show or hide the panel, or show it WIDTH logical points wide |
//! | `set frame-target MS` | the frame-time target of interaction frames (0: always full quality) |
//! | `record FILE camera\|environment\|animation SECONDS [FPS]` | record a `.gif` or `.mp4` (12 fps by default) and wait until it is written |
//! | `wait N` | draw N frames |
//! | `wait-rebuild` | draw frames until no rebuild is running |
//! | `wait-refined` | draw frames until the view is drawn at full quality |
//! | `screenshot FILE` | the linear frame as FILE.png and FILE.exr (the `S` key) |
//! | `capture FILE.png` | the window as presented: tone mapped, with the panel |
//! | `report FILE.json` | frames, rebuilds (with the frames presented while each ran), frame times (the mean and each frame's), messages, playback, the layout (window, view, panel), and each presented frame's time, scale and shadows |
//! | `quit` | close the window |

use glam::Vec3;
use pemlight_core::scene::file::{parse_rgb_or_scalar, CameraOverride};
use std::path::{Path, PathBuf};

/// Most frames one `wait` may ask for (about 3 hours at 60 frames per second).
pub const MAX_WAIT_FRAMES: u32 = 1 << 20;

/// One control of the panel that a script sets.
#[derive(Clone, Debug, PartialEq)]
pub enum Control {
    /// Exposure, stops.
    Exposure(f32),
    /// Tone-mapping curve.
    ToneMap(pemlight_core::tonemap::ToneMapper),
    /// Extra environment rotation about +Y, degrees.
    EnvRotate(f32),
    /// Environment radiance scale.
    EnvScale(f32),
    /// Shadow mode.
    Shadows(pemlight_core::scene::settings::ShadowMode),
    /// Number of lights N.
    Lights(usize),
    /// Median-cut scheme.
    Split(pemlight_core::median_cut::SplitMode),
    /// Shadow-map size.
    ShadowMap(u32),
    /// Background on or off.
    Background(bool),
    /// Diffuse albedo of a mesh.
    Kd(usize, Vec3),
    /// Glossy weight of a mesh.
    Ks(usize, Vec3),
    /// Glossiness of a mesh.
    Gloss(usize, f32),
    /// glTF base colour of a mesh, linear.
    BaseColor(usize, Vec3),
    /// glTF metallic factor of a mesh.
    Metallic(usize, f32),
    /// glTF perceptual roughness of a mesh.
    Roughness(usize, f32),
    /// glTF sheen colour of a mesh, linear.
    SheenColor(usize, Vec3),
    /// glTF sheen roughness of a mesh.
    SheenRoughness(usize, f32),
    /// glTF emitted radiance of a mesh, linear.
    Emissive(usize, Vec3),
    /// Frames per second of the scene's mesh sequences.
    SequenceFps(f32),
    /// The frame-time target, ms.
    FrameTarget(f64),
}

impl Control {
    /// The mesh a material control sets, if it is one.
    pub fn mesh(&self) -> Option<usize> {
        match *self {
            Control::Kd(i, _)
            | Control::Ks(i, _)
            | Control::Gloss(i, _)
            | Control::BaseColor(i, _)
            | Control::Metallic(i, _)
            | Control::Roughness(i, _)
            | Control::SheenColor(i, _)
            | Control::SheenRoughness(i, _)
            | Control::Emissive(i, _) => Some(i),
            _ => None,
        }
    }
}

/// What a `panel` step asks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PanelStep {
    /// Show it.
    Open,
    /// Hide it.
    Closed,
    /// Show it this wide, logical points.
    Width(f32),
}

/// One step of a script (module docs).
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// Set the camera.
    Camera(CameraOverride),
    /// Orbit by (yaw, pitch) degrees.
    Orbit(f32, f32),
    /// Pan by pixels.
    Pan(f32, f32),
    /// Zoom by wheel steps.
    Zoom(f32),
    /// Frame the scene.
    Frame,
    /// Set a control.
    Set(Control),
    /// Swap the environment.
    Env(String),
    /// Open a file as a dropped one (environment, mesh, sequence or scene).
    Open(PathBuf),
    /// Run the animation's clock.
    Play,
    /// Stop it.
    Pause,
    /// Show the animation at this time, seconds.
    Time(f32),
    /// Play the animation of this name or index.
    Animation(String),
    /// Playback speed, times real time.
    Speed(f32),
    /// Draw frames.
    Wait(u32),
    /// Draw frames until no rebuild runs.
    WaitRebuild,
    /// Undo the last change of the materials.
    Undo,
    /// Write the scene file of the view.
    SaveScene(PathBuf),
    /// Draw frames until the view is at full quality.
    WaitRefined,
    /// Show, hide or resize the panel.
    Panel(PanelStep),
    /// Record a video and wait for it.
    Record(crate::record::RecordRequest),
    /// Save the linear frame (PNG and EXR).
    Screenshot(PathBuf),
    /// Save the presented window (PNG).
    Capture(PathBuf),
    /// Write the report.
    Report(PathBuf),
    /// Close the window.
    Quit,
}

/// A parsed script: its steps with their line numbers, and its path for messages.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    /// Where it was read from.
    pub path: PathBuf,
    /// `(line number, step)` in order.
    pub steps: Vec<(usize, Step)>,
}

/// A script that cannot be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The file cannot be read.
    #[error("--script {path}: cannot read it: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A line that is no step.
    #[error("--script {path} line {line}: {message}")]
    Line {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

fn number<T: std::str::FromStr>(word: Option<&str>, what: &str) -> Result<T, String> {
    let w = word.ok_or_else(|| format!("missing {what}"))?;
    w.parse()
        .map_err(|_| format!("{what} `{w}` is not a number of the right kind"))
}

fn finite(x: f32, what: &str) -> Result<f32, String> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("{what} must be finite"))
    }
}

fn parse_named<T: serde::de::DeserializeOwned>(
    word: Option<&str>,
    what: &str,
) -> Result<T, String> {
    let w = word.ok_or_else(|| format!("missing {what}"))?;
    pemlight_core::scene::settings::parse_name(w).map_err(|e| format!("{what}: {e}"))
}

fn parse_control(words: &[&str]) -> Result<Control, String> {
    let name = words.first().copied().ok_or("`set` needs a control name")?;
    let arg = words.get(1).copied();
    let rgb = |w: Option<&str>| -> Result<Vec3, String> {
        parse_rgb_or_scalar(w.ok_or("missing R,G,B")?).map_err(|e| e.to_string())
    };
    let c = match name {
        "exposure" => Control::Exposure(finite(number(arg, "exposure")?, "exposure")?),
        "tonemap" => Control::ToneMap(parse_named(arg, "tonemap")?),
        "env-rotate" => Control::EnvRotate(finite(number(arg, "env-rotate")?, "env-rotate")?),
        "env-scale" => {
            let x: f32 = number(arg, "env-scale")?;
            if !(x.is_finite() && x > 0.0) {
                return Err(format!("env-scale {x} must be finite and positive"));
            }
            Control::EnvScale(x)
        }
        "shadows" => Control::Shadows(parse_named(arg, "shadows")?),
        "lights" => Control::Lights(number(arg, "lights")?),
        "split" => Control::Split(parse_named(arg, "split")?),
        "shadow-map" => Control::ShadowMap(number(arg, "shadow-map")?),
        "sequence-fps" => {
            let f: f32 = number(arg, "sequence-fps")?;
            let max = pemlight_core::scene::sequence::MAX_SEQUENCE_FPS;
            if !(f.is_finite() && f > 0.0 && f <= max) {
                return Err(format!("sequence-fps {f} must be in (0, {max}]"));
            }
            Control::SequenceFps(f)
        }
        "frame-target" => {
            let ms: f64 = number(arg, "frame-target")?;
            let max = crate::adaptive::MAX_TARGET_MS;
            if !(ms.is_finite() && (0.0..=max).contains(&ms)) {
                return Err(format!("frame-target {ms}: must be in [0, {max}] ms"));
            }
            Control::FrameTarget(ms)
        }
        "background" => Control::Background(match arg {
            Some("on") => true,
            Some("off") => false,
            _ => return Err("background takes on or off".into()),
        }),
        "kd" | "ks" | "gloss" => {
            let mesh: usize = number(arg, "mesh index")?;
            let value = words.get(2).copied();
            match name {
                "kd" => Control::Kd(mesh, rgb(value)?),
                "ks" => Control::Ks(mesh, rgb(value)?),
                _ => Control::Gloss(mesh, finite(number(value, "gloss")?, "gloss")?),
            }
        }
        "base-color" | "metallic" | "roughness" | "sheen-color" | "sheen-roughness"
        | "emissive" => {
            let mesh: usize = number(arg, "mesh index")?;
            let value = words.get(2).copied();
            let unit = |v: Option<&str>| -> Result<f32, String> {
                let x: f32 = number(v, name)?;
                if !(0.0..=1.0).contains(&x) {
                    return Err(format!("{name} {x} must be in [0, 1]"));
                }
                Ok(x)
            };
            let unit_rgb = |v: Option<&str>| -> Result<Vec3, String> {
                let c = rgb(v)?;
                if !c.cmpge(Vec3::ZERO).all() || !c.cmple(Vec3::ONE).all() {
                    return Err(format!("{name} {c} must be in [0, 1]"));
                }
                Ok(c)
            };
            match name {
                "base-color" => Control::BaseColor(mesh, unit_rgb(value)?),
                "metallic" => Control::Metallic(mesh, unit(value)?),
                "roughness" => Control::Roughness(mesh, unit(value)?),
                "sheen-color" => Control::SheenColor(mesh, unit_rgb(value)?),
                "sheen-roughness" => Control::SheenRoughness(mesh, unit(value)?),
                _ => {
                    let c = rgb(value)?;
                    if !(c.is_finite() && c.cmpge(Vec3::ZERO).all()) {
                        return Err(format!("emissive {c} must be finite and ≥ 0"));
                    }
                    Control::Emissive(mesh, c)
                }
            }
        }
        other => {
            return Err(format!(
                "unknown control `{other}` (exposure, tonemap, env-rotate, env-scale, shadows, \
                 lights, split, shadow-map, background, kd, ks, gloss, base-color, metallic, \
                 roughness, sheen-color, sheen-roughness, emissive, sequence-fps, frame-target)"
            ))
        }
    };
    let expected = if c.mesh().is_some() { 3 } else { 2 };
    if words.len() > expected {
        return Err(format!("`set {name}` takes {} value(s)", expected - 1));
    }
    Ok(c)
}

fn parse_step(line: &str) -> Result<Option<Step>, String> {
    let line = line.split('#').next().unwrap_or("").trim();
    if line.is_empty() {
        return Ok(None);
    }
    let words: Vec<&str> = line.split_whitespace().collect();
    let rest = line[words[0].len()..].trim();
    let arity = |n: usize| -> Result<(), String> {
        if words.len() == n + 1 {
            Ok(())
        } else {
            Err(format!("`{}` takes {n} argument(s)", words[0]))
        }
    };
    let path = |what: &str| -> Result<PathBuf, String> {
        if rest.is_empty() {
            Err(format!("`{}` needs {what}", words[0]))
        } else {
            Ok(PathBuf::from(rest))
        }
    };
    let step = match words[0] {
        "camera" => {
            arity(1)?;
            Step::Camera(words[1].parse()?)
        }
        "orbit" => {
            arity(2)?;
            Step::Orbit(
                finite(number(Some(words[1]), "yaw")?, "yaw")?,
                finite(number(Some(words[2]), "pitch")?, "pitch")?,
            )
        }
        "pan" => {
            arity(2)?;
            Step::Pan(
                finite(number(Some(words[1]), "dx")?, "dx")?,
                finite(number(Some(words[2]), "dy")?, "dy")?,
            )
        }
        "zoom" => {
            arity(1)?;
            Step::Zoom(finite(number(Some(words[1]), "steps")?, "steps")?)
        }
        "frame" => {
            arity(0)?;
            Step::Frame
        }
        "set" => Step::Set(parse_control(&words[1..])?),
        "env" => Step::Env(path("a file or `default`")?.display().to_string()),
        "open" | "drop" => Step::Open(path("a file")?),
        "play" => {
            arity(0)?;
            Step::Play
        }
        "pause" => {
            arity(0)?;
            Step::Pause
        }
        "time" => {
            arity(1)?;
            let t = finite(number(Some(words[1]), "seconds")?, "time")?;
            let max = pemlight_core::scene::file::MAX_TIME_S;
            if t.abs() > max {
                return Err(format!("time {t}: at most ±{max} s"));
            }
            Step::Time(t)
        }
        "animation" => {
            if rest.is_empty() {
                return Err("`animation` needs a name or an index".into());
            }
            Step::Animation(rest.to_string())
        }
        "speed" => {
            arity(1)?;
            let x = finite(number(Some(words[1]), "speed")?, "speed")?;
            let max = crate::playback::MAX_SPEED;
            if x.abs() > max {
                return Err(format!("speed {x}: at most ±{max} times real time"));
            }
            Step::Speed(x)
        }
        "wait" => {
            arity(1)?;
            let n: u32 = number(Some(words[1]), "frames")?;
            if n > MAX_WAIT_FRAMES {
                return Err(format!("wait {n}: at most {MAX_WAIT_FRAMES} frames"));
            }
            Step::Wait(n)
        }
        "wait-rebuild" => {
            arity(0)?;
            Step::WaitRebuild
        }
        "wait-refined" => {
            arity(0)?;
            Step::WaitRefined
        }
        "panel" => {
            arity(1)?;
            Step::Panel(match words[1] {
                "open" => PanelStep::Open,
                "closed" => PanelStep::Closed,
                w => {
                    let width: f32 = number(Some(w), "panel width (or open, closed)")?;
                    if !(width.is_finite() && width > 0.0) {
                        return Err(format!("panel {w}: the width must be positive"));
                    }
                    PanelStep::Width(width)
                }
            })
        }
        "record" => {
            if !(4..=5).contains(&words.len()) {
                return Err(
                    "`record` takes FILE camera|environment|animation SECONDS [FPS]".into(),
                );
            }
            let request = crate::record::RecordRequest {
                path: PathBuf::from(words[1]),
                motion: words[2].parse()?,
                seconds: number(Some(words[3]), "seconds")?,
                fps: match words.get(4) {
                    Some(w) => number(Some(w), "fps")?,
                    None => 12.0,
                },
            };
            request.check()?;
            if pemlight_core::video::VideoFormat::of(&request.path).is_none() {
                return Err(format!("record {}: a .gif or an .mp4 file", words[1]));
            }
            Step::Record(request)
        }
        "undo" => {
            arity(0)?;
            Step::Undo
        }
        "save-scene" => Step::SaveScene(path("a .toml file")?),
        "screenshot" => Step::Screenshot(path("a file")?),
        "capture" => Step::Capture(path("a .png file")?),
        "report" => Step::Report(path("a .json file")?),
        "quit" => {
            arity(0)?;
            Step::Quit
        }
        other => {
            return Err(format!(
                "unknown step `{other}` (camera, orbit, pan, zoom, frame, set, env, open, drop, \
                 play, pause, time, animation, speed, panel, record, undo, save-scene, wait, \
                 wait-rebuild, wait-refined, screenshot, capture, report, quit)"
            ))
        }
    };
    Ok(Some(step))
}

impl Script {
    /// Parses the text of a script read from `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Script, ScriptError> {
        let mut steps = Vec::new();
        for (i, line) in text.lines().enumerate() {
            match parse_step(line) {
                Ok(Some(step)) => steps.push((i + 1, step)),
                Ok(None) => {}
                Err(message) => {
                    return Err(ScriptError::Line {
                        path: path.display().to_string(),
                        line: i + 1,
                        message,
                    })
                }
            }
        }
        Ok(Script {
            path: path.to_path_buf(),
            steps,
        })
    }

    /// Reads and parses the script at `path`.
    pub fn load(path: &Path) -> Result<Script, ScriptError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScriptError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Script::parse(path, &text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pemlight_core::scene::settings::ShadowMode;

    fn parse(text: &str) -> Result<Vec<Step>, String> {
        Script::parse(Path::new("s.txt"), text)
            .map(|s| s.steps.into_iter().map(|(_, s)| s).collect())
            .map_err(|e| e.to_string())
    }

    #[test]
    fn gltf_material_steps_parse_and_check_their_ranges() {
        let steps = parse(
            "set base-color 0 0.5,0.25,1\nset metallic 1 1\nset roughness 0 0.3\n\
             set sheen-color 2 0.5\nset sheen-roughness 0 0\nset emissive 0 4,0,0\nundo\n\
             save-scene out/my scene.toml\n",
        )
        .unwrap();
        assert_eq!(
            steps,
            vec![
                Step::Set(Control::BaseColor(0, Vec3::new(0.5, 0.25, 1.0))),
                Step::Set(Control::Metallic(1, 1.0)),
                Step::Set(Control::Roughness(0, 0.3)),
                Step::Set(Control::SheenColor(2, Vec3::splat(0.5))),
                Step::Set(Control::SheenRoughness(0, 0.0)),
                Step::Set(Control::Emissive(0, Vec3::new(4.0, 0.0, 0.0))),
                Step::Undo,
                Step::SaveScene(PathBuf::from("out/my scene.toml")),
            ]
        );
        for (bad, needle) in [
            ("set roughness 0 1.5", "roughness 1.5 must be in [0, 1]"),
            ("set metallic 0 -0.1", "metallic -0.1 must be in [0, 1]"),
            ("set base-color 0 2,0,0", "base-color"),
            ("set emissive 0 -1,0,0", "emissive"),
            ("set roughness 0", "roughness"),
            ("set roughness 0 0.5 7", "takes 2 value(s)"),
            ("undo now", "`undo` takes 0 argument(s)"),
            ("save-scene", "`save-scene` needs a .toml file"),
        ] {
            let e = parse(bad).expect_err(bad);
            assert!(e.contains(needle), "{bad}: {e}");
        }
    }

    #[test]
    fn every_step_parses() {
        let steps = parse(
            "# a comment\n\ncamera 0,1,5:0,0,0\norbit 30 -10\npan 4 2\nzoom 1.5\nframe\n\
             set exposure -1\nset tonemap aces\nset env-rotate 45\nset shadows paper\n\
             set lights 16\nset split bounded\nset shadow-map 512\nset background off\n\
             set kd 1 0.5,0.2,0.1\nset gloss 0 0.9\nenv default\nopen a b.obj\nwait 3\n\
             wait-rebuild\nscreenshot out/shot.png\ncapture w.png\nreport r.json\nquit\n",
        )
        .unwrap();
        assert_eq!(steps.len(), 23);
        assert_eq!(steps[1], Step::Orbit(30.0, -10.0));
        assert_eq!(steps[8], Step::Set(Control::Shadows(ShadowMode::Paper)));
        assert_eq!(
            steps[13],
            Step::Set(Control::Kd(1, Vec3::new(0.5, 0.2, 0.1)))
        );
        assert_eq!(steps[16], Step::Open(PathBuf::from("a b.obj")));
        assert_eq!(steps[22], Step::Quit);
    }

    #[test]
    fn bad_lines_name_the_line() {
        let e = parse("wait 2\nfly 3\n").unwrap_err();
        assert!(
            e.contains("s.txt line 2") && e.contains("unknown step `fly`"),
            "{e}"
        );
        let e = parse("set shadows sideways").unwrap_err();
        assert!(e.contains("line 1") && e.contains("shadows"), "{e}");
        let e = parse("orbit 1").unwrap_err();
        assert!(e.contains("takes 2"), "{e}");
        let e = parse("set exposure NaN").unwrap_err();
        assert!(e.contains("finite"), "{e}");
        let e = parse("wait 99999999").unwrap_err();
        assert!(e.contains("at most"), "{e}");
        let e = parse("camera 0,0").unwrap_err();
        assert!(e.contains("line 1"), "{e}");
        assert!(parse("set background maybe").is_err());
        assert!(parse("screenshot").is_err());
    }

    #[test]
    fn playback_steps_parse() {
        let steps = parse(
            "play\npause\ntime 0.75\ntime -2\nanimation Walk cycle\nanimation 1\nspeed -0.5\n\
             set sequence-fps 12\ndrop a/b.obj\n",
        )
        .unwrap();
        assert_eq!(
            steps,
            vec![
                Step::Play,
                Step::Pause,
                Step::Time(0.75),
                Step::Time(-2.0),
                Step::Animation("Walk cycle".into()),
                Step::Animation("1".into()),
                Step::Speed(-0.5),
                Step::Set(Control::SequenceFps(12.0)),
                Step::Open(PathBuf::from("a/b.obj")),
            ]
        );
    }

    #[test]
    fn view_and_record_steps_parse() {
        let steps = parse(
            "panel closed\npanel open\npanel 420\nset frame-target 250\nwait-refined\n\
             record out/spin.gif camera 4\nrecord walk.mp4 animation 2 8\n",
        )
        .unwrap();
        assert_eq!(steps[0], Step::Panel(PanelStep::Closed));
        assert_eq!(steps[2], Step::Panel(PanelStep::Width(420.0)));
        assert_eq!(steps[3], Step::Set(Control::FrameTarget(250.0)));
        assert_eq!(steps[4], Step::WaitRefined);
        match &steps[6] {
            Step::Record(r) => {
                assert_eq!(r.motion, crate::record::RecordMotion::Animation);
                assert_eq!((r.seconds, r.fps), (2.0, 8.0));
            }
            s => panic!("{s:?}"),
        }
        for (bad, want) in [
            ("panel sideways", "panel width"),
            ("panel -3", "positive"),
            ("set frame-target -1", "frame-target"),
            ("record a.gif dance 4", "nothing to record"),
            ("record a.png camera 4", ".gif"),
            ("record a.gif camera 0", "length"),
            ("record a.gif camera", "takes FILE"),
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains("line 1") && e.contains(want), "{bad}: {e}");
        }
    }

    #[test]
    fn bad_playback_steps_name_the_line() {
        let bad = |text: &str, want: &str| {
            let e = parse(text).unwrap_err();
            assert!(
                e.contains("s.txt line 2") && e.contains(want),
                "{text:?}: {e}"
            );
        };
        bad("play\nplay now", "takes 0");
        bad("pause\npause 1", "takes 0");
        bad("wait 1\ntime", "takes 1");
        bad("wait 1\ntime soon", "seconds `soon`");
        bad("wait 1\ntime inf", "finite");
        bad("wait 1\ntime 1e9", "at most");
        bad("wait 1\nanimation", "needs a name");
        bad("wait 1\nspeed fast", "speed `fast`");
        bad("wait 1\nspeed 100", "at most");
        bad("wait 1\nspeed 1 2", "takes 1");
        bad("wait 1\nset sequence-fps 0", "sequence-fps");
        bad("wait 1\nset sequence-fps 1e9", "sequence-fps");
        bad("wait 1\ndrop", "needs a file");
    }
}
