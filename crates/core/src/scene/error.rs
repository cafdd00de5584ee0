//! The one error type of mesh and scene loading. Every variant names the file (mesh, texture
//! or scene file) or the flag / scene-file key it is about, so that a message is actionable on
//! its own.

use std::path::PathBuf;

/// Errors of mesh loading ([`super::load::load_mesh_file`]) and scene building
/// ([`super::file::load_scene`], [`super::file::build_scene`]).
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file (or a file it refers to) is not a regular file, or larger than the input
    /// budget ([`crate::input::MAX_INPUT_BYTES`]); refused before reading.
    #[error(transparent)]
    Input(crate::input::InputError),
    /// A file refers to another outside its own folder (a glTF buffer or image URI with
    /// `..`, an absolute path or `file:` URI); `reference` names what it refers to.
    #[error("{path}: {what} refused: {source}")]
    Confined {
        path: PathBuf,
        what: String,
        #[source]
        source: crate::input::ConfineError,
    },
    /// The mesh file's extension is not one we read.
    #[error("{path}: unknown mesh format '{extension}' (supported: .obj, .ply, .gltf, .glb)")]
    UnknownFormat { path: PathBuf, extension: String },
    /// The OBJ parser (`tobj`) refused the file.
    #[error("{path}: invalid OBJ: {message}")]
    Obj { path: PathBuf, message: String },
    /// The PLY parser (`ply-rs-bw`) refused the file, or it lacks what a mesh needs.
    #[error("{path}: invalid PLY: {message}")]
    Ply { path: PathBuf, message: String },
    /// The glTF parser refused the file, a buffer could not be read, or a required
    /// extension is not supported.
    #[error("{path}: invalid glTF: {message}")]
    Gltf { path: PathBuf, message: String },

    /// A mesh sequence (a folder or a `%d` pattern of frame files) that cannot be played.
    #[error("{path}: mesh sequence: {message}")]
    Sequence { path: PathBuf, message: String },
    /// Vertex positions that are NaN or infinite.
    #[error(
        "{path}: mesh '{mesh}' has {count} non-finite (NaN or infinite) vertex position(s), \
         the first at vertex {first}"
    )]
    NonFiniteVertices {
        path: PathBuf,
        mesh: String,
        count: usize,
        first: usize,
    },
    /// Texture coordinates that are NaN or infinite.
    #[error(
        "{path}: mesh '{mesh}' has {count} non-finite texture coordinate(s), the first at \
         vertex {first}"
    )]
    NonFiniteUvs {
        path: PathBuf,
        mesh: String,
        count: usize,
        first: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "{path}: mesh '{mesh}' triangle {triangle} refers to vertex {index}, but there are only \
         {vertex_count} vertices"
    )]
    IndexOutOfRange {
        path: PathBuf,
        mesh: String,
        triangle: usize,
        index: i64,
        vertex_count: usize,
    },
    /// Nothing to draw: the file has no triangles, or all of them are degenerate.
    #[error("{path}: no triangles to draw ({degenerate} degenerate triangle(s) were skipped)")]
    NoTriangles { path: PathBuf, degenerate: usize },
    /// A texture the mesh file refers to does not exist.
    #[error("{path}: texture file {texture} does not exist")]
    MissingTexture { path: PathBuf, texture: PathBuf },
    /// A material that cannot be drawn as the file gives it: a factor out of range or not
    /// finite, an extension of the wrong JSON type, a texture reading texture coordinates the
    /// mesh lacks, a normal texture without the coordinates to build tangents from.
    #[error("{path}: mesh '{mesh}', material '{material}': {message}")]
    Material {
        path: PathBuf,
        mesh: String,
        material: String,
        message: String,
    },
    /// A texture could not be decoded.
    #[error("{path}: cannot decode texture {texture}: {message}")]
    Texture {
        path: PathBuf,
        texture: String,
        message: String,
    },
    /// A scene file that is not valid TOML or does not match the schema (unknown key, wrong
    /// type); `line` and `column` are 1-based.
    #[error("{path}:{line}:{column}: {message}")]
    SceneFile {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// A value out of its range or inconsistent with another; `what` names the flag
    /// (`--fov`) or the scene-file key and file (`camera.fov_y_deg in scene.toml`).
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
}

impl From<crate::input::InputError> for SceneError {
    /// A read failure stays [`SceneError::Io`]; a refusal is [`SceneError::Input`].
    fn from(e: crate::input::InputError) -> SceneError {
        match e {
            crate::input::InputError::Io { path, source } => SceneError::Io { path, source },
            other => SceneError::Input(other),
        }
    }
}
