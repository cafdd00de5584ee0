//! The window's layout: the control panel on the right, the 3D view in the rest.
//!
//! The view is the window minus the panel: the renderer's frame, its aspect and the camera's
//! framing follow it, so nothing of the subject lies under the panel. The panel can be
//! resized (drag its edge, or a script's `panel WIDTH`) and collapsed (the `P` key, its
//! "hide" button, or a script's `panel closed`); collapsed, a small "panel" button stays in
//! the view's top-right corner and the view takes the whole window. A window too narrow for
//! the panel beside a view of [`MIN_VIEW_WIDTH`] pixels collapses it and says so.
//!
//! When the view changes size, the camera keeps its field of view, target and direction and
//! moves along its axis so that the circle it sees (the narrower of the vertical and the
//! horizontal field) keeps its size: a subject framed to fit the view stays framed, whatever
//! the panel and the window do ([`refit`]).

use pemlight_core::scene::camera::narrow_half_fov;
use pemlight_core::scene::Camera;

/// Narrowest panel, logical points.
pub const MIN_PANEL_WIDTH: f32 = 220.0;
/// The panel's width when the viewer opens, logical points.
pub const DEFAULT_PANEL_WIDTH: f32 = 300.0;
/// Narrowest view beside an open panel, pixels.
pub const MIN_VIEW_WIDTH: u32 = 160;
/// Lowest window that shows the panel, pixels (its heading, the messages and a control).
pub const MIN_PANEL_HEIGHT: u32 = 120;

/// A rectangle of the window, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Rect {
    /// Left edge.
    pub x: u32,
    /// Top edge.
    pub y: u32,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
}

impl Rect {
    /// Whether pixel `(x, y)` lies inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x && x < self.x + self.width && y >= self.y && y < self.y + self.height
    }
}

/// What the user asked of the panel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelState {
    /// Shown (when the window is large enough).
    pub open: bool,
    /// Width, logical points.
    pub width: f32,
}

impl Default for PanelState {
    fn default() -> Self {
        PanelState {
            open: true,
            width: DEFAULT_PANEL_WIDTH,
        }
    }
}

/// Whether a window of `window` pixels holds the panel beside a view.
pub fn panel_fits(window: (u32, u32), pixels_per_point: f32) -> bool {
    max_panel_width(window.0, pixels_per_point) >= MIN_PANEL_WIDTH && window.1 >= MIN_PANEL_HEIGHT
}

/// The widest panel (logical points) that leaves [`MIN_VIEW_WIDTH`] pixels of view.
pub fn max_panel_width(window_width: u32, pixels_per_point: f32) -> f32 {
    window_width.saturating_sub(MIN_VIEW_WIDTH) as f32 / pixels_per_point.max(1e-3)
}

/// The view of a window of `window` pixels whose panel's left edge is at `panel_left`
/// logical points (`None`: no panel). At least one pixel each way.
pub fn view_rect(window: (u32, u32), panel_left: Option<f32>, pixels_per_point: f32) -> Rect {
    let width = match panel_left {
        Some(left) => ((left * pixels_per_point).round().max(0.0) as u32).min(window.0),
        None => window.0,
    };
    Rect {
        x: 0,
        y: 0,
        width: width.max(1),
        height: window.1.max(1),
    }
}

/// `camera` (sized for a view of `from` pixels) for a view of `to` pixels: the new size, and
/// the eye moved along the viewing axis by the ratio of the sines of the narrower half fields
/// of view, so that what fitted the old view fits the new one exactly as well (module docs).
pub fn refit(camera: &Camera, from: (u32, u32), to: (u32, u32)) -> Camera {
    let before = narrow_half_fov(camera.fov_y_deg, from.0.max(1), from.1.max(1)).sin();
    let after = narrow_half_fov(camera.fov_y_deg, to.0.max(1), to.1.max(1)).sin();
    let offset = camera.origin - camera.target;
    let factor = if after > 0.0 { before / after } else { 1.0 };
    Camera {
        origin: camera.target + offset * factor,
        width: to.0.max(1),
        height: to.1.max(1),
        ..*camera
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use pemlight_core::scene::camera::{auto_camera, bounding_sphere};
    use pemlight_core::scene::Aabb;

    #[test]
    fn the_view_is_the_window_left_of_the_panel() {
        let v = view_rect((960, 540), Some(660.0), 1.0);
        assert_eq!(
            v,
            Rect {
                x: 0,
                y: 0,
                width: 660,
                height: 540
            }
        );
        assert_eq!(view_rect((960, 540), None, 1.0).width, 960);
        assert_eq!(view_rect((960, 540), Some(330.0), 2.0).width, 660);
        assert_eq!(view_rect((10, 10), Some(-5.0), 1.0).width, 1);
        assert!(v.contains(659, 539) && !v.contains(660, 0));
    }

    #[test]
    fn small_windows_do_not_hold_the_panel() {
        assert!(panel_fits((640, 360), 1.0));
        assert!(!panel_fits((320, 180), 1.0));
        assert!(!panel_fits((640, 100), 1.0));
        assert!(!panel_fits((640, 360), 3.0));
        assert_eq!(max_panel_width(100, 1.0), 0.0);
    }

    /// The automatic framing at one size, refitted to another, is the automatic framing at
    /// the other size (to rounding), both ways.
    #[test]
    fn a_framed_subject_stays_framed() {
        let b = Aabb {
            min: Vec3::new(-1.0, 0.0, -0.5),
            max: Vec3::new(1.0, 2.0, 0.5),
        };
        let (c, _) = bounding_sphere(b);
        for (from, to) in [
            ((960, 540), (660, 540)),
            ((660, 540), (960, 540)),
            ((640, 360), (200, 360)),
            ((300, 900), (1600, 900)),
        ] {
            let a = auto_camera(b, 40.0, from.0, from.1);
            let got = refit(&a, from, to);
            let want = auto_camera(b, 40.0, to.0, to.1);
            assert!((got.origin - want.origin).length() < 1e-4 * (a.origin - c).length());
            assert_eq!((got.width, got.height), to);
            assert_eq!(got.target, a.target);
        }
    }
}
