//! Sparse PEM storage: each PEM's pyramid kept only where it can be non-zero (docs/design.md
//! "Numbers worth knowing"; the pyramid of Knuth et al. 2014, §3.2, Fig. 2).
//!
//! PEM `i` is the environment masked to region `i`; every level after that is a shrink and a
//! 5-tap filter, so level `l` is zero outside region `i` grown by the pyramid's reach at that
//! level (2 texels after the first level, then `⌈r/2⌉ + 2`: 3, 4, 4, … texels of the level),
//! across cube edges and corners as the filter's border is gathered. The regions partition the
//! sphere, so at the fine levels the N PEMs together hold about one environment's worth of
//! non-zero texels, whatever N; only the coarse levels, which are small, overlap.
//!
//! # Layout
//!
//! For every region, level and face one **page**: a texel rectangle of that face at that level
//! (possibly empty) that holds every non-zero texel of the PEM there, stored row-major in one
//! shared texel array ([`SparsePems::texels`]). A texel outside its page is exactly zero. A page
//! that covers a whole face is the dense layout of that face, so the coarse levels, where a
//! region's reach covers everything, are dense without a special case. The page index has
//! `6 · levels` entries per region; a lookup finds a texel's page in one step (region, level,
//! face), with no search.
//!
//! Why not a structure shared by all regions? Where only region `i` reaches a texel, `PEM_i`
//! there equals the pyramid of the whole map, which could be shared; but the levels are
//! rounded to half precision per PEM and mix neighbouring regions within the reach, so any
//! structure that gives the dense values must still store one value per (region, texel)
//! wherever two regions overlap. Pages store exactly those plus the rectangles' slack.
//!
//! # The arithmetic
//!
//! The builder runs the dense pyramid's arithmetic (the [module docs](super)) term by term in
//! the same order, reading zero outside the pages of the level below; so every stored texel is
//! bit for bit the dense pyramid's texel, and [`SparsePems::sample`] is bit for bit
//! [`super::Pyramid::sample`] of the dense PEM (tested in this module). The support of level
//! `l + 1` is found from the pages of level `l`: each page's shrunk rectangle grown by the
//! filter's two texels on its own face, and, for pages near a face edge, every output texel
//! within two texels of a border position whose source (through [`super::pad_table`], all
//! three texels of a corner pad) lies in a shrunk page. The computed texels are then trimmed
//! to the rectangle of the non-zero ones.
//!
//! # Cost
//!
//! The build touches each stored texel a bounded number of times (a 2×2 shrink and the
//! 5 + 5 taps, with a border of two texels around each page) and visits the border of each
//! face only for pages within two texels of it: its cost follows the stored texels, about
//! one environment at the fine levels plus a few dozen texels per region at the coarse ones,
//! not N × the environment.

use super::pyramid::{level_count, pad_table, padded_sample_by, texel_weights, PAD};
use super::sample::{seamless_bilinear_taps, trilinear};
use super::{PemError, PyramidSpec, Storage};
use crate::cube::CubeMap;
use crate::Rgb;
use glam::Vec3;
use rayon::prelude::*;

/// Faces of a cube.
const FACES: usize = 6;

/// One page: the texels of one face of one level of one PEM that may be non-zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Page {
    /// Index of the page's first texel (row `y0`, column `x0`) in [`SparsePems::texels`].
    pub offset: u32,
    /// First column, texels of the level.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Columns; 0 for an empty page.
    pub width: u32,
    /// Rows; 0 for an empty page.
    pub height: u32,
}

impl Page {
    /// Whether the page holds no texel.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// Index in [`SparsePems::texels`] of texel `(x, y)` of the face, `None` outside the page.
    pub fn texel_index(&self, x: u32, y: u32) -> Option<usize> {
        let (dx, dy) = (x.wrapping_sub(self.x0), y.wrapping_sub(self.y0));
        (dx < self.width && dy < self.height)
            .then(|| self.offset as usize + (dy * self.width + dx) as usize)
    }

    /// Texels the page holds.
    pub fn texel_count(&self) -> usize {
        (self.width * self.height) as usize
    }
}

/// The PEM pyramids of N regions, stored sparsely ([module docs](self)).
#[derive(Clone, Debug, PartialEq)]
pub struct SparsePems {
    /// Face size of level 0.
    pub face_size: usize,
    /// Levels of every pyramid, [`level_count`]`(face_size)`.
    pub levels: usize,
    /// Number of PEMs.
    pub n_regions: usize,
    /// Pages, `(region · levels + level) · 6 + face`.
    pub pages: Vec<Page>,
    /// The texels of every page, page after page, row-major within a page.
    pub texels: Vec<Rgb>,
}

impl SparsePems {
    /// Index of the page of `region`, `level`, `face` in [`SparsePems::pages`].
    pub fn page_index(&self, region: usize, level: usize, face: usize) -> usize {
        (region * self.levels + level) * FACES + face
    }

    /// Texel `index` ([`CubeMap::index`] order on the faces of `level`) of PEM `region`: its
    /// page's texel, or zero outside the page.
    pub fn texel(&self, region: usize, level: usize, index: usize) -> Rgb {
        let s = self.face_size >> level;
        let n = s * s;
        let (face, rest) = (index / n, index % n);
        let page = &self.pages[self.page_index(region, level, face)];
        match page.texel_index((rest % s) as u32, (rest / s) as u32) {
            Some(i) => self.texels[i],
            None => Rgb::ZERO,
        }
    }

    /// Seamless bilinear value of level `level` of PEM `region` in direction `d`, the twin of
    /// [`super::sample_bilinear_seamless`] on the dense level (same taps, same order).
    pub fn sample_level(&self, region: usize, level: usize, d: Vec3) -> Rgb {
        let mut c = Rgb::ZERO;
        seamless_bilinear_taps(self.face_size >> level, d, |i, w| {
            c += w * self.texel(region, level, i as usize)
        });
        c
    }

    /// Trilinear seamless lookup of PEM `region` at direction `d` and fractional level
    /// `lambda`, exactly as [`super::Pyramid::sample`] of the dense PEM: `lambda` clamped to
    /// `[0, levels − 1]` (NaN reads level 0), bilinear in the two nearest levels, blended.
    pub fn sample(&self, region: usize, d: Vec3, lambda: f32) -> Rgb {
        trilinear(self.levels, lambda, |l| self.sample_level(region, l, d))
    }

    /// The dense pyramid of PEM `region` (zero outside its pages): for tests and reports.
    pub fn to_pyramid(&self, region: usize) -> super::Pyramid {
        let levels = (0..self.levels)
            .map(|l| {
                let s = self.face_size >> l;
                let data = (0..6 * s * s).map(|i| self.texel(region, l, i)).collect();
                CubeMap { size: s, data }
            })
            .collect();
        super::Pyramid { levels }
    }

    /// Texels stored, all PEMs and levels.
    pub fn texel_count(&self) -> usize {
        self.texels.len()
    }

    /// Texels stored at `level`, all PEMs.
    pub fn level_texel_count(&self, level: usize) -> usize {
        (0..self.n_regions)
            .flat_map(|r| (0..FACES).map(move |f| (r, f)))
            .map(|(r, f)| self.pages[self.page_index(r, level, f)].texel_count())
            .sum()
    }

    /// Texels the dense layout of the same set holds: N × 6 × Σ_l (S >> l)².
    pub fn dense_texel_count(&self) -> usize {
        let per: usize = (0..self.levels).map(|l| (self.face_size >> l).pow(2)).sum();
        self.n_regions * FACES * per
    }
}

/// A half-open texel rectangle `[x0, x1) × [y0, y1)` of one face.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Rect {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Rect {
    const EMPTY: Rect = Rect {
        x0: usize::MAX,
        y0: usize::MAX,
        x1: 0,
        y1: 0,
    };

    fn is_empty(&self) -> bool {
        self.x0 >= self.x1 || self.y0 >= self.y1
    }

    fn width(&self) -> usize {
        self.x1.saturating_sub(self.x0)
    }

    fn height(&self) -> usize {
        self.y1.saturating_sub(self.y0)
    }

    fn contains(&self, x: usize, y: usize) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }

    /// Grows the rectangle to hold `other`.
    fn union(&mut self, other: Rect) {
        if other.is_empty() {
            return;
        }
        self.x0 = self.x0.min(other.x0);
        self.y0 = self.y0.min(other.y0);
        self.x1 = self.x1.max(other.x1);
        self.y1 = self.y1.max(other.y1);
    }

    /// The texels within `r` of `(x, y)` (face coordinates, possibly outside), clipped to a
    /// face of `s`.
    fn around(x: i64, y: i64, r: i64, s: usize) -> Rect {
        let s = s as i64;
        let c = |v: i64| v.clamp(0, s) as usize;
        Rect {
            x0: c(x - r),
            y0: c(y - r),
            x1: c(x + r + 1),
            y1: c(y + r + 1),
        }
    }

    /// Within `d` texels of a face edge on faces of `s`.
    fn near_edge(&self, d: usize, s: usize) -> bool {
        self.x0 < d || self.y0 < d || self.x1 + d > s || self.y1 + d > s
    }
}

/// One face of one level of one PEM while it is built: its rectangle and texels (row-major).
#[derive(Clone, Debug)]
struct FacePage {
    rect: Rect,
    data: Vec<Rgb>,
}

impl FacePage {
    const EMPTY: FacePage = FacePage {
        rect: Rect::EMPTY,
        data: Vec::new(),
    };

    fn get(&self, x: usize, y: usize) -> Rgb {
        if self.rect.contains(x, y) {
            self.data[(y - self.rect.y0) * self.rect.width() + x - self.rect.x0]
        } else {
            Rgb::ZERO
        }
    }

    /// The page cut to the rectangle of its non-zero texels (empty if none).
    fn trimmed(self) -> FacePage {
        let r = self.rect;
        let mut t = Rect::EMPTY;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                if self.get(x, y) != Rgb::ZERO {
                    t.union(Rect {
                        x0: x,
                        y0: y,
                        x1: x + 1,
                        y1: y + 1,
                    });
                }
            }
        }
        if t == r {
            return self;
        }
        if t.is_empty() {
            return FacePage::EMPTY;
        }
        let data = (t.y0..t.y1)
            .flat_map(|y| (t.x0..t.x1).map(move |x| (x, y)))
            .map(|(x, y)| self.get(x, y))
            .collect();
        FacePage { rect: t, data }
    }
}

/// The six faces of one level.
type LevelPages = [FacePage; FACES];

/// Value of texel `index` ([`CubeMap::index`] order, faces of `s`) of a level held as pages.
fn level_value(pages: &LevelPages, s: usize, index: usize) -> Rgb {
    let n = s * s;
    let (f, rest) = (index / n, index % n);
    pages[f].get(rest % s, rest / s)
}

/// A border position of a face whose source may carry a neighbour's support into the face:
/// the face, the position in face coordinates (outside the face) and its one or three sources.
struct Border {
    face: usize,
    x: i64,
    y: i64,
    sources: [u32; 3],
    count: usize,
}

/// What every PEM of a level shares: face size, pad table, texel weights, border positions.
struct LevelTables {
    size: usize,
    pad: Vec<u32>,
    weights: Vec<f32>,
    border: Vec<Border>,
    /// Per face, every texel of it that some border position reads: (x, y, index in
    /// `border`), so that a PEM scans only the sources on its own pages' faces.
    sources: [Vec<(usize, usize, usize)>; FACES],
}

impl LevelTables {
    /// The tables of a level of `size`; only the weights for level 0, which is never filtered.
    fn new(size: usize, spec: &PyramidSpec, filtered: bool) -> LevelTables {
        let weights = texel_weights(size, spec.weighting);
        if !filtered {
            return LevelTables {
                size,
                pad: Vec::new(),
                weights,
                border: Vec::new(),
                sources: Default::default(),
            };
        }
        let pad = pad_table(size);
        let p = size + 2 * PAD;
        let inside = |v: usize| (PAD..size + PAD).contains(&v);
        let mut border = Vec::new();
        for face in 0..FACES {
            let table = &pad[face * p * p..(face + 1) * p * p];
            for py in 0..p {
                for px in 0..p {
                    if inside(px) && inside(py) {
                        continue;
                    }
                    let (x, y) = (px as i64 - PAD as i64, py as i64 - PAD as i64);
                    let at = |qx: usize, qy: usize| table[qy * p + qx];
                    let (sources, count) = if inside(px) || inside(py) {
                        ([at(px, py), 0, 0], 1)
                    } else {
                        // A corner pad reads three texels (pyramid::padded_sample_by).
                        let (cx, cy) =
                            (px.clamp(PAD, size + PAD - 1), py.clamp(PAD, size + PAD - 1));
                        ([at(px, py), at(cx, py), at(cx, cy)], 3)
                    };
                    border.push(Border {
                        face,
                        x,
                        y,
                        sources,
                        count,
                    });
                }
            }
        }
        let mut sources: [Vec<(usize, usize, usize)>; FACES] = Default::default();
        let n = size * size;
        for (k, b) in border.iter().enumerate() {
            for &i in &b.sources[..b.count] {
                let (f, rest) = (i as usize / n, i as usize % n);
                sources[f].push((rest % size, rest / size, k));
            }
        }
        LevelTables {
            size,
            pad,
            weights,
            border,
            sources,
        }
    }
}

fn store(v: Rgb, storage: Storage) -> Rgb {
    match storage {
        Storage::F32 => v,
        Storage::F16 => {
            let r = |v: f32| half::f16::from_f32(v).to_f32();
            Rgb::new(r(v.x), r(v.y), r(v.z))
        }
    }
}

/// The 2×2 weighted shrink of `prev` (faces of `2 · s`) on the rectangles that can be
/// non-zero, the dense [`super::shrink`]'s arithmetic in its order.
fn shrink_pages(prev: &LevelPages, prev_tables: &LevelTables) -> LevelPages {
    let sp = prev_tables.size;
    let s = sp / 2;
    let w = &prev_tables.weights;
    std::array::from_fn(|f| {
        let r = prev[f].rect;
        if r.is_empty() {
            return FacePage::EMPTY;
        }
        let rect = Rect {
            x0: r.x0 / 2,
            y0: r.y0 / 2,
            x1: r.x1.div_ceil(2).min(s),
            y1: r.y1.div_ceil(2).min(s),
        };
        let mut data = Vec::with_capacity(rect.width() * rect.height());
        for y in rect.y0..rect.y1 {
            for x in rect.x0..rect.x1 {
                let mut num = Rgb::ZERO;
                let mut den = 0.0f32;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (cx, cy) = (2 * x + dx, 2 * y + dy);
                    let i = cy * sp + cx;
                    num += w[i] * prev[f].get(cx, cy);
                    den += w[i];
                }
                data.push(num / den);
            }
        }
        FacePage { rect, data }
    })
}

/// Level `l + 1` of one PEM from its shrunk level (module docs, "The arithmetic").
fn filter_pages(
    shrunk: &LevelPages,
    tables: &LevelTables,
    taps: &[f32; 5],
    storage: Storage,
) -> LevelPages {
    let s = tables.size;
    // Support: each shrunk page grown by the filter's reach on its face...
    let mut support = [Rect::EMPTY; FACES];
    for (f, page) in shrunk.iter().enumerate() {
        let r = page.rect;
        if !r.is_empty() {
            let grown = Rect {
                x0: r.x0.saturating_sub(PAD),
                y0: r.y0.saturating_sub(PAD),
                x1: (r.x1 + PAD).min(s),
                y1: (r.y1 + PAD).min(s),
            };
            support[f].union(grown);
        }
    }
    // ... and across the edges, where a page lies within the reach of one.
    // A border position is in the support when any of its sources lies on a page: scan the
    // sources on each page's face (a position hit twice adds the same rectangle twice).
    if shrunk
        .iter()
        .any(|p| !p.rect.is_empty() && p.rect.near_edge(PAD, s))
    {
        for (f, page) in shrunk.iter().enumerate() {
            if page.rect.is_empty() {
                continue;
            }
            for &(x, y, k) in &tables.sources[f] {
                if page.rect.contains(x, y) {
                    let b = &tables.border[k];
                    support[b.face].union(Rect::around(b.x, b.y, PAD as i64, s));
                }
            }
        }
    }

    let p = s + 2 * PAD;
    let value = |i: usize| level_value(shrunk, s, i);
    std::array::from_fn(|f| {
        let r = support[f];
        if r.is_empty() {
            return FacePage::EMPTY;
        }
        let table = &tables.pad[f * p * p..(f + 1) * p * p];
        let (w, h) = (r.width(), r.height());
        let pw = w + 2 * PAD;
        // Padded window: padded columns x0 .. x1 + 4, rows y0 .. y1 + 4.
        let mut padded = Vec::with_capacity(pw * (h + 2 * PAD));
        let inside = |v: usize| (PAD..s + PAD).contains(&v);
        for py in r.y0..r.y1 + 2 * PAD {
            for px in r.x0..r.x1 + 2 * PAD {
                padded.push(if inside(px) && inside(py) {
                    // Inside the face the pad table maps a texel to itself: read this page
                    // directly (the same value and weight as through the table).
                    let (x, y) = (px - PAD, py - PAD);
                    (shrunk[f].get(x, y), tables.weights[y * s + x])
                } else {
                    padded_sample_by(value, s, table, &tables.weights, (px, py))
                });
            }
        }
        let mut rows = Vec::with_capacity(w * (h + 2 * PAD));
        for row in 0..h + 2 * PAD {
            for x in 0..w {
                let mut sum = Rgb::ZERO;
                let mut wsum = 0.0f32;
                for (k, &t) in taps.iter().enumerate() {
                    let (c, omega) = padded[row * pw + x + k];
                    let wk = t * omega;
                    sum += wk * c;
                    wsum += wk;
                }
                rows.push((sum, wsum));
            }
        }
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let mut num = Rgb::ZERO;
                let mut den = 0.0f32;
                for (k, &t) in taps.iter().enumerate() {
                    let (c, omega) = rows[(y + k) * w + x];
                    num += t * c;
                    den += t * omega;
                }
                data.push(store(num / den, storage));
            }
        }
        FacePage { rect: r, data }.trimmed()
    })
}

/// Every level of PEM `region`, from its level-0 rectangles `bbox` (one per face).
#[allow(clippy::too_many_arguments)]
fn build_region(
    region: u32,
    cube: &CubeMap,
    region_map: &[u32],
    bbox: &[Rect],
    scale: f32,
    spec: &PyramidSpec,
    tables: &[LevelTables],
) -> Vec<LevelPages> {
    let s = cube.size;
    let level0: LevelPages = std::array::from_fn(|f| {
        let r = bbox[f];
        if r.is_empty() {
            return FacePage::EMPTY;
        }
        let mut data = Vec::with_capacity(r.width() * r.height());
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let i = f * s * s + y * s + x;
                let c = if region_map[i] == region {
                    cube.data[i] * scale
                } else {
                    Rgb::ZERO
                };
                data.push(store(c, spec.storage));
            }
        }
        FacePage { rect: r, data }
    });
    let mut levels = vec![level0];
    for l in 1..tables.len() {
        let shrunk = shrink_pages(&levels[l - 1], &tables[l - 1]);
        let taps = spec.taps.for_face_size(tables[l].size);
        let next = filter_pages(&shrunk, &tables[l], &taps, spec.storage);
        levels.push(next);
    }
    levels
}

/// The sparse PEMs of all `n_regions` regions of `region_map` (one region per texel of
/// `cube`, [`CubeMap::index`] order), bit for bit the dense [`super::build_pems`]'s levels.
/// Errors as [`super::check_region_map`]; the face size should be a power of two
/// ([`super::check_face_size`]).
pub fn build_sparse_pems(
    cube: &CubeMap,
    region_map: &[u32],
    n_regions: usize,
    spec: &PyramidSpec,
) -> Result<SparsePems, PemError> {
    build_sparse_pems_scaled(cube, region_map, n_regions, spec, &[])
}

/// [`build_sparse_pems`] with PEM `i`'s level 0 multiplied by `scales[i]` (all 1 when
/// `scales` is empty), as a half-float store needs for suns beyond 65504; with powers of two
/// the result is exactly the scaled pyramid (scaling commutes with every step).
pub fn build_sparse_pems_scaled(
    cube: &CubeMap,
    region_map: &[u32],
    n_regions: usize,
    spec: &PyramidSpec,
    scales: &[f32],
) -> Result<SparsePems, PemError> {
    super::check_region_map(cube, region_map, n_regions)?;
    let s = cube.size;
    let levels = level_count(s);
    let tables: Vec<LevelTables> = (0..levels)
        .into_par_iter()
        .map(|l| LevelTables::new(s >> l, spec, l > 0))
        .collect();
    // Level-0 rectangles: one pass over the region map, whatever N.
    let mut bbox = vec![Rect::EMPTY; n_regions * FACES];
    for (i, &r) in region_map.iter().enumerate() {
        let (f, rest) = (i / (s * s), i % (s * s));
        let (x, y) = (rest % s, rest / s);
        bbox[r as usize * FACES + f].union(Rect {
            x0: x,
            y0: y,
            x1: x + 1,
            y1: y + 1,
        });
    }
    let built: Vec<Vec<LevelPages>> = (0..n_regions)
        .into_par_iter()
        .map(|r| {
            let scale = scales.get(r).copied().unwrap_or(1.0);
            build_region(
                r as u32,
                cube,
                region_map,
                &bbox[r * FACES..(r + 1) * FACES],
                scale,
                spec,
                &tables,
            )
        })
        .collect();
    let total: usize = built.iter().flatten().flatten().map(|p| p.data.len()).sum();
    let mut texels = Vec::with_capacity(total);
    let mut pages = Vec::with_capacity(n_regions * levels * FACES);
    for page in built.into_iter().flatten().flatten() {
        let r = page.rect;
        pages.push(if r.is_empty() {
            Page {
                offset: texels.len() as u32,
                ..Page::default()
            }
        } else {
            Page {
                offset: texels.len() as u32,
                x0: r.x0 as u32,
                y0: r.y0 as u32,
                width: r.width() as u32,
                height: r.height() as u32,
            }
        });
        texels.extend(page.data);
    }
    Ok(SparsePems {
        face_size: s,
        levels,
        n_regions,
        pages,
        texels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::Face;
    use crate::median_cut::{median_cut, SplitMode};
    use crate::pem::{build_pems, FilterKind, Weighting};

    fn spec(filter: &FilterKind, weighting: Weighting, storage: Storage) -> PyramidSpec {
        PyramidSpec {
            taps: filter.taps(),
            weighting,
            storage,
        }
    }

    /// A cube with structure everywhere, values ≤ 20 (half-float safe).
    fn busy_cube(size: usize) -> CubeMap {
        CubeMap::from_fn(size, |f, x, y| {
            let k = (f.index() * 131 + x * 17 + y * 29) % 23;
            Rgb::new(
                0.1 + k as f32,
                0.5 + (k % 5) as f32,
                20.0 / (1.0 + k as f32),
            )
        })
    }

    /// Irregular regions: several pieces on several faces each, some at cube corners, some a
    /// single texel, one that is empty.
    fn irregular_map(size: usize, n: u32) -> Vec<u32> {
        let mut map = Vec::with_capacity(6 * size * size);
        for f in 0..6 {
            for y in 0..size {
                for x in 0..size {
                    let r = ((f * 7 + x / 3 * 5 + y / 5 * 3) as u32) % (n - 1);
                    map.push(r);
                }
            }
        }
        // Single texels at a cube corner and next to an edge.
        map[0] = n - 2;
        map[size - 1] = n - 3;
        map
    }

    /// Directions on and around every face edge and cube corner, at texel centres and
    /// between them, plus a spread over the sphere.
    fn probe_directions(size: usize) -> Vec<Vec3> {
        let mut out = Vec::new();
        let ticks = [
            -1.0f32, -0.999, -0.97, -0.5, -0.13, 0.0, 0.31, 0.77, 0.99, 1.0,
        ];
        for face in Face::ALL {
            for &a in &ticks {
                for &b in &ticks {
                    out.push(face.direction(a, b).normalize());
                }
            }
            for i in 0..size {
                let a = 2.0 * (i as f32 + 0.5) / size as f32 - 1.0;
                out.push(face.direction(a, 1.0).normalize());
                out.push(face.direction(-1.0, a).normalize());
            }
        }
        for i in 0..200 {
            let t = i as f32 * 0.618_034;
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 200.0;
            let r = (1.0 - z * z).sqrt();
            out.push(Vec3::new(
                r * (t * std::f32::consts::TAU).cos(),
                z,
                r * (t * std::f32::consts::TAU).sin(),
            ));
        }
        out
    }

    /// Sparse and dense agree exactly: every texel of every level, and every lookup
    /// (same arithmetic in the same order, so no tolerance: bit equality).
    fn assert_parity(cube: &CubeMap, map: &[u32], n: usize, spec: &PyramidSpec) {
        let dense = build_pems(cube, map, n, spec);
        let sparse = build_sparse_pems(cube, map, n, spec).unwrap();
        assert_eq!(sparse.levels, dense[0].levels.len());
        for (r, pyramid) in dense.iter().enumerate() {
            let back = sparse.to_pyramid(r);
            for (l, (a, b)) in pyramid.levels.iter().zip(&back.levels).enumerate() {
                for (i, (x, y)) in a.data.iter().zip(&b.data).enumerate() {
                    assert_eq!(
                        x.to_array().map(f32::to_bits),
                        y.to_array().map(f32::to_bits),
                        "region {r} level {l} texel {i}: dense {x} sparse {y}"
                    );
                }
            }
            let last = (sparse.levels - 1) as f32;
            for d in probe_directions(cube.size) {
                for lambda in [0.0, 0.5, 1.0, 1.37, 2.0, last - 0.25, last, last + 1.0] {
                    let (a, b) = (pyramid.sample(d, lambda), sparse.sample(r, d, lambda));
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        b.to_array().map(f32::to_bits),
                        "region {r} at {d} level {lambda}: dense {a} sparse {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn sparse_equals_dense_for_median_cut_regions() {
        let cube = crate::env::default_environment(16);
        let lights = median_cut(&cube, 24, SplitMode::Global).unwrap();
        let map = lights.region_map();
        for (filter, weighting, storage) in [
            (FilterKind::SqrtCos, Weighting::SolidAngle, Storage::F16),
            (FilterKind::Fitted, Weighting::SolidAngle, Storage::F32),
            (FilterKind::Box, Weighting::Uniform, Storage::F32),
        ] {
            assert_parity(&cube, &map, 24, &spec(&filter, weighting, storage));
        }
    }

    #[test]
    fn sparse_equals_dense_for_irregular_regions_across_edges_and_corners() {
        let cube = busy_cube(16);
        let n = 9;
        let map = irregular_map(16, n as u32);
        assert_parity(
            &cube,
            &map,
            n,
            &spec(&FilterKind::SqrtCos, Weighting::SolidAngle, Storage::F16),
        );
        // Faces of one and two texels past level 0 from the start.
        let small = busy_cube(4);
        let map = irregular_map(4, 5);
        assert_parity(
            &small,
            &map,
            5,
            &spec(&FilterKind::Box, Weighting::Uniform, Storage::F32),
        );
    }

    /// Memory follows the environment: 96 regions of a 64² cube store less than three
    /// pyramids' worth of texels, where the dense layout stores 96.
    #[test]
    fn many_regions_store_about_one_environment() {
        // Three full pyramids of the cube: the bound the design aims at.
        const MAX_PYRAMIDS: f64 = 3.0;
        let cube = crate::env::default_environment(64);
        let n = 96;
        let lights = median_cut(&cube, n, SplitMode::Global).unwrap();
        let sparse = build_sparse_pems(
            &cube,
            &lights.region_map(),
            n,
            &spec(&FilterKind::SqrtCos, Weighting::SolidAngle, Storage::F16),
        )
        .unwrap();
        let one = sparse.dense_texel_count() as f64 / n as f64;
        let ratio = sparse.texel_count() as f64 / one;
        assert!(ratio <= MAX_PYRAMIDS, "{ratio} pyramids");
        // The whole level 0 is stored once (the regions partition the cube).
        assert_eq!(sparse.level_texel_count(0), 6 * 64 * 64);
    }

    /// A region with no texel stores nothing and reads black everywhere.
    #[test]
    fn an_empty_region_stores_nothing() {
        let cube = busy_cube(8);
        let map = vec![0u32; 6 * 64];
        let s = build_sparse_pems(
            &cube,
            &map,
            2,
            &spec(&FilterKind::SqrtCos, Weighting::SolidAngle, Storage::F32),
        )
        .unwrap();
        for l in 0..s.levels {
            for f in 0..6 {
                assert!(s.pages[s.page_index(1, l, f)].is_empty());
            }
        }
        assert_eq!(s.sample(1, Vec3::X, 1.5), Rgb::ZERO);
        assert!(build_sparse_pems(
            &cube,
            &map[1..],
            2,
            &spec(&FilterKind::Box, Weighting::Uniform, Storage::F32)
        )
        .is_err());
    }

    /// Scaling by a power of two commutes with the build.
    #[test]
    fn scaled_build_is_the_scaled_pyramid() {
        let cube = busy_cube(8);
        let map = irregular_map(8, 4);
        let sp = spec(&FilterKind::SqrtCos, Weighting::SolidAngle, Storage::F16);
        let plain = build_sparse_pems(&cube, &map, 4, &sp).unwrap();
        let scaled =
            build_sparse_pems_scaled(&cube, &map, 4, &sp, &[4.0, 0.5, 1.0, 256.0]).unwrap();
        assert_eq!(plain.pages, scaled.pages);
        for (i, (a, b)) in plain.texels.iter().zip(&scaled.texels).enumerate() {
            let r = (0..4)
                .find(|&r| {
                    (0..plain.levels * 6).any(|k| {
                        let p = plain.pages[r * plain.levels * 6 + k];
                        (p.offset as usize..p.offset as usize + p.texel_count()).contains(&i)
                    })
                })
                .unwrap();
            let s = [4.0, 0.5, 1.0, 256.0][r];
            assert_eq!(*a * s, *b, "texel {i} of region {r}");
        }
    }
}
