//! Materials: the paper's Phong model or glTF's metallic-roughness model with sheen and
//! emission (docs/design.md "The shading model", "The glTF model"). A material holds the
//! factors; the textures that multiply them are the mesh's ([`super::Mesh::textures`],
//! [`super::texture::MaterialTextures`]).

use crate::model::pbr::PbrPoint;
use glam::Vec3;

/// The paper's material: `L_o = kd·∫L V (n·ω)/π dω + ks·∫L V K_s(r, ω) dω`,
/// `K_s = (s+1)/(2π)·max(0, r·ω)^s`, `s = 1/(1 − g)`; `g = 1` is a perfect mirror.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Phong {
    /// Diffuse albedo, linear RGB in [0, 1] (times the base-colour texture, when the mesh
    /// has one).
    pub kd: Vec3,
    /// Glossy weight, linear RGB in [0, 1].
    pub ks: Vec3,
    /// Glossiness g ∈ [0, 1]; 1 means a perfect mirror.
    pub gloss: f32,
}

impl Default for Phong {
    fn default() -> Self {
        Phong {
            kd: Vec3::splat(0.5),
            ks: Vec3::ZERO,
            gloss: 0.0,
        }
    }
}

impl Phong {
    /// The glossy lobe ([`crate::model::Lobe::from_gloss`]).
    pub fn lobe(&self) -> crate::model::Lobe {
        crate::model::Lobe::from_gloss(self.gloss)
    }

    /// Phong exponent `s = 1/(1 − g)`; `f32::INFINITY` for the mirror.
    pub fn phong_exponent(&self) -> f32 {
        self.lobe().exponent() as f32
    }
}

/// What glTF's `alphaMode` does with the base colour's alpha.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase", tag = "mode")]
pub enum AlphaMode {
    /// Alpha is ignored.
    #[default]
    Opaque,
    /// A point whose alpha is below `cutoff` is not there: not drawn, casting no shadow,
    /// letting rays through.
    Mask {
        /// glTF's `alphaCutoff` (default 0.5).
        cutoff: f32,
    },
}

impl AlphaMode {
    /// Whether a point of alpha `a` is there.
    pub fn keeps(self, a: f32) -> bool {
        match self {
            AlphaMode::Opaque => true,
            AlphaMode::Mask { cutoff } => a >= cutoff,
        }
    }
}

/// glTF 2.0's metallic-roughness material with `KHR_materials_sheen`,
/// `KHR_materials_emissive_strength` and the occlusion and normal textures' factors: every
/// field is the factor the corresponding texture (if any) multiplies (docs/design.md "The
/// glTF model").
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pbr {
    /// `baseColorFactor` RGB, linear in [0, 1].
    pub base_color: Vec3,
    /// `baseColorFactor` alpha ∈ [0, 1].
    pub alpha: f32,
    /// `alphaMode` with `alphaCutoff` (glTF's `BLEND` is loaded as a mask at ½, with a
    /// warning: order-independent blending is not drawn).
    pub alpha_mode: AlphaMode,
    /// `metallicFactor` ∈ [0, 1].
    pub metallic: f32,
    /// `roughnessFactor` ∈ [0, 1], perceptual (`α = r²`).
    pub roughness: f32,
    /// `normalTexture.scale`: the tangent-space normal's x and y are multiplied by it.
    pub normal_scale: f32,
    /// `occlusionTexture.strength` ∈ [0, 1]: `1 + strength·(texel − 1)`.
    pub occlusion_strength: f32,
    /// `emissiveFactor` × `emissiveStrength`: emitted radiance, linear RGB, ≥ 0.
    pub emissive: Vec3,
    /// `sheenColorFactor`, linear in [0, 1]; zero turns the sheen off.
    pub sheen_color: Vec3,
    /// `sheenRoughnessFactor` ∈ [0, 1].
    pub sheen_roughness: f32,
}

impl Default for Pbr {
    /// glTF's default material: white, fully metallic, fully rough (the specification's
    /// defaults of `pbrMetallicRoughness`).
    fn default() -> Self {
        Pbr {
            base_color: Vec3::ONE,
            alpha: 1.0,
            alpha_mode: AlphaMode::Opaque,
            metallic: 1.0,
            roughness: 1.0,
            normal_scale: 1.0,
            occlusion_strength: 1.0,
            emissive: Vec3::ZERO,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.0,
        }
    }
}

impl Pbr {
    /// The paper's material as glTF's (what `model = "gltf"` makes of a Phong mesh): its
    /// diffuse colour as a dielectric's base colour, its lobe's roughness
    /// ([`super::file::roughness_from_gloss`]).
    pub fn from_phong(q: &Phong) -> Pbr {
        Pbr {
            base_color: q.kd.clamp(Vec3::ZERO, Vec3::ONE),
            metallic: 0.0,
            roughness: super::file::roughness_from_gloss(q.gloss),
            ..Pbr::default()
        }
    }

    /// A dielectric or metal of one colour without sheen, emission or textures.
    pub fn new(base_color: Vec3, metallic: f32, roughness: f32) -> Pbr {
        Pbr {
            base_color,
            metallic,
            roughness,
            ..Pbr::default()
        }
    }

    /// The material's factors as a point of the BRDF (no texture).
    pub fn point(&self) -> PbrPoint {
        PbrPoint {
            base_color: self.base_color,
            metallic: self.metallic,
            roughness: self.roughness,
            sheen_color: self.sheen_color,
            sheen_roughness: self.sheen_roughness,
        }
    }
}

/// Which shading model a material follows (scene key `model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The paper's diffuse + normalised Phong ([`Phong`]).
    Phong,
    /// glTF metallic-roughness with sheen ([`Pbr`]).
    Gltf,
}

impl ModelKind {
    /// Both, in the order `--help` lists them.
    pub const ALL: [ModelKind; 2] = [ModelKind::Phong, ModelKind::Gltf];

    /// The name scene files and flags use.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Phong => "phong",
            ModelKind::Gltf => "gltf",
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        ModelKind::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("expected phong or gltf, found '{s}'"))
    }
}

/// A mesh's material.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "lowercase")]
pub enum Material {
    /// The paper's model.
    Phong(Phong),
    /// glTF's model.
    #[serde(rename = "gltf")]
    Pbr(Pbr),
}

impl Default for Material {
    /// Phong's matte grey (`kd` ½, no gloss): what a mesh without a material gets.
    fn default() -> Self {
        Material::Phong(Phong::default())
    }
}

/// `Err` naming `what` unless every channel of `c` is finite and non-negative.
fn check_colour(c: Vec3, what: &str) -> Result<(), String> {
    if c.is_finite() && c.min_element() >= 0.0 {
        Ok(())
    } else {
        Err(format!("{what} {c} must be finite and non-negative"))
    }
}

/// `Err` naming `what` unless `x` lies in [0, 1].
fn check_unit(x: f32, what: &str) -> Result<(), String> {
    if (0.0..=1.0).contains(&x) {
        Ok(())
    } else {
        Err(format!("{what} {x} must lie in [0, 1]"))
    }
}

impl Material {
    /// A Phong material.
    pub fn phong(kd: Vec3, ks: Vec3, gloss: f32) -> Material {
        Material::Phong(Phong { kd, ks, gloss })
    }

    /// Which model it follows.
    pub fn kind(&self) -> ModelKind {
        match self {
            Material::Phong(_) => ModelKind::Phong,
            Material::Pbr(_) => ModelKind::Gltf,
        }
    }

    /// The Phong parameters, if it is one.
    pub fn as_phong(&self) -> Option<&Phong> {
        match self {
            Material::Phong(p) => Some(p),
            Material::Pbr(_) => None,
        }
    }

    /// The glTF parameters, if it is one.
    pub fn as_pbr(&self) -> Option<&Pbr> {
        match self {
            Material::Pbr(p) => Some(p),
            Material::Phong(_) => None,
        }
    }

    /// The alpha mode (Phong materials are opaque).
    pub fn alpha_mode(&self) -> AlphaMode {
        match self {
            Material::Phong(_) => AlphaMode::Opaque,
            Material::Pbr(p) => p.alpha_mode,
        }
    }

    /// The rules every renderer applies to a material before drawing it (the GPU renderer
    /// when it is built and in `set_materials`, the reference renderer when it is built):
    /// colours finite and non-negative in every channel (emission may exceed 1), scalars in
    /// [0, 1] (the normal scale finite). `Err` is the reason, naming the field and its value.
    /// (Scene files and flags are held to the stricter [0, 1] per channel where they are
    /// read, naming the flag or key.)
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Material::Phong(p) => {
                check_colour(p.kd, "kd")?;
                check_colour(p.ks, "ks")?;
                check_unit(p.gloss, "gloss")
            }
            Material::Pbr(p) => {
                check_colour(p.base_color, "baseColorFactor")?;
                check_unit(p.alpha, "baseColorFactor alpha")?;
                check_unit(p.metallic, "metallicFactor")?;
                check_unit(p.roughness, "roughnessFactor")?;
                if !p.normal_scale.is_finite() {
                    return Err(format!("normal scale {} must be finite", p.normal_scale));
                }
                check_unit(p.occlusion_strength, "occlusion strength")?;
                check_colour(p.emissive, "emission")?;
                check_colour(p.sheen_color, "sheenColorFactor")?;
                check_unit(p.sheen_roughness, "sheenRoughnessFactor")?;
                if let AlphaMode::Mask { cutoff } = p.alpha_mode {
                    if !cutoff.is_finite() || cutoff < 0.0 {
                        return Err(format!("alphaCutoff {cutoff} must be finite and ≥ 0"));
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_field() {
        let bad = Material::Pbr(Pbr {
            roughness: 1.5,
            ..Pbr::default()
        });
        assert!(bad.validate().unwrap_err().contains("roughnessFactor 1.5"));
        let bad = Material::Pbr(Pbr {
            emissive: Vec3::new(f32::NAN, 0.0, 0.0),
            ..Pbr::default()
        });
        assert!(bad.validate().unwrap_err().contains("emission"));
        let bright = Material::Pbr(Pbr {
            emissive: Vec3::splat(40.0),
            ..Pbr::default()
        });
        assert!(bright.validate().is_ok());
        assert!(Material::phong(Vec3::ONE, Vec3::ZERO, 2.0)
            .validate()
            .unwrap_err()
            .contains("gloss 2"));
    }

    #[test]
    fn alpha_mask_keeps_what_reaches_the_cutoff() {
        let m = AlphaMode::Mask { cutoff: 0.5 };
        assert!(m.keeps(0.5) && !m.keeps(0.49));
        assert!(AlphaMode::Opaque.keeps(0.0));
    }

    #[test]
    fn model_names_round_trip() {
        for k in ModelKind::ALL {
            assert_eq!(k.name().parse::<ModelKind>().unwrap(), k);
        }
        assert!("ggx"
            .parse::<ModelKind>()
            .unwrap_err()
            .contains("phong or gltf"));
    }
}
