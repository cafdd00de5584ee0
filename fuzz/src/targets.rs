//! One target per loader: the input becomes a file of the loader's kind in a private
//! folder, and the loader reads it as `pemlight` would. A loader may refuse an input with an
//! error (that is what it is for); a panic, a crash, a hang or an allocation beyond the
//! budget is a finding. So is a load that succeeds with data the rest of pemlight must not
//! be given ([`check_meshes`], [`check_cube`]): a non-finite position, a normal that is not
//! unit length (the zero normals of an overflowing cross product or skin), an index past the
//! vertices, a cube texel that is negative or not finite. A glTF file's motion is posed at
//! rest and at three times of each animation and checked the same way; an environment is
//! resampled to a cube and cut into lights, as `pemlight lights` does.
//!
//! [`Target::past_header`] says whether an input got past its format's header (or parser),
//! the figure behind the share the fuzzer reports.

use glam::Mat4;
use pemlight_core::scene::Mesh;
use std::path::{Path, PathBuf};

/// The targets, by name.
pub const TARGETS: &[&str] = &["hdr", "exr", "png-faces", "obj", "ply", "gltf", "scene"];

/// A target that is not a loader: it panics, hangs, allocates 1 GiB or aborts on inputs that
/// start with `panic`, `hang`, `alloc` or `abort`, so that a test can check that each kind of
/// finding is caught (`fuzz/tests/findings.rs`).
pub const SELFTEST: &str = "selftest";

/// Face size the environment targets resample to: small, so that a run stays fast, and
/// enough that a source far finer than the faces (the wide-map hang) costs what it would at
/// any size.
const ENV_FACE: usize = 32;

/// Lights the environment targets cut the cube into (median cut, as `pemlight lights`).
const ENV_LIGHTS: usize = 8;

/// |‖n‖ − 1| allowed for a loaded or posed normal: normalised in f32, a unit normal is off by
/// a few ulp; the faults this catches were zero (1) or 5.8 % long.
const UNIT_TOL: f32 = 1e-3;

/// A target with its scratch folder.
pub struct Target {
    name: &'static str,
    dir: PathBuf,
}

/// Files the scene target's folder holds for scene files to name: an OBJ (`m.obj`), a
/// skinned and animated glTF (`m.gltf`), a two-frame OBJ sequence (`seq/f0.obj`,
/// `seq/f1.obj`) and a small environment map (`env.hdr`).
fn scene_folder(dir: &Path) -> std::io::Result<()> {
    std::fs::write(dir.join("m.obj"), crate::seeds::SCENE_MESH_OBJ)?;
    std::fs::write(dir.join("m.gltf"), crate::seeds::skinned_gltf())?;
    let seq = dir.join("seq");
    std::fs::create_dir_all(&seq)?;
    std::fs::write(seq.join("f0.obj"), crate::seeds::SCENE_MESH_OBJ)?;
    std::fs::write(
        seq.join("f1.obj"),
        crate::seeds::SCENE_MESH_OBJ.replace("v 0 0 1", "v 0 0 2"),
    )?;
    std::fs::write(dir.join("env.hdr"), crate::seeds::small_hdr())
}

impl Target {
    /// The target `name` with a fresh scratch folder under `scratch`.
    pub fn new(name: &str, scratch: &Path) -> Result<Target, String> {
        let name = *TARGETS
            .iter()
            .chain(&[SELFTEST])
            .find(|t| **t == name)
            .ok_or_else(|| format!("unknown target {name}; expected one of {TARGETS:?}"))?;
        let dir = scratch.join(format!("pemlight-fuzz-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let t = Target { name, dir };
        if name == "png-faces" {
            // Six names for one file: writing px.png in place rewrites them all.
            let faces = t.dir.join("faces");
            std::fs::create_dir_all(&faces).map_err(|e| e.to_string())?;
            let px = faces.join("px.png");
            std::fs::write(&px, b"").map_err(|e| e.to_string())?;
            for f in ["nx", "py", "ny", "pz", "nz"] {
                let p = faces.join(format!("{f}.png"));
                if !p.exists() {
                    std::fs::hard_link(&px, &p).map_err(|e| e.to_string())?;
                }
            }
        }
        if name == "scene" {
            scene_folder(&t.dir).map_err(|e| e.to_string())?;
        }
        if name == "obj" {
            // The texture the MTL seeds and mutants name (`map_Kd tex.png`): the material
            // library's texture paths are read, so that they are fuzzed too.
            let png = pemlight_core::scene::test_assets::png_rgba(2, 2, &[[200, 40, 40, 255]; 4])
                .map_err(|e| e.to_string())?;
            std::fs::write(t.dir.join("tex.png"), png).map_err(|e| e.to_string())?;
        }
        Ok(t)
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Whether `input` gets past its format's header: the part every loader reads before
    /// the body (a glTF's JSON document, an EXR's headers and offset tables, an HDR's header
    /// and resolution line, a PNG's IHDR, a PLY's header, an OBJ's statements and its MTL
    /// library, a scene's TOML and schema). Checked with the parsers the loaders use,
    /// independently of them.
    fn past_header_unguarded(&self, input: &[u8]) -> bool {
        match self.name {
            "hdr" => image::codecs::hdr::HdrDecoder::new(input).is_ok(),
            "exr" => exr::meta::MetaData::read_from_buffered(input, false).is_ok(),
            "png-faces" => image::ImageReader::with_format(
                std::io::Cursor::new(input),
                image::ImageFormat::Png,
            )
            .into_dimensions()
            .is_ok(),
            "obj" => {
                // OBJ has no header: past it means tobj parses the statements (and the MTL
                // library); a panic of tobj here counts as not past (the loader checks
                // indices before it calls tobj).
                let (obj, mtl) = crate::structured::obj::split(input);
                let options = tobj::LoadOptions::default();
                tobj::load_obj_buf(&mut &obj[..], &options, |_| {
                    Err(tobj::LoadError::OpenFileFailed)
                })
                .is_ok()
                    && mtl.is_none_or(|m| tobj::load_mtl_buf(&mut &m[..]).is_ok())
            }
            "ply" => {
                let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
                parser
                    .read_header(&mut ply_rs_bw::parser::Reader::new(input))
                    .is_ok()
            }
            "gltf" => gltf::Gltf::from_slice_without_validation(input).is_ok(),
            "scene" => std::str::from_utf8(input).is_ok_and(|t| {
                pemlight_core::scene::file::parse_scene_toml(t, Path::new("in.toml")).is_ok()
            }),
            _ => true,
        }
    }

    /// [`Target::past_header_unguarded`] with a panic of a parser counted as not past the
    /// header (the parsers are called here without the checks the loaders make first; a
    /// panic of the loader itself is the finding, not this).
    pub fn past_header(&self, input: &[u8]) -> bool {
        crate::QUIET.store(true, std::sync::atomic::Ordering::Relaxed);
        let past = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.past_header_unguarded(input)
        }))
        .unwrap_or(false);
        crate::QUIET.store(false, std::sync::atomic::Ordering::Relaxed);
        past
    }

    /// Runs the loader on `input`; `Ok` whether it loaded or refused it, with what it said
    /// (`loaded`, or the error). A load that gives data breaking the module's rules panics
    /// (a finding).
    pub fn run(&self, input: &[u8]) -> std::io::Result<String> {
        let identity = Mat4::IDENTITY;
        let said = match self.name {
            "hdr" | "exr" => {
                let p = self.dir.join(format!("in.{}", self.name));
                std::fs::write(&p, input)?;
                outcome(load_env(&p))
            }
            "png-faces" => {
                let faces = self.dir.join("faces");
                std::fs::write(faces.join("px.png"), input)?;
                outcome(load_env(&faces))
            }
            "obj" | "ply" => {
                let p = self.dir.join(format!("in.{}", self.name));
                if self.name == "obj" {
                    let (obj, mtl) = crate::structured::obj::split(input);
                    std::fs::write(&p, obj)?;
                    std::fs::write(self.dir.join("in.mtl"), mtl.unwrap_or_default())?;
                } else {
                    std::fs::write(&p, input)?;
                }
                outcome(
                    pemlight_core::scene::load_mesh_file(&p, identity)
                        .map(|(meshes, _)| check_meshes(&meshes, &p)),
                )
            }
            "gltf" => {
                let ext = if input.starts_with(b"glTF") {
                    "glb"
                } else {
                    "gltf"
                };
                let p = self.dir.join(format!("in.{ext}"));
                std::fs::write(&p, input)?;
                let r = outcome(load_gltf_motion(&p));
                let _ = std::fs::remove_file(&p);
                r
            }
            "scene" => {
                let p = self.dir.join("in.toml");
                std::fs::write(&p, input)?;
                outcome(load_scene(&p))
            }
            SELFTEST => selftest(input),
            _ => unreachable!("checked in Target::new"),
        };
        Ok(said)
    }
}

/// Panics (a finding) unless every mesh holds what pemlight may draw: the renderers' rules
/// (`Mesh::validate`) and unit normals.
pub fn check_meshes(meshes: &[Mesh], path: &Path) {
    for m in meshes {
        if let Err(e) = m.validate() {
            panic!("{}: loaded an invalid mesh {}: {e}", path.display(), m.name);
        }
        check_vertices(&m.positions, &m.normals, &m.name);
    }
}

/// Panics unless positions are finite and normals unit (within [`UNIT_TOL`]).
fn check_vertices(positions: &[glam::Vec3], normals: &[glam::Vec3], what: &str) {
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        panic!("{what}: position {i} is {}", positions[i]);
    }
    if let Some(i) = normals.iter().position(|n| {
        let off = (n.length() - 1.0).abs();
        off.is_nan() || off > UNIT_TOL
    }) {
        panic!(
            "{what}: normal {i} is {} (length {})",
            normals[i],
            normals[i].length()
        );
    }
}

/// A glTF file's meshes, checked; then its motion posed at rest and at the start, a third
/// and the end of each of its first four animations, each pose the loader does not refuse
/// checked the same way.
fn load_gltf_motion(p: &Path) -> Result<(), pemlight_core::scene::SceneError> {
    let (meshes, _, motion) = pemlight_core::scene::load::load_mesh_motion(p, Mat4::IDENTITY)?;
    check_meshes(&meshes, p);
    let Some(file_motion) = motion else {
        return Ok(());
    };
    let mut m = pemlight_core::scene::Motion::default();
    m.add_file(p, file_motion, 0);
    let durations: Vec<f32> = m.animations.iter().take(4).map(|a| a.duration).collect();
    let mut poses: Vec<(Option<usize>, f32)> = vec![(None, 0.0)];
    for (a, d) in durations.iter().enumerate() {
        let d = if d.is_finite() { *d } else { 0.0 };
        poses.extend([(Some(a), 0.0), (Some(a), d / 3.0), (Some(a), d)]);
    }
    for (a, t) in poses {
        // A pose may be refused (a typed error); one that is not must be drawable.
        if let Ok(posed) = m.posed_vertices(a, t) {
            for (mesh, positions, normals) in posed {
                check_vertices(
                    &positions,
                    &normals,
                    &format!("mesh {mesh} posed at {a:?}, {t} s"),
                );
            }
        }
    }
    Ok(())
}

/// An environment file or face folder as `pemlight lights` reads it: resampled to a cube of
/// [`ENV_FACE`] and cut into [`ENV_LIGHTS`] lights.
fn load_env(p: &Path) -> Result<(), String> {
    use pemlight_core::env::{load_environment, EnvOptions};
    let opts = EnvOptions {
        face_size: ENV_FACE,
        ..EnvOptions::default()
    };
    let (cube, _) = load_environment(
        &pemlight_core::scene::EnvSource::File(p.to_path_buf()),
        &opts,
    )
    .map_err(|e| e.to_string())?;
    check_cube(&cube);
    pemlight_core::median_cut::median_cut(
        &cube,
        ENV_LIGHTS,
        pemlight_core::median_cut::SplitMode::Global,
    )
    .map(|_| ())
    .map_err(|e| e.to_string())
}

/// Panics unless every texel is finite and non-negative.
pub fn check_cube(cube: &pemlight_core::CubeMap) {
    if let Some(i) = cube
        .data
        .iter()
        .position(|c| !(c.is_finite() && c.min_element() >= 0.0))
    {
        panic!("the loaded cube's texel {i} is {}", cube.data[i]);
    }
}

/// A scene file, its meshes checked and its motion posed at two times.
fn load_scene(p: &Path) -> Result<(), pemlight_core::scene::SceneError> {
    let (scene, _) =
        pemlight_core::scene::load_scene(p, &pemlight_core::scene::Overrides::default())?;
    check_meshes(&scene.meshes, p);
    for t in [0.0, 0.7] {
        if let Ok(posed) = scene.posed_vertices(scene.motion.selected, t) {
            for (mesh, positions, normals) in posed {
                check_vertices(&positions, &normals, &format!("scene mesh {mesh} at {t} s"));
            }
        }
    }
    Ok(())
}

/// The [`SELFTEST`] target.
fn selftest(input: &[u8]) -> String {
    if input.starts_with(b"panic") {
        panic!("selftest panic");
    } else if input.starts_with(b"hang") {
        loop {
            std::hint::spin_loop();
        }
    } else if input.starts_with(b"alloc") {
        let v = vec![1u8; 1 << 30];
        format!("allocated {}", std::hint::black_box(v).len())
    } else if input.starts_with(b"abort") {
        std::process::abort();
    } else {
        "loaded".into()
    }
}

/// `loaded`, or the loader's error.
fn outcome<T, E: std::fmt::Display>(r: Result<T, E>) -> String {
    match r {
        Ok(_) => "loaded".into(),
        Err(e) => format!("refused: {e}"),
    }
}

impl Drop for Target {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every seed gets past its header and loads (so that the shares the fuzzer reports start
    /// from inputs that do); bytes that are no file of the kind do not get past it.
    #[test]
    fn seeds_are_past_the_header_and_noise_is_not() {
        let scratch = tempfile::tempdir().unwrap();
        for name in TARGETS {
            let t = Target::new(name, scratch.path()).unwrap();
            let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("corpus")
                .join(name);
            for f in std::fs::read_dir(&dir).unwrap() {
                let f = f.unwrap().path();
                let input = std::fs::read(&f).unwrap();
                assert!(t.past_header(&input), "{}", f.display());
                let said = t.run(&input).unwrap();
                // The example scene names files of the documentation, not of the folder.
                if !f.ends_with("example.toml") {
                    assert_eq!(said, "loaded", "{}", f.display());
                }
            }
            if *name != "obj" {
                assert!(!t.past_header(b"\x00\x01garbage"), "{name}");
            }
        }
    }
}
