use super::*;
use crate::scene::{Aabb, ShadowRole};
use glam::{Mat4, Vec3};

/// Slack on "inside the window" tests, in units of the window's half-size: the fit pads by
/// [`PAD_TEXELS`] texels, so anything it must contain lies at least a texel (1/256 of the
/// half-size at 512²) inside; 1e-4 only absorbs float rounding.
const INSIDE_SLACK: f32 = 1e-4;

fn aabb(min: [f32; 3], max: [f32; 3]) -> Aabb {
    Aabb {
        min: Vec3::from(min),
        max: Vec3::from(max),
    }
}

/// A unit box standing on the ground at the origin.
fn object() -> FitMesh {
    FitMesh {
        bounds: aabb([-0.5, 0.0, -0.5], [0.5, 1.0, 0.5]),
        role: ShadowRole::Both,
        plane: None,
    }
}

/// A square ground of side `side` at y = 0.
fn ground(side: f32) -> FitMesh {
    let h = side / 2.0;
    let positions = [
        Vec3::new(-h, 0.0, -h),
        Vec3::new(h, 0.0, -h),
        Vec3::new(h, 0.0, h),
        Vec3::new(-h, 0.0, h),
    ];
    FitMesh {
        bounds: aabb([-h, 0.0, -h], [h, 0.0, h]),
        role: ShadowRole::Both,
        plane: flat_plane(&positions),
    }
}

fn inside(fit: &ShadowFit, p: Vec3) -> bool {
    let c = fit.light_from_world.project_point3(p);
    c.x.abs() <= 1.0 + INSIDE_SLACK
        && c.y.abs() <= 1.0 + INSIDE_SLACK
        && (-INSIDE_SLACK..=1.0 + INSIDE_SLACK).contains(&c.z)
}

fn corners(b: Aabb) -> [Vec3; 8] {
    Hexahedron::from_aabb(b).corners
}

/// A camera looking at the origin from `eye`, as the renderer builds it (wgpu depth).
fn frustum(eye: Vec3) -> Hexahedron {
    let view = Mat4::look_at_rh(eye, Vec3::new(0.0, 0.5, 0.0), Vec3::Y);
    let proj = Mat4::perspective_rh(40f32.to_radians(), 4.0 / 3.0, 0.1, 100.0);
    Hexahedron::from_clip(proj * view)
}

#[test]
fn a_quad_is_flat_and_a_tetrahedron_is_not() {
    let g = ground(4.0);
    let plane = g.plane.expect("a ground quad is flat");
    assert!((plane.normal.y.abs() - 1.0).abs() < 1e-6, "{plane:?}");
    assert!(plane.offset.abs() < 1e-6);
    let tet = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    assert_eq!(flat_plane(&tet), None);
    assert_eq!(
        flat_plane(&[Vec3::ZERO, Vec3::X, 2.0 * Vec3::X]),
        None,
        "a line spans no plane"
    );
    assert_eq!(flat_plane(&[]), None, "no vertex, no plane");
}

#[test]
fn two_boxes_meet_in_their_common_box() {
    let a = Hexahedron::from_aabb(aabb([0.0; 3], [2.0; 3]));
    let b = Hexahedron::from_aabb(aabb([1.0; 3], [3.0; 3]));
    let pts = a.intersection_points(&b);
    let mut got = Aabb::EMPTY;
    pts.iter().for_each(|&p| got.grow(p));
    // Each box is inflated by BOX_INFLATION of its diagonal (√12 · 1e-4 ≈ 3.5e-4 m).
    let tol = 1e-3;
    assert!((got.min - Vec3::ONE).abs().max_element() < tol, "{got:?}");
    assert!(
        (got.max - Vec3::splat(2.0)).abs().max_element() < tol,
        "{got:?}"
    );
    let far = Hexahedron::from_aabb(aabb([5.0; 3], [6.0; 3]));
    assert!(a.intersection_points(&far).is_empty());
}

#[test]
fn a_frustum_clips_a_box_to_what_it_sees() {
    // A camera at +z looking down −z with a 90° field of view sees |x| ≤ −z·1 … a box far
    // wider than the view is cut to the view's width at its depth.
    let view = Mat4::look_at_rh(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y);
    let proj = Mat4::perspective_rh(90f32.to_radians(), 1.0, 1.0, 10.0);
    let f = Hexahedron::from_clip(proj * view);
    let wide = Hexahedron::from_aabb(aabb([-10.0, -0.1, -0.1], [10.0, 0.1, 0.1]));
    let mut got = Aabb::EMPTY;
    wide.intersection_points(&f)
        .iter()
        .for_each(|&p| got.grow(p));
    // At z ∈ [−0.1, 0.1] the half-width is 5 ± 0.1 (plus the box inflation, 2e-3 m): the
    // clipped box spans |x| ≤ 5.1.
    assert!(
        (got.max.x - 5.1).abs() < 1e-2 && (got.min.x + 5.1).abs() < 1e-2,
        "{got:?}"
    );
}

#[test]
fn sizes_round_up_to_quarter_octaves() {
    for &x in &[1e-3f32, 0.3, 1.0, 1.0001, 2.5, 17.0, 1e4] {
        let r = round_up_size(x);
        let k = SIZE_STEPS_PER_OCTAVE * r.log2();
        assert!(
            (k - k.round()).abs() < 1e-3,
            "{x} → {r} is not on the series"
        );
        assert!(
            r >= x && r <= x * 2f32.powf(1.0 / SIZE_STEPS_PER_OCTAVE) * 1.001,
            "{x} → {r}"
        );
    }
}

#[test]
fn every_caster_lies_inside_its_light_view() {
    let meshes = [object(), ground(4.0)];
    for l in [
        Vec3::Y,
        Vec3::new(1.0, 1.0, 0.3),
        Vec3::new(-0.2, 0.1, 1.0),
        Vec3::new(0.3, -0.8, 0.2),
    ] {
        let fit = fit_light(l, &meshes, None, FitGrid::texels(512), 0.05);
        assert!(fit.casts, "{l}");
        for p in corners(object().bounds) {
            assert!(inside(&fit, p), "light {l}: object corner {p} outside");
        }
        assert!(fit.draw[0], "the object is drawn");
    }
}

#[test]
fn depth_grows_away_from_the_light() {
    let fit = fit_light(
        Vec3::Y,
        &[object(), ground(4.0)],
        None,
        FitGrid::texels(512),
        0.0,
    );
    let top = fit
        .light_from_world
        .project_point3(Vec3::new(0.0, 1.0, 0.0))
        .z;
    let bottom = fit
        .light_from_world
        .project_point3(Vec3::new(0.0, 0.0, 0.0))
        .z;
    assert!(top < bottom, "top {top}, bottom {bottom}");
}

/// The ground does not dilute the map of a light above it: the fit is the same for a
/// ground 1× and 20× the object, and the window hugs the object's footprint.
#[test]
fn the_ground_size_does_not_change_the_fit_of_lights_above() {
    for l in [Vec3::Y, Vec3::new(0.5, 1.0, 0.2), Vec3::new(-1.0, 0.3, 0.4)] {
        let small = fit_light(
            l,
            &[object(), ground(1.5)],
            None,
            FitGrid::texels(512),
            0.05,
        );
        let large = fit_light(
            l,
            &[object(), ground(30.0)],
            None,
            FitGrid::texels(512),
            0.05,
        );
        assert_eq!(small.light_from_world, large.light_from_world, "light {l}");
        // The window is at most the object's footprint plus the reach, rounded up by one
        // quarter octave: its side is below 2^(1/4) · (footprint + 2 · reach) · 1.01.
        let view = light_view(l);
        let foot = Rect::of(corners(object().bounds).map(|p| view.transform_point3(p)));
        let side = foot.max - foot.min + Vec2::splat(0.1);
        let bound = side * 2f32.powf(0.25) * 1.01;
        assert!(
            large.extent.x <= bound.x && large.extent.y <= bound.y,
            "light {l}: window {:?} for a footprint of {:?}",
            large.extent,
            side
        );
    }
}

/// From below, the ground is a caster: it shadows the object above it.
#[test]
fn the_ground_blocks_the_lights_below_it() {
    let l = Vec3::new(0.3, -1.0, 0.2);
    let fit = fit_light(
        l,
        &[object(), ground(30.0)],
        None,
        FitGrid::texels(512),
        0.05,
    );
    assert!(
        fit.casts && fit.draw[1],
        "the ground is drawn for a light below it"
    );
    // The ground under the object lies within the depth range (it blocks the object).
    assert!(inside(&fit, Vec3::new(0.0, 0.0, 0.0)));
    // The window covers the object but not the 30 m ground: it is fitted to the object.
    assert!(fit.extent.max_element() < 4.0, "{:?}", fit.extent);
}

#[test]
fn a_receiver_only_mesh_casts_nothing_and_a_caster_only_mesh_receives_nothing() {
    let receiver = FitMesh {
        role: ShadowRole::Receiver,
        ..object()
    };
    let fit = fit_light(
        Vec3::Y,
        &[receiver, ground(4.0)],
        None,
        FitGrid::texels(512),
        0.0,
    );
    assert!(!fit.casts, "nothing casts onto the ground from above");
    assert!(!fit.draw[0], "a receiver-only mesh is never drawn");
    let caster = FitMesh {
        role: ShadowRole::Caster,
        ..object()
    };
    let fit = fit_light(Vec3::Y, &[caster], None, FitGrid::texels(512), 0.0);
    assert!(!fit.casts, "a caster alone has no receiver");
    let fit = fit_light(
        Vec3::Y,
        &[caster, ground(4.0)],
        None,
        FitGrid::texels(512),
        0.0,
    );
    assert!(fit.casts, "a caster above the ground shadows it");
}

/// Casters whose shadows fall outside the view do not widen the window.
#[test]
fn shadows_the_camera_cannot_see_are_not_fitted() {
    let far = FitMesh {
        bounds: aabb([40.0, 0.0, -0.5], [41.0, 1.0, 0.5]),
        ..object()
    };
    let f = frustum(Vec3::new(0.0, 1.5, 4.0));
    let with = fit_light(
        Vec3::Y,
        &[object(), far, ground(100.0)],
        Some(&f),
        FitGrid::texels(512),
        0.05,
    );
    let without = fit_light(
        Vec3::Y,
        &[object(), ground(100.0)],
        Some(&f),
        FitGrid::texels(512),
        0.05,
    );
    assert_eq!(with.light_from_world, without.light_from_world);
    assert!(!with.draw[1], "the far box meets no part of the window");
}

/// Small camera moves keep every world point's texel footprint: the window either stays or
/// moves by whole cells of [`FitGrid::snap_texels`] texels, except when its size steps
/// (module docs, "Stability"). Checked for single texels and for the cells of a coarse MIP
/// level (8 texels: a level-3 texel of a 512² map).
#[test]
fn small_camera_moves_keep_the_texel_grid() {
    for snap in [1u32, 8] {
        camera_moves_keep_cells_of(snap);
    }
}

fn camera_moves_keep_cells_of(snap: u32) {
    let meshes = [object(), ground(40.0)];
    let l = Vec3::new(0.4, 1.0, 0.25);
    let map = 512u32;
    let grid = FitGrid {
        map_size: map,
        snap_texels: snap,
    };
    let probes = [
        Vec3::new(0.7, 0.0, 0.1),
        Vec3::new(-0.3, 0.5, 0.4),
        Vec3::new(1.3, 0.0, -0.9),
    ];
    let mut last: Option<ShadowFit> = None;
    let (mut steps, mut moves) = (0, 0);
    for k in 0..200 {
        // An orbit around the object, a hundredth of a degree per step, so close that the
        // frustum's lower edge crosses the object's footprint on the ground.
        let a = (k as f32 * 0.01).to_radians();
        let f = frustum(Vec3::new(1.2 * a.sin(), 0.5, 1.2 * a.cos()));
        let fit = fit_light(l, &meshes, Some(&f), grid, 0.05);
        if let Some(prev) = &last {
            if prev.extent != fit.extent {
                steps += 1;
            } else if prev.light_from_world != fit.light_from_world {
                moves += 1;
                for p in probes {
                    let cell = |m: &ShadowFit| {
                        let c = m.light_from_world.project_point3(p);
                        (c.truncate() + Vec2::ONE) * 0.5 * map as f32 / snap as f32
                    };
                    let d = cell(&fit) - cell(prev);
                    assert!(
                        (d - d.round()).abs().max_element() < 1e-2,
                        "snap {snap}, step {k}: probe {p} moved by {d} cells of {snap} texels"
                    );
                }
            }
        }
        last = Some(fit);
    }
    eprintln!("snap {snap}: {steps} size steps, {moves} whole-cell moves");
    assert!(steps <= 2, "{steps} size steps over a 2° orbit");
    assert!(
        moves > 0,
        "the orbit never moved the window: the test exercises nothing"
    );
}

#[test]
fn the_occluder_scale_ignores_a_flat_ground() {
    let b = occluder_bounds(&[object(), ground(40.0)]);
    assert_eq!(b, object().bounds);
    let g = [ground(40.0)];
    assert_eq!(occluder_bounds(&g), ground(40.0).bounds);
}
