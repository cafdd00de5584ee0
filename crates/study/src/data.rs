//! The named data of the studies: where the data folder is ([`DATA_ENV`], default
//! [`DEFAULT_DATA_DIR`]), the files the named scenes and environments stand for (the paper's
//! teapot and dragon, the garment, the t-shirt of the fabric, the sunny and studio skies),
//! the loading of a bench scene ([`load_bench_scene`]), which the quality matrix shares for
//! its data meshes, and the textured fabric ([`fabric_scene`]).
//! docs/data.md says what the folder holds and how to get it.

use anyhow::{bail, Context};
use pemlight_core::scene::{load_scene, resolve_scene, Overrides, Scene};
use std::path::{Path, PathBuf};

/// Environment variable naming the data folder (`mesh/teapot.obj`, `mesh/dragon_vrip_res3.ply`).
pub const DATA_ENV: &str = "PEMLIGHT_DATA";
/// The data folder when [`DATA_ENV`] is unset, relative to the working directory
/// (docs/data.md says what it holds and how to get it).
pub const DEFAULT_DATA_DIR: &str = "../shared/data";
/// The teapot of the paper's Fig. 7, inside the data folder.
pub const TEAPOT_MESH: &str = "mesh/teapot.obj";
/// The Stanford dragon of the paper's Fig. 7, inside the data folder.
pub const DRAGON_MESH: &str = "mesh/dragon_vrip_res3.ply";
/// The sunny environment inside the data folder: a meadow under a small sun (~69 % of the
/// energy in 0.1 % of the texels).
pub const SUNNY_ENV: &str = "env/park.hdr";
/// The studio environment inside the data folder: softboxes.
pub const STUDIO_ENV: &str = "env/studio.hdr";
/// The garment inside the data folder (an open shell, units cm).
pub const GARMENT_MESH: &str = "mesh/polo.obj";
/// Scale from the garment's centimetres to the world's metres (docs/design.md "Conventions").
pub const GARMENT_SCALE: f32 = 0.01;
/// The t-shirt inside the data folder (an open shell with texture coordinates, units cm):
/// the mesh of the fabric ([`fabric_scene`]).
pub const TSHIRT_MESH: &str = "mesh/tshirt.obj";

/// The weave of the fabric ([`fabric_scene`]): a tile of the procedural plain weave
/// ([`pemlight_core::scene::test_assets::fabric_weave_normal_map`]) and how often it repeats
/// across the t-shirt's texture coordinates (one unit of which spans about 115 cm of cloth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FabricWeave {
    /// Texels per side of the tile.
    pub side: usize,
    /// Threads each way per tile.
    pub threads: u32,
    /// Slope of the threads' flanks (1: about 45°).
    pub strength: f32,
    /// Repeats of the tile per unit of texture coordinates (`uv_scale`).
    pub uv_scale: f32,
}

impl FabricWeave {
    /// `scenes/fabric_tshirt.toml`'s: the committed `scenes/fabric_weave.png` (128², 8
    /// threads, [`FABRIC_WEAVE`](pemlight_core::scene::test_assets::FABRIC_WEAVE)) 24 times,
    /// threads of about 6 mm: a cotton for close views. At the eval's 160×120 about two
    /// threads fall in a pixel, so the texture is minified some 30 times there.
    pub const ASSET: FabricWeave = FabricWeave {
        side: pemlight_core::scene::test_assets::FABRIC_WEAVE.0,
        threads: pemlight_core::scene::test_assets::FABRIC_WEAVE.1,
        strength: pemlight_core::scene::test_assets::FABRIC_WEAVE.2,
        uv_scale: 24.0,
    };
    /// The eval's: the same weave and slopes on a 32² tile (4 texels a thread) 2.5 times,
    /// threads of about 6 cm, a coarse knit: at the eval's 160×120 a texel covers about
    /// 0.8 pixel, so the texture is magnified and both renderers read its first level (the
    /// reference point-samples level 0 at the pixel centre, docs/design.md "Ground truth";
    /// the GPU filters the level of the pixel's footprint). With the asset's weave they would
    /// not: measured on the t-shirt under studio, unshadowed, regions256 against the
    /// reference at 160×120, relative MSE 0.62 with [`FabricWeave::ASSET`], 0.0027 with this
    /// weave and without a normal map alike (docs/eval/materials/README.md).
    pub const EVAL: FabricWeave = FabricWeave {
        side: 32,
        threads: 8,
        strength: 0.6,
        uv_scale: 2.5,
    };
}

/// Base colour of the fabric, linear: a red cotton (`scenes/fabric_tshirt.toml`).
pub const FABRIC_BASE_COLOR: [f32; 3] = [0.55, 0.08, 0.07];
/// Roughness of the fabric: a matte woven surface (cloth assets use 0.8–1).
pub const FABRIC_ROUGHNESS: f32 = 0.85;
/// Sheen colour of the fabric, linear: a lighter tint of the base colour, near Filament's
/// cloth default √(base colour) = (0.74, 0.28, 0.26).
pub const FABRIC_SHEEN_COLOR: [f32; 3] = [0.6, 0.35, 0.33];
/// Sheen roughness of the fabric: between a velvet's narrow rim at grazing angles (about
/// 0.3) and a soft haze over the whole surface (0.7 and more).
pub const FABRIC_SHEEN_ROUGHNESS: f32 = 0.5;

/// The fabric, `scenes/fabric_tshirt.toml` without its file: the t-shirt `tshirt` (the
/// data's [`TSHIRT_MESH`]) scaled to metres, in glTF's model as the red cotton with sheen of
/// that file, its normal texture the procedural plain weave `weave` (made here, so that no
/// file beside the binary is needed; [`FabricWeave::ASSET`] gives the texels of the committed
/// `scenes/fabric_weave.png` and that file's repeats), tangents generated the MikkTSpace
/// way, on the default ground, framed by the automatic camera at `size`.
pub fn fabric_scene(tshirt: &Path, size: (u32, u32), weave: FabricWeave) -> anyhow::Result<Scene> {
    use pemlight_core::scene::file::{
        build_scene, MaterialDesc, MeshDesc, ScalarOr3, SceneDesc, TransformDesc,
    };
    use pemlight_core::scene::test_assets::fabric_weave_normal_map;
    use pemlight_core::scene::texture::{ColorSpace, TexTransform, Texture, TextureRef};
    use pemlight_core::scene::{tangents, ModelKind};
    let desc = SceneDesc {
        meshes: vec![MeshDesc {
            path: tshirt.to_path_buf(),
            transform: TransformDesc {
                scale: Some(ScalarOr3::Scalar(GARMENT_SCALE)),
                ..TransformDesc::default()
            },
            material: MaterialDesc {
                model: Some(ModelKind::Gltf),
                base_color: Some(ScalarOr3::Triple(FABRIC_BASE_COLOR)),
                metallic: Some(0.0),
                roughness: Some(FABRIC_ROUGHNESS),
                sheen_color: Some(ScalarOr3::Triple(FABRIC_SHEEN_COLOR)),
                sheen_roughness: Some(FABRIC_SHEEN_ROUGHNESS),
                normal_scale: Some(1.0),
                ..MaterialDesc::default()
            },
            shadows: None,
            fps: None,
        }],
        ..SceneDesc::default()
    };
    let overrides = Overrides {
        size: Some(size),
        ..Overrides::default()
    };
    let (mut scene, _) = build_scene(desc, Path::new("."), &overrides)
        .with_context(|| format!("cannot load the fabric ({})", tshirt.display()))?;
    let FabricWeave {
        side,
        threads,
        strength,
        uv_scale,
    } = weave;
    let weave = Texture::new(
        format!("the fabric weave ({side}², {threads} threads, made in memory)"),
        side,
        side,
        fabric_weave_normal_map(side, threads, strength),
        ColorSpace::Linear,
    )
    .map_err(anyhow::Error::msg)?;
    let mesh = scene
        .meshes
        .first_mut()
        .context("the fabric scene has its t-shirt")?;
    if mesh.uvs.is_empty() {
        bail!(
            "{}: the fabric needs texture coordinates, and the mesh has none",
            tshirt.display()
        );
    }
    mesh.textures.normal = Some(TextureRef {
        transform: TexTransform {
            scale: glam::Vec2::splat(uv_scale),
            ..TexTransform::IDENTITY
        },
        ..TextureRef::new(std::sync::Arc::new(weave))
    });
    mesh.tangents = tangents::generate(&mesh.positions, &mesh.normals, &mesh.uvs, &mesh.indices)
        .with_context(|| format!("cannot make the tangents of {}", tshirt.display()))?
        .tangents;
    mesh.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", tshirt.display()))?;
    Ok(scene)
}

/// The data folder: [`DATA_ENV`] when set and not empty, else [`DEFAULT_DATA_DIR`].
pub fn data_dir() -> PathBuf {
    std::env::var_os(DATA_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(DEFAULT_DATA_DIR))
}

/// What a `--scene` value names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneSpec {
    /// One of the paper's scenes in the data folder.
    Data {
        /// `teapot` or `dragon`.
        name: &'static str,
        /// The mesh file.
        path: PathBuf,
    },
    /// A mesh file or a scene file (`.toml`).
    File(PathBuf),
}

/// Resolves a `--scene` value against the data folder `data`.
pub fn scene_spec(value: &str, data: &Path) -> SceneSpec {
    match value {
        "teapot" => SceneSpec::Data {
            name: "teapot",
            path: data.join(TEAPOT_MESH),
        },
        "dragon" => SceneSpec::Data {
            name: "dragon",
            path: data.join(DRAGON_MESH),
        },
        other => SceneSpec::File(PathBuf::from(other)),
    }
}

/// A scene of the bench, loaded.
#[derive(Clone, Debug)]
pub struct BenchScene {
    /// Short name: `teapot`, `dragon`, the file's stem, or `built-in`.
    pub name: String,
    /// The scene itself (camera at the bench's size).
    pub scene: Scene,
    /// What it was loaded from: a path or `built-in`.
    pub source: String,
    /// Why it is not what was asked for (the `--quick` fallback), if it is not.
    pub fallback: Option<String>,
}

/// Loads the scene `spec` framed at `size` (module docs). Under `quick`, a data scene whose
/// file is missing is replaced by the built-in scene, with the reason in
/// [`BenchScene::fallback`].
///
/// Errors name the flag and the file: a missing data file (outside `--quick`, with the
/// variable that moves the data folder), a missing `FILE`, and every loader error.
pub fn load_bench_scene(
    spec: &SceneSpec,
    size: (u32, u32),
    quick: bool,
) -> anyhow::Result<BenchScene> {
    let overrides = Overrides {
        size: Some(size),
        ..Overrides::default()
    };
    let from_mesh = |path: &Path| -> anyhow::Result<Scene> {
        let o = Overrides {
            mesh: Some(path.to_path_buf()),
            ..overrides.clone()
        };
        Ok(resolve_scene(None, &o)
            .with_context(|| format!("cannot load --scene {}", path.display()))?
            .0)
    };
    match spec {
        SceneSpec::Data { name, path } if !path.is_file() => {
            if !quick {
                bail!(
                    "--scene {name}: {} does not exist; set {DATA_ENV} to the data folder \
                     (default {DEFAULT_DATA_DIR}) or pass --quick to fall back to the built-in \
                     scene",
                    path.display()
                );
            }
            let (scene, _) =
                resolve_scene(None, &overrides).context("cannot build the built-in scene")?;
            Ok(BenchScene {
                name: "built-in".into(),
                scene,
                source: "built-in".into(),
                fallback: Some(format!(
                    "--scene {name}: {} does not exist, so --quick uses the built-in scene \
                     (set {DATA_ENV} to the data folder to bench the {name})",
                    path.display()
                )),
            })
        }
        SceneSpec::Data { name, path } => Ok(BenchScene {
            name: name.to_string(),
            scene: from_mesh(path)?,
            source: path.display().to_string(),
            fallback: None,
        }),
        SceneSpec::File(path) => {
            if !path.is_file() {
                bail!(
                    "--scene {}: no such file (the named scenes are teapot and dragon)",
                    path.display()
                );
            }
            let is_toml = path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
            let scene = if is_toml {
                load_scene(path, &overrides)
                    .with_context(|| format!("cannot load --scene {}", path.display()))?
                    .0
            } else {
                from_mesh(path)?
            };
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.display().to_string());
            Ok(BenchScene {
                name,
                scene,
                source: path.display().to_string(),
                fallback: None,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_scenes_resolve_in_the_data_folder() {
        let data = Path::new("/some/data");
        assert_eq!(
            scene_spec("teapot", data),
            SceneSpec::Data {
                name: "teapot",
                path: PathBuf::from("/some/data/mesh/teapot.obj")
            }
        );
        assert_eq!(
            scene_spec("dragon", data),
            SceneSpec::Data {
                name: "dragon",
                path: PathBuf::from("/some/data/mesh/dragon_vrip_res3.ply")
            }
        );
        assert_eq!(
            scene_spec("a/b.ply", data),
            SceneSpec::File("a/b.ply".into())
        );
    }

    /// Without the data, a named scene is an error naming the file and the variable, except
    /// under `--quick`, which falls back to the built-in scene and says so.
    #[test]
    fn missing_data_fails_or_falls_back_under_quick() {
        let dir = tempfile::tempdir().unwrap();
        let spec = scene_spec("teapot", dir.path());
        let e = format!(
            "{:#}",
            load_bench_scene(&spec, (16, 12), false).unwrap_err()
        );
        assert!(e.contains("mesh/teapot.obj") && e.contains(DATA_ENV), "{e}");
        let b = load_bench_scene(&spec, (16, 12), true).unwrap();
        assert_eq!(b.name, "built-in");
        assert!(b.fallback.unwrap().contains("teapot.obj"));
        assert_eq!((b.scene.camera.width, b.scene.camera.height), (16, 12));
        let e = format!(
            "{:#}",
            load_bench_scene(&SceneSpec::File(dir.path().join("no.obj")), (16, 12), true)
                .unwrap_err()
        );
        assert!(e.contains("no.obj"), "{e}");
    }

    /// The fabric is the t-shirt with the weave as its normal texture (the asset's: the
    /// committed PNG, repeated 24 times), tangents for it, the red cotton with sheen, and the
    /// ground last; the eval's weave is the same generator on a smaller tile.
    #[test]
    fn the_fabric_is_the_normal_mapped_tshirt() {
        let Some(data) = pemlight_core::test_data::require(
            "pemlight-study::data::tests::the_fabric_is_the_normal_mapped_tshirt",
            &[TSHIRT_MESH],
        ) else {
            return;
        };
        let eval = fabric_scene(&data.join(TSHIRT_MESH), (32, 24), FabricWeave::EVAL).unwrap();
        let normal = eval.meshes[0].textures.normal.as_ref().unwrap();
        assert_eq!(normal.transform.scale, glam::Vec2::splat(2.5));
        assert_eq!(
            normal.texture.levels[0].texels,
            pemlight_core::scene::test_assets::fabric_weave_normal_map(32, 8, 0.6)
        );
        let scene = fabric_scene(&data.join(TSHIRT_MESH), (32, 24), FabricWeave::ASSET).unwrap();
        assert_eq!(scene.meshes.len(), 2, "the t-shirt and the ground");
        let shirt = &scene.meshes[0];
        let normal = shirt.textures.normal.as_ref().expect("a normal texture");
        assert_eq!(normal.transform.scale, glam::Vec2::splat(24.0));
        let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/fabric_weave.png");
        let png = image::open(&committed).unwrap().to_rgba8();
        let level = &normal.texture.levels[0];
        assert_eq!((level.width as u32, level.height as u32), png.dimensions());
        assert!(
            png.pixels().zip(&level.texels).all(|(a, b)| a.0 == *b),
            "the weave is scenes/fabric_weave.png"
        );
        assert_eq!(shirt.tangents.len(), shirt.positions.len());
        let p = shirt.material.as_pbr().expect("glTF's model");
        assert_eq!(p.base_color, glam::Vec3::from(FABRIC_BASE_COLOR));
        assert_eq!(p.sheen_color, glam::Vec3::from(FABRIC_SHEEN_COLOR));
        assert_eq!(
            (p.roughness, p.sheen_roughness),
            (FABRIC_ROUGHNESS, FABRIC_SHEEN_ROUGHNESS)
        );
        assert_eq!(
            scene.meshes[1].material,
            pemlight_core::scene::procedural::ground_material()
        );
        assert_eq!((scene.camera.width, scene.camera.height), (32, 24));
    }
}
