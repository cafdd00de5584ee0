//! Partial environment maps (PEMs) on the CPU: the reference of the GPU pyramid kernel, the
//! glossiness calibration and the filter study (Knuth et al. 2014, §3.2 and §5 "Filter
//! Quality", Figs. 2, 4, 5; docs/design.md "Pipeline" step 2).
//!
//! A PEM is the environment cube with every texel outside one median-cut region set to zero
//! ([`mask_region`]), followed by a MIP pyramid ([`build_pyramid`]) whose level 0 is the mirror
//! lobe and whose 1×1 level is the diffuse lobe. Because every step is linear in the radiance,
//! the PEMs of all regions sum to the pyramid of the whole map (the paper's §3.2 argument; a
//! test here checks it).
//!
//! # The exact arithmetic (the GPU kernel reproduces it)
//!
//! * **Levels.** `levels[0]` is the (masked) cube itself, face size `S`. Level `l + 1` is
//!   `filter(shrink(level l))`, shrink first, as in the paper's Fig. 2, down to a face of one
//!   texel: [`level_count`]`(S) = log2(S) + 1` levels.
//! * **Texel weights ω.** Every texel carries a weight: `ω = 1` for [`Weighting::Uniform`] (the
//!   paper's plain MIP mean), or the exact solid angle of the texel at that level for
//!   [`Weighting::SolidAngle`] ([`solid_angle_table`], `f32` of
//!   [`crate::cube::texel_solid_angle`]). The weight of a texel is the same on all six faces.
//! * **shrink** ([`shrink`]): `out = Σ_j ω_j c_j / Σ_j ω_j` over the 2×2 block `j` =
//!   (2x, 2y), (2x+1, 2y), (2x, 2y+1), (2x+1, 2y+1), summed in that order in `f32`: the plain
//!   2×2 mean when uniform. With exact solid angles the parent's ω is exactly `Σ_j ω_j`, so the
//!   shrink conserves `Σ ω c` (energy).
//! * **filter** ([`filter`]): a seamless separable 5-tap `t_0..t_4`, the taps of the level
//!   written ([`LevelTaps::for_level`]: one set for the paper's filters, one per level for
//!   `fitted`), on each face padded by two texels on every side, the border gathered from the
//!   neighbouring faces through [`pad_table`] (`p(px, py)` below, padded coordinates
//!   `0..S+4`). Row pass over all `S + 4` padded rows `py` and the `S` output columns `x`:
//!   `w_k = t_k · ω(p(x+k, py))`, `R(x, py) = Σ_k w_k · c(p(x+k, py))`, `W(x, py) = Σ_k w_k`;
//!   column pass: `out(x, y) = (Σ_k t_k · R(x, y+k)) / (Σ_k t_k · W(x, y+k))`; every sum runs
//!   over `k = 0..5` in order in `f32`, and `c(p)`, `ω(p)` are the value and weight of the
//!   *source* texel, except at the **corner pads** (padded positions outside the face in both
//!   x and y). Only three faces meet at a cube corner, so the fourth quadrant of the 5×5
//!   footprint has no texel of its own; a corner pad reads the mean of the three texels that
//!   meet at the corner, as the seamless bilinear lookup does (see "Sampling"): the x-pad at
//!   the clamped row, the y-pad at the clamped column and the face's corner texel, with
//!   `c = Σ ω_i c_i / Σ ω_i`, `ω = Σ ω_i / 3`. With uniform weights this is the plain
//!   normalised separable filter. Because the border rows are gathered
//!   before the row pass, the column pass never reads a neighbouring face's row-filtered
//!   texels, which would be filtered along the wrong axis where that face's rows run across
//!   the edge.
//! * **Storage** ([`Storage::F16`]): every level, level 0 included, is rounded per channel to
//!   half precision (`half::f16::from_f32(v).to_f32()`, round to nearest even) once built, and
//!   the next level is built from the rounded one, as a GPU writing `rgba16float` does. Values
//!   beyond 65504 become infinite: callers that store bright maps in half precision scale them
//!   first (docs/design.md, "Numbers worth knowing").
//!
//! # Energy
//!
//! With [`Weighting::SolidAngle`] the shrink conserves power (`Σ ω c`) exactly. The filter is
//! a normalised gather: every output is a weighted mean, so constants stay constant exactly
//! (the white furnace), but power is conserved only as far as the footprint's weight
//! `W(x) = Σ t_a t_b ω` matches the texel's own `ω(x)`: a source texel `j` hands on
//! `Σ_x T_xj ω(x) / W(x)` of its power, `T_xj` the tap product of the pair (symmetric for
//! symmetric taps). That is exactly 1 where `ω` is constant — on faces of one and two
//! texels, where every texel has the same solid angle (tested) — and 1 to first order where
//! `ω` is linear across the footprint; its curvature leaves the rest. At fine levels that is
//! a fraction of a percent (`3σ²(2/S)²` near a face centre, `σ²` the taps' variance), but a
//! 5-tap footprint at the 8² … 2² levels spans 50° and more, where `ω` is far from linear:
//! near a face centre `ω` peaks, `W < ω`, and a light gains power; next to a cube corner the
//! reverse. `pemlight lobes --face 128` measures the drift of a one-texel light at the 1×1
//! level: 1.18 (box) to 1.23 (gauss) at a face centre, 0.76 (gauss) to 1.04 (box) at a cube
//! corner, and 1.28 and 0.72 with the wider coarse levels of `fitted`. This is inherent in a constant-preserving gather on the cube's non-uniform grid;
//! keeping both constants and power exactly would take a symmetric, doubly stochastic
//! normalisation of each level's tap matrix (a Sinkhorn scaling), which this pyramid does not
//! do. The plain MIP pyramid (`none`) conserves power exactly.
//!
//! (Why corner pads read the three-texel mean: docs/decisions.md, "Corner pads".)
//!
//! The GPU may contract `a + b·c` into a fused multiply-add, so parity with this reference
//! holds to a few `f32` ulps per operation, not bit for bit.
//!
//! # Sampling
//!
//! [`Pyramid::sample`] is the CPU twin of a hardware trilinear cube lookup (`textureSampleLevel`
//! with a fractional level): bilinear within each of the two nearest levels, *seamless* across
//! face edges as Vulkan cube sampling always is, then a linear blend. Where the 2×2 footprint
//! reaches past a cube corner, the missing fourth texel is the mean of the three texels that
//! meet at that corner (the rule the seamless-cube-map extensions describe).

mod calibrate;
mod energy;
mod filters;
mod fit;
mod pyramid;
mod sample;
mod sparse;

pub use calibrate::{
    calibrate, calibrate_with, default_s_grid, phong_lobe, Calibration, Impulse, ImpulseResponse,
    LobeTargets, MAX_FIT_S,
};
pub use energy::{energy_drift, energy_drift_taps, seam_statistics, EnergyDrift, SeamStatistics};
pub use filters::{
    FilterKind, FilterParseError, LevelTaps, FITTED_TAPS, IDENTITY_TAPS, MAX_LEVEL_TAPS,
};
pub use fit::{fit_level_taps, max_error, symmetric_taps, FitOptions, FitProgress, FitResult};
pub use pyramid::{
    build_pems, build_pyramid, check_region_map, filter, level_count, mask_region, pad_table,
    round_to_f16, shrink, solid_angle_table, texel_weights, Pyramid,
};
pub use sample::{sample_bilinear_seamless, seamless_bilinear_taps};
pub use sparse::{
    build_sparse, build_sparse_pems, build_sparse_pems_scaled, Page, SparseBuild, SparsePems,
};

use serde::{Deserialize, Serialize};

/// How texels are weighted in [`shrink`] and [`filter`] (command-line `--weighting`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Weighting {
    /// `ω = 1`: the paper's plain 2×2 MIP mean and a plain normalised filter. Texels near the
    /// cube corners subtend less solid angle than those at a face centre, so a light near a
    /// corner gains energy at coarse levels and one at a face centre loses it
    /// ([`energy_drift`]).
    #[serde(rename = "uniform")]
    Uniform,
    /// `ω` = the texel's exact solid angle at its level: the shrink conserves energy exactly,
    /// the filter up to its normalisation (module docs, "Energy").
    #[serde(rename = "solid-angle")]
    SolidAngle,
}

impl Weighting {
    /// The command-line spelling: `uniform` or `solid-angle`.
    pub fn name(self) -> &'static str {
        match self {
            Weighting::Uniform => "uniform",
            Weighting::SolidAngle => "solid-angle",
        }
    }
}

impl std::fmt::Display for Weighting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Weighting {
    type Err = PemError;

    /// Parses `uniform` or `solid-angle` (the value of `--weighting`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "uniform" => Ok(Weighting::Uniform),
            "solid-angle" | "solidangle" | "solid_angle" => Ok(Weighting::SolidAngle),
            _ => Err(PemError::UnknownWeighting(s.to_string())),
        }
    }
}

/// Precision of the stored levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Storage {
    /// Full `f32` levels.
    #[serde(rename = "f32")]
    F32,
    /// Every level rounded to half precision once built; the next level is built from the
    /// rounded one (what the GPU's `rgba16float` pyramid does).
    #[serde(rename = "f16")]
    F16,
}

/// Everything that determines a pyramid besides its level 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PyramidSpec {
    /// The 5-tap filters applied after the shrinks, per level ([`FilterKind::taps`],
    /// [`LevelTaps::for_level`]); each set non-negative with a positive sum.
    pub taps: LevelTaps,
    /// Texel weighting of shrink and filter.
    pub weighting: Weighting,
    /// Precision of the stored levels.
    pub storage: Storage,
}

impl PyramidSpec {
    /// A spec for `filter` with `weighting` and `f32` storage.
    pub fn new(filter: &FilterKind, weighting: Weighting) -> PyramidSpec {
        PyramidSpec {
            taps: filter.taps(),
            weighting,
            storage: Storage::F32,
        }
    }
}

/// Errors of the PEM module: each names the parameter or command-line flag at fault.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PemError {
    /// `--weighting` was neither `uniform` nor `solid-angle`.
    #[error("--weighting: unknown weighting '{0}' (expected uniform, solid-angle)")]
    UnknownWeighting(String),
    /// A cube face size that is not a power of two (`--face`).
    #[error("--face: face size {0} is not a power of two of at least {1}")]
    FaceSize(usize, usize),
    /// `region_map` does not have one entry per cube texel.
    #[error("region_map has {got} entries, but the cube has {expected} texels")]
    RegionMapLength { got: usize, expected: usize },
    /// `region_map` names a region at or beyond `n_regions`.
    #[error("region_map entry {index} is region {region}, but n_regions is {n_regions}")]
    RegionOutOfRange {
        index: usize,
        region: u32,
        n_regions: usize,
    },
    /// The filter fit (`pemlight lobes --fit`) could not run.
    #[error("--fit: {0}")]
    Fit(String),
    /// A per-level tap table ([`LevelTaps::from_coarsest`]) of a bad length.
    #[error("level taps: a table of {len} entries (expected 1 to {max})")]
    TapTable { len: usize, max: usize },
}

/// Checks that `face_size` is a power of two of at least `min` (the PEM pyramid needs a power
/// of two to reach a 1×1 level; the calibration needs `min = 2` for its 2×2 impulse).
/// The error names `--face`.
pub fn check_face_size(face_size: usize, min: usize) -> Result<(), PemError> {
    if face_size >= min && face_size.is_power_of_two() {
        Ok(())
    } else {
        Err(PemError::FaceSize(face_size, min))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighting_parses_and_round_trips() {
        for w in [Weighting::Uniform, Weighting::SolidAngle] {
            assert_eq!(w.name().parse::<Weighting>(), Ok(w));
        }
        let err = "cosine".parse::<Weighting>().unwrap_err();
        assert!(err.to_string().contains("--weighting"), "{err}");
        assert!(err.to_string().contains("'cosine'"), "{err}");
    }

    #[test]
    fn face_size_check_names_the_flag() {
        assert!(check_face_size(128, 2).is_ok());
        assert!(check_face_size(1, 1).is_ok());
        for bad in [0usize, 1, 3, 96] {
            let err = check_face_size(bad, 2).unwrap_err();
            assert!(err.to_string().starts_with("--face"), "{err}");
        }
    }
}
