//! Rotating the environment without rebuilding anything.
//!
//! A map rotated by θ about +Y shows at `R(θ)·d` what the unrotated map shows at `d`
//! ([`pemlight_core::cube::rotate_y`], the meaning of `--env-rotate`). Drawing the scene and
//! its camera under the rotated map is therefore the same picture as drawing the scene and
//! the camera turned by `R(θ)⁻¹` under the map as it is: every direction the shading looks up
//! (normals, reflections, the background's rays, the lights' directions relative to the
//! meshes) is turned by the same rotation. So the viewer keeps the lights, the PEMs, the
//! regions and every prefiltered cube, and instead turns the vertices, the normals and the
//! camera by `R(θ)⁻¹` — the cheapest correct way: a rotation of the vertex arrays on the CPU
//! and one upload per mesh ([`pemlight_gpu::render::Renderer::update_mesh`]), and the light
//! views are refitted every frame anyway. The lights' shadow maps see the turned meshes from
//! the unchanged light directions, which is the same relative geometry.
//!
//! The texel grid of the cube does not turn with the map, so the picture equals
//! `--env-rotate θ` up to the resampling of the map and to a median cut of the turned map
//! (tested in `tests/env_rotation.rs`).

use glam::{Quat, Vec3};
use pemlight_core::scene::{Camera, Mesh};

/// The rotation `R(θ)⁻¹` that takes the user's frame (scene, camera) into the frame of the
/// unrotated environment, for an extra environment rotation of `degrees` about +Y.
pub fn env_from_scene(degrees: f32) -> Quat {
    Quat::from_rotation_y(-degrees.to_radians())
}

/// `camera` in the environment's frame.
pub fn camera_in_env_frame(camera: &Camera, degrees: f32) -> Camera {
    let q = env_from_scene(degrees);
    Camera {
        origin: q * camera.origin,
        target: q * camera.target,
        up: q * camera.up,
        ..*camera
    }
}

/// The positions and normals of `mesh` in the environment's frame.
pub fn mesh_in_env_frame(mesh: &Mesh, degrees: f32) -> (Vec<Vec3>, Vec<Vec3>) {
    let q = env_from_scene(degrees);
    (
        mesh.positions.iter().map(|&p| q * p).collect(),
        mesh.normals.iter().map(|&n| q * n).collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use pemlight_core::cube::rotate_y;

    /// What the rotated map shows along a direction of the scene is what the unrotated map
    /// shows along that direction turned into the environment's frame.
    #[test]
    fn turning_the_scene_back_is_turning_the_map() {
        for deg in [0.0f32, 30.0, -75.0, 180.0, 400.0] {
            let d = Vec3::new(0.3, -0.5, 0.81).normalize();
            // The rotated map at d shows the unrotated map at R(θ)⁻¹ d (rotate_y's meaning).
            let looked_up = env_from_scene(deg) * d;
            assert!((rotate_y(looked_up, deg) - d).length() < 1e-5, "{deg}");
        }
    }

    #[test]
    fn the_camera_turns_rigidly() {
        let c = Camera {
            origin: Vec3::new(1.0, 2.0, 5.0),
            target: Vec3::new(0.5, 0.0, 0.0),
            up: Vec3::Y,
            fov_y_deg: 40.0,
            width: 64,
            height: 32,
        };
        let t = camera_in_env_frame(&c, 50.0);
        assert!(((t.origin - t.target).length() - (c.origin - c.target).length()).abs() < 1e-5);
        // Up stays +Y (a turn about +Y), to rounding.
        assert!((t.up - Vec3::Y).length() < 1e-6, "{}", t.up);
        assert_eq!((t.width, t.height, t.fov_y_deg), (64, 32, 40.0));
        let same = camera_in_env_frame(&c, 0.0);
        assert!((same.origin - c.origin).length() < 1e-6);
    }
}
