//! The hostile files of the data folder (`$PEMLIGHT_DATA/bad-input/`, default `../shared/data`
//! beside the workspace; skipped with a printed reason when absent): each must give a typed
//! error naming the file, without a panic and quickly, or (the `bad-*` files) load with unit
//! normals. One test per file, so that a regression names the file that brought it back.

use glam::Mat4;
use pemlight_core::env::load_equirect;
use pemlight_core::scene::{load_mesh_file, SceneError};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Time one load may take, in seconds. The command line must answer within 1 s;
/// here the debug build runs beside the other tests on a shared 2-core machine, so 2 s,
/// while the faults it guards against took 3.4 s to minutes (or aborted).
const TIME_BUDGET: Duration = Duration::from_secs(2);

/// |‖n‖ − 1| allowed for a loaded normal: f32 normalisation leaves a few ulp (1e-6); the bad
/// glTF's normals were 5.8 % long, the bad OBJ/PLY's zero.
const UNIT_TOL: f32 = 1e-5;

/// The bad-input folder, or `None` (with the reason printed) when the data is absent.
fn bad_input() -> Option<PathBuf> {
    let dir = std::env::var_os("PEMLIGHT_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
        .join("bad-input");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: no test data at {} (set PEMLIGHT_DATA)",
            dir.display()
        );
        None
    }
}

/// Runs `load` on `name` and checks the time budget; `None` when the data is absent.
fn timed<T>(name: &str, load: impl FnOnce(&Path) -> T) -> Option<(PathBuf, T)> {
    let path = bad_input()?.join(name);
    assert!(
        path.is_file(),
        "{} is missing from the data",
        path.display()
    );
    let start = Instant::now();
    let result = load(&path);
    let took = start.elapsed();
    assert!(took < TIME_BUDGET, "{name}: took {took:?}");
    Some((path, result))
}

/// `name` as a mesh must fail with an error that names it.
fn mesh_fails(name: &str) -> Option<SceneError> {
    let (path, result) = timed(name, |p| load_mesh_file(p, Mat4::IDENTITY))?;
    let e = match result {
        Ok((meshes, _)) => panic!("{name}: loaded {} mesh(es)", meshes.len()),
        Err(e) => e,
    };
    let msg = e.to_string();
    assert!(msg.contains(&*path.to_string_lossy()), "{name}: {msg}");
    Some(e)
}

/// `name` as a mesh must either fail naming the file or load with unit normals only.
fn mesh_loads_unit_or_fails(name: &str) {
    let Some((path, result)) = timed(name, |p| load_mesh_file(p, Mat4::IDENTITY)) else {
        return;
    };
    match result {
        Ok((meshes, _)) => {
            for m in &meshes {
                for (i, n) in m.normals.iter().enumerate() {
                    assert!(
                        (n.length() - 1.0).abs() <= UNIT_TOL,
                        "{name}: mesh {} normal {i} is {n} (length {})",
                        m.name,
                        n.length()
                    );
                }
            }
        }
        Err(e) => assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}"),
    }
}

/// `name` as an environment map must fail with an error that names it.
fn env_fails(name: &str) {
    let Some((path, result)) = timed(name, |p| load_equirect(p, false)) else {
        return;
    };
    match result {
        Ok((img, _)) => panic!("{name}: loaded {}x{}", img.width, img.height),
        Err(e) => assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}"),
    }
}

#[test]
fn panic_gltf_missing_position_accessor() {
    if let Some(e) = mesh_fails("panic-gltf-f2e675aba1d2c5fd.glb") {
        assert!(e.to_string().contains("accessor 4"), "{e}");
    }
}

#[test]
fn panic_gltf_image_without_uri_or_buffer_view() {
    mesh_fails("panic-gltf-4cb5e77b3b52b261.glb");
}

#[test]
fn panic_gltf_image_without_mime_type() {
    // The fuzzed file also has a buffer view past its buffer, which is found first; the
    // missing mimeType alone is covered by the scene module's own tests.
    mesh_fails("panic-gltf-3ee527fa9fd5ab53.glb");
}

#[test]
fn panic_gltf_buffer_view_offset_2p31() {
    mesh_fails("panic-gltf-a8b3eae47df9ed90.glb");
}

#[test]
fn panic_gltf_mat4_indices() {
    mesh_fails("panic-gltf-a3bd182aa8b3afa2.glb");
}

/// TEXCOORD_0 of component type BYTE: `unreachable!()` in the gltf crate's reader before;
/// now an error naming the set (the texture-coordinate reader checks the type first).
#[test]
fn panic_gltf_texcoord_i8() {
    if let Some(e) = mesh_fails("panic-gltf-texcoord-i8.gltf") {
        assert!(e.to_string().contains("TEXCOORD_0"), "{e}");
    }
}

#[test]
fn oom_ply_property_less_element() {
    if let Some(e) = mesh_fails("oom-ply-noprop-element.ply") {
        assert!(matches!(e, SceneError::Ply { .. }), "{e:?}");
    }
}

#[test]
fn oom_gltf_dev_zero_uri() {
    if let Some(e) = mesh_fails("oom-gltf-devzero-uri.gltf") {
        assert!(matches!(e, SceneError::Confined { .. }), "{e:?}");
        assert!(e.to_string().contains("/dev/zero"), "{e}");
    }
}

#[test]
fn bad_obj_overflowing_cross_product() {
    mesh_loads_unit_or_fails("bad-obj-11ef791746d4443e.obj");
}

#[test]
fn bad_ply_overflowing_cross_product() {
    mesh_loads_unit_or_fails("bad-ply-6bfc26361ae62385.ply");
}

#[test]
fn bad_gltf_non_unit_normals() {
    mesh_loads_unit_or_fails("bad-gltf-65dde217842efa22.glb");
}

#[test]
fn abort_exr_b44_inverted_window() {
    env_fails("abort-exr-b44-inverted-window.exr");
}

#[test]
fn oom_exr_zips_inverted_window() {
    env_fails("oom-exr-zips-inverted-window.exr");
}

#[test]
fn oom_exr_wide_zips() {
    env_fails("oom-exr-wide-zips-694B.exr");
}

#[test]
fn oom_exr_2p28_without_pixels() {
    env_fails("oom-exr-2p28.exr");
}

#[test]
fn oom_hdr_2p28_without_pixels() {
    env_fails("oom-hdr-2p28.hdr");
}

#[test]
fn panic_gltf_animation_target_path() {
    if let Some(e) = mesh_fails("panic-gltf-anim-target-path.gltf") {
        let e = e.to_string();
        assert!(
            e.contains("animations[0].channels[0].target.path: not one of"),
            "{e}"
        );
    }
}

#[test]
fn panic_gltf_animation_target_node() {
    if let Some(e) = mesh_fails("panic-gltf-anim-target-node.gltf") {
        let e = e.to_string();
        assert!(
            e.contains("animations[0].channels[0].target.node 9: the file has no nodes"),
            "{e}"
        );
    }
}

/// TEXCOORD_0 of component type BYTE: the accessor's type must be checked before the
/// `gltf` crate reads it (glTF allows unsigned byte or short, normalised, and float).
#[test]
fn panic_gltf_texcoord_of_bytes() {
    if let Some(e) = mesh_fails("panic-gltf-texcoord-i8.gltf") {
        assert!(e.to_string().contains("TEXCOORD_0"), "{e}");
    }
}

/// The skin's inverse bind matrix scales by about 10³⁷: posed, its normals overflowed to
/// zero. Refused, naming the skin (`pemlight_core::anim`, "Range").
#[test]
fn bad_gltf_skin_with_a_huge_inverse_bind_matrix() {
    if let Some(e) = mesh_fails("bad-gltf-skin-huge-ibm-zero-normal.gltf") {
        let e = e.to_string();
        assert!(
            e.contains("skin 0") && e.contains("inverse bind matrix"),
            "{e}"
        );
    }
}

/// A valid 32768 × 32 map, black everywhere: reading it into the default faces of 256² cost
/// k = 82 sub-samples per axis and texel (more than ten minutes) before the black map could
/// be refused; the source is now box-filtered to 2048 × 32 first and k is 6
/// (`pemlight_core::env::resample`, module docs), so the refusal comes within the budget.
#[test]
fn hang_exr_wide_map_resamples_within_the_budget() {
    use pemlight_core::env::{
        load_environment, resample::equirect_to_cube_cost, EnvError, EnvOptions,
    };
    use pemlight_core::scene::EnvSource;
    let name = "hang-exr-wide-32768x32-rle.exr";
    let Some((path, result)) = timed(name, |p| {
        load_environment(&EnvSource::File(p.to_path_buf()), &EnvOptions::default())
    }) else {
        return;
    };
    match result {
        Err(e @ EnvError::AllBlack { .. }) => {
            assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}")
        }
        other => panic!("{name}: {other:?}"),
    }
    let cost = equirect_to_cube_cost(32768, 32, EnvOptions::default().face_size);
    assert!(cost.k <= 6, "{cost:?}");
}

/// Every file of the folder is covered by a test above (a new file must get its own).
#[test]
fn every_bad_input_file_has_a_test() {
    let Some(dir) = bad_input() else { return };
    let source = include_str!("bad_input.rs");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name != "README.md" {
            assert!(
                source.contains(&format!("\"{name}\"")),
                "{name} has no test"
            );
        }
    }
}

/// Found by the fuzzer (`fuzz/regressions/exr/`): a 757-byte tiled EXR whose tiles are
/// 4 million pixels wide on an 8 × 4 image and whose one chunk declares 338 MB; the exr crate
/// reserved the declared size before reading. The loader now checks every chunk against the
/// bytes that follow it.
#[test]
fn exr_chunk_declaring_more_than_the_file_holds() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions/exr/tile-chunk-beyond-file.exr");
    let e = pemlight_core::env::load_equirect(&path, false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tile-chunk-beyond-file.exr") && e.contains("declares 338722925 bytes"),
        "{e}"
    );
}
