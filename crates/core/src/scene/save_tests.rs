//! Tests of saved scene files ([`super::save`]): a scene built from a scene file and flags,
//! changed as the viewer changes it (materials of both models, camera, environment,
//! lights, shadows), saved and loaded again is the scene that was shown; and `[[part]]`
//! tables that do not fit the scene are refused naming the key.

use super::file::{resolve_scene, Overrides};
use super::material::{Material, Pbr};
use super::save::{describe, save_scene, Shown};
use super::settings::{RenderSettings, ShadowMode};
use super::test_assets::write_textured_gltf;
use super::{Camera, EnvSource, Scene, SceneError};
use crate::median_cut::SplitMode;
use crate::tonemap::ToneMapper;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// A folder with the textured glTF plane, an OBJ triangle and a scene file placing both
/// (the OBJ with a material table and a transform), the scene file's path.
fn scene_folder() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    write_textured_gltf(dir.path()).unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",
    )
    .unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        r#"
[environment]
file = "default"
rotate_deg = 30

[[mesh]]
path = "textured.gltf"

[[mesh]]
path = "tri.obj"
transform = { translate = [2, 0, 0], rotate_deg = [0, 45, 0], scale = 0.5 }
material = { kd = 0.3, ks = 0.1, gloss = 0.8 }

[render]
lights = 8
"#,
    )
    .unwrap();
    (dir, scene)
}

/// What the viewer would show after its user changed things: every material edited, the
/// camera moved and resized, the environment turned and scaled, lights and shadows changed.
struct Edited {
    scene: Scene,
    materials: Vec<Material>,
    camera: Camera,
    env_rotate_deg: f32,
    env_scale: f32,
    settings: RenderSettings,
}

fn edit(scene: Scene, settings: RenderSettings) -> Edited {
    let mut materials: Vec<Material> = scene.meshes.iter().map(|m| m.material).collect();
    assert!(
        matches!(materials[0], Material::Pbr(_)),
        "the glTF plane comes first"
    );
    materials[0] = Material::Pbr(Pbr {
        base_color: Vec3::new(0.2, 0.4, 0.6),
        metallic: 0.7,
        roughness: 0.35,
        sheen_color: Vec3::new(0.1, 0.2, 0.3),
        sheen_roughness: 0.45,
        // Beyond a factor: saved as a colour and a strength.
        emissive: Vec3::new(3.0, 1.5, 0.0),
        ..match materials[0] {
            Material::Pbr(p) => p,
            Material::Phong(_) => unreachable!("checked above"),
        }
    });
    // The OBJ (the paper's model) turned into glTF's, as the viewer's glTF sliders do.
    materials[1] = Material::Pbr(Pbr {
        base_color: Vec3::splat(0.3),
        metallic: 1.0,
        roughness: 0.1,
        ..Pbr::default()
    });
    // The ground keeps the paper's model with other values.
    let last = materials.len() - 1;
    materials[last] = Material::phong(Vec3::new(0.5, 0.6, 0.7), Vec3::splat(0.05), 0.25);
    let mut camera = scene.camera;
    camera.origin = Vec3::new(1.25, 2.5, 4.75);
    camera.target = Vec3::new(0.5, 0.25, 0.0);
    camera.fov_y_deg = 33.0;
    camera.width = 123;
    camera.height = 77;
    let mut settings = settings;
    settings.lights = 24;
    settings.split = SplitMode::Bounded;
    settings.shadows.mode = ShadowMode::Lights;
    settings.shadows.map_size = 256;
    settings.exposure = -1.5;
    settings.tonemap = ToneMapper::Aces;
    settings.background = false;
    Edited {
        env_rotate_deg: scene.env.rotate_deg + 90.0,
        env_scale: 2.5,
        scene,
        materials,
        camera,
        settings,
    }
}

fn save(e: &Edited, env: &EnvSource, path: &Path) -> Result<(), SceneError> {
    let shown = Shown {
        scene: &e.scene,
        materials: &e.materials,
        camera: &e.camera,
        env,
        env_rotate_deg: e.env_rotate_deg,
        env_scale: e.env_scale,
        settings: &e.settings,
    };
    save_scene(path, &describe(&shown)?)
}

#[test]
fn a_saved_scene_loads_as_the_scene_that_was_shown() {
    let (dir, file) = scene_folder();
    let (scene, settings) = resolve_scene(Some(&file), &Overrides::default()).unwrap();
    let env = scene.env.source.clone();
    let e = edit(scene, settings);
    // Saved into another folder, so that every path in it must be absolute to load.
    let out = tempfile::tempdir().unwrap();
    let saved = out.path().join("saved.toml");
    save(&e, &env, &saved).unwrap();
    let (again, s2) = resolve_scene(Some(&saved), &Overrides::default()).unwrap();

    assert_eq!(again.meshes.len(), e.scene.meshes.len());
    for (k, (a, b)) in again.meshes.iter().zip(&e.scene.meshes).enumerate() {
        assert_eq!(a.name, b.name, "mesh {k}");
        // The geometry as the origin placed it (transforms, ground), bit for bit.
        assert_eq!(a.positions, b.positions, "mesh {k} ({})", a.name);
        assert_eq!(a.normals, b.normals, "mesh {k} ({})", a.name);
        assert_eq!(a.shadows, b.shadows, "mesh {k}");
        // The textures of the file, kept under the part's factors.
        assert_eq!(a.textures, b.textures, "mesh {k} ({}) textures", a.name);
        // The materials as shown: written as f32 → TOML (f64) → f32, exact.
        assert_eq!(a.material, e.materials[k], "mesh {k} ({}) material", a.name);
    }
    assert_eq!(again.camera, e.camera);
    assert_eq!(again.env.source, env);
    assert_eq!(again.env.rotate_deg, e.env_rotate_deg);
    assert_eq!(again.env.scale, e.env_scale);
    assert_eq!(again.face_size, e.scene.face_size);
    assert_eq!(s2, e.settings);
    drop(dir);
}

#[test]
fn flags_of_the_origin_are_kept_in_the_saved_scene() {
    // The built-in knot with flags only: a flag's material and the ground switched off.
    let o = Overrides {
        model: Some(super::material::ModelKind::Gltf),
        roughness: Some(0.2),
        ground: Some(false),
        lights: Some(4),
        ..Overrides::default()
    };
    let (scene, settings) = resolve_scene(None, &o).unwrap();
    assert_eq!(scene.meshes.len(), 1, "the knot alone");
    let env = scene.env.source.clone();
    let materials: Vec<Material> = scene.meshes.iter().map(|m| m.material).collect();
    let out = tempfile::tempdir().unwrap();
    let saved = out.path().join("knot.toml");
    let e = Edited {
        env_rotate_deg: scene.env.rotate_deg,
        env_scale: scene.env.scale,
        camera: scene.camera,
        scene,
        materials,
        settings,
    };
    save(&e, &env, &saved).unwrap();
    let (again, s2) = resolve_scene(Some(&saved), &Overrides::default()).unwrap();
    assert_eq!(again.meshes.len(), 1, "still no ground");
    assert_eq!(again.meshes[0].positions, e.scene.meshes[0].positions);
    assert_eq!(again.meshes[0].material, e.materials[0]);
    assert_eq!(s2.lights, 4);
}

/// Writes `parts` after a scene of the OBJ triangle (and the ground) and loads it.
fn load_with_parts(parts: &str) -> Result<Scene, SceneError> {
    let (dir, _) = scene_folder();
    let file = dir.path().join("parts.toml");
    std::fs::write(&file, format!("[[mesh]]\npath = \"tri.obj\"\n\n{parts}")).unwrap();
    resolve_scene(Some(&file), &Overrides::default()).map(|(s, _)| s)
}

#[test]
fn parts_that_do_not_fit_the_scene_are_refused_naming_the_key() {
    let base = load_with_parts("").unwrap();
    let name = base.meshes[0].name.clone();
    let Material::Phong(q) = base.meshes[0].material else {
        panic!("an OBJ without a material library has the paper's model")
    };
    let ok = load_with_parts(&format!(
        "[[part]]\nindex = 0\nname = \"{name}\"\nmaterial = {{ kd = 0.25 }}\nshadows = \"caster\"\n"
    ))
    .unwrap();
    assert_eq!(
        ok.meshes[0].material,
        Material::phong(Vec3::splat(0.25), q.ks, q.gloss)
    );
    assert_eq!(ok.meshes[0].shadows, super::ShadowRole::Caster);
    let head = format!("[[part]]\nindex = 0\nname = \"{name}\"\n");
    for (parts, needles) in [
        (
            format!("[[part]]\nindex = 5\nname = \"{name}\"\n"),
            vec!["part[0].index", "5: the scene has 2 meshes"],
        ),
        (
            "[[part]]\nindex = 0\nname = \"shirt\"\n".to_string(),
            vec!["part[0].name", "\"shirt\"", name.as_str()],
        ),
        (
            format!("{head}material = {{ normal_texture = \"n.png\" }}\n"),
            vec!["part[0].material.normal_texture", "[[mesh]] entry"],
        ),
        (
            format!("{head}material = {{ roughness = 0.5 }}\n"),
            vec!["part[0].material.roughness", "gltf"],
        ),
        (
            format!("{head}colour = 1\n"),
            vec!["unknown field `colour`"],
        ),
    ] {
        let e = load_with_parts(&parts).expect_err(&parts).to_string();
        for n in needles {
            assert!(e.contains(n), "{parts}: {e} (wanted {n})");
        }
    }
}
