//! `pemlight view`: the interactive viewer (`pemlight_viewer`) on the scene of the shared
//! scene flags, exactly the scene `pemlight render` draws with the same flags; `--script`
//! drives it without a person (for tests under Xvfb).
//!
//! A mesh or scene file dropped on the window (or opened by a script) is loaded with the same
//! flags, as `--mesh FILE` (keeping a `--scene` file's other settings) or `--scene FILE`.

use super::info::BackendArg;
use crate::scene_args::SceneArgs;
use anyhow::Context;
use pemlight_gpu::render::ShadowStrategy;
use pemlight_gpu::PemFormat;
use pemlight_viewer::script::Script;
use pemlight_viewer::ViewerConfig;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Run the steps of FILE (one per line: camera, orbit, set, env, wait, screenshot, quit,
    /// …; see `crates/viewer/src/script.rs`) instead of waiting for a person.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// How the N shadow depth views are rendered: `atlas` (the default) or `per-layer`.
    #[arg(long, default_value = "atlas", value_name = "S", value_parser = parse_strategy)]
    pub shadow_strategy: ShadowStrategy,
    /// PEM texture format: `f16` (the default) or `f32`.
    #[arg(long, default_value = "f16", value_name = "F", value_parser = parse_pem_format)]
    pub pem_format: PemFormat,
    /// Which graphics API to use.
    #[arg(long, value_enum, default_value_t = BackendArg::Any)]
    pub backend: BackendArg,
    /// Frame-time target while the view moves, ms: frames are drawn at a reduced resolution
    /// chosen to take about this long, then refined to full quality when the view is still;
    /// 0 draws every frame at full quality.
    #[arg(long, default_value_t = pemlight_viewer::adaptive::DEFAULT_TARGET_MS, value_name = "MS")]
    pub frame_target: f64,
}

fn parse_strategy(s: &str) -> Result<ShadowStrategy, String> {
    s.parse()
        .map_err(|e: pemlight_gpu::render::RenderError| e.to_string())
}

fn parse_pem_format(s: &str) -> Result<PemFormat, String> {
    s.parse().map_err(|e: pemlight_gpu::GpuError| e.to_string())
}

pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    let max = pemlight_viewer::adaptive::MAX_TARGET_MS;
    if !(args.frame_target.is_finite() && (0.0..=max).contains(&args.frame_target)) {
        anyhow::bail!(
            "--frame-target {}: must be a time in [0, {max}] ms (0: always full quality)",
            args.frame_target
        );
    }
    // The script is checked before anything else, so that a typo costs no build.
    let script = match &args.script {
        Some(p) => Some(Script::load(p)?),
        None => None,
    };
    let (scene, settings) = args.scene.resolve()?;
    let flags = args.scene.clone();
    let loader = move |path: &std::path::Path| {
        let mut a = flags.clone();
        if pemlight_viewer::rebuild::is_scene_file(path) {
            a.scene = Some(path.to_path_buf());
            a.mesh = None;
        } else {
            a.mesh = Some(path.to_path_buf());
        }
        a.resolve()
            .map_err(|e| format!("cannot open {}: {e:#}", path.display()))
    };
    pemlight_viewer::run(ViewerConfig {
        scene,
        settings,
        strategy: args.shadow_strategy,
        pem_format: args.pem_format,
        backend: args.backend.into(),
        script,
        loader: Arc::new(loader),
        frame_target_ms: args.frame_target,
    })
    .context("pemlight view")
}
