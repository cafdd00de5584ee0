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
//! Skins (`JOINTS_0`/`WEIGHTS_0`, four influences per vertex), morph targets (position and
//! normal displacements, default weights) and animations are read by
//! [`super::gltf_anim`]: a mesh they move is kept in its own space with its
//! [`crate::anim::Deformer`] and placed in its rest pose (no animation); [`load_gltf_motion`]
//! returns the deformers and the node hierarchy with the animations.
//!
//! Everything else is named in a `tracing::warn!` and counted in the [`LoadReport`]
//! (`unsupported`), never dropped silently: influences beyond four (`JOINTS_1`), cameras,
//! non-triangle primitive modes (skipped), vertex colours, extra texture-coordinate sets,
//! metallic-roughness / normal / occlusion / emissive textures, emissive factors, alpha
//! modes other than opaque, texture wrap modes other than repeat, other scenes than the
//! default, and every extension the file uses. A file that *requires* an extension changing
//! how geometry is stored (mesh compression, quantisation, …) is an error, as the glTF
//! specification asks; required material or lighting extensions are only warned about.

use super::geometry::{finish_mesh, finish_mesh_mapped, RawMesh};
use super::load::LoadReport;
use super::texture::{ColorSpace, MaterialTextures, Texture, TextureRef};
use super::{Material, Mesh, SceneError};
use crate::input::{read_bounded, MAX_INPUT_BYTES};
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

/// Most mesh instances a scene may place (nodes reached through the hierarchy, each of which
/// copies its mesh): a node list that names the same children many times at each of many
/// levels otherwise grows exponentially. 2¹⁶ is far above real scenes (hundreds).
const MAX_NODE_VISITS: usize = 1 << 16;

/// Most vertices plus indices all mesh instances of a scene may hold together (2²⁶, about
/// 3 GB once read, normals computed and uploaded): each instance is read and stored on its
/// own, so a small mesh placed by thousands of nodes could otherwise take gigabytes from a
/// file of kilobytes. Far above real scenes (the Stanford dragon: 0.2 M).
const MAX_INSTANCED_ELEMENTS: usize = 1 << 26;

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
    Material::phong(
        base * (1.0 - metallic),
        Rgb::splat(DIELECTRIC_F0).lerp(base, metallic),
        gloss,
    )
}

/// A decoded image as 8-bit RGBA texels of `color_space` (16-bit channels are rounded to
/// 8 bits, what the GPU stores), with its MIP chain.
fn texture_of(
    img: image::DynamicImage,
    name: &str,
    color_space: ColorSpace,
) -> Result<Texture, String> {
    let (width, height) = (img.width() as usize, img.height() as usize);
    let texels = img.to_rgba8().pixels().map(|p| p.0).collect();
    Texture::new(name, width, height, texels, color_space)
}

/// Decodes an embedded or referenced image (PNG or JPEG, by `mime` or else by its bytes)
/// within the pixel budget of environment maps ([`crate::env::MAX_PIXELS`]): the header's
/// size is checked against the budget and against the bytes present (PNG:
/// [`crate::input::check_png_size`]; JPEG: at least one bit per 8×8 block) before any pixel
/// storage is allocated.
fn decode_image_bytes(
    bytes: &[u8],
    mime: Option<&str>,
    name: &str,
    color_space: ColorSpace,
) -> Result<Texture, String> {
    use image::ImageFormat;
    let format = match mime {
        Some("image/png") => ImageFormat::Png,
        Some("image/jpeg") => ImageFormat::Jpeg,
        Some(other) => return Err(format!("unsupported image type {other:?}")),
        None => image::guess_format(bytes).map_err(|e| e.to_string())?,
    };
    let max = crate::env::MAX_PIXELS;
    let reader = || {
        let mut r = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
        let mut limits = image::Limits::default();
        limits.max_alloc = Some((max * 16) as u64);
        r.limits(limits);
        r
    };
    let (w, h) = reader().into_dimensions().map_err(|e| e.to_string())?;
    let (w, h) = (w as usize, h as usize);
    if w == 0 || h == 0 || w.saturating_mul(h) > max {
        return Err(format!("{w}×{h} pixels (at most {max}, none zero)"));
    }
    match format {
        ImageFormat::Png => crate::input::check_png_size(w, h, bytes)?,
        ImageFormat::Jpeg => {
            // Every 8×8 block of every component takes at least one bit (its DC code, also
            // in a progressive first scan): with 4:2:0 subsampling six blocks per 16×16
            // pixels, at most 1024 bytes of RGB out per byte in; 2048 leaves slack.
            const JPEG_MAX_RATIO: usize = 2048;
            if w.saturating_mul(h).saturating_mul(3) / JPEG_MAX_RATIO > bytes.len() {
                return Err(format!(
                    "the header declares {w}×{h} pixels, more than {} bytes of JPEG can hold",
                    bytes.len()
                ));
            }
        }
        _ => {}
    }
    let img = reader().decode().map_err(|e| e.to_string())?;
    texture_of(img, name, color_space)
}

/// A `data:` URI's bytes, or `None` when `uri` is not one.
fn data_uri(uri: &str) -> Option<Result<Vec<u8>, String>> {
    let rest = uri.strip_prefix("data:")?;
    Some(match rest.split_once(";base64,") {
        Some((_, b64)) => base64::decode(b64).map_err(|e| format!("invalid base64: {e}")),
        None => Err("a data URI without ';base64,'".into()),
    })
}

/// The file a relative or `file:` URI names inside `base` (percent-decoded), refused with
/// [`SceneError::Confined`] when it is absolute or leaves `base` ([`crate::input::confined`]);
/// an error for other schemes. `what` names the reference for messages.
fn uri_file(base: &Path, uri: &str, path: &Path, what: &str) -> Result<PathBuf, SceneError> {
    let rest = uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"));
    if rest.is_none() && uri.contains(':') {
        return Err(SceneError::Gltf {
            path: path.to_path_buf(),
            message: format!("{what}: unsupported URI scheme in {uri:?}"),
        });
    }
    let raw = rest.unwrap_or(uri);
    let decoded = urlencoding::decode(raw)
        .map(|c| c.into_owned())
        .unwrap_or_else(|_| raw.to_string());
    crate::input::confined(base, &decoded).map_err(|source| SceneError::Confined {
        path: path.to_path_buf(),
        what: format!("{what} URI {uri:?}"),
        source,
    })
}

/// The buffers of `document`: the GLB binary chunk, `data:` URIs, or files inside `base`
/// ([`uri_file`], read within [`MAX_INPUT_BYTES`]); each must hold at least its declared
/// `byteLength` (replaces `gltf::import_buffers`, which follows any path and reads devices
/// such as `/dev/zero` without bound).
fn load_buffers(
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    base: &Path,
    path: &Path,
) -> Result<Vec<gltf::buffer::Data>, SceneError> {
    let gerr = |message: String| SceneError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let what = format!("buffer {}", buffer.index());
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                gerr(format!(
                    "{what} refers to a GLB binary chunk the file lacks"
                ))
            })?,
            gltf::buffer::Source::Uri(uri) => match data_uri(uri) {
                Some(data) => data.map_err(|e| gerr(format!("{what}: {e}")))?,
                None => {
                    let file = uri_file(base, uri, path, &what)?;
                    if !file.exists() {
                        return Err(gerr(format!(
                            "{what} file {} does not exist",
                            file.display()
                        )));
                    }
                    read_bounded(&file, MAX_INPUT_BYTES)?
                }
            },
        };
        if data.len() < buffer.length() {
            return Err(gerr(format!(
                "{what} declares {} bytes but holds {}",
                buffer.length(),
                data.len()
            )));
        }
        out.push(gltf::buffer::Data(data));
    }
    Ok(out)
}

/// Checks every accessor index of every primitive attribute before the `gltf` crate's
/// validation runs (it looks up the `POSITION` accessor without a bounds check and panics).
fn check_attribute_indices(root: &gltf::json::Root) -> Result<(), String> {
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &primitive.attributes {
                if index.value() >= n {
                    let name = match semantic {
                        gltf::json::validation::Checked::Valid(s) => format!("{s:?}"),
                        gltf::json::validation::Checked::Invalid => "(invalid)".into(),
                    };
                    return Err(format!(
                        "mesh {m} primitive {p}: attribute {name} refers to accessor {}, but \
                         there are {n}",
                        index.value()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// `start + stride · (count − 1) + size ≤ limit`, without overflow (`count ≥ 1`).
fn fits(start: usize, stride: usize, count: usize, size: usize, limit: usize) -> bool {
    count
        .checked_sub(1)
        .and_then(|c| c.checked_mul(stride))
        .and_then(|x| x.checked_add(start))
        .and_then(|x| x.checked_add(size))
        .is_some_and(|end| end <= limit)
}

/// What the `gltf` crate's validation leaves to the reader, checked before anything is read
/// (the crate's readers slice and index with these numbers unchecked, or panic on them):
/// every buffer view inside its buffer's data; every accessor at least one element, its
/// stride no shorter than an element, its elements inside its view (or, without a view,
/// no more zero bytes than the buffers hold), its sparse indices of an integer type and
/// sparse indices and values inside their views; every image with exactly one of `uri` and
/// `bufferView`, and a `mimeType` with the latter.
fn check_layout(root: &gltf::json::Root, buffers: &[gltf::buffer::Data]) -> Result<(), String> {
    use gltf::json::accessor::ComponentType;
    use gltf::json::validation::Checked;
    let view_len = |i: usize| root.buffer_views.get(i).map(|v| v.byte_length.0 as usize);
    for (i, view) in root.buffer_views.iter().enumerate() {
        let data = buffers.get(view.buffer.value()).map_or(0, |d| d.0.len());
        let start = view.byte_offset.map_or(0, |o| o.0 as usize);
        if !fits(start, 0, 1, view.byte_length.0 as usize, data) {
            return Err(format!(
                "bufferView {i} (bytes {start} + {}) lies outside buffer {} ({data} bytes)",
                view.byte_length.0,
                view.buffer.value()
            ));
        }
    }
    let component_size = |c: ComponentType| match c {
        ComponentType::I8 | ComponentType::U8 => 1,
        ComponentType::I16 | ComponentType::U16 => 2,
        ComponentType::U32 | ComponentType::F32 => 4,
    };
    let total: usize = buffers.iter().map(|d| d.0.len()).sum();
    for (i, a) in root.accessors.iter().enumerate() {
        let (Checked::Valid(ct), Checked::Valid(ty)) = (&a.component_type, &a.type_) else {
            return Err(format!("accessor {i}: invalid componentType or type"));
        };
        let elem = component_size(ct.0) * ty.multiplicity();
        let count = a.count.0 as usize;
        if count == 0 {
            return Err(format!("accessor {i} has count 0"));
        }
        let stride_of = |view: usize, size: usize| {
            root.buffer_views
                .get(view)
                .and_then(|v| v.byte_stride)
                .map_or(size, |s| s.0)
        };
        match a.buffer_view {
            Some(v) => {
                let stride = stride_of(v.value(), elem);
                let start = a.byte_offset.map_or(0, |o| o.0 as usize);
                if stride < elem {
                    return Err(format!(
                        "accessor {i}: stride {stride} is shorter than its {elem}-byte elements"
                    ));
                }
                if !fits(start, stride, count, elem, view_len(v.value()).unwrap_or(0)) {
                    return Err(format!(
                        "accessor {i} ({count} elements of {elem} bytes from byte {start}, \
                         stride {stride}) lies outside bufferView {}",
                        v.value()
                    ));
                }
            }
            None => {
                if count.saturating_mul(elem) > total {
                    return Err(format!(
                        "accessor {i} without a bufferView declares {count} elements, more \
                         than the file's buffers hold"
                    ));
                }
            }
        }
        if let Some(sparse) = &a.sparse {
            let n = sparse.count.0 as usize;
            let idx_size = match &sparse.indices.component_type {
                Checked::Valid(t) => match t.0 {
                    ComponentType::U8 => 1,
                    ComponentType::U16 => 2,
                    ComponentType::U32 => 4,
                    other => return Err(format!("accessor {i}: sparse indices of type {other:?}")),
                },
                Checked::Invalid => return Err(format!("accessor {i}: invalid sparse indices")),
            };
            let parts = [
                (
                    "indices",
                    sparse.indices.buffer_view.value(),
                    sparse.indices.byte_offset.0,
                    idx_size,
                ),
                (
                    "values",
                    sparse.values.buffer_view.value(),
                    sparse.values.byte_offset.0,
                    elem,
                ),
            ];
            for (what, v, offset, size) in parts {
                let stride = stride_of(v, size);
                if n == 0
                    || n > count
                    || stride < size
                    || !fits(offset as usize, stride, n, size, view_len(v).unwrap_or(0))
                {
                    return Err(format!(
                        "accessor {i}: sparse {what} ({n} of {size} bytes) lie outside \
                         bufferView {v} or exceed the accessor's count"
                    ));
                }
            }
        }
    }
    for (i, image) in root.images.iter().enumerate() {
        match (&image.uri, &image.buffer_view, &image.mime_type) {
            (Some(_), None, _) | (None, Some(_), Some(_)) => {}
            (None, Some(_), None) => {
                return Err(format!("image {i} has a bufferView but no mimeType"))
            }
            _ => {
                return Err(format!(
                    "image {i} must have exactly one of uri and bufferView"
                ))
            }
        }
    }
    Ok(())
}

/// Loads a `.gltf` or `.glb` file (see the module docs), skinned and morphed meshes in their
/// rest pose.
pub fn load_gltf(
    path: &Path,
    world_from_object: Mat4,
    report: &mut LoadReport,
) -> Result<Vec<Mesh>, SceneError> {
    Ok(load_gltf_motion(path, world_from_object, report)?.0)
}

/// [`load_gltf`], also returning what moves the meshes: the node hierarchy with the file's
/// animations, and the deformer of every mesh that a skin, a morph target or an animated
/// node moves (`None` when the file has no skin, morph target or animation).
pub fn load_gltf_motion(
    path: &Path,
    world_from_object: Mat4,
    report: &mut LoadReport,
) -> Result<(Vec<Mesh>, Option<super::motion::FileMotion>), SceneError> {
    let gerr = |message: String| SceneError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let bytes = read_bounded(path, MAX_INPUT_BYTES)?;
    // The gltf crate subtracts the 12-byte header from the GLB's declared length unchecked
    // (an overflow panic in debug builds).
    if let Some(h) = bytes.get(..12).filter(|h| h.starts_with(b"glTF")) {
        let length = u32::from_le_bytes([h[8], h[9], h[10], h[11]]);
        if length < 12 {
            return Err(gerr(format!(
                "the GLB header declares a length of {length} bytes, less than the header"
            )));
        }
    }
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
    check_attribute_indices(document.as_json()).map_err(gerr)?;
    validate(&document).map_err(gerr)?;

    let base = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let buffers = load_buffers(&document, blob, &base, path)?;
    check_layout(document.as_json(), &buffers).map_err(gerr)?;

    // File-level features we do not support.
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

    // Skins, morph targets and animations: the node hierarchy with its animations, read
    // only when the file has any of them (a static file loads as before).
    let rig = if super::gltf_anim::has_motion(&document) {
        Some(super::gltf_anim::read_rig(&document, &buffers, world_from_object).map_err(gerr)?)
    } else {
        None
    };
    let rest = rig.as_ref().map(|r| r.pose(None, 0.0));
    let moving_nodes = rig.as_ref().map(|r| r.moving_nodes()).unwrap_or_default();

    // (mesh, world_from_node, node) for every mesh node of the scene, depth first.
    let mut instances: Vec<(gltf::Mesh, Mat4, Option<gltf::Node>)> = Vec::new();
    match scene {
        Some(scene) => {
            let mut stack: Vec<(gltf::Node, Mat4, usize)> =
                scene.nodes().map(|n| (n, world_from_object, 0)).collect();
            stack.reverse();
            let mut visits = 0usize;
            while let Some((node, parent, depth)) = stack.pop() {
                visits += 1;
                if visits > MAX_NODE_VISITS {
                    return Err(gerr(format!(
                        "the scene reaches more than {MAX_NODE_VISITS} nodes (nodes listed as \
                         children many times?)"
                    )));
                }
                if depth > MAX_NODE_DEPTH {
                    return Err(gerr(format!(
                        "node hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?) at node {}",
                        node.index()
                    )));
                }
                let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
                if let Some(mesh) = node.mesh() {
                    instances.push((mesh, world, Some(node.clone())));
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
            instances.extend(document.meshes().map(|m| (m, world_from_object, None)));
        }
    }

    let files = Files {
        root: document.as_json(),
        buffers: &buffers,
        base: &base,
    };
    let mut textures: HashMap<usize, Arc<Texture>> = HashMap::new();
    let mut meshes = Vec::new();
    // Vertices and indices all instances will read, checked before any is read: instancing
    // multiplies what the file's buffers hold.
    let mut elements = 0usize;
    for (mesh, _, _) in &instances {
        for primitive in mesh.primitives() {
            let count = |a: Option<gltf::Accessor>| a.map_or(0, |a| a.count());
            elements = elements
                .saturating_add(count(primitive.get(&gltf::mesh::Semantic::Positions)))
                .saturating_add(count(primitive.indices()));
        }
    }
    if elements > MAX_INSTANCED_ELEMENTS {
        return Err(gerr(format!(
            "the scene's mesh instances hold {elements} vertices and indices in all, more than \
             the {MAX_INSTANCED_ELEMENTS} budget"
        )));
    }
    let mut deformed = Vec::new();
    for (mesh, world, node) in instances {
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
            let raw = read_primitive(&primitive, label, &files, path, &mut textures, report)?;
            let Some(raw) = raw else { continue };
            // A primitive that a skin, a morph target or an animated node moves is kept in
            // its mesh's own space and posed (here at rest) by its deformer.
            let moving = match &node {
                Some(node) => {
                    node.skin().is_some()
                        || primitive.morph_targets().count() > 0
                        || moving_nodes.get(node.index()).copied().unwrap_or(false)
                }
                None => false,
            };
            let (Some(rest), Some(node), true) = (&rest, &node, moving) else {
                report.unsupported(
                    "morph targets of a mesh no node places",
                    primitive.morph_targets().count(),
                    &format!("{}: base shape drawn", raw.name),
                );
                if let Some(m) = finish_mesh(raw, world, path, report)? {
                    meshes.push(m);
                }
                continue;
            };
            let label = raw.name.clone();
            let Some((mut m, kept)) = finish_mesh_mapped(raw, Mat4::IDENTITY, path, report)? else {
                continue;
            };
            let (deformer, normalised) = super::gltf_anim::read_deformer(
                &primitive,
                node,
                &buffers,
                &kept,
                std::mem::take(&mut m.positions),
                std::mem::take(&mut m.normals),
            )
            .map_err(|e| gerr(format!("{label}: {e}")))?;
            if normalised > 0 {
                tracing::warn!(
                    file = %path.display(),
                    mesh = %label,
                    normalised,
                    "joint weights not summing to 1 were divided by their sum"
                );
                report.weights_normalised += normalised;
            }
            if primitive.get(&gltf::mesh::Semantic::Joints(1)).is_some() {
                report.unsupported(
                    "more than four joints per vertex (JOINTS_1)",
                    1,
                    &format!("{label}: only JOINTS_0/WEIGHTS_0 are used"),
                );
            }
            // Winding follows the rest pose's handedness (finish_mesh flips mirrored
            // placements; this mesh was finished in its own space).
            let pose = deformer.pose(rest);
            let linear = glam::Mat3::from_mat4(pose.joint_matrices[0]);
            if linear.determinant() < 0.0 {
                for t in &mut m.indices {
                    t.swap(1, 2);
                }
            }
            let (p, n) = crate::anim::skin_vertices(&deformer, &pose);
            m.positions = p;
            m.normals = n;
            deformed.push((meshes.len(), deformer));
            meshes.push(m);
        }
    }
    Ok((
        meshes,
        rig.map(|rig| super::motion::FileMotion { rig, deformed }),
    ))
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

/// Where a primitive's data comes from: the glTF JSON, the loaded buffers, and the folder
/// that relative URIs are resolved (and confined) in.
#[derive(Clone, Copy)]
struct Files<'a> {
    root: &'a gltf::json::Root,
    buffers: &'a [gltf::buffer::Data],
    base: &'a Path,
}

/// One triangle primitive → a [`RawMesh`], or `None` when it has no positions (warned).
fn read_primitive(
    primitive: &gltf::Primitive,
    label: String,
    files: &Files,
    path: &Path,
    textures: &mut HashMap<usize, Arc<Texture>>,
    report: &mut LoadReport,
) -> Result<Option<RawMesh>, SceneError> {
    use gltf::accessor::{DataType, Dimensions};
    use gltf::mesh::Semantic;
    let gerr = |message: String| SceneError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let buffers = files.buffers;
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

    if let Some(a) = primitive.indices() {
        let integer = matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::U32);
        if !integer || a.dimensions() != Dimensions::Scalar {
            return Err(gerr(format!(
                "{label}: indices are {:?} {:?}, expected an unsigned integer SCALAR",
                a.data_type(),
                a.dimensions()
            )));
        }
    }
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
                let t = Arc::new(decode_image(&image, files, path, ColorSpace::Srgb)?);
                textures.insert(image.index(), t.clone());
                t
            }
        };
        kd_texture = Some(TextureRef::new(tex));
    }
    // The accessor's type is checked before the `gltf` crate reads it: its reader panics
    // (`unreachable!`) on any type but unsigned byte, unsigned short and float.
    if let Some(a) = primitive.get(&Semantic::TexCoords(uv_set)) {
        if a.dimensions() != Dimensions::Vec2
            || !matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::F32)
        {
            return Err(gerr(format!(
                "{label}: TEXCOORD_{uv_set} (accessor {}) is {:?} {:?}, expected float, \
                 unsigned byte or unsigned short VEC2",
                a.index(),
                a.data_type(),
                a.dimensions()
            )));
        }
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
        textures: MaterialTextures {
            base_color: kd_texture,
            ..Default::default()
        },
    }))
}

/// Decodes one glTF image (embedded in a buffer view, a `data:` URI or a file inside the
/// glTF file's folder, read within [`MAX_INPUT_BYTES`]) to linear RGB ([`decode_image_bytes`]).
/// A file that does not exist is [`SceneError::MissingTexture`]; one outside the folder is
/// [`SceneError::Confined`].
fn decode_image(
    image: &gltf::Image,
    files: &Files,
    path: &Path,
    color_space: ColorSpace,
) -> Result<Texture, SceneError> {
    let Files {
        root,
        buffers,
        base,
    } = *files;
    let json = root
        .images
        .get(image.index())
        .ok_or_else(|| SceneError::Gltf {
            path: path.to_path_buf(),
            message: format!("image {} does not exist", image.index()),
        })?;
    let mut label = image
        .name()
        .map(str::to_string)
        .unwrap_or_else(|| format!("image {}", image.index()));
    let terr = |label: &str, message: String| SceneError::Texture {
        path: path.to_path_buf(),
        texture: label.to_string(),
        message,
    };
    let bytes: Vec<u8>;
    let slice: &[u8] = match (&json.uri, json.buffer_view) {
        (Some(uri), _) => match data_uri(uri) {
            Some(data) => {
                bytes = data.map_err(|e| terr(&label, e))?;
                &bytes
            }
            None => {
                let file = uri_file(base, uri, path, &format!("image {}", image.index()))?;
                if !file.exists() {
                    return Err(SceneError::MissingTexture {
                        path: path.to_path_buf(),
                        texture: file,
                    });
                }
                label = file.display().to_string();
                bytes = read_bounded(&file, MAX_INPUT_BYTES)?;
                &bytes
            }
        },
        (None, Some(view)) => {
            // check_layout has placed every buffer view inside its buffer's data.
            let view = root
                .buffer_views
                .get(view.value())
                .ok_or_else(|| terr(&label, "bufferView does not exist".into()))?;
            let start = view.byte_offset.map_or(0, |o| o.0 as usize);
            let end = start.saturating_add(view.byte_length.0 as usize);
            buffers
                .get(view.buffer.value())
                .and_then(|d| d.0.get(start..end))
                .ok_or_else(|| terr(&label, "bufferView lies outside its buffer".into()))?
        }
        (None, None) => return Err(terr(&label, "neither uri nor bufferView".into())),
    };
    let mime = json.mime_type.as_ref().map(|m| m.0.as_str());
    decode_image_bytes(slice, mime, &label, color_space).map_err(|e| terr(&label, e))
}
