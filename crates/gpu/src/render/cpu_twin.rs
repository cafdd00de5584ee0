//! CPU twins of the renderer's shader arithmetic, for parity tests (docs/design.md: every GPU
//! kernel has a CPU twin).
//!
//! The trilinear, seamless cube-array lookup itself is
//! [`pemlight_core::pem::Pyramid::sample`] (the twin of `textureSampleLevel` on a cube map);
//! this module adds what the shading parts (`render/shade/`) do around it — the two-sided
//! normal and the reflected direction (`surface.wgsl`), the sum over PEMs (`pem_sum.wgsl`),
//! the regions method unshadowed (`regions.wgsl`) — and a brute-force ray cast
//! that finds the shading point of a pixel exactly as the rasteriser does (the camera ray of
//! [`Camera::ray`] through the pixel centre, barycentric interpolation of vertex normals).
//! The variance-shadow-map maths and the blur's twin are in [`pemlight_core::vsm`].

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::pem::GpuSparsePems;
use glam::Vec3;
use pemlight_core::pem::Pyramid;
use pemlight_core::scene::{Camera, Mesh, Phong, Scene};
use pemlight_core::Rgb;

/// The shading normal and reflected direction of `surface_at` (`shade/surface.wgsl`): `n` the interpolated `normal`,
/// normalised, on the side of the triangle (geometric normal `ng`, either winding) that the
/// viewer sees ([`pemlight_core::scene::two_sided_normal`]), and
/// `r = reflect(−v, n) = 2(n·v)n − v`.
pub fn shading_frame(normal: Vec3, ng: Vec3, v: Vec3) -> (Vec3, Vec3) {
    let n = pemlight_core::scene::two_sided_normal(normal.normalize(), ng, v);
    (n, 2.0 * n.dot(v) * n - v)
}

/// The geometric normal of the triangle `hit` lies on (unit, as wound).
pub fn geometric_normal(mesh: &Mesh, hit: &Hit) -> Vec3 {
    let [p0, p1, p2] = mesh.indices[hit.triangle].map(|i| mesh.positions[i as usize]);
    (p1 - p0).cross(p2 - p0).normalize_or_zero()
}

/// The unshadowed PEM sum of `fs_shade` (`--shadows none`) at a surface point with
/// interpolated `normal`, unit view direction `v` (towards the eye), albedo `kd`:
/// `kd · Σ_i PEM_i(n, λ₀) + ks · Σ_i PEM_i(r, λ_g)`, with `pems` the unscaled pyramids.
#[allow(clippy::too_many_arguments)]
pub fn shade_unshadowed(
    pems: &[Pyramid],
    normal: Vec3,
    ng: Vec3,
    v: Vec3,
    kd: Rgb,
    material: &Phong,
    diffuse_level: f32,
    glossy_level: f32,
) -> Rgb {
    let (n, r) = shading_frame(normal, ng, v);
    let mut diffuse = Rgb::ZERO;
    let mut glossy = Rgb::ZERO;
    for p in pems {
        diffuse += p.sample(n, diffuse_level);
        glossy += p.sample(r, glossy_level);
    }
    kd * diffuse + material.ks * glossy
}

/// The unshadowed regions method of `shade/regions.wgsl` (`--shadows regions --no-visibility`):
/// `kd · Σ_i D_i(n) + ks · H_s(n·r) U_s(r) · Σ_i w_i / Σ_i w_i` (module docs of
/// [`pemlight_core::regions`]), or for a lobe wide enough `ks · Σ_i G_i` from the regions'
/// moments ([`pemlight_core::regions::glossy::moment_glossy`]), with `prefiltered` the material's `U_s` (unused for the
/// mirror, which reads `env` along r), `horizon` its table of `H_s` and `pems` the unscaled
/// pyramids for the shares.
#[allow(clippy::too_many_arguments)]
pub fn shade_regions_unshadowed(
    regions: &[pemlight_core::regions::RegionLight],
    pems: &[Pyramid],
    prefiltered: &pemlight_core::CubeMap,
    horizon: &pemlight_core::model::HorizonTable,
    env: &pemlight_core::CubeMap,
    normal: Vec3,
    ng: Vec3,
    v: Vec3,
    kd: Rgb,
    material: &Phong,
    glossy_level: f32,
) -> Rgb {
    use pemlight_core::model::Lobe;
    use pemlight_core::regions::glossy::{shared_glossy, Share};
    let (n, r) = shading_frame(normal, ng, v);
    let terms: Vec<_> = regions
        .iter()
        .map(|reg| pemlight_core::regions::region_terms(reg, n))
        .collect();
    let diffuse: Rgb = terms.iter().map(|t| t.diffuse).sum();
    let mut glossy = Rgb::ZERO;
    let lobe = Lobe::from_gloss(material.gloss);
    if material.ks.max_element() > 0.0
        && super::regions::glossy_kind(lobe, true) == super::regions::GLOSSY_MOMENT
    {
        let s = material
            .phong_exponent()
            .min(super::shade::MAX_PHONG_EXPONENT);
        glossy = regions
            .iter()
            .map(|reg| pemlight_core::regions::glossy::moment_glossy(reg, n, r, s))
            .sum();
    } else if material.ks.max_element() > 0.0 {
        let (u, horizon) = match lobe {
            Lobe::Mirror => (env.sample_nearest(r), 1.0),
            Lobe::Phong { .. } => (
                pemlight_core::env::sample_cube_seamless(prefiltered, r),
                horizon.lookup(n.dot(r)),
            ),
        };
        let shares = pems
            .iter()
            .zip(regions.iter().zip(&terms))
            .map(|(p, (reg, t))| Share {
                visibility: 1.0,
                above: t.above,
                weight: p.sample(r, glossy_level),
                mean_radiance: reg.mean_radiance,
            });
        glossy = shared_glossy(u, horizon, shares);
    }
    kd * diffuse + material.ks * glossy
}

/// What the glTF regions method needs of the environment for its twin
/// ([`shade_gltf_regions_unshadowed`]).
pub struct GltfLighting<'a> {
    /// The regions.
    pub regions: &'a [pemlight_core::regions::RegionLight],
    /// The unscaled PEM pyramids (the shares).
    pub pems: &'a [Pyramid],
    /// The environment (the mirror's texels).
    pub env: &'a pemlight_core::CubeMap,
    /// The GGX ladder.
    pub ggx: &'a pemlight_core::regions::ggx::GgxCube,
    /// The PEM level of the shares per roughness node ([`crate::render::Lighting::ggx_levels`]).
    pub share_levels: &'a [f32],
}

/// The glTF regions method of `shade_gltf_regions` (`shade/regions.wgsl`) with every
/// visibility 1, at a point of interpolated `normal` (the normal texture already applied),
/// geometric normal `ng`, view `v`, for the material there (`point` with its occlusion `ao`
/// and emission): [`pemlight_core::regions::pbr`]'s sums over the regions, the shares read
/// at the level of the point's roughness, finished and occluded, plus the emission.
pub fn shade_gltf_regions_unshadowed(
    l: &GltfLighting<'_>,
    normal: Vec3,
    ng: Vec3,
    v: Vec3,
    point: pemlight_core::model::pbr::PbrPoint,
    ao: f32,
    emissive: Rgb,
) -> Rgb {
    use pemlight_core::regions::pbr::{PbrPixel, PbrRegion, PbrSums};
    let (n, r) = shading_frame(normal, ng, v);
    let tables = pemlight_core::model::tables::albedo_tables();
    let px = PbrPixel::new(n, v, point, l.regions.len(), tables);
    let level = pemlight_core::model::tables::lookup_row(l.share_levels, point.roughness);
    let shares = px.wide < 1.0;
    let mut sums = PbrSums::default();
    for (reg, pem) in l.regions.iter().zip(l.pems) {
        sums.add(
            &px,
            &PbrRegion {
                terms: pemlight_core::regions::region_terms(reg, n),
                direction: reg.direction,
                weight: if shares {
                    pem.sample(r, level)
                } else {
                    Rgb::ZERO
                },
                mean_radiance: reg.mean_radiance,
                solid_angle: reg.solid_angle,
                visibility: 1.0,
            },
            tables,
        );
    }
    let lobe = l.ggx.sample(l.env, r, point.roughness);
    sums.finish(&px, lobe).occluded(ao) + emissive
}

/// Reads every level of every PEM of `pems` back from the device as unscaled dense
/// pyramids, for
/// [`shade_unshadowed`].
pub fn read_pyramids(ctx: &GpuContext, pems: &GpuSparsePems) -> Result<Vec<Pyramid>, GpuError> {
    pems.read_pyramids(ctx)
}

/// A ray–triangle hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Mesh index in the scene.
    pub mesh: usize,
    /// Triangle index in the mesh.
    pub triangle: usize,
    /// Barycentric coordinates of vertices 1 and 2 (vertex 0 has `1 − b1 − b2`).
    pub b1: f32,
    /// See `b1`.
    pub b2: f32,
    /// Distance along the unit ray.
    pub t: f32,
}

/// The nearest hit of the ray `origin + t·dir` (t > 0) with any triangle of `scene`, by
/// Möller–Trumbore over every triangle (brute force: for a handful of test pixels).
pub fn cast(scene: &Scene, origin: Vec3, dir: Vec3) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    for (mi, mesh) in scene.meshes.iter().enumerate() {
        for (ti, tri) in mesh.indices.iter().enumerate() {
            let [p0, p1, p2] = tri.map(|i| mesh.positions[i as usize]);
            let e1 = p1 - p0;
            let e2 = p2 - p0;
            let pv = dir.cross(e2);
            let det = e1.dot(pv);
            if det.abs() < 1e-12 {
                continue;
            }
            let inv = 1.0 / det;
            let tv = origin - p0;
            let b1 = tv.dot(pv) * inv;
            if !(0.0..=1.0).contains(&b1) {
                continue;
            }
            let qv = tv.cross(e1);
            let b2 = dir.dot(qv) * inv;
            if b2 < 0.0 || b1 + b2 > 1.0 {
                continue;
            }
            let t = e2.dot(qv) * inv;
            if t > 0.0 && best.is_none_or(|h| t < h.t) {
                best = Some(Hit {
                    mesh: mi,
                    triangle: ti,
                    b1,
                    b2,
                    t,
                });
            }
        }
    }
    best
}

/// The interpolated position and (unnormalised) vertex normal at `hit`.
pub fn surface_at(mesh: &Mesh, hit: &Hit) -> (Vec3, Vec3) {
    let [i0, i1, i2] = mesh.indices[hit.triangle].map(|i| i as usize);
    let b0 = 1.0 - hit.b1 - hit.b2;
    let p = b0 * mesh.positions[i0] + hit.b1 * mesh.positions[i1] + hit.b2 * mesh.positions[i2];
    let n = b0 * mesh.normals[i0] + hit.b1 * mesh.normals[i1] + hit.b2 * mesh.normals[i2];
    (p, n)
}

/// The primary ray of pixel `(i, j)`: [`Camera::ray`] through its centre.
pub fn pixel_ray(camera: &Camera, i: u32, j: u32) -> (Vec3, Vec3) {
    camera.ray(i as f32 + 0.5, j as f32 + 0.5)
}

/// Whether the 2×2 bilinear footprint of direction `d` on a level of `size` texels stays
/// inside one face (no texel read across an edge): the face coordinates are at least half a
/// texel from the border. Parity tests use it to tell exact lookups from seam ones.
pub fn footprint_inside_face(d: Vec3, size: usize) -> bool {
    let (_, a, b) = pemlight_core::Face::from_direction(d);
    let margin = 1.0 - 1.0 / size as f32;
    a.abs() <= margin && b.abs() <= margin
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shading_frame_flips_towards_the_viewer() {
        let v = Vec3::new(0.0, 0.6, 0.8);
        let (n, r) = shading_frame(-Vec3::Y * 2.0, Vec3::Y, v);
        assert_eq!(n, Vec3::Y);
        assert!((r - Vec3::new(0.0, 0.6, -0.8)).length() < 1e-6);
    }

    /// A ray hits the nearer of two quads, at the right point and barycentrics.
    #[test]
    fn cast_finds_the_nearest_triangle() {
        use super::super::fixtures::quad;
        let m = pemlight_core::scene::Material::default();
        let scene = Scene::new(
            vec![quad(0.0, 0.0, 0.0, 1.0, m), quad(0.0, 1.0, 0.0, 1.0, m)],
            Camera {
                origin: Vec3::new(0.0, 3.0, 0.0),
                target: Vec3::ZERO,
                up: Vec3::Z,
                fov_y_deg: 30.0,
                width: 4,
                height: 4,
            },
            Default::default(),
        );
        let hit = cast(&scene, Vec3::new(0.25, 3.0, 0.5), -Vec3::Y).unwrap();
        assert_eq!(hit.mesh, 1);
        assert!((hit.t - 2.0).abs() < 1e-6);
        let (p, n) = surface_at(&scene.meshes[1], &hit);
        assert!((p - Vec3::new(0.25, 1.0, 0.5)).length() < 1e-6);
        assert!((n - Vec3::Y).length() < 1e-6);
        assert!(cast(&scene, Vec3::new(5.0, 3.0, 0.0), -Vec3::Y).is_none());
    }

    #[test]
    fn footprint_test_marks_the_border_half_texel() {
        // Face +Z, size 4: texel centres at ±0.25, ±0.75; the footprint leaves the face past
        // the outermost centre.
        assert!(footprint_inside_face(Vec3::new(0.7, 0.0, 1.0), 4));
        assert!(!footprint_inside_face(Vec3::new(0.8, 0.0, 1.0), 4));
        assert!(!footprint_inside_face(Vec3::new(0.1, 0.1, 1.0), 1));
    }
}
