//! Recording from the viewer (the panel's "record" button, a script's `record` step): a
//! turntable of the view (the camera about the subject, or the environment) or the scene's
//! animation, as an animated GIF or an MP4 ([`pemlight_core::video`]).
//!
//! A recording draws one frame per pass of the window's loop at full quality, at the view's
//! size (an MP4 at the even size below it), reads it back, tone-maps it as the window does
//! and hands it to the video writer, which streams it to the file: nothing is held but the
//! frame. Meanwhile the panel shows the progress and a "stop" button; stopping, or an error,
//! removes the partial file. When it ends, the camera, the environment rotation and the
//! animation's time are those from before it.

use crate::turntable::{frame_count, Turntable, TurntableMode};
use pemlight_core::scene::{Camera, Scene};
use pemlight_core::video::{VideoError, VideoFormat, VideoSpec, VideoWriter};
use std::path::PathBuf;

/// What a recording shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecordMotion {
    /// A turntable: one revolution over the recording.
    Turntable(TurntableMode),
    /// The scene's animation from the current time on.
    Animation,
}

impl std::str::FromStr for RecordMotion {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "animation" => Ok(RecordMotion::Animation),
            other => other.parse().map(RecordMotion::Turntable).map_err(|_| {
                format!("`{other}` is nothing to record (camera, environment or animation)")
            }),
        }
    }
}

impl std::fmt::Display for RecordMotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RecordMotion::Turntable(m) => m.fmt(f),
            RecordMotion::Animation => f.write_str("animation"),
        }
    }
}

/// A recording asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordRequest {
    /// The video, `.gif` or `.mp4`.
    pub path: PathBuf,
    /// What it shows.
    pub motion: RecordMotion,
    /// Its length, seconds.
    pub seconds: f32,
    /// Frames per second.
    pub fps: f32,
}

/// Longest recording, seconds.
pub const MAX_RECORD_S: f32 = 600.0;

/// Most frames per second of a recording.
pub const MAX_RECORD_FPS: f32 = 60.0;

impl RecordRequest {
    /// Checks the length and the rate; `Err` says what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= MAX_RECORD_S) {
            return Err(format!(
                "a recording of {} s: the length must be in (0, {MAX_RECORD_S}] s",
                self.seconds
            ));
        }
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= MAX_RECORD_FPS) {
            return Err(format!(
                "{} frames per second: the rate must be in (0, {MAX_RECORD_FPS}]",
                self.fps
            ));
        }
        Ok(())
    }
}

/// What the viewer shows before a recording, restored after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Restore {
    /// The camera.
    pub camera: Camera,
    /// The environment rotation, degrees.
    pub env_rotate: f32,
    /// The animation's time, seconds.
    pub time: f32,
    /// Whether the animation played.
    pub playing: bool,
}

/// A recording under way (module docs).
#[derive(Debug)]
pub struct Recording {
    /// What was asked.
    pub request: RecordRequest,
    /// Frames in all.
    pub frames: usize,
    /// The next frame to draw.
    pub next: usize,
    /// The size of its frames.
    pub size: (u32, u32),
    /// What to restore.
    pub restore: Restore,
    turntable: Option<Turntable>,
    writer: VideoWriter,
}

/// The size of a recording of a view of `view` pixels in `format`: the view's, the even size
/// below it for MP4 (H.264's yuv420p).
pub fn record_size(view: (u32, u32), format: Option<VideoFormat>) -> (u32, u32) {
    match format {
        Some(VideoFormat::Mp4) => ((view.0 & !1).max(2), (view.1 & !1).max(2)),
        _ => view,
    }
}

/// One frame's state: the camera (scene frame), the environment rotation, and the time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameState {
    /// The camera, at the recording's size.
    pub camera: Camera,
    /// The environment rotation, degrees.
    pub env_rotate: f32,
    /// The animation's time, seconds.
    pub time: f32,
}

impl Recording {
    /// Starts `request` of `scene` from `restore` at a view of `view` pixels: opens the
    /// video (its temporary file; ffmpeg for MP4).
    pub fn start(
        request: RecordRequest,
        scene: &Scene,
        restore: Restore,
        view: (u32, u32),
    ) -> Result<Recording, VideoError> {
        let size = record_size(view, VideoFormat::of(&request.path));
        let writer = VideoWriter::create(
            &request.path,
            VideoSpec {
                width: size.0,
                height: size.1,
                fps: request.fps,
            },
        )?;
        let turntable = match request.motion {
            RecordMotion::Turntable(mode) => Some(Turntable::of(scene, mode, request.seconds)),
            RecordMotion::Animation => None,
        };
        Ok(Recording {
            frames: frame_count(request.seconds, request.fps),
            next: 0,
            size,
            restore,
            turntable,
            writer,
            request,
        })
    }

    /// The state of the next frame.
    pub fn state(&self) -> FrameState {
        let k = self.next;
        let fps = self.request.fps;
        let base = Camera {
            width: self.size.0,
            height: self.size.1,
            ..self.restore.camera
        };
        match &self.turntable {
            Some(t) => FrameState {
                camera: t.camera(&base, k, fps),
                env_rotate: self.restore.env_rotate + t.env_rotation(k, fps),
                time: self.restore.time,
            },
            None => FrameState {
                camera: base,
                env_rotate: self.restore.env_rotate,
                time: self.restore.time + k as f32 / fps,
            },
        }
    }

    /// Appends the next frame (8-bit sRGB rows of the recording's size); `true` when it was
    /// the last.
    pub fn push(&mut self, rgb: &[u8]) -> Result<bool, VideoError> {
        self.writer.push_rgb8(rgb)?;
        self.next += 1;
        Ok(self.next >= self.frames)
    }

    /// Completes the video; its frame count.
    pub fn finish(self) -> Result<usize, VideoError> {
        self.writer.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motions_parse_and_requests_are_checked() {
        assert_eq!(
            "environment".parse::<RecordMotion>().unwrap(),
            RecordMotion::Turntable(TurntableMode::Environment)
        );
        assert_eq!(
            "animation".parse::<RecordMotion>(),
            Ok(RecordMotion::Animation)
        );
        assert!("dance"
            .parse::<RecordMotion>()
            .unwrap_err()
            .contains("animation"));
        let r = RecordRequest {
            path: "a.gif".into(),
            motion: RecordMotion::Animation,
            seconds: 2.0,
            fps: 12.0,
        };
        assert!(r.check().is_ok());
        assert!(RecordRequest {
            seconds: 0.0,
            ..r.clone()
        }
        .check()
        .is_err());
        assert!(RecordRequest { fps: 1e9, ..r }.check().is_err());
        assert_eq!(record_size((641, 361), Some(VideoFormat::Mp4)), (640, 360));
        assert_eq!(record_size((641, 361), Some(VideoFormat::Gif)), (641, 361));
    }
}
