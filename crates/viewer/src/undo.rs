//! Undo of material changes: the materials as they were before each change, newest last.
//!
//! A slider dragged through a hundred values is one change, not a hundred: changes from the
//! panel that follow one another within [`COALESCE`] are one change (the state before the
//! first is kept). A script's `set` steps are a change each.

use pemlight_core::scene::Material;
use std::time::{Duration, Instant};

/// Panel changes closer together than this are one change (a drag, a colour picked in the
/// picker): longer than the frames of a drag on a slow device (the preview holds the frame
/// time near 100 ms), shorter than the pause between two deliberate edits.
pub const COALESCE: Duration = Duration::from_millis(750);

/// Most changes kept; the oldest goes first.
pub const MAX_UNDO: usize = 64;

/// The materials before each change.
#[derive(Debug, Default)]
pub struct MaterialHistory {
    states: Vec<Vec<Material>>,
    last_panel_edit: Option<Instant>,
}

impl MaterialHistory {
    /// Records a change from `before`, made at `now`; `from_panel` changes coalesce.
    pub fn changed(&mut self, before: &[Material], now: Instant, from_panel: bool) {
        let joins = from_panel
            && self
                .last_panel_edit
                .is_some_and(|t| now.saturating_duration_since(t) < COALESCE);
        self.last_panel_edit = from_panel.then_some(now);
        if joins {
            return;
        }
        if self.states.len() == MAX_UNDO {
            self.states.remove(0);
        }
        self.states.push(before.to_vec());
    }

    /// The materials before the last change, which is forgotten.
    pub fn undo(&mut self) -> Option<Vec<Material>> {
        self.last_panel_edit = None;
        self.states.pop()
    }

    /// Changes that can be undone.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether nothing can be undone.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Forgets every change (another scene was opened).
    pub fn clear(&mut self) {
        *self = MaterialHistory::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(g: f32) -> Vec<Material> {
        vec![Material::phong(glam::Vec3::splat(0.5), glam::Vec3::ZERO, g)]
    }

    #[test]
    fn a_drag_is_one_change_and_script_steps_are_one_each() {
        let t0 = Instant::now();
        let ms = |m: u64| t0 + Duration::from_millis(m);
        let mut h = MaterialHistory::default();
        // A drag: 0.1 → 0.2 → 0.3, frames 100 ms apart.
        h.changed(&grey(0.1), ms(0), true);
        h.changed(&grey(0.2), ms(100), true);
        h.changed(&grey(0.3), ms(200), true);
        assert_eq!(h.len(), 1);
        // A second edit after a pause is a change of its own.
        h.changed(&grey(0.4), ms(200 + COALESCE.as_millis() as u64 + 1), true);
        assert_eq!(h.len(), 2);
        // Script steps never join, even at once.
        h.changed(&grey(0.5), ms(2000), false);
        h.changed(&grey(0.6), ms(2000), false);
        assert_eq!(h.len(), 4);
        assert_eq!(h.undo(), Some(grey(0.6)));
        assert_eq!(h.undo(), Some(grey(0.5)));
        assert_eq!(h.undo(), Some(grey(0.4)));
        // The drag goes back to where it started.
        assert_eq!(h.undo(), Some(grey(0.1)));
        assert_eq!(h.undo(), None);
        assert!(h.is_empty());
    }

    #[test]
    fn after_an_undo_the_next_panel_edit_is_a_new_change() {
        let t0 = Instant::now();
        let mut h = MaterialHistory::default();
        h.changed(&grey(0.1), t0, true);
        h.changed(&grey(0.2), t0 + Duration::from_millis(10), true);
        assert_eq!(h.undo(), Some(grey(0.1)));
        h.changed(&grey(0.1), t0 + Duration::from_millis(20), true);
        assert_eq!(h.len(), 1);
    }

    #[test]
    fn the_oldest_change_goes_when_the_history_is_full() {
        let t0 = Instant::now();
        let mut h = MaterialHistory::default();
        for k in 0..=MAX_UNDO {
            h.changed(&grey(k as f32 / 100.0), t0, false);
        }
        assert_eq!(h.len(), MAX_UNDO);
        let mut last = None;
        while let Some(s) = h.undo() {
            last = Some(s);
        }
        assert_eq!(last, Some(grey(0.01)));
    }
}
