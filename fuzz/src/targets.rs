//! One target per loader: the input becomes a file of the loader's kind in a private
//! folder, and the loader reads it as `pemlight` would. A loader may refuse an input with an
//! error (that is what it is for); a panic, a crash, a hang or an allocation beyond the
//! budget is a finding.

use glam::Mat4;
use std::path::{Path, PathBuf};

/// The targets, by name.
pub const TARGETS: &[&str] = &["hdr", "exr", "png-faces", "obj", "ply", "gltf", "scene"];

/// A target that is not a loader: it panics, hangs, allocates 1 GiB or aborts on inputs that
/// start with `panic`, `hang`, `alloc` or `abort`, so that a test can check that each kind of
/// finding is caught (`fuzz/tests/findings.rs`).
pub const SELFTEST: &str = "selftest";

/// A target with its scratch folder.
pub struct Target {
    name: &'static str,
    dir: PathBuf,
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
            std::fs::write(t.dir.join("m.obj"), crate::seeds::SCENE_MESH_OBJ)
                .map_err(|e| e.to_string())?;
        }
        Ok(t)
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Runs the loader on `input`; `Ok` whether it loaded or refused it, with what it said
    /// (`loaded`, or the error).
    pub fn run(&self, input: &[u8]) -> std::io::Result<String> {
        let identity = Mat4::IDENTITY;
        let said = match self.name {
            "hdr" | "exr" => {
                let p = self.dir.join(format!("in.{}", self.name));
                std::fs::write(&p, input)?;
                outcome(pemlight_core::env::load_equirect(&p, false))
            }
            "png-faces" => {
                let faces = self.dir.join("faces");
                std::fs::write(faces.join("px.png"), input)?;
                outcome(pemlight_core::env::load_cube_faces(&faces, false))
            }
            "obj" | "ply" => {
                let p = self.dir.join(format!("in.{}", self.name));
                std::fs::write(&p, input)?;
                outcome(pemlight_core::scene::load_mesh_file(&p, identity))
            }
            "gltf" => {
                let ext = if input.starts_with(b"glTF") {
                    "glb"
                } else {
                    "gltf"
                };
                let p = self.dir.join(format!("in.{ext}"));
                std::fs::write(&p, input)?;
                let r = outcome(pemlight_core::scene::load_mesh_file(&p, identity));
                let _ = std::fs::remove_file(&p);
                r
            }
            "scene" => {
                let p = self.dir.join("in.toml");
                std::fs::write(&p, input)?;
                outcome(pemlight_core::scene::load_scene(
                    &p,
                    &pemlight_core::scene::Overrides::default(),
                ))
            }
            SELFTEST => selftest(input),
            _ => unreachable!("checked in Target::new"),
        };
        Ok(said)
    }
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
