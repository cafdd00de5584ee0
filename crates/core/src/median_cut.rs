//! Median-cut light extraction (Knuth et al. 2014, §3.1; Debevec 2008, "A Median Cut
//! Algorithm for Light Probe Sampling").
//!
//! The cube map is cut into `N` regions that partition it (paper Eq. 1: every texel belongs to
//! exactly one region) and carry, as nearly as the texels allow, equal shares of the map's
//! *importance*, its solid-angle-weighted luminance `Y·ω` with
//! `Y = 0.2126 R + 0.7152 G + 0.0722 B` ([`luminance`]) and exact texel solid angles
//! ([`texel_solid_angle`](crate::cube::texel_solid_angle)). Each region becomes one
//! directional [`Light`] (docs/design.md, pipeline step 1).
//!
//! # The cut
//!
//! A rectangular region of one face is split along its longer side (counted in texels; a
//! square splits across x) at its *energy median*: among the cut positions that leave both
//! parts non-empty, the one whose first part holds the importance closest to half the
//! region's. Several positions can be equally close when whole rows or columns carry no
//! importance (a black background); then the position nearest the region's geometric middle
//! wins, and of two equally near the lower one. Region importance comes from one summed-area
//! table per face with `f64` sums, so that a cut costs O(side) look-ups.
//!
//! Two ways of choosing which regions to cut ([`SplitMode`]):
//! - [`SplitMode::Paper`], the paper's (§4: the 2-D algorithm run on each of the six faces):
//!   every face is cut independently by classic median cut, every region split once per
//!   level for `k` levels, giving `N/6 = 2^k` lights per face.
//! - [`SplitMode::Global`], the default: any `N ≥ 1` over the whole sphere. For `N ≥ 6` it
//!   starts from the six faces and repeatedly splits the region with the most importance, so
//!   that a bright face gets more lights than a dark one. For `N < 6` regions are sets of
//!   whole faces (see [`median_cut`]).
//!
//! A region of a single texel is never split: it is the resolution floor, and
//! [`LightSet::floor_regions`] counts how many regions ended there.

use crate::cube::{face_solid_angles, luminance, CubeMap, Face};
use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// How [`median_cut`] chooses the regions it cuts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitMode {
    /// The paper's scheme: classic median cut on each face independently, `N = 6·2^k`.
    Paper,
    /// Any `N ≥ 1` over the whole sphere: always split the region with the most importance.
    #[default]
    Global,
    /// As [`SplitMode::Global`], but a region's claim to be split is its share of the
    /// importance *plus* its share of the sphere's solid angle ([`AREA_WEIGHT`] × Ω/4π), so
    /// that large dim regions are cut too: a region's one shadow map stands for its mean
    /// visibility, which a region spanning a quarter of the sky cannot.
    Bounded,
    /// As [`SplitMode::Global`], but no region crosses the horizon (y = 0): the four side
    /// faces are first cut at their middle row, so that a receiver facing up (a ground)
    /// has every region wholly above or wholly below its horizon, and a region's one shadow
    /// map never stands for light from both sides of it. Needs `N ≥ 10`; below that it is
    /// [`SplitMode::Global`].
    Horizon,
}

/// Weight of a region's solid-angle share against its importance share in
/// [`SplitMode::Bounded`]: at 1, a region holding a tenth of the sphere is split before any
/// region holding less than a tenth of the importance.
pub const AREA_WEIGHT: f64 = 1.0;

impl SplitMode {
    /// The lower-case name used by `--split` and in JSON: `paper` or `global`.
    pub fn name(self) -> &'static str {
        match self {
            SplitMode::Paper => "paper",
            SplitMode::Global => "global",
            SplitMode::Bounded => "bounded",
            SplitMode::Horizon => "horizon",
        }
    }
}

/// One region of a cube map: a texel rectangle on one face or, only when `N < 6` in
/// [`SplitMode::Global`], a set of whole faces.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Region {
    /// The faces the region covers, in layer order: exactly one for a rectangle.
    pub faces: Vec<Face>,
    /// `[x0, y0, x1, y1]` (`x1`, `y1` exclusive) on every face of [`Region::faces`]; the whole
    /// face `[0, 0, size, size]` when the region is a set of faces.
    pub rect: [usize; 4],
}

impl Region {
    /// The whole of `face` on a cube of `size²` texels per face.
    pub fn whole_face(face: Face, size: usize) -> Region {
        Region {
            faces: vec![face],
            rect: [0, 0, size, size],
        }
    }

    /// Number of texels in the region.
    pub fn texel_count(&self) -> usize {
        let [x0, y0, x1, y1] = self.rect;
        self.faces.len() * (x1 - x0) * (y1 - y0)
    }

    /// Whether texel `(x, y)` of `face` lies in the region.
    pub fn contains(&self, face: Face, x: usize, y: usize) -> bool {
        let [x0, y0, x1, y1] = self.rect;
        self.faces.contains(&face) && (x0..x1).contains(&x) && (y0..y1).contains(&y)
    }
}

/// The directional light that stands for one region (docs/design.md, pipeline step 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// Unit direction towards the light: the importance-weighted centroid of the region's
    /// texel directions. A region without importance uses its solid-angle-weighted centroid;
    /// where that vanishes too (a set of faces symmetric about the origin) the axis of
    /// [`Light::face`].
    pub direction: Vec3,
    /// RGB power: Σ radiance × solid angle over the region's texels.
    pub power: [f64; 3],
    /// Σ texel solid angles of the region, in steradians.
    pub solid_angle: f64,
    /// The region's face (the first, in layer order, for a set of faces).
    pub face: Face,
    /// Every face the region covers, in layer order (one except for `N < 6`).
    pub faces: Vec<Face>,
    /// `[x0, y0, x1, y1]` (`x1`, `y1` exclusive) on [`Light::face`]; the whole face for a set
    /// of faces.
    pub rect: [usize; 4],
    /// The region's share of the map's importance (Σ `Y·ω`), in [0, 1].
    pub energy_share: f64,
}

impl Light {
    /// The region this light stands for.
    pub fn region(&self) -> Region {
        Region {
            faces: self.faces.clone(),
            rect: self.rect,
        }
    }
}

/// The result of [`median_cut`]: one light per region.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSet {
    /// The lights, in region order (see [`median_cut`]).
    pub lights: Vec<Light>,
    /// The split that made them.
    pub split: SplitMode,
    /// Texels per face edge of the cube map that was cut.
    pub face_size: usize,
    /// RGB power of the whole map, [`CubeMap::total_power`].
    pub total_power: [f64; 3],
    /// How many regions ended at the one-texel floor (could not be cut further).
    pub floor_regions: usize,
}

/// Why [`median_cut`] refused its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MedianCutError {
    /// `N = 0`.
    #[error("--lights must be at least 1, got 0")]
    NoLights,
    /// More lights than texels: a region needs at least one texel.
    #[error(
        "--lights {lights} exceeds the {texels} texels of the cube map (6 × {face_size}²): \
         every light needs at least one texel"
    )]
    TooManyLights {
        lights: usize,
        texels: usize,
        face_size: usize,
    },
    /// `SplitMode::Paper` with `N` not of the form `6·2^k`.
    #[error(
        "--lights {lights} is not valid with --split paper, which cuts each of the six faces \
         into 2^k regions (N = 6·2^k); nearest valid values: {}",
        join_counts(.nearest)
    )]
    PaperCount { lights: usize, nearest: Vec<usize> },
    /// No texel has positive luminance.
    #[error(
        "the environment map is black (no texel has positive luminance): nothing to light with"
    )]
    Black,
    /// A texel holds NaN or an infinity.
    #[error(
        "the environment map holds a non-finite value {value:?} at face {} texel ({x}, {y})",
        .face.short_name()
    )]
    NonFinite {
        face: Face,
        x: usize,
        y: usize,
        value: [f32; 3],
    },
    /// `CubeMap::data` does not hold `6 · size²` texels.
    #[error("the cube map holds {len} texels, but face size {face_size} needs {expected}")]
    Malformed {
        face_size: usize,
        len: usize,
        expected: usize,
    },
}

/// "12 and 24", "6": the valid light counts offered by [`MedianCutError::PaperCount`].
fn join_counts(counts: &[usize]) -> String {
    counts
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(" and ")
}

/// Per-face summed-area tables of importance `max(Y, 0)·ω`.
///
/// Entry `(y, x)` of a face's `(S+1)²` table is the importance of the texels above row `y`
/// and left of column `x`. It is built as the previous row's entry plus a running row sum, so
/// that only non-negative numbers are ever added: the table is then monotone in `x` and `y`
/// even after rounding, and two entries that cover the same non-zero texels are
/// bit-identical, which keeps the exact ties of black rows and columns exact.
struct Importance {
    size: usize,
    /// Six tables of `(size + 1)²` entries, face after face.
    sat: Vec<f64>,
}

impl Importance {
    /// Checks the cube map and builds its tables. Negative luminance (possible in EXR files)
    /// counts as no importance; the RGB power sums keep it.
    fn new(cube: &CubeMap) -> Result<Importance, MedianCutError> {
        let s = cube.size;
        let expected = 6 * s * s;
        if cube.data.len() != expected {
            return Err(MedianCutError::Malformed {
                face_size: s,
                len: cube.data.len(),
                expected,
            });
        }
        let omega = face_solid_angles(s);
        let w = s + 1;
        let mut sat = vec![0.0f64; 6 * w * w];
        for face in Face::ALL {
            let table = &mut sat[face.index() * w * w..(face.index() + 1) * w * w];
            for y in 0..s {
                let mut row = 0.0f64;
                for x in 0..s {
                    let c = cube.get(face, x, y);
                    let y_lum = luminance(c);
                    if !c.is_finite() || !y_lum.is_finite() {
                        return Err(MedianCutError::NonFinite {
                            face,
                            x,
                            y,
                            value: c.to_array(),
                        });
                    }
                    row += f64::from(y_lum.max(0.0)) * omega[y * s + x];
                    table[(y + 1) * w + x + 1] = table[y * w + x + 1] + row;
                }
            }
        }
        Ok(Importance { size: s, sat })
    }

    /// Importance of `rect` on `face`, from four table look-ups (grouped row by row so that
    /// equal entries cancel exactly), never negative.
    fn rect(&self, face: Face, [x0, y0, x1, y1]: [usize; 4]) -> f64 {
        let w = self.size + 1;
        let t = &self.sat[face.index() * w * w..];
        let lower = t[y1 * w + x1] - t[y1 * w + x0];
        let upper = t[y0 * w + x1] - t[y0 * w + x0];
        let e = lower - upper;
        // Rounding can leave a tiny negative for an empty region; +0.0 keeps ties exact.
        if e > 0.0 {
            e
        } else {
            0.0
        }
    }

    /// Importance of a whole face.
    fn face(&self, face: Face) -> f64 {
        self.rect(face, [0, 0, self.size, self.size])
    }

    /// Median cut of a rectangle of one face (module docs): along its longer side, at the cut
    /// whose first part is closest to half the importance; ties go to the cut nearest the
    /// middle, then to the lower one. `None` for a single texel.
    fn split_rect(&self, face: Face, rect: [usize; 4]) -> Option<([usize; 4], [usize; 4])> {
        let [x0, y0, x1, y1] = rect;
        let (w, h) = (x1 - x0, y1 - y0);
        let along_x = w >= h;
        let (lo, hi) = if along_x { (x0, x1) } else { (y0, y1) };
        if hi - lo < 2 {
            return None;
        }
        let first = |c: usize| {
            if along_x {
                [x0, y0, c, y1]
            } else {
                [x0, y0, x1, c]
            }
        };
        let second = |c: usize| {
            if along_x {
                [c, y0, x1, y1]
            } else {
                [x0, c, x1, y1]
            }
        };
        let half = 0.5 * self.rect(face, rect);
        let mut best: Option<(f64, usize, usize)> = None;
        for c in lo + 1..hi {
            let deviation = (self.rect(face, first(c)) - half).abs();
            let off_middle = (2 * c).abs_diff(lo + hi);
            let better = match best {
                None => true,
                Some((d, m, _)) => deviation < d || (deviation == d && off_middle < m),
            };
            if better {
                best = Some((deviation, off_middle, c));
            }
        }
        best.map(|(_, _, c)| (first(c), second(c)))
    }
}

/// A splittable region waiting in the priority queue of the greedy split: the most
/// importance first, ties to the lowest region index.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    energy: f64,
    index: usize,
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Candidate {}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        self.energy
            .total_cmp(&other.energy)
            .then_with(|| other.index.cmp(&self.index))
    }
}

/// Cuts `cube` into `n` regions by median cut and returns one light per region.
///
/// Region order, which is the order of [`LightSet::lights`]:
/// - [`SplitMode::Paper`]: face after face in layer order, `n/6` lights each, in the order of
///   the cut tree (each split puts its first part, left or top, before its second).
///   Where a branch reaches a single texel before the `k`-th level (a texel holding half of
///   its region's importance), it stops there and the face's missing regions are made up by
///   the greedy rule of [`SplitMode::Global`] applied within that face, so that every face
///   still gets exactly `n/6` lights.
/// - [`SplitMode::Global`], `n ≥ 6`: the six faces are regions 0–5; splitting region `i`
///   leaves its first part at index `i` and appends its second. Each step splits the region
///   with the most importance among those of more than one texel, ties to the lowest index.
/// - [`SplitMode::Global`], `n < 6`: regions are sets of whole faces, starting from the whole
///   sphere. Each step takes the set of more than one face with the most importance (ties to
///   the lowest index) and partitions its faces into two non-empty groups whose importances
///   differ least; among equally balanced partitions, the one whose second group, read as a
///   bit mask over the set's faces in layer order, is smallest wins (the first face always
///   stays in the first group, which keeps index `i`; the second group is appended).
///
/// Errors: `n = 0`, `n` above the `6·size²` texels, `n ≠ 6·2^k` for the paper split, a map
/// without positive luminance, a non-finite texel, or data of the wrong length.
/// The same input gives bit-identical output.
pub fn median_cut(cube: &CubeMap, n: usize, mode: SplitMode) -> Result<LightSet, MedianCutError> {
    if n == 0 {
        return Err(MedianCutError::NoLights);
    }
    let size = cube.size;
    let texels = 6 * size * size;
    if n > texels {
        return Err(MedianCutError::TooManyLights {
            lights: n,
            texels,
            face_size: size,
        });
    }
    if mode == SplitMode::Paper {
        check_paper_count(n, texels)?;
    }
    let importance = Importance::new(cube)?;
    if Face::ALL.iter().all(|&f| importance.face(f) <= 0.0) {
        return Err(MedianCutError::Black);
    }
    let regions = match mode {
        SplitMode::Paper => paper_regions(&importance, n),
        SplitMode::Global | SplitMode::Bounded | SplitMode::Horizon if n < 6 => {
            face_set_regions(&importance, n)
        }
        SplitMode::Global | SplitMode::Bounded | SplitMode::Horizon => {
            let mut regions: Vec<Region> = Face::ALL
                .iter()
                .map(|&f| Region::whole_face(f, size))
                .collect();
            if mode == SplitMode::Horizon && n >= HORIZON_REGIONS && size >= 2 {
                regions = horizon_regions(size);
            }
            let area = if mode == SplitMode::Bounded {
                AREA_WEIGHT
            } else {
                0.0
            };
            greedy_split(&importance, &mut regions, n, area);
            regions
        }
    };
    debug_assert_eq!(regions.len(), n);
    Ok(build_lights(cube, &regions, mode))
}

/// Regions of [`SplitMode::Horizon`] before any split by importance: the two polar faces
/// and the upper and lower halves of the four side faces.
pub const HORIZON_REGIONS: usize = 10;

/// The [`HORIZON_REGIONS`] starting regions of [`SplitMode::Horizon`]: on a side face, row
/// `y` of `size` looks at height `−(2(y + ½)/size − 1)` (`Face::direction`), so rows
/// `0..size/2` lie above the horizon and the rest below.
fn horizon_regions(size: usize) -> Vec<Region> {
    let half = size / 2;
    let mut out = Vec::with_capacity(HORIZON_REGIONS);
    for face in Face::ALL {
        let rects: Vec<[usize; 4]> = match face {
            Face::PosY | Face::NegY => vec![[0, 0, size, size]],
            _ => vec![[0, 0, size, half], [0, half, size, size]],
        };
        out.extend(rects.into_iter().map(|rect| Region {
            faces: vec![face],
            rect,
        }));
    }
    out
}

/// `n` must be `6·2^k` for the paper split; otherwise the error lists the valid counts just
/// below and above `n` (those that fit the texels).
fn check_paper_count(n: usize, texels: usize) -> Result<(), MedianCutError> {
    if n.is_multiple_of(6) && (n / 6).is_power_of_two() {
        return Ok(());
    }
    let mut nearest = Vec::new();
    let mut valid = 6usize;
    while valid < n {
        if valid * 2 > n {
            nearest.push(valid);
        }
        valid *= 2;
    }
    if valid <= texels {
        nearest.push(valid);
    }
    Err(MedianCutError::PaperCount { lights: n, nearest })
}

/// Solid angle of texel rectangle `[x0, y0, x1, y1]` on a face of `size` texels (the corner
/// formula of [`crate::cube::texel_solid_angle`] over the whole rectangle).
pub fn rect_solid_angle(rect: [usize; 4], size: usize) -> f64 {
    fn corner(a: f64, b: f64) -> f64 {
        (a * b).atan2((1.0 + a * a + b * b).sqrt())
    }
    let c = |i: usize| 2.0 * i as f64 / size as f64 - 1.0;
    let [x0, y0, x1, y1] = rect;
    corner(c(x1), c(y1)) - corner(c(x0), c(y1)) - corner(c(x1), c(y0)) + corner(c(x0), c(y0))
}

/// The greedy rule: until there are `n` regions, split the region with the largest claim
/// among those of more than one texel (ties to the lowest index), keeping its first part at
/// its index and appending its second. A region's claim is its importance, plus
/// `area_weight` times its solid-angle share of the sphere in units of the total importance
/// ([`SplitMode::Bounded`]). All regions must be rectangles of one face.
fn greedy_split(importance: &Importance, regions: &mut Vec<Region>, n: usize, area_weight: f64) {
    let total: f64 = Face::ALL.iter().map(|&f| importance.face(f)).sum();
    let size = importance.size;
    let claim = |face: Face, rect: [usize; 4]| {
        importance.rect(face, rect)
            + area_weight * total * rect_solid_angle(rect, size) / (4.0 * std::f64::consts::PI)
    };
    let mut queue: BinaryHeap<Candidate> = regions
        .iter()
        .enumerate()
        .filter(|(_, r)| r.texel_count() > 1)
        .map(|(index, r)| Candidate {
            energy: claim(r.faces[0], r.rect),
            index,
        })
        .collect();
    while regions.len() < n {
        // Fewer regions than texels means some region has two or more, and every such region
        // is queued; the queue runs dry only once every texel is its own region.
        let Some(top) = queue.pop() else { break };
        let face = regions[top.index].faces[0];
        let Some((a, b)) = importance.split_rect(face, regions[top.index].rect) else {
            continue;
        };
        let parts = [(top.index, a), (regions.len(), b)];
        regions[top.index].rect = a;
        regions.push(Region {
            faces: vec![face],
            rect: b,
        });
        for (index, rect) in parts {
            if regions[index].texel_count() > 1 {
                queue.push(Candidate {
                    energy: claim(face, rect),
                    index,
                });
            }
        }
    }
}

/// The paper's split: `k = log2(n/6)` levels of classic median cut on every face, then the
/// greedy rule within a face whose branches reached single texels early.
fn paper_regions(importance: &Importance, n: usize) -> Vec<Region> {
    let per_face = n / 6;
    let levels = per_face.trailing_zeros();
    let mut out = Vec::with_capacity(n);
    for face in Face::ALL {
        let mut level = vec![Region::whole_face(face, importance.size)];
        for _ in 0..levels {
            let mut next = Vec::with_capacity(level.len() * 2);
            for r in level {
                match importance.split_rect(face, r.rect) {
                    Some((a, b)) => {
                        next.push(Region {
                            faces: vec![face],
                            rect: a,
                        });
                        next.push(Region {
                            faces: vec![face],
                            rect: b,
                        });
                    }
                    None => next.push(r),
                }
            }
            level = next;
        }
        greedy_split(importance, &mut level, per_face, 0.0);
        out.extend(level);
    }
    out
}

/// `n < 6` regions, each a set of whole faces (see [`median_cut`]).
fn face_set_regions(importance: &Importance, n: usize) -> Vec<Region> {
    let size = importance.size;
    let face_energy: Vec<f64> = Face::ALL.iter().map(|&f| importance.face(f)).collect();
    let set_energy = |faces: &[Face]| faces.iter().map(|f| face_energy[f.index()]).sum::<f64>();
    let mut sets: Vec<Vec<Face>> = vec![Face::ALL.to_vec()];
    while sets.len() < n {
        let mut pick: Option<(f64, usize)> = None;
        for (i, s) in sets.iter().enumerate() {
            if s.len() < 2 {
                continue;
            }
            let e = set_energy(s);
            if pick.is_none_or(|(best, _)| e > best) {
                pick = Some((e, i));
            }
        }
        // With fewer than six sets, some set holds two or more faces.
        let Some((_, i)) = pick else { break };
        let faces = std::mem::take(&mut sets[i]);
        let (first, second) = best_face_partition(&faces, &face_energy);
        sets[i] = first;
        sets.push(second);
    }
    sets.into_iter()
        .map(|faces| Region {
            faces,
            rect: [0, 0, size, size],
        })
        .collect()
}

/// The partition of `faces` (two or more, in layer order) into two non-empty groups with the
/// least importance difference; ties to the smallest bit mask of the second group. The first
/// face always stays in the first group, so each partition is enumerated once.
fn best_face_partition(faces: &[Face], face_energy: &[f64]) -> (Vec<Face>, Vec<Face>) {
    let k = faces.len();
    let mut best: Option<(f64, u32)> = None;
    for mask in 1u32..(1 << (k - 1)) {
        let (mut first, mut second) = (face_energy[faces[0].index()], 0.0f64);
        for (j, f) in faces.iter().enumerate().skip(1) {
            if mask & (1 << (j - 1)) != 0 {
                second += face_energy[f.index()];
            } else {
                first += face_energy[f.index()];
            }
        }
        let imbalance = (first - second).abs();
        if best.is_none_or(|(b, _)| imbalance < b) {
            best = Some((imbalance, mask));
        }
    }
    let mask = best.map_or(1, |(_, m)| m);
    let mut first = vec![faces[0]];
    let mut second = Vec::new();
    for (j, &f) in faces.iter().enumerate().skip(1) {
        if mask & (1 << (j - 1)) != 0 {
            second.push(f);
        } else {
            first.push(f);
        }
    }
    (first, second)
}

/// One light per region, from direct `f64` sums over the region's texels.
fn build_lights(cube: &CubeMap, regions: &[Region], split: SplitMode) -> LightSet {
    let s = cube.size;
    let omega = face_solid_angles(s);
    struct Sums {
        power: [f64; 3],
        solid_angle: f64,
        energy: f64,
        energy_dir: DVec3,
        area_dir: DVec3,
    }
    let sums: Vec<Sums> = regions
        .iter()
        .map(|r| {
            let mut acc = Sums {
                power: [0.0; 3],
                solid_angle: 0.0,
                energy: 0.0,
                energy_dir: DVec3::ZERO,
                area_dir: DVec3::ZERO,
            };
            let [x0, y0, x1, y1] = r.rect;
            for &face in &r.faces {
                for y in y0..y1 {
                    for x in x0..x1 {
                        let c = cube.get(face, x, y);
                        let w = omega[y * s + x];
                        let e = f64::from(luminance(c).max(0.0)) * w;
                        let d = cube.texel_direction(face, x, y).as_dvec3();
                        acc.power[0] += f64::from(c.x) * w;
                        acc.power[1] += f64::from(c.y) * w;
                        acc.power[2] += f64::from(c.z) * w;
                        acc.solid_angle += w;
                        acc.energy += e;
                        acc.energy_dir += e * d;
                        acc.area_dir += w * d;
                    }
                }
            }
            acc
        })
        .collect();
    let total_energy: f64 = sums.iter().map(|s| s.energy).sum();
    // A centroid shorter than this fraction of its weight has cancelled out (a set of faces
    // symmetric about the origin); a single face's centroid is longer than 0.5 of it.
    const VANISHING_CENTROID: f64 = 1e-9;
    let lights = regions
        .iter()
        .zip(&sums)
        .map(|(r, acc)| {
            let face = r.faces[0];
            let direction =
                if acc.energy > 0.0 && acc.energy_dir.length() > VANISHING_CENTROID * acc.energy {
                    acc.energy_dir.normalize()
                } else if acc.area_dir.length() > VANISHING_CENTROID * acc.solid_angle {
                    acc.area_dir.normalize()
                } else {
                    face.direction(0.0, 0.0).as_dvec3()
                };
            Light {
                direction: direction.as_vec3().normalize(),
                power: acc.power,
                solid_angle: acc.solid_angle,
                face,
                faces: r.faces.clone(),
                rect: r.rect,
                energy_share: acc.energy / total_energy,
            }
        })
        .collect();
    LightSet {
        lights,
        split,
        face_size: s,
        total_power: cube.total_power(),
        floor_regions: regions.iter().filter(|r| r.texel_count() == 1).count(),
    }
}

impl LightSet {
    /// For every texel of the cube, in [`CubeMap::index`] order, the index of the light whose
    /// region holds it (`u32::MAX` for a texel no light covers, which [`median_cut`] never
    /// leaves).
    pub fn region_map(&self) -> Vec<u32> {
        let s = self.face_size;
        let mut map = vec![u32::MAX; 6 * s * s];
        for (i, light) in self.lights.iter().enumerate() {
            let [x0, y0, x1, y1] = light.rect;
            for &face in &light.faces {
                for y in y0..y1.min(s) {
                    for x in x0..x1.min(s) {
                        map[face.index() * s * s + y * s + x] = i as u32;
                    }
                }
            }
        }
        map
    }

    /// Largest energy share over smallest: 1 for perfectly equal regions, `f64::INFINITY`
    /// when some region holds no importance (and for an empty set).
    pub fn max_min_energy_ratio(&self) -> f64 {
        let shares = self.lights.iter().map(|l| l.energy_share);
        let max = shares.clone().fold(f64::NEG_INFINITY, f64::max);
        let min = shares.fold(f64::INFINITY, f64::min);
        if min > 0.0 && min.is_finite() {
            max / min
        } else {
            f64::INFINITY
        }
    }

    /// The light set as JSON:
    /// `{"lights": [{"direction": [x, y, z], "power": [r, g, b], "solid_angle": …, "face": "+x",
    /// "faces": […], "rect": [x0, y0, x1, y1], "energy_share": …}, …], "total_power": [r, g, b],
    /// "n_lights": N, "split": "global" | "paper", "face_size": S,
    /// "max_min_energy_ratio": …, "floor_regions": …}`.
    /// JSON has no infinity: an infinite `max_min_energy_ratio` is written as `null`.
    pub fn to_json(&self) -> serde_json::Value {
        let ratio = self.max_min_energy_ratio();
        serde_json::json!({
            "lights": self.lights,
            "total_power": self.total_power,
            "n_lights": self.lights.len(),
            "split": self.split.name(),
            "face_size": self.face_size,
            "max_min_energy_ratio": if ratio.is_finite() { Some(ratio) } else { None },
            "floor_regions": self.floor_regions,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::texel_solid_angle;
    use crate::Rgb;
    use std::f64::consts::PI;

    /// Relative tolerance of the partition sums (4π, total power): f64 sums over at most a few
    /// thousand texels whose values come from f32 radiance, far tighter than any real
    /// mistake (a missing texel of a 8² face shifts the solid angle by ~1e-3).
    const SUM_REL_TOL: f64 = 1e-6;
    /// Relative tolerance for shares that are equal by mirror symmetry: the two sides are the
    /// same numbers summed in a different order, so they differ only by f64 rounding.
    const SYMMETRIC_REL_TOL: f64 = 1e-12;

    /// A deterministic positive map with structure on every face: radiance from a hash of
    /// the texel, in [0.05, 4.05), plus a brighter patch on +Y.
    fn test_map(size: usize) -> CubeMap {
        CubeMap::from_fn(size, |face, x, y| {
            let mut h = (face.index() * 7919 + y * 104_729 + x * 1_299_709) as u64;
            h ^= h >> 13;
            h = h.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            h ^= h >> 29;
            let r = (h % 1000) as f32 / 250.0 + 0.05;
            let patch = if face == Face::PosY && x < size / 2 && y < size / 3 {
                20.0
            } else {
                1.0
            };
            Rgb::new(r * patch, 0.5 * r * patch + 0.1, 0.25 * r)
        })
    }

    /// A map whose texel *importance* `Y·ω` is `e(face, x, y)`: radiance `e/ω`, grey.
    fn map_with_energy(size: usize, e: impl Fn(Face, usize, usize) -> f64) -> CubeMap {
        CubeMap::from_fn(size, |face, x, y| {
            // Grey radiance has Y = R·(0.2126 + 0.7152 + 0.0722) = R up to f32 rounding.
            Rgb::splat((e(face, x, y) / texel_solid_angle(x, y, size)) as f32)
        })
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Every texel in exactly one region (paper Eq. 1), checked twice: through the region map
    /// (no texel unassigned, each light's region-map count equals its rectangle's area) and
    /// by the rectangles' areas adding up to the texel count, which together rule out overlap.
    fn assert_partition(set: &LightSet, size: usize) {
        let texels = 6 * size * size;
        let map = set.region_map();
        assert_eq!(map.len(), texels);
        let mut counts = vec![0usize; set.lights.len()];
        for &i in &map {
            assert!((i as usize) < set.lights.len(), "texel without a region");
            counts[i as usize] += 1;
        }
        let mut area_sum = 0;
        for (i, l) in set.lights.iter().enumerate() {
            let area = l.region().texel_count();
            assert!(area > 0, "light {i} has an empty region");
            assert_eq!(counts[i], area, "light {i} overlaps another region");
            assert_eq!(l.face, l.faces[0]);
            area_sum += area;
        }
        assert_eq!(
            area_sum, texels,
            "rectangle areas do not add up to the texels"
        );
    }

    /// With the horizon split no region has texels on both sides of y = 0 (texel centres'
    /// directions), it is still a partition, and below 10 lights it is the global split.
    #[test]
    fn horizon_split_keeps_every_region_on_one_side() {
        let size = 16;
        let cube = test_map(size);
        for n in [10usize, 11, 37, 64] {
            let set = median_cut(&cube, n, SplitMode::Horizon).unwrap();
            assert_eq!(set.lights.len(), n);
            assert_partition(&set, size);
            for (i, l) in set.lights.iter().enumerate() {
                let [x0, y0, x1, y1] = l.rect;
                let ys: Vec<f32> = (y0..y1)
                    .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                    .map(|(x, y)| {
                        let a = 2.0 * (x as f32 + 0.5) / size as f32 - 1.0;
                        let b = 2.0 * (y as f32 + 0.5) / size as f32 - 1.0;
                        l.face.direction(a, b).y
                    })
                    .collect();
                let above = ys.iter().all(|&y| y > 0.0);
                let below = ys.iter().all(|&y| y < 0.0);
                assert!(
                    above || below,
                    "n = {n}: light {i} ({:?} {:?}) crosses",
                    l.face,
                    l.rect
                );
            }
        }
        let global = median_cut(&cube, 9, SplitMode::Global).unwrap();
        let horizon = median_cut(&cube, 9, SplitMode::Horizon).unwrap();
        let rects = |s: &LightSet| {
            s.lights
                .iter()
                .map(|l| (l.face, l.rect))
                .collect::<Vec<_>>()
        };
        assert_eq!(rects(&global), rects(&horizon));
    }

    fn assert_sums(set: &LightSet, cube: &CubeMap) {
        let omega: f64 = set.lights.iter().map(|l| l.solid_angle).sum();
        assert!(rel(omega, 4.0 * PI) < SUM_REL_TOL, "Σω = {omega}");
        let total = cube.total_power();
        assert_eq!(set.total_power, total);
        for (c, want) in total.iter().enumerate() {
            let p: f64 = set.lights.iter().map(|l| l.power[c]).sum();
            assert!(rel(p, *want) < SUM_REL_TOL, "channel {c}: {p} vs {want}");
        }
        let shares: f64 = set.lights.iter().map(|l| l.energy_share).sum();
        assert!((shares - 1.0).abs() < SUM_REL_TOL, "Σ shares = {shares}");
        for l in &set.lights {
            assert!((l.direction.length() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn global_split_partitions_and_conserves_for_any_n() {
        let size = 8;
        let cube = test_map(size);
        for n in [1usize, 2, 3, 4, 5, 6, 7, 64, 100] {
            let set = median_cut(&cube, n, SplitMode::Global).unwrap();
            assert_eq!(set.lights.len(), n, "N = {n}");
            assert_eq!(set.split, SplitMode::Global);
            assert_eq!(set.face_size, size);
            assert_partition(&set, size);
            assert_sums(&set, &cube);
            if n < 6 {
                assert!(set.lights.iter().all(|l| l.rect == [0, 0, size, size]));
            } else {
                assert!(set.lights.iter().all(|l| l.faces.len() == 1));
            }
        }
    }

    #[test]
    fn paper_split_partitions_and_conserves() {
        let size = 8;
        let cube = test_map(size);
        for n in [6usize, 12, 24, 48, 96, 384] {
            let set = median_cut(&cube, n, SplitMode::Paper).unwrap();
            assert_eq!(set.lights.len(), n, "N = {n}");
            assert_partition(&set, size);
            assert_sums(&set, &cube);
            // N/6 lights on each face, face after face.
            for (i, l) in set.lights.iter().enumerate() {
                assert_eq!(l.face, Face::ALL[i / (n / 6)], "light {i} of {n}");
            }
        }
        // Every texel its own light: the whole map at the floor.
        let all = median_cut(&cube, 384, SplitMode::Paper).unwrap();
        assert_eq!(all.floor_regions, 384);
    }

    #[test]
    fn same_input_gives_bit_identical_output() {
        let cube = test_map(8);
        for (n, mode) in [
            (100, SplitMode::Global),
            (3, SplitMode::Global),
            (48, SplitMode::Paper),
        ] {
            let a = median_cut(&cube, n, mode).unwrap();
            let b = median_cut(&cube.clone(), n, mode).unwrap();
            assert_eq!(a, b);
            assert_eq!(a.to_json().to_string(), b.to_json().to_string());
        }
    }

    /// A black map with one bright texel: whatever N, the light whose region holds the texel
    /// points at it and carries all the importance.
    #[test]
    fn single_bright_texel_owns_its_light() {
        let size = 16;
        let (face, tx, ty) = (Face::NegZ, 11, 4);
        let mut cube = CubeMap::filled(size, Rgb::ZERO);
        *cube.get_mut(face, tx, ty) = Rgb::new(3.0e4, 2.0e4, 1.0e4);
        let target = cube.texel_direction(face, tx, ty);
        // Half the angle between the texel's centre and its neighbour's: half a texel.
        let half_texel = 0.5 * target.angle_between(cube.texel_direction(face, tx + 1, ty));
        let index = cube.index(face, tx, ty);
        for (n, mode) in [
            (1, SplitMode::Global),
            (5, SplitMode::Global),
            (6, SplitMode::Global),
            (64, SplitMode::Global),
            (6, SplitMode::Paper),
            (96, SplitMode::Paper),
        ] {
            let set = median_cut(&cube, n, mode).unwrap();
            let owner = &set.lights[set.region_map()[index] as usize];
            let angle = owner.direction.angle_between(target);
            assert!(angle < half_texel, "N = {n} {mode:?}: {angle} rad");
            // The only texel with importance: its light holds all of it.
            assert!(
                (owner.energy_share - 1.0).abs() < SYMMETRIC_REL_TOL,
                "{n} {mode:?}"
            );
            assert_partition(&set, size);
        }
    }

    /// With a faint background the bright texel still draws a light onto itself: a region
    /// holding it is split until it is that texel alone (each cut puts the texel in the part
    /// holding more than half), so the light points exactly at it.
    #[test]
    fn sun_on_faint_background_gets_a_one_texel_light() {
        let size = 16;
        let (face, tx, ty) = (Face::PosX, 3, 12);
        let mut cube = CubeMap::filled(size, Rgb::splat(1e-4));
        *cube.get_mut(face, tx, ty) = Rgb::splat(1e4);
        let set = median_cut(&cube, 64, SplitMode::Global).unwrap();
        let owner = &set.lights[set.region_map()[cube.index(face, tx, ty)] as usize];
        assert_eq!(owner.rect, [tx, ty, tx + 1, ty + 1]);
        // Sun importance 1e4·ω_texel (ω ≈ 7.5e-3 here, 75) against 1e-4·4π ≈ 1.3e-3 of
        // background: a share of 1 − 2e-5 at the least.
        assert!(owner.energy_share > 0.9999, "{}", owner.energy_share);
        let angle = owner
            .direction
            .angle_between(cube.texel_direction(face, tx, ty));
        assert!(angle < 1e-5, "{angle}");
    }

    /// Global split on a smooth positive map: shares are as equal as one line of texels
    /// allows.
    ///
    /// Bound: texel importance is `e = 1 + β(x + 2y)/(3(S−1)) ∈ [1, 1+β]` on every face, so
    /// the six faces hold the same `p = Σe` and N = 24 = 6·2² gives two levels of cuts on
    /// each face (every half, ≈ p/2, outweighs every quarter, ≈ p/4, so the greedy split
    /// halves all twelve halves before any quarter). A cut moves one line of texels at a
    /// time; a line (a column of a face, a row of a half) holds `ℓ ≤ S(1+β) < p/2`, so the
    /// best cut leaves its first part within ℓ/2 of half its region. Level 1 gives halves in
    /// `p/2 ± ℓ/2`, level 2 quarters in `(p/2 ± ℓ/2)/2 ± ℓ/2 ⊂ p/4 ± 3ℓ/4`, hence
    /// `max/min ≤ (p + 3ℓ)/(p − 3ℓ)` (1.13 for S = 64, β = 1). Cutting at the geometric
    /// middle instead would give about 1.4 here, beyond the bound.
    #[test]
    fn global_shares_are_as_equal_as_the_texels_allow() {
        let size = 64;
        let beta = 1.0;
        let e = |_: Face, x: usize, y: usize| {
            1.0 + beta * (x + 2 * y) as f64 / (3.0 * (size - 1) as f64)
        };
        let cube = map_with_energy(size, e);
        let p: f64 = (0..size)
            .flat_map(|y| (0..size).map(move |x| (x, y)))
            .map(|(x, y)| e(Face::PosX, x, y))
            .sum();
        let line = size as f64 * (1.0 + beta);
        let bound = (p + 3.0 * line) / (p - 3.0 * line);
        for mode in [SplitMode::Global, SplitMode::Paper] {
            let set = median_cut(&cube, 24, mode).unwrap();
            let ratio = set.max_min_energy_ratio();
            assert!(ratio <= bound, "{mode:?}: {ratio} > {bound}");
            assert_eq!(
                set.lights.iter().filter(|l| l.face == Face::NegY).count(),
                4
            );
        }
    }

    /// On a uniform map the faces, their halves (cut at the middle by mirror symmetry) and
    /// their quarters are exactly equal, so N = 6, 12, 24 give exactly equal shares. (Deeper
    /// levels cut quarter-faces, which are not mirror-symmetric, so the median falls between
    /// texels and the shares only nearly agree.) For N = 2 the two sets of three faces are
    /// equal too.
    #[test]
    fn uniform_map_gives_exactly_equal_shares() {
        let size = 8;
        let cube = CubeMap::filled(size, Rgb::new(0.6, 0.5, 0.4));
        for (n, mode) in [
            (2, SplitMode::Global),
            (6, SplitMode::Global),
            (12, SplitMode::Global),
            (24, SplitMode::Global),
            (6, SplitMode::Paper),
            (12, SplitMode::Paper),
            (24, SplitMode::Paper),
        ] {
            let set = median_cut(&cube, n, mode).unwrap();
            for l in &set.lights {
                assert!(
                    rel(l.energy_share, 1.0 / n as f64) < SYMMETRIC_REL_TOL,
                    "{n} {mode:?}"
                );
            }
            assert!(set.max_min_energy_ratio() - 1.0 < SYMMETRIC_REL_TOL);
        }
        // Halves are cut at the middle: a face of 8 columns into 4 + 4.
        let set = median_cut(&cube, 12, SplitMode::Global).unwrap();
        assert_eq!(set.lights[0].rect, [0, 0, 4, 8]);
        assert_eq!(set.lights[6].rect, [4, 0, 8, 8]);
    }

    /// Black faces and a face whose only light is one texel: every cut position is equally
    /// far from half (0 or all of it on the first side), so the cut falls at the middle and
    /// the regions halve geometrically instead of shaving off one column at a time.
    #[test]
    fn ties_between_cuts_go_to_the_middle() {
        let size = 8;
        let mut cube = CubeMap::filled(size, Rgb::ZERO);
        *cube.get_mut(Face::PosZ, 5, 2) = Rgb::ONE;
        // Paper, 2 per face; Global, 7: the six faces, then the bright one halved.
        for (n, mode) in [(12, SplitMode::Paper), (7, SplitMode::Global)] {
            let set = median_cut(&cube, n, mode).unwrap();
            let cut_faces: &[Face] = if n == 12 { &Face::ALL } else { &[Face::PosZ] };
            for &face in cut_faces {
                let mut rects: Vec<_> = set
                    .lights
                    .iter()
                    .filter(|l| l.face == face)
                    .map(|l| l.rect)
                    .collect();
                rects.sort();
                assert_eq!(rects, vec![[0, 0, 4, 8], [4, 0, 8, 8]], "{mode:?} {face:?}");
            }
        }
    }

    /// N = 7 on a uniform map: six faces, then one face (the lowest index, +X) halved:
    /// shares 1/6 × 5 and 1/12 × 2, ratio exactly 2.
    #[test]
    fn greedy_split_takes_the_lowest_index_on_ties() {
        let size = 4;
        let cube = CubeMap::filled(size, Rgb::ONE);
        let set = median_cut(&cube, 7, SplitMode::Global).unwrap();
        assert_eq!(set.lights[0].rect, [0, 0, 2, 4]);
        assert_eq!(set.lights[0].face, Face::PosX);
        assert_eq!(set.lights[6].rect, [2, 0, 4, 4]);
        assert_eq!(set.lights[6].face, Face::PosX);
        assert!((set.max_min_energy_ratio() - 2.0).abs() < 2.0 * SYMMETRIC_REL_TOL);
    }

    /// N < 6: sets of whole faces. +X five times as bright as the rest balances the other
    /// five faces exactly, so N = 2 gives {+X} and {−X, ±Y, ±Z}; the second light looks
    /// along −X (the ±Y and ±Z faces cancel).
    #[test]
    fn few_lights_partition_whole_faces() {
        let size = 4;
        let cube = CubeMap::from_fn(size, |f, _, _| {
            Rgb::splat(if f == Face::PosX { 5.0 } else { 1.0 })
        });
        let set = median_cut(&cube, 2, SplitMode::Global).unwrap();
        assert_eq!(set.lights[0].faces, vec![Face::PosX]);
        assert_eq!(
            set.lights[1].faces,
            vec![Face::NegX, Face::PosY, Face::NegY, Face::PosZ, Face::NegZ]
        );
        assert_eq!(set.lights[1].face, Face::NegX);
        assert!(set.lights[0].direction.angle_between(Vec3::X) < 1e-6);
        assert!(set.lights[1].direction.angle_between(-Vec3::X) < 1e-6);
        assert!(rel(set.lights[0].solid_angle, 4.0 * PI / 6.0) < SUM_REL_TOL);
        assert!(rel(set.lights[0].energy_share, 0.5) < SYMMETRIC_REL_TOL);
        // One light: the whole sphere, pointing at the bright face.
        let one = median_cut(&cube, 1, SplitMode::Global).unwrap();
        assert_eq!(one.lights[0].faces, Face::ALL.to_vec());
        assert!(one.lights[0].direction.angle_between(Vec3::X) < 1e-6);
        assert_eq!(one.lights[0].energy_share, 1.0);
    }

    /// Importance in 3 texels of +X on a 2² cube (24 texels, all of the same solid angle):
    /// with N = 10 the greedy split cuts +X into columns (1/3 | 2/3), the right column into
    /// its two bright texels, the left into its bright and its black texel (9 regions), and
    /// then, all remaining importance being in single texels, the black face of lowest index
    /// (−X) into halves. Four regions end at the floor: the three bright texels and the black
    /// one beside them; each bright texel holds a third.
    #[test]
    fn floor_regions_are_counted() {
        let size = 2;
        let mut cube = CubeMap::filled(size, Rgb::ZERO);
        for (x, y) in [(0, 0), (1, 0), (1, 1)] {
            *cube.get_mut(Face::PosX, x, y) = Rgb::splat(2.0);
        }
        let set = median_cut(&cube, 10, SplitMode::Global).unwrap();
        assert_eq!(set.lights.len(), 10);
        assert_eq!(set.floor_regions, 4);
        let map = set.region_map();
        for (x, y) in [(0, 0), (1, 0), (1, 1)] {
            let l = &set.lights[map[cube.index(Face::PosX, x, y)] as usize];
            assert_eq!(l.rect, [x, y, x + 1, y + 1]);
            assert!(rel(l.energy_share, 1.0 / 3.0) < SYMMETRIC_REL_TOL);
        }
        let neg_x: Vec<_> = set.lights.iter().filter(|l| l.face == Face::NegX).collect();
        assert_eq!(neg_x.len(), 2);
        assert_eq!(set.max_min_energy_ratio(), f64::INFINITY);
        // A region without importance points at its solid-angle centroid: a whole black face
        // at its axis.
        let neg_y = set.lights.iter().find(|l| l.face == Face::NegY).unwrap();
        assert_eq!(neg_y.rect, [0, 0, 2, 2]);
        assert!(neg_y.direction.angle_between(-Vec3::Y) < 1e-6);
        assert_eq!(neg_y.energy_share, 0.0);
    }

    /// The paper split where a branch reaches one texel early: on +X (4² texels, importance
    /// set per texel) column 0 holds half the face, and texel (0, 0) half of column 0, so
    /// the first two levels isolate (0, 0). With N = 48 (8 per face) the third level cannot
    /// split it; the face's eighth region comes from the greedy rule instead.
    #[test]
    fn paper_split_fills_branches_that_reach_one_texel() {
        let size = 4;
        let cube = map_with_energy(size, |f, x, y| match (f, x, y) {
            (Face::PosX, 0, 0) => 3.0,
            (Face::PosX, 0, _) => 1.0,
            (Face::PosX, _, _) => 0.5,
            _ => 1.0,
        });
        let set = median_cut(&cube, 48, SplitMode::Paper).unwrap();
        assert_eq!(set.lights.len(), 48);
        assert_partition(&set, size);
        let pos_x: Vec<_> = set.lights.iter().filter(|l| l.face == Face::PosX).collect();
        assert_eq!(pos_x.len(), 8);
        assert!(pos_x.iter().any(|l| l.rect == [0, 0, 1, 1]));
        assert!(set.floor_regions >= 1);
    }

    #[test]
    fn zero_lights_is_an_error_naming_the_flag() {
        let err = median_cut(&test_map(2), 0, SplitMode::Global).unwrap_err();
        assert_eq!(err, MedianCutError::NoLights);
        assert!(err.to_string().contains("--lights"));
    }

    #[test]
    fn more_lights_than_texels_is_an_error() {
        let cube = test_map(2);
        assert!(median_cut(&cube, 24, SplitMode::Global).is_ok());
        let err = median_cut(&cube, 25, SplitMode::Global).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("--lights 25") && msg.contains("24 texels"),
            "{msg}"
        );
    }

    #[test]
    fn paper_split_rejects_counts_other_than_six_times_powers_of_two() {
        let cube = test_map(8);
        let err = median_cut(&cube, 13, SplitMode::Paper).unwrap_err();
        assert_eq!(
            err,
            MedianCutError::PaperCount {
                lights: 13,
                nearest: vec![12, 24]
            }
        );
        let msg = err.to_string();
        assert!(
            msg.contains("--lights 13") && msg.contains("--split paper"),
            "{msg}"
        );
        assert!(msg.contains("12 and 24"), "{msg}");
        let err = median_cut(&cube, 3, SplitMode::Paper).unwrap_err();
        assert!(
            err.to_string().ends_with("nearest valid values: 6"),
            "{err}"
        );
        for n in [18, 36, 7] {
            assert!(median_cut(&cube, n, SplitMode::Paper).is_err(), "{n}");
        }
    }

    #[test]
    fn black_map_is_an_error() {
        let err = median_cut(&CubeMap::filled(4, Rgb::ZERO), 6, SplitMode::Global).unwrap_err();
        assert_eq!(err, MedianCutError::Black);
        // Negative luminance is no light either.
        let err = median_cut(&CubeMap::filled(4, Rgb::splat(-1.0)), 6, SplitMode::Global);
        assert_eq!(err.unwrap_err(), MedianCutError::Black);
    }

    #[test]
    fn non_finite_texel_is_an_error_naming_it() {
        let mut cube = test_map(4);
        cube.get_mut(Face::PosZ, 1, 2).y = f32::NAN;
        let err = median_cut(&cube, 6, SplitMode::Global).unwrap_err();
        assert!(matches!(
            err,
            MedianCutError::NonFinite {
                face: Face::PosZ,
                x: 1,
                y: 2,
                ..
            }
        ));
        assert!(err.to_string().contains("pz texel (1, 2)"), "{err}");
        cube.get_mut(Face::PosZ, 1, 2).y = f32::INFINITY;
        assert!(median_cut(&cube, 6, SplitMode::Global).is_err());
    }

    #[test]
    fn malformed_cube_is_an_error() {
        let mut cube = test_map(4);
        cube.data.pop();
        let err = median_cut(&cube, 6, SplitMode::Global).unwrap_err();
        assert!(matches!(
            err,
            MedianCutError::Malformed {
                len: 95,
                expected: 96,
                ..
            }
        ));
    }

    #[test]
    fn json_has_the_documented_fields() {
        let size = 4;
        let cube = test_map(size);
        let set = median_cut(&cube, 7, SplitMode::Global).unwrap();
        let j = set.to_json();
        assert_eq!(j["n_lights"], 7);
        assert_eq!(j["split"], "global");
        assert_eq!(j["face_size"], size);
        assert_eq!(j["floor_regions"], 0);
        assert_eq!(j["lights"].as_array().unwrap().len(), 7);
        assert_eq!(j["total_power"].as_array().unwrap().len(), 3);
        assert_eq!(j["max_min_energy_ratio"], set.max_min_energy_ratio());
        let l0 = &j["lights"][0];
        assert_eq!(l0["face"], "+x");
        assert_eq!(l0["faces"], serde_json::json!(["+x"]));
        assert_eq!(l0["rect"].as_array().unwrap().len(), 4);
        assert_eq!(l0["direction"].as_array().unwrap().len(), 3);
        assert_eq!(l0["power"].as_array().unwrap().len(), 3);
        assert!(l0["solid_angle"].is_f64() && l0["energy_share"].is_f64());
        // The lights read back (floats up to JSON's decimal round trip).
        let back: Vec<Light> = serde_json::from_value(j["lights"].clone()).unwrap();
        for (b, l) in back.iter().zip(&set.lights) {
            assert_eq!((b.face, &b.faces, b.rect), (l.face, &l.faces, l.rect));
            assert!(rel(b.energy_share, l.energy_share) < SYMMETRIC_REL_TOL);
        }
        // An infinite ratio has no JSON number: null.
        let mut black_face = cube.clone();
        for c in &mut black_face.data[..size * size] {
            *c = Rgb::ZERO;
        }
        let set = median_cut(&black_face, 6, SplitMode::Paper).unwrap();
        let j = set.to_json();
        assert_eq!(j["split"], "paper");
        assert!(j["max_min_energy_ratio"].is_null());
    }

    #[test]
    fn split_mode_names_and_default() {
        assert_eq!(SplitMode::default(), SplitMode::Global);
        assert_eq!(serde_json::to_value(SplitMode::Paper).unwrap(), "paper");
        assert_eq!(
            serde_json::from_value::<SplitMode>("global".into()).unwrap(),
            SplitMode::Global
        );
        assert_eq!(SplitMode::Paper.name(), "paper");
    }
}
