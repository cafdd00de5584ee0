//! The tone-map / present pass (`render/tonemap.wgsl`) against its CPU twin,
//! `pemlight_core::tonemap::ToneMapper::to_srgb8` (the function every PNG pemlight writes goes
//! through): every curve, several exposures, values from black through the curves' knees to
//! highlights far beyond 1, negative values, into an 8-bit target the shader encodes and into
//! an `*Srgb` target the hardware encodes. Also the uniforms' layout against the WGSL struct
//! (no device needed).

mod common;

use common::check_layout;
use pemlight_core::tonemap::ToneMapper;
use pemlight_core::Rgb;
use pemlight_gpu::render::{ToneMapPass, ToneMapRegion, ToneMapUniforms};
use pemlight_gpu::GpuContext;

/// Largest difference allowed between a GPU byte and the CPU twin's, in 8-bit steps: the
/// GPU's `pow` and the 8-bit store's rounding (or the hardware's sRGB encoder, which is only
/// required to be within about half a step of the exact curve) may each land a value that
/// sits on a rounding boundary one step away; two steps would be an arithmetic difference.
const MAX_STEPS: i32 = 1;

#[test]
fn uniforms_match_the_wgsl_struct() {
    let module = common::validate("tonemap.wgsl", pemlight_gpu::render::TONEMAP_WGSL);
    let u = check_layout!(
        module,
        "ToneMapUniforms",
        ToneMapUniforms,
        [scale, curve, encode_srgb, _pad, origin, texel_scale]
    );
    common::assert_bound_structs_checked(&module, &[u]);
}

/// The test image: 64 × 8 texels, each row a ramp of one hue from 0 to 60 on a logarithmic
/// scale (through the knee of PBR Neutral at 0.76 and ACES's shoulder), with negative values
/// in the last row.
fn test_image() -> (u32, u32, Vec<Rgb>) {
    let (w, h) = (64u32, 8u32);
    let hues = [
        Rgb::new(1.0, 1.0, 1.0),
        Rgb::new(1.0, 0.5, 0.2),
        Rgb::new(0.1, 0.6, 1.0),
        Rgb::new(0.9, 0.1, 0.05),
        Rgb::new(0.02, 1.0, 0.3),
        Rgb::new(0.5, 0.5, 0.0),
        Rgb::new(0.3, 0.0, 0.9),
    ];
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let v = if x == 0 {
                0.0
            } else {
                1e-4 * (6e5f32).powf(x as f32 / (w - 1) as f32)
            };
            let c = match hues.get(y as usize) {
                Some(hue) => *hue * v,
                None => Rgb::new(-v, v * 0.5, -0.1),
            };
            data.push(c);
        }
    }
    (w, h, data)
}

fn run_pass(
    ctx: &GpuContext,
    format: wgpu::TextureFormat,
    curve: ToneMapper,
    exposure: f32,
) -> Vec<[u8; 4]> {
    let (w, h, _) = test_image();
    run_region(ctx, format, curve, exposure, (w, h), None)
}

/// The test image tone mapped into a `target` of that size, whole ([`ToneMapPass::encode`])
/// or into `region` ([`ToneMapPass::encode_region`]); the target's texels, rows from the top.
fn run_region(
    ctx: &GpuContext,
    format: wgpu::TextureFormat,
    curve: ToneMapper,
    exposure: f32,
    target_size: (u32, u32),
    region: Option<ToneMapRegion>,
) -> Vec<[u8; 4]> {
    let (w, h, data) = test_image();
    let size = wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    };
    let source = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("tone-map test source"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba32Float,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let texels: Vec<f32> = data.iter().flat_map(|c| [c.x, c.y, c.z, 1.0]).collect();
    ctx.queue.write_texture(
        source.as_image_copy(),
        bytemuck::cast_slice(&texels),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(w * 16),
            rows_per_image: Some(h),
        },
        size,
    );
    let (w, h) = target_size;
    let size = wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    };
    let target = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("tone-map test target"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let pass = ToneMapPass::new(ctx, format).unwrap();
    let source_view = source.create_view(&wgpu::TextureViewDescriptor::default());
    let group = pass.bind(ctx, &source_view);
    let target_view = target.create_view(&wgpu::TextureViewDescriptor::default());
    let row =
        (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("tone-map test read-back"),
        size: row as u64 * h as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut e = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("tone-map test encoder"),
        });
    match region {
        None => pass.encode(&ctx.queue, &mut e, &group, &target_view, curve, exposure),
        Some(r) => pass.encode_region(
            &ctx.queue,
            &mut e,
            &group,
            &target_view,
            &r,
            curve,
            exposure,
        ),
    }
    e.copy_texture_to_buffer(
        target.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: Some(h),
            },
        },
        size,
    );
    ctx.queue.submit([e.finish()]);
    let bytes =
        pemlight_gpu::readback::map_read(ctx, &buffer, buffer.size(), "tone-map test").unwrap();
    let mut out = Vec::new();
    for y in 0..h as usize {
        for x in 0..w as usize {
            let p = &bytes[y * row as usize + 4 * x..][..4];
            out.push([p[0], p[1], p[2], p[3]]);
        }
    }
    out
}

#[test]
fn the_pass_matches_its_cpu_twin() {
    let Some(ctx) = pemlight_gpu::testing::test_context() else {
        return;
    };
    let (_, _, data) = test_image();
    for format in [
        wgpu::TextureFormat::Rgba8Unorm,
        wgpu::TextureFormat::Rgba8UnormSrgb,
    ] {
        for curve in [ToneMapper::PbrNeutral, ToneMapper::Aces, ToneMapper::Clamp] {
            for exposure in [-2.0f32, 0.0, 1.5] {
                let got = run_pass(&ctx, format, curve, exposure);
                let mut worst = 0;
                let mut distinct = std::collections::BTreeSet::new();
                for (i, (g, c)) in got.iter().zip(&data).enumerate() {
                    let want = curve.to_srgb8(*c, exposure);
                    distinct.insert(want);
                    for k in 0..3 {
                        let d = (g[k] as i32 - want[k] as i32).abs();
                        assert!(
                            d <= MAX_STEPS,
                            "{format:?} {curve:?} exposure {exposure}: texel {i} ({c}) GPU \
                             {g:?}, CPU {want:?}"
                        );
                        worst = worst.max(d);
                    }
                    assert_eq!(g[3], 255);
                }
                // The image exercises the curves: many distinct outputs, black and white.
                assert!(distinct.len() > 100, "{}", distinct.len());
                assert!(distinct.contains(&[0, 0, 0]));
                eprintln!("{format:?} {curve:?} {exposure}: worst {worst} steps");
            }
        }
    }
}

/// A region of a larger target (a viewport beside a panel) shows the source stretched over
/// it, each pixel the texel `ToneMapRegion::source_texel` names (the CPU twin), within
/// [`MAX_STEPS`] of the CPU curve; every pixel outside the region is black. The region is
/// twice the source in x and 2.5 times in y, so neighbouring pixels share texels unevenly.
#[test]
fn a_region_shows_the_source_stretched_over_it() {
    let Some(ctx) = pemlight_gpu::testing::test_context() else {
        return;
    };
    let (sw, sh, data) = test_image();
    let (tw, th) = (160u32, 30u32);
    let region = ToneMapRegion {
        x: 17,
        y: 5,
        width: 2 * sw,
        height: 20,
        source: (sw, sh),
    };
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let curve = ToneMapper::PbrNeutral;
    let got = run_region(&ctx, format, curve, 0.0, (tw, th), Some(region));
    let mut inside = 0;
    for py in 0..th {
        for px in 0..tw {
            let g = got[(py * tw + px) as usize];
            let within = (region.x..region.x + region.width).contains(&px)
                && (region.y..region.y + region.height).contains(&py);
            if !within {
                assert_eq!(&g[..3], &[0, 0, 0], "pixel ({px}, {py}) outside the region");
                continue;
            }
            inside += 1;
            let (tx, ty) = region.source_texel(px, py);
            let want = curve.to_srgb8(data[(ty * sw + tx) as usize], 0.0);
            for k in 0..3 {
                assert!(
                    (g[k] as i32 - want[k] as i32).abs() <= MAX_STEPS,
                    "pixel ({px}, {py}) -> texel ({tx}, {ty}): GPU {g:?}, CPU {want:?}"
                );
            }
        }
    }
    assert_eq!(inside, region.width * region.height);
    // Texel for texel at scale 1 and the corner of a stretched region.
    let whole = ToneMapRegion::whole(sw, sh);
    assert_eq!(whole.source_texel(5, 3), (5, 3));
    assert_eq!(region.source_texel(17, 5), (0, 0));
    assert_eq!(region.source_texel(17 + 2 * sw - 1, 24), (sw - 1, sh - 1));
}
