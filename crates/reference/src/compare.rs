//! Comparing a render against a reference: error metrics on linear radiance and on the
//! tone-mapped display image, restricted to a mask, and a false-colour error image.
//!
//! Metrics (each a mean over the compared pixels and the three channels):
//! - `rmse`: root-mean-square error of linear values;
//! - `rel_mse`: relative MSE `mean((t − r)² / (r² + ε))` with ε = [`REL_MSE_EPSILON`];
//! - `psnr`: peak signal-to-noise ratio of the tone-mapped 8-bit sRGB images,
//!   `10·log10(255² / MSE₈)` in dB, +∞ for identical images;
//! - `flip`: mean LDR-FLIP (Andersson et al. 2020, NVIDIA's implementation through the
//!   `nv-flip` crate) of the tone-mapped images, in [0, 1], at
//!   [`nv_flip::DEFAULT_PIXELS_PER_DEGREE`] (67 pixels per degree: a 0.7 m wide 4K monitor
//!   seen from 0.7 m). FLIP is computed on the whole image (its filters need the
//!   neighbourhood), then averaged over the mask.
//!
//! Inputs are linear: EXR files are read as they are; PNG files are sRGB-encoded, and are
//! linearised with the sRGB EOTF (IEC 61966-2-1) before the linear metrics; alpha is
//! ignored.

use pemlight_core::image_io::{write_png_rgb8, ImageWriteError, RgbImage};
use pemlight_core::tonemap::ToneMapper;
use pemlight_core::Rgb;
use std::path::{Path, PathBuf};

/// ε of the relative MSE, in squared linear radiance units: it keeps black reference pixels
/// from dominating the mean (a pixel with r = 0 contributes `t²/ε`). 0.01 is the usual
/// choice in the denoising literature (Rousselle et al. 2011), i.e. differences in pixels
/// darker than 0.1 count as absolute rather than relative.
pub const REL_MSE_EPSILON: f64 = 1e-2;

/// Colour of masked-out pixels in the error image (sRGB bytes): mid grey, distinct from
/// every colour of the magma map's low end.
pub const MASKED_OUT_RGB8: [u8; 3] = [128, 128, 128];

/// Errors of image comparison and image loading.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// The two images differ in size.
    #[error("images differ in size: reference is {}×{}, test is {}×{}", reference.0, reference.1, test.0, test.1)]
    SizeMismatch {
        reference: (usize, usize),
        test: (usize, usize),
    },
    /// The mask does not have one entry per pixel.
    #[error("mask has {mask} entries, but the images have {width}×{height} = {} pixels", width * height)]
    MaskSize {
        mask: usize,
        width: usize,
        height: usize,
    },
    /// No pixel is left to compare (an empty image or an empty mask).
    #[error("no pixel to compare: the images are empty or the mask selects nothing")]
    NothingToCompare,
    /// A pixel is NaN or infinite.
    #[error("{image} image has a non-finite value {value} at pixel ({x}, {y})")]
    NonFinite {
        image: &'static str,
        x: usize,
        y: usize,
        value: Rgb,
    },
    /// The exposure is not a finite number.
    #[error("exposure {0} is not finite")]
    Exposure(f32),
    /// A file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file is not a valid image of its format.
    #[error("cannot decode {path}: {message}")]
    Decode { path: PathBuf, message: String },
    /// A file is neither EXR nor PNG.
    #[error("{path}: not an OpenEXR or PNG file")]
    Format { path: PathBuf },
}

/// The result of [`compare`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Image size.
    pub width: usize,
    pub height: usize,
    /// Number of pixels compared (inside the mask).
    pub pixels: usize,
    /// Root-mean-square error of linear values.
    pub rmse: f64,
    /// Relative MSE of linear values, `mean((t − r)² / (r² + ε))`.
    pub rel_mse: f64,
    /// PSNR of the tone-mapped 8-bit images in dB (+∞ when they are identical).
    pub psnr: f64,
    /// Mean LDR-FLIP of the tone-mapped images.
    pub flip: f64,
    /// Per-pixel FLIP error in [0, 1], row-major, over the whole image.
    #[serde(skip)]
    pub flip_map: Vec<f32>,
    /// Which pixels were compared, row-major.
    #[serde(skip)]
    pub mask: Vec<bool>,
}

/// Compares `test` against `reference` (both linear), over the pixels where `mask` is true
/// (all pixels when `None`), tone-mapping both with `tonemap` at `exposure` stops for the
/// display metrics (PSNR, FLIP).
pub fn compare(
    reference: &RgbImage,
    test: &RgbImage,
    mask: Option<&[bool]>,
    tonemap: ToneMapper,
    exposure: f32,
) -> Result<Comparison, CompareError> {
    let (w, h) = (reference.width, reference.height);
    if (test.width, test.height) != (w, h) {
        return Err(CompareError::SizeMismatch {
            reference: (w, h),
            test: (test.width, test.height),
        });
    }
    if let Some(m) = mask {
        if m.len() != w * h {
            return Err(CompareError::MaskSize {
                mask: m.len(),
                width: w,
                height: h,
            });
        }
    }
    if !exposure.is_finite() {
        return Err(CompareError::Exposure(exposure));
    }
    for (name, img) in [("reference", reference), ("test", test)] {
        if let Some(k) = img.data.iter().position(|c| !c.is_finite()) {
            return Err(CompareError::NonFinite {
                image: name,
                x: k % w.max(1),
                y: k / w.max(1),
                value: img.data[k],
            });
        }
    }
    let mask: Vec<bool> = mask.map_or_else(|| vec![true; w * h], <[bool]>::to_vec);
    let pixels = mask.iter().filter(|&&m| m).count();
    if pixels == 0 {
        return Err(CompareError::NothingToCompare);
    }

    let ldr = |img: &RgbImage| -> Vec<u8> {
        img.data
            .iter()
            .flat_map(|&c| tonemap.to_srgb8(c, exposure))
            .collect()
    };
    let (ref8, test8) = (ldr(reference), ldr(test));

    let mut se = 0.0f64;
    let mut rel = 0.0f64;
    let mut se8 = 0.0f64;
    for k in (0..w * h).filter(|&k| mask[k]) {
        let (r, t) = (reference.data[k], test.data[k]);
        for c in 0..3 {
            let (r, t) = (r[c] as f64, t[c] as f64);
            let d = t - r;
            se += d * d;
            rel += d * d / (r * r + REL_MSE_EPSILON);
            let d8 = test8[3 * k + c] as f64 - ref8[3 * k + c] as f64;
            se8 += d8 * d8;
        }
    }
    let n = 3.0 * pixels as f64;
    let mse8 = se8 / n;
    let psnr = if mse8 == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse8).log10()
    };

    let flip_map = nv_flip::flip(
        nv_flip::FlipImageRgb8::with_data(w as u32, h as u32, &ref8),
        nv_flip::FlipImageRgb8::with_data(w as u32, h as u32, &test8),
        nv_flip::DEFAULT_PIXELS_PER_DEGREE,
    )
    .to_vec();
    let flip = (0..w * h)
        .filter(|&k| mask[k])
        .map(|k| flip_map[k] as f64)
        .sum::<f64>()
        / pixels as f64;

    Ok(Comparison {
        width: w,
        height: h,
        pixels,
        rmse: (se / n).sqrt(),
        rel_mse: rel / n,
        psnr,
        flip,
        flip_map,
        mask,
    })
}

impl Comparison {
    /// The FLIP error map in false colour: FLIP's magma colour map (error 0 black-violet,
    /// 1 pale yellow) as 8-bit sRGB, `width · height · 3` bytes; masked-out pixels are
    /// [`MASKED_OUT_RGB8`].
    pub fn error_rgb8(&self) -> Vec<u8> {
        let lut = nv_flip::magma_lut().to_vec();
        let mut out = Vec::with_capacity(self.flip_map.len() * 3);
        for (&e, &m) in self.flip_map.iter().zip(&self.mask) {
            if m {
                let i = ((e.clamp(0.0, 1.0) * 255.0).round() as usize).min(255);
                out.extend_from_slice(&lut[3 * i..3 * i + 3]);
            } else {
                out.extend_from_slice(&MASKED_OUT_RGB8);
            }
        }
        out
    }

    /// Writes [`Comparison::error_rgb8`] as a PNG (atomically: no partial file on failure).
    pub fn write_error_png(&self, path: &Path) -> Result<(), ImageWriteError> {
        write_png_rgb8(
            path,
            self.width as u32,
            self.height as u32,
            &self.error_rgb8(),
        )
    }
}

/// The sRGB EOTF (IEC 61966-2-1): an encoded value in [0, 1] to linear.
pub fn srgb_decode(v: f32) -> f32 {
    if v <= 0.040_45 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];
const PNG_MAGIC: [u8; 4] = [0x89, b'P', b'N', b'G'];

/// Reads an image as linear RGB: OpenEXR (the first RGB(A) layer, values as stored) or PNG
/// (sRGB-encoded, 8 or 16 bits, linearised; alpha ignored). The format is recognised by the
/// file's first bytes, not its name.
pub fn load_image(path: &Path) -> Result<RgbImage, CompareError> {
    let io = |source| CompareError::Io {
        path: path.to_path_buf(),
        source,
    };
    let decode = |message: String| CompareError::Decode {
        path: path.to_path_buf(),
        message,
    };
    let mut magic = [0u8; 4];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(io)?;
        let mut got = 0;
        while got < 4 {
            match f.read(&mut magic[got..]).map_err(io)? {
                0 => break,
                k => got += k,
            }
        }
    }
    if magic == EXR_MAGIC {
        let img = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| RgbImage::filled(res.width(), res.height(), Rgb::ZERO),
            |img: &mut RgbImage, p, (r, g, b, _a): (f32, f32, f32, f32)| {
                *img.get_mut(p.x(), p.y()) = Rgb::new(r, g, b)
            },
        )
        .map_err(|e| decode(e.to_string()))?;
        Ok(img.layer_data.channel_data.pixels)
    } else if magic == PNG_MAGIC {
        let dynamic = image::ImageReader::open(path)
            .map_err(io)?
            .with_guessed_format()
            .map_err(io)?
            .decode()
            .map_err(|e| decode(e.to_string()))?;
        let rgb = dynamic.to_rgb32f();
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let data = rgb
            .pixels()
            .map(|p| Rgb::new(srgb_decode(p[0]), srgb_decode(p[1]), srgb_decode(p[2])))
            .collect();
        Ok(RgbImage {
            width: w,
            height: h,
            data,
        })
    } else {
        Err(CompareError::Format {
            path: path.to_path_buf(),
        })
    }
}

/// A mask from an image (such as the reference renderer's hit-mask PNG): a pixel is in the
/// mask where any linear channel exceeds 0.5.
pub fn mask_from_image(img: &RgbImage) -> Vec<bool> {
    img.data.iter().map(|c| c.max_element() > 0.5).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: usize, h: usize, f: impl Fn(usize, usize) -> Rgb) -> RgbImage {
        let mut out = RgbImage::filled(w, h, Rgb::ZERO);
        for y in 0..h {
            for x in 0..w {
                *out.get_mut(x, y) = f(x, y);
            }
        }
        out
    }

    fn gradient(w: usize, h: usize) -> RgbImage {
        img(w, h, |x, y| {
            Rgb::new(x as f32 / w as f32, y as f32 / h as f32, 0.3)
        })
    }

    /// f64 rounding of sums over a few hundred terms.
    const METRIC_TOL: f64 = 1e-9;

    #[test]
    fn identical_images_have_no_error() {
        let a = gradient(16, 12);
        let c = compare(&a, &a, None, ToneMapper::PbrNeutral, 0.0).unwrap();
        assert_eq!((c.rmse, c.rel_mse, c.flip), (0.0, 0.0, 0.0));
        assert_eq!(c.psnr, f64::INFINITY);
        assert_eq!(c.pixels, 16 * 12);
    }

    #[test]
    fn constant_offset_gives_the_metrics_by_hand() {
        let r = img(8, 8, |_, _| Rgb::splat(0.5));
        let t = img(8, 8, |_, _| Rgb::splat(0.6));
        let c = compare(&r, &t, None, ToneMapper::Clamp, 0.0).unwrap();
        // Every channel differs by 0.1 (in f32): RMSE 0.1, relMSE 0.01 / (0.25 + ε).
        let d = 0.6f32 as f64 - 0.5f32 as f64;
        assert!((c.rmse - d).abs() < METRIC_TOL, "{}", c.rmse);
        let rel = d * d / (0.25 + REL_MSE_EPSILON);
        assert!((c.rel_mse - rel).abs() < METRIC_TOL, "{}", c.rel_mse);
        // PSNR from the two 8-bit codes: every byte differs by the same amount.
        let b0 = ToneMapper::Clamp.to_srgb8(Rgb::splat(0.5), 0.0)[0] as f64;
        let b1 = ToneMapper::Clamp.to_srgb8(Rgb::splat(0.6), 0.0)[0] as f64;
        let psnr = 20.0 * (255.0 / (b1 - b0).abs()).log10();
        assert!((c.psnr - psnr).abs() < METRIC_TOL, "{} vs {psnr}", c.psnr);
        assert!(c.flip > 0.0 && c.flip < 1.0, "{}", c.flip);
    }

    #[test]
    fn exposure_and_tonemap_change_only_the_display_metrics() {
        let r = gradient(8, 8);
        let t = img(8, 8, |x, y| r.get(x, y) * 1.1);
        let a = compare(&r, &t, None, ToneMapper::Clamp, 0.0).unwrap();
        let b = compare(&r, &t, None, ToneMapper::Clamp, -3.0).unwrap();
        assert_eq!((a.rmse, a.rel_mse), (b.rmse, b.rel_mse));
        // Three stops darker, the 8-bit differences shrink.
        assert!(b.psnr > a.psnr, "{} vs {}", b.psnr, a.psnr);
    }

    #[test]
    fn flip_grows_with_the_difference() {
        let r = gradient(32, 32);
        let small = img(32, 32, |x, y| r.get(x, y) + Rgb::splat(0.02));
        let large = img(32, 32, |x, y| r.get(x, y) + Rgb::splat(0.3));
        let black = img(32, 32, |_, _| Rgb::ZERO);
        let white = img(32, 32, |_, _| Rgb::ONE);
        let f =
            |t: &RgbImage, r: &RgbImage| compare(r, t, None, ToneMapper::Clamp, 0.0).unwrap().flip;
        let (fs, fl) = (f(&small, &r), f(&large, &r));
        assert!(0.0 < fs && fs < fl, "{fs} {fl}");
        // Black against white is FLIP's largest colour difference.
        assert!(f(&white, &black) > 0.9, "{}", f(&white, &black));
    }

    #[test]
    fn mask_restricts_every_metric() {
        let r = gradient(8, 4);
        // The test image differs only in the left half.
        let t = img(8, 4, |x, y| {
            if x < 4 {
                r.get(x, y) + Rgb::splat(0.5)
            } else {
                r.get(x, y)
            }
        });
        let right: Vec<bool> = (0..32).map(|k| k % 8 >= 4).collect();
        let c = compare(&r, &t, Some(&right), ToneMapper::Clamp, 0.0).unwrap();
        assert_eq!(c.pixels, 16);
        assert_eq!((c.rmse, c.rel_mse), (0.0, 0.0));
        assert_eq!(c.psnr, f64::INFINITY);
        // FLIP's filters see the left half, so the pixels next to it may pick up some
        // error; most of the right half stays exact, and the mean is far below the
        // unmasked one.
        let all = compare(&r, &t, None, ToneMapper::Clamp, 0.0).unwrap();
        assert!(c.flip < 0.5 * all.flip, "{} vs {}", c.flip, all.flip);
        let left: Vec<bool> = right.iter().map(|m| !m).collect();
        let l = compare(&r, &t, Some(&left), ToneMapper::Clamp, 0.0).unwrap();
        assert!(l.rmse > 0.4, "{}", l.rmse);
    }

    #[test]
    fn bad_inputs_are_errors_naming_what_is_wrong() {
        let a = gradient(4, 3);
        let b = gradient(5, 3);
        let e = compare(&a, &b, None, ToneMapper::Clamp, 0.0).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("4×3") && msg.contains("5×3"), "{msg}");
        let e = compare(&a, &a, Some(&[true; 5]), ToneMapper::Clamp, 0.0).unwrap_err();
        assert!(matches!(e, CompareError::MaskSize { mask: 5, .. }), "{e}");
        let e = compare(&a, &a, Some(&[false; 12]), ToneMapper::Clamp, 0.0).unwrap_err();
        assert!(matches!(e, CompareError::NothingToCompare), "{e}");
        let mut nan = a.clone();
        *nan.get_mut(2, 1) = Rgb::new(0.0, f32::NAN, 0.0);
        let e = compare(&a, &nan, None, ToneMapper::Clamp, 0.0).unwrap_err();
        assert!(
            matches!(
                e,
                CompareError::NonFinite {
                    image: "test",
                    x: 2,
                    y: 1,
                    ..
                }
            ),
            "{e}"
        );
        let e = compare(&a, &a, None, ToneMapper::Clamp, f32::NAN).unwrap_err();
        assert!(matches!(e, CompareError::Exposure(_)), "{e}");
    }

    #[test]
    fn error_image_uses_magma_and_greys_out_the_mask() {
        let r = gradient(4, 2);
        let t = img(4, 2, |x, y| {
            if (x, y) == (1, 0) {
                Rgb::ONE
            } else {
                r.get(x, y)
            }
        });
        let mut mask = vec![true; 8];
        mask[7] = false;
        let c = compare(&r, &t, Some(&mask), ToneMapper::Clamp, 0.0).unwrap();
        let rgb = c.error_rgb8();
        assert_eq!(rgb.len(), 8 * 3);
        assert_eq!(rgb[21..24], MASKED_OUT_RGB8);
        let lut = nv_flip::magma_lut().to_vec();
        // The changed pixel has the largest error, so the brightest colour of the image.
        let lum = |k: usize| rgb[3 * k] as u32 + rgb[3 * k + 1] as u32 + rgb[3 * k + 2] as u32;
        assert!((0..7).all(|k| lum(k) <= lum(1)));
        let i = (c.flip_map[1] * 255.0).round() as usize;
        assert_eq!(rgb[3..6], lut[3 * i..3 * i + 3]);
    }

    #[test]
    fn srgb_decode_inverts_the_encoder() {
        for v in [0.0f32, 0.002, 0.04, 0.18, 0.5, 1.0] {
            let back = srgb_decode(pemlight_core::tonemap::srgb_encode(v));
            // f32 rounding through powf.
            assert!((back - v).abs() < 1e-6, "{v} → {back}");
        }
    }

    #[test]
    fn exr_and_png_load_as_linear() {
        let dir = tempfile::tempdir().unwrap();
        let a = gradient(5, 3);
        let exr = dir.path().join("a.exr");
        pemlight_core::image_io::write_exr(&exr, &a).unwrap();
        assert_eq!(load_image(&exr).unwrap(), a);

        // A PNG of code 188 everywhere: sRGB-decoded, (188/255 + 0.055)/1.055)^2.4.
        let png = dir.path().join("named-wrongly.exr");
        pemlight_core::image_io::write_png_rgb8(&png, 2, 2, &[188; 12]).unwrap();
        let back = load_image(&png).unwrap();
        let expected = ((188.0f32 / 255.0 + 0.055) / 1.055).powf(2.4);
        assert_eq!((back.width, back.height), (2, 2));
        // f32 rounding through powf.
        assert!(back
            .data
            .iter()
            .all(|c| (*c - Rgb::splat(expected)).abs().max_element() < 1e-6));
    }

    #[test]
    fn unreadable_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.exr");
        let e = load_image(&missing).unwrap_err();
        assert!(matches!(e, CompareError::Io { .. }), "{e}");
        assert!(e.to_string().contains("missing.exr"), "{e}");

        let corrupt = dir.path().join("corrupt.png");
        let mut bytes = PNG_MAGIC.to_vec();
        bytes.extend_from_slice(b"\r\n\x1a\nnot really a png");
        std::fs::write(&corrupt, bytes).unwrap();
        let e = load_image(&corrupt).unwrap_err();
        assert!(matches!(e, CompareError::Decode { .. }), "{e}");
        assert!(e.to_string().contains("corrupt.png"), "{e}");

        let corrupt_exr = dir.path().join("corrupt.exr");
        let mut bytes = EXR_MAGIC.to_vec();
        bytes.extend_from_slice(&[0u8; 40]);
        std::fs::write(&corrupt_exr, bytes).unwrap();
        let e = load_image(&corrupt_exr).unwrap_err();
        assert!(matches!(e, CompareError::Decode { .. }), "{e}");

        let text = dir.path().join("notes.png");
        std::fs::write(&text, "hello").unwrap();
        let e = load_image(&text).unwrap_err();
        assert!(matches!(e, CompareError::Format { .. }), "{e}");
        assert!(e.to_string().contains("notes.png"), "{e}");
    }

    #[test]
    fn mask_images_threshold_at_half() {
        let m = img(3, 1, |x, _| Rgb::splat([0.0, 0.6, 0.4][x]));
        assert_eq!(mask_from_image(&m), vec![false, true, false]);
    }
}
