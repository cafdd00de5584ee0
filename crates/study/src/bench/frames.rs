//! The frame-time study: one case measured, its breakdown by pass category, and the ratios
//! between modes (module docs of [`super`]).

use super::exceeds_device;
use super::{median, BenchSettings, DEPTH_PREPASS, READ_BACK, SHADING, SHADOW_BLUR, SHADOW_RENDER};
use anyhow::bail;
use pemlight_core::scene::settings::{RenderMode, ShadowMode};
use pemlight_core::scene::Scene;
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::render::{
    Frame, FrameTotals, Lighting, MemoryReport, RenderError, RenderStats, Renderer,
    RendererOptions, TimeSource,
};
use serde::Serialize;

/// One frame's time by pass category (module docs), milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PassBreakdown {
    /// CPU wall time of the whole frame ([`Frame::wall_ms`]).
    pub frame_ms: f64,
    /// The N light views (`shadow render`).
    pub shadow_render_ms: f64,
    /// The moment blur (`shadow blur`).
    pub shadow_blur_ms: f64,
    /// All shading passes (`shading`).
    pub shading_ms: f64,
    /// `frame_ms` minus the three above: pre-pass, updates, encoding, submission, read-back.
    pub other_ms: f64,
    /// Of `other_ms`: the depth pre-pass (`depth pre-pass`).
    pub depth_prepass_ms: f64,
    /// Of `other_ms`: the read-back, always wall time (`read-back`).
    pub readback_ms: f64,
}

impl PassBreakdown {
    /// The breakdown of `frame`. Errors when the frame has no `shading` category (the
    /// renderer's categories have changed under the bench).
    pub fn of(frame: &Frame) -> anyhow::Result<PassBreakdown> {
        let ms = |name: &str| -> f64 {
            frame
                .passes
                .iter()
                .filter(|p| p.name == name)
                .map(|p| p.ms)
                .sum()
        };
        if !frame.passes.iter().any(|p| p.name == SHADING) {
            let names: Vec<&str> = frame.passes.iter().map(|p| p.name.as_str()).collect();
            bail!("the renderer reported no `{SHADING}` pass time (categories: {names:?})");
        }
        let (shadow, blur, shading) = (ms(SHADOW_RENDER), ms(SHADOW_BLUR), ms(SHADING));
        Ok(PassBreakdown {
            frame_ms: frame.wall_ms,
            shadow_render_ms: shadow,
            shadow_blur_ms: blur,
            shading_ms: shading,
            other_ms: (frame.wall_ms - shadow - blur - shading).max(0.0),
            depth_prepass_ms: ms(DEPTH_PREPASS),
            readback_ms: ms(READ_BACK),
        })
    }

    /// The median of each field over `frames` on its own; `None` when there are none.
    pub fn median(frames: &[PassBreakdown]) -> Option<PassBreakdown> {
        let m = |f: fn(&PassBreakdown) -> f64| median(&frames.iter().map(f).collect::<Vec<_>>());
        Some(PassBreakdown {
            frame_ms: m(|b| b.frame_ms)?,
            shadow_render_ms: m(|b| b.shadow_render_ms)?,
            shadow_blur_ms: m(|b| b.shadow_blur_ms)?,
            shading_ms: m(|b| b.shading_ms)?,
            other_ms: m(|b| b.other_ms)?,
            depth_prepass_ms: m(|b| b.depth_prepass_ms)?,
            readback_ms: m(|b| b.readback_ms)?,
        })
    }
}

/// One case of the frame-time study.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRow {
    /// Scene name.
    pub scene: String,
    /// Render mode.
    pub mode: RenderMode,
    /// Lighting and shadow mode.
    pub shadows: ShadowMode,
    /// Number of lights N.
    pub lights: usize,
    /// Why the case was not measured (a device limit, out of memory); `None` when it was.
    pub skipped: Option<String>,
    /// Medians over the timed frames.
    pub median: Option<PassBreakdown>,
    /// Frames per second of the median frame time.
    pub fps: Option<f64>,
    /// How the pass times were measured.
    pub time_source: Option<TimeSource>,
    /// Shading passes per frame (1 in single mode, ⌈N / pems-per-pass⌉ in the paper's).
    pub shading_passes: Option<usize>,
    /// Every timed frame's breakdown, in order.
    pub per_frame: Vec<PassBreakdown>,
    /// Bytes the renderer allocated, by category.
    pub memory: Option<MemoryReport>,
    /// The renderer's own statistics of the timed frames (means, not medians).
    pub stats: Option<RenderStats>,
}

/// Single-pass against multi-pass frame time of one scene at one N.
#[derive(Clone, Debug, Serialize)]
pub struct RatioRow {
    /// Scene name.
    pub scene: String,
    /// Lighting and shadow mode of both.
    pub shadows: ShadowMode,
    /// Number of lights.
    pub lights: usize,
    /// Median frame time in single mode, ms.
    pub single_ms: f64,
    /// Median frame time in paper-multipass mode, ms.
    pub paper_multipass_ms: f64,
    /// `single_ms / paper_multipass_ms` (below 1: one pass is faster).
    pub ratio: f64,
}

/// A shadow mode's frame time against the `lights` baseline's in the same run.
#[derive(Clone, Debug, Serialize)]
pub struct LightsRatioRow {
    /// Scene name.
    pub scene: String,
    /// Number of lights.
    pub lights: usize,
    /// Render mode of both.
    pub mode: RenderMode,
    /// The shadow mode compared.
    pub shadows: ShadowMode,
    /// Its median frame time, ms.
    pub frame_ms: f64,
    /// The median frame time of `lights`, ms.
    pub lights_ms: f64,
    /// `frame_ms / lights_ms`.
    pub ratio: f64,
}

/// Single over paper-multipass median frame time, per scene and N where both were measured.
pub fn ratios(frames: &[FrameRow]) -> Vec<RatioRow> {
    let frame_ms = |r: &FrameRow| r.median.map(|m| m.frame_ms);
    let mut out = Vec::new();
    for single in frames.iter().filter(|r| r.mode == RenderMode::Single) {
        let multi = frames.iter().find(|r| {
            r.mode == RenderMode::PaperMultipass
                && r.scene == single.scene
                && r.lights == single.lights
                && r.shadows == single.shadows
        });
        if let (Some(s), Some(m)) = (frame_ms(single), multi.and_then(frame_ms)) {
            out.push(RatioRow {
                scene: single.scene.clone(),
                shadows: single.shadows,
                lights: single.lights,
                single_ms: s,
                paper_multipass_ms: m,
                ratio: s / m,
            });
        }
    }
    out
}

/// Every measured shadow mode but `lights` against `lights` of the same scene, N and render
/// mode.
pub fn lights_ratios(frames: &[FrameRow]) -> Vec<LightsRatioRow> {
    let frame_ms = |r: &FrameRow| r.median.map(|m| m.frame_ms);
    let mut out = Vec::new();
    for f in frames.iter().filter(|r| r.shadows != ShadowMode::Lights) {
        let base = frames.iter().find(|r| {
            r.shadows == ShadowMode::Lights
                && r.scene == f.scene
                && r.lights == f.lights
                && r.mode == f.mode
        });
        if let (Some(a), Some(b)) = (frame_ms(f), base.and_then(frame_ms)) {
            out.push(LightsRatioRow {
                scene: f.scene.clone(),
                lights: f.lights,
                mode: f.mode,
                shadows: f.shadows,
                frame_ms: a,
                lights_ms: b,
                ratio: a / b,
            });
        }
    }
    out
}

/// What one measured case produced.
pub(crate) struct Measured {
    per_frame: Vec<PassBreakdown>,
    time_source: Option<TimeSource>,
    memory: MemoryReport,
    stats: RenderStats,
}

/// Renders `warmup` untimed and `frames` timed frames of `scene` under `lighting`.
pub(crate) fn measure(
    ctx: &GpuContext,
    scene: &Scene,
    lighting: &Lighting,
    options: RendererOptions,
    s: &BenchSettings,
) -> anyhow::Result<Result<Measured, RenderError>> {
    let mut renderer = match Renderer::new(ctx, scene, lighting, options) {
        Ok(r) => r,
        Err(e) if exceeds_device(&e) => return Ok(Err(e)),
        Err(e) => return Err(e.into()),
    };
    for _ in 0..s.warmup {
        renderer.render(ctx)?;
    }
    // Each frame's image is dropped as soon as its times are taken: only the breakdowns (a
    // few numbers per frame) and the running totals are kept.
    let mut per_frame = Vec::with_capacity(s.frames);
    let mut totals = FrameTotals::new();
    let mut time_source = None;
    for _ in 0..s.frames {
        let frame = renderer.render(ctx)?;
        per_frame.push(PassBreakdown::of(&frame)?);
        if time_source.is_none() {
            time_source = frame
                .passes
                .iter()
                .find(|p| p.name == SHADING)
                .map(|p| p.source);
        }
        totals.add(&frame);
    }
    Ok(Ok(Measured {
        per_frame,
        time_source,
        memory: renderer.memory().clone(),
        stats: renderer.stats_of(ctx, lighting, &totals),
    }))
}

pub(crate) fn frame_row(
    scene: &str,
    (mode, shadows): (RenderMode, ShadowMode),
    lights: usize,
    m: Result<Measured, String>,
) -> FrameRow {
    match m {
        Ok(m) => {
            let median = PassBreakdown::median(&m.per_frame);
            FrameRow {
                scene: scene.to_string(),
                mode,
                shadows,
                lights,
                skipped: None,
                fps: median.map(|b| 1e3 / b.frame_ms),
                median,
                time_source: m.time_source,
                shading_passes: Some(m.stats.shading_passes),
                per_frame: m.per_frame,
                memory: Some(m.memory),
                stats: Some(m.stats),
            }
        }
        Err(reason) => FrameRow {
            scene: scene.to_string(),
            mode,
            shadows,
            lights,
            skipped: Some(reason),
            median: None,
            fps: None,
            time_source: None,
            shading_passes: None,
            per_frame: Vec::new(),
            memory: None,
            stats: None,
        },
    }
}

/// A measured row of `frame_ms` for the tests of the reports.
#[cfg(test)]
pub(crate) fn measured_row(
    scene: &str,
    mode: RenderMode,
    lights: usize,
    frame_ms: f64,
) -> FrameRow {
    let mut r = frame_row(
        scene,
        (mode, ShadowMode::Regions),
        lights,
        Err(String::new()),
    );
    r.skipped = None;
    r.median = Some(PassBreakdown {
        frame_ms,
        ..PassBreakdown::default()
    });
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use pemlight_gpu::render::PassTime;

    fn pass(name: &str, ms: f64) -> PassTime {
        PassTime {
            name: name.into(),
            passes: 1,
            ms,
            source: TimeSource::GpuTimestamp,
        }
    }

    fn frame(wall_ms: f64, passes: Vec<PassTime>) -> Frame {
        Frame {
            image: pemlight_core::image_io::RgbImage::filled(1, 1, pemlight_core::Rgb::ZERO),
            passes,
            wall_ms,
        }
    }

    /// Breakdown of a frame with known pass times: "other" is the wall time not spent in the
    /// three named categories, and the medians are taken per field.
    #[test]
    fn breakdown_splits_the_wall_time() {
        let f = frame(
            10.0,
            vec![
                pass(SHADOW_RENDER, 2.0),
                pass(SHADOW_BLUR, 1.0),
                pass(DEPTH_PREPASS, 0.5),
                pass(SHADING, 4.0),
                pass(READ_BACK, 1.5),
            ],
        );
        let b = PassBreakdown::of(&f).unwrap();
        assert_eq!(
            (
                b.shadow_render_ms,
                b.shadow_blur_ms,
                b.shading_ms,
                b.other_ms
            ),
            (2.0, 1.0, 4.0, 3.0)
        );
        assert_eq!((b.depth_prepass_ms, b.readback_ms), (0.5, 1.5));
        let slow = PassBreakdown {
            frame_ms: 30.0,
            shading_ms: 1.0,
            ..b
        };
        let fast = PassBreakdown {
            frame_ms: 5.0,
            shading_ms: 9.0,
            ..b
        };
        let m = PassBreakdown::median(&[slow, b, fast]).unwrap();
        assert_eq!((m.frame_ms, m.shading_ms), (10.0, 4.0));
        assert!(PassBreakdown::median(&[]).is_none());
        let e = PassBreakdown::of(&frame(1.0, vec![pass("blit", 1.0)])).unwrap_err();
        assert!(e.to_string().contains("blit"), "{e}");
    }

    /// Each shadow mode is paired with `lights` of the same scene, N and render mode, and
    /// only where both were measured: 6 ms against 4 ms is 1.5.
    #[test]
    fn lights_ratios_pair_each_mode_with_the_baseline() {
        let row = |shadows, mode, n, ms| {
            let mut r = measured_row("teapot", mode, n, ms);
            r.shadows = shadows;
            r
        };
        let rows = vec![
            row(ShadowMode::Regions, RenderMode::Single, 64, 6.0),
            row(ShadowMode::Lights, RenderMode::Single, 64, 4.0),
            row(ShadowMode::Paper, RenderMode::Single, 64, 10.0),
            row(ShadowMode::Regions, RenderMode::PaperMultipass, 64, 9.0),
            row(ShadowMode::Regions, RenderMode::Single, 6, 1.0),
        ];
        let q = lights_ratios(&rows);
        assert_eq!(q.len(), 2, "{q:?}");
        assert_eq!(
            (q[0].shadows, q[0].lights, q[0].ratio),
            (ShadowMode::Regions, 64, 1.5)
        );
        assert_eq!((q[1].shadows, q[1].ratio), (ShadowMode::Paper, 2.5));
    }

    #[test]
    fn ratios_pair_the_modes_of_one_scene_and_n() {
        let rows = vec![
            measured_row("teapot", RenderMode::Single, 6, 3.0),
            measured_row("teapot", RenderMode::PaperMultipass, 6, 4.0),
            measured_row("dragon", RenderMode::PaperMultipass, 6, 8.0),
            measured_row("teapot", RenderMode::Single, 24, 5.0),
            frame_row(
                "teapot",
                (RenderMode::PaperMultipass, ShadowMode::Regions),
                24,
                Err("too big".into()),
            ),
        ];
        let q = ratios(&rows);
        assert_eq!(q.len(), 1, "{q:?}");
        assert_eq!(
            (q[0].scene.as_str(), q[0].lights, q[0].ratio),
            ("teapot", 6, 0.75)
        );
    }
}
