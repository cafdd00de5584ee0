//! Environment maps in, cube maps out.
//!
//! Every command of pemlight lights its scene with a distant environment held as a
//! [`CubeMap`] in the conventions of `docs/design.md` (Vulkan face order and orientation, linear
//! Rec.709 radiance). This module makes that cube map from
//! - an equirectangular Radiance `.hdr` or OpenEXR `.exr` file (Mitsuba 3's lat-long
//!   convention, [`crate::cube::equirect_direction`]),
//! - a folder of six faces `px, nx, py, ny, pz, nz` with extension `.hdr`, `.exr` or `.png`,
//!   each already in the Vulkan orientation of [`crate::Face::direction`],
//! - the built-in procedural environment ([`default_environment`]), or
//! - a constant radiance (white-furnace tests),
//!
//! applying the rotation about +Y and the radiance scale that every command offers
//! (`docs/design.md`, "Conventions"). Resampling is area-correct ([`resample`]): each target texel
//! is the solid-angle-weighted mean of a stratified grid of bilinear source samples, never a
//! nearest-texel lookup, so that the map's power survives the change of layout.
//!
//! Input is validated where it is read: NaN, infinite or negative radiance is an error
//! naming the file and the first bad texel, unless [`EnvOptions::sanitize`] asks for such
//! texels to be replaced by 0 (with a `tracing` warning and the counts in the
//! [`LoadReport`]).

mod decode;
mod procedural;
pub mod resample;

pub use decode::{load_cube_faces, load_equirect, MAX_PIXELS};
pub use procedural::{
    default_environment, Background, DiscLight, DEFAULT_BACKGROUND, DEFAULT_LIGHTS,
};
pub use resample::{
    cube_to_equirect, equirect_to_cube, resample_cube, sample_cube_seamless,
    sample_equirect_bilinear,
};

use crate::scene::EnvSource;
use crate::{CubeMap, Face, Rgb};
use std::fmt;
use std::path::PathBuf;

/// Largest cube-map face size accepted for `--face`: six faces of 8192² RGB `f32` texels
/// are 4.5 GiB, beyond which an allocation failure (an abort, not an error) becomes likely.
pub const MAX_FACE_SIZE: usize = 8192;

/// Largest accepted environment rotation, degrees either way (a hundred turns): an `f32`
/// angle of that size is still exact to 0.004°, a third of a texel of the largest face; a
/// larger one is a typo, and beyond about 10⁷ degrees every rotation would round to whole
/// steps of a degree or more.
pub const MAX_ROTATE_DEG: f32 = 36_000.0;

/// Where a bad texel is: pixel `(x, y)` (row `y` from the top) of the image, and the face
/// for a folder of cube faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TexelPos {
    /// The cube face the pixel is on; `None` for an equirectangular image.
    pub face: Option<Face>,
    /// Column, from the left.
    pub x: usize,
    /// Row, from the top.
    pub y: usize,
}

impl fmt::Display for TexelPos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.face {
            Some(face) => write!(f, "face {}, pixel {},{}", face.short_name(), self.x, self.y),
            None => write!(f, "pixel {},{}", self.x, self.y),
        }
    }
}

/// Counts of invalid texels found in an input. A texel is counted once in each category
/// that one of its channels falls in: `nan` for a NaN channel, `inf` for ±∞, `negative`
/// for a finite value below 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TexelIssues {
    /// Texels with a NaN channel.
    pub nan: usize,
    /// Texels with an infinite channel.
    pub inf: usize,
    /// Texels with a finite negative channel.
    pub negative: usize,
    /// The first invalid texel in reading order (faces in layer order, rows from the top).
    pub first: Option<TexelPos>,
}

impl TexelIssues {
    /// Whether no invalid texel was found.
    pub fn is_empty(&self) -> bool {
        self.first.is_none()
    }

    /// Adds the counts of `other`, keeping the earlier first position.
    pub fn merge(&mut self, other: &TexelIssues) {
        self.nan += other.nan;
        self.inf += other.inf;
        self.negative += other.negative;
        if self.first.is_none() {
            self.first = other.first;
        }
    }
}

impl From<crate::input::InputError> for EnvError {
    /// A read failure stays [`EnvError::Io`]; a refusal is [`EnvError::Input`].
    fn from(e: crate::input::InputError) -> EnvError {
        match e {
            crate::input::InputError::Io { path, source } => EnvError::Io { path, source },
            other => EnvError::Input(other),
        }
    }
}

impl fmt::Display for TexelIssues {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} NaN, {} infinite, {} negative texel(s)",
            self.nan, self.inf, self.negative
        )?;
        if let Some(p) = self.first {
            write!(f, ", the first at {p}")?;
        }
        Ok(())
    }
}

/// Errors of environment loading. Every message names the file, folder or flag involved.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The file or folder does not exist.
    #[error("environment map {} not found", path.display())]
    NotFound { path: PathBuf },
    /// The file exists but could not be opened or read.
    #[error("cannot read environment map {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Neither `.hdr` nor `.exr` nor a folder.
    #[error(
        "environment map {}: unsupported extension {ext:?}; supported are an equirectangular \
         .hdr or .exr file, or a folder of six cube faces px, nx, py, ny, pz, nz with \
         extension .hdr, .exr or .png",
        path.display()
    )]
    UnsupportedExtension { path: PathBuf, ext: String },
    /// The decoder rejected the file (truncated, corrupt, or a layout it cannot read).
    #[error("environment map {} is truncated or corrupt: {message}", path.display())]
    Decode { path: PathBuf, message: String },
    /// The file is not a regular file, or larger than the input budget
    /// ([`crate::input::MAX_INPUT_BYTES`]); refused before reading.
    #[error("environment map: {0}")]
    Input(crate::input::InputError),
    /// The image has no pixels.
    #[error("environment map {} has zero size ({width}x{height})", path.display())]
    ZeroSize {
        path: PathBuf,
        width: usize,
        height: usize,
    },
    /// The image is larger than [`MAX_PIXELS`].
    #[error(
        "environment map {} is too large ({width}x{height}, more than {max} pixels)",
        path.display()
    )]
    TooLarge {
        path: PathBuf,
        width: usize,
        height: usize,
        max: usize,
    },
    /// NaN, infinite or negative radiance, with `sanitize` off.
    #[error(
        "environment map {} holds invalid radiance: {issues}; pass --sanitize to replace \
         such texels with 0",
        path.display()
    )]
    BadTexels { path: PathBuf, issues: TexelIssues },
    /// A folder of cube faces lacks one of the six.
    #[error(
        "cube-face folder {} has no face {face} (looked for {face}.hdr, {face}.exr and \
         {face}.png)",
        dir.display()
    )]
    MissingFace { dir: PathBuf, face: &'static str },
    /// The faces of a folder differ in size.
    #[error(
        "cube face {} is {width}x{height}, but face {first_face} is {size}x{size}: all six \
         faces must have the same size",
        path.display()
    )]
    FaceSizeMismatch {
        path: PathBuf,
        width: usize,
        height: usize,
        first_face: &'static str,
        size: usize,
    },
    /// A face is not square.
    #[error("cube face {} is {width}x{height}; faces must be square", path.display())]
    FaceNotSquare {
        path: PathBuf,
        width: usize,
        height: usize,
    },
    /// `--face` is not a power of two in `1..=MAX_FACE_SIZE`.
    #[error("--face {size}: the cube-map face size must be a power of two from 1 to {max}")]
    FaceSizeNotPowerOfTwo { size: usize, max: usize },
    /// The map carries no light.
    #[error("environment {what} is black everywhere: nothing to light with")]
    AllBlack { what: String },
    /// `--env-scale` is zero, negative or not finite.
    #[error("--env-scale {value}: the environment scale must be finite and greater than 0")]
    BadScale { value: f32 },
    /// `--env-scale` is so large that the scaled radiance overflows `f32`.
    #[error("--env-scale {value}: the scaled environment {what} overflows 32-bit floats")]
    ScaleOverflow { value: f32, what: String },
    /// `--env-rotate` is not finite or beyond ±[`MAX_ROTATE_DEG`].
    #[error(
        "--env-rotate {value}: the rotation must be a finite number of degrees within \
         ±{MAX_ROTATE_DEG}"
    )]
    BadRotation { value: f32 },
    /// A constant environment with a NaN, infinite or negative channel.
    #[error(
        "constant environment radiance ({}, {}, {}) must be finite and non-negative",
        value.x, value.y, value.z
    )]
    BadConstant { value: Rgb },
}

/// How the environment is loaded and placed; the fields mirror the flags `--face`,
/// `--env-rotate`, `--env-scale` and `--sanitize`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvOptions {
    /// Face size of the resulting cube map, a power of two (`--face`).
    pub face_size: usize,
    /// Rotation about +Y in degrees, with [`crate::cube::rotate_y`]'s meaning (`--env-rotate`).
    pub rotate_deg: f32,
    /// Radiance scale, finite and > 0 (`--env-scale`).
    pub scale: f32,
    /// Replace NaN, infinite and negative texels by 0 instead of failing (`--sanitize`).
    pub sanitize: bool,
}

impl Default for EnvOptions {
    /// 256² faces, no rotation, scale 1, no sanitising.
    fn default() -> Self {
        EnvOptions {
            face_size: 256,
            rotate_deg: 0.0,
            scale: 1.0,
            sanitize: false,
        }
    }
}

/// The layout the environment came in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceLayout {
    /// The built-in procedural environment.
    Procedural,
    /// A constant radiance.
    Constant,
    /// An equirectangular image of `width × height` pixels.
    Equirect { width: usize, height: usize },
    /// A folder of six faces of `size²` pixels.
    CubeFaces { size: usize },
}

/// What [`load_environment`] did, for the command line to report.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadReport {
    /// The source in words: the path, `default` or `constant (r, g, b)`.
    pub description: String,
    /// The layout of the source.
    pub layout: SourceLayout,
    /// Face size of the resulting cube map.
    pub face_size: usize,
    /// Texels replaced by 0 under `sanitize` (all counts 0 when none were).
    pub replaced: TexelIssues,
    /// Total power `Σ L·Ω` of the resulting cube map per channel (exact texel solid angles),
    /// after rotation and scale.
    pub power: [f64; 3],
}

/// Checks `--face`: a power of two from 1 to [`MAX_FACE_SIZE`].
pub fn check_face_size(size: usize) -> Result<(), EnvError> {
    if size.is_power_of_two() && size <= MAX_FACE_SIZE {
        Ok(())
    } else {
        Err(EnvError::FaceSizeNotPowerOfTwo {
            size,
            max: MAX_FACE_SIZE,
        })
    }
}

/// Checks `--env-scale`: finite and > 0.
pub fn check_scale(scale: f32) -> Result<(), EnvError> {
    if scale.is_finite() && scale > 0.0 {
        Ok(())
    } else {
        Err(EnvError::BadScale { value: scale })
    }
}

/// Fails with [`EnvError::AllBlack`] when no texel of `cube` has a positive channel, so
/// that a command does not go on to light a scene with nothing; `what` names the source.
pub fn check_not_black(cube: &CubeMap, what: &str) -> Result<(), EnvError> {
    if cube.data.iter().any(|c| c.max_element() > 0.0) {
        Ok(())
    } else {
        Err(EnvError::AllBlack {
            what: what.to_string(),
        })
    }
}

/// Loads the environment named by `source` and resamples it to a cube map of
/// `opts.face_size`, rotated by `opts.rotate_deg` about +Y and scaled by `opts.scale`.
///
/// - `Default`: [`default_environment`], evaluated directly in the rotated frame.
/// - `Constant(rgb)`: `rgb · scale` everywhere.
/// - `File(path)`: a folder is read as six faces ([`load_cube_faces`]) and resampled with
///   [`resample_cube`] unless its size already matches and there is no rotation; a `.hdr` or
///   `.exr` file is read as an equirectangular map ([`load_equirect`]) and resampled with
///   [`equirect_to_cube`].
///
/// Fails on a bad `--face`, `--env-scale` or `--env-rotate`, on any input error of
/// [`EnvError`], and when the source or the result is black ([`check_not_black`]; a black
/// file is refused before it is resampled).
///
/// Cost: the decode is linear in the file's pixels, which [`MAX_PIXELS`] bounds before
/// anything is allocated (and the file's bytes times its compression's largest ratio,
/// `decode`); the resampling is one pass over the source plus at most 36 (equirect) or 81
/// (faces) samples per cube texel ([`resample`], module docs), so `O(source + 6R²)`.
pub fn load_environment(
    source: &EnvSource,
    opts: &EnvOptions,
) -> Result<(CubeMap, LoadReport), EnvError> {
    check_face_size(opts.face_size)?;
    check_scale(opts.scale)?;
    if !(opts.rotate_deg.is_finite() && opts.rotate_deg.abs() <= MAX_ROTATE_DEG) {
        return Err(EnvError::BadRotation {
            value: opts.rotate_deg,
        });
    }
    let size = opts.face_size;
    let (cube, layout, replaced, description) = match source {
        EnvSource::Default => (
            procedural::default_environment_placed(size, opts.rotate_deg, opts.scale),
            SourceLayout::Procedural,
            TexelIssues::default(),
            "default".to_string(),
        ),
        EnvSource::Constant(value) => {
            if !value.is_finite() || value.min_element() < 0.0 {
                return Err(EnvError::BadConstant { value: *value });
            }
            (
                CubeMap::filled(size, *value * opts.scale),
                SourceLayout::Constant,
                TexelIssues::default(),
                format!("constant ({}, {}, {})", value.x, value.y, value.z),
            )
        }
        EnvSource::File(path) if path.is_dir() => {
            let (faces, replaced) = load_cube_faces(path, opts.sanitize)?;
            // A black source resamples to a black cube: refused before the resampling work.
            check_not_black(&faces, &path.display().to_string())?;
            let layout = SourceLayout::CubeFaces { size: faces.size };
            let cube = if faces.size == size && opts.rotate_deg == 0.0 {
                let mut cube = faces;
                cube.scale(opts.scale);
                cube
            } else {
                resample_cube(&faces, size, opts.rotate_deg, opts.scale)
            };
            (cube, layout, replaced, path.display().to_string())
        }
        EnvSource::File(path) => {
            let (img, replaced) = load_equirect(path, opts.sanitize)?;
            if !img.data.iter().any(|c| c.max_element() > 0.0) {
                return Err(EnvError::AllBlack {
                    what: path.display().to_string(),
                });
            }
            let layout = SourceLayout::Equirect {
                width: img.width,
                height: img.height,
            };
            let cube = equirect_to_cube(&img, size, opts.rotate_deg, opts.scale);
            (cube, layout, replaced, path.display().to_string())
        }
    };
    if !cube.data.iter().all(|c| c.is_finite()) {
        return Err(EnvError::ScaleOverflow {
            value: opts.scale,
            what: description,
        });
    }
    check_not_black(&cube, &description)?;
    let report = LoadReport {
        description,
        layout,
        face_size: size,
        replaced,
        power: cube.total_power(),
    };
    Ok((cube, report))
}

#[cfg(test)]
mod tests;
