//! Structure-aware mutation: each format's input is parsed into its structure (a glTF's JSON
//! tree, accessor tables and buffers; an EXR's attributes, offset table and chunks; an HDR's
//! header lines, resolution and scanlines; a scene's TOML tables; an OBJ's statements and its
//! MTL library; a PNG's chunks, for cube faces and glTF textures), one to four edits are made
//! to the structure, and it is written back consistently (lengths, offsets, CRCs, base64
//! buffers recomputed), so that most mutants get past the parser into the loader. A base
//! that does not parse (a byte-level mutant) gives `None` and the caller falls back to byte
//! mutation.

pub mod exr;
pub mod gltf;
pub mod hdr;
pub mod obj;
pub mod png;
pub mod scene;

use crate::mutate::Rng;

/// A mutant of `base` for `target` (`other`: another corpus entry to take structure from;
/// `tokens`: the format's dictionary), or `None` when `base` does not parse or the target
/// has no structure-aware mutator.
pub fn mutate(
    target: &str,
    rng: &mut Rng,
    base: &[u8],
    other: &[u8],
    tokens: &[Vec<u8>],
) -> Option<Vec<u8>> {
    match target {
        "gltf" => gltf::mutate(rng, base, other, tokens),
        "exr" => exr::mutate(rng, base, tokens),
        "hdr" => hdr::mutate(rng, base, tokens),
        "scene" => scene::mutate(rng, base, other, tokens),
        "obj" => obj::mutate(rng, base, other, tokens),
        "png-faces" => png::mutate(rng, base, tokens),
        _ => None,
    }
}

/// Integers that break index, count and size checks: small values, powers of two and their
/// neighbours, signed and unsigned extremes.
pub const INTS: &[i64] = &[
    -1,
    0,
    1,
    2,
    3,
    4,
    7,
    8,
    9,
    15,
    16,
    17,
    255,
    256,
    257,
    1023,
    1024,
    4096,
    16384,
    32767,
    32768,
    65535,
    65536,
    1 << 20,
    1 << 24,
    (1 << 31) - 1,
    1 << 31,
    (1 << 32) - 1,
    1 << 32,
    i64::MAX,
    i64::MIN,
];

/// Floats that break arithmetic: zeros, denormals, extremes, values whose products or squares
/// overflow, and the special values (as `f64`; JSON cannot hold NaN or ∞, so those become
/// 1e39 and friends there).
pub const FLOATS: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    2.0,
    1e-45,
    1e-38,
    1e-20,
    1e9,
    1e10,
    1e19,
    1e20,
    1e30,
    1e37,
    -1e37,
    3.4e38,
    1e39,
    -1e39,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

/// One of `items`, uniformly.
pub fn pick<'a, T>(rng: &mut Rng, items: &'a [T]) -> Option<&'a T> {
    if items.is_empty() {
        None
    } else {
        Some(&items[rng.below(items.len())])
    }
}

/// An interesting integer, or one near `near` (a length or a current value).
pub fn int_near(rng: &mut Rng, near: &[i64]) -> i64 {
    match (rng.below(3), pick(rng, near)) {
        (0, Some(&n)) => n.saturating_add(rng.below(5) as i64 - 2),
        _ => INTS[rng.below(INTS.len())],
    }
}

/// An interesting float.
pub fn float(rng: &mut Rng) -> f64 {
    FLOATS[rng.below(FLOATS.len())]
}

/// The dictionary tokens that are printable words (keys, enumeration values).
pub fn words(tokens: &[Vec<u8>]) -> Vec<String> {
    tokens
        .iter()
        .filter_map(|t| std::str::from_utf8(t).ok())
        .filter(|t| !t.is_empty() && t.bytes().all(|b| b.is_ascii_graphic() || b == b' '))
        .map(str::to_string)
        .collect()
}
