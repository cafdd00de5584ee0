//! The shared wgpu helpers (`pemlight_gpu::plumbing`) on a device: textures uploaded and
//! read back equal what was uploaded, at every level, layer and sub-rectangle; a bind group
//! of a sequential layout reads an array of uniforms at its dynamic offsets.

use pemlight_gpu::plumbing::{
    read_texture, storage_buffer, upload_texture, LayoutBuilder, TextureRegion, UniformArray,
};
use pemlight_gpu::readback::read_buffer;
use pemlight_gpu::testing::test_context;
use pemlight_gpu::GpuError;

/// Distinct texel values: `texels` 32-bit words of level `level`.
fn words(level: u32, texels: usize, per_texel: usize) -> Vec<u32> {
    (0..texels * per_texel)
        .map(|i| 0x0100_0000 * (level + 1) + i as u32)
        .collect()
}

/// A 3-layer `Rgba32Float` texture with a full MIP chain of 6×5 texels is read back level by
/// level and in a sub-rectangle of one layer exactly as it was uploaded.
#[test]
fn texture_round_trip_every_level_and_layer() {
    let Some(ctx) = test_context() else { return };
    let (w, h, layers) = (6u32, 5u32, 3u32);
    let sizes = [(6usize, 5usize), (3, 2), (1, 1)];
    let levels: Vec<Vec<u32>> = sizes
        .iter()
        .enumerate()
        .map(|(l, &(lw, lh))| words(l as u32, lw * lh * layers as usize, 4))
        .collect();
    let bytes: Vec<&[u8]> = levels.iter().map(|v| bytemuck::cast_slice(v)).collect();
    let texture = upload_texture(
        &ctx,
        "round-trip texture",
        wgpu::TextureFormat::Rgba32Float,
        [w, h, layers],
        &bytes,
        wgpu::TextureUsages::COPY_SRC,
    )
    .unwrap();
    for (l, expected) in bytes.iter().enumerate() {
        let region = TextureRegion::level(&texture, l as u32);
        let back = read_texture(&ctx, &texture, &region, "round-trip level").unwrap();
        assert_eq!(&back[..], *expected, "level {l}");
    }
    // Texels x 2..5, rows 1..3 of layer 1 of level 0.
    let region = TextureRegion::rect([2, 1], 1, 3, 2);
    let back: Vec<u32> = bytemuck::pod_collect_to_vec(
        &read_texture(&ctx, &texture, &region, "round-trip rectangle").unwrap(),
    );
    let layer = (w * h) as usize;
    let expected: Vec<u32> = (1..3)
        .flat_map(|y| (2..5).map(move |x| layer + y * w as usize + x))
        .flat_map(|t| levels[0][4 * t..4 * t + 4].to_vec())
        .collect();
    assert_eq!(back, expected);
}

/// Rows whose bytes are no multiple of 256 (70 `Rg16Float` texels, 280 bytes) come back
/// unpadded; a level of the wrong length is refused before anything is created.
#[test]
fn texture_round_trip_with_padded_rows() {
    let Some(ctx) = test_context() else { return };
    let texels = words(0, 70 * 3, 1);
    let texture = upload_texture(
        &ctx,
        "padded-row texture",
        wgpu::TextureFormat::Rg16Float,
        [70, 3, 1],
        &[bytemuck::cast_slice(&texels)],
        wgpu::TextureUsages::COPY_SRC,
    )
    .unwrap();
    let region = TextureRegion::level(&texture, 0);
    let back = read_texture(&ctx, &texture, &region, "padded-row read-back").unwrap();
    assert_eq!(back, bytemuck::cast_slice::<u32, u8>(&texels));
    let short = upload_texture(
        &ctx,
        "short texture",
        wgpu::TextureFormat::Rg16Float,
        [70, 3, 1],
        &[&bytemuck::cast_slice(&texels)[4..]],
        wgpu::TextureUsages::empty(),
    );
    match short {
        Err(GpuError::InvalidInput { parameter, reason }) => {
            assert_eq!(parameter, "texels");
            assert!(reason.contains("level 0 has 836 bytes"), "{reason}");
        }
        other => panic!("expected InvalidInput, got {other:?}"),
    }
}

const COPY_WGSL: &str = r#"
struct Item { value: vec4<u32> }
@group(0) @binding(0) var<uniform> item: Item;
@group(0) @binding(1) var<storage, read_write> out: array<vec4<u32>>;
@compute @workgroup_size(1)
fn copy_item() { out[item.value.w] = item.value; }
"#;

/// One bind group of a uniform array at three dynamic offsets and a storage buffer: each
/// dispatch copies its item, so the read-back holds all three in order. A bind group given a
/// resource of the wrong kind is refused.
#[test]
fn uniform_array_is_read_at_its_dynamic_offsets() {
    let Some(ctx) = test_context() else { return };
    let items: [[u32; 4]; 3] = std::array::from_fn(|i| {
        let i = i as u32;
        [10 * i + 1, 10 * i + 2, 10 * i + 3, i]
    });
    let array = UniformArray::<[u32; 4]>::new(&ctx, "test items", items.len()).unwrap();
    let align = ctx.device.limits().min_uniform_buffer_offset_alignment as u64;
    assert_eq!(array.stride() % align, 0);
    assert!(array.stride() >= 16);
    array.write(&ctx.queue, &items);
    let out = storage_buffer(&ctx, "test out", 48, wgpu::BufferUsages::COPY_SRC).unwrap();
    let layout = LayoutBuilder::new("test copy", wgpu::ShaderStages::COMPUTE)
        .dynamic_uniform::<[u32; 4]>()
        .storage_mut()
        .build::<2>(&ctx)
        .unwrap();
    let group = layout
        .bind(
            &ctx,
            "test copy bind group",
            [array.binding(), out.as_entire_binding()],
        )
        .unwrap();
    let module = ctx
        .device
        .create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("test copy shader"),
            source: wgpu::ShaderSource::Wgsl(COPY_WGSL.into()),
        });
    let pipeline_layout = ctx
        .device
        .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("test copy pipeline layout"),
            bind_group_layouts: &[Some(layout.layout())],
            immediate_size: 0,
        });
    let pipeline = ctx
        .checked("test copy pipeline", 0, || {
            ctx.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("test copy pipeline"),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some("copy_item"),
                    compilation_options: Default::default(),
                    cache: None,
                })
        })
        .unwrap();
    ctx.checked("test copy dispatch", 0, || {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("test copy encoder"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("test copy pass"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            for i in 0..items.len() {
                pass.set_bind_group(0, &group, &[array.offset(i)]);
                pass.dispatch_workgroups(1, 1, 1);
            }
        }
        ctx.queue.submit([encoder.finish()]);
    })
    .unwrap();
    let back: Vec<[u32; 4]> =
        bytemuck::pod_collect_to_vec(&read_buffer(&ctx, &out, 48, "test out").unwrap());
    assert_eq!(back, items);

    let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("test sampler"),
        ..Default::default()
    });
    let e = layout
        .bind(
            &ctx,
            "mismatched bind group",
            [array.binding(), wgpu::BindingResource::Sampler(&sampler)],
        )
        .unwrap_err();
    assert!(matches!(e, GpuError::BindGroupMismatch { .. }), "{e}");
    assert!(e.to_string().contains("binding 1 takes a Buffer"), "{e}");
}

/// [`pemlight_gpu::GpuContext::upload`] writes what its fill wrote, upload after upload: a
/// second, smaller one into another buffer (reusing the kept buffers, whose first bytes still
/// hold the first upload's), a third larger than both (new ones), each read back exactly; the
/// host slice is exactly the upload's size; a size that is no multiple of 4 is refused.
#[test]
fn uploads_reuse_their_buffers_and_write_exactly_what_was_filled() {
    let Some(ctx) = test_context() else { return };
    for (k, words) in [1024usize, 100, 5000].into_iter().enumerate() {
        let size = 4 * words as u64;
        let dst =
            storage_buffer(&ctx, "upload target", size, wgpu::BufferUsages::COPY_SRC).unwrap();
        let expected: Vec<u32> = (0..words as u32)
            .map(|i| ((k as u32 + 1) << 24) ^ i)
            .collect();
        let mut seen = 0;
        ctx.upload("test upload", &dst, size, |words| {
            seen = 4 * words.len();
            words.copy_from_slice(&expected);
        })
        .unwrap();
        assert_eq!(seen as u64, size, "upload {k}: the host slice's length");
        let back = read_buffer(&ctx, &dst, size, "upload read-back").unwrap();
        assert_eq!(
            bytemuck::cast_slice::<u8, u32>(&back),
            &expected[..],
            "upload {k}"
        );
    }
    let dst = storage_buffer(&ctx, "upload target", 16, wgpu::BufferUsages::empty()).unwrap();
    let err = ctx.upload("odd upload", &dst, 6, |_| {}).unwrap_err();
    assert!(err.to_string().contains("odd upload"), "{err}");
}
