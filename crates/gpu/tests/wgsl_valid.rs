//! CPU-only checks of every WGSL module (docs/design.md, "Shape of the code"): each `.wgsl` file
//! under `crates/gpu/src/` parses and validates with naga — the parts of the shading shader
//! (`render/shade/`) within the module of every lighting method that holds them, and a part
//! that no method holds is an error — and every struct the PEM and smoke
//! kernels share with Rust has the size and member offsets of its `#[repr(C)]` `Pod` twin,
//! computed by naga's `proc::Layouter` — so the Rust struct is the one source of truth and a
//! drifting WGSL struct fails here rather than on a GPU. Other passes check their own structs
//! with the same helpers (`tests/common/mod.rs`).

mod common;

use common::check_layout;
use pemlight_gpu::pem::{self, LevelParams, PemFormat, ReadbackParams};
use pemlight_gpu::render::shade::{shading_parts, shading_source, SHADING_METHODS};
use pemlight_gpu::smoke::{self, SmokeParams};

#[test]
fn every_wgsl_file_parses_and_validates() {
    let root = common::shader_root();
    let files = common::wgsl_files(&root);
    let names: Vec<String> = files
        .iter()
        .map(|p| p.strip_prefix(&root).unwrap().display().to_string())
        .collect();
    // The walk must find the shaders this crate is known to have (guards against a wrong
    // root making the test vacuous).
    for known in [
        "pem/pem.wgsl",
        "pem/readback.wgsl",
        "smoke/smoke.wgsl",
        "render/shade/main.wgsl",
    ] {
        assert!(
            names.iter().any(|n| n == known),
            "{known} not found in {names:?}"
        );
    }
    let parts: Vec<&str> = SHADING_METHODS
        .iter()
        .flat_map(|&method| shading_parts(method))
        .map(|part| part.path)
        .collect();
    for (path, name) in files.iter().zip(&names) {
        if name.starts_with("render/shade/") {
            // A part of the shading modules, not a module by itself: validated below in
            // every module that holds it.
            assert!(
                parts.contains(&name.as_str()),
                "{name} is a part of no lighting method's module: list it in \
                 render::shade::manifest or delete it"
            );
            continue;
        }
        if name == "render/shadow_mask.wgsl" {
            // The masked shadow pass's fragment, compiled after the depth pass and the mesh
            // uniforms' struct (render::shadow::shadow_mask_source).
            let source = pemlight_gpu::render::shadow::shadow_mask_source();
            assert!(source.ends_with(&std::fs::read_to_string(path).expect("readable shader")));
            common::validate(name, &source);
            continue;
        }
        let mut source = std::fs::read_to_string(path).expect("readable shader");
        // A module the Rust side compiles with another appended is validated so.
        for (file, appended) in APPENDED {
            if name == file {
                source += &std::fs::read_to_string(root.join(appended)).expect("readable shader");
            }
        }
        common::validate(name, &source);
    }
    for method in SHADING_METHODS {
        common::validate(
            &format!("shading module ({method:?})"),
            &shading_source(method),
        );
    }
}

/// Shaders compiled with another file appended (`pem::sparse::PROBE_WGSL`).
const APPENDED: [(&str, &str); 1] = [("pem/sparse_probe.wgsl", "pem/sparse_lookup.wgsl")];

/// The shading modules are assembled from the files on disk that their parts name, each
/// part once, in order.
#[test]
fn shading_parts_are_the_files_on_disk() {
    let root = common::shader_root();
    for method in SHADING_METHODS {
        let source = shading_source(method);
        let mut rest = source.as_str();
        for part in shading_parts(method) {
            let on_disk = std::fs::read_to_string(root.join(part.path))
                .unwrap_or_else(|e| panic!("{method:?}: part {}: {e}", part.path));
            assert_eq!(on_disk, part.source, "{method:?}: {}", part.path);
            let at = rest
                .find(part.source)
                .unwrap_or_else(|| panic!("{method:?}: {} not in order", part.path));
            rest = &rest[at + part.source.len()..];
        }
    }
}

/// The sources the Rust side compiles — the embedded files and the format-substituted PEM
/// variant — are the files on disk and valid.
#[test]
fn embedded_and_substituted_sources_validate() {
    let root = common::shader_root();
    let on_disk = |p: &str| std::fs::read_to_string(root.join(p)).expect("readable shader");
    assert_eq!(on_disk("pem/pem.wgsl"), pem::PEM_WGSL);
    assert_eq!(on_disk("pem/readback.wgsl"), pem::READBACK_WGSL);
    assert_eq!(on_disk("smoke/smoke.wgsl"), smoke::SMOKE_WGSL);
    for format in [PemFormat::Rgba16Float, PemFormat::Rgba32Float] {
        common::validate(
            &format!("pem.wgsl ({format:?})"),
            &pem::shader_source(format),
        );
    }
}

#[test]
fn shared_structs_match_their_rust_twins() {
    let pem_module = common::validate("pem.wgsl", pem::PEM_WGSL);
    let level = check_layout!(
        pem_module,
        "LevelParams",
        LevelParams,
        [
            taps,
            tap4,
            size,
            layers,
            pad_offset,
            weight_src_offset,
            weight_dst_offset,
            _padding0,
            _padding1,
        ]
    );
    common::assert_bound_structs_checked(&pem_module, &[level]);

    let readback_module = common::validate("readback.wgsl", pem::READBACK_WGSL);
    let readback = check_layout!(
        readback_module,
        "ReadbackParams",
        ReadbackParams,
        [size, first_layer, layers, _padding]
    );
    common::assert_bound_structs_checked(&readback_module, &[readback]);

    let smoke_module = common::validate("smoke.wgsl", smoke::SMOKE_WGSL);
    let params = check_layout!(
        smoke_module,
        "SmokeParams",
        SmokeParams,
        [count, scale, offset, _padding]
    );
    common::assert_bound_structs_checked(&smoke_module, &[params]);
}

/// The constants the Rust side dispatches and sizes with are the shaders' own.
#[test]
fn dispatch_constants_match_the_shaders() {
    let pem_module = common::validate("pem.wgsl", pem::PEM_WGSL);
    assert_eq!(common::wgsl_u32_const(&pem_module, "TILE"), pem::TILE);
    let edge = pem::WORKGROUP_EDGE;
    for entry in ["write_level0", "build_level"] {
        assert_eq!(
            common::workgroup_size(&pem_module, entry),
            [edge, edge, 1],
            "{entry}"
        );
    }
    // The fused kernel's tile is its workgroup: one invocation per output texel.
    assert_eq!(pem::TILE, edge);
    assert_eq!(
        common::workgroup_bytes(&pem_module),
        pem::WORKGROUP_STORAGE_BYTES
    );
    let readback_module = common::validate("readback.wgsl", pem::READBACK_WGSL);
    assert_eq!(
        common::workgroup_size(&readback_module, "read_level"),
        [edge, edge, 1]
    );

    let smoke_module = common::validate("smoke.wgsl", smoke::SMOKE_WGSL);
    assert_eq!(
        common::wgsl_u32_const(&smoke_module, "WORKGROUP"),
        smoke::WORKGROUP
    );
    assert_eq!(
        common::workgroup_size(&smoke_module, "smoke_main"),
        [smoke::WORKGROUP, 1, 1]
    );
}

/// The checks above are not vacuous: a broken shader and a drifted struct are caught.
#[test]
fn broken_shaders_and_drifted_structs_are_caught() {
    let undefined = pem::PEM_WGSL.replace("sum / weight", "sum / undefined_name");
    assert!(naga::front::wgsl::parse_str(&undefined).is_err());
    // Valid syntax, wrong type: a vec3 stored as a texel.
    let mistyped = pem::PEM_WGSL.replace("stored(sum / weight)", "sum / weight");
    let invalid = match naga::front::wgsl::parse_str(&mistyped) {
        Err(_) => true,
        Ok(m) => naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            common::baseline_capabilities(),
        )
        .validate(&m)
        .is_err(),
    };
    assert!(invalid, "a vec3 textureStore validated");
    // A member moved in WGSL: the layout check fails.
    let drifted = pem::PEM_WGSL.replacen(
        "    tap4: f32,\n    size: u32,",
        "    size: u32,\n    tap4: f32,",
        1,
    );
    assert_ne!(drifted, pem::PEM_WGSL);
    let module = common::validate("drifted pem.wgsl", &drifted);
    let (size, members) = common::rust_layout!(
        LevelParams,
        [
            taps,
            tap4,
            size,
            layers,
            pad_offset,
            weight_src_offset,
            weight_dst_offset,
            _padding0,
            _padding1,
        ]
    );
    let caught = common::compare_layout(&module, "LevelParams", size, &members);
    assert!(caught.is_err(), "a swapped member passed the layout check");
    // And a Rust struct of another size.
    let wrong_size = common::compare_layout(&module, "LevelParams", size + 16, &members);
    assert!(wrong_size.unwrap_err().contains("size of LevelParams"));
}

/// The skinning kernel's structs are their Rust twins, its workgroup the Rust side's, and
/// the embedded source the file on disk.
#[test]
fn skin_kernel_matches_its_rust_side() {
    use pemlight_gpu::skin::{self, SkinParams, SkinVertex};
    let root = common::shader_root();
    let on_disk = std::fs::read_to_string(root.join("skin/skin.wgsl")).expect("readable shader");
    assert_eq!(on_disk, skin::SKIN_WGSL);
    let module = common::validate("skin.wgsl", skin::SKIN_WGSL);
    let params = check_layout!(
        module,
        "SkinParams",
        SkinParams,
        [vertex_count, target_count, joint_count, _pad0]
    );
    let vertex = check_layout!(
        module,
        "SkinVertex",
        SkinVertex,
        [position, _pad0, normal, _pad1, joints, weights, tangent]
    );
    common::assert_bound_structs_checked(&module, &[params, vertex]);
    assert_eq!(
        common::wgsl_u32_const(&module, "WORKGROUP"),
        skin::WORKGROUP
    );
    assert_eq!(
        common::workgroup_size(&module, "skin_main"),
        [skin::WORKGROUP, 1, 1]
    );
}
