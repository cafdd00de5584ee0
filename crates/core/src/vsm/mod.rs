//! Variance shadow maps (docs/design.md, the shading model's visibility): the maths that the
//! renderer's `render/shade/visibility.wgsl` and `blur.wgsl` run on the GPU, as CPU twins for the parity tests and as the reference of what
//! each step means.
//!
//! A light's map holds the moments `(z, z²)` of the depth seen from the light, averaged by the
//! MIP level and the blur over a window; a receiver at depth `z` behind the window's mean is
//! lit by at most Chebyshev's one-sided bound ([`chebyshev`], Donnelly and Lauritzen 2006),
//! with light-bleeding reduction. Contact hardening ([`contact_visibility`]) estimates the
//! blockers' mean depth from the same moments ([`blocker_depth`], Yang et al. 2010) and blends
//! a fine and a wide blur by the penumbra that distance casts. [`blur_moments`] is the twin of
//! the moment pyramid and separable blur of `blur.wgsl`.
//!
//! The planning half says how each light's map is made: the penumbra a region can cast
//! ([`penumbra_sigma`], [`penumbra_slope`]), the MIP level and Gaussian its moments are
//! blurred with there ([`blur_level`], [`gaussian_half_kernel`]) and the view fitted and
//! snapped to that level's texels ([`fit_snapped`]); [`atlas`] packs the maps' tiles and
//! [`plan`] sizes the maps for a device and plans each frame's. The GPU crate's
//! `render::shadow` runs it and explains the choices.

pub mod atlas;
pub mod plan;

use crate::scene::settings::ShadowFormat;
use crate::scene::Aabb;
use crate::shadow_fit::{fit_light, FitGrid, FitMesh, Hexahedron, ShadowFit};
use glam::Vec3;

/// Chebyshev's one-sided bound with light-bleeding reduction, as `chebyshev` in `visibility.wgsl`:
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

/// The contact-hardening visibility of `visibility` in `visibility.wgsl`: the penumbra a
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

/// The largest blur radius in texels of the light's level (`MAX_RADIUS` in `blur.wgsl`,
/// which sizes its workgroup memory by it).
pub const MAX_BLUR_RADIUS: u32 = 32;
/// The largest Gaussian σ, in texels of its level, that a light is blurred with at a level
/// finer than its coarsest allowed one ([`blur_level`]): its kernel then has at most
/// `⌈3 · 2⌉ = 6` taps a side. A light sent to level k > 0 has σ > 1 texel of that level,
/// and the level's box prefilter has a variance below 1/12 of a level texel², so it carries
/// under 1/12 ≈ 8 % of the total: the kernel stays close to a Gaussian (the bilinear lookup
/// of the shading pass smooths it further).
pub const BLUR_LEVEL_SIGMA: f32 = 2.0;
/// The smallest edge in texels of the level a light's moments are kept at.
pub const MIN_LEVEL_SIZE: u32 = 8;
/// σ, in depth texels of the full map, of the fine moments that contact-hardening shadows
/// blend with the wide ones (`pemlight_gpu::render::shadow`, "Contact hardening"): just enough to smooth the
/// texel staircase.
pub const FINE_SIGMA_TEXELS: f32 = 0.75;
/// The window of a light's map reaches this many σ of its widest blur past the casters'
/// shadows (a Gaussian's tail beyond 3σ holds 0.1 % of its weight).
pub const BLUR_REACH_SIGMAS: f32 = 3.0;
/// Typical occluder–receiver distance as a fraction of the occluders' diagonal (`pemlight_gpu::render::shadow`).
pub const OCCLUDER_DISTANCE_FRACTION: f32 = 0.1;
/// Largest cap half-angle used for the penumbra, in degrees (`pemlight_gpu::render::shadow`).
pub const MAX_CAP_ANGLE_DEG: f64 = 75.0;
/// Receiver depth bias of the VSM test, in units of the light's [0, 1] depth range: one
/// part in a thousand of the scene's depth extent along the light.
pub const DEPTH_BIAS: f32 = 1e-3;

/// The smallest variance of the VSM test (`σ²` in [0, 1]-depth units) for `format`: a
/// standard deviation of 10⁻³ of the depth range in `f32`; in half precision the moments
/// carry an error of about 2⁻¹¹ each, so `m₂ − μ²` is only good to about 10⁻³, and the floor
/// is set there to keep lit surfaces from shadowing themselves.
pub fn min_variance(format: ShadowFormat) -> f32 {
    match format {
        ShadowFormat::Rg32f => 1e-6,
        ShadowFormat::Rg16f => 1e-3,
    }
}

/// The level a light's moments are kept at and the Gaussian σ (texels of that level, per
/// axis) that blurs them there ([`blur_level`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlurLevel {
    /// MIP level of the moments.
    pub level: u32,
    /// σ along x and y in texels of the level.
    pub sigma: [f32; 2],
}

/// Number of MIP levels of a moments map of `map_size` texels: down to [`MIN_LEVEL_SIZE`]
/// (one level for smaller maps), and only levels that divide the map exactly (a level-k texel
/// covers exactly `2^k` depth texels, so the levels cover the same window).
pub fn moment_levels(map_size: u32) -> u32 {
    if map_size < 2 * MIN_LEVEL_SIZE {
        return 1;
    }
    let by_size = (map_size / MIN_LEVEL_SIZE).ilog2();
    1 + by_size.min(map_size.trailing_zeros())
}

/// The level for a Gaussian of `sigma` depth texels per axis on a map of `map_size` texels
/// (`pemlight_gpu::render::shadow`): the finest level k with `max σ / 2^k ≤ BLUR_LEVEL_SIGMA` (at most the
/// coarsest of [`moment_levels`]), and the σ at that level that keeps the total variance —
/// the level's box prefilter, `(4^k − 1)/12`, plus the Gaussian — equal to σ² per axis.
pub fn blur_level(sigma: [f32; 2], map_size: u32) -> BlurLevel {
    let finite = |s: f32| if s.is_finite() { s.max(0.0) } else { 0.0 };
    let widest = finite(sigma[0]).max(finite(sigma[1]));
    let coarsest = moment_levels(map_size) - 1;
    let mut level = 0;
    while level < coarsest && widest / (1u32 << level) as f32 > BLUR_LEVEL_SIGMA {
        level += 1;
    }
    blur_at_level(sigma, level, 0)
}

/// Variance, in full-map texels², of the box prefilter of moments kept at `level` and made
/// from depth rendered at level `depth` (≤ `level`; 0: the full map size): a level texel is
/// the mean of `2^(level − depth)`² depth texels spaced `2^depth` apart, so
/// `(4^level − 4^depth)/12`.
fn box_variance(level: u32, depth: u32) -> f32 {
    let scale = (1u32 << level) as f32;
    let fine = (1u32 << depth.min(level)) as f32;
    (scale * scale - fine * fine) / 12.0
}

/// The Gaussian σ (texels of `level`, per axis) that blurs moments kept at `level`, made
/// from depth rendered at level `depth` (≤ `level`), to a total of `sigma` full-map texels:
/// the rest of σ² after the box prefilter's `box_variance`, none when the box alone is
/// wider. A budget that cannot pay for finer moments sets a level coarser than
/// [`blur_level`]'s (`atlas::plan_frame`).
pub fn blur_at_level(sigma: [f32; 2], level: u32, depth: u32) -> BlurLevel {
    let finite = |s: f32| if s.is_finite() { s.max(0.0) } else { 0.0 };
    let scale = (1u32 << level) as f32;
    let boxed = box_variance(level, depth);
    BlurLevel {
        level,
        sigma: sigma.map(|s| {
            let s = finite(s);
            (s * s - boxed).max(0.0).sqrt() / scale
        }),
    }
}

impl BlurLevel {
    /// The σ per axis in full-map texels that the moments end up blurred with, made from
    /// depth at level `depth`: the Gaussian's and the box prefilter's variances added
    /// ([`blur_at_level`]). At least the σ asked for, more when the level's box is wider.
    pub fn total_sigma(&self, depth: u32) -> [f32; 2] {
        let scale = (1u32 << self.level) as f32;
        let fine = (1u32 << depth.min(self.level)) as f32;
        let box_variance = (scale * scale - fine * fine) / 12.0;
        self.sigma
            .map(|s| ((s * scale).powi(2) + box_variance).sqrt())
    }
}

/// Bilinear moments of a tile of `size`² texels (rows from the top) at light-clip position
/// `(x, y)` ∈ [−1, 1]², texel centres at integers, clamped to the tile: the twin of
/// `moments_at` in `visibility.wgsl`.
pub fn moments_at(tile: &[[f32; 2]], size: u32, x: f32, y: f32) -> [f32; 2] {
    let n = size as f32;
    let st = [(x + 1.0) * 0.5 * n - 0.5, (1.0 - y) * 0.5 * n - 0.5];
    let s0 = st.map(f32::floor);
    let t = [st[0] - s0[0], st[1] - s0[1]];
    let hi = size as i32 - 1;
    let a = s0.map(|v| (v as i32).clamp(0, hi) as usize);
    let b = s0.map(|v| (v as i32 + 1).clamp(0, hi) as usize);
    let at = |x: usize, y: usize| tile[y * size as usize + x];
    // WGSL's mix(p, q, t) = p (1 − t) + q t.
    let mix = |p: [f32; 2], q: [f32; 2], t: f32| {
        [p[0] * (1.0 - t) + q[0] * t, p[1] * (1.0 - t) + q[1] * t]
    };
    mix(
        mix(at(a[0], a[1]), at(b[0], a[1]), t[0]),
        mix(at(a[0], b[1]), at(b[0], b[1]), t[0]),
        t[1],
    )
}

/// The view of a light whose penumbra has a σ of `sigma` metres, fitted to a map of
/// `map_size` texels (`pemlight_core::shadow_fit`, "Stability"): fitted once on the grid of
/// single texels to find the MIP level its blur reads ([`blur_level`]), then, when that
/// level is coarser than 0, again with the corner snapped to that level's texels. The second
/// fit's window can only be larger (its slack is a cell, not a texel), so its own level is
/// the same or finer, and the corner lies on the grid of every level the shading reads.
pub fn fit_snapped(
    direction: Vec3,
    meshes: &[FitMesh],
    frustum: Option<&Hexahedron>,
    map_size: u32,
    sigma: f32,
) -> ShadowFit {
    let first = fit_on_level(direction, meshes, frustum, map_size, sigma, 0);
    let texel = first.extent / map_size as f32;
    let level = blur_level([sigma / texel.x, sigma / texel.y], map_size).level;
    if level == 0 {
        return first;
    }
    fit_on_level(direction, meshes, frustum, map_size, sigma, level)
}

/// The view of a light whose penumbra has a σ of `sigma` metres, its corner snapped to the
/// texels of MIP level `level` of a map of `map_size` texels (level 0: single texels).
pub fn fit_on_level(
    direction: Vec3,
    meshes: &[FitMesh],
    frustum: Option<&Hexahedron>,
    map_size: u32,
    sigma: f32,
    level: u32,
) -> ShadowFit {
    let grid = FitGrid {
        map_size,
        snap_texels: 1 << level,
    };
    fit_light(direction, meshes, frustum, grid, BLUR_REACH_SIGMAS * sigma)
}

/// Angular radius α of the spherical cap of solid angle `solid_angle` (steradians):
/// `acos(1 − Ω/2π)`, clamped to [0, π].
pub fn cap_half_angle(solid_angle: f64) -> f64 {
    (1.0 - solid_angle / std::f64::consts::TAU)
        .clamp(-1.0, 1.0)
        .acos()
}

/// World-space standard deviation of the penumbra blur of a region of `solid_angle`
/// steradians cast by occluders of `bounds` (`pemlight_gpu::render::shadow`):
/// `σ = blur_scale · OCCLUDER_DISTANCE_FRACTION · |diagonal| · tan(min(α, 75°)) / 2`.
pub fn penumbra_sigma(solid_angle: f64, bounds: Aabb, blur_scale: f32) -> f32 {
    let alpha = cap_half_angle(solid_angle).min(MAX_CAP_ANGLE_DEG.to_radians());
    let d = OCCLUDER_DISTANCE_FRACTION as f64 * bounds.extent().length() as f64;
    (blur_scale as f64 * d * alpha.tan() / 2.0) as f32
}

/// Penumbra σ per metre of blocker-to-receiver distance of a region of `solid_angle`
/// steradians: `blur_scale · tan(min(α, 75°)) / 2` ([`penumbra_sigma`] without the typical
/// distance).
pub fn penumbra_slope(solid_angle: f64, blur_scale: f32) -> f32 {
    let alpha = cap_half_angle(solid_angle).min(MAX_CAP_ANGLE_DEG.to_radians());
    (blur_scale as f64 * alpha.tan() / 2.0) as f32
}

/// The one-sided weights `w[0..=r]` of a Gaussian of `sigma` texels, `r = min(⌈3σ⌉,
/// MAX_BLUR_RADIUS)`, normalised so that `w₀ + 2 Σ_{k≥1} w_k = 1`; `[1]` (no blur) for
/// `σ < 1/3` texel or a non-finite σ.
pub fn gaussian_half_kernel(sigma: f32) -> Vec<f32> {
    if !(sigma.is_finite() && sigma >= 1.0 / 3.0) {
        return vec![1.0];
    }
    let r = ((3.0 * sigma).ceil() as u32).min(MAX_BLUR_RADIUS);
    let w: Vec<f64> = (0..=r)
        .map(|k| (-(k as f64).powi(2) / (2.0 * (sigma as f64).powi(2))).exp())
        .collect();
    let total = w[0] + 2.0 * w[1..].iter().sum::<f64>();
    w.iter().map(|x| (x / total) as f32).collect()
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

    /// α of a hemisphere is 90°, of the whole sphere 180°, of a small cap ≈ √(Ω/π).
    #[test]
    fn cap_angle_inverts_the_cap_area() {
        use std::f64::consts::{FRAC_PI_2, PI};
        assert!((cap_half_angle(2.0 * PI) - FRAC_PI_2).abs() < 1e-12);
        assert!((cap_half_angle(4.0 * PI) - PI).abs() < 1e-12);
        let omega = 1e-4;
        assert!((cap_half_angle(omega) / (omega / PI).sqrt() - 1.0).abs() < 1e-4);
        // Round trip through the cap area 2π(1 − cos α).
        for alpha in [0.1f64, 0.7, 1.3] {
            let omega = 2.0 * PI * (1.0 - alpha.cos());
            assert!((cap_half_angle(omega) - alpha).abs() < 1e-12);
        }
    }

    /// The penumbra σ follows the documented formula and grows with the solid angle.
    #[test]
    fn penumbra_follows_the_formula() {
        let b = Aabb {
            min: Vec3::new(-1.0, -2.0, -0.5),
            max: Vec3::new(3.0, 1.0, 0.5),
        };
        let omega = 0.2f64;
        let alpha = cap_half_angle(omega);
        let expect = 0.1 * b.extent().length() as f64 * alpha.tan() / 2.0;
        assert!((penumbra_sigma(omega, b, 1.0) as f64 - expect).abs() < 1e-6 * expect);
        assert!((penumbra_sigma(omega, b, 2.0) as f64 - 2.0 * expect).abs() < 2e-6 * expect);
        assert!(penumbra_sigma(0.05, b, 1.0) < penumbra_sigma(0.5, b, 1.0));
        // A region bigger than a hemisphere is capped, not negative or infinite.
        let big = penumbra_sigma(3.0 * std::f64::consts::PI, b, 1.0);
        let cap = 0.1 * b.extent().length() * (MAX_CAP_ANGLE_DEG.to_radians() as f32).tan() / 2.0;
        assert!((big - cap).abs() < 1e-5 * cap, "{big} vs {cap}");
    }

    /// Kernel weights: normalised, symmetric by construction, radius ⌈3σ⌉ capped, and
    /// variance σ² within the truncation error (truncation at 3σ removes 0.3 % of the mass
    /// in the tails, which lowers the variance by about 3 % of σ²).
    #[test]
    fn gaussian_kernel_is_normalised_with_the_right_spread() {
        const VARIANCE_TOL: f64 = 0.04;
        assert_eq!(gaussian_half_kernel(0.0), vec![1.0]);
        assert_eq!(gaussian_half_kernel(f32::NAN), vec![1.0]);
        for sigma in [0.5f32, 2.0, 7.3] {
            let w = gaussian_half_kernel(sigma);
            assert_eq!(w.len() as u32 - 1, (3.0 * sigma).ceil() as u32);
            let total: f64 = w[0] as f64 + 2.0 * w[1..].iter().map(|&x| x as f64).sum::<f64>();
            assert!((total - 1.0).abs() < 1e-6);
            let var: f64 = 2.0
                * w.iter()
                    .enumerate()
                    .map(|(k, &x)| (k * k) as f64 * x as f64)
                    .sum::<f64>();
            let s2 = (sigma as f64).powi(2);
            if sigma >= 2.0 {
                assert!(
                    (var / s2 - 1.0).abs() < VARIANCE_TOL,
                    "σ {sigma}: {var} vs {s2}"
                );
            }
        }
        assert_eq!(
            gaussian_half_kernel(1000.0).len() as u32,
            MAX_BLUR_RADIUS + 1
        );
    }

    /// Levels go down to MIN_LEVEL_SIZE and only where the map divides exactly.
    #[test]
    fn moment_levels_divide_the_map() {
        assert_eq!(moment_levels(512), 7); // 512 … 8
        assert_eq!(moment_levels(64), 4); // 64, 32, 16, 8
        assert_eq!(moment_levels(600), 4); // 600 = 8 · 75: 600, 300, 150, 75
        assert_eq!(moment_levels(16), 2);
        assert_eq!(moment_levels(15), 1);
        assert_eq!(moment_levels(8), 1);
    }

    /// The level keeps σ at most BLUR_LEVEL_SIGMA texels (unless at the coarsest level), and
    /// box prefilter plus Gaussian have exactly the variance asked for.
    #[test]
    fn blur_level_keeps_the_variance() {
        assert_eq!(
            blur_level([1.0, 1.5], 512),
            BlurLevel {
                level: 0,
                sigma: [1.0, 1.5]
            }
        );
        for sigma in [4.5f32, 10.0, 33.0, 100.0] {
            let b = blur_level([sigma, 0.5 * sigma], 512);
            let f = (1u32 << b.level) as f32;
            assert!(b.level > 0);
            assert!(b.sigma[0] <= BLUR_LEVEL_SIGMA, "{sigma}: {b:?}");
            assert!(
                sigma / f * 2.0 > BLUR_LEVEL_SIGMA,
                "{sigma}: a finer level would do"
            );
            let total = (b.sigma[0] * f).powi(2) + (f * f - 1.0) / 12.0;
            assert!(
                (total / (sigma * sigma) - 1.0).abs() < 1e-5,
                "{sigma}: {total}"
            );
        }
        // The coarsest level of a 64² map is 3 (8²); beyond it σ just grows.
        let b = blur_level([1000.0, 0.0], 64);
        assert_eq!(b.level, 3);
        assert!(b.sigma[0] > 100.0 && b.sigma[1] == 0.0);
        // A σ smaller than the box's own spread blurs no further.
        assert_eq!(
            blur_level([0.0, f32::NAN], 64),
            BlurLevel {
                level: 0,
                sigma: [0.0, 0.0]
            }
        );
    }

    #[test]
    fn moments_at_interpolates_inside_and_clamps_to_the_tile() {
        // A 4² tile whose texel (x, y) holds (x, 10 y): the texel centres lie at
        // clip x = −1 + (2x + 1)/4, clip y = 1 − (2y + 1)/4.
        let tile: Vec<[f32; 2]> = (0..16)
            .map(|k| [(k % 4) as f32, 10.0 * (k / 4) as f32])
            .collect();
        let centre = |x: f32, y: f32| (-1.0 + (2.0 * x + 1.0) / 4.0, 1.0 - (2.0 * y + 1.0) / 4.0);
        let (x, y) = centre(2.0, 1.0);
        assert_eq!(moments_at(&tile, 4, x, y), [2.0, 10.0]);
        // Halfway between texels (1, 2) and (2, 3): the mean of the four around it.
        let (x, y) = centre(1.5, 2.5);
        assert_eq!(moments_at(&tile, 4, x, y), [1.5, 25.0]);
        // Beyond the tile's corner texels it repeats them; it never reads past the tile.
        assert_eq!(moments_at(&tile, 4, -1.0, 1.0), [0.0, 0.0]);
        assert_eq!(moments_at(&tile, 4, 1.0, -1.0), [3.0, 30.0]);
    }
}
