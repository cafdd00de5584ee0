//! Scene files written back: the scene file that reproduces a scene as it is shown, for
//! `pemlight view`'s "save scene".
//!
//! A built [`Scene`] has its meshes in world space with their transforms applied, so the
//! geometry is described by the scene file and flags it was built from ([`SceneOrigin`],
//! kept in [`Scene::origin`]): their `[[mesh]]` entries (or `--mesh`) and `[ground]`, with
//! every path made absolute so that the saved file may live anywhere. Everything else is
//! written as resolved values, not as it was asked for: the environment with its rotation
//! and scale, the camera, `[render]` and `[shadows]`, and one `[[part]]` per mesh with its
//! material and shadow role. `pemlight render --scene SAVED` then draws the same meshes
//! with the same materials from the same camera under the same lights.
//!
//! What a scene file cannot hold is not written: the animation's time and choice (`--time`,
//! `--animation`: a saved figure stands at time 0 of its first animation unless the flags
//! say otherwise) and the viewer's display-only state (panel, frame-time target).

use super::file::{
    AutoOr, CameraDesc, EnvDesc, MaterialDesc, MeshDesc, Overrides, PartDesc, RenderDesc,
    ScalarOr3, SceneDesc, ShadowDesc,
};
use super::material::{Material, ModelKind};
use super::settings::RenderSettings;
use super::{Camera, EnvSource, Scene, SceneError};
use std::path::{Path, PathBuf};

/// What a scene was built from: the scene file (none: the flags alone) and the flags.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneOrigin {
    /// The scene file, as given.
    pub file: Option<PathBuf>,
    /// The flags.
    pub overrides: Overrides,
}

/// A scene as the viewer shows it.
pub struct Shown<'a> {
    /// The scene (its meshes in the order of [`Scene::meshes`]).
    pub scene: &'a Scene,
    /// One material per mesh, as drawn.
    pub materials: &'a [Material],
    /// The camera, at the size of the view.
    pub camera: &'a Camera,
    /// The environment.
    pub env: &'a EnvSource,
    /// Its rotation about +Y in all, degrees (the scene's and the view's).
    pub env_rotate_deg: f32,
    /// Its radiance scale.
    pub env_scale: f32,
    /// The settings the view draws with.
    pub settings: &'a RenderSettings,
}

/// `path` as an absolute path (relative paths from the working folder), unchanged if that
/// fails.
fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// The texture paths of `m`, which are relative to `base`, made absolute.
fn absolute_textures(m: &mut MaterialDesc, base: &Path) {
    for t in [
        &mut m.base_color_texture,
        &mut m.metallic_roughness_texture,
        &mut m.normal_texture,
        &mut m.occlusion_texture,
        &mut m.emissive_texture,
        &mut m.sheen_color_texture,
    ]
    .into_iter()
    .flatten()
    {
        *t = absolute(&base.join(&*t));
    }
}

fn triple(v: glam::Vec3) -> Option<ScalarOr3> {
    Some(ScalarOr3::Triple(v.to_array()))
}

/// The material table that sets every factor of `m` (its textures stay the entry's).
pub fn material_desc(m: &Material) -> MaterialDesc {
    match m {
        Material::Phong(p) => MaterialDesc {
            model: Some(ModelKind::Phong),
            kd: triple(p.kd),
            ks: triple(p.ks),
            gloss: Some(p.gloss),
            ..MaterialDesc::default()
        },
        Material::Pbr(p) => {
            // The table's `emissive` is a factor in [0, 1]: a brighter emission is written
            // as its colour and `emissive_strength`.
            let strength = p.emissive.max_element();
            let (emissive, strength) = if strength > 1.0 {
                (p.emissive / strength, Some(strength))
            } else {
                (p.emissive, None)
            };
            MaterialDesc {
                model: Some(ModelKind::Gltf),
                base_color: triple(p.base_color),
                metallic: Some(p.metallic),
                roughness: Some(p.roughness),
                emissive: triple(emissive),
                emissive_strength: strength,
                sheen_color: triple(p.sheen_color),
                sheen_roughness: Some(p.sheen_roughness),
                ..MaterialDesc::default()
            }
        }
    }
}

/// The material flags of `o`, folded into an entry's table (they apply to every mesh but
/// the ground, after the table, as here).
fn fold_material_flags(m: &mut MaterialDesc, o: &Overrides) {
    let rgb = |v: Option<glam::Vec3>| v.map(|v| ScalarOr3::Triple(v.to_array()));
    if o.model.is_some() {
        m.model = o.model;
    }
    let set3 = |slot: &mut Option<ScalarOr3>, v: Option<glam::Vec3>| {
        if let Some(v) = rgb(v) {
            *slot = Some(v);
        }
    };
    set3(&mut m.kd, o.kd);
    set3(&mut m.ks, o.ks);
    set3(&mut m.base_color, o.base_color);
    set3(&mut m.sheen_color, o.sheen_color);
    set3(&mut m.emissive, o.emissive);
    for (slot, v) in [
        (&mut m.gloss, o.gloss),
        (&mut m.metallic, o.metallic),
        (&mut m.roughness, o.roughness),
        (&mut m.sheen_roughness, o.sheen_roughness),
    ] {
        if v.is_some() {
            *slot = v;
        }
    }
    if o.emissive.is_some() {
        m.emissive_strength = None;
    }
}

/// The scene file that reproduces `shown` (module docs). Errors: the origin's scene file
/// cannot be read or parsed, or the scene has no origin (built in code).
pub fn describe(shown: &Shown<'_>) -> Result<SceneDesc, SceneError> {
    let scene = shown.scene;
    let origin = scene.origin.as_ref().ok_or_else(|| SceneError::Invalid {
        what: "save scene".into(),
        message: "this scene was built in code, not from a scene file or flags".into(),
    })?;
    let o = &origin.overrides;
    let (source, base) = match &origin.file {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
                path: path.clone(),
                source,
            })?;
            let base = match path.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            };
            (super::file::parse_scene_toml(&text, path)?, base)
        }
        None => (SceneDesc::default(), PathBuf::from(".")),
    };

    // The geometry, as the origin describes it, with absolute paths.
    let meshes = match &o.mesh {
        Some(p) => vec![MeshDesc {
            path: absolute(p),
            transform: Default::default(),
            material: MaterialDesc::default(),
            shadows: None,
            fps: None,
        }],
        None => source.meshes.clone(),
    };
    let from_file = o.mesh.is_none();
    let meshes = meshes
        .into_iter()
        .map(|mut m| {
            if from_file {
                m.path = absolute(&base.join(&m.path));
                absolute_textures(&mut m.material, &base);
            }
            fold_material_flags(&mut m.material, o);
            if o.sequence_fps.is_some() {
                m.fps = o.sequence_fps;
            }
            m
        })
        .collect();
    let ground = match (source.ground.clone(), o.ground) {
        (Some(mut g), on) => {
            absolute_textures(&mut g.material, &base);
            if on.is_some() {
                g.enabled = on;
            }
            Some(g)
        }
        // The built-in scene's own ground stays the built-in one: only its switch is written.
        (None, Some(on)) => Some(super::file::GroundDesc {
            enabled: Some(on),
            ..Default::default()
        }),
        (None, None) => None,
    };

    let s = shown.settings;
    let (file, constant) = match shown.env {
        EnvSource::Default => (Some("default".to_string()), None),
        EnvSource::File(p) => (Some(absolute(p).display().to_string()), None),
        EnvSource::Constant(c) => (None, triple(*c)),
    };
    let environment = EnvDesc {
        file,
        constant,
        rotate_deg: Some(shown.env_rotate_deg),
        scale: Some(shown.env_scale),
        face_size: Some(scene.face_size),
        sanitize: Some(s.sanitize),
    };
    let c = shown.camera;
    let camera = CameraDesc {
        origin: Some(AutoOr::Value(c.origin.to_array())),
        target: Some(AutoOr::Value(c.target.to_array())),
        up: Some(c.up.to_array()),
        fov_y_deg: Some(c.fov_y_deg),
        width: Some(c.width),
        height: Some(c.height),
    };
    let render = RenderDesc {
        lights: Some(s.lights),
        split: Some(s.split),
        filter: Some(s.filter),
        mode: Some(s.mode),
        pems_per_pass: Some(s.pems_per_pass),
        background: Some(s.background),
        msaa: Some(s.msaa),
        exposure: Some(s.exposure),
        tonemap: Some(s.tonemap),
    };
    let sh = &s.shadows;
    let shadows = ShadowDesc {
        mode: Some(sh.mode),
        visibility: Some(sh.visibility),
        map_size: Some(sh.map_size),
        format: Some(sh.format),
        budget_mib: Some(sh.budget_mib),
        blur: Some(sh.blur),
        blur_scale: Some(sh.blur_scale),
        contact: Some(sh.contact),
        bleed_reduction: Some(sh.bleed_reduction),
    };
    let parts = scene
        .meshes
        .iter()
        .zip(shown.materials)
        .enumerate()
        .map(|(index, (mesh, m))| PartDesc {
            index,
            name: mesh.name.clone(),
            material: material_desc(m),
            shadows: Some(mesh.shadows),
        })
        .collect();
    Ok(SceneDesc {
        environment,
        meshes,
        ground,
        camera,
        render,
        shadows,
        parts,
        source: None,
    })
}

/// `desc` as scene-file text.
pub fn to_toml(desc: &SceneDesc) -> Result<String, SceneError> {
    toml::to_string(desc).map_err(|e| SceneError::Invalid {
        what: "save scene".into(),
        message: format!("cannot write the scene as TOML: {e}"),
    })
}

/// Writes `desc` to `path` (whole or not at all: a temporary file beside it, renamed into
/// place), with a header saying what wrote it.
pub fn save_scene(path: &Path, desc: &SceneDesc) -> Result<(), SceneError> {
    let text = format!(
        "# Saved by pemlight view: `pemlight render --scene {}` draws this view.\n\n{}",
        path.display(),
        to_toml(desc)?
    );
    crate::image_io::write_atomically(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
            .map_err(|e| crate::image_io::ImageWriteError::Io {
                path: path.to_path_buf(),
                source: e,
            })
    })
    .map_err(|e| SceneError::Invalid {
        what: path.display().to_string(),
        message: e.to_string(),
    })
}
