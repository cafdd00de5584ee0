//! Ray casting against every triangle of a scene: a compressed wide BVH from the `obvhs`
//! crate (PLOC build, eight-wide nodes, SIMD traversal) over a Möller–Trumbore triangle test
//! of our own.
//!
//! `obvhs` only builds and traverses the hierarchy; it calls back into
//! [`intersect_triangle`] for every candidate primitive, so the intersection routine, its
//! tolerance and the barycentric convention are those documented here. `obvhs` uses its own
//! copy of glam (a newer version than the workspace's), so vectors cross the boundary as
//! plain `[f32; 3]` arrays.
//!
//! Robustness (docs/design.md asks for exact visibility):
//! - The barycentric test accepts a margin of [`EDGE_TOLERANCE`], so that a ray through a
//!   shared edge or vertex hits at least one of the triangles that meet there even after
//!   rounding: "watertight enough" for shadow rays, where a crack would leak light. Hitting
//!   two neighbours at once is harmless (same surface, same distance).
//! - Secondary rays start at the surface point moved along the geometric normal, towards the
//!   side the ray leaves into, by [`ray_offset`]; this keeps a ray from hitting the triangle
//!   it starts on without skipping geometry farther than the offset.

use crate::render::{validate_mesh, ReferenceError};
use glam::Vec3;
use pemlight_core::scene::Scene;

/// Barycentric margin of the triangle test (dimensionless). Rounding in the Möller–Trumbore
/// barycentrics is a few ulps of 1 (about 1e-7); ten times that closes cracks along shared
/// edges while enlarging each triangle by one millionth of its size.
pub const EDGE_TOLERANCE: f32 = 1e-6;

/// Relative size of the ray-origin offset: the offset is `RAY_OFFSET_SCALE · (1 + max|p_i|)`
/// metres at point `p`. Single-precision positions of magnitude `m` carry an error of about
/// `6e-8·m`; the intersection routine adds a few times that, so 1e-4 (about a thousand
/// ulps) clears self-intersection with a wide margin while staying far below the size of
/// any modelled detail (0.1 mm at 1 m from the origin).
pub const RAY_OFFSET_SCALE: f32 = 1e-4;

/// Distance by which a secondary ray's origin at `p` is moved off the surface
/// (see [`RAY_OFFSET_SCALE`]).
#[inline]
pub fn ray_offset(p: Vec3) -> f32 {
    RAY_OFFSET_SCALE * (1.0 + p.abs().max_element())
}

/// Origin of a secondary ray leaving the surface point `p` (geometric normal `ng`, any
/// orientation) in direction `dir`: `p` moved by [`ray_offset`] along `±ng`, on the side of
/// the surface that `dir` points into.
#[inline]
pub fn offset_origin(p: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
    let side = if ng.dot(dir) >= 0.0 { 1.0 } else { -1.0 };
    p + ng * (side * ray_offset(p))
}

/// One triangle prepared for intersection: a vertex and its two edges.
#[derive(Clone, Copy, Debug)]
struct PreparedTriangle {
    p0: Vec3,
    e1: Vec3,
    e2: Vec3,
    /// Index of the mesh in `Scene::meshes`.
    mesh: u32,
    /// Index of the triangle in that mesh's `indices`.
    tri: u32,
}

impl PreparedTriangle {
    /// The hit at distance `t` and barycentrics `(b1, b2)` of this triangle.
    #[inline]
    fn hit(&self, t: f32, b1: f32, b2: f32) -> Hit {
        Hit {
            t,
            b1,
            b2,
            mesh: self.mesh as usize,
            tri: self.tri as usize,
        }
    }
}

/// A ray–triangle hit: distance along the ray, barycentrics, and which triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (metres for a unit direction).
    pub t: f32,
    /// Barycentric weight of the triangle's second vertex.
    pub b1: f32,
    /// Barycentric weight of the triangle's third vertex (the first has `1 − b1 − b2`).
    pub b2: f32,
    /// Index of the mesh in `Scene::meshes`.
    pub mesh: usize,
    /// Index of the triangle in that mesh's `indices`.
    pub tri: usize,
}

/// Möller–Trumbore ray–triangle intersection (Möller and Trumbore, "Fast, Minimum Storage
/// Ray/Triangle Intersection", 1997) for the triangle `p0, p0 + e1, p0 + e2`, two-sided.
///
/// Returns `(t, b1, b2)` where the hit point is `p0 + b1·e1 + b2·e2 = o + t·d`, for
/// `t_min < t < t_max`, with the barycentric margin [`EDGE_TOLERANCE`]. Triangles of zero
/// area and rays parallel to the plane never hit.
#[inline]
pub fn intersect_triangle(
    o: Vec3,
    d: Vec3,
    p0: Vec3,
    e1: Vec3,
    e2: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, f32, f32)> {
    let pvec = d.cross(e2);
    let det = e1.dot(pvec);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv_det = 1.0 / det;
    let tvec = o - p0;
    let b1 = tvec.dot(pvec) * inv_det;
    if !(-EDGE_TOLERANCE..=1.0 + EDGE_TOLERANCE).contains(&b1) {
        return None;
    }
    let qvec = tvec.cross(e1);
    let b2 = d.dot(qvec) * inv_det;
    if b2 < -EDGE_TOLERANCE || b1 + b2 > 1.0 + EDGE_TOLERANCE {
        return None;
    }
    let t = e2.dot(qvec) * inv_det;
    (t > t_min && t < t_max).then_some((t, b1, b2))
}

/// All triangles of a scene in a bounding volume hierarchy.
pub struct Accel {
    /// Triangles in the BVH's primitive order (so that a primitive id indexes this directly).
    triangles: Vec<PreparedTriangle>,
    /// `None` for a scene without triangles.
    bvh: Option<obvhs::cwbvh::CwBvh>,
}

impl std::fmt::Debug for Accel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Accel")
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

#[inline]
fn to_obvhs(v: Vec3) -> [f32; 3] {
    v.to_array()
}

impl Accel {
    /// Builds the hierarchy over every triangle of every mesh of `scene`, after checking each
    /// mesh as the renderer does (indices in range, finite positions, one normal per
    /// vertex, a valid material); an error names the mesh.
    pub fn new(scene: &Scene) -> Result<Accel, ReferenceError> {
        Accel::of_meshes(scene, |_| true)
    }

    /// The BVH over the triangles of the meshes for which `keep` holds (hits keep their
    /// scene mesh indices): the shadow casters, when some mesh casts no shadow.
    pub fn of_meshes(
        scene: &Scene,
        keep: impl Fn(&pemlight_core::scene::Mesh) -> bool,
    ) -> Result<Accel, ReferenceError> {
        for mesh in &scene.meshes {
            validate_mesh(mesh)?;
        }
        let mut prepared = Vec::with_capacity(scene.triangle_count());
        for (mi, mesh) in scene.meshes.iter().enumerate() {
            if !keep(mesh) {
                continue;
            }
            for (ti, idx) in mesh.indices.iter().enumerate() {
                let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
                prepared.push(PreparedTriangle {
                    p0,
                    e1: p1 - p0,
                    e2: p2 - p0,
                    mesh: mi as u32,
                    tri: ti as u32,
                });
            }
        }
        if prepared.is_empty() {
            return Ok(Accel {
                triangles: prepared,
                bvh: None,
            });
        }
        let tris: Vec<obvhs::triangle::Triangle> = prepared
            .iter()
            .map(|t| obvhs::triangle::Triangle {
                v0: to_obvhs(t.p0).into(),
                v1: to_obvhs(t.p0 + t.e1).into(),
                v2: to_obvhs(t.p0 + t.e2).into(),
            })
            .collect();
        // The medium preset does no spatial pre-splits, so primitive_indices is a
        // permutation of the input and every triangle sits in exactly one leaf.
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            obvhs::BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let triangles = bvh
            .primitive_indices
            .iter()
            .map(|&i| prepared[i as usize])
            .collect();
        Ok(Accel {
            triangles,
            bvh: Some(bvh),
        })
    }

    /// Number of triangles in the hierarchy.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    fn ray(o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> obvhs::ray::Ray {
        obvhs::ray::Ray::new(to_obvhs(o).into(), to_obvhs(d).into(), t_min, t_max)
    }

    /// The closest hit of the ray `o + t·d` with `t_min < t < t_max`, if any.
    pub fn intersect(&self, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        self.intersect_where(o, d, t_min, t_max, |_| true)
    }

    /// The closest hit of the ray `o + t·d` with `t_min < t < t_max` among the candidate
    /// hits that `keep` accepts: a rejected hit (a point of an alpha-masked surface whose
    /// alpha is below its cutoff) lets the ray through to whatever lies behind it. `keep` is
    /// called with each candidate's distance, barycentrics and triangle; with a filter that
    /// accepts everything this is [`Accel::intersect`] (the same code, monomorphised).
    pub fn intersect_where(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
        t_max: f32,
        keep: impl Fn(&Hit) -> bool,
    ) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        let mut hit = obvhs::ray::RayHit::none();
        let found = bvh.ray_traverse(Self::ray(o, d, t_min, t_max), &mut hit, |ray, id| {
            let tr = &self.triangles[id];
            match intersect_triangle(o, d, tr.p0, tr.e1, tr.e2, ray.tmin, ray.tmax) {
                Some((t, b1, b2)) if keep(&tr.hit(t, b1, b2)) => t,
                _ => f32::INFINITY,
            }
        });
        if !found {
            return None;
        }
        // The traversal reports only the closest primitive and its t; its barycentrics come
        // from one more test of that triangle.
        let tr = &self.triangles[hit.primitive_id as usize];
        let (t, b1, b2) = intersect_triangle(o, d, tr.p0, tr.e1, tr.e2, t_min, t_max)?;
        Some(tr.hit(t, b1, b2))
    }

    /// Whether anything blocks the ray `o + t·d` for `t > t_min` (a shadow ray towards the
    /// distant environment). Stops at the first hit.
    pub fn occluded(&self, o: Vec3, d: Vec3, t_min: f32) -> bool {
        self.occluded_where(o, d, t_min, |_| true)
    }

    /// Whether a hit that `keep` accepts blocks the ray `o + t·d` for `t > t_min`; rejected
    /// hits let it through ([`Accel::intersect_where`]). Stops at the first accepted hit.
    pub fn occluded_where(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
        keep: impl Fn(&Hit) -> bool,
    ) -> bool {
        let Some(bvh) = self.bvh.as_ref() else {
            return false;
        };
        let miss = bvh.ray_traverse_miss(Self::ray(o, d, t_min, f32::INFINITY), |ray, id| {
            let tr = &self.triangles[id];
            match intersect_triangle(o, d, tr.p0, tr.e1, tr.e2, ray.tmin, ray.tmax) {
                Some((t, b1, b2)) if keep(&tr.hit(t, b1, b2)) => t,
                _ => f32::INFINITY,
            }
        });
        !miss
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_scenes::{camera, material, scene, sphere};
    use pemlight_core::scene::Mesh;
    use rand::SeedableRng;
    use rand_pcg::Pcg32;

    fn uniform(rng: &mut Pcg32) -> f32 {
        crate::sampling::uniform(rng)
    }

    fn random_point(rng: &mut Pcg32, scale: f32) -> Vec3 {
        Vec3::new(uniform(rng), uniform(rng), uniform(rng)) * 2.0 * scale - Vec3::splat(scale)
    }

    /// A soup of random triangles of all sizes and orientations.
    fn soup(rng: &mut Pcg32, count: usize) -> Mesh {
        let mut positions = Vec::new();
        for _ in 0..count {
            let c = random_point(rng, 2.0);
            let size = 0.02 + 0.5 * uniform(rng);
            for _ in 0..3 {
                positions.push(c + random_point(rng, size));
            }
        }
        let indices = (0..count as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        let normals = vec![Vec3::Y; positions.len()];
        Mesh::new("soup", positions, normals, indices, Default::default())
    }

    /// The BVH finds exactly what testing every triangle finds: the same closest triangle
    /// at the same distance, and the same occlusion answer.
    #[test]
    fn bvh_agrees_with_brute_force() {
        let mut rng = Pcg32::seed_from_u64(11);
        let mesh = soup(&mut rng, 400);
        let s = scene(vec![mesh.clone()], camera(Vec3::Z, Vec3::ZERO, 40.0, 1, 1));
        let accel = Accel::new(&s).unwrap();
        assert_eq!(accel.triangle_count(), 400);
        let mut hits = 0;
        for _ in 0..3000 {
            let o = random_point(&mut rng, 3.0);
            let d = random_point(&mut rng, 1.0).normalize();
            let mut best: Option<(f32, usize)> = None;
            for (t, idx) in mesh.indices.iter().enumerate() {
                let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
                if let Some((h, _, _)) =
                    intersect_triangle(o, d, p0, p1 - p0, p2 - p0, 0.0, f32::INFINITY)
                {
                    if best.is_none_or(|(b, _)| h < b) {
                        best = Some((h, t));
                    }
                }
            }
            let got = accel.intersect(o, d, 0.0, f32::INFINITY);
            assert_eq!(got.is_some(), best.is_some(), "ray {o} {d}");
            assert_eq!(accel.occluded(o, d, 0.0), best.is_some());
            if let (Some(g), Some((t, tri))) = (got, best) {
                hits += 1;
                assert_eq!(g.mesh, 0);
                // Two triangles can be hit at nearly the same distance; then either is right.
                if g.tri != tri {
                    assert!((g.t - t).abs() < 1e-5, "{} vs {t}", g.t);
                } else {
                    assert_eq!(g.t, t);
                }
                let x = o + g.t * d;
                let [p0, p1, p2] = mesh.indices[g.tri].map(|i| mesh.positions[i as usize]);
                let y = p0 + g.b1 * (p1 - p0) + g.b2 * (p2 - p0);
                // f32 rounding of points a few metres from the origin.
                assert!((x - y).length() < 1e-4, "{x} vs {y}");
            }
        }
        assert!(hits > 300, "{hits}");
    }

    /// With a hit filter the BVH finds what testing every accepted triangle finds: the
    /// closest accepted hit (rejected triangles let the ray through) and the same occlusion
    /// answer; the filter sees each candidate's own barycentrics.
    #[test]
    fn filtered_traversal_agrees_with_brute_force() {
        let mut rng = Pcg32::seed_from_u64(12);
        let mesh = soup(&mut rng, 400);
        let s = scene(vec![mesh.clone()], camera(Vec3::Z, Vec3::ZERO, 40.0, 1, 1));
        let accel = Accel::new(&s).unwrap();
        // Rejects every third triangle, and the part of the others with b1 > 0.6.
        let keep = |h: &Hit| !h.tri.is_multiple_of(3) && h.b1 <= 0.6;
        let mut hits = 0;
        for _ in 0..3000 {
            let o = random_point(&mut rng, 3.0);
            let d = random_point(&mut rng, 1.0).normalize();
            let mut best: Option<(f32, usize)> = None;
            for (t, idx) in mesh.indices.iter().enumerate() {
                let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
                if let Some((h, b1, b2)) =
                    intersect_triangle(o, d, p0, p1 - p0, p2 - p0, 0.0, f32::INFINITY)
                {
                    let candidate = Hit {
                        t: h,
                        b1,
                        b2,
                        mesh: 0,
                        tri: t,
                    };
                    if keep(&candidate) && best.is_none_or(|(b, _)| h < b) {
                        best = Some((h, t));
                    }
                }
            }
            let got = accel.intersect_where(o, d, 0.0, f32::INFINITY, keep);
            assert_eq!(got.is_some(), best.is_some(), "ray {o} {d}");
            assert_eq!(accel.occluded_where(o, d, 0.0, keep), best.is_some());
            if let (Some(g), Some((t, tri))) = (got, best) {
                hits += 1;
                assert!(keep(&g), "{g:?}");
                if g.tri != tri {
                    assert!((g.t - t).abs() < 1e-5, "{} vs {t}", g.t);
                } else {
                    assert_eq!(g.t, t);
                }
            }
        }
        assert!(hits > 200, "{hits}");
    }

    /// A closed sphere is watertight: rays from inside, through shared edges and vertices
    /// included, always hit it; from outside, rays aimed at the vertices hit it too.
    #[test]
    fn closed_mesh_has_no_cracks() {
        let s = scene(
            vec![sphere(
                Vec3::ZERO,
                1.0,
                12,
                24,
                true,
                material(Vec3::ONE, Vec3::ZERO, 0.0),
            )],
            camera(Vec3::Z, Vec3::ZERO, 40.0, 1, 1),
        );
        let accel = Accel::new(&s).unwrap();
        let mesh = &s.meshes[0];
        let mut rng = Pcg32::seed_from_u64(5);
        // Straight through every vertex and every edge midpoint from the centre.
        let mut targets: Vec<Vec3> = mesh.positions.clone();
        for idx in &mesh.indices {
            let [a, b, c] = idx.map(|i| mesh.positions[i as usize]);
            targets.extend([(a + b) / 2.0, (b + c) / 2.0, (c + a) / 2.0]);
        }
        for &t in &targets {
            for o in [Vec3::ZERO, random_point(&mut rng, 0.3)] {
                let d = (t - o).normalize();
                assert!(accel.occluded(o, d, 0.0), "leak towards {t} from {o}");
                assert!(accel.intersect(o, d, 0.0, f32::INFINITY).is_some());
            }
            // From outside, aimed at the same point.
            let o = t * 3.0;
            assert!(accel.occluded(o, (t - o).normalize(), 0.0), "miss at {t}");
        }
    }

    /// A secondary ray started with the offset does not hit its own surface, in either
    /// direction, even at grazing angles.
    #[test]
    fn offset_origin_avoids_self_intersection() {
        let s = scene(
            vec![sphere(
                Vec3::new(30.0, -20.0, 10.0),
                5.0,
                16,
                32,
                false,
                material(Vec3::ONE, Vec3::ZERO, 0.0),
            )],
            camera(Vec3::Z, Vec3::ZERO, 40.0, 1, 1),
        );
        let accel = Accel::new(&s).unwrap();
        let mesh = &s.meshes[0];
        let mut rng = Pcg32::seed_from_u64(2);
        for idx in &mesh.indices {
            let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
            let ng = (p1 - p0).cross(p2 - p0).normalize();
            let (b1, b2) = (uniform(&mut rng) * 0.5, uniform(&mut rng) * 0.5);
            let p = p0 + b1 * (p1 - p0) + b2 * (p2 - p0);
            // Outwards, nearly tangent: leaves a convex polyhedron without hitting it.
            let (t, _) = ng.any_orthonormal_pair();
            let d = (t + 0.01 * ng).normalize();
            assert!(
                !accel.occluded(offset_origin(p, ng, d), d, 0.0),
                "self-hit at {p}"
            );
            // Inwards: must hit the far side, not the starting face.
            let h = accel
                .intersect(offset_origin(p, ng, -ng), -ng, 0.0, f32::INFINITY)
                .unwrap();
            assert!(h.t > 1.0, "hit at {} from {p}", h.t);
        }
    }

    #[test]
    fn empty_and_single_triangle_scenes_work() {
        let empty = scene(vec![], camera(Vec3::Z, Vec3::ZERO, 40.0, 1, 1));
        let accel = Accel::new(&empty).unwrap();
        assert!(accel
            .intersect(Vec3::ZERO, Vec3::X, 0.0, f32::INFINITY)
            .is_none());
        assert!(!accel.occluded(Vec3::ZERO, Vec3::X, 0.0));

        let tri = Mesh::new(
            "one",
            vec![
                Vec3::new(1.0, -1.0, -1.0),
                Vec3::new(1.0, 1.0, -1.0),
                Vec3::new(1.0, 0.0, 1.0),
            ],
            vec![Vec3::X; 3],
            vec![[0, 1, 2]],
            Default::default(),
        );
        let one = scene(vec![tri], camera(Vec3::Z, Vec3::ZERO, 40.0, 1, 1));
        let accel = Accel::new(&one).unwrap();
        let h = accel
            .intersect(Vec3::ZERO, Vec3::X, 0.0, f32::INFINITY)
            .unwrap();
        assert_eq!(h.t, 1.0);
        // The point (1, 0, 0) = p0 + ¼ e1 + ½ e2.
        assert!(
            (h.b1 - 0.25).abs() < 1e-6 && (h.b2 - 0.5).abs() < 1e-6,
            "{h:?}"
        );
        assert!(accel.intersect(Vec3::ZERO, Vec3::X, 0.0, 0.5).is_none());
        assert!(!accel.occluded(Vec3::ZERO, -Vec3::X, 0.0));
    }
}
