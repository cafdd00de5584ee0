//! `pemlight render` writing videos: `--turntable` as an animated GIF (decoded here: every
//! frame, its size, and each frame the still `render` of that frame's camera or environment
//! rotation) and as an MP4 (decoded with ffmpeg when it is installed, else skipped with the
//! reason); CesiumMan's walk as both (test data); and bad requests — a missing or failing
//! ffmpeg, an odd size for H.264, an unwritable output — fail naming the flag or the file and
//! leave nothing at the output, not even a partial file.
//!
//! The renders need a GPU adapter (lavapipe in CI); without one they print why and pass,
//! unless `PEMLIGHT_REQUIRE_GPU` is set. Everything is small (96×54, N = 8, faces of 32) so
//! that a frame takes a fraction of a second on lavapipe.

use pemlight_core::scene::Camera;
use pemlight_viewer::turntable::{Turntable, TurntableMode};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The scene flags every render here shares.
const SMALL: &[&str] = &[
    "--size",
    "96x54",
    "--lights",
    "8",
    "--face",
    "32",
    "--shadow-map",
    "64",
    "--quiet",
];

/// The camera of the turntables (the built-in scene's knot, seen from the front right).
const CAMERA: &str = "2.2,1.4,3.1:0,0.5,0";

/// Largest mean absolute difference, in 8-bit steps over all channels, between a GIF frame
/// and the PNG `render` writes for the same frame: the GIF holds 256 colours per frame
/// (NeuQuant), which moves a pixel by a few steps on these smooth gradients (measured on
/// lavapipe: 1.24 to 1.37 steps); 3 steps leaves room and stays far below what a turned
/// camera changes (11 to 13 steps between frames half a turn apart; more than twice this
/// tolerance is checked).
const MAX_GIF_STEPS: f64 = 3.0;

/// The same for an MP4 frame: H.264 at CRF 18 in yuv420p halves the chroma resolution, which
/// on a 96×54 frame with sharp silhouettes moves pixels by several steps (measured on
/// lavapipe: 2.66 to 2.77); 5 steps leaves room (half a turn changes 12.6 to 14.5 steps;
/// more than twice this tolerance is checked).
const MAX_MP4_STEPS: f64 = 5.0;

fn pemlight_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pemlight"));
    c.args(args).current_dir(dir).env("RUST_LOG", "warn");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the pemlight binary runs")
}

fn pemlight(dir: &Path, args: &[&str]) -> Output {
    pemlight_env(dir, args, &[])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Whether the run found a GPU adapter (else it printed why and the test passes, unless one
/// is required).
fn have_gpu(out: &Output) -> bool {
    let e = stderr(out);
    if e.contains("no GPU adapter") {
        assert!(
            std::env::var("PEMLIGHT_REQUIRE_GPU").is_err(),
            "PEMLIGHT_REQUIRE_GPU is set: {e}"
        );
        eprintln!("skipping: {e}");
        return false;
    }
    true
}

fn ok(out: &Output, what: &str) {
    assert!(out.status.success(), "{what}: {}", stderr(out));
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// An 8-bit RGB frame.
struct Rgb8 {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

/// Mean absolute difference over all channels, 8-bit steps.
fn steps(a: &Rgb8, b: &Rgb8) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let sum: u64 = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (*x as i32 - *y as i32).unsigned_abs() as u64)
        .sum();
    sum as f64 / a.data.len() as f64
}

/// Every frame of a GIF, as RGB, and each frame's delay (hundredths of a second).
fn decode_gif(path: &Path) -> (Vec<Rgb8>, Vec<u16>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut d = options.read_info(file).expect("a GIF");
    let (w, h) = (d.width() as u32, d.height() as u32);
    let mut frames = Vec::new();
    let mut delays = Vec::new();
    while let Some(f) = d.read_next_frame().expect("a GIF frame") {
        // Every frame of ours covers the whole image.
        assert_eq!(
            (f.width as u32, f.height as u32, f.left, f.top),
            (w, h, 0, 0)
        );
        delays.push(f.delay);
        let data = f
            .buffer
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        frames.push(Rgb8 {
            width: w,
            height: h,
            data,
        });
    }
    (frames, delays)
}

fn load_png(path: &Path) -> Rgb8 {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    Rgb8 {
        width: img.width(),
        height: img.height(),
        data: img.into_raw(),
    }
}

/// Whether ffmpeg and ffprobe run here; prints why not.
fn have_ffmpeg(test: &str) -> bool {
    let runs = |p: &str| {
        Command::new(p)
            .arg("-version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if runs("ffmpeg") && runs("ffprobe") {
        return true;
    }
    eprintln!(
        "{test}: skipping the MP4 part: ffmpeg and ffprobe are not installed \
         (scripts/install-deps.sh installs them)"
    );
    false
}

/// Every frame of an MP4 decoded by ffmpeg (the size from ffprobe), and ffprobe's count of
/// the frames in the stream.
fn decode_mp4(path: &Path) -> (Vec<Rgb8>, usize) {
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=codec_name,width,height,nb_read_frames",
        ])
        .args(["-of", "csv=p=0"])
        .arg(path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&probe.stdout).trim().to_string();
    let fields: Vec<&str> = text.split(',').collect();
    assert_eq!(fields.len(), 4, "ffprobe: {text}");
    assert_eq!(fields[0], "h264", "{text}");
    let (w, h): (u32, u32) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let count: usize = fields[3].parse().unwrap();
    let raw = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .unwrap();
    assert!(raw.status.success(), "{}", stderr(&raw));
    let size = (w * h * 3) as usize;
    assert_eq!(raw.stdout.len() % size, 0);
    let frames = raw
        .stdout
        .chunks_exact(size)
        .map(|c| Rgb8 {
            width: w,
            height: h,
            data: c.to_vec(),
        })
        .collect();
    (frames, count)
}

/// The camera `render` uses with `--camera CAMERA` at 96×54.
fn base_camera() -> Camera {
    Camera {
        origin: glam::Vec3::new(2.2, 1.4, 3.1),
        target: glam::Vec3::new(0.0, 0.5, 0.0),
        up: glam::Vec3::Y,
        fov_y_deg: 40.0,
        width: 96,
        height: 54,
    }
}

fn camera_flag(c: &Camera) -> String {
    let v = |v: glam::Vec3| format!("{},{},{}", v.x, v.y, v.z);
    format!("{}:{}:{}", v(c.origin), v(c.target), v(c.up))
}

/// The turntable `render --turntable 1` makes of the built-in scene at `--time 0`.
fn builtin_turntable(mode: TurntableMode) -> Turntable {
    Turntable::of(&pemlight_core::scene::default_scene(0.0), mode, 1.0)
}

/// The still render of frame `k` at 4 fps: the turntable's camera (or environment rotation)
/// and the scene's time.
fn still(dir: &Path, t: &Turntable, k: usize) -> Rgb8 {
    let fps = 4.0;
    let cam = camera_flag(&t.camera(&base_camera(), k, fps));
    let rot = t.env_rotation(k, fps).to_string();
    let time = (k as f32 / fps).to_string();
    let out = dir.join(format!("still_{k}.png"));
    let mut args = vec![
        "render",
        "--camera",
        &cam,
        "--env-rotate",
        &rot,
        "--time",
        &time,
        "--out",
    ];
    let o = out.to_str().unwrap();
    args.push(o);
    args.extend_from_slice(SMALL);
    ok(&pemlight(dir, &args), "the still render");
    load_png(&out)
}

/// A camera turntable as a GIF: four frames of 96×54 at 25 hundredths of a second, each the
/// still render of its orbited camera (within the GIF's quantisation), and frames differ as
/// the camera turns; nothing but the GIF is left.
#[test]
fn a_camera_turntable_gif_is_the_orbit_frame_by_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let gif = out_dir.join("spin.gif");
    let mut args = vec![
        "render",
        "--turntable",
        "1",
        "--fps",
        "4",
        "--camera",
        CAMERA,
    ];
    args.extend_from_slice(&["--out", gif.to_str().unwrap()]);
    args.extend_from_slice(SMALL);
    let o = pemlight(dir.path(), &args);
    if !have_gpu(&o) {
        return;
    }
    ok(&o, "render --turntable 1 --out spin.gif");
    assert_eq!(files_in(&out_dir), ["spin.gif"]);
    let (frames, delays) = decode_gif(&gif);
    assert_eq!(frames.len(), 4);
    assert_eq!((frames[0].width, frames[0].height), (96, 54));
    assert!(delays.iter().all(|&d| d == 25), "{delays:?}");
    let t = builtin_turntable(TurntableMode::Camera);
    let stills: Vec<Rgb8> = (0..4).map(|k| still(dir.path(), &t, k)).collect();
    for k in 0..4 {
        let same = steps(&frames[k], &stills[k]);
        let other = steps(&frames[k], &stills[(k + 2) % 4]);
        eprintln!("frame {k}: {same:.2} steps from its still, {other:.2} from the opposite one");
        assert!(
            same <= MAX_GIF_STEPS,
            "frame {k}: {same} steps from its still"
        );
        assert!(
            other > 2.0 * MAX_GIF_STEPS,
            "frame {k} and a half-turn later differ by {other} steps only"
        );
    }
}

/// An environment turntable: the camera stays, the light turns; each frame is closer to the
/// still render of its environment rotation (`--env-rotate`, which rebuilds the lights) than
/// to the unturned one.
#[test]
fn an_environment_turntable_turns_the_light() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("env.gif");
    let mut args = vec![
        "render",
        "--turntable",
        "1",
        "--fps",
        "4",
        "--camera",
        CAMERA,
    ];
    args.extend_from_slice(&["--turntable-mode", "environment"]);
    args.extend_from_slice(&["--out", gif.to_str().unwrap()]);
    args.extend_from_slice(SMALL);
    let o = pemlight(dir.path(), &args);
    if !have_gpu(&o) {
        return;
    }
    ok(&o, "render --turntable-mode environment");
    let (frames, _) = decode_gif(&gif);
    assert_eq!(frames.len(), 4);
    let t = builtin_turntable(TurntableMode::Environment);
    let unturned = still(dir.path(), &t, 0);
    for (k, frame) in frames.iter().enumerate().skip(1) {
        let turned = still(dir.path(), &t, k);
        let (near, far) = (steps(frame, &turned), steps(frame, &unturned));
        eprintln!("frame {k}: {near:.2} steps from --env-rotate, {far:.2} from unturned");
        assert!(near < 0.5 * far, "frame {k}: {near} against {far}");
    }
}

/// The same camera turntable as an MP4 through ffmpeg: H.264, four frames of 96×54, each
/// its still render within H.264's loss. Skipped (with the reason) without ffmpeg.
#[test]
fn a_turntable_mp4_decodes_to_the_orbit() {
    if !have_ffmpeg("a_turntable_mp4_decodes_to_the_orbit") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mp4 = dir.path().join("spin.mp4");
    let mut args = vec![
        "render",
        "--turntable",
        "1",
        "--fps",
        "4",
        "--camera",
        CAMERA,
    ];
    args.extend_from_slice(&["--out", mp4.to_str().unwrap()]);
    args.extend_from_slice(SMALL);
    let o = pemlight(dir.path(), &args);
    if !have_gpu(&o) {
        return;
    }
    ok(&o, "render --turntable 1 --out spin.mp4");
    assert_eq!(files_in(dir.path()), ["spin.mp4"]);
    let (frames, count) = decode_mp4(&mp4);
    assert_eq!((frames.len(), count), (4, 4));
    assert_eq!((frames[0].width, frames[0].height), (96, 54));
    let t = builtin_turntable(TurntableMode::Camera);
    for k in [0, 1, 3] {
        let s = still(dir.path(), &t, k);
        let same = steps(&frames[k], &s);
        let other = steps(&frames[(k + 2) % 4], &s);
        eprintln!("MP4 frame {k}: {same:.2} steps from its still, {other:.2} from a half-turn");
        assert!(same <= MAX_MP4_STEPS, "frame {k}: {same} steps");
        assert!(other > 2.0 * MAX_MP4_STEPS, "{other}");
    }
}

/// CesiumMan's walk (test data) as a GIF and, with ffmpeg, an MP4: six frames, each
/// differing from the one before as the figure walks.
#[test]
fn cesium_mans_walk_as_a_video() {
    let Some(data) = pemlight_core::test_data::require(
        "pemlight::video_cli::cesium_mans_walk_as_a_video",
        &["mesh/CesiumMan.glb"],
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mesh: PathBuf = data.join("mesh/CesiumMan.glb");
    let mut outs = vec!["walk.gif"];
    if have_ffmpeg("cesium_mans_walk_as_a_video") {
        outs.push("walk.mp4");
    }
    for name in outs {
        let out = dir.path().join(name);
        let mut args = vec!["render", "--mesh", mesh.to_str().unwrap()];
        args.extend_from_slice(&["--frames", "6", "--fps", "6", "--out"]);
        args.push(out.to_str().unwrap());
        args.extend_from_slice(SMALL);
        let o = pemlight(dir.path(), &args);
        if !have_gpu(&o) {
            return;
        }
        ok(&o, name);
        let frames = if name.ends_with(".gif") {
            decode_gif(&out).0
        } else {
            let (f, count) = decode_mp4(&out);
            assert_eq!(count, 6);
            f
        };
        assert_eq!(frames.len(), 6, "{name}");
        for k in 1..6 {
            let moved = steps(&frames[k], &frames[k - 1]);
            eprintln!(
                "{name}: frame {k} differs from frame {} by {moved:.2} steps",
                k - 1
            );
            // A sixth of a second of walking moves the legs and their shadow (measured: 3.1
            // to 4.2 steps between frames, GIF and MP4); a step is a quarter of that and
            // more than the encoders' rounding of an unchanged frame.
            assert!(
                moved > 1.0,
                "{name}: frames {} and {k} are alike ({moved})",
                k - 1
            );
        }
    }
}

/// Writes an executable shell script.
fn script(path: &Path, body: &str) {
    std::fs::write(path, format!("#!/bin/sh\n{body}\n")).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// Bad video requests fail with `error: …` naming the file or flag, exit status 2, and leave
/// no file at all in the output's folder: MP4 without ffmpeg (before any work), with an
/// ffmpeg that dies mid-stream, at an odd size; an output in a folder that cannot hold
/// files; an unknown extension.
#[test]
fn bad_video_outputs_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let mp4 = out_dir.join("spin.mp4");
    let mp4 = mp4.to_str().unwrap();
    let turntable = |out: &str| {
        let mut a = vec!["render", "--turntable", "1", "--fps", "4", "--out"];
        a.push(out);
        a.extend_from_slice(SMALL);
        a.into_iter().map(str::to_string).collect::<Vec<_>>()
    };
    let run = |args: &[String], env: &[(&str, &str)]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        pemlight_env(dir.path(), &a, env)
    };
    let failed = |o: &Output, want: &[&str]| {
        let e = stderr(o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains("error: "), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        for w in want {
            assert!(e.contains(w), "{w:?} not in: {e}");
        }
        assert!(files_in(&out_dir).is_empty(), "{:?}", files_in(&out_dir));
    };

    // No ffmpeg: refused before the scene is loaded, saying how to get it.
    let o = run(&turntable(mp4), &[("PEMLIGHT_FFMPEG", "/no/such/ffmpeg")]);
    failed(&o, &["spin.mp4", "ffmpeg", "not installed", ".gif"]);

    // An ffmpeg that has H.264 but dies after reading a little: no partial file stays.
    let fake = dir.path().join("fake-ffmpeg");
    script(
        &fake,
        "case \"$*\" in *-encoders*) echo ' V..... libx264 H.264'; exit 0;; esac\n\
         head -c 100 >/dev/null; echo 'fake ffmpeg: disk on fire' >&2; exit 3",
    );
    let fake = fake.to_str().unwrap();
    let o = run(&turntable(mp4), &[("PEMLIGHT_FFMPEG", fake)]);
    if !have_gpu(&o) {
        return;
    }
    failed(&o, &["spin.mp4", "disk on fire"]);

    // H.264 in yuv420p needs even sides: refused naming --size, before rendering.
    let mut odd = turntable(mp4);
    let i = odd.iter().position(|a| a == "96x54").unwrap();
    odd[i] = "95x54".into();
    let o = run(&odd, &[("PEMLIGHT_FFMPEG", fake)]);
    failed(&o, &["--size 95x54", "even"]);

    // A folder no file can be created in (procfs), and a folder that does not exist.
    let o = run(&turntable("/proc/spin.gif"), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/proc/spin.gif"), "{}", stderr(&o));
    let missing = out_dir.join("no/such/spin.gif");
    let o = run(&turntable(missing.to_str().unwrap()), &[]);
    failed(&o, &["--out", "does not exist"]);
    let avi = out_dir.join("spin.avi");
    let o = run(&turntable(avi.to_str().unwrap()), &[]);
    failed(&o, &["--out", ".gif or .mp4"]);
}
