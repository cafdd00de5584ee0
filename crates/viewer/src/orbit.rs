//! Mouse navigation: orbit about the camera's target, pan in the view plane, zoom towards
//! the target, and framing the scene (the `F` key). Every operation maps one
//! [`Camera`] to another and keeps its field of view and image size, so that a scripted camera
//! is exactly the camera `pemlight render --camera` would use.

use glam::{Quat, Vec3};
use pemlight_core::scene::camera::{auto_view_direction, bounding_sphere, frame_sphere};
use pemlight_core::scene::{Aabb, Camera};

/// Radians of orbit per pixel of mouse motion.
pub const ORBIT_RADIANS_PER_PIXEL: f32 = 0.005;

/// Closest the eye may come to the pole about the up vector, radians: the view never looks
/// straight along up, where the look-at frame is undefined.
pub const POLE_MARGIN: f32 = 0.02;

/// Factor on the distance per step of the mouse wheel.
pub const ZOOM_PER_STEP: f32 = 0.9;

/// `camera` turned about its target: `yaw` radians about its up vector (positive turns the
/// eye to the right, the scene to the left), `pitch` radians upwards, stopping short of the
/// poles by [`POLE_MARGIN`].
pub fn orbit(camera: &Camera, yaw: f32, pitch: f32) -> Camera {
    let up = camera.up.normalize();
    let offset = camera.origin - camera.target;
    let distance = offset.length();
    let dir = offset / distance;
    let dir = Quat::from_axis_angle(up, yaw) * dir;
    // Elevation angle from the up axis, clamped away from both poles.
    let polar = dir.dot(up).clamp(-1.0, 1.0).acos();
    let new_polar = (polar - pitch).clamp(POLE_MARGIN, std::f32::consts::PI - POLE_MARGIN);
    let side = up.cross(dir);
    let dir = if side.length_squared() > 1e-12 {
        Quat::from_axis_angle(side.normalize(), new_polar - polar) * dir
    } else {
        dir
    };
    Camera {
        origin: camera.target + distance * dir,
        ..*camera
    }
}

/// `camera` moved in its view plane by `(dx, dy)` pixels (the scene follows the mouse):
/// one pixel moves the target by the size of a pixel at the target's distance.
pub fn pan(camera: &Camera, dx: f32, dy: f32) -> Camera {
    let (right, up, _) = camera.basis();
    let distance = (camera.origin - camera.target).length();
    let pixel = 2.0 * distance * (0.5 * camera.fov_y_deg.to_radians()).tan() / camera.height as f32;
    let shift = (-dx * right + dy * up) * pixel;
    Camera {
        origin: camera.origin + shift,
        target: camera.target + shift,
        ..*camera
    }
}

/// `camera` moved along its viewing axis: the distance to the target times
/// [`ZOOM_PER_STEP`]^`steps` (positive steps come closer).
pub fn zoom(camera: &Camera, steps: f32) -> Camera {
    let offset = camera.origin - camera.target;
    let factor = ZOOM_PER_STEP.powf(steps);
    let scaled = offset * factor;
    // Keep the eye off the target however far the wheel turns.
    let scaled = if scaled.length() < 1e-4 {
        offset.normalize() * 1e-4
    } else {
        scaled
    };
    Camera {
        origin: camera.target + scaled,
        ..*camera
    }
}

/// The camera that frames `bounds` from `camera`'s current direction (or the automatic
/// view's when the camera looks straight along +Y), with its field of view and size, +Y up:
/// the framing of `pemlight render` without `--camera`.
pub fn frame(camera: &Camera, bounds: Aabb) -> Camera {
    let (centre, radius) = bounding_sphere(bounds);
    let mut towards_eye = (camera.origin - camera.target).normalize_or_zero();
    if towards_eye.cross(Vec3::Y).length_squared() < 1e-6 {
        towards_eye = auto_view_direction();
    }
    frame_sphere(
        centre,
        radius,
        centre,
        towards_eye,
        camera.fov_y_deg,
        camera.width,
        camera.height,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            origin: Vec3::new(0.0, 1.0, 5.0),
            target: Vec3::new(0.0, 1.0, 0.0),
            up: Vec3::Y,
            fov_y_deg: 40.0,
            width: 960,
            height: 540,
        }
    }

    #[test]
    fn orbit_keeps_the_distance_and_the_target() {
        let c = orbit(&cam(), 0.7, 0.3);
        assert!(((c.origin - c.target).length() - 5.0).abs() < 1e-4);
        assert_eq!(c.target, cam().target);
        // A positive yaw moves the eye to its right (+X for an eye on +Z looking at −Z).
        let c = orbit(&cam(), 0.1, 0.0);
        assert!(c.origin.x > 0.0, "{:?}", c.origin);
        // A positive pitch raises the eye.
        let c = orbit(&cam(), 0.0, 0.2);
        assert!(c.origin.y > 1.0, "{:?}", c.origin);
    }

    #[test]
    fn orbit_stops_short_of_the_pole() {
        let c = orbit(&cam(), 0.0, 10.0);
        let dir = (c.origin - c.target).normalize();
        let polar = dir.dot(Vec3::Y).acos();
        assert!((polar - POLE_MARGIN).abs() < 1e-3, "{polar}");
        // The look-at frame stays defined.
        let (r, u, f) = c.basis();
        assert!(r.is_finite() && u.is_finite() && f.is_finite());
    }

    #[test]
    fn pan_moves_eye_and_target_together() {
        let c = pan(&cam(), 10.0, 0.0);
        assert!((c.origin - c.target - (cam().origin - cam().target)).length() < 1e-5);
        // Dragging right moves the scene right: the camera goes left (−X seen from +Z).
        assert!(c.target.x < 0.0);
        // 540 pixels of vertical drag move the target by the full view height at its distance.
        let c = pan(&cam(), 0.0, 540.0);
        let height = 2.0 * 5.0 * (20f32.to_radians()).tan();
        assert!((c.target.y - 1.0 - height).abs() < 1e-4, "{}", c.target.y);
    }

    #[test]
    fn zoom_scales_the_distance() {
        let c = zoom(&cam(), 1.0);
        assert!(((c.origin - c.target).length() - 5.0 * ZOOM_PER_STEP).abs() < 1e-5);
        let c = zoom(&cam(), 1000.0);
        assert!((c.origin - c.target).length() > 0.0);
    }

    #[test]
    fn framing_sees_the_whole_bounds() {
        let bounds = Aabb {
            min: Vec3::new(4.0, 0.0, -1.0),
            max: Vec3::new(6.0, 2.0, 1.0),
        };
        let c = frame(&cam(), bounds);
        assert_eq!(c.target, Vec3::new(5.0, 1.0, 0.0));
        // Every corner projects inside the image.
        let (right, up, forward) = c.basis();
        let t = (0.5 * c.fov_y_deg.to_radians()).tan();
        for i in 0..8 {
            let p = Vec3::new(
                if i & 1 == 0 { 4.0 } else { 6.0 },
                if i & 2 == 0 { 0.0 } else { 2.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            let d = p - c.origin;
            let z = d.dot(forward);
            let (x, y) = (d.dot(right) / z / t, d.dot(up) / z / t);
            assert!(x.abs() < 960.0 / 540.0 && y.abs() < 1.0, "{x} {y}");
        }
    }
}
