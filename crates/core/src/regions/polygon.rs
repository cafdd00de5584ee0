//! Spherical polygons bounded by great circles: a median-cut region is a texel rectangle of
//! one cube face, and every straight line on a face is a great circle of the sphere, so a
//! region (and each of its texels) is such a polygon.
//!
//! * [`vector_solid_angle`]: `∫_P ω dω`, exactly, by Lambert's formula
//!   `½ Σ_edges θ_e û_e` (θ_e the arc length of edge e, û_e the unit normal of its great
//!   circle, oriented by the polygon's winding; Arvo 1995, "Applications of irradiance
//!   tensors", Eq. 9).
//! * [`clipped_cosine`]: `∫_{P ∩ {m·ω>0}} m·ω dω`, the same formula after clipping the
//!   polygon to the hemisphere of m (Sutherland–Hodgman against the plane m·ω = 0, whose
//!   trace on the sphere is itself a great circle). This is the twin of `clipped_cosine` in
//!   the renderer's `render/shade/region_terms.wgsl`, in `f32` as the shader computes it.

use glam::{DVec3, Vec3};

/// Arc length between unit vectors, accurate for short and long arcs alike.
fn arc(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// `∫_P ω dω` over the spherical polygon with unit vertices `poly` (either winding; the
/// result points into the polygon's side of the sphere). Exact for any great-circle
/// polygon smaller than a hemisphere.
pub fn vector_solid_angle(poly: &[DVec3]) -> DVec3 {
    let mut sum = DVec3::ZERO;
    let mut mean = DVec3::ZERO;
    for (k, &a) in poly.iter().enumerate() {
        let b = poly[(k + 1) % poly.len()];
        mean += a;
        let c = a.cross(b);
        let len = c.length();
        if len > 0.0 {
            sum += c / len * arc(a, b);
        }
    }
    let v = 0.5 * sum;
    if v.dot(mean) < 0.0 {
        -v
    } else {
        v
    }
}

/// The largest vertex count of a quadrilateral clipped by one plane.
pub const MAX_CLIPPED: usize = 5;

/// The largest vertex count of a quadrilateral clipped by two planes.
pub const MAX_CLIPPED_TWICE: usize = 6;

/// `poly` (at most four vertices) clipped to `m·ω ≥ 0`; returns the vertex count written to
/// `out` (0 when nothing is left).
pub fn clip_to_hemisphere(poly: &[Vec3], m: Vec3, out: &mut [Vec3; MAX_CLIPPED]) -> usize {
    clip_polygon(poly, m, out)
}

/// The convex spherical polygon `poly` clipped to `m·ω ≥ 0`, written to `out` (at most
/// `out.len()` vertices); returns the vertex count (0 when nothing is left).
pub fn clip_polygon(poly: &[Vec3], m: Vec3, out: &mut [Vec3]) -> usize {
    let mut count = 0;
    let n = poly.len();
    for k in 0..n {
        let a = poly[k];
        let b = poly[(k + 1) % n];
        let (da, db) = (m.dot(a), m.dot(b));
        if da >= 0.0 && count < out.len() {
            out[count] = a;
            count += 1;
        }
        if (da >= 0.0) != (db >= 0.0) && count < out.len() {
            let t = da / (da - db);
            out[count] = (a + t * (b - a)).normalize();
            count += 1;
        }
    }
    count
}

/// Lambert's formula: `∫_P m·ω dω` over the spherical polygon `poly` lying in m's
/// hemisphere (unit vertices in order around it; either winding).
fn lambert(poly: &[Vec3], m: Vec3) -> f32 {
    if poly.len() < 3 {
        return 0.0;
    }
    let mut sum = 0.0f32;
    for k in 0..poly.len() {
        let a = poly[k];
        let b = poly[(k + 1) % poly.len()];
        let c = a.cross(b);
        let len = c.length();
        if len > 1e-9 {
            sum += len.atan2(a.dot(b)) * m.dot(c) / len;
        }
    }
    0.5 * sum.abs()
}

/// `∫_{P ∩ {n·ω > 0} ∩ {m·ω > 0}} m·ω dω` for a spherical quadrilateral `quad`: the
/// cosine-weighted solid angle about m of the part of the quad above both horizons.
pub fn clipped_cosine_within(quad: &[Vec3; 4], n: Vec3, m: Vec3) -> f32 {
    let mut once = [Vec3::ZERO; MAX_CLIPPED];
    let k = clip_polygon(quad, n, &mut once);
    if k < 3 {
        return 0.0;
    }
    let mut twice = [Vec3::ZERO; MAX_CLIPPED_TWICE];
    let k = clip_polygon(&once[..k], m, &mut twice);
    lambert(&twice[..k], m)
}

/// `∫_{P ∩ {m·ω > 0}} m·ω dω` for a spherical quadrilateral `quad` (unit vertices in order
/// around it) and a unit vector m: the cosine-weighted solid angle of the part of the quad
/// above m's horizon (Lambert's formula on the clipped polygon).
pub fn clipped_cosine(quad: &[Vec3; 4], m: Vec3) -> f32 {
    let mut clipped = [Vec3::ZERO; MAX_CLIPPED];
    let count = clip_to_hemisphere(quad, m, &mut clipped);
    lambert(&clipped[..count], m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn face_quad() -> [DVec3; 4] {
        [
            DVec3::new(-1.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(-1.0, 1.0, 1.0),
        ]
        .map(DVec3::normalize)
    }

    /// The +Y face of the cube seen from the centre: by symmetry its vector solid angle
    /// points along +Y, and its length is the face's cosine-weighted solid angle, π times the
    /// form factor from a point to a parallel square of half-side 1 at unit height centred
    /// above it: 4 × (1/2π)·2·(1/√2)·atan(1/√2) × π = 2√2 · atan(1/√2) = 1.7408395…
    /// (the corner-rectangle form factor, Howell's catalogue, summed over four quadrants).
    #[test]
    fn face_vector_solid_angle_is_the_form_factor() {
        let v = vector_solid_angle(&face_quad());
        let expect = 2.0 * 2f64.sqrt() * (1.0 / 2f64.sqrt()).atan();
        assert!((v.y - expect).abs() < 1e-12, "{v} against {expect}");
        assert!(v.x.abs() < 1e-12 && v.z.abs() < 1e-12);
        // Either winding gives the same vector.
        let mut rev = face_quad();
        rev.reverse();
        assert!((vector_solid_angle(&rev) - v).length() < 1e-12);
    }

    /// The six faces' vector solid angles cancel, and a face's clipped cosine towards its own
    /// axis equals the length of its vector solid angle (nothing is clipped).
    #[test]
    fn clipped_cosine_of_a_whole_face_and_of_half_a_face() {
        let q = face_quad().map(|d| d.as_vec3());
        let full = clipped_cosine(&q, Vec3::Y) as f64;
        let expect = 2.0 * 2f64.sqrt() * (1.0 / 2f64.sqrt()).atan();
        assert!((full - expect).abs() < 1e-5, "{full}");
        // Towards +X the plane x = 0 halves the face; the half with x > 0 is the polygon
        // (0,1,−1),(1,1,−1),(1,1,1),(0,1,1) (normalised), whose ∫ x dω is, by Lambert's
        // formula on that polygon in f64, independent of the clipping code.
        let half = [
            DVec3::new(0.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
        ]
        .map(DVec3::normalize);
        let expect_x = vector_solid_angle(&half).x;
        let got = clipped_cosine(&q, Vec3::X) as f64;
        assert!((got - expect_x).abs() < 1e-5, "{got} against {expect_x}");
        // Entirely below: nothing.
        assert_eq!(clipped_cosine(&q, -Vec3::Y), 0.0);
    }

    /// The upper hemisphere as four quarter-sphere polygons would be ∫ cos = π; the four
    /// faces around the equator clipped to y > 0 plus the top face give exactly π.
    #[test]
    fn clipped_faces_sum_to_pi_over_the_hemisphere() {
        let faces: Vec<[Vec3; 4]> = crate::Face::ALL
            .iter()
            .map(|f| {
                [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .map(|(a, b)| f.direction(a, b).normalize())
            })
            .collect();
        for m in [Vec3::Y, Vec3::new(0.3, 0.8, -0.52).normalize()] {
            let sum: f64 = faces.iter().map(|q| clipped_cosine(q, m) as f64).sum();
            assert!((sum - PI).abs() < 1e-5, "{m}: {sum}");
        }
    }
}
