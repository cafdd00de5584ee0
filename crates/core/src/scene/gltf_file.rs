//! glTF 2.0 (`.gltf` with external or base64-embedded buffers, and binary `.glb`) through the
//! `gltf` crate.
//!
//! What is read: every node of the default scene (the first scene when none is marked
//! default), its transform composed with its parents' and then with the caller's
//! `world_from_object`; every primitive of every mesh instance in triangle mode (one
//! [`Mesh`] each), with `POSITION`, `NORMAL` and the texture coordinates of the base-colour
//! texture; the material's base colour (factor and texture) and metallic/roughness factors,
//! mapped to the model of docs/design.md by [`material_from_metallic_roughness`].
//!
//! Everything else is named in a `tracing::warn!` and counted in the [`LoadReport`]
//! (`unsupported`), never dropped silently: skins (skinned meshes are drawn in their bind
//! pose with their node transforms), morph targets (base shape drawn), animations, cameras,
//! non-triangle primitive modes (skipped), vertex colours, extra texture-coordinate sets,
//! metallic-roughness / normal / occlusion / emissive textures, emissive factors, alpha
//! modes other than opaque, texture wrap modes other than repeat, other scenes than the
//! default, and every extension the file uses. A file that *requires* an extension changing
//! how geometry is stored (mesh compression, quantisation, …) is an error, as the glTF
//! specification asks; required material or lighting extensions are only warned about.

use super::geometry::{finish_mesh, srgb_decode, RawMesh};
use super::load::LoadReport;
use super::{Material, Mesh, SceneError};
use crate::image_io::RgbImage;
use crate::Rgb;
use glam::{Mat4, Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Specular reflectance of dielectrics in the metallic-roughness model (glTF 2.0 spec,
/// Appendix B: F0 = 0.04).
pub const DIELECTRIC_F0: f32 = 0.04;

/// Node nesting deeper than this is treated as a cycle (the glTF validator rejects cycles;
/// this guards against files that were not validated).
const MAX_NODE_DEPTH: usize = 256;

/// Required extensions that only change appearance in ways this renderer ignores anyway;
/// a file requiring them still loads (with a warning). Any other required extension can
/// change how geometry is stored, so the file is refused.
fn required_extension_is_harmless(name: &str) -> bool {
    name.starts_with("KHR_materials_")
        || matches!(
            name,
            "KHR_texture_transform" | "KHR_lights_punctual" | "KHR_xmp_json_ld"
        )
}

/// glTF metallic-roughness → docs/design.md's (kd, ks, g):
/// - `kd = baseColour · (1 − metallic)` (metals have no diffuse term);
/// - `ks = lerp(F0, baseColour, metallic)` with `F0 = 0.04` ([`DIELECTRIC_F0`]): the
///   normal-incidence Fresnel reflectance of the glTF BRDF (spec Appendix B);
/// - `g` from roughness via the Phong–Beckmann relation: Beckmann `α = roughness²`
///   (glTF's perceptual roughness), Phong exponent `s = 2/α² − 2` (Walter et al. 2007,
///   §5.2), and since docs/design.md's `s = 1/(1 − g)`, `g = 1 − 1/s`, clamped to [0, 1]
///   (`s ≤ 1`, i.e. roughness ≥ 0.76, gives the broadest lobe `g = 0`; roughness 0 a mirror).
///
/// Inputs are clamped to [0, 1]. With a base-colour texture, `kd` is further multiplied by
/// the texture at each point (by the renderer, [`Mesh::kd_at`]); `ks` uses the factor only.
pub fn material_from_metallic_roughness(base: Rgb, metallic: f32, roughness: f32) -> Material {
    let base = base.clamp(Rgb::ZERO, Rgb::ONE);
    let metallic = metallic.clamp(0.0, 1.0);
    let roughness = roughness.clamp(0.0, 1.0);
    let alpha = roughness * roughness;
    let gloss = if alpha == 0.0 {
        1.0
    } else {
        let s = 2.0 / (alpha * alpha) - 2.0;
        if s <= 1.0 {
            0.0
        } else {
            (1.0 - 1.0 / s).clamp(0.0, 1.0)
        }
    };
    Material {
        kd: base * (1.0 - metallic),
        ks: Rgb::splat(DIELECTRIC_F0).lerp(base, metallic),
        gloss,
    }
}

/// A glTF image decoded to linear RGB: 8- and 16-bit channels are sRGB-decoded (glTF
/// stores base colour in sRGB), float channels are taken as linear; grey images are
/// replicated and alpha is dropped.
fn linear_image(data: &gltf::image::Data) -> Result<RgbImage, String> {
    use gltf::image::Format;
    let (channels, bytes_per) = match data.format {
        Format::R8 => (1, 1),
        Format::R8G8 => (2, 1),
        Format::R8G8B8 => (3, 1),
        Format::R8G8B8A8 => (4, 1),
        Format::R16 => (1, 2),
        Format::R16G16 => (2, 2),
        Format::R16G16B16 => (3, 2),
        Format::R16G16B16A16 => (4, 2),
        Format::R32G32B32FLOAT => (3, 4),
        Format::R32G32B32A32FLOAT => (4, 4),
    };
    let (w, h) = (data.width as usize, data.height as usize);
    let texel = channels * bytes_per;
    if w == 0 || h == 0 || data.pixels.len() < w * h * texel {
        return Err(format!(
            "{}×{} image with {} bytes of pixels",
            w,
            h,
            data.pixels.len()
        ));
    }
    let lut: Vec<f32> = (0..256).map(|i| srgb_decode(i as f32 / 255.0)).collect();
    let channel = |px: &[u8], c: usize| -> f32 {
        let c = if channels < 3 { 0 } else { c };
        let b = &px[c * bytes_per..(c + 1) * bytes_per];
        match bytes_per {
            1 => lut[b[0] as usize],
            2 => srgb_decode(u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0),
            _ => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    };
    let pixels = data.pixels[..w * h * texel]
        .chunks_exact(texel)
        .map(|px| Rgb::new(channel(px, 0), channel(px, 1), channel(px, 2)))
        .collect();
    Ok(RgbImage {
        width: w,
        height: h,
        data: pixels,
    })
}

/// The local file a relative or `file:` URI names, percent-decoded; `None` for `data:` URIs
/// and other schemes.
fn uri_file(base: &Path, uri: &str) -> Option<PathBuf> {
    if uri.starts_with("data:") {
        return None;
    }
    if let Some(rest) = uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
    {
        return Some(PathBuf::from(rest));
    }
    if uri.contains(':') {
        return None;
    }
    let decoded = urlencoding::decode(uri)
        .map(|c| c.into_owned())
        .unwrap_or_else(|_| uri.to_string());
    Some(base.join(decoded))
}

/// Loads a `.gltf` or `.glb` file (see the module docs).
pub fn load_gltf(
    path: &Path,
    world_from_object: Mat4,
    report: &mut LoadReport,
) -> Result<Vec<Mesh>, SceneError> {
    let gerr = |message: String| SceneError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(SceneError::io(path))?;
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| gerr(e.to_string()))?;

    // Extensions: required ones that change the geometry are fatal; all are reported.
    let fatal: Vec<&str> = document
        .extensions_required()
        .filter(|e| !required_extension_is_harmless(e))
        .collect();
    if !fatal.is_empty() {
        return Err(gerr(format!(
            "requires unsupported extension(s) {} (geometry cannot be read without them)",
            fatal.join(", ")
        )));
    }
    for ext in document.extensions_used() {
        report.unsupported(&format!("extension {ext}"), 1, "ignored");
    }
    validate(&document).map_err(gerr)?;

    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    for buffer in document.buffers() {
        if let gltf::buffer::Source::Uri(uri) = buffer.source() {
            if let Some(file) = uri_file(&base, uri) {
                if !file.exists() {
                    return Err(gerr(format!(
                        "buffer {} file {} does not exist",
                        buffer.index(),
                        file.display()
                    )));
                }
            }
        }
    }
    let buffers =
        gltf::import_buffers(&document, Some(&base), blob).map_err(|e| gerr(e.to_string()))?;

    // File-level features we do not support.
    report.unsupported(
        "skins",
        document.skins().count(),
        "skinned meshes drawn in their bind pose",
    );
    report.unsupported(
        "animations",
        document.animations().count(),
        "the static pose is drawn",
    );
    report.unsupported(
        "cameras",
        document.cameras().count(),
        "the scene's camera is used",
    );
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let scene_count = document.scenes().count();
    if scene_count > 1 {
        report.unsupported(
            "scenes other than the default",
            scene_count - 1,
            "only the default scene is loaded",
        );
    }

    // (node, world_from_node) for every mesh node of the scene, depth first.
    let mut instances: Vec<(gltf::Mesh, Mat4)> = Vec::new();
    match scene {
        Some(scene) => {
            let mut stack: Vec<(gltf::Node, Mat4, usize)> =
                scene.nodes().map(|n| (n, world_from_object, 0)).collect();
            stack.reverse();
            while let Some((node, parent, depth)) = stack.pop() {
                if depth > MAX_NODE_DEPTH {
                    return Err(gerr(format!(
                        "node hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?) at node {}",
                        node.index()
                    )));
                }
                let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
                if let Some(mesh) = node.mesh() {
                    instances.push((mesh, world));
                }
                let children: Vec<_> = node.children().collect();
                for child in children.into_iter().rev() {
                    stack.push((child, world, depth + 1));
                }
            }
        }
        None => {
            report.unsupported(
                "no scene",
                1,
                "every mesh is placed once with the caller's transform",
            );
            instances.extend(document.meshes().map(|m| (m, world_from_object)));
        }
    }

    let mut textures: HashMap<usize, Arc<RgbImage>> = HashMap::new();
    let mut meshes = Vec::new();
    for (mesh, world) in instances {
        let mesh_name = mesh
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("mesh {}", mesh.index()));
        for primitive in mesh.primitives() {
            let label = format!(
                "{}: {} primitive {}",
                path.file_name().unwrap_or_default().to_string_lossy(),
                mesh_name,
                primitive.index()
            );
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                report.unsupported(
                    &format!("primitive mode {:?}", primitive.mode()),
                    1,
                    &format!("{label} skipped"),
                );
                continue;
            }
            let raw = read_primitive(
                &primitive,
                label,
                &buffers,
                &base,
                path,
                &mut textures,
                report,
            )?;
            let Some(raw) = raw else { continue };
            if let Some(m) = finish_mesh(raw, world, path, report)? {
                meshes.push(m);
            }
        }
    }
    Ok(meshes)
}

/// Runs the `gltf` crate's validation (indices, accessor bounds, …), leaving out the
/// complaint about required extensions it does not know, which [`load_gltf`] handles.
fn validate(document: &gltf::Document) -> Result<(), String> {
    use gltf::json::validation::{Error, Validate};
    let root = document.as_json();
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| {
        let path = path();
        if !(error == Error::Unsupported && path.0.starts_with("extensionsRequired")) {
            errors.push(format!("{path}: {error:?}"));
        }
    });
    if errors.is_empty() {
        Ok(())
    } else {
        Err(format!("validation failed: {}", errors.join("; ")))
    }
}

/// One triangle primitive → a [`RawMesh`], or `None` when it has no positions (warned).
fn read_primitive(
    primitive: &gltf::Primitive,
    label: String,
    buffers: &[gltf::buffer::Data],
    base: &Path,
    path: &Path,
    textures: &mut HashMap<usize, Arc<RgbImage>>,
    report: &mut LoadReport,
) -> Result<Option<RawMesh>, SceneError> {
    use gltf::accessor::{DataType, Dimensions};
    use gltf::mesh::Semantic;
    let gerr = |message: String| SceneError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));

    let Some(pos_accessor) = primitive.get(&Semantic::Positions) else {
        report.unsupported("primitive without POSITION", 1, &format!("{label} skipped"));
        return Ok(None);
    };
    if pos_accessor.data_type() != DataType::F32 || pos_accessor.dimensions() != Dimensions::Vec3 {
        return Err(gerr(format!(
            "{label}: POSITION is {:?} {:?}, expected float VEC3",
            pos_accessor.data_type(),
            pos_accessor.dimensions()
        )));
    }
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or_else(|| gerr(format!("{label}: POSITION data lies outside its buffer")))?
        .map(Vec3::from)
        .collect();

    let normals = match primitive.get(&Semantic::Normals) {
        Some(a) if a.data_type() == DataType::F32 && a.dimensions() == Dimensions::Vec3 => {
            let n: Vec<Vec3> = reader
                .read_normals()
                .ok_or_else(|| gerr(format!("{label}: NORMAL data lies outside its buffer")))?
                .map(Vec3::from)
                .collect();
            (n.len() == positions.len()).then_some(n)
        }
        Some(_) => {
            report.unsupported("non-float NORMAL", 1, &format!("{label}: normals computed"));
            None
        }
        None => None,
    };

    let triangles: Vec<[i64; 3]> = match reader.read_indices() {
        Some(indices) => {
            let flat: Vec<i64> = indices.into_u32().map(|i| i as i64).collect();
            flat.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
        }
        None => (0..positions.len() as i64 / 3)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect(),
    };

    // Attributes we do not use.
    for (semantic, _) in primitive.attributes() {
        match semantic {
            Semantic::Colors(set) => report.unsupported(
                &format!("vertex colours (COLOR_{set})"),
                1,
                &format!("{label}: ignored"),
            ),
            Semantic::TexCoords(set) if set > 0 => report.unsupported(
                &format!("texture coordinates TEXCOORD_{set}"),
                1,
                &format!("{label}: only the set of the base-colour texture is read"),
            ),
            _ => {}
        }
    }
    report.unsupported(
        "morph targets",
        primitive.morph_targets().count(),
        &format!("{label}: base shape drawn"),
    );

    // Material.
    let material = primitive.material();
    let pbr = material.pbr_metallic_roughness();
    let [r, g, b, _alpha] = pbr.base_color_factor();
    let mat = material_from_metallic_roughness(
        Rgb::new(r, g, b),
        pbr.metallic_factor(),
        pbr.roughness_factor(),
    );
    let mname = material
        .name()
        .map(str::to_string)
        .unwrap_or_else(|| match material.index() {
            Some(i) => format!("material {i}"),
            None => "default material".into(),
        });
    let unused_texture = |report: &mut LoadReport, what: &str| {
        report.unsupported(what, 1, &format!("{label} ({mname}): ignored"))
    };
    if pbr.metallic_roughness_texture().is_some() {
        unused_texture(report, "metallicRoughnessTexture");
    }
    if material.normal_texture().is_some() {
        unused_texture(report, "normalTexture");
    }
    if material.occlusion_texture().is_some() {
        unused_texture(report, "occlusionTexture");
    }
    if material.emissive_texture().is_some() {
        unused_texture(report, "emissiveTexture");
    }
    if material.emissive_factor() != [0.0; 3] {
        unused_texture(report, "emissiveFactor");
    }
    if material.alpha_mode() != gltf::material::AlphaMode::Opaque {
        unused_texture(report, &format!("alphaMode {:?}", material.alpha_mode()));
    }

    let mut uv_set = 0;
    let mut kd_texture = None;
    if let Some(info) = pbr.base_color_texture() {
        uv_set = info.tex_coord();
        let texture = info.texture();
        let sampler = texture.sampler();
        use gltf::texture::WrappingMode;
        if sampler.wrap_s() != WrappingMode::Repeat || sampler.wrap_t() != WrappingMode::Repeat {
            report.unsupported(
                &format!(
                    "texture wrap mode {:?}/{:?}",
                    sampler.wrap_s(),
                    sampler.wrap_t()
                ),
                1,
                &format!("{label}: sampled with repeat"),
            );
        }
        let image = texture.source();
        let tex = match textures.get(&image.index()) {
            Some(t) => t.clone(),
            None => {
                let t = Arc::new(decode_image(&image, buffers, base, path)?);
                textures.insert(image.index(), t.clone());
                t
            }
        };
        kd_texture = Some(tex);
    }
    let uvs = match reader.read_tex_coords(uv_set) {
        Some(t) => {
            let t: Vec<Vec2> = t.into_f32().map(Vec2::from).collect();
            (t.len() == positions.len()).then_some(t)
        }
        None => None,
    };
    if kd_texture.is_some() && uvs.is_none() {
        report.unsupported(
            "base-colour texture without texture coordinates",
            1,
            &format!("{label}: texture ignored"),
        );
        kd_texture = None;
    }

    Ok(Some(RawMesh {
        name: label,
        positions,
        normals,
        uvs,
        triangles,
        material: mat,
        kd_texture,
    }))
}

/// Decodes one glTF image (embedded in a buffer view, a `data:` URI or a file next to the
/// glTF file) to linear RGB. A file that does not exist is [`SceneError::MissingTexture`].
fn decode_image(
    image: &gltf::Image,
    buffers: &[gltf::buffer::Data],
    base: &Path,
    path: &Path,
) -> Result<RgbImage, SceneError> {
    let label = image
        .name()
        .map(str::to_string)
        .unwrap_or_else(|| format!("image {}", image.index()));
    let label = match image.source() {
        gltf::image::Source::Uri { uri, .. } => {
            if let Some(file) = uri_file(base, uri) {
                if !file.exists() {
                    return Err(SceneError::MissingTexture {
                        path: path.to_path_buf(),
                        texture: file,
                    });
                }
                file.display().to_string()
            } else {
                label
            }
        }
        gltf::image::Source::View { .. } => label,
    };
    let terr = |message: String| SceneError::Texture {
        path: path.to_path_buf(),
        texture: label.clone(),
        message,
    };
    let data = gltf::image::Data::from_source(image.source(), Some(base), buffers)
        .map_err(|e| terr(e.to_string()))?;
    linear_image(&data).map_err(terr)
}
