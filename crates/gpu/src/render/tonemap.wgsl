// The tone-map / present pass: the renderer's linear HDR frame, times 2^exposure, through
// one tone-mapping curve, into a display target (a swapchain texture or an offscreen one).
// CPU twin: `pemlight_core::tonemap::ToneMapper::to_srgb8` (parity: tests/tonemap_pass.rs).

struct ToneMapUniforms {
    // 2^exposure.
    scale: f32,
    // 0: Khronos PBR Neutral, 1: ACES (Narkowicz), 2: clamp.
    curve: u32,
    // 1: the target stores the value as it is, so the shader applies the sRGB curve;
    // 0: an *Srgb target encodes it.
    encode_srgb: u32,
    _pad: u32,
    // The drawn region's top-left corner in the target, pixels.
    origin: vec2<f32>,
    // Source texels per target pixel (1: texel for texel; below 1: a smaller frame stretched
    // over the region, nearest texel).
    texel_scale: vec2<f32>,
}

const CURVE_NEUTRAL: u32 = 0u;
const CURVE_ACES: u32 = 1u;

@group(0) @binding(0) var<uniform> params: ToneMapUniforms;
@group(0) @binding(1) var hdr: texture_2d<f32>;

struct VsOut {
    @builtin(position) position: vec4<f32>,
}

// One triangle that covers the target.
@vertex
fn vs_fullscreen(@builtin(vertex_index) i: u32) -> VsOut {
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    var out: VsOut;
    out.position = vec4<f32>(x, y, 0.0, 1.0);
    return out;
}

fn min3(c: vec3<f32>) -> f32 {
    return min(c.x, min(c.y, c.z));
}

fn max3(c: vec3<f32>) -> f32 {
    return max(c.x, max(c.y, c.z));
}

// Khronos PBR Neutral (twin: `pemlight_core::tonemap::pbr_neutral`).
fn pbr_neutral(c_in: vec3<f32>) -> vec3<f32> {
    let start = 0.8 - 0.04;
    let desat = 0.15;
    let x = min3(c_in);
    var offset = 0.04;
    if x < 0.08 {
        offset = x - 6.25 * x * x;
    }
    let c = c_in - vec3<f32>(offset);
    let peak = max3(c);
    if peak < start {
        return c;
    }
    let d = 1.0 - start;
    let new_peak = 1.0 - d * d / (peak + d - start);
    let scaled = c * (new_peak / peak);
    let g = 1.0 - 1.0 / (desat * (peak - new_peak) + 1.0);
    return mix(scaled, vec3<f32>(new_peak), g);
}

// Narkowicz's ACES fit (twin: `pemlight_core::tonemap::aces`).
fn aces(x: vec3<f32>) -> vec3<f32> {
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), vec3<f32>(0.0), vec3<f32>(1.0));
}

// sRGB transfer function (twin: `pemlight_core::tonemap::srgb_encode`).
fn srgb_encode(v: vec3<f32>) -> vec3<f32> {
    let x = clamp(v, vec3<f32>(0.0), vec3<f32>(1.0));
    let lo = 12.92 * x;
    let hi = 1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, x <= vec3<f32>(0.0031308));
}

@fragment
fn fs_tonemap(in: VsOut) -> @location(0) vec4<f32> {
    // Twin: `ToneMapRegion::source_texel`.
    let last = vec2<i32>(textureDimensions(hdr)) - vec2<i32>(1);
    let at = (in.position.xy - params.origin) * params.texel_scale;
    let texel = clamp(vec2<i32>(floor(at)), vec2<i32>(0), last);
    let raw = textureLoad(hdr, texel, 0).rgb;
    // Negative (and, where the hardware keeps them, non-finite) values are black, as on the CPU.
    let finite = all(abs(raw) <= vec3<f32>(3.0e38));
    var c = select(vec3<f32>(0.0), max(raw, vec3<f32>(0.0)), finite);
    c = c * params.scale;
    var m: vec3<f32>;
    if params.curve == CURVE_NEUTRAL {
        m = pbr_neutral(c);
    } else if params.curve == CURVE_ACES {
        m = aces(c);
    } else {
        m = c;
    }
    m = clamp(m, vec3<f32>(0.0), vec3<f32>(1.0));
    if params.encode_srgb == 1u {
        m = srgb_encode(m);
    }
    return vec4<f32>(m, 1.0);
}
