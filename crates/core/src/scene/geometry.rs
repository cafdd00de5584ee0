//! From what a file holds to a valid world-space [`Mesh`]: validation, the object-to-world
//! transform, degenerate-triangle removal and vertex normals.
//!
//! Every loader fills a [`RawMesh`] and hands it to [`finish_mesh`], so that all formats are
//! validated and repaired the same way:
//! 1. non-finite positions or texture coordinates → error (count and first vertex);
//! 2. an index outside the vertex array → error (triangle, index and vertex count);
//! 3. positions are moved by `world_from_object`, file normals by its inverse transpose
//!    (and a mirroring transform reverses the winding so triangles stay counter-clockwise);
//! 4. degenerate triangles — a repeated index, or zero area in world space (see
//!    [`is_degenerate`]) — are skipped, counted and warned about; vertices that no kept
//!    triangle uses are dropped (counted; they would only distort the bounds), the others
//!    keep their order;
//! 5. vertex normals: the file's where present and valid (normalised); where the file has
//!    none, or a normal is zero-length or non-finite, the angle-weighted normal of the
//!    adjacent triangles (Thürmer & Wüthrich 1998, "Computing vertex normals from polygonal
//!    facets"), repeated triangles counted once and, when repairing a file's normals, each
//!    face oriented like its valid neighbours ([`repair_normals`]).

use super::load::LoadReport;
use super::texture::MaterialTextures;
use super::{Material, Mesh, SceneError};
use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use std::path::Path;

/// A mesh as read from a file, before validation: indices are signed and unchecked so that
/// an out-of-range or negative index can be reported as the file holds it.
#[derive(Clone, Debug, Default)]
pub struct RawMesh {
    /// Name for messages (file and part).
    pub name: String,
    /// Object-space positions.
    pub positions: Vec<Vec3>,
    /// Object-space normals, one per position, when the file has them.
    pub normals: Option<Vec<Vec3>>,
    /// Texture coordinates, one per position, v down the image (glTF's convention).
    pub uvs: Option<Vec<Vec2>>,
    /// Texture coordinates of set 1 (`TEXCOORD_1`), when a texture reads them.
    pub uvs1: Option<Vec<Vec2>>,
    /// Object-space tangents from the file (xyz, w the handedness), when a normal texture
    /// needs them and the file has them; else [`finish_mesh`] generates them.
    pub tangents: Option<Vec<Vec4>>,
    /// Triangles as the file holds them.
    pub triangles: Vec<[i64; 3]>,
    /// The file's material, or [`Material::default`] when it has none.
    pub material: Material,
    /// The file's textures.
    pub textures: MaterialTextures,
    /// The material's name in the file, for messages (`None`: the file has none).
    pub material_name: Option<String>,
}

/// Relative area threshold of [`is_degenerate`]: a triangle is zero-area when
/// `|e1 × e2| ≤ DEGENERATE_REL_AREA · max|e|²`. 1e-7 is about `f32::EPSILON`: below it the
/// cross product is rounding noise and its direction (the face normal) is meaningless.
pub const DEGENERATE_REL_AREA: f32 = 1e-7;

/// Whether the triangle `(a, b, c)` with indices `tri` is degenerate: a repeated index, or
/// an area that is zero up to rounding (`|e1 × e2| ≤ DEGENERATE_REL_AREA · max|e|²`, which
/// also catches coincident and collinear vertices).
pub fn is_degenerate(tri: [u32; 3], a: Vec3, b: Vec3, c: Vec3) -> bool {
    if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
        return true;
    }
    let (e1, e2, e3) = (b - a, c - a, c - b);
    let longest = e1
        .length_squared()
        .max(e2.length_squared())
        .max(e3.length_squared());
    let twice_area = e1.cross(e2).length();
    // A non-finite area or edge (finite coordinates whose products overflow f32, such as
    // `v 922036854775807 1 0`) leaves no usable face normal: degenerate too. Written so that
    // NaN also counts.
    !(twice_area.is_finite() && longest.is_finite() && twice_area > DEGENERATE_REL_AREA * longest)
}

/// `v` scaled to unit length, or `None` when it is zero or not finite. Scales by the largest
/// component first, so that vectors whose squared length underflows (components below about
/// 1e-19, where `length_squared` loses precision in subnormals and `normalize` comes out
/// several percent long) or overflows come out unit length too.
pub fn unit(v: Vec3) -> Option<Vec3> {
    if !v.is_finite() {
        return None;
    }
    let m = v.abs().max_element();
    if m == 0.0 {
        return None;
    }
    (v / m).try_normalize()
}

/// Below this fraction of the summed interior angles, an angle-weighted normal sum counts as
/// cancelled: its direction is rounding noise (two triangles of opposite winding whose
/// angles were computed in a different vertex order leave a residual of about
/// `f32::EPSILON` of the angle), so it is replaced by a fallback rather than normalised.
/// A genuine vertex, even a sharp cone tip, keeps a sum far above 1e-3 of its angles.
pub const NORMAL_CANCEL_REL: f32 = 1e-3;

/// Angle-weighted vertex normals (Thürmer & Wüthrich 1998): each triangle adds its unit face
/// normal times its interior angle at the vertex. A triangle that repeats an earlier one
/// (the same three vertices, either winding — the Stanford dragon holds 1,254 such twins of
/// opposite winding) counts once, so that the pair does not cancel. Where the sum still
/// cancels (below [`NORMAL_CANCEL_REL`] of the angles), the normal of the largest adjacent
/// triangle is used; a vertex no triangle uses gets +Y. Triangles must be valid (indices in
/// range, not degenerate).
pub fn angle_weighted_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    angle_weighted_normals_oriented(positions, triangles, |_, n| n)
}

/// [`angle_weighted_normals`] where `orient(triangle, unit face normal)` may flip each face
/// normal before it is added (used to repair file normals consistently with the valid
/// neighbours, [`repair_normals`]).
fn angle_weighted_normals_oriented(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    orient: impl Fn(&[u32; 3], Vec3) -> Vec3,
) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; positions.len()];
    let mut angles = vec![0.0f32; positions.len()];
    // Fallback per vertex: (twice the area, unit normal) of the largest adjacent triangle.
    let mut largest = vec![(0.0f32, Vec3::Y); positions.len()];
    let mut seen = std::collections::HashSet::with_capacity(triangles.len());
    for tri in triangles {
        let mut key = *tri;
        key.sort_unstable();
        if !seen.insert(key) {
            continue;
        }
        let p = tri.map(|i| positions[i as usize]);
        let cross = (p[1] - p[0]).cross(p[2] - p[0]);
        let twice_area = cross.length();
        let Some(n) = unit(cross).filter(|_| twice_area.is_finite()) else {
            continue;
        };
        let n = orient(tri, n);
        for k in 0..3 {
            let e1 = p[(k + 1) % 3] - p[k];
            let e2 = p[(k + 2) % 3] - p[k];
            let angle = e1.angle_between(e2);
            let v = tri[k] as usize;
            if angle.is_finite() {
                sum[v] += angle * n;
                angles[v] += angle;
            }
            if twice_area > largest[v].0 {
                largest[v] = (twice_area, n);
            }
        }
    }
    sum.iter()
        .zip(&angles)
        .zip(&largest)
        .map(|((&s, &a), &(_, fallback))| {
            if s.length() > NORMAL_CANCEL_REL * a {
                unit(s).unwrap_or(fallback)
            } else {
                fallback
            }
        })
        .collect()
}

/// Vertex normals from a file's normals: the valid ones normalised, each invalid one
/// (`None`: zero-length or non-finite) replaced by an angle-weighted normal whose face
/// normals are first oriented to agree with the valid file normals of the same triangle (their
/// sum), so that a repaired vertex points the way its neighbours do even where the winding
/// is inconsistent (the dragon's zero normals sit where twins of opposite winding meet: a
/// plain angle-weighted sum there is noise). A triangle without valid file normals keeps its
/// winding's normal.
pub fn repair_normals(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    file_normals: &[Option<Vec3>],
) -> Vec<Vec3> {
    let computed = angle_weighted_normals_oriented(positions, triangles, |tri, n| {
        let hint: Vec3 = tri.iter().filter_map(|&i| file_normals[i as usize]).sum();
        if hint.dot(n) < 0.0 {
            -n
        } else {
            n
        }
    });
    file_normals
        .iter()
        .zip(computed)
        .map(|(f, c)| f.unwrap_or(c))
        .collect()
}

/// The first non-finite element of `items` and how many there are.
fn non_finite<T: Copy>(items: &[T], finite: impl Fn(T) -> bool) -> Option<(usize, usize)> {
    let mut first = None;
    let mut count = 0;
    for (i, &x) in items.iter().enumerate() {
        if !finite(x) {
            first.get_or_insert(i);
            count += 1;
        }
    }
    first.map(|f| (count, f))
}

/// Validates `raw`, moves it to world space with `world_from_object` and gives it normals
/// (module docs); counts what it did in `report`. `path` is the file, for errors.
///
/// Returns `Ok(None)` when every triangle is degenerate (the caller decides whether a file
/// with no triangle left at all is an error: [`SceneError::NoTriangles`]).
pub fn finish_mesh(
    raw: RawMesh,
    world_from_object: Mat4,
    path: &Path,
    report: &mut LoadReport,
) -> Result<Option<Mesh>, SceneError> {
    Ok(finish_mesh_mapped(raw, world_from_object, path, report)?.map(|(m, _)| m))
}

/// [`finish_mesh`], also returning for each kept vertex its index in `raw` (vertices that no
/// kept triangle uses are dropped), so that per-vertex data read separately (joints, weights,
/// morph targets, later frames of a sequence) can follow.
pub fn finish_mesh_mapped(
    raw: RawMesh,
    world_from_object: Mat4,
    path: &Path,
    report: &mut LoadReport,
) -> Result<Option<(Mesh, Vec<u32>)>, SceneError> {
    let n = raw.positions.len();
    if let Some((count, first)) = non_finite(&raw.positions, |p: Vec3| p.is_finite()) {
        return Err(SceneError::NonFiniteVertices {
            path: path.to_path_buf(),
            mesh: raw.name,
            count,
            first,
        });
    }
    for uvs in [&raw.uvs, &raw.uvs1].into_iter().flatten() {
        if let Some((count, first)) = non_finite(uvs, |t: Vec2| t.is_finite()) {
            return Err(SceneError::NonFiniteUvs {
                path: path.to_path_buf(),
                mesh: raw.name,
                count,
                first,
            });
        }
    }
    for (what, len) in [
        ("TEXCOORD_0", raw.uvs.as_ref().map(Vec::len)),
        ("TEXCOORD_1", raw.uvs1.as_ref().map(Vec::len)),
        ("normals", raw.normals.as_ref().map(Vec::len)),
        ("tangents", raw.tangents.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len.filter(|&l| l != n) {
            return Err(mesh_error(
                path,
                &raw,
                format!("{len} {what} for {n} vertices (one per vertex expected)"),
            ));
        }
    }
    // Every texture reads a set of texture coordinates the mesh has.
    for (slot, t) in raw.textures.iter() {
        let has = match t.texcoord {
            0 => raw.uvs.is_some(),
            1 => raw.uvs1.is_some(),
            _ => false,
        };
        if !has {
            return Err(mesh_error(
                path,
                &raw,
                format!(
                    "{slot} reads texture coordinates TEXCOORD_{}, which the mesh does not have{}",
                    t.texcoord,
                    if slot == "normalTexture" {
                        " (tangents for a normal texture are built from its texture coordinates)"
                    } else {
                        ""
                    }
                ),
            ));
        }
    }
    let mut checked = Vec::with_capacity(raw.triangles.len());
    for (t, tri) in raw.triangles.iter().enumerate() {
        if let Some(&bad) = tri.iter().find(|&&i| i < 0 || i as u64 >= n as u64) {
            return Err(SceneError::IndexOutOfRange {
                path: path.to_path_buf(),
                mesh: raw.name,
                triangle: t,
                index: bad,
                vertex_count: n,
            });
        }
        checked.push(tri.map(|i| i as u32));
    }

    // World space. Normals transform by the inverse transpose of the linear part.
    let linear = Mat3::from_mat4(world_from_object);
    let mirrored = linear.determinant() < 0.0;
    let normal_from_object = linear.inverse().transpose();
    let positions: Vec<Vec3> = raw
        .positions
        .iter()
        .map(|&p| world_from_object.transform_point3(p))
        .collect();

    let mut triangles = Vec::with_capacity(checked.len());
    let mut degenerate = 0usize;
    for tri in checked {
        let [a, b, c] = tri.map(|i| positions[i as usize]);
        if is_degenerate(tri, a, b, c) {
            degenerate += 1;
        } else if mirrored {
            triangles.push([tri[0], tri[2], tri[1]]);
        } else {
            triangles.push(tri);
        }
    }
    if degenerate > 0 {
        tracing::warn!(
            file = %path.display(),
            mesh = %raw.name,
            degenerate,
            "skipped degenerate triangles (repeated index or zero area)"
        );
        report.degenerate_skipped += degenerate;
    }
    if triangles.is_empty() {
        return Ok(None);
    }

    // Drop vertices no kept triangle uses (they would only distort the bounds).
    let mut remap = vec![u32::MAX; n];
    for tri in &triangles {
        for &i in tri {
            remap[i as usize] = 0;
        }
    }
    let mut kept = 0u32;
    for r in remap.iter_mut().filter(|r| **r == 0) {
        *r = kept;
        kept += 1;
    }
    if (kept as usize) < n {
        for tri in &mut triangles {
            *tri = tri.map(|i| remap[i as usize]);
        }
    }
    let unused = n - kept as usize;
    let mut kept_from = vec![0u32; kept as usize];
    for (i, &r) in remap.iter().enumerate() {
        if r != u32::MAX {
            kept_from[r as usize] = i as u32;
        }
    }
    let (positions, file_normals, uvs, uvs1, file_tangents) = if unused > 0 {
        let k = kept as usize;
        (
            compact(positions, &remap, k),
            raw.normals.map(|v| compact(v, &remap, k)),
            raw.uvs.map(|v| compact(v, &remap, k)),
            raw.uvs1.map(|v| compact(v, &remap, k)),
            raw.tangents.map(|v| compact(v, &remap, k)),
        )
    } else {
        (positions, raw.normals, raw.uvs, raw.uvs1, raw.tangents)
    };
    if unused > 0 {
        tracing::info!(
            file = %path.display(),
            mesh = %raw.name,
            unused,
            "dropped vertices that no triangle uses"
        );
        report.unused_vertices_removed += unused;
    }
    let n = kept as usize;

    let normals = match file_normals {
        Some(file_normals) => {
            let valid: Vec<Option<Vec3>> = file_normals
                .iter()
                .map(|&nf| unit(normal_from_object * unit(nf)?))
                .collect();
            let repaired = valid.iter().filter(|v| v.is_none()).count();
            let normals = if repaired > 0 {
                tracing::warn!(
                    file = %path.display(),
                    mesh = %raw.name,
                    repaired,
                    "replaced zero-length or non-finite normals by angle-weighted normals"
                );
                repair_normals(&positions, &triangles, &valid)
            } else {
                valid.into_iter().flatten().collect()
            };
            report.normals_repaired += repaired;
            report.normals_from_file += n - repaired;
            normals
        }
        None => {
            report.normals_computed += n;
            angle_weighted_normals(&positions, &triangles)
        }
    };

    report.meshes += 1;
    report.vertices += n;
    report.triangles += triangles.len();
    // Tangents, where a normal texture needs them: the file's moved to world space, else
    // generated (super::tangents).
    let tangents = match &raw.textures.normal {
        Some(normal_texture) => {
            let set = if normal_texture.texcoord == 1 {
                uvs1.as_deref()
            } else {
                uvs.as_deref()
            };
            let moved: Option<Vec<Vec4>> = file_tangents.as_ref().and_then(|ts| {
                ts.iter()
                    .map(|&t| super::tangents::transform_tangent(t, linear))
                    .collect()
            });
            match (moved, set) {
                (Some(t), _) => {
                    report.tangents_from_file += n;
                    t
                }
                (None, Some(set)) => {
                    if file_tangents.is_some() {
                        report.unsupported(
                            "unusable tangents (zero-length or non-finite) in TANGENT",
                            1,
                            &format!("{}: all its tangents generated instead", raw.name),
                        );
                    }
                    let g = super::tangents::generate(&positions, &normals, set, &triangles)
                        .map_err(|e| SceneError::Material {
                            path: path.to_path_buf(),
                            mesh: raw.name.clone(),
                            material: raw
                                .material_name
                                .clone()
                                .unwrap_or_else(|| "(unnamed)".into()),
                            message: e.to_string(),
                        })?;
                    report.tangents_generated += n;
                    report_generated(report, &raw.name, &g);
                    g.tangents
                }
                // Checked above: a normal texture reads a set the mesh has.
                (None, None) => Vec::new(),
            }
        }
        None => Vec::new(),
    };

    let material_name = raw.material_name.clone();
    let mut mesh = Mesh::new(raw.name, positions, normals, triangles, raw.material);
    if let Some(uvs) = uvs {
        mesh.uvs = uvs;
    }
    if let Some(uvs1) = uvs1 {
        mesh.uvs1 = uvs1;
    }
    mesh.tangents = tangents;
    if !raw.textures.is_empty() {
        report.textured_meshes += 1;
    }
    mesh.textures = raw.textures;
    if let Err(message) = mesh.validate() {
        return Err(SceneError::Material {
            path: path.to_path_buf(),
            mesh: mesh.name,
            material: material_name.unwrap_or_else(|| "(unnamed)".into()),
            message,
        });
    }
    Ok(Some((mesh, kept_from)))
}

/// A [`SceneError::Material`] about `raw`'s mesh and material.
fn mesh_error(path: &Path, raw: &RawMesh, message: String) -> SceneError {
    SceneError::Material {
        path: path.to_path_buf(),
        mesh: raw.name.clone(),
        material: raw
            .material_name
            .clone()
            .unwrap_or_else(|| "(unnamed)".into()),
        message,
    }
}

/// Records in `report` what generating tangents for mesh `name` could not do well.
pub fn report_generated(report: &mut LoadReport, name: &str, g: &super::tangents::Generated) {
    report.unsupported(
        "vertices whose triangles disagree on the tangent handedness (a welded mirror seam)",
        g.mixed,
        &format!("{name}: the majority's handedness kept"),
    );
    report.unsupported(
        "vertices without a tangent (degenerate texture coordinates)",
        g.fallback,
        &format!("{name}: a tangent perpendicular to the normal used"),
    );
}

/// `v` reordered so that element `i` moves to `remap[i]`; elements with `remap[i] ==
/// u32::MAX` are dropped. `kept` is the number of the others.
fn compact<T: Copy + Default>(v: Vec<T>, remap: &[u32], kept: usize) -> Vec<T> {
    let mut out = vec![T::default(); kept];
    for (x, &r) in v.into_iter().zip(remap) {
        if r != u32::MAX {
            out[r as usize] = x;
        }
    }
    out
}

/// sRGB electro-optical transfer function: an encoded channel in [0, 1] to linear
/// (IEC 61966-2-1; the inverse of [`crate::tonemap::srgb_encode`]).
pub fn srgb_decode(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
