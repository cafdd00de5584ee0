// GPU twin of the CPU PEM pyramid (pemlight_core::pem, Knuth et al. 2014 §3.2, Fig. 2):
// level 0 is the environment cube masked to one region; level l+1 = filter(shrink(level l)).
//
// All N PEMs of a set live in one 2-D array texture of 6·N layers (layer = 6·region + face)
// with the full MIP chain. Each PEM is stored multiplied by its own power-of-two factor
// `scales[region]` (so that its brightest texel stays below half-float's 65504); the
// factor is exact in binary floating point, so it commutes with every step below.
//
// Two entry points, one dispatch each per level, every layer of every PEM in the same
// dispatch (workgroup_id.z = layer):
//   write_level0: mip 0 of every layer from the shared cube upload and region map;
//   build_level:  mip l from mip l-1 in one fused kernel: a workgroup gathers the shrunk
//                 (TILE+4)² neighbourhood of its TILE² output texels through the pad table
//                 into workgroup memory, runs the row pass over all its padded rows, then the
//                 column pass, and writes its tile with textureStore.
//
// The arithmetic follows the CPU reference term by term (pemlight_core::pem module docs):
//   shrink:  c' = Σ_j ω_j c_j / Σ_j ω_j over (2x,2y), (2x+1,2y), (2x,2y+1), (2x+1,2y+1);
//   rows:    w_k = t_k ω(p(x+k, py)),  R = Σ_k w_k c(p(x+k, py)),  W = Σ_k w_k;
//   columns: out = Σ_k t_k R(x, y+k) / Σ_k t_k W(x, y+k),
// where t are the taps of the level being written (LevelParams, one set per level), ω is the
// texel weight of the level (1, or the texel's solid angle) and p the pad table of the level
// being written; a corner pad reads the mean of the three texels around its cube corner. The storage format is rgba16float here; the Rust side
// substitutes rgba32float for PemFormat::Rgba32Float and sets ROUND_TO_HALF to false.
//
// Half precision (Storage::F16 of the CPU twin): every texel is rounded to the nearest half,
// ties to even, *before* it is stored (round_to_half), exactly as the CPU's
// half::f16::from_f32. The storage conversion is then exact, whatever rounding the driver
// applies to f32 → f16 stores (Vulkan allows round-to-nearest or towards zero, and lavapipe
// rounds towards zero, which would bias every level downwards by up to one half ulp).

// Twin of the Rust `pem::LevelParams` (layout checked by tests/wgsl_valid.rs). One entry per
// level written; entry 0 drives write_level0.
struct LevelParams {
    taps: vec4<f32>,
    tap4: f32,
    size: u32,
    layers: u32,
    pad_offset: u32,
    weight_src_offset: u32,
    weight_dst_offset: u32,
    _padding0: u32,
    _padding1: u32,
}

// Round every stored texel to half precision first (true for rgba16float).
override ROUND_TO_HALF: bool = true;

// Output texels per workgroup edge of build_level (the Rust `pem::TILE`).
const TILE: u32 = 16u;
// Padded tile edge: two texels of filter support on every side.
const PADDED: u32 = TILE + 4u;

@group(0) @binding(0) var<uniform> params: LevelParams;
@group(0) @binding(1) var dst: texture_storage_2d_array<rgba16float, write>;
// write_level0 only: the environment cube (rgb, w unused), region of every texel, factors.
@group(0) @binding(2) var<storage, read> cube: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> region_map: array<u32>;
@group(0) @binding(4) var<storage, read> scales: array<f32>;
// build_level only: the level read, the pad tables of all levels, the ω tables of all levels.
@group(0) @binding(5) var src: texture_2d_array<f32>;
@group(0) @binding(6) var<storage, read> pad_table: array<u32>;
@group(0) @binding(7) var<storage, read> weights: array<f32>;

// Shrunk texels of the padded tile: rgb = c', w = ω' (weight of the level written).
var<workgroup> padded: array<vec4<f32>, PADDED * PADDED>;
// Row-pass results: rgb = R, w = W, for PADDED rows × TILE columns.
var<workgroup> rows: array<vec4<f32>, PADDED * TILE>;

// v rounded to the nearest half-precision value, ties to even, for |v| ≤ 65504 (the per-PEM
// factors keep every texel ≤ 4096). The spacing of halves in v's binade 2^E is 2^(E−10),
// and 2^−24 below half's normal range (E < −14, biased f32 exponent 113); v / spacing is
// exact (a power of two), and WGSL's round() rounds halfway cases to even.
fn round_to_half(v: vec3<f32>) -> vec3<f32> {
    let biased = (bitcast<vec3<u32>>(v) >> vec3<u32>(23u)) & vec3<u32>(0xffu);
    let spacing = bitcast<vec3<f32>>((max(biased, vec3<u32>(113u)) - vec3<u32>(10u)) << vec3<u32>(23u));
    return round(v / spacing) * spacing;
}

// The texel stored for value v: rounded to half first when ROUND_TO_HALF, alpha 1.
fn stored(v: vec3<f32>) -> vec4<f32> {
    if (ROUND_TO_HALF) {
        return vec4<f32>(round_to_half(v), 1.0);
    }
    return vec4<f32>(v, 1.0);
}

@compute @workgroup_size(16, 16, 1)
fn write_level0(@builtin(global_invocation_id) gid: vec3<u32>) {
    let size = params.size;
    let layer = gid.z;
    if (gid.x >= size || gid.y >= size || layer >= params.layers) {
        return;
    }
    let region = layer / 6u;
    let face = layer % 6u;
    let index = face * size * size + gid.y * size + gid.x;
    var value = vec3<f32>(0.0);
    if (region_map[index] == region) {
        value = cube[index].rgb * scales[region];
    }
    textureStore(dst, gid.xy, layer, stored(value));
}

// The 2×2 weighted mean of the level read (edge 2·size) at texel (x, y) of the level written.
fn shrink(layer: u32, x: u32, y: u32) -> vec3<f32> {
    let n = 2u * params.size;
    var sum = vec3<f32>(0.0);
    var weight = 0.0;
    for (var j = 0u; j < 4u; j++) {
        let tx = 2u * x + (j & 1u);
        let ty = 2u * y + (j >> 1u);
        let w = weights[params.weight_src_offset + ty * n + tx];
        sum += w * textureLoad(src, vec2<u32>(tx, ty), layer, 0).rgb;
        weight += w;
    }
    return sum / weight;
}

// (x, y, face) of texel index `source` (face · S² + y · S + x) of the level written.
fn texel_of(source: u32) -> vec3<u32> {
    let size = params.size;
    let texels = size * size;
    return vec3<u32>(source % size, (source % texels) / size, source / texels);
}

@compute @workgroup_size(16, 16, 1)
fn build_level(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    let size = params.size;
    let edge = size + 4u;
    let layer = wg.z;
    let first_layer = layer - layer % 6u;
    let face = layer % 6u;
    let x0 = wg.x * TILE;
    let y0 = wg.y * TILE;
    var t = array<f32, 5>(params.taps.x, params.taps.y, params.taps.z, params.taps.w, params.tap4);

    // 1. Gather the shrunk padded neighbourhood through the pad table. A corner pad (outside
    //    the face in both x and y) lies past a cube corner, where no fourth face exists: it
    //    holds the mean of the three texels that meet at the corner, the x-pad at the clamped
    //    row (the table's entry), the y-pad at the clamped column and the face's corner texel,
    //    as c = Σ ω_i c_i / Σ ω_i with weight Σ ω_i / 3 (the CPU twin's padded_sample).
    for (var i = li; i < PADDED * PADDED; i += TILE * TILE) {
        let px = x0 + i % PADDED;
        let py = y0 + i / PADDED;
        if (px < edge && py < edge) {
            let row = (face * edge + py) * edge;
            let corner = (px < 2u || px >= size + 2u) && (py < 2u || py >= size + 2u);
            if (corner) {
                let cx = clamp(px, 2u, size + 1u);
                let cy = clamp(py, 2u, size + 1u);
                var sources = array<u32, 3>(
                    pad_table[params.pad_offset + row + px],
                    pad_table[params.pad_offset + row + cx],
                    pad_table[params.pad_offset + (face * edge + cy) * edge + cx],
                );
                var sum = vec3<f32>(0.0);
                var weight = 0.0;
                for (var j = 0u; j < 3u; j++) {
                    let tex = texel_of(sources[j]);
                    let w = weights[params.weight_dst_offset + tex.y * size + tex.x];
                    sum += w * shrink(first_layer + tex.z, tex.x, tex.y);
                    weight += w;
                }
                padded[i] = vec4<f32>(sum / weight, weight / 3.0);
            } else {
                let tex = texel_of(pad_table[params.pad_offset + row + px]);
                let c = shrink(first_layer + tex.z, tex.x, tex.y);
                padded[i] = vec4<f32>(c, weights[params.weight_dst_offset + tex.y * size + tex.x]);
            }
        }
    }
    workgroupBarrier();

    // 2. Row pass over every padded row of the tile.
    for (var i = li; i < PADDED * TILE; i += TILE * TILE) {
        let r = i / TILE;
        let c = i % TILE;
        if (y0 + r < edge && x0 + c < size) {
            var sum = vec3<f32>(0.0);
            var weight = 0.0;
            for (var k = 0u; k < 5u; k++) {
                let p = padded[r * PADDED + c + k];
                let w = t[k] * p.w;
                sum += w * p.rgb;
                weight += w;
            }
            rows[i] = vec4<f32>(sum, weight);
        }
    }
    workgroupBarrier();

    // 3. Column pass and store.
    let x = x0 + lid.x;
    let y = y0 + lid.y;
    if (x < size && y < size) {
        var sum = vec3<f32>(0.0);
        var weight = 0.0;
        for (var k = 0u; k < 5u; k++) {
            let q = rows[(lid.y + k) * TILE + lid.x];
            sum += t[k] * q.rgb;
            weight += t[k] * q.w;
        }
        textureStore(dst, vec2<u32>(x, y), layer, stored(sum / weight));
    }
}
