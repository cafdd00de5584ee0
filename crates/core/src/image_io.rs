//! Writing images without ever leaving a half-written file behind, and the small RGB image
//! types the tools pass around.
//!
//! Every writer renders into a temporary file in the destination's folder,
//! `.NAME.PID.partial`, and renames it into place only once the encoder has succeeded, so that
//! a failed run leaves no output file. The temporary file is removed on every error path (a
//! panic in the encoder included); those left by a process that was killed (a PID no longer
//! running) are removed by the next process's first write into that folder. An image and its
//! companion in the other format ([`write_image_pair`]) are both written to temporary files
//! first and renamed together, so that the two never disagree.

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

/// The folder of `path` (`.` for a bare file name) and its file name.
fn dir_and_name(path: &Path) -> (PathBuf, String) {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    (dir, name)
}

/// The temporary file of `path` written by process `pid`.
pub(crate) fn partial_path(path: &Path, pid: u32) -> PathBuf {
    let (dir, name) = dir_and_name(path);
    dir.join(format!(".{name}.{pid}.partial"))
}

/// Whether process `pid` is running; `None` where the system cannot tell (no `/proc`).
fn process_alive(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return None;
    }
    Some(proc.join(pid.to_string()).exists())
}

/// Removes the temporary files in `path`'s folder left by processes that are no longer
/// running (a run killed during a write), those of `path` among them. Those of running
/// processes (another write to the same path right now), files that do not have the exact
/// `.NAME.PID.partial` form and everything where liveness cannot be told are left alone.
/// Returns how many were removed.
pub fn remove_stale_partials(path: &Path) -> usize {
    let (dir, _) = dir_and_name(path);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(file_name) = file_name.to_str() else {
            continue;
        };
        let Some(pid) = file_name
            .strip_prefix('.')
            .and_then(|rest| rest.strip_suffix(".partial"))
            .and_then(|rest| rest.rsplit_once('.'))
            .map(|(_, pid)| pid)
            .filter(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file
            && pid != std::process::id()
            && process_alive(pid) == Some(false)
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// [`remove_stale_partials`] once per folder and process: the first write into a folder
/// clears what killed runs left there, and a long sequence does not list its growing folder
/// again for every frame.
pub(crate) fn remove_stale_partials_once(path: &Path) {
    static DONE: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());
    let (dir, _) = dir_and_name(path);
    let dir = dir.canonicalize().unwrap_or(dir);
    let mut done = DONE.lock().unwrap_or_else(|e| e.into_inner());
    if !done.contains(&dir) {
        remove_stale_partials(path);
        done.push(dir);
    }
}

/// A finished temporary file waiting to be renamed onto its destination; dropped without
/// [`Staged::commit`] (an error, a panic), it removes the temporary file.
struct Staged {
    tmp: PathBuf,
    path: PathBuf,
    armed: bool,
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

impl Staged {
    fn commit(mut self) -> Result<(), ImageWriteError> {
        std::fs::rename(&self.tmp, &self.path).map_err(|source| ImageWriteError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.armed = false;
        Ok(())
    }
}

/// Writes a temporary file next to `path` with `write` (stale ones removed first).
fn stage(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), ImageWriteError>,
) -> Result<Staged, ImageWriteError> {
    let io = |source| ImageWriteError::Io {
        path: path.to_path_buf(),
        source,
    };
    remove_stale_partials_once(path);
    let tmp = partial_path(path, std::process::id());
    let file = std::fs::File::create(&tmp).map_err(io)?;
    // From here on the guard removes the temporary file on any early return or unwinding.
    let staged = Staged {
        tmp,
        path: path.to_path_buf(),
        armed: true,
    };
    let mut w = std::io::BufWriter::new(file);
    write(&mut w)?;
    w.flush().map_err(io)?;
    drop(w);
    Ok(staged)
}

/// Runs `write` on a temporary file next to `path`, then renames the result onto `path`.
/// On any error the temporary file is removed and `path` is left as it was.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), ImageWriteError>,
) -> Result<(), ImageWriteError> {
    stage(path, write)?.commit()
}

/// What writes one file's bytes (into its temporary file) for [`write_together`].
pub type FileWriter<'a> =
    Box<dyn FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), ImageWriteError> + 'a>;

/// Writes several files that belong together (an image in two formats): every one to its
/// temporary file first; only when all of them are complete are the old destinations removed
/// and the new files renamed into place. So the set is either all new, or (a failure or a
/// kill between the renames) some files are missing; never an old file beside a new one. On a
/// failure before the renames nothing at the destinations changes; on one during them, the
/// files of the set already renamed are removed too.
pub fn write_together(files: Vec<(&Path, FileWriter<'_>)>) -> Result<(), ImageWriteError> {
    let mut staged = Vec::with_capacity(files.len());
    for (path, write) in files {
        staged.push(stage(path, write)?);
    }
    let destinations: Vec<PathBuf> = staged.iter().map(|s| s.path.clone()).collect();
    let remove_all = |paths: &[PathBuf]| {
        for p in paths {
            let _ = std::fs::remove_file(p);
        }
    };
    for p in &destinations {
        match std::fs::remove_file(p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                remove_all(&destinations);
                return Err(ImageWriteError::Io {
                    path: p.clone(),
                    source,
                });
            }
        }
    }
    for s in staged {
        if let Err(e) = s.commit() {
            remove_all(&destinations);
            return Err(e);
        }
    }
    Ok(())
}

/// Writes 8-bit sRGB pixels (`width · height · 3` bytes) as a PNG.
pub fn write_png_rgb8(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<(), ImageWriteError> {
    write_atomically(path, |w| encode_png_rgb8(w, path, width, height, rgb))
}

fn encode_png_rgb8(
    w: &mut impl Write,
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<(), ImageWriteError> {
    image::codecs::png::PngEncoder::new(w)
        .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| ImageWriteError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

use image::ImageEncoder;

/// The 8-bit sRGB bytes (RGB, rows from the top) of a linear image under a tone map, as every
/// PNG and video frame pemlight writes has them.
pub fn tonemapped_bytes(
    img: &RgbImage,
    tonemap: crate::tonemap::ToneMapper,
    exposure: f32,
) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(img.data.len() * 3);
    for &c in &img.data {
        bytes.extend_from_slice(&tonemap.to_srgb8(c, exposure));
    }
    bytes
}

/// Tone-maps a linear image and writes it as an sRGB PNG.
pub fn write_png_tonemapped(
    path: &Path,
    img: &RgbImage,
    tonemap: crate::tonemap::ToneMapper,
    exposure: f32,
) -> Result<(), ImageWriteError> {
    let bytes = tonemapped_bytes(img, tonemap, exposure);
    write_png_rgb8(path, img.width as u32, img.height as u32, &bytes)
}

/// The encoding of every EXR file written here: the exr crate's default (RLE, tiles of 64²)
/// with the tiles stored in increasing order. The crate compresses tiles on several threads
/// and, with an unspecified line order, writes them in the order they finish, so two runs on
/// the same image gave different bytes; in increasing order it sorts them first, and the same
/// image always gives the same file.
pub const EXR_ENCODING: exr::prelude::Encoding = exr::prelude::Encoding {
    line_order: exr::prelude::LineOrder::Increasing,
    ..exr::prelude::Encoding::FAST_LOSSLESS
};

/// Encodes a linear image as a 32-bit float RGB OpenEXR file into `out`.
fn encode_exr(out: &mut impl Write, path: &Path, img: &RgbImage) -> Result<(), ImageWriteError> {
    use exr::prelude::*;
    let (w, h) = (img.width, img.height);
    let pixels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let c = img.data[p.y() * w + p.x()];
        (c.x, c.y, c.z)
    });
    let image = Image::from_encoded_channels((w, h), EXR_ENCODING, pixels);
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
}

/// Writes a linear image as a 32-bit float RGB OpenEXR file ([`EXR_ENCODING`]).
pub fn write_exr(path: &Path, img: &RgbImage) -> Result<(), ImageWriteError> {
    write_atomically(path, |out| encode_exr(out, path, img))
}

/// Writes a linear image as an EXR at `exr` and its tone-mapped sRGB PNG at `png`, together
/// ([`write_together`]): the two files always show the same image.
pub fn write_image_pair(
    png: &Path,
    exr: &Path,
    img: &RgbImage,
    tonemap: crate::tonemap::ToneMapper,
    exposure: f32,
) -> Result<(), ImageWriteError> {
    let bytes = tonemapped_bytes(img, tonemap, exposure);
    let (w, h) = (img.width as u32, img.height as u32);
    write_together(vec![
        (exr, Box::new(|out| encode_exr(out, exr, img))),
        (png, Box::new(|out| encode_png_rgb8(out, png, w, h, &bytes))),
    ])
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

    /// The `.partial` files in `dir`.
    fn partials(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".partial"))
            .collect()
    }

    /// The PID of a process that has exited (a child that ran `true`).
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[test]
    fn a_killed_writers_partial_is_removed_by_the_next_write() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.png");
        let stale = partial_path(&path, dead_pid());
        std::fs::write(&stale, b"half").unwrap();
        // A running process's partial (PID 1 always runs) and files of other forms are kept.
        let live = partial_path(&path, 1);
        std::fs::write(&live, b"busy").unwrap();
        let odd = dir.path().join(".x.png.12ab.partial");
        std::fs::write(&odd, b"not ours").unwrap();
        write_png_rgb8(&path, 1, 1, &[1, 2, 3]).unwrap();
        assert!(!stale.exists(), "the stale partial stayed");
        assert!(live.exists() && odd.exists());
        assert!(path.exists());
        // A later write in the same folder does not list it again, but the next process
        // (here: the function itself) clears what a killed writer left since.
        let again = partial_path(&dir.path().join("y.png"), dead_pid());
        std::fs::write(&again, b"half").unwrap();
        write_png_rgb8(&path, 1, 1, &[1, 2, 3]).unwrap();
        assert!(again.exists());
        assert_eq!(remove_stale_partials(&path), 1);
        assert!(!again.exists());
    }

    #[test]
    fn a_panicking_encoder_leaves_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.exr");
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomically(&path, |w| {
                w.write_all(b"some bytes").unwrap();
                panic!("encoder bug")
            });
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_pair_is_replaced_together_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let (png, exr) = (dir.path().join("a.png"), dir.path().join("a.exr"));
        let tm = crate::tonemap::ToneMapper::Clamp;
        let old = RgbImage::filled(2, 2, Rgb::splat(0.25));
        write_image_pair(&png, &exr, &old, tm, 0.0).unwrap();
        let (old_png, old_exr) = (std::fs::read(&png).unwrap(), std::fs::read(&exr).unwrap());
        // The second file's encoder fails: both old files stay, no partial is left.
        let r = write_together(vec![
            (
                exr.as_path(),
                Box::new(|w| {
                    w.write_all(b"new exr").unwrap();
                    Ok(())
                }),
            ),
            (
                png.as_path(),
                Box::new(|_| {
                    Err(ImageWriteError::Encode {
                        path: png.clone(),
                        message: "refused".into(),
                    })
                }),
            ),
        ]);
        assert!(r.is_err());
        assert_eq!(std::fs::read(&png).unwrap(), old_png);
        assert_eq!(std::fs::read(&exr).unwrap(), old_exr);
        assert!(
            partials(dir.path()).is_empty(),
            "{:?}",
            partials(dir.path())
        );
        // A rename that fails (the PNG's destination is a non-empty folder) removes both.
        std::fs::remove_file(&png).unwrap();
        std::fs::create_dir(&png).unwrap();
        std::fs::write(png.join("keep"), b"").unwrap();
        let new = RgbImage::filled(2, 2, Rgb::splat(0.75));
        assert!(write_image_pair(&png, &exr, &new, tm, 0.0).is_err());
        assert!(!exr.exists(), "a new EXR stayed without its PNG");
        assert!(
            partials(dir.path()).is_empty(),
            "{:?}",
            partials(dir.path())
        );
        // And a successful write replaces both.
        std::fs::remove_dir_all(&png).unwrap();
        write_image_pair(&png, &exr, &old, tm, 0.0).unwrap();
        write_image_pair(&png, &exr, &new, tm, 0.0).unwrap();
        assert_ne!(std::fs::read(&png).unwrap(), old_png);
        assert_ne!(std::fs::read(&exr).unwrap(), old_exr);
    }

    /// The same image gives the same EXR bytes, run after run. The image has many tiles of
    /// different content, so that the encoder's threads finish them in varying order.
    #[test]
    fn exr_bytes_are_the_same_for_the_same_image() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (640, 384);
        let mut img = RgbImage::filled(w, h, Rgb::ZERO);
        let mut state = 0x2545_f491_u32;
        for (i, px) in img.data.iter_mut().enumerate() {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            // Noisy tiles (slow to compress) beside flat ones (fast).
            let noisy = (i % w / 64 + i / w / 64) % 2 == 0;
            *px = if noisy {
                Rgb::splat(state as f32 / u32::MAX as f32)
            } else {
                Rgb::ONE
            };
        }
        let path = dir.path().join("x.exr");
        write_exr(&path, &img).unwrap();
        let first = std::fs::read(&path).unwrap();
        let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
        assert_eq!(
            meta.headers[0].line_order,
            exr::meta::attribute::LineOrder::Increasing
        );
        for run in 1..6 {
            write_exr(&path, &img).unwrap();
            assert!(std::fs::read(&path).unwrap() == first, "run {run} differs");
        }
    }
}
