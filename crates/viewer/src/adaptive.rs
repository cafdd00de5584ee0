//! Interactive on any device: a frame-time target, and progressive refinement.
//!
//! While the view changes (a drag, a scripted orbit, an edit, a playing animation) the viewer
//! draws at a reduced resolution, chosen from the measured cost of earlier frames so that a
//! frame takes about the target ([`Adaptive::target_ms`], `--frame-target`, default
//! [`DEFAULT_TARGET_MS`]); the frame is stretched over the view (blocks of pixels). Such a
//! frame has one sample per pixel whatever `--msaa` ([`FrameOptions::single_sample`]: on a
//! software rasteriser a small frame of a detailed mesh costs mostly the shading of every
//! triangle that covers a sample, ten times the single-sample cost for the built-in knot at
//! 41×34 on lavapipe). When only the view moved, it also keeps the shadow maps of the last
//! full frame ([`ShadowUpdate::Reuse`]): on a software rasteriser their blur alone can take
//! seconds.
//! When the meshes moved and the shadow passes alone would exceed the target, it draws without
//! shadows ([`ShadowUpdate::Off`]). Once the view is still, the next frame is drawn at full
//! quality (the whole resolution, the shadow maps rendered again), after which nothing is
//! drawn again until something changes (the panel keeps being drawn).
//! A target of 0 turns this off: every change is drawn at once at full quality, and so does a
//! device whose full frame is within the target.
//!
//! The cost model is linear in the frame's pixels: `frame = other + shadows + pixels ·
//! per_pixel`, with `per_pixel` (one for single-sample previews, one for full frames) from
//! the depth pre-pass and shading passes of the last such frame
//! (GPU timestamps where the device has them), `shadows` from its shadow passes and `other`
//! (the panel, the tone map, presenting, posing) the rest of its wall time; each is a mean
//! over recent frames that weighs the newest by [`SMOOTHING`].

use pemlight_gpu::render::{FrameOptions, PassTime, ShadowUpdate};

/// The frame-time target when none is given, ms.
pub const DEFAULT_TARGET_MS: f64 = 100.0;

/// Largest target the panel and `--frame-target` accept, ms.
pub const MAX_TARGET_MS: f64 = 10_000.0;

/// The resolutions a reduced frame may take, as a fraction of the view's width and height,
/// finest first: each is half or three quarters of the one before, down to 1/32 (a 660×540
/// view previewed at 21×17: on lavapipe the default scene's 64 lights take 0.3–0.4 s even
/// at 1/16).
pub const SCALES: [f32; 11] = [
    1.0, 0.75, 0.5, 0.375, 0.25, 0.1875, 0.125, 0.09375, 0.0625, 0.046875, 0.03125,
];

/// Fewest pixels along a reduced frame's shorter side.
pub const MIN_SIDE: u32 = 8;

/// Weight of the newest frame in the cost means.
pub const SMOOTHING: f64 = 0.5;

/// What changed since the frame on screen was drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activity {
    /// Nothing.
    Still,
    /// Nothing yet, but the user holds a drag in the view: no refinement until release.
    Held,
    /// The view (camera, view size, materials): the shadow maps are still right.
    View,
    /// The meshes moved (a posed animation, a turned environment, a new scene): the shadow
    /// maps are out of date.
    Meshes,
}

/// How to draw the next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    /// Fraction of the view's width and height (one of [`SCALES`]).
    pub scale: f32,
    /// What the frame does with the shadow maps.
    pub shadows: ShadowUpdate,
    /// One sample per pixel (a preview).
    pub single_sample: bool,
}

impl Plan {
    /// Full quality: the whole resolution, shadow maps rendered, every sample.
    pub const FULL: Plan = Plan {
        scale: 1.0,
        shadows: ShadowUpdate::Render,
        single_sample: false,
    };

    /// Whether this is full quality.
    pub fn is_full(&self) -> bool {
        self.scale >= 1.0 && self.shadows == ShadowUpdate::Render && !self.single_sample
    }

    /// The renderer's options of a frame of this plan.
    pub fn frame(&self) -> FrameOptions {
        FrameOptions {
            shadows: self.shadows,
            single_sample: self.single_sample,
        }
    }
}

/// The frame size of `view` at `scale`, at least [`MIN_SIDE`] on the shorter side (or the
/// view's own size when that is smaller).
pub fn scaled_size(view: (u32, u32), scale: f32) -> (u32, u32) {
    if scale >= 1.0 {
        return view;
    }
    let short = view.0.min(view.1).max(1) as f32;
    let s = scale.max((MIN_SIDE as f32 / short).min(1.0));
    let side = |v: u32| ((v as f32 * s).round() as u32).clamp(1, v.max(1));
    (side(view.0), side(view.1))
}

/// The measured cost of one drawn frame, split as the model splits it (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCost {
    /// Pixels drawn.
    pub pixels: u64,
    /// The depth pre-pass and the shading passes, ms.
    pub pixel_ms: f64,
    /// The shadow passes, ms (0 when the frame rendered none).
    pub shadow_ms: f64,
    /// Everything else of the frame's wall time, ms.
    pub other_ms: f64,
    /// Whether the frame rendered the shadow maps.
    pub rendered_shadows: bool,
}

impl FrameCost {
    /// The cost of a frame of `pixels` pixels from its passes and wall time.
    pub fn of(pixels: u64, passes: &[PassTime], wall_ms: f64, rendered_shadows: bool) -> Self {
        let sum = |names: &[&str]| {
            passes
                .iter()
                .filter(|p| names.contains(&p.name.as_str()))
                .map(|p| p.ms)
                .sum::<f64>()
        };
        let pixel_ms = sum(&["depth pre-pass", "shading"]);
        let shadow_ms = sum(&["shadow render", "shadow blur"]);
        FrameCost {
            pixels,
            pixel_ms,
            shadow_ms,
            other_ms: (wall_ms - pixel_ms - shadow_ms).max(0.0),
            rendered_shadows,
        }
    }
}

/// The frame-time controller (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Adaptive {
    /// The frame-time target, ms; 0: every frame at full quality.
    pub target_ms: f64,
    per_pixel_ms: Option<f64>,
    /// The same for single-sample previews.
    preview_pixel_ms: Option<f64>,
    shadow_ms: Option<f64>,
    other_ms: Option<f64>,
    /// What the frame on screen was drawn with (`None`: nothing drawn yet).
    shown: Option<Plan>,
    /// Whether the shadow maps were rendered after the meshes last moved.
    maps_current: bool,
}

fn mean(old: Option<f64>, new: f64) -> Option<f64> {
    Some(match old {
        Some(o) => o + SMOOTHING * (new - o),
        None => new,
    })
}

impl Adaptive {
    /// A controller holding `target_ms`.
    pub fn new(target_ms: f64) -> Adaptive {
        Adaptive {
            target_ms,
            per_pixel_ms: None,
            preview_pixel_ms: None,
            shadow_ms: None,
            other_ms: None,
            shown: None,
            maps_current: false,
        }
    }

    /// What the frame on screen was drawn with.
    pub fn shown(&self) -> Option<Plan> {
        self.shown
    }

    /// The estimated time of a full-sample frame of `pixels` pixels that renders the shadow
    /// maps or not, ms (`None` before any frame was measured).
    pub fn estimate_ms(&self, pixels: u64, shadows: bool) -> Option<f64> {
        self.estimate(pixels, shadows, false)
    }

    /// [`Adaptive::estimate_ms`] of a single-sample frame when `single_sample` (before any
    /// was measured, at the full frames' cost: an overestimate).
    fn estimate(&self, pixels: u64, shadows: bool, single_sample: bool) -> Option<f64> {
        let per = match single_sample {
            true => self.preview_pixel_ms.or(self.per_pixel_ms)?,
            false => self.per_pixel_ms?,
        };
        let shadow = if shadows {
            self.shadow_ms.unwrap_or(0.0)
        } else {
            0.0
        };
        Some(self.other_ms.unwrap_or(0.0) + shadow + per * pixels as f64)
    }

    /// The plan of the next frame of a view of `view` pixels after `activity`; `None`: the
    /// frame on screen stays (full quality, or a held drag).
    pub fn plan(&mut self, activity: Activity, view: (u32, u32)) -> Option<Plan> {
        if activity == Activity::Meshes {
            self.maps_current = false;
        }
        if self.target_ms <= 0.0 || self.per_pixel_ms.is_none() {
            return match (activity, self.shown) {
                (Activity::Still | Activity::Held, Some(p)) if p.is_full() => None,
                _ => Some(Plan::FULL),
            };
        }
        match activity {
            Activity::Still | Activity::Held => {
                let shown = self.shown?;
                if shown.is_full() || activity == Activity::Held {
                    return None;
                }
                // Refine: straight to full quality. (Intermediate resolutions were tried:
                // on lavapipe a frame's cost is far from proportional to its pixels, and the
                // steps added about 70 % to the time to full quality.)
                Some(Plan::FULL)
            }
            Activity::View | Activity::Meshes => {
                // A device that draws the full frame within the target draws nothing less.
                let full = view.0 as u64 * view.1 as u64;
                if self
                    .estimate_ms(full, true)
                    .is_some_and(|ms| ms <= self.target_ms)
                {
                    return Some(Plan::FULL);
                }
                let shadows = if activity == Activity::View {
                    self.kept_shadows()
                } else {
                    // Render the maps when they fit the target beside the smallest frame.
                    let smallest = scaled_size(view, SCALES[SCALES.len() - 1]);
                    let px = smallest.0 as u64 * smallest.1 as u64;
                    match self.estimate(px, true, true) {
                        Some(ms) if ms <= self.target_ms => ShadowUpdate::Render,
                        _ => ShadowUpdate::Off,
                    }
                };
                let render = shadows == ShadowUpdate::Render;
                let scale = SCALES
                    .iter()
                    .copied()
                    .find(|&s| {
                        let (w, h) = scaled_size(view, s);
                        self.estimate(w as u64 * h as u64, render, true)
                            .is_some_and(|ms| ms <= self.target_ms)
                    })
                    .unwrap_or(SCALES[SCALES.len() - 1]);
                Some(Plan {
                    scale,
                    shadows,
                    single_sample: true,
                })
            }
        }
    }

    /// The shadow choice of a frame whose meshes did not move: the maps of the last full
    /// frame while they are current, else none.
    fn kept_shadows(&self) -> ShadowUpdate {
        if self.maps_current {
            ShadowUpdate::Reuse
        } else {
            ShadowUpdate::Off
        }
    }

    /// Records that a frame was drawn with `plan` (what the renderer did: a `Reuse` without
    /// maps renders them) at the measured `cost`.
    pub fn observe(&mut self, plan: Plan, cost: &FrameCost) {
        if cost.pixels > 0 {
            let per = cost.pixel_ms / cost.pixels as f64;
            if plan.single_sample {
                self.preview_pixel_ms = mean(self.preview_pixel_ms, per);
            } else {
                self.per_pixel_ms = mean(self.per_pixel_ms, per);
            }
        }
        if cost.rendered_shadows {
            self.shadow_ms = mean(self.shadow_ms, cost.shadow_ms);
            self.maps_current = true;
        }
        self.other_ms = mean(self.other_ms, cost.other_ms);
        self.shown = Some(plan);
    }

    /// Forgets what is on screen (the next still frame is drawn at full quality), keeping the
    /// measurements.
    pub fn invalidate(&mut self) {
        self.shown = None;
        self.maps_current = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VIEW: (u32, u32) = (640, 360);

    fn cost(pixels: u64, per_pixel: f64, shadow: f64, other: f64, rendered: bool) -> FrameCost {
        FrameCost {
            pixels,
            pixel_ms: per_pixel * pixels as f64,
            shadow_ms: if rendered { shadow } else { 0.0 },
            other_ms: other,
            rendered_shadows: rendered,
        }
    }

    /// A full frame of 2.3 s (shading 10 µs per pixel, shadows 20 ms): a drag is drawn at the
    /// largest scale within the target, keeping the maps, and at full quality once it
    /// stops; nothing is drawn when the full frame is on screen.
    #[test]
    fn drags_are_cheap_and_stills_refine_to_full_quality() {
        let mut a = Adaptive::new(100.0);
        assert_eq!(a.plan(Activity::Still, VIEW), Some(Plan::FULL));
        let px = (VIEW.0 * VIEW.1) as u64;
        a.observe(Plan::FULL, &cost(px, 0.01, 20.0, 10.0, true));
        assert_eq!(a.plan(Activity::Still, VIEW), None);
        let p = a.plan(Activity::View, VIEW).unwrap();
        assert_eq!(p.shadows, ShadowUpdate::Reuse);
        assert!(p.single_sample);
        let (w, h) = scaled_size(VIEW, p.scale);
        let ms = 10.0 + 0.01 * (w * h) as f64;
        assert!(ms <= 100.0, "{p:?}: {ms} ms");
        // The next finer scale would not have held the target.
        let finer = SCALES[SCALES.iter().position(|&s| s == p.scale).unwrap() - 1];
        let (fw, fh) = scaled_size(VIEW, finer);
        assert!(10.0 + 0.01 * (fw * fh) as f64 > 100.0);
        a.observe(p, &cost((w * h) as u64, 0.01, 0.0, 10.0, false));
        // Held: nothing new. Still: full quality, with new maps, then nothing.
        assert_eq!(a.plan(Activity::Held, VIEW), None);
        assert_eq!(a.plan(Activity::Still, VIEW), Some(Plan::FULL));
        a.observe(Plan::FULL, &cost(px, 0.01, 20.0, 10.0, true));
        assert_eq!(a.plan(Activity::Still, VIEW), None);
    }

    /// Moving meshes need new maps: rendered when they fit the target, else the frame goes
    /// without shadows; a target of 0 draws every change at full quality.
    #[test]
    fn moving_meshes_render_maps_or_go_without() {
        let px = (VIEW.0 * VIEW.1) as u64;
        let mut a = Adaptive::new(100.0);
        a.observe(Plan::FULL, &cost(px, 0.001, 30.0, 5.0, true));
        assert_eq!(
            a.plan(Activity::Meshes, VIEW).unwrap().shadows,
            ShadowUpdate::Render
        );
        let mut slow = Adaptive::new(100.0);
        slow.observe(Plan::FULL, &cost(px, 0.001, 5000.0, 5.0, true));
        let p = slow.plan(Activity::Meshes, VIEW).unwrap();
        assert_eq!(p.shadows, ShadowUpdate::Off);
        slow.observe(p, &cost(px / 4, 0.001, 0.0, 5.0, false));
        // The maps are out of date: a camera move after it keeps no maps either.
        assert_eq!(
            slow.plan(Activity::View, VIEW).unwrap().shadows,
            ShadowUpdate::Off
        );
        // A fast device: every frame at full quality.
        let mut fast = Adaptive::new(100.0);
        fast.observe(Plan::FULL, &cost(px, 1e-5, 5.0, 5.0, true));
        assert_eq!(fast.plan(Activity::View, VIEW), Some(Plan::FULL));
        assert_eq!(fast.plan(Activity::Meshes, VIEW), Some(Plan::FULL));
        let mut off = Adaptive::new(0.0);
        off.observe(Plan::FULL, &cost(px, 1.0, 5000.0, 5.0, true));
        assert_eq!(off.plan(Activity::View, VIEW), Some(Plan::FULL));
        assert_eq!(off.plan(Activity::Still, VIEW), None);
    }

    #[test]
    fn scaled_sizes_keep_a_few_pixels() {
        assert_eq!(scaled_size((640, 360), 1.0), (640, 360));
        assert_eq!(scaled_size((640, 360), 0.5), (320, 180));
        assert_eq!(scaled_size((640, 360), 0.0625), (40, 23));
        assert_eq!(scaled_size((640, 360), 0.03125), (20, 11));
        assert_eq!(scaled_size((100, 40), 0.0625), (20, 8));
        assert_eq!(scaled_size((5, 5), 0.0625), (5, 5));
    }

    #[test]
    fn costs_split_by_pass() {
        let p = |name: &str, ms| PassTime {
            name: name.into(),
            passes: 1,
            ms,
            source: pemlight_gpu::render::TimeSource::GpuTimestamp,
        };
        let c = FrameCost::of(
            100,
            &[
                p("shadow render", 1.0),
                p("shadow blur", 2.0),
                p("depth pre-pass", 3.0),
                p("shading", 4.0),
            ],
            15.0,
            true,
        );
        assert_eq!((c.pixel_ms, c.shadow_ms, c.other_ms), (7.0, 3.0, 5.0));
    }
}
