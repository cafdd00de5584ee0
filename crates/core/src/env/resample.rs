//! Area-correct resampling between equirectangular images and cube maps.
//!
//! A target texel is given the mean radiance over its solid angle, estimated by a `k × k`
//! stratified grid of sub-samples over the texel, each a bilinear sample of the source and
//! each weighted by its solid-angle density (`(1 + a² + b²)^{−3/2}` on a cube face,
//! `docs/design.md`; `sin θ` on an equirectangular image). `k` is at least 2 and large enough that
//! neighbouring sub-samples are no more than half a source texel apart (see
//! [`supersampling`]), so every source texel contributes and none is skipped, and the
//! power `Σ L·Ω` of the map is kept up to the bilinear reconstruction error.
//!
//! **Cost bounded by the output.** `k` grows with the ratio of target to source texel size,
//! so a source far finer than the target (a 32768 × 32 image read into 256² faces: `k = 82`,
//! 2.6·10⁹ samples) would cost the product of both sizes. A source more than twice as fine
//! as the target needs is therefore first box-filtered, area-weighted and power-preserving,
//! to the finest size the target can use ([`equirect_source_size`],
//! [`cube_source_size`]): one pass over the source texels, after which `k` is at most 6 (an
//! equirectangular source) or 9 (a cube), whatever the input. Every resampling here costs
//! `O(source texels + k_max² · target texels)`; [`equirect_to_cube_cost`] and
//! [`resample_cube_cost`] give the figures. Sources within those sizes are read directly, as
//! before the bound existed, so ordinary maps give the same texels bit for bit.
//!
//! Rotation about +Y follows [`crate::cube::rotate_y`]: a map rotated by θ shows at
//! `R(θ)·d` what the original shows at `d`, so a target direction `d` reads the source at
//! `R(−θ)·d` ([`source_from_target`]).

use crate::cube::{equirect_direction, equirect_uv, texel_centre};
use crate::image_io::RgbImage;
use crate::{CubeMap, Face, Rgb};
use glam::{Quat, Vec3};
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

/// Smallest angular edge of a texel on a cube face of `size`, in radians: at a face corner
/// the edge of length `2/R` in face coordinates subtends `(2/R)·√(1+b²)/(1+a²+b²)`, i.e.
/// `(2/R)·√2/3` at `a = b = 1`.
pub fn cube_texel_min_angle(size: usize) -> f64 {
    2.0 / size as f64 * std::f64::consts::SQRT_2 / 3.0
}

/// Largest angular edge of a texel on a cube face of `size`, in radians: `2/R` at the face
/// centre.
pub fn cube_texel_max_angle(size: usize) -> f64 {
    2.0 / size as f64
}

/// Sub-samples per axis for a target texel spanning `target_texel` radians over a source
/// whose texels span `source_texel` radians: `⌈2·target/source⌉`, at least 2, so that
/// sub-samples are at most half a source texel apart. One per source texel would already
/// reach every source texel, but the bilinear tent of a lone bright texel (a sun) sampled
/// at one point per texel is integrated with a phase-dependent error of several percent
/// (park.hdr lost 3.5 % of its power at 32² faces); at two per texel the midpoint-rule error
/// of the tent falls to ≤ s²/2 per axis for spacing s in texels, and under 1 % for real
/// suns of a few hundred texels.
pub fn supersampling(target_texel: f64, source_texel: f64) -> usize {
    let k = (2.0 * target_texel / source_texel).ceil();
    if k.is_finite() && k > 2.0 {
        k as usize
    } else {
        2
    }
}

/// The largest equirectangular source [`equirect_to_cube`] reads directly for faces of
/// `face_size` R: `min(W, 8R) × min(H, 4R)`. At 8R × 4R a source texel spans `π/(4R)` =
/// 0.785/R radians, less than the smallest cube texel (`(2/R)·√2/3` = 0.943/R at a face
/// corner, [`cube_texel_min_angle`]), so the box filter to that size removes only detail
/// that no cube texel can hold, and [`supersampling`] then gives `k ≤ ⌈2·(2/R)/(0.785/R)⌉ = 6`.
pub fn equirect_source_size(width: usize, height: usize, face_size: usize) -> (usize, usize) {
    (
        width.min(face_size.saturating_mul(8)).max(1),
        height.min(face_size.saturating_mul(4)).max(1),
    )
}

/// The largest face size [`resample_cube`] reads directly for target faces of `face_size` R:
/// `min(S, 2R)`. A source face of 2R has corner texels of `(1/R)·√2/3` radians, and
/// [`supersampling`] of the largest target texel against it gives `k ≤ ⌈4·3/√2⌉ = 9`.
pub fn cube_source_size(size: usize, face_size: usize) -> usize {
    size.min(face_size.saturating_mul(2)).max(1)
}

/// The work of one resampling: how many source texels the box filter reads (0 when the
/// source is read directly), the size it filters to, the sub-samples per axis `k`, and the
/// bilinear samples taken, `6R²·k²`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ResampleCost {
    /// Source texels read by the box filter (0: no filter).
    pub filtered_texels: usize,
    /// The source size sampled: `(width, height)`, or `(S, S)` for a cube face.
    pub sampled_size: (usize, usize),
    /// Sub-samples per axis and target texel.
    pub k: usize,
    /// Bilinear samples of the source in all.
    pub samples: usize,
}

/// The work [`equirect_to_cube`] does for a `width × height` source and faces of
/// `face_size` (module docs): at most `width·height` texels filtered and `36·6R²` samples.
pub fn equirect_to_cube_cost(width: usize, height: usize, face_size: usize) -> ResampleCost {
    let (w, h) = equirect_source_size(width, height, face_size);
    let source = (TAU / w as f64).min(PI / h as f64);
    let k = supersampling(cube_texel_max_angle(face_size.max(1)), source);
    ResampleCost {
        filtered_texels: if (w, h) == (width, height) {
            0
        } else {
            width.saturating_mul(height)
        },
        sampled_size: (w, h),
        k,
        samples: 6usize
            .saturating_mul(face_size.saturating_mul(face_size))
            .saturating_mul(k * k),
    }
}

/// The work [`resample_cube`] does for source faces of `size` and target faces of
/// `face_size` (module docs): at most `6·size²` texels filtered and `81·6R²` samples.
pub fn resample_cube_cost(size: usize, face_size: usize) -> ResampleCost {
    let s = cube_source_size(size, face_size);
    let k = supersampling(
        cube_texel_max_angle(face_size.max(1)),
        cube_texel_min_angle(s),
    );
    ResampleCost {
        filtered_texels: if s == size {
            0
        } else {
            6usize.saturating_mul(size.saturating_mul(size))
        },
        sampled_size: (s, s),
        k,
        samples: 6usize
            .saturating_mul(face_size.saturating_mul(face_size))
            .saturating_mul(k * k),
    }
}

/// The pieces of a box filter from `from` cells to `to ≤ from` cells along one axis: for
/// each target cell, `(source cell, overlap)` with the overlap in units of `1/(from·to)` of
/// the axis (a source cell is `to` units long, a target cell `from`), so the overlaps of a
/// target cell sum to `from` and those of a source cell to `to`, exactly.
fn box_pieces(from: usize, to: usize) -> Vec<Vec<(usize, usize)>> {
    (0..to)
        .map(|t| {
            let (lo, hi) = (t * from, (t + 1) * from);
            (lo / to..hi.div_ceil(to))
                .filter_map(|i| {
                    let overlap = hi.min((i + 1) * to).saturating_sub(lo.max(i * to));
                    (overlap > 0).then_some((i, overlap))
                })
                .collect()
        })
        .collect()
}

/// `img` box-filtered to `width × height` (each at most the source's), area-weighted: a
/// column's texels by their overlap, a row's by the solid angle `cos θ₀ − cos θ₁` of the
/// band of latitude they share, so the map's power `Σ L·Ω` is kept exactly (up to
/// rounding). Costs one pass over the source's texels and one over `width × height`.
fn box_filter_equirect(img: &RgbImage, width: usize, height: usize) -> RgbImage {
    let columns = box_pieces(img.width, width);
    let scale = 1.0 / img.width as f64;
    let mut narrow = RgbImage::filled(width, img.height, Rgb::ZERO);
    narrow
        .data
        .par_chunks_mut(width)
        .zip(img.data.par_chunks(img.width))
        .for_each(|(out, row)| {
            for (o, pieces) in out.iter_mut().zip(&columns) {
                let mut sum = glam::DVec3::ZERO;
                for &(i, w) in pieces {
                    sum += row[i].as_dvec3() * w as f64;
                }
                *o = (sum * scale).as_vec3();
            }
        });
    let rows = box_pieces(img.height, height);
    let units = (img.height * height) as f64;
    let band =
        |lo: usize, hi: usize| (PI * lo as f64 / units).cos() - (PI * hi as f64 / units).cos();
    let mut out = RgbImage::filled(width, height, Rgb::ZERO);
    out.data
        .par_chunks_mut(width)
        .zip(&rows)
        .enumerate()
        .for_each(|(t, (line, pieces))| {
            // The solid-angle weight of each piece: its band of latitude.
            let lo = t * img.height;
            let weights: Vec<(usize, f64)> = pieces
                .iter()
                .map(|&(j, w)| {
                    let start = lo.max(j * height);
                    (j, band(start, start + w))
                })
                .collect();
            let total: f64 = weights.iter().map(|w| w.1).sum();
            let mut sum = vec![glam::DVec3::ZERO; width];
            for &(j, w) in &weights {
                let source = &narrow.data[j * width..(j + 1) * width];
                for (acc, c) in sum.iter_mut().zip(source) {
                    *acc += c.as_dvec3() * w;
                }
            }
            for (o, acc) in line.iter_mut().zip(&sum) {
                *o = if total > 0.0 {
                    (*acc / total).as_vec3()
                } else {
                    Rgb::ZERO
                };
            }
        });
    out
}

/// `src` box-filtered to faces of `size ≤ src.size`, each target texel the mean of the
/// source texels it overlaps weighted by their exact solid angle times the overlapping
/// fraction of their area (exactly power-preserving when `size` divides `src.size`, to
/// second order in the texel size otherwise). Costs `O(6·(src.size + size)²)`.
fn box_filter_cube(src: &CubeMap, size: usize) -> CubeMap {
    let pieces = box_pieces(src.size, size);
    let omega = crate::cube::face_solid_angles(src.size);
    let s = src.size;
    let mut out = CubeMap::filled(size, Rgb::ZERO);
    out.data
        .par_chunks_mut(size)
        .enumerate()
        .for_each(|(row, texels)| {
            let face = Face::ALL[row / size];
            let y = row % size;
            let face_data = src.face(face);
            for (x, texel) in texels.iter_mut().enumerate() {
                let mut sum = glam::DVec3::ZERO;
                let mut weight = 0.0f64;
                for &(sy, wy) in &pieces[y] {
                    for &(sx, wx) in &pieces[x] {
                        let w = omega[sy * s + sx] * (wx * wy) as f64;
                        sum += face_data[sy * s + sx].as_dvec3() * w;
                        weight += w;
                    }
                }
                *texel = if weight > 0.0 {
                    (sum / weight).as_vec3()
                } else {
                    Rgb::ZERO
                };
            }
        });
    out
}

/// The rotation that takes a direction of the rotated (target) map to the direction of the
/// unrotated (source) map that it shows: `R(−θ)`, the inverse of
/// [`crate::cube::rotate_y`]`(·, θ)`.
pub fn source_from_target(rotate_deg: f32) -> Quat {
    Quat::from_rotation_y(-rotate_deg.to_radians())
}

/// Bilinear sample of an equirectangular image in unit direction `d` (`docs/design.md`'s
/// convention, texel centres at `(i + ½)/W`, `(j + ½)/H`), wrapping in `u` and clamping in
/// `v` (the rows nearest the poles are held). An empty image gives black.
pub fn sample_equirect_bilinear(img: &RgbImage, d: Vec3) -> Rgb {
    if img.width == 0 || img.height == 0 {
        return Rgb::ZERO;
    }
    let (u, v) = equirect_uv(d);
    let (w, h) = (img.width, img.height);
    let fx = u * w as f32 - 0.5;
    let fy = (v * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
    let x0f = fx.floor();
    let tx = fx - x0f;
    let x0 = (x0f as i64).rem_euclid(w as i64) as usize;
    let x1 = (x0 + 1) % w;
    let y0 = (fy.floor() as usize).min(h - 1);
    let y1 = (y0 + 1).min(h - 1);
    let ty = fy - y0 as f32;
    let top = img.get(x0, y0).lerp(img.get(x1, y0), tx);
    let bottom = img.get(x0, y1).lerp(img.get(x1, y1), tx);
    top.lerp(bottom, ty)
}

/// Texel `(x, y)` of `face`, where `x` and `y` may lie one texel outside the face (−1 or
/// `size`). A virtual texel outside in one axis is read from the neighbouring face, as the
/// texel holding the direction through the virtual texel's centre; one outside in both
/// axes (beyond a cube corner, where no texel exists) is the mean of the three texels that
/// meet at the corner, so that all three faces agree on the corner's value.
fn texel_or_neighbour(cube: &CubeMap, face: Face, x: i64, y: i64) -> Rgb {
    let r = cube.size as i64;
    let inside = |i: i64| (0..r).contains(&i);
    let across = |x: i64, y: i64| {
        let a = 2.0 * (x as f32 + 0.5) / r as f32 - 1.0;
        let b = 2.0 * (y as f32 + 0.5) / r as f32 - 1.0;
        cube.sample_nearest(face.direction(a, b))
    };
    match (inside(x), inside(y)) {
        (true, true) => cube.get(face, x as usize, y as usize),
        (false, false) => {
            let (xi, yi) = (x.clamp(0, r - 1), y.clamp(0, r - 1));
            (cube.get(face, xi as usize, yi as usize) + across(x, yi) + across(xi, y)) / 3.0
        }
        _ => across(x, y),
    }
}

/// Bilinear value of `cube` in direction `d`, interpolating between texel centres and,
/// within half a texel of a face edge, with the adjacent texel of the neighbouring face
/// (seamless filtering, as Vulkan's cube sampling does). [`CubeMap::sample_bilinear`]
/// instead holds the border texel there, an error of half a texel times the radiance
/// gradient that shows as seams along the cube's edges in resampled maps.
pub fn sample_cube_seamless(cube: &CubeMap, d: Vec3) -> Rgb {
    if cube.size == 0 {
        return Rgb::ZERO;
    }
    let (face, a, b) = Face::from_direction(d);
    let r = cube.size as f32;
    let fx = (a + 1.0) * 0.5 * r - 0.5;
    let fy = (b + 1.0) * 0.5 * r - 0.5;
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let top =
        texel_or_neighbour(cube, face, x0, y0).lerp(texel_or_neighbour(cube, face, x0 + 1, y0), tx);
    let bottom = texel_or_neighbour(cube, face, x0, y0 + 1)
        .lerp(texel_or_neighbour(cube, face, x0 + 1, y0 + 1), tx);
    top.lerp(bottom, ty)
}

/// Fills every texel of `cube` with the solid-angle-weighted mean of `radiance` over a
/// `k × k` stratified grid of sub-samples (module docs); rows in parallel.
pub(super) fn fill_cube_supersampled(
    cube: &mut CubeMap,
    k: impl Fn(Face, usize, usize) -> usize + Sync,
    radiance: impl Fn(Vec3) -> Rgb + Sync,
) {
    let size = cube.size;
    if size == 0 {
        return;
    }
    let r = size as f32;
    cube.data
        .par_chunks_mut(size)
        .enumerate()
        .for_each(|(row, texels)| {
            let face = Face::ALL[row / size];
            let y = row % size;
            for (x, texel) in texels.iter_mut().enumerate() {
                let k = k(face, x, y).max(1);
                let step = 1.0 / k as f32;
                let mut sum = Vec3::ZERO;
                let mut weight = 0.0f32;
                for j in 0..k {
                    let b = 2.0 * (y as f32 + (j as f32 + 0.5) * step) / r - 1.0;
                    for i in 0..k {
                        let a = 2.0 * (x as f32 + (i as f32 + 0.5) * step) / r - 1.0;
                        let q = 1.0 + a * a + b * b;
                        let w = 1.0 / (q * q.sqrt());
                        sum += w * radiance(face.direction(a, b).normalize());
                        weight += w;
                    }
                }
                *texel = sum / weight;
            }
        });
}

/// Resamples an equirectangular map to a cube map of `face_size`, rotated by `rotate_deg`
/// about +Y ([`crate::cube::rotate_y`] semantics) and multiplied by `scale`.
///
/// Area-correct: each cube texel averages `k²` bilinear samples of `img` (module docs), with
/// `k` from [`supersampling`] of the largest cube texel (`2/R` at a face centre) against the
/// equirectangular texel `min(2π/W, π/H)` (its size at the equator; towards the poles the
/// image oversamples the sphere in `u`, so its content there is smooth along a row). An
/// empty image or a face size of 0 gives a black (or empty) cube.
///
/// Cost: a source larger than [`equirect_source_size`] (8R × 4R) is first box-filtered to
/// it, one pass over its texels; then at most 36 samples per cube texel
/// ([`equirect_to_cube_cost`]).
pub fn equirect_to_cube(img: &RgbImage, face_size: usize, rotate_deg: f32, scale: f32) -> CubeMap {
    let mut cube = CubeMap::filled(face_size, Rgb::ZERO);
    if img.width == 0
        || img.height == 0
        || face_size == 0
        || img.data.len() != img.width * img.height
    {
        return cube;
    }
    let (w, h) = equirect_source_size(img.width, img.height, face_size);
    let filtered;
    let img = if (w, h) == (img.width, img.height) {
        img
    } else {
        filtered = box_filter_equirect(img, w, h);
        &filtered
    };
    let source = (TAU / img.width as f64).min(PI / img.height as f64);
    let k = supersampling(cube_texel_max_angle(face_size), source);
    let q = source_from_target(rotate_deg);
    fill_cube_supersampled(
        &mut cube,
        |_, _, _| k,
        |d| scale * sample_equirect_bilinear(img, q * d),
    );
    cube
}

/// Resamples a cube map to another of `face_size`, rotated by `rotate_deg` about +Y and
/// multiplied by `scale` (for rotating, rescaling or resizing a face-folder input).
///
/// Area-correct like [`equirect_to_cube`], with seamless bilinear samples of `src`
/// ([`sample_cube_seamless`]) and `k` from [`supersampling`] of
/// the largest target texel against the smallest source texel ([`cube_texel_min_angle`]).
///
/// Cost: source faces larger than [`cube_source_size`] (2R) are first box-filtered to it,
/// one pass over their texels; then at most 81 samples per target texel
/// ([`resample_cube_cost`]).
pub fn resample_cube(src: &CubeMap, face_size: usize, rotate_deg: f32, scale: f32) -> CubeMap {
    let mut cube = CubeMap::filled(face_size, Rgb::ZERO);
    if src.size == 0 || face_size == 0 || src.data.len() != 6 * src.size * src.size {
        return cube;
    }
    let s = cube_source_size(src.size, face_size);
    let filtered;
    let src = if s == src.size {
        src
    } else {
        filtered = box_filter_cube(src, s);
        &filtered
    };
    let k = supersampling(
        cube_texel_max_angle(face_size),
        cube_texel_min_angle(src.size),
    );
    let q = source_from_target(rotate_deg);
    fill_cube_supersampled(
        &mut cube,
        |_, _, _| k,
        |d| scale * sample_cube_seamless(src, q * d),
    );
    cube
}

/// Resamples a cube map to an equirectangular image of `width × height` (`docs/design.md`'s
/// convention), for viewing and for tools that want a lat-long map.
///
/// Area-correct: each pixel averages a `k × k` stratified grid over its `(u, v)` rectangle,
/// weighted by `sin θ` (the solid-angle density of the lat-long parametrisation), of
/// seamless bilinear cube samples ([`sample_cube_seamless`]); per axis, `kx` from
/// [`supersampling`] of the pixel's width `2π/W` and `ky` of its height `π/H` against the
/// smallest cube texel (the same `k` for both when pixels are square). A zero size gives an
/// empty image.
///
/// Cost: `W·H·kx·ky` samples, about `W·H·(2 + 13.4·S/W)·(2 + 6.7·S/H)` for faces of `S`: the
/// output plus a few samples per cube texel, never the product of the two (one `k` for both
/// axes from the larger of the two would make a 10⁶ × 1 image cost 10⁶ times a face).
pub fn cube_to_equirect(cube: &CubeMap, width: usize, height: usize) -> RgbImage {
    let mut out = RgbImage::filled(width, height, Rgb::ZERO);
    if width == 0 || height == 0 || cube.size == 0 {
        return out;
    }
    let (kx, ky) = cube_to_equirect_k(cube.size, width, height);
    let (step_x, step_y) = (1.0 / kx as f32, 1.0 / ky as f32);
    let (w, h) = (width as f32, height as f32);
    out.data
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let mut sum = Vec3::ZERO;
                let mut weight = 0.0f32;
                for j in 0..ky {
                    let v = (y as f32 + (j as f32 + 0.5) * step_y) / h;
                    let s = (std::f32::consts::PI * v).sin();
                    for i in 0..kx {
                        let u = (x as f32 + (i as f32 + 0.5) * step_x) / w;
                        sum += s * sample_cube_seamless(cube, equirect_direction(u, v));
                        weight += s;
                    }
                }
                *px = sum / weight;
            }
        });
    out
}

/// The sub-samples per axis `(kx, ky)` of [`cube_to_equirect`] from faces of `size` to a
/// `width × height` image.
pub fn cube_to_equirect_k(size: usize, width: usize, height: usize) -> (usize, usize) {
    let texel = cube_texel_min_angle(size.max(1));
    (
        supersampling(TAU / width.max(1) as f64, texel),
        supersampling(PI / height.max(1) as f64, texel),
    )
}

/// Face coordinates `(a, b)` of the centre of texel `(x, y)` on a face of `size`.
#[inline]
pub(super) fn texel_centre_ab(x: usize, y: usize, size: usize) -> (f32, f32) {
    (texel_centre(x, size), texel_centre(y, size))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::rotate_y;

    /// `L(d) = (1 + 0.5 x + 0.25 y², 1 + 0.3 z, 1 − 0.2 y)`: smooth, strictly positive, and
    /// each channel oriented along a different axis, so a swapped or mirrored axis shows.
    fn smooth(d: Vec3) -> Rgb {
        Rgb::new(
            1.0 + 0.5 * d.x + 0.25 * d.y * d.y,
            1.0 + 0.3 * d.z,
            1.0 - 0.2 * d.y,
        )
    }

    /// An equirect image whose pixels are `f` at the pixel-centre directions.
    fn equirect_of(width: usize, height: usize, f: impl Fn(Vec3) -> Rgb) -> RgbImage {
        let mut img = RgbImage::filled(width, height, Rgb::ZERO);
        for y in 0..height {
            for x in 0..width {
                let d = equirect_direction(
                    (x as f32 + 0.5) / width as f32,
                    (y as f32 + 0.5) / height as f32,
                );
                *img.get_mut(x, y) = f(d);
            }
        }
        img
    }

    /// Power-weighted mean direction of a cube map (luminance weights, exact solid angles).
    fn centroid(cube: &CubeMap) -> Vec3 {
        let sa = crate::cube::face_solid_angles(cube.size);
        let mut sum = Vec3::ZERO;
        for face in Face::ALL {
            for y in 0..cube.size {
                for x in 0..cube.size {
                    let w =
                        crate::cube::luminance(cube.get(face, x, y)) * sa[y * cube.size + x] as f32;
                    sum += w * cube.texel_direction(face, x, y);
                }
            }
        }
        sum.normalize()
    }

    /// The face holding most of a cube map's power.
    fn brightest_face(cube: &CubeMap) -> Face {
        let mut best = (Face::PosX, -1.0f32);
        for face in Face::ALL {
            let s: f32 = cube.face(face).iter().map(|c| c.x + c.y + c.z).sum();
            if s > best.1 {
                best = (face, s);
            }
        }
        best.0
    }

    /// A black equirect with a bright square patch of `2 × 2` pixels centred on `(u, v)`.
    fn patch(width: usize, height: usize, u: f32, v: f32) -> RgbImage {
        let mut img = RgbImage::filled(width, height, Rgb::ZERO);
        let cx = (u * width as f32).round() as i64;
        let cy = (v * height as f32).round() as i64;
        for dy in -1..1 {
            for dx in -1..1 {
                let x = (cx + dx).rem_euclid(width as i64) as usize;
                let y = (cy + dy).clamp(0, height as i64 - 1) as usize;
                *img.get_mut(x, y) = Rgb::splat(100.0);
            }
        }
        img
    }

    /// Angle between unit vectors, radians.
    fn angle(a: Vec3, b: Vec3) -> f32 {
        a.dot(b).clamp(-1.0, 1.0).acos()
    }

    /// Where a 2×2-pixel patch on a 64×32 map may land: within one source pixel
    /// (2π/64 ≈ 0.098 rad) of the stated direction; a face swap or mirrored axis misses by
    /// ≥ π/2, a half-pixel offset of the mapping by 0.05 rad, which stays inside.
    const PATCH_TOL_RAD: f32 = 0.1;

    /// Mirror-symmetric texels of a centred patch differ only by f32 rounding of mirrored
    /// sub-sample positions (relative 1e-6 per sample); a one-sub-sample shift of the grid
    /// would change them by ≥ 1/k² ≈ 10 %.
    const SYMMETRY_REL_TOL: f32 = 1e-3;

    #[test]
    fn equirect_patches_land_on_the_faces_design_names() {
        let cases = [
            (0.25, 0.5, Face::PosX, Vec3::X),
            (0.0, 0.5, Face::NegZ, -Vec3::Z),
            (0.5, 0.5, Face::PosZ, Vec3::Z),
            (0.75, 0.5, Face::NegX, -Vec3::X),
        ];
        for (u, v, face, dir) in cases {
            let cube = equirect_to_cube(&patch(64, 32, u, v), 8, 0.0, 1.0);
            assert_eq!(brightest_face(&cube), face, "u = {u}");
            let c = centroid(&cube);
            assert!(angle(c, dir) < PATCH_TOL_RAD, "u = {u}: centroid {c}");
            // The patch is centred on the face, so it lights the four central texels equally.
            let centre = cube.get(face, 3, 3);
            assert!(centre.x > 0.0);
            for (x, y) in [(4, 3), (3, 4), (4, 4)] {
                let diff = (cube.get(face, x, y) - centre).length();
                assert!(
                    diff < SYMMETRY_REL_TOL * centre.length(),
                    "u = {u}: {x},{y}"
                );
            }
        }
        // A bright top row lands on +Y only.
        let mut img = RgbImage::filled(64, 32, Rgb::ZERO);
        for x in 0..64 {
            *img.get_mut(x, 0) = Rgb::ONE;
        }
        let cube = equirect_to_cube(&img, 8, 0.0, 1.0);
        for face in Face::ALL {
            let s: f32 = cube.face(face).iter().map(|c| c.x).sum();
            assert_eq!(s > 0.0, face == Face::PosY, "{face:?}: {s}");
        }
        assert!(angle(centroid(&cube), Vec3::Y) < 1e-3);
    }

    #[test]
    fn rotation_by_90_degrees_moves_plus_z_to_plus_x() {
        let img = patch(64, 32, 0.5, 0.5);
        let cube = equirect_to_cube(&img, 8, 90.0, 1.0);
        assert_eq!(brightest_face(&cube), Face::PosX);
        assert!(angle(centroid(&cube), Vec3::X) < PATCH_TOL_RAD);
        // The sampling rotation is the inverse of `rotate_y`.
        for d in [Vec3::X, Vec3::new(0.3, 0.5, -0.8).normalize()] {
            let back = source_from_target(37.0) * rotate_y(d, 37.0);
            assert!((back - d).length() < 1e-6);
        }
    }

    #[test]
    fn cube_to_equirect_puts_plus_x_at_u_quarter() {
        let mut cube = CubeMap::filled(8, Rgb::ZERO);
        for (x, y) in [(3, 3), (4, 3), (3, 4), (4, 4)] {
            *cube.get_mut(Face::PosX, x, y) = Rgb::ONE;
        }
        let img = cube_to_equirect(&cube, 64, 32);
        let (mut best, mut at) = (0.0, (0, 0));
        for y in 0..32 {
            for x in 0..64 {
                if img.get(x, y).x > best {
                    best = img.get(x, y).x;
                    at = (x, y);
                }
            }
        }
        // u = 0.25, v = 0.5 is the corner between pixels 15/16 and rows 15/16.
        assert!(
            (15..=16).contains(&at.0) && (15..=16).contains(&at.1),
            "{at:?}"
        );
    }

    /// Round trip on the smooth map: each resampling step is a box filter over a texel plus
    /// a bilinear reconstruction, errors of about `(1/12 + 1/8)·M·h²` for second derivatives
    /// `M ≤ 1` of `smooth` (per rad², from its coefficients) and texel size h ≤ 2/R =
    /// 0.0625 rad at R = 32 (the 256-wide equirect texel, 0.025 rad, adds less): about
    /// 1e-3 per step, 2e-3 for both, on radiance ≈ 1; the tolerance allows 2× for the
    /// gnomonic distortion of the faces. A half-texel misplacement of either mapping costs
    /// `0.5·h·|∇L| ≈ 0.016`, and clamp-to-edge sampling at face borders (instead of
    /// [`sample_cube_seamless`]) 5e-3 along the cube's edges: both outside it.
    const ROUND_TRIP_TOL: f32 = 4e-3;

    #[test]
    fn equirect_cube_equirect_round_trip_is_close() {
        let (w, h) = (256, 128);
        let img = equirect_of(w, h, smooth);
        let back = cube_to_equirect(&equirect_to_cube(&img, 32, 0.0, 1.0), w, h);
        let mut worst = 0.0f32;
        for (a, b) in img.data.iter().zip(&back.data) {
            worst = worst.max((*a - *b).abs().max_element());
        }
        assert!(worst < ROUND_TRIP_TOL, "max abs error {worst}");
    }

    /// `∫ (A + B·max(0, d·s)⁴) dω = 4πA + 2πB/5`. Box filtering keeps the integral and the
    /// cube's power uses exact texel solid angles, so what remains is the bilinear
    /// reconstruction of the 256×128 point samples, `≈ h²/12 · L''` with h = 0.025 rad and
    /// `L'' ≤ 4B = 12` per rad² at the lobe's peak: ≤ 6e-4 of the local radiance, and less
    /// of the total; the equirect quadrature with `sin θ` weights errs by O(h²) ≈ 1e-4.
    const POWER_REL_TOL: f64 = 2e-3;

    #[test]
    fn cube_power_matches_the_integral_of_the_equirect_map() {
        let (a, b) = (0.2f32, 3.0f32);
        let s = Vec3::new(0.4, 0.5, -0.6).normalize();
        let img = equirect_of(256, 128, |d| Rgb::splat(a + b * d.dot(s).max(0.0).powi(4)));
        let analytic = 4.0 * PI * a as f64 + TAU * b as f64 / 5.0;
        // The sin θ-weighted sum over the equirect image.
        let (w, h) = (img.width, img.height);
        let mut equirect_power = 0.0f64;
        for y in 0..h {
            let theta = PI * (y as f64 + 0.5) / h as f64;
            let d_omega = (TAU / w as f64) * (PI / h as f64) * theta.sin();
            for x in 0..w {
                equirect_power += img.get(x, y).x as f64 * d_omega;
            }
        }
        assert!(
            (equirect_power / analytic - 1.0).abs() < POWER_REL_TOL,
            "equirect {equirect_power} vs {analytic}"
        );
        for rotate in [0.0, 33.0] {
            let cube = equirect_to_cube(&img, 32, rotate, 2.0);
            let p = cube.total_power()[0];
            assert!(
                (p / (2.0 * equirect_power) - 1.0).abs() < POWER_REL_TOL,
                "rotate {rotate}: cube {p} vs 2 × {equirect_power}"
            );
        }
    }

    /// A single bright source texel spreads over the target texels it overlaps, and
    /// downsampling keeps its power up to the sampling of its bilinear tent: 32² → 8² takes
    /// k = 17 sub-samples per target texel, s = 0.235 source texels apart, and the midpoint
    /// rule on a tent (slope jumps 1, 2, 1) errs by at most s²/2 = 2.8 % per axis, 5.6 % for
    /// both.
    const SPIKE_POWER_REL_TOL: f64 = 0.06;

    #[test]
    fn downsampling_a_cube_keeps_a_spike_s_power() {
        let mut src = CubeMap::filled(32, Rgb::ZERO);
        *src.get_mut(Face::PosZ, 9, 20) = Rgb::ONE;
        let p_src = src.total_power()[0];
        let dst = resample_cube(&src, 8, 0.0, 1.0);
        let p_dst = dst.total_power()[0];
        assert!(
            (p_dst / p_src - 1.0).abs() < SPIKE_POWER_REL_TOL,
            "{p_dst} vs {p_src}"
        );
    }

    #[test]
    fn cube_rotation_by_90_moves_plus_x_to_minus_z() {
        let mut src = CubeMap::filled(8, Rgb::ZERO);
        for y in 2..6 {
            for x in 2..6 {
                *src.get_mut(Face::PosX, x, y) = Rgb::ONE;
            }
        }
        let dst = resample_cube(&src, 8, 90.0, 3.0);
        assert_eq!(brightest_face(&dst), Face::NegZ);
        assert!(angle(centroid(&dst), rotate_y(Vec3::X, 90.0)) < 1e-3);
        let ratio = dst.total_power()[0] / src.total_power()[0];
        assert!(
            (ratio / 3.0 - 1.0).abs() < QUARTER_TURN_POWER_REL_TOL,
            "{ratio}"
        );
    }

    /// A quarter turn maps the texel grid onto itself, so only the scale changes the power,
    /// up to the bilinear blur of the patch's edge sampled at k = 3 points per texel and the
    /// first-order Jacobian weights within a texel (together well below 1 %).
    const QUARTER_TURN_POWER_REL_TOL: f64 = 0.01;

    /// Sampling 1e-4 rad either side of a face edge: the radiance (|∇L| ≤ 1 per rad) moves
    /// by ≤ 2e-4 there, so a seam-free lookup differs by less than 1e-3, while holding the
    /// border texels (clamp-to-edge) jumps by about a texel's gradient, ≈ 0.05 at R = 8.
    const SEAM_TOL: f32 = 1e-3;

    #[test]
    fn seamless_sampling_is_continuous_across_face_edges() {
        let cube = CubeMap::from_fn(8, |f, x, y| {
            smooth(
                f.direction(texel_centre(x, 8), texel_centre(y, 8))
                    .normalize(),
            )
        });
        // Inside a face it is the plain bilinear sample.
        let d = Vec3::new(0.2, 0.1, 1.0).normalize();
        assert_eq!(sample_cube_seamless(&cube, d), cube.sample_bilinear(d));
        // Across the +X/+Z, +Y/−Z and −X/−Y edges, and at a corner.
        let edges = [
            (Vec3::new(1.0, 0.3, 1.0), Vec3::new(1.0, 0.0, -1.0)),
            (Vec3::new(-0.4, 1.0, -1.0), Vec3::new(0.0, 1.0, -1.0)),
            (Vec3::new(-1.0, -1.0, 0.6), Vec3::new(1.0, -1.0, 0.0)),
            (Vec3::new(1.0, 1.0, 1.0), Vec3::new(1.0, -1.0, 0.0)),
        ];
        for (edge, across) in edges {
            let (e, t) = (edge.normalize(), across.normalize());
            let (d1, d2) = ((e + 1e-4 * t).normalize(), (e - 1e-4 * t).normalize());
            let jump = (sample_cube_seamless(&cube, d1) - sample_cube_seamless(&cube, d2)).abs();
            assert!(jump.max_element() < SEAM_TOL, "{edge}: {jump}");
            let truth = smooth(e);
            let err = (sample_cube_seamless(&cube, e) - truth).abs().max_element();
            assert!(err < 0.05, "{edge}: {err}");
        }
        // The test can tell: clamp-to-edge jumps at the first edge.
        let (e, t) = (edges[0].0.normalize(), edges[0].1.normalize());
        let clamp_jump = (cube.sample_bilinear((e + 1e-4 * t).normalize())
            - cube.sample_bilinear((e - 1e-4 * t).normalize()))
        .abs()
        .max_element();
        assert!(clamp_jump > 10.0 * SEAM_TOL, "{clamp_jump}");
    }

    /// Sources of every shape, however fine, cost at most 36 (equirect) or 81 (cube)
    /// samples per target texel after one pass over their texels; the hostile file's
    /// 32768 × 32 at 256² faces took k = 82 (2.6·10⁹ samples) before the bound.
    #[test]
    fn resampling_work_is_bounded_by_the_output() {
        let old_k = supersampling(cube_texel_max_angle(256), TAU / 32768.0);
        assert_eq!(old_k, 82, "the unbounded k this guards against");
        let c = equirect_to_cube_cost(32768, 32, 256);
        assert_eq!(c.sampled_size, (2048, 32));
        assert!(c.k <= 6 && c.samples <= 36 * 6 * 256 * 256, "{c:?}");
        assert_eq!(c.filtered_texels, 32768 * 32);
        for (w, h) in [
            (1 << 15, 1),
            (1, 1 << 15),
            (1 << 14, 1 << 13),
            (3, 5),
            (23170, 11585),
        ] {
            for r in [1, 2, 7, 16, 256, 8192] {
                let c = equirect_to_cube_cost(w, h, r);
                assert!(c.k <= 6, "{w}x{h} at {r}: {c:?}");
                assert!(c.sampled_size.0 <= 8 * r && c.sampled_size.1 <= 4 * r);
                assert!(c.filtered_texels <= w * h);
            }
        }
        for (s, r) in [(6688, 1), (8192, 4), (256, 32), (257, 2), (1, 8192)] {
            let c = resample_cube_cost(s, r);
            assert!(c.k <= 9 && c.sampled_size.0 <= 2 * r, "{s} -> {r}: {c:?}");
        }
        // Ordinary maps are read directly (the same texels as before the bound).
        assert_eq!(equirect_to_cube_cost(1024, 512, 128).filtered_texels, 0);
        assert_eq!(resample_cube_cost(256, 128).filtered_texels, 0);
        // cube_to_equirect: one k per axis, so a 10⁶ × 1 strip costs 2 × 54 samples per
        // pixel from 8² faces, not 54².
        assert_eq!(cube_to_equirect_k(8, 1_000_000, 1), (2, 54));
        assert_eq!(cube_to_equirect_k(64, 64, 32), (14, 14));
    }

    /// The box filter keeps the power `Σ L·Ω` of an equirect map (to f32 storage rounding,
    /// 1e-6 relative, with margin) for sizes that do and do not divide the source; a filter
    /// that ignored the rows' solid angles would be off by percents (the rows near the poles
    /// hold little solid angle).
    #[test]
    fn the_equirect_box_filter_keeps_the_power() {
        const REL_TOL: f64 = 1e-5;
        let power = |img: &RgbImage| {
            let (w, h) = (img.width, img.height);
            let mut p = 0.0f64;
            for y in 0..h {
                let band =
                    (PI * y as f64 / h as f64).cos() - (PI * (y + 1) as f64 / h as f64).cos();
                for x in 0..w {
                    p += img.get(x, y).x as f64 * band * TAU / w as f64;
                }
            }
            p
        };
        let img = equirect_of(300, 70, |d| {
            Rgb::splat(1.0 + 3.0 * d.y.max(0.0).powi(3) + d.x * d.x)
        });
        for (w, h) in [(150, 35), (64, 13), (7, 3), (1, 1), (300, 70)] {
            let f = box_filter_equirect(&img, w, h);
            let rel = power(&f) / power(&img) - 1.0;
            assert!(rel.abs() < REL_TOL, "{w}x{h}: {rel}");
        }
        // A constant stays constant.
        let flat = box_filter_equirect(&RgbImage::filled(97, 41, Rgb::splat(2.5)), 10, 9);
        assert!(flat.data.iter().all(|c| (c.x - 2.5).abs() < 1e-6));
    }

    /// The hostile shape, scaled down so that a test builds it: a 16384 × 4 map with one
    /// bright texel read into 4² faces is filtered to 32 × 4 (k = 6, not 2608 as before the
    /// bound) and keeps its power within the tolerance of a spike resampled at k = 6: the
    /// midpoint rule on the bilinear tent at spacing s ≤ 1/3 source texel errs by at most
    /// s²/2 per axis (`SPIKE_POWER_REL_TOL`'s argument), 11 % for both; the spike is also
    /// smeared over the whole filtered texel first, which only adds texels to the tent.
    #[test]
    fn a_wide_map_is_read_at_the_cost_of_its_faces() {
        const WIDE_POWER_REL_TOL: f64 = 0.12;
        let (w, h) = (16384, 4);
        let mut img = RgbImage::filled(w, h, Rgb::splat(0.01));
        *img.get_mut(5000, 1) = Rgb::splat(1e4);
        let c = equirect_to_cube_cost(w, h, 4);
        assert_eq!((c.sampled_size, c.k), ((32, 4), 6));
        let cube = equirect_to_cube(&img, 4, 0.0, 1.0);
        let mut want = 0.0f64;
        for y in 0..h {
            let band = (PI * y as f64 / h as f64).cos() - (PI * (y + 1) as f64 / h as f64).cos();
            for x in 0..w {
                want += img.get(x, y).x as f64 * band * TAU / w as f64;
            }
        }
        let got = cube.total_power()[0];
        assert!(
            (got / want - 1.0).abs() < WIDE_POWER_REL_TOL,
            "{got} vs {want}"
        );
    }

    /// Cube faces far larger than the target are box-filtered first (k ≤ 9) and keep the
    /// power exactly when the sizes divide (the pieces partition each face), here a spike
    /// of 64² faces read into 4² faces, then resampled: within `SPIKE_POWER_REL_TOL`.
    #[test]
    fn large_cube_faces_are_filtered_before_resampling() {
        let mut src = CubeMap::filled(64, Rgb::ZERO);
        *src.get_mut(Face::NegY, 40, 9) = Rgb::ONE;
        let f = box_filter_cube(&src, 8);
        let rel = f.total_power()[0] / src.total_power()[0] - 1.0;
        assert!(rel.abs() < 1e-5, "{rel}");
        let c = resample_cube_cost(64, 4);
        assert_eq!((c.sampled_size, c.k), ((8, 8), 9));
        let dst = resample_cube(&src, 4, 0.0, 1.0);
        let rel = dst.total_power()[0] / src.total_power()[0] - 1.0;
        assert!(rel.abs() < SPIKE_POWER_REL_TOL, "{rel}");
    }

    #[test]
    fn supersampling_never_below_two_and_covers_source_texels() {
        assert_eq!(supersampling(0.01, 1.0), 2);
        assert_eq!(supersampling(1.0, 0.1), 20);
        assert_eq!(supersampling(1.0, 0.3), 7);
        assert_eq!(supersampling(1.0, 0.0), 2);
        let (a, b) = texel_centre_ab(0, 7, 8);
        assert_eq!((a, b), (-0.875, 0.875));
    }
}
