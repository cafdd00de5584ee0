//! The renderer as a library a window embeds (`render/target.rs`): a frame drawn step by
//! step (`prepare`, `encode` into a caller's texture, `submit`, `read_back`) is bit for bit
//! the frame of `render`; `set_camera` and `resize` give the frame of a renderer built with
//! that camera; a target of the wrong size or format is refused. Small on purpose (64×64,
//! faces of 32, N = 6, 64² shadow maps); each test prints why and passes without a device
//! (unless `PEMLIGHT_REQUIRE_GPU=1`).

mod render_support;

use glam::Vec3;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{Camera, Scene};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::{FrameOptions, RenderError, Renderer, ShadowUpdate};
use render_support::*;

/// Lights of the test lighting: few, so the test stays fast; the claims do not depend on N.
const LIGHTS: usize = 6;

fn sphere_scene(camera: Camera) -> Scene {
    scene(
        vec![
            uv_sphere(
                Vec3::new(0.0, 1.0, 0.0),
                1.0,
                24,
                36,
                material(0.4, 0.4, 0.8),
            ),
            quad(0.0, 0.0, 0.0, 3.0, material(0.5, 0.0, 0.0)),
        ],
        camera,
    )
}

fn first_camera() -> Camera {
    camera(Vec3::new(2.5, 2.5, 4.0), Vec3::new(0.0, 0.7, 0.0), 45.0)
}

/// A caller's offscreen target of the renderer's size and format.
fn offscreen(ctx: &pemlight_gpu::GpuContext, r: &Renderer, w: u32, h: u32) -> wgpu::Texture {
    ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("test offscreen target"),
        size: wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: r.color_format(),
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    })
}

#[test]
fn step_by_step_frames_are_the_frames_of_render() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    for mode in [ShadowMode::Regions, ShadowMode::Paper, ShadowMode::None] {
        let s = sphere_scene(first_camera());
        let mut a = Renderer::new(&ctx, &s, &lighting, options(mode)).unwrap();
        let mut b = Renderer::new(&ctx, &s, &lighting, options(mode)).unwrap();
        let whole = a.render(&ctx).unwrap();
        b.prepare(&ctx).unwrap();
        let encoded = b.encode(&ctx, None).unwrap();
        let passes = b.submit(&ctx, encoded, true).unwrap();
        let stepped = b.read_back(&ctx).unwrap();
        assert_eq!(whole.image.data, stepped.data, "{mode:?}");
        // The same categories as render's, without its read-back.
        let names: Vec<&str> = passes.iter().map(|p| p.name.as_str()).collect();
        let whole_names: Vec<&str> = whole.passes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, whole_names[..whole_names.len() - 1], "{mode:?}");

        // Into a caller's texture: the renderer's own target is left as it was (black, from
        // a fresh renderer's first frame drawn elsewhere), and the caller's holds the frame.
        let mut c = Renderer::new(&ctx, &s, &lighting, options(mode)).unwrap();
        let target = offscreen(&ctx, &c, IMAGE, IMAGE);
        let view = target.create_view(&wgpu::TextureViewDescriptor::default());
        c.prepare(&ctx).unwrap();
        let encoded = c.encode(&ctx, Some(&view)).unwrap();
        c.submit(&ctx, encoded, true).unwrap();
        let own = c.read_back(&ctx).unwrap();
        assert!(
            own.data.iter().all(|p| p.max_element() == 0.0),
            "{mode:?}: the renderer's own target was drawn into"
        );
        let bytes = read_texture(&ctx, &target, c.color_format());
        assert_eq!(bytes, whole.image.data, "{mode:?}: the caller's target");
    }
}

/// The texels of a linear RGBA float target as RGB.
fn read_texture(
    ctx: &pemlight_gpu::GpuContext,
    texture: &wgpu::Texture,
    format: wgpu::TextureFormat,
) -> Vec<pemlight_core::Rgb> {
    let size = texture.size();
    let texel = format.block_copy_size(None).unwrap();
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let row = (size.width * texel).div_ceil(align) * align;
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("test target read-back"),
        size: row as u64 * size.height as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut e = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("test target copy"),
        });
    e.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: Some(size.height),
            },
        },
        size,
    );
    ctx.queue.submit([e.finish()]);
    let bytes =
        pemlight_gpu::readback::map_read(ctx, &buffer, buffer.size(), "test target").unwrap();
    let mut out = Vec::new();
    for y in 0..size.height as usize {
        for x in 0..size.width as usize {
            let at = y * row as usize + x * texel as usize;
            let c = if texel == 8 {
                let t: &[half::f16] = bytemuck::cast_slice(&bytes[at..at + 8]);
                pemlight_core::Rgb::new(t[0].to_f32(), t[1].to_f32(), t[2].to_f32())
            } else {
                let t: &[f32] = bytemuck::cast_slice(&bytes[at..at + 16]);
                pemlight_core::Rgb::new(t[0], t[1], t[2])
            };
            out.push(c);
        }
    }
    out
}

#[test]
fn a_moved_camera_and_a_new_size_give_the_frame_of_a_new_renderer() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    let mode = ShadowMode::Regions;
    let mut moved = Renderer::new(
        &ctx,
        &sphere_scene(first_camera()),
        &lighting,
        options(mode),
    )
    .unwrap();
    moved.render(&ctx).unwrap();
    let second = Camera {
        width: 48,
        height: 40,
        ..camera(Vec3::new(-3.0, 1.5, 3.0), Vec3::new(0.0, 0.8, 0.0), 50.0)
    };
    // The size must change first.
    let e = moved.set_camera(second).unwrap_err().to_string();
    assert!(e.contains("48x40") && e.contains("resize"), "{e}");
    moved.resize(&ctx, 48, 40).unwrap();
    moved.set_camera(second).unwrap();
    let got = moved.render(&ctx).unwrap().image;
    let mut fresh = Renderer::new(&ctx, &sphere_scene(second), &lighting, options(mode)).unwrap();
    let want = fresh.render(&ctx).unwrap().image;
    assert_eq!((got.width, got.height), (48, 40));
    assert_eq!(got.data, want.data);
}

#[test]
fn bad_targets_and_cameras_are_refused() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    let mut r = Renderer::new(
        &ctx,
        &sphere_scene(first_camera()),
        &lighting,
        options(ShadowMode::None),
    )
    .unwrap();
    let small = offscreen(&ctx, &r, 32, 32);
    let view = small.create_view(&wgpu::TextureViewDescriptor::default());
    r.prepare(&ctx).unwrap();
    let e = r.encode(&ctx, Some(&view)).unwrap_err();
    assert!(
        matches!(e, RenderError::Setting { flag: "target", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("32x32"), "{e}");
    let mut c = first_camera();
    c.target = c.origin;
    assert!(r.set_camera(c).is_err());
    let mut c = first_camera();
    c.fov_y_deg = 180.0;
    assert!(r.set_camera(c).is_err());
    let e = r.resize(&ctx, 0, 10).unwrap_err().to_string();
    assert!(e.contains("--size 0x10"), "{e}");
    // Nothing changed: the renderer still draws its 64×64 frame.
    assert_eq!(r.render(&ctx).unwrap().image.width, IMAGE as usize);
}

/// Mean of the red, green and blue channels over an image.
fn mean(img: &[pemlight_core::Rgb]) -> f64 {
    img.iter()
        .map(|p| (p.x + p.y + p.z) as f64 / 3.0)
        .sum::<f64>()
        / img.len() as f64
}

/// A frame that reuses the shadow maps at the camera they were rendered for is the rendered
/// frame bit for bit and runs no shadow pass; a frame without shadows runs none either and is
/// brighter (shadows only darken); a reuse before any rendered frame renders.
#[test]
fn reused_shadow_maps_give_the_rendered_frame_and_run_no_shadow_pass() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    let s = sphere_scene(first_camera());
    let mut r = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Regions)).unwrap();
    let frame = |r: &mut Renderer, shadows| {
        let options = FrameOptions {
            shadows,
            single_sample: false,
        };
        let done = r.prepare_with(&ctx, options).unwrap().shadows;
        let encoded = r.encode(&ctx, None).unwrap();
        let passes = r.submit(&ctx, encoded, true).unwrap();
        let names: Vec<String> = passes.into_iter().map(|p| p.name).collect();
        (done, names, r.read_back(&ctx).unwrap().data)
    };
    let (first, names, _) = frame(&mut r, ShadowUpdate::Reuse);
    assert_eq!(
        first,
        ShadowUpdate::Render,
        "a reuse before any map was rendered"
    );
    assert!(names.iter().any(|n| n == "shadow blur"), "{names:?}");
    let (_, _, rendered) = frame(&mut r, ShadowUpdate::Render);
    let (done, names, reused) = frame(&mut r, ShadowUpdate::Reuse);
    assert_eq!(done, ShadowUpdate::Reuse);
    assert!(!names.iter().any(|n| n.starts_with("shadow")), "{names:?}");
    assert_eq!(reused, rendered, "reused maps at the same camera");
    let (done, names, off) = frame(&mut r, ShadowUpdate::Off);
    assert_eq!(done, ShadowUpdate::Off);
    assert!(!names.iter().any(|n| n.starts_with("shadow")), "{names:?}");
    let (m_off, m_on) = (mean(&off), mean(&rendered));
    assert!(
        m_off > m_on * 1.01,
        "unshadowed {m_off} against shadowed {m_on}"
    );
    // Rendering again after Off gives the shadowed frame back.
    let (_, _, again) = frame(&mut r, ShadowUpdate::Render);
    assert_eq!(again, rendered);
    // Without shadow maps every frame is Off.
    let mut none = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::None)).unwrap();
    assert_eq!(
        none.prepare_with(&ctx, FrameOptions::default())
            .unwrap()
            .shadows,
        ShadowUpdate::Off
    );
}

/// A single-sample frame of a multisampled renderer is the frame of a single-sample
/// renderer bit for bit (the same shader and sample count, drawn straight into the colour
/// target), and differs from the multisampled frame (the edges are not box-filtered); the
/// next ordinary frame is the multisampled one again, also after a resize.
#[test]
fn single_sample_frames_are_the_frames_of_a_single_sample_renderer() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), LIGHTS);
    let s = sphere_scene(first_camera());
    let mut four = options(ShadowMode::Regions);
    four.msaa = 4;
    let mut one = four;
    one.msaa = 1;
    let mut r = Renderer::new(&ctx, &s, &lighting, four).unwrap();
    let mut want = Renderer::new(&ctx, &s, &lighting, one).unwrap();
    let want = want.render(&ctx).unwrap().image.data;
    let multisampled = r.render(&ctx).unwrap().image.data;
    let single = |r: &mut Renderer| {
        let frame = FrameOptions {
            shadows: ShadowUpdate::Render,
            single_sample: true,
        };
        assert!(r.prepare_with(&ctx, frame).unwrap().single_sample);
        let encoded = r.encode(&ctx, None).unwrap();
        r.submit(&ctx, encoded, true).unwrap();
        r.read_back(&ctx).unwrap().data
    };
    assert_eq!(single(&mut r), want);
    assert_ne!(
        want, multisampled,
        "the test cannot tell the sample counts apart"
    );
    assert_eq!(r.render(&ctx).unwrap().image.data, multisampled);
    // After a resize the single-sample depth follows the new size.
    r.resize(&ctx, 40, 30).unwrap();
    let mut cam = first_camera();
    cam.width = 40;
    cam.height = 30;
    r.set_camera(cam).unwrap();
    let mut small = Renderer::new(&ctx, &sphere_scene(cam), &lighting, one).unwrap();
    assert_eq!(single(&mut r), small.render(&ctx).unwrap().image.data);
}
