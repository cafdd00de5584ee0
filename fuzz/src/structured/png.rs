//! PNG, for the cube-face target and the textures embedded in glTF files: the signature and
//! the chunk list, each chunk written back with its length and CRC recomputed (so that an
//! edit reaches the decoder instead of its checksum test). Edits: an `IHDR` field set to an
//! edge value (width or height near 0, 2³¹ or the current size, a bit depth or colour type
//! that is invalid or does not go with the other, an interlace method); a chunk removed,
//! duplicated, moved or added from the dictionary with a short body; an `IDAT` split in two;
//! a bit of a chunk's data flipped. Or a fresh valid file of an edge shape written by the
//! `image` crate (very wide, very tall, one pixel; 8 or 16 bits, grey to RGBA, flat content
//! that compresses to almost nothing).

use super::{int_near, pick};
use crate::mutate::Rng;

/// The PNG signature.
const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// The chunks of a PNG (type, data), without their lengths and CRCs.
pub type Chunks = Vec<([u8; 4], Vec<u8>)>;

/// Parses a PNG's chunks (`None` when the signature or a chunk's length is wrong; CRCs are
/// not checked, they are recomputed on writing).
pub fn parse(bytes: &[u8]) -> Option<Chunks> {
    let mut rest = bytes.strip_prefix(SIGNATURE)?;
    let mut chunks = Vec::new();
    while !rest.is_empty() {
        let len = u32::from_be_bytes(rest.get(..4)?.try_into().ok()?) as usize;
        let kind: [u8; 4] = rest.get(4..8)?.try_into().ok()?;
        let data = rest.get(8..8usize.checked_add(len)?)?.to_vec();
        rest = rest.get(len + 12..)?;
        chunks.push((kind, data));
    }
    (!chunks.is_empty()).then_some(chunks)
}

/// CRC-32 (ISO 3309, the PNG chunk checksum) of `parts` in sequence.
fn crc32(parts: &[&[u8]]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for b in parts.iter().flat_map(|p| p.iter()) {
        c ^= *b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Writes `chunks` as a PNG, each with its length and CRC.
pub fn write(chunks: &Chunks) -> Vec<u8> {
    let mut out = SIGNATURE.to_vec();
    for (kind, data) in chunks {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        out.extend_from_slice(&crc32(&[kind, data]).to_be_bytes());
    }
    out
}

/// A fresh valid PNG of an edge shape (module docs).
pub fn generate(rng: &mut Rng) -> Option<Vec<u8>> {
    use image::{ExtendedColorType as C, ImageEncoder};
    const SIDES: &[u32] = &[1, 2, 3, 7, 16, 255, 256, 1000, 4096, 16384, 65536];
    let (kind, channels, bytes) = *pick(
        rng,
        &[
            (C::L8, 1usize, 1usize),
            (C::La8, 2, 1),
            (C::Rgb8, 3, 1),
            (C::Rgba8, 4, 1),
            (C::L16, 1, 2),
            (C::Rgb16, 3, 2),
            (C::Rgba16, 4, 2),
        ],
    )?;
    let (mut w, mut h) = (SIDES[rng.below(SIDES.len())], SIDES[rng.below(SIDES.len())]);
    if rng.below(2) == 0 {
        h = w; // cube faces are square
    }
    // Flat content deflates about a thousandfold, so 2¹⁸ samples stay within an input of a
    // few kilobytes; and the cube-face target decodes the file six times: six faces of 2²⁰
    // samples (1000² grey) took a second to load in the fuzz build, over the time limit on
    // a loaded machine, a cost bounded by the input's pixels and not a hang.
    while w as usize * h as usize * channels * bytes > 1 << 18 {
        if (rng.below(2) == 0 && w > 1) || h == 1 {
            w /= 2;
        } else {
            h /= 2;
        }
    }
    let level = rng.next() as u8;
    let pixels = vec![level; w as usize * h as usize * channels * bytes];
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&pixels, w, h, kind)
        .ok()?;
    Some(out)
}

/// Edits `IHDR` (13 bytes: width, height, bit depth, colour type, compression, filter,
/// interlace).
fn edit_header(rng: &mut Rng, data: &mut [u8]) {
    if data.len() != 13 {
        return;
    }
    match rng.below(5) {
        0 | 1 => {
            let k = 4 * rng.below(2);
            let cur = u32::from_be_bytes(data[k..k + 4].try_into().unwrap_or([0; 4])) as i64;
            let v = int_near(rng, &[cur, cur * 2, cur * 1024, 0, 1 << 31]) as u32;
            data[k..k + 4].copy_from_slice(&v.to_be_bytes());
        }
        2 => data[8] = *pick(rng, &[0u8, 1, 2, 3, 4, 5, 8, 16, 32, 255]).unwrap_or(&8),
        3 => data[9] = *pick(rng, &[0u8, 1, 2, 3, 4, 5, 6, 7, 255]).unwrap_or(&2),
        _ => {
            let i = 10 + rng.below(3);
            data[i] = *pick(rng, &[0u8, 1, 2, 255]).unwrap_or(&1);
        }
    }
}

/// A mutant of the PNG `base` (module docs); `None` when it does not parse and no fresh file
/// was asked for.
pub fn mutate(rng: &mut Rng, base: &[u8], tokens: &[Vec<u8>]) -> Option<Vec<u8>> {
    if rng.below(8) == 0 {
        return generate(rng);
    }
    let mut chunks = parse(base)?;
    for _ in 0..1 + rng.below(3) {
        let n = chunks.len();
        let i = rng.below(n.max(1));
        match rng.below(10) {
            0..=3 => {
                if let Some((_, data)) = chunks.iter_mut().find(|(k, _)| k == b"IHDR") {
                    edit_header(rng, data);
                }
            }
            4 if n > 1 => {
                chunks.remove(i);
            }
            5 if n > 0 => {
                let c = chunks[i].clone();
                chunks.insert(rng.below(n + 1), c);
            }
            6 if n > 1 => chunks.swap(i, rng.below(n)),
            7 => {
                // A chunk type from the dictionary with a short body.
                let kinds: Vec<[u8; 4]> = tokens
                    .iter()
                    .filter_map(|t| <[u8; 4]>::try_from(t.as_slice()).ok())
                    .collect();
                if let Some(&kind) = pick(rng, &kinds) {
                    let len = *pick(rng, &[0usize, 1, 3, 4, 8, 13, 26])?;
                    let data = (0..len).map(|_| rng.next() as u8).collect();
                    chunks.insert(rng.below(n + 1), (kind, data));
                }
            }
            8 => {
                // An IDAT split in two (decoders must join them).
                if let Some(at) = chunks.iter().position(|(k, d)| k == b"IDAT" && d.len() > 1) {
                    let cut = 1 + rng.below(chunks[at].1.len() - 1);
                    let tail = chunks[at].1.split_off(cut);
                    chunks.insert(at + 1, (*b"IDAT", tail));
                }
            }
            _ => {
                if let Some((_, data)) = chunks.get_mut(i).filter(|(_, d)| !d.is_empty()) {
                    let b = rng.below(data.len());
                    data[b] ^= 1 << rng.below(8);
                }
            }
        }
    }
    Some(write(&chunks))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_round_trip_and_mutants_mostly_decode_their_header() {
        let mut rng = Rng::new(5);
        let seed = generate(&mut rng).unwrap();
        assert_eq!(write(&parse(&seed).unwrap()), seed);
        let tokens = crate::dict::tokens("png-faces");
        let (mut made, mut past) = (0, 0);
        for _ in 0..300 {
            let Some(m) = mutate(&mut rng, &seed, &tokens) else {
                continue;
            };
            made += 1;
            past +=
                image::ImageReader::with_format(std::io::Cursor::new(&m), image::ImageFormat::Png)
                    .into_dimensions()
                    .is_ok() as usize;
        }
        assert!(
            made == 300 && past > 100,
            "{past} of {made} past the header"
        );
    }
}
