//! `pemlight view --script` end to end, in a real window on an X server (Xvfb in CI, with
//! lavapipe): a scripted screenshot after an orbit is the frame `pemlight render` draws with
//! the same camera and settings; an environment swap keeps frames coming while the lights and
//! PEMs are rebuilt; the window shows something (the frame and the panel, not a blank image);
//! bad dropped files show an error and keep the scene; the subject lies inside the view beside
//! the panel at several window sizes, panel open and closed; a window too small for the
//! panel hides it and says so; the viewer records a turntable as a GIF; interaction frames
//! are drawn at a reduced resolution and refined to full quality (timings reported by an
//! ignored test, never asserted).
//!
//! The X server: `DISPLAY` when it is set (scripts/test.sh starts Xvfb when it is not), else an
//! Xvfb this test starts when the binary is installed. Without either the tests print why and
//! pass, unless `PEMLIGHT_REQUIRE_DISPLAY=1` (set by scripts/test.sh), which makes them fail.
//! Small frames (320×180, N = 16, faces of 64) keep them fast on lavapipe.

use pemlight_core::image_io::RgbImage;
use pemlight_core::scene::Camera;
use pemlight_core::tonemap::ToneMapper;
use pemlight_core::Rgb;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Environment variable that turns a missing X server into a failure.
const REQUIRE_DISPLAY_ENV: &str = "PEMLIGHT_REQUIRE_DISPLAY";

/// Largest mean FLIP (tone-mapped, in [0, 1]) between the viewer's screenshot and
/// `pemlight render`'s frame of the same camera and settings. Both run the same renderer on
/// the same device with the same camera (the test hands `render` the orbited camera printed
/// with Rust's round-trip float formatting, so it is bit for bit the viewer's), so the frames
/// should be identical; 0.001 admits a last-bit difference in a few pixels and nothing that
/// a person could see (a one-pixel shift of the silhouette alone gives about 0.01 here).
const MAX_MEAN_FLIP: f64 = 1e-3;

/// Largest absolute difference of any channel (linear radiance) between the two frames, for
/// the same reason: identical but for rounding of the last bits of a few values. The scene's
/// lit pixels are of order 0.1–1, so 1e-3 is well below a visible change.
const MAX_ABS: f32 = 1e-3;

/// Most seconds one scripted viewer run may take before the test calls it hung: the slowest
/// run here (an environment swap) takes a few seconds on lavapipe.
const RUN_TIMEOUT_S: u64 = 300;

/// The scene flags every run shares: the built-in scene, small and quick.
const SCENE: [&str; 8] = [
    "--size",
    "320x180",
    "--lights",
    "16",
    "--face",
    "64",
    "--shadow-map",
    "128",
];

/// An X server for the viewer: `DISPLAY`, or an Xvfb started here (stopped on drop).
struct Display {
    name: String,
    server: Option<Child>,
}

impl Drop for Display {
    fn drop(&mut self) {
        if let Some(mut s) = self.server.take() {
            let _ = s.kill();
            let _ = s.wait();
        }
    }
}

fn display_required() -> bool {
    std::env::var(REQUIRE_DISPLAY_ENV).is_ok_and(|v| !v.is_empty() && v != "0")
}

/// The X server, or `None` after printing why (a failure when it is required).
fn display() -> Option<Display> {
    if let Ok(d) = std::env::var("DISPLAY") {
        if !d.is_empty() {
            return Some(Display {
                name: d,
                server: None,
            });
        }
    }
    // Start an Xvfb on a display number nobody uses.
    let base = 200 + (std::process::id() % 400) as usize;
    for n in base..base + 20 {
        if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
            || Path::new(&format!("/tmp/.X{n}-lock")).exists()
        {
            continue;
        }
        let child = Command::new("Xvfb")
            .args([
                &format!(":{n}"),
                "-screen",
                "0",
                "1920x1080x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn();
        let mut child = match child {
            Ok(c) => c,
            Err(e) => {
                let why = format!("no DISPLAY and Xvfb cannot be started ({e})");
                assert!(!display_required(), "{REQUIRE_DISPLAY_ENV} is set: {why}");
                eprintln!("skipping viewer test: {why}; install xvfb or set DISPLAY");
                return None;
            }
        };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists() {
                return Some(Display {
                    name: format!(":{n}"),
                    server: Some(child),
                });
            }
            if let Ok(Some(_)) = child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
    let why = "no DISPLAY and no Xvfb display could be started";
    assert!(!display_required(), "{REQUIRE_DISPLAY_ENV} is set: {why}");
    eprintln!("skipping viewer test: {why}");
    None
}

/// Runs `pemlight` with `args` (on `display` when given), killing it after
/// [`RUN_TIMEOUT_S`].
fn pemlight(args: &[&str], display: Option<&Display>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_pemlight"));
    cmd.args(args)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(d) = display {
        cmd.env("DISPLAY", &d.name);
        // The viewer opens an X11 window; a Wayland session's variables must not divert it.
        cmd.env_remove("WAYLAND_DISPLAY");
    }
    let mut child = cmd.spawn().expect("the pemlight binary runs");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait on pemlight").is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(RUN_TIMEOUT_S) {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "pemlight {args:?} still ran after {RUN_TIMEOUT_S} s: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

fn ok(out: &Output, what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{what} failed ({:?}): {err}",
        out.status
    );
    assert!(!err.contains("panicked"), "{what} panicked: {err}");
}

/// Runs the viewer on the shared scene flags plus `extra` with the script `text`.
fn view(display: &Display, dir: &Path, text: &str, extra: &[&str]) -> Output {
    let script = dir.join("script.txt");
    std::fs::write(&script, text).unwrap();
    let mut args = vec!["view"];
    // A `--size` in `extra` replaces the shared one.
    let sized = extra.contains(&"--size");
    for pair in SCENE.chunks(2) {
        if !(sized && pair[0] == "--size") {
            args.extend_from_slice(pair);
        }
    }
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--script", script.to_str().unwrap()]);
    let out = pemlight(&args, Some(display));
    // The shared X server may refuse a connection for a moment while other tests' windows
    // open and close (seen once in CI: "Failed to open connection to X server", every other
    // window of the run opened): the viewer never started, so one more try after a pause
    // tests the same thing. Any other failure is returned as it is.
    if !out.status.success()
        && String::from_utf8_lossy(&out.stderr).contains("Failed to open connection to X server")
    {
        std::thread::sleep(Duration::from_secs(1));
        return pemlight(&args, Some(display));
    }
    out
}

fn load(path: &Path) -> RgbImage {
    pemlight_reference::compare::load_image(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn report(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("no report {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn camera_flag(c: &Camera) -> String {
    let v = |v: glam::Vec3| format!("{},{},{}", v.x, v.y, v.z);
    format!("{}:{}:{}", v(c.origin), v(c.target), v(c.up))
}

/// Asserts that the viewer's frame `v` is `render`'s frame `r` (same size, mean FLIP within
/// [`MAX_MEAN_FLIP`], every channel within [`MAX_ABS`]); `what` names the pair in the log.
fn assert_same_frame(r: &RgbImage, v: &RgbImage, what: &str) {
    assert_eq!((v.width, v.height), (r.width, r.height), "the frame's size");
    let c = pemlight_reference::compare::compare(r, v, None, ToneMapper::PbrNeutral, 0.0).unwrap();
    let max_abs = v
        .data
        .iter()
        .zip(&r.data)
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0f32, f32::max);
    eprintln!("{what}: mean FLIP {:.2e}, max |Δ| {max_abs:.2e}", c.flip);
    assert!(
        c.flip <= MAX_MEAN_FLIP,
        "mean FLIP {} > {MAX_MEAN_FLIP}",
        c.flip
    );
    assert!(max_abs <= MAX_ABS, "max |Δ| {max_abs} > {MAX_ABS}");
}

/// A scripted orbit, then a screenshot: the frame of `pemlight render` with that camera.
#[test]
fn a_scripted_screenshot_is_the_frame_of_render() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let start = Camera {
        origin: glam::Vec3::new(2.2, 1.4, 3.1),
        target: glam::Vec3::new(0.0, 0.5, 0.0),
        up: glam::Vec3::Y,
        fov_y_deg: 40.0,
        width: 320,
        height: 180,
    };
    let (yaw, pitch) = (35.0f32, -8.0f32);
    let shot = dir.path().join("view.png");
    let out = view(
        &display,
        dir.path(),
        &format!(
            "camera {}\norbit {yaw} {pitch}\nwait 2\nscreenshot {}\nquit\n",
            camera_flag(&start),
            shot.display()
        ),
        &[],
    );
    ok(&out, "pemlight view");
    let orbited = pemlight_viewer::orbit::orbit(&start, yaw.to_radians(), pitch.to_radians());
    let rendered = dir.path().join("render.png");
    let mut args = vec!["render"];
    args.extend_from_slice(&SCENE);
    let cam = camera_flag(&orbited);
    args.extend_from_slice(&[
        "--camera",
        &cam,
        "--out",
        rendered.to_str().unwrap(),
        "--quiet",
    ]);
    ok(&pemlight(&args, None), "pemlight render");

    let v = load(&shot.with_extension("exr"));
    let r = load(&rendered.with_extension("exr"));
    assert_eq!((v.width, v.height), (320, 180), "the screenshot's size");
    assert_same_frame(&r, &v, "viewer against render");
    // The orbit moved the camera: the frame of the start camera differs (the test can fail).
    let before = dir.path().join("before.png");
    let mut args = vec!["render"];
    args.extend_from_slice(&SCENE);
    let cam = camera_flag(&start);
    args.extend_from_slice(&[
        "--camera",
        &cam,
        "--out",
        before.to_str().unwrap(),
        "--quiet",
    ]);
    ok(&pemlight(&args, None), "pemlight render (start camera)");
    let b = load(&before.with_extension("exr"));
    let moved =
        pemlight_reference::compare::compare(&b, &v, None, ToneMapper::PbrNeutral, 0.0).unwrap();
    assert!(
        moved.flip > 10.0 * MAX_MEAN_FLIP,
        "the orbit changed nothing: FLIP {}",
        moved.flip
    );
}

/// An equirectangular test environment: a dim sky and a bright warm sun, different enough
/// from the built-in one that the swap shows.
fn write_environment(path: &Path) {
    let (w, h) = (128usize, 64usize);
    let mut img = RgbImage::filled(w, h, Rgb::ZERO);
    for y in 0..h {
        for x in 0..w {
            let up = 1.0 - y as f32 / h as f32;
            let mut c = Rgb::new(0.2, 0.25, 0.4) * up + Rgb::new(0.05, 0.04, 0.03);
            if (x as i32 - 40).abs() < 4 && (y as i32 - 20).abs() < 4 {
                c += Rgb::new(200.0, 150.0, 90.0);
            }
            *img.get_mut(x, y) = c;
        }
    }
    pemlight_core::image_io::write_exr(path, &img).unwrap();
}

/// An environment swap rebuilds the lights and PEMs on another thread while frames keep
/// coming; bad files show their error and keep the scene.
#[test]
fn an_environment_swap_keeps_frames_coming_and_bad_files_keep_the_scene() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let env = dir.path().join("sky.exr");
    write_environment(&env);
    let corrupt = dir.path().join("corrupt.hdr");
    std::fs::write(
        &corrupt,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 99999 +X 99999\n",
    )
    .unwrap();
    let unknown = dir.path().join("notes.txt");
    std::fs::write(&unknown, "hello").unwrap();
    let before = dir.path().join("before.png");
    let after = dir.path().join("after.png");
    let kept = dir.path().join("kept.png");
    let report_path = dir.path().join("report.json");
    let script = format!(
        "wait 3\nscreenshot {before}\nenv {env}\nwait-rebuild\nwait 2\nscreenshot {after}\n\
         env {corrupt}\nwait-rebuild\nopen {unknown}\nwait 2\nscreenshot {kept}\n\
         report {report}\nquit\n",
        before = before.display(),
        env = env.display(),
        after = after.display(),
        corrupt = corrupt.display(),
        kept = kept.display(),
        unknown = unknown.display(),
        report = report_path.display(),
    );
    let out = view(&display, dir.path(), &script, &[]);
    ok(&out, "pemlight view");
    let r = report(&report_path);
    let rebuilds = r["rebuilds"].as_array().unwrap();
    assert_eq!(rebuilds.len(), 2, "{r:#}");
    let swap = &rebuilds[0];
    assert!(swap["error"].is_null(), "{r:#}");
    let during = swap["frames_during"].as_u64().unwrap();
    eprintln!(
        "environment swap: {:.0} ms, {during} frames presented meanwhile",
        swap["ms"].as_f64().unwrap()
    );
    assert!(
        during > 0,
        "no frame was presented during the rebuild: {r:#}"
    );
    // The corrupt file failed with a message naming it; the scene was kept.
    let failed = &rebuilds[1];
    let msg = failed["error"].as_str().unwrap_or_default();
    assert!(msg.contains("corrupt.hdr"), "{r:#}");
    assert!(
        r["environment"].as_str().unwrap().contains("sky.exr"),
        "{r:#}"
    );
    let errors: Vec<&str> = r["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    assert!(
        errors
            .iter()
            .any(|e| e.contains("notes.txt") && e.contains("unsupported")),
        "{errors:?}"
    );
    assert!(
        errors.iter().any(|e| e.contains("corrupt.hdr")),
        "{errors:?}"
    );
    // The swap changed the picture; the failures did not.
    let (b, a, k) = (
        load(&before.with_extension("exr")),
        load(&after.with_extension("exr")),
        load(&kept.with_extension("exr")),
    );
    let changed =
        pemlight_reference::compare::compare(&b, &a, None, ToneMapper::PbrNeutral, 0.0).unwrap();
    assert!(
        changed.flip > 0.01,
        "the swap changed nothing: {}",
        changed.flip
    );
    assert_eq!(a.data, k.data, "a failed load changed the picture");
}

/// The window shows the frame and the panel: the capture of what is presented is no blank
/// image, the view (the window left of the panel, as the report gives it) is the tone-mapped
/// frame, and the panel is drawn beside it.
#[test]
fn the_window_draws_the_frame_and_the_panel() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let window = dir.path().join("window.png");
    let frame = dir.path().join("frame.png");
    let report_path = dir.path().join("report.json");
    let out = view(
        &display,
        dir.path(),
        &format!(
            "wait-refined\ncapture {}\nscreenshot {}\nreport {}\nquit\n",
            window.display(),
            frame.display(),
            report_path.display()
        ),
        &["--size", "640x360"],
    );
    ok(&out, "pemlight view");
    let r = report(&report_path);
    let v = view_of(&r);
    let w = image::open(&window)
        .expect("the capture is a PNG")
        .to_rgb8();
    let f = image::open(frame.with_extension("png")).unwrap().to_rgb8();
    assert_eq!(w.dimensions(), (640, 360));
    assert_eq!(f.dimensions(), (v.2, v.3), "the frame is the view's size");
    assert!(v.2 < 640 && v.2 >= 160, "{r:#}");
    let distinct = |img: &image::RgbImage| {
        img.pixels()
            .map(|p| p.0)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    };
    // A blank (or single-colour) window has one colour; the scene alone has thousands.
    assert!(distinct(&w) > 500, "window colours: {}", distinct(&w));
    assert!(distinct(&f) > 500, "frame colours: {}", distinct(&f));
    // The view is the tone-mapped frame (the same curve as the PNG), to within the
    // hardware sRGB encoder's step.
    let off = view_mismatch(&w, &f, v, None);
    assert!(off < v.2 * v.3 / 100, "{off} pixels differ from the frame");
    // The panel is drawn beside the view: the rest of the window is neither black nor the
    // frame.
    let mut panel = 0u32;
    for y in 0..360 {
        for x in v.2..640 {
            if w.get_pixel(x, y).0.iter().any(|&c| c > 8) {
                panel += 1;
            }
        }
    }
    assert!(
        panel > (640 - v.2) * 360 / 4,
        "the panel is not drawn ({panel} pixels)"
    );
    eprintln!(
        "viewer at 640x360 (view {}x{}): {:.1} ms per frame, passes {}",
        v.2,
        v.3,
        r["mean_frame_ms"].as_f64().unwrap(),
        r["mean_pass_ms"]
    );
}

/// The view rectangle of a report: (x, y, width, height).
fn view_of(r: &serde_json::Value) -> (u32, u32, u32, u32) {
    let g = |k: &str| r["view"][k].as_u64().unwrap() as u32;
    (g("x"), g("y"), g("width"), g("height"))
}

/// Pixels of the view `v` of the window capture `w` that differ from the frame PNG `f` by
/// more than one 8-bit step (the hardware sRGB encoder's rounding), leaving out `skip` (the
/// "panel" button over the view).
fn view_mismatch(
    w: &image::RgbImage,
    f: &image::RgbImage,
    v: (u32, u32, u32, u32),
    skip: Option<(u32, u32, u32, u32)>,
) -> u32 {
    let mut off = 0;
    for y in 0..v.3 {
        for x in 0..v.2 {
            let (wx, wy) = (v.0 + x, v.1 + y);
            if let Some((sx, sy, sw, sh)) = skip {
                if wx >= sx && wx < sx + sw && wy >= sy && wy < sy + sh {
                    continue;
                }
            }
            let (a, b) = (w.get_pixel(wx, wy).0, f.get_pixel(x, y).0);
            if (0..3).any(|k| (a[k] as i32 - b[k] as i32).abs() > 1) {
                off += 1;
            }
        }
    }
    off
}

/// The scene of the layout tests: the built-in knot alone (no ground, no background:
/// every pixel the knot does not cover is black) and cheap to draw at 1600×900 on lavapipe
/// (four unshadowed lights, one sample a pixel).
const SUBJECT: [&str; 10] = [
    "--no-ground",
    "--no-background",
    "--shadows",
    "none",
    "--lights",
    "4",
    "--face",
    "32",
    "--msaa",
    "1",
];

/// Where the subject lies in a frame: the bounding box (min x, min y, max x, max y) of its
/// pixels (any channel above zero) and their count.
fn subject_pixels(img: &RgbImage) -> ((usize, usize, usize, usize), usize) {
    let mut b = (usize::MAX, usize::MAX, 0, 0);
    let mut n = 0;
    for y in 0..img.height {
        for x in 0..img.width {
            if img.get(x, y).max_element() > 0.0 {
                n += 1;
                b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
            }
        }
    }
    (b, n)
}

/// The subject is inside the visible view at 640×360, 960×540 and 1600×900, panel open and
/// closed (and after an orbit): the frame is the view's size (the window left of the panel,
/// or all of it), the knot's pixels stay clear of the frame's edges (nothing of it is cut),
/// they are a good share of the frame (it is framed, not a speck), and the window shows the
/// frame there (nothing covers it but, with the panel hidden, its small button, under which
/// no pixel of the subject lies).
#[test]
fn the_subject_lies_inside_the_view_at_every_size_panel_open_and_closed() {
    let Some(display) = display() else { return };
    for (w, h) in [(640u32, 360u32), (960, 540), (1600, 900)] {
        let dir = tempfile::tempdir().unwrap();
        let f = |n: &str| dir.path().join(n).display().to_string();
        let script = format!(
            "wait-refined\nscreenshot {s0}\ncapture {c0}\nreport {r0}\n\
             orbit 120 10\nwait-refined\nscreenshot {s1}\ncapture {c1}\nreport {r1}\n\
             panel closed\nwait-refined\nscreenshot {s2}\ncapture {c2}\nreport {r2}\nquit\n",
            s0 = f("open.png"),
            c0 = f("open_window.png"),
            r0 = f("open.json"),
            s1 = f("orbit.png"),
            c1 = f("orbit_window.png"),
            r1 = f("orbit.json"),
            s2 = f("closed.png"),
            c2 = f("closed_window.png"),
            r2 = f("closed.json"),
        );
        let size = format!("{w}x{h}");
        let script_path = dir.path().join("script.txt");
        std::fs::write(&script_path, &script).unwrap();
        let mut args = vec!["view", "--size", &size];
        args.extend_from_slice(&SUBJECT);
        args.extend_from_slice(&["--script", script_path.to_str().unwrap()]);
        let out = pemlight(&args, Some(&display));
        ok(&out, &format!("pemlight view at {size}"));
        for state in ["open", "orbit", "closed"] {
            let r = report(&dir.path().join(format!("{state}.json")));
            let v = view_of(&r);
            let shown = r["panel"]["shown"].as_bool().unwrap();
            assert_eq!(shown, state != "closed", "{state} at {size}: {r:#}");
            assert_eq!((v.0, v.1, v.3), (0, 0, h), "{state} at {size}");
            if shown {
                let panel = r["panel"]["width"].as_f64().unwrap() as u32;
                assert!(
                    v.2 + panel <= w + 1 && v.2 + panel + 1 >= w,
                    "{state}: {r:#}"
                );
            } else {
                assert_eq!(v.2, w, "{state} at {size}");
            }
            let frame = load(&dir.path().join(format!("{state}.exr")));
            assert_eq!((frame.width as u32, frame.height as u32), (v.2, v.3));
            let (b, n) = subject_pixels(&frame);
            let (fw, fh) = (frame.width, frame.height);
            eprintln!(
                "{size} {state}: view {}x{}, subject {n} pixels in x {}..={}, y {}..={}",
                v.2, v.3, b.0, b.2, b.1, b.3
            );
            assert!(
                n * 20 > fw * fh,
                "{state} at {size}: the subject covers {n} of {} pixels",
                fw * fh
            );
            assert!(
                b.0 >= 1 && b.1 >= 1 && b.2 + 2 <= fw && b.3 + 2 <= fh,
                "{state} at {size}: the subject touches the view's edge: {b:?} in {fw}x{fh}"
            );
            let window = image::open(dir.path().join(format!("{state}_window.png")))
                .unwrap()
                .to_rgb8();
            let png = image::open(dir.path().join(format!("{state}.png")))
                .unwrap()
                .to_rgb8();
            assert_eq!(window.dimensions(), (w, h));
            let overlay = (!shown).then(|| {
                let g = |k: &str| r["overlay"][k].as_u64().unwrap() as u32;
                (g("x"), g("y"), g("width"), g("height"))
            });
            if let Some((ox, oy, ow, oh)) = overlay {
                assert!(
                    ox + ow <= w && oy + oh <= h && ow * oh < w * h / 50,
                    "{r:#}"
                );
                for y in oy..oy + oh {
                    for x in ox..ox + ow {
                        assert!(
                            frame.get(x as usize, y as usize).max_element() == 0.0,
                            "{size}: the subject lies under the panel button at ({x}, {y})"
                        );
                    }
                }
            }
            let off = view_mismatch(&window, &png, v, overlay);
            assert!(
                off < v.2 * v.3 / 100,
                "{state} at {size}: {off} pixels of the view are not the frame"
            );
        }
    }
}

/// A window too small for the panel beside a view hides the panel and says so (on stderr
/// and in the messages), `panel open` cannot show it there, and the view is the whole
/// window; nothing fails or panics.
#[test]
fn a_window_too_small_for_the_panel_hides_it_and_says_so() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let report_path = dir.path().join("report.json");
    let shot = dir.path().join("shot.png");
    let script = format!(
        "wait 2\npanel open\nwait 2\nscreenshot {}\nreport {}\nquit\n",
        shot.display(),
        report_path.display()
    );
    let out = view(&display, dir.path(), &script, &["--size", "300x200"]);
    ok(&out, "pemlight view at 300x200");
    let r = report(&report_path);
    assert_eq!(r["panel"]["too_small"], true, "{r:#}");
    assert_eq!(r["panel"]["shown"], false, "{r:#}");
    assert_eq!(view_of(&r), (0, 0, 300, 200), "{r:#}");
    let said = r["messages"]
        .as_array()
        .unwrap()
        .iter()
        .any(|m| m.as_str().unwrap().contains("too small for the panel"));
    assert!(said, "{r:#}");
    assert!(stderr_text(&out).contains("too small for the panel"));
    assert!(r["errors"].as_array().unwrap().is_empty(), "{r:#}");
    let frame = load(&shot.with_extension("exr"));
    assert_eq!((frame.width, frame.height), (300, 200));
}

fn stderr_text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The viewer records a camera turntable of its view as a GIF (a script's `record`, the
/// panel's button): one frame per 1/fps of the revolution at the view's size, the first the
/// view itself, frames differing as the camera turns; the camera is back where it was
/// afterwards. A recording into a folder that cannot hold files fails with a message naming
/// it, leaves nothing and keeps the viewer running.
#[test]
fn the_viewer_records_a_turntable() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("spin.gif");
    let before = dir.path().join("before.png");
    let after = dir.path().join("after.png");
    let report_path = dir.path().join("report.json");
    let script = format!(
        "wait-refined\nscreenshot {before}\nrecord {gif} camera 1 4\n\
         record /proc/pemlight-spin.gif camera 1 4\nwait-refined\nscreenshot {after}\n\
         report {r}\nquit\n",
        before = before.display(),
        gif = gif.display(),
        after = after.display(),
        r = report_path.display(),
    );
    let out = view(&display, dir.path(), &script, &[]);
    ok(&out, "pemlight view (record)");
    let r = report(&report_path);
    let errors: Vec<&str> = r["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("/proc/pemlight-spin.gif"), "{errors:?}");
    assert!(!Path::new("/proc/pemlight-spin.gif").exists());
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options
        .read_info(std::fs::File::open(&gif).unwrap())
        .unwrap();
    let v = view_of(&r);
    assert_eq!((d.width() as u32, d.height() as u32), (v.2, v.3));
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        frames.push(f.buffer.to_vec());
    }
    assert_eq!(frames.len(), 4);
    let first = image::open(before.with_extension("png"))
        .unwrap()
        .to_rgba8();
    let steps = |a: &[u8], b: &[u8]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (*x as i32 - *y as i32).unsigned_abs() as f64)
            .sum::<f64>()
            / a.len() as f64
    };
    // Frame 0 is the view (GIF quantisation: a few steps, see video_cli.rs); a quarter
    // turn later the picture differs by far more.
    let (same, turned) = (
        steps(&frames[0], first.as_raw()),
        steps(&frames[1], &frames[0]),
    );
    eprintln!("recorded frame 0 against the view: {same:.2} steps; frame 1 against 0: {turned:.2}");
    assert!(same <= 3.0, "{same}");
    assert!(turned > 6.0, "{turned}");
    let back = image::open(after.with_extension("png")).unwrap().to_rgba8();
    assert_eq!(
        back.as_raw(),
        first.as_raw(),
        "the camera did not come back"
    );
}

/// The interaction frame interval and the time to full quality while orbiting (`--ignored`:
/// a measurement, printed, never asserted): ten scripted orbit steps, then still until full
/// quality. `PEMLIGHT_ORBIT_FLAGS` replaces the scene flags (default `--size 640x360 --lights
/// 16 --shadow-map 256`); the default scene's two full frames take longer on lavapipe than a
/// run may here ([`RUN_TIMEOUT_S`]), so the README measures it with `pemlight view --script`.
#[test]
#[ignore]
fn orbiting_reports_the_frame_interval_and_the_time_to_full_quality() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let report_path = dir.path().join("report.json");
    let mut script = String::from("wait-refined\n");
    for _ in 0..10 {
        // One orbit step per frame, as a drag moves the camera between frames.
        script += "orbit 6 0\nwait 1\n";
    }
    script += &format!("wait-refined\nreport {}\nquit\n", report_path.display());
    let flags = std::env::var("PEMLIGHT_ORBIT_FLAGS")
        .unwrap_or_else(|_| "--size 640x360 --lights 16 --shadow-map 256".to_string());
    let script_path = dir.path().join("script.txt");
    std::fs::write(&script_path, script).unwrap();
    let mut args = vec!["view"];
    args.extend(flags.split_whitespace());
    args.extend_from_slice(&["--script", script_path.to_str().unwrap()]);
    let out = pemlight(&args, Some(&display));
    ok(&out, "pemlight view (orbit)");
    let r = report(&report_path);
    print_orbit(&r);
}

/// Prints the presented frames of an orbit report: the interval between frames drawn while
/// the view moved, and the time from the last moving frame to the first full-quality one.
fn print_orbit(r: &serde_json::Value) {
    let frames = r["presented"].as_array().unwrap();
    let drawn: Vec<(f64, f64, String)> = frames
        .iter()
        .filter(|f| f["drawn"].as_bool().unwrap())
        .map(|f| {
            (
                f["t_ms"].as_f64().unwrap(),
                f["scale"].as_f64().unwrap(),
                f["shadows"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let moving: Vec<&(f64, f64, String)> = drawn.iter().skip(1).take(10).collect();
    let gaps: Vec<f64> = moving.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let last = moving.last().map_or(0.0, |m| m.0);
    let full = drawn
        .iter()
        .find(|d| d.0 > last && d.1 >= 1.0 && d.2 == "render")
        .map_or(f64::NAN, |d| d.0);
    eprintln!(
        "orbit: {} frames drawn while moving, at scales {:?} ({:?}); interval between them          {:.0}..{:.0} ms (mean {:.0}); full quality {:.0} ms after the last moving frame",
        moving.len(),
        moving.iter().map(|m| m.1).collect::<Vec<_>>(),
        moving.iter().map(|m| m.2.as_str()).collect::<Vec<_>>(),
        gaps.iter().copied().fold(f64::INFINITY, f64::min),
        gaps.iter().copied().fold(0.0, f64::max),
        gaps.iter().sum::<f64>() / gaps.len().max(1) as f64,
        full - last
    );
}

/// Mean FLIP between the viewer's screenshot of an animated scene at a scripted time and the
/// frame `pemlight render --frames` draws at that time, for the same reason as
/// [`MAX_MEAN_FLIP`]: both pose the same meshes with the same code (`Scene::pose`, then
/// `Renderer::apply_motion`: GPU skinning, uploaded sequence frames) at the same `f32` time
/// on the same device, so they should be identical but for last-bit rounding.
const MAX_ANIMATED_FLIP: f64 = 1e-3;

/// Mean FLIP between the viewer's turned scene and `render --env-rotate` of a quarter turn
/// while the figure is posed: the argument of `crates/viewer/tests/env_rotation.rs` (the
/// lookups agree exactly for a quarter turn; the median cut of the permuted cube and the
/// shadow maps' texel grids differ, moving soft shadow edges by a fraction of a penumbra).
/// Measured 0.0087 on lavapipe for CesiumMan at 320×180; 0.02 leaves a factor of two, and the
/// quarter turn itself changes the frame by 0.10 (checked below to exceed twice this).
const MAX_ROTATED_FLIP: f64 = 0.02;

/// Smallest mean FLIP that counts as "the picture changed" between two times of an
/// animation: ten times the agreement tolerance, far below what a walking figure's moved
/// legs and shadow give on this 320×180 frame.
const MIN_CHANGE_FLIP: f64 = 10.0 * MAX_ANIMATED_FLIP;

fn flip(a: &RgbImage, b: &RgbImage) -> f64 {
    pemlight_reference::compare::compare(a, b, None, ToneMapper::PbrNeutral, 0.0)
        .unwrap()
        .flip
}

/// `pemlight render` of the shared scene flags plus `extra`.
fn render(extra: &[&str], what: &str) {
    let mut args = vec!["render"];
    args.extend_from_slice(&SCENE);
    args.extend_from_slice(extra);
    args.push("--quiet");
    ok(&pemlight(&args, None), what);
}

/// A skinned figure at scripted times is the frame `pemlight render --frames` draws at those
/// times (GPU skinning in both); two times differ, so the figure moves; the environment
/// rotation turns the posed figure with the scene (the frame of `--env-rotate`); `play` poses
/// it again on every frame until `pause`.
#[test]
fn a_skinned_figure_plays_as_render_draws_it() {
    let Some(data) = pemlight_core::test_data::require(
        "pemlight::view_xvfb::a_skinned_figure_plays_as_render_draws_it",
        &["mesh/CesiumMan.glb"],
    ) else {
        return;
    };
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mesh = data.join("mesh/CesiumMan.glb");
    let mesh = mesh.to_str().unwrap();
    // Both load the scene at 0.5 s (so that the camera framing the figure is the same), and
    // render frames at 0.5 and 0.75 s.
    let flags = ["--mesh", mesh, "--time", "0.5"];
    let out = dir.path().join("r_%d.png");
    let mut args = flags.to_vec();
    args.extend_from_slice(&[
        "--frames",
        "2",
        "--fps",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    render(&args, "pemlight render --frames 2");
    let turned = dir.path().join("t_%d.png");
    let mut args = flags.to_vec();
    args.extend_from_slice(&[
        "--env-rotate",
        "90",
        "--frames",
        "2",
        "--fps",
        "4",
        "--out",
        turned.to_str().unwrap(),
    ]);
    render(&args, "pemlight render --env-rotate 90 --frames 2");

    let shot = |n: &str| dir.path().join(n);
    let report_path = dir.path().join("report.json");
    let script = format!(
        "time 0.5\nwait 2\nscreenshot {a}\ntime 0.75\nwait 2\nscreenshot {b}\n\
         set env-rotate 90\nwait 2\nscreenshot {c}\nset env-rotate 0\nplay\nwait 20\npause\n\
         wait 2\nscreenshot {d}\nreport {r}\nquit\n",
        a = shot("a.png").display(),
        b = shot("b.png").display(),
        c = shot("c.png").display(),
        d = shot("d.png").display(),
        r = report_path.display(),
    );
    let out = view(&display, dir.path(), &script, &flags);
    ok(&out, "pemlight view (CesiumMan)");
    let exr = |n: &str| load(&dir.path().join(n));
    let (a, b, c, d) = (exr("a.exr"), exr("b.exr"), exr("c.exr"), exr("d.exr"));
    let (r0, r1, t1) = (exr("r_0.exr"), exr("r_1.exr"), exr("t_1.exr"));
    let (fa, fb, fc) = (flip(&r0, &a), flip(&r1, &b), flip(&t1, &c));
    let (moved, turned_off, played) = (flip(&a, &b), flip(&r1, &c), flip(&b, &d));
    eprintln!(
        "CesiumMan: viewer against render at 0.5 s {fa:.2e}, 0.75 s {fb:.2e}, turned {fc:.2e}; \
         0.5 s against 0.75 s {moved:.3}; turned against unturned {turned_off:.3}; \
         after playing {played:.3}"
    );
    assert!(fa <= MAX_ANIMATED_FLIP, "at 0.5 s: FLIP {fa}");
    assert!(fb <= MAX_ANIMATED_FLIP, "at 0.75 s: FLIP {fb}");
    assert!(moved > MIN_CHANGE_FLIP, "the figure did not move: {moved}");
    assert!(fc <= MAX_ROTATED_FLIP, "turned at 0.75 s: FLIP {fc}");
    assert!(
        turned_off > 2.0 * MAX_ROTATED_FLIP,
        "the rotation changed nothing: {turned_off}"
    );
    let r = report(&report_path);
    let p = &r["playback"];
    assert_eq!(p["moves"], true, "{r:#}");
    assert_eq!(p["playing"], false, "{r:#}");
    assert!(p["animation"].is_string(), "{r:#}");
    // Posed at the start, at 0.75 s, turned, and on each of the 20 frames played (the first
    // of which also unturns it): the pose follows every frame while playing.
    let poses = p["poses"].as_u64().unwrap();
    assert!(poses >= 23, "posed on {poses} frames: {r:#}");
    // The clock ran (wall clock, so where it stopped varies; it wraps over the walk).
    let t = p["time_s"].as_f64().unwrap();
    let away = (t - 0.75).abs();
    assert!(away > 1e-3, "the clock did not run: {r:#}");
    if away > 0.2 {
        assert!(
            played > MIN_CHANGE_FLIP,
            "playing moved nothing: {played} (t = {t} s)"
        );
    } else {
        eprintln!("the clock stopped {away:.3} s from 0.75 s: the picture is not compared");
    }
    assert!(r["errors"].as_array().unwrap().is_empty(), "{r:#}");
}

/// Writes a box of half-size `h` centred at `c` as an OBJ file (8 vertices, 12 triangles).
fn write_box_obj(path: &Path, c: glam::Vec3, h: f32) {
    let mut text = String::new();
    for i in 0..8 {
        let s = |b: usize| if i & b == 0 { -h } else { h };
        text += &format!("v {} {} {}\n", c.x + s(1), c.y + s(2), c.z + s(4));
    }
    // Outward, counter-clockwise: -x, +x, -y, +y, -z, +z.
    for f in [
        [1, 5, 7, 3],
        [2, 4, 8, 6],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 3, 4, 2],
        [5, 6, 8, 7],
    ] {
        text += &format!(
            "f {} {} {}\nf {} {} {}\n",
            f[0], f[1], f[2], f[0], f[2], f[3]
        );
    }
    std::fs::write(path, text).unwrap();
}

/// An OBJ sequence of three frames (a box moving to the right) plays in the viewer: the
/// frames at scripted times are the frames of `pemlight render --frames`, two times give
/// different pictures, the sequence rate changes which frame a time shows, and `play` moves
/// the clock.
#[test]
fn an_obj_sequence_plays_in_the_viewer() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("frames");
    std::fs::create_dir(&seq).unwrap();
    for k in 0..3 {
        let c = glam::Vec3::new(-0.4 + 0.4 * k as f32, 0.3, 0.0);
        write_box_obj(&seq.join(format!("box_{k:03}.obj")), c, 0.3);
    }
    let flags = ["--mesh", seq.to_str().unwrap(), "--sequence-fps", "2"];
    let out = dir.path().join("r_%d.png");
    let mut args = flags.to_vec();
    args.extend_from_slice(&[
        "--frames",
        "2",
        "--fps",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    render(&args, "pemlight render of the sequence");
    let shot = |n: &str| dir.path().join(n);
    let report_path = dir.path().join("report.json");
    let script = format!(
        "wait 2\nscreenshot {a}\ntime 0.5\nwait 2\nscreenshot {b}\nset sequence-fps 4\n\
         wait 2\nscreenshot {c}\nplay\nwait 10\npause\nreport {r}\nquit\n",
        a = shot("a.png").display(),
        b = shot("b.png").display(),
        c = shot("c.png").display(),
        r = report_path.display(),
    );
    let out = view(&display, dir.path(), &script, &flags);
    ok(&out, "pemlight view (sequence)");
    let exr = |n: &str| load(&dir.path().join(n));
    let (a, b, c) = (exr("a.exr"), exr("b.exr"), exr("c.exr"));
    let (r0, r1) = (exr("r_0.exr"), exr("r_1.exr"));
    let (fa, fb) = (flip(&r0, &a), flip(&r1, &b));
    let (moved, faster) = (flip(&a, &b), flip(&b, &c));
    eprintln!(
        "sequence: viewer against render frame 0 {fa:.2e}, frame 1 {fb:.2e}; frame 0 against 1 \
         {moved:.3}; 2 fps against 4 fps at 0.5 s {faster:.3}"
    );
    assert!(fa <= MAX_ANIMATED_FLIP, "frame 0: FLIP {fa}");
    assert!(fb <= MAX_ANIMATED_FLIP, "frame 1: FLIP {fb}");
    assert!(
        moved > MIN_CHANGE_FLIP,
        "the sequence did not move: {moved}"
    );
    assert!(
        faster > MIN_CHANGE_FLIP,
        "the rate changed nothing: {faster}"
    );
    let r = report(&report_path);
    let p = &r["playback"];
    assert_eq!(p["sequence_fps"].as_f64(), Some(4.0), "{r:#}");
    assert!(p["poses"].as_u64().unwrap() >= 10, "{r:#}");
    assert!(
        (p["time_s"].as_f64().unwrap() - 0.5).abs() > 1e-3,
        "the clock did not run: {r:#}"
    );
    assert!(r["errors"].as_array().unwrap().is_empty(), "{r:#}");
}

/// `drop FILE` does what dropping the file on the window does: a valid mesh replaces the
/// scene (the next screenshot differs), a corrupt mesh or environment shows its error naming
/// the file in the window's messages and keeps the scene; so does a missing sequence folder.
#[test]
fn dropped_meshes_replace_the_scene_and_corrupt_ones_keep_it() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("box.obj");
    write_box_obj(&good, glam::Vec3::new(0.0, 0.4, 0.0), 0.4);
    let garbage = dir.path().join("garbage.obj");
    std::fs::write(&garbage, b"v 1 2 zz\nf 1 2 99\n\xff\xfe\x00junk").unwrap();
    let bad_env = dir.path().join("noise.hdr");
    std::fs::write(&bad_env, [0x5a_u8; 300]).unwrap();
    let shot = |n: &str| dir.path().join(n);
    let report_path = dir.path().join("report.json");
    let script = format!(
        "wait 2\nscreenshot {a}\ndrop {good}\nwait-rebuild\nwait 2\nscreenshot {b}\n\
         drop {garbage}\nwait-rebuild\ndrop {bad_env}\nwait-rebuild\nwait 2\nscreenshot {c}\n\
         report {r}\nquit\n",
        a = shot("a.png").display(),
        b = shot("b.png").display(),
        c = shot("c.png").display(),
        good = good.display(),
        garbage = garbage.display(),
        bad_env = bad_env.display(),
        r = report_path.display(),
    );
    let out = view(&display, dir.path(), &script, &[]);
    ok(&out, "pemlight view (drops)");
    let exr = |n: &str| load(&dir.path().join(n));
    let (a, b, c) = (exr("a.exr"), exr("b.exr"), exr("c.exr"));
    let replaced = flip(&a, &b);
    eprintln!("dropping a box on the built-in scene: FLIP {replaced:.3}");
    assert!(
        replaced > 0.01,
        "the dropped mesh changed nothing: {replaced}"
    );
    assert_eq!(b.data, c.data, "a corrupt drop changed the picture");
    let r = report(&report_path);
    let messages: Vec<&str> = r["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    let errors: Vec<&str> = r["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    for name in ["garbage.obj", "noise.hdr"] {
        assert!(
            errors.iter().any(|e| e.contains(name)),
            "no error names {name}: {errors:?}"
        );
        assert!(
            messages
                .iter()
                .any(|m| m.contains(name) && m.contains("kept")),
            "the window does not say {name} failed and the scene was kept: {messages:?}"
        );
    }
    assert_eq!(errors.len(), 2, "{errors:?}");
    let rebuilds = r["rebuilds"].as_array().unwrap();
    assert_eq!(rebuilds.len(), 3, "{r:#}");
    assert!(rebuilds[0]["error"].is_null(), "{r:#}");
}

/// Materials live: a script turns the knot into a glTF material and edits it, makes an
/// edit and undoes it, edits the ground (the paper's model), orbits and saves the scene;
/// `pemlight render --scene SAVED` with no other flag draws the viewer's screenshot, and
/// the undone edit is not in it. The frame of the scene before the edits differs (the test
/// can fail).
#[test]
fn a_saved_scene_renders_as_the_view_after_material_edits_and_undo() {
    let Some(display) = display() else { return };
    let dir = tempfile::tempdir().unwrap();
    let saved = dir.path().join("saved.toml");
    let shot = dir.path().join("view.png");
    let out = view(
        &display,
        dir.path(),
        &format!(
            "set roughness 0 0.3\nset metallic 0 1\nset base-color 0 0.9,0.6,0.2\n\
             set roughness 0 0.9\nundo\nset kd 1 0.2,0.3,0.4\norbit 25 -6\nwait 2\n\
             save-scene {}\nscreenshot {}\nquit\n",
            saved.display(),
            shot.display()
        ),
        &[],
    );
    ok(&out, "pemlight view");
    let text = std::fs::read_to_string(&saved).expect("the saved scene");
    let doc: toml::Table = text.parse().expect("the saved scene is TOML");
    let parts = doc["part"].as_array().expect("[[part]] tables");
    let knot = parts[0]["material"].as_table().unwrap();
    assert_eq!(knot["model"].as_str(), Some("gltf"));
    // The undone roughness (0.9) is not saved; the one before it is.
    assert_eq!(knot["roughness"].as_float().map(|r| r as f32), Some(0.3));
    assert_eq!(knot["metallic"].as_float().map(|r| r as f32), Some(1.0));

    let rendered = dir.path().join("render.png");
    ok(
        &pemlight(
            &[
                "render",
                "--scene",
                saved.to_str().unwrap(),
                "--out",
                rendered.to_str().unwrap(),
                "--quiet",
            ],
            None,
        ),
        "pemlight render --scene SAVED",
    );
    let v = load(&shot.with_extension("exr"));
    let r = load(&rendered.with_extension("exr"));
    assert_same_frame(&r, &v, "viewer against render --scene SAVED");

    // The same camera without the material edits: another picture.
    let plain = dir.path().join("plain.toml");
    let without: String = text
        .split("[[part]]")
        .next()
        .expect("the text before the parts")
        .to_string();
    std::fs::write(&plain, without).unwrap();
    let before = dir.path().join("plain.png");
    ok(
        &pemlight(
            &[
                "render",
                "--scene",
                plain.to_str().unwrap(),
                "--out",
                before.to_str().unwrap(),
                "--quiet",
            ],
            None,
        ),
        "pemlight render --scene (no parts)",
    );
    let b = load(&before.with_extension("exr"));
    let edited =
        pemlight_reference::compare::compare(&b, &v, None, ToneMapper::PbrNeutral, 0.0).unwrap();
    assert!(
        edited.flip > 10.0 * MAX_MEAN_FLIP,
        "the material edits changed nothing: FLIP {}",
        edited.flip
    );
}
