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
//! * each level is shrunk into one array of the whole cube at that level, `(c, 1)` per texel
//!   and zero outside the region's pages (cleared page by page once the level is filtered,
//!   so it is allocated once per task, not per region), so the filter reads its window's
//!   rows as slices and its border through per-level tables with no bounds tests per page;
//! * the border of each level is decoded once: per padded position the texel it reads (or
//!   its corner pad's three) and the weight ω the filter gives it, and per texel near an edge
//!   the output rectangles it reaches on other faces, merged per face, so a page near an edge
//!   finds the support it gives its neighbours from its own texels within two of the edge;
//! * the sums `Σ w c` and `Σ w` run as one four-wide vector `(c, 1)`: the same products and
//!   sums per channel as the dense filter's, so still bit for bit;
//! * on faces of at most [`WHOLE_FACE`] texels, where a PEM covers most of every face, the
//!   level is filtered on whole faces ([`filter_whole`]: the padded cube gathered in one pass,
//!   zero outside the PEM's reach exactly) and then trimmed to its pages;
//! * a region's pages past level 0 are appended to one texel array of its own, and level 0
//!   of all regions lies in one array, face after face, so the build allocates no page;
//!   the caller puts the texels where they go ([`SparseBuild`]), so the GPU upload packs them
//!   region by region in parallel instead of copying one array of all texels first.

use super::pyramid::{level_count, pad_table, texel_weights, PAD};
use super::sample::{seamless_bilinear_taps, trilinear};
use super::{PemError, PyramidSpec, Storage};
use crate::cube::CubeMap;
use crate::Rgb;
use glam::{Vec3, Vec4};
use rayon::prelude::*;
use std::ops::Range;

/// Faces of a cube.
const FACES: usize = 6;

/// Largest face size of the levels filtered on whole faces ([`filter_whole`]): there a PEM
/// covers most of every face, and the per-page bookkeeping costs more than the texels it
/// skips. Chosen by instruction counts of the build at N = 1024 on faces of 256²
/// (353 / 346 / 335 / **332** / 378 million for whole faces at ≤ 0, 1, 2, 4, 8 texels).
const WHOLE_FACE: usize = 4;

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
    /// The page of rectangle `r` whose texels start at `offset` (an empty page keeps the
    /// offset and no rectangle).
    fn at(r: Rect, offset: usize) -> Page {
        if r.is_empty() {
            return Page {
                offset: offset as u32,
                ..Page::default()
            };
        }
        Page {
            offset: offset as u32,
            x0: r.x0 as u32,
            y0: r.y0 as u32,
            width: r.width() as u32,
            height: r.height() as u32,
        }
    }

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

/// The PEM pyramids of N regions, stored sparsely (the `pem::sparse` module docs in the source).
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

    /// Texels inside (0 if empty).
    fn area(&self) -> usize {
        self.width() * self.height()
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

/// One page of a level being read: its rectangle on the face and its texels, row-major.
#[derive(Clone, Copy)]
struct PageRef<'a> {
    rect: Rect,
    data: &'a [Rgb],
}

impl PageRef<'_> {
    /// Appends texels `xs` of row `y` as `(c, 1)`, zero outside the page.
    fn row_into(&self, y: usize, xs: Range<usize>, out: &mut Vec<Vec4>) {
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
}

/// The flag of a corner pad in [`LevelTables::sources`]: a padded position past two edges
/// of its face, which reads the mean of three texels ([`Corner`]).
const CORNER: u32 = 1 << 31;

/// A corner pad: `c = Σ ω_i c_i / Σ ω_i`, `ω = Σ ω_i / 3` over three texels (the dense
/// filter's `padded_sample`, in its order).
struct Corner {
    /// The texels read ([`CubeMap::index`] order on the level).
    sources: [u32; 3],
    /// Their weights ω.
    weights: [f32; 3],
    /// `Σ ω_i`, summed in source order as the dense filter sums it.
    weight_sum: f32,
}

/// Where a texel of a level is read from the border of some face: that face and the output
/// rectangle of the filter that reads it there (its pads' texels within [`PAD`], merged).
#[derive(Clone, Copy)]
struct Reach {
    face: usize,
    rect: Rect,
}

/// What every PEM of a level shares: face size, texel weights, the border decoded, and which
/// outputs on other faces each texel near an edge reaches through it.
struct LevelTables {
    size: usize,
    weights: Vec<f32>,
    /// Per face and padded position (`(face · p + py) · p + px`, `p = S + 4`) what the filter
    /// reads there ([`super::pad_table`]): a texel ([`CubeMap::index`] order on the level; the
    /// position's own texel inside the face, a texel of the neighbouring face on an edge
    /// pad), or [`CORNER`] plus the corner pad's index in `corners`.
    sources: Vec<u32>,
    /// The weight ω the filter gives each padded position: its texel's, or a corner pad's
    /// `Σ ω_i / 3`.
    padded_weights: Vec<f32>,
    corners: Vec<Corner>,
    /// `reach[reach_start[i] .. reach_start[i + 1]]`: the faces and output rectangles that
    /// read texel `i` ([`CubeMap::index`] order) through their border, one entry per face,
    /// so that a page finds the support it gives other faces from its own texels near the
    /// face edges (every source lies within [`PAD`] texels of an edge).
    reach_start: Vec<u32>,
    reach: Vec<Reach>,
}

impl LevelTables {
    /// The tables of a level of `size`; only the weights for level 0, which is never filtered.
    fn new(size: usize, spec: &PyramidSpec, filtered: bool) -> LevelTables {
        let weights = texel_weights(size, spec.weighting);
        let mut tables = LevelTables {
            size,
            weights,
            sources: Vec::new(),
            padded_weights: Vec::new(),
            corners: Vec::new(),
            reach_start: Vec::new(),
            reach: Vec::new(),
        };
        if !filtered {
            return tables;
        }
        let pad = pad_table(size);
        let p = size + 2 * PAD;
        let n = size * size;
        debug_assert!(
            FACES * n < CORNER as usize,
            "a level too large for its pad table"
        );
        let inside = |v: usize| (PAD..size + PAD).contains(&v);
        let weights = &tables.weights;
        let mut sources = Vec::with_capacity(FACES * p * p);
        let mut padded_weights = Vec::with_capacity(FACES * p * p);
        let mut corners = Vec::new();
        // (texel read, face of the pad, the outputs that read the pad).
        let mut reads: Vec<(u32, usize, Rect)> = Vec::new();
        for face in 0..FACES {
            let table = &pad[face * p * p..(face + 1) * p * p];
            for py in 0..p {
                for px in 0..p {
                    let at = |qx: usize, qy: usize| table[qy * p + qx];
                    if inside(px) || inside(py) {
                        let source = at(px, py);
                        sources.push(source);
                        padded_weights.push(weights[source as usize % n]);
                        if !(inside(px) && inside(py)) {
                            let outputs = Rect::around(
                                px as i64 - PAD as i64,
                                py as i64 - PAD as i64,
                                PAD as i64,
                                size,
                            );
                            reads.push((source, face, outputs));
                        }
                        continue;
                    }
                    // A corner pad reads three texels (pyramid::padded_sample).
                    let (cx, cy) = (px.clamp(PAD, size + PAD - 1), py.clamp(PAD, size + PAD - 1));
                    let texels = [at(px, py), at(cx, py), at(cx, cy)];
                    let weights = texels.map(|i| weights[i as usize % n]);
                    let mut weight_sum = 0.0f32;
                    for w in weights {
                        weight_sum += w;
                    }
                    sources.push(CORNER | corners.len() as u32);
                    padded_weights.push(weight_sum / 3.0);
                    corners.push(Corner {
                        sources: texels,
                        weights,
                        weight_sum,
                    });
                    let outputs = Rect::around(
                        px as i64 - PAD as i64,
                        py as i64 - PAD as i64,
                        PAD as i64,
                        size,
                    );
                    reads.extend(texels.map(|i| (i, face, outputs)));
                }
            }
        }
        // Merge the reads of each texel per face (a CSR index).
        reads.sort_unstable_by_key(|&(i, face, _)| (i, face));
        let mut reach_start = vec![0u32; FACES * n + 1];
        let mut reach: Vec<Reach> = Vec::new();
        let mut last: Option<(u32, usize)> = None;
        for (i, face, rect) in reads {
            let rest = i as usize % n;
            debug_assert!(
                near_edge(rest % size, rest / size, size),
                "a border source far from the edge"
            );
            match reach.last_mut() {
                Some(r) if last == Some((i, face)) => r.rect.union(rect),
                _ => {
                    reach.push(Reach { face, rect });
                    reach_start[i as usize + 1] += 1;
                }
            }
            last = Some((i, face));
        }
        for i in 0..FACES * n {
            reach_start[i + 1] += reach_start[i];
        }
        tables.sources = sources;
        tables.padded_weights = padded_weights;
        tables.corners = corners;
        tables.reach_start = reach_start;
        tables.reach = reach;
        tables
    }

    /// The value `(c, 1)` the filter reads at a padded position whose source is `source`
    /// ([`LevelTables::sources`]) from a level held as `(c, 1)` on whole faces.
    fn value(&self, source: u32, level: &[Vec4]) -> Vec4 {
        if source & CORNER == 0 {
            return level[source as usize];
        }
        let corner = &self.corners[(source & !CORNER) as usize];
        let mut num = Rgb::ZERO;
        for (&i, &w) in corner.sources.iter().zip(&corner.weights) {
            num += w * level[i as usize].truncate();
        }
        (num / corner.weight_sum).extend(1.0)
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

/// Buffers a task's region builds reuse, region after region.
struct Scratch {
    /// The level being built, shrunk, as `(c, 1)` on whole faces ([`CubeMap::index`] order
    /// on that level's faces): zero `(0, 0, 0, 1)` outside the shrunk pages, and all zero
    /// again once the level is filtered (module docs, "Cost").
    level: Vec<Vec4>,
    /// The padded window's values, `(c, 1)`.
    padded: Vec<Vec4>,
    /// The padded window's weights ω.
    padded_w: Vec<f32>,
    /// The row pass: `(R, W)`.
    rows: Vec<Vec4>,
    /// The shrink's two source rows, `(c, 1)`.
    top: Vec<Vec4>,
    bottom: Vec<Vec4>,
    /// A page's filtered texels before they are trimmed.
    out: Vec<Rgb>,
    half: Vec<half::f16>,
}

impl Scratch {
    /// Buffers for pyramids whose level 1 has faces of `s1`.
    fn new(s1: usize) -> Scratch {
        Scratch {
            level: vec![Vec4::W; FACES * s1 * s1],
            padded: Vec::new(),
            padded_w: Vec::new(),
            rows: Vec::new(),
            top: Vec::new(),
            bottom: Vec::new(),
            out: Vec::new(),
            half: Vec::new(),
        }
    }
}

/// The 2×2 weighted shrink of `prev` (faces of `2 · s`) on the rectangles that can be
/// non-zero, the dense [`super::shrink`]'s arithmetic in its order, into `scratch.level`
/// (faces of `s`). Returns the shrunk rectangles.
fn shrink(
    prev: &[PageRef; FACES],
    prev_tables: &LevelTables,
    scratch: &mut Scratch,
) -> [Rect; FACES] {
    let sp = prev_tables.size;
    let s = sp / 2;
    let n = s * s;
    let w = &prev_tables.weights;
    let Scratch {
        level, top, bottom, ..
    } = scratch;
    std::array::from_fn(|f| {
        let r = prev[f].rect;
        if r.is_empty() {
            return Rect::EMPTY;
        }
        let rect = Rect {
            x0: r.x0 / 2,
            y0: r.y0 / 2,
            x1: r.x1.div_ceil(2).min(s),
            y1: r.y1.div_ceil(2).min(s),
        };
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
            let row = &mut level[f * n + y * s..][rect.x0..rect.x1];
            for (x, texel) in row.iter_mut().enumerate() {
                // (Σ ω c, Σ ω) in one vector, the 2×2 block in the dense shrink's order: the
                // same products and sums per channel.
                let (i, j) = (2 * x, 2 * x + 1);
                let mut acc = Vec4::ZERO;
                acc += w0[i] * top[i];
                acc += w0[j] * top[j];
                acc += w1[i] * bottom[i];
                acc += w1[j] * bottom[j];
                *texel = (acc / acc.w).truncate().extend(1.0);
            }
        }
        rect
    })
}

/// The rectangles of level `l + 1` that can be non-zero, from the rectangles of the shrunk
/// level `l + 1` (module docs, "The arithmetic"): each shrunk page grown by the filter's reach
/// on its face, and, from its texels within reach of an edge, the border positions that read
/// them.
fn support(shrunk: &[Rect; FACES], tables: &LevelTables) -> [Rect; FACES] {
    let s = tables.size;
    let n = s * s;
    let mut support = [Rect::EMPTY; FACES];
    for (f, &r) in shrunk.iter().enumerate() {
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
            let (a, b) = (tables.reach_start[i], tables.reach_start[i + 1]);
            for r in &tables.reach[a as usize..b as usize] {
                support[r.face].union(r.rect);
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

/// Where a page's texels went: its rectangle and the index of its first texel in the
/// region's texels.
#[derive(Clone, Copy)]
struct Placed {
    rect: Rect,
    start: usize,
}

/// Level `l + 1` of one PEM from its shrunk level in `scratch.level` (module docs, "The
/// arithmetic"): each face's support filtered, rounded to the storage, trimmed to its
/// non-zero texels and appended to `texels`.
fn filter_level(
    shrunk: &[Rect; FACES],
    tables: &LevelTables,
    taps: &[f32; 5],
    storage: Storage,
    scratch: &mut Scratch,
    texels: &mut Vec<Rgb>,
) -> [Placed; FACES] {
    let support = support(shrunk, tables);
    std::array::from_fn(|f| {
        let r = support[f];
        if r.is_empty() {
            return Placed {
                rect: Rect::EMPTY,
                start: texels.len(),
            };
        }
        gather(
            f,
            r,
            tables,
            &scratch.level,
            &mut scratch.padded,
            &mut scratch.padded_w,
        );
        scratch.out.clear();
        separable(
            &scratch.padded,
            &scratch.padded_w,
            (r.width(), r.height()),
            taps,
            &mut scratch.rows,
            &mut scratch.out,
        );
        store_all(&mut scratch.out, storage, &mut scratch.half);
        append_trimmed(r, &scratch.out, texels)
    })
}

/// Appends the texels of `data` (row-major on `r`) inside the rectangle of its non-zero ones
/// to `texels`: where that page went.
fn append_trimmed(r: Rect, data: &[Rgb], texels: &mut Vec<Rgb>) -> Placed {
    let (t, start) = (nonzero_rect(r, data), texels.len());
    for y in t.y0..t.y1 {
        let first = (y - r.y0) * r.width() + t.x0 - r.x0;
        texels.extend_from_slice(&data[first..first + t.width()]);
    }
    Placed { rect: t, start }
}

/// [`filter_level`] on whole faces, for faces of at most [`WHOLE_FACE`] texels, where a PEM
/// covers most of every face (module docs, "Cost"): the padded cube gathered in one pass,
/// each face filtered whole, all rounded at once, each face trimmed. Outside the PEM's reach
/// every sum is zero, so the pages are [`filter_level`]'s.
fn filter_whole(
    shrunk: &[Rect; FACES],
    tables: &LevelTables,
    taps: &[f32; 5],
    storage: Storage,
    scratch: &mut Scratch,
    texels: &mut Vec<Rgb>,
) -> [Placed; FACES] {
    let s = tables.size;
    let (n, p) = (s * s, s + 2 * PAD);
    if shrunk.iter().all(Rect::is_empty) {
        return [Placed {
            rect: Rect::EMPTY,
            start: texels.len(),
        }; FACES];
    }
    let padded = at_least(&mut scratch.padded, FACES * p * p);
    for (o, &source) in padded.iter_mut().zip(&tables.sources) {
        *o = tables.value(source, &scratch.level);
    }
    scratch.out.clear();
    for f in 0..FACES {
        let window = f * p * p..(f + 1) * p * p;
        separable(
            &padded[window.clone()],
            &tables.padded_weights[window],
            (s, s),
            taps,
            &mut scratch.rows,
            &mut scratch.out,
        );
    }
    store_all(&mut scratch.out, storage, &mut scratch.half);
    let whole = Rect {
        x0: 0,
        y0: 0,
        x1: s,
        y1: s,
    };
    std::array::from_fn(|f| append_trimmed(whole, &scratch.out[f * n..(f + 1) * n], texels))
}

/// The rectangle of the non-zero texels of `data` (row-major on `r`), empty if none.
fn nonzero_rect(r: Rect, data: &[Rgb]) -> Rect {
    let mut t = Rect::EMPTY;
    for (dy, row) in data.chunks_exact(r.width().max(1)).enumerate() {
        if let Some(first) = row.iter().position(|&c| c != Rgb::ZERO) {
            let last = row.iter().rposition(|&c| c != Rgb::ZERO).unwrap_or(first);
            t.union(Rect {
                x0: r.x0 + first,
                y0: r.y0 + dy,
                x1: r.x0 + last + 1,
                y1: r.y0 + dy + 1,
            });
        }
    }
    if t.is_empty() {
        Rect::EMPTY
    } else {
        t
    }
}

/// The first `len` elements of `buffer`, grown to hold them if it is shorter (with no
/// values the caller may rely on: it writes every one before reading it).
fn at_least<T: Copy + Default>(buffer: &mut Vec<T>, len: usize) -> &mut [T] {
    if buffer.len() < len {
        buffer.resize(len, T::default());
    }
    &mut buffer[..len]
}

/// The padded window of output rectangle `r` of face `f` (padded columns `x0 .. x1 + 4`,
/// rows `y0 .. y1 + 4`) into the first `(w + 4)(h + 4)` elements of `padded` and `padded_w`
/// (grown if shorter): values as `(c, 1)`, so that one vector sum carries `Σ w c` and `Σ w`,
/// and weights ω, read from the level held as `(c, 1)` on whole faces: rows inside the face
/// as slices, the border through its decoded sources.
fn gather(
    f: usize,
    r: Rect,
    tables: &LevelTables,
    level: &[Vec4],
    padded: &mut Vec<Vec4>,
    padded_w: &mut Vec<f32>,
) {
    let s = tables.size;
    let p = s + 2 * PAD;
    let face = &level[f * s * s..(f + 1) * s * s];
    let (a, b) = (r.x0, r.x1 + 2 * PAD);
    let pw = b - a;
    let rows = r.y0..r.y1 + 2 * PAD;
    let len = pw * rows.len();
    let (padded, padded_w) = (at_least(padded, len), at_least(padded_w, len));
    // Padded columns inside the face: a .. b clipped to PAD .. S + PAD.
    let (ia, ib) = (a.clamp(PAD, s + PAD), b.clamp(PAD, s + PAD));
    let border = |out: &mut [Vec4], sources: &[u32]| {
        for (o, &source) in out.iter_mut().zip(sources) {
            *o = tables.value(source, level);
        }
    };
    let windows = padded
        .chunks_exact_mut(pw)
        .zip(padded_w.chunks_exact_mut(pw));
    for (py, (out, out_w)) in rows.zip(windows) {
        let at = (f * p + py) * p;
        out_w.copy_from_slice(&tables.padded_weights[at + a..at + b]);
        let sources = &tables.sources[at..at + p];
        if !(PAD..s + PAD).contains(&py) {
            border(out, &sources[a..b]);
            continue;
        }
        let y = py - PAD;
        let (left, rest) = out.split_at_mut(ia - a);
        let (inner, right) = rest.split_at_mut(ib - ia);
        border(left, &sources[a..ia]);
        // Inside the face the pad table maps a texel to itself.
        inner.copy_from_slice(&face[y * s + ia - PAD..y * s + ib - PAD]);
        border(right, &sources[ib..b]);
    }
}

/// The row and column passes of the filter on a padded window of `w × h` outputs (values
/// `(c, 1)` and weights ω, the first `(w + 4) × (h + 4)` of each, row-major; `rows` is
/// scratch), appended to `out` row-major: the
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
    let rows = at_least(rows, (h + 2 * PAD) * w);
    let padded_rows = padded.chunks_exact(pw).zip(padded_w.chunks_exact(pw));
    for (row, (cs, ws)) in rows.chunks_exact_mut(w).zip(padded_rows) {
        for (x, r) in row.iter_mut().enumerate() {
            let (c, o): (&[Vec4; 5], &[f32; 5]) = (
                cs[x..x + 5].try_into().expect("five taps"),
                ws[x..x + 5].try_into().expect("five taps"),
            );
            let mut acc = Vec4::ZERO;
            for k in 0..5 {
                acc += (taps[k] * o[k]) * c[k];
            }
            *r = acc;
        }
    }
    for y in 0..h {
        let r: [&[Vec4]; 5] = std::array::from_fn(|k| &rows[(y + k) * w..(y + k + 1) * w]);
        let columns = r[0].iter().zip(r[1]).zip(r[2]).zip(r[3]).zip(r[4]);
        out.extend(columns.map(|((((a, b), c), d), e)| {
            let mut acc = Vec4::ZERO;
            for (t, v) in taps.iter().zip([a, b, c, d, e]) {
                acc += *t * *v;
            }
            (acc / acc.w).truncate()
        }));
    }
}

/// Level 0 of every PEM: the environment cut to each region's rectangle on each face, times
/// the region's scale, zero where the rectangle holds texels of other regions, rounded to the
/// storage. The pages lie face after face and, on a face, region after region, so that one
/// pass over each face in memory order (a face per task) fills them, whatever N.
struct Level0 {
    /// Rectangles, `region · 6 + face`.
    rects: Vec<Rect>,
    /// Index of each page's first texel in `texels`, `region · 6 + face`.
    starts: Vec<usize>,
    texels: Vec<Rgb>,
}

impl Level0 {
    /// The pages of `n_regions` regions of `region_map` cut from `cube`, PEM `r` times
    /// `scales[r]` (1 where `scales` is short), rounded to `storage`.
    fn new(
        cube: &CubeMap,
        region_map: &[u32],
        n_regions: usize,
        scales: &[f32],
        storage: Storage,
    ) -> Level0 {
        let s = cube.size;
        let n = s * s;
        // The rectangles: one pass over the region map.
        let mut rects = vec![Rect::EMPTY; n_regions * FACES];
        for (f, face) in region_map.chunks_exact(n).enumerate() {
            for (y, row) in face.chunks_exact(s).enumerate() {
                for (x, &r) in row.iter().enumerate() {
                    rects[r as usize * FACES + f].union(Rect {
                        x0: x,
                        y0: y,
                        x1: x + 1,
                        y1: y + 1,
                    });
                }
            }
        }
        let mut starts = vec![0; n_regions * FACES];
        let mut face_ends = [0; FACES];
        let mut total = 0;
        for (f, end) in face_ends.iter_mut().enumerate() {
            for r in 0..n_regions {
                starts[r * FACES + f] = total;
                total += rects[r * FACES + f].area();
            }
            *end = total;
        }
        let mut texels = vec![Rgb::ZERO; total];
        let mut faces = Vec::with_capacity(FACES);
        let mut rest = texels.as_mut_slice();
        let mut first = 0;
        for end in face_ends {
            let (part, tail) = rest.split_at_mut(end - first);
            faces.push((first, part));
            rest = tail;
            first = end;
        }
        faces
            .into_par_iter()
            .enumerate()
            .for_each(|(f, (first, part))| {
                let texels = cube.data[f * n..(f + 1) * n].chunks_exact(s);
                for (y, (map, row)) in region_map[f * n..(f + 1) * n]
                    .chunks_exact(s)
                    .zip(texels)
                    .enumerate()
                {
                    for (x, (&r, &c)) in map.iter().zip(row).enumerate() {
                        let r = r as usize;
                        let rect = rects[r * FACES + f];
                        let at = starts[r * FACES + f] - first + (y - rect.y0) * rect.width() + x
                            - rect.x0;
                        part[at] = c * scales.get(r).copied().unwrap_or(1.0);
                    }
                }
                store_all(part, storage, &mut Vec::new());
            });
        Level0 {
            rects,
            starts,
            texels,
        }
    }

    /// Region `r`'s pages.
    fn pages(&self, r: usize) -> [PageRef<'_>; FACES] {
        std::array::from_fn(|f| {
            let (rect, start) = (self.rects[r * FACES + f], self.starts[r * FACES + f]);
            PageRef {
                rect,
                data: &self.texels[start..start + rect.area()],
            }
        })
    }
}

/// The levels past level 0 of one PEM: every page's rectangle, level after level and on a
/// level face after face, and their texels in that order.
struct RegionPages {
    rects: Vec<Rect>,
    texels: Vec<Rgb>,
}

/// Levels 1 and up of one PEM from its level 0 (module docs, "The arithmetic").
fn build_region(
    level0: [PageRef<'_>; FACES],
    spec: &PyramidSpec,
    tables: &[LevelTables],
    scratch: &mut Scratch,
) -> RegionPages {
    // About what the levels past 0 store: a third of level 0 and a border at each level.
    let area: usize = level0.iter().map(|p| p.rect.area()).sum();
    let mut texels = Vec::with_capacity(area * 3 / 8 + 64 * tables.len());
    let mut rects = Vec::with_capacity(tables.len().saturating_sub(1) * FACES);
    let mut placed = [Placed {
        rect: Rect::EMPTY,
        start: 0,
    }; FACES];
    for l in 1..tables.len() {
        let shrunk = if l == 1 {
            shrink(&level0, &tables[0], scratch)
        } else {
            let pages = placed.map(|p| PageRef {
                rect: p.rect,
                data: &texels[p.start..p.start + p.rect.area()],
            });
            shrink(&pages, &tables[l - 1], scratch)
        };
        let taps = spec.taps.for_face_size(tables[l].size);
        let filter = if tables[l].size <= WHOLE_FACE {
            filter_whole
        } else {
            filter_level
        };
        placed = filter(
            &shrunk,
            &tables[l],
            &taps,
            spec.storage,
            scratch,
            &mut texels,
        );
        // Leave the level's array all zero for the next level and the next region.
        let s = tables[l].size;
        for (f, r) in shrunk.iter().enumerate() {
            for y in r.y0..r.y1 {
                scratch.level[f * s * s + y * s..][r.x0..r.x1].fill(Vec4::W);
            }
        }
        rects.extend(placed.iter().map(|p| p.rect));
    }
    RegionPages { rects, texels }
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

/// A sparse PEM set as its build leaves it: the page index, and the texels still where the
/// build put them (level 0 of every region in one array, the other levels one array per
/// region), so that a caller puts them where they go — one array ([`SparseBuild::into_pems`])
/// or straight into a device buffer, region by region in parallel
/// ([`SparseBuild::region_texels`]) — with no copy in between.
pub struct SparseBuild {
    /// Face size of level 0.
    pub face_size: usize,
    /// Levels of every pyramid.
    pub levels: usize,
    /// Number of PEMs.
    pub n_regions: usize,
    /// Pages, as [`SparsePems::pages`] (offsets into the texels of all regions in order).
    pub pages: Vec<Page>,
    level0: Level0,
    regions: Vec<RegionPages>,
}

impl SparseBuild {
    /// Texels of all pages.
    pub fn texel_count(&self) -> usize {
        self.pages.iter().map(Page::texel_count).sum()
    }

    /// Texels of region `r`'s pages in page order, as consecutive slices: the slice of the
    /// set's texels that starts at the offset of its first page.
    pub fn region_texels(&self, r: usize) -> impl Iterator<Item = &[Rgb]> {
        self.level0
            .pages(r)
            .into_iter()
            .map(|p| p.data)
            .chain(std::iter::once(self.regions[r].texels.as_slice()))
    }

    /// Texels stored at `level`, all regions.
    pub fn level_texel_count(&self, level: usize) -> usize {
        level_texel_count(&self.pages, self.levels, level)
    }

    /// Where region `r`'s texels lie in the set's texels (its pages' offsets and sizes).
    pub fn region_range(&self, r: usize) -> Range<usize> {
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

/// [`build_sparse_pems_scaled`] with the texels left where the build put them
/// ([`SparseBuild`]).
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
    let level0 = Level0::new(cube, region_map, n_regions, scales, spec.storage);
    // A few tasks per thread, each with its scratch (a whole level-1 cube to fill once).
    let per_task = n_regions.div_ceil(4 * rayon::current_num_threads()).max(1);
    let regions: Vec<RegionPages> = (0..n_regions)
        .into_par_iter()
        .with_min_len(per_task)
        .map_init(
            || Scratch::new(s / 2),
            |scratch, r| build_region(level0.pages(r), spec, &tables, scratch),
        )
        .collect();
    let mut pages = Vec::with_capacity(n_regions * levels * FACES);
    let mut offset = 0usize;
    for (r, region) in regions.iter().enumerate() {
        let level0_rects = &level0.rects[r * FACES..(r + 1) * FACES];
        for &rect in level0_rects.iter().chain(&region.rects) {
            pages.push(Page::at(rect, offset));
            offset += rect.area();
        }
    }
    Ok(SparseBuild {
        face_size: s,
        levels,
        n_regions,
        pages,
        level0,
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

    /// Many regions a few texels wide: most pages are small, near an edge, or both, at every
    /// level, and the coarse levels of every PEM overlap the others'.
    #[test]
    fn sparse_equals_dense_for_many_small_regions() {
        let cube = crate::env::default_environment(32);
        let n = 96;
        let map = median_cut(&cube, n, SplitMode::Global)
            .unwrap()
            .region_map();
        assert_parity(
            &cube,
            &map,
            n,
            &spec(&FilterKind::SqrtCos, Weighting::SolidAngle, Storage::F16),
        );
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
