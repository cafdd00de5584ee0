//! The renderer as a library a window embeds: a frame is prepared
//! ([`Renderer::prepare`]), encoded into a target ([`Renderer::encode`]: the renderer's own
//! colour texture or a caller's offscreen one), submitted ([`Renderer::submit`]) and,
//! optionally, read back ([`Renderer::read_back`]); [`Renderer::render`] does all four. The
//! camera may move and the frame may change size between frames
//! ([`Renderer::set_camera`], [`Renderer::resize`]).
//!
//! The frame is linear HDR radiance. A display shows it through [`ToneMapPass`]: exposure,
//! one of the tone-mapping curves of [`pemlight_core::tonemap`], and the sRGB curve, drawn into
//! a swapchain texture (or any 8-bit target). Its CPU twin is
//! [`pemlight_core::tonemap::ToneMapper::to_srgb8`], the function every PNG that pemlight
//! writes goes through (parity: `tests/tonemap_pass.rs`).

use super::error::RenderError;
use super::{check_image_size, check_readback_size, frame_alloc_error, shade};
use super::{MemoryReport, Renderer};
use crate::context::GpuContext;
use crate::plumbing::{
    pipeline_layout, readback_buffer, shader_module, texture, uniform_buffer, BindLayout,
    LayoutBuilder, TexelRows, TextureSpec,
};
use pemlight_core::scene::Camera;
use pemlight_core::tonemap::ToneMapper;

/// A frame's passes, encoded by [`Renderer::encode`] and not yet submitted: one command
/// buffer per category of passes (shadow render, shadow blur, depth pre-pass, shading).
pub struct EncodedFrame {
    pub(super) categories: Vec<(&'static str, usize, wgpu::CommandBuffer)>,
}

impl std::fmt::Debug for EncodedFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.categories.iter().map(|c| c.0).collect();
        f.debug_struct("EncodedFrame")
            .field("categories", &names)
            .finish()
    }
}

impl Renderer {
    /// The format of the frame's colour target (linear radiance, `Rgba32Float` or
    /// `Rgba16Float`): a caller's target for [`Renderer::encode`] must have it.
    pub fn color_format(&self) -> wgpu::TextureFormat {
        self.shading.color_format
    }

    /// The renderer's own colour target (what [`Renderer::encode`] with `None` draws into and
    /// [`Renderer::read_back`] reads), for a pass that shows it, such as [`ToneMapPass`].
    pub fn color_view(&self) -> &wgpu::TextureView {
        &self.color_view
    }

    /// Checks that `texture` can be the target of [`Renderer::encode`].
    pub(super) fn check_target(&self, texture: &wgpu::Texture) -> Result<(), RenderError> {
        let (w, h) = (self.camera.width, self.camera.height);
        let size = texture.size();
        let reason = if (size.width, size.height) != (w, h) {
            Some(format!(
                "the target is {}x{}, the frame {w}x{h}",
                size.width, size.height
            ))
        } else if texture.format() != self.color_format() {
            Some(format!(
                "the target's format is {:?}, the frame's {:?}",
                texture.format(),
                self.color_format()
            ))
        } else if !texture
            .usage()
            .contains(wgpu::TextureUsages::RENDER_ATTACHMENT)
        {
            Some("the target lacks RENDER_ATTACHMENT usage".into())
        } else {
            None
        };
        match reason {
            Some(reason) => Err(RenderError::Setting {
                flag: "target",
                value: format!("{:?}", texture.format()),
                reason,
            }),
            None => Ok(()),
        }
    }

    /// Moves the camera for the next frame. The image size stays (change it with
    /// [`Renderer::resize`]): `camera.width` and `camera.height` must be the frame's.
    ///
    /// Errors: [`RenderError::Setting`] (`camera`) for another size or a camera whose origin,
    /// target or up is not finite, whose target is its origin or whose field of view is not
    /// in (0°, 180°).
    pub fn set_camera(&mut self, camera: Camera) -> Result<(), RenderError> {
        let bad = |reason: String| RenderError::Setting {
            flag: "camera",
            value: format!("{:?}", camera.origin),
            reason,
        };
        if (camera.width, camera.height) != (self.camera.width, self.camera.height) {
            return Err(bad(format!(
                "the camera is {}x{} and the frame {}x{}; resize the frame first",
                camera.width, camera.height, self.camera.width, self.camera.height
            )));
        }
        let finite =
            camera.origin.is_finite() && camera.target.is_finite() && camera.up.is_finite();
        if !finite || (camera.target - camera.origin).length_squared() == 0.0 {
            return Err(bad(
                "origin, target and up must be finite, the target not the origin".into(),
            ));
        }
        if camera
            .up
            .cross(camera.target - camera.origin)
            .length_squared()
            == 0.0
        {
            return Err(bad(
                "up must not be parallel to the viewing direction".into()
            ));
        }
        if !(camera.fov_y_deg > 0.0 && camera.fov_y_deg < 180.0) {
            return Err(bad(format!(
                "field of view {}° is not in (0°, 180°)",
                camera.fov_y_deg
            )));
        }
        self.camera = camera;
        Ok(())
    }

    /// Changes the frame's size (a window's new size): the colour and depth targets and the
    /// read-back buffer are made anew; the camera keeps its view.
    ///
    /// Errors: [`RenderError::ImageSize`] for a size the device cannot hold.
    pub fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) -> Result<(), RenderError> {
        if (width, height) == (self.camera.width, self.camera.height) {
            return Ok(());
        }
        let limits = ctx.device.limits();
        check_image_size(&limits, width, height)?;
        let t = FrameTargets::new(
            ctx,
            &limits,
            width,
            height,
            self.color_format(),
            self.options.msaa,
        )?;
        let frame_bytes = t.bytes();
        self.color_view = t.color_view;
        self.depth_view = t.depth_view;
        self.depth_single = None;
        self.multisampled = t.multisampled;
        self.color = t.color;
        self.readback = t.readback;
        self.readback_rows = t.readback_rows;
        self.camera.width = width;
        self.camera.height = height;
        let m = self.memory.clone();
        self.memory = MemoryReport::new(
            m.pems,
            m.shadow_maps,
            frame_bytes,
            m.geometry,
            m.environment,
            m.uniforms,
        );
        Ok(())
    }
}

/// The frame's colour and depth targets and its read-back buffer at one image size, made
/// alike by [`Renderer::new`] and [`Renderer::resize`]. With more than one sample per pixel
/// the depth target and a second colour target are multisampled; the shading passes resolve
/// that colour into `color`, which stays single-sample for the read-back and the display.
pub(super) struct FrameTargets {
    pub color: wgpu::Texture,
    pub color_view: wgpu::TextureView,
    pub depth_view: wgpu::TextureView,
    /// The multisampled colour target (`None` with one sample).
    pub multisampled: Option<wgpu::TextureView>,
    /// Samples per pixel of the depth and multisampled colour targets.
    pub samples: u32,
    /// The buffer the colour target is copied into for read-back.
    pub readback: wgpu::Buffer,
    /// The rows of that copy (the colour rows padded to the copy alignment).
    pub readback_rows: TexelRows,
    /// Bytes of the read-back buffer.
    pub readback_bytes: u64,
    /// Bytes per colour texel.
    pub texel: u32,
}

impl FrameTargets {
    /// Creates the targets of a `width` × `height` frame in `format` with `samples` samples
    /// per pixel, refusing a read-back buffer beyond `limits` and naming the size when an
    /// allocation fails.
    pub fn new(
        ctx: &GpuContext,
        limits: &wgpu::Limits,
        width: u32,
        height: u32,
        format: wgpu::TextureFormat,
        samples: u32,
    ) -> Result<FrameTargets, RenderError> {
        let texel = format.block_copy_size(None).unwrap_or(16);
        let readback_rows = TexelRows::new(width, height, 1, texel);
        let readback_bytes = readback_rows.padded_bytes();
        check_readback_size(limits, width, height, readback_bytes)?;
        let frame_error = |e| frame_alloc_error(e, width, height);
        let size = [width, height, 1];
        let attachment = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let color = texture(
            ctx,
            "frame colour",
            &TextureSpec::new(format, size, super::COLOR_USAGE),
        )
        .map_err(frame_error)?;
        let depth_spec = TextureSpec::new(shade::CAMERA_DEPTH_FORMAT, size, attachment);
        let depth =
            texture(ctx, "frame depth", &depth_spec.multisampled(samples)).map_err(frame_error)?;
        let multisampled = if samples > 1 {
            // Only drawn into and resolved: no copy or binding usage.
            let spec = TextureSpec::new(format, size, attachment).multisampled(samples);
            let t = texture(ctx, "frame multisampled colour", &spec).map_err(frame_error)?;
            Some(t.create_view(&wgpu::TextureViewDescriptor {
                label: Some("frame multisampled colour view"),
                ..Default::default()
            }))
        } else {
            None
        };
        let readback =
            readback_buffer(ctx, "frame read-back", readback_bytes).map_err(frame_error)?;
        let color_view = color.create_view(&wgpu::TextureViewDescriptor {
            label: Some("frame colour view"),
            ..Default::default()
        });
        let depth_view = depth.create_view(&wgpu::TextureViewDescriptor {
            label: Some("frame depth view"),
            ..Default::default()
        });
        Ok(FrameTargets {
            color,
            color_view,
            depth_view,
            multisampled,
            samples,
            readback,
            readback_rows,
            readback_bytes,
            texel,
        })
    }

    /// Bytes on the device: the colour target, the depth and multisampled colour targets
    /// (`samples` each per pixel) and the read-back buffer.
    pub fn bytes(&self) -> u64 {
        let size = self.color.size();
        let pixels = size.width as u64 * size.height as u64;
        let depth = 4;
        let multisampled = if self.samples > 1 {
            self.texel as u64
        } else {
            0
        };
        pixels * (self.texel as u64 + self.samples as u64 * (depth + multisampled))
            + self.readback_bytes
    }
}
/// Uniforms of the tone-map pass (`ToneMapUniforms` in `tonemap.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ToneMapUniforms {
    /// The linear factor `2^exposure` applied before the curve.
    pub scale: f32,
    /// The curve: [`ToneMapPass::curve_code`] of a [`ToneMapper`].
    pub curve: u32,
    /// 1 when the target stores values as they are (the shader applies the sRGB curve), 0
    /// for an `*Srgb` target, which encodes them itself.
    pub encode_srgb: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
    /// The top-left corner of the drawn region in the target, pixels
    /// ([`ToneMapRegion::x`], [`ToneMapRegion::y`]).
    pub origin: [f32; 2],
    /// Source texels per target pixel along x and y (1 draws texel for texel).
    pub texel_scale: [f32; 2],
}

/// Where [`ToneMapPass::encode_region`] draws: a rectangle of the target, and the size of
/// the source frame it shows there. A source smaller than the rectangle (a frame drawn at a
/// reduced resolution) is stretched over it, each target pixel showing the source texel its
/// centre falls in (nearest: the preview's blocks stay visible as blocks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ToneMapRegion {
    /// Left edge in the target, pixels.
    pub x: u32,
    /// Top edge in the target, pixels.
    pub y: u32,
    /// Width in the target, pixels (≥ 1).
    pub width: u32,
    /// Height in the target, pixels (≥ 1).
    pub height: u32,
    /// The source frame's width and height, texels (≥ 1 each).
    pub source: (u32, u32),
}

impl ToneMapRegion {
    /// The whole of a `width × height` target, texel for texel.
    pub fn whole(width: u32, height: u32) -> ToneMapRegion {
        ToneMapRegion {
            x: 0,
            y: 0,
            width,
            height,
            source: (width, height),
        }
    }

    /// The source texel that target pixel `(px, py)` (inside the region) shows: the CPU twin
    /// of the pass's lookup.
    pub fn source_texel(&self, px: u32, py: u32) -> (u32, u32) {
        let (sx, sy) = self.texel_scale();
        let tx = ((px - self.x) as f32 + 0.5) * sx;
        let ty = ((py - self.y) as f32 + 0.5) * sy;
        (
            (tx as u32).min(self.source.0.max(1) - 1),
            (ty as u32).min(self.source.1.max(1) - 1),
        )
    }

    /// Source texels per target pixel.
    fn texel_scale(&self) -> (f32, f32) {
        (
            self.source.0 as f32 / self.width.max(1) as f32,
            self.source.1 as f32 / self.height.max(1) as f32,
        )
    }
}

/// WGSL of the tone-map pass.
pub const TONEMAP_WGSL: &str = include_str!("tonemap.wgsl");

/// The tone-map / present pass (module docs): one full-screen triangle that reads the linear
/// frame texel for texel and writes display values into a target of the same size.
pub struct ToneMapPass {
    pipeline: wgpu::RenderPipeline,
    layout: BindLayout<2>,
    uniforms: wgpu::Buffer,
    target_format: wgpu::TextureFormat,
}

impl std::fmt::Debug for ToneMapPass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ToneMapPass")
            .field("target_format", &self.target_format)
            .finish_non_exhaustive()
    }
}

/// The tone-map pass's bind-group layout (group 0 of `tonemap.wgsl`).
pub fn tone_map_layout() -> LayoutBuilder {
    LayoutBuilder::new("tone-map", wgpu::ShaderStages::FRAGMENT)
        .uniform::<ToneMapUniforms>()
        .float_texture(wgpu::TextureViewDimension::D2, false)
}

impl ToneMapPass {
    /// The code of `curve` in [`ToneMapUniforms::curve`].
    pub fn curve_code(curve: ToneMapper) -> u32 {
        match curve {
            ToneMapper::PbrNeutral => 0,
            ToneMapper::Aces => 1,
            ToneMapper::Clamp => 2,
        }
    }

    /// The pass drawing into targets of `target_format` (a swapchain's format; an `*Srgb`
    /// format is encoded by the hardware, any other by the shader).
    pub fn new(
        ctx: &GpuContext,
        target_format: wgpu::TextureFormat,
    ) -> Result<ToneMapPass, RenderError> {
        let device = &ctx.device;
        let module = shader_module(ctx, "tone-map shader", TONEMAP_WGSL)?;
        let layout = tone_map_layout().build::<2>(ctx)?;
        let pipeline_layout = pipeline_layout(ctx, "tone-map", &[layout.layout()])?;
        let pipeline = ctx.checked("tone-map pipeline", 0, || {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("tone-map pipeline"),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs_fullscreen"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some("fs_tonemap"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: target_format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        })?;
        let uniforms = uniform_buffer(
            ctx,
            "tone-map uniforms",
            std::mem::size_of::<ToneMapUniforms>() as u64,
        )?;
        Ok(ToneMapPass {
            pipeline,
            layout,
            uniforms,
            target_format,
        })
    }

    /// The uniforms for `curve` at `exposure` stops on this pass's target format, drawing
    /// texel for texel from the target's corner.
    pub fn uniforms(&self, curve: ToneMapper, exposure: f32) -> ToneMapUniforms {
        ToneMapUniforms {
            scale: exposure.exp2(),
            curve: Self::curve_code(curve),
            encode_srgb: (!self.target_format.is_srgb()) as u32,
            _pad: 0,
            origin: [0.0, 0.0],
            texel_scale: [1.0, 1.0],
        }
    }

    /// The uniforms of [`ToneMapPass::uniforms`] drawing `region`.
    pub fn region_uniforms(
        &self,
        curve: ToneMapper,
        exposure: f32,
        region: &ToneMapRegion,
    ) -> ToneMapUniforms {
        let (sx, sy) = region.texel_scale();
        ToneMapUniforms {
            origin: [region.x as f32, region.y as f32],
            texel_scale: [sx, sy],
            ..self.uniforms(curve, exposure)
        }
    }

    /// A bind group reading `source` (a view of a linear frame, such as
    /// [`Renderer::color_view`]); make it anew when the frame is resized.
    pub fn bind(&self, ctx: &GpuContext, source: &wgpu::TextureView) -> wgpu::BindGroup {
        let entries = self.layout.entries([
            self.uniforms.as_entire_binding(),
            wgpu::BindingResource::TextureView(source),
        ]);
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tone-map bind group"),
            layout: self.layout.layout(),
            entries: &entries,
        })
    }

    /// Encodes the pass: `source` (bound by [`ToneMapPass::bind`]) tone mapped with `curve`
    /// at `exposure` stops into `target`, a view of this pass's format and the source's size.
    pub fn encode(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        source: &wgpu::BindGroup,
        target: &wgpu::TextureView,
        curve: ToneMapper,
        exposure: f32,
    ) {
        let size = target.texture().size();
        let region = ToneMapRegion::whole(size.width, size.height);
        self.encode_region(queue, encoder, source, target, &region, curve, exposure);
    }

    /// [`ToneMapPass::encode`] into `region` of `target` (a viewport beside a panel), the
    /// source (of `region.source`'s size) stretched over it; the rest of the target is
    /// cleared to black. A region reaching past the target is clipped to it.
    #[allow(clippy::too_many_arguments)]
    pub fn encode_region(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        source: &wgpu::BindGroup,
        target: &wgpu::TextureView,
        region: &ToneMapRegion,
        curve: ToneMapper,
        exposure: f32,
    ) {
        queue.write_buffer(
            &self.uniforms,
            0,
            bytemuck::bytes_of(&self.region_uniforms(curve, exposure, region)),
        );
        let size = target.texture().size();
        let x = region.x.min(size.width);
        let y = region.y.min(size.height);
        let w = region.width.min(size.width - x);
        let h = region.height.min(size.height - y);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("tone-map pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if w == 0 || h == 0 {
            return;
        }
        pass.set_viewport(x as f32, y as f32, w as f32, h as f32, 0.0, 1.0);
        pass.set_scissor_rect(x, y, w, h);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, source, &[]);
        pass.draw(0..3, 0..1);
    }
}
