//! Writing images without ever leaving a half-written file behind, and the small RGB image
//! types the tools pass around.
//!
//! Every writer renders into a temporary file in the destination's folder and renames it into
//! place only once the encoder has succeeded, so that a failed run leaves no output file.

use crate::Rgb;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors of image output.
#[derive(Debug, thiserror::Error)]
pub enum ImageWriteError {
    /// The file or its temporary sibling could not be created, written or renamed.
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The encoder refused the data.
    #[error("cannot encode {path}: {message}")]
    Encode { path: PathBuf, message: String },
}

/// A linear RGB `f32` image, rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    /// `width · height` pixels, row-major.
    pub data: Vec<Rgb>,
}

impl RgbImage {
    /// A `width × height` image filled with `value`.
    pub fn filled(width: usize, height: usize, value: Rgb) -> RgbImage {
        RgbImage {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Pixel `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        self.data[y * self.width + x]
    }

    /// Mutable pixel `(x, y)`.
    #[inline]
    pub fn get_mut(&mut self, x: usize, y: usize) -> &mut Rgb {
        &mut self.data[y * self.width + x]
    }
}

/// Runs `write` on a temporary file next to `path`, then renames the result onto `path`.
/// On any error the temporary file is removed and `path` is left as it was.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), ImageWriteError>,
) -> Result<(), ImageWriteError> {
    let io = |source| ImageWriteError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.partial", std::process::id()));
    let result = (|| {
        let file = std::fs::File::create(&tmp).map_err(io)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        w.flush().map_err(io)?;
        drop(w);
        std::fs::rename(&tmp, path).map_err(io)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes 8-bit sRGB pixels (`width · height · 3` bytes) as a PNG.
pub fn write_png_rgb8(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<(), ImageWriteError> {
    write_atomically(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
            .map_err(|e| ImageWriteError::Encode {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
    })
}

use image::ImageEncoder;

/// Tone-maps a linear image and writes it as an sRGB PNG.
pub fn write_png_tonemapped(
    path: &Path,
    img: &RgbImage,
    tonemap: crate::tonemap::ToneMapper,
    exposure: f32,
) -> Result<(), ImageWriteError> {
    let mut bytes = Vec::with_capacity(img.data.len() * 3);
    for &c in &img.data {
        bytes.extend_from_slice(&tonemap.to_srgb8(c, exposure));
    }
    write_png_rgb8(path, img.width as u32, img.height as u32, &bytes)
}

/// Writes a linear image as a 32-bit float RGB OpenEXR file.
pub fn write_exr(path: &Path, img: &RgbImage) -> Result<(), ImageWriteError> {
    use exr::prelude::*;
    let (w, h) = (img.width, img.height);
    let pixels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let c = img.data[p.y() * w + p.x()];
        (c.x, c.y, c.z)
    });
    let image = Image::from_channels((w, h), pixels);
    write_atomically(path, |out| {
        let mut buf = std::io::Cursor::new(Vec::new());
        image
            .write()
            .to_buffered(&mut buf)
            .map_err(|e| ImageWriteError::Encode {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        out.write_all(buf.get_ref())
            .map_err(|source| ImageWriteError::Io {
                path: path.to_path_buf(),
                source,
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.png");
        let r = write_atomically(&path, |_| {
            Err(ImageWriteError::Encode {
                path: path.clone(),
                message: "refused".into(),
            })
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn exr_round_trips_through_the_exr_crate() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.exr");
        let mut img = RgbImage::filled(3, 2, Rgb::ZERO);
        *img.get_mut(2, 1) = Rgb::new(1.5, 2.5, 1e5);
        write_exr(&path, &img).unwrap();
        let back = exr::prelude::read_first_rgba_layer_from_file(
            &path,
            |res, _| vec![[0f32; 3]; res.width() * res.height()],
            |px: &mut Vec<[f32; 3]>, p, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[p.y() * 3 + p.x()] = [r, g, b]
            },
        )
        .unwrap();
        assert_eq!(back.layer_data.channel_data.pixels[5], [1.5, 2.5, 1e5]);
    }
}
