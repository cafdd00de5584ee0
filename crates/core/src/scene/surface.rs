//! A mesh's material at one surface point: its factors times its textures there, and the
//! shading normal its normal texture gives (docs/design.md "The glTF model", "Textures").
//! The reference renderer shades with these; the real-time renderer's shader computes the
//! same per pixel (`material.wgsl`, whose twins these are).

use super::material::{Material, Pbr};
use super::texture::{MaterialTextures, TextureRef};
use super::Mesh;
use crate::model::pbr::PbrPoint;
use glam::{Vec2, Vec3, Vec4};

/// The vertex attributes interpolated at a point of a triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointAttributes {
    /// The interpolated vertex normal (not normalised).
    pub normal: Vec3,
    /// Texture coordinates of set 0 (zero without).
    pub uv0: Vec2,
    /// Texture coordinates of set 1 (zero without).
    pub uv1: Vec2,
    /// The interpolated tangent (xyz not normalised, w the handedness of the first vertex),
    /// zero without tangents.
    pub tangent: Vec4,
}

/// What the material is at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SurfacePoint {
    /// The paper's model: `kd` (times the base-colour texture), `ks`, `g`.
    Phong {
        /// Diffuse albedo.
        kd: Vec3,
        /// Glossy weight.
        ks: Vec3,
        /// Glossiness.
        gloss: f32,
    },
    /// glTF's model.
    Pbr {
        /// The BRDF's parameters here.
        point: PbrPoint,
        /// Base-colour alpha (factor × texture).
        alpha: f32,
        /// Ambient occlusion `1 + strength·(texel − 1)`, 1 without a texture.
        occlusion: f32,
        /// Emitted radiance (factor × strength × texture).
        emissive: Vec3,
    },
}

impl Mesh {
    /// The attributes at barycentric coordinates `(b1, b2)` of triangle `tri` (the point
    /// `(1 − b1 − b2)·p0 + b1·p1 + b2·p2`).
    pub fn attributes_at(&self, tri: usize, b1: f32, b2: f32) -> PointAttributes {
        let [i0, i1, i2] = self.indices[tri].map(|i| i as usize);
        let b0 = 1.0 - b1 - b2;
        let uv = |set: &[Vec2]| {
            if set.is_empty() {
                Vec2::ZERO
            } else {
                set[i0] * b0 + set[i1] * b1 + set[i2] * b2
            }
        };
        let tangent = if self.tangents.is_empty() {
            Vec4::ZERO
        } else {
            let t = self.tangents[i0].truncate() * b0
                + self.tangents[i1].truncate() * b1
                + self.tangents[i2].truncate() * b2;
            t.extend(handedness(self.tangents[i0].w))
        };
        PointAttributes {
            normal: self.normals[i0] * b0 + self.normals[i1] * b1 + self.normals[i2] * b2,
            uv0: uv(&self.uvs),
            uv1: uv(&self.uvs1),
            tangent,
        }
    }

    /// The material at a point with attributes `a`, its textures read at MIP level of
    /// detail `lod` ([`TextureRef::sample`]).
    pub fn surface_at(&self, a: &PointAttributes, lod: f32) -> SurfacePoint {
        material_at(&self.material, &self.textures, a, lod)
    }

    /// The shading normal before the two-sided rule (unit, or zero where the interpolated
    /// normal is): the interpolated normal, bent by the normal texture where the material
    /// has one ([`perturb_normal`]).
    pub fn shading_normal(&self, a: &PointAttributes, lod: f32) -> Vec3 {
        let n = a.normal.normalize_or_zero();
        match (&self.textures.normal, &self.material) {
            (Some(t), Material::Pbr(p)) if a.tangent != Vec4::ZERO => {
                perturb_normal(n, a.tangent, texel_normal(read(t, a, lod), p.normal_scale))
            }
            _ => n,
        }
    }
}

/// ±1 from a tangent's w (0 and NaN count as +1, as MikkTSpace writes none of them).
pub fn handedness(w: f32) -> f32 {
    if w < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Texture `t` at the point's coordinates of its set.
fn read(t: &TextureRef, a: &PointAttributes, lod: f32) -> Vec4 {
    let uv = if t.texcoord == 1 { a.uv1 } else { a.uv0 };
    t.sample(uv, lod)
}

/// `material` with `textures` at a point with attributes `a` (module docs; [`Mesh::surface_at`]).
pub fn material_at(
    material: &Material,
    textures: &MaterialTextures,
    a: &PointAttributes,
    lod: f32,
) -> SurfacePoint {
    let tex = |t: &Option<TextureRef>| t.as_ref().map(|t| read(t, a, lod));
    match material {
        Material::Phong(p) => {
            let kd = match tex(&textures.base_color) {
                Some(c) => p.kd * c.truncate(),
                None => p.kd,
            };
            SurfacePoint::Phong {
                kd,
                ks: p.ks,
                gloss: p.gloss,
            }
        }
        Material::Pbr(p) => pbr_at(p, textures, &tex),
    }
}

fn pbr_at(
    p: &Pbr,
    t: &MaterialTextures,
    tex: &dyn Fn(&Option<TextureRef>) -> Option<Vec4>,
) -> SurfacePoint {
    let one = Vec4::ONE;
    let base = tex(&t.base_color).unwrap_or(one);
    let mr = tex(&t.metallic_roughness).unwrap_or(one);
    let occlusion = tex(&t.occlusion).map_or(1.0, |o| 1.0 + p.occlusion_strength * (o.x - 1.0));
    let emissive = p.emissive * tex(&t.emissive).unwrap_or(one).truncate();
    let sheen_color = p.sheen_color * tex(&t.sheen_color).unwrap_or(one).truncate();
    let sheen_roughness = p.sheen_roughness * tex(&t.sheen_roughness).unwrap_or(one).w;
    SurfacePoint::Pbr {
        point: PbrPoint {
            base_color: p.base_color * base.truncate(),
            metallic: (p.metallic * mr.z).clamp(0.0, 1.0),
            roughness: (p.roughness * mr.y).clamp(0.0, 1.0),
            sheen_color,
            sheen_roughness: sheen_roughness.clamp(0.0, 1.0),
        },
        alpha: p.alpha * base.w,
        occlusion: occlusion.clamp(0.0, 1.0),
        emissive,
    }
}

/// The tangent-space normal of a normal texture's texel (linear RGB in [0, 1]):
/// `normalize((2r − 1)·s, (2g − 1)·s, 2b − 1)` with `s` the material's normal scale (glTF's
/// `normalTexture.scale`). A texel that gives no direction (all three zero) is the
/// unperturbed normal `(0, 0, 1)`.
pub fn texel_normal(texel: Vec4, scale: f32) -> Vec3 {
    let t = texel.truncate() * 2.0 - Vec3::ONE;
    let n = Vec3::new(t.x * scale, t.y * scale, t.z);
    let len = n.length();
    if len > 1e-6 && len.is_finite() {
        n / len
    } else {
        Vec3::Z
    }
}

/// The normal `tangent_space` (unit, +Z along the surface normal) expressed in the frame of
/// the unit normal `n` and the tangent `t` (xyz, w the handedness): the tangent made
/// orthogonal to n, the bitangent `w · n × t`, the result normalised. Where the tangent is
/// parallel to n (or zero) there is no frame and `n` is returned.
pub fn perturb_normal(n: Vec3, t: Vec4, tangent_space: Vec3) -> Vec3 {
    let tt = t.truncate() - n * n.dot(t.truncate());
    let len = tt.length();
    if len <= 1e-6 || !len.is_finite() || n == Vec3::ZERO {
        return n;
    }
    let tt = tt / len;
    let b = n.cross(tt) * handedness(t.w);
    let m = tt * tangent_space.x + b * tangent_space.y + n * tangent_space.z;
    m.normalize_or(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::texture::{ColorSpace, Texture};
    use std::sync::Arc;

    /// The flat texel (½, ½, 1) leaves the normal as it is; a texel leaning along +x tilts
    /// the normal towards the tangent, and a negative handedness mirrors the bitangent.
    #[test]
    fn normal_texture_tilts_along_the_tangent_frame() {
        let n = Vec3::Y;
        let t = Vec4::new(1.0, 0.0, 0.0, 1.0);
        let flat = texel_normal(Vec4::new(0.5, 0.5, 1.0, 1.0), 1.0);
        assert!((perturb_normal(n, t, flat) - n).length() < 1e-6);
        // 45° towards +x in tangent space: (1, 0, 1)/√2 → (r, g, b) = (1, ½, 1).
        let tilted = texel_normal(Vec4::new(1.0, 0.5, 1.0, 1.0), 1.0);
        let m = perturb_normal(n, t, tilted);
        let want = Vec3::new(1.0, 1.0, 0.0).normalize();
        assert!((m - want).length() < 1e-6, "{m}");
        // Along the bitangent: b = n × t = Y × X = −Z, mirrored by w = −1 to +Z.
        let up = texel_normal(Vec4::new(0.5, 1.0, 1.0, 1.0), 1.0);
        let b = perturb_normal(n, t, up);
        assert!(
            (b - Vec3::new(0.0, 1.0, -1.0).normalize()).length() < 1e-6,
            "{b}"
        );
        let b = perturb_normal(n, Vec4::new(1.0, 0.0, 0.0, -1.0), up);
        assert!(
            (b - Vec3::new(0.0, 1.0, 1.0).normalize()).length() < 1e-6,
            "{b}"
        );
        // Scale 0 flattens any texel.
        assert!((texel_normal(Vec4::new(1.0, 0.0, 1.0, 1.0), 0.0) - Vec3::Z).length() < 1e-6);
        // A tangent along the normal gives no frame.
        assert_eq!(perturb_normal(n, Vec4::new(0.0, 2.0, 0.0, 1.0), tilted), n);
    }

    /// Factors times textures, channel by channel as glTF assigns them.
    #[test]
    fn textures_multiply_their_factors() {
        let tex = |px: [u8; 4], cs| {
            Some(TextureRef::new(Arc::new(
                Texture::new("t", 1, 1, vec![px], cs).unwrap(),
            )))
        };
        let textures = MaterialTextures {
            base_color: tex([255, 188, 0, 128], ColorSpace::Srgb),
            metallic_roughness: tex([0, 128, 255, 0], ColorSpace::Linear),
            occlusion: tex([51, 0, 0, 0], ColorSpace::Linear),
            ..Default::default()
        };
        let m = Material::Pbr(Pbr {
            occlusion_strength: 0.5,
            metallic: 0.5,
            ..Pbr::default()
        });
        let a = PointAttributes {
            normal: Vec3::Y,
            uv0: Vec2::splat(0.5),
            uv1: Vec2::ZERO,
            tangent: Vec4::ZERO,
        };
        let SurfacePoint::Pbr {
            point,
            alpha,
            occlusion,
            ..
        } = material_at(&m, &textures, &a, 0.0)
        else {
            panic!("a glTF material gives a glTF point");
        };
        assert!((point.base_color - Vec3::new(1.0, 0.5029, 0.0)).length() < 1e-3);
        assert!((alpha - 128.0 / 255.0).abs() < 1e-6);
        assert!((point.roughness - 128.0 / 255.0).abs() < 1e-6);
        assert!((point.metallic - 0.5).abs() < 1e-6);
        assert!((occlusion - (1.0 + 0.5 * (0.2 - 1.0))).abs() < 1e-6);
    }
}
