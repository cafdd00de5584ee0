//! Wavefront MTL material libraries → glTF's model ([`Pbr`]) with its textures, for OBJ files
//! ([`super::obj`]).
//!
//! # The mapping (docs/design.md "Textures")
//!
//! | MTL | glTF model |
//! |---|---|
//! | `Kd`, `map_Kd` (sRGB) | base colour factor and texture (factor 1 when only the map is given) |
//! | `d` (or `Tr` = 1 − d), `map_d` | alpha: `map_d` (its alpha channel where the image has one, else its luminance) goes into the base-colour texture's alpha and the material is masked at 0.5 (blending is not drawn; warned); a uniform `d` < 1 alone is warned about and drawn opaque |
//! | `Pm`, `map_Pm` | metallic factor and the B channel of the metallic-roughness texture |
//! | no `Pm`: `Kd` black (every channel ≤ 0.04) and `Ks` brighter | a metal (metallic 1) of base colour `Ks` (`map_Ks` its texture): how Phong exporters write metals, and the inverse of [`super::gltf_file::material_from_metallic_roughness`] at metallic 1; any other `Ks` is a dielectric's, whose F0 the model fixes at 0.04, so `Ks` and `map_Ks` are not used (`map_Ks` warned about) |
//! | `Pr`, `map_Pr` | roughness factor and the G channel of the metallic-roughness texture |
//! | no `Pr`: `Ns`, `map_Ns` | roughness `r = (2 / (Ns + 2))^¼`, the inverse of the Phong–Beckmann relation the project uses for the other direction (Beckmann `α = r²`, Phong exponent `s = 2/α² − 2`); `map_Ns` scales `Ns` (1000 when only the map is given) and is baked texel by texel into the roughness channel; neither: roughness 1 |
//! | `norm` | tangent-space normal texture (linear; `-bm` is its scale) |
//! | `bump`, `map_Bump` | a colour image is taken as a normal map (`-bm` its scale), as most exporters write it; a grey one (every texel R = G = B) is a **height map**, turned into a normal map by central differences: `n = normalise(−bm·∂h/∂x, bm·∂h/∂y, 1)` with the heights in [0, 1] and the differences per texel (x right, y down the image, hence the sign: the normal map's green points up) |
//! | `Ke`, `map_Ke` (sRGB) | emission factor (≥ 0) and texture |
//! | `Ps`, `map_Ps` (sRGB) | sheen colour (one value is grey); the extension has no sheen roughness, so the sheen roughness is the material's roughness |
//! | texture options | `-o` offset and `-s` scale (u, v) as a texture transform (turned into glTF's v-down coordinates), `-clamp on` as clamp-to-edge, `-bm`, `-imfchan` (r, g, b, m, l) for scalar maps; others warned about and ignored |
//!
//! Scalar maps (`map_d`, `map_Ns`, `map_Pr`, `map_Pm`, `bump`) read the channel `-imfchan`
//! names, by default the luminance (Rec. 709 weights of the values). The metallic-roughness
//! texture combines `map_Pr` (or the baked `map_Ns`) and `map_Pm` at the larger one's size
//! (the other resampled to its nearest texels), with the first one's options.
//!
//! Statements of the format this model has no use for (`Ka`, `Ni`, `illum`, `Tf`, `map_Ka`,
//! `Pc`, `aniso`, `disp`, `decal`, `refl`, …) are counted in the [`LoadReport`] and ignored.
//! Values out of range (colours and `d`, `Pr`, `Pm`, `Ps` outside [0, 1], `Ns` or `Ke`
//! negative), non-finite or unreadable numbers, and textures that are missing, corrupt or
//! of another kind than PNG or JPEG are errors naming the MTL file, its line and the
//! material (the bad-input rule of [`super::gltf_file`]).

use super::load::LoadReport;
use super::material::{AlphaMode, Material, Pbr};
use super::texture::{
    ColorSpace, MaterialTextures, Sampler, TexTransform, Texture, TextureRef, Wrap,
};
use super::texture_file::TextureFiles;
use super::SceneError;
use glam::{Vec2, Vec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A texture statement's file and options.
#[derive(Clone, Debug, PartialEq)]
pub struct MapSpec {
    /// The file, as written (relative to the MTL's folder).
    pub file: String,
    /// `-bm`, 1 by default.
    pub bm: f32,
    /// `-o u v`, in OBJ's coordinates (v up).
    pub offset: Vec2,
    /// `-s u v`.
    pub scale: Vec2,
    /// `-clamp on`.
    pub clamp: bool,
    /// `-imfchan`.
    pub channel: Option<char>,
    /// Its line, for messages.
    pub line: usize,
}

/// One `newmtl` as the file gives it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MtlMaterial {
    /// Its name.
    pub name: String,
    /// Line of its `newmtl`.
    pub line: usize,
    /// Colours and numbers by statement (`Kd`, `Ks`, `Ke`, `Ps`: three values; `Ns`, `d`,
    /// `Tr`, `Pr`, `Pm`: one, repeated).
    pub values: BTreeMap<String, Vec3>,
    /// Texture statements by name (`map_Kd`, `bump`, …; `map_bump` is `map_Bump`).
    pub maps: BTreeMap<String, MapSpec>,
}

/// Colour statements (three numbers, or one for grey).
const COLOURS: [&str; 4] = ["Kd", "Ks", "Ke", "Ps"];
/// Scalar statements.
const SCALARS: [&str; 5] = ["Ns", "d", "Tr", "Pr", "Pm"];
/// Texture statements read.
const MAPS: [&str; 10] = [
    "map_Kd", "map_Ks", "map_Ns", "map_d", "map_Bump", "bump", "norm", "map_Pr", "map_Pm", "map_Ke",
];

/// Parses an MTL file's text; `path` names it in errors, `report` counts what is ignored.
pub fn parse_mtl(
    text: &str,
    path: &Path,
    report: &mut LoadReport,
) -> Result<Vec<MtlMaterial>, SceneError> {
    let mut out: Vec<MtlMaterial> = Vec::new();
    for (n, raw_line) in text.lines().enumerate() {
        let line = n + 1;
        let l = raw_line.split('#').next().unwrap_or("").trim();
        let mut words = l.split_whitespace();
        let Some(key) = words.next() else { continue };
        let rest: Vec<&str> = words.collect();
        let err = |material: &str, message: String| SceneError::Material {
            path: path.to_path_buf(),
            mesh: format!("line {line}"),
            material: material.to_string(),
            message,
        };
        if key == "newmtl" {
            out.push(MtlMaterial {
                name: rest.join(" "),
                line,
                ..MtlMaterial::default()
            });
            continue;
        }
        let Some(m) = out.last_mut() else {
            report.unsupported(
                &format!("MTL statement `{key}` before any newmtl"),
                1,
                &format!("{}: line {line} ignored", path.display()),
            );
            continue;
        };
        let key = if key == "map_bump" { "map_Bump" } else { key };
        let numbers = |rest: &[&str]| -> Result<Vec<f32>, String> {
            rest.iter()
                .map(|w| match w.parse::<f32>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    _ => Err(format!("`{key}`: '{w}' is not a finite number")),
                })
                .collect()
        };
        if COLOURS.contains(&key) {
            let v = numbers(&rest).map_err(|e| err(&m.name, e))?;
            let c = match v.as_slice() {
                [g] => Vec3::splat(*g),
                [r, g, b] => Vec3::new(*r, *g, *b),
                _ => {
                    return Err(err(
                        &m.name,
                        format!("`{key}` takes one or three numbers, found {}", v.len()),
                    ))
                }
            };
            m.values.insert(key.to_string(), c);
        } else if SCALARS.contains(&key) {
            let v = numbers(&rest).map_err(|e| err(&m.name, e))?;
            let [x] = v.as_slice() else {
                return Err(err(
                    &m.name,
                    format!("`{key}` takes one number, found {}", v.len()),
                ));
            };
            m.values.insert(key.to_string(), Vec3::splat(*x));
        } else if MAPS.contains(&key) || key == "map_Ps" {
            let spec = parse_map(&rest, line, report, path)
                .map_err(|e| err(&m.name, format!("`{key}`: {e}")))?;
            m.maps.insert(key.to_string(), spec);
        } else {
            report.unsupported(
                &format!("MTL statement `{key}`"),
                1,
                &format!("{}: ignored (no use in the glTF model)", path.display()),
            );
        }
    }
    Ok(out)
}

/// A texture statement's options and file name.
fn parse_map(
    words: &[&str],
    line: usize,
    report: &mut LoadReport,
    path: &Path,
) -> Result<MapSpec, String> {
    let mut spec = MapSpec {
        file: String::new(),
        bm: 1.0,
        offset: Vec2::ZERO,
        scale: Vec2::ONE,
        clamp: false,
        channel: None,
        line,
    };
    let num = |w: Option<&&str>, what: &str| -> Result<f32, String> {
        match w.map(|w| w.parse::<f32>()) {
            Some(Ok(x)) if x.is_finite() => Ok(x),
            _ => Err(format!("option {what} needs a finite number")),
        }
    };
    let mut i = 0;
    while i < words.len() {
        let w = words[i];
        match w {
            "-bm" => {
                spec.bm = num(words.get(i + 1), w)?;
                i += 2;
            }
            "-o" | "-s" => {
                let u = num(words.get(i + 1), w)?;
                // v (and w) are optional; a word that is not a number ends the option.
                let v = words.get(i + 2).and_then(|x| x.parse::<f32>().ok());
                let wv = words.get(i + 3).and_then(|x| x.parse::<f32>().ok());
                let default = if w == "-o" { 0.0 } else { 1.0 };
                let v = v.filter(|x| x.is_finite());
                let uv = Vec2::new(u, v.unwrap_or(default));
                i += 2 + usize::from(v.is_some()) + usize::from(v.is_some() && wv.is_some());
                if w == "-o" {
                    spec.offset = uv;
                } else {
                    spec.scale = uv;
                }
            }
            "-clamp" => {
                spec.clamp = match words.get(i + 1).copied() {
                    Some("on") => true,
                    Some("off") => false,
                    _ => return Err("option -clamp needs on or off".into()),
                };
                i += 2;
            }
            "-imfchan" => {
                spec.channel = match words.get(i + 1).copied() {
                    Some(c @ ("r" | "g" | "b" | "m" | "l")) => c.chars().next(),
                    Some(other) => {
                        report.unsupported(
                            &format!("MTL -imfchan {other}"),
                            1,
                            &format!("{}: line {line}: the luminance is used", path.display()),
                        );
                        None
                    }
                    None => return Err("option -imfchan needs a channel".into()),
                };
                i += 2;
            }
            "-blendu" | "-blendv" | "-cc" | "-type" => {
                report.unsupported(
                    &format!("MTL texture option {w}"),
                    1,
                    &format!("{}: line {line}: ignored", path.display()),
                );
                i += 2;
            }
            "-mm" | "-texres" | "-boost" | "-t" => {
                let count = match w {
                    "-mm" => 2,
                    "-t" => 3,
                    _ => 1,
                };
                report.unsupported(
                    &format!("MTL texture option {w}"),
                    1,
                    &format!("{}: line {line}: ignored", path.display()),
                );
                i += 1 + count;
            }
            _ => {
                spec.file = words[i..].join(" ");
                break;
            }
        }
    }
    if spec.file.is_empty() {
        return Err("no file name".into());
    }
    Ok(spec)
}

/// Where MTL textures come from: the MTL file (for messages), its folder (references are
/// confined to it), and the cache of decoded files.
pub struct MapFiles<'a> {
    /// The MTL file.
    pub mtl: &'a Path,
    /// Its folder.
    pub dir: &'a Path,
    /// Decoded images.
    pub files: &'a mut TextureFiles,
}

impl MapFiles<'_> {
    /// The image a map names, decoded as `space`.
    fn image(
        &mut self,
        m: &MtlMaterial,
        key: &str,
        spec: &MapSpec,
        space: ColorSpace,
    ) -> Result<Arc<Texture>, SceneError> {
        let file: PathBuf = crate::input::confined(self.dir, &spec.file).map_err(|source| {
            SceneError::Confined {
                path: self.mtl.to_path_buf(),
                what: format!("the {key} of material '{}' (line {})", m.name, spec.line),
                source,
            }
        })?;
        self.files.load(
            self.mtl,
            &file,
            space,
            &format!("the {key} of material '{}', line {}", m.name, spec.line),
        )
    }
}

/// The reference to a texture with a map's options (OBJ coordinates turned into glTF's:
/// `u' = s_u·u + o_u`, `v' = s_v·v + 1 − s_v − o_v` with v down).
fn reference(texture: Arc<Texture>, spec: &MapSpec) -> TextureRef {
    let wrap = if spec.clamp {
        Wrap::ClampToEdge
    } else {
        Wrap::Repeat
    };
    TextureRef {
        texture,
        sampler: Sampler {
            wrap_u: wrap,
            wrap_v: wrap,
            ..Sampler::DEFAULT
        },
        texcoord: 0,
        transform: TexTransform {
            offset: Vec2::new(spec.offset.x, 1.0 - spec.scale.y - spec.offset.y),
            rotation: 0.0,
            scale: spec.scale,
        },
    }
}

/// One scalar channel of level 0 of `t` (linear values in [0, 1]): `-imfchan`'s channel, or
/// the default `default` (`'l'`: Rec. 709 luminance; `'a'`: alpha where the image has any
/// texel below opaque, else the luminance).
fn scalar_channel(t: &Texture, channel: Option<char>, default: char) -> Vec<f32> {
    let l = &t.levels[0];
    let has_alpha = l.texels.iter().any(|p| p[3] < 255);
    let c = match (channel, default) {
        (Some(c), _) => c,
        (None, 'a') if has_alpha => 'm',
        _ => 'l',
    };
    l.texels
        .iter()
        .map(|p| {
            let v = |i: usize| p[i] as f32 / 255.0;
            match c {
                'r' => v(0),
                'g' => v(1),
                'b' => v(2),
                'm' => v(3),
                _ => 0.2126 * v(0) + 0.7152 * v(1) + 0.0722 * v(2),
            }
        })
        .collect()
}

/// `values` (`w × h`) resampled to `nw × nh` at the nearest texels.
fn resample(values: &[f32], w: usize, h: usize, nw: usize, nh: usize) -> Vec<f32> {
    if (w, h) == (nw, nh) {
        return values.to_vec();
    }
    (0..nw * nh)
        .map(|k| {
            let (x, y) = (k % nw, k / nw);
            let sx = ((x as f32 + 0.5) * w as f32 / nw as f32) as usize;
            let sy = ((y as f32 + 0.5) * h as f32 / nh as f32) as usize;
            values
                .get(sy.min(h.saturating_sub(1)) * w + sx.min(w.saturating_sub(1)))
                .copied()
                .unwrap_or(0.0)
        })
        .collect()
}

/// An 8-bit value of `x` in [0, 1].
fn byte(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// A normal map from the heights `h` (`w × h`, in [0, 1]) by central differences per texel,
/// wrapping or clamping at the border (module docs).
pub fn height_to_normal(heights: &[f32], w: usize, h: usize, bm: f32, clamp: bool) -> Vec<[u8; 4]> {
    let at = |x: i64, y: i64| {
        let (x, y) = if clamp {
            (x.clamp(0, w as i64 - 1), y.clamp(0, h as i64 - 1))
        } else {
            (x.rem_euclid(w as i64), y.rem_euclid(h as i64))
        };
        heights
            .get(y as usize * w + x as usize)
            .copied()
            .unwrap_or(0.0)
    };
    (0..w * h)
        .map(|k| {
            let (x, y) = ((k % w) as i64, (k / w) as i64);
            let dx = 0.5 * (at(x + 1, y) - at(x - 1, y));
            let dy = 0.5 * (at(x, y + 1) - at(x, y - 1));
            let n = Vec3::new(-bm * dx, bm * dy, 1.0).normalize_or(Vec3::Z);
            [
                byte(0.5 * n.x + 0.5),
                byte(0.5 * n.y + 0.5),
                byte(0.5 * n.z + 0.5),
                255,
            ]
        })
        .collect()
}

/// Whether every texel of level 0 is grey (R = G = B).
fn is_grey(t: &Texture) -> bool {
    t.levels[0]
        .texels
        .iter()
        .all(|p| p[0] == p[1] && p[1] == p[2])
}

/// The largest channel of a colour.
fn max3(c: Vec3) -> f32 {
    c.max_element()
}

/// `material` (of the MTL file `files.mtl`) as glTF's model with its textures (module docs).
pub fn to_pbr(
    m: &MtlMaterial,
    files: &mut MapFiles,
    report: &mut LoadReport,
) -> Result<(Material, MaterialTextures), SceneError> {
    let err = |message: String| SceneError::Material {
        path: files.mtl.to_path_buf(),
        mesh: format!("newmtl on line {}", m.line),
        material: m.name.clone(),
        message,
    };
    let v = |k: &str| m.values.get(k).copied();
    for (k, lo, hi) in [
        ("Kd", 0.0, 1.0),
        ("Ks", 0.0, 1.0),
        ("Ps", 0.0, 1.0),
        ("d", 0.0, 1.0),
        ("Tr", 0.0, 1.0),
        ("Pr", 0.0, 1.0),
        ("Pm", 0.0, 1.0),
        ("Ns", 0.0, f32::MAX),
        ("Ke", 0.0, f32::MAX),
    ] {
        if let Some(x) = v(k) {
            if x.min_element() < lo || x.max_element() > hi {
                let range = if hi == f32::MAX {
                    "[0, ∞)".to_string()
                } else {
                    format!("[{lo}, {hi}]")
                };
                return Err(err(format!("`{k}` {x} must lie in {range}")));
            }
        }
    }
    let map = |k: &str| m.maps.get(k);
    let kd = v("Kd");
    let ks = v("Ks").unwrap_or(Vec3::ZERO);
    let mut p = Pbr {
        base_color: kd.unwrap_or(if map("map_Kd").is_some() {
            Vec3::ONE
        } else {
            Vec3::splat(0.8)
        }),
        metallic: 0.0,
        roughness: 1.0,
        ..Pbr::default()
    };
    let mut t = MaterialTextures::default();

    // Metallic: Pm, else the metal rule.
    let metal_from_ks = v("Pm").is_none() && kd.is_some_and(|c| max3(c) <= 0.04) && max3(ks) > 0.04;
    if let Some(pm) = v("Pm") {
        p.metallic = pm.x;
    } else if metal_from_ks {
        p.metallic = 1.0;
        p.base_color = ks;
    }
    if let Some(spec) = map("map_Ks") {
        if metal_from_ks && map("map_Kd").is_none() {
            let tex = files.image(m, "map_Ks", spec, ColorSpace::Srgb)?;
            t.base_color = Some(reference(tex, spec));
        } else {
            report.unsupported(
                "MTL map_Ks on a dielectric",
                1,
                &format!(
                    "{}: material '{}': ignored (a dielectric's F0 is fixed at 0.04)",
                    files.mtl.display(),
                    m.name
                ),
            );
        }
    }

    // Roughness: Pr, else Ns.
    let ns_to_r = |ns: f32| (2.0 / (ns + 2.0)).powf(0.25);
    let mut rough_map: Option<(Vec<f32>, usize, usize, &MapSpec)> = None;
    if let Some(pr) = v("Pr") {
        p.roughness = pr.x;
    } else if let Some(ns) = v("Ns") {
        p.roughness = ns_to_r(ns.x);
    }
    if let Some(spec) = map("map_Pr") {
        let tex = files.image(m, "map_Pr", spec, ColorSpace::Linear)?;
        let (w, h) = tex.size();
        rough_map = Some((scalar_channel(&tex, spec.channel, 'l'), w, h, spec));
        if v("Pr").is_none() {
            p.roughness = 1.0;
        }
    } else if let (Some(spec), None) = (map("map_Ns"), v("Pr")) {
        let tex = files.image(m, "map_Ns", spec, ColorSpace::Linear)?;
        let (w, h) = tex.size();
        let ns = v("Ns").map_or(1000.0, |x| x.x);
        let baked = scalar_channel(&tex, spec.channel, 'l')
            .into_iter()
            .map(|x| ns_to_r(ns * x))
            .collect();
        rough_map = Some((baked, w, h, spec));
        p.roughness = 1.0;
    }
    let metal_map = match map("map_Pm") {
        Some(spec) => {
            let tex = files.image(m, "map_Pm", spec, ColorSpace::Linear)?;
            let (w, h) = tex.size();
            if v("Pm").is_none() {
                p.metallic = 1.0;
            }
            Some((scalar_channel(&tex, spec.channel, 'l'), w, h, spec))
        }
        None => None,
    };
    if rough_map.is_some() || metal_map.is_some() {
        let size = |x: &Option<(Vec<f32>, usize, usize, &MapSpec)>| {
            x.as_ref().map_or((0, 0), |x| (x.1, x.2))
        };
        let (rw, rh) = size(&rough_map);
        let (mw, mh) = size(&metal_map);
        let (w, h) = if rw * rh >= mw * mh {
            (rw, rh)
        } else {
            (mw, mh)
        };
        let channel = |x: &Option<(Vec<f32>, usize, usize, &MapSpec)>| match x {
            Some((vals, xw, xh, _)) => resample(vals, *xw, *xh, w, h),
            None => vec![1.0; w * h],
        };
        let (g, b) = (channel(&rough_map), channel(&metal_map));
        let texels = g
            .iter()
            .zip(&b)
            .map(|(&g, &b)| [0, byte(g), byte(b), 255])
            .collect();
        let spec = rough_map
            .as_ref()
            .or(metal_map.as_ref())
            .map(|x| x.3)
            .cloned();
        if let (Some(a), Some(bm)) = (&rough_map, &metal_map) {
            if (a.3.offset, a.3.scale, a.3.clamp) != (bm.3.offset, bm.3.scale, bm.3.clamp) {
                report.unsupported(
                    "MTL roughness and metallic maps with different options",
                    1,
                    &format!(
                        "{}: material '{}': the roughness map's used for both",
                        files.mtl.display(),
                        m.name
                    ),
                );
            }
        }
        let name = format!(
            "metallic-roughness of material '{}' in {}",
            m.name,
            files.mtl.display()
        );
        let tex = Texture::new(name, w, h, texels, ColorSpace::Linear).map_err(err)?;
        if let Some(spec) = spec {
            t.metallic_roughness = Some(reference(Arc::new(tex), &spec));
        }
    }

    // Base colour and alpha.
    let alpha = v("d")
        .map(|d| d.x)
        .or(v("Tr").map(|t| 1.0 - t.x))
        .unwrap_or(1.0);
    if let Some(spec) = map("map_Kd") {
        let tex = files.image(m, "map_Kd", spec, ColorSpace::Srgb)?;
        t.base_color = Some(reference(tex, spec));
    }
    if let Some(spec) = map("map_d") {
        let mask = files.image(m, "map_d", spec, ColorSpace::Linear)?;
        let (mw, mh) = mask.size();
        let a = scalar_channel(&mask, spec.channel, 'a');
        let (base, bspec) = match &t.base_color {
            Some(r) => (r.texture.clone(), None),
            None => (mask.clone(), Some(spec)),
        };
        let (w, h) = base.size();
        let a = resample(&a, mw, mh, w, h);
        let texels = base.levels[0]
            .texels
            .iter()
            .zip(&a)
            .map(|(px, &a)| {
                if bspec.is_some() {
                    [255, 255, 255, byte(a)]
                } else {
                    [px[0], px[1], px[2], byte(a)]
                }
            })
            .collect();
        let name = format!(
            "base colour and map_d of material '{}' in {}",
            m.name,
            files.mtl.display()
        );
        let tex = Arc::new(Texture::new(name, w, h, texels, ColorSpace::Srgb).map_err(err)?);
        t.base_color = Some(match (t.base_color.take(), bspec) {
            (Some(r), _) => TextureRef { texture: tex, ..r },
            (None, Some(spec)) => reference(tex, spec),
            (None, None) => TextureRef::new(tex),
        });
        p.alpha = alpha;
        p.alpha_mode = AlphaMode::Mask { cutoff: 0.5 };
        report.unsupported(
            "MTL map_d (dissolve texture)",
            1,
            &format!(
                "{}: material '{}': drawn as a cut-out at alpha 0.5 (blending is not drawn)",
                files.mtl.display(),
                m.name
            ),
        );
    } else if alpha < 1.0 {
        report.unsupported(
            "MTL uniform dissolve d < 1",
            1,
            &format!(
                "{}: material '{}': drawn opaque (blending is not drawn)",
                files.mtl.display(),
                m.name
            ),
        );
    }

    // Normal texture: norm, else bump / map_Bump.
    let bump = map("norm")
        .map(|s| ("norm", s))
        .or(map("map_Bump").map(|s| ("map_Bump", s)))
        .or(map("bump").map(|s| ("bump", s)));
    if let Some((key, spec)) = bump {
        let tex = files.image(m, key, spec, ColorSpace::Linear)?;
        if key != "norm" && is_grey(&tex) {
            let (w, h) = tex.size();
            let heights = scalar_channel(&tex, spec.channel, 'l');
            let texels = height_to_normal(&heights, w, h, spec.bm, spec.clamp);
            let name = format!("{} ({key} height map as normals)", tex.name);
            let n = Texture::new(name, w, h, texels, ColorSpace::Linear).map_err(err)?;
            t.normal = Some(reference(Arc::new(n), spec));
        } else {
            p.normal_scale = spec.bm;
            t.normal = Some(reference(tex, spec));
        }
    }

    // Emission and sheen.
    if let Some(ke) = v("Ke") {
        p.emissive = ke;
    }
    if let Some(spec) = map("map_Ke") {
        if v("Ke").is_none() {
            p.emissive = Vec3::ONE;
        }
        let tex = files.image(m, "map_Ke", spec, ColorSpace::Srgb)?;
        t.emissive = Some(reference(tex, spec));
    }
    if let Some(ps) = v("Ps") {
        p.sheen_color = ps;
        p.sheen_roughness = p.roughness;
    }
    if let Some(spec) = map("map_Ps") {
        if v("Ps").is_none() {
            p.sheen_color = Vec3::ONE;
            p.sheen_roughness = p.roughness;
        }
        let tex = files.image(m, "map_Ps", spec, ColorSpace::Srgb)?;
        t.sheen_color = Some(reference(tex, spec));
    }
    let material = Material::Pbr(p);
    material.validate().map_err(err)?;
    Ok((material, t))
}
