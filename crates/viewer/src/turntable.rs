//! Turntables: one revolution of the camera about the subject, or of the environment about
//! the scene, over a number of seconds; the motion of `pemlight render --turntable` and of the
//! viewer's recordings ([`crate::record`]).
//!
//! Frame k of a sequence at `fps` frames per second shows time `k / fps` of the revolution:
//! the angle is `360° · (k / fps) / seconds`, so a turntable of `seconds · fps` frames is one
//! seamless loop (its next frame would be frame 0 again). The camera turns about the vertical
//! axis through the centre of the subject's bounding sphere (the meshes that cast shadows, as
//! the viewer frames them: the ground is no subject), its target with it; the environment
//! turns about +Y as `--env-rotate` does, which the renderer draws by turning the scene and
//! the camera the other way ([`crate::env_frame`]): nothing is rebuilt between frames.

use crate::env_frame::{camera_in_env_frame, env_from_scene, mesh_in_env_frame};
use glam::{Quat, Vec3};
use pemlight_core::scene::camera::bounding_sphere;
use pemlight_core::scene::{Aabb, Camera, MeshUpdate, Scene};
use pemlight_gpu::context::GpuContext;
use pemlight_gpu::render::{RenderError, Renderer};

/// Longest turntable, seconds (the range of `--turntable`): an hour of video.
pub const MAX_TURNTABLE_S: f32 = 3600.0;

/// What turns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TurntableMode {
    /// The camera orbits the subject (the light stays with the scene).
    #[default]
    Camera,
    /// The environment turns about +Y (the camera and the scene stay).
    Environment,
}

impl std::str::FromStr for TurntableMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "camera" => Ok(TurntableMode::Camera),
            "environment" | "env" => Ok(TurntableMode::Environment),
            other => Err(format!(
                "`{other}` is no turntable mode (camera or environment)"
            )),
        }
    }
}

impl std::fmt::Display for TurntableMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TurntableMode::Camera => "camera",
            TurntableMode::Environment => "environment",
        })
    }
}

/// One revolution in `seconds` (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turntable {
    /// What turns.
    pub mode: TurntableMode,
    /// Seconds per revolution (> 0).
    pub seconds: f32,
    /// The point the camera orbits (the subject's centre).
    pub centre: Vec3,
}

/// The subject of a scene: the bounds of the meshes that cast shadows (the ground only
/// receives), or of every mesh when none casts.
pub fn subject_bounds(scene: &Scene) -> Aabb {
    let casting = scene
        .meshes
        .iter()
        .filter(|m| m.shadows.casts())
        .fold(Aabb::EMPTY, |b, m| b.union(m.bounds()));
    if casting.is_empty() {
        scene.bounds()
    } else {
        casting
    }
}

/// `camera` turned by `degrees` about the vertical axis through `centre` (origin and target
/// alike; positive turns the eye counter-clockwise seen from above).
pub fn orbit_about(camera: &Camera, centre: Vec3, degrees: f32) -> Camera {
    let q = Quat::from_rotation_y(degrees.to_radians());
    Camera {
        origin: centre + q * (camera.origin - centre),
        target: centre + q * (camera.target - centre),
        up: q * camera.up,
        ..*camera
    }
}

/// Frames of a turntable of `seconds` at `fps`: one revolution, at least one frame.
pub fn frame_count(seconds: f32, fps: f32) -> usize {
    ((seconds as f64 * fps as f64).round() as usize).max(1)
}

impl Turntable {
    /// A turntable of `scene`'s subject.
    pub fn of(scene: &Scene, mode: TurntableMode, seconds: f32) -> Turntable {
        Turntable {
            mode,
            seconds,
            centre: bounding_sphere(subject_bounds(scene)).0,
        }
    }

    /// The angle of frame `k` at `fps`, degrees.
    pub fn angle(&self, k: usize, fps: f32) -> f32 {
        let turns = (k as f64 / fps as f64) / self.seconds as f64;
        (360.0 * turns.fract()) as f32
    }

    /// The camera of frame `k` (in the scene's frame): `base` orbited in camera mode, `base`
    /// itself in environment mode.
    pub fn camera(&self, base: &Camera, k: usize, fps: f32) -> Camera {
        match self.mode {
            TurntableMode::Camera => orbit_about(base, self.centre, self.angle(k, fps)),
            TurntableMode::Environment => *base,
        }
    }

    /// The extra environment rotation of frame `k`, degrees (0 in camera mode).
    pub fn env_rotation(&self, k: usize, fps: f32) -> f32 {
        match self.mode {
            TurntableMode::Camera => 0.0,
            TurntableMode::Environment => self.angle(k, fps),
        }
    }
}

/// Sets `renderer` up for one frame of a sequence: the meshes posed by `updates` (the
/// scene's motion at the frame's time, [`Scene::pose`]) and every other mesh of `scene`
/// turned into the environment's frame for an extra environment rotation of `env_degrees`,
/// and the camera (`camera`, in the scene's frame) turned likewise. `turn_static` says
/// whether the meshes that do not move must be uploaded (their rotation changed since the
/// last frame).
///
/// Errors: those of [`Renderer::apply_motion`], [`Renderer::update_mesh`] and
/// [`Renderer::set_camera`].
pub fn set_frame(
    ctx: &GpuContext,
    renderer: &mut Renderer,
    scene: &Scene,
    updates: &[MeshUpdate],
    camera: &Camera,
    env_degrees: f32,
    turn_static: bool,
) -> Result<(), RenderError> {
    if turn_static {
        for (i, m) in scene.meshes.iter().enumerate() {
            if !scene.motion.moves_mesh(i) {
                let (p, n) = mesh_in_env_frame(m, env_degrees);
                renderer.update_mesh(i, &p, &n)?;
            }
        }
    }
    renderer.apply_motion(ctx, updates, env_from_scene(env_degrees))?;
    renderer.set_camera(camera_in_env_frame(camera, env_degrees))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            origin: Vec3::new(1.0, 2.0, 5.0),
            target: Vec3::new(1.0, 0.5, 0.0),
            up: Vec3::Y,
            fov_y_deg: 40.0,
            width: 64,
            height: 36,
        }
    }

    #[test]
    fn a_revolution_comes_back_and_keeps_the_distance() {
        let t = Turntable {
            mode: TurntableMode::Camera,
            seconds: 4.0,
            centre: Vec3::new(1.0, 0.5, 0.0),
        };
        let fps = 6.0;
        assert_eq!(frame_count(4.0, fps), 24);
        assert_eq!(t.angle(0, fps), 0.0);
        assert!((t.angle(6, fps) - 90.0).abs() < 1e-4);
        assert!(t.angle(24, fps).abs() < 1e-4, "{}", t.angle(24, fps));
        let quarter = t.camera(&cam(), 6, fps);
        // A quarter turn counter-clockwise from above takes an eye on +Z to +X.
        assert!(
            (quarter.origin - Vec3::new(6.0, 2.0, 0.0)).length() < 1e-4,
            "{quarter:?}"
        );
        assert!((quarter.target - cam().target).length() < 1e-5);
        let d = |c: &Camera| (c.origin - t.centre).length();
        assert!((d(&quarter) - d(&cam())).abs() < 1e-4);
        assert_eq!(t.env_rotation(6, fps), 0.0);
        let e = Turntable {
            mode: TurntableMode::Environment,
            ..t
        };
        assert_eq!(e.camera(&cam(), 6, fps), cam());
        assert!((e.env_rotation(12, fps) - 180.0).abs() < 1e-4);
    }

    #[test]
    fn modes_parse_and_print() {
        for m in [TurntableMode::Camera, TurntableMode::Environment] {
            assert_eq!(m.to_string().parse::<TurntableMode>().unwrap(), m);
        }
        assert!("sideways"
            .parse::<TurntableMode>()
            .unwrap_err()
            .contains("camera"));
        assert_eq!(frame_count(0.01, 24.0), 1);
    }
}
