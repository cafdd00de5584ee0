// Shading: the PEM sum of Knuth et al. 2014, Eq. 5, with docs/design.md's two lobes
// (render/shade.rs):
//
//   c = kd · Σ_i VIS_i · PEM_i(n, λ(0)) / scale_i  +  ks · Σ_i VIS_i · PEM_i(r, λ(g)) / scale_i
//
// over lights first_light .. first_light + light_count (all N in the single-pass mode; twelve
// per pass, added by blending, in the paper's multi-pass mode). n is the interpolated vertex
// normal on the side of the triangle the viewer sees (two-sided surfaces, `two_sided_normal`),
// r = reflect(−v, n),
// λ(g) the calibrated MIP level of the PEM pyramid, scale_i the factor PEM i is stored
// multiplied by (pemlight_gpu::pem). VIS_i is the variance-shadow-map test (render/shadow.rs).
//
// The default, the regions method (mode 4, render/regions.rs, pemlight_core::regions), shades
//
//   c = kd · Σ_i VIS_i · D_i(n)  +  ks · H_s(n·r) · U_s(r) · Σ_i VIS_i w_i / Σ_i w_i
//
// with D_i(n) = (1/π) ∫_{R_i} L (n·ω)⁺ dω from the region's vector irradiance (exact for a
// region above the horizon, `region_terms`), U_s the environment prefiltered with the
// material's Phong lobe (the mesh's glossy cube; the environment texel along r for a mirror),
// H_s the lobe's fraction above the horizon (the mesh's table) and w_i = PEM_i(r, λ(g)) each
// region's share of the lobe; each share is clipped by the region's part above the horizon,
// a_i, and renormalised by what the clipped shares would be under constant radiance
// (`shared_glossy`, pemlight_core::regions::glossy). A region's straddling diffuse term is
// summed over its cells (`straddling_diffuse`). The widest lobes (s ≤ 1.5, GLOSSY_MOMENT)
// take the glossy term from the regions' moments instead, ks · Σ_i VIS_i G_i
// (`moment_glossy`, exact at s = 1).
//
// The paper's pipeline and the baselines on the same code path (frame.shadow_mode):
//   0 paper:  as above;
//   1 none:   VIS_i = 1 (prefiltered environment lighting without occlusion);
//   2 ao:     the unshadowed sum times one occlusion factor per pixel, the mean of the N
//             visibilities weighted by solid angle × max(0, n·l_i) (paper Fig. 6's baseline);
//   3 lights: no PEMs: the N lights as directional lights of their region's power Φ_i,
//             c = Σ_i VIS_i Φ_i (kd (n·l_i)⁺/π + ks (s+1)/(2π) (r·l_i)⁺^s);
//   4 regions: the default, above.
// frame.visibility = 0 (`--no-visibility`) sets every VIS_i to 1.
//
// Vertex stage `vs_mesh` is shared by the depth pre-pass and the shading pass (its position
// is @invariant), so the shading pass can test depth for equality and shade every pixel once.
// `vs_background`/`fs_background` draw the environment where no geometry was drawn, along the
// ray of pemlight_core::scene::Camera::ray through the pixel centre, at the texel that
// pemlight_core::CubeMap::texel_at picks (nearest: the environment is piecewise constant per
// texel, as the reference renderer has it).

const PI: f32 = 3.14159265358979;

// Codes of frame.shadow_mode (render::shade::SHADOW_MODE_*, checked by tests/render_layout.rs).
const MODE_PAPER: u32 = 0u;
const MODE_NONE: u32 = 1u;
const MODE_AO: u32 = 2u;
const MODE_LIGHTS: u32 = 3u;
const MODE_REGIONS: u32 = 4u;
// Codes of mesh.glossy_kind (render::regions::GLOSSY_*).
const GLOSSY_NONE: u32 = 0u;
const GLOSSY_PHONG: u32 = 1u;
const GLOSSY_MIRROR: u32 = 2u;
const GLOSSY_MOMENT: u32 = 3u;
// Entries of mesh.horizon (pemlight_core::model::HORIZON_TABLE_LEN).
const HORIZON_TABLE_LEN: u32 = 64u;

// Twin of the Rust `render::shade::FrameUniforms` (layout checked by tests/render_layout.rs).
struct FrameUniforms {
    // Clip coordinates from world coordinates (perspective, wgpu depth range).
    clip_from_world: mat4x4<f32>,
    // Camera position, world space.
    camera_origin: vec3<f32>,
    // Number of lights N.
    n_lights: u32,
    // Camera right vector (image +x).
    camera_right: vec3<f32>,
    // tan(fov_y / 2).
    tan_half_fov: f32,
    // Camera up vector (image −y).
    camera_up: vec3<f32>,
    // Width / height.
    aspect: f32,
    // Camera viewing direction.
    camera_forward: vec3<f32>,
    // MODE_PAPER, MODE_NONE, MODE_AO, MODE_LIGHTS or MODE_REGIONS.
    shadow_mode: u32,
    // Image size in pixels.
    image_size: vec2<f32>,
    // λ(0): the MIP level of the diffuse lobe.
    diffuse_level: f32,
    // Light-bleeding reduction of the VSM test, in [0, 1).
    bleed: f32,
    // Smallest variance of the VSM test.
    min_variance: f32,
    // Receiver depth bias of the VSM test.
    depth_bias: f32,
    // Shadow-map edge in texels.
    shadow_map_size: u32,
    // Face size of the environment cube (background, mirror of the regions method).
    env_face_size: u32,
    // 1 to apply the shadow maps, 0 for every region fully visible.
    visibility: u32,
    // Padding to 176 bytes.
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Twin of the Rust `render::shade::GpuLight`.
struct GpuLight {
    // World → light clip coordinates (x, y in [−1, 1], depth in [0, 1]).
    light_from_world: mat4x4<f32>,
    // Unit direction towards the light (the region's centroid).
    direction: vec3<f32>,
    // Solid angle of the region, sr.
    solid_angle: f32,
    // RGB power of the region, Σ radiance × solid angle.
    power: vec3<f32>,
    // 1 to blend the fine and wide tests by the blockers' distance.
    contact: u32,
    // World-space depth range of its view, metres per unit of light depth.
    depth_range: f32,
    // Penumbra σ per metre of blocker distance.
    penumbra_slope: f32,
    // World-space σ of the fine moments' blur.
    sigma_fine: f32,
    // World-space σ of the wide moments' blur.
    sigma_wide: f32,
    // The wide moments' tile in the atlas: texel origin x, y, edge in texels, page.
    wide_tile: vec4<u32>,
    // The fine moments' tile (contact hardening; the wide tile without).
    fine_tile: vec4<u32>,
}

// Twin of the Rust `render::shade::MeshUniforms`.
struct MeshUniforms {
    // Diffuse albedo (linear RGB), multiplied by the texture.
    kd: vec3<f32>,
    // λ(g): the MIP level of the glossy lobe.
    glossy_level: f32,
    // Glossy weight (linear RGB).
    ks: vec3<f32>,
    // Phong exponent s = 1/(1 − g) for the directional-light baseline (capped).
    phong_exponent: f32,
    // Size of the kd texture in texels.
    texture_size: vec2<u32>,
    // 1 when the mesh has a kd texture and texture coordinates.
    has_texture: u32,
    // GLOSSY_NONE, GLOSSY_PHONG (glossy_env) or GLOSSY_MIRROR (the environment along r).
    glossy_kind: u32,
    // The factor glossy_env's texels are stored multiplied by.
    glossy_scale: f32,
    // 1 when the shadow maps' visibility applies (0: a caster-only mesh, lit unshadowed).
    receives_shadows: u32,
    // Padding to a 16-byte boundary.
    _pad1: u32,
    _pad2: u32,
    // H_s(μ), the lobe's fraction above the horizon, at √μ = k/63, four to a vector.
    horizon: array<vec4<f32>, 16>,
}

// Twin of the Rust `render::regions::GpuRegion`.
struct GpuRegion {
    // ∫_R L_red ω dω (xyz) and the mean red radiance (w).
    red: vec4<f32>,
    // The same for green.
    green: vec4<f32>,
    // The same for blue.
    blue: vec4<f32>,
    // Axis (xyz) and sin of the radius (w) of a cone holding the region.
    cone: vec4<f32>,
    // First quadrilateral in `corners` (four corners each).
    first_quad: u32,
    // Quadrilaterals (one per face the region covers).
    quad_count: u32,
    // First cell in `cells`.
    first_cell: u32,
    // Cells (the region's texel rectangle cut into at most 4 × 4).
    cell_count: u32,
    // Face coordinates of the cells' first column edges (the first `columns`).
    cell_u: vec4<f32>,
    // The same for the rows.
    cell_v: vec4<f32>,
    // Face coordinate where the last column ends.
    cell_u_end: f32,
    // Face coordinate where the last row ends.
    cell_v_end: f32,
    // Columns (bits 0–7) and rows (bits 8–15) of cells on each face.
    cell_grid: u32,
    // Face of quadrilateral q in bits 3q to 3q + 2.
    faces: u32,
}

// Twin of the Rust `render::regions::GpuCell`: a texel rectangle inside a region.
struct GpuCell {
    // ∫_c L_red ω dω (xyz) and the cell's mean red radiance (w).
    red: vec4<f32>,
    // The same for green.
    green: vec4<f32>,
    // The same for blue.
    blue: vec4<f32>,
    // Unit corner directions in order around the cell (xyz).
    corners: array<vec4<f32>, 4>,
}

// Twin of the Rust `render::shade::PassRange`.
struct PassRange {
    // First light of the pass.
    first_light: u32,
    // Lights in the pass.
    light_count: u32,
    // Padding to 16 bytes.
    _pad0: u32,
    // Padding to 16 bytes.
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> frame: FrameUniforms;
@group(0) @binding(1) var<storage, read> lights: array<GpuLight>;
// Bindings 2 and 9, the sparse PEMs' texels and pages, are declared by sparse_lookup.wgsl
// (pemlight_gpu::pem::sparse), appended to this module with the lookup pem_sample.
@group(0) @binding(3) var pem_sampler: sampler;
@group(0) @binding(4) var<storage, read> pem_scales: array<f32>;
@group(0) @binding(5) var moments: texture_2d_array<f32>;
@group(0) @binding(6) var environment: texture_2d_array<f32>;
@group(0) @binding(7) var<storage, read> regions: array<GpuRegion>;
@group(0) @binding(8) var<storage, read> corners: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> cells: array<GpuCell>;

@group(1) @binding(0) var<uniform> mesh: MeshUniforms;
@group(1) @binding(1) var kd_texture: texture_2d<f32>;
@group(1) @binding(2) var glossy_env: texture_cube<f32>;

@group(2) @binding(0) var<uniform> range: PassRange;

struct VsOut {
    @invariant @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
}

@vertex
fn vs_mesh(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
) -> VsOut {
    var out: VsOut;
    out.clip = frame.clip_from_world * vec4<f32>(position, 1.0);
    out.world = position;
    out.normal = normal;
    out.uv = uv;
    return out;
}

// Bilinear texel fetch with repeat wrapping, texel centres at (i + 0.5)/W: the twin of
// pemlight_core::scene::sample_texture_bilinear.
fn kd_at(uv: vec2<f32>) -> vec3<f32> {
    if (mesh.has_texture == 0u) {
        return mesh.kd;
    }
    let size = vec2<f32>(mesh.texture_size);
    let f = uv * size - 0.5;
    let f0 = floor(f);
    let t = f - f0;
    let n = vec2<i32>(mesh.texture_size);
    let a = vec2<i32>(f0);
    let xa = ((a.x % n.x) + n.x) % n.x;
    let xb = ((a.x + 1) % n.x + n.x) % n.x;
    let ya = ((a.y % n.y) + n.y) % n.y;
    let yb = ((a.y + 1) % n.y + n.y) % n.y;
    let top = mix(textureLoad(kd_texture, vec2<i32>(xa, ya), 0).rgb,
                  textureLoad(kd_texture, vec2<i32>(xb, ya), 0).rgb, t.x);
    let bottom = mix(textureLoad(kd_texture, vec2<i32>(xa, yb), 0).rgb,
                     textureLoad(kd_texture, vec2<i32>(xb, yb), 0).rgb, t.x);
    return mesh.kd * mix(top, bottom, t.y);
}

// Chebyshev's one-sided bound with light-bleeding reduction (render/shadow.rs module docs;
// CPU twin: pemlight_core::vsm::chebyshev).
fn chebyshev(m: vec2<f32>, z: f32) -> f32 {
    if (z <= m.x) {
        return 1.0;
    }
    let variance = max(m.y - m.x * m.x, frame.min_variance);
    let d = z - m.x;
    let p = variance / (variance + d * d);
    return clamp((p - frame.bleed) / (1.0 - frame.bleed), 0.0, 1.0);
}

// Bilinear moments of a tile (origin x, y, edge, page) of the moments atlas for light-clip
// position p: texel centres at integers, clamped to the tile (render/shadow.rs, "Storage";
// twin: pemlight_core::vsm::moments_at).
fn moments_at(tile: vec4<u32>, p: vec3<f32>) -> vec2<f32> {
    let size = f32(tile.z);
    let st = vec2<f32>(p.x + 1.0, 1.0 - p.y) * 0.5 * size - 0.5;
    let s0 = floor(st);
    let t = st - s0;
    let hi = i32(tile.z) - 1;
    let o = vec2<i32>(tile.xy);
    let a = clamp(vec2<i32>(s0), vec2<i32>(0), vec2<i32>(hi)) + o;
    let b = clamp(vec2<i32>(s0) + 1, vec2<i32>(0), vec2<i32>(hi)) + o;
    let page = i32(tile.w);
    let m00 = textureLoad(moments, vec2<i32>(a.x, a.y), page, 0).xy;
    let m10 = textureLoad(moments, vec2<i32>(b.x, a.y), page, 0).xy;
    let m01 = textureLoad(moments, vec2<i32>(a.x, b.y), page, 0).xy;
    let m11 = textureLoad(moments, vec2<i32>(b.x, b.y), page, 0).xy;
    return mix(mix(m00, m10, t.x), mix(m01, m11, t.x), t.y);
}

// Mean depth of the blockers in a moments window for a receiver at z, or −1 when the
// receiver is not behind the window's mean (twin: pemlight_core::vsm::blocker_depth).
fn blocker_depth(m: vec2<f32>, z: f32) -> f32 {
    if (z <= m.x) {
        return -1.0;
    }
    let variance = max(m.y - m.x * m.x, frame.min_variance);
    let d = z - m.x;
    let p = variance / (variance + d * d);
    return min((m.x - p * z) / max(1.0 - p, 1e-4), z);
}

// Visibility of light i at world point x (render/shadow.rs): the VSM test of the wide
// moments, or with contact hardening the fine and wide tests blended by the σ the blockers'
// distance would cast (twin: pemlight_core::vsm::contact_visibility).
fn visibility(i: u32, x: vec3<f32>) -> f32 {
    let light = lights[i];
    let p = (light.light_from_world * vec4<f32>(x, 1.0)).xyz;
    // Outside the light's window no caster can shadow the point (the fit's promise:
    // pemlight_core::shadow_fit); beyond the far plane it is tested at the far plane, where
    // an empty texel lies.
    if (mesh.receives_shadows == 0u || abs(p.x) > 1.0 || abs(p.y) > 1.0) {
        return 1.0;
    }
    let z = min(p.z, 1.0) - frame.depth_bias;
    let wide = moments_at(light.wide_tile, p);
    if (light.contact == 0u) {
        return chebyshev(wide, z);
    }
    let fine = moments_at(light.fine_tile, p);
    var zb = blocker_depth(wide, z);
    if (zb < 0.0) {
        zb = blocker_depth(fine, z);
    }
    if (zb < 0.0) {
        return 1.0;
    }
    let sigma = max(z - zb, 0.0) * light.depth_range * light.penumbra_slope;
    let span = max(light.sigma_wide - light.sigma_fine, 1e-9);
    let t = clamp((sigma - light.sigma_fine) / span, 0.0, 1.0);
    return mix(chebyshev(fine, z), chebyshev(wide, z), t);
}

// Light i's visibility at x where the method is shadowed, else 1.
fn shadow(shadowed: bool, i: u32, x: vec3<f32>) -> f32 {
    if (shadowed) {
        return visibility(i, x);
    }
    return 1.0;
}

fn pem(dir: vec3<f32>, i: u32, level: f32) -> vec3<f32> {
    return pem_sample(i, dir, level) / pem_scales[i];
}

// ∫_{Q ∩ {m·ω>0}} m·ω dω over the quadrilateral `quad`: the quad clipped to m's
// hemisphere, then Lambert's formula (twin: pemlight_core::regions::polygon::clipped_cosine).
fn clipped_cosine(quad: array<vec3<f32>, 4>, m: vec3<f32>) -> f32 {
    var poly: array<vec3<f32>, 5>;
    var count = 0u;
    for (var k = 0u; k < 4u; k++) {
        let a = quad[k];
        let b = quad[(k + 1u) % 4u];
        let da = dot(m, a);
        let db = dot(m, b);
        if (da >= 0.0 && count < 5u) {
            poly[count] = a;
            count++;
        }
        if ((da >= 0.0) != (db >= 0.0) && count < 5u) {
            let t = da / (da - db);
            poly[count] = normalize(a + t * (b - a));
            count++;
        }
    }
    if (count < 3u) {
        return 0.0;
    }
    var sum = 0.0;
    for (var k = 0u; k < count; k++) {
        let a = poly[k];
        let b = poly[(k + 1u) % count];
        let c = cross(a, b);
        let len = length(c);
        if (len > 1e-9) {
            sum += atan2(len, dot(a, b)) * dot(m, c) / len;
        }
    }
    return 0.5 * abs(sum);
}

// Region i at normal n: xyz = (1/π) ∫_{R_i} L (n·ω)⁺ dω, n·D_i/π for a region above the
// horizon (exact), 0 below, and for a straddling region the sum over its cells
// (straddling_diffuse); w = the region's fraction above the horizon (1, 0, or the
// cosine-weighted fraction of a straddling region when `with_fraction`, else 0.5: only the
// glossy share reads it). Twin:
// pemlight_core::regions::region_terms.
fn region_terms(i: u32, n: vec3<f32>, with_fraction: bool) -> vec4<f32> {
    let reg = regions[i];
    let d = vec3<f32>(dot(n, reg.red.xyz), dot(n, reg.green.xyz), dot(n, reg.blue.xyz));
    let side = region_side(i, n);
    if (side == 0u) {
        return vec4<f32>(0.0);
    }
    if (side == 2u) {
        return vec4<f32>(max(d, vec3<f32>(0.0)) / PI, 1.0);
    }
    var fraction = 0.5;
    if (with_fraction) {
        let first = reg.first_quad;
        let last = first + reg.quad_count;
        var up = 0.0;
        var down = 0.0;
        for (var q = first; q < last; q++) {
            let quad = array<vec3<f32>, 4>(corners[4u * q].xyz, corners[4u * q + 1u].xyz,
                                           corners[4u * q + 2u].xyz, corners[4u * q + 3u].xyz);
            up += clipped_cosine(quad, n);
            down += clipped_cosine(quad, -n);
        }
        if (up + down > 0.0) {
            fraction = up / (up + down);
        }
    }
    return vec4<f32>(straddling_diffuse(i, n) / PI, fraction);
}

// The (unnormalised) direction through face coordinates (a, b) of face f: the twin of
// pemlight_core's Face::direction.
fn face_point(f: u32, a: f32, b: f32) -> vec3<f32> {
    switch f {
        case 0u: { return vec3<f32>(1.0, -b, -a); }
        case 1u: { return vec3<f32>(-1.0, -b, a); }
        case 2u: { return vec3<f32>(a, 1.0, b); }
        case 3u: { return vec3<f32>(a, -1.0, -b); }
        case 4u: { return vec3<f32>(a, -b, 1.0); }
        default: { return vec3<f32>(-a, -b, -1.0); }
    }
}

// Edge k of `count` cells: the k-th of `edges`, or `end` for k = count.
fn cell_edge(edges: vec4<f32>, end: f32, count: u32, k: u32) -> f32 {
    if (k >= count) {
        return end;
    }
    return edges[k];
}

// Σ_c ∫_c L (n·ω)⁺ dω over the cells of straddling region i (twin:
// pemlight_core::regions::cell_diffuse, summed): n·D_c for a cell above the horizon, 0
// below, and for a cell the horizon crosses its part below the horizon added back at the
// cell's mean radiance. A great circle is a straight line on a cube face, so n·ω at a
// cell's corners is the linear function c + a·u + b·v of the face coordinates: the cells
// are classified from the region's grid without reading their corners, and a cell below
// the horizon costs no read at all.
fn straddling_diffuse(i: u32, n: vec3<f32>) -> vec3<f32> {
    let reg = regions[i];
    let cols = reg.cell_grid & 0xffu;
    let rows = (reg.cell_grid >> 8u) & 0xffu;
    var sum = vec3<f32>(0.0);
    for (var q = 0u; q < reg.quad_count; q++) {
        let f = (reg.faces >> (3u * q)) & 7u;
        let c = dot(n, face_point(f, 0.0, 0.0));
        let a = dot(n, face_point(f, 1.0, 0.0)) - c;
        let b = dot(n, face_point(f, 0.0, 1.0)) - c;
        for (var j = 0u; j < rows; j++) {
            let v0 = b * cell_edge(reg.cell_v, reg.cell_v_end, rows, j);
            let v1 = b * cell_edge(reg.cell_v, reg.cell_v_end, rows, j + 1u);
            for (var k = 0u; k < cols; k++) {
                let u0 = c + a * cell_edge(reg.cell_u, reg.cell_u_end, cols, k);
                let u1 = c + a * cell_edge(reg.cell_u, reg.cell_u_end, cols, k + 1u);
                let hi = max(max(u0 + v0, u1 + v0), max(u0 + v1, u1 + v1));
                if (hi <= 0.0) {
                    continue;
                }
                let lo = min(min(u0 + v0, u1 + v0), min(u0 + v1, u1 + v1));
                let cell = cells[reg.first_cell + (q * rows + j) * cols + k];
                let d = vec3<f32>(dot(n, cell.red.xyz), dot(n, cell.green.xyz),
                                  dot(n, cell.blue.xyz));
                if (lo >= 0.0) {
                    sum += max(d, vec3<f32>(0.0));
                } else {
                    let quad = array<vec3<f32>, 4>(cell.corners[0].xyz, cell.corners[1].xyz,
                                                   cell.corners[2].xyz, cell.corners[3].xyz);
                    let mean = vec3<f32>(cell.red.w, cell.green.w, cell.blue.w);
                    sum += max(d + mean * clipped_cosine(quad, -n), vec3<f32>(0.0));
                }
            }
        }
    }
    return sum;
}

// Which side of m's horizon quad lies on: 0 wholly below, 1 straddling, 2 wholly above.
fn quad_side(quad: array<vec3<f32>, 4>, m: vec3<f32>) -> u32 {
    var above = false;
    var below = false;
    for (var j = 0u; j < 4u; j++) {
        let e = dot(m, quad[j]);
        if (e > 0.0) {
            above = true;
        } else if (e < 0.0) {
            below = true;
        }
    }
    if (!above) {
        return 0u;
    }
    return select(2u, 1u, below);
}

// The same for region i (every quad; the cone decides first where it can).
fn region_side(i: u32, m: vec3<f32>) -> u32 {
    let reg = regions[i];
    let c = dot(m, reg.cone.xyz);
    if (c >= reg.cone.w) {
        return 2u;
    }
    if (c <= -reg.cone.w) {
        return 0u;
    }
    var above = false;
    var below = false;
    for (var q = reg.first_quad; q < reg.first_quad + reg.quad_count; q++) {
        for (var k = 0u; k < 4u; k++) {
            let e = dot(m, corners[4u * q + k].xyz);
            if (e > 0.0) {
                above = true;
            } else if (e < 0.0) {
                below = true;
            }
        }
    }
    if (!above) {
        return 0u;
    }
    return select(2u, 1u, below);
}

// ∫_{Q ∩ {n·ω>0} ∩ {m·ω>0}} m·ω dω (twin: polygon::clipped_cosine_within).
fn clipped_cosine_within(quad: array<vec3<f32>, 4>, n: vec3<f32>, m: vec3<f32>) -> f32 {
    var once: array<vec3<f32>, 5>;
    var k1 = 0u;
    for (var k = 0u; k < 4u; k++) {
        let a = quad[k];
        let b = quad[(k + 1u) % 4u];
        let da = dot(n, a);
        let db = dot(n, b);
        if (da >= 0.0 && k1 < 5u) {
            once[k1] = a;
            k1++;
        }
        if ((da >= 0.0) != (db >= 0.0) && k1 < 5u) {
            once[k1] = normalize(a + da / (da - db) * (b - a));
            k1++;
        }
    }
    if (k1 < 3u) {
        return 0.0;
    }
    var twice: array<vec3<f32>, 6>;
    var k2 = 0u;
    for (var k = 0u; k < k1; k++) {
        let a = once[k];
        let b = once[(k + 1u) % k1];
        let da = dot(m, a);
        let db = dot(m, b);
        if (da >= 0.0 && k2 < 6u) {
            twice[k2] = a;
            k2++;
        }
        if ((da >= 0.0) != (db >= 0.0) && k2 < 6u) {
            twice[k2] = normalize(a + da / (da - db) * (b - a));
            k2++;
        }
    }
    if (k2 < 3u) {
        return 0.0;
    }
    var sum = 0.0;
    for (var k = 0u; k < k2; k++) {
        let a = twice[k];
        let b = twice[(k + 1u) % k2];
        let c = cross(a, b);
        let len = length(c);
        if (len > 1e-9) {
            sum += atan2(len, dot(a, b)) * dot(m, c) / len;
        }
    }
    return 0.5 * abs(sum);
}

// (1/π) ∫_{c ∩ H_n ∩ H_r} L (r·ω) dω of cell k (twin: glossy::cell_cosine_lobe).
fn cell_cosine_lobe(k: u32, n: vec3<f32>, r: vec3<f32>) -> vec3<f32> {
    let cell = cells[k];
    let quad = array<vec3<f32>, 4>(cell.corners[0].xyz, cell.corners[1].xyz,
                                   cell.corners[2].xyz, cell.corners[3].xyz);
    let sn = quad_side(quad, n);
    let sr = quad_side(quad, r);
    if (sn == 0u || sr == 0u) {
        return vec3<f32>(0.0);
    }
    let d = vec3<f32>(dot(r, cell.red.xyz), dot(r, cell.green.xyz), dot(r, cell.blue.xyz));
    let mean = vec3<f32>(cell.red.w, cell.green.w, cell.blue.w);
    var e = d;
    if (sn == 2u && sr == 1u) {
        e = d + mean * clipped_cosine(quad, -r);
    } else if (sn == 1u) {
        e = mean * clipped_cosine_within(quad, n, r);
    }
    return max(e, vec3<f32>(0.0)) / PI;
}

// G_i = (s+1)/2 · (r·ĉ_i)^(s−1) · C_i, region i's part of a wide Phong lobe about r above
// n's horizon, from its moments; C_i = (1/π) ∫_{R_i ∩ H_n ∩ H_r} L (r·ω) dω, exact at s = 1
// (twin: pemlight_core::regions::glossy::moment_glossy).
fn moment_glossy(i: u32, n: vec3<f32>, r: vec3<f32>) -> vec3<f32> {
    let sn = region_side(i, n);
    let sr = region_side(i, r);
    if (sn == 0u || sr == 0u) {
        return vec3<f32>(0.0);
    }
    let reg = regions[i];
    var c = vec3<f32>(0.0);
    if (sn == 2u && sr == 2u) {
        let d = vec3<f32>(dot(r, reg.red.xyz), dot(r, reg.green.xyz), dot(r, reg.blue.xyz));
        c = max(d, vec3<f32>(0.0)) / PI;
    } else {
        for (var k = reg.first_cell; k < reg.first_cell + reg.cell_count; k++) {
            c += cell_cosine_lobe(k, n, r);
        }
    }
    let s = mesh.phong_exponent;
    let rc = max(dot(r, lights[i].direction), 1e-8);
    return c * (0.5 * (s + 1.0) * exp2((s - 1.0) * log2(rc)));
}

// H_s(μ) by linear interpolation in √μ (twin: pemlight_core::model::HorizonTable::lookup).
fn horizon_fraction(mu: f32) -> f32 {
    let x = sqrt(clamp(mu, 0.0, 1.0)) * f32(HORIZON_TABLE_LEN - 1u);
    let k = min(u32(floor(x)), HORIZON_TABLE_LEN - 2u);
    let t = x - f32(k);
    let a = mesh.horizon[k / 4u][k % 4u];
    let b = mesh.horizon[(k + 1u) / 4u][(k + 1u) % 4u];
    return a * (1.0 - t) + b * t;
}

// The environment texel along d (what misses show, and the mirror's U).
fn environment_texel(d: vec3<f32>) -> vec3<f32> {
    let f = pem_cube_face(d); // sparse_lookup.wgsl, appended
    let size = i32(frame.env_face_size);
    let r = f32(size);
    let x = clamp(i32((f.x + 1.0) * 0.5 * r), 0, size - 1);
    let y = clamp(i32((f.y + 1.0) * 0.5 * r), 0, size - 1);
    return textureLoad(environment, vec2<i32>(x, y), i32(f.z), 0).rgb;
}

// U_s(r): the environment prefiltered with the material's lobe, or for a mirror the
// environment texel along r.
fn unshadowed_lobe(r: vec3<f32>) -> vec3<f32> {
    if (mesh.glossy_kind == GLOSSY_MIRROR) {
        return environment_texel(r);
    }
    return textureSampleLevel(glossy_env, pem_sampler, r, 0.0).rgb / mesh.glossy_scale;
}

// w / L̄ per channel, 0 where the region's mean radiance is 0.
fn unit_share(w: vec3<f32>, mean: vec3<f32>) -> vec3<f32> {
    return select(vec3<f32>(0.0), w / max(mean, vec3<f32>(1e-30)), mean > vec3<f32>(0.0));
}

// H_s U_s · (Σ VIS a w / Σ w) / ρ₁, at most U_s · Σ VIS w / Σ w, with ρ₁ = Σ a w/L̄ / Σ w/L̄
// (twin: pemlight_core::regions::glossy::ShareSums::glossy).
fn shared_glossy(lobe: vec3<f32>, horizon: f32, seen: vec3<f32>, visible: vec3<f32>,
                 total: vec3<f32>, above_unit: vec3<f32>, total_unit: vec3<f32>) -> vec3<f32> {
    let safe = max(total, vec3<f32>(1e-30));
    let share = clamp(seen / safe, vec3<f32>(0.0), vec3<f32>(1.0));
    let lit = clamp(visible / safe, vec3<f32>(0.0), vec3<f32>(1.0));
    let rho = select(vec3<f32>(1.0), above_unit / max(total_unit, vec3<f32>(1e-30)),
                     total_unit > vec3<f32>(0.0));
    let clipped = min(lobe * horizon * share / max(rho, vec3<f32>(1e-4)), lobe * lit);
    return select(lobe * horizon, clipped, total > vec3<f32>(0.0));
}

// The shading normal of a two-sided surface (twin: pemlight_core::scene::two_sided_normal):
// the interpolated normal on the side of the triangle the viewer sees, decided by the
// geometric normal ng and not by n·v, and where it still faces away (a silhouette) tilted
// perpendicular to v. Flipping by n·v turned silhouette normals into the surface: dark
// single-pixel specks along lit silhouettes. A zero normal falls back to ng.
fn two_sided_normal(normal: vec3<f32>, ng_any: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    var ng = ng_any;
    if (dot(ng, v) < 0.0) {
        ng = -ng;
    }
    let len = length(normal);
    var n = ng;
    if (len > 0.0) {
        n = normal / len;
    }
    if (dot(n, ng) < 0.0) {
        n = -n;
    }
    let nv = dot(n, v);
    if (nv >= 0.0) {
        return n;
    }
    let t = n - nv * v;
    let tl = length(t);
    if (tl > 1e-6) {
        return t / tl;
    }
    return ng / max(length(ng), 1e-30);
}

@fragment
fn fs_shade(in: VsOut) -> @location(0) vec4<f32> {
    let v = normalize(frame.camera_origin - in.world);
    // The triangle's plane from the screen derivatives of the interpolated position (exact
    // for a plane, whichever way the mesh is wound).
    let ng = cross(dpdx(in.world), dpdy(in.world));
    let n = two_sided_normal(in.normal, ng, v);
    let r = reflect(-v, n);
    let kd = kd_at(in.uv);
    let mode = frame.shadow_mode;
    let first = range.first_light;
    let last = min(first + range.light_count, frame.n_lights);
    let shadowed = frame.visibility == 1u
        && (mode == MODE_PAPER || mode == MODE_LIGHTS || mode == MODE_REGIONS);
    let shares = mode == MODE_REGIONS && mesh.glossy_kind != GLOSSY_NONE
        && mesh.glossy_kind != GLOSSY_MOMENT;

    var diffuse = vec3<f32>(0.0);
    var glossy = vec3<f32>(0.0);
    // Share sums of the regions method (shared_glossy).
    var seen = vec3<f32>(0.0);
    var visible = vec3<f32>(0.0);
    var total = vec3<f32>(0.0);
    var above_unit = vec3<f32>(0.0);
    var total_unit = vec3<f32>(0.0);
    // Every method's terms of light i first, then its visibility, and that only where it
    // multiplies a term that is not zero (the result is the same; the shadow lookups are
    // most of a light's cost).
    for (var i = first; i < last; i++) {
        if (mode == MODE_LIGHTS) {
            let l = lights[i].direction;
            let s = mesh.phong_exponent;
            let d = max(dot(n, l), 0.0) / PI;
            let g = (s + 1.0) / (2.0 * PI) * pow(max(dot(r, l), 0.0), s);
            if (d > 0.0 || g > 0.0) {
                let phi = lights[i].power * shadow(shadowed, i, in.world);
                diffuse += phi * d;
                glossy += phi * g;
            }
        } else if (mode == MODE_REGIONS) {
            let t = region_terms(i, n, shares);
            var g = vec3<f32>(0.0);
            var w = vec3<f32>(0.0);
            if (mesh.glossy_kind == GLOSSY_MOMENT) {
                g = moment_glossy(i, n, r);
            } else if (shares) {
                w = pem(r, i, mesh.glossy_level);
                let reg = regions[i];
                let unit = unit_share(w, vec3<f32>(reg.red.w, reg.green.w, reg.blue.w));
                total += w;
                above_unit += t.w * unit;
                total_unit += unit;
            }
            if (any(t.xyz != vec3<f32>(0.0)) || any(g != vec3<f32>(0.0))
                || any(w != vec3<f32>(0.0))) {
                let vis = shadow(shadowed, i, in.world);
                diffuse += vis * t.xyz;
                glossy += vis * g;
                seen += vis * t.w * w;
                visible += vis * w;
            }
        } else {
            let d = pem(n, i, frame.diffuse_level);
            let g = pem(r, i, mesh.glossy_level);
            if (any(d != vec3<f32>(0.0)) || any(g != vec3<f32>(0.0))) {
                let vis = shadow(shadowed, i, in.world);
                diffuse += vis * d;
                glossy += vis * g;
            }
        }
    }
    if (shares) {
        // A pass of the paper's multi-pass mode covers some of the lights: its share is of
        // the lobe over all N.
        if (first != 0u || last != frame.n_lights) {
            total = vec3<f32>(0.0);
            above_unit = vec3<f32>(0.0);
            total_unit = vec3<f32>(0.0);
            for (var i = 0u; i < frame.n_lights; i++) {
                let w = pem(r, i, mesh.glossy_level);
                let reg = regions[i];
                let unit = unit_share(w, vec3<f32>(reg.red.w, reg.green.w, reg.blue.w));
                total += w;
                above_unit += region_terms(i, n, true).w * unit;
                total_unit += unit;
            }
        }
        var horizon = 1.0;
        if (mesh.glossy_kind == GLOSSY_PHONG) {
            horizon = horizon_fraction(dot(n, r));
        }
        glossy = shared_glossy(unshadowed_lobe(r), horizon, seen, visible, total, above_unit,
                               total_unit);
    }
    var c = kd * diffuse + mesh.ks * glossy;

    if (mode == MODE_AO && frame.visibility == 1u) {
        // One occlusion factor from all N lights (not only this pass's).
        var lit = 0.0;
        var weight = 0.0;
        for (var i = 0u; i < frame.n_lights; i++) {
            let w = lights[i].solid_angle * max(dot(n, lights[i].direction), 0.0);
            if (w > 0.0) {
                lit += w * visibility(i, in.world);
                weight += w;
            }
        }
        if (weight > 0.0) {
            c *= lit / weight;
        }
    }
    return vec4<f32>(c, 1.0);
}

struct BgOut {
    @builtin(position) clip: vec4<f32>,
}

// One triangle over the whole image at the far plane (depth 1).
@vertex
fn vs_background(@builtin(vertex_index) i: u32) -> BgOut {
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: BgOut;
    out.clip = vec4<f32>(xy, 1.0, 1.0);
    return out;
}

@fragment
fn fs_background(in: BgOut) -> @location(0) vec4<f32> {
    // pemlight_core::scene::Camera::ray at the pixel centre (frag coords are i + 0.5).
    let sx = (2.0 * in.clip.x / frame.image_size.x - 1.0) * frame.tan_half_fov * frame.aspect;
    let sy = (1.0 - 2.0 * in.clip.y / frame.image_size.y) * frame.tan_half_fov;
    let d = normalize(frame.camera_forward + sx * frame.camera_right + sy * frame.camera_up);
    return vec4<f32>(environment_texel(d), 1.0);
}
