//! Cube maps in the Vulkan/OpenGL convention, and the direction conventions of `docs/design.md`.
//!
//! Faces are stored in the order +X, −X, +Y, −Y, +Z, −Z. Texel `(x, y)` of a face of size `R`
//! (row `y` counted from the top) has face coordinates
//! `a = 2(x + ½)/R − 1`, `b = 2(y + ½)/R − 1`, and looks along the direction given by
//! [`Face::direction`], exactly as hardware cube sampling does (the `sc`, `tc`, `ma` table of
//! the Vulkan specification, §16.5.4 "Cube Map Face Selection"), so that a texel uploaded
//! from here is found by the GPU at the same direction.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Linear Rec.709 radiance, one `f32` per channel.
pub type Rgb = Vec3;

/// Luminance of linear Rec.709 radiance: `Y = 0.2126 R + 0.7152 G + 0.0722 B`.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// One face of a cube map, in Vulkan/OpenGL layer order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Face {
    #[serde(rename = "+x")]
    PosX = 0,
    #[serde(rename = "-x")]
    NegX = 1,
    #[serde(rename = "+y")]
    PosY = 2,
    #[serde(rename = "-y")]
    NegY = 3,
    #[serde(rename = "+z")]
    PosZ = 4,
    #[serde(rename = "-z")]
    NegZ = 5,
}

impl Face {
    /// All six faces in layer order.
    pub const ALL: [Face; 6] = [
        Face::PosX,
        Face::NegX,
        Face::PosY,
        Face::NegY,
        Face::PosZ,
        Face::NegZ,
    ];

    /// Layer index (0..6).
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }

    /// Face from its layer index; `None` outside 0..6.
    pub fn from_index(i: usize) -> Option<Face> {
        Face::ALL.get(i).copied()
    }

    /// Short file-name style name: `px`, `nx`, `py`, `ny`, `pz`, `nz`.
    pub fn short_name(self) -> &'static str {
        ["px", "nx", "py", "ny", "pz", "nz"][self.index()]
    }

    /// The (unnormalised) direction through face coordinates `(a, b) ∈ [−1, 1]²`, where `a`
    /// grows to the right of the face image and `b` downwards.
    #[inline]
    pub fn direction(self, a: f32, b: f32) -> Vec3 {
        match self {
            Face::PosX => Vec3::new(1.0, -b, -a),
            Face::NegX => Vec3::new(-1.0, -b, a),
            Face::PosY => Vec3::new(a, 1.0, b),
            Face::NegY => Vec3::new(a, -1.0, -b),
            Face::PosZ => Vec3::new(a, -b, 1.0),
            Face::NegZ => Vec3::new(-a, -b, -1.0),
        }
    }

    /// The face hit by direction `d` and the face coordinates `(a, b)` of the hit, the inverse
    /// of [`Face::direction`]. Ties between faces go to X, then Y, then Z, as in hardware.
    #[inline]
    pub fn from_direction(d: Vec3) -> (Face, f32, f32) {
        let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
        if ax >= ay && ax >= az {
            if d.x >= 0.0 {
                (Face::PosX, -d.z / ax, -d.y / ax)
            } else {
                (Face::NegX, d.z / ax, -d.y / ax)
            }
        } else if ay >= az {
            if d.y >= 0.0 {
                (Face::PosY, d.x / ay, d.z / ay)
            } else {
                (Face::NegY, d.x / ay, -d.z / ay)
            }
        } else if d.z >= 0.0 {
            (Face::PosZ, d.x / az, -d.y / az)
        } else {
            (Face::NegZ, -d.x / az, -d.y / az)
        }
    }
}

/// Face coordinate of the centre of texel `i` on a face of `size` texels.
#[inline]
pub fn texel_centre(i: usize, size: usize) -> f32 {
    2.0 * (i as f32 + 0.5) / size as f32 - 1.0
}

/// Solid angle of the texel at face coordinates `(a, b)` on a face of `size` texels,
/// `(2/R)² / (1 + a² + b²)^{3/2}` (docs/design.md). Summed over a whole cube it approaches 4π
/// to second order in 1/R; use [`texel_solid_angle`] where sums must be exact.
#[inline]
pub fn texel_solid_angle_approx(a: f32, b: f32, size: usize) -> f32 {
    let d = 2.0 / size as f32;
    d * d / (1.0 + a * a + b * b).powf(1.5)
}

/// Exact solid angle of texel `(x, y)` on a face of `size` texels: the area of the spherical
/// rectangle it projects to, from the closed form `A(a, b) = atan2(ab, √(1 + a² + b²))` of
/// the solid angle subtended by the rectangle `[0, a] × [0, b]` at unit distance.
/// The six faces sum to 4π up to rounding, which the median-cut invariants rely on.
pub fn texel_solid_angle(x: usize, y: usize, size: usize) -> f64 {
    fn corner(a: f64, b: f64) -> f64 {
        (a * b).atan2((1.0 + a * a + b * b).sqrt())
    }
    let r = size as f64;
    let a0 = 2.0 * x as f64 / r - 1.0;
    let a1 = 2.0 * (x + 1) as f64 / r - 1.0;
    let b0 = 2.0 * y as f64 / r - 1.0;
    let b1 = 2.0 * (y + 1) as f64 / r - 1.0;
    corner(a1, b1) - corner(a0, b1) - corner(a1, b0) + corner(a0, b0)
}

/// The solid angle of every texel of one face, row-major; the same for all six faces.
pub fn face_solid_angles(size: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(size * size);
    for y in 0..size {
        for x in 0..size {
            out.push(texel_solid_angle(x, y, size));
        }
    }
    out
}

/// Equirectangular direction of `docs/design.md` (Mitsuba 3's convention): `u` to the right, `v`
/// down, `φ = 2πu`, `θ = πv`, `d = (sin φ sin θ, cos θ, −cos φ sin θ)`.
#[inline]
pub fn equirect_direction(u: f32, v: f32) -> Vec3 {
    let phi = std::f32::consts::TAU * u;
    let theta = std::f32::consts::PI * v;
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    Vec3::new(sp * st, ct, -cp * st)
}

/// Inverse of [`equirect_direction`] for a unit direction: `(u, v)` with `u ∈ [0, 1)`.
#[inline]
pub fn equirect_uv(d: Vec3) -> (f32, f32) {
    let theta = d.y.clamp(-1.0, 1.0).acos();
    let mut phi = d.x.atan2(-d.z);
    if phi < 0.0 {
        phi += std::f32::consts::TAU;
    }
    let u = phi / std::f32::consts::TAU;
    (if u >= 1.0 { 0.0 } else { u }, theta / std::f32::consts::PI)
}

/// Rotation of the environment about +Y by `degrees` (counter-clockwise seen from above):
/// a map rotated by θ shows at direction `R(θ)·d` what the unrotated map shows at `d`.
pub fn rotate_y(d: Vec3, degrees: f32) -> Vec3 {
    glam::Quat::from_rotation_y(degrees.to_radians()) * d
}

/// An RGB `f32` cube map: six square faces of `size × size` texels, stored face after face,
/// rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct CubeMap {
    /// Texels per face edge.
    pub size: usize,
    /// `6 · size²` texels: index `face · size² + y · size + x`.
    pub data: Vec<Rgb>,
}

impl CubeMap {
    /// A cube map of `size²` texels per face, all set to `value`.
    pub fn filled(size: usize, value: Rgb) -> CubeMap {
        CubeMap {
            size,
            data: vec![value; 6 * size * size],
        }
    }

    /// A cube map whose texels are `f(face, x, y)`.
    pub fn from_fn(size: usize, mut f: impl FnMut(Face, usize, usize) -> Rgb) -> CubeMap {
        let mut data = Vec::with_capacity(6 * size * size);
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    data.push(f(face, x, y));
                }
            }
        }
        CubeMap { size, data }
    }

    /// Index of texel `(x, y)` on `face` in [`CubeMap::data`].
    #[inline]
    pub fn index(&self, face: Face, x: usize, y: usize) -> usize {
        face.index() * self.size * self.size + y * self.size + x
    }

    /// Texel `(x, y)` of `face`.
    #[inline]
    pub fn get(&self, face: Face, x: usize, y: usize) -> Rgb {
        self.data[self.index(face, x, y)]
    }

    /// Mutable texel `(x, y)` of `face`.
    #[inline]
    pub fn get_mut(&mut self, face: Face, x: usize, y: usize) -> &mut Rgb {
        let i = self.index(face, x, y);
        &mut self.data[i]
    }

    /// The texels of one face, row-major.
    pub fn face(&self, face: Face) -> &[Rgb] {
        let n = self.size * self.size;
        &self.data[face.index() * n..(face.index() + 1) * n]
    }

    /// Unit direction through the centre of texel `(x, y)` of `face`.
    #[inline]
    pub fn texel_direction(&self, face: Face, x: usize, y: usize) -> Vec3 {
        face.direction(texel_centre(x, self.size), texel_centre(y, self.size))
            .normalize()
    }

    /// The texel that direction `d` falls in: `(face, x, y)`.
    #[inline]
    pub fn texel_at(&self, d: Vec3) -> (Face, usize, usize) {
        let (face, a, b) = Face::from_direction(d);
        let r = self.size as f32;
        let x = (((a + 1.0) * 0.5 * r) as isize).clamp(0, self.size as isize - 1) as usize;
        let y = (((b + 1.0) * 0.5 * r) as isize).clamp(0, self.size as isize - 1) as usize;
        (face, x, y)
    }

    /// Nearest-texel value in direction `d` (for tests and point queries, never resampling).
    pub fn sample_nearest(&self, d: Vec3) -> Rgb {
        let (f, x, y) = self.texel_at(d);
        self.get(f, x, y)
    }

    /// Bilinear value in direction `d`, interpolating between texel centres of the face hit;
    /// at face borders the outermost texel is held (clamp-to-edge). Vulkan always filters
    /// cube maps seamlessly; `env::sample_cube_seamless` is the twin of the GPU's lookup.
    pub fn sample_bilinear(&self, d: Vec3) -> Rgb {
        let (face, a, b) = Face::from_direction(d);
        let r = self.size as f32;
        let fx = ((a + 1.0) * 0.5 * r - 0.5).clamp(0.0, r - 1.0);
        let fy = ((b + 1.0) * 0.5 * r - 0.5).clamp(0.0, r - 1.0);
        let x0 = fx.floor() as usize;
        let y0 = fy.floor() as usize;
        let x1 = (x0 + 1).min(self.size - 1);
        let y1 = (y0 + 1).min(self.size - 1);
        let tx = fx - x0 as f32;
        let ty = fy - y0 as f32;
        let top = self.get(face, x0, y0).lerp(self.get(face, x1, y0), tx);
        let bottom = self.get(face, x0, y1).lerp(self.get(face, x1, y1), tx);
        top.lerp(bottom, ty)
    }

    /// Σ radiance × solid angle over the whole sphere (exact texel solid angles, f64 sums).
    pub fn total_power(&self) -> [f64; 3] {
        let sa = face_solid_angles(self.size);
        let n = self.size * self.size;
        let mut p = [0.0f64; 3];
        for (i, c) in self.data.iter().enumerate() {
            let w = sa[i % n];
            p[0] += c.x as f64 * w;
            p[1] += c.y as f64 * w;
            p[2] += c.z as f64 * w;
        }
        p
    }

    /// Multiplies every texel by `s`.
    pub fn scale(&mut self, s: f32) {
        for c in &mut self.data {
            *c *= s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn face_direction_round_trips() {
        for face in Face::ALL {
            for &(a, b) in &[(0.0, 0.0), (0.3, -0.7), (-0.9, 0.9), (0.99, 0.2)] {
                let d = face.direction(a, b);
                let (f2, a2, b2) = Face::from_direction(d);
                assert_eq!(f2, face);
                assert!((a2 - a).abs() < 1e-6 && (b2 - b).abs() < 1e-6, "{face:?}");
            }
        }
    }

    /// The Vulkan table: the face centre looks along the face's axis, and the top-left corner
    /// of each face (a = b = −1) is where the specification puts it.
    #[test]
    fn faces_follow_vulkan_orientation() {
        let axes = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
        for (face, axis) in Face::ALL.iter().zip(axes) {
            assert_eq!(face.direction(0.0, 0.0), axis);
        }
        // +X: s = −z, t = −y, so the top-left texel looks at (1, 1, 1).
        assert_eq!(Face::PosX.direction(-1.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
        // +Y: s = +x, t = +z, so the top-left texel looks at (−1, 1, −1).
        assert_eq!(Face::PosY.direction(-1.0, -1.0), Vec3::new(-1.0, 1.0, -1.0));
        // +Z: s = +x, t = −y.
        assert_eq!(Face::PosZ.direction(-1.0, -1.0), Vec3::new(-1.0, 1.0, 1.0));
    }

    #[test]
    fn exact_solid_angles_sum_to_four_pi() {
        for size in [1usize, 2, 7, 64] {
            let total: f64 = face_solid_angles(size).iter().sum::<f64>() * 6.0;
            assert!((total - 4.0 * PI).abs() < 1e-12, "size {size}: {total}");
        }
        // A whole face (size 1) is a sixth of the sphere.
        assert!((texel_solid_angle(0, 0, 1) - 4.0 * PI / 6.0).abs() < 1e-12);
    }

    /// The docs/design.md formula is the first-order approximation of the exact area.
    #[test]
    fn approximate_solid_angle_matches_exact_for_fine_faces() {
        let size = 256;
        for &(x, y) in &[(0usize, 0usize), (128, 128), (10, 200)] {
            let exact = texel_solid_angle(x, y, size);
            let approx =
                texel_solid_angle_approx(texel_centre(x, size), texel_centre(y, size), size) as f64;
            assert!((approx / exact - 1.0).abs() < 1e-4, "{x},{y}");
        }
    }

    #[test]
    fn equirect_convention_matches_design() {
        let close = |a: Vec3, b: Vec3| (a - b).length() < 1e-6;
        assert!(close(equirect_direction(0.0, 0.5), -Vec3::Z));
        assert!(close(equirect_direction(0.25, 0.5), Vec3::X));
        assert!(close(equirect_direction(0.5, 0.5), Vec3::Z));
        assert!(close(equirect_direction(0.75, 0.5), -Vec3::X));
        assert!(close(equirect_direction(0.3, 0.0), Vec3::Y));
        for &(u, v) in &[(0.1f32, 0.2f32), (0.6, 0.7), (0.95, 0.5)] {
            let (u2, v2) = equirect_uv(equirect_direction(u, v));
            assert!((u2 - u).abs() < 1e-5 && (v2 - v).abs() < 1e-5);
        }
    }

    #[test]
    fn texel_at_inverts_texel_direction() {
        let cube = CubeMap::filled(8, Vec3::ZERO);
        for face in Face::ALL {
            for y in 0..8 {
                for x in 0..8 {
                    assert_eq!(
                        cube.texel_at(cube.texel_direction(face, x, y)),
                        (face, x, y)
                    );
                }
            }
        }
    }

    #[test]
    fn rotation_about_y_is_counter_clockwise_from_above() {
        let d = rotate_y(Vec3::Z, 90.0);
        assert!((d - Vec3::X).length() < 1e-6, "{d}");
    }
}
