//! Glossiness → MIP level calibration (DESIGN.md "Conventions": λ(g) comes from the impulse
//! response of the pyramid fitted to `K_s`, never from a hand-tuned formula; paper §5 "Filter
//! Quality", Figs. 4, 5).
//!
//! For each Phong exponent `s` of a log grid, the pyramid's response to a unit impulse,
//! sampled trilinearly at a fractional level λ, is compared with the normalised lobe
//! `K_s(r, ω) = (s+1)/(2π) · max(0, r·ω)^s` (`s = 1/(1 − g)`) centred on the impulse:
//!
//! * **Grid.** All integrals are sums over the level-0 texels with their exact solid angles
//!   ([`crate::cube::texel_solid_angle`]), in `f64`.
//! * **Target.** `K_s` is averaged over each level-0 texel (4×4 sub-texels with their exact
//!   solid angles, the texels of a face four times finer), then renormalised to unit integral
//!   on the grid. Without the cell average a lobe narrower than a texel would be judged by
//!   its value at texel centres; the renormalisation factor is 1 to within 10⁻³ wherever the
//!   lobe spans a few sub-texels, and only corrects the sub-texel lobes of the mirror end.
//! * **Approximation.** `K̃_λ(ω)` is the trilinear lookup of the impulse pyramid at ω and λ:
//!   seamless bilinear within levels `⌊λ⌋` and `⌊λ⌋ + 1` (as Vulkan cube sampling, see
//!   [`super::sample_bilinear_seamless`]), blended linearly, then divided by its integral on
//!   the grid (the blend of the two levels' integrals), so that it is a unit-mass lobe.
//! * **Error.** `E(s, λ) = ∫|K_s − K̃_λ| dω ∈ [0, 2]`, the L1 distance of two unit-mass lobes;
//!   λ(s) minimises it over continuous `λ ∈ [0, L − 1]` (in each level interval a scan in
//!   steps of 1/8 level, then a golden-section search around the interval's best step).
//! * **Impulses.** The 2×2 texels at the centre of +Z (the lobe axis is +Z), and the three
//!   texels that meet at the cube corner `(1, 1, 1)/√3`; both stay aligned with the texel
//!   grid at every level. The face-centre table is the one [`Calibration::level_for_gloss`]
//!   uses; the corner one shows how much worse the cube's most distorted spot is.
//! * **The paper's variant.** λ such that the volumes of the 3-D radial plots agree,
//!   `∫K̃_λ³/3 dω = ∫K_s³/3 dω` (found by bisection from the mirror end), and `E` at that λ.

use super::{build_pyramid_per_level, level_count, FilterKind, Pyramid, Storage, Weighting};
use crate::cube::{CubeMap, Face};
use crate::Rgb;
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The largest exponent in the fitted filter's objective (`s ∈ [1, 1000]`, issue "PEM").
pub const MAX_FIT_S: f64 = 1000.0;

/// Sub-texels per level-0 texel edge for the cell average of the target lobe.
const TARGET_SUPERSAMPLING: usize = 4;

/// Steps per MIP level of the coarse scan before the golden-section refinement.
const SCAN_STEPS_PER_LEVEL: usize = 8;

/// Golden-section iterations: the bracket of at most 2/8 level shrinks by 0.618 each time,
/// to ~2·10⁻⁵ level after 20.
const GOLDEN_ITERATIONS: usize = 20;

/// Bisection iterations of the volume match (the 1/8-level bracket to ~10⁻⁹ level).
const BISECTION_ITERATIONS: usize = 30;

/// The exponent grid of the calibration: 41 points, `s = 10^(j/10)` for `j = 0..=40`, from
/// the diffuse lobe `s = 1` to `s = 10⁴`.
pub fn default_s_grid() -> Vec<f64> {
    (0..=40).map(|j| 10f64.powf(j as f64 / 10.0)).collect()
}

/// The normalised Phong lobe `K_s = (s+1)/(2π) · max(0, cos)^s` at `cos = r·ω`.
pub fn phong_lobe(s: f64, cos: f64) -> f64 {
    (s + 1.0) / (2.0 * std::f64::consts::PI) * cos.max(0.0).powf(s)
}

/// Where the calibration's unit impulse sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Impulse {
    /// The 2×2 texels at the centre of +Z, centred on the +Z axis.
    FaceCentre,
    /// The three texels meeting at the cube corner `(1, 1, 1)/√3`.
    CubeCorner,
}

impl Impulse {
    /// Both impulses.
    pub const ALL: [Impulse; 2] = [Impulse::FaceCentre, Impulse::CubeCorner];

    /// The lobe axis: +Z, or `(1, 1, 1)/√3`.
    pub fn direction(self) -> Vec3 {
        match self {
            Impulse::FaceCentre => Vec3::Z,
            Impulse::CubeCorner => Vec3::ONE.normalize(),
        }
    }

    /// A unit tangent of [`Impulse::direction`] that, with it, spans the plane of the
    /// cross-section plots: +X for the face centre (the plane y = 0, which runs between the
    /// impulse's texel rows), `(1, −1, 0)/√2` for the corner.
    pub fn tangent(self) -> Vec3 {
        match self {
            Impulse::FaceCentre => Vec3::X,
            Impulse::CubeCorner => Vec3::new(1.0, -1.0, 0.0).normalize(),
        }
    }

    /// The direction at angle `theta` (radians) from the axis in the cross-section plane.
    pub fn cross_section_direction(self, theta: f64) -> Vec3 {
        let (s, c) = theta.sin_cos();
        (self.direction().as_dvec3() * c + self.tangent().as_dvec3() * s).as_vec3()
    }

    /// The impulse texels `(face, x, y)` on faces of `face_size ≥ 2` texels.
    pub fn texels(self, face_size: usize) -> Vec<(Face, usize, usize)> {
        let h = face_size / 2;
        match self {
            Impulse::FaceCentre => vec![
                (Face::PosZ, h - 1, h - 1),
                (Face::PosZ, h, h - 1),
                (Face::PosZ, h - 1, h),
                (Face::PosZ, h, h),
            ],
            Impulse::CubeCorner => [Face::PosX, Face::PosY, Face::PosZ]
                .into_iter()
                .map(|face| {
                    // The corner texel of this face whose direction has all components > 0.
                    let last = face_size - 1;
                    let (x, y) = [(0, 0), (last, 0), (0, last), (last, last)]
                        .into_iter()
                        .find(|&(x, y)| {
                            let d = face.direction(
                                crate::cube::texel_centre(x, face_size),
                                crate::cube::texel_centre(y, face_size),
                            );
                            d.min_element() > 0.0
                        })
                        .expect("one corner texel of +X, +Y, +Z points into the (+,+,+) octant");
                    (face, x, y)
                })
                .collect(),
        }
    }

    /// The impulse as a cube map: 1 in every channel of [`Impulse::texels`], 0 elsewhere.
    pub fn cube(self, face_size: usize) -> CubeMap {
        let mut cube = CubeMap::filled(face_size, Rgb::ZERO);
        for (f, x, y) in self.texels(face_size) {
            *cube.get_mut(f, x, y) = Rgb::ONE;
        }
        cube
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// The level-0 texel grid: unit texel-centre directions and exact solid angles.
#[derive(Clone, Debug)]
struct Grid {
    dirs: Vec<Vec3>,
    omega: Vec<f64>,
}

impl Grid {
    fn new(size: usize) -> Grid {
        let cube = CubeMap::filled(size, Rgb::ZERO);
        let face_omega = crate::cube::face_solid_angles(size);
        let mut dirs = Vec::with_capacity(6 * size * size);
        let mut omega = Vec::with_capacity(6 * size * size);
        for face in Face::ALL {
            for y in 0..size {
                for x in 0..size {
                    dirs.push(cube.texel_direction(face, x, y));
                    omega.push(face_omega[y * size + x]);
                }
            }
        }
        Grid { dirs, omega }
    }
}

/// The target lobes of one impulse on the grid, per exponent.
#[derive(Clone, Debug)]
struct ImpulseTargets {
    /// `K_s` cell means renormalised to unit integral, per `s`, per texel.
    lobes: Vec<Vec<f64>>,
    /// `∫K_s dω` of the cell means before renormalisation, per `s`.
    mass: Vec<f64>,
    /// `∫K_s³/3 dω` of the renormalised cell means, per `s`.
    volume: Vec<f64>,
}

/// The filter-independent part of a calibration: the grid and the target lobes `K_s` for both
/// impulses. Build it once to calibrate many filters ([`calibrate_with`]).
#[derive(Clone, Debug)]
pub struct LobeTargets {
    face_size: usize,
    s: Vec<f64>,
    grid: Grid,
    targets: [ImpulseTargets; 2],
}

impl LobeTargets {
    /// Target lobes on faces of `face_size` texels (a power of two ≥ 2,
    /// [`super::check_face_size`]; other sizes are rounded down to one, at least 2) for the
    /// exponents `s` (each ≥ 0).
    pub fn new(face_size: usize, s: &[f64]) -> LobeTargets {
        let size = usable_face_size(face_size);
        let grid = Grid::new(size);
        let targets = Impulse::ALL.map(|imp| impulse_targets(size, imp, s, &grid.omega));
        LobeTargets {
            face_size: size,
            s: s.to_vec(),
            grid,
            targets,
        }
    }

    /// The face size used.
    pub fn face_size(&self) -> usize {
        self.face_size
    }

    /// The exponents.
    pub fn s(&self) -> &[f64] {
        &self.s
    }

    /// `∫K_s dω` on the grid before renormalisation, per exponent, for `impulse` (1 where the
    /// grid resolves the lobe).
    pub fn raw_mass(&self, impulse: Impulse) -> &[f64] {
        &self.targets[impulse.index()].mass
    }
}

/// Powers of two ≥ 2 are used as they are; anything else rounds down to one (at least 2).
fn usable_face_size(face_size: usize) -> usize {
    if face_size < 2 {
        2
    } else {
        1 << face_size.ilog2()
    }
}

fn impulse_targets(size: usize, impulse: Impulse, s: &[f64], omega: &[f64]) -> ImpulseTargets {
    let axis = impulse.direction().as_dvec3();
    let fine = size * TARGET_SUPERSAMPLING;
    let fine_omega = crate::cube::face_solid_angles(fine);
    // (level-0 texel, ln(r·ω), sub-texel solid angle) for every sub-texel in front of the lobe.
    let mut subs: Vec<(u32, f64, f64)> = Vec::new();
    for face in Face::ALL {
        for fy in 0..fine {
            for fx in 0..fine {
                let d = face
                    .direction(
                        crate::cube::texel_centre(fx, fine),
                        crate::cube::texel_centre(fy, fine),
                    )
                    .as_dvec3()
                    .normalize();
                let c = d.dot(axis);
                if c > 0.0 {
                    let texel = face.index() * size * size
                        + (fy / TARGET_SUPERSAMPLING) * size
                        + fx / TARGET_SUPERSAMPLING;
                    subs.push((texel as u32, c.ln(), fine_omega[fy * fine + fx]));
                }
            }
        }
    }
    let per_s: Vec<(Vec<f64>, f64, f64)> = s
        .par_iter()
        .map(|&s| {
            let norm = (s + 1.0) / (2.0 * std::f64::consts::PI);
            let mut energy = vec![0.0f64; omega.len()];
            for &(texel, ln_cos, w) in &subs {
                energy[texel as usize] += norm * (s * ln_cos).exp() * w;
            }
            let mass: f64 = energy.iter().sum();
            // Cell mean K = energy / ω, renormalised: K / mass.
            let lobe: Vec<f64> = energy
                .iter()
                .zip(omega)
                .map(|(e, w)| e / w / mass)
                .collect();
            let volume = lobe
                .iter()
                .zip(omega)
                .map(|(k, w)| k * k * k / 3.0 * w)
                .sum();
            (lobe, mass, volume)
        })
        .collect();
    let mut t = ImpulseTargets {
        lobes: Vec::with_capacity(s.len()),
        mass: Vec::with_capacity(s.len()),
        volume: Vec::with_capacity(s.len()),
    };
    for (lobe, mass, volume) in per_s {
        t.lobes.push(lobe);
        t.mass.push(mass);
        t.volume.push(volume);
    }
    t
}

/// The pyramid of a unit impulse and its trilinear lookup normalised to unit mass on the
/// level-0 grid (module docs, "Approximation").
#[derive(Clone, Debug)]
pub struct ImpulseResponse {
    /// The impulse pyramid (`f32` storage).
    pub pyramid: Pyramid,
    /// `∫ B_l dω` on the level-0 grid, per level, where `B_l` is the seamless bilinear
    /// lookup of level `l`.
    pub integrals: Vec<f64>,
    /// `B_l` at every level-0 texel centre, per level.
    on_grid: Vec<Vec<f64>>,
}

impl ImpulseResponse {
    /// The response of the pyramid with `taps` and `weighting` to `impulse` on faces of
    /// `face_size` texels (rounded as in [`LobeTargets::new`]).
    pub fn new(face_size: usize, impulse: Impulse, taps: &[f32; 5], weighting: Weighting) -> Self {
        let size = usable_face_size(face_size);
        Self::on_grid(&Grid::new(size), size, impulse, &[*taps], weighting)
    }

    fn on_grid(
        grid: &Grid,
        size: usize,
        impulse: Impulse,
        level_taps: &[[f32; 5]],
        weighting: Weighting,
    ) -> Self {
        let pyramid =
            build_pyramid_per_level(&impulse.cube(size), level_taps, weighting, Storage::F32);
        let on_grid: Vec<Vec<f64>> = pyramid
            .levels
            .par_iter()
            .map(|level| {
                grid.dirs
                    .iter()
                    .map(|&d| super::sample_bilinear_seamless(level, d).x as f64)
                    .collect()
            })
            .collect();
        let integrals = on_grid
            .iter()
            .map(|b| b.iter().zip(&grid.omega).map(|(v, w)| v * w).sum())
            .collect();
        ImpulseResponse {
            pyramid,
            integrals,
            on_grid,
        }
    }

    /// The highest level, `L − 1`.
    pub fn max_level(&self) -> f64 {
        (self.pyramid.levels.len() - 1) as f64
    }

    /// `(l, t, 1 / mass)` of the trilinear blend at `lambda`.
    fn blend(&self, lambda: f64) -> (usize, f64, f64) {
        let last = self.pyramid.levels.len() - 1;
        let lambda = lambda.clamp(0.0, last as f64);
        let l = (lambda.floor() as usize).min(last.saturating_sub(1));
        let t = if last == 0 { 0.0 } else { lambda - l as f64 };
        let hi = (l + 1).min(last);
        let mass = (1.0 - t) * self.integrals[l] + t * self.integrals[hi];
        (l, t, 1.0 / mass)
    }

    /// `K̃_λ(d)`: the trilinear lookup at direction `d` and level `lambda`, divided by its
    /// integral over the level-0 grid (a unit-mass lobe).
    pub fn value(&self, d: Vec3, lambda: f64) -> f64 {
        let (l, t, inv) = self.blend(lambda);
        let last = self.pyramid.levels.len() - 1;
        let b = |l: usize| super::sample_bilinear_seamless(&self.pyramid.levels[l], d).x as f64;
        let v = if t == 0.0 {
            b(l)
        } else {
            (1.0 - t) * b(l) + t * b((l + 1).min(last))
        };
        v * inv
    }

    /// Calls `f(i, K̃_λ(texel i))` for every level-0 texel.
    fn for_each_on_grid(&self, lambda: f64, mut f: impl FnMut(usize, f64)) {
        let (l, t, inv) = self.blend(lambda);
        let last = self.pyramid.levels.len() - 1;
        let lo = &self.on_grid[l];
        let hi = &self.on_grid[(l + 1).min(last)];
        let (a, b) = ((1.0 - t) * inv, t * inv);
        for i in 0..lo.len() {
            f(i, a * lo[i] + b * hi[i]);
        }
    }

    /// `E = ∫|K − K̃_λ| dω` against a target on the grid.
    fn error(&self, target: &[f64], omega: &[f64], lambda: f64) -> f64 {
        let mut e = 0.0;
        self.for_each_on_grid(lambda, |i, k| e += (target[i] - k).abs() * omega[i]);
        e
    }

    /// `∫K̃_λ³/3 dω`, the volume of the 3-D radial plot.
    fn volume(&self, omega: &[f64], lambda: f64) -> f64 {
        let mut v = 0.0;
        self.for_each_on_grid(lambda, |i, k| v += k * k * k / 3.0 * omega[i]);
        v
    }
}

/// Minimises `f` over `[0, hi]`. The lobe error is smooth within each integer level interval
/// but has kinks at the integer levels (the trilinear blend switches level pairs), so each
/// interval `[l, l + 1]` is searched on its own: a scan in steps of `1/SCAN_STEPS_PER_LEVEL`,
/// then a golden-section search between the neighbours of the interval's best scan point,
/// clipped to the interval. Returns `(argmin, min)`.
fn minimise(f: impl Fn(f64) -> f64, hi: f64) -> (f64, f64) {
    let n = (hi * SCAN_STEPS_PER_LEVEL as f64).round() as usize;
    let step = 1.0 / SCAN_STEPS_PER_LEVEL as f64;
    let xs: Vec<f64> = (0..=n).map(|j| (j as f64 * step).min(hi)).collect();
    let vs: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
    let best_scan = (0..=n)
        .min_by(|&a, &b| vs[a].total_cmp(&vs[b]))
        .unwrap_or(0);
    let (mut best_x, mut best_f) = (xs[best_scan], vs[best_scan]);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let levels = hi.ceil().max(1.0) as usize;
    for l in 0..levels {
        let (lo_x, hi_x) = (l as f64, ((l + 1) as f64).min(hi));
        let in_interval = (0..=n).filter(|&j| xs[j] >= lo_x && xs[j] <= hi_x);
        let Some(j) = in_interval.min_by(|&a, &b| vs[a].total_cmp(&vs[b])) else {
            continue;
        };
        let (mut a, mut b) = ((xs[j] - step).max(lo_x), (xs[j] + step).min(hi_x));
        let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
        let (mut fc, mut fd) = (f(c), f(d));
        for _ in 0..GOLDEN_ITERATIONS {
            if fc < fd {
                (b, d, fd) = (d, c, fc);
                c = b - g * (b - a);
                fc = f(c);
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + g * (b - a);
                fd = f(d);
            }
        }
        for (x, v) in [(c, fc), (d, fd)] {
            if v < best_f {
                (best_x, best_f) = (x, v);
            }
        }
    }
    (best_x, best_f)
}

/// The smallest λ in `[0, hi]` where the decreasing-from-the-mirror `g(λ)` reaches 0, by a scan
/// from λ = 0 and bisection; 0 when `g(0) ≤ 0`, `hi` when `g` stays positive.
fn first_root(g: impl Fn(f64) -> f64, hi: f64) -> f64 {
    if g(0.0) <= 0.0 {
        return 0.0;
    }
    let n = (hi * SCAN_STEPS_PER_LEVEL as f64).round() as usize;
    let step = 1.0 / SCAN_STEPS_PER_LEVEL as f64;
    let mut lo = 0.0;
    for j in 1..=n {
        let x = (j as f64 * step).min(hi);
        if g(x) <= 0.0 {
            let mut hi_x = x;
            for _ in 0..BISECTION_ITERATIONS {
                let mid = 0.5 * (lo + hi_x);
                if g(mid) <= 0.0 {
                    hi_x = mid;
                } else {
                    lo = mid;
                }
            }
            return 0.5 * (lo + hi_x);
        }
        lo = x;
    }
    hi
}

/// The calibration of one filter: λ(s) and the lobe errors (module docs). Serialised with
/// every PEM set; the shading pass reads [`Calibration::level_for_gloss`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Face size of level 0.
    pub face_size: usize,
    /// The filter's name ([`FilterKind::name`]), or `custom` for taps of no named filter.
    pub filter: String,
    /// The filter taps.
    pub taps: [f32; 5],
    /// Texel weighting of the pyramid.
    pub weighting: Weighting,
    /// The Phong exponents, increasing.
    pub s: Vec<f64>,
    /// λ(s) minimising `E` for the face-centre impulse.
    pub lambda: Vec<f64>,
    /// `E(s)` at `lambda`, face-centre impulse.
    pub rel_l1: Vec<f64>,
    /// λ(s) minimising `E` for the cube-corner impulse.
    pub lambda_corner: Vec<f64>,
    /// `E(s)` at `lambda_corner`.
    pub rel_l1_corner: Vec<f64>,
    /// λ(s) where the 3-D radial-plot volumes agree (the paper's matching), face centre.
    pub lambda_volume_matched: Vec<f64>,
    /// `E(s)` at `lambda_volume_matched`.
    pub rel_l1_volume_matched: Vec<f64>,
}

impl Calibration {
    /// The fractional MIP level for glossiness `g`: `s = 1/(1 − g)`, λ interpolated linearly
    /// in `ln s` between the grid's points of [`Calibration::lambda`]. `s` below the grid's
    /// first point (g < 0) clamps to it; `g ≥ 1` (a perfect mirror), `s` beyond the grid's
    /// last point (the mirror end) and a NaN `g` give level 0, the mirror.
    pub fn level_for_gloss(&self, g: f32) -> f32 {
        if g.is_nan() || g >= 1.0 || self.s.is_empty() {
            return 0.0;
        }
        let s = 1.0 / (1.0 - g as f64);
        let n = self.s.len();
        if s <= self.s[0] {
            return self.lambda[0] as f32;
        }
        if s > self.s[n - 1] {
            return 0.0;
        }
        let j = self.s.partition_point(|&x| x < s).clamp(1, n - 1);
        let (s0, s1) = (self.s[j - 1].ln(), self.s[j].ln());
        let t = if s1 > s0 {
            (s.ln() - s0) / (s1 - s0)
        } else {
            1.0
        };
        (self.lambda[j - 1] + t * (self.lambda[j] - self.lambda[j - 1])) as f32
    }

    /// The largest face-centre and corner `E(s)` over `s ≤ s_max`.
    pub fn max_error_up_to(&self, s_max: f64) -> f64 {
        self.s
            .iter()
            .zip(self.rel_l1.iter().zip(&self.rel_l1_corner))
            .filter(|(s, _)| **s <= s_max * (1.0 + 1e-9))
            .map(|(_, (a, b))| a.max(*b))
            .fold(0.0, f64::max)
    }
}

/// Calibrates the pyramid with `taps` and `weighting` on faces of `face_size` texels over the
/// default exponent grid ([`default_s_grid`]); `face_size` should be a power of two ≥ 2
/// ([`super::check_face_size`], other sizes round down to one, at least 2).
pub fn calibrate(face_size: usize, taps: &[f32; 5], weighting: Weighting) -> Calibration {
    calibrate_with(
        &LobeTargets::new(face_size, &default_s_grid()),
        taps,
        weighting,
    )
}

/// [`calibrate`] against prepared targets (shared across filters).
pub fn calibrate_with(targets: &LobeTargets, taps: &[f32; 5], weighting: Weighting) -> Calibration {
    let (fit, vol) = calibrate_parts(targets, &[*taps], weighting, true);
    let mut c = Calibration {
        face_size: targets.face_size,
        filter: FilterKind::from_taps(taps).map_or_else(|| "custom".to_string(), |f| f.name()),
        taps: *taps,
        weighting,
        s: targets.s.clone(),
        lambda: Vec::new(),
        rel_l1: Vec::new(),
        lambda_corner: Vec::new(),
        rel_l1_corner: Vec::new(),
        lambda_volume_matched: Vec::new(),
        rel_l1_volume_matched: Vec::new(),
    };
    for j in 0..targets.s.len() {
        c.lambda.push(fit[0][j].0);
        c.rel_l1.push(fit[0][j].1);
        c.lambda_corner.push(fit[1][j].0);
        c.rel_l1_corner.push(fit[1][j].1);
        c.lambda_volume_matched.push(vol[j].0);
        c.rel_l1_volume_matched.push(vol[j].1);
    }
    c
}

/// `(λ, E)` per `s`.
type LambdaError = Vec<(f64, f64)>;

/// Per impulse, per `s`: `(λ, E)` at the L1 optimum; and for the face centre, `(λ, E)` at
/// the volume match.
type CalibrationParts = ([LambdaError; 2], LambdaError);

/// Calibrates one filter against prepared targets: [`CalibrationParts`], the volume
/// match left empty unless `volume_match`.
pub(super) fn calibrate_parts(
    targets: &LobeTargets,
    level_taps: &[[f32; 5]],
    weighting: Weighting,
    volume_match: bool,
) -> CalibrationParts {
    let size = targets.face_size;
    debug_assert_eq!(level_count(size), (size.ilog2() + 1) as usize);
    let omega = &targets.grid.omega;
    let responses = Impulse::ALL
        .map(|imp| ImpulseResponse::on_grid(&targets.grid, size, imp, level_taps, weighting));
    let fit = Impulse::ALL.map(|imp| {
        let resp = &responses[imp.index()];
        let lobes = &targets.targets[imp.index()].lobes;
        lobes
            .par_iter()
            .map(|k| minimise(|lambda| resp.error(k, omega, lambda), resp.max_level()))
            .collect::<Vec<_>>()
    });
    let vol = if volume_match {
        let resp = &responses[0];
        let t = &targets.targets[0];
        t.lobes
            .par_iter()
            .zip(&t.volume)
            .map(|(k, &v)| {
                let lambda = first_root(|l| resp.volume(omega, l) - v, resp.max_level());
                (lambda, resp.error(k, omega, lambda))
            })
            .collect()
    } else {
        Vec::new()
    };
    (fit, vol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::texel_solid_angle;

    /// The target lobes integrate to one on the grid before renormalisation wherever the grid
    /// resolves them: a check of the exact solid angles and the cell averaging against the
    /// analytic `∫K_s dω = 1`.
    #[test]
    fn target_lobes_have_unit_mass() {
        // A 16² face with 4×4 supersampling has sub-texels of ~1/32 rad; lobes with s ≤ 100
        // (width ~1/√s ≥ 0.1 rad) span several, so the midpoint rule is good to ~1e-3.
        const MASS_TOL: f64 = 2e-3;
        let t = LobeTargets::new(16, &[1.0, 3.0, 10.0, 30.0, 100.0]);
        for imp in Impulse::ALL {
            for (s, m) in t.s().iter().zip(t.raw_mass(imp)) {
                assert!((m - 1.0).abs() < MASS_TOL, "{imp:?} s = {s}: mass {m}");
            }
        }
    }

    #[test]
    fn impulse_texels_surround_their_axis() {
        for size in [2usize, 8] {
            for imp in Impulse::ALL {
                let texels = imp.texels(size);
                let cube = CubeMap::filled(size, Rgb::ZERO);
                let mean: Vec3 = texels
                    .iter()
                    .map(|&(f, x, y)| cube.texel_direction(f, x, y))
                    .sum::<Vec3>()
                    .normalize();
                assert!(mean.dot(imp.direction()) > 1.0 - 1e-6, "{imp:?} {size}");
            }
        }
        assert_eq!(Impulse::CubeCorner.texels(4)[0], (Face::PosX, 0, 0));
    }

    /// The lookup at level 0 is the impulse itself (bilinear at texel centres), normalised to
    /// unit mass: four texels of equal value 1 / (their summed solid angle).
    #[test]
    fn level_zero_response_is_the_normalised_impulse() {
        let size = 8;
        let r = ImpulseResponse::new(
            size,
            Impulse::FaceCentre,
            &FilterKind::SqrtCos.taps(),
            Weighting::SolidAngle,
        );
        let texels = Impulse::FaceCentre.texels(size);
        let w: f64 = texels
            .iter()
            .map(|&(_, x, y)| texel_solid_angle(x, y, size))
            .sum();
        let cube = CubeMap::filled(size, Rgb::ZERO);
        let (f, x, y) = texels[0];
        let v = r.value(cube.texel_direction(f, x, y), 0.0);
        assert!((v - 1.0 / w).abs() < 1e-4 / w, "{v} vs {}", 1.0 / w);
        assert_eq!(r.value(cube.texel_direction(Face::NegZ, 3, 3), 0.0), 0.0);
    }

    fn small_calibration(filter: FilterKind) -> Calibration {
        calibrate(16, &filter.taps(), Weighting::SolidAngle)
    }

    #[test]
    fn lambda_falls_from_diffuse_to_mirror() {
        // λ is a fit on a discrete grid: allow it to rise by this much between neighbouring
        // exponents (a thousandth of a level; the golden-section resolution is ~2e-5).
        const MONOTONE_SLACK: f64 = 1e-3;
        for f in [FilterKind::SqrtCos, FilterKind::None, FilterKind::Fitted] {
            let c = small_calibration(f);
            let levels = level_count(16) as f64;
            assert_eq!(c.s.len(), 41);
            for w in c.lambda.windows(2).chain(c.lambda_corner.windows(2)) {
                assert!(w[1] <= w[0] + MONOTONE_SLACK, "{f}: {:?}", c.lambda);
            }
            // λ → 0: at s = 10⁴ the lobe (width ~0.01 rad) is far narrower than a 16² texel
            // (~0.12 rad), so the mirror level is the best match.
            assert_eq!(*c.lambda.last().unwrap(), 0.0, "{f}");
            // The diffuse lobe (s = 1) covers a hemisphere: it is matched near the 1×1 level.
            assert!(c.lambda[0] >= levels - 3.0, "{f}: λ(1) = {}", c.lambda[0]);
            for e in c
                .rel_l1
                .iter()
                .chain(&c.rel_l1_corner)
                .chain(&c.rel_l1_volume_matched)
            {
                assert!((0.0..=2.0).contains(e), "{f}: E = {e}");
            }
            // The L1 optimum is no worse than the volume match at the same s.
            // (up to the golden-section resolution: E changes by < 1e-4 over 2e-5 level).
            for (a, b) in c.rel_l1.iter().zip(&c.rel_l1_volume_matched) {
                assert!(a <= &(b + 1e-4), "{f}: {a} > {b}");
            }
        }
    }

    #[test]
    fn level_for_gloss_interpolates_in_log_s() {
        let c = Calibration {
            face_size: 4,
            filter: "custom".into(),
            taps: [0.2; 5],
            weighting: Weighting::Uniform,
            s: vec![1.0, 10.0, 100.0],
            lambda: vec![2.0, 1.0, 0.5],
            rel_l1: vec![0.0; 3],
            lambda_corner: vec![0.0; 3],
            rel_l1_corner: vec![0.0; 3],
            lambda_volume_matched: vec![0.0; 3],
            rel_l1_volume_matched: vec![0.0; 3],
        };
        const LEVEL_TOL: f32 = 1e-5;
        assert_eq!(c.level_for_gloss(0.0), 2.0); // s = 1
        assert_eq!(c.level_for_gloss(-3.0), 2.0); // s < 1 clamps
        assert!((c.level_for_gloss(0.9) - 1.0).abs() < LEVEL_TOL); // s = 10
                                                                   // s = √10 (g = 1 − 1/√10) is half way in ln s between 1 and 10.
        let g = 1.0 - 1.0 / 10f32.sqrt();
        assert!((c.level_for_gloss(g) - 1.5).abs() < LEVEL_TOL);
        assert_eq!(c.level_for_gloss(0.999), 0.0); // s = 1000, beyond the grid
        assert_eq!(c.level_for_gloss(1.0), 0.0);
        assert_eq!(c.level_for_gloss(f32::NAN), 0.0);
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains("\"weighting\":\"uniform\""), "{json}");
        assert_eq!(serde_json::from_str::<Calibration>(&json).unwrap(), c);
    }

    #[test]
    fn minimiser_finds_a_known_minimum() {
        let (x, v) = minimise(|x| (x - 2.345).powi(2) + 0.5, 7.0);
        assert!(
            (x - 2.345).abs() < 1e-5 && (v - 0.5).abs() < 1e-9,
            "{x} {v}"
        );
        let (x, _) = minimise(|x| x, 7.0);
        assert_eq!(x, 0.0);
        let r = first_root(|x| 3.0 - x, 7.0);
        assert!((r - 3.0).abs() < 1e-6);
        assert_eq!(first_root(|x| -x, 7.0), 0.0);
        assert_eq!(first_root(|_| 1.0, 7.0), 7.0);
    }
}
