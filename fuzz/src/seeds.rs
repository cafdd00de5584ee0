//! The seed corpora (`pemlight-fuzz seeds DIR` writes them; `fuzz/corpus/` holds the result):
//! a few small valid files of each kind, so that mutation starts deep inside each format.

use std::path::Path;

/// A tiny OBJ mesh that the scene target's folder holds as `m.obj`, for scene files to name.
pub const SCENE_MESH_OBJ: &str =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n";

fn rgbe(c: [f32; 3]) -> [u8; 4] {
    let m = c[0].max(c[1]).max(c[2]);
    if m < 1e-32 {
        return [0; 4];
    }
    let e = m.log2().floor() as i32 + 1;
    let scale = 256.0 / 2f32.powi(e);
    [
        (c[0] * scale) as u8,
        (c[1] * scale) as u8,
        (c[2] * scale) as u8,
        (e + 128) as u8,
    ]
}

fn pixel(x: usize, y: usize) -> [f32; 3] {
    [
        0.1 + x as f32 * 0.2,
        0.5 + y as f32,
        if (x + y).is_multiple_of(3) {
            40.0
        } else {
            0.25
        },
    ]
}

/// Radiance HDR files: flat pixels (8×4) and run-length encoded scanlines (16×8).
fn hdr(dir: &Path) -> std::io::Result<()> {
    let head = |w: usize, h: usize| {
        format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1.0\n\n-Y {h} +X {w}\n").into_bytes()
    };
    let mut flat = head(8, 4);
    for y in 0..4 {
        for x in 0..8 {
            flat.extend_from_slice(&rgbe(pixel(x, y)));
        }
    }
    std::fs::write(dir.join("flat.hdr"), flat)?;
    let (w, h) = (16, 8);
    let mut rle = head(w, h);
    for y in 0..h {
        rle.extend_from_slice(&[2, 2, (w >> 8) as u8, (w & 0xff) as u8]);
        let px: Vec<[u8; 4]> = (0..w).map(|x| rgbe(pixel(x / 4, y))).collect();
        for c in 0..4 {
            // A run of the first half, literals for the second.
            rle.extend_from_slice(&[128 + 8, px[0][c]]);
            rle.push(8);
            rle.extend(px[8..].iter().map(|p| p[c]));
        }
    }
    std::fs::write(dir.join("rle.hdr"), rle)
}

/// OpenEXR files: 32-bit RGB in several compressions and block layouts, and 16-bit RGBA.
fn exr(dir: &Path) -> Result<(), String> {
    use exr::prelude::*;
    let (w, h) = (8, 4);
    let encodings = [
        ("uncompressed", Encoding::UNCOMPRESSED),
        ("rle_tiles", Encoding::FAST_LOSSLESS),
        ("zip", Encoding::SMALL_LOSSLESS),
        (
            "piz",
            Encoding {
                compression: Compression::PIZ,
                blocks: Blocks::ScanLines,
                line_order: LineOrder::Increasing,
            },
        ),
    ];
    for (name, enc) in encodings {
        let px = SpecificChannels::rgb(|p: Vec2<usize>| {
            let c = pixel(p.x(), p.y());
            (c[0], c[1], c[2])
        });
        Image::from_encoded_channels((w, h), enc, px)
            .write()
            .to_file(dir.join(format!("{name}.exr")))
            .map_err(|e| e.to_string())?;
    }
    let px = SpecificChannels::rgba(|p: Vec2<usize>| {
        let c = pixel(p.x(), p.y());
        (
            f16::from_f32(c[0]),
            f16::from_f32(c[1]),
            f16::from_f32(c[2]),
            f16::ONE,
        )
    });
    Image::from_encoded_channels((w, h), Encoding::SMALL_LOSSLESS, px)
        .write()
        .to_file(dir.join("half_rgba.exr"))
        .map_err(|e| e.to_string())
}

/// PNG faces: 4×4 RGB 8-bit, 2×2 RGBA 16-bit and 4×4 grey.
fn png(dir: &Path) -> Result<(), String> {
    use image::ImageEncoder;
    let write = |name: &str, w: u32, data: &[u8], t: image::ExtendedColorType| {
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(data, w, w, t)
            .map_err(|e| e.to_string())?;
        std::fs::write(dir.join(name), out).map_err(|e| e.to_string())
    };
    let rgb: Vec<u8> = (0..48).map(|i| (i * 5) as u8).collect();
    write("rgb8.png", 4, &rgb, image::ExtendedColorType::Rgb8)?;
    let rgba16: Vec<u8> = (0..32).map(|i| (i * 7) as u8).collect();
    write("rgba16.png", 2, &rgba16, image::ExtendedColorType::Rgba16)?;
    let grey: Vec<u8> = (0..16).map(|i| (i * 16) as u8).collect();
    write("grey.png", 4, &grey, image::ExtendedColorType::L8)
}

const OBJ_CUBE: &str = "# a cube with normals and texture coordinates\nmtllib none.mtl\no cube\n\
v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 -1\nvn 0 0 1\nvn 0 -1 0\nvn 0 1 0\nvn -1 0 0\nvn 1 0 0\n\
g front\nusemtl red\nf 1/1/1 4/4/1 3/3/1 2/2/1\nf 5/1/2 6/2/2 7/3/2 8/4/2\n\
g sides\ns 1\nf 1//3 2//3 6//3 5//3\nf 4//4 8//4 7//4 3//4\nf -8 -4 -1 -5\nf 2 3 7 6\n";

const OBJ_TRIANGLE: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nl 1 2\np 3\n";

fn ply(dir: &Path) -> std::io::Result<()> {
    let ascii = "ply\nformat ascii 1.0\ncomment a tetrahedron\nelement vertex 4\n\
property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n\
property float nz\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0 0 0 -1\n1 0 0 0 0 -1\n0 1 0 0 0 -1\n0 0 1 1 1 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
    std::fs::write(dir.join("ascii.ply"), ascii)?;
    let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
property float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\n\
end_header\n"
        .to_vec();
    for v in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    bin.push(3);
    for i in [0u32, 1, 2] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.join("binary_le.ply"), bin)?;
    let quad = "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n\
property double z\nelement face 1\nproperty list uchar ushort vertex_index\nend_header\n\
0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
    std::fs::write(dir.join("quad.ply"), quad)
}

/// The binary buffer of the glTF seeds: three positions, three normals, three u16 indices.
fn gltf_buffer() -> Vec<u8> {
    let mut b = Vec::new();
    for v in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for _ in 0..3 {
        for c in [0f32, 0.0, 1.0] {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b.extend_from_slice(&[0, 0]);
    b
}

fn gltf_json(buffer_uri: Option<&str>, len: usize) -> String {
    let uri = buffer_uri.map_or(String::new(), |u| format!(r#""uri":"{u}","#));
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
"nodes":[{{"mesh":0,"translation":[0,0,0],"children":[1]}},{{"mesh":0,"scale":[2,2,2]}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1}},"indices":2,"material":0}}]}}],
"materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.8,0.2,0.1,1],"metallicFactor":0.5,"roughnessFactor":0.3}}}}],
"buffers":[{{{uri}"byteLength":{len}}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":72}},{{"buffer":0,"byteOffset":72,"byteLength":6}}],
"accessors":[{{"bufferView":0,"byteOffset":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":0,"byteOffset":36,"componentType":5126,"count":3,"type":"VEC3"}},
{{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}]}}"#
    )
}

fn base64(data: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn gltf(dir: &Path) -> std::io::Result<()> {
    let buf = gltf_buffer();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&buf));
    std::fs::write(dir.join("embedded.gltf"), gltf_json(Some(&uri), buf.len()))?;
    let mut json = gltf_json(None, buf.len()).into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + buf.len();
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&(total as u32).to_le_bytes());
    glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json);
    glb.extend_from_slice(&(buf.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&buf);
    std::fs::write(dir.join("binary.glb"), glb)
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A glTF whose buffer holds `parts` one after the other, one buffer view each (the
/// `bufferViews` entries), as a `data:` URI; `body` is the JSON between `{` and the buffer.
fn embedded_gltf(body: &str, parts: &[Vec<u8>]) -> String {
    let mut bin = Vec::new();
    let mut views = Vec::new();
    for part in parts {
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#,
            bin.len(),
            part.len()
        ));
        bin.extend_from_slice(part);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
    }
    format!(
        r#"{{{body},
"buffers":[{{"uri":"data:application/octet-stream;base64,{}","byteLength":{}}}],
"bufferViews":[{}]}}"#,
        base64(&bin),
        bin.len(),
        views.join(",")
    )
}

/// A skinned, morphed and animated glTF: a quad of four vertices on two joints (node 0 and
/// its child node 1, one metre up, with the inverse bind matrices of that bind pose), one
/// morph target moving a vertex and turning its normal, and two animations: "bend" turns
/// node 1 about +Z (LINEAR), "grow" scales it (CUBICSPLINE) and drives the morph weight
/// (STEP). Every accessor kind the animation and skin readers check is there to mutate.
pub fn skinned_gltf() -> String {
    let positions = f32s(&[0., 0., 0., 1., 0., 0., 0., 2., 0., 1., 2., 0.]);
    let normals = f32s(&[0., 0., 1., 0., 0., 1., 0., 0., 1., 0., 0., 1.]);
    let joints: Vec<u8> = vec![0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0];
    let weights = f32s(&[
        1., 0., 0., 0., 0.5, 0.5, 0., 0., 1., 0., 0., 0., 1., 0., 0., 0.,
    ]);
    let indices: Vec<u8> = [0u16, 1, 2, 1, 3, 2]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let mut ibm = Vec::new();
    ibm.extend_from_slice(&[
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
    ]);
    ibm.extend_from_slice(&[
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., -1., 0., 1.,
    ]);
    let ibm = f32s(&ibm);
    let times = f32s(&[0.0, 1.0]);
    let (s, c) = (
        std::f32::consts::FRAC_PI_4.sin(),
        std::f32::consts::FRAC_PI_4.cos(),
    );
    let rotations = f32s(&[0., 0., 0., 1., 0., 0., s, c]);
    let scales = f32s(&[
        0., 0., 0., 1., 1., 1., 0., 0., 0., 0., 0., 0., 1.5, 1.5, 1.5, 0., 0., 0.,
    ]);
    let morph_weights = f32s(&[0.0, 1.0]);
    let morph_positions = f32s(&[0., 0., 0., 0., 0., 0., 0., 0., 0.5, 0., 0., 0.]);
    let morph_normals = f32s(&[0., 0., 0., 0., 0., 0., 0.5, 0., -0.2, 0., 0., 0.]);
    let body = r#""asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,2]}],
"nodes":[{"name":"hip","children":[1]},{"name":"knee","translation":[0,1,0]},
{"name":"body","mesh":0,"skin":0,"weights":[0.25]}],
"meshes":[{"name":"quad","primitives":[{"attributes":{"POSITION":0,"NORMAL":1,"JOINTS_0":2,
"WEIGHTS_0":3},"indices":4,"targets":[{"POSITION":11,"NORMAL":12}]}],"weights":[0]}],
"skins":[{"joints":[0,1],"inverseBindMatrices":5}],
"animations":[{"name":"bend","channels":[{"sampler":0,"target":{"node":1,"path":"rotation"}}],
"samplers":[{"input":6,"output":7,"interpolation":"LINEAR"}]},
{"name":"grow","channels":[{"sampler":0,"target":{"node":1,"path":"scale"}},
{"sampler":1,"target":{"node":2,"path":"weights"}}],
"samplers":[{"input":6,"output":8,"interpolation":"CUBICSPLINE"},
{"input":6,"output":9,"interpolation":"STEP"}]}],
"accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,2,0]},
{"bufferView":1,"componentType":5126,"count":4,"type":"VEC3"},
{"bufferView":2,"componentType":5121,"count":4,"type":"VEC4"},
{"bufferView":3,"componentType":5126,"count":4,"type":"VEC4"},
{"bufferView":4,"componentType":5123,"count":6,"type":"SCALAR"},
{"bufferView":5,"componentType":5126,"count":2,"type":"MAT4"},
{"bufferView":6,"componentType":5126,"count":2,"type":"SCALAR","min":[0],"max":[1]},
{"bufferView":7,"componentType":5126,"count":2,"type":"VEC4"},
{"bufferView":8,"componentType":5126,"count":6,"type":"VEC3"},
{"bufferView":9,"componentType":5126,"count":2,"type":"SCALAR"},
{"bufferView":0,"componentType":5126,"count":1,"type":"VEC3"},
{"bufferView":10,"componentType":5126,"count":4,"type":"VEC3"},
{"bufferView":11,"componentType":5126,"count":4,"type":"VEC3"}]"#;
    embedded_gltf(
        body,
        &[
            positions,
            normals,
            joints,
            weights,
            indices,
            ibm,
            times,
            rotations,
            scales,
            morph_weights,
            morph_positions,
            morph_normals,
        ],
    )
}

/// A textured glTF triangle: POSITION, NORMAL, TEXCOORD_0 (floats) and TEXCOORD_1
/// (normalised unsigned shorts), a material with a base-colour texture (an embedded 2×2 PNG
/// with a sampler and a texture transform) and a normal texture.
pub fn textured_gltf() -> String {
    use image::ImageEncoder;
    let mut png = Vec::new();
    let _ = image::codecs::png::PngEncoder::new(&mut png).write_image(
        &[
            255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 128,
        ],
        2,
        2,
        image::ExtendedColorType::Rgba8,
    );
    let positions = f32s(&[0., 0., 0., 1., 0., 0., 0., 1., 0.]);
    let normals = f32s(&[0., 0., 1., 0., 0., 1., 0., 0., 1.]);
    let uv0 = f32s(&[0., 0., 1., 0., 0., 1.]);
    let uv1: Vec<u8> = [0u16, 0, 65535, 0, 0, 65535]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let body = format!(
        r#""asset":{{"version":"2.0"}},"extensionsUsed":["KHR_texture_transform"],
"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2,
"TEXCOORD_1":3}},"material":0}}]}}],
"materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0,"texCoord":0,
"extensions":{{"KHR_texture_transform":{{"offset":[0.5,0],"scale":[2,2],"rotation":0.3}}}}}},
"metallicFactor":0.2,"roughnessFactor":0.6}},"normalTexture":{{"index":0,"texCoord":1,
"scale":0.5}},"alphaMode":"MASK","alphaCutoff":0.4}}],
"textures":[{{"source":0,"sampler":0}}],
"samplers":[{{"magFilter":9729,"minFilter":9987,"wrapS":33648,"wrapT":10497}}],
"images":[{{"uri":"data:image/png;base64,{}"}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5126,"count":3,"type":"VEC3"}},
{{"bufferView":2,"componentType":5126,"count":3,"type":"VEC2"}},
{{"bufferView":3,"componentType":5123,"normalized":true,"count":3,"type":"VEC2"}}]"#,
        base64(&png)
    );
    embedded_gltf(&body, &[positions, normals, uv0, uv1])
}

/// A 16×8 Radiance HDR (run-length encoded scanlines), for the scene target's folder.
pub fn small_hdr() -> Vec<u8> {
    let (w, h) = (16, 8);
    let mut out = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    for y in 0..h {
        out.extend_from_slice(&[2, 2, 0, w as u8]);
        let px = rgbe(pixel(1, y));
        for c in px {
            out.extend_from_slice(&[128 + w as u8, c]);
        }
    }
    out
}

/// An OBJ with a material library (`mtllib in.mtl`), carried after the obj target's marker
/// line (`structured::obj::MTL_MARKER`).
fn obj_with_mtl() -> String {
    format!(
        "mtllib in.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n\
usemtl shiny\nf 1/1/1 2/2/1 3/3/1\nusemtl matte\nf 1/1 3/3 4/2\n{}\nnewmtl shiny\nKa 0 0 0\n\
Kd 0.8 0.1 0.1\nKs 0.5 0.5 0.5\nNs 200\nd 1\nillum 2\nmap_Kd -o 0.5 0 0 tex.png\n\
newmtl matte\nKd 0.2 0.6 0.2\nNs 1\nTr 0.1\nPr 0.7\nPm 0.1\n",
        crate::structured::obj::MTL_MARKER
    )
}

fn scene(dir: &Path) -> std::io::Result<()> {
    std::fs::write(
        dir.join("example.toml"),
        include_str!("../../crates/core/src/scene/example.toml"),
    )?;
    std::fs::write(
        dir.join("mesh.toml"),
        "[environment]\nconstant = [1.0, 0.5, 0.25]\nface_size = 16\n\n[[mesh]]\npath = \"m.obj\"\n\
transform = { translate = [0.0, 1.0, 0.0], rotate_deg = [10.0, 20.0, 30.0], scale = [1.0, 2.0, 1.0] }\n\
material = { kd = 0.5, ks = [0.1, 0.2, 0.3], gloss = 0.9 }\n\n[ground]\nheight = -1.0\nsize = 3.0\n\n\
[camera]\norigin = [0.0, 1.0, 5.0]\ntarget = \"auto\"\nfov_y_deg = 30.0\nwidth = 64\nheight = 48\n\n\
[render]\nlights = 8\nsplit = \"paper\"\nfilter = \"gauss:1.5\"\n\n[shadows]\nmode = \"ao\"\nmap_size = 64\n",
    )?;
    std::fs::write(
        dir.join("motion.toml"),
        "[environment]\nfile = \"env.hdr\"\nface_size = 16\n\n[[mesh]]\npath = \"m.gltf\"\n\
transform = { quaternion = [0.0, 0.0, 0.0, 1.0], scale = 0.5 }\n\n[[mesh]]\npath = \"seq/f%d.obj\"\n\
fps = 2.0\nshadows = \"caster\"\n\n[camera]\nup = [0.0, 0.0, 1.0]\n",
    )?;
    std::fs::write(
        dir.join("builtin.toml"),
        "[render]\nlights = 4\nexposure = 1.5\ntonemap = \"aces\"\n[shadows]\nformat = \"rg16f\"\nblur = false\n",
    )
}

/// Writes every target's seeds under `dir/TARGET/`.
pub fn write_all(dir: &Path) -> Result<(), String> {
    let sub = |t: &str| -> Result<std::path::PathBuf, String> {
        let d = dir.join(t);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        Ok(d)
    };
    let io = |e: std::io::Error| e.to_string();
    hdr(&sub("hdr")?).map_err(io)?;
    exr(&sub("exr")?)?;
    png(&sub("png-faces")?)?;
    let obj = sub("obj")?;
    std::fs::write(obj.join("cube.obj"), OBJ_CUBE).map_err(io)?;
    std::fs::write(obj.join("triangle.obj"), OBJ_TRIANGLE).map_err(io)?;
    std::fs::write(obj.join("with_mtl.obj"), obj_with_mtl()).map_err(io)?;
    ply(&sub("ply")?).map_err(io)?;
    let gltf_dir = sub("gltf")?;
    gltf(&gltf_dir).map_err(io)?;
    std::fs::write(gltf_dir.join("skinned.gltf"), skinned_gltf()).map_err(io)?;
    std::fs::write(gltf_dir.join("textured.gltf"), textured_gltf()).map_err(io)?;
    scene(&sub("scene")?).map_err(io)
}
