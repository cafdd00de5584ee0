//! The run of the bench: the inputs loaded, then the frame-time cases, the memory tables and
//! the rebuilds (module docs of [`super`]).

use super::frames::{frame_row, measure};
use super::memory::sparse_memory;
use super::rebuild::rebuild;
use super::{
    exceeds_device, lights_ratios, memory_table, mode_name, ratios, shadows_name, BenchReport,
    BenchSettings, SceneInfo, REBUILD_ROTATION_DEG,
};
use crate::data::{load_bench_scene, scene_spec, BenchScene};
use anyhow::Context;
use pemlight_core::env::{load_environment, EnvOptions};
use pemlight_core::pem::PyramidSpec;
use pemlight_core::scene::settings::{RenderMode, RenderSettings, ShadowMode, ShadowSettings};
use pemlight_core::scene::EnvSource;
use pemlight_core::CubeMap;
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::render::{Lighting, RendererOptions, WEIGHTING};
use std::path::PathBuf;

/// The scenes and the environment of a bench run, loaded: everything that can fail on an
/// input file, before the device is opened.
pub struct BenchInputs {
    scenes: Vec<BenchScene>,
    source: EnvSource,
    cube: CubeMap,
    /// Remarks so far: why a scene is not the one asked for (the `--quick` fallback).
    pub notes: Vec<String>,
}

impl BenchInputs {
    /// Loads the scenes of `s` framed at its size and its environment at its face size.
    /// Errors name the flag and the file.
    pub fn load(s: &BenchSettings) -> anyhow::Result<BenchInputs> {
        let size = (s.width, s.height);
        let scenes: Vec<BenchScene> = s
            .scenes
            .iter()
            .map(|v| load_bench_scene(&scene_spec(v, &s.data_dir), size, s.quick))
            .collect::<anyhow::Result<_>>()?;
        let notes = scenes.iter().filter_map(|b| b.fallback.clone()).collect();
        let source = if s.env == "default" {
            EnvSource::Default
        } else {
            EnvSource::File(PathBuf::from(&s.env))
        };
        let (cube, _) = load_environment(&source, &env_options(s, 0.0))
            .with_context(|| format!("cannot use --env {}", s.env))?;
        Ok(BenchInputs {
            scenes,
            source,
            cube,
            notes,
        })
    }
}

/// The environment options of the run at `rotate_deg` about +Y.
fn env_options(s: &BenchSettings, rotate_deg: f32) -> EnvOptions {
    EnvOptions {
        face_size: s.face,
        rotate_deg,
        scale: 1.0,
        sanitize: false,
    }
}

/// What [`run`] tells its caller as it goes.
pub enum BenchProgress {
    /// The measurements start: this many runs (frame-time cases and rebuilds) follow.
    Start {
        /// Frame-time cases plus rebuilds.
        runs: usize,
    },
    /// What is being measured now.
    Step(String),
    /// A case that was skipped, and why.
    Note(String),
    /// One run finished.
    Done,
}

/// Frame-time cases of a run.
fn frame_runs(s: &BenchSettings) -> usize {
    if s.frames_section {
        s.lights.len() * s.scenes.len() * s.modes.len() * s.shadows.len()
    } else {
        0
    }
}

/// Runs the bench of `s` (module docs) on `ctx` with the loaded `inputs`, telling `progress`
/// what it does. Writes nothing.
pub fn run(
    s: &BenchSettings,
    inputs: BenchInputs,
    ctx: &GpuContext,
    progress: &mut dyn FnMut(BenchProgress),
) -> anyhow::Result<BenchReport> {
    let BenchInputs {
        scenes,
        source,
        cube,
        mut notes,
    } = inputs;
    let memory = memory_table(&ctx.device.limits());
    let filter = RenderSettings::default().filter;
    let spec = PyramidSpec {
        taps: filter.taps(),
        weighting: WEIGHTING,
        storage: s.pem_format.storage(),
    };
    let sparse_memory = sparse_memory(&source, s.split, &spec, s.pem_format, s.quick)?;
    let options = |mode: RenderMode, shadows: ShadowMode| RendererOptions {
        shadows: ShadowSettings {
            mode: shadows,
            map_size: s.shadow_map,
            format: s.shadow_format,
            ..ShadowSettings::default()
        },
        mode,
        pems_per_pass: s.pems_per_pass,
        background: true,
        strategy: s.shadow_strategy,
        // The frame-time curves are of the paper's pipeline, one sample per pixel as the
        // paper drew it and as the published tables were measured.
        msaa: 1,
    };

    progress(BenchProgress::Start {
        runs: frame_runs(s) + s.rebuild_lights.len() * s.rebuild_faces.len(),
    });
    let mut frames = Vec::new();
    let mut rebuilds = Vec::new();
    let frame_lights: &[usize] = if s.frames_section { &s.lights } else { &[] };
    for &n in frame_lights {
        progress(BenchProgress::Step(format!(
            "N = {n}: median cut, PEMs, calibration"
        )));
        let lighting = match Lighting::new(ctx, cube.clone(), n, s.split, &filter, s.pem_format) {
            Ok(l) => Ok(l),
            Err(e) if exceeds_device(&e) => {
                progress(BenchProgress::Note(format!("N = {n} does not fit: {e}")));
                Err(e.to_string())
            }
            Err(e) => {
                return Err(e).with_context(|| format!("cannot build the lighting of --lights {n}"))
            }
        };
        for b in &scenes {
            for &shadows in &s.shadows {
                for &mode in &s.modes {
                    let case = format!(
                        "{} N = {n} {} {}",
                        b.name,
                        shadows_name(shadows),
                        mode_name(mode)
                    );
                    progress(BenchProgress::Step(case.clone()));
                    let m = match &lighting {
                        Ok(l) => measure(ctx, &b.scene, l, options(mode, shadows), s)
                            .with_context(|| {
                                format!(
                                    "scene {}, --lights {n}, --shadows {}, --mode {}",
                                    b.name,
                                    shadows_name(shadows),
                                    mode_name(mode)
                                )
                            })?
                            .map_err(|e| e.to_string()),
                        Err(reason) => Err(reason.clone()),
                    };
                    if let Err(reason) = &m {
                        if lighting.is_ok() {
                            progress(BenchProgress::Note(format!("{case}: skipped: {reason}")));
                        }
                    }
                    frames.push(frame_row(&b.name, (mode, shadows), n, m));
                    progress(BenchProgress::Done);
                }
            }
        }
    }
    for &face in &s.rebuild_faces {
        let (new_cube, _) = load_environment(
            &source,
            &EnvOptions {
                face_size: face,
                ..env_options(s, REBUILD_ROTATION_DEG)
            },
        )
        .with_context(|| format!("cannot use --env {} rotated for the rebuild", s.env))?;
        for &n in &s.rebuild_lights {
            progress(BenchProgress::Step(format!(
                "N = {n}, faces of {face}: PEM rebuild"
            )));
            rebuilds.push(
                rebuild(ctx, &new_cube, n, &spec, s)
                    .with_context(|| format!("PEM rebuild of --lights {n} at faces of {face}"))?,
            );
            progress(BenchProgress::Done);
        }
    }

    if s.frames_section && frames.iter().all(|r| r.skipped.is_some()) {
        notes.push("no case fitted the device: every frame-time case was skipped".into());
    }
    Ok(BenchReport {
        device: ctx.info.clone(),
        cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        scenes: scenes
            .iter()
            .map(|b| SceneInfo {
                name: b.name.clone(),
                source: b.source.clone(),
                meshes: b.scene.meshes.len(),
                triangles: b.scene.triangle_count(),
                fallback: b.fallback.clone(),
            })
            .collect(),
        ratios: ratios(&frames),
        against_lights: lights_ratios(&frames),
        frames,
        memory,
        sparse_memory,
        rebuild: rebuilds,
        notes,
        settings: s.clone(),
    })
}
