//! `pemlight render`: the real-time renderer (Knuth et al. 2014; `pemlight_gpu::render`) on
//! the scene of the shared scene flags, writing a linear OpenEXR and a tone-mapped PNG per
//! frame.
//!
//! `--out` names the PNG or the EXR; the other is written beside it with the other
//! extension. With `--frames K` (K > 1) `--out` must be a pattern with one `%d` or `%0Nd`
//! (`seq_%04d.png`) that takes the frame index 0..K; frame k shows the scene at time
//! `--time + k / --fps`. Nothing is rebuilt between frames (not the PEMs, not the lights):
//! every frame applies the scene's motion at its time (`Scene::pose`, then
//! `Renderer::apply_motion`, which the viewer uses too): the built-in scene's knot uploads
//! its deformed vertices; a scene file's glTF animation (`--animation NAME|INDEX`, the first
//! by default) poses its skinned, morphed or animated meshes on the GPU (joint matrices and
//! morph weights are all that is uploaded); a mesh sequence (a folder or a `%d` pattern of
//! OBJ/PLY frames, `--sequence-fps`) uploads its frame's vertices. The shadow maps are
//! refitted to the moved meshes every frame.
//!
//! `--out` may also name a video, `.gif` (animated GIF, written by a crate: no external tool)
//! or `.mp4` (H.264 through an installed ffmpeg, checked before anything is rendered): every
//! frame is streamed into it as it is rendered ([`pemlight_core::video`]), and nothing is at
//! `--out` until the video is complete. `--turntable SECONDS` turns the camera about the
//! subject (`--turntable-mode environment`: the environment about +Y) once in SECONDS
//! ([`pemlight_viewer::turntable`]), over `SECONDS × --fps` frames unless `--frames` says
//! otherwise; the scene's animation plays along.
//!
//! `--json` writes the render statistics (`RenderStats`: adapter and backend, N, resolution,
//! triangles, per-pass times from GPU timestamps where the device has them, else labelled
//! wall-clock times, and bytes per resource category), plus the time spent building the
//! lights and PEMs and the files written.
//!
//! Every check that can fail on input (flags, output folders, the scene, the environment,
//! the device's limits) runs before the first frame, so a bad request leaves no output.

use super::common::{check_output_dir, write_json, Step};
use super::info::BackendArg;
use crate::scene_args::SceneArgs;
use anyhow::{bail, Context};
use pemlight_core::env::load_environment;
use pemlight_core::image_io::write_image_pair;
use pemlight_core::scene::file::MAX_TIME_S;
use pemlight_core::scene::{MeshUpdate, RenderSettings, Scene};
use pemlight_core::video::{VideoFormat, VideoSpec, VideoWriter};
use pemlight_gpu::context::{ContextOptions, GpuContext};
use pemlight_gpu::render::{FrameTotals, Lighting, Renderer, RendererOptions, ShadowStrategy};
use pemlight_gpu::PemFormat;
use pemlight_viewer::turntable::{Turntable, TurntableMode, MAX_TURNTABLE_S};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Most `--frames` of one sequence: 11.6 hours at 24 frames per second, more than any
/// sequence's file names or disk want; a larger count is a typo.
pub const MAX_FRAMES: usize = 1_000_000;

/// Most `--fps`: the animation's time steps stay above `f32` rounding of its times.
pub const MAX_FPS: f32 = 1000.0;

#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output image, `.png` or `.exr`; the other format is written beside it. With
    /// `--frames` > 1, a pattern with `%d` or `%0Nd` for the frame index (`seq_%04d.png`).
    /// Or a video of all the frames: `.gif` (animated GIF) or `.mp4` (H.264, needs ffmpeg).
    #[arg(long, default_value = "render.png", value_name = "FILE")]
    pub out: PathBuf,
    /// Number of frames to render (a sequence of the scene over time). Default: 1, or a
    /// turntable's SECONDS × --fps.
    #[arg(long, value_name = "K")]
    pub frames: Option<usize>,
    /// A turntable: one revolution in SECONDS (of the camera about the subject, or of the
    /// environment, `--turntable-mode`), frame k at k / --fps seconds.
    #[arg(long, value_name = "SECONDS")]
    pub turntable: Option<f32>,
    /// What turns in a turntable: `camera` (the default) or `environment`.
    #[arg(long, default_value = "camera", value_name = "MODE")]
    pub turntable_mode: TurntableMode,
    /// Frames per second of a sequence: frame k shows time `--time + k / fps`.
    #[arg(long, default_value_t = 24.0, value_name = "F")]
    pub fps: f32,
    /// Write the render statistics as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// How the N shadow depth views are rendered: `atlas` (tiles of a few large pages, one
    /// instanced draw per mesh and page; the default, the faster in the benchmark) or
    /// `per-layer` (one render pass per shadow map).
    #[arg(long, default_value = "atlas", value_name = "S", value_parser = parse_strategy)]
    pub shadow_strategy: ShadowStrategy,
    /// PEM texture format: `f16` (rgba16float, the default) or `f32` (rgba32float).
    #[arg(long, default_value = "f16", value_name = "F", value_parser = parse_pem_format)]
    pub pem_format: PemFormat,
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_strategy(s: &str) -> Result<ShadowStrategy, String> {
    s.parse()
        .map_err(|e: pemlight_gpu::render::RenderError| e.to_string())
}

fn parse_pem_format(s: &str) -> Result<PemFormat, String> {
    s.parse().map_err(|e: pemlight_gpu::GpuError| e.to_string())
}

/// The output pattern of `--out`: the text before and after one `%d` / `%0Nd`, and the
/// zero-padded width.
#[derive(Clone, Debug, PartialEq, Eq)]
struct OutPattern {
    head: String,
    tail: String,
    width: usize,
}

/// Finds one `%d` or `%0Nd` in `s` (`%%` is a literal `%`); `Ok(None)` when there is none,
/// `Err` for a second placeholder or a malformed one.
fn parse_pattern(s: &str) -> Result<Option<OutPattern>, String> {
    let mut found: Option<OutPattern> = None;
    let mut head = String::new();
    let mut chars = s.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        if c != '%' {
            if let Some(p) = found.as_mut() {
                p.tail.push(c);
            } else {
                head.push(c);
            }
            continue;
        }
        if chars.peek().map(|&(_, n)| n) == Some('%') {
            chars.next();
            match found.as_mut() {
                Some(p) => p.tail.push('%'),
                None => head.push('%'),
            }
            continue;
        }
        let rest = &s[i + 1..];
        let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
        if !rest[digits.len()..].starts_with('d') {
            return Err(format!(
                "'%' at byte {i} is not %d or %0Nd (write %% for a literal %)"
            ));
        }
        if found.is_some() {
            return Err("more than one %d".into());
        }
        let width = if digits.is_empty() {
            0
        } else if digits.starts_with('0') {
            digits.parse().map_err(|_| format!("bad width {digits}"))?
        } else {
            return Err(format!("%{digits}d pads with spaces; write %0{digits}d"));
        };
        for _ in 0..digits.len() + 1 {
            chars.next();
        }
        found = Some(OutPattern {
            head: std::mem::take(&mut head),
            tail: String::new(),
            width,
        });
    }
    Ok(found)
}

/// The PNG and EXR paths of frame `k`.
fn frame_paths(out: &Path, pattern: &Option<OutPattern>, k: usize) -> (PathBuf, PathBuf) {
    let path = match pattern {
        Some(p) => PathBuf::from(format!("{}{:0w$}{}", p.head, k, p.tail, w = p.width)),
        None => out.to_path_buf(),
    };
    (path.with_extension("png"), path.with_extension("exr"))
}

/// What `--out` names.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Output {
    /// A PNG and its EXR per frame (a pattern for more than one frame).
    Images(Option<OutPattern>),
    /// One video of every frame.
    Video(VideoFormat),
}

/// The number of frames: `--frames`, else a turntable's seconds × fps, else 1.
fn frame_count(args: &RenderArgs) -> usize {
    match (args.frames, args.turntable) {
        (Some(k), _) => k,
        (None, Some(s)) if s.is_finite() && s > 0.0 => {
            pemlight_viewer::turntable::frame_count(s, args.fps)
        }
        _ => 1,
    }
}

/// Checks the flags of the render itself (the scene flags are checked by
/// `SceneArgs::resolve`); returns what `--out` names.
fn check_args(args: &RenderArgs) -> anyhow::Result<Output> {
    let video = VideoFormat::of(&args.out);
    let ext = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if video.is_none() && !matches!(ext.as_deref(), Some("png" | "exr")) {
        bail!(
            "--out {}: name a .png or .exr file (both are written, one beside the other), or              a .gif or .mp4 video",
            args.out.display()
        );
    }
    if let Some(s) = args.turntable {
        if !(s.is_finite() && s > 0.0 && s <= MAX_TURNTABLE_S) {
            bail!("--turntable {s}: one revolution takes a time in (0, {MAX_TURNTABLE_S}] s");
        }
    }
    let frames = frame_count(args);
    if frames == 0 {
        bail!("--frames 0: render at least one frame");
    }
    if frames > MAX_FRAMES {
        bail!("--frames {frames}: at most {MAX_FRAMES} frames in one sequence");
    }
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= MAX_FPS) {
        bail!(
            "--fps {}: must be a positive number of frames per second, at most {MAX_FPS}",
            args.fps
        );
    }
    let t0 = args.scene.time.unwrap_or(0.0);
    if !(t0.is_finite() && t0.abs() <= MAX_TIME_S) {
        bail!("--time {t0}: must be finite and within ±{MAX_TIME_S} s");
    }
    let t_end = t0 as f64 + (frames - 1) as f64 / args.fps as f64;
    if t_end.abs() > MAX_TIME_S as f64 {
        bail!(
            "--frames {frames} at --fps {}: the last frame's time {t_end} s is beyond the \
             animation's ±{MAX_TIME_S} s",
            args.fps
        );
    }
    if let Some(format) = video {
        check_output_dir(&args.out, "--out")?;
        if format == VideoFormat::Mp4 {
            // Before the scene and the device: a missing ffmpeg costs no work.
            pemlight_core::video::ffmpeg_h264().map_err(|reason| {
                pemlight_core::video::VideoError::NoFfmpeg {
                    path: args.out.clone(),
                    reason,
                }
            })?;
        }
        if let Some(p) = &args.json {
            check_output_dir(p, "--json")?;
        }
        return Ok(Output::Video(format));
    }
    let text = args.out.to_string_lossy();
    let pattern = parse_pattern(&text).map_err(|e| anyhow::anyhow!("--out {text}: {e}"))?;
    if frames > 1 && pattern.is_none() {
        bail!(
            "--out {text}: with {frames} frames name a pattern with %d or %0Nd for the frame \
             index, such as seq_%04d.png, or a .gif or .mp4 video"
        );
    }
    // Every frame goes into one folder that must exist (`check_output_dir`'s rule): a frame
    // index in a folder name would need folders made on the way.
    if let Some(p) = &pattern {
        if p.tail.contains('/') || p.tail.contains(std::path::MAIN_SEPARATOR) {
            bail!(
                "--out {text}: the frame index must be in the file name, not in a folder \
                 (pemlight does not create folders)"
            );
        }
    }
    let (png, _) = frame_paths(&args.out, &pattern, 0);
    check_output_dir(&png, "--out")?;
    if let Some(p) = &args.json {
        check_output_dir(p, "--json")?;
    }
    Ok(Output::Images(pattern))
}

fn print_summary(ctx: &GpuContext, renderer: &Renderer, lighting: &Lighting, totals: &FrameTotals) {
    let stats = renderer.stats_of(ctx, lighting, totals);
    println!(
        "render: {}×{}, {} triangles, N = {} lights, --shadows {:?}, --mode {:?}, on {} ({})",
        stats.width,
        stats.height,
        stats.triangles,
        stats.lights,
        stats.shadows,
        stats.mode,
        stats.adapter,
        stats.backend
    );
    let per = if stats.frames > 1 {
        " (mean of the frames)"
    } else {
        ""
    };
    println!("  per-pass times{per}:");
    for p in &stats.passes {
        println!(
            "    {:<16} {:>9.3} ms  {:>4} pass{}  {}",
            p.name,
            p.ms,
            p.passes,
            if p.passes == 1 { " " } else { "es" },
            match p.source {
                pemlight_gpu::render::TimeSource::GpuTimestamp => "GPU timestamps",
                pemlight_gpu::render::TimeSource::WallClock => "wall clock",
            }
        );
    }
    println!(
        "    {:<16} {:>9.3} ms  (CPU wall time of a frame)",
        "frame", stats.frame_wall_ms
    );
    let m = &stats.memory;
    let mib = |b: u64| b as f64 / (1 << 20) as f64;
    println!(
        "  memory: PEMs {:.1} MiB, shadow maps {:.1} MiB, frame buffers {:.1} MiB, geometry \
         {:.1} MiB, environment {:.1} MiB, uniforms {:.2} MiB; total {:.1} MiB",
        mib(m.pems),
        mib(m.shadow_maps),
        mib(m.frame_buffers),
        mib(m.geometry),
        mib(m.environment),
        mib(m.uniforms),
        mib(m.total)
    );
    println!(
        "  PEMs: {} sparse texels, {:.2}× one full-MIP cube of {}² faces (dense layout: {:.1} MiB)",
        stats.pem_texels,
        stats.pem_cubes,
        stats.pem_face_size,
        mib(stats.pem_dense_bytes)
    );
}

/// The files a sequence wrote, kept in constant memory: the first four paths and the last
/// two, and the count. With up to four files `--json` lists them all; beyond, the first and
/// last pairs and the pattern's count.
#[derive(Default)]
struct Written {
    first: Vec<PathBuf>,
    last: Vec<PathBuf>,
    count: usize,
}

impl Written {
    fn push(&mut self, p: PathBuf) {
        self.count += 1;
        if self.first.len() < 4 {
            self.first.push(p);
        } else {
            if self.last.len() == 2 {
                self.last.remove(0);
            }
            self.last.push(p);
        }
    }

    fn names(&self) -> Vec<String> {
        self.first
            .iter()
            .chain(&self.last)
            .map(|p| p.display().to_string())
            .collect()
    }

    /// `a.png, a.exr` or `N files, FIRST … LAST`.
    fn describe(&self) -> String {
        let names = self.names();
        match (self.count, names.first(), names.last()) {
            (0..=4, _, _) => names.join(", "),
            (n, Some(first), Some(last)) => format!("{n} files, {first} … {last}"),
            _ => String::new(),
        }
    }

    /// The paths when there are at most four, else `{count, first, last}`.
    fn to_json(&self) -> serde_json::Value {
        let names = self.names();
        if self.count <= 4 {
            names.into()
        } else {
            serde_json::json!({
                "count": self.count,
                "first": names[..2],
                "last": names[names.len() - 2..],
            })
        }
    }
}

/// The process's resident memory (`VmRSS` of `/proc/self/status`, KiB) after frames 1, 2, 4,
/// 8, … and after the last: a sequence whose memory grows shows it as rising samples. Empty
/// where the system has no `/proc`.
#[derive(Default)]
struct ResidentSamples {
    samples: Vec<(usize, u64)>,
}

impl ResidentSamples {
    fn after_frame(&mut self, done: usize, total: usize) {
        if done.is_power_of_two() || done == total {
            if let Some(kib) = resident_kib() {
                self.samples.push((done, kib));
            }
        }
    }

    fn to_json(&self) -> serde_json::Value {
        self.samples
            .iter()
            .map(|&(frames, kib)| serde_json::json!({ "frames": frames, "kib": kib }))
            .collect::<Vec<_>>()
            .into()
    }
}

/// `VmRSS` of this process in KiB, from `/proc/self/status`.
fn resident_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let output = check_args(args)?;
    let frames = frame_count(args);
    let step = Step::start(args.quiet, "loading the scene");
    let (scene, settings): (Scene, RenderSettings) = args.scene.resolve()?;
    let t0 = args.scene.time.unwrap_or(0.0);
    drop(step);
    let spec = VideoSpec {
        width: scene.camera.width,
        height: scene.camera.height,
        fps: args.fps,
    };
    if let Output::Video(_) = output {
        // The size the video holds (H.264's even sides), before any work.
        pemlight_core::video::check_video(&args.out, &spec).map_err(|e| {
            anyhow::Error::new(e).context(format!(
                "--size {}x{}",
                scene.camera.width, scene.camera.height
            ))
        })?;
    }
    let step = Step::start(args.quiet, "loading the environment");
    let (cube, _report) = load_environment(&scene.env.source, &settings.env_options(&scene))
        .with_context(|| format!("cannot load the environment {}", scene.env.source))?;
    drop(step);

    let ctx = GpuContext::new(&ContextOptions {
        backend: args.backend.into(),
    })
    .context("no GPU adapter for pemlight render")?;
    let build = Instant::now();
    let step = Step::start(args.quiet, "building the lights and PEMs");
    let lighting = Lighting::new(
        &ctx,
        cube,
        settings.lights,
        settings.split,
        &settings.filter,
        args.pem_format,
    )
    .context("cannot build the lights and PEMs")?;
    ctx.wait().context("building the PEMs")?;
    drop(step);
    let lighting_ms = build.elapsed().as_secs_f64() * 1e3;
    let options = RendererOptions {
        strategy: args.shadow_strategy,
        ..RendererOptions::from_settings(&settings)
    };
    let step = Step::start(args.quiet, "setting up the renderer and its shadow maps");
    let mut renderer = Renderer::new(&ctx, &scene, &lighting, options).map_err(|e| {
        // The device-limit errors of the image size name `--size`; when the size came from a
        // scene file, say so.
        let from_file = match (&e, args.scene.size, &args.scene.scene) {
            (pemlight_gpu::render::RenderError::ImageSize { .. }, None, Some(file)) => Some(file),
            _ => None,
        };
        let e = anyhow::Error::new(e).context("cannot set up the renderer");
        match from_file {
            Some(file) => e.context(format!(
                "the image size is camera.width/height of {} (set it there or with --size)",
                file.display()
            )),
            None => e,
        }
    })?;

    drop(step);
    // One frame (its shadow maps and blur can take seconds on a software device) shows a
    // spinner, a sequence a bar.
    let single = (frames == 1).then(|| Step::start(args.quiet, "rendering the frame"));
    let bar = if args.quiet || frames == 1 {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(frames as u64)
    };
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("render {bar:40} {pos}/{len} frames, {eta} left")
    {
        bar.set_style(style);
    }
    // Skinned meshes are posed on the GPU: their bind pose, joints and weights go up once.
    renderer
        .add_scene_skins(&ctx, &scene)
        .context("cannot upload the skinned meshes")?;
    let animation = scene
        .motion
        .selected
        .and_then(|a| scene.animations().get(a));
    if let Some(a) = animation {
        println!(
            "animation: {:?} ({:.3} s, looping) of {}",
            a.name,
            a.duration,
            a.file.display()
        );
    }
    // Each frame is written as soon as it is rendered and only its times are kept, so that
    // memory stays flat however long the sequence.
    let turntable = args
        .turntable
        .map(|s| Turntable::of(&scene, args.turntable_mode, s));
    if let Some(t) = &turntable {
        println!(
            "turntable: {} over {} s, {frames} frames at {} fps",
            t.mode, t.seconds, args.fps
        );
    }
    // A video is streamed frame by frame into its temporary file; dropped on an error, it
    // leaves nothing.
    let mut video = match output {
        Output::Video(_) => Some(
            VideoWriter::create(&args.out, spec)
                .with_context(|| format!("--out {}", args.out.display()))?,
        ),
        Output::Images(_) => None,
    };
    let pattern = match &output {
        Output::Images(p) => p.clone(),
        Output::Video(_) => None,
    };
    let mut totals = FrameTotals::new();
    let mut written = Written::default();
    let mut resident = ResidentSamples::default();
    for k in 0..frames {
        let t = t0 + k as f32 / args.fps;
        let mut updates = scene
            .pose(scene.motion.selected, t)
            .with_context(|| format!("frame {k} (t = {t} s)"))?;
        if k == 0 {
            // Frame 0's given vertices (sequence frames, the built-in knot) are the scene's
            // own (loaded at --time).
            updates.retain(|u| matches!(u, MeshUpdate::Skinned { .. }));
        }
        match &turntable {
            Some(tt) => pemlight_viewer::turntable::set_frame(
                &ctx,
                &mut renderer,
                &scene,
                &updates,
                &tt.camera(&scene.camera, k, args.fps),
                tt.env_rotation(k, args.fps),
                tt.mode == TurntableMode::Environment && k > 0,
            ),
            None => renderer.apply_motion(&ctx, &updates, glam::Quat::IDENTITY),
        }
        .with_context(|| format!("frame {k} (t = {t} s)"))?;
        let frame = renderer
            .render(&ctx)
            .with_context(|| format!("cannot render frame {k}"))?;
        match video.as_mut() {
            Some(v) => {
                let rgb = pemlight_core::image_io::tonemapped_bytes(
                    &frame.image,
                    settings.tonemap,
                    settings.exposure,
                );
                v.push_rgb8(&rgb)
                    .with_context(|| format!("--out {}: frame {k}", args.out.display()))?;
            }
            None => {
                let (png, exr) = frame_paths(&args.out, &pattern, k);
                write_image_pair(
                    &png,
                    &exr,
                    &frame.image,
                    settings.tonemap,
                    settings.exposure,
                )
                .with_context(|| format!("cannot write {} and {}", exr.display(), png.display()))?;
                written.push(png);
                written.push(exr);
            }
        }
        totals.add(&frame);
        drop(frame);
        resident.after_frame(k + 1, frames);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(v) = video.take() {
        let n = v
            .finish()
            .with_context(|| format!("--out {}", args.out.display()))?;
        println!("video: {n} frames of {}x{}", spec.width, spec.height);
        written.push(args.out.clone());
    }
    drop(single);

    print_summary(&ctx, &renderer, &lighting, &totals);
    println!("  lights and PEMs built in {lighting_ms:.1} ms");
    println!("  wrote {}", written.describe());
    if let Some(p) = &args.json {
        let stats = renderer.stats_of(&ctx, &lighting, &totals);
        let mut value = serde_json::to_value(&stats)?;
        if let Some(obj) = value.as_object_mut() {
            obj.insert("lighting_build_ms".into(), lighting_ms.into());
            obj.insert("outputs".into(), written.to_json());
            obj.insert("resident_kib".into(), resident.to_json());
            if let Some(a) = animation {
                obj.insert(
                    "animation".into(),
                    serde_json::json!({ "name": a.name, "duration_s": a.duration }),
                );
            }
        }
        write_json(p, &value)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_take_the_frame_index() {
        let p = parse_pattern("out/seq_%04d.png").unwrap().unwrap();
        assert_eq!(
            frame_paths(Path::new("unused"), &Some(p.clone()), 7),
            (
                PathBuf::from("out/seq_0007.png"),
                PathBuf::from("out/seq_0007.exr")
            )
        );
        let p = parse_pattern("f%d.exr").unwrap().unwrap();
        assert_eq!(
            frame_paths(Path::new(""), &Some(p), 12).0,
            PathBuf::from("f12.png")
        );
        assert_eq!(parse_pattern("plain.png").unwrap(), None);
        assert_eq!(parse_pattern("100%%.png").unwrap(), None);
        assert!(parse_pattern("a%d_%d.png").is_err());
        assert!(parse_pattern("a%s.png").is_err());
        assert!(parse_pattern("a%4d.png").unwrap_err().contains("%04d"));
    }

    fn args(extra: &[&str]) -> RenderArgs {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            render: RenderArgs,
        }
        Cli::try_parse_from(std::iter::once("pemlight").chain(extra.iter().copied()))
            .expect("flags parse")
            .render
    }

    /// Bad render flags are refused before any work, naming the flag.
    #[test]
    fn bad_flags_name_the_flag() {
        let err = |a: &[&str]| check_args(&args(a)).unwrap_err().to_string();
        assert!(err(&["--frames", "0"]).contains("--frames 0"));
        assert!(err(&["--turntable", "0"]).contains("--turntable 0"));
        assert!(err(&["--turntable", "inf"]).contains("--turntable inf"));
        let e = err(&["--turntable", "2", "--out", "spin.png"]);
        assert!(e.contains("48 frames") && e.contains(".gif"), "{e}");
        assert!(err(&["--out", "/no/such/folder/x.gif"]).contains("does not exist"));
        assert_eq!(
            check_args(&args(&["--turntable", "2", "--out", "a.gif"])).unwrap(),
            Output::Video(VideoFormat::Gif)
        );
        assert_eq!(frame_count(&args(&["--turntable", "2", "--fps", "6"])), 12);
        assert_eq!(
            frame_count(&args(&["--turntable", "2", "--frames", "5"])),
            5
        );
        assert!(err(&["--fps", "0"]).contains("--fps 0"));
        assert!(err(&["--out", "x.jpg"]).contains("--out x.jpg"));
        let e = err(&["--frames", "3", "--out", "seq.png"]);
        assert!(e.contains("--out seq.png") && e.contains("%0Nd"), "{e}");
        let e = err(&["--out", "/no/such/folder/x.png"]);
        assert!(e.contains("--out") && e.contains("does not exist"), "{e}");
        assert!(check_args(&args(&["--frames", "3", "--out", "seq_%03d.exr"])).is_ok());
        assert!(check_args(&args(&[])).is_ok());
    }

    #[test]
    fn a_literal_percent_stays() {
        let p = parse_pattern("50%%_%02d.png").unwrap().unwrap();
        assert_eq!(
            frame_paths(Path::new(""), &Some(p), 3).0,
            PathBuf::from("50%_03.png")
        );
    }
}
