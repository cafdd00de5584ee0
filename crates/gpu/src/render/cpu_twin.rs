//! CPU twins of the renderer's shader arithmetic, for parity tests (docs/design.md: every GPU
//! kernel has a CPU twin).
//!
//! The trilinear, seamless cube-array lookup itself is
//! [`pemlight_core::pem::Pyramid::sample`] (the twin of `textureSampleLevel` on a cube map);
//! this module adds what `shade.wgsl` does around it — the two-sided normal, the reflected
//! direction, the sum over PEMs — the VSM test of `shade.wgsl`, and a brute-force ray cast
//! that finds the shading point of a pixel exactly as the rasteriser does (the camera ray of
//! [`Camera::ray`] through the pixel centre, barycentric interpolation of vertex normals).

use crate::context::GpuContext;
use crate::error::GpuError;
use crate::pem::GpuSparsePems;
use glam::Vec3;
use pemlight_core::pem::Pyramid;
use pemlight_core::scene::{Camera, Material, Mesh, Scene};
use pemlight_core::Rgb;

/// Chebyshev's one-sided bound with light-bleeding reduction, as `chebyshev` in `shade.wgsl`:
/// 1 where `z ≤ μ`; else `p = σ²/(σ² + (z − μ)²)`, `σ² = max(m₂ − μ², min_variance)`, and
/// the result is `clamp((p − bleed)/(1 − bleed), 0, 1)`.
pub fn chebyshev(moments: [f32; 2], z: f32, min_variance: f32, bleed: f32) -> f32 {
    let [mu, m2] = moments;
    if z <= mu {
        return 1.0;
    }
    let variance = (m2 - mu * mu).max(min_variance);
    let d = z - mu;
    let p = variance / (variance + d * d);
    ((p - bleed) / (1.0 - bleed)).clamp(0.0, 1.0)
}

/// What [`contact_visibility`] needs of a light besides its two moment lookups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    /// World-space depth range of the light's view (metres per unit of [0, 1] depth).
    pub depth_range: f32,
    /// Penumbra σ per metre of blocker-to-receiver distance (world units).
    pub slope: f32,
    /// World-space σ the fine moments were blurred with.
    pub sigma_fine: f32,
    /// World-space σ the wide moments were blurred with.
    pub sigma_wide: f32,
    /// Smallest variance of the test.
    pub min_variance: f32,
    /// Light-bleeding reduction.
    pub bleed: f32,
}

/// Mean depth of the blockers in a moments window, for a receiver at depth `z` behind the
/// window's mean: the window's unblocked fraction is estimated by Chebyshev's bound p (its
/// lit samples taken at the receiver's depth), so `μ = p·z + (1 − p)·z_b` gives
/// `z_b = (μ − p z)/(1 − p)` (Yang et al. 2010, variance soft shadow mapping). `None` when the
/// receiver is not behind the window's mean (no blocker seen).
pub fn blocker_depth(moments: [f32; 2], z: f32, min_variance: f32) -> Option<f32> {
    let [mu, m2] = moments;
    if z <= mu {
        return None;
    }
    let variance = (m2 - mu * mu).max(min_variance);
    let d = z - mu;
    let p = variance / (variance + d * d);
    Some(((mu - p * z) / (1.0 - p).max(1e-4)).min(z))
}

/// The contact-hardening visibility of `shade.wgsl`'s `contact_visibility`: the penumbra a
/// region's light can cast grows with the distance from the receiver to its blockers
/// (`σ = slope · d`), so the test blends the tests of the finely and the widely blurred
/// moments by where σ lies between their blurs. The blockers' depth comes from the wide
/// window (else the fine one); without a blocker the point is lit.
pub fn contact_visibility(fine: [f32; 2], wide: [f32; 2], z: f32, c: &ContactParams) -> f32 {
    let Some(zb) =
        blocker_depth(wide, z, c.min_variance).or_else(|| blocker_depth(fine, z, c.min_variance))
    else {
        return 1.0;
    };
    let sigma = (z - zb).max(0.0) * c.depth_range * c.slope;
    let span = (c.sigma_wide - c.sigma_fine).max(1e-9);
    let t = ((sigma - c.sigma_fine) / span).clamp(0.0, 1.0);
    let a = chebyshev(fine, z, c.min_variance, c.bleed);
    let b = chebyshev(wide, z, c.min_variance, c.bleed);
    a + t * (b - a)
}

/// The shading normal and reflected direction of `fs_shade`: `n` the interpolated `normal`,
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
    material: &Material,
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

/// The unshadowed regions method of `fs_shade` (`--shadows regions --no-visibility`):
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
    material: &Material,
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

/// CPU twin of `blur.wgsl`: the moments of a `size × size` depth map (rows from the top) at
/// MIP level `level` — each level texel the mean of `(z, z²)` over the `2^level` square of
/// depth texels under it — blurred along rows with the one-sided kernel `kx` (`w₀, w₁, …`),
/// then along columns with `ky`, taps beyond the edge repeating the edge texel; summed as the
/// shader sums, `w₀·c + Σ_k w_k·(c₋ₖ + c₊ₖ)` in f32.
pub fn blur_moments(
    depth: &[f32],
    size: usize,
    level: u32,
    kx: &[f32],
    ky: &[f32],
) -> Vec<[f32; 2]> {
    let f = 1usize << level;
    let n = size >> level;
    let mut m = vec![[0.0f32; 2]; n * n];
    for y in 0..n {
        for x in 0..n {
            let mut acc = [0.0f32; 2];
            for dy in 0..f {
                for dx in 0..f {
                    let z = depth[(y * f + dy) * size + x * f + dx];
                    acc[0] += z;
                    acc[1] += z * z;
                }
            }
            let area = (f * f) as f32;
            m[y * n + x] = [acc[0] / area, acc[1] / area];
        }
    }
    let blur = |src: &[[f32; 2]], w: &[f32], along_x: bool| {
        let at = |x: isize, y: isize| {
            let c = |v: isize| v.clamp(0, n as isize - 1) as usize;
            src[c(y) * n + c(x)]
        };
        let mut out = vec![[0.0f32; 2]; n * n];
        for y in 0..n as isize {
            for x in 0..n as isize {
                let c = at(x, y);
                let mut acc = [c[0] * w[0], c[1] * w[0]];
                for (k, &wk) in w.iter().enumerate().skip(1) {
                    let k = k as isize;
                    let (a, b) = if along_x {
                        (at(x - k, y), at(x + k, y))
                    } else {
                        (at(x, y - k), at(x, y + k))
                    };
                    acc[0] += (a[0] + b[0]) * wk;
                    acc[1] += (a[1] + b[1]) * wk;
                }
                out[y as usize * n + x as usize] = acc;
            }
        }
        out
    };
    let rows = blur(&m, kx, true);
    blur(&rows, ky, false)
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

    /// The bound: 1 in front of the mean, 1/(1 + k²) at k standard deviations behind it,
    /// and the bleeding reduction maps [bleed, 1] onto [0, 1].
    #[test]
    fn chebyshev_bound_known_values() {
        let (mu, sigma) = (0.4f32, 0.01f32);
        let m = [mu, sigma * sigma + mu * mu];
        assert_eq!(chebyshev(m, 0.3, 0.0, 0.0), 1.0);
        for k in [1.0f32, 2.0, 5.0] {
            let p = chebyshev(m, mu + k * sigma, 0.0, 0.0);
            assert!((p - 1.0 / (1.0 + k * k)).abs() < 1e-3, "k {k}: {p}");
        }
        // p = 0.5 at one σ; with bleed 0.2 it becomes (0.5 − 0.2)/0.8 = 0.375.
        let p = chebyshev(m, mu + sigma, 0.0, 0.2);
        assert!((p - 0.375).abs() < 1e-3, "{p}");
        // The variance floor applies where the moments say 0.
        let flat = [mu, mu * mu];
        let p = chebyshev(flat, mu + 0.001, 1e-6, 0.0);
        assert!((p - 1e-6 / (1e-6 + 1e-6)).abs() < 1e-3, "{p}");
    }

    /// Known values: one blocker at depth 0.2 covering half of a window over a receiver at
    /// 0.6 gives moments μ = 0.4, m₂ = (0.04 + 0.36)/2 = 0.2; Chebyshev's p =
    /// σ²/(σ² + (z−μ)²) = 0.04/(0.04 + 0.04) = ½, so z_b = (0.4 − 0.3)/0.5 = 0.2, the true
    /// depth. A receiver 0.4 in front of that blocker in a light of depth range 1 m and slope
    /// 0.5 has σ = 0.2 m: between fine (0.1) and wide (0.3) it takes half of each test.
    #[test]
    fn contact_visibility_known_values() {
        let b = blocker_depth([0.4, 0.2], 0.6, 1e-6).unwrap();
        assert!((b - 0.2).abs() < 1e-6, "{b}");
        assert_eq!(blocker_depth([0.5, 0.25], 0.4, 1e-6), None);
        let c = ContactParams {
            depth_range: 1.0,
            slope: 0.5,
            sigma_fine: 0.1,
            sigma_wide: 0.3,
            min_variance: 1e-6,
            bleed: 0.0,
        };
        let (fine, wide) = ([0.2, 0.04], [0.4, 0.2]);
        let v = contact_visibility(fine, wide, 0.6, &c);
        let expect = 0.5 * chebyshev(fine, 0.6, 1e-6, 0.0) + 0.5 * chebyshev(wide, 0.6, 1e-6, 0.0);
        assert!((v - expect).abs() < 1e-6, "{v} vs {expect}");
        // A blocker touching the receiver: σ → 0, the fine test alone (here fully shadowed).
        let touching = contact_visibility([0.59, 0.59 * 0.59], [0.595, 0.354], 0.6, &c);
        assert!(touching < 0.05, "{touching}");
        // Nothing in front: lit.
        assert_eq!(contact_visibility([0.7, 0.49], [0.7, 0.49], 0.6, &c), 1.0);
    }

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
        let m = Material::default();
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

    /// The blur twin on known input: a constant map stays constant at every level, and a
    /// step's moments are the mean of the box.
    #[test]
    fn blur_twin_known_answers() {
        let size = 8;
        let flat = vec![0.25f32; size * size];
        let w = [0.5f32, 0.2, 0.05];
        for level in 0..3 {
            for m in blur_moments(&flat, size, level, &w, &w) {
                assert!((m[0] - 0.25).abs() < 1e-6 && (m[1] - 0.0625).abs() < 1e-6);
            }
        }
        // Left half at depth 0, right half at 1; level 1 without blur: the 2×2 means.
        let step: Vec<f32> = (0..size * size)
            .map(|i| if i % size >= 4 { 1.0 } else { 0.0 })
            .collect();
        let m = blur_moments(&step, size, 1, &[1.0], &[1.0]);
        assert_eq!(m.len(), 16);
        assert_eq!(m[1], [0.0, 0.0]);
        assert_eq!(m[2], [1.0, 1.0]);
        // With a kernel along x, the texel left of the step sees w₁ of the right side.
        let m = blur_moments(&step, size, 1, &[0.6, 0.2], &[1.0]);
        assert!((m[1][0] - 0.2).abs() < 1e-6, "{:?}", m[1]);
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
