//! The bench's report: its parts, the text printed on stdout, the CSV rows and the plot
//! (module docs of [`super`]).

use super::{
    mode_name, pem_format_name, shadow_format_name, shadows_name, source_name, BenchSettings,
    FrameRow, LightsRatioRow, MemoryTable, RatioRow, RebuildRow, ShadowMemoryRow, SparseMemoryRow,
    MEMORY_SHADOW_FORMATS, MIB, PAPER_MEMORY_LIGHTS, PAPER_PEM_MIB, PAPER_VSM_MIB_ONE_LIGHT,
    SHADOW_MEMORY_LIGHTS,
};
use crate::plot::{log_x_plot, palette, Curve, Panel};
use anyhow::bail;
use pemlight_core::scene::settings::RenderMode;
use pemlight_gpu::context::AdapterReport;
use pemlight_gpu::render::TimeSource;
use serde::Serialize;

/// A scene as the report lists it.
#[derive(Clone, Debug, Serialize)]
pub struct SceneInfo {
    /// Short name.
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// Meshes, ground included.
    pub meshes: usize,
    /// Triangles, ground included.
    pub triangles: usize,
    /// Why it is not the scene asked for, if it is not.
    pub fallback: Option<String>,
}

/// The whole report, as written to JSON.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The adapter the frames ran on.
    pub device: AdapterReport,
    /// CPU threads available to the CPU work (median cut, CPU PEM build).
    pub cpu_threads: usize,
    /// The resolved settings.
    pub settings: BenchSettings,
    /// The scenes.
    pub scenes: Vec<SceneInfo>,
    /// Frame time against N, per scene and mode.
    pub frames: Vec<FrameRow>,
    /// Single against paper-multipass, where both were measured.
    pub ratios: Vec<RatioRow>,
    /// Each shadow mode against `lights` (same scene, N and render mode), where both were
    /// measured.
    pub against_lights: Vec<LightsRatioRow>,
    /// The memory table.
    pub memory: MemoryTable,
    /// The sparse PEMs' memory for this run's environment, per face size and N.
    pub sparse_memory: Vec<SparseMemoryRow>,
    /// PEM rebuild times, per N.
    pub rebuild: Vec<RebuildRow>,
    /// Fallbacks and other remarks made during the run.
    pub notes: Vec<String>,
}

fn opt_ms(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.2}"))
}

/// The human-readable report printed on stdout.
pub fn text_report(r: &BenchReport) -> String {
    use std::fmt::Write;
    let s = &r.settings;
    let mut out = String::new();
    let d = &r.device;
    let timing = match r.frames.iter().find_map(|f| f.time_source) {
        Some(TimeSource::GpuTimestamp) => "GPU timestamps",
        Some(TimeSource::WallClock) => "wall time per pass category (no GPU timestamps)",
        None => "none measured",
    };
    let _ = writeln!(
        out,
        "pemlight bench on {} ({}, {}), {} CPU threads; pass times: {timing}",
        d.name, d.backend, d.device_type, r.cpu_threads
    );
    let _ = writeln!(
        out,
        "{}x{}, faces of {}, {} PEMs, shadow maps {}² {}, {} PEMs per pass in paper-multipass; \
         median of {} frames after {} warm-up",
        s.width,
        s.height,
        s.face,
        pem_format_name(s.pem_format),
        s.shadow_map,
        shadow_format_name(s.shadow_format),
        s.pems_per_pass,
        s.frames,
        s.warmup
    );
    for sc in &r.scenes {
        let _ = writeln!(
            out,
            "scene {}: {} triangles from {}",
            sc.name, sc.triangles, sc.source
        );
    }
    let _ = writeln!(
        out,
        "\nframe time (ms){}",
        if s.frames_section {
            ""
        } else {
            ": not measured (--no-frames)"
        }
    );
    let _ = writeln!(
        out,
        "{:<10} {:<8} {:<16} {:>5} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "scene",
        "shadows",
        "mode",
        "N",
        "passes",
        "frame",
        "shadow",
        "blur",
        "shading",
        "other",
        "fps"
    );
    for f in &r.frames {
        match (&f.median, &f.skipped) {
            (Some(m), _) => {
                let _ = writeln!(
                    out,
                    "{:<10} {:<8} {:<16} {:>5} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>8.1}",
                    f.scene,
                    shadows_name(f.shadows),
                    mode_name(f.mode),
                    f.lights,
                    f.shading_passes.unwrap_or(0),
                    m.frame_ms,
                    m.shadow_render_ms,
                    m.shadow_blur_ms,
                    m.shading_ms,
                    m.other_ms,
                    f.fps.unwrap_or(0.0)
                );
            }
            (None, reason) => {
                let _ = writeln!(
                    out,
                    "{:<10} {:<8} {:<16} {:>5}  does not fit: {}",
                    f.scene,
                    shadows_name(f.shadows),
                    mode_name(f.mode),
                    f.lights,
                    reason.as_deref().unwrap_or("not measured")
                );
            }
        }
    }
    if !r.ratios.is_empty() {
        let _ = writeln!(out, "\nsingle / paper-multipass frame time");
        for q in &r.ratios {
            let _ = writeln!(
                out,
                "{:<10} {:<8} N = {:>4}: {:>9.2} / {:>9.2} ms = {:.3}",
                q.scene,
                shadows_name(q.shadows),
                q.lights,
                q.single_ms,
                q.paper_multipass_ms,
                q.ratio
            );
        }
    }
    if !r.against_lights.is_empty() {
        let _ = writeln!(out, "\nframe time against lights (same scene, N and mode)");
        for q in &r.against_lights {
            let _ = writeln!(
                out,
                "{:<10} {:<8} {:<16} N = {:>4}: {:>9.2} / {:>9.2} ms = {:.3}",
                q.scene,
                shadows_name(q.shadows),
                mode_name(q.mode),
                q.lights,
                q.frame_ms,
                q.lights_ms,
                q.ratio
            );
        }
    }
    let _ = writeln!(
        out,
        "\nPEM rebuild for a new environment (median of {} runs, ms; sparse GPU = pages, upload \
         and wait; x first = sparse GPU against the smallest N of the same face)",
        s.rebuild_runs
    );
    let _ = writeln!(
        out,
        "{:>5} {:>5} {:>10} {:>10} {:>10} {:>8} {:>10} {:>10} {:>10}",
        "face",
        "N",
        "median cut",
        "sparse CPU",
        "sparse GPU",
        "x first",
        "dense GPU",
        "dense CPU",
        "sparse MiB"
    );
    for b in &r.rebuild {
        let first = r
            .rebuild
            .iter()
            .find(|f| f.face == b.face)
            .and_then(|f| f.sparse_gpu_ms);
        let ratio = match (b.sparse_gpu_ms, first) {
            (Some(a), Some(f)) if f > 0.0 => format!("{:.2}", a / f),
            _ => "-".into(),
        };
        let _ = writeln!(
            out,
            "{:>5} {:>5} {:>10} {:>10} {:>10} {:>8} {:>10} {:>10} {:>10.2}",
            b.face,
            b.lights,
            opt_ms(b.median_cut_ms),
            opt_ms(b.sparse_build_ms),
            opt_ms(b.sparse_gpu_ms),
            ratio,
            opt_ms(b.gpu_build_ms),
            opt_ms(b.cpu_build_ms),
            b.sparse_bytes as f64 / MIB
        );
    }
    let _ = writeln!(
        out,
        "\nmemory, MiB (the paper's Fig. 8 in brackets; * does not fit this device)"
    );
    let cell = |mib: f64, paper: Option<f64>, fits: bool| {
        let mark = if fits { "" } else { "*" };
        match paper {
            Some(p) => format!("{mib:.4}{mark} [{p}]"),
            None => format!("{mib:.4}{mark}"),
        }
    };
    let mut header = format!("{:>5}", "N");
    for (face, _) in PAPER_PEM_MIB {
        let _ = write!(header, " {:>22}", format!("PEM {face}² rgba16f"));
    }
    let _ = writeln!(out, "{header}");
    for n in PAPER_MEMORY_LIGHTS {
        let mut line = format!("{n:>5}");
        for (face, _) in PAPER_PEM_MIB {
            if let Some(p) = r
                .memory
                .pems
                .iter()
                .find(|p| p.lights == n && p.face == face)
            {
                let _ = write!(line, " {:>22}", cell(p.mib, p.paper_mib, p.fits));
            }
        }
        let _ = writeln!(out, "{line}");
    }
    shadow_table(&mut out, r, "VSM", &PAPER_MEMORY_LIGHTS, |m| {
        cell(m.moments_mib, m.paper_mib, m.fits)
    });
    let _ = writeln!(
        out,
        "\nshadow atlas: moments and depth pages within --shadow-budget {} MiB, MiB (one map of \
         each light at full size, N · size² · texel, in brackets; * does not fit this device)",
        pemlight_core::scene::settings::DEFAULT_SHADOW_BUDGET_MIB
    );
    shadow_table(&mut out, r, "atlas", &SHADOW_MEMORY_LIGHTS, |m| {
        let atlas = m.atlas_bytes.map_or(0.0, |b| b as f64 / MIB);
        let mark = if m.fits { "" } else { "*" };
        format!("{atlas:.2}{mark} [{:.2}]", m.moments_mib)
    });
    let _ = writeln!(
        out,
        "\nsparse PEMs for this run's environment, MiB (× one full-MIP cube of the face; dense \
         layout; the paper's Fig. 8)"
    );
    let _ = writeln!(
        out,
        "{:>5} {:>5} {:>10} {:>8} {:>10} {:>8}",
        "face", "N", "sparse", "× cube", "dense", "paper"
    );
    for m in &r.sparse_memory {
        let _ = writeln!(
            out,
            "{:>5} {:>5} {:>10.2} {:>8.2} {:>10.1} {:>8}",
            m.face,
            m.lights,
            m.mib,
            m.cubes,
            m.dense_mib,
            m.paper_mib.map_or_else(|| "-".into(), |p| format!("{p}"))
        );
    }
    for note in &r.notes {
        let _ = writeln!(out, "note: {note}");
    }
    out
}

/// One CSV row: one measured quantity (module docs of [`csv_rows`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchCsvRow {
    /// `frame_time`, `ratio`, `memory_pem`, `memory_shadow` or `rebuild`.
    pub table: &'static str,
    /// Scene name (frame times and ratios).
    pub scene: String,
    /// Render mode (frame times).
    pub mode: String,
    /// Number of lights N.
    pub lights: usize,
    /// Face size (PEMs, rebuilds) or map size (shadow maps), texels per side.
    pub size: Option<u64>,
    /// Texture format.
    pub format: String,
    /// What `value` is.
    pub quantity: &'static str,
    /// The value; empty where the case was skipped.
    pub value: Option<f64>,
    /// Its unit.
    pub unit: &'static str,
    /// How a time was measured, or where a number comes from (`paper` for Fig. 8).
    pub source: String,
    /// Why a case was skipped or does not fit.
    pub note: String,
}

/// Every number of the report as CSV rows (`table, scene, mode, lights, size, format,
/// quantity, value, unit, source, note`), one quantity per row so that the tables share one
/// header; skipped cases have an empty value and the reason in `note`.
pub fn csv_rows(r: &BenchReport) -> Vec<BenchCsvRow> {
    let mut rows = Vec::new();
    let base = |table, lights| BenchCsvRow {
        table,
        scene: String::new(),
        mode: String::new(),
        lights,
        size: None,
        format: String::new(),
        quantity: "",
        value: None,
        unit: "",
        source: String::new(),
        note: String::new(),
    };
    for f in &r.frames {
        let row = |quantity, value, unit| BenchCsvRow {
            scene: f.scene.clone(),
            mode: format!("{}/{}", shadows_name(f.shadows), mode_name(f.mode)),
            quantity,
            value,
            unit,
            source: f.time_source.map(source_name).unwrap_or_default().into(),
            note: f.skipped.clone().unwrap_or_default(),
            ..base("frame_time", f.lights)
        };
        match &f.median {
            Some(m) => {
                for (q, v) in [
                    ("frame_ms", m.frame_ms),
                    ("shadow_render_ms", m.shadow_render_ms),
                    ("shadow_blur_ms", m.shadow_blur_ms),
                    ("shading_ms", m.shading_ms),
                    ("other_ms", m.other_ms),
                    ("depth_prepass_ms", m.depth_prepass_ms),
                    ("readback_ms", m.readback_ms),
                ] {
                    rows.push(row(q, Some(v), "ms"));
                }
                rows.push(row("fps", f.fps, "1/s"));
                if let Some(p) = f.shading_passes {
                    rows.push(row("shading_passes", Some(p as f64), "passes"));
                }
                if let Some(mem) = &f.memory {
                    rows.push(row("device_bytes", Some(mem.total as f64), "bytes"));
                }
            }
            None => rows.push(row("frame_ms", None, "ms")),
        }
    }
    for q in &r.against_lights {
        rows.push(BenchCsvRow {
            scene: q.scene.clone(),
            mode: format!(
                "{}/{} vs lights",
                shadows_name(q.shadows),
                mode_name(q.mode)
            ),
            quantity: "frame_time_ratio",
            value: Some(q.ratio),
            unit: "1",
            ..base("ratio", q.lights)
        });
    }
    for q in &r.ratios {
        rows.push(BenchCsvRow {
            scene: q.scene.clone(),
            mode: format!("{} single/paper-multipass", shadows_name(q.shadows)),
            quantity: "frame_time_ratio",
            value: Some(q.ratio),
            unit: "1",
            ..base("ratio", q.lights)
        });
    }
    for p in &r.memory.pems {
        let row = |quantity, value, unit, source: &str| BenchCsvRow {
            size: Some(p.face as u64),
            format: pem_format_name(p.format).into(),
            quantity,
            value,
            unit,
            source: source.into(),
            note: p.reason.clone().unwrap_or_default(),
            ..base("memory_pem", p.lights)
        };
        rows.push(row("bytes", Some(p.bytes as f64), "bytes", "layout"));
        rows.push(row("mib", Some(p.mib), "MiB", "layout"));
        rows.push(row(
            "fits",
            Some(p.fits as u8 as f64),
            "bool",
            "device limits",
        ));
        if let Some(b) = p.device_bytes {
            rows.push(row("device_bytes", Some(b as f64), "bytes", "layout"));
        }
        if let Some(m) = p.paper_mib {
            rows.push(row("mib", Some(m), "MiB", "paper"));
        }
    }
    for m in &r.sparse_memory {
        let row = |quantity, value, unit| BenchCsvRow {
            size: Some(m.face as u64),
            format: pem_format_name(m.format).into(),
            quantity,
            value,
            unit,
            source: "sparse build".into(),
            ..base("memory_pem_sparse", m.lights)
        };
        rows.push(row("bytes", Some(m.bytes as f64), "bytes"));
        rows.push(row("mib", Some(m.mib), "MiB"));
        rows.push(row("cubes", Some(m.cubes), "1"));
        rows.push(row("texels", Some(m.texels as f64), "texels"));
    }
    for m in &r.memory.shadow_maps {
        let row = |quantity, value, unit, source: &str| BenchCsvRow {
            size: Some(m.map_size as u64),
            format: shadow_format_name(m.format).into(),
            quantity,
            value,
            unit,
            source: source.into(),
            note: m.reason.clone().unwrap_or_default(),
            ..base("memory_shadow", m.lights)
        };
        rows.push(row(
            "moments_bytes",
            Some(m.moments_bytes as f64),
            "bytes",
            "layout",
        ));
        rows.push(row("moments_mib", Some(m.moments_mib), "MiB", "layout"));
        rows.push(row(
            "fits",
            Some(m.fits as u8 as f64),
            "bool",
            "device limits",
        ));
        if let Some(b) = m.total_bytes {
            rows.push(row("total_bytes", Some(b as f64), "bytes", "layout"));
        }
        if let Some(b) = m.atlas_bytes {
            rows.push(row("atlas_bytes", Some(b as f64), "bytes", "layout"));
        }
        if let Some(p) = m.paper_mib {
            rows.push(row("moments_mib", Some(p), "MiB", "paper"));
        }
    }
    for b in &r.rebuild {
        let row = |quantity, value, note: &Option<String>| BenchCsvRow {
            size: Some(b.face as u64),
            format: pem_format_name(r.settings.pem_format).into(),
            quantity,
            value,
            unit: "ms",
            source: "wall-clock".into(),
            note: note.clone().unwrap_or_default(),
            ..base("rebuild", b.lights)
        };
        rows.push(row("median_cut_ms", b.median_cut_ms, &None));
        rows.push(row("sparse_cpu_build_ms", b.sparse_build_ms, &None));
        rows.push(row(
            "sparse_gpu_build_ms",
            b.sparse_gpu_ms,
            &b.sparse_skipped,
        ));
        rows.push(row("gpu_build_ms", b.gpu_build_ms, &b.gpu_skipped));
        rows.push(row("cpu_build_ms", b.cpu_build_ms, &b.cpu_skipped));
        rows.push(BenchCsvRow {
            unit: "bytes",
            source: "layout".into(),
            ..row(
                "sparse_bytes",
                Some(b.sparse_bytes as f64),
                &b.sparse_skipped,
            )
        });
    }
    rows
}

/// [`csv_rows`] as CSV text with a header.
pub fn csv_text(r: &BenchReport) -> anyhow::Result<String> {
    let mut out = csv::Writer::from_writer(Vec::new());
    for row in &csv_rows(r) {
        out.serialize(row)?;
    }
    let bytes = out
        .into_inner()
        .map_err(|e| anyhow::anyhow!("cannot encode the CSV: {e}"))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// The colour of scene `i` in the plot: the paper's Fig. 7 draws the teapot red and the dragon
/// blue, so the first two scenes take those.
fn scene_colour(i: usize) -> plotters::style::RGBColor {
    const ORDER: [usize; 8] = [2, 4, 3, 5, 0, 6, 7, 1];
    palette(ORDER[i % ORDER.len()])
}

/// One table per shadow format of the memory report: a row per N of `lights`, a column per
/// map size of the paper's table, `cell` the text of each entry (`label` heads the columns).
fn shadow_table(
    out: &mut String,
    r: &BenchReport,
    label: &str,
    lights: &[usize],
    cell: impl Fn(&ShadowMemoryRow) -> String,
) {
    use std::fmt::Write;
    for format in MEMORY_SHADOW_FORMATS {
        let mut header = format!("{:>5}", "N");
        for (size, _) in PAPER_VSM_MIB_ONE_LIGHT {
            let name = format!("{label} {size}² {}", shadow_format_name(format));
            let _ = write!(header, " {name:>22}");
        }
        let _ = writeln!(out, "{header}");
        for &n in lights {
            let mut line = format!("{n:>5}");
            for (size, _) in PAPER_VSM_MIB_ONE_LIGHT {
                let row = r
                    .memory
                    .shadow_maps
                    .iter()
                    .find(|m| m.lights == n && m.map_size == size && m.format == format);
                if let Some(m) = row {
                    let _ = write!(line, " {:>22}", cell(m));
                }
            }
            let _ = writeln!(out, "{line}");
        }
    }
}

/// The curves of the plot: median frame time against N, one per scene and mode (dashed for
/// paper-multipass), over the cases that were measured.
pub fn plot_curves(r: &BenchReport) -> Vec<Curve> {
    let mut curves = Vec::new();
    let mut k = 0;
    for sc in &r.scenes {
        for &shadows in &r.settings.shadows {
            for &mode in &r.settings.modes {
                let points: Vec<(f64, f64)> = r
                    .frames
                    .iter()
                    .filter(|f| f.scene == sc.name && f.mode == mode && f.shadows == shadows)
                    .filter_map(|f| f.median.map(|m| (f.lights as f64, m.frame_ms)))
                    .collect();
                if points.is_empty() {
                    continue;
                }
                curves.push(Curve {
                    label: format!(
                        "{}, {}, {}",
                        sc.name,
                        shadows_name(shadows),
                        mode_name(mode)
                    ),
                    points,
                    color: scene_colour(k),
                    dashed: mode == RenderMode::PaperMultipass,
                });
            }
            k += 1;
        }
    }
    curves
}

/// The Fig. 7-style plot: median frame time against N beside the frame time per light.
/// Errors when fewer than two numbers of lights were measured.
pub fn plot_image(r: &BenchReport) -> anyhow::Result<image::RgbImage> {
    let curves = plot_curves(r);
    let measured: std::collections::BTreeSet<usize> = r
        .frames
        .iter()
        .filter(|f| f.median.is_some())
        .map(|f| f.lights)
        .collect();
    if measured.len() < 2 {
        bail!(
            "nothing to plot: fewer than two numbers of lights fitted the device (measured: {:?})",
            measured
        );
    }
    let s = &r.settings;
    let title = format!(
        "Frame time against N ({}x{}, median of {} frames)",
        s.width, s.height, s.frames
    );
    // Beside the frame time, the frame time per light: flat or falling where the frame
    // grows at most linearly in N.
    let per_light: Vec<Curve> = curves
        .iter()
        .map(|c| Curve {
            points: c.points.iter().map(|&(n, ms)| (n, ms / n)).collect(),
            ..c.clone()
        })
        .collect();
    let frame = Panel {
        title: "solid: single pass, dashed: paper multi-pass".into(),
        curves,
    };
    let per = Panel {
        title: "frame time / N".into(),
        curves: per_light,
    };
    log_x_plot(
        &title,
        "number of lights N",
        &[(&frame, "frame time (ms)"), (&per, "ms per light")],
        false,
    )
}

#[cfg(test)]
mod tests {
    use super::super::frames::{frame_row, measured_row};
    use super::super::memory::small_limits;
    use super::super::{lights_ratios, memory_table, ratios};
    use super::*;
    use pemlight_core::scene::settings::ShadowMode;
    use std::path::Path;

    fn tiny_report() -> BenchReport {
        let quick = super::super::BenchRequest {
            quick: true,
            ..Default::default()
        };
        let settings = BenchSettings::resolve(&quick, Path::new("/data")).unwrap();
        let frames = vec![
            measured_row("teapot", RenderMode::Single, 6, 3.0),
            measured_row("teapot", RenderMode::PaperMultipass, 6, 4.0),
            frame_row(
                "teapot",
                (RenderMode::Single, ShadowMode::Regions),
                24,
                Err("does not fit, really".into()),
            ),
        ];
        BenchReport {
            device: AdapterReport {
                name: "test".into(),
                backend: "vulkan".into(),
                device_type: "CPU".into(),
                driver: String::new(),
                driver_info: String::new(),
                max_texture_array_layers: 256,
                max_texture_dimension_2d: 8192,
                max_storage_buffer_binding_size: 1 << 27,
                max_buffer_size: 1 << 28,
                max_uniform_buffer_binding_size: 1 << 16,
                max_compute_workgroup_storage_size: 16384,
                max_compute_invocations_per_workgroup: 256,
                max_compute_workgroups_per_dimension: 65535,
                timestamp_query: false,
                timestamp_query_inside_encoders: false,
                timestamp_query_inside_passes: false,
                timestamp_period_ns: 0.0,
                float32_filterable: false,
                cube_array_textures: true,
            },
            cpu_threads: 2,
            scenes: vec![SceneInfo {
                name: "teapot".into(),
                source: "t.obj".into(),
                meshes: 2,
                triangles: 10,
                fallback: None,
            }],
            ratios: ratios(&frames),
            against_lights: lights_ratios(&frames),
            frames,
            memory: memory_table(&small_limits()),
            sparse_memory: vec![],
            rebuild: vec![],
            notes: vec![],
            settings,
        }
    }

    /// The CSV has one header and rows of equal width that read back; a skipped case keeps its
    /// reason (with a comma, quoted) and an empty value.
    #[test]
    fn csv_reads_back_with_one_header() {
        let r = tiny_report();
        let text = csv_text(&r).unwrap();
        let mut rd = csv::Reader::from_reader(text.as_bytes());
        let header = rd.headers().unwrap().clone();
        assert_eq!(header.iter().next(), Some("table"));
        let rows: Vec<csv::StringRecord> = rd.records().map(|x| x.unwrap()).collect();
        assert_eq!(rows.len(), csv_rows(&r).len());
        assert!(rows.iter().all(|x| x.len() == header.len()));
        let skipped = rows
            .iter()
            .find(|x| &x[0] == "frame_time" && &x[3] == "24")
            .unwrap();
        assert_eq!(&skipped[7], "");
        assert_eq!(&skipped[10], "does not fit, really");
        assert!(rows.iter().any(|x| &x[0] == "ratio" && &x[7] == "0.75"));
    }

    /// One curve per scene and mode, over the measured N only; the multi-pass curve dashed.
    #[test]
    fn plot_curves_follow_scenes_and_modes() {
        let r = tiny_report();
        let c = plot_curves(&r);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].points, vec![(6.0, 3.0)]);
        assert!(!c[0].dashed && c[1].dashed);
        assert_eq!(c[0].color, c[1].color);
        let text = text_report(&r);
        assert!(text.contains("does not fit, really"), "{text}");
        assert!(text.contains("0.750"), "{text}");
    }
}
