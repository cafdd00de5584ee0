//! Glossiness → MIP level calibration (docs/design.md "Conventions": λ(g) comes from the impulse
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
//!   λ(s) minimises it over continuous `λ ∈ [0, L − 1]`, exactly: within a level interval
//!   `[l, l + 1]` the normalised blend is `K̃ = (1 − u)·B_l/I_l + u·B_{l+1}/I_{l+1}` with
//!   `u = t·I_{l+1} / ((1 − t)·I_l + t·I_{l+1})` increasing in `t = λ − l` (`I` the levels'
//!   integrals), so `E` is a sum of `|affine(u)|` terms, convex and piecewise linear in `u`,
//!   and its minimum is a weighted median of the terms' zeros ([`interval_minimum`]); the
//!   best of the `L − 1` intervals wins.
//! * **Impulses.** The 2×2 texels at the centre of +Z (the lobe axis is +Z), and the three
//!   texels that meet at the cube corner `(1, 1, 1)/√3`; both stay aligned with the texel
//!   grid at every level. The face-centre table is the one [`Calibration::level_for_gloss`]
//!   uses; the corner one shows how much worse the cube's most distorted spot is.
//! * **The paper's variant.** λ such that the volumes of the 3-D radial plots agree,
//!   `∫K̃_λ³/3 dω = ∫K_s³/3 dω` (found by bisection from the mirror end), and `E` at that λ.

use super::{
    build_pyramid, level_count, FilterKind, LevelTaps, Pyramid, PyramidSpec, Storage, Weighting,
};
use crate::cube::{CubeMap, Face};
use crate::Rgb;
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The largest exponent in the fitted filter's objective (`s ∈ [1, 1000]`: g from 0 to 0.999).
pub const MAX_FIT_S: f64 = 1000.0;

/// Sub-texels per level-0 texel edge for the cell average of the target lobe.
const TARGET_SUPERSAMPLING: usize = 4;

/// Steps per MIP level of the scan that brackets the volume match before the bisection.
const SCAN_STEPS_PER_LEVEL: usize = 8;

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
    pub fn new(face_size: usize, impulse: Impulse, taps: &LevelTaps, weighting: Weighting) -> Self {
        let size = usable_face_size(face_size);
        Self::on_grid(&Grid::new(size), size, impulse, taps, weighting)
    }

    fn on_grid(
        grid: &Grid,
        size: usize,
        impulse: Impulse,
        taps: &LevelTaps,
        weighting: Weighting,
    ) -> Self {
        let spec = PyramidSpec {
            taps: *taps,
            weighting,
            storage: Storage::F32,
        };
        let pyramid = build_pyramid(&impulse.cube(size), &spec);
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

/// One level interval `[l, l + 1]` of an impulse response on the grid, reduced to the texels
/// where level `l` or `l + 1` is non-zero (elsewhere `K̃ = 0` and `|K − K̃| = K`).
struct Interval {
    /// The lower level `l`.
    level: usize,
    /// `I_l` and `I_{l+1}`, the levels' integrals.
    integrals: (f64, f64),
    /// Grid texel of each entry.
    index: Vec<u32>,
    /// `B_l / I_l` at the entry (the normalised lookup at `u = 0`).
    p: Vec<f64>,
    /// `B_{l+1} / I_{l+1} − B_l / I_l`, the change of the normalised lookup from `u = 0` to 1.
    dq: Vec<f64>,
    /// The texel's solid angle.
    omega: Vec<f64>,
}

impl Interval {
    /// Interval `[level, level + 1]` of `resp`.
    fn new(resp: &ImpulseResponse, omega: &[f64], level: usize) -> Interval {
        let (lo, hi) = (&resp.on_grid[level], &resp.on_grid[level + 1]);
        let integrals = (resp.integrals[level], resp.integrals[level + 1]);
        let mut iv = Interval {
            level,
            integrals,
            index: Vec::new(),
            p: Vec::new(),
            dq: Vec::new(),
            omega: Vec::new(),
        };
        for (i, (&a, &b)) in lo.iter().zip(hi).enumerate() {
            if a != 0.0 || b != 0.0 {
                let p = a / integrals.0;
                iv.index.push(i as u32);
                iv.p.push(p);
                iv.dq.push(b / integrals.1 - p);
                iv.omega.push(omega[i]);
            }
        }
        iv
    }

    /// The fractional level of blend parameter `u` ([module docs](self), "Error").
    fn lambda(&self, u: f64) -> f64 {
        let (il, ih) = self.integrals;
        let t = if u <= 0.0 {
            0.0
        } else if u >= 1.0 {
            1.0
        } else {
            u * il / ((1.0 - u) * ih + u * il)
        };
        self.level as f64 + t
    }
}

/// The minimum over `u ∈ [0, 1]` of `E(u) = Σ_j |K_j − p_j − u·dq_j| ω_j + (m − Σ_j K_j ω_j)`
/// on `iv` against the target `k` of total mass `m` (`Σ_i K_i ω_i` over the grid): `(u, E)`,
/// `E` clamped at 0 against rounding.
///
/// `E` is convex and piecewise linear: the terms with `dq_j ≠ 0` are
/// `ω_j |dq_j| · |u − b_j|` with `b_j = (K_j − p_j) / dq_j`, the others are constant, so the
/// minimiser is the weighted median of the `b_j` with weights `ω_j |dq_j|`, clipped to
/// `[0, 1]` (at 0 when the zeros at or below 0 carry half the weight, at 1 likewise). The
/// median is found by weighted quickselect, in expected linear time; `scratch` is reused.
fn interval_minimum(
    iv: &Interval,
    k: &[f64],
    k_mass: f64,
    scratch: &mut Vec<(f64, f64)>,
) -> (f64, f64) {
    scratch.clear();
    let (mut below, mut above) = (0.0f64, 0.0f64);
    for j in 0..iv.index.len() {
        let d = iv.dq[j];
        if d == 0.0 {
            continue;
        }
        let b = (k[iv.index[j] as usize] - iv.p[j]) / d;
        let w = iv.omega[j] * d.abs();
        if b <= 0.0 {
            below += w;
        } else if b >= 1.0 {
            above += w;
        } else {
            scratch.push((b, w));
        }
    }
    let inside: f64 = scratch.iter().map(|e| e.1).sum();
    let half = 0.5 * (below + inside + above);
    let u = if below >= half {
        0.0
    } else if above >= half || scratch.is_empty() {
        1.0
    } else {
        weighted_quantile(scratch, half - below)
    };
    let mut e = k_mass;
    for j in 0..iv.index.len() {
        let kj = k[iv.index[j] as usize];
        e += ((kj - iv.p[j] - u * iv.dq[j]).abs() - kj) * iv.omega[j];
    }
    // An L1 distance: only rounding (of a sum that cancels when K̃ = K) takes it below 0.
    (u, e.max(0.0))
}

/// The smallest `b` among `items = (b, w)` (weights ≥ 0) whose cumulative weight, in order of
/// `b`, reaches `need`: the weighted quantile, by quickselect. The largest `b` when rounding
/// leaves the total short of `need`, NaN for no items. `items` is reordered.
fn weighted_quantile(items: &mut [(f64, f64)], mut need: f64) -> f64 {
    /// Below this many items, sort and scan.
    const SMALL: usize = 32;
    let by_b = |a: &(f64, f64), b: &(f64, f64)| a.0.total_cmp(&b.0);
    let (mut lo, mut hi) = (0usize, items.len());
    while hi - lo > SMALL {
        let mid = lo + (hi - lo) / 2;
        items[lo..hi].select_nth_unstable_by(mid - lo, by_b);
        let left: f64 = items[lo..mid].iter().map(|e| e.1).sum();
        if left >= need {
            hi = mid;
        } else if left + items[mid].1 >= need {
            return items[mid].0;
        } else {
            need -= left + items[mid].1;
            lo = mid + 1;
        }
    }
    let rest = &mut items[lo..hi];
    rest.sort_unstable_by(by_b);
    for &(b, w) in rest.iter() {
        need -= w;
        if need <= 0.0 {
            return b;
        }
    }
    rest.last().map_or(f64::NAN, |e| e.0)
}

/// `(λ, E)` at the L1 optimum of one target lobe `k` over every level interval of `intervals`
/// (the lowest λ of equal minima); `(0, E(0))` for a one-level pyramid.
fn best_lambda(
    resp: &ImpulseResponse,
    intervals: &[Interval],
    k: &[f64],
    omega: &[f64],
) -> (f64, f64) {
    let k_mass: f64 = k.iter().zip(omega).map(|(a, w)| a * w).sum();
    if intervals.is_empty() {
        return (0.0, resp.error(k, omega, 0.0));
    }
    let mut scratch = Vec::new();
    let mut best = (0.0, f64::INFINITY);
    for iv in intervals {
        let (u, e) = interval_minimum(iv, k, k_mass, &mut scratch);
        if e < best.1 {
            best = (iv.lambda(u), e);
        }
    }
    best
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
    /// The filter taps, per level ([`LevelTaps`]).
    pub taps: LevelTaps,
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
        if g.is_nan() || g >= 1.0 {
            return 0.0;
        }
        self.level_for_exponent(1.0 / (1.0 - g as f64))
    }

    /// The fractional MIP level of the Phong exponent `s` ([`Calibration::level_for_gloss`]
    /// with `s = 1/(1 − g)`): the glTF model's lobes are placed on the pyramid through their
    /// equivalent exponent (`pemlight_core::model::ggx::equivalent_phong_exponent`).
    pub fn level_for_exponent(&self, s: f64) -> f32 {
        if s.is_nan() || self.s.is_empty() {
            return 0.0;
        }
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
pub fn calibrate(face_size: usize, taps: &LevelTaps, weighting: Weighting) -> Calibration {
    calibrate_with(
        &LobeTargets::new(face_size, &default_s_grid()),
        taps,
        weighting,
    )
}

/// [`calibrate`] against prepared targets (shared across filters).
pub fn calibrate_with(
    targets: &LobeTargets,
    taps: &LevelTaps,
    weighting: Weighting,
) -> Calibration {
    let (fit, vol) = calibrate_parts(targets, taps, weighting, true);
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
    taps: &LevelTaps,
    weighting: Weighting,
    volume_match: bool,
) -> CalibrationParts {
    let size = targets.face_size;
    debug_assert_eq!(level_count(size), (size.ilog2() + 1) as usize);
    let omega = &targets.grid.omega;
    let responses =
        Impulse::ALL.map(|imp| ImpulseResponse::on_grid(&targets.grid, size, imp, taps, weighting));
    let fit = Impulse::ALL.map(|imp| {
        let resp = &responses[imp.index()];
        let intervals: Vec<Interval> = (0..resp.pyramid.levels.len().saturating_sub(1))
            .into_par_iter()
            .map(|l| Interval::new(resp, omega, l))
            .collect();
        let lobes = &targets.targets[imp.index()].lobes;
        lobes
            .par_iter()
            .map(|k| best_lambda(resp, &intervals, k, omega))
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
        // exponents (a thousandth of a level; near-equal minima in two level intervals can
        // trade places by rounding).
        const MONOTONE_SLACK: f64 = 1e-3;
        for f in [FilterKind::SqrtCos, FilterKind::None, FilterKind::Fitted] {
            let c = small_calibration(f);
            let levels = level_count(16) as f64;
            assert_eq!(c.s.len(), 41);
            for w in c.lambda.windows(2).chain(c.lambda_corner.windows(2)) {
                assert!(w[1] <= w[0] + MONOTONE_SLACK, "{f}: {:?}", c.lambda);
            }
            // λ → 0: at s = 10⁴ the lobe (width ~0.01 rad) is far narrower than a 16² texel
            // (~0.12 rad), so the mirror level is the best match. The minimiser may land on a
            // zero of a term a rounding error away from λ = 0 (targets of ~1e-280 far out
            // in the lobe's tail), hence a bound instead of equality.
            const MIRROR_EPS: f64 = 1e-9; // levels
            assert!(
                *c.lambda.last().unwrap() < MIRROR_EPS,
                "{f}: {:?}",
                c.lambda
            );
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
            // The L1 optimum is no worse than the volume match at the same s: the minimiser is
            // exact, so only the f64 rounding of two sums over the grid in different orders
            // (≲ 1e-13 for E ≤ 2) separates them.
            const ROUNDING_SLACK: f64 = 1e-10;
            for (a, b) in c.rel_l1.iter().zip(&c.rel_l1_volume_matched) {
                assert!(a <= &(b + ROUNDING_SLACK), "{f}: {a} > {b}");
            }
        }
    }

    #[test]
    fn level_for_gloss_interpolates_in_log_s() {
        let c = Calibration {
            face_size: 4,
            filter: "custom".into(),
            taps: LevelTaps::uniform([0.2; 5]),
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

    /// Deterministic pseudo-random numbers in [0, 1) (an integer hash).
    fn hash01(i: u64) -> f64 {
        let mut h = i.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5bd1_e995;
        h ^= h >> 29;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 32;
        (h >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The weighted quantile against the definition: sort, accumulate, take the first item
    /// whose cumulative weight reaches `need`. Sizes on both sides of the quickselect cut-off.
    #[test]
    fn weighted_quantile_matches_a_sorted_scan() {
        for n in [1usize, 5, 32, 33, 100, 1000] {
            let items: Vec<(f64, f64)> = (0..n as u64)
                .map(|i| (hash01(3 * i), hash01(3 * i + 1) + 0.01))
                .collect();
            let total: f64 = items.iter().map(|e| e.1).sum();
            let mut sorted = items.clone();
            sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
            for frac in [1e-9, 0.1, 0.5, 0.77, 1.0] {
                let need = frac * total;
                let mut acc = 0.0;
                let want = sorted
                    .iter()
                    .find(|e| {
                        acc += e.1;
                        acc >= need
                    })
                    .map_or(sorted[n - 1].0, |e| e.0);
                let got = weighted_quantile(&mut items.clone(), need);
                assert_eq!(got, want, "n {n} fraction {frac}");
            }
        }
    }

    /// The interval minimiser against a dense scan of `E(u)`: its value is `E` at its `u`,
    /// and no scanned `u` does better.
    #[test]
    fn interval_minimum_beats_a_dense_scan() {
        // f64 rounding of sums of ≤ 200 terms of size ≤ 1.
        const SUM_TOL: f64 = 1e-12;
        for case in 0..20u64 {
            let n = 200;
            let k: Vec<f64> = (0..n).map(|i| hash01(case * 1000 + i)).collect();
            let seed = |i: u64, j: u64| hash01(case * 7919 + 13 * i + j);
            let mut iv = Interval {
                level: 2,
                integrals: (0.5 + seed(0, 0), 0.5 + seed(0, 1)),
                index: Vec::new(),
                p: Vec::new(),
                dq: Vec::new(),
                omega: Vec::new(),
            };
            // A subset of the texels, some with dq = 0.
            for i in (0..n).filter(|i| i % 3 != 0) {
                iv.index.push(i as u32);
                iv.p.push(seed(i, 2));
                iv.dq.push(if i % 7 == 0 { 0.0 } else { seed(i, 3) - 0.5 });
                iv.omega.push(0.01 + seed(i, 4) * 0.02);
            }
            let omega_all: Vec<f64> = (0..n).map(|i| 0.01 + seed(i, 5) * 0.02).collect();
            // Texels outside the interval's support use the grid's ω of the whole set.
            let mut w_full = omega_all.clone();
            for (j, &i) in iv.index.iter().enumerate() {
                w_full[i as usize] = iv.omega[j];
            }
            let k_mass: f64 = k.iter().zip(&w_full).map(|(a, w)| a * w).sum();
            let e_at = |u: f64| {
                let mut e = 0.0;
                let mut inside = vec![false; n as usize];
                for j in 0..iv.index.len() {
                    let i = iv.index[j] as usize;
                    inside[i] = true;
                    e += (k[i] - iv.p[j] - u * iv.dq[j]).abs() * iv.omega[j];
                }
                for i in 0..n as usize {
                    if !inside[i] {
                        e += k[i] * w_full[i];
                    }
                }
                e
            };
            let (u, e) = interval_minimum(&iv, &k, k_mass, &mut Vec::new());
            assert!((0.0..=1.0).contains(&u), "case {case}: u = {u}");
            assert!(
                (e - e_at(u)).abs() < SUM_TOL,
                "case {case}: {e} vs {}",
                e_at(u)
            );
            let scan = (0..=2000)
                .map(|j| e_at(j as f64 / 2000.0))
                .fold(f64::INFINITY, f64::min);
            assert!(e <= scan + SUM_TOL, "case {case}: {e} > scanned {scan}");
            // λ of the ends of the interval.
            assert_eq!(iv.lambda(0.0), 2.0);
            assert_eq!(iv.lambda(1.0), 3.0);
        }
    }

    /// On a real impulse response the exact λ(s) is at least as good as any λ of a scan in
    /// steps of 1/64 level.
    #[test]
    fn calibration_lambda_beats_a_level_scan() {
        // f64 rounding of grid sums of E ≤ 2, and of λ → u when E is recomputed at λ.
        const SUM_TOL: f64 = 1e-12;
        let targets = LobeTargets::new(8, &[1.0, 5.0, 40.0, 300.0]);
        let taps = FilterKind::SqrtCos.taps();
        let (fit, _) = calibrate_parts(&targets, &taps, Weighting::SolidAngle, false);
        for imp in Impulse::ALL {
            let resp =
                ImpulseResponse::on_grid(&targets.grid, 8, imp, &taps, Weighting::SolidAngle);
            for (j, k) in targets.targets[imp.index()].lobes.iter().enumerate() {
                let (lambda, e) = fit[imp.index()][j];
                let direct = resp.error(k, &targets.grid.omega, lambda);
                assert!(
                    (direct - e).abs() < SUM_TOL,
                    "{imp:?} s {}: {e} vs {direct}",
                    targets.s[j]
                );
                let scan = (0..=64 * 3)
                    .map(|i| resp.error(k, &targets.grid.omega, i as f64 / 64.0))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    e <= scan + SUM_TOL,
                    "{imp:?} s {}: {e} > {scan}",
                    targets.s[j]
                );
            }
        }
    }

    #[test]
    fn volume_match_root_finder_finds_known_roots() {
        let r = first_root(|x| 3.0 - x, 7.0);
        assert!((r - 3.0).abs() < 1e-6);
        assert_eq!(first_root(|x| -x, 7.0), 0.0);
        assert_eq!(first_root(|_| 1.0, 7.0), 7.0);
    }
}
