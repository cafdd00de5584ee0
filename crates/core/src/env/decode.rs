//! Reading environment files: Radiance `.hdr`, OpenEXR `.exr` (any sample type and any
//! compression the `exr` crate reads), and folders of six `.hdr`/`.exr`/`.png` cube faces,
//! with the texel validation of the module docs.

use super::{EnvError, TexelIssues, TexelPos};
use crate::image_io::RgbImage;
use crate::input::{read_bounded, MAX_INPUT_BYTES};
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
///
/// The file is read within [`MAX_INPUT_BYTES`], its header parsed by the `image` crate, and
/// its run-length-encoded scanlines walked by [`check_hdr_scanlines`] before any pixel
/// storage is allocated: a header that declares more scanlines than the file holds (a 30-byte
/// file declaring 16384², which used to fill 3 GiB before failing) is refused at once.
fn read_hdr(path: &Path) -> Result<RgbImage, EnvError> {
    use image::ImageDecoder;
    let decode = |message: String| EnvError::Decode {
        path: path.to_path_buf(),
        message,
    };
    let bytes = read_bounded(path, MAX_INPUT_BYTES)?;
    let mut rest = bytes.as_slice();
    let (w, h) = image::codecs::hdr::HdrDecoder::new(&mut rest)
        .map_err(|e| decode(e.to_string()))?
        .dimensions();
    let (width, height) = (w as usize, h as usize);
    check_size(path, width, height)?;
    check_hdr_scanlines(rest, width, height).map_err(decode)?;
    let decoder =
        image::codecs::hdr::HdrDecoder::new(bytes.as_slice()).map_err(|e| decode(e.to_string()))?;
    let mut data = vec![Rgb::ZERO; width * height];
    decoder
        .read_image(bytemuck::cast_slice_mut(&mut data))
        .map_err(|e| decode(e.to_string()))?;
    Ok(RgbImage {
        width,
        height,
        data,
    })
}

/// Walks the `height` scanlines of `width` RGBE pixels in `body` (what follows the header)
/// without decoding them, in the two encodings the `image` crate reads (per-component RLE and
/// the old pixel RLE): an error when a scanline is cut short, overruns its width, or chains so
/// many run-length markers that the run length overflows. Allocates nothing; each step
/// consumes at least one byte, so it ends within the file's length.
fn check_hdr_scanlines(body: &[u8], width: usize, height: usize) -> Result<(), String> {
    let mut pos = 0usize;
    let truncated = |y: usize| {
        format!("the header declares {width}x{height} pixels, but the data ends in scanline {y}")
    };
    for y in 0..height {
        let mut take = |n: usize| -> Result<&[u8], String> {
            let chunk = body.get(pos..pos + n).ok_or_else(|| truncated(y))?;
            pos += n;
            Ok(chunk)
        };
        let first = take(4)?;
        if first[0] == 2 && first[1] == 2 && first[2] < 128 {
            // New RLE: four components, each a sequence of literal spans and runs.
            for _ in 0..4 {
                let mut x = 0usize;
                while x < width {
                    let code = take(1)?[0] as usize;
                    let (len, skip) = if code <= 128 {
                        (code, code)
                    } else {
                        (code - 128, 1)
                    };
                    if x + len > width {
                        return Err(format!("scanline {y} is longer than {width} pixels"));
                    }
                    take(skip)?;
                    x += len;
                }
            }
        } else {
            // Old RLE: pixels, where (1, 1, 1, n) repeats the previous pixel n · 256^k times
            // (k the number of markers before it in a chain).
            if first[..3] == [1, 1, 1] {
                return Err(format!("scanline {y} starts with a run-length marker"));
            }
            // The `image` crate multiplies its run multiplier by 256 after each marker of a
            // chain: the 8th would overflow it, and no real width needs more than 4.
            const MAX_CHAIN: u32 = 7;
            let (mut x, mut chain) = (1usize, 0u32);
            while x < width {
                let px = take(4)?;
                if px[..3] == [1, 1, 1] {
                    let run = (px[3] as usize) << (8 * chain.min(MAX_CHAIN));
                    chain += 1;
                    match x.checked_add(run) {
                        Some(end) if end <= width && chain <= MAX_CHAIN => x = end,
                        _ => return Err(format!("scanline {y}: a run past its {width} pixels")),
                    }
                } else {
                    chain = 0;
                    x += 1;
                }
            }
        }
    }
    Ok(())
}

/// Pixel storage filled by the `exr` crate's RGBA reader.
struct ExrPixels {
    width: usize,
    height: usize,
    /// Empty when the header's size is refused by [`check_size`].
    data: Vec<Rgb>,
}

/// Largest ratio of decoded to compressed pixel bytes each EXR compression can reach, for
/// the check that a file holds enough bytes for what its header declares
/// ([`check_exr_bytes`]): none 1; RLE 64 (a run of 128 bytes in 2); ZIP, ZIPS 1032 (deflate's
/// limit); PXR24 1376 (deflate on 24 of every 32 bits); B44/B44A 32/3 (a flat 4×4 block of
/// half floats in 3 bytes); PIZ and DWA 4096 (Huffman with run-length codes: bounded by no
/// simple figure, so generously).
fn exr_max_ratio(compression: exr::compression::Compression) -> f64 {
    use exr::compression::Compression;
    match compression {
        Compression::Uncompressed => 1.0,
        Compression::RLE => 64.0,
        Compression::ZIP1 | Compression::ZIP16 => 1032.0,
        Compression::PXR24 => 1376.0,
        Compression::B44 | Compression::B44A => 32.0 / 3.0,
        _ => 4096.0,
    }
}

/// What [`scan_exr_headers`] reads from an EXR header itself.
#[derive(Debug)]
struct ExrRawHeaders {
    /// Bytes up to the end of the header list (where the offset tables start).
    len: usize,
    /// Every header's `dataWindow` as stored: `(x_min, y_min, x_max, y_max)`.
    data_windows: Vec<[i32; 4]>,
}

/// Walks the attribute list of every header of an EXR file (magic number, version flags,
/// `name\0type\0size value` until an empty name; several such lists for multi-part files) and
/// keeps each `dataWindow` as the file stores it: the `exr` crate swaps an inverted window's
/// corners into a valid one (a 16 GiB request from an 8 KB file), so inversion is only visible
/// here. Allocates nothing beyond the list of windows.
fn scan_exr_headers(bytes: &[u8]) -> Result<ExrRawHeaders, String> {
    let cut = || "the header is cut short".to_string();
    if bytes.get(..4) != Some(&[0x76, 0x2f, 0x31, 0x01]) {
        return Err("not an OpenEXR file (wrong magic number)".into());
    }
    let flags = bytes
        .get(4..8)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .ok_or_else(cut)?;
    let multipart = flags & 0x1000 != 0;
    let mut pos = 8usize;
    // A null-terminated string at `pos`.
    let string = |pos: &mut usize| -> Result<&[u8], String> {
        let rest = bytes.get(*pos..).ok_or_else(cut)?;
        let end = rest.iter().position(|&b| b == 0).ok_or_else(cut)?;
        *pos += end + 1;
        Ok(&rest[..end])
    };
    let mut data_windows = Vec::new();
    loop {
        let mut window = None;
        loop {
            let name = string(&mut pos)?;
            if name.is_empty() {
                break;
            }
            let kind = string(&mut pos)?;
            let size = bytes
                .get(pos..pos + 4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .ok_or_else(cut)?;
            let size = usize::try_from(size)
                .map_err(|_| format!("attribute {} has a negative size", lossy(name)))?;
            pos += 4;
            let value = bytes.get(pos..pos + size).ok_or_else(cut)?;
            pos += size;
            if name == b"dataWindow" {
                if kind != b"box2i" || size != 16 {
                    return Err("dataWindow is not a box2i".into());
                }
                let v = |i: usize| {
                    i32::from_le_bytes([value[i], value[i + 1], value[i + 2], value[i + 3]])
                };
                window = Some([v(0), v(4), v(8), v(12)]);
            }
        }
        data_windows.push(window.ok_or("a header has no dataWindow")?);
        // A multi-part file ends its list of headers with one more empty header.
        if !multipart || bytes.get(pos) == Some(&0) {
            if multipart {
                pos += 1;
            }
            break;
        }
    }
    Ok(ExrRawHeaders {
        len: pos,
        data_windows,
    })
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Checks an EXR file's headers against the bytes it holds and [`MAX_PIXELS`] before the
/// `exr` crate decodes anything (it allocates offset tables and block buffers from the
/// header): every data window must be the right way round (`min ≤ max`) and within the pixel
/// budget, and the file must hold at least its offset tables, one chunk header per chunk and
/// the declared pixel bytes divided by its compression's largest ratio ([`exr_max_ratio`]).
fn check_exr_bytes(path: &Path, bytes: &[u8]) -> Result<(), EnvError> {
    let decode = |message: String| EnvError::Decode {
        path: path.to_path_buf(),
        message,
    };
    let raw = scan_exr_headers(bytes).map_err(decode)?;
    for &[x0, y0, x1, y1] in &raw.data_windows {
        if x1 < x0 || y1 < y0 {
            return Err(decode(format!(
                "inverted dataWindow ({x0}, {y0})–({x1}, {y1})"
            )));
        }
        let (w, h) = (
            (x1 as i64 - x0 as i64 + 1) as usize,
            (y1 as i64 - y0 as i64 + 1) as usize,
        );
        check_size(path, w, h)?;
    }
    let meta =
        exr::meta::MetaData::read_from_buffered(bytes, false).map_err(|e| decode(e.to_string()))?;
    let mut needed = raw.len as f64;
    for header in meta.headers.iter() {
        let (w, h) = (header.layer_size.width(), header.layer_size.height());
        check_size(path, w, h)?;
        if header.deep {
            // Deep parts are skipped by the reader (`no_deep_data`), never decoded.
            continue;
        }
        let chunk_header = match header.blocks {
            exr::meta::BlockDescription::ScanLines => 8,
            exr::meta::BlockDescription::Tiles(_) => 20,
        } + if meta.requirements.has_multiple_layers {
            4
        } else {
            0
        };
        let pixel_bytes: f64 = header
            .channels
            .list
            .iter()
            .map(|c| {
                let (sx, sy) = (c.sampling.x().max(1), c.sampling.y().max(1));
                (w.div_ceil(sx) * h.div_ceil(sy) * c.sample_type.bytes_per_sample()) as f64
            })
            .sum();
        needed += (header.chunk_count * (8 + chunk_header)) as f64
            + pixel_bytes / exr_max_ratio(header.compression);
    }
    if needed > bytes.len() as f64 {
        return Err(decode(format!(
            "the headers declare pixels needing at least {needed:.0} bytes, but the file has {}",
            bytes.len()
        )));
    }
    check_exr_chunks(&meta, raw.len, bytes).map_err(decode)
}

/// Checks that every chunk the offset tables point at holds the bytes its header declares.
/// The `exr` crate reserves a chunk's declared byte count before reading it, bounded only by
/// the largest block the part's tiles allow, and a tile description far larger than the image
/// (tiles of 4 million × 64 pixels on an 8 × 4 image) makes that hundreds of megabytes for a
/// file of 700 bytes. The tables themselves lie within the file ([`check_exr_bytes`] counted
/// them); a chunk whose offset or header lies outside it is left to the crate, which fails
/// reading it without allocating.
fn check_exr_chunks(
    meta: &exr::meta::MetaData,
    tables_start: usize,
    bytes: &[u8],
) -> Result<(), String> {
    let u64_at = |at: usize| -> Option<u64> {
        let b = bytes.get(at..at.checked_add(8)?)?;
        Some(u64::from_le_bytes(b.try_into().ok()?))
    };
    let i32_at = |at: usize| -> Option<i32> {
        let b = bytes.get(at..at.checked_add(4)?)?;
        Some(i32::from_le_bytes(b.try_into().ok()?))
    };
    let part_number = if meta.requirements.has_multiple_layers {
        4
    } else {
        0
    };
    let mut table = tables_start;
    for (part, header) in meta.headers.iter().enumerate() {
        let entries = header.chunk_count;
        if !header.deep {
            let coordinates = match header.blocks {
                exr::meta::BlockDescription::ScanLines => 4,
                exr::meta::BlockDescription::Tiles(_) => 16,
            };
            for k in 0..entries {
                let Some(offset) = table
                    .checked_add(k.saturating_mul(8))
                    .and_then(u64_at)
                    .and_then(|o| usize::try_from(o).ok())
                else {
                    continue;
                };
                let Some(size_at) = offset.checked_add(part_number + coordinates) else {
                    continue;
                };
                let Some(size) = i32_at(size_at) else {
                    continue;
                };
                let available = bytes.len().saturating_sub(size_at + 4);
                if size > 0 && size as usize > available {
                    return Err(format!(
                        "chunk {k} of part {part} declares {size} bytes, but only {available} \
                         follow it in the file"
                    ));
                }
            }
        }
        table = table.saturating_add(entries.saturating_mul(8));
    }
    Ok(())
}

/// Decodes the first RGB(A) layer of an OpenEXR file at its largest resolution level;
/// samples of any type (f16, f32, u32) are converted to `f32`, and alpha is ignored. The file
/// is read within [`MAX_INPUT_BYTES`] and checked by [`check_exr_bytes`] first.
fn read_exr(path: &Path) -> Result<RgbImage, EnvError> {
    use exr::prelude::{ReadChannels, ReadLayers};
    let bytes = read_bounded(path, MAX_INPUT_BYTES)?;
    check_exr_bytes(path, &bytes)?;
    let result = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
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
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes.as_slice()));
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
/// alpha is ignored. The file is read within [`MAX_INPUT_BYTES`], and its header's size
/// checked ([`check_size`], [`crate::input::check_png_size`]) before the pixels are decoded.
fn read_png(path: &Path) -> Result<RgbImage, EnvError> {
    let decode = |e: image::ImageError| EnvError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let bytes = read_bounded(path, MAX_INPUT_BYTES)?;
    let reader = || {
        let mut reader = image::ImageReader::with_format(
            std::io::Cursor::new(bytes.as_slice()),
            image::ImageFormat::Png,
        );
        let mut limits = image::Limits::default();
        limits.max_alloc = Some((MAX_PIXELS * 12) as u64);
        reader.limits(limits);
        reader
    };
    let (w, h) = reader().into_dimensions().map_err(decode)?;
    let (width, height) = (w as usize, h as usize);
    check_size(path, width, height)?;
    crate::input::check_png_size(width, height, &bytes).map_err(|message| EnvError::Decode {
        path: path.to_path_buf(),
        message,
    })?;
    let img = reader().decode().map_err(decode)?;
    if (img.width() as usize, img.height() as usize) != (width, height) {
        return Err(EnvError::Decode {
            path: path.to_path_buf(),
            message: "the decoded size differs from the header's".into(),
        });
    }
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
