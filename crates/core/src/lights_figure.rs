//! A picture of a median-cut light set in the manner of Debevec's median-cut figure
//! (Debevec 2008): the environment as an equirectangular image with the region boundaries
//! drawn over it and a marker at every light.

use crate::cube::{equirect_direction, equirect_uv, luminance, CubeMap};
use crate::median_cut::LightSet;
use crate::tonemap::ToneMapper;
use crate::Rgb;

/// Colour of the 1-pixel region boundaries: magenta, rare in natural environments.
pub const BOUNDARY_COLOUR: [u8; 3] = [255, 0, 255];
/// Colour of the light markers: yellow, distinct from the boundaries and from sky and grass.
pub const MARKER_COLOUR: [u8; 3] = [255, 255, 0];
/// Sub-samples per pixel along each axis (a stratified `2 × 2` grid, bilinear cube samples).
pub const SUBSAMPLES: usize = 2;
/// Linear value the median pixel luminance is exposed to: 18 % grey.
pub const MID_GREY: f32 = 0.18;

/// Draws `lights` over `cube` as an equirectangular image of `width × width/2` pixels
/// (docs/design.md's convention, [`equirect_direction`]).
///
/// - Background: each pixel is the mean of `SUBSAMPLES²` bilinear cube samples on a
///   stratified grid, tone-mapped with [`ToneMapper::PbrNeutral`] at an automatic exposure
///   that maps the median luminance of the pixels with positive luminance to [`MID_GREY`]
///   (exposure 0 when no pixel has any), so that the figure reads the same for dim and
///   bright maps.
/// - Boundaries: the region of a pixel is the light whose region holds
///   [`CubeMap::texel_at`] of the direction through the pixel centre; a pixel whose region
///   differs from its right neighbour's (wrapping around at the right edge, where the sphere
///   continues) or from the one below is drawn in [`BOUNDARY_COLOUR`].
/// - Markers: at the pixel of each light's direction, a 3 × 3 dot and a 1-pixel ring in
///   [`MARKER_COLOUR`] whose radius grows slowly with the light's share,
///   `r = r₀ (1 + ½ log₂(1 + N·share))` with `r₀ = max(2, width/256)` pixels: `1.5 r₀` for an
///   equal share, `4 r₀` for one light holding everything of 64.
///
/// The lights should come from [`median_cut`](crate::median_cut::median_cut) on this cube;
/// if their face size differs, regions are looked up at the light set's own resolution.
/// Write the result with [`write_png_rgb8`](crate::image_io::write_png_rgb8).
pub fn draw_lights_figure(cube: &CubeMap, lights: &LightSet, width: usize) -> image::RgbImage {
    let height = width / 2;
    let mut img = image::RgbImage::new(width as u32, height as u32);
    if width == 0 || height == 0 {
        return img;
    }

    // Background radiance and its exposure.
    let mut radiance = Vec::with_capacity(width * height);
    let inv = 1.0 / (SUBSAMPLES * SUBSAMPLES) as f32;
    for j in 0..height {
        for i in 0..width {
            let mut sum = Rgb::ZERO;
            for sy in 0..SUBSAMPLES {
                for sx in 0..SUBSAMPLES {
                    let u = (i as f32 + (sx as f32 + 0.5) / SUBSAMPLES as f32) / width as f32;
                    let v = (j as f32 + (sy as f32 + 0.5) / SUBSAMPLES as f32) / height as f32;
                    sum += cube.sample_bilinear(equirect_direction(u, v));
                }
            }
            radiance.push(sum * inv);
        }
    }
    let exposure = median_exposure(&radiance);
    for (p, c) in img.pixels_mut().zip(&radiance) {
        p.0 = ToneMapper::PbrNeutral.to_srgb8(*c, exposure);
    }

    // Region of every pixel centre.
    let map = lights.region_map();
    let probe;
    let lookup = if lights.face_size == cube.size {
        cube
    } else {
        probe = CubeMap::filled(lights.face_size, Rgb::ZERO);
        &probe
    };
    let mut region = Vec::with_capacity(width * height);
    for j in 0..height {
        for i in 0..width {
            let u = (i as f32 + 0.5) / width as f32;
            let v = (j as f32 + 0.5) / height as f32;
            let (f, x, y) = lookup.texel_at(equirect_direction(u, v));
            region.push(map.get(lookup.index(f, x, y)).copied().unwrap_or(u32::MAX));
        }
    }
    for j in 0..height {
        for i in 0..width {
            let here = region[j * width + i];
            let right = region[j * width + (i + 1) % width];
            let below = (j + 1 < height).then(|| region[(j + 1) * width + i]);
            if here != right || below.is_some_and(|b| b != here) {
                img.put_pixel(i as u32, j as u32, image::Rgb(BOUNDARY_COLOUR));
            }
        }
    }

    // Markers.
    let r0 = (width as f32 / 256.0).max(2.0);
    let n = lights.lights.len() as f32;
    for light in &lights.lights {
        let (u, v) = equirect_uv(light.direction.normalize());
        let ci = ((u * width as f32) as isize).clamp(0, width as isize - 1);
        let cj = ((v * height as f32) as isize).clamp(0, height as isize - 1);
        let share = light.energy_share.clamp(0.0, 1.0) as f32;
        let r = r0 * (1.0 + 0.5 * (1.0 + n * share).log2());
        let reach = r.ceil() as isize + 1;
        for dj in -reach..=reach {
            for di in -reach..=reach {
                let dist = ((di * di + dj * dj) as f32).sqrt();
                let dot = di.abs() <= 1 && dj.abs() <= 1;
                if !(dot || (dist - r).abs() <= 0.5) {
                    continue;
                }
                let j = cj + dj;
                if j < 0 || j >= height as isize {
                    continue;
                }
                let i = (ci + di).rem_euclid(width as isize);
                img.put_pixel(i as u32, j as u32, image::Rgb(MARKER_COLOUR));
            }
        }
    }
    img
}

/// `log2` of the factor that brings the median luminance of the positive pixels to
/// [`MID_GREY`]; 0 when no pixel has positive luminance.
fn median_exposure(radiance: &[Rgb]) -> f32 {
    let mut lum: Vec<f32> = radiance
        .iter()
        .map(|&c| luminance(c))
        .filter(|y| *y > 0.0 && y.is_finite())
        .collect();
    if lum.is_empty() {
        return 0.0;
    }
    let mid = lum.len() / 2;
    let (_, median, _) = lum.select_nth_unstable_by(mid, f32::total_cmp);
    (MID_GREY / *median).log2()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::median_cut::{median_cut, SplitMode};
    use crate::Face;

    /// +X five times as bright as the other faces: two lights, {+X} and the rest (the
    /// median cut's own test shows why), whose boundary on the equator band is the pair of
    /// planes x = ±z bounding +X, at u = 0.125 and 0.375.
    fn two_region_map() -> CubeMap {
        CubeMap::from_fn(8, |f, _, _| {
            Rgb::splat(if f == Face::PosX { 5.0 } else { 1.0 })
        })
    }

    #[test]
    fn figure_has_the_requested_size() {
        let cube = two_region_map();
        let set = median_cut(&cube, 2, SplitMode::Global).unwrap();
        for width in [64usize, 65, 2] {
            let img = draw_lights_figure(&cube, &set, width);
            assert_eq!(
                (img.width() as usize, img.height() as usize),
                (width, width / 2)
            );
        }
        let img = draw_lights_figure(&cube, &set, 1);
        assert_eq!(img.height(), 0);
    }

    /// On a row of the equator band (|y| below the ±X/±Z faces' top edges) the only
    /// boundary pixels are the ones just left of u = 0.125 and u = 0.375: pixel i is there
    /// when its centre is left of the plane and its right neighbour's is not,
    /// i = ⌊u·W − ½⌋.
    #[test]
    fn boundaries_fall_on_the_expected_columns() {
        let cube = two_region_map();
        let set = median_cut(&cube, 2, SplitMode::Global).unwrap();
        let width = 256;
        let img = draw_lights_figure(&cube, &set, width);
        // Row 45 of 128: v ≈ 0.355, inside the band v ∈ (0.304, 0.696) at u = 0.125 and well
        // away from the markers on the equator.
        let row = 45;
        let expected: Vec<usize> = [0.125f32, 0.375]
            .iter()
            .map(|u| (u * width as f32 - 0.5).floor() as usize)
            .collect();
        assert_eq!(expected, vec![31, 95]);
        let found: Vec<usize> = (0..width)
            .filter(|&i| img.get_pixel(i as u32, row).0 == BOUNDARY_COLOUR)
            .collect();
        assert_eq!(found, expected);
    }

    /// The two lights look along +X (u = 0.25) and −X (u = 0.75) at the equator (v = 0.5):
    /// pixels (64, 64) and (192, 64) of a 256 × 128 figure carry the marker, and so does the
    /// ring one radius to the side.
    #[test]
    fn markers_sit_at_the_lights() {
        let cube = two_region_map();
        let set = median_cut(&cube, 2, SplitMode::Global).unwrap();
        let img = draw_lights_figure(&cube, &set, 256);
        for (i, j) in [(64u32, 64u32), (192, 64)] {
            assert_eq!(img.get_pixel(i, j).0, MARKER_COLOUR, "({i}, {j})");
        }
        // Equal shares of 2 lights: r = 2·(1 + ½·log₂ 2) = 3 pixels. The light's pixel may
        // be 63 or 64 (u·W is 64 up to rounding), so the ring crosses the row at 66 or 67.
        assert!((66..=67).any(|i| img.get_pixel(i, 64).0 == MARKER_COLOUR));
        assert_ne!(img.get_pixel(64 + 6, 64).0, MARKER_COLOUR);
    }

    /// A uniform map: every pixel has the same luminance, so the automatic exposure maps it
    /// to 18 % grey and the background is `PbrNeutral(0.18)`.
    #[test]
    fn exposure_puts_the_median_at_mid_grey() {
        /// One 8-bit code: `exp2(log2(0.18 / Y))·Y` is 0.18 only up to f32 rounding.
        const CODE_TOL: i32 = 1;
        let cube = CubeMap::filled(8, Rgb::splat(7.5));
        let set = median_cut(&cube, 6, SplitMode::Global).unwrap();
        let img = draw_lights_figure(&cube, &set, 128);
        let want = ToneMapper::PbrNeutral.to_srgb8(Rgb::splat(MID_GREY), 0.0);
        // Pixel (10, 20): inside −Z, away from boundaries and markers.
        let got = img.get_pixel(10, 20).0;
        for c in 0..3 {
            assert!(
                (got[c] as i32 - want[c] as i32).abs() <= CODE_TOL,
                "{got:?} vs {want:?}"
            );
        }
    }
}
