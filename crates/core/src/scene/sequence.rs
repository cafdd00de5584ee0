//! Mesh sequences: one OBJ or PLY file per frame with the same topology, as cloth
//! simulators write them, named by a folder (every `.obj` or `.ply` file in it, in name
//! order, all of one format) or by a pattern with one `%d` or `%0Nd` (`frames/shirt_%04d.obj`:
//! the files that match, in frame-number order, the numbers consecutive).
//!
//! The first frame is loaded like any mesh file (validated, degenerate triangles skipped,
//! unused vertices dropped, normals repaired); it fixes the topology. Every other frame must
//! hold the same number of vertices and the same triangles as the file stores them — checked
//! for every frame when the sequence is opened, so that a bad frame is an error naming its
//! file before anything is rendered — and gives only new positions (and normals, where the
//! file has them; else angle-weighted ones on the first frame's triangles). Frames are read
//! from disk when shown, so memory does not grow with the sequence's length.
//!
//! Time: frame `k` is shown from `k / fps` to `(k + 1) / fps` seconds, looping.

use super::geometry::{angle_weighted_normals, finish_mesh_mapped, repair_normals, unit, RawMesh};
use super::load::{LoadReport, MeshFormat};
use super::{Mesh, SceneError};
use glam::{Mat3, Mat4, Vec3};
use std::path::{Path, PathBuf};

/// Most frames of one sequence (a day at 24 frames per second is 2 million; a folder beyond
/// this is not a sequence anyone renders).
pub const MAX_SEQUENCE_FRAMES: usize = 1 << 20;

/// Default frames per second of a sequence (the same as `pemlight render --fps`).
pub const DEFAULT_SEQUENCE_FPS: f32 = 24.0;

/// Most frames per second of a sequence.
pub const MAX_SEQUENCE_FPS: f32 = 1000.0;

/// A frame's world-space positions, unit normals and, where the sequence has a normal
/// texture, tangents.
pub type FrameVertices = (Vec<Vec3>, Vec<Vec3>, Option<Vec<glam::Vec4>>);

/// A sequence opened and checked: its files and the first frame's topology.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSequence {
    /// One file per frame, in order.
    pub files: Vec<PathBuf>,
    /// Frames per second.
    pub fps: f32,
    /// Placement of every frame.
    pub world_from_object: Mat4,
    /// The file's vertex index of each vertex the first frame kept.
    pub kept: Vec<u32>,
    /// The first frame's triangles after loading (indices into the kept vertices).
    pub triangles: Vec<[u32; 3]>,
    /// Vertices and triangles as every file stores them.
    raw_vertices: usize,
    raw_triangles: Vec<[i64; 3]>,
    /// The first frame's texture coordinates of its normal texture's set, when it has a
    /// normal texture: every frame's tangents are generated from them
    /// ([`FrameSequence::load_frame_with_tangents`]).
    tangent_uvs: Option<Vec<glam::Vec2>>,
}

/// Whether `path` names a sequence rather than one file: a folder, or a name with `%`.
pub fn is_sequence(path: &Path) -> bool {
    path.is_dir() || path.to_string_lossy().contains('%')
}

fn seq_err(path: &Path, message: String) -> SceneError {
    SceneError::Sequence {
        path: path.to_path_buf(),
        message,
    }
}

/// The frame files `spec` names (module docs), in order.
pub fn sequence_files(spec: &Path) -> Result<Vec<PathBuf>, SceneError> {
    let err = |m: String| seq_err(spec, m);
    let mut files: Vec<PathBuf> = if spec.is_dir() {
        let mut v = Vec::new();
        let entries = std::fs::read_dir(spec).map_err(|e| SceneError::Io {
            path: spec.to_path_buf(),
            source: e,
        })?;
        for e in entries.flatten() {
            let p = e.path();
            let ext = p
                .extension()
                .map(|x| x.to_string_lossy().to_ascii_lowercase())
                .unwrap_or_default();
            if p.is_file() && (ext == "obj" || ext == "ply") {
                v.push(p);
            }
        }
        v.sort();
        v
    } else {
        let name = spec
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let (head, width, tail) = split_pattern(&name).map_err(err)?;
        let dir = match spec.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if spec
            .parent()
            .is_some_and(|p| p.to_string_lossy().contains('%'))
        {
            return Err(err("only the file name may hold the %d".into()));
        }
        let entries = std::fs::read_dir(&dir).map_err(|e| SceneError::Io {
            path: dir.clone(),
            source: e,
        })?;
        let mut numbered = Vec::new();
        for e in entries.flatten() {
            let f = e.file_name().to_string_lossy().into_owned();
            let Some(mid) = f
                .strip_prefix(&head)
                .and_then(|r| r.strip_suffix(&tail))
                .filter(|m| !m.is_empty() && m.bytes().all(|b| b.is_ascii_digit()))
            else {
                continue;
            };
            if width > 0 && mid.len() != width {
                continue;
            }
            if let Ok(k) = mid.parse::<u64>() {
                numbered.push((k, dir.join(&f)));
            }
        }
        numbered.sort();
        if let Some(w) = numbered.windows(2).find(|w| w[1].0 != w[0].0 + 1) {
            let gap = w[0].0 + 1;
            return Err(err(format!(
                "frame {gap} is missing (the files jump from {} to {})",
                w[0].1.display(),
                w[1].1.display()
            )));
        }
        numbered.into_iter().map(|(_, p)| p).collect()
    };
    if files.is_empty() {
        return Err(err("no frame files (.obj or .ply) found".into()));
    }
    if files.len() > MAX_SEQUENCE_FRAMES {
        return Err(err(format!(
            "{} frames, more than {MAX_SEQUENCE_FRAMES}",
            files.len()
        )));
    }
    let first = MeshFormat::from_path(&files[0])?;
    if let Some(other) = files
        .iter()
        .find(|f| MeshFormat::from_path(f).ok() != Some(first))
    {
        return Err(err(format!(
            "{} is not of the first frame's format ({:?}); a sequence is all OBJ or all PLY",
            other.display(),
            first
        )));
    }
    if !matches!(first, MeshFormat::Obj | MeshFormat::Ply) {
        return Err(err("a sequence is made of .obj or .ply files".into()));
    }
    files.shrink_to_fit();
    Ok(files)
}

/// `name` split around its one `%d` / `%0Nd`: (before, zero-padded width or 0, after).
fn split_pattern(name: &str) -> Result<(String, usize, String), String> {
    let Some(at) = name.find('%') else {
        return Err("a pattern needs %d or %0Nd in its file name".into());
    };
    let rest = &name[at + 1..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let after = &rest[digits.len()..];
    let Some(tail) = after.strip_prefix('d') else {
        return Err(format!("'%' in {name:?} is not %d or %0Nd"));
    };
    if tail.contains('%') {
        return Err(format!("{name:?} holds more than one %"));
    }
    let width = if digits.is_empty() {
        0
    } else if digits.starts_with('0') {
        digits
            .parse()
            .map_err(|_| format!("bad width in {name:?}"))?
    } else {
        return Err(format!("%{digits}d pads with spaces; write %0{digits}d"));
    };
    Ok((name[..at].to_string(), width, tail.to_string()))
}

fn read_raw(path: &Path, report: &mut LoadReport) -> Result<RawMesh, SceneError> {
    match MeshFormat::from_path(path)? {
        MeshFormat::Obj => super::obj::read_obj(path, report),
        MeshFormat::Ply => super::ply::read_ply(path, report),
        f => Err(seq_err(
            path,
            format!("{f:?} files cannot be sequence frames"),
        )),
    }
}

/// Opens the sequence `spec` (module docs) placed by `world_from_object`: loads and checks
/// every frame, returns the first frame's mesh, its load report and the sequence.
pub fn load_sequence(
    spec: &Path,
    world_from_object: Mat4,
    fps: f32,
) -> Result<(Mesh, LoadReport, FrameSequence), SceneError> {
    if !(fps.is_finite() && fps > 0.0 && fps <= MAX_SEQUENCE_FPS) {
        return Err(seq_err(
            spec,
            format!("{fps} frames per second: must be in (0, {MAX_SEQUENCE_FPS}]"),
        ));
    }
    let files = sequence_files(spec)?;
    let first = &files[0];
    let mut report = LoadReport::new(first, MeshFormat::from_path(first)?);
    let raw = read_raw(first, &mut report)?;
    let raw_vertices = raw.positions.len();
    let raw_triangles = raw.triangles.clone();
    let (mut mesh, kept) = finish_mesh_mapped(raw, world_from_object, first, &mut report)?
        .ok_or_else(|| SceneError::NoTriangles {
            path: first.clone(),
            degenerate: report.degenerate_skipped,
        })?;
    mesh.name = spec.display().to_string();
    let tangent_uvs = mesh.textures.normal.as_ref().map(|t| {
        if t.texcoord == 1 {
            mesh.uvs1.clone()
        } else {
            mesh.uvs.clone()
        }
    });
    let seq = FrameSequence {
        files,
        fps,
        world_from_object,
        kept,
        triangles: mesh.indices.clone(),
        raw_vertices,
        raw_triangles,
        tangent_uvs,
    };
    for k in 1..seq.files.len() {
        seq.load_frame(k)?;
    }
    Ok((mesh, report, seq))
}

impl FrameSequence {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether it has no frame (never, once opened).
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// Seconds it takes to play once.
    pub fn duration(&self) -> f32 {
        self.files.len() as f32 / self.fps
    }

    /// The frame shown at time `t` seconds (looping).
    pub fn frame_at(&self, t: f32) -> usize {
        // A time computed as k / fps may land a rounding below frame k's start.
        let f = (t as f64 * self.fps as f64 + 1e-6).floor() as i64;
        f.rem_euclid(self.files.len() as i64) as usize
    }

    /// [`FrameSequence::load_frame`] with the frame's tangents where the first frame has a
    /// normal texture: generated the MikkTSpace way ([`super::tangents`]) on the frame's
    /// positions and normals with the first frame's texture coordinates (a sequence keeps
    /// its texture mapping), `None` without a normal texture.
    pub fn load_frame_with_tangents(&self, k: usize) -> Result<FrameVertices, SceneError> {
        let (positions, normals) = self.load_frame(k)?;
        let tangents = match &self.tangent_uvs {
            Some(uvs) => {
                let path = &self.files[k % self.files.len()];
                let g = super::tangents::generate(&positions, &normals, uvs, &self.triangles)
                    .map_err(|e| seq_err(path, format!("tangents: {e}")))?;
                Some(g.tangents)
            }
            None => None,
        };
        Ok((positions, normals, tangents))
    }

    /// Makes every frame come with tangents generated from `uvs` (the first frame's texture
    /// coordinates of a normal texture a scene file gave the sequence).
    pub fn set_tangent_uvs(&mut self, uvs: Vec<glam::Vec2>) {
        self.tangent_uvs = Some(uvs);
    }

    /// Whether every frame comes with tangents (the first has a normal texture).
    pub fn has_tangents(&self) -> bool {
        self.tangent_uvs.is_some()
    }

    /// World-space positions and unit normals of frame `k`. Errors name the file: another
    /// vertex count or other triangles than the first frame's, non-finite positions.
    pub fn load_frame(&self, k: usize) -> Result<(Vec<Vec3>, Vec<Vec3>), SceneError> {
        let path = &self.files[k % self.files.len()];
        let mut report = LoadReport::new(path, MeshFormat::from_path(path)?);
        let raw = read_raw(path, &mut report)?;
        let first = self.files[0].display();
        if raw.positions.len() != self.raw_vertices
            || raw.triangles.len() != self.raw_triangles.len()
        {
            return Err(seq_err(
                path,
                format!(
                    "{} vertices and {} triangles, but the first frame {first} has {} and {}: \
                     every frame of a sequence needs the same topology",
                    raw.positions.len(),
                    raw.triangles.len(),
                    self.raw_vertices,
                    self.raw_triangles.len()
                ),
            ));
        }
        if let Some(t) =
            (0..raw.triangles.len()).find(|&t| raw.triangles[t] != self.raw_triangles[t])
        {
            return Err(seq_err(
                path,
                format!(
                    "triangle {t} is {:?}, but {:?} in the first frame {first}: every frame of a \
                     sequence needs the same triangles",
                    raw.triangles[t], self.raw_triangles[t]
                ),
            ));
        }
        if let Some(i) = raw.positions.iter().position(|p| !p.is_finite()) {
            return Err(SceneError::NonFiniteVertices {
                path: path.clone(),
                mesh: raw.name,
                count: raw.positions.iter().filter(|p| !p.is_finite()).count(),
                first: i,
            });
        }
        let m = self.world_from_object;
        let positions: Vec<Vec3> = self
            .kept
            .iter()
            .map(|&i| m.transform_point3(raw.positions[i as usize]))
            .collect();
        let normals = match &raw.normals {
            Some(file) if file.len() == raw.positions.len() => {
                let nm = Mat3::from_mat4(m).inverse().transpose();
                let valid: Vec<Option<Vec3>> = self
                    .kept
                    .iter()
                    .map(|&i| unit(nm * unit(file[i as usize])?))
                    .collect();
                if valid.iter().all(Option::is_some) {
                    valid.into_iter().flatten().collect()
                } else {
                    repair_normals(&positions, &self.triangles, &valid)
                }
            }
            _ => angle_weighted_normals(&positions, &self.triangles),
        };
        Ok((positions, normals))
    }
}
