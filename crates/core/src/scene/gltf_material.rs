//! glTF materials → [`Material::Pbr`] with its [`MaterialTextures`] (docs/design.md
//! "Textures"; the rules for bad input are [`super::gltf_file`]'s module docs').
//!
//! Read: `pbrMetallicRoughness` (`baseColorFactor` with alpha and `baseColorTexture`, sRGB;
//! `metallicFactor`, `roughnessFactor` and `metallicRoughnessTexture`, linear, B and G),
//! `normalTexture` with `scale`, `occlusionTexture` with `strength` (R), `emissiveFactor`
//! and `emissiveTexture` (sRGB) times `KHR_materials_emissive_strength`,
//! `KHR_materials_sheen` (`sheenColorFactor` / `sheenColorTexture`, sRGB;
//! `sheenRoughnessFactor` / `sheenRoughnessTexture`, alpha), `alphaMode` with
//! `alphaCutoff`, and for every texture its sampler (wrap modes, magnification and
//! minification filters with the MIP mode; the MIP chain is generated, glTF images carry
//! none), its `texCoord` (0 or 1) and its `KHR_texture_transform` (offset, rotation, scale
//! and the `texCoord` it overrides). The extensions are read from the file's JSON here (the
//! `gltf` crate knows sheen not at all), every member checked for its type and range.
//!
//! Images are decoded once per (image, colour space): a PNG used both as a base colour and
//! as a normal texture decodes twice (sRGB and linear), one used by ten materials once.

use super::gltf_file::{decode_image, Files};
use super::load::LoadReport;
use super::material::{AlphaMode, Material, Pbr};
use super::texture::{
    ColorSpace, Filter, MaterialTextures, Sampler, TexTransform, Texture, TextureRef, Wrap,
};
use super::SceneError;
use glam::{Vec2, Vec3};
use serde_json::Value;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// Decoded images by (image index, colour space).
pub(super) type ImageCache = HashMap<(usize, ColorSpace), Arc<Texture>>;

/// Extensions of materials and textures this loader reads (not reported as ignored).
pub(super) const READ_EXTENSIONS: [&str; 3] = [
    "KHR_materials_sheen",
    "KHR_materials_emissive_strength",
    "KHR_texture_transform",
];

/// A material as read: the factors, the textures, and its name for messages.
#[derive(Clone, Debug)]
pub(super) struct ReadMaterial {
    pub material: Material,
    pub textures: MaterialTextures,
    pub name: String,
}

/// What reading one material needs.
pub(super) struct MaterialReader<'a> {
    pub document: &'a gltf::Document,
    pub files: &'a Files<'a>,
    pub path: &'a Path,
    pub images: &'a mut ImageCache,
    pub report: &'a mut LoadReport,
}

/// A texture reference as glTF gives it, before decoding.
struct InfoRef<'t, 'v> {
    texture: gltf::Texture<'t>,
    tex_coord: u32,
    transform: Option<&'v Value>,
}

/// The name messages give a material.
pub(super) fn material_name(m: &gltf::Material) -> String {
    match (m.name(), m.index()) {
        (Some(n), _) if !n.is_empty() => n.to_string(),
        (_, Some(i)) => format!("material {i}"),
        (_, None) => "the default material".into(),
    }
}

/// `Err` unless every component of `v` is finite and in [0, 1]; `what` names the member.
fn unit(v: &[f32], what: &str) -> Result<(), String> {
    if v.iter().all(|x| (0.0..=1.0).contains(x)) {
        Ok(())
    } else {
        Err(format!("{what} {v:?} must lie in [0, 1]"))
    }
}

/// A JSON number as f32, finite; `what` names it.
fn number(v: &Value, what: &str) -> Result<f32, String> {
    match v.as_f64() {
        Some(x) if (x as f32).is_finite() => Ok(x as f32),
        Some(x) => Err(format!("{what} {x} is not a finite 32-bit number")),
        None => Err(format!("{what} must be a number, found {}", kind(v))),
    }
}

/// A JSON array of `N` numbers.
fn numbers<const N: usize>(v: &Value, what: &str) -> Result<[f32; N], String> {
    let a = v
        .as_array()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("{what} must be an array of {N} numbers, found {}", kind(v)))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = number(x, what)?;
    }
    Ok(out)
}

/// A JSON non-negative integer.
fn index(v: &Value, what: &str) -> Result<u32, String> {
    v.as_u64()
        .and_then(|i| u32::try_from(i).ok())
        .ok_or_else(|| format!("{what} must be a non-negative integer, found {v}"))
}

/// What a JSON value is, for messages.
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// `KHR_texture_transform` of one texture reference; also the `texCoord` it overrides.
fn texture_transform(v: &Value, what: &str) -> Result<(TexTransform, Option<u32>), String> {
    let what = format!("{what} KHR_texture_transform");
    let o = v
        .as_object()
        .ok_or_else(|| format!("{what} must be an object, found {}", kind(v)))?;
    let mut t = TexTransform::IDENTITY;
    let mut tex_coord = None;
    for (key, value) in o {
        let member = format!("{what}.{key}");
        match key.as_str() {
            "offset" => t.offset = Vec2::from(numbers::<2>(value, &member)?),
            "rotation" => t.rotation = number(value, &member)?,
            "scale" => t.scale = Vec2::from(numbers::<2>(value, &member)?),
            "texCoord" => tex_coord = Some(index(value, &member)?),
            "extensions" | "extras" => {}
            _ => {}
        }
    }
    Ok((t, tex_coord))
}

/// The sampler of `texture` in the project's terms (glTF's defaults where it says nothing:
/// repeat, linear magnification, trilinear minification).
fn sampler_of(texture: &gltf::Texture) -> Sampler {
    use gltf::texture::{MagFilter, MinFilter, WrappingMode};
    let s = texture.sampler();
    let wrap = |w: WrappingMode| match w {
        WrappingMode::Repeat => Wrap::Repeat,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
    };
    let mag = match s.mag_filter() {
        Some(MagFilter::Nearest) => Filter::Nearest,
        Some(MagFilter::Linear) | None => Filter::Linear,
    };
    let (min, mipmap) = match s.min_filter() {
        Some(MinFilter::Nearest) => (Filter::Nearest, None),
        Some(MinFilter::Linear) => (Filter::Linear, None),
        Some(MinFilter::NearestMipmapNearest) => (Filter::Nearest, Some(Filter::Nearest)),
        Some(MinFilter::LinearMipmapNearest) => (Filter::Linear, Some(Filter::Nearest)),
        Some(MinFilter::NearestMipmapLinear) => (Filter::Nearest, Some(Filter::Linear)),
        Some(MinFilter::LinearMipmapLinear) | None => (Filter::Linear, Some(Filter::Linear)),
    };
    Sampler {
        wrap_u: wrap(s.wrap_s()),
        wrap_v: wrap(s.wrap_t()),
        mag,
        min,
        mipmap,
    }
}

impl<'a> MaterialReader<'a> {
    /// An error about material `name`.
    fn err(&self, name: &str, message: String) -> SceneError {
        SceneError::Material {
            path: self.path.to_path_buf(),
            mesh: "(every mesh using it)".into(),
            material: name.to_string(),
            message,
        }
    }

    /// Reads `m` (module docs). `Err` names the file, the material and the member.
    pub(super) fn read(&mut self, m: &gltf::Material) -> Result<ReadMaterial, SceneError> {
        let name = material_name(m);
        let e = |s: &Self, message: String| s.err(&name, message);
        let pbr = m.pbr_metallic_roughness();
        let base = pbr.base_color_factor();
        unit(&base, "baseColorFactor").map_err(|x| e(self, x))?;
        let metallic = pbr.metallic_factor();
        unit(&[metallic], "metallicFactor").map_err(|x| e(self, x))?;
        let roughness = pbr.roughness_factor();
        unit(&[roughness], "roughnessFactor").map_err(|x| e(self, x))?;
        let emissive = m.emissive_factor();
        unit(&emissive, "emissiveFactor").map_err(|x| e(self, x))?;
        let strength = match m.extension_value("KHR_materials_emissive_strength") {
            None => 1.0,
            Some(v) => {
                let what = "KHR_materials_emissive_strength.emissiveStrength";
                let s = match v.as_object() {
                    Some(o) => match o.get("emissiveStrength") {
                        Some(x) => number(x, what),
                        None => Ok(1.0),
                    },
                    None => Err(format!(
                        "KHR_materials_emissive_strength must be an object, found {}",
                        kind(v)
                    )),
                }
                .map_err(|x| e(self, x))?;
                if s < 0.0 {
                    return Err(e(self, format!("{what} {s} must be ≥ 0")));
                }
                s
            }
        };
        let alpha_mode = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => {
                let cutoff = m.alpha_cutoff().unwrap_or(0.5);
                if !(cutoff.is_finite() && cutoff >= 0.0) {
                    return Err(e(
                        self,
                        format!("alphaCutoff {cutoff} must be finite and ≥ 0"),
                    ));
                }
                AlphaMode::Mask { cutoff }
            }
            gltf::material::AlphaMode::Blend => {
                self.report.unsupported(
                    "alphaMode BLEND",
                    1,
                    &format!("{name}: drawn as MASK with alphaCutoff 0.5 (blending is not drawn)"),
                );
                AlphaMode::Mask { cutoff: 0.5 }
            }
        };
        let mut p = Pbr {
            base_color: Vec3::new(base[0], base[1], base[2]),
            alpha: base[3],
            alpha_mode,
            metallic,
            roughness,
            normal_scale: 1.0,
            occlusion_strength: 1.0,
            emissive: Vec3::from(emissive) * strength,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.0,
        };
        let mut t = MaterialTextures::default();
        let tt = "KHR_texture_transform";
        if let Some(i) = pbr.base_color_texture() {
            let r = InfoRef {
                texture: i.texture(),
                tex_coord: i.tex_coord(),
                transform: i.extension_value(tt),
            };
            t.base_color = self.texture(&name, "baseColorTexture", r, ColorSpace::Srgb)?;
        }
        if let Some(i) = pbr.metallic_roughness_texture() {
            let r = InfoRef {
                texture: i.texture(),
                tex_coord: i.tex_coord(),
                transform: i.extension_value(tt),
            };
            t.metallic_roughness =
                self.texture(&name, "metallicRoughnessTexture", r, ColorSpace::Linear)?;
        }
        if let Some(n) = m.normal_texture() {
            p.normal_scale = n.scale();
            if !p.normal_scale.is_finite() {
                return Err(e(
                    self,
                    format!("normalTexture.scale {} must be finite", p.normal_scale),
                ));
            }
            let r = InfoRef {
                transform: n.extension_value(tt),
                tex_coord: n.tex_coord(),
                texture: n.texture(),
            };
            t.normal = self.texture(&name, "normalTexture", r, ColorSpace::Linear)?;
        }
        if let Some(o) = m.occlusion_texture() {
            p.occlusion_strength = o.strength();
            unit(&[p.occlusion_strength], "occlusionTexture.strength").map_err(|x| e(self, x))?;
            let r = InfoRef {
                transform: o.extension_value(tt),
                tex_coord: o.tex_coord(),
                texture: o.texture(),
            };
            t.occlusion = self.texture(&name, "occlusionTexture", r, ColorSpace::Linear)?;
        }
        if let Some(i) = m.emissive_texture() {
            let r = InfoRef {
                texture: i.texture(),
                tex_coord: i.tex_coord(),
                transform: i.extension_value(tt),
            };
            t.emissive = self.texture(&name, "emissiveTexture", r, ColorSpace::Srgb)?;
        }
        if let Some(v) = m.extension_value("KHR_materials_sheen") {
            self.sheen(&name, v, &mut p, &mut t)?;
        }
        let material = Material::Pbr(p);
        material.validate().map_err(|x| self.err(&name, x))?;
        Ok(ReadMaterial {
            material,
            textures: t,
            name,
        })
    }

    /// `KHR_materials_sheen` (module docs).
    fn sheen(
        &mut self,
        name: &str,
        v: &Value,
        p: &mut Pbr,
        t: &mut MaterialTextures,
    ) -> Result<(), SceneError> {
        let o = v.as_object().ok_or_else(|| {
            self.err(
                name,
                format!("KHR_materials_sheen must be an object, found {}", kind(v)),
            )
        })?;
        let what = |k: &str| format!("KHR_materials_sheen.{k}");
        if let Some(c) = o.get("sheenColorFactor") {
            let c = numbers::<3>(c, &what("sheenColorFactor"))
                .and_then(|c| unit(&c, &what("sheenColorFactor")).map(|()| c))
                .map_err(|x| self.err(name, x))?;
            p.sheen_color = Vec3::from(c);
        }
        if let Some(r) = o.get("sheenRoughnessFactor") {
            let r = number(r, &what("sheenRoughnessFactor"))
                .and_then(|r| unit(&[r], &what("sheenRoughnessFactor")).map(|()| r))
                .map_err(|x| self.err(name, x))?;
            p.sheen_roughness = r;
        }
        for (key, space) in [
            ("sheenColorTexture", ColorSpace::Srgb),
            ("sheenRoughnessTexture", ColorSpace::Linear),
        ] {
            let Some(info) = o.get(key) else { continue };
            let r = self
                .json_info(info, &what(key))
                .map_err(|x| self.err(name, x))?;
            let slot = self.texture(name, key, r, space)?;
            match key {
                "sheenColorTexture" => t.sheen_color = slot,
                _ => t.sheen_roughness = slot,
            }
        }
        Ok(())
    }

    /// A `textureInfo` read from extension JSON (`index`, `texCoord`, `extensions`).
    fn json_info<'v>(&self, v: &'v Value, what: &str) -> Result<InfoRef<'a, 'v>, String> {
        let o = v
            .as_object()
            .ok_or_else(|| format!("{what} must be a textureInfo object, found {}", kind(v)))?;
        let i = o
            .get("index")
            .ok_or_else(|| format!("{what} has no index"))
            .and_then(|i| index(i, &format!("{what}.index")))? as usize;
        let count = self.document.textures().count();
        let texture =
            self.document.textures().nth(i).ok_or_else(|| {
                format!("{what}.index {i} names a texture, but the file has {count}")
            })?;
        let tex_coord = match o.get("texCoord") {
            Some(c) => index(c, &format!("{what}.texCoord"))?,
            None => 0,
        };
        let transform = match o.get("extensions") {
            Some(Value::Object(e)) => e.get("KHR_texture_transform"),
            Some(other) => {
                return Err(format!(
                    "{what}.extensions must be an object, found {}",
                    kind(other)
                ))
            }
            None => None,
        };
        Ok(InfoRef {
            texture,
            tex_coord,
            transform,
        })
    }

    /// One texture slot: decoded (or found in the cache) with its sampler, set and
    /// transform. A `texCoord` beyond 1 is reported and the texture left out (`Ok(None)`).
    fn texture(
        &mut self,
        name: &str,
        slot: &str,
        r: InfoRef<'_, '_>,
        color_space: ColorSpace,
    ) -> Result<Option<TextureRef>, SceneError> {
        let (transform, override_set) = match r.transform {
            Some(v) => texture_transform(v, slot).map_err(|x| self.err(name, x))?,
            None => (TexTransform::IDENTITY, None),
        };
        let texcoord = override_set.unwrap_or(r.tex_coord);
        if texcoord > 1 {
            self.report.unsupported(
                &format!("texture coordinates TEXCOORD_{texcoord}"),
                1,
                &format!("{name}: {slot} left out (sets 0 and 1 are read)"),
            );
            return Ok(None);
        }
        let image = r.texture.source();
        let key = (image.index(), color_space);
        let texture = match self.images.get(&key) {
            Some(t) => t.clone(),
            None => {
                let t = Arc::new(
                    decode_image(&image, self.files, self.path, color_space).map_err(
                        |e| match e {
                            SceneError::Texture {
                                path,
                                texture,
                                message,
                            } => SceneError::Texture {
                                path,
                                texture,
                                message: format!("{message} (the {slot} of material '{name}')"),
                            },
                            other => other,
                        },
                    )?,
                );
                self.images.insert(key, t.clone());
                t
            }
        };
        Ok(Some(TextureRef {
            texture,
            sampler: sampler_of(&r.texture),
            texcoord,
            transform,
        }))
    }
}
