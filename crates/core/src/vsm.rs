//! Variance shadow maps (docs/design.md, the shading model's visibility): the maths that `shade.wgsl` and
//! `blur.wgsl` run on the GPU, as CPU twins for the parity tests and as the reference of what
//! each step means.
//!
//! A light's map holds the moments `(z, z²)` of the depth seen from the light, averaged by the
//! MIP level and the blur over a window; a receiver at depth `z` behind the window's mean is
//! lit by at most Chebyshev's one-sided bound ([`chebyshev`], Donnelly and Lauritzen 2006),
//! with light-bleeding reduction. Contact hardening ([`contact_visibility`]) estimates the
//! blockers' mean depth from the same moments ([`blocker_depth`], Yang et al. 2010) and blends
//! a fine and a wide blur by the penumbra that distance casts. [`blur_moments`] is the twin of
//! the moment pyramid and separable blur of `blur.wgsl`.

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
}
