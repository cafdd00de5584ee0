//! Tangents for normal textures: read from a file and moved to world space, or generated the
//! MikkTSpace way (Mikkelsen 2008, through the `bevy_mikktspace` crate, a safe Rust port that
//! gives the reference C implementation's numbers), so that a normal map baked by any tool
//! that uses MikkTSpace (Blender, Substance, xNormal, glTF exporters) is decoded in the frame
//! it was baked in. Every loader goes through [`super::geometry::finish_mesh`], which calls
//! these; mesh sequences ([`super::sequence`]) generate each frame's the same way.
//!
//! Conventions (glTF's, `docs/design.md` "Textures"): a tangent is `(x, y, z, w)` with xyz a
//! unit vector along increasing u and `w = ±1` such that the bitangent `w · n × t` points
//! **up the image** (towards decreasing v, since texture coordinates have v downwards): the
//! green channel of a normal texture is "up", as glTF and OpenGL-style normal maps store it.
//! MikkTSpace itself gives the bitangent along increasing v, so the generated `w` is negated
//! (the same as running it on `(u, 1 − v)`; three.js does the same for glTF).
//!
//! MikkTSpace works on triangle corners; a vertex shared by triangles whose texture mapping
//! is mirrored (where the two halves of a symmetric UV layout meet, if the file welds the
//! vertex) gets two answers. Meshes keep their vertices (so that skins, morph targets and
//! sequence frames stay indexed as the file holds them): such a vertex takes the handedness
//! of most of its corners, and the loader reports how many there were ([`Generated::mixed`]).

use crate::anim::{Deformer, Pose};
use glam::{Mat3, Vec2, Vec3, Vec4};

/// What [`generate`] made.
#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    /// One tangent per vertex (xyz unit, w = ±1).
    pub tangents: Vec<Vec4>,
    /// Vertices MikkTSpace gave no tangent (only degenerate triangles use them, or their
    /// texture coordinates do not vary): they get a unit vector perpendicular to the normal,
    /// w = +1, which a normal texture tilts consistently but arbitrarily.
    pub fallback: usize,
    /// Vertices whose triangles disagree on the handedness (a welded mirror seam of the
    /// texture mapping): the majority's is kept (module docs).
    pub mixed: usize,
}

/// Why tangents cannot be generated (the inputs disagree; names the first problem).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TangentError {
    /// Attribute arrays of different lengths.
    #[error("{what}: {len} values for {vertices} vertices")]
    Length {
        what: &'static str,
        len: usize,
        vertices: usize,
    },
    /// A triangle naming a vertex that does not exist.
    #[error("triangle {triangle} uses vertex {index}, but there are only {vertices} vertices")]
    Index {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
}

/// The mesh as `bevy_mikktspace` reads it, and the corners' answers.
struct Geometry<'a> {
    positions: &'a [Vec3],
    normals: &'a [Vec3],
    uvs: &'a [Vec2],
    triangles: &'a [[u32; 3]],
    corners: Vec<Option<[f32; 4]>>,
}

impl Geometry<'_> {
    /// The vertex of corner `vert` of triangle `face` (checked by [`generate`] beforehand).
    fn vertex(&self, face: usize, vert: usize) -> usize {
        self.triangles[face][vert] as usize
    }
}

impl bevy_mikktspace::Geometry for Geometry<'_> {
    fn num_faces(&self) -> usize {
        self.triangles.len()
    }

    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }

    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.positions[self.vertex(face, vert)].to_array()
    }

    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[self.vertex(face, vert)].to_array()
    }

    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[self.vertex(face, vert)].to_array()
    }

    fn set_tangent(
        &mut self,
        tangent: Option<bevy_mikktspace::TangentSpace>,
        face: usize,
        vert: usize,
    ) {
        if let Some(slot) = self.corners.get_mut(3 * face + vert) {
            *slot = tangent.map(|t| t.tangent_encoded());
        }
    }
}

/// A unit vector perpendicular to the unit `n` (the fallback tangent).
pub fn any_perpendicular(n: Vec3) -> Vec3 {
    let helper = if n.x.abs() < 0.9 { Vec3::X } else { Vec3::Z };
    (helper - n * n.dot(helper)).normalize_or(Vec3::X)
}

/// MikkTSpace tangents (module docs) of the triangle mesh `positions`, unit `normals`,
/// texture coordinates `uvs` (v down the image) and `triangles`; all in one space, whose
/// tangents come out in that space. `Err` when the arrays disagree.
pub fn generate(
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
) -> Result<Generated, TangentError> {
    let n = positions.len();
    for (what, len) in [
        ("normals", normals.len()),
        ("texture coordinates", uvs.len()),
    ] {
        if len != n {
            return Err(TangentError::Length {
                what,
                len,
                vertices: n,
            });
        }
    }
    for (t, tri) in triangles.iter().enumerate() {
        if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
            return Err(TangentError::Index {
                triangle: t,
                index,
                vertices: n,
            });
        }
    }
    let mut geometry = Geometry {
        positions,
        normals,
        uvs,
        triangles,
        corners: vec![None; 3 * triangles.len()],
    };
    // The crate defines no error today; should one come, the corners stay unset and every
    // vertex takes the fallback (counted), which is what a mesh without usable
    // coordinates gets anyway.
    let _ = bevy_mikktspace::generate_tangents(&mut geometry);

    // Per vertex: the sums of the corners' tangents of either handedness, and their counts.
    let mut sums = vec![[(Vec3::ZERO, 0u32); 2]; n];
    for (c, corner) in geometry.corners.iter().enumerate() {
        let (Some(t), Some(tri)) = (corner, triangles.get(c / 3)) else {
            continue;
        };
        let v = tri[c % 3] as usize;
        // Negated: MikkTSpace's bitangent follows +v, glTF's points up the image.
        let w = -t[3];
        let side = usize::from(w < 0.0);
        let xyz = Vec3::new(t[0], t[1], t[2]);
        if xyz.is_finite() {
            sums[v][side].0 += xyz;
            sums[v][side].1 += 1;
        }
    }
    let (mut fallback, mut mixed) = (0, 0);
    let tangents = sums
        .iter()
        .zip(normals)
        .map(|(s, &nv)| {
            let [(plus, np), (minus, nm)] = *s;
            if np > 0 && nm > 0 {
                mixed += 1;
            }
            let (sum, w) = if nm > np { (minus, -1.0) } else { (plus, 1.0) };
            match sum.try_normalize() {
                Some(t) if np + nm > 0 => t.extend(w),
                _ => {
                    fallback += 1;
                    any_perpendicular(nv.normalize_or(Vec3::Y)).extend(1.0)
                }
            }
        })
        .collect();
    Ok(Generated {
        tangents,
        fallback,
        mixed,
    })
}

/// A file's tangent moved by the linear part `linear` of an object-to-world transform:
/// `xyz` like a direction (not like a normal), renormalised, `w` reduced to ±1 and negated
/// when `linear` mirrors (its determinant is negative), so that `w · n × t` stays the
/// bitangent. `None` when it has no direction (zero length or not finite).
pub fn transform_tangent(t: Vec4, linear: Mat3) -> Option<Vec4> {
    if !t.is_finite() {
        return None;
    }
    let xyz = super::geometry::unit(linear * super::geometry::unit(t.truncate())?)?;
    let w = super::surface::handedness(t.w);
    let w = if linear.determinant() < 0.0 { -w } else { w };
    Some(xyz.extend(w))
}

/// Tangents of a skinned or morphed mesh in its bind pose (the deformer's space), with the
/// morph targets' tangent displacements (glTF's `TANGENT` of a target: xyz only), so that
/// [`skin_tangents`] can pose them like the deformer poses positions and normals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BindTangents {
    /// One per bind-pose vertex.
    pub tangents: Vec<Vec4>,
    /// Per morph target, one xyz displacement per vertex, or empty when the target has none
    /// (and for generated tangents, which do not follow the morph).
    pub targets: Vec<Vec<Vec3>>,
}

/// The tangents of `deformer`'s mesh posed by `pose` (the CPU twin of what a GPU skinning
/// pass does with them): `t = t₀ + Σ_k w_k Δt_k`, moved by the blended joint matrix `A`
/// like a direction, renormalised, `w` negated where `A` mirrors. A vertex whose tangent
/// vanishes keeps its bind tangent's direction moved by `A`, or a perpendicular to the
/// posed normal.
pub fn skin_tangents(
    deformer: &Deformer,
    pose: &Pose,
    bind: &BindTangents,
    posed_normals: &[Vec3],
) -> Vec<Vec4> {
    let n = deformer.positions.len().min(bind.tangents.len());
    let joint = |j: u32| {
        pose.joint_matrices
            .get(j as usize)
            .copied()
            .unwrap_or(glam::Mat4::IDENTITY)
    };
    (0..n)
        .map(|v| {
            let t0 = bind.tangents[v];
            let mut t = t0.truncate();
            for (d, &w) in bind.targets.iter().zip(&pose.morph_weights) {
                if let Some(dt) = d.get(v) {
                    t += w * *dt;
                }
            }
            let (j, w) = (
                deformer.joints.get(v).copied().unwrap_or([0; 4]),
                deformer
                    .weights
                    .get(v)
                    .copied()
                    .unwrap_or([1.0, 0.0, 0.0, 0.0]),
            );
            let m =
                joint(j[0]) * w[0] + joint(j[1]) * w[1] + joint(j[2]) * w[2] + joint(j[3]) * w[3];
            let a = Mat3::from_mat4(m);
            let normal = posed_normals.get(v).copied().unwrap_or(Vec3::Y);
            transform_tangent(t.extend(t0.w), a)
                .or_else(|| transform_tangent(t0, a))
                .unwrap_or_else(|| any_perpendicular(normal).extend(1.0))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit quad in the plane z = 0 facing +Z, u along +x and v down the image along −y
    /// (image top at y = 1): the glTF convention's tangent is +x with w = +1, so that the
    /// bitangent `n × t = z × x = +y` points up the image. A generator that forgot to negate
    /// MikkTSpace's handedness gives w = −1 here.
    fn quad(uv: impl Fn(Vec3) -> Vec2) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec2>, Vec<[u32; 3]>) {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let uvs = p.iter().map(|&q| uv(q)).collect();
        (p, vec![Vec3::Z; 4], uvs, vec![[0, 1, 2], [0, 2, 3]])
    }

    /// Tolerance of directions computed in f32 by MikkTSpace from exact inputs: a few
    /// roundings of numbers of order 1.
    const EPS: f32 = 1e-5;

    #[test]
    fn generated_tangents_follow_u_and_the_bitangent_points_up_the_image() {
        let (p, n, uv, t) = quad(|q| Vec2::new(q.x, 1.0 - q.y));
        let g = generate(&p, &n, &uv, &t).unwrap();
        assert_eq!((g.fallback, g.mixed), (0, 0));
        for tangent in &g.tangents {
            assert!(
                (*tangent - Vec4::new(1.0, 0.0, 0.0, 1.0)).length() < EPS,
                "{tangent}"
            );
        }
        // Mirrored in u (u along −x): the tangent turns to −x and the handedness flips, so
        // the bitangent still points up the image (+y).
        let (p, n, uv, t) = quad(|q| Vec2::new(1.0 - q.x, 1.0 - q.y));
        let g = generate(&p, &n, &uv, &t).unwrap();
        for tangent in &g.tangents {
            assert!(
                (*tangent - Vec4::new(-1.0, 0.0, 0.0, -1.0)).length() < EPS,
                "{tangent}"
            );
            let b = tangent.w * Vec3::Z.cross(tangent.truncate());
            assert!((b - Vec3::Y).length() < EPS, "{b}");
        }
    }

    /// Texture coordinates that do not vary give MikkTSpace nothing to follow: every vertex
    /// gets the fallback, perpendicular to its normal.
    #[test]
    fn constant_texture_coordinates_fall_back_to_a_perpendicular() {
        let (p, n, uv, t) = quad(|_| Vec2::splat(0.5));
        let g = generate(&p, &n, &uv, &t).unwrap();
        assert_eq!(g.fallback, 4, "{:?}", g.tangents);
        for tangent in &g.tangents {
            assert!(tangent.truncate().dot(Vec3::Z).abs() < EPS);
            assert!((tangent.truncate().length() - 1.0).abs() < EPS);
        }
    }

    /// Two quads sharing an edge whose texture mapping is mirrored across it: the shared
    /// vertices are counted as mixed and take one handedness.
    #[test]
    fn a_welded_mirror_seam_is_counted() {
        let p = vec![
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
        ];
        let uv: Vec<Vec2> = p
            .iter()
            .map(|q| Vec2::new(1.0 - q.x.abs(), 1.0 - q.y))
            .collect();
        let t = vec![[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]];
        let g = generate(&p, &[Vec3::Z; 6], &uv, &t).unwrap();
        assert_eq!(g.mixed, 2, "{:?}", g.tangents);
        assert_eq!(g.tangents[0].w, 1.0);
        assert_eq!(g.tangents[4].w, -1.0);
    }

    #[test]
    fn inconsistent_inputs_are_errors() {
        let (p, n, uv, _) = quad(|q| q.truncate());
        assert!(matches!(
            generate(&p, &n[..3], &uv, &[]),
            Err(TangentError::Length { .. })
        ));
        assert!(matches!(
            generate(&p, &n, &uv, &[[0, 1, 9]]),
            Err(TangentError::Index { index: 9, .. })
        ));
    }

    /// A file tangent moves like a direction: under a shear that keeps the normal's plane
    /// it follows the shear (a normal would not), and a mirror flips its handedness.
    #[test]
    fn file_tangents_move_like_directions_and_mirrors_flip_w() {
        let shear = Mat3::from_cols(Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Z);
        let t = transform_tangent(Vec4::new(0.0, 1.0, 0.0, 1.0), shear).unwrap();
        assert!(
            (t - Vec4::new(1.0, 1.0, 0.0, 0.0).normalize() - Vec4::W).length() < EPS,
            "{t}"
        );
        let mirror = Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0));
        let t = transform_tangent(Vec4::new(2.0, 0.0, 0.0, 1.0), mirror).unwrap();
        assert_eq!(t, Vec4::new(-1.0, 0.0, 0.0, -1.0));
        assert_eq!(transform_tangent(Vec4::ZERO, Mat3::IDENTITY), None);
        assert_eq!(
            transform_tangent(Vec4::new(f32::NAN, 0.0, 0.0, 1.0), Mat3::IDENTITY),
            None
        );
    }
}
