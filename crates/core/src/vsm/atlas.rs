//! Shadow maps sized by their region, packed into one atlas (`pemlight_gpu::render::shadow`,
//! "Storage").
//!
//! A light's moments are read at one MIP level of its map, the one where its penumbra's blur
//! is a few texels wide ([`super::blur_level`]): a large region of the sky casts wide
//! penumbrae and needs only a coarse map, a small bright one (a sun) a sharp one. So each
//! light keeps only that level, as a square *tile* of `map_size >> level` texels, and the
//! tiles of all lights share a few pages (layers of one texture array). Contact hardening
//! adds a second, fine tile per light. The depth the moments are made from is a tile too.
//!
//! Memory is bounded by a budget, whatever N: when the tiles the penumbrae ask for do not fit
//! it, the largest tiles are halved first ([`plan_frame`]) until they do. Under the budget
//! nothing changes: every light keeps the level its penumbra asks for, and its depth is
//! rendered at the full map size.
//!
//! # Packing
//!
//! Every tile edge is `map_size >> k`, so in units of the smallest level's edge every edge is
//! a power of two, and so is the page's ([`pools`] chooses it). [`pack`] places the tiles largest
//! first, each at the next free offset along the page's Z-order (Morton) curve: the tiles
//! before it are at least as large, so the free offset is a multiple of the tile's area, and
//! a Z-order run of `s²` texels aligned to `s²` is exactly an aligned `s × s` square. The tiles
//! therefore never overlap, stay inside their page, and fill each page completely before the
//! next one starts: a set of tiles fits `P` pages exactly when their area does.

use super::moment_levels;

/// A square tile of a page of an atlas.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    /// The page (array layer) holding the tile.
    pub page: u32,
    /// Texel origin of the tile in its page (its corner of smallest x and y).
    pub origin: [u32; 2],
    /// Edge of the tile in texels.
    pub size: u32,
}

/// Largest page edge the pools prefer in texels: pages of this size keep the number of array
/// layers small (a 1024² page holds 4096 tiles of 16²); a page is never smaller than a
/// full-size map.
pub const MAX_PAGE_SIDE: u32 = 1024;

/// Page edges to try for maps of `map_size` texels on a device whose largest 2-D texture is
/// `max_dim`, largest first: the map size times a power of two, up to [`MAX_PAGE_SIDE`] (or
/// the map size, if larger).
fn page_sides(map_size: u32, max_dim: u32) -> Vec<u32> {
    let mut sides = vec![map_size.max(1)];
    loop {
        let next = sides[sides.len() - 1] * 2;
        if next > MAX_PAGE_SIDE || next > max_dim {
            break;
        }
        sides.push(next);
    }
    sides.reverse();
    sides
}

/// Places `sizes` (tile edges; each must be `page >> e` for some `e`) in pages of edge `page`,
/// largest first along each page's Z-order curve (module docs). Returns the tiles in the
/// order of `sizes` and the number of pages used.
pub fn pack(sizes: &[u32], page: u32) -> (Vec<Tile>, u32) {
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(sizes[i]));
    let page_area = page as u64 * page as u64;
    let mut tiles = vec![
        Tile {
            page: 0,
            origin: [0, 0],
            size: 0
        };
        sizes.len()
    ];
    let (mut current, mut used, mut pages) = (0u32, 0u64, 0u32);
    for i in order {
        let s = sizes[i];
        debug_assert!(
            s > 0 && s <= page && page.is_multiple_of(s) && (page / s).is_power_of_two(),
            "tile {s} on a page of {page}"
        );
        let area = s as u64 * s as u64;
        if used + area > page_area {
            current += 1;
            used = 0;
        }
        let (x, y) = morton_decode(used / area);
        tiles[i] = Tile {
            page: current,
            origin: [x * s, y * s],
            size: s,
        };
        used += area;
        pages = current + 1;
    }
    (tiles, pages)
}

/// The (x, y) of Z-order index `index`: x from its even bits, y from its odd ones.
fn morton_decode(index: u64) -> (u32, u32) {
    let compact = |mut v: u64| {
        v &= 0x5555_5555_5555_5555;
        v = (v | (v >> 1)) & 0x3333_3333_3333_3333;
        v = (v | (v >> 2)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v >> 4)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v >> 8)) & 0x0000_ffff_0000_ffff;
        v = (v | (v >> 16)) & 0x0000_0000_ffff_ffff;
        v as u32
    };
    (compact(index), compact(index >> 1))
}

/// The MIP levels a light's penumbra asks for ([`super::blur_level`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wanted {
    /// Level of the wide moments.
    pub wide: u32,
    /// Level of the fine moments for contact hardening, if the light has them.
    pub fine: Option<u32>,
}

/// The levels a light gets within the budget, and where its tiles lie.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Planned {
    /// Level of the wide moments: the wanted one, or coarser when the budget is short.
    pub wide: u32,
    /// Level of the fine moments, kept only while it is finer than `wide`.
    pub fine: Option<u32>,
    /// Level the depth is rendered at (0: the full map size); never coarser than `fine` or
    /// `wide`, so every moments texel is a box mean of whole depth texels.
    pub depth: u32,
    /// Tile of the wide moments.
    pub wide_tile: Tile,
    /// Tile of the fine moments.
    pub fine_tile: Option<Tile>,
    /// Tile of the depth map.
    pub depth_tile: Tile,
}

/// The pages a pool of tiles may use: their edge and how many there are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pool {
    /// Edge of a page in texels: the map size times a power of two.
    pub side: u32,
    /// Pages in the pool.
    pub pages: u32,
}

impl Pool {
    /// Texels of all pages.
    pub fn texels(&self) -> u64 {
        self.side as u64 * self.side as u64 * self.pages as u64
    }
}

/// Where the depth maps of a frame go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthPool {
    /// Tiles of a shared pool, sized with the moments (the atlas strategy).
    Shared(Pool),
    /// One full-size page per light, light i in page i (the per-layer strategy).
    PerLight,
}

/// The levels of a light that wants `w` with its wide level made at least `wide_floor` and
/// its fine level at least `fine_floor` (and at least the wide floor); a fine level as coarse
/// as the wide one is dropped.
fn floored(w: &Wanted, coarsest: u32, wide_floor: u32, fine_floor: u32) -> (u32, Option<u32>) {
    let wide = w.wide.min(coarsest).max(wide_floor);
    let fine = w.fine.map(|f| f.max(fine_floor).max(wide_floor));
    (wide, fine.filter(|&f| f < wide))
}

/// Texels of the tiles of `wanted` lights under the floors of [`floored`].
fn moments_texels(wanted: &[Wanted], map_size: u32, wide_floor: u32, fine_floor: u32) -> u64 {
    let coarsest = moment_levels(map_size) - 1;
    let area = |level: u32| {
        let s = (map_size >> level) as u64;
        s * s
    };
    wanted
        .iter()
        .map(|w| {
            let (wide, fine) = floored(w, coarsest, wide_floor, fine_floor);
            area(wide) + fine.map_or(0, area)
        })
        .sum()
}

/// The levels and tiles of a frame's lights within the `moments` and `depth` pools (module
/// docs). The moments: the fine tiles of contact hardening give way first, then the wide
/// ones, each by the smallest common floor on their levels that makes the tiles fit (a floor
/// halves the largest tiles first, and a fine level as coarse as its wide one is dropped), so
/// that the sharp wide maps of small regions (a sun) are the last to coarsen. The depth: each light's depth level is its finest moments level less
/// a common margin, the largest margin (finest depth) that fits, up to full-size depth for
/// every light. The pools must hold every light at the coarsest level (the shadow plan
/// checks this when it sizes them); if they do not, the coarsest levels are used regardless.
pub fn plan_frame(
    wanted: &[Wanted],
    map_size: u32,
    moments: Pool,
    depth: DepthPool,
) -> Vec<Planned> {
    let coarsest = moment_levels(map_size) - 1;
    // (wide floor, fine floor): the fine floor rises first, then the wide one.
    let mut floors = (0..=coarsest)
        .map(|f| (0, f))
        .chain((1..=coarsest).map(|w| (w, coarsest)));
    let (wide_floor, fine_floor) = floors
        .find(|&(w, f)| moments_texels(wanted, map_size, w, f) <= moments.texels())
        .unwrap_or((coarsest, coarsest));
    let levels: Vec<(u32, Option<u32>)> = wanted
        .iter()
        .map(|w| floored(w, coarsest, wide_floor, fine_floor))
        .collect();
    let finest = |&(wide, fine): &(u32, Option<u32>)| fine.unwrap_or(wide);
    let depth_levels: Vec<u32> = match depth {
        DepthPool::PerLight => vec![0; levels.len()],
        DepthPool::Shared(pool) => {
            let texels = |margin: u32| -> u64 {
                levels
                    .iter()
                    .map(|l| {
                        let s = (map_size >> finest(l).saturating_sub(margin)) as u64;
                        s * s
                    })
                    .sum()
            };
            let margin = (0..=coarsest)
                .rev()
                .find(|&m| texels(m) <= pool.texels())
                .unwrap_or(0);
            levels
                .iter()
                .map(|l| finest(l).saturating_sub(margin))
                .collect()
        }
    };

    let mut sizes = Vec::with_capacity(2 * levels.len());
    for &(wide, fine) in &levels {
        sizes.push(map_size >> wide);
        if let Some(f) = fine {
            sizes.push(map_size >> f);
        }
    }
    let (tiles, _) = pack(&sizes, moments.side);
    let depth_tiles = match depth {
        DepthPool::PerLight => (0..levels.len() as u32)
            .map(|i| Tile {
                page: i,
                origin: [0, 0],
                size: map_size,
            })
            .collect(),
        DepthPool::Shared(pool) => {
            let sizes: Vec<u32> = depth_levels.iter().map(|&d| map_size >> d).collect();
            pack(&sizes, pool.side).0
        }
    };
    let mut next = tiles.into_iter();
    levels
        .iter()
        .zip(depth_levels)
        .zip(depth_tiles)
        .map(|((&(wide, fine), depth), depth_tile)| {
            let wide_tile = next.next().expect("one tile per wide level");
            let fine_tile = fine.map(|_| next.next().expect("one tile per fine level"));
            Planned {
                wide,
                fine,
                depth,
                wide_tile,
                fine_tile,
                depth_tile,
            }
        })
        .collect()
}

/// Pools for `n` lights with maps of `map_size` texels (`fine`: with contact hardening's fine
/// tiles) within `budget_bytes` on a device whose largest 2-D texture is `max_dim` and whose
/// arrays hold at most `max_pages` layers: as many
/// pages as every light at full size needs, but no more than the budget pays for. A texel
/// costs `moments_texel_bytes` in the moments pool and 4 bytes in the depth pool, and each
/// pool may take at most `budget / (moments_texel_bytes + 4)` texels. Each pool's pages are
/// the size of `page_sides` that holds the most of what it needs, then allocates the
/// fewest texels (the larger on a tie). Every depth page is a render pass, so the depth pages
/// are the smallest that holds every light in one page when there is one, else the largest
/// that holds within a sixteenth as much as the best.
/// Returns `None` when the budget cannot hold every light at the coarsest level
/// ([`min_budget_bytes`] says how much would).
pub fn pools(
    n: usize,
    map_size: u32,
    fine: bool,
    max_dim: u32,
    max_pages: u32,
    moments_texel_bytes: u64,
    budget_bytes: u64,
) -> Option<(Pool, Pool)> {
    let full = map_size as u64 * map_size as u64;
    // A light has a fine tile only while its wide one is coarser: at most one full and one
    // quarter-size tile.
    let moments_need = n as u64 * if fine { full + full / 4 } else { full };
    let depth_need = n as u64 * full;
    let least = min_texels(n, map_size);
    let affordable = budget_bytes / (moments_texel_bytes + 4);
    let sides = page_sides(map_size, max_dim);
    // The pool of `side` for `need` texels, capped by the budget; None below `least`.
    let pool = |side: u32, need: u64| {
        let page = side as u64 * side as u64;
        let pages = need
            .div_ceil(page)
            .min(affordable / page)
            .min(max_pages as u64) as u32;
        let pool = Pool { side, pages };
        (pool.texels() >= least).then_some(pool)
    };
    // The pool that holds the most of `need`, then the one that allocates the least, then
    // the one of larger pages.
    let best = |need: u64| {
        sides
            .iter()
            .filter_map(|&side| pool(side, need))
            .min_by_key(|p| {
                (
                    need.saturating_sub(p.texels()),
                    p.texels(),
                    u32::MAX - p.side,
                )
            })
    };
    let moments = best(moments_need)?;
    // Depth: every page is a render pass, so the largest pages that hold within a sixteenth
    // as much as the best pool does (or the smallest single page that holds it all).
    let one_page = sides
        .iter()
        .rev()
        .filter_map(|&side| pool(side, depth_need))
        .find(|p| p.pages == 1 && p.texels() >= depth_need);
    let held = |p: &Pool| p.texels().min(depth_need);
    let most = held(&best(depth_need)?);
    let depth = one_page.or_else(|| {
        sides
            .iter()
            .filter_map(|&side| pool(side, depth_need))
            .find(|p| held(p) >= most - most / 16)
    })?;
    Some((moments, depth))
}

/// Texels of every light at the coarsest level (where no light keeps a fine tile).
fn min_texels(n: usize, map_size: u32) -> u64 {
    let s = (map_size >> (moment_levels(map_size) - 1)) as u64;
    n as u64 * s * s
}

/// The smallest budget in bytes at which [`pools`] succeeds: pages of the map's own size, as
/// many as every light at the coarsest level fills, for both pools.
pub fn min_budget_bytes(n: usize, map_size: u32, moments_texel_bytes: u64) -> u64 {
    let page = map_size as u64 * map_size as u64;
    min_texels(n, map_size).div_ceil(page) * page * (moments_texel_bytes + 4)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No two tiles of a page overlap and every tile lies inside its page.
    fn assert_disjoint(tiles: &[Tile], page: u32) {
        for (i, a) in tiles.iter().enumerate() {
            assert!(
                a.origin[0] + a.size <= page && a.origin[1] + a.size <= page,
                "{a:?}"
            );
            for b in &tiles[i + 1..] {
                let apart = a.page != b.page
                    || a.origin[0] + a.size <= b.origin[0]
                    || b.origin[0] + b.size <= a.origin[0]
                    || a.origin[1] + a.size <= b.origin[1]
                    || b.origin[1] + b.size <= a.origin[1];
                assert!(apart, "{a:?} overlaps {b:?}");
            }
        }
    }

    #[test]
    fn packed_tiles_are_disjoint_aligned_and_fill_pages_in_turn() {
        // A mix of edges from 256 down to 8 on pages of 512: 7 × 256² + 20 × 64² + 300 × 8²
        // = 458 752 + 81 920 + 19 200 texels; a page holds 262 144, so 3 pages.
        let mut sizes = vec![8u32; 300];
        sizes.extend([256; 7]);
        sizes.extend([64; 20]);
        sizes.rotate_left(111);
        let (tiles, pages) = pack(&sizes, 512);
        assert_eq!(pages, 3);
        assert_disjoint(&tiles, 512);
        for (t, &s) in tiles.iter().zip(&sizes) {
            assert_eq!(t.size, s);
            assert_eq!(t.origin[0] % s, 0, "{t:?} not on its own grid");
            assert_eq!(t.origin[1] % s, 0, "{t:?} not on its own grid");
        }
        // The first two pages are full: 4 tiles of 256² on page 0, 3 more and 16 of 64² on page 1.
        let area = |p: u32| -> u64 {
            tiles
                .iter()
                .filter(|t| t.page == p)
                .map(|t| t.size as u64 * t.size as u64)
                .sum()
        };
        assert_eq!(area(0), 512 * 512);
        assert_eq!(area(1), 512 * 512);
        assert_eq!(area(2), 4 * 64 * 64 + 300 * 8 * 8);
    }

    #[test]
    fn morton_decode_walks_the_z_order() {
        let first: Vec<(u32, u32)> = (0..8).map(morton_decode).collect();
        assert_eq!(
            first,
            [
                (0, 0),
                (1, 0),
                (0, 1),
                (1, 1),
                (2, 0),
                (3, 0),
                (2, 1),
                (3, 1)
            ]
        );
        assert_eq!(morton_decode(0b1110_0100), (0b1010, 0b1100));
    }

    #[test]
    fn page_sides_are_the_map_times_powers_of_two() {
        assert_eq!(page_sides(512, 16384), [1024, 512]);
        assert_eq!(page_sides(96, 16384), [768, 384, 192, 96]);
        assert_eq!(page_sides(2048, 16384), [2048]);
        assert_eq!(page_sides(128, 256), [256, 128]);
    }

    /// A pool of `pages` pages of `side` texels.
    fn pool(side: u32, pages: u32) -> Pool {
        Pool { side, pages }
    }

    #[test]
    fn under_the_budget_every_light_keeps_what_it_asks_for() {
        let wanted = [
            Wanted {
                wide: 0,
                fine: None,
            },
            Wanted {
                wide: 3,
                fine: Some(0),
            },
            Wanted {
                wide: 2,
                fine: Some(0),
            },
        ];
        let plan = plan_frame(&wanted, 128, pool(256, 4), DepthPool::Shared(pool(256, 4)));
        let got: Vec<(u32, Option<u32>, u32)> =
            plan.iter().map(|p| (p.wide, p.fine, p.depth)).collect();
        assert_eq!(got, [(0, None, 0), (3, Some(0), 0), (2, Some(0), 0)]);
        assert_eq!(plan[1].wide_tile.size, 16);
        assert_eq!(plan[1].fine_tile.unwrap().size, 128);
        assert_eq!(plan[2].depth_tile.size, 128);
    }

    #[test]
    fn over_the_budget_the_largest_tiles_halve_first() {
        // 64 lights of 128² maps; one in four sharp (level 0), the rest coarse (level 2, 32²),
        // no fine tiles: 16 · 128² + 48 · 32² = 311 296 texels wanted. A pool of 4 pages of
        // 128² (65 536 texels) forces a floor: level 1 gives 16 · 64² + 48 · 32² = 114 688,
        // still too much; level 2 gives 64 · 32² = 65 536, which fits exactly.
        let wanted: Vec<Wanted> = (0..64)
            .map(|i| Wanted {
                wide: if i % 4 == 0 { 0 } else { 2 },
                fine: None,
            })
            .collect();
        let plan = plan_frame(&wanted, 128, pool(128, 4), DepthPool::Shared(pool(128, 4)));
        assert!(plan.iter().all(|p| p.wide == 2), "{:?}", plan[0]);
        assert!(plan.iter().map(|p| p.wide_tile.page).max() == Some(3));
        assert_disjoint(&plan.iter().map(|p| p.wide_tile).collect::<Vec<_>>(), 128);
        // Depth: the full 128² for 64 lights is 16 pages; the pool of 4 takes depth at the
        // moments' own level (margin 0): 64 · 32².
        assert!(plan.iter().all(|p| p.depth == 2 && p.depth_tile.size == 32));
        // With 16 pages of depth (262 144 texels) it is one level finer than the moments
        // (64 · 64² = 262 144 fits, 64 · 128² does not); with 64 pages the full size.
        let roomy = plan_frame(&wanted, 128, pool(128, 4), DepthPool::Shared(pool(128, 16)));
        assert!(roomy
            .iter()
            .all(|p| p.depth == 1 && p.depth_tile.size == 64));
        let full = plan_frame(&wanted, 128, pool(128, 4), DepthPool::Shared(pool(128, 64)));
        assert!(full.iter().all(|p| p.depth == 0));
    }

    #[test]
    fn the_fine_tiles_give_way_before_the_sharp_wide_ones() {
        // 4 small regions (a sun: wide level 0, no fine tile) and 60 large ones (wide level 3,
        // fine level 0) of 128² maps: 4 · 128² + 60 · (16² + 128²) = 1 064 960 texels wanted.
        // In 8 pages of 128² (131 072 texels) the fine floor rises to 3, where the fine tiles
        // go (4 · 128² + 60 · 16² = 80 896 fit), and the sun keeps its full-size maps.
        let mut wanted = vec![
            Wanted {
                wide: 0,
                fine: None
            };
            4
        ];
        wanted.extend(vec![
            Wanted {
                wide: 3,
                fine: Some(0)
            };
            60
        ]);
        let plan = plan_frame(&wanted, 128, pool(128, 8), DepthPool::PerLight);
        assert!(plan[..4]
            .iter()
            .all(|p| p.wide == 0 && p.wide_tile.size == 128));
        assert!(plan[4..].iter().all(|p| p.wide == 3 && p.fine.is_none()));
        // With 16 pages (262 144 texels) the fine tiles stay, at level 2: level 1 would need
        // 60 · (16² + 64²) + 4 · 128² = 326 656 texels, level 2 needs 60 · (16² + 32²) +
        // 65 536 = 142 336.
        let plan = plan_frame(&wanted, 128, pool(128, 16), DepthPool::PerLight);
        assert!(plan[..4].iter().all(|p| p.wide == 0));
        assert!(plan[4..].iter().all(|p| p.fine == Some(2)), "{:?}", plan[4]);
    }

    #[test]
    fn a_floor_as_coarse_as_the_wide_level_drops_the_fine_tile() {
        let wanted = vec![
            Wanted {
                wide: 1,
                fine: Some(0)
            };
            8
        ];
        // Wanted: 8 · (64² + 128²) = 163 840 texels; 2 pages of 128² hold 32 768. A floor of
        // 1 makes the fine level as coarse as the wide one, so the fine tiles go and
        // 8 · 64² = 32 768 texels fit exactly.
        let plan = plan_frame(&wanted, 128, pool(128, 2), DepthPool::PerLight);
        assert!(
            plan.iter().all(|p| p.wide == 1 && p.fine.is_none()),
            "{:?}",
            plan[0]
        );
        assert!(plan
            .iter()
            .all(|p| p.depth == 0 && p.depth_tile.size == 128));
        assert_eq!(plan[5].depth_tile.page, 5);
    }

    #[test]
    fn pools_follow_the_lights_up_to_the_budget() {
        // 6 lights of 512² with fine tiles: at most a full and a quarter-size tile each,
        // 6 · 1.25 · 512² = 1.875 Mi texels, 2 pages of 1024² (8 of 512² allocate as much);
        // depth 1.5 Mi texels: 2 pages of 1024² (2 passes) rather than exactly 6 of 512².
        let (m, d) = pools(6, 512, true, 16384, 2048, 8, 512 << 20).unwrap();
        assert_eq!((m.side, m.pages), (1024, 2));
        assert_eq!((d.side, d.pages), (1024, 2));
        // 4096 lights: the budget affords 512 MiB / 12 bytes = 44.7 Mi texels per pool: 170
        // pages of 512² hold more of it than 42 of 1024²; for the depth 42 passes hold within
        // 1.2 % of what 170 would.
        let (m, d) = pools(4096, 512, true, 16384, 2048, 8, 512 << 20).unwrap();
        assert_eq!((m.side, m.pages, d.side, d.pages), (512, 170, 1024, 42));
        assert!(m.texels() * 8 + d.texels() * 4 <= 512 << 20);
        // A device of 100 array layers: 42 pages of 1024² hold more than 100 of 512².
        let (m, _) = pools(4096, 512, true, 16384, 100, 8, 512 << 20).unwrap();
        assert_eq!((m.side, m.pages), (1024, 42));
        // A few small maps get the smallest page that holds them all: 3 · (64² + 32²) = 15 360
        // texels fit one page of 128² (16 384); a page of 256² would hold four times that.
        let (m, d) = pools(3, 64, true, 16384, 2048, 8, 512 << 20).unwrap();
        assert_eq!((m.side, m.pages, d.pages), (128, 1, 1));
        // The coarsest level of 512² is 8² (and keeps no fine tile): 4096 lights · 8² = 256 Ki
        // texels, one page of 512² per pool at 12 bytes a texel (moments and depth): 3 MiB.
        assert_eq!(min_budget_bytes(4096, 512, 8), 3 << 20);
        assert!(pools(4096, 512, true, 16384, 2048, 8, (3 << 20) - 1).is_none());
        let (m, d) = pools(4096, 512, true, 16384, 2048, 8, 3 << 20).unwrap();
        assert_eq!((m.side, m.pages, d.pages), (512, 1, 1));
    }
}
