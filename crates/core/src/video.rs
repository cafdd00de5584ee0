//! Videos written frame by frame, never held in memory and never left half-written: an
//! animated GIF (the `gif` crate: no external tool) or an MP4 (H.264) through an installed
//! `ffmpeg`, chosen by the output's extension ([`VideoFormat::of`]).
//!
//! Each frame (8-bit sRGB, [`VideoWriter::push_rgb8`]) goes to the encoder as soon as it is
//! given: the GIF encoder quantises it to its own palette of 256 colours (NeuQuant) and
//! writes it; an MP4's frames are piped to ffmpeg's standard input as raw RGB. Both write to
//! the temporary `.NAME.PID.partial` beside the destination (the convention of
//! [`crate::image_io`]); [`VideoWriter::finish`] renames it into place once the file is
//! complete (ffmpeg exited with success), and a writer dropped without `finish` (an error, a
//! cancelled recording, a panic) kills its ffmpeg and removes the temporary file.
//!
//! GIF frame delays are whole hundredths of a second: a rate of `fps` plays at
//! `100 / round(100 / fps)` frames per second (24 plays at 25). The MP4 is H.264 in
//! yuv420p, which needs an even width and height ([`check_video`]).

use crate::image_io::{partial_path, remove_stale_partials_once};
use std::ffi::OsString;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// Environment variable naming the ffmpeg to run (default: `ffmpeg` on `PATH`).
pub const FFMPEG_ENV: &str = "PEMLIGHT_FFMPEG";

/// The H.264 quality of MP4 outputs (ffmpeg's `-crf`: 0 lossless … 51; 18 is visually
/// lossless for rendered frames).
pub const MP4_CRF: u32 = 18;

/// The GIF encoder's NeuQuant sampling (1 best … 30 fastest; 10 is the `gif` crate's
/// recommended balance).
pub const GIF_SPEED: i32 = 10;

/// Most bytes of ffmpeg's error output kept for a message.
const MAX_STDERR: usize = 4096;

/// A video container, by the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VideoFormat {
    /// Animated GIF (`.gif`), written by the `gif` crate.
    Gif,
    /// H.264 in MP4 (`.mp4`), written by ffmpeg.
    Mp4,
}

impl VideoFormat {
    /// The format of `path`'s extension (case-insensitive), if it names a video.
    pub fn of(path: &Path) -> Option<VideoFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "gif" => Some(VideoFormat::Gif),
            "mp4" => Some(VideoFormat::Mp4),
            _ => None,
        }
    }
}

/// The frames of a video: their size and rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VideoSpec {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f32,
}

/// Why a video cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// The extension names no video format.
    #[error("{path}: a video is a .gif or an .mp4 file")]
    Format {
        /// The output.
        path: PathBuf,
    },
    /// MP4 was asked for and no usable ffmpeg was found.
    #[error(
        "{path}: MP4 (H.264) is written by ffmpeg, and {reason}; install it (Debian: \
         `apt-get install ffmpeg`, which scripts/install-deps.sh does) or write a .gif, which \
         needs no external tool"
    )]
    NoFfmpeg {
        /// The output.
        path: PathBuf,
        /// What is wrong with the ffmpeg found (or not found).
        reason: String,
    },
    /// A size or rate the format cannot hold.
    #[error("{path}: {reason}")]
    Spec {
        /// The output.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file or its temporary sibling could not be created, written or renamed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The output.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The encoder failed.
    #[error("cannot encode {path}: {message}")]
    Encode {
        /// The output.
        path: PathBuf,
        /// Why (ffmpeg's own message for MP4).
        message: String,
    },
}

/// The ffmpeg to run: [`FFMPEG_ENV`] when set, else `ffmpeg` (looked up on `PATH`).
pub fn ffmpeg_program() -> OsString {
    std::env::var_os(FFMPEG_ENV)
        .filter(|v| !v.is_empty())
        .unwrap_or_else(|| "ffmpeg".into())
}

/// Whether an ffmpeg that can encode H.264 (`libx264`) runs here; `Err` says why not.
pub fn ffmpeg_h264() -> Result<(), String> {
    let program = ffmpeg_program();
    let name = program.to_string_lossy().into_owned();
    let out = Command::new(&program)
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => format!("`{name}` is not installed (not on PATH)"),
            _ => format!("`{name}` cannot be run: {e}"),
        })?;
    if !out.status.success() {
        return Err(format!("`{name} -encoders` failed ({})", out.status));
    }
    if !String::from_utf8_lossy(&out.stdout).contains("libx264") {
        return Err(format!("`{name}` has no H.264 encoder (libx264)"));
    }
    Ok(())
}

/// Checks, before any frame is rendered, that a video of `spec` can be written to `path`:
/// a known extension, a size and rate the format holds, and for MP4 an ffmpeg with H.264.
/// Returns the format.
pub fn check_video(path: &Path, spec: &VideoSpec) -> Result<VideoFormat, VideoError> {
    let format = VideoFormat::of(path).ok_or_else(|| VideoError::Format {
        path: path.to_path_buf(),
    })?;
    let bad = |reason: String| VideoError::Spec {
        path: path.to_path_buf(),
        reason,
    };
    if spec.width == 0 || spec.height == 0 {
        return Err(bad(format!(
            "a frame of {}x{} has no pixels",
            spec.width, spec.height
        )));
    }
    if !(spec.fps.is_finite() && spec.fps > 0.0) {
        return Err(bad(format!("{} frames per second", spec.fps)));
    }
    match format {
        VideoFormat::Gif => {
            if spec.width > u16::MAX as u32 || spec.height > u16::MAX as u32 {
                return Err(bad(format!(
                    "a GIF frame is at most {0}x{0}, not {1}x{2}",
                    u16::MAX,
                    spec.width,
                    spec.height
                )));
            }
        }
        VideoFormat::Mp4 => {
            if !spec.width.is_multiple_of(2) || !spec.height.is_multiple_of(2) {
                return Err(bad(format!(
                    "H.264 in MP4 (yuv420p) needs an even width and height, not {}x{}",
                    spec.width, spec.height
                )));
            }
            ffmpeg_h264().map_err(|reason| VideoError::NoFfmpeg {
                path: path.to_path_buf(),
                reason,
            })?;
        }
    }
    Ok(format)
}

/// A running ffmpeg and the thread collecting its error output.
struct Ffmpeg {
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

impl Ffmpeg {
    /// Closes ffmpeg's input and waits for it; its message on failure.
    fn wait(&mut self) -> Result<(), String> {
        drop(self.stdin.take());
        let status = self.child.wait().map_err(|e| e.to_string())?;
        let stderr = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if status.success() {
            Ok(())
        } else {
            Err(format!("ffmpeg exited with {status}: {}", stderr.trim()))
        }
    }
}

enum Encoder {
    Gif(gif::Encoder<std::io::BufWriter<std::fs::File>>),
    Mp4(Ffmpeg),
}

/// A video being written (module docs).
pub struct VideoWriter {
    path: PathBuf,
    tmp: PathBuf,
    spec: VideoSpec,
    format: VideoFormat,
    encoder: Option<Encoder>,
    frames: usize,
}

impl std::fmt::Debug for VideoWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl VideoWriter {
    /// Starts a video of `spec` at `path` ([`check_video`] first): creates its temporary file,
    /// and for MP4 starts ffmpeg writing it.
    pub fn create(path: &Path, spec: VideoSpec) -> Result<VideoWriter, VideoError> {
        let format = check_video(path, &spec)?;
        let io = |source| VideoError::Io {
            path: path.to_path_buf(),
            source,
        };
        remove_stale_partials_once(path);
        let tmp = partial_path(path, std::process::id());
        let mut writer = VideoWriter {
            path: path.to_path_buf(),
            tmp: tmp.clone(),
            spec,
            format,
            encoder: None,
            frames: 0,
        };
        let encoder = match format {
            VideoFormat::Gif => {
                let file = std::fs::File::create(&tmp).map_err(io)?;
                let mut e = gif::Encoder::new(
                    std::io::BufWriter::new(file),
                    spec.width as u16,
                    spec.height as u16,
                    &[],
                )
                .map_err(|e| writer.encode_error(e))?;
                e.set_repeat(gif::Repeat::Infinite)
                    .map_err(|e| writer.encode_error(e))?;
                Encoder::Gif(e)
            }
            VideoFormat::Mp4 => {
                // Created here so that an unwritable folder fails as it does for a GIF, and
                // the drop guard owns the name from now on.
                std::fs::File::create(&tmp).map_err(io)?;
                Encoder::Mp4(spawn_ffmpeg(&tmp, &spec).map_err(|e| VideoError::NoFfmpeg {
                    path: path.to_path_buf(),
                    reason: format!(
                        "`{}` cannot be run: {e}",
                        ffmpeg_program().to_string_lossy()
                    ),
                })?)
            }
        };
        writer.encoder = Some(encoder);
        Ok(writer)
    }

    fn encode_error(&self, e: impl std::fmt::Display) -> VideoError {
        VideoError::Encode {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The format.
    pub fn format(&self) -> VideoFormat {
        self.format
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends one frame: `width · height · 3` bytes of 8-bit sRGB, rows from the top.
    pub fn push_rgb8(&mut self, rgb: &[u8]) -> Result<(), VideoError> {
        let (w, h) = (self.spec.width, self.spec.height);
        if rgb.len() != w as usize * h as usize * 3 {
            return Err(VideoError::Spec {
                path: self.path.clone(),
                reason: format!(
                    "frame {} has {} bytes, a {w}x{h} RGB frame {}",
                    self.frames,
                    rgb.len(),
                    w as usize * h as usize * 3
                ),
            });
        }
        let delay = gif_delay(self.spec.fps);
        match self.encoder.as_mut() {
            Some(Encoder::Gif(e)) => {
                let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, rgb, GIF_SPEED);
                frame.delay = delay;
                let result = e.write_frame(&frame);
                result.map_err(|e| self.encode_error(e))?;
            }
            Some(Encoder::Mp4(f)) => {
                let written = match f.stdin.as_mut() {
                    Some(stdin) => stdin.write_all(rgb),
                    None => Err(std::io::ErrorKind::BrokenPipe.into()),
                };
                if let Err(e) = written {
                    // ffmpeg stopped reading: its own message says why.
                    let why = f.wait().err().unwrap_or_else(|| e.to_string());
                    return Err(self.encode_error(why));
                }
            }
            None => return Err(self.encode_error("the video is already finished")),
        }
        self.frames += 1;
        Ok(())
    }

    /// Completes the file and renames it into place; returns the number of frames. A video
    /// with no frame is refused (and nothing is left).
    pub fn finish(mut self) -> Result<usize, VideoError> {
        if self.frames == 0 {
            return Err(self.encode_error("no frame was written"));
        }
        match self.encoder.take() {
            Some(Encoder::Gif(e)) => {
                let inner = e.into_inner().map_err(|e| self.encode_error(e))?;
                let file = inner
                    .into_inner()
                    .map_err(|e| self.encode_error(e.error()))?;
                file.sync_all().map_err(|source| VideoError::Io {
                    path: self.path.clone(),
                    source,
                })?;
            }
            Some(Encoder::Mp4(mut f)) => f.wait().map_err(|e| self.encode_error(e))?,
            None => return Err(self.encode_error("the video is already finished")),
        }
        std::fs::rename(&self.tmp, &self.path).map_err(|source| VideoError::Io {
            path: self.path.clone(),
            source,
        })?;
        // Renamed: nothing for the drop guard to remove.
        self.tmp = PathBuf::new();
        Ok(self.frames)
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if let Some(Encoder::Mp4(f)) = self.encoder.as_mut() {
            drop(f.stdin.take());
            let _ = f.child.kill();
            let _ = f.child.wait();
        }
        self.encoder = None;
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// A GIF frame's delay for `fps`, hundredths of a second (at least one).
pub fn gif_delay(fps: f32) -> u16 {
    (100.0 / fps).round().clamp(1.0, u16::MAX as f32) as u16
}

/// Starts ffmpeg encoding raw RGB frames of `spec` from its standard input into `tmp` (MP4).
fn spawn_ffmpeg(tmp: &Path, spec: &VideoSpec) -> std::io::Result<Ffmpeg> {
    let mut child = Command::new(ffmpeg_program())
        .args(["-hide_banner", "-loglevel", "error", "-y"])
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
        .arg("-video_size")
        .arg(format!("{}x{}", spec.width, spec.height))
        .arg("-framerate")
        .arg(format!("{}", spec.fps))
        .args([
            "-i", "pipe:0", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p",
        ])
        .arg("-crf")
        .arg(MP4_CRF.to_string())
        .args(["-movflags", "+faststart", "-f", "mp4"])
        .arg(tmp)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()?;
    let stdin = child.stdin.take();
    let stderr = child.stderr.take().map(|mut s| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let mut chunk = [0u8; 1024];
            while let Ok(n) = s.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                buf.extend_from_slice(&chunk[..n]);
                if buf.len() > MAX_STDERR {
                    buf.drain(..buf.len() - MAX_STDERR);
                }
            }
            String::from_utf8_lossy(&buf).into_owned()
        })
    });
    Ok(Ffmpeg {
        child,
        stdin,
        stderr,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: u32, h: u32, k: u8) -> Vec<u8> {
        (0..w * h)
            .flat_map(|i| [k.wrapping_mul(40), (i % 251) as u8, 255 - k])
            .collect()
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_gif_has_every_frame_at_its_size_and_rate() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("spin.gif");
        let spec = VideoSpec {
            width: 12,
            height: 7,
            fps: 20.0,
        };
        let mut v = VideoWriter::create(&path, spec).unwrap();
        for k in 0..3 {
            v.push_rgb8(&frame(12, 7, k)).unwrap();
            // Nothing at the destination until the video is complete.
            assert!(!path.exists());
        }
        assert_eq!(v.finish().unwrap(), 3);
        assert_eq!(names(dir.path()), ["spin.gif"]);
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut d = options
            .read_info(std::fs::File::open(&path).unwrap())
            .unwrap();
        assert_eq!((d.width(), d.height()), (12, 7));
        let mut decoded = Vec::new();
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!(f.delay, 5);
            decoded.push(f.buffer.to_vec());
        }
        assert_eq!(decoded.len(), 3);
        // The first channel steps by 40 per frame: the frames are in order and differ.
        assert_eq!(decoded[0][0], 0);
        assert!((decoded[2][0] as i32 - 80).abs() <= 8, "{}", decoded[2][0]);
    }

    #[test]
    fn an_unfinished_or_failed_video_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.gif");
        let spec = VideoSpec {
            width: 4,
            height: 4,
            fps: 10.0,
        };
        let mut v = VideoWriter::create(&path, spec).unwrap();
        v.push_rgb8(&frame(4, 4, 1)).unwrap();
        // A frame of the wrong size is refused; the writer is dropped without finish.
        let e = v.push_rgb8(&[0; 5]).unwrap_err().to_string();
        assert!(e.contains("cut.gif") && e.contains("48"), "{e}");
        drop(v);
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
        // No frame: refused, nothing left.
        let v = VideoWriter::create(&path, spec).unwrap();
        assert!(v.finish().is_err());
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
        // A folder that does not exist: an error naming the file.
        let e = VideoWriter::create(&dir.path().join("no/such.gif"), spec)
            .unwrap_err()
            .to_string();
        assert!(e.contains("such.gif"), "{e}");
    }

    #[test]
    fn formats_sizes_and_a_missing_ffmpeg_are_checked_first() {
        let spec = |w, h| VideoSpec {
            width: w,
            height: h,
            fps: 24.0,
        };
        assert_eq!(VideoFormat::of(Path::new("a.GIF")), Some(VideoFormat::Gif));
        assert_eq!(VideoFormat::of(Path::new("a.mp4")), Some(VideoFormat::Mp4));
        assert_eq!(VideoFormat::of(Path::new("a.png")), None);
        let e = check_video(Path::new("a.avi"), &spec(4, 4)).unwrap_err();
        assert!(matches!(e, VideoError::Format { .. }), "{e}");
        let e = check_video(Path::new("a.mp4"), &spec(5, 4)).unwrap_err();
        assert!(e.to_string().contains("even"), "{e}");
        let e = check_video(Path::new("a.gif"), &spec(70000, 4)).unwrap_err();
        assert!(e.to_string().contains("65535"), "{e}");
        assert_eq!(gif_delay(24.0), 4);
        assert_eq!(gif_delay(1000.0), 1);
    }
}
