//! GPU skinning (`pemlight_gpu::skin`, `skin.wgsl`) against its CPU twin
//! (`pemlight_core::anim::skin_vertices`): a synthetic skin with morph targets, mirroring and
//! four influences per vertex, the real skinned figures of the test data, and the renderer's
//! hook (`Renderer::pose_mesh` writes the vertex buffers the passes draw). Each test prints
//! why and passes when there is no device (unless `PEMLIGHT_REQUIRE_GPU=1`); the data tests
//! also skip without the data folder.

mod render_support;

use glam::{Mat4, Quat, Vec3};
use pemlight_core::anim::{skin_vertices, Deformer, MorphTarget, Pose};
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{MeshUpdate, Scene};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::{Renderer, RendererOptions};
use pemlight_gpu::skin::skin_on_gpu;
use render_support::*;

/// Position tolerance, relative to the posed mesh's size (its bounds' diagonal). Both sides
/// evaluate the same expression in the same order in f32: about 30 operations per
/// coordinate (4 morph terms, the 4-matrix blend, the 4-term matrix-vector product), each
/// rounding by at most 2⁻²⁴ ≈ 6·10⁻⁸ of the largest term, which is of the mesh's size when
/// the joints carry no large translations. The GPU may contract a·b + c into a fused
/// multiply-add (one rounding fewer), so the two may differ by those roundings:
/// 30 · 6·10⁻⁸ ≈ 2·10⁻⁶; 1e-5 leaves a factor of five.
const POSITION_TOL_REL: f32 = 1e-5;

/// Normal tolerance, absolute (unit vectors): the cofactor products and the normalisation
/// add a few roundings of order 1 to the blend's; the same argument gives ≈ 2·10⁻⁶.
const NORMAL_TOL: f32 = 1e-5;

fn compare(what: &str, cpu: &(Vec<Vec3>, Vec<Vec3>), gpu: &(Vec<Vec3>, Vec<Vec3>)) {
    assert_eq!(cpu.0.len(), gpu.0.len(), "{what}: vertex counts");
    let mut b = pemlight_core::scene::Aabb::EMPTY;
    for &p in &cpu.0 {
        b.grow(p);
    }
    let tol = POSITION_TOL_REL * b.extent().length().max(1e-3);
    let mut worst = (0.0f32, 0.0f32);
    for (i, ((pc, pg), (nc, ng))) in cpu
        .0
        .iter()
        .zip(&gpu.0)
        .zip(cpu.1.iter().zip(&gpu.1))
        .enumerate()
    {
        let (dp, dn) = ((*pc - *pg).length(), (*nc - *ng).length());
        worst = (worst.0.max(dp), worst.1.max(dn));
        assert!(
            dp <= tol,
            "{what}: vertex {i}: CPU {pc} vs GPU {pg} (tolerance {tol})"
        );
        assert!(dn <= NORMAL_TOL, "{what}: normal {i}: CPU {nc} vs GPU {ng}");
    }
    eprintln!(
        "{what}: {} vertices, worst position difference {:.3e} m (tolerance {tol:.3e}), \
         normal {:.3e}",
        cpu.0.len(),
        worst.0,
        worst.1
    );
}

/// A strip of vertices with four influences each from five joints (one mirroring), and two
/// morph targets, one with normal displacements; posed with arbitrary joint matrices.
fn synthetic() -> (Deformer, Pose) {
    let n = 257; // not a multiple of the workgroup
    let f = |i: usize, k: f32| ((i as f32) * k).sin();
    let positions: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new(f(i, 0.37), 2.0 * f(i, 0.11), f(i, 0.71)))
        .collect();
    let normals: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new(f(i, 0.5), 1.0, f(i, 0.3)).normalize())
        .collect();
    let joints = (0..n)
        .map(|i| {
            [
                (i % 5) as u32,
                ((i + 1) % 5) as u32,
                ((i + 2) % 5) as u32,
                ((i + 3) % 5) as u32,
            ]
        })
        .collect();
    let weights = (0..n)
        .map(|i| {
            let a = 0.1 + f(i, 0.9).abs();
            [a, 0.3, 0.2 * f(i, 1.3).abs(), 0.05]
        })
        .collect();
    let targets = vec![
        MorphTarget {
            positions: (0..n)
                .map(|i| Vec3::new(0.0, 0.1 * f(i, 2.0), 0.0))
                .collect(),
            normals: (0..n)
                .map(|i| Vec3::new(0.05 * f(i, 3.0), 0.0, 0.0))
                .collect(),
        },
        MorphTarget {
            positions: (0..n).map(|i| Vec3::splat(0.02 * f(i, 0.2))).collect(),
            normals: Vec::new(),
        },
    ];
    let mut d = Deformer {
        positions,
        normals,
        joints,
        weights,
        joint_nodes: (0..5).collect(),
        inverse_bind: vec![Mat4::IDENTITY; 5],
        targets,
        morph_node: 0,
        joint_bounds: Vec::new(),
    };
    d.finish().expect("valid skin");
    let joint_matrices = (0..5)
        .map(|j| {
            let q =
                Quat::from_axis_angle(Vec3::new(1.0, j as f32, 0.5).normalize(), 0.4 * j as f32);
            let s = if j == 3 {
                Vec3::new(-1.0, 1.2, 0.9)
            } else {
                Vec3::splat(1.0 + 0.1 * j as f32)
            };
            Mat4::from_scale_rotation_translation(s, q, Vec3::new(0.3 * j as f32, -0.2, 0.1))
        })
        .collect();
    let pose = Pose {
        joint_matrices,
        morph_weights: vec![0.7, -0.4],
        bounds: pemlight_core::scene::Aabb::EMPTY,
    };
    (d, pose)
}

#[test]
fn gpu_skinning_matches_the_cpu_twin() {
    let Some(ctx) = ctx() else { return };
    let (d, pose) = synthetic();
    let cpu = skin_vertices(&d, &pose);
    let gpu = skin_on_gpu(&ctx, &d, None, &pose).expect("GPU skinning");
    compare("synthetic skin", &cpu, &(gpu.0, gpu.1));
    assert!(
        gpu.2.iter().all(|t| *t == glam::Vec4::ZERO),
        "no tangents in, none out"
    );
}

/// Tangents posed on the GPU against the CPU twin
/// (`pemlight_core::scene::tangents::skin_tangents`): directions within the normals'
/// tolerance, handedness exactly (the synthetic skin's joint 3 mirrors, so both signs occur).
#[test]
fn gpu_skinning_poses_tangents_like_the_cpu_twin() {
    use pemlight_core::scene::tangents::{skin_tangents, BindTangents};
    let Some(ctx) = ctx() else { return };
    let (d, pose) = synthetic();
    let n = d.positions.len();
    let f = |i: usize, k: f32| ((i as f32 * 0.37 + k).sin() * 3.0).sin();
    let bind = BindTangents {
        tangents: (0..n)
            .map(|i| {
                let t = d.normals[i].any_orthonormal_vector();
                t.extend(if i % 3 == 0 { -1.0 } else { 1.0 })
            })
            .collect(),
        targets: vec![
            (0..n)
                .map(|i| Vec3::new(0.1 * f(i, 0.5), 0.05, 0.0))
                .collect(),
            Vec::new(),
        ],
    };
    let cpu = skin_vertices(&d, &pose);
    let want = skin_tangents(&d, &pose, &bind, &cpu.1);
    let gpu = skin_on_gpu(&ctx, &d, Some(&bind), &pose).expect("GPU skinning");
    assert_eq!(gpu.2.len(), want.len());
    let mut signs = [0usize; 2];
    for (i, (g, c)) in gpu.2.iter().zip(&want).enumerate() {
        assert!(
            (g.truncate() - c.truncate()).length() <= NORMAL_TOL,
            "tangent {i}: GPU {g} against CPU {c}"
        );
        assert_eq!(g.w, c.w, "tangent {i}: handedness");
        signs[(g.w > 0.0) as usize] += 1;
    }
    assert!(signs[0] > 0 && signs[1] > 0, "both handednesses: {signs:?}");
}

fn data_scene(test: &str, file: &str, time: f32) -> Option<Scene> {
    let dir = pemlight_core::test_data::require(
        &format!("pemlight-gpu::skin_parity::{test}"),
        &[&format!("mesh/{file}")],
    )?;
    let o = pemlight_core::scene::Overrides {
        mesh: Some(dir.join("mesh").join(file)),
        time: Some(time),
        ground: Some(false),
        size: Some((IMAGE, IMAGE)),
        ..Default::default()
    };
    Some(
        pemlight_core::scene::build_scene(Default::default(), std::path::Path::new("."), &o)
            .expect("scene")
            .0,
    )
}

/// Every animation of every skinned figure of the data folder, at a few times.
#[test]
fn real_figures_skin_on_the_gpu_like_the_cpu() {
    let Some(ctx) = ctx() else { return };
    for file in ["CesiumMan.glb", "Fox.glb", "RiggedSimple.glb"] {
        let Some(scene) = data_scene("real_figures_skin_on_the_gpu_like_the_cpu", file, 0.0) else {
            continue;
        };
        for a in 0..scene.animations().len() {
            for t in [0.25f32, 0.5, 1.3] {
                for u in scene.pose(Some(a), t).unwrap() {
                    let MeshUpdate::Skinned { mesh, pose } = u else {
                        continue;
                    };
                    let d = &scene
                        .motion
                        .skinned
                        .iter()
                        .find(|s| s.mesh == mesh)
                        .unwrap()
                        .deformer;
                    let cpu = skin_vertices(d, &pose);
                    let gpu = skin_on_gpu(&ctx, d, None, &pose).expect("GPU skinning");
                    compare(
                        &format!("{file} animation {a} t = {t} mesh {mesh}"),
                        &cpu,
                        &(gpu.0, gpu.1),
                    );
                }
            }
        }
    }
}

/// `Renderer::pose_mesh` writes the renderer's own vertex buffers with the pose (read back,
/// equal to the CPU twin within the tolerances), its frame equals the frame of the same
/// vertices uploaded by `update_mesh` (up to the shadow fit, which uses the pose's
/// conservative bounds: mean difference within 1 % of the mean), and a pose with other
/// counts or a mesh without a skin is refused.
#[test]
fn the_renderer_draws_the_gpu_pose() {
    let Some(ctx) = ctx() else { return };
    // A two-joint bending tube built in code, so that no data is needed.
    let mut tube = uv_sphere(
        Vec3::new(0.0, 1.0, 0.0),
        0.3,
        12,
        16,
        material(0.5, 0.2, 0.5),
    );
    for p in &mut tube.positions {
        p.y = 1.0 + 3.0 * (p.y - 1.0);
    }
    let n = tube.positions.len();
    let mut d = Deformer {
        positions: tube.positions.clone(),
        normals: tube.normals.clone(),
        joints: vec![[0, 1, 0, 0]; n],
        weights: tube
            .positions
            .iter()
            .map(|p| {
                let w = ((p.y - 0.3) / 1.4).clamp(0.0, 1.0);
                [1.0 - w, w, 0.0, 0.0]
            })
            .collect(),
        joint_nodes: vec![0, 1],
        inverse_bind: vec![Mat4::IDENTITY, Mat4::from_translation(-Vec3::Y)],
        targets: Vec::new(),
        morph_node: 0,
        joint_bounds: Vec::new(),
    };
    d.finish().unwrap();
    let bend = Mat4::from_translation(Vec3::Y) * Mat4::from_rotation_z(0.8);
    let joint_matrices = vec![Mat4::IDENTITY, bend * Mat4::from_translation(-Vec3::Y)];
    let nodes = pemlight_core::anim::NodePose {
        world: vec![Mat4::IDENTITY, bend],
        weights: vec![Vec::new(), Vec::new()],
    };
    let pose = d.pose(&nodes);
    assert_eq!(pose.joint_matrices, joint_matrices);
    let s = scene(
        vec![tube, quad(0.0, 0.0, 0.0, 3.0, material(0.5, 0.0, 0.0))],
        camera(Vec3::new(2.5, 2.0, 4.0), Vec3::new(0.0, 1.0, 0.0), 50.0),
    );
    let lighting = lighting(&ctx, test_environment(), 12);
    let options = RendererOptions {
        ..options(ShadowMode::Regions)
    };
    let mut posed = Renderer::new(&ctx, &s, &lighting, options).unwrap();
    posed.add_skin(&ctx, 0, &d, None).unwrap();
    posed.pose_mesh(&ctx, 0, &pose).unwrap();
    let on_gpu = posed.read_mesh_vertices(&ctx, 0).unwrap();
    let cpu = skin_vertices(&d, &pose);
    compare("renderer vertex buffers", &cpu, &on_gpu);
    let f_gpu = posed.render(&ctx).unwrap();

    let mut uploaded = Renderer::new(&ctx, &s, &lighting, options).unwrap();
    uploaded.update_mesh(0, &cpu.0, &cpu.1).unwrap();
    let f_cpu = uploaded.render(&ctx).unwrap();
    let mean = f_cpu
        .image
        .data
        .iter()
        .map(|c| c.max_element())
        .sum::<f32>()
        / f_cpu.image.data.len() as f32;
    let diff = mean_abs_difference(&f_gpu.image, &f_cpu.image);
    assert!(diff <= 0.01 * mean, "mean difference {diff} (mean {mean})");
    let rest = Renderer::new(&ctx, &s, &lighting, options)
        .unwrap()
        .render(&ctx)
        .unwrap();
    assert!(
        mean_abs_difference(&rest.image, &f_gpu.image) > 10.0 * diff,
        "the pose changes the picture"
    );

    let bad = Pose {
        joint_matrices: vec![Mat4::IDENTITY],
        ..pose.clone()
    };
    let e = posed.pose_mesh(&ctx, 0, &bad).unwrap_err().to_string();
    assert!(
        e.contains("1 joint matrices") && e.contains("2 joints"),
        "{e}"
    );
    let e = posed.pose_mesh(&ctx, 1, &pose).unwrap_err().to_string();
    assert!(e.contains("no skin"), "{e}");
}

/// `Renderer::apply_motion` with a rotation (the viewer's environment rotation while an
/// animation plays) draws the CPU twin's vertices turned by that rotation: the joint
/// matrices are left-multiplied on the GPU, given vertices (a sequence frame) rotated on the
/// CPU; the mesh's bounds (the shadow fit's) hold the turned vertices. The rotation must
/// matter (the unturned pose is far from the turned one), so the test can fail.
#[test]
fn apply_motion_turns_the_pose_by_the_rotation() {
    let Some(ctx) = ctx() else { return };
    let (d, mut pose) = synthetic();
    let q = Quat::from_rotation_y(-(70.0f32).to_radians());
    let cpu = skin_vertices(&d, &pose);
    // The synthetic pose has arbitrary joint matrices and no bounds: the posed vertices' box.
    pose.bounds = pemlight_core::scene::Aabb::EMPTY;
    for &p in &cpu.0 {
        pose.bounds.grow(p);
    }
    let turned_cpu: (Vec<Vec3>, Vec<Vec3>) = (
        cpu.0.iter().map(|&p| q * p).collect(),
        cpu.1.iter().map(|&n| q * n).collect(),
    );
    // A mesh of the synthetic skin's vertex count (its triangles do not matter here), and a
    // second mesh whose vertices are given.
    let m = pemlight_core::scene::Mesh::new(
        "strip",
        d.positions.clone(),
        d.normals.clone(),
        (0..d.positions.len() as u32 - 2)
            .map(|i| [i, i + 1, i + 2])
            .collect(),
        material(0.5, 0.0, 0.0),
    );
    let given = quad(0.0, 0.0, 0.0, 2.0, material(0.5, 0.0, 0.0));
    let s = scene(
        vec![m, given.clone()],
        camera(Vec3::new(2.5, 2.0, 4.0), Vec3::ZERO, 50.0),
    );
    let lighting = lighting(&ctx, test_environment(), 4);
    let mut r = Renderer::new(&ctx, &s, &lighting, options(ShadowMode::Regions)).unwrap();
    r.add_skin(&ctx, 0, &d, None).unwrap();
    let shifted: Vec<Vec3> = given
        .positions
        .iter()
        .map(|&p| p + Vec3::new(0.5, 0.25, 0.0))
        .collect();
    let updates = vec![
        MeshUpdate::Skinned {
            mesh: 0,
            pose: pose.clone(),
        },
        MeshUpdate::Vertices {
            mesh: 1,
            positions: shifted.clone(),
            normals: given.normals.clone(),
            tangents: None,
        },
    ];
    r.apply_motion(&ctx, &updates, q).unwrap();
    let on_gpu = r.read_mesh_vertices(&ctx, 0).unwrap();
    compare("skin turned by apply_motion", &turned_cpu, &on_gpu);
    let far = cpu
        .0
        .iter()
        .zip(&turned_cpu.0)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(far > 0.1, "the rotation moved nothing ({far})");
    let b = r.bounds();
    for p in &turned_cpu.0 {
        assert!(
            p.cmpge(b.min - 1e-4).all() && p.cmple(b.max + 1e-4).all(),
            "{p} outside the bounds {b:?}"
        );
    }
    let (p1, n1) = r.read_mesh_vertices(&ctx, 1).unwrap();
    for ((got, want), (gn, wn)) in p1
        .iter()
        .zip(shifted.iter().map(|&p| q * p))
        .zip(n1.iter().zip(given.normals.iter().map(|&n| q * n)))
    {
        assert!((*got - want).length() < 1e-5, "{got} vs {want}");
        assert!((*gn - wn).length() < 1e-5, "{gn} vs {wn}");
    }
    // Unturned, the same updates give the CPU twin as it is.
    r.apply_motion(&ctx, &updates, Quat::IDENTITY).unwrap();
    compare(
        "skin by apply_motion, no rotation",
        &cpu,
        &r.read_mesh_vertices(&ctx, 0).unwrap(),
    );
}

/// Reports (asserts nothing; `cargo test --release -p pemlight-gpu --test skin_parity --
/// --ignored --nocapture`): wall time of one GPU skinning dispatch of CesiumMan's walk,
/// pose upload and wait included, against the CPU twin on one thread.
#[test]
#[ignore = "a timing report, not a test"]
fn report_skinning_time() {
    let Some(ctx) = ctx() else { return };
    let Some(scene) = data_scene("report_skinning_time", "CesiumMan.glb", 0.0) else {
        return;
    };
    let s = &scene.motion.skinned[0];
    let pipeline = pemlight_gpu::skin::SkinPipeline::new(&ctx).unwrap();
    let bytes = 12 * s.deformer.positions.len() as u64;
    let buffer = |what: &str, size: u64| {
        ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(what),
            size,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        })
    };
    let (p, n) = (
        buffer("report positions", bytes),
        buffer("report normals", bytes),
    );
    let t = buffer("report tangents", bytes / 3 * 4);
    let skin = pemlight_gpu::skin::GpuSkin::new(
        &ctx,
        &pipeline,
        "report",
        &s.deformer,
        s.tangents.as_deref(),
        pemlight_gpu::skin::SkinOutputs {
            positions: &p,
            normals: &n,
            tangents: &t,
        },
    )
    .unwrap();
    let runs = 50;
    let poses: Vec<_> = (0..runs)
        .map(
            |k| match &scene.pose(Some(0), k as f32 * 0.04).unwrap()[0] {
                MeshUpdate::Skinned { pose, .. } => pose.clone(),
                _ => unreachable!(),
            },
        )
        .collect();
    skin.dispatch(&ctx, &pipeline, &poses[0]).unwrap();
    ctx.wait().unwrap();
    let t = std::time::Instant::now();
    for pose in &poses {
        skin.dispatch(&ctx, &pipeline, pose).unwrap();
        ctx.wait().unwrap();
    }
    let gpu_ms = t.elapsed().as_secs_f64() * 1e3 / runs as f64;
    let t = std::time::Instant::now();
    for pose in &poses {
        std::hint::black_box(skin_vertices(&s.deformer, pose));
    }
    let cpu_ms = t.elapsed().as_secs_f64() * 1e3 / runs as f64;
    eprintln!(
        "CesiumMan ({} vertices, {} joints) on {}: GPU skinning {gpu_ms:.3} ms per frame \
         (dispatch and wait), CPU twin {cpu_ms:.3} ms",
        s.deformer.positions.len(),
        s.deformer.joint_nodes.len(),
        ctx.info.name
    );
}
