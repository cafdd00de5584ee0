//! The rows of the quality matrix: **material cases**, each giving every mesh but the ground
//! its material (module docs of [`super`], "Material cases").
//!
//! A case is written `MODEL[:KEY=VALUE,…]` (`--materials`, `--grid-materials`):
//!
//! | model | keys (default) |
//! |---|---|
//! | `phong` | `g` glossiness (0), `kd` diffuse albedo (`--kd`), `ks` glossy weight (`--ks`) |
//! | `gltf` | `r` perceptual roughness (0.5), `m` metallic (0), `c` base colour ([`DIELECTRIC_COLOR`] when `m` < ½, else [`METAL_COLOR`]), `sc` sheen colour (0: no sheen), `sr` sheen roughness (0) |
//! | `sheen` | the `gltf` keys, with the cloth's defaults: `c` [`CLOTH_COLOR`], `r` [`CLOTH_ROUGHNESS`], `m` 0, `sc` [`CLOTH_SHEEN_COLOR`], `sr` [`CLOTH_SHEEN_ROUGHNESS`] |
//!
//! Numbers are decimals; a colour is `R/G/B` (linear) or one grey `X`; every value lies in
//! [0, 1]. So `phong:g=0.9`, `gltf:r=0.25,m=1`, `gltf:r=0.5,c=0.8/0.2/0.1` and
//! `sheen:sr=0.3` are cases. A key may appear once. The case's **label** (its name in the
//! tables, the grid and the files) is its canonical spelling: the model, then the keys given
//! in the order of the table above, each value printed as the shortest decimal
//! (`gltf:m=1,r=0.50` is labelled `gltf:r=0.5,m=1`). A `--gloss` value g is the case
//! `phong:g=G`.
//!
//! **On a mesh** ([`MaterialCase::material_for`]): a `phong` case gives `kd`, `ks`, `g`; a
//! `gltf` or `sheen` case gives the base colour, metallic, roughness and sheen, and keeps the
//! rest of a glTF mesh's own material (alpha and alpha mode, normal scale, occlusion strength,
//! emission; a Phong mesh gets glTF's defaults for them). Either way the mesh keeps every
//! texture it has, and a texture multiplies the case's factor as glTF says (the fabric's
//! normal map bends the normals of every case; a Phong case reads the base-colour texture
//! alone, multiplied onto its `kd`, and ignores the others).

use glam::Vec3;
use pemlight_core::scene::{Material, ModelKind, Pbr, Phong};
use serde::Serialize;

/// Default base colour of a dielectric `gltf` case (`m` < ½), linear: a slate-blue
/// plastic of luminance 0.43, about as bright as the Phong rows' kd + ks = 0.8 look under the
/// PBR Neutral tone map, and unlike the grey ground.
pub const DIELECTRIC_COLOR: [f32; 3] = [0.3, 0.45, 0.6];
/// Default base colour of a metallic `gltf` case (`m` ≥ ½), linear: gold's reflectance at
/// normal incidence, (1.0, 0.766, 0.336) in Hoffman's table of measured F0 (as Filament
/// lists it), scaled by 0.9 so that the brightest channel of a rough reflection stays below
/// the tone map's white.
pub const METAL_COLOR: [f32; 3] = [0.9, 0.69, 0.3];
/// Base colour of the `sheen` case: the fabric's red cotton
/// ([`FABRIC_BASE_COLOR`](crate::data::FABRIC_BASE_COLOR), `scenes/fabric_tshirt.toml`), so
/// that the cloth case on the fabric is that asset.
pub const CLOTH_COLOR: [f32; 3] = crate::data::FABRIC_BASE_COLOR;
/// Roughness of the `sheen` case: the fabric's 0.85, a matte woven surface.
pub const CLOTH_ROUGHNESS: f32 = crate::data::FABRIC_ROUGHNESS;
/// Sheen colour of the `sheen` case: the fabric's, a lighter tint of the base colour.
pub const CLOTH_SHEEN_COLOR: [f32; 3] = crate::data::FABRIC_SHEEN_COLOR;
/// Sheen roughness of the `sheen` case: the fabric's 0.5.
pub const CLOTH_SHEEN_ROUGHNESS: f32 = crate::data::FABRIC_SHEEN_ROUGHNESS;
/// Default roughness of a `gltf` case that gives no `r`.
pub const DEFAULT_ROUGHNESS: f32 = 0.5;

/// A bad `--materials` (or `--grid-materials`) value: the flag, the case as written, and
/// why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CaseError {
    /// The flag the value came from.
    pub flag: &'static str,
    /// The case as written.
    pub case: String,
    /// What is wrong, naming the bad token.
    pub reason: String,
}

impl std::fmt::Display for CaseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}: {}", self.flag, self.case, self.reason)
    }
}

impl std::error::Error for CaseError {}

/// The three models a case can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CaseModel {
    Phong,
    Gltf,
    Sheen,
}

impl CaseModel {
    fn name(self) -> &'static str {
        match self {
            CaseModel::Phong => "phong",
            CaseModel::Gltf => "gltf",
            CaseModel::Sheen => "sheen",
        }
    }

    /// The keys of the model in label order, each with whether it is a colour.
    fn keys(self) -> &'static [(&'static str, bool)] {
        match self {
            CaseModel::Phong => &[("g", false), ("kd", true), ("ks", true)],
            CaseModel::Gltf | CaseModel::Sheen => &[
                ("r", false),
                ("m", false),
                ("c", true),
                ("sc", true),
                ("sr", false),
            ],
        }
    }
}

/// A row of the matrix: a label and the material it gives the meshes (module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MaterialCase {
    /// The canonical spelling (module docs), unique among a run's cases.
    pub label: String,
    /// The material every mesh but the ground gets (before the mesh's own glTF fields and
    /// textures are applied: [`MaterialCase::material_for`]).
    pub material: Material,
}

/// The fields of a case that the reports carry beside each cell (`results.csv`,
/// `results.json`), for reading the matrix per roughness × metallic and for sheen.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CaseFields {
    /// The case's label.
    pub case: String,
    /// `phong` or `gltf`.
    pub model: ModelKind,
    /// Glossiness g (Phong cases).
    #[serde(serialize_with = "opt_decimal")]
    pub gloss: Option<f32>,
    /// Perceptual roughness (glTF cases).
    #[serde(serialize_with = "opt_decimal")]
    pub roughness: Option<f32>,
    /// Metallic (glTF cases).
    #[serde(serialize_with = "opt_decimal")]
    pub metallic: Option<f32>,
    /// Whether the sheen layer is on (a sheen colour other than zero).
    pub sheen: bool,
}

/// A number as the decimal it prints as (`0.9`, not the `f32`'s `0.899999976…`), or null.
pub(crate) fn opt_decimal<S: serde::Serializer>(x: &Option<f32>, s: S) -> Result<S::Ok, S::Error> {
    match x {
        Some(x) => super::decimal(x, s),
        None => s.serialize_none(),
    }
}

/// A colour as the label writes it: one grey, else `R/G/B`.
fn colour_text(c: Vec3) -> String {
    if c.x == c.y && c.y == c.z {
        c.x.to_string()
    } else {
        format!("{}/{}/{}", c.x, c.y, c.z)
    }
}

impl MaterialCase {
    /// The Phong case of glossiness `g` with `kd`, `ks` (a `--gloss` value): labelled
    /// `phong:g=G`.
    pub fn phong(g: f32, kd: Vec3, ks: Vec3) -> MaterialCase {
        MaterialCase {
            label: format!("phong:g={g}"),
            material: Material::phong(kd, ks, g),
        }
    }

    /// Parses a case (module docs); `kd`, `ks` are the defaults of a `phong` case. `flag`
    /// names the flag in the error.
    pub fn parse(
        text: &str,
        kd: Vec3,
        ks: Vec3,
        flag: &'static str,
    ) -> Result<MaterialCase, CaseError> {
        let fail = |reason: String| CaseError {
            flag,
            case: text.to_string(),
            reason,
        };
        let (model_text, rest) = match text.split_once(':') {
            Some((m, r)) => (m, Some(r)),
            None => (text, None),
        };
        let model = match model_text {
            "phong" => CaseModel::Phong,
            "gltf" => CaseModel::Gltf,
            "sheen" => CaseModel::Sheen,
            other => {
                return Err(fail(format!(
                    "unknown model '{other}'; a case is MODEL[:KEY=VALUE,…] with MODEL phong, \
                     gltf or sheen (such as phong:g=0.9, gltf:r=0.5,m=1 or sheen)"
                )))
            }
        };
        let keys = model.keys();
        let mut values: Vec<Option<Vec3>> = vec![None; keys.len()];
        for token in rest.into_iter().flat_map(|r| r.split(',')) {
            let Some((key, value)) = token.split_once('=') else {
                return Err(fail(format!(
                    "'{token}' is not KEY=VALUE (the keys of {} are {})",
                    model.name(),
                    key_list(keys)
                )));
            };
            let Some(k) = keys.iter().position(|(name, _)| *name == key) else {
                return Err(fail(format!(
                    "unknown key '{key}' in '{token}' (the keys of {} are {})",
                    model.name(),
                    key_list(keys)
                )));
            };
            if values[k].is_some() {
                return Err(fail(format!("'{key}' is given twice")));
            }
            let number = |t: &str| -> Result<f32, CaseError> {
                let x: f32 = t
                    .parse()
                    .map_err(|_| fail(format!("'{t}' in '{token}' is not a number")))?;
                if !(0.0..=1.0).contains(&x) {
                    return Err(fail(format!("'{token}': {x} must lie in [0, 1]")));
                }
                // −0 is 0 (so that the label reads 0).
                Ok(x + 0.0)
            };
            let v = if keys[k].1 {
                let parts: Vec<&str> = value.split('/').collect();
                match parts[..] {
                    [x] => Vec3::splat(number(x)?),
                    [r, g, b] => Vec3::new(number(r)?, number(g)?, number(b)?),
                    _ => return Err(fail(format!("'{token}': a colour is R/G/B or one grey X"))),
                }
            } else {
                Vec3::splat(number(value)?)
            };
            values[k] = Some(v);
        }

        let mut label = model.name().to_string();
        for ((name, colour), v) in keys.iter().zip(&values) {
            let Some(v) = v else { continue };
            label.push(if label.contains(':') { ',' } else { ':' });
            let text = if *colour {
                colour_text(*v)
            } else {
                v.x.to_string()
            };
            label.push_str(&format!("{name}={text}"));
        }
        let get = |k: usize| values[k];
        let material = match model {
            CaseModel::Phong => Material::Phong(Phong {
                gloss: get(0).map_or(0.0, |v| v.x),
                kd: get(1).unwrap_or(kd),
                ks: get(2).unwrap_or(ks),
            }),
            CaseModel::Gltf | CaseModel::Sheen => {
                let cloth = model == CaseModel::Sheen;
                let roughness = get(0).map_or(
                    if cloth {
                        CLOTH_ROUGHNESS
                    } else {
                        DEFAULT_ROUGHNESS
                    },
                    |v| v.x,
                );
                let metallic = get(1).map_or(0.0, |v| v.x);
                let base_color = get(2).unwrap_or(Vec3::from(if cloth {
                    CLOTH_COLOR
                } else if metallic < 0.5 {
                    DIELECTRIC_COLOR
                } else {
                    METAL_COLOR
                }));
                let sheen_color = get(3).unwrap_or(if cloth {
                    Vec3::from(CLOTH_SHEEN_COLOR)
                } else {
                    Vec3::ZERO
                });
                let sheen_roughness =
                    get(4).map_or(if cloth { CLOTH_SHEEN_ROUGHNESS } else { 0.0 }, |v| v.x);
                Material::Pbr(Pbr {
                    base_color,
                    metallic,
                    roughness,
                    sheen_color,
                    sheen_roughness,
                    ..Pbr::default()
                })
            }
        };
        Ok(MaterialCase { label, material })
    }

    /// The material mesh `mesh_material` (its own, as loaded) gets in this case (module
    /// docs): the case's, with a glTF mesh's alpha, normal scale, occlusion strength and
    /// emission kept. The mesh's textures are not touched.
    pub fn material_for(&self, mesh_material: &Material) -> Material {
        match (self.material, mesh_material) {
            (Material::Pbr(case), Material::Pbr(own)) => Material::Pbr(Pbr {
                base_color: case.base_color,
                metallic: case.metallic,
                roughness: case.roughness,
                sheen_color: case.sheen_color,
                sheen_roughness: case.sheen_roughness,
                ..*own
            }),
            (m, _) => m,
        }
    }

    /// The fields the reports carry (module docs).
    pub fn fields(&self) -> CaseFields {
        let (gloss, roughness, metallic, sheen) = match &self.material {
            Material::Phong(p) => (Some(p.gloss), None, None, false),
            Material::Pbr(p) => (
                None,
                Some(p.roughness),
                Some(p.metallic),
                p.point().has_sheen(),
            ),
        };
        CaseFields {
            case: self.label.clone(),
            model: self.material.kind(),
            gloss,
            roughness,
            metallic,
            sheen,
        }
    }

    /// The glossiness when this is the case of a `--gloss` value (a Phong case whose label
    /// gives `g` alone), else `None`.
    pub fn plain_gloss(&self) -> Option<f32> {
        match &self.material {
            Material::Phong(p) if self.label == format!("phong:g={}", p.gloss) => Some(p.gloss),
            _ => None,
        }
    }

    /// The file-name part of the case: `gG` for a `--gloss` value (the file names of the
    /// Phong matrix), else the label with `:`, `,` and `/` as `_`, `_` and `-` and `=`
    /// dropped (`gltf:r=0.5,m=1` → `gltf_r0.5_m1`).
    pub fn tag(&self) -> String {
        if let Some(g) = self.plain_gloss() {
            return format!("g{g}");
        }
        self.label
            .chars()
            .filter(|&c| c != '=')
            .map(|c| match c {
                ':' | ',' => '_',
                '/' => '-',
                c => c,
            })
            .collect()
    }
}

fn key_list(keys: &[(&str, bool)]) -> String {
    keys.iter().map(|(k, _)| *k).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const KD: Vec3 = Vec3::splat(0.3);
    const KS: Vec3 = Vec3::splat(0.5);

    fn parse(s: &str) -> Result<MaterialCase, CaseError> {
        MaterialCase::parse(s, KD, KS, "--materials")
    }

    /// Labels are canonical: keys in the documented order, values as the shortest
    /// decimal; the defaults fill what is left out.
    #[test]
    fn cases_parse_to_canonical_labels_and_materials() {
        let c = parse("gltf:m=1,r=0.50").unwrap();
        assert_eq!(c.label, "gltf:r=0.5,m=1");
        assert_eq!(
            c.material,
            Material::Pbr(Pbr::new(Vec3::from(METAL_COLOR), 1.0, 0.5))
        );
        let c = parse("gltf:r=0").unwrap();
        assert_eq!(
            c.material,
            Material::Pbr(Pbr::new(Vec3::from(DIELECTRIC_COLOR), 0.0, 0.0))
        );
        let c = parse("gltf:c=0.8/0.2/0.1,r=0.25").unwrap();
        assert_eq!(c.label, "gltf:r=0.25,c=0.8/0.2/0.1");
        assert_eq!(
            c.material.as_pbr().unwrap().base_color,
            Vec3::new(0.8, 0.2, 0.1)
        );
        assert_eq!(parse("gltf:c=0.4").unwrap().label, "gltf:c=0.4");
        let s = parse("sheen").unwrap();
        assert_eq!(s.label, "sheen");
        let p = s.material.as_pbr().unwrap();
        assert_eq!(p.base_color, Vec3::from(CLOTH_COLOR));
        assert_eq!(p.roughness, CLOTH_ROUGHNESS);
        assert_eq!(p.sheen_color, Vec3::from(CLOTH_SHEEN_COLOR));
        assert_eq!(p.sheen_roughness, CLOTH_SHEEN_ROUGHNESS);
        assert!(s.fields().sheen);
        let s = parse("sheen:sr=0.3").unwrap();
        assert_eq!(s.material.as_pbr().unwrap().sheen_roughness, 0.3);
        assert!(!parse("gltf:r=0.5").unwrap().fields().sheen);
        assert!(parse("gltf:sc=0.5,sr=0.2").unwrap().fields().sheen);

        // Phong: --kd and --ks unless given; the case of a --gloss value is the same.
        let c = parse("phong:g=0.9").unwrap();
        assert_eq!(c, MaterialCase::phong(0.9, KD, KS));
        assert_eq!(c.plain_gloss(), Some(0.9));
        assert_eq!(c.tag(), "g0.9");
        let c = parse("phong:ks=0.2,g=1,kd=0.1/0.2/0.3").unwrap();
        assert_eq!(c.label, "phong:g=1,kd=0.1/0.2/0.3,ks=0.2");
        assert_eq!(
            c.material,
            Material::phong(Vec3::new(0.1, 0.2, 0.3), Vec3::splat(0.2), 1.0)
        );
        assert_eq!(c.plain_gloss(), None);
        assert_eq!(c.tag(), "phong_g1_kd0.1-0.2-0.3_ks0.2");
        assert_eq!(parse("gltf:r=0.5,m=1").unwrap().tag(), "gltf_r0.5_m1");

        let f = parse("gltf:r=0.25,m=1").unwrap().fields();
        assert_eq!(
            (f.model, f.gloss, f.roughness, f.metallic, f.sheen),
            (ModelKind::Gltf, None, Some(0.25), Some(1.0), false)
        );
        let json = serde_json::to_value(&f).unwrap();
        assert_eq!(json["roughness"], serde_json::json!(0.25));
        assert_eq!(json["gloss"], serde_json::Value::Null);
        assert_eq!(json["model"], serde_json::json!("gltf"));
    }

    /// Every mistake names the flag, the case and the bad token.
    #[test]
    fn bad_cases_name_the_flag_and_the_token() {
        for (bad, token) in [
            ("pbr:r=0.5", "'pbr'"),
            ("gltf:r", "'r'"),
            ("gltf:q=1", "'q'"),
            ("gltf:g=0.5", "'g'"),
            ("phong:r=0.5", "'r'"),
            ("gltf:r=x", "'x'"),
            ("gltf:r=1.5", "1.5"),
            ("gltf:r=0.1,r=0.2", "'r'"),
            ("gltf:c=0.1/0.2", "'c=0.1/0.2'"),
            ("gltf:c=0.1/2/0.3", "2"),
            ("gltf:r=NaN", "NaN"),
            ("", "''"),
            ("gltf:", "''"),
        ] {
            let e = MaterialCase::parse(bad, KD, KS, "--grid-materials").unwrap_err();
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("--grid-materials {bad}: ")) && text.contains(token),
                "{bad}: {text}"
            );
        }
        // −0 is the number 0.
        assert_eq!(parse("gltf:m=-0").unwrap().label, "gltf:m=0");
    }

    /// A glTF case keeps a glTF mesh's own alpha, normal scale, occlusion and emission; a
    /// Phong case replaces the material whole.
    #[test]
    fn a_case_on_a_mesh_keeps_the_meshs_own_gltf_fields() {
        let own = Material::Pbr(Pbr {
            alpha: 0.7,
            alpha_mode: pemlight_core::scene::AlphaMode::Mask { cutoff: 0.4 },
            normal_scale: 0.5,
            occlusion_strength: 0.25,
            emissive: Vec3::new(1.0, 2.0, 3.0),
            ..Pbr::new(Vec3::ONE, 0.0, 1.0)
        });
        let case = parse("gltf:r=0.1,m=1").unwrap();
        let Material::Pbr(p) = case.material_for(&own) else {
            panic!("a glTF case gives a glTF material")
        };
        assert_eq!((p.roughness, p.metallic), (0.1, 1.0));
        assert_eq!(p.base_color, Vec3::from(METAL_COLOR));
        assert_eq!(
            (p.alpha, p.normal_scale, p.occlusion_strength),
            (0.7, 0.5, 0.25)
        );
        assert_eq!(p.emissive, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(p.alpha_mode, own.alpha_mode());
        let phong_mesh = Material::phong(Vec3::ONE, Vec3::ZERO, 0.0);
        assert_eq!(case.material_for(&phong_mesh), case.material);
        let phong = parse("phong:g=0.5").unwrap();
        assert_eq!(phong.material_for(&own), phong.material);
    }
}
