//! Texture images: decoding PNG and JPEG bytes within the pixel budget into a [`Texture`]
//! with its MIP chain (glTF's embedded and referenced images, MTL maps, scene-file textures),
//! and reading image files that a mesh or scene file names, each (file, colour space) once.
//!
//! Every failure is an error naming the file that refers to the image, the image and, where
//! the caller gives one, the material and slot (docs/design.md "Textures", the bad-input rule):
//! a missing file is [`SceneError::MissingTexture`]; one that cannot be read, is corrupt, is
//! of another kind than PNG or JPEG, or holds more than [`crate::env::MAX_PIXELS`] pixels is
//! [`SceneError::Texture`].

use super::texture::{ColorSpace, Texture};
use super::SceneError;
use crate::input::read_bounded;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest texture file read, bytes (256 MiB: a 8192² RGBA PNG at worst compression is
/// 256 MiB; the pixel budget refuses larger images anyway).
pub const MAX_TEXTURE_FILE_BYTES: u64 = 256 << 20;

/// A decoded image as 8-bit RGBA texels of `color_space` (16-bit channels are rounded to
/// 8 bits, what the GPU stores), with its MIP chain.
fn texture_of(
    img: image::DynamicImage,
    name: &str,
    color_space: ColorSpace,
) -> Result<Texture, String> {
    let (width, height) = (img.width() as usize, img.height() as usize);
    let texels = img.to_rgba8().pixels().map(|p| p.0).collect();
    Texture::new(name, width, height, texels, color_space)
}

/// Decodes an embedded or referenced image (PNG or JPEG, by `mime` or else by its bytes)
/// within the pixel budget of environment maps ([`crate::env::MAX_PIXELS`]): the header's
/// size is checked against the budget and against the bytes present (PNG:
/// [`crate::input::check_png_size`]; JPEG: at least one bit per 8×8 block) before any pixel
/// storage is allocated.
pub fn decode_image_bytes(
    bytes: &[u8],
    mime: Option<&str>,
    name: &str,
    color_space: ColorSpace,
) -> Result<Texture, String> {
    use image::ImageFormat;
    let format = match mime {
        Some("image/png") => ImageFormat::Png,
        Some("image/jpeg") => ImageFormat::Jpeg,
        Some(other) => return Err(format!("unsupported image type {other:?}")),
        None => image::guess_format(bytes)
            .map_err(|e| format!("not an image this renderer reads (PNG or JPEG): {e}"))?,
    };
    if !matches!(format, ImageFormat::Png | ImageFormat::Jpeg) {
        return Err(format!(
            "unsupported image format {format:?} (PNG and JPEG are read)"
        ));
    }
    let max = crate::env::MAX_PIXELS;
    let reader = || {
        let mut r = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
        let mut limits = image::Limits::default();
        limits.max_alloc = Some((max * 16) as u64);
        r.limits(limits);
        r
    };
    let (w, h) = reader().into_dimensions().map_err(|e| e.to_string())?;
    let (w, h) = (w as usize, h as usize);
    if w == 0 || h == 0 || w.saturating_mul(h) > max {
        return Err(format!("{w}×{h} pixels (at most {max}, none zero)"));
    }
    match format {
        ImageFormat::Png => crate::input::check_png_size(w, h, bytes)?,
        ImageFormat::Jpeg => {
            // Every 8×8 block of every component takes at least one bit (its DC code, also
            // in a progressive first scan): with 4:2:0 subsampling six blocks per 16×16
            // pixels, at most 1024 bytes of RGB out per byte in; 2048 leaves slack.
            const JPEG_MAX_RATIO: usize = 2048;
            if w.saturating_mul(h).saturating_mul(3) / JPEG_MAX_RATIO > bytes.len() {
                return Err(format!(
                    "the header declares {w}×{h} pixels, more than {} bytes of JPEG can hold",
                    bytes.len()
                ));
            }
        }
        _ => {}
    }
    let img = reader().decode().map_err(|e| e.to_string())?;
    texture_of(img, name, color_space)
}

/// Image files already decoded, by (file, colour space).
#[derive(Debug, Default)]
pub struct TextureFiles {
    cache: HashMap<(PathBuf, ColorSpace), Arc<Texture>>,
}

impl TextureFiles {
    /// An empty cache.
    pub fn new() -> TextureFiles {
        TextureFiles::default()
    }

    /// The image `file` decoded as `color_space`, once per pair. `referrer` is the file that
    /// names it (for messages) and `what` says which material and slot uses it (`"the map_Kd
    /// of material 'cloth'"`).
    pub fn load(
        &mut self,
        referrer: &Path,
        file: &Path,
        color_space: ColorSpace,
        what: &str,
    ) -> Result<Arc<Texture>, SceneError> {
        let key = (file.to_path_buf(), color_space);
        if let Some(t) = self.cache.get(&key) {
            return Ok(t.clone());
        }
        if !file.exists() {
            return Err(SceneError::MissingTexture {
                path: referrer.to_path_buf(),
                texture: file.to_path_buf(),
            });
        }
        let texture_err = |message: String| SceneError::Texture {
            path: referrer.to_path_buf(),
            texture: file.display().to_string(),
            message: format!("{message} ({what})"),
        };
        let bytes =
            read_bounded(file, MAX_TEXTURE_FILE_BYTES).map_err(|e| texture_err(e.to_string()))?;
        let name = file.display().to_string();
        let t =
            Arc::new(decode_image_bytes(&bytes, None, &name, color_space).map_err(texture_err)?);
        self.cache.insert(key, t.clone());
        Ok(t)
    }
}
