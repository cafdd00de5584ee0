// Sparse PEM lookup (pemlight_gpu::pem::sparse): the trilinear, seamless cube lookup of the
// paper's Fig. 3 (Knuth et al. 2014, §3.2) on the sparse pages of pemlight_core::pem::SparsePems,
// whose CPU twin is SparsePems::sample (equal to the dense Pyramid::sample). It declares the
// two buffers it reads, bindings 2 and 9 of group 0: a part of every shading module
// (render::shade::manifest) and appended to the lookup probe of the parity test, which both
// bind them at these slots.
//
// pem_pages[0] = (face size of level 0, levels, regions, texel format: 0 half, 1 float);
// entry 1 + (region · levels + level) · 6 + face is the page of that face =
// (first texel, x0 | y0 << 16, width | height << 16, 0). A half texel is one vec2<u32>
// (pack2x16float of r, g and of b, 0); a float texel two (r, g bits; b bits, 0). A texel
// outside its page is zero: no fetch is made for it.

@group(0) @binding(2) var<storage, read> pem_texels: array<vec2<u32>>;
@group(0) @binding(9) var<storage, read> pem_pages: array<vec4<u32>>;

// The integer frame of face f (Vulkan order): Face::direction(a, b) = a·u + b·v + n.
fn pem_face_u(f: u32) -> vec3<i32> {
    switch f {
        case 0u: { return vec3<i32>(0, 0, -1); }
        case 1u: { return vec3<i32>(0, 0, 1); }
        case 5u: { return vec3<i32>(-1, 0, 0); }
        default: { return vec3<i32>(1, 0, 0); }
    }
}

fn pem_face_v(f: u32) -> vec3<i32> {
    switch f {
        case 2u: { return vec3<i32>(0, 0, 1); }
        case 3u: { return vec3<i32>(0, 0, -1); }
        default: { return vec3<i32>(0, -1, 0); }
    }
}

fn pem_face_n(f: u32) -> vec3<i32> {
    switch f {
        case 0u: { return vec3<i32>(1, 0, 0); }
        case 1u: { return vec3<i32>(-1, 0, 0); }
        case 2u: { return vec3<i32>(0, 1, 0); }
        case 3u: { return vec3<i32>(0, -1, 0); }
        case 4u: { return vec3<i32>(0, 0, 1); }
        default: { return vec3<i32>(0, 0, -1); }
    }
}

// Face and face coordinates (a, b, face) of direction d (pemlight_core::Face::from_direction;
// ties go to X, then Y, then Z).
fn pem_cube_face(d: vec3<f32>) -> vec3<f32> {
    let a = abs(d);
    if (a.x >= a.y && a.x >= a.z) {
        if (d.x >= 0.0) {
            return vec3<f32>(-d.z / a.x, -d.y / a.x, 0.0);
        }
        return vec3<f32>(d.z / a.x, -d.y / a.x, 1.0);
    }
    if (a.y >= a.z) {
        if (d.y >= 0.0) {
            return vec3<f32>(d.x / a.y, d.z / a.y, 2.0);
        }
        return vec3<f32>(d.x / a.y, -d.z / a.y, 3.0);
    }
    if (d.z >= 0.0) {
        return vec3<f32>(d.x / a.z, -d.y / a.z, 4.0);
    }
    return vec3<f32>(-d.x / a.z, -d.y / a.z, 5.0);
}

// Texel (x, y) of face f on faces of s, at most one step past one edge, as (face, x, y) of
// the texel that holds it: the twin of pemlight_core's pad_source_index one step across an
// edge (the point folded over the cube edge onto the neighbouring face's outermost row or
// column, exact integer geometry in half-texel units).
fn pem_fold(f: u32, x: i32, y: i32, s: i32) -> vec3<u32> {
    if (x >= 0 && x < s && y >= 0 && y < s) {
        return vec3<u32>(f, u32(x), u32(y));
    }
    let n = pem_face_n(f);
    var p = (2 * x + 1 - s) * pem_face_u(f) + (2 * y + 1 - s) * pem_face_v(f) + s * n;
    var face = 0u;
    if (abs(p.x) > s) {
        face = select(1u, 0u, p.x > 0);
        p.x = sign(p.x) * s;
    } else if (abs(p.y) > s) {
        face = select(3u, 2u, p.y > 0);
        p.y = sign(p.y) * s;
    } else {
        face = select(5u, 4u, p.z > 0);
        p.z = sign(p.z) * s;
    }
    p -= n;
    let na = dot(p, pem_face_u(face));
    let nb = dot(p, pem_face_v(face));
    return vec3<u32>(face, u32((na + s - 1) / 2), u32((nb + s - 1) / 2));
}

// Texel t = (face, x, y) of level `level` of PEM `region`, zero outside its page.
fn pem_texel(region: u32, level: u32, t: vec3<u32>) -> vec3<f32> {
    let info = pem_pages[0];
    let page = pem_pages[1u + (region * info.y + level) * 6u + t.x];
    let dx = t.y - (page.y & 0xffffu);
    let dy = t.z - (page.y >> 16u);
    let w = page.z & 0xffffu;
    if (dx >= w || dy >= (page.z >> 16u)) {
        return vec3<f32>(0.0);
    }
    let i = page.x + dy * w + dx;
    if (info.w == 0u) {
        let q = pem_texels[i];
        return vec3<f32>(unpack2x16float(q.x), unpack2x16float(q.y).x);
    }
    let rg = pem_texels[2u * i];
    let b = pem_texels[2u * i + 1u];
    return vec3<f32>(bitcast<f32>(rg.x), bitcast<f32>(rg.y), bitcast<f32>(b.x));
}

// Seamless bilinear value of one level (twin: SparsePems::sample_level, the taps of
// pemlight_core::pem::seamless_bilinear_taps in their order): the 2×2 texels around the sample
// point, those past an edge folded onto the neighbour, and past a cube corner the mean of the
// three texels that meet there.
fn pem_level(region: u32, level: u32, d: vec3<f32>) -> vec3<f32> {
    let s = i32(pem_pages[0].x >> level);
    let fab = pem_cube_face(d);
    let face = u32(fab.z);
    let r = f32(s);
    let fx = clamp((fab.x + 1.0) * 0.5 * r - 0.5, -0.5, r - 0.5);
    let fy = clamp((fab.y + 1.0) * 0.5 * r - 0.5, -0.5, r - 0.5);
    let x0 = floor(fx);
    let y0 = floor(fy);
    let tx = fx - x0;
    let ty = fy - y0;
    var c = vec3<f32>(0.0);
    // Inside one face (the common case) the footprint is the 2×2 block at (x0, y0): a PEM
    // whose page on that face misses the block reads zero there, with no texel fetch.
    let bx = i32(x0);
    let by = i32(y0);
    if (bx >= 0 && by >= 0 && bx + 1 < s && by + 1 < s) {
        let info = pem_pages[0];
        let page = pem_pages[1u + (region * info.y + level) * 6u + face];
        let px = i32(page.y & 0xffffu);
        let py = i32(page.y >> 16u);
        let pw = i32(page.z & 0xffffu);
        let ph = i32(page.z >> 16u);
        if (bx + 1 < px || bx >= px + pw || by + 1 < py || by >= py + ph) {
            return c;
        }
    }
    for (var j = 0u; j < 4u; j++) {
        let dx = i32(j & 1u);
        let dy = i32(j >> 1u);
        let w = select(1.0 - tx, tx, dx == 1) * select(1.0 - ty, ty, dy == 1);
        if (w == 0.0) {
            continue;
        }
        let x = i32(x0) + dx;
        let y = i32(y0) + dy;
        let in_x = x >= 0 && x < s;
        let in_y = y >= 0 && y < s;
        if (in_x || in_y) {
            c += w * pem_texel(region, level, pem_fold(face, x, y, s));
        } else {
            let cx = clamp(x, 0, s - 1);
            let cy = clamp(y, 0, s - 1);
            c += (w / 3.0) * pem_texel(region, level, pem_fold(face, cx, cy, s));
            c += (w / 3.0) * pem_texel(region, level, pem_fold(face, x, cy, s));
            c += (w / 3.0) * pem_texel(region, level, pem_fold(face, cx, y, s));
        }
    }
    return c;
}

// Trilinear lookup of PEM `region` at direction d and fractional level `lambda` (twin:
// SparsePems::sample): clamped to [0, levels − 1], bilinear in the two nearest levels, blended
// as glam's lerp (a · (1 − t) + b · t). Texels outside a PEM's pages cost no fetch, so a
// lookup pays fetches only for the PEMs whose footprint holds the direction at that level.
fn pem_sample(region: u32, d: vec3<f32>, lambda: f32) -> vec3<f32> {
    let last = pem_pages[0].y - 1u;
    let l = clamp(lambda, 0.0, f32(last));
    let l0 = min(u32(floor(l)), last);
    let t = l - f32(l0);
    let c0 = pem_level(region, l0, d);
    if (t == 0.0 || l0 == last) {
        return c0;
    }
    let c1 = pem_level(region, l0 + 1u, d);
    return c0 * (1.0 - t) + c1 * t;
}
