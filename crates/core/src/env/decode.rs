//! Reading environment files: Radiance `.hdr`, OpenEXR `.exr` (any sample type and any
//! compression the `exr` crate reads), and folders of six `.hdr`/`.exr`/`.png` cube faces,
//! with the texel validation of the module docs.

use super::{EnvError, TexelIssues, TexelPos};
use crate::image_io::RgbImage;
use crate::{CubeMap, Face, Rgb};
use std::path::{Path, PathBuf};

/// Largest image accepted, in pixels (2²⁸, e.g. 23170², or 3 GiB of RGB `f32`): a corrupt
/// header that claims more is refused before anything is allocated for it.
pub const MAX_PIXELS: usize = 1 << 28;

/// The extensions a cube face may have, in the order they are looked for.
const FACE_EXTENSIONS: [&str; 3] = ["hdr", "exr", "png"];

/// Lower-case extension of `path`, or an empty string.
fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Fails with [`EnvError::NotFound`] when `path` does not exist.
fn require_exists(path: &Path) -> Result<(), EnvError> {
    match path.try_exists() {
        Ok(true) => Ok(()),
        Ok(false) => Err(EnvError::NotFound {
            path: path.to_path_buf(),
        }),
        Err(source) => Err(EnvError::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// Checks the size of a decoded header before any pixel storage is allocated.
fn check_size(path: &Path, width: usize, height: usize) -> Result<(), EnvError> {
    if width == 0 || height == 0 {
        return Err(EnvError::ZeroSize {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    if width.saturating_mul(height) > MAX_PIXELS {
        return Err(EnvError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            max: MAX_PIXELS,
        });
    }
    Ok(())
}

/// Counts the NaN, infinite and negative texels of a row-major image of `width` columns
/// (see [`TexelIssues`]) and, when `sanitize` is set, replaces each such texel by 0.
pub(super) fn scan_texels(
    data: &mut [Rgb],
    width: usize,
    face: Option<Face>,
    sanitize: bool,
) -> TexelIssues {
    let mut issues = TexelIssues::default();
    for (i, c) in data.iter_mut().enumerate() {
        let ch = c.to_array();
        let nan = ch.iter().any(|v| v.is_nan());
        let inf = ch.iter().any(|v| v.is_infinite());
        let negative = ch.iter().any(|v| v.is_finite() && *v < 0.0);
        if nan || inf || negative {
            issues.nan += nan as usize;
            issues.inf += inf as usize;
            issues.negative += negative as usize;
            if issues.first.is_none() {
                issues.first = Some(TexelPos {
                    face,
                    x: i % width,
                    y: i / width,
                });
            }
            if sanitize {
                *c = Rgb::ZERO;
            }
        }
    }
    issues
}

/// Validates a decoded image: an error naming `path` when it holds invalid texels and
/// `sanitize` is off; otherwise those texels become 0 and a warning gives their counts.
fn validate(
    path: &Path,
    data: &mut [Rgb],
    width: usize,
    face: Option<Face>,
    sanitize: bool,
) -> Result<TexelIssues, EnvError> {
    let issues = scan_texels(data, width, face, sanitize);
    if issues.is_empty() {
        return Ok(issues);
    }
    if !sanitize {
        return Err(EnvError::BadTexels {
            path: path.to_path_buf(),
            issues,
        });
    }
    tracing::warn!(
        "{}: replaced {} NaN, {} infinite and {} negative texel(s) with 0 (--sanitize), \
         the first at {}",
        path.display(),
        issues.nan,
        issues.inf,
        issues.negative,
        issues.first.map(|p| p.to_string()).unwrap_or_default()
    );
    Ok(issues)
}

/// Decodes a Radiance RGBE `.hdr` file (strict header, `-Y H +X W` orientation) to linear
/// RGB; the file's `EXPOSURE` header is ignored, as in most renderers.
fn read_hdr(path: &Path) -> Result<RgbImage, EnvError> {
    use image::ImageDecoder;
    let decode = |e: image::ImageError| EnvError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let decoder =
        image::codecs::hdr::HdrDecoder::new(std::io::BufReader::new(file)).map_err(decode)?;
    let (w, h) = decoder.dimensions();
    let (width, height) = (w as usize, h as usize);
    check_size(path, width, height)?;
    let mut data = vec![Rgb::ZERO; width * height];
    decoder
        .read_image(bytemuck::cast_slice_mut(&mut data))
        .map_err(decode)?;
    Ok(RgbImage {
        width,
        height,
        data,
    })
}

/// Pixel storage filled by the `exr` crate's RGBA reader.
struct ExrPixels {
    width: usize,
    height: usize,
    /// Empty when the header's size is refused by [`check_size`].
    data: Vec<Rgb>,
}

/// Decodes the first RGB(A) layer of an OpenEXR file at its largest resolution level;
/// samples of any type (f16, f32, u32) are converted to `f32`, and alpha is ignored.
fn read_exr(path: &Path) -> Result<RgbImage, EnvError> {
    let result = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| {
            let (width, height) = (res.width(), res.height());
            let ok = width > 0 && height > 0 && width.saturating_mul(height) <= MAX_PIXELS;
            ExrPixels {
                width,
                height,
                data: if ok {
                    vec![Rgb::ZERO; width * height]
                } else {
                    Vec::new()
                },
            }
        },
        |px: &mut ExrPixels, p, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = p.y() * px.width + p.x();
            if let Some(c) = px.data.get_mut(i) {
                *c = Rgb::new(r, g, b);
            }
        },
    );
    let image = result.map_err(|e| match e {
        exr::error::Error::Io(source) if source.kind() != std::io::ErrorKind::UnexpectedEof => {
            EnvError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
        other => EnvError::Decode {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    })?;
    let px = image.layer_data.channel_data.pixels;
    check_size(path, px.width, px.height)?;
    Ok(RgbImage {
        width: px.width,
        height: px.height,
        data: px.data,
    })
}

/// sRGB electro-optical transfer function of one encoded channel in [0, 1] (IEC 61966-2-1).
fn srgb_decode(x: f32) -> f32 {
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Decodes an 8- or 16-bit PNG, taken as sRGB-encoded (the PNG default), to linear RGB;
/// alpha is ignored.
fn read_png(path: &Path) -> Result<RgbImage, EnvError> {
    let decode = |e: image::ImageError| EnvError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader =
        image::ImageReader::with_format(std::io::BufReader::new(file), image::ImageFormat::Png);
    let mut limits = image::Limits::default();
    limits.max_alloc = Some((MAX_PIXELS * 12) as u64);
    reader.limits(limits);
    let img = reader.decode().map_err(decode)?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    check_size(path, width, height)?;
    let rgb = img.into_rgb32f();
    let data = rgb
        .pixels()
        .map(|p| Rgb::new(srgb_decode(p[0]), srgb_decode(p[1]), srgb_decode(p[2])))
        .collect();
    Ok(RgbImage {
        width,
        height,
        data,
    })
}

/// Reads an `.hdr`, `.exr` or `.png` image by its (case-insensitive) extension.
fn read_image_file(path: &Path) -> Result<RgbImage, EnvError> {
    match extension(path).as_str() {
        "hdr" => read_hdr(path),
        "exr" => read_exr(path),
        "png" => read_png(path),
        ext => Err(EnvError::UnsupportedExtension {
            path: path.to_path_buf(),
            ext: ext.to_string(),
        }),
    }
}

/// Loads an equirectangular `.hdr` or `.exr` environment map (`docs/design.md`'s Mitsuba 3
/// lat-long convention: `u = 0` looks at −Z, `u = 0.25` at +X, the top row at +Y).
///
/// Validates the texels: with `sanitize` off, any NaN, infinite or negative texel is an
/// [`EnvError::BadTexels`]; with it on, they become 0 and are counted in the returned
/// [`TexelIssues`]. A map whose aspect is not 2:1 is accepted with a warning.
pub fn load_equirect(path: &Path, sanitize: bool) -> Result<(RgbImage, TexelIssues), EnvError> {
    require_exists(path)?;
    let ext = extension(path);
    if ext != "hdr" && ext != "exr" {
        return Err(EnvError::UnsupportedExtension {
            path: path.to_path_buf(),
            ext,
        });
    }
    let mut img = read_image_file(path)?;
    if img.width != 2 * img.height {
        tracing::warn!(
            "{}: {}x{} is not the 2:1 aspect of an equirectangular map; using it as one",
            path.display(),
            img.width,
            img.height
        );
    }
    let issues = validate(path, &mut img.data, img.width, None, sanitize)?;
    Ok((img, issues))
}

/// The file of `face` in a cube-face folder: the first of `px.hdr`, `px.exr`, `px.png`
/// (for `px`) that exists.
fn face_file(dir: &Path, face: Face) -> Result<PathBuf, EnvError> {
    let candidates: Vec<PathBuf> = FACE_EXTENSIONS
        .iter()
        .map(|ext| dir.join(format!("{}.{ext}", face.short_name())))
        .filter(|p| p.is_file())
        .collect();
    match candidates.as_slice() {
        [] => Err(EnvError::MissingFace {
            dir: dir.to_path_buf(),
            face: face.short_name(),
        }),
        [only] => Ok(only.clone()),
        [chosen, ..] => {
            tracing::warn!(
                "{}: several files for face {}; using {}",
                dir.display(),
                face.short_name(),
                chosen.display()
            );
            Ok(chosen.clone())
        }
    }
}

/// Loads a folder of six cube faces `px, nx, py, ny, pz, nz` (extension `.hdr`, `.exr` or
/// `.png`, looked for in that order). Each face image is used as it is: its pixel `(x, y)`
/// is texel `(x, y)` of that face in the Vulkan orientation of [`Face::direction`]
/// (`docs/design.md`), so the top-left pixel of `px` looks towards `(1, 1, 1)`.
///
/// All faces must be square and of one size; texels are validated as in [`load_equirect`],
/// with the face named in the position of the first bad texel.
pub fn load_cube_faces(dir: &Path, sanitize: bool) -> Result<(CubeMap, TexelIssues), EnvError> {
    require_exists(dir)?;
    let mut size = 0;
    let mut first_face = "";
    let mut data = Vec::new();
    let mut issues = TexelIssues::default();
    for face in Face::ALL {
        let path = face_file(dir, face)?;
        let mut img = read_image_file(&path)?;
        if img.width != img.height {
            return Err(EnvError::FaceNotSquare {
                path,
                width: img.width,
                height: img.height,
            });
        }
        if face == Face::PosX {
            size = img.width;
            first_face = face.short_name();
            data.reserve(6 * size * size);
        } else if img.width != size {
            return Err(EnvError::FaceSizeMismatch {
                path,
                width: img.width,
                height: img.height,
                first_face,
                size,
            });
        }
        issues.merge(&validate(
            &path,
            &mut img.data,
            img.width,
            Some(face),
            sanitize,
        )?);
        data.extend_from_slice(&img.data);
    }
    Ok((CubeMap { size, data }, issues))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_decode_inverts_the_encoder() {
        // Round trip through tonemap's encoder at points on both branches of the curve.
        const TOL: f32 = 1e-5; // f32 rounding of powf on values ≤ 1
        for x in [0.0f32, 0.002, 0.01, 0.18, 0.5, 1.0] {
            let y = srgb_decode(crate::tonemap::srgb_encode(x));
            assert!((y - x).abs() < TOL, "{x} -> {y}");
        }
    }

    #[test]
    fn scan_counts_each_category_and_first_position() {
        let mut data = vec![Rgb::ONE; 6];
        data[2] = Rgb::new(f32::NAN, 1.0, -1.0);
        data[4] = Rgb::new(0.0, f32::NEG_INFINITY, 0.0);
        data[5] = Rgb::new(0.0, 0.0, -0.5);
        let issues = scan_texels(&mut data, 3, Some(Face::NegY), true);
        assert_eq!((issues.nan, issues.inf, issues.negative), (1, 1, 2));
        assert_eq!(
            issues.first,
            Some(TexelPos {
                face: Some(Face::NegY),
                x: 2,
                y: 0
            })
        );
        assert_eq!(data[2], Rgb::ZERO);
        assert_eq!(data[4], Rgb::ZERO);
        assert_eq!(data[5], Rgb::ZERO);
        assert_eq!(data[0], Rgb::ONE);
    }
}
