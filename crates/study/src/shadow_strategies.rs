//! Benchmark of the shadow-map strategies ([`ShadowStrategy`]): the same scene, lights and
//! settings rendered with each, timing the shadow depth passes (and, for context, the blur
//! and the whole frame). Run by `tests/shadow_strategies.rs` (an ignored test that only
//! reports). Timings are reported, never asserted.

use pemlight_core::scene::Scene;
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::render::{
    Lighting, RenderError, Renderer, RendererOptions, ShadowStrategy, TimeSource,
};
use serde::Serialize;

/// The measurement of one strategy.
#[derive(Clone, Debug, Serialize)]
pub struct StrategyTiming {
    /// The strategy.
    pub strategy: ShadowStrategy,
    /// Render passes of the depth views per frame.
    pub depth_passes: usize,
    /// Median over the timed frames of the shadow depth passes, ms.
    pub shadow_render_ms: f64,
    /// Median of the blur passes, ms.
    pub shadow_blur_ms: f64,
    /// Median CPU wall time of the whole frame, ms.
    pub frame_wall_ms: f64,
    /// How the pass times were measured.
    pub source: TimeSource,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Renders `runs` timed frames (after one warm-up frame each) of `scene` with each strategy
/// and `options` otherwise, interleaving the strategies frame by frame so that a change in
/// the machine's load affects both alike, and reports the medians.
pub fn bench_shadow_strategies(
    ctx: &GpuContext,
    scene: &Scene,
    lighting: &Lighting,
    options: RendererOptions,
    runs: usize,
) -> Result<Vec<StrategyTiming>, RenderError> {
    let mut renderers = Vec::new();
    for strategy in ShadowStrategy::ALL {
        let mut r = Renderer::new(
            ctx,
            scene,
            lighting,
            RendererOptions {
                strategy,
                ..options
            },
        )?;
        r.render(ctx)?;
        renderers.push(r);
    }
    let mut samples: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> =
        vec![(Vec::new(), Vec::new(), Vec::new()); renderers.len()];
    let mut depth_passes = vec![0; renderers.len()];
    let mut source = TimeSource::WallClock;
    for _ in 0..runs.max(1) {
        for (k, renderer) in renderers.iter_mut().enumerate() {
            let frame = renderer.render(ctx)?;
            for p in &frame.passes {
                match p.name.as_str() {
                    "shadow render" => {
                        samples[k].0.push(p.ms);
                        depth_passes[k] = p.passes;
                        source = p.source;
                    }
                    "shadow blur" => samples[k].1.push(p.ms),
                    _ => {}
                }
            }
            samples[k].2.push(frame.wall_ms);
        }
    }
    Ok(ShadowStrategy::ALL
        .iter()
        .zip(samples)
        .zip(depth_passes)
        .map(
            |((&strategy, (render, blur, wall)), depth_passes)| StrategyTiming {
                strategy,
                depth_passes,
                shadow_render_ms: median(render),
                shadow_blur_ms: median(blur),
                frame_wall_ms: median(wall),
                source,
            },
        )
        .collect())
}
