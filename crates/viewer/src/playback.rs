//! Playing a scene's motion in the viewer: glTF animations, mesh sequences and the built-in
//! knot ([`pemlight_core::scene::Motion`]), with play / pause, a time, a speed and the choice
//! of animation. The clock is the wall clock times the speed; the time wraps over the
//! motion's period ([`Motion::period`]) so that the panel's slider covers it. Every frame
//! whose time, animation, sequence rate or environment rotation differs from what the
//! renderer shows poses the moving meshes again ([`Posed`]); a paused scene is not posed
//! again.

use pemlight_core::scene::file::MAX_TIME_S;
use pemlight_core::scene::Motion;

/// Largest playback speed (times real time) the panel and scripts accept, either way: beyond
/// it a 30-frames-per-second viewer skips most of a walk cycle between frames.
pub const MAX_SPEED: f32 = 16.0;

/// Slowest and fastest sequence rate the panel offers, frames per second (a script may set
/// any rate a scene file may: up to `pemlight_core::scene::sequence::MAX_SEQUENCE_FPS`).
pub const PANEL_FPS_RANGE: (f32, f32) = (1.0, 120.0);

/// The playback state (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Playback {
    /// Whether the clock runs.
    pub playing: bool,
    /// The time shown, seconds.
    pub time: f32,
    /// Seconds of motion per second of wall clock (negative: backwards).
    pub speed: f32,
    /// The glTF animation played (an index into [`Motion::animations`]); `None`: every rig
    /// at rest.
    pub animation: Option<usize>,
    /// The rate of the scene's mesh sequences, frames per second (`None` without any).
    pub sequence_fps: Option<f32>,
}

impl Playback {
    /// The playback of `motion` as loaded: its time and chosen animation, running when
    /// `playing` and anything moves.
    pub fn new(motion: &Motion, playing: bool) -> Playback {
        Playback {
            playing: playing && motion.moves(),
            time: motion.time,
            speed: 1.0,
            animation: motion.selected,
            sequence_fps: motion.sequences.first().map(|s| s.sequence.fps),
        }
    }

    /// Moves the clock on by `dt_s` seconds of wall clock when playing, wrapping over
    /// `period` (seconds) when there is one.
    pub fn advance(&mut self, dt_s: f64, period: Option<f32>) {
        if !self.playing {
            return;
        }
        let t = self.time as f64 + dt_s * self.speed as f64;
        self.time = wrap(t, period);
    }

    /// Sets the time, wrapped over `period` as the clock wraps it.
    pub fn set_time(&mut self, t: f32, period: Option<f32>) {
        self.time = wrap(t as f64, period);
    }
}

/// `t` wrapped into `[0, period)`, or kept within ±[`MAX_TIME_S`] without a period.
fn wrap(t: f64, period: Option<f32>) -> f32 {
    match period {
        Some(p) if p > 0.0 => {
            let w = t.rem_euclid(p as f64) as f32;
            // Rounding of the f64 → f32 cast may land on the period itself.
            if w >= p {
                0.0
            } else {
                w
            }
        }
        _ => t.clamp(-MAX_TIME_S as f64, MAX_TIME_S as f64) as f32,
    }
}

/// What the renderer's moving meshes show: the pose of this key. A frame whose key differs
/// poses them again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posed {
    /// The animation.
    pub animation: Option<usize>,
    /// The time, seconds.
    pub time: f32,
    /// The environment rotation the meshes are turned by, degrees.
    pub rotation: f32,
    /// The sequences' rate.
    pub sequence_fps: Option<f32>,
}

impl Posed {
    /// The key of `playback` under an environment rotation of `rotation` degrees.
    pub fn of(playback: &Playback, rotation: f32) -> Posed {
        Posed {
            animation: playback.animation,
            time: playback.time,
            rotation,
            sequence_fps: playback.sequence_fps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moving() -> Motion {
        Motion {
            knot: Some(0),
            time: 0.5,
            ..Motion::default()
        }
    }

    #[test]
    fn the_clock_runs_only_when_playing_and_wraps() {
        let mut p = Playback::new(&moving(), false);
        assert_eq!(p.time, 0.5);
        p.advance(1.0, Some(2.0));
        assert_eq!(p.time, 0.5, "paused");
        p.playing = true;
        p.advance(1.0, Some(2.0));
        assert_eq!(p.time, 1.5);
        p.advance(1.0, Some(2.0));
        assert!((p.time - 0.5).abs() < 1e-6, "wrapped: {}", p.time);
        p.speed = -2.0;
        p.advance(0.5, Some(2.0));
        assert!((p.time - 1.5).abs() < 1e-6, "backwards: {}", p.time);
        p.set_time(4.25, Some(2.0));
        assert!((p.time - 0.25).abs() < 1e-6);
        p.set_time(-1e9, None);
        assert_eq!(p.time, -MAX_TIME_S);
    }

    #[test]
    fn a_static_scene_does_not_play() {
        let p = Playback::new(&Motion::default(), true);
        assert!(!p.playing);
        assert!(Playback::new(&moving(), true).playing);
        assert_eq!(Playback::new(&moving(), true).sequence_fps, None);
    }

    #[test]
    fn the_key_changes_with_time_and_rotation() {
        let p = Playback::new(&moving(), false);
        let a = Posed::of(&p, 0.0);
        assert_eq!(a, Posed::of(&p, 0.0));
        assert_ne!(a, Posed::of(&p, 10.0));
        let mut q = p.clone();
        q.time = 0.75;
        assert_ne!(a, Posed::of(&q, 0.0));
    }
}
