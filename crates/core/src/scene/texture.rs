//! Material textures as both renderers read them: 8-bit RGBA texels with a full MIP chain,
//! a sampler (wrap modes and filters, glTF's), a texture-coordinate set and a
//! `KHR_texture_transform`.
//!
//! The texels are stored as the GPU stores them (`Rgba8UnormSrgb` for colour,
//! `Rgba8Unorm` for data), so [`TextureRef::sample`], the CPU twin of the shader's
//! `textureSampleLevel`, reads the same numbers: an sRGB texel is decoded to linear before
//! filtering, as the hardware does. Levels below the first are made by
//! [`Texture::new`] when the file has none (glTF images never carry them): each texel the
//! mean of the 2×2 texels above it in linear values, re-encoded to 8 bits (for odd sizes the
//! last row or column is repeated).
//!
//! Conventions: texture coordinates have (0, 0) at the image's top-left corner and v
//! downwards (glTF's); texel `(i, j)` of a level of `w × h` texels has its centre at
//! `((i + ½)/w, (j + ½)/h)`.

use glam::{Mat3, Vec2, Vec4};
use std::sync::Arc;

/// How a texture coordinate outside [0, 1] wraps (glTF's sampler `wrapS` / `wrapT`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Wrap {
    /// The fractional part (glTF's default).
    #[default]
    Repeat,
    /// Every other repetition mirrored.
    MirroredRepeat,
    /// The edge texel continues.
    ClampToEdge,
}

impl Wrap {
    /// The texel index `i` of a level `n` texels wide, wrapped into `0 … n−1`.
    pub fn texel(self, i: i64, n: usize) -> usize {
        let n = n.max(1) as i64;
        (match self {
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::ClampToEdge => i.clamp(0, n - 1),
            Wrap::MirroredRepeat => {
                let k = i.rem_euclid(2 * n);
                if k < n {
                    k
                } else {
                    2 * n - 1 - k
                }
            }
        }) as usize
    }
}

/// A texture filter (magnification, minification, or between MIP levels).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Filter {
    /// The nearest texel (level).
    Nearest,
    /// Linear interpolation (the default where a file gives no filter).
    #[default]
    Linear,
}

/// How a texture is read: glTF's sampler. A file that names no filters gets trilinear
/// filtering, what glTF viewers use.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct Sampler {
    /// Wrapping of u.
    pub wrap_u: Wrap,
    /// Wrapping of v.
    pub wrap_v: Wrap,
    /// Filter where a texel covers more than a pixel.
    pub mag: Filter,
    /// Filter within a level where a pixel covers more than a texel.
    pub min: Filter,
    /// Filter between MIP levels; `None` reads the first level only (glTF's `NEAREST` and
    /// `LINEAR` minification filters).
    pub mipmap: Option<Filter>,
}

impl Sampler {
    /// Repeat, trilinear.
    pub const DEFAULT: Sampler = Sampler {
        wrap_u: Wrap::Repeat,
        wrap_v: Wrap::Repeat,
        mag: Filter::Linear,
        min: Filter::Linear,
        mipmap: Some(Filter::Linear),
    };
}

/// `KHR_texture_transform`: texture coordinates are scaled, then rotated, then offset,
/// `uv' = T(offset) · R(rotation) · S(scale) · uv`, with the rotation counter-clockwise in
/// radians in the extension's sense (`[cos, sin; −sin, cos]` in uv, whose v points down).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TexTransform {
    /// Added last.
    pub offset: Vec2,
    /// Radians.
    pub rotation: f32,
    /// Applied first.
    pub scale: Vec2,
}

impl Default for TexTransform {
    fn default() -> Self {
        TexTransform::IDENTITY
    }
}

impl TexTransform {
    /// No change.
    pub const IDENTITY: TexTransform = TexTransform {
        offset: Vec2::ZERO,
        rotation: 0.0,
        scale: Vec2::ONE,
    };

    /// The 3×3 matrix acting on `(u, v, 1)` (the extension's product, column-major).
    pub fn matrix(&self) -> Mat3 {
        let (s, c) = self.rotation.sin_cos();
        let translation = Mat3::from_cols_array(&[
            1.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            self.offset.x,
            self.offset.y,
            1.0,
        ]);
        let rotation = Mat3::from_cols_array(&[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
        let scale = Mat3::from_diagonal(glam::Vec3::new(self.scale.x, self.scale.y, 1.0));
        translation * rotation * scale
    }

    /// `uv` transformed.
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let m = self.matrix();
        (m * uv.extend(1.0)).truncate()
    }

    /// Whether it changes nothing.
    pub fn is_identity(&self) -> bool {
        *self == TexTransform::IDENTITY
    }
}

/// What a texture's texels mean: colour in the sRGB transfer function (base colour,
/// emission, sheen colour) or linear data (metallic-roughness, normals, occlusion).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorSpace {
    /// sRGB-encoded colour, decoded before filtering.
    Srgb,
    /// Values used as they are.
    Linear,
}

/// One MIP level: `width × height` RGBA texels, rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    /// Texels across.
    pub width: usize,
    /// Texels down.
    pub height: usize,
    /// `width · height` texels, row-major.
    pub texels: Vec<[u8; 4]>,
}

/// A texture: the levels from the full size down to 1 × 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Where it came from (a file, or "image 3 of scene.glb"), for messages.
    pub name: String,
    /// How its texels are decoded.
    pub color_space: ColorSpace,
    /// Level 0 first; each next level half the size (rounded down, at least 1).
    pub levels: Vec<Level>,
}

/// The sRGB transfer function's decoding of an 8-bit value (IEC 61966-2-1).
pub fn srgb_to_linear(v: u8) -> f32 {
    let c = v as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB encoding of a linear value, to 8 bits (rounded to nearest).
pub fn linear_to_srgb8(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let e = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (e * 255.0 + 0.5).floor().clamp(0.0, 255.0) as u8
}

impl Texture {
    /// A texture of `width × height` texels (row-major RGBA), with its MIP chain generated
    /// (module docs). `Err` when the sizes do not match the texels.
    pub fn new(
        name: impl Into<String>,
        width: usize,
        height: usize,
        texels: Vec<[u8; 4]>,
        color_space: ColorSpace,
    ) -> Result<Texture, String> {
        let name = name.into();
        if width == 0 || height == 0 || texels.len() != width.saturating_mul(height) {
            return Err(format!(
                "{name}: {} texels for a {width}×{height} texture",
                texels.len()
            ));
        }
        let mut levels = vec![Level {
            width,
            height,
            texels,
        }];
        while let Some(last) = levels.last() {
            if last.width == 1 && last.height == 1 {
                break;
            }
            let next = shrink(last, color_space);
            levels.push(next);
        }
        Ok(Texture {
            name,
            color_space,
            levels,
        })
    }

    /// The size of level 0.
    pub fn size(&self) -> (usize, usize) {
        (self.levels[0].width, self.levels[0].height)
    }

    /// Bytes of all levels (4 per texel).
    pub fn bytes(&self) -> u64 {
        self.levels.iter().map(|l| 4 * l.texels.len() as u64).sum()
    }

    /// Texel `(x, y)` of `level`, decoded to linear values (the alpha channel is always
    /// linear).
    pub fn texel(&self, level: usize, x: usize, y: usize) -> Vec4 {
        let l = &self.levels[level];
        let t = l.texels[y * l.width + x];
        match self.color_space {
            ColorSpace::Srgb => Vec4::new(
                srgb_to_linear(t[0]),
                srgb_to_linear(t[1]),
                srgb_to_linear(t[2]),
                t[3] as f32 / 255.0,
            ),
            ColorSpace::Linear => Vec4::new(
                t[0] as f32 / 255.0,
                t[1] as f32 / 255.0,
                t[2] as f32 / 255.0,
                t[3] as f32 / 255.0,
            ),
        }
    }

    /// One level read at `uv` with `filter` and the sampler's wrap modes.
    fn sample_level(&self, level: usize, uv: Vec2, filter: Filter, sampler: &Sampler) -> Vec4 {
        let l = &self.levels[level];
        let (w, h) = (l.width, l.height);
        let fx = uv.x * w as f32 - 0.5;
        let fy = uv.y * h as f32 - 0.5;
        match filter {
            Filter::Nearest => {
                let x = sampler.wrap_u.texel((fx + 0.5).floor() as i64, w);
                let y = sampler.wrap_v.texel((fy + 0.5).floor() as i64, h);
                self.texel(level, x, y)
            }
            Filter::Linear => {
                let (x0, y0) = (fx.floor(), fy.floor());
                let (tx, ty) = (fx - x0, fy - y0);
                let (x0, y0) = (x0 as i64, y0 as i64);
                let xa = sampler.wrap_u.texel(x0, w);
                let xb = sampler.wrap_u.texel(x0 + 1, w);
                let ya = sampler.wrap_v.texel(y0, h);
                let yb = sampler.wrap_v.texel(y0 + 1, h);
                let top = self
                    .texel(level, xa, ya)
                    .lerp(self.texel(level, xb, ya), tx);
                let bottom = self
                    .texel(level, xa, yb)
                    .lerp(self.texel(level, xb, yb), tx);
                top.lerp(bottom, ty)
            }
        }
    }
}

/// The next MIP level of `l` (module docs).
fn shrink(l: &Level, color_space: ColorSpace) -> Level {
    let (w, h) = ((l.width / 2).max(1), (l.height / 2).max(1));
    let decode = |v: u8, c: usize| match (color_space, c) {
        (ColorSpace::Srgb, 0..=2) => srgb_to_linear(v),
        _ => v as f32 / 255.0,
    };
    let encode = |v: f32, c: usize| match (color_space, c) {
        (ColorSpace::Srgb, 0..=2) => linear_to_srgb8(v),
        _ => (v.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u8,
    };
    let mut texels = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let mut px = [0u8; 4];
            for (c, out) in px.iter_mut().enumerate() {
                let mut sum = 0.0;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let sx = (2 * x + dx).min(l.width - 1);
                    let sy = (2 * y + dy).min(l.height - 1);
                    sum += decode(l.texels[sy * l.width + sx][c], c);
                }
                *out = encode(0.25 * sum, c);
            }
            texels.push(px);
        }
    }
    Level {
        width: w,
        height: h,
        texels,
    }
}

/// A texture as a material uses it: the image, its sampler, which texture-coordinate set
/// and which transform.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureRef {
    /// The texels (shared between the materials that use the same image the same way).
    pub texture: Arc<Texture>,
    /// How it is read.
    pub sampler: Sampler,
    /// The texture-coordinate set, 0 or 1 (`TEXCOORD_0`, `TEXCOORD_1`).
    pub texcoord: u32,
    /// `KHR_texture_transform` (identity without).
    pub transform: TexTransform,
}

impl TextureRef {
    /// A texture read with the default sampler from set 0, untransformed.
    pub fn new(texture: Arc<Texture>) -> TextureRef {
        TextureRef {
            texture,
            sampler: Sampler::DEFAULT,
            texcoord: 0,
            transform: TexTransform::IDENTITY,
        }
    }

    /// The texture at the texture coordinates `uv` of its set (before the transform) and MIP
    /// level of detail `lod` (0 = the full size; the twin of the shader's
    /// `textureSampleLevel`): the transform applied, then the level(s) read with the
    /// sampler's filters — the magnification filter at `lod ≤ 0`, else the minification
    /// filter in the level(s) the MIP filter picks. Linear values.
    pub fn sample(&self, uv: Vec2, lod: f32) -> Vec4 {
        let uv = self.transform.apply(uv);
        let t = &self.texture;
        let s = &self.sampler;
        let top = (t.levels.len() - 1) as f32;
        if lod.is_nan() || lod <= 0.0 {
            return t.sample_level(0, uv, s.mag, s);
        }
        match s.mipmap {
            None => t.sample_level(0, uv, s.min, s),
            Some(Filter::Nearest) => {
                let level = (lod + 0.5).floor().min(top) as usize;
                t.sample_level(level, uv, s.min, s)
            }
            Some(Filter::Linear) => {
                let lod = lod.min(top);
                let k = lod.floor() as usize;
                let f = lod - k as f32;
                let a = t.sample_level(k, uv, s.min, s);
                if f <= 0.0 || k + 1 >= t.levels.len() {
                    return a;
                }
                a.lerp(t.sample_level(k + 1, uv, s.min, s), f)
            }
        }
    }
}

/// The textures of a material, each optional. Which channels each one's values come from
/// is glTF's (docs/design.md "The glTF model"): base colour RGB × factor with alpha,
/// metallic in B and roughness in G, the tangent-space normal in RGB, occlusion in R, emission
/// RGB, sheen colour RGB and sheen roughness in A. A Phong material uses `base_color` alone,
/// multiplied onto its `kd`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialTextures {
    /// Base colour (sRGB) and alpha.
    pub base_color: Option<TextureRef>,
    /// Roughness (G) and metallic (B), linear.
    pub metallic_roughness: Option<TextureRef>,
    /// Tangent-space normal (RGB = XYZ · ½ + ½), linear.
    pub normal: Option<TextureRef>,
    /// Ambient occlusion (R), linear.
    pub occlusion: Option<TextureRef>,
    /// Emission (sRGB).
    pub emissive: Option<TextureRef>,
    /// Sheen colour (sRGB).
    pub sheen_color: Option<TextureRef>,
    /// Sheen roughness (A), linear.
    pub sheen_roughness: Option<TextureRef>,
}

impl MaterialTextures {
    /// Every texture that is set, with the name of its slot.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &TextureRef)> {
        [
            ("baseColorTexture", &self.base_color),
            ("metallicRoughnessTexture", &self.metallic_roughness),
            ("normalTexture", &self.normal),
            ("occlusionTexture", &self.occlusion),
            ("emissiveTexture", &self.emissive),
            ("sheenColorTexture", &self.sheen_color),
            ("sheenRoughnessTexture", &self.sheen_roughness),
        ]
        .into_iter()
        .filter_map(|(n, t)| t.as_ref().map(|t| (n, t)))
    }

    /// Whether no texture is set.
    pub fn is_empty(&self) -> bool {
        self.iter().next().is_none()
    }

    /// The highest texture-coordinate set any texture reads (`None` without textures).
    pub fn max_texcoord(&self) -> Option<u32> {
        self.iter().map(|(_, t)| t.texcoord).max()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(w: usize, h: usize, f: impl Fn(usize, usize) -> [u8; 4], cs: ColorSpace) -> Texture {
        let texels = (0..w * h).map(|k| f(k % w, k / w)).collect();
        Texture::new("test", w, h, texels, cs).unwrap()
    }

    #[test]
    fn wrap_modes_fold_indices_as_gltf_says() {
        assert_eq!(Wrap::Repeat.texel(-1, 4), 3);
        assert_eq!(Wrap::Repeat.texel(9, 4), 1);
        assert_eq!(Wrap::ClampToEdge.texel(-5, 4), 0);
        assert_eq!(Wrap::ClampToEdge.texel(7, 4), 3);
        // Mirrored: 0 1 2 3 | 3 2 1 0 | 0 1 …
        let m: Vec<usize> = (-2..10).map(|i| Wrap::MirroredRepeat.texel(i, 4)).collect();
        assert_eq!(m, [1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0, 1]);
    }

    /// sRGB decoding at values known on paper (0, 1, the linear segment's end) and the
    /// round trip of every 8-bit value.
    #[test]
    fn srgb_round_trips() {
        assert_eq!(srgb_to_linear(0), 0.0);
        assert!((srgb_to_linear(255) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(10) - 10.0 / 255.0 / 12.92).abs() < 1e-7);
        // 0.5 linear is 187.5 encoded (0.7354 · 255).
        assert_eq!(linear_to_srgb8(0.5), 188);
        for v in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb_to_linear(v)), v);
        }
    }

    /// The MIP chain: sizes halve (rounding down) to 1 × 1, and a level of a black-and-white
    /// checker averages in linear light (sRGB 188, not the 128 of averaging encoded values).
    #[test]
    fn mips_halve_and_average_in_linear() {
        let t = texture(
            6,
            3,
            |x, y| {
                if (x + y) % 2 == 0 {
                    [255; 4]
                } else {
                    [0, 0, 0, 255]
                }
            },
            ColorSpace::Srgb,
        );
        let sizes: Vec<(usize, usize)> = t.levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, [(6, 3), (3, 1), (1, 1)]);
        assert_eq!(t.levels[1].texels[0], [188, 188, 188, 255]);
        let lin = texture(2, 2, |x, _| [255 * x as u8, 0, 0, 0], ColorSpace::Linear);
        assert_eq!(lin.levels[1].texels[0][0], 128);
    }

    /// Bilinear sampling between texel centres, nearest sampling, wrap at the border and the
    /// transform: hand-worked values on a 2 × 1 linear texture of red 0 and 255.
    #[test]
    fn sampling_filters_and_transforms() {
        let t = Arc::new(texture(
            2,
            1,
            |x, _| [255 * x as u8, 0, 0, 255],
            ColorSpace::Linear,
        ));
        let mut r = TextureRef::new(t);
        // Texel centres at u = 0.25 and 0.75.
        assert!((r.sample(Vec2::new(0.25, 0.5), 0.0).x - 0.0).abs() < 1e-6);
        assert!((r.sample(Vec2::new(0.5, 0.5), 0.0).x - 0.5).abs() < 1e-6);
        // Repeat: u = 0 is half-way between texel 1 (wrapped from −1) and texel 0.
        assert!((r.sample(Vec2::new(0.0, 0.5), 0.0).x - 0.5).abs() < 1e-6);
        r.sampler.wrap_u = Wrap::ClampToEdge;
        assert!((r.sample(Vec2::new(0.0, 0.5), 0.0).x - 0.0).abs() < 1e-6);
        r.sampler.mag = Filter::Nearest;
        assert_eq!(r.sample(Vec2::new(0.55, 0.5), 0.0).x, 1.0);
        // Scale by ½ then offset by ¼: u = 1 reads at 0.75.
        r.sampler.mag = Filter::Linear;
        r.transform = TexTransform {
            offset: Vec2::new(0.25, 0.0),
            rotation: 0.0,
            scale: Vec2::new(0.5, 1.0),
        };
        assert!((r.sample(Vec2::new(1.0, 0.5), 0.0).x - 1.0).abs() < 1e-6);
        // A level of detail past the chain reads the 1 × 1 level: the mean.
        r.transform = TexTransform::IDENTITY;
        assert!((r.sample(Vec2::new(0.3, 0.5), 5.0).x - 128.0 / 255.0).abs() < 1e-6);
    }

    /// The extension's rotation: a quarter turn maps (1, 0) to (0, −1) in uv (its matrix is
    /// `[cos, sin; −sin, cos]` applied to column vectors).
    #[test]
    fn rotation_follows_the_extension() {
        let t = TexTransform {
            offset: Vec2::ZERO,
            rotation: std::f32::consts::FRAC_PI_2,
            scale: Vec2::ONE,
        };
        let p = t.apply(Vec2::new(1.0, 0.0));
        assert!((p - Vec2::new(0.0, -1.0)).length() < 1e-6, "{p}");
    }
}
