// glTF materials at a pixel (docs/design.md "The glTF model", "Textures"): the mesh's
// textures (group 1, render/material.rs), its factors (MeshUniforms), the normal texture's
// shading normal, the GGX and Charlie lobes and their directional-albedo tables.
//
// CPU twins: pemlight_core::scene::surface (material_at, texel_normal, perturb_normal),
// pemlight_core::scene::texture::TextureRef::sample (the lookup at a level of detail),
// pemlight_core::model::tables::lookup (albedo_lookup), pemlight_core::model::{ggx, sheen}
// (the lobes, in f32 here), pemlight_core::regions::pbr (region_weights, pbr_pixel).

// Codes of mesh.model (render::shade::MODEL_*).
const MODEL_PHONG: u32 = 0u;
const MODEL_GLTF: u32 = 1u;
// Texture slots (render::material::SLOTS).
const SLOT_BASE: u32 = 0u;
const SLOT_METALLIC_ROUGHNESS: u32 = 1u;
const SLOT_NORMAL: u32 = 2u;
const SLOT_OCCLUSION: u32 = 3u;
const SLOT_EMISSIVE: u32 = 4u;
const SLOT_SHEEN_COLOR: u32 = 5u;
const SLOT_SHEEN_ROUGHNESS: u32 = 6u;
// Nodes per side of the albedo tables (pemlight_core::model::tables::TABLE_SIZE).
const TABLE_SIZE: u32 = 32u;
// 0.04: the dielectric's reflectance at normal incidence (model::pbr::DIELECTRIC_F0).
const DIELECTRIC_F0: f32 = 0.04;
// The least n·l a region's light is evaluated at (regions::pbr::MIN_NL).
const MIN_NL: f32 = 0.02;
// The wide-lobe quadrature's band of GGX α in units of the regions' mean angular size
// √(4π/N) (regions::pbr::WIDE_START, WIDE_END).
const WIDE_START: f32 = 0.1;
const WIDE_END: f32 = 0.25;
// The sheen's smallest α (model::sheen::MIN_ALPHA).
const SHEEN_MIN_ALPHA: f32 = 1e-3;

// Twin of the Rust `render::material::GpuTables`: the directional albedos, four nodes to a
// vector, roughness-major (entry j·TABLE_SIZE + i is roughness node j, cosine node i).
struct AlbedoTables {
    // A(μ, r) of the GGX lobe (E_spec = F0·A + B).
    specular_a: array<vec4<f32>, 256>,
    // B(μ, r).
    specular_b: array<vec4<f32>, 256>,
    // E(μ, r_s) of the sheen lobe.
    sheen: array<vec4<f32>, 256>,
    // T(μ), the hemispherical mean of (1 − v·h)⁵.
    diffuse_fresnel: array<vec4<f32>, 8>,
    // The PEM level of the GGX shares at roughness node j.
    share_level: array<vec4<f32>, 8>,
    // The calibrated PEM level of the GGX lobe at roughness node j (the paper's lookup).
    paper_level: array<vec4<f32>, 8>,
    // The perceptual roughness of each level of the GGX ladder (unused entries 2).
    ggx_roughness: array<vec4<f32>, 2>,
    // Levels of the GGX ladder.
    ggx_levels: u32,
    // Padding to 16 bytes.
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Which 32 × 32 table albedo_lookup reads.
const TABLE_SPECULAR_A: u32 = 0u;
const TABLE_SPECULAR_B: u32 = 1u;
const TABLE_SHEEN: u32 = 2u;
// Which 32-entry table small_lookup reads.
const ROW_DIFFUSE_FRESNEL: u32 = 0u;
const ROW_SHARE_LEVEL: u32 = 1u;
const ROW_PAPER_LEVEL: u32 = 2u;

// Entry k of 32 × 32 table `which` (uniform arrays cannot be passed by pointer).
fn table_entry(which: u32, k: u32) -> f32 {
    switch which {
        case 0u: { return tables.specular_a[k / 4u][k % 4u]; }
        case 1u: { return tables.specular_b[k / 4u][k % 4u]; }
        default: { return tables.sheen[k / 4u][k % 4u]; }
    }
}

// Entry k of 32-entry table `which`.
fn row_entry(which: u32, k: u32) -> f32 {
    switch which {
        case 0u: { return tables.diffuse_fresnel[k / 4u][k % 4u]; }
        case 1u: { return tables.share_level[k / 4u][k % 4u]; }
        default: { return tables.paper_level[k / 4u][k % 4u]; }
    }
}

// Node and weight of x on the grid k/(S−1) (twin: model::tables::cell).
fn table_cell(x: f32) -> vec2<f32> {
    let s = f32(TABLE_SIZE - 1u) * clamp(x, 0.0, 1.0);
    let k = min(floor(s), f32(TABLE_SIZE - 2u));
    return vec2<f32>(k, s - k);
}

// Linear interpolation in the row of 32 entries of table `which` starting at `first`.
fn table_row(which: u32, first: u32, mu: f32) -> f32 {
    let c = table_cell(mu);
    let i = first + u32(c.x);
    return table_entry(which, i) * (1.0 - c.y) + table_entry(which, i + 1u) * c.y;
}

// A 32 × 32 table at (mu, roughness), bilinear between nodes (twin: model::tables::lookup).
fn albedo_lookup(which: u32, mu: f32, roughness: f32) -> f32 {
    let c = table_cell(roughness);
    let j = u32(c.x);
    let lo = table_row(which, j * TABLE_SIZE, mu);
    let hi = table_row(which, (j + 1u) * TABLE_SIZE, mu);
    return lo * (1.0 - c.y) + hi * c.y;
}

// A 32-entry table at x (twin: model::tables::lookup_row).
fn small_lookup(which: u32, x: f32) -> f32 {
    let c = table_cell(x);
    let i = u32(c.x);
    return row_entry(which, i) * (1.0 - c.y) + row_entry(which, i + 1u) * c.y;
}

// The texture-coordinate derivatives of both sets at a pixel (taken once, in uniform
// control flow, so that every lookup below may sit in a branch).
struct UvFrame {
    uv0: vec2<f32>,
    uv1: vec2<f32>,
    // d(uv0)/dx, d(uv0)/dy.
    d0: vec4<f32>,
    // d(uv1)/dx, d(uv1)/dy.
    d1: vec4<f32>,
}

fn uv_frame(uv0: vec2<f32>, uv1: vec2<f32>) -> UvFrame {
    return UvFrame(uv0, uv1, vec4<f32>(dpdx(uv0), dpdy(uv0)), vec4<f32>(dpdx(uv1), dpdy(uv1)));
}

// Whether slot k holds a texture.
fn slot_present(k: u32) -> bool {
    return mesh.textures[2u * k + 1u].w != 0.0;
}

// The transformed coordinates of slot k (its set, KHR_texture_transform) with their
// derivatives: (uv, d/dx, d/dy) packed as vec2, vec4 (twin: TexTransform::apply).
struct SlotUv {
    uv: vec2<f32>,
    grad: vec4<f32>,
}

fn slot_uv(k: u32, f: UvFrame) -> SlotUv {
    let a = mesh.textures[2u * k];
    let b = mesh.textures[2u * k + 1u];
    var uv = f.uv0;
    var d = f.d0;
    if (a.w != 0.0) {
        uv = f.uv1;
        d = f.d1;
    }
    let m = mat2x2<f32>(vec2<f32>(a.x, b.x), vec2<f32>(a.y, b.y));
    let t = vec2<f32>(a.z, b.z);
    return SlotUv(m * uv + t, vec4<f32>(m * d.xy, m * d.zw));
}

// Slot k at the pixel (white, or the flat normal, without a texture; the empty slots bind a
// texel that gives those).
fn slot_sample(k: u32, f: UvFrame) -> vec4<f32> {
    let s = slot_uv(k, f);
    let dx = s.grad.xy;
    let dy = s.grad.zw;
    switch k {
        case 0u: { return textureSampleGrad(tex_base, smp_base, s.uv, dx, dy); }
        case 1u: { return textureSampleGrad(tex_mr, smp_mr, s.uv, dx, dy); }
        case 2u: { return textureSampleGrad(tex_normal, smp_normal, s.uv, dx, dy); }
        case 3u: { return textureSampleGrad(tex_occlusion, smp_occlusion, s.uv, dx, dy); }
        case 4u: { return textureSampleGrad(tex_emissive, smp_emissive, s.uv, dx, dy); }
        case 5u: { return textureSampleGrad(tex_sheen_color, smp_sheen_color, s.uv, dx, dy); }
        default: { return textureSampleGrad(tex_sheen_roughness, smp_sheen_roughness, s.uv, dx, dy); }
    }
}

// A glTF material at a pixel: factors times textures (twin: scene::surface::material_at).
struct GltfPoint {
    base_color: vec3<f32>,
    alpha: f32,
    metallic: f32,
    roughness: f32,
    occlusion: f32,
    emissive: vec3<f32>,
    sheen_color: vec3<f32>,
    sheen_roughness: f32,
}

fn gltf_point(f: UvFrame) -> GltfPoint {
    let base = slot_sample(SLOT_BASE, f);
    let mr = slot_sample(SLOT_METALLIC_ROUGHNESS, f);
    var occlusion = 1.0;
    if (slot_present(SLOT_OCCLUSION)) {
        occlusion = 1.0 + mesh.occlusion_strength * (slot_sample(SLOT_OCCLUSION, f).x - 1.0);
    }
    var p: GltfPoint;
    p.base_color = mesh.base_color.rgb * base.rgb;
    p.alpha = mesh.base_color.a * base.a;
    p.metallic = clamp(mesh.metallic * mr.z, 0.0, 1.0);
    p.roughness = clamp(mesh.roughness * mr.y, 0.0, 1.0);
    p.occlusion = clamp(occlusion, 0.0, 1.0);
    p.emissive = mesh.emissive * slot_sample(SLOT_EMISSIVE, f).rgb;
    p.sheen_color = mesh.sheen_color * slot_sample(SLOT_SHEEN_COLOR, f).rgb;
    p.sheen_roughness = clamp(mesh.sheen_roughness * slot_sample(SLOT_SHEEN_ROUGHNESS, f).a,
                              0.0, 1.0);
    return p;
}

// The normal texture's tangent-space normal (twin: scene::surface::texel_normal).
fn texel_normal(texel: vec4<f32>, scale: f32) -> vec3<f32> {
    let t = texel.xyz * 2.0 - 1.0;
    let n = vec3<f32>(t.x * scale, t.y * scale, t.z);
    let len = length(n);
    if (len > 1e-6) {
        return n / len;
    }
    return vec3<f32>(0.0, 0.0, 1.0);
}

// The tangent-space normal m in the frame of n and tangent t (twin:
// scene::surface::perturb_normal).
fn perturb_normal(n: vec3<f32>, t: vec4<f32>, m: vec3<f32>) -> vec3<f32> {
    let tt = t.xyz - n * dot(n, t.xyz);
    let len = length(tt);
    if (len <= 1e-6 || dot(n, n) == 0.0) {
        return n;
    }
    let tu = tt / len;
    let b = cross(n, tu) * select(1.0, -1.0, t.w < 0.0);
    let r = tu * m.x + b * m.y + n * m.z;
    let rl = length(r);
    if (rl > 0.0) {
        return r / rl;
    }
    return n;
}

// The interpolated normal bent by the normal texture, before the two-sided rule (twin:
// Mesh::shading_normal); without a normal texture the interpolated normal as it is (the
// two-sided rule normalises it).
fn mapped_normal(normal: vec3<f32>, tangent: vec4<f32>, f: UvFrame) -> vec3<f32> {
    if (mesh.model != MODEL_GLTF || !slot_present(SLOT_NORMAL) || all(tangent == vec4<f32>(0.0))) {
        return normal;
    }
    let len = length(normal);
    var n = vec3<f32>(0.0);
    if (len > 0.0) {
        n = normal / len;
    }
    return perturb_normal(n, tangent, texel_normal(slot_sample(SLOT_NORMAL, f), mesh.normal_scale));
}

// GGX D (twin: model::ggx::distribution).
fn ggx_d(alpha: f32, nh: f32) -> f32 {
    if (nh <= 0.0) {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let d = nh * nh * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

// Height-correlated Smith visibility G₂/(4 n·v n·l) (twin: model::ggx::visibility).
fn ggx_vis(alpha: f32, nv: f32, nl: f32) -> f32 {
    if (nv < 0.0 || nl <= 0.0) {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let gv = nl * sqrt(nv * nv * (1.0 - a2) + a2);
    let gl = nv * sqrt(nl * nl * (1.0 - a2) + a2);
    let den = gv + gl;
    if (den <= 0.0) {
        return 0.0;
    }
    return 0.5 / den;
}

// The Charlie sheen distribution (twin: model::sheen::distribution).
fn charlie_d(alpha: f32, nh: f32) -> f32 {
    let inv = 1.0 / alpha;
    let sin2 = max(1.0 - nh * nh, 0.0);
    return (2.0 + inv) * pow(sin2, 0.5 * inv) / (2.0 * PI);
}

fn charlie_fit(x: f32, alpha: f32) -> f32 {
    let t = (1.0 - alpha) * (1.0 - alpha);
    let a = mix(21.5473, 25.3245, t);
    let b = mix(3.82987, 3.32435, t);
    let c = mix(0.19823, 0.16801, t);
    let d = mix(-1.97760, -1.27393, t);
    let e = mix(-4.32054, -4.85967, t);
    return a / (1.0 + b * pow(x, c)) + d * x + e;
}

fn charlie_lambda(alpha: f32, cos: f32) -> f32 {
    let c = abs(cos);
    if (c < 0.5) {
        return exp(charlie_fit(c, alpha));
    }
    return exp(2.0 * charlie_fit(0.5, alpha) - charlie_fit(1.0 - c, alpha));
}

// The sheen visibility (twin: model::sheen::visibility).
fn charlie_vis(alpha: f32, nv: f32, nl: f32) -> f32 {
    if (nv < 0.0 || nl <= 0.0) {
        return 0.0;
    }
    let v = max(nv, 1e-6);
    return 1.0 / ((1.0 + charlie_lambda(alpha, v) + charlie_lambda(alpha, nl)) * 4.0 * v * nl);
}

// A pixel's glTF constants (twin: regions::pbr::PbrPixel::new).
struct PbrPixel {
    n: vec3<f32>,
    v: vec3<f32>,
    mu: f32,
    p: GltfPoint,
    diffuse_albedo: f32,
    specular_albedo: vec3<f32>,
    sheen_albedo: f32,
    sheen_view_scaling: f32,
    alpha: f32,
    sheen_alpha: f32,
    wide: f32,
    sheen_max: f32,
}

fn f0_of(p: GltfPoint) -> vec3<f32> {
    return mix(vec3<f32>(DIELECTRIC_F0), p.base_color, p.metallic);
}

// `regions`: the N of the regions that light the pixel (the wide-lobe band's unit).
fn pbr_pixel(n: vec3<f32>, v: vec3<f32>, p: GltfPoint, regions: u32) -> PbrPixel {
    var px: PbrPixel;
    px.n = n;
    px.v = v;
    px.p = p;
    px.mu = clamp(dot(n, v), 1e-4, 1.0);
    let t = small_lookup(ROW_DIFFUSE_FRESNEL, px.mu);
    px.diffuse_albedo = 1.0 - (DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * t);
    let a = albedo_lookup(TABLE_SPECULAR_A, px.mu, p.roughness);
    let b = albedo_lookup(TABLE_SPECULAR_B, px.mu, p.roughness);
    px.specular_albedo = f0_of(p) * a + vec3<f32>(b);
    px.sheen_albedo = albedo_lookup(TABLE_SHEEN, px.mu, p.sheen_roughness);
    px.sheen_max = max(max(max(p.sheen_color.x, p.sheen_color.y), p.sheen_color.z), 0.0);
    px.sheen_view_scaling = clamp(1.0 - px.sheen_max * px.sheen_albedo, 0.0, 1.0);
    px.alpha = max(p.roughness * p.roughness, 1e-4);
    px.sheen_alpha = max(p.sheen_roughness * p.sheen_roughness, SHEEN_MIN_ALPHA);
    let size = sqrt(4.0 * PI / f32(max(regions, 1u)));
    let w = clamp((p.roughness * p.roughness - WIDE_START * size)
                  / ((WIDE_END - WIDE_START) * size), 0.0, 1.0);
    px.wide = w * w * (3.0 - 2.0 * w);
    return px;
}

// What each lobe takes of the light of a region along l (twin:
// regions::pbr::RegionWeights).
struct RegionWeights {
    // 1 − F_d(v·h), the diffuse lobe's Fresnel weight.
    fresnel: f32,
    // (1 − v·h)⁵, Schlick's Fresnel factor.
    schlick: f32,
    // The GGX density D V (0 where the lobe has no wide part).
    specular: f32,
    // The Charlie density D_c V_c (0 without sheen).
    sheen: f32,
    // The sheen's albedo scaling of the base layer (1 without sheen).
    scaling: f32,
}

// The weights of the region whose light points along l, at the region's cosine nl (in
// [MIN_NL, 1], as region_cosine gives it; twin: regions::pbr::region_weights).
fn region_weights(px: PbrPixel, l: vec3<f32>, nl: f32) -> RegionWeights {
    var h = px.v + l;
    let hl = length(h);
    if (hl > 0.0) {
        h = h / hl;
    } else {
        h = px.n;
    }
    let vh = clamp(dot(px.v, h), 0.0, 1.0);
    let nh = dot(px.n, h);
    let a1 = 1.0 - vh;
    let a2 = a1 * a1;
    let x = a2 * a2 * a1;
    var w: RegionWeights;
    w.fresnel = 1.0 - (DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * x);
    w.schlick = x;
    w.scaling = 1.0;
    w.sheen = 0.0;
    if (px.sheen_max > 0.0) {
        let e = albedo_lookup(TABLE_SHEEN, nl, px.p.sheen_roughness);
        w.scaling = clamp(1.0 - px.sheen_max * max(px.sheen_albedo, e), 0.0, 1.0);
        w.sheen = charlie_d(px.sheen_alpha, nh) * charlie_vis(px.sheen_alpha, px.mu, nl);
    }
    w.specular = 0.0;
    if (px.wide > 0.0) {
        w.specular = ggx_d(px.alpha, nh) * ggx_vis(px.alpha, px.mu, nl);
    }
    return w;
}

// The three lobes of the glTF BRDF for light along l, each a BRDF value times n·l (twin:
// pemlight_core::model::pbr::brdf, in f32): the directional-light baseline's evaluation.
// The GGX α is at least LIGHTS_MIN_ALPHA, as the Phong exponent of that baseline is capped:
// a perfect mirror reflects a directional light into a set of measure zero.
const LIGHTS_MIN_ALPHA: f32 = 0.01;

struct GltfLobes {
    diffuse: vec3<f32>,
    specular: vec3<f32>,
    sheen: vec3<f32>,
}

fn gltf_brdf_cos(px: PbrPixel, l: vec3<f32>) -> GltfLobes {
    var out = GltfLobes(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    let nl = dot(px.n, l);
    if (nl <= 0.0) {
        return out;
    }
    let nv = clamp(dot(px.n, px.v), 0.0, 1.0);
    var h = px.v + l;
    let hl = length(h);
    if (hl > 0.0) {
        h = h / hl;
    }
    let vh = clamp(dot(px.v, h), 0.0, 1.0);
    let nh = dot(px.n, h);
    let a1 = 1.0 - vh;
    let a2 = a1 * a1;
    let x = a2 * a2 * a1;
    let fd = DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * x;
    var scaling = 1.0;
    if (px.sheen_max > 0.0) {
        let e = albedo_lookup(TABLE_SHEEN, nl, px.p.sheen_roughness);
        scaling = clamp(1.0 - px.sheen_max * max(px.sheen_albedo, e), 0.0, 1.0);
        out.sheen = px.p.sheen_color * (charlie_d(px.sheen_alpha, nh)
            * charlie_vis(px.sheen_alpha, nv, nl) * nl);
    }
    out.diffuse = px.p.base_color * (1.0 - px.p.metallic) * ((1.0 - fd) * scaling / PI * nl);
    let alpha = max(px.alpha, LIGHTS_MIN_ALPHA);
    let f = f0_of(px.p) + (vec3<f32>(1.0) - f0_of(px.p)) * x;
    out.specular = f * (ggx_d(alpha, nh) * ggx_vis(alpha, nv, nl) * scaling * nl);
    return out;
}

// U(r): the environment prefiltered with the GGX lobe of `roughness` — the ladder's levels
// blended linearly in roughness, and below its first level a blend with the environment
// itself, the mirror (twin: pemlight_core::regions::ggx::GgxCube::sample).
fn ggx_lobe(r: vec3<f32>, roughness: f32) -> vec3<f32> {
    let rough = clamp(roughness, 0.0, 1.0);
    let first = tables.ggx_roughness[0].x;
    let scale = mesh.glossy_scale;
    if (rough < first) {
        let level0 = textureSampleLevel(glossy_env, pem_sampler, r, 0.0).rgb / scale;
        return mix(environment_texel(r), level0, rough / first);
    }
    let count = tables.ggx_levels;
    var k = 0u;
    for (var j = 1u; j < count; j++) {
        if (tables.ggx_roughness[j / 4u][j % 4u] <= rough) {
            k = j;
        }
    }
    var level = f32(k);
    if (k + 1u < count) {
        let a = tables.ggx_roughness[k / 4u][k % 4u];
        let b = tables.ggx_roughness[(k + 1u) / 4u][(k + 1u) % 4u];
        level += clamp((rough - a) / (b - a), 0.0, 1.0);
    }
    return textureSampleLevel(glossy_env, pem_sampler, r, level).rgb / scale;
}

// Each lobe's light, min(shadowed, ao · unshadowed) (twin: regions::pbr::PbrTerms::occluded).
fn occluded(shadowed: vec3<f32>, unshadowed: vec3<f32>, ao: f32) -> vec3<f32> {
    return min(shadowed, unshadowed * ao);
}
