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
//! not N × the environment. Where the constant per page would dominate it is kept small:
//!
//! * level 0 is cut from the environment in one pass over the cube in memory order (a face
//!   per task), whatever N, rather than region by region;
//! * the border positions of each level are decoded once (their source texels and weights),
//!   and which border positions read each texel is indexed, so a page near an edge visits
//!   only its own texels within two texels of the edge;
//! * the sums `Σ w c` and `Σ w` run as one four-wide vector `(c, 1)`: the same products and
//!   sums per channel as the dense filter's, so still bit for bit;
//! * on faces of at most [`DENSE_FACE`] texels a PEM covers nearly every face, and there the
//!   level is computed on whole faces ([`filter_dense`], the dense arithmetic, zero outside
//!   the reach exactly) and then trimmed to its pages;
//! * the texels stay in their pages ([`SparseBuild`]) until the caller puts them where they
//!   go, so the GPU upload packs them region by region in parallel instead of copying one
//!   array of all texels first.

use super::pyramid::{level_count, pad_table, texel_weights, PAD};
use super::sample::{seamless_bilinear_taps, trilinear};
use super::{PemError, PyramidSpec, Storage};
use crate::cube::CubeMap;
use crate::Rgb;
use glam::{Vec3, Vec4};
use rayon::prelude::*;

/// Faces of a cube.
const FACES: usize = 6;

/// Largest face size of the levels built on whole faces ([`filter_dense`]): below it a PEM
/// covers most of every face and the page bookkeeping costs more than the texels it skips.
const DENSE_FACE: usize = 2;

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
        level_texel_count(&self.pages, self.levels, level)
    }

    /// Texels the dense layout of the same set holds: N × 6 × Σ_l (S >> l)².
    pub fn dense_texel_count(&self) -> usize {
        let per: usize = (0..self.levels).map(|l| (self.face_size >> l).pow(2)).sum();
        self.n_regions * FACES * per
    }
}

/// Texels stored at `level` by `pages` (6 per region and level, in [`SparsePems::pages`]'s
/// order, `levels` levels a region).
fn level_texel_count(pages: &[Page], levels: usize, level: usize) -> usize {
    pages
        .chunks_exact(FACES)
        .skip(level)
        .step_by(levels)
        .flatten()
        .map(Page::texel_count)
        .sum()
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

    /// Appends texels `xs` of row `y` as `(c, 1)`, zero outside the page.
    fn row_into(&self, y: usize, xs: std::ops::Range<usize>, out: &mut Vec<Vec4>) {
        let r = self.rect;
        if !(r.y0..r.y1).contains(&y) {
            out.extend(xs.map(|_| Vec4::W));
            return;
        }
        let (a, b) = (xs.start.clamp(r.x0, r.x1), xs.end.clamp(r.x0, r.x1));
        out.extend((xs.start..a).map(|_| Vec4::W));
        let line = &self.data[(y - r.y0) * r.width()..][a - r.x0..b - r.x0];
        out.extend(line.iter().map(|c| c.extend(1.0)));
        out.extend((b..xs.end).map(|_| Vec4::W));
    }

    /// The page cut to the rectangle of its non-zero texels (empty if none).
    fn trimmed(self) -> FacePage {
        let r = self.rect;
        let w = r.width();
        let mut t = Rect::EMPTY;
        for (dy, row) in self.data.chunks_exact(w.max(1)).enumerate() {
            let first = row.iter().position(|&c| c != Rgb::ZERO);
            if let Some(first) = first {
                let last = row.iter().rposition(|&c| c != Rgb::ZERO).unwrap_or(first);
                t.union(Rect {
                    x0: r.x0 + first,
                    y0: r.y0 + dy,
                    x1: r.x0 + last + 1,
                    y1: r.y0 + dy + 1,
                });
            }
        }
        if t == r {
            return self;
        }
        if t.is_empty() {
            return FacePage::EMPTY;
        }
        let mut data = Vec::with_capacity(t.width() * t.height());
        for y in t.y0..t.y1 {
            let start = (y - r.y0) * w + t.x0 - r.x0;
            data.extend_from_slice(&self.data[start..start + t.width()]);
        }
        FacePage { rect: t, data }
    }
}

/// The six faces of one level.
type LevelPages = [FacePage; FACES];

/// A texel of a level: face, column, row.
#[derive(Clone, Copy, Debug, Default)]
struct Texel {
    face: usize,
    x: usize,
    y: usize,
}

impl Texel {
    /// The texel of index `i` ([`CubeMap::index`] order) on faces of `s`.
    fn of_index(i: usize, s: usize) -> Texel {
        let (face, rest) = (i / (s * s), i % (s * s));
        Texel {
            face,
            x: rest % s,
            y: rest / s,
        }
    }

    /// Its value in a level held as pages.
    fn value(self, pages: &LevelPages) -> Rgb {
        pages[self.face].get(self.x, self.y)
    }
}

/// A padded position outside its face ([`super::pad_table`]'s border): where it is and what
/// the filter reads there, decoded once per level. An edge pad reads one texel of the
/// neighbouring face with that texel's weight; a corner pad reads the mean of three texels,
/// `c = Σ ω_i c_i / Σ ω_i`, `ω = Σ ω_i / 3` (the dense filter's `padded_sample`, in its order).
struct Border {
    /// Face of the padded position.
    face: usize,
    /// Column in face coordinates (outside the face: −2, −1, S or S + 1 on some axis).
    x: i64,
    /// Row in face coordinates.
    y: i64,
    /// The texels read: one for an edge pad, three for a corner pad.
    sources: [Texel; 3],
    /// Their weights ω.
    weights: [f32; 3],
    /// 1 or 3.
    count: usize,
    /// A corner pad's `Σ ω_i`, summed in source order as the dense filter sums it.
    weight_sum: f32,
}

impl Border {
    /// The value and weight the filter reads here from a level whose texels are `value(t)`.
    fn read(&self, value: impl Fn(Texel) -> Rgb) -> (Rgb, f32) {
        if self.count == 1 {
            return (value(self.sources[0]), self.weights[0]);
        }
        let mut num = Rgb::ZERO;
        for (&t, &w) in self.sources.iter().zip(&self.weights) {
            num += w * value(t);
        }
        (num / self.weight_sum, self.weight_sum / 3.0)
    }
}

/// What every PEM of a level shares: face size, texel weights, the border positions decoded,
/// and which border positions read each texel.
struct LevelTables {
    size: usize,
    weights: Vec<f32>,
    border: Vec<Border>,
    /// Per face and padded position (`(face · p + py) · p + px`, `p = S + 4`), the index in
    /// `border`; `u32::MAX` inside the face.
    border_at: Vec<u32>,
    /// `readers[readers_start[i] .. readers_start[i + 1]]`: the border positions that read
    /// texel `i` ([`CubeMap::index`] order), so that a page finds the neighbours it reaches
    /// from its own texels near the face edges (every source lies within [`PAD`] texels of
    /// an edge).
    readers_start: Vec<u32>,
    readers: Vec<u32>,
}

impl LevelTables {
    /// The tables of a level of `size`; only the weights for level 0, which is never filtered.
    fn new(size: usize, spec: &PyramidSpec, filtered: bool) -> LevelTables {
        let weights = texel_weights(size, spec.weighting);
        if !filtered {
            return LevelTables {
                size,
                weights,
                border: Vec::new(),
                border_at: Vec::new(),
                readers_start: Vec::new(),
                readers: Vec::new(),
            };
        }
        let pad = pad_table(size);
        let p = size + 2 * PAD;
        let n = size * size;
        let inside = |v: usize| (PAD..size + PAD).contains(&v);
        let mut border = Vec::new();
        let mut border_at = vec![u32::MAX; FACES * p * p];
        for face in 0..FACES {
            let table = &pad[face * p * p..(face + 1) * p * p];
            for py in 0..p {
                for px in 0..p {
                    if inside(px) && inside(py) {
                        continue;
                    }
                    let at = |qx: usize, qy: usize| table[qy * p + qx] as usize;
                    let (indices, count) = if inside(px) || inside(py) {
                        ([at(px, py), 0, 0], 1)
                    } else {
                        // A corner pad reads three texels (pyramid::padded_sample).
                        let (cx, cy) =
                            (px.clamp(PAD, size + PAD - 1), py.clamp(PAD, size + PAD - 1));
                        ([at(px, py), at(cx, py), at(cx, cy)], 3)
                    };
                    let w = |k: usize| {
                        if k < count {
                            weights[indices[k] % n]
                        } else {
                            0.0
                        }
                    };
                    let mut weight_sum = 0.0f32;
                    for k in 0..count {
                        weight_sum += w(k);
                    }
                    border_at[(face * p + py) * p + px] = border.len() as u32;
                    border.push(Border {
                        face,
                        x: px as i64 - PAD as i64,
                        y: py as i64 - PAD as i64,
                        sources: indices.map(|i| Texel::of_index(i, size)),
                        weights: [w(0), w(1), w(2)],
                        count,
                        weight_sum,
                    });
                }
            }
        }
        // Readers of each texel, by counting (a CSR index).
        let mut readers_start = vec![0u32; FACES * n + 1];
        for b in &border {
            for t in &b.sources[..b.count] {
                debug_assert!(
                    near_edge(t.x, t.y, size),
                    "a border source far from the edge"
                );
                readers_start[t.face * n + t.y * size + t.x + 1] += 1;
            }
        }
        for i in 0..FACES * n {
            readers_start[i + 1] += readers_start[i];
        }
        let mut fill = readers_start.clone();
        let mut readers = vec![0u32; readers_start[FACES * n] as usize];
        for (k, b) in border.iter().enumerate() {
            for t in &b.sources[..b.count] {
                let slot = &mut fill[t.face * n + t.y * size + t.x];
                readers[*slot as usize] = k as u32;
                *slot += 1;
            }
        }
        LevelTables {
            size,
            weights,
            border,
            border_at,
            readers_start,
            readers,
        }
    }
}

/// Whether texel `(x, y)` of a face of `s` lies within [`PAD`] texels of an edge.
fn near_edge(x: usize, y: usize, s: usize) -> bool {
    x < PAD || y < PAD || x + PAD >= s || y + PAD >= s
}

/// Rounds `data` to the storage precision in place (the dense pyramid's per-channel
/// `half::f16::from_f32(v).to_f32()`, converted a slice at a time), using `scratch`.
fn store_all(data: &mut [Rgb], storage: Storage, scratch: &mut Vec<half::f16>) {
    if let Storage::F16 = storage {
        use half::slice::HalfFloatSliceExt;
        let flat: &mut [f32] = bytemuck::cast_slice_mut(data);
        scratch.clear();
        scratch.resize(flat.len(), half::f16::ZERO);
        scratch.convert_from_f32_slice(flat);
        scratch.convert_to_f32_slice(flat);
    }
}

/// Buffers one region's build reuses from page to page.
#[derive(Default)]
struct Scratch {
    /// The padded window's values, `(c, 1)`.
    padded: Vec<Vec4>,
    /// The padded window's weights ω.
    padded_w: Vec<f32>,
    /// The row pass: `(R, W)`.
    rows: Vec<Vec4>,
    /// A level shrunk on whole faces ([`filter_dense`]).
    dense: Vec<Rgb>,
    half: Vec<half::f16>,
}

/// The 2×2 weighted shrink of `prev` (faces of `2 · s`) on the rectangles that can be
/// non-zero, the dense [`super::shrink`]'s arithmetic in its order.
fn shrink_pages(prev: &LevelPages, prev_tables: &LevelTables, scratch: &mut Scratch) -> LevelPages {
    let sp = prev_tables.size;
    let s = sp / 2;
    let w = &prev_tables.weights;
    // The two source rows of an output row, in buffers the filter reuses afterwards.
    let (top, bottom) = (&mut scratch.padded, &mut scratch.rows);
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
        let xs = 2 * rect.x0..2 * rect.x1;
        for y in rect.y0..rect.y1 {
            // The two source rows as `(c, 1)` (zero outside the page) and their weights.
            top.clear();
            bottom.clear();
            prev[f].row_into(2 * y, xs.clone(), top);
            prev[f].row_into(2 * y + 1, xs.clone(), bottom);
            let (w0, w1) = (
                &w[2 * y * sp..][xs.clone()],
                &w[(2 * y + 1) * sp..][xs.clone()],
            );
            for x in 0..rect.width() {
                // (Σ ω c, Σ ω) in one vector, the 2×2 block in the dense shrink's order: the
                // same products and sums per channel.
                let (i, j) = (2 * x, 2 * x + 1);
                let mut acc = Vec4::ZERO;
                acc += w0[i] * top[i];
                acc += w0[j] * top[j];
                acc += w1[i] * bottom[i];
                acc += w1[j] * bottom[j];
                data.push((acc / acc.w).truncate());
            }
        }
        FacePage { rect, data }
    })
}

/// The rectangles of level `l + 1` that can be non-zero, from the shrunk level `l + 1`
/// (module docs, "The arithmetic"): each shrunk page grown by the filter's reach on its face,
/// and, from its texels within reach of an edge, the border positions that read them.
fn support(shrunk: &LevelPages, tables: &LevelTables) -> [Rect; FACES] {
    let s = tables.size;
    let n = s * s;
    let mut support = [Rect::EMPTY; FACES];
    for (f, page) in shrunk.iter().enumerate() {
        let r = page.rect;
        if r.is_empty() {
            continue;
        }
        support[f].union(Rect {
            x0: r.x0.saturating_sub(PAD),
            y0: r.y0.saturating_sub(PAD),
            x1: (r.x1 + PAD).min(s),
            y1: (r.y1 + PAD).min(s),
        });
        if !r.near_edge(PAD, s) {
            continue;
        }
        // The page's texels within PAD of an edge: whole rows near the top and bottom, the
        // first and last PAD columns of the rows between.
        let mut reach = |x: usize, y: usize| {
            let i = f * n + y * s + x;
            let (a, b) = (tables.readers_start[i], tables.readers_start[i + 1]);
            for &k in &tables.readers[a as usize..b as usize] {
                let b = &tables.border[k as usize];
                support[b.face].union(Rect::around(b.x, b.y, PAD as i64, s));
            }
        };
        for y in r.y0..r.y1 {
            if y < PAD || y + PAD >= s {
                (r.x0..r.x1).for_each(|x| reach(x, y));
            } else {
                (r.x0..r.x1.min(PAD)).for_each(|x| reach(x, y));
                (r.x0.max(s - PAD)..r.x1).for_each(|x| reach(x, y));
            }
        }
    }
    support
}

/// Level `l + 1` of one PEM from its shrunk level (module docs, "The arithmetic").
fn filter_pages(
    shrunk: &LevelPages,
    tables: &LevelTables,
    taps: &[f32; 5],
    storage: Storage,
    scratch: &mut Scratch,
) -> LevelPages {
    let support = support(shrunk, tables);
    std::array::from_fn(|f| {
        let r = support[f];
        if r.is_empty() {
            return FacePage::EMPTY;
        }
        let (w, h) = (r.width(), r.height());
        let page = &shrunk[f];
        gather(
            f,
            r,
            tables,
            |t| t.value(shrunk),
            |y, xs, out| page.row_into(y, xs, out),
            &mut scratch.padded,
            &mut scratch.padded_w,
        );
        let mut data = Vec::with_capacity(w * h);
        separable(
            &scratch.padded,
            &scratch.padded_w,
            (w, h),
            taps,
            &mut scratch.rows,
            &mut data,
        );
        store_all(&mut data, storage, &mut scratch.half);
        FacePage { rect: r, data }.trimmed()
    })
}

/// The padded window of output rectangle `r` of face `f` (padded columns `x0 .. x1 + 4`,
/// rows `y0 .. y1 + 4`) into `padded` and `padded_w`: values as `(c, 1)`, so that one vector
/// sum carries `Σ w c` and `Σ w`, and weights ω. The level's texels are read through `value`
/// at the border and a row at a time inside the face, `row(y, xs, out)` appending texels
/// `xs` of row `y` of face `f` as `(c, 1)`.
fn gather(
    f: usize,
    r: Rect,
    tables: &LevelTables,
    value: impl Fn(Texel) -> Rgb,
    row: impl Fn(usize, std::ops::Range<usize>, &mut Vec<Vec4>),
    padded: &mut Vec<Vec4>,
    padded_w: &mut Vec<f32>,
) {
    let s = tables.size;
    let p = s + 2 * PAD;
    padded.clear();
    padded_w.clear();
    let (a, b) = (r.x0, r.x1 + 2 * PAD);
    // Padded columns inside the face: a .. b clipped to PAD .. S + PAD.
    let (ia, ib) = (a.clamp(PAD, s + PAD), b.clamp(PAD, s + PAD));
    let border = |px: usize, py: usize, padded: &mut Vec<Vec4>, padded_w: &mut Vec<f32>| {
        let (c, omega) =
            tables.border[tables.border_at[(f * p + py) * p + px] as usize].read(&value);
        padded.push(c.extend(1.0));
        padded_w.push(omega);
    };
    for py in r.y0..r.y1 + 2 * PAD {
        if !(PAD..s + PAD).contains(&py) {
            (a..b).for_each(|px| border(px, py, padded, padded_w));
            continue;
        }
        let y = py - PAD;
        (a..ia).for_each(|px| border(px, py, padded, padded_w));
        // Inside the face the pad table maps a texel to itself.
        row(y, ia - PAD..ib - PAD, padded);
        padded_w.extend_from_slice(&tables.weights[y * s + ia - PAD..y * s + ib - PAD]);
        (ib..b).for_each(|px| border(px, py, padded, padded_w));
    }
}

/// The row and column passes of the filter on a padded window of `w × h` outputs (values
/// `(c, 1)` and weights ω, `(w + 4) × (h + 4)`, row-major), appended to `out` row-major: the
/// dense filter's sums per channel in its order, with `(Σ w c, Σ w)` carried in one vector.
fn separable(
    padded: &[Vec4],
    padded_w: &[f32],
    (w, h): (usize, usize),
    taps: &[f32; 5],
    rows: &mut Vec<Vec4>,
    out: &mut Vec<Rgb>,
) {
    let pw = w + 2 * PAD;
    rows.clear();
    for row in 0..h + 2 * PAD {
        let (cs, ws) = (
            &padded[row * pw..(row + 1) * pw],
            &padded_w[row * pw..(row + 1) * pw],
        );
        for x in 0..w {
            let mut acc = Vec4::ZERO;
            for (k, &t) in taps.iter().enumerate() {
                acc += (t * ws[x + k]) * cs[x + k];
            }
            rows.push(acc);
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = Vec4::ZERO;
            for (k, &t) in taps.iter().enumerate() {
                acc += t * rows[(y + k) * w + x];
            }
            out.push((acc / acc.w).truncate());
        }
    }
}

/// Level `l + 1` of one PEM computed on whole faces, from its level `l` as pages: the
/// dense pyramid's shrink and filter of the masked cube, with no page bookkeeping (module
/// docs, "Cost"). Outside the PEM's reach every sum is zero, so the result is zero there
/// exactly, and trimming each face gives the same pages as [`filter_pages`].
fn filter_dense(
    prev: &LevelPages,
    prev_tables: &LevelTables,
    tables: &LevelTables,
    taps: &[f32; 5],
    storage: Storage,
    scratch: &mut Scratch,
) -> LevelPages {
    let s = tables.size;
    let n = s * s;
    let sp = prev_tables.size;
    let wp = &prev_tables.weights;
    let Scratch {
        padded,
        padded_w,
        rows,
        dense: level,
        half,
    } = scratch;
    // Shrink (the dense shrink's sums; zero where the block is outside the page).
    level.clear();
    for page in prev {
        for y in 0..s {
            for x in 0..s {
                let mut acc = Vec4::ZERO;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (cx, cy) = (2 * x + dx, 2 * y + dy);
                    acc += wp[cy * sp + cx] * page.get(cx, cy).extend(1.0);
                }
                level.push((acc / acc.w).truncate());
            }
        }
    }
    let whole = Rect {
        x0: 0,
        y0: 0,
        x1: s,
        y1: s,
    };
    let value = |t: Texel| level[t.face * n + t.y * s + t.x];
    std::array::from_fn(|f| {
        let face = &level[f * n..(f + 1) * n];
        let row = |y: usize, xs: std::ops::Range<usize>, out: &mut Vec<Vec4>| {
            out.extend(face[y * s..][xs].iter().map(|c| c.extend(1.0)));
        };
        gather(f, whole, tables, value, row, padded, padded_w);
        let mut data = Vec::with_capacity(n);
        separable(padded, padded_w, (s, s), taps, rows, &mut data);
        store_all(&mut data, storage, half);
        FacePage { rect: whole, data }.trimmed()
    })
}

/// Level 0 of every PEM: the environment cut to each region's rectangles (`bbox`, region
/// after region, one per face), multiplied by the region's scale, zero where the rectangle
/// holds texels of other regions, rounded to the storage. One pass over the cube in memory
/// order, a face per task, so that reading the environment costs the same whatever N.
fn level0_pages(
    cube: &CubeMap,
    region_map: &[u32],
    n_regions: usize,
    bbox: &[Rect],
    scales: &[f32],
    storage: Storage,
) -> Vec<LevelPages> {
    let s = cube.size;
    let n = s * s;
    let per_face: Vec<Vec<FacePage>> = (0..FACES)
        .into_par_iter()
        .map(|f| {
            let mut pages: Vec<FacePage> = (0..n_regions)
                .map(|r| {
                    let rect = bbox[r * FACES + f];
                    if rect.is_empty() {
                        return FacePage::EMPTY;
                    }
                    let data = vec![Rgb::ZERO; rect.width() * rect.height()];
                    FacePage { rect, data }
                })
                .collect();
            for y in 0..s {
                for x in 0..s {
                    let i = f * n + y * s + x;
                    let r = region_map[i] as usize;
                    let scale = scales.get(r).copied().unwrap_or(1.0);
                    let page = &mut pages[r];
                    let k = (y - page.rect.y0) * page.rect.width() + x - page.rect.x0;
                    page.data[k] = cube.data[i] * scale;
                }
            }
            let mut half = Vec::new();
            for page in &mut pages {
                store_all(&mut page.data, storage, &mut half);
            }
            pages
        })
        .collect();
    let mut faces: Vec<_> = per_face.into_iter().map(Vec::into_iter).collect();
    (0..n_regions)
        .map(|_| std::array::from_fn(|f| faces[f].next().unwrap_or(FacePage::EMPTY)))
        .collect()
}

/// Every level of one PEM from its level 0.
fn build_region(level0: LevelPages, spec: &PyramidSpec, tables: &[LevelTables]) -> Vec<LevelPages> {
    let mut scratch = Scratch::default();
    let mut levels = vec![level0];
    for l in 1..tables.len() {
        let taps = spec.taps.for_face_size(tables[l].size);
        let next = if tables[l].size <= DENSE_FACE {
            filter_dense(
                &levels[l - 1],
                &tables[l - 1],
                &tables[l],
                &taps,
                spec.storage,
                &mut scratch,
            )
        } else {
            let shrunk = shrink_pages(&levels[l - 1], &tables[l - 1], &mut scratch);
            filter_pages(&shrunk, &tables[l], &taps, spec.storage, &mut scratch)
        };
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
    Ok(build_sparse(cube, region_map, n_regions, spec, scales)?.into_pems())
}

/// A sparse PEM set as its build leaves it: the page index, and each region's pages still
/// apart, so that a caller puts the texels where they go — one array
/// ([`SparseBuild::into_pems`]) or straight into a device buffer, region by region in
/// parallel ([`SparseBuild::region_texels`]) — with no copy in between.
pub struct SparseBuild {
    /// Face size of level 0.
    pub face_size: usize,
    /// Levels of every pyramid.
    pub levels: usize,
    /// Number of PEMs.
    pub n_regions: usize,
    /// Pages, as [`SparsePems::pages`] (offsets into the texels of all regions in order).
    pub pages: Vec<Page>,
    regions: Vec<Vec<LevelPages>>,
}

impl SparseBuild {
    /// Texels of all pages.
    pub fn texel_count(&self) -> usize {
        self.pages.iter().map(Page::texel_count).sum()
    }

    /// Texels of region `r`'s pages, page after page: the slice of the set's texels that
    /// starts at the offset of its first page.
    pub fn region_texels(&self, r: usize) -> impl Iterator<Item = &[Rgb]> {
        self.regions[r].iter().flatten().map(|p| p.data.as_slice())
    }

    /// Texels stored at `level`, all regions.
    pub fn level_texel_count(&self, level: usize) -> usize {
        level_texel_count(&self.pages, self.levels, level)
    }

    /// Where region `r`'s texels lie in the set's texels (its pages' offsets and sizes).
    pub fn region_range(&self, r: usize) -> std::ops::Range<usize> {
        let end = self
            .pages
            .last()
            .map_or(0, |p| p.offset as usize + p.texel_count());
        let start = |r: usize| match self.pages.get(r * self.levels * FACES) {
            Some(p) => p.offset as usize,
            None => end,
        };
        start(r)..start(r + 1)
    }

    /// The texels in one array ([`SparsePems`]), copied region by region in parallel.
    pub fn into_pems(self) -> SparsePems {
        let total = self.texel_count();
        let mut texels = vec![Rgb::ZERO; total];
        let mut parts = Vec::with_capacity(self.n_regions);
        let mut rest = texels.as_mut_slice();
        for r in 0..self.n_regions {
            let (part, tail) = rest.split_at_mut(self.region_range(r).len());
            parts.push(part);
            rest = tail;
        }
        let build = &self;
        parts.into_par_iter().enumerate().for_each(|(r, part)| {
            let mut at = 0;
            for data in build.region_texels(r) {
                part[at..at + data.len()].copy_from_slice(data);
                at += data.len();
            }
        });
        SparsePems {
            face_size: self.face_size,
            levels: self.levels,
            n_regions: self.n_regions,
            pages: self.pages,
            texels,
        }
    }
}

/// [`build_sparse_pems_scaled`] with the texels left in their pages ([`SparseBuild`]).
pub fn build_sparse(
    cube: &CubeMap,
    region_map: &[u32],
    n_regions: usize,
    spec: &PyramidSpec,
    scales: &[f32],
) -> Result<SparseBuild, PemError> {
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
    let level0 = level0_pages(cube, region_map, n_regions, &bbox, scales, spec.storage);
    let regions: Vec<Vec<LevelPages>> = level0
        .into_par_iter()
        .map(|level0| build_region(level0, spec, &tables))
        .collect();
    let mut pages = Vec::with_capacity(n_regions * levels * FACES);
    let mut total = 0usize;
    for page in regions.iter().flatten().flatten() {
        let r = page.rect;
        pages.push(if r.is_empty() {
            Page {
                offset: total as u32,
                ..Page::default()
            }
        } else {
            Page {
                offset: total as u32,
                x0: r.x0 as u32,
                y0: r.y0 as u32,
                width: r.width() as u32,
                height: r.height() as u32,
            }
        });
        total += page.data.len();
    }
    Ok(SparseBuild {
        face_size: s,
        levels,
        n_regions,
        pages,
        regions,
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
