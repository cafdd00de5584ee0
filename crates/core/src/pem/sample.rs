//! Seamless bilinear cube sampling, the CPU twin of a hardware cube lookup within one level
//! (Vulkan always filters cube maps across face edges).

use super::pyramid::pad_source_index;
use crate::cube::{CubeMap, Face};
use crate::Rgb;
use glam::Vec3;

/// Calls `emit(index, weight)` for each texel of the seamless bilinear footprint of direction
/// `d` on a cube of face size `size` (indices in [`CubeMap::index`] order, weights summing to
/// 1, zero weights skipped).
///
/// The footprint is the 2×2 texels around the sample point `((a + 1)/2 · S − ½,
/// (b + 1)/2 · S − ½)` on the face hit ([`Face::from_direction`]). Texels past a face edge
/// are read from the neighbouring face as the filter's border is ([`super::pad_table`]);
/// where the footprint pokes past a cube corner, the missing texel is the mean of the three
/// texels that meet at that corner, so up to six texels are emitted.
pub fn seamless_bilinear_taps(size: usize, d: Vec3, mut emit: impl FnMut(u32, f32)) {
    let (face, a, b) = Face::from_direction(d);
    let r = size as f32;
    let fx = ((a + 1.0) * 0.5 * r - 0.5).clamp(-0.5, r - 0.5);
    let fy = ((b + 1.0) * 0.5 * r - 0.5).clamp(-0.5, r - 0.5);
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let s = size as i64;
    let inside = |v: i64| (0..s).contains(&v);
    for (dx, dy, w) in [
        (0, 0, (1.0 - tx) * (1.0 - ty)),
        (1, 0, tx * (1.0 - ty)),
        (0, 1, (1.0 - tx) * ty),
        (1, 1, tx * ty),
    ] {
        if w == 0.0 {
            continue;
        }
        let (x, y) = (x0 + dx, y0 + dy);
        if inside(x) || inside(y) {
            emit(pad_source_index(face, x, y, size), w);
        } else {
            let (cx, cy) = (x.clamp(0, s - 1), y.clamp(0, s - 1));
            for (px, py) in [(cx, cy), (x, cy), (cx, y)] {
                emit(pad_source_index(face, px, py, size), w / 3.0);
            }
        }
    }
}

/// Seamless bilinear value of `level` in direction `d` ([`seamless_bilinear_taps`]).
pub fn sample_bilinear_seamless(level: &CubeMap, d: Vec3) -> Rgb {
    let mut c = Rgb::ZERO;
    seamless_bilinear_taps(level.size, d, |i, w| c += w * level.data[i as usize]);
    c
}

/// Alias used by [`super::Pyramid::sample`].
pub(super) fn sample_level(level: &CubeMap, d: Vec3) -> Rgb {
    sample_bilinear_seamless(level, d)
}

/// The trilinear blend of a pyramid of `levels` levels at fractional level `lambda`:
/// `lambda` clamped to `[0, levels − 1]` (NaN reads level 0), `level(l)` (a bilinear lookup
/// in level `l`) at the two nearest levels, blended linearly, as a hardware
/// `textureSampleLevel` does. No level gives black.
pub(crate) fn trilinear(levels: usize, lambda: f32, level: impl Fn(usize) -> Rgb) -> Rgb {
    let Some(last) = levels.checked_sub(1) else {
        return Rgb::ZERO;
    };
    let lambda = if lambda.is_nan() {
        0.0
    } else {
        lambda.clamp(0.0, last as f32)
    };
    let l0 = (lambda.floor() as usize).min(last);
    let t = lambda - l0 as f32;
    let c0 = level(l0);
    if t == 0.0 || l0 == last {
        return c0;
    }
    c0.lerp(level(l0 + 1), t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sampling at a texel centre returns the texel exactly.
    #[test]
    fn texel_centres_return_the_texel() {
        let cube = CubeMap::from_fn(4, |f, x, y| Rgb::new(f.index() as f32, x as f32, y as f32));
        for face in Face::ALL {
            for y in 0..4 {
                for x in 0..4 {
                    let d = cube.texel_direction(face, x, y);
                    let v = sample_bilinear_seamless(&cube, d);
                    assert!((v - cube.get(face, x, y)).abs().max_element() < 1e-5);
                }
            }
        }
    }

    /// A function linear in the direction's components is reproduced within a face by
    /// bilinear interpolation in face coordinates only where it is linear in (a, b); a
    /// constant is reproduced everywhere, corners included (the weights sum to one).
    #[test]
    fn weights_sum_to_one_everywhere() {
        const SUM_TOL: f32 = 1e-6;
        for size in [1usize, 2, 5] {
            for &d in &[
                Vec3::new(1.0, 1.0, 1.0),
                Vec3::new(1.0, -0.999, 0.999),
                Vec3::new(0.2, 0.3, -1.0),
                Vec3::new(-1.0, 0.0, 0.98),
            ] {
                let mut sum = 0.0;
                seamless_bilinear_taps(size, d, |i, w| {
                    assert!((i as usize) < 6 * size * size);
                    sum += w;
                });
                assert!((sum - 1.0).abs() < SUM_TOL, "size {size} {d}");
            }
        }
    }

    /// Seamlessness: approaching an edge from both faces gives the same value, the mean of
    /// the two texels that meet there.
    #[test]
    fn edge_values_agree_from_both_sides() {
        let cube = CubeMap::from_fn(4, |f, x, y| Rgb::splat((f.index() * 16 + y * 4 + x) as f32));
        // The +Z / +X edge at b = 0.3: just inside +Z and just inside +X, `eps` from the edge.
        // The two texels meeting there differ by 67, and each side's sample point is
        // eps·S/2 = 2e-5 texels off the edge, so the two values may differ by 2 · 2e-5 · 67
        // ≈ 3e-3, plus f32 rounding of values ~40.
        const EDGE_TOL: f32 = 5e-3;
        let eps = 1e-5;
        let a = sample_bilinear_seamless(&cube, Vec3::new(1.0 - eps, -0.3, 1.0));
        let b = sample_bilinear_seamless(&cube, Vec3::new(1.0, -0.3, 1.0 - eps));
        assert!((a - b).abs().max_element() < EDGE_TOL, "{a} vs {b}");
    }

    /// At a cube corner the three faces agree, and give the mean of the three corner texels.
    #[test]
    fn corner_is_the_mean_of_three_texels() {
        let size = 4;
        let cube = CubeMap::from_fn(size, |f, x, y| {
            Rgb::splat((f.index() * 16 + y * 4 + x) as f32)
        });
        // Texels touching (1, 1, 1): +X (0, 0), +Y (3, 3), +Z (3, 0).
        let expect = (cube.get(Face::PosX, 0, 0).x
            + cube.get(Face::PosY, 3, 3).x
            + cube.get(Face::PosZ, 3, 0).x)
            / 3.0;
        let v = sample_bilinear_seamless(&cube, Vec3::ONE);
        assert!((v.x - expect).abs() < 1e-4, "{v} vs {expect}");
    }
}
