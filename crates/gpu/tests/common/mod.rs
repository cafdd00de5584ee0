//! Shared helpers of the GPU crate's integration tests: naga validation of WGSL and the check
//! of a WGSL struct against its `#[repr(C)]` `Pod` Rust twin (docs/design.md: shared Rust/WGSL
//! structs have one source of truth, checked against the WGSL layout in a test).
//!
//! Use from a test file with `mod common;` and, for the layout check,
//! `use common::check_layout;`:
//!
//! ```ignore
//! let module = common::validate("pem.wgsl", pem::PEM_WGSL);
//! let level = check_layout!(module, "LevelParams", LevelParams, [taps, tap4, size]);
//! common::assert_bound_structs_checked(&module, &[level]);
//! ```

#![allow(dead_code, unused_macros, unused_imports)]

use naga::valid::{Capabilities, ValidationFlags, Validator};
use std::path::{Path, PathBuf};

/// `crates/gpu/src`, where every WGSL module lives beside its Rust.
pub fn shader_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.wgsl` file under `dir`, recursively, sorted.
pub fn wgsl_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            out.extend(wgsl_files(&path));
        } else if path.extension().is_some_and(|e| e == "wgsl") {
            out.push(path);
        }
    }
    out
}

/// The naga capabilities wgpu grants a WebGPU-compliant device with no optional features
/// (`wgpu_naga_bridge`, the mapping wgpu itself uses): cube-map arrays, f16 packing in f32,
/// multisampled shading. A shader valid under these runs on every adapter the project
/// targets; one that needs more must say which feature in its module docs and ask for it.
pub fn baseline_capabilities() -> Capabilities {
    wgpu_naga_bridge::features_to_naga_capabilities(
        wgpu::Features::empty(),
        wgpu::DownlevelFlags::compliant(),
    )
}

/// Parses and validates `source` with [`baseline_capabilities`]; panics with naga's report
/// naming `name`.
pub fn validate(name: &str, source: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{name} does not parse:\n{}", e.emit_to_string(source)));
    Validator::new(ValidationFlags::all(), baseline_capabilities())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name} does not validate:\n{}", e.emit_to_string(source)));
    module
}

/// The struct named `name` in `module` and naga's layout of it: its size and its members'
/// names and byte offsets, in declaration order.
pub fn wgsl_struct(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter
        .update(module.to_ctx())
        .expect("naga lays the module out");
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("struct {name} not in the module"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    let members = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
        .collect();
    (layouter[handle].size, members)
}

/// The layout of a Rust struct as [`compare_layout`] takes it: its size and its listed fields'
/// names and `std::mem::offset_of!` offsets, in the order given.
macro_rules! rust_layout {
    ($rust:ty, [$($field:ident),* $(,)?]) => {
        (
            std::mem::size_of::<$rust>(),
            vec![$((stringify!($field).to_string(), std::mem::offset_of!($rust, $field) as u32)),*],
        )
    };
}
pub(crate) use rust_layout;

/// `Err` with a description unless the WGSL struct `name` of `module` has `size` bytes and
/// exactly the `members` (name, offset), in order.
pub fn compare_layout(
    module: &naga::Module,
    name: &str,
    size: usize,
    members: &[(String, u32)],
) -> Result<(), String> {
    let (wgsl_size, wgsl_members) = wgsl_struct(module, name);
    if wgsl_size as usize != size {
        return Err(format!("size of {name}: WGSL {wgsl_size}, Rust {size}"));
    }
    if wgsl_members != members {
        return Err(format!(
            "members of {name}:\n  WGSL {wgsl_members:?}\n  Rust {members:?}"
        ));
    }
    Ok(())
}

/// Checks the WGSL struct `$name` of `$module` against the Rust type `$rust` whose fields
/// are listed in declaration order: same size, the same member names in the same order at
/// the same offsets. Panics with the difference; evaluates to `$name`, for
/// [`assert_bound_structs_checked`].
macro_rules! check_layout {
    ($module:expr, $name:literal, $rust:ty, [$($field:ident),* $(,)?]) => {{
        let (size, members) = crate::common::rust_layout!($rust, [$($field),*]);
        if let Err(e) = crate::common::compare_layout(&$module, $name, size, &members) {
            panic!("{e}");
        }
        $name
    }};
}
pub(crate) use check_layout;

/// Asserts that every struct a uniform or storage binding of `module` holds — directly or as
/// the element of an array — is named in `checked`, so that a new shared struct cannot skip
/// [`check_layout!`].
pub fn assert_bound_structs_checked(module: &naga::Module, checked: &[&str]) {
    for (_, var) in module.global_variables.iter() {
        if !matches!(
            var.space,
            naga::AddressSpace::Uniform | naga::AddressSpace::Storage { .. }
        ) {
            continue;
        }
        let mut ty = &module.types[var.ty];
        while let naga::TypeInner::Array { base, .. } = ty.inner {
            ty = &module.types[base];
        }
        if matches!(ty.inner, naga::TypeInner::Struct { .. }) {
            let name = ty.name.as_deref().unwrap_or("<anonymous>");
            assert!(
                checked.contains(&name),
                "struct {name} of binding {:?} has no Rust twin checked by check_layout!",
                var.name
            );
        }
    }
}

/// The value of the `u32` constant `name` of `module`.
pub fn wgsl_u32_const(module: &naga::Module, name: &str) -> u32 {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("constant {name} not in the module"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v,
        ref other => panic!("{name} is not a u32 literal: {other:?}"),
    }
}

/// The value of the `f32` constant `name` of `module`.
pub fn wgsl_f32_const(module: &naga::Module, name: &str) -> f32 {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("constant {name} not in the module"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::F32(v)) => v,
        naga::Expression::Literal(naga::Literal::AbstractFloat(v)) => v as f32,
        ref other => panic!("{name} is not an f32 literal: {other:?}"),
    }
}

/// The workgroup size of entry point `name` of `module`.
pub fn workgroup_size(module: &naga::Module, name: &str) -> [u32; 3] {
    module
        .entry_points
        .iter()
        .find(|e| e.name == name)
        .unwrap_or_else(|| panic!("entry point {name} not in the module"))
        .workgroup_size
}

/// Bytes of workgroup memory `module` declares (all its `var<workgroup>`s, by naga's layout).
pub fn workgroup_bytes(module: &naga::Module) -> u32 {
    let mut layouter = naga::proc::Layouter::default();
    layouter
        .update(module.to_ctx())
        .expect("naga lays the module out");
    module
        .global_variables
        .iter()
        .filter(|(_, v)| v.space == naga::AddressSpace::WorkGroup)
        .map(|(_, v)| layouter[v.ty].size)
        .sum()
}

/// What a binding is, in words both sides can be reduced to: `uniform`, `storage read`,
/// `storage read-write`, `texture float D2Array`, `texture depth D2Array`, `storage texture
/// D2Array`, `sampler`, `comparison sampler` (multisampled textures say so).
fn layout_kind(ty: &wgpu::BindingType) -> String {
    use wgpu::{BindingType as B, BufferBindingType as Buf, TextureSampleType as T};
    match ty {
        B::Buffer {
            ty: Buf::Uniform, ..
        } => "uniform".into(),
        B::Buffer {
            ty: Buf::Storage { read_only },
            ..
        } => format!("storage {}", if *read_only { "read" } else { "read-write" }),
        B::Texture {
            sample_type,
            view_dimension,
            multisampled,
        } => {
            let kind = match sample_type {
                T::Float { .. } => "float",
                T::Depth => "depth",
                T::Sint => "sint",
                T::Uint => "uint",
            };
            let ms = if *multisampled { " multisampled" } else { "" };
            format!("texture {kind} {view_dimension:?}{ms}")
        }
        B::StorageTexture { view_dimension, .. } => format!("storage texture {view_dimension:?}"),
        B::Sampler(wgpu::SamplerBindingType::Comparison) => "comparison sampler".into(),
        B::Sampler(_) => "sampler".into(),
        other => format!("{other:?}"),
    }
}

/// [`layout_kind`] of a shader resource, from naga's reflection.
fn shader_kind(module: &naga::Module, var: &naga::GlobalVariable) -> String {
    use naga::{AddressSpace, ImageClass, ImageDimension as D, ScalarKind, TypeInner};
    match var.space {
        AddressSpace::Uniform => return "uniform".into(),
        AddressSpace::Storage { access } => {
            let rw = access.contains(naga::StorageAccess::STORE);
            return format!("storage {}", if rw { "read-write" } else { "read" });
        }
        _ => {}
    }
    match &module.types[var.ty].inner {
        TypeInner::Image {
            dim,
            arrayed,
            class,
        } => {
            let view = match (dim, arrayed) {
                (D::D1, _) => "D1",
                (D::D2, false) => "D2",
                (D::D2, true) => "D2Array",
                (D::Cube, false) => "Cube",
                (D::Cube, true) => "CubeArray",
                (D::D3, _) => "D3",
            };
            match class {
                ImageClass::Sampled { kind, multi } => {
                    let kind = match kind {
                        ScalarKind::Sint => "sint",
                        ScalarKind::Uint => "uint",
                        _ => "float",
                    };
                    let ms = if *multi { " multisampled" } else { "" };
                    format!("texture {kind} {view}{ms}")
                }
                ImageClass::Depth { multi } => {
                    let ms = if *multi { " multisampled" } else { "" };
                    format!("texture depth {view}{ms}")
                }
                ImageClass::Storage { .. } => format!("storage texture {view}"),
                other => format!("{other:?}"),
            }
        }
        TypeInner::Sampler { comparison: true } => "comparison sampler".into(),
        TypeInner::Sampler { comparison: false } => "sampler".into(),
        other => format!("{other:?}"),
    }
}

/// Checks the entries of a bind-group layout against the resources `module` declares in
/// `group`: each entry has a resource at its binding number, of its kind; with `all`, every
/// resource of the group has an entry. Errors list what differs.
pub fn check_bindings(
    module: &naga::Module,
    group: u32,
    entries: &[wgpu::BindGroupLayoutEntry],
    all: bool,
) -> Result<(), String> {
    let shader: std::collections::BTreeMap<u32, String> = module
        .global_variables
        .iter()
        .filter_map(|(_, var)| {
            let b = var.binding.as_ref()?;
            (b.group == group).then(|| (b.binding, shader_kind(module, var)))
        })
        .collect();
    let mut wrong = Vec::new();
    for e in entries {
        let ours = layout_kind(&e.ty);
        match shader.get(&e.binding) {
            Some(theirs) if *theirs == ours => {}
            Some(theirs) => wrong.push(format!(
                "binding {}: layout {ours}, shader {theirs}",
                e.binding
            )),
            None => wrong.push(format!(
                "binding {}: layout {ours}, not in the shader",
                e.binding
            )),
        }
    }
    if all {
        for (b, kind) in &shader {
            if !entries.iter().any(|e| e.binding == *b) {
                wrong.push(format!("binding {b}: shader {kind}, not in the layout"));
            }
        }
    }
    match wrong.is_empty() {
        true => Ok(()),
        false => Err(format!("group {group}: {}", wrong.join("; "))),
    }
}
