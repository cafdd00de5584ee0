// Shading part "region terms": the geometry and the terms of the regions method
// (render/regions.rs, pemlight_core::regions; docs/design.md "The shading model") — each
// region's diffuse term from its vector irradiance and, where it straddles the horizon, its
// cells (`region_terms`, `straddling_diffuse`), the polygon clipping they need
// (`clipped_cosine`, `clipped_cosine_within`, `quad_side`, `region_side`), the widest
// lobes' glossy term from the regions' moments (`moment_glossy`), the horizon table H_s
// (`horizon_fraction`), the unshadowed lobe U_s (`unshadowed_lobe`) and its sharing out by
// the PEMs (`unit_share`, `shared_glossy`). Read by the regions method (regions.wgsl). Each
// function names its CPU twin; all are in f32 as the shader computes them.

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

// What the glTF lobes read of region i at normal n (twin: pemlight_core::regions::region_terms
// with RegionTerms::unit): the diffuse term, the fraction above the horizon and the diffuse
// term under unit radiance, (1/π) ∫_{R, n·ω>0} (n·ω) dω.
struct UnitTerms {
    diffuse: vec3<f32>,
    above: f32,
    unit: f32,
}

fn region_terms_unit(i: u32, n: vec3<f32>) -> UnitTerms {
    let reg = regions[i];
    let side = region_side(i, n);
    if (side == 0u) {
        return UnitTerms(vec3<f32>(0.0), 0.0, 0.0);
    }
    let d = vec3<f32>(dot(n, reg.red.xyz), dot(n, reg.green.xyz), dot(n, reg.blue.xyz));
    if (side == 2u) {
        return UnitTerms(max(d, vec3<f32>(0.0)) / PI, 1.0, max(dot(n, reg.solid.xyz), 0.0) / PI);
    }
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
    var fraction = 0.5;
    if (up + down > 0.0) {
        fraction = up / (up + down);
    }
    return UnitTerms(straddling_diffuse(i, n) / PI, fraction, up / PI);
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
