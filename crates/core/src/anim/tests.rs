//! Cases worked out on paper, and the checks of bad input.

use super::*;
use std::f32::consts::FRAC_PI_2;

/// Tolerance of the hand-derived values: a few f32 roundings of numbers of order 1
/// (each step rounds to 2⁻²⁴ relative; the longest chain here has some 30 of them).
const EPS: f32 = 1e-5;

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < EPS
}

fn trs(t: Vec3) -> Local {
    Local::Trs {
        translation: t,
        rotation: Quat::IDENTITY,
        scale: Vec3::ONE,
    }
}

fn sampler(times: &[f32], values: &[f32], width: usize, i: Interpolation) -> Sampler {
    Sampler {
        times: times.to_vec(),
        values: values.to_vec(),
        width,
        interpolation: i,
    }
}

/// Node 0 at the origin, node 1 its child one metre up; the bind pose is the rest pose, so
/// joint 1's inverse bind matrix moves down by one metre. Animation 0 turns node 1 from 0
/// to 90° about +Z over one second (LINEAR).
fn two_joint_rig() -> Rig {
    let q90 = Quat::from_rotation_z(FRAC_PI_2);
    let rotate = Channel {
        node: 1,
        property: Property::Rotation,
        sampler: sampler(
            &[0.0, 1.0],
            &[0.0, 0.0, 0.0, 1.0, q90.x, q90.y, q90.z, q90.w],
            4,
            Interpolation::Linear,
        ),
    };
    Rig::new(
        vec![None, Some(0)],
        vec![trs(Vec3::ZERO), trs(Vec3::Y)],
        vec![Vec::new(), Vec::new()],
        Mat4::IDENTITY,
        vec![Animation {
            name: "bend".into(),
            channels: vec![rotate],
        }],
    )
    .unwrap()
}

fn two_joint_deformer(weights: Vec<[f32; 4]>) -> Deformer {
    let n = weights.len();
    let mut d = Deformer {
        positions: vec![Vec3::new(0.0, 2.0, 0.0); n],
        normals: vec![Vec3::X; n],
        joints: vec![[0, 1, 0, 0]; n],
        weights,
        joint_nodes: vec![0, 1],
        inverse_bind: vec![Mat4::IDENTITY, Mat4::from_translation(-Vec3::Y)],
        targets: Vec::new(),
        morph_node: 0,
        joint_bounds: Vec::new(),
    };
    d.finish().unwrap();
    d
}

/// Joint 1 turned by 90° about +Z (t = 1 s): the vertex (0, 2, 0), one metre above joint 1,
/// swings to joint 1 + R·(0, 1, 0) = (0, 1, 0) + (−1, 0, 0) = (−1, 1, 0); its normal +X
/// turns to +Y. Half on each joint: the mean of (0, 2, 0) and (−1, 1, 0) = (−0.5, 1.5, 0),
/// and the normal of the blended linear part diag-ish [[0.5, −0.5], [0.5, 0.5]] applied by
/// its cofactor to +X: (0.5, 0.5, 0) normalised.
#[test]
fn a_two_joint_skin_at_a_known_rotation() {
    let rig = two_joint_rig();
    let nodes = rig.pose(Some(0), 1.0 - 1e-7);
    let d = two_joint_deformer(vec![[0.0, 1.0, 0.0, 0.0], [0.5, 0.5, 0.0, 0.0]]);
    let (p, n) = skin_vertices(&d, &d.pose(&nodes));
    assert!(close(p[0], Vec3::new(-1.0, 1.0, 0.0)), "{}", p[0]);
    assert!(close(n[0], Vec3::Y), "{}", n[0]);
    assert!(close(p[1], Vec3::new(-0.5, 1.5, 0.0)), "{}", p[1]);
    let h = std::f32::consts::FRAC_1_SQRT_2;
    assert!(close(n[1], Vec3::new(h, h, 0.0)), "{}", n[1]);
    // At rest (t = 0, or no animation) the skin is the bind pose.
    for nodes in [rig.pose(Some(0), 0.0), rig.pose(None, 0.7)] {
        let (p, n) = skin_vertices(&d, &d.pose(&nodes));
        assert!(close(p[0], Vec3::new(0.0, 2.0, 0.0)) && close(n[0], Vec3::X));
    }
}

/// LINEAR rotation halfway between 0 and 90° about +Z is 45° (slerp, not a lerp of the
/// components, whose normalised result is also 45° here; so check an unequal split too:
/// at a quarter of the time, 22.5°, which the normalised lerp misses by 1.2°).
#[test]
fn linear_rotation_is_slerp() {
    let rig = two_joint_rig();
    for (t, deg) in [(0.5f32, 45.0f32), (0.25, 22.5)] {
        let nodes = rig.pose(Some(0), t);
        let r = nodes.world[1].to_scale_rotation_translation().1;
        let expected = Quat::from_rotation_z(deg.to_radians());
        assert!(
            r.dot(expected).abs() > 1.0 - 1e-6,
            "t = {t}: {r} vs {expected}"
        );
    }
}

/// slerp takes the shorter arc: from 0° to 350° (= −10°) about +Y the midpoint is −5°.
#[test]
fn slerp_takes_the_shorter_arc() {
    let a = Quat::IDENTITY;
    let b = Quat::from_rotation_y(350f32.to_radians());
    let m = slerp(a, b, 0.5);
    let expected = Quat::from_rotation_y((-5f32).to_radians());
    assert!(m.dot(expected).abs() > 1.0 - 1e-6, "{m}");
}

/// STEP holds each key's value until the next key.
#[test]
fn step_holds_the_previous_key() {
    let s = sampler(
        &[0.0, 1.0, 2.0],
        &[10.0, 20.0, 30.0],
        1,
        Interpolation::Step,
    );
    let at = |t: f32| {
        let mut o = [0.0];
        s.sample(t, false, &mut o);
        o[0]
    };
    assert_eq!(at(-1.0), 10.0);
    assert_eq!(at(0.99), 10.0);
    assert_eq!(at(1.0), 20.0);
    assert_eq!(at(1.5), 20.0);
    assert_eq!(at(2.0), 30.0);
    assert_eq!(at(9.0), 30.0);
}

/// CUBICSPLINE between key 0 (t = 0, value 0, out-tangent 1) and key 1 (t = 2, value 1,
/// in-tangent 0): at u = ½ the Hermite basis is h00 = ½, h10 = ⅛, h01 = ½, h11 = −⅛ and
/// the tangents are scaled by the interval (2 s): 0·½ + 1·2·⅛ + 1·½ + 0 = 0.75. At u = ¼:
/// h10 = 9/64, h01 = 10/64: 2·9/64 + 10/64 = 28/64 = 0.4375.
#[test]
fn cubic_spline_with_known_tangents() {
    // Per key: in-tangent, value, out-tangent.
    let s = sampler(
        &[0.0, 2.0],
        &[5.0, 0.0, 1.0, 0.0, 1.0, 7.0],
        1,
        Interpolation::CubicSpline,
    );
    s.validate().unwrap();
    let at = |t: f32| {
        let mut o = [0.0];
        s.sample(t, false, &mut o);
        o[0]
    };
    assert!((at(1.0) - 0.75).abs() < EPS, "{}", at(1.0));
    assert!((at(0.5) - 0.4375).abs() < EPS, "{}", at(0.5));
    // The key values themselves, not the tangents, at and beyond the ends.
    assert_eq!(at(0.0), 0.0);
    assert_eq!(at(3.0), 1.0);
}

/// A morph target at weight 0.5 moves a vertex half its displacement; with a rigid
/// identity joint nothing else moves it. Its normal displacement is added before the
/// normal is renormalised: +Y + 0.5·(2, −1, 0) = (1, 0.5, 0)/|…|.
#[test]
fn a_morph_target_at_half_weight() {
    let rig = Rig::new(
        vec![None],
        vec![trs(Vec3::ZERO)],
        vec![vec![0.5]],
        Mat4::IDENTITY,
        Vec::new(),
    )
    .unwrap();
    let mut d = Deformer {
        positions: vec![Vec3::new(1.0, 0.0, 0.0)],
        normals: vec![Vec3::Y],
        joints: vec![[0; 4]],
        weights: vec![[1.0, 0.0, 0.0, 0.0]],
        joint_nodes: vec![0],
        inverse_bind: vec![Mat4::IDENTITY],
        targets: vec![MorphTarget {
            positions: vec![Vec3::new(0.0, 4.0, -2.0)],
            normals: vec![Vec3::new(2.0, -1.0, 0.0)],
        }],
        morph_node: 0,
        joint_bounds: Vec::new(),
    };
    d.finish().unwrap();
    let pose = d.pose(&rig.pose(None, 0.0));
    assert_eq!(pose.morph_weights, vec![0.5]);
    let (p, n) = skin_vertices(&d, &pose);
    assert!(close(p[0], Vec3::new(1.0, 2.0, -1.0)), "{}", p[0]);
    assert!(
        close(n[0], Vec3::new(1.0, 0.5, 0.0).normalize()),
        "{}",
        n[0]
    );
    assert!(pose.bounds.min.cmple(p[0]).all() && pose.bounds.max.cmpge(p[0]).all());
}

/// A weights channel drives the morph weights (LINEAR per component), and animations loop
/// over their duration: t = 2.5 s of a 2 s animation is t = 0.5 s.
#[test]
fn weights_channels_and_looping() {
    let ch = Channel {
        node: 0,
        property: Property::Weights,
        sampler: sampler(&[0.0, 2.0], &[0.0, 1.0, 1.0, 0.0], 2, Interpolation::Linear),
    };
    let rig = Rig::new(
        vec![None],
        vec![trs(Vec3::ZERO)],
        vec![vec![0.0, 0.0]],
        Mat4::IDENTITY,
        vec![Animation {
            name: "w".into(),
            channels: vec![ch],
        }],
    )
    .unwrap();
    assert_eq!(rig.animations[0].duration(), 2.0);
    let a = rig.pose(Some(0), 0.5).weights[0].clone();
    let b = rig.pose(Some(0), 2.5).weights[0].clone();
    let c = rig.pose(Some(0), -1.5).weights[0].clone();
    assert!(
        (a[0] - 0.25).abs() < EPS && (a[1] - 0.75).abs() < EPS,
        "{a:?}"
    );
    assert_eq!(a, b);
    assert_eq!(a, c);
}

/// The pose's box holds every posed vertex of a skin with mixed weights and a morph target
/// (it is built from the joints' boxes only).
#[test]
fn pose_bounds_hold_every_vertex() {
    let rig = two_joint_rig();
    let n = 64;
    let positions: Vec<Vec3> = (0..n)
        .map(|i| {
            let f = i as f32;
            Vec3::new((f * 0.37).sin(), 2.0 * (f * 0.11).cos(), (f * 0.71).sin())
        })
        .collect();
    let weights: Vec<[f32; 4]> = (0..n)
        .map(|i| {
            let w = (i as f32 / (n - 1) as f32).clamp(0.0, 1.0);
            [1.0 - w, w, 0.0, 0.0]
        })
        .collect();
    let mut d = Deformer {
        positions,
        normals: vec![Vec3::Z; n],
        joints: vec![[0, 1, 0, 0]; n],
        weights,
        joint_nodes: vec![0, 1],
        inverse_bind: vec![Mat4::IDENTITY, Mat4::from_translation(-Vec3::Y)],
        targets: vec![MorphTarget {
            positions: (0..n).map(|i| Vec3::splat(0.01 * i as f32)).collect(),
            normals: Vec::new(),
        }],
        morph_node: 1,
        joint_bounds: Vec::new(),
    };
    d.finish().unwrap();
    for t in [0.0, 0.3, 0.8] {
        let mut nodes = rig.pose(Some(0), t);
        nodes.weights[1] = vec![-0.7];
        let pose = d.pose(&nodes);
        let (p, _) = skin_vertices(&d, &pose);
        for q in p {
            assert!(
                pose.bounds.min.cmple(q + 1e-6).all() && pose.bounds.max.cmpge(q - 1e-6).all(),
                "t = {t}: {q} outside {:?}",
                pose.bounds
            );
        }
    }
}

/// Bad joints and weights are refused, naming the vertex; weights off by more than 2⁻⁸
/// are normalised and counted.
#[test]
fn bad_weights_and_joints_are_refused_or_normalised() {
    let mk = |joints: [u32; 4], weights: [f32; 4]| {
        let mut d = two_joint_deformer(vec![[1.0, 0.0, 0.0, 0.0]]);
        d.joints = vec![joints];
        d.weights = vec![weights];
        d
    };
    let e = mk([0, 7, 0, 0], [0.5, 0.5, 0.0, 0.0]).finish().unwrap_err();
    assert!(e.contains("vertex 0") && e.contains("joint index 7"), "{e}");
    let e = mk([0, 1, 0, 0], [f32::NAN, 0.5, 0.0, 0.0])
        .finish()
        .unwrap_err();
    assert!(e.contains("vertex 0") && e.contains("NaN"), "{e}");
    let e = mk([0, 1, 0, 0], [-0.5, 1.5, 0.0, 0.0])
        .finish()
        .unwrap_err();
    assert!(e.contains("≥ 0"), "{e}");
    let e = mk([0, 1, 0, 0], [0.0; 4]).finish().unwrap_err();
    assert!(e.contains("all 0"), "{e}");
    // An unused slot may name any joint: it is pointed at joint 0.
    let mut d = mk([0, 9, 0, 0], [0.25, 0.0, 0.0, 0.0]);
    assert_eq!(d.finish().unwrap(), 1);
    assert_eq!(d.weights[0], [1.0, 0.0, 0.0, 0.0]);
    assert_eq!(d.joints[0], [0, 0, 0, 0]);
    // Off by less than 2⁻⁸: normalised silently.
    let mut d = mk([0, 1, 0, 0], [0.5, 0.501, 0.0, 0.0]);
    assert_eq!(d.finish().unwrap(), 0);
    assert!((d.weights[0].iter().sum::<f32>() - 1.0).abs() < 1e-6);
}

/// Samplers with decreasing times, non-finite values or the wrong number of values, and rigs
/// with cycles or channels on matrix nodes, are refused with a reason.
#[test]
fn bad_samplers_and_rigs_are_refused() {
    let lin = Interpolation::Linear;
    let e = sampler(&[0.0, 0.0], &[1.0, 2.0], 1, lin)
        .validate()
        .unwrap_err();
    assert!(e.contains("increase"), "{e}");
    let e = sampler(&[0.0, 1.0], &[1.0, f32::NAN], 1, lin)
        .validate()
        .unwrap_err();
    assert!(e.contains("not finite"), "{e}");
    let e = sampler(&[0.0, 1.0], &[1.0, 2.0], 1, Interpolation::CubicSpline)
        .validate()
        .unwrap_err();
    assert!(e.contains("2 values for 2 key frames"), "{e}");
    let e = Rig::new(
        vec![Some(1), Some(0)],
        vec![trs(Vec3::ZERO); 2],
        vec![Vec::new(); 2],
        Mat4::IDENTITY,
        Vec::new(),
    )
    .unwrap_err();
    assert!(e.contains("cycle"), "{e}");
    let e = Rig::new(
        vec![None],
        vec![Local::Matrix(Mat4::IDENTITY)],
        vec![Vec::new()],
        Mat4::IDENTITY,
        vec![Animation {
            name: "a".into(),
            channels: vec![Channel {
                node: 0,
                property: Property::Translation,
                sampler: sampler(&[0.0], &[1.0, 2.0, 3.0], 3, lin),
            }],
        }],
    )
    .unwrap_err();
    assert!(e.contains("matrix"), "{e}");
}

/// The cofactor normal transform equals the inverse transpose, also for a mirroring
/// (negative-determinant) matrix with unequal scales.
#[test]
fn cofactor_normals_match_the_inverse_transpose() {
    let m = Mat3::from_cols(
        Vec3::new(2.0, 0.1, 0.0),
        Vec3::new(0.0, -1.0, 0.3),
        Vec3::new(0.2, 0.0, 0.5),
    );
    let n = Vec3::new(0.3, -0.4, 0.866).normalize();
    let expected = (m.inverse().transpose() * n).normalize();
    let got = transform_normal(m.x_axis, m.y_axis, m.z_axis, n);
    assert!(close(got, expected), "{got} vs {expected}");
}

/// A node moves when a translation, rotation or scale channel drives it or an ancestor;
/// weights channels do not move it.
#[test]
fn moving_nodes_follow_the_hierarchy() {
    let mut rig = two_joint_rig();
    assert_eq!(rig.moving_nodes(), vec![false, true]);
    rig.animations[0].channels[0].node = 0;
    assert_eq!(rig.moving_nodes(), vec![true, true]);
    rig.animations[0].channels[0].property = Property::Weights;
    assert_eq!(rig.moving_nodes(), vec![false, false]);
}

/// The range of the normal transform (module docs, "Range"): at the limit of
/// [`Pose::check`] — entries ±2³⁰ arranged so that every cofactor reaches 2L², and a morphed
/// normal as long as the limit allows — the normal is still unit; at entries of 10¹⁰ it is
/// not (the squared length overflows), and the check refuses that pose. The normal's
/// length is exact to a few f32 roundings (1e-5).
#[test]
fn normals_stay_unit_within_the_checked_range() {
    let l = MAX_JOINT_SCALE;
    let signs = Mat3::from_cols(
        Vec3::new(1.0, -1.0, 1.0),
        Vec3::new(1.0, 1.0, -1.0),
        Vec3::new(-1.0, 1.0, 1.0),
    );
    let pose = |scale: f32, weights: Vec<f32>| Pose {
        joint_matrices: vec![Mat4::from_mat3(signs * scale)],
        morph_weights: weights,
        bounds: Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        },
    };
    // All at the limit: L² = 2⁶⁰ with no morph weight, or L = 2¹⁵ with W such that
    // L²·(1 + 16·W) = 2⁶⁰ and a normal of that length.
    let w_max =
        ((MAX_NORMAL_PRODUCT / (32768.0f32 * 32768.0) - 1.0) / MAX_NORMAL_DISPLACEMENT) * 0.999;
    for (scale, w) in [(l, 0.0f32), (32768.0, w_max)] {
        let p = pose(scale, vec![w]);
        assert!(p.check().is_ok(), "{scale}, {w}: {:?}", p.check());
        let a = signs * scale;
        let n = Vec3::new(0.6, 0.0, 0.8) * (1.0 + MAX_NORMAL_DISPLACEMENT * w);
        let got = transform_normal(a.x_axis, a.y_axis, a.z_axis, n);
        assert!((got.length() - 1.0).abs() < 1e-5, "{scale}, {w}: {got}");
    }
    // Beyond it the normal collapses (what the check is for), and the check says so.
    let a = signs * 1e10;
    let got = transform_normal(a.x_axis, a.y_axis, a.z_axis, Vec3::new(0.6, 0.0, 0.8));
    let off = (got.length() - 1.0).abs();
    assert!(off.is_nan() || off >= 1e-3, "{got}");
    let e = pose(1e10, Vec::new()).check().unwrap_err();
    assert!(e.contains("2^60"), "{e}");
    let e = pose(1.0, vec![1e30]).check().unwrap_err();
    assert!(e.contains("morph weights"), "{e}");
    assert!(pose(1.0, vec![f32::NAN]).check().is_err());
    let mut p = pose(1.0, Vec::new());
    p.bounds.max.x = f32::INFINITY;
    assert!(p.check().unwrap_err().contains("beyond f32"));
}

/// `finish` refuses an inverse bind matrix beyond 2³⁰ and a normal displacement longer than
/// 16 (either would overflow the normal transform in every pose), and accepts both limits.
#[test]
fn huge_inverse_bind_matrices_and_normal_displacements_are_refused() {
    let mut d = two_joint_deformer(vec![[1.0, 0.0, 0.0, 0.0]]);
    d.inverse_bind[1] = Mat4::from_scale(Vec3::new(1.0, 1e37, 1.0));
    let e = d.finish().unwrap_err();
    assert!(
        e.contains("inverse bind matrix 1") && e.contains("1e37"),
        "{e}"
    );
    d.inverse_bind[1] = Mat4::from_scale(Vec3::splat(MAX_JOINT_SCALE));
    d.finish().unwrap();
    d.targets = vec![MorphTarget {
        positions: vec![Vec3::ZERO],
        normals: vec![Vec3::new(0.0, 0.0, 17.0)],
    }];
    let e = d.finish().unwrap_err();
    assert!(
        e.contains("morph target 0") && e.contains("normal displacement 0"),
        "{e}"
    );
    d.targets[0].normals[0].z = MAX_NORMAL_DISPLACEMENT;
    d.finish().unwrap();
}
