//! The planning half of the shadow maps (`pemlight_gpu::render::shadow`, whose module docs
//! explain the choices), without a device: what the maps of `n` lights need on a device of
//! given limits ([`plan_shadows`], [`plan_bytes`]), and how each light's maps are made in a
//! frame ([`plan_frame_shadows`]: its view, its levels and tiles within the budget, its blur
//! kernels, and the batches the blur runs in).

use super::atlas::{self, DepthPool, Planned, Pool, Tile, Wanted};
use super::{
    blur_at_level, blur_level, fit_on_level, fit_snapped, gaussian_half_kernel, penumbra_sigma,
    penumbra_slope, BlurLevel, FINE_SIGMA_TEXELS, MAX_BLUR_RADIUS,
};
use crate::scene::settings::{ShadowFormat, ShadowSettings};
use crate::shadow_fit::{occluder_bounds, FitMesh, Hexahedron, ShadowFit};
use glam::Vec3;

/// Alignment in bytes of the rows of a buffer copied into a texture (wgpu's
/// `COPY_BYTES_PER_ROW_ALIGNMENT`): the blur writes its output rows padded to it.
pub const COPY_ROW_ALIGNMENT: u32 = 256;

/// Bytes the blur's two scratch buffers may take together (they are sized for one batch).
pub const SCRATCH_BUDGET_BYTES: u64 = 64 << 20;

/// Bytes per moments texel of `format`.
pub fn texel_bytes(format: ShadowFormat) -> u64 {
    match format {
        ShadowFormat::Rg32f => 8,
        ShadowFormat::Rg16f => 4,
    }
}

/// Bytes of one row of a moments level of `size` texels, padded to [`COPY_ROW_ALIGNMENT`].
pub fn level_row_bytes(size: u32, format: ShadowFormat) -> u32 {
    (size * texel_bytes(format) as u32).div_ceil(COPY_ROW_ALIGNMENT) * COPY_ROW_ALIGNMENT
}

/// The device limits the shadow maps depend on (wgpu's names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadowLimits {
    /// Largest width and height of a 2-D texture.
    pub max_texture_dimension_2d: u32,
    /// Layers of one array texture.
    pub max_texture_array_layers: u32,
    /// Largest storage-buffer binding in bytes.
    pub max_storage_buffer_binding_size: u64,
    /// Largest buffer in bytes.
    pub max_buffer_size: u64,
    /// Workgroups per dispatch dimension (a blur batch dispatches its tiles along z).
    pub max_compute_workgroups_per_dimension: u32,
}

/// Where the depth maps are rendered (`pemlight_gpu::render::shadow::ShadowStrategy`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthLayout {
    /// Tiles of a few shared depth pages, packed like the moments.
    Atlas,
    /// One full-size depth layer per light.
    PerLayer,
}

/// What the shadow maps of `n` lights need on a device, checked ([`plan_shadows`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadowPlan {
    /// Pages of the moments atlas.
    pub moments: Pool,
    /// Where the depth maps go: a shared pool of pages (atlas) or one page per light.
    pub depth: DepthPool,
    /// Edge of a depth page in texels.
    pub depth_side: u32,
    /// Pages (layers) of the depth texture.
    pub depth_pages: u32,
    /// Tiles per blur batch.
    pub batch: u32,
    /// Bytes per row of the blur output for a full-size map (the texture row padded to 256).
    pub out_row_bytes: u32,
}

/// Why [`plan_shadows`] refuses: each names the flag and the limit, and what fits.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// The map size is 0, beyond `max_texture_dimension_2d`, or its blur scratch does not
    /// fit one storage binding.
    #[error("--shadow-map {size}: {reason}")]
    MapSize {
        /// Requested texels per side.
        size: u32,
        /// What is wrong with it, naming the limit and the largest size that fits.
        reason: String,
    },
    /// One depth layer per light needs more layers than the device has.
    #[error(
        "--lights {lights} needs {lights} depth layers with --shadow-strategy per-layer, but \
         the device's max_texture_array_layers is {max_layers}; at most --lights \
         {max_layers} fits"
    )]
    DepthLayers {
        /// The number of lights.
        lights: usize,
        /// The device's `max_texture_array_layers`.
        max_layers: usize,
    },
    /// The budget cannot hold every light at its coarsest level.
    #[error("--shadow-budget {budget_mib} MiB: {reason}")]
    Budget {
        /// The budget given.
        budget_mib: u32,
        /// What it cannot hold and what would.
        reason: String,
    },
}

/// Checks `n` shadow maps of `settings` against `limits` and sizes their pools within
/// `settings.budget_mib`, their depth laid out as `depth` says.
///
/// Errors: [`PlanError::MapSize`] for a size of 0, beyond `max_texture_dimension_2d`, or
/// whose scratch row does not fit `max_storage_buffer_binding_size` (naming the largest size
/// that fits); [`PlanError::Budget`] when the budget cannot hold every light at its coarsest
/// level; [`PlanError::DepthLayers`] when per-layer depth's `n` layers exceed
/// `max_texture_array_layers`.
pub fn plan_shadows(
    limits: &ShadowLimits,
    n: usize,
    settings: &ShadowSettings,
    depth: DepthLayout,
) -> Result<ShadowPlan, PlanError> {
    let m = settings.map_size;
    let max_dim = limits.max_texture_dimension_2d;
    if m == 0 || m > max_dim {
        return Err(PlanError::MapSize {
            size: m,
            reason: format!(
                "must be between 1 and the device's max_texture_dimension_2d of {max_dim}"
            ),
        });
    }
    // One full-size map of the f32 scratch (and of the output) must fit one storage binding.
    let max_binding = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    let layer_scratch = m as u64 * m as u64 * 8;
    if layer_scratch > max_binding {
        let largest = ((max_binding / 8) as f64).sqrt() as u64;
        return Err(PlanError::MapSize {
            size: m,
            reason: format!(
                "one map's blur scratch needs {layer_scratch} bytes, but the device's \
                 max_storage_buffer_binding_size is {max_binding}; at most --shadow-map \
                 {largest} fits"
            ),
        });
    }
    let max_layers = limits.max_texture_array_layers as usize;
    if depth == DepthLayout::PerLayer && n > max_layers {
        return Err(PlanError::DepthLayers {
            lights: n,
            max_layers,
        });
    }
    let fine = settings.contact && settings.blur;
    let texel = texel_bytes(settings.format);
    let budget = (settings.budget_mib as u64) << 20;
    let pools = atlas::pools(n, m, fine, max_dim, max_layers as u32, texel, budget);
    let Some((moments, shared_depth)) = pools else {
        let least = atlas::min_budget_bytes(n, m, texel);
        return Err(PlanError::Budget {
            budget_mib: settings.budget_mib,
            reason: format!(
                "cannot hold the shadow maps of {n} lights of {m}² texels even at their \
                 coarsest level; at least {} MiB is needed (or fewer --lights)",
                least.div_ceil(1 << 20)
            ),
        });
    };
    let (depth, depth_side, depth_pages) = match depth {
        DepthLayout::Atlas => (
            DepthPool::Shared(shared_depth),
            shared_depth.side,
            shared_depth.pages,
        ),
        DepthLayout::PerLayer => (DepthPool::PerLight, m, n as u32),
    };
    let align = COPY_ROW_ALIGNMENT as u64;
    let out_row_bytes = (m as u64 * texel).div_ceil(align) * align;
    let tile_bytes = layer_scratch + out_row_bytes * m as u64;
    let by_budget = (SCRATCH_BUDGET_BYTES / tile_bytes).max(1);
    let by_binding = max_binding / (layer_scratch.max(out_row_bytes * m as u64));
    let by_dispatch = limits.max_compute_workgroups_per_dimension as u64;
    let batch = by_budget
        .min(by_binding)
        .min(by_dispatch)
        .clamp(1, n.max(1) as u64) as u32;
    Ok(ShadowPlan {
        moments,
        depth,
        depth_side,
        depth_pages,
        batch,
        out_row_bytes: out_row_bytes as u32,
    })
}

/// Bytes of the shadow resources of a plan: (depth pages, moments atlas, blur scratch).
pub fn plan_bytes(plan: &ShadowPlan, settings: &ShadowSettings) -> (u64, u64, u64) {
    let m = settings.map_size as u64;
    let p = plan.depth_side as u64;
    let depth = p * p * plan.depth_pages as u64 * 4;
    let moments = plan.moments.texels() * texel_bytes(settings.format);
    let scratch = plan.batch as u64 * (m * m * 8 + plan.out_row_bytes as u64 * m);
    (depth, moments, scratch)
}

/// How a light's moments are kept in a frame, for the shading pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightShadow {
    /// Tile of the wide moments in the atlas.
    pub wide_tile: Tile,
    /// Tile of the fine moments (the wide tile without contact hardening).
    pub fine_tile: Tile,
    /// World-space σ of the wide blur.
    pub sigma_wide: f32,
    /// World-space σ of the fine blur.
    pub sigma_fine: f32,
    /// Penumbra σ per metre of blocker distance ([`penumbra_slope`]).
    pub slope: f32,
    /// World-space depth range of the light's view.
    pub depth_range: f32,
    /// Whether the light has fine moments to harden contacts with.
    pub contact: bool,
}

/// How one blur entry (a light's wide or fine moments) is made in a frame
/// ([`super::blur_moments`] is its CPU twin).
#[derive(Clone, Debug, PartialEq)]
pub struct EntryBlur {
    /// Edge of the light's depth tile in texels.
    pub depth_size: u32,
    /// Levels between the depth and the moments (the box prefilter is `2^levels` a side).
    pub levels: u32,
    /// One-sided row kernel.
    pub kx: Vec<f32>,
    /// One-sided column kernel.
    pub ky: Vec<f32>,
    /// The moments' tile.
    pub tile: Tile,
}

/// One blur batch of a frame: entries `order[first..first + lights.len()]`, all with tiles
/// of `size` texels made from depth `level` levels finer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Batch {
    /// Index in the frame's entry order of the batch's first entry.
    pub first: u32,
    /// The batch's entries.
    pub lights: Vec<u32>,
    /// Edge in texels of the batch's tiles.
    pub size: u32,
    /// Levels between the batch's depth and its moments.
    pub level: u32,
}

/// Floats of one entry's kernels in the frame's weight table: the row kernel, then the
/// column kernel, each of [`MAX_BLUR_RADIUS`] + 1 weights.
pub const ENTRY_WEIGHTS: usize = 2 * (MAX_BLUR_RADIUS as usize + 1);

/// Where entry `e`'s row and column kernels start in the weight table.
pub fn weight_offsets(e: usize) -> (usize, usize) {
    let at = e * ENTRY_WEIGHTS;
    (at, at + ENTRY_WEIGHTS / 2)
}

/// The shadow maps of a frame as [`plan_frame_shadows`] makes them.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameShadows {
    /// Per light its fit (its `light_from_world` is what the shading pass tests against;
    /// `draw` all false when nothing it could cast is seen) and how its moments are kept.
    pub lights: Vec<(ShadowFit, LightShadow)>,
    /// Per light its levels and tiles.
    pub planned: Vec<Planned>,
    /// Per blur entry (the wide ones of every light, then with contact hardening its fine
    /// ones) how it is blurred; `None` for a light without fine moments.
    pub blurs: Vec<Option<EntryBlur>>,
    /// The kernels of every entry, [`ENTRY_WEIGHTS`] floats each ([`weight_offsets`]).
    pub weights: Vec<f32>,
    /// The entries in the order the blur runs them.
    pub order: Vec<u32>,
    /// The batches, each a run of `order`.
    pub batches: Vec<Batch>,
    /// Per depth page, the lights whose depth tiles it holds.
    pub page_lights: Vec<Vec<u32>>,
}

/// The entry of light `i`'s fine moments among `capacity` lights.
pub fn fine_entry(capacity: usize, i: usize) -> usize {
    capacity + i
}

/// Fits every light to the `meshes` as the camera's `frustum` sees them, chooses its blur
/// levels and kernels within `plan`'s pools, and cuts the blur into batches (the frame half
/// of the shadow maps). `lights` gives (direction towards the light, solid angle in sr) per
/// light; `capacity` is the number of lights the maps were made for (the fine entry of light
/// `i` is `capacity + i`); only the first `capacity` of `lights` get maps.
pub fn plan_frame_shadows(
    plan: &ShadowPlan,
    settings: &ShadowSettings,
    capacity: usize,
    lights: &[(Vec3, f64)],
    meshes: &[FitMesh],
    frustum: Option<&Hexahedron>,
) -> FrameShadows {
    let occluders = occluder_bounds(meshes);
    let m = settings.map_size;
    let n = capacity.min(lights.len());
    let with_fine = settings.contact && settings.blur;
    let entries = if with_fine { 2 * capacity } else { capacity };
    let fine_wanted = blur_level([FINE_SIGMA_TEXELS; 2], m).level;

    // 1. Each light's view and the levels its penumbra asks for.
    let mut sigmas = Vec::with_capacity(n);
    let mut fits = Vec::with_capacity(n);
    let mut wanted = Vec::with_capacity(n);
    for &(direction, solid_angle) in &lights[..n] {
        let sigma = if settings.blur {
            penumbra_sigma(solid_angle, occluders, settings.blur_scale)
        } else {
            0.0
        };
        let fit = fit_snapped(direction, meshes, frustum, m, sigma);
        let texel = fit.extent / m as f32;
        let wide = blur_level([sigma / texel.x, sigma / texel.y], m).level;
        wanted.push(Wanted {
            wide,
            fine: (with_fine && fine_wanted < wide).then_some(fine_wanted),
        });
        sigmas.push(sigma);
        fits.push(fit);
    }

    // 2. Their levels and tiles within the budget.
    let planned = atlas::plan_frame(&wanted, m, plan.moments, plan.depth);

    // 3. The blur of every entry; a light the budget sent to a coarser level is refitted
    // on that level's grid.
    let mut weights = vec![0.0f32; entries * ENTRY_WEIGHTS];
    let mut blurs: Vec<Option<EntryBlur>> = vec![None; entries];
    // (entry, depth levels, tile size) of every blur to run.
    let mut runs: Vec<(u32, u32, u32)> = Vec::with_capacity(entries);
    let mut out = Vec::with_capacity(n);
    for (i, p) in planned.iter().enumerate() {
        let (direction, solid_angle) = lights[i];
        let sigma = sigmas[i];
        if p.wide > wanted[i].wide {
            fits[i] = fit_on_level(direction, meshes, frustum, m, sigma, p.wide);
        }
        let mut fit = fits[i].clone();
        if !fit.casts {
            // Nothing it could cast is seen: leave its map empty (every point lit).
            fit.draw.iter_mut().for_each(|d| *d = false);
        }
        let texel = fit.extent / m as f32;
        let mut set_entry = |e: usize, level: &BlurLevel, tile: Tile| {
            let kx = gaussian_half_kernel(level.sigma[0]);
            let ky = gaussian_half_kernel(level.sigma[1]);
            let (wx, wy) = weight_offsets(e);
            weights[wx..wx + kx.len()].copy_from_slice(&kx);
            weights[wy..wy + ky.len()].copy_from_slice(&ky);
            let levels = level.level - p.depth;
            runs.push((e as u32, levels, tile.size));
            blurs[e] = Some(EntryBlur {
                depth_size: p.depth_tile.size,
                levels,
                kx,
                ky,
                tile,
            });
        };
        let wide = blur_at_level([sigma / texel.x, sigma / texel.y], p.wide, p.depth);
        set_entry(i, &wide, p.wide_tile);
        // World σ of a blur: the one asked for, or more where the budget's level has a
        // box wider than it (computed only then, so that under the budget the values are
        // exactly those asked for).
        let coarsened = p.wide > wanted[i].wide || p.depth > 0;
        let widest = |b: &BlurLevel, asked: f32| {
            if !coarsened {
                return asked;
            }
            let [x, y] = b.total_sigma(p.depth);
            (x * texel.x).max(y * texel.y).max(asked)
        };
        let mut shadow = LightShadow {
            wide_tile: p.wide_tile,
            fine_tile: p.wide_tile,
            sigma_wide: widest(&wide, sigma),
            sigma_fine: 0.0,
            slope: penumbra_slope(solid_angle, settings.blur_scale),
            depth_range: fit.depth_range,
            contact: false,
        };
        shadow.sigma_fine = shadow.sigma_wide;
        if let (Some(level), Some(tile)) = (p.fine, p.fine_tile) {
            let fine = blur_at_level([FINE_SIGMA_TEXELS; 2], level, p.depth);
            set_entry(fine_entry(capacity, i), &fine, tile);
            shadow.fine_tile = tile;
            shadow.sigma_fine = widest(&fine, FINE_SIGMA_TEXELS * texel.x.max(texel.y));
            shadow.contact = true;
        }
        out.push((fit, shadow));
    }
    let mut page_lights = vec![Vec::new(); plan.depth_pages as usize];
    for (i, p) in planned.iter().enumerate() {
        page_lights[p.depth_tile.page as usize].push(i as u32);
    }
    let (order, batches) = cut_batches(runs, plan.batch);
    FrameShadows {
        lights: out,
        planned,
        blurs,
        weights,
        order,
        batches,
        page_lights,
    }
}

/// The blur order and batches of `runs` (entry, depth levels, tile size): the entries
/// sorted by depth levels, then largest tiles first (stable, so by entry within a class),
/// cut into runs of at most `max_batch` entries of one class.
pub fn cut_batches(mut runs: Vec<(u32, u32, u32)>, max_batch: u32) -> (Vec<u32>, Vec<Batch>) {
    runs.sort_by_key(|&(_, levels, size)| (levels, std::cmp::Reverse(size)));
    let order: Vec<u32> = runs.iter().map(|&(e, _, _)| e).collect();
    let mut batches: Vec<Batch> = Vec::new();
    for (at, &(entry, level, size)) in runs.iter().enumerate() {
        match batches.last_mut() {
            Some(b)
                if b.level == level && b.size == size && (b.lights.len() as u32) < max_batch =>
            {
                b.lights.push(entry)
            }
            _ => batches.push(Batch {
                first: at as u32,
                lights: vec![entry],
                size,
                level,
            }),
        }
    }
    (order, batches)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> ShadowLimits {
        ShadowLimits {
            max_texture_array_layers: 256,
            max_texture_dimension_2d: 8192,
            max_storage_buffer_binding_size: 128 << 20,
            max_buffer_size: 256 << 20,
            max_compute_workgroups_per_dimension: 65535,
        }
    }

    /// Bad sizes and counts name the flag, the limit and what fits.
    #[test]
    fn plan_refuses_what_the_device_cannot_hold() {
        let s = ShadowSettings::default();
        // The atlas holds more lights than the device has array layers; one depth layer per
        // light does not.
        assert!(plan_shadows(&limits(), 4096, &s, DepthLayout::Atlas).is_ok());
        let e = plan_shadows(&limits(), 257, &s, DepthLayout::PerLayer).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("--lights 257"), "{msg}");
        assert!(msg.contains("per-layer"), "{msg}");
        assert!(msg.contains("max_texture_array_layers is 256"), "{msg}");
        assert!(msg.contains("at most --lights 256"), "{msg}");
        // 4096 lights of 512² maps need at least 4096 · 8² texels (their coarsest level) of
        // moments and as many of depth: one 512² page each, 3 MiB at 8 + 4 bytes a texel.
        let tight = ShadowSettings { budget_mib: 2, ..s };
        let msg = plan_shadows(&limits(), 4096, &tight, DepthLayout::Atlas)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("--shadow-budget 2 MiB"), "{msg}");
        assert!(msg.contains("at least 3 MiB"), "{msg}");
        let enough = ShadowSettings { budget_mib: 3, ..s };
        assert!(plan_shadows(&limits(), 4096, &enough, DepthLayout::Atlas).is_ok());
        let zero = ShadowSettings { map_size: 0, ..s };
        let msg = plan_shadows(&limits(), 4, &zero, DepthLayout::Atlas)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("--shadow-map 0"), "{msg}");
        let huge = ShadowSettings {
            map_size: 8192,
            ..s
        };
        let msg = plan_shadows(&limits(), 4, &huge, DepthLayout::Atlas)
            .unwrap_err()
            .to_string();
        // 8192² · 8 bytes = 512 MiB > 128 MiB: at most √(16 Mi) = 4096 fits.
        assert!(msg.contains("max_storage_buffer_binding_size"), "{msg}");
        assert!(msg.contains("at most --shadow-map 4096"), "{msg}");
        let wide = ShadowSettings {
            map_size: 9000,
            ..s
        };
        let msg = plan_shadows(&limits(), 4, &wide, DepthLayout::Atlas)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("max_texture_dimension_2d of 8192"), "{msg}");
    }

    /// Batches respect the scratch budget and the binding limit; rows are padded to 256 bytes.
    #[test]
    fn plan_batches_fit_the_budget() {
        let s = ShadowSettings {
            map_size: 512,
            ..ShadowSettings::default()
        };
        let plan = plan_shadows(&limits(), 64, &s, DepthLayout::PerLayer).unwrap();
        assert_eq!(plan.out_row_bytes, 512 * 8);
        let per_layer = 512 * 512 * 8 * 2;
        assert_eq!(plan.batch as u64, SCRATCH_BUDGET_BYTES / per_layer);
        let (_, _, scratch) = plan_bytes(&plan, &s);
        assert!(scratch <= SCRATCH_BUDGET_BYTES);
        let small = ShadowSettings {
            map_size: 20,
            format: ShadowFormat::Rg16f,
            ..s
        };
        let plan = plan_shadows(&limits(), 3, &small, DepthLayout::Atlas).unwrap();
        assert_eq!(plan.out_row_bytes, 256);
        assert_eq!(plan.batch, 3);
        assert_eq!(level_row_bytes(20, ShadowFormat::Rg16f), 256);
        assert_eq!(level_row_bytes(64, ShadowFormat::Rg32f), 512);
        // A dispatch reaches at most max_compute_workgroups_per_dimension tiles.
        let few = ShadowLimits {
            max_compute_workgroups_per_dimension: 2,
            ..limits()
        };
        assert_eq!(
            plan_shadows(&few, 3, &small, DepthLayout::Atlas)
                .unwrap()
                .batch,
            2
        );
    }

    /// The pools grow with the lights up to the budget and never past it; under it they hold
    /// every light at full size.
    #[test]
    fn plan_pools_stay_within_the_budget() {
        let s = ShadowSettings::default();
        let mib = 1u64 << 20;
        // 64 lights of 512² with fine tiles: at most 64 · (512² + 256²) texels of moments = 20
        // pages of 1024², 16 of depth; 20 · 8 MiB + 16 · 4 MiB = 224 MiB, under the default.
        let plan = plan_shadows(&limits(), 64, &s, DepthLayout::Atlas).unwrap();
        assert_eq!((plan.moments.side, plan.moments.pages), (1024, 20));
        assert_eq!(plan.depth_pages, 16);
        let (depth, moments, _) = plan_bytes(&plan, &s);
        assert_eq!(depth + moments, 224 * mib);
        for n in [256, 1024, 4096, 16384] {
            let plan = plan_shadows(&limits(), n, &s, DepthLayout::Atlas).unwrap();
            let (depth, moments, _) = plan_bytes(&plan, &s);
            assert!(
                depth + moments <= (s.budget_mib as u64) * mib,
                "{n} lights: {depth} + {moments} bytes"
            );
        }
        // Without fine tiles (no contact hardening) the moments pool halves.
        let plain = ShadowSettings {
            contact: false,
            ..s
        };
        let plan = plan_shadows(&limits(), 64, &plain, DepthLayout::Atlas).unwrap();
        assert_eq!(plan.moments.pages, 16);
    }

    /// Entries run by depth levels, largest tiles first, in batches of one class and at most
    /// the batch size; the batches cover the order exactly.
    #[test]
    fn batches_hold_one_class_each() {
        // (entry, depth levels, tile size)
        let runs = vec![
            (0, 1, 64),
            (1, 0, 128),
            (2, 0, 64),
            (3, 0, 128),
            (4, 1, 64),
            (5, 0, 128),
            (6, 1, 64),
        ];
        let (order, batches) = cut_batches(runs, 2);
        assert_eq!(order, [1, 3, 5, 2, 0, 4, 6]);
        let classes: Vec<(u32, u32, Vec<u32>, u32)> = batches
            .iter()
            .map(|b| (b.first, b.level, b.lights.clone(), b.size))
            .collect();
        assert_eq!(
            classes,
            [
                (0, 0, vec![1, 3], 128),
                (2, 0, vec![5], 128),
                (3, 0, vec![2], 64),
                (4, 1, vec![0, 4], 64),
                (6, 1, vec![6], 64),
            ]
        );
        assert!(cut_batches(Vec::new(), 4).1.is_empty());
    }

    /// Each entry's two kernels have room for the widest radius and do not overlap the next
    /// entry's.
    #[test]
    fn weight_offsets_leave_room_for_the_widest_kernel() {
        assert_eq!(weight_offsets(0), (0, MAX_BLUR_RADIUS as usize + 1));
        let (x1, y1) = weight_offsets(1);
        assert_eq!(x1, ENTRY_WEIGHTS);
        assert_eq!(y1 + MAX_BLUR_RADIUS as usize + 1, weight_offsets(2).0);
        assert_eq!(fine_entry(64, 3), 67);
    }
}
