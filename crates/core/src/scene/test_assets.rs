//! Assets the project makes itself, for the loaders' tests, the eval and the examples: a
//! small glTF with every texture kind ([`write_textured_gltf`]) and a procedural, tileable
//! fabric-weave normal map ([`fabric_weave_normal_map`], committed as
//! `scenes/fabric_weave.png` and applied to a garment by `scenes/fabric_tshirt.toml`).
//! Written by this code, so that no asset of unknown licence enters the repository.

use glam::{Vec2, Vec3};
use std::io;
use std::path::{Path, PathBuf};

/// A PNG of `w × h` RGBA texels in memory.
pub fn png_rgba(w: u32, h: u32, texels: &[[u8; 4]]) -> io::Result<Vec<u8>> {
    use image::ImageEncoder;
    let bytes: Vec<u8> = texels.iter().flatten().copied().collect();
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&bytes, w, h, image::ExtendedColorType::Rgba8)
        .map_err(io::Error::other)?;
    Ok(png)
}

/// Height of the plain weave at `(u, v)` (period 1 in both, `threads` threads each way per
/// period), in [0, 1]: warp threads run along v, weft threads along u, each a rounded
/// ridge (a half cosine across the thread) that rises where it passes over the crossing
/// thread and dips where it passes under (a cosine along the thread, in opposite phase for
/// neighbouring threads), the visible height the higher of the two. Periodic, so any
/// texture of it tiles.
pub fn weave_height(u: f32, v: f32, threads: u32) -> f32 {
    use std::f32::consts::PI;
    let n = threads.max(1) as f32;
    let (x, y) = (u * n, v * n);
    // Index of the thread and position across it in [−½, ½].
    let (ix, fx) = (x.floor(), x - x.floor() - 0.5);
    let (iy, fy) = (y.floor(), y - y.floor() - 0.5);
    let across = |f: f32| (PI * f).cos().max(0.0);
    let parity = |i: f32| {
        if (i as i64).rem_euclid(2) == 0 {
            1.0
        } else {
            -1.0
        }
    };
    // Warp thread ix (along v): over where cos(π y) has its sign.
    let warp = across(fx) * (0.55 + 0.45 * parity(ix) * (PI * y).cos());
    let weft = across(fy) * (0.55 - 0.45 * parity(iy) * (PI * x).cos());
    warp.max(weft).clamp(0.0, 1.0)
}

/// The tangent-space normal map (linear RGBA, `size × size`, rows from the top, the green
/// channel up the image as glTF's normal textures have it) of [`weave_height`] with
/// `threads` threads each way, by central differences of the height scaled by `strength`
/// (height units per texture width over threads: 1 gives slopes of about 45° at the
/// threads' flanks). Tileable: the differences wrap around the border.
pub fn fabric_weave_normal_map(size: usize, threads: u32, strength: f32) -> Vec<[u8; 4]> {
    let size = size.max(1);
    let h = |i: i64, j: i64| {
        let s = size as i64;
        let (i, j) = (i.rem_euclid(s), j.rem_euclid(s));
        weave_height(
            (i as f32 + 0.5) / size as f32,
            (j as f32 + 0.5) / size as f32,
            threads,
        )
    };
    // Slope per texel → per thread: a thread spans size/threads texels.
    let k = strength * size as f32 / threads.max(1) as f32;
    (0..size * size)
        .map(|t| {
            let (i, j) = ((t % size) as i64, (t / size) as i64);
            let dx = 0.5 * (h(i + 1, j) - h(i - 1, j));
            let dy = 0.5 * (h(i, j + 1) - h(i, j - 1));
            let n = Vec3::new(-k * dx, k * dy, 1.0).normalize();
            let b = |c: f32| ((0.5 * c + 0.5) * 255.0 + 0.5) as u8;
            [b(n.x), b(n.y), b(n.z), 255]
        })
        .collect()
}

/// Size, threads and strength of the committed `scenes/fabric_weave.png`.
pub const FABRIC_WEAVE: (usize, u32, f32) = (128, 8, 0.6);

/// Writes the fabric-weave normal map of [`FABRIC_WEAVE`] as a PNG at `path`.
pub fn write_fabric_weave_png(path: &Path) -> io::Result<()> {
    let (size, threads, strength) = FABRIC_WEAVE;
    let png = png_rgba(
        size as u32,
        size as u32,
        &fabric_weave_normal_map(size, threads, strength),
    )?;
    std::fs::write(path, png)
}

/// The files [`write_textured_gltf`] writes.
#[derive(Clone, Debug, PartialEq)]
pub struct TexturedGltf {
    /// The `.gltf` file.
    pub gltf: PathBuf,
    /// Its buffer.
    pub bin: PathBuf,
    /// The images, by name.
    pub images: Vec<PathBuf>,
}

/// Grid side of [`write_textured_gltf`]'s plane, in quads.
pub const TEXTURED_GRID: usize = 4;

/// Writes `textured.gltf` with `textured.bin` and its PNGs into `dir`: a plane of
/// [`TEXTURED_GRID`]² quads (y up, facing +Z) with `TEXCOORD_0` (the plane's u, v) and
/// `TEXCOORD_1` (the same, halved), and one material using every texture kind: a base
/// colour with an alpha cut-out (alpha 0 in the left quarter, masked at 0.5) read through a
/// `KHR_texture_transform` (scale 2, offset ¼ in u); an ORM image (occlusion R, roughness G,
/// metallic B) used as both the metallic-roughness and, through set 1, the occlusion
/// texture; a normal texture (tilted towards +u) with scale 0.5; an emissive texture with
/// `KHR_materials_emissive_strength` 4; and `KHR_materials_sheen` with one image for sheen
/// colour (RGB, sRGB) and roughness (A), sampled clamp-to-edge and nearest.
pub fn write_textured_gltf(dir: &Path) -> io::Result<TexturedGltf> {
    let g = TEXTURED_GRID;
    let (mut positions, mut uv0, mut uv1, mut normals) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for j in 0..=g {
        for i in 0..=g {
            let (u, v) = (i as f32 / g as f32, j as f32 / g as f32);
            positions.push(Vec3::new(u, 1.0 - v, 0.0));
            normals.push(Vec3::Z);
            uv0.push(Vec2::new(u, v));
            uv1.push(Vec2::new(0.5 * u, 0.5 * v));
        }
    }
    let mut indices: Vec<u16> = Vec::new();
    for j in 0..g {
        for i in 0..g {
            let a = (j * (g + 1) + i) as u16;
            let (b, c, d) = (a + 1, a + (g as u16 + 1), a + g as u16 + 2);
            indices.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    let mut bin = Vec::new();
    let view = |bytes: Vec<u8>, bin: &mut Vec<u8>| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let at = bin.len();
        bin.extend_from_slice(&bytes);
        (at, bytes.len())
    };
    let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let p = view(
        f32s(
            &positions
                .iter()
                .flat_map(|p| p.to_array())
                .collect::<Vec<_>>(),
        ),
        &mut bin,
    );
    let nrm = view(
        f32s(
            &normals
                .iter()
                .flat_map(|p| p.to_array())
                .collect::<Vec<_>>(),
        ),
        &mut bin,
    );
    let t0 = view(
        f32s(&uv0.iter().flat_map(|p| p.to_array()).collect::<Vec<_>>()),
        &mut bin,
    );
    let t1 = view(
        f32s(&uv1.iter().flat_map(|p| p.to_array()).collect::<Vec<_>>()),
        &mut bin,
    );
    let ix = view(
        indices.iter().flat_map(|i| i.to_le_bytes()).collect(),
        &mut bin,
    );
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }

    // Images (8 × 8).
    let s = 8usize;
    let img = |f: &dyn Fn(usize, usize) -> [u8; 4]| -> Vec<[u8; 4]> {
        (0..s * s).map(|k| f(k % s, k / s)).collect()
    };
    let images: [(&str, Vec<[u8; 4]>); 5] = [
        (
            "base_color.png",
            img(&|x, _| [200, 120, 40, if x < s / 4 { 0 } else { 255 }]),
        ),
        ("orm.png", img(&|_, _| [128, 160, 64, 255])),
        ("normal.png", img(&|_, _| [218, 128, 218, 255])),
        (
            "emissive.png",
            img(&|x, y| [255, if (x + y) % 2 == 0 { 255 } else { 0 }, 0, 255]),
        ),
        ("sheen.png", img(&|_, _| [255, 255, 255, 128])),
    ];
    let mut written = Vec::new();
    for (name, texels) in &images {
        let path = dir.join(name);
        std::fs::write(&path, png_rgba(s as u32, s as u32, texels)?)?;
        written.push(path);
    }
    let bin_path = dir.join("textured.bin");
    std::fs::write(&bin_path, &bin)?;
    let n = positions.len();
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0", "generator": "pemlight test_assets"}},
  "extensionsUsed": ["KHR_materials_sheen", "KHR_materials_emissive_strength", "KHR_texture_transform"],
  "scene": 0,
  "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0, "name": "plane"}}],
  "meshes": [{{"name": "plane", "primitives": [{{
    "attributes": {{"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "TEXCOORD_1": 3}},
    "indices": 4, "material": 0}}]}}],
  "materials": [{{
    "name": "every texture",
    "alphaMode": "MASK", "alphaCutoff": 0.5,
    "pbrMetallicRoughness": {{
      "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
      "baseColorTexture": {{"index": 0, "extensions": {{"KHR_texture_transform":
        {{"scale": [2.0, 2.0], "offset": [0.25, 0.0]}}}}}},
      "metallicFactor": 1.0, "roughnessFactor": 1.0,
      "metallicRoughnessTexture": {{"index": 1}}
    }},
    "normalTexture": {{"index": 2, "scale": 0.5}},
    "occlusionTexture": {{"index": 1, "texCoord": 1, "strength": 0.75}},
    "emissiveFactor": [1.0, 0.5, 0.25],
    "emissiveTexture": {{"index": 3}},
    "extensions": {{
      "KHR_materials_emissive_strength": {{"emissiveStrength": 4.0}},
      "KHR_materials_sheen": {{
        "sheenColorFactor": [0.9, 0.8, 0.7], "sheenColorTexture": {{"index": 4}},
        "sheenRoughnessFactor": 0.6, "sheenRoughnessTexture": {{"index": 5}}
      }}
    }}
  }}],
  "samplers": [{{"magFilter": 9728, "minFilter": 9984, "wrapS": 33071, "wrapT": 33071}}],
  "textures": [
    {{"source": 0}}, {{"source": 1}}, {{"source": 2}}, {{"source": 3}},
    {{"source": 4, "sampler": 0}}, {{"source": 4, "sampler": 0}}
  ],
  "images": [
    {{"uri": "base_color.png"}}, {{"uri": "orm.png"}}, {{"uri": "normal.png"}},
    {{"uri": "emissive.png"}}, {{"uri": "sheen.png"}}
  ],
  "buffers": [{{"uri": "textured.bin", "byteLength": {len}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": {po}, "byteLength": {pl}}},
    {{"buffer": 0, "byteOffset": {no}, "byteLength": {nl}}},
    {{"buffer": 0, "byteOffset": {t0o}, "byteLength": {t0l}}},
    {{"buffer": 0, "byteOffset": {t1o}, "byteLength": {t1l}}},
    {{"buffer": 0, "byteOffset": {io}, "byteLength": {il}}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": {n}, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5126, "count": {n}, "type": "VEC3"}},
    {{"bufferView": 2, "componentType": 5126, "count": {n}, "type": "VEC2"}},
    {{"bufferView": 3, "componentType": 5126, "count": {n}, "type": "VEC2"}},
    {{"bufferView": 4, "componentType": 5123, "count": {ni}, "type": "SCALAR"}}
  ]
}}"#,
        len = bin.len(),
        po = p.0,
        pl = p.1,
        no = nrm.0,
        nl = nrm.1,
        t0o = t0.0,
        t0l = t0.1,
        t1o = t1.0,
        t1l = t1.1,
        io = ix.0,
        il = ix.1,
        ni = indices.len(),
    );
    let gltf = dir.join("textured.gltf");
    std::fs::write(&gltf, json)?;
    Ok(TexturedGltf {
        gltf,
        bin: bin_path,
        images: written,
    })
}
