//! The real-time renderer: image-based lighting with self-shadowing on glossy surfaces
//! (Knuth et al. 2014, §3.3–4; docs/design.md "Pipeline" steps 3–4).
//!
//! Once per environment, [`Lighting::new`] cuts the environment into N regions (median cut),
//! builds their partial environment maps (PEMs) on the GPU and calibrates λ(g). Once per
//! frame, [`Renderer::render`]
//! 1. fits an orthographic view for every light to the casters whose shadows the camera can
//!    see ([`pemlight_core::shadow_fit`]), renders the N depth views and blurs their moments
//!    into N variance shadow maps ([`shadow`]);
//! 2. draws a depth pre-pass and shades every visible pixel once with
//!    `c = kd · Σ_i VIS_i · PEM_i(n, λ(0)) + ks · Σ_i VIS_i · PEM_i(r, λ(g))` in one pass over
//!    all N PEMs of the cube array ([`shade`]), or in the paper's multi-pass scheme;
//! 3. reads the linear frame back ([`Frame`]).
//!
//! The baselines `--shadows none|ao|lights` run on the same code path (the same passes and
//! shader, a different visibility or light term). Meshes may deform between frames
//! ([`Renderer::update_mesh`] with new vertices, or [`Renderer::pose_mesh`], skinned on the
//! GPU): nothing is precomputed per mesh, and the light views are refitted every frame.
//!
//! Conventions (docs/design.md): the camera and its pixel centres are exactly those of
//! [`pemlight_core::scene::Camera::ray`] (pixel (i, j) the square [i, i+1) × [j, j+1), its
//! centre (i + ½, j + ½), rows from the top; [`RendererOptions::msaa`] samples over the
//! square, box-filtered by the resolve), so images line up with the CPU reference
//! renderer; surfaces are two-sided; shading normals are interpolated vertex normals; pixels
//! that miss the geometry show the unmasked environment (optional, default on).

#[cfg(any(test, feature = "test-support"))]
pub mod cpu_twin;
mod error;
#[cfg(any(test, feature = "test-support"))]
pub mod fixtures;
mod geometry;
mod lighting;
pub mod material;
pub mod regions;
pub mod shade;
pub mod shadow;
mod skinning;
mod stats;
mod target;
mod timing;

pub use error::RenderError;
pub use lighting::{Lighting, WEIGHTING};
pub use shadow::ShadowStrategy;
pub use skinning::rotate_pose;
pub use stats::{FrameTotals, MemoryReport, RenderStats};
pub use target::{
    tone_map_layout, EncodedFrame, ToneMapPass, ToneMapRegion, ToneMapUniforms, TONEMAP_WGSL,
};
pub use timing::{PassTime, TimeSource};

/// What a frame does with the shadow maps ([`Renderer::prepare_with`]). A viewer that must
/// answer a drag quickly on a slow device draws its interaction frames with the maps of an
/// earlier frame, or without shadows, and its final still frame with [`ShadowUpdate::Render`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ShadowUpdate {
    /// Fit the light views to the meshes and the camera, render and blur the maps (every
    /// frame of [`Renderer::render`]).
    #[default]
    Render,
    /// Keep the maps and the light views of the last [`ShadowUpdate::Render`] frame: no
    /// shadow pass runs. Exact while neither the meshes nor the camera moved; otherwise the
    /// shadows are those of the last rendered maps (a moved mesh's shadow lags, and
    /// receivers that came into view outside the old light views are lit unshadowed).
    /// Without an earlier rendered frame it renders.
    Reuse,
    /// No shadow pass, and every light unshadowed (`--no-visibility` for one frame).
    Off,
}

/// What one frame does ([`Renderer::prepare_with`]): with the shadow maps, and with its
/// samples. [`FrameOptions::default`] is the frame of [`Renderer::render`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameOptions {
    /// The shadow maps.
    pub shadows: ShadowUpdate,
    /// One sample per pixel whatever [`RendererOptions::msaa`]: the depth pre-pass and the
    /// shading draw straight into the frame's colour target (the pipelines for it are built
    /// at the first such frame). A preview's: on a software rasteriser a small frame of a
    /// detailed mesh costs mostly the shading of every triangle that covers a sample, which
    /// one sample per pixel cuts by the sample count or more.
    pub single_sample: bool,
}

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::plumbing::{encode_read, texture, TexelRows, TextureRegion, TextureSpec};
use crate::readback::map_read;
use geometry::GpuMesh;
use glam::{Mat4, Vec3};
use pemlight_core::image_io::RgbImage;
use pemlight_core::scene::settings::{RenderMode, RenderSettings, ShadowMode, ShadowSettings};
use pemlight_core::scene::{Aabb, Camera, Scene};
use pemlight_core::shadow_fit::Hexahedron;
use pemlight_core::Rgb;
use shade::{FrameUniforms, GpuLight, MeshUniforms, ShadeInputs, Shading};
use shadow::{tile_words, ShadowMaps};
use std::time::Instant;
use timing::Timestamps;

/// How a [`Renderer`] draws: the renderer's part of [`RenderSettings`] and the shadow
/// strategy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RendererOptions {
    /// Shadow mode, map size and format, blur, light-bleeding reduction.
    pub shadows: ShadowSettings,
    /// One shading pass, or the paper's multi-pass scheme.
    pub mode: RenderMode,
    /// PEMs per pass in [`RenderMode::PaperMultipass`] (12 in the paper).
    pub pems_per_pass: usize,
    /// Show the environment where no geometry is.
    pub background: bool,
    /// How the shadow depth views are rendered ([`ShadowStrategy::Atlas`] by default).
    pub strategy: ShadowStrategy,
    /// Samples per pixel of the depth pre-pass and the shading passes (1, 2, 4 or 8;
    /// `--msaa`): the frame is drawn into multisampled colour and depth targets and resolved
    /// (the box mean of the samples) into the single-sample colour target that
    /// [`Renderer::read_back`], [`Renderer::color_view`] and a caller's target of
    /// [`Renderer::encode`] get. 1 draws straight into that target, one sample at the pixel
    /// centre. The shadow maps and their blur are single-sample whatever this is.
    pub msaa: u32,
}

impl RendererOptions {
    /// The options of `settings`, with the default shadow strategy.
    pub fn from_settings(settings: &RenderSettings) -> RendererOptions {
        RendererOptions {
            shadows: settings.shadows,
            mode: settings.mode,
            pems_per_pass: settings.pems_per_pass,
            background: settings.background,
            strategy: ShadowStrategy::default(),
            msaa: settings.msaa,
        }
    }

    /// Checks the ranges: `--bleed` in [0, 1), `--blur-scale` finite and > 0,
    /// `--pems-per-pass` ≥ 1, `--msaa` one of 1, 2, 4, 8 (whether the device can
    /// multisample that many is checked by [`Renderer::new`]).
    pub fn validate(&self) -> Result<(), RenderError> {
        let s = &self.shadows;
        if !(s.bleed_reduction >= 0.0 && s.bleed_reduction < 1.0) {
            return Err(RenderError::Setting {
                flag: "--bleed",
                value: s.bleed_reduction.to_string(),
                reason: "the light-bleeding reduction must be in [0, 1)".into(),
            });
        }
        if !(s.blur_scale.is_finite() && s.blur_scale > 0.0) {
            return Err(RenderError::Setting {
                flag: "--blur-scale",
                value: s.blur_scale.to_string(),
                reason: "the blur scale must be finite and positive".into(),
            });
        }
        if self.pems_per_pass == 0 {
            return Err(RenderError::Setting {
                flag: "--pems-per-pass",
                value: "0".into(),
                reason: "a pass needs at least one PEM".into(),
            });
        }
        if !pemlight_core::scene::settings::MSAA_COUNTS.contains(&self.msaa) {
            return Err(RenderError::Setting {
                flag: "--msaa",
                value: self.msaa.to_string(),
                reason: "the sample count must be 1, 2, 4 or 8".into(),
            });
        }
        Ok(())
    }
}

impl Default for RendererOptions {
    fn default() -> Self {
        RendererOptions::from_settings(&RenderSettings::default())
    }
}

/// One rendered frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Linear radiance, rows from the top.
    pub image: RgbImage,
    /// Time of each category of passes, and of the read-back.
    pub passes: Vec<PassTime>,
    /// CPU wall time of the whole frame (update, encode, submit, wait, read-back), ms.
    pub wall_ms: f64,
}

/// A light as the renderer uses it.
#[derive(Clone, Copy, Debug)]
struct LightInfo {
    direction: Vec3,
    solid_angle: f64,
    power: [f32; 3],
}

/// The real-time renderer of one scene under one [`Lighting`] (module docs).
pub struct Renderer {
    options: RendererOptions,
    camera: Camera,
    queue: wgpu::Queue,
    meshes: Vec<GpuMesh>,
    mesh_groups: Vec<wgpu::BindGroup>,
    lights: Vec<LightInfo>,
    shadows: Option<ShadowMaps>,
    shading: Shading,
    timestamps: Option<Timestamps>,
    color_view: wgpu::TextureView,
    color: wgpu::Texture,
    depth_view: wgpu::TextureView,
    /// The multisampled colour target the shading passes draw into and resolve from (`None`
    /// with one sample, when they draw into the frame's colour target itself).
    multisampled: Option<wgpu::TextureView>,
    /// The buffer the frame's colour target is copied into for [`Renderer::read_back`].
    readback: wgpu::Buffer,
    /// The rows of that copy.
    readback_rows: TexelRows,
    diffuse_level: f32,
    env_face_size: u32,
    memory: MemoryReport,
    /// Skinned meshes ([`Renderer::add_skin`], [`Renderer::pose_mesh`]).
    skins: skinning::MeshSkins,
    /// The light views and tiles of the last frame that rendered the shadow maps, which a
    /// [`ShadowUpdate::Reuse`] frame shades with.
    last_fits: Option<Vec<(Mat4, shadow::LightShadow)>>,
    /// What the prepared frame does.
    frame: FrameOptions,
    /// The single-sample depth target of [`FrameOptions::single_sample`] frames at the
    /// frame's size (made at the first, dropped by a resize).
    depth_single: Option<wgpu::TextureView>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("options", &self.options)
            .field("meshes", &self.meshes.len())
            .field("lights", &self.lights.len())
            .finish_non_exhaustive()
    }
}

/// Checks the image size against the device (`--size`).
pub fn check_image_size(limits: &wgpu::Limits, width: u32, height: u32) -> Result<(), RenderError> {
    if width == 0 || height == 0 {
        return Err(RenderError::ImageSize {
            width,
            height,
            reason: "the image needs at least one pixel in each direction".into(),
        });
    }
    let max = limits.max_texture_dimension_2d;
    if width > max || height > max {
        return Err(RenderError::ImageSize {
            width,
            height,
            reason: format!(
                "beyond the device's max_texture_dimension_2d of {max}; at most {max}x{max} fits"
            ),
        });
    }
    Ok(())
}

/// The camera's near and far planes for `bounds`: the bounding sphere's extent along the
/// viewing axis, padded by 1 %, with the near plane kept at 10⁻⁴ of the far plane when the
/// camera is inside the sphere.
pub fn depth_range(camera: &Camera, bounds: Aabb) -> (f32, f32) {
    let (_, _, forward) = camera.basis();
    let radius = 0.5 * bounds.extent().length();
    let d = (bounds.centre() - camera.origin).dot(forward);
    let far = ((d + radius) * 1.01).max(1e-3);
    let near = ((d - radius) * 0.99).max(far * 1e-4);
    (near, far)
}

/// Checks that the read-back of a `width × height` frame (`bytes`, rows padded) fits one
/// buffer of the device (`--size`).
fn check_readback_size(
    limits: &wgpu::Limits,
    width: u32,
    height: u32,
    bytes: u64,
) -> Result<(), RenderError> {
    if bytes > limits.max_buffer_size {
        return Err(RenderError::ImageSize {
            width,
            height,
            reason: format!(
                "the frame's read-back needs {bytes} bytes, beyond the device's \
                 max_buffer_size of {}",
                limits.max_buffer_size
            ),
        });
    }
    Ok(())
}

/// A failure to allocate a frame-sized resource (the colour and depth targets, the
/// read-back), which only the image size decides, as an error of `--size`.
fn frame_alloc_error(e: GpuError, width: u32, height: u32) -> RenderError {
    match e {
        GpuError::OutOfMemory { what, bytes } => RenderError::ImageSize {
            width,
            height,
            reason: format!(
                "out of GPU memory creating {what} ({bytes} bytes); try a smaller --size"
            ),
        },
        GpuError::Wgpu { what, message } => RenderError::ImageSize {
            width,
            height,
            reason: format!("the device refused {what}: {message}"),
        },
        e => e.into(),
    }
}

/// Usage of the renderer's own colour target: drawn into, copied into the read-back buffer,
/// and read by a pass that shows it (`ToneMapPass`).
const COLOR_USAGE: wgpu::TextureUsages = wgpu::TextureUsages::RENDER_ATTACHMENT
    .union(wgpu::TextureUsages::COPY_SRC)
    .union(wgpu::TextureUsages::TEXTURE_BINDING);

impl Renderer {
    /// Uploads `scene`'s meshes and sets up every pass for `lighting` with `options`.
    ///
    /// Errors: [`RenderError::ImageSize`] (zero or too large `--size`),
    /// [`RenderError::EmptyScene`], [`RenderError::Mesh`] (a mesh that cannot be uploaded),
    /// [`RenderError::Setting`] for `--pem-format f32` on a device that cannot filter it,
    /// the shadow limits of [`shadow::plan_shadows`] (`--shadow-map`, `--lights`), the ranges
    /// of [`RendererOptions::validate`], and device errors.
    pub fn new(
        ctx: &GpuContext,
        scene: &Scene,
        lighting: &Lighting,
        options: RendererOptions,
    ) -> Result<Renderer, RenderError> {
        options.validate()?;
        let limits = ctx.device.limits();
        let camera = scene.camera;
        check_image_size(&limits, camera.width, camera.height)?;
        if scene.triangle_count() == 0 {
            return Err(RenderError::EmptyScene {
                meshes: scene.meshes.len(),
            });
        }
        let n = lighting.len();
        let lights: Vec<LightInfo> = lighting
            .lights
            .lights
            .iter()
            .map(|l| LightInfo {
                direction: l.direction,
                solid_angle: l.solid_angle,
                power: l.power.map(|p| p as f32),
            })
            .collect();

        let shadows = if options.shadows.mode.uses_shadow_maps() && options.shadows.visibility {
            // Only the regions method blends fine and wide moments (contact hardening): the
            // paper's pipeline and the baselines keep one blur per light.
            let settings = ShadowSettings {
                contact: options.shadows.contact && options.shadows.mode == ShadowMode::Regions,
                ..options.shadows
            };
            Some(ShadowMaps::new(ctx, n, &settings, options.strategy)?)
        } else {
            None
        };
        // Without shadows the moments binding still needs a texture: one texel.
        let dummy_moments = match &shadows {
            Some(_) => None,
            None => {
                let spec = TextureSpec::new(
                    wgpu::TextureFormat::Rg32Float,
                    [1, 1, 1],
                    wgpu::TextureUsages::TEXTURE_BINDING,
                );
                let t = texture(ctx, "unused shadow moments", &spec)?;
                Some(t.create_view(&wgpu::TextureViewDescriptor {
                    label: Some("unused shadow moments view"),
                    dimension: Some(wgpu::TextureViewDimension::D2Array),
                    ..Default::default()
                }))
            }
        };
        let moments = match (&shadows, &dummy_moments) {
            (Some(s), _) => s.moments_view(),
            (None, Some(v)) => v,
            (None, None) => unreachable!("a dummy exists whenever the shadow maps do not"),
        };
        let region_data = regions::region_data(&lighting.regions);
        let color_format = shade::frame_color_format(ctx, options.mode, options.msaa)?;
        let shading = Shading::new(
            ctx,
            options.shadows.mode,
            n,
            options.mode,
            options.pems_per_pass,
            options.background,
            color_format,
            options.msaa,
            &ShadeInputs {
                pem_texels: lighting.pems.texels_buffer(),
                pem_pages: lighting.pems.pages_buffer(),
                pem_scales: lighting.pems.scales_buffer(),
                moments,
                environment: &lighting.cube,
                regions: &region_data,
                tables: &lighting.tables(),
            },
        )?;

        let mut meshes = Vec::with_capacity(scene.meshes.len());
        let mut uniform_bytes = 0u64;
        let mut mesh_groups = Vec::with_capacity(scene.meshes.len());
        let mut textures = material::TextureCache::default();
        for (i, m) in scene.meshes.iter().enumerate() {
            let gpu = GpuMesh::new(ctx, i, m, &mut textures)?;
            let (group, bytes) = material_bind_group(
                ctx,
                &shading,
                lighting,
                options.shadows.mode,
                i,
                &m.material,
                &gpu,
            )?;
            mesh_groups.push(group);
            uniform_bytes += bytes;
            meshes.push(gpu);
        }

        // The GGX ladder is the lighting's, shared by its renderers; counted once here.
        if options.shadows.mode == ShadowMode::Regions
            && scene
                .meshes
                .iter()
                .any(|m| m.material.kind() == pemlight_core::scene::ModelKind::Gltf)
        {
            uniform_bytes += lighting.gpu_ggx(ctx)?.bytes;
        }
        let (w, h) = (camera.width, camera.height);
        let targets =
            target::FrameTargets::new(ctx, &limits, w, h, shading.color_format, options.msaa)?;
        let frame_bytes = targets.bytes();
        let target::FrameTargets {
            color,
            color_view,
            depth_view,
            multisampled,
            readback,
            readback_rows,
            ..
        } = targets;
        let timestamps = Timestamps::new(ctx)?;

        let memory = MemoryReport::new(
            lighting.pems.bytes(),
            shadows.as_ref().map_or(0, |s| s.bytes()),
            frame_bytes,
            meshes.iter().map(GpuMesh::bytes).sum::<u64>() + uniform_bytes,
            shading.env_bytes,
            shading.buffer_bytes(),
        );
        Ok(Renderer {
            options,
            camera,
            queue: ctx.queue.clone(),
            meshes,
            mesh_groups,
            lights,
            shadows,
            shading,
            timestamps,
            color_view,
            color,
            depth_view,
            multisampled,
            readback,
            readback_rows,
            diffuse_level: lighting.calibration.level_for_gloss(0.0),
            env_face_size: lighting.cube.size as u32,
            memory,
            skins: Default::default(),
            last_fits: None,
            frame: FrameOptions::default(),
            depth_single: None,
        })
    }

    /// Replaces the vertex positions and normals of mesh `index` for the next frame (same
    /// vertex count, same triangles). Nothing else is rebuilt: the PEMs are per environment,
    /// and the light views are refitted to the new bounds by every [`Renderer::render`].
    ///
    /// Errors: [`RenderError::NoSuchMesh`]; [`RenderError::Mesh`] for a vertex count that
    /// differs from the mesh's or a non-finite value.
    pub fn update_mesh(
        &mut self,
        index: usize,
        positions: &[Vec3],
        normals: &[Vec3],
    ) -> Result<(), RenderError> {
        let meshes = self.meshes.len();
        let mesh = self
            .meshes
            .get_mut(index)
            .ok_or(RenderError::NoSuchMesh { index, meshes })?;
        mesh.update(&self.queue, index, positions, normals)
    }

    /// Replaces the tangents of mesh `index` for the next frame (a normal-mapped mesh whose
    /// vertices [`Renderer::update_mesh`] moved: a sequence frame's tangents,
    /// `pemlight_core::scene::MeshUpdate::Vertices`).
    ///
    /// Errors: [`RenderError::NoSuchMesh`]; [`RenderError::Mesh`] for a count that differs
    /// from the mesh's vertices or a non-finite tangent.
    pub fn update_tangents(
        &mut self,
        index: usize,
        tangents: &[glam::Vec4],
    ) -> Result<(), RenderError> {
        let meshes = self.meshes.len();
        let mesh = self
            .meshes
            .get_mut(index)
            .ok_or(RenderError::NoSuchMesh { index, meshes })?;
        mesh.update_tangents(&self.queue, index, tangents)
    }

    /// The options the renderer was made with.
    pub fn options(&self) -> &RendererOptions {
        &self.options
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Bounds of all meshes as they are now.
    pub fn bounds(&self) -> Aabb {
        self.meshes
            .iter()
            .fold(Aabb::EMPTY, |b, m| b.union(m.bounds))
    }

    /// The shadow maps (`None` with `--shadows none`), for tests and reports.
    pub fn shadow_maps(&self) -> Option<&ShadowMaps> {
        self.shadows.as_ref()
    }

    /// Bytes on the device by resource category.
    pub fn memory(&self) -> &MemoryReport {
        &self.memory
    }

    /// Triangles drawn per view.
    pub fn triangles(&self) -> usize {
        self.meshes.iter().map(|m| m.index_count as usize / 3).sum()
    }

    /// Number of lights.
    pub fn light_count(&self) -> usize {
        self.lights.len()
    }

    /// Renders one frame and reads it back: [`Renderer::prepare`], [`Renderer::encode`] into
    /// the renderer's own colour target, [`Renderer::submit`] with the read-back copy, and
    /// [`Renderer::read_back`].
    pub fn render(&mut self, ctx: &GpuContext) -> Result<Frame, RenderError> {
        let start = Instant::now();
        self.prepare(ctx)?;
        let encoded = self.encode(ctx, None)?;
        let mut passes = self.submit(ctx, encoded, true)?;
        let t0 = Instant::now();
        let image = self.read_back(ctx)?;
        passes.push(PassTime {
            name: "read-back".to_string(),
            passes: 1,
            ms: t0.elapsed().as_secs_f64() * 1e3,
            source: TimeSource::WallClock,
        });
        Ok(Frame {
            image,
            passes,
            wall_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// The first step of a frame: fits the light views to the meshes as they are now and the
    /// camera's frustum, and writes the frame's uniforms and lights
    /// ([`Renderer::prepare_with`] [`ShadowUpdate::Render`]).
    pub fn prepare(&mut self, ctx: &GpuContext) -> Result<(), RenderError> {
        self.prepare_with(ctx, FrameOptions::default()).map(|_| ())
    }

    /// Builds the single-sample pipelines that the first [`FrameOptions::single_sample`]
    /// frame of a multisampled renderer would build (shader compilation: half a second on
    /// lavapipe), so that a viewer's first preview frame is as quick as the next ones.
    pub fn build_single_sample(&mut self, ctx: &GpuContext) -> Result<(), RenderError> {
        self.shading.ensure_single(ctx)
    }

    /// [`Renderer::prepare`] with a choice of what the frame does with the shadow maps and
    /// its samples; [`Renderer::encode`] then encodes the shadow passes only for
    /// [`ShadowUpdate::Render`]. Returns what the frame does: a `Reuse` without an earlier
    /// rendered frame renders, without shadow maps (`--shadows none`, `--no-visibility`)
    /// every choice is `Off`, and a single-sample renderer's frames are never
    /// `single_sample` (they are anyway).
    pub fn prepare_with(
        &mut self,
        ctx: &GpuContext,
        frame: FrameOptions,
    ) -> Result<FrameOptions, RenderError> {
        let update = match (&self.shadows, frame.shadows, &self.last_fits) {
            (None, _, _) => ShadowUpdate::Off,
            (Some(_), ShadowUpdate::Reuse, None) => ShadowUpdate::Render,
            (Some(_), u, _) => u,
        };
        let single_sample = frame.single_sample && self.options.msaa > 1;
        if single_sample {
            self.shading.ensure_single(ctx)?;
            if self.depth_single.is_none() {
                let (w, h) = (self.camera.width, self.camera.height);
                let spec = TextureSpec::new(
                    shade::CAMERA_DEPTH_FORMAT,
                    [w, h, 1],
                    wgpu::TextureUsages::RENDER_ATTACHMENT,
                );
                let t = texture(ctx, "frame single-sample depth", &spec)
                    .map_err(|e| frame_alloc_error(e, w, h))?;
                self.depth_single = Some(t.create_view(&wgpu::TextureViewDescriptor {
                    label: Some("frame single-sample depth view"),
                    ..Default::default()
                }));
            }
        }
        self.frame = FrameOptions {
            shadows: update,
            single_sample,
        };
        let bounds = self.bounds();
        let camera = self.camera;
        let (near, far) = depth_range(&camera, bounds);
        let clip_from_world = camera.clip_from_view(near, far) * camera.view_from_world();

        let no_tile = shadow::Tile {
            page: 0,
            origin: [0, 0],
            size: 1,
        };
        let unshadowed = shadow::LightShadow {
            wide_tile: no_tile,
            fine_tile: no_tile,
            sigma_wide: 0.0,
            sigma_fine: 0.0,
            slope: 0.0,
            depth_range: 1.0,
            contact: false,
        };
        let kept = match update {
            ShadowUpdate::Render => None,
            _ => self.last_fits.clone(),
        };
        let fits: Vec<(Mat4, shadow::LightShadow)> = match (&mut self.shadows, kept) {
            (Some(_), Some(kept)) => kept,
            (Some(s), None) if update == ShadowUpdate::Render => {
                let dirs: Vec<(Vec3, f64)> = self
                    .lights
                    .iter()
                    .map(|l| (l.direction, l.solid_angle))
                    .collect();
                let fit_meshes: Vec<_> = self.meshes.iter().map(GpuMesh::fit_mesh).collect();
                let frustum = Hexahedron::from_clip(clip_from_world);
                let fits: Vec<_> = s
                    .update(ctx, &dirs, &fit_meshes, Some(&frustum))
                    .into_iter()
                    .map(|(f, shadow)| (f.light_from_world, shadow))
                    .collect();
                self.last_fits = Some(fits.clone());
                fits
            }
            _ => vec![(Mat4::IDENTITY, unshadowed); self.lights.len()],
        };
        let gpu_lights: Vec<GpuLight> = self
            .lights
            .iter()
            .zip(&fits)
            .map(|(l, (m, sh))| GpuLight {
                light_from_world: m.to_cols_array_2d(),
                direction: l.direction.to_array(),
                solid_angle: l.solid_angle as f32,
                power: l.power,
                contact: sh.contact as u32,
                depth_range: sh.depth_range,
                penumbra_slope: sh.slope,
                sigma_fine: sh.sigma_fine,
                sigma_wide: sh.sigma_wide,
                wide_tile: tile_words(sh.wide_tile),
                fine_tile: tile_words(sh.fine_tile),
            })
            .collect();
        let (right, up, forward) = camera.basis();
        let s = &self.options.shadows;
        let uniforms = FrameUniforms {
            clip_from_world: clip_from_world.to_cols_array_2d(),
            camera_origin: camera.origin.to_array(),
            n_lights: self.lights.len() as u32,
            camera_right: right.to_array(),
            tan_half_fov: (0.5 * camera.fov_y_deg.to_radians()).tan(),
            camera_up: up.to_array(),
            aspect: camera.width as f32 / camera.height as f32,
            camera_forward: forward.to_array(),
            visibility: (s.visibility && self.shadows.is_some() && update != ShadowUpdate::Off)
                as u32,
            image_size: [camera.width as f32, camera.height as f32],
            diffuse_level: self.diffuse_level,
            bleed: s.bleed_reduction,
            min_variance: shadow::min_variance(s.format),
            depth_bias: shadow::DEPTH_BIAS,
            shadow_map_size: s.map_size,
            env_face_size: self.env_face_size,
        };
        ctx.queue
            .write_buffer(&self.shading.frame_buffer, 0, bytemuck::bytes_of(&uniforms));
        ctx.queue.write_buffer(
            &self.shading.lights_buffer,
            0,
            bytemuck::cast_slice(&gpu_lights),
        );
        Ok(self.frame)
    }

    /// The second step of a frame: encodes its passes (one command buffer per category of
    /// passes; the shadow passes only when the prepared frame renders the shadow maps,
    /// [`Renderer::prepare_with`]) drawing into `target`, a view of a texture of the camera's size in
    /// [`Renderer::color_format`] with `RENDER_ATTACHMENT` usage (a caller's offscreen
    /// texture), or into the renderer's own colour target when `None`.
    ///
    /// Errors: [`RenderError::Setting`] (`target`) for a view of another size or format;
    /// device errors.
    pub fn encode(
        &self,
        ctx: &GpuContext,
        target: Option<&wgpu::TextureView>,
    ) -> Result<EncodedFrame, RenderError> {
        let color_view = match target {
            Some(view) => {
                self.check_target(view.texture())?;
                view
            }
            None => &self.color_view,
        };
        let ts = self.timestamps.as_ref();
        let meshes: Vec<(&GpuMesh, &wgpu::BindGroup)> =
            self.meshes.iter().zip(&self.mesh_groups).collect();
        let encoder = |label: &str| {
            ctx.device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
        };
        let mut categories: Vec<(&'static str, usize, wgpu::CommandBuffer)> = Vec::new();
        ctx.checked("frame encoding", 0, || {
            let mut k = 0u32;
            let shadows = match self.frame.shadows {
                ShadowUpdate::Render => self.shadows.as_ref(),
                ShadowUpdate::Reuse | ShadowUpdate::Off => None,
            };
            if let Some(sh) = shadows {
                let mut e = encoder("shadow depth encoder");
                let pages = sh.encode_depth(&mut e, &self.meshes, &self.mesh_groups, ts, k);
                categories.push(("shadow render", pages, e.finish()));
                k += 1;
                let mut e = encoder("shadow blur encoder");
                let batches = sh.encode_blur(&mut e, ts, k);
                categories.push(("shadow blur", batches, e.finish()));
                k += 1;
            }
            // A single-sample frame draws straight into the colour target, with its own depth.
            let single = match (&self.depth_single, self.frame.single_sample) {
                (Some(depth), true) => Some(depth),
                _ => None,
            };
            let depth = single.unwrap_or(&self.depth_view);
            let mut e = encoder("depth pre-pass encoder");
            self.shading
                .encode_prepass(&mut e, depth, &meshes, ts, k, single.is_some());
            categories.push(("depth pre-pass", 1, e.finish()));
            k += 1;
            let mut e = encoder("shading encoder");
            let target = shade::ShadeTarget {
                color: color_view,
                multisampled: match single {
                    Some(_) => None,
                    None => self.multisampled.as_ref(),
                },
                depth,
            };
            self.shading
                .encode_shading(&mut e, &target, &meshes, ts, k, single.is_some());
            categories.push(("shading", self.shading.pass_count(), e.finish()));
        })?;
        Ok(EncodedFrame { categories })
    }

    /// The third step of a frame: submits `frame`'s passes, with the copy of the renderer's
    /// own colour target into its read-back buffer when `copy` is set, waits for the device,
    /// and returns the time of each category of passes (the `timing` module).
    pub fn submit(
        &self,
        ctx: &GpuContext,
        frame: EncodedFrame,
        copy: bool,
    ) -> Result<Vec<PassTime>, RenderError> {
        let categories = frame.categories;
        let ts = self.timestamps.as_ref();
        let mut final_encoder =
            ctx.device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("frame read-back encoder"),
                });
        if let Some(t) = ts {
            t.resolve(&mut final_encoder, categories.len() as u32);
        }
        if copy {
            encode_read(
                &mut final_encoder,
                &self.color,
                &TextureRegion::level(&self.color, 0),
                &self.readback_rows,
                &self.readback,
            );
        }

        let mut passes = Vec::with_capacity(categories.len() + 1);
        match ts {
            Some(t) => {
                let names: Vec<(&'static str, usize)> =
                    categories.iter().map(|(n, p, _)| (*n, *p)).collect();
                let buffers = categories.into_iter().map(|(_, _, b)| b);
                ctx.checked("frame submission", 0, || {
                    ctx.queue
                        .submit(buffers.chain(std::iter::once(final_encoder.finish())));
                })?;
                ctx.wait()?;
                let ms = t.read_ms(ctx, names.len() as u32)?;
                for ((name, count), ms) in names.into_iter().zip(ms) {
                    passes.push(PassTime {
                        name: name.to_string(),
                        passes: count,
                        ms,
                        source: TimeSource::GpuTimestamp,
                    });
                }
            }
            None => {
                for (name, count, buffer) in categories {
                    let t0 = Instant::now();
                    ctx.checked("frame submission", 0, || {
                        ctx.queue.submit([buffer]);
                    })?;
                    ctx.wait()?;
                    passes.push(PassTime {
                        name: name.to_string(),
                        passes: count,
                        ms: t0.elapsed().as_secs_f64() * 1e3,
                        source: TimeSource::WallClock,
                    });
                }
                ctx.queue.submit([final_encoder.finish()]);
            }
        }
        Ok(passes)
    }

    /// The optional last step of a frame: maps the read-back buffer that
    /// [`Renderer::submit`] with `copy` filled and decodes it as a linear image.
    pub fn read_back(&self, ctx: &GpuContext) -> Result<RgbImage, RenderError> {
        let bytes = map_read(
            ctx,
            &self.readback,
            self.readback_rows.padded_bytes(),
            "frame read-back",
        )?;
        Ok(self.decode(&bytes))
    }

    /// The read-back rows as a linear image (alpha dropped).
    fn decode(&self, bytes: &[u8]) -> RgbImage {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let texels = self.readback_rows.unpad(bytes);
        let row = self.readback_rows.row_bytes() as usize;
        let mut img = RgbImage::filled(w, h, Rgb::ZERO);
        let half = self.shading.color_format == wgpu::TextureFormat::Rgba16Float;
        for y in 0..h {
            let line = &texels[y * row..];
            for x in 0..w {
                let c = if half {
                    let t: &[half::f16] = bytemuck::cast_slice(&line[x * 8..x * 8 + 8]);
                    Rgb::new(t[0].to_f32(), t[1].to_f32(), t[2].to_f32())
                } else {
                    let t: &[f32] = bytemuck::cast_slice(&line[x * 16..x * 16 + 16]);
                    Rgb::new(t[0], t[1], t[2])
                };
                *img.get_mut(x, y) = c;
            }
        }
        img
    }

    /// Statistics of `frames` rendered frames (per-pass times averaged over them) for
    /// `pemlight render --json`.
    pub fn stats(&self, ctx: &GpuContext, lighting: &Lighting, frames: &[Frame]) -> RenderStats {
        RenderStats::new(ctx, self, lighting, &frames.iter().collect())
    }

    /// The statistics of the frames summed in `totals` (a long sequence keeps those instead
    /// of its frames).
    pub fn stats_of(
        &self,
        ctx: &GpuContext,
        lighting: &Lighting,
        totals: &FrameTotals,
    ) -> RenderStats {
        RenderStats::new(ctx, self, lighting, totals)
    }

    /// Replaces the material of every mesh for the next frame: `materials[i]` becomes mesh
    /// `i`'s (one per mesh of the scene, in scene order, the ground included). Nothing else
    /// is rebuilt: the PEMs, the lights and the shadow maps do not depend on the materials
    /// (docs/design.md "Pipeline"), so a quality sweep over the glossiness g reuses one renderer.
    /// `lighting` must be the one the renderer was made with: its calibration gives the
    /// glossy MIP level λ(g) (docs/design.md "Glossiness → level"). A mesh's kd texture stays and
    /// is multiplied onto the new kd, as in [`Renderer::new`].
    ///
    /// Errors: [`RenderError::Setting`] (`materials`) when the count differs from the
    /// meshes'; [`RenderError::Mesh`] for a kd or ks that is not finite and non-negative or a
    /// gloss outside [0, 1]; device errors. On error no material has changed.
    pub fn set_materials(
        &mut self,
        ctx: &GpuContext,
        lighting: &Lighting,
        materials: &[pemlight_core::scene::Material],
    ) -> Result<(), RenderError> {
        if materials.len() != self.meshes.len() {
            return Err(RenderError::Setting {
                flag: "materials",
                value: materials.len().to_string(),
                reason: format!(
                    "set_materials needs one material per mesh, and the scene has {} meshes",
                    self.meshes.len()
                ),
            });
        }
        for (i, (m, gpu)) in materials.iter().zip(&self.meshes).enumerate() {
            m.validate().map_err(|reason| RenderError::Mesh {
                index: i,
                name: gpu.name.clone(),
                reason: format!("set_materials: {reason}"),
            })?;
        }
        let mut groups = Vec::with_capacity(materials.len());
        for (i, (m, gpu)) in materials.iter().zip(&self.meshes).enumerate() {
            // The old group and its buffer are freed when replaced.
            let mode = self.options.shadows.mode;
            groups.push(material_bind_group(ctx, &self.shading, lighting, mode, i, m, gpu)?.0);
        }
        self.mesh_groups = groups;
        for (m, gpu) in materials.iter().zip(&mut self.meshes) {
            gpu.masked = matches!(m.alpha_mode(), pemlight_core::scene::AlphaMode::Mask { .. });
        }
        Ok(())
    }
}

/// The uniforms of mesh `index` with `material` (its glossiness mapped to a PEM level by the
/// set's calibration, §3.2) in a new buffer, and the bind group that keeps that buffer alive
/// (with, in the regions method, the material's prefiltered glossy cube); also the bytes of
/// the buffer and the cube. Used by [`Renderer::new`] and [`Renderer::set_materials`].
fn material_bind_group(
    ctx: &GpuContext,
    shading: &Shading,
    lighting: &Lighting,
    mode: ShadowMode,
    index: usize,
    material: &pemlight_core::scene::Material,
    gpu: &GpuMesh,
) -> Result<(wgpu::BindGroup, u64), RenderError> {
    use pemlight_core::scene::{AlphaMode, Material};
    let mut uniforms = MeshUniforms {
        kd: [0.0; 3],
        glossy_level: 0.0,
        ks: [0.0; 3],
        phong_exponent: 1.0,
        base_color: [0.0; 4],
        emissive: [0.0; 3],
        model: shade::MODEL_PHONG,
        sheen_color: [0.0; 3],
        sheen_roughness: 0.0,
        metallic: 0.0,
        roughness: 0.0,
        normal_scale: 1.0,
        occlusion_strength: 0.0,
        alpha_cutoff: -1.0,
        glossy_kind: regions::GLOSSY_NONE,
        glossy_scale: 1.0,
        receives_shadows: gpu.shadows.receives() as u32,
        textures: gpu.texture_rows,
        horizon: [[1.0; 4]; 16],
    };
    // The glossy cube the mesh binds, and the bytes it adds (a Phong lobe's own cube; the
    // GGX ladder is the lighting's and counted there).
    let mut phong_cube = None;
    let mut ggx = None;
    match material {
        Material::Phong(p) => {
            let lobe = p.lobe();
            let kind = match mode {
                ShadowMode::Regions => regions::glossy_kind(lobe, p.ks.max_element() > 0.0),
                _ => regions::GLOSSY_NONE,
            };
            if kind == regions::GLOSSY_PHONG {
                phong_cube = Some(regions::upload_glossy_cube(
                    ctx,
                    &format!("mesh {index} prefiltered glossy cube"),
                    &lighting.prefiltered(lobe),
                )?);
            }
            let horizon = pemlight_core::model::HorizonTable::new(lobe).values;
            uniforms.kd = p.kd.to_array();
            uniforms.ks = p.ks.to_array();
            uniforms.glossy_level = match mode {
                ShadowMode::Regions => {
                    regions::share_level(lighting.calibration.level_for_gloss(p.gloss), lobe)
                }
                _ => lighting.calibration.level_for_gloss(p.gloss),
            };
            uniforms.phong_exponent = p.phong_exponent().min(shade::MAX_PHONG_EXPONENT);
            uniforms.glossy_kind = kind;
            uniforms.glossy_scale = phong_cube.as_ref().map_or(1.0, |g| g.scale);
            uniforms.horizon = std::array::from_fn(|k| std::array::from_fn(|j| horizon[4 * k + j]));
        }
        Material::Pbr(p) => {
            uniforms.model = shade::MODEL_GLTF;
            uniforms.base_color = p.base_color.extend(p.alpha).to_array();
            uniforms.emissive = p.emissive.to_array();
            uniforms.sheen_color = p.sheen_color.to_array();
            uniforms.sheen_roughness = p.sheen_roughness;
            uniforms.metallic = p.metallic;
            uniforms.roughness = p.roughness;
            uniforms.normal_scale = p.normal_scale;
            uniforms.occlusion_strength = p.occlusion_strength;
            if let AlphaMode::Mask { cutoff } = p.alpha_mode {
                uniforms.alpha_cutoff = cutoff;
            }
            if mode == ShadowMode::Regions {
                let g = lighting.gpu_ggx(ctx)?;
                uniforms.glossy_scale = g.scale;
                ggx = Some(g);
            }
        }
    }
    let buffer = crate::plumbing::buffer_with(
        ctx,
        &format!("mesh {index} uniforms"),
        bytemuck::bytes_of(&uniforms),
        wgpu::BufferUsages::UNIFORM,
    )?;
    let view = match (&phong_cube, &ggx) {
        (Some(c), _) => &c.view,
        (None, Some(g)) => &g.view,
        (None, None) => &shading.no_glossy,
    };
    Ok((
        shading.mesh_bind_group(ctx, index, &buffer, gpu, view)?,
        buffer.size() + phong_cube.as_ref().map_or(0, |g| g.bytes),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_and_oversized_images_name_the_flag() {
        let limits = wgpu::Limits::default();
        let msg = check_image_size(&limits, 0, 10).unwrap_err().to_string();
        assert!(msg.contains("--size 0x10"), "{msg}");
        let max = limits.max_texture_dimension_2d;
        let msg = check_image_size(&limits, max + 1, 10)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("max_texture_dimension_2d"), "{msg}");
        assert!(check_image_size(&limits, 64, 64).is_ok());
    }

    /// A frame that the device cannot hold blames `--size`, not the lights or the faces
    /// (whose out-of-memory hint is the generic one).
    #[test]
    fn frame_allocations_blame_the_image_size() {
        let limits = wgpu::Limits {
            max_buffer_size: 1 << 20,
            ..wgpu::Limits::default()
        };
        let msg = check_readback_size(&limits, 1024, 1024, 16 << 20)
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("--size 1024x1024") && msg.contains("max_buffer_size"),
            "{msg}"
        );
        assert!(check_readback_size(&limits, 16, 16, 4096).is_ok());
        let oom = GpuError::OutOfMemory {
            what: "frame colour".into(),
            bytes: 1 << 32,
        };
        let msg = frame_alloc_error(oom, 16384, 16384).to_string();
        assert!(msg.starts_with("--size 16384x16384"), "{msg}");
        assert!(
            !msg.contains("--lights") && !msg.contains("--face"),
            "{msg}"
        );
    }

    #[test]
    fn options_refuse_out_of_range_settings() {
        let mut o = RendererOptions::default();
        assert!(o.validate().is_ok());
        o.shadows.bleed_reduction = 1.0;
        assert!(o.validate().unwrap_err().to_string().contains("--bleed 1"));
        o.shadows.bleed_reduction = 0.2;
        o.shadows.blur_scale = -1.0;
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--blur-scale"));
        o.shadows.blur_scale = 1.0;
        o.pems_per_pass = 0;
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--pems-per-pass"));
    }

    /// The bounding sphere lies between the planes, and a camera inside it keeps a positive
    /// near plane.
    #[test]
    fn depth_range_brackets_the_bounds() {
        let bounds = Aabb {
            min: Vec3::splat(-1.0),
            max: Vec3::splat(1.0),
        };
        let camera = Camera {
            origin: Vec3::new(0.0, 0.0, 10.0),
            target: Vec3::ZERO,
            up: Vec3::Y,
            fov_y_deg: 40.0,
            width: 8,
            height: 8,
        };
        let r = 3f32.sqrt();
        let (near, far) = depth_range(&camera, bounds);
        assert!(
            near < 10.0 - r && near > 0.0 && far > 10.0 + r,
            "{near} {far}"
        );
        let inside = Camera {
            origin: Vec3::ZERO,
            target: Vec3::Z,
            ..camera
        };
        let (near, far) = depth_range(&inside, bounds);
        assert!(near > 0.0 && near < 1e-3 && far > r, "{near} {far}");
    }
}
