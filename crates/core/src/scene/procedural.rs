//! The built-in scene (no files needed) and the ground plane.
//!
//! The default scene is a glossy trefoil-knot tube standing on a grey ground plane under the
//! built-in environment ([`super::EnvSource::Default`]). The knot shadows itself where its strands
//! cross and casts a shadow on the ground; it is glossy enough (g = 0.9, s = 10) to show
//! the environment's coloured lights as highlights. It deforms over time: a bulge travels
//! along the tube ([`KNOT_WAVE_PERIOD_S`]) and the knot sways about +Y
//! ([`KNOT_SWAY_PERIOD_S`]), with the same vertex count and triangles at every `t`, so a
//! renderer animating it replaces only positions and normals of `meshes[0]`
//! (via [`default_knot`]). The camera is fixed: it frames the sphere that holds the knot at
//! every `t` ([`KNOT_CENTRE`], [`KNOT_BOUND_RADIUS`]).

use super::camera::{auto_view_direction, frame_sphere};
use super::geometry::angle_weighted_normals;
use super::{Aabb, Camera, EnvSpec, Material, Mesh, Scene};
use glam::{Quat, Vec2, Vec3};

/// Segments along the knot's curve.
pub const KNOT_SEGMENTS: usize = 240;
/// Segments around the tube.
pub const KNOT_SIDES: usize = 24;
/// Metres per unit of the trefoil curve `c(u) = (sin u + 2 sin 2u, cos u − 2 cos 2u, −sin 3u)`.
pub const KNOT_SCALE: f32 = 0.25;
/// Mean tube radius in curve units. Strands of the curve come no closer than 1.21 units
/// (measured on a dense sampling), so the radius stays below half of that at its largest.
pub const KNOT_RADIUS: f32 = 0.34;
/// Relative amplitude of the travelling bulge: the radius varies in `KNOT_RADIUS·(1 ± 0.25)`.
pub const KNOT_BULGE: f32 = 0.25;
/// Period of the bulge wave, seconds (three bulges travel once around the knot).
pub const KNOT_WAVE_PERIOD_S: f32 = 6.0;
/// Period of the sway about +Y, seconds.
pub const KNOT_SWAY_PERIOD_S: f32 = 12.0;
/// Amplitude of the sway, degrees.
pub const KNOT_SWAY_DEG: f32 = 20.0;
/// Backward tilt of the knot's plane about +X, degrees, so that light from above falls on
/// the strands and they shadow each other.
pub const KNOT_TILT_DEG: f32 = 30.0;
/// Radius of a sphere around [`KNOT_CENTRE`] that holds the knot at every time: the curve
/// stays within 3 units of its centre and the tube adds at most `1.25·KNOT_RADIUS`, so
/// `0.25·(3 + 0.425) < 0.86` m.
pub const KNOT_BOUND_RADIUS: f32 = 0.86;
/// World position of the knot's centre (metres): one bounding radius above the ground at
/// y = 0, so the knot never touches the ground.
pub const KNOT_CENTRE: Vec3 = Vec3::new(0.0, KNOT_BOUND_RADIUS, 0.0);
/// Ground-plane size factor of the default scene (see [`ground_plane`]).
pub const DEFAULT_GROUND_SIZE: f32 = 2.0;

/// The knot's material: a red lacquer, glossy (g = 0.9, i.e. Phong exponent 10).
pub fn knot_material() -> Material {
    Material::phong(Vec3::new(0.50, 0.09, 0.06), Vec3::splat(0.35), 0.9)
}

/// The ground's material: a matte mid grey.
pub fn ground_material() -> Material {
    Material::phong(Vec3::splat(0.5), Vec3::ZERO, 0.0)
}

/// Trefoil curve and its first two derivatives at `u`.
fn trefoil(u: f32) -> (Vec3, Vec3, Vec3) {
    let (s1, c1) = u.sin_cos();
    let (s2, c2) = (2.0 * u).sin_cos();
    let (s3, c3) = (3.0 * u).sin_cos();
    (
        Vec3::new(s1 + 2.0 * s2, c1 - 2.0 * c2, -s3),
        Vec3::new(c1 + 4.0 * c2, -s1 + 4.0 * s2, -3.0 * c3),
        Vec3::new(-s1 - 8.0 * s2, -c1 + 8.0 * c2, 9.0 * s3),
    )
}

/// The knot at time `t` (seconds): a tube of [`KNOT_SEGMENTS`] × [`KNOT_SIDES`] vertices
/// around the trefoil, built on its Frenet frame (the curve's curvature never vanishes, so
/// the frame is smooth and closes on itself), with angle-weighted normals. Topology and
/// texture coordinates (u along the curve, v around) do not depend on `t`.
pub fn default_knot(t: f32) -> Mesh {
    use std::f32::consts::TAU;
    let (n_u, n_v) = (KNOT_SEGMENTS, KNOT_SIDES);
    let wave = TAU * t / KNOT_WAVE_PERIOD_S;
    let sway = KNOT_SWAY_DEG.to_radians() * (TAU * t / KNOT_SWAY_PERIOD_S).sin();
    let world_from_knot =
        Quat::from_rotation_y(sway) * Quat::from_rotation_x(-KNOT_TILT_DEG.to_radians());
    let mut positions = Vec::with_capacity(n_u * n_v);
    let mut uvs = Vec::with_capacity(n_u * n_v);
    for i in 0..n_u {
        let u = TAU * i as f32 / n_u as f32;
        let (c, d1, d2) = trefoil(u);
        let tangent = d1.normalize();
        let binormal = d1.cross(d2).normalize();
        let normal = binormal.cross(tangent);
        let radius = KNOT_RADIUS * (1.0 + KNOT_BULGE * (3.0 * u - wave).sin());
        for j in 0..n_v {
            let phi = TAU * j as f32 / n_v as f32;
            let p = c + radius * (phi.cos() * normal + phi.sin() * binormal);
            positions.push(KNOT_CENTRE + world_from_knot * (KNOT_SCALE * p));
            uvs.push(Vec2::new(i as f32 / n_u as f32, j as f32 / n_v as f32));
        }
    }
    let index = |i: usize, j: usize| ((i % n_u) * n_v + (j % n_v)) as u32;
    let mut triangles = Vec::with_capacity(2 * n_u * n_v);
    for i in 0..n_u {
        for j in 0..n_v {
            // Corners a = (i, j), b = (i+1, j), c = (i+1, j+1), d = (i, j+1). With the frame
            // (T, N, B) right-handed, ∂p/∂φ × ∂p/∂u points away from the curve, so (a, d, c)
            // and (a, c, b) are counter-clockwise seen from outside.
            let (a, b, c, d) = (
                index(i, j),
                index(i + 1, j),
                index(i + 1, j + 1),
                index(i, j + 1),
            );
            triangles.push([a, d, c]);
            triangles.push([a, c, b]);
        }
    }
    let normals = angle_weighted_normals(&positions, &triangles);
    let mut mesh = Mesh::new(
        "default knot",
        positions,
        normals,
        triangles,
        knot_material(),
    );
    mesh.uvs = uvs;
    mesh
}

/// A square ground plane facing +Y: two counter-clockwise triangles centred under the
/// centre of `bounds`, at height `height` (or `bounds.min.y`, right under the scene, when
/// `None`), with side `size ×` the diagonal of `bounds` (the bounding-sphere diameter;
/// 1 m for empty bounds). Texture coordinates span [0, 1]².
pub fn ground_plane(bounds: Aabb, height: Option<f32>, size: f32, material: Material) -> Mesh {
    let (centre, diagonal, floor) = if bounds.is_empty() {
        (Vec3::ZERO, 1.0, 0.0)
    } else {
        (bounds.centre(), bounds.extent().length(), bounds.min.y)
    };
    let diagonal = if diagonal > 0.0 { diagonal } else { 1.0 };
    let y = height.unwrap_or(floor);
    let h = 0.5 * size * diagonal;
    let positions = vec![
        Vec3::new(centre.x - h, y, centre.z - h),
        Vec3::new(centre.x - h, y, centre.z + h),
        Vec3::new(centre.x + h, y, centre.z + h),
        Vec3::new(centre.x + h, y, centre.z - h),
    ];
    // (p1 − p0) × (p2 − p0) = (0, 0, 2h) × (2h, 0, 2h) = (0, 4h², 0): +Y, so counter-clockwise
    // seen from above.
    let triangles = vec![[0, 1, 2], [0, 2, 3]];
    let mut mesh = Mesh::new("ground", positions, vec![Vec3::Y; 4], triangles, material);
    mesh.uvs = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(0.0, 1.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 0.0),
    ];
    mesh
}

/// Bounds of the sphere that holds the knot at every time.
pub fn knot_bounds() -> Aabb {
    Aabb {
        min: KNOT_CENTRE - Vec3::splat(KNOT_BOUND_RADIUS),
        max: KNOT_CENTRE + Vec3::splat(KNOT_BOUND_RADIUS),
    }
}

/// The default scene's ground: right under [`knot_bounds`] (y = 0), sized by
/// [`DEFAULT_GROUND_SIZE`] over them.
pub fn default_ground() -> Mesh {
    ground_plane(knot_bounds(), None, DEFAULT_GROUND_SIZE, ground_material())
}

/// The default scene's camera for a field of view and image size: the automatic view
/// direction ([`super::camera`]) onto the knot's bounding sphere, the same at every `t`.
pub fn default_camera(fov_y_deg: f32, width: u32, height: u32) -> Camera {
    frame_sphere(
        KNOT_CENTRE,
        KNOT_BOUND_RADIUS,
        KNOT_CENTRE,
        auto_view_direction(),
        fov_y_deg,
        width,
        height,
    )
}

/// The built-in scene at time `t` seconds (module docs): `meshes[0]` is the knot
/// ([`default_knot`]), `meshes[1]` the ground ([`default_ground`]); the environment is
/// [`EnvSpec::default`] (the built-in one); the camera is [`default_camera`] with the
/// default field of view and image size of [`super::camera`].
pub fn default_scene(t: f32) -> Scene {
    use super::camera::{DEFAULT_FOV_Y_DEG, DEFAULT_HEIGHT, DEFAULT_WIDTH};
    Scene::new(
        vec![default_knot(t), default_ground()],
        default_camera(DEFAULT_FOV_Y_DEG, DEFAULT_WIDTH, DEFAULT_HEIGHT),
        EnvSpec::default(),
    )
}
