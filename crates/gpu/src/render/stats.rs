//! Statistics of a render for `pemlight render --json`: the adapter, the problem size, the
//! per-pass times (GPU timestamps where the device has them, else labelled wall-clock times)
//! and the bytes of every resource category.

use super::lighting::Lighting;
use super::timing::{PassTime, TimeSource};
use super::{Frame, Renderer};
use crate::context::GpuContext;
use pemlight_core::scene::settings::{RenderMode, ShadowFormat, ShadowMode};
use serde::Serialize;

/// Bytes on the device by resource category.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct MemoryReport {
    /// The sparse PEMs (texels, pages, scale factors of all N PEMs, all levels).
    pub pems: u64,
    /// Shadow depth pages, the moments array, the blur scratch and per-light buffers.
    pub shadow_maps: u64,
    /// Colour and depth targets of the frame and its read-back buffer.
    pub frame_buffers: u64,
    /// Vertex, index and uniform buffers and kd textures of the meshes.
    pub geometry: u64,
    /// The unmasked environment cube drawn behind the scene.
    pub environment: u64,
    /// Frame uniforms, the light buffer and the pass ranges.
    pub uniforms: u64,
    /// Sum of the above.
    pub total: u64,
}

impl MemoryReport {
    /// A report of the given categories, with their total.
    pub fn new(
        pems: u64,
        shadow_maps: u64,
        frame_buffers: u64,
        geometry: u64,
        environment: u64,
        uniforms: u64,
    ) -> MemoryReport {
        MemoryReport {
            pems,
            shadow_maps,
            frame_buffers,
            geometry,
            environment,
            uniforms,
            total: pems + shadow_maps + frame_buffers + geometry + environment + uniforms,
        }
    }
}

/// The statistics of a render.
#[derive(Clone, Debug, Serialize)]
pub struct RenderStats {
    /// Adapter name.
    pub adapter: String,
    /// wgpu backend.
    pub backend: String,
    /// Device type (a software rasteriser shows as `CPU (software)`).
    pub device_type: String,
    /// Whether pass times come from GPU timestamps.
    pub timestamps: bool,
    /// Number of lights / PEMs N.
    pub lights: usize,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Triangles per view.
    pub triangles: usize,
    /// Meshes in the scene.
    pub meshes: usize,
    /// Visibility mode.
    pub shadows: ShadowMode,
    /// Single or multi-pass shading.
    pub mode: RenderMode,
    /// Shading passes per frame.
    pub shading_passes: usize,
    /// Shadow depth strategy (`atlas` or `per-layer`).
    pub shadow_strategy: super::ShadowStrategy,
    /// Shadow map edge in texels.
    pub shadow_map_size: u32,
    /// Moments format.
    pub shadow_format: ShadowFormat,
    /// PEM face size.
    pub pem_face_size: usize,
    /// PEM texel format.
    pub pem_format: crate::pem::PemFormat,
    /// Texels the sparse PEMs store (all PEMs, all levels).
    pub pem_texels: usize,
    /// PEM bytes over one full-MIP cube of the same face size and format: the sparse set's
    /// memory in environments.
    pub pem_cubes: f64,
    /// Bytes the dense layout (one full-MIP cube per PEM) would take.
    pub pem_dense_bytes: u64,
    /// λ(0), the diffuse level.
    pub diffuse_level: f32,
    /// Frames rendered.
    pub frames: usize,
    /// Mean time of each category over the frames (ms); the source says how it was timed.
    pub passes: Vec<PassTime>,
    /// Mean CPU wall time of a whole frame, read-back included (ms).
    pub frame_wall_ms: f64,
    /// Bytes by resource category.
    pub memory: MemoryReport,
}

/// What a sequence of frames leaves for its statistics once their images are gone: each pass
/// category's summed time, the summed wall time of the frames and their count. Its size does
/// not grow with the number of frames, so a long sequence keeps this instead of its frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameTotals {
    passes: Vec<PassTime>,
    wall_ms: f64,
    frames: usize,
}

impl FrameTotals {
    /// No frames yet.
    pub fn new() -> FrameTotals {
        FrameTotals::default()
    }

    /// Adds one frame's times.
    pub fn add(&mut self, frame: &Frame) {
        for p in &frame.passes {
            match self.passes.iter_mut().find(|q| q.name == p.name) {
                Some(q) => q.ms += p.ms,
                None => self.passes.push(p.clone()),
            }
        }
        self.wall_ms += frame.wall_ms;
        self.frames += 1;
    }

    /// Frames added.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Mean time of each category over the frames (ms).
    pub fn mean_passes(&self) -> Vec<PassTime> {
        let count = self.frames.max(1) as f64;
        let mut passes = self.passes.clone();
        for p in &mut passes {
            p.ms /= count;
        }
        passes
    }

    /// Mean CPU wall time of a frame (ms; 0 without frames).
    pub fn mean_wall_ms(&self) -> f64 {
        self.wall_ms / self.frames.max(1) as f64
    }
}

impl<'a> FromIterator<&'a Frame> for FrameTotals {
    fn from_iter<I: IntoIterator<Item = &'a Frame>>(frames: I) -> FrameTotals {
        let mut totals = FrameTotals::new();
        for f in frames {
            totals.add(f);
        }
        totals
    }
}

impl RenderStats {
    /// The statistics of the frames summed in `totals`, rendered by `renderer`.
    pub fn new(
        ctx: &GpuContext,
        renderer: &Renderer,
        lighting: &Lighting,
        totals: &FrameTotals,
    ) -> RenderStats {
        let options = renderer.options();
        let passes = totals.mean_passes();
        RenderStats {
            adapter: ctx.info.name.clone(),
            backend: ctx.info.backend.clone(),
            device_type: ctx.info.device_type.clone(),
            timestamps: passes.iter().any(|p| p.source == TimeSource::GpuTimestamp),
            lights: renderer.light_count(),
            width: renderer.camera().width,
            height: renderer.camera().height,
            triangles: renderer.triangles(),
            meshes: renderer.meshes.len(),
            shadows: options.shadows.mode,
            mode: options.mode,
            shading_passes: renderer.shading.pass_count(),
            shadow_strategy: options.strategy,
            shadow_map_size: options.shadows.map_size,
            shadow_format: options.shadows.format,
            pem_face_size: lighting.pems.face_size(),
            pem_format: lighting.pems.format(),
            pem_texels: lighting.pems.texel_count(),
            pem_cubes: lighting.pems.bytes() as f64
                / crate::pem::bytes_per_pem(lighting.pems.face_size(), lighting.pems.format())
                    as f64,
            pem_dense_bytes: lighting.pems.n_regions() as u64
                * crate::pem::bytes_per_pem(lighting.pems.face_size(), lighting.pems.format()),
            diffuse_level: renderer.diffuse_level,
            frames: totals.frames(),
            passes,
            frame_wall_ms: totals.mean_wall_ms(),
            memory: renderer.memory().clone(),
        }
    }
}
