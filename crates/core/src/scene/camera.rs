//! Automatic framing: a camera that sees the whole bounding sphere of the scene.
//!
//! Default view direction: from the front-right and slightly above — azimuth
//! [`AUTO_AZIMUTH_DEG`] = 30° from +Z towards +X, elevation [`AUTO_ELEVATION_DEG`] = 20°
//! above the horizon, +Y up (docs/design.md: right-handed, +Y up; glTF models face +Z). The eye
//! sits at the distance where the bounding sphere, enlarged by [`AUTO_MARGIN`], touches the
//! narrower of the vertical and horizontal half fields of view.

use super::{Aabb, Camera};
use glam::Vec3;

/// Default vertical field of view, degrees.
pub const DEFAULT_FOV_Y_DEG: f32 = 40.0;
/// Default image width, pixels.
pub const DEFAULT_WIDTH: u32 = 960;
/// Default image height, pixels.
pub const DEFAULT_HEIGHT: u32 = 540;

/// Azimuth of the automatic view, degrees from +Z towards +X.
pub const AUTO_AZIMUTH_DEG: f32 = 30.0;
/// Elevation of the automatic view above the horizon, degrees.
pub const AUTO_ELEVATION_DEG: f32 = 20.0;
/// Factor on the bounding-sphere radius: 10 % of border around the object.
pub const AUTO_MARGIN: f32 = 1.1;
/// Radius used for empty or single-point bounds, metres, so that the camera stays defined.
const MIN_RADIUS: f32 = 1e-3;

/// Unit direction from the target towards the eye of the automatic view.
pub fn auto_view_direction() -> Vec3 {
    let (az, el) = (
        AUTO_AZIMUTH_DEG.to_radians(),
        AUTO_ELEVATION_DEG.to_radians(),
    );
    Vec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
}

/// The bounding sphere (centre, radius) of `bounds`: the box's centre and half diagonal.
/// Empty bounds give the unit sphere at the origin.
pub fn bounding_sphere(bounds: Aabb) -> (Vec3, f32) {
    if bounds.is_empty() || !bounds.min.is_finite() || !bounds.max.is_finite() {
        return (Vec3::ZERO, 1.0);
    }
    (
        bounds.centre(),
        (0.5 * bounds.extent().length()).max(MIN_RADIUS),
    )
}

/// The smaller of the vertical and horizontal half fields of view, radians.
pub fn narrow_half_fov(fov_y_deg: f32, width: u32, height: u32) -> f32 {
    let half_y = 0.5 * fov_y_deg.to_radians();
    let aspect = width as f32 / height as f32;
    let half_x = (half_y.tan() * aspect).atan();
    half_y.min(half_x)
}

/// A camera looking at `target` from direction `towards_eye` (unit, from the target to the
/// eye), far enough that a sphere (`centre`, `radius`) is entirely inside the view with the
/// [`AUTO_MARGIN`] border: since the sphere lies within `radius + |centre − target|` of the
/// target, the eye is at `AUTO_MARGIN·(radius + |centre − target|) / sin(half fov)`.
pub fn frame_sphere(
    centre: Vec3,
    radius: f32,
    target: Vec3,
    towards_eye: Vec3,
    fov_y_deg: f32,
    width: u32,
    height: u32,
) -> Camera {
    let reach = radius.max(MIN_RADIUS) + (centre - target).length();
    let distance = AUTO_MARGIN * reach / narrow_half_fov(fov_y_deg, width, height).sin();
    Camera {
        origin: target + distance * towards_eye,
        target,
        up: Vec3::Y,
        fov_y_deg,
        width,
        height,
    }
}

/// The automatic camera for `bounds` (module docs): looks at the centre of the bounding
/// sphere from [`auto_view_direction`], +Y up, with the given vertical field of view
/// (degrees, in (0, 180)) and image size.
pub fn auto_camera(bounds: Aabb, fov_y_deg: f32, width: u32, height: u32) -> Camera {
    let (centre, radius) = bounding_sphere(bounds);
    frame_sphere(
        centre,
        radius,
        centre,
        auto_view_direction(),
        fov_y_deg,
        width,
        height,
    )
}
