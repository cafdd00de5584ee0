// Variance shadow maps, step 2 of 2: moments and their separable Gaussian blur
// (render/shadow.rs; Knuth et al. 2014 §3.3: "a Gaussian filter over the entire depth
// texture" whose size follows the region's solid angle; Donnelly & Lauritzen 2006).
//
// Each light's moments are made at the MIP level `level` of its map chosen on the CPU so that
// its blur is a few texels wide there (render::shadow::blur_level): a level-k texel holds the
// mean of the moments (z, z²) of the 2^k × 2^k depth texels under it (a box prefilter, exact
// for moments), and the Gaussian at that level has the standard deviation that makes the
// total variance the one asked for. Lights are processed in batches of one level
// (workgroup_id.z = layer of the batch; light = order[batch.first + layer]), so the scratch
// buffers stay within the device's storage-binding limit whatever N is.
//   blur_h: forms the level's moments from the light's depth (its layer, or its tile of an
//           atlas page) and blurs them along rows into `temp` (f32 pairs);
//   blur_v: blurs `temp` along columns and writes `out` laid out exactly as the rows of that
//           level of the moments texture (rg32float: two f32 words a texel; rg16float: one
//           word of two halves, pack2x16float; rows padded to the 256-byte copy alignment),
//           from which a buffer-to-texture copy per light fills its layer's level. (A storage
//           write of rg16float would need an adapter-specific feature; the copy needs none.)
// Both kernels stage their row (column) segment plus the kernel's reach in workgroup memory.
// Taps beyond the map's edge repeat the edge texel (clamp to edge).
//
// Weights: w[0..=r] of the one-sided, normalised kernel (w0 + 2 Σ_{k≥1} w_k = 1), computed on
// the CPU (render::shadow::gaussian_half_kernel), r ≤ MAX_RADIUS.

// Texels per workgroup along the blurred axis.
const WG: u32 = 64u;
// The largest kernel radius (the Rust `render::shadow::MAX_BLUR_RADIUS`).
const MAX_RADIUS: u32 = 32u;

// Twin of the Rust `render::shadow::BlurBatch` (layout checked by tests/render_layout.rs).
struct BlurBatch {
    // Index in `order` of the batch's first light.
    first: u32,
    // Layers (lights) in the batch.
    layers: u32,
    // Edge in texels of the batch's level.
    size: u32,
    // 1 when `out` takes rg16float texels (pack2x16float), 0 for rg32float.
    packed_f16: u32,
    // 32-bit words per row of `out` (the level's texture row, padded to the copy alignment).
    out_row_words: u32,
    // The MIP level of the batch: each level texel covers 2^level depth texels a side.
    level: u32,
    // Padding to 32 bytes.
    _pad0: u32,
    // Padding to 32 bytes.
    _pad1: u32,
}

// Twin of the Rust `render::shadow::BlurLight` (layout checked by tests/render_layout.rs).
struct BlurLight {
    // Texel origin of the light's map in its depth page (non-zero in an atlas).
    origin: vec2<u32>,
    // Layer of the depth texture that holds the light's map.
    source_layer: u32,
    // Kernel radius along rows (x), in texels of the light's level.
    radius_x: u32,
    // Kernel radius along columns (y), in texels of the light's level.
    radius_y: u32,
    // Index in `weights` of w[0] of the row kernel.
    weights_x: u32,
    // Index in `weights` of w[0] of the column kernel.
    weights_y: u32,
    // Padding to 32 bytes.
    _pad: u32,
}

@group(0) @binding(0) var<uniform> batch: BlurBatch;
@group(0) @binding(1) var<storage, read> blur_lights: array<BlurLight>;
@group(0) @binding(2) var<storage, read> weights: array<f32>;
@group(0) @binding(3) var depth: texture_depth_2d_array;
@group(0) @binding(4) var<storage, read_write> temp: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> out: array<u32>;
@group(0) @binding(6) var<storage, read> order: array<u32>;

var<workgroup> line: array<vec2<f32>, 128>; // WG + 2 · MAX_RADIUS

// Mean moments of the 2^level × 2^level depth texels under level texel (x, y).
fn level_moments(bl: BlurLight, x: u32, y: u32) -> vec2<f32> {
    let f = 1u << batch.level;
    var m = vec2<f32>(0.0);
    for (var dy = 0u; dy < f; dy++) {
        for (var dx = 0u; dx < f; dx++) {
            let texel = vec2<i32>(bl.origin + vec2<u32>(x * f + dx, y * f + dy));
            let z = textureLoad(depth, texel, i32(bl.source_layer), 0);
            m += vec2<f32>(z, z * z);
        }
    }
    return m / f32(f * f);
}

@compute @workgroup_size(64, 1, 1)
fn blur_h(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let size = batch.size;
    let layer = wg.z;
    let bl = blur_lights[order[batch.first + layer]];
    let r = min(bl.radius_x, MAX_RADIUS);
    let y = wg.y;
    let x0 = wg.x * WG;
    for (var k = lid.x; k < WG + 2u * r; k += WG) {
        let sx = u32(clamp(i32(x0 + k) - i32(r), 0, i32(size) - 1));
        line[k] = level_moments(bl, sx, y);
    }
    workgroupBarrier();
    let x = x0 + lid.x;
    if (x < size) {
        let c = lid.x + r;
        var acc = line[c] * weights[bl.weights_x];
        for (var k = 1u; k <= r; k++) {
            acc += (line[c - k] + line[c + k]) * weights[bl.weights_x + k];
        }
        temp[(layer * size + y) * size + x] = acc;
    }
}

@compute @workgroup_size(1, 64, 1)
fn blur_v(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let size = batch.size;
    let layer = wg.z;
    let bl = blur_lights[order[batch.first + layer]];
    let r = min(bl.radius_y, MAX_RADIUS);
    let x = wg.x;
    let y0 = wg.y * WG;
    for (var k = lid.y; k < WG + 2u * r; k += WG) {
        let sy = u32(clamp(i32(y0 + k) - i32(r), 0, i32(size) - 1));
        line[k] = temp[(layer * size + sy) * size + x];
    }
    workgroupBarrier();
    let y = y0 + lid.y;
    if (y < size) {
        let c = lid.y + r;
        var acc = line[c] * weights[bl.weights_y];
        for (var k = 1u; k <= r; k++) {
            acc += (line[c - k] + line[c + k]) * weights[bl.weights_y + k];
        }
        let row = (layer * size + y) * batch.out_row_words;
        if (batch.packed_f16 == 1u) {
            out[row + x] = pack2x16float(acc);
        } else {
            out[row + 2u * x] = bitcast<u32>(acc.x);
            out[row + 2u * x + 1u] = bitcast<u32>(acc.y);
        }
    }
}
