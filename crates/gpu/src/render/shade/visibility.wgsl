// Shading part "visibility": the variance-shadow-map test of one light at a point
// (Knuth et al. 2014, §3.3 and §4; render/shadow.rs, "The test" and "Storage") — the moments
// read from the light's tile of the atlas, Chebyshev's bound, and the contact hardening that
// blends a fine and a wide blur by the blockers' depth; in every method's module (the method
// decides whether it reads it). CPU twins in pemlight_core::vsm: moments_at, chebyshev,
// blocker_depth, contact_visibility.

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
