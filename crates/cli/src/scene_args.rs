//! The scene flags shared by `pemlight render` and `pemlight reference`, so that both draw
//! exactly the same scene from the same command line.
//!
//! Every flag is optional and, when given, wins over the scene file (`--scene`); without a
//! scene file the flags alone describe the scene (`--mesh`, or the built-in animated knot
//! without it). The meaning of each value, its range and its default are those of
//! `pemlight_core::scene::file` (the scene-file schema) and
//! `pemlight_core::scene::settings::RenderSettings`. A value that does not parse is
//! refused by clap with a message naming the flag; a value out of range is refused by
//! [`SceneArgs::resolve`], also naming the flag.

use anyhow::Context;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::pem::FilterKind;
use pemlight_core::scene::file::{parse_rgb_or_scalar, parse_size, CameraOverride};
use pemlight_core::scene::settings::{parse_name, RenderMode, ShadowFormat, ShadowMode};
use pemlight_core::scene::{
    resolve_scene, EnvSource, ModelKind, Overrides, RenderSettings, Scene, ShadowRole,
};
use pemlight_core::tonemap::ToneMapper;
use std::path::PathBuf;

/// `--env`: `default` or a path.
fn parse_env(s: &str) -> Result<EnvSource, String> {
    if s.is_empty() {
        return Err("expected a file, a folder of faces, or `default`".into());
    }
    Ok(if s == "default" {
        EnvSource::Default
    } else {
        EnvSource::File(PathBuf::from(s))
    })
}

fn parse_split(s: &str) -> Result<SplitMode, String> {
    parse_name(s)
}

fn parse_filter(s: &str) -> Result<FilterKind, String> {
    s.parse::<FilterKind>().map_err(|e| e.to_string())
}

fn parse_shadow_mode(s: &str) -> Result<ShadowMode, String> {
    parse_name(s)
}

fn parse_shadow_format(s: &str) -> Result<ShadowFormat, String> {
    parse_name(s)
}

fn parse_render_mode(s: &str) -> Result<RenderMode, String> {
    parse_name(s)
}

fn parse_tonemap(s: &str) -> Result<ToneMapper, String> {
    parse_name(s)
}

fn parse_model(s: &str) -> Result<ModelKind, String> {
    s.parse()
}

fn parse_camera(s: &str) -> Result<CameraOverride, String> {
    s.parse()
}

/// The scene flags (module docs).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SceneArgs {
    /// Scene file (TOML); the flags below override it.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Mesh file (.obj, .ply, .gltf, .glb), replacing the scene file's meshes; or a mesh
    /// sequence: a folder of .obj or .ply frames, or a pattern such as
    /// `frames/shirt_%04d.obj` (every frame with the same topology).
    #[arg(long, value_name = "FILE|DIR|PATTERN")]
    pub mesh: Option<PathBuf>,
    /// Environment: an equirectangular .hdr/.exr, a folder of six faces, or `default`.
    /// Default: `default` (the built-in procedural environment).
    #[arg(long, value_name = "FILE|default", value_parser = parse_env)]
    pub env: Option<EnvSource>,
    /// Rotation of the environment about +Y, degrees. Default: 0.
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub env_rotate: Option<f32>,
    /// Scale of the environment's radiance (> 0). Default: 1.
    #[arg(long, value_name = "X")]
    pub env_scale: Option<f32>,
    /// Replace NaN, infinite and negative environment texels by 0 instead of failing.
    #[arg(long)]
    pub sanitize: bool,
    /// Cube-map face size (a power of two). Default: 256.
    #[arg(long, value_name = "S")]
    pub face: Option<usize>,
    /// Diffuse albedo of the meshes (not the ground), `R,G,B` or a grey `X`, in [0, 1].
    /// Default: 0.5 (the scene file's materials when it has them).
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub kd: Option<glam::Vec3>,
    /// Glossy weight of the meshes (not the ground), `R,G,B` or a grey `X`, in [0, 1].
    /// Default: 0, or 0.25 when `--gloss` is given without it.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub ks: Option<glam::Vec3>,
    /// Glossiness g in [0, 1] of the meshes (not the ground); 1 is a mirror. Default: 0.
    #[arg(long, value_name = "G")]
    pub gloss: Option<f32>,
    /// Shading model of the meshes (not the ground): `phong` (the paper's diffuse + Phong
    /// lobe, with `--kd/--ks/--gloss`; a glTF material is converted to it) or `gltf` (glTF's
    /// metallic-roughness with sheen, with `--base-color`, `--metallic`, ...). A flag of the
    /// other model is an error. Default: each mesh's own (glTF files and OBJ files with a
    /// material library: gltf; others: phong), or the scene file's `model`.
    #[arg(long, value_name = "phong|gltf", value_parser = parse_model)]
    pub model: Option<ModelKind>,
    /// Base colour of the meshes (gltf model), `R,G,B` or a grey `X`, linear in [0, 1].
    /// Default: the file's (it multiplies the base-colour texture).
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub base_color: Option<glam::Vec3>,
    /// Metallic factor in [0, 1] of the meshes (gltf model). Default: the file's.
    #[arg(long, value_name = "M")]
    pub metallic: Option<f32>,
    /// Perceptual roughness in [0, 1] of the meshes (gltf model; α = r²). Default: the
    /// file's.
    #[arg(long, value_name = "R")]
    pub roughness: Option<f32>,
    /// Sheen colour of the meshes (gltf model), `R,G,B` or `X` in [0, 1]; 0 turns the sheen
    /// off. Default: the file's.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub sheen_color: Option<glam::Vec3>,
    /// Sheen roughness in [0, 1] of the meshes (gltf model). Default: the file's.
    #[arg(long, value_name = "R")]
    pub sheen_roughness: Option<f32>,
    /// Emission of the meshes (gltf model), `R,G,B` or `X` in [0, 1] (linear radiance).
    /// Default: the file's.
    #[arg(long, value_name = "R,G,B|X", value_parser = parse_rgb_or_scalar)]
    pub emissive: Option<glam::Vec3>,
    /// Number of lights / PEMs (regions). Default: 64.
    #[arg(long, value_name = "N")]
    pub lights: Option<usize>,
    /// Median-cut scheme: `global` (any N), `bounded` (global, with large regions split
    /// too), `horizon` (global, no region crossing the horizon; N ≥ 10) or `paper`
    /// (N = 6·2^k, per face). Default: global.
    #[arg(long, value_name = "global|bounded|horizon|paper", value_parser = parse_split)]
    pub split: Option<SplitMode>,
    /// PEM filter: none, gauss, gauss:SIGMA, box, cos, sqrtcos, fitted. Default: sqrtcos.
    #[arg(long, value_name = "NAME", value_parser = parse_filter)]
    pub filter: Option<FilterKind>,
    /// Image size. Default: 960x540.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Camera `ox,oy,oz:tx,ty,tz` or `ox,oy,oz:tx,ty,tz:ux,uy,uz` (origin, target, up).
    /// Default: framed automatically on the meshes.
    #[arg(long, value_name = "O:T[:U]", value_parser = parse_camera, allow_hyphen_values = true)]
    pub camera: Option<CameraOverride>,
    /// Vertical field of view, degrees. Default: 40.
    #[arg(long, value_name = "DEG")]
    pub fov: Option<f32>,
    /// Add the ground plane (the default).
    #[arg(long, overrides_with = "no_ground")]
    pub ground: bool,
    /// No ground plane.
    #[arg(long, overrides_with = "ground")]
    pub no_ground: bool,
    /// Shadow role of every mesh but the ground: `both` (casts and receives), `caster`
    /// (casts, is lit as if unshadowed) or `receiver` (receives, casts none). Default: both,
    /// or the scene file's `shadows` key.
    #[arg(long, value_name = "both|caster|receiver")]
    pub shadow_role: Option<ShadowRole>,
    /// Shadow role of the ground (as `--shadow-role`). Default: both (a flat ground casts
    /// only onto what lies below it, so it costs the shadow maps nothing).
    #[arg(long, value_name = "both|caster|receiver")]
    pub ground_shadow_role: Option<ShadowRole>,
    /// Lighting and visibility: `regions` (the default: exact per-region lighting, see the
    /// README), `paper` (the paper's PEM pipeline; also `pem`), `none` (unshadowed PEMs),
    /// `ao` (PEMs times ambient occlusion), `lights` (N directional lights). Default: regions.
    #[arg(long, value_name = "MODE", value_parser = parse_shadow_mode)]
    pub shadows: Option<ShadowMode>,
    /// Ignore visibility: every region fully visible (the unshadowed image of the same
    /// mode; with `reference`, the exact unshadowed image of the shading model).
    #[arg(long)]
    pub no_visibility: bool,
    /// Shadow-map size, texels per side. Default: 512.
    #[arg(long, value_name = "N")]
    pub shadow_map: Option<u32>,
    /// Shadow-map format: `rg32f` or `rg16f`. Default: rg32f.
    #[arg(long, value_name = "FORMAT", value_parser = parse_shadow_format)]
    pub shadow_format: Option<ShadowFormat>,
    /// Memory budget of all shadow maps (moments and depth), MiB: past it the largest maps
    /// are halved first. Default: 512.
    #[arg(long, value_name = "MIB")]
    pub shadow_budget: Option<u32>,
    /// Blur the shadow maps by each region's solid angle (the default).
    #[arg(long, overrides_with = "no_blur")]
    pub blur: bool,
    /// Hard shadow maps.
    #[arg(long, overrides_with = "blur")]
    pub no_blur: bool,
    /// Factor on the shadow blur kernel (> 0). Default: 1.
    #[arg(long, value_name = "X")]
    pub blur_scale: Option<f32>,
    /// One blur per region's shadow map whatever the blocker's distance (the regions method
    /// otherwise hardens its penumbrae where blockers touch the receiver).
    #[arg(long)]
    pub no_contact_shadows: bool,
    /// VSM light-bleeding reduction in [0, 1). Default: 0.2.
    #[arg(long, value_name = "X")]
    pub bleed: Option<f32>,
    /// Render mode: `single` or `paper-multipass`. Default: single.
    #[arg(long, value_name = "MODE", value_parser = parse_render_mode)]
    pub mode: Option<RenderMode>,
    /// PEMs per pass in `paper-multipass` mode. Default: 12 (the paper's).
    #[arg(long, value_name = "N")]
    pub pems_per_pass: Option<usize>,
    /// Show the environment behind the scene (the default).
    #[arg(long, overrides_with = "no_background")]
    pub background: bool,
    /// Black behind the scene.
    #[arg(long, overrides_with = "background")]
    pub no_background: bool,
    /// Anti-aliasing of the real-time renderer: samples per pixel of multisampling, `1` (one
    /// sample at the pixel centre, no anti-aliasing), `2`, `4` or `8`; a count the device
    /// cannot draw is refused. Default: 4.
    #[arg(long, value_name = "N")]
    pub msaa: Option<u32>,
    /// Exposure in stops. Default: 0.
    #[arg(long, value_name = "EV", allow_negative_numbers = true)]
    pub exposure: Option<f32>,
    /// Tone map: `pbr-neutral`, `aces` or `clamp`. Default: pbr-neutral.
    #[arg(long, value_name = "NAME", value_parser = parse_tonemap)]
    pub tonemap: Option<ToneMapper>,
    /// Time in seconds: the built-in scene, the chosen glTF animation (looping) and mesh
    /// sequences are shown at this time. Default: 0.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub time: Option<f32>,
    /// The glTF animation to play, by name or index (`pemlight render` lists them with
    /// `--frames`). Default: the first of the scene's animations.
    #[arg(long, value_name = "NAME|INDEX")]
    pub animation: Option<String>,
    /// Frames per second of mesh sequences (frame k is shown from k/F seconds on). Default:
    /// the scene file's `fps`, else 24.
    #[arg(long, value_name = "F")]
    pub sequence_fps: Option<f32>,
}

/// `Some(true)` / `Some(false)` for a `--x` / `--no-x` pair, `None` when neither was given.
fn pair(yes: bool, no: bool) -> Option<bool> {
    match (yes, no) {
        (true, _) => Some(true),
        (false, true) => Some(false),
        (false, false) => None,
    }
}

impl SceneArgs {
    /// The flags as scene overrides (every flag that was given).
    pub fn overrides(&self) -> Overrides {
        Overrides {
            mesh: self.mesh.clone(),
            env: self.env.clone(),
            env_rotate_deg: self.env_rotate,
            env_scale: self.env_scale,
            sanitize: self.sanitize.then_some(true),
            face_size: self.face,
            kd: self.kd,
            ks: self.ks,
            gloss: self.gloss,
            model: self.model,
            base_color: self.base_color,
            metallic: self.metallic,
            roughness: self.roughness,
            sheen_color: self.sheen_color,
            sheen_roughness: self.sheen_roughness,
            emissive: self.emissive,
            lights: self.lights,
            split: self.split,
            filter: self.filter,
            size: self.size,
            camera: self.camera,
            fov_y_deg: self.fov,
            ground: pair(self.ground, self.no_ground),
            shadow_role: self.shadow_role,
            ground_shadow_role: self.ground_shadow_role,
            shadows: self.shadows,
            visibility: self.no_visibility.then_some(false),
            shadow_map_size: self.shadow_map,
            shadow_format: self.shadow_format,
            shadow_budget_mib: self.shadow_budget,
            blur: pair(self.blur, self.no_blur),
            blur_scale: self.blur_scale,
            contact: self.no_contact_shadows.then_some(false),
            bleed_reduction: self.bleed,
            mode: self.mode,
            pems_per_pass: self.pems_per_pass,
            background: pair(self.background, self.no_background),
            msaa: self.msaa,
            exposure: self.exposure,
            tonemap: self.tonemap,
            time: self.time,
            animation: self.animation.clone(),
            sequence_fps: self.sequence_fps,
        }
    }

    /// The scene and settings these flags describe: the scene file with the flags applied,
    /// or without one the flags alone (no `--mesh` either: the built-in scene). Loads the
    /// mesh files; the environment is named in `Scene::env`, loaded by the caller with
    /// `pemlight_core::env::load_environment(&scene.env.source, &settings.env_options(&scene))`.
    pub fn resolve(&self) -> anyhow::Result<(Scene, RenderSettings)> {
        let what = match &self.scene {
            Some(p) => format!("cannot load scene {}", p.display()),
            None if self.mesh.is_some() => "cannot build the scene from --mesh".to_string(),
            None => "cannot build the built-in scene".to_string(),
        };
        // Files named here may be referred to by the others from outside their folders.
        let env_file = match &self.env {
            Some(EnvSource::File(p)) => Some(p.as_path()),
            _ => None,
        };
        for p in [self.scene.as_deref(), self.mesh.as_deref(), env_file]
            .into_iter()
            .flatten()
        {
            pemlight_core::input::allow_named(p);
        }
        resolve_scene(self.scene.as_deref(), &self.overrides()).context(what)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every scene flag that takes a value states its default in `--help` (the flags
    /// without one are files or have no default: a scene file, a mesh); a switch says which
    /// of its pair is the default.
    #[test]
    fn every_value_flag_states_its_default() {
        use clap::CommandFactory;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            scene: SceneArgs,
        }
        let cmd = Cli::command();
        let exempt = [
            "scene",
            "mesh",
            "sanitize",
            "no_visibility",
            "no_contact_shadows",
        ];
        let mut checked = 0;
        for arg in cmd.get_arguments() {
            let id = arg.get_id().as_str();
            if exempt.contains(&id) || id.starts_with("no_") {
                continue;
            }
            let help = arg
                .get_long_help()
                .or(arg.get_help())
                .map(|h| h.to_string())
                .unwrap_or_default();
            assert!(
                help.contains("Default: ") || help.contains("(the default)"),
                "--{id}: help does not state the default: {help}"
            );
            checked += 1;
        }
        assert!(checked > 20, "{checked} flags checked");
    }
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        scene: SceneArgs,
    }

    fn parse(args: &[&str]) -> Result<SceneArgs, clap::Error> {
        Cli::try_parse_from(std::iter::once("pemlight").chain(args.iter().copied()))
            .map(|c| c.scene)
    }

    #[test]
    fn no_flags_resolve_to_the_built_in_scene() {
        let (scene, settings) = parse(&[]).unwrap().resolve().unwrap();
        let expected = pemlight_core::scene::default_scene(0.0);
        assert_eq!(scene.meshes, expected.meshes);
        assert_eq!(scene.camera, expected.camera);
        assert_eq!(settings, RenderSettings::default());
    }

    #[test]
    fn flags_become_overrides() {
        let a = parse(&[
            "--kd",
            "0.1,0.2,0.3",
            "--ks",
            "0.5",
            "--no-ground",
            "--size",
            "64x32",
            "--camera",
            "-1,2,-3:0,0,0",
            "--env-rotate",
            "-90",
            "--split",
            "paper",
            "--filter",
            "gauss:2",
            "--shadows",
            "ao",
            "--mode",
            "paper-multipass",
            "--tonemap",
            "aces",
            "--no-blur",
            "--exposure",
            "-1.5",
            "--env",
            "default",
        ])
        .unwrap();
        let o = a.overrides();
        assert_eq!(o.kd, Some(glam::Vec3::new(0.1, 0.2, 0.3)));
        assert_eq!(o.ks, Some(glam::Vec3::splat(0.5)));
        assert_eq!(
            (o.ground, o.blur, o.background),
            (Some(false), Some(false), None)
        );
        assert_eq!(o.size, Some((64, 32)));
        assert_eq!(o.camera.unwrap().origin, glam::Vec3::new(-1.0, 2.0, -3.0));
        assert_eq!(o.env_rotate_deg, Some(-90.0));
        assert_eq!(o.split, Some(SplitMode::Paper));
        assert_eq!(o.filter, Some(FilterKind::Gauss { sigma: 2.0 }));
        assert_eq!(o.shadows, Some(ShadowMode::Ao));
        assert_eq!(o.mode, Some(RenderMode::PaperMultipass));
        assert_eq!(o.tonemap, Some(ToneMapper::Aces));
        assert_eq!(o.exposure, Some(-1.5));
        assert_eq!(o.env, Some(EnvSource::Default));
        assert_eq!(o.sanitize, None, "not given: the scene file decides");
        // The last of a --x / --no-x pair wins.
        let a = parse(&["--no-ground", "--ground"]).unwrap();
        assert_eq!(a.overrides().ground, Some(true));
    }

    #[test]
    fn bad_values_name_the_flag() {
        for (flag, value) in [
            ("--size", "64"),
            ("--kd", "red"),
            ("--camera", "1,2,3"),
            ("--split", "median"),
            ("--filter", "triangle"),
            ("--shadows", "soft"),
            ("--tonemap", "reinhard"),
            ("--lights", "many"),
        ] {
            let e = parse(&[flag, value]).unwrap_err().to_string();
            assert!(e.contains(flag), "{flag} {value}: {e}");
        }
        // Range errors come from resolve and name the flag too.
        let e = parse(&["--gloss", "2"]).unwrap().resolve().unwrap_err();
        assert!(format!("{e:#}").contains("--gloss"), "{e:#}");
        let e = parse(&["--model", "ggx"]).unwrap_err().to_string();
        assert!(e.contains("--model") && e.contains("phong or gltf"), "{e}");
        let e = parse(&["--model", "gltf", "--roughness", "1.5"])
            .unwrap()
            .resolve()
            .unwrap_err();
        assert!(format!("{e:#}").contains("--roughness"), "{e:#}");
        // A flag of the other model names itself and the model to choose.
        let e = parse(&["--metallic", "1"]).unwrap().resolve().unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("--metallic") && msg.contains("--model gltf"),
            "{msg}"
        );
        let e = parse(&["--model", "gltf", "--kd", "0.5"])
            .unwrap()
            .resolve()
            .unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("--kd") && msg.contains("--model phong"),
            "{msg}"
        );
        let e = parse(&["--face", "100"]).unwrap().resolve().unwrap_err();
        assert!(format!("{e:#}").contains("--face"), "{e:#}");
    }

    /// The glTF flags turn the built-in knot into a glTF material with their values.
    #[test]
    fn gltf_flags_set_the_gltf_material() {
        let (scene, _) = parse(&[
            "--model",
            "gltf",
            "--base-color",
            "0.8,0.1,0.1",
            "--metallic",
            "0.25",
            "--roughness",
            "0.4",
            "--sheen-color",
            "0.5",
            "--sheen-roughness",
            "0.3",
            "--emissive",
            "0,0,0.2",
        ])
        .unwrap()
        .resolve()
        .unwrap();
        let p = scene.meshes[0].material.as_pbr().expect("--model gltf");
        assert_eq!(p.base_color, glam::Vec3::new(0.8, 0.1, 0.1));
        assert_eq!((p.metallic, p.roughness), (0.25, 0.4));
        assert_eq!(
            (p.sheen_color, p.sheen_roughness),
            (glam::Vec3::splat(0.5), 0.3)
        );
        assert_eq!(p.emissive, glam::Vec3::new(0.0, 0.0, 0.2));
        // The ground keeps its own material.
        assert!(scene.meshes[1].material.as_phong().is_some());
    }

    #[test]
    fn missing_scene_file_is_named() {
        let e = parse(&["--scene", "/nonexistent/scene.toml"])
            .unwrap()
            .resolve()
            .unwrap_err();
        assert!(
            format!("{e:#}").contains("/nonexistent/scene.toml"),
            "{e:#}"
        );
    }
}
